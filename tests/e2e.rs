//! Spillway's end-to-end tests: each module runs the real binaries on real cases (one test binary,
//! so they build once and run two at a time; `cargo test -p spillway-tests --test e2e MODULE::` runs one
//! file's tests).

mod coupled_fake_plate;
mod coupled_gate;
mod coupled_gate_3d;
mod coupled_gpu;
mod coupled_implicit;
mod coupled_restart;
mod coupled_resting_plate;
mod dam_break_2d;
mod dam_break_buchner_2d;
mod fem_solid;
mod first_run;
mod hydrostatic_2d;
mod interrupt;
mod moving_walls;
mod ranks;
mod restart;
mod shapes;
mod solid_restart;
mod spheric19;
mod spheric2;

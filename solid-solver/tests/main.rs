//! The SPH solid's integration tests (one binary; `cargo test -p solid-solver --test integration
//! MODULE::` runs one file's).

mod bad_material;
mod cantilever_gravity;
mod clamped_plate;
mod common;
mod oscillating_plate;
mod three_d;

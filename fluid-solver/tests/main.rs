//! The fluid's integration tests (one binary; `cargo test -p fluid-solver --test integration
//! MODULE::` runs one file's).

#[path = "../src/adapter.rs"]
mod adapter;
mod bad_cases;
mod gpu_dam_break;
mod gpu_restart;
mod ranks;

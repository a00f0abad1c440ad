//! The coupler's integration tests (one binary; `cargo test -p coupler --test integration MODULE::`
//! runs one file's).

mod bench_cli;
mod compare_cli;
mod coupler_cli;
mod interface;
mod restart_cli;

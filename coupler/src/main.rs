//! `coupler`: runs a coupled fluid-structure case: checks it, starts the fluid and solid participants,
//! drives the time windows over shared memory, and ends cleanly on any fault.

mod app;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use coupler::Scheme;

use app::bench::{bench, BenchOptions};
use app::drive::{check, run, Options, RestartFrom};

#[derive(Parser)]
#[command(
    name = "coupler",
    version,
    about = "Spillway's coupler: drives a fluid and a solid participant through time windows"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a coupled case to its end time.
    Run {
        /// The case file (TOML).
        case: PathBuf,
        /// Output folder (default `results/<case name>`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override `end_time`, s.
        #[arg(long, allow_negative_numbers = true)]
        end_time: Option<f64>,
        /// Override any case key by its dotted path, e.g. `--set coupling.timeout=5` (passed on to the
        /// participants).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// The fluid participant's program (overrides `coupling.fluid_executable`).
        #[arg(long)]
        fluid_exe: Option<PathBuf>,
        /// The solid participant's program (overrides `coupling.solid_executable`).
        #[arg(long)]
        solid_exe: Option<PathBuf>,
        /// Checkpoint the coupled run every T s of simulated time (= `--set checkpoint_interval=T`;
        /// rounded to whole windows).
        #[arg(long, value_name = "T")]
        checkpoint_every: Option<f64>,
        /// Continue from the newest checkpoint of the coupler and both participants: `latest` (the
        /// `--out` folder) or an output folder (also the output folder unless `--out` is given).
        #[arg(long, value_name = "latest|DIR")]
        restart: Option<String>,
    },
    /// Check a coupled case: the header and [coupling] here, each part by its participant.
    Check {
        /// The case file (TOML).
        case: PathBuf,
        /// Override any case key by its dotted path.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// The fluid participant's program.
        #[arg(long)]
        fluid_exe: Option<PathBuf>,
        /// The solid participant's program.
        #[arg(long)]
        solid_exe: Option<PathBuf>,
    },
    /// Put run folders side by side (coupled or standalone outputs): participants, time split, errors
    /// against references, overlay plots per probe and pairwise RMS differences; writes compare.md,
    /// compare.json and <probe>.png into --out (default results/compare).
    Compare {
        /// Run output folders (`coupler run`, `fluid-solver run` or `solid-solver run` outputs).
        #[arg(required = true, num_args = 1..)]
        runs: Vec<PathBuf>,
        /// Output folder of the report.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Measure the interface's round-trip cost per time window: coupled runs of `fake-solid` and
    /// `fake-fluid` (beside the coupler) on generated 2D cases; prints a markdown table.
    Bench {
        /// Interface sizes N (solid particles), comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "100,1000,10000")]
        particles: Vec<u32>,
        /// Time windows per run.
        #[arg(long, default_value_t = 2000)]
        windows: u64,
        /// Coupling scheme(s) to run.
        #[arg(long, value_enum, default_value_t = BenchScheme::Both)]
        scheme: BenchScheme,
        /// Also write the rows to this file as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

/// `coupler bench --scheme`.
#[derive(Clone, Copy, ValueEnum)]
enum BenchScheme {
    SerialExplicit,
    ParallelExplicit,
    Both,
}

fn main() -> ExitCode {
    let code = match Cli::parse().command {
        Cmd::Run {
            case,
            out,
            end_time,
            mut set,
            fluid_exe,
            solid_exe,
            checkpoint_every,
            restart,
        } => {
            if let Some(t) = end_time {
                set.push(format!("end_time={t:?}"));
            }
            if let Some(t) = checkpoint_every {
                set.push(format!("checkpoint_interval={t:?}"));
            }
            run(&Options {
                case,
                overrides: set,
                fluid_exe,
                solid_exe,
                out,
                restart: restart.as_deref().map(RestartFrom::parse),
            })
        }
        Cmd::Check {
            case,
            set,
            fluid_exe,
            solid_exe,
        } => check(&Options {
            case,
            overrides: set,
            fluid_exe,
            solid_exe,
            out: None,
            restart: None,
        }),
        Cmd::Compare { runs, out } => app::compare::compare(&runs, out.as_deref()),
        Cmd::Bench {
            particles,
            windows,
            scheme,
            json,
        } => bench(&BenchOptions {
            particles,
            windows,
            schemes: match scheme {
                BenchScheme::SerialExplicit => vec![Scheme::SerialExplicit],
                BenchScheme::ParallelExplicit => vec![Scheme::ParallelExplicit],
                BenchScheme::Both => vec![Scheme::SerialExplicit, Scheme::ParallelExplicit],
            },
            json,
        }),
    };
    ExitCode::from(code)
}

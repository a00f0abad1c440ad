//! The command line every solid solver shares: `run`, `check` and `participant` with their arguments
//! (`spillway_infra::cli`), the case prepared with the other participants' sections left alone, and the exit
//! codes (2: the case is refused, with every located error; 1: the run failed). A solver implements
//! [`SolidApp`] and adds its own commands (`bench`) beside [`SolidCommand`].

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Subcommand;
use spillway_infra::case::CaseError;
use spillway_infra::cli::{CheckArgs, ParticipantArgs, RunArgs};

pub use crate::setup::AnyDim;
use crate::setup::OTHER_SECTIONS;

/// The commands of every solid solver.
#[derive(Subcommand)]
pub enum SolidCommand {
    /// Run a case to its end time.
    Run(RunArgs),
    /// Check a case and print what it resolves to.
    Check(CheckArgs),
    /// Run as the solid participant of a coupled run (started by `coupler run`, which passes these).
    Participant(ParticipantArgs),
}

/// What a solid solver's main provides.
pub trait SolidApp {
    /// A checked case of dimension `D`.
    type Setup<const D: usize>;
    /// Loads and checks `case` with overrides `set`, leaving the top-level keys in `ignore` alone.
    #[allow(clippy::type_complexity)]
    fn prepare(
        case: &Path,
        set: &[String],
        ignore: &[&str],
    ) -> Result<AnyDim<Self::Setup<2>, Self::Setup<3>>, CaseError>;
    /// Runs `s` standalone into `out` (default `results/<name>`), from the checkpoint `restart` names.
    fn run<const D: usize>(
        s: &Self::Setup<D>,
        case: &Path,
        out: &Option<PathBuf>,
        restart: Option<&str>,
    ) -> anyhow::Result<()>;
    /// Runs `s` as the solid participant of coupled run `run_id`.
    fn participant<const D: usize>(
        s: &Self::Setup<D>,
        case: &Path,
        out: &Path,
        run_id: &str,
        restart: Option<&Path>,
    ) -> anyhow::Result<()>;
    /// Prints what `s` resolves to (`participant`: as a coupled run's solid); its exit code.
    fn check<const D: usize>(s: &Self::Setup<D>, case: &Path, participant: bool) -> ExitCode;
}

/// Runs one of the shared commands with solver `A`.
pub fn run_command<A: SolidApp>(command: SolidCommand) -> ExitCode {
    let prepared = |case: &Path, set: &[String], ignore: &[&str]| {
        A::prepare(case, set, ignore).map_err(|e| {
            eprint!("{e}");
            ExitCode::from(2)
        })
    };
    let outcome = |r: anyhow::Result<()>| match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    };
    match command {
        SolidCommand::Run(args) => {
            let RunArgs {
                case, out, restart, ..
            } = &args;
            let r = restart.as_deref();
            match prepared(case, &args.overrides(), &[]) {
                Ok(AnyDim::D2(s)) => outcome(A::run::<2>(&s, case, out, r)),
                Ok(AnyDim::D3(s)) => outcome(A::run::<3>(&s, case, out, r)),
                Err(code) => code,
            }
        }
        SolidCommand::Participant(ParticipantArgs {
            case,
            run_id,
            out,
            set,
            restart,
        }) => {
            let r = restart.as_deref();
            match prepared(&case, &set, OTHER_SECTIONS) {
                Ok(AnyDim::D2(s)) => outcome(A::participant::<2>(&s, &case, &out, &run_id, r)),
                Ok(AnyDim::D3(s)) => outcome(A::participant::<3>(&s, &case, &out, &run_id, r)),
                Err(code) => code,
            }
        }
        SolidCommand::Check(CheckArgs {
            case,
            set,
            participant,
        }) => {
            let ignore = if participant { OTHER_SECTIONS } else { &[] };
            match prepared(&case, &set, ignore) {
                Ok(AnyDim::D2(s)) => A::check::<2>(&s, &case, participant),
                Ok(AnyDim::D3(s)) => A::check::<3>(&s, &case, participant),
                Err(code) => code,
            }
        }
    }
}

/// Writes `rows` as JSON to `path` (a bench's `--json`); the exit code.
pub fn write_json<T: serde::Serialize>(rows: &T, path: &Option<PathBuf>) -> ExitCode {
    let Some(path) = path else {
        return ExitCode::SUCCESS;
    };
    let text = serde_json::to_string_pretty(rows).expect("rows serialise");
    match std::fs::write(path, text) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: cannot write {}: {e}", path.display());
            ExitCode::FAILURE
        }
    }
}

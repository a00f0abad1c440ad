//! `fluid-solver run` and `fluid-solver participant` on ranks: `--ranks N` (threads of this process)
//! or an MPI job (`mpirun -np N fluid-solver run CASE`, a build with `--features mpi`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use fluid_solver::backend::BackendKind;
use fluid_solver::participant::run_participant_ranks;
use fluid_solver::ranks::Comm;
use fluid_solver::run::{on_thread_ranks, run_ranks};
use fluid_solver::setup::{AnySetup, Setup};

/// Runs `job` on ranks if the command line or the launcher asks for them (`--ranks N`, or an MPI
/// launcher: under one, a build with MPI runs on ranks even on one process, so that a restart on `-np
/// 1` continues a run on ranks to the bit), returning the exit code. Without ranks it refuses
/// `--pieces`, which needs them (exit code 2), or returns `None`: the caller runs `setup` itself.
pub fn if_asked(
    setup: &AnySetup,
    backend: BackendKind,
    case: &Path,
    job: Job<'_>,
    ranks: Ranks,
) -> Option<ExitCode> {
    let launched = mpi_launch_size();
    if ranks.threads.is_some() || launched.is_some_and(|n| n > 1 || cfg!(feature = "mpi")) {
        return Some(run(setup, backend, case, job, ranks));
    }
    if ranks.pieces {
        eprintln!(
            "error: --pieces writes one VTU piece per rank: give --ranks N, or run under mpirun (a \
             build with --features mpi); without ranks each output is one file"
        );
        return Some(ExitCode::from(2));
    }
    None
}

/// What the ranks run.
pub enum Job<'a> {
    /// `fluid-solver run`: the output folder (default `results/<case name>`) and the `--restart`
    /// argument.
    Run {
        out: &'a Option<PathBuf>,
        restart: Option<&'a str>,
    },
    /// `fluid-solver participant`: the coupled run's id, output folder and restart checkpoint.
    Participant {
        run_id: &'a str,
        out: &'a Path,
        restart: Option<&'a Path>,
    },
}

/// How the ranks run a job.
pub struct Ranks {
    /// `--ranks N`: N ranks as threads (`None`: this process's MPI job).
    pub threads: Option<usize>,
    /// `--pieces`: one VTU piece per rank for each particle output.
    pub pieces: bool,
}

/// The size of the MPI job this process was started in, from the launcher's environment (Open MPI's
/// `OMPI_COMM_WORLD_SIZE`, MPICH's and Intel MPI's `PMI_SIZE`, Slurm's `SLURM_NTASKS` under `srun`
/// with `PMI_RANK` or `PMIX_RANK` set); `None` when not started by an MPI launcher.
pub fn mpi_launch_size() -> Option<usize> {
    let var = |k: &str| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.trim().parse::<usize>().ok())
    };
    var("OMPI_COMM_WORLD_SIZE")
        .or_else(|| var("PMI_SIZE"))
        .or_else(|| {
            (std::env::var_os("PMIX_RANK").is_some() || std::env::var_os("PMI_RANK").is_some())
                .then(|| var("SLURM_NTASKS"))
                .flatten()
        })
}

/// Runs `job` of the checked case on ranks: `threads` ranks in this process, or this process's MPI
/// job. A case or command line the ranks cannot run is refused (exit code 2) before anything is
/// written.
pub fn run(
    setup: &AnySetup,
    backend: BackendKind,
    case: &Path,
    job: Job<'_>,
    ranks: Ranks,
) -> ExitCode {
    let threads = ranks.threads;
    let refused = match setup {
        AnySetup::D2(s) => refusal(s, backend, threads),
        AnySetup::D3(s) => refusal(s, backend, threads),
    };
    if let Some(why) = refused {
        eprintln!("error: {}: {why}", case.display());
        return ExitCode::from(2);
    }
    let result = match setup {
        AnySetup::D2(s) => on_ranks(s, case, job, ranks),
        AnySetup::D3(s) => on_ranks(s, case, job, ranks),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Why the ranks cannot run `s` so, if they cannot.
fn refusal<const D: usize>(
    s: &Setup<D>,
    backend: BackendKind,
    threads: Option<usize>,
) -> Option<String> {
    let launched = mpi_launch_size().filter(|&m| m > 1);
    if backend == BackendKind::Gpu {
        return Some(
            "the fluid on ranks is the CPU backend's: fluid.backend = \"gpu\" (or --backend gpu) \
             cannot be split among ranks yet"
                .into(),
        );
    }
    if let Err(e) = fluid_solver::ranks::fluid::check_supported(&s.params) {
        return Some(e.to_string());
    }
    match (threads, launched) {
        (Some(0), _) => Some("--ranks must be at least 1".into()),
        (Some(n), Some(m)) => Some(format!(
            "--ranks {n} asks for ranks as threads, but this process is one of {m} MPI processes: \
             give one or the other"
        )),
        (None, Some(m)) if !cfg!(feature = "mpi") => Some(format!(
            "this process is one of {m} started by an MPI launcher, but this fluid-solver was built \
             without MPI: every process would run the whole case into the same outputs. Build it \
             with `cargo build --release -p fluid-solver --features mpi` (an MPI library and \
             libclang installed; docs/ranks.md), or run without mpirun (`--ranks N` splits the \
             fluid among threads)"
        )),
        _ => None,
    }
}

/// A job with its checkpoint resolved.
enum Resolved<'a> {
    Run {
        dir: PathBuf,
        checkpoint: Option<PathBuf>,
    },
    Participant {
        run_id: &'a str,
        out: &'a Path,
        restart: Option<&'a Path>,
    },
}

fn on_ranks<const D: usize>(
    s: &Setup<D>,
    case: &Path,
    job: Job<'_>,
    Ranks { threads, pieces }: Ranks,
) -> anyhow::Result<()> {
    let job = match job {
        Job::Run { out, restart } => {
            let dir = out
                .clone()
                .unwrap_or_else(|| Path::new("results").join(&s.case.name));
            let checkpoint = restart
                .map(|arg| fluid_solver::checkpoint::resolve(arg, &dir))
                .transpose()?;
            Resolved::Run { dir, checkpoint }
        }
        Job::Participant {
            run_id,
            out,
            restart,
        } => Resolved::Participant {
            run_id,
            out,
            restart,
        },
    };
    match threads {
        Some(n) => on_thread_ranks(n, |comm| one_rank(s, case, &job, pieces, comm)).map(|_| ()),
        None => mpi_run(case, |comm| {
            one_rank(s, case, &job, pieces, comm).map(|_| ())
        }),
    }
}

/// One rank's part of `job`; rank 0 returns the summary.
fn one_rank<const D: usize, C: Comm>(
    s: &Setup<D>,
    case: &Path,
    job: &Resolved<'_>,
    pieces: bool,
    comm: C,
) -> anyhow::Result<Option<fluid_solver::output::Summary>> {
    match job {
        Resolved::Run { dir, checkpoint } => {
            run_ranks(s, case, dir, (checkpoint.as_deref(), pieces), comm)
        }
        Resolved::Participant {
            run_id,
            out,
            restart,
        } => run_participant_ranks(s, case, out, run_id, (*restart, pieces), comm),
    }
}

/// Runs `rank` on this process's rank of its MPI job; an error on any rank ends the whole job (the
/// others may wait in a collective this rank has left).
#[cfg(feature = "mpi")]
fn mpi_run(
    case: &Path,
    rank: impl FnOnce(fluid_solver::ranks::mpi::MpiComm) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    use mpi::topology::Communicator;
    let (universe, _) = mpi::initialize_with_threading(mpi::Threading::Funneled)
        .ok_or_else(|| anyhow::anyhow!("MPI could not be initialized"))?;
    let world = universe.world();
    let (me, size) = (world.rank(), world.size() as usize);
    if let Some(n) = mpi_launch_size().filter(|&n| n != size) {
        // a binary linked against another MPI than the launcher's: every process alone
        if me == 0 {
            eprintln!(
                "error: {}: the launcher started {n} processes but this fluid-solver's MPI sees {size}: \
                 it was built against another MPI library than the launcher's (docs/ranks.md)",
                case.display()
            );
        }
        world.abort(2);
    }
    let comm = fluid_solver::ranks::mpi::MpiComm::new(universe.world());
    debug_assert_eq!(comm.size(), size);
    if let Err(e) = rank(comm) {
        eprintln!("error: rank {me} of {size}: {e:#}");
        world.abort(1);
    }
    Ok(())
}

#[cfg(not(feature = "mpi"))]
fn mpi_run(
    _case: &Path,
    _rank: impl FnOnce(fluid_solver::ranks::SingleRank) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    anyhow::bail!("this fluid-solver was built without MPI (the mpi feature)")
}

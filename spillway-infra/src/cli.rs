//! The command line every solver shares: the arguments of `run`, `check` and `participant` (each solver
//! flattens them into its own subcommands and adds its own, e.g. the fluid's `--backend`), and the
//! logging set-up. One definition, so that every solver's options have the same names, forms and help.

use std::path::PathBuf;

/// `SOLVER run CASE [--out DIR] [--end-time T] [--set KEY=VALUE].. [--checkpoint-every T]
/// [--restart PATH|latest]`.
#[derive(clap::Args, Clone, Debug)]
pub struct RunArgs {
    /// The case file (TOML).
    pub case: PathBuf,
    /// Output folder (default `results/<case name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override `end_time`, s.
    #[arg(long, allow_negative_numbers = true)]
    pub end_time: Option<f64>,
    /// Override any case key by its dotted path, e.g. `--set end_time=0.1` or `--set solid.dx=0.002`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Write a checkpoint every this many seconds of simulated time (`checkpoint_interval`).
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    pub checkpoint_every: Option<f64>,
    /// Continue from a checkpoint: `latest` (the newest in OUT/checkpoints), a checkpoints folder
    /// (its newest) or a checkpoint file; outputs in OUT are continued.
    #[arg(long, value_name = "PATH|latest")]
    pub restart: Option<String>,
}

impl RunArgs {
    /// The `--set` overrides with `--end-time` and `--checkpoint-every` as the keys they stand for.
    pub fn overrides(&self) -> Vec<String> {
        let mut set = self.set.clone();
        if let Some(t) = self.end_time {
            set.push(format!("end_time={t}"));
        }
        if let Some(t) = self.checkpoint_every {
            set.push(format!("checkpoint_interval={t}"));
        }
        set
    }
}

/// `SOLVER check CASE [--set KEY=VALUE].. [--participant]`.
#[derive(clap::Args, Clone, Debug)]
pub struct CheckArgs {
    /// The case file (TOML).
    pub case: PathBuf,
    /// Override any case key by its dotted path.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Check this solver's part of a coupled case (the header and its own section; the others belong
    /// to the other participant and the coupler).
    #[arg(long)]
    pub participant: bool,
}

/// `SOLVER participant CASE --run-id ID --out DIR [--set KEY=VALUE].. [--restart PATH]`, as `coupler
/// run` starts a participant.
#[derive(clap::Args, Clone, Debug)]
pub struct ParticipantArgs {
    /// The coupled case file (TOML).
    pub case: PathBuf,
    /// The coupled run's id (names its shared-memory services).
    #[arg(long)]
    pub run_id: String,
    /// Output folder of this participant's side.
    #[arg(long)]
    pub out: PathBuf,
    /// Override any case key by its dotted path.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Continue from this checkpoint (`OUT/<role>/checkpoints/<role>_w<window>.ckpt`; the coupler
    /// passes it on `coupler run --restart`).
    #[arg(long, value_name = "PATH")]
    pub restart: Option<PathBuf>,
}

/// Runs `f` on a thread of a rayon pool of the default size (`RAYON_NUM_THREADS`, else one thread per
/// core) and returns what it returns; every solver's `main` runs its command through it.
///
/// Called from outside a pool, each `par_iter` hands its job to the pool and puts the calling thread to
/// sleep until the job is done: two thread wake-ups per parallel loop. Called from one of the pool's
/// threads, the loop is that thread's own job, which it starts at once and shares with whichever
/// thread is free. A small body pays for the wake-ups: the coupled gate's 425-particle SPH solid (five
/// loops a step, five steps a window) spent half its time in them (`docs/benchmarks.md`). The pool's
/// threads get the main thread's usual 8 MiB stack. If the pool cannot be made, `f` runs here.
///
/// The pool's threads are joined before this returns, so none is still ending (running its
/// thread-local destructors) while the process exits: a GPU run's driver state lives on the thread that
/// used it, and a worker tearing it down while `exit` tears down the driver's globals corrupted the heap
/// (lavapipe, "corrupted double-linked list" as a GPU participant ended).
pub fn on_worker<R: Send>(f: impl FnOnce() -> R + Send) -> R {
    let mut threads = Vec::new();
    let pool = rayon::ThreadPoolBuilder::new()
        .stack_size(8 << 20)
        .thread_name(|i| format!("worker-{i}"))
        .spawn_handler(|t| {
            let mut b = std::thread::Builder::new();
            if let Some(name) = t.name() {
                b = b.name(name.to_owned());
            }
            if let Some(size) = t.stack_size() {
                b = b.stack_size(size);
            }
            threads.push(b.spawn(|| t.run())?);
            Ok(())
        })
        .build();
    match pool {
        Ok(pool) => {
            let r = pool.install(f);
            drop(pool);
            for t in threads {
                let _ = t.join();
            }
            r
        }
        Err(_) => f(),
    }
}

/// Logs to stderr, `RUST_LOG` filtering (default `info`).
pub fn init_logging() {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_target(false)
        .init();
}

/// How a run ends, from the run's own result and its summary's writing: the run's failure wins (it is
/// the one the user needs; a summary that could not be written as well is logged), else the summary's
/// (a completed run whose summary is missing did not deliver its outputs). Every solver's standalone
/// loop and participant ends with it.
pub fn run_outcome<T>(result: anyhow::Result<()>, summary: anyhow::Result<T>) -> anyhow::Result<T> {
    match (result, summary) {
        (Ok(()), s) => s,
        (Err(e), Err(w)) => {
            tracing::error!("{w:#}");
            Err(e)
        }
        (Err(e), Ok(_)) => Err(e),
    }
}

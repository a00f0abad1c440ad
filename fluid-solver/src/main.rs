//! `fluid-solver`: run, check or benchmark a fluid case.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use fluid_solver::backend::BackendKind;
use fluid_solver::bench::bench_case;
use fluid_solver::participant::run_participant;
use fluid_solver::run::{restart_cpu, restart_gpu, run_cpu, run_gpu};
use fluid_solver::setup::{prepare, prepare_ignoring, AnySetup, Setup, OTHER_SECTIONS};
use spillway_infra::cli::{CheckArgs, ParticipantArgs, RunArgs};

mod adapter;
mod launch;

#[derive(Parser)]
#[command(
    name = "fluid-solver",
    version,
    about = "Spillway's weakly-compressible SPH fluid solver"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a case to its end time.
    Run {
        #[command(flatten)]
        run: RunArgs,
        /// Compute backend, overriding the case's `fluid.backend` (default cpu; `gpu`: wgpu,
        /// `WGPU_BACKEND` and `WGPU_ADAPTER_NAME` pick the adapter).
        #[arg(long, value_enum)]
        backend: Option<BackendKind>,
        /// Split the CPU fluid among N ranks run as threads of this process (the decomposition of
        /// an MPI run without MPI: the same results to the bit on any rank count; docs/ranks.md).
        /// Under `mpirun` (a build with `--features mpi`), the ranks are MPI's.
        #[arg(long, value_name = "N")]
        ranks: Option<usize>,
        /// On ranks: write each particle output as one VTU piece per rank (its own particles and
        /// the walls its part holds) with a `.pvtu` naming them, instead of one file gathered on
        /// rank 0 (docs/ranks.md).
        #[arg(long)]
        pieces: bool,
    },
    /// Check a case and print what it resolves to (particle counts, h, c0, first dt).
    Check(CheckArgs),
    /// Run as the fluid participant of a coupled run (started by `coupler run`, which passes these).
    Participant {
        #[command(flatten)]
        args: ParticipantArgs,
        /// Compute backend, overriding the case's `fluid.backend` (`coupler run CASE --set
        /// fluid.backend="gpu"` sets it for a coupled run).
        #[arg(long, value_enum)]
        backend: Option<BackendKind>,
        /// Split the CPU fluid among N ranks run as threads of this process (`coupling.fluid_args
        /// = ["--ranks", "N"]`); under `mpirun` (`coupling.fluid_launcher`, a build with
        /// `--features mpi`), the ranks are MPI's. Rank 0 speaks to the coupler (docs/ranks.md).
        #[arg(long, value_name = "N")]
        ranks: Option<usize>,
        /// On ranks: each particle output as one VTU piece per rank (as `run --pieces`).
        #[arg(long)]
        pieces: bool,
    },
    /// Measure particle-steps per second at several particle counts.
    Bench {
        /// 2D case to scale.
        #[arg(long, default_value = "cases/dam_break_2d.toml")]
        case_2d: PathBuf,
        /// 3D case to scale.
        #[arg(long, default_value = "cases/dam_break_3d.toml")]
        case_3d: PathBuf,
        /// Fluid particle counts for the 2D case (comma separated; `--sizes-2d` alone for none).
        #[arg(long, value_delimiter = ',', num_args = 0.., default_value = "10000,40000,160000")]
        sizes_2d: Vec<usize>,
        /// Fluid particle counts for the 3D case (comma separated; `--sizes-3d` alone for none).
        #[arg(long, value_delimiter = ',', num_args = 0.., default_value = "100000")]
        sizes_3d: Vec<usize>,
        /// Timed steps per size.
        #[arg(long, default_value_t = 200)]
        steps: u64,
        /// Untimed steps first.
        #[arg(long, default_value_t = 20)]
        warmup: u64,
        /// Also write the rows as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Compute backend (`gpu`: wgpu; `WGPU_BACKEND` and `WGPU_ADAPTER_NAME` pick the adapter).
        #[arg(long, value_enum, default_value_t = BackendKind::Cpu)]
        backend: BackendKind,
        /// Instead of the sizes: the coupling's cost on the fluid side of this coupled case (its
        /// `[[solid.blocks]]` as moving structure particles), `--steps` timed windows after
        /// `--warmup` windows, against as many steps with the structure frozen.
        #[arg(long)]
        coupled: Option<PathBuf>,
        /// Fluid steps per window (`--coupled`).
        #[arg(long, default_value_t = 1)]
        steps_per_window: u64,
        /// Case overrides (`--coupled`), as for `run`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
}

fn main() -> ExitCode {
    spillway_infra::cli::init_logging();
    let cli = Cli::parse();
    spillway_infra::cli::on_worker(move || dispatch(cli))
}

fn dispatch(cli: Cli) -> ExitCode {
    match cli.command {
        Command::Run {
            run,
            backend,
            ranks,
            pieces,
        } => {
            let mut set = run.overrides();
            let RunArgs {
                case, out, restart, ..
            } = run;
            if let Some(b) = backend {
                set.push(backend_override(b));
            }
            let setup = match prepare(&case, &set) {
                Ok(s) => s,
                Err(e) => {
                    eprint!("{e}");
                    return ExitCode::from(2);
                }
            };
            let backend = case_backend(&setup);
            let job = launch::Job::Run {
                out: &out,
                restart: restart.as_deref(),
            };
            let ranks = launch::Ranks {
                threads: ranks,
                pieces,
            };
            if let Some(code) = launch::if_asked(&setup, backend, &case, job, ranks) {
                return code;
            }
            if let Some(arg) = restart {
                let gpu = match open_gpu(backend) {
                    Ok(g) => g,
                    Err(e) => {
                        eprintln!("error: {e:#}");
                        return ExitCode::FAILURE;
                    }
                };
                let result = match (setup, &gpu) {
                    (AnySetup::D2(s), None) => {
                        let dir = out_dir(&out, &s);
                        resolve(&arg, &dir).and_then(|c| restart_cpu(s, &case, &dir, &c))
                    }
                    (AnySetup::D3(s), None) => {
                        let dir = out_dir(&out, &s);
                        resolve(&arg, &dir).and_then(|c| restart_cpu(s, &case, &dir, &c))
                    }
                    (AnySetup::D2(s), Some(g)) => {
                        let dir = out_dir(&out, &s);
                        resolve(&arg, &dir)
                            .and_then(|c| restart_gpu(s, &case, &dir, &c, &g.device, &g.queue))
                    }
                    (AnySetup::D3(s), Some(g)) => {
                        let dir = out_dir(&out, &s);
                        resolve(&arg, &dir)
                            .and_then(|c| restart_gpu(s, &case, &dir, &c, &g.device, &g.queue))
                    }
                };
                return match result {
                    Ok(_) => ExitCode::SUCCESS,
                    Err(e) => {
                        eprintln!("error: {e:#}");
                        ExitCode::FAILURE
                    }
                };
            }
            let gpu = match open_gpu(backend) {
                Ok(g) => g,
                Err(e) => {
                    eprintln!("error: {e:#}");
                    return ExitCode::FAILURE;
                }
            };
            let result = match (setup, &gpu) {
                (AnySetup::D2(s), None) => {
                    let dir = out_dir(&out, &s);
                    run_cpu(s, &case, &dir)
                }
                (AnySetup::D3(s), None) => {
                    let dir = out_dir(&out, &s);
                    run_cpu(s, &case, &dir)
                }
                (AnySetup::D2(s), Some(g)) => {
                    let dir = out_dir(&out, &s);
                    run_gpu(s, &case, &dir, &g.device, &g.queue)
                }
                (AnySetup::D3(s), Some(g)) => {
                    let dir = out_dir(&out, &s);
                    run_gpu(s, &case, &dir, &g.device, &g.queue)
                }
            };
            match result {
                Ok(_) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: {e:#}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::Participant {
            args:
                ParticipantArgs {
                    case,
                    run_id,
                    out,
                    mut set,
                    restart,
                },
            backend,
            ranks,
            pieces,
        } => {
            if let Some(b) = backend {
                set.push(backend_override(b));
            }
            let setup = match prepare_ignoring(&case, &set, OTHER_SECTIONS) {
                Ok(s) => s,
                Err(e) => {
                    eprint!("{e}");
                    return ExitCode::from(2);
                }
            };
            let job = launch::Job::Participant {
                run_id: &run_id,
                out: &out,
                restart: restart.as_deref(),
            };
            let ranks = launch::Ranks {
                threads: ranks,
                pieces,
            };
            let backend = case_backend(&setup);
            if let Some(code) = launch::if_asked(&setup, backend, &case, job, ranks) {
                return code;
            }
            let gpu = match open_gpu(backend) {
                Ok(g) => g,
                Err(e) => {
                    eprintln!("error: {e:#}");
                    return ExitCode::FAILURE;
                }
            };
            let dq = gpu.as_ref().map(|g| (&g.device, &g.queue));
            let result = match setup {
                AnySetup::D2(s) => {
                    run_participant(s, &case, &out, &run_id, restart.as_deref(), dq).map(|_| ())
                }
                AnySetup::D3(s) => {
                    run_participant(s, &case, &out, &run_id, restart.as_deref(), dq).map(|_| ())
                }
            };
            match result {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("error: {e:#}");
                    ExitCode::FAILURE
                }
            }
        }
        Command::Check(CheckArgs {
            case,
            set,
            participant,
        }) => match prepare_ignoring(&case, &set, if participant { OTHER_SECTIONS } else { &[] }) {
            Ok(AnySetup::D2(s)) => {
                print_check(&case, &s);
                ExitCode::SUCCESS
            }
            Ok(AnySetup::D3(s)) => {
                print_check(&case, &s);
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprint!("{e}");
                ExitCode::from(2)
            }
        },
        Command::Bench {
            case_2d,
            case_3d,
            sizes_2d,
            sizes_3d,
            steps,
            warmup,
            json,
            backend,
            coupled,
            steps_per_window,
            set,
        } => {
            let gpu = match open_gpu(backend) {
                Ok(g) => g,
                Err(e) => {
                    eprintln!("error: {e:#}");
                    return ExitCode::FAILURE;
                }
            };
            let dq = gpu.as_ref().map(|g| (&g.device, &g.queue));
            if let Some(case) = coupled {
                return coupled_bench(&case, &set, steps_per_window, warmup, steps, dq, json);
            }
            let mut rows = Vec::new();
            println!(
                "| case | dim | dx [m] | fluid | walls | steps/s | particle-steps/s | GPU bytes/particle | backend |"
            );
            println!("|---|---|---|---|---|---|---|---|---|");
            let jobs = sizes_2d
                .iter()
                .map(|n| (&case_2d, *n))
                .chain(sizes_3d.iter().map(|n| (&case_3d, *n)));
            for (case, n) in jobs {
                match bench_case(case, n, warmup, steps, dq) {
                    Ok(r) => {
                        println!(
                            "| {} | {} | {:.3e} | {} | {} | {:.1} | {:.3e} | {} | {} |",
                            r.case,
                            r.dimension,
                            r.dx,
                            r.fluid,
                            r.walls,
                            r.steps_per_second,
                            r.particle_steps_per_second,
                            r.gpu_bytes_per_particle
                                .map_or("-".to_string(), |b| format!("{b:.0}")),
                            r.backend
                        );
                        rows.push(r);
                    }
                    Err(e) => {
                        eprintln!("error: {e:#}");
                        return ExitCode::FAILURE;
                    }
                }
            }
            if let Some(path) = json {
                let text = serde_json::to_string_pretty(&rows).expect("rows serialise");
                if let Err(e) = std::fs::write(&path, text) {
                    eprintln!("error: cannot write {}: {e}", path.display());
                    return ExitCode::FAILURE;
                }
            }
            ExitCode::SUCCESS
        }
    }
}

/// `fluid-solver bench --coupled CASE`: one row, printed and optionally written as JSON.
fn coupled_bench(
    case: &Path,
    set: &[String],
    m: u64,
    warmup: u64,
    windows: u64,
    dq: Option<(&wgpu::Device, &wgpu::Queue)>,
    json: Option<PathBuf>,
) -> ExitCode {
    let r =
        match fluid_solver::bench::bench_coupled(case, set, m.max(1), warmup, windows.max(1), dq) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("error: {e:#}");
                return ExitCode::FAILURE;
            }
        };
    println!("| case | dim | dx [m] | fluid | walls | structure | steps/window | coupled step [ms] | frozen step [ms] | upload + forces per window [ms] | coupling share | backend |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    println!(
        "| {} | {} | {:.3e} | {} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.1}% | {} |",
        r.case,
        r.dimension,
        r.dx,
        r.fluid,
        r.walls,
        r.structure,
        r.steps_per_window,
        1e3 * r.coupled_step_s,
        1e3 * r.frozen_step_s,
        1e3 * r.window_exchange_s,
        100.0 * r.coupling_share,
        r.backend
    );
    if let Some(path) = json {
        let text = serde_json::to_string_pretty(&r).expect("row serialises");
        if let Err(e) = std::fs::write(&path, text) {
            eprintln!("error: cannot write {}: {e}", path.display());
            return ExitCode::FAILURE;
        }
    }
    ExitCode::SUCCESS
}

/// The `--set` that puts a `--backend` into the case (so the resolved case.toml records it).
fn backend_override(b: BackendKind) -> String {
    match b {
        BackendKind::Cpu => "fluid.backend=\"cpu\"".to_string(),
        BackendKind::Gpu => "fluid.backend=\"gpu\"".to_string(),
    }
}

/// The backend a checked case asks for (`fluid.backend`, default cpu).
fn case_backend(setup: &AnySetup) -> BackendKind {
    let b = match setup {
        AnySetup::D2(s) => s.case.fluid.backend,
        AnySetup::D3(s) => s.case.fluid.backend,
    };
    b.unwrap_or_default()
}

/// The GPU device when `backend` asks for one.
fn open_gpu(backend: BackendKind) -> anyhow::Result<Option<adapter::Gpu>> {
    match backend {
        BackendKind::Cpu => Ok(None),
        BackendKind::Gpu => adapter::open().map(Some),
    }
}

/// The checkpoint `--restart ARG` names.
fn resolve(arg: &str, out: &Path) -> anyhow::Result<PathBuf> {
    Ok(fluid_solver::checkpoint::resolve(arg, out)?)
}

fn out_dir<const D: usize>(out: &Option<PathBuf>, s: &Setup<D>) -> PathBuf {
    out.clone()
        .unwrap_or_else(|| Path::new("results").join(&s.case.name))
}

fn print_check<const D: usize>(path: &Path, s: &Setup<D>) {
    let p = &s.params;
    let dt =
        fluid_solver::physics::timestep::stable_dt(p.h(), p.c0, p.nu, p.cfl, 0.0, p.gravity.norm());
    println!("{}: case `{}` is valid", path.display(), s.case.name);
    println!("  dimension          {D}");
    println!("  fluid particles    {}", s.fluid.len());
    println!("  wall particles     {}", s.walls.len());
    for g in &s.moving {
        let p = g.motion.pose(s.case.end_time);
        println!(
            "  moving group       `{}`: {} wall particles, {} moves; at end_time displaced by {:?} m, turned {:.3} degrees",
            g.name(),
            g.rest.len(),
            g.motion.moves.len(),
            &p.d[..D],
            p.theta.to_degrees()
        );
    }
    println!("  dx                 {} m", p.dx);
    println!(
        "  h                  {:.6e} m ({} dx)",
        p.h(),
        s.case.fluid.h_factor.unwrap_or_default()
    );
    println!("  c0                 {:.4} m/s", p.c0);
    println!("  particle mass      {:.6e} kg", p.mass);
    println!("  first dt           {:.4e} s", dt);
    println!(
        "  domain             {:?} .. {:?} m",
        s.domain.min.as_slice(),
        s.domain.max.as_slice()
    );
    if let Some(r) = &p.structure_region {
        println!(
            "  structure region   {:?} .. {:?} m",
            r.min.as_slice(),
            r.max.as_slice()
        );
    }
    println!(
        "  density method     {:?}; wall pressure {:?}; wall velocity {:?}",
        p.density, p.wall_pressure, p.wall_velocity
    );
    println!(
        "  backend            {:?}",
        s.case.fluid.backend.unwrap_or_default()
    );
    println!("  shapes");
    for p in &s.produced {
        println!("    {p}");
    }
    println!(
        "\n# resolved case\n{}",
        toml::to_string_pretty(&s.case).unwrap_or_default()
    );
}

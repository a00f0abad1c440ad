//! `solid-solver`: run, check or benchmark a solid case.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use solid_solver::bench::bench_case;
use solid_solver::participant::run_participant;
use solid_solver::run::{out_dir, restart, run};
use solid_solver::setup::{prepare, prepare_ignoring, AnySetup, Setup, OTHER_SECTIONS};
use sph_core::cli::{CheckArgs, ParticipantArgs, RunArgs};

#[derive(Parser)]
#[command(
    name = "solid-solver",
    version,
    about = "Spillway's total-Lagrangian SPH elastic solid solver"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a case to its end time.
    Run(RunArgs),
    /// Check a case and print what it resolves to (particle counts, moduli, h, c_s, first dt).
    Check(CheckArgs),
    /// Run as the solid participant of a coupled run (started by `coupler run`, which passes these).
    Participant(ParticipantArgs),
    /// Measure particle-steps per second at several particle counts.
    Bench {
        /// Case to scale.
        #[arg(long, default_value = "cases/oscillating_plate_2d.toml")]
        case: PathBuf,
        /// Particle counts (comma separated).
        #[arg(long, value_delimiter = ',', default_value = "2000,10000,40000")]
        sizes: Vec<usize>,
        /// Timed steps per size.
        #[arg(long, default_value_t = 200)]
        steps: u64,
        /// Untimed steps first.
        #[arg(long, default_value_t = 20)]
        warmup: u64,
        /// Also write the rows as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    sph_core::cli::init_logging();
    let cli = Cli::parse();
    match cli.command {
        Command::Run(RunArgs {
            case,
            out,
            end_time,
            mut set,
            checkpoint_every,
            restart: restart_from,
        }) => {
            if let Some(t) = end_time {
                set.push(format!("end_time={t}"));
            }
            if let Some(t) = checkpoint_every {
                set.push(format!("checkpoint_interval={t}"));
            }
            let setup = match prepare(&case, &set) {
                Ok(s) => s,
                Err(e) => {
                    eprint!("{e}");
                    return ExitCode::from(2);
                }
            };
            match &setup {
                AnySetup::D2(s) => s.note_other_sections("the SPH solid"),
                AnySetup::D3(s) => s.note_other_sections("the SPH solid"),
            }
            let result = match (&setup, &restart_from) {
                (AnySetup::D2(s), None) => run(s, &case, &out_dir(&out, s)),
                (AnySetup::D3(s), None) => run(s, &case, &out_dir(&out, s)),
                (AnySetup::D2(s), Some(arg)) => {
                    let dir = out_dir(&out, s);
                    resolve(arg, &dir).and_then(|c| restart(s, &case, &dir, &c))
                }
                (AnySetup::D3(s), Some(arg)) => {
                    let dir = out_dir(&out, s);
                    resolve(arg, &dir).and_then(|c| restart(s, &case, &dir, &c))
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
        Command::Participant(ParticipantArgs {
            case,
            run_id,
            out,
            set,
            restart,
        }) => {
            let setup = match prepare_ignoring(&case, &set, OTHER_SECTIONS) {
                Ok(s) => s,
                Err(e) => {
                    eprint!("{e}");
                    return ExitCode::from(2);
                }
            };
            match &setup {
                AnySetup::D2(s) => s.note_other_sections("the SPH solid"),
                AnySetup::D3(s) => s.note_other_sections("the SPH solid"),
            }
            let result = match &setup {
                AnySetup::D2(s) => run_participant(s, &case, &out, &run_id, restart.as_deref()),
                AnySetup::D3(s) => run_participant(s, &case, &out, &run_id, restart.as_deref()),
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
            case,
            sizes,
            steps,
            warmup,
            json,
        } => {
            let mut rows = Vec::new();
            println!("| case | dim | dx [m] | particles | steps/s | particle-steps/s | rotation iterations | threads |");
            println!("|---|---|---|---|---|---|---|---|");
            for n in sizes {
                match bench_case(&case, n, warmup, steps) {
                    Ok(r) => {
                        println!(
                            "| {} | {} | {:.3e} | {} | {:.1} | {:.3e} | {:.2} | {} |",
                            r.case,
                            r.dimension,
                            r.dx,
                            r.particles,
                            r.steps_per_second,
                            r.particle_steps_per_second,
                            r.mean_rotation_iterations,
                            r.threads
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

/// The checkpoint `--restart ARG` names.
fn resolve(arg: &str, out: &Path) -> anyhow::Result<PathBuf> {
    Ok(solid_solver::checkpoint::resolve(arg, out)?)
}

fn print_check<const D: usize>(path: &Path, s: &Setup<D>) {
    let p = &s.params;
    let m = &p.material;
    let clamped = s.clamped.iter().filter(|c| **c).count();
    println!("{}: case `{}` is valid", path.display(), s.case.name);
    println!("  dimension          {D}");
    println!("  particles          {} ({clamped} clamped)", s.x0.len());
    println!("  dx                 {} m", p.dx);
    println!("  h                  {:.6e} m", p.h());
    println!(
        "  material           rho {} kg/m^3, E {:.4e} Pa, nu {:.4}, K {:.4e} Pa, G {:.4e} Pa",
        m.density, m.youngs_modulus, m.poisson_ratio, m.bulk_modulus, m.shear_modulus
    );
    println!("  c_s                {:.4} m/s", m.sound_speed());
    println!("  first dt           {:.4e} s", p.stable_dt(0.0));
    for pr in &s.probes {
        println!(
            "  probe {:<12} particle {} at {:?}",
            pr.name,
            pr.particle,
            &s.x0[pr.particle].as_slice()[..D]
        );
    }
    println!(
        "\n# resolved case\n{}",
        toml::to_string_pretty(&s.case).unwrap_or_default()
    );
}

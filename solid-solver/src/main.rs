//! `solid-solver`: run, check or benchmark a solid case.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use solid_core::cli::{run_command, write_json, AnyDim, SolidApp, SolidCommand};
use solid_solver::bench::bench_case;
use solid_solver::participant::run_participant;
use solid_solver::run::{out_dir, restart, run};
use solid_solver::setup::{prepare_ignoring, Setup};
use spillway_infra::case::CaseError;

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
    #[command(flatten)]
    Solid(SolidCommand),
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

/// The SPH solid behind the shared commands.
struct Sph;

impl SolidApp for Sph {
    type Setup<const D: usize> = Setup<D>;

    fn prepare(
        case: &Path,
        set: &[String],
        ignore: &[&str],
    ) -> Result<AnyDim<Setup<2>, Setup<3>>, CaseError> {
        prepare_ignoring(case, set, ignore)
    }

    fn run<const D: usize>(
        s: &Setup<D>,
        case: &Path,
        out: &Option<PathBuf>,
        from: Option<&str>,
    ) -> anyhow::Result<()> {
        s.note_other_sections("the SPH solid");
        let dir = out_dir(out, s);
        match from {
            None => run(s, case, &dir).map(|_| ()),
            Some(arg) => {
                let c = solid_solver::checkpoint::resolve(arg, &dir)?;
                restart(s, case, &dir, &c).map(|_| ())
            }
        }
    }

    fn participant<const D: usize>(
        s: &Setup<D>,
        case: &Path,
        out: &Path,
        run_id: &str,
        restart: Option<&Path>,
    ) -> anyhow::Result<()> {
        s.note_other_sections("the SPH solid");
        run_participant(s, case, out, run_id, restart)
    }

    fn check<const D: usize>(s: &Setup<D>, case: &Path, _participant: bool) -> ExitCode {
        print_check(case, s);
        ExitCode::SUCCESS
    }
}

fn main() -> ExitCode {
    spillway_infra::cli::init_logging();
    let cli = Cli::parse();
    spillway_infra::cli::on_worker(move || dispatch(cli))
}

fn dispatch(cli: Cli) -> ExitCode {
    match cli.command {
        Command::Solid(c) => run_command::<Sph>(c),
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
            write_json(&rows, &json)
        }
    }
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
    println!("  shapes");
    for sh in &s.produced {
        println!("    {sh}");
    }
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

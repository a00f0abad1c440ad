//! `fem-solid`: run, check or benchmark a solid case with finite elements, or take part in a coupled run.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use fem_solid::bench::bench_case;
use fem_solid::participant::run_participant;
use fem_solid::run::{out_dir, run};
use fem_solid::setup::{prepare, FemSetup};
use solid_core::cli::{run_command, write_json, AnyDim, SolidApp, SolidCommand};
use spillway_infra::case::CaseError;

#[derive(Parser)]
#[command(
    name = "fem-solid",
    version,
    about = "Spillway's finite-element elastic solid (implicit, total Lagrangian)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    #[command(flatten)]
    Solid(SolidCommand),
    /// Measure implicit steps per second at several element sizes.
    Bench {
        /// Case to scale.
        #[arg(long, default_value = "cases/oscillating_plate_2d.toml")]
        case: PathBuf,
        /// Element sizes, m (comma separated).
        #[arg(long, value_delimiter = ',', default_value = "0.01,0.005,0.0025")]
        sizes: Vec<f64>,
        /// Override any case key.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Timed steps per size.
        #[arg(long, default_value_t = 100)]
        steps: u64,
        /// Untimed steps first.
        #[arg(long, default_value_t = 5)]
        warmup: u64,
        /// Also write the rows as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

/// The finite-element solid behind the shared commands.
struct Fem;

impl SolidApp for Fem {
    type Setup<const D: usize> = FemSetup<D>;

    fn prepare(
        case: &Path,
        set: &[String],
        ignore: &[&str],
    ) -> Result<AnyDim<FemSetup<2>, FemSetup<3>>, CaseError> {
        prepare(case, set, ignore)
    }

    fn run<const D: usize>(
        s: &FemSetup<D>,
        case: &Path,
        out: &Option<PathBuf>,
        restart: Option<&str>,
    ) -> anyhow::Result<()> {
        let dir = out_dir(out, s);
        let from = match restart {
            Some(arg) => Some(fem_solid::checkpoint::resolve(arg, &dir)?),
            None => None,
        };
        run(s, case, &dir, from.as_deref()).map(|_| ())
    }

    fn participant<const D: usize>(
        s: &FemSetup<D>,
        case: &Path,
        out: &Path,
        run_id: &str,
        restart: Option<&Path>,
    ) -> anyhow::Result<()> {
        run_participant(s, case, out, run_id, restart)
    }

    fn check<const D: usize>(s: &FemSetup<D>, case: &Path, participant: bool) -> ExitCode {
        print_check(case, s, participant)
    }
}

fn main() -> ExitCode {
    spillway_infra::cli::init_logging();
    faer::set_global_parallelism(faer::Par::Seq);
    let cli = Cli::parse();
    spillway_infra::cli::on_worker(move || dispatch(cli))
}

fn dispatch(cli: Cli) -> ExitCode {
    let fail = |e: anyhow::Error| {
        eprintln!("error: {e:#}");
        ExitCode::FAILURE
    };
    match cli.command {
        Command::Solid(c) => run_command::<Fem>(c),
        Command::Bench {
            case,
            sizes,
            set,
            steps,
            warmup,
            json,
        } => {
            let mut rows = Vec::new();
            println!("| case | dim | order | element size [m] | elements | free dofs | dt [s] | steps/s | Newton/step | threads |");
            println!("|---|---|---|---|---|---|---|---|---|---|");
            for h in sizes {
                match bench_case(&case, h, &set, warmup, steps) {
                    Ok(r) => {
                        println!(
                            "| {} | {} | {} | {:.3e} | {} | {} | {:.2e} | {:.1} | {:.2} | {} |",
                            r.case,
                            r.dimension,
                            r.order,
                            r.element_size,
                            r.elements,
                            r.free_dofs,
                            r.time_step,
                            r.steps_per_second,
                            r.newton_mean,
                            r.threads
                        );
                        rows.push(r);
                    }
                    Err(e) => return fail(e),
                }
            }
            write_json(&rows, &json)
        }
    }
}

fn print_check<const D: usize>(
    path: &std::path::Path,
    s: &FemSetup<D>,
    participant: bool,
) -> ExitCode {
    let m = &s.mesh;
    let f = &s.fem;
    println!(
        "{}: case `{}` is valid for fem-solid",
        path.display(),
        s.base.case.name
    );
    println!("  dimension          {D}");
    println!(
        "  mesh               {} elements of order {} ({} nodes, {} clamped), element size {} m",
        m.elements.len(),
        f.order.unwrap(),
        m.nodes.len(),
        m.fixed.iter().filter(|x| **x).count(),
        f.element_size.unwrap()
    );
    println!("  shapes (the interface lattice at solid.dx)");
    for sh in &s.base.produced {
        println!("    {sh}");
    }
    // where each clamp holds the mesh (its box's edges are mesh lines)
    let tol = 1e-6 * m.min_size();
    for (i, c) in s.base.case.solid.clamps.iter().flatten().enumerate() {
        let held: Vec<_> = m
            .nodes
            .iter()
            .filter(|x| (0..D).all(|d| x[d] >= c.min[d] - tol && x[d] <= c.max[d] + tol))
            .collect();
        let range: Vec<String> = (0..D)
            .map(|d| {
                let lo = held.iter().map(|x| x[d]).fold(f64::INFINITY, f64::min);
                let hi = held.iter().map(|x| x[d]).fold(f64::NEG_INFINITY, f64::max);
                format!("{} {lo:.6}..{hi:.6} m", ["x", "y", "z"][d])
            })
            .collect();
        println!(
            "  clamp [{i}]          {} nodes held, {}",
            held.len(),
            range.join(", ")
        );
    }
    println!("  law                {:?}", f.law.unwrap());
    let mat = &s.base.material;
    println!(
        "  material           rho {} kg/m^3, E {:.4e} Pa, nu {:.4}",
        mat.density, mat.youngs_modulus, mat.poisson_ratio
    );
    println!(
        "  Newmark            beta {}, gamma {}; standalone step {} s",
        f.newmark_beta.unwrap(),
        f.newmark_gamma.unwrap(),
        f.time_step.unwrap()
    );
    if participant {
        match s.interface_points() {
            Ok((p, _)) => println!(
                "  interface          {} points at spacing {} m",
                p.len(),
                f.interface_spacing.unwrap()
            ),
            Err(e) => {
                eprintln!("error: {e:#}");
                return ExitCode::from(2);
            }
        }
    }
    for p in &s.probes {
        println!(
            "  probe {:<12} at {:?}",
            p.name,
            &p.at.x0[0].as_slice()[..D]
        );
    }
    for k in &s.not_applying {
        println!("  not applying       {k} (the SPH solid's)");
    }
    ExitCode::SUCCESS
}

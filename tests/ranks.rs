//! `fluid-solver run --ranks N`: the CPU fluid split among ranks (threads of one process, the
//! decomposition of an MPI run; docs/ranks.md), through the real binary.
//! * The 2D dam break at dx = 4 mm to 0.1 s on 1 and 3 ranks writes the same bytes: probes.csv and
//!   every particle output (the sums run in the same order on any rank count).
//! * A checkpoint of a run on 2 ranks, restarted on 3, continues with the bits of the uninterrupted run
//!   on 1 rank (the decomposition is not part of the state).
//! * With `--pieces`, each particle output is one VTU piece per rank and a `.pvtu` naming them (in the
//!   PVD); together the pieces hold every particle of the one-rank output once, with its values.
//! * Moving walls (the flap wave maker) on 1 and 3 ranks: the same bytes, and a restart from 2 ranks
//!   onto 3 continues them.
//! * The fluid participant of a coupled run on ranks (`fluid-solver participant --ranks N`, through
//!   `coupling.fluid_args`): the coarse rubber gate's tip on 3 ranks follows the one-rank fluid's
//!   within 1e-4 of its largest displacement; the implicit gate on 1 rank, and on 2 ranks restarted
//!   on 3, writes the same bytes (every repeated iteration starts from each rank's snapshot).
//! * What the ranks cannot run is refused before anything is written (exit code 2, the key or the
//!   cause named): `mpirun` of a build without the `mpi` feature, an option the exchange does not
//!   carry, the GPU backend, no ranks; a launcher (`coupling.fluid_launcher`) that is empty, not
//!   found or not executable.

use std::path::{Path, PathBuf};
use std::process::Command;

use spillway_tests::*;

fn run(out: &Path, extra: &[&str]) {
    let o = Command::new(binary("fluid-solver"))
        .args([
            "run",
            case("dam_break_2d.toml").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--set",
            "fluid.dx=0.004",
            "--checkpoint-every",
            "0.05",
        ])
        .args(extra)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn ranks_write_the_bytes_of_one_rank_and_restart_on_another_count() {
    let tmp = tempfile::tempdir().unwrap();
    let (one, three, restarted) = (
        tmp.path().join("1"),
        tmp.path().join("3"),
        tmp.path().join("2-3"),
    );
    run(&one, &["--end-time", "0.1", "--ranks", "1"]);
    run(&three, &["--end-time", "0.1", "--ranks", "3"]);
    run(&restarted, &["--end-time", "0.05", "--ranks", "2"]);
    run(
        &restarted,
        &["--end-time", "0.1", "--ranks", "3", "--restart", "latest"],
    );
    assert_eq!(
        pvd_files(&one.join("fluid.pvd")).len(),
        11,
        "outputs every 0.01 s"
    );
    let pieces = tmp.path().join("pieces");
    run(&pieces, &["--end-time", "0.1", "--ranks", "3", "--pieces"]);
    same_particles_in_pieces(&one, &pieces, 3);
    // restarted from its first checkpoint (0.05 s) on 2 ranks: the outputs after it are rewritten
    // in 2 pieces, and the third pieces of the first run are gone with them
    let first = std::fs::read_dir(pieces.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .min()
        .unwrap();
    let first = first.to_str().unwrap();
    run(
        &pieces,
        &[
            "--end-time",
            "0.1",
            "--ranks",
            "2",
            "--pieces",
            "--restart",
            first,
        ],
    );
    let pvtus = pvd_files(&pieces.join("fluid.pvd"));
    assert_eq!(pvtus.len(), 11);
    for (k, p) in pvtus.iter().enumerate() {
        let named = spillway_infra::io::vtu::read_pvtu_pieces(p).unwrap();
        let stem = p.file_stem().unwrap().to_str().unwrap();
        let mut on_disk: Vec<PathBuf> = std::fs::read_dir(p.parent().unwrap())
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|f| {
                let name = f.file_name().unwrap().to_str().unwrap();
                name.starts_with(&format!("{stem}_r")) && name.ends_with(".vtu")
            })
            .collect();
        on_disk.sort();
        let mut named: Vec<PathBuf> = named.iter().map(|n| p.parent().unwrap().join(n)).collect();
        named.sort();
        assert_eq!(named.len(), if k <= 5 { 3 } else { 2 }, "{}", p.display());
        assert_eq!(on_disk, named, "{}: pieces on disk", p.display());
    }
    for other in [&three, &restarted] {
        same_outputs(&one, other);
        let s = read_summary(other);
        assert_eq!(s["status"], "completed");
        assert_eq!(s["steps"], read_summary(&one)["steps"]);
    }
    assert!(read_summary(&three)["backend"]
        .as_str()
        .unwrap()
        .contains("3 ranks"));
}

#[test]
fn moving_walls_on_ranks_write_the_bytes_of_one_rank() {
    let tmp = tempfile::tempdir().unwrap();
    let flap = case("flap_2d.toml");
    let run = |out: &Path, extra: &[&str]| {
        let o = Command::new(binary("fluid-solver"))
            .args([
                "run",
                flap.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .args(["--checkpoint-every", "0.03"])
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    let (one, three, restarted) = (
        tmp.path().join("1"),
        tmp.path().join("3"),
        tmp.path().join("2-3"),
    );
    run(&one, &["--ranks", "1"]);
    run(&three, &["--ranks", "3"]);
    run(&restarted, &["--ranks", "2", "--end-time", "0.03"]);
    run(&restarted, &["--ranks", "3", "--restart", "latest"]);
    assert_eq!(
        pvd_files(&one.join("fluid.pvd")).len(),
        4,
        "outputs every 0.02 s to 0.06 s"
    );
    for other in [&three, &restarted] {
        same_outputs(&one, other);
    }
}

/// Every particle output of the run in `pieces` is a `.pvtu` of `ranks` pieces, which together hold
/// the particles of the run in `one`'s output of the same time, each once, with the same position,
/// velocity, pressure and density (by kind and id; the pieces hold them in the ranks' order).
fn same_particles_in_pieces(one: &Path, pieces: &Path, ranks: usize) {
    use spillway_infra::io::vtu::{read_f32_array, read_pvtu_pieces, read_u32_array};
    type Particle = (u32, u32, Vec<u32>);
    // (kind, id) -> the bits of position, velocity, pressure, density
    let particles = |files: &[PathBuf]| -> Vec<Particle> {
        let mut all = Vec::new();
        for f in files {
            let (id, kind) = (
                read_u32_array(f, "id").unwrap(),
                read_u32_array(f, "kind").unwrap(),
            );
            let arrays: Vec<(Vec<f32>, usize)> = [
                ("Points", 3),
                ("velocity", 3),
                ("pressure", 1),
                ("density", 1),
            ]
            .iter()
            .map(|(name, c)| (read_f32_array(f, name).unwrap(), *c))
            .collect();
            for i in 0..id.len() {
                let bits = arrays
                    .iter()
                    .flat_map(|(a, c)| a[c * i..c * (i + 1)].iter().map(|x| x.to_bits()))
                    .collect();
                all.push((kind[i], id[i], bits));
            }
        }
        all.sort();
        all
    };
    let (base, outputs) = (
        pvd_files(&one.join("fluid.pvd")),
        pvd_files(&pieces.join("fluid.pvd")),
    );
    assert_eq!(outputs.len(), base.len(), "outputs");
    for (b, p) in base.iter().zip(&outputs) {
        assert_eq!(p.extension().unwrap(), "pvtu", "{}", p.display());
        let files: Vec<PathBuf> = read_pvtu_pieces(p)
            .unwrap()
            .iter()
            .map(|n| p.parent().unwrap().join(n))
            .collect();
        assert_eq!(files.len(), ranks, "{}: pieces", p.display());
        let (want, got) = (particles(std::slice::from_ref(b)), particles(&files));
        assert_eq!(got.len(), want.len(), "{}: particles", p.display());
        assert!(got == want, "{}: the pieces' particles differ", p.display());
    }
}

/// `probes.csv` and every particle output of the run in `other` are the bytes of the run in `one`.
fn same_outputs(one: &Path, other: &Path) {
    let text = |d: &Path| std::fs::read_to_string(d.join("probes.csv")).unwrap();
    assert!(
        text(one) == text(other),
        "{}: probes differ:\n{}\n{}",
        other.display(),
        text(one),
        text(other)
    );
    let (base, files) = (
        pvd_files(&one.join("fluid.pvd")),
        pvd_files(&other.join("fluid.pvd")),
    );
    assert_eq!(files.len(), base.len(), "{}: outputs", other.display());
    for (x, y) in base.iter().zip(&files) {
        assert!(
            std::fs::read(x).unwrap() == std::fs::read(y).unwrap(),
            "{} differs",
            y.display()
        );
    }
}

#[test]
fn what_ranks_cannot_run_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let dam = case("dam_break_2d.toml");
    let (dam, o) = (dam.to_str().unwrap(), out.to_str().unwrap());
    for (args, want) in [
        (
            vec![
                "run",
                dam,
                "--out",
                o,
                "--ranks",
                "2",
                "--set",
                "fluid.numerics.density=\"continuity\"",
            ],
            vec![
                "fluid.numerics.density",
                "continuity",
                "not supported on ranks",
            ],
        ),
        (
            vec!["run", dam, "--out", o, "--ranks", "2", "--backend", "gpu"],
            vec!["CPU backend"],
        ),
        (
            vec!["run", dam, "--out", o, "--ranks", "0"],
            vec!["--ranks must be at least 1"],
        ),
        (
            vec!["run", dam, "--out", o, "--pieces"],
            vec!["--pieces", "--ranks N"],
        ),
    ] {
        assert_refused("fluid-solver", &args, &want);
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
    // started by mpirun (Open MPI's environment) without the mpi feature
    let o2 = Command::new(binary("fluid-solver"))
        .args(["run", dam, "--out", o])
        .env("OMPI_COMM_WORLD_SIZE", "2")
        .env("OMPI_COMM_WORLD_RANK", "0")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o2.stderr);
    assert_eq!(o2.status.code(), Some(2), "{err}");
    assert!(
        err.contains("built without MPI") && err.contains("--features mpi"),
        "{err}"
    );
    assert!(!out.exists());
    // a coupled run's launcher that names no program, one that does not exist, or a file that
    // may not be executed
    let gate = case("rubber_gate_2d.toml");
    let gate = gate.to_str().unwrap();
    let plain = tmp.path().join("launcher.sh");
    std::fs::write(&plain, "#!/bin/sh\nexec \"$@\"\n").unwrap();
    let plain_list = format!("[\"{}\"]", plain.display());
    for (launcher, want) in [
        (
            "[]",
            vec![
                "coupling.fluid_launcher",
                "must name the launcher's program",
            ],
        ),
        (
            "[\"no-such-launcher-here\", \"-np\", \"2\"]",
            vec!["no-such-launcher-here", "coupling.fluid_launcher"],
        ),
        (
            plain_list.as_str(),
            vec!["coupling.fluid_launcher", "lacks the execute permission"],
        ),
    ] {
        let set = format!("coupling.fluid_launcher={launcher}");
        let err = assert_refused(
            "coupler",
            &[
                "run",
                gate,
                "--out",
                o,
                "--set",
                &set,
                "--end-time",
                "0.001",
            ],
            &want,
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// Runs the coupled rubber gate into `out` with `extra`; asserts it completed.
fn gate(out: &Path, extra: &[&str]) {
    let o = Command::new(binary("coupler"))
        .arg("run")
        .arg(case("rubber_gate_2d.toml"))
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "coupler {extra:?} failed ({}):\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(read_summary(out)["status"], "completed");
}

/// Source: the one-rank fluid (the CPU backend without ranks) of the shared coarse gate of
/// `coupled_gate.rs` (1.25 mm, serial-explicit, to 0.2 s), read to 0.02 s. The fluid participant on 3
/// ranks gives the gate tip's horizontal displacement of that run within 1e-4 of its largest value
/// (the bound for round-off: the ranks sum in (cell, id) order, the plain backend in the order
/// of its last sort, so the two part by round-off; measured 3.3e-5, and the tip's vertical
/// displacement within 1.6e-4 of its largest value, the force on the gate, a sum of noisy pressures,
/// within 1.4% of its largest). Ranks against ranks are the same bits (below).
#[test]
fn coupled_gate_on_three_ranks_follows_the_one_rank_fluid() {
    let plain = crate::coupled_gate::coarse_explicit_gate();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ranks");
    gate(
        &out,
        &[
            "--set",
            "fluid.dx=0.00125",
            "--set",
            "solid.dx=0.00125",
            "--end-time",
            "0.02",
            "--set",
            "coupling.fluid_args=[\"--ranks\", \"3\"]",
        ],
    );
    let fluid = read_summary(&out.join("fluid"));
    assert!(
        fluid["backend"]
            .as_str()
            .unwrap()
            .starts_with("cpu on 3 ranks"),
        "{fluid}"
    );
    let (h, rows) = read_probes(&out);
    let (hp, plain_rows) = read_probes(&plain);
    assert_eq!(h, hp);
    let k = h.iter().position(|c| c == "gate_tip_dx").unwrap();
    assert!(rows.len() > 10, "{} probe rows", rows.len());
    let largest = rows.iter().map(|r| r[k].abs()).fold(0.0, f64::max);
    assert!(largest > 1e-3, "the gate moved {largest} m by 0.02 s");
    let mut worst: f64 = 0.0;
    for (r, p) in rows.iter().zip(&plain_rows) {
        assert_eq!(r[0], p[0], "probe times");
        worst = worst.max((r[k] - p[k]).abs());
    }
    eprintln!(
        "coupled gate on 3 ranks to 0.02 s: tip dx within {worst:.3e} m of the one-rank fluid's \
         (largest {largest:.3e} m)"
    );
    assert!(
        worst < 1e-4 * largest,
        "tip dx {worst:.3e} m from the one-rank fluid's (bound {:.3e} m)",
        1e-4 * largest
    );
}

/// The implicit gate (serial-implicit with IQN-ILS, a window of four fluid steps, at 2.5 mm as
/// `coupled_restart.rs`) with the fluid on ranks: on 1 rank to 0.02 s; on 2 ranks to 0.01 s, restarted
/// from its checkpoint on 3 ranks to 0.02 s, the fluid started through a launcher
/// (`coupling.fluid_launcher = ["env"]`, a program that runs the rest of its command line, as
/// `mpirun` does). The merged probes, both participants' probes and every fluid particle output are
/// the same bytes: windows repeated from each rank's snapshot, a restart on another rank count and
/// the launcher change nothing.
#[test]
fn implicit_gate_on_ranks_restarts_on_another_count_with_the_same_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let (one, other) = (tmp.path().join("1"), tmp.path().join("2-3"));
    let common = [
        "--set",
        "fluid.dx=0.0025",
        "--set",
        "solid.dx=0.0025",
        "--set",
        "coupling.scheme=\"serial-implicit\"",
        "--set",
        "coupling.time_window=1.25e-4",
        "--checkpoint-every",
        "0.01",
    ];
    let with = |extra: &[&'static str]| -> Vec<&'static str> {
        common.iter().chain(extra).copied().collect()
    };
    gate(
        &one,
        &with(&[
            "--end-time",
            "0.02",
            "--set",
            "coupling.fluid_args=[\"--ranks\", \"1\"]",
        ]),
    );
    gate(
        &other,
        &with(&[
            "--end-time",
            "0.01",
            "--set",
            "coupling.fluid_args=[\"--ranks\", \"2\"]",
        ]),
    );
    gate(
        &other,
        &with(&[
            "--end-time",
            "0.02",
            "--restart",
            "latest",
            "--set",
            "coupling.fluid_args=[\"--ranks\", \"3\"]",
            "--set",
            "coupling.fluid_launcher=[\"env\"]",
        ]),
    );
    let s = read_summary(&one);
    let it = &s["iterations"];
    assert!(
        it["total"].as_u64().unwrap() > it["windows"].as_u64().unwrap(),
        "no window was repeated: {it}"
    );
    assert!(read_summary(&other)["restarted_from"].is_object());
    assert!(read_summary(&other.join("fluid"))["backend"]
        .as_str()
        .unwrap()
        .starts_with("cpu on 3 ranks"));
    for f in ["probes.csv", "solid/probes.csv"] {
        assert!(
            std::fs::read(one.join(f)).unwrap() == std::fs::read(other.join(f)).unwrap(),
            "{f} differs"
        );
    }
    same_outputs(&one.join("fluid"), &other.join("fluid"));
}

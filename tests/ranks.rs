//! `fluid-solver run --ranks N`: the CPU fluid split among ranks (threads of one process, the
//! decomposition of an MPI run; docs/ranks.md), through the real binary.
//! * The 2D dam break at dx = 4 mm to 0.1 s on 1 and 3 ranks writes the same bytes: probes.csv and
//!   every particle output (the sums run in the same order on any rank count).
//! * A checkpoint of a run on 2 ranks, restarted on 3, continues with the bits of the uninterrupted run
//!   on 1 rank (the decomposition is not part of the state).
//! * Moving walls (the flap wave maker) on 1 and 3 ranks: the same bytes, and a restart from 2 ranks
//!   onto 3 continues them.
//! * What the ranks cannot run is refused before anything is written (exit code 2, the key or the
//!   cause named): `mpirun` of a build without the `mpi` feature, an option the exchange does not
//!   carry, the GPU backend, no ranks.

use std::path::Path;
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
}

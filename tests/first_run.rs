//! What a new user meets first, through every binary: a case too large for the machine is refused from
//! its keys, before anything is allocated (a located error naming the key, the particle count and the
//! memory, exit code 2, no panic, no abort, no output folder); `SPILLWAY_MAX_MEMORY` moves the limit;
//! and a missing table is one error with a hint, not one per key it should have held.

use std::path::Path;
use std::process::{Command, Output};

use spillway_tests::{binary, case};

/// Runs `bin args` (with `env` set) and checks the refusal contract: exit code 2, no panic, abort or
/// backtrace, and no output folder `out`. Returns stderr.
fn refused(bin: &str, args: &[&str], env: &[(&str, &str)], out: &Path) -> String {
    let mut cmd = Command::new(binary(bin));
    cmd.args(args).env_remove("SPILLWAY_MAX_MEMORY");
    for (k, v) in env {
        cmd.env(k, v);
    }
    let o: Output = cmd.output().expect("spawn");
    let err = String::from_utf8_lossy(&o.stderr).to_string() + &String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(2), "{bin} {args:?}:\n{err}");
    for bad in [
        "panicked",
        "memory allocation",
        "backtrace",
        "RUST_BACKTRACE",
    ] {
        assert!(!err.contains(bad), "{bin} {args:?} printed `{bad}`:\n{err}");
    }
    assert!(!out.exists(), "{bin} {args:?} created {}", out.display());
    err
}

/// A refusal for size: names the key, a particle count, the memory and the way around it.
fn assert_too_big(err: &str, key: &str, what: &str) {
    assert!(err.contains(&format!("key `{key}`")), "names {key}:\n{err}");
    assert!(err.contains(what), "names the {what}:\n{err}");
    assert!(err.contains("would need about"), "says the memory:\n{err}");
    assert!(
        err.contains("SPILLWAY_MAX_MEMORY"),
        "says how to go on:\n{err}"
    );
}

#[test]
fn a_huge_fluid_case_is_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let c = case("dam_break_2d.toml");
    let c = c.to_str().unwrap();
    let o = out.to_str().unwrap();
    // 0.146 m x 0.292 m at 1 nm is 4.3e16 fluid particles (the 1.6e18-byte abort).
    for args in [
        vec!["run", c, "--out", o, "--set", "fluid.dx=1e-9"],
        vec!["check", c, "--set", "fluid.dx=1e-9"],
    ] {
        let err = refused("fluid-solver", &args, &[], &out);
        assert_too_big(&err, "fluid.dx", "fluid and wall particles");
        assert!(err.contains("4.26e16") || err.contains("4.27e16"), "{err}");
    }
    // 3D overflows any integer count: still a clean refusal.
    let c3 = case("dam_break_3d.toml");
    let err = refused(
        "fluid-solver",
        &["check", c3.to_str().unwrap(), "--set", "fluid.dx=1e-9"],
        &[],
        &out,
    );
    assert_too_big(&err, "fluid.dx", "fluid and wall particles");
}

#[test]
fn a_huge_solid_case_is_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let c = case("oscillating_plate_2d.toml");
    let c = c.to_str().unwrap();
    let o = out.to_str().unwrap();
    for args in [
        vec!["run", c, "--out", o, "--set", "solid.dx=1e-9"],
        vec!["check", c, "--set", "solid.dx=1e-9"],
    ] {
        let err = refused("solid-solver", &args, &[], &out);
        assert_too_big(&err, "solid.dx", "solid particles");
    }
}

#[test]
fn a_huge_coupled_case_is_refused_by_check_and_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let c = case("rubber_gate_2d.toml");
    let c = c.to_str().unwrap();
    let o = out.to_str().unwrap();
    // The coupler checks both participants before spawning anything; each side's refusal is shown.
    for (key, what) in [
        ("fluid.dx", "fluid and wall particles"),
        ("solid.dx", "solid particles"),
    ] {
        let set = format!("{key}=1e-9");
        for args in [
            vec!["check", c, "--set", &set],
            vec!["run", c, "--out", o, "--set", &set],
        ] {
            let err = refused("coupler", &args, &[], &out);
            assert_too_big(&err, key, what);
        }
    }
}

#[test]
fn the_fake_solid_refuses_a_huge_plate_too() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let case_file = dir.path().join("plate.toml");
    std::fs::write(
        &case_file,
        "name = \"p\"\ndimension = 2\nend_time = 0.01\noutput_interval = 0.01\n\
         [solid]\ndx = 1e-9\n[[solid.blocks]]\nmin = [0.0, 0.0]\nmax = [1.0, 1.0]\n",
    )
    .unwrap();
    let err = refused(
        "fake-solid",
        &["check", case_file.to_str().unwrap()],
        &[],
        &out,
    );
    assert_too_big(&err, "solid.dx", "interface particles");
}

/// `SPILLWAY_MAX_MEMORY` is the limit when set: a small case is refused under 1 MiB and accepted
/// under 64 GiB (more than this machine may have: the option is for bigger machines); a bad value is
/// a located error.
#[test]
fn the_memory_limit_can_be_set() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let c = case("hydrostatic_2d.toml");
    let c = c.to_str().unwrap();
    let err = refused(
        "fluid-solver",
        &["check", c],
        &[("SPILLWAY_MAX_MEMORY", "0.001")],
        &out,
    );
    assert_too_big(&err, "fluid.dx", "fluid and wall particles");
    assert!(err.contains("SPILLWAY_MAX_MEMORY=0.001 GiB"), "{err}");
    let err = refused(
        "fluid-solver",
        &["check", c],
        &[("SPILLWAY_MAX_MEMORY", "lots")],
        &out,
    );
    assert!(err.contains("not a memory size"), "{err}");
    let ok = Command::new(binary("fluid-solver"))
        .args(["check", c])
        .env("SPILLWAY_MAX_MEMORY", "64")
        .output()
        .unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
}

/// The number of errors a refusal reports (`N errors in the case`).
fn error_count(err: &str) -> usize {
    let line = err
        .lines()
        .find(|l| l.contains(" in the case"))
        .unwrap_or_else(|| panic!("no error count:\n{err}"));
    let words: Vec<&str> = line.split_whitespace().collect();
    let i = words
        .iter()
        .position(|w| w.starts_with("error"))
        .expect("`N error(s)`");
    words[i - 1].parse().unwrap()
}

#[test]
fn a_fluid_case_given_to_the_coupler_is_one_error_with_a_hint() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let c = case("dam_break_2d.toml");
    for sub in ["check", "run"] {
        let mut args = vec![sub, c.to_str().unwrap()];
        if sub == "run" {
            args.extend(["--out", out.to_str().unwrap()]);
        }
        let err = refused("coupler", &args, &[], &out);
        assert_eq!(error_count(&err), 1, "{err}");
        assert!(err.contains("missing table `[solid]`"), "{err}");
        assert!(err.contains("fluid-solver run"), "the hint:\n{err}");
        assert!(!err.contains("solid.dx"), "a cascade:\n{err}");
    }
}

#[test]
fn a_missing_table_does_not_cascade_in_the_solvers() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // The solid's case to the fluid solver: [fluid] missing, [solid] unknown, nothing about fluid keys.
    let plate = case("oscillating_plate_2d.toml");
    let err = refused(
        "fluid-solver",
        &["check", plate.to_str().unwrap()],
        &[],
        &out,
    );
    assert!(err.contains("missing table `[fluid]`"), "{err}");
    assert!(
        !err.contains("fluid.dx") && !err.contains("fluid.blocks"),
        "{err}"
    );
    assert_eq!(
        error_count(&err),
        2,
        "missing [fluid], unknown `solid`:\n{err}"
    );
    // And the other way round.
    let dam = case("dam_break_2d.toml");
    let err = refused("solid-solver", &["check", dam.to_str().unwrap()], &[], &out);
    assert!(err.contains("missing table `[solid]`"), "{err}");
    for key in ["solid.dx", "solid.density", "solid.blocks", "solid.youngs"] {
        assert!(!err.contains(key), "a cascade into {key}:\n{err}");
    }
    assert_eq!(
        error_count(&err),
        2,
        "missing [solid], unknown `fluid`:\n{err}"
    );
}

/// Both solvers, as participants, accept the whole coupled case, the fakes' sections included
/// (`docs/interface.md`: every participant ignores the other sections).
#[test]
fn participants_ignore_the_fakes_sections() {
    let c = case("rubber_gate_2d.toml");
    for bin in ["fluid-solver", "solid-solver"] {
        let o = Command::new(binary(bin))
            .args(["check", c.to_str().unwrap(), "--participant"])
            .args(["--set", "fake_fluid.stiffness=1.0"])
            .args(["--set", "fake_solid.motion=\"fixed\""])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{bin}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

//! The `fem-solid` binary on bad input: located errors, exit code 2, nothing written. (Being an
//! integration test of this package, it also makes `cargo test --workspace` build the binary the
//! end-to-end tests in `tests/` run.)

use std::process::Command;

fn check(case: &str) -> (i32, String) {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("case.toml");
    std::fs::write(&file, case).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_fem-solid"))
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .unwrap();
    assert!(
        !dir.path().join("out").exists(),
        "a refused case writes nothing"
    );
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

const HEAD: &str = "name = \"p\"\ndimension = 2\nend_time = 0.01\noutput_interval = 0.005\n\
[solid]\ndx = 0.001\ndensity = 1000.0\nyoungs_modulus = 1e6\npoisson_ratio = 0.3\n\
[[solid.blocks]]\nmin = [0.0, 0.0]\nmax = [0.1, 0.01]\n";

/// A probe outside the body, and a clamp box that holds no node of the mesh (one beyond the body: a
/// box inside it always holds nodes, the blocks being cut at its faces), are errors at their keys,
/// reported together (the SPH solid would take the nearest particle; an FE probe samples its point, so
/// the point must lie in the body).
#[test]
fn probe_outside_and_empty_clamp_are_located() {
    let case = format!(
        "{HEAD}[[solid.clamps]]\nmin = [0.15, 0.0]\nmax = [0.16, 0.01]\n\
         [[solid.probes]]\nname = \"tip\"\nkind = \"displacement\"\npoint = [0.2, 0.0]\ncomponent = \"y\"\n"
    );
    let (code, err) = check(&case);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("2 errors"), "{err}");
    assert!(
        err.contains("solid.probes[0].point") && err.contains("outside"),
        "{err}"
    );
    assert!(
        err.contains("solid.clamps[0]") && err.contains("holds no node"),
        "{err}"
    );
}

/// Touching blocks whose element grids do not meet (3 and 7 divisions of the common side at
/// element_size 0.03) are refused at the block, instead of a cracked mesh.
#[test]
fn nonconforming_blocks_are_refused() {
    let case = "name = \"p\"\ndimension = 2\nend_time = 0.01\noutput_interval = 0.005\n\
[solid]\ndx = 0.01\ndensity = 1000.0\nyoungs_modulus = 1e6\npoisson_ratio = 0.3\n\
[solid.fem]\nelement_size = 0.03\n\
[[solid.blocks]]\nmin = [0.0, 0.0]\nmax = [0.1, 0.1]\n\
[[solid.blocks]]\nmin = [0.1, 0.0]\nmax = [0.2, 0.2]\n";
    let (code, err) = check(case);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("solid.blocks[") && err.contains("do not meet"),
        "{err}"
    );
}

//! SIGTERM in the middle of a run: the solver stops at the next step, writes a last output and the
//! summary (status "interrupted"), exits non-zero, and the PVD lists only complete files.

use std::process::Command;
use std::time::{Duration, Instant};

use spillway_tests::*;

#[test]
fn sigterm_leaves_readable_outputs() {
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("db");
    let mut child = Command::new(binary("fluid-solver"))
        .args([
            "run",
            case("dam_break_2d.toml").to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ])
        .args(["--set", "fluid.dx=0.004", "--end-time", "5.0"])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Wait until a few outputs exist, then interrupt.
    let start = Instant::now();
    while pvd_len(&dir) < 3 {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no outputs appeared"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let status = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let code = child.wait().unwrap();
    assert!(!code.success(), "an interrupted run exits non-zero");
    let s = read_summary(&dir);
    let status = s["status"].as_str().unwrap();
    assert!(status.starts_with("interrupted"), "{status}");
    assert!(s["simulated_time"].as_f64().unwrap() < 5.0);
    let files = pvd_files(&dir.join("fluid.pvd"));
    for f in &files {
        let pts = spillway_infra::io::vtu::read_f32_array(f, "Points").unwrap();
        assert_eq!(pts.len() % 3, 0);
        assert!(!pts.is_empty());
    }
}

fn pvd_len(dir: &std::path::Path) -> usize {
    std::fs::read_to_string(dir.join("fluid.pvd"))
        .map(|t| t.matches("<DataSet").count())
        .unwrap_or(0)
}

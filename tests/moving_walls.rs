//! Moving walls (prescribed rigid motion of wall groups) in standalone fluid runs: an accelerated
//! tank against Newton's second law and Pascal's law with the effective gravity (vertical) and the
//! free-surface slope `a / g` (sideways), a restart through a moving flap bit-identical to the
//! uninterrupted run, the GPU backend against the CPU with moving walls, and bad motions refused as
//! located errors. The paper-resolution numbers are in `docs/validation/moving_walls.md`.

use std::path::Path;

use spillway_tests::*;

fn run(case_file: &str, out: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "run",
        case(case_file).to_str().unwrap().to_string().leak() as &str,
        "--out",
        out.to_str().unwrap().to_string().leak(),
    ];
    args.extend_from_slice(extra);
    run_ok("fluid-solver", &args);
    read_summary(out)
}

/// Mean of column `k` over `t0 <= t <= t1`.
fn mean_between(rows: &[Vec<f64>], k: usize, t0: f64, t1: f64) -> f64 {
    let v: Vec<f64> = rows
        .iter()
        .filter(|r| r[0] >= t0 - 1e-9 && r[0] <= t1 + 1e-9)
        .map(|r| r[k])
        .collect();
    assert!(v.len() > 10, "{} samples in [{t0}, {t1}]", v.len());
    v.iter().sum::<f64>() / v.len() as f64
}

/// `cases/accelerated_tank_2d.toml` at 5 mm: the tank and its water at rest, then accelerated upward
/// at a = g/2. Newton: the water's load on the tank is `-m g` at rest and `-m (g + a)` accelerated, `m`
/// the water's mass (the load is the exact opposite of the wall terms of the water's momentum, so the
/// time mean differs from it only by the water's mean momentum change: measured +0.02% and +0.01% at
/// 5 mm, within 0.02% at 2.5 and 1.25 mm); bound 0.5%, the spread of the instantaneous load at rest.
/// Pascal with the effective gravity `g + a`: the pressure 10 mm above the floor, moving with the
/// tank, grows by `(g + a) / g = 1.5` (measured -0.92% at 5 mm, -0.41% at 2.5 mm, -0.53% at 1.25 mm:
/// the residual acoustic ringing of the ramp); bound 2%. The ratio cancels the fluid's own bias at rest
/// (+2.5-3.2% here, issue 23).
#[test]
fn vertically_accelerated_tank_loads_m_times_g_plus_a() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("acc");
    let s = run(
        "accelerated_tank_2d.toml",
        &out,
        &["--set", "fluid.dx=0.005"],
    );
    assert_eq!(s["status"], "completed");
    let (header, rows) = read_probes(&out);
    assert_eq!(header, ["t", "f_tank_y", "p_bottom", "eta_mid"]);
    let m = s["fluid_particles"].as_f64().unwrap() * s["particle_mass"].as_f64().unwrap();
    let (g, a) = (9.81, 4.905);
    let f_rest = mean_between(&rows, 1, 0.8, 1.0);
    let f_acc = mean_between(&rows, 1, 1.4, 1.6);
    let p_rest = mean_between(&rows, 2, 0.8, 1.0);
    let p_acc = mean_between(&rows, 2, 1.4, 1.6);
    let e_rest = f_rest / (-m * g) - 1.0;
    let e_acc = f_acc / (-m * (g + a)) - 1.0;
    let e_p = p_acc / p_rest / ((g + a) / g) - 1.0;
    eprintln!(
        "accelerated tank: load at rest {f_rest:.3} N/m vs {:.3} ({:+.3}%), accelerated {f_acc:.3} vs {:.3} ({:+.3}%); pressure {p_rest:.1} -> {p_acc:.1} Pa, ratio {:.4} vs 1.5 ({:+.2}%)",
        -m * g,
        100.0 * e_rest,
        -m * (g + a),
        100.0 * e_acc,
        p_acc / p_rest,
        100.0 * e_p
    );
    assert!(e_rest.abs() < 5e-3, "load at rest {:+.3}%", 100.0 * e_rest);
    assert!(
        e_acc.abs() < 5e-3,
        "load accelerated {:+.3}%",
        100.0 * e_acc
    );
    assert!(e_p.abs() < 2e-2, "pressure ratio {:+.2}%", 100.0 * e_p);
    // the water rose with the tank: the surface, 0.1 m at rest, is 0.1 m + the tank's displacement
    // (0.6180 m at t = 1.6 s from the motion's closed form) within a spacing
    let eta_end = rows.last().unwrap()[3];
    assert!(
        (eta_end - (0.0995 + 0.61803)).abs() < 0.005,
        "surface at {eta_end} m"
    );
    assert_eq!(s["particles_outside_domain"], 0);
}

/// `cases/sloshing_tank_2d.toml` at 5 mm: accelerated sideways at a = g/10 after a 1 s smoothstep
/// ramp. Newton: the load on the tank is `-m a` (measured +0.01% at 5 mm, +0.24% at 2.5 mm over the
/// 1.2 s at constant a); bound 1%. The free surface's slope between two elevation probes 0.1 m apart,
/// moving with the tank, is `a / g = 0.1` about which the water sloshes (measured mean 0.0965 at 5 mm,
/// instantaneous 0.090-0.101: the residual sloshing's half-range, 0.005, bounds how far a 1.2 s mean,
/// 1.4 sloshing periods, can sit from the slope); bound 0.006.
#[test]
fn sideways_accelerated_tank_tilts_its_surface_to_a_over_g() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("slosh");
    let s = run("sloshing_tank_2d.toml", &out, &["--set", "fluid.dx=0.005"]);
    assert_eq!(s["status"], "completed");
    let (header, rows) = read_probes(&out);
    assert_eq!(header, ["t", "f_tank_x", "eta_left", "eta_right"]);
    let m = s["fluid_particles"].as_f64().unwrap() * s["particle_mass"].as_f64().unwrap();
    let a = 0.981;
    let f = mean_between(&rows, 1, 1.8, 3.0);
    let slope: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| vec![r[0], (r[2] - r[3]) / 0.1])
        .collect();
    let sl = mean_between(&slope, 1, 1.8, 3.0);
    let sl_rest = mean_between(&slope, 1, 0.6, 0.8);
    let e_f = f / (-m * a) - 1.0;
    eprintln!(
        "sloshing tank: load {f:.3} N/m vs {:.3} ({:+.2}%); surface slope {sl:.4} vs 0.1 (at rest {sl_rest:.4})",
        -m * a,
        100.0 * e_f
    );
    assert!(e_f.abs() < 1e-2, "load {:+.2}%", 100.0 * e_f);
    assert!((sl - 0.1).abs() < 0.006, "slope {sl}");
    assert!(sl_rest.abs() < 0.006, "slope at rest {sl_rest}");
}

/// A run through the turning flap (`cases/flap_2d.toml`) stopped at a checkpoint and restarted is
/// bit-identical to the uninterrupted run: probes (the load on the flap and the pressure moving with
/// it) and every particle output, the flap's particles included.
#[test]
fn restart_with_moving_walls_is_bit_identical() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let ck = ["--checkpoint-every", "0.01"];
    run("flap_2d.toml", &a, &ck);
    run(
        "flap_2d.toml",
        &b,
        &[&ck[..], &["--end-time", "0.03"]].concat(),
    );
    run(
        "flap_2d.toml",
        &b,
        &[&ck[..], &["--restart", "latest"]].concat(),
    );
    let read = |p: &Path| std::fs::read(p).unwrap();
    assert_eq!(read(&a.join("probes.csv")), read(&b.join("probes.csv")));
    let (fa, fb) = (
        pvd_files(&a.join("fluid.pvd")),
        pvd_files(&b.join("fluid.pvd")),
    );
    assert_eq!(fa.len(), 4);
    assert_eq!(fa.len(), fb.len());
    for (x, y) in fa.iter().zip(&fb) {
        assert_eq!(read(x), read(y), "{} differs", x.display());
    }
    assert_eq!(read_summary(&a)["steps"], read_summary(&b)["steps"]);
}

/// The turning flap, 600 steps, on the GPU backend against the CPU, its oracle: both place the flap
/// from the same host-side pose each step and run the same arithmetic in the same order, so the load
/// on the flap and the pressure moving with it agree to round-off until SPH's disorder amplifies a
/// rounding difference (as in tests/coupled_gpu.rs). Measured on lavapipe, of their peaks: the load
/// 1.4e-5 and the pressure 9.5e-5 over the first 0.02 s (200 steps), 1.4e-3 and 5.1e-4 over the 600;
/// bounds 1e-3 and 2e-2.
#[test]
fn gpu_moving_walls_equal_the_cpu() {
    if !gpu_ready() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let (c, g) = (tmp.path().join("cpu"), tmp.path().join("gpu"));
    let sc = run("flap_2d.toml", &c, &["--backend", "cpu"]);
    let sg = run("flap_2d.toml", &g, &["--backend", "gpu"]);
    assert!(sg["backend"].as_str().unwrap().starts_with("gpu"), "{sg}");
    assert_eq!(sc["steps"], sg["steps"]);
    let (_, rc) = read_probes(&c);
    let (_, rg) = read_probes(&g);
    for (k, name) in [(1, "load"), (2, "pressure")] {
        let peak = rc.iter().map(|r| r[k].abs()).fold(0.0, f64::max);
        let diff = |t1: f64| {
            rc.iter()
                .zip(&rg)
                .filter(|(x, _)| x[0] <= t1 + 1e-9)
                .map(|(x, y)| (x[k] - y[k]).abs() / peak)
                .fold(0.0, f64::max)
        };
        let (early, all) = (diff(0.02), diff(1.0));
        eprintln!(
            "flap, GPU vs CPU: {name} {early:.2e} of its peak to 0.02 s, {all:.2e} to 0.06 s"
        );
        assert!(early < 1e-3, "{name}: {early:.2e} to 0.02 s");
        assert!(all < 2e-2, "{name}: {all:.2e}");
    }
}

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// `fluid-solver run` of `case` into a fresh folder is refused (exit 2, every piece of `want` in the
/// message, no panic) and writes nothing.
fn refused(case: &Path, want: &[&str]) {
    let out = case.with_extension("out");
    let args = [
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    assert_refused("fluid-solver", &args, want);
    assert!(!out.exists(), "{} was written", out.display());
}

/// Bad motions are located errors naming the file and key, exit 2, nothing written: a table that is
/// missing, not increasing in time, or with the wrong number of columns; a motion of a group no wall
/// is in, and a group no motion moves; a path that leaves `fluid.domain`; a moving wall on the
/// fluid's blocks at t = 0.
#[test]
fn bad_motions_are_located_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let head =
        "name = \"m\"\ndimension = 2\nend_time = 0.1\noutput_interval = 0.1\n[fluid]\ndx = 0.01\n\
                [[fluid.blocks]]\nmin = [0.0, 0.0]\nmax = [0.2, 0.1]\n\
                [[fluid.walls]]\nmin = [0.0, 0.0]\nmax = [0.4, 0.2]\n";
    let gate = "[[fluid.walls]]\nkind = \"solid\"\nmin = [0.3, 0.0]\nmax = [0.32, 0.15]\ngroup = \"gate\"\n";
    let table = |file: &str| {
        format!("{head}{gate}[[fluid.motion]]\ngroup = \"gate\"\n[[fluid.motion.moves]]\nkind = \"table\"\nfile = \"{file}\"\n")
    };
    write(d, "down.csv", "0 0 0\n0.05 0 0.01\n0.04 0 0.02\n");
    write(d, "cols.csv", "0 0\n0.1 0.01\n");
    let c = write(d, "missing.toml", &table("nowhere.csv"));
    refused(
        &c,
        &[
            "missing.toml",
            "fluid.motion[0].moves[0].file",
            "nowhere.csv",
            "cannot be read",
        ],
    );
    let c = write(d, "down.toml", &table("down.csv"));
    refused(
        &c,
        &[
            "fluid.motion[0].moves[0].file",
            "line 3",
            "does not increase",
        ],
    );
    let c = write(d, "cols.toml", &table("cols.csv"));
    refused(&c, &["fluid.motion[0].moves[0].file", "2 columns"]);
    let c = write(
        d,
        "nogroup.toml",
        &format!("{head}[[fluid.motion]]\ngroup = \"door\"\n[[fluid.motion.moves]]\nkind = \"linear\"\nvelocity = [0.0, 1.0]\n"),
    );
    refused(&c, &["fluid.motion[0].group", "no body is in group `door`"]);
    let c = write(d, "unmoved.toml", &format!("{head}{gate}"));
    refused(
        &c,
        &[
            "fluid.walls[1].group",
            "no [[fluid.motion]] moves group `gate`",
        ],
    );
    let c = write(
        d,
        "leaves.toml",
        &format!("{}{gate}[[fluid.motion]]\ngroup = \"gate\"\n[[fluid.motion.moves]]\nkind = \"linear\"\nvelocity = [0.0, 5.0]\n",
            head.replace("dx = 0.01\n", "dx = 0.01\ndomain = { min = [-0.1, -0.1], max = [0.5, 0.5] }\n")),
    );
    refused(
        &c,
        &["fluid.motion[0]", "moves group `gate` out of fluid.domain"],
    );
    let c = write(
        d,
        "onfluid.toml",
        &format!("{head}[[fluid.walls]]\nkind = \"solid\"\nmin = [0.1, 0.0]\nmax = [0.12, 0.15]\ngroup = \"gate\"\n\
                  [[fluid.motion]]\ngroup = \"gate\"\n[[fluid.motion.moves]]\nkind = \"linear\"\nvelocity = [0.0, 1.0]\n"),
    );
    refused(
        &c,
        &[
            "fluid.blocks[0]",
            "overlaps the wall particles of fluid.walls[1]",
        ],
    );
}

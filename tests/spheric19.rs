//! SPHERIC Test 19 (`cases/spheric19_2d.toml`, Liao et al. 2015), coarse, coupled with the
//! finite-element solid: a water column released by a lifted gate (a moving wall group in a coupled
//! run) hits a rubber plate; the three markers' horizontal displacement against the experiment. The
//! committed runs (docs/validation/spheric19_2d.md) are at fluid 2 and 1.5 mm; CI runs fluid 3 mm with
//! the interface at 1 mm (the plate is 4 mm thick: at 3 mm the fluid's support, 7.8 mm, would reach
//! across an interface lattice as coarse as the fluid's). And a coupled restart through the lifting gate,
//! bit-identical.

use spillway_tests::*;

/// Bounds: the RMS errors measured at this resolution (fluid 3 mm, FE plate with 2 Q9 elements through
/// its thickness: 13.4 / 5.2 / 2.3 mm, docs/validation/spheric19_2d.md) plus 2 mm (four times the
/// digitisation's floor, for the run's sensitivity to round-off once the jet breaks up), and marker 1's
/// peak within 15% of the experiment's 72.0 mm (measured 75.5 mm, +5%).
#[test]
fn spheric19_markers_against_the_experiment() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s19");
    run_ok(
        "coupler",
        &[
            "run",
            case("spheric19_2d.toml").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--solid-exe",
            binary("fem-solid").to_str().unwrap(),
            "--set",
            "fluid.dx=0.003",
            "--set",
            "solid.fem.interface_spacing=0.001",
            "--end-time",
            "0.46",
        ],
    );
    let s = read_summary(&out);
    assert_eq!(s["status"], "completed", "{s}");
    // the solid's summary compares each marker with the experiment at the experiment's times
    let solid = read_summary(&out.join("solid"));
    let (header, rows) = read_probes(&out.join("solid"));
    let bounds = [15.4e-3, 7.2e-3, 4.3e-3];
    for m in 1..=3 {
        let name = format!("marker{m}_dx");
        let rms = rms_vs_experiment(&solid, &name);
        let k = header.iter().position(|h| *h == name).unwrap();
        let peak = rows.iter().map(|r| r[k]).fold(f64::MIN, f64::max);
        eprintln!(
            "SPHERIC 19 (fluid 3 mm, FE plate): marker {m} RMS {:.2} mm, peak {:.1} mm",
            rms * 1e3,
            peak * 1e3
        );
        assert!(rms < bounds[m - 1], "marker {m}: RMS {rms}");
        if m == 1 {
            assert!((peak / 0.072 - 1.0).abs() < 0.15, "marker 1 peak {peak}");
        }
    }
}

/// The coupled run with a moving wall (the lifting gate) stopped at a checkpoint and continued with
/// `--restart latest` is bit-identical to the uninterrupted run: the merged, fluid and solid probes
/// (the water's load on the gate while it lifts among them) and every particle output.
#[test]
fn coupled_restart_with_the_lifting_gate_is_bit_identical() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let run = |out: &std::path::Path, extra: &[&str]| {
        let mut args = vec![
            "run".to_string(),
            case("spheric19_2d.toml").display().to_string(),
            "--out".into(),
            out.display().to_string(),
            "--solid-exe".into(),
            binary("fem-solid").display().to_string(),
        ];
        for x in [
            "--set",
            "fluid.dx=0.003",
            "--set",
            "solid.fem.interface_spacing=0.001",
            "--set",
            "output_interval=0.01",
            "--checkpoint-every",
            "0.01",
        ]
        .iter()
        .chain(extra)
        {
            args.push(x.to_string());
        }
        let v: Vec<&str> = args.iter().map(String::as_str).collect();
        run_ok("coupler", &v);
    };
    run(&a, &["--end-time", "0.04"]);
    run(&b, &["--end-time", "0.02"]);
    run(&b, &["--end-time", "0.04", "--restart", "latest"]);
    let sb = read_summary(&b);
    assert_eq!(sb["status"], "completed", "{sb}");
    assert!(sb["restarted_from"].is_object(), "{sb}");
    let read = |p: &std::path::Path| std::fs::read(p).unwrap();
    for f in ["probes.csv", "fluid/probes.csv", "solid/probes.csv"] {
        assert_eq!(read(&a.join(f)), read(&b.join(f)), "{f} differs");
    }
    for pvd in ["fluid/fluid.pvd", "solid/solid.pvd"] {
        let (fa, fb) = (pvd_files(&a.join(pvd)), pvd_files(&b.join(pvd)));
        assert_eq!(fa.len(), 5, "{pvd}");
        assert_eq!(fa.len(), fb.len(), "{pvd}");
        for (x, y) in fa.iter().zip(&fb) {
            assert_eq!(read(x), read(y), "{} differs", x.display());
        }
    }
}

//! `coupler compare RUN_DIR... [--out DIR]`: puts runs side by side, the tool of solver-swapping
//! experiments.
//!
//! Each folder is a `coupler run` output (`summary.json` with the participants' summaries under `fluid`
//! and `solid`, a merged `probes.csv`) or a standalone `fluid-solver run` / `solid-solver run` output
//! (its own `summary.json` and `probes.csv`). For every run: its participants (solver, backend, scheme,
//! spacings, particle counts), wall time and time split, and its probe errors against the references;
//! for every probe the runs share: an overlay plot and the pairwise RMS differences, the second run
//! linearly interpolated onto the first one's times over their common span. Runs of different cases or
//! with different probes are reported as such, not refused. Writes `compare.md`, `compare.json` and a
//! `<probe>.png` per shared probe.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::{json, Value};
use spillway_infra::io::reference::interpolate;

/// Probe columns by name: (t, v).
type Columns = BTreeMap<String, (Vec<f64>, Vec<f64>)>;

/// One run folder, read.
struct Run {
    label: String,
    dir: PathBuf,
    summary: Value,
    /// Probe columns by name: (t, v), rows with an empty cell left out.
    probes: Columns,
}

/// Reads `dir/probes.csv` into columns (an outer-joined file's empty cells are skipped per column).
fn read_probes(dir: &Path) -> Result<Columns, String> {
    let path = dir.join("probes.csv");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| format!("{}: empty", path.display()))?
        .split(',')
        .collect();
    if header.first() != Some(&"t") {
        return Err(format!("{}: the first column is not `t`", path.display()));
    }
    let mut cols: Columns = header[1..]
        .iter()
        .map(|h| (h.to_string(), (Vec::new(), Vec::new())))
        .collect();
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        let Some(t) = cells.first().and_then(|c| c.trim().parse::<f64>().ok()) else {
            continue;
        };
        for (h, c) in header[1..].iter().zip(&cells[1..]) {
            if let Ok(v) = c.trim().parse::<f64>() {
                if v.is_finite() {
                    let col = cols.get_mut(*h).expect("header column");
                    col.0.push(t);
                    col.1.push(v);
                }
            }
        }
    }
    Ok(cols)
}

fn read_run(dir: &Path) -> Result<Run, String> {
    let sp = dir.join("summary.json");
    let text = std::fs::read_to_string(&sp).map_err(|e| format!("{}: {e}", sp.display()))?;
    let summary: Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: not JSON: {e}", sp.display()))?;
    Ok(Run {
        label: dir
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_else(|| dir.display().to_string()),
        dir: dir.to_path_buf(),
        probes: read_probes(dir)?,
        summary,
    })
}

/// Whether the run is a coupled one (a coupler's summary).
fn coupled(s: &Value) -> bool {
    s.get("fluid").is_some_and(Value::is_object) || s.get("solid").is_some_and(Value::is_object)
}

/// One participant's description: solver, backend, dx, particle count, compute time.
fn participant(p: &Value) -> Value {
    let particles = p
        .get("fluid_particles")
        .or_else(|| p.get("particles"))
        .cloned()
        .or_else(|| {
            // a mesh-based solver (fem-solid) counts elements
            p.get("elements")
                .and_then(Value::as_u64)
                .map(|n| Value::String(format!("{n} elements")))
        })
        .unwrap_or(Value::Null);
    json!({
        "solver": p.get("solver").cloned().unwrap_or(Value::Null),
        "backend": p.get("backend").cloned().unwrap_or(Value::Null),
        "dx": p.get("dx").cloned().unwrap_or(Value::Null),
        "particles": particles,
        "wall_particles": p.get("wall_particles").cloned().unwrap_or(Value::Null),
        "compute_s": p.pointer("/coupling/compute_s").or_else(|| p.get("step_time_s")).cloned().unwrap_or(Value::Null),
        "wait_s": p.pointer("/coupling/wait_s").or_else(|| p.pointer("/timings/wait_s")).cloned().unwrap_or(Value::Null),
        "exchange_s": p.pointer("/coupling/exchange_s").or_else(|| p.pointer("/timings/exchange_s")).cloned().unwrap_or(Value::Null),
    })
}

/// The run's facts for the report.
fn describe(r: &Run) -> Value {
    let s = &r.summary;
    let mut parts = serde_json::Map::new();
    if coupled(s) {
        for role in ["fluid", "solid"] {
            if let Some(p) = s.get(role).filter(|p| p.is_object()) {
                parts.insert(role.to_string(), participant(p));
            }
        }
    } else {
        let role = if s.get("fluid_particles").is_some() {
            "fluid"
        } else {
            "solid"
        };
        parts.insert(role.to_string(), participant(s));
    }
    json!({
        "label": r.label,
        "dir": r.dir.display().to_string(),
        "case": s.get("case").cloned().unwrap_or(Value::Null),
        "status": s.get("status").cloned().unwrap_or(Value::Null),
        "coupled": coupled(s),
        "scheme": s.get("scheme").cloned().unwrap_or(Value::Null),
        "time_window": s.get("time_window").cloned().unwrap_or(Value::Null),
        "spacings": s.get("spacings").cloned().unwrap_or(Value::Null),
        "wall_time_s": s.get("wall_time_s").cloned().unwrap_or(Value::Null),
        "simulated_time": s.get("simulated_time").cloned().unwrap_or(Value::Null),
        "participants": Value::Object(parts),
        "probe_errors": s.get("probe_errors").cloned().unwrap_or(Value::Null),
    })
}

/// RMS and largest difference of `b` against `a` at `a`'s times within their common span, and how many
/// points entered.
pub fn difference(a: (&[f64], &[f64]), b: (&[f64], &[f64])) -> Option<(f64, f64, usize)> {
    let (mut sum, mut max, mut n) = (0.0, 0.0f64, 0usize);
    for (t, va) in a.0.iter().zip(a.1) {
        if let Some(vb) = interpolate(b.0, b.1, *t) {
            let d = va - vb;
            sum += d * d;
            max = max.max(d.abs());
            n += 1;
        }
    }
    (n > 0).then(|| ((sum / n as f64).sqrt(), max, n))
}

/// `x` to four significant digits (scientific outside 1e-3..1e6).
fn g4(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let e = x.abs().log10().floor();
    if !(-3.0..6.0).contains(&e) {
        format!("{x:.3e}")
    } else {
        format!("{x:.*}", (3.0 - e).max(0.0) as usize)
    }
}

fn cell(v: &Value) -> String {
    match v {
        Value::Null => "-".into(),
        Value::Number(n) if n.is_u64() || n.is_i64() => n.to_string(),
        Value::Number(n) => g4(n.as_f64().unwrap_or(0.0)),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// Runs `coupler compare`; returns the exit code (2 when a folder cannot be read).
pub fn compare(dirs: &[PathBuf], out: Option<&Path>) -> u8 {
    let mut runs = Vec::new();
    for d in dirs {
        match read_run(d) {
            Ok(r) => runs.push(r),
            Err(e) => {
                eprintln!("coupler compare: {e}");
                return 2;
            }
        }
    }
    // Unique labels (folder names may repeat across parents).
    for k in 0..runs.len() {
        if runs[..k].iter().any(|r| r.label == runs[k].label) {
            runs[k].label = format!("{} ({})", runs[k].label, k + 1);
        }
    }
    let out = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("results").join("compare"));
    if let Err(e) = std::fs::create_dir_all(&out) {
        eprintln!("coupler compare: cannot create {}: {e}", out.display());
        return 2;
    }
    let described: Vec<Value> = runs.iter().map(describe).collect();
    let mut notes = Vec::new();
    let cases: Vec<String> = described.iter().map(|d| cell(&d["case"])).collect();
    if cases.iter().any(|c| *c != cases[0]) {
        notes.push(format!(
            "the runs are of different cases: {}",
            cases.join(", ")
        ));
    }
    // Probes: shared by at least two runs, in name order.
    let mut names: BTreeMap<&str, usize> = BTreeMap::new();
    for r in &runs {
        for n in r.probes.keys() {
            *names.entry(n.as_str()).or_default() += 1;
        }
    }
    for (n, c) in &names {
        if *c < runs.len() {
            notes.push(format!("probe `{n}` is in {c} of the {} runs", runs.len()));
        }
    }
    let shared: Vec<&str> = names
        .iter()
        .filter(|(_, c)| **c >= 2)
        .map(|(n, _)| *n)
        .collect();
    let mut diffs = Vec::new();
    for name in &shared {
        let with: Vec<&Run> = runs
            .iter()
            .filter(|r| r.probes.contains_key(*name))
            .collect();
        for i in 0..with.len() {
            for j in i + 1..with.len() {
                let (a, b) = (&with[i].probes[*name], &with[j].probes[*name]);
                let d = difference((&a.0, &a.1), (&b.0, &b.1));
                diffs.push(json!({
                    "probe": name,
                    "a": with[i].label,
                    "b": with[j].label,
                    "rms": d.map(|d| d.0),
                    "max": d.map(|d| d.1),
                    "points": d.map_or(0, |d| d.2),
                }));
            }
        }
        let series: Vec<(String, &[f64], &[f64])> = with
            .iter()
            .map(|r| {
                let (t, v) = &r.probes[*name];
                (r.label.clone(), t.as_slice(), v.as_slice())
            })
            .collect();
        if let Err(e) = spillway_infra::io::plot::plot_series(
            &out.join(format!("{name}.png")),
            &format!("{}: {name}", cases[0]),
            name,
            &series,
        ) {
            eprintln!("coupler compare: {e}");
        }
    }
    let report = json!({ "runs": described, "differences": diffs, "notes": notes });
    let md = markdown(&described, &diffs, &notes, &shared);
    let json_text = serde_json::to_string_pretty(&report).unwrap_or_default();
    for (file, text) in [
        ("compare.json", json_text.as_str()),
        ("compare.md", md.as_str()),
    ] {
        if let Err(e) = spillway_infra::io::atomic::write_atomic(&out.join(file), text.as_bytes()) {
            eprintln!("coupler compare: cannot write {file}: {e}");
            return 1;
        }
    }
    print!("{md}");
    eprintln!(
        "coupler compare: {} runs, report in {}",
        runs.len(),
        out.display()
    );
    0
}

fn markdown(runs: &[Value], diffs: &[Value], notes: &[String], shared: &[&str]) -> String {
    let mut s = String::from("## Runs\n\n| run | case | status | scheme | window s | spacing fluid/solid | fluid: solver, backend, particles | solid: solver, particles | wall s | fluid compute s | solid compute s | exchange s |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in runs {
        let f = &r["participants"]["fluid"];
        let so = &r["participants"]["solid"];
        let exch = [f, so]
            .iter()
            .filter_map(|p| p["exchange_s"].as_f64())
            .sum::<f64>();
        let spacing = match (f["dx"].as_f64(), so["dx"].as_f64()) {
            (Some(a), Some(b)) => format!("{} / {} m", g4(a), g4(b)),
            (Some(a), None) => format!("{} m / -", g4(a)),
            (None, Some(b)) => format!("- / {} m", g4(b)),
            _ => "-".into(),
        };
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {}, {}, {} | {}, {} | {} | {} | {} | {} |\n",
            cell(&r["label"]),
            cell(&r["case"]),
            cell(&r["status"]),
            cell(&r["scheme"]),
            cell(&r["time_window"]),
            spacing,
            cell(&f["solver"]),
            cell(&f["backend"]),
            cell(&f["particles"]),
            cell(&so["solver"]),
            cell(&so["particles"]),
            cell(&r["wall_time_s"]),
            cell(&f["compute_s"]),
            cell(&so["compute_s"]),
            if exch > 0.0 { g4(exch) } else { "-".into() },
        );
    }
    s += "\n## Errors against the references\n\n| run | probe | reference | RMS | max | peak (t) |\n|---|---|---|---|---|---|\n";
    for r in runs {
        if let Some(map) = r["probe_errors"].as_object() {
            for (probe, list) in map {
                for e in list.as_array().into_iter().flatten() {
                    let peak = e["peak"]
                        .as_array()
                        .map(|p| format!("{} ({})", cell(&p[0]), cell(&p[1])))
                        .unwrap_or_else(|| "-".into());
                    s += &format!(
                        "| {} | {probe} | {} | {} | {} | {peak} |\n",
                        cell(&r["label"]),
                        cell(&e["reference"]),
                        cell(&e["rms_abs_error"]),
                        cell(&e["max_abs_error"]),
                    );
                }
            }
        }
    }
    s += "\n## Differences between runs (b interpolated onto a's probe times)\n\n| probe | a | b | RMS | max | points |\n|---|---|---|---|---|---|\n";
    for d in diffs {
        s += &format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            cell(&d["probe"]),
            cell(&d["a"]),
            cell(&d["b"]),
            cell(&d["rms"]),
            cell(&d["max"]),
            cell(&d["points"]),
        );
    }
    if !shared.is_empty() {
        s += "\nPlots: ";
        s += &shared
            .iter()
            .map(|p| format!("`{p}.png`"))
            .collect::<Vec<_>>()
            .join(", ");
        s += "\n";
    }
    if !notes.is_empty() {
        s += "\n## Notes\n\n";
        for n in notes {
            s += &format!("- {n}\n");
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Interpolated differences: a linear series against itself resampled is exact; against a shifted
    /// copy the RMS is the shift; outside the common span nothing enters.
    #[test]
    fn differences_interpolate_over_the_common_span() {
        let ta: Vec<f64> = (0..=10).map(|k| k as f64 * 0.1).collect();
        let va: Vec<f64> = ta.iter().map(|t| 2.0 * t).collect();
        let tb: Vec<f64> = (0..=3).map(|k| k as f64 * 0.25).collect();
        let vb: Vec<f64> = tb.iter().map(|t| 2.0 * t + 0.5).collect();
        let (rms, max, n) = difference((&ta, &va), (&tb, &vb)).unwrap();
        // a's points in [0, 0.75]: 0, 0.1, ..., 0.7 (8 points)
        assert_eq!(n, 8);
        assert!(
            (rms - 0.5).abs() < 1e-12 && (max - 0.5).abs() < 1e-12,
            "{rms} {max}"
        );
        assert!(difference((&ta, &va), (&[5.0, 6.0], &[0.0, 0.0])).is_none());
    }

    #[test]
    fn four_significant_digits() {
        assert_eq!(g4(1.25e-5), "1.250e-5");
        assert_eq!(g4(0.008183), "0.008183");
        assert_eq!(g4(189.9559), "190.0");
        assert_eq!(g4(0.0010000000474974513), "0.001000");
    }

    #[test]
    fn outer_joined_probes_skip_empty_cells() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("probes.csv"),
            "t,a,b\n0.0,1,\n0.1,2,5\n0.2,,6\n",
        )
        .unwrap();
        let p = read_probes(dir.path()).unwrap();
        assert_eq!(p["a"], (vec![0.0, 0.1], vec![1.0, 2.0]));
        assert_eq!(p["b"], (vec![0.1, 0.2], vec![5.0, 6.0]));
    }
}

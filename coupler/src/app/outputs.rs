//! The coupler's outputs: `case.toml`, the merged `probes.csv` and `summary.json`.

use std::path::Path;

use coupler::Plan;
use serde_json::{json, Map, Value};

use super::case::Resolved;

/// Writes `OUT/case.toml`: the overrides as a header comment, the case text, and (once known) the
/// resolved coupling plan as a comment block.
pub fn write_case(out: &Path, case: &Resolved, plan: Option<(&Plan, &str)>) -> std::io::Result<()> {
    let mut s = String::new();
    s.push_str(&format!(
        "# Coupled case as run by the coupler, from {}\n",
        case.path.display()
    ));
    if case.overrides.is_empty() {
        s.push_str("# overrides: none\n");
    } else {
        s.push_str("# overrides (--set, applied on top of the text below):\n");
        for o in &case.overrides {
            s.push_str(&format!("#   {o}\n"));
        }
    }
    s.push('\n');
    s.push_str(&case.text);
    if !s.ends_with('\n') {
        s.push('\n');
    }
    if let Some((p, run_id)) = plan {
        s.push_str(&format!(
            "\n# Resolved coupling plan (run id {run_id}):\n\
             #   scheme = \"{}\"\n\
             #   time_window = {:e}   # s\n\
             #   substeps = {}\n\
             #   windows = {}\n\
             #   probe_every = {}     # windows\n\
             #   output_every = {}    # windows\n\
             #   interface_count = {}\n\
             #   ids_hash = {:#018x}\n\
             #   timeout = {}          # s\n\
             #   first_window = {}\n\
             #   checkpoint_every = {} # windows\n",
            p.scheme.as_str(),
            p.time_window,
            p.substeps,
            p.windows,
            p.probe_every,
            p.output_every,
            p.interface_count,
            p.ids_hash,
            p.timeout_s,
            p.first_window,
            p.checkpoint_every
        ));
    }
    spillway_infra::io::atomic::write_atomic(&out.join("case.toml"), s.as_bytes())
}

/// Reads a participant's `summary.json`, if there is a valid one.
pub fn read_json(path: &Path) -> Option<Value> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
}

/// Merges the participants' `probe_errors` objects into one (keys prefixed by role on collision).
pub fn merge_probe_errors(fluid: Option<&Value>, solid: Option<&Value>) -> Value {
    let mut out = Map::new();
    for (role, v) in [("fluid", fluid), ("solid", solid)] {
        if let Some(Value::Object(m)) = v.and_then(|s| s.get("probe_errors")) {
            for (k, e) in m {
                let key = if out.contains_key(k) {
                    format!("{role}.{k}")
                } else {
                    k.clone()
                };
                out.insert(key, e.clone());
            }
        }
    }
    Value::Object(out)
}

/// A probe file: column names after `t`, and rows as (t, the rest of the line).
type Csv = (Vec<String>, Vec<(f64, String)>);

fn parse_csv(path: &Path) -> Option<Csv> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut lines = text.lines();
    let header: Vec<String> = lines.next()?.split(',').map(str::to_string).collect();
    if header.first().map(String::as_str) != Some("t") {
        return None;
    }
    let rows = lines
        .filter_map(|l| {
            let (t, rest) = l.split_once(',').unwrap_or((l, ""));
            // A row cut short by a crash is dropped.
            if rest.split(',').count() + 1 != header.len() && header.len() > 1 {
                return None;
            }
            t.trim().parse::<f64>().ok().map(|t| (t, rest.to_string()))
        })
        .collect();
    Some((header[1..].to_vec(), rows))
}

/// What [`merge_probes`] wrote.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ProbeMerge {
    /// Rows written.
    pub rows: usize,
    /// Rows at a time only the fluid sampled (the solid's cells left empty).
    pub fluid_only: usize,
    /// Rows at a time only the solid sampled (the fluid's cells left empty).
    pub solid_only: usize,
}

/// Merges `fluid/probes.csv` and `solid/probes.csv` into `OUT/probes.csv` (header `t`, the fluid's
/// columns, the solid's): an outer join on `t` (equal to 1e-9 relative), so every time either side
/// sampled has its row, with empty cells where one side has no value. None if neither file exists.
pub fn merge_probes(out: &Path) -> std::io::Result<Option<ProbeMerge>> {
    let f = parse_csv(&out.join("fluid").join("probes.csv"));
    let s = parse_csv(&out.join("solid").join("probes.csv"));
    if f.is_none() && s.is_none() {
        return Ok(None);
    }
    let (fh, fr) = f.unwrap_or_default();
    let (sh, sr) = s.unwrap_or_default();
    let mut text = String::from("t");
    for h in fh.iter().chain(&sh) {
        text.push(',');
        text.push_str(h);
    }
    text.push('\n');
    // A side's cells: its values, or as many empty cells as it has columns.
    let blank = |n: usize| ",".repeat(n.saturating_sub(1));
    let (fblank, sblank) = (blank(fh.len()), blank(sh.len()));
    let mut m = ProbeMerge::default();
    let same = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-12);
    let mut push = |t: f64, fcells: &str, scells: &str| {
        let mut line = format!("{t:.9e}");
        for (cells, cols) in [(fcells, fh.len()), (scells, sh.len())] {
            if cols > 0 {
                line.push(',');
                line.push_str(cells);
            }
        }
        line.push('\n');
        text.push_str(&line);
    };
    let (mut i, mut j) = (0, 0);
    while i < fr.len() || j < sr.len() {
        let take_f = j >= sr.len() || (i < fr.len() && fr[i].0 < sr[j].0);
        if i < fr.len() && j < sr.len() && same(fr[i].0, sr[j].0) {
            push(fr[i].0, &fr[i].1, &sr[j].1);
            i += 1;
            j += 1;
        } else if take_f {
            push(fr[i].0, &fr[i].1, &sblank);
            if !sh.is_empty() {
                m.fluid_only += 1;
            }
            i += 1;
        } else {
            push(sr[j].0, &fblank, &sr[j].1);
            if !fh.is_empty() {
                m.solid_only += 1;
            }
            j += 1;
        }
        m.rows += 1;
    }
    spillway_infra::io::atomic::write_atomic(&out.join("probes.csv"), text.as_bytes())?;
    Ok(Some(m))
}

/// Everything `summary.json` records.
pub struct Summary<'a> {
    /// The case.
    pub case: &'a Resolved,
    /// The run id.
    pub run_id: &'a str,
    /// "completed" / "failed: ..." / "interrupted: ...".
    pub status: String,
    /// The plan, once made.
    pub plan: Option<&'a Plan>,
    /// Windows both participants completed.
    pub windows_done: u64,
    /// Wall time, s.
    pub wall_s: f64,
    /// The window loop (first grant to both participants' last WindowDone), s; None if it did not end.
    pub window_loop_s: Option<f64>,
    /// Exit codes (None: killed by a signal or never started).
    pub exit_codes: [Option<i32>; 2],
    /// Process ids (None: never started).
    pub pids: [Option<u32>; 2],
    /// How each ended, in words.
    pub endings: [String; 2],
    /// The merged probe file's rows (None: no probe file).
    pub probes: Option<ProbeMerge>,
    /// A restart's `{window, time, checkpoint, run_id}` (None: a fresh run).
    pub restarted_from: Option<Value>,
    /// Implicit schemes: iterations per window and the acceleration (None: explicit).
    pub iterations: Option<Value>,
}

/// Writes `OUT/summary.json`.
pub fn write_summary(out: &Path, s: &Summary<'_>) -> std::io::Result<()> {
    let fluid = read_json(&out.join("fluid").join("summary.json"));
    let solid = read_json(&out.join("solid").join("summary.json"));
    let dt = s.plan.map(|p| p.time_window);
    let v = json!({
        "case": s.case.name,
        "case_file": s.case.path.display().to_string(),
        "run_id": s.run_id,
        "status": s.status,
        "scheme": s.case.scheme.as_str(),
        "time_window": dt,
        "substeps": s.plan.map(|p| p.substeps),
        "windows": s.plan.map(|p| p.windows),
        "windows_done": s.windows_done,
        "simulated_time": dt.map(|dt| s.windows_done as f64 * dt),
        "wall_time_s": s.wall_s,
        "window_loop_s": s.window_loop_s,
        "interface_count": s.plan.map(|p| p.interface_count),
        // which compute backend the fluid ran on (the fluid participant's own words)
        "fluid_backend": fluid.as_ref().and_then(|f| f.get("backend")).cloned(),
        "spacings": {
            "fluid_dx": s.case.spacings[0],
            "solid_dx": s.case.spacings[1],
            "ratio": match s.case.spacings {
                [Some(f), Some(s)] => Some(f / s),
                _ => None,
            },
        },
        "exit_codes": { "fluid": s.exit_codes[0], "solid": s.exit_codes[1] },
        "endings": { "fluid": s.endings[0], "solid": s.endings[1] },
        "pids": { "fluid": s.pids[0], "solid": s.pids[1] },
        "probe_rows": s.probes.map(|m| m.rows),
        "probe_rows_one_sided": s.probes.map(|m| json!({
            "fluid_only": m.fluid_only,
            "solid_only": m.solid_only,
        })),
        "restarted_from": s.restarted_from,
        "iterations": s.iterations,
        "probe_errors": merge_probe_errors(fluid.as_ref(), solid.as_ref()),
        "fluid": fluid,
        "solid": solid,
    });
    let text = serde_json::to_string_pretty(&v).map_err(std::io::Error::other)?;
    spillway_infra::io::atomic::write_atomic(&out.join("summary.json"), text.as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn probes_outer_join_on_t() {
        let dir = tempfile::tempdir().unwrap();
        let o = dir.path();
        std::fs::create_dir_all(o.join("fluid")).unwrap();
        std::fs::create_dir_all(o.join("solid")).unwrap();
        std::fs::write(
            o.join("fluid/probes.csv"),
            "t,a,b\n0.000000000e0,1,2\n1.000000000e-3,3,4\n2.000000000e-3,5,6\n",
        )
        .unwrap();
        // The solid lacks t = 2e-3 (its last row is cut short) and has t = 1.5e-3 alone.
        std::fs::write(
            o.join("solid/probes.csv"),
            "t,fx\n0.000000000e0,7\n1.0000000000001e-3,8\n1.5e-3,10\n2.0e-3,9,\n",
        )
        .unwrap();
        let m = merge_probes(o).unwrap().unwrap();
        assert_eq!(
            m,
            ProbeMerge {
                rows: 4,
                fluid_only: 1,
                solid_only: 1
            }
        );
        let text = std::fs::read_to_string(o.join("probes.csv")).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "t,a,b,fx");
        assert!(lines[1].ends_with(",1,2,7"), "{text}");
        assert!(lines[2].ends_with(",3,4,8"), "{text}");
        assert_eq!(lines[3], "1.500000000e-3,,,10", "{text}");
        assert_eq!(lines[4], "2.000000000e-3,5,6,", "{text}");
        assert_eq!(lines.len(), 5);
        // Every row has the header's column count.
        assert!(lines.iter().all(|l| l.split(',').count() == 4), "{text}");
    }

    #[test]
    fn probes_one_side_only() {
        let dir = tempfile::tempdir().unwrap();
        let o = dir.path();
        std::fs::create_dir_all(o.join("solid")).unwrap();
        std::fs::write(o.join("solid/probes.csv"), "t,fx\n0.0,7\n1.0e-3,8\n").unwrap();
        let m = merge_probes(o).unwrap().unwrap();
        assert_eq!((m.rows, m.fluid_only, m.solid_only), (2, 0, 0));
        let text = std::fs::read_to_string(o.join("probes.csv")).unwrap();
        assert_eq!(text, "t,fx\n0.000000000e0,7\n1.000000000e-3,8\n");
    }
}

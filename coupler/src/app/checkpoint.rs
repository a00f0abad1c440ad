//! The coupler's checkpoints (`OUT/checkpoints/coupler_<window>.json`) and finding where a restart
//! continues from (see "Checkpoint and restart" in `docs/interface.md`).

use std::path::{Path, PathBuf};

use coupler::{Plan, Role};
use serde_json::{json, Value};
use spillway_infra::io::checkpoint::fnv1a;

use super::case::Resolved;

/// `format` of a coupler checkpoint.
pub const FORMAT: &str = "spillway-coupler-checkpoint";
/// `version` of a coupler checkpoint.
pub const VERSION: u64 = 1;
/// How many coupler checkpoints are kept.
pub const KEEP: usize = 3;

/// `OUT/checkpoints/coupler_<window as 10 digits>.json`.
pub fn coupler_file(out: &Path, window: u64) -> PathBuf {
    out.join("checkpoints")
        .join(format!("coupler_{window:010}.json"))
}

/// A participant's checkpoint of window boundary `window`:
/// `OUT/<role>/checkpoints/<role>_w<window as 10 digits>.ckpt`.
pub fn participant_file(out: &Path, role: Role, window: u64) -> PathBuf {
    let r = role.as_str();
    out.join(r)
        .join("checkpoints")
        .join(format!("{r}_w{window:010}.ckpt"))
}

/// The case's keys that change the coupled physics, as `(key, value)` text: `dimension`, `gravity`,
/// `coupling.scheme`, `coupling.time_window`, `coupling.substeps` ("default" when not given). Not the
/// name, the end time, the intervals, the timeout or the programs.
pub fn physics(case: &Resolved) -> Vec<(&'static str, String)> {
    let opt = |v: Option<String>| v.unwrap_or_else(|| "default".to_string());
    vec![
        ("dimension", case.dimension.to_string()),
        (
            "gravity",
            opt(case.gravity.as_ref().map(|g| format!("{g:?}"))),
        ),
        ("coupling.scheme", case.scheme.as_str().to_string()),
        (
            "coupling.time_window",
            opt(case.time_window.map(|w| format!("{w:?}"))),
        ),
        (
            "coupling.substeps",
            opt(case.substeps.map(|s| s.to_string())),
        ),
    ]
}

/// FNV-1a (64-bit, hex) of [`physics`] as `key=value\n` lines.
pub fn case_hash(case: &Resolved) -> String {
    let text: String = physics(case)
        .iter()
        .map(|(k, v)| format!("{k}={v}\n"))
        .collect();
    format!("{:016x}", fnv1a(text.as_bytes()))
}

/// Writes the coupler checkpoint of boundary `window` (`*.tmp`, then a rename) and keeps the newest
/// [`KEEP`]; returns its path.
pub fn write(
    out: &Path,
    case: &Resolved,
    plan: &Plan,
    run_id: &str,
    window: u64,
    wall_s: f64,
    scheme_state: Value,
) -> std::io::Result<PathBuf> {
    let dir = out.join("checkpoints");
    std::fs::create_dir_all(&dir)?;
    let physics: serde_json::Map<String, Value> = physics(case)
        .into_iter()
        .map(|(k, v)| (k.to_string(), Value::String(v)))
        .collect();
    let unix_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64());
    let v = json!({
        "format": FORMAT,
        "version": VERSION,
        "window": window,
        "time": window as f64 * plan.time_window,
        "scheme": plan.scheme.as_str(),
        "time_window": plan.time_window,
        "substeps": plan.substeps,
        "checkpoint_every": plan.checkpoint_every,
        "case": case.name,
        "case_hash": case_hash(case),
        "physics": physics,
        "run_id": run_id,
        "wall_time_s": wall_s,
        "written_unix_s": unix_s,
        // Explicit schemes keep no coupling state beyond the window counter: null. Implicit ones:
        // the interface state at the boundary and the acceleration's history (f32/f64 as bits).
        "scheme_state": scheme_state,
    });
    let path = coupler_file(out, window);
    let tmp = path.with_extension("json.tmp");
    let text = serde_json::to_string_pretty(&v).map_err(std::io::Error::other)?;
    std::fs::write(&tmp, text)?;
    std::fs::rename(&tmp, &path)?;
    prune(&dir);
    Ok(path)
}

/// The windows of the coupler checkpoints in `dir`, ascending.
fn windows_in(dir: &Path) -> Vec<u64> {
    let mut w: Vec<u64> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            let digits = name.strip_prefix("coupler_")?.strip_suffix(".json")?;
            (digits.len() == 10 && digits.bytes().all(|b| b.is_ascii_digit()))
                .then(|| digits.parse().ok())?
        })
        .collect();
    w.sort_unstable();
    w
}

fn prune(dir: &Path) {
    let w = windows_in(dir);
    for &old in &w[..w.len().saturating_sub(KEEP)] {
        let _ = std::fs::remove_file(dir.join(format!("coupler_{old:010}.json")));
    }
}

/// Where a restart continues from.
#[derive(Clone, Debug)]
pub struct Restart {
    /// The window boundary W: the plan's `first_window`.
    pub window: u64,
    /// W dt_w, s.
    pub time: f64,
    /// The coupler checkpoint.
    pub checkpoint: PathBuf,
    /// The fluid's and the solid's checkpoints of W (absolute).
    pub participants: [PathBuf; 2],
    /// The checkpoint's scheme, time window and sub-steps (the new plan must match them exactly).
    pub scheme: String,
    /// s.
    pub time_window: f64,
    /// Solid sub-steps per window.
    pub substeps: u32,
    /// The run id of the checkpointed run.
    pub run_id: String,
    /// The implicit scheme's state at the boundary (null for the explicit schemes).
    pub scheme_state: Value,
}

/// Finds the newest coupler checkpoint in `dir` whose window both participants checkpointed too,
/// and checks it against the case. Every refusal names the file or key.
pub fn find(dir: &Path, case: &Resolved) -> Result<Restart, String> {
    let cdir = dir.join("checkpoints");
    let windows = windows_in(&cdir);
    if windows.is_empty() {
        return Err(format!(
            "cannot restart: no coupler checkpoint (coupler_<window>.json) in {} (was the run made with checkpoint_interval / --checkpoint-every?)",
            cdir.display()
        ));
    }
    // Every coupler checkpoint must be readable: a corrupt one is refused, not skipped.
    let mut parsed = Vec::new();
    for &w in &windows {
        let path = coupler_file(dir, w);
        parsed.push((w, path.clone(), read(&path, w)?));
    }
    let common = parsed.iter().rev().find(|(w, _, _)| {
        [Role::Fluid, Role::Solid]
            .iter()
            .all(|r| participant_file(dir, *r, *w).is_file())
    });
    let Some((w, path, v)) = common else {
        let newest = windows[windows.len() - 1];
        return Err(format!(
            "cannot restart: no window with checkpoints of the coupler and both participants in {} (coupler windows {windows:?}; e.g. {} or {} is missing)",
            dir.display(),
            participant_file(dir, Role::Fluid, newest).display(),
            participant_file(dir, Role::Solid, newest).display()
        ));
    };
    let want = case_hash(case);
    let found = v["case_hash"].as_str().unwrap_or_default();
    if found != want {
        let now = physics(case);
        let diffs: Vec<String> = now
            .iter()
            .filter(|(k, val)| v["physics"][*k].as_str() != Some(val.as_str()))
            .map(|(k, val)| {
                format!(
                    "{k} = {val} (checkpoint: {})",
                    v["physics"][*k].as_str().unwrap_or("?")
                )
            })
            .collect();
        return Err(format!(
            "cannot restart from {}: the case's physics differ from the checkpointed run's (case_hash {want} vs {found}): {}",
            path.display(),
            if diffs.is_empty() {
                "unknown keys".to_string()
            } else {
                diffs.join(", ")
            }
        ));
    }
    let num = |k: &str| {
        v[k].as_f64()
            .ok_or_else(|| format!("cannot restart: {}: `{k}` is missing", path.display()))
    };
    let time_window = num("time_window")?;
    let time = *w as f64 * time_window;
    if time >= case.end_time * (1.0 - 1e-9) {
        return Err(format!(
            "cannot restart from {}: it is at t = {time} s (window {w}), not before end_time = {} s: nothing to continue, raise --end-time",
            path.display(),
            case.end_time
        ));
    }
    let abs = |p: PathBuf| std::path::absolute(&p).unwrap_or(p);
    Ok(Restart {
        window: *w,
        time,
        checkpoint: abs(path.clone()),
        participants: [
            abs(participant_file(dir, Role::Fluid, *w)),
            abs(participant_file(dir, Role::Solid, *w)),
        ],
        scheme: v["scheme"].as_str().unwrap_or_default().to_string(),
        time_window,
        substeps: num("substeps")? as u32,
        run_id: v["run_id"].as_str().unwrap_or_default().to_string(),
        scheme_state: v["scheme_state"].clone(),
    })
}

/// Reads and checks one coupler checkpoint (format, version, window).
fn read(path: &Path, window: u64) -> Result<Value, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot restart: cannot read {}: {e}", path.display()))?;
    let v: Value = serde_json::from_str(&text).map_err(|e| {
        format!(
            "cannot restart: {} is not a coupler checkpoint (not JSON: {e})",
            path.display()
        )
    })?;
    if v["format"].as_str() != Some(FORMAT) {
        return Err(format!(
            "cannot restart: {}: `format` is {}, not \"{FORMAT}\"",
            path.display(),
            v["format"]
        ));
    }
    if v["version"].as_u64() != Some(VERSION) {
        return Err(format!(
            "cannot restart: {}: `version` is {}, this coupler reads version {VERSION}",
            path.display(),
            v["version"]
        ));
    }
    if v["window"].as_u64() != Some(window) {
        return Err(format!(
            "cannot restart: {}: `window` is {}, the file name says {window}",
            path.display(),
            v["window"]
        ));
    }
    for k in ["scheme", "case_hash"] {
        if !v[k].is_string() {
            return Err(format!(
                "cannot restart: {}: `{k}` is missing",
                path.display()
            ));
        }
    }
    for k in ["time_window", "substeps"] {
        if !v[k].is_number() {
            return Err(format!(
                "cannot restart: {}: `{k}` is missing",
                path.display()
            ));
        }
    }
    Ok(v)
}

/// `checkpoint_every` for a plan: `max(1, round(interval / dt_w))` windows, 0 without an interval.
pub fn every(interval: Option<f64>, dt_w: f64) -> u64 {
    interval.map_or(0, |i| ((i / dt_w).round() as u64).max(1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoint_every_rounds_to_whole_windows() {
        assert_eq!(every(None, 4e-4), 0);
        assert_eq!(every(Some(0.01), 4e-4), 25);
        assert_eq!(every(Some(0.0101), 4e-4), 25);
        assert_eq!(every(Some(1e-5), 4e-4), 1);
    }

    #[test]
    fn file_names() {
        let o = Path::new("/o");
        assert_eq!(
            coupler_file(o, 125),
            Path::new("/o/checkpoints/coupler_0000000125.json")
        );
        assert_eq!(
            participant_file(o, Role::Solid, 7),
            Path::new("/o/solid/checkpoints/solid_w0000000007.ckpt")
        );
    }
}

//! Memory budget: a case is sized from its keys before a single particle is generated, and refused with
//! a located error when it would not fit the machine.
//!
//! Each solver counts what it would allocate (particles from the lattice counts of its boxes, grid cells
//! from its domain) with the per-item figures measured in `docs/benchmarks.md` ("Memory"), and calls
//! [`check`]. The limit is the machine's memory (`MemTotal` in `/proc/meminfo`, or the cgroup's
//! `memory.max` when smaller); `SPILLWAY_MAX_MEMORY` overrides it: a size in GiB (`SPILLWAY_MAX_MEMORY=200`)
//! for a bigger machine than the one detected, or `unlimited` to skip the check. The coupler's children
//! inherit it, so one setting covers a coupled run.

use crate::case::Checker;

/// The environment variable that overrides the detected memory (GiB, or `unlimited`).
pub const ENV: &str = "SPILLWAY_MAX_MEMORY";

/// One kind of thing a run allocates: how many, and the bytes each takes.
#[derive(Clone, Debug)]
pub struct Item {
    /// What it is, for the message (`fluid and wall particles`).
    pub what: &'static str,
    /// How many (f64: an absurd case must not overflow the count).
    pub count: f64,
    /// Bytes per item (measured, `docs/benchmarks.md`).
    pub bytes_each: f64,
}

/// The limit in bytes, with where it came from; `Ok(None)`: no limit (unlimited, or not detectable).
pub fn limit() -> Result<Option<(f64, String)>, String> {
    match std::env::var(ENV) {
        Ok(v) => parse_override(&v),
        Err(_) => Ok(detected().map(|b| (b, "this machine's memory".to_string()))),
    }
}

fn parse_override(v: &str) -> Result<Option<(f64, String)>, String> {
    let t = v.trim();
    if t.eq_ignore_ascii_case("unlimited") {
        return Ok(None);
    }
    match t.parse::<f64>() {
        Ok(g) if g.is_finite() && g > 0.0 => Ok(Some((g * GIB, format!("{ENV}={t} GiB")))),
        _ => Err(format!(
            "{ENV}={v:?} is not a memory size: give a positive number of GiB, or `unlimited`"
        )),
    }
}

const GIB: f64 = 1024.0 * 1024.0 * 1024.0;

/// The machine's memory in bytes (the smaller of `MemTotal` and a cgroup v2 `memory.max`), if known.
pub fn detected() -> Option<f64> {
    let total = std::fs::read_to_string("/proc/meminfo").ok().and_then(|s| {
        s.lines()
            .find(|l| l.starts_with("MemTotal:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
            .map(|kb| kb * 1024.0)
    });
    let cgroup = std::fs::read_to_string("/sys/fs/cgroup/memory.max")
        .ok()
        .and_then(|s| s.trim().parse::<f64>().ok());
    match (total, cgroup) {
        (Some(t), Some(c)) => Some(t.min(c)),
        (t, c) => t.or(c),
    }
}

/// Formats a byte count as GiB/MiB.
pub fn human(bytes: f64) -> String {
    if bytes >= 1e4 * GIB {
        format!("{:.1e} GiB", bytes / GIB)
    } else if bytes >= GIB {
        format!("{:.1} GiB", bytes / GIB)
    } else {
        format!("{:.0} MiB", bytes / (1024.0 * 1024.0))
    }
}

/// Formats a count with thousands separators (or in scientific notation past 1e12).
pub fn count(n: f64) -> String {
    if n.is_nan() || n >= 1e12 {
        return format!("{n:.2e}");
    }
    let digits = format!("{:.0}", n);
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// The bytes `items` need.
pub fn total(items: &[Item]) -> f64 {
    items.iter().map(|i| i.count * i.bytes_each).sum()
}

/// Records an error at `key` (the key that sets the size, e.g. `fluid.dx`) when `items` need more than
/// the limit; returns whether the case fits. A bad `SPILLWAY_MAX_MEMORY` is an error at `key` too.
pub fn check(ck: &mut Checker, key: &str, items: &[Item]) -> bool {
    let need = total(items);
    let (limit, source) = match limit() {
        Ok(Some(l)) => l,
        Ok(None) => return true,
        Err(e) => {
            ck.error(key, e);
            return false;
        }
    };
    if need <= limit {
        return true;
    }
    let parts: Vec<String> = items
        .iter()
        .filter(|i| i.count > 0.0)
        .map(|i| format!("{} {}", count(i.count), i.what))
        .collect();
    ck.error(
        key,
        format!(
            "the case would need about {} ({}), more than {} ({}); coarsen the spacing, or on a \
             machine with more memory set {ENV}=<GiB> (or `unlimited`) to go on",
            human(need),
            parts.join(", "),
            human(limit),
            source
        ),
    );
    false
}

/// Lattice sites along a side of length `len` at spacing `dx` (as `lattice::sites_across`, in f64 so an
/// absurd spacing cannot overflow).
pub fn sites(len: f64, dx: f64) -> f64 {
    (len / dx + 1e-4).floor().max(0.0)
}

/// Lattice sites filling the box `min..max` at `dx` (0 for a malformed box).
pub fn box_sites(min: &[f64], max: &[f64], dx: f64) -> f64 {
    if min.len() != max.len() || min.is_empty() {
        return 0.0;
    }
    min.iter().zip(max).map(|(a, b)| sites(b - a, dx)).product()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_parse() {
        assert_eq!(parse_override("unlimited").unwrap(), None);
        let (b, _) = parse_override(" 2 ").unwrap().unwrap();
        assert_eq!(b, 2.0 * GIB);
        assert!(parse_override("lots").is_err());
        assert!(parse_override("-1").is_err());
        assert!(parse_override("0").is_err());
    }

    #[test]
    fn counts_without_overflow() {
        // A 1 m cube at 1 nm: 1e27 sites, far past usize, still a finite f64.
        let n = box_sites(&[0.0; 3], &[1.0; 3], 1e-9);
        assert!((n / 1e27 - 1.0).abs() < 1e-6, "{n}");
        assert_eq!(box_sites(&[0.0, 0.0], &[0.146, 0.292], 0.002), 73.0 * 146.0);
        assert_eq!(count(1234567.0), "1,234,567");
        assert_eq!(count(12.0), "12");
    }

    #[test]
    fn detects_this_machine() {
        // Every Linux machine has /proc/meminfo; the figure is at least 256 MiB.
        if cfg!(target_os = "linux") {
            assert!(detected().unwrap() > 256.0 * 1024.0 * 1024.0);
        }
    }
}

//! The framing every solver's checkpoints share (`DIR/checkpoints/<prefix>_<step>.ckpt` standalone,
//! `<prefix>_w<window>.ckpt` in a coupled run, in the container of [`super::checkpoint`]): a JSON header
//! with the participant, the case hash (the physics: a restart may change only what the case schema's
//! `blank_schedule` blanks, and the probes), a hash of the geometry the solver rebuilds from the case
//! (reference particles, mesh nodes, with their clamped flags; empty where nothing is rebuilt), the
//! loop's state, the coupled window and the solver's own header fields; the solver's exact state goes in
//! named sections. Reading refuses, touching no output, a file of another participant, of other physics
//! or of another geometry, naming the file.

use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context};
use nalgebra::Vector3;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::checkpoint::{self, f64_bytes, fnv1a, Checkpoint};

/// Checkpoints of each kind kept (older ones are deleted).
pub const KEEP: usize = 3;

/// No loop fields beyond the shared ones.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct NoExtra {}

/// The stepping loop's own state.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct LoopState<E = NoExtra> {
    /// Simulated time, s.
    pub t: f64,
    /// Steps taken.
    pub steps: u64,
    /// Scheduled outputs written (the next one's index on the output schedule).
    pub k_out: u64,
    /// Probe samples written.
    pub k_probe: u64,
    /// Checkpoints written on the checkpoint schedule.
    pub k_ckpt: u64,
    /// Smallest and largest step so far, s (as bits: the smallest is infinite before the first step,
    /// which JSON cannot hold).
    #[serde(with = "bits2")]
    pub dt_range: [f64; 2],
    /// Time of the last output.
    pub last_output: Option<f64>,
    /// The solver's own loop fields (flattened into the header's `state`).
    #[serde(flatten)]
    pub extra: E,
}

mod bits2 {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(v: &[f64; 2], s: S) -> Result<S::Ok, S::Error> {
        [v[0].to_bits(), v[1].to_bits()].serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[f64; 2], D::Error> {
        let b = <[u64; 2]>::deserialize(d)?;
        Ok([f64::from_bits(b[0]), f64::from_bits(b[1])])
    }
}

#[derive(Serialize, Deserialize)]
struct Header<T, E> {
    participant: String,
    case_hash: String,
    geometry_hash: String,
    state: LoopState<E>,
    /// The window boundary of a coupled run's checkpoint (absent in standalone checkpoints).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    window: Option<u64>,
    solver: T,
}

/// Hash of a case's text (the case with what may change on restart blanked, serialised).
pub fn text_hash(text: &str) -> String {
    format!("{:016x}", fnv1a(text.as_bytes()))
}

/// Hash of a rebuilt geometry: the bits of every point (reference particles, mesh nodes) and the
/// clamped flags.
pub fn geometry_hash(points: &[Vector3<f64>], clamped: &[bool]) -> String {
    let mut bytes = f64_bytes(points.iter().flat_map(|x| [x[0], x[1], x[2]]));
    bytes.extend(clamped.iter().map(|c| *c as u8));
    format!("{:016x}", fnv1a(&bytes))
}

/// Who wrote a checkpoint and what it must match.
#[derive(Clone, Copy, Debug)]
pub struct Identity<'a> {
    /// The file name prefix (`fluid`, `solid`: the coupler's restart search finds them by it).
    pub prefix: &'a str,
    /// The participant's name in the header (`fluid`, `solid` for the SPH solid, `fem-solid`).
    pub participant: &'a str,
    /// [`case_hash`] of the case.
    pub case_hash: &'a str,
    /// [`geometry_hash`] of the rebuilt geometry.
    pub geometry_hash: &'a str,
}

/// A solver's checkpoint identity, owned: the participant and the hashes of a case and its geometry.
pub struct Hashes {
    prefix: &'static str,
    participant: &'static str,
    case: String,
    geometry: String,
}

impl Hashes {
    /// `participant`'s identity for a case hashing to `case` ([`case_hash`]) and a geometry hashing to
    /// `geometry` ([`geometry_hash`]).
    pub fn new(
        prefix: &'static str,
        participant: &'static str,
        case: String,
        geometry: String,
    ) -> Self {
        Self {
            prefix,
            participant,
            case,
            geometry,
        }
    }

    /// The identity a checkpoint is written with and must match.
    pub fn id(&self) -> Identity<'_> {
        Identity {
            prefix: self.prefix,
            participant: self.participant,
            case_hash: &self.case,
            geometry_hash: &self.geometry,
        }
    }
}

/// The file name of a checkpoint: `<prefix>_<steps>.ckpt` standalone, `<prefix>_w<window>.ckpt` coupled.
pub fn file_name(prefix: &str, window: Option<u64>, steps: u64) -> String {
    match window {
        Some(w) => format!("{prefix}_w{w:010}.ckpt"),
        None => format!("{prefix}_{steps:010}.ckpt"),
    }
}

/// Writes a checkpoint into `dir/checkpoints/` ([`file_name`]) with the solver's header fields `solver`
/// and state `sections`, and prunes all but the newest [`KEEP`] of its kind (standalone and coupled
/// apart).
pub fn write<T: Serialize, E: Serialize + Clone>(
    dir: &Path,
    id: &Identity<'_>,
    window: Option<u64>,
    state: &LoopState<E>,
    solver: &T,
    sections: &[(&str, Vec<u8>)],
) -> anyhow::Result<PathBuf> {
    let cdir = dir.join("checkpoints");
    std::fs::create_dir_all(&cdir).with_context(|| format!("creating {}", cdir.display()))?;
    let header = Header::<&T, E> {
        participant: id.participant.into(),
        case_hash: id.case_hash.into(),
        geometry_hash: id.geometry_hash.into(),
        state: state.clone(),
        window,
        solver,
    };
    let path = cdir.join(file_name(id.prefix, window, state.steps));
    checkpoint::write(&path, &serde_json::to_string(&header)?, sections)
        .with_context(|| format!("writing {}", path.display()))?;
    let coupled = format!("{}_w", id.prefix);
    let all: Vec<PathBuf> = checkpoint::list(&cdir, id.prefix)
        .into_iter()
        .filter(|p| {
            let n = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            n.starts_with(&coupled) == window.is_some()
        })
        .collect();
    if all.len() > KEEP {
        for p in &all[..all.len() - KEEP] {
            let _ = std::fs::remove_file(p);
        }
    }
    Ok(path)
}

/// A checkpoint read back.
pub struct Restored<T, E = NoExtra> {
    /// The loop's state.
    pub state: LoopState<E>,
    /// The coupled run's window boundary, for a participant's checkpoint.
    pub window: Option<u64>,
    /// The solver's header fields.
    pub solver: T,
    /// The file, for its sections.
    pub file: Checkpoint,
}

/// Reads `path`, checking format, participant and case physics, then the solver's header fields with
/// `check` (sizes: a clearer message than the geometry hash's), then the geometry.
pub fn read<T: DeserializeOwned, E: DeserializeOwned>(
    path: &Path,
    id: &Identity<'_>,
    check: impl FnOnce(&T) -> anyhow::Result<()>,
) -> anyhow::Result<Restored<T, E>> {
    let c = Checkpoint::read(path)?;
    let h: Header<T, E> = serde_json::from_str(&c.header).map_err(|e| {
        // another participant's header has other fields: name it when it can be read
        let who = serde_json::from_str::<serde_json::Value>(&c.header)
            .ok()
            .and_then(|v| v["participant"].as_str().map(String::from));
        match who {
            Some(p) if p != id.participant => anyhow!(
                "checkpoint {} belongs to `{p}`, not `{}`",
                path.display(),
                id.participant
            ),
            _ => anyhow!("checkpoint {} is corrupt: bad header: {e}", path.display()),
        }
    })?;
    if h.participant != id.participant {
        bail!(
            "checkpoint {} belongs to `{}`, not `{}`",
            path.display(),
            h.participant,
            id.participant
        );
    }
    if h.case_hash != id.case_hash {
        bail!(
            "checkpoint {} was written for a case with other physics (hash {} against this case's {}); only name, end_time, the probes and the output, probe and checkpoint intervals may change on restart",
            path.display(),
            h.case_hash,
            id.case_hash
        );
    }
    check(&h.solver).with_context(|| format!("checkpoint {}", path.display()))?;
    if h.geometry_hash != id.geometry_hash {
        bail!(
            "checkpoint {} was written for another geometry (hash {} against this case's {}): the particles or mesh built from this case differ",
            path.display(),
            h.geometry_hash,
            id.geometry_hash
        );
    }
    Ok(Restored {
        state: h.state,
        window: h.window,
        solver: h.solver,
        file: c,
    })
}

/// A section of `r` as `f64`s, its absence or bad length an error naming `path`.
pub fn section_f64<T, E>(r: &Restored<T, E>, path: &Path, name: &str) -> anyhow::Result<Vec<f64>> {
    r.file
        .section(name)
        .map(checkpoint::to_f64)
        .map_err(|e| anyhow!("checkpoint {}: {e}", path.display()))
}

/// The check every restart makes of a restored loop state against the case's end time, and of a
/// coupled checkpoint given to a standalone run.
pub fn check_standalone<E>(
    state: &LoopState<E>,
    window: Option<u64>,
    path: &Path,
    end_time: f64,
) -> anyhow::Result<()> {
    if window.is_some() {
        bail!(
            "checkpoint {} is of a coupled run; restart it with coupler run --restart",
            path.display()
        );
    }
    if state.t >= end_time {
        bail!(
            "checkpoint {} is at t = {} s, not before end_time = {} s: nothing to continue (raise --end-time)",
            path.display(),
            state.t,
            end_time
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The loop state and solver fields come back bit for bit (an infinite step minimum); other
    /// physics, geometry or participant are refused naming the file, the solver's check runs before the
    /// geometry's, a truncated file is corrupt, and each kind is pruned apart.
    #[test]
    fn round_trip_and_refusals() {
        let dir = tempfile::tempdir().unwrap();
        let ls = LoopState {
            t: 0.1 + 0.2,
            steps: 42,
            k_out: 3,
            k_probe: 9,
            k_ckpt: 1,
            dt_range: [f64::INFINITY, 1.0 / 3.0],
            last_output: Some(0.04),
            extra: NoExtra {},
        };
        let id = Identity {
            prefix: "solid",
            participant: "solid",
            case_hash: "h",
            geometry_hash: "g",
        };
        let p = write(dir.path(), &id, None, &ls, &7u32, &[("x", vec![1, 2])]).unwrap();
        assert!(p.ends_with("checkpoints/solid_0000000042.ckpt"));
        assert_eq!(
            checkpoint::resolve("latest", dir.path(), "solid").unwrap(),
            p
        );
        let r = read::<u32, NoExtra>(&p, &id, |_| Ok(())).unwrap();
        assert_eq!(r.state, ls);
        assert_eq!(r.solver, 7);
        assert_eq!(r.file.section("x").unwrap(), &[1, 2]);
        let err = |e: anyhow::Error| format!("{e:#}");
        let with = |case_hash, geometry_hash, participant| Identity {
            prefix: "solid",
            participant,
            case_hash,
            geometry_hash,
        };
        let e = err(
            read::<u32, NoExtra>(&p, &with("x", "g", "solid"), |_| Ok(()))
                .err()
                .unwrap(),
        );
        assert!(
            e.contains("other physics") && e.contains("solid_0000000042"),
            "{e}"
        );
        let e = err(
            read::<u32, NoExtra>(&p, &with("h", "x", "solid"), |_| Ok(()))
                .err()
                .unwrap(),
        );
        assert!(e.contains("another geometry"), "{e}");
        let e = err(
            read::<u32, NoExtra>(&p, &with("h", "g", "fem-solid"), |_| Ok(()))
                .err()
                .unwrap(),
        );
        assert!(e.contains("belongs to `solid`"), "{e}");
        let e = err(
            read::<u32, NoExtra>(&p, &with("h", "x", "solid"), |_| bail!("sizes differ"))
                .err()
                .unwrap(),
        );
        assert!(e.contains("sizes differ"), "{e}");
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() - 3]).unwrap();
        assert!(err(read::<u32, NoExtra>(&p, &id, |_| Ok(())).err().unwrap()).contains("corrupt"));
        // pruning: four coupled checkpoints keep three, and leave the standalone one alone
        for w in 1..=4u64 {
            write(dir.path(), &id, Some(w), &ls, &0u32, &[]).unwrap();
        }
        let names = checkpoint::list(&dir.path().join("checkpoints"), "solid");
        assert_eq!(names.len(), 4, "{names:?}");
        assert!(!names.iter().any(|n| n.ends_with("solid_w0000000001.ckpt")));
    }
}

//! Checkpoint files: a versioned container of named binary sections with a JSON header and a checksum.
//!
//! Layout (little-endian): the magic `SPILLWAY-CKPT\n`, `u32` format version, `u64` header length and
//! the header (JSON), `u32` section count, then per section `u32` name length, name, `u64` byte length,
//! bytes; last, a `u64` FNV-1a hash of everything before it. A truncated or altered file fails the hash;
//! a file of another format version is refused by its version before anything else is read. Files are
//! written through a temporary name and a rename, so a crash while writing never leaves a corrupt latest
//! checkpoint.

use std::path::{Path, PathBuf};

use super::atomic::write_atomic;

/// The container's format version.
pub const FORMAT_VERSION: u32 = 1;
const MAGIC: &[u8] = b"SPILLWAY-CKPT\n";

/// Why a checkpoint cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The file cannot be read.
    #[error("cannot read checkpoint {0}: {1}")]
    Io(PathBuf, std::io::Error),
    /// Not a checkpoint, truncated, or altered.
    #[error("checkpoint {0} is corrupt: {1}")]
    Corrupt(PathBuf, String),
    /// Written by another format version.
    #[error("checkpoint {0} has format version {1}; this build reads version {FORMAT_VERSION}")]
    Version(PathBuf, u32),
    /// No checkpoint where one was asked for.
    #[error("no checkpoint in {0}")]
    Missing(PathBuf),
}

/// FNV-1a, 64 bit.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

/// Writes a checkpoint with `header` (JSON text) and `sections`.
pub fn write(path: &Path, header: &str, sections: &[(&str, Vec<u8>)]) -> std::io::Result<()> {
    let mut out = Vec::new();
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(header.len() as u64).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(&(sections.len() as u32).to_le_bytes());
    for (name, bytes) in sections {
        out.extend_from_slice(&(name.len() as u32).to_le_bytes());
        out.extend_from_slice(name.as_bytes());
        out.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
        out.extend_from_slice(bytes);
    }
    let h = fnv1a(&out);
    out.extend_from_slice(&h.to_le_bytes());
    write_atomic(path, &out)
}

/// A checkpoint read back: its header and sections.
#[derive(Debug)]
pub struct Checkpoint {
    /// The file.
    pub path: PathBuf,
    /// The JSON header.
    pub header: String,
    /// Named sections, in file order.
    pub sections: Vec<(String, Vec<u8>)>,
}

impl Checkpoint {
    /// Reads and verifies `path`.
    pub fn read(path: &Path) -> Result<Self, CheckpointError> {
        let p = path.to_path_buf();
        let bytes = std::fs::read(path).map_err(|e| CheckpointError::Io(p.clone(), e))?;
        let bad = |m: &str| CheckpointError::Corrupt(p.clone(), m.to_string());
        if bytes.len() < MAGIC.len() + 4 + 8 || &bytes[..MAGIC.len()] != MAGIC {
            return Err(bad("not a Spillway checkpoint (bad magic)"));
        }
        let version = u32::from_le_bytes(bytes[MAGIC.len()..MAGIC.len() + 4].try_into().unwrap());
        if version != FORMAT_VERSION {
            return Err(CheckpointError::Version(p, version));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 8);
        if fnv1a(body) != u64::from_le_bytes(tail.try_into().unwrap()) {
            return Err(bad("checksum mismatch (truncated or altered)"));
        }
        let mut at = MAGIC.len() + 4;
        let mut take = |n: usize| -> Result<&[u8], CheckpointError> {
            let s = body.get(at..at + n).ok_or_else(|| bad("truncated"))?;
            at += n;
            Ok(s)
        };
        let hl = u64::from_le_bytes(take(8)?.try_into().unwrap()) as usize;
        let header =
            String::from_utf8(take(hl)?.to_vec()).map_err(|_| bad("header is not UTF-8"))?;
        let ns = u32::from_le_bytes(take(4)?.try_into().unwrap());
        let mut sections = Vec::new();
        for _ in 0..ns {
            let nl = u32::from_le_bytes(take(4)?.try_into().unwrap()) as usize;
            let name = String::from_utf8(take(nl)?.to_vec()).map_err(|_| bad("section name"))?;
            let bl = u64::from_le_bytes(take(8)?.try_into().unwrap()) as usize;
            sections.push((name, take(bl)?.to_vec()));
        }
        Ok(Self {
            path: p,
            header,
            sections,
        })
    }

    /// The bytes of section `name`.
    pub fn section(&self, name: &str) -> Result<&[u8], CheckpointError> {
        self.sections
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, b)| b.as_slice())
            .ok_or_else(|| {
                CheckpointError::Corrupt(self.path.clone(), format!("no section `{name}`"))
            })
    }
}

/// `f32` values as little-endian bytes.
pub fn f32_bytes(v: impl IntoIterator<Item = f32>) -> Vec<u8> {
    v.into_iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// `u32` values as little-endian bytes.
pub fn u32_bytes(v: impl IntoIterator<Item = u32>) -> Vec<u8> {
    v.into_iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// `f64` values as little-endian bytes (exact: the bits are kept).
pub fn f64_bytes(v: impl IntoIterator<Item = f64>) -> Vec<u8> {
    v.into_iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Little-endian bytes as `f64` values.
pub fn to_f64(b: &[u8]) -> Vec<f64> {
    b.chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

/// Little-endian bytes as `f32` values.
pub fn to_f32(b: &[u8]) -> Vec<f32> {
    b.chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

/// Little-endian bytes as `u32` values.
pub fn to_u32(b: &[u8]) -> Vec<u32> {
    b.chunks_exact(4)
        .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

/// The checkpoint files `<prefix>_NNNNNN.ckpt` in `dir`, oldest first.
pub fn list(dir: &Path, prefix: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                        n.starts_with(&format!("{prefix}_")) && n.ends_with(".ckpt")
                    })
                })
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// The checkpoint of `prefix` that `--restart ARG` names: `latest` (the newest in `out/checkpoints`), a
/// folder (its newest, or its `checkpoints/` folder's newest) or a file.
pub fn resolve(arg: &str, out: &Path, prefix: &str) -> Result<PathBuf, CheckpointError> {
    let dir = if arg == "latest" {
        out.join("checkpoints")
    } else {
        PathBuf::from(arg)
    };
    if dir.is_file() {
        return Ok(dir);
    }
    let inner = if dir.join("checkpoints").is_dir() {
        dir.join("checkpoints")
    } else {
        dir.clone()
    };
    list(&inner, prefix)
        .pop()
        .ok_or(CheckpointError::Missing(inner))
}

/// Deletes all but the newest `keep` checkpoints of `prefix` in `dir`.
pub fn prune(dir: &Path, prefix: &str, keep: usize) {
    let all = list(dir, prefix);
    if all.len() > keep {
        for p in &all[..all.len() - keep] {
            let _ = std::fs::remove_file(p);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_corruption() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a_000001.ckpt");
        write(
            &p,
            "{\"t\":1}",
            &[
                ("x", f32_bytes([1.0, 2.0])),
                ("id", u32_bytes([7])),
                ("y", f64_bytes([0.1, -0.0, f64::MIN_POSITIVE])),
            ],
        )
        .unwrap();
        let c = Checkpoint::read(&p).unwrap();
        let y = to_f64(c.section("y").unwrap());
        assert_eq!(
            y.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            [0.1, -0.0, f64::MIN_POSITIVE].map(f64::to_bits)
        );
        assert_eq!(c.header, "{\"t\":1}");
        assert_eq!(to_f32(c.section("x").unwrap()), vec![1.0, 2.0]);
        assert_eq!(to_u32(c.section("id").unwrap()), vec![7]);
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() - 5]).unwrap();
        assert!(matches!(
            Checkpoint::read(&p),
            Err(CheckpointError::Corrupt(..))
        ));
        let mut flipped = bytes.clone();
        flipped[30] ^= 1;
        std::fs::write(&p, &flipped).unwrap();
        assert!(matches!(
            Checkpoint::read(&p),
            Err(CheckpointError::Corrupt(..))
        ));
        let mut other = bytes.clone();
        other[MAGIC.len()] = 9;
        std::fs::write(&p, &other).unwrap();
        assert!(matches!(
            Checkpoint::read(&p),
            Err(CheckpointError::Version(_, 9))
        ));
    }
}

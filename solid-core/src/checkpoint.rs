//! The checkpoints of every solid solver: the shared framing (`spillway_infra::io::frame`) with the solids'
//! prefix (`solid_<step>.ckpt` standalone, `solid_w<window>.ckpt` coupled) and the hash of the physics of
//! a `[solid]` case with the solver's own section.

use std::path::{Path, PathBuf};

use spillway_infra::io::checkpoint::{self, CheckpointError};

use crate::case::SolidCase;

pub use spillway_infra::io::frame::{
    check_standalone, geometry_hash, read, section_f64, write, Hashes, Identity, LoopState,
    Restored, KEEP,
};

/// File name prefix of solid checkpoints (the coupler's restart search finds them by it).
pub const PREFIX: &str = "solid";

/// Hash of the physics of a resolved case: the case with its name, end time, intervals and probes
/// blanked, and the solver's own section (`section`, defaults filled) appended.
pub fn case_hash(case: &SolidCase, section: Option<&str>) -> String {
    let mut c = case.clone();
    c.blank_schedule();
    c.solid.probes = None;
    let mut text = toml::to_string(&c).unwrap_or_default();
    if let Some(s) = section {
        text.push_str(s);
    }
    spillway_infra::io::frame::text_hash(&text)
}

/// A solid's checkpoint identity: [`PREFIX`], `participant`, and the hashes of a case ([`case_hash`])
/// and of its rebuilt geometry ([`geometry_hash`]).
pub fn hashes(participant: &'static str, case: String, geometry: String) -> Hashes {
    Hashes::new(PREFIX, participant, case, geometry)
}

/// The checkpoint that `--restart ARG` names: `latest` (the newest in `out/checkpoints`), a folder (its
/// newest) or a file.
pub fn resolve(arg: &str, out: &Path) -> Result<PathBuf, CheckpointError> {
    checkpoint::resolve(arg, out, PREFIX)
}

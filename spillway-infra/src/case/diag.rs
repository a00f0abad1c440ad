//! Located case-file errors and the checker that collects them.

use std::fmt;
use std::path::{Path, PathBuf};

use super::node::{Node, Origin};

/// One problem in a case: which key, where, and what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    /// Dotted key path (`fluid.blocks[0].min`); empty for the whole file.
    pub key: String,
    /// Where the key (or the table that should hold it) is written.
    pub origin: Origin,
    /// What is wrong, and what would be right.
    pub message: String,
}

impl Diagnostic {
    /// A problem located at the top of the file.
    pub fn at_file(key: String, message: String) -> Self {
        Self {
            key,
            origin: Origin::File { line: 1, col: 1 },
            message,
        }
    }
}

/// All the problems found in one case file.
#[derive(Clone, Debug, PartialEq)]
pub struct CaseError {
    /// The case file.
    pub file: PathBuf,
    /// Every problem found, in the order found.
    pub diagnostics: Vec<Diagnostic>,
}

impl CaseError {
    /// An error with one diagnostic.
    pub fn single(file: &Path, d: Diagnostic) -> Self {
        Self {
            file: file.to_path_buf(),
            diagnostics: vec![d],
        }
    }
}

impl fmt::Display for CaseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = self.diagnostics.len();
        writeln!(
            f,
            "{}: {} error{} in the case",
            self.file.display(),
            n,
            if n == 1 { "" } else { "s" }
        )?;
        for d in &self.diagnostics {
            let key = if d.key.is_empty() {
                String::new()
            } else {
                format!("key `{}`: ", d.key)
            };
            match &d.origin {
                Origin::File { line, col } => writeln!(
                    f,
                    "  {}:{line}:{col}: {key}{}",
                    self.file.display(),
                    d.message
                )?,
                Origin::Override(arg) => writeln!(f, "  --set {arg}: {key}{}", d.message)?,
            }
        }
        Ok(())
    }
}

impl std::error::Error for CaseError {}

/// Collects diagnostics for one case file, locating each by its key path.
#[derive(Debug)]
pub struct Checker {
    file: PathBuf,
    tree: Node,
    diags: Vec<Diagnostic>,
    /// Keys read as placeholders (see [`Checker::mark_placeholder`]).
    placeholders: Vec<String>,
}

impl Checker {
    /// A checker for `file`, whose located tree is `tree`.
    pub fn new(file: &Path, tree: Node) -> Self {
        Self {
            file: file.to_path_buf(),
            tree,
            diags: Vec::new(),
            placeholders: Vec::new(),
        }
    }

    pub(crate) fn set_tree(&mut self, tree: Node) {
        self.tree = tree;
    }

    /// The located tree of the case (overrides applied).
    pub fn tree(&self) -> &Node {
        &self.tree
    }

    /// The case file's path.
    pub fn file(&self) -> &Path {
        &self.file
    }

    /// Adds a ready diagnostic.
    pub fn push(&mut self, d: Diagnostic) {
        if !self.diags.contains(&d) {
            self.diags.push(d);
        }
    }

    /// Marks `key` as read with a placeholder value (it was missing, of the wrong type or not one of its
    /// choices, and that error is recorded): no later check reports on it or on a key inside it, so a
    /// missing table is one error, not one per key it should have held.
    pub fn mark_placeholder(&mut self, key: String) {
        if !key.is_empty() && !self.placeholders.contains(&key) {
            self.placeholders.push(key);
        }
    }

    /// Whether `key` is a placeholder or lies inside one.
    pub fn is_placeholder(&self, key: &str) -> bool {
        self.placeholders.iter().any(|p| within(key, p))
    }

    /// Records that `key` is wrong, located at the key (or at its table when absent), unless an error is
    /// already recorded for that key or one inside it, or the key was read as a placeholder or lies
    /// inside one (a placeholder from a missing table or a type error must not produce a second,
    /// confusing message).
    pub fn error(&mut self, key: &str, message: impl Into<String>) {
        if self.has_error(key) || self.is_placeholder(key) {
            return;
        }
        let origin = self.tree.locate(key);
        self.push(Diagnostic {
            key: key.to_string(),
            origin,
            message: message.into(),
        });
    }

    /// Whether an error is already recorded for `key` or a key inside it.
    pub fn has_error(&self, key: &str) -> bool {
        self.diags.iter().any(|d| within(&d.key, key))
    }

    /// Number of errors so far.
    pub fn len(&self) -> usize {
        self.diags.len()
    }

    /// Whether no error was found.
    pub fn is_empty(&self) -> bool {
        self.diags.is_empty()
    }

    /// `value > 0` and finite.
    pub fn positive(&mut self, key: &str, value: f64, unit: &str) -> bool {
        if !(value.is_finite() && value > 0.0) {
            self.error(
                key,
                format!("must be a positive number (in {unit}), got {value}"),
            );
            return false;
        }
        true
    }

    /// `value >= 0` and finite.
    pub fn non_negative(&mut self, key: &str, value: f64, unit: &str) -> bool {
        if !(value.is_finite() && value >= 0.0) {
            self.error(
                key,
                format!("must be zero or positive (in {unit}), got {value}"),
            );
            return false;
        }
        true
    }

    /// `lo <= value <= hi` (or strict with `open`).
    pub fn in_range(&mut self, key: &str, value: f64, lo: f64, hi: f64, open: bool) -> bool {
        let ok = value.is_finite()
            && if open {
                value > lo && value < hi
            } else {
                value >= lo && value <= hi
            };
        if !ok {
            let (a, b) = if open { ("(", ")") } else { ("[", "]") };
            self.error(key, format!("must lie in {a}{lo}, {hi}{b}, got {value}"));
        }
        ok
    }

    /// A vector with exactly `dim` finite components.
    pub fn vector(&mut self, key: &str, v: &[f64], dim: usize) -> bool {
        if v.len() != dim {
            self.error(
                key,
                format!(
                    "must have {dim} components (the case's dimension), got {}",
                    v.len()
                ),
            );
            return false;
        }
        if v.iter().any(|x| !x.is_finite()) {
            self.error(key, "components must be finite numbers");
            return false;
        }
        true
    }

    /// Ends checking: `Ok` if nothing was found, else every diagnostic at once.
    pub fn finish(self) -> Result<(), CaseError> {
        if self.diags.is_empty() {
            Ok(())
        } else {
            Err(CaseError {
                file: self.file,
                diagnostics: self.diags,
            })
        }
    }
}

/// Whether `key` is `outer` or a key inside it (`outer.x`, `outer[0]`).
fn within(key: &str, outer: &str) -> bool {
    key == outer
        || (key.starts_with(outer)
            && matches!(key.as_bytes().get(outer.len()), Some(b'.') | Some(b'[')))
}

/// The keys every case file starts with (shared by the fluid, the solid and the coupled case), checked
/// in one place: a non-empty `name`, `dimension` 2 or 3, positive `end_time`, `output_interval` and
/// `probe_interval`, and a `gravity` of `dimension` components.
pub fn check_header(
    ck: &mut Checker,
    name: &str,
    dimension: u32,
    end_time: f64,
    output_interval: f64,
    probe_interval: Option<f64>,
    gravity: Option<&[f64]>,
) {
    if name.trim().is_empty() {
        ck.error("name", "must not be empty");
    }
    if !(dimension == 2 || dimension == 3) {
        ck.error("dimension", format!("must be 2 or 3, got {dimension}"));
    }
    ck.positive("end_time", end_time, "s");
    ck.positive("output_interval", output_interval, "s");
    if let Some(p) = probe_interval {
        ck.positive("probe_interval", p, "s");
    }
    if let Some(g) = gravity {
        if dimension == 2 || dimension == 3 {
            ck.vector("gravity", g, dimension as usize);
        }
    }
}

//! Case files: TOML read through serde into each solver's schema, with every error located.
//!
//! [`load`] parses a file into a located tree ([`node`]), applies `--set KEY=VALUE` overrides, and
//! deserialises it with a collecting deserializer ([`de`]) that does not stop at the first problem: an
//! unknown key (with a did-you-mean hint), a missing key, a wrong type and a bad choice are each recorded
//! with the file, key and line, and deserialisation carries on with a placeholder. A solver then checks
//! physical ranges with [`Checker`], which adds to the same list, so a user sees every error at once
//! before any stepping.
//!
//! Schema conventions: structs are `#[serde(deny_unknown_fields)]`; optional keys are `Option<T>` (the
//! solver fills in documented defaults, and the filled-in struct is written back as `case.toml`); vectors
//! are `Vec<f64>` whose length the checker compares with the case's dimension.

pub mod de;
pub mod diag;
pub mod header;
pub mod node;
pub mod suggest;

use std::path::{Path, PathBuf};

pub use diag::{check_header, CaseError, Checker, Diagnostic};
pub use header::BoxSpec;
pub use node::{Node, Origin};

/// A parsed case: the typed schema plus the located tree it came from (for locating later checks).
#[derive(Debug)]
pub struct Loaded<T> {
    /// The deserialised case (may hold placeholders if `checker` has errors).
    pub case: T,
    /// Collects errors; already holds the deserialisation errors.
    pub checker: Checker,
    /// The case file's directory (relative paths in the case are taken from here).
    pub dir: PathBuf,
    /// The case file's text (after overrides are applied the tree differs, the text does not).
    pub text: String,
}

/// Reads `path`, applies `overrides` (`KEY=VALUE`, dotted keys, TOML values; a value that is not valid
/// TOML is taken as a string) and deserialises into `T`, collecting errors.
///
/// Fails only when the file cannot be read or is not TOML at all; every other problem is in the returned
/// checker.
pub fn load<T: serde::de::DeserializeOwned>(
    path: &Path,
    overrides: &[String],
) -> Result<Loaded<T>, CaseError> {
    load_ignoring(path, overrides, &[])
}

/// As [`load`], with the keys in `ignore` removed before deserialising (after the overrides are applied,
/// so `--set` may name them). A coupled case holds `[fluid]`, `[solid]` and `[coupling]`; each
/// participant reads the shared header and its own section and leaves the others to their owners. A
/// dotted key (`solid.fem`) removes a nested table: a solver's own section inside a shared one. Every
/// removed key stays in the checker's tree (`Checker::tree`), so that its owner can read it with
/// [`section`] and a solver can read a key of another section it relies on, errors located.
pub fn load_ignoring<T: serde::de::DeserializeOwned>(
    path: &Path,
    overrides: &[String],
    ignore: &[&str],
) -> Result<Loaded<T>, CaseError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        CaseError::single(
            path,
            Diagnostic::at_file(String::new(), format!("cannot read the case file: {e}")),
        )
    })?;
    parse(&text, path, overrides, ignore)
}

/// As [`load`], from a string that came from `path`.
pub fn from_str<T: serde::de::DeserializeOwned>(
    text: &str,
    path: &Path,
    overrides: &[String],
) -> Result<Loaded<T>, CaseError> {
    parse(text, path, overrides, &[])
}

fn parse<T: serde::de::DeserializeOwned>(
    text: &str,
    path: &Path,
    overrides: &[String],
    ignore: &[&str],
) -> Result<Loaded<T>, CaseError> {
    let mut root = node::parse_document(text).map_err(|d| CaseError::single(path, d))?;
    let mut checker = Checker::new(path, root.clone());
    for ov in overrides {
        if let Err(d) = node::apply_override(&mut root, ov) {
            checker.push(d);
        }
    }
    // the checker's tree keeps every section, so that a solver can read (and locate errors in) a key
    // of another's it relies on, and its own sub-table (`section`)
    checker.set_tree(root.clone());
    if let node::Value::Table(entries) = &mut root.value {
        entries.retain(|e| !ignore.contains(&e.key.as_str()));
    }
    for path in ignore.iter().filter(|k| k.contains('.')) {
        root.remove(path);
    }
    let Some(case) = de::deserialize::<T>(&root, &mut checker) else {
        return Err(checker
            .finish()
            .expect_err("a failed deserialisation records an error"));
    };
    let dir = path
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    Ok(Loaded {
        case,
        checker,
        dir,
        text: text.to_string(),
    })
}

/// Deserialises the table at dotted `path` of the checker's tree (a solver's own section, removed from
/// the shared schema with a dotted `ignore` key) into `T`, recording every problem in `checker` located
/// under `path`. `Some(None)` when the case has no such table; `None` when it could not be read.
pub fn section<T: serde::de::DeserializeOwned>(
    checker: &mut Checker,
    path: &str,
) -> Option<Option<T>> {
    let Some(node) = checker.tree().get(path).cloned() else {
        return Some(None);
    };
    de::deserialize_at::<T>(&node, path, checker).map(Some)
}

#[cfg(test)]
mod tests;

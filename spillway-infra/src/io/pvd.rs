//! ParaView `.pvd` collection: the index of a time series of `.vtu` files, rewritten whole (atomically)
//! after every output so that a run that stops at any point still opens.

use std::path::{Path, PathBuf};

use super::atomic::write_atomic;

/// A `.pvd` time series being written.
#[derive(Debug)]
pub struct PvdSeries {
    path: PathBuf,
    entries: Vec<(f64, String)>,
}

impl PvdSeries {
    /// A new, empty series to be written at `path` (`.vtu` file names are relative to its folder).
    pub fn new(path: &Path) -> Self {
        Self {
            path: path.to_path_buf(),
            entries: Vec::new(),
        }
    }

    /// The series already at `path`, keeping its entries up to time `t_max` (a restart continues it).
    pub fn resume(path: &Path, t_max: f64) -> std::io::Result<Self> {
        let text = std::fs::read_to_string(path)?;
        let mut entries = Vec::new();
        for line in text.lines().filter(|l| l.contains("<DataSet")) {
            let attr = |name: &str| {
                line.split(&format!("{name}=\""))
                    .nth(1)
                    .and_then(|r| r.split('"').next())
                    .map(str::to_string)
            };
            if let (Some(t), Some(f)) = (attr("timestep"), attr("file")) {
                let t: f64 = t.parse().map_err(|_| {
                    std::io::Error::other(format!("bad timestep in {}", path.display()))
                })?;
                if t <= t_max {
                    entries.push((t, f));
                }
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            entries,
        })
    }

    /// Adds a file at time `t` and rewrites the index.
    pub fn push(&mut self, t: f64, relative_file: &str) -> std::io::Result<()> {
        self.entries.push((t, relative_file.to_string()));
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n<Collection>\n",
        );
        for (t, f) in &self.entries {
            s.push_str(&format!(
                "<DataSet timestep=\"{t:.9e}\" group=\"\" part=\"0\" file=\"{f}\"/>\n"
            ));
        }
        s.push_str("</Collection>\n</VTKFile>\n");
        write_atomic(&self.path, s.as_bytes())
    }

    /// Number of outputs so far.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether nothing was written yet.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

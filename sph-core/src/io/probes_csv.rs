//! `probes.csv`: `t` then one column per probe, one row per sample, flushed at every row.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// An open probe file.
pub struct ProbeCsv {
    out: BufWriter<File>,
    columns: usize,
}

impl ProbeCsv {
    /// Creates `path` with the header `t,<names...>`.
    pub fn create(path: &Path, names: &[String]) -> std::io::Result<Self> {
        let mut out = BufWriter::new(File::create(path)?);
        write!(out, "t")?;
        for n in names {
            write!(out, ",{n}")?;
        }
        writeln!(out)?;
        out.flush()?;
        Ok(Self {
            out,
            columns: names.len(),
        })
    }

    /// Appends one sample.
    pub fn row(&mut self, t: f64, values: &[f64]) -> std::io::Result<()> {
        debug_assert_eq!(values.len(), self.columns);
        write!(self.out, "{t:.9e}")?;
        for v in values {
            write!(self.out, ",{v:.9e}")?;
        }
        writeln!(self.out)?;
        self.out.flush()
    }
}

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

    /// Continues `path` after a restart: keeps the header (which must be `t,<names...>`) and the rows up
    /// to time `t_max`, and returns them as `(t, values)` with the file ready to append.
    pub fn resume(
        path: &Path,
        names: &[String],
        t_max: f64,
    ) -> std::io::Result<(Self, Vec<f64>, Vec<Vec<f64>>)> {
        let text = std::fs::read_to_string(path)?;
        let mut lines = text.lines();
        let header = format!("t,{}", names.join(","));
        let found = lines.next().unwrap_or_default();
        if found.trim_end_matches(',') != header.trim_end_matches(',') {
            return Err(std::io::Error::other(format!(
                "{}: header `{found}` is not this case's `{header}`",
                path.display()
            )));
        }
        let mut kept = header.clone() + "\n";
        let (mut ts, mut vals) = (Vec::new(), vec![Vec::new(); names.len()]);
        for line in lines {
            let cells: Vec<f64> = line.split(',').filter_map(|c| c.parse().ok()).collect();
            if cells.len() != names.len() + 1 || cells[0] > t_max {
                continue;
            }
            ts.push(cells[0]);
            for (v, c) in vals.iter_mut().zip(&cells[1..]) {
                v.push(*c);
            }
            kept.push_str(line);
            kept.push('\n');
        }
        std::fs::write(path, kept)?;
        let out = BufWriter::new(std::fs::OpenOptions::new().append(true).open(path)?);
        Ok((
            Self {
                out,
                columns: names.len(),
            },
            ts,
            vals,
        ))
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

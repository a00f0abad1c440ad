//! Progress of a run on stderr: an indicatif bar (simulated time, steps/s, ETA) on a terminal, plain
//! periodic log lines otherwise (CI logs, files).

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

/// Reports a run's progress.
pub struct Progress {
    bar: Option<ProgressBar>,
    end_time: f64,
    start: Instant,
    last_line: Instant,
    every: Duration,
}

impl Progress {
    /// Progress towards simulated time `end_time` (s).
    pub fn new(end_time: f64) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let b = ProgressBar::new(1_000_000);
            b.set_style(
                ProgressStyle::with_template(
                    "{bar:40} {percent:>3}% {msg} [{elapsed_precise} < {eta_precise}]",
                )
                .expect("valid template"),
            );
            b
        });
        Self {
            bar,
            end_time,
            start: Instant::now(),
            last_line: Instant::now(),
            every: Duration::from_secs(10),
        }
    }

    /// Updates with simulated time `t` after `steps` steps.
    pub fn update(&mut self, t: f64, steps: u64) {
        let frac = (t / self.end_time).clamp(0.0, 1.0);
        let rate = steps as f64 / self.start.elapsed().as_secs_f64().max(1e-9);
        if let Some(b) = &self.bar {
            b.set_position((frac * 1e6) as u64);
            b.set_message(format!("t = {t:.4} s, {rate:.0} steps/s"));
        } else if self.last_line.elapsed() >= self.every {
            self.last_line = Instant::now();
            let el = self.start.elapsed().as_secs_f64();
            let eta = if frac > 0.0 {
                el * (1.0 - frac) / frac
            } else {
                0.0
            };
            tracing::info!(
                "t = {t:.4} / {:.4} s ({:.1}%), {steps} steps, {rate:.0} steps/s, ETA {eta:.0} s",
                self.end_time,
                100.0 * frac
            );
        }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

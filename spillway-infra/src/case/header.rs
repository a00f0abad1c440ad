//! The header every solver's case starts with, declared once: [`case_schema!`](crate::case_schema)
//! writes a solver's case struct with the shared keys (`name`, `dimension`, `end_time`,
//! `output_interval`, `probe_interval`, `checkpoint_interval`, `gravity`) before its own, and the
//! methods every solver uses on them: the defaults, the checks and the blanking for a case hash. Also
//! the axis-aligned box both schemas use.

use serde::{Deserialize, Serialize};

use super::Checker;

/// An axis-aligned box.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    /// Lower corner, m.
    pub min: Vec<f64>,
    /// Upper corner, m.
    pub max: Vec<f64>,
}

/// Standard gravity, m/s^2.
pub const G: f64 = 9.81;

/// The header's defaults: `probe_interval` = `output_interval`, gravity `-G` along the last axis.
pub fn fill_header(
    dimension: u32,
    output_interval: f64,
    probe_interval: &mut Option<f64>,
    gravity: &mut Option<Vec<f64>>,
) {
    let dim = dimension as usize;
    probe_interval.get_or_insert(output_interval);
    gravity.get_or_insert_with(|| {
        let mut g = vec![0.0; dim.clamp(2, 3)];
        let last = g.len() - 1;
        g[last] = -G;
        g
    });
}

/// Checks `checkpoint_interval` (the rest of the header is [`super::check_header`]'s).
pub fn check_checkpoint_interval(ck: &mut Checker, checkpoint_interval: Option<f64>) {
    if let Some(v) = checkpoint_interval {
        ck.positive("checkpoint_interval", v, "s");
    }
}

/// Declares a solver's case schema: the shared header keys first, then the solver's own (each with its
/// doc comment), `#[serde(deny_unknown_fields)]`, with `fill_header_defaults`, `check_header` and
/// `blank_schedule` (what a restart may change, blanked for the case hash).
#[macro_export]
macro_rules! case_schema {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $( $(#[$fmeta:meta])* pub $field:ident : $ty:ty, )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $name {
            /// Case name; the default output folder is `results/<name>`.
            pub name: String,
            /// 2 (x-y, gravity along -y; a solid in plane strain) or 3 (gravity along -z).
            pub dimension: u32,
            /// Simulated end time, s.
            pub end_time: f64,
            /// Interval between outputs (`.vtu`), s.
            pub output_interval: f64,
            /// Interval between probe samples, s (default: `output_interval`).
            pub probe_interval: Option<f64>,
            /// Interval between checkpoints, s (default: none; `--checkpoint-every` on the command line).
            pub checkpoint_interval: Option<f64>,
            /// Gravity vector, m/s^2 (default `[0, -9.81]` in 2D, `[0, 0, -9.81]` in 3D).
            pub gravity: Option<Vec<f64>>,
            $( $(#[$fmeta])* pub $field: $ty, )*
        }

        impl $name {
            /// Fills the header's defaults (`probe_interval`, `gravity`).
            pub fn fill_header_defaults(&mut self) {
                $crate::case::header::fill_header(
                    self.dimension,
                    self.output_interval,
                    &mut self.probe_interval,
                    &mut self.gravity,
                );
            }

            /// Checks the header's keys.
            pub fn check_header(&self, ck: &mut $crate::case::Checker) {
                $crate::case::check_header(
                    ck,
                    &self.name,
                    self.dimension,
                    self.end_time,
                    self.output_interval,
                    self.probe_interval,
                    self.gravity.as_deref(),
                );
                $crate::case::header::check_checkpoint_interval(ck, self.checkpoint_interval);
            }

            /// Blanks what a restart may change (name, end time, output, probe and checkpoint
            /// intervals), for the case hash.
            pub fn blank_schedule(&mut self) {
                self.name = String::new();
                self.end_time = 0.0;
                self.output_interval = 0.0;
                self.probe_interval = None;
                self.checkpoint_interval = None;
            }
        }
    };
}

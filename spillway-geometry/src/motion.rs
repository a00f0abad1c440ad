//! Prescribed rigid motion of a named group of particles: the keys a case writes (`MotionSpec`), their
//! checks with located errors ([`resolve_motion`]), and the kinematics ([`Motion::pose`],
//! [`Pose::apply`]). No SPH: a solver asks for the group's pose at a time and moves its particles.
//!
//! A group's pose at time `t` is a translation `d(t)` and an angle `theta(t)` about an axis `n` through
//! a pivot `P` that the translation carries: a particle at `X` at rest (t = 0) is at
//! `x = P + d + R(theta) (X - P)`, with velocity `d' + theta' n x r` and acceleration
//! `d'' + theta'' n x r + theta' n x (theta' n x r)` (`r = x - P - d`). Positions are absolute
//! functions of time, so nothing accumulates step by step (as TrixiParticles and SPHinXsys do; see
//! `cases/README.md`, "Moving walls").
//!
//! `d` and `theta` are sums over the group's moves, run in sequence: a move contributes nothing before
//! its `start`, its law between `start` and `stop` (with `tau = t - start`), and its displacement at
//! `stop`, held, after. Every law is zero at `tau = 0`, so the motion is continuous. Laws:
//!
//! - `linear`: `d = v0 tau + a tau^2 / 2` (`velocity`, `acceleration`; `velocity` defaults to the
//!   velocity the group had at the end of the move before, when it ends at this move's start);
//! - `rotation`: `theta = w0 tau + alpha tau^2 / 2` (degrees: `angular_velocity`, `angular_acceleration`;
//!   the angular velocity carried over the same way);
//! - `sine`: `d = A (sin(2 pi f tau + phi) - sin(phi))` per axis (`amplitude`, `frequency` in Hz,
//!   `phase` in degrees);
//! - `rotation-sine`: the same for the angle (`angle_amplitude` in degrees);
//! - `polynomial`: `d = sum_k c_k tau^k`, `k = 1, 2, ...` (`coefficients`, one vector per power) and
//!   `theta = sum_k b_k tau^k` (`angle_coefficients`, degrees);
//! - `table`: a CSV `file` of time (absolute, s), the displacement's components (m) and optionally an
//!   angle (degrees), linearly interpolated, taken relative to its first row, held after its last; the
//!   move runs from the first row's time to the last's. Its velocity is each segment's slope and its
//!   acceleration zero (a `polynomial` gives a smooth acceleration).

use std::path::Path;

use serde::{Deserialize, Serialize};
use spillway_infra::case::diag::Checker;

/// `[[fluid.motion]]`: the motion of one named group.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionSpec {
    /// The group the motion moves (the `group` of its bodies).
    pub group: String,
    /// Rotations: the point the group turns about, at t = 0, m (carried by the translation; default
    /// the origin).
    pub pivot: Option<Vec<f64>>,
    /// 3D rotations: the axis' direction (normalised here; default `[0, 0, 1]`). 2D turns about z.
    pub axis: Option<Vec<f64>>,
    /// The moves, in time order.
    pub moves: Vec<MoveSpec>,
}

/// One move of a group (`[[fluid.motion.moves]]`).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MoveSpec {
    /// The law (`"linear"`, `"rotation"`, `"sine"`, `"rotation-sine"`, `"polynomial"`, `"table"`).
    pub kind: Option<MoveKind>,
    /// When the move starts, s (default: when the move before stops; the first: 0).
    pub start: Option<f64>,
    /// When it stops, s (default: never, for the last move; give `stop` or `duration`).
    pub stop: Option<f64>,
    /// Its duration, s (instead of `stop`).
    pub duration: Option<f64>,
    /// `linear`: velocity at its start, m/s.
    pub velocity: Option<Vec<f64>>,
    /// `linear`: constant acceleration, m/s^2 (default 0).
    pub acceleration: Option<Vec<f64>>,
    /// `rotation`: angular velocity at its start, degrees/s.
    pub angular_velocity: Option<f64>,
    /// `rotation`: constant angular acceleration, degrees/s^2 (default 0).
    pub angular_acceleration: Option<f64>,
    /// `sine`: amplitude per axis, m.
    pub amplitude: Option<Vec<f64>>,
    /// `rotation-sine`: amplitude, degrees.
    pub angle_amplitude: Option<f64>,
    /// `sine`, `rotation-sine`: frequency, Hz.
    pub frequency: Option<f64>,
    /// `sine`, `rotation-sine`: phase, degrees (default 0).
    pub phase: Option<f64>,
    /// `polynomial`: `c_1, c_2, ...`, the vector coefficients of `tau, tau^2, ...`, m/s^k.
    pub coefficients: Option<Vec<Vec<f64>>>,
    /// `polynomial`: the angle's coefficients of `tau, tau^2, ...`, degrees/s^k.
    pub angle_coefficients: Option<Vec<f64>>,
    /// `table`: the CSV file (relative to the case file).
    pub file: Option<String>,
}

/// The laws of a move.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MoveKind {
    /// Constant acceleration (or velocity).
    Linear,
    /// Constant angular acceleration (or angular velocity).
    Rotation,
    /// Sinusoidal translation.
    Sine,
    /// Sinusoidal rotation.
    RotationSine,
    /// Polynomial in the move's time.
    Polynomial,
    /// Interpolated from a file.
    Table,
}

impl MoveKind {
    fn name(self) -> &'static str {
        match self {
            MoveKind::Linear => "linear",
            MoveKind::Rotation => "rotation",
            MoveKind::Sine => "sine",
            MoveKind::RotationSine => "rotation-sine",
            MoveKind::Polynomial => "polynomial",
            MoveKind::Table => "table",
        }
    }

    /// The law's own keys.
    fn keys(self) -> &'static [&'static str] {
        match self {
            MoveKind::Linear => &["velocity", "acceleration"],
            MoveKind::Rotation => &["angular_velocity", "angular_acceleration"],
            MoveKind::Sine => &["amplitude", "frequency", "phase"],
            MoveKind::RotationSine => &["angle_amplitude", "frequency", "phase"],
            MoveKind::Polynomial => &["coefficients", "angle_coefficients"],
            MoveKind::Table => &["file"],
        }
    }
}

type V3 = [f64; 3];

fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn scale(a: V3, s: f64) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// A resolved law (SI units, radians).
#[derive(Clone, Debug, PartialEq)]
pub enum Law {
    /// `d = v0 tau + a tau^2 / 2`.
    Linear {
        /// Initial velocity.
        v0: V3,
        /// Acceleration.
        a: V3,
    },
    /// `theta = w0 tau + alpha tau^2 / 2`.
    Rotation {
        /// Initial angular velocity, rad/s.
        w0: f64,
        /// Angular acceleration, rad/s^2.
        alpha: f64,
    },
    /// `d = A (sin(omega tau + phi) - sin phi)`.
    Sine {
        /// Amplitude per axis.
        amp: V3,
        /// `2 pi f`.
        omega: f64,
        /// Phase, rad.
        phase: f64,
    },
    /// `theta = A (sin(omega tau + phi) - sin phi)`.
    RotationSine {
        /// Amplitude, rad.
        amp: f64,
        /// `2 pi f`.
        omega: f64,
        /// Phase, rad.
        phase: f64,
    },
    /// `d = sum c_k tau^k`, `theta = sum b_k tau^k`, k from 1.
    Polynomial {
        /// Vector coefficients.
        c: Vec<V3>,
        /// Angle coefficients, rad/s^k.
        b: Vec<f64>,
    },
    /// Linear interpolation of `(tau, d, theta)` rows (tau from the first row, values relative to it).
    Table {
        /// Times since the first row.
        tau: Vec<f64>,
        /// Displacements since the first row.
        d: Vec<V3>,
        /// Angles since the first row, rad.
        theta: Vec<f64>,
    },
}

/// Displacement, angle and their first two time derivatives.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    /// Translation, m.
    pub d: V3,
    /// Velocity, m/s.
    pub v: V3,
    /// Acceleration, m/s^2.
    pub a: V3,
    /// Angle, rad.
    pub theta: f64,
    /// Angular velocity, rad/s.
    pub omega: f64,
    /// Angular acceleration, rad/s^2.
    pub alpha: f64,
}

impl Law {
    /// The law at `tau >= 0` into the move.
    fn at(&self, tau: f64) -> Pose {
        match self {
            Law::Linear { v0, a } => Pose {
                d: add(scale(*v0, tau), scale(*a, 0.5 * tau * tau)),
                v: add(*v0, scale(*a, tau)),
                a: *a,
                ..Pose::default()
            },
            Law::Rotation { w0, alpha } => Pose {
                theta: w0 * tau + 0.5 * alpha * tau * tau,
                omega: w0 + alpha * tau,
                alpha: *alpha,
                ..Pose::default()
            },
            Law::Sine { amp, omega, phase } => {
                let s = (omega * tau + phase).sin() - phase.sin();
                let c = omega * (omega * tau + phase).cos();
                let a = -omega * omega * (omega * tau + phase).sin();
                Pose {
                    d: scale(*amp, s),
                    v: scale(*amp, c),
                    a: scale(*amp, a),
                    ..Pose::default()
                }
            }
            Law::RotationSine { amp, omega, phase } => Pose {
                theta: amp * ((omega * tau + phase).sin() - phase.sin()),
                omega: amp * omega * (omega * tau + phase).cos(),
                alpha: -amp * omega * omega * (omega * tau + phase).sin(),
                ..Pose::default()
            },
            Law::Polynomial { c, b } => {
                let mut p = Pose::default();
                // sum_k c_k tau^k, its derivative k c_k tau^(k-1) and k (k-1) c_k tau^(k-2)
                for (i, ck) in c.iter().enumerate() {
                    let k = (i + 1) as f64;
                    p.d = add(p.d, scale(*ck, tau.powi(i as i32 + 1)));
                    p.v = add(p.v, scale(*ck, k * tau.powi(i as i32)));
                    if i >= 1 {
                        p.a = add(p.a, scale(*ck, k * (k - 1.0) * tau.powi(i as i32 - 1)));
                    }
                }
                for (i, bk) in b.iter().enumerate() {
                    let k = (i + 1) as f64;
                    p.theta += bk * tau.powi(i as i32 + 1);
                    p.omega += bk * k * tau.powi(i as i32);
                    if i >= 1 {
                        p.alpha += bk * k * (k - 1.0) * tau.powi(i as i32 - 1);
                    }
                }
                p
            }
            Law::Table { tau: ts, d, theta } => {
                let n = ts.len();
                if tau >= ts[n - 1] {
                    return Pose {
                        d: d[n - 1],
                        theta: theta[n - 1],
                        ..Pose::default()
                    };
                }
                // the segment [ts[k], ts[k+1]) holding tau
                let k = ts
                    .partition_point(|&x| x <= tau)
                    .saturating_sub(1)
                    .min(n - 2);
                let h = ts[k + 1] - ts[k];
                let s = (tau - ts[k]) / h;
                let v = scale(sub(d[k + 1], d[k]), 1.0 / h);
                let w = (theta[k + 1] - theta[k]) / h;
                Pose {
                    d: add(d[k], scale(sub(d[k + 1], d[k]), s)),
                    v,
                    theta: theta[k] + (theta[k + 1] - theta[k]) * s,
                    omega: w,
                    ..Pose::default()
                }
            }
        }
    }

    /// Whether the law turns the group.
    fn rotates(&self) -> bool {
        match self {
            Law::Rotation { .. } | Law::RotationSine { .. } => true,
            Law::Polynomial { b, .. } => b.iter().any(|&x| x != 0.0),
            Law::Table { theta, .. } => theta.iter().any(|&x| x != 0.0),
            _ => false,
        }
    }
}

/// One resolved move.
#[derive(Clone, Debug, PartialEq)]
pub struct Move {
    /// Start time, s.
    pub start: f64,
    /// Stop time, s (infinite: never).
    pub stop: f64,
    /// The law.
    pub law: Law,
}

/// A group's resolved motion.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    /// The group's name.
    pub group: String,
    /// The pivot at t = 0, m.
    pub pivot: V3,
    /// Unit rotation axis (z in 2D).
    pub axis: V3,
    /// The moves, in time order, not overlapping.
    pub moves: Vec<Move>,
}

impl Motion {
    /// The pose at time `t` (s).
    pub fn pose(&self, t: f64) -> Pose {
        let mut p = Pose::default();
        for m in &self.moves {
            if t < m.start {
                continue;
            }
            let q = if t < m.stop {
                m.law.at(t - m.start)
            } else {
                let end = m.law.at(m.stop - m.start);
                Pose {
                    d: end.d,
                    theta: end.theta,
                    ..Pose::default()
                }
            };
            p.d = add(p.d, q.d);
            p.v = add(p.v, q.v);
            p.a = add(p.a, q.a);
            p.theta += q.theta;
            p.omega += q.omega;
            p.alpha += q.alpha;
        }
        p
    }

    /// Whether any move turns the group.
    pub fn rotates(&self) -> bool {
        self.moves.iter().any(|m| m.law.rotates())
    }

    /// The times where the motion changes law (every move's start and finite stop), sorted.
    pub fn breaks(&self) -> Vec<f64> {
        let mut t: Vec<f64> = self
            .moves
            .iter()
            .flat_map(|m| [m.start, m.stop])
            .filter(|x| x.is_finite())
            .collect();
        t.sort_by(|a, b| a.total_cmp(b));
        t
    }
}

impl Pose {
    /// The position, velocity and acceleration of the particle at `x0` at rest, for a group turning
    /// about `axis` through `pivot` (both at t = 0).
    pub fn apply(&self, pivot: V3, axis: V3, x0: V3) -> (V3, V3, V3) {
        let r0 = sub(x0, pivot);
        let r = if self.theta == 0.0 {
            r0
        } else {
            // Rodrigues: r0 cos + (n x r0) sin + n (n . r0)(1 - cos)
            let (s, c) = self.theta.sin_cos();
            add(
                add(scale(r0, c), scale(cross(axis, r0), s)),
                scale(axis, dot(axis, r0) * (1.0 - c)),
            )
        };
        let x = add(add(pivot, self.d), r);
        let nxr = cross(axis, r);
        let v = add(self.v, scale(nxr, self.omega));
        let a = add(
            add(self.a, scale(nxr, self.alpha)),
            scale(cross(axis, nxr), self.omega * self.omega),
        );
        (x, v, a)
    }
}

fn vec3(v: &[f64]) -> V3 {
    std::array::from_fn(|i| v.get(i).copied().unwrap_or(0.0))
}

/// Resolves `specs[i]` (keys `{prefix}[i]...`) for a `dim`-D case whose bodies name `groups`; table
/// files are read relative to `case_dir`. Errors go to `ck`; `None` for a motion with an error.
pub fn resolve_motion(
    ck: &mut Checker,
    prefix: &str,
    specs: &[MotionSpec],
    groups: &[String],
    dim: usize,
    case_dir: &Path,
) -> Vec<Option<Motion>> {
    let mut out = Vec::new();
    for (i, s) in specs.iter().enumerate() {
        let key = format!("{prefix}[{i}]");
        out.push(resolve_one(ck, &key, s, groups, dim, case_dir));
        if specs[..i].iter().any(|o| o.group == s.group) {
            ck.error(
                &format!("{key}.group"),
                format!(
                    "group `{}` already has a motion (give one motion per group, its moves in sequence)",
                    s.group
                ),
            );
        }
    }
    out
}

fn resolve_one(
    ck: &mut Checker,
    key: &str,
    s: &MotionSpec,
    groups: &[String],
    dim: usize,
    case_dir: &Path,
) -> Option<Motion> {
    let before = ck.len();
    if !groups.contains(&s.group) {
        let known = if groups.is_empty() {
            "no body names a group (add `group = \"...\"` to the walls that move)".to_string()
        } else {
            format!("the groups are: {}", groups.join(", "))
        };
        ck.error(
            &format!("{key}.group"),
            format!("no body is in group `{}`: {known}", s.group),
        );
    }
    let pivot = match &s.pivot {
        Some(p) if ck.vector(&format!("{key}.pivot"), p, dim) => vec3(p),
        _ => [0.0; 3],
    };
    let axis = match (&s.axis, dim) {
        (Some(_), 2) => {
            ck.error(
                &format!("{key}.axis"),
                "a 2D motion turns about z: it takes no axis",
            );
            [0.0, 0.0, 1.0]
        }
        (Some(a), _) if ck.vector(&format!("{key}.axis"), a, dim) => {
            let n = dot(vec3(a), vec3(a)).sqrt();
            if n == 0.0 {
                ck.error(&format!("{key}.axis"), "must not be the zero vector");
                [0.0, 0.0, 1.0]
            } else {
                scale(vec3(a), 1.0 / n)
            }
        }
        _ => [0.0, 0.0, 1.0],
    };
    if s.moves.is_empty() {
        ck.error(&format!("{key}.moves"), "a motion needs at least one move");
    }
    let mut moves: Vec<Move> = Vec::new();
    let deg = std::f64::consts::PI / 180.0;
    for (j, m) in s.moves.iter().enumerate() {
        let mk = format!("{key}.moves[{j}]");
        let Some(kind) = m.kind else {
            ck.error(
                &format!("{mk}.kind"),
                "missing key: one of \"linear\", \"rotation\", \"sine\", \"rotation-sine\", \"polynomial\", \"table\"",
            );
            continue;
        };
        let present: Vec<&str> = [
            ("velocity", m.velocity.is_some()),
            ("acceleration", m.acceleration.is_some()),
            ("angular_velocity", m.angular_velocity.is_some()),
            ("angular_acceleration", m.angular_acceleration.is_some()),
            ("amplitude", m.amplitude.is_some()),
            ("angle_amplitude", m.angle_amplitude.is_some()),
            ("frequency", m.frequency.is_some()),
            ("phase", m.phase.is_some()),
            ("coefficients", m.coefficients.is_some()),
            ("angle_coefficients", m.angle_coefficients.is_some()),
            ("file", m.file.is_some()),
        ]
        .into_iter()
        .filter_map(|(k, p)| p.then_some(k))
        .collect();
        for k in present {
            if !kind.keys().contains(&k) {
                ck.error(
                    &format!("{mk}.{k}"),
                    format!(
                        "a `{}` move takes no `{k}` (its keys: {})",
                        kind.name(),
                        kind.keys().join(", ")
                    ),
                );
            }
        }
        let vector = |ck: &mut Checker, name: &str, v: &Option<Vec<f64>>| -> Option<V3> {
            v.as_ref().map(|v| {
                if ck.vector(&format!("{mk}.{name}"), v, dim) {
                    vec3(v)
                } else {
                    [0.0; 3]
                }
            })
        };
        let prev = moves.last();
        let carried = |t0: f64| -> Pose {
            match prev {
                Some(p) if p.stop == t0 => p.law.at(p.stop - p.start),
                _ => Pose::default(),
            }
        };
        // times
        let mut start = m.start.unwrap_or(prev.map(|p| p.stop).unwrap_or(0.0));
        let mut stop = match (m.stop, m.duration) {
            (Some(_), Some(_)) => {
                ck.error(
                    &format!("{mk}.duration"),
                    "give `stop` or `duration`, not both",
                );
                f64::INFINITY
            }
            (Some(t), None) => t,
            (None, Some(d)) => {
                if ck.positive(&format!("{mk}.duration"), d, "s") {
                    start + d
                } else {
                    f64::INFINITY
                }
            }
            (None, None) => f64::INFINITY,
        };
        let law = match kind {
            MoveKind::Linear => {
                let c = carried(start);
                Law::Linear {
                    v0: vector(ck, "velocity", &m.velocity).unwrap_or(c.v),
                    a: vector(ck, "acceleration", &m.acceleration).unwrap_or([0.0; 3]),
                }
            }
            MoveKind::Rotation => {
                let c = carried(start);
                Law::Rotation {
                    w0: m.angular_velocity.map(|w| w * deg).unwrap_or(c.omega),
                    alpha: m.angular_acceleration.unwrap_or(0.0) * deg,
                }
            }
            MoveKind::Sine | MoveKind::RotationSine => {
                let f = match m.frequency {
                    Some(f) if ck.positive(&format!("{mk}.frequency"), f, "Hz") => f,
                    Some(_) => 1.0,
                    None => {
                        ck.error(&format!("{mk}.frequency"), "missing key (Hz)");
                        1.0
                    }
                };
                let omega = 2.0 * std::f64::consts::PI * f;
                let phase = m.phase.unwrap_or(0.0) * deg;
                if kind == MoveKind::Sine {
                    let amp = vector(ck, "amplitude", &m.amplitude);
                    if amp.is_none() {
                        ck.error(&format!("{mk}.amplitude"), "missing key (m, per axis)");
                    }
                    Law::Sine {
                        amp: amp.unwrap_or([0.0; 3]),
                        omega,
                        phase,
                    }
                } else {
                    if m.angle_amplitude.is_none() {
                        ck.error(&format!("{mk}.angle_amplitude"), "missing key (degrees)");
                    }
                    Law::RotationSine {
                        amp: m.angle_amplitude.unwrap_or(0.0) * deg,
                        omega,
                        phase,
                    }
                }
            }
            MoveKind::Polynomial => {
                if m.coefficients.is_none() && m.angle_coefficients.is_none() {
                    ck.error(
                        &format!("{mk}.coefficients"),
                        "missing key: give `coefficients` (vectors of tau, tau^2, ...) or `angle_coefficients`",
                    );
                }
                let mut c = Vec::new();
                for (k, v) in m.coefficients.iter().flatten().enumerate() {
                    c.push(if ck.vector(&format!("{mk}.coefficients[{k}]"), v, dim) {
                        vec3(v)
                    } else {
                        [0.0; 3]
                    });
                }
                let b = m
                    .angle_coefficients
                    .iter()
                    .flatten()
                    .map(|x| x * deg)
                    .collect();
                Law::Polynomial { c, b }
            }
            MoveKind::Table => {
                let fk = format!("{mk}.file");
                if m.start.is_some() || m.stop.is_some() || m.duration.is_some() {
                    ck.error(
                        &mk,
                        "a `table` move runs over its file's times: it takes no `start`, `stop` or `duration`",
                    );
                }
                let Some(file) = &m.file else {
                    ck.error(
                        &fk,
                        "missing key (the CSV file of time, displacement and angle)",
                    );
                    continue;
                };
                match read_table(&case_dir.join(file), dim) {
                    Ok((t0, law)) => {
                        if let Law::Table { tau, .. } = &law {
                            start = t0;
                            stop = t0 + tau[tau.len() - 1];
                        }
                        law
                    }
                    Err(e) => {
                        ck.error(&fk, format!("{file}: {e}"));
                        continue;
                    }
                }
            }
        };
        if !(start.is_finite() && start >= 0.0) {
            ck.error(
                &format!("{mk}.start"),
                format!("must be finite and >= 0 s, got {start}"),
            );
        }
        if stop <= start {
            ck.error(
                &format!("{mk}.stop"),
                format!("the move stops at {stop} s, not after its start at {start} s"),
            );
        }
        if let Some(p) = moves.last() {
            if start < p.stop {
                ck.error(
                    &format!("{mk}.start"),
                    format!(
                        "starts at {start} s, before the move before it stops ({} s): moves run in sequence",
                        p.stop
                    ),
                );
            }
        }
        moves.push(Move { start, stop, law });
    }
    let motion = Motion {
        group: s.group.clone(),
        pivot,
        axis,
        moves,
    };
    if motion.rotates() && s.pivot.is_none() {
        ck.error(
            &format!("{key}.pivot"),
            "missing key: a motion that turns needs the point it turns about",
        );
    }
    (ck.len() == before).then_some(motion)
}

/// Reads a motion table: rows of `t, d_1 .. d_dim[, angle]` (commas, semicolons, tabs or spaces;
/// `#` starts a comment), at least two, times strictly increasing. Returns the first time and the law.
fn read_table(path: &Path, dim: usize) -> Result<(f64, Law), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot be read: {e}"))?;
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let vals: Result<Vec<f64>, _> = line
            .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .map(|s| s.parse::<f64>())
            .collect();
        let vals = vals.map_err(|_| format!("line {}: not a row of numbers: `{line}`", ln + 1))?;
        if vals.len() != dim + 1 && vals.len() != dim + 2 {
            return Err(format!(
                "line {}: {} columns; a {dim}D table has {} (time, {dim} displacement components) or {} (and an angle in degrees)",
                ln + 1,
                vals.len(),
                dim + 1,
                dim + 2
            ));
        }
        if let Some(first) = rows.first() {
            if first.len() != vals.len() {
                return Err(format!(
                    "line {}: {} columns where the first row has {}",
                    ln + 1,
                    vals.len(),
                    first.len()
                ));
            }
        }
        if vals.iter().any(|v| !v.is_finite()) {
            return Err(format!("line {}: a value is not finite", ln + 1));
        }
        if let Some(last) = rows.last() {
            if vals[0] <= last[0] {
                return Err(format!(
                    "line {}: time {} s does not increase (the row before is at {} s)",
                    ln + 1,
                    vals[0],
                    last[0]
                ));
            }
        }
        rows.push(vals);
    }
    if rows.len() < 2 {
        return Err(format!(
            "has {} rows; a table needs at least two",
            rows.len()
        ));
    }
    let t0 = rows[0][0];
    if t0 < 0.0 {
        return Err(format!("its first time is {t0} s, before the run starts"));
    }
    let deg = std::f64::consts::PI / 180.0;
    let first = rows[0].clone();
    let tau = rows.iter().map(|r| r[0] - t0).collect();
    let d = rows
        .iter()
        .map(|r| {
            std::array::from_fn(|k| {
                if k < dim {
                    r[1 + k] - first[1 + k]
                } else {
                    0.0
                }
            })
        })
        .collect();
    let theta = rows
        .iter()
        .map(|r| {
            if r.len() == dim + 2 {
                (r[dim + 1] - first[dim + 1]) * deg
            } else {
                0.0
            }
        })
        .collect();
    Ok((t0, Law::Table { tau, d, theta }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Deserialize)]
    struct Empty {}

    fn checker() -> Checker {
        spillway_infra::case::from_str::<Empty>("", Path::new("case.toml"), &[])
            .expect("empty case")
            .checker
    }

    fn motion(moves: Vec<Move>) -> Motion {
        Motion {
            group: "g".into(),
            pivot: [0.1, 0.2, 0.0],
            axis: [0.0, 0.0, 1.0],
            moves,
        }
    }

    /// The velocity and acceleration every law reports are the time derivatives of its displacement
    /// and angle (central differences, error O(h^2)), for each law inside its move, and the particle's
    /// velocity and acceleration those of its position (rigid-body kinematics).
    #[test]
    fn velocities_and_accelerations_are_derivatives() {
        let laws = vec![
            Law::Linear {
                v0: [0.3, -0.2, 0.0],
                a: [1.5, 2.0, 0.0],
            },
            Law::Rotation {
                w0: 0.7,
                alpha: -1.3,
            },
            Law::Sine {
                amp: [0.05, 0.02, 0.0],
                omega: 7.0,
                phase: 0.4,
            },
            Law::RotationSine {
                amp: 0.3,
                omega: 5.0,
                phase: 1.0,
            },
            Law::Polynomial {
                c: vec![
                    [0.1463, 0.2, 0.0],
                    [72.305, -1.0, 0.0],
                    [-285.115, 3.0, 0.0],
                ],
                b: vec![0.2, -0.5, 1.0],
            },
        ];
        let h = 1e-5;
        for law in laws {
            let m = motion(vec![Move {
                start: 0.05,
                stop: 0.5,
                law: law.clone(),
            }]);
            for &t in &[0.08, 0.2, 0.37] {
                let (p0, p1, p2) = (m.pose(t - h), m.pose(t), m.pose(t + h));
                for k in 0..3 {
                    let v = (p2.d[k] - p0.d[k]) / (2.0 * h);
                    let a = (p2.v[k] - p0.v[k]) / (2.0 * h);
                    assert!(
                        (v - p1.v[k]).abs() < 1e-6 * (1.0 + v.abs()),
                        "{law:?} v at {t}"
                    );
                    assert!(
                        (a - p1.a[k]).abs() < 1e-5 * (1.0 + a.abs()),
                        "{law:?} a at {t}"
                    );
                }
                let w = (p2.theta - p0.theta) / (2.0 * h);
                let al = (p2.omega - p0.omega) / (2.0 * h);
                assert!(
                    (w - p1.omega).abs() < 1e-6 * (1.0 + w.abs()),
                    "{law:?} omega"
                );
                assert!(
                    (al - p1.alpha).abs() < 1e-5 * (1.0 + al.abs()),
                    "{law:?} alpha"
                );
                // a particle of the group
                let x0 = [0.4, -0.1, 0.0];
                let (xa, va, _) = p0.apply(m.pivot, m.axis, x0);
                let (_, v, a) = p1.apply(m.pivot, m.axis, x0);
                let (xb, vb, _) = p2.apply(m.pivot, m.axis, x0);
                for k in 0..3 {
                    let vd = (xb[k] - xa[k]) / (2.0 * h);
                    let ad = (vb[k] - va[k]) / (2.0 * h);
                    assert!(
                        (vd - v[k]).abs() < 1e-6 * (1.0 + vd.abs()),
                        "{law:?} particle v"
                    );
                    assert!(
                        (ad - a[k]).abs() < 1e-5 * (1.0 + ad.abs()),
                        "{law:?} particle a"
                    );
                }
            }
        }
    }

    /// Moves in sequence: nothing before the first starts, the displacement continuous across every
    /// break and held after the last stops, with zero velocity; a `linear` move without a velocity
    /// carries the one the move before ended with (so a constant acceleration then a coast is one
    /// smooth path: d = a T^2 / 2 + a T (t - T)).
    #[test]
    fn moves_in_sequence_are_continuous_and_hold() {
        let acc = [2.0, 0.0, 0.0];
        let spec = MotionSpec {
            group: "g".into(),
            moves: vec![
                MoveSpec {
                    kind: Some(MoveKind::Linear),
                    start: Some(0.1),
                    duration: Some(0.2),
                    acceleration: Some(vec![2.0, 0.0]),
                    ..Default::default()
                },
                MoveSpec {
                    kind: Some(MoveKind::Linear),
                    duration: Some(0.3),
                    ..Default::default()
                },
            ],
            ..Default::default()
        };
        let mut ck = checker();
        let m = resolve_motion(
            &mut ck,
            "fluid.motion",
            &[spec],
            &["g".into()],
            2,
            Path::new("."),
        );
        assert!(ck.is_empty());
        let m = m[0].clone().unwrap();
        assert_eq!(m.pose(0.05), Pose::default());
        let t_ramp = 0.2;
        let d_ramp = 0.5 * acc[0] * t_ramp * t_ramp;
        for &t in &[0.2, 0.3 - 1e-12, 0.3, 0.45, 0.6 - 1e-12] {
            let p = m.pose(t);
            let expect = if t < 0.3 {
                0.5 * acc[0] * (t - 0.1) * (t - 0.1)
            } else {
                d_ramp + acc[0] * t_ramp * (t - 0.3)
            };
            assert!(
                (p.d[0] - expect).abs() < 1e-11,
                "d({t}) = {} vs {expect}",
                p.d[0]
            );
        }
        let end = m.pose(0.9);
        assert!((end.d[0] - (d_ramp + acc[0] * t_ramp * 0.3)).abs() < 1e-12);
        assert_eq!((end.v, end.a), ([0.0; 3], [0.0; 3]));
    }

    /// A table is interpolated linearly, relative to its first row, held after its last; its velocity
    /// is the segment's slope.
    #[test]
    fn tables_interpolate_relative_to_the_first_row() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("lift.csv");
        std::fs::write(
            &f,
            "# t, x, y, angle\n0.1, 1.0, 2.0, 10\n0.2;1.0;2.5;20\n0.4 1.0 2.5 20\n",
        )
        .unwrap();
        let (t0, law) = read_table(&f, 2).unwrap();
        assert_eq!(t0, 0.1);
        let m = motion(vec![Move {
            start: 0.1,
            stop: 0.4,
            law,
        }]);
        let p = m.pose(0.15);
        assert!((p.d[1] - 0.25).abs() < 1e-12 && (p.v[1] - 5.0).abs() < 1e-9);
        assert!((p.theta - 5f64.to_radians()).abs() < 1e-12);
        let p = m.pose(1.0);
        assert!((p.d[1] - 0.5).abs() < 1e-12 && p.v == [0.0; 3]);
    }

    /// Bad tables and bad moves are located errors naming the key and what is wrong.
    #[test]
    fn bad_motions_are_located_errors() {
        let dir = tempfile::tempdir().unwrap();
        let w = |name: &str, text: &str| {
            std::fs::write(dir.path().join(name), text).unwrap();
        };
        w("dec.csv", "0 0 0\n0.2 1 1\n0.1 2 2\n");
        w("cols.csv", "0 0 0 0 0\n0.1 1 1 1 1\n");
        w("one.csv", "0 0 0\n");
        let table = |file: &str| MotionSpec {
            group: "gate".into(),
            moves: vec![MoveSpec {
                kind: Some(MoveKind::Table),
                file: Some(file.into()),
                ..Default::default()
            }],
            ..Default::default()
        };
        let cases: Vec<(MotionSpec, &str, &str)> = vec![
            (
                table("dec.csv"),
                "fluid.motion[0].moves[0].file",
                "does not increase",
            ),
            (
                table("cols.csv"),
                "fluid.motion[0].moves[0].file",
                "5 columns",
            ),
            (
                table("one.csv"),
                "fluid.motion[0].moves[0].file",
                "at least two",
            ),
            (
                table("missing.csv"),
                "fluid.motion[0].moves[0].file",
                "cannot be read",
            ),
            (
                MotionSpec {
                    group: "door".into(),
                    moves: vec![MoveSpec {
                        kind: Some(MoveKind::Linear),
                        velocity: Some(vec![0.0, 1.0]),
                        ..Default::default()
                    }],
                    ..Default::default()
                },
                "fluid.motion[0].group",
                "no body is in group `door`",
            ),
            (
                MotionSpec {
                    group: "gate".into(),
                    moves: vec![MoveSpec {
                        kind: Some(MoveKind::Rotation),
                        angular_velocity: Some(10.0),
                        ..Default::default()
                    }],
                    ..Default::default()
                },
                "fluid.motion[0].pivot",
                "turns",
            ),
            (
                MotionSpec {
                    group: "gate".into(),
                    moves: vec![MoveSpec {
                        kind: Some(MoveKind::Sine),
                        amplitude: Some(vec![0.1, 0.0]),
                        velocity: Some(vec![0.0, 1.0]),
                        frequency: Some(1.0),
                        ..Default::default()
                    }],
                    ..Default::default()
                },
                "fluid.motion[0].moves[0].velocity",
                "takes no `velocity`",
            ),
            (
                MotionSpec {
                    group: "gate".into(),
                    moves: vec![
                        MoveSpec {
                            kind: Some(MoveKind::Linear),
                            velocity: Some(vec![0.0, 1.0]),
                            stop: Some(0.5),
                            ..Default::default()
                        },
                        MoveSpec {
                            kind: Some(MoveKind::Linear),
                            start: Some(0.4),
                            ..Default::default()
                        },
                    ],
                    ..Default::default()
                },
                "fluid.motion[0].moves[1].start",
                "in sequence",
            ),
        ];
        for (spec, key, words) in cases {
            let mut ck = checker();
            let r = resolve_motion(
                &mut ck,
                "fluid.motion",
                &[spec],
                &["gate".into()],
                2,
                dir.path(),
            );
            assert!(r[0].is_none());
            let err = ck.finish().unwrap_err().to_string();
            assert!(
                err.contains(key) && err.contains(words),
                "{key} / {words}: {err}"
            );
        }
    }
}

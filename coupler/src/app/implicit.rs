//! The coupler's side of the implicit schemes: it relays every state and force sample between the
//! participants, iterates each window to convergence and accelerates the iterates
//! ([`coupler::acceleration`]). `docs/interface.md`, "Implicit schemes", is the contract.
//!
//! Window `n`, iteration `k`: the fluid steps with the coupler's guess `s~` of the solid's state at
//! `t_{n+1}` (tagged `n + 1`, iteration `k`) and writes its forces `f` (tag `n`); the solid steps
//! with forces (tag `n`) and writes its state `s` at `t_{n+1}` (tag `n + 1`).
//!
//! * serial-implicit: the coupler forwards the fluid's forces unchanged and iterates the solid's end
//!   velocities `v` (the fluid moves the structure with the velocity linear from the window's start to
//!   `v~`, the positions following): the fixed point is `v = S(F(v))`;
//! * parallel-implicit: both run at once, the solid with the coupler's guess `f~`; the coupler
//!   accelerates `(v, f)` together.
//!
//! The first guess of a window is the constant-acceleration prediction from its start state
//! `(x + v dt + a dt^2 / 2, v + a dt, a)`, as the explicit schemes move the structure, and (parallel)
//! the previous window's converged forces (zero in window 0).
//!
//! Convergence (relative l2 norms over all interface particles): `r_v = |v - v~| / |v|`, and in
//! parallel also the resultant force's `r_F = |sum (f - f~)| / |sum f|`, at most
//! `coupling.convergence`; or accepted at `coupling.max_iterations` (a warning, or the run's end with
//! `coupling.require_convergence`). Reported too: the positions' `r_x = |x - x~| / max(|x - x_0|,
//! 1e-3 |x_0|)` and the per-particle forces' `r_f` (both floored by f32 rounding, so no criterion).
//!
//! `SPILLWAY_RELAY_DEBUG=1` in the coupler's environment prints every relayed sample's header and every
//! iteration's residuals on stderr (for studying a case's convergence).

use coupler::acceleration::{Accelerator, Method};
use coupler::{Hub, Role, Scheme};
use serde_json::{json, Value};

/// `[coupling]`'s implicit keys, resolved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// `coupling.convergence`.
    pub convergence: f64,
    /// `coupling.max_iterations`.
    pub max_iterations: u64,
    /// `coupling.acceleration` with `relaxation`, `reuse_windows`, `filter`.
    pub method: Method,
    /// `coupling.require_convergence`.
    pub require_convergence: bool,
}

/// How the windows went so far (also restored on a restart).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct Stats {
    /// Windows accepted.
    pub windows: u64,
    /// Iterations of those windows.
    pub iterations: u64,
    /// The most iterations one window took.
    pub max: u64,
    /// Windows accepted at `max_iterations` without converging.
    pub unconverged: u64,
    /// The last accepted window's residuals `[r_v, r_x, r_f, r_F]` (-1: not measured).
    pub last_residuals: [f64; 4],
}

impl Stats {
    /// Mean iterations per window.
    pub fn mean(&self) -> f64 {
        if self.windows == 0 {
            0.0
        } else {
            self.iterations as f64 / self.windows as f64
        }
    }
}

/// The implicit scheme in progress.
pub struct Implicit {
    scheme: Scheme,
    settings: Settings,
    dt: f64,
    n: usize,
    windows: u64,
    checkpoint_every: u64,
    acc: Accelerator,
    /// Positions at the run's start (3 N).
    x0: Vec<f32>,
    /// The fluid's structure state at the current window's start (9 N).
    base: Vec<f32>,
    /// The last accepted window's forces (3 N): the parallel scheme's first guess.
    forces: Vec<f32>,
    /// A restart's scheme state, applied when the solid's first state arrives.
    restored: Option<Value>,
    started: bool,
    /// Whether the current window had an evaluation (the state is no longer the boundary's).
    evaluated: bool,
    window: u64,
    iteration: u64,
    guess_s: Vec<f32>,
    guess_f: Vec<f32>,
    got_s: Option<Vec<f32>>,
    got_f: Option<Vec<f32>>,
    prev_f: Option<Vec<f32>>,
    weights: Vec<f64>,
    /// Windows accepted: the next window to step.
    pub accepted: u64,
    /// Iteration statistics.
    pub stats: Stats,
    /// The scheme state at the last checkpoint boundary reached: `(boundary, state)`.
    snapshots: Vec<(u64, Value)>,
}

/// What one [`Implicit::pump`] saw.
#[derive(Default)]
pub struct Pumped {
    /// Data arrived from the fluid, the solid.
    pub heard: [bool; 2],
}

fn f64s(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| f64::from(x)).collect()
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn unbits(v: &Value, what: &str, len: usize) -> Result<Vec<f32>, String> {
    let a: Vec<u32> =
        serde_json::from_value(v[what].clone()).map_err(|e| format!("scheme_state.{what}: {e}"))?;
    if a.len() != len {
        return Err(format!(
            "scheme_state.{what} has {} values, the interface needs {len}",
            a.len()
        ));
    }
    Ok(a.into_iter().map(f32::from_bits).collect())
}

/// l2 norm of `a - b` over block `block` (0 positions, 1 velocities, 2 accelerations) of 9 N states.
fn block_diff(a: &[f32], b: &[f32], block: usize) -> f64 {
    let mut s = 0.0;
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        if (i % 9) / 3 == block {
            let d = f64::from(*x) - f64::from(*y);
            s += d * d;
        }
    }
    s.sqrt()
}

/// l2 norm of block `block` of a 9 N state.
fn block_norm(a: &[f32], block: usize) -> f64 {
    a.iter()
        .enumerate()
        .filter(|(i, _)| (i % 9) / 3 == block)
        .map(|(_, &x)| f64::from(x) * f64::from(x))
        .sum::<f64>()
        .sqrt()
}

fn norm(a: &[f32]) -> f64 {
    a.iter()
        .map(|&x| f64::from(x) * f64::from(x))
        .sum::<f64>()
        .sqrt()
}

fn diff(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (f64::from(*x) - f64::from(*y)).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// The first non-finite value of a relayed sample, named after its producer: `Err("the fluid sent a
/// non-finite force in window 10 (t = 0.004000 s), iteration 0: particle 0, x = NaN")`. The coupler
/// checks every sample it relays (the participants check what they read, but the relay would otherwise
/// pass the value on and the reader's error would name the coupler's copy, not its producer).
fn check_finite(from: Role, tag: u64, it: u64, data: &[f32], dt: f64) -> Result<(), String> {
    let Some(i) = data.iter().position(|v| !v.is_finite()) else {
        return Ok(());
    };
    let v = data[i];
    let axis = ["x", "y", "z"];
    let (what, detail, window) = if tag == coupler::GEOMETRY_TAG {
        (
            "interface volume".to_string(),
            format!("particle {i}"),
            "the geometry".to_string(),
        )
    } else if from == Role::Fluid {
        // forces tagged n: window n's
        (
            "force".to_string(),
            format!("particle {}, {}", i / 3, axis[i % 3]),
            format!(
                "window {tag} (t = {:.6} s), iteration {it}",
                tag as f64 * dt
            ),
        )
    } else {
        // states tagged n: at t_n, the end of window n - 1 (the first state: the start of window n)
        let block = ["position", "velocity", "acceleration"][(i % 9) / 3];
        (
            block.to_string(),
            format!("particle {}, {}", i / 9, axis[i % 3]),
            format!(
                "window {} (its state at t = {:.6} s), iteration {it}",
                tag.saturating_sub(1),
                tag as f64 * dt
            ),
        )
    };
    Err(format!(
        "the {from} sent a non-finite {what} in {window}: {detail} = {v}; the coupler relays no non-finite value"
    ))
}

/// The smallest norm a block's weight divides by.
const TINY: f64 = 1e-30;

impl Implicit {
    /// The scheme for a plan (`restored`: a restart's `scheme_state`).
    pub fn new(
        scheme: Scheme,
        settings: Settings,
        plan: &coupler::Plan,
        restored: Option<Value>,
    ) -> Implicit {
        let n = plan.interface_count as usize;
        Implicit {
            scheme,
            settings,
            dt: plan.time_window,
            n,
            windows: plan.windows,
            checkpoint_every: plan.checkpoint_every,
            acc: Accelerator::new(settings.method),
            x0: Vec::new(),
            base: Vec::new(),
            forces: vec![0.0; 3 * n],
            restored,
            started: false,
            evaluated: false,
            window: plan.first_window,
            iteration: 0,
            guess_s: Vec::new(),
            guess_f: Vec::new(),
            got_s: None,
            got_f: None,
            prev_f: None,
            weights: Vec::new(),
            accepted: plan.first_window,
            stats: Stats::default(),
            snapshots: Vec::new(),
        }
    }

    /// The scheme state at boundary `b` (for the coupler checkpoint): the state at the acceptance of
    /// window `b - 1`.
    pub fn state_at(&self, b: u64) -> Value {
        if let Some((_, v)) = self.snapshots.iter().find(|(w, _)| *w == b) {
            return v.clone();
        }
        if self.accepted == b && self.started && !self.evaluated {
            return self.state();
        }
        Value::Null
    }

    fn state(&self) -> Value {
        json!({
            "scheme": self.scheme.as_str(),
            "window": self.accepted,
            "x0": bits(&self.x0),
            "base": bits(&self.base),
            "forces": bits(&self.forces),
            "accelerator": self.acc.to_json(),
            "stats": self.stats,
        })
    }

    fn restore(&mut self, v: &Value) -> Result<(), String> {
        let n = self.n;
        self.x0 = unbits(v, "x0", 3 * n)?;
        self.base = unbits(v, "base", 9 * n)?;
        self.forces = unbits(v, "forces", 3 * n)?;
        self.acc = Accelerator::from_json(self.settings.method, &v["accelerator"])?;
        self.stats = serde_json::from_value(v["stats"].clone())
            .map_err(|e| format!("scheme_state.stats: {e}"))?;
        Ok(())
    }

    /// Reads whatever data arrived and acts on it: relays, evaluates an iteration, sends the verdict
    /// and the next guesses. `Err`: data out of sequence, or a window that did not converge with
    /// `require_convergence`.
    pub fn pump(&mut self, hub: &Hub) -> Result<Pumped, String> {
        let mut p = Pumped::default();
        loop {
            let mut any = false;
            while let Some((h, data)) = hub.relay_recv(Role::Fluid).map_err(|e| e.to_string())? {
                any = true;
                if std::env::var_os("SPILLWAY_RELAY_DEBUG").is_some() {
                    eprintln!("relay: fluid {h:?}");
                }
                p.heard[0] = true;
                self.on_fluid(hub, h, data)?;
            }
            while let Some((h, data)) = hub.relay_recv(Role::Solid).map_err(|e| e.to_string())? {
                any = true;
                if std::env::var_os("SPILLWAY_RELAY_DEBUG").is_some() {
                    eprintln!("relay: solid {h:?}");
                }
                p.heard[1] = true;
                self.on_solid(hub, h, data)?;
            }
            if !any {
                return Ok(p);
            }
        }
    }

    fn send(hub: &Hub, to: Role, tag: u64, it: u64, data: &[f32]) -> Result<(), String> {
        hub.relay_send(to, tag, it, data)
            .map_err(|e| format!("relaying to the {to}: {e}"))
    }

    fn on_fluid(&mut self, hub: &Hub, h: [u64; 4], data: Vec<f32>) -> Result<(), String> {
        let [tag, it, _, _] = h;
        if !self.started || tag != self.window || it != self.iteration || self.got_f.is_some() {
            return Err(format!(
                "the fluid's forces tagged {tag} (iteration {it}) came while the coupler expected window {} iteration {}",
                self.window, self.iteration
            ));
        }
        check_finite(Role::Fluid, tag, it, &data, self.dt)?;
        if self.scheme == Scheme::SerialImplicit {
            Self::send(hub, Role::Solid, tag, it, &data)?;
        }
        self.got_f = Some(data);
        self.maybe_evaluate(hub)
    }

    fn on_solid(&mut self, hub: &Hub, h: [u64; 4], data: Vec<f32>) -> Result<(), String> {
        let [tag, it, _, _] = h;
        check_finite(Role::Solid, tag, it, &data, self.dt)?;
        if tag == coupler::GEOMETRY_TAG {
            // relayed like everything else: the fluid reads one writer only, so in order
            return Self::send(hub, Role::Fluid, tag, 0, &data);
        }
        if !self.started {
            // the solid's state at the first window (a fresh run or a restart)
            if tag != self.window {
                return Err(format!(
                    "the solid's first state is tagged {tag}, the plan starts at window {}",
                    self.window
                ));
            }
            match self.restored.take() {
                Some(v) => self.restore(&v).map_err(|e| {
                    format!("cannot restart the implicit scheme from its checkpoint: {e}")
                })?,
                None => {
                    self.base = data.clone();
                    self.x0 = data.chunks(9).flat_map(|c| c[..3].to_vec()).collect();
                }
            }
            self.started = true;
            Self::send(hub, Role::Fluid, self.window, 0, &self.base)?;
            return self.begin(hub);
        }
        if tag != self.window + 1 || it != self.iteration || self.got_s.is_some() {
            return Err(format!(
                "the solid's state tagged {tag} (iteration {it}) came while the coupler expected tag {} iteration {}",
                self.window + 1,
                self.iteration
            ));
        }
        self.got_s = Some(data);
        self.maybe_evaluate(hub)
    }

    /// Window `self.window`, iteration 0: the guesses out.
    fn begin(&mut self, hub: &Hub) -> Result<(), String> {
        self.iteration = 0;
        self.evaluated = false;
        self.got_s = None;
        self.got_f = None;
        self.prev_f = None;
        let dt = self.dt as f32;
        self.guess_s = self
            .base
            .chunks(9)
            .flat_map(|c| {
                let mut o = [0.0f32; 9];
                for d in 0..3 {
                    let (x, v, a) = (c[d], c[3 + d], c[6 + d]);
                    o[d] = x + v * dt + a * (0.5 * dt * dt);
                    o[3 + d] = v + a * dt;
                    o[6 + d] = a;
                }
                o
            })
            .collect();
        Self::send(hub, Role::Fluid, self.window + 1, 0, &self.guess_s)?;
        if self.scheme == Scheme::ParallelImplicit {
            self.guess_f = self.forces.clone();
            Self::send(hub, Role::Solid, self.window, 0, &self.guess_f)?;
        }
        Ok(())
    }

    fn maybe_evaluate(&mut self, hub: &Hub) -> Result<(), String> {
        if self.got_s.is_none() || self.got_f.is_none() {
            return Ok(());
        }
        let (Some(s), Some(f)) = (self.got_s.take(), self.got_f.take()) else {
            return Ok(());
        };
        let parallel = self.scheme == Scheme::ParallelImplicit;
        let k = self.iteration;
        let r_v = block_diff(&s, &self.guess_s, 1) / block_norm(&s, 1).max(TINY);
        let r_x =
            block_diff(&s, &self.guess_s, 0) / pos_diff_x0(&s, &self.x0).max(1e-3 * norm(&self.x0));
        let r_f = if parallel {
            Some(diff(&f, &self.guess_f) / norm(&f).max(TINY))
        } else {
            self.prev_f
                .as_ref()
                .map(|p| diff(&f, p) / norm(&f).max(TINY))
        };
        let tol = self.settings.convergence;
        // The iterated quantity is the end velocity (the fluid moves the structure with it; its
        // position follows): serial converges on r_v alone (the forces are the fluid's own, no
        // guess), parallel also on the resultant force's change (the per-particle r_f and the
        // positions' r_x are reported only: f32 rounding floors them near 1e-3 and 1e-4 on the
        // coarse gate).
        let r_big = parallel.then(|| r_big_f(&f, &self.guess_f));
        let converged = r_v <= tol && r_big.is_none_or(|r| r <= tol);
        if std::env::var_os("SPILLWAY_RELAY_DEBUG").is_some() {
            eprintln!(
                "relay: window {} iteration {k}: r_v {r_v:.3e} r_x {r_x:.3e} r_f {r_f:?} r_F {r_big:?}",
                self.window
            );
        }
        // the accelerator's vectors: s (9 N), then f (3 N) in parallel
        let (mut input, mut output) = (f64s(&self.guess_s), f64s(&s));
        if parallel {
            input.extend(f64s(&self.guess_f));
            output.extend(f64s(&f));
        }
        self.evaluated = true;
        if k == 0 {
            self.acc.begin_window();
            self.weights = self.block_weights(&s, parallel.then_some(&f[..]));
        }
        let next = self.acc.next_input(&input, &output, &self.weights);
        let last = k + 1 >= self.settings.max_iterations;
        if converged || last {
            let n = self.window;
            self.stats.windows += 1;
            self.stats.iterations += k + 1;
            self.stats.max = self.stats.max.max(k + 1);
            self.stats.last_residuals = [r_v, r_x, r_f.unwrap_or(-1.0), r_big.unwrap_or(-1.0)];
            if !converged {
                self.stats.unconverged += 1;
                let msg = format!(
                    "window {n} (t = {:.6} s) did not converge in {} iterations (coupling.max_iterations): r_v = {r_v:.3e}{}, coupling.convergence = {tol:e}",
                    n as f64 * self.dt,
                    k + 1,
                    r_big.map_or(String::new(), |r| format!(", r_F = {r:.3e}"))
                );
                if self.settings.require_convergence {
                    return Err(format!("{msg} (coupling.require_convergence)"));
                }
                eprintln!("coupler: warning: {msg}");
            }
            // the next window starts from the solid's own state
            self.base = s;
            self.forces = f;
            self.accepted = n + 1;
            hub.converged(n)
                .map_err(|e| format!("sending Converged({n}): {e}"))?;
            let b = n + 1;
            if self.checkpoint_every > 0 && b % self.checkpoint_every == 0 {
                let st = self.state();
                self.snapshots
                    .retain(|(w, _)| *w + 3 * self.checkpoint_every > b);
                self.snapshots.push((b, st));
            }
            if b < self.windows {
                // the fluid reads the next window's start state (tagged b) as in the explicit
                // schemes, then the guesses of its end
                Self::send(hub, Role::Fluid, b, 0, &self.base)?;
                self.window = b;
                self.begin(hub)?;
            }
            return Ok(());
        }
        self.iteration = k + 1;
        hub.iterate(self.window, k + 1)
            .map_err(|e| format!("sending Iterate: {e}"))?;
        // the accelerated end velocities, with the positions and accelerations of the motion the
        // fluid makes of them (velocity linear over the window)
        let dt = self.dt;
        self.guess_s = self
            .base
            .chunks(9)
            .zip(next.chunks(9))
            .flat_map(|(b, g)| {
                let mut o = [0.0f32; 9];
                for d in 0..3 {
                    let (x0, v0, v1) = (f64::from(b[d]), f64::from(b[3 + d]), g[3 + d]);
                    o[d] = (x0 + 0.5 * (v0 + v1) * dt) as f32;
                    o[3 + d] = v1 as f32;
                    o[6 + d] = ((v1 - v0) / dt) as f32;
                }
                o
            })
            .collect();
        Self::send(hub, Role::Fluid, self.window + 1, k + 1, &self.guess_s)?;
        if parallel {
            self.guess_f = next[9 * self.n..].iter().map(|&v| v as f32).collect();
            Self::send(hub, Role::Solid, self.window, k + 1, &self.guess_f)?;
        } else {
            self.prev_f = Some(f);
        }
        Ok(())
    }

    /// One weight per component: 1 / the norm of its block in this window's first output for the
    /// velocities and (parallel) the forces; 0 for the positions and accelerations.
    fn block_weights(&self, s: &[f32], f: Option<&[f32]>) -> Vec<f64> {
        let mut sums = [0.0f64; 3];
        for (i, v) in s.iter().enumerate() {
            let b = (i % 9) / 3;
            let x = if b == 0 {
                f64::from(*v) - f64::from(self.x0[3 * (i / 9) + i % 3])
            } else {
                f64::from(*v)
            };
            sums[b] += x * x;
        }
        let floor = [1e-3 * norm(&self.x0), TINY, TINY];
        // only the velocities weigh: they are the iterated quantity (the guess's positions and
        // accelerations follow from them)
        let w: Vec<f64> = (0..3)
            .map(|b| {
                if b == 1 {
                    1.0 / sums[b].sqrt().max(floor[b])
                } else {
                    0.0
                }
            })
            .collect();
        let mut out: Vec<f64> = (0..s.len()).map(|i| w[(i % 9) / 3]).collect();
        if let Some(f) = f {
            let wf = 1.0 / norm(f).max(TINY);
            out.extend(std::iter::repeat_n(wf, f.len()));
        }
        out
    }

    /// `summary.json`'s `iterations`.
    pub fn summary(&self) -> Value {
        let m = self.settings.method;
        json!({
            "windows": self.stats.windows,
            "total": self.stats.iterations,
            "mean": self.stats.mean(),
            "max": self.stats.max,
            "unconverged_windows": self.stats.unconverged,
            "last_residuals": {
                "r_v": self.stats.last_residuals[0],
                "r_x": self.stats.last_residuals[1],
                "r_f": self.stats.last_residuals[2],
                "r_F": self.stats.last_residuals[3],
            },
            "convergence": self.settings.convergence,
            "max_iterations": self.settings.max_iterations,
            "acceleration": match m {
                Method::Constant { omega } => json!({ "kind": "constant", "relaxation": omega }),
                Method::Aitken { omega0 } => json!({ "kind": "aitken", "relaxation": omega0 }),
                Method::IqnIls { omega0, reuse, filter } => json!({
                    "kind": "iqn-ils", "relaxation": omega0, "reuse_windows": reuse, "filter": filter,
                    "filtered_columns": self.acc.filtered,
                }),
            },
        })
    }
}

/// The relative change of the resultant force: `|sum (f - g)| / |sum f|` (xyz triples).
fn r_big_f(f: &[f32], g: &[f32]) -> f64 {
    let mut d = [0.0f64; 3];
    let mut t = [0.0f64; 3];
    for (i, (a, b)) in f.iter().zip(g).enumerate() {
        d[i % 3] += f64::from(*a) - f64::from(*b);
        t[i % 3] += f64::from(*a);
    }
    let n = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    n(d) / n(t).max(TINY)
}

/// `|x - x_0|` over the positions of a 9 N state.
fn pos_diff_x0(s: &[f32], x0: &[f32]) -> f64 {
    let mut sum = 0.0;
    for (k, c) in s.chunks(9).enumerate() {
        for d in 0..3 {
            let u = f64::from(c[d]) - f64::from(x0[3 * k + d]);
            sum += u * u;
        }
    }
    sum.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The relay's check names the producer, what the value is and where: the fluid's forces by window
    /// and particle component, the solid's states by the window they end, the geometry by particle.
    #[test]
    fn non_finite_relayed_values_name_their_producer() {
        let dt = 4e-4;
        assert_eq!(check_finite(Role::Fluid, 10, 0, &[0.0; 6], dt), Ok(()));
        let mut f = [0.0f32; 6];
        f[4] = f32::NAN;
        assert_eq!(
            check_finite(Role::Fluid, 10, 2, &f, dt).unwrap_err(),
            "the fluid sent a non-finite force in window 10 (t = 0.004000 s), iteration 2: particle 1, y = NaN; the coupler relays no non-finite value"
        );
        let mut s = [0.0f32; 27];
        s[9 * 2 + 4] = f32::INFINITY;
        assert_eq!(
            check_finite(Role::Solid, 11, 3, &s, dt).unwrap_err(),
            "the solid sent a non-finite velocity in window 10 (its state at t = 0.004400 s), iteration 3: particle 2, y = inf; the coupler relays no non-finite value"
        );
        let v = [1e-6, f32::NEG_INFINITY];
        assert_eq!(
            check_finite(Role::Solid, coupler::GEOMETRY_TAG, 0, &v, dt).unwrap_err(),
            "the solid sent a non-finite interface volume in the geometry: particle 1 = -inf; the coupler relays no non-finite value"
        );
    }
}

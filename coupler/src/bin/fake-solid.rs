//! `fake-solid`: a stand-in solid participant with a prescribed motion, the first example of swapping a
//! solver behind the coupling interface (and the coupler's test partner).
//!
//! It reads `dimension`, `[solid].dx`, `[solid].blocks` (each `min`, `max`) and `[fake_solid]`:
//! `motion = "fixed" | "sinusoid"`, `amplitude = [ax, ay(, az)]` m, `frequency` Hz (sinusoid:
//! `x = x0 + A sin(2 pi f t)` with the analytic velocity and acceleration). Its particles are the
//! lattice points `min + (i + 1/2) dx` filling each block, x fastest (`sph_core::lattice::fill_box`, so
//! they coincide with a fluid wall of kind "solid" on the same box), ids 0..N in that order, all
//! exchanged.
//!
//! `probes.csv`: `t,force_x,force_y(,force_z)`, the total fluid force it holds at each probe time (at
//! t = 0 the force read in window 0, at the end of window n the force used during window n).

#[path = "../app/fake_common.rs"]
#[allow(dead_code)]
mod fake_common;

use std::path::Path;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use coupler::{ids_hash, Command, Hello, InterfaceError, Participant, Role, WindowState};
use fake_common::{
    fake_main, finish, probe_due, probe_file, read_checkpoint, term_flag, terminated,
    write_checkpoint, write_summary, FakeCase, Fault,
};
use serde::de::{IgnoredAny, MapAccess, Visitor};
use serde::{Deserialize, Deserializer};
use serde_json::json;
use sph_core::lattice::{fill_box, Aabb};
use sph_core::Vect;
use spillway_infra::case::{check_header, CaseError, Checker};
use spillway_infra::io::probes_csv::ProbeCsv;

/// The keys of `[solid]` the fake reads; the rest (the real solid's material etc.) is ignored.
#[derive(Debug, Default)]
struct SolidPart {
    dx: Option<f64>,
    blocks: Option<Vec<BoxSpec>>,
}

impl<'de> Deserialize<'de> for SolidPart {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = SolidPart;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("the [solid] table")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> Result<SolidPart, A::Error> {
                let mut p = SolidPart::default();
                while let Some(k) = m.next_key::<String>()? {
                    match k.as_str() {
                        "dx" => p.dx = Some(m.next_value()?),
                        "blocks" => p.blocks = Some(m.next_value()?),
                        _ => {
                            m.next_value::<IgnoredAny>()?;
                        }
                    }
                }
                Ok(p)
            }
        }
        d.deserialize_map(V)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BoxSpec {
    min: Vec<f64>,
    max: Vec<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum Motion {
    Fixed,
    Sinusoid,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FakeSolidSection {
    motion: Option<Motion>,
    amplitude: Option<Vec<f64>>,
    frequency: Option<f64>,
}

type Case = FakeCase<SolidPart, FakeSolidSection, IgnoredAny>;

/// The checked setup.
struct Setup {
    dim: usize,
    /// Each particle's volume `dx^dim` (m^3; m^2 in 2D), sent at the handshake.
    volume: f64,
    x0: Vec<[f64; 3]>,
    motion: Motion,
    amplitude: [f64; 3],
    frequency: f64,
}

fn particles<const D: usize>(blocks: &[BoxSpec], dx: f64) -> Vec<[f64; 3]> {
    let mut out = Vec::new();
    for b in blocks {
        let bx = Aabb::<D>::new(
            Vect::<D>::from_fn(|i, _| b.min[i] as f32),
            Vect::<D>::from_fn(|i, _| b.max[i] as f32),
        );
        for p in fill_box(&bx, dx as f32) {
            let mut x = [0.0; 3];
            for d in 0..D {
                x[d] = f64::from(p[d]);
            }
            out.push(x);
        }
    }
    out
}

fn setup(path: &Path, set: &[String]) -> Result<Setup, CaseError> {
    let loaded = spillway_infra::case::load::<Case>(path, set)?;
    let mut ck: Checker = loaded.checker;
    let c = loaded.case;
    check_header(
        &mut ck,
        &c.name,
        c.dimension,
        c.end_time,
        c.output_interval,
        c.probe_interval,
        c.gravity.as_deref(),
    );
    let dim = c.dimension as usize;
    let solid = c.solid.unwrap_or_default();
    let dx = solid.dx.unwrap_or(0.0);
    if solid.dx.is_none() {
        ck.error("solid.dx", "missing key (it is required)");
    } else {
        ck.positive("solid.dx", dx, "m");
    }
    let blocks = solid.blocks.unwrap_or_default();
    if blocks.is_empty() {
        ck.error("solid.blocks", "at least one block is required");
    }
    let mut ok = dim == 2 || dim == 3;
    for (i, b) in blocks.iter().enumerate() {
        ok &= ck.vector(&format!("solid.blocks[{i}].min"), &b.min, dim);
        ok &= ck.vector(&format!("solid.blocks[{i}].max"), &b.max, dim);
        if ok && (0..dim).any(|d| b.max[d] <= b.min[d]) {
            ck.error(
                &format!("solid.blocks[{i}]"),
                "max must exceed min on every axis",
            );
            ok = false;
        }
    }
    let fs = c.fake_solid.unwrap_or(FakeSolidSection {
        motion: None,
        amplitude: None,
        frequency: None,
    });
    let motion = fs.motion.unwrap_or(Motion::Fixed);
    let mut amplitude = [0.0; 3];
    let mut frequency = 0.0;
    if motion == Motion::Sinusoid {
        match &fs.amplitude {
            Some(a) if dim == 2 || dim == 3 => {
                if ck.vector("fake_solid.amplitude", a, dim) {
                    amplitude[..dim].copy_from_slice(a);
                }
            }
            Some(_) => {}
            None => ck.error(
                "fake_solid.amplitude",
                "required with motion = \"sinusoid\"",
            ),
        }
        match fs.frequency {
            Some(f) => {
                ck.positive("fake_solid.frequency", f, "Hz");
                frequency = f;
            }
            None => ck.error(
                "fake_solid.frequency",
                "required with motion = \"sinusoid\"",
            ),
        }
    }
    if ok && dx > 0.0 {
        // Positions (3 f64) and the exchanged state and forces (12 f32): 72 bytes a particle.
        let count: f64 = blocks
            .iter()
            .map(|b| spillway_infra::budget::box_sites(&b.min, &b.max, dx))
            .sum();
        let item = spillway_infra::budget::Item {
            what: "interface particles",
            count,
            bytes_each: 72.0,
        };
        ok &= spillway_infra::budget::check(&mut ck, "solid.dx", &[item]);
    }
    let x0 = if !ok || dx <= 0.0 || blocks.is_empty() {
        Vec::new()
    } else if dim == 2 {
        particles::<2>(&blocks, dx)
    } else {
        particles::<3>(&blocks, dx)
    };
    if ok && dx > 0.0 && !blocks.is_empty() && x0.is_empty() {
        ck.error(
            "solid.blocks",
            "the blocks hold no lattice point of spacing dx",
        );
    }
    ck.finish()?;
    Ok(Setup {
        dim,
        volume: dx.powi(dim as i32),
        x0,
        motion,
        amplitude,
        frequency,
    })
}

impl Setup {
    /// Positions, velocities, accelerations at `t`, 9 f32 per particle.
    fn state(&self, t: f64, out: &mut Vec<f32>) {
        out.clear();
        let w = 2.0 * std::f64::consts::PI * self.frequency;
        let (s, c) = (w * t).sin_cos();
        for x0 in &self.x0 {
            let mut x = [0.0f64; 9];
            for d in 0..3 {
                let a = if self.motion == Motion::Sinusoid {
                    self.amplitude[d]
                } else {
                    0.0
                };
                x[d] = x0[d] + a * s;
                x[3 + d] = a * w * c;
                x[6 + d] = -a * w * w * s;
            }
            out.extend(x.iter().map(|&v| v as f32));
        }
    }
}

const WHO: &str = "fake-solid";

fn main() -> ExitCode {
    fake_main(
        WHO,
        setup,
        |s: &Setup| format!(", {} interface particles", s.x0.len()),
        participate,
    )
}

fn participate(
    s: &Setup,
    run_id: &str,
    out: &Path,
    fault: Option<Fault>,
    restart: Option<&Path>,
) -> ExitCode {
    Fault::before_hello(fault, WHO);
    let term = term_flag();
    let started = Instant::now();
    let n = s.x0.len() as u32;
    let hello = Hello {
        role: Role::Solid,
        dimension: s.dim as u32,
        interface_count: n,
        ids_hash: ids_hash(0..n),
        stable_dt: 1.0,
        pid: std::process::id(),
    };
    let (mut p, plan) = match Participant::open(run_id, hello, Duration::from_secs(60)) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("{WHO}: {e}");
            write_summary(out, &json!({ "status": format!("failed: {e}") }));
            return ExitCode::from(1);
        }
    };
    let names: Vec<String> = ["force_x", "force_y", "force_z"][..s.dim]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let dt = plan.time_window;
    // Stateless apart from the window: the checkpoint holds nothing else.
    if let Err(e) = read_checkpoint(restart, "solid", plan.first_window) {
        eprintln!("{WHO}: cannot restart: {e}");
        p.report_error(&format!("cannot restart: {e}"));
        write_summary(
            out,
            &json!({ "status": format!("failed: cannot restart: {e}") }),
        );
        return ExitCode::from(1);
    }
    let w0 = plan.first_window;
    let t_restart = restart.map(|_| w0 as f64 * dt);
    let mut probes: Option<ProbeCsv> = probe_file(&out.join("probes.csv"), &names, t_restart)
        .map_err(|e| eprintln!("{WHO}: probes.csv: {e}"))
        .ok();
    let mut state = Vec::new();
    let mut forces = Vec::new();
    let mut windows = 0u64;
    let result = (|| -> Result<&'static str, InterfaceError> {
        // At the start, or at the restart's boundary: the state tagged with the first window.
        p.write_volumes(&vec![s.volume as f32; s.x0.len()])?;
        s.state(w0 as f64 * dt, &mut state);
        p.write(w0, &state)?;
        windows = w0;
        for w in w0..plan.windows {
            if terminated(&term) {
                return Ok("interrupted: SIGTERM");
            }
            Fault::at_window_start(fault, w, WHO);
            loop {
                match p.begin_window(w)? {
                    Command::Go => break,
                    Command::Stop { reason } => {
                        eprintln!("{WHO}: stopped by the coupler: {reason}");
                        return Ok("stopped by the coupler");
                    }
                    Command::Save { window } => {
                        write_checkpoint(out, "solid", window, json!({}))
                            .map_err(|e| InterfaceError::Protocol(format!("checkpoint: {e}")))?;
                        p.saved(window)?;
                    }
                }
            }
            // The prescribed motion does not depend on the forces: an implicit scheme's iterations
            // only re-read them (nothing to restore).
            p.iterate_window(w, &mut Stateless, |p, _, _| -> Result<(), InterfaceError> {
                p.read(w, &mut forces)?;
                s.state((w + 1) as f64 * dt, &mut state);
                if Fault::nan_now(fault, w) {
                    state[0] = f32::NAN;
                }
                p.write(w + 1, &state)
            })?;
            let total: Vec<f64> = (0..s.dim)
                .map(|d| {
                    forces
                        .iter()
                        .skip(d)
                        .step_by(3)
                        .map(|&f| f64::from(f))
                        .sum()
                })
                .collect();
            if let Some(pr) = probes.as_mut() {
                if w == 0 {
                    let _ = pr.row(0.0, &total);
                }
                if probe_due(w, plan.probe_every) {
                    let _ = pr.row((w + 1) as f64 * dt, &total);
                }
            }
            // The checkpoint of boundary w + 1, before WindowDone(w) (the coupler's follows it).
            if plan.checkpoint_every > 0 && (w + 1) % plan.checkpoint_every == 0 {
                if let Err(e) = write_checkpoint(out, "solid", w + 1, json!({})) {
                    eprintln!(
                        "{WHO}: cannot write the checkpoint of window {}: {e}",
                        w + 1
                    );
                }
            }
            p.end_window(w, 1.0)?;
            windows = w + 1;
        }
        Ok("completed")
    })();
    finish(p, out, WHO, result, &term, |status, timings| {
        json!({
            "status": status,
            "participant": WHO,
            "interface_particles": n,
            "windows": windows,
            "wall_time_s": started.elapsed().as_secs_f64(),
            "timings": timings,
        })
    })
}

/// The fake solid's window changes nothing an iteration must restore (its motion is prescribed).
struct Stateless;

impl WindowState for Stateless {
    type Snapshot = ();
    fn save_window(&mut self) {}
    fn restore_window(&mut self, _: &()) {}
}

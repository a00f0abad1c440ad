//! The SPH solid as a participant of a coupled run (`solid-solver participant`): the standalone physics,
//! with the fluid's force on the interface particles added to their elastic force, in the window loop
//! every solid shares (`solid_core::participant`).
//!
//! Per window `n`: take `k` equal sub-steps of `dt_w / k` (`k` from the plan, raised for a window where
//! the solid's own stable step is shorter). Implicit schemes repeat a window from a clone of the solid.

use std::path::Path;

use anyhow::{anyhow, bail};
use coupler::Plan;
use solid_core::checkpoint::{Hashes, LoopState};
use solid_core::participant::{CoupledSolid, Ended};
use solid_core::record::Recorder;

use crate::checkpoint as ckpt;
use crate::interface::{apply_forces, pack_state, surface_particles};
use crate::run::{hashes, write_particles, write_summary, SOLVER};
use crate::setup::{sample, Setup};
use crate::solver::Solid;

/// The SPH solid of a coupled run: the particles, the interface ids and the speed that sets the next
/// sub-step.
struct SphParticipant<'a, const D: usize> {
    setup: &'a Setup<D>,
    solid: Solid<D>,
    ids: Vec<u32>,
    u_max: f64,
    hashes: Hashes,
}

impl<const D: usize> CoupledSolid for SphParticipant<'_, D> {
    type Snapshot = (Solid<D>, f64);

    fn solver(&self) -> &'static str {
        SOLVER
    }

    fn case_name(&self) -> &str {
        &self.setup.case.name
    }

    fn dimension(&self) -> usize {
        D
    }

    fn interface_ids(&self) -> Vec<u32> {
        self.ids.clone()
    }

    fn volumes(&self) -> Vec<f32> {
        vec![self.solid.volume() as f32; self.ids.len()]
    }

    fn pack_state(&self, out: &mut Vec<f32>) {
        pack_state(&self.solid, &self.ids, out);
    }

    fn apply_forces(&mut self, forces: &[f32]) {
        apply_forces(&mut self.solid, &self.ids, forces);
    }

    fn step_window(&mut self, n: u64, dt_w: f64, substeps: u32) -> anyhow::Result<(u64, f64)> {
        let p = self.solid.params();
        let own = (dt_w / p.stable_dt(self.u_max) * (1.0 - 1e-9)).ceil() as u32;
        let k = substeps.max(own).max(1);
        let dt = dt_w / k as f64;
        for _ in 0..k {
            self.u_max = self.solid.step(dt).u_max;
        }
        if !self.u_max.is_finite() {
            bail!(
                "the solid state became non-finite in window {n}, t = {:.6} s",
                (n + 1) as f64 * dt_w
            );
        }
        Ok((k as u64, dt))
    }

    fn stable_dt(&self) -> f64 {
        self.solid.params().stable_dt(self.u_max)
    }

    fn save(&self) -> Self::Snapshot {
        (self.solid.clone(), self.u_max)
    }

    fn restore(&mut self, s: &Self::Snapshot) {
        self.solid.clone_from(&s.0);
        self.u_max = s.1;
    }

    fn probe_values(&self) -> Vec<f64> {
        self.setup
            .probes
            .iter()
            .map(|p| sample(p, &self.solid))
            .collect()
    }

    fn write_output(&self, path: &Path) -> std::io::Result<()> {
        write_particles(path, &self.solid)
    }

    fn open_outputs(&self, source: &Path, out: &Path) -> anyhow::Result<Recorder> {
        Recorder::open(&self.setup.base, &None, SOLVER, source, out)
    }

    fn resume_outputs(&self, source: &Path, out: &Path, ls: LoopState) -> anyhow::Result<Recorder> {
        Recorder::resume(&self.setup.base, &None, SOLVER, source, out, ls)
    }

    fn write_checkpoint(&self, out: &Path, window: u64, ls: &LoopState) -> anyhow::Result<()> {
        let state = self.solid.state();
        ckpt::write(
            out,
            &self.hashes.id(),
            Some(window),
            ls,
            self.u_max,
            D,
            &state,
        )?;
        Ok(())
    }

    fn read_checkpoint(&mut self, path: &Path) -> anyhow::Result<(LoopState, Option<u64>)> {
        let s = self.setup;
        let r = ckpt::read(path, &self.hashes.id(), D, s.x0.len())?;
        self.solid = Solid::restore(s.params.clone(), s.x0.clone(), s.clamped.clone(), r.solid)
            .map_err(|e| anyhow!("checkpoint {} is corrupt: {e}", path.display()))?;
        self.u_max = r.u_max;
        Ok((r.state, r.window))
    }

    fn log_start(&self, plan: &Plan, interface: usize) {
        tracing::info!(
            "{}: solid participant, {} particles ({} clamped, {} on the interface), window {:.4e} s = {} sub-steps of the solid's {:.4e} s",
            self.setup.case.name,
            self.solid.len(),
            self.solid.clamped_count(),
            interface,
            plan.time_window,
            plan.substeps,
            self.solid.params().stable_dt(0.0)
        );
    }

    fn write_summary(&self, out: &Path, rec: &Recorder, e: Ended) -> anyhow::Result<()> {
        let (s, solid) = (self.setup, &self.solid);
        write_summary(s, solid, out, rec, e.status, Some(e.coupling)).map(|_| ())
    }
}

/// Runs the solid side of coupled run `run_id`, writing into `out`.
pub fn run_participant<const D: usize>(
    setup: &Setup<D>,
    source: &Path,
    out: &Path,
    run_id: &str,
    restart: Option<&Path>,
) -> anyhow::Result<()> {
    let solid = setup.solid();
    let p = solid.params().clone();
    let radius = 2.0 * 2.0 * p.h();
    let ids = surface_particles(solid.reference_positions(), D, p.dx, radius);
    let u_max = solid.u_max();
    let me = SphParticipant {
        setup,
        solid,
        ids,
        u_max,
        hashes: hashes(setup),
    };
    solid_core::participant::run_participant(me, source, out, run_id, restart)
}

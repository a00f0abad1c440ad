//! The finite-element solid as the solid participant of a coupled run (`fem-solid participant`), in the
//! window loop every solid shares (`solid_core::participant`, the contract of `docs/interface.md`): the
//! fluid's forces on the interface points are spread to the nodes, each window takes the plan's
//! sub-steps (one implicit step by default: the solid reports no stability limit below the run's end
//! time), and the points' positions, velocities and accelerations are interpolated from the nodes.
//!
//! An implicit scheme's snapshot holds the displacements, velocities and accelerations (the nodal point
//! forces are set afresh by every iteration). The factorization modified Newton reuses is left as it
//! is: it only sets how the next solve converges, and a repeated iteration starting from another one
//! converges to the same tolerance.

use std::path::Path;

use anyhow::Context;
use coupler::Plan;
use solid_core::checkpoint::{Hashes, LoopState};
use solid_core::participant::{CoupledSolid, Ended};
use solid_core::record::Recorder;

use crate::checkpoint as ckpt;
use crate::interface::PointSet;
use crate::output::write_mesh;
use crate::run::{build_solid, hashes, log_setup, probe_values, recorder, write_summary, SOLVER};
use crate::setup::FemSetup;
use crate::solver::{FemSolid, FemState};

/// The finite-element solid of a coupled run.
struct FemParticipant<'a, const D: usize> {
    s: &'a FemSetup<D>,
    solid: FemSolid,
    points: PointSet,
    volume: f64,
    hashes: Hashes,
    newton_max: u32,
}

impl<const D: usize> CoupledSolid for FemParticipant<'_, D> {
    type Snapshot = FemState;

    fn solver(&self) -> &'static str {
        SOLVER
    }

    fn case_name(&self) -> &str {
        &self.s.base.case.name
    }

    fn dimension(&self) -> usize {
        D
    }

    fn interface_ids(&self) -> Vec<u32> {
        (0..self.points.len() as u32).collect()
    }

    fn volumes(&self) -> Vec<f32> {
        vec![self.volume as f32; self.points.len()]
    }

    fn pack_state(&self, out: &mut Vec<f32>) {
        self.points.pack_state(&self.solid, out);
    }

    fn apply_forces(&mut self, forces: &[f32]) {
        self.points.spread(&mut self.solid, forces);
    }

    fn step_window(&mut self, n: u64, dt_w: f64, substeps: u32) -> anyhow::Result<(u64, f64)> {
        let k = substeps.max(1);
        let dt = dt_w / k as f64;
        for _ in 0..k {
            let st = self
                .solid
                .step(dt)
                .with_context(|| format!("window {n}, t = {:.6} s", n as f64 * dt_w))?;
            self.newton_max = self.newton_max.max(st.newton_iterations);
        }
        Ok((k as u64, dt))
    }

    fn stable_dt(&self) -> f64 {
        // implicit: no stability limit; one step per window unless the case sets coupling.substeps
        self.s.base.case.end_time
    }

    fn save(&self) -> FemState {
        self.solid.state().clone()
    }

    fn restore(&mut self, s: &FemState) {
        self.solid
            .set_state(s.clone())
            .expect("a snapshot of this solid has its lengths");
    }

    fn probe_values(&self) -> Vec<f64> {
        probe_values(self.s, &self.solid)
    }

    fn write_output(&self, path: &Path) -> std::io::Result<()> {
        write_mesh(path, &self.solid)
    }

    fn open_outputs(&self, source: &Path, out: &Path) -> anyhow::Result<Recorder> {
        recorder(self.s, source, out, None)
    }

    fn resume_outputs(&self, source: &Path, out: &Path, ls: LoopState) -> anyhow::Result<Recorder> {
        recorder(self.s, source, out, Some(ls))
    }

    fn write_checkpoint(&self, out: &Path, window: u64, ls: &LoopState) -> anyhow::Result<()> {
        ckpt::write(out, &self.hashes.id(), Some(window), ls, &self.solid)?;
        Ok(())
    }

    fn read_checkpoint(&mut self, path: &Path) -> anyhow::Result<(LoopState, Option<u64>)> {
        ckpt::read(path, &self.hashes.id(), &mut self.solid)
    }

    fn log_start(&self, plan: &Plan, interface: usize) {
        log_setup(self.s, &self.solid);
        tracing::info!(
            "{}: finite-element solid participant, {} interface points (spacing {} m), window {:.4e} s = {} implicit step(s)",
            self.s.base.case.name,
            interface,
            self.s.fem.interface_spacing.unwrap(),
            plan.time_window,
            plan.substeps.max(1)
        );
    }

    fn coupling_extra(&self) -> serde_json::Map<String, serde_json::Value> {
        let mut m = serde_json::Map::new();
        m.insert("newton_max".into(), self.newton_max.into());
        m
    }

    fn write_summary(&self, out: &Path, rec: &Recorder, e: Ended) -> anyhow::Result<()> {
        let dt = rec.ls.dt_range[1];
        write_summary(
            self.s,
            &self.solid,
            rec,
            out,
            dt,
            e.status,
            Some(e.coupling),
        )
        .map(|_| ())
    }
}

/// Runs the solid side of coupled run `run_id`, writing into `out`.
pub fn run_participant<const D: usize>(
    s: &FemSetup<D>,
    source: &Path,
    out: &Path,
    run_id: &str,
    restart: Option<&Path>,
) -> anyhow::Result<()> {
    let (points, volume) = s.interface_points()?;
    let me = FemParticipant {
        s,
        solid: build_solid(s)?,
        points,
        volume,
        hashes: hashes(s),
        newton_max: 0,
    };
    solid_core::participant::run_participant(me, source, out, run_id, restart)
}

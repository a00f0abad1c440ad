//! Structure particles on the GPU (`structure.wgsl`), the twin of `cpu::structure`: the moving walls
//! of a coupled run, with arrays and a cell list of their own.
//!
//! Per window the host uploads the structure's state at the window's start (48 bytes a particle);
//! each step then moves the structure on the device (`x + v tau + a tau^2 / 2`), rebuilds its cell
//! list with the fluid's sort stages bound to its buffers, and (EOS walls) its wall sums, in the
//! step's one submission; the force on each structure particle is computed and read back once, at
//! the window's end (16 bytes a particle). Besides, as in a standalone run, each step writes its
//! 32-byte uniform and reads back the two maxima (8 bytes, the step's one wait). An implicit scheme's
//! window snapshot is a set of device-side buffer copies.

use anyhow::bail;
use bytemuck::cast_slice;
use sph_core::grid::{permute, CellGrid};
use sph_core::lattice::Aabb;
use sph_core::{Real, Vect};

use super::shaders::module;
use super::sort::{CellLists, ListBufs};
use super::stage::{Stage, WG};
use super::{from_vec4, to_vec4, vec_of, Buffers, GpuFluid, GRID_REACH};
use crate::backend::{CoupledFluid, MovingWalls, StepStats};
use crate::physics::params::FluidParams;
use crate::state::{FluidState, StructureMotion, WallState};

/// The structure's stages.
pub(crate) struct StructureStages {
    pub moving: Stage,
    pub lists: CellLists,
    pub sums_fixed: Stage,
    pub sums_structure: Stage,
    /// `walls.wgsl` bound to the structure's arrays.
    pub walls: Stage,
    pub forces_on_fluid: Stage,
    pub force_on_structure: Stage,
    /// `integrate.wgsl`'s `advance_wall_density` bound to the structure (`paper` pressure).
    pub advance_density: Stage,
    /// The structure's terms of the correction matrices, and their inverse (corrected gradient).
    pub correction: Option<Stage>,
}

impl StructureStages {
    pub fn new(dev: &wgpu::Device, b: &Buffers, corrected: bool) -> Self {
        let m = module(dev, "structure");
        let st = |entry: &str, bind: &[(u32, &wgpu::Buffer)]| Stage::new(dev, &m, entry, WG, bind);
        let moving = st(
            "move_structure",
            &[
                (0, &b.prm),
                (1, &b.stp),
                (13, &b.spos),
                (14, &b.svel),
                (15, &b.sacc),
                (24, &b.base[0]),
                (25, &b.base[1]),
                (26, &b.base[2]),
            ],
        );
        let structure_lists = [
            (19, &b.sscale),
            (20, &b.ssorted),
            (21, &b.s_cell_start),
            (29, &b.sgrid),
        ];
        let mut bind = vec![
            (0, &b.prm),
            (8, &b.wpos),
            (11, &b.ff),
            (12, &b.wsum),
            (13, &b.spos),
            (30, &b.snear),
        ];
        bind.extend(structure_lists);
        let sums_fixed = st("wall_sums_fixed", &bind);
        let mut bind = vec![
            (0, &b.prm),
            (8, &b.wpos),
            (9, &b.wsorted),
            (10, &b.wcell),
            (13, &b.spos),
            (22, &b.ssum),
        ];
        bind.extend(structure_lists);
        let sums_structure = st("wall_sums_structure", &bind);
        let mut bind = vec![
            (0, &b.prm),
            (1, &b.stp),
            (2, &b.pos),
            (3, &b.vel),
            (4, &b.rho),
            (5, &b.p),
            (13, &b.spos),
            (14, &b.svel),
            (16, &b.srho),
            (17, &b.sp),
            (18, &b.svisc),
            (27, &b.acc),
            (28, &b.drho),
            (31, &b.corr),
        ];
        bind.extend(structure_lists);
        let forces_on_fluid = st("forces_on_fluid", &bind);
        let mut bind = vec![
            (0, &b.prm),
            (2, &b.pos),
            (13, &b.spos),
            (16, &b.srho),
            (31, &b.corr),
        ];
        bind.extend(structure_lists);
        let correction = corrected.then(|| st("correction_structure", &bind));
        let bind = vec![
            (0, &b.prm),
            (2, &b.pos),
            (3, &b.vel),
            (4, &b.rho),
            (5, &b.p),
            (6, &b.sorted),
            (7, &b.cell_start),
            (13, &b.spos),
            (14, &b.svel),
            (16, &b.srho),
            (17, &b.sp),
            (18, &b.svisc),
            (19, &b.sscale),
            (23, &b.sforce),
            (31, &b.corr),
        ];
        let force_on_structure = st("force_on_structure", &bind);
        let walls = Stage::new(
            dev,
            &module(dev, "walls"),
            "main",
            WG,
            &[
                (0, &b.sprm),
                (1, &b.stp),
                (2, &b.pos),
                (3, &b.vel),
                (4, &b.rho),
                (5, &b.p),
                (6, &b.sorted),
                (7, &b.cell_start),
                (8, &b.spos),
                (9, &b.svel),
                (10, &b.sacc),
                (11, &b.ssum),
                (12, &b.srho),
                (13, &b.sp),
                (14, &b.sdrho),
                (15, &b.svisc),
            ],
        );
        let advance_density = Stage::new(
            dev,
            &module(dev, "integrate"),
            "advance_wall_density",
            WG,
            &[(0, &b.sprm), (1, &b.stp), (6, &b.srho), (7, &b.sdrho)],
        );
        let lists = CellLists::new(
            dev,
            &ListBufs {
                prm: &b.sgrid,
                pos: &b.spos,
                cell_of: &b.s_cell_of,
                cell_start: &b.s_cell_start,
                cursor: &b.s_cursor,
                sorted: &b.ssorted,
                scan_levels: &b.s_scan_levels,
                scan_params: &b.s_scan_params,
                scan_top: &b.s_scan_top,
            },
        );
        Self {
            moving,
            lists,
            sums_fixed,
            sums_structure,
            walls,
            forces_on_fluid,
            force_on_structure,
            advance_density,
            correction,
        }
    }
}

impl<const D: usize> GpuFluid<D> {
    /// A solver for fluid particles at rest at `fluid`, fixed walls at `walls` and structure particles
    /// with the initial `motion`, each with its mass scale `mass_scale` (empty: all 1), as
    /// [`crate::cpu::CpuFluid::with_structure`]; evaluated at t = 0.
    #[allow(clippy::too_many_arguments)]
    pub fn with_structure(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        params: FluidParams<D>,
        fluid: Vec<Vect<D>>,
        walls: Vec<Vect<D>>,
        motion: &StructureMotion<D>,
        mass_scale: &[Real],
        domain: Aabb<D>,
    ) -> anyhow::Result<Self> {
        let ns = motion.len();
        if ns == 0 {
            bail!("a coupled run needs at least one structure particle");
        }
        let mut grid =
            CellGrid::with_reach(domain.min, domain.max, params.kernel.support(), GRID_REACH);
        grid.build(&walls);
        let mut walls = walls;
        permute(&mut walls, grid.sorted());
        let start = walls.len();
        walls.extend_from_slice(&motion.pos);
        let rho0 = params.rho0;
        let mut ws = WallState::fixed(walls, rho0);
        ws.vel[start..].copy_from_slice(&motion.vel);
        ws.acc[start..].copy_from_slice(&motion.acc);
        ws.vel_visc[start..].copy_from_slice(&motion.vel);
        let scale = scales(mass_scale, ns);
        let mut s = Self::upload(
            device,
            queue,
            params,
            FluidState::at_rest(fluid, rho0),
            ws,
            &scale,
            domain,
        )?;
        let mut enc = s.device.create_command_encoder(&Default::default());
        s.encode_structure(&mut enc, false);
        s.encode_evaluate(&mut enc);
        s.queue.submit([enc.finish()]);
        s.stats = s.read_maxima();
        Ok(s)
    }

    /// Resumes a coupled run exactly from a checkpointed state whose last `mass_scale.len()` wall
    /// particles are the structure (as [`crate::cpu::CpuFluid::restore_with_structure`]).
    #[allow(clippy::too_many_arguments)]
    pub fn restore_with_structure(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        params: FluidParams<D>,
        fluid: FluidState<D>,
        walls: WallState<D>,
        mass_scale: &[Real],
        steps_since_reorder: u32,
        domain: Aabb<D>,
    ) -> anyhow::Result<Self> {
        if mass_scale.is_empty() || mass_scale.len() > walls.len() {
            bail!(
                "a coupled restart needs between 1 and {} structure particles, not {}",
                walls.len(),
                mass_scale.len()
            );
        }
        let mut s = Self::upload(device, queue, params, fluid, walls, mass_scale, domain)?;
        s.steps_since_reorder = steps_since_reorder;
        let mut enc = s.device.create_command_encoder(&Default::default());
        s.encode_structure(&mut enc, false);
        s.encode_cell_lists(&mut enc, false);
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            s.encode_correction(&mut pass);
        }
        s.queue.submit([enc.finish()]);
        s.stats = s.read_maxima();
        Ok(s)
    }

    /// Encodes the structure's update: with `moving`, its motion `stp.tau` into the window; then its
    /// cell list and, where EOS walls need them, the wall sums.
    pub(crate) fn encode_structure(&self, enc: &mut wgpu::CommandEncoder, moving: bool) {
        let Some(st) = &self.stages.structure else {
            return;
        };
        let b = &self.bufs;
        enc.clear_buffer(&b.s_cell_start, 0, None);
        enc.clear_buffer(&b.s_cursor, 0, None);
        let mut pass = enc.begin_compute_pass(&Default::default());
        if moving {
            st.moving.dispatch(&mut pass, self.ns);
        }
        st.lists
            .dispatch(&mut pass, self.ns, self.s_ncells, &self.s_scan_sizes);
        if self.needs_sums {
            st.sums_fixed.dispatch(&mut pass, self.n_near);
            st.sums_structure.dispatch(&mut pass, self.ns);
        }
    }

    /// The buffers an implicit scheme's window snapshot copies: every array a step reads before it
    /// writes, and the cell lists (the continuity density's rates use the last ones).
    fn snapshot_buffers(&self) -> Vec<&wgpu::Buffer> {
        let b = &self.bufs;
        vec![
            &b.pos,
            &b.vel,
            &b.acc,
            &b.rho,
            &b.drho,
            &b.p,
            &b.id,
            &b.nbrs,
            &b.corr,
            &b.sorted,
            &b.cell_start,
            &b.wrho,
            &b.wdrho,
            &b.wp,
            &b.wvisc,
            &b.wsum,
            &b.spos,
            &b.svel,
            &b.sacc,
            &b.srho,
            &b.sdrho,
            &b.sp,
            &b.svisc,
            &b.ssum,
            &b.ssorted,
            &b.s_cell_start,
        ]
    }

    /// Copies `from[k]` into `to[k]` on the device, in one submission.
    fn copy_all(&self, from: &[&wgpu::Buffer], to: &[&wgpu::Buffer]) {
        let mut enc = self.device.create_command_encoder(&Default::default());
        for (a, b) in from.iter().zip(to) {
            enc.copy_buffer_to_buffer(a, 0, b, 0, None);
        }
        self.queue.submit([enc.finish()]);
    }
}

/// One mass scale per structure particle (all 1 for an empty `scale`).
fn scales(scale: &[Real], n: usize) -> Vec<Real> {
    if scale.is_empty() {
        vec![1.0; n]
    } else {
        assert_eq!(scale.len(), n, "one mass scale per structure particle");
        scale.to_vec()
    }
}

/// A GPU window snapshot: the state lives in the backend's own device copies (one snapshot at a time,
/// the latest); this records which one and the host-side counters.
#[derive(Clone, Copy, Debug)]
pub struct GpuSnapshot {
    generation: u64,
    steps_since_reorder: u32,
    stats: StepStats,
}

impl<const D: usize> MovingWalls<D> for GpuFluid<D> {
    fn structure_count(&self) -> usize {
        self.ns
    }

    fn begin_structure_window(&mut self, base: &StructureMotion<D>) {
        assert_eq!(base.len(), self.ns, "structure particle count");
        let q = &self.queue;
        let b = &self.bufs;
        q.write_buffer(&b.base[0], 0, cast_slice(&to_vec4(&base.pos)));
        q.write_buffer(&b.base[1], 0, cast_slice(&to_vec4(&base.vel)));
        q.write_buffer(&b.base[2], 0, cast_slice(&to_vec4(&base.acc)));
    }

    fn step_coupled(&mut self, dt: Real, tau: Real) -> StepStats {
        self.step_moving(dt, Some(tau))
    }

    fn structure_forces(&mut self, out: &mut Vec<Vect<D>>) {
        let Some(st) = &self.stages.structure else {
            out.clear();
            return;
        };
        let b = &self.bufs;
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            st.force_on_structure.dispatch(&mut pass, self.ns);
        }
        enc.copy_buffer_to_buffer(&b.sforce, 0, &b.sforce_read, 0, (16 * self.ns) as u64);
        self.queue.submit([enc.finish()]);
        let bytes = super::stage::read_mapped(&self.device, &b.sforce_read);
        *out = from_vec4(&vec_of::<[f32; 4]>(&bytes[..16 * self.ns]));
    }
}

impl<const D: usize> CoupledFluid<D> for GpuFluid<D> {
    type Snapshot = GpuSnapshot;

    fn save_snapshot(&mut self) -> GpuSnapshot {
        let src = self.snapshot_buffers();
        let copies = self.snap.get_or_init(|| {
            src.iter()
                .map(|b| super::stage::zeroed(&self.device, "window snapshot", b.size() as usize))
                .collect()
        });
        let to: Vec<&wgpu::Buffer> = copies.iter().collect();
        self.copy_all(&src, &to);
        let generation = self.snap_gen.get() + 1;
        self.snap_gen.set(generation);
        GpuSnapshot {
            generation,
            steps_since_reorder: self.steps_since_reorder,
            stats: self.stats,
        }
    }

    fn restore_snapshot(&mut self, s: &GpuSnapshot) {
        assert_eq!(
            s.generation,
            self.snap_gen.get(),
            "a GPU window snapshot can be restored only while it is the latest"
        );
        let copies = self.snap.get().expect("a snapshot was saved");
        let from: Vec<&wgpu::Buffer> = copies.iter().collect();
        self.copy_all(&from, &self.snapshot_buffers());
        self.steps_since_reorder = s.steps_since_reorder;
        self.stats = s.stats;
    }
}

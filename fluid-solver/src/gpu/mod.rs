//! The GPU backend (wgpu compute, WGSL in `shaders/`): the same physics as [`crate::cpu`], stage by
//! stage, on `f32` buffers that stay on the device.
//!
//! One step is one submission: kick, drift, the cell lists (cell index + counts, prefix sum, scatter,
//! per-cell sort so the order equals the CPU's stable counting sort exactly, and every
//! `reorder_every` evaluations a reorder of the fluid arrays by cell), summation density, EOS, walls,
//! forces, kick and the max |v|, |a| reduction; the two maxima (8 bytes) are the step's only read-back.
//! Particles come back to the host only in [`FluidBackend::state`].
//!
//! Vectors are `vec4<f32>` (z = 0 in 2D) so one shader serves both dimensions. The fixed walls' cell
//! lists and their wall-wall density sums are built once on the host at construction, as the CPU
//! backend does. The library never creates a device: the caller passes `&wgpu::Device` and
//! `&wgpu::Queue`; the device must allow 17 storage buffers per shader stage (request the adapter's
//! limits).

mod correction;
mod density;
mod eos;
mod forces;
mod integrate;
mod reduce;
pub mod shaders;
mod shifting;
mod sort;
pub mod stage;
mod structure;
pub mod uniforms;
mod walls;

#[cfg(test)]
#[path = "../adapter.rs"]
pub(crate) mod adapter;
#[cfg(test)]
mod tests;

use anyhow::bail;
use bytemuck::{cast_slice, Pod};
use sph_core::grid::{permute, CellGrid};
use sph_core::kernel::KernelKind;
use sph_core::lattice::Aabb;
use sph_core::{Real, Vect};

use crate::backend::{FluidBackend, StepStats};
use crate::case::{DensityMethod, PressureGradient, StructurePressure, WallPressure, WallVelocity};
use crate::physics::params::FluidParams;
use crate::state::{FluidState, WallState};
use stage::{storage, uniform, zeroed, Stage};
use uniforms::{Params, Step};

/// Cells per kernel support, as the CPU backend.
const GRID_REACH: usize = 2;

/// Storage buffers one stage binds at most (the forces pass).
pub const STORAGE_BUFFERS_NEEDED: u32 = 17;

/// The device buffers.
pub(crate) struct Buffers {
    pub prm: wgpu::Buffer,
    pub stp: wgpu::Buffer,
    // fluid
    pub pos: wgpu::Buffer,
    pub vel: wgpu::Buffer,
    pub acc: wgpu::Buffer,
    pub rho: wgpu::Buffer,
    pub drho: wgpu::Buffer,
    pub p: wgpu::Buffer,
    pub id: wgpu::Buffer,
    pub nbrs: wgpu::Buffer,
    /// The correction matrices `B` (two vec4 a particle; a 32-byte stub unless the gradient is
    /// corrected).
    pub corr: wgpu::Buffer,
    /// Each fluid particle's shift of the coming drift (a 16-byte stub unless shifting).
    pub shift: wgpu::Buffer,
    /// Reorder targets of pos, vel, acc, rho, drho, p, id (same order).
    pub scratch: [wgpu::Buffer; 7],
    // fluid cell lists
    pub cell_of: wgpu::Buffer,
    /// Counts, then (after the prefix sum) the start of each cell; `num_cells + 1` entries.
    pub cell_start: wgpu::Buffer,
    pub cursor: wgpu::Buffer,
    pub sorted: wgpu::Buffer,
    /// Block sums of the prefix sum's upper levels.
    pub scan_levels: Vec<wgpu::Buffer>,
    pub scan_params: Vec<wgpu::Buffer>,
    pub scan_top: wgpu::Buffer,
    // walls
    pub wpos: wgpu::Buffer,
    pub wvel: wgpu::Buffer,
    pub wacc: wgpu::Buffer,
    pub wrho: wgpu::Buffer,
    pub wdrho: wgpu::Buffer,
    pub wp: wgpu::Buffer,
    pub wsum: wgpu::Buffer,
    pub wvisc: wgpu::Buffer,
    pub wsorted: wgpu::Buffer,
    pub wcell: wgpu::Buffer,
    /// The fixed walls' part of their wall sums (host-computed once).
    pub ff: wgpu::Buffer,
    // structure particles (coupled runs; 16-byte stubs standalone)
    /// The parameters of the structure's own stages (`n_fluid` = `n_wall` = structure count, `adami`
    /// from `structure_pressure`).
    pub sprm: wgpu::Buffer,
    pub spos: wgpu::Buffer,
    pub svel: wgpu::Buffer,
    pub sacc: wgpu::Buffer,
    pub srho: wgpu::Buffer,
    pub sdrho: wgpu::Buffer,
    pub sp: wgpu::Buffer,
    pub svisc: wgpu::Buffer,
    pub ssum: wgpu::Buffer,
    pub sscale: wgpu::Buffer,
    pub sforce: wgpu::Buffer,
    pub sforce_read: wgpu::Buffer,
    /// The structure's state at the window's start (x, v, a).
    pub base: [wgpu::Buffer; 3],
    pub s_cell_of: wgpu::Buffer,
    pub s_cell_start: wgpu::Buffer,
    pub s_cursor: wgpu::Buffer,
    pub ssorted: wgpu::Buffer,
    pub s_scan_levels: Vec<wgpu::Buffer>,
    pub s_scan_params: Vec<wgpu::Buffer>,
    pub s_scan_top: wgpu::Buffer,
    /// The structure's cell grid (`origin`, `dims`, `inv_cell`, `reach`; `n_fluid` = structure count,
    /// `n_wall` = the fixed walls it can reach).
    pub sgrid: wgpu::Buffer,
    /// The fixed walls the structure can reach (their wall sums follow it).
    pub snear: wgpu::Buffer,
    // reduction
    pub maxima: wgpu::Buffer,
    pub maxima_read: wgpu::Buffer,
}

/// The compute stages.
pub(crate) struct Stages {
    pub sort: sort::Sort,
    pub density: Stage,
    pub eos: Stage,
    pub walls: Stage,
    pub forces: Stage,
    /// The correction matrices (corrected gradient only).
    pub correction: Option<Stage>,
    pub integrate: integrate::Integrate,
    pub reduce: Stage,
    /// The structure's stages (coupled runs only).
    pub structure: Option<structure::StructureStages>,
    /// Particle shifting (delta-plus only).
    pub shifting: Option<shifting::Shifting>,
}

/// The GPU fluid solver.
pub struct GpuFluid<const D: usize> {
    device: wgpu::Device,
    queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    pub(crate) params: FluidParams<D>,
    pub(crate) n: usize,
    /// Fixed wall particles.
    pub(crate) nw: usize,
    /// Structure particles (after the fixed walls in the host's `WallState`).
    pub(crate) ns: usize,
    /// Whether the wall sums follow the structure (see `cpu::needs_wall_sums`).
    pub(crate) needs_sums: bool,
    pub(crate) ncells: usize,
    /// Elements at each level of the prefix sum (level 0: `ncells + 1`).
    pub(crate) scan_sizes: Vec<usize>,
    /// Cells of the structure's grid and its prefix sum's levels.
    pub(crate) s_ncells: usize,
    pub(crate) s_scan_sizes: Vec<usize>,
    /// Fixed walls the structure can reach.
    pub(crate) n_near: usize,
    pub(crate) bufs: Buffers,
    pub(crate) stages: Stages,
    stats: StepStats,
    steps_since_reorder: u32,
    host_fluid: FluidState<D>,
    host_walls: WallState<D>,
    bytes: u64,
    /// Device copies of the state for an implicit scheme's window snapshot (made on first use) and
    /// the number of the snapshot they hold.
    snap: std::cell::OnceCell<Vec<wgpu::Buffer>>,
    snap_gen: std::cell::Cell<u64>,
}

/// `vec4` storage of `D`-vectors (z = 0 in 2D, w = 0).
pub(crate) fn to_vec4<const D: usize>(v: &[Vect<D>]) -> Vec<[f32; 4]> {
    v.iter()
        .map(|x| {
            let mut o = [0.0f32; 4];
            o[..D].copy_from_slice(x.as_slice());
            o
        })
        .collect()
}

/// Back from `vec4` storage.
pub(crate) fn from_vec4<const D: usize>(v: &[[f32; 4]]) -> Vec<Vect<D>> {
    v.iter().map(|x| Vect::<D>::from_fn(|i, _| x[i])).collect()
}

fn padded<const N: usize>(v: Vect<N>) -> [f32; 4] {
    let mut o = [0.0f32; 4];
    o[..N].copy_from_slice(v.as_slice());
    o
}

impl<const D: usize> GpuFluid<D> {
    /// A solver for fluid particles at rest at `fluid` and fixed walls at `walls` (as
    /// [`crate::cpu::CpuFluid::new`]: walls put in cell order first); the first evaluation is done here.
    pub fn new(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        params: FluidParams<D>,
        fluid: Vec<Vect<D>>,
        walls: Vec<Vect<D>>,
        domain: Aabb<D>,
    ) -> anyhow::Result<Self> {
        let cell = params.kernel.support();
        let mut wall_grid = CellGrid::with_reach(domain.min, domain.max, cell, GRID_REACH);
        wall_grid.build(&walls);
        let mut walls = WallState::fixed(walls, params.rho0);
        let order = wall_grid.sorted().to_vec();
        permute(&mut walls.pos, &order);
        let rho0 = params.rho0;
        Self::from_state(
            device,
            queue,
            params,
            FluidState::at_rest(fluid, rho0),
            walls,
            domain,
        )
    }

    /// From a full state (as [`crate::cpu::CpuFluid::from_state`], so both backends can start from the
    /// same state); the first evaluation is done here.
    pub fn from_state(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        params: FluidParams<D>,
        fluid: FluidState<D>,
        walls: WallState<D>,
        domain: Aabb<D>,
    ) -> anyhow::Result<Self> {
        let mut s = Self::upload(device, queue, params, fluid, walls, &[], domain)?;
        let mut enc = s.device.create_command_encoder(&Default::default());
        s.encode_evaluate(&mut enc);
        s.queue.submit([enc.finish()]);
        s.stats = s.read_maxima();
        Ok(s)
    }

    /// Resumes exactly from a checkpointed state (as [`crate::cpu::CpuFluid::restore`]): the arrays
    /// uploaded as saved, the reorder phase set, the cell lists rebuilt from the saved positions without
    /// reordering, nothing re-evaluated, so the next step continues the interrupted run.
    pub fn restore(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        params: FluidParams<D>,
        fluid: FluidState<D>,
        walls: WallState<D>,
        steps_since_reorder: u32,
        domain: Aabb<D>,
    ) -> anyhow::Result<Self> {
        let mut s = Self::upload(device, queue, params, fluid, walls, &[], domain)?;
        s.steps_since_reorder = steps_since_reorder;
        let mut enc = s.device.create_command_encoder(&Default::default());
        s.encode_cell_lists(&mut enc, false);
        {
            // from the saved densities: the saved run's matrices, as CpuFluid::restore
            let mut pass = enc.begin_compute_pass(&Default::default());
            s.encode_correction(&mut pass);
        }
        s.queue.submit([enc.finish()]);
        s.stats = s.read_maxima();
        Ok(s)
    }

    /// Creates the buffers and pipelines for a state, without evaluating it; the last
    /// `structure_scale.len()` wall particles are the structure, each with that mass scale.
    pub(crate) fn upload(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        params: FluidParams<D>,
        mut fluid: FluidState<D>,
        mut walls: WallState<D>,
        structure_scale: &[Real],
        domain: Aabb<D>,
    ) -> anyhow::Result<Self> {
        if !(D == 2 || D == 3) {
            bail!("the GPU backend supports 2D and 3D only");
        }
        let shifting = params.shifting == crate::case::Shifting::DeltaPlus;
        let limits = device.limits();
        if limits.max_storage_buffers_per_shader_stage < STORAGE_BUFFERS_NEEDED {
            bail!(
                "the GPU device allows {} storage buffers per shader stage; the GPU backend needs {} (create the device with the adapter's limits)",
                limits.max_storage_buffers_per_shader_stage,
                STORAGE_BUFFERS_NEEDED
            );
        }
        let n = fluid.len();
        let ns = structure_scale.len();
        let corrected = params.pressure_gradient == PressureGradient::Corrected;
        let nw = walls.len() - ns;
        if fluid.neighbours.len() != n {
            fluid.neighbours.resize(n, 0);
        }
        let k = params.kernel;
        let cell = k.support();
        let mut wall_grid = CellGrid::with_reach(domain.min, domain.max, cell, GRID_REACH);
        wall_grid.build(&walls.pos[..nw]);
        let ff = crate::cpu::sums_over(&k, &wall_grid, &walls.pos[..nw], None, &walls.pos[..nw]);
        walls.wall_sum[..nw].copy_from_slice(&ff);
        walls.mass_scale = crate::cpu::structure_scale(nw, ns, structure_scale);
        let dims = wall_grid.dims();
        let ncells = wall_grid.num_cells();
        let levels_of = |ncells: usize| {
            let mut sizes = vec![ncells + 1];
            while *sizes.last().unwrap() > 256 {
                let last = *sizes.last().unwrap();
                sizes.push(last.div_ceil(256));
            }
            sizes
        };
        let scan_sizes = levels_of(ncells);
        // the structure's own grid (its region, or the domain) and the fixed walls it can reach
        let sg = crate::cpu::structure_grid(&params, &domain);
        let s_ncells = if ns > 0 { sg.num_cells() } else { 0 };
        let s_scan_sizes = if ns > 0 {
            levels_of(s_ncells)
        } else {
            Vec::new()
        };
        let near: Vec<u32> = crate::cpu::near_fixed_walls(&params, &walls.pos[..nw])
            .unwrap_or_else(|| (0..nw as u32).collect());
        if limits.max_compute_workgroups_per_dimension < stage::MAX_GROUPS_PER_DIM {
            bail!(
                "the device allows {} workgroups per dispatch dimension; the backend needs {}",
                limits.max_compute_workgroups_per_dimension,
                stage::MAX_GROUPS_PER_DIM
            );
        }
        let biggest = (16 * n.max(nw).max(ns)).max(4 * (ncells + 1)) as u64;
        if biggest > limits.max_storage_buffer_binding_size {
            bail!(
                "a {biggest}-byte buffer exceeds the device's storage binding limit of {} bytes",
                limits.max_storage_buffer_binding_size
            );
        }
        let mut gdims = [1u32; 4];
        for d in 0..D {
            gdims[d] = dims[d] as u32;
        }
        gdims[3] = ncells as u32;
        let origin = wall_grid.origin();
        let mut og = [0.0f32; 4];
        og[..D].copy_from_slice(origin.as_slice());
        let h = k.h();
        let prm = Params {
            origin: og,
            dims: gdims,
            inv_cell: wall_grid.inv_cell(),
            reach: wall_grid.reach() as u32,
            n_fluid: n as u32,
            n_wall: nw as u32,
            inv_h: k.inv_h(),
            norm: k.norm(),
            kernel_kind: match k.kind() {
                KernelKind::WendlandC2 => 0,
                KernelKind::CubicSpline => 1,
            },
            dim: D as u32,
            s2: k.support() * k.support(),
            mass: params.mass,
            rho0: params.rho0,
            c0: params.c0,
            eos_b: params.rho0 * params.c0 * params.c0 / params.gamma,
            gamma: params.gamma,
            inv_gamma: 1.0 / params.gamma,
            h,
            nu4m: 4.0 * params.mass * params.nu,
            eta2: params.eta2,
            av2mh: 2.0 * params.mass * params.alpha * params.c0 * h,
            delta_term: 2.0 * params.delta * h * params.c0 * params.mass,
            density: match params.density {
                DensityMethod::SummationCorrected => 0,
                DensityMethod::Summation => 1,
                DensityMethod::Continuity => 2,
            },
            adami: u32::from(params.wall_pressure == WallPressure::Adami),
            no_slip: u32::from(params.wall_velocity == WallVelocity::NoSlip),
            inv_rho0: 1.0 / params.rho0,
            n_structure: ns as u32,
            corrected: u32::from(corrected),
            riemann: u32::from(params.riemann == crate::case::Riemann::LowDissipation),
            shift_ah: -params.shifting_coefficient * h,
            w_dx: k.w(params.dx),
            ..Default::default()
        };
        let sprm = Params {
            n_fluid: ns as u32,
            n_wall: ns as u32,
            adami: u32::from(params.structure_pressure == StructurePressure::Adami),
            ..prm
        };
        let mut sdims = [1u32; 4];
        for d in 0..D {
            sdims[d] = sg.dims()[d] as u32;
        }
        sdims[3] = sg.num_cells() as u32;
        let mut sorigin = [0.0f32; 4];
        sorigin[..D].copy_from_slice(sg.origin().as_slice());
        let sgrid = Params {
            origin: sorigin,
            dims: sdims,
            inv_cell: sg.inv_cell(),
            reach: sg.reach() as u32,
            n_fluid: ns as u32,
            n_wall: near.len() as u32,
            ..prm
        };
        let dev = device;
        let v4 = |v: &[Vect<D>]| to_vec4(v);
        let wsorted: Vec<u32> = wall_grid.sorted().to_vec();
        let levels = |label, sizes: &[usize]| -> Vec<wgpu::Buffer> {
            sizes
                .iter()
                .skip(1)
                .map(|&m| zeroed(dev, label, 4 * m))
                .collect()
        };
        let scan_levels = levels("scan level", &scan_sizes);
        let fw = |v: &[Vect<D>]| v4(&v[..nw]);
        let sv = |v: &[Vect<D>]| v4(&v[nw..]);
        let sscale: Vec<f32> = if structure_scale.iter().all(|&x| x == 1.0) {
            vec![1.0; ns]
        } else {
            structure_scale.to_vec()
        };
        let scan_params_of = |sizes: &[usize]| -> Vec<wgpu::Buffer> {
            sizes
                .iter()
                .map(|&m| {
                    uniform(
                        dev,
                        "scan params",
                        bytemuck::bytes_of(&uniforms::ScanParams {
                            n: m as u32,
                            ..Default::default()
                        }),
                    )
                })
                .collect()
        };
        let scan_params = scan_params_of(&scan_sizes);
        let bufs = Buffers {
            prm: uniform(dev, "params", bytemuck::bytes_of(&prm)),
            stp: uniform(
                dev,
                "step",
                bytemuck::bytes_of(&Step {
                    gravity: padded(params.gravity),
                    ..Default::default()
                }),
            ),
            pos: storage(dev, "pos", cast_slice(&v4(&fluid.pos))),
            vel: storage(dev, "vel", cast_slice(&v4(&fluid.vel))),
            acc: storage(dev, "acc", cast_slice(&v4(&fluid.acc))),
            rho: storage(dev, "rho", cast_slice(&fluid.rho)),
            drho: storage(dev, "drho", cast_slice(&fluid.drho)),
            p: storage(dev, "p", cast_slice(&fluid.p)),
            id: storage(dev, "id", cast_slice(&fluid.id)),
            nbrs: storage(dev, "neighbours", cast_slice(&fluid.neighbours)),
            corr: zeroed(dev, "correction", if corrected { 32 * n } else { 32 }),
            shift: zeroed(dev, "shift", if shifting { 16 * n } else { 16 }),
            scratch: [
                zeroed(dev, "pos'", 16 * n),
                zeroed(dev, "vel'", 16 * n),
                zeroed(dev, "acc'", 16 * n),
                zeroed(dev, "rho'", 4 * n),
                zeroed(dev, "drho'", 4 * n),
                zeroed(dev, "p'", 4 * n),
                zeroed(dev, "id'", 4 * n),
            ],
            cell_of: zeroed(dev, "cell_of", 4 * n),
            cell_start: zeroed(dev, "cell_start", 4 * (ncells + 1)),
            cursor: zeroed(dev, "cursor", 4 * ncells),
            sorted: zeroed(dev, "sorted", 4 * n),
            scan_levels,
            scan_params,
            scan_top: zeroed(dev, "scan top", 16),
            wpos: storage(dev, "wpos", cast_slice(&fw(&walls.pos))),
            wvel: storage(dev, "wvel", cast_slice(&fw(&walls.vel))),
            wacc: storage(dev, "wacc", cast_slice(&fw(&walls.acc))),
            wrho: storage(dev, "wrho", cast_slice(&walls.rho[..nw])),
            wdrho: storage(dev, "wdrho", cast_slice(&walls.drho[..nw])),
            wp: storage(dev, "wp", cast_slice(&walls.p[..nw])),
            wsum: storage(dev, "wall_sum", cast_slice(&ff)),
            wvisc: storage(dev, "wvisc", cast_slice(&fw(&walls.vel_visc))),
            wsorted: storage(dev, "wsorted", cast_slice(&wsorted)),
            wcell: storage(dev, "wcell_start", cast_slice(wall_grid.cell_starts())),
            ff: storage(dev, "fixed wall sums", cast_slice(&ff)),
            sprm: uniform(dev, "structure params", bytemuck::bytes_of(&sprm)),
            spos: storage(dev, "spos", cast_slice(&sv(&walls.pos))),
            svel: storage(dev, "svel", cast_slice(&sv(&walls.vel))),
            sacc: storage(dev, "sacc", cast_slice(&sv(&walls.acc))),
            srho: storage(dev, "srho", cast_slice(&walls.rho[nw..])),
            sdrho: storage(dev, "sdrho", cast_slice(&walls.drho[nw..])),
            sp: storage(dev, "sp", cast_slice(&walls.p[nw..])),
            svisc: storage(dev, "svisc", cast_slice(&sv(&walls.vel_visc))),
            ssum: storage(
                dev,
                "structure wall sums",
                cast_slice(&walls.wall_sum[nw..]),
            ),
            sscale: storage(dev, "structure mass scale", cast_slice(&sscale)),
            sforce: zeroed(dev, "structure force", 16 * ns),
            sforce_read: dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("structure force read-back"),
                size: (16 * ns).max(16) as u64,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            base: [
                storage(dev, "structure x_n", cast_slice(&sv(&walls.pos))),
                storage(dev, "structure v_n", cast_slice(&sv(&walls.vel))),
                storage(dev, "structure a_n", cast_slice(&sv(&walls.acc))),
            ],
            s_cell_of: zeroed(dev, "s_cell_of", 4 * ns),
            s_cell_start: zeroed(
                dev,
                "s_cell_start",
                if ns > 0 { 4 * (s_ncells + 1) } else { 16 },
            ),
            s_cursor: zeroed(dev, "s_cursor", 4 * s_ncells),
            ssorted: zeroed(dev, "ssorted", 4 * ns),
            s_scan_levels: levels("structure scan level", &s_scan_sizes),
            s_scan_params: scan_params_of(&s_scan_sizes),
            s_scan_top: zeroed(dev, "structure scan top", 16),
            sgrid: uniform(dev, "structure grid", bytemuck::bytes_of(&sgrid)),
            snear: storage(dev, "near fixed walls", cast_slice(&near)),
            maxima: zeroed(dev, "maxima", 8),
            maxima_read: dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("maxima read-back"),
                size: 8,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
        };
        let stages = Stages {
            sort: sort::Sort::new(dev, &bufs),
            density: density::stage(dev, &bufs),
            eos: eos::stage(dev, &bufs),
            walls: walls::stage(dev, &bufs),
            forces: forces::stage(dev, &bufs),
            correction: corrected.then(|| correction::stage(dev, &bufs)),
            integrate: integrate::Integrate::new(dev, &bufs),
            reduce: reduce::stage(dev, &bufs),
            structure: (ns > 0).then(|| structure::StructureStages::new(dev, &bufs, corrected)),
            shifting: shifting.then(|| shifting::Shifting::new(dev, &bufs)),
        };
        let bytes = buffer_bytes(&bufs);
        let info = device.adapter_info();
        tracing::info!(
            "GPU backend on `{}` ({:?}, {:?}), driver {} {}: {} fluid + {} wall + {} structure particles, {} cells, {:.1} MiB of buffers",
            info.name,
            info.device_type,
            info.backend,
            info.driver,
            info.driver_info,
            n,
            nw,
            ns,
            ncells,
            bytes as f64 / (1 << 20) as f64
        );
        Ok(Self {
            device: device.clone(),
            queue: queue.clone(),
            info,
            needs_sums: ns > 0 && crate::cpu::needs_wall_sums(&params),
            params,
            n,
            nw,
            ns,
            ncells,
            scan_sizes,
            s_ncells,
            s_scan_sizes,
            n_near: near.len(),
            bufs,
            stages,
            stats: StepStats::default(),
            steps_since_reorder: u32::MAX,
            host_fluid: fluid,
            host_walls: walls,
            bytes,
            snap: std::cell::OnceCell::new(),
            snap_gen: std::cell::Cell::new(0),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &FluidParams<D> {
        &self.params
    }

    /// Bytes of all device buffers this solver allocated.
    pub fn buffer_bytes(&self) -> u64 {
        self.bytes
    }

    /// Encodes the cell lists: counts, prefix sum, scatter, per-cell sort; with `reorder`, the fluid
    /// arrays are then put in cell order and the sorted list becomes the identity.
    pub(crate) fn encode_cell_lists(&self, enc: &mut wgpu::CommandEncoder, reorder: bool) {
        let b = &self.bufs;
        let st = &self.stages.sort;
        enc.clear_buffer(&b.cell_start, 0, None);
        enc.clear_buffer(&b.cursor, 0, None);
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            st.lists
                .dispatch(&mut pass, self.n, self.ncells, &self.scan_sizes);
            if reorder {
                st.permute.dispatch(&mut pass, self.n);
            }
        }
        if reorder {
            let main = [&b.pos, &b.vel, &b.acc, &b.rho, &b.drho, &b.p, &b.id];
            for (src, dst) in b.scratch.iter().zip(main) {
                enc.copy_buffer_to_buffer(src, 0, dst, 0, None);
            }
            let mut pass = enc.begin_compute_pass(&Default::default());
            st.identity.dispatch(&mut pass, self.n);
        }
    }

    /// Encodes one evaluation (as `CpuFluid::evaluate`).
    fn encode_evaluate(&mut self, enc: &mut wgpu::CommandEncoder) {
        let reorder = self.steps_since_reorder >= self.params.reorder_every;
        if reorder {
            self.steps_since_reorder = 0;
        }
        self.steps_since_reorder = self.steps_since_reorder.saturating_add(1);
        self.encode_cell_lists(enc, reorder);
        let mut pass = enc.begin_compute_pass(&Default::default());
        self.encode_physics(&mut pass);
    }

    /// Density (summation methods), EOS, walls, forces.
    pub(crate) fn encode_physics(&self, pass: &mut wgpu::ComputePass<'_>) {
        let s = &self.stages;
        if self.params.density != DensityMethod::Continuity {
            s.density.dispatch(pass, self.n);
        }
        s.eos.dispatch(pass, self.n);
        s.walls.dispatch(pass, self.nw);
        if let Some(st) = &s.structure {
            st.walls.dispatch(pass, self.ns);
        }
        self.encode_correction(pass);
        s.forces.dispatch(pass, self.n);
        if let Some(st) = &s.structure {
            st.forces_on_fluid.dispatch(pass, self.n);
        }
    }

    /// The correction matrices (corrected gradient only): the fluid's and fixed walls' terms, then
    /// the structure's and the inverse.
    pub(crate) fn encode_correction(&self, pass: &mut wgpu::ComputePass<'_>) {
        let s = &self.stages;
        if let Some(c) = &s.correction {
            c.dispatch(pass, self.n);
            if let Some(st) = &s.structure {
                st.correction
                    .as_ref()
                    .expect("built with the correction")
                    .dispatch(pass, self.n);
            }
        }
    }

    /// Encodes a half kick of the fluid velocities.
    pub(crate) fn encode_kick(&self, pass: &mut wgpu::ComputePass<'_>) {
        self.stages.integrate.kick_fluid.dispatch(pass, self.n);
    }

    /// With the continuity density: the density rates at the current positions (still those of the
    /// last cell lists) and half-step velocities, then `rho += dt drho` for fluid and EOS walls, as
    /// `CpuFluid::advance_density`. The wall and force stages compute the rates (their other outputs
    /// are recomputed by the evaluation that follows the drift).
    pub(crate) fn encode_advance_density(&self, pass: &mut wgpu::ComputePass<'_>) {
        if self.params.density != DensityMethod::Continuity {
            return;
        }
        let s = &self.stages;
        s.walls.dispatch(pass, self.nw);
        if let Some(st) = &s.structure {
            st.walls.dispatch(pass, self.ns);
        }
        s.forces.dispatch(pass, self.n);
        if let Some(st) = &s.structure {
            st.forces_on_fluid.dispatch(pass, self.n);
        }
        s.integrate.advance_fluid_density.dispatch(pass, self.n);
        if self.params.wall_pressure == WallPressure::Eos {
            s.integrate.advance_wall_density.dispatch(pass, self.nw);
        }
        if let Some(st) = &s.structure {
            if self.params.structure_pressure == StructurePressure::Paper {
                st.advance_density.dispatch(pass, self.ns);
            }
        }
    }

    /// Encodes the reduction and the copy of its result to the read-back buffer (the maxima buffer
    /// must have been cleared earlier in the same encoder, outside any pass).
    fn encode_reduce(&self, enc: &mut wgpu::CommandEncoder) {
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.stages.reduce.dispatch(&mut pass, self.n);
        }
        enc.copy_buffer_to_buffer(&self.bufs.maxima, 0, &self.bufs.maxima_read, 0, 8);
    }

    /// Clears the maxima, reduces, submits and reads them back.
    fn read_maxima(&self) -> StepStats {
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&self.bufs.maxima, 0, None);
        self.encode_reduce(&mut enc);
        self.queue.submit([enc.finish()]);
        self.maxima_from_readback()
    }

    fn maxima_from_readback(&self) -> StepStats {
        let bytes = stage::read_mapped(&self.device, &self.bufs.maxima_read);
        let m: Vec<u32> = vec_of(&bytes);
        StepStats {
            u_max: f32::from_bits(m[0]).sqrt(),
            a_max: f32::from_bits(m[1]).sqrt(),
        }
    }

    fn write_step(&self, dt: Real, tau: Real) {
        let s = Step {
            gravity: padded(self.params.gravity),
            half_dt: 0.5 * dt,
            dt,
            tau,
            ..Default::default()
        };
        self.queue
            .write_buffer(&self.bufs.stp, 0, bytemuck::bytes_of(&s));
    }

    /// Downloads several buffers in one submission.
    pub(crate) fn download_many(&self, list: &[(&wgpu::Buffer, usize)]) -> Vec<Vec<u8>> {
        let mut enc = self.device.create_command_encoder(&Default::default());
        let staging: Vec<Option<wgpu::Buffer>> = list
            .iter()
            .map(|(buf, bytes)| {
                (*bytes > 0).then(|| {
                    let s = self.device.create_buffer(&wgpu::BufferDescriptor {
                        label: Some("download"),
                        size: *bytes as u64,
                        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                        mapped_at_creation: false,
                    });
                    enc.copy_buffer_to_buffer(buf, 0, &s, 0, *bytes as u64);
                    s
                })
            })
            .collect();
        self.queue.submit([enc.finish()]);
        for s in staging.iter().flatten() {
            s.slice(..)
                .map_async(wgpu::MapMode::Read, |r| r.expect("GPU buffer map failed"));
        }
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .expect("GPU poll failed");
        staging
            .iter()
            .map(|s| match s {
                Some(s) => {
                    let v = s.slice(..).get_mapped_range().expect("mapped").to_vec();
                    s.unmap();
                    v
                }
                None => Vec::new(),
            })
            .collect()
    }

    /// Copies the device state into the host mirrors.
    fn sync_host(&mut self) {
        let (n, nw, ns) = (self.n, self.nw, self.ns);
        let b = &self.bufs;
        let mut got = self.download_many(&[
            (&b.pos, 16 * n),
            (&b.vel, 16 * n),
            (&b.acc, 16 * n),
            (&b.rho, 4 * n),
            (&b.drho, 4 * n),
            (&b.p, 4 * n),
            (&b.id, 4 * n),
            (&b.nbrs, 4 * n),
            (&b.wrho, 4 * nw),
            (&b.wdrho, 4 * nw),
            (&b.wp, 4 * nw),
            (&b.wvisc, 16 * nw),
            (&b.wsum, 4 * nw),
            (&b.spos, 16 * ns),
            (&b.svel, 16 * ns),
            (&b.sacc, 16 * ns),
            (&b.srho, 4 * ns),
            (&b.sdrho, 4 * ns),
            (&b.sp, 4 * ns),
            (&b.svisc, 16 * ns),
            (&b.ssum, 4 * ns),
        ]);
        // the structure's arrays follow the fixed walls' (the CPU backend's layout)
        for (fixed, st) in [(8, 16), (9, 17), (10, 18), (11, 19), (12, 20)] {
            let tail = std::mem::take(&mut got[st]);
            got[fixed].extend_from_slice(&tail);
        }
        let f = &mut self.host_fluid;
        f.pos = from_vec4(&vec_of::<[f32; 4]>(&got[0]));
        f.vel = from_vec4(&vec_of::<[f32; 4]>(&got[1]));
        f.acc = from_vec4(&vec_of::<[f32; 4]>(&got[2]));
        f.rho = vec_of(&got[3]);
        f.drho = vec_of(&got[4]);
        f.p = vec_of(&got[5]);
        f.id = vec_of(&got[6]);
        f.neighbours = vec_of(&got[7]);
        let w = &mut self.host_walls;
        w.rho = vec_of(&got[8]);
        w.drho = vec_of(&got[9]);
        w.p = vec_of(&got[10]);
        w.vel_visc = from_vec4(&vec_of::<[f32; 4]>(&got[11]));
        w.wall_sum = vec_of(&got[12]);
        if ns > 0 {
            let v = |g: &[u8]| from_vec4::<D>(&vec_of::<[f32; 4]>(g));
            w.pos[nw..].copy_from_slice(&v(&got[13]));
            w.vel[nw..].copy_from_slice(&v(&got[14]));
            w.acc[nw..].copy_from_slice(&v(&got[15]));
        }
    }
}

/// `bytemuck` copy of a downloaded buffer (handles empty and unaligned byte vectors).
pub(crate) fn vec_of<T: Pod>(bytes: &[u8]) -> Vec<T> {
    bytemuck::pod_collect_to_vec(bytes)
}

fn buffer_bytes(b: &Buffers) -> u64 {
    let mut all: Vec<&wgpu::Buffer> = vec![
        &b.prm,
        &b.stp,
        &b.pos,
        &b.vel,
        &b.acc,
        &b.rho,
        &b.drho,
        &b.p,
        &b.id,
        &b.nbrs,
        &b.corr,
        &b.shift,
        &b.cell_of,
        &b.cell_start,
        &b.cursor,
        &b.sorted,
        &b.scan_top,
        &b.wpos,
        &b.wvel,
        &b.wacc,
        &b.wrho,
        &b.wdrho,
        &b.wp,
        &b.wsum,
        &b.wvisc,
        &b.wsorted,
        &b.wcell,
        &b.ff,
        &b.sprm,
        &b.spos,
        &b.svel,
        &b.sacc,
        &b.srho,
        &b.sdrho,
        &b.sp,
        &b.svisc,
        &b.ssum,
        &b.sscale,
        &b.sforce,
        &b.sforce_read,
        &b.s_cell_of,
        &b.s_cell_start,
        &b.s_cursor,
        &b.ssorted,
        &b.s_scan_top,
        &b.sgrid,
        &b.snear,
        &b.maxima,
        &b.maxima_read,
    ];
    all.extend(b.base.iter());
    all.extend(b.s_scan_levels.iter());
    all.extend(b.s_scan_params.iter());
    all.extend(b.scratch.iter());
    all.extend(b.scan_levels.iter());
    all.extend(b.scan_params.iter());
    all.iter().map(|x| x.size()).sum()
}

impl<const D: usize> FluidBackend<D> for GpuFluid<D> {
    fn describe(&self) -> String {
        format!(
            "gpu (wgpu, adapter `{}`, {:?} {:?}, driver {} {})",
            self.info.name,
            self.info.device_type,
            self.info.backend,
            self.info.driver,
            self.info.driver_info
        )
    }

    fn step(&mut self, dt: Real) -> StepStats {
        self.step_moving(dt, None)
    }

    fn stats(&self) -> StepStats {
        self.stats
    }

    fn set_gravity(&mut self, g: Vect<D>) {
        self.params.gravity = g;
    }

    fn reorder_phase(&self) -> Option<u32> {
        Some(self.steps_since_reorder)
    }

    fn state(&mut self) -> (&FluidState<D>, &WallState<D>) {
        self.sync_host();
        (&self.host_fluid, &self.host_walls)
    }
}

impl<const D: usize> GpuFluid<D> {
    /// One step of `dt`; with `tau`, the structure is moved `tau` into the window (its cell list and
    /// the wall sums rebuilt) before the drift, all in the step's one submission.
    pub(crate) fn step_moving(&mut self, dt: Real, tau: Option<Real>) -> StepStats {
        self.write_step(dt, tau.unwrap_or(0.0));
        let mut enc = self.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&self.bufs.maxima, 0, None);
        {
            let shifting = self.stages.shifting.as_ref();
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.encode_kick(&mut pass);
            if let Some(sh) = shifting {
                // the shift from the last evaluation's state (before the continuity density's
                // advance, as the CPU's inverse densities) and the largest speed after the half
                // kick; the maxima are cleared again for the step's own
                self.stages.reduce.dispatch(&mut pass, self.n);
                sh.shift.dispatch(&mut pass, self.n);
                drop(pass);
                enc.clear_buffer(&self.bufs.maxima, 0, None);
                pass = enc.begin_compute_pass(&Default::default());
            }
            self.encode_advance_density(&mut pass);
            match shifting {
                Some(sh) => sh.drift.dispatch(&mut pass, self.n),
                None => self.stages.integrate.drift.dispatch(&mut pass, self.n),
            }
        }
        // the structure moves after the continuity density's advance (rates of the step's start
        // state, as the CPU backend) and before the evaluation
        if tau.is_some() {
            self.encode_structure(&mut enc, true);
        }
        self.encode_evaluate(&mut enc);
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            self.encode_kick(&mut pass);
        }
        self.encode_reduce(&mut enc);
        self.queue.submit([enc.finish()]);
        self.stats = self.maxima_from_readback();
        self.stats
    }
}

//! Each GPU stage against its CPU twin on the same input (needs an adapter; prints
//! `SKIPPED: no GPU adapter` without one unless `SPILLWAY_REQUIRE_GPU=1`).
//!
//! The input is the 2D dam break (and a 3D one) at a coarse spacing after some CPU steps (so the
//! particles are disordered and moving), with its fluid particles shuffled for the sort test. Errors
//! are `max_i |gpu_i - cpu_i| / max_i |cpu_i|` (relative to the field's largest magnitude: pressures
//! and accelerations pass through zero, so a per-particle ratio would be meaningless there).

use super::adapter::{for_test, Gpu};
use super::*;
use crate::cpu::CpuFluid;
use crate::physics::timestep::stable_dt;
use crate::setup::{prepare, AnySetup, Setup};

fn case_path(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../cases")
        .join(name)
}

fn setup2(extra: &[&str]) -> Setup<2> {
    let mut o = vec!["fluid.dx=0.005".to_string()];
    o.extend(extra.iter().map(|s| s.to_string()));
    match prepare(&case_path("dam_break_2d.toml"), &o).expect("case") {
        AnySetup::D2(s) => s,
        AnySetup::D3(_) => unreachable!(),
    }
}

fn setup3() -> Setup<3> {
    setup3_with(&[])
}

fn setup3_with(extra: &[&str]) -> Setup<3> {
    let mut o = vec!["fluid.dx=0.02".to_string()];
    o.extend(extra.iter().map(|s| s.to_string()));
    match prepare(&case_path("dam_break_3d.toml"), &o).expect("case") {
        AnySetup::D3(s) => s,
        AnySetup::D2(_) => unreachable!(),
    }
}

/// A CPU solver advanced `steps` steps from the case's initial state.
fn advanced<const D: usize>(s: &Setup<D>, steps: usize) -> CpuFluid<D> {
    let p = &s.params;
    let mut c = CpuFluid::new(p.clone(), s.fluid.clone(), s.walls.clone(), s.domain);
    for _ in 0..steps {
        let st = c.stats();
        let dt = stable_dt(p.h(), p.c0, p.nu, p.cfl, st.u_max, st.a_max);
        c.step(dt);
    }
    c
}

fn max_rel(gpu: &[f32], cpu: &[f32]) -> f64 {
    assert_eq!(gpu.len(), cpu.len());
    let scale = cpu
        .iter()
        .map(|x| x.abs() as f64)
        .fold(0.0, f64::max)
        .max(1e-30);
    let err = gpu
        .iter()
        .zip(cpu)
        .map(|(g, c)| (*g as f64 - *c as f64).abs())
        .fold(0.0, nan_max);
    err / scale
}

fn max_rel_v<const D: usize>(gpu: &[Vect<D>], cpu: &[Vect<D>]) -> f64 {
    assert_eq!(gpu.len(), cpu.len());
    let scale = cpu
        .iter()
        .map(|x| x.norm() as f64)
        .fold(0.0, f64::max)
        .max(1e-30);
    let err = gpu
        .iter()
        .zip(cpu)
        .map(|(g, c)| (g - c).norm() as f64)
        .fold(0.0, nan_max);
    err / scale
}

/// `max` that keeps NaN (a stage that left a poisoned output must fail).
/// The GPU's correction matrices (two vec4 a particle, `(xx, yy, zz, xy), (xz, yz, ., .)`) against
/// the CPU's, relative to the largest entry.
fn max_rel_m<const D: usize>(gpu: &[[f32; 4]], cpu: &[crate::physics::correction::Mat<D>]) -> f64 {
    assert_eq!(gpu.len(), 2 * cpu.len());
    let at = |k: usize, r: usize, c: usize| -> f32 {
        let (a, b) = (gpu[2 * k], gpu[2 * k + 1]);
        match (r.min(c), r.max(c)) {
            (0, 0) => a[0],
            (1, 1) => a[1],
            (2, 2) => a[2],
            (0, 1) => a[3],
            (0, 2) => b[0],
            (1, 2) => b[1],
            _ => unreachable!(),
        }
    };
    let scale = cpu.iter().map(|m| m.abs().max() as f64).fold(0.0, f64::max);
    let mut err = 0.0f64;
    for (k, m) in cpu.iter().enumerate() {
        for r in 0..D {
            for c in 0..D {
                err = nan_max(err, (at(k, r, c) as f64 - m[(r, c)] as f64).abs());
            }
        }
    }
    err / scale
}

fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

const TOL: f64 = 1e-5;

/// Pressures: the Tait EOS amplifies one ulp of `rho/rho0` about `7/(x^7 - 1)` times (~1e-5 of the
/// largest dam-break pressure per ulp), below what f32 densities resolve; so the error is asserted as
/// the density error it is equivalent to, `|dp| / (rho0 c0^2)` (`dp/drho = c0^2`), and the plain ratio
/// to `max |p|` is printed beside it.
fn check_pressure(label: &str, gpu: &[f32], cpu: &[f32], rho0_c02: f64) {
    let plain = max_rel(gpu, cpu);
    let err = gpu
        .iter()
        .zip(cpu)
        .map(|(g, c)| (*g as f64 - *c as f64).abs())
        .fold(0.0, nan_max)
        / rho0_c02;
    eprintln!("  {label:<40} max rel error {plain:.3e} (of max |p|); as density {err:.3e}");
    assert!(err <= TOL, "{label}: {err:.3e} > {TOL:.0e}");
}

fn check(label: &str, err: f64) {
    eprintln!("  {label:<40} max rel error {err:.3e}");
    assert!(err <= TOL, "{label}: {err:.3e} > {TOL:.0e}");
}

impl<const D: usize> GpuFluid<D> {
    /// Overwrites every fluid and wall array on the device with `f` and `w` (same lengths).
    fn write_state(&self, f: &FluidState<D>, w: &WallState<D>) {
        let q = &self.queue;
        let b = &self.bufs;
        q.write_buffer(&b.pos, 0, cast_slice(&to_vec4(&f.pos)));
        q.write_buffer(&b.vel, 0, cast_slice(&to_vec4(&f.vel)));
        q.write_buffer(&b.acc, 0, cast_slice(&to_vec4(&f.acc)));
        q.write_buffer(&b.rho, 0, cast_slice(&f.rho));
        q.write_buffer(&b.drho, 0, cast_slice(&f.drho));
        q.write_buffer(&b.p, 0, cast_slice(&f.p));
        q.write_buffer(&b.id, 0, cast_slice(&f.id));
        if !w.is_empty() {
            q.write_buffer(&b.wrho, 0, cast_slice(&w.rho));
            q.write_buffer(&b.wdrho, 0, cast_slice(&w.drho));
            q.write_buffer(&b.wp, 0, cast_slice(&w.p));
            q.write_buffer(&b.wvisc, 0, cast_slice(&to_vec4(&w.vel_visc)));
        }
    }

    /// Fills `bufs` with NaN bit patterns (so a stage that wrote nothing cannot pass as equal).
    fn poison(&self, bufs: &[&wgpu::Buffer]) {
        for b in bufs {
            let words = vec![0x7fc0_0000u32; (b.size() / 4) as usize];
            self.queue.write_buffer(b, 0, cast_slice(&words));
        }
    }

    /// Runs `f` in one compute pass and submits.
    fn run_pass(&self, f: impl FnOnce(&Self, &mut wgpu::ComputePass<'_>)) {
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            f(self, &mut pass);
        }
        self.queue.submit([enc.finish()]);
    }

    fn cell_lists(&self, reorder: bool) -> (Vec<u32>, Vec<u32>) {
        let mut enc = self.device.create_command_encoder(&Default::default());
        self.encode_cell_lists(&mut enc, reorder);
        self.queue.submit([enc.finish()]);
        let got = self.download_many(&[
            (&self.bufs.cell_start, 4 * (self.ncells + 1)),
            (&self.bufs.sorted, 4 * self.n),
        ]);
        (vec_of(&got[0]), vec_of(&got[1]))
    }
}

/// A fixed pseudo-random permutation.
fn shuffled(n: usize) -> Vec<u32> {
    let mut order: Vec<u32> = (0..n as u32).collect();
    let mut s = 12345u64;
    for i in (1..n).rev() {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        order.swap(i, (s >> 33) as usize % (i + 1));
    }
    order
}

fn shuffle_state<const D: usize>(f: &mut FluidState<D>) {
    f.permute(&shuffled(f.len()));
}

/// Sort order and cell ranges equal `CellGrid` exactly, on shuffled particles (some pushed outside
/// the grid to exercise the clamping); the reorder equals `permute` by the CPU's order.
fn sort_case<const D: usize>(g: &Gpu, s: &Setup<D>, steps: usize) {
    let c = advanced(s, steps);
    let mut f = c.fluid.clone();
    shuffle_state(&mut f);
    for k in (0..f.len()).step_by(97) {
        f.pos[k][0] = s.domain.min[0] - 0.05 * (k % 3) as f32;
        f.pos[k][1] = s.domain.max[1] + 1.0;
    }
    let gf = GpuFluid::upload(
        &g.device,
        &g.queue,
        s.params.clone(),
        f.clone(),
        c.walls.clone(),
        &[],
        s.domain,
    )
    .unwrap();
    let mut grid = CellGrid::with_reach(
        s.domain.min,
        s.domain.max,
        s.params.kernel.support(),
        GRID_REACH,
    );
    grid.build(&f.pos);
    let (starts, sorted) = gf.cell_lists(false);
    assert_eq!(starts, grid.cell_starts(), "cell ranges");
    assert_eq!(sorted, grid.sorted(), "sort order");
    let (starts2, sorted2) = gf.cell_lists(true);
    assert_eq!(starts2, grid.cell_starts());
    assert!(sorted2.iter().enumerate().all(|(k, &v)| k as u32 == v));
    let got = gf.download_many(&[(&gf.bufs.pos, 16 * gf.n), (&gf.bufs.id, 4 * gf.n)]);
    let mut want = f.pos.clone();
    permute(&mut want, grid.sorted());
    let mut want_id = f.id.clone();
    permute(&mut want_id, grid.sorted());
    assert_eq!(
        from_vec4::<D>(&vec_of::<[f32; 4]>(&got[0])),
        want,
        "reordered positions"
    );
    assert_eq!(vec_of::<u32>(&got[1]), want_id, "reordered ids");
    eprintln!(
        "  sort {D}D: {} particles, {} cells ({} scan levels): order and ranges equal CellGrid exactly",
        f.len(),
        grid.num_cells(),
        gf.scan_sizes.len()
    );
}

#[test]
fn sort_equals_cell_grid() {
    let Some(g) = for_test() else { return };
    sort_case(&g, &setup2(&[]), 30);
    sort_case(&g, &setup3(), 30);
    // A grid of several hundred thousand cells: three levels of the prefix sum.
    let fine = match prepare(
        &case_path("dam_break_3d.toml"),
        &["fluid.dx=0.006".to_string()],
    )
    .unwrap()
    {
        AnySetup::D3(s) => s,
        AnySetup::D2(_) => unreachable!(),
    };
    sort_case(&g, &fine, 0);
    // Over 4.2 million cells (more than 65535 workgroups of 64 in one dimension): the 2D dispatch grid.
    let huge = match prepare(
        &case_path("dam_break_2d.toml"),
        &[
            "fluid.dx=0.004".to_string(),
            "fluid.domain.min=[-5.0, -5.0]".to_string(),
            "fluid.domain.max=[6.0, 6.0]".to_string(),
        ],
    )
    .unwrap()
    {
        AnySetup::D2(s) => s,
        AnySetup::D3(_) => unreachable!(),
    };
    let cells: usize = CellGrid::with_reach(
        huge.domain.min,
        huge.domain.max,
        huge.params.kernel.support(),
        GRID_REACH,
    )
    .num_cells();
    assert!(cells > 65535 * 64, "{cells} cells");
    sort_case(&g, &huge, 0);
}

/// Density, EOS, walls, forces, kick/drift and the reduction, each from the CPU's own input.
fn stages_case<const D: usize>(g: &Gpu, label: &str, s: &Setup<D>) {
    eprintln!("{label}:");
    let mut c = advanced(s, 40);
    // Evaluate again at the current velocities (the step's last kick changed them after its
    // evaluation), so that every field below is the CPU's output for exactly this input.
    c.evaluate();
    if s.params.density == DensityMethod::Continuity {
        // the density rates at this state (dt = 0: rates only, densities unchanged)
        c.advance_density(0.0);
    }
    let (f, w) = (c.fluid.clone(), c.walls.clone());
    let gf = GpuFluid::upload(
        &g.device,
        &g.queue,
        s.params.clone(),
        f.clone(),
        w.clone(),
        &[],
        s.domain,
    )
    .unwrap();
    // The GPU's cell lists of the same positions equal the CPU grid of that evaluation (the sort
    // test shows it).
    let _ = gf.cell_lists(false);
    let continuity = s.params.density == DensityMethod::Continuity;
    let b = &gf.bufs;
    let (n, nw) = (gf.n, gf.nw);

    if !continuity {
        gf.write_state(&f, &w);
        gf.poison(&[&b.rho]);
        gf.run_pass(|g, p| g.stages.density.dispatch(p, g.n));
        let rho: Vec<f32> = vec_of(&gf.download_many(&[(&b.rho, 4 * n)])[0]);
        check("density", max_rel(&rho, &f.rho));
    }
    gf.write_state(&f, &w);
    gf.poison(&[&b.p]);
    gf.run_pass(|g, p| g.stages.eos.dispatch(p, g.n));
    let pr: Vec<f32> = vec_of(&gf.download_many(&[(&b.p, 4 * n)])[0]);
    let rho0_c02 = (s.params.rho0 * s.params.c0 * s.params.c0) as f64;
    check_pressure("EOS pressure", &pr, &f.p, rho0_c02);

    gf.write_state(&f, &w);
    if continuity && s.params.wall_pressure == WallPressure::Eos {
        // the wall density is an input there (kicked, not summed)
        gf.poison(&[&b.wp, &b.wdrho, &b.wvisc]);
    } else {
        gf.poison(&[&b.wrho, &b.wp, &b.wvisc]);
    }
    gf.run_pass(|g, p| g.stages.walls.dispatch(p, g.nw));
    let got = gf.download_many(&[
        (&b.wrho, 4 * nw),
        (&b.wp, 4 * nw),
        (&b.wdrho, 4 * nw),
        (&b.wvisc, 16 * nw),
    ]);
    check("wall density", max_rel(&vec_of::<f32>(&got[0]), &w.rho));
    check_pressure("wall pressure", &vec_of::<f32>(&got[1]), &w.p, rho0_c02);
    if continuity {
        check(
            "wall density rate",
            max_rel(&vec_of::<f32>(&got[2]), &w.drho),
        );
    }
    check(
        "wall viscous velocity",
        max_rel_v::<D>(&from_vec4(&vec_of::<[f32; 4]>(&got[3])), &w.vel_visc),
    );

    let corrected = s.params.pressure_gradient == crate::case::PressureGradient::Corrected;
    if corrected {
        gf.write_state(&f, &w);
        gf.poison(&[&b.corr]);
        gf.run_pass(|g, p| g.encode_correction(p));
        let got: Vec<[f32; 4]> = vec_of(&gf.download_many(&[(&b.corr, 32 * n)])[0]);
        check("correction matrices", max_rel_m::<D>(&got, &c.corr));
    }
    gf.write_state(&f, &w);
    gf.poison(&[&b.acc, &b.drho, &b.nbrs]);
    gf.run_pass(|g, p| {
        g.encode_correction(p);
        g.stages.forces.dispatch(p, g.n)
    });
    let got = gf.download_many(&[(&b.acc, 16 * n), (&b.drho, 4 * n), (&b.nbrs, 4 * n)]);
    check(
        "acceleration",
        max_rel_v::<D>(&from_vec4(&vec_of::<[f32; 4]>(&got[0])), &f.acc),
    );
    if continuity {
        check("density rate", max_rel(&vec_of::<f32>(&got[1]), &f.drho));
    }
    assert_eq!(vec_of::<u32>(&got[2]), f.neighbours, "neighbour counts");

    gf.write_state(&f, &w);
    let cpu_stats = c.stats();
    let gpu_stats = gf.read_maxima();
    check(
        "max |v|",
        ((gpu_stats.u_max - cpu_stats.u_max).abs() / cpu_stats.u_max) as f64,
    );
    check(
        "max |a|",
        ((gpu_stats.a_max - cpu_stats.a_max).abs() / cpu_stats.a_max) as f64,
    );

    let dt = stable_dt(
        s.params.h(),
        s.params.c0,
        s.params.nu,
        s.params.cfl,
        cpu_stats.u_max,
        cpu_stats.a_max,
    );
    gf.write_state(&f, &w);
    gf.write_step(dt, 0.0);
    gf.run_pass(|g, p| {
        g.encode_kick(p);
        g.stages.integrate.drift.dispatch(p, g.n);
    });
    c.kick(0.5 * dt);
    c.drift(dt);
    let got = gf.download_many(&[
        (&b.pos, 16 * n),
        (&b.vel, 16 * n),
        (&b.rho, 4 * n),
        (&b.wrho, 4 * nw),
    ]);
    check(
        "kick: velocity",
        max_rel_v::<D>(&from_vec4(&vec_of::<[f32; 4]>(&got[1])), &c.fluid.vel),
    );
    check(
        "drift: position",
        max_rel_v::<D>(&from_vec4(&vec_of::<[f32; 4]>(&got[0])), &c.fluid.pos),
    );
    // Displacement relative error (the position error relative to dt |v|, a stricter measure).
    let gp: Vec<Vect<D>> = from_vec4(&vec_of::<[f32; 4]>(&got[0]));
    let disp_err = gp
        .iter()
        .zip(&c.fluid.pos)
        .map(|(a, b)| (a - b).norm() as f64)
        .fold(0.0, f64::max)
        / (dt as f64 * cpu_stats.u_max as f64);
    eprintln!(
        "  {:<40} {disp_err:.3e} (of dt max|v|)",
        "drift: position error"
    );
    if continuity {
        check(
            "kick: density",
            max_rel(&vec_of::<f32>(&got[2]), &c.fluid.rho),
        );
        check(
            "kick: wall density",
            max_rel(&vec_of::<f32>(&got[3]), &c.walls.rho),
        );
    }

    if let Some(sh) = &gf.stages.shifting {
        // The shifted drift from the same state: the half kick, the largest speed, the shift (its
        // free-surface tests included), the drift with it.
        let mut c = advanced(s, 40);
        c.evaluate();
        if continuity {
            c.advance_density(0.0);
        }
        c.kick(0.5 * dt);
        let u_max = c.max_stats().u_max;
        c.compute_shift(dt, u_max);
        c.drift_shifted(dt);
        gf.write_state(&f, &w);
        gf.write_step(dt, 0.0);
        gf.poison(&[&b.shift]);
        let mut enc = gf.device.create_command_encoder(&Default::default());
        enc.clear_buffer(&b.maxima, 0, None);
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            gf.encode_kick(&mut pass);
            gf.stages.reduce.dispatch(&mut pass, n);
            sh.shift.dispatch(&mut pass, n);
            sh.drift.dispatch(&mut pass, n);
        }
        gf.queue.submit([enc.finish()]);
        let got = gf.download_many(&[(&b.shift, 16 * n), (&b.pos, 16 * n)]);
        let shift: Vec<Vect<D>> = from_vec4(&vec_of::<[f32; 4]>(&got[0]));
        let moved = c.shift.iter().filter(|d| d.norm() > 0.0).count();
        eprintln!("  shifted particles: {moved} of {n}");
        assert!(moved > 0, "the case shifts some particles");
        check("shift", max_rel_v::<D>(&shift, &c.shift));
        check(
            "shifted drift: position",
            max_rel_v::<D>(&from_vec4(&vec_of::<[f32; 4]>(&got[1])), &c.fluid.pos),
        );
    }
}

#[test]
fn stages_equal_cpu_2d_default() {
    let Some(g) = for_test() else { return };
    stages_case(
        &g,
        "2D summation-corrected, EOS walls, Wendland",
        &setup2(&[]),
    );
}

#[test]
fn stages_equal_cpu_2d_options() {
    let Some(g) = for_test() else { return };
    stages_case(
        &g,
        "2D summation, Adami walls, no-slip, cubic spline",
        &setup2(&[
            "fluid.numerics.density=\"summation\"",
            "fluid.numerics.wall_pressure=\"adami\"",
            "fluid.numerics.wall_velocity=\"no-slip\"",
            "fluid.kernel=\"cubic-spline\"",
        ]),
    );
    stages_case(
        &g,
        "2D continuity, EOS walls",
        &setup2(&["fluid.numerics.density=\"continuity\""]),
    );
    stages_case(
        &g,
        "2D corrected pressure gradient",
        &setup2(&["fluid.numerics.pressure_gradient=\"corrected\""]),
    );
    stages_case(
        &g,
        "2D low-dissipation Riemann solver",
        &setup2(&["fluid.numerics.riemann=\"low-dissipation\""]),
    );
    stages_case(
        &g,
        "2D delta-plus shifting",
        &setup2(&["fluid.numerics.shifting=\"delta-plus\""]),
    );
    stages_case(
        &g,
        "2D continuity, shifting, Riemann solver",
        &setup2(&[
            "fluid.numerics.density=\"continuity\"",
            "fluid.numerics.shifting=\"delta-plus\"",
            "fluid.numerics.riemann=\"low-dissipation\"",
        ]),
    );
    stages_case(
        &g,
        "2D continuity, Adami walls, no-slip",
        &setup2(&[
            "fluid.numerics.density=\"continuity\"",
            "fluid.numerics.wall_pressure=\"adami\"",
            "fluid.numerics.wall_velocity=\"no-slip\"",
        ]),
    );
}

#[test]
fn stages_equal_cpu_3d() {
    let Some(g) = for_test() else { return };
    stages_case(&g, "3D summation-corrected, EOS walls", &setup3());
    stages_case(
        &g,
        "3D corrected pressure gradient",
        &setup3_with(&["fluid.numerics.pressure_gradient=\"corrected\""]),
    );
    stages_case(
        &g,
        "3D low-dissipation Riemann solver, corrected gradient",
        &setup3_with(&[
            "fluid.numerics.riemann=\"low-dissipation\"",
            "fluid.numerics.pressure_gradient=\"corrected\"",
        ]),
    );
    stages_case(
        &g,
        "3D delta-plus shifting",
        &setup3_with(&["fluid.numerics.shifting=\"delta-plus\""]),
    );
}

/// A whole evaluation (sort, reorder, density, EOS, forces) with no walls at all (stub wall
/// buffers), on a disordered cloud with random velocities and densities, both density methods: the
/// GPU's state after construction equals the CPU's.
#[test]
fn evaluation_without_walls_equals_cpu() {
    let Some(g) = for_test() else { return };
    let s = setup2(&[]);
    for method in [DensityMethod::SummationCorrected, DensityMethod::Continuity] {
        let mut p = s.params.clone();
        p.density = method;
        let bx = Aabb::new(Vect::<2>::new(0.0, 0.0), Vect::<2>::new(0.2, 0.2));
        let mut rnd = crate::physics::params::testing::uniform(99);
        let pts: Vec<Vect<2>> = sph_core::lattice::fill_box(&bx, p.dx)
            .into_iter()
            .map(|x| x + Vect::<2>::new(rnd(), rnd()) * (0.3 * p.dx))
            .collect();
        let mut state = FluidState::at_rest(pts, p.rho0);
        for i in 0..state.len() {
            state.vel[i] = Vect::<2>::new(rnd(), rnd());
            state.rho[i] = p.rho0 * (1.0 + 0.01 * rnd());
        }
        let walls = WallState::fixed(Vec::new(), p.rho0);
        let mut c = CpuFluid::from_state(p.clone(), state.clone(), walls.clone(), bx.grown(0.05));
        if method == DensityMethod::Continuity {
            // the CPU's density rates at this state (dt = 0: rates only)
            c.advance_density(0.0);
        }
        let mut gf =
            GpuFluid::from_state(&g.device, &g.queue, p, state, walls, bx.grown(0.05)).unwrap();
        let (fc, _) = c.state();
        let (fg, _) = gf.state();
        assert_eq!(fg.id, fc.id, "{method:?}: order");
        eprintln!("no walls, {method:?}:");
        check("density", max_rel(&fg.rho, &fc.rho));
        let rho0_c02 = (s.params.rho0 * s.params.c0 * s.params.c0) as f64;
        check_pressure("pressure", &fg.p, &fc.p, rho0_c02);
        check("acceleration", max_rel_v(&fg.acc, &fc.acc));
        check("density rate", max_rel(&fg.drho, &fc.drho));
    }
}

/// The coarse rubber gate's fluid side (fluid and walls of `cases/rubber_gate_2d.toml`).
fn gate_setup(extra: &[&str]) -> Setup<2> {
    let mut o = vec!["fluid.dx=0.0025".to_string()];
    o.extend(extra.iter().map(|s| s.to_string()));
    match crate::setup::prepare_ignoring(
        &case_path("rubber_gate_2d.toml"),
        &o,
        crate::setup::OTHER_SECTIONS,
    )
    .expect("case")
    {
        AnySetup::D2(s) => s,
        AnySetup::D3(_) => unreachable!(),
    }
}

/// The gate (x in [0.1, 0.105], y in [0, 0.085]) as structure particles at spacing `dx_s`, swinging
/// open about its clamp as a rigid body with angle `theta(t) = alpha t^2 / 2` (a prescribed motion
/// that pushes on the water from the first step), state at time `t`.
fn swinging_gate(dx_s: Real, t: Real) -> crate::state::StructureMotion<2> {
    let bx = Aabb::new(Vect::<2>::new(0.1, 0.0), Vect::<2>::new(0.105, 0.085));
    let pivot = Vect::<2>::new(0.1025, 0.085);
    let alpha: Real = 40.0; // rad/s^2
    let (th, om) = (0.5 * alpha * t * t, alpha * t);
    let (s, c) = th.sin_cos();
    let mut m = crate::state::StructureMotion::default();
    for x in sph_core::lattice::fill_box(&bx, dx_s) {
        let r0 = x - pivot;
        // rotated by -theta (the free end moves downstream, +x)
        let r = Vect::<2>::new(c * r0[0] + s * r0[1], -s * r0[0] + c * r0[1]);
        let perp = Vect::<2>::new(r[1], -r[0]); // d r / d theta
        m.pos.push(pivot + r);
        m.vel.push(perp * om);
        m.acc.push(perp * alpha - r * (om * om));
    }
    m
}

/// Coupled stepping of the CPU and GPU backends side by side: the structure's motion given per
/// window, `steps_per_window` equal steps each; returns the largest relative differences of the
/// structure forces (of their largest magnitude) and of the fluid positions (of dx) at each window's
/// end.
fn coupled_twin(
    g: &Gpu,
    s: &Setup<2>,
    dx_s: Real,
    windows: usize,
    steps_per_window: usize,
) -> (f64, f64) {
    coupled_twin_with(g, s, dx_s, windows, steps_per_window, |t| {
        swinging_gate(dx_s, t)
    })
}

/// [`coupled_twin`] for any dimension and prescribed `motion(t)`.
fn coupled_twin_with<const D: usize>(
    g: &Gpu,
    s: &Setup<D>,
    dx_s: Real,
    windows: usize,
    steps_per_window: usize,
    motion: impl Fn(Real) -> crate::state::StructureMotion<D>,
) -> (f64, f64) {
    use crate::backend::MovingWalls;
    let p = &s.params;
    let m0 = motion(0.0);
    let scale = vec![(dx_s / p.dx).powi(D as i32); m0.len()];
    let scale = if dx_s == p.dx { Vec::new() } else { scale };
    let mut c = CpuFluid::with_structure(
        p.clone(),
        s.fluid.clone(),
        s.walls.clone(),
        &m0,
        &scale,
        s.domain,
    );
    let mut gf = GpuFluid::with_structure(
        &g.device,
        &g.queue,
        p.clone(),
        s.fluid.clone(),
        s.walls.clone(),
        &m0,
        &scale,
        s.domain,
    )
    .unwrap();
    let (mut fc, mut fg) = (Vec::new(), Vec::new());
    MovingWalls::structure_forces(&mut c, &mut fc);
    MovingWalls::structure_forces(&mut gf, &mut fg);
    let (mut f_err, mut x_err) = (max_rel_v(&fg, &fc), 0.0f64);
    let dt_w: Real = 5.0e-5;
    let dt = dt_w / steps_per_window as Real;
    for n in 0..windows {
        let base = motion(n as Real * dt_w);
        c.begin_structure_window(&base);
        gf.begin_structure_window(&base);
        for k in 0..steps_per_window {
            let tau = (k + 1) as Real * dt;
            c.step_coupled(dt, tau);
            gf.step_coupled(dt, tau);
        }
        MovingWalls::structure_forces(&mut c, &mut fc);
        MovingWalls::structure_forces(&mut gf, &mut fg);
        f_err = f_err.max(max_rel_v(&fg, &fc));
        let (a, _) = c.state();
        let xa: Vec<(u32, Vect<D>)> = a.id.iter().copied().zip(a.pos.iter().copied()).collect();
        let (b, _) = gf.state();
        let mut xb: Vec<(u32, Vect<D>)> = b.id.iter().copied().zip(b.pos.iter().copied()).collect();
        let mut xa = xa;
        xa.sort_by_key(|e| e.0);
        xb.sort_by_key(|e| e.0);
        let e = xa
            .iter()
            .zip(&xb)
            .map(|(u, v)| (u.1 - v.1).norm() as f64)
            .fold(0.0, f64::max);
        x_err = x_err.max(e / p.dx as f64);
    }
    let total: Vect<D> = fc.iter().sum();
    eprintln!(
        "    {} structure particles, load on the structure after {windows} windows {:?}",
        fc.len(),
        total.as_slice()
    );
    (f_err, x_err)
}

/// The GPU's structure particles against the CPU's (issue 13): a gate swinging into the coarse
/// gate's water column, for the default numerics (EOS fixed walls and Adami structure, so the wall
/// sums follow the structure), the `paper` structure pressure, a structure twice as fine as the
/// fluid (mass scale 1/4), a `fluid.structure_region`, the continuity density (the structure moved
/// after the density's advance on both backends) with either structure pressure, and a window of 3
/// steps: the forces on the structure (of their largest
/// magnitude) and the fluid positions (of dx) agree to `TOL` after one window and after 40 (the
/// load grows from 0 to ~14 N/m; measured on lavapipe: 0 to 4e-7).
#[test]
fn structure_stages_equal_cpu() {
    let Some(g) = for_test() else { return };
    for (label, extra, dx_s, steps) in [
        ("EOS walls, Adami structure", &[][..], 0.0025, 1),
        (
            "EOS walls, paper structure",
            &["fluid.numerics.structure_pressure=\"paper\""][..],
            0.0025,
            1,
        ),
        ("structure at dx/2 (mass scale 1/4)", &[][..], 0.00125, 1),
        (
            "fluid.structure_region around the gate",
            &["fluid.structure_region={min=[0.05,-0.005],max=[0.2,0.11]}"][..],
            0.0025,
            1,
        ),
        (
            "continuity, paper structure",
            &[
                "fluid.numerics.density=\"continuity\"",
                "fluid.numerics.structure_pressure=\"paper\"",
            ][..],
            0.0025,
            2,
        ),
        (
            "continuity, Adami walls and structure",
            &[
                "fluid.numerics.density=\"continuity\"",
                "fluid.numerics.wall_pressure=\"adami\"",
            ][..],
            0.0025,
            1,
        ),
        (
            "corrected pressure gradient",
            &["fluid.numerics.pressure_gradient=\"corrected\""][..],
            0.0025,
            1,
        ),
        (
            "low-dissipation Riemann solver",
            &["fluid.numerics.riemann=\"low-dissipation\""][..],
            0.0025,
            1,
        ),
        (
            "continuity, delta-plus shifting, Riemann solver, 2 steps a window",
            &[
                "fluid.numerics.density=\"continuity\"",
                "fluid.numerics.shifting=\"delta-plus\"",
                "fluid.numerics.riemann=\"low-dissipation\"",
            ][..],
            0.0025,
            2,
        ),
        (
            "Adami walls, no-slip, 3 steps a window",
            &[
                "fluid.numerics.wall_pressure=\"adami\"",
                "fluid.numerics.wall_velocity=\"no-slip\"",
            ][..],
            0.0025,
            3,
        ),
    ] {
        eprintln!("{label}:");
        let s = gate_setup(extra);
        let (f1, x1) = coupled_twin(&g, &s, dx_s, 1, steps);
        check("one window: structure forces", f1);
        check("one window: fluid positions (of dx)", x1);
        let (f, x) = coupled_twin(&g, &s, dx_s, 40, steps);
        check("40 windows: structure forces", f);
        check("40 windows: fluid positions (of dx)", x);
    }
}

/// An implicit scheme's window snapshot on the GPU is exact: stepping a window, restoring the
/// snapshot taken at its start and stepping it again gives bit-identical forces and particles (as the
/// CPU's clone does).
#[test]
fn window_snapshot_restores_exactly() {
    use crate::backend::{CoupledFluid, MovingWalls};
    let Some(g) = for_test() else { return };
    let s = gate_setup(&[]);
    let p = &s.params;
    let m0 = swinging_gate(p.dx, 0.0);
    let mut gf = GpuFluid::with_structure(
        &g.device,
        &g.queue,
        p.clone(),
        s.fluid.clone(),
        s.walls.clone(),
        &m0,
        &[],
        s.domain,
    )
    .unwrap();
    let dt_w: Real = 5.0e-5;
    // a few windows first, with a reorder (every 20 evaluations) inside the repeated one
    let run_window = |gf: &mut GpuFluid<2>, n: usize| {
        gf.begin_structure_window(&swinging_gate(p.dx, n as Real * dt_w));
        for k in 0..4 {
            gf.step_coupled(dt_w / 4.0, (k + 1) as Real * dt_w / 4.0);
        }
        let mut f = Vec::new();
        gf.structure_forces(&mut f);
        f
    };
    for n in 0..4 {
        run_window(&mut gf, n);
    }
    let snap = gf.save_snapshot();
    let f1 = run_window(&mut gf, 4);
    let x1 = gf.state().0.pos.clone();
    gf.restore_snapshot(&snap);
    let f2 = run_window(&mut gf, 4);
    let x2 = gf.state().0.pos.clone();
    assert_eq!(f1, f2, "structure forces after the repeated window");
    assert_eq!(x1, x2, "fluid positions after the repeated window");
}

/// The same in 3D: a plate across the coarse 3D dam break's tank (dx 0.02 m) pushed into the water
/// column at 0.5 m/s, accelerating at 20 m/s^2, over 40 windows: structure forces and fluid
/// positions equal the CPU's to `TOL`.
#[test]
fn structure_stages_equal_cpu_3d() {
    let Some(g) = for_test() else { return };
    let s = setup3();
    let dx = s.params.dx;
    let plate = Aabb::new(
        Vect::<3>::new(0.146 + 0.5 * dx, 0.0, 0.0),
        Vect::<3>::new(0.146 + 2.5 * dx, 0.146, 0.2),
    );
    let x0 = sph_core::lattice::fill_box(&plate, dx);
    let (v0, a0): (Real, Real) = (-0.5, -20.0);
    let motion = |t: Real| {
        let n = x0.len();
        let shift = Vect::<3>::new(v0 * t + 0.5 * a0 * t * t, 0.0, 0.0);
        crate::state::StructureMotion {
            pos: x0.iter().map(|x| x + shift).collect(),
            vel: vec![Vect::<3>::new(v0 + a0 * t, 0.0, 0.0); n],
            acc: vec![Vect::<3>::new(a0, 0.0, 0.0); n],
        }
    };
    eprintln!("3D plate pushed into the dam-break column:");
    let (f, x) = coupled_twin_with(&g, &s, dx, 40, 1, motion);
    check("40 windows: structure forces", f);
    check("40 windows: fluid positions (of dx)", x);
}

//! The CPU fluid on ranks (`fluid_solver::ranks`), the ranks as threads: the 2D dam break at
//! dx = 4 mm to 0.1 s on 1, 2 and 3 ranks, the cuts recomputed every 50 steps.
//! * The runs on 2 and 3 ranks give the bits of the run on one rank: every particle's position,
//!   velocity, density and pressure (matched by id), and the probes (the surge front; the water's
//!   vertical force on the floor under the column), sampled every 50 steps.
//! * Mass is exact: every particle is on exactly one rank at every sample.
//! * Probes sampled from only the particles they read (`fluid_solver::probes::Footprint`, what rank 0 gathers for them)
//!   have the bits of probes sampled from every particle: fronts, pressures, elevations and wall
//!   forces (with the corrected gradient too, whose reach is two supports), from far fewer particles.
//! * The run on one rank and the plain CPU backend, which orders the particles within a cell
//!   differently (so sums are taken in another order), agree to round-off, which the flow amplifies:
//!   the front within 0.1 dx at every sample and the floor force's RMS difference within twice the
//!   plain backend's own spread under a change of particle order alone.

use std::path::Path;

use fluid_solver::backend::FluidBackend;
use fluid_solver::case::ProbeSpec;
use fluid_solver::cpu::CpuFluid;
use fluid_solver::physics::timestep::stable_dt;
use fluid_solver::probes::Probe;
use fluid_solver::ranks::fluid::RankFluid;
use fluid_solver::ranks::threads::ThreadComm;
use fluid_solver::setup::{prepare, AnySetup, Setup};
use fluid_solver::state::FluidState;

const SAMPLE_EVERY: usize = 50;

fn setup(extra: &[&str]) -> Setup<2> {
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases/dam_break_2d.toml");
    let mut set = vec!["fluid.dx=0.004".to_string()];
    set.extend(extra.iter().map(|s| s.to_string()));
    let AnySetup::D2(s) = prepare(&case, &set).unwrap() else {
        unreachable!()
    };
    s
}

/// The surge front and the vertical force on the floor under the column.
fn probes() -> Vec<Probe<2>> {
    let front: ProbeSpec = toml::from_str("name = 'front'\nkind = 'front'").unwrap();
    let floor: ProbeSpec = toml::from_str(
        "name = 'floor'\nkind = 'wall-force'\naxis = 'y'\nregion = { min = [-0.1, -0.1], max = [0.15, 0.0] }",
    )
    .unwrap();
    [front, floor]
        .iter()
        .map(|p| Probe::from_spec(p, &[], 0))
        .collect()
}

/// Every kind of probe: the front, pressures (in the column, at the front's path, in the air),
/// elevations (through the column and beyond it), and wall forces on the floor under the column and
/// on the left wall.
fn every_kind() -> Vec<Probe<2>> {
    [
        "name = 'front'\nkind = 'front'",
        "name = 'p1'\nkind = 'pressure'\npoint = [0.05, 0.05]",
        "name = 'p2'\nkind = 'pressure'\npoint = [0.4, 0.01]",
        "name = 'p3'\nkind = 'pressure'\npoint = [0.3, 0.5]",
        "name = 'h1'\nkind = 'elevation'\npoint = [0.06, 0.0]",
        "name = 'h2'\nkind = 'elevation'\npoint = [0.25, 0.0]",
        "name = 'floor'\nkind = 'wall-force'\naxis = 'y'\nregion = { min = [-0.1, -0.1], max = [0.15, 0.0] }",
        "name = 'left'\nkind = 'wall-force'\naxis = 'x'\nregion = { min = [-0.1, 0.0], max = [0.0, 0.3] }",
    ]
    .iter()
    .map(|t| Probe::from_spec(&toml::from_str(t).unwrap(), &[], 0))
    .collect()
}

/// One run on `ranks` thread ranks: the probes at each sample and the final particles (by id). At
/// each sample, [`every_kind`] sampled from what the probes read must equal them sampled from every
/// particle, to the bit.
fn on_ranks(s: &Setup<2>, ranks: usize, end: f64) -> (Vec<Vec<f64>>, FluidState<2>) {
    let handles: Vec<_> = ThreadComm::group(ranks)
        .into_iter()
        .map(|comm| {
            let (p, fluid, walls, domain) =
                (s.params.clone(), s.fluid.clone(), s.walls.clone(), s.domain);
            std::thread::spawn(move || {
                let n_walls = walls.len();
                let mut f = RankFluid::new(comm, p.clone(), fluid, walls, domain, 50).unwrap();
                if ranks > 1 {
                    // each rank holds the walls near its part only
                    assert!(
                        f.local_walls() < n_walls,
                        "{} of {n_walls} walls",
                        f.local_walls()
                    );
                    assert!(
                        f.local_count() < f.total(),
                        "{} of {} particles",
                        f.local_count(),
                        f.total()
                    );
                }
                let probes = probes();
                let kinds = every_kind();
                let mut samples = Vec::new();
                let (mut t, mut step) = (0.0f64, 0usize);
                let mut last = None;
                loop {
                    if step % SAMPLE_EVERY == 0 || t >= end {
                        if let Some((fs, ws)) = f.gather(0).unwrap() {
                            assert_eq!(fs.len(), f.total(), "particles on the ranks");
                            assert!(
                                fs.id.iter().enumerate().all(|(k, &id)| id as usize == k),
                                "each particle on exactly one rank"
                            );
                            samples.push(Probe::sample_all(&probes, &fs, &ws, &p, &domain, t));
                            let all = Probe::sample_all(&kinds, &fs, &ws, &p, &domain, t);
                            let (read, rw) = f.gather_for_probes(&kinds, t, 0).unwrap().unwrap();
                            let few = Probe::sample_all(&kinds, &read, &rw, &p, &domain, t);
                            let bits =
                                |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                            assert_eq!(bits(&few), bits(&all), "t = {t}: {few:?} against {all:?}");
                            assert!(
                                read.len() < fs.len() / 2,
                                "the probes read {} of {} particles",
                                read.len(),
                                fs.len()
                            );
                            last = Some(fs);
                        } else {
                            f.gather_for_probes(&kinds, t, 0).unwrap();
                        }
                    }
                    if t >= end {
                        break;
                    }
                    let st = f.stats();
                    let dt = stable_dt(p.h(), p.c0, p.nu, p.cfl, st.u_max, st.a_max);
                    f.step(dt).unwrap();
                    t += dt as f64;
                    step += 1;
                }
                last.map(|l| (samples, l))
            })
        })
        .collect();
    let mut out = None;
    for h in handles {
        if let Some(r) = h.join().unwrap() {
            out = Some(r);
        }
    }
    out.expect("rank 0 returns the samples")
}

/// The plain CPU backend's probes at the same sample steps.
fn plain(s: &Setup<2>, reorder_every: u32, end: f64) -> Vec<Vec<f64>> {
    let p = &fluid_solver::physics::params::FluidParams {
        reorder_every,
        ..s.params.clone()
    };
    let mut f = CpuFluid::new(p.clone(), s.fluid.clone(), s.walls.clone(), s.domain);
    let probes = probes();
    let mut samples = Vec::new();
    let (mut t, mut step) = (0.0f64, 0usize);
    loop {
        if step % SAMPLE_EVERY == 0 || t >= end {
            let (fs, ws) = f.state();
            samples.push(Probe::sample_all(&probes, fs, ws, p, &s.domain, t));
        }
        if t >= end {
            break;
        }
        let st = f.stats();
        let dt = stable_dt(p.h(), p.c0, p.nu, p.cfl, st.u_max, st.a_max);
        f.step(dt);
        t += dt as f64;
        step += 1;
    }
    samples
}

#[test]
fn dam_break_is_the_same_on_1_2_and_3_ranks() {
    let s = setup(&[]);
    let one = same_on_ranks(&s, &[2, 3], 0.1);
    plain_agrees(&s, &one, 0.1);
}

/// The options whose sums reach furthest (`fluid_solver::ranks::fluid::halo_supports`): the corrected pressure gradient, the
/// Adami wall pressure and the low-dissipation Riemann solver, 1 and 3 ranks to 0.03 s.
#[test]
fn dam_break_with_the_deepest_sums_is_the_same_on_1_and_3_ranks() {
    let s = setup(&[
        "fluid.numerics.pressure_gradient=\"corrected\"",
        "fluid.numerics.wall_pressure=\"adami\"",
        "fluid.numerics.riemann=\"low-dissipation\"",
    ]);
    same_on_ranks(&s, &[3], 0.03);
}

/// The run on one rank, after checking that the runs on `ranks` give its bits.
fn same_on_ranks(s: &Setup<2>, ranks: &[usize], end: f64) -> Vec<Vec<f64>> {
    let (one, end1) = on_ranks(s, 1, end);
    for &ranks in ranks {
        let (probes, end) = on_ranks(s, ranks, end);
        assert_eq!(probes.len(), one.len());
        for (k, (a, b)) in one.iter().zip(&probes).enumerate() {
            for (x, y) in a.iter().zip(b) {
                assert_eq!(
                    x.to_bits(),
                    y.to_bits(),
                    "{ranks} ranks, sample {k}: {a:?} vs {b:?}"
                );
            }
        }
        for i in 0..end.len() {
            assert_eq!(
                end1.pos[i], end.pos[i],
                "{ranks} ranks: particle {i}'s position"
            );
            assert_eq!(
                end1.vel[i], end.vel[i],
                "{ranks} ranks: particle {i}'s velocity"
            );
            assert_eq!(
                end1.rho[i], end.rho[i],
                "{ranks} ranks: particle {i}'s density"
            );
            assert_eq!(
                end1.p[i], end.p[i],
                "{ranks} ranks: particle {i}'s pressure"
            );
        }
    }
    one
}

/// The run on one rank (`one`, its samples) against the plain backend.
fn plain_agrees(s: &Setup<2>, one: &[Vec<f64>], end: f64) {
    // Against the plain backend, whose sums run in another order: f32 round-off grows in the flow,
    // so the bound is the plain backend's own spread under a change of order alone (reordering every 7
    // steps instead of 20; measured: front 0.08 mm apart, floor force 1.1% RMS).
    let classic = plain(s, s.params.reorder_every, end);
    let reordered = plain(s, 7, end);
    assert_eq!(classic.len(), one.len());
    let rms = |a: &[Vec<f64>], b: &[Vec<f64>]| {
        let (mut d, mut n) = (0.0, 0.0);
        for (x, y) in a.iter().zip(b).skip(1) {
            d += (x[1] - y[1]).powi(2);
            n += y[1].powi(2);
        }
        (d / n).sqrt()
    };
    let front = |a: &[Vec<f64>], b: &[Vec<f64>]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x[0] - y[0]).abs())
            .fold(0.0, f64::max)
    };
    let (f_one, f_order) = (front(one, &classic), front(&reordered, &classic));
    let (r_one, r_order) = (rms(one, &classic), rms(&reordered, &classic));
    eprintln!(
        "one rank against the plain backend: front within {f_one:.2e} m, floor force {r_one:.2e} RMS; \
         the plain backend reordered: {f_order:.2e} m, {r_order:.2e} (front {:.4} -> {:.4} m)",
        one[0][0],
        one.last().unwrap()[0]
    );
    let dx = s.params.dx as f64;
    assert!(f_one < 0.1 * dx, "front {f_one:.3e} m apart (dx = {dx} m)");
    assert!(
        r_one < 2.0 * r_order,
        "floor force {r_one:.3e} RMS against {r_order:.3e}"
    );
}

/// Moving walls on ranks (the flap wave maker, `cases/flap_2d.toml`, its walls turning about the foot):
/// the fluid's force on every flap particle after each of 15 steps is the same on 1 and 3 ranks, and
/// the same as the plain backend's, to the bit, the cuts recomputed every 5 steps. The plain backend's
/// first cell sort puts its particles in (cell, id) order, the ranks' order, and its later sorts are
/// stable: the two orders part only once particles have changed cells twice (measured: still the same
/// bits after 30 steps here; on the dam break to 0.1 s they part, see above). The flap particles
/// carry mass scales other than 1 (a structure at its own spacing, as in a coupled run), and the
/// ranks repeat steps 9 and 10 from a snapshot after first stepping them with the flap elsewhere (an
/// implicit scheme's repeated window; the cuts, recomputed every 5 steps here, change inside it): the
/// repetition must give the bits of the plain run. After every step the case's probes (the load on
/// the flap group, a pressure point moving with it) from what they read equal them from every
/// particle, to the bit.
#[test]
fn moving_walls_give_the_plain_backends_forces_on_1_and_3_ranks() {
    use fluid_solver::backend::MovingWalls;
    use fluid_solver::moving;
    let case = Path::new(env!("CARGO_MANIFEST_DIR")).join("../cases/flap_2d.toml");
    let AnySetup::D2(s) = prepare(&case, &[]).unwrap() else {
        unreachable!()
    };
    let p = moving::standalone_params(&s);
    let steps = 15;
    let dt = 5e-5f32;
    let n_flap = moving::count(&s.moving);
    let scale: Vec<f32> = (0..n_flap).map(|k| 0.6 + 0.1 * (k % 5) as f32).collect();
    let mut plain = CpuFluid::with_structure(
        p.clone(),
        s.fluid.clone(),
        s.walls.clone(),
        &moving::state_at(&s.moving, 0.0),
        &scale,
        s.domain,
    );
    let mut expected = Vec::new();
    for k in 1..=steps {
        plain.begin_structure_window(&moving::state_at(&s.moving, k as f64 * dt as f64));
        plain.step_coupled(dt, 0.0);
        let mut f = Vec::new();
        plain.structure_forces(&mut f);
        expected.push(f);
    }
    assert!(
        expected[steps - 1].iter().any(|f| f.norm() > 0.0),
        "no load on the flap"
    );
    for ranks in [1, 3] {
        let handles: Vec<_> = ThreadComm::group(ranks)
            .into_iter()
            .map(|comm| {
                let (p, fluid, walls, domain, scale) = (
                    p.clone(),
                    s.fluid.clone(),
                    s.walls.clone(),
                    s.domain,
                    scale.clone(),
                );
                let probes = Probe::of_case(&s);
                let motion: Vec<_> = (0..=steps)
                    .map(|k| moving::state_at(&s.moving, k as f64 * dt as f64))
                    .collect();
                // the flap 10 steps ahead: the iteration the snapshot undoes
                let elsewhere: Vec<_> = (0..=steps)
                    .map(|k| moving::state_at(&s.moving, (k + 10) as f64 * dt as f64))
                    .collect();
                std::thread::spawn(move || {
                    let all = FluidState::at_rest(fluid, p.rho0);
                    let mut f = RankFluid::with_structure(
                        comm,
                        p.clone(),
                        all,
                        walls,
                        (&motion[0], &scale),
                        domain,
                        5,
                    )
                    .unwrap();
                    let mut out = Vec::new();
                    for (k, m) in motion.iter().enumerate().skip(1) {
                        if k == 9 {
                            f.save_snapshot();
                            for e in &elsewhere[9..11] {
                                f.begin_structure_window(e);
                                f.step_coupled(dt, 0.0).unwrap();
                            }
                            assert!(f.restore_snapshot());
                        }
                        f.begin_structure_window(m);
                        f.step_coupled(dt, 0.0).unwrap();
                        out.push(f.structure_forces(0).unwrap());
                        let t = k as f64 * dt as f64;
                        let all = f.gather(0).unwrap();
                        let read = f.gather_for_probes(&probes, t, 0).unwrap();
                        if let (Some((fs, ws)), Some((rf, rw))) = (all, read) {
                            let bits =
                                |v: Vec<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                            assert_eq!(
                                bits(Probe::sample_all(&probes, &rf, &rw, &p, &domain, t)),
                                bits(Probe::sample_all(&probes, &fs, &ws, &p, &domain, t)),
                                "step {k}: the probes from what they read"
                            );
                            assert!(rf.len() < fs.len());
                        }
                    }
                    out
                })
            })
            .collect();
        let got: Vec<_> = handles.into_iter().map(|h| h.join().unwrap()).collect();
        for (k, (f, e)) in got[0].iter().zip(&expected).enumerate() {
            let f = f.as_ref().expect("rank 0 gathers");
            assert_eq!(f.len(), e.len());
            let differ = f.iter().zip(e).filter(|(a, b)| a != b).count();
            assert_eq!(
                differ,
                0,
                "{ranks} ranks, step {}: {differ} forces differ",
                k + 1
            );
        }
    }
}

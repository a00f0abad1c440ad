//! Points the finite-element solid exchanges with the fluid: each sits at a fixed reference position in
//! one element and moves with the displacement field (shape-function interpolation of position,
//! velocity and acceleration); a force on a point goes to the element's nodes with the same shape
//! functions, `f_a = N_a(xi_p) f_p`, so the total force and the virtual work `f_p . du_p` are those of
//! the points (partition of unity; `du_p = sum_a N_a du_a`).

use nalgebra::Vector3;

use crate::mesh::Mesh;
use crate::solver::FemSolid;

/// Points located in the mesh.
#[derive(Clone, Debug)]
pub struct PointSet {
    /// Reference positions.
    pub x0: Vec<Vector3<f64>>,
    /// Element of each point.
    pub elems: Vec<usize>,
    /// Shape function values of each point in its element.
    pub shapes: Vec<Vec<f64>>,
}

impl PointSet {
    /// Locates `x0` in `mesh`; `Err(k)` names the first point outside the body.
    pub fn locate(mesh: &Mesh, x0: Vec<Vector3<f64>>) -> Result<Self, usize> {
        let mut elems = Vec::with_capacity(x0.len());
        let mut shapes = Vec::with_capacity(x0.len());
        for (k, x) in x0.iter().enumerate() {
            let (e, xi) = mesh.locate(x).ok_or(k)?;
            elems.push(e);
            shapes.push(mesh.re.shape(&xi));
        }
        Ok(Self { x0, elems, shapes })
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.x0.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.x0.is_empty()
    }

    /// Displacement of point `k`.
    pub fn displacement(&self, solid: &FemSolid, k: usize) -> Vector3<f64> {
        solid.interpolate(&solid.state().u, self.elems[k], &self.shapes[k])
    }

    /// Velocity of point `k`.
    pub fn velocity(&self, solid: &FemSolid, k: usize) -> Vector3<f64> {
        solid.interpolate(&solid.state().v, self.elems[k], &self.shapes[k])
    }

    /// The interface array: position, velocity, acceleration (xyz each, f32) per point.
    pub fn pack_state(&self, solid: &FemSolid, out: &mut Vec<f32>) {
        out.clear();
        let s = solid.state();
        for k in 0..self.len() {
            let (e, n) = (self.elems[k], &self.shapes[k]);
            let x = self.x0[k] + solid.interpolate(&s.u, e, n);
            let v = solid.interpolate(&s.v, e, n);
            let a = solid.interpolate(&s.a, e, n);
            for w in [x, v, a] {
                out.extend(w.iter().map(|c| *c as f32));
            }
        }
    }

    /// Sets the solid's nodal point forces from forces on the points (xyz per point, N).
    pub fn spread(&self, solid: &mut FemSolid, forces: &[f32]) {
        let dim = solid.mesh().dim;
        let nodes: Vec<Vec<u32>> = self
            .elems
            .iter()
            .map(|&e| solid.mesh().elements[e].nodes.clone())
            .collect();
        let fp = solid.point_forces_mut();
        fp.iter_mut().for_each(|x| *x = 0.0);
        for k in 0..self.len() {
            for (a, s) in self.shapes[k].iter().enumerate() {
                let n = nodes[k][a] as usize;
                for d in 0..dim {
                    fp[n * dim + d] += s * forces[3 * k + d] as f64;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::case::FemLaw;
    use crate::constitutive::Law;
    use crate::solver::{FemParams, FemSolid};

    /// Spreading point forces conserves the total force and the virtual work: for any nodal
    /// displacement field `du`, `sum_a f_a . du_a = sum_p f_p . du(x_p)` (to f32 input precision).
    #[test]
    fn spread_conserves_force_and_work() {
        let mesh = Mesh::build(
            2,
            2,
            0.01,
            &[(Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.05, 0.02, 0.0))],
            &[(Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.0, 0.02, 0.0))],
        );
        let pts: Vec<Vector3<f64>> = (0..40)
            .map(|k| Vector3::new(0.001 + 0.0012 * k as f64, 0.0005 + 0.00047 * k as f64, 0.0))
            .collect();
        let set = PointSet::locate(&mesh, pts).unwrap();
        let params = FemParams {
            law: Law {
                kind: FemLaw::Corotated,
                lambda: 1e6,
                mu: 1e6,
            },
            density: 1000.0,
            gravity: Vector3::zeros(),
            damping: 0.0,
            beta: 0.25,
            gamma: 0.5,
            newton_tolerance: 1e-10,
            max_newton_iterations: 10,
        };
        let nn = mesh.nodes.len();
        let mut solid = FemSolid::new(mesh, params, vec![0.0; 2 * nn]).unwrap();
        let forces: Vec<f32> = (0..40 * 3)
            .map(|k| {
                if k % 3 == 2 {
                    0.0
                } else {
                    ((k * 7919) % 13) as f32 - 6.0
                }
            })
            .collect();
        set.spread(&mut solid, &forces);
        let fp = solid.point_forces_mut().to_vec();
        for d in 0..2 {
            let nodal: f64 = fp.iter().skip(d).step_by(2).sum();
            let points: f64 = forces.iter().skip(d).step_by(3).map(|x| *x as f64).sum();
            assert!((nodal - points).abs() < 1e-9 * points.abs().max(1.0));
        }
        // a field du = (sin(37 X), cos(23 Y)) at the nodes
        let du: Vec<f64> = solid
            .mesh()
            .nodes
            .iter()
            .flat_map(|x| [(37.0 * x[0]).sin(), (23.0 * x[1]).cos()])
            .collect();
        let work_nodes: f64 = fp.iter().zip(&du).map(|(f, u)| f * u).sum();
        let work_points: f64 = (0..set.len())
            .map(|k| {
                let u = solid.interpolate(&du, set.elems[k], &set.shapes[k]);
                forces[3 * k] as f64 * u[0] + forces[3 * k + 1] as f64 * u[1]
            })
            .sum();
        assert!((work_nodes - work_points).abs() < 1e-9 * work_points.abs().max(1.0));
    }
}

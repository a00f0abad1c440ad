//! The mesh as a VTU: the deformed nodes with displacement, velocity and the clamped flag, and the
//! linear sub-cells of every element (quads in 2D, hexahedra in 3D: a quadratic element is split into
//! `2^dim` of them over its nodes) with the Cauchy stress and von Mises stress at each sub-cell's centre.

use std::path::Path;

use solid_core::von_mises;
use spillway_infra::io::vtu::{write_vtu_mesh, Cells, Field};

use crate::solver::FemSolid;

/// Writes `solid`'s mesh to `path`.
pub fn write_mesh(path: &Path, solid: &FemSolid) -> std::io::Result<()> {
    let mesh = solid.mesh();
    let dim = mesh.dim;
    let st = solid.state();
    let vec3 = |f: &[f64], n: usize| -> [f32; 3] {
        let mut o = [0.0f32; 3];
        for d in 0..dim {
            o[d] = f[n * dim + d] as f32;
        }
        o
    };
    let pts: Vec<[f32; 3]> = mesh
        .nodes
        .iter()
        .enumerate()
        .map(|(n, x)| {
            let u = vec3(&st.u, n);
            [x[0] as f32 + u[0], x[1] as f32 + u[1], x[2] as f32 + u[2]]
        })
        .collect();
    let disp: Vec<[f32; 3]> = (0..mesh.nodes.len()).map(|n| vec3(&st.u, n)).collect();
    let vel: Vec<[f32; 3]> = (0..mesh.nodes.len()).map(|n| vec3(&st.v, n)).collect();
    let clamped: Vec<u32> = mesh.fixed.iter().map(|f| *f as u32).collect();
    let subs = mesh.sub_cells();
    let corners = if dim == 2 { 4 } else { 8 };
    let mut conn = Vec::with_capacity(subs.len() * corners);
    let mut offs = Vec::with_capacity(subs.len());
    let mut vm = Vec::with_capacity(subs.len());
    let mut comp: [Vec<f32>; 6] = Default::default();
    let mut elem = Vec::with_capacity(subs.len());
    for (c, e, xi) in &subs {
        conn.extend(c[..corners].iter().map(|&i| i as u64));
        offs.push(conn.len() as u64);
        let s = solid.cauchy_at(*e, xi);
        vm.push(von_mises(&s) as f32);
        for (k, (a, b)) in [(0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2)]
            .iter()
            .enumerate()
        {
            comp[k].push(s[(*a, *b)] as f32);
        }
        elem.push(*e as u32);
    }
    let types = vec![if dim == 2 { 9u8 } else { 12u8 }; subs.len()];
    let cells = Cells {
        connectivity: &conn,
        offsets: &offs,
        types: &types,
    };
    let point_fields = [
        Field::Vector("displacement", &disp),
        Field::Vector("velocity", &vel),
        Field::UInt("clamped", &clamped),
    ];
    let mut cell_fields = vec![
        Field::Scalar("von_mises", &vm),
        Field::Scalar("stress_xx", &comp[0]),
        Field::Scalar("stress_yy", &comp[1]),
        Field::Scalar("stress_zz", &comp[2]),
        Field::Scalar("stress_xy", &comp[3]),
    ];
    if dim == 3 {
        cell_fields.push(Field::Scalar("stress_yz", &comp[4]));
        cell_fields.push(Field::Scalar("stress_xz", &comp[5]));
    }
    cell_fields.push(Field::UInt("element", &elem));
    write_vtu_mesh(path, &pts, &cells, &point_fields, &cell_fields)
}

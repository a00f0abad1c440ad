//! Gmsh meshes (MSH 4.1, ASCII or binary): quadrilaterals (Q4, Q9) in 2D, hexahedra (hex8, hex27) in
//! 3D, with physical groups by name (a clamp). The sections `$Entities`, `$Nodes` and `$Elements` are
//! read by the `mshio` crate; `$PhysicalNames`, which it skips, is read here (it is text in both
//! encodings). Element nodes are reordered from Gmsh's numbering to this solver's tensor-product order.

use std::collections::HashMap;
use std::path::Path;

use mshio::mshfile::ElementType;
use nalgebra::Vector3;

/// A mesh read from a file.
#[derive(Clone, Debug)]
pub struct GmshMesh {
    /// Element order (1 or 2).
    pub order: usize,
    /// Node positions (z = 0 in 2D), in the order of first use by an element.
    pub nodes: Vec<Vector3<f64>>,
    /// Elements: node indices in tensor-product order (x fastest), and the element's Gmsh tag.
    pub elements: Vec<(Vec<u32>, u64)>,
    /// Physical groups by name: the node indices of every element (any dimension) in the group.
    pub groups: HashMap<String, Vec<u32>>,
}

/// Reference coordinates (in {-1, 0, 1}) of the nodes of a Gmsh element type, in Gmsh's numbering
/// (Gmsh reference manual, "Node ordering"), with the type's dimension and order.
fn gmsh_nodes(t: ElementType) -> Option<(usize, usize, Vec<[i8; 3]>)> {
    let quad = vec![[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]];
    let hex = vec![
        [-1, -1, -1],
        [1, -1, -1],
        [1, 1, -1],
        [-1, 1, -1],
        [-1, -1, 1],
        [1, -1, 1],
        [1, 1, 1],
        [-1, 1, 1],
    ];
    let mid = |p: &[[i8; 3]], a: usize, b: usize| -> [i8; 3] {
        [0, 1, 2].map(|d| (p[a][d] + p[b][d]) / 2)
    };
    match t {
        ElementType::Qua4 => Some((2, 1, quad)),
        ElementType::Qua9 => {
            let mut n = quad.clone();
            for (a, b) in [(0, 1), (1, 2), (2, 3), (3, 0)] {
                n.push(mid(&quad, a, b));
            }
            n.push([0, 0, 0]);
            Some((2, 2, n))
        }
        ElementType::Hex8 => Some((3, 1, hex)),
        ElementType::Hex27 => {
            let mut n = hex.clone();
            let edges = [
                (0, 1),
                (0, 3),
                (0, 4),
                (1, 2),
                (1, 5),
                (2, 3),
                (2, 6),
                (3, 7),
                (4, 5),
                (4, 7),
                (5, 6),
                (6, 7),
            ];
            for (a, b) in edges {
                n.push(mid(&hex, a, b));
            }
            // Faces: z-, y-, x-, x+, y+, z+, then the centre.
            n.extend([
                [0, 0, -1],
                [0, -1, 0],
                [-1, 0, 0],
                [1, 0, 0],
                [0, 1, 0],
                [0, 0, 1],
                [0, 0, 0],
            ]);
            Some((3, 2, n))
        }
        _ => None,
    }
}

/// What an element type is, for messages.
fn type_name(t: ElementType) -> String {
    let n = match t {
        ElementType::Lin2 | ElementType::Lin3 => "line",
        ElementType::Pnt => "point",
        ElementType::Tri3 | ElementType::Tri6 => "triangle",
        ElementType::Tet4 | ElementType::Tet10 => "tetrahedron",
        ElementType::Pri6 | ElementType::Pri18 | ElementType::Pri15 => "prism",
        ElementType::Pyr5 | ElementType::Pyr14 | ElementType::Pyr13 => "pyramid",
        ElementType::Qua8 => "8-node (serendipity) quadrangle",
        ElementType::Hex20 => "20-node (serendipity) hexahedron",
        _ => "element",
    };
    format!("{n} (Gmsh type {})", t as u32)
}

/// `$PhysicalNames`: (dimension, tag) to name. Absent: no names.
fn physical_names(bytes: &[u8]) -> Result<HashMap<(i32, i32), String>, String> {
    let mut out = HashMap::new();
    let start = b"$PhysicalNames";
    let Some(at) = bytes.windows(start.len()).position(|w| w == start) else {
        return Ok(out);
    };
    let rest = &bytes[at + start.len()..];
    let end = rest
        .windows(17)
        .position(|w| w == b"$EndPhysicalNames")
        .ok_or("$PhysicalNames has no $EndPhysicalNames")?;
    let text = String::from_utf8_lossy(&rest[..end]);
    let mut lines = text.lines().map(str::trim).filter(|l| !l.is_empty());
    let count: usize = lines
        .next()
        .and_then(|l| l.parse().ok())
        .ok_or("$PhysicalNames: expected the number of names")?;
    for _ in 0..count {
        let line = lines
            .next()
            .ok_or("$PhysicalNames: fewer names than announced")?;
        let mut parts = line.splitn(3, char::is_whitespace);
        let dim: i32 = parts
            .next()
            .and_then(|s| s.parse().ok())
            .ok_or("$PhysicalNames: bad line")?;
        let tag: i32 = parts
            .next()
            .and_then(|s| s.trim().parse().ok())
            .ok_or("$PhysicalNames: bad line")?;
        let name = parts
            .next()
            .unwrap_or("")
            .trim()
            .trim_matches('"')
            .to_string();
        out.insert((dim, tag), name);
    }
    Ok(out)
}

/// Reads `path` for a `dim`-dimensional case.
pub fn read(path: &Path, dim: usize) -> Result<GmshMesh, String> {
    let shown = path.display();
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {shown}: {e}"))?;
    let msh = match mshio::parse_msh_bytes(&bytes) {
        Ok(m) => m,
        // The parser's error borrows the input: turn it into text here.
        Err(e) => {
            let first = format!("{e}");
            let first = first.lines().next().unwrap_or("").to_string();
            return Err(format!(
                "{shown} is not a readable MSH 4.1 file ({first}); export it from Gmsh with Mesh.MshFileVersion = 4.1"
            ));
        }
    };
    if (msh.header.version - 4.1).abs() > 1e-9 {
        return Err(format!(
            "{shown} is MSH {}; only MSH 4.1 is read (Mesh.MshFileVersion = 4.1)",
            msh.header.version
        ));
    }
    let names = physical_names(&bytes).map_err(|e| format!("{shown}: {e}"))?;
    let data = msh.data;
    let (Some(nodes), Some(elements)) = (data.nodes, data.elements) else {
        return Err(format!("{shown} holds no $Nodes or no $Elements section"));
    };

    // Node tags to positions.
    let mut pos: HashMap<u64, Vector3<f64>> = HashMap::new();
    let mut next = nodes.min_node_tag;
    for block in &nodes.node_blocks {
        match &block.node_tags {
            Some(tags) => {
                for (tag, &i) in tags {
                    let n = &block.nodes[i];
                    pos.insert(*tag, Vector3::new(n.x, n.y, n.z));
                }
            }
            None => {
                for n in &block.nodes {
                    pos.insert(next, Vector3::new(n.x, n.y, n.z));
                    next += 1;
                }
            }
        }
    }

    // Entities' physical tags, by (dimension, entity tag).
    let mut physical: HashMap<(i32, i32), Vec<i32>> = HashMap::new();
    if let Some(ent) = &data.entities {
        for p in &ent.points {
            physical.insert((0, p.tag), p.physical_tags.clone());
        }
        for c in &ent.curves {
            physical.insert((1, c.tag), c.physical_tags.clone());
        }
        for s in &ent.surfaces {
            physical.insert((2, s.tag), s.physical_tags.clone());
        }
        for v in &ent.volumes {
            physical.insert((3, v.tag), v.physical_tags.clone());
        }
    }

    let mut index: HashMap<u64, u32> = HashMap::new();
    let mut out_nodes: Vec<Vector3<f64>> = Vec::new();
    let mut idx_of = |tag: u64| -> Result<u32, String> {
        if let Some(&i) = index.get(&tag) {
            return Ok(i);
        }
        let x = *pos
            .get(&tag)
            .ok_or_else(|| format!("{shown}: an element names node {tag}, which $Nodes lacks"))?;
        out_nodes.push(x);
        let i = (out_nodes.len() - 1) as u32;
        index.insert(tag, i);
        Ok(i)
    };
    let mut order = None;
    let mut cells = Vec::new();
    let mut group_nodes: HashMap<(i32, i32), Vec<u64>> = HashMap::new();
    for block in &elements.element_blocks {
        let t = block.element_type;
        let tags = physical
            .get(&(block.entity_dim, block.entity_tag))
            .cloned()
            .unwrap_or_default();
        for ptag in &tags {
            let g = group_nodes.entry((block.entity_dim, *ptag)).or_default();
            for e in &block.elements {
                g.extend(e.nodes.iter().copied());
            }
        }
        if block.entity_dim as usize != dim {
            if block.entity_dim as usize > dim {
                return Err(format!(
                    "{shown} holds {}D cells ({}) but the case is {dim}D",
                    block.entity_dim,
                    type_name(t)
                ));
            }
            // Lower-dimensional cells (points, lines, a 3D mesh's faces) only name groups.
            continue;
        }
        let Some((_, o, refs)) = gmsh_nodes(t) else {
            let hint = match t {
                ElementType::Qua8 | ElementType::Hex20 => {
                    "complete second-order elements are needed: Mesh.SecondOrderIncomplete = 0"
                }
                _ if dim == 2 => {
                    "fem-solid takes quadrangles: Mesh.RecombineAll = 1 (and Mesh.Algorithm = 8)"
                }
                _ => "fem-solid takes hexahedra: a transfinite or extruded, recombined volume mesh",
            };
            return Err(format!(
                "{shown}: {} cells are not supported ({hint})",
                type_name(t)
            ));
        };
        if *order.get_or_insert(o) != o {
            return Err(format!(
                "{shown} mixes first- and second-order cells; one order per mesh"
            ));
        }
        // Gmsh's node k sits at reference point refs[k]; this solver's local node l at the tensor
        // index (xi + 1) * order / 2, x fastest.
        let m = o + 1;
        let perm: Vec<usize> = refs
            .iter()
            .map(|r| {
                let i = |c: i8| ((c + 1) as usize * o) / 2;
                let (a, b, c) = (i(r[0]), i(r[1]), if dim == 3 { i(r[2]) } else { 0 });
                a + m * (b + m * c)
            })
            .collect();
        for e in &block.elements {
            if e.nodes.len() != refs.len() {
                return Err(format!(
                    "{shown}: element {} has {} nodes, its type {} needs {}",
                    e.element_tag,
                    e.nodes.len(),
                    type_name(t),
                    refs.len()
                ));
            }
            let mut local = vec![0u32; refs.len()];
            for (k, tag) in e.nodes.iter().enumerate() {
                local[perm[k]] = idx_of(*tag)?;
            }
            cells.push((local, e.element_tag));
        }
    }
    let Some(order) = order else {
        return Err(format!(
            "{shown} holds no {} cells: give the body a physical group (Gmsh saves only the elements of \
             physical groups when there are any) or set Mesh.SaveAll = 1",
            if dim == 2 { "quadrangle" } else { "hexahedron" }
        ));
    };
    if dim == 2 {
        if let Some(x) = out_nodes.iter().find(|x| x[2].abs() > 1e-12) {
            return Err(format!(
                "{shown}: a 2D mesh must lie in the plane z = 0 (a node at z = {})",
                x[2]
            ));
        }
    }
    let mut groups: HashMap<String, Vec<u32>> = HashMap::new();
    for ((d, ptag), tags) in group_nodes {
        let name = names
            .get(&(d, ptag))
            .cloned()
            .unwrap_or_else(|| ptag.to_string());
        let ids = groups.entry(name).or_default();
        for t in tags {
            // Nodes of a group that no body cell uses stay out (they would be free of any element).
            if let Some(&i) = index.get(&t) {
                ids.push(i);
            }
        }
    }
    for ids in groups.values_mut() {
        ids.sort_unstable();
        ids.dedup();
    }
    Ok(GmshMesh {
        order,
        nodes: out_nodes,
        elements: cells,
        groups,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Mesh;

    /// One surface entity (tag 1, physical group 1 "body") holding `nodes` and one cell of `etype`.
    fn msh(nodes: &[[f64; 3]], etype: u32, cell: &[usize]) -> String {
        let mut s = String::from(
            "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$PhysicalNames\n1\n2 1 \"body\"\n$EndPhysicalNames\n\
             $Entities\n0 0 1 0\n1 -9 -9 0 9 9 0 1 1 0\n$EndEntities\n",
        );
        let n = nodes.len();
        s += &format!("$Nodes\n1 {n} 1 {n}\n2 1 0 {n}\n");
        for i in 1..=n {
            s += &format!("{i}\n");
        }
        for x in nodes {
            s += &format!("{} {} {}\n", x[0], x[1], x[2]);
        }
        s += "$EndNodes\n$Elements\n1 1 1 1\n";
        s += &format!("2 1 {etype} 1\n1");
        for c in cell {
            s += &format!(" {c}");
        }
        s += "\n$EndElements\n";
        s
    }

    fn read_str(text: &str, dim: usize) -> Result<GmshMesh, String> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.msh");
        std::fs::write(&p, text).unwrap();
        read(&p, dim)
    }

    #[test]
    fn q9_nodes_land_in_tensor_order() {
        // A curved-free square [0, 2] x [0, 1] as Gmsh numbers a Q9: corners, edge midpoints, centre.
        let pts = [
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [2.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 0.0, 0.0],
            [2.0, 0.5, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 0.5, 0.0],
            [1.0, 0.5, 0.0],
        ];
        let g = read_str(&msh(&pts, 10, &[1, 2, 3, 4, 5, 6, 7, 8, 9]), 2).unwrap();
        assert_eq!(g.order, 2);
        assert_eq!(g.groups["body"].len(), 9);
        let (cell, tag) = &g.elements[0];
        assert_eq!(*tag, 1);
        // Tensor index (i, j) sits at (i, j/2).
        for (l, &n) in cell.iter().enumerate() {
            let (i, j) = (l % 3, l / 3);
            assert_eq!(
                g.nodes[n as usize],
                Vector3::new(i as f64, 0.5 * j as f64, 0.0)
            );
        }
        let m = Mesh::from_elements(2, 2, g.nodes, g.elements, vec![false; 9]).unwrap();
        // The map is affine here: x = (xi + 1), y = (eta + 1) / 2; the area is 2.
        let x = m.map(0, &[0.3, -0.4, 0.0]);
        assert!((x - Vector3::new(1.3, 0.3, 0.0)).norm() < 1e-14);
        let (_, det) = m.gradients(0, &[0.1, 0.2, 0.0]);
        assert!((det * 4.0 - 2.0).abs() < 1e-14);
        let (e, xi) = m.locate(&Vector3::new(1.5, 0.25, 0.0)).unwrap();
        assert_eq!(e, 0);
        assert!((xi[0] - 0.5).abs() < 1e-12 && (xi[1] + 0.5).abs() < 1e-12);
        assert!(m.locate(&Vector3::new(2.5, 0.25, 0.0)).is_none());
    }

    #[test]
    fn a_clockwise_quadrangle_is_inverted() {
        let pts = [
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
            [1.0, 0.0, 0.0],
        ];
        let g = read_str(&msh(&pts, 3, &[1, 2, 3, 4]), 2).unwrap();
        assert!(Mesh::from_elements(2, 1, g.nodes, g.elements, vec![false; 4]).is_err());
    }

    #[test]
    fn unsupported_cells_and_files_are_refused() {
        let pts = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let e = read_str(&msh(&pts, 2, &[1, 2, 3]), 2).unwrap_err();
        assert!(
            e.contains("triangle (Gmsh type 2)") && e.contains("RecombineAll"),
            "{e}"
        );
        let quad = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let e = read_str(&msh(&quad, 3, &[1, 2, 3, 4]), 3).unwrap_err();
        assert!(e.contains("holds no hexahedron"), "{e}");
        let e = read_str(
            &msh(&quad, 3, &[1, 2, 3, 4]).replace("4.1 0 8", "2.2 0 8"),
            2,
        )
        .unwrap_err();
        assert!(e.contains("MSH 4.1"), "{e}");
        let e = read_str("not a mesh", 2).unwrap_err();
        assert!(e.contains("not a readable MSH 4.1 file"), "{e}");
        let lifted = [
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [1.0, 1.0, 1.0],
            [0.0, 1.0, 1.0],
        ];
        let e = read_str(&msh(&lifted, 3, &[1, 2, 3, 4]), 2).unwrap_err();
        assert!(e.contains("z = 0"), "{e}");
    }
}

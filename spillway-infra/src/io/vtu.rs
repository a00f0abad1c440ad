//! VTK XML UnstructuredGrid (`.vtu`) writer for particle sets: one vertex cell per particle, point data
//! in appended raw binary (little-endian, `UInt64` block headers), which ParaView and VTK 9 read.

use std::path::Path;

use super::atomic::write_atomic;

/// One per-particle array.
pub enum Field<'a> {
    /// A scalar `Float32` array.
    Scalar(&'a str, &'a [f32]),
    /// A 3-component `Float32` array (z = 0 in 2D).
    Vector(&'a str, &'a [[f32; 3]]),
    /// A `UInt32` array (ids, flags).
    UInt(&'a str, &'a [u32]),
}

/// Cells of a mesh: VTK connectivity, offsets (the end of each cell's list) and cell types.
pub struct Cells<'a> {
    /// Point indices of every cell, one after the other.
    pub connectivity: &'a [u64],
    /// End of each cell's run in `connectivity`.
    pub offsets: &'a [u64],
    /// VTK cell type of each (9 quad, 12 hexahedron, 1 vertex).
    pub types: &'a [u8],
}

/// Writes a particle set to `path`.
pub fn write_vtu(path: &Path, points: &[[f32; 3]], fields: &[Field<'_>]) -> std::io::Result<()> {
    let n = points.len() as u64;
    let conn: Vec<u64> = (0..n).collect();
    let offs: Vec<u64> = (1..=n).collect();
    let types = vec![1u8; n as usize]; // VTK_VERTEX
    let cells = Cells {
        connectivity: &conn,
        offsets: &offs,
        types: &types,
    };
    write_vtu_mesh(path, points, &cells, fields, &[])
}

/// Writes a mesh to `path`: points with `point_fields`, `cells` with `cell_fields`.
pub fn write_vtu_mesh(
    path: &Path,
    points: &[[f32; 3]],
    cells: &Cells<'_>,
    point_fields: &[Field<'_>],
    cell_fields: &[Field<'_>],
) -> std::io::Result<()> {
    let n = points.len();
    let nc = cells.types.len();
    let mut xml = String::new();
    let mut blob: Vec<u8> = Vec::new();
    let append = |bytes: &[u8], blob: &mut Vec<u8>| -> usize {
        let offset = blob.len();
        blob.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
        blob.extend_from_slice(bytes);
        offset
    };
    let f32_bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    xml.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<UnstructuredGrid>\n");
    xml.push_str(&format!(
        "<Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{nc}\">\n"
    ));
    for (tag, fields) in [("PointData", point_fields), ("CellData", cell_fields)] {
        if fields.is_empty() && tag == "CellData" {
            continue;
        }
        xml.push_str(&format!("<{tag}>\n"));
        for field in fields {
            let (name, ty, comps, bytes) = match field {
                Field::Scalar(name, v) => (name, "Float32", 1, f32_bytes(v)),
                Field::Vector(name, v) => (name, "Float32", 3, f32_bytes(v.as_flattened())),
                Field::UInt(name, v) => (
                    name,
                    "UInt32",
                    1,
                    v.iter().flat_map(|x| x.to_le_bytes()).collect(),
                ),
            };
            let off = append(&bytes, &mut blob);
            xml.push_str(&format!(
                "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"appended\" offset=\"{off}\"/>\n"
            ));
        }
        xml.push_str(&format!("</{tag}>\n"));
    }
    xml.push_str("<Points>\n");
    let off = append(&f32_bytes(points.as_flattened()), &mut blob);
    xml.push_str(&format!(
        "<DataArray type=\"Float32\" Name=\"Points\" NumberOfComponents=\"3\" format=\"appended\" offset=\"{off}\"/>\n</Points>\n<Cells>\n"
    ));
    let u64_bytes = |v: &[u64]| v.iter().flat_map(|i| i.to_le_bytes()).collect::<Vec<u8>>();
    let off_c = append(&u64_bytes(cells.connectivity), &mut blob);
    let off_o = append(&u64_bytes(cells.offsets), &mut blob);
    let off_t = append(cells.types, &mut blob);
    xml.push_str(&format!(
        "<DataArray type=\"Int64\" Name=\"connectivity\" format=\"appended\" offset=\"{off_c}\"/>\n\
         <DataArray type=\"Int64\" Name=\"offsets\" format=\"appended\" offset=\"{off_o}\"/>\n\
         <DataArray type=\"UInt8\" Name=\"types\" format=\"appended\" offset=\"{off_t}\"/>\n\
         </Cells>\n</Piece>\n</UnstructuredGrid>\n<AppendedData encoding=\"raw\">\n_"
    ));
    let mut out = xml.into_bytes();
    out.extend_from_slice(&blob);
    out.extend_from_slice(b"\n</AppendedData>\n</VTKFile>\n");
    write_atomic(path, &out)
}

/// The VTK type and component count of a field.
fn layout(field: &Field<'_>) -> (&'static str, usize) {
    match field {
        Field::Scalar(..) => ("Float32", 1),
        Field::Vector(..) => ("Float32", 3),
        Field::UInt(..) => ("UInt32", 1),
    }
}

fn name<'a>(field: &Field<'a>) -> &'a str {
    match field {
        Field::Scalar(n, _) | Field::Vector(n, _) | Field::UInt(n, _) => n,
    }
}

/// Writes a parallel VTU (`.pvtu`, ParaView's format for a data set in pieces) to `path`: the pieces
/// `pieces` (file names relative to `path`'s folder, each written by [`write_vtu`] with the point
/// fields `fields` names and types; their values are not read here).
pub fn write_pvtu(path: &Path, fields: &[Field<'_>], pieces: &[String]) -> std::io::Result<()> {
    let mut xml = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PUnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n<PUnstructuredGrid GhostLevel=\"0\">\n<PPointData>\n",
    );
    for f in fields {
        let (ty, comps) = layout(f);
        xml.push_str(&format!(
            "<PDataArray type=\"{ty}\" Name=\"{}\" NumberOfComponents=\"{comps}\"/>\n",
            name(f)
        ));
    }
    xml.push_str("</PPointData>\n<PPoints>\n<PDataArray type=\"Float32\" Name=\"Points\" NumberOfComponents=\"3\"/>\n</PPoints>\n");
    for p in pieces {
        xml.push_str(&format!("<Piece Source=\"{p}\"/>\n"));
    }
    xml.push_str("</PUnstructuredGrid>\n</VTKFile>\n");
    write_atomic(path, xml.as_bytes())
}

/// The pieces a `.pvtu` written by [`write_pvtu`] names (relative to its folder).
pub fn read_pvtu_pieces(path: &Path) -> std::io::Result<Vec<String>> {
    let text = std::fs::read_to_string(path)?;
    Ok(text
        .split("<Piece Source=\"")
        .skip(1)
        .filter_map(|r| r.split('"').next().map(str::to_string))
        .collect())
}

/// Reads back one named `Float32` array (or `Points`) of a file written by [`write_vtu`]; for tests and
/// tools that check outputs.
pub fn read_f32_array(path: &Path, name: &str) -> std::io::Result<Vec<f32>> {
    Ok(read_words(path, name)?
        .into_iter()
        .map(f32::from_le_bytes)
        .collect())
}

/// As [`read_f32_array`], a `UInt32` array (ids, kinds).
pub fn read_u32_array(path: &Path, name: &str) -> std::io::Result<Vec<u32>> {
    Ok(read_words(path, name)?
        .into_iter()
        .map(u32::from_le_bytes)
        .collect())
}

/// The 4-byte words of one named array of a file written by [`write_vtu`].
fn read_words(path: &Path, name: &str) -> std::io::Result<Vec<[u8; 4]>> {
    let bytes = std::fs::read(path)?;
    let bad = |m: &str| std::io::Error::new(std::io::ErrorKind::InvalidData, m.to_string());
    let marker = b"<AppendedData encoding=\"raw\">\n_";
    let start = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .ok_or_else(|| bad("no appended data"))?
        + marker.len();
    let head = String::from_utf8_lossy(&bytes[..start]);
    let key = format!("Name=\"{name}\"");
    let pos = head.find(&key).ok_or_else(|| bad("no such array"))?;
    let rest = &head[pos..];
    let off_at = rest.find("offset=\"").ok_or_else(|| bad("no offset"))? + 8;
    let off: usize = rest[off_at..]
        .split('"')
        .next()
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| bad("bad offset"))?;
    let at = start.saturating_add(off);
    let b = bytes
        .get(at..at.saturating_add(8))
        .ok_or_else(|| bad("offset past the end"))?;
    let len = u64::from_le_bytes(b.try_into().unwrap()) as usize;
    let data = bytes
        .get(at + 8..(at + 8).saturating_add(len))
        .ok_or_else(|| bad("array past the end"))?;
    Ok(data
        .chunks_exact(4)
        .map(|c| c.try_into().unwrap())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.vtu");
        let pts = [[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]];
        let pr = [7.0f32, 8.0];
        let ids = [4u32, 9];
        write_vtu(
            &p,
            &pts,
            &[Field::Scalar("pressure", &pr), Field::UInt("id", &ids)],
        )
        .unwrap();
        assert_eq!(read_f32_array(&p, "pressure").unwrap(), vec![7.0, 8.0]);
        assert_eq!(
            read_f32_array(&p, "Points").unwrap(),
            vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]
        );
        assert_eq!(read_u32_array(&p, "id").unwrap(), vec![4, 9]);
        assert!(read_f32_array(&p, "velocity").is_err());
    }

    #[test]
    fn pvtu_names_its_pieces_and_their_arrays() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.pvtu");
        let pieces = vec!["a_r0.vtu".to_string(), "a_r1.vtu".to_string()];
        write_pvtu(
            &p,
            &[Field::Vector("velocity", &[]), Field::UInt("id", &[])],
            &pieces,
        )
        .unwrap();
        assert_eq!(read_pvtu_pieces(&p).unwrap(), pieces);
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text
            .contains("<PDataArray type=\"Float32\" Name=\"velocity\" NumberOfComponents=\"3\"/>"));
        assert!(text.contains("<PDataArray type=\"UInt32\" Name=\"id\" NumberOfComponents=\"1\"/>"));
    }
}

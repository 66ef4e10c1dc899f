//! VTK XML files that ParaView opens directly: the membrane as PolyData (`.vtp`) with
//! node and element fields, the fluid's mid-plane as ImageData (`.vti`), and a `.pvd`
//! collection that gives ParaView the time of each file.

use capflow_core::glam::DVec3;
use std::fmt::Write as _;

/// The membrane at one instant.
#[derive(Debug)]
pub struct MembraneFrame<'a> {
    /// Node positions.
    pub positions: &'a [DVec3],
    /// Triangles (node indices).
    pub triangles: &'a [[u32; 3]],
    /// Per-node vector fields: (name, values).
    pub node_vectors: Vec<(&'a str, &'a [DVec3])>,
    /// Per-element scalar fields: (name, values).
    pub cell_scalars: Vec<(&'a str, Vec<f64>)>,
}

fn vectors(out: &mut String, name: &str, v: &[DVec3]) {
    let _ = writeln!(
        out,
        "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"3\" format=\"ascii\">"
    );
    for x in v {
        let _ = writeln!(out, "{:e} {:e} {:e}", x.x, x.y, x.z);
    }
    out.push_str("</DataArray>\n");
}

fn scalars(out: &mut String, name: &str, v: &[f64]) {
    let _ = writeln!(
        out,
        "<DataArray type=\"Float64\" Name=\"{name}\" format=\"ascii\">"
    );
    for x in v {
        let _ = writeln!(out, "{x:e}");
    }
    out.push_str("</DataArray>\n");
}

/// The `.vtp` text of a membrane frame.
pub fn membrane_vtp(f: &MembraneFrame) -> String {
    let (np, nc) = (f.positions.len(), f.triangles.len());
    let mut s = String::with_capacity(64 * (np + nc));
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n<PolyData>\n");
    let _ = writeln!(s, "<Piece NumberOfPoints=\"{np}\" NumberOfPolys=\"{nc}\">");
    s.push_str("<Points>\n");
    vectors(&mut s, "position", f.positions);
    s.push_str(
        "</Points>\n<Polys>\n<DataArray type=\"Int32\" Name=\"connectivity\" format=\"ascii\">\n",
    );
    for t in f.triangles {
        let _ = writeln!(s, "{} {} {}", t[0], t[1], t[2]);
    }
    s.push_str("</DataArray>\n<DataArray type=\"Int32\" Name=\"offsets\" format=\"ascii\">\n");
    for k in 0..nc {
        let _ = writeln!(s, "{}", 3 * (k + 1));
    }
    s.push_str("</DataArray>\n</Polys>\n<PointData>\n");
    for (name, v) in &f.node_vectors {
        vectors(&mut s, name, v);
    }
    s.push_str("</PointData>\n<CellData>\n");
    for (name, v) in &f.cell_scalars {
        scalars(&mut s, name, v);
    }
    s.push_str("</CellData>\n</Piece>\n</PolyData>\n</VTKFile>\n");
    s
}

/// The `.vti` text of a velocity field on an nx x ny plane of nodes at `origin` with
/// `spacing` (values x-fastest).
pub fn plane_vti(origin: DVec3, spacing: f64, nx: usize, ny: usize, velocity: &[DVec3]) -> String {
    let mut s = String::with_capacity(48 * nx * ny);
    s.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"0.1\" byte_order=\"LittleEndian\">\n");
    let extent = format!("0 {} 0 {} 0 0", nx - 1, ny - 1);
    let _ = writeln!(
        s,
        "<ImageData WholeExtent=\"{extent}\" Origin=\"{:e} {:e} {:e}\" Spacing=\"{spacing:e} {spacing:e} {spacing:e}\">",
        origin.x, origin.y, origin.z
    );
    let _ = writeln!(
        s,
        "<Piece Extent=\"{extent}\">\n<PointData Vectors=\"velocity\">"
    );
    vectors(&mut s, "velocity", velocity);
    s.push_str("</PointData>\n</Piece>\n</ImageData>\n</VTKFile>\n");
    s
}

/// A `.pvd` collection: (time, file name relative to the collection) per entry.
pub fn pvd(entries: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n",
    );
    for (t, file) in entries {
        let _ = writeln!(s, "<DataSet timestep=\"{t}\" part=\"0\" file=\"{file}\"/>");
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_lists_every_point_and_cell() {
        let p = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z];
        let t = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
        let f = MembraneFrame {
            positions: &p,
            triangles: &t,
            node_vectors: vec![("force", &p)],
            cell_scalars: vec![("tension", vec![1.0, 2.0, 3.0, 4.0])],
        };
        let s = membrane_vtp(&f);
        assert!(s.contains("NumberOfPoints=\"4\" NumberOfPolys=\"4\""));
        assert!(s.contains("Name=\"force\""));
        assert_eq!(s.matches("<DataArray").count(), 5);
        assert!(s.trim_end().ends_with("</VTKFile>"));
    }
}

//! VTK XML writers (ASCII), read by ParaView: particles as PolyData (`.vtp`), binned
//! fields as ImageData (`.vti`), and a `.pvd` collection for time series.

use crate::analysis::ParticleFrame;
use crate::analysis::fields::SlabField;
use std::fmt::Write;

fn vec3_array(out: &mut String, name: &str, data: impl Iterator<Item = [f64; 3]>) {
    let _ = writeln!(
        out,
        r#"<DataArray type="Float64" Name="{name}" NumberOfComponents="3" format="ascii">"#
    );
    for v in data {
        let _ = writeln!(out, "{} {} {}", v[0], v[1], v[2]);
    }
    out.push_str("</DataArray>\n");
}

fn scalar_array(out: &mut String, name: &str, ty: &str, data: impl Iterator<Item = String>) {
    let _ = writeln!(
        out,
        r#"<DataArray type="{ty}" Name="{name}" format="ascii">"#
    );
    for v in data {
        out.push_str(&v);
        out.push('\n');
    }
    out.push_str("</DataArray>\n");
}

/// Particles as vertices with radius, velocity, angular velocity and id (use ParaView's
/// Glyph filter with scale by `radius`, factor 2, for spheres).
pub fn particles_vtp(frame: &ParticleFrame) -> String {
    let n = frame.len();
    let mut s = String::with_capacity(n * 200);
    s.push_str(
        r#"<?xml version="1.0"?>
<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian">
<PolyData>
"#,
    );
    let _ = writeln!(
        s,
        r#"<Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" NumberOfStrips="0" NumberOfPolys="0">"#
    );
    let _ = writeln!(
        s,
        r#"<FieldData><DataArray type="Float64" Name="TIME" NumberOfTuples="1" format="ascii">{}</DataArray></FieldData>"#,
        frame.time
    );
    s.push_str("<Points>\n");
    vec3_array(&mut s, "Points", frame.pos.iter().map(|p| [p.x, p.y, p.z]));
    s.push_str("</Points>\n<PointData Scalars=\"radius\" Vectors=\"velocity\">\n");
    scalar_array(
        &mut s,
        "radius",
        "Float64",
        frame.radius.iter().map(|r| r.to_string()),
    );
    scalar_array(
        &mut s,
        "id",
        "UInt32",
        frame.id.iter().map(|r| r.to_string()),
    );
    vec3_array(
        &mut s,
        "velocity",
        frame.vel.iter().map(|p| [p.x, p.y, p.z]),
    );
    vec3_array(&mut s, "omega", frame.omega.iter().map(|p| [p.x, p.y, p.z]));
    s.push_str("</PointData>\n<Verts>\n");
    scalar_array(
        &mut s,
        "connectivity",
        "Int64",
        (0..n).map(|i| i.to_string()),
    );
    scalar_array(&mut s, "offsets", "Int64", (1..=n).map(|i| i.to_string()));
    s.push_str("</Verts>\n</Piece>\n</PolyData>\n</VTKFile>\n");
    s
}

/// A binned x-z field as a one-cell-thick ImageData with cell data.
pub fn slab_field_vti(field: &SlabField) -> String {
    slab_field_vti_with(field, &[])
}

/// As `slab_field_vti`, with extra named cell scalars (e.g. stress components).
pub fn slab_field_vti_with(field: &SlabField, extra: &[(&str, &[f64])]) -> String {
    let g = &field.grid;
    let mut s = String::new();
    let extent = format!("0 {} 0 1 0 {}", g.nx, g.nz);
    let _ = writeln!(
        s,
        r#"<?xml version="1.0"?>
<VTKFile type="ImageData" version="1.0" byte_order="LittleEndian">
<ImageData WholeExtent="{extent}" Origin="{} {} {}" Spacing="{} {} {}">
<Piece Extent="{extent}">
<CellData Scalars="solid_fraction" Vectors="velocity">"#,
        g.x0,
        g.y_lo,
        g.z0,
        g.dx,
        g.y_hi - g.y_lo,
        g.dz
    );
    scalar_array(
        &mut s,
        "solid_fraction",
        "Float64",
        field.solid_fraction.iter().map(|v| v.to_string()),
    );
    scalar_array(
        &mut s,
        "speed",
        "Float64",
        field.speed().iter().map(|v| nan0(*v).to_string()),
    );
    vec3_array(
        &mut s,
        "velocity",
        field
            .vel
            .iter()
            .map(|v| [nan0(v[0]), nan0(v[1]), nan0(v[2])]),
    );
    for (name, data) in extra {
        scalar_array(
            &mut s,
            name,
            "Float64",
            data.iter().map(|v| nan0(*v).to_string()),
        );
    }
    s.push_str("</CellData>\n</Piece>\n</ImageData>\n</VTKFile>\n");
    s
}

fn nan0(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

/// A ParaView collection of (time, file) pairs.
pub fn pvd(entries: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n",
    );
    for (t, f) in entries {
        let _ = writeln!(s, r#"<DataSet timestep="{t}" part="0" file="{f}"/>"#);
    }
    s.push_str("</Collection>\n</VTKFile>\n");
    s
}

//! VTK XML writers, read by ParaView and VTK's own readers: particles as PolyData (`.vtp`),
//! binned fields as ImageData (`.vti`), walls as PolyData, and a `.pvd` collection for time
//! series.
//!
//! Arrays are raw little-endian binary in one `<AppendedData encoding="raw">` block (what
//! ParaView itself writes; `header_type="UInt64"`, each array prefixed by its byte count);
//! the time of a file is field data of the dataset (`TIME`), where VTK's readers take it;
//! empty bins are NaN, which ParaView draws as "NaN colour", not as a zero.
//! Hand-written rather than through `vtkio` (its last stable release, 0.6, is from 2021 and
//! 0.7 exists only as release candidates): the format needs ~100 lines here and is read
//! back by VTK's reader in tests/file_formats.rs.

use crate::analysis::ParticleFrame;
use crate::analysis::fields::SlabField;
use std::fmt::Write;

/// One VTK XML file being built: the XML head and the appended binary block.
struct VtkXml {
    xml: String,
    appended: Vec<u8>,
}

impl VtkXml {
    fn new(kind: &str) -> Self {
        let mut xml = String::new();
        let _ = writeln!(
            xml,
            r#"<?xml version="1.0"?>
<VTKFile type="{kind}" version="1.0" byte_order="LittleEndian" header_type="UInt64">"#
        );
        VtkXml {
            xml,
            appended: Vec::new(),
        }
    }

    fn line(&mut self, s: &str) {
        self.xml.push_str(s);
        self.xml.push('\n');
    }

    /// A `<DataArray>` whose values go into the appended block.
    fn array(&mut self, ty: &str, name: &str, components: usize, bytes: &[u8]) {
        self.array_with(ty, name, components, "", bytes);
    }

    /// As [`VtkXml::array`] with extra attributes (field data needs `NumberOfTuples`).
    fn array_with(&mut self, ty: &str, name: &str, components: usize, attrs: &str, bytes: &[u8]) {
        let _ = writeln!(
            self.xml,
            r#"<DataArray type="{ty}" Name="{name}" NumberOfComponents="{components}"{attrs} format="appended" offset="{}"/>"#,
            self.appended.len()
        );
        self.appended
            .extend_from_slice(&(bytes.len() as u64).to_le_bytes());
        self.appended.extend_from_slice(bytes);
    }

    fn f64s(&mut self, name: &str, components: usize, data: impl Iterator<Item = f64>) {
        let bytes: Vec<u8> = data.flat_map(f64::to_le_bytes).collect();
        self.array("Float64", name, components, &bytes);
    }

    fn vec3(&mut self, name: &str, data: impl Iterator<Item = [f64; 3]>) {
        self.f64s(name, 3, data.flatten());
    }

    fn i64s(&mut self, name: &str, data: impl Iterator<Item = i64>) {
        let bytes: Vec<u8> = data.flat_map(i64::to_le_bytes).collect();
        self.array("Int64", name, 1, &bytes);
    }

    /// The dataset's field data: its time, as ParaView and `vtkXMLReader` read it.
    fn time(&mut self, t: f64) {
        self.line("<FieldData>");
        self.array_with(
            "Float64",
            "TIME",
            1,
            r#" NumberOfTuples="1""#,
            &t.to_le_bytes(),
        );
        self.line("</FieldData>");
    }

    fn finish(mut self, closing: &str) -> Vec<u8> {
        self.xml.push_str(closing);
        self.xml.push_str("<AppendedData encoding=\"raw\">\n_");
        let mut out = self.xml.into_bytes();
        out.extend_from_slice(&self.appended);
        out.extend_from_slice(b"\n</AppendedData>\n</VTKFile>\n");
        out
    }
}

/// Particles as vertices with radius, velocity, angular velocity and id (use ParaView's
/// Glyph filter with scale by `radius`, factor 2, for spheres).
pub fn particles_vtp(frame: &ParticleFrame) -> Vec<u8> {
    let n = frame.len();
    let mut v = VtkXml::new("PolyData");
    v.line("<PolyData>");
    v.time(frame.time);
    v.line(&format!(
        r#"<Piece NumberOfPoints="{n}" NumberOfVerts="{n}" NumberOfLines="0" NumberOfStrips="0" NumberOfPolys="0">"#
    ));
    v.line("<Points>");
    v.vec3("Points", frame.pos.iter().map(|p| [p.x, p.y, p.z]));
    v.line("</Points>\n<PointData Scalars=\"radius\" Vectors=\"velocity\">");
    v.f64s("radius", 1, frame.radius.iter().copied());
    let ids: Vec<u8> = frame.id.iter().flat_map(|i| i.to_le_bytes()).collect();
    v.array("UInt32", "id", 1, &ids);
    v.vec3("velocity", frame.vel.iter().map(|p| [p.x, p.y, p.z]));
    v.vec3("omega", frame.omega.iter().map(|p| [p.x, p.y, p.z]));
    v.line("</PointData>\n<Verts>");
    v.i64s("connectivity", 0..n as i64);
    v.i64s("offsets", 1..=n as i64);
    v.line("</Verts>\n</Piece>");
    v.finish("</PolyData>\n")
}

/// Flat polygons (walls, the plate around its orifice) as PolyData: each polygon is
/// `(wall, corners)`, its wall's index written as the cell data `wall` (the names listed in
/// a comment of the file, in index order).
pub fn polygons_vtp(polygons: &[(usize, Vec<[f64; 3]>)], names: &[&str]) -> Vec<u8> {
    let points: usize = polygons.iter().map(|(_, p)| p.len()).sum();
    let mut v = VtkXml::new("PolyData");
    v.line("<PolyData>");
    v.line(&format!(
        r#"<Piece NumberOfPoints="{points}" NumberOfVerts="0" NumberOfLines="0" NumberOfStrips="0" NumberOfPolys="{}">"#,
        polygons.len()
    ));
    v.line("<Points>");
    v.vec3(
        "Points",
        polygons.iter().flat_map(|(_, p)| p.iter().copied()),
    );
    v.line("</Points>\n<CellData Scalars=\"wall\">");
    v.i64s("wall", polygons.iter().map(|(w, _)| *w as i64));
    v.line("</CellData>\n<Polys>");
    v.i64s("connectivity", 0..points as i64);
    let mut end = 0i64;
    v.i64s(
        "offsets",
        polygons.iter().map(|(_, p)| {
            end += p.len() as i64;
            end
        }),
    );
    v.line("</Polys>\n</Piece>");
    let closing = format!("<!-- wall index: {} -->\n</PolyData>\n", names.join(", "));
    v.finish(&closing)
}

/// A binned x-z field as a one-cell-thick ImageData with cell data.
pub fn slab_field_vti(field: &SlabField) -> Vec<u8> {
    slab_field_vti_with(field, &[])
}

/// As `slab_field_vti`, with extra named cell scalars (e.g. stress components). Bins no
/// particle or cell reached are NaN in every array but `solid_fraction` (which is 0 there).
pub fn slab_field_vti_with(field: &SlabField, extra: &[(&str, &[f64])]) -> Vec<u8> {
    let g = &field.grid;
    let extent = format!("0 {} 0 1 0 {}", g.nx, g.nz);
    let mut v = VtkXml::new("ImageData");
    v.line(&format!(
        r#"<ImageData WholeExtent="{extent}" Origin="{} {} {}" Spacing="{} {} {}">"#,
        g.x0,
        g.y_lo,
        g.z0,
        g.dx,
        g.y_hi - g.y_lo,
        g.dz
    ));
    v.line(&format!(
        "<Piece Extent=\"{extent}\">\n<CellData Scalars=\"solid_fraction\" Vectors=\"velocity\">"
    ));
    v.f64s("solid_fraction", 1, field.solid_fraction.iter().copied());
    v.f64s("speed", 1, field.speed().into_iter());
    v.vec3("velocity", field.vel.iter().copied());
    // One array per name: VTK 9.1's reader crashes on a repeated name, and an extra column
    // named like a base array (the DEM's `solid_fraction`) is that same field.
    let mut written = vec!["solid_fraction", "speed", "velocity"];
    for (name, data) in extra {
        if !written.contains(name) {
            v.f64s(name, 1, data.iter().copied());
            written.push(name);
        }
    }
    v.line("</CellData>\n</Piece>");
    v.finish("</ImageData>\n")
}

/// A 3D cell field on a rectilinear grid (`.vtr`): `edges` are the cell faces along x, y,
/// z; each array is (name, components, values with x fastest, then y, then z).
pub fn rectilinear_vtr(
    edges: &[Vec<f64>; 3],
    time: f64,
    arrays: &[(String, usize, Vec<f64>)],
) -> Vec<u8> {
    let n = edges.each_ref().map(|e| e.len().saturating_sub(1));
    let extent = format!("0 {} 0 {} 0 {}", n[0], n[1], n[2]);
    let mut v = VtkXml::new("RectilinearGrid");
    v.line(&format!(r#"<RectilinearGrid WholeExtent="{extent}">"#));
    v.time(time);
    v.line(&format!(r#"<Piece Extent="{extent}">"#));
    v.line("<CellData>");
    for (name, comps, data) in arrays {
        v.f64s(name, *comps, data.iter().copied());
    }
    v.line("</CellData>\n<Coordinates>");
    for (axis, e) in ["x", "y", "z"].iter().zip(edges) {
        v.f64s(axis, 1, e.iter().copied());
    }
    v.line("</Coordinates>\n</Piece>");
    v.finish("</RectilinearGrid>\n")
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

//! HDF5 output (read with h5py, h5dump, ParaView's HDF5 readers): the discharge curve, the
//! midplane field and the outlet profile of one run, one `unit` attribute per dataset.
//!
//! Written with `hdf5-pure`, a pure-Rust writer, so that the main job builds on a machine
//! with only a Rust toolchain (no `libhdf5-dev`, no cmake); tests/hdf5_h5py.rs reads every
//! dataset and attribute back with h5py (the C library) when it is installed.

use crate::analysis::discharge::DischargeCurve;
use crate::analysis::fields::SlabField;
use hdf5_pure::{AttrValue, DatasetBuilder, FileBuilder, GroupBuilder};

/// A root attribute: text or a number.
pub enum Attr {
    Text(String),
    Number(f64),
}

impl Attr {
    fn value(&self) -> AttrValue {
        match self {
            Attr::Text(s) => AttrValue::VarLenString(s.clone()),
            Attr::Number(v) => AttrValue::F64(*v),
        }
    }
}

/// One extra (nz, nx) midplane dataset: name, unit, values.
pub type Column<'a> = (&'a str, &'a str, &'a [f64]);

/// What `fields.h5` holds beyond the fields: root attributes and the extra midplane group.
pub struct Fields<'a> {
    pub curve: &'a DischargeCurve,
    pub initial_mass: f64,
    pub midplane: &'a SlabField,
    pub profile: &'a SlabField,
    /// `/profile/vz_stderr`: the batch-means standard error of the profile's v_z per bin
    /// (written when not empty).
    pub profile_vz_stderr: &'a [f64],
    pub attrs: &'a [(&'a str, Attr)],
    /// Written as the group `midplane_stress` when not empty.
    pub stress: &'a [Column<'a>],
}

fn text(s: &str) -> AttrValue {
    AttrValue::VarLenString(s.to_owned())
}

fn dataset<'b>(
    ds: &'b mut DatasetBuilder,
    shape: &[usize],
    data: &[f64],
    unit: &str,
) -> &'b mut DatasetBuilder {
    let shape: Vec<u64> = shape.iter().map(|&n| n as u64).collect();
    ds.with_f64_data(data)
        .with_shape(&shape)
        .set_attr("unit", text(unit))
}

/// `/midplane` or `/profile`: bin centres and the averaged velocity and solid fraction
/// (the caller may add datasets, then adds the group).
fn slab_group(b: &mut FileBuilder, name: &str, fld: &SlabField) -> GroupBuilder {
    let mut g: GroupBuilder = b.create_group(name);
    let (nx, nz) = (fld.grid.nx, fld.grid.nz);
    dataset(g.create_dataset("x"), &[nx], &fld.grid.x_centres(), "d");
    dataset(g.create_dataset("z"), &[nz], &fld.grid.z_centres(), "d");
    for (ax, comp) in ["vx", "vy", "vz"].iter().enumerate() {
        let v: Vec<f64> = fld.vel.iter().map(|v| v[ax]).collect();
        dataset(g.create_dataset(comp), &[nz, nx], &v, "sqrt(g d)");
    }
    dataset(
        g.create_dataset("speed"),
        &[nz, nx],
        &fld.speed(),
        "sqrt(g d)",
    );
    dataset(
        g.create_dataset("solid_fraction"),
        &[nz, nx],
        &fld.solid_fraction,
        "1",
    );
    g.set_attr("frames", AttrValue::I64(fld.frames as i64));
    g.set_attr(
        "y_slab",
        text(&format!("[{}, {}) d", fld.grid.y_lo, fld.grid.y_hi)),
    );
    g.set_attr("layout", text("(nz, nx): row k is z[k], column i is x[i]"));
    g
}

/// The bytes of `fields.h5`: `/discharge/{time, mass_fraction}`, `/midplane/{x, z, vx, vy,
/// vz, speed, solid_fraction}` (arrays shaped (nz, nx)), `/profile/{...}` (with
/// `vz_stderr` when given) and, when given,
/// `/midplane_stress/*` (SI, each with its own unit).
pub fn fields_file(f: &Fields) -> Result<Vec<u8>, hdf5_pure::Error> {
    let mut b = FileBuilder::new();
    for (k, v) in f.attrs {
        b.set_attr(k, v.value());
    }
    b.set_attr(
        "units",
        text(
            "each dataset has a `unit` attribute; /discharge, /midplane and /profile are in \
             reduced units (length d, time sqrt(d/g), velocity sqrt(g d)); /midplane_stress is SI",
        ),
    );
    let mut g = b.create_group("discharge");
    let curve = f.curve;
    dataset(
        g.create_dataset("time"),
        &[curve.time.len()],
        &curve.time,
        "sqrt(d/g)",
    );
    let frac: Vec<f64> = curve.mass.iter().map(|m| m / f.initial_mass).collect();
    dataset(g.create_dataset("mass_fraction"), &[frac.len()], &frac, "1");
    b.add_group(g.finish());
    let g = slab_group(&mut b, "midplane", f.midplane);
    b.add_group(g.finish());
    let mut g = slab_group(&mut b, "profile", f.profile);
    if !f.profile_vz_stderr.is_empty() {
        let (nx, nz) = (f.profile.grid.nx, f.profile.grid.nz);
        dataset(
            g.create_dataset("vz_stderr"),
            &[nz, nx],
            f.profile_vz_stderr,
            "sqrt(g d)",
        );
    }
    b.add_group(g.finish());
    if !f.stress.is_empty() {
        let grid = &f.midplane.grid;
        let mut g = b.create_group("midplane_stress");
        for (name, unit, v) in f.stress {
            dataset(g.create_dataset(name), &[grid.nz, grid.nx], v, unit);
        }
        b.add_group(g.finish());
    }
    b.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::fields::{SlabField, SlabGrid};

    #[test]
    fn every_dataset_reads_back_with_its_unit() {
        let grid = SlabGrid {
            x0: 0.0,
            dx: 2.0,
            nx: 2,
            z0: 0.0,
            dz: 2.0,
            nz: 1,
            y_lo: -1.0,
            y_hi: 1.0,
        };
        let fld = SlabField {
            grid,
            frames: 1,
            vel: vec![[0.0; 3]; 2],
            solid_fraction: vec![0.0, 0.5],
        };
        let curve = DischargeCurve {
            time: vec![0.0, 1.0],
            mass: vec![0.0, 3.0],
        };
        let p = [1.0, 2.0];
        let bytes = fields_file(&Fields {
            curve: &curve,
            initial_mass: 6.0,
            midplane: &fld,
            profile: &fld,
            profile_vz_stderr: &[0.25, f64::NAN],
            attrs: &[
                ("case", Attr::Text("c".into())),
                ("discharge_rate", Attr::Number(2.5)),
            ],
            stress: &[("pressure", "Pa", &p)],
        })
        .unwrap();
        let file = hdf5_pure::File::from_bytes(bytes).unwrap();
        let ds = file.dataset("discharge/mass_fraction").unwrap();
        assert_eq!(ds.read_f64().unwrap(), vec![0.0, 0.5]);
        let ds = file.dataset("midplane/solid_fraction").unwrap();
        assert_eq!(ds.shape().unwrap(), vec![1, 2]);
        assert_eq!(ds.read_f64().unwrap(), vec![0.0, 0.5]);
        let ds = file.dataset("profile/vz_stderr").unwrap();
        assert_eq!(ds.shape().unwrap(), vec![1, 2]);
        assert_eq!(ds.read_f64().unwrap()[0], 0.25);
        let ds = file.dataset("midplane_stress/pressure").unwrap();
        assert_eq!(ds.attrs().unwrap()["unit"], text("Pa"));
        let root = file.root().attrs().unwrap();
        assert_eq!(root["discharge_rate"], AttrValue::F64(2.5));
    }
}

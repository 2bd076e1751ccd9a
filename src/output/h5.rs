//! HDF5 output (read with h5py): the discharge curve, the midplane field and the outlet
//! profile of one run, with units as attributes.

use crate::analysis::discharge::DischargeCurve;
use crate::analysis::fields::SlabField;
use hdf5_metno as hdf5;
use std::path::Path;

fn attr_str(loc: &hdf5::Location, name: &str, value: &str) -> hdf5::Result<()> {
    let v: hdf5::types::VarLenUnicode = value
        .parse()
        .map_err(|_| hdf5::Error::from("bad attribute"))?;
    loc.new_attr::<hdf5::types::VarLenUnicode>()
        .create(name)?
        .write_scalar(&v)
}

fn dataset(
    group: &hdf5::Group,
    name: &str,
    shape: &[usize],
    data: &[f64],
    unit: &str,
) -> hdf5::Result<()> {
    let ds = group.new_dataset::<f64>().shape(shape).create(name)?;
    ds.write_raw(data)?;
    attr_str(&ds, "unit", unit)
}

/// Writes `fields.h5`: `/discharge/{time, mass_fraction}`, `/midplane/{x, z, vx, vy, vz,
/// speed, solid_fraction}` (arrays shaped (nz, nx)), `/profile/{x, vz, solid_fraction}`.
pub fn write_fields(
    path: &Path,
    curve: &DischargeCurve,
    initial_mass: f64,
    midplane: &SlabField,
    profile: &SlabField,
    meta: &[(&str, String)],
) -> hdf5::Result<()> {
    let f = hdf5::File::create(path)?;
    for (k, v) in meta {
        attr_str(&f, k, v)?;
    }
    attr_str(
        &f,
        "units",
        "reduced: length d, time sqrt(d/g), velocity sqrt(g d)",
    )?;
    let g = f.create_group("discharge")?;
    dataset(&g, "time", &[curve.time.len()], &curve.time, "sqrt(d/g)")?;
    let frac: Vec<f64> = curve.mass.iter().map(|m| m / initial_mass).collect();
    dataset(&g, "mass_fraction", &[frac.len()], &frac, "1")?;
    for (name, fld) in [("midplane", midplane), ("profile", profile)] {
        let g = f.create_group(name)?;
        let (nx, nz) = (fld.grid.nx, fld.grid.nz);
        dataset(&g, "x", &[nx], &fld.grid.x_centres(), "d")?;
        dataset(&g, "z", &[nz], &fld.grid.z_centres(), "d")?;
        for (ax, comp) in ["vx", "vy", "vz"].iter().enumerate() {
            let v: Vec<f64> = fld.vel.iter().map(|v| v[ax]).collect();
            dataset(&g, comp, &[nz, nx], &v, "sqrt(g d)")?;
        }
        dataset(&g, "speed", &[nz, nx], &fld.speed(), "sqrt(g d)")?;
        dataset(&g, "solid_fraction", &[nz, nx], &fld.solid_fraction, "1")?;
        attr_str(&g, "frames", &fld.frames.to_string())?;
        attr_str(
            &g,
            "y_slab",
            &format!("[{}, {})", fld.grid.y_lo, fld.grid.y_hi),
        )?;
    }
    Ok(())
}

/// Appends a group of (nz, nx) datasets to an existing file (e.g. the TFM stress fields).
pub fn append_group(
    path: &Path,
    group: &str,
    shape: [usize; 2],
    data: &[(&str, &[f64])],
    unit: &str,
) -> hdf5::Result<()> {
    let f = hdf5::File::append(path)?;
    let g = f.create_group(group)?;
    for (name, v) in data {
        dataset(&g, name, &shape, v, unit)?;
    }
    Ok(())
}

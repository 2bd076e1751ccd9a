//! Result directories: what every backend writes and every reader (`report`, `gate`,
//! suites) reads.
//!
//! * `mod.rs`     — the shared tail: quantities, discharge and field CSVs, sums.
//! * `particles`  — the particle observable pipeline (native DEM and LIGGGHTS).
//! * `continuum`  — the continuum pipeline (native TFM and OpenFOAM): comparison grids and
//!   `write_continuum_result`.

pub mod continuum;
pub mod particles;
pub mod summary;

pub use summary::Summary;

use crate::analysis::discharge::DischargeCurve;
use crate::analysis::fields::{SlabField, SlabSums};
use crate::output::{AtomicDir, h5, vtk};
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Quantity {
    pub value: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stderr: Option<f64>,
    pub unit: String,
}

#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct FillInfo {
    pub friction: f64,
    pub wall_friction: f64,
    pub settled: bool,
    pub settle_time: f64,
    pub relax_time: f64,
    pub kinetic_energy_per_particle: f64,
    pub steps: u64,
    pub cache_file: String,
    pub reused_from_cache: bool,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SnapshotInfo {
    pub fraction_of_discharge_time: f64,
    pub time: f64,
    pub file: String,
}

pub(crate) fn add_sums(acc: &mut SlabSums, s: &SlabSums) {
    for b in 0..acc.mass.len() {
        acc.mass[b] += s.mass[b];
        acc.volume[b] += s.volume[b];
        for ax in 0..3 {
            acc.momentum[b][ax] += s.momentum[b][ax];
        }
    }
    acc.frames += s.frames;
}

pub(crate) fn write_discharge_csv(path: &Path, curve: &DischargeCurve, m0: f64) -> Result<()> {
    let mut w = csv::Writer::from_path(path)?;
    // one row per removal event (native: one particle; LIGGGHTS: one thermo interval)
    w.write_record([
        "time_sqrt_d_g",
        "discharged_mass_fraction",
        "discharged_mass_m",
    ])?;
    w.write_record(["0", "0", "0"])?;
    for (t, m) in curve.time.iter().zip(&curve.mass) {
        w.write_record([t.to_string(), (m / m0).to_string(), m.to_string()])?;
    }
    w.flush()?;
    Ok(())
}

pub(crate) fn write_field_csv(path: &Path, f: &SlabField) -> Result<()> {
    let mut w = csv::Writer::from_path(path)?;
    w.write_record(["x_d", "z_d", "vx", "vy", "vz", "speed", "solid_fraction"])?;
    let (xs, zs, sp) = (f.grid.x_centres(), f.grid.z_centres(), f.speed());
    for (k, z) in zs.iter().enumerate() {
        for (i, x) in xs.iter().enumerate() {
            let b = k * f.grid.nx + i;
            let v = f.vel[b];
            w.write_record(
                [x, z, &v[0], &v[1], &v[2], &sp[b], &f.solid_fraction[b]].map(|x| x.to_string()),
            )?;
        }
    }
    w.flush()?;
    Ok(())
}

impl Quantity {
    /// A value with its standard error.
    pub fn with_stderr(value: f64, stderr: f64, unit: &str) -> Quantity {
        Quantity {
            value,
            stderr: Some(stderr),
            unit: unit.into(),
        }
    }
    /// A value without an error (a correlation, a derived figure).
    pub fn exact(value: f64, unit: &str) -> Quantity {
        Quantity {
            value,
            stderr: None,
            unit: unit.into(),
        }
    }
}

/// What every discharge result directory holds, whichever pipeline wrote it.
pub(crate) struct DischargeFiles<'a> {
    pub curve: &'a DischargeCurve,
    /// Initial mass, reference-particle masses.
    pub initial_mass: f64,
    pub midplane: &'a SlabField,
    pub profile: &'a SlabField,
    /// Extra midplane cell scalars (continuum stresses), written into `midplane.vti` and,
    /// with `extra_unit`, as the HDF5 group `midplane_stress`.
    pub midplane_extra: &'a [(&'a str, &'a [f64])],
    pub extra_unit: &'a str,
    /// HDF5 root attributes (case, backend, case hash).
    pub attrs: [(&'a str, String); 3],
}

/// The shared tail of both pipelines, part 1: `discharge.csv`, `midplane_velocity.csv`,
/// `outlet_profile.csv`, `midplane.vti` and `fields.h5` into the result directory.
pub(crate) fn write_discharge_files(dir: &AtomicDir, f: &DischargeFiles) -> Result<()> {
    write_discharge_csv(&dir.path("discharge.csv"), f.curve, f.initial_mass)?;
    write_field_csv(&dir.path("midplane_velocity.csv"), f.midplane)?;
    write_field_csv(&dir.path("outlet_profile.csv"), f.profile)?;
    std::fs::write(
        dir.path("midplane.vti"),
        vtk::slab_field_vti_with(f.midplane, f.midplane_extra),
    )?;
    let h5_path = dir.path("fields.h5");
    h5::write_fields(
        &h5_path,
        f.curve,
        f.initial_mass,
        f.midplane,
        f.profile,
        &f.attrs,
    )
    .and_then(|_| {
        if f.midplane_extra.is_empty() {
            return Ok(());
        }
        let g = &f.midplane.grid;
        h5::append_group(
            &h5_path,
            "midplane_stress",
            [g.nz, g.nx],
            f.midplane_extra,
            f.extra_unit,
        )
    })
    .map_err(|e| anyhow::anyhow!("writing {}: {e}", h5_path.display()))
}

/// The shared tail, part 2: the case as run (`case.toml`), `summary.json`, and the
/// directory renamed into place.
pub(crate) fn commit_result(
    dir: AtomicDir,
    case_toml: String,
    summary: &Summary,
) -> Result<PathBuf> {
    std::fs::write(dir.path("case.toml"), case_toml)?;
    std::fs::write(
        dir.path("summary.json"),
        serde_json::to_string_pretty(summary)?,
    )?;
    dir.commit().context("committing the result directory")
}

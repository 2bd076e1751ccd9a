//! The particle CSV of an explicit scene (`particles.file`, also a `silo.packing`):
//! `x,y,z,vx,vy,vz,wx,wy,wz,diameter,density`, reduced units, one row per sphere. Read here,
//! with the case, so that the case can be checked against it (its speeds set the Hertzian
//! collision time) before a run.

use crate::dem::{Particles, V3};
use anyhow::{Context, Result, bail};
use std::path::Path;

pub const PARTICLE_COLUMNS: [&str; 11] = [
    "x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz", "diameter", "density",
];

/// Reads a particle CSV in reduced units; errors name the file, the row and the column.
pub fn read_particles_csv(path: &Path) -> Result<Particles> {
    read_particles_csv_in(path, None)
}

/// As [`read_particles_csv`], from SI columns (m, m/s, rad/s, m, kg/m³) when `si` is
/// given, converted into the case's reduced units.
pub fn read_particles_csv_in(path: &Path, si: Option<super::si::SiScale>) -> Result<Particles> {
    let mut rdr = csv::Reader::from_path(path)
        .with_context(|| format!("{}: cannot open particle file", path.display()))?;
    let headers = rdr
        .headers()
        .with_context(|| format!("{}: no header row", path.display()))?
        .clone();
    let mut col = [0usize; 11];
    for (k, name) in PARTICLE_COLUMNS.iter().enumerate() {
        col[k] = headers
            .iter()
            .position(|h| h.trim() == *name)
            .with_context(|| {
                format!(
                    "{}: missing column `{name}` (need {})",
                    path.display(),
                    PARTICLE_COLUMNS.join(",")
                )
            })?;
    }
    let mut p = Particles::default();
    for (row, rec) in rdr.records().enumerate() {
        let rec = rec.with_context(|| format!("{}: row {}", path.display(), row + 2))?;
        let mut v = [0.0f64; 11];
        for k in 0..11 {
            let s = rec.get(col[k]).unwrap_or("").trim();
            v[k] = s.parse().with_context(|| {
                format!(
                    "{}: row {}, column `{}`: `{s}` is not a number",
                    path.display(),
                    row + 2,
                    PARTICLE_COLUMNS[k]
                )
            })?;
            if !v[k].is_finite() {
                bail!(
                    "{}: row {}, column `{}`: `{s}` is not a finite number",
                    path.display(),
                    row + 2,
                    PARTICLE_COLUMNS[k]
                );
            }
        }
        if !(v[9] > 0.0 && v[10] > 0.0) {
            bail!(
                "{}: row {}: diameter and density must be positive",
                path.display(),
                row + 2
            );
        }
        if let Some(u) = si {
            for x in &mut v[0..3] {
                *x /= u.length_m;
            }
            for x in &mut v[3..6] {
                *x /= u.velocity_m_s();
            }
            for x in &mut v[6..9] {
                *x *= u.time_s();
            }
            v[9] /= u.length_m;
            v[10] /= u.density_kg_m3();
        }
        let mass = v[10] * std::f64::consts::PI / 6.0 * v[9].powi(3);
        p.push(
            row as u32,
            V3::new(v[0], v[1], v[2]),
            V3::new(v[3], v[4], v[5]),
            V3::new(v[6], v[7], v[8]),
            0.5 * v[9],
            mass,
        );
    }
    if p.is_empty() {
        bail!("{}: no particles", path.display());
    }
    Ok(p)
}

//! Result directories: what every backend writes and every reader (`report`, `gate`,
//! suites) reads.
//!
//! * `mod.rs`     — the shared tail: quantities, discharge and field CSVs, sums.
//! * `particles`  — the particle observable pipeline (native DEM and LIGGGHTS).
//! * `continuum`  — the continuum pipeline (native TFM and OpenFOAM): comparison grids and
//!   `write_continuum_result`.

pub mod continuum;
pub mod ladder;
pub mod particles;
pub mod shear;
pub mod summary;

/// The midplane stress columns every backend's `midplane_stress.csv` starts with (after
/// x_d, z_d; Pa), so that `compare` reads any two of them: the DEM's
/// (`particles::DEM_STRESS_COLUMNS`) and the continuum's (`continuum::STRESS_FIELDS`)
/// begin with these (checked by a test).
pub const SIGMA_COLUMNS: [&str; 6] = [
    "sigma_xx", "sigma_yy", "sigma_zz", "sigma_xy", "sigma_xz", "sigma_yz",
];

pub use summary::Summary;

use crate::analysis::discharge::{DischargeCurve, RateFit};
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
    /// `silo.packing`: the file the packing was read from instead of a fill, and its
    /// SHA-256 (the packing's provenance).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub packing_file: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub packing_sha256: Option<String>,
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
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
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
    write_field_csv_with(path, f, None)
}

/// `outlet_profile.csv`: [`write_field_csv`]'s columns and `vz_stderr` (sqrt(g d), the
/// batch-means standard error of v_z over the rate window; Figure 7b's error bars).
pub(crate) fn write_profile_csv(path: &Path, f: &SlabField, vz_stderr: &[f64]) -> Result<()> {
    write_field_csv_with(path, f, Some(vz_stderr))
}

fn write_field_csv_with(path: &Path, f: &SlabField, vz_stderr: Option<&[f64]>) -> Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
    let mut head = vec!["x_d", "z_d", "vx", "vy", "vz", "speed", "solid_fraction"];
    if vz_stderr.is_some() {
        head.push("vz_stderr");
    }
    w.write_record(&head)?;
    let (xs, zs, sp) = (f.grid.x_centres(), f.grid.z_centres(), f.speed());
    for (k, z) in zs.iter().enumerate() {
        for (i, x) in xs.iter().enumerate() {
            let b = k * f.grid.nx + i;
            let v = f.vel[b];
            let mut row: Vec<String> = [x, z, &v[0], &v[1], &v[2], &sp[b], &f.solid_fraction[b]]
                .map(|x| x.to_string())
                .to_vec();
            if let Some(e) = vz_stderr {
                row.push(e.get(b).copied().unwrap_or(f64::NAN).to_string());
            }
            w.write_record(&row)?;
        }
    }
    w.flush()?;
    Ok(())
}

/// `midplane_stress.csv`-style file: bin centres `x_d, z_d`, then one column per
/// `(name, values)` with one value per bin of `grid` (row-major). Shared by the particle
/// and continuum pipelines.
pub(crate) fn write_bin_columns_csv(
    path: &Path,
    grid: &crate::analysis::fields::SlabGrid,
    columns: &[(&str, &[f64])],
) -> Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("writing {}", path.display()))?;
    let mut head = vec!["x_d", "z_d"];
    head.extend(columns.iter().map(|(n, _)| *n));
    w.write_record(&head)?;
    let (xs, zs) = (grid.x_centres(), grid.z_centres());
    for (k, z) in zs.iter().enumerate() {
        for (i, x) in xs.iter().enumerate() {
            let b = k * grid.nx + i;
            let mut row = vec![x.to_string(), z.to_string()];
            row.extend(columns.iter().map(|(_, v)| v[b].to_string()));
            w.write_record(&row)?;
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
    /// Batch-means standard error of the profile's v_z per bin (`vz_stderr` column).
    pub profile_vz_stderr: &'a [f64],
    /// Extra midplane cell scalars (stresses, SI), written into `midplane.vti` and as the
    /// HDF5 group `midplane_stress`, each with the unit [`column_unit`] gives its name.
    pub midplane_extra: &'a [(&'a str, &'a [f64])],
    /// The fitted rate, written beside the fields as HDF5 root attributes.
    pub fit: &'a RateFit,
    /// The merged case as run, written as the root attribute `case_toml`.
    pub case_toml: &'a str,
    /// HDF5 root attributes (case, backend, case hash).
    pub attrs: [(&'a str, String); 3],
}

/// The SI unit of a midplane bin column (`midplane_stress.csv`, `/midplane_stress/*`),
/// from its name: one table for every backend's columns.
pub(crate) fn column_unit(name: &str) -> &'static str {
    let base = name.strip_suffix("_stderr").unwrap_or(name);
    match base {
        "pressure" | "frictional_pressure" => "Pa",
        "shear_viscosity" => "Pa s",
        "theta" => "m2/s2",
        "strain_rate" | "shear_rate" => "1/s",
        "coordination" | "solid_fraction" | "k_star" => "1",
        b if b.starts_with("sigma_") => "Pa",
        b if b.starts_with("gamma_dot_") => "1/s",
        _ => "unknown",
    }
}

/// The shared tail of both pipelines, part 1: `discharge.csv`, `midplane_velocity.csv`,
/// `outlet_profile.csv`, `midplane.vti` and `fields.h5` into the result directory.
pub(crate) fn write_discharge_files(dir: &AtomicDir, f: &DischargeFiles) -> Result<()> {
    write_discharge_csv(&dir.path("discharge.csv"), f.curve, f.initial_mass)?;
    write_field_csv(&dir.path("midplane_velocity.csv"), f.midplane)?;
    write_profile_csv(
        &dir.path("outlet_profile.csv"),
        f.profile,
        f.profile_vz_stderr,
    )?;
    dir.write(
        "midplane.vti",
        vtk::slab_field_vti_with(f.midplane, f.midplane_extra),
    )?;
    let mut attrs: Vec<(&str, h5::Attr)> = f
        .attrs
        .iter()
        .map(|(k, v)| (*k, h5::Attr::Text(v.clone())))
        .collect();
    attrs.extend([
        ("discharge_rate", h5::Attr::Number(f.fit.value)),
        ("discharge_rate_stderr", h5::Attr::Number(f.fit.stderr)),
        (
            "discharge_rate_unit",
            h5::Attr::Text("reference-particle masses per sqrt(d/g)".into()),
        ),
        ("rate_fit_t_start", h5::Attr::Number(f.fit.t_start)),
        ("rate_fit_t_end", h5::Attr::Number(f.fit.t_end)),
        ("case_toml", h5::Attr::Text(f.case_toml.to_owned())),
    ]);
    let stress: Vec<h5::Column> = f
        .midplane_extra
        .iter()
        .map(|(n, v)| (*n, column_unit(n), *v))
        .collect();
    let h5_path = dir.path("fields.h5");
    let bytes = h5::fields_file(&h5::Fields {
        curve: f.curve,
        initial_mass: f.initial_mass,
        midplane: f.midplane,
        profile: f.profile,
        profile_vz_stderr: f.profile_vz_stderr,
        attrs: &attrs,
        stress: &stress,
    })
    .map_err(|e| anyhow::anyhow!("writing {}: {e}", h5_path.display()))?;
    dir.write("fields.h5", bytes)?;
    Ok(())
}

/// No result is committed with a non-finite number where a number must be: the fitted
/// rate, its error, the fit window and the initial solid fraction.
fn check_finite_result(s: &Summary) -> Result<()> {
    let f = &s.rate_fit;
    let checks = [
        ("discharge_rate", s.discharge_rate.value),
        (
            "discharge_rate.stderr",
            s.discharge_rate.stderr.unwrap_or(0.0),
        ),
        ("discharge_rate_si", s.discharge_rate_si.value),
        ("rate_fit.t_start", f.t_start),
        ("rate_fit.t_end", f.t_end),
        ("solid_fraction_initial", s.solid_fraction_initial),
        ("beverloo", s.beverloo.value),
    ];
    if let Some((name, v)) = checks.iter().find(|(_, v)| !v.is_finite()) {
        anyhow::bail!(
            "{} ({}): the result's {name} is {v} (not finite), at t = {:.3} sqrt(d/g); no result written. Likely an unstable time step or a non-finite input: check the case with `silo-verify check`",
            s.case_source,
            s.backend,
            f.t_end
        );
    }
    Ok(())
}

/// The shared tail, part 2: the case as run (`case.toml`), `summary.json`, and the
/// directory renamed into place.
pub(crate) fn commit_result(
    dir: AtomicDir,
    case_toml: String,
    summary: &Summary,
) -> Result<PathBuf> {
    check_finite_result(summary)?;
    dir.write("case.toml", case_toml)?;
    dir.write("summary.json", serde_json::to_string_pretty(summary)?)?;
    crate::page::write_run_page(&dir.tmp)?;
    dir.commit().context("committing the result directory")
}

#[cfg(test)]
mod tests {
    use super::summary::{ContinuumSummary, SceneSummary};
    use super::*;

    #[test]
    fn every_stress_file_starts_with_the_shared_columns_and_the_pressure() {
        let dem = &particles::DEM_STRESS_COLUMNS;
        let tfm = &continuum::STRESS_FIELDS;
        assert_eq!(dem[..6], SIGMA_COLUMNS);
        assert_eq!(tfm[..6], SIGMA_COLUMNS);
        assert_eq!((dem[6], tfm[6]), ("pressure", "pressure"));
    }

    fn summary(rate: f64) -> Summary {
        Summary {
            case: "c".into(),
            description: String::new(),
            backend: "native-dem".into(),
            program_version: String::new(),
            case_hash: String::new(),
            case_source: "cases/c.toml".into(),
            command: String::new(),
            discharge_rate: Quantity::with_stderr(rate, 0.1, "particles/sqrt(d/g)"),
            discharge_rate_si: Quantity::with_stderr(rate, 0.1, "g/s"),
            beverloo: Quantity::exact(1.0, "particles/sqrt(d/g)"),
            beverloo_si: Quantity::exact(1.0, "g/s"),
            rate_fit: Default::default(),
            solid_fraction_initial: 0.6,
            discharge_time: 1.0,
            discharged_fraction: 0.5,
            steps: 1,
            threads: 1,
            wall_seconds: 1.0,
            warnings: Vec::new(),
            pooled_runs: Vec::new(),
            scene: SceneSummary::Continuum(ContinuumSummary::default()),
        }
    }

    #[test]
    fn a_non_finite_rate_commits_nothing() {
        let out = tempfile::tempdir().unwrap();
        let target = out.path().join("c").join("native-dem");
        let dir = AtomicDir::create(&target).unwrap();
        let e = commit_result(dir, String::new(), &summary(f64::NAN)).unwrap_err();
        assert!(format!("{e}").contains("discharge_rate is NaN"), "{e}");
        assert!(!target.exists());
        let dir = AtomicDir::create(&target).unwrap();
        commit_result(dir, String::new(), &summary(2.0)).unwrap();
        assert!(target.join("summary.json").is_file());
    }

    #[test]
    fn every_midplane_column_of_every_backend_has_a_unit() {
        for name in particles::DEM_STRESS_COLUMNS
            .iter()
            .chain(continuum::STRESS_FIELDS.iter())
        {
            assert_ne!(column_unit(name), "unknown", "{name}");
        }
        assert_eq!(column_unit("sigma_xy_stderr"), "Pa");
        assert_eq!(column_unit("gamma_dot_xz"), "1/s");
        assert_eq!(column_unit("shear_viscosity"), "Pa s");
    }

    #[test]
    fn a_second_lock_on_one_result_directory_fails_at_once() {
        let out = tempfile::tempdir().unwrap();
        let target = out.path().join("c").join("native-dem");
        let first = crate::output::ResultLock::acquire(&target).unwrap();
        let e = crate::output::ResultLock::acquire(&target)
            .err()
            .expect("second lock must fail");
        assert!(e.to_string().contains("another silo-verify run"), "{e}");
        drop(first);
        crate::output::ResultLock::acquire(&target).unwrap();
    }

    #[test]
    fn commit_replaces_a_previous_result_by_renames() {
        let out = tempfile::tempdir().unwrap();
        let target = out.path().join("r");
        for n in ["a", "b"] {
            let d = AtomicDir::create(&target).unwrap();
            d.write(n, n).unwrap();
            d.commit().unwrap();
        }
        assert!(target.join("b").is_file() && !target.join("a").exists());
        let leftovers: Vec<_> = std::fs::read_dir(out.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(leftovers.len(), 1, "{leftovers:?}");
    }
}

//! The continuum pipeline: every continuum backend (native TFM, OpenFOAM) samples its
//! cells onto the same comparison grids and writes `OUT/<case>/<backend>/` atomically
//! through [`write_continuum_result`], with the same file names and `summary.json` keys as
//! the particle backends, so `compare` reads both.

use super::summary::{ContinuumSummary, SceneSummary, Summary};
use super::{
    DischargeFiles, Quantity, add_sums, commit_result, write_bin_columns_csv, write_discharge_files,
};
use crate::analysis::discharge::{DischargeCurve, RateFit, beverloo_rate, fit_discharge_rate};
use crate::analysis::fields::SlabField;
use crate::analysis::fields::{CellSample, SlabGrid, SlabSums, sample_cell_scalar, sample_cells};
use crate::case::TfmCase;
use crate::options::RunOptions;
use crate::output::{AtomicDir, svg};
use anyhow::{Context, Result};
use std::path::PathBuf;

/// Names of the stress fields written on the midplane grid: the stress tensor and the
/// total solids pressure (Pa), the strain rate √(2 S:S) (1/s), the granular temperature Θ
/// (m²/s²), the total shear viscosity (Pa s) and the frictional part of the pressure (Pa):
/// the last three say which closure differs when two codes do.
pub const STRESS_FIELDS: [&str; 11] = [
    "sigma_xx",
    "sigma_yy",
    "sigma_zz",
    "sigma_xy",
    "sigma_xz",
    "sigma_yz",
    "pressure",
    "strain_rate",
    "theta",
    "shear_viscosity",
    "frictional_pressure",
];

/// One sampled frame of the continuum fields on the comparison grids.
pub struct Frame {
    /// Time, sqrt(d/g).
    pub time: f64,
    midplane: SlabSums,
    profile: SlabSums,
    stress: Vec<Vec<f64>>,
}

/// The comparison grids of a continuum case: the 2 d midplane slab and the outlet
/// profile slab (the DEM backends' grids, from the same `[output]` keys).
#[derive(Clone, Copy, Debug)]
pub struct ComparisonGrids {
    pub midplane: SlabGrid,
    pub profile: SlabGrid,
}

impl ComparisonGrids {
    pub fn for_case(case: &TfmCase) -> Self {
        let w = case.file.geometry.width;
        let mid = 0.5 * w[1];
        let out = &case.file.output;
        let midplane = SlabGrid::covering(
            (0.0, w[0]),
            out.bin,
            (0.0, case.file.geometry.height),
            out.bin,
            (mid - 0.5 * out.bin, mid + 0.5 * out.bin),
        );
        let pz = out.profile_height;
        let profile = SlabGrid::covering(
            (0.0, w[0]),
            out.profile_bin,
            (pz - 1.0, pz + 1.0),
            2.0,
            (mid - 1.0, mid + 1.0),
        );
        ComparisonGrids { midplane, profile }
    }

    /// Samples one instant of any continuum backend's cells (reduced units) and their
    /// stresses (`STRESS_FIELDS` order, one value per cell) onto the grids: the one
    /// sampler every continuum backend goes through.
    pub fn sample(&self, time: f64, cells: &[CellSample], stress: &[Vec<f64>]) -> Frame {
        Frame {
            time,
            midplane: sample_cells(self.midplane, cells),
            profile: sample_cells(self.profile, cells),
            stress: stress
                .iter()
                .map(|v| sample_cell_scalar(self.midplane, cells, v))
                .collect(),
        }
    }
}

/// A window-averaged solids speed above this many free-fall speeds marks a runaway.
pub const FREE_FALL_FACTOR: f64 = 2.0;
/// Bins below this solid fraction are not checked against free fall (dilute spray).
pub const RUNAWAY_MIN_FRACTION: f64 = 0.1;

/// What any continuum backend hands to [`write_continuum_result`]: the discharge events
/// and the sampled frames, in reduced units, and the run's bookkeeping.
pub struct ContinuumRun {
    /// Backend name (`native-tfm`, `openfoam`): the result directory's name.
    pub backend: String,
    /// The model the backend actually ran (OpenFOAM's nearest model where it has no
    /// equivalent; never the paper's name for a different model).
    pub model: String,
    /// (time in sqrt(d/g), particles crossing the orifice since the previous event).
    pub events: Vec<(f64, f64)>,
    pub frames: Vec<Frame>,
    /// Solids mass in the silo at t = 0, kg.
    pub initial_mass_kg: f64,
    pub simulated_seconds: f64,
    pub wall_seconds: f64,
    pub cells: usize,
    pub steps: u64,
    pub threads: usize,
    pub end_reason: String,
    pub warnings: Vec<String>,
    /// Backend-specific summary entries (caps, step statistics, mapping, logs).
    pub details: serde_json::Map<String, serde_json::Value>,
    /// The whole 3D field at the end of the run, written as `fields3d.vtr` (native TFM;
    /// OpenFOAM's own case directory holds its fields: open `case.foam`).
    pub fields3d: Option<Fields3d>,
}

/// A 3D cell field on a rectilinear grid: cell edges along x, y, z (d), the time
/// (sqrt(d/g)) and named cell arrays (name, components, values x-fastest).
pub struct Fields3d {
    pub edges: [Vec<f64>; 3],
    pub time: f64,
    pub arrays: Vec<(String, usize, Vec<f64>)>,
}

/// The entries of a `json!({...})` object, for `ContinuumRun::details`.
pub fn json_object(v: serde_json::Value) -> serde_json::Map<String, serde_json::Value> {
    match v {
        serde_json::Value::Object(m) => m,
        other => serde_json::Map::from_iter([("details".to_string(), other)]),
    }
}

/// Writes `OUT/<case>/<backend>/` atomically from any continuum backend's run: the rate
/// fit, the field averages over the rate window and every file, by one code path.
pub fn write_continuum_result(
    case: &TfmCase,
    opts: &RunOptions,
    run: ContinuumRun,
) -> Result<PathBuf> {
    let t_unit = case.time_unit();
    let v_unit = (case.file.material.gravity * case.d).sqrt();
    let m_p = case.particle_mass();
    let m0_p = run.initial_mass_kg / m_p;
    let curve = DischargeCurve::from_events(run.events.iter().copied());
    let fit = fit_discharge_rate(&curve, m0_p, case.rate_window())
        .map_err(|e| anyhow::anyhow!("{} ({}): {e}", case.source, run.backend))?;
    let avg = average_over_window(case, &run, &fit)?;
    let v_ref = orifice_velocity(case, fit.value);
    let mut warnings = case.warnings.clone();
    warnings.extend(run.warnings.iter().cloned());
    if run.end_reason == "max_time" {
        warnings.push(format!(
            "run ended at run.max_time = {} s with {:.3} of the mass discharged",
            case.file.run.max_time,
            curve.total() / m0_p
        ));
    }
    // the bed's top (fill height above the plate) to the bottom of the domain, in d
    let drop_d = case.file.initial.fill_height + case.file.geometry.below;
    if let Some((bin, speed, v_ff)) =
        avg.midplane
            .faster_than_free_fall(drop_d, FREE_FALL_FACTOR, RUNAWAY_MIN_FRACTION)
    {
        let gr = &avg.midplane.grid;
        let (x, z) = (gr.x_centres()[bin % gr.nx], gr.z_centres()[bin / gr.nx]);
        warnings.push(format!(
            "UNPHYSICAL: the solids at x = {x} d, z = {z} d (midplane, window average) move at {speed:.2} sqrt(g d), more than {FREE_FALL_FACTOR} times the free-fall speed {v_ff:.2} from the top of the bed to the bottom of the domain: the solver put energy in (a runaway), the rate is not a physical result"
        ));
    }
    let dir = AtomicDir::create(&opts.out.join(&case.name).join(&run.backend))?;
    let extra: Vec<(&str, &[f64])> = STRESS_FIELDS
        .iter()
        .zip(&avg.stress)
        .map(|(n, v)| (*n, v.as_slice()))
        .collect();
    let case_toml = toml::to_string(&case.file).unwrap_or_default();
    write_discharge_files(
        &dir,
        &DischargeFiles {
            curve: &curve,
            initial_mass: m0_p,
            midplane: &avg.midplane,
            profile: &avg.profile,
            profile_vz_stderr: &avg.profile_vz_stderr,
            midplane_extra: &extra,
            fit: &fit,
            case_toml: &case_toml,
            attrs: [
                ("case", case.name.clone()),
                ("backend", run.backend.clone()),
                ("case_hash", case.hash.clone()),
            ],
        },
    )?;
    write_rate_series(&dir, &curve, m_p, t_unit)?;
    if let Some(f) = &run.fields3d {
        dir.write(
            "fields3d.vtr",
            crate::output::vtk::rectilinear_vtr(&f.edges, f.time, &f.arrays),
        )?;
    }
    write_bin_columns_csv(&dir.path("midplane_stress.csv"), &avg.midplane.grid, &extra)?;
    // The published rate is shown only beside the backend that runs the paper's model.
    let paper = (run.backend == "native-tfm")
        .then(|| case.file.paper.as_ref().and_then(|p| p.discharge_rate_g_s))
        .flatten();
    write_plots(
        &dir,
        case,
        &run.backend,
        &run.model,
        paper,
        &curve,
        &fit,
        m_p,
        t_unit,
        &avg.profile,
        &avg.profile_vz_stderr,
        v_ref / v_unit,
    )?;
    let discharged = curve.total() / m0_p;
    let summary = continuum_summary(case, opts, run, fit, discharged, v_ref, paper, warnings);
    commit_result(dir, case_toml, &summary)
}

/// The fields averaged over the frames inside the rate window.
struct WindowAverages {
    midplane: SlabField,
    profile: SlabField,
    /// Batch-means standard error of the profile's v_z per bin, sqrt(g d).
    profile_vz_stderr: Vec<f64>,
    /// `STRESS_FIELDS` per midplane bin; NaN where no frame had a finite value.
    stress: Vec<Vec<f64>>,
}

fn average_over_window(
    case: &TfmCase,
    run: &ContinuumRun,
    fit: &RateFit,
) -> Result<WindowAverages> {
    let grids = ComparisonGrids::for_case(case);
    let mut mid_sum = SlabSums::new(grids.midplane);
    let mut prof_sum = SlabSums::new(grids.profile);
    let nb = grids.midplane.nx * grids.midplane.nz;
    let mut stress_sum = vec![vec![0.0; nb]; STRESS_FIELDS.len()];
    let mut stress_n = vec![vec![0usize; nb]; STRESS_FIELDS.len()];
    let window: Vec<&Frame> = run
        .frames
        .iter()
        .filter(|f| f.time >= fit.t_start && f.time <= fit.t_end)
        .collect();
    let mut frames_in = 0usize;
    for f in &window {
        add_sums(&mut mid_sum, &f.midplane);
        add_sums(&mut prof_sum, &f.profile);
        for ((acc, n), v) in stress_sum.iter_mut().zip(&mut stress_n).zip(&f.stress) {
            for b in 0..nb {
                if v[b].is_finite() {
                    acc[b] += v[b];
                    n[b] += 1;
                }
            }
        }
        frames_in += 1;
    }
    if frames_in == 0 {
        let t_unit = case.time_unit();
        anyhow::bail!(
            "{} ({}): no field sample falls in the rate window ({:.3}-{:.3} s); lower run.sample_interval",
            case.source,
            run.backend,
            fit.t_start * t_unit,
            fit.t_end * t_unit
        );
    }
    let stress = stress_sum
        .iter()
        .zip(&stress_n)
        .map(|(acc, n)| {
            acc.iter()
                .zip(n)
                .map(|(a, &k)| if k > 0 { a / k as f64 } else { f64::NAN })
                .collect()
        })
        .collect();
    let window_profiles: Vec<&SlabSums> = window.iter().map(|f| &f.profile).collect();
    Ok(WindowAverages {
        midplane: mid_sum.field(),
        profile: prof_sum.field(),
        profile_vz_stderr: crate::analysis::fields::batch_stderr_of_vz(
            &window_profiles,
            case.rate_window().blocks,
        ),
        stress,
    })
}

/// Figure 7c's v_ref: the mean outflow velocity through the orifice at the fitted rate
/// (particles per sqrt(d/g)) with the initial fill's bulk density, m/s.
fn orifice_velocity(case: &TfmCase, rate: f64) -> f64 {
    let (d, mat) = (case.d, &case.file.material);
    let orifice_area = (case.file.geometry.orifice * d).powi(2);
    rate * case.particle_mass()
        / case.time_unit()
        / (mat.density * case.file.initial.solid_fraction * orifice_area)
}

/// Beverloo's rate for the case, kg/s: c and k from the case (as for DEM), the bulk density
/// of the initial fill.
fn beverloo_kg_s(case: &TfmCase) -> Option<f64> {
    let (d, mat) = (case.d, &case.file.material);
    beverloo_rate(
        case.file.beverloo.c,
        case.file.beverloo.k,
        mat.density * case.file.initial.solid_fraction,
        mat.gravity,
        case.file.geometry.orifice * d,
        d,
    )
}

#[allow(clippy::too_many_arguments)]
fn continuum_summary(
    case: &TfmCase,
    opts: &RunOptions,
    run: ContinuumRun,
    fit: RateFit,
    discharged_fraction: f64,
    v_ref: f64,
    paper: Option<f64>,
    warnings: Vec<String>,
) -> Summary {
    let (m_p, t_unit) = (case.particle_mass(), case.time_unit());
    let rate_si = |r: f64| r * m_p * 1e3 / t_unit; // g/s
    let bev = beverloo_kg_s(case).unwrap_or(0.0);
    Summary {
        case: case.name.clone(),
        description: case.file.description.clone(),
        backend: run.backend.clone(),
        program_version: env!("CARGO_PKG_VERSION").into(),
        case_hash: case.hash.clone(),
        case_source: case.source.clone(),
        command: opts.command.clone(),
        discharge_rate: Quantity::with_stderr(fit.value, fit.stderr, "particles/sqrt(d/g)"),
        discharge_rate_si: Quantity::with_stderr(rate_si(fit.value), rate_si(fit.stderr), "g/s"),
        beverloo: Quantity::exact(bev / m_p * t_unit, "particles/sqrt(d/g)"),
        beverloo_si: Quantity::exact(bev * 1e3, "g/s"),
        rate_fit: fit,
        solid_fraction_initial: case.file.initial.solid_fraction,
        discharge_time: run.simulated_seconds / t_unit,
        discharged_fraction,
        steps: run.steps,
        threads: run.threads,
        wall_seconds: run.wall_seconds,
        warnings,
        pooled_runs: Vec::new(),
        scene: SceneSummary::Continuum(ContinuumSummary {
            model: run.model,
            paper_rate_si: paper,
            end_reason: run.end_reason,
            simulated_seconds: run.simulated_seconds,
            cells: run.cells,
            wall_seconds_per_simulated_second: run.wall_seconds / run.simulated_seconds.max(1e-12),
            v_ref: Quantity::exact(v_ref, "m/s"),
            details: run.details,
        }),
    }
}

/// Figure 7a: the discharge rate against time, from the cumulative curve over 0.02 s.
fn write_rate_series(dir: &AtomicDir, curve: &DischargeCurve, m_p: f64, t_unit: f64) -> Result<()> {
    let mut w = csv::Writer::from_path(dir.path("discharge_rate.csv"))
        .with_context(|| format!("writing {}", dir.path("discharge_rate.csv").display()))?;
    w.write_record(["time_s", "rate_g_s"])?;
    for (t, r) in rate_series(curve, m_p, t_unit) {
        w.write_record([t.to_string(), r.to_string()])?;
    }
    w.flush()?;
    Ok(())
}

fn rate_series(curve: &DischargeCurve, m_p: f64, t_unit: f64) -> Vec<(f64, f64)> {
    let h = 0.02 / t_unit;
    let t_end = curve.time.last().copied().unwrap_or(0.0);
    let mut out = Vec::new();
    let mut t = 0.0;
    while t + h <= t_end {
        let r = (curve.mass_at(t + h) - curve.mass_at(t)) / h;
        out.push(((t + 0.5 * h) * t_unit, r * m_p * 1e3 / t_unit));
        t += h;
    }
    out
}

#[allow(clippy::too_many_arguments)]
fn write_plots(
    dir: &AtomicDir,
    case: &TfmCase,
    backend: &str,
    model: &str,
    paper: Option<f64>,
    curve: &DischargeCurve,
    fit: &RateFit,
    m_p: f64,
    t_unit: f64,
    profile: &crate::analysis::fields::SlabField,
    profile_vz_stderr: &[f64],
    v_ref_reduced: f64,
) -> Result<()> {
    let series = rate_series(curve, m_p, t_unit);
    let (t, r): (Vec<f64>, Vec<f64>) = series.into_iter().unzip();
    let mut lines = vec![svg::Series {
        label: backend,
        x: &t,
        y: &r,
        dashed: false,
        err: &[],
    }];
    // the fitted rate over its window, its value and error in the legend
    let g_s = |r: f64| r * m_p * 1e3 / t_unit;
    let fit_label = format!(
        "fit {:.3} ± {:.3} g/s (window)",
        g_s(fit.value),
        g_s(fit.stderr)
    );
    let (fit_t, fit_r) = (
        [fit.t_start * t_unit, fit.t_end * t_unit],
        [g_s(fit.value); 2],
    );
    lines.push(svg::Series {
        label: &fit_label,
        x: &fit_t,
        y: &fit_r,
        dashed: true,
        err: &[],
    });
    let paper = paper.map(|p| [p, p]);
    let px = [0.0, t.last().copied().unwrap_or(1.0)];
    if let Some(p) = &paper {
        lines.push(svg::Series {
            label: "paper (Figure 7a)",
            x: &px,
            y: p,
            dashed: true,
            err: &[],
        });
    }
    dir.write(
        "discharge_rate.svg",
        svg::line_chart(
            &format!("{}: discharge rate ({backend}: {model})", case.name),
            "t (s)",
            "rate (g/s)",
            &lines,
        ),
    )?;
    let x = profile.grid.x_centres();
    let vz: Vec<f64> = profile.vel.iter().map(|v| v[2]).collect();
    let vn: Vec<f64> = vz.iter().map(|v| v / v_ref_reduced).collect();
    let vn_err: Vec<f64> = profile_vz_stderr
        .iter()
        .map(|e| e / v_ref_reduced)
        .collect();
    // one quantity per y axis: Figure 7b's v_z and Figure 7c's v_z / v_ref apart
    let label = format!("{backend}\n(± 1 stderr, batch means)");
    dir.write(
        "outlet_profile.svg",
        svg::line_chart(
            &format!("{}: v_z 2 d above the orifice (Figure 7b)", case.name),
            "x (d)",
            "v_z (sqrt(g d))",
            &[svg::Series {
                label: &label,
                x: &x,
                y: &vz,
                dashed: false,
                err: profile_vz_stderr,
            }],
        ),
    )?;
    dir.write(
        "outlet_profile_normalised.svg",
        svg::line_chart(
            &format!(
                "{}: v_z / v_ref 2 d above the orifice (Figure 7c), v_ref = rate / (rho_b A)",
                case.name
            ),
            "x (d)",
            "v_z / v_ref",
            &[svg::Series {
                label: &label,
                x: &x,
                y: &vn,
                dashed: false,
                err: &vn_err,
            }],
        ),
    )?;
    Ok(())
}

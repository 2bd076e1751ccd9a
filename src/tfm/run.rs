//! Running a two-fluid case and writing `OUT/<case>/native-tfm/` atomically, with the same
//! file names and `summary.json` keys as the particle backends, so `compare` reads both.

use super::case::TfmCase;
use super::grid::Grid;
use super::solver::{Solver, SolverError};
use crate::analysis::discharge::{DischargeCurve, beverloo_rate, fit_discharge_rate};
use crate::analysis::fields::{CellSample, SlabGrid, SlabSums, sample_cell_scalar, sample_cells};
use crate::output::{AtomicDir, h5, svg, vtk};
use crate::run::{Quantity, RunOptions, add_sums, write_discharge_csv, write_field_csv};
use anyhow::{Context, Result};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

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

/// σ = −P I + λ tr D I + 2 μ D (Pa) with its pressure and γ̇ = √(2 S:S), in
/// `STRESS_FIELDS` order, from a pressure (Pa), the second coefficient λ and shear
/// viscosity μ (Pa s) and the strain rate D (1/s, row-major).
pub fn total_stress(p: f64, lambda: f64, mu: f64, d: &[f64; 9]) -> [f64; 8] {
    let tr = d[0] + d[4] + d[8];
    let iso = -p + lambda * tr;
    let mu2 = 2.0 * mu;
    let dd: f64 = d.iter().map(|x| x * x).sum();
    [
        iso + mu2 * d[0],
        iso + mu2 * d[4],
        iso + mu2 * d[8],
        mu2 * d[1],
        mu2 * d[2],
        mu2 * d[5],
        p,
        (2.0 * (dd - tr * tr / 3.0).max(0.0)).sqrt(),
    ]
}

/// The initial volume fraction: `solid_fraction` in silo cells whose centre lies below the
/// fill height, empty elsewhere.
pub fn initial_fill(case: &TfmCase, grid: &Grid) -> Vec<f64> {
    let h = case.file.initial.fill_height * case.d;
    (0..grid.cells())
        .map(|c| {
            let z = grid.centre(2, grid.cell_ijk(c)[2]);
            if z > 0.0 && z < h {
                case.file.initial.solid_fraction
            } else {
                0.0
            }
        })
        .collect()
}

/// The solver for a case, at its initial state.
pub fn solver_for(case: &TfmCase) -> Solver {
    let grid = case.geometry().grid();
    let nu = initial_fill(case, &grid);
    let theta0 = case.file.initial.theta * case.d * case.file.material.gravity;
    Solver::new(grid, case.physics, case.numerics, nu, theta0)
}

fn cell_samples(s: &Solver, d: f64, v_unit: f64) -> Vec<CellSample> {
    let g = &s.grid;
    (0..g.cells())
        .map(|c| {
            let ijk = g.cell_ijk(c);
            let lo = [0, 1, 2].map(|a| g.face_pos(a, ijk[a]) / d);
            let hi = [0, 1, 2].map(|a| g.face_pos(a, ijk[a] + 1) / d);
            CellSample {
                lo,
                hi,
                solid_fraction: s.state.nu[c],
                vel: s.fields.velocity[c].map(|v| v / v_unit),
            }
        })
        .collect()
}

/// Total stress σ = −P I + λ tr D I + 2 μ D per cell (Pa), the pressure, and γ̇ = √(2 S:S).
fn cell_stresses(s: &Solver) -> Vec<Vec<f64>> {
    let f = &s.fields;
    let n = s.grid.cells();
    let mut out = vec![vec![0.0; n]; STRESS_FIELDS.len()];
    for c in 0..n {
        let sig = total_stress(f.pressure[c], f.lambda[c], f.viscosity[c], &f.strain[c]);
        for (o, v) in out.iter_mut().zip(sig) {
            o[c] = v;
        }
        out[8][c] = s.state.theta[c];
        out[9][c] = f.viscosity[c];
        out[10][c] = f.frictional_pressure[c];
    }
    out
}

#[derive(Serialize)]
struct Cap {
    name: &'static str,
    value: f64,
    unit: &'static str,
    source: &'static str,
    active_cells_last_step: Option<usize>,
}

#[derive(Serialize)]
struct MassBalance {
    initial_kg: f64,
    inside_kg: f64,
    left_bottom_kg: f64,
    relative_error: f64,
}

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
}

/// `summary.json` of a continuum run; the shared keys (case, backend, discharge_rate, ...)
/// are those of the particle backends, the backend's own entries are flattened in.
#[derive(Serialize)]
struct ContinuumSummary {
    case: String,
    description: String,
    backend: String,
    program_version: &'static str,
    case_hash: String,
    case_source: String,
    command: String,
    model: String,
    discharge_rate: Quantity,
    discharge_rate_si: Quantity,
    beverloo: Quantity,
    beverloo_si: Quantity,
    paper_rate_si: Option<f64>,
    rate_fit: crate::analysis::discharge::RateFit,
    solid_fraction_initial: f64,
    discharge_time: f64,
    discharged_fraction: f64,
    end_reason: String,
    simulated_seconds: f64,
    cells: usize,
    steps: u64,
    threads: usize,
    wall_seconds: f64,
    wall_seconds_per_simulated_second: f64,
    v_ref: Quantity,
    warnings: Vec<String>,
    #[serde(flatten)]
    details: serde_json::Map<String, serde_json::Value>,
}

/// The paper's steady rates (Figure 7a), g/s, for the summary and report: only for the
/// paper's geometry and a backend that runs the paper's model.
pub fn paper_rate(case: &TfmCase) -> Option<f64> {
    use super::case::FrictionKind::*;
    let paper_geometry =
        case.file.geometry.width == [18.0, 18.0] && case.file.geometry.orifice == 6.0;
    paper_geometry.then_some(match case.file.model.friction {
        Schaeffer => 7.75,
        SrivastavaSundaresan => 9.62,
        Css => 6.67,
        KineticOnly => return None,
    })
}

/// Runs a TFM case with the native solver; a solver failure leaves no result directory.
pub fn run_tfm_case(case: &TfmCase, opts: &RunOptions) -> Result<PathBuf> {
    let t_start = Instant::now();
    let mut s = solver_for(case);
    let d = case.d;
    let t_unit = case.time_unit();
    let v_unit = (case.file.material.gravity * d).sqrt();
    let m_p = case.particle_mass();
    let m0 = s.mass_inside();
    let grids = ComparisonGrids::for_case(case);
    let bar = crate::run::progress_bar(opts.quiet, &case.name);
    let run = &case.file.run;
    let mut events = Vec::new();
    let mut frames = Vec::new();
    let mut next_sample = 0.0;
    let mut last_mass = 0.0;
    let end_reason;
    loop {
        if s.state.time >= run.max_time {
            end_reason = "max_time";
            break;
        }
        if s.state.mass_through_orifice >= run.stop_fraction * m0 {
            end_reason = "stop_fraction";
            break;
        }
        s.step()
            .map_err(|e: SolverError| anyhow::anyhow!("{}: {e}", case.source))?;
        let dm = s.state.mass_through_orifice - last_mass;
        last_mass = s.state.mass_through_orifice;
        events.push((s.state.time / t_unit, dm / m_p));
        if s.state.time >= next_sample {
            next_sample += run.sample_interval;
            let cells = cell_samples(&s, d, v_unit);
            frames.push(grids.sample(s.state.time / t_unit, &cells, &cell_stresses(&s)));
            let frac = s.state.mass_through_orifice / m0;
            bar.set_position(
                (1000.0
                    * (frac / run.stop_fraction)
                        .max(s.state.time / run.max_time)
                        .min(1.0)) as u64,
            );
            bar.set_message(format!(
                "t={:.3} s discharged={:.3} dt={:.1e}",
                s.state.time, frac, s.dt
            ));
        }
    }
    bar.finish_and_clear();
    let wall = t_start.elapsed().as_secs_f64();
    let mut warnings = Vec::new();
    if s.stats.outer_unconverged_steps > 0 {
        warnings.push(format!(
            "{} of {} steps accepted with outer iterations between numerics.outer_tol and outer_accept",
            s.stats.outer_unconverged_steps, s.stats.steps
        ));
    }
    let inside = s.mass_inside();
    let n = &case.numerics;
    let caps = vec![
        Cap {
            name: "numerics.mu_max (frictional viscosity)",
            value: n.mu_max,
            unit: "Pa s",
            source: "MFIX: 1000 poise",
            active_cells_last_step: Some(s.stats.mu_capped_cells),
        },
        Cap {
            name: "numerics.theta_min (granular temperature floor)",
            value: n.theta_min,
            unit: "m2/s2",
            source: "this solver",
            active_cells_last_step: Some(s.stats.theta_floored_cells),
        },
        Cap {
            name: "numerics.g0_cap_fraction (g0 evaluated at most at this fraction of nu_max)",
            value: case.physics.material.g0_cap_fraction,
            unit: "1",
            source: "this solver (g0 diverges at nu_max)",
            active_cells_last_step: None,
        },
        Cap {
            name: "numerics.nu_void (empty-cell threshold)",
            value: n.nu_void,
            unit: "1",
            source: "this solver",
            active_cells_last_step: None,
        },
        Cap {
            name: "numerics.slip_floor (Coulomb wall friction linearisation)",
            value: n.slip_floor,
            unit: "m/s",
            source: "this solver",
            active_cells_last_step: None,
        },
    ];
    let details = serde_json::json!({
        "stats": s.stats.clone(),
        "caps": caps,
        "numerics": case.numerics,
        "physics": case.physics,
        "mass_balance": MassBalance {
            initial_kg: m0,
            inside_kg: inside,
            left_bottom_kg: s.state.mass_out,
            relative_error: (inside + s.state.mass_out - m0) / m0,
        },
    });
    let details = json_object(details);
    write_continuum_result(
        case,
        opts,
        ContinuumRun {
            backend: "native-tfm".into(),
            model: case.model_label(),
            events,
            frames,
            initial_mass_kg: m0,
            simulated_seconds: s.state.time,
            wall_seconds: wall,
            cells: s.grid.cells(),
            steps: s.stats.steps,
            threads: 1,
            end_reason: end_reason.into(),
            warnings,
            details,
        },
    )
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
    let d = case.d;
    let t_unit = case.time_unit();
    let v_unit = (case.file.material.gravity * d).sqrt();
    let m_p = case.particle_mass();
    let m0_p = run.initial_mass_kg / m_p;
    let grids = ComparisonGrids::for_case(case);
    let (grid, pgrid) = (grids.midplane, grids.profile);
    let curve = DischargeCurve::from_events(run.events);
    let fit = fit_discharge_rate(&curve, m0_p, case.rate_window())
        .map_err(|e| anyhow::anyhow!("{} ({}): {e}", case.source, run.backend))?;
    let mut mid_sum = SlabSums::new(grid);
    let mut prof_sum = SlabSums::new(pgrid);
    let nb = grid.nx * grid.nz;
    let mut stress_sum = vec![vec![0.0; nb]; STRESS_FIELDS.len()];
    let mut stress_n = vec![vec![0usize; nb]; STRESS_FIELDS.len()];
    let mut frames_in = 0usize;
    for f in run
        .frames
        .iter()
        .filter(|f| f.time >= fit.t_start && f.time <= fit.t_end)
    {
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
        anyhow::bail!(
            "{} ({}): no field sample falls in the rate window ({:.3}-{:.3} s); lower run.sample_interval",
            case.source,
            run.backend,
            fit.t_start * t_unit,
            fit.t_end * t_unit
        );
    }
    let stress_avg: Vec<Vec<f64>> = stress_sum
        .iter()
        .zip(&stress_n)
        .map(|(acc, n)| {
            acc.iter()
                .zip(n)
                .map(|(a, &k)| if k > 0 { a / k as f64 } else { f64::NAN })
                .collect()
        })
        .collect();
    let midplane = mid_sum.field();
    let profile = prof_sum.field();
    let rate_si = |r: f64| r * m_p * 1e3 / t_unit; // g/s
    let mat = &case.file.material;
    let nu0 = case.file.initial.solid_fraction;
    let bev = beverloo_rate(
        0.58,
        1.5,
        mat.density * nu0,
        mat.gravity,
        case.file.geometry.orifice * d,
        d,
    );
    let orifice_area = (case.file.geometry.orifice * d).powi(2);
    let v_ref = fit.value * m_p / t_unit / (mat.density * nu0 * orifice_area);
    let mut warnings = case.warnings.clone();
    warnings.extend(run.warnings);
    if run.end_reason == "max_time" {
        warnings.push(format!(
            "run ended at run.max_time = {} s with {:.3} of the mass discharged",
            case.file.run.max_time,
            curve.total() / m0_p
        ));
    }
    let dir = AtomicDir::create(&opts.out.join(&case.name).join(&run.backend))?;
    write_discharge_csv(&dir.path("discharge.csv"), &curve, m0_p)?;
    write_field_csv(&dir.path("midplane_velocity.csv"), &midplane)?;
    write_field_csv(&dir.path("outlet_profile.csv"), &profile)?;
    write_rate_series(&dir, &curve, m_p, t_unit)?;
    write_stress_csv(&dir, &midplane, &stress_avg)?;
    let extra: Vec<(&str, &[f64])> = STRESS_FIELDS
        .iter()
        .zip(&stress_avg)
        .map(|(n, v)| (*n, v.as_slice()))
        .collect();
    std::fs::write(
        dir.path("midplane.vti"),
        vtk::slab_field_vti_with(&midplane, &extra),
    )?;
    h5::write_fields(
        &dir.path("fields.h5"),
        &curve,
        m0_p,
        &midplane,
        &profile,
        &[
            ("case", case.name.clone()),
            ("backend", run.backend.clone()),
            ("case_hash", case.hash.clone()),
        ],
    )
    .and_then(|_| {
        h5::append_group(
            &dir.path("fields.h5"),
            "midplane_stress",
            [grid.nz, grid.nx],
            &extra,
            "Pa (strain_rate: 1/s, theta: m2/s2, shear_viscosity: Pa s)",
        )
    })
    .map_err(|e| anyhow::anyhow!("writing fields.h5: {e}"))?;
    let paper = (run.backend == "native-tfm")
        .then(|| paper_rate(case))
        .flatten();
    write_plots(
        &dir,
        case,
        &run.backend,
        &run.model,
        paper,
        &curve,
        m_p,
        t_unit,
        &profile,
        v_ref / v_unit,
    )?;
    std::fs::write(
        dir.path("case.toml"),
        toml::to_string(&case.file).unwrap_or_default(),
    )?;
    let summary = ContinuumSummary {
        case: case.name.clone(),
        description: case.file.description.clone(),
        backend: run.backend.clone(),
        program_version: env!("CARGO_PKG_VERSION"),
        case_hash: case.hash.clone(),
        case_source: case.source.clone(),
        command: opts.command.clone(),
        model: run.model.clone(),
        discharge_rate: Quantity {
            value: fit.value,
            stderr: Some(fit.stderr),
            unit: "particles/sqrt(d/g)".into(),
        },
        discharge_rate_si: Quantity {
            value: rate_si(fit.value),
            stderr: Some(rate_si(fit.stderr)),
            unit: "g/s".into(),
        },
        beverloo: Quantity {
            value: bev.unwrap_or(0.0) / m_p * t_unit,
            stderr: None,
            unit: "particles/sqrt(d/g)".into(),
        },
        beverloo_si: Quantity {
            value: bev.unwrap_or(0.0) * 1e3,
            stderr: None,
            unit: "g/s".into(),
        },
        paper_rate_si: paper,
        rate_fit: fit,
        solid_fraction_initial: nu0,
        discharge_time: run.simulated_seconds / t_unit,
        discharged_fraction: curve.total() / m0_p,
        end_reason: run.end_reason,
        simulated_seconds: run.simulated_seconds,
        cells: run.cells,
        steps: run.steps,
        threads: run.threads,
        wall_seconds: run.wall_seconds,
        wall_seconds_per_simulated_second: run.wall_seconds / run.simulated_seconds.max(1e-12),
        v_ref: Quantity {
            value: v_ref,
            stderr: None,
            unit: "m/s".into(),
        },
        warnings,
        details: run.details,
    };
    std::fs::write(
        dir.path("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    dir.commit().context("committing the result directory")
}

/// Figure 7a: the discharge rate against time, from the cumulative curve over 0.02 s.
fn write_rate_series(dir: &AtomicDir, curve: &DischargeCurve, m_p: f64, t_unit: f64) -> Result<()> {
    let mut w = csv::Writer::from_path(dir.path("discharge_rate.csv"))?;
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

fn write_stress_csv(
    dir: &AtomicDir,
    f: &crate::analysis::fields::SlabField,
    stress: &[Vec<f64>],
) -> Result<()> {
    let mut w = csv::Writer::from_path(dir.path("midplane_stress.csv"))?;
    let mut head = vec!["x_d", "z_d"];
    head.extend(STRESS_FIELDS);
    w.write_record(&head)?;
    let (xs, zs) = (f.grid.x_centres(), f.grid.z_centres());
    for (k, z) in zs.iter().enumerate() {
        for (i, x) in xs.iter().enumerate() {
            let b = k * f.grid.nx + i;
            let mut row = vec![x.to_string(), z.to_string()];
            row.extend(stress.iter().map(|v| v[b].to_string()));
            w.write_record(&row)?;
        }
    }
    w.flush()?;
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn write_plots(
    dir: &AtomicDir,
    case: &TfmCase,
    backend: &str,
    model: &str,
    paper: Option<f64>,
    curve: &DischargeCurve,
    m_p: f64,
    t_unit: f64,
    profile: &crate::analysis::fields::SlabField,
    v_ref_reduced: f64,
) -> Result<()> {
    let series = rate_series(curve, m_p, t_unit);
    let (t, r): (Vec<f64>, Vec<f64>) = series.into_iter().unzip();
    let mut lines = vec![svg::Series {
        label: backend,
        x: &t,
        y: &r,
        dashed: false,
    }];
    let paper = paper.map(|p| [p, p]);
    let px = [0.0, t.last().copied().unwrap_or(1.0)];
    if let Some(p) = &paper {
        lines.push(svg::Series {
            label: "paper (Figure 7a)",
            x: &px,
            y: p,
            dashed: true,
        });
    }
    std::fs::write(
        dir.path("discharge_rate.svg"),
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
    std::fs::write(
        dir.path("outlet_profile.svg"),
        svg::line_chart(
            &format!(
                "{}: v_z 2 d above the orifice (Figure 7b) and v_z / v_ref (Figure 7c)",
                case.name
            ),
            "x (d)",
            "v_z (sqrt(g d)); v_z / v_ref",
            &[
                svg::Series {
                    label: "v_z",
                    x: &x,
                    y: &vz,
                    dashed: false,
                },
                svg::Series {
                    label: "v_z / v_ref",
                    x: &x,
                    y: &vn,
                    dashed: true,
                },
            ],
        ),
    )?;
    Ok(())
}

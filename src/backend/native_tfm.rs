//! The native two-fluid backend: runs the solver on a case and hands its events and
//! sampled frames to `result::continuum::write_continuum_result`.

use crate::analysis::fields::CellSample;
use crate::analysis::ladder::{BoxSample, CouetteCore, in_couette_core};
use crate::analysis::stress::total_stress;
use crate::case::TfmCase;
use crate::case::tfm::CouetteStart;
use crate::options::RunOptions;
use crate::result::continuum::{
    ComparisonGrids, ContinuumRun, STRESS_FIELDS, json_object, write_continuum_result,
};
use crate::tfm::friction::FrictionalModel;
use crate::tfm::grid::Grid;
use crate::tfm::solver::{Solver, SolverError};
use anyhow::Result;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// The initial volume fraction: `solid_fraction` times the part of each silo cell (above
/// the plate) that lies below the fill height, so a free surface inside a cell leaves that
/// cell partly filled (a fill height on a cell face, as in every paper case, fills whole
/// cells).
pub fn initial_fill(case: &TfmCase, grid: &Grid) -> Vec<f64> {
    let h = case.file.initial.fill_height * case.d;
    (0..grid.cells())
        .map(|c| {
            let k = grid.cell_ijk(c)[2];
            let (lo, hi) = (grid.face_pos(2, k), grid.face_pos(2, k + 1));
            if grid.centre(2, k) <= 0.0 {
                return 0.0;
            }
            let filled = ((h - lo) / (hi - lo)).clamp(0.0, 1.0);
            case.file.initial.solid_fraction * filled
        })
        .collect()
}

/// The solver for a case with its frictional model `model` (the case's, as its concrete
/// type), at its initial state.
pub fn solver_for<F: FrictionalModel>(case: &TfmCase, model: F) -> Solver<F> {
    let grid = case.geometry().grid();
    let nu = initial_fill(case, &grid);
    let theta0 = case.file.initial.theta * case.d * case.file.material.gravity;
    Solver::new(
        grid,
        case.physics.with_model(model),
        case.numerics,
        nu,
        theta0,
    )
}

fn cell_samples<F: FrictionalModel>(s: &Solver<F>, d: f64, v_unit: f64) -> Vec<CellSample> {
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
fn cell_stresses<F: FrictionalModel>(s: &Solver<F>) -> Vec<Vec<f64>> {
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

/// Runs a TFM case with the native solver; a solver failure leaves no result directory.
pub fn run_tfm_case(case: &TfmCase, opts: &RunOptions) -> Result<PathBuf> {
    if case.is_box() {
        return crate::with_frictional_model!(case.physics.friction, |m| run_box(case, opts, m));
    }
    crate::with_frictional_model!(case.physics.friction, |m| run_with_model(case, opts, m))
}

/// Layers of a box's grid.
fn s_layers(case: &TfmCase) -> usize {
    (case.file.geometry.height / case.file.geometry.dz).round() as usize
}

/// The box sample of the solver's state (SI; `analysis::ladder::BoxSample`).
/// `bed_top`: the top of the bed's interior (the fill height less one layer), m.
fn box_sample<F: FrictionalModel>(s: &Solver<F>, bed_top: f64, mid: usize) -> BoxSample {
    let g = &s.grid;
    let (mut th, mut w) = (0.0, 0.0);
    for c in 0..g.cells() {
        let v = s.state.nu[c] * g.volume(g.cell_ijk(c));
        th += v * s.state.theta[c];
        w += v;
    }
    let layer = g.n[0] * g.n[1];
    let bottom_pressure = s.fields.pressure[..layer].iter().sum::<f64>() / layer as f64;
    let bottom_nu = s.state.nu[..layer].iter().sum::<f64>() / layer as f64;
    let at = |k: usize| k * layer..(k + 1) * layer;
    let mid_pressure = s.fields.pressure[at(mid)].iter().sum::<f64>() / layer as f64;
    let mid_nu = s.state.nu[at(mid)].iter().sum::<f64>() / layer as f64;
    // (none in a one-layer box: the Couette rung)
    let mass_between = s
        .state
        .nu
        .get(layer..mid * layer)
        .map_or(0.0, |v| v.iter().sum::<f64>())
        * g.volume([0, 0, 0])
        * s.physics.material.rho_s;
    let max_speed = (0..g.cells())
        .filter(|&c| g.face_pos(2, g.cell_ijk(c)[2] + 1) <= bed_top * (1.0 + 1e-12))
        .map(|c| {
            let v = s.fields.velocity[c];
            (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
        })
        .fold(0.0, f64::max);
    BoxSample {
        time: s.state.time,
        theta_mean: if w > 0.0 { th / w } else { 0.0 },
        bottom_pressure,
        bottom_nu,
        mid_pressure,
        mid_nu,
        mass_between,
        max_speed,
        mass: s.mass_inside(),
        couette: couette_core(s),
    }
}

/// The core of a plane Couette box: means over the cells whose centres lie in the middle
/// half of the gap (`analysis::ladder::CouetteCore`); None without sliding walls.
fn couette_core<F: FrictionalModel>(s: &Solver<F>) -> Option<CouetteCore> {
    s.physics.moving_walls?;
    let g = &s.grid;
    let w = g.n[1] as f64 * g.dy;
    let core: Vec<usize> = (0..g.cells())
        .filter(|&c| in_couette_core(g.centre(1, g.cell_ijk(c)[1]), w))
        .collect();
    let k = core.len() as f64;
    let mean = |f: &dyn Fn(usize) -> f64| core.iter().map(|&c| f(c)).sum::<f64>() / k;
    let (nu, fl) = (&s.state.nu, &s.fields);
    // ∂u/∂y + ∂v/∂x = 2 D_xy
    let rate = |c: usize| 2.0 * fl.strain[c][1];
    Some(CouetteCore {
        nu: mean(&|c| nu[c]),
        shear_rate: mean(&rate),
        theta: mean(&|c| nu[c] * s.state.theta[c]) / mean(&|c| nu[c]),
        shear_stress: Some(mean(&|c| fl.viscosity[c] * rate(c))),
        pressure: mean(&|c| fl.pressure[c]),
    })
}

/// The plane Couette start: u = γ̇ (y − W/2) on every x-face, γ̇ = 2U/W (the walls slide at
/// ∓U), so the run starts on the steady velocity profile and only Θ has to settle
/// (`couette.start = "linear"`); from rest (`"rest"`) the walls drag the bed up to it.
fn start_couette_profile<F: FrictionalModel>(s: &mut Solver<F>, start: CouetteStart) {
    let Some(mw) = s.physics.moving_walls else {
        return;
    };
    if start == CouetteStart::Rest {
        return;
    }
    let g = &s.grid;
    let w = g.n[1] as f64 * g.dy;
    let rate = 2.0 * mw.speed / w;
    for f in 0..g.faces(0) {
        let y = g.centre(1, g.face_ijk(0, f)[1]);
        s.state.vel[0][f] = rate * (y - 0.5 * w);
    }
    s.update_fields();
}

/// A `tfm-box` ladder rung: the box filled to `initial.fill_height` at
/// `initial.solid_fraction`, run to `run.max_time`, sampled every `run.sample_interval`.
fn run_box<F: FrictionalModel>(case: &TfmCase, opts: &RunOptions, model: F) -> Result<PathBuf> {
    let t_start = Instant::now();
    let grid = case.box_geometry().grid();
    let fill = case.file.initial.fill_height * case.d;
    let nu: Vec<f64> = (0..grid.cells())
        .map(|c| {
            if grid.centre(2, grid.cell_ijk(c)[2]) < fill {
                case.file.initial.solid_fraction
            } else {
                0.0
            }
        })
        .collect();
    let dz = case.file.geometry.dz * case.d;
    let bed_top = (fill - dz).max(dz);
    let mid = crate::result::ladder::mid_layer(case).min(s_layers(case) - 1);
    let mut s = Solver::new(
        grid,
        case.physics.with_model(model),
        case.numerics,
        nu,
        crate::result::ladder::theta0_si(case),
    );
    if let Some(c) = &case.file.couette {
        start_couette_profile(&mut s, c.start);
    }
    let run = &case.file.run;
    let mut bar = crate::output::progress::progress_bar(opts.quiet, &case.name);
    let mut history = vec![box_sample(&s, bed_top, mid)];
    let mut next = run.sample_interval;
    while s.state.time < run.max_time * (1.0 - 1e-12) {
        s.step()
            .map_err(|e: SolverError| anyhow::anyhow!("{}: {e}", case.source))?;
        if s.state.time >= next * (1.0 - 1e-12) {
            next += run.sample_interval;
            history.push(box_sample(&s, bed_top, mid));
            bar.set_position((1000.0 * (s.state.time / run.max_time).min(1.0)) as u64);
            bar.set_message(format!("t={:.4} s dt={:.1e}", s.state.time, s.dt));
        }
    }
    if history.last().is_some_and(|h| h.time < s.state.time) {
        history.push(box_sample(&s, bed_top, mid));
    }
    bar.finish_and_clear();
    let details = json_object(serde_json::json!({
        "stats": s.stats.clone(),
        "numerics": case.numerics,
        "physics": case.physics,
    }));
    crate::result::ladder::write_box_result(
        case,
        opts,
        crate::result::ladder::BoxRun {
            backend: "native-tfm".into(),
            model: case.model_label(),
            material: case.physics.material,
            history,
            wall_seconds: t_start.elapsed().as_secs_f64(),
            cells: s.grid.cells(),
            steps: s.stats.steps,
            warnings: Vec::new(),
            details,
            analytic: Default::default(),
        },
    )
}

fn run_with_model<F: FrictionalModel>(
    case: &TfmCase,
    opts: &RunOptions,
    model: F,
) -> Result<PathBuf> {
    let t_start = Instant::now();
    let mut s = solver_for(case, model);
    let d = case.d;
    let t_unit = case.time_unit();
    let v_unit = (case.file.material.gravity * d).sqrt();
    let m_p = case.particle_mass();
    let m0 = s.mass_inside();
    let grids = ComparisonGrids::for_case(case);
    let mut bar = crate::output::progress::progress_bar(opts.quiet, &case.name);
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
            fields3d: Some(final_fields3d(&s, d, v_unit, t_unit)),
        },
    )
}

/// The solver's final state on its grid for `fields3d.vtr`: ν, the cell-centre solids
/// velocity (sqrt(g d)), Θ (m²/s²) and the solids pressure (Pa).
fn final_fields3d<F: FrictionalModel>(
    s: &Solver<F>,
    d: f64,
    v_unit: f64,
    t_unit: f64,
) -> crate::result::continuum::Fields3d {
    let g = &s.grid;
    let edges = [0, 1, 2].map(|a| (0..=g.n[a]).map(|k| g.face_pos(a, k) / d).collect());
    let vel: Vec<f64> = s
        .fields
        .velocity
        .iter()
        .flat_map(|v| v.map(|x| x / v_unit))
        .collect();
    crate::result::continuum::Fields3d {
        edges,
        time: s.state.time / t_unit,
        arrays: vec![
            ("solid_fraction".into(), 1, s.state.nu.clone()),
            ("velocity".into(), 3, vel),
            ("theta_m2_s2".into(), 1, s.state.theta.clone()),
            ("pressure_pa".into(), 1, s.fields.pressure.clone()),
        ],
    }
}

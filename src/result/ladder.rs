//! The result of a `tfm-box` ladder rung, from any continuum backend: the history through
//! `analysis::ladder` against the analytic answer, written as `summary.json` (the rung's
//! quantities, provenance) and `history.csv`, committed atomically like every result.

use crate::analysis::ladder::{self, BoxSample, RungQuantity};
use crate::case::TfmCase;
use crate::case::tfm::Rung;
use crate::options::RunOptions;
use crate::output::AtomicDir;
use crate::tfm::closures::Material;
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What a backend hands to [`write_box_result`].
pub struct BoxRun {
    pub backend: String,
    /// The model the backend ran (its g0 and closures named).
    pub model: String,
    /// The material as the backend evaluates it (its g0), for the analytic answer.
    pub material: Material,
    pub history: Vec<BoxSample>,
    pub wall_seconds: f64,
    pub cells: usize,
    pub steps: u64,
    pub warnings: Vec<String>,
    pub details: serde_json::Map<String, serde_json::Value>,
    /// Analytic answers with terms of the backend's own model that the native closures do
    /// not have (default: the native closures with `material`).
    pub analytic: BackendAnalytic,
}

/// A backend's local equilibrium of simple shear at (ν, γ̇).
pub type ShearEquilibriumFn = Box<dyn Fn(f64, f64) -> ladder::ShearEquilibrium>;

/// A backend's own analytic answers, where its model differs from the native closures
/// evaluated with its material (OpenFOAM: the gas drag on Θ, its viscosity model).
#[derive(Default)]
pub struct BackendAnalytic {
    /// Θ(t) of the cooling rung, m²/s² (None: Haff's law with `material`).
    pub cooling: Option<Box<dyn Fn(f64) -> f64>>,
    /// The Couette rung's local equilibrium, (ν, γ̇ 1/s) → Θ, τ_xy, P (None:
    /// [`shear_equilibrium`] with `material`).
    pub shear: Option<ShearEquilibriumFn>,
}

/// `summary.json` of a ladder rung.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LadderSummary {
    pub case: String,
    pub description: String,
    pub backend: String,
    pub program_version: String,
    pub case_hash: String,
    pub case_source: String,
    pub command: String,
    pub model: String,
    pub rung: Rung,
    pub rung_number: u32,
    pub quantities: Vec<RungQuantity>,
    /// Every quantity within its tolerance.
    pub pass: bool,
    pub simulated_seconds: f64,
    pub wall_seconds: f64,
    pub cells: usize,
    pub steps: u64,
    pub warnings: Vec<String>,
    #[serde(default)]
    pub details: serde_json::Map<String, serde_json::Value>,
}

impl LadderSummary {
    pub fn read(dir: &Path) -> Result<LadderSummary> {
        let p = dir.join("summary.json");
        let t = std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
        serde_json::from_str(&t).with_context(|| format!("{}: not a ladder summary", p.display()))
    }
}

/// The rung's quantities for a case's history, with the backend's material.
pub fn rung_quantities(case: &TfmCase, m: &Material, history: &[BoxSample]) -> Vec<RungQuantity> {
    rung_quantities_with(case, m, history, &BackendAnalytic::default())
}

/// [`rung_quantities`] with a backend's own analytic answers where it has them.
pub fn rung_quantities_with(
    case: &TfmCase,
    m: &Material,
    history: &[BoxSample],
    analytic: &BackendAnalytic,
) -> Vec<RungQuantity> {
    let l = case
        .file
        .ladder
        .as_ref()
        .expect("validated tfm-box has [ladder]");
    let f = &case.file;
    let d = case.d;
    match l.rung {
        Rung::HomogeneousCooling => {
            let (nu0, theta0) = (f.initial.solid_fraction, theta0_si(case));
            ladder::homogeneous_cooling(
                |t| match &analytic.cooling {
                    Some(theta) => theta(t),
                    None => crate::tfm::closures::haff_temperature(m, nu0, theta0, t),
                },
                theta0,
                history,
                l.tolerance,
            )
        }
        Rung::PlaneCouette => {
            let c = f
                .couette
                .as_ref()
                .expect("validated plane-couette has [couette]");
            let nominal = 2.0 * c.wall_speed / (f.geometry.width[1] * d);
            ladder::plane_couette(
                |nu, rate| match &analytic.shear {
                    Some(eq) => eq(nu, rate),
                    None => shear_equilibrium(case, m, nu, rate),
                },
                nominal,
                f.initial.solid_fraction,
                history,
                l.tolerance,
            )
        }
        Rung::ColumnAtRest => ladder::column_at_rest(
            f.material.density,
            f.material.gravity,
            f.geometry.width[0] * f.geometry.width[1] * d * d,
            f.geometry.dz * d,
            history,
            l.tolerance,
            1e-4,
        ),
    }
}

/// Local equilibrium of simple shear u = γ̇ y at (ν, γ̇ 1/s) with the case's model and the
/// backend's material: Θ from production = dissipation (`closures::algebraic_temperature`,
/// which is the transport equation's balance when ∇·v = 0; Θ = 0 for a model without
/// granular energy), then τ_xy = μ γ̇ and P from the cell stress the solver assembles.
pub fn shear_equilibrium(
    case: &TfmCase,
    m: &Material,
    nu: f64,
    rate: f64,
) -> ladder::ShearEquilibrium {
    use crate::tfm::friction::StrainRate;
    use crate::tfm::solver::{ThetaModel, cell_stress};
    // D = (∇v + ∇vᵀ)/2 of u = γ̇ y: D_xy = D_yx = γ̇/2
    let mut strain = [0.0; 9];
    strain[1] = 0.5 * rate;
    strain[3] = 0.5 * rate;
    let dd: f64 = strain.iter().map(|x| x * x).sum();
    let theta = match case.physics.theta_model {
        ThetaModel::None => 0.0,
        _ => crate::tfm::closures::algebraic_temperature(m, nu, 0.0, dd),
    };
    let mu_max = case.numerics.mu_max;
    let rate_inv = StrainRate::of_strain_tensor(&strain);
    let cs = crate::with_frictional_model!(case.physics.friction, |f| cell_stress(
        m, &f, nu, theta, rate_inv, mu_max
    ));
    ladder::ShearEquilibrium {
        theta,
        shear_stress: cs.viscosity * rate,
        pressure: cs.pressure,
    }
}

/// The middle layer of a box's fill (`analysis::ladder::BoxSample::mid_pressure`).
pub fn mid_layer(case: &TfmCase) -> usize {
    let g = &case.file.geometry;
    ((case.file.initial.fill_height / g.dz).round() as usize / 2).max(1)
}

/// Θ0 in m²/s² of a box: `initial.theta` is in units of d g, and without gravity in
/// units of d × 1 m/s² (so a gravity-free box still reads Θ0 from the same key).
pub fn theta0_si(case: &TfmCase) -> f64 {
    let g = case.file.material.gravity;
    case.file.initial.theta * case.d * if g > 0.0 { g } else { 1.0 }
}

/// Reads a rung's `history.csv` back (the columns `write_box_result` writes; the Couette
/// core's when present, its shear stress empty where the code has none).
pub fn read_history(path: &Path) -> Result<Vec<BoxSample>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let couette = lines
        .next()
        .is_some_and(|h| h.contains("core_shear_rate_1_s"));
    lines
        .enumerate()
        .map(|(i, line)| {
            let v: Vec<Option<f64>> = line.split(',').map(|x| x.parse().ok()).collect();
            let at = |k: usize| -> Result<f64> {
                v.get(k).copied().flatten().with_context(|| {
                    format!(
                        "{}: row {}, column {}: not a number",
                        path.display(),
                        i + 2,
                        k + 1
                    )
                })
            };
            Ok(BoxSample {
                time: at(0)?,
                theta_mean: at(1)?,
                bottom_pressure: at(2)?,
                bottom_nu: at(3)?,
                mid_pressure: at(4)?,
                mid_nu: at(5)?,
                mass_between: at(6)?,
                max_speed: at(7)?,
                mass: at(8)?,
                couette: match (couette, at(9)) {
                    (true, Ok(nu)) => Some(ladder::CouetteCore {
                        nu,
                        shear_rate: at(10)?,
                        theta: at(11)?,
                        shear_stress: v.get(12).copied().flatten(),
                        pressure: at(13)?,
                    }),
                    _ => None,
                },
            })
        })
        .collect()
}

/// Writes `OUT/<case>/<backend>/` for a rung: `summary.json`, `history.csv`, `case.toml`.
pub fn write_box_result(case: &TfmCase, opts: &RunOptions, run: BoxRun) -> Result<PathBuf> {
    let l = case
        .file
        .ladder
        .as_ref()
        .expect("validated tfm-box has [ladder]");
    let quantities = rung_quantities_with(case, &run.material, &run.history, &run.analytic);
    let pass = quantities.iter().all(|q| q.pass);
    let summary = LadderSummary {
        case: case.name.clone(),
        description: case.file.description.clone(),
        backend: run.backend.clone(),
        program_version: env!("CARGO_PKG_VERSION").into(),
        case_hash: case.hash.clone(),
        case_source: case.source.clone(),
        command: opts.command.clone(),
        model: run.model,
        rung: l.rung,
        rung_number: l.number,
        quantities,
        pass,
        simulated_seconds: run.history.last().map_or(0.0, |s| s.time),
        wall_seconds: run.wall_seconds,
        cells: run.cells,
        steps: run.steps,
        warnings: run.warnings,
        details: run.details,
    };
    let dir = AtomicDir::create(&opts.out.join(&case.name).join(&run.backend))?;
    let mut csv = String::from(
        "time_s,theta_mean_m2_s2,bottom_pressure_pa,bottom_nu,mid_pressure_pa,mid_nu,mass_between_kg,max_speed_m_s,mass_kg\n",
    );
    for s in &run.history {
        csv += &format!(
            "{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e}\n",
            s.time,
            s.theta_mean,
            s.bottom_pressure,
            s.bottom_nu,
            s.mid_pressure,
            s.mid_nu,
            s.mass_between,
            s.max_speed,
            s.mass
        );
    }
    // the Couette rung's core, in further columns (absent from the other rungs' files)
    if run.history.iter().any(|s| s.couette.is_some()) {
        let mut lines: Vec<String> = csv.lines().map(str::to_string).collect();
        lines[0] +=
            ",core_nu,core_shear_rate_1_s,core_theta_m2_s2,core_shear_stress_pa,core_pressure_pa";
        for (line, s) in lines[1..].iter_mut().zip(&run.history) {
            if let Some(c) = s.couette {
                let tau = c.shear_stress.map_or(String::new(), |t| format!("{t:e}"));
                *line += &format!(
                    ",{:e},{:e},{:e},{tau},{:e}",
                    c.nu, c.shear_rate, c.theta, c.pressure
                );
            } else {
                *line += ",,,,,";
            }
        }
        csv = lines.join("\n") + "\n";
    }
    dir.write("history.csv", csv)?;
    dir.write("case.toml", toml::to_string(&case.file).unwrap_or_default())?;
    dir.write(
        "summary.json",
        serde_json::to_string_pretty(&summary)? + "\n",
    )?;
    Ok(dir.commit()?)
}

//! OpenFOAM v1912 `twoPhaseEulerFoam` on the continuum ladder's closed boxes: homogeneous
//! cooling (rung 1), plane Couette flow (rung 2) and the column at rest (rung 3). Writes
//! the box as one blockMesh block (walls with Johnson-Jackson conditions and a slip top; or,
//! for Couette, cyclic x, sliding no-slip y walls with zero-gradient Θ and an `empty` z),
//! runs the solver to `run.max_time` as a supervised child process, reads every written
//! time and hands the history to the same ladder analysis as the native solver
//! (`result::ladder`), judged against the analytic answer with OpenFOAM's own closures.
//!
//! OpenFOAM's forms used for the analytic answers (read in OpenFOAM-v1912's
//! `kineticTheoryModels`, not copied): the granular-energy equation of
//! `kineticTheoryModel.C` with production `tau && grad(U)`, `tau = ρ (2 ν_t D + …)` and the
//! *kinetic* ν_t of the `viscosityModel` (friction is added after the Θ solve), dissipation
//! `12 (1 − e²) α² ρ g0 √Θ Θ / (d √π)` (the native form) and the drag term `3 K Θ` (K of
//! GidaspowErgunWenYu at zero slip, Ergun's branch: 150 α² μ_g/((1 − α) d²); with air it
//! is 2.5 % of the cooling box's dissipation at the start and 13 % at the end, so it is in
//! the answer); `Gidaspow` viscosity ν = d √Θ (4/5 α² g0 (1+e)/√π + √π g0 (1+e) α²/15 +
//! √π α/6 + 10 √π/(96 (1+e) g0)); `JohnsonJackson` frictional ν = 0.5 s × (P_f/ρ) sin φ;
//! ν_t clamped at `maxNut` before the frictional part is added and the sum again after.
//!
//! The column at rest (rung 3) starts at ν = 0.655, above ν_max = 0.65, where the native
//! Schaeffer pressure holds it: OpenFOAM runs it with its Schaeffer model from
//! alphaMinFriction = ν_max (the same P_f = 10^24 Pa (α − ν_max)^10) and a packing limit
//! alphaMax above the bed's (`openfoam.alpha_max`; MULES bounds α by it). Its g0 is then
//! capped at alphaMinFriction with the pole at alphaMax; the bed at rest has Θ → 0, where
//! the kinetic pressure that g0 scales vanishes.

use super::Backend;
use super::openfoam::{
    self, FoamSettings, GRAD_U_FUNCTION, Mesh, constant_files, control_dict_with, copy_dir,
    decompose_par_dict, diverged, failure, field, fv_schemes, fv_solution_with, header,
    read_internal_scalars, read_internal_vectors, read_mesh, run_tool, settings_for, time_dirs,
    volume,
};
use super::openfoam_closures as foam;
use super::process::{Ended, LogTail, Tick};
use crate::analysis::ladder::{BoxSample, CouetteCore, ShearEquilibrium, in_couette_core};
use crate::case::TfmCase;
use crate::case::tfm::CouetteStart;
use crate::result::ladder::{BackendAnalytic, BoxRun, write_box_result};
use anyhow::{Context, Result, bail};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Why OpenFOAM cannot run this box rung, if it cannot: a bed that starts at or above
/// OpenFOAM's alphaMax (MULES bounds α by it).
pub fn unsupported(case: &TfmCase) -> Option<String> {
    let nu0 = case.file.initial.solid_fraction;
    let alpha_max = openfoam::alpha_max_of(case);
    (nu0 >= alpha_max).then(|| {
        format!(
            "{}: key `initial.solid_fraction`: the bed starts at nu = {nu0}, at or above OpenFOAM's alphaMax = {alpha_max}, which bounds its solids fraction; fix: set `openfoam.alpha_max` above {nu0} (and `openfoam.alpha_min_friction` to the native friction onset)",
            case.source
        )
    })
}

/// Runs a ladder box in OpenFOAM (one rank) and writes its ladder result.
pub fn run_openfoam_box(
    case: &TfmCase,
    opts: &crate::options::RunOptions,
    backend: Backend,
    timeout: Duration,
) -> Result<PathBuf> {
    if let Some(why) = unsupported(case) {
        bail!(why);
    }
    let set = settings_for(case, backend.openfoam_gas())?;
    openfoam::check_installation(1)?;
    let work = opts
        .out
        .join(&case.name)
        .join(format!("{}.work", backend.name()));
    write_box_case(case, &set, &work)?;
    let t_start = Instant::now();
    let mesh_timeout = timeout.min(Duration::from_secs(600));
    run_tool(&work, "blockMesh", &[], mesh_timeout)?;
    copy_dir(&work.join("0.orig"), &work.join("0"))?;
    run_tool(&work, "setFields", &[], mesh_timeout)?;
    let mesh = read_mesh(&work)?;
    run_box_solver(case, opts, &work, timeout, t_start)?;
    let wall = t_start.elapsed().as_secs_f64();
    let history = box_history(case, &set, &work, &mesh)?;
    let log = std::fs::read_to_string(work.join("log.twoPhaseEulerFoam")).unwrap_or_default();
    let steps = log.lines().filter(|l| l.starts_with("Time = ")).count() as u64;
    let details = crate::result::continuum::json_object(serde_json::json!({
        "openfoam": {
            "solver": "twoPhaseEulerFoam",
            "case_directory": work.display().to_string(),
            "settings": set,
        },
    }));
    let (eq_set, eq_case) = (set.clone(), case.clone());
    let (cool_set, cool_case) = (set.clone(), case.clone());
    write_box_result(
        case,
        opts,
        BoxRun {
            backend: backend.name().into(),
            model: set.label.clone(),
            // Haff's law with OpenFOAM's dissipation: the native form with its g0, equal to
            // the native one below alphaMinFriction (SinclairJackson is Lun-Savage's g0)
            material: case.physics.material,
            history,
            wall_seconds: wall,
            cells: mesh.boxes.len(),
            steps,
            warnings: vec![format!(
                "OpenFOAM runs {}; the gas phase is {} (its drag on Θ, 3 K Θ, is in the analytic answer)",
                set.label,
                set.gas.name()
            )],
            details,
            analytic: BackendAnalytic {
                cooling: Some(Box::new(move |t| {
                    foam_cooling_temperature(&cool_case, &cool_set, t)
                })),
                shear: Some(Box::new(move |nu, rate| {
                    foam_shear_equilibrium(&eq_case, &eq_set, nu, rate)
                })),
            },
        },
    )
}

/// The drag coefficient K (kg/m³/s) of OpenFOAM's `GidaspowErgunWenYu` between the
/// particles at volume fraction α and the case's gas at zero slip, Ergun's branch
/// (gas fraction below 0.8): 150 α² μ_g / ((1 − α) d²).
fn zero_slip_drag(case: &TfmCase, set: &FoamSettings, alpha: f64) -> f64 {
    let (_, mu_g) = set.gas.properties();
    150.0 * alpha * alpha * mu_g / ((1.0 - alpha) * case.d * case.d)
}

/// OpenFOAM's dissipation coefficient k of γ = k Θ^{3/2}: 12 (1 − e²) α² ρ g0 / (d √π).
fn dissipation_coefficient(case: &TfmCase, set: &FoamSettings, alpha: f64) -> f64 {
    let m = &case.file.material;
    let g0 = set.radial_distribution(alpha);
    12.0 * (1.0 - m.restitution * m.restitution) * alpha * alpha * m.density * g0
        / (case.d * std::f64::consts::PI.sqrt())
}

/// Θ(t) of OpenFOAM's homogeneous cooling, m²/s²: 3/2 α ρ dΘ/dt = −k Θ^{3/2} − 3 K Θ
/// (collisional dissipation and the drag term J1 = 3K at zero slip). With x = √Θ,
/// x/(k x + 3K) = C e^{−K t/(α ρ)}, C = x0/(k x0 + 3K); K → 0 gives Haff's law.
pub fn foam_cooling_temperature(case: &TfmCase, set: &FoamSettings, t: f64) -> f64 {
    let alpha = case.file.initial.solid_fraction;
    let rho = case.file.material.density;
    let k = dissipation_coefficient(case, set, alpha);
    let kd = zero_slip_drag(case, set, alpha);
    let x0 = crate::result::ladder::theta0_si(case).sqrt();
    let c = x0 / (k * x0 + 3.0 * kd);
    let q = c * (-kd * t / (alpha * rho)).exp();
    let x = 3.0 * kd * q / (1.0 - k * q);
    x * x
}

/// OpenFOAM's local equilibrium of simple shear at (α, γ̇) with the case's mapping (see
/// the module documentation): Θ from ρ ν_kin γ̇² = γ, then τ_xy = ρ ν_t γ̇ and P = Lun + P_f.
pub fn foam_shear_equilibrium(
    case: &TfmCase,
    set: &FoamSettings,
    alpha: f64,
    rate: f64,
) -> ShearEquilibrium {
    let m = &case.file.material;
    let (rho, e, d) = (m.density, m.restitution, case.d);
    let g0 = set.radial_distribution(alpha);
    let f = foam::gidaspow_viscosity_coefficient(alpha, g0, e);
    // production ρ ν_kin γ̇² = ρ d f √Θ γ̇² against k Θ^{3/2} + 3 K Θ: with x = √Θ,
    // k x² + 3K x − ρ d f γ̇² = 0
    let (k, kd) = (
        dissipation_coefficient(case, set, alpha),
        zero_slip_drag(case, set, alpha),
    );
    let prod = rho * d * f * rate * rate;
    let x = (-3.0 * kd + (9.0 * kd * kd + 4.0 * k * prod).sqrt()) / (2.0 * k);
    let theta = x * x;
    let nu_kin = (d * theta.sqrt() * f).min(set.max_nut);
    let p_f = openfoam::frictional_pressure(set, alpha);
    let nu_fric = foam::frictional_viscosity(
        set.friction_model,
        p_f / rho,
        m.internal_friction_deg.to_radians(),
        rate,
    )
    .min(set.max_nut - nu_kin);
    ShearEquilibrium {
        theta,
        shear_stress: rho * (nu_kin + nu_fric) * rate,
        pressure: foam::lun_pressure(rho, alpha, theta, e, g0) + p_f,
    }
}

/// Writes the box case into `dir` (replaced if present); `0/` as `0.orig`.
pub fn write_box_case(case: &TfmCase, set: &FoamSettings, dir: &Path) -> Result<()> {
    if set.section.kinetic_model != crate::case::tfm::KineticModel::Gidaspow
        && case.file.couette.is_some()
    {
        bail!(
            "{}: key `openfoam.kinetic_model`: the Couette rung's analytic answer is written for OpenFOAM's Gidaspow viscosity only; fix: remove the key",
            case.source
        );
    }
    if case.file.couette.is_some() && !matches!(set.friction_model, "Schaeffer" | "JohnsonJackson")
    {
        bail!(
            "{}: key `model.friction`: the Couette rung's analytic answer is written for OpenFOAM's Schaeffer and JohnsonJackson frictional models, not {}; fix: use kinetic-only, schaeffer or srivastava-sundaresan",
            case.source,
            set.friction_model
        );
    }
    if case.file.initial.solid_fraction <= 0.2 {
        bail!(
            "{}: key `initial.solid_fraction`: the OpenFOAM box's analytic answer carries the gas drag of GidaspowErgunWenYu's Ergun branch only (gas fraction below 0.8); fix: fill above 0.2",
            case.source
        );
    }
    if dir.exists() {
        std::fs::remove_dir_all(dir)?;
    }
    for sub in ["0.orig", "constant", "system"] {
        std::fs::create_dir_all(dir.join(sub))?;
    }
    let p0 = 1e5;
    let files: Vec<(String, String)> = vec![
        ("system/blockMeshDict".into(), block_mesh_dict(case)),
        ("system/setFieldsDict".into(), set_fields_dict(case)),
        (
            "system/controlDict".into(),
            control_dict_with(case, set, GRAD_U_FUNCTION),
        ),
        ("system/fvSchemes".into(), fv_schemes()),
        (
            "system/fvSolution".into(),
            // PCG: GAMG's coarsest level fails on a few dozen cells
            fv_solution_with(set, "solver PCG;\n        preconditioner DIC;", ""),
        ),
        ("system/decomposeParDict".into(), decompose_par_dict(1)),
        ("case.foam".into(), String::new()),
        ("Allrun".into(), allrun(case)),
    ];
    let files = [files, constant_files(case, set)].concat();
    for (name, text) in files {
        std::fs::write(dir.join(&name), text).with_context(|| format!("writing {name}"))?;
    }
    for (name, text) in box_fields(case, p0) {
        std::fs::write(dir.join("0.orig").join(&name), text)?;
    }
    Ok(())
}

/// Cells along x, y, z: the native solver's grid of the box, so both codes mesh it alike.
fn cells(case: &TfmCase) -> [usize; 3] {
    case.box_geometry().grid().n
}

/// One hex block over the box; the closed box has `walls` (sides and floor), the Couette
/// box cyclic `left`/`right`, sliding `wallLo`/`wallHi` and a free-slip `floor`. Both have
/// an `atmosphere` top (a patch at a fixed gas pressure, closed to the solids by a slip
/// condition): a domain closed to the gas as well leaves twoPhaseEulerFoam's pressure
/// without a level (its `pRefCell` did not hold it: the gas energy diverged in 3 ms).
fn block_mesh_dict(case: &TfmCase) -> String {
    let g = &case.file.geometry;
    let n = cells(case);
    let (w0, w1, h) = (g.width[0], g.width[1], g.height);
    let mut s = header("dictionary", "system", "blockMeshDict");
    let _ = writeln!(s, "scale {};\n\nvertices\n(", case.d);
    for z in [0.0, h] {
        for (x, y) in [(0.0, 0.0), (w0, 0.0), (w0, w1), (0.0, w1)] {
            let _ = writeln!(s, "    ({x} {y} {z})");
        }
    }
    let _ = writeln!(
        s,
        ");\n\nblocks\n(\n    hex (0 1 2 3 4 5 6 7) ({} {} {}) simpleGrading (1 1 1)\n);\n",
        n[0], n[1], n[2]
    );
    let patch = |name: &str, kind: &str, extra: &str, faces: &str| {
        format!(
            "    {name}\n    {{\n        type {kind};\n{extra}        faces ({faces});\n    }}\n"
        )
    };
    s.push_str("boundary\n(\n");
    let (x_lo, x_hi, y_lo, y_hi, z_lo, z_hi) = (
        "(0 4 7 3)",
        "(1 2 6 5)",
        "(0 1 5 4)",
        "(3 7 6 2)",
        "(0 3 2 1)",
        "(4 5 6 7)",
    );
    if case.file.couette.is_some() {
        s += &patch("left", "cyclic", "        neighbourPatch right;\n", x_lo);
        s += &patch("right", "cyclic", "        neighbourPatch left;\n", x_hi);
        s += &patch("wallLo", "wall", "", y_lo);
        s += &patch("wallHi", "wall", "", y_hi);
        s += &patch("floor", "wall", "", z_lo);
    } else {
        s += &patch(
            "walls",
            "wall",
            "",
            &format!("{x_lo} {x_hi} {y_lo} {y_hi} {z_lo}"),
        );
    }
    s += &patch("atmosphere", "patch", "", z_hi);
    s.push_str(");\n");
    s
}

fn set_fields_dict(case: &TfmCase) -> String {
    let d = case.d;
    let nu = case.file.initial.solid_fraction;
    let h = case.file.initial.fill_height * d;
    let g = &case.file.geometry;
    let mut s = header("dictionary", "system", "setFieldsDict");
    let _ = write!(
        s,
        "defaultFieldValues\n(\n    volScalarFieldValue alpha.air 1\n    volScalarFieldValue alpha.particles 0\n);\n\nregions\n(\n    boxToCell\n    {{\n        box ({} {} {}) ({} {} {h});\n        fieldValues\n        (\n            volScalarFieldValue alpha.air {}\n            volScalarFieldValue alpha.particles {nu}\n        );\n    }}\n);\n",
        -d,
        -d,
        -d,
        (g.width[0] + 1.0) * d,
        (g.width[1] + 1.0) * d,
        1.0 - nu,
    );
    s
}

/// The initial velocity of both phases: the Couette start's linear profile (cells in
/// blockMesh's order: x fastest, then y, then z), else at rest.
fn initial_velocity(case: &TfmCase) -> String {
    let Some(c) = case
        .file
        .couette
        .as_ref()
        .filter(|c| c.start == CouetteStart::Linear)
    else {
        return "uniform (0 0 0)".into();
    };
    let n = cells(case);
    let w = case.file.geometry.width[1] * case.d;
    let dy = w / n[1] as f64;
    let rate = 2.0 * c.wall_speed / w;
    let mut s = format!("nonuniform List<vector>\n{}\n(\n", n[0] * n[1] * n[2]);
    for cell in 0..n[0] * n[1] * n[2] {
        let j = (cell / n[0]) % n[1];
        let y = (j as f64 + 0.5) * dy;
        let _ = writeln!(s, "({} 0 0)", rate * (y - 0.5 * w));
    }
    s.push(')');
    s
}

/// The `0/` fields of a box.
fn box_fields(case: &TfmCase, p0: f64) -> Vec<(String, String)> {
    let w = &case.file.walls;
    let theta0 = crate::result::ladder::theta0_si(case);
    let zg = "        type zeroGradient;\n".to_string();
    let calc = |v: &str| format!("        type calculated;\n        value uniform {v};\n");
    let couette = case.file.couette.as_ref();
    let wall_u = |sign: f64| {
        let u = sign * couette.map_or(0.0, |c| c.wall_speed);
        format!("        type fixedValue;\n        value uniform ({u} 0 0);\n")
    };
    // (patch, alpha, U.particles, U.air, Theta) per patch group
    let slip = "        type slip;\n".to_string();
    let mut patches: Vec<(&str, String, String, String, String)> = if couette.is_some() {
        vec![
            ("wallLo", zg.clone(), wall_u(-1.0), wall_u(-1.0), zg.clone()),
            ("wallHi", zg.clone(), wall_u(1.0), wall_u(1.0), zg.clone()),
            ("floor", zg.clone(), slip.clone(), slip.clone(), zg.clone()),
        ]
    } else {
        vec![(
            "walls",
            zg.clone(),
            format!(
                "        type JohnsonJacksonParticleSlip;\n        specularityCoefficient {};\n        value uniform (0 0 0);\n",
                w.specularity
            ),
            "        type noSlip;\n".into(),
            format!(
                "        type JohnsonJacksonParticleTheta;\n        restitutionCoefficient {};\n        specularityCoefficient {};\n        value uniform {theta0};\n",
                w.restitution, w.specularity
            ),
        )]
    };
    let inlet_outlet = |phi: &str, v: &str| {
        format!(
            "        type inletOutlet;\n        phi {phi};\n        inletValue uniform {v};\n        value uniform {v};\n"
        )
    };
    // the open top: solids held in by slip (no normal velocity), gas at p0
    patches.push((
        "atmosphere",
        inlet_outlet("phi.particles", "0"),
        slip.clone(),
        "        type pressureInletOutletVelocity;\n        phi phi.air;\n        value uniform (0 0 0);\n".into(),
        zg.clone(),
    ));
    let pick = |k: usize| -> Vec<(&str, String)> {
        patches
            .iter()
            .map(|p| {
                (
                    p.0,
                    match k {
                        0 => p.1.clone(),
                        1 => p.2.clone(),
                        2 => p.3.clone(),
                        _ => p.4.clone(),
                    },
                )
            })
            .collect()
    };
    let group: Vec<&str> = patches.iter().map(|p| p.0).collect();
    let all = format!("\"({})\"", group.join("|"));
    let walls = format!(
        "\"({})\"",
        group
            .iter()
            .filter(|p| **p != "atmosphere")
            .copied()
            .collect::<Vec<_>>()
            .join("|")
    );
    let u0 = initial_velocity(case);
    let vol_s = "volScalarField";
    // every field names the Couette box's cyclic pair
    let field =
        |class: &str, name: &str, dims: &str, internal: &str, patches: &[(&str, String)]| {
            let mut p = patches.to_vec();
            if couette.is_some() {
                p.push(("\"(left|right)\"", "        type cyclic;\n".to_string()));
            }
            field(class, name, dims, internal, &p)
        };
    let mut out = vec![
        (
            "alpha.particles".to_string(),
            field(
                vol_s,
                "alpha.particles",
                "[0 0 0 0 0 0 0]",
                "uniform 0",
                &pick(0),
            ),
        ),
        (
            "alpha.air".into(),
            field(
                vol_s,
                "alpha.air",
                "[0 0 0 0 0 0 0]",
                "uniform 1",
                &pick(0)
                    .into_iter()
                    .map(|(p, b)| {
                        if p == "atmosphere" {
                            (p, inlet_outlet("phi.air", "1"))
                        } else {
                            (p, b)
                        }
                    })
                    .collect::<Vec<_>>(),
            ),
        ),
        (
            "U.particles".into(),
            field(
                "volVectorField",
                "U.particles",
                "[0 1 -1 0 0 0 0]",
                &u0,
                &pick(1),
            ),
        ),
        (
            "U.air".into(),
            field("volVectorField", "U.air", "[0 1 -1 0 0 0 0]", &u0, &pick(2)),
        ),
        (
            "Theta.particles".into(),
            field(
                vol_s,
                "Theta.particles",
                "[0 2 -2 0 0 0 0]",
                &format!("uniform {theta0}"),
                &pick(3),
            ),
        ),
    ];
    for phase in ["air", "particles"] {
        let t = format!("T.{phase}");
        out.push((
            t.clone(),
            field(
                vol_s,
                &t,
                "[0 0 0 1 0 0 0]",
                "uniform 300",
                &[(all.as_str(), zg.clone())],
            ),
        ));
    }
    for (name, dims) in [
        ("nut.particles", "[0 2 -1 0 0 0 0]"),
        ("nut.air", "[0 2 -1 0 0 0 0]"),
        ("alphat.particles", "[1 -1 -1 0 0 0 0]"),
        ("alphat.air", "[1 -1 -1 0 0 0 0]"),
    ] {
        out.push((
            name.into(),
            field(vol_s, name, dims, "uniform 0", &[(all.as_str(), calc("0"))]),
        ));
    }
    out.push((
        "p".into(),
        field(
            vol_s,
            "p",
            "[1 -1 -2 0 0 0 0]",
            &format!("uniform {p0}"),
            &[(all.as_str(), calc(&p0.to_string()))],
        ),
    ));
    out.push((
        "p_rgh".into(),
        field(
            vol_s,
            "p_rgh",
            "[1 -1 -2 0 0 0 0]",
            &format!("uniform {p0}"),
            &[
                (
                    walls.as_str(),
                    format!("        type fixedFluxPressure;\n        value uniform {p0};\n"),
                ),
                (
                    "atmosphere",
                    format!(
                        "        type prghPressure;\n        p uniform {p0};\n        value uniform {p0};\n"
                    ),
                ),
            ],
        ),
    ));
    out
}

/// `Allrun`: the box rerun by hand in the driver's order.
fn allrun(case: &TfmCase) -> String {
    format!(
        "#!/bin/sh\n\
         # Reruns this OpenFOAM v1912 ladder box ({name}, Debian package `openfoam`) by hand,\n\
         # in the order silo-verify ran it: `sh Allrun` in this directory; the solver runs to\n\
         # endTime = run.max_time = {t} s. Open case.foam in ParaView.\n\
         set -e\n\
         cd \"$(dirname \"$0\")\"\n\
         export WM_PROJECT_DIR=\"${{WM_PROJECT_DIR:-/usr/share/openfoam}}\"\n\
         blockMesh > log.blockMesh 2>&1\n\
         rm -rf 0 && cp -r 0.orig 0\n\
         setFields > log.setFields 2>&1\n\
         twoPhaseEulerFoam > log.twoPhaseEulerFoam 2>&1\n",
        name = case.name,
        t = case.file.run.max_time,
    )
}

/// Runs twoPhaseEulerFoam to endTime, watching the log for failures and the timeout.
fn run_box_solver(
    case: &TfmCase,
    opts: &crate::options::RunOptions,
    work: &Path,
    timeout: Duration,
    t_start: Instant,
) -> Result<()> {
    let log = work.join("log.twoPhaseEulerFoam");
    let mut child = openfoam::command(work, "twoPhaseEulerFoam", &[], &log)?;
    let max_time = case.file.run.max_time;
    let alpha_max = openfoam::alpha_max_of(case);
    let mut bar =
        crate::output::progress::progress_bar(opts.quiet, &format!("{} (OpenFOAM)", case.name));
    let mut tail = LogTail {
        path: log.clone(),
        offset: 0,
    };
    let mut t = 0.0;
    let ended = child.supervise(t_start, Duration::MAX, Duration::from_secs(1), || {
        let new = tail.read_new();
        if let Some(line) = openfoam::log_failure(&new, alpha_max) {
            let text = std::fs::read_to_string(&log).unwrap_or_default();
            return Err(diverged(&text, &line, &log));
        }
        if let Some(now) = openfoam::last_time(&new) {
            t = now;
        }
        bar.set_position((1000.0 * (t / max_time).min(1.0)) as u64);
        bar.set_message(format!("t={t:.4} s"));
        if t_start.elapsed() > timeout {
            bail!(
                "OpenFOAM twoPhaseEulerFoam ran past its timeout of {:.0} s at t = {t} s (log: {}); no result written; raise --timeout",
                timeout.as_secs_f64(),
                log.display()
            );
        }
        Ok(Tick::Continue)
    })?;
    bar.finish_and_clear();
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    if let Some(line) = openfoam::log_failure(&text, alpha_max) {
        return Err(diverged(&text, &line, &log));
    }
    match ended {
        Ended::Exited(st) if !st.success() => {
            Err(failure("twoPhaseEulerFoam", &log, &text, "crashed"))
        }
        _ => Ok(()),
    }
}

/// The history of a box run: one sample per written time (t = 0 from `0/`), through
/// OpenFOAM's closures for the pressure and the shear stress.
fn box_history(
    case: &TfmCase,
    set: &FoamSettings,
    work: &Path,
    mesh: &Mesh,
) -> Result<Vec<BoxSample>> {
    let mut times = vec![(0.0, work.join("0"))];
    times.extend(time_dirs(work)?);
    let mut out = Vec::new();
    for (t, dir) in times {
        if let Some(s) = box_sample(case, set, &dir, mesh, t)? {
            out.push(s);
        }
    }
    if out.len() < 2 {
        bail!(
            "{}: OpenFOAM wrote no time directories in {} (log: {})",
            case.source,
            work.display(),
            work.join("log.twoPhaseEulerFoam").display()
        );
    }
    Ok(out)
}

/// One written time as a ladder sample (`analysis::ladder::BoxSample`), or None where a
/// field is incomplete (a run stopped while writing).
fn box_sample(
    case: &TfmCase,
    set: &FoamSettings,
    dir: &Path,
    mesh: &Mesh,
    time: f64,
) -> Result<Option<BoxSample>> {
    let n = mesh.boxes.len();
    let (Ok(alpha), Ok(u), Ok(theta)) = (
        read_internal_scalars(&dir.join("alpha.particles"), n),
        read_internal_vectors(&dir.join("U.particles"), n, 3),
        read_internal_scalars(&dir.join("Theta.particles"), n),
    ) else {
        return Ok(None);
    };
    let m = &case.file.material;
    let (rho, e) = (m.density, m.restitution);
    let pressure = |c: usize| {
        let a = alpha[c].max(0.0);
        let g0 = set.radial_distribution(a);
        foam::lun_pressure(rho, a, theta[c], e, g0) + openfoam::frictional_pressure(set, a)
    };
    let nc = cells(case);
    let layer = nc[0] * nc[1];
    let mid = crate::result::ladder::mid_layer(case).min(nc[2] - 1);
    let mean = |r: std::ops::Range<usize>, f: &dyn Fn(usize) -> f64| {
        let k = r.len() as f64;
        r.map(f).sum::<f64>() / k
    };
    let vol: Vec<f64> = mesh.boxes.iter().map(volume).collect();
    let solid: f64 = (0..n).map(|c| alpha[c].max(0.0) * vol[c]).sum();
    let theta_mean = (0..n)
        .map(|c| alpha[c].max(0.0) * vol[c] * theta[c])
        .sum::<f64>()
        / solid.max(1e-300);
    let dz = case.file.geometry.dz * case.d;
    let bed_top = (case.file.initial.fill_height * case.d - dz).max(dz);
    let max_speed = (0..n)
        .filter(|&c| mesh.boxes[c].1[2] <= bed_top * (1.0 + 1e-9))
        .map(|c| (u[c][0] * u[c][0] + u[c][1] * u[c][1] + u[c][2] * u[c][2]).sqrt())
        .fold(0.0, f64::max);
    let couette = match case.file.couette {
        None => None,
        Some(_) => Some(couette_core(case, dir, mesh, &alpha, &theta, &pressure)?),
    };
    Ok(Some(BoxSample {
        time,
        theta_mean,
        bottom_pressure: mean(0..layer, &pressure),
        bottom_nu: mean(0..layer, &|c| alpha[c]),
        mid_pressure: mean(mid * layer..(mid + 1) * layer, &pressure),
        mid_nu: mean(mid * layer..(mid + 1) * layer, &|c| alpha[c]),
        mass_between: (layer..mid * layer).map(|c| alpha[c] * vol[c]).sum::<f64>() * rho,
        max_speed,
        mass: solid * rho,
        couette: couette.flatten(),
    }))
}

/// The Couette core (cells with centres in the middle half of the gap) of one time: the
/// shear rate from OpenFOAM's own `grad(U.particles)` (∂u/∂y + ∂v/∂x) and the shear stress
/// ρ ν_t of it (`nut.particles`, kinetic + frictional as OpenFOAM clamps them). None at
/// t = 0 (no gradient written).
fn couette_core(
    case: &TfmCase,
    dir: &Path,
    mesh: &Mesh,
    alpha: &[f64],
    theta: &[f64],
    pressure: &dyn Fn(usize) -> f64,
) -> Result<Option<CouetteCore>> {
    let n = mesh.boxes.len();
    let (Ok(grad), Ok(nut)) = (
        read_internal_vectors(&dir.join("grad(U.particles)"), n, 9),
        read_internal_scalars(&dir.join("nut.particles"), n),
    ) else {
        return Ok(None);
    };
    let w = case.file.geometry.width[1] * case.d;
    let core: Vec<usize> = (0..n)
        .filter(|&c| in_couette_core(0.5 * (mesh.boxes[c].0[1] + mesh.boxes[c].1[1]), w))
        .collect();
    let k = core.len() as f64;
    let mean = |f: &dyn Fn(usize) -> f64| core.iter().map(|&c| f(c)).sum::<f64>() / k;
    // grad(U)_ij = ∂U_j/∂x_i: ∂u/∂y is component (y, x) = 3, ∂v/∂x is (x, y) = 1
    let rate = |c: usize| grad[c][3] + grad[c][1];
    let rho = case.file.material.density;
    let nu = mean(&|c| alpha[c]);
    Ok(Some(CouetteCore {
        nu,
        shear_rate: mean(&rate),
        theta: mean(&|c| alpha[c] * theta[c]) / nu,
        shear_stress: Some(mean(&|c| rho * nut[c] * rate(c))),
        pressure: mean(pressure),
    }))
}

//! OpenFOAM v1912 `twoPhaseEulerFoam` reference driver: writes the continuum silo of any
//! `tfm-silo` case as an OpenFOAM case, runs it as child processes with a timeout and logs,
//! parses the function-object output and the ASCII time directories, and hands the cells
//! to the same result writer and comparison-grid sampler as the native two-fluid solver
//! (`tfm::run::write_continuum_result`).
//!
//! Sources read for the keywords and model forms (OpenFOAM-v1912 / openfoam.com sources,
//! `src/phaseSystemModels/twoPhaseEuler/phaseCompressibleTurbulenceModels/kineticTheoryModels`,
//! and the `twoPhaseEulerFoam/laminar/fluidisedBed` tutorial): the granular pressure
//! `Lun` is ρ α Θ (1 + 2(1+e) α g0); the radial model `SinclairJackson` is
//! g0 = 1 / (1 − (min(α, alphaMinFriction)/alphaMax)^{1/3}) (capped at alphaMinFriction);
//! `Schaeffer` is P_f = 10^24 Pa (α − alphaMinFriction)^10 with ν_f = P_f sin φ / (2 ρ √I2D);
//! `JohnsonJackson` is P_f = Fr (α − αmin)^η / (αmax − α)^p; the stress is
//! ρ [2 ν_t D + (λ − 2/3 ν_t) tr D I] with λ = 4/3 α² d g0 (1+e) √(Θ/π), and ν_t (kinetic
//! plus frictional) clamped at `maxNut`.

use super::Backend;
use super::openfoam_closures as foam;
use super::process::{self, Ended, LogTail, Running, Tick};
use crate::analysis::fields::CellSample;
use crate::analysis::stress::{strain_tensor, total_stress};
use crate::case::TfmCase;
use crate::case::tfm::{FrictionKind, Gas, KineticModel, OpenFoamSection};
use crate::result::continuum::{ComparisonGrids, ContinuumRun, write_continuum_result};
use crate::tfm::closures::{KineticTransport, RadialDistribution};
use crate::tfm::solver::ThetaModel;
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The OpenFOAM installation the Debian package provides.
pub const WM_PROJECT_DIR: &str = "/usr/share/openfoam";

/// Every native TFM parameter and the OpenFOAM keyword it becomes (the README shows the
/// same table): (native key, OpenFOAM file and keyword, note).
pub const MAPPING: &[(&str, &str, &str)] = &[
    (
        "material.density",
        "thermophysicalProperties.particles: equationOfState/rho",
        "rhoConst",
    ),
    (
        "material.diameter_mm",
        "phaseProperties: particles/constantCoeffs/d",
        "in m",
    ),
    (
        "material.restitution",
        "turbulenceProperties.particles: kineticTheoryCoeffs/e",
        "",
    ),
    (
        "material.nu_max",
        "kineticTheoryCoeffs/alphaMax; phaseProperties: particles/alphaMax",
        "g0 of SinclairJackson diverges there (native: Lun-Savage g0, the same form); `openfoam.alpha_max` sets it apart (a bed that starts above nu_max)",
    ),
    (
        "material.internal_friction_deg",
        "<frictionalStressModel>Coeffs/phi",
        "degrees",
    ),
    ("material.gravity", "constant/g", "(0 0 -g)"),
    (
        "walls.specularity",
        "0/U.particles JohnsonJacksonParticleSlip/specularityCoefficient; 0/Theta.particles JohnsonJacksonParticleTheta/specularityCoefficient",
        "side walls and both faces of the plate",
    ),
    (
        "walls.restitution",
        "0/Theta.particles JohnsonJacksonParticleTheta/restitutionCoefficient",
        "",
    ),
    (
        "walls.friction_deg",
        "none",
        "OpenFOAM's Johnson-Jackson slip has no Coulomb (frictional) wall term: not mapped",
    ),
    (
        "model.granular_energy = pde | algebraic",
        "kineticTheoryCoeffs/equilibrium off | on",
        "none (CSS) has no OpenFOAM equivalent",
    ),
    (
        "kinetic theory (Lun et al. as MFIX)",
        "granularPressureModel Lun; radialModel SinclairJackson; viscosityModel Gidaspow; conductivityModel Gidaspow",
        "pressure and g0 forms equal the native ones; no OpenFOAM viscosity or conductivity model is MFIX's Lun form: Gidaspow is the nearest (openfoam.kinetic_model: Syamlal, HrenyaSinclair)",
    ),
    (
        "model.friction = schaeffer",
        "frictionalStressModel Schaeffer",
        "10^24 Pa (α − alphaMinFriction)^10; native: (ν − ν_max)^10",
    ),
    (
        "schaeffer.prefactor_pa",
        "none (hard-coded 1e24 Pa)",
        "only 1e24 is accepted",
    ),
    (
        "model.friction = srivastava-sundaresan",
        "frictionalStressModel JohnsonJackson",
        "nearest model, labelled JohnsonJackson: no strain-rate-fluctuation ζ, no dilation n",
    ),
    (
        "srivastava_sundaresan.fr_pa, r, s, nu_min",
        "JohnsonJacksonCoeffs/Fr, eta, p; alphaMinFriction",
        "",
    ),
    (
        "model.friction = css",
        "frictionalStressModel JohnsonJacksonSchaeffer (on kinetic theory)",
        "nearest model, labelled JohnsonJacksonSchaeffer (Fr 0.05, eta 2, p 5); CSS itself has no OpenFOAM equivalent",
    ),
    (
        "numerics.mu_max",
        "kineticTheoryCoeffs/maxNut = mu_max / rho_s",
        "OpenFOAM caps the kinetic plus frictional kinematic viscosity; native caps the frictional one",
    ),
    (
        "numerics.dt_max",
        "controlDict/maxDeltaT",
        "adjustTimeStep yes, maxCo from openfoam.max_courant",
    ),
    (
        "numerics.theta_min, g0_cap_fraction, nu_void, slip_floor, cfl, outer_*",
        "none",
        "native solver numerics; OpenFOAM caps g0 at alphaMinFriction instead",
    ),
    (
        "initial.solid_fraction, fill_height",
        "setFields boxToCell alpha.particles",
        "",
    ),
    (
        "initial.theta",
        "0/Theta.particles internalField",
        "times d g, m²/s²",
    ),
    (
        "geometry.*",
        "blockMeshDict (two blocks: the silo and the region below), topoSet + createBaffles (the plate as wall baffles, the orifice open)",
        "the same cells as the native grid",
    ),
    (
        "run.max_time",
        "controlDict/endTime",
        "the driver stops the run at run.stop_fraction",
    ),
    (
        "run.sample_interval",
        "controlDict/writeInterval",
        "ASCII time directories",
    ),
    (
        "(none: dry model)",
        "the gas phase `air`",
        "openfoam.gas = air (1.177 kg/m³, 1.846e-5 Pa s) or nearly-inert (1/100 of both); GidaspowErgunWenYu drag",
    ),
];

/// The resolved OpenFOAM settings of a case.
#[derive(Clone, Debug, Serialize)]
pub struct FoamSettings {
    pub gas: Gas,
    pub alpha_min_friction: f64,
    /// `alphaMax` of the phase and of kineticTheory (`openfoam.alpha_max`, default
    /// material.nu_max).
    pub alpha_max: f64,
    /// OpenFOAM's frictional model name.
    pub friction_model: &'static str,
    /// `(Fr Pa, eta, p)` of the Johnson-Jackson forms.
    pub jj: (f64, f64, f64),
    /// What the result is labelled: the model OpenFOAM ran.
    pub label: String,
    pub equilibrium: bool,
    pub max_nut: f64,
    pub section: OpenFoamSection,
    /// `radialModel`: `SinclairJackson` (the native default's form, capped at
    /// alphaMinFriction) or `CarnahanStarling` (the case's `model.radial_distribution =
    /// "carnahan-starling"`, MFIX's g0; OpenFOAM's `radialModel/CarnahanStarling`, uncapped).
    pub radial_model: &'static str,
}

fn bad(case: &TfmCase, key: &str, what: &str, fix: &str) -> anyhow::Error {
    anyhow::anyhow!(
        "{}: `{key}`: {what} for the OpenFOAM driver; fix: {fix}",
        case.source
    )
}

/// OpenFOAM's alphaMax for a case: `openfoam.alpha_max`, default `material.nu_max`.
pub fn alpha_max_of(case: &TfmCase) -> f64 {
    case.file
        .openfoam
        .as_ref()
        .and_then(|o| o.alpha_max)
        .unwrap_or(case.file.material.nu_max)
}

/// The mapping of a case onto OpenFOAM, with an error naming the key where none exists;
/// `gas` overrides `openfoam.gas`.
pub fn settings_for(case: &TfmCase, gas: Option<Gas>) -> Result<FoamSettings> {
    let mut sec = case.file.openfoam.clone().unwrap_or_default();
    if let Some(g) = gas {
        sec.gas = g;
    }
    let nu_max = case.file.material.nu_max;
    let alpha_max = alpha_max_of(case);
    if !(alpha_max >= nu_max && alpha_max < 0.74) {
        return Err(bad(
            case,
            "openfoam.alpha_max",
            &format!(
                "{alpha_max} is not in [material.nu_max = {nu_max}, 0.74) (random close packing to the densest sphere packing)"
            ),
            "remove the key (alphaMax = nu_max) or give a packing limit between nu_max and 0.74",
        ));
    }
    let (friction_model, default_min, jj, label) = match case.file.model.friction {
        FrictionKind::Schaeffer => {
            let a = case
                .file
                .schaeffer
                .as_ref()
                .map_or(foam::SCHAEFFER_PREFACTOR_PA, |s| s.prefactor_pa);
            if (a - foam::SCHAEFFER_PREFACTOR_PA).abs() > 1e-12 * foam::SCHAEFFER_PREFACTOR_PA {
                return Err(bad(
                    case,
                    "schaeffer.prefactor_pa",
                    "OpenFOAM's Schaeffer model hard-codes 1e24 Pa",
                    "use 1e24 or run native-tfm only",
                ));
            }
            // Frictional stress from the native onset (`schaeffer.onset`, the mirror of
            // alphaMinFriction) or else from the initial fill fraction on: friction exactly
            // at nu_max would leave OpenFOAM's bed to g0 alone, which it caps at
            // alphaMinFriction (see the module docs and the README).
            let onset = case.file.schaeffer.as_ref().and_then(|s| s.onset);
            if let Some(o) = onset
                && o >= alpha_max
                && sec.alpha_min_friction.is_none()
            {
                return Err(bad(
                    case,
                    "schaeffer.onset",
                    &format!(
                        "{o} is OpenFOAM's alphaMinFriction here and must lie below its alphaMax = {alpha_max} (OpenFOAM caps g0 there)"
                    ),
                    "set schaeffer.onset below nu_max, or openfoam.alpha_min_friction",
                ));
            }
            (
                "Schaeffer",
                onset.unwrap_or(case.file.initial.solid_fraction),
                (0.05, 2.0, 5.0),
                "Schaeffer",
            )
        }
        FrictionKind::SrivastavaSundaresan => {
            let s = case
                .file
                .srivastava_sundaresan
                .as_ref()
                .context("srivastava_sundaresan table")?;
            (
                "JohnsonJackson",
                s.nu_min,
                (s.fr_pa, s.r, s.s),
                "JohnsonJackson (OpenFOAM's nearest to Srivastava-Sundaresan)",
            )
        }
        FrictionKind::Css => (
            "JohnsonJacksonSchaeffer",
            0.5,
            (0.05, 2.0, 5.0),
            "JohnsonJacksonSchaeffer on kinetic theory (OpenFOAM has no CSS model)",
        ),
        // a ladder box of kinetic theory alone: Schaeffer above an alphaMinFriction the bed
        // never reaches (0.6, above the boxes' 0.3-0.4; g0 is capped there too)
        FrictionKind::KineticOnly if case.is_box() => (
            "Schaeffer",
            0.6f64.max(case.file.initial.solid_fraction + 0.05),
            (0.05, 2.0, 5.0),
            "kinetic theory only (Schaeffer friction above alphaMinFriction, not reached)",
        ),
        FrictionKind::KineticOnly => {
            return Err(bad(
                case,
                "model.friction",
                "`kinetic-only` has no OpenFOAM equivalent (kineticTheory always has a frictionalStressModel)",
                "use schaeffer, srivastava-sundaresan or css, or run native-tfm only",
            ));
        }
    };
    if case.file.model.kinetic_transport == KineticTransport::OpenfoamGidaspow
        && sec.kinetic_model != KineticModel::Gidaspow
    {
        return Err(bad(
            case,
            "openfoam.kinetic_model",
            "the native side mirrors OpenFOAM's Gidaspow models (model.kinetic_transport) but OpenFOAM is set to another",
            "remove openfoam.kinetic_model, or model.kinetic_transport",
        ));
    }
    let amin = sec.alpha_min_friction.unwrap_or(default_min);
    if !(0.3..alpha_max).contains(&amin) {
        return Err(bad(
            case,
            "openfoam.alpha_min_friction",
            &format!("{amin} is not in [0.3, alphaMax = {alpha_max})"),
            "choose a value below nu_max, or raise openfoam.alpha_max (OpenFOAM caps g0 at alphaMinFriction)",
        ));
    }
    if sec.dt_initial <= 0.0 || !(1e-3..=1.0).contains(&sec.max_courant) {
        return Err(bad(
            case,
            "openfoam.dt_initial / openfoam.max_courant",
            "non-positive time step or Courant number outside [0.001, 1]",
            "use e.g. dt_initial = 1e-4, max_courant = 0.2",
        ));
    }
    if let Some(dt) = sec.dt_max
        && !(dt.is_finite() && dt > 0.0)
    {
        return Err(bad(
            case,
            "openfoam.dt_max",
            &format!("{dt} is not a positive time step"),
            "give maxDeltaT in seconds, e.g. dt_max = 1e-4, or remove the key",
        ));
    }
    let equilibrium = match case.file.model.granular_energy {
        ThetaModel::Pde => false,
        ThetaModel::Algebraic => true,
        ThetaModel::None => true, // CSS runs on kinetic theory in OpenFOAM (label says so)
    };
    Ok(FoamSettings {
        gas: sec.gas,
        alpha_min_friction: amin,
        alpha_max,
        friction_model,
        jj,
        label: format!(
            "{label} (OpenFOAM kineticTheory{}{}, alphaMinFriction {amin}, Theta {}; gas {})",
            match case.file.model.radial_distribution {
                RadialDistribution::LunSavage => "",
                RadialDistribution::CarnahanStarling => ", radialModel CarnahanStarling",
            },
            match sec.kinetic_model {
                KineticModel::Gidaspow => String::new(),
                k => format!(" with {} viscosity and conductivity", k.name()),
            },
            if equilibrium {
                "algebraic"
            } else {
                "transport"
            },
            sec.gas.name()
        ),
        equilibrium,
        max_nut: case.numerics.mu_max / case.file.material.density,
        section: sec,
        radial_model: match case.file.model.radial_distribution {
            RadialDistribution::LunSavage => "SinclairJackson",
            RadialDistribution::CarnahanStarling => "CarnahanStarling",
        },
    })
}

pub(super) fn header(class: &str, location: &str, object: &str) -> String {
    format!(
        "FoamFile\n{{\n    version 2.0;\n    format ascii;\n    class {class};\n    location \"{location}\";\n    object {object};\n}}\n// written by silo-verify {}\n\n",
        env!("CARGO_PKG_VERSION")
    )
}

/// Mesh extents in particle diameters.
struct Extents {
    w: [f64; 2],
    below: f64,
    top: f64,
    n: [usize; 2],
    n_below: usize,
    n_above: usize,
    /// Orifice box in x and y, d.
    orifice: [[f64; 2]; 2],
}

fn extents(case: &TfmCase) -> Extents {
    let g = &case.file.geometry;
    let top = g.height + g.headspace;
    let half = 0.5 * g.orifice;
    let c = [0.5 * g.width[0], 0.5 * g.width[1]];
    Extents {
        w: g.width,
        below: g.below,
        top,
        n: [
            (g.width[0] / g.dx).round() as usize,
            (g.width[1] / g.dx).round() as usize,
        ],
        n_below: (g.below / g.dz_below).round() as usize,
        n_above: (top / g.dz).round() as usize,
        orifice: [[c[0] - half, c[0] + half], [c[1] - half, c[1] + half]],
    }
}

fn block_mesh_dict(case: &TfmCase, e: &Extents) -> String {
    let mut s = header("dictionary", "system", "blockMeshDict");
    let _ = writeln!(s, "scale {};\n\nvertices\n(", case.d);
    for z in [-e.below, 0.0, e.top] {
        for (x, y) in [(0.0, 0.0), (e.w[0], 0.0), (e.w[0], e.w[1]), (0.0, e.w[1])] {
            let _ = writeln!(s, "    ({x} {y} {z})");
        }
    }
    let _ = writeln!(
        s,
        ");\n\nblocks\n(\n    hex (0 1 2 3 4 5 6 7) ({} {} {}) simpleGrading (1 1 1)\n    hex (4 5 6 7 8 9 10 11) ({} {} {}) simpleGrading (1 1 1)\n);\n",
        e.n[0], e.n[1], e.n_below, e.n[0], e.n[1], e.n_above
    );
    let side_x = "        (0 4 7 3)\n        (1 2 6 5)\n        (4 8 11 7)\n        (5 6 10 9)\n";
    let side_y = "        (0 1 5 4)\n        (3 7 6 2)\n        (4 5 9 8)\n        (7 11 10 6)\n";
    s.push_str("boundary\n(\n    walls\n    {\n        type wall;\n        faces\n        (\n");
    s.push_str(side_x);
    s.push_str(side_y);
    s.push_str("        );\n    }\n");
    s.push_str("    outlet\n    {\n        type patch;\n        faces ((0 3 2 1));\n    }\n");
    s.push_str(
        "    atmosphere\n    {\n        type patch;\n        faces ((8 9 10 11));\n    }\n);\n",
    );
    s
}

fn topo_set_dict(case: &TfmCase, e: &Extents) -> String {
    let d = case.d;
    let eps = 0.01 * d;
    let m = |v: f64| v * d;
    let (ox, oy) = (e.orifice[0], e.orifice[1]);
    let mut s = header("dictionary", "system", "topoSetDict");
    // a box in m from corners in d
    let bx = |lo: [f64; 3], hi: [f64; 3]| {
        format!(
            "({} {} {}) ({} {} {})",
            m(lo[0]),
            m(lo[1]),
            m(lo[2]),
            m(hi[0]),
            m(hi[1]),
            m(hi[2])
        )
    };
    let e_d = eps / d;
    let plate = bx([-1.0, -1.0, -e_d], [e.w[0] + 1.0, e.w[1] + 1.0, e_d]);
    let orifice = bx([ox[0], oy[0], -e_d], [ox[1], oy[1], e_d]);
    let silo = bx([-1.0, -1.0, 0.0], [e.w[0] + 1.0, e.w[1] + 1.0, e.top + 1.0]);
    let _ = write!(
        s,
        "actions\n(\n\
    {{ name plateFaces; type faceSet; action new; source boxToFace; box {plate}; }}\n\
    {{ name plateFaces; type faceSet; action subtract; source boxToFace; box {orifice}; }}\n\
    {{ name plate; type faceZoneSet; action new; source setToFaceZone; faceSet plateFaces; }}\n\
    {{ name orificeFaces; type faceSet; action new; source boxToFace; box {orifice}; }}\n\
    {{ name orifice; type faceZoneSet; action new; source setToFaceZone; faceSet orificeFaces; }}\n\
    {{ name siloCells; type cellSet; action new; source boxToCell; box {silo}; }}\n\
    {{ name silo; type cellZoneSet; action new; source setToCellZone; set siloCells; }}\n\
);\n"
    );
    s
}

fn create_baffles_dict() -> String {
    let mut s = header("dictionary", "system", "createBafflesDict");
    s.push_str(
        "internalFacesOnly true;\n\nbaffles\n{\n    plate\n    {\n        type faceZone;\n        zoneName plate;\n        patches\n        {\n            master { name plateTop; type wall; }\n            slave { name plateBottom; type wall; }\n        }\n    }\n}\n",
    );
    s
}

fn set_fields_dict(case: &TfmCase) -> String {
    let d = case.d;
    let nu = case.file.initial.solid_fraction;
    let h = case.file.initial.fill_height * d;
    let mut s = header("dictionary", "system", "setFieldsDict");
    let _ = write!(
        s,
        "defaultFieldValues\n(\n    volScalarFieldValue alpha.air 1\n    volScalarFieldValue alpha.particles 0\n);\n\nregions\n(\n    boxToCell\n    {{\n        box ({} {} 0) ({} {} {h});\n        fieldValues\n        (\n            volScalarFieldValue alpha.air {}\n            volScalarFieldValue alpha.particles {nu}\n        );\n    }}\n);\n",
        -d,
        -d,
        (case.file.geometry.width[0] + 1.0) * d,
        (case.file.geometry.width[1] + 1.0) * d,
        1.0 - nu,
    );
    s
}

/// A `0/` field: internal value and one entry per patch group.
pub(super) fn field(
    class: &str,
    name: &str,
    dims: &str,
    internal: &str,
    patches: &[(&str, String)],
) -> String {
    let mut s = header(class, "0", name);
    let _ = writeln!(
        s,
        "dimensions {dims};\n\ninternalField {internal};\n\nboundaryField\n{{"
    );
    for (p, body) in patches {
        let _ = writeln!(s, "    {p}\n    {{\n{body}    }}");
    }
    s.push_str("}\n");
    s
}

const WALLS: &str = "\"(walls|plateTop|plateBottom)\"";

/// The `0/` fields (written to `0.orig`): walls Johnson-Jackson for the solids, no-slip
/// for the gas; the bottom outlet and the open top at the hydrostatic air pressure.
fn zero_fields(case: &TfmCase, p_top: f64, p_out: f64) -> Vec<(String, String)> {
    let w = &case.file.walls;
    let theta0 = case.file.initial.theta * case.d * case.file.material.gravity;
    let zg = "        type zeroGradient;\n".to_string();
    let calc = |v: &str| format!("        type calculated;\n        value uniform {v};\n");
    let inlet_outlet = |phi: &str, v: &str| {
        format!(
            "        type inletOutlet;\n        phi {phi};\n        inletValue uniform {v};\n        value uniform {v};\n"
        )
    };
    let vol_s = "volScalarField";
    let mut out = Vec::new();
    let alpha_patches = |phase: &str, open: &str| {
        vec![
            (WALLS, zg.clone()),
            ("outlet", inlet_outlet(&format!("phi.{phase}"), open)),
            ("atmosphere", inlet_outlet(&format!("phi.{phase}"), open)),
        ]
    };
    out.push((
        "alpha.particles".into(),
        field(
            vol_s,
            "alpha.particles",
            "[0 0 0 0 0 0 0]",
            "uniform 0",
            &alpha_patches("particles", "0"),
        ),
    ));
    out.push((
        "alpha.air".into(),
        field(
            vol_s,
            "alpha.air",
            "[0 0 0 0 0 0 0]",
            "uniform 1",
            &alpha_patches("air", "1"),
        ),
    ));
    out.push((
        "U.particles".into(),
        field(
            "volVectorField",
            "U.particles",
            "[0 1 -1 0 0 0 0]",
            "uniform (0 0 0)",
            &[
                (
                    WALLS,
                    format!(
                        "        type JohnsonJacksonParticleSlip;\n        specularityCoefficient {};\n        value uniform (0 0 0);\n",
                        w.specularity
                    ),
                ),
                ("outlet", inlet_outlet("phi.particles", "(0 0 0)")),
                ("atmosphere", "        type slip;\n".into()),
            ],
        ),
    ));
    let piov = "        type pressureInletOutletVelocity;\n        phi phi.air;\n        value uniform (0 0 0);\n".to_string();
    out.push((
        "U.air".into(),
        field(
            "volVectorField",
            "U.air",
            "[0 1 -1 0 0 0 0]",
            "uniform (0 0 0)",
            &[
                (WALLS, "        type noSlip;\n".into()),
                ("outlet", piov.clone()),
                ("atmosphere", piov),
            ],
        ),
    ));
    out.push((
        "Theta.particles".into(),
        field(
            vol_s,
            "Theta.particles",
            "[0 2 -2 0 0 0 0]",
            &format!("uniform {theta0}"),
            &[
                (
                    WALLS,
                    format!(
                        "        type JohnsonJacksonParticleTheta;\n        restitutionCoefficient {};\n        specularityCoefficient {};\n        value uniform {theta0};\n",
                        w.restitution, w.specularity
                    ),
                ),
                ("outlet", zg.clone()),
                ("atmosphere", zg.clone()),
            ],
        ),
    ));
    for phase in ["air", "particles"] {
        let t = format!("T.{phase}");
        out.push((
            t.clone(),
            field(
                vol_s,
                &t,
                "[0 0 0 1 0 0 0]",
                "uniform 300",
                &[
                    (WALLS, zg.clone()),
                    ("outlet", inlet_outlet(&format!("phi.{phase}"), "300")),
                    ("atmosphere", inlet_outlet(&format!("phi.{phase}"), "300")),
                ],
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
            field(
                vol_s,
                name,
                dims,
                "uniform 0",
                &[(WALLS, calc("0")), ("\"(outlet|atmosphere)\"", calc("0"))],
            ),
        ));
    }
    out.push((
        "p".into(),
        field(
            vol_s,
            "p",
            "[1 -1 -2 0 0 0 0]",
            &format!("uniform {p_top}"),
            &[
                (WALLS, calc(&p_top.to_string())),
                ("\"(outlet|atmosphere)\"", calc(&p_top.to_string())),
            ],
        ),
    ));
    let prgh = |p: f64| {
        format!("        type prghPressure;\n        p uniform {p};\n        value uniform {p};\n")
    };
    out.push((
        "p_rgh".into(),
        field(
            vol_s,
            "p_rgh",
            "[1 -1 -2 0 0 0 0]",
            &format!("uniform {p_top}"),
            &[
                (
                    WALLS,
                    format!("        type fixedFluxPressure;\n        value uniform {p_top};\n"),
                ),
                ("outlet", prgh(p_out)),
                ("atmosphere", prgh(p_top)),
            ],
        ),
    ));
    out
}

pub(super) fn phase_properties(case: &TfmCase, set: &FoamSettings) -> String {
    let mut s = header("dictionary", "constant", "phaseProperties");
    let _ = write!(
        s,
        "phases (particles air);\n\nparticles\n{{\n    diameterModel constant;\n    constantCoeffs {{ d {}; }}\n    alphaMax {};\n    residualAlpha 1e-6;\n}}\n\nair\n{{\n    diameterModel constant;\n    constantCoeffs {{ d 1; }}\n    residualAlpha 0;\n}}\n\n\
blending {{ default {{ type none; continuousPhase air; }} }}\n\nsigma ((particles and air) 0);\n\naspectRatio ();\n\n\
drag\n(\n    (particles in air)\n    {{\n        type GidaspowErgunWenYu;\n        residualRe 1e-3;\n        swarmCorrection {{ type none; }}\n    }}\n);\n\n\
virtualMass\n(\n    (particles in air)\n    {{\n        type constantCoefficient;\n        Cvm 0.5;\n    }}\n);\n\n\
heatTransfer\n(\n    (particles in air)\n    {{\n        type RanzMarshall;\n        residualAlpha 1e-3;\n    }}\n);\n\n\
lift ();\n\nwallLubrication ();\n\nturbulentDispersion ();\n\npMin 10000;\n",
        case.d, set.alpha_max
    );
    s
}

pub(super) fn thermo(object: &str, rho: f64, mu: f64, cp: f64, mol_weight: f64) -> String {
    let mut s = header("dictionary", "constant", object);
    let _ = write!(
        s,
        "thermoType\n{{\n    type heRhoThermo;\n    mixture pureMixture;\n    transport const;\n    thermo hConst;\n    equationOfState rhoConst;\n    specie specie;\n    energy sensibleInternalEnergy;\n}}\n\n\
mixture\n{{\n    specie {{ molWeight {mol_weight}; }}\n    equationOfState {{ rho {rho}; }}\n    thermodynamics {{ Cp {cp}; Hf 0; }}\n    transport {{ mu {mu}; Pr 0.7; }}\n}}\n"
    );
    s
}

pub(super) fn turbulence_particles(case: &TfmCase, set: &FoamSettings) -> String {
    let m = &case.file.material;
    let (fr, eta, p) = set.jj;
    let mut s = header("dictionary", "constant", "turbulenceProperties.particles");
    let _ = write!(
        s,
        "simulationType RAS;\n\nRAS\n{{\n    RASModel kineticTheory;\n    turbulence on;\n    printCoeffs on;\n\n    kineticTheoryCoeffs\n    {{\n\
        equilibrium {};\n        e {};\n        alphaMax {};\n        alphaMinFriction {};\n        residualAlpha 1e-6;\n        maxNut {};\n\
        viscosityModel {km};\n        conductivityModel {km};\n        granularPressureModel Lun;\n        frictionalStressModel {};\n        radialModel {rm};\n\
        SchaefferCoeffs {{ phi {}; }}\n\
        JohnsonJacksonCoeffs {{ Fr {fr}; eta {eta}; p {p}; phi {}; alphaDeltaMin 0.05; }}\n\
        JohnsonJacksonSchaefferCoeffs {{ Fr {fr}; eta {eta}; p {p}; phi {}; alphaDeltaMin 0.05; }}\n\
        HrenyaSinclairCoeffs {{ L {l}; }}\n    }}\n}}\n",
        if set.equilibrium { "on" } else { "off" },
        m.restitution,
        set.alpha_max,
        set.alpha_min_friction,
        set.max_nut,
        set.friction_model,
        m.internal_friction_deg,
        m.internal_friction_deg,
        m.internal_friction_deg,
        km = set.section.kinetic_model.name(),
        rm = set.radial_model,
        // HrenyaSinclair's length scale: the silo width
        l = case.file.geometry.width[0] * case.d,
    );
    s
}

/// The silo's function objects: the silo cells' solids volume, the orifice's solids mass
/// flux (every step) and the velocity gradient at write times.
const SILO_FUNCTIONS: &str = "\
    siloMass\n    {\n        type volFieldValue;\n        libs (fieldFunctionObjects);\n        writeControl timeStep;\n        writeInterval 1;\n        log false;\n        writeFields false;\n        regionType cellZone;\n        name silo;\n        operation volIntegrate;\n        fields (alpha.particles);\n    }\n\
    orificeFlow\n    {\n        type surfaceFieldValue;\n        libs (fieldFunctionObjects);\n        writeControl timeStep;\n        writeInterval 1;\n        log false;\n        writeFields false;\n        regionType faceZone;\n        name orifice;\n        operation sum;\n        fields (alphaRhoPhi.particles);\n    }\n";

/// The velocity-gradient function object (written at write times, read by the parsers).
pub(super) const GRAD_U_FUNCTION: &str = "\
    gradU\n    {\n        type grad;\n        libs (fieldFunctionObjects);\n        field U.particles;\n        executeControl writeTime;\n        writeControl writeTime;\n        log false;\n    }\n";

fn control_dict(case: &TfmCase, set: &FoamSettings) -> String {
    control_dict_with(case, set, &format!("{SILO_FUNCTIONS}{GRAD_U_FUNCTION}"))
}

/// `controlDict` with the given function objects.
pub(super) fn control_dict_with(case: &TfmCase, set: &FoamSettings, functions: &str) -> String {
    let r = &case.file.run;
    let mut s = header("dictionary", "system", "controlDict");
    let _ = write!(
        s,
        "application twoPhaseEulerFoam;\nstartFrom startTime;\nstartTime 0;\nstopAt endTime;\nendTime {};\n\
deltaT {};\nwriteControl adjustableRunTime;\nwriteInterval {};\npurgeWrite 0;\nwriteFormat ascii;\nwritePrecision 8;\n\
writeCompression off;\ntimeFormat general;\ntimePrecision 8;\nrunTimeModifiable on;\nadjustTimeStep yes;\nmaxCo {};\nmaxDeltaT {};\n\n\
functions\n{{\n{functions}}}\n",
        r.max_time,
        set.section.dt_initial,
        r.sample_interval,
        set.section.max_courant,
        set.section.dt_max.unwrap_or(case.numerics.dt_max),
    );
    s
}

pub(super) fn fv_schemes() -> String {
    let mut s = header("dictionary", "system", "fvSchemes");
    s.push_str(
        "ddtSchemes { default Euler; }\n\ngradSchemes { default Gauss linear; }\n\n\
divSchemes\n{\n    default Gauss linear;\n    \"div\\(phi,alpha.*\\)\" Gauss vanLeer;\n    \"div\\(phir,alpha.*\\)\" Gauss vanLeer;\n\
    \"div\\(alphaRhoPhi.*,U.*\\)\" Gauss limitedLinearV 1;\n    \"div\\(phi.*,U.*\\)\" Gauss limitedLinearV 1;\n\
    \"div\\(alphaRhoPhi.*,(h|e).*\\)\" Gauss limitedLinear 1;\n    \"div\\(alphaRhoPhi.*,K.*\\)\" Gauss limitedLinear 1;\n\
    \"div\\(alphaPhi.*,p\\)\" Gauss limitedLinear 1;\n    \"div\\(alphaRhoPhi.*,Theta.*\\)\" Gauss limitedLinear 1;\n}\n\n\
laplacianSchemes { default Gauss linear uncorrected; bounded Gauss linear uncorrected; }\n\n\
interpolationSchemes { default linear; }\n\nsnGradSchemes { default uncorrected; bounded uncorrected; }\n",
    );
    s
}

fn fv_solution(set: &FoamSettings) -> String {
    fv_solution_with(set, "solver GAMG;\n        smoother DIC;", "")
}

/// `fvSolution` with the pressure solver `p_solver` (its `solver` and smoother or
/// preconditioner lines) and `pimple_extra` added to the PIMPLE dictionary (a closed box's
/// pressure reference).
pub(super) fn fv_solution_with(set: &FoamSettings, p_solver: &str, pimple_extra: &str) -> String {
    let mut s = header("dictionary", "system", "fvSolution");
    let _ = write!(
        s,
        "solvers\n{{\n\
    \"alpha.*\"\n    {{\n        nAlphaCorr 1;\n        nAlphaSubCycles 2;\n        smoothLimiter 0.1;\n        implicitPhasePressure yes;\n        solver smoothSolver;\n        smoother symGaussSeidel;\n        tolerance 1e-9;\n        relTol 0;\n        minIter 1;\n    }}\n\
    p_rgh\n    {{\n        {p_solver}\n        tolerance 1e-8;\n        relTol 0;\n    }}\n\
    p_rghFinal\n    {{\n        $p_rgh;\n        relTol 0;\n    }}\n\
    \"U.*\"\n    {{\n        solver smoothSolver;\n        smoother symGaussSeidel;\n        tolerance 1e-5;\n        relTol 0;\n        minIter 1;\n    }}\n\
    \"(h|e).*\"\n    {{\n        solver smoothSolver;\n        smoother symGaussSeidel;\n        tolerance 1e-6;\n        relTol 0;\n        minIter 1;\n        maxIter {};\n    }}\n\
    \"Theta.*\"\n    {{\n        solver smoothSolver;\n        smoother symGaussSeidel;\n        tolerance 1e-6;\n        relTol 0;\n        minIter 1;\n    }}\n}}\n\n\
PIMPLE\n{{\n    nOuterCorrectors 3;\n    nCorrectors 1;\n    nNonOrthogonalCorrectors 0;\n    nEnergyCorrectors 1;\n{pimple_extra}}}\n\n\
relaxationFactors {{ equations {{ \".*\" 1; }} }}\n",
        set.section.energy_max_iter
    );
    s
}

pub(super) fn decompose_par_dict(ranks: usize) -> String {
    let mut s = header("dictionary", "system", "decomposeParDict");
    let _ = write!(
        s,
        "numberOfSubdomains {ranks};\nmethod simple;\nsimpleCoeffs\n{{\n    n (1 1 {ranks});\n    delta 0.001;\n}}\n"
    );
    s
}

/// `Allrun`: the case rerun by hand, in the order the driver runs it (the fields are
/// written as `0.orig` and copied to `0` after createBaffles, which rewrites `0/`).
fn allrun(case: &TfmCase, ranks: usize) -> String {
    let solver = if ranks > 1 {
        format!(
            "decomposePar > log.decomposePar 2>&1\n\
             mpirun --allow-run-as-root -np {ranks} twoPhaseEulerFoam -parallel > log.twoPhaseEulerFoam 2>&1\n\
             reconstructPar > log.reconstructPar 2>&1\n"
        )
    } else {
        "twoPhaseEulerFoam > log.twoPhaseEulerFoam 2>&1\n".to_string()
    };
    format!(
        "#!/bin/sh\n\
         # Reruns this OpenFOAM v1912 case (Debian package `openfoam`) by hand, in the order\n\
         # silo-verify ran it: `sh Allrun` in this directory. The solver runs to endTime =\n\
         # run.max_time = {max_time} s; silo-verify stopped it earlier, once run.stop_fraction =\n\
         # {stop} of the silo mass had left (the analysed stop time is `simulated_seconds` in\n\
         # the result's summary.json). Open case.foam in ParaView.\n\
         set -e\n\
         cd \"$(dirname \"$0\")\"\n\
         export WM_PROJECT_DIR=\"${{WM_PROJECT_DIR:-/usr/share/openfoam}}\"\n\
         blockMesh > log.blockMesh 2>&1\n\
         topoSet > log.topoSet 2>&1\n\
         createBaffles -overwrite > log.createBaffles 2>&1\n\
         rm -rf 0 && cp -r 0.orig 0\n\
         setFields > log.setFields 2>&1\n\
         {solver}",
        max_time = case.file.run.max_time,
        stop = case.file.run.stop_fraction,
    )
}

/// The `constant/` files of a case (silo or box): the phases, both thermophysical
/// models, both turbulence models (kinetic theory for the particles) and gravity.
pub(super) fn constant_files(case: &TfmCase, set: &FoamSettings) -> Vec<(String, String)> {
    let g = case.file.material.gravity;
    let (rho_g, mu_g) = set.gas.properties();
    vec![
        (
            "constant/phaseProperties".into(),
            phase_properties(case, set),
        ),
        (
            "constant/thermophysicalProperties.particles".into(),
            thermo(
                "thermophysicalProperties.particles",
                case.file.material.density,
                0.0,
                6000.0,
                100.0,
            ),
        ),
        (
            "constant/thermophysicalProperties.air".into(),
            // ρ c_p kept at air's so the (irrelevant) energy equation stays well posed
            thermo(
                "thermophysicalProperties.air",
                rho_g,
                mu_g,
                1007.0 * 1.177 / rho_g,
                28.9,
            ),
        ),
        (
            "constant/turbulenceProperties.particles".into(),
            turbulence_particles(case, set),
        ),
        (
            "constant/turbulenceProperties.air".into(),
            header("dictionary", "constant", "turbulenceProperties.air")
                + "simulationType laminar;\n",
        ),
        (
            "constant/g".into(),
            header("uniformDimensionedVectorField", "constant", "g")
                + &format!("dimensions [0 1 -2 0 0 0 0];\nvalue (0 0 {});\n", -g),
        ),
    ]
}

/// Writes the OpenFOAM case of `case` into `dir` (replaced if present). `0/` is written
/// as `0.orig` and copied to `0` by the runner after createBaffles.
pub fn write_case(case: &TfmCase, set: &FoamSettings, dir: &Path, ranks: usize) -> Result<()> {
    let (h, dz) = (case.file.initial.fill_height, case.file.geometry.dz);
    if ((h / dz) - (h / dz).round()).abs() > 1e-9 {
        anyhow::bail!(
            "{}: key `initial.fill_height`: {h} d is not a whole number of {dz} d cells; the OpenFOAM case fills whole cells (setFields boxToCell), the native solver part of the top one: make it a multiple of geometry.dz to compare the two",
            case.source
        );
    }
    if dir.exists() {
        std::fs::remove_dir_all(dir)?;
    }
    for sub in ["0.orig", "constant", "system"] {
        std::fs::create_dir_all(dir.join(sub))?;
    }
    let e = extents(case);
    let g = case.file.material.gravity;
    let (rho_g, _) = set.gas.properties();
    let p_top = 1e5;
    let p_out = p_top + rho_g * g * (e.top + e.below) * case.d;
    let files: Vec<(String, String)> = vec![
        ("system/blockMeshDict".into(), block_mesh_dict(case, &e)),
        ("system/topoSetDict".into(), topo_set_dict(case, &e)),
        ("system/createBafflesDict".into(), create_baffles_dict()),
        ("system/setFieldsDict".into(), set_fields_dict(case)),
        ("system/controlDict".into(), control_dict(case, set)),
        ("system/fvSchemes".into(), fv_schemes()),
        ("system/fvSolution".into(), fv_solution(set)),
        (
            "system/decomposeParDict".into(),
            decompose_par_dict(ranks.max(1)),
        ),
        ("case.foam".into(), String::new()),
        ("Allrun".into(), allrun(case, ranks)),
    ];
    let files = [files, constant_files(case, set)].concat();
    for (name, text) in files {
        std::fs::write(dir.join(&name), text).with_context(|| format!("writing {name}"))?;
    }
    for (name, text) in zero_fields(case, p_top, p_out) {
        std::fs::write(dir.join("0.orig").join(&name), text)?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Running
// ---------------------------------------------------------------------------------------

/// The OpenFOAM tools the driver runs, checked before anything is written.
const TOOLS: [&str; 5] = [
    "blockMesh",
    "topoSet",
    "createBaffles",
    "setFields",
    "twoPhaseEulerFoam",
];

/// Errors with the install command when an OpenFOAM tool is missing from PATH.
pub fn check_installation(ranks: usize) -> Result<()> {
    check_installation_in(std::env::var_os("PATH").unwrap_or_default(), ranks)
}

/// [`check_installation`] against a given PATH.
pub fn check_installation_in(path: std::ffi::OsString, ranks: usize) -> Result<()> {
    let mut need: Vec<&str> = TOOLS.to_vec();
    if ranks > 1 {
        need.extend(["decomposePar", "reconstructPar", "mpirun"]);
    }
    let missing: Vec<&str> = need
        .into_iter()
        .filter(|t| crate::backend::process::on_path(&path, t).is_none())
        .collect();
    if !missing.is_empty() {
        bail!(
            "OpenFOAM is not installed or not on PATH (missing: {}); install OpenFOAM v1912 with \
             `sudo apt-get install -y openfoam openmpi-bin` (or scripts/install-deps.sh)",
            missing.join(", ")
        );
    }
    Ok(())
}

/// A failure of an OpenFOAM run: the tool, the simulated time reached and the log line.
pub(super) fn failure(tool: &str, log: &Path, text: &str, what: &str) -> anyhow::Error {
    let time = last_time(text).map_or("before the first step".into(), |t| format!("at t = {t} s"));
    let line = text
        .lines()
        .find(|l| {
            l.contains("FOAM FATAL") || l.contains("sigFpe::sigHandler") || l.contains("= nan")
        })
        .or_else(|| text.lines().rev().find(|l| !l.trim().is_empty()))
        .unwrap_or("")
        .trim()
        .to_string();
    anyhow::anyhow!(
        "OpenFOAM {tool} {what} {time}: `{line}` (log: {})",
        log.display()
    )
}

/// The last `Time = t` of a solver log.
pub fn last_time(log: &str) -> Option<f64> {
    log.lines().rev().find_map(|l| {
        l.strip_prefix("Time = ")
            .and_then(|t| t.trim().parse().ok())
    })
}

/// Scans a solver log for the failures a finished-looking run can hide: a NaN residual,
/// negative or overfull solids fraction (above OpenFOAM's `alpha_max` + 0.05), a Courant
/// blow-up. Returns the offending line.
pub fn log_failure(log: &str, alpha_max: f64) -> Option<String> {
    for l in log.lines() {
        let t = l.trim();
        if t.contains("FOAM FATAL") || t.contains("sigFpe::sigHandler") {
            return Some(t.into());
        }
        if t.contains("= nan") || t.contains("= -nan") || t.contains(" nan,") {
            return Some(format!("NaN: {t}"));
        }
        // alpha.particles volume fraction = 0.4  Min(alpha.particles) = 0  Max(alpha.particles) = 0.6
        if t.starts_with("alpha.particles volume fraction") {
            let v: Vec<f64> = t
                .split('=')
                .skip(1)
                .filter_map(|w| w.split_whitespace().next()?.parse().ok())
                .collect();
            if v.len() == 3 && (v[1] < -1e-3 || v[2] > alpha_max + 0.05) {
                return Some(format!("solids fraction out of bounds: {t}"));
            }
        }
        if let Some(rest) = t.strip_prefix("Courant Number mean: ")
            && let Some(max) = rest
                .split_whitespace()
                .nth(2)
                .and_then(|w| w.parse::<f64>().ok())
            && max > 5.0
        {
            return Some(format!("Courant blow-up: {t}"));
        }
    }
    None
}

/// The error of a solver log that [`log_failure`] flagged.
pub(super) fn diverged(text: &str, line: &str, log: &Path) -> anyhow::Error {
    anyhow::anyhow!(
        "OpenFOAM twoPhaseEulerFoam diverged at t = {} s: `{line}` (log: {}); no result written",
        last_time(text).unwrap_or(0.0),
        log.display()
    )
}

/// Runs one OpenFOAM tool in the case directory with a log `log.<tool>`.
pub(super) fn run_tool(dir: &Path, tool: &str, args: &[&str], timeout: Duration) -> Result<()> {
    let log = dir.join(format!("log.{tool}"));
    let mut child = command(dir, tool, args, &log)?;
    let ended = child.supervise(Instant::now(), timeout, Duration::from_millis(50), || {
        Ok(Tick::Continue)
    })?;
    let Ended::Exited(status) = ended else {
        bail!("OpenFOAM {tool} was stopped in {}", dir.display());
    };
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    if !status.success() || text.contains("FOAM FATAL") {
        return Err(failure(tool, &log, &text, "failed"));
    }
    Ok(())
}

pub(super) fn command(dir: &Path, tool: &str, args: &[&str], log: &Path) -> Result<Running> {
    let mut cmd = std::process::Command::new(tool);
    cmd.args(args).current_dir(dir);
    if std::env::var_os("WM_PROJECT_DIR").is_none() {
        cmd.env("WM_PROJECT_DIR", WM_PROJECT_DIR);
    }
    process::spawn(cmd, &format!("OpenFOAM {tool}"), log)
        .with_context(|| format!("in {}", dir.display()))
}

pub(super) fn copy_dir(from: &Path, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        std::fs::copy(e.path(), to.join(e.file_name()))?;
    }
    Ok(())
}

/// The silo-mass function object's output, relative to the case directory.
const SILO_DAT: &str = "postProcessing/siloMass/0/volFieldValue.dat";

/// Reads the `volIntegrate(alpha.particles)` rows of the silo cell zone: (t s, ∫α dV m³).
pub fn read_silo_volume(dir: &Path) -> Vec<(f64, f64)> {
    read_dat(&dir.join(SILO_DAT))
}

/// Reads the orifice `sum(alphaRhoPhi.particles)` rows: (t s, kg/s through the faceZone).
pub fn read_orifice_flow(dir: &Path) -> Vec<(f64, f64)> {
    read_dat(&dir.join("postProcessing/orificeFlow/0/surfaceFieldValue.dat"))
}

/// Two-column function-object output (comments `#`), tolerant of a last partial line.
fn read_dat(path: &Path) -> Vec<(f64, f64)> {
    parse_dat(&std::fs::read_to_string(path).unwrap_or_default())
}

/// The (first column, second column) rows of function-object text.
fn parse_dat(text: &str) -> Vec<(f64, f64)> {
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .filter_map(|l| {
            let mut w = l.split_whitespace();
            Some((w.next()?.parse().ok()?, w.next()?.parse().ok()?))
        })
        .collect()
}

/// Runs the OpenFOAM case of a TFM case and writes `OUT/<case>/<backend>/` through the
/// continuum result writer. The case directory `OUT/<case>/<backend>.work/` keeps every
/// log and time directory (open `case.foam` in ParaView).
pub fn run_openfoam_case(
    case: &TfmCase,
    opts: &crate::options::RunOptions,
    backend: Backend,
    ranks: usize,
    timeout: Duration,
) -> Result<PathBuf> {
    let set = settings_for(case, backend.openfoam_gas())?;
    let backend = backend.name();
    check_installation(ranks)?;
    let work = opts.out.join(&case.name).join(format!("{backend}.work"));
    write_case(case, &set, &work, ranks)?;
    let t_start = Instant::now();
    let mesh_timeout = timeout.min(Duration::from_secs(600));
    run_tool(&work, "blockMesh", &[], mesh_timeout)?;
    run_tool(&work, "topoSet", &[], mesh_timeout)?;
    run_tool(&work, "createBaffles", &["-overwrite"], mesh_timeout)?;
    copy_dir(&work.join("0.orig"), &work.join("0"))?;
    run_tool(&work, "setFields", &[], mesh_timeout)?;
    if ranks > 1 {
        run_tool(&work, "decomposePar", &[], mesh_timeout)?;
    }
    let mesh = read_mesh(&work)?;
    let m0 = initial_mass(case, &work, &mesh)?;
    let (end_reason, wall) = run_solver(case, opts, &work, ranks, timeout, m0, t_start)?;
    if ranks > 1 {
        run_tool(&work, "reconstructPar", &[], mesh_timeout)?;
    }
    collect_result(
        case, opts, backend, &set, &work, &mesh, m0, end_reason, wall, ranks,
    )
}

/// Solids mass in the silo cells (above the plate) at t = 0, kg.
fn initial_mass(case: &TfmCase, work: &Path, mesh: &Mesh) -> Result<f64> {
    Ok(
        read_internal_scalars(&work.join("0/alpha.particles"), mesh.boxes.len())?
            .iter()
            .zip(&mesh.boxes)
            .filter(|(_, b)| 0.5 * (b.0[2] + b.1[2]) > 0.0)
            .map(|(a, b)| a * volume(b))
            .sum::<f64>()
            * case.file.material.density,
    )
}

/// Re-analyses a finished run kept in `OUT/<case>/<backend>.work/` without running
/// OpenFOAM again (after a change of the analysis): the wall time and ranks are those of
/// the result it replaces (`summary.json`), else the log's last `ClockTime`.
pub fn reanalyse_openfoam_case(
    case: &TfmCase,
    opts: &crate::options::RunOptions,
    backend: Backend,
) -> Result<PathBuf> {
    let set = settings_for(case, backend.openfoam_gas())?;
    let backend = backend.name();
    let work = opts.out.join(&case.name).join(format!("{backend}.work"));
    let log = std::fs::read_to_string(work.join("log.twoPhaseEulerFoam"))
        .with_context(|| format!("{}: no solver log to re-analyse", work.display()))?;
    if let Some(line) = log_failure(&log, set.alpha_max) {
        return Err(diverged(&log, &line, &work.join("log.twoPhaseEulerFoam")));
    }
    let old: Option<serde_json::Value> =
        std::fs::read_to_string(opts.out.join(&case.name).join(backend).join("summary.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok());
    let clock = log.lines().rev().find_map(|l| {
        l.split("ClockTime = ")
            .nth(1)?
            .split_whitespace()
            .next()?
            .parse()
            .ok()
    });
    let wall = old
        .as_ref()
        .and_then(|o| o["wall_seconds"].as_f64())
        .or(clock)
        .unwrap_or(f64::NAN);
    let ranks = old
        .as_ref()
        .and_then(|o| o["threads"].as_u64())
        .unwrap_or(1) as usize;
    let mesh = read_mesh(&work)?;
    let m0 = initial_mass(case, &work, &mesh)?;
    let frac = read_silo_volume(&work)
        .last()
        .map_or(0.0, |r| 1.0 - case.file.material.density * r.1 / m0);
    let finished = log.lines().rev().take(5).any(|l| l.trim() == "End");
    let end = if frac >= case.file.run.stop_fraction {
        "stop_fraction"
    } else if finished {
        "max_time"
    } else {
        bail!(
            "{}: the kept run neither reached run.stop_fraction ({:.3} discharged) nor ended (a timeout or an interruption); rerun it without --reanalyse",
            work.display(),
            frac
        );
    };
    collect_result(
        case, opts, backend, &set, &work, &mesh, m0, end, wall, ranks,
    )
}

/// Runs twoPhaseEulerFoam, watching the silo mass: stops the run at `run.stop_fraction`,
/// on a failure in the log, or at the timeout.
fn run_solver(
    case: &TfmCase,
    opts: &crate::options::RunOptions,
    work: &Path,
    ranks: usize,
    timeout: Duration,
    m0: f64,
    t_start: Instant,
) -> Result<(&'static str, f64)> {
    let log = work.join("log.twoPhaseEulerFoam");
    let mut child = if ranks > 1 {
        let mut args = vec![];
        if crate::backend::process::is_root() {
            args.push("--allow-run-as-root");
        }
        let n = ranks.to_string();
        args.extend(["-np", n.as_str(), "twoPhaseEulerFoam", "-parallel"]);
        command(work, "mpirun", &args, &log)?
    } else {
        command(work, "twoPhaseEulerFoam", &[], &log)?
    };
    let run = &case.file.run;
    let rho = case.file.material.density;
    let alpha_max = alpha_max_of(case);
    let mut bar =
        crate::output::progress::progress_bar(opts.quiet, &format!("{} (OpenFOAM)", case.name));
    let mut end_reason = "max_time";
    let mut log_tail = LogTail {
        path: log.clone(),
        offset: 0,
    };
    // the newest silo-mass row, read from what the function object appended
    let mut silo_tail = LogTail {
        path: work.join(SILO_DAT),
        offset: 0,
    };
    let mut last_row: Option<(f64, f64)> = None;
    // the timeout is checked here, to say how far the run got
    let ended = child.supervise(t_start, Duration::MAX, Duration::from_secs(1), || {
        // scan only the complete lines appended since the last look
        let new = log_tail.read_new();
        if let Some(line) = log_failure(&new, alpha_max) {
            let text = std::fs::read_to_string(&log).unwrap_or_default();
            return Err(diverged(&text, &line, &log));
        }
        if let Some(&row) = parse_dat(&silo_tail.read_new()).last() {
            last_row = Some(row);
        }
        let frac = last_row.map_or(0.0, |r| 1.0 - rho * r.1 / m0);
        let t = last_row.map_or(0.0, |r| r.0);
        bar.set_position(
            (1000.0 * (frac / run.stop_fraction).max(t / run.max_time).min(1.0)) as u64,
        );
        bar.set_message(format!("t={t:.3} s discharged={frac:.3}"));
        if frac >= run.stop_fraction {
            end_reason = "stop_fraction";
            return Ok(Tick::Stop);
        }
        if t_start.elapsed() > timeout {
            bail!(
                "OpenFOAM twoPhaseEulerFoam ran past its timeout of {:.0} s at t = {t} s with {frac:.3} discharged (log: {}); no result written; raise --timeout",
                timeout.as_secs_f64(),
                log.display()
            );
        }
        Ok(Tick::Continue)
    })?;
    let status = match ended {
        Ended::Exited(st) => Some(st),
        Ended::Stopped => None,
    };
    bar.finish_and_clear();
    let wall = t_start.elapsed().as_secs_f64();
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    if let Some(st) = status {
        if let Some(line) = log_failure(&text, alpha_max) {
            return Err(diverged(&text, &line, &log));
        }
        if !st.success() {
            return Err(failure("twoPhaseEulerFoam", &log, &text, "crashed"));
        }
    }
    Ok((end_reason, wall))
}

#[allow(clippy::too_many_arguments)]
fn collect_result(
    case: &TfmCase,
    opts: &crate::options::RunOptions,
    backend: &str,
    set: &FoamSettings,
    work: &Path,
    mesh: &Mesh,
    m0: f64,
    end_reason: &'static str,
    wall: f64,
    ranks: usize,
) -> Result<PathBuf> {
    let t_unit = case.time_unit();
    let m_p = case.particle_mass();
    let rho = case.file.material.density;
    let rows = read_silo_volume(work);
    let flow = read_orifice_flow(work);
    if rows.len() < 2 || flow.len() < 2 {
        bail!(
            "{}: OpenFOAM wrote no silo-mass or orifice-flow rows ({}); the run did not start (log: {})",
            case.source,
            work.join("postProcessing").display(),
            work.join("log.twoPhaseEulerFoam").display()
        );
    }
    // discharge events: the solids mass through the orifice in each time step (the flux
    // of the step times its length; the face zone's normal points up, into the silo), the
    // same quantity the native solver counts
    let mut events = Vec::with_capacity(flow.len());
    let mut t_prev = 0.0;
    let mut through_orifice = 0.0;
    for &(t, phi) in &flow {
        let dm = -phi * (t - t_prev);
        through_orifice += dm;
        events.push((t / t_unit, dm / m_p));
        t_prev = t;
    }
    let simulated = flow
        .last()
        .map_or(0.0, |r| r.0)
        .min(rows.last().map_or(0.0, |r| r.0));
    let left_silo = m0 - rho * rows.last().map_or(0.0, |r| r.1);
    let balance = (through_orifice - left_silo) / m0;
    let mut warnings = vec![format!(
        "OpenFOAM runs {}, not the native model; the gas phase is {}",
        set.label,
        set.gas.name()
    )];
    if balance.abs() > 0.01 {
        warnings.push(format!(
            "solids mass balance: {:.2} % of the initial mass left the silo cells but not through the orifice face zone (through a wall patch); the rate counts the orifice only",
            -100.0 * balance
        ));
    }
    let grids = ComparisonGrids::for_case(case);
    let mut frames = Vec::new();
    for (t, tdir) in time_dirs(work)? {
        if t > simulated + 1e-9 {
            continue; // written after the last complete function-object row
        }
        let Some((cells, stress)) = read_time(case, set, &tdir, mesh)? else {
            continue;
        };
        frames.push(grids.sample(t / t_unit, &cells, &stress));
    }
    let log = std::fs::read_to_string(work.join("log.twoPhaseEulerFoam")).unwrap_or_default();
    let steps = log.lines().filter(|l| l.starts_with("Time = ")).count() as u64;
    let version = log
        .lines()
        .find_map(|l| {
            l.trim()
                .strip_prefix("Build  :")
                .or(l.trim().strip_prefix("Build :"))
        })
        .map(|v| v.trim().to_string())
        .unwrap_or_else(|| "v1912 (Build line not found)".into());
    let details = serde_json::json!({
        "openfoam": {
            "version": version,
            "solver": "twoPhaseEulerFoam",
            "case_directory": work.display().to_string(),
            "ranks": ranks,
            "settings": set,
            "mapping": MAPPING.iter().map(|(a, b, c)| serde_json::json!({"native": a, "openfoam": b, "note": c})).collect::<Vec<_>>(),
        },
        "mass_balance": {
            "initial_kg": m0,
            "left_silo_kg": left_silo,
            "through_orifice_kg": through_orifice,
            "relative_difference": balance,
        },
    });
    let details = crate::result::continuum::json_object(details);
    write_continuum_result(
        case,
        opts,
        ContinuumRun {
            backend: backend.into(),
            model: set.label.clone(),
            events,
            frames,
            initial_mass_kg: m0,
            simulated_seconds: simulated,
            wall_seconds: wall,
            cells: mesh.boxes.len(),
            steps,
            threads: ranks,
            end_reason: end_reason.into(),
            warnings,
            details,
            fields3d: None,
        },
    )
}

/// Time directories (t > 0) of a case, sorted.
pub(super) fn time_dirs(work: &Path) -> Result<Vec<(f64, PathBuf)>> {
    let mut out: Vec<(f64, PathBuf)> = std::fs::read_dir(work)?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let t: f64 = e.file_name().to_str()?.parse().ok()?;
            (t > 0.0 && e.path().join("alpha.particles").exists()).then(|| (t, e.path()))
        })
        .collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(out)
}

/// Cells (reduced units) and per-cell stress fields (`STRESS_FIELDS` order) of one time.
type TimeFields = (Vec<CellSample>, Vec<Vec<f64>>);

/// One written time of OpenFOAM fields as comparison cells and the stress fields, or
/// `None` when a field of it is incomplete (the run was stopped while writing).
fn read_time(
    case: &TfmCase,
    set: &FoamSettings,
    tdir: &Path,
    mesh: &Mesh,
) -> Result<Option<TimeFields>> {
    let n = mesh.boxes.len();
    let (Ok(alpha), Ok(u), Ok(theta), Ok(nut), Ok(grad)) = (
        read_internal_scalars(&tdir.join("alpha.particles"), n),
        read_internal_vectors(&tdir.join("U.particles"), n, 3),
        read_internal_scalars(&tdir.join("Theta.particles"), n),
        read_internal_scalars(&tdir.join("nut.particles"), n),
        read_internal_vectors(&tdir.join("grad(U.particles)"), n, 9),
    ) else {
        return Ok(None);
    };
    let d = case.d;
    let v_unit = (case.file.material.gravity * d).sqrt();
    let m = &case.file.material;
    let rho = m.density;
    let e = m.restitution;
    let cells: Vec<CellSample> = (0..n)
        .map(|c| {
            let (lo, hi) = mesh.boxes[c];
            CellSample {
                lo: lo.map(|x| x / d),
                hi: hi.map(|x| x / d),
                solid_fraction: alpha[c].max(0.0),
                vel: [u[c][0] / v_unit, u[c][1] / v_unit, u[c][2] / v_unit],
            }
        })
        .collect();
    let mut stress = vec![vec![0.0; n]; crate::result::continuum::STRESS_FIELDS.len()];
    for c in 0..n {
        let a = alpha[c].max(0.0);
        let g0 = set.radial_distribution(a);
        let p_kin = foam::lun_pressure(rho, a, theta[c], e, g0);
        let p_f = frictional_pressure(set, a);
        let lambda_kin = foam::bulk_viscosity_kinematic(a, d, g0, e, theta[c]);
        // grad(U)_ij = ∂U_j/∂x_i; D = sym
        let gr: &[f64; 9] = grad[c].as_slice().try_into().with_context(|| {
            format!(
                "{}: grad(U.particles) row {c} is not 9 components",
                tdir.display()
            )
        })?;
        let dten = strain_tensor(gr);
        let mu = rho * nut[c];
        let sig = total_stress(p_kin + p_f, rho * lambda_kin - 2.0 / 3.0 * mu, mu, &dten);
        for (o, v) in stress.iter_mut().zip(sig) {
            o[c] = v;
        }
        stress[8][c] = theta[c];
        stress[9][c] = mu;
        stress[10][c] = p_f;
    }
    Ok(Some((cells, stress)))
}

impl FoamSettings {
    /// g0 of the `radialModel` the driver writes, at α (with the run's alphaMax).
    pub fn radial_distribution(&self, alpha: f64) -> f64 {
        match self.radial_model {
            "CarnahanStarling" => crate::tfm::closures::carnahan_starling(alpha),
            _ => foam::radial_distribution(alpha, self.alpha_min_friction, self.alpha_max),
        }
    }
}

/// OpenFOAM's frictional pressure of the model it runs, Pa (with the run's alphaMax).
pub fn frictional_pressure(set: &FoamSettings, alpha: f64) -> f64 {
    foam::frictional_pressure(
        set.friction_model,
        alpha,
        set.alpha_min_friction,
        set.alpha_max,
        set.jj,
    )
}

// ---------------------------------------------------------------------------------------
// Parsing ASCII OpenFOAM files
// ---------------------------------------------------------------------------------------

/// Cell boxes of a hexahedral mesh, m: (lo, hi) per cell.
pub struct Mesh {
    pub boxes: Vec<([f64; 3], [f64; 3])>,
}

pub(super) fn volume(b: &([f64; 3], [f64; 3])) -> f64 {
    (b.1[0] - b.0[0]) * (b.1[1] - b.0[1]) * (b.1[2] - b.0[2])
}

/// The text after the FoamFile header (comments stripped).
fn body(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(i) = rest.find("/*") {
        out.push_str(&rest[..i]);
        rest = rest[i..].find("*/").map_or("", |j| &rest[i + j + 2..]);
    }
    out.push_str(rest);
    let no_line_comments: String = out
        .lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n");
    match no_line_comments.find("FoamFile") {
        Some(i) => {
            let after = &no_line_comments[i..];
            after
                .find('}')
                .map_or(String::new(), |j| after[j + 1..].to_string())
        }
        None => no_line_comments,
    }
}

/// Numbers of an OpenFOAM list `N ( ... )` starting at its count, with parentheses of
/// sub-lists ignored: a flat sequence of tokens.
fn list_tokens(s: &str) -> Result<(usize, Vec<&str>)> {
    let s = s.trim_start();
    let open = s.find('(').context("no list")?;
    let n: usize = s[..open].trim().parse().context("list without a count")?;
    let mut depth = 0usize;
    let mut end = None;
    for (i, ch) in s[open..].char_indices() {
        match ch {
            '(' => depth += 1,
            ')' => {
                depth -= 1;
                if depth == 0 {
                    end = Some(open + i);
                    break;
                }
            }
            _ => {}
        }
    }
    let end = end.context("unterminated list")?;
    let toks = s[open + 1..end]
        .split(|c: char| c.is_whitespace() || c == '(' || c == ')')
        .filter(|t| !t.is_empty())
        .collect();
    Ok((n, toks))
}

fn parse_f64s(toks: &[&str]) -> Result<Vec<f64>> {
    toks.iter()
        .map(|t| {
            t.parse::<f64>()
                .with_context(|| format!("not a number: `{t}`"))
        })
        .collect()
}

fn read_polymesh(dir: &Path, name: &str) -> Result<String> {
    let p = dir.join("constant/polyMesh").join(name);
    let text = std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
    Ok(body(&text))
}

/// Reads points, faces, owner and neighbour (ASCII) into axis-aligned cell boxes.
pub fn read_mesh(dir: &Path) -> Result<Mesh> {
    let points_text = read_polymesh(dir, "points")?;
    let (np, pt) = list_tokens(&points_text)?;
    let pv = parse_f64s(&pt)?;
    if pv.len() != 3 * np {
        bail!(
            "{}: points: {} values for {np} points",
            dir.display(),
            pv.len()
        );
    }
    let faces_text = read_polymesh(dir, "faces")?;
    let faces = parse_faces(&faces_text)?;
    let owner = read_labels(&read_polymesh(dir, "owner")?)?;
    let neighbour = read_labels(&read_polymesh(dir, "neighbour")?)?;
    let n_cells = owner.iter().copied().max().map_or(0, |m| m + 1);
    let mut boxes = vec![([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]); n_cells];
    let mut grow = |c: usize, f: &[usize]| {
        for &p in f {
            for ax in 0..3 {
                let x = pv[3 * p + ax];
                boxes[c].0[ax] = boxes[c].0[ax].min(x);
                boxes[c].1[ax] = boxes[c].1[ax].max(x);
            }
        }
    };
    for (f, &o) in owner.iter().enumerate() {
        grow(o, &faces[f]);
        if let Some(&nb) = neighbour.get(f) {
            grow(nb, &faces[f]);
        }
    }
    Ok(Mesh { boxes })
}

fn read_labels(text: &str) -> Result<Vec<usize>> {
    let (n, toks) = list_tokens(text)?;
    let v: Vec<usize> = toks
        .iter()
        .map(|t| {
            t.parse::<usize>()
                .with_context(|| format!("not a label: `{t}`"))
        })
        .collect::<Result<_>>()?;
    if v.len() != n {
        bail!("label list: {} entries for {n}", v.len());
    }
    Ok(v)
}

/// `N ( 4(a b c d) ... )` into point lists.
fn parse_faces(text: &str) -> Result<Vec<Vec<usize>>> {
    let s = text.trim_start();
    let open = s.find('(').context("faces: no list")?;
    let n: usize = s[..open].trim().parse().context("faces: no count")?;
    let mut faces = Vec::with_capacity(n);
    let mut rest = &s[open + 1..];
    for _ in 0..n {
        let o = rest.find('(').context("faces: truncated")?;
        let c = rest[o..].find(')').context("faces: truncated")? + o;
        faces.push(
            rest[o + 1..c]
                .split_whitespace()
                .map(|t| t.parse::<usize>().context("faces: bad label"))
                .collect::<Result<Vec<_>>>()?,
        );
        rest = &rest[c + 1..];
    }
    Ok(faces)
}

/// The `internalField` of a vol field: `uniform v` or `nonuniform List<T> N (...)`.
fn internal_field(path: &Path, n: usize, width: usize) -> Result<Vec<f64>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let b = body(&text);
    let i = b
        .find("internalField")
        .with_context(|| format!("{}: no internalField", path.display()))?;
    let rest = b[i + "internalField".len()..].trim_start();
    if let Some(u) = rest.strip_prefix("uniform") {
        let end = u.find(';').context("uniform without ;")?;
        let toks: Vec<&str> = u[..end]
            .split(|c: char| c.is_whitespace() || c == '(' || c == ')')
            .filter(|t| !t.is_empty())
            .collect();
        let v = parse_f64s(&toks)?;
        if v.len() != width {
            bail!(
                "{}: uniform value has {} components, expected {width}",
                path.display(),
                v.len()
            );
        }
        return Ok((0..n).flat_map(|_| v.clone()).collect());
    }
    let rest = rest
        .strip_prefix("nonuniform")
        .with_context(|| {
            format!(
                "{}: internalField neither uniform nor nonuniform",
                path.display()
            )
        })?
        .trim_start();
    let rest = rest[rest.find('>').map_or(0, |k| k + 1)..].trim_start();
    let (count, toks) =
        list_tokens(rest).with_context(|| format!("{}: internalField", path.display()))?;
    let v = parse_f64s(&toks).with_context(|| path.display().to_string())?;
    if count != n || v.len() != n * width {
        bail!(
            "{}: internalField holds {count} entries ({} numbers); the mesh has {n} cells of {width}",
            path.display(),
            v.len()
        );
    }
    Ok(v)
}

pub fn read_internal_scalars(path: &Path, n: usize) -> Result<Vec<f64>> {
    internal_field(path, n, 1)
}

pub fn read_internal_vectors(path: &Path, n: usize, width: usize) -> Result<Vec<Vec<f64>>> {
    Ok(internal_field(path, n, width)?
        .chunks(width)
        .map(|c| c.to_vec())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_uniform_and_nonuniform_internal_fields() {
        let dir = std::env::temp_dir().join(format!("sv-foam-parse-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let hdr =
            "/* banner */\nFoamFile\n{\n    version 2.0;\n    class volScalarField;\n}\n// c\n";
        std::fs::write(
            dir.join("a"),
            format!("{hdr}dimensions [0 0 0 0 0 0 0];\ninternalField nonuniform List<scalar> \n3\n(\n0.5\n1e-3\n0\n)\n;\nboundaryField {{ }}\n"),
        )
        .unwrap();
        std::fs::write(
            dir.join("u"),
            format!("{hdr}internalField uniform (1 -2 3);\nboundaryField {{ }}\n"),
        )
        .unwrap();
        assert_eq!(
            read_internal_scalars(&dir.join("a"), 3).unwrap(),
            vec![0.5, 1e-3, 0.0]
        );
        let u = read_internal_vectors(&dir.join("u"), 2, 3).unwrap();
        assert_eq!(u, vec![vec![1.0, -2.0, 3.0]; 2]);
        // a field of the wrong length (a run stopped while writing) is an error
        assert!(read_internal_scalars(&dir.join("a"), 4).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn faces_and_labels() {
        let f = parse_faces("2\n(\n4(0 1 2 3)\n3(4 5 6)\n)\n").unwrap();
        assert_eq!(f, vec![vec![0, 1, 2, 3], vec![4, 5, 6]]);
        assert_eq!(read_labels("3 ( 0 0 1 )").unwrap(), vec![0, 0, 1]);
        assert!(read_labels("4 ( 0 0 1 )").is_err());
    }

    #[test]
    fn log_failures_are_found() {
        assert!(
            log_failure(
                "trapFpe: Floating point exception trapping enabled (FOAM_SIGFPE).\nTime = 0.1\n",
                0.65
            )
            .is_none()
        );
        let neg = "alpha.particles volume fraction = -17  Min(alpha.particles) = -20  Max(alpha.particles) = 0";
        assert!(log_failure(neg, 0.65).unwrap().contains("out of bounds"));
        let ok = "alpha.particles volume fraction = 0.4  Min(alpha.particles) = 0  Max(alpha.particles) = 0.6";
        assert!(log_failure(ok, 0.65).is_none());
        let co = "Courant Number mean: 10986.056 max: 130358.37";
        assert!(log_failure(co, 0.65).unwrap().contains("Courant"));
        assert!(log_failure("#1  Foam::sigFpe::sigHandler(int) at ??:?", 0.65).is_some());
        assert_eq!(last_time("Time = 0.1\nx\nTime = 0.25\ny\n"), Some(0.25));
    }

    #[test]
    fn missing_tools_name_the_install_command() {
        let e = check_installation_in(std::ffi::OsString::from("/nonexistent"), 2)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("twoPhaseEulerFoam") && e.contains("apt-get install -y openfoam"),
            "{e}"
        );
        assert!(e.contains("mpirun"), "{e}");
    }

    #[test]
    fn frictional_pressures_are_openfoams_forms() {
        let mut set = FoamSettings {
            gas: Gas::Air,
            alpha_min_friction: 0.6,
            alpha_max: 0.65,
            friction_model: "Schaeffer",
            jj: (0.05, 2.0, 5.0),
            label: String::new(),
            equilibrium: false,
            max_nut: 1.0,
            section: OpenFoamSection::default(),
            radial_model: "SinclairJackson",
        };
        assert!((frictional_pressure(&set, 0.61) - 1e24 * 0.01f64.powi(10)).abs() < 1e-6);
        assert_eq!(frictional_pressure(&set, 0.59), 0.0);
        set.friction_model = "JohnsonJackson";
        set.alpha_min_friction = 0.5;
        let want = 0.05 * 0.1f64.powi(2) / 0.05f64.powi(5);
        assert!((frictional_pressure(&set, 0.6) - want).abs() < 1e-9 * want);
    }
}

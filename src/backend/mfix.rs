//! MFIX driver: writes a `tfm-silo` case as an MFIX 21.3 `mfix.dat`, runs the user's own
//! `mfixsolver` (built from the MFIX source as the README says; never shipped or copied
//! here), watches the solids-mass monitor, and parses the monitor and the VTK cell output
//! into a [`ContinuumRun`], so MFIX results go through the same continuum analysis as the
//! native and OpenFOAM ones.
//!
//! The setup is the paper's dry one (section 3.1: "no effect of fluid is introduced"):
//! `RO_G0 = 0` is MFIX's pure-granular mode (no gas equations at all). Keywords and their
//! meaning read in MFIX 21.3's `model/init_namelist.f` (not copied):
//! * `KT_TYPE = 'LUN_1984'` (granular energy PDE) or `'ALGEBRAIC'`; MFIX 21.3 offers only
//!   `CARNAHAN_STARLING` or `MA_AHMADI` as `RDF_TYPE` for one solids phase
//!   (`check_data/check_solids_continuum.f`), so MFIX runs Carnahan-Starling whatever the
//!   case's `model.radial_distribution` says (the native `carnahan-starling` is that form).
//! * `FRICTION_MODEL = 'SCHAEFFER'` (P* = 10^25 (ε_g* − ε_g)^10 dyn/cm², hard-coded; the
//!   viscosity capped at `MAX_MU_s` = 1000 poise, `calc_mu_s.f`), `'SRIVASTAVA'` (Fr = 0.5
//!   dyn/cm², r = 2, s = 5 hard-coded in `constant_mod`; `EPS_F_MIN`) or `'NONE'`. MFIX 21.3
//!   has no CSS model: such a case is refused.
//! * Johnson-Jackson walls: `BC_JJ_PS = 1` with `PHIP` (specularity), `E_W`, `PHI_W`.
//! * Monitors (`monitors/average.f90`): type 1 is the plain sum over the region's fluid
//!   cells, so Σ `ROP_s` × the (uniform) cell volume of the silo is its solids mass; type 11
//!   ("volume integral") weights by the phase fraction and is not the mass.
//! * VTK cell output (`cartesian_grid/vtk_out.f`): XML unstructured grids, raw appended
//!   big-endian Float32/Int32 blocks each preceded by a 4-byte byte count. The solids
//!   velocity there is MFIX's staggered face values as stored (`U_S` on each cell's east
//!   face, `V_S` north, `W_S` top), centred by [`cell_centred_velocities`] before sampling.
//!
//! The plate (the paper does not say how its MFIX plate was modelled) is the case-level
//! choice `mfix.plate`: `cells`, a one-layer-thick plate of wall cells with Johnson-Jackson
//! conditions on every face (the orifice a short channel), or `surface`, a zero-thickness
//! impermeable internal surface (no Johnson-Jackson friction on it in MFIX).

use super::process::{self, Ended, LogTail, Tick};
use crate::analysis::fields::CellSample;
use crate::analysis::stress::{strain_tensor, total_stress};
use crate::case::TfmCase;
use crate::case::tfm::{FrictionKind, MfixPlate};
use crate::result::continuum::{
    ComparisonGrids, ContinuumRun, STRESS_FIELDS, write_continuum_result,
};
use crate::tfm::closures::{KineticTransport, RadialDistribution};
use crate::tfm::friction::StrainRate;
use crate::tfm::solver::{PlateWall, PressureForce, ThetaModel, cell_stress};
use anyhow::{Context, Result, bail};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The environment variable naming the `mfixsolver` to run (else `mfixsolver` on PATH).
pub const MFIX_SOLVER_ENV: &str = "SILO_VERIFY_MFIXSOLVER";

/// MFIX's run name: its files are `SILO.LOG`, `SILO_0001.vtu`, ...
const RUN_NAME: &str = "SILO";
/// The silo-mass monitor's file (MFIX upper-cases `MONITOR_NAME`).
const MASS_CSV: &str = "SILO_MASS.csv";
/// The run's standard output and error.
const LOG: &str = "log.mfixsolver";

/// How to build the solver, for the error when none is found.
const BUILD_HINT: &str = "build MFIX 21.3's solver as the README says (\"Installing the reference codes\": \
`cmake <mfix-21.3.2> -DCMAKE_Fortran_COMPILER=gfortran -DCMAKE_BUILD_TYPE=Release && make -j2`, \
needs gfortran and cmake), then put `mfixsolver` on PATH or set SILO_VERIFY_MFIXSOLVER=/path/to/mfixsolver";

/// The solver to run: `$SILO_VERIFY_MFIXSOLVER`, else `mfixsolver` on PATH.
pub fn find_solver() -> Result<PathBuf> {
    if let Some(p) = std::env::var_os(MFIX_SOLVER_ENV) {
        let p = PathBuf::from(p);
        if p.is_file() {
            return Ok(p);
        }
        bail!(
            "{MFIX_SOLVER_ENV}={} is not a file; {BUILD_HINT}",
            p.display()
        );
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    process::on_path(&path, "mfixsolver")
        .with_context(|| format!("MFIX's mfixsolver is not on PATH; {BUILD_HINT}"))
}

fn bad(case: &TfmCase, key: &str, what: &str, fix: &str) -> anyhow::Error {
    anyhow::anyhow!("{}: `{key}`: {what} (MFIX 21.3); {fix}", case.source)
}

/// What MFIX runs for a case, and what differs from the native model.
#[derive(Clone, Debug, serde::Serialize)]
pub struct MfixSettings {
    pub label: String,
    pub plate: MfixPlate,
    pub friction_model: &'static str,
    pub kt_type: &'static str,
    /// MFIX's DT_MAX, s (`mfix.dt_max`, else `numerics.dt_max`).
    pub dt_max: f64,
    /// MFIX's `UR_FAC(8)` (granular energy under-relaxation; MFIX's default 0.5).
    pub theta_under_relaxation: f64,
    /// Differences from the case's native model, stated in the summary.
    pub differences: Vec<String>,
}

/// Maps a case onto MFIX's keywords, refusing what MFIX 21.3 cannot run.
pub fn settings_for(case: &TfmCase) -> Result<MfixSettings> {
    let f = &case.file;
    let mut differences = Vec::new();
    if f.model.pressure_force != PressureForce::Gradient {
        return Err(bad(
            case,
            "model.pressure_force",
            "MFIX's solids momentum has the full −∇P_s (the mirror is OpenFOAM's form)",
            "remove the key for an MFIX run",
        ));
    }
    if f.model.kinetic_transport != KineticTransport::Lun {
        return Err(bad(
            case,
            "model.kinetic_transport",
            "the OpenFOAM Gidaspow mirror is not an MFIX KT_TYPE",
            "remove the key (MFIX runs Lun et al., KT_TYPE = 'LUN_1984')",
        ));
    }
    let friction_model = match f.model.friction {
        FrictionKind::Schaeffer => {
            let pre = f.schaeffer.as_ref().map_or(1e24, |s| s.prefactor_pa);
            if (pre - 1e24).abs() > 1e12 {
                return Err(bad(
                    case,
                    "schaeffer.prefactor_pa",
                    "MFIX hard-codes 1e25 dyn/cm2 = 1e24 Pa",
                    "use 1e24 for an MFIX run",
                ));
            }
            if f.schaeffer.as_ref().and_then(|s| s.onset).is_some() {
                return Err(bad(
                    case,
                    "schaeffer.onset",
                    "MFIX's Schaeffer pressure starts at its packed-bed fraction 1 − EP_star = material.nu_max",
                    "remove the key for an MFIX run (it mirrors OpenFOAM's alphaMinFriction)",
                ));
            }
            "SCHAEFFER"
        }
        FrictionKind::SrivastavaSundaresan => {
            let s = f.srivastava_sundaresan.as_ref();
            let dflt = s.is_none_or(|s| (s.fr_pa - 0.05).abs() < 1e-12 && s.r == 2.0 && s.s == 5.0);
            if !dflt {
                return Err(bad(
                    case,
                    "srivastava_sundaresan",
                    "MFIX hard-codes Fr = 0.5 dyn/cm2 = 0.05 Pa, r = 2, s = 5",
                    "use the defaults for an MFIX run",
                ));
            }
            "SRIVASTAVA"
        }
        FrictionKind::KineticOnly => "NONE",
        FrictionKind::Css => {
            return Err(bad(
                case,
                "model.friction",
                "there is no CSS model",
                "compare a CSS case with the native solver only (README: the continuum ladder)",
            ));
        }
    };
    let kt_type = match f.model.granular_energy {
        ThetaModel::Pde => "LUN_1984",
        ThetaModel::Algebraic => {
            differences.push(
                "granular energy: MFIX's ALGEBRAIC kinetic theory, not the native local equilibrium"
                    .into(),
            );
            "ALGEBRAIC"
        }
        ThetaModel::None => {
            return Err(bad(
                case,
                "model.granular_energy",
                "`none` is only for CSS",
                "use pde or algebraic",
            ));
        }
    };
    if f.model.radial_distribution != RadialDistribution::CarnahanStarling {
        differences.push(
            "g0: MFIX 21.3 runs Carnahan-Starling for one solids phase; the case's native model uses Lun-Savage (set model.radial_distribution = \"carnahan-starling\" to compare like with like)"
                .into(),
        );
    }
    if (case.numerics.mu_max - 100.0).abs() > 1e-9 {
        differences.push(format!(
            "frictional viscosity cap: MFIX's MAX_MU_s is 1000 poise = 100 Pa s (the case: numerics.mu_max = {})",
            case.numerics.mu_max
        ));
    }
    let mfix = f.mfix.clone().unwrap_or_default();
    let plate = mfix.plate;
    if f.walls.plate == PlateWall::Frictionless && plate != MfixPlate::Surface {
        return Err(bad(
            case,
            "walls.plate",
            "`frictionless` is the native mirror of MFIX's zero-thickness surface plate, but this case gives MFIX its plate of wall cells",
            "set mfix.plate = \"surface\" (or remove walls.plate for an MFIX run)",
        ));
    }
    let dt_max = mfix.dt_max.unwrap_or(case.numerics.dt_max);
    let theta_under_relaxation = mfix.theta_under_relaxation.unwrap_or(0.5);
    let plate_text = if case.is_box() {
        "closed box".to_string()
    } else {
        format!("plate: {}", plate.describe())
    };
    let label = format!(
        "{} (MFIX 21.3, KT_TYPE {kt_type}, RDF Carnahan-Starling, dry RO_g0 = 0, UR_FAC(8) {theta_under_relaxation}, {plate_text})",
        f.model.friction_label(),
    );
    Ok(MfixSettings {
        label,
        plate,
        friction_model,
        kt_type,
        dt_max,
        theta_under_relaxation,
        differences,
    })
}

/// Lengths of the MFIX grid (m, from `TfmCase::geometry`): z from `z_min` (the bottom outflow) up, the plate's top at 0.
struct Layout {
    w: [f64; 2],
    top: f64,
    z_min: f64,
    /// Cell heights from the bottom.
    dz: Vec<f64>,
    /// The orifice's [lo, hi] in x and y.
    hole: [[f64; 2]; 2],
    /// The plate layer's bottom (cells plate), else 0.
    plate_bottom: f64,
}

fn layout(case: &TfmCase, plate: MfixPlate) -> Layout {
    if case.is_box() {
        let b = case.box_geometry();
        let n = (b.height / b.dz).round() as usize;
        return Layout {
            w: b.width,
            top: b.height,
            z_min: 0.0,
            dz: vec![b.dz; n],
            hole: [[0.0; 2]; 2],
            plate_bottom: 0.0,
        };
    }
    let g = case.geometry();
    let nb = (g.below / g.dz_below).round() as usize;
    let ns = ((g.height + g.headspace) / g.dz_silo).round() as usize;
    let extra = usize::from(plate == MfixPlate::Cells);
    let mut dz = vec![g.dz_below; nb + extra];
    dz.extend(std::iter::repeat_n(g.dz_silo, ns));
    let hole = [0, 1].map(|a| {
        [
            0.5 * (g.width[a] - g.orifice),
            0.5 * (g.width[a] + g.orifice),
        ]
    });
    Layout {
        w: g.width,
        top: g.height + g.headspace,
        z_min: -((nb + extra) as f64) * g.dz_below,
        dz,
        hole,
        plate_bottom: -(extra as f64) * g.dz_below,
    }
}

/// Formats a float as MFIX reads it (Fortran list-directed input).
fn num(x: f64) -> String {
    format!("{x:e}")
}

/// The `mfix.dat` of a case (SI units).
pub fn mfix_dat(case: &TfmCase, set: &MfixSettings) -> Result<String> {
    let f = &case.file;
    let m = &f.material;
    let d = case.d;
    let l = layout(case, set.plate);
    let fill = f.initial.fill_height * d;
    let dz_silo = f.geometry.dz * d;
    let layers = fill / dz_silo;
    if (layers - layers.round()).abs() > 1e-9 {
        return Err(bad(
            case,
            "initial.fill_height",
            "MFIX fills whole cells (its initial-condition regions snap to cell faces)",
            "make the fill height a whole number of geometry.dz cells for an MFIX run",
        ));
    }
    let theta0 = crate::result::ladder::theta0_si(case);
    let n = case.numerics;
    let mut s = String::new();
    let w = &mut s;
    let _ = writeln!(
        w,
        "! silo-verify {} : {}",
        env!("CARGO_PKG_VERSION"),
        case.name
    );
    // comments only, each on one line: a control character in a path cannot start a
    // keyword line of its own
    let one = crate::output::one_line;
    let _ = writeln!(w, "! case {} (sha256 {})", one(&case.source), case.hash);
    let _ = writeln!(w, "! {}", one(&set.label));
    let lines: Vec<String> = vec![
        format!("RUN_NAME = '{RUN_NAME}'"),
        "DESCRIPTION = 'silo-verify tfm-silo case'".into(),
        "RUN_TYPE = 'new'".into(),
        "UNITS = 'SI'".into(),
        format!("TSTOP = {}", num(f.run.max_time)),
        format!("DT = {}", num(n.dt_initial)),
        format!("DT_MAX = {}", num(set.dt_max)),
        format!("UR_FAC(8) = {}", num(set.theta_under_relaxation)),
        "ENERGY_EQ = .FALSE.".into(),
        "SPECIES_EQ(0) = .FALSE.".into(),
        "SPECIES_EQ(1) = .FALSE.".into(),
        "MOMENTUM_X_EQ(0) = .FALSE.".into(),
        "MOMENTUM_Y_EQ(0) = .FALSE.".into(),
        "MOMENTUM_Z_EQ(0) = .FALSE.".into(),
        format!("KT_TYPE = '{}'", set.kt_type),
        format!("FRICTION_MODEL = '{}'", set.friction_model),
        "RDF_TYPE = 'CARNAHAN_STARLING'".into(),
        "GRAVITY_X = 0.0".into(),
        "GRAVITY_Y = 0.0".into(),
        format!("GRAVITY_Z = {}", num(-m.gravity)),
        "COORDINATES = 'CARTESIAN'".into(),
        format!(
            "CYCLIC_X = {}",
            if f.couette.is_some() {
                ".TRUE."
            } else {
                ".FALSE."
            }
        ),
        format!(
            "X_MIN = 0.0  X_MAX = {}  IMAX = {}",
            num(l.w[0]),
            (f.geometry.width[0] / f.geometry.dx).round()
        ),
        format!(
            "Y_MIN = 0.0  Y_MAX = {}  JMAX = {}",
            num(l.w[1]),
            (f.geometry.width[1] / f.geometry.dx).round()
        ),
        format!(
            "Z_MIN = {}  Z_MAX = {}  KMAX = {}",
            num(l.z_min),
            num(l.top),
            l.dz.len()
        ),
        format!("DZ = {}", dz_list(&l.dz)),
        "RO_g0 = 0.0".into(),
        "MU_g0 = 1.8e-5".into(),
        "MMAX = 1".into(),
        format!("RO_s0(1) = {}", num(m.density)),
        format!("D_p0(1) = {}", num(d)),
        format!("C_e = {}", num(m.restitution)),
        format!("E_w = {}", num(f.walls.restitution)),
        format!("PHIP = {}", num(f.walls.specularity)),
        format!("PHI = {}", num(m.internal_friction_deg)),
        format!("PHI_W = {}", num(f.walls.friction_deg)),
        format!("EP_star = {}", num(1.0 - m.nu_max)),
        "CLOSE_PACKED(1) = .TRUE.".into(),
    ];
    for line in lines {
        let _ = writeln!(w, "  {line}");
    }
    if let Some(ss) = &f.srivastava_sundaresan {
        let _ = writeln!(w, "  EPS_F_MIN = {}", num(ss.nu_min));
    }
    // initial conditions: the fill, the empty space above it, the region below the plate
    let mut ic = 0;
    let mut region = |w: &mut String, z0: f64, z1: f64, ep_g: f64| {
        if z1 - z0 < 1e-12 {
            return;
        }
        ic += 1;
        let _ = writeln!(
            w,
            "  IC_X_w({ic}) = 0.0  IC_X_e({ic}) = {}  IC_Y_s({ic}) = 0.0  IC_Y_n({ic}) = {}  IC_Z_b({ic}) = {}  IC_Z_t({ic}) = {}",
            num(l.w[0]),
            num(l.w[1]),
            num(z0),
            num(z1)
        );
        let _ = writeln!(
            w,
            "  IC_EP_g({ic}) = {}  IC_P_g({ic}) = 0.0  IC_U_g({ic}) = 0.0  IC_V_g({ic}) = 0.0  IC_W_g({ic}) = 0.0",
            num(ep_g)
        );
        let _ = writeln!(
            w,
            "  IC_U_s({ic},1) = 0.0  IC_V_s({ic},1) = 0.0  IC_W_s({ic},1) = 0.0  IC_Theta_m({ic},1) = {}",
            num(theta0)
        );
    };
    region(w, 0.0, fill, 1.0 - f.initial.solid_fraction);
    region(w, fill, l.top, 1.0);
    if !case.is_box() {
        region(w, l.z_min, 0.0, 1.0);
    }
    // boundaries
    let mut bc = 0;
    let mut wall = |w: &mut String, lo: [f64; 3], hi: [f64; 3], kind: &str, jj: bool| {
        bc += 1;
        bc_region(w, bc, lo, hi, kind);
        if kind != "PO" {
            let _ = writeln!(
                w,
                "  BC_Uw_s({bc},1) = 0.0  BC_Vw_s({bc},1) = 0.0  BC_Ww_s({bc},1) = 0.0  BC_Uw_g({bc}) = 0.0  BC_Vw_g({bc}) = 0.0  BC_Ww_g({bc}) = 0.0"
            );
        } else {
            let _ = writeln!(w, "  BC_P_g({bc}) = 0.0");
        }
        if jj {
            let _ = writeln!(w, "  BC_JJ_PS({bc}) = 1");
        }
    };
    let (wx, wy, zb, zt) = (l.w[0], l.w[1], l.z_min, l.top);
    if let Some(c) = &f.couette {
        if c.start != crate::case::tfm::CouetteStart::Rest {
            return Err(bad(
                case,
                "couette.start",
                "MFIX's initial-condition regions are uniform, so it starts the Couette box at rest only",
                "set couette.start = \"rest\" for an MFIX run",
            ));
        }
        couette_walls(w, case, [wx, wy, zt], c.wall_speed);
        return Ok(one_keyword_per_line(
            &(s + &output_keywords(f.run.sample_interval)),
        ));
    }
    wall(w, [0.0, 0.0, zb], [0.0, wy, zt], "PSW", true);
    wall(w, [wx, 0.0, zb], [wx, wy, zt], "PSW", true);
    wall(w, [0.0, 0.0, zb], [wx, 0.0, zt], "PSW", true);
    wall(w, [0.0, wy, zb], [wx, wy, zt], "PSW", true);
    if case.is_box() {
        wall(w, [0.0, 0.0, zb], [wx, wy, zb], "PSW", true);
        wall(w, [0.0, 0.0, zt], [wx, wy, zt], "FSW", false);
        box_monitors(w, case, [wx, wy, zt]);
        return Ok(one_keyword_per_line(
            &(s + &output_keywords(f.run.sample_interval)),
        ));
    }
    let [[x0, x1], [y0, y1]] = l.hole;
    // the plate around the orifice: four blocks (cells) or four internal surfaces
    let strips = [
        ([0.0, 0.0], [x0, wy]),
        ([x1, 0.0], [wx, wy]),
        ([x0, 0.0], [x1, y0]),
        ([x0, y1], [x1, wy]),
    ];
    match set.plate {
        MfixPlate::Cells => {
            for (lo, hi) in strips {
                wall(
                    w,
                    [lo[0], lo[1], l.plate_bottom],
                    [hi[0], hi[1], 0.0],
                    "PSW",
                    true,
                );
            }
        }
        MfixPlate::Surface => {
            for (i, (lo, hi)) in strips.into_iter().enumerate() {
                let k = i + 1;
                let _ = writeln!(
                    w,
                    "  IS_X_w({k}) = {}  IS_X_e({k}) = {}  IS_Y_s({k}) = {}  IS_Y_n({k}) = {}  IS_Z_b({k}) = 0.0  IS_Z_t({k}) = 0.0  IS_TYPE({k}) = 'IMPERMEABLE'",
                    num(lo[0]),
                    num(hi[0]),
                    num(lo[1]),
                    num(hi[1])
                );
            }
        }
    }
    wall(w, [0.0, 0.0, zt], [wx, wy, zt], "FSW", false);
    wall(w, [0.0, 0.0, zb], [wx, wy, zb], "PO", false);
    // the silo-mass monitor (type 1: plain sum of ROP_s over the silo's fluid cells)
    let monitor_dt = f.run.sample_interval.min(1e-3);
    let _ = writeln!(
        w,
        "  MONITOR_NAME(1) = 'SILO_MASS'  MONITOR_TYPE(1) = 1  MONITOR_DT(1) = {}",
        num(monitor_dt)
    );
    let cell = [f.geometry.dx * d, f.geometry.dx * d, dz_silo];
    monitor_region(w, 1, [0.0; 3], [wx, wy, zt], cell);
    let _ = writeln!(w, "  MONITOR_ROP_s(1,1) = .TRUE.");
    Ok(one_keyword_per_line(
        &(s + &output_keywords(f.run.sample_interval)),
    ))
}

/// The plane Couette box's boundaries and monitors: the y walls partial-slip walls with
/// MFIX's no-slip limit (`BC_HW_s` undefined: the ghost velocity is 2 U_w − u, so the
/// solids move with the wall, `source_u_s.f`) sliding at ∓U, adiabatic for Θ
/// (`BC_HW_Theta_M = 0`, `BC_C_Theta_M = 0`); floor and top free slip, also adiabatic; x
/// cyclic (`CYCLIC_X`). Monitors: the box's mass and Θ, the core's (the middle half of the
/// gap) ε_s, P_s, P* (arithmetic means), Θ (solids-weighted), and u_s in the core's lower
/// and upper halves (their difference over half the core's width is its shear rate).
fn couette_walls(w: &mut String, case: &TfmCase, hi: [f64; 3], speed: f64) {
    let [wx, wy, zt] = hi;
    let mut bc = 0;
    let mut wall = |w: &mut String, lo: [f64; 3], hi: [f64; 3], kind: &str, u: f64| {
        bc += 1;
        bc_region(w, bc, lo, hi, kind);
        let _ = writeln!(
            w,
            "  BC_Uw_s({bc},1) = {}  BC_Vw_s({bc},1) = 0.0  BC_Ww_s({bc},1) = 0.0  BC_Uw_g({bc}) = 0.0  BC_Vw_g({bc}) = 0.0  BC_Ww_g({bc}) = 0.0",
            num(u)
        );
        // BC_JJ_PS defaults to 1 (Johnson-Jackson) whenever Θ is solved
        // (`check_bc_walls.f`): 0 for these walls
        let _ = writeln!(
            w,
            "  BC_JJ_PS({bc}) = 0  BC_HW_Theta_M({bc},1) = 0.0  BC_C_Theta_M({bc},1) = 0.0"
        );
    };
    wall(w, [0.0, 0.0, 0.0], [wx, 0.0, zt], "PSW", -speed);
    wall(w, [0.0, wy, 0.0], [wx, wy, zt], "PSW", speed);
    wall(w, [0.0, 0.0, 0.0], [wx, wy, 0.0], "FSW", 0.0);
    wall(w, [0.0, 0.0, zt], [wx, wy, zt], "FSW", 0.0);
    let d = case.d;
    let (dx, dz) = (case.file.geometry.dx * d, case.file.geometry.dz * d);
    // a steady state is the answer: one row per sample interval
    let dt = case.file.run.sample_interval;
    let [y0, y1] = crate::analysis::ladder::COUETTE_CORE.map(|f| f * wy);
    let ym = 0.5 * wy;
    let monitors: [(&str, u32, [f64; 2], &[&str]); 6] = [
        ("MASS", 1, [0.0, wy], &["MONITOR_ROP_s({i},1)"]),
        ("THETA", 12, [0.0, wy], &["MONITOR_Theta_m({i},1)"]),
        (
            "CORE",
            4,
            [y0, y1],
            &[
                "MONITOR_EP_s({i},1)",
                "MONITOR_P_s({i},1)",
                "MONITOR_P_star({i})",
            ],
        ),
        ("CORE_THETA", 12, [y0, y1], &["MONITOR_Theta_m({i},1)"]),
        ("CORE_LO", 4, [y0, ym], &["MONITOR_U_s({i},1)"]),
        ("CORE_HI", 4, [ym, y1], &["MONITOR_U_s({i},1)"]),
    ];
    for (k, (name, ty, [ylo, yhi], vars)) in monitors.iter().enumerate() {
        let region = ([0.0, *ylo, 0.0], [wx, *yhi, zt]);
        write_monitor(w, k + 1, (name, *ty, dt), region, [dx, dx, dz], vars);
    }
}

/// Monitor `i`: its name, MFIX type and interval (s), its region (m, faces; see
/// [`monitor_region`] for `cell`) and the variables it records (`{i}` for its index).
fn write_monitor(
    w: &mut String,
    i: usize,
    (name, ty, dt): (&str, u32, f64),
    (lo, hi): ([f64; 3], [f64; 3]),
    cell: [f64; 3],
    vars: &[&str],
) {
    let _ = writeln!(
        w,
        "  MONITOR_NAME({i}) = '{name}'  MONITOR_TYPE({i}) = {ty}  MONITOR_DT({i}) = {}",
        num(dt)
    );
    monitor_region(w, i, lo, hi, cell);
    for v in vars {
        let _ = writeln!(w, "  {} = .TRUE.", v.replace("{i}", &i.to_string()));
    }
}

/// BC `bc`'s region (m) and type.
fn bc_region(w: &mut String, bc: usize, lo: [f64; 3], hi: [f64; 3], kind: &str) {
    let _ = writeln!(
        w,
        "  BC_X_w({bc}) = {}  BC_X_e({bc}) = {}  BC_Y_s({bc}) = {}  BC_Y_n({bc}) = {}  BC_Z_b({bc}) = {}  BC_Z_t({bc}) = {}",
        num(lo[0]),
        num(hi[0]),
        num(lo[1]),
        num(hi[1]),
        num(lo[2]),
        num(hi[2])
    );
    let _ = writeln!(w, "  BC_TYPE({bc}) = '{kind}'");
}

/// The monitors of a box: mass (type 1, Σ ROP_s), solids-weighted mean Θ (type 12), the
/// bottom layer's mean ε_s, P_s and P* (type 4), the largest and smallest solids velocity
/// components below the top layer of the fill (types 3 and 2).
fn box_monitors(w: &mut String, case: &TfmCase, hi: [f64; 3]) {
    let d = case.d;
    let dz = case.file.geometry.dz * d;
    let bed_top = (case.file.initial.fill_height * d - dz).max(dz);
    let dt = case.file.run.sample_interval.min(1e-3);
    let mid = crate::result::ladder::mid_layer(case) as f64 * dz;
    let monitors: [(&str, u32, f64, f64, &[&str]); 7] = [
        ("MASS", 1, 0.0, hi[2], &["MONITOR_ROP_s({i},1)"]),
        ("THETA", 12, 0.0, hi[2], &["MONITOR_Theta_m({i},1)"]),
        (
            "BOTTOM",
            4,
            0.0,
            dz,
            &[
                "MONITOR_EP_s({i},1)",
                "MONITOR_P_s({i},1)",
                "MONITOR_P_star({i})",
            ],
        ),
        (
            "MID",
            4,
            mid,
            mid + dz,
            &[
                "MONITOR_EP_s({i},1)",
                "MONITOR_P_s({i},1)",
                "MONITOR_P_star({i})",
            ],
        ),
        ("BETWEEN", 1, dz, mid, &["MONITOR_ROP_s({i},1)"]),
        (
            "VMAX",
            3,
            0.0,
            bed_top,
            &[
                "MONITOR_U_s({i},1)",
                "MONITOR_V_s({i},1)",
                "MONITOR_W_s({i},1)",
            ],
        ),
        (
            "VMIN",
            2,
            0.0,
            bed_top,
            &[
                "MONITOR_U_s({i},1)",
                "MONITOR_V_s({i},1)",
                "MONITOR_W_s({i},1)",
            ],
        ),
    ];
    let dx = case.file.geometry.dx * d;
    for (k, (name, ty, z0, z1, vars)) in monitors.iter().enumerate() {
        let region = ([0.0, 0.0, *z0], [hi[0], hi[1], *z1]);
        write_monitor(w, k + 1, (name, *ty, dt), region, [dx, dx, dz], vars);
    }
}

/// The region of monitor `i`: the cells between `lo` and `hi` (m; faces of the grid),
/// `cell` the size of the first cell above `lo` along each axis. MFIX locates a monitor's
/// bounds with `calc_cell` (`monitors/write_monitor.f90`), which returns the cell whose top
/// face is nearest and, unlike its IC and BC regions, adds no 1 to the lower index: a
/// lower bound on a face would also take the cell below it (a silo's plate or orifice
/// layer, a box's second layer into its "bottom" average). The lower bounds are therefore
/// written as the first cell's top face.
fn monitor_region(w: &mut String, i: usize, lo: [f64; 3], hi: [f64; 3], cell: [f64; 3]) {
    let b = [0, 1, 2].map(|a| lo[a] + cell[a]);
    let _ = writeln!(
        w,
        "  MONITOR_X_w({i}) = {}  MONITOR_X_e({i}) = {}  MONITOR_Y_s({i}) = {}  MONITOR_Y_n({i}) = {}  MONITOR_Z_b({i}) = {}  MONITOR_Z_t({i}) = {}",
        num(b[0]),
        num(hi[0]),
        num(b[1]),
        num(hi[1]),
        num(b[2]),
        num(hi[2])
    );
}

/// Restart, SPx and VTK output keywords (VTK every `interval` s).
fn output_keywords(interval: f64) -> String {
    let out = [
        "RES_DT = 1.0e3".to_string(),
        "SPX_DT = 9*1.0e3".into(),
        "WRITE_VTK_FILES = .TRUE.".into(),
        format!("VTK_DT(1) = {}", num(interval)),
        "VTK_DATA(1) = 'C'".into(),
        "VTK_EP_g(1) = .TRUE.".into(),
        "VTK_VEL_s(1,1) = .TRUE.".into(),
        "VTK_Theta_m(1,1) = .TRUE.".into(),
        "VTK_P_star(1) = .TRUE.".into(),
        "FULL_LOG = .TRUE.".into(),
        "NODESI = 1  NODESJ = 1  NODESK = 1".into(),
    ];
    out.iter().map(|l| format!("  {l}\n")).collect()
}

/// MFIX refuses input lines past column 160 (`Error 1100`): every assignment (separated by
/// two spaces above) goes on its own line.
fn one_keyword_per_line(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        if line.starts_with('!') {
            out.extend(line.chars().take(150));
            out.push('\n');
            continue;
        }
        for part in line.split("  ").map(str::trim).filter(|p| !p.is_empty()) {
            out.push_str("  ");
            out.push_str(part);
            out.push('\n');
        }
    }
    out
}

/// `DZ` as runs `n*h` from the bottom.
fn dz_list(dz: &[f64]) -> String {
    let mut runs: Vec<(usize, f64)> = Vec::new();
    for &h in dz {
        match runs.last_mut() {
            Some((n, v)) if (*v - h).abs() < 1e-12 => *n += 1,
            _ => runs.push((1, h)),
        }
    }
    runs.iter()
        .map(|(n, h)| format!("{n}*{}", num(*h)))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The case's material as MFIX 21.3 evaluates it: Carnahan-Starling g0 whatever the case
/// names (the analytic answer of a rung and the stresses parsed from MFIX's fields use it).
fn mfix_material(case: &TfmCase) -> crate::tfm::closures::Material {
    let mut m = case.physics.material;
    m.rdf = RadialDistribution::CarnahanStarling;
    m
}

/// What every MFIX result records from its run: the time steps (the log's `Time =` lines)
/// and the warnings that say what MFIX ran and how it differs from the native model.
fn run_facts(work: &Path, set: &MfixSettings) -> (u64, Vec<String>) {
    let log = std::fs::read_to_string(work.join(LOG)).unwrap_or_default();
    let steps = log
        .lines()
        .filter(|l| l.trim_start().starts_with("Time ="))
        .count() as u64;
    let mut warnings = vec![format!("MFIX runs {}", set.label)];
    warnings.extend(set.differences.iter().cloned());
    (steps, warnings)
}

/// Rows (t s, Σ ROP_s kg/m³) of the mass monitor's CSV.
pub fn parse_monitor(text: &str) -> Vec<(f64, f64)> {
    text.lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .filter_map(|l| {
            let mut it = l.split(',').map(|s| s.trim().parse::<f64>());
            match (it.next(), it.next()) {
                (Some(Ok(t)), Some(Ok(v))) if t.is_finite() && v.is_finite() => Some((t, v)),
                _ => None,
            }
        })
        .collect()
}

/// The first fatal line of an MFIX log, if any.
pub fn log_failure(text: &str) -> Option<String> {
    let lines: Vec<&str> = text.lines().collect();
    if let Some(i) = lines
        .iter()
        .position(|l| l.trim_start().starts_with("Error ") && l.contains(':'))
    {
        let next = lines.get(i + 1).map_or("", |l| l.trim());
        return Some(format!("{} {next}", lines[i].trim()).trim().to_string());
    }
    text.lines()
        .find(|l| {
            let u = l.to_ascii_uppercase();
            u.contains("FATAL ERROR")
                || u.contains("ERROR 1000")
                || u.contains("DT < DT_MIN")
                || u.contains("NAN")
                || u.contains("PROGRAM TERMINATED")
        })
        .map(|l| l.trim().to_string())
}

/// Runs a case in MFIX and writes the result through the continuum pipeline.
pub fn run_mfix_case(
    case: &TfmCase,
    opts: &crate::options::RunOptions,
    timeout: Duration,
) -> Result<PathBuf> {
    let set = settings_for(case)?;
    let solver = find_solver()?;
    let work = opts.out.join(&case.name).join("mfix.work");
    if work.exists() {
        std::fs::remove_dir_all(&work).with_context(|| format!("clearing {}", work.display()))?;
    }
    std::fs::create_dir_all(&work).with_context(|| format!("creating {}", work.display()))?;
    std::fs::write(work.join("mfix.dat"), mfix_dat(case, &set)?)?;
    let t_start = Instant::now();
    let mut cmd = std::process::Command::new(&solver);
    cmd.args(["-f", "mfix.dat"]).current_dir(&work);
    let log = work.join(LOG);
    let mut child = process::spawn(cmd, "MFIX mfixsolver", &log)?;
    let mut bar =
        crate::output::progress::progress_bar(opts.quiet, &format!("{} (MFIX)", case.name));
    let mut mass_tail = LogTail {
        path: work.join(MASS_CSV),
        offset: 0,
    };
    let mut log_tail = LogTail {
        path: log.clone(),
        offset: 0,
    };
    let run = &case.file.run;
    let mut first: Option<f64> = None;
    let mut last: Option<(f64, f64)> = None;
    let mut end_reason = "max_time";
    let ended = child.supervise(t_start, timeout, Duration::from_secs(1), || {
        if let Some(line) = log_failure(&log_tail.read_new()) {
            bail!(
                "MFIX failed: `{line}` (log: {}); no result written",
                log.display()
            );
        }
        for row in parse_monitor(&mass_tail.read_new()) {
            first.get_or_insert(row.1);
            last = Some(row);
        }
        let (t, frac) = match (first, last) {
            (Some(m0), Some((t, m))) if m0 > 0.0 => (t, 1.0 - m / m0),
            _ => (0.0, 0.0),
        };
        bar.set_position(
            (1000.0 * (frac / run.stop_fraction).max(t / run.max_time).min(1.0)) as u64,
        );
        bar.set_message(format!("t={t:.3} s discharged={frac:.3}"));
        if !case.is_box() && frac >= run.stop_fraction {
            end_reason = "stop_fraction";
            return Ok(Tick::Stop);
        }
        Ok(Tick::Continue)
    })?;
    bar.finish_and_clear();
    let wall = t_start.elapsed().as_secs_f64();
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    if let Ended::Exited(st) = ended {
        if let Some(line) = log_failure(&text) {
            bail!(
                "MFIX failed: `{line}` (log: {}); no result written",
                log.display()
            );
        }
        if !st.success() {
            bail!(
                "MFIX mfixsolver exited with {st} (log: {}); no result written",
                log.display()
            );
        }
    }
    if case.is_box() {
        return collect_box_result(case, opts, &set, &work, wall);
    }
    collect_result(case, opts, &set, &work, end_reason, wall)
}

/// A monitor CSV as (column names, rows); the names from MFIX's `# "Time","ep_s(1)",...`
/// header line, lower-cased.
pub fn parse_monitor_table(text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let names = text
        .lines()
        .filter(|l| l.trim_start().starts_with('#') && l.contains("\"Time\""))
        .map(|l| {
            l.trim_start_matches(|c: char| c == '#' || c.is_whitespace())
                .split(',')
                .map(|n| n.trim().trim_matches('"').to_ascii_lowercase())
                .collect::<Vec<_>>()
        })
        .next()
        .unwrap_or_default();
    let rows = text
        .lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .filter_map(|l| {
            let v: Result<Vec<f64>, _> = l.split(',').map(|x| x.trim().parse::<f64>()).collect();
            v.ok()
                .filter(|v| v.len() == names.len() && v.iter().all(|x| x.is_finite()))
        })
        .collect();
    (names, rows)
}

/// Column `name` of monitor `file` in `work`, as (t, value) rows.
fn monitor_column(work: &Path, file: &str, name: &str) -> Result<Vec<(f64, f64)>> {
    let p = work.join(file);
    let text = std::fs::read_to_string(&p)
        .with_context(|| format!("reading MFIX monitor {}", p.display()))?;
    let (names, rows) = parse_monitor_table(&text);
    let i = names
        .iter()
        .position(|n| n == name)
        .with_context(|| format!("{}: no `{name}` column (has {names:?})", p.display()))?;
    Ok(rows.iter().map(|r| (r[0], r[i])).collect())
}

/// A `tfm-box` ladder rung's history from MFIX's monitors (SI), through the same rung
/// analysis as the native solver's.
fn collect_box_result(
    case: &TfmCase,
    opts: &crate::options::RunOptions,
    set: &MfixSettings,
    work: &Path,
    wall: f64,
) -> Result<PathBuf> {
    let d = case.d;
    let g = &case.file.geometry;
    let cell_volume = (g.dx * d) * (g.dx * d) * (g.dz * d);
    let mass = monitor_column(work, "MASS.csv", "rop_s(1)")?;
    let theta = monitor_column(work, "THETA.csv", "theta_m(1)")?;
    if case.file.couette.is_some() {
        let history = couette_history(case, work, &mass, &theta, cell_volume)?;
        return write_mfix_box(case, opts, set, work, wall, history);
    }
    let ep_s = monitor_column(work, "BOTTOM.csv", "ep_s(1)")?;
    let p_s = monitor_column(work, "BOTTOM.csv", "p_s(1)")?;
    let p_star = monitor_column(work, "BOTTOM.csv", "p_star")?;
    let mid_ep_s = monitor_column(work, "MID.csv", "ep_s(1)")?;
    let mid_p_s = monitor_column(work, "MID.csv", "p_s(1)")?;
    let mid_p_star = monitor_column(work, "MID.csv", "p_star")?;
    let between = monitor_column(work, "BETWEEN.csv", "rop_s(1)")?;
    let vmax: Vec<Vec<(f64, f64)>> = ["u_s(1)", "v_s(1)", "w_s(1)"]
        .iter()
        .map(|n| monitor_column(work, "VMAX.csv", n))
        .collect::<Result<_>>()?;
    let vmin: Vec<Vec<(f64, f64)>> = ["u_s(1)", "v_s(1)", "w_s(1)"]
        .iter()
        .map(|n| monitor_column(work, "VMIN.csv", n))
        .collect::<Result<_>>()?;
    let n = [
        mass.len(),
        theta.len(),
        ep_s.len(),
        mid_ep_s.len(),
        between.len(),
        vmax[0].len(),
        vmin[0].len(),
    ]
    .into_iter()
    .min()
    .unwrap_or(0);
    if n < 2 {
        bail!(
            "{}: MFIX's monitors have {n} complete rows; the run did not start (log: {})",
            case.source,
            work.join(LOG).display()
        );
    }
    let history: Vec<crate::analysis::ladder::BoxSample> = (0..n)
        .map(|k| {
            let speed = (0..3)
                .map(|a| vmax[a][k].1.abs().max(vmin[a][k].1.abs()))
                .map(|v| v * v)
                .sum::<f64>()
                .sqrt();
            crate::analysis::ladder::BoxSample {
                time: mass[k].0,
                theta_mean: theta[k].1,
                bottom_pressure: p_s[k].1 + p_star[k].1,
                bottom_nu: ep_s[k].1,
                mid_pressure: mid_p_s[k].1 + mid_p_star[k].1,
                mid_nu: mid_ep_s[k].1,
                mass_between: between[k].1 * cell_volume,
                max_speed: speed,
                mass: mass[k].1 * cell_volume,
                couette: None,
            }
        })
        .collect();
    write_mfix_box(case, opts, set, work, wall, history)
}

/// The Couette box's history from MFIX's monitors (see `couette_walls`): the core's shear
/// rate from the mean u_s of its two halves, whose centres lie a quarter of the gap apart;
/// no shear stress (MFIX has no viscosity monitor).
fn couette_history(
    case: &TfmCase,
    work: &Path,
    mass: &[(f64, f64)],
    theta: &[(f64, f64)],
    cell_volume: f64,
) -> Result<Vec<crate::analysis::ladder::BoxSample>> {
    let ep_s = monitor_column(work, "CORE.csv", "ep_s(1)")?;
    let p_s = monitor_column(work, "CORE.csv", "p_s(1)")?;
    let p_star = monitor_column(work, "CORE.csv", "p_star")?;
    let core_theta = monitor_column(work, "CORE_THETA.csv", "theta_m(1)")?;
    let u_lo = monitor_column(work, "CORE_LO.csv", "u_s(1)")?;
    let u_hi = monitor_column(work, "CORE_HI.csv", "u_s(1)")?;
    let n = [
        mass.len(),
        theta.len(),
        ep_s.len(),
        core_theta.len(),
        u_lo.len(),
        u_hi.len(),
    ]
    .into_iter()
    .min()
    .unwrap_or(0);
    if n < 2 {
        bail!(
            "{}: MFIX's monitors have {n} complete rows; the run did not start (log: {})",
            case.source,
            work.join(LOG).display()
        );
    }
    let quarter = 0.25 * case.file.geometry.width[1] * case.d;
    Ok((0..n)
        .map(|k| crate::analysis::ladder::BoxSample {
            time: mass[k].0,
            theta_mean: theta[k].1,
            bottom_pressure: p_s[k].1 + p_star[k].1,
            bottom_nu: ep_s[k].1,
            mid_pressure: p_s[k].1 + p_star[k].1,
            mid_nu: ep_s[k].1,
            mass_between: 0.0,
            max_speed: 0.0,
            mass: mass[k].1 * cell_volume,
            couette: Some(crate::analysis::ladder::CouetteCore {
                nu: ep_s[k].1,
                shear_rate: (u_hi[k].1 - u_lo[k].1) / quarter,
                theta: core_theta[k].1,
                shear_stress: None,
                pressure: p_s[k].1 + p_star[k].1,
            }),
        })
        .collect())
}

/// Writes an MFIX box result (the ladder's analysis with MFIX's g0).
fn write_mfix_box(
    case: &TfmCase,
    opts: &crate::options::RunOptions,
    set: &MfixSettings,
    work: &Path,
    wall: f64,
    history: Vec<crate::analysis::ladder::BoxSample>,
) -> Result<PathBuf> {
    let g = &case.file.geometry;
    let material = mfix_material(case);
    let (steps, warnings) = run_facts(work, set);
    crate::result::ladder::write_box_result(
        case,
        opts,
        crate::result::ladder::BoxRun {
            backend: "mfix".into(),
            model: set.label.clone(),
            material,
            history,
            wall_seconds: wall,
            cells: (g.width[0] / g.dx * g.width[1] / g.dx * g.height / g.dz).round() as usize,
            steps,
            warnings,
            details: crate::result::continuum::json_object(serde_json::json!({
                "mfix": {
                    "version": "21.3.2 (user-built mfixsolver)",
                    "case_directory": work.display().to_string(),
                    "settings": set,
                    "speed_note": "largest |u|, |v|, |w| of MFIX's max/min monitors below the fill's top layer, combined",
                },
            })),
            analytic: Default::default(),
        },
    )
}

/// Parses a finished MFIX run directory into the continuum result.
pub fn collect_result(
    case: &TfmCase,
    opts: &crate::options::RunOptions,
    set: &MfixSettings,
    work: &Path,
    end_reason: &str,
    wall: f64,
) -> Result<PathBuf> {
    let d = case.d;
    let g = &case.file.geometry;
    let cell_volume = (g.dx * d) * (g.dx * d) * (g.dz * d);
    let rho = case.file.material.density;
    let text = std::fs::read_to_string(work.join(MASS_CSV))
        .with_context(|| format!("{}: MFIX wrote no mass monitor", work.display()))?;
    let rows: Vec<(f64, f64)> = parse_monitor(&text)
        .into_iter()
        .map(|(t, s)| (t, s * cell_volume))
        .collect();
    if rows.len() < 2 {
        bail!(
            "{}: MFIX's mass monitor has {} rows; the run did not start (log: {})",
            case.source,
            rows.len(),
            work.join(LOG).display()
        );
    }
    let m0 = rows[0].1;
    let expected = case.file.initial.solid_fraction
        * rho
        * g.width[0]
        * g.width[1]
        * case.file.initial.fill_height
        * d.powi(3);
    if ((m0 - expected) / expected).abs() > 1e-3 {
        bail!(
            "{}: MFIX's initial silo mass {m0:.6e} kg is not the case's {expected:.6e} kg (the monitor or the fill was mis-set; {})",
            case.source,
            work.display()
        );
    }
    let t_unit = case.time_unit();
    let m_p = case.particle_mass();
    // discharge events: the silo's mass loss between monitor rows (walls and the top are
    // closed, so what leaves the silo cells crossed the orifice)
    let events: Vec<(f64, f64)> = rows
        .windows(2)
        .map(|w| (w[1].0 / t_unit, (w[0].1 - w[1].1) / m_p))
        .collect();
    let simulated = rows.last().map_or(0.0, |r| r.0);
    let grids = ComparisonGrids::for_case(case);
    let mut frames = Vec::new();
    let mut vtus: Vec<PathBuf> = std::fs::read_dir(work)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                n.starts_with(&format!("{RUN_NAME}_"))
                    && n.ends_with(".vtu")
                    && n[RUN_NAME.len() + 1..n.len() - 4]
                        .chars()
                        .all(|c| c.is_ascii_digit())
            })
        })
        .collect();
    vtus.sort();
    let mut cells_n = 0;
    for p in &vtus {
        let v = read_vtu(p)?;
        if v.time <= 0.0 || v.time > simulated + 1e-9 {
            continue;
        }
        let (cells, stress) = cell_fields(case, &v)?;
        cells_n = cells.len();
        frames.push(grids.sample(v.time / t_unit, &cells, &stress));
    }
    let (steps, warnings) = run_facts(work, set);
    let details = crate::result::continuum::json_object(serde_json::json!({
        "mfix": {
            "version": "21.3.2 (user-built mfixsolver)",
            "solver": find_solver().map(|p| p.display().to_string()).unwrap_or_default(),
            "case_directory": work.display().to_string(),
            "settings": set,
            "vtk_frames": frames.len(),
        },
    }));
    write_continuum_result(
        case,
        opts,
        ContinuumRun {
            backend: "mfix".into(),
            model: set.label.clone(),
            events,
            frames,
            initial_mass_kg: m0,
            simulated_seconds: simulated,
            wall_seconds: wall,
            cells: cells_n,
            steps,
            threads: 1,
            end_reason: end_reason.into(),
            warnings,
            details,
            fields3d: None,
        },
    )
}

/// One MFIX VTK cell file: the time and each cell's box (m) and fields.
pub struct VtuFrame {
    pub time: f64,
    pub boxes: Vec<([f64; 3], [f64; 3])>,
    pub ep_g: Vec<f64>,
    /// MFIX's staggered solids velocities as written (m/s): component a of cell c is the
    /// velocity on c's high face along a (U_s on the east face, V_s north, W_s top). MFIX's
    /// grid is staggered and `vtk_out.f` (`WRITE_VECTOR_IN_VTU_BIN`) writes `U_S(:,M)`,
    /// `V_S(:,M)`, `W_S(:,M)` without interpolating them to the cell centre:
    /// [`cell_centred_velocities`] does.
    pub face_vel: Vec<[f64; 3]>,
    pub theta: Vec<f64>,
    pub p_star: Vec<f64>,
}

/// Reads an MFIX `.vtu` (raw appended, big-endian; see the module docs).
pub fn read_vtu(path: &Path) -> Result<VtuFrame> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    parse_vtu(&bytes).with_context(|| format!("parsing MFIX VTK file {}", path.display()))
}

fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!("{name}=\"");
    let i = tag.find(&key)? + key.len();
    let j = tag[i..].find('"')? + i;
    Some(tag[i..j].trim())
}

/// Parses the bytes of an MFIX `.vtu`.
pub fn parse_vtu(bytes: &[u8]) -> Result<VtuFrame> {
    const MARK: &[u8] = b"<AppendedData encoding=\"raw\">";
    let at = bytes
        .windows(MARK.len())
        .position(|w| w == MARK)
        .context("no raw <AppendedData> section")?;
    let header = std::str::from_utf8(&bytes[..at]).context("header is not UTF-8")?;
    let underscore = bytes[at + MARK.len()..]
        .iter()
        .position(|&b| b == b'_')
        .context("no `_` starting the appended data")?;
    let data = &bytes[at + MARK.len() + underscore + 1..];
    let time = header
        .split("Time =")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse::<f64>().ok())
        .context("no `Time =` comment")?;
    if !header.contains("byte_order=\"BigEndian\"") {
        bail!("not big-endian (MFIX writes big-endian)");
    }
    let mut arrays: HashMap<String, (usize, usize, bool)> = HashMap::new();
    for tag in header.split("<DataArray").skip(1) {
        let tag = &tag[..tag.find('>').unwrap_or(tag.len())];
        let (Some(name), Some(off)) = (attr(tag, "Name"), attr(tag, "offset")) else {
            continue;
        };
        let comps = attr(tag, "NumberOfComponents").map_or(Ok(1), str::parse)?;
        let float = attr(tag, "type") == Some("Float32");
        arrays.insert(name.to_string(), (off.parse()?, comps, float));
    }
    let block = |name: &str| -> Result<(Vec<f64>, usize)> {
        let &(off, comps, float) = arrays
            .get(name)
            .with_context(|| format!("no `{name}` array"))?;
        let head = data
            .get(off..off + 4)
            .with_context(|| format!("`{name}`: offset {off} past the end"))?;
        let n = u32::from_be_bytes(head.try_into()?) as usize;
        let body = data
            .get(off + 4..off + 4 + n)
            .with_context(|| format!("`{name}`: {n} bytes past the end"))?;
        let vals = body
            .chunks_exact(4)
            .map(|c| {
                let b: [u8; 4] = c.try_into().expect("4 bytes");
                if float {
                    f32::from_be_bytes(b) as f64
                } else {
                    i32::from_be_bytes(b) as f64
                }
            })
            .collect();
        Ok((vals, comps))
    };
    let (pts, _) = block("coordinates")?;
    let (conn, _) = block("connectivity")?;
    let (offs, _) = block("offsets")?;
    let mut boxes = Vec::with_capacity(offs.len());
    let mut start = 0usize;
    for &end in &offs {
        let end = end as usize;
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for &p in conn
            .get(start..end)
            .context("connectivity shorter than offsets")?
        {
            let p = p as usize;
            for a in 0..3 {
                let x = *pts.get(3 * p + a).context("point index past the points")?;
                lo[a] = lo[a].min(x);
                hi[a] = hi[a].max(x);
            }
        }
        boxes.push((lo, hi));
        start = end;
    }
    let n = boxes.len();
    let scalar = |name: &str| -> Result<Vec<f64>> {
        let (v, _) = block(name)?;
        if v.len() != n {
            bail!("`{name}` has {} values for {n} cells", v.len());
        }
        Ok(v)
    };
    let (v, comps) = block("Solids_Velocity_1")?;
    if comps != 3 || v.len() != 3 * n {
        bail!("`Solids_Velocity_1` has {} values for {n} cells", v.len());
    }
    Ok(VtuFrame {
        time,
        ep_g: scalar("EP_G")?,
        theta: scalar("Granular_temperature_1")?,
        p_star: scalar("P_STAR")?,
        face_vel: v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        boxes,
    })
}

/// A cell corner (m) as an exact key: MFIX's Float32 coordinates rounded to 0.1 µm.
fn corner_key(p: [f64; 3]) -> [i64; 3] {
    p.map(|x| (x * 1e7).round() as i64)
}

/// Each cell by one of its corners (its low or its high one: `corner`).
fn corner_index(
    boxes: &[([f64; 3], [f64; 3])],
    corner: impl Fn(&([f64; 3], [f64; 3])) -> [f64; 3],
) -> HashMap<[i64; 3], usize> {
    boxes
        .iter()
        .enumerate()
        .map(|(i, b)| (corner_key(corner(b)), i))
        .collect()
}

/// What lies beyond a cell face that has no cell of the VTK file behind it.
#[derive(Clone, Copy, Debug)]
pub struct FaceLayout {
    /// Axes that wrap (MFIX `CYCLIC_X` and the like): the first cell's low face is the
    /// last cell's high face.
    pub periodic: [bool; 3],
    /// The domain's bottom is MFIX's pressure outflow (`PO`, the silos): the velocity on
    /// it is taken equal to the bottom cell's top face (zero gradient; MFIX's own value
    /// there is its ghost cell's, which the VTK file does not hold). Any other missing
    /// face is a wall or a blocked cell: no flow through it.
    pub outflow_bottom: bool,
}

impl FaceLayout {
    pub fn for_case(case: &TfmCase) -> Self {
        FaceLayout {
            periodic: [case.file.couette.is_some(), false, false],
            outflow_bottom: !case.is_box(),
        }
    }
}

/// Cell-centre velocities (m/s) and normal strain rates ∂v_a/∂x_a (1/s) from MFIX's
/// staggered face velocities: the centre value is the mean of the cell's low and high
/// faces along each axis and the normal rate their difference over the cell's size, as
/// the native solver forms both from its own staggered faces (`Solver::update_fields`),
/// so the two codes' cell fields are the same functions of their face velocities.
pub fn cell_centred_velocities(
    boxes: &[([f64; 3], [f64; 3])],
    face_vel: &[[f64; 3]],
    layout: FaceLayout,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let by_hi = corner_index(boxes, |b| b.1);
    let mut lo_end = [f64::INFINITY; 3];
    let mut hi_end = [f64::NEG_INFINITY; 3];
    for (lo, hi) in boxes {
        for a in 0..3 {
            lo_end[a] = lo_end[a].min(lo[a]);
            hi_end[a] = hi_end[a].max(hi[a]);
        }
    }
    let mut centre = vec![[0.0; 3]; boxes.len()];
    let mut normal = vec![[0.0; 3]; boxes.len()];
    for (c, &(lo, hi)) in boxes.iter().enumerate() {
        for a in 0..3 {
            let high_face = face_vel[c][a];
            // the cell below along a has this cell's low face as its high face
            let mut below = hi;
            below[a] = lo[a];
            let at_end = (lo[a] - lo_end[a]).abs() < 1e-9;
            if layout.periodic[a] && at_end {
                below[a] = hi_end[a];
            }
            let low_face = match by_hi.get(&corner_key(below)) {
                Some(&b) => face_vel[b][a],
                None if a == 2 && at_end && layout.outflow_bottom => high_face,
                None => 0.0,
            };
            centre[c][a] = 0.5 * (low_face + high_face);
            let size = hi[a] - lo[a];
            if size > 0.0 {
                normal[c][a] = (high_face - low_face) / size;
            }
        }
    }
    (centre, normal)
}

/// Cell-centred velocity gradient g[3i+j] = ∂v_j/∂x_i by central differences of the
/// cell-centre velocities between the neighbouring fluid cells (one-sided at walls, zero
/// without neighbours), as the native solver forms its cross derivatives; `cell_fields`
/// replaces the diagonal by the face differences of [`cell_centred_velocities`].
fn velocity_gradients(boxes: &[([f64; 3], [f64; 3])], vel: &[[f64; 3]]) -> Vec<[f64; 9]> {
    let by_lo = corner_index(boxes, |b| b.0);
    let by_hi = corner_index(boxes, |b| b.1);
    let key = corner_key;
    let centre = |i: usize| -> [f64; 3] {
        let (lo, hi) = boxes[i];
        [0, 1, 2].map(|a| 0.5 * (lo[a] + hi[a]))
    };
    (0..boxes.len())
        .map(|c| {
            let (lo, hi) = boxes[c];
            let mut g = [0.0; 9];
            for a in 0..3 {
                let mut up = lo;
                up[a] = hi[a];
                let mut down = hi;
                down[a] = lo[a];
                let p = by_lo.get(&key(up)).copied();
                let m = by_hi.get(&key(down)).copied();
                let (i0, i1) = match (m, p) {
                    (Some(m), Some(p)) => (m, p),
                    (None, Some(p)) => (c, p),
                    (Some(m), None) => (m, c),
                    (None, None) => continue,
                };
                let dx = centre(i1)[a] - centre(i0)[a];
                if dx.abs() < 1e-15 {
                    continue;
                }
                for j in 0..3 {
                    g[3 * a + j] = (vel[i1][j] - vel[i0][j]) / dx;
                }
            }
            g
        })
        .collect()
}

/// The frame's cells (reduced units) and the stress fields (`STRESS_FIELDS` order)
/// evaluated with MFIX's closures on MFIX's fields: MFIX's P_STAR, the Lun et al. kinetic
/// theory with Carnahan-Starling g0, the case's frictional viscosity at the cell's strain
/// rate (from central differences of MFIX's cell velocities), capped at 100 Pa s.
fn cell_fields(case: &TfmCase, v: &VtuFrame) -> Result<(Vec<CellSample>, Vec<Vec<f64>>)> {
    let d = case.d;
    let v_unit = (case.file.material.gravity * d).sqrt();
    let n = v.boxes.len();
    let (vel, normal) = cell_centred_velocities(&v.boxes, &v.face_vel, FaceLayout::for_case(case));
    let cells: Vec<CellSample> = (0..n)
        .map(|c| CellSample {
            lo: v.boxes[c].0.map(|x| x / d),
            hi: v.boxes[c].1.map(|x| x / d),
            solid_fraction: (1.0 - v.ep_g[c]).max(0.0),
            vel: vel[c].map(|x| x / v_unit),
        })
        .collect();
    let mat = mfix_material(case);
    let mut grads = velocity_gradients(&v.boxes, &vel);
    for (g, rate) in grads.iter_mut().zip(&normal) {
        for a in 0..3 {
            g[4 * a] = rate[a];
        }
    }
    let mut stress = vec![vec![0.0; n]; STRESS_FIELDS.len()];
    crate::with_frictional_model!(case.physics.friction, |model| {
        for c in 0..n {
            let nu = (1.0 - v.ep_g[c]).max(0.0);
            let dten = strain_tensor(&grads[c]);
            let theta = v.theta[c].max(0.0);
            let cs = cell_stress(
                &mat,
                &model,
                nu,
                theta,
                StrainRate::of_strain_tensor(&dten),
                100.0,
            );
            let p = cs.pressure - cs.frictional_pressure + v.p_star[c];
            let sig = total_stress(p, cs.lambda, cs.viscosity, &dten);
            for (o, s) in stress.iter_mut().zip(sig) {
                o[c] = s;
            }
            stress[8][c] = theta;
            stress[9][c] = cs.viscosity;
            stress[10][c] = v.p_star[c];
        }
    });
    Ok((cells, stress))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monitor_rows_skip_comments_and_garbage() {
        let t = "# \n# Run type: NEW\n# \"Time\",\"rop_s(1)\" \n    0.0000000    ,   1392000.0\n   0.1E-02,  1391000.0\nnonsense\n";
        assert_eq!(parse_monitor(t), vec![(0.0, 1392000.0), (0.001, 1391000.0)]);
    }

    #[test]
    fn monitor_tables_are_read_by_column_name() {
        let t = "# \n# Run type: NEW\n# \"Time\",\"p_star\",\"ep_s(1)\",\"p_s(1)\" \n    0.0000000    ,    0.0000000    ,   0.65500000    ,    7.8220254\n    0.1,  1.0, 0.6, NaN\n";
        let (names, rows) = parse_monitor_table(t);
        assert_eq!(names, ["time", "p_star", "ep_s(1)", "p_s(1)"]);
        // a row with a non-finite value is dropped, not passed on
        assert_eq!(rows, vec![vec![0.0, 0.0, 0.655, 7.8220254]]);
    }

    #[test]
    fn fatal_lines_are_found() {
        assert!(
            log_failure("ok\n Error 1000: Required input not specified: BC_Uw_s(9,1)\n").is_some()
        );
        assert!(log_failure(" Time =  0.1  Dt = 1e-4\n").is_none());
    }

    /// One raw appended block: a big-endian byte count, then the values.
    fn push_block(data: &mut Vec<u8>, offsets: &mut Vec<usize>, vals: &[[u8; 4]]) {
        offsets.push(data.len());
        data.extend((4 * vals.len() as u32).to_be_bytes());
        for v in vals {
            data.extend(v);
        }
    }

    fn floats(v: &[f32]) -> Vec<[u8; 4]> {
        v.iter().map(|x| x.to_be_bytes()).collect()
    }

    fn ints(v: &[i32]) -> Vec<[u8; 4]> {
        v.iter().map(|x| x.to_be_bytes()).collect()
    }

    /// A two-cell file in MFIX's layout, written here byte by byte.
    #[test]
    fn vtu_blocks_parse() {
        let mut data: Vec<u8> = Vec::new();
        let mut offs = Vec::new();
        // 12 points of two unit cubes side by side along x
        let mut pts = Vec::new();
        for z in [0.0f32, 1.0] {
            for y in [0.0f32, 1.0] {
                for x in [0.0f32, 1.0, 2.0] {
                    pts.extend([x, y, z]);
                }
            }
        }
        push_block(&mut data, &mut offs, &floats(&pts));
        let conn: [i32; 16] = [0, 1, 4, 3, 6, 7, 10, 9, 1, 2, 5, 4, 7, 8, 11, 10];
        push_block(&mut data, &mut offs, &ints(&conn));
        push_block(&mut data, &mut offs, &ints(&[8, 16]));
        push_block(&mut data, &mut offs, &floats(&[0.4, 1.0]));
        push_block(&mut data, &mut offs, &floats(&[0.0, 0.0]));
        push_block(
            &mut data,
            &mut offs,
            &floats(&[0.0, 0.0, -1.0, 0.0, 0.0, 1.0]),
        );
        push_block(&mut data, &mut offs, &floats(&[1e-4, 2e-4]));
        let names = [
            ("coordinates", 3, "Float32"),
            ("connectivity", 1, "Int32"),
            ("offsets", 1, "Int32"),
            ("EP_G", 1, "Float32"),
            ("P_STAR", 1, "Float32"),
            ("Solids_Velocity_1", 3, "Float32"),
            ("Granular_temperature_1", 1, "Float32"),
        ];
        let mut head = String::from(
            "<?xml version=\"1.0\"?>\n<!-- Time = 0.5E-01 sec. -->\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"BigEndian\">\n",
        );
        for ((name, comps, ty), off) in names.iter().zip(&offs) {
            head += &format!(
                "<DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{comps}\" format=\"appended\" offset=\"  {off}\" />\n"
            );
        }
        head += "<AppendedData encoding=\"raw\">\n_";
        let mut bytes = head.into_bytes();
        bytes.extend(&data);
        let v = parse_vtu(&bytes).expect("parses");
        assert_eq!(v.time, 0.05);
        assert_eq!(
            v.boxes,
            vec![([0.0; 3], [1.0; 3]), ([1.0, 0.0, 0.0], [2.0, 1.0, 1.0])]
        );
        assert_eq!(v.face_vel[0], [0.0, 0.0, -1.0]);
        assert!((v.ep_g[0] - 0.4).abs() < 1e-7);
        let g = velocity_gradients(&v.boxes, &v.face_vel);
        // ∂w/∂x = (1 − (−1)) / 1
        assert!((g[0][2] - 2.0).abs() < 1e-12);
        // truncated data is an error, not a panic
        assert!(parse_vtu(&bytes[..bytes.len() - 3]).is_err());
    }

    /// Unit cubes (m) at the given integer corners.
    fn unit_boxes(corners: &[[f64; 3]]) -> Vec<([f64; 3], [f64; 3])> {
        corners
            .iter()
            .map(|&lo| (lo, lo.map(|x| x + 1.0)))
            .collect()
    }

    /// MFIX writes each cell's high-face velocities; the centre value is the mean of the
    /// low and high faces (the parser took the high face as the centre's before
    /// 2026-12-24, half a cell off: this test fails for that reading).
    #[test]
    fn staggered_velocities_are_centred_between_their_two_faces() {
        // a column of three cells on an outflow bottom, a wall above
        let boxes = unit_boxes(&[[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 2.0]]);
        let faces = [[0.0, 0.0, -3.0], [0.0, 0.0, -2.0], [0.0, 0.0, 0.0]];
        let silo = FaceLayout {
            periodic: [false; 3],
            outflow_bottom: true,
        };
        let (centre, normal) = cell_centred_velocities(&boxes, &faces, silo);
        // bottom cell: zero gradient through the outflow face
        assert_eq!(centre[0][2], -3.0);
        assert_eq!(normal[0][2], 0.0);
        // middle: between its faces −3 (below) and −2 (above)
        assert_eq!(centre[1][2], -2.5);
        assert_eq!(normal[1][2], 1.0);
        // top: −2 below, the closed top (its own written face, 0) above
        assert_eq!(centre[2][2], -1.0);
        assert_eq!(normal[2][2], 2.0);
        // a closed bottom (a box) has no flow through it
        let closed = FaceLayout {
            periodic: [false; 3],
            outflow_bottom: false,
        };
        let (centre, _) = cell_centred_velocities(&boxes, &faces, closed);
        assert_eq!(centre[0][2], -1.5);
        // two cells along a cyclic x: the first cell's low face is the last cell's high face
        let boxes = unit_boxes(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]);
        let faces = [[1.0, 0.0, 0.0], [3.0, 0.0, 0.0]];
        let couette = FaceLayout {
            periodic: [true, false, false],
            outflow_bottom: false,
        };
        let (centre, normal) = cell_centred_velocities(&boxes, &faces, couette);
        assert_eq!(centre[0][0], 2.0);
        assert_eq!(centre[1][0], 2.0);
        assert_eq!(normal[0][0], -2.0);
        let (centre, _) = cell_centred_velocities(&boxes, &faces, closed);
        // without the wrap the first cell's low face is a wall
        assert_eq!(centre[0][0], 0.5);
    }
}

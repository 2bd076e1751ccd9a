//! The two-fluid case format (`scene = "tfm-silo"`): geometry in particle diameters like
//! the DEM cases, material properties in SI units (the paper's Table 1), the frictional
//! model and every numerical cap. Errors name the file, the key and the fix.
//!
//! `scene = "tfm-box"` is a closed box (no plate, no orifice, walls on every side but a
//! free-slip top) for the verification ladder's rungs with analytic answers (`[ladder]`:
//! homogeneous cooling against Haff's law, a column at rest against its weight); the same
//! keys, with `geometry.orifice`, `below` and `dz_below` absent and `material.gravity`
//! allowed to be 0.

use super::{
    CaseError, MergedCase, check_gate, in_range, invalid, non_negative, positive, result_name,
};
use crate::analysis::discharge::RateWindow;
use crate::tfm::closures::{JohnsonJackson, KineticTransport, Material, RadialDistribution};
use crate::tfm::friction::schaeffer::SCHAEFFER_PREFACTOR_PA;
use crate::tfm::friction::{Css, Friction, Schaeffer, SrivastavaSundaresan};
use crate::tfm::grid::SiloGeometry;
use crate::tfm::linsolve::Preconditioner;
use crate::tfm::solver::{
    Convection, CrossTerms, EdgeViscosity, FrictionalTheta, MovingWalls, NewtonSlope, Numerics,
    Outflow, Physics, PlateWall, PressureForce, ThetaModel,
};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TfmCaseFile {
    pub base: Option<String>,
    pub name: Option<String>,
    #[serde(default)]
    pub description: String,
    pub scene: String,
    pub material: MaterialSection,
    pub walls: WallsSection,
    pub geometry: GeometrySection,
    pub initial: InitialSection,
    pub model: ModelSection,
    pub schaeffer: Option<SchaefferSection>,
    pub srivastava_sundaresan: Option<SsSection>,
    pub css: Option<CssSection>,
    #[serde(default)]
    pub numerics: NumericsSection,
    pub run: RunSection,
    #[serde(default)]
    pub output: TfmOutputSection,
    /// What only the OpenFOAM driver reads (gas, alphaMinFriction, time step).
    pub openfoam: Option<OpenFoamSection>,
    /// What only the MFIX driver reads (the plate model).
    pub mfix: Option<MfixSection>,
    /// Beverloo's c and k for the summary's correlation rate (defaults 0.58, 1.5; the bulk
    /// density is the initial fill's, `initial.solid_fraction`).
    #[serde(default)]
    pub beverloo: super::BeverlooSection,
    /// The published figures this case reproduces.
    pub paper: Option<super::PaperSection>,
    /// CI gate of the native solver against a stored reference (`silo-verify gate`).
    pub gate: Option<crate::case::GateSection>,
    /// The expected outcome of a hard case (`expect::ExpectSection`).
    pub expect: Option<crate::case::expect::ExpectSection>,
    /// The ladder rung a `tfm-box` case is (required there, refused in a silo).
    pub ladder: Option<LadderSection>,
    /// Plane Couette (rung 2): the box is periodic in x and its y walls slide.
    pub couette: Option<CouetteSection>,
}

/// `[couette]` of the plane Couette rung (`ladder.rung = "plane-couette"`): x periodic, the
/// walls at y = 0 and y = W slide along x at −U and +U (no slip, adiabatic), the floor and
/// the top free slip, no gravity, the box full. The initial velocity is the linear profile
/// u = γ̇ (y − W/2) with γ̇ = 2U/W.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CouetteSection {
    /// U, m/s.
    pub wall_speed: f64,
    /// The start: the steady linear profile, or the bed at rest (the walls then drag it
    /// up to the profile by the solids viscosity).
    #[serde(default)]
    pub start: CouetteStart,
}

/// How a plane Couette box starts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CouetteStart {
    /// u = γ̇ (y − W/2).
    #[default]
    Linear,
    /// u = 0.
    Rest,
}

/// `[ladder]` of a `tfm-box` case: which analytic answer the box is checked against.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LadderSection {
    pub rung: Rung,
    /// The rung's number in the ladder's table (1: simplest).
    pub number: u32,
    /// Allowed relative error against the analytic answer (the target: 0.02).
    #[serde(default = "two_percent")]
    pub tolerance: f64,
}

/// A ladder rung with an analytic answer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Rung {
    /// Uniform ν and Θ0 at rest, no gravity, adiabatic walls: Θ(t) against Haff's law.
    HomogeneousCooling,
    /// A column on a closed bottom under gravity: no creep, the bottom pressure equal to
    /// the weight above the bottom cells' centres.
    ColumnAtRest,
    /// Plane Couette flow without gravity between sliding no-slip, adiabatic walls: the
    /// core's Θ, shear stress and pressure against local equilibrium at its ν and γ̇.
    PlaneCouette,
}

fn two_percent() -> f64 {
    0.02
}

/// Table 1 of the paper.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSection {
    /// ρ_s, kg/m³.
    pub density: f64,
    /// d, mm.
    pub diameter_mm: f64,
    /// Particle-particle restitution e.
    pub restitution: f64,
    /// ν_max.
    pub nu_max: f64,
    /// Angle of internal friction φ, degrees.
    pub internal_friction_deg: f64,
    /// Gravity, m/s².
    #[serde(default = "g_si")]
    pub gravity: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallsSection {
    /// Specularity φ'.
    pub specularity: f64,
    /// e_w.
    pub restitution: f64,
    /// Wall friction angle δ, degrees.
    pub friction_deg: f64,
    /// The plate's wall condition: `johnson-jackson` (default, as the side walls) or
    /// `frictionless` (a mirror of MFIX's `surface` plate: `tfm::solver::PlateWall`).
    #[serde(default)]
    pub plate: PlateWall,
}

/// Lengths in particle diameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeometrySection {
    pub width: [f64; 2],
    pub height: f64,
    /// Side of the square orifice (= its hydraulic diameter).
    #[serde(default)]
    pub orifice: f64,
    /// Height of the free-fall region below the plate.
    #[serde(default)]
    pub below: f64,
    /// Empty cells above the fill, so the bed may dilate.
    #[serde(default = "four")]
    pub headspace: f64,
    /// Cell size across (x and y).
    pub dx: f64,
    /// Cell height above the plate.
    pub dz: f64,
    /// Cell height below the plate.
    #[serde(default)]
    pub dz_below: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSection {
    pub solid_fraction: f64,
    /// Fill height above the plate, d.
    pub fill_height: f64,
    /// Initial Θ in units of d g.
    pub theta: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrictionKind {
    KineticOnly,
    Schaeffer,
    SrivastavaSundaresan,
    Css,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSection {
    pub friction: FrictionKind,
    /// `pde`, `algebraic` or `none` (CSS only).
    pub granular_energy: ThetaModel,
    /// g0: `lun-savage` (default; OpenFOAM's SinclairJackson) or `carnahan-starling`
    /// (MFIX 21.3's only monodisperse form but Ma-Ahmadi): `tfm::closures` gives both.
    #[serde(default)]
    pub radial_distribution: RadialDistribution,
    /// Kinetic-theory shear viscosity and conductivity: `lun` (default, the paper's and
    /// MFIX's) or `openfoam-gidaspow` (OpenFOAM's Gidaspow models, a mirror for controlled
    /// comparisons: `tfm::closures`).
    #[serde(default)]
    pub kinetic_transport: KineticTransport,
    /// The solids-pressure force: `gradient` (default, −∇P_s), `openfoam-alpha-gradient`
    /// (OpenFOAM's pPrime ∇α form) or `openfoam-face-slope` (its discrete form on each
    /// face), mirrors for controlled comparisons: `tfm::solver::PressureForce`.
    #[serde(default)]
    pub pressure_force: PressureForce,
    /// The solids viscosity at momentum control-volume edges: `arithmetic` (default, the
    /// four cells' mean) or `mfix-harmonic` (MFIX's nested harmonic means, a mirror for
    /// controlled comparisons: `tfm::solver::EdgeViscosity`).
    #[serde(default)]
    pub edge_viscosity: EdgeViscosity,
    /// The momentum convection term: `non-conservative` (default, u_b ∂u_a/∂x_b upwind with
    /// the face's mean ν) or `mfix-conservative` (MFIX's upwind on the control volume's mass
    /// fluxes, a mirror for controlled comparisons: `tfm::solver::Convection`).
    #[serde(default)]
    pub convection: Convection,
    /// The solids velocity on the bottom outflow faces: `zero-gradient` (default, the face
    /// above's, outflow only) or `mfix-pressure` (MFIX's pressure outflow: solved from its
    /// momentum equation with a ghost cell that copies the bottom cell, a mirror for
    /// controlled comparisons: `tfm::solver::Outflow`).
    #[serde(default)]
    pub outflow: Outflow,
    /// Θ past the frictional onset: `solved` (default) or `mfix-schaeffer-zero` (MFIX's
    /// Schaeffer rule, Θ = 10⁻⁸ m²/s² where ν > ν_max; Schaeffer with the Θ PDE only, a
    /// mirror for controlled comparisons: `tfm::solver::FrictionalTheta`).
    #[serde(default)]
    pub frictional_theta: FrictionalTheta,
}

impl ModelSection {
    /// The frictional model's name in labels.
    pub fn friction_label(&self) -> &'static str {
        match self.friction {
            FrictionKind::KineticOnly => "kinetic theory only",
            FrictionKind::Schaeffer => "Schaeffer",
            FrictionKind::SrivastavaSundaresan => "Srivastava-Sundaresan",
            FrictionKind::Css => "CSS",
        }
    }
}

/// MFIX defaults (documented in `closures`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SchaefferSection {
    #[serde(default = "stiff_prefactor")]
    pub prefactor_pa: f64,
    /// Volume fraction where the frictional pressure A (ν − onset)^10 starts (default
    /// `material.nu_max`, the paper's eq 12 and MFIX's; OpenFOAM's `alphaMinFriction` is
    /// the mirror, and an OpenFOAM run of the case takes it as its alphaMinFriction).
    pub onset: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SsSection {
    #[serde(default = "fr_pa")]
    pub fr_pa: f64,
    #[serde(default = "two")]
    pub r: f64,
    #[serde(default = "five")]
    pub s: f64,
    #[serde(default = "half")]
    pub nu_min: f64,
    #[serde(default = "n_comp")]
    pub n_compaction: f64,
    #[serde(default = "stiff_prefactor")]
    pub prefactor_pa: f64,
}

/// No defaults: ν_c depends on the friction coefficient, k_n on the particles modelled.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CssSection {
    pub nu_c: Option<f64>,
    /// k_n in the DEM's reduced units m g / d.
    pub kn: Option<f64>,
    /// Where ν_c comes from (recorded in the summary).
    #[serde(default)]
    pub nu_c_source: String,
}

/// The `[numerics]` table: every key defaults to `tfm::solver::Numerics::default()` (the
/// one place each default, its unit and its reason are stated), `g0_cap_fraction` to 0.999.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NumericsSection {
    #[serde(default = "dt_max")]
    pub dt_max: f64,
    #[serde(default = "cfl")]
    pub cfl: f64,
    /// Frictional viscosity cap, Pa·s (MFIX: 1000 poise).
    #[serde(default = "mu_max")]
    pub mu_max: f64,
    /// Θ floor, m²/s².
    #[serde(default = "theta_min")]
    pub theta_min: f64,
    /// g0 evaluated at most at this fraction of ν_max.
    #[serde(default = "g0_cap")]
    pub g0_cap_fraction: f64,
    #[serde(default = "outer_tol")]
    pub outer_tol: f64,
    #[serde(default = "outer_accept")]
    pub outer_accept: f64,
    #[serde(default = "max_outer")]
    pub max_outer: usize,
    /// Outer iterations a step may add after max_outer, while its change is still above
    /// outer_accept, before it is rejected at half the step.
    #[serde(default = "outer_retry")]
    pub outer_retry: usize,
    /// After a rejection at dt, steps stay below this × dt, a ceiling that rises by
    /// ceiling_relax per accepted step (1 and 1: off, the default).
    #[serde(default = "rejection_ceiling")]
    pub rejection_ceiling: f64,
    #[serde(default = "ceiling_relax")]
    pub ceiling_relax: f64,
    /// Cells and faces with ν below this are empty.
    #[serde(default = "nu_void")]
    pub nu_void: f64,
    /// Floor of the slip speed in the linearised Coulomb wall friction, m/s.
    #[serde(default = "slip_floor")]
    pub slip_floor: f64,
    /// Optional accuracy limit: dt at most this fraction of the local Haff cooling time
    /// (off by default; the cooling rung uses it).
    pub cooling_fraction: Option<f64>,
    /// Preconditioner of the linear solves: "jacobi" (default) or "dic".
    #[serde(default = "preconditioner")]
    pub preconditioner: Preconditioner,
    /// Slope of the solids-pressure Newton iterations: "tangent" (default) or
    /// "log-pressure" (`tfm::solver::NewtonSlope`).
    #[serde(default = "newton_slope")]
    pub newton_slope: NewtonSlope,
    /// Relative residuals at which the linear solves stop: the solids-pressure correction,
    /// each momentum component and the granular energy (`tfm::solver::Numerics`).
    #[serde(default = "pressure_tol")]
    pub pressure_tol: f64,
    #[serde(default = "momentum_tol")]
    pub momentum_tol: f64,
    /// The momentum solves' relative residual in each step's first outer iteration
    /// (absent: `momentum_tol`).
    pub first_outer_momentum_tol: Option<f64>,
    #[serde(default = "theta_tol")]
    pub theta_tol: f64,
    /// Which velocities the viscous cross terms take: "step-start" (default, MFIX's form)
    /// or "outer-iterate" (`tfm::solver::CrossTerms`).
    #[serde(default = "cross_terms")]
    pub cross_terms: CrossTerms,
}

impl Default for NumericsSection {
    fn default() -> Self {
        toml::from_str("").expect("defaults")
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// Simulated time at most, s.
    pub max_time: f64,
    /// Stop once this fraction of the initial mass has crossed the orifice.
    #[serde(default = "stop_fraction")]
    pub stop_fraction: f64,
    /// Field sampling interval, s.
    #[serde(default = "sample_interval")]
    pub sample_interval: f64,
    /// Rate window as fractions of the initial mass, and batches.
    #[serde(default = "super::default_rate_window")]
    pub rate_window: [f64; 2],
    #[serde(default = "super::default_rate_blocks")]
    pub rate_blocks: usize,
}

/// Comparison-grid settings, the same keys and meaning as the DEM cases' `[output]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TfmOutputSection {
    #[serde(default = "two")]
    pub bin: f64,
    #[serde(default = "two")]
    pub profile_height: f64,
    #[serde(default = "one")]
    pub profile_bin: f64,
}

impl Default for TfmOutputSection {
    fn default() -> Self {
        toml::from_str("").expect("defaults")
    }
}

fn g_si() -> f64 {
    9.81
}
fn four() -> f64 {
    4.0
}
fn one() -> f64 {
    1.0
}
fn two() -> f64 {
    2.0
}
fn five() -> f64 {
    5.0
}
fn half() -> f64 {
    0.5
}
fn n_comp() -> f64 {
    1.03
}
fn stiff_prefactor() -> f64 {
    SCHAEFFER_PREFACTOR_PA
}
fn fr_pa() -> f64 {
    0.05
}
fn dt_max() -> f64 {
    Numerics::default().dt_max
}
fn preconditioner() -> Preconditioner {
    Numerics::default().preconditioner
}
fn newton_slope() -> NewtonSlope {
    Numerics::default().newton_slope
}
fn cross_terms() -> CrossTerms {
    Numerics::default().cross_terms
}
fn pressure_tol() -> f64 {
    Numerics::default().pressure_tol
}
fn momentum_tol() -> f64 {
    Numerics::default().momentum_tol
}
fn theta_tol() -> f64 {
    Numerics::default().theta_tol
}
fn cfl() -> f64 {
    Numerics::default().cfl
}
fn mu_max() -> f64 {
    Numerics::default().mu_max
}
fn theta_min() -> f64 {
    Numerics::default().theta_min
}
fn g0_cap() -> f64 {
    0.999
}
fn outer_tol() -> f64 {
    Numerics::default().outer_tol
}
fn outer_accept() -> f64 {
    Numerics::default().outer_accept
}
fn max_outer() -> usize {
    Numerics::default().max_outer
}
fn outer_retry() -> usize {
    Numerics::default().outer_retry
}
fn rejection_ceiling() -> f64 {
    Numerics::default().rejection_ceiling
}
fn ceiling_relax() -> f64 {
    Numerics::default().ceiling_relax
}
fn nu_void() -> f64 {
    Numerics::default().nu_void
}
fn slip_floor() -> f64 {
    Numerics::default().slip_floor
}
fn stop_fraction() -> f64 {
    0.65
}
fn sample_interval() -> f64 {
    0.01
}

/// A validated two-fluid case, resolved into solver inputs.
#[derive(Clone, Debug)]
pub struct TfmCase {
    pub name: String,
    pub source: String,
    pub hash: String,
    pub file: TfmCaseFile,
    pub physics: Physics,
    pub numerics: Numerics,
    /// Diameter, m.
    pub d: f64,
    pub warnings: Vec<String>,
}

impl TfmCase {
    /// A closed `tfm-box` (the ladder's rungs 1 and 3), not a silo.
    pub fn is_box(&self) -> bool {
        self.file.scene == "tfm-box"
    }
    /// The closed box of a `tfm-box` case (m).
    pub fn box_geometry(&self) -> crate::tfm::grid::BoxGeometry {
        let g = &self.file.geometry;
        crate::tfm::grid::BoxGeometry {
            width: g.width.map(|w| w * self.d),
            height: g.height * self.d,
            dx: g.dx * self.d,
            dz: g.dz * self.d,
            couette: self.file.couette.is_some(),
        }
    }
    pub fn geometry(&self) -> SiloGeometry {
        let g = &self.file.geometry;
        SiloGeometry {
            width: g.width.map(|w| w * self.d),
            height: g.height * self.d,
            headspace: g.headspace * self.d,
            orifice: g.orifice * self.d,
            below: g.below * self.d,
            dx: g.dx * self.d,
            dz_silo: g.dz * self.d,
            dz_below: g.dz_below * self.d,
        }
    }
    pub fn rate_window(&self) -> RateWindow {
        RateWindow {
            lo: self.file.run.rate_window[0],
            hi: self.file.run.rate_window[1],
            blocks: self.file.run.rate_blocks,
        }
    }
    /// Mass of one particle, kg.
    pub fn particle_mass(&self) -> f64 {
        self.file.material.density * std::f64::consts::PI / 6.0 * self.d.powi(3)
    }
    /// sqrt(d/g), s.
    pub fn time_unit(&self) -> f64 {
        (self.d / self.file.material.gravity).sqrt()
    }
    /// Which model label a result carries.
    pub fn model_label(&self) -> String {
        let f = self.file.model.friction_label();
        let g0 = match self.file.model.radial_distribution {
            RadialDistribution::LunSavage => "",
            RadialDistribution::CarnahanStarling => ", g0 Carnahan-Starling",
        };
        let transport = match self.file.model.kinetic_transport {
            KineticTransport::Lun => "",
            KineticTransport::OpenfoamGidaspow => {
                ", OpenFOAM's Gidaspow viscosity and conductivity"
            }
        };
        let onset = match self.file.schaeffer.as_ref().and_then(|s| s.onset) {
            Some(o) if self.file.model.friction == FrictionKind::Schaeffer => {
                format!(", frictional onset {o}")
            }
            _ => String::new(),
        };
        let force = match self.file.model.pressure_force {
            PressureForce::Gradient => "",
            PressureForce::OpenfoamAlphaGradient => {
                ", OpenFOAM's pPrime grad(alpha) pressure force"
            }
            PressureForce::OpenfoamFaceSlope => {
                ", OpenFOAM's face pPrime times the jump in alpha as the pressure force"
            }
        };
        let plate = match self.file.walls.plate {
            PlateWall::JohnsonJackson => "",
            PlateWall::Frictionless => ", frictionless plate",
        };
        let edge = match self.file.model.edge_viscosity {
            EdgeViscosity::Arithmetic => "",
            EdgeViscosity::MfixHarmonic => ", MFIX's harmonic edge viscosity",
        };
        let convection = match self.file.model.convection {
            Convection::NonConservative => "",
            Convection::MfixConservative => ", MFIX's conservative convection",
        };
        let outflow = match self.file.model.outflow {
            Outflow::ZeroGradient => "",
            Outflow::MfixPressure => ", MFIX's pressure outflow",
        };
        let ftheta = match self.file.model.frictional_theta {
            FrictionalTheta::Solved => "",
            FrictionalTheta::MfixSchaefferZero => ", MFIX's zero Theta past the onset",
        };
        format!(
            "{f} (granular energy: {:?}{g0}{transport}{onset}{force}{plate}{edge}{convection}{outflow}{ftheta})",
            self.file.model.granular_energy
        )
    }
}

fn whole_cells(file: &str, key: &str, len: f64, cell: f64, what: &str) -> Result<(), CaseError> {
    let n = len / cell;
    if (n - n.round()).abs() > 1e-9 || n.round() < 1.0 {
        return Err(invalid(
            file,
            key,
            format!("{len} d is not a whole number of {cell} d cells ({what})"),
            format!("make `{key}` a multiple of the cell size {cell}, or change the cell size"),
        ));
    }
    Ok(())
}

/// Validates a merged `tfm-silo` table.
pub(crate) fn validate_tfm(m: MergedCase) -> Result<TfmCase, CaseError> {
    let label = m.label.clone();
    let f: TfmCaseFile = toml::Value::Table(m.table)
        .try_into()
        .map_err(|e: toml::de::Error| super::schema_error(&label, e))?;
    let fl = label.as_str();
    let name = result_name(fl, f.name.as_deref(), &m.stem)?;
    let is_box = f.scene == "tfm-box";
    validate_material_and_walls(fl, &f, is_box)?;
    validate_initial(fl, &f, is_box)?;
    if is_box {
        validate_box(fl, &f)?;
    } else {
        validate_geometry(fl, &f)?;
        if f.ladder.is_some() {
            return Err(invalid(
                fl,
                "ladder",
                "a [ladder] table belongs to a `tfm-box` case",
                "remove [ladder] or set scene = \"tfm-box\"",
            ));
        }
        if f.couette.is_some() {
            return Err(invalid(
                fl,
                "couette",
                "a [couette] table belongs to a `tfm-box` plane-couette rung",
                "remove [couette] or set scene = \"tfm-box\"",
            ));
        }
    }
    let mat = &f.material;
    let d = mat.diameter_mm * 1e-3;
    let material = Material {
        rho_s: mat.density,
        d,
        e: mat.restitution,
        nu_max: mat.nu_max,
        g0_cap_fraction: f.numerics.g0_cap_fraction,
        rdf: f.model.radial_distribution,
        transport: f.model.kinetic_transport,
    };
    let friction = resolve_friction(fl, &f, d)?;
    check_granular_energy(fl, &f, &friction)?;
    let numerics = resolve_numerics(fl, &f)?;
    validate_run(fl, &f)?;
    validate_output(fl, &f)?;
    if let Some(g) = &f.gate {
        check_gate(fl, g)?;
    }
    if let Some(dt) = f.mfix.as_ref().and_then(|m| m.dt_max) {
        positive(fl, "mfix.dt_max", dt, "s")?;
    }
    if let Some(u) = f.mfix.as_ref().and_then(|m| m.theta_under_relaxation) {
        in_range(
            fl,
            "mfix.theta_under_relaxation",
            u,
            0.01,
            1.0,
            "under-relaxation factor",
        )?;
    }
    let physics = Physics {
        material,
        friction,
        theta_model: f.model.granular_energy,
        walls: JohnsonJackson {
            specularity: f.walls.specularity,
            e_w: f.walls.restitution,
            delta: f.walls.friction_deg.to_radians(),
            nu_max: mat.nu_max,
        },
        gravity: [0.0, 0.0, -mat.gravity],
        moving_walls: f.couette.as_ref().map(|c| MovingWalls {
            speed: c.wall_speed,
        }),
        pressure_force: f.model.pressure_force,
        plate: f.walls.plate,
        edge_viscosity: f.model.edge_viscosity,
        convection: f.model.convection,
        outflow: f.model.outflow,
        frictional_theta: f.model.frictional_theta,
    };
    Ok(TfmCase {
        name,
        source: label,
        hash: m.hash,
        file: f,
        physics,
        numerics,
        d,
        warnings: Vec::new(),
    })
}

/// `[material]` and `[walls]`: positive SI properties, fractions and angles in range.
fn validate_material_and_walls(fl: &str, f: &TfmCaseFile, is_box: bool) -> Result<(), CaseError> {
    let mat = &f.material;
    positive(fl, "material.density", mat.density, "kg/m³")?;
    positive(fl, "material.diameter_mm", mat.diameter_mm, "mm")?;
    if is_box {
        non_negative(fl, "material.gravity", mat.gravity, "m/s²")?;
    } else {
        positive(fl, "material.gravity", mat.gravity, "m/s²")?;
    }
    in_range(
        fl,
        "material.restitution",
        mat.restitution,
        0.0,
        1.0,
        "coefficient of restitution",
    )?;
    in_range(
        fl,
        "material.nu_max",
        mat.nu_max,
        0.3,
        0.74,
        "maximum packing",
    )?;
    in_range(
        fl,
        "material.internal_friction_deg",
        mat.internal_friction_deg,
        0.0,
        89.0,
        "degrees",
    )?;
    in_range(
        fl,
        "walls.specularity",
        f.walls.specularity,
        0.0,
        1.0,
        "specularity",
    )?;
    in_range(
        fl,
        "walls.restitution",
        f.walls.restitution,
        0.0,
        1.0,
        "wall restitution",
    )?;
    in_range(
        fl,
        "walls.friction_deg",
        f.walls.friction_deg,
        0.0,
        89.0,
        "degrees",
    )?;
    Ok(())
}

/// `[initial]`: a fill below maximum packing, a positive Θ.
fn validate_initial(fl: &str, f: &TfmCaseFile, is_box: bool) -> Result<(), CaseError> {
    let mat = &f.material;
    let ini = &f.initial;
    in_range(
        fl,
        "initial.solid_fraction",
        ini.solid_fraction,
        0.0,
        1.0,
        "volume fraction",
    )?;
    // a box (the column rung) may start compacted a little past ν_max, where the
    // frictional pressure holds it from the start
    if is_box && ini.solid_fraction > mat.nu_max + 0.02 {
        return Err(invalid(
            fl,
            "initial.solid_fraction",
            format!(
                "{} is more than 0.02 above material.nu_max = {}: the frictional pressure (~ (nu - nu_max)^10) would blow the box apart",
                ini.solid_fraction, mat.nu_max
            ),
            "start at most 0.02 above nu_max (the column rung: 0.655)",
        ));
    }
    if !is_box && ini.solid_fraction >= mat.nu_max {
        return Err(invalid(
            fl,
            "initial.solid_fraction",
            format!(
                "{} is not below material.nu_max = {} (the frictional pressure would start at or past maximum packing)",
                ini.solid_fraction, mat.nu_max
            ),
            "set initial.solid_fraction below material.nu_max (the paper: 0.60 and 0.65)",
        ));
    }
    positive(fl, "initial.theta", ini.theta, "units of d g")?;
    Ok(())
}

/// A `tfm-box`'s geometry and `[ladder]`: whole cells, no orifice or region below, a fill
/// inside the box.
fn validate_box(fl: &str, f: &TfmCaseFile) -> Result<(), CaseError> {
    let g = &f.geometry;
    let Some(l) = &f.ladder else {
        return Err(invalid(
            fl,
            "ladder",
            "a `tfm-box` case needs a [ladder] table (which rung it is)",
            "add [ladder] with rung = \"homogeneous-cooling\" or \"column-at-rest\" and number",
        ));
    };
    in_range(
        fl,
        "ladder.tolerance",
        l.tolerance,
        1e-6,
        1.0,
        "relative error",
    )?;
    for (k, v) in [
        ("geometry.width[0]", g.width[0]),
        ("geometry.width[1]", g.width[1]),
        ("geometry.height", g.height),
        ("geometry.dx", g.dx),
        ("geometry.dz", g.dz),
    ] {
        positive(fl, k, v, "particle diameters")?;
    }
    for (k, v) in [
        ("geometry.orifice", g.orifice),
        ("geometry.below", g.below),
        ("geometry.dz_below", g.dz_below),
    ] {
        if v != 0.0 {
            return Err(invalid(
                fl,
                k,
                "a `tfm-box` is closed: it has no orifice and no region below a plate",
                format!("remove `{k}`"),
            ));
        }
    }
    whole_cells(fl, "geometry.width", g.width[0], g.dx, "cells across")?;
    whole_cells(fl, "geometry.width", g.width[1], g.dx, "cells across")?;
    whole_cells(fl, "geometry.height", g.height, g.dz, "layers")?;
    whole_cells(
        fl,
        "initial.fill_height",
        f.initial.fill_height,
        g.dz,
        "filled layers",
    )?;
    if f.initial.fill_height > g.height + 1e-9 {
        return Err(invalid(
            fl,
            "initial.fill_height",
            "above geometry.height",
            "fill at most to the box height",
        ));
    }
    validate_couette(fl, f, l)?;
    let cells =
        (g.width[0] / g.dx).round() * (g.width[1] / g.dx).round() * (g.height / g.dz).round();
    if cells > MAX_CELLS as f64 {
        return Err(invalid(
            fl,
            "geometry.dx",
            format!("the grid would have {cells:.3e} cells, more than the limit of {MAX_CELLS}"),
            "use coarser cells",
        ));
    }
    Ok(())
}

/// `[couette]` goes with `ladder.rung = "plane-couette"` and back; the Couette box is full,
/// without gravity, at least three cells long in its periodic x.
fn validate_couette(fl: &str, f: &TfmCaseFile, l: &LadderSection) -> Result<(), CaseError> {
    let g = &f.geometry;
    let Some(c) = &f.couette else {
        if l.rung == Rung::PlaneCouette {
            return Err(invalid(
                fl,
                "couette",
                "the plane-couette rung needs a [couette] table (the walls' speed)",
                "add [couette] with wall_speed = <m/s>",
            ));
        }
        return Ok(());
    };
    if l.rung != Rung::PlaneCouette {
        return Err(invalid(
            fl,
            "couette",
            format!(
                "[couette] makes the box periodic with sliding walls, which is the plane-couette rung, not {:?}",
                l.rung
            ),
            "remove [couette] or set ladder.rung = \"plane-couette\"",
        ));
    }
    positive(fl, "couette.wall_speed", c.wall_speed, "m/s")?;
    if c.wall_speed > 100.0 {
        return Err(invalid(
            fl,
            "couette.wall_speed",
            format!("{} m/s is not a granular shear flow", c.wall_speed),
            "give the walls' speed in m/s (e.g. 0.08)",
        ));
    }
    if f.material.gravity != 0.0 {
        return Err(invalid(
            fl,
            "material.gravity",
            "plane Couette is gravity-free here (a uniform bed is the analytic answer)",
            "set material.gravity = 0.0",
        ));
    }
    if (f.initial.fill_height - g.height).abs() > 1e-9 {
        return Err(invalid(
            fl,
            "initial.fill_height",
            "the Couette box must be full (no free surface)",
            format!("set initial.fill_height = geometry.height = {}", g.height),
        ));
    }
    if (g.width[0] / g.dx).round() < 3.0 {
        return Err(invalid(
            fl,
            "geometry.width",
            "the periodic x of a Couette box needs at least 3 cells",
            "make geometry.width[0] at least 3 × geometry.dx",
        ));
    }
    Ok(())
}

/// `[geometry]`: positive lengths that are whole numbers of cells, an orifice the grid
/// resolves, a fill inside the silo.
fn validate_geometry(fl: &str, f: &TfmCaseFile) -> Result<(), CaseError> {
    let ini = &f.initial;
    let g = &f.geometry;
    for (k, v) in [
        ("geometry.width[0]", g.width[0]),
        ("geometry.width[1]", g.width[1]),
        ("geometry.height", g.height),
        ("geometry.orifice", g.orifice),
        ("geometry.dx", g.dx),
        ("geometry.dz", g.dz),
        ("geometry.dz_below", g.dz_below),
    ] {
        positive(fl, k, v, "particle diameters")?;
    }
    positive(
        fl,
        "geometry.below",
        g.below,
        "the free-fall region under the plate, d; without it the plate and its orifice would not exist",
    )?;
    if g.headspace < 0.0 {
        return Err(invalid(
            fl,
            "geometry.headspace",
            "negative length",
            "use a length ≥ 0 (default 4 d)",
        ));
    }
    whole_cells(fl, "geometry.width", g.width[0], g.dx, "cells across")?;
    whole_cells(fl, "geometry.width", g.width[1], g.dx, "cells across")?;
    whole_cells(fl, "geometry.height", g.height, g.dz, "silo layers")?;
    // a fill height inside a cell fills that cell in part (native solver); the OpenFOAM
    // driver, whose setFields fills whole cells, refuses it
    positive(
        fl,
        "initial.fill_height",
        ini.fill_height,
        "height of the fill, d",
    )?;
    whole_cells(
        fl,
        "geometry.below",
        g.below,
        g.dz_below,
        "layers below the plate",
    )?;
    if g.headspace > 0.0 {
        whole_cells(fl, "geometry.headspace", g.headspace, g.dz, "empty layers")?;
    }
    if g.orifice / g.dx < 2.0 - 1e-9 {
        return Err(invalid(
            fl,
            "geometry.orifice",
            format!(
                "the orifice ({} d) spans fewer than 2 cells of {} d: the grid does not resolve it",
                g.orifice, g.dx
            ),
            "refine geometry.dx (the paper: orifice 6 d on 1 d cells)",
        ));
    }
    whole_cells(
        fl,
        "geometry.orifice",
        g.orifice,
        g.dx,
        "cells across the orifice",
    )?;
    for w in g.width {
        whole_cells(
            fl,
            "geometry.orifice",
            0.5 * (w - g.orifice),
            g.dx,
            "cells between wall and centred orifice",
        )?;
    }
    let cells = (g.width[0] / g.dx).round()
        * (g.width[1] / g.dx).round()
        * ((g.height + g.headspace) / g.dz + g.below / g.dz_below).round();
    if cells > MAX_CELLS as f64 {
        return Err(invalid(
            fl,
            "geometry.dx",
            format!("the grid would have {cells:.3e} cells, more than the limit of {MAX_CELLS}"),
            "use coarser cells (the paper: 1 d across, 2 d high: 8,100 cells)",
        ));
    }
    if ini.fill_height > g.height + 1e-9 {
        return Err(invalid(
            fl,
            "initial.fill_height",
            "above geometry.height",
            "fill at most to the silo height",
        ));
    }
    Ok(())
}

/// The frictional model of `model.friction` with its table's parameters (SI).
fn resolve_friction(fl: &str, f: &TfmCaseFile, d: f64) -> Result<Friction, CaseError> {
    let mat = &f.material;
    let phi = mat.internal_friction_deg.to_radians();
    let missing = |table: &str, key: &str, fix: &str| {
        invalid(
            fl,
            &format!("{table}.{key}"),
            format!("model.friction needs `{table}.{key}`, which is missing"),
            fix.to_string(),
        )
    };
    Ok(match f.model.friction {
        FrictionKind::KineticOnly => Friction::None,
        FrictionKind::Schaeffer => {
            let s = f.schaeffer.clone().unwrap_or(SchaefferSection {
                prefactor_pa: SCHAEFFER_PREFACTOR_PA,
                onset: None,
            });
            positive(fl, "schaeffer.prefactor_pa", s.prefactor_pa, "Pa")?;
            let onset = s.onset.unwrap_or(mat.nu_max);
            in_range(
                fl,
                "schaeffer.onset",
                onset,
                0.3,
                mat.nu_max,
                "volume fraction where the frictional pressure starts (at most material.nu_max)",
            )?;
            Friction::Schaeffer(Schaeffer {
                phi,
                prefactor: s.prefactor_pa,
                nu_max: onset,
            })
        }
        FrictionKind::SrivastavaSundaresan => {
            let s = f.srivastava_sundaresan.clone().ok_or_else(|| {
                missing("srivastava_sundaresan", "fr_pa", "add a [srivastava_sundaresan] table (MFIX defaults: fr_pa = 0.05, r = 2, s = 5, nu_min = 0.5)")
            })?;
            if s.nu_min >= mat.nu_max {
                return Err(invalid(
                    fl,
                    "srivastava_sundaresan.nu_min",
                    "not below material.nu_max",
                    "set nu_min below nu_max (MFIX: 0.5)",
                ));
            }
            Friction::SrivastavaSundaresan(SrivastavaSundaresan {
                phi,
                fr: s.fr_pa,
                r: s.r,
                s: s.s,
                nu_min: s.nu_min,
                nu_max: mat.nu_max,
                prefactor: s.prefactor_pa,
                n_compaction: s.n_compaction,
                d,
            })
        }
        FrictionKind::Css => {
            let s = f
                .css
                .clone()
                .ok_or_else(|| missing("css", "nu_c", "add a [css] table with nu_c and kn"))?;
            let nu_c = s.nu_c.ok_or_else(|| missing("css", "nu_c", "set css.nu_c, the critical volume fraction for the particles' friction (Chialvo, Sun & Sundaresan 2012)"))?;
            let kn = s.kn.ok_or_else(|| {
                missing(
                    "css",
                    "kn",
                    "set css.kn, the DEM normal stiffness in m g/d (the paper: 2e5)",
                )
            })?;
            in_range(
                fl,
                "css.nu_c",
                nu_c,
                0.3,
                mat.nu_max,
                "critical volume fraction",
            )?;
            positive(fl, "css.kn", kn, "m g/d")?;
            let m_p = mat.density * std::f64::consts::PI / 6.0 * d.powi(3);
            Friction::Css(Css {
                nu_c,
                kn: kn * m_p * mat.gravity / d,
                rho_s: mat.density,
                d,
            })
        }
    })
}

/// CSS carries the whole stress and no Θ; kinetic theory needs Θ; MFIX's zero-Θ rule
/// (`model.frictional_theta`) needs Schaeffer's model and the Θ PDE.
fn check_granular_energy(fl: &str, f: &TfmCaseFile, friction: &Friction) -> Result<(), CaseError> {
    let css = friction.is_whole_stress();
    if css != (f.model.granular_energy == ThetaModel::None) {
        return Err(invalid(
            fl,
            "model.granular_energy",
            if css {
                "CSS carries the whole stress and uses no granular temperature"
            } else {
                "kinetic theory needs a granular temperature"
            },
            if css {
                "set granular_energy = \"none\" with CSS"
            } else {
                "set granular_energy = \"pde\" or \"algebraic\""
            },
        ));
    }
    if f.model.frictional_theta == FrictionalTheta::MfixSchaefferZero
        && (!matches!(friction, Friction::Schaeffer(_))
            || f.model.granular_energy != ThetaModel::Pde)
    {
        return Err(invalid(
            fl,
            "model.frictional_theta",
            "\"mfix-schaeffer-zero\" is MFIX's rule for Schaeffer's model with the granular-energy equation",
            "use it with friction = \"schaeffer\" and granular_energy = \"pde\", or remove it",
        ));
    }
    Ok(())
}

/// `[numerics]` in range, into the solver's [`Numerics`].
fn resolve_numerics(fl: &str, f: &TfmCaseFile) -> Result<Numerics, CaseError> {
    let nm = &f.numerics;
    positive(fl, "numerics.dt_max", nm.dt_max, "s")?;
    in_range(fl, "numerics.cfl", nm.cfl, 1e-3, 1.0, "Courant number")?;
    positive(fl, "numerics.mu_max", nm.mu_max, "Pa s")?;
    in_range(
        fl,
        "numerics.g0_cap_fraction",
        nm.g0_cap_fraction,
        0.5,
        0.999999,
        "fraction of nu_max",
    )?;
    in_range(
        fl,
        "numerics.nu_void",
        nm.nu_void,
        1e-12,
        1e-2,
        "empty-cell threshold",
    )?;
    positive(fl, "numerics.slip_floor", nm.slip_floor, "m/s")?;
    non_negative(fl, "numerics.theta_min", nm.theta_min, "m²/s²")?;
    positive(fl, "numerics.outer_tol", nm.outer_tol, "change in ν")?;
    if nm.outer_accept < nm.outer_tol {
        return Err(invalid(
            fl,
            "numerics.outer_accept",
            format!(
                "{} is below numerics.outer_tol = {}",
                nm.outer_accept, nm.outer_tol
            ),
            "make outer_accept at least outer_tol (defaults 1e-3 and 1e-5)",
        ));
    }
    if let Some(c) = nm.cooling_fraction {
        in_range(
            fl,
            "numerics.cooling_fraction",
            c,
            1e-6,
            1.0,
            "fraction of the cooling time",
        )?;
    }
    if nm.max_outer < 2 {
        return Err(invalid(
            fl,
            "numerics.max_outer",
            format!(
                "is {}: a step's convergence is the change in ν between two outer iterations, so one outer iteration can never converge",
                nm.max_outer
            ),
            "use at least 2 (the default)",
        ));
    }
    // a bound on the retries so that a typo (1000 for 10) is an error, not a silent cost
    in_range(
        fl,
        "numerics.outer_retry",
        nm.outer_retry as f64,
        0.0,
        100.0,
        "further outer iterations before a step is rejected",
    )?;
    in_range(
        fl,
        "numerics.rejection_ceiling",
        nm.rejection_ceiling,
        0.1,
        1.0,
        "the fraction of a rejected step that later steps stay below (1: off)",
    )?;
    in_range(
        fl,
        "numerics.ceiling_relax",
        nm.ceiling_relax,
        1.0,
        2.0,
        "the factor the ceiling rises by per accepted step (1 with a ceiling below 1 keeps it for the run)",
    )?;
    for (key, v) in [
        ("numerics.pressure_tol", Some(nm.pressure_tol)),
        ("numerics.momentum_tol", Some(nm.momentum_tol)),
        (
            "numerics.first_outer_momentum_tol",
            nm.first_outer_momentum_tol,
        ),
        ("numerics.theta_tol", Some(nm.theta_tol)),
    ] {
        let Some(v) = v else { continue };
        in_range(
            fl,
            key,
            v,
            1e-14,
            0.1,
            "a linear solve's relative residual at which it stops",
        )?;
    }
    Ok(Numerics {
        dt_max: nm.dt_max,
        cfl: nm.cfl,
        mu_max: nm.mu_max,
        theta_min: nm.theta_min,
        outer_tol: nm.outer_tol,
        outer_accept: nm.outer_accept,
        max_outer: nm.max_outer,
        outer_retry: nm.outer_retry,
        rejection_ceiling: nm.rejection_ceiling,
        ceiling_relax: nm.ceiling_relax,
        nu_void: nm.nu_void,
        slip_floor: nm.slip_floor,
        cooling_fraction: nm.cooling_fraction,
        preconditioner: nm.preconditioner,
        newton_slope: nm.newton_slope,
        pressure_tol: nm.pressure_tol,
        momentum_tol: nm.momentum_tol,
        first_outer_momentum_tol: nm.first_outer_momentum_tol,
        theta_tol: nm.theta_tol,
        cross_terms: nm.cross_terms,
        ..Numerics::default()
    })
}

/// Most cells a two-fluid grid may have (about 2 GB of fields; the paper's grid has 8,100).
pub const MAX_CELLS: usize = 5_000_000;

/// `[output]`: positive bin sizes and profile height.
fn validate_output(fl: &str, f: &TfmCaseFile) -> Result<(), CaseError> {
    let o = &f.output;
    positive(fl, "output.bin", o.bin, "bin size, d")?;
    positive(fl, "output.profile_bin", o.profile_bin, "profile bin, d")?;
    positive(
        fl,
        "output.profile_height",
        o.profile_height,
        "height of the outlet profile above the plate, d",
    )
}

/// `[run]`: a positive duration and sampling interval, a stop fraction in range, a rate
/// window inside [0, 1] with at least 3 batches.
fn validate_run(fl: &str, f: &TfmCaseFile) -> Result<(), CaseError> {
    let [lo, hi] = f.run.rate_window;
    if !(0.0 <= lo && lo < hi && hi <= 1.0) {
        return Err(invalid(
            fl,
            "run.rate_window",
            format!("[{lo}, {hi}] is not an increasing pair in [0, 1]"),
            "use e.g. [0.1, 0.6]",
        ));
    }
    if f.run.rate_blocks < 3 {
        return Err(invalid(
            fl,
            "run.rate_blocks",
            format!("{} blocks give no usable standard error", f.run.rate_blocks),
            "use 8",
        ));
    }
    positive(fl, "run.max_time", f.run.max_time, "s")?;
    in_range(
        fl,
        "run.stop_fraction",
        f.run.stop_fraction,
        0.05,
        1.0,
        "fraction of the initial mass",
    )?;
    positive(fl, "run.sample_interval", f.run.sample_interval, "s")?;
    Ok(())
}

/// `[mfix]` of a `tfm-silo` case: what only the MFIX driver (`backend::mfix`) reads.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MfixSection {
    /// How MFIX models the plate (the paper does not say how its plate was modelled).
    #[serde(default)]
    pub plate: MfixPlate,
    /// MFIX's largest time step `DT_MAX`, s (default `numerics.dt_max`). MFIX sizes its
    /// step by its iteration count only, so an accuracy test (the cooling rung) sets it.
    pub dt_max: Option<f64>,
    /// MFIX's under-relaxation of the granular energy `UR_FAC(8)` (MFIX's default 0.5).
    /// With 0.5 and the one or two outer iterations MFIX takes per step in a bed at rest,
    /// Θ is not converged within a step: the cooling rung then decays 22 % slower than
    /// Haff's law; 1.0 follows it to 0.1 % (README: the continuum ladder).
    pub theta_under_relaxation: Option<f64>,
}

/// The plate model of an MFIX run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MfixPlate {
    /// One layer (`geometry.dz_below`) of wall cells under z = 0 with Johnson-Jackson
    /// conditions on their faces; the orifice is a channel one layer long.
    #[default]
    Cells,
    /// A zero-thickness impermeable internal surface at z = 0 (MFIX applies no
    /// Johnson-Jackson friction on it).
    Surface,
}

impl MfixPlate {
    pub fn describe(self) -> &'static str {
        match self {
            MfixPlate::Cells => "one layer of Johnson-Jackson wall cells",
            MfixPlate::Surface => "zero-thickness impermeable surface",
        }
    }
}

/// The gas OpenFOAM needs as the continuous phase.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Gas {
    /// Air at 300 K and 1 bar: ρ = 1.177 kg/m³, μ = 1.846e-5 Pa s.
    Air,
    /// ρ and μ 1/100 of air's, to approach the paper's dry model.
    NearlyInert,
}

impl Gas {
    /// (density kg/m³, dynamic viscosity Pa s).
    pub fn properties(self) -> (f64, f64) {
        match self {
            Gas::Air => (1.177, 1.846e-5),
            Gas::NearlyInert => (1.177e-2, 1.846e-7),
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Gas::Air => "air",
            Gas::NearlyInert => "nearly-inert",
        }
    }
}

/// `[openfoam]` of a `tfm-silo` case: what only the OpenFOAM driver reads.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenFoamSection {
    #[serde(default = "air")]
    pub gas: Gas,
    /// `alphaMinFriction`; default per model (see `crate::backend::openfoam::settings_for`).
    pub alpha_min_friction: Option<f64>,
    /// OpenFOAM's `alphaMax` (the phase's packing limit, which MULES bounds α by, and the
    /// pole of its radial distribution); default `material.nu_max`. Above it for a bed that
    /// starts above nu_max (the ladder's column, held by Schaeffer's pressure from nu_max on).
    pub alpha_max: Option<f64>,
    /// First time step, s.
    #[serde(default = "dt0")]
    pub dt_initial: f64,
    /// `maxCo` of the adaptive time step.
    #[serde(default = "max_co")]
    pub max_courant: f64,
    /// `maxDeltaT`, s (default: `numerics.dt_max`): a bed at rest has no Courant limit, so
    /// the cooling rung bounds the step here, as `[mfix] dt_max` does for MFIX.
    pub dt_max: Option<f64>,
    /// `maxIter` of the gas/solids energy solves (uncapped they dominate the run time).
    #[serde(default = "energy_iters")]
    pub energy_max_iter: usize,
    /// `viscosityModel` and `conductivityModel` of kineticTheory (none is MFIX's Lun form:
    /// `Gidaspow`, the default, is the nearest; `Syamlal` and `HrenyaSinclair` are the
    /// others), to test how much of a gap the closure carries.
    #[serde(default = "gidaspow")]
    pub kinetic_model: KineticModel,
}

/// OpenFOAM's kinetic-theory viscosity and conductivity models.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum KineticModel {
    Gidaspow,
    Syamlal,
    HrenyaSinclair,
}

impl KineticModel {
    pub fn name(self) -> &'static str {
        match self {
            KineticModel::Gidaspow => "Gidaspow",
            KineticModel::Syamlal => "Syamlal",
            KineticModel::HrenyaSinclair => "HrenyaSinclair",
        }
    }
}

impl Default for OpenFoamSection {
    fn default() -> Self {
        toml::from_str("").expect("defaults")
    }
}

fn air() -> Gas {
    Gas::Air
}
fn dt0() -> f64 {
    1e-4
}
fn max_co() -> f64 {
    0.2
}
fn energy_iters() -> usize {
    2
}
fn gidaspow() -> KineticModel {
    KineticModel::Gidaspow
}

//! The DEM case schema (`scene = "silo"` or `"particles"`) and its validation: contact
//! laws resolved from restitution and stiffness, the time step from the collision time.

use super::{
    BeverlooSection, CaseError, GateSection, Source, check_gate, in_range, invalid, load_merged,
    non_negative, positive, result_name,
};
use crate::analysis::discharge::RateWindow;
use crate::dem::ContactModel;
use crate::dem::contact::{
    HertzMindlin, HertzianSpringDashpot, LinearSpringDashpot, gamma_n_for_restitution,
    linear_contact_time,
};
use crate::dem::silo::{DischargeSpec, FillSpec, Materials, SiloSpec};
use crate::dem::walls::OrificeShape;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Which scene a case runs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scene {
    /// Fill then discharge (paper section 2.1).
    Silo,
    /// Particles listed in a CSV file, with planes, run for a fixed time.
    Particles,
    /// Homogeneous simple shear of a periodic box (Lees-Edwards), paper section 2.4.
    Shear,
}

/// Contact law of a case.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ContactKind {
    /// Linear spring-dashpot with tangential history, eqs A.1-A.8.
    Linear,
    /// Hertzian spring-dashpot of the appendix, f = (δ/d)^(1/2).
    Hertz,
    /// Hertz-Mindlin from material properties (LIGGGHTS `model hertz tangential history`).
    HertzMindlin,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleSection {
    /// Mean diameter, d (1 by the unit convention).
    #[serde(default = "one")]
    pub diameter: f64,
    /// Relative half-width of a uniform diameter distribution.
    #[serde(default)]
    pub diameter_spread: f64,
    /// Density, m/d³: 6/π makes the reference particle's mass 1 (the paper's convention).
    #[serde(default = "unit_mass_density")]
    pub density: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSection {
    pub model: ContactKind,
    /// Normal stiffness k_n, m g/d (linear, hertz).
    pub kn: Option<f64>,
    /// k_t / k_n (default 2/7).
    #[serde(default = "two_sevenths")]
    pub kt_over_kn: f64,
    /// Normal restitution of a particle pair.
    pub restitution: f64,
    /// γ_t / γ_n (default 0: no tangential damping, as Silbert et al. 2001).
    #[serde(default)]
    pub gamma_t_over_gamma_n: f64,
    /// Interparticle friction coefficient μ_p.
    pub friction: f64,
    /// Young's modulus, m g/d² (hertz-mindlin).
    pub youngs_modulus: Option<f64>,
    /// Poisson ratio (hertz-mindlin).
    pub poisson_ratio: Option<f64>,
    /// Impact speed that sets the Hertzian collision time for dt, sqrt(g d) (default:
    /// for an explicit scene the fastest approach in `particles.file`, 2 max|v| with two
    /// or more spheres and max|v| with one, at least 1; otherwise 1, the free-fall speed
    /// over one diameter's scale).
    pub characteristic_velocity: Option<f64>,
    /// What the Coulomb limit caps: `"spring-and-damping"` (default; LAMMPS
    /// gran/hooke/history) or `"spring"` (LIGGGHTS 3.8 tangential history). The same with
    /// no tangential damping; they differ while sliding with it (Hertz-Mindlin).
    #[serde(default)]
    pub tangential_cap: crate::dem::TangentialCap,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSection {
    /// Particle-wall friction coefficient μ_w.
    pub friction: f64,
    /// Normal restitution of a particle-wall impact (default: the pair restitution). The
    /// wall is infinitely heavy, so its damping is computed with m_eff = m.
    pub restitution: Option<f64>,
    /// Young's modulus of the walls, m g/d² (`hertz-mindlin` only; default: the particle's
    /// `contact.youngs_modulus`). A rigid wall is a modulus many times the particle's:
    /// 10⁶ × gives the rigid-wall Y* to 1 part in 10⁶.
    pub youngs_modulus: Option<f64>,
    /// Poisson ratio of the walls (`hertz-mindlin` only; default: `contact.poisson_ratio`).
    pub poisson_ratio: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct TimeSection {
    /// Fixed time step, sqrt(d/g) (default: dt_over_tc × t_c).
    pub dt: Option<f64>,
    /// dt / t_c when dt is not set (default 1/50, the paper's choice).
    #[serde(default = "fiftieth")]
    pub dt_over_tc: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FillSection {
    /// Friction while settling (default 0: frictionless fill, friction switched on before
    /// the orifice opens).
    #[serde(default)]
    pub friction: f64,
    #[serde(default)]
    pub wall_friction: f64,
    #[serde(default = "fill_min_time")]
    pub min_time: f64,
    #[serde(default = "fill_max_time")]
    pub max_time: f64,
    #[serde(default = "fill_ke_tol")]
    pub kinetic_energy_tol: f64,
    #[serde(default = "fill_relax_time")]
    pub relax_time: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DischargeSection {
    #[serde(default = "discharge_max_time")]
    pub max_time: f64,
    #[serde(default = "one")]
    pub stop_fraction: f64,
    #[serde(default = "stall_time")]
    pub stall_time: f64,
    /// Rate window [lo, hi] as fractions of the initial mass.
    #[serde(default = "super::default_rate_window")]
    pub rate_window: [f64; 2],
    #[serde(default = "super::default_rate_blocks")]
    pub rate_blocks: usize,
    /// Interval of analysis frames, sqrt(d/g).
    #[serde(default = "half")]
    pub sample_interval: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiloSection {
    /// Box width [x, y], d.
    pub width: [f64; 2],
    /// Box height, d.
    pub height: f64,
    #[serde(default = "circle")]
    pub orifice_shape: OrificeShape,
    /// Orifice diameter (circle) or side (square), d.
    pub orifice_size: f64,
    pub particles: usize,
    #[serde(default = "one_u64")]
    pub seed: u64,
    /// Particles are removed when their centre is this far below the plate, d.
    #[serde(default = "one")]
    pub removal_depth: f64,
    /// Verlet skin of the neighbour list, d (default 0.3 d): a numerical setting, the
    /// physics is the same for any value.
    #[serde(default = "skin")]
    pub skin: f64,
    /// Skin of the contact list, d (default 0.05 d): each step's force evaluation visits
    /// only the Verlet list's pairs closer than a_i + a_j + contact_skin, selected again
    /// from the list when a particle has moved half of it. Speed only: the results are
    /// bitwise the same for any value; at or above `skin` every pair is visited.
    #[serde(default = "contact_skin")]
    pub contact_skin: f64,
    /// Integrate rotation (default true; false: a "model only what the scene needs"
    /// experiment, spheres that translate only).
    #[serde(default = "yes")]
    pub rotation: bool,
    pub fill: Option<FillSection>,
    pub discharge: Option<DischargeSection>,
    /// A settled packing to discharge instead of filling one (path relative to the case
    /// file): a CSV with the `particles.file` columns (`x,y,z,vx,vy,vz,wx,wy,wz,diameter,
    /// density`) or a packing-cache CSV, or a LAMMPS/LIGGGHTS `dump custom` (its last
    /// frame; columns `id x y z vx vy vz omegax omegay omegaz radius mass`). Its SHA-256
    /// is part of the case hash and of the summary's `fill`.
    pub packing: Option<String>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneSection {
    pub point: [f64; 3],
    /// Normal pointing into the domain (normalised on load).
    pub normal: [f64; 3],
    /// Friction (default: wall.friction).
    pub friction: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplicitSection {
    /// CSV with columns x,y,z,vx,vy,vz,wx,wy,wz,diameter,density (relative to the case).
    pub file: String,
    /// Simulated duration, sqrt(d/g).
    pub duration: f64,
    /// Gravity vector, g (default [0, 0, -1]).
    #[serde(default = "down")]
    pub gravity: [f64; 3],
    /// Interval of trajectory output, sqrt(d/g).
    pub trajectory_interval: Option<f64>,
    /// Box covered by the neighbour grid.
    pub domain_lo: [f64; 3],
    pub domain_hi: [f64; 3],
    #[serde(default)]
    pub periodic: [bool; 3],
    /// Integrate rotation (default true).
    #[serde(default = "yes")]
    pub rotation: bool,
    #[serde(default)]
    pub planes: Vec<PlaneSection>,
}

/// The physical particle that SI figures are given for (the paper: 1 mm, 2.9 g/cm³).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicalSection {
    #[serde(default = "one")]
    pub diameter_mm: f64,
    #[serde(default = "glass_density")]
    pub density_g_cm3: f64,
    #[serde(default = "gravity_si")]
    pub g_m_s2: f64,
}

impl Default for PhysicalSection {
    fn default() -> Self {
        PhysicalSection {
            diameter_mm: 1.0,
            density_g_cm3: glass_density(),
            g_m_s2: gravity_si(),
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    /// Bin size of the midplane field, d (the paper's 2 d).
    #[serde(default = "two")]
    pub bin: f64,
    /// Height of the outlet velocity profile above the plate, d (Figure 7b: 2 d).
    #[serde(default = "two")]
    pub profile_height: f64,
    /// Bin width along x of the outlet profile, d.
    #[serde(default = "one")]
    pub profile_bin: f64,
    /// Snapshot times as fractions of the discharge time T_d (Figure 3).
    #[serde(default = "snapshot_fractions")]
    pub snapshots: Vec<f64>,
    /// Analysis frames between frames whose contacts feed the midplane stress field (every
    /// particle backend samples the stress at the same frames: the LIGGGHTS contact dump is
    /// written at this interval).
    #[serde(default = "stress_every")]
    pub stress_every: u64,
    /// Write every contact (ids, contact point, force, overlap) as `contacts.csv` at each
    /// trajectory row of an explicit scene (needs `particles.trajectory_interval`).
    #[serde(default)]
    pub contacts: bool,
}

fn stress_every() -> u64 {
    4
}

impl Default for OutputSection {
    fn default() -> Self {
        OutputSection {
            bin: 2.0,
            profile_height: 2.0,
            profile_bin: 1.0,
            snapshots: snapshot_fractions(),
            contacts: false,
            stress_every: stress_every(),
        }
    }
}

/// The raw case file (after `base` merging).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseFile {
    /// Inherit another case file (path relative to this one, or a built-in name).
    pub base: Option<String>,
    pub name: Option<String>,
    #[serde(default)]
    pub description: String,
    pub scene: Scene,
    pub particle: Option<ParticleSection>,
    pub contact: ContactSection,
    pub wall: WallSection,
    #[serde(default)]
    pub time: TimeSection,
    pub silo: Option<SiloSection>,
    pub particles: Option<ExplicitSection>,
    pub shear: Option<super::shear::ShearSection>,
    #[serde(default)]
    pub beverloo: BeverlooSection,
    #[serde(default)]
    pub physical: PhysicalSection,
    #[serde(default)]
    pub output: OutputSection,
    /// CI gate against a stored reference result.
    pub gate: Option<GateSection>,
    /// The expected outcome of a hard case (`expect::ExpectSection`).
    pub expect: Option<crate::case::expect::ExpectSection>,
}

fn one() -> f64 {
    1.0
}
fn one_u64() -> u64 {
    1
}
fn two() -> f64 {
    2.0
}
fn half() -> f64 {
    0.5
}
fn skin() -> f64 {
    0.3
}
fn contact_skin() -> f64 {
    0.05
}
fn yes() -> bool {
    true
}
fn down() -> [f64; 3] {
    [0.0, 0.0, -1.0]
}
fn unit_mass_density() -> f64 {
    6.0 / std::f64::consts::PI
}
fn two_sevenths() -> f64 {
    2.0 / 7.0
}
fn fiftieth() -> f64 {
    0.02
}
fn fill_min_time() -> f64 {
    5.0
}
fn fill_max_time() -> f64 {
    80.0
}
fn fill_ke_tol() -> f64 {
    1e-5
}
fn fill_relax_time() -> f64 {
    2.0
}
fn discharge_max_time() -> f64 {
    2000.0
}
fn stall_time() -> f64 {
    20.0
}
fn circle() -> OrificeShape {
    OrificeShape::Circle
}
fn glass_density() -> f64 {
    2.9
}
fn gravity_si() -> f64 {
    9.81
}
fn snapshot_fractions() -> Vec<f64> {
    vec![1.0 / 40.0, 0.5, 0.75]
}

/// A resolved contact law, ready to instantiate a solver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ContactLaw {
    Linear(LinearSpringDashpot),
    Hertz(HertzianSpringDashpot),
    HertzMindlin(HertzMindlin),
}

/// Pair and wall contact laws with the collision time that sets dt.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResolvedContact {
    pub pair: ContactLaw,
    pub wall: ContactLaw,
    /// Binary collision time of two reference particles, sqrt(d/g).
    pub collision_time: f64,
}

/// A validated case.
#[derive(Clone, Debug)]
pub struct Case {
    pub name: String,
    /// Where it came from (a path, or `builtin:<name>`).
    pub source: String,
    /// SHA-256 of the merged case text (every key that defines the physics).
    pub hash: String,
    pub file: CaseFile,
    pub contact: ResolvedContact,
    pub dt: f64,
    pub warnings: Vec<String>,
    /// Directory that relative paths in the case refer to.
    pub dir: PathBuf,
    /// `units = "si"`: the SI values of the reduced units the case was converted into
    /// (its particle file is read with them too).
    pub si: Option<super::si::SiScale>,
}

impl Case {
    /// The resolved shear run of a `scene = "shear"` case (validated at load).
    pub fn shear_spec(&self) -> Option<super::shear::ShearSpec> {
        super::shear::shear_spec(&self.file, &self.source, &self.contact).ok()
    }

    /// The same case with another fill seed (`silo.seed`), named `<case>-seed<s>`, with a
    /// hash of its own.
    pub fn with_seed(&self, seed: u64) -> Case {
        let mut c = self.clone();
        if let Some(silo) = c.file.silo.as_mut() {
            silo.seed = seed;
        }
        c.name = format!("{}-seed{seed}", self.name);
        c.hash = super::sha256_hex(format!("{} seed {seed}", self.hash).as_bytes());
        c
    }
}
/// Loads and validates a DEM case by path, `./cases` name or built-in name.
pub fn load_case(name: &str) -> Result<Case, CaseError> {
    let merged = load_merged(name)?;
    if matches!(
        merged.table.get("scene").and_then(|v| v.as_str()),
        Some("tfm-silo" | "tfm-box")
    ) {
        return Err(invalid(
            &merged.label,
            "scene",
            "this is a two-fluid case; this command needs a DEM case",
            "use `silo-verify run` (which dispatches on the scene) or name a DEM case",
        ));
    }
    let mut table = merged.table;
    let si = super::si::convert(&merged.label, &mut table)?;
    let file: CaseFile = toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| super::schema_error(&merged.label, e))?;
    let src = Source {
        label: merged.label,
        dir: merged.dir,
        text: String::new(),
        stem: merged.stem,
    };
    validate(file, &src, merged.hash, si)
}
impl CaseFile {
    pub fn particle(&self) -> ParticleSection {
        self.particle.clone().unwrap_or(ParticleSection {
            diameter: 1.0,
            diameter_spread: 0.0,
            density: unit_mass_density(),
        })
    }
}

fn resolve_contact(f: &CaseFile, file: &str, v_char: f64) -> Result<ResolvedContact, CaseError> {
    let c = &f.contact;
    let p = f.particle();
    let m_ref = p.density * std::f64::consts::PI / 6.0 * p.diameter.powi(3);
    let meff_pair = 0.5 * m_ref;
    in_range(
        file,
        "contact.restitution",
        c.restitution,
        1e-6,
        1.0,
        "normal restitution of a pair",
    )?;
    in_range(
        file,
        "contact.friction",
        c.friction,
        0.0,
        10.0,
        "Coulomb friction coefficient",
    )?;
    in_range(
        file,
        "contact.gamma_t_over_gamma_n",
        c.gamma_t_over_gamma_n,
        0.0,
        10.0,
        "tangential/normal damping",
    )?;
    let e_w = f.wall.restitution.unwrap_or(c.restitution);
    in_range(
        file,
        "wall.restitution",
        e_w,
        1e-6,
        1.0,
        "normal restitution of a wall impact",
    )?;
    in_range(
        file,
        "wall.friction",
        f.wall.friction,
        0.0,
        10.0,
        "wall friction coefficient",
    )?;
    let kn_of = || -> Result<f64, CaseError> {
        let kn = c.kn.ok_or_else(|| {
            invalid(
                file,
                "contact.kn",
                "missing (normal stiffness, m g/d)",
                "add `kn = 2.0e5` under [contact]",
            )
        })?;
        positive(file, "contact.kn", kn, "normal stiffness, m g/d")?;
        Ok(kn)
    };
    positive(
        file,
        "contact.characteristic_velocity",
        v_char,
        "impact speed that sets the Hertzian collision time, sqrt(g d)",
    )?;
    let hertz_time = |k_hertz: f64| {
        // Elastic Hertz impact at speed v, F = K δ^{3/2}: δ_max = (5 m_eff v² / (4 K))^{2/5}
        // and t_c = 2.9432 δ_max / v (Johnson, Contact Mechanics, §11.4).
        let v = v_char;
        let delta_max = (1.25 * meff_pair * v * v / k_hertz).powf(0.4);
        2.9432 * delta_max / v
    };
    match c.model {
        ContactKind::Linear | ContactKind::Hertz
            if f.wall.youngs_modulus.is_some() || f.wall.poisson_ratio.is_some() =>
        {
            Err(invalid(
                file,
                "wall.youngs_modulus",
                "a wall material is used by `hertz-mindlin` only (this case's walls have the pair's spring)",
                "remove wall.youngs_modulus and wall.poisson_ratio, or set contact.model = \"hertz-mindlin\"",
            ))
        }
        ContactKind::Linear | ContactKind::Hertz => {
            let kn = kn_of()?;
            in_range(
                file,
                "contact.kt_over_kn",
                c.kt_over_kn,
                0.0,
                10.0,
                "tangential/normal stiffness",
            )?;
            let kt = c.kt_over_kn * kn;
            let gn = gamma_n_for_restitution(kn, meff_pair, c.restitution);
            let gn_w = gamma_n_for_restitution(kn, m_ref, e_w);
            let lin = |gamma_n: f64| LinearSpringDashpot {
                kn,
                kt,
                gamma_n,
                gamma_t: c.gamma_t_over_gamma_n * gamma_n,
            };
            if c.model == ContactKind::Linear {
                Ok(ResolvedContact {
                    pair: ContactLaw::Linear(lin(gn)),
                    wall: ContactLaw::Linear(lin(gn_w)),
                    collision_time: linear_contact_time(kn, meff_pair, gn),
                })
            } else {
                let h = |l: LinearSpringDashpot| HertzianSpringDashpot {
                    kn: l.kn,
                    kt: l.kt,
                    gamma_n: l.gamma_n,
                    gamma_t: l.gamma_t,
                };
                Ok(ResolvedContact {
                    pair: ContactLaw::Hertz(h(lin(gn))),
                    wall: ContactLaw::Hertz(h(lin(gn_w))),
                    collision_time: hertz_time(kn / p.diameter.sqrt()),
                })
            }
        }
        ContactKind::HertzMindlin => {
            let y = c.youngs_modulus.ok_or_else(|| {
                invalid(
                    file,
                    "contact.youngs_modulus",
                    "missing (hertz-mindlin needs Young's modulus, m g/d²)",
                    "add `youngs_modulus = 1.0e6` under [contact]",
                )
            })?;
            positive(file, "contact.youngs_modulus", y, "Young's modulus, m g/d²")?;
            let nu = c.poisson_ratio.ok_or_else(|| {
                invalid(
                    file,
                    "contact.poisson_ratio",
                    "missing (hertz-mindlin needs a Poisson ratio)",
                    "add `poisson_ratio = 0.3` under [contact]",
                )
            })?;
            in_range(
                file,
                "contact.poisson_ratio",
                nu,
                -0.99,
                0.5,
                "Poisson ratio",
            )?;
            let (y_w, nu_w) = wall_material(f, file, y, nu)?;
            let pair = HertzMindlin::from_material(y, nu, c.restitution);
            let wall = HertzMindlin::between(y, nu, y_w, nu_w, e_w);
            let reff = 0.25 * p.diameter;
            Ok(ResolvedContact {
                pair: ContactLaw::HertzMindlin(pair),
                wall: ContactLaw::HertzMindlin(wall),
                collision_time: hertz_time(4.0 / 3.0 * pair.y_star * reff.sqrt()),
            })
        }
    }
}

/// The impact speed of the Hertzian collision time, sqrt(g d): `contact.characteristic_
/// velocity`, or for an explicit scene the fastest approach its particle file holds (noted
/// in the warnings), or 1.
fn characteristic_velocity(
    file: &CaseFile,
    src: &Source,
    si: Option<super::si::SiScale>,
    warnings: &mut Vec<String>,
) -> f64 {
    if let Some(v) = file.contact.characteristic_velocity {
        return v;
    }
    let Some(e) = file
        .particles
        .as_ref()
        .filter(|_| file.scene == Scene::Particles)
    else {
        return 1.0;
    };
    let path = src.dir.join(&e.file);
    // only a regular file of bounded size is read (not /dev/zero): its error comes later
    if check_input_file(&src.label, "particles.file", &path).is_err() {
        return 1.0;
    }
    let Ok(p) = super::particles_file::read_particles_csv_in(&path, si) else {
        return 1.0; // the file's own error comes from validate_particles_scene
    };
    let vmax = p.vel.iter().map(|v| v.norm()).fold(0.0, f64::max);
    let approach = if p.len() > 1 { 2.0 * vmax } else { vmax };
    let v = approach.max(1.0);
    if !matches!(file.contact.model, ContactKind::Linear) {
        warnings.push(format!(
            "contact.characteristic_velocity not set: {v:.4} sqrt(g d) from particles.file (fastest approach {approach:.4}, at least 1) sets the Hertzian collision time"
        ));
    }
    v
}

/// The walls' Young's modulus and Poisson ratio (`wall.*`, default the particle's).
fn wall_material(f: &CaseFile, file: &str, y: f64, nu: f64) -> Result<(f64, f64), CaseError> {
    let y_w = f.wall.youngs_modulus.unwrap_or(y);
    positive(
        file,
        "wall.youngs_modulus",
        y_w,
        "Young's modulus of the walls, m g/d²",
    )?;
    let nu_w = f.wall.poisson_ratio.unwrap_or(nu);
    in_range(
        file,
        "wall.poisson_ratio",
        nu_w,
        -0.99,
        0.5,
        "Poisson ratio of the walls",
    )?;
    Ok((y_w, nu_w))
}

fn validate(
    file: CaseFile,
    src: &Source,
    hash: String,
    si: Option<super::si::SiScale>,
) -> Result<Case, CaseError> {
    let f = &src.label;
    let p = file.particle();
    positive(f, "particle.diameter", p.diameter, "mean diameter, d")?;
    positive(f, "particle.density", p.density, "density, m/d³")?;
    in_range(
        f,
        "particle.diameter_spread",
        p.diameter_spread,
        0.0,
        0.5,
        "relative half-width of the size distribution",
    )?;
    let name = result_name(f, file.name.as_deref(), &src.stem)?;
    let mut warnings = Vec::new();
    let v_char = characteristic_velocity(&file, src, si, &mut warnings);
    let contact = resolve_contact(&file, f, v_char)?;
    let dt = resolve_time_step(&file, f, contact.collision_time, &mut warnings)?;
    validate_reporting(&file, f)?;
    let mut hash = hash;
    match file.scene {
        Scene::Silo => {
            validate_silo(&file, f, &p)?;
            if let Some(pk) = file.silo.as_ref().and_then(|s| s.packing.as_ref()) {
                let path = src.dir.join(pk);
                check_input_file(f, "silo.packing", &path)?;
                hash = hash_with_input(f, &hash, "silo.packing", &path)?;
            }
        }
        Scene::Particles => {
            validate_particles_scene(&file, f, src)?;
            if let Some(e) = &file.particles {
                hash = hash_with_input(f, &hash, "particles.file", &src.dir.join(&e.file))?;
            }
        }
        Scene::Shear => {
            super::shear::shear_spec(&file, f, &contact)?;
        }
    }
    Ok(Case {
        name,
        source: src.label.clone(),
        hash,
        contact,
        dt,
        warnings,
        dir: src.dir.clone(),
        file,
        si,
    })
}

/// The time step, sqrt(d/g): `time.dt` or `time.dt_over_tc` × t_c, refused where the
/// collision time is absurd or the step unstable, warned above t_c/10.
fn resolve_time_step(
    file: &CaseFile,
    f: &str,
    tc: f64,
    warnings: &mut Vec<String>,
) -> Result<f64, CaseError> {
    // A collision longer than half the free-fall time over a diameter means spheres soft
    // enough to sink into each other under their own weight; one below 1e-7 needs more
    // than 10^8 steps per unit time.
    if !(tc.is_finite() && (1e-7..=0.5).contains(&tc)) {
        return Err(invalid(
            f,
            "contact.kn",
            format!(
                "the contact parameters give a collision time of {tc:.3e} sqrt(d/g), outside [1e-7, 0.5]"
            ),
            "give a stiffness between about 1e2 and 1e12 m g/d (the paper: 2e5), or Hertz-Mindlin moduli of the same order",
        ));
    }
    Ok(match file.time.dt {
        Some(dt) => {
            positive(f, "time.dt", dt, "time step, sqrt(d/g)")?;
            if dt >= tc / 2.0 {
                return Err(invalid(
                    f,
                    "time.dt",
                    format!(
                        "{dt:.3e} is {:.2} collision times (t_c = {tc:.3e}): the contacts are not resolved and the integration is unstable",
                        dt / tc
                    ),
                    "leave time.dt unset (dt = t_c/50) or set it below t_c/10",
                ));
            }
            if dt > tc / 10.0 {
                warnings.push(format!(
                    "{f}: time.dt = {dt:.3e} is above t_c/10 = {:.3e}; contacts are resolved by fewer than 10 steps (the paper uses t_c/50)",
                    tc / 10.0
                ));
            }
            dt
        }
        None => {
            in_range(
                f,
                "time.dt_over_tc",
                file.time.dt_over_tc,
                1e-4,
                0.5,
                "time step as a fraction of t_c",
            )?;
            if file.time.dt_over_tc > 0.1 {
                warnings.push(format!(
                    "{f}: time.dt_over_tc = {} is above 0.1; contacts are resolved by fewer than 10 steps (the paper uses 1/50)",
                    file.time.dt_over_tc
                ));
            }
            file.time.dt_over_tc * tc
        }
    })
}

/// `[beverloo]`, `[physical]`, `[output]` and `[gate]`: what the result and its report
/// need.
fn validate_reporting(file: &CaseFile, f: &str) -> Result<(), CaseError> {
    positive(
        f,
        "beverloo.c",
        file.beverloo.c,
        "Beverloo discharge coefficient",
    )?;
    in_range(
        f,
        "beverloo.k",
        file.beverloo.k,
        0.0,
        10.0,
        "Beverloo empty-annulus constant",
    )?;
    in_range(
        f,
        "beverloo.bulk_fraction",
        file.beverloo.bulk_fraction,
        0.01,
        1.0,
        "bulk density / particle density",
    )?;
    positive(
        f,
        "physical.diameter_mm",
        file.physical.diameter_mm,
        "particle diameter, mm",
    )?;
    positive(
        f,
        "physical.density_g_cm3",
        file.physical.density_g_cm3,
        "particle density, g/cm³",
    )?;
    positive(f, "physical.g_m_s2", file.physical.g_m_s2, "gravity, m/s²")?;
    positive(f, "output.bin", file.output.bin, "bin size, d")?;
    positive(
        f,
        "output.profile_height",
        file.output.profile_height,
        "height of the outlet profile above the plate, d",
    )?;
    if let Some(g) = &file.gate {
        check_gate(f, g)?;
    }
    positive(
        f,
        "output.profile_bin",
        file.output.profile_bin,
        "profile bin, d",
    )?;
    if file.output.stress_every == 0 {
        return Err(invalid(
            f,
            "output.stress_every",
            "0 analysis frames between stress frames",
            "use a positive count, e.g. 4 (the default: every 4th analysis frame)",
        ));
    }
    for (k, s) in file.output.snapshots.iter().enumerate() {
        in_range(
            f,
            &format!("output.snapshots[{k}]"),
            *s,
            0.0,
            1.0,
            "fraction of the discharge time",
        )?;
    }
    Ok(())
}

/// `scene = "particles"`: its table, a positive duration and trajectory interval, an
/// existing particle file, a non-empty box, non-zero plane normals.
fn validate_particles_scene(file: &CaseFile, f: &str, src: &Source) -> Result<(), CaseError> {
    let e = file.particles.as_ref().ok_or_else(|| {
        invalid(
            f,
            "particles",
            "scene = \"particles\" needs a [particles] table",
            "add [particles] with file, duration, domain_lo, domain_hi",
        )
    })?;
    positive(
        f,
        "particles.duration",
        e.duration,
        "simulated time, sqrt(d/g)",
    )?;
    if let Some(t) = e.trajectory_interval {
        positive(f, "particles.trajectory_interval", t, "sqrt(d/g)")?;
    }
    check_input_file(f, "particles.file", &src.dir.join(&e.file))?;
    if file.output.contacts && e.trajectory_interval.is_none() {
        return Err(invalid(
            f,
            "output.contacts",
            "the contact dump is written at the trajectory interval, and none is set",
            "add `trajectory_interval = 0.1` under [particles] (sqrt(d/g))",
        ));
    }
    for ax in 0..3 {
        if e.domain_hi[ax] <= e.domain_lo[ax] {
            return Err(invalid(
                f,
                "particles.domain_hi",
                "must exceed domain_lo on every axis",
                "make the box non-empty",
            ));
        }
    }
    for (k, pl) in e.planes.iter().enumerate() {
        let n = pl.normal;
        if (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() < 1e-12 {
            return Err(invalid(
                f,
                &format!("particles.planes[{k}].normal"),
                "is zero",
                "give a normal pointing into the domain",
            ));
        }
    }
    Ok(())
}

/// Most particles a case may ask for (memory and time beyond reason on this tool's
/// machines; the paper's silo has 12,030).
pub const MAX_PARTICLES: usize = 10_000_000;

/// Largest particle file read, bytes (10^7 particles of about 100 bytes each).
pub const MAX_PARTICLE_FILE_BYTES: u64 = 1 << 30;

/// The case hash extended by the contents of a file the run reads (`key`), so that an
/// edited input file makes the stored result stale, as an edited case does.
fn hash_with_input(
    f: &str,
    hash: &str,
    key: &str,
    path: &std::path::Path,
) -> Result<String, CaseError> {
    use sha2::Digest;
    let bytes = std::fs::read(path).map_err(|e| {
        invalid(
            f,
            key,
            format!("{}: {e}", path.display()),
            "name an existing, readable file (path relative to the case file)",
        )
    })?;
    let mut h = sha2::Sha256::new();
    h.update(hash.as_bytes());
    h.update(format!(" {key} ").as_bytes());
    h.update(sha2::Sha256::digest(&bytes));
    Ok(super::hex(&h.finalize()))
}

/// An input file the case names (`key`: `particles.file`, `silo.packing`) exists and is a
/// regular file of reasonable size (so `check` catches a missing file, a directory or
/// `/dev/zero` before a run, and nothing reads an unbounded file).
fn check_input_file(f: &str, key: &str, path: &std::path::Path) -> Result<(), CaseError> {
    match std::fs::metadata(path) {
        Ok(m) if m.is_file() && m.len() <= MAX_PARTICLE_FILE_BYTES => Ok(()),
        Ok(m) if m.is_file() => Err(invalid(
            f,
            key,
            format!(
                "{} is larger than {MAX_PARTICLE_FILE_BYTES} bytes",
                path.display()
            ),
            "give a file of at most 10^7 particles",
        )),
        Ok(_) => Err(invalid(
            f,
            key,
            format!("{} is not a regular file", path.display()),
            "name a regular file (path relative to the case file)",
        )),
        Err(e) => Err(invalid(
            f,
            key,
            format!("{}: {e}", path.display()),
            "name an existing file (path relative to the case file)",
        )),
    }
}

fn validate_silo(file: &CaseFile, f: &str, p: &ParticleSection) -> Result<(), CaseError> {
    let s = file.silo.as_ref().ok_or_else(|| {
        invalid(
            f,
            "silo",
            "scene = \"silo\" needs a [silo] table",
            "add [silo] with width, height, orifice_size, particles",
        )
    })?;
    positive(f, "silo.width[0]", s.width[0], "box width in x, d")?;
    positive(f, "silo.width[1]", s.width[1], "box width in y, d")?;
    positive(f, "silo.height", s.height, "box height, d")?;
    positive(
        f,
        "silo.orifice_size",
        s.orifice_size,
        "orifice diameter or side, d",
    )?;
    if s.orifice_size >= s.width[0].min(s.width[1]) {
        return Err(invalid(
            f,
            "silo.orifice_size",
            format!(
                "{} d does not fit in the {} x {} d bottom",
                s.orifice_size, s.width[0], s.width[1]
            ),
            "make the orifice smaller than the box width (the paper keeps W > 2.5 D)",
        ));
    }
    if s.orifice_size <= p.diameter * (1.0 + p.diameter_spread) {
        return Err(invalid(
            f,
            "silo.orifice_size",
            "is not larger than a particle",
            "use an orifice of several diameters (the paper: 6-9 d)",
        ));
    }
    if s.particles == 0 || s.particles > MAX_PARTICLES {
        return Err(invalid(
            f,
            "silo.particles",
            format!("{} is not between 1 and {MAX_PARTICLES}", s.particles),
            "give the number of particles to fill (the paper: 11,136-13,340)",
        ));
    }
    positive(
        f,
        "silo.removal_depth",
        s.removal_depth,
        "removal height below the plate, d",
    )?;
    in_range(f, "silo.skin", s.skin, 0.01, 2.0, "Verlet skin, d")?;
    in_range(
        f,
        "silo.contact_skin",
        s.contact_skin,
        0.001,
        2.0,
        "contact-list skin, d",
    )?;
    let fill = s.fill.clone().unwrap_or_else(default_fill);
    in_range(
        f,
        "silo.fill.friction",
        fill.friction,
        0.0,
        10.0,
        "friction while settling",
    )?;
    in_range(
        f,
        "silo.fill.wall_friction",
        fill.wall_friction,
        0.0,
        10.0,
        "wall friction while settling",
    )?;
    positive(
        f,
        "silo.fill.max_time",
        fill.max_time,
        "longest settling, sqrt(d/g)",
    )?;
    non_negative(
        f,
        "silo.fill.min_time",
        fill.min_time,
        "shortest settling, sqrt(d/g)",
    )?;
    if fill.min_time > fill.max_time {
        return Err(invalid(
            f,
            "silo.fill.min_time",
            format!(
                "{} is above silo.fill.max_time = {}",
                fill.min_time, fill.max_time
            ),
            "make min_time at most max_time",
        ));
    }
    positive(
        f,
        "silo.fill.kinetic_energy_tol",
        fill.kinetic_energy_tol,
        "settled kinetic energy per particle, m g d",
    )?;
    in_range(
        f,
        "silo.fill.relax_time",
        fill.relax_time,
        0.0,
        1e6,
        "relaxation, sqrt(d/g)",
    )?;
    let d = s.discharge.clone().unwrap_or_else(default_discharge);
    positive(
        f,
        "silo.discharge.max_time",
        d.max_time,
        "longest discharge, sqrt(d/g)",
    )?;
    in_range(
        f,
        "silo.discharge.stop_fraction",
        d.stop_fraction,
        0.05,
        1.0,
        "fraction discharged at which to stop",
    )?;
    positive(
        f,
        "silo.discharge.stall_time",
        d.stall_time,
        "time without outflow that ends the run",
    )?;
    positive(
        f,
        "silo.discharge.sample_interval",
        d.sample_interval,
        "analysis frame interval",
    )?;
    let [lo, hi] = d.rate_window;
    if !(0.0 <= lo && lo < hi && hi <= 1.0) {
        return Err(invalid(
            f,
            "silo.discharge.rate_window",
            format!("[{lo}, {hi}] is not an increasing pair in [0, 1]"),
            "use e.g. [0.1, 0.6]",
        ));
    }
    if d.rate_blocks < 3 {
        return Err(invalid(
            f,
            "silo.discharge.rate_blocks",
            "fewer than 3 blocks give no usable standard error",
            "use 8",
        ));
    }
    Ok(())
}

pub fn default_fill() -> FillSection {
    FillSection {
        friction: 0.0,
        wall_friction: 0.0,
        min_time: fill_min_time(),
        max_time: fill_max_time(),
        kinetic_energy_tol: fill_ke_tol(),
        relax_time: fill_relax_time(),
    }
}

pub fn default_discharge() -> DischargeSection {
    DischargeSection {
        max_time: discharge_max_time(),
        stop_fraction: 1.0,
        stall_time: stall_time(),
        rate_window: super::default_rate_window(),
        rate_blocks: super::default_rate_blocks(),
        sample_interval: half(),
    }
}
impl ContactLaw {
    pub fn name(&self) -> &'static str {
        match self {
            ContactLaw::Linear(_) => "linear",
            ContactLaw::Hertz(_) => "hertz",
            ContactLaw::HertzMindlin(_) => "hertz-mindlin",
        }
    }
}

/// Calls `f` with the pair and wall models of one concrete type, so solver loops are
/// monomorphised per contact law (a case pays nothing for laws it does not use).
#[macro_export]
macro_rules! with_contact_models {
    ($contact:expr, |$pair:ident, $wall:ident| $body:expr) => {
        match ($contact.pair, $contact.wall) {
            ($crate::case::ContactLaw::Linear($pair), $crate::case::ContactLaw::Linear($wall)) => {
                $body
            }
            ($crate::case::ContactLaw::Hertz($pair), $crate::case::ContactLaw::Hertz($wall)) => {
                $body
            }
            (
                $crate::case::ContactLaw::HertzMindlin($pair),
                $crate::case::ContactLaw::HertzMindlin($wall),
            ) => $body,
            _ => unreachable!("pair and wall laws are resolved together"),
        }
    };
}

/// Specs of a silo case.
pub fn silo_specs(case: &Case) -> (SiloSpec, FillSpec, DischargeSpec, RateWindow) {
    let s = case.file.silo.as_ref().expect("validated");
    let p = case.file.particle();
    let f = s.fill.clone().unwrap_or_else(default_fill);
    let d = s.discharge.clone().unwrap_or_else(default_discharge);
    let spec = SiloSpec {
        width: s.width,
        height: s.height,
        orifice_shape: s.orifice_shape,
        orifice_size: s.orifice_size,
        particles: s.particles,
        diameter: p.diameter,
        diameter_spread: p.diameter_spread,
        density: p.density,
        seed: s.seed,
        removal_depth: s.removal_depth,
        skin: s.skin * p.diameter,
        contact_skin: s.contact_skin * p.diameter,
        rotation: s.rotation,
    };
    let fill = FillSpec {
        friction: f.friction,
        wall_friction: f.wall_friction,
        min_time: f.min_time,
        max_time: f.max_time,
        ke_tol: f.kinetic_energy_tol,
        relax_time: f.relax_time,
    };
    let dis = DischargeSpec {
        max_time: d.max_time,
        stop_fraction: d.stop_fraction,
        stall_time: d.stall_time,
        sample_interval: d.sample_interval,
        stress_every: case.file.output.stress_every,
        snapshot_interval: 1.0, // set from the Beverloo estimate in run_silo
    };
    let rule = RateWindow {
        lo: d.rate_window[0],
        hi: d.rate_window[1],
        blocks: d.rate_blocks,
    };
    (spec, fill, dis, rule)
}

/// Contact models, frictions and time step of a case, for the silo scene.
pub fn materials<M: ContactModel>(case: &Case, pair: M, wall: M) -> Materials<M> {
    Materials {
        pair,
        wall,
        friction: case.file.contact.friction,
        wall_friction: case.file.wall.friction,
        dt: case.dt,
        tangential_cap: case.file.contact.tangential_cap,
    }
}

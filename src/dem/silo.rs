//! The paper's flat-bottomed silo (section 2.1): a W_x × W_y box with flat side walls, a
//! flat bottom plate at z = 0 with a centred orifice, and an open top.
//!
//! Fill: particles on a jittered cubic lattice are released under gravity onto the closed
//! plate and settle with friction `fill.friction` (the usual remedy for a dense packing is
//! to settle frictionless and switch friction on afterwards); then the case's friction is
//! switched on and the bed relaxes for `fill.relax_time` with the orifice still closed.
//! Discharge: the orifice opens at t = 0 and particles whose centre falls
//! `removal_depth` below the plate are removed and counted.

use super::V3;
use super::contact::ContactModel;
use super::system::{Domain, Particles, RemovalEvent, System, SystemConfig, SystemError};
use super::walls::{Orifice, OrificeShape, Wall, WallShape};
use crate::analysis::ParticleFrame;
use rand::{Rng, SeedableRng};

/// Geometry and particles of a silo.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SiloSpec {
    /// Box width in x and y, d.
    pub width: [f64; 2],
    /// Nominal box height, d (the cell grid covers the fill lattice above it too).
    pub height: f64,
    pub orifice_shape: OrificeShape,
    /// Orifice diameter (circle) or side (square), d.
    pub orifice_size: f64,
    pub particles: usize,
    /// Mean diameter, d.
    pub diameter: f64,
    /// Relative half-width of a uniform diameter distribution (0: monodisperse).
    pub diameter_spread: f64,
    /// Particle density, m / d³.
    pub density: f64,
    pub seed: u64,
    /// Removal height below the plate, d.
    pub removal_depth: f64,
    /// Verlet skin, d.
    pub skin: f64,
    /// Skin of the contact list selected from the Verlet list, d
    /// (`SystemConfig::contact_skin`; at or above `skin`: off).
    pub contact_skin: f64,
    /// Integrate rotation (off: spheres translate only).
    pub rotation: bool,
}

/// Fill and settle parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct FillSpec {
    /// Interparticle friction while settling.
    pub friction: f64,
    /// Wall friction while settling.
    pub wall_friction: f64,
    /// Settling is done once t ≥ min_time and translational kinetic energy per particle < ke_tol.
    pub min_time: f64,
    pub max_time: f64,
    /// Translational kinetic energy per particle below which the bed counts as settled, m g d.
    pub ke_tol: f64,
    /// Relaxation with the final friction, orifice closed, sqrt(d/g).
    pub relax_time: f64,
}

/// Discharge parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct DischargeSpec {
    /// Longest discharge, sqrt(d/g).
    pub max_time: f64,
    /// Stop once this fraction of the initial mass has left.
    pub stop_fraction: f64,
    /// Stop when nothing has left for this long (flow arrested), sqrt(d/g).
    pub stall_time: f64,
    /// Interval of analysis frames, sqrt(d/g).
    pub sample_interval: f64,
    /// Analysis frames between frames that carry their contacts (the stress field).
    pub stress_every: u64,
    /// Interval of snapshot frames, sqrt(d/g).
    pub snapshot_interval: f64,
}

/// Contact models and frictions used by a silo run.
#[derive(Clone, Copy, Debug)]
pub struct Materials<M: ContactModel> {
    pub pair: M,
    pub wall: M,
    pub friction: f64,
    pub wall_friction: f64,
    pub dt: f64,
    /// What the Coulomb limit caps in every contact.
    pub tangential_cap: super::TangentialCap,
}

/// Progress of a long phase, reported every few hundred steps.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub phase: &'static str,
    pub time: f64,
    pub end_time: f64,
    pub particles: usize,
    pub steps: u64,
    /// Fraction of the phase done, 0 to 1: of its time, or of the discharge's stopping
    /// criterion when that comes first (`stop_fraction` of the mass out).
    pub done: f64,
}

impl Progress {
    /// The progress of a phase that runs from 0 to `end_time`.
    pub fn of_time(
        phase: &'static str,
        time: f64,
        end_time: f64,
        particles: usize,
        steps: u64,
    ) -> Self {
        Progress {
            phase,
            time,
            end_time,
            particles,
            steps,
            done: if end_time > 0.0 {
                (time / end_time).clamp(0.0, 1.0)
            } else {
                0.0
            },
        }
    }
}

/// Outcome of the fill.
#[derive(Clone, Debug)]
pub struct FillResult {
    pub particles: Particles,
    /// Whether the kinetic-energy criterion was met before max_time.
    pub settled: bool,
    pub settle_time: f64,
    pub kinetic_energy_per_particle: f64,
    pub steps: u64,
}

/// Why a discharge stopped.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    StopFraction,
    Stalled,
    MaxTime,
    Empty,
}

/// Outcome of a discharge.
#[derive(Clone, Debug)]
pub struct DischargeResult {
    pub initial_mass: f64,
    pub initial_particles: usize,
    /// Removal events with times since the opening.
    pub events: Vec<RemovalEvent>,
    pub end_time: f64,
    pub end_reason: EndReason,
    pub steps: u64,
    /// Σ over steps of the particles in the system (for particle-steps per second).
    pub particle_steps: u64,
    pub rebuilds: u64,
    /// Contact-list selections between rebuilds (`SystemConfig::contact_skin`).
    pub selections: u64,
    /// Pairs in the Verlet list and in the contact list at the end.
    pub verlet_pairs: usize,
    pub contact_pairs: usize,
    /// The pair kernel that evaluated the forces (`dem::pair_kernel`).
    pub pair_kernel: super::PairKernel,
}

/// Domain of the neighbour grid for a silo (covers the fill lattice and the removal zone).
pub fn silo_domain(spec: &SiloSpec, top: f64) -> Domain {
    Domain {
        lo: V3::new(0.0, 0.0, -spec.removal_depth - 2.0 * spec.diameter),
        hi: V3::new(spec.width[0], spec.width[1], top.max(spec.height)),
        periodic: [false; 3],
        lees_edwards: None,
    }
}

/// Side walls and bottom plate; the plate's orifice is open or closed.
pub fn silo_walls(spec: &SiloSpec, open: bool, wall_friction: f64) -> Vec<Wall> {
    let [wx, wy] = spec.width;
    let plane = |point: V3, normal: V3| Wall {
        shape: WallShape::Plane { point, normal },
        friction: wall_friction,
        model: 0,
    };
    vec![
        plane(V3::zeros(), V3::x()),
        plane(V3::new(wx, 0.0, 0.0), -V3::x()),
        plane(V3::zeros(), V3::y()),
        plane(V3::new(0.0, wy, 0.0), -V3::y()),
        Wall {
            shape: plate_shape(spec, open),
            friction: wall_friction,
            model: 0,
        },
    ]
}

/// Index of the bottom plate in `silo_walls`.
pub const PLATE: usize = 4;

fn plate_shape(spec: &SiloSpec, open: bool) -> WallShape {
    WallShape::Plate {
        z: 0.0,
        orifice: open.then(|| spec.orifice()),
    }
}

impl SiloSpec {
    pub fn orifice(&self) -> Orifice {
        Orifice {
            shape: self.orifice_shape,
            size: self.orifice_size,
            cx: 0.5 * self.width[0],
            cy: 0.5 * self.width[1],
        }
    }

    /// Mass of the reference particle (diameter `diameter`), m.
    pub fn reference_mass(&self) -> f64 {
        self.density * std::f64::consts::PI / 6.0 * self.diameter.powi(3)
    }

    /// Particles on a jittered cubic lattice with spacing 1.1 d_max, from the plate up.
    pub fn lattice(&self) -> Particles {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(self.seed);
        let d_max = self.diameter * (1.0 + self.diameter_spread);
        let s = 1.1 * d_max;
        let jitter = 0.04 * d_max;
        let margin = 0.5 * d_max + jitter + 1e-3;
        let nx = (((self.width[0] - 2.0 * margin) / s).floor() as usize + 1).max(1);
        let ny = (((self.width[1] - 2.0 * margin) / s).floor() as usize + 1).max(1);
        let mut p = Particles::default();
        let mut id = 0u32;
        'fill: for layer in 0.. {
            for iy in 0..ny {
                for ix in 0..nx {
                    if id as usize >= self.particles {
                        break 'fill;
                    }
                    let d =
                        self.diameter * (1.0 + self.diameter_spread * rng.gen_range(-1.0..=1.0));
                    let mut x = V3::new(
                        margin + ix as f64 * s,
                        margin + iy as f64 * s,
                        margin + layer as f64 * s,
                    );
                    for ax in 0..3 {
                        x[ax] += rng.gen_range(-jitter..=jitter);
                    }
                    let mass = self.density * std::f64::consts::PI / 6.0 * d.powi(3);
                    p.push(id, x, V3::zeros(), V3::zeros(), 0.5 * d, mass);
                    id += 1;
                }
            }
        }
        p
    }
}

fn system_config<M: ContactModel>(
    spec: &SiloSpec,
    mat: &Materials<M>,
    top: f64,
    removal: bool,
) -> SystemConfig {
    let dt = mat.dt;
    SystemConfig {
        dt,
        gravity: V3::new(0.0, 0.0, -1.0),
        skin: spec.skin,
        contact_skin: spec.contact_skin,
        rotation: spec.rotation,
        removal_z: removal.then_some(-spec.removal_depth),
        domain: silo_domain(spec, top),
        tangential_cap: mat.tangential_cap,
    }
}

fn top_of(p: &Particles) -> f64 {
    p.pos.iter().map(|x| x.z).fold(0.0, f64::max) + 1.0
}

/// Fills and settles the silo with the orifice closed (see module docs).
pub fn fill<M: ContactModel>(
    spec: &SiloSpec,
    fill: &FillSpec,
    mat: &Materials<M>,
    progress: &mut dyn FnMut(Progress),
) -> Result<FillResult, SystemError> {
    let particles = spec.lattice();
    let top = top_of(&particles);
    let walls = silo_walls(spec, false, fill.wall_friction);
    let mut sys = System::new(
        particles,
        mat.pair,
        fill.friction,
        walls,
        vec![mat.wall],
        system_config(spec, mat, top, false),
    )?;
    let n = sys.len() as f64;
    let report_every = 500;
    let mut ke = f64::INFINITY;
    let mut settled = false;
    while sys.time < fill.max_time {
        sys.advance(steps_before(&sys, &[report_every], |t| t >= fill.max_time));
        if sys.steps % report_every == 0 {
            sys.check_finite()?;
            ke = sys.translational_kinetic_energy() / n;
            progress(Progress::of_time(
                "fill",
                sys.time,
                fill.max_time,
                sys.len(),
                sys.steps,
            ));
            if sys.time >= fill.min_time && ke < fill.ke_tol {
                settled = true;
                break;
            }
        }
    }
    let settle_time = sys.time;
    // Switch the case's friction on and relax with the orifice closed.
    sys.set_friction(mat.friction);
    sys.set_wall_friction(mat.wall_friction);
    let t_relax_end = sys.time + fill.relax_time;
    while sys.time < t_relax_end {
        sys.advance(steps_before(&sys, &[report_every], |t| t >= t_relax_end));
        if sys.steps % report_every == 0 {
            sys.check_finite()?;
            progress(Progress::of_time(
                "relax",
                sys.time - settle_time,
                fill.relax_time,
                sys.len(),
                sys.steps,
            ));
        }
    }
    if ke.is_infinite() {
        ke = sys.translational_kinetic_energy() / n;
    }
    Ok(FillResult {
        kinetic_energy_per_particle: ke,
        settled,
        settle_time,
        steps: sys.steps,
        particles: sys.particles.clone(),
    })
}

/// Callbacks of a discharge: analysis frames, snapshot frames and progress.
pub struct DischargeHooks<'a> {
    pub on_sample: &'a mut dyn FnMut(&ParticleFrame),
    pub on_snapshot: &'a mut dyn FnMut(&ParticleFrame),
    pub on_progress: &'a mut dyn FnMut(Progress),
}

/// The system at the opening: the packing in the open silo, forces evaluated, contact
/// history zero (so a cached packing and a fresh one give the same discharge).
pub fn discharge_system<M: ContactModel>(
    spec: &SiloSpec,
    packing: &Particles,
    mat: &Materials<M>,
) -> Result<System<M>, SystemError> {
    let mut packing = packing.clone();
    for f in packing.force.iter_mut().chain(packing.torque.iter_mut()) {
        *f = V3::zeros();
    }
    let top = top_of(&packing);
    let walls = silo_walls(spec, true, mat.wall_friction);
    System::new(
        packing,
        mat.pair,
        mat.friction,
        walls,
        vec![mat.wall],
        system_config(spec, mat, top, true),
    )
}

/// Opens the orifice and discharges a settled packing (contact history starts at zero,
/// so a cached packing and a fresh one give the same discharge).
pub fn discharge<M: ContactModel>(
    spec: &SiloSpec,
    dspec: &DischargeSpec,
    packing: &Particles,
    mat: &Materials<M>,
    hooks: DischargeHooks<'_>,
) -> Result<DischargeResult, SystemError> {
    let initial_mass: f64 = packing.mass.iter().sum();
    let initial_particles = packing.len();
    let mut sys = discharge_system(spec, packing, mat)?;
    let steps_per_sample = ((dspec.sample_interval / mat.dt).round() as u64).max(1);
    let steps_per_snapshot = ((dspec.snapshot_interval / mat.dt).round() as u64).max(1);
    let mut particle_steps = 0u64;
    let mut last_removal_time = 0.0;
    let mut removed_mass = 0.0;
    let mut seen = 0;
    (hooks.on_snapshot)(&ParticleFrame::from(&sys));
    let end_reason = loop {
        // steps to the next step at which the loop below looks at the state (a sample, a
        // snapshot, the 500-step check, the stall or time limit) or a removal happens
        // (`advance` returns there): in between, the steps are fused (`System::advance`)
        let chunk = steps_before(&sys, &[steps_per_sample, steps_per_snapshot, 500], |t| {
            t - last_removal_time > dspec.stall_time || t >= dspec.max_time
        });
        let len = sys.len() as u64;
        particle_steps += len * sys.advance(chunk);
        if sys.removed.len() > seen {
            removed_mass += sys.removed[seen..].iter().map(|e| e.mass).sum::<f64>();
            seen = sys.removed.len();
            last_removal_time = sys.time;
        }
        if sys.steps % steps_per_sample == 0 {
            let mut frame = ParticleFrame::from(&sys);
            if (sys.steps / steps_per_sample).is_multiple_of(dspec.stress_every.max(1)) {
                frame.contacts = Some(sys.contacts());
            }
            (hooks.on_sample)(&frame);
        }
        if sys.steps % steps_per_snapshot == 0 {
            (hooks.on_snapshot)(&ParticleFrame::from(&sys));
        }
        if sys.steps % 500 == 0 {
            sys.check_finite()?;
            let by_mass =
                removed_mass / (dspec.stop_fraction * initial_mass).max(f64::MIN_POSITIVE);
            let mut p =
                Progress::of_time("discharge", sys.time, dspec.max_time, sys.len(), sys.steps);
            p.done = p.done.max(by_mass.min(1.0));
            (hooks.on_progress)(p);
        }
        if sys.is_empty() {
            break EndReason::Empty;
        }
        if removed_mass >= dspec.stop_fraction * initial_mass {
            break EndReason::StopFraction;
        }
        if sys.time - last_removal_time > dspec.stall_time {
            break EndReason::Stalled;
        }
        if sys.time >= dspec.max_time {
            break EndReason::MaxTime;
        }
    };
    Ok(DischargeResult {
        initial_mass,
        initial_particles,
        events: sys.removed.clone(),
        end_time: sys.time,
        end_reason,
        steps: sys.steps,
        particle_steps,
        rebuilds: sys.rebuilds,
        selections: sys.selections,
        verlet_pairs: sys.pair_count(),
        contact_pairs: sys.contact_list_len(),
        pair_kernel: sys.pair_kernel(),
    })
}

/// Steps from `sys`'s state to the next multiple of any of `every` steps or to the first
/// step whose time satisfies `stop` (the time as `System::step` accumulates it), whichever
/// comes first: the steps a loop that looks at the state only then may fuse
/// (`System::advance`).
fn steps_before<M: ContactModel>(
    sys: &System<M>,
    every: &[u64],
    stop: impl Fn(f64) -> bool,
) -> u64 {
    let chunk = every.iter().map(|&e| e - sys.steps % e).min().unwrap_or(1);
    let mut t = sys.time;
    for j in 1..=chunk {
        t += sys.config.dt;
        if stop(t) {
            return j;
        }
    }
    chunk
}

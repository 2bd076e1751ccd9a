//! Homogeneous simple shear (paper section 2.4; the regime map of ref 26 and Figure 9):
//! monodisperse spheres in a periodic cube with Lees-Edwards boundaries, streaming velocity
//! u = γ̇ y x̂.
//!
//! Equations of motion: SLLOD (Evans & Morriss 1990, paper ref 33) for the peculiar
//! velocity c = v − γ̇ y x̂ reads dc/dt = F/m − γ̇ c_y x̂; for a constant γ̇ this is exactly
//! Newton's dv/dt = F/m for the laboratory velocity v, which is what the solver integrates
//! (velocity Verlet), with the Lees-Edwards images of `system::LeesEdwards` supplying the
//! shear at the boundaries. No thermostat: the shear work is dissipated by the inelastic,
//! frictional contacts, and the steady state is that balance (as in LAMMPS's
//! `fix deform ... remap v` with `fix nve/sphere`, the reference run of the same case).

use super::V3;
use super::contact::ContactModel;
use super::system::{Domain, LeesEdwards, Particles, System, SystemConfig, SystemError};
use crate::analysis::ParticleFrame;
use rand::{Rng, SeedableRng};

/// A shear run (reduced units: d, m, g).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShearSpec {
    /// FCC cells per box edge (N = 4 k³).
    pub cells: usize,
    pub particles: usize,
    pub solid_fraction: f64,
    /// Box edge, d.
    pub box_length: f64,
    /// γ̇, sqrt(g/d).
    pub shear_rate: f64,
    pub strain: f64,
    pub transient_strain: f64,
    pub sample_strain: f64,
    pub blocks: usize,
    pub seed: u64,
    pub diameter: f64,
    pub density: f64,
    /// Normal stiffness of a linear law (k* is defined for it only), m g / d.
    pub kn: Option<f64>,
    /// What the Coulomb limit caps (`contact.tangential_cap`).
    pub tangential_cap: super::TangentialCap,
    /// Time between the sub-samples averaged into each stress sample, sqrt(d/g); None:
    /// instantaneous samples (`shear.sub_sample_every` × t_c).
    pub sub_sample_time: Option<f64>,
}

impl ShearSpec {
    /// k* = k_n / (ρ_s d³ γ̇²) (eq 26).
    pub fn k_star(&self) -> Option<f64> {
        self.kn.map(|kn| {
            crate::analysis::strain_rate::k_star(kn, self.density, self.diameter, self.shear_rate)
        })
    }
    pub fn volume(&self) -> f64 {
        self.box_length.powi(3)
    }
    /// The streaming velocity γ̇ y x̂ at `x`.
    pub fn streaming(&self, x: &V3) -> V3 {
        V3::new(self.shear_rate * x.y, 0.0, 0.0)
    }
    /// (steps between samples, total steps) at time step `dt`.
    pub fn steps(&self, dt: f64) -> (u64, u64) {
        let total = (self.strain / (self.shear_rate * dt)).ceil() as u64;
        let every = ((self.sample_strain / (self.shear_rate * dt)).round() as u64).max(1);
        (every, total)
    }
    /// Steps between the sub-samples of a sample at time step `dt` (`sub_sample_time`
    /// rounded to whole steps, at most a sample's `every`): sub-samples fall on the steps
    /// that are multiples of it and on each sample's own step, and a sample averages those
    /// of its interval. `every` itself (one instantaneous state) without sub-sampling.
    pub fn sub_steps(&self, dt: f64) -> u64 {
        let (every, _) = self.steps(dt);
        self.sub_sample_time
            .map_or(every, |t| ((t / dt).round() as u64).clamp(1, every))
    }
    pub fn mass(&self) -> f64 {
        self.density * std::f64::consts::PI / 6.0 * self.diameter.powi(3)
    }
}

/// The start: k³ FCC cells filling the box, each site jittered by up to 1 % of the
/// nearest-neighbour gap, laboratory velocity = streaming + a fluctuation of rms 0.1 γ̇ d
/// per component (zero mean), no spin.
pub fn fcc_start(spec: &ShearSpec) -> Particles {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(spec.seed);
    let a = spec.box_length / spec.cells as f64;
    let gap = a / 2f64.sqrt() - spec.diameter;
    let basis = [
        [0.25, 0.25, 0.25],
        [0.75, 0.75, 0.25],
        [0.75, 0.25, 0.75],
        [0.25, 0.75, 0.75],
    ];
    let mut p = Particles::default();
    let mut vels = Vec::new();
    let mut id = 0;
    for k in 0..spec.cells {
        for j in 0..spec.cells {
            for i in 0..spec.cells {
                for b in &basis {
                    let mut jitter = || (rng.r#gen::<f64>() - 0.5) * 0.02 * gap.max(0.0);
                    let x = V3::new(
                        (i as f64 + b[0]) * a + jitter(),
                        (j as f64 + b[1]) * a + jitter(),
                        (k as f64 + b[2]) * a + jitter(),
                    );
                    let c = V3::new(
                        rng.r#gen::<f64>() - 0.5,
                        rng.r#gen::<f64>() - 0.5,
                        rng.r#gen::<f64>() - 0.5,
                    ) * (0.1 * spec.shear_rate * spec.diameter * 12f64.sqrt());
                    vels.push(c);
                    p.push(
                        id,
                        x,
                        V3::zeros(),
                        V3::zeros(),
                        0.5 * spec.diameter,
                        spec.mass(),
                    );
                    id += 1;
                }
            }
        }
    }
    let mean = vels.iter().sum::<V3>() / vels.len() as f64;
    for (k, c) in vels.iter().enumerate() {
        p.vel[k] = spec.streaming(&p.pos[k]) + (c - mean);
    }
    p
}

/// The sheared system at strain 0.
pub fn shear_system<M: ContactModel>(
    spec: &ShearSpec,
    model: M,
    friction: f64,
    dt: f64,
) -> Result<System<M>, SystemError> {
    let l = spec.box_length;
    let config = SystemConfig {
        dt,
        gravity: V3::zeros(),
        skin: 0.3 * spec.diameter,
        contact_skin: 0.05 * spec.diameter,
        rotation: true,
        removal_z: None,
        tangential_cap: spec.tangential_cap,
        domain: Domain {
            lo: V3::zeros(),
            hi: V3::new(l, l, l),
            periodic: [true; 3],
            lees_edwards: Some(LeesEdwards {
                shear_rate: spec.shear_rate,
                offset: 0.0,
            }),
        },
    };
    System::new(fcc_start(spec), model, friction, vec![], vec![], config)
}

/// Progress of a shear run.
#[derive(Clone, Copy, Debug)]
pub struct ShearProgress {
    pub strain: f64,
    pub steps: u64,
}

/// Runs `sys` to the spec's strain, handing a frame with its contacts to `on_frame` at
/// every sub-sample step and every sample step ([`ShearSpec::sub_steps`]), with `true`
/// where the frame closes a sample's interval (every `sample_strain`; the strain of the
/// frame is `γ̇ t`). Without sub-sampling every frame closes one. Returns the steps taken.
pub fn run_shear<M: ContactModel>(
    sys: &mut System<M>,
    spec: &ShearSpec,
    on_frame: &mut dyn FnMut(&ParticleFrame, bool),
    on_progress: &mut dyn FnMut(ShearProgress),
) -> Result<u64, SystemError> {
    let (every, steps_total) = spec.steps(sys.config.dt);
    let sub = spec.sub_steps(sys.config.dt);
    let mut done = 0;
    while done < steps_total {
        // to the next sub-sample, sample, check or the end; the steps in between fused
        // (`advance`)
        let chunk = (every - sys.steps % every)
            .min(sub - sys.steps % sub)
            .min(500 - sys.steps % 500)
            .min(steps_total - done);
        done += sys.advance(chunk);
        let closes = sys.steps.is_multiple_of(every);
        if closes || sys.steps.is_multiple_of(sub) {
            let mut f = ParticleFrame::from(&*sys);
            f.contacts = Some(sys.contacts());
            on_frame(&f, closes);
        }
        if sys.steps.is_multiple_of(500) {
            sys.check_finite()?;
            on_progress(ShearProgress {
                strain: sys.time * spec.shear_rate,
                steps: sys.steps,
            });
        }
    }
    Ok(sys.steps)
}

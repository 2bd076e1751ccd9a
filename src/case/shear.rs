//! `scene = "shear"`: homogeneous simple shear of a periodic box (paper section 2.4, the
//! runs behind the regime map and Figure 9): its `[shear]` table, validation and the
//! resolved spec the solver runs.

use super::dem::{CaseFile, ContactLaw, ResolvedContact};
use super::{CaseError, in_range, invalid, positive};
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShearSection {
    /// Particles on a face-centred cubic lattice of k × k × k cells: 4 k³ (256, 500, 864,
    /// 1372, 2048, ...).
    pub particles: usize,
    /// Solid volume fraction ν of the box.
    pub solid_fraction: f64,
    /// Shear rate γ̇, sqrt(g/d) (give this or `k_star`).
    pub shear_rate: Option<f64>,
    /// Nondimensional shear rate k* = k_n / (ρ_s d³ γ̇²) (paper eq 26; linear contacts).
    pub k_star: Option<f64>,
    /// Total strain γ̇ t of the run.
    #[serde(default = "total_strain")]
    pub strain: f64,
    /// Strain discarded before averaging (the transient from the lattice start).
    #[serde(default = "transient_strain")]
    pub transient_strain: f64,
    /// Strain between stress samples.
    #[serde(default = "sample_strain")]
    pub sample_strain: f64,
    /// Blocks of the block-means standard errors.
    #[serde(default = "blocks")]
    pub blocks: usize,
    /// Seed of the lattice jitter and the initial velocity fluctuations.
    #[serde(default = "seed")]
    pub seed: u64,
    /// Collision times t_c between the sub-samples averaged into each stress sample: each
    /// sample is then the mean over its interval of `sample_strain` (as LAMMPS's `fix
    /// ave/time` with a small Nevery), not the instantaneous state at its end. In a stiff,
    /// collisional state only a few collisions are under way at any instant (coordination
    /// 0.02 at k* = 4e7, nu = 0.5), and the instantaneous virial is mostly their sampling
    /// noise. Absent: instantaneous samples. Native DEM only.
    #[serde(default)]
    pub sub_sample_every: Option<f64>,
}

fn total_strain() -> f64 {
    20.0
}
fn transient_strain() -> f64 {
    5.0
}
fn sample_strain() -> f64 {
    0.05
}
fn blocks() -> usize {
    8
}
fn seed() -> u64 {
    1
}

pub use crate::dem::shear::ShearSpec;

/// The FCC cell count k with 4 k³ = n, if any.
fn fcc_cells(n: usize) -> Option<usize> {
    (1..=64).find(|k| 4 * k * k * k == n)
}

/// Checks `[shear]` and resolves it.
pub fn shear_spec(
    file: &CaseFile,
    f: &str,
    contact: &ResolvedContact,
) -> Result<ShearSpec, CaseError> {
    let s = file.shear.as_ref().ok_or_else(|| {
        invalid(
            f,
            "shear",
            "scene = \"shear\" needs a [shear] table",
            "add [shear] with particles, solid_fraction and shear_rate (or k_star)",
        )
    })?;
    let cells = fcc_cells(s.particles).ok_or_else(|| {
        invalid(
            f,
            "shear.particles",
            format!(
                "{} is not 4 k³ (the box starts as k³ FCC cells)",
                s.particles
            ),
            "use 256, 500, 864, 1372 or 2048",
        )
    })?;
    // the FCC start has nearest neighbours 2^½ a / 2 apart; keep them apart by ≥ 1.02 d
    in_range(
        f,
        "shear.solid_fraction",
        s.solid_fraction,
        1e-3,
        0.70,
        "solid volume fraction of the box (at most 0.70: the FCC start overlaps beyond)",
    )?;
    let p = file.particle();
    if p.diameter_spread > 0.0 {
        return Err(invalid(
            f,
            "particle.diameter_spread",
            "the shear scene starts from a lattice of equal spheres",
            "remove diameter_spread (or set it to 0)",
        ));
    }
    let kn = match contact.pair {
        ContactLaw::Linear(_) => file.contact.kn,
        _ => None,
    };
    let shear_rate = match (s.shear_rate, s.k_star) {
        (Some(g), None) => {
            positive(f, "shear.shear_rate", g, "shear rate, sqrt(g/d)")?;
            g
        }
        (None, Some(k)) => {
            positive(f, "shear.k_star", k, "k* = kn / (rho d^3 gamma_dot^2)")?;
            let kn = kn.ok_or_else(|| {
                invalid(
                    f,
                    "shear.k_star",
                    "k* is defined for the linear contact law only",
                    "give shear.shear_rate instead",
                )
            })?;
            crate::analysis::strain_rate::shear_rate_of_k_star(kn, p.density, p.diameter, k)
        }
        _ => {
            return Err(invalid(
                f,
                "shear.shear_rate",
                "give exactly one of shear_rate and k_star",
                "keep one of the two keys",
            ));
        }
    };
    positive(f, "shear.strain", s.strain, "total strain")?;
    positive(
        f,
        "shear.sample_strain",
        s.sample_strain,
        "strain between samples",
    )?;
    in_range(
        f,
        "shear.transient_strain",
        s.transient_strain,
        0.0,
        s.strain,
        "strain discarded before averaging (below shear.strain)",
    )?;
    if s.transient_strain >= s.strain {
        return Err(invalid(
            f,
            "shear.transient_strain",
            "leaves no strain to average",
            "make it smaller than shear.strain",
        ));
    }
    let samples = ((s.strain - s.transient_strain) / s.sample_strain).floor() as usize;
    if s.blocks < 3 || samples < 2 * s.blocks {
        return Err(invalid(
            f,
            "shear.blocks",
            format!(
                "{} blocks of {samples} samples give no usable standard error",
                s.blocks
            ),
            "use at least 3 blocks and 2 samples per block (more strain or a smaller sample_strain)",
        ));
    }
    let sub_sample_time = match s.sub_sample_every {
        None => None,
        Some(every) => {
            positive(
                f,
                "shear.sub_sample_every",
                every,
                "collision times between the sub-samples of a stress sample",
            )?;
            let interval = s.sample_strain / shear_rate;
            let t = every * contact.collision_time;
            if t > interval {
                return Err(invalid(
                    f,
                    "shear.sub_sample_every",
                    format!(
                        "{every} collision times ({t:.4e} sqrt(d/g)) is longer than a sample's interval ({interval:.4e} sqrt(d/g), shear.sample_strain / shear rate)"
                    ),
                    "use a fraction of a collision time (0.2 resolves each collision with five sub-samples), or remove the key",
                ));
            }
            Some(t)
        }
    };
    let volume =
        s.particles as f64 * std::f64::consts::PI / 6.0 * p.diameter.powi(3) / s.solid_fraction;
    let box_length = volume.cbrt();
    // the periodic box must hold three neighbour cells per edge (cutoff 1.3 d)
    if box_length < 3.0 * 1.3 * p.diameter {
        return Err(invalid(
            f,
            "shear.particles",
            format!("the box edge {box_length:.2} d is shorter than 3 neighbour cells"),
            "use more particles (e.g. 500)",
        ));
    }
    Ok(ShearSpec {
        cells,
        particles: s.particles,
        solid_fraction: s.solid_fraction,
        box_length,
        shear_rate,
        strain: s.strain,
        transient_strain: s.transient_strain,
        sample_strain: s.sample_strain,
        blocks: s.blocks,
        seed: s.seed,
        diameter: p.diameter,
        density: p.density,
        kn,
        tangential_cap: file.contact.tangential_cap,
        sub_sample_time,
    })
}

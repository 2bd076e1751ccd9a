//! Observables, shared by every particle backend: native DEM frames and (later) LIGGGHTS
//! dumps are converted to [`ParticleFrame`] and go through exactly this code.
//!
//! Numerics only: no file I/O here.

pub mod compare;
pub mod discharge;
pub mod fields;

use crate::dem::V3;

/// A snapshot of particles, independent of which code produced it.
#[derive(Clone, Debug, Default)]
pub struct ParticleFrame {
    /// Time since the orifice opened, sqrt(d/g).
    pub time: f64,
    pub id: Vec<u32>,
    pub pos: Vec<V3>,
    pub vel: Vec<V3>,
    pub omega: Vec<V3>,
    pub radius: Vec<f64>,
    pub mass: Vec<f64>,
}

impl ParticleFrame {
    pub fn len(&self) -> usize {
        self.pos.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
}

/// A frame at t = 0 of a particle set (e.g. a settled packing).
impl From<&crate::dem::Particles> for ParticleFrame {
    fn from(p: &crate::dem::Particles) -> Self {
        ParticleFrame {
            time: 0.0,
            id: p.id.clone(),
            pos: p.pos.clone(),
            vel: p.vel.clone(),
            omega: p.omega.clone(),
            radius: p.radius.clone(),
            mass: p.mass.clone(),
        }
    }
}

impl<M: crate::dem::ContactModel> From<&crate::dem::System<M>> for ParticleFrame {
    fn from(sys: &crate::dem::System<M>) -> Self {
        ParticleFrame {
            time: sys.time,
            ..ParticleFrame::from(&sys.particles)
        }
    }
}

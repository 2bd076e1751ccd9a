//! Observables, shared by every particle backend: native DEM frames and (later) LIGGGHTS
//! dumps are converted to [`ParticleFrame`] and go through exactly this code.
//!
//! Numerics only: no file I/O here.

pub mod compare;
pub mod discharge;
pub mod fields;
pub mod ladder;
pub mod particle_stress;
pub mod regime;
pub mod shear;
pub mod strain_rate;
pub mod stress;

/// The mean of batch means and its standard error, sqrt(s² / n) with the n − 1 sample
/// variance s² of the batch means: the one batch-means estimate of the discharge rate, the
/// stress field and the shear averages.
pub fn batch_mean_stderr(means: &[f64]) -> (f64, f64) {
    let n = means.len() as f64;
    let mu = means.iter().sum::<f64>() / n;
    let var = means.iter().map(|m| (m - mu).powi(2)).sum::<f64>() / (n - 1.0);
    (mu, (var / n).sqrt())
}

/// The index ranges of `blocks` consecutive batches of `n` samples, each `n / blocks` long
/// (a trailing remainder shorter than a batch is left out): the batches of every
/// batch-means error over frames or samples. None with fewer than two batches or an empty
/// one (no error can be estimated).
pub fn consecutive_batches(n: usize, blocks: usize) -> Option<Vec<std::ops::Range<usize>>> {
    let per = n / blocks.max(1);
    (blocks >= 2 && per > 0).then(|| (0..blocks).map(|b| b * per..(b + 1) * per).collect())
}

/// 3-vector in reduced units (the same type as `dem::V3`).
pub type V3 = nalgebra::Vector3<f64>;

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
    /// The contacts of the frame, for the stress field; None where the backend reported
    /// none (snapshots, backends without contact output).
    pub contacts: Option<Vec<particle_stress::Contact>>,
}

impl ParticleFrame {
    pub fn len(&self) -> usize {
        self.pos.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
}

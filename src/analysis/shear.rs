//! Averages of a homogeneous-shear run (the same for every particle backend): the box
//! stress of each sample (`particle_stress::box_stress`, eq A.9 over the whole periodic box),
//! block means after the transient, the steady-state check, and the rheology numbers of the
//! regime map: shear stress, pressure, σ_xy/p, Θ, coordination, inertial number, k*.
//!
//! Sign convention: σ tension positive (as everywhere in the project); with u = γ̇ y x̂ the
//! shear stress is τ = σ_xy > 0 (σ = −p I + 2 η D for a fluid resisting the shear; LAMMPS's
//! pressure tensor has P_xy = −σ_xy) and the pressure p = −tr σ / 3.

use super::particle_stress::{Sym6, box_stress, pressure};
use super::{ParticleFrame, V3};

/// One sample: strain γ̇ t, the box stress, Θ (per unit mass, /3) and the mean coordination.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ShearSample {
    pub strain: f64,
    pub sigma: Sym6,
    pub theta: f64,
    pub coordination: f64,
}

/// The sample of a frame that carries its contacts (None without them).
pub fn shear_sample(
    frame: &ParticleFrame,
    strain: f64,
    volume: f64,
    streaming: impl Fn(&V3) -> V3,
) -> Option<ShearSample> {
    let contacts = frame.contacts.as_ref()?;
    let (sigma, theta, coordination) = box_stress(frame, contacts, volume, streaming);
    Some(ShearSample {
        strain,
        sigma,
        theta,
        coordination,
    })
}

/// The sample of one interval of `shear.sample_strain` from its sub-samples
/// (`shear.sub_sample_every`): the stress, Θ and coordination averaged with equal weights,
/// at the strain of the interval's end (its last sub-sample). A lone sub-sample (no
/// sub-sampling) is the sample unchanged.
#[derive(Debug, Default)]
pub struct IntervalMean {
    subs: Vec<ShearSample>,
}

impl IntervalMean {
    pub fn add(&mut self, sample: ShearSample) {
        self.subs.push(sample);
    }

    /// The interval's sample, and a fresh interval; None when it had no sub-sample.
    pub fn close(&mut self) -> Option<ShearSample> {
        let subs = std::mem::take(&mut self.subs);
        let last = *subs.last()?;
        if subs.len() == 1 {
            return Some(last);
        }
        let n = subs.len() as f64;
        let mut sigma = [0.0; 6];
        let (mut theta, mut coordination) = (0.0, 0.0);
        for s in &subs {
            for (acc, v) in sigma.iter_mut().zip(s.sigma) {
                *acc += v;
            }
            theta += s.theta;
            coordination += s.coordination;
        }
        Some(ShearSample {
            strain: last.strain,
            sigma: sigma.map(|v| v / n),
            theta: theta / n,
            coordination: coordination / n,
        })
    }
}

/// A mean and its block-means standard error (NaN, written as JSON null, where a backend
/// does not report the quantity).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Estimate {
    #[serde(deserialize_with = "nan_if_null")]
    pub value: f64,
    #[serde(deserialize_with = "nan_if_null")]
    pub stderr: f64,
}

fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    use serde::Deserialize;
    Option::<f64>::deserialize(d).map(|v| v.unwrap_or(f64::NAN))
}

/// Mean of `v` and the standard error from `blocks` consecutive block means (the trailing
/// remainder of fewer than a block is dropped from the error, not from the mean).
pub fn block_estimate(v: &[f64], blocks: usize) -> Estimate {
    let n = v.len();
    let mean = v.iter().sum::<f64>() / n.max(1) as f64;
    let Some(batches) = super::consecutive_batches(n, blocks) else {
        return Estimate {
            value: mean,
            stderr: f64::NAN,
        };
    };
    let means: Vec<f64> = batches
        .into_iter()
        .map(|r| v[r.clone()].iter().sum::<f64>() / r.len() as f64)
        .collect();
    Estimate {
        value: mean,
        stderr: super::batch_mean_stderr(&means).1,
    }
}

/// The ratio of the means of `num` and `den`, with the standard error from the ratios of
/// their `blocks` consecutive block means (the ratio estimator). Not the mean of the
/// per-sample ratios: where the denominator fluctuates strongly from sample to sample (the
/// instantaneous pressure of a stiff, collisional state, whose few collisions in progress
/// make its relative scatter 0.5 or more) that mean is biased, E[τ/p] ≠ E[τ]/E[p]; on 500
/// spheres at ν 0.50, k* 4e7 it read σ_xy/p = 0.594 where the means give 0.66.
pub fn ratio_estimate(num: &[f64], den: &[f64], blocks: usize) -> Estimate {
    let n = num.len().min(den.len());
    let value = num[..n].iter().sum::<f64>() / den[..n].iter().sum::<f64>();
    let Some(batches) = super::consecutive_batches(n, blocks) else {
        return Estimate {
            value,
            stderr: f64::NAN,
        };
    };
    let ratios: Vec<f64> = batches
        .into_iter()
        .map(|r| num[r.clone()].iter().sum::<f64>() / den[r].iter().sum::<f64>())
        .collect();
    Estimate {
        value,
        stderr: super::batch_mean_stderr(&ratios).1,
    }
}

/// Everything a shear result reports (reduced units: stress m g / d², Θ g d).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ShearAverages {
    /// σ_xx, σ_yy, σ_zz, σ_xy, σ_xz, σ_yz.
    pub sigma: [Estimate; 6],
    pub pressure: Estimate,
    /// τ = σ_xy.
    pub shear_stress: Estimate,
    /// τ / p: the ratio of the means, with the standard error of the blocks' ratios
    /// ([`ratio_estimate`]).
    pub stress_ratio: Estimate,
    pub theta: Estimate,
    pub coordination: Estimate,
    /// I = γ̇ d / sqrt(p / ρ_s).
    pub inertial_number: f64,
    /// Samples averaged (after the transient).
    pub samples: usize,
    /// Steady-state check: the second half's mean minus the first half's, in combined
    /// standard errors of the halves (block means within each half), for τ and p.
    pub drift_shear_stress: f64,
    pub drift_pressure: f64,
    /// |drift| < 3 for both.
    pub steady: bool,
}

/// The averages over the samples past `transient` strain.
pub fn shear_averages(
    samples: &[ShearSample],
    transient: f64,
    blocks: usize,
    shear_rate: f64,
    diameter: f64,
    density: f64,
) -> ShearAverages {
    let kept: Vec<&ShearSample> = samples.iter().filter(|s| s.strain > transient).collect();
    let series = |f: &dyn Fn(&ShearSample) -> f64| kept.iter().map(|s| f(s)).collect::<Vec<f64>>();
    let sigma = std::array::from_fn(|k| block_estimate(&series(&|s| s.sigma[k]), blocks));
    let p = series(&|s| pressure(&s.sigma));
    let tau = series(&|s| s.sigma[3]);
    let pressure_est = block_estimate(&p, blocks);
    let drift = |v: &[f64]| {
        let h = v.len() / 2;
        let half_blocks = (blocks / 2).max(2);
        let (a, b) = (
            block_estimate(&v[..h], half_blocks),
            block_estimate(&v[h..], half_blocks),
        );
        (b.value - a.value) / (a.stderr.powi(2) + b.stderr.powi(2)).sqrt()
    };
    let (dt, dp) = (drift(&tau), drift(&p));
    ShearAverages {
        sigma,
        pressure: pressure_est,
        shear_stress: block_estimate(&tau, blocks),
        stress_ratio: ratio_estimate(&tau, &p, blocks),
        theta: block_estimate(&series(&|s| s.theta), blocks),
        coordination: block_estimate(&series(&|s| s.coordination), blocks),
        inertial_number: shear_rate * diameter / (pressure_est.value / density).sqrt(),
        samples: kept.len(),
        drift_shear_stress: dt,
        drift_pressure: dp,
        steady: dt.abs() < 3.0 && dp.abs() < 3.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// τ and p with independent noise, p's relative scatter 0.29 (uniform on 0.5-1.5):
    /// the mean of the per-sample ratios reads 0.6 ln 3 = 0.659; the ratio of the means
    /// 0.6 within its standard error, and that error about the scatter of the estimate.
    #[test]
    fn the_stress_ratio_is_the_ratio_of_the_means_not_the_mean_of_the_ratios() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let n = 8000;
        let tau: Vec<f64> = (0..n)
            .map(|_| 0.6 + 0.3 * (rng.r#gen::<f64>() - 0.5))
            .collect();
        let p: Vec<f64> = (0..n).map(|_| 0.5 + rng.r#gen::<f64>()).collect();
        let mean_of_ratios = tau.iter().zip(&p).map(|(t, p)| t / p).sum::<f64>() / n as f64;
        assert!(
            (mean_of_ratios - 0.6 * 3f64.ln()).abs() < 0.01,
            "{mean_of_ratios}"
        );
        let e = ratio_estimate(&tau, &p, 8);
        // the estimate's own scatter: about 0.6 × 0.29 / sqrt(n) ≈ 0.002
        assert!((e.value - 0.6).abs() < 4.0 * e.stderr, "{e:?}");
        assert!(e.stderr > 0.0005 && e.stderr < 0.006, "{e:?}");
        // exactly proportional samples give the ratio exactly, whatever p's scatter
        let tau_prop: Vec<f64> = p.iter().map(|p| 0.625 * p).collect();
        let e = ratio_estimate(&tau_prop, &p, 8);
        assert!((e.value - 0.625).abs() < 1e-12 && e.stderr < 1e-12, "{e:?}");
    }

    #[test]
    fn an_interval_mean_averages_its_sub_samples_at_the_last_strain() {
        let sample = |strain: f64, k: f64| ShearSample {
            strain,
            sigma: [k, 2.0 * k, 3.0 * k, -k, 0.5 * k, 0.0],
            theta: 10.0 * k,
            coordination: 0.1 * k,
        };
        let mut m = IntervalMean::default();
        assert!(
            m.close().is_none(),
            "an interval without sub-samples has no sample"
        );
        // one sub-sample is the sample itself, bit for bit (a -0.0 stays -0.0)
        let mut lone = sample(0.05, 1.0);
        lone.sigma[5] = -0.0;
        m.add(lone);
        let got = m.close().unwrap();
        assert_eq!(got, lone);
        assert!(got.sigma[5].is_sign_negative());
        for (t, k) in [(0.06, 1.0), (0.08, 2.0), (0.10, 6.0)] {
            m.add(sample(t, k));
        }
        assert_eq!(m.close().unwrap(), sample(0.10, 3.0));
        assert!(m.close().is_none(), "closing starts a fresh interval");
    }

    #[test]
    fn block_estimate_of_independent_noise_matches_sigma_over_root_n() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let v: Vec<f64> = (0..8000).map(|_| rng.r#gen::<f64>() - 0.5).collect();
        let e = block_estimate(&v, 8);
        let want = (1.0f64 / 12.0).sqrt() / (8000f64).sqrt();
        assert!(e.value.abs() < 4.0 * want);
        // the block estimate of the error has ~1/sqrt(2 (blocks - 1)) relative scatter
        assert!(
            (e.stderr / want - 1.0).abs() < 0.6,
            "{} vs {want}",
            e.stderr
        );
    }
}

//! Srivastava & Sundaresan's frictional model (paper eqs 14-17; MFIX `FRICTION` with
//! `SAVAGE = 2`): critical-state pressure, dilatancy through n, Θ in the strain-rate
//! scale ζ. On top of kinetic theory.

use super::{FrictionalModel, FrictionalStress, StrainRate, stiff_pressure, stiff_pressure_slope};

/// Srivastava & Sundaresan's model (paper eqs 14-17).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SrivastavaSundaresan {
    pub phi: f64,
    /// Fr, Pa (0.5 dyn/cm² = 0.05 Pa).
    pub fr: f64,
    pub r: f64,
    pub s: f64,
    pub nu_min: f64,
    pub nu_max: f64,
    /// Prefactor of the branch above ν_max, Pa.
    pub prefactor: f64,
    /// n in compaction (1.03).
    pub n_compaction: f64,
    /// Particle diameter for Θ/d², m.
    pub d: f64,
}

impl SrivastavaSundaresan {
    /// Critical-state pressure, paper eq 14.
    pub fn critical_pressure(&self, nu: f64) -> f64 {
        if nu > self.nu_max {
            stiff_pressure(self.prefactor, nu, self.nu_max)
        } else if nu > self.nu_min {
            // ν → ν_max from below diverges; evaluated as written (MFIX adds 1e-15).
            self.fr * power(nu - self.nu_min, self.r) / power(self.nu_max - nu + 1e-15, self.s)
        } else {
            0.0
        }
    }

    /// dP_c/dν at ν where P_c(ν) = `pc`, Pa: P_c (r/(ν − ν_min) + s/(ν_max − ν)) between
    /// ν_min and ν_max (with eq 14's 10⁻¹⁵), the stiff branch's slope above ν_max, 0
    /// below ν_min.
    fn critical_pressure_slope(&self, nu: f64, pc: f64) -> f64 {
        if nu > self.nu_max {
            stiff_pressure_slope(self.prefactor, nu, self.nu_max)
        } else if nu > self.nu_min {
            let gap = self.nu_max - nu + 1e-15;
            pc * (self.r / (nu - self.nu_min) + self.s / gap)
        } else {
            0.0
        }
    }

    /// What eqs 15-16's pressure and viscosity share at (ν, Θ, strain rate): the critical
    /// pressure P_c (Pa) and the ν-independent pieces; None below ν_min (no frictional
    /// stress).
    fn dilatancy(&self, nu: f64, theta: f64, rate: StrainRate) -> Option<(f64, DilatancyRatio)> {
        let pc = self.critical_pressure(nu);
        (pc != 0.0).then(|| (pc, self.dilatancy_ratio(theta, rate)))
    }

    /// The part of eqs 15-16 that does not depend on ν: sin φ, ζ, n and the ratio
    /// P_f / P_c = (1 − x)^{n−1}.
    fn dilatancy_ratio(&self, theta: f64, rate: StrainRate) -> DilatancyRatio {
        let sin_phi = self.phi.sin();
        let zeta = (rate.ss + theta.max(0.0) / (self.d * self.d)).sqrt();
        let n = if rate.divergence >= 0.0 {
            3f64.sqrt() / (2.0 * sin_phi)
        } else {
            self.n_compaction
        };
        let x = if zeta > 0.0 {
            rate.divergence / (n * 2f64.sqrt() * sin_phi * zeta)
        } else {
            0.0
        };
        let ratio = if x > 1.0 {
            0.0
        } else {
            (1.0 - x).powf(n - 1.0)
        };
        DilatancyRatio {
            sin_phi,
            zeta,
            n,
            ratio,
        }
    }

    /// Paper eqs 15-17 with n from MFIX (see module docs).
    pub fn stress(&self, nu: f64, theta: f64, rate: StrainRate, mu_max: f64) -> FrictionalStress {
        let Some((
            pc,
            DilatancyRatio {
                sin_phi,
                zeta,
                n,
                ratio,
            },
        )) = self.dilatancy(nu, theta, rate)
        else {
            return FrictionalStress::default();
        };
        let pf = pc * ratio;
        let chi = 2f64.sqrt() * pf * sin_phi * (n - (n - 1.0) * ratio.powf(1.0 / (n - 1.0)));
        let mu = if zeta > 0.0 {
            (chi.max(0.0) / (2.0 * zeta)).min(mu_max)
        } else {
            mu_max
        };
        FrictionalStress {
            pressure: pf,
            viscosity: mu,
        }
    }
}

/// x^e for x ≥ 0, by repeated multiplication when e is a whole number of at most 16 (the
/// paper's r = 2 and s = 5: eq 14 is evaluated in every cell at every Newton iteration, and
/// `powf` was 8 % of the paper S&S silo's instructions), else `powf`. The two agree to a few
/// units in the last place.
fn power(x: f64, e: f64) -> f64 {
    if e.fract() == 0.0 && e.abs() <= 16.0 {
        x.powi(e as i32)
    } else {
        x.powf(e)
    }
}

/// The ν-independent pieces of eqs 15-16: sin φ, ζ (1/s), n and P_f / P_c.
struct DilatancyRatio {
    sin_phi: f64,
    zeta: f64,
    n: f64,
    ratio: f64,
}

impl FrictionalModel for SrivastavaSundaresan {
    fn label(&self) -> &'static str {
        "Srivastava-Sundaresan"
    }
    fn stress_at(&self, nu: f64, theta: f64, rate: StrainRate, mu_max: f64) -> FrictionalStress {
        self.stress(nu, theta, rate, mu_max)
    }
    /// P_f = P_c(ν) (1 − x)^{n−1} where x and n depend on Θ and the strain rate only: the
    /// frozen part is the ratio (1 − x)^{n−1}, and ∂P_f/∂ν = (dP_c/dν) (1 − x)^{n−1}.
    type Frozen = f64;
    fn freeze(&self, theta: f64, rate: StrainRate) -> f64 {
        self.dilatancy_ratio(theta, rate).ratio
    }
    fn frozen_pressure_and_slope(&self, nu: f64, ratio: &f64) -> (f64, f64) {
        let pc = self.critical_pressure(nu);
        if pc == 0.0 {
            return (0.0, 0.0);
        }
        (pc * ratio, self.critical_pressure_slope(nu, pc) * ratio)
    }
}

#[cfg(test)]
mod tests {
    use super::power;

    #[test]
    fn whole_powers_agree_with_powf_to_a_few_ulp() {
        for &x in &[1e-6, 0.003, 0.15, 0.149_999_999_999, 1.0, 7.5] {
            for e in [2.0, 5.0, 9.0] {
                let (a, b) = (power(x, e), f64::powf(x, e));
                assert!(
                    (a - b).abs() <= 8.0 * f64::EPSILON * b,
                    "{x}^{e}: {a} against {b}"
                );
            }
            // not whole: powf itself
            assert_eq!(power(x, 2.5), x.powf(2.5));
        }
    }
}

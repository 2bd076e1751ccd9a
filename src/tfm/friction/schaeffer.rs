//! Schaeffer's frictional model (paper eqs 12-13; MFIX `SCHAEFFER`): P_f = A (ν − ν_max)^10
//! above ν_max, μ_f = P_f sin φ / (2 √I2D), capped. On top of kinetic theory.

use super::{FrictionalModel, FrictionalStress, StrainRate, stiff_pressure, stiff_pressure_slope};

/// Schaeffer's prefactor A of A (ν − ν_max)^10, Pa: 10^25 dyn/cm² (paper eq 12, MFIX's
/// value), the default of `schaeffer.prefactor_pa`.
pub const SCHAEFFER_PREFACTOR_PA: f64 = 1e24;

/// Schaeffer's model (paper eqs 12-13).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Schaeffer {
    /// Angle of internal friction φ, rad.
    pub phi: f64,
    /// Prefactor A of A (ν − ν_max)^10, Pa (10^24 Pa = 10^25 dyn/cm²).
    pub prefactor: f64,
    pub nu_max: f64,
}

impl Schaeffer {
    /// Paper eqs 12-13; `mu_floor_rate` is the smallest √I2D used, 1/s (0: none).
    pub fn stress(&self, nu: f64, rate: StrainRate, mu_max: f64) -> FrictionalStress {
        let p = stiff_pressure(self.prefactor, nu, self.nu_max);
        if p == 0.0 {
            return FrictionalStress::default();
        }
        let sqrt_i2d = (0.5 * rate.ss).sqrt();
        let mu = if sqrt_i2d > 0.0 {
            (p * self.phi.sin() / (2.0 * sqrt_i2d)).min(mu_max)
        } else {
            mu_max
        };
        FrictionalStress {
            pressure: p,
            viscosity: mu,
        }
    }
}

impl FrictionalModel for Schaeffer {
    fn label(&self) -> &'static str {
        "Schaeffer"
    }
    fn sharp_onset(&self) -> Option<f64> {
        Some(self.nu_max)
    }
    fn stress_at(&self, nu: f64, _theta: f64, rate: StrainRate, mu_max: f64) -> FrictionalStress {
        self.stress(nu, rate, mu_max)
    }
    type Frozen = ();
    fn freeze(&self, _theta: f64, _rate: StrainRate) {}
    fn frozen_pressure_and_slope(&self, nu: f64, _frozen: &()) -> (f64, f64) {
        (
            stiff_pressure(self.prefactor, nu, self.nu_max),
            stiff_pressure_slope(self.prefactor, nu, self.nu_max),
        )
    }
}

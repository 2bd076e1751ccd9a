//! The Chialvo-Sun-Sundaresan model (paper eqs 18-26, Table 2): the whole granular stress
//! from the quasi-static, intermediate and inertial regimes (no kinetic-theory stress).

use super::{FrictionalModel, FrictionalStress, StrainRate};

/// Chialvo-Sun-Sundaresan model (paper eqs 18-26, Table 2).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Css {
    /// Critical volume fraction ν_c for the case's interparticle friction.
    pub nu_c: f64,
    /// Normal spring constant k_n of the DEM particles it stands for, N/m.
    pub kn: f64,
    pub rho_s: f64,
    pub d: f64,
}

/// The ν-independent part of CSS's pressure at a cell's shear rate: γ* (eq 26) and the
/// intermediate pressure p_int (eq 22), Pa.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CssFrozen {
    pub gamma_star: f64,
    pub p_int: f64,
}

/// The three regime asymptotes of CSS, in Pa at (ν, γ̇).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CssRegimes {
    pub p_qs: f64,
    pub p_int: f64,
    pub p_inert: f64,
    pub tau_qs: f64,
    pub tau_int: f64,
    pub tau_inert: f64,
}

impl Css {
    /// Dimensionless shear rate γ* = γ̇ √(ρ d³ / k_n) (paper eq 26).
    pub fn gamma_star(&self, gamma_dot: f64) -> f64 {
        gamma_dot * (self.rho_s * self.d.powi(3) / self.kn).sqrt()
    }

    /// The stress scale k_n/d of eqs 20-25, Pa.
    fn stress_scale(&self) -> f64 {
        self.kn / self.d
    }
    /// Quasi-static pressure, eq 20, at |ν − ν_c| = `dnu`, Pa.
    fn p_qs(&self, dnu: f64) -> f64 {
        self.stress_scale() * 0.676 * dnu
    }
    /// Intermediate pressure, eq 22, at γ* = `g`, Pa.
    fn p_int(&self, g: f64) -> f64 {
        self.stress_scale() * 0.15 * g.powf(2.0 / 3.0)
    }
    /// Inertial pressure, eq 24, at γ* = `g` and |ν − ν_c| = `dnu`, Pa.
    fn p_inert(&self, g: f64, dnu: f64) -> f64 {
        self.stress_scale() * 0.0185 * g * g / (dnu * dnu)
    }

    /// Eqs 20-25 with Table 2.
    pub fn regimes(&self, nu: f64, gamma_dot: f64) -> CssRegimes {
        let s = self.stress_scale();
        let g = self.gamma_star(gamma_dot.abs());
        let dnu = (nu - self.nu_c).abs();
        CssRegimes {
            p_qs: self.p_qs(dnu),
            p_int: self.p_int(g),
            p_inert: self.p_inert(g, dnu),
            tau_qs: s * 0.260 * dnu,
            tau_int: s * 0.0854 * g.powf(5.0 / 7.0),
            tau_inert: s * 0.0217 * g * g / dnu.powf(9.0 / 5.0),
        }
    }

    /// Pressure and shear stress (Pa), eqs 18-19 (the pressure from
    /// [`FrictionalModel::frozen_pressure_and_slope`], its one home).
    pub fn pressure_and_shear(&self, nu: f64, gamma_dot: f64) -> (f64, f64) {
        let (p, _) = self.frozen_pressure_and_slope(nu, &self.freeze_shear(gamma_dot));
        let r = self.regimes(nu, gamma_dot);
        let tau = if nu >= self.nu_c {
            r.tau_qs + r.tau_int
        } else {
            harmonic_mean(r.tau_inert, r.tau_int)
        };
        (p, tau)
    }

    /// γ* and p_int at γ̇ (the ν-independent part of eq 18).
    fn freeze_shear(&self, gamma_dot: f64) -> CssFrozen {
        let g = self.gamma_star(gamma_dot.abs());
        CssFrozen {
            gamma_star: g,
            p_int: self.p_int(g),
        }
    }

    /// CSS as a stress τ = −p I + 2 μ S with μ = τ/γ̇, γ̇ = √(2 S:S), capped at `mu_max`.
    pub fn stress(&self, nu: f64, rate: StrainRate, mu_max: f64) -> FrictionalStress {
        let gamma_dot = (2.0 * rate.ss).sqrt();
        let (p, tau) = self.pressure_and_shear(nu.max(0.0), gamma_dot);
        let mu = if gamma_dot > 0.0 {
            (tau / gamma_dot).min(mu_max)
        } else if tau > 0.0 {
            mu_max
        } else {
            0.0
        };
        FrictionalStress {
            pressure: p,
            viscosity: mu,
        }
    }
}

impl FrictionalModel for Css {
    fn label(&self) -> &'static str {
        "CSS"
    }
    fn is_whole_stress(&self) -> bool {
        true
    }
    fn stress_at(&self, nu: f64, _theta: f64, rate: StrainRate, mu_max: f64) -> FrictionalStress {
        self.stress(nu, rate, mu_max)
    }
    type Frozen = CssFrozen;
    fn freeze(&self, _theta: f64, rate: StrainRate) -> CssFrozen {
        self.freeze_shear((2.0 * rate.ss).sqrt())
    }
    /// The pressure of eq 18 and its slope ∂p/∂ν at fixed γ̇, (Pa, Pa): above ν_c
    /// 0.676 k_n/d (the quasi-static term; p_int does not depend on ν); below it, with
    /// p = a b/(a + b), a = p_inert ∝ (ν_c − ν)⁻², b = p_int:
    /// ∂p/∂ν = b²/(a + b)² · 2a/(ν_c − ν).
    fn frozen_pressure_and_slope(&self, nu: f64, f: &CssFrozen) -> (f64, f64) {
        let nu = nu.max(0.0);
        let dnu = (nu - self.nu_c).abs();
        if nu >= self.nu_c {
            (self.p_qs(dnu) + f.p_int, self.p_qs(1.0))
        } else {
            let (a, b) = (self.p_inert(f.gamma_star, dnu), f.p_int);
            if a > 0.0 && b > 0.0 {
                let sum = a + b;
                (harmonic_mean(a, b), b * b / (sum * sum) * 2.0 * a / dnu)
            } else {
                (0.0, 0.0)
            }
        }
    }
}

/// a b / (a + b) of eqs 18-19's inertial and intermediate asymptotes (0 unless both are
/// positive).
fn harmonic_mean(a: f64, b: f64) -> f64 {
    if a > 0.0 && b > 0.0 {
        a * b / (a + b)
    } else {
        0.0
    }
}

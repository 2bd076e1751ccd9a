//! OpenFOAM's kinetic-theory closures, as pure functions, so the parser evaluates OpenFOAM's
//! stress on OpenFOAM's fields (never the native solver's forms). Read in OpenFOAM v1912's
//! `src/phaseSystemModels/reactingEulerFoam/.../kineticTheoryModels/` (not copied):
//! `radialModel/SinclairJackson`, `granularPressureModel/Lun`, the bulk viscosity of
//! `kineticTheoryModel.C` (λ), `frictionalStressModel/{Schaeffer,JohnsonJackson,
//! JohnsonJacksonSchaeffer}`. SI units throughout; α is the solids volume fraction.

use std::f64::consts::PI;

/// The prefactor OpenFOAM's `Schaeffer` frictionalStressModel hard-codes, Pa
/// (`1e24*pow(max(alpha - alphaMinFriction, 0), 10)`): not a setting of OpenFOAM's.
pub const SCHAEFFER_PREFACTOR_PA: f64 = 1e24;

/// SinclairJackson radial distribution g0 = 1 / (1 − (min(α, α_minFriction)/α_max)^{1/3}),
/// with the cap at `alphaMinFriction` that the driver writes.
pub fn radial_distribution(alpha: f64, alpha_min_friction: f64, alpha_max: f64) -> f64 {
    1.0 / (1.0 - (alpha.min(alpha_min_friction) / alpha_max).cbrt())
}

/// Lun's granular pressure, Pa: ρ α Θ (1 + 2 (1 + e) α g0).
pub fn lun_pressure(rho: f64, alpha: f64, theta: f64, e: f64, g0: f64) -> f64 {
    rho * alpha * theta.max(0.0) * (1.0 + 2.0 * (1.0 + e) * alpha * g0)
}

/// The kinematic bulk viscosity of kineticTheoryModel, m²/s:
/// λ = 4/3 α² d g0 (1 + e) √(Θ/π).
pub fn bulk_viscosity_kinematic(alpha: f64, d: f64, g0: f64, e: f64, theta: f64) -> f64 {
    4.0 / 3.0 * alpha * alpha * d * g0 * (1.0 + e) * (theta.max(0.0) / PI).sqrt()
}

/// The frictional pressure of OpenFOAM's frictionalStressModel `model`, Pa: `Schaeffer`
/// 10^24 (α − α_minFriction)^10; `JohnsonJackson` and `JohnsonJacksonSchaeffer`
/// Fr (α − α_minFriction)^η / max(α_max − α, 0.05)^p with `jj` = (Fr, η, p).
pub fn frictional_pressure(
    model: &str,
    alpha: f64,
    alpha_min_friction: f64,
    alpha_max: f64,
    jj: (f64, f64, f64),
) -> f64 {
    let x = (alpha - alpha_min_friction).max(0.0);
    match model {
        "Schaeffer" => SCHAEFFER_PREFACTOR_PA * x.powi(10),
        "JohnsonJackson" | "JohnsonJacksonSchaeffer" => {
            let (fr, eta, p) = jj;
            fr * x.powf(eta) / (alpha_max - alpha).max(0.05).powf(p)
        }
        _ => 0.0,
    }
}

/// OpenFOAM's `Gidaspow` kinetic viscosity over d √Θ (so ν = d √Θ × this, m²/s): the one
/// home of the form is the native closures' mirror of it.
pub use crate::tfm::closures::gidaspow_viscosity_coefficient;

/// The frictional kinematic viscosity of OpenFOAM's `model` in simple shear at rate
/// `rate` (1/s), m²/s, from P_f/ρ (`pf_over_rho`, m²/s²) and φ (rad): `JohnsonJackson`
/// 0.5 s × P_f/ρ sin φ; `Schaeffer` 0.5 P_f/ρ sin φ / √I2D with √I2D = γ̇/2 in simple
/// shear (its small regularisation left out). Other models: NaN.
pub fn frictional_viscosity(model: &str, pf_over_rho: f64, phi: f64, rate: f64) -> f64 {
    match model {
        "JohnsonJackson" => 0.5 * pf_over_rho * phi.sin(),
        "Schaeffer" if pf_over_rho == 0.0 => 0.0,
        "Schaeffer" => 0.5 * pf_over_rho * phi.sin() / (0.5 * rate.abs()),
        _ => f64::NAN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closures_match_hand_computed_values() {
        // g0 at α = 0.5, α_max = 0.65 (below the cap)
        let g0 = radial_distribution(0.5, 0.6, 0.65);
        assert!((g0 - 1.0 / (1.0 - (0.5f64 / 0.65).cbrt())).abs() < 1e-12);
        // capped at alphaMinFriction
        assert_eq!(
            radial_distribution(0.64, 0.6, 0.65),
            radial_distribution(0.6, 0.6, 0.65)
        );
        // P = ρ α Θ (1 + 2(1+e) α g0) = 2900 · 0.5 · 1e-4 · (1 + 2 · 1.9 · 0.5 · 2)
        assert!((lun_pressure(2900.0, 0.5, 1e-4, 0.9, 2.0) - 0.145 * 4.8).abs() < 1e-12);
        assert_eq!(
            frictional_pressure("Schaeffer", 0.59, 0.6, 0.65, (0.0, 0.0, 0.0)),
            0.0
        );
        assert!(
            (frictional_pressure("Schaeffer", 0.61, 0.6, 0.65, (0.0, 0.0, 0.0)) - 1e4).abs() < 1e-6
        );
    }
}

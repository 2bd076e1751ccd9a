//! Frictional (and total-stress) models of the two-fluid solver, one file per model behind
//! the [`FrictionalModel`] trait; the solver is generic over it (`Solver<F>`, as the DEM's
//! `System<M: ContactModel>`), so each model's step is compiled on its own and a case pays
//! for no model it does not use.
//!
//! Adding a model: its file (parameters, the trait impl) and one variant of [`Friction`]
//! with its arm in [`with_frictional_model!`]; the case layer (`case::tfm`) reads its keys.
//! Sources of the forms: see `tfm::closures`' module documentation.

pub mod css;
pub mod kinetic_only;
pub mod schaeffer;
pub mod srivastava_sundaresan;

pub use css::{Css, CssRegimes};
pub use kinetic_only::KineticOnly;
pub use schaeffer::Schaeffer;
pub use srivastava_sundaresan::SrivastavaSundaresan;

/// A frictional model: the stress it adds at a cell's state.
pub trait FrictionalModel: Copy + std::fmt::Debug + Send + Sync {
    /// The model's name in results (`summary.json` `model`, reports).
    fn label(&self) -> &'static str;
    /// True when the model is the whole granular stress (CSS): kinetic theory then adds no
    /// stress.
    fn is_whole_stress(&self) -> bool {
        false
    }
    /// The volume fraction above which the model's frictional stress acts, where it has one
    /// sharp onset that does not depend on Θ or the strain rate (Schaeffer's ν_max); None
    /// otherwise. What [`crate::tfm::solver::FrictionalTheta::MfixSchaefferZero`] reads.
    fn sharp_onset(&self) -> Option<f64> {
        None
    }
    /// Frictional pressure (Pa) and viscosity (Pa·s, at most `mu_max`) at volume fraction
    /// ν, granular temperature Θ (m²/s²) and the cell's strain-rate invariants.
    fn stress_at(&self, nu: f64, theta: f64, rate: StrainRate, mu_max: f64) -> FrictionalStress;
    /// What the frictional pressure needs of a cell's Θ and strain rate, which stay fixed
    /// through a step's Newton iterations on P(ν) (e.g. S&S's dilatancy factor): computed
    /// once per cell and step by [`FrictionalModel::freeze`].
    type Frozen: Copy + Default + std::fmt::Debug + Send + Sync;
    /// The ν-independent part of the pressure at granular temperature Θ (m²/s²) and the
    /// cell's strain-rate invariants.
    fn freeze(&self, theta: f64, rate: StrainRate) -> Self::Frozen;
    /// The frictional pressure and its analytic slope ∂P/∂ν at a frozen Θ and strain rate,
    /// (Pa, Pa): what the solids-pressure correction's Newton iteration evaluates for every
    /// cell in every iteration. The pressure equals [`FrictionalModel::stress_at`]'s to
    /// the bit, the slope its central difference to 10⁻⁵ (this module's tests).
    fn frozen_pressure_and_slope(&self, nu: f64, frozen: &Self::Frozen) -> (f64, f64);
    /// [`FrictionalModel::frozen_pressure_and_slope`] at (Θ, strain rate).
    fn pressure_and_slope_at(&self, nu: f64, theta: f64, rate: StrainRate) -> (f64, f64) {
        self.frozen_pressure_and_slope(nu, &self.freeze(theta, rate))
    }
}

/// A frictional (or CSS total) stress contribution: τ_f = −P I + 2 μ S.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct FrictionalStress {
    pub pressure: f64,
    pub viscosity: f64,
}

/// The strain-rate invariants a frictional model reads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StrainRate {
    /// ∇·v, 1/s.
    pub divergence: f64,
    /// S:S of the deviatoric strain rate (paper eq 9), 1/s².
    pub ss: f64,
}

impl StrainRate {
    /// The invariants of a strain-rate tensor D (symmetric, row-major, 1/s): ∇·v = tr D and
    /// S:S = D:D − (tr D)²/3 (floored at 0 against round-off).
    pub fn of_strain_tensor(d: &[f64; 9]) -> StrainRate {
        let tr = d[0] + d[4] + d[8];
        let dd: f64 = d.iter().map(|x| x * x).sum();
        StrainRate {
            divergence: tr,
            ss: (dd - tr * tr / 3.0).max(0.0),
        }
    }
}

/// Critical-state pressure of the stiff branch above ν_max, `A (ν − ν_max)^10`.
pub fn stiff_pressure(prefactor: f64, nu: f64, nu_max: f64) -> f64 {
    if nu > nu_max {
        prefactor * (nu - nu_max).powi(10)
    } else {
        0.0
    }
}

/// The slope of [`stiff_pressure`], `10 A (ν − ν_max)^9`, Pa.
pub fn stiff_pressure_slope(prefactor: f64, nu: f64, nu_max: f64) -> f64 {
    if nu > nu_max {
        10.0 * prefactor * (nu - nu_max).powi(9)
    } else {
        0.0
    }
}

/// Which frictional (or total-stress) model a case uses.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub enum Friction {
    /// Kinetic theory only.
    None,
    Schaeffer(Schaeffer),
    SrivastavaSundaresan(SrivastavaSundaresan),
    /// CSS gives the whole granular stress (no kinetic-theory stress, no Θ).
    Css(Css),
}

impl Friction {
    /// The model's label (see [`FrictionalModel::label`]).
    pub fn label(&self) -> &'static str {
        with_frictional_model!(*self, |m| m.label())
    }
    /// See [`FrictionalModel::is_whole_stress`].
    pub fn is_whole_stress(&self) -> bool {
        with_frictional_model!(*self, |m| m.is_whole_stress())
    }
}

/// Calls `$body` with `$m` bound to the concrete model of a [`Friction`], so the solver is
/// monomorphised per model: the one place that dispatches on the model.
#[macro_export]
macro_rules! with_frictional_model {
    ($friction:expr, |$m:ident| $body:expr) => {
        match $friction {
            $crate::tfm::friction::Friction::None => {
                let $m = $crate::tfm::friction::KineticOnly;
                $body
            }
            $crate::tfm::friction::Friction::Schaeffer($m) => $body,
            $crate::tfm::friction::Friction::SrivastavaSundaresan($m) => $body,
            $crate::tfm::friction::Friction::Css($m) => $body,
        }
    };
}
pub use with_frictional_model;

/// The paper silo's models (Table 1, eqs 12-17, CSS at k* = 2×10⁵) for the crate's unit
/// tests.
#[cfg(test)]
pub(crate) mod test_models {
    use super::{Css, Schaeffer, SrivastavaSundaresan};

    pub(crate) fn schaeffer() -> Schaeffer {
        Schaeffer {
            phi: 26.56f64.to_radians(),
            prefactor: 1e24,
            nu_max: 0.65,
        }
    }

    pub(crate) fn srivastava_sundaresan() -> SrivastavaSundaresan {
        SrivastavaSundaresan {
            phi: 26.56f64.to_radians(),
            fr: 0.05,
            r: 2.0,
            s: 5.0,
            nu_min: 0.5,
            nu_max: 0.65,
            prefactor: 1e24,
            n_compaction: 1.03,
            d: 1e-3,
        }
    }

    pub(crate) fn css() -> Css {
        Css {
            nu_c: 0.587,
            kn: 2e5 * 2900.0 * 1e-9 * 9.81 / 1e-3,
            rho_s: 2900.0,
            d: 1e-3,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (f(ν), df/dν) with df/dν by the central difference of step h = 10⁻⁷ (one-sided where
    /// ν − h < 0): the solver's slope before the analytic ones.
    fn central_difference_slope(f: impl Fn(f64) -> f64, nu: f64) -> (f64, f64) {
        let h = 1e-7;
        let lo = (nu - h).max(0.0);
        let hi = nu + h;
        (f(nu), (f(hi) - f(lo)) / (hi - lo))
    }

    /// Each model's analytic ∂P/∂ν against the central difference of the pressure of its
    /// whole stress (`stress_at`, what the fields and the momentum equation use) at
    /// states on every branch (below, between and above the thresholds), to a relative
    /// 10⁻⁵ (the difference's truncation error is O(h² P'''), h = 10⁻⁷, far below that).
    fn slopes_match_the_difference<F: FrictionalModel>(model: F, states: &[(f64, f64, f64)]) {
        for &(nu, theta, ss) in states {
            let rate = StrainRate {
                divergence: -0.3,
                ss,
            };
            let (p, k) = model.pressure_and_slope_at(nu, theta, rate);
            let pressure = |x| model.stress_at(x, theta, rate, f64::INFINITY).pressure;
            let (pd, kd) = central_difference_slope(pressure, nu);
            assert_eq!(p, pd, "{}: pressure at ν = {nu}", model.label());
            let scale = k.abs().max(kd.abs()).max(1e-300);
            assert!(
                (k - kd).abs() <= 1e-5 * scale,
                "{}: slope at ν = {nu}, Θ = {theta}, S:S = {ss}: analytic {k:e}, difference {kd:e}",
                model.label()
            );
        }
    }

    #[test]
    fn analytic_pressure_slopes_match_central_differences() {
        let schaeffer = test_models::schaeffer();
        slopes_match_the_difference(
            schaeffer,
            &[(0.60, 1e-4, 4.0), (0.6502, 1e-4, 4.0), (0.66, 0.0, 0.0)],
        );
        let ss = test_models::srivastava_sundaresan();
        slopes_match_the_difference(
            ss,
            &[
                (0.45, 1e-4, 4.0),
                (0.52, 1e-4, 4.0),
                (0.60, 1e-3, 100.0),
                (0.649, 1e-5, 0.01),
                (0.6505, 1e-4, 4.0),
            ],
        );
        let css = test_models::css();
        slopes_match_the_difference(
            css,
            &[
                (0.40, 0.0, 0.5),
                (0.55, 0.0, 20.0),
                (0.586, 0.0, 4.0),
                (0.60, 0.0, 4.0),
                (0.30, 0.0, 0.0),
            ],
        );
    }
}

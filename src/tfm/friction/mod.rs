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
    /// Frictional pressure (Pa) and viscosity (Pa·s, at most `mu_max`) at volume fraction
    /// ν, granular temperature Θ (m²/s²) and the cell's strain-rate invariants.
    fn stress_at(&self, nu: f64, theta: f64, rate: StrainRate, mu_max: f64) -> FrictionalStress;
    /// The frictional pressure alone, Pa (what the solids-pressure correction evaluates
    /// three times per cell and Newton iteration); a model overrides it where the
    /// pressure is cheaper than the whole stress.
    fn pressure_at(&self, nu: f64, theta: f64, rate: StrainRate) -> f64 {
        self.stress_at(nu, theta, rate, f64::INFINITY).pressure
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

//! Kinetic theory alone: no frictional stress.

use super::{FrictionalModel, FrictionalStress, StrainRate};

/// No frictional model (`model.friction = "kinetic-only"`).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct KineticOnly;

impl FrictionalModel for KineticOnly {
    fn label(&self) -> &'static str {
        "kinetic theory only"
    }
    fn stress_at(
        &self,
        _nu: f64,
        _theta: f64,
        _rate: StrainRate,
        _mu_max: f64,
    ) -> FrictionalStress {
        FrictionalStress::default()
    }
    type Frozen = ();
    fn freeze(&self, _theta: f64, _rate: StrainRate) {}
    fn frozen_pressure_and_slope(&self, _nu: f64, _frozen: &()) -> (f64, f64) {
        (0.0, 0.0)
    }
}

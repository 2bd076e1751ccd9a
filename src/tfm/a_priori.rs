//! A-priori assessment of the continuum models (paper section 3.3, eq 28, Figure 8): the
//! stress a model gives at a state measured in the DEM (ν, Θ and the mean strain rate of a
//! midplane bin), with the very closures the two-fluid solver uses (`solver::cell_stress`,
//! `analysis::stress::total_stress`), so the comparison with the DEM stress isolates the
//! constitutive model from the flow solution.

use super::friction::StrainRate;
use super::solver::{Physics, cell_stress};
use crate::analysis::stress::total_stress;
use crate::with_frictional_model;

/// A DEM bin's state in SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BinState {
    pub nu: f64,
    /// Θ, m²/s².
    pub theta: f64,
    /// The strain rate D = (∇u + ∇uᵀ)/2, 1/s, row-major.
    pub strain: [f64; 9],
}

/// The model's σ (xx, yy, zz, xy, xz, yz, Pa; tension positive) at `s`.
pub fn model_stress(physics: &Physics, mu_max: f64, s: &BinState) -> [f64; 6] {
    let d = &s.strain;
    let rate = StrainRate::of_strain_tensor(d);
    let cs = with_frictional_model!(physics.friction, |f| cell_stress(
        &physics.material,
        &f,
        s.nu,
        s.theta,
        rate,
        mu_max
    ));
    let t = total_stress(cs.pressure, cs.lambda, cs.viscosity, d);
    [t[0], t[1], t[2], t[3], t[4], t[5]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tfm::closures::{JohnsonJackson, kinetic_pressure, paper_material};
    use crate::tfm::friction::Friction;
    use crate::tfm::solver::ThetaModel;

    #[test]
    fn at_rest_kinetic_theory_alone_gives_minus_the_lun_pressure_on_the_diagonal() {
        let material = paper_material();
        let physics = Physics::native(
            material,
            Friction::None,
            ThetaModel::Algebraic,
            JohnsonJackson {
                specularity: 0.0,
                e_w: 0.9,
                delta: 0.0,
                nu_max: 0.65,
            },
            [0.0, 0.0, -9.81],
        );
        let s = BinState {
            nu: 0.55,
            theta: 1e-4,
            strain: [0.0; 9],
        };
        let sigma = model_stress(&physics, 1e3, &s);
        let p = kinetic_pressure(&material, 0.55, 1e-4);
        assert!(p > 0.0);
        for k in 0..3 {
            assert!((sigma[k] + p).abs() < 1e-12 * p, "{sigma:?} vs {p}");
        }
        assert!(sigma[3..].iter().all(|v| *v == 0.0));
    }
}

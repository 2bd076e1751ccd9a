//! Continuum stress on a cell: the Newtonian-like granular stress of the two-fluid
//! models (paper eqs 4-9): σ = −P I + λ tr D I + 2 μ D. Shared by every continuum backend,
//! so a stress discrepancy never comes from two formulas.

/// The strain-rate tensor D = (∇v + ∇vᵀ)/2 of a velocity gradient `grad[3i+j] = ∂v_j/∂x_i`
/// (row-major, 1/s).
pub fn strain_tensor(grad: &[f64; 9]) -> [f64; 9] {
    let mut d = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            d[3 * i + j] = 0.5 * (grad[3 * i + j] + grad[3 * j + i]);
        }
    }
    d
}

/// σ = −P I + λ tr D I + 2 μ D (Pa) with its pressure and γ̇ = √(2 S:S), in
/// `STRESS_FIELDS` order, from a pressure (Pa), the second coefficient λ and shear
/// viscosity μ (Pa s) and the strain rate D (1/s, row-major).
pub fn total_stress(p: f64, lambda: f64, mu: f64, d: &[f64; 9]) -> [f64; 8] {
    let tr = d[0] + d[4] + d[8];
    let iso = -p + lambda * tr;
    let mu2 = 2.0 * mu;
    let dd: f64 = d.iter().map(|x| x * x).sum();
    [
        iso + mu2 * d[0],
        iso + mu2 * d[4],
        iso + mu2 * d[8],
        mu2 * d[1],
        mu2 * d[2],
        mu2 * d[5],
        p,
        (2.0 * (dd - tr * tr / 3.0).max(0.0)).sqrt(),
    ]
}

//! The mean strain rate of a binned velocity field, its second invariant I_2D (paper eqs
//! 2-3) and the nondimensional shear rate k* (eq 1): the local state that places a bin of
//! the silo on the regime map (section 2.4, Figure 6) and feeds the a-priori closures.
//!
//! Conventions, stated because the paper leaves them open:
//! * The strain-rate tensor is γ̇_ij = ∂u_i/∂x_j + ∂u_j/∂x_i (engineering shear), so that a
//!   simple shear u_x = γ̇ z has γ̇_xz = γ̇_zx = γ̇ and −I_2D = γ̇²: the shear rate of the
//!   homogeneous-shear runs that define the regime map.
//! * Eq 1 as printed, k* = k_n / (ρ_s d³ I_2D²), is not dimensionless (I_2D is a rate
//!   squared); we read it as k* = k_n / (ρ_s d³ γ̇²) with γ̇ = √|I_2D|, which is the
//!   definition the paper gives in section 2.4 and eq 26 for homogeneous shear.
//! * Gradients: central differences between neighbouring bins of the midplane grid in x
//!   and z (one-sided at the grid's edge), and between the slabs either side of the midplane
//!   in y; NaN where a bin the difference needs is empty.
//!
//! Units: the caller's (reduced: rates in sqrt(g/d)).

use super::fields::SlabField;
use super::particle_stress::Sym6;

/// Per bin of the midplane grid: γ̇ (`Sym6`: xx, yy, zz, xy, xz, yz), I_2D (eq 3) and the
/// shear rate √|I_2D|.
#[derive(Clone, Debug, PartialEq)]
pub struct StrainRateField {
    pub rate: Vec<Sym6>,
    pub i2d: Vec<f64>,
    pub shear_rate: Vec<f64>,
}

/// Eq 3 (equal to eq 2 for any tensor): the sum of the principal 2×2 minors of γ̇.
pub fn second_invariant(g: &Sym6) -> f64 {
    let [xx, yy, zz, xy, xz, yz] = *g;
    (xx * yy + yy * zz + xx * zz) - (xy * xy + xz * xz + yz * yz)
}

/// Eq 1 read as k* = k_n / (ρ_s d³ γ̇²) (see the module docs); ∞ where γ̇ = 0.
pub fn k_star(kn: f64, rho_s: f64, d: f64, shear_rate: f64) -> f64 {
    kn / (rho_s * d.powi(3) * shear_rate * shear_rate)
}

/// The shear rate of a given k* (the inverse of [`k_star`]).
pub fn shear_rate_of_k_star(kn: f64, rho_s: f64, d: f64, k_star: f64) -> f64 {
    (kn / (rho_s * d.powi(3) * k_star)).sqrt()
}

/// The strain-rate field of `mid` (the midplane slab) with `below` and `above`, the slabs
/// of the same x-z grid centred `dy` below and above it.
pub fn strain_rate(
    mid: &SlabField,
    below: &SlabField,
    above: &SlabField,
    dy: f64,
) -> StrainRateField {
    let g = mid.grid;
    let (nx, nz) = (g.nx, g.nz);
    let at = |f: &SlabField, i: usize, k: usize| f.vel[k * nx + i];
    // ∂u/∂x_axis at bin (i, k), one component triple
    let diff = |f: &SlabField, i0: usize, k0: usize, i1: usize, k1: usize, h: f64| {
        let (a, b) = (at(f, i0, k0), at(f, i1, k1));
        [(b[0] - a[0]) / h, (b[1] - a[1]) / h, (b[2] - a[2]) / h]
    };
    let span = |i: usize, n: usize| -> (usize, usize, f64) {
        if n < 2 {
            (i, i, f64::NAN)
        } else if i == 0 {
            (0, 1, 1.0)
        } else if i == n - 1 {
            (n - 2, n - 1, 1.0)
        } else {
            (i - 1, i + 1, 2.0)
        }
    };
    let mut rate = Vec::with_capacity(nx * nz);
    for k in 0..nz {
        for i in 0..nx {
            let (i0, i1, sx) = span(i, nx);
            let (k0, k1, sz) = span(k, nz);
            let ddx = diff(mid, i0, k, i1, k, sx * g.dx);
            let ddz = diff(mid, i, k0, i, k1, sz * g.dz);
            let (vb, va) = (at(below, i, k), at(above, i, k));
            let ddy: [f64; 3] = std::array::from_fn(|c| (va[c] - vb[c]) / (2.0 * dy));
            // grad[a][b] = ∂u_a/∂x_b
            let grad = [
                [ddx[0], ddy[0], ddz[0]],
                [ddx[1], ddy[1], ddz[1]],
                [ddx[2], ddy[2], ddz[2]],
            ];
            let e = |a: usize, b: usize| grad[a][b] + grad[b][a];
            rate.push([e(0, 0), e(1, 1), e(2, 2), e(0, 1), e(0, 2), e(1, 2)]);
        }
    }
    let i2d: Vec<f64> = rate.iter().map(second_invariant).collect();
    let shear_rate = i2d.iter().map(|v| v.abs().sqrt()).collect();
    StrainRateField {
        rate,
        i2d,
        shear_rate,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::fields::SlabGrid;

    fn field(grid: SlabGrid, u: impl Fn(f64, f64, f64) -> [f64; 3], y: f64) -> SlabField {
        let xs = grid.x_centres();
        let zs = grid.z_centres();
        let mut vel = Vec::new();
        for z in &zs {
            for x in &xs {
                vel.push(u(*x, y, *z));
            }
        }
        SlabField {
            grid,
            frames: 1,
            solid_fraction: vec![0.6; vel.len()],
            vel,
        }
    }

    #[test]
    fn a_linear_field_gives_its_exact_strain_rate_and_invariants() {
        let grid = SlabGrid::covering((0.0, 10.0), 2.0, (0.0, 8.0), 2.0, (4.0, 6.0));
        // u = A x with A = [[0.1, 0.2, 0.3], [0.0, -0.4, 0.5], [0.6, 0.0, 0.2]]
        let a = [[0.1, 0.2, 0.3], [0.0, -0.4, 0.5], [0.6, 0.0, 0.2]];
        let u = |x: f64, y: f64, z: f64| {
            std::array::from_fn(|r| a[r][0] * x + a[r][1] * y + a[r][2] * z)
        };
        let s = strain_rate(
            &field(grid, u, 5.0),
            &field(grid, u, 3.0),
            &field(grid, u, 7.0),
            2.0,
        );
        let want = [0.2, -0.8, 0.4, 0.2, 0.9, 0.5];
        for r in &s.rate {
            for k in 0..6 {
                assert!((r[k] - want[k]).abs() < 1e-12, "{r:?}");
            }
        }
        let i2 = (0.2 * -0.8 + -0.8 * 0.4 + 0.2 * 0.4) - (0.04 + 0.81 + 0.25);
        assert!((s.i2d[0] - i2).abs() < 1e-12);
        // eq 2 equals eq 3: ½[(tr γ̇)² − tr(γ̇²)]
        let tr = want[0] + want[1] + want[2];
        let tr2 = want[0].powi(2)
            + want[1].powi(2)
            + want[2].powi(2)
            + 2.0 * (want[3].powi(2) + want[4].powi(2) + want[5].powi(2));
        assert!((0.5 * (tr * tr - tr2) - i2).abs() < 1e-12);
    }

    #[test]
    fn simple_shear_has_shear_rate_gamma_and_k_star_of_eq_26() {
        let grid = SlabGrid::covering((0.0, 10.0), 2.0, (0.0, 8.0), 2.0, (4.0, 6.0));
        let gamma = 0.3;
        let u = |_x: f64, _y: f64, z: f64| [gamma * z, 0.0, 0.0];
        let s = strain_rate(
            &field(grid, u, 5.0),
            &field(grid, u, 3.0),
            &field(grid, u, 7.0),
            2.0,
        );
        assert!(s.shear_rate.iter().all(|g| (g - gamma).abs() < 1e-12));
        let rho = 6.0 / std::f64::consts::PI;
        let k = k_star(2e5, rho, 1.0, s.shear_rate[0]);
        assert!((k - 2e5 / (rho * gamma * gamma)).abs() < 1e-6 * k);
    }
}

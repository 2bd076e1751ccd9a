//! `cargo bench --bench linsolve`: one conjugate-gradient solve of the two kinds of system
//! the two-fluid solver builds, on the paper silo's grid (15 × 15 × 36 cells), with each
//! preconditioner: iterations, microseconds per solve and per iteration.
//! - "pressure": a 7-point diffusion operator with a small diagonal (the solids-pressure
//!   correction in the packed bed, where dP/dν is large: V/(dt k) ≪ Σ couplings);
//! - "momentum": the same operator with a diagonal of the size of the couplings (inertia).
use silo_verify::tfm::linsolve::{Preconditioner, Stencil, Tolerance, solve};
use std::time::Instant;

fn system(n: [usize; 3], diagonal: f64) -> Stencil {
    let cells = n[0] * n[1] * n[2];
    let id = |i: usize, j: usize, k: usize| i + n[0] * (j + n[1] * k);
    let mut a = Stencil::banded(cells, &[1, n[0], n[0] * n[1]]);
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let c = id(i, j, k);
                // a smooth variation of the coefficients, as between a dense and a loose bed
                a.diag[c] += diagonal * (1.0 + 0.5 * ((i + 2 * j + 3 * k) as f64).sin());
                if i + 1 < n[0] {
                    a.couple(c, id(i + 1, j, k), 1.0 + 0.3 * (k as f64 / n[2] as f64));
                }
                if j + 1 < n[1] {
                    a.couple(c, id(i, j + 1, k), 1.0);
                }
                if k + 1 < n[2] {
                    a.couple(c, id(i, j, k + 1), 0.8);
                }
            }
        }
    }
    a
}

fn main() {
    let n = [15, 15, 36];
    let cells = n[0] * n[1] * n[2];
    let b: Vec<f64> = (0..cells)
        .map(|c| ((c * 7919) % 101) as f64 - 50.0)
        .collect();
    for (kind, diagonal, tol) in [("pressure", 1e-3, 1e-8), ("momentum", 1.0, 1e-7)] {
        let a = system(n, diagonal);
        for pre in [Preconditioner::Jacobi, Preconditioner::Dic] {
            let tol = Tolerance {
                relative: tol,
                absolute: 0.0,
                max_iter: 100_000,
            };
            let mut x = vec![0.0; cells];
            let s = solve(&a, &b, &mut x, tol, pre);
            let reps = (200_000 / s.iterations.max(1)).clamp(3, 2000);
            let t = Instant::now();
            for _ in 0..reps {
                x.iter_mut().for_each(|v| *v = 0.0);
                solve(&a, &b, &mut x, tol, pre);
            }
            let us = t.elapsed().as_secs_f64() * 1e6 / reps as f64;
            println!(
                "linsolve/{kind}/{pre:?}: {} iterations, {us:.0} us per solve, {:.2} us per iteration ({cells} cells)",
                s.iterations,
                us / s.iterations.max(1) as f64
            );
        }
    }
}

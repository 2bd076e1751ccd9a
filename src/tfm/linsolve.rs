//! Jacobi-preconditioned conjugate gradients on a matrix-free 7-point stencil.
//!
//! Every system the TFM solver builds (momentum components with implicit viscous terms,
//! the solids-pressure correction, the granular-energy diffusion) is symmetric positive
//! definite with at most six neighbours per row, re-assembled every step. Storing it as
//! fixed-width rows avoids building a general sparse matrix each step. A general sparse
//! crate (faer) was not benchmarked against this; see the README.

/// A symmetric matrix with at most six off-diagonal entries per row.
#[derive(Clone, Debug, Default)]
pub struct Stencil {
    pub diag: Vec<f64>,
    /// Neighbour index per slot; an unused slot points at its own row with value 0, so the
    /// product needs no branch.
    pub nbr: Vec<[u32; 6]>,
    /// Off-diagonal value A[row][nbr] per slot (negative for diffusion operators).
    pub off: Vec<[f64; 6]>,
    /// Used slots per row.
    used: Vec<u8>,
}

impl Stencil {
    pub fn new(n: usize) -> Self {
        assert!(
            n < u32::MAX as usize,
            "stencil too large for 32-bit indices"
        );
        Stencil {
            diag: vec![0.0; n],
            nbr: (0..n).map(|r| [r as u32; 6]).collect(),
            off: vec![[0.0; 6]; n],
            used: vec![0; n],
        }
    }
    pub fn len(&self) -> usize {
        self.diag.len()
    }
    pub fn is_empty(&self) -> bool {
        self.diag.is_empty()
    }
    /// Adds a symmetric coupling `c (x_a − x_b)` to row a and `c (x_b − x_a)` to row b.
    pub fn couple(&mut self, a: usize, b: usize, c: f64) {
        self.diag[a] += c;
        self.diag[b] += c;
        self.add_off(a, b, -c);
        self.add_off(b, a, -c);
    }
    fn add_off(&mut self, row: usize, col: usize, v: f64) {
        let used = self.used[row] as usize;
        for s in 0..used {
            if self.nbr[row][s] as usize == col {
                self.off[row][s] += v;
                return;
            }
        }
        assert!(used < 6, "stencil row {row} has more than six neighbours");
        self.nbr[row][used] = col as u32;
        self.off[row][used] = v;
        self.used[row] += 1;
    }
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        for (r, yr) in y.iter_mut().enumerate() {
            let (nb, off) = (&self.nbr[r], &self.off[r]);
            let mut s = self.diag[r] * x[r];
            for k in 0..6 {
                s += off[k] * x[nb[k] as usize];
            }
            *yr = s;
        }
    }
}

/// Outcome of a solve.
#[derive(Clone, Copy, Debug)]
pub struct SolveStats {
    pub iterations: usize,
    pub relative_residual: f64,
    pub converged: bool,
}

/// Solves A x = b from the initial guess in `x`, to ‖r‖ ≤ tol ‖b‖ (or absolute `atol`).
pub fn pcg(
    a: &Stencil,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    atol: f64,
    max_iter: usize,
) -> SolveStats {
    let n = a.len();
    let mut r = vec![0.0; n];
    a.apply(x, &mut r);
    for i in 0..n {
        r[i] = b[i] - r[i];
    }
    let bnorm = b.iter().map(|v| v * v).sum::<f64>().sqrt();
    let target = (tol * bnorm).max(atol);
    let inv_d: Vec<f64> = a
        .diag
        .iter()
        .map(|&d| if d != 0.0 { 1.0 / d } else { 1.0 })
        .collect();
    let mut z: Vec<f64> = r.iter().zip(&inv_d).map(|(r, d)| r * d).collect();
    let mut p = z.clone();
    let mut rz: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
    let mut q = vec![0.0; n];
    let mut rnorm = r.iter().map(|v| v * v).sum::<f64>().sqrt();
    let mut it = 0;
    while rnorm > target && it < max_iter {
        a.apply(&p, &mut q);
        let pq: f64 = p.iter().zip(&q).map(|(a, b)| a * b).sum();
        if pq <= 0.0 || !pq.is_finite() {
            break;
        }
        let alpha = rz / pq;
        let (mut rr, mut rz_new) = (0.0, 0.0);
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * q[i];
            z[i] = r[i] * inv_d[i];
            rr += r[i] * r[i];
            rz_new += r[i] * z[i];
        }
        rnorm = rr.sqrt();
        let beta = rz_new / rz;
        rz = rz_new;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
        it += 1;
    }
    SolveStats {
        iterations: it,
        relative_residual: if bnorm > 0.0 { rnorm / bnorm } else { rnorm },
        converged: rnorm <= target,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_1d_poisson_problem() {
        // −x'' + x = 1 with Dirichlet ends folded into the diagonal.
        let n = 50;
        let mut a = Stencil::new(n);
        for i in 0..n {
            a.diag[i] += 1.0;
        }
        for i in 0..n - 1 {
            a.couple(i, i + 1, 10.0);
        }
        let b = vec![1.0; n];
        let mut x = vec![0.0; n];
        let s = pcg(&a, &b, &mut x, 1e-12, 0.0, 500);
        assert!(s.converged);
        let mut y = vec![0.0; n];
        a.apply(&x, &mut y);
        for i in 0..n {
            assert!((y[i] - 1.0).abs() < 1e-9);
        }
    }
}

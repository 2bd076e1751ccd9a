//! Preconditioned conjugate gradients on banded 7-point stencils.
//!
//! Every system the TFM solver builds (momentum components with implicit viscous terms,
//! the solids-pressure correction, the granular-energy diffusion) is symmetric positive
//! definite with at most six neighbours per row, re-assembled every step. Storing it as
//! bands at the grid's strides avoids building a general sparse matrix each step. Two
//! preconditioners: Jacobi (the default), and the diagonal incomplete Cholesky
//! factorisation (DIC, the zero-fill IC(0) of a 7-point stencil, whose factor differs from
//! A only on the diagonal; OpenFOAM's `DIC`, Meijerink & van der Vorst 1977). A general
//! sparse crate (faer) was not adopted: its symbolic factorisation would have to be redone
//! whenever the set of occupied cells changes, which is most steps during a discharge; see
//! the README. A Jacobi solve iterates only over the rows it can change (the range outside
//! which every row has zero residual and no coupling: a silo's empty headspace), with the
//! same bits as over all rows. The solves are compiled for baseline x86-64 and for AVX2
//! and the build is chosen at run time ([`pcg_with`]): the same bits either way.
//! `cargo bench --bench linsolve` times both preconditioners.

use super::vector_isa_detected;

/// A symmetric matrix, stored as bands at fixed offsets (the strides of a structured grid:
/// A[i][i + s] for s in `strides`, at `band[k][i]`) plus a list of any other couplings
/// (periodic links). Which band a coupling lands in is pure algebra (its column minus its
/// row), so the storage is exact for any matrix; the bands make the product a few
/// contiguous, vectorisable passes with no index arrays.
#[derive(Clone, Debug, Default)]
pub struct Stencil {
    pub diag: Vec<f64>,
    strides: Vec<usize>,
    band: Vec<Vec<f64>>,
    /// Couplings off the bands: (row, column, value) with row < column, each standing for
    /// A[row][column] and A[column][row].
    extra: Vec<(u32, u32, f64)>,
}

impl Stencil {
    /// An n × n matrix with every coupling in the off-band list (small or unstructured
    /// systems).
    pub fn new(n: usize) -> Self {
        Stencil::banded(n, &[])
    }

    /// An n × n matrix with bands at the given offsets (for the unknowns of a structured
    /// grid numbered i + n0 (j + n1 k): 1, n0 and n0 n1).
    pub fn banded(n: usize, strides: &[usize]) -> Self {
        assert!(
            n < u32::MAX as usize,
            "stencil too large for 32-bit indices"
        );
        let mut uniq: Vec<usize> = strides
            .iter()
            .copied()
            .filter(|&s| s > 0 && s < n)
            .collect();
        uniq.sort_unstable();
        uniq.dedup();
        Stencil {
            diag: vec![0.0; n],
            band: vec![vec![0.0; n]; uniq.len()],
            strides: uniq,
            extra: Vec::new(),
        }
    }
    /// Zeroes every coupling off the diagonal (bands and the off-band list), keeping the
    /// allocation: a system re-assembled on the same pattern.
    pub fn clear_off_diagonal(&mut self) {
        for b in &mut self.band {
            b.fill(0.0);
        }
        self.extra.clear();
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
    }
    /// Where A[a][b] (= A[b][a]) is stored if it lies on a band: (band, row of its upper
    /// entry); None for a coupling off the bands or of a row with itself.
    pub fn band_slot(&self, a: usize, b: usize) -> Option<(usize, usize)> {
        let (lo, hi) = (a.min(b), a.max(b));
        let k = self.strides.iter().position(|&s| s == hi - lo)?;
        (hi < self.len()).then_some((k, lo))
    }

    /// Makes the symmetric coupling of rows a and b, stored at `slot` (their
    /// [`Self::band_slot`]), `c (x_a − x_b)` if c > 0 and nothing otherwise: the off-diagonal
    /// entry is set to −c (or 0), c added to both diagonals. On a matrix whose slot holds 0
    /// this is [`Self::couple`] to the bit (0 + (−c) = −c); a caller that sets each slot once
    /// per assembly can skip [`Self::clear_off_diagonal`].
    pub fn set_band_coupling(&mut self, (k, lo): (usize, usize), a: usize, b: usize, c: f64) {
        if c > 0.0 {
            self.diag[a] += c;
            self.diag[b] += c;
            self.band[k][lo] = -c;
        } else {
            self.band[k][lo] = 0.0;
        }
    }

    /// Adds v to A[a][b] and A[b][a].
    fn add_off(&mut self, a: usize, b: usize, v: f64) {
        let n = self.len();
        assert!(
            a < n && b < n,
            "stencil coupling ({a}, {b}) outside the matrix"
        );
        assert!(a != b, "stencil coupling of row {a} with itself");
        let (lo, hi) = (a.min(b), a.max(b));
        match self.strides.iter().position(|&s| s == hi - lo) {
            Some(k) => self.band[k][lo] += v,
            None => self.extra.push((lo as u32, hi as u32, v)),
        }
    }

    /// y = A x.
    #[inline(always)]
    pub fn apply(&self, x: &[f64], y: &mut [f64]) {
        let n = self.len();
        assert!(
            x.len() == n && y.len() == n,
            "stencil apply: vector lengths differ"
        );
        match self.strides[..] {
            [_, _, s2] if n > 2 * s2 => {
                // rows with all six band neighbours in one pass over contiguous streams
                // (one read of y's row instead of seven); the first and last s2 rows band
                // by band
                self.rows_by_band(x, y, 0..s2);
                self.interior_rows(x, y, s2..n - s2);
                self.rows_by_band(x, y, n - s2..n);
            }
            _ => self.rows_by_band(x, y, 0..n),
        }
        for &(lo, hi, v) in &self.extra {
            let (lo, hi) = (lo as usize, hi as usize);
            y[lo] += v * x[hi];
            y[hi] += v * x[lo];
        }
    }

    /// y[i] = (A x)[i] for the rows in `rows` only, with the arithmetic of [`Self::apply`]
    /// row by row (so the same bits); no off-band couplings (callers check `extra` is
    /// empty).
    #[inline(always)]
    fn apply_rows(&self, x: &[f64], y: &mut [f64], rows: std::ops::Range<usize>) {
        let n = self.len();
        assert!(
            self.extra.is_empty() && rows.end <= n,
            "apply_rows: off-band couplings or rows past the matrix"
        );
        match self.strides[..] {
            [_, _, s2] if n > 2 * s2 => {
                // band by band below s2 and from n − s2 up, as in `apply`
                let f0 = rows.start.max(s2).min(rows.end);
                let f1 = rows.end.min(n - s2).max(f0);
                self.rows_by_band(x, y, rows.start..f0);
                self.interior_rows(x, y, f0..f1);
                self.rows_by_band(x, y, f1..rows.end);
            }
            _ => self.rows_by_band(x, y, rows),
        }
    }

    /// y[i] = (A x)[i] for rows `rows` of a three-band matrix, every one with all six band
    /// neighbours (s2 ≤ i < n − s2): one pass over contiguous streams that the compiler
    /// vectorises.
    #[inline(always)]
    fn interior_rows(&self, x: &[f64], y: &mut [f64], rows: std::ops::Range<usize>) {
        let [s0, s1, s2] = self.strides[..] else {
            unreachable!("interior_rows needs three bands")
        };
        let (lo, hi) = (rows.start, rows.end);
        if lo >= hi {
            return;
        }
        assert!(
            lo >= s2 && hi + s2 <= self.len(),
            "interior_rows: rows without six neighbours"
        );
        let (b0, b1, b2) = (&self.band[0], &self.band[1], &self.band[2]);
        let yy = &mut y[lo..hi];
        let d = &self.diag[lo..hi];
        let xc = &x[lo..hi];
        let (u0, l0) = (&b0[lo..hi], &b0[lo - s0..hi - s0]);
        let (u1, l1) = (&b1[lo..hi], &b1[lo - s1..hi - s1]);
        let (u2, l2) = (&b2[lo..hi], &b2[lo - s2..hi - s2]);
        let (xp0, xm0) = (&x[lo + s0..hi + s0], &x[lo - s0..hi - s0]);
        let (xp1, xm1) = (&x[lo + s1..hi + s1], &x[lo - s1..hi - s1]);
        let (xp2, xm2) = (&x[lo + s2..hi + s2], &x[lo - s2..hi - s2]);
        for i in 0..hi - lo {
            yy[i] = d[i] * xc[i]
                + u0[i] * xp0[i]
                + l0[i] * xm0[i]
                + u1[i] * xp1[i]
                + l1[i] * xm1[i]
                + u2[i] * xp2[i]
                + l2[i] * xm2[i];
        }
    }

    /// Whether row i couples to any other row (a non-zero band entry in its row or column).
    fn row_is_coupled(&self, i: usize) -> bool {
        let n = self.len();
        self.strides
            .iter()
            .zip(&self.band)
            .any(|(&s, b)| (i + s < n && b[i] != 0.0) || (i >= s && b[i - s] != 0.0))
    }

    /// The rows a conjugate-gradient solve from residual `r` can change: every row outside
    /// the returned range has r = 0 and no coupling, so its r, z, p, q stay exactly zero
    /// and its x unchanged. The range's ends are rounded out to multiples of [`LANES`] (or
    /// to n), so that each dot product over it adds the same non-zero terms in the same
    /// lanes as one over all rows (the same bits). All rows when there are off-band
    /// couplings (periodic links).
    fn active_rows(&self, r: &[f64]) -> std::ops::Range<usize> {
        let n = self.len();
        if !self.extra.is_empty() {
            return 0..n;
        }
        let active = |i: usize| r[i] != 0.0 || self.row_is_coupled(i);
        let Some(first) = (0..n).find(|&i| active(i)) else {
            return 0..0;
        };
        let last = (first..n).rev().find(|&i| active(i)).unwrap_or(first);
        let lo = first / LANES * LANES;
        let hi = (last + 1).div_ceil(LANES) * LANES;
        lo..if hi > n - n % LANES { n } else { hi }
    }

    /// y[i] = (A x)[i] over the diagonal and the bands (not the off-band couplings) for the
    /// rows in `rows`: y = D x, then each band's upper part (rows i < n − s) and lower part
    /// (rows i ≥ s) in turn, one contiguous pass each. Row by row this is the order of
    /// [`Self::interior_rows`] with the terms outside the matrix left out (the same bits
    /// where a row has all six).
    #[inline(always)]
    fn rows_by_band(&self, x: &[f64], y: &mut [f64], rows: std::ops::Range<usize>) {
        let n = self.len();
        let (lo, hi) = (rows.start, rows.end);
        if lo >= hi {
            return;
        }
        for ((y, d), x) in y[lo..hi].iter_mut().zip(&self.diag[lo..hi]).zip(&x[lo..hi]) {
            *y = d * x;
        }
        for (&s, band) in self.strides.iter().zip(&self.band) {
            // upper part: y[i] += A[i][i+s] x[i+s]
            let up = hi.min(n - s);
            if lo < up {
                let (b, xs) = (&band[lo..up], &x[lo + s..up + s]);
                for ((y, b), x) in y[lo..up].iter_mut().zip(b).zip(xs) {
                    *y += b * x;
                }
            }
            // lower part: y[i] += A[i][i−s] x[i−s]
            let down = lo.max(s);
            if down < hi {
                let (b, xs) = (&band[down - s..hi - s], &x[down - s..hi - s]);
                for ((y, b), x) in y[down..hi].iter_mut().zip(b).zip(xs) {
                    *y += b * x;
                }
            }
        }
    }

    /// q = A p; returns p·q.
    #[inline(always)]
    pub fn apply_dot(&self, p: &[f64], q: &mut [f64]) -> f64 {
        self.apply(p, q);
        dot(p, q)
    }

    /// Each row's strictly lower and upper neighbours (column, value), non-zero only,
    /// natural order: the rows the DIC factor is built from.
    fn triangles(&self) -> (Triangle, Triangle) {
        let n = self.len();
        let (mut nlo, mut nup) = (vec![0u32; n + 1], vec![0u32; n + 1]);
        let each = |f: &mut dyn FnMut(usize, usize, f64)| {
            for (&s, band) in self.strides.iter().zip(&self.band) {
                for (i, &v) in band[..n - s].iter().enumerate() {
                    if v != 0.0 {
                        f(i, i + s, v);
                    }
                }
            }
            for &(lo, hi, v) in &self.extra {
                f(lo as usize, hi as usize, v);
            }
        };
        each(&mut |lo, hi, _| {
            nup[lo + 1] += 1;
            nlo[hi + 1] += 1;
        });
        for i in 0..n {
            nlo[i + 1] += nlo[i];
            nup[i + 1] += nup[i];
        }
        let mut lower = Triangle {
            col: vec![0; nlo[n] as usize],
            val: vec![0.0; nlo[n] as usize],
            start: nlo.clone(),
        };
        let mut upper = Triangle {
            col: vec![0; nup[n] as usize],
            val: vec![0.0; nup[n] as usize],
            start: nup.clone(),
        };
        let (mut plo, mut pup) = (nlo, nup);
        each(&mut |lo, hi, v| {
            let k = pup[lo] as usize;
            upper.col[k] = hi as u32;
            upper.val[k] = v;
            pup[lo] += 1;
            let k = plo[hi] as usize;
            lower.col[k] = lo as u32;
            lower.val[k] = v;
            plo[hi] += 1;
        });
        (lower, upper)
    }

    /// The DIC factor of A into `f`: 1/D with D_i = A_ii − Σ_{j<i} A_ij² / D_j over the
    /// row's lower neighbours, and A's strictly lower and upper parts as compact rows in
    /// sweep order. A non-positive pivot (A not positive definite enough for IC(0)) falls
    /// back to A_ii for that row.
    ///
    /// The rows are visited in level order (level = 1 + the highest level of the row's
    /// lower neighbours; on a structured grid the planes i + j + k = const): rows of one
    /// level do not depend on each other, so the processor overlaps them instead of
    /// waiting on the previous row, and every row still sees exactly the operands of the
    /// natural-order sweep (the same factor and the same z, to the last bit).
    fn dic_factor(&self, f: &mut Dic) {
        let n = self.len();
        let (lower, upper) = self.triangles();
        let mut level = vec![0u32; n];
        let mut levels = 0;
        for r in 0..n {
            let (a, b) = (lower.start[r] as usize, lower.start[r + 1] as usize);
            let l = lower.col[a..b]
                .iter()
                .map(|&j| level[j as usize] + 1)
                .max()
                .unwrap_or(0);
            level[r] = l;
            levels = levels.max(l as usize + 1);
        }
        // counting sort of the rows by level, natural order within a level
        let mut first = vec![0u32; levels + 1];
        for &l in &level {
            first[l as usize + 1] += 1;
        }
        for l in 0..levels {
            first[l + 1] += first[l];
        }
        f.order.clear();
        f.order.resize(n, 0);
        for r in 0..n {
            let l = level[r] as usize;
            f.order[first[l] as usize] = r as u32;
            first[l] += 1;
        }
        f.inv_d.clear();
        f.inv_d.resize(n, 0.0);
        for part in [&mut f.lower, &mut f.upper] {
            part.start.clear();
            part.start.push(0);
            part.col.clear();
            part.val.clear();
        }
        for &r in &f.order {
            let r = r as usize;
            let mut d = self.diag[r];
            let (a, b) = (lower.start[r] as usize, lower.start[r + 1] as usize);
            for (&j, &v) in lower.col[a..b].iter().zip(&lower.val[a..b]) {
                d -= v * v * f.inv_d[j as usize];
            }
            f.lower.col.extend_from_slice(&lower.col[a..b]);
            f.lower.val.extend_from_slice(&lower.val[a..b]);
            let (a, b) = (upper.start[r] as usize, upper.start[r + 1] as usize);
            f.upper.col.extend_from_slice(&upper.col[a..b]);
            f.upper.val.extend_from_slice(&upper.val[a..b]);
            f.lower.start.push(f.lower.col.len() as u32);
            f.upper.start.push(f.upper.col.len() as u32);
            if !(d > 0.0 && d.is_finite()) {
                d = self.diag[r];
            }
            f.inv_d[r] = if d != 0.0 { 1.0 / d } else { 1.0 };
        }
    }
}

/// Compressed rows of one triangle of a stencil (column indices < the matrix size).
#[derive(Clone, Debug, Default)]
struct Triangle {
    start: Vec<u32>,
    col: Vec<u32>,
    val: Vec<f64>,
}

impl Triangle {
    /// Σ_k val[k] z[col[k]] over row i.
    #[inline(always)]
    fn row_times(&self, i: usize, z: &[f64]) -> f64 {
        let (a, b) = (self.start[i] as usize, self.start[i + 1] as usize);
        let mut s = 0.0;
        for (&j, &v) in self.col[a..b].iter().zip(&self.val[a..b]) {
            s += v * z[j as usize];
        }
        s
    }
}

/// The diagonal incomplete Cholesky factor M = (D + L) D⁻¹ (D + Lᵀ), its triangles
/// stored row by row in the sweep order.
#[derive(Clone, Debug, Default)]
struct Dic {
    /// 1/D by row.
    inv_d: Vec<f64>,
    /// Rows in level order.
    order: Vec<u32>,
    /// Strictly lower and upper parts; row `pos` of each is row `order[pos]` of A.
    lower: Triangle,
    upper: Triangle,
}

impl Dic {
    /// z = M⁻¹ r: (D + L) w = r forward, then (D + Lᵀ) z = D w backward.
    fn solve(&self, r: &[f64], z: &mut [f64]) {
        for (pos, &i) in self.order.iter().enumerate() {
            let i = i as usize;
            z[i] = (r[i] - self.lower.row_times(pos, z)) * self.inv_d[i];
        }
        for (pos, &i) in self.order.iter().enumerate().rev() {
            let i = i as usize;
            z[i] -= self.upper.row_times(pos, z) * self.inv_d[i];
        }
    }
}

/// Lanes of the dot products: independent partial sums, so that a sum is not one chain of
/// dependent additions (4 cycles each) but eight that the processor runs side by side and
/// the compiler can keep in vector registers. The order is fixed: results are
/// deterministic, and differ from a left-to-right sum only in rounding.
const LANES: usize = 8;

/// a · b, in `LANES` partial sums.
#[inline(always)]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "dot: lengths differ");
    let mut acc = [0.0; LANES];
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..LANES {
            acc[l] += x[l] * y[l];
        }
    }
    let mut s = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    acc.iter().sum::<f64>() + s
}

/// x += α p and r −= α q; returns r·r afterwards.
#[inline(always)]
fn update_solution_and_residual(
    alpha: f64,
    p: &[f64],
    q: &[f64],
    x: &mut [f64],
    r: &mut [f64],
) -> f64 {
    let n = x.len();
    assert!(p.len() == n && q.len() == n && r.len() == n);
    for ((x, p), (r, q)) in x.iter_mut().zip(p).zip(r.iter_mut().zip(q)) {
        *x += alpha * p;
        *r -= alpha * q;
    }
    dot(r, r)
}

/// [`update_solution_and_residual`], then z = r / diag (Jacobi) and r·z, in one pass:
/// returns (r·r, r·z). Each sum in the lanes of [`dot`], element by element in its order, so
/// the same bits as the three passes.
#[inline(always)]
fn update_and_precondition(
    alpha: f64,
    (p, q, inv_d): (&[f64], &[f64], &[f64]),
    x: &mut [f64],
    r: &mut [f64],
    z: &mut [f64],
) -> (f64, f64) {
    let n = x.len();
    assert!(
        p.len() == n && q.len() == n && r.len() == n && z.len() == n && inv_d.len() == n,
        "update_and_precondition: vector lengths differ"
    );
    let (mut rr, mut rz) = ([0.0; LANES], [0.0; LANES]);
    let m = n - n % LANES;
    let chunks = x[..m]
        .chunks_exact_mut(LANES)
        .zip(r[..m].chunks_exact_mut(LANES))
        .zip(z[..m].chunks_exact_mut(LANES))
        .zip(p[..m].chunks_exact(LANES))
        .zip(q[..m].chunks_exact(LANES))
        .zip(inv_d[..m].chunks_exact(LANES));
    for (((((x, r), z), p), q), d) in chunks {
        for l in 0..LANES {
            x[l] += alpha * p[l];
            r[l] -= alpha * q[l];
            z[l] = r[l] * d[l];
            rr[l] += r[l] * r[l];
            rz[l] += r[l] * z[l];
        }
    }
    let (mut rr_tail, mut rz_tail) = (0.0, 0.0);
    for i in m..n {
        x[i] += alpha * p[i];
        r[i] -= alpha * q[i];
        z[i] = r[i] * inv_d[i];
        rr_tail += r[i] * r[i];
        rz_tail += r[i] * z[i];
    }
    (
        rr.iter().sum::<f64>() + rr_tail,
        rz.iter().sum::<f64>() + rz_tail,
    )
}

/// Outcome of a solve.
#[derive(Clone, Copy, Debug)]
pub struct SolveStats {
    pub iterations: usize,
    pub relative_residual: f64,
    pub converged: bool,
}

/// The preconditioner M ≈ A of a conjugate-gradient solve.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Preconditioner {
    /// M = diag(A).
    #[default]
    Jacobi,
    /// M = (D + L) D⁻¹ (D + Lᵀ) with D chosen so that diag(M) = diag(A) (zero-fill
    /// incomplete Cholesky; L the strictly lower part of A in row order).
    Dic,
}

/// Scratch vectors of a solve, kept between solves to avoid re-allocating them.
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    /// 1 / diag(A) (Jacobi).
    inv_d: Vec<f64>,
    dic: Dic,
}

impl Workspace {
    /// Sizes the vectors for n unknowns. Their old values are left: every one is written in
    /// full before it is read (r = b − A x, z = M⁻¹ r, p = z, q = A p, 1/D).
    fn resize(&mut self, n: usize) {
        for v in [
            &mut self.r,
            &mut self.z,
            &mut self.p,
            &mut self.q,
            &mut self.inv_d,
        ] {
            v.resize(n, 0.0);
        }
    }
}

/// Solves A x = b from the initial guess in `x`, to ‖r‖ ≤ tol ‖b‖ (or absolute `atol`),
/// Jacobi-preconditioned, with fresh scratch space.
pub fn pcg(
    a: &Stencil,
    b: &[f64],
    x: &mut [f64],
    tol: f64,
    atol: f64,
    max_iter: usize,
) -> SolveStats {
    let mut ws = Workspace::default();
    pcg_with(
        a,
        b,
        x,
        Tolerance {
            relative: tol,
            absolute: atol,
            max_iter,
        },
        Preconditioner::Jacobi,
        &mut ws,
    )
}

thread_local! {
    /// Each thread's scratch space for [`solve`].
    static WORKSPACE: std::cell::RefCell<Workspace> = std::cell::RefCell::new(Workspace::default());
}

/// [`pcg_with`] on this thread's kept scratch space.
pub fn solve(
    a: &Stencil,
    b: &[f64],
    x: &mut [f64],
    tol: Tolerance,
    pre: Preconditioner,
) -> SolveStats {
    WORKSPACE.with(|ws| pcg_with(a, b, x, tol, pre, &mut ws.borrow_mut()))
}

/// When a solve stops: ‖r‖ ≤ max(relative ‖b‖, absolute), or after `max_iter` iterations.
#[derive(Clone, Copy, Debug)]
pub struct Tolerance {
    pub relative: f64,
    pub absolute: f64,
    pub max_iter: usize,
}

/// Solves A x = b from the initial guess in `x` with the given preconditioner, using (and
/// keeping) the scratch space in `ws`. Compiled twice: for baseline x86-64 (SSE2, two
/// lanes) and with AVX2 (four lanes), chosen at run time ([`vector_isa_detected`]); the
/// same operations in the same order either way (no FMA: a fused multiply-add rounds
/// once), so the same bits (`tests::the_avx2_build_gives_the_bits_of_the_baseline_build`).
pub fn pcg_with(
    a: &Stencil,
    b: &[f64],
    x: &mut [f64],
    tol: Tolerance,
    pre: Preconditioner,
    ws: &mut Workspace,
) -> SolveStats {
    pcg_on(
        vector_isa_detected(),
        Pcg {
            a,
            b,
            x,
            tol,
            pre,
            ws,
        },
    )
}

/// The arguments of one [`pcg_with`] solve, handed to the build that runs it.
struct Pcg<'a> {
    a: &'a Stencil,
    b: &'a [f64],
    x: &'a mut [f64],
    tol: Tolerance,
    pre: Preconditioner,
    ws: &'a mut Workspace,
}

/// The solve in its AVX2 build when `vector_isa` (and the CPU has AVX2), else the
/// baseline one.
fn pcg_on(vector_isa: bool, solve: Pcg) -> SolveStats {
    #[cfg(target_arch = "x86_64")]
    if vector_isa && vector_isa_detected() {
        // SAFETY: the CPU has AVX2 (and so AVX), the features `pcg_avx2` is built for
        return unsafe { pcg_avx2(solve) };
    }
    let _ = vector_isa;
    pcg_body(solve)
}

/// [`pcg_body`] built for AVX2. On the paper's S&S silo the conjugate gradients were 48 %
/// of the instructions (callgrind, its first 0.08 s), in two-lane SSE2 loops.
///
/// # Safety
/// The CPU must have AVX2 ([`vector_isa_detected`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2")]
unsafe fn pcg_avx2(solve: Pcg) -> SolveStats {
    pcg_body(solve)
}

/// The conjugate-gradient iterations of [`pcg_with`], inlined into each of its builds.
#[inline(always)]
fn pcg_body(
    Pcg {
        a,
        b,
        x,
        tol,
        pre,
        ws,
    }: Pcg,
) -> SolveStats {
    let n = a.len();
    assert!(
        b.len() == n && x.len() == n,
        "pcg: vector lengths differ from the matrix"
    );
    ws.resize(n);
    match pre {
        Preconditioner::Jacobi => {
            for (d, &ad) in ws.inv_d.iter_mut().zip(&a.diag) {
                *d = if ad != 0.0 { 1.0 / ad } else { 1.0 };
            }
        }
        Preconditioner::Dic => a.dic_factor(&mut ws.dic),
    }
    let Workspace {
        r,
        z,
        p,
        q,
        inv_d,
        dic,
    } = ws;
    a.apply(x, r);
    for (r, b) in r.iter_mut().zip(b) {
        *r = b - *r;
    }
    let bnorm = dot(b, b).sqrt();
    let target = (tol.relative * bnorm).max(tol.absolute);
    let precondition = |r: &[f64], z: &mut [f64]| match pre {
        Preconditioner::Jacobi => {
            for ((z, r), d) in z.iter_mut().zip(r).zip(inv_d.iter()) {
                *z = r * d;
            }
        }
        Preconditioner::Dic => dic.solve(r, z),
    };
    precondition(r, z);
    p.copy_from_slice(z);
    let mut rz = dot(r, z);
    let mut rnorm = dot(r, r).sqrt();
    let mut it = 0;
    if pre == Preconditioner::Jacobi && a.extra.is_empty() {
        // the rows the solve can change (the silo's empty headspace has none): the same
        // iterations on them alone, bit for bit (periodic links: all rows, below)
        let w = a.active_rows(r);
        let (x, r, z, p, q, inv_d) = (
            &mut x[w.clone()],
            &mut r[w.clone()],
            &mut z[w.clone()],
            &mut p[..],
            &mut q[..],
            &inv_d[w.clone()],
        );
        while rnorm > target && it < tol.max_iter {
            a.apply_rows(p, q, w.clone());
            let pq = dot(&p[w.clone()], &q[w.clone()]);
            if pq <= 0.0 || !pq.is_finite() {
                break;
            }
            let alpha = rz / pq;
            let (rr, rz_new) =
                update_and_precondition(alpha, (&p[w.clone()], &q[w.clone()], inv_d), x, r, z);
            rnorm = rr.sqrt();
            let beta = rz_new / rz;
            rz = rz_new;
            for (p, z) in p[w.clone()].iter_mut().zip(z.iter()) {
                *p = z + beta * *p;
            }
            it += 1;
        }
        return SolveStats {
            iterations: it,
            relative_residual: if bnorm > 0.0 { rnorm / bnorm } else { rnorm },
            converged: rnorm <= target,
        };
    }
    while rnorm > target && it < tol.max_iter {
        let pq = a.apply_dot(p, q);
        if pq <= 0.0 || !pq.is_finite() {
            break;
        }
        let alpha = rz / pq;
        rnorm = update_solution_and_residual(alpha, p, q, x, r).sqrt();
        precondition(r, z);
        let rz_new = dot(r, z);
        let beta = rz_new / rz;
        rz = rz_new;
        for (p, z) in p.iter_mut().zip(z.iter()) {
            *p = z + beta * *p;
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

    /// A 6 × 5 × 9 grid operator whose top planes are decoupled fixed rows (diagonal 1,
    /// right-hand side = initial value, as the momentum systems' empty faces): the solve on
    /// the active rows only must give the bits and the iterations of the solve over all.
    #[test]
    fn a_solve_on_the_active_rows_gives_the_bits_of_the_solve_over_all_rows() {
        let n = [6, 5, 9];
        let cells = n[0] * n[1] * n[2];
        let id = |i: usize, j: usize, k: usize| i + n[0] * (j + n[1] * k);
        let build = |full_path: bool| {
            let mut a = Stencil::banded(cells, &[1, n[0], n[0] * n[1]]);
            let (mut b, mut x) = (vec![0.0; cells], vec![0.0; cells]);
            for k in 0..n[2] {
                for j in 0..n[1] {
                    for i in 0..n[0] {
                        let c = id(i, j, k);
                        if k >= 6 {
                            a.diag[c] = 1.0;
                            b[c] = 0.3 + 0.01 * c as f64;
                            x[c] = b[c];
                            continue;
                        }
                        a.diag[c] += 0.05 * (1 + (c % 5)) as f64;
                        b[c] = (c % 11) as f64 - 4.0;
                        if i + 1 < n[0] {
                            a.couple(c, id(i + 1, j, k), 1.0 + 0.1 * k as f64);
                        }
                        if j + 1 < n[1] {
                            a.couple(c, id(i, j + 1, k), 2.0 + 0.1 * k as f64);
                        }
                        if k + 1 < 6 {
                            a.couple(c, id(i, j, k + 1), 0.5);
                        }
                    }
                }
            }
            if full_path {
                // a zero off-band link sends the solve down the all-rows path
                a.couple(0, 2, 0.0);
            }
            (a, b, x)
        };
        let r_of = |a: &Stencil, b: &[f64], x: &[f64]| {
            let mut r = vec![0.0; cells];
            a.apply(x, &mut r);
            r.iter().zip(b).map(|(ax, b)| b - ax).collect::<Vec<_>>()
        };
        let (a, b, mut x) = build(false);
        let w = a.active_rows(&r_of(&a, &b, &x));
        assert_eq!(
            w,
            0..184,
            "rows 0..180 active, rounded up to a multiple of 8"
        );
        let (a_all, b_all, mut x_all) = build(true);
        assert_eq!(a_all.active_rows(&r_of(&a_all, &b_all, &x_all)), 0..cells);
        let tol = Tolerance {
            relative: 1e-10,
            absolute: 0.0,
            max_iter: 500,
        };
        let s = solve(&a, &b, &mut x, tol, Preconditioner::Jacobi);
        let s_all = solve(&a_all, &b_all, &mut x_all, tol, Preconditioner::Jacobi);
        assert!(s.converged && s.iterations > 10);
        assert_eq!(s.iterations, s_all.iterations);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&x), bits(&x_all));
        assert!(
            (180..cells).all(|c| x[c] == b[c]),
            "fixed rows keep their values"
        );
    }

    /// A 3D grid operator with a periodic link along x (off the bands), a varying
    /// diagonal and varying couplings, stored banded and unbanded.
    fn periodic_box(n: [usize; 3], banded: bool) -> Stencil {
        let cells = n[0] * n[1] * n[2];
        let id = |i: usize, j: usize, k: usize| i + n[0] * (j + n[1] * k);
        let mut a = if banded {
            Stencil::banded(cells, &[1, n[0], n[0] * n[1]])
        } else {
            Stencil::new(cells)
        };
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let c = id(i, j, k);
                    a.diag[c] += 0.01 * (1 + (c % 7)) as f64;
                    a.couple(c, id((i + 1) % n[0], j, k), 1.0 + 0.1 * j as f64);
                    if j + 1 < n[1] {
                        a.couple(c, id(i, j + 1, k), 2.0);
                    }
                    if k + 1 < n[2] {
                        a.couple(c, id(i, j, k + 1), 0.5 + 0.2 * i as f64);
                    }
                }
            }
        }
        a
    }

    /// A dense copy of A, by applying it to the unit vectors.
    fn dense(a: &Stencil) -> Vec<Vec<f64>> {
        let n = a.len();
        (0..n)
            .map(|c| {
                let mut e = vec![0.0; n];
                e[c] = 1.0;
                let mut col = vec![0.0; n];
                a.apply(&e, &mut col);
                col
            })
            .collect()
    }

    #[test]
    fn banded_and_unbanded_storage_are_the_same_matrix() {
        // 6 x 5 x 9 cells: more than 2 s2 rows, so the one-pass interior and the edge rows
        // are both used; the x-periodic link lands off the bands
        let n = [6, 5, 9];
        let (a, b) = (periodic_box(n, true), periodic_box(n, false));
        assert!(!a.extra.is_empty() && a.extra.len() < b.extra.len());
        let (da, db) = (dense(&a), dense(&b));
        for (ca, cb) in da.iter().zip(&db) {
            for (x, y) in ca.iter().zip(cb) {
                assert!((x - y).abs() <= 1e-14 * x.abs().max(1.0), "{x} != {y}");
            }
        }
        // symmetric
        for i in 0..a.len() {
            for j in 0..a.len() {
                assert!((da[i][j] - da[j][i]).abs() < 1e-14);
            }
        }
    }

    /// A 7 × 6 × 11 grid's Jacobi-dominant stencil (odd sizes: every loop has a tail),
    /// its top two layers uncoupled with zero right-hand side (a silo's empty headspace:
    /// the active-row window), with or without periodic links in x.
    fn uneven_system(periodic: bool) -> (Stencil, Vec<f64>) {
        let n = [7, 6, 11];
        let cells = n[0] * n[1] * n[2];
        let id = |i: usize, j: usize, k: usize| i + n[0] * (j + n[1] * k);
        let mut a = Stencil::banded(cells, &[1, n[0], n[0] * n[1]]);
        let mut b = vec![0.0; cells];
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let c = id(i, j, k);
                    a.diag[c] += 0.3 + 0.01 * (c % 13) as f64;
                    if k >= n[2] - 2 {
                        continue;
                    }
                    b[c] = ((c * 37) % 11) as f64 - 5.0 + 1e-3 * c as f64;
                    if i + 1 < n[0] {
                        a.couple(c, id(i + 1, j, k), 1.0 + 0.1 * j as f64);
                    } else if periodic {
                        a.couple(c, id(0, j, k), 0.7);
                    }
                    if j + 1 < n[1] {
                        a.couple(c, id(i, j + 1, k), 2.0 + 0.03 * i as f64);
                    }
                    if k + 3 < n[2] {
                        a.couple(c, id(i, j, k + 1), 0.5 + 0.2 * i as f64);
                    }
                }
            }
        }
        (a, b)
    }

    /// The AVX2 build of the solves (where this CPU has AVX2; on one without, the test has
    /// nothing to compare and says so) gives the baseline build's iterates to the bit: on
    /// the active-row window, over all rows (periodic links) and with DIC.
    #[test]
    fn the_avx2_build_gives_the_bits_of_the_baseline_build() {
        if !vector_isa_detected() {
            eprintln!("no AVX2 on this CPU: only the baseline build runs");
            return;
        }
        let tol = Tolerance {
            relative: 1e-9,
            absolute: 0.0,
            max_iter: 10_000,
        };
        for periodic in [false, true] {
            let (a, b) = uneven_system(periodic);
            for pre in [Preconditioner::Jacobi, Preconditioner::Dic] {
                let x0: Vec<f64> = (0..a.len()).map(|c| 1e-2 * (c % 5) as f64).collect();
                let runs = [false, true].map(|vector_isa| {
                    let mut x = x0.clone();
                    let ws = &mut Workspace::default();
                    let solve = Pcg {
                        a: &a,
                        b: &b,
                        x: &mut x,
                        tol,
                        pre,
                        ws,
                    };
                    let s = pcg_on(vector_isa, solve);
                    (x, s)
                });
                let [(x_base, s_base), (x_avx, s_avx)] = &runs;
                assert!(s_base.converged && s_base.iterations > 5, "{s_base:?}");
                assert_eq!(
                    s_base.iterations, s_avx.iterations,
                    "periodic {periodic}, {pre:?}"
                );
                assert_eq!(
                    s_base.relative_residual.to_bits(),
                    s_avx.relative_residual.to_bits()
                );
                for (c, (u, v)) in x_base.iter().zip(x_avx).enumerate() {
                    assert_eq!(
                        u.to_bits(),
                        v.to_bits(),
                        "periodic {periodic}, {pre:?}: row {c}"
                    );
                }
            }
        }
    }

    #[test]
    fn both_preconditioners_solve_the_same_system_and_dic_needs_fewer_iterations() {
        let n = [6, 5, 9];
        let a = periodic_box(n, true);
        let cells = a.len();
        let b: Vec<f64> = (0..cells).map(|c| ((c * 37) % 11) as f64 - 5.0).collect();
        let tol = Tolerance {
            relative: 1e-12,
            absolute: 0.0,
            max_iter: 10_000,
        };
        let mut its = Vec::new();
        for pre in [Preconditioner::Jacobi, Preconditioner::Dic] {
            let mut x = vec![0.0; cells];
            let s = solve(&a, &b, &mut x, tol, pre);
            assert!(s.converged, "{pre:?}: {s:?}");
            let mut y = vec![0.0; cells];
            a.apply(&x, &mut y);
            let err = y
                .iter()
                .zip(&b)
                .map(|(y, b)| (y - b).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-9, "{pre:?}: residual {err}");
            its.push(s.iterations);
        }
        assert!(
            its[1] < its[0],
            "DIC {} vs Jacobi {} iterations",
            its[1],
            its[0]
        );
    }

    #[test]
    fn the_dic_factor_reproduces_the_diagonal_of_a() {
        // diag(M) = D + Σ_{j<i} L_ij² / D_j = A_ii (the defining property of DIC)
        let a = periodic_box([4, 3, 5], true);
        let mut f = Dic::default();
        a.dic_factor(&mut f);
        let (lower, _) = a.triangles();
        for i in 0..a.len() {
            let (s, e) = (lower.start[i] as usize, lower.start[i + 1] as usize);
            let m_ii = 1.0 / f.inv_d[i]
                + lower.col[s..e]
                    .iter()
                    .zip(&lower.val[s..e])
                    .map(|(&j, &v)| v * v * f.inv_d[j as usize])
                    .sum::<f64>();
            assert!((m_ii - a.diag[i]).abs() < 1e-12 * a.diag[i], "row {i}");
        }
    }

    #[test]
    fn dot_products_match_a_plain_sum() {
        let a: Vec<f64> = (0..1003).map(|i| (i as f64 * 0.37).sin()).collect();
        let b: Vec<f64> = (0..1003).map(|i| (i as f64 * 0.11).cos()).collect();
        let plain: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
        assert!((dot(&a, &b) - plain).abs() < 1e-12);
    }
}

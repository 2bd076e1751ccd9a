//! The pair kernel: the force of every pair of a block of the half neighbour list.
//!
//! Two implementations of one computation (`contact::contact_force` on the pair's
//! kinematics, eqs A.1-A.6):
//!
//! * `Scalar`: one pair at a time (in `System::pair_forces`), any contact law, periodic
//!   boundaries included;
//! * `Avx512`: eight pairs at a time with AVX-512 (x86-64, detected at run time), for the
//!   appendix's laws (linear and Hertzian spring-dashpot, [`LaneLaw`]) in scenes without
//!   periodic boundaries (a silo). Branch-free: the contact test and the Coulomb cap are
//!   lane masks; partners' data are gathered from the 88-byte `PairInput` records.
//!
//! The vector kernel performs, lane by lane, the same IEEE operations in the same order as
//! the scalar one (no fused multiply-add, the same association of every sum), so the two
//! give bitwise identical forces and histories (`tests/determinism.rs` runs a discharge
//! with both and compares every bit). Numerics only: no I/O.

use super::contact::{ContactModel, LaneLaw, TangentialCap};
use super::system::{Domain, PairInput};

/// What the kernel writes of one pair: the force on i (minus the force on j), m g, and
/// n × F_t (the torque on each partner is −a n × F_t), zero when the pair is not touching.
/// One cache line per pair, so that the second partner's sum (pass 2, in pair order of the
/// reverse index) reads one line per pair.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(64))]
pub(super) struct PairOut([f64; 8]);

impl PairOut {
    #[inline(always)]
    pub(super) fn new(force: super::V3, n_cross_ft: super::V3) -> Self {
        PairOut([
            force.x,
            force.y,
            force.z,
            n_cross_ft.x,
            n_cross_ft.y,
            n_cross_ft.z,
            0.0,
            0.0,
        ])
    }
    #[inline(always)]
    pub(super) fn force(&self) -> super::V3 {
        super::V3::new(self.0[0], self.0[1], self.0[2])
    }
    #[inline(always)]
    pub(super) fn n_cross_ft(&self) -> super::V3 {
        super::V3::new(self.0[3], self.0[4], self.0[5])
    }
}

/// One block's per-pair state: the elastic tangential displacement u_t (read and
/// written, three arrays) and the outputs (written).
pub(super) struct PairBlock<'a> {
    hist: [&'a mut [f64]; 3],
    out: &'a mut [PairOut],
}

impl<'a> PairBlock<'a> {
    pub(super) fn new(hist: [&'a mut [f64]; 3], out: &'a mut [PairOut]) -> Self {
        PairBlock { hist, out }
    }
    #[inline(always)]
    pub(super) fn hist(&self, k: usize) -> super::V3 {
        super::V3::new(self.hist[0][k], self.hist[1][k], self.hist[2][k])
    }
    #[inline(always)]
    pub(super) fn set_hist(&mut self, k: usize, u: super::V3) {
        self.hist[0][k] = u.x;
        self.hist[1][k] = u.y;
        self.hist[2][k] = u.z;
    }
    #[inline(always)]
    pub(super) fn set_out(&mut self, k: usize, o: PairOut) {
        self.out[k] = o;
    }
}

/// One block's slice of the neighbour list: partners and the per-pair constants.
pub(super) struct PairSlice<'a> {
    pub(super) i: &'a [u32],
    pub(super) j: &'a [u32],
    /// a_i + a_j, d.
    pub(super) diameter: &'a [f64],
    /// m_i m_j / (m_i + m_j), m.
    pub(super) meff: &'a [f64],
}

/// Which implementation evaluates the pair forces (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PairKernel {
    Scalar,
    Avx512,
}

thread_local! {
    /// A kernel asked for by `PairKernel::with`, for systems built on this thread.
    static PREFERRED: std::cell::Cell<Option<PairKernel>> = const { std::cell::Cell::new(None) };
}

impl PairKernel {
    /// Runs `f` with `self` as the kernel of every system built in it on this thread
    /// (where `available`; otherwise the fastest), e.g. to time or compare the kernels.
    pub fn with<R>(self, f: impl FnOnce() -> R) -> R {
        let before = PREFERRED.with(|p| p.replace(Some(self)));
        let r = f();
        PREFERRED.with(|p| p.set(before));
        r
    }

    /// The kernel a new system gets: the one asked for by `with` where this machine, the
    /// law and the domain allow it, else the fastest they allow.
    pub fn fastest<M: ContactModel>(model: &M, domain: &Domain) -> Self {
        if let Some(k) = PREFERRED.with(|p| p.get())
            && k.available(model, domain)
        {
            return k;
        }
        if Self::Avx512.available(model, domain) {
            PairKernel::Avx512
        } else {
            PairKernel::Scalar
        }
    }

    /// Whether this kernel can evaluate `model` in `domain` on this machine.
    pub fn available<M: ContactModel>(self, model: &M, domain: &Domain) -> bool {
        match self {
            PairKernel::Scalar => true,
            PairKernel::Avx512 => {
                model.lane_law().is_some() && domain.periodic == [false; 3] && avx512_detected()
            }
        }
    }

    /// Evaluates the block's pairs (`pairs`: the block's slice of the list) if this kernel
    /// is a vector one for `model`; returns false otherwise (the caller's loop does it).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub(super) fn run<M: ContactModel>(
        self,
        model: &M,
        mu: f64,
        cap: TangentialCap,
        dt: f64,
        input: &[PairInput],
        pairs: &PairSlice,
        out: &mut PairBlock,
    ) -> bool {
        match (self, model.lane_law()) {
            #[cfg(target_arch = "x86_64")]
            (PairKernel::Avx512, Some(law)) => {
                assert!(
                    input.len() < (i32::MAX as usize) / avx512::STRIDE as usize,
                    "too many particles for 32-bit gather offsets"
                );
                let n = pairs.i.len();
                assert!(
                    [
                        pairs.j.len(),
                        pairs.diameter.len(),
                        pairs.meff.len(),
                        out.hist[0].len(),
                        out.hist[1].len(),
                        out.hist[2].len(),
                        out.out.len(),
                    ]
                    .iter()
                    .all(|&l| l == n)
                );
                // SAFETY: `available` checked the CPU features (a system's kernel comes
                // from `fastest`, which checks it); every index
                // of the list is < input.len() (checked below, once per block: a block is
                // ~800 pairs, the check ~1 % of its cost).
                assert!(
                    pairs
                        .i
                        .iter()
                        .chain(pairs.j)
                        .all(|&k| (k as usize) < input.len())
                );
                unsafe { avx512::pairs(&law, mu, cap, dt, input, pairs, out) };
                true
            }
            _ => false,
        }
    }
}

fn avx512_detected() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

#[cfg(target_arch = "x86_64")]
mod avx512 {
    use super::{LaneLaw, PairBlock, PairInput, PairOut, PairSlice, TangentialCap};
    use std::arch::x86_64::*;

    /// f64 per `PairInput` record, and the offsets of its fields (`repr(C)`).
    pub(super) const STRIDE: i32 = 11;
    const POS: usize = 0;
    const VEL: usize = 3;
    const SPIN: usize = 6;
    const _: () = assert!(std::mem::size_of::<PairInput>() == STRIDE as usize * 8);

    /// Eight 3-vectors, one per lane.
    #[derive(Clone, Copy)]
    struct W {
        x: __m512d,
        y: __m512d,
        z: __m512d,
    }

    #[inline]
    #[target_feature(enable = "avx512f")]
    fn add(a: __m512d, b: __m512d) -> __m512d {
        _mm512_add_pd(a, b)
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn sub(a: __m512d, b: __m512d) -> __m512d {
        _mm512_sub_pd(a, b)
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn mul(a: __m512d, b: __m512d) -> __m512d {
        _mm512_mul_pd(a, b)
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn div(a: __m512d, b: __m512d) -> __m512d {
        _mm512_div_pd(a, b)
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn wadd(a: W, b: W) -> W {
        W {
            x: add(a.x, b.x),
            y: add(a.y, b.y),
            z: add(a.z, b.z),
        }
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn wsub(a: W, b: W) -> W {
        W {
            x: sub(a.x, b.x),
            y: sub(a.y, b.y),
            z: sub(a.z, b.z),
        }
    }
    /// a s, component by component.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn wscale(a: W, s: __m512d) -> W {
        W {
            x: mul(a.x, s),
            y: mul(a.y, s),
            z: mul(a.z, s),
        }
    }
    /// (a_x b_x + a_y b_y) + a_z b_z, nalgebra's order for a 3-vector.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn dot(a: W, b: W) -> __m512d {
        add(add(mul(a.x, b.x), mul(a.y, b.y)), mul(a.z, b.z))
    }
    /// a × b, nalgebra's order.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn cross(a: W, b: W) -> W {
        W {
            x: sub(mul(a.y, b.z), mul(a.z, b.y)),
            y: sub(mul(a.z, b.x), mul(a.x, b.z)),
            z: sub(mul(a.x, b.y), mul(a.y, b.x)),
        }
    }
    /// `a` where `m` is set, else `b`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn select(m: __mmask8, a: __m512d, b: __m512d) -> __m512d {
        _mm512_mask_blend_pd(m, b, a)
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn wselect(m: __mmask8, a: W, b: W) -> W {
        W {
            x: select(m, a.x, b.x),
            y: select(m, a.y, b.y),
            z: select(m, a.z, b.z),
        }
    }

    /// One field of eight records; lanes outside `m` are zero.
    ///
    /// # Safety
    /// `offsets` (in f64, record index × STRIDE) must address records of `base`'s slice.
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn gather(m: __mmask8, offsets: __m256i, base: *const f64, field: usize) -> __m512d {
        unsafe { _mm512_mask_i32gather_pd::<8>(_mm512_setzero_pd(), m, offsets, base.add(field)) }
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn gather3(m: __mmask8, offsets: __m256i, base: *const f64, field: usize) -> W {
        unsafe {
            W {
                x: gather(m, offsets, base, field),
                y: gather(m, offsets, base, field + 1),
                z: gather(m, offsets, base, field + 2),
            }
        }
    }
    /// Lanes of `s[k..k+8]` inside `m`, zero elsewhere.
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn load(m: __mmask8, s: &[f64], k: usize) -> __m512d {
        unsafe { _mm512_maskz_loadu_pd(m, s.as_ptr().add(k)) }
    }
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn store(m: __mmask8, s: &mut [f64], k: usize, v: __m512d) {
        unsafe { _mm512_mask_storeu_pd(s.as_mut_ptr().add(k), m, v) }
    }

    /// Writes lane l of the six rows to record k + l (for the lanes in `live`): an 8 × 8
    /// transpose (rows 6 and 7 zero) in three stages of shuffles, then one 64-byte store
    /// per pair.
    ///
    /// # Safety
    /// `out[k + l]` exists for every lane l in `live`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    unsafe fn store_records(live: __mmask8, out: &mut [PairOut], k: usize, rows: &[__m512d; 6]) {
        let z = _mm512_setzero_pd();
        let [a, b, c, d, e, f] = *rows;
        // stage 1: pairs of rows, even lanes and odd lanes
        let (ab0, ab1) = (_mm512_unpacklo_pd(a, b), _mm512_unpackhi_pd(a, b));
        let (cd0, cd1) = (_mm512_unpacklo_pd(c, d), _mm512_unpackhi_pd(c, d));
        let (ef0, ef1) = (_mm512_unpacklo_pd(e, f), _mm512_unpackhi_pd(e, f));
        // stage 2: four rows, lanes (0, 4) / (2, 6) of the even half, (1, 5) / (3, 7) odd
        let lo = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13);
        let hi = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
        let abcd = [
            _mm512_permutex2var_pd(ab0, lo, cd0),
            _mm512_permutex2var_pd(ab1, lo, cd1),
            _mm512_permutex2var_pd(ab0, hi, cd0),
            _mm512_permutex2var_pd(ab1, hi, cd1),
        ];
        let ef = [
            _mm512_permutex2var_pd(ef0, lo, z),
            _mm512_permutex2var_pd(ef1, lo, z),
            _mm512_permutex2var_pd(ef0, hi, z),
            _mm512_permutex2var_pd(ef1, hi, z),
        ];
        // stage 3: lane q of abcd[q % 4] (first half for q < 4) with the same of ef
        let first = _mm512_setr_epi64(0, 1, 2, 3, 8, 9, 10, 11);
        let second = _mm512_setr_epi64(4, 5, 6, 7, 12, 13, 14, 15);
        let base = unsafe { out.as_mut_ptr().add(k) } as *mut f64;
        for q in 0..8 {
            if live & (1 << q) != 0 {
                let idx = if q < 4 { first } else { second };
                let rec = _mm512_permutex2var_pd(abcd[q % 4], idx, ef[q % 4]);
                unsafe { _mm512_store_pd(base.add(8 * q), rec) };
            }
        }
    }

    /// The pairs of one block, eight at a time (see `contact::contact_force`, whose
    /// operations this repeats lane by lane).
    ///
    /// # Safety
    /// The CPU has AVX-512 F and VL; every entry of `pair_i` and `pair_j` is < input.len();
    /// the slices of `out` are pair_i.len() long.
    #[allow(clippy::too_many_arguments)]
    #[target_feature(enable = "avx512f,avx512vl,avx2")]
    pub(super) unsafe fn pairs(
        law: &LaneLaw,
        mu: f64,
        cap: TangentialCap,
        dt: f64,
        input: &[PairInput],
        pairs: &PairSlice,
        out: &mut PairBlock,
    ) {
        let (pair_i, pair_j) = (pairs.i, pairs.j);
        let base = input.as_ptr() as *const f64;
        let stride = _mm256_set1_epi32(STRIDE);
        let (kn, kt) = (_mm512_set1_pd(law.kn), _mm512_set1_pd(law.kt));
        let (gamma_n, gamma_t) = (_mm512_set1_pd(law.gamma_n), _mm512_set1_pd(law.gamma_t));
        let (mu, dt) = (_mm512_set1_pd(mu), _mm512_set1_pd(dt));
        let (one, zero) = (_mm512_set1_pd(1.0), _mm512_setzero_pd());
        let n = pair_i.len();
        let mut k = 0;
        while k < n {
            let lanes = (n - k).min(8);
            let live: __mmask8 = if lanes == 8 { 0xff } else { (1u8 << lanes) - 1 };
            // SAFETY (all below): k + lane < n for every lane in `live`; indices < input.len()
            let (oi, oj) = unsafe {
                (
                    _mm256_mullo_epi32(
                        _mm256_maskz_loadu_epi32(live, pair_i.as_ptr().add(k) as *const i32),
                        stride,
                    ),
                    _mm256_mullo_epi32(
                        _mm256_maskz_loadu_epi32(live, pair_j.as_ptr().add(k) as *const i32),
                        stride,
                    ),
                )
            };
            let (pos_i, pos_j) =
                unsafe { (gather3(live, oi, base, POS), gather3(live, oj, base, POS)) };
            // eq A.1: the pairs that touch
            let d = wsub(pos_i, pos_j);
            let r2 = dot(d, d);
            let sum = unsafe { load(live, pairs.diameter, k) };
            let touching = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(live, r2, mul(sum, sum));
            if touching == 0 {
                unsafe {
                    for s in out.hist.iter_mut() {
                        store(live, s, k, zero);
                    }
                    store_records(live, out.out, k, &[zero; 6]);
                }
                k += 8;
                continue;
            }
            let m = touching;
            let (vel_i, vel_j) = unsafe { (gather3(m, oi, base, VEL), gather3(m, oj, base, VEL)) };
            let (spin_i, spin_j) =
                unsafe { (gather3(m, oi, base, SPIN), gather3(m, oj, base, SPIN)) };
            let meff = unsafe { load(m, pairs.meff, k) };
            let r = _mm512_sqrt_pd(r2);
            let delta = sub(sum, r);
            let nrm = wscale(d, div(one, r));
            let v_ij = wsub(vel_i, vel_j);
            let spin_sum = wadd(spin_i, spin_j);
            // A.2-A.3
            let vn_s = dot(v_ij, nrm);
            let vn = wscale(nrm, vn_s);
            let vt = wsub(wsub(v_ij, vn), cross(spin_sum, nrm));
            // A.4: u += (v_t − (u·v_ij) r_ij / r_ij²) dt (r_ij² recomputed as the scalar does)
            let mut u = unsafe {
                W {
                    x: load(m, out.hist[0], k),
                    y: load(m, out.hist[1], k),
                    z: load(m, out.hist[2], k),
                }
            };
            let r2_again = dot(d, d);
            u = wadd(
                u,
                wscale(wsub(vt, wscale(d, div(dot(u, v_ij), r2_again))), dt),
            );
            // coefficients (ContactModel::coeffs of the two lane laws)
            let (ckn, ccn, ckt, cct) = if law.hertzian {
                let f = _mm512_sqrt_pd(div(delta, sum));
                (
                    mul(f, kn),
                    mul(mul(f, gamma_n), meff),
                    mul(f, kt),
                    mul(mul(f, gamma_t), meff),
                )
            } else {
                (kn, mul(gamma_n, meff), kt, mul(gamma_t, meff))
            };
            // A.5
            let fn_s = sub(mul(ckn, delta), mul(ccn, vn_s));
            let f_n = wscale(nrm, fn_s);
            let limit = mul(mu, _mm512_abs_pd(fn_s));
            let limit2 = mul(limit, limit);
            let kt_positive = _mm512_mask_cmp_pd_mask::<_CMP_GT_OQ>(m, ckt, zero);
            // g = −F_t (A.6 with the sign folded: IEEE rounding is symmetric, so every
            // negation of the scalar kernel is exact here)
            let g = match cap {
                TangentialCap::SpringAndDamping => {
                    let g = wadd(wscale(u, ckt), wscale(vt, cct));
                    let g2 = dot(g, g);
                    let slide = _mm512_mask_cmp_pd_mask::<_CMP_GT_OQ>(m, g2, limit2);
                    if slide == 0 {
                        g // the square root and divisions only where a lane slides
                    } else {
                        let g_slid = wscale(g, div(limit, _mm512_sqrt_pd(g2)));
                        let g = wselect(slide, g_slid, g);
                        // u = −(F_t + v_t c_t)/k_t = (g − v_t c_t)/k_t while sliding
                        let u_slid = W {
                            x: div(sub(g.x, mul(vt.x, cct)), ckt),
                            y: div(sub(g.y, mul(vt.y, cct)), ckt),
                            z: div(sub(g.z, mul(vt.z, cct)), ckt),
                        };
                        u = wselect(slide & kt_positive, u_slid, u);
                        g
                    }
                }
                TangentialCap::Spring => {
                    let spring = wscale(u, ckt);
                    let s2 = dot(spring, spring);
                    let slide = _mm512_mask_cmp_pd_mask::<_CMP_GT_OQ>(m, s2, limit2);
                    let g_stick = wadd(spring, wscale(vt, cct));
                    if slide == 0 {
                        g_stick
                    } else {
                        let g_slid = wscale(spring, div(limit, _mm512_sqrt_pd(s2)));
                        let u_slid = W {
                            x: div(g_slid.x, ckt),
                            y: div(g_slid.y, ckt),
                            z: div(g_slid.z, ckt),
                        };
                        u = wselect(slide & kt_positive, u_slid, u);
                        wselect(slide, g_slid, g_stick)
                    }
                }
            };
            let total = wsub(f_n, g);
            // n × F_t = g × n (exact, see above)
            let nft = cross(g, nrm);
            let z = W {
                x: zero,
                y: zero,
                z: zero,
            };
            let (u, total, nft) = (wselect(m, u, z), wselect(m, total, z), wselect(m, nft, z));
            unsafe {
                store(live, out.hist[0], k, u.x);
                store(live, out.hist[1], k, u.y);
                store(live, out.hist[2], k, u.z);
                store_records(
                    live,
                    out.out,
                    k,
                    &[total.x, total.y, total.z, nft.x, nft.y, nft.z],
                );
            }
            k += 8;
        }
    }
}

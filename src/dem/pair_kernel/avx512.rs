//! Eight lanes with AVX-512 F/VL: the lane operations of `lanes::pairs`, one intrinsic
//! each (masks are `__mmask8`).

use super::lanes::{self, Lanes};
use super::{LaneLaw, PairBlock, PairInput, PairOut, PairSlice, PairStep};
use std::arch::x86_64::*;

pub(super) struct Avx512;

impl Lanes for Avx512 {
    const N: usize = 8;
    type F = __m512d;
    type M = __mmask8;

    #[inline(always)]
    unsafe fn splat(x: f64) -> __m512d {
        unsafe { _mm512_set1_pd(x) }
    }
    #[inline(always)]
    unsafe fn add(a: __m512d, b: __m512d) -> __m512d {
        unsafe { _mm512_add_pd(a, b) }
    }
    #[inline(always)]
    unsafe fn sub(a: __m512d, b: __m512d) -> __m512d {
        unsafe { _mm512_sub_pd(a, b) }
    }
    #[inline(always)]
    unsafe fn mul(a: __m512d, b: __m512d) -> __m512d {
        unsafe { _mm512_mul_pd(a, b) }
    }
    #[inline(always)]
    unsafe fn div(a: __m512d, b: __m512d) -> __m512d {
        unsafe { _mm512_div_pd(a, b) }
    }
    #[inline(always)]
    unsafe fn sqrt(a: __m512d) -> __m512d {
        unsafe { _mm512_sqrt_pd(a) }
    }
    #[inline(always)]
    unsafe fn abs(a: __m512d) -> __m512d {
        unsafe { _mm512_abs_pd(a) }
    }
    #[inline(always)]
    unsafe fn round(a: __m512d) -> __m512d {
        unsafe { _mm512_roundscale_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(a) }
    }
    #[inline(always)]
    unsafe fn lt(m: __mmask8, a: __m512d, b: __m512d) -> __mmask8 {
        unsafe { _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(m, a, b) }
    }
    #[inline(always)]
    unsafe fn gt(m: __mmask8, a: __m512d, b: __m512d) -> __mmask8 {
        unsafe { _mm512_mask_cmp_pd_mask::<_CMP_GT_OQ>(m, a, b) }
    }
    #[inline(always)]
    unsafe fn and(a: __mmask8, b: __mmask8) -> __mmask8 {
        a & b
    }
    #[inline(always)]
    unsafe fn none(m: __mmask8) -> bool {
        m == 0
    }
    #[inline(always)]
    unsafe fn first(lanes: usize) -> __mmask8 {
        if lanes >= 8 { 0xff } else { (1u8 << lanes) - 1 }
    }
    #[inline(always)]
    unsafe fn select(m: __mmask8, a: __m512d, b: __m512d) -> __m512d {
        unsafe { _mm512_mask_blend_pd(m, b, a) }
    }
    #[inline(always)]
    unsafe fn load(m: __mmask8, p: *const f64) -> __m512d {
        unsafe { _mm512_maskz_loadu_pd(m, p) }
    }
    #[inline(always)]
    unsafe fn store(m: __mmask8, p: *mut f64, v: __m512d) {
        unsafe { _mm512_mask_storeu_pd(p, m, v) }
    }
    #[inline(always)]
    unsafe fn store_all(p: *mut f64, v: __m512d) {
        unsafe { _mm512_storeu_pd(p, v) }
    }
    /// One 32-byte load per record (fields f … f+3), records l and l + 4 paired in one
    /// 64-byte vector, then an 8 × 4 transpose (two unpacks and one two-source permute
    /// per field): 8 loads and 8 shuffles for what four gathers did. AMD Zen 4 runs
    /// `vgatherdpd` as a microcoded sequence; the instructions after the gathers took
    /// about half of this kernel's samples (`perf annotate`, silo-paper, one thread,
    /// 2026-12-24).
    #[inline(always)]
    unsafe fn records4(
        count: usize,
        idx: *const u32,
        base: *const f64,
        field: usize,
    ) -> [__m512d; 4] {
        unsafe {
            let rec = |l: usize| lanes::record_ptr(idx, count, l, base, field);
            let pair = |l: usize| {
                _mm512_insertf64x4::<1>(
                    _mm512_castpd256_pd512(_mm256_loadu_pd(rec(l))),
                    _mm256_loadu_pd(rec(l + 4)),
                )
            };
            // a_l = [f0 f1 f2 f3 of record l | the same of record l + 4]
            let (a0, a1, a2, a3) = (pair(0), pair(1), pair(2), pair(3));
            // [f0 of l, f0 of l+1, f2 of l, f2 of l+1 | the same of l+4, l+5], and f1, f3
            let (lo01, hi01) = (_mm512_unpacklo_pd(a0, a1), _mm512_unpackhi_pd(a0, a1));
            let (lo23, hi23) = (_mm512_unpacklo_pd(a2, a3), _mm512_unpackhi_pd(a2, a3));
            let even = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13);
            let odd = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
            [
                _mm512_permutex2var_pd(lo01, even, lo23),
                _mm512_permutex2var_pd(hi01, even, hi23),
                _mm512_permutex2var_pd(lo01, odd, lo23),
                _mm512_permutex2var_pd(hi01, odd, hi23),
            ]
        }
    }
    /// Field `field` of the records, one scalar load each.
    #[inline(always)]
    unsafe fn record1(count: usize, idx: *const u32, base: *const f64, field: usize) -> __m512d {
        unsafe {
            let at = |l: usize| *lanes::record_ptr(idx, count, l, base, field);
            _mm512_setr_pd(at(0), at(1), at(2), at(3), at(4), at(5), at(6), at(7))
        }
    }
    /// An 8 × 8 transpose (rows 6 and 7 zero) in three stages of shuffles, then one
    /// 64-byte store per pair.
    #[inline(always)]
    unsafe fn store_records(live: __mmask8, out: *mut PairOut, rows: &[__m512d; 6]) {
        unsafe {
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
            let base = out as *mut f64;
            for q in 0..8 {
                if live & (1 << q) != 0 {
                    let idx = if q < 4 { first } else { second };
                    let rec = _mm512_permutex2var_pd(abcd[q % 4], idx, ef[q % 4]);
                    _mm512_mask_storeu_pd(base.add(6 * q), 0x3f, rec);
                }
            }
        }
    }
}

/// `lanes::pairs` eight at a time.
///
/// # Safety
/// The CPU has AVX-512 F and VL (and AVX2); see `lanes::pairs` for the slices.
#[target_feature(enable = "avx512f,avx512vl,avx2")]
pub(super) unsafe fn pairs<const PERIODIC: bool>(
    law: &LaneLaw,
    step: &PairStep,
    input: &[PairInput],
    pairs: &PairSlice,
    out: &mut PairBlock,
) {
    unsafe { lanes::pairs::<Avx512, PERIODIC>(law, step, input, pairs, out) }
}

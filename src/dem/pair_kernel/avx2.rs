//! Four lanes with AVX2: the lane operations of `lanes::pairs`, one intrinsic each. A mask
//! is a vector of all-ones / all-zero lanes (`__m256d`), as AVX2's compares return it.

use super::lanes::{self, Lanes};
use super::{LaneLaw, PairBlock, PairInput, PairOut, PairSlice, PairStep};
use std::arch::x86_64::*;

pub(super) struct Avx2;

impl Lanes for Avx2 {
    const N: usize = 4;
    type F = __m256d;
    type M = __m256d;

    #[inline(always)]
    unsafe fn splat(x: f64) -> __m256d {
        unsafe { _mm256_set1_pd(x) }
    }
    #[inline(always)]
    unsafe fn add(a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_add_pd(a, b) }
    }
    #[inline(always)]
    unsafe fn sub(a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_sub_pd(a, b) }
    }
    #[inline(always)]
    unsafe fn mul(a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_mul_pd(a, b) }
    }
    #[inline(always)]
    unsafe fn div(a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_div_pd(a, b) }
    }
    #[inline(always)]
    unsafe fn sqrt(a: __m256d) -> __m256d {
        unsafe { _mm256_sqrt_pd(a) }
    }
    #[inline(always)]
    unsafe fn abs(a: __m256d) -> __m256d {
        unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), a) }
    }
    #[inline(always)]
    unsafe fn round(a: __m256d) -> __m256d {
        unsafe { _mm256_round_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(a) }
    }
    #[inline(always)]
    unsafe fn lt(m: __m256d, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_and_pd(m, _mm256_cmp_pd::<_CMP_LT_OQ>(a, b)) }
    }
    #[inline(always)]
    unsafe fn gt(m: __m256d, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_and_pd(m, _mm256_cmp_pd::<_CMP_GT_OQ>(a, b)) }
    }
    #[inline(always)]
    unsafe fn and(a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_and_pd(a, b) }
    }
    #[inline(always)]
    unsafe fn none(m: __m256d) -> bool {
        unsafe { _mm256_movemask_pd(m) == 0 }
    }
    #[inline(always)]
    unsafe fn first(lanes: usize) -> __m256d {
        unsafe {
            let l = lanes as i64;
            _mm256_castsi256_pd(_mm256_cmpgt_epi64(
                _mm256_set1_epi64x(l),
                _mm256_setr_epi64x(0, 1, 2, 3),
            ))
        }
    }
    #[inline(always)]
    unsafe fn select(m: __m256d, a: __m256d, b: __m256d) -> __m256d {
        unsafe { _mm256_blendv_pd(b, a, m) }
    }
    #[inline(always)]
    unsafe fn load(m: __m256d, p: *const f64) -> __m256d {
        unsafe { _mm256_maskload_pd(p, _mm256_castpd_si256(m)) }
    }
    #[inline(always)]
    unsafe fn store(m: __m256d, p: *mut f64, v: __m256d) {
        unsafe { _mm256_maskstore_pd(p, _mm256_castpd_si256(m), v) }
    }
    #[inline(always)]
    unsafe fn store_all(p: *mut f64, v: __m256d) {
        unsafe { _mm256_storeu_pd(p, v) }
    }
    /// A 4 × 4 transpose of rows 0-3 (two stages of shuffles) and the pairs of rows 4-5
    /// with two zeros: two 32-byte stores per pair.
    #[inline(always)]
    unsafe fn store_records(live: __m256d, out: *mut PairOut, rows: &[__m256d; 6]) {
        unsafe {
            let z = _mm256_setzero_pd();
            let [a, b, c, d, e, f] = *rows;
            // [a0 b0 a2 b2], [a1 b1 a3 b3], the same of c, d and of e, f
            let (ab0, ab1) = (_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b));
            let (cd0, cd1) = (_mm256_unpacklo_pd(c, d), _mm256_unpackhi_pd(c, d));
            let (ef0, ef1) = (_mm256_unpacklo_pd(e, f), _mm256_unpackhi_pd(e, f));
            let head = [
                _mm256_permute2f128_pd::<0x20>(ab0, cd0),
                _mm256_permute2f128_pd::<0x20>(ab1, cd1),
                _mm256_permute2f128_pd::<0x31>(ab0, cd0),
                _mm256_permute2f128_pd::<0x31>(ab1, cd1),
            ];
            let tail = [
                _mm256_permute2f128_pd::<0x20>(ef0, z),
                _mm256_permute2f128_pd::<0x20>(ef1, z),
                _mm256_permute2f128_pd::<0x31>(ef0, z),
                _mm256_permute2f128_pd::<0x31>(ef1, z),
            ];
            let bits = _mm256_movemask_pd(live);
            let base = out as *mut f64;
            if bits == 0b1111 {
                // a full vector (nearly every one): no test per pair
                for q in 0..4 {
                    _mm256_storeu_pd(base.add(6 * q), head[q]);
                    _mm_storeu_pd(base.add(6 * q + 4), _mm256_castpd256_pd128(tail[q]));
                }
                return;
            }
            for q in 0..4 {
                if bits & (1 << q) != 0 {
                    _mm256_storeu_pd(base.add(6 * q), head[q]);
                    _mm_storeu_pd(base.add(6 * q + 4), _mm256_castpd256_pd128(tail[q]));
                }
            }
        }
    }

    /// Two 16-byte loads per record (fields f, f+1 and f+2, f+3), paired into 32-byte
    /// vectors of records 0/2 and 1/3, then unpacked: 8 loads and 8 shuffles where four
    /// gathers cost several times that on AMD Zen 3 (`perf annotate`, 2026-12-22).
    #[inline(always)]
    unsafe fn records4(
        count: usize,
        idx: *const u32,
        base: *const f64,
        field: usize,
    ) -> [__m256d; 4] {
        unsafe {
            let rec = |l: usize| lanes::record_ptr(idx, count, l, base, field);
            let (p0, p1, p2, p3) = (rec(0), rec(1), rec(2), rec(3));
            let pair = |a: *const f64, b: *const f64| {
                _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(_mm_loadu_pd(a)), _mm_loadu_pd(b))
            };
            let (lo02, lo13) = (pair(p0, p2), pair(p1, p3));
            let (hi02, hi13) = (pair(p0.add(2), p2.add(2)), pair(p1.add(2), p3.add(2)));
            [
                _mm256_unpacklo_pd(lo02, lo13),
                _mm256_unpackhi_pd(lo02, lo13),
                _mm256_unpacklo_pd(hi02, hi13),
                _mm256_unpackhi_pd(hi02, hi13),
            ]
        }
    }
    #[inline(always)]
    unsafe fn record1(count: usize, idx: *const u32, base: *const f64, field: usize) -> __m256d {
        unsafe {
            let at = |l: usize| *lanes::record_ptr(idx, count, l, base, field);
            _mm256_setr_pd(at(0), at(1), at(2), at(3))
        }
    }
}

/// `lanes::pairs` four at a time.
///
/// # Safety
/// The CPU has AVX2; see `lanes::pairs` for the slices.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn pairs<const PERIODIC: bool>(
    law: &LaneLaw,
    step: &PairStep,
    input: &[PairInput],
    pairs: &PairSlice,
    out: &mut PairBlock,
) {
    unsafe { lanes::pairs::<Avx2, PERIODIC>(law, step, input, pairs, out) }
}

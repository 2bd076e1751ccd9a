//! The vector pair kernel, written once for any lane width: `Lanes` names the handful of
//! vector operations it needs (arithmetic, compares to masks, blends, masked loads
//! and stores), and `avx512` (8 lanes) and `avx2` (4 lanes) implement them with one
//! intrinsic each. The body repeats `contact::contact_force`'s operations lane by lane: no
//! fused multiply-add, the same association of every sum, so every lane gives the scalar
//! kernel's bits.
//!
//! The width-specific entry points (`avx512::pairs`, `avx2::pairs`) carry the
//! `#[target_feature]`; this body and the `Lanes` methods are `#[inline(always)]` into
//! them, so the intrinsics are compiled with the features enabled.

use super::{LaneLaw, PairBlock, PairInput, PairOut, PairSlice, PairStep, TangentialCap};

/// f64 per `PairInput` record, and the offsets of its fields (`repr(C)`).
pub(super) const STRIDE: i32 = 11;
const POS: usize = 0;
const VEL: usize = 3;
const SPIN: usize = 6;
const _: () = assert!(std::mem::size_of::<PairInput>() == STRIDE as usize * 8);

/// The vector operations of the kernel at one lane width.
///
/// # Safety
/// Every method needs the CPU features of its implementation (the caller is a
/// `#[target_feature]` function that checked them); pointers must be valid for the lanes
/// in the mask.
pub(super) trait Lanes {
    /// Lanes per vector.
    const N: usize;
    /// N f64.
    type F: Copy;
    /// A lane mask.
    type M: Copy;

    unsafe fn splat(x: f64) -> Self::F;
    unsafe fn add(a: Self::F, b: Self::F) -> Self::F;
    unsafe fn sub(a: Self::F, b: Self::F) -> Self::F;
    unsafe fn mul(a: Self::F, b: Self::F) -> Self::F;
    unsafe fn div(a: Self::F, b: Self::F) -> Self::F;
    unsafe fn sqrt(a: Self::F) -> Self::F;
    /// |a| (the sign bit cleared, as `f64::abs`).
    unsafe fn abs(a: Self::F) -> Self::F;
    /// a rounded to the nearest integer, ties to even (`f64::round_ties_even`).
    unsafe fn round(a: Self::F) -> Self::F;
    /// The lanes of `m` where a < b (ordered, quiet).
    unsafe fn lt(m: Self::M, a: Self::F, b: Self::F) -> Self::M;
    /// The lanes of `m` where a > b (ordered, quiet).
    unsafe fn gt(m: Self::M, a: Self::F, b: Self::F) -> Self::M;
    unsafe fn and(a: Self::M, b: Self::M) -> Self::M;
    /// No lane set.
    unsafe fn none(m: Self::M) -> bool;
    /// The first `lanes` (≤ N) lanes.
    unsafe fn first(lanes: usize) -> Self::M;
    /// `a` where `m` is set, else `b`.
    unsafe fn select(m: Self::M, a: Self::F, b: Self::F) -> Self::F;
    /// `p[l]` for the lanes of `m`, zero elsewhere.
    unsafe fn load(m: Self::M, p: *const f64) -> Self::F;
    /// `p[l] = v[l]` for the lanes of `m`.
    unsafe fn store(m: Self::M, p: *mut f64, v: Self::F);
    /// `p[l] = v[l]` for every lane (a plain store).
    unsafe fn store_all(p: *mut f64, v: Self::F);
    /// `out[l] = PairOut([rows[0][l], …, rows[5][l], 0, 0])` for the lanes of `live`.
    unsafe fn store_records(live: Self::M, out: *mut PairOut, rows: &[Self::F; 6]);

    /// Fields `field` … `field + 3` of the records `idx[0..count]` (`count` ≥ 1 lanes),
    /// one vector per field; the lanes past `count` repeat the last record. Both widths
    /// load each record's four fields and transpose: AMD Zen's `vgatherdpd` is slow at
    /// either width (`avx2::records4`, `avx512::records4`). Plain loads read every lane,
    /// so no lane mask is taken.
    unsafe fn records4(
        count: usize,
        idx: *const u32,
        base: *const f64,
        field: usize,
    ) -> [Self::F; 4];
    /// Field `field` of the records `idx[0..count]`, as `records4` does it.
    unsafe fn record1(count: usize, idx: *const u32, base: *const f64, field: usize) -> Self::F;
}

/// Where field `field` of lane l's record lies: `base` + STRIDE × `idx[l]` + `field`, with
/// the lanes past `count` taking the last record (a valid one; their results are masked).
/// The `records4` and `record1` of both widths load from here.
///
/// # Safety
/// `idx[0..count]` (count ≥ 1) are record indices of `base`; `field` and the fields the
/// caller loads after it lie within the record (< STRIDE).
#[inline(always)]
pub(super) unsafe fn record_ptr(
    idx: *const u32,
    count: usize,
    l: usize,
    base: *const f64,
    field: usize,
) -> *const f64 {
    unsafe { base.add(*idx.add(l.min(count - 1)) as usize * STRIDE as usize + field) }
}

/// `p[l] = v[l]` for the lanes of `live`, or for every lane of a full vector (`full`:
/// every lane live): a plain store instead of a masked one for nearly every vector, 5
/// instructions per particle-step (callgrind, AVX2, silo-paper; plain loads for the
/// masked loads as well were 10 more, not kept).
#[inline(always)]
unsafe fn store_in<L: Lanes>(full: bool, live: L::M, p: *mut f64, v: L::F) {
    unsafe {
        if full {
            L::store_all(p, v)
        } else {
            L::store(live, p, v)
        }
    }
}

/// N 3-vectors, one per lane.
#[derive(Clone, Copy)]
struct W<F> {
    x: F,
    y: F,
    z: F,
}

#[inline(always)]
unsafe fn wadd<L: Lanes>(a: W<L::F>, b: W<L::F>) -> W<L::F> {
    unsafe {
        W {
            x: L::add(a.x, b.x),
            y: L::add(a.y, b.y),
            z: L::add(a.z, b.z),
        }
    }
}
#[inline(always)]
unsafe fn wsub<L: Lanes>(a: W<L::F>, b: W<L::F>) -> W<L::F> {
    unsafe {
        W {
            x: L::sub(a.x, b.x),
            y: L::sub(a.y, b.y),
            z: L::sub(a.z, b.z),
        }
    }
}
/// a s, component by component.
#[inline(always)]
unsafe fn wscale<L: Lanes>(a: W<L::F>, s: L::F) -> W<L::F> {
    unsafe {
        W {
            x: L::mul(a.x, s),
            y: L::mul(a.y, s),
            z: L::mul(a.z, s),
        }
    }
}
/// (a_x b_x + a_y b_y) + a_z b_z, nalgebra's order for a 3-vector.
#[inline(always)]
unsafe fn dot<L: Lanes>(a: W<L::F>, b: W<L::F>) -> L::F {
    unsafe { L::add(L::add(L::mul(a.x, b.x), L::mul(a.y, b.y)), L::mul(a.z, b.z)) }
}
/// a × b, nalgebra's order.
#[inline(always)]
unsafe fn cross<L: Lanes>(a: W<L::F>, b: W<L::F>) -> W<L::F> {
    unsafe {
        W {
            x: L::sub(L::mul(a.y, b.z), L::mul(a.z, b.y)),
            y: L::sub(L::mul(a.z, b.x), L::mul(a.x, b.z)),
            z: L::sub(L::mul(a.x, b.y), L::mul(a.y, b.x)),
        }
    }
}
#[inline(always)]
unsafe fn wselect<L: Lanes>(m: L::M, a: W<L::F>, b: W<L::F>) -> W<L::F> {
    unsafe {
        W {
            x: L::select(m, a.x, b.x),
            y: L::select(m, a.y, b.y),
            z: L::select(m, a.z, b.z),
        }
    }
}
/// The pairs of one block, `L::N` at a time (see `contact::contact_force`, whose
/// operations this repeats lane by lane).
///
/// `PERIODIC` = false leaves the minimum image out (a silo: `step.images` has no periodic
/// axis, which `System::pair_forces` asserts): the four tests of `images` per vector of pairs
/// were about 8 instructions per particle-step (callgrind, silo-paper).
///
/// # Safety
/// The CPU has `L`'s features; every entry of `pairs.i` and `pairs.j` is < input.len();
/// every slice of `pairs` and `out` is pairs.i.len() long.
#[inline(always)]
pub(super) unsafe fn pairs<L: Lanes, const PERIODIC: bool>(
    law: &LaneLaw,
    step: &PairStep,
    input: &[PairInput],
    pairs: &PairSlice,
    out: &mut PairBlock,
) {
    // SAFETY (the whole body): the features are the caller's; k + l < n for every lane l
    // of `live` (and of every mask inside it); indices < input.len()
    unsafe {
        let PairStep {
            mu,
            cap,
            dt,
            ref images,
        } = *step;
        let base = input.as_ptr() as *const f64;
        let (kn, kt) = (L::splat(law.kn), L::splat(law.kt));
        let (gamma_n, gamma_t) = (L::splat(law.gamma_n), L::splat(law.gamma_t));
        let (mu, dt) = (L::splat(mu), L::splat(dt));
        let (one, zero) = (L::splat(1.0), L::splat(0.0));
        let zero3 = W {
            x: zero,
            y: zero,
            z: zero,
        };
        let n = pairs.i.len();
        let mut k = 0;
        while k < n {
            let count = (n - k).min(L::N);
            let live = L::first(count);
            let full = count == L::N;
            let (idx_i, idx_j) = (pairs.i.as_ptr().add(k), pairs.j.as_ptr().add(k));
            // x, y, z and v_x of each partner
            let [xi, yi, zi, vxi] = L::records4(count, idx_i, base, POS);
            let [xj, yj, zj, vxj] = L::records4(count, idx_j, base, POS);
            let (pos_i, pos_j) = (
                W {
                    x: xi,
                    y: yi,
                    z: zi,
                },
                W {
                    x: xj,
                    y: yj,
                    z: zj,
                },
            );
            // eq A.1: the pairs that touch, at the minimum image (`Domain::min_image_velocity`,
            // its operations in its order) where the scene is periodic
            let mut d = wsub::<L>(pos_i, pos_j);
            let mut image_vx = None;
            if PERIODIC && let Some(le) = images.lees_edwards {
                let (ly, offset) = (L::splat(le.ly), L::splat(le.offset));
                let shifts = L::round(L::div(d.y, ly));
                d.y = L::sub(d.y, L::mul(shifts, ly));
                d.x = L::sub(d.x, L::mul(shifts, offset));
                image_vx = Some(L::mul(L::mul(shifts, L::splat(le.shear_rate)), ly));
            }
            if PERIODIC && let Some(l) = images.length[0] {
                let l = L::splat(l);
                d.x = L::sub(d.x, L::mul(l, L::round(L::div(d.x, l))));
            }
            if PERIODIC && let Some(l) = images.length[1] {
                let l = L::splat(l);
                d.y = L::sub(d.y, L::mul(l, L::round(L::div(d.y, l))));
            }
            if PERIODIC && let Some(l) = images.length[2] {
                let l = L::splat(l);
                d.z = L::sub(d.z, L::mul(l, L::round(L::div(d.z, l))));
            }
            let r2 = dot::<L>(d, d);
            let sum = L::load(live, pairs.diameter.as_ptr().add(k));
            let m = L::lt(live, r2, L::mul(sum, sum));
            let (hist_x, hist_y, hist_z) = (
                out.hist[0].as_mut_ptr().add(k),
                out.hist[1].as_mut_ptr().add(k),
                out.hist[2].as_mut_ptr().add(k),
            );
            let records = out.out.as_mut_ptr().add(k);
            if L::none(m) {
                store_in::<L>(full, live, hist_x, zero);
                store_in::<L>(full, live, hist_y, zero);
                store_in::<L>(full, live, hist_z, zero);
                L::store_records(live, records, &[zero; 6]);
                k += L::N;
                continue;
            }
            // v_y, v_z, s_x, s_y and s_z (s = a ω) of each partner
            let [vyi, vzi, sxi, syi] = L::records4(count, idx_i, base, VEL + 1);
            let [vyj, vzj, sxj, syj] = L::records4(count, idx_j, base, VEL + 1);
            let (szi, szj) = (
                L::record1(count, idx_i, base, SPIN + 2),
                L::record1(count, idx_j, base, SPIN + 2),
            );
            let vel_i = W {
                x: vxi,
                y: vyi,
                z: vzi,
            };
            let vel_j = W {
                x: vxj,
                y: vyj,
                z: vzj,
            };
            let spin_i = W {
                x: sxi,
                y: syi,
                z: szi,
            };
            let spin_j = W {
                x: sxj,
                y: syj,
                z: szj,
            };
            let meff = L::load(m, pairs.meff.as_ptr().add(k));
            let r = L::sqrt(r2);
            let delta = L::sub(sum, r);
            let nrm = wscale::<L>(d, L::div(one, r));
            let mut v_ij = wsub::<L>(vel_i, vel_j);
            if let Some(dvx) = image_vx {
                // the image of j across the sheared boundary moves γ̇ L_y faster
                v_ij.x = L::sub(v_ij.x, dvx);
            }
            let spin_sum = wadd::<L>(spin_i, spin_j);
            // A.2-A.3
            let vn_s = dot::<L>(v_ij, nrm);
            let vn = wscale::<L>(nrm, vn_s);
            let vt = wsub::<L>(wsub::<L>(v_ij, vn), cross::<L>(spin_sum, nrm));
            // A.4: u += (v_t − (u·v_ij) r_ij / r_ij²) dt (r_ij² recomputed as the scalar does)
            let mut u = W {
                x: L::load(m, hist_x),
                y: L::load(m, hist_y),
                z: L::load(m, hist_z),
            };
            let r2_again = dot::<L>(d, d);
            u = wadd::<L>(
                u,
                wscale::<L>(
                    wsub::<L>(vt, wscale::<L>(d, L::div(dot::<L>(u, v_ij), r2_again))),
                    dt,
                ),
            );
            // coefficients (`LaneLaw::coeffs`)
            let (ckn, ccn, ckt, cct) = if law.hertzian {
                let f = L::sqrt(L::div(delta, sum));
                (
                    L::mul(f, kn),
                    L::mul(L::mul(f, gamma_n), meff),
                    L::mul(f, kt),
                    L::mul(L::mul(f, gamma_t), meff),
                )
            } else {
                (kn, L::mul(gamma_n, meff), kt, L::mul(gamma_t, meff))
            };
            // A.5
            let fn_s = L::sub(L::mul(ckn, delta), L::mul(ccn, vn_s));
            let f_n = wscale::<L>(nrm, fn_s);
            let limit = L::mul(mu, L::abs(fn_s));
            let limit2 = L::mul(limit, limit);
            let kt_positive = L::gt(m, ckt, zero);
            // g = −F_t (A.6 with the sign folded: IEEE rounding is symmetric, so every
            // negation of the scalar kernel is exact here)
            let g = match cap {
                TangentialCap::SpringAndDamping => {
                    let g = wadd::<L>(wscale::<L>(u, ckt), wscale::<L>(vt, cct));
                    let g2 = dot::<L>(g, g);
                    let slide = L::gt(m, g2, limit2);
                    if L::none(slide) {
                        g // the square root and divisions only where a lane slides
                    } else {
                        let g_slid = wscale::<L>(g, L::div(limit, L::sqrt(g2)));
                        let g = wselect::<L>(slide, g_slid, g);
                        // u = −(F_t + v_t c_t)/k_t = (g − v_t c_t)/k_t while sliding
                        let u_slid = W {
                            x: L::div(L::sub(g.x, L::mul(vt.x, cct)), ckt),
                            y: L::div(L::sub(g.y, L::mul(vt.y, cct)), ckt),
                            z: L::div(L::sub(g.z, L::mul(vt.z, cct)), ckt),
                        };
                        u = wselect::<L>(L::and(slide, kt_positive), u_slid, u);
                        g
                    }
                }
                TangentialCap::Spring => {
                    let spring = wscale::<L>(u, ckt);
                    let s2 = dot::<L>(spring, spring);
                    let slide = L::gt(m, s2, limit2);
                    let g_stick = wadd::<L>(spring, wscale::<L>(vt, cct));
                    if L::none(slide) {
                        g_stick
                    } else {
                        let g_slid = wscale::<L>(spring, L::div(limit, L::sqrt(s2)));
                        let u_slid = W {
                            x: L::div(g_slid.x, ckt),
                            y: L::div(g_slid.y, ckt),
                            z: L::div(g_slid.z, ckt),
                        };
                        u = wselect::<L>(L::and(slide, kt_positive), u_slid, u);
                        wselect::<L>(slide, g_slid, g_stick)
                    }
                }
            };
            let total = wsub::<L>(f_n, g);
            // n × F_t = g × n (exact, see above)
            let nft = cross::<L>(g, nrm);
            let (u, total, nft) = (
                wselect::<L>(m, u, zero3),
                wselect::<L>(m, total, zero3),
                wselect::<L>(m, nft, zero3),
            );
            store_in::<L>(full, live, hist_x, u.x);
            store_in::<L>(full, live, hist_y, u.y);
            store_in::<L>(full, live, hist_z, u.z);
            L::store_records(
                live,
                records,
                &[total.x, total.y, total.z, nft.x, nft.y, nft.z],
            );
            k += L::N;
        }
    }
}

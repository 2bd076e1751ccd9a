//! The pair kernel: the force of every pair of a block of the half neighbour list.
//!
//! Three implementations of one computation (`contact::contact_force` on the pair's
//! kinematics, eqs A.1-A.6):
//!
//! * `Scalar`: one pair at a time (in `System::pair_forces`), any contact law, periodic
//!   boundaries included;
//! * `Avx512` (eight pairs at a time) and `Avx2` (four): one vector body (`lanes`) at two
//!   lane widths (`avx512`, `avx2`: the CPU features detected at run time), for the
//!   appendix's laws (linear and Hertzian spring-dashpot, [`LaneLaw`]), in a silo and in a
//!   periodic (Lees-Edwards) box alike: the minimum image is taken lane by lane. Branch-free:
//!   the contact test and the Coulomb cap are lane masks; partners' data are loaded from
//!   the 88-byte `PairInput` records.
//!
//! The vector kernels perform, lane by lane, the same IEEE operations in the same order as
//! the scalar one (no fused multiply-add, the same association of every sum), so all three
//! give bitwise identical forces and histories (`tests/determinism.rs` runs a discharge
//! with each and compares every bit). Numerics only: no I/O.

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
#[cfg(target_arch = "x86_64")]
mod lanes;

use super::contact::{ContactModel, LaneLaw, TangentialCap};
use super::system::{Domain, PairInput};

/// What the kernel writes of one pair: the force on i (minus the force on j), m g, and
/// n × F_t (the torque on each partner is −a n × F_t), zero when the pair is not touching.
/// 48 bytes, unpadded: padded to a 64-byte line (so that the second partner's sum read one
/// line per pair) it was 2 % slower on silo-paper (more bytes written and read per pair
/// outweigh the records that straddle two lines; AVX2, AMD Zen 3, 2026-12-23).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub(super) struct PairOut([f64; PairOut::LEN]);

impl PairOut {
    /// f64 per record.
    pub(super) const LEN: usize = 6;

    #[inline(always)]
    pub(super) fn new(force: super::V3, n_cross_ft: super::V3) -> Self {
        PairOut([
            force.x,
            force.y,
            force.z,
            n_cross_ft.x,
            n_cross_ft.y,
            n_cross_ft.z,
        ])
    }
    #[inline(always)]
    pub(super) fn force(&self) -> super::V3 {
        super::V3::new(self.0[0], self.0[1], self.0[2])
    }

    /// Particle i's share of the pair records: `fi` (gravity and walls, m g) plus the sum
    /// of its own row (pairs (i, j), summed from zero in list order) minus the force of
    /// each pair (j, i) in `rev` order, and the sum Σ n × F_t of both (row first), which
    /// the torque needs (−a Σ n × F_t). The six components are added as one array (the
    /// compiler adds them two or four at a time): each component sees the same additions
    /// in the same order as three-vector sums, and x − y is x + (−y) exactly, so the
    /// result is bitwise that of the three-vector form.
    ///
    /// # Safety
    /// Every entry of `rev` is `LEN` × the index of a record of `out` (the neighbour list's
    /// reverse index, checked where it is built: `System::select_contacts`). The reverse
    /// records are read without a bounds check: 11 instructions per particle-step
    /// (callgrind, silo-paper).
    #[inline(always)]
    pub(super) unsafe fn sum_for_particle(
        fi: super::V3,
        row: &[PairOut],
        rev: &[u32],
        out: &[PairOut],
    ) -> (super::V3, super::V3) {
        let mut acc = [0.0f64; 6];
        for o in row {
            for (a, x) in acc.iter_mut().zip(o.0) {
                *a += x;
            }
        }
        let mut s = [
            fi.x + acc[0],
            fi.y + acc[1],
            fi.z + acc[2],
            acc[3],
            acc[4],
            acc[5],
        ];
        let base = out.as_ptr() as *const f64;
        for &offset in rev {
            // SAFETY: offset / LEN < out.len(), the caller's contract; PairOut is repr(C)
            // over [f64; LEN]
            let o = unsafe { &*(base.add(offset as usize) as *const [f64; Self::LEN]) };
            let signed = [-o[0], -o[1], -o[2], o[3], o[4], o[5]];
            for (a, x) in s.iter_mut().zip(signed) {
                *a += x;
            }
        }
        (
            super::V3::new(s[0], s[1], s[2]),
            super::V3::new(s[3], s[4], s[5]),
        )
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

/// The periodic images of a scene, as the vector kernels take them (`Domain`'s periodic
/// axes and Lees-Edwards shift): the box length of each periodic axis (d), and for
/// Lees-Edwards L_y (d), the image's x offset (d) and γ̇ (sqrt(g/d)).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Images {
    pub(super) length: [Option<f64>; 3],
    pub(super) lees_edwards: Option<ShearImage>,
}

/// The Lees-Edwards part of [`Images`].
#[derive(Clone, Copy, Debug)]
pub(super) struct ShearImage {
    pub(super) ly: f64,
    pub(super) offset: f64,
    pub(super) shear_rate: f64,
}

impl Images {
    pub(super) fn of(domain: &Domain) -> Self {
        let l = domain.hi - domain.lo;
        Images {
            length: std::array::from_fn(|ax| domain.periodic[ax].then_some(l[ax])),
            lees_edwards: domain.lees_edwards.map(|le| ShearImage {
                ly: l.y,
                offset: le.offset,
                shear_rate: le.shear_rate,
            }),
        }
    }
}

/// What every pair of a step shares beyond the contact law: the friction coefficient μ,
/// what the Coulomb limit caps, the time step (sqrt(d/g)) and the periodic images.
#[derive(Clone, Copy, Debug)]
pub(super) struct PairStep {
    pub(super) mu: f64,
    pub(super) cap: TangentialCap,
    pub(super) dt: f64,
    pub(super) images: Images,
}

/// Which implementation evaluates the pair forces (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PairKernel {
    Scalar,
    Avx2,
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
        [PairKernel::Avx512, PairKernel::Avx2]
            .into_iter()
            .find(|k| k.available(model, domain))
            .unwrap_or(PairKernel::Scalar)
    }

    /// Whether this kernel can evaluate `model` in `domain` on this machine.
    pub fn available<M: ContactModel>(self, model: &M, domain: &Domain) -> bool {
        match self {
            PairKernel::Scalar => true,
            PairKernel::Avx2 | PairKernel::Avx512 => {
                let _ = domain; // every domain: the lanes take periodic images too
                model.lane_law().is_some() && self.features_detected()
            }
        }
    }

    /// Evaluates the block's pairs (`pairs`: the block's slice of the list) if this kernel
    /// is a vector one for `model`; returns false otherwise (the caller's loop does it).
    /// `PERIODIC` = false: the scene has no periodic axis (`pair_forces` asserts it), and
    /// the minimum image is left out.
    ///
    /// # Safety
    /// Every entry of `pairs.i` and `pairs.j` is below `input.len()` (the contact list's
    /// invariant, checked once per contact selection where the list is built:
    /// `System::select_contacts`). Checking it here, per block and step, was 1.2 % of the
    /// silo-paper discharge's time (`perf record -e cpu-clock`, one thread).
    #[inline]
    pub(super) unsafe fn run<M: ContactModel, const PERIODIC: bool>(
        self,
        model: &M,
        step: &PairStep,
        input: &[PairInput],
        pairs: &PairSlice,
        out: &mut PairBlock,
    ) -> bool {
        #[cfg(target_arch = "x86_64")]
        if let (PairKernel::Avx2 | PairKernel::Avx512, Some(law)) = (self, model.lane_law()) {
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
            // SAFETY: `available` checked the CPU features (a system's kernel comes from
            // `fastest`, which checks them); the slices are checked above, the indices are
            // the caller's contract.
            unsafe {
                if self == PairKernel::Avx512 {
                    avx512::pairs::<PERIODIC>(&law, step, input, pairs, out)
                } else {
                    avx2::pairs::<PERIODIC>(&law, step, input, pairs, out)
                }
            };
            return true;
        }
        let _ = (model, step, input, pairs, out);
        false
    }

    /// Whether this CPU has the kernel's instructions.
    fn features_detected(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            match self {
                PairKernel::Scalar => true,
                PairKernel::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
                PairKernel::Avx512 => {
                    std::arch::is_x86_feature_detected!("avx512f")
                        && std::arch::is_x86_feature_detected!("avx512vl")
                        && std::arch::is_x86_feature_detected!("avx2")
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self == PairKernel::Scalar
        }
    }
}

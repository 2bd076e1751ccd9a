//! The DEM system and its time step.
//!
//! Layout: structure of arrays, particles kept sorted by neighbour cell (re-sorted at every
//! list rebuild), half neighbour list (pairs i < j) with a Verlet skin, and a contact list
//! of its pairs within a smaller contact skin (selected from the Verlet list again, without
//! a cell search, when a particle has moved half of that), which the force evaluation
//! visits.
//!
//! Determinism: the pair kernel writes one force per pair (each pair is owned by exactly
//! one task), and a second pass sums, for every particle, its pair forces and wall forces in
//! a fixed order. No floating-point sum depends on how work is split among threads, so a
//! run is bitwise identical for any thread count.
//!
//! Step (velocity Verlet, forces at whole steps):
//! `v += F/m dt/2; x += v dt; [rebuild]; F = F(x, v); v += F/m dt/2` (same for ω with the
//! torque and I = 2/5 m a²). Contact history (eq A.4) is advanced with the half-step
//! velocities, as in LAMMPS/LIGGGHTS.

use super::V3;
use super::contact::{ContactKinematics, ContactModel, TangentialCap, contact_force};
use super::pair_kernel::{Images, PairBlock, PairKernel, PairOut, PairSlice, PairStep};
use super::walls::{Wall, WallShape};
use rayon::prelude::*;

/// Particle state, structure of arrays. Index order changes at rebuilds; `id` is stable.
#[derive(Clone, Debug, Default)]
pub struct Particles {
    pub id: Vec<u32>,
    /// Centre, d.
    pub pos: Vec<V3>,
    /// Velocity, sqrt(g d).
    pub vel: Vec<V3>,
    /// Angular velocity, 1/sqrt(d/g).
    pub omega: Vec<V3>,
    /// Force of the last evaluation, m g.
    pub force: Vec<V3>,
    /// Torque of the last evaluation, m g d.
    pub torque: Vec<V3>,
    /// Radius, d.
    pub radius: Vec<f64>,
    /// Mass, m.
    pub mass: Vec<f64>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.pos.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
    /// Appends a particle at rest in force balance (forces are computed later).
    pub fn push(&mut self, id: u32, pos: V3, vel: V3, omega: V3, radius: f64, mass: f64) {
        self.id.push(id);
        self.pos.push(pos);
        self.vel.push(vel);
        self.omega.push(omega);
        self.force.push(V3::zeros());
        self.torque.push(V3::zeros());
        self.radius.push(radius);
        self.mass.push(mass);
    }
    /// Keeps only the particles at `order` (new index -> old index), in that order.
    fn permute(&mut self, order: &[u32]) {
        fn take<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            *v = order.iter().map(|&k| v[k as usize]).collect();
        }
        take(&mut self.id, order);
        take(&mut self.pos, order);
        take(&mut self.vel, order);
        take(&mut self.omega, order);
        take(&mut self.force, order);
        take(&mut self.torque, order);
        take(&mut self.radius, order);
        take(&mut self.mass, order);
    }
}

/// The box that the cell grid covers, with optional periodicity per axis. Particles outside
/// a non-periodic extent are binned into the edge cells (correct, only slower).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Domain {
    pub lo: V3,
    pub hi: V3,
    pub periodic: [bool; 3],
    /// Lees-Edwards images for simple shear (flow x, gradient y; every axis periodic).
    pub lees_edwards: Option<LeesEdwards>,
}

/// Lees-Edwards boundaries (Lees & Edwards 1972, paper ref 34) for the streaming velocity
/// u = γ̇ (y − y_lo) x̂: the periodic image one box length L_y above a particle is displaced
/// by `offset` in x and moves `γ̇ L_y` faster, the convention of a LAMMPS triclinic box whose
/// xy tilt grows at `fix deform ... xy erate γ̇` with `remap v`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LeesEdwards {
    /// γ̇, sqrt(g/d).
    pub shear_rate: f64,
    /// The current x displacement of the image above, in [0, L_x), d.
    pub offset: f64,
}

impl Domain {
    /// Whether any axis is periodic (a silo has none: no minimum image, no wrapping).
    fn any_periodic(&self) -> bool {
        self.periodic != [false; 3]
    }
    fn length(&self) -> V3 {
        self.hi - self.lo
    }
    /// How far the Lees-Edwards image has moved along x since its offset was `offset_then`
    /// (the shorter way round the box, d): a pair across the sheared boundary moves by it
    /// too. None without Lees-Edwards boundaries.
    fn offset_change_since(&self, offset_then: f64) -> Option<f64> {
        let le = self.lees_edwards?;
        let lx = self.hi.x - self.lo.x;
        let shift = (le.offset - offset_then).rem_euclid(lx);
        Some(shift.min(lx - shift))
    }
    /// Minimum-image displacement along periodic axes.
    #[inline(always)]
    fn min_image(&self, d: V3) -> V3 {
        self.min_image_velocity(d).0
    }
    /// The minimum-image displacement x_i − x_j and the velocity of the image of j relative
    /// to j's own (nonzero only across a Lees-Edwards boundary).
    #[inline(always)]
    fn min_image_velocity(&self, mut d: V3) -> (V3, V3) {
        if !self.any_periodic() {
            return (d, V3::zeros());
        }
        let mut dv = V3::zeros();
        if let Some(le) = self.lees_edwards {
            let ly = self.hi.y - self.lo.y;
            // ties to even, as the vector kernels' rounding instruction does
            let images = round_ties_even(d.y / ly);
            d.y -= images * ly;
            d.x -= images * le.offset;
            dv.x = images * le.shear_rate * ly;
        }
        for ax in 0..3 {
            if self.periodic[ax] {
                let l = self.hi[ax] - self.lo[ax];
                d[ax] -= l * round_ties_even(d[ax] / l);
            }
        }
        (d, dv)
    }
    /// Puts `p` back into the box; across a Lees-Edwards boundary the particle enters at
    /// the image position with the image's velocity.
    fn wrap(&self, p: &mut V3, v: &mut V3) {
        // floor and rem_euclid are library calls on baseline x86-64: skipped (same bits)
        // for the particles still inside, nearly all of them at each step
        if let Some(le) = self.lees_edwards {
            let ly = self.hi.y - self.lo.y;
            let t = (p.y - self.lo.y) / ly;
            let images = if (0.0..1.0).contains(&t) {
                0.0
            } else {
                t.floor()
            };
            if images != 0.0 {
                p.y -= images * ly;
                p.x -= images * le.offset;
                v.x -= images * le.shear_rate * ly;
            }
        }
        for ax in 0..3 {
            if self.periodic[ax] {
                let l = self.hi[ax] - self.lo[ax];
                let r = p[ax] - self.lo[ax];
                let r = if (0.0..l).contains(&r) {
                    r
                } else {
                    r.rem_euclid(l)
                };
                p[ax] = self.lo[ax] + r;
            }
        }
    }
}

/// `x.round_ties_even()` without the library call it is on baseline x86-64 (no SSE4.1
/// `roundsd`): adding and subtracting 1.5 × 2⁵² rounds to an integer in the current
/// (round-to-nearest-even) mode, exactly, for |x| < 2⁵¹ (with x's sign on a zero);
/// larger values go to the library.
#[inline(always)]
fn round_ties_even(x: f64) -> f64 {
    const SHIFT: f64 = 6_755_399_441_055_744.0; // 1.5 × 2⁵²
    if x.abs() < 2_251_799_813_685_248.0 {
        // 2⁵¹
        // the sign of x on a zero result, as the library gives −0.0 for −0.3
        ((x + SHIFT) - SHIFT).copysign(x)
    } else {
        x.round_ties_even()
    }
}

/// A particle removed below the removal height (discharged through the orifice).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RemovalEvent {
    pub id: u32,
    /// Simulated time of removal, sqrt(d/g).
    pub time: f64,
    pub mass: f64,
}

/// Settings of a system that are not particles, walls or contact models.
#[derive(Clone, Debug)]
pub struct SystemConfig {
    /// Time step, sqrt(d/g).
    pub dt: f64,
    /// Gravity, g (unit length by the reduced-unit convention, any direction).
    pub gravity: V3,
    /// Verlet skin, d. The list is rebuilt when a particle has moved skin/2.
    pub skin: f64,
    /// Skin of the contact list, d: the force evaluation visits only the Verlet list's
    /// pairs closer than a_i + a_j + contact_skin, selected from the list again when a
    /// particle has moved contact_skin/2 since the last selection (a list of the list:
    /// `skin` sets how often the cell search runs, this how many pairs each step visits).
    /// At or above `skin` every pair of the Verlet list is visited. The results do not
    /// depend on it: a pair left out is apart, exerts no force and has no history, as the
    /// kernel would have found.
    pub contact_skin: f64,
    /// Integrate rotation (off: spheres translate only, torques ignored).
    pub rotation: bool,
    /// Particles whose centre falls below this height are removed and counted.
    pub removal_z: Option<f64>,
    pub domain: Domain,
    /// What the Coulomb limit caps in every contact (pairs and walls).
    pub tangential_cap: TangentialCap,
}

/// Three components per pair in three arrays (structure of arrays), so that the pair
/// kernel loads and stores eight pairs' components at once.
#[derive(Clone, Debug, Default)]
pub(super) struct PairVectors {
    pub(super) x: Vec<f64>,
    pub(super) y: Vec<f64>,
    pub(super) z: Vec<f64>,
}

impl PairVectors {
    fn with_capacity(n: usize) -> Self {
        PairVectors {
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            z: Vec::with_capacity(n),
        }
    }
    #[inline(always)]
    fn get(&self, k: usize) -> V3 {
        V3::new(self.x[k], self.y[k], self.z[k])
    }
    fn push(&mut self, v: V3) {
        self.x.push(v.x);
        self.y.push(v.y);
        self.z.push(v.z);
    }
}

/// What the pair kernel reads of one particle, gathered once per force evaluation so that
/// a partner is one contiguous 88-byte record instead of five arrays (`repr(C)`: the
/// vector kernel gathers its fields by offset, `pair_simd::FIELD_*`).
#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
pub(super) struct PairInput {
    pub(super) pos: V3,
    pub(super) vel: V3,
    /// a ω (zero without rotation), sqrt(g d).
    pub(super) spin: V3,
    pub(super) radius: f64,
    pub(super) mass: f64,
}

impl PairInput {
    /// The record of a particle at position `x`, velocity `v`, spin `w` (zero spin
    /// without `rotation`).
    #[inline(always)]
    fn of(x: V3, v: V3, w: V3, radius: f64, mass: f64, rotation: bool) -> Self {
        PairInput {
            pos: x,
            vel: v,
            spin: if rotation { w * radius } else { V3::zeros() },
            radius,
            mass,
        }
    }
    /// The record's moving part (position, velocity, spin) updated in place; its radius
    /// and mass are constant between rebuilds (writing the whole record cost 39
    /// instructions per particle-step, callgrind, silo-paper).
    #[inline(always)]
    fn move_to(&mut self, x: V3, v: V3, w: V3, radius: f64, rotation: bool) {
        self.pos = x;
        self.vel = v;
        if rotation {
            self.spin = w * radius;
        }
    }
}

/// What one particle's first half kick and drift need: `kick_and_drift`'s body, which the
/// fused pass of `sum_forces` calls too, so that the two are the same operations.
struct Drift<'a> {
    domain: &'a Domain,
    /// Any periodic axis (decided once per step: a per-particle test costs ~1 %).
    wrap: bool,
    rotation: bool,
    dt: f64,
    /// Per particle [0.5 dt / m, 0.5 dt / I] (`System::kick`).
    kick: &'a [[f64; 2]],
    /// Positions at the last rebuild (empty before the first).
    at_build: &'a [V3],
    /// Positions at the last contact selection (empty when every pair is visited).
    at_selection: &'a [V3],
    radius: &'a [f64],
}

impl Drift<'_> {
    /// Particle i's half kick by its force and torque, drift, wrap into the box and pair
    /// kernel record (`q`); returns its squared displacement since the last rebuild and its
    /// height.
    #[inline(always)]
    fn particle(
        &self,
        i: usize,
        force: V3,
        torque: V3,
        state: (&mut V3, &mut V3, &mut V3),
        q: &mut PairInput,
    ) -> Moved {
        let own = DriftOwn {
            kick: self.kick[i],
            radius: self.radius[i],
            at_build: self.at_build.get(i),
            at_selection: self.at_selection.get(i),
        };
        match (self.rotation, self.wrap) {
            (true, false) => self.particle_of::<true, false>(own, force, torque, state, q),
            (true, true) => self.particle_of::<true, true>(own, force, torque, state, q),
            (false, false) => self.particle_of::<false, false>(own, force, torque, state, q),
            (false, true) => self.particle_of::<false, true>(own, force, torque, state, q),
        }
    }

    /// `particle` with what it reads of the particle's own arrays already taken
    /// (`ForceSum::block` takes them from per-block slices), and `rotation` (`ROT`) and
    /// `wrap` (`WRAP`) as constants of the instance: tested at run time they cost 24
    /// instructions per particle-step in `ForceSum` (callgrind, silo-paper).
    #[inline(always)]
    fn particle_of<const ROT: bool, const WRAP: bool>(
        &self,
        own: DriftOwn,
        force: V3,
        torque: V3,
        (x, v, w): (&mut V3, &mut V3, &mut V3),
        q: &mut PairInput,
    ) -> Moved {
        debug_assert!(ROT == self.rotation && WRAP == self.wrap);
        let [kv, kw] = own.kick;
        *v += force * kv;
        if ROT {
            *w += torque * kw;
        }
        *x += *v * self.dt;
        if WRAP {
            self.domain.wrap(x, v);
        }
        // radius and mass of the record stay those of the last `gather_input`, at the last
        // rebuild (the order only changes there)
        q.move_to(*x, *v, *w, own.radius, ROT);
        Moved {
            max_disp2: self.displacement2::<WRAP>(own.at_build, x, f64::INFINITY),
            max_disp2_selection: self.displacement2::<WRAP>(own.at_selection, x, 0.0),
            min_z: x.z,
        }
    }

    /// Squared displacement (minimum image, d²) of position `x` from `x0`, or `none`
    /// without a reference position. Written out, not `map_or`: the closure was not
    /// inlined (28 instructions per particle-step, callgrind); without periodic axes
    /// `min_image` is the identity.
    #[inline(always)]
    fn displacement2<const WRAP: bool>(&self, x0: Option<&V3>, x: &V3, none: f64) -> f64 {
        match x0 {
            Some(x0) if WRAP => self.domain.min_image(*x - x0).norm_squared(),
            Some(x0) => (*x - x0).norm_squared(),
            None => none,
        }
    }
}

/// What `Drift::particle` reads of one particle's own arrays: its half-kick factors
/// [0.5 dt / m, 0.5 dt / I], radius (d) and positions at the last rebuild and selection.
#[derive(Clone, Copy)]
struct DriftOwn<'a> {
    kick: [f64; 2],
    radius: f64,
    at_build: Option<&'a V3>,
    at_selection: Option<&'a V3>,
}

/// Particles per task of `sum_forces`.
const FORCE_SUM_BLOCK: usize = 256;

/// One block of `sum_forces`: force, torque, velocity, ω, wall history, wall force,
/// position, pair kernel record.
type ForceSumBlock<'a> = (
    (
        (
            (
                (((&'a mut [V3], &'a mut [V3]), &'a mut [V3]), &'a mut [V3]),
                &'a mut [V3],
            ),
            &'a mut [V3],
        ),
        &'a mut [V3],
    ),
    &'a mut [PairInput],
);

/// One particle of `sum_forces`: force, torque, velocity, ω, the block's wall slots
/// (history, force) with the index of the particle's first, position, pair kernel record.
type ForceSumParticle<'a> = (
    &'a mut V3,
    &'a mut V3,
    &'a mut V3,
    &'a mut V3,
    (&'a mut [V3], &'a mut [V3], usize),
    &'a mut V3,
    &'a mut PairInput,
);

/// What pass 2 of the force evaluation (`System::sum_forces`) reads: per particle,
/// gravity + walls + its pair records, then the kicks and (fused) the next drift.
struct ForceSum<'a, M: ContactModel> {
    mass: &'a [f64],
    gravity: V3,
    walls: &'a [Wall],
    wall_models: &'a [M],
    wall_near: &'a [u32],
    rotation: bool,
    cap: TangentialCap,
    dt: f64,
    nl: &'a NeighborList,
    /// Whether to apply the step's second half kick.
    kick: bool,
    /// The next step's drift; its radii and half-kick factors serve the sum and this
    /// step's second half kick too.
    drift: Drift<'a>,
    /// Wall slots per particle.
    stride: usize,
}

impl<M: ContactModel> ForceSum<'_, M> {
    /// Whether this CPU has every feature `block_avx2` is compiled for.
    fn avx2_detected() -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
                && std::arch::is_x86_feature_detected!("bmi1")
                && std::arch::is_x86_feature_detected!("bmi2")
                && std::arch::is_x86_feature_detected!("lzcnt")
                && std::arch::is_x86_feature_detected!("popcnt")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    /// `block`, compiled with AVX2, FMA and BMI for a system whose pair kernel is a
    /// vector one: 18 % fewer instructions in this pass than the same blocks compiled for
    /// baseline x86-64 (1.91e9 -> 1.57e9, callgrind, silo-paper at skin 0.05, 300 steps:
    /// wider adds, three-operand forms, `tzcnt`). Rust never contracts a multiply and an add
    /// into an FMA, so every result is bitwise that of the baseline code (silo-quick's
    /// CSVs and shear-quick's stress.csv `cmp`-equal; tests/determinism.rs compares the
    /// scalar kernel, which uses the baseline `block`, with the vector ones).
    ///
    /// # Safety
    /// The CPU must have the features (`avx2_detected`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
    unsafe fn block_avx2<const FUSED: bool, const ROT: bool, const WRAP: bool>(
        &self,
        c: usize,
        b: ForceSumBlock,
    ) -> Moved {
        self.block::<FUSED, ROT, WRAP>(c, b)
    }

    /// Block c, compiled for this system's vector ISA (`vector_isa`: `block_avx2`) or for
    /// baseline x86-64, with `rotation` and the drift's `wrap` as constants.
    fn block_for<const FUSED: bool>(&self, vector_isa: bool, c: usize, b: ForceSumBlock) -> Moved {
        // off x86-64 `avx2_detected` is false: the baseline blocks only
        #[cfg(not(target_arch = "x86_64"))]
        let _ = vector_isa;
        macro_rules! run {
            ($rot:literal, $wrap:literal) => {{
                #[cfg(target_arch = "x86_64")]
                if vector_isa {
                    // SAFETY: `avx2_detected` found every feature `block_avx2` needs.
                    return unsafe { self.block_avx2::<FUSED, $rot, $wrap>(c, b) };
                }
                self.block::<FUSED, $rot, $wrap>(c, b)
            }};
        }
        match (self.rotation, self.drift.wrap) {
            (true, false) => run!(true, false),
            (true, true) => run!(true, true),
            (false, false) => run!(false, false),
            (false, true) => run!(false, true),
        }
    }

    /// Block c of `FORCE_SUM_BLOCK` particles, in order. What each particle reads of the
    /// per-particle arrays comes from the block's share of them, sliced once here: the
    /// bounds are checked per block, not per particle and array.
    #[inline(always)]
    fn block<const FUSED: bool, const ROT: bool, const WRAP: bool>(
        &self,
        c: usize,
        b: ForceSumBlock,
    ) -> Moved {
        let (((((((f, t), v), w), wh), wf), x), q) = b;
        let (r0, r1) = (c * FORCE_SUM_BLOCK, c * FORCE_SUM_BLOCK + f.len());
        let nl = self.nl;
        let own = self.drift.radius[r0..r1]
            .iter()
            .zip(&self.mass[r0..r1])
            .zip(&self.wall_near[r0..r1])
            .zip(&self.drift.kick[r0..r1])
            .zip(nl.row_start[r0..=r1].windows(2))
            .zip(nl.rev_start[r0..=r1].windows(2));
        // Some(position) exactly where `get(r0 + k)` of the whole array would give one
        let share = |a: &'_ [V3]| -> std::ops::Range<usize> { r0.min(a.len())..r1.min(a.len()) };
        let at_build = &self.drift.at_build[share(self.drift.at_build)];
        let at_selection = &self.drift.at_selection[share(self.drift.at_selection)];
        // the wall slots are indexed only for a particle with walls in reach (few of them):
        // slicing them per particle cost 9 instructions per particle-step (callgrind)
        let particles = f.iter_mut().zip(t).zip(v).zip(w).zip(x).zip(q);
        let mut moved = Moved::none();
        for (k, ((((((f, t), v), w), x), q), own)) in particles.zip(own).enumerate() {
            let (((((&radius, &mass), &near), &kick), row), rev) = own;
            let own = SumOwn {
                mass,
                near,
                // SAFETY: row_start and rev_start are non-decreasing and end at out.len()
                // and rev_offset.len() (`select_contacts`, their only writer, asserts it):
                // the two slices' bounds checks were 10 instructions per particle-step
                // (callgrind, silo-paper)
                row: unsafe { nl.out.get_unchecked(row[0] as usize..row[1] as usize) },
                rev: unsafe {
                    nl.rev_offset
                        .get_unchecked(rev[0] as usize..rev[1] as usize)
                },
                drift: DriftOwn {
                    kick,
                    radius,
                    at_build: at_build.get(k),
                    at_selection: at_selection.get(k),
                },
            };
            let slots = (&mut *wh, &mut *wf, k * self.stride);
            let one = (f, t, v, w, slots, x, q);
            moved = Moved::max(moved, self.particle::<FUSED, ROT, WRAP>(own, one));
        }
        moved
    }

    /// One particle: gravity + walls + the pairs of its own row (summed from zero in list
    /// order) + the pairs in which it is the second partner; then, with `kick`, the
    /// step's second half kick; with `FUSED` also the next step's first half kick and
    /// drift (`Drift::particle_of`).
    #[inline(always)]
    fn particle<const FUSED: bool, const ROT: bool, const WRAP: bool>(
        &self,
        own: SumOwn,
        (f, t, v, spin, (wh, wf, first), x, q): ForceSumParticle,
    ) -> Moved {
        let a = own.drift.radius;
        let mut fi = self.gravity * own.mass;
        let mut ti = V3::zeros();
        // walls within reach at the last rebuild, lowest index first
        let mut near = own.near;
        while near != 0 {
            let k = near.trailing_zeros() as usize;
            near &= near - 1;
            let (w, u) = (&self.walls[k], &mut wh[first + k]);
            match w.shape.contact(x, a) {
                Some(c) => {
                    let kin = ContactKinematics {
                        delta: c.delta,
                        d_ij: 2.0 * a,
                        meff: own.mass,
                        reff: a,
                        n: c.n,
                        r_ij: c.r,
                        v_ij: *v,
                        spin_sum: if ROT { *spin * a } else { V3::zeros() },
                    };
                    let cf = contact_force(
                        &self.wall_models[w.model],
                        w.friction,
                        self.cap,
                        &kin,
                        u,
                        self.dt,
                    );
                    wf[first + k] = cf.total;
                    fi += cf.total;
                    ti -= c.n.cross(&cf.tangential) * a;
                }
                None => *u = V3::zeros(),
            }
        }
        // SAFETY: every reverse offset is that of a record (`select_contacts` checks it
        // when it builds them)
        let (fi, nft) = unsafe { PairOut::sum_for_particle(fi, own.row, own.rev, &self.nl.out) };
        let ti = ti - nft * a;
        if !FUSED {
            // the fused pass leaves force and torque unwritten: its own next pass (fused
            // or not) overwrites them before anything reads them (`System::advance` ends
            // on an unfused pass, and `kick_and_drift` follows one)
            *f = fi;
            *t = ti;
        }
        if self.kick {
            // the state in locals, each stored once (the same operations as in place)
            let [kv, kw] = own.drift.kick;
            let (mut vi, mut wi) = (*v, *spin);
            vi += fi * kv;
            if ROT {
                wi += ti * kw;
            }
            if FUSED {
                // the next step's `kick_and_drift` of this particle
                let mut xi = *x;
                let state = (&mut xi, &mut vi, &mut wi);
                let moved = self
                    .drift
                    .particle_of::<ROT, WRAP>(own.drift, fi, ti, state, q);
                (*x, *v, *spin) = (xi, vi, wi);
                return moved;
            }
            (*v, *spin) = (vi, wi);
        }
        Moved::none()
    }
}

/// What `ForceSum::particle` reads of one particle's own arrays: its mass (m), the walls
/// within reach (bit k: wall k), its pair records as first partner (`row`) and the record
/// offsets (`NeighborList::rev_offset`) of those in which it is the second (`rev`), and what
/// its drift reads.
struct SumOwn<'a> {
    mass: f64,
    near: u32,
    row: &'a [PairOut],
    rev: &'a [u32],
    drift: DriftOwn<'a>,
}

/// How far the particles have moved since the last rebuild and since the last contact
/// selection: the largest squared displacements (minimum image, d²), and the lowest
/// height (d).
#[derive(Clone, Copy, Debug)]
struct Moved {
    max_disp2: f64,
    max_disp2_selection: f64,
    min_z: f64,
}

impl Moved {
    fn none() -> Self {
        Moved {
            max_disp2: 0.0,
            max_disp2_selection: 0.0,
            min_z: f64::INFINITY,
        }
    }
    /// The larger displacements and the lower height of the two. Written as comparisons,
    /// not `f64::max`/`min` (whose NaN handling cost 12 instructions per particle-step,
    /// callgrind, silo-paper): the same values, a NaN never replacing a number (`b`'s NaN
    /// is not greater) and the accumulators starting from `none()`'s numbers.
    #[inline(always)]
    fn max(a: Self, b: Self) -> Self {
        let larger = |x: f64, y: f64| if y > x { y } else { x };
        Moved {
            max_disp2: larger(a.max_disp2, b.max_disp2),
            max_disp2_selection: larger(a.max_disp2_selection, b.max_disp2_selection),
            min_z: if b.min_z < a.min_z { b.min_z } else { a.min_z },
        }
    }
}

/// The Verlet list: every pair i < j closer than a_i + a_j + skin at the last rebuild, in
/// CSR form over the particle order of that rebuild (rows by first partner).
#[derive(Clone, Debug, Default)]
struct VerletList {
    row_start: Vec<u32>,
    pair_j: Vec<u32>,
    /// Contact diameter a_i + a_j (d) and reduced mass m_i m_j / (m_i + m_j) (m) per pair.
    pair_diameter: Vec<f64>,
    pair_meff: Vec<f64>,
    pos_at_build: Vec<V3>,
}

/// The contact list the force evaluation visits: the Verlet list's pairs closer than
/// a_i + a_j + contact_skin at the last selection (all of them when the contact skin is
/// off), in the Verlet list's order, half list in CSR form.
#[derive(Clone, Debug, Default)]
struct NeighborList {
    pair_i: Vec<u32>,
    pair_j: Vec<u32>,
    /// Per pair, constant between rebuilds: contact diameter a_i + a_j (d) and reduced mass
    /// m_i m_j / (m_i + m_j) (m).
    pair_diameter: Vec<f64>,
    pair_meff: Vec<f64>,
    /// Elastic tangential displacement u_t of eq A.4 per pair, oriented for (i, j), d.
    hist: PairVectors,
    /// Force on i and n × F_t per pair at the last evaluation (zero when not touching).
    out: Vec<PairOut>,
    /// Pairs of particle i as first partner: row_start[i]..row_start[i+1].
    row_start: Vec<u32>,
    /// Pairs of particle j as second partner: rev_offset[rev_start[j]..rev_start[j+1]],
    /// each the offset of the pair's record in `out` in f64 (6 × its index: the reverse sum
    /// addresses it without a multiplication, 7 instructions per particle-step, callgrind).
    rev_start: Vec<u32>,
    rev_offset: Vec<u32>,
    /// Per pair, its index in the Verlet list.
    verlet_k: Vec<u32>,
    /// Positions at the selection (empty when every pair of the Verlet list is visited).
    pos_at_selection: Vec<V3>,
}

/// Cell grid of the neighbour search.
#[derive(Clone, Debug)]
struct CellGrid {
    n: [usize; 3],
    size: V3,
    lo: V3,
    periodic: [bool; 3],
}

impl CellGrid {
    fn new(domain: &Domain, cutoff: f64) -> Self {
        let len = domain.length();
        let mut n = [1usize; 3];
        for ax in 0..3 {
            n[ax] = ((len[ax] / cutoff).floor() as usize).clamp(1, 1 << 10);
        }
        let size = V3::new(
            len.x / n[0] as f64,
            len.y / n[1] as f64,
            len.z / n[2] as f64,
        );
        CellGrid {
            n,
            size,
            lo: domain.lo,
            periodic: domain.periodic,
        }
    }
    fn coords(&self, p: &V3) -> [usize; 3] {
        let mut c = [0usize; 3];
        for ax in 0..3 {
            let k = ((p[ax] - self.lo[ax]) / self.size[ax]).floor();
            c[ax] = (k.max(0.0) as usize).min(self.n[ax] - 1);
        }
        c
    }
    fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.n[1] + c[1]) * self.n[0] + c[0]
    }
    fn count(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }
    /// Distinct cells of the 27-cell stencil around `c`, ascending. With a Lees-Edwards
    /// `offset`, the cells across the y boundary are those of the displaced image: four x
    /// cells from c_x − n − 2 (crossing up) or c_x + n − 1 (crossing down), n = ⌊offset / s_x⌋,
    /// a range that holds every partner within one cell size and is symmetric between the
    /// two rows (so each pair is found once).
    fn stencil(&self, c: [usize; 3], le_offset: Option<f64>, out: &mut Vec<usize>) {
        out.clear();
        let shift = le_offset.map(|o| (o / self.size.x).floor() as i64);
        for dz in -1i64..=1 {
            for dy in -1i64..=1 {
                let cy = c[1] as i64 + dy;
                let crossing = shift.filter(|_| cy < 0 || cy >= self.n[1] as i64);
                let xs = match crossing {
                    Some(n) if cy >= self.n[1] as i64 => -n - 2..=-n + 1,
                    Some(n) => n - 1..=n + 2,
                    None => -1..=1,
                };
                for dx in xs {
                    let d = [dx, dy, dz];
                    let mut cc = [0usize; 3];
                    let mut ok = true;
                    for ax in 0..3 {
                        let k = c[ax] as i64 + d[ax];
                        let n = self.n[ax] as i64;
                        if k < 0 || k >= n {
                            if self.periodic[ax] {
                                cc[ax] = k.rem_euclid(n) as usize;
                            } else {
                                ok = false;
                            }
                        } else {
                            cc[ax] = k as usize;
                        }
                    }
                    if ok {
                        out.push(self.index(cc));
                    }
                }
            }
        }
        out.sort_unstable();
        out.dedup();
    }
}

/// A DEM system with contact model `M` for particle pairs and one model per wall material.
#[derive(Clone, Debug)]
pub struct System<M: ContactModel> {
    pub particles: Particles,
    pub model: M,
    /// Interparticle friction coefficient μ_p.
    pub friction: f64,
    walls: Vec<Wall>,
    /// Contact models for particle-wall contacts (restitution honoured with m_eff = m).
    pub wall_models: Vec<M>,
    pub config: SystemConfig,
    /// Simulated time, sqrt(d/g).
    pub time: f64,
    pub steps: u64,
    pub rebuilds: u64,
    /// Contact selections from the Verlet list between rebuilds (`contact_skin`).
    pub selections: u64,
    pub removed: Vec<RemovalEvent>,
    wall_hist: Vec<V3>,
    /// Force of each (particle, wall) slot at the last force evaluation, m g, written only
    /// for slots in contact (`contacts` reads a slot only where the wall touches the particle
    /// at the current positions, which are those of the last evaluation): the wall contacts
    /// of the stress virial.
    wall_force: Vec<V3>,
    /// Per particle, bit k set when wall k is within `radius + skin` at the last rebuild
    /// (no other wall can be reached before the next rebuild).
    wall_near: Vec<u32>,
    /// Per particle, the half kick's factors [0.5 dt / m, 0.5 dt / I] (I = 0.4 m a²),
    /// evaluated at each rebuild with the expressions the kicks evaluated every step
    /// before (so bitwise the same): four divisions per particle and step fewer.
    kick: Vec<[f64; 2]>,
    /// The dt of `kick` (a changed `config.dt` refreshes it).
    kick_dt: f64,
    verlet: VerletList,
    nl: NeighborList,
    /// Scratch of the pair kernel: per-particle inputs.
    input: Vec<PairInput>,
    /// Which pair kernel evaluates the pair forces (chosen at construction).
    kernel: PairKernel,
    /// The Lees-Edwards offset at the last rebuild and at the last contact selection.
    offset_at_build: f64,
    offset_at_selection: f64,
    grid: CellGrid,
}

/// Error for a system that cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum SystemError {
    #[error(
        "periodic axis {axis} is {length:.3} d long, shorter than 3 neighbour cells of {cutoff:.3} d; make the box longer or the skin smaller"
    )]
    PeriodicTooShort {
        axis: usize,
        length: f64,
        cutoff: f64,
    },
    #[error("time step must be positive and finite, got {0}")]
    BadTimeStep(f64),
    #[error(
        "the particle state became non-finite at t = {time:.4} sqrt(d/g) ({quantity}) with dt = {dt:.3e} sqrt(d/g): the integration is unstable; lower time.dt (or time.dt_over_tc) or check the contact stiffness"
    )]
    NonFinite {
        time: f64,
        quantity: &'static str,
        dt: f64,
    },
    #[error("{0} walls given; at most 32 are supported")]
    TooManyWalls(usize),
    #[error("Lees-Edwards boundaries need every axis periodic")]
    LeesEdwardsNeedsPeriodic,
}

impl<M: ContactModel> System<M> {
    /// Builds the system, the neighbour list and the initial forces.
    pub fn new(
        particles: Particles,
        model: M,
        friction: f64,
        walls: Vec<Wall>,
        wall_models: Vec<M>,
        config: SystemConfig,
    ) -> Result<Self, SystemError> {
        if !(config.dt > 0.0 && config.dt.is_finite()) {
            return Err(SystemError::BadTimeStep(config.dt));
        }
        let a_max = particles.radius.iter().cloned().fold(0.5, f64::max);
        let cutoff = 2.0 * a_max + config.skin;
        let len = config.domain.length();
        for axis in 0..3 {
            if config.domain.periodic[axis] && len[axis] < 3.0 * cutoff {
                return Err(SystemError::PeriodicTooShort {
                    axis,
                    length: len[axis],
                    cutoff,
                });
            }
        }
        if config.domain.lees_edwards.is_some() && config.domain.periodic != [true; 3] {
            return Err(SystemError::LeesEdwardsNeedsPeriodic);
        }
        if walls.len() > 32 {
            return Err(SystemError::TooManyWalls(walls.len()));
        }
        let grid = CellGrid::new(&config.domain, cutoff);
        let nw = walls.len();
        let n = particles.len();
        let mut sys = System {
            particles,
            model,
            friction,
            walls,
            wall_models,
            config,
            time: 0.0,
            steps: 0,
            rebuilds: 0,
            selections: 0,
            removed: Vec::new(),
            wall_hist: vec![V3::zeros(); n * nw.max(1)],
            wall_force: Vec::new(),
            wall_near: Vec::new(),
            kick: Vec::new(),
            kick_dt: f64::NAN,
            verlet: VerletList::default(),
            nl: NeighborList::default(),
            input: Vec::new(),
            kernel: PairKernel::Scalar,
            offset_at_build: 0.0,
            offset_at_selection: 0.0,
            grid,
        };
        sys.kernel = PairKernel::fastest(&sys.model, &sys.config.domain);
        sys.rebuild();
        sys.compute_forces(false);
        Ok(sys)
    }

    /// Number of particles still in the system.
    pub fn len(&self) -> usize {
        self.particles.len()
    }
    pub fn is_empty(&self) -> bool {
        self.particles.is_empty()
    }
    /// The implementation that evaluates the pair forces (`pair_kernel`).
    pub fn pair_kernel(&self) -> PairKernel {
        self.kernel
    }

    /// Number of particle pairs in the Verlet list.
    pub fn pair_count(&self) -> usize {
        self.verlet.pair_j.len()
    }

    /// Number of particle pairs the force evaluation visits (the contact list).
    pub fn contact_list_len(&self) -> usize {
        self.nl.pair_i.len()
    }

    /// Replaces the shape of wall `k` (e.g. opens the orifice); its contact history is kept.
    /// The neighbour list is rebuilt so that the near-wall masks see the new shape.
    pub fn set_wall_shape(&mut self, k: usize, shape: WallShape) {
        self.walls[k].shape = shape;
        self.rebuild();
        self.compute_forces(false);
    }

    /// Rebuilds the neighbour list now (re-sorting particles and carrying contact history
    /// over), as happens automatically when a particle has moved half the skin.
    pub fn rebuild_neighbors(&mut self) {
        self.rebuild();
    }

    /// Walls of the system (change shapes with `set_wall_shape`).
    pub fn walls(&self) -> &[Wall] {
        &self.walls
    }

    /// Sets the friction of every wall.
    pub fn set_wall_friction(&mut self, mu: f64) {
        for w in &mut self.walls {
            w.friction = mu;
        }
    }

    /// Advances one time step (velocity Verlet: half kick, drift, forces, half kick).
    pub fn step(&mut self) {
        self.advance(1);
    }

    /// Advances up to `n` time steps, bitwise as `n` calls of [`System::step`] (each
    /// particle's operations are the same, in the same order), but with each step's second
    /// half kick and the next step's first half kick and drift in one pass over the
    /// particles (one pass fewer per step). Returns after the first step whose rebuild
    /// removed particles (`removed` grew), so that a caller sees every removal at the step
    /// it happened; returns the steps done (≥ 1 for n ≥ 1). Between calls the state is
    /// that of `step`: positions and velocities at the same time.
    pub fn advance(&mut self, n: u64) -> u64 {
        let removed_before = self.removed.len();
        // Some: the next step's first half kick and drift are done (by the fused pass)
        let mut drifted: Option<Moved> = None;
        for s in 0..n {
            let dt = self.config.dt;
            if dt.to_bits() != self.kick_dt.to_bits() {
                self.refresh_kick_factors();
            }
            let moved = match drifted.take() {
                Some(m) => m,
                None => {
                    self.shift_lees_edwards_offset();
                    self.kick_and_drift()
                }
            };
            // positions are now those of t + dt: removals found by the rebuild carry that time
            self.steps += 1;
            self.time += dt;
            if self.needs_rebuild(moved) {
                self.rebuild();
            } else if self.needs_selection(moved) {
                self.selections += 1;
                self.select_contacts_again();
            }
            self.evaluate_pairs();
            let last = s + 1 >= n || self.removed.len() > removed_before;
            if last {
                self.sum_forces::<false>(true);
                return s + 1;
            }
            // the next step's boundary offset, before its drift wraps particles
            self.shift_lees_edwards_offset();
            drifted = Some(self.sum_forces::<true>(true));
        }
        n
    }

    /// Moves the Lees-Edwards image offset on by one step (γ̇ L_y dt, modulo L_x).
    fn shift_lees_edwards_offset(&mut self) {
        let dt = self.config.dt;
        if let Some(le) = self.config.domain.lees_edwards.as_mut() {
            let d = self.config.domain.hi - self.config.domain.lo;
            le.offset = (le.offset + le.shear_rate * d.y * dt).rem_euclid(d.x);
        }
    }

    /// The first half kick and the drift, in one pass that also writes the pair kernel's
    /// record of each particle's new state (`input`) and returns the largest squared
    /// displacement since the last rebuild (d²) and the lowest height (d).
    fn kick_and_drift(&mut self) -> Moved {
        let dt = self.config.dt;
        let rotation = self.config.rotation;
        let domain = self.config.domain;
        // decided once per step: a per-particle test of the periodic axes costs ~1 % here
        let wrap = domain.any_periodic();
        let n = self.particles.len();
        self.input.resize(n, PairInput::default());
        let p = &mut self.particles;
        let (pos, vel, omega) = (&mut p.pos, &mut p.vel, &mut p.omega);
        let (force, torque) = (&p.force, &p.torque);
        let drift = Drift {
            domain: &domain,
            wrap,
            rotation,
            dt,
            kick: &self.kick,
            at_build: &self.verlet.pos_at_build,
            at_selection: &self.nl.pos_at_selection,
            radius: &p.radius,
        };
        pos.par_iter_mut()
            .zip(vel.par_iter_mut())
            .zip(omega.par_iter_mut())
            .zip(self.input.par_iter_mut())
            .enumerate()
            .with_min_len(512)
            .map(|(i, (((x, v), w), q))| drift.particle(i, force[i], torque[i], (x, v, w), q))
            .reduce(Moved::none, Moved::max)
    }

    /// The half kick's factors of every particle (`kick`), in the current order.
    fn refresh_kick_factors(&mut self) {
        let dt = self.config.dt;
        let p = &self.particles;
        self.kick = (0..p.len())
            .map(|i| {
                let inertia = 0.4 * p.mass[i] * p.radius[i] * p.radius[i];
                [0.5 * dt / p.mass[i], 0.5 * dt / inertia]
            })
            .collect();
        self.kick_dt = dt;
    }

    /// Whether a particle has moved far enough (or fallen below the removal height) for the
    /// neighbour list to miss a contact before the next rebuild.
    fn needs_rebuild(&self, moved: Moved) -> bool {
        let domain = &self.config.domain;
        if let Some(shift) = domain.offset_change_since(self.offset_at_build) {
            // 2 max |Δx| + shift > skin, as soon as one particle exceeds its share
            let share = 0.5 * (self.config.skin - shift);
            return share <= 0.0 || moved.max_disp2 > share * share;
        }
        let half_skin2 = 0.25 * self.config.skin * self.config.skin;
        let zmin = self.config.removal_z.unwrap_or(f64::NEG_INFINITY);
        moved.min_z < zmin || moved.max_disp2 > half_skin2
    }

    /// The contact skin in force (`SystemConfig::contact_skin`), or None when the force
    /// evaluation visits the whole Verlet list.
    fn active_contact_skin(&self) -> Option<f64> {
        let c = &self.config;
        (c.contact_skin < c.skin).then_some(c.contact_skin)
    }

    /// Whether a particle has moved half the contact skin since the last selection (less
    /// the Lees-Edwards offset's change, as in `needs_rebuild`), so that a pair left out of
    /// the contact list could touch before the next one.
    fn needs_selection(&self, moved: Moved) -> bool {
        let Some(s) = self.active_contact_skin() else {
            return false;
        };
        let share = match self
            .config
            .domain
            .offset_change_since(self.offset_at_selection)
        {
            Some(shift) => 0.5 * (s - shift),
            None => 0.5 * s,
        };
        share <= 0.0 || moved.max_disp2_selection > share * share
    }

    /// Selects the contact list again from the Verlet list at the current positions,
    /// carrying every visited pair's history over.
    fn select_contacts_again(&mut self) {
        let mut hist = vec![V3::zeros(); self.verlet.pair_j.len()];
        for (q, &k) in self.nl.verlet_k.iter().enumerate() {
            hist[k as usize] = self.nl.hist.get(q);
        }
        self.select_contacts(&hist);
    }

    /// The contact list from the Verlet list: the pairs within the contact skin at the
    /// current positions (every pair when it is off), in the Verlet list's order, with
    /// `hist` per Verlet pair; its reverse index; positions at the selection.
    ///
    /// Why left-out pairs cannot touch before the next selection: each was at least
    /// a_i + a_j + s apart at the selection, and the next selection comes as soon as a
    /// particle has moved s/2, less half the Lees-Edwards offset's change since the
    /// selection (`needs_selection`); a pair not in the Verlet list cannot
    /// touch before the next rebuild (`needs_rebuild`). A left-out pair is one the kernel
    /// would have found apart: zero force and zero history, so the sums of pass 2 differ
    /// only by additions of zero.
    fn select_contacts(&mut self, hist: &[V3]) {
        let contact_skin = self.active_contact_skin();
        let vl = &self.verlet;
        let n = vl.row_start.len().saturating_sub(1);
        let cap = match contact_skin {
            Some(_) => self.nl.pair_i.len().max(vl.pair_j.len() / 2),
            None => vl.pair_j.len(),
        };
        let mut nl = NeighborList {
            row_start: Vec::with_capacity(n + 1),
            pair_i: Vec::with_capacity(cap),
            pair_j: Vec::with_capacity(cap),
            pair_diameter: Vec::with_capacity(cap),
            pair_meff: Vec::with_capacity(cap),
            hist: PairVectors::with_capacity(cap),
            verlet_k: Vec::with_capacity(cap),
            ..Default::default()
        };
        let domain = &self.config.domain;
        let pos = &self.particles.pos;
        for i in 0..n {
            nl.row_start.push(nl.pair_i.len() as u32);
            let row = vl.row_start[i] as usize..vl.row_start[i + 1] as usize;
            let pairs = vl.pair_j[row.clone()]
                .iter()
                .zip(&vl.pair_diameter[row.clone()]);
            for (k, (&j, &diameter)) in row.zip(pairs) {
                let keep = match contact_skin {
                    Some(s) => {
                        let cut = diameter + s;
                        domain.min_image(pos[i] - pos[j as usize]).norm_squared() < cut * cut
                    }
                    None => true,
                };
                if keep {
                    nl.pair_i.push(i as u32);
                    nl.pair_j.push(j);
                    nl.pair_diameter.push(diameter);
                    nl.pair_meff.push(vl.pair_meff[k]);
                    nl.hist.push(hist[k]);
                    nl.verlet_k.push(k as u32);
                }
            }
        }
        nl.row_start.push(nl.pair_i.len() as u32);
        // reverse index: pairs in which each particle is the second partner. The count's
        // `rev_start[j + 1]` is a checked index, so every second partner j is < n here:
        // what the vector pair kernels rely on to gather the partners unchecked
        // (`PairKernel::run`; `pair_forces` checks that the count is still n); the first
        // partners are rows 0..n by construction
        let mut rev_start = vec![0u32; n + 1];
        for &j in &nl.pair_j {
            rev_start[j as usize + 1] += 1;
        }
        for k in 0..n {
            rev_start[k + 1] += rev_start[k];
        }
        nl.out = vec![PairOut::default(); nl.pair_i.len()];
        assert!(
            nl.out.len() <= u32::MAX as usize / PairOut::LEN,
            "too many pairs for 32-bit record offsets"
        );
        let mut cursor = rev_start.clone();
        let mut rev_offset = vec![0u32; nl.pair_j.len()];
        for (k, &j) in nl.pair_j.iter().enumerate() {
            rev_offset[cursor[j as usize] as usize] = (k * PairOut::LEN) as u32;
            cursor[j as usize] += 1;
        }
        // what `PairOut::sum_for_particle` relies on to read the records unchecked
        assert!(
            rev_offset
                .iter()
                .all(|&o| (o as usize) / PairOut::LEN < nl.out.len()),
            "a reverse pair offset past the pair records"
        );
        // what `ForceSum::block` relies on to slice each particle's records unchecked
        let ends_at = |start: &[u32], len: usize| {
            start.windows(2).all(|w| w[0] <= w[1]) && start.last() == Some(&(len as u32))
        };
        assert!(
            ends_at(&nl.row_start, nl.out.len()) && ends_at(&rev_start, rev_offset.len()),
            "a pair row past the pair records"
        );
        nl.rev_start = rev_start;
        nl.rev_offset = rev_offset;
        if contact_skin.is_some() {
            nl.pos_at_selection = pos.clone();
        }
        self.offset_at_selection = domain.lees_edwards.map_or(0.0, |le| le.offset);
        self.nl = nl;
    }

    /// Removes discharged particles, re-sorts particles by cell, rebuilds the Verlet list
    /// and the contact list and carries the tangential history of surviving pairs over.
    fn rebuild(&mut self) {
        self.rebuilds += 1;
        let n_old = self.particles.len();
        let zmin = self.config.removal_z.unwrap_or(f64::NEG_INFINITY);
        // 1. cell of each surviving particle; counting sort by cell (stable: by old index).
        let ncell = self.grid.count();
        let mut cell_of = vec![usize::MAX; n_old];
        let mut counts = vec![0u32; ncell + 1];
        for (i, cell) in cell_of.iter_mut().enumerate() {
            let x = &self.particles.pos[i];
            if x.z < zmin {
                self.removed.push(RemovalEvent {
                    id: self.particles.id[i],
                    time: self.time,
                    mass: self.particles.mass[i],
                });
                continue;
            }
            let c = self.grid.index(self.grid.coords(x));
            *cell = c;
            counts[c + 1] += 1;
        }
        for c in 0..ncell {
            counts[c + 1] += counts[c];
        }
        let cell_start = counts.clone();
        let mut fill = counts;
        let n = cell_start[ncell] as usize;
        let mut order = vec![0u32; n];
        for (i, &c) in cell_of.iter().enumerate() {
            if c != usize::MAX {
                order[fill[c] as usize] = i as u32;
                fill[c] += 1;
            }
        }
        // 2. permute particles and wall history.
        self.particles.permute(&order);
        let stride = self.walls.len().max(1);
        let old = std::mem::take(&mut self.wall_hist);
        self.wall_hist = order
            .iter()
            .flat_map(|&o| {
                old[o as usize * stride..(o as usize + 1) * stride]
                    .iter()
                    .copied()
            })
            .collect();
        // Near-wall masks; history of walls out of reach is cleared.
        let skin = self.config.skin;
        self.wall_near = (0..n)
            .map(|i| {
                let (x, a) = (&self.particles.pos[i], self.particles.radius[i]);
                let mut mask = 0u32;
                for (k, w) in self.walls.iter().enumerate() {
                    if w.shape.contact(x, a + skin).is_some() {
                        mask |= 1 << k;
                    } else {
                        self.wall_hist[i * stride + k] = V3::zeros();
                    }
                }
                mask
            })
            .collect();
        // 3. the Verlet list, with history looked up in the old contact list by old
        // indices (a pair not in it was apart: zero history).
        let old = std::mem::take(&mut self.nl);
        let cap = self.verlet.pair_j.len();
        let mut vl = VerletList {
            row_start: Vec::with_capacity(n + 1),
            pair_j: Vec::with_capacity(cap),
            pair_diameter: Vec::with_capacity(cap),
            pair_meff: Vec::with_capacity(cap),
            pos_at_build: Vec::new(),
        };
        let mut hist = Vec::with_capacity(cap);
        let domain = self.config.domain;
        let p = &self.particles;
        let mut stencil = Vec::with_capacity(27);
        let mut last_cell = usize::MAX;
        for i in 0..n {
            vl.row_start.push(vl.pair_j.len() as u32);
            let ci = self.grid.coords(&p.pos[i]);
            let cidx = self.grid.index(ci);
            if cidx != last_cell {
                self.grid
                    .stencil(ci, domain.lees_edwards.map(|le| le.offset), &mut stencil);
                last_cell = cidx;
            }
            for &c in &stencil {
                let (s, e) = (cell_start[c] as usize, cell_start[c + 1] as usize);
                for j in s.max(i + 1)..e {
                    let cut = p.radius[i] + p.radius[j] + skin;
                    let d = domain.min_image(p.pos[i] - p.pos[j]);
                    if d.norm_squared() < cut * cut {
                        hist.push(old.lookup(order[i], order[j]));
                        vl.pair_j.push(j as u32);
                        vl.pair_diameter.push(p.radius[i] + p.radius[j]);
                        vl.pair_meff
                            .push(p.mass[i] * p.mass[j] / (p.mass[i] + p.mass[j]));
                    }
                }
            }
        }
        vl.row_start.push(vl.pair_j.len() as u32);
        self.offset_at_build = domain.lees_edwards.map_or(0.0, |le| le.offset);
        vl.pos_at_build = self.particles.pos.clone();
        self.verlet = vl;
        // 4. the contact list from it.
        self.select_contacts(&hist);
        self.refresh_kick_factors();
        // every record in the new order: from here on the drift writes only their moving
        // part (`PairInput::move_to`), so the records are always those of the particles
        self.gather_input();
    }

    /// Evaluates all forces and torques at the current positions and velocities (the pair
    /// kernel's records hold them: gathered at the last rebuild, moved by each drift),
    /// then, with `kick`, the second half kick of the step.
    fn compute_forces(&mut self, kick: bool) {
        self.evaluate_pairs();
        self.sum_forces::<false>(kick);
    }

    /// Pass 1 of the force evaluation (`pair_forces`).
    fn evaluate_pairs(&mut self) {
        if !self.config.domain.any_periodic() {
            self.pair_forces::<false>();
        } else {
            self.pair_forces::<true>();
        }
    }

    /// The pair kernel's record of every particle, from the particle arrays.
    fn gather_input(&mut self) {
        let rotation = self.config.rotation;
        let p = &self.particles;
        self.input.resize(p.len(), PairInput::default());
        self.input
            .par_iter_mut()
            .enumerate()
            .with_min_len(1024)
            .for_each(|(i, q)| {
                *q = PairInput::of(
                    p.pos[i],
                    p.vel[i],
                    p.omega[i],
                    p.radius[i],
                    p.mass[i],
                    rotation,
                )
            });
    }

    /// Pass 1: the force of every pair, one task per block of rows (particles as first
    /// partner), written per pair (force on i and n × F_t) for pass 2 to sum.
    /// `PERIODIC` = false skips the minimum image (a silo).
    fn pair_forces<const PERIODIC: bool>(&mut self) {
        let dt = self.config.dt;
        let model = self.model;
        let mu = self.friction;
        let cap = self.config.tangential_cap;
        let domain = self.config.domain;
        let n = self.particles.len();
        let input = &self.input[..];
        let nl = &mut self.nl;
        // blocks of ROWS particles: disjoint slices of the per-pair arrays
        const ROWS: usize = 128;
        let mut blocks = Vec::with_capacity(n / ROWS + 1);
        let mut rest: [&mut [f64]; 3] =
            [&mut nl.hist.x[..], &mut nl.hist.y[..], &mut nl.hist.z[..]];
        let mut rest_out = &mut nl.out[..];
        for i0 in (0..n).step_by(ROWS) {
            let i1 = (i0 + ROWS).min(n);
            let len = (nl.row_start[i1] - nl.row_start[i0]) as usize;
            let hist = rest.each_mut().map(|r| {
                let (head, tail) = std::mem::take(r).split_at_mut(len);
                *r = tail;
                head
            });
            let (out, tail) = std::mem::take(&mut rest_out).split_at_mut(len);
            rest_out = tail;
            blocks.push((i0, i1, PairBlock::new(hist, out)));
        }
        let (row_start, pair_i, pair_j) = (&nl.row_start[..], &nl.pair_i[..], &nl.pair_j[..]);
        let (pair_diameter, pair_meff) = (&nl.pair_diameter[..], &nl.pair_meff[..]);
        // what the vector kernels rely on to gather the partners unchecked, and to leave
        // the minimum image out
        assert!(
            pair_i.is_empty() || row_start.len() == input.len() + 1,
            "the contact list was selected for another particle count"
        );
        assert!(
            PERIODIC || !domain.any_periodic(),
            "a periodic scene through the silo's pair forces"
        );
        let kernel = self.kernel;
        let step = PairStep {
            mu,
            cap,
            dt,
            images: Images::of(&domain),
        };
        blocks.into_par_iter().for_each(|(i0, i1, mut out)| {
            let (s, e) = (row_start[i0] as usize, row_start[i1] as usize);
            let pairs = PairSlice {
                i: &pair_i[s..e],
                j: &pair_j[s..e],
                diameter: &pair_diameter[s..e],
                meff: &pair_meff[s..e],
            };
            // SAFETY: every partner index of the contact list is below the particle
            // count at its selection (`select_contacts` asserts it), which is
            // input.len() (asserted above)
            if unsafe { kernel.run::<_, PERIODIC>(&model, &step, input, &pairs, &mut out) } {
                return;
            }
            for i in i0..i1 {
                let pi = &input[i];
                for k in row_start[i] as usize..row_start[i + 1] as usize {
                    let pj = &input[pair_j[k] as usize];
                    let o = k - s;
                    let (d, image_velocity) = if PERIODIC {
                        domain.min_image_velocity(pi.pos - pj.pos)
                    } else {
                        (pi.pos - pj.pos, V3::zeros())
                    };
                    let r2 = d.norm_squared();
                    let sum = pair_diameter[k];
                    if r2 >= sum * sum {
                        out.set_hist(o, V3::zeros());
                        out.set_out(o, PairOut::default());
                        continue;
                    }
                    let r = r2.sqrt();
                    let k = ContactKinematics {
                        delta: sum - r,
                        d_ij: sum,
                        meff: pair_meff[k],
                        reff: pi.radius * pj.radius / sum,
                        n: d * (1.0 / r),
                        r_ij: d,
                        v_ij: pi.vel - pj.vel - image_velocity,
                        spin_sum: pi.spin + pj.spin,
                    };
                    let mut h = out.hist(o);
                    let cf = contact_force(&model, mu, cap, &k, &mut h, dt);
                    out.set_hist(o, h);
                    out.set_out(o, PairOut::new(cf.total, k.n.cross(&cf.tangential)));
                }
            }
        });
    }

    /// Pass 2: per particle, gravity + walls + the pairs of its own row (summed from zero in
    /// list order) + the pairs in which it is the second partner, in a fixed order; then,
    /// with `kick`, the step's second half kick of that particle; with `FUSED` (and `kick`)
    /// also the next step's first half kick and drift of that particle and its pair
    /// kernel record, as `kick_and_drift` does them (same operations, same order), returning
    /// what `kick_and_drift` would (otherwise `Moved::none()`). The offset of a Lees-Edwards
    /// boundary must already be the next step's.
    fn sum_forces<const FUSED: bool>(&mut self, kick: bool) -> Moved {
        debug_assert!(kick || !FUSED);
        let dt = self.config.dt;
        let cap = self.config.tangential_cap;
        let rotation = self.config.rotation;
        let domain = self.config.domain;
        let n = self.particles.len();
        self.input.resize(n, PairInput::default());
        let input = &mut self.input;
        let p = &mut self.particles;
        let (pos, radius, mass) = (&mut p.pos, &p.radius, &p.mass);
        let drift = Drift {
            domain: &domain,
            wrap: domain.any_periodic(),
            rotation,
            dt,
            kick: &self.kick,
            at_build: &self.verlet.pos_at_build,
            at_selection: &self.nl.pos_at_selection,
            radius,
        };
        let stride = self.walls.len().max(1);
        let walls = &self.walls;
        let wall_models = &self.wall_models;
        let gravity = self.config.gravity;
        let nl = &self.nl;
        let wall_hist = &mut self.wall_hist;
        let wall_near = &self.wall_near;
        // only the slots in contact are written (and read by `contacts`)
        if self.wall_force.len() != wall_hist.len() {
            self.wall_force.resize(wall_hist.len(), V3::zeros());
        }
        let wall_force = &mut self.wall_force;
        let (force, torque) = (&mut p.force, &mut p.torque);
        let (vel, omega) = (&mut p.vel, &mut p.omega);
        let sum = ForceSum {
            mass,
            gravity,
            walls,
            wall_models,
            wall_near,
            rotation,
            cap,
            dt,
            nl,
            kick,
            drift,
            stride,
        };
        let vector_isa = self.kernel != PairKernel::Scalar && ForceSum::<M>::avx2_detected();
        force
            .par_chunks_mut(FORCE_SUM_BLOCK)
            .zip(torque.par_chunks_mut(FORCE_SUM_BLOCK))
            .zip(vel.par_chunks_mut(FORCE_SUM_BLOCK))
            .zip(omega.par_chunks_mut(FORCE_SUM_BLOCK))
            .zip(wall_hist.par_chunks_mut(FORCE_SUM_BLOCK * stride))
            .zip(wall_force.par_chunks_mut(FORCE_SUM_BLOCK * stride))
            .zip(pos.par_chunks_mut(FORCE_SUM_BLOCK))
            .zip(input.par_chunks_mut(FORCE_SUM_BLOCK))
            .enumerate()
            .map(|(c, block)| sum.block_for::<FUSED>(vector_isa, c, block))
            .reduce(Moved::none, Moved::max)
    }

    /// Translational + rotational kinetic energy, m g d.
    pub fn kinetic_energy(&self) -> f64 {
        let p = &self.particles;
        (0..p.len())
            .map(|i| {
                let inertia = 0.4 * p.mass[i] * p.radius[i] * p.radius[i];
                0.5 * p.mass[i] * p.vel[i].norm_squared()
                    + 0.5 * inertia * p.omega[i].norm_squared()
            })
            .sum()
    }

    /// Translational kinetic energy only, m g d (the settle criterion: with γ_t = 0 a
    /// spinning sphere in a static contact oscillates on its undamped tangential spring
    /// forever, so rotational energy never decays to zero).
    pub fn translational_kinetic_energy(&self) -> f64 {
        let p = &self.particles;
        (0..p.len())
            .map(|i| 0.5 * p.mass[i] * p.vel[i].norm_squared())
            .sum()
    }

    /// Gravitational potential energy relative to the origin, m g d.
    pub fn gravitational_energy(&self) -> f64 {
        let g = self.config.gravity;
        let p = &self.particles;
        (0..p.len()).map(|i| -p.mass[i] * g.dot(&p.pos[i])).sum()
    }

    /// Elastic energy in the normal springs of all contacts (pairs and walls), m g d.
    pub fn elastic_energy(&self) -> f64 {
        self.spring_energies().0
    }

    /// Energy in the normal springs and in the tangential springs (eq A.6's k_t u_t:
    /// ½ k_t |u_t|² at the current overlap) of every contact, pairs and walls, m g d.
    fn spring_energies(&self) -> (f64, f64) {
        let p = &self.particles;
        let (mut normal, mut tangential) = (0.0, 0.0);
        for k in 0..self.nl.pair_i.len() {
            let (i, j) = (self.nl.pair_i[k] as usize, self.nl.pair_j[k] as usize);
            let d = self.config.domain.min_image(p.pos[i] - p.pos[j]);
            let sum = p.radius[i] + p.radius[j];
            let delta = sum - d.norm();
            if delta > 0.0 {
                let meff = p.mass[i] * p.mass[j] / (p.mass[i] + p.mass[j]);
                let reff = p.radius[i] * p.radius[j] / sum;
                normal += self.model.normal_potential(delta, sum, reff);
                let kt = self.model.coeffs(delta, sum, meff, reff).kt;
                tangential += 0.5 * kt * self.nl.hist.get(k).norm_squared();
            }
        }
        let stride = self.walls.len().max(1);
        for i in 0..p.len() {
            let a = p.radius[i];
            for (k, w) in self.walls.iter().enumerate() {
                if let Some(c) = w.shape.contact(&p.pos[i], a) {
                    let m = &self.wall_models[w.model];
                    normal += m.normal_potential(c.delta, 2.0 * a, a);
                    let kt = m.coeffs(c.delta, 2.0 * a, p.mass[i], a).kt;
                    tangential += 0.5 * kt * self.wall_hist[i * stride + k].norm_squared();
                }
            }
        }
        (normal, tangential)
    }

    /// Kinetic (translation and rotation), gravitational and elastic (normal and tangential
    /// springs) energy, m g d: non-increasing in exact dynamics with damping and friction, so
    /// its growth measures the integration error.
    pub fn mechanical_energy(&self) -> f64 {
        let (normal, tangential) = self.spring_energies();
        self.kinetic_energy() + self.gravitational_energy() + normal + tangential
    }

    /// The deepest pair overlap relative to the pair's contact diameter, with the stable
    /// ids of the two particles.
    pub fn max_relative_overlap(&self) -> Option<(u32, u32, f64)> {
        let p = &self.particles;
        let mut worst: Option<(u32, u32, f64)> = None;
        for k in 0..self.nl.pair_i.len() {
            let (i, j) = (self.nl.pair_i[k] as usize, self.nl.pair_j[k] as usize);
            let sum = p.radius[i] + p.radius[j];
            let rel = (sum - self.config.domain.min_image(p.pos[i] - p.pos[j]).norm()) / sum;
            if worst.is_none_or(|w| rel > w.2) {
                worst = Some((p.id[i], p.id[j], rel));
            }
        }
        worst
    }

    /// Number of touching pairs (contacts with positive overlap).
    pub fn contact_count(&self) -> usize {
        (0..self.nl.pair_i.len())
            .filter(|&k| self.nl.out[k].force() != V3::zeros())
            .count()
    }

    /// Sets the interparticle friction (e.g. after a frictionless fill).
    pub fn set_friction(&mut self, mu: f64) {
        self.friction = mu;
    }
}

impl NeighborList {
    /// Tangential history of the pair (old indices `a`, `b`), oriented as (a, b).
    fn lookup(&self, a: u32, b: u32) -> V3 {
        if self.row_start.is_empty() {
            return V3::zeros();
        }
        let (lo, hi, sign) = if a < b { (a, b, 1.0) } else { (b, a, -1.0) };
        let (s, e) = (
            self.row_start[lo as usize] as usize,
            self.row_start[lo as usize + 1] as usize,
        );
        for k in s..e {
            if self.pair_j[k] == hi {
                return self.hist.get(k) * sign;
            }
        }
        V3::zeros()
    }
}

impl<M: ContactModel> System<M> {
    /// Every contact at the last force evaluation, for the stress virial
    /// (`analysis::particle_stress`): pairs with the branch split at the contact point by
    /// the radii, walls with the contact point on the wall. Indices are the current
    /// particle order (that of `ParticleFrame::from(self)`).
    pub fn contacts(&self) -> Vec<crate::analysis::particle_stress::Contact> {
        use crate::analysis::particle_stress::Contact;
        let p = &self.particles;
        let nl = &self.nl;
        let mut out = Vec::new();
        for k in 0..nl.pair_i.len() {
            let force_on_i = nl.out[k].force();
            if force_on_i == V3::zeros() {
                continue;
            }
            let (i, j) = (nl.pair_i[k] as usize, nl.pair_j[k] as usize);
            let r_ij = self.config.domain.min_image(p.pos[i] - p.pos[j]);
            let s = p.radius[i] + p.radius[j];
            out.push(Contact {
                i: i as u32,
                j: Some(j as u32),
                branch_i: -r_ij * (p.radius[i] / s),
                branch_j: r_ij * (p.radius[j] / s),
                force_on_i,
            });
        }
        let stride = self.walls.len().max(1);
        for (slot, f) in self.wall_force.iter().enumerate() {
            if *f == V3::zeros() {
                continue;
            }
            let (i, k) = (slot / stride, slot % stride);
            if self.wall_near[i] & (1 << k) == 0 {
                continue;
            }
            if let Some(c) = self.walls[k].shape.contact(&p.pos[i], p.radius[i]) {
                out.push(Contact {
                    i: i as u32,
                    j: None,
                    branch_i: -c.r,
                    branch_j: V3::zeros(),
                    force_on_i: *f,
                });
            }
        }
        out
    }

    /// An error when the translational kinetic energy is not finite (a NaN or an overflow
    /// anywhere in the velocities: the signature of an unstable step).
    pub fn check_finite(&self) -> Result<(), SystemError> {
        if self.translational_kinetic_energy().is_finite() {
            Ok(())
        } else {
            Err(SystemError::NonFinite {
                time: self.time,
                quantity: "kinetic energy",
                dt: self.config.dt,
            })
        }
    }
}

/// A frame at t = 0 of a particle set (e.g. a settled packing).
impl From<&Particles> for crate::analysis::ParticleFrame {
    fn from(p: &Particles) -> Self {
        crate::analysis::ParticleFrame {
            time: 0.0,
            id: p.id.clone(),
            pos: p.pos.clone(),
            vel: p.vel.clone(),
            omega: p.omega.clone(),
            radius: p.radius.clone(),
            mass: p.mass.clone(),
            contacts: None,
        }
    }
}

impl<M: ContactModel> From<&System<M>> for crate::analysis::ParticleFrame {
    fn from(sys: &System<M>) -> Self {
        crate::analysis::ParticleFrame {
            time: sys.time,
            ..crate::analysis::ParticleFrame::from(&sys.particles)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::round_ties_even;

    /// The shift trick against the library on ties, signs, zeros and the range edges.
    #[test]
    fn fast_round_ties_even_matches_the_library() {
        let mut xs = vec![
            0.0,
            -0.0,
            -0.3,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            0.49999999999999994,
            1e15 + 0.5,
        ];
        xs.extend([
            2f64.powi(51) - 0.5,
            2f64.powi(51),
            2f64.powi(52) + 1.0,
            1e300,
            -1e300,
        ]);
        xs.extend((0..20_000).map(|k| (k as f64 - 10_000.0) * 0.013_7));
        xs.extend([f64::INFINITY, f64::NEG_INFINITY]);
        for x in xs {
            assert_eq!(
                round_ties_even(x).to_bits(),
                x.round_ties_even().to_bits(),
                "{x}"
            );
        }
        assert!(round_ties_even(f64::NAN).is_nan());
    }
}

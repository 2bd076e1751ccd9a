//! Bitwise equality of a short silo run (fill, then discharge through the orifice) at 1 and
//! 2 threads. No floating-point sum in the solver depends on the thread count.
use silo_verify::dem::contact::{gamma_n_for_restitution, linear_contact_time};
use silo_verify::dem::silo::*;
use silo_verify::dem::*;

mod common;

fn short_silo_run() -> (Particles, Vec<RemovalEvent>) {
    short_silo_run_with(Default::default(), linear)
}

fn short_silo_run_with<M: ContactModel>(
    tangential_cap: TangentialCap,
    law: impl Fn(f64, f64) -> M,
) -> (Particles, Vec<RemovalEvent>) {
    let (p, e, _) = short_silo_run_at(tangential_cap, law, 0.05);
    (p, e)
}

fn linear(kn: f64, gn: f64) -> LinearSpringDashpot {
    LinearSpringDashpot {
        kn,
        kt: 2.0 / 7.0 * kn,
        gamma_n: gn,
        gamma_t: 0.5 * gn,
    }
}

/// The fill and discharge with the given contact-list skin (d); also the discharge's
/// contact-list selections.
fn short_silo_run_at<M: ContactModel>(
    tangential_cap: TangentialCap,
    law: impl Fn(f64, f64) -> M,
    contact_skin: f64,
) -> (Particles, Vec<RemovalEvent>, u64) {
    let spec = SiloSpec {
        width: [8.0, 8.0],
        height: 10.0,
        orifice_shape: OrificeShape::Circle,
        orifice_size: 4.0,
        particles: 700,
        diameter: 1.0,
        diameter_spread: 0.1,
        density: 6.0 / std::f64::consts::PI,
        seed: 7,
        removal_depth: 1.0,
        skin: 0.3,
        contact_skin,
        rotation: true,
    };
    let kn = 2.0e4;
    let gn = gamma_n_for_restitution(kn, 0.5, 0.9);
    let pair = law(kn, gn);
    let wall = law(kn, gamma_n_for_restitution(kn, 1.0, 0.9));
    let mat = Materials {
        pair,
        wall,
        friction: 0.5,
        wall_friction: 0.3,
        dt: linear_contact_time(kn, 0.5, gn) / 50.0,
        tangential_cap,
    };
    let fill_spec = FillSpec {
        friction: 0.5,
        wall_friction: 0.3,
        min_time: 4.0,
        max_time: 4.0,
        ke_tol: 0.0,
        relax_time: 0.5,
    };
    let filled = fill(&spec, &fill_spec, &mat, &mut |_| {}).unwrap();
    let dspec = DischargeSpec {
        max_time: 8.0,
        stop_fraction: 1.0,
        stall_time: 100.0,
        sample_interval: 1.0,
        stress_every: 1,
        snapshot_interval: 100.0,
    };
    let mut last = Particles::default();
    let mut grab = |f: &silo_verify::analysis::ParticleFrame| {
        last.pos = f.pos.clone();
        last.vel = f.vel.clone();
        last.omega = f.omega.clone();
        last.id = f.id.clone();
    };
    let r = discharge(
        &spec,
        &dspec,
        &filled.particles,
        &mat,
        DischargeHooks {
            on_sample: &mut grab,
            on_snapshot: &mut |_| {},
            on_progress: &mut |_| {},
        },
    )
    .unwrap();
    assert!(!r.events.is_empty(), "the test must discharge something");
    (last, r.events, r.selections)
}

/// The contact list (the Verlet list's pairs within 0.05 d, selected again as particles
/// move) leaves out only pairs that are apart: the fill and discharge are bitwise those of
/// the whole Verlet list (a 0.3 d contact skin, the Verlet skin: off), at 2 threads, with
/// the fastest pair kernel here and with the scalar one.
#[test]
fn the_contact_list_gives_bitwise_the_run_of_the_whole_verlet_list() {
    let pool = common::pool(2);
    let mut kernels = vec![PairKernel::Scalar];
    kernels.extend(common::vector_kernels_here());
    for k in kernels {
        let run =
            |s: f64| pool.install(|| k.with(|| short_silo_run_at(Default::default(), linear, s)));
        let (pa, ea, off) = run(0.3);
        let (pb, eb, on) = run(0.05);
        assert_eq!(
            off, 0,
            "a contact skin equal to the Verlet skin selects nothing"
        );
        assert!(
            on > 10,
            "the discharge must select the contact list again ({on} times)"
        );
        assert_bitwise_equal((pa, ea), (pb, eb));
    }
}

#[test]
fn silo_run_is_bitwise_identical_at_1_and_2_threads() {
    let run_with = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
            .install(short_silo_run)
    };
    let (a, ea) = run_with(1);
    let (b, eb) = run_with(2);
    assert_bitwise_equal((a, ea), (b, eb));
}

fn assert_bitwise_equal(a: (Particles, Vec<RemovalEvent>), b: (Particles, Vec<RemovalEvent>)) {
    let ((a, ea), (b, eb)) = (a, b);
    assert_eq!(ea, eb, "removal events differ");
    assert_eq!(a.id, b.id);
    let bits = |v: &[V3]| {
        v.iter()
            .flat_map(|x| [x.x.to_bits(), x.y.to_bits(), x.z.to_bits()])
            .collect::<Vec<u64>>()
    };
    assert!(bits(&a.pos) == bits(&b.pos), "positions differ");
    assert!(bits(&a.vel) == bits(&b.vel), "velocities differ");
    assert!(bits(&a.omega) == bits(&b.omega), "spins differ");
}

/// The vector pair kernels (AVX2, AVX-512) repeat the scalar kernel's operations lane by
/// lane: a fill and discharge (sticking and sliding contacts, walls, removals) is bitwise the
/// same with each, for the linear and the Hertzian law and both Coulomb caps, at 2 threads.
/// A kernel this CPU lacks is skipped (named on stderr); the test fails if none runs here
/// on x86-64 with AVX2 (the CI machines).
#[test]
fn vector_and_scalar_pair_kernels_give_bitwise_identical_silo_runs() {
    let kernels = common::vector_kernels_here();
    let pool = common::pool(2);
    let both = |run: &(dyn Fn() -> (Particles, Vec<RemovalEvent>) + Sync)| {
        let scalar = pool.install(|| PairKernel::Scalar.with(run));
        for &k in &kernels {
            let vector = pool.install(|| k.with(run));
            assert_bitwise_equal(scalar.clone(), vector);
        }
    };
    both(&short_silo_run);
    both(&|| short_silo_run_with(TangentialCap::Spring, linear));
    both(&|| {
        short_silo_run_with(Default::default(), |kn, gn| HertzianSpringDashpot {
            kn,
            kt: 2.0 / 7.0 * kn,
            gamma_n: gn,
            gamma_t: 0.5 * gn,
        })
    });
}

/// A dense random cloud of 343 spheres on a 1 d lattice (radii 0.47-0.53 d, random velocities and spins) in
/// a walled box under gravity with friction, or in a periodic Lees-Edwards shear box.
fn cloud(sheared: bool) -> System<LinearSpringDashpot> {
    cloud_with(sheared, 0.3)
}

/// `cloud` with the given contact skin (d; 0.3, the Verlet skin: off).
fn cloud_with(sheared: bool, contact_skin: f64) -> System<LinearSpringDashpot> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let l = 7.5;
    let mut p = Particles::default();
    let mut id = 0;
    // in the shear box the first layer straddles y = 0: particles cross the sheared boundary
    let y0 = if sheared { 0.05 } else { 0.6 };
    for i in 0..7 {
        for j in 0..7 {
            for k in 0..7 {
                let x = V3::new(
                    0.6 + 1.0 * i as f64,
                    y0 + 1.0 * j as f64,
                    0.6 + 1.0 * k as f64,
                );
                let mut r = || rng.gen_range(-1.0..1.0);
                let scale = if sheared { 2.0 } else { 0.2 };
                let v = V3::new(r(), r(), r()) * scale;
                let w = V3::new(r(), r(), r());
                let a = 0.5 + 0.03 * r();
                p.push(id, x, v, w, a, 8.0 * a * a * a);
                id += 1;
            }
        }
    }
    let model = common::linear(2.0e4, 0.7, 0.5);
    let tc = contact::linear_contact_time(2.0e4, 0.5, model.gamma_n);
    let zero = V3::zeros();
    let mut cfg = common::config(
        tc / 50.0,
        if sheared { zero } else { -V3::z() },
        zero,
        V3::new(l, l, l),
    );
    cfg.contact_skin = contact_skin;
    let walls = if sheared {
        cfg.domain.periodic = [true; 3];
        cfg.domain.lees_edwards = Some(LeesEdwards {
            shear_rate: 2.0,
            offset: 0.0,
        });
        Vec::new()
    } else {
        vec![
            common::plane(zero, V3::x(), 0.3),
            common::plane(V3::new(l, 0.0, 0.0), -V3::x(), 0.3),
            common::plane(zero, V3::y(), 0.3),
            common::plane(V3::new(0.0, l, 0.0), -V3::y(), 0.3),
            common::plane(zero, V3::z(), 0.3),
        ]
    };
    let wall = common::linear(2.0e4, 0.7, 1.0);
    System::new(p, model, 0.5, walls, vec![wall], cfg).unwrap()
}

/// Every particle's position, velocity, spin and force, as bits.
fn state_bits(s: &System<LinearSpringDashpot>) -> Vec<u64> {
    let p = &s.particles;
    (0..p.len())
        .flat_map(|i| [p.pos[i], p.vel[i], p.omega[i], p.force[i]])
        .flat_map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
        .collect()
}

/// `advance(n)` fuses each step's second half kick with the next step's first half kick
/// and drift: it must give the bits of n calls of `step`, with walls, friction and
/// rotation, and across a Lees-Edwards boundary (the offset moves between the two kicks).
#[test]
fn advance_fuses_steps_bitwise_as_single_steps() {
    for sheared in [false, true] {
        let mut single = cloud(sheared);
        let contacts = single.contact_count();
        assert!(
            contacts > 100,
            "a dense cloud: many contacts, got {contacts}"
        );
        let mut fused = single.clone();
        for _ in 0..600 {
            single.step();
        }
        let mut done = 0;
        for chunk in [1, 7, 250, 2, 340] {
            done += fused.advance(chunk);
        }
        assert_eq!(done, 600);
        assert!(single.rebuilds > 1, "the run must cross neighbour rebuilds");
        assert_eq!(
            (single.steps, single.time.to_bits()),
            (fused.steps, fused.time.to_bits())
        );
        assert_eq!(
            state_bits(&single),
            state_bits(&fused),
            "sheared = {sheared}"
        );
    }
}

/// The contact list in the walled cloud and across a moving Lees-Edwards boundary (the
/// selection also follows the offset's change): 600 steps bitwise those of the whole
/// Verlet list.
#[test]
fn the_contact_list_gives_bitwise_the_cloud_and_the_shear_box_of_the_whole_list() {
    for sheared in [false, true] {
        let mut whole = cloud_with(sheared, 0.3);
        let mut listed = cloud_with(sheared, 0.05);
        assert!(
            listed.contact_list_len() < listed.pair_count(),
            "the contact list must leave pairs out ({} of {})",
            listed.contact_list_len(),
            listed.pair_count()
        );
        whole.advance(600);
        listed.advance(600);
        assert!(listed.selections > 0, "sheared = {sheared}: no selection");
        assert_eq!(whole.rebuilds, listed.rebuilds);
        assert!(
            state_bits(&whole) == state_bits(&listed),
            "sheared = {sheared}: the runs differ"
        );
    }
}

/// Two spheres at rest on either side of a moving Lees-Edwards boundary, 0.9 d apart in y
/// and 0.6 d in x through the boundary's image (1.08 d centre to centre: in the Verlet
/// list, outside a 0.05 d contact list): only the offset's change brings them together (in
/// one of the two directions), so the contact list must be selected again by the offset's
/// change alone. Each run must be bitwise that of the whole Verlet list, and the pair must
/// collide in one of them.
#[test]
fn the_contact_list_follows_the_lees_edwards_offset_alone() {
    let mut collided = false;
    for xb in [0.4, 1.6] {
        let run = |contact_skin: f64| {
            let mut p = Particles::default();
            p.push(
                0,
                V3::new(1.0, 0.01, 2.0),
                V3::zeros(),
                V3::zeros(),
                0.5,
                1.0,
            );
            p.push(
                1,
                V3::new(xb, 3.11, 2.0),
                V3::zeros(),
                V3::zeros(),
                0.5,
                1.0,
            );
            let model = common::linear(2.0e4, 0.7, 0.5);
            let tc = contact::linear_contact_time(2.0e4, 0.5, model.gamma_n);
            let zero = V3::zeros();
            let mut cfg = common::config(tc / 50.0, zero, zero, V3::new(4.0, 4.0, 4.0));
            cfg.contact_skin = contact_skin;
            cfg.domain.periodic = [true; 3];
            cfg.domain.lees_edwards = Some(LeesEdwards {
                shear_rate: 2.0,
                offset: 0.0,
            });
            let mut s = System::new(p, model, 0.5, vec![], vec![], cfg).unwrap();
            assert_eq!(s.pair_count(), 1, "the pair must be in the Verlet list");
            s.advance(400);
            s
        };
        let (whole, listed) = (run(0.3), run(0.05));
        assert!(
            state_bits(&whole) == state_bits(&listed),
            "x_B = {xb}: the runs differ"
        );
        collided |= whole.particles.vel[0] != V3::zeros();
    }
    assert!(
        collided,
        "the offset must bring the pair into contact in one direction"
    );
}

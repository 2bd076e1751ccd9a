//! Contact-level tests against analytic results (issue 2, "Tests that must exist").
mod common;
use common::*;
use silo_verify::dem::contact::{gamma_n_for_restitution, linear_contact_time};
use silo_verify::dem::*;

/// Head-on collision of two unit spheres; returns (restitution, contact time, peak force,
/// peak overlap).
fn binary_collision<M: ContactModel>(model: M, v: f64, dt: f64) -> (f64, f64, f64, f64) {
    let mut p = Particles::default();
    p.push(
        0,
        V3::new(-0.52, 0.0, 0.0),
        V3::new(0.5 * v, 0.0, 0.0),
        V3::zeros(),
        0.5,
        1.0,
    );
    p.push(
        1,
        V3::new(0.52, 0.0, 0.0),
        V3::new(-0.5 * v, 0.0, 0.0),
        V3::zeros(),
        0.5,
        1.0,
    );
    let lo = V3::new(-5.0, -5.0, -5.0);
    let mut s = System::new(
        p,
        model,
        0.0,
        vec![],
        vec![model],
        config(dt, V3::zeros(), lo, -lo),
    )
    .unwrap();
    let (mut t_in, mut t_out) = (None, None);
    let (mut fmax, mut dmax): (f64, f64) = (0.0, 0.0);
    for _ in 0..2_000_000 {
        let before = s.particles.pos[1].x - s.particles.pos[0].x;
        s.step();
        let gap = s.particles.pos[1].x - s.particles.pos[0].x;
        // contact starts/ends when the centre distance crosses 1 (linear interpolation)
        if before >= 1.0 && gap < 1.0 && t_in.is_none() {
            t_in = Some(s.time - s.config.dt * (1.0 - gap) / (before - gap));
        }
        if t_in.is_some() {
            dmax = dmax.max(1.0 - gap);
            fmax = fmax.max(s.particles.force[0].norm());
        }
        if t_in.is_some() && before < 1.0 && gap >= 1.0 {
            t_out = Some(s.time - s.config.dt * (gap - 1.0) / (gap - before));
            break;
        }
    }
    let v_after = s.particles.vel[1].x - s.particles.vel[0].x;
    (v_after / v, t_out.unwrap() - t_in.unwrap(), fmax, dmax)
}

#[test]
fn linear_collision_restitution_and_time_match_a7_a8() {
    let (kn, meff) = (2.0e5, 0.5);
    for e in [0.7, 0.88, 0.91] {
        let gamma = gamma_n_for_restitution(kn, meff, e);
        let model = LinearSpringDashpot {
            kn,
            kt: 2.0 / 7.0 * kn,
            gamma_n: gamma,
            gamma_t: 0.0,
        };
        let tc = linear_contact_time(kn, meff, gamma);
        let (e_sim, tc_sim, _, _) = binary_collision(model, 1.0, tc / 2000.0);
        assert!(
            (e_sim - e).abs() / e < 0.005,
            "e: analytic {e}, simulated {e_sim}"
        );
        assert!(
            (tc_sim - tc).abs() / tc < 0.005,
            "t_c: analytic {tc}, simulated {tc_sim}"
        );
    }
}

#[test]
fn linear_collision_at_paper_time_step_is_within_half_percent() {
    // dt = t_c/50 as the paper uses: restitution still within 0.5 %
    let (kn, meff, e) = (2.0e5, 0.5, 0.91);
    let gamma = gamma_n_for_restitution(kn, meff, e);
    let model = LinearSpringDashpot {
        kn,
        kt: 2.0 / 7.0 * kn,
        gamma_n: gamma,
        gamma_t: 0.0,
    };
    let tc = linear_contact_time(kn, meff, gamma);
    let (e_sim, tc_sim, _, _) = binary_collision(model, 1.0, tc / 50.0);
    assert!((e_sim - e).abs() / e < 0.005, "e {e_sim}");
    assert!((tc_sim - tc).abs() / tc < 0.005, "t_c {tc_sim} vs {tc}");
}

/// Elastic Hertz impact with F = K δ^{3/2}: δ_max = (5 m v²/(4K))^{2/5},
/// F_max = K δ_max^{3/2}, t_c = 2.9432 δ_max / v (Johnson, Contact Mechanics, §11.4).
fn hertz_solution(k: f64, meff: f64, v: f64) -> (f64, f64, f64) {
    let dmax = (1.25 * meff * v * v / k).powf(0.4);
    (2.9432 * dmax / v, k * dmax.powf(1.5), dmax)
}

#[test]
fn hertz_collision_matches_hertz_solution() {
    let kn = 2.0e5; // appendix variant: F = sqrt(δ/d) k_n δ, so K = k_n / sqrt(d)
    let model = HertzianSpringDashpot {
        kn,
        kt: 2.0 / 7.0 * kn,
        gamma_n: 0.0,
        gamma_t: 0.0,
    };
    for v in [0.3, 1.0, 3.0] {
        let (tc, fmax, dmax) = hertz_solution(kn, 0.5, v);
        let (e, tc_sim, f_sim, d_sim) = binary_collision(model, v, tc / 2000.0);
        assert!((e - 1.0).abs() < 1e-3, "elastic: e = {e}");
        assert!((tc_sim - tc).abs() / tc < 0.01, "t_c {tc_sim} vs {tc}");
        assert!(
            (f_sim - fmax).abs() / fmax < 0.01,
            "F_max {f_sim} vs {fmax}"
        );
        assert!(
            (d_sim - dmax).abs() / dmax < 0.01,
            "delta_max {d_sim} vs {dmax}"
        );
    }
}

#[test]
fn hertz_mindlin_collision_matches_hertz_solution_and_restitution() {
    let y = 1.0e6;
    let elastic = HertzMindlin::from_material(y, 0.3, 1.0);
    let k = 4.0 / 3.0 * elastic.y_star * 0.25f64.sqrt(); // R* = 1/4 for two unit spheres
    let (tc, fmax, dmax) = hertz_solution(k, 0.5, 1.0);
    let (e, tc_sim, f_sim, d_sim) = binary_collision(elastic, 1.0, tc / 2000.0);
    assert!((e - 1.0).abs() < 1e-3);
    assert!(
        (tc_sim - tc).abs() / tc < 0.01
            && (f_sim - fmax).abs() / fmax < 0.01
            && (d_sim - dmax).abs() / dmax < 0.01
    );
    // LIGGGHTS' damping form is built to give the requested restitution, independent of v
    for v in [0.5, 2.0] {
        let (e, _, _, _) =
            binary_collision(HertzMindlin::from_material(y, 0.3, 0.8), v, tc / 2000.0);
        assert!(
            (e - 0.8).abs() < 0.01,
            "hertz-mindlin restitution {e} at v = {v}"
        );
    }
}

#[test]
fn sphere_resting_on_plane_has_overlap_mg_over_kn() {
    let kn = 2.0e5;
    let model = linear(kn, 0.5, 1.0);
    let tc = linear_contact_time(kn, 1.0, model.gamma_n);
    let floor = plane(V3::zeros(), V3::z(), 0.5);
    let lo = V3::new(-3.0, -3.0, -1.0);
    let mut s = System::new(
        one_particle(V3::new(0.0, 0.0, 0.5), V3::zeros()),
        model,
        0.5,
        vec![floor],
        vec![model],
        config(
            tc / 50.0,
            V3::new(0.0, 0.0, -1.0),
            lo,
            V3::new(3.0, 3.0, 3.0),
        ),
    )
    .unwrap();
    for _ in 0..20_000 {
        s.step();
    }
    let overlap = 0.5 - s.particles.pos[0].z;
    let expect = 1.0 / kn; // m g / k_n in reduced units
    assert!(
        (overlap - expect).abs() / expect < 1e-3,
        "overlap {overlap:e}, m g / k_n = {expect:e}"
    );
}

#[test]
fn oblique_sliding_impact_gives_rigid_body_spin() {
    // Gross sliding throughout: Δω = R μ J_n / I with J_n = m (1 + e) v_n, so
    // ω = 5 μ (1 + e) v_n / (2 R).
    let (kn, mu, e, vn, vt) = (2.0e5, 0.3, 0.9, 1.0, 5.0);
    let wall = linear(kn, e, 1.0); // wall restitution honoured with m_eff = m
    let tc = linear_contact_time(kn, 1.0, wall.gamma_n);
    let floor = plane(V3::zeros(), V3::z(), mu);
    let lo = V3::new(-10.0, -3.0, -1.0);
    let p = one_particle(V3::new(0.0, 0.0, 0.51), V3::new(vt, 0.0, -vn));
    let mut s = System::new(
        p,
        wall,
        mu,
        vec![floor],
        vec![wall],
        config(tc / 500.0, V3::zeros(), lo, V3::new(10.0, 3.0, 3.0)),
    )
    .unwrap();
    while s.particles.pos[0].z < 0.6 {
        s.step();
    }
    let w = s.particles.omega[0].y; // spin about +y for motion along +x over a floor
    let expect = 5.0 * mu * (1.0 + e) * vn / (2.0 * 0.5);
    let e_sim = s.particles.vel[0].z / vn;
    assert!((e_sim - e).abs() / e < 0.005, "wall restitution {e_sim}");
    assert!(
        (w - expect).abs() / expect < 0.02,
        "spin {w}, rigid-body {expect}"
    );
}

/// Sphere on an incline of angle θ (gravity tilted): returns displacement along the slope
/// after `t` and the final velocity.
fn incline(theta: f64, mu: f64, rotation: bool, t: f64) -> (f64, f64) {
    let kn = 2.0e5;
    let model = linear(kn, 0.5, 1.0);
    let tc = linear_contact_time(kn, 1.0, model.gamma_n);
    let g = V3::new(theta.sin(), 0.0, -theta.cos());
    let floor = plane(V3::zeros(), V3::z(), mu);
    let z0 = 0.5 - theta.cos() / kn;
    let mut cfg = config(
        tc / 50.0,
        g,
        V3::new(-50.0, -3.0, -1.0),
        V3::new(50.0, 3.0, 3.0),
    );
    cfg.rotation = rotation;
    let mut s = System::new(
        one_particle(V3::new(0.0, 0.0, z0), V3::zeros()),
        model,
        mu,
        vec![floor],
        vec![model],
        cfg,
    )
    .unwrap();
    while s.time < t {
        s.step();
    }
    (s.particles.pos[0].x, s.particles.vel[0].x)
}

#[test]
fn non_rotating_sphere_sticks_below_atan_mu_and_slides_above() {
    let mu: f64 = 0.5;
    let t = 4.0;
    let (x_stick, _) = incline((0.9 * mu).atan(), mu, false, t);
    assert!(
        x_stick.abs() < 1e-4,
        "should stick below atan(mu): moved {x_stick}"
    );
    let theta = (1.1 * mu).atan();
    let (x, v) = incline(theta, mu, false, t);
    let a = theta.sin() - mu * theta.cos();
    assert!(
        (v - a * t).abs() / (a * t) < 0.02,
        "sliding speed {v}, expected {}",
        a * t
    );
    assert!((x - 0.5 * a * t * t).abs() / (0.5 * a * t * t) < 0.02);
}

#[test]
fn rotating_sphere_rolls_without_slip_below_tan_3_5_mu_and_slips_above() {
    // Rolling sphere: friction needed is (2/7) m g sinθ, so it slips only for tanθ > 7μ/2.
    let mu: f64 = 0.2;
    let t = 4.0;
    let theta = (0.8 * 3.5 * mu).atan();
    let (_, v) = incline(theta, mu, true, t);
    let a_roll = 5.0 / 7.0 * theta.sin();
    assert!(
        (v - a_roll * t).abs() / (a_roll * t) < 0.02,
        "rolling: v {v} vs {}",
        a_roll * t
    );
    let theta = (1.2 * 3.5 * mu).atan();
    let (_, v) = incline(theta, mu, true, t);
    let a_slip = theta.sin() - mu * theta.cos();
    assert!(
        (v - a_slip * t).abs() / (a_slip * t) < 0.02,
        "slipping: v {v} vs {}",
        a_slip * t
    );
}

#[test]
fn contact_history_survives_neighbour_rebuilds() {
    // An oblique frictional collision (sticking, then sliding) and a sphere sliding on a
    // wall: forcing a rebuild every step must not change a single bit of the result.
    let run = |rebuild_every_step: bool| {
        let kn = 2.0e5;
        let model = LinearSpringDashpot {
            gamma_t: 20.0,
            ..linear(kn, 0.9, 0.5)
        };
        let wall = LinearSpringDashpot {
            gamma_t: 20.0,
            ..linear(kn, 0.9, 1.0)
        };
        let mut p = Particles::default();
        p.push(
            0,
            V3::new(-0.51, 0.0, 0.5),
            V3::new(0.5, 0.4, 0.0),
            V3::new(0.0, 0.0, 3.0),
            0.5,
            1.0,
        );
        p.push(
            1,
            V3::new(0.51, 0.2, 0.5),
            V3::new(-0.5, -0.4, 0.0),
            V3::zeros(),
            0.5,
            1.0,
        );
        let floor = plane(V3::zeros(), V3::z(), 0.4);
        let tc = linear_contact_time(kn, 0.5, model.gamma_n);
        let lo = V3::new(-5.0, -5.0, -1.0);
        let mut s = System::new(
            p,
            model,
            0.5,
            vec![floor],
            vec![wall],
            config(
                tc / 50.0,
                V3::new(0.0, 0.0, -1.0),
                lo,
                V3::new(5.0, 5.0, 5.0),
            ),
        )
        .unwrap();
        for _ in 0..400 {
            s.step();
            if rebuild_every_step {
                s.rebuild_neighbors();
            }
        }
        let mut state: Vec<(u32, [u64; 9])> = (0..2)
            .map(|i| {
                let (x, v, w) = (s.particles.pos[i], s.particles.vel[i], s.particles.omega[i]);
                (
                    s.particles.id[i],
                    [x.x, x.y, x.z, v.x, v.y, v.z, w.x, w.y, w.z].map(f64::to_bits),
                )
            })
            .collect();
        state.sort();
        (state, s.rebuilds)
    };
    let (a, rebuilds_a) = run(false);
    let (b, rebuilds_b) = run(true);
    assert!(rebuilds_b > rebuilds_a + 300, "rebuilds were not forced");
    assert_eq!(a, b, "history lost or altered at a rebuild");
}

/// The pair kernel's records keep each particle's radius and mass from the last rebuild
/// (the drift writes only position, velocity and spin): a rebuild that re-orders the
/// particles must refresh them. Three spheres of different radii, in three neighbour cells
/// and within the skin of each other, move on by one place (the cell order turns over),
/// `rebuild_neighbors` re-sorts them, and the contacts that follow (Hertz-Mindlin: the force
/// depends on both radii through R*; with two spheres a stale swap would cancel in
/// R* = a_i a_j / (a_i + a_j)) must be bitwise those of a system built afresh from that
/// state.
#[test]
fn rebuild_refreshes_the_radius_and_mass_of_reordered_pair_records() {
    let model = HertzMindlin::from_material(1.0e6, 0.3, 0.8);
    let lo = V3::new(-5.0, -5.0, -5.0);
    let build = |p: Particles| {
        System::new(
            p,
            model,
            0.5,
            vec![],
            vec![],
            config(2.0e-4, V3::zeros(), lo, -lo),
        )
        .unwrap()
    };
    // centres 0.9 d apart: gaps of 0.1 and 0.25 d (inside the 0.3 d skin), cells 1.43 d wide
    let xs = [-0.95, -0.05, 0.85];
    let radii = [0.5, 0.3, 0.35];
    let masses = [1.0, 0.2, 0.5];
    let mut before = Particles::default();
    for k in 0..3 {
        let v = V3::new(-0.05 * xs[k], 0.02, 0.0);
        before.push(
            k as u32,
            V3::new(xs[k], 0.0, 0.0),
            v,
            V3::z(),
            radii[k],
            masses[k],
        );
    }
    let mut moved = build(before);
    let first = moved.particles.id.clone();
    // every sphere to the next one's place (the last to the first's): gaps of 0.1 and
    // 0.05 d, no contact yet (the forces of the last evaluation are zero in both systems)
    let p = &mut moved.particles;
    let places: Vec<V3> = p.pos.clone();
    for i in 0..3 {
        p.pos[i] = places[(i + 1) % 3];
        // towards the middle: both pairs in contact within 0.6 time units
        p.vel[i] = V3::new(-0.2 * p.pos[i].x, 0.02, 0.0);
    }
    moved.rebuild_neighbors();
    assert_ne!(
        moved.particles.id, first,
        "the rebuild did not re-order the particles"
    );
    assert_eq!(
        moved.pair_count(),
        2,
        "the neighbouring pairs are not listed at the rebuild"
    );
    let mut fresh = build(moved.particles.clone());
    let state = |s: &System<HertzMindlin>| {
        let p = &s.particles;
        let mut rows: Vec<(u32, [u64; 9])> = (0..p.len())
            .map(|i| {
                let (x, v, w) = (p.pos[i], p.vel[i], p.omega[i]);
                let bits = [x.x, x.y, x.z, v.x, v.y, v.z, w.x, w.y, w.z].map(f64::to_bits);
                (p.id[i], bits)
            })
            .collect();
        rows.sort();
        rows
    };
    let start = state(&moved);
    for _ in 0..5_000 {
        moved.step();
        fresh.step();
    }
    let end = state(&moved);
    assert!(
        start.iter().zip(&end).all(|(a, b)| a.1[3..6] != b.1[3..6]),
        "no contact force changed a velocity"
    );
    assert_eq!(end, state(&fresh));
}

//! The DEM stress coarse-grainer (`analysis::particle_stress`, paper eq A.9) against hand
//! computations and a force balance: a pair contact and a particle-wall contact from the
//! solver's own forces, a contactless gas, and a settled bed whose vertical stress carries
//! the weight above it.

use silo_verify::analysis::ParticleFrame;
use silo_verify::analysis::fields::SlabGrid;
use silo_verify::analysis::particle_stress::{bin_stress, pressure};
use silo_verify::dem::*;

mod common;

fn stress_of<M: ContactModel>(sys: &System<M>, grid: SlabGrid) -> [f64; 6] {
    let f = ParticleFrame::from(sys);
    bin_stress(grid, &f, &sys.contacts()).sigma[0]
}

#[test]
fn a_pair_contact_at_rest_gives_minus_r_kn_delta_over_v() {
    let kn = 1e4;
    let mut p = Particles::default();
    let r = 0.99; // overlap δ = 0.01 d
    p.push(
        0,
        V3::new(2.0, 2.0, 2.0),
        V3::zeros(),
        V3::zeros(),
        0.5,
        1.0,
    );
    p.push(
        1,
        V3::new(2.0 + r, 2.0, 2.0),
        V3::zeros(),
        V3::zeros(),
        0.5,
        1.0,
    );
    let cfg = common::config(1e-4, V3::zeros(), V3::zeros(), V3::new(4.0, 4.0, 4.0));
    let sys = System::new(p, common::linear(kn, 0.9, 0.5), 0.0, vec![], vec![], cfg).unwrap();
    assert_eq!(sys.contacts().len(), 1);
    let grid = SlabGrid::covering((0.0, 4.0), 4.0, (0.0, 4.0), 4.0, (0.0, 4.0));
    let s = stress_of(&sys, grid);
    let want = -r * kn * (1.0 - r) / 64.0;
    assert!((s[0] - want).abs() < 1e-9 * want.abs(), "{s:?} vs {want}");
    assert!(s[1].abs() < 1e-12 && s[2].abs() < 1e-12 && s[3].abs() < 1e-12);
    assert!((pressure(&s) + want / 3.0).abs() < 1e-9);
}

#[test]
fn a_particle_on_a_wall_gives_minus_branch_kn_delta_over_v() {
    let kn = 1e4;
    let delta = 0.005;
    let mut p = Particles::default();
    p.push(
        0,
        V3::new(1.0, 1.0, 0.5 - delta),
        V3::zeros(),
        V3::zeros(),
        0.5,
        1.0,
    );
    let cfg = common::config(1e-4, V3::zeros(), V3::zeros(), V3::new(2.0, 2.0, 2.0));
    let floor = common::plane(V3::zeros(), V3::new(0.0, 0.0, 1.0), 0.0);
    let m = common::linear(kn, 0.9, 1.0);
    let sys = System::new(p, m, 0.0, vec![floor], vec![m], cfg).unwrap();
    assert_eq!(sys.contacts().len(), 1);
    let grid = SlabGrid::covering((0.0, 2.0), 2.0, (0.0, 2.0), 2.0, (0.0, 2.0));
    let s = stress_of(&sys, grid);
    // branch from the centre to the contact point: −(a − δ) ẑ; force kn δ ẑ
    let want = -(0.5 - delta) * kn * delta / 8.0;
    assert!((s[2] - want).abs() < 1e-9 * want.abs(), "{s:?} vs {want}");
    assert!(s[0].abs() < 1e-12 && s[4].abs() < 1e-12);
}

#[test]
fn a_gas_of_non_touching_particles_has_p_equal_n_m_v2_over_3() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut p = Particles::default();
    let mut k = 0;
    for i in 0..5 {
        for j in 0..5 {
            for l in 0..5 {
                let x = V3::new(
                    1.0 + 2.0 * i as f64,
                    1.0 + 2.0 * j as f64,
                    1.0 + 2.0 * l as f64,
                );
                let v = V3::new(
                    rng.r#gen::<f64>() - 0.3,
                    rng.r#gen::<f64>(),
                    rng.r#gen::<f64>() - 0.5,
                );
                p.push(k, x, v, V3::zeros(), 0.5, 1.0);
                k += 1;
            }
        }
    }
    let cfg = common::config(1e-4, V3::zeros(), V3::zeros(), V3::new(10.0, 10.0, 10.0));
    let sys = System::new(p, common::linear(1e4, 0.9, 0.5), 0.0, vec![], vec![], cfg).unwrap();
    assert!(sys.contacts().is_empty());
    let grid = SlabGrid::covering((0.0, 10.0), 10.0, (0.0, 10.0), 10.0, (0.0, 10.0));
    let s = stress_of(&sys, grid);
    let n = sys.len() as f64;
    let mean = sys.particles.vel.iter().sum::<V3>() / n;
    let v2: f64 = sys
        .particles
        .vel
        .iter()
        .map(|v| (v - mean).norm_squared())
        .sum();
    let want = v2 / 3.0 / 1000.0; // n m ⟨v'²⟩ / 3 with n = N / V, m = 1
    assert!(
        (pressure(&s) - want).abs() < 1e-12,
        "{} vs {want}",
        pressure(&s)
    );
}

/// A bed settled in a closed box with frictionless walls carries its weight: the mean σ_zz
/// of a full-cross-section layer equals minus the weight above per unit area, averaged
/// over the layer. With wall friction the walls carry part of it (Janssen).
fn settled_bed_balance(wall_friction: f64) -> Vec<(f64, f64, f64)> {
    use rand::{Rng, SeedableRng};
    let w = 6.0;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut p = Particles::default();
    let mut k = 0;
    for l in 0..16 {
        for i in 0..5 {
            for j in 0..5 {
                let mut jitter = || (rng.r#gen::<f64>() - 0.5) * 0.1;
                let x = V3::new(
                    0.6 + 1.2 * i as f64 + jitter(),
                    0.6 + 1.2 * j as f64 + jitter(),
                    0.6 + 1.2 * l as f64,
                );
                p.push(k, x, V3::zeros(), V3::zeros(), 0.5, 1.0);
                k += 1;
            }
        }
    }
    let kn = 2e4;
    let m = common::linear(kn, 0.5, 0.5);
    let mw = common::linear(kn, 0.5, 1.0);
    let walls = vec![
        common::plane(V3::zeros(), V3::new(0.0, 0.0, 1.0), wall_friction),
        common::plane(V3::zeros(), V3::new(1.0, 0.0, 0.0), wall_friction),
        common::plane(V3::new(w, 0.0, 0.0), V3::new(-1.0, 0.0, 0.0), wall_friction),
        common::plane(V3::zeros(), V3::new(0.0, 1.0, 0.0), wall_friction),
        common::plane(V3::new(0.0, w, 0.0), V3::new(0.0, -1.0, 0.0), wall_friction),
    ];
    let cfg = common::config(
        2e-3,
        V3::new(0.0, 0.0, -1.0),
        V3::zeros(),
        V3::new(w, w, 30.0),
    );
    let mut sys = System::new(p, m, 0.5, walls, vec![mw; 5], cfg).unwrap();
    for _ in 0..60_000 {
        sys.step();
    }
    assert!(sys.translational_kinetic_energy() / (sys.len() as f64) < 1e-5);
    let frame = ParticleFrame::from(&sys);
    let h = 3.0;
    let grid = SlabGrid::covering((0.0, w), w, (0.0, 18.0), h, (0.0, w));
    let s = bin_stress(grid, &frame, &sys.contacts());
    // weight above height z per unit area, averaged over each layer
    let weight_above = |zz: f64| {
        frame
            .pos
            .iter()
            .zip(&frame.mass)
            .filter(|(x, _)| x.z > zz)
            .map(|(_, m)| m)
            .sum::<f64>()
            / (w * w)
    };
    let top = frame.pos.iter().map(|x| x.z).fold(0.0, f64::max);
    (0..grid.nz)
        .map(|k| {
            let (z0, z1) = (k as f64 * h, (k + 1) as f64 * h);
            let avg = (0..200)
                .map(|q| weight_above(z0 + (q as f64 + 0.5) / 200.0 * h))
                .sum::<f64>()
                / 200.0;
            (0.5 * (z0 + z1), -s.sigma[k][2], avg)
        })
        .filter(|&(zc, _, _)| zc > 2.0 && zc + 0.5 * h < top - 2.0)
        .collect()
}

#[test]
fn a_settled_bed_with_frictionless_walls_carries_its_weight() {
    let rows = settled_bed_balance(0.0);
    assert!(rows.len() >= 2, "{rows:?}");
    for (z, s, w) in &rows {
        eprintln!("frictionless walls: z = {z:.1} d: -sigma_zz = {s:.4}, weight above = {w:.4}");
        assert!((s - w).abs() < 0.01 * w, "z = {z}: -σ_zz {s} vs weight {w}");
    }
    let rows = settled_bed_balance(0.5);
    for (z, s, w) in &rows {
        eprintln!(
            "wall friction 0.5: z = {z:.1} d: -sigma_zz = {s:.4}, weight above = {w:.4} ({:+.1} %)",
            100.0 * (s - w) / w
        );
    }
}

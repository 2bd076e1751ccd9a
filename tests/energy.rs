//! Energy conservation with e = 1 and no friction over many collisions (velocity Verlet is
//! symplectic: the energy error stays bounded and small instead of drifting).
mod common;
use common::*;
use rand::{Rng, SeedableRng};
use silo_verify::dem::*;

fn gas(n_side: usize, gravity: V3, seed: u64) -> System<LinearSpringDashpot> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let l = 1.6 * n_side as f64;
    let mut p = Particles::default();
    let mut id = 0;
    for i in 0..n_side {
        for j in 0..n_side {
            for k in 0..n_side {
                let x = V3::new(
                    0.8 + 1.6 * i as f64,
                    0.8 + 1.6 * j as f64,
                    0.8 + 1.6 * k as f64,
                );
                let v = V3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                );
                p.push(id, x, v, V3::zeros(), 0.5, 1.0);
                id += 1;
            }
        }
    }
    let model = linear(2.0e5, 1.0, 0.5);
    let wall = linear(2.0e5, 1.0, 1.0);
    let walls = vec![
        plane(V3::zeros(), V3::x(), 0.0),
        plane(V3::new(l, 0.0, 0.0), -V3::x(), 0.0),
        plane(V3::zeros(), V3::y(), 0.0),
        plane(V3::new(0.0, l, 0.0), -V3::y(), 0.0),
        plane(V3::zeros(), V3::z(), 0.0),
        plane(V3::new(0.0, 0.0, l), -V3::z(), 0.0),
    ];
    let tc = contact::linear_contact_time(2.0e5, 0.5, 0.0);
    System::new(
        p,
        model,
        0.0,
        walls,
        vec![wall],
        config(tc / 50.0, gravity, V3::zeros(), V3::new(l, l, l)),
    )
    .unwrap()
}

#[test]
fn elastic_frictionless_gas_conserves_energy() {
    let mut s = gas(6, V3::zeros(), 3);
    let e0 = total_energy(&s);
    let mut collisions_seen = 0;
    let mut worst: f64 = 0.0;
    for step in 0..100_000 {
        s.step();
        if step % 100 == 0 {
            collisions_seen += s.contact_count();
            worst = worst.max((total_energy(&s) - e0).abs() / e0);
        }
    }
    assert!(
        collisions_seen > 200,
        "too few collisions to test anything: {collisions_seen}"
    );
    assert!(worst < 2e-3, "relative energy error {worst:.3e}");
}

#[test]
fn elastic_bed_under_gravity_conserves_energy() {
    let mut s = gas(5, V3::new(0.0, 0.0, -1.0), 4);
    let e0 = total_energy(&s);
    let scale = s.kinetic_energy() + 125.0 * 4.0; // energies of order KE + m g L
    let mut worst: f64 = 0.0;
    for step in 0..100_000 {
        s.step();
        if step % 100 == 0 {
            worst = worst.max((total_energy(&s) - e0).abs() / scale);
        }
    }
    assert!(worst < 2e-3, "relative energy error {worst:.3e}");
}

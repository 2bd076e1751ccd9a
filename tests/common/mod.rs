#![allow(dead_code)]
use silo_verify::dem::*;

pub fn config(dt: f64, gravity: V3, lo: V3, hi: V3) -> SystemConfig {
    SystemConfig {
        dt,
        gravity,
        skin: 0.3,
        rotation: true,
        removal_z: None,
        domain: Domain {
            lo,
            hi,
            periodic: [false; 3],
        },
    }
}

pub fn linear(kn: f64, e: f64, meff: f64) -> LinearSpringDashpot {
    let g = if e < 1.0 {
        contact::gamma_n_for_restitution(kn, meff, e)
    } else {
        0.0
    };
    LinearSpringDashpot {
        kn,
        kt: 2.0 / 7.0 * kn,
        gamma_n: g,
        gamma_t: 0.0,
    }
}

pub fn one_particle(pos: V3, vel: V3) -> Particles {
    let mut p = Particles::default();
    p.push(0, pos, vel, V3::zeros(), 0.5, 1.0);
    p
}

pub fn plane(point: V3, normal: V3, friction: f64) -> Wall {
    Wall {
        shape: WallShape::Plane { point, normal },
        friction,
        model: 0,
    }
}

pub fn total_energy<M: ContactModel>(s: &System<M>) -> f64 {
    s.kinetic_energy() + s.gravitational_energy() + s.elastic_energy()
}

/// Run options for a test writing into `dir` (packing cache inside it, no progress bar).
pub fn test_options(dir: &std::path::Path, threads: usize) -> silo_verify::options::RunOptions {
    silo_verify::options::RunOptions {
        out: dir.to_path_buf(),
        threads,
        quiet: true,
        packing_cache: dir.join("cache"),
        command: "test".into(),
    }
}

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
            lees_edwards: None,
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

/// Two particles (at heights `z`) for deck tests.
pub fn two_particles(z: [f64; 2]) -> silo_verify::analysis::ParticleFrame {
    silo_verify::analysis::ParticleFrame {
        id: vec![0, 1],
        pos: vec![V3::new(2.0, 2.0, z[0]), V3::new(5.0, 5.0, z[1])],
        vel: vec![V3::zeros(); 2],
        omega: vec![V3::zeros(); 2],
        radius: vec![0.5; 2],
        mass: vec![1.0; 2],
        time: 0.0,
        contacts: None,
    }
}

/// The silo deck settings of the deck snapshots (tests/snapshots/silo-quick.deck).
pub fn silo_deck_settings(ranks: usize) -> silo_verify::backend::liggghts::SiloDeckSettings {
    silo_verify::backend::liggghts::SiloDeckSettings {
        stop_mass: 360.0,
        max_time: 300.0,
        chunk_steps: 63610,
        thermo_every: 64,
        dump_every: 1590,
        slab_y: (4.0, 6.0),
        snapshot_every: 5000,
        stress_every: 0,
        ranks,
    }
}

use silo_verify::case::{ContactLaw, load_case};
use silo_verify::dem::silo::*;
use silo_verify::dem::*;
fn main() {
    let case = load_case("silo-quick").unwrap();
    let (spec, _fill, _d, _r) = silo_verify::case::silo_specs(&case);
    let ContactLaw::Linear(pair) = case.contact.pair else {
        panic!()
    };
    let ContactLaw::Linear(wall) = case.contact.wall else {
        panic!()
    };
    let p = spec.lattice();
    let top = p.pos.iter().map(|x| x.z).fold(0.0, f64::max) + 1.0;
    let mu: f64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(0.0);
    let mut sys = System::new(
        p,
        pair,
        mu,
        silo_walls(&spec, false, mu),
        vec![wall],
        SystemConfig {
            dt: case.dt,
            gravity: V3::new(0.0, 0.0, -1.0),
            skin: 0.3,
            contact_skin: 0.3,
            rotation: true,
            removal_z: None,
            domain: silo_domain(&spec, top),
            tangential_cap: case.file.contact.tangential_cap,
        },
    )
    .unwrap();
    let n = sys.len() as f64;
    let mut next = 0.0;
    while sys.time < 40.0 {
        sys.step();
        if sys.time >= next {
            let p = &sys.particles;
            let vmax = p.vel.iter().map(|v| v.norm()).fold(0.0, f64::max);
            let zmax = p.pos.iter().map(|v| v.z).fold(0.0, f64::max);
            let rot: f64 = p.omega.iter().map(|w| w.norm_squared()).sum::<f64>();
            println!(
                "t={:.1} ke/n={:.3e} vmax={:.3} zmax={:.2} rot={:.3e} pairs={} contacts={}",
                sys.time,
                sys.kinetic_energy() / n,
                vmax,
                zmax,
                rot,
                sys.pair_count(),
                sys.contact_count()
            );
            next += 2.0;
        }
    }
}

//! Contact-level cross-checks in three columns: analytic, native, LIGGGHTS 3.8.
//! Without `liggghts` on PATH the tests are skipped locally and fail under CI (CI=true).
mod common;
use silo_verify::backend::liggghts;
use silo_verify::backend::native_dem::run_case;
use silo_verify::case::load_case;
use std::time::Duration;

fn have_liggghts() -> bool {
    match liggghts::find_binary() {
        Ok(_) => true,
        Err(e) if std::env::var("CI").is_ok_and(|v| v == "true") => {
            panic!("CI needs LIGGGHTS: {e}")
        }
        Err(e) => {
            eprintln!("skipped: {e}");
            false
        }
    }
}

/// Writes an explicit case (TOML + CSV) and returns the final state of particle `which`
/// from the native run and from LIGGGHTS: (vx, vz, omega_y) each.
fn both(dir: &std::path::Path, toml: &str, csv: &str, which: u32) -> ([f64; 3], [f64; 3]) {
    std::fs::write(dir.join("p.csv"), csv).unwrap();
    std::fs::write(dir.join("case.toml"), toml).unwrap();
    let case = load_case(dir.join("case.toml").to_str().unwrap()).unwrap();
    let opts = common::test_options(&dir.join("out"), 1);
    let res = run_case(&case, &opts).unwrap();
    let traj = std::fs::read_to_string(res.join("trajectory.csv")).unwrap();
    let last: Vec<f64> = traj
        .lines()
        .rev()
        .find(|l| l.split(',').nth(1) == Some(&which.to_string()))
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    let native = [last[5], last[7], last[9]];
    let frame0 = {
        let p = silo_verify::backend::explicit::read_particles_csv(&dir.join("p.csv")).unwrap();
        silo_verify::analysis::ParticleFrame {
            id: p.id,
            pos: p.pos,
            vel: p.vel,
            omega: p.omega,
            radius: p.radius,
            mass: p.mass,
            time: 0.0,
            contacts: None,
        }
    };
    let e = case.file.particles.as_ref().unwrap();
    let deck =
        liggghts::write_particles_deck(&case, &frame0, &dir.join("liggghts"), e.duration).unwrap();
    liggghts::run_deck(&deck, Duration::from_secs(120)).unwrap();
    let frames = liggghts::parse_dump(&deck.dump, case.dt).unwrap();
    let f = frames.last().unwrap();
    let k = f.id.iter().position(|&i| i == which).unwrap();
    (native, [f.vel[k].x, f.vel[k].z, f.omega[k].y])
}

const HEADER: &str = "x,y,z,vx,vy,vz,wx,wy,wz,diameter,density\n";

#[test]
fn binary_collision_restitution_three_columns() {
    if !have_liggghts() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let toml = r#"scene = "particles"
[contact]
model = "linear"
kn = 2.0e5
restitution = 0.91
friction = 0.5
[wall]
friction = 0.1
[time]
dt_over_tc = 0.01
[particles]
file = "p.csv"
duration = 0.1
gravity = [0.0, 0.0, 0.0]
trajectory_interval = 0.1
domain_lo = [-5.0, -5.0, -5.0]
domain_hi = [5.0, 5.0, 5.0]
"#;
    let csv = format!(
        "{HEADER}-0.52,0,0,0.5,0,0,0,0,0,1,1.909859317102744\n0.52,0,0,-0.5,0,0,0,0,0,1,1.909859317102744\n"
    );
    let (n, l) = both(dir.path(), toml, &csv, 1);
    let (e_native, e_liggghts) = (n[0], l[0]); // particle 1 leaves at +e/2 ... relative speed e
    let e_native = 2.0 * e_native;
    let e_liggghts = 2.0 * e_liggghts;
    eprintln!("restitution | analytic 0.9100 | native {e_native:.4} | LIGGGHTS {e_liggghts:.4}");
    assert!((e_native - 0.91).abs() < 0.005 * 0.91);
    assert!(
        (e_liggghts - 0.91).abs() < 0.005 * 0.91,
        "LIGGGHTS restitution {e_liggghts}"
    );
}

#[test]
fn oblique_wall_impact_spin_three_columns() {
    if !have_liggghts() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let toml = r#"scene = "particles"
[contact]
model = "linear"
kn = 2.0e5
restitution = 0.9
friction = 0.3
[wall]
friction = 0.3
[time]
dt_over_tc = 0.002
[particles]
file = "p.csv"
duration = 0.05
gravity = [0.0, 0.0, 0.0]
trajectory_interval = 0.05
domain_lo = [-5.0, -5.0, -1.0]
domain_hi = [5.0, 5.0, 5.0]
[[particles.planes]]
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
"#;
    let csv = format!("{HEADER}-1.0,0,0.51,5,0,-1,0,0,0,1,1.909859317102744\n");
    let (n, l) = both(dir.path(), toml, &csv, 0);
    let spin = 5.0 * 0.3 * (1.0 + 0.9) * 1.0 / (2.0 * 0.5);
    eprintln!(
        "wall restitution | analytic 0.900 | native {:.4} | LIGGGHTS {:.4}",
        n[1], l[1]
    );
    eprintln!(
        "rebound spin     | analytic {spin:.4} | native {:.4} | LIGGGHTS {:.4}",
        n[2], l[2]
    );
    eprintln!(
        "tangential speed | analytic {:.4} | native {:.4} | LIGGGHTS {:.4}",
        5.0 - 0.3 * 1.9,
        n[0],
        l[0]
    );
    assert!((n[2] - spin).abs() < 0.02 * spin);
    assert!(
        (l[1] - 0.9).abs() < 0.005 * 0.9,
        "LIGGGHTS wall restitution {}",
        l[1]
    );
    assert!((l[2] - spin).abs() < 0.02 * spin, "LIGGGHTS spin {}", l[2]);
}

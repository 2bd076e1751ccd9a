//! The explicit-particles scene through the CLI entry point, with periodic boundaries.
mod common;
use silo_verify::backend::native_dem::run_case;
use silo_verify::case::load_case;

#[test]
fn periodic_collision_through_minimum_image_has_case_restitution() {
    let case = load_case("tests/data/periodic-collision.toml").unwrap();
    let out = tempfile::tempdir().unwrap();
    let opts = common::test_options(out.path(), 2);
    let dir = run_case(&case, &opts).unwrap();
    let traj = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let rows: Vec<Vec<f64>> = traj
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let last: Vec<&Vec<f64>> = rows.iter().rev().take(2).collect();
    // both spheres reversed: approach speed 2, separation speed 2 e
    for r in &last {
        let vx = r[5];
        let x = r[2];
        assert!(vx.abs() > 0.5, "sphere did not collide: {r:?}");
        assert!(
            (0.0..4.0).contains(&x),
            "position not wrapped into the box: {x}"
        );
    }
    let rel = (last[0][5] - last[1][5]).abs();
    assert!((rel / 2.0 - 0.9).abs() < 0.005, "restitution {}", rel / 2.0);
    assert!(dir.join("summary.json").is_file() && dir.join("final.vtp").is_file());
}

/// Runs the periodic-collision case on the particle CSV `csv` and returns its error.
fn error_with_particles(csv: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("p.csv"), csv).unwrap();
    let case = std::fs::read_to_string("tests/data/periodic-collision.toml")
        .unwrap()
        .replace("two-spheres.csv", "p.csv");
    std::fs::write(dir.path().join("c.toml"), case).unwrap();
    let c = load_case(dir.path().join("c.toml").to_str().unwrap()).unwrap();
    let opts = common::test_options(&dir.path().join("out"), 1);
    format!("{:#}", run_case(&c, &opts).expect_err("must be rejected"))
}

#[test]
fn bad_particle_file_names_row_and_column() {
    let e = error_with_particles(
        "x,y,z,vx,vy,vz,wx,wy,wz,diameter,density\n1,1,1,0,0,0,0,0,0,oops,1\n",
    );
    assert!(
        e.contains("p.csv") && e.contains("row 2") && e.contains("diameter"),
        "{e}"
    );
}

#[test]
fn overlapping_start_is_an_error() {
    let e = error_with_particles(
        "x,y,z,vx,vy,vz,wx,wy,wz,diameter,density\n0.2,2,2,0,0,0,0,0,0,1,1\n3.8,2,2,0,0,0,0,0,0,1,1\n",
    );
    assert!(e.contains("overlap") && e.contains("rows 2 and 3"), "{e}");
}

/// `run` reuses a result only while every input is unchanged: editing the particle file the
/// case names (not the case itself) reruns it.
#[test]
fn an_edited_particle_file_makes_the_result_stale() {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("c.toml");
    std::fs::copy("tests/data/periodic-collision.toml", &case).unwrap();
    let csv = dir.path().join("two-spheres.csv");
    std::fs::copy("tests/data/two-spheres.csv", &csv).unwrap();
    let out = dir.path().join("out");
    let run = || {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_silo-verify"))
            .args(["run", case.to_str().unwrap(), "--quiet", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr)
    };
    let summary = || std::fs::read_to_string(out.join("c/native-dem/summary.json")).unwrap();
    assert!(!run().contains("up to date"));
    let first = summary();
    assert!(run().contains("up to date"), "unchanged inputs are reused");
    let text = std::fs::read_to_string(&csv)
        .unwrap()
        .replace("-1.0,0.0,0.0", "-0.5,0.0,0.0");
    std::fs::write(&csv, text).unwrap();
    let third = run();
    assert!(!third.contains("up to date"), "{third}");
    assert_ne!(summary(), first, "the rerun wrote a new result");
}

/// A sphere that starts inside a plane is refused with the plane's key and the row, not
/// shot out of it at thousands of d/sqrt(d/g).
#[test]
fn a_sphere_starting_inside_a_plane_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("p.csv"),
        "x,y,z,vx,vy,vz,wx,wy,wz,diameter,density\n2,2,2,0,0,0,0,0,0,1,1\n2,2,0.2,0,0,0,0,0,0,1,1\n",
    )
    .unwrap();
    let case = std::fs::read_to_string("tests/data/periodic-collision.toml")
        .unwrap()
        .replace("two-spheres.csv", "p.csv")
        .replace(
            "periodic = [true, true, true]",
            "periodic = [true, true, false]",
        )
        + "\n[[particles.planes]]\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n";
    std::fs::write(dir.path().join("c.toml"), case).unwrap();
    let c = load_case(dir.path().join("c.toml").to_str().unwrap()).unwrap();
    let opts = common::test_options(&dir.path().join("out"), 1);
    let e = format!("{:#}", run_case(&c, &opts).expect_err("must be refused"));
    assert!(
        e.contains("particles.planes[0]") && e.contains("row 3") && e.contains("30.0 %"),
        "{e}"
    );
}

/// Without `contact.characteristic_velocity`, a Hertzian explicit scene takes the impact
/// speed from its particles (two spheres at ±3: approach speed 6), not 1: the collision
/// time (and so dt) is the one of the actual impact, and the choice is noted.
#[test]
fn the_hertzian_collision_time_comes_from_the_particle_speeds() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("p.csv"),
        "x,y,z,vx,vy,vz,wx,wy,wz,diameter,density\n1.4,2,2,3,0,0,0,0,0,1,1.909859317102744\n2.6,2,2,-3,0,0,0,0,0,1,1.909859317102744\n",
    )
    .unwrap();
    let base = std::fs::read_to_string("tests/data/periodic-collision.toml")
        .unwrap()
        .replace("two-spheres.csv", "p.csv")
        .replace(
            "model = \"linear\"\nkn = 2.0e5",
            "model = \"hertz-mindlin\"\nyoungs_modulus = 1.0e6\npoisson_ratio = 0.3",
        );
    let load = |text: String| {
        std::fs::write(dir.path().join("c.toml"), text).unwrap();
        load_case(dir.path().join("c.toml").to_str().unwrap()).unwrap()
    };
    let derived = load(base.clone());
    let given = load(base.replace(
        "poisson_ratio = 0.3",
        "poisson_ratio = 0.3\ncharacteristic_velocity = 6.0",
    ));
    let at_one = load(base.replace(
        "poisson_ratio = 0.3",
        "poisson_ratio = 0.3\ncharacteristic_velocity = 1.0",
    ));
    let (t, t6, t1) = (
        derived.contact.collision_time,
        given.contact.collision_time,
        at_one.contact.collision_time,
    );
    assert!((t / t6 - 1.0).abs() < 1e-12, "{t} vs {t6}");
    // Hertz: t_c ∝ v^(-1/5), so the speed-1 estimate is 6^(1/5) = 1.43 times too long
    assert!((t1 / t - 6f64.powf(0.2)).abs() < 1e-9, "{t1} / {t}");
    assert!(
        derived
            .warnings
            .iter()
            .any(|w| w.contains("characteristic_velocity not set")),
        "{:?}",
        derived.warnings
    );
}

/// `output.contacts`: every contact of each trajectory row, with the overlap a_i + a_j − r
/// and the force of the law (linear spring, no damping at e = 1: F = k_n δ).
#[test]
fn the_contact_dump_gives_ids_points_forces_and_overlaps() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("p.csv"),
        "x,y,z,vx,vy,vz,wx,wy,wz,diameter,density\n1.5,2,2,0,0,0,0,0,0,1,1.909859317102744\n2.49,2,2,0,0,0,0,0,0,1,1.909859317102744\n",
    )
    .unwrap();
    let case = std::fs::read_to_string("tests/data/periodic-collision.toml")
        .unwrap()
        .replace("two-spheres.csv", "p.csv")
        .replace("restitution = 0.9", "restitution = 1.0")
        .replace("duration = 1.0", "duration = 0.0001")
        .replace("trajectory_interval = 0.1", "trajectory_interval = 0.0001")
        + "\n[output]\ncontacts = true\n";
    std::fs::write(dir.path().join("c.toml"), &case).unwrap();
    let c = load_case(dir.path().join("c.toml").to_str().unwrap()).unwrap();
    let opts = common::test_options(&dir.path().join("out"), 1);
    let res = run_case(&c, &opts).unwrap();
    let text = std::fs::read_to_string(res.join("contacts.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(silo_verify::output::CONTACT_COLUMNS));
    let first: Vec<f64> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    // t = 0: particles 0 and 1 (CSV rows), contact point halfway, overlap 0.01
    assert_eq!((first[0], first[1], first[2]), (0.0, 0.0, 1.0));
    assert!((first[3] - 1.995).abs() < 1e-12, "{first:?}");
    assert!((first[9] - 0.01).abs() < 1e-12, "{first:?}");
    // force on particle 0 (left) points to −x with magnitude k_n δ = 2e5 × 0.01
    assert!((first[6] + 2.0e3).abs() < 1e-6 * 2.0e3, "{first:?}");
    // without a trajectory interval the dump is refused with the key and the fix
    std::fs::write(
        dir.path().join("c.toml"),
        case.replace("trajectory_interval = 0.0001\n", ""),
    )
    .unwrap();
    let e = load_case(dir.path().join("c.toml").to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("output.contacts") && e.contains("trajectory_interval"),
        "{e}"
    );
}

/// `units = "si"`: the periodic collision given in SI (1 mm glass-like spheres, kn in N/m,
/// times in s, the particle file in m, m/s, kg/m³) is the reduced case after conversion:
/// the same trajectory to round-off.
#[test]
fn an_si_case_runs_as_its_reduced_equivalent() {
    let (d, rho, g): (f64, f64, f64) = (1.0e-3, 2500.0, 9.81);
    let m = rho * std::f64::consts::PI / 6.0 * d * d * d;
    let (t, v, k) = ((d / g).sqrt(), (g * d).sqrt(), m * g / d);
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("si.csv"),
        format!(
            "x,y,z,vx,vy,vz,wx,wy,wz,diameter,density\n{},{},{},{},0,0,0,0,0,{d},{rho}\n{},{},{},{},0,0,0,0,0,{d},{rho}\n",
            0.6 * d, 2.0 * d, 2.0 * d, -v, 3.4 * d, 2.0 * d, 2.0 * d, v
        ),
    )
    .unwrap();
    let si_case = format!(
        r#"scene = "particles"
units = "si"
[particle]
diameter = {d}
density = {rho}
[contact]
model = "linear"
kn = {}
restitution = 0.9
friction = 0.0
[wall]
friction = 0.0
[time]
dt_over_tc = 0.002
[particles]
file = "si.csv"
duration = {}
gravity = [0.0, 0.0, 0.0]
trajectory_interval = {}
domain_lo = [0.0, 0.0, 0.0]
domain_hi = [{}, {}, {}]
periodic = [true, true, true]
"#,
        2.0e5 * k,
        1.0 * t,
        0.1 * t,
        4.0 * d,
        4.0 * d,
        4.0 * d
    );
    std::fs::write(dir.path().join("si.toml"), si_case).unwrap();
    let si = load_case(dir.path().join("si.toml").to_str().unwrap()).unwrap();
    let reduced = load_case("tests/data/periodic-collision.toml").unwrap();
    assert!(
        (si.dt / reduced.dt - 1.0).abs() < 1e-12,
        "{} {}",
        si.dt,
        reduced.dt
    );
    let o = common::test_options(&dir.path().join("out"), 1);
    let a = std::fs::read_to_string(run_case(&si, &o).unwrap().join("trajectory.csv")).unwrap();
    let b =
        std::fs::read_to_string(run_case(&reduced, &o).unwrap().join("trajectory.csv")).unwrap();
    let rows = |s: &str| -> Vec<Vec<f64>> {
        s.lines()
            .skip(1)
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .collect()
    };
    let (ra, rb) = (rows(&a), rows(&b));
    assert_eq!(ra.len(), rb.len());
    let worst = ra
        .iter()
        .zip(&rb)
        .flat_map(|(x, y)| {
            x.iter()
                .zip(y)
                .map(|(p, q)| (p - q).abs() / q.abs().max(1.0))
        })
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "largest difference {worst}");
    // SI input elsewhere is refused with the key
    std::fs::write(
        dir.path().join("silo.toml"),
        "base = \"silo-quick\"\nunits = \"si\"\n",
    )
    .unwrap();
    let e = load_case(dir.path().join("silo.toml").to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("key `units`") && e.contains("explicit scenes"),
        "{e}"
    );
}

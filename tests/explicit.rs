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

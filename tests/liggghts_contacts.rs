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

/// The stress field of one frame from the native solver's contacts and from LIGGGHTS's
/// contact dumps (`compute pair/gran/local`, `wall/gran/local`, parsed by
/// `backend::lammps_format`) through the one coarse-grainer: the settled `silo-quick` packing
/// at the opening, at rest (so the forces are the normal springs of the same law). Bins of the plate row that touch the orifice rim are left
/// out: LIGGGHTS's plate is a 96-gon, the native orifice a circle, and a rim contact's
/// overlap differs by up to r(1 − cos π/96) ≈ 1e-3 d between them.
#[test]
fn silo_stress_at_the_opening_agrees_between_native_contacts_and_liggghts_dumps() {
    use silo_verify::analysis::ParticleFrame;
    use silo_verify::analysis::particle_stress::bin_stress;
    use silo_verify::backend::native_dem::settled_packing;
    use silo_verify::case::{materials, silo_specs};
    use silo_verify::dem::silo::discharge_system;
    use silo_verify::output::progress::ProgressUi;
    use silo_verify::result::particles::SiloObservables;
    if !have_liggghts() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let case = load_case("silo-quick").unwrap();
    let opts = common::test_options(dir.path(), 2);
    let (spec, fill_spec, _, _) = silo_specs(&case);
    let mut ui = ProgressUi::new(true, "test");
    let (native, packing) = silo_verify::with_contact_models!(case.contact, |pair, wall| {
        let mat = materials(&case, pair, wall);
        let (mut packing, _) =
            settled_packing(&case, &opts, &spec, &fill_spec, &mat, &mut ui).unwrap();
        // at rest: no damping, and no tangential force in either code (the native solver
        // advances u_t by v_t dt in the force evaluation at construction, LIGGGHTS does not
        // in its setup, so with the settled bed's residual velocities the two differ by a
        // tangential kt v_t dt per contact at step 0)
        for v in packing.vel.iter_mut().chain(packing.omega.iter_mut()) {
            *v = silo_verify::dem::V3::zeros();
        }
        let sys = discharge_system(&spec, &packing, &mat).unwrap();
        let mut f = ParticleFrame::from(&sys);
        f.contacts = Some(sys.contacts());
        (f, packing)
    });
    let grid = SiloObservables::new(&case, &spec).midplane_grid();
    let s_native = bin_stress(grid, &native, native.contacts.as_ref().unwrap());

    let mut set = common::silo_deck_settings(1);
    set.max_time = 2.0 * case.dt;
    set.chunk_steps = 1;
    set.dump_every = 1;
    set.stress_every = 1;
    set.snapshot_every = 0;
    set.slab_y = (0.0, spec.width[1]);
    let work = dir.path().join("liggghts");
    let deck = liggghts::write_silo_deck(&case, &spec, &ParticleFrame::from(&packing), &work, &set)
        .unwrap();
    liggghts::run_deck(&deck, Duration::from_secs(120)).unwrap();
    use silo_verify::backend::lammps_format::{DumpReader, gran_local_contacts, particle_frame};
    let p = work.join("stress_particles.txt");
    let raw = DumpReader::open(&p).unwrap().next_frame().unwrap().unwrap();
    let pairs = DumpReader::open(&work.join("pairs.txt"))
        .unwrap()
        .next_frame()
        .unwrap()
        .unwrap();
    let walls = DumpReader::open(&work.join("walls.txt"))
        .unwrap()
        .next_frame()
        .unwrap()
        .unwrap();
    assert_eq!((raw.step, pairs.step, walls.step), (0, 0, 0));
    let lf = particle_frame(&raw, case.dt, &p).unwrap();
    let lc = gran_local_contacts(&lf, &pairs, &walls, &p).unwrap();
    let nc = native.contacts.as_ref().unwrap();
    eprintln!(
        "contacts: native {} ({} wall), LIGGGHTS {} ({} wall)",
        nc.len(),
        nc.iter().filter(|c| c.j.is_none()).count(),
        lc.len(),
        walls.rows.len()
    );
    let s_liggghts = bin_stress(grid, &lf, &lc);
    let o = spec.orifice();
    let half = 0.5 * case.file.silo.as_ref().unwrap().orifice_size;
    let (mut worst, mut compared, mut walls_seen) = (0.0f64, 0, 0);
    for b in 0..grid.nx * grid.nz {
        let (ix, iz) = (b % grid.nx, b / grid.nx);
        let x0 = grid.x0 + ix as f64 * grid.dx;
        let touches_rim = iz == 0 && x0 < o.cx + half + 1.0 && x0 + grid.dx > o.cx - half - 1.0;
        let (a, l) = (s_native.sigma[b], s_liggghts.sigma[b]);
        if touches_rim || !a[0].is_finite() {
            continue;
        }
        let norm = a.iter().map(|v| v * v).sum::<f64>().sqrt();
        let diff = a
            .iter()
            .zip(&l)
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>()
            .sqrt();
        worst = worst.max(diff / norm);
        compared += 1;
        if ix == 0 || ix == grid.nx - 1 || iz == 0 {
            walls_seen += 1;
        }
    }
    eprintln!("largest relative difference over {compared} bins: {worst:.2e}");
    assert!(
        compared > 20 && walls_seen > 8,
        "{compared} bins, {walls_seen} at walls"
    );
    assert!(worst < 1e-6, "largest relative bin difference {worst:e}");
}

/// Hertz-Mindlin (tangential damping on) at a small impact angle, where the contact sticks
/// and then slides: LIGGGHTS 3.8 caps the tangential spring only, so the native solver with
/// `contact.tangential_cap = "spring"` is the same law, and the default cap (spring and
/// damping together) is not. Both printed; the matched one must agree to 0.5 %.
#[test]
fn hertz_mindlin_tangential_cap_matches_liggghts_when_named_the_same() {
    if !have_liggghts() {
        return;
    }
    let case_with = |cap: &str| {
        format!(
            r#"scene = "particles"
[contact]
model = "hertz-mindlin"
youngs_modulus = 5.0e6
poisson_ratio = 0.3
restitution = 0.7
friction = 0.3
characteristic_velocity = 1.0
tangential_cap = "{cap}"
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
"#
        )
    };
    // tangential : normal speed 0.6 : 1, below the 7/2 μ (1 + e) = 1.79 of gross sliding
    let csv = format!("{HEADER}-1.0,0,0.51,0.6,0,-1,0,0,0,1,1.909859317102744\n");
    let d1 = tempfile::tempdir().unwrap();
    let (spring, l) = both(d1.path(), &case_with("spring"), &csv, 0);
    let d2 = tempfile::tempdir().unwrap();
    let (combined, _) = both(d2.path(), &case_with("spring-and-damping"), &csv, 0);
    let rel = |a: f64| (a - l[2]).abs() / l[2].abs();
    eprintln!(
        "rebound spin | LIGGGHTS {:.5} | native spring {:.5} ({:.2e}) | native spring-and-damping {:.5} ({:.2e})",
        l[2],
        spring[2],
        rel(spring[2]),
        combined[2],
        rel(combined[2])
    );
    assert!(
        rel(spring[2]) < 0.005,
        "matched cap: {spring:?} vs LIGGGHTS {l:?}"
    );
    assert!(
        rel(combined[2]) > 0.01,
        "the other cap is another law here: {combined:?}"
    );
    assert!(
        (spring[0] - l[0]).abs() < 0.005 * l[0].abs(),
        "tangential speed {spring:?} {l:?}"
    );
}

/// A LIGGGHTS result directory reruns by hand as written: the discharge deck (from a small
/// lattice of resting spheres over the plate of `silo-quick`) and its `Allrun` run for two
/// steps, logging to `log.liggghts.rerun`.
#[test]
fn live_allrun_reruns_the_written_liggghts_deck_for_a_few_steps() {
    use silo_verify::analysis::{ParticleFrame, V3};
    use silo_verify::case::silo_specs;
    if !have_liggghts() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let case = load_case("silo-quick").unwrap();
    let (spec, _, _, _) = silo_specs(&case);
    let mut frame = ParticleFrame::default();
    for k in 0..32u32 {
        let (i, j, l) = (k % 4, (k / 4) % 4, k / 16);
        frame.id.push(k + 1);
        frame.pos.push(V3::new(
            2.0 + 1.5 * i as f64,
            2.0 + 1.5 * j as f64,
            1.0 + 1.5 * l as f64,
        ));
        frame.vel.push(V3::zeros());
        frame.omega.push(V3::zeros());
        frame.radius.push(0.5);
        frame.mass.push(1.0);
    }
    let mut set = common::silo_deck_settings(1);
    set.max_time = 2.0 * case.dt;
    set.chunk_steps = 1;
    set.snapshot_every = 0;
    let work = dir.path().join("liggghts");
    let deck = liggghts::write_silo_deck(&case, &spec, &frame, &work, &set).unwrap();
    let allrun = liggghts::write_allrun(&work, &deck, 1).unwrap();
    let out = std::process::Command::new("sh")
        .arg(&allrun)
        .output()
        .unwrap();
    let log = std::fs::read_to_string(work.join("log.liggghts.rerun")).unwrap_or_default();
    assert!(
        out.status.success() && log.contains("Loop time"),
        "Allrun: {}{}\n{log}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let (_, steps, _) = liggghts::loop_time(&log).expect("a loop time line");
    assert!(steps >= 1, "{steps} steps:\n{log}");
}

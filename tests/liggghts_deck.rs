//! Snapshot tests of the LIGGGHTS decks the driver writes: a change in what we send to the
//! reference code shows up as a reviewable diff of tests/snapshots/*.deck.
//! To accept a deliberate change: UPDATE_SNAPSHOTS=1 cargo test --release --test liggghts_deck
use silo_verify::analysis::ParticleFrame;
use silo_verify::backend::liggghts;
use silo_verify::case::load_case;

mod common;

fn check_snapshot(name: &str, text: &str) {
    // the provenance line carries the version and case hash; keep the snapshot stable
    let body: String = text
        .lines()
        .filter(|l| !l.starts_with("# LIGGGHTS deck written by"))
        .map(|l| format!("{l}\n"))
        .collect();
    let path = std::path::Path::new("tests/snapshots").join(name);
    if std::env::var("UPDATE_SNAPSHOTS").is_ok() {
        std::fs::write(&path, &body).unwrap();
    }
    let want = std::fs::read_to_string(&path)
        .unwrap_or_else(|_| panic!("missing {}; run with UPDATE_SNAPSHOTS=1", path.display()));
    assert_eq!(body, want, "deck differs from {}", path.display());
}

#[test]
fn explicit_particles_deck_snapshot() {
    let case = load_case("tests/data/periodic-collision.toml").unwrap();
    let p = silo_verify::backend::explicit::read_particles_csv(std::path::Path::new(
        "tests/data/two-spheres.csv",
    ))
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let deck =
        liggghts::write_particles_deck(&case, &ParticleFrame::from(&p), dir.path(), 0.1).unwrap();
    check_snapshot(
        "periodic-collision.deck",
        &std::fs::read_to_string(deck.input).unwrap(),
    );
}

#[test]
fn silo_deck_snapshot() {
    let case = load_case("silo-quick").unwrap();
    let (spec, _, _, _) = silo_verify::case::silo_specs(&case);
    let frame = common::two_particles([0.5, 3.0]);
    let set = common::silo_deck_settings(2);
    let dir = tempfile::tempdir().unwrap();
    let deck = liggghts::write_silo_deck(&case, &spec, &frame, dir.path(), &set).unwrap();
    check_snapshot(
        "silo-quick.deck",
        &std::fs::read_to_string(deck.input).unwrap(),
    );
    let stl = std::fs::read_to_string(dir.path().join("plate.stl")).unwrap();
    assert!(stl.starts_with("solid plate") && stl.matches("facet normal").count() > 96);
}

#[test]
fn fill_deck_snapshot() {
    let case = load_case("silo-quick").unwrap();
    let (spec, fill, _, _) = silo_verify::case::silo_specs(&case);
    let frame = common::two_particles([3.5, 6.0]);
    let set = common::silo_deck_settings(1);
    let fset = liggghts::FillDeckSettings {
        fill_friction: (fill.friction, fill.wall_friction),
        min_time: fill.min_time,
        max_time: fill.max_time,
        ke_tol: fill.ke_tol,
        check_steps: 500,
        relax_time: fill.relax_time,
    };
    let dir = tempfile::tempdir().unwrap();
    let deck = liggghts::write_fill_deck(&case, &spec, &frame, dir.path(), &fset, &set).unwrap();
    let text = std::fs::read_to_string(deck.input).unwrap();
    // the plugged plate settles the bed, then is swapped for the open one
    let plugged = text.find("fix plugged all mesh/surface").unwrap();
    let unfix = text.find("unfix plugged").unwrap();
    let open = text.find("fix plate all mesh/surface").unwrap();
    assert!(plugged < unfix && unfix < open);
    check_snapshot("silo-quick-fill.deck", &text);
    let stl = std::fs::read_to_string(dir.path().join("plugged.stl")).unwrap();
    assert!(stl.starts_with("solid plugged"));
}

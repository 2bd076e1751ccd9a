//! The OpenFOAM driver: the mapping's refusals, a snapshot of the case it writes, and live
//! runs of OpenFOAM v1912 (the reduced silo against its stored reference, and a run that
//! diverges). Without OpenFOAM on PATH the live tests are skipped locally and fail under CI
//! (CI=true). To accept a deliberate change of the written case:
//! UPDATE_SNAPSHOTS=1 cargo test --release --test openfoam
mod common;
use silo_verify::backend::openfoam;
use silo_verify::case::tfm::TfmCase;
use silo_verify::case::{AnyCase, load_any_case};
use std::time::Duration;

fn have_openfoam() -> bool {
    match openfoam::check_installation(1) {
        Ok(()) => true,
        Err(e) if std::env::var("CI").is_ok_and(|v| v == "true") => {
            panic!("CI needs OpenFOAM: {e}")
        }
        Err(e) => {
            eprintln!("skipped: {e}");
            false
        }
    }
}

fn tfm(name: &str) -> TfmCase {
    match load_any_case(name).unwrap() {
        AnyCase::Tfm(t) => *t,
        AnyCase::Dem(_) => panic!("{name} is not a two-fluid case"),
    }
}

/// A case file `base = "tfm-silo-quick"` plus `extra`, loaded.
fn variant(dir: &std::path::Path, name: &str, extra: &str) -> TfmCase {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, format!("base = \"tfm-silo-quick\"\n{extra}")).unwrap();
    tfm(p.to_str().unwrap())
}

#[test]
fn unmappable_parameters_are_refused_with_the_key() {
    let dir = std::env::temp_dir().join(format!("sv-of-map-{}", std::process::id()));
    let c = variant(&dir, "pref", "[schaeffer]\nprefactor_pa = 1e25\n");
    let e = openfoam::settings_for(&c, None).unwrap_err().to_string();
    assert!(
        e.contains("schaeffer.prefactor_pa") && e.contains("1e24"),
        "{e}"
    );
    let c = variant(
        &dir,
        "kin",
        "[model]\nfriction = \"kinetic-only\"\ngranular_energy = \"pde\"\n",
    );
    let e = openfoam::settings_for(&c, None).unwrap_err().to_string();
    assert!(
        e.contains("model.friction") && e.contains("kinetic-only"),
        "{e}"
    );
    let c = variant(&dir, "amin", "[openfoam]\nalpha_min_friction = 0.66\n");
    let e = openfoam::settings_for(&c, None).unwrap_err().to_string();
    assert!(e.contains("openfoam.alpha_min_friction"), "{e}");
    for bad in ["0.6", "0.8"] {
        let c = variant(&dir, "amax", &format!("[openfoam]\nalpha_max = {bad}\n"));
        let e = openfoam::settings_for(&c, None).unwrap_err().to_string();
        assert!(e.contains("openfoam.alpha_max"), "{bad}: {e}");
    }
    let c = variant(&dir, "dtmax", "[openfoam]\ndt_max = -1e-4\n");
    let e = openfoam::settings_for(&c, None).unwrap_err().to_string();
    assert!(e.contains("openfoam.dt_max"), "{e}");
    // the native mirrors: a Schaeffer onset at nu_max cannot be OpenFOAM's
    // alphaMinFriction, and the Gidaspow mirror needs OpenFOAM's Gidaspow models
    let c = variant(&dir, "onset", "[schaeffer]\nonset = 0.65\n");
    let e = openfoam::settings_for(&c, None).unwrap_err().to_string();
    assert!(e.contains("schaeffer.onset"), "{e}");
    let c = variant(&dir, "onset-ok", "[schaeffer]\nonset = 0.62\n");
    assert_eq!(
        openfoam::settings_for(&c, None).unwrap().alpha_min_friction,
        0.62
    );
    let c = variant(
        &dir,
        "transport",
        "[model]\nfriction = \"schaeffer\"\ngranular_energy = \"pde\"\nkinetic_transport = \"openfoam-gidaspow\"\n[openfoam]\nkinetic_model = \"Syamlal\"\n",
    );
    let e = openfoam::settings_for(&c, None).unwrap_err().to_string();
    assert!(e.contains("openfoam.kinetic_model"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unknown_gas_is_a_case_error() {
    let dir = std::env::temp_dir().join(format!("sv-of-gas-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("g.toml");
    std::fs::write(
        &p,
        "base = \"tfm-silo-quick\"\n[openfoam]\ngas = \"helium\"\n",
    )
    .unwrap();
    let e = load_any_case(p.to_str().unwrap())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("helium") && e.contains("g.toml"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn nearest_models_are_labelled_as_what_openfoam_runs() {
    let ss = openfoam::settings_for(&tfm("tfm-silo-ss"), None).unwrap();
    assert_eq!(ss.friction_model, "JohnsonJackson");
    assert!(ss.label.starts_with("JohnsonJackson"), "{}", ss.label);
    assert!(!ss.label.starts_with("Srivastava"));
    assert_eq!(ss.alpha_min_friction, 0.5);
    let css = openfoam::settings_for(&tfm("tfm-silo-css"), None).unwrap();
    assert_eq!(css.friction_model, "JohnsonJacksonSchaeffer");
    assert!(!css.label.starts_with("CSS"), "{}", css.label);
    let inert = openfoam::settings_for(
        &tfm("tfm-silo-schaeffer"),
        Some(silo_verify::case::tfm::Gas::NearlyInert),
    )
    .unwrap();
    assert!(inert.label.contains("nearly-inert"));
}

/// Every file the driver writes for tfm-silo-quick, concatenated, against
/// tests/snapshots/tfm-silo-quick.openfoam.
#[test]
fn written_case_snapshot() {
    let case = tfm("tfm-silo-quick");
    let set = openfoam::settings_for(&case, None).unwrap();
    let dir = std::env::temp_dir().join(format!("sv-of-snap-{}", std::process::id()));
    openfoam::write_case(&case, &set, &dir, 1).unwrap();
    let mut files = Vec::new();
    for sub in ["system", "constant", "0.orig"] {
        let mut names: Vec<_> = std::fs::read_dir(dir.join(sub))
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        for n in names {
            files.push(format!("{sub}/{n}"));
        }
    }
    let mut text = String::new();
    for f in &files {
        text.push_str(&format!("==> {f} <==\n"));
        for l in std::fs::read_to_string(dir.join(f)).unwrap().lines() {
            if !l.starts_with("// written by silo-verify") {
                text.push_str(l);
                text.push('\n');
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
    let path = std::path::Path::new("tests/snapshots/tfm-silo-quick.openfoam");
    if std::env::var("UPDATE_SNAPSHOTS").is_ok() {
        std::fs::write(path, &text).unwrap();
    }
    let want = std::fs::read_to_string(path)
        .unwrap_or_else(|_| panic!("missing {}; run with UPDATE_SNAPSHOTS=1", path.display()));
    assert_eq!(text, want, "written case differs from {}", path.display());
}

/// The live driver on the reduced silo (about 15 s): the same rate and profile as the stored
/// reference (the run is deterministic), solids mass conserved, every result file there.
#[test]
fn live_reduced_silo_matches_its_stored_reference() {
    if !have_openfoam() {
        return;
    }
    let case = tfm("tfm-silo-quick");
    let dir = std::env::temp_dir().join(format!("sv-of-live-{}", std::process::id()));
    let opts = common::test_options(&dir, 1);
    let res = openfoam::run_openfoam_case(
        &case,
        &opts,
        silo_verify::backend::Backend::OpenFoam,
        1,
        Duration::from_secs(900),
    )
    .unwrap();
    let live = silo_verify::report::load_result(&res).unwrap();
    let stored =
        silo_verify::report::load_result(std::path::Path::new("reference/tfm-silo-quick/openfoam"))
            .unwrap();
    let c = silo_verify::report::compare(&live, &stored);
    assert!(
        silo_verify::analysis::compare::rate_within(
            c.rate_a.value,
            c.rate_a.stderr,
            c.rate_b.value,
            c.rate_b.stderr,
            3.0,
            0.05
        ),
        "live {:?} vs stored {:?}",
        c.rate_a,
        c.rate_b
    );
    assert!(c.profile_relative_l2.unwrap() < 0.05, "{c:?}");
    let mb = &live.summary.detail("mass_balance").unwrap()["relative_difference"];
    assert!(
        mb.as_f64().unwrap().abs() < 0.01,
        "orifice flux vs silo mass: {mb}"
    );
    assert!(
        live.summary.detail("openfoam").unwrap()["version"]
            .as_str()
            .unwrap()
            .contains("1912")
    );
    for f in [
        "fields.h5",
        "midplane.vti",
        "midplane_stress.csv",
        "discharge_rate.svg",
    ] {
        assert!(res.join(f).is_file(), "{f}");
    }
    // re-analysing the kept case directory gives the same result
    let again =
        openfoam::reanalyse_openfoam_case(&case, &opts, silo_verify::backend::Backend::OpenFoam)
            .unwrap();
    let again = silo_verify::report::load_result(&again).unwrap();
    assert_eq!(
        again.summary.discharge_rate.value,
        live.summary.discharge_rate.value
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Schaeffer with alphaMinFriction 0.5 from a bed at 0.6 blows up in OpenFOAM's first step
/// (the finding): the error names the time and the log line; nothing looks complete.
#[test]
fn live_divergence_is_reported_and_leaves_no_result() {
    if !have_openfoam() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("sv-of-div-{}", std::process::id()));
    let case = variant(&dir, "diverge", "[openfoam]\nalpha_min_friction = 0.5\n");
    let opts = common::test_options(&dir.join("out"), 1);
    let e = openfoam::run_openfoam_case(
        &case,
        &opts,
        silo_verify::backend::Backend::OpenFoam,
        1,
        Duration::from_secs(300),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("diverged at t =") && e.contains("log:"), "{e}");
    assert!(!dir.join("out/diverge/openfoam/summary.json").exists());
    assert!(!dir.join("out/diverge/openfoam").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The written case reruns by hand as written: its `Allrun` (mesh, baffles, fields copied
/// after createBaffles, setFields, solver) runs the reduced silo for a few steps.
#[test]
fn live_allrun_reruns_the_written_case_for_a_few_steps() {
    if !have_openfoam() {
        return;
    }
    let case = tfm("tfm-silo-quick");
    let set = openfoam::settings_for(&case, None).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let work = dir.path().join("case");
    openfoam::write_case(&case, &set, &work, 1).unwrap();
    // a few steps: endTime at three initial time steps
    let cd = std::fs::read_to_string(work.join("system/controlDict")).unwrap();
    let dt: f64 = cd
        .lines()
        .find_map(|l| l.strip_prefix("deltaT "))
        .and_then(|v| v.trim_end_matches(';').trim().parse().ok())
        .unwrap();
    let cd: String = cd
        .lines()
        .map(|l| {
            if l.starts_with("endTime ") {
                format!("endTime {};", 3.0 * dt)
            } else if l.starts_with("writeInterval ") {
                format!("writeInterval {};", 3.0 * dt)
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(work.join("system/controlDict"), cd).unwrap();
    let out = std::process::Command::new("sh")
        .arg(work.join("Allrun"))
        .output()
        .unwrap();
    let log = std::fs::read_to_string(work.join("log.twoPhaseEulerFoam")).unwrap_or_default();
    assert!(
        out.status.success() && log.contains("End"),
        "Allrun: {}{}\n{log}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(work.join("0/alpha.particles").is_file());
    let steps = log.matches("\nTime = ").count();
    assert!(steps >= 2, "{steps} solver steps:\n{log}");
    eprintln!("Allrun: {steps} solver steps");
}

/// The cooling box in OpenFOAM (about 20 s): Θ(t) follows OpenFOAM's own cooling law, Haff's
/// with the gas drag term 3 K Θ of its granular-energy equation, within 2 %; judged against
/// Haff's law without the drag (the native answer) the same history fails (about −12 % at
/// 4 τ with air), so the drag term is what the analytic answer must carry.
#[test]
fn live_cooling_box_follows_openfoams_cooling_law() {
    if !have_openfoam() {
        return;
    }
    let case = tfm("tfm-ladder-cooling");
    let dir = tempfile::tempdir().unwrap();
    let opts = common::test_options(dir.path(), 1);
    let res = silo_verify::backend::openfoam_box::run_openfoam_box(
        &case,
        &opts,
        silo_verify::backend::Backend::OpenFoam,
        Duration::from_secs(600),
    )
    .unwrap();
    let s = silo_verify::result::ladder::LadderSummary::read(&res).unwrap();
    assert!(s.pass, "{:?}", s.quantities);
    assert!(res.join("history.csv").is_file());
    assert!(
        dir.path()
            .join("tfm-ladder-cooling/openfoam.work/Allrun")
            .is_file()
    );
    let history = silo_verify::result::ladder::read_history(&res.join("history.csv")).unwrap();
    let no_drag =
        silo_verify::result::ladder::rung_quantities(&case, &case.physics.material, &history);
    assert!(!no_drag[0].pass && no_drag[0].error < -0.05, "{no_drag:?}");
}

/// OpenFOAM runs the column box only with a packing limit above the bed's start
/// (`openfoam.alpha_max`, as the shipped column sets it); without, it is refused with the key.
#[test]
fn openfoam_runs_the_column_box_only_above_its_alpha_max() {
    let column = load_any_case("tfm-ladder-column").unwrap();
    assert!(
        silo_verify::backend::Backend::OpenFoam
            .unsupported(&column)
            .is_none()
    );
    let dir = std::env::temp_dir().join(format!("sv-of-column-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("column-at-nu-max.toml");
    std::fs::write(
        &p,
        "base = \"tfm-ladder-column\"\n[openfoam]\nalpha_max = 0.65\n",
    )
    .unwrap();
    let e = silo_verify::backend::Backend::OpenFoam
        .unsupported(&load_any_case(p.to_str().unwrap()).unwrap())
        .unwrap();
    assert!(
        e.contains("initial.solid_fraction") && e.contains("openfoam.alpha_max"),
        "{e}"
    );
    for ok in ["tfm-ladder-cooling", "tfm-ladder-couette"] {
        assert!(
            silo_verify::backend::Backend::OpenFoam
                .unsupported(&load_any_case(ok).unwrap())
                .is_none(),
            "{ok}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The column's deck: OpenFOAM's alphaMax from `openfoam.alpha_max` in both places it is
/// read (the phase's MULES bound and kineticTheory's g0), Schaeffer from alphaMinFriction.
#[test]
fn column_deck_writes_the_packing_limit_apart_from_the_friction_onset() {
    let case = tfm("tfm-ladder-column");
    let set = openfoam::settings_for(&case, None).unwrap();
    assert_eq!((set.alpha_max, set.alpha_min_friction), (0.70, 0.65));
    assert_eq!(set.friction_model, "Schaeffer");
    let dir = std::env::temp_dir().join(format!("sv-of-column-deck-{}", std::process::id()));
    silo_verify::backend::openfoam_box::write_box_case(&case, &set, &dir).unwrap();
    let phase = std::fs::read_to_string(dir.join("constant/phaseProperties")).unwrap();
    let kt = std::fs::read_to_string(dir.join("constant/turbulenceProperties.particles")).unwrap();
    assert!(phase.contains("alphaMax 0.7;"), "{phase}");
    assert!(
        kt.contains("alphaMax 0.7;") && kt.contains("alphaMinFriction 0.65;"),
        "{kt}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

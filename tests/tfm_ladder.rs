//! The continuum ladder and the MFIX driver: the native solver on the analytic rungs (Haff's
//! law, a column at rest), a rung that fails against a deliberately wrong closure, the
//! `mfix.dat` the driver writes (MFIX's own rules: lines within column 160, monitor bounds
//! on the first cell's top face), its refusals, the error when no `mfixsolver` is built, and
//! the ladder table from the stored MFIX results. No MFIX run here (MFIX is the user's
//! build, never CI's).
use silo_verify::backend::mfix;
use silo_verify::case::tfm::TfmCase;
use silo_verify::case::{AnyCase, load_any_case};
use silo_verify::options::RunOptions;
use silo_verify::result::ladder::LadderSummary;
use silo_verify::tfm::closures::RadialDistribution;

const BIN: &str = env!("CARGO_BIN_EXE_silo-verify");

/// The CLI with `args`, quiet, writing under `out`.
fn silo_verify(args: &[&str], out: &std::path::Path) -> std::process::Command {
    let mut c = std::process::Command::new(BIN);
    c.args(args).arg("--quiet").arg("--out").arg(out);
    c
}

fn tfm(name: &str) -> TfmCase {
    match load_any_case(name).unwrap() {
        AnyCase::Tfm(t) => *t,
        AnyCase::Dem(_) => panic!("{name} is not a two-fluid case"),
    }
}

fn opts(out: &std::path::Path) -> RunOptions {
    RunOptions {
        out: out.to_path_buf(),
        threads: 1,
        quiet: true,
        packing_cache: out.join(".packings"),
        command: "cargo test --test tfm_ladder".into(),
    }
}

fn run_native(case: &str, out: &std::path::Path) -> LadderSummary {
    let c = tfm(case);
    let dir = silo_verify::backend::native_tfm::run_tfm_case(&c, &opts(out)).unwrap();
    LadderSummary::read(&dir).unwrap()
}

#[test]
fn native_rungs_meet_their_analytic_answers_within_two_percent() {
    let out = tempfile::tempdir().unwrap();
    for case in [
        "tfm-ladder-cooling",
        "tfm-ladder-column",
        "tfm-ladder-couette",
        "tfm-ladder-couette-ss",
    ] {
        let s = run_native(case, out.path());
        for q in &s.quantities {
            eprintln!(
                "{case}: {} = {:.6} (analytic {}, error {:+.2e})",
                q.name, q.value, q.analytic, q.error
            );
        }
        assert!(s.pass, "{case}: {:?}", s.quantities);
        assert!(
            out.path()
                .join(case)
                .join("native-tfm/history.csv")
                .is_file()
        );
    }
}

/// The column rung tells the two discrete forms of the solids-pressure force apart: with
/// OpenFOAM's (the face's mean ∂P/∂ν times the jump in ν, `tfm-ladder-column-foam-faces`)
/// the native column's bottom P(ν) carries only about 0.80 of the weight (OpenFOAM's own
/// column 0.758; the jump in P, the native default, 1.000), the controlled run behind the
/// README's ladder footnote 1.
#[test]
fn column_rung_fails_with_openfoams_face_form_of_the_pressure_force() {
    let out = tempfile::tempdir().unwrap();
    let s = run_native("tfm-ladder-column-foam-faces", out.path());
    let bottom = s
        .quantities
        .iter()
        .find(|q| q.name.starts_with("bottom pressure"))
        .unwrap();
    eprintln!("face form: bottom pressure / weight = {:.4}", bottom.value);
    assert!(
        !bottom.pass && (0.75..0.85).contains(&bottom.value),
        "{:?}",
        s.quantities
    );
}

/// The cooling rung tells the two radial distributions apart: the native history (Lun &
/// Savage's g0, 4.40 at ν = 0.3) judged against Haff's law with Carnahan & Starling's g0
/// (2.48) misses by far more than the 2 % tolerance.
#[test]
fn cooling_rung_fails_against_a_wrong_radial_distribution() {
    let out = tempfile::tempdir().unwrap();
    let c = tfm("tfm-ladder-cooling");
    let s = run_native("tfm-ladder-cooling", out.path());
    assert!(s.pass);
    let path = out.path().join("tfm-ladder-cooling/native-tfm/history.csv");
    let history = silo_verify::result::ladder::read_history(&path).unwrap();
    let mut wrong = c.physics.material;
    wrong.rdf = RadialDistribution::CarnahanStarling;
    let q = silo_verify::result::ladder::rung_quantities(&c, &wrong, &history);
    assert!(!q[0].pass, "{q:?}");
    // the native gas cools faster than Haff with the smaller g0 says: about −58 %
    assert!(
        q[0].error < -0.3,
        "Θ/Θ_Haff error with the wrong g0: {}",
        q[0].error
    );
}

#[test]
fn mfix_dat_keeps_mfix_rules() {
    let c = tfm("tfm-silo-quick");
    let set = mfix::settings_for(&c).unwrap();
    let dat = mfix::mfix_dat(&c, &set).unwrap();
    for (i, l) in dat.lines().enumerate() {
        assert!(l.len() <= 160, "line {} is {} columns: {l}", i + 1, l.len());
    }
    for k in [
        "RO_g0 = 0.0",
        "KT_TYPE = 'LUN_1984'",
        "FRICTION_MODEL = 'SCHAEFFER'",
        "RDF_TYPE = 'CARNAHAN_STARLING'",
        "UR_FAC(8) = 5e-1",
        "EP_star = 3.5e-1",
        "GRAVITY_Z = -9.81e0",
        "BC_TYPE(10) = 'PO'",
        // the silo-mass monitor starts on the first silo cell's top face (1 mm, 1 mm, 2 mm)
        "MONITOR_X_w(1) = 1e-3",
        "MONITOR_Z_b(1) = 2e-3",
    ] {
        assert!(dat.contains(k), "missing `{k}` in\n{dat}");
    }
    // the plate: four wall blocks around the orifice, one layer thick
    assert_eq!(dat.matches("BC_Z_b(").count(), 10);
    assert!(dat.contains("BC_Z_b(5) = -1e-3"), "{dat}");
    // the zero-thickness plate instead: four internal surfaces
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.toml");
    std::fs::write(
        &p,
        "base = \"tfm-silo-quick\"\n[mfix]\nplate = \"surface\"\n",
    )
    .unwrap();
    let s = tfm(p.to_str().unwrap());
    let dat = mfix::mfix_dat(&s, &mfix::settings_for(&s).unwrap()).unwrap();
    assert_eq!(dat.matches("IS_TYPE(").count(), 4);
    assert!(
        !dat.contains("BC_TYPE(5) = 'PSW'\n  BC_Uw_s(5,1)") || dat.matches("'PSW'").count() == 4
    );
}

/// A case path with a newline cannot add a keyword line to `mfix.dat`.
#[test]
fn a_hostile_case_path_stays_inside_a_comment() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x\n  RUN_TYPE = 'RESTART_1'\n.toml");
    std::fs::write(&p, "base = \"tfm-silo-quick\"\nname = \"hostile\"\n").unwrap();
    let c = tfm(p.to_str().unwrap());
    let dat = mfix::mfix_dat(&c, &mfix::settings_for(&c).unwrap()).unwrap();
    assert!(
        !dat.lines()
            .any(|l| l.trim_start().starts_with("RUN_TYPE = 'RESTART_1'")),
        "{dat}"
    );
    let keyword_lines = dat
        .lines()
        .filter(|l| l.trim_start().starts_with("RUN_TYPE"))
        .count();
    assert_eq!(keyword_lines, 1, "{dat}");
}

#[test]
fn mfix_refuses_what_mfix_cannot_run() {
    let e = mfix::settings_for(&tfm("tfm-silo-css"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("model.friction") && e.contains("no CSS model (MFIX 21.3)"),
        "{e}"
    );
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("pre.toml");
    std::fs::write(
        &p,
        "base = \"tfm-silo-quick\"\n[schaeffer]\nprefactor_pa = 1e20\n",
    )
    .unwrap();
    let e = mfix::settings_for(&tfm(p.to_str().unwrap()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("schaeffer.prefactor_pa"), "{e}");
    // the OpenFOAM mirrors are not MFIX options
    for (case, key) in [
        ("tfm-silo-quick-foam-transport", "model.kinetic_transport"),
        ("tfm-silo-quick-foam-onset", "schaeffer.onset"),
        ("tfm-silo-quick-foam-force", "model.pressure_force"),
    ] {
        let e = mfix::settings_for(&tfm(case)).unwrap_err().to_string();
        assert!(e.contains(key), "{case}: {e}");
    }
    // the native mirror of MFIX's surface plate runs in MFIX only with that plate
    let p = dir.path().join("plate.toml");
    std::fs::write(
        &p,
        "base = \"tfm-silo-quick\"\n[walls]\nplate = \"frictionless\"\n",
    )
    .unwrap();
    let e = mfix::settings_for(&tfm(p.to_str().unwrap()))
        .unwrap_err()
        .to_string();
    assert!(e.contains("walls.plate") && e.contains("mfix.plate"), "{e}");
    assert!(mfix::settings_for(&tfm("tfm-silo-quick-plate-surface")).is_ok());
    let p = dir.path().join("fill.toml");
    std::fs::write(
        &p,
        "base = \"tfm-silo-quick\"\n[initial]\nfill_height = 15.0\n",
    )
    .unwrap();
    let c = tfm(p.to_str().unwrap());
    let e = mfix::mfix_dat(&c, &mfix::settings_for(&c).unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("initial.fill_height") && e.contains("whole"),
        "{e}"
    );
}

#[test]
fn a_missing_mfixsolver_names_the_build_steps_and_writes_nothing() {
    let out = tempfile::tempdir().unwrap();
    let o = silo_verify(
        &["run", "tfm-ladder-column", "--backend", "mfix"],
        out.path(),
    )
    .env(
        "SILO_VERIFY_MFIXSOLVER",
        out.path().join("no-such-mfixsolver"),
    )
    .output()
    .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("cmake") && err.contains("SILO_VERIFY_MFIXSOLVER"),
        "{err}"
    );
    assert!(
        !out.path()
            .join("tfm-ladder-column/mfix/summary.json")
            .exists()
    );
}

/// The Couette rung tells closures apart too: the native run (Lun & Savage's g0, 6.69 at
/// ν = 0.40) judged against local equilibrium with Carnahan & Starling's g0 (3.70) misses
/// Θ by −8.5 %, the shear stress by +58 % and the pressure by +54 % (tolerance 2 %); its
/// kinematics do not depend on the closure: the core's shear rate is the walls' 2U/W.
#[test]
fn couette_rung_fails_against_a_wrong_radial_distribution() {
    let out = tempfile::tempdir().unwrap();
    let c = tfm("tfm-ladder-couette");
    let s = run_native("tfm-ladder-couette", out.path());
    assert!(s.pass, "{:?}", s.quantities);
    let path = out.path().join("tfm-ladder-couette/native-tfm/history.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.lines().next().unwrap().ends_with("core_pressure_pa"));
    let history = silo_verify::result::ladder::read_history(&path).unwrap();
    assert!(history.iter().all(|s| s.couette.is_some()));
    let right = silo_verify::result::ladder::rung_quantities(&c, &c.physics.material, &history);
    assert!(right.iter().all(|q| q.pass), "{right:?}");
    let mut wrong = c.physics.material;
    wrong.rdf = RadialDistribution::CarnahanStarling;
    let q = silo_verify::result::ladder::rung_quantities(&c, &wrong, &history);
    // shear rate and ν do not depend on the closure; Θ, P and τ_xy (the last) do
    assert!(q[0].pass && q[1].pass, "{q:?}");
    assert!(q[6].name.contains("shear stress"), "{q:?}");
    for w in [&q[2], &q[3], &q[6]] {
        eprintln!("wrong g0: {} error {:+.3}", w.name, w.error);
        assert!(!w.pass, "{}: {}", w.name, w.error);
    }
}

/// A `[couette]` table goes only with the plane-couette rung of a gravity-free, full box
/// periodic over at least three cells; MFIX's deck has the rung's keywords and refuses a
/// linear start.
#[test]
fn couette_cases_refuse_what_the_rung_cannot_be() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string("cases/tfm-ladder-couette.toml").unwrap();
    for (edit, key) in [
        (("gravity = 0.0 ", "gravity = 9.81 "), "material.gravity"),
        (
            ("fill_height = 1.0", "fill_height = 0.5"),
            "initial.fill_height",
        ),
        (
            ("width = [4.0, 16.0]", "width = [2.0, 16.0]"),
            "geometry.width",
        ),
        (
            ("wall_speed = 0.08", "wall_speed = -0.08"),
            "couette.wall_speed",
        ),
        (
            ("rung = \"plane-couette\"", "rung = \"column-at-rest\""),
            "couette",
        ),
        (
            (
                "[couette]\nwall_speed = 0.08",
                "[unused]\nwall_speed = 0.08",
            ),
            "unused",
        ),
    ] {
        let text = base.replace(edit.0, edit.1);
        assert_ne!(text, base, "{edit:?} did not apply");
        let p = dir.path().join("bad.toml");
        std::fs::write(&p, text).unwrap();
        let e = format!("{:#}", load_any_case(p.to_str().unwrap()).unwrap_err());
        assert!(e.contains(key), "{edit:?}: {e}");
    }
    // MFIX writes the Couette box (cyclic x, sliding no-slip walls, adiabatic Θ) from rest
    // only: its initial-condition regions are uniform
    let c = tfm("tfm-ladder-couette");
    let dat = mfix::mfix_dat(&c, &mfix::settings_for(&c).unwrap()).unwrap();
    for key in [
        "CYCLIC_X = .TRUE.",
        "BC_TYPE(1) = 'PSW'",
        "BC_Uw_s(1,1) = -8e-2",
        "BC_Uw_s(2,1) = 8e-2",
        "BC_JJ_PS(1) = 0",
        "BC_HW_Theta_M(1,1) = 0.0",
        "MONITOR_NAME(5) = 'CORE_LO'",
    ] {
        assert!(dat.contains(key), "{key} not in\n{dat}");
    }
    let p = dir.path().join("linear.toml");
    std::fs::write(&p, base.replace("start = \"rest\"", "start = \"linear\"")).unwrap();
    let c = tfm(p.to_str().unwrap());
    let e = mfix::mfix_dat(&c, &mfix::settings_for(&c).unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("couette.start"), "{e}");
}

/// The ladder table reads the stored MFIX results: every box rung has MFIX's numbers, and
/// MFIX's failures (its default Θ under-relaxation, the free-surface half cell) show as such.
#[test]
fn ladder_table_reads_the_stored_mfix_results() {
    let out = tempfile::tempdir().unwrap();
    let cases: Vec<TfmCase> = [
        "tfm-ladder-cooling",
        "tfm-ladder-cooling-mfix-default",
        "tfm-ladder-column",
        "tfm-silo-quick",
        "tfm-silo-quick-cs",
        "tfm-silo-quick-plate-surface-harmonic-conservative-po-theta",
    ]
    .iter()
    .map(|c| tfm(c))
    .collect();
    let refs: Vec<&TfmCase> = cases.iter().collect();
    let md = silo_verify::ladder::write_ladder_table(out.path(), &refs).unwrap();
    let rows = silo_verify::ladder::ladder_rows(out.path(), &refs);
    assert!(rows.iter().all(|r| r.values[2].is_some()), "{md}");
    let default = rows
        .iter()
        .find(|r| r.case == "tfm-ladder-cooling-mfix-default")
        .unwrap();
    assert!(default.verdict.contains("mfix FAIL"), "{md}");
    let cooling = rows
        .iter()
        .find(|r| r.case == "tfm-ladder-cooling")
        .unwrap();
    assert!(cooling.verdict.contains("mfix pass"), "{md}");
    // OpenFOAM's stored column (`openfoam.alpha_max` set apart): its P(α) at the bottom
    // carries 0.758 of the weight (README, the ladder's footnote 1)
    let column = rows
        .iter()
        .find(|r| r.case == "tfm-ladder-column" && r.quantity.starts_with("bottom pressure"))
        .unwrap();
    let foam = column.values[1].expect("stored OpenFOAM column");
    assert!((foam - 0.758).abs() < 1e-3, "{md}");
    assert!(column.verdict.contains("openfoam FAIL"), "{md}");
    // the like-for-like case is a variant of the reduced silo's rung, compared with the
    // MFIX run its gate names (the surface-plate run, 3.246 g/s), not the wall-cell one
    let rung = |case: &str| rows.iter().find(|r| r.case == case).unwrap();
    let quick = rung("tfm-silo-quick");
    let like = rung("tfm-silo-quick-plate-surface-harmonic-conservative-po-theta");
    assert_eq!(like.rung, quick.rung, "{md}");
    assert_eq!(rung("tfm-silo-quick-cs").rung, quick.rung, "{md}");
    let m = like.values[2].expect("the MFIX run of its grid");
    assert!((m - 3.2459).abs() < 1e-3, "{m} g/s: {md}");
    assert!((quick.values[2].unwrap() - m).abs() > 1.0, "{md}");
    // each silo also has its outlet profile against MFIX's: the stored OpenFOAM run of the
    // reduced silo against the MFIX one, MFIX against itself 0
    let profile = rows
        .iter()
        .find(|r| r.case == "tfm-silo-quick" && r.quantity.starts_with("outlet profile"))
        .unwrap();
    assert_eq!(profile.rung, quick.rung, "{md}");
    assert_eq!(profile.values[2], Some(0.0), "{md}");
    let foam = profile.values[1].expect("the stored OpenFOAM profile");
    assert!(foam.is_finite() && foam > 0.1, "{md}");
    assert!(out.path().join("ladder.json").is_file());
}

/// `bench` on a two-fluid case times whole runs and prints wall seconds per simulated
/// second with the ratio to the native solver; a box rung is refused with the reason.
#[test]
fn bench_times_a_continuum_case() {
    let out = tempfile::tempdir().unwrap();
    let o = silo_verify(
        &["bench", "tfm-silo-quick", "--backends", "native-tfm"],
        out.path(),
    )
    .output()
    .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        text.contains("wall s / simulated s") && text.contains("native-tfm"),
        "{text}"
    );
    let json = text.lines().last().unwrap();
    let rows: serde_json::Value = serde_json::from_str(json).unwrap();
    assert!(
        rows[0]["wall_per_simulated"].as_f64().unwrap() > 0.0,
        "{json}"
    );
    let o = silo_verify(
        &["bench", "tfm-ladder-column", "--backends", "native-tfm"],
        out.path(),
    )
    .output()
    .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("not benchmarked"));
}

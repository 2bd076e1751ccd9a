//! Bad input gives an error naming the file and the key, never a panic.
use silo_verify::case::load_case;
use std::io::Write;

fn case_with(body: &str) -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::File::create(&path)
        .unwrap()
        .write_all(body.as_bytes())
        .unwrap();
    let p = path.display().to_string();
    (dir, p)
}

fn err_of(body: &str) -> (String, String) {
    let (_d, p) = case_with(body);
    let e = load_case(&p).expect_err("must be rejected").to_string();
    (e, p)
}

const BASE: &str = "base = \"silo-quick\"\n";

#[test]
fn malformed_toml_names_the_file_and_line() {
    let (e, p) = err_of("scene = \"silo\"\n[contact\nkn = 1\n");
    assert!(e.contains(&p) && e.contains("line 2"), "{e}");
}

#[test]
fn unknown_key_is_named() {
    let (e, p) = err_of(&format!("{BASE}[contact]\nstiffness = 3.0\n"));
    assert!(e.contains(&p) && e.contains("stiffness"), "{e}");
}

#[test]
fn negative_stiffness_is_rejected_with_key_and_fix() {
    let (e, p) = err_of(&format!("{BASE}[contact]\nkn = -2.0e5\n"));
    assert!(
        e.contains(&p) && e.contains("contact.kn") && e.contains("fix:"),
        "{e}"
    );
}

#[test]
fn orifice_larger_than_box_is_rejected() {
    let (e, p) = err_of(&format!("{BASE}[silo]\norifice_size = 12.0\n"));
    assert!(e.contains(&p) && e.contains("silo.orifice_size"), "{e}");
}

#[test]
fn restitution_above_one_and_missing_young_modulus() {
    let (e, _) = err_of(&format!("{BASE}[contact]\nrestitution = 1.3\n"));
    assert!(e.contains("contact.restitution"), "{e}");
    let (e, _) = err_of(&format!(
        "{BASE}[contact]\nmodel = \"hertz-mindlin\"\npoisson_ratio = 0.3\n"
    ));
    assert!(e.contains("contact.youngs_modulus"), "{e}");
}

#[test]
fn unknown_case_and_missing_base() {
    let e = load_case("no-such-case").expect_err("unknown").to_string();
    assert!(e.contains("no-such-case"), "{e}");
    let (e, p) = err_of("base = \"missing-base.toml\"\n");
    assert!(e.contains(&p) && e.contains("base"), "{e}");
}

#[test]
fn large_time_step_warns_and_an_unstable_one_is_refused() {
    // silo-quick: t_c = 0.0157; 0.004 is a quarter of it (warned), 0.01 is 0.64 t_c
    let (_d, p) = case_with(&format!("{BASE}[time]\ndt = 0.004\n"));
    let c = load_case(&p).unwrap();
    assert!(
        c.warnings.iter().any(|w| w.contains("t_c/10")),
        "{:?}",
        c.warnings
    );
    let (e, p) = err_of(&format!("{BASE}[time]\ndt = 0.01\n"));
    assert!(
        e.contains(&p) && e.contains("key `time.dt`") && e.contains("unstable"),
        "{e}"
    );
}

#[test]
fn every_builtin_case_validates() {
    for (name, _) in silo_verify::case::BUILTIN_CASES {
        silo_verify::case::load_any_case(name).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

#[test]
fn a_missing_wall_table_names_the_key_and_the_fix() {
    let (e, p) = err_of(
        "scene = \"particles\"\n[contact]\nmodel = \"linear\"\nkn = 2e5\nrestitution = 0.9\nfriction = 0.0\n\
         [particles]\nfile = \"p.csv\"\nduration = 1.0\ndomain_lo = [0.0, 0.0, 0.0]\ndomain_hi = [4.0, 4.0, 4.0]\n",
    );
    assert!(
        e.contains(&p) && e.contains("key `wall`") && e.contains("add `[wall]` with `friction"),
        "{e}"
    );
}

#[test]
fn a_wall_material_sets_the_hertz_mindlin_wall_law_and_is_refused_elsewhere() {
    let hm = "[contact]\nmodel = \"hertz-mindlin\"\nyoungs_modulus = 1.0e6\npoisson_ratio = 0.3\n";
    let (_d, p) = case_with(&format!(
        "{BASE}{hm}[wall]\nfriction = 0.1\nyoungs_modulus = 1.0e12\npoisson_ratio = 0.25\n"
    ));
    let c = load_case(&p).unwrap();
    let silo_verify::case::ContactLaw::HertzMindlin(w) = c.contact.wall else {
        panic!("a hertz-mindlin wall");
    };
    // the nearly rigid wall: Y* = Y / (1 − ν²) of the particle alone, to 1e-6
    assert!(
        (w.y_star / (1.0e6 / (1.0 - 0.09)) - 1.0).abs() < 2e-6,
        "{}",
        w.y_star
    );
    let (_d, p) = case_with(&format!("{BASE}{hm}"));
    let silo_verify::case::ContactLaw::HertzMindlin(same) = load_case(&p).unwrap().contact.wall
    else {
        panic!("a hertz-mindlin wall");
    };
    assert!((same.y_star / (1.0e6 / (2.0 * (1.0 - 0.09))) - 1.0).abs() < 1e-12);
    let (e, _) = err_of(&format!(
        "{BASE}[wall]\nfriction = 0.1\nyoungs_modulus = 1.0e9\n"
    ));
    // a missing key inside a table is named with its table
    let (e2, _) = err_of("scene = \"silo\"\n[contact]\nkn = 2e5\n[wall]\nfriction = 0.1\n");
    assert!(e2.contains("key `contact.model`"), "{e2}");
    assert!(
        e.contains("wall.youngs_modulus") && e.contains("hertz-mindlin"),
        "{e}"
    );
}

#[test]
fn a_bad_verlet_or_contact_skin_names_the_key_and_the_fix() {
    for (key, value) in [
        ("skin", "0.0"),
        ("skin", "nan"),
        ("contact_skin", "0.0"),
        ("contact_skin", "-0.05"),
        ("contact_skin", "nan"),
        ("contact_skin", "inf"),
    ] {
        let (e, p) = err_of(&format!("{BASE}[silo]\n{key} = {value}\n"));
        assert!(
            e.contains(&p) && e.contains(&format!("silo.{key}")) && e.contains("fix:"),
            "{key} = {value}: {e}"
        );
    }
    // a contact skin at or above the Verlet skin is valid: every pair is visited
    let (_d, p) = case_with(&format!("{BASE}[silo]\nskin = 0.2\ncontact_skin = 0.3\n"));
    load_case(&p).expect("a contact skin above the Verlet skin turns the contact list off");
}

#[test]
fn mfix_zero_theta_is_refused_outside_schaeffer_with_the_theta_pde() {
    // MFIX's rule belongs to its Schaeffer model (tfm::solver::FrictionalTheta)
    let (_d, p) = case_with(concat!(
        "base = \"tfm-silo-ss\"\n[model]\nfriction = \"srivastava-sundaresan\"\n",
        "granular_energy = \"pde\"\nfrictional_theta = \"mfix-schaeffer-zero\"\n"
    ));
    let Err(e) = silo_verify::case::load_any_case(&p) else {
        panic!("must be rejected")
    };
    let e = e.to_string();
    assert!(
        e.contains(&p) && e.contains("model.frictional_theta") && e.contains("fix:"),
        "{e}"
    );
    // and it loads with Schaeffer and the Θ PDE
    let (_d, p) = case_with(concat!(
        "base = \"tfm-silo-quick\"\n[model]\nfriction = \"schaeffer\"\n",
        "granular_energy = \"pde\"\nfrictional_theta = \"mfix-schaeffer-zero\"\n"
    ));
    silo_verify::case::load_any_case(&p).expect("Schaeffer with the PDE takes MFIX's rule");
}

#[test]
fn a_shear_sub_sample_spacing_that_is_not_positive_or_exceeds_the_sample_is_named() {
    for (every, what) in [
        ("-0.2", "not positive"),
        ("0", "not positive"),
        ("1e9", "longer than"),
    ] {
        let (e, p) = err_of(&format!(
            "base = \"shear-quick\"\n[shear]\nsub_sample_every = {every}\n"
        ));
        assert!(
            e.contains(&p) && e.contains("shear.sub_sample_every") && e.contains("fix:"),
            "{every}: {e}"
        );
        assert!(e.contains(what), "{every}: {e}");
    }
}

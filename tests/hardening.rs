//! Regression tests of the hardening issue: hostile strings in generated decks, names that
//! escape the output folder, non-finite results, a corrupted packing cache, orphaned
//! reference processes, two runs on one output folder, and suites that keep going.

use silo_verify::backend::liggghts;
use silo_verify::case::{AnyCase, load_any_case, load_case};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

mod common;

const BIN: &str = env!("CARGO_BIN_EXE_silo-verify");

/// A case file `base = <base>` plus `extra` in `dir`, its path.
fn case_file(dir: &Path, stem: &str, base: &str, extra: &str) -> PathBuf {
    let p = dir.join(format!("{stem}.toml"));
    std::fs::write(&p, format!("base = \"{base}\"\n{extra}")).unwrap();
    p
}

fn load_err(path: &Path) -> String {
    match load_any_case(path.to_str().unwrap()) {
        Ok(_) => panic!("{} must be refused", path.display()),
        Err(e) => e.to_string(),
    }
}

/// The first word of every line the LIGGGHTS writers emit (see tests/snapshots/*.deck).
const DECK_COMMANDS: &[&str] = &[
    "atom_style",
    "atom_modify",
    "boundary",
    "newton",
    "communicate",
    "units",
    "processors",
    "read_data",
    "neighbor",
    "neigh_modify",
    "fix",
    "pair_style",
    "pair_coeff",
    "timestep",
    "group",
    "compute",
    "variable",
    "thermo_style",
    "thermo",
    "thermo_modify",
    "dump",
    "dump_modify",
    "run",
    "unfix",
    "label",
    "if",
    "jump",
    "print",
    "region",
    "delete_atoms",
    "write_dump",
    "set",
    "velocity",
    "undump",
    "next",
    "uncompute",
];

#[test]
fn issue_11_1_a_hostile_name_cannot_add_a_line_to_a_liggghts_deck() {
    let mut case = load_case("silo-quick").unwrap();
    // what validation refuses, forced past it: the writer still emits only its own lines
    case.name = "inj\nshell touch pwned\n#".into();
    case.file.description = "$(touch pwned); `touch pwned`\nshell touch pwned".into();
    let (spec, _, _, _) = silo_verify::case::silo_specs(&case);
    let dir = tempfile::tempdir().unwrap();
    let set = common::silo_deck_settings(1);
    let deck = liggghts::write_silo_deck(
        &case,
        &spec,
        &common::two_particles([1.0, 2.0]),
        dir.path(),
        &set,
    )
    .unwrap();
    let text = std::fs::read_to_string(&deck.input).unwrap();
    for line in text.lines() {
        let first = line.split_whitespace().next().unwrap_or("");
        assert!(
            first.is_empty() || first.starts_with('#') || DECK_COMMANDS.contains(&first),
            "unexpected deck line: {line:?}"
        );
        assert!(!line.trim_start().starts_with("shell"), "{line:?}");
    }
    // and the TOML route refuses the name outright, naming the key
    let e = load_err(&case_file(
        dir.path(),
        "inj",
        "silo-quick",
        "name = \"inj\\nshell touch pwned\\n#\"\n",
    ));
    assert!(e.contains("key `name`"), "{e}");
}

#[test]
fn issue_11_1_hostile_strings_do_not_reach_the_openfoam_dictionaries() {
    let dir = tempfile::tempdir().unwrap();
    let p = case_file(
        dir.path(),
        "foam-hostile",
        "tfm-silo-quick",
        "description = \"x\\n#include \\\"/etc/passwd\\\"\\n$(touch pwned)\"\n",
    );
    let AnyCase::Tfm(case) = load_any_case(p.to_str().unwrap()).unwrap() else {
        panic!("two-fluid case expected");
    };
    let set = silo_verify::backend::openfoam::settings_for(&case, None).unwrap();
    let work = dir.path().join("work");
    silo_verify::backend::openfoam::write_case(&case, &set, &work, 1).unwrap();
    for entry in walk(&work) {
        let text = std::fs::read_to_string(&entry).unwrap_or_default();
        assert!(
            !text.contains("/etc/passwd") && !text.contains("touch pwned"),
            "{} carries the case description",
            entry.display()
        );
    }
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn issue_11_2_names_that_escape_the_output_folder_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    for (i, name) in [
        "../../x",
        "/tmp/abs",
        "..",
        ".",
        "",
        ".packings",
        "a/b",
        "a;touch pwned",
        "$(touch pwned)",
        "`touch pwned`",
        "-rf",
        "x\ny",
    ]
    .iter()
    .enumerate()
    {
        let p = case_file(
            dir.path(),
            &format!("n{i}"),
            "silo-quick",
            &format!("name = {}\n", toml::Value::String(name.to_string())),
        );
        let e = load_err(&p);
        assert!(
            e.contains("key `name`") && e.contains("fix:"),
            "{name:?}: {e}"
        );
        // `check` says so too, with exit status 2, and runs nothing
        let out = Command::new(BIN)
            .arg("check")
            .arg(&p)
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{name:?}");
    }
    assert!(!dir.path().join("pwned").exists());
    // a good name passes
    let ok = case_file(
        dir.path(),
        "good",
        "silo-quick",
        "name = \"silo-mu-0.25_b\"\n",
    );
    load_any_case(ok.to_str().unwrap()).unwrap();
}

#[test]
fn issue_11_4_inputs_that_gave_nan_results_are_refused_before_running() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("dt", "silo-quick", "[time]\ndt = 1.0\n", "time.dt"),
        ("kn", "silo-quick", "[contact]\nkn = 1e-308\n", "contact.kn"),
        (
            "bin",
            "tfm-silo-quick",
            "[output]\nbin = -2.0\n",
            "output.bin",
        ),
        ("nan", "silo-quick", "[silo]\nheight = nan\n", "silo.height"),
    ];
    for (stem, base, extra, key) in cases {
        let e = load_err(&case_file(dir.path(), stem, base, extra));
        assert!(e.contains(&format!("key `{key}`")), "{stem}: {e}");
    }
    let e = load_err(&case_file(
        dir.path(),
        "dt2",
        "silo-quick",
        "[time]\ndt = 1.0\n",
    ));
    assert!(e.contains("unstable"), "{e}");
    // a NaN velocity in a particle file
    std::fs::write(
        dir.path().join("nan.csv"),
        "x,y,z,vx,vy,vz,wx,wy,wz,diameter,density\n1,1,1,NaN,0,0,0,0,0,1,1.9\n",
    )
    .unwrap();
    let e = silo_verify::backend::explicit::read_particles_csv(&dir.path().join("nan.csv"))
        .unwrap_err();
    assert!(format!("{e:#}").contains("not a finite number"), "{e:#}");
}

#[test]
fn issue_11_4_a_non_finite_particle_state_is_an_error_naming_the_time() {
    use silo_verify::dem::*;
    let mut p = Particles::default();
    p.push(
        0,
        V3::new(1.0, 1.0, 1.0),
        V3::new(f64::NAN, 0.0, 0.0),
        V3::zeros(),
        0.5,
        1.0,
    );
    let cfg = common::config(1e-3, V3::zeros(), V3::zeros(), V3::new(4.0, 4.0, 4.0));
    let sys = System::new(
        p,
        common::linear(2e5, 0.9, 0.5),
        0.0,
        Vec::new(),
        Vec::new(),
        cfg,
    )
    .unwrap();
    let e = sys.check_finite().unwrap_err().to_string();
    assert!(
        e.contains("non-finite at t = 0") && e.contains("time.dt"),
        "{e}"
    );
}

#[test]
fn issue_11_7_a_cut_packing_cache_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = case_file(
        dir.path(),
        "tiny",
        "silo-quick",
        "[silo]\nwidth = [6.0, 6.0]\nheight = 14.0\norifice_size = 3.0\nparticles = 150\n\n[silo.fill]\nmax_time = 10.0\nmin_time = 1.0\n",
    );
    let case = load_case(p.to_str().unwrap()).unwrap();
    let opts = common::test_options(dir.path(), 1);
    let (spec, fill, _, _) = silo_verify::case::silo_specs(&case);
    let fill_packing = || {
        silo_verify::with_contact_models!(case.contact, |pair, wall| {
            silo_verify::backend::native_dem::settled_packing(
                &case,
                &opts,
                &spec,
                &fill,
                &silo_verify::case::materials(&case, pair, wall),
                &mut silo_verify::output::progress::ProgressUi::new(true, "t"),
            )
        })
    };
    let (first, _) = fill_packing().unwrap();
    let (again, info) = fill_packing().unwrap();
    assert!(info.reused_from_cache);
    assert_eq!(first.len(), again.len());
    // cut the cached CSV to half its rows
    let csv = std::fs::read_dir(dir.path().join("cache"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "csv"))
        .unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    std::fs::write(&csv, lines[..lines.len() / 2].join("\n") + "\n").unwrap();
    let e = fill_packing().unwrap_err();
    assert!(
        format!("{e:#}").contains("does not match its record"),
        "{e:#}"
    );
    // a temporary file of a writer that died is cleaned
    let stale = dir.path().join("cache").join(".packing-x.csv.tmp999999999");
    std::fs::write(&stale, "x").unwrap();
    let _ = fill_packing();
    assert!(!stale.exists());
}

/// The periodic two-sphere collision case with its particle file in `dir`, as
/// `<stem>.toml`, run for `duration` sqrt(d/g) (1.0 takes about 0.04 s).
fn explicit_case(dir: &Path, stem: &str, duration: f64) {
    std::fs::copy("tests/data/two-spheres.csv", dir.join("two-spheres.csv")).unwrap();
    let text = std::fs::read_to_string("tests/data/periodic-collision.toml")
        .unwrap()
        .replace("duration = 1.0", &format!("duration = {duration:?}"));
    std::fs::write(dir.join(format!("{stem}.toml")), text).unwrap();
}

/// Fake OpenFOAM tools that ignore SIGTERM and record their pid: `blockMesh` hangs.
fn fake_openfoam(dir: &Path) -> (PathBuf, PathBuf) {
    let bin = dir.join("fakebin");
    std::fs::create_dir_all(&bin).unwrap();
    let pids = dir.join("pids");
    for tool in [
        "blockMesh",
        "topoSet",
        "createBaffles",
        "setFields",
        "twoPhaseEulerFoam",
    ] {
        let p = bin.join(tool);
        std::fs::write(
            &p,
            format!(
                "#!/bin/sh\ntrap '' TERM INT\necho $$ >> {}\nexec sleep 120\n",
                pids.display()
            ),
        )
        .unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    (bin, pids)
}

fn alive(pid: i32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| {
            let state = s.rsplit(')').next().unwrap_or("").trim_start();
            !state.starts_with('Z') && !state.starts_with('X')
        })
        .unwrap_or(false)
}

fn wait_for_pid(pids: &Path) -> i32 {
    let t0 = Instant::now();
    loop {
        if let Ok(t) = std::fs::read_to_string(pids)
            && let Some(p) = t.lines().next().and_then(|l| l.trim().parse().ok())
        {
            return p;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the fake tool never started"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Runs `silo-verify run tfm-silo-quick --backend openfoam` against the fake tools, sends
/// `signal` once the tool runs, and returns (exit status, tool pid).
fn interrupt_openfoam_run(signal: i32) -> (std::process::ExitStatus, i32, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let (bin, pids) = fake_openfoam(dir.path());
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let mut child = Command::new(BIN)
        .args(["run", "tfm-silo-quick", "--backend", "openfoam", "--quiet"])
        .arg("--out")
        .arg(dir.path().join("runs"))
        .env("PATH", path)
        .spawn()
        .unwrap();
    let tool = wait_for_pid(&pids);
    // SAFETY: signals the child this test started.
    unsafe {
        libc::kill(child.id() as i32, signal);
    }
    let t0 = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "silo-verify did not stop"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    (status, tool, dir)
}

#[test]
fn issue_11_8_sigterm_stops_the_reference_tool_and_its_group() {
    let (status, tool, dir) = interrupt_openfoam_run(15);
    assert!(!status.success());
    std::thread::sleep(Duration::from_millis(200));
    assert!(
        !alive(tool),
        "the fake OpenFOAM tool {tool} outlived silo-verify"
    );
    assert!(
        !dir.path()
            .join("runs/tfm-silo-quick/openfoam/summary.json")
            .exists(),
        "an interrupted run left a result"
    );
}

#[test]
fn issue_11_8_sigkill_of_silo_verify_leaves_no_reference_process() {
    let (status, tool, _dir) = interrupt_openfoam_run(9);
    assert!(!status.success());
    let t0 = Instant::now();
    while alive(tool) && t0.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(
        !alive(tool),
        "the fake OpenFOAM tool {tool} outlived a SIGKILLed parent"
    );
}

#[test]
fn issue_11_9_two_runs_on_one_output_folder_do_not_race() {
    let dir = tempfile::tempdir().unwrap();
    // long enough that the two runs overlap (about 2 s)
    explicit_case(dir.path(), "race", 100.0);
    let run = || {
        Command::new(BIN)
            .args(["run", "race.toml", "--quiet", "--force"])
            .current_dir(dir.path())
            .output()
            .unwrap()
    };
    let (a, b) = std::thread::scope(|s| {
        let a = s.spawn(run);
        std::thread::sleep(Duration::from_millis(150));
        let b = s.spawn(run);
        (a.join().unwrap(), b.join().unwrap())
    });
    let ok = [&a, &b].iter().filter(|o| o.status.success()).count();
    let locked = [&a, &b]
        .iter()
        .filter(|o| String::from_utf8_lossy(&o.stderr).contains("another silo-verify run"))
        .count();
    assert_eq!((ok, locked), (1, 1), "{a:?}\n{b:?}");
    let res = dir.path().join("runs/race/native-dem");
    for f in ["summary.json", "trajectory.csv", "final.vtp"] {
        assert!(
            res.join(f).is_file(),
            "{f} missing from the committed result"
        );
    }
}

#[test]
fn issue_11_10_a_suite_runs_every_case_and_reports_each_failure() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        "tests/data/two-spheres.csv",
        dir.path().join("two-spheres.csv"),
    )
    .unwrap();
    std::fs::copy(
        "tests/data/periodic-collision.toml",
        dir.path().join("good.toml"),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("bad.toml"),
        "base = \"good.toml\"\n[contact]\nkn = -1.0\n",
    )
    .unwrap();
    std::fs::create_dir_all(dir.path().join("suites")).unwrap();
    std::fs::write(
        dir.path().join("suites/mixed.toml"),
        "cases = [\"bad.toml\", \"good.toml\"]\n",
    )
    .unwrap();
    let out = Command::new(BIN)
        .args(["run", "suites/mixed.toml", "--quiet"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    assert!(
        dir.path()
            .join("runs/good/native-dem/summary.json")
            .is_file()
    );
    let md = std::fs::read_to_string(dir.path().join("runs/suite-mixed.md")).unwrap();
    assert!(
        md.contains("Failed runs") && md.contains("bad.toml"),
        "{md}"
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("1 run(s) failed"), "{err}");
}

#[test]
fn issue_11_11_an_unwritable_output_folder_is_found_before_computing() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("not-a-dir");
    std::fs::write(&file, "x").unwrap();
    let t0 = Instant::now();
    let out = Command::new(BIN)
        .args(["run", "silo-quick", "--quiet", "--out"])
        .arg(file.join("runs"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not-a-dir"), "the error names the path: {err}");
    assert!(t0.elapsed() < Duration::from_secs(10), "it computed first");
}

#[test]
fn issue_11_8_sigterm_of_a_native_run_ends_it_at_once_with_no_result() {
    let dir = tempfile::tempdir().unwrap();
    explicit_case(dir.path(), "long", 1000.0);
    let mut child = Command::new(BIN)
        .args(["run", "long.toml", "--quiet"])
        .current_dir(dir.path())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    // SAFETY: signals the child this test started.
    unsafe {
        libc::kill(child.id() as i32, 15);
    }
    let t0 = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "SIGTERM did not end the run"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(!status.success());
    assert!(
        !dir.path()
            .join("runs/long/native-dem/summary.json")
            .exists()
    );
}

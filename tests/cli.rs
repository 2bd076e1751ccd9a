//! The command line as a batch job sees it: progress lines on a log that is not a
//! terminal, several targets in one `run`.
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_silo-verify");

#[test]
fn a_batch_run_logs_progress_lines_and_takes_several_targets() {
    let out = tempfile::tempdir().unwrap();
    // stderr is a pipe here, as in a batch job: a line every 0.2 s instead of a bar
    let o = Command::new(BIN)
        .args([
            "run",
            "tfm-silo-quick",
            "tfm-silo-quick",
            "--force",
            "--out",
        ])
        .arg(out.path())
        .env("SILO_VERIFY_PROGRESS_SECONDS", "0.2")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("tfm-silo-quick: ") && l.contains(" % "))
        .collect();
    assert!(lines.len() >= 4, "progress lines: {err}");
    assert!(lines.iter().any(|l| l.contains("elapsed")), "{err}");
    assert_eq!(
        err.matches("tfm-silo-quick: done after").count(),
        2,
        "{err}"
    );
    assert!(out.path().join("index.html").is_file());
    // --quiet: no progress at all
    let o = Command::new(BIN)
        .args(["run", "tfm-silo-quick", "--force", "--quiet", "--out"])
        .arg(out.path())
        .env("SILO_VERIFY_PROGRESS_SECONDS", "0.2")
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(!String::from_utf8_lossy(&o.stderr).contains(" % "));
}

#[test]
fn a_gate_runs_from_any_directory_and_a_misspelt_backend_gets_a_suggestion() {
    let cwd = tempfile::tempdir().unwrap();
    // the stored reference is found beside the source tree, not only in the working dir
    let o = Command::new(BIN)
        .args(["gate", "tfm-silo-quick", "--quiet", "--out", "runs"])
        .current_dir(cwd.path())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let o = Command::new(BIN)
        .args(["compare", "silo-quick", "--backend-b", "liggghs"])
        .current_dir(cwd.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2));
    assert!(err.contains("did you mean `liggghts`?"), "{err}");
}

#[test]
fn a_suite_file_anywhere_is_recognised_by_its_contents() {
    let dir = tempfile::tempdir().unwrap();
    let suite = dir.path().join("my-study.toml");
    std::fs::write(
        &suite,
        "description = \"two cases\"\ncases = [\"tfm-silo-quick\", \"silo-quick\"]\n",
    )
    .unwrap();
    let o = Command::new(BIN)
        .args(["check"])
        .arg(&suite)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        out.contains("tfm-silo-quick") && out.contains("silo-quick"),
        "{out}"
    );
}

/// `bench --skin` out of range, or on a case without a DEM silo, is refused before any
/// packing is filled (a fill of the paper silo takes minutes), naming the flag.
#[test]
fn bench_skin_is_checked_before_any_fill() {
    let out = tempfile::tempdir().unwrap();
    for (case, skin, expect) in [
        (
            "silo-paper",
            "5",
            "--skin 5: the neighbour skin must lie in [0.01, 2] d",
        ),
        ("silo-paper", "nan", "--skin NaN"),
        ("tfm-silo-quick", "0.1", "is a two-fluid case"),
        ("shear-quick", "0.1", "is a shear case"),
    ] {
        let o = Command::new(BIN)
            .args(["bench", case, "--skin", skin, "--quiet", "--out"])
            .arg(out.path())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{case} --skin {skin}: {err}");
        assert!(err.contains(expect), "{case} --skin {skin}: {err}");
        assert!(
            !out.path().join(".packings").exists(),
            "{case}: a packing was filled"
        );
    }
}

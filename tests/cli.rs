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

//! Every kind of report page opened in a real browser (headless Chromium, Debian
//! `chromium`): a run page, a comparison page, a suite page and the index. Each must load
//! (Chromium's DOM after load holds the page's title and its plots as inline SVG), link
//! only to files that exist, and is screenshotted into `target/report-pages/` for review.
//! Without Chromium the browser half is skipped with a note, except under CI.
mod common;
use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_silo-verify");

fn chromium() -> Option<&'static str> {
    ["chromium", "chromium-browser", "google-chrome"]
        .into_iter()
        .find(|c| {
            Command::new(c)
                .arg("--version")
                .output()
                .map(|o| o.status.success())
                .unwrap_or(false)
        })
}

/// Chromium's flags for a closed network, as root, with a fresh profile.
fn headless(browser: &str, profile: &Path) -> Command {
    let mut c = Command::new(browser);
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--allow-file-access-from-files",
    ])
    .arg(format!("--user-data-dir={}", profile.display()));
    c
}

/// The local files a page links to (`href="..."` without a scheme) all exist.
fn assert_links_resolve(page: &Path, html: &str) {
    for part in html.split("href=\"").skip(1) {
        let href = &part[..part.find('"').unwrap()];
        if href.contains("://") || href.starts_with('#') {
            continue;
        }
        let target = page.parent().unwrap().join(href);
        assert!(
            target.exists(),
            "{}: link {href} -> {} missing",
            page.display(),
            target.display()
        );
    }
}

/// Opens `page` in Chromium: the DOM after load has `title` and at least `plots` inline
/// SVG figures; a screenshot goes to target/report-pages/<name>.png.
fn check_in_browser(page: &Path, title: &str, plots: usize, name: &str) {
    let html = std::fs::read_to_string(page).unwrap();
    assert_links_resolve(page, &html);
    let figures = html.matches("<figure class=\"plot\"").count();
    assert!(
        figures >= plots && html.matches("<svg").count() >= plots,
        "{}: {figures} plots, want {plots}",
        page.display()
    );
    let Some(browser) = chromium() else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must have chromium: scripts/install-deps.sh installs it"
        );
        eprintln!(
            "note: chromium not installed, {} not opened in a browser",
            page.display()
        );
        return;
    };
    let profile = tempfile::tempdir().unwrap();
    let url = format!("file://{}", page.canonicalize().unwrap().display());
    let dom = headless(browser, profile.path())
        .arg("--dump-dom")
        .arg(&url)
        .output()
        .unwrap();
    assert!(dom.status.success(), "chromium failed on {url}");
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(dom.contains(title), "{url}: the loaded DOM lacks {title:?}");
    let svgs = dom.matches("<svg").count();
    assert!(
        svgs >= plots,
        "{url}: {svgs} SVG plots in the loaded DOM, want {plots}"
    );
    let shots = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("report-pages");
    std::fs::create_dir_all(&shots).unwrap();
    let shot = shots.join(format!("{name}.png"));
    let out = headless(browser, profile.path())
        .arg("--window-size=1280,2000")
        .arg(format!("--screenshot={}", shot.display()))
        .arg(&url)
        .output()
        .unwrap();
    assert!(
        out.status.success()
            && std::fs::metadata(&shot)
                .map(|m| m.len() > 10_000)
                .unwrap_or(false),
        "no screenshot of {url}"
    );
    eprintln!("screenshot: {}", shot.display());
}

fn cli(args: &[&str]) {
    let out = Command::new(BIN).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "silo-verify {args:?}: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn run_comparison_suite_and_index_pages_load_in_a_browser() {
    let out = tempfile::tempdir().unwrap();
    let runs = out.path();
    let runs_s = runs.to_str().unwrap();
    // a run page: the reduced continuum silo (seconds), through the CLI
    cli(&["run", "tfm-silo-quick", "--out", runs_s, "--quiet"]);
    let run_page = runs.join("tfm-silo-quick/native-tfm/report.html");
    check_in_browser(&run_page, "tfm-silo-quick", 2, "run");
    // a comparison page: against the stored OpenFOAM result of the same case
    let stored = Path::new(env!("CARGO_MANIFEST_DIR")).join("reference/tfm-silo-quick/openfoam");
    let copy = runs.join("tfm-silo-quick/openfoam");
    std::fs::create_dir_all(&copy).unwrap();
    for e in std::fs::read_dir(&stored).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_file() {
            std::fs::copy(e.path(), copy.join(e.file_name())).unwrap();
        }
    }
    // the backends default from the case's scene: native-tfm against openfoam
    cli(&["compare", "tfm-silo-quick", "--out", runs_s]);
    let cmp = runs.join("tfm-silo-quick/comparison-native-tfm-vs-openfoam.html");
    check_in_browser(&cmp, "native-tfm vs openfoam", 6, "comparison");
    // side-by-side speed maps on one scale, and their difference
    for tag in ["a", "b", "difference"] {
        let f = runs.join(format!(
            "tfm-silo-quick/comparison-native-tfm-vs-openfoam-speed-{tag}.svg"
        ));
        assert!(f.is_file(), "missing {}", f.display());
    }
    // a suite page, regenerated from a stored campaign's suite JSON without running
    let campaign = runs.join("campaign");
    std::fs::create_dir_all(&campaign).unwrap();
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("reference/dem-campaign-2026-12-14/suite-orifice-679.json"),
        campaign.join("suite-orifice-679.json"),
    )
    .unwrap();
    cli(&["report", campaign.to_str().unwrap()]);
    let suite = campaign.join("suite-orifice-679.html");
    check_in_browser(&suite, "Suite orifice-679", 1, "suite");
    let trend = std::fs::read_to_string(campaign.join("suite-orifice-679-trend.svg")).unwrap();
    assert!(
        trend.contains("silo.orifice_size") && trend.contains("paper Fig. 5a"),
        "the trend's x axis is the varied case key, with the paper's trend overlaid"
    );
    // the index of the output directory lists the run and the comparison
    let index = runs.join("index.html");
    let html = std::fs::read_to_string(&index).unwrap();
    assert!(
        html.contains("tfm-silo-quick/native-tfm/report.html"),
        "{html}"
    );
    assert!(
        html.contains("comparison-native-tfm-vs-openfoam.html"),
        "{html}"
    );
    check_in_browser(&index, "silo-verify results", 0, "index");
}

#[test]
fn an_interrupted_result_is_listed_as_incomplete_not_as_a_result() {
    let out = tempfile::tempdir().unwrap();
    let partial = out.path().join("silo-quick/native-dem.partial-123");
    std::fs::create_dir_all(&partial).unwrap();
    std::fs::write(partial.join("summary.json"), "{\"case\": \"silo-quick\"}").unwrap();
    cli(&["report", out.path().to_str().unwrap()]);
    let html = std::fs::read_to_string(out.path().join("index.html")).unwrap();
    assert!(html.contains("incomplete"), "{html}");
    assert!(!partial.join("report.html").exists());
}

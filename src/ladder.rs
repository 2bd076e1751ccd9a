//! The continuum verification ladder's table (`silo-verify run tfm-ladder`): every rung's
//! gated quantities in the native solver, OpenFOAM and MFIX beside the analytic answer,
//! with the gaps and a verdict. Each code's numbers come from its result directory (the
//! run's, else the stored one in `reference/<case>/<backend>/`), all written by the same
//! analysis (`analysis::ladder` for the boxes, the discharge pipeline for the silos).

use crate::case::TfmCase;
use crate::result::ladder::LadderSummary;
use crate::result::summary::Summary;
use anyhow::Result;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The codes of the table, by result-directory name.
pub const CODES: [&str; 3] = ["native-tfm", "openfoam", "mfix"];

/// Native against MFIX on a discharge rung: the target.
pub const RATE_TOLERANCE: f64 = 0.10;

/// One row: a rung's quantity in each code.
#[derive(Clone, Debug, serde::Serialize)]
pub struct LadderRow {
    pub rung: u32,
    pub case: String,
    pub quantity: String,
    /// The quantity's unit; a gap against an analytic 0 is in this unit, others relative.
    pub unit: String,
    pub gap_is_relative: bool,
    /// Per code (`CODES` order): value, or None where it has no result.
    pub values: [Option<f64>; 3],
    /// Where each value was read.
    pub sources: [Option<String>; 3],
    pub analytic: Option<f64>,
    /// Per code: error against the analytic answer (boxes) or against MFIX (silos).
    pub gaps: [Option<f64>; 3],
    pub tolerance: f64,
    pub verdict: String,
}

/// Where the ladder's stored results lie (`reference/tfm-ladder/<case>/<code>/`).
pub const STORED: &str = "reference/tfm-ladder";

/// The result directory of `case` for `code`: the run's under `out`, else the stored one
/// (`reference/tfm-ladder/`, then a CI reference `reference/<case>/`).
fn result_dir(out: &Path, case: &str, code: &str) -> Option<PathBuf> {
    [
        out.join(case).join(code),
        Path::new(STORED).join(case).join(code),
        Path::new("reference").join(case).join(code),
    ]
    .into_iter()
    .find(|d| d.join("summary.json").is_file())
}

/// The result directory of `case` for `code`; MFIX runs Carnahan-Starling whatever g0 a
/// case names, so a `-cs` variant's MFIX result is its base case's; and a like-for-like
/// native case (MFIX's forms mirrored) names the MFIX run of its grid as its gate
/// reference (`[gate] reference = "reference/tfm-ladder/<mfix case>/mfix"`).
fn code_result_dir(out: &Path, case: &TfmCase, code: &str) -> Option<PathBuf> {
    let name = case.name.as_str();
    result_dir(out, name, code)
        .or_else(|| {
            let base = name.strip_suffix("-cs")?;
            (code == "mfix")
                .then(|| result_dir(out, base, code))
                .flatten()
        })
        .or_else(|| {
            let reference = Path::new(&case.file.gate.as_ref()?.reference).to_path_buf();
            (code == "mfix"
                && reference.file_name().is_some_and(|f| f == "mfix")
                && reference.join("summary.json").is_file())
            .then_some(reference)
        })
}

fn box_rows(out: &Path, case: &TfmCase) -> Vec<LadderRow> {
    let results: Vec<Option<(LadderSummary, PathBuf)>> = CODES
        .iter()
        .map(|c| {
            let d = code_result_dir(out, case, c)?;
            Some((LadderSummary::read(&d).ok()?, d))
        })
        .collect();
    let number = case.file.ladder.as_ref().map_or(0, |l| l.number);
    let names: Vec<String> = results
        .iter()
        .flatten()
        .next()
        .map(|(s, _)| s.quantities.iter().map(|q| q.name.clone()).collect())
        .unwrap_or_default();
    names
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let q = |i: usize| results[i].as_ref().and_then(|(s, _)| s.quantities.get(k));
            let values = [0, 1, 2].map(|i| q(i).map(|q| q.value));
            let gaps = [0, 1, 2].map(|i| q(i).map(|q| q.error));
            let sources =
                [0, 1, 2].map(|i| results[i].as_ref().map(|(_, d)| d.display().to_string()));
            let tolerance = (0..3).find_map(q).map_or(f64::NAN, |q| q.tolerance);
            let verdict = CODES
                .iter()
                .enumerate()
                .filter_map(|(i, c)| {
                    q(i).map(|q| format!("{c} {}", if q.pass { "pass" } else { "FAIL" }))
                })
                .collect::<Vec<_>>()
                .join(", ");
            let analytic = (0..3).find_map(q).map(|q| q.analytic);
            LadderRow {
                rung: number,
                case: case.name.clone(),
                quantity: name.clone(),
                unit: (0..3).find_map(q).map_or(String::new(), |q| q.unit.clone()),
                gap_is_relative: analytic != Some(0.0),
                values,
                sources,
                analytic,
                gaps,
                tolerance,
                verdict,
            }
        })
        .collect()
}

/// A result directory's outlet profile, v_z in sqrt(g d) by bin (`outlet_profile.csv`).
fn outlet_profile(dir: &Path) -> Option<Vec<f64>> {
    let cols = crate::report::read_csv_columns(&dir.join("outlet_profile.csv"), &["vz"]).ok()?;
    cols.into_iter().next()
}

/// The silo's outlet profile against MFIX's: each code's relative L2 difference
/// ‖v_z − v_z,MFIX‖₂ / ‖v_z,MFIX‖₂ (`analysis::compare::relative_l2`, what `compare`
/// reports), gated like the rate at [`RATE_TOLERANCE`].
fn silo_profile_row(case: &TfmCase, number: u32, dirs: &[Option<PathBuf>; 3]) -> LadderRow {
    let profiles = dirs.clone().map(|d| d.and_then(|d| outlet_profile(&d)));
    let l2 = [0, 1, 2].map(|i| match (&profiles[i], &profiles[2]) {
        (Some(a), Some(m)) => crate::analysis::compare::relative_l2(a, m),
        _ => None,
    });
    // MFIX's own column: 0 against itself where it has a profile, no gap
    let gaps = [l2[0], l2[1], None];
    let verdict = match l2[0] {
        Some(e) if e <= RATE_TOLERANCE => format!(
            "native profile within {:.0} % of MFIX's",
            100.0 * RATE_TOLERANCE
        ),
        Some(e) => format!(
            "native profile {:.1} % from MFIX's: beyond {:.0} % (README: the continuum ladder attributes it)",
            100.0 * e,
            100.0 * RATE_TOLERANCE
        ),
        None => "no MFIX or native profile".into(),
    };
    LadderRow {
        rung: number,
        case: case.name.clone(),
        quantity: "outlet profile v_z, relative L2 against MFIX".into(),
        unit: String::new(),
        gap_is_relative: true,
        values: l2,
        sources: dirs.clone().map(|d| d.map(|d| d.display().to_string())),
        analytic: None,
        gaps,
        tolerance: RATE_TOLERANCE,
        verdict,
    }
}

/// A silo's two rows: its discharge rate and its outlet profile, each code against MFIX.
fn silo_rows(out: &Path, case: &TfmCase, number: u32) -> [LadderRow; 2] {
    let dirs = CODES.map(|c| code_result_dir(out, case, c));
    [
        silo_row(case, number, &dirs),
        silo_profile_row(case, number, &dirs),
    ]
}

fn silo_row(case: &TfmCase, number: u32, dirs: &[Option<PathBuf>; 3]) -> LadderRow {
    let results: Vec<Option<(Summary, PathBuf)>> = dirs
        .iter()
        .map(|d| {
            let d = d.clone()?;
            Some((Summary::read(&d).ok()?, d))
        })
        .collect();
    let values = [0, 1, 2].map(|i| results[i].as_ref().map(|(s, _)| s.discharge_rate_si.value));
    let sources = [0, 1, 2].map(|i| results[i].as_ref().map(|(_, d)| d.display().to_string()));
    let mfix = values[2];
    let gaps = [0, 1, 2].map(|i| match (values[i], mfix) {
        (Some(v), Some(m)) if i != 2 => Some((v - m) / m),
        _ => None,
    });
    let verdict = match gaps[0] {
        Some(g) if g.abs() <= RATE_TOLERANCE => {
            format!("native within {:.0} % of MFIX", 100.0 * RATE_TOLERANCE)
        }
        Some(g) => format!(
            "native {:+.1} % from MFIX: beyond {:.0} % (README: the continuum ladder attributes it)",
            100.0 * g,
            100.0 * RATE_TOLERANCE
        ),
        None => "no MFIX or native result".into(),
    };
    LadderRow {
        rung: number,
        case: case.name.clone(),
        quantity: "discharge rate, g/s".into(),
        unit: "g/s".into(),
        gap_is_relative: true,
        values,
        sources,
        analytic: None,
        gaps,
        tolerance: RATE_TOLERANCE,
        verdict,
    }
}

/// The table's rows for a suite's cases, in order: a box's rung number is its
/// `[ladder].number`; a silo takes the next number after the rungs before it, and its
/// variants (a name that extends the silo's with `-`: `-cs`, the same silo with MFIX's g0,
/// or the like-for-like cases with MFIX's forms) the same number.
pub fn ladder_rows(out: &Path, cases: &[&TfmCase]) -> Vec<LadderRow> {
    let mut rows = Vec::new();
    let mut last = 0;
    let mut rung_silo: Option<&str> = None;
    for c in cases {
        if c.is_box() {
            last = c.file.ladder.as_ref().map_or(last, |l| l.number);
            rung_silo = None;
            rows.extend(box_rows(out, c));
        } else {
            let variant = rung_silo
                .is_some_and(|s| c.name.strip_prefix(s).is_some_and(|t| t.starts_with('-')));
            if !variant {
                last += 1;
                rung_silo = Some(c.name.as_str());
            }
            rows.extend(silo_rows(out, c, last));
        }
    }
    rows
}

fn cell(v: Option<f64>) -> String {
    match v {
        None => "—".into(),
        Some(v) if v != 0.0 && v.abs() < 1e-3 => format!("{v:.2e}"),
        Some(v) => format!("{v:.4}"),
    }
}

fn pct(v: Option<f64>) -> String {
    match v {
        None => "—".into(),
        Some(v) if v != 0.0 && v.abs() < 1e-4 => format!("{:+.2e} %", 100.0 * v),
        Some(v) => format!("{:+.2} %", 100.0 * v),
    }
}

fn gap(r: &LadderRow, i: usize) -> String {
    match r.gaps[i] {
        Some(g) if !r.gap_is_relative => format!("{g:+.2e} {}", r.unit),
        g => pct(g),
    }
}

/// Writes `OUT/ladder.md` and `OUT/ladder.json`; returns the Markdown.
pub fn write_ladder_table(out: &Path, cases: &[&TfmCase]) -> Result<String> {
    write_ladder_table_in(out, out, cases)
}

/// [`write_ladder_table`] reading results under `out` and writing `ladder.{md,json}` into
/// `dest` (a box rung run with two backends: `OUT/<case>/`).
pub fn write_ladder_table_in(out: &Path, dest: &Path, cases: &[&TfmCase]) -> Result<String> {
    let rows = ladder_rows(out, cases);
    let mut md = String::from(
        "# Continuum verification ladder\n\n\
         Boxes (rungs 1-3): each code against the analytic answer with its own closures \
         (its g0); gaps are errors against the analytic value. Silos (rungs 4 and 5): the \
         discharge rate and the outlet profile's relative L2 difference, gaps against MFIX \
         (the code the paper used; a like-for-like variant against the MFIX run of its grid, \
         which its `[gate] reference` names). Values \
         are read from each code's result directory (this run's, else \
         `reference/tfm-ladder/<case>/<code>/`).\n\n\
         | rung | case | quantity | native | OpenFOAM | MFIX | analytic | native gap | OpenFOAM gap | MFIX gap | tolerance | verdict |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in &rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.rung,
            r.case,
            r.quantity,
            cell(r.values[0]),
            cell(r.values[1]),
            cell(r.values[2]),
            cell(r.analytic),
            gap(r, 0),
            gap(r, 1),
            gap(r, 2),
            r.tolerance,
            r.verdict
        );
    }
    md.push_str("\nSources:\n\n");
    for r in &rows {
        for (c, s) in CODES.iter().zip(&r.sources) {
            if let Some(s) = s {
                let line = format!("- {} {c}: `{s}`\n", r.case);
                if !md.contains(&line) {
                    md.push_str(&line);
                }
            }
        }
    }
    crate::output::write_atomic(&dest.join("ladder.md"), md.as_bytes())?;
    crate::output::write_atomic(
        &dest.join("ladder.json"),
        (serde_json::to_string_pretty(&rows)? + "\n").as_bytes(),
    )?;
    Ok(md)
}

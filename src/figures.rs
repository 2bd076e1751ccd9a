//! The paper's figures and the "gap to the paper" table, from stored results.
//!
//! A directory of stored results (e.g. `reference/`) holds `paper-figures.toml`: which
//! result directories make each figure, the paper's published values (with where they are
//! published), and the rows of the gap table with the controlled experiment that explains
//! each gap. `silo-verify report <dir>` writes `paper-figures.html` and one SVG per figure
//! from those files alone: nothing is run, and every number is read from a stored result.

use crate::output::{svg, write_atomic};
use crate::page::{Cell, Page, Table};
use crate::report::read_csv_columns;
use anyhow::{Context, Result, bail};
use serde::Deserialize;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// `paper-figures.toml`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FiguresFile {
    #[serde(default)]
    pub description: String,
    #[serde(default, rename = "figure")]
    pub figures: Vec<FigureSpec>,
    #[serde(default, rename = "gap")]
    pub gaps: Vec<GapRow>,
}

/// One figure: its kind, the stored results plotted and the published values overlaid.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FigureSpec {
    pub id: String,
    pub title: String,
    /// `rate_series` (Figure 7a: rate in g/s against time in s), `outlet_profile`
    /// (Figure 7b: v_z against x at the profile height), `outlet_profile_normalised`
    /// (Figure 7c: the same divided by v_ref = ṁ / (ρ_b A)) or `snapshot_maps` (Figure 3:
    /// the `figure3_*.svg` speed maps a particle run wrote, shown as they are).
    pub kind: String,
    #[serde(default)]
    pub series: Vec<SeriesSpec>,
    /// Published values drawn as labelled horizontal dashed lines (rate_series).
    #[serde(default)]
    pub published: Vec<Published>,
    #[serde(default)]
    pub note: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeriesSpec {
    pub label: String,
    /// A result directory (holding summary.json), relative to the figures file.
    pub result: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Published {
    pub label: String,
    pub value: f64,
    pub source: String,
    /// Index (0-based) of the series this value belongs to: drawn in its colour.
    #[serde(default)]
    pub series: Option<usize>,
}

/// A row of the gap table: a quantity, the paper's value, ours, and the controlled
/// experiments that move it, each with its result. The verdict of each experiment is
/// computed: it explains the gap when its value is within `tolerance` (relative) of the
/// paper's; the row is explained when one of its experiments is.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GapRow {
    pub quantity: String,
    pub paper: f64,
    pub paper_source: String,
    /// `particles/sqrt(d/g)` (the summary's `discharge_rate`) or `g/s` (`discharge_rate_si`).
    pub unit: String,
    pub ours: String,
    /// `[[gap.experiment]]` tables, in the order the page lists them.
    #[serde(default, rename = "experiment")]
    pub experiments: Vec<GapExperiment>,
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
}

/// One controlled experiment of a gap row.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GapExperiment {
    /// What the experiment changes, and in which code.
    pub what: String,
    /// Its result directory (holding summary.json), relative to the figures file; none: a
    /// described experiment whose result is not stored (never counted as explaining).
    pub result: Option<String>,
}

fn default_tolerance() -> f64 {
    0.02
}

fn read_summary(dir: &Path) -> Result<Value> {
    crate::page::summary_json(dir)
}

fn quantity(s: &Value, key: &str) -> Option<(f64, f64)> {
    let q = s.get(key)?;
    Some((
        q.get("value")?.as_f64()?,
        q.get("stderr").and_then(Value::as_f64).unwrap_or(f64::NAN),
    ))
}

/// The rate of a stored result in `unit`, with its standard error.
fn rate_in(dir: &Path, unit: &str) -> Result<(f64, f64)> {
    let s = read_summary(dir)?;
    let key = match unit {
        "g/s" => "discharge_rate_si",
        "particles/sqrt(d/g)" => "discharge_rate",
        other => bail!("unit {other:?}: use \"g/s\" or \"particles/sqrt(d/g)\""),
    };
    quantity(&s, key).with_context(|| format!("{}: no {key}", dir.display()))
}

/// Rate in g/s against time in s of a stored result: the continuum backends' own
/// `discharge_rate.csv`, or, for a particle backend, the discharged count of
/// `discharge.csv` differenced over 40 equal windows, in g/s through the summary's
/// SI/reduced rate ratio and the case's physical time unit.
fn rate_series(dir: &Path) -> Result<(Vec<f64>, Vec<f64>)> {
    let direct = dir.join("discharge_rate.csv");
    if direct.is_file() {
        let mut c = read_csv_columns(&direct, &["time_s", "rate_g_s"])?;
        let rate = c.pop().unwrap_or_default();
        return Ok((c.pop().unwrap_or_default(), rate));
    }
    let s = read_summary(dir)?;
    let (r, _) = quantity(&s, "discharge_rate").context("no discharge_rate")?;
    let (r_si, _) = quantity(&s, "discharge_rate_si").context("no discharge_rate_si")?;
    let case_name = s.get("case").and_then(Value::as_str).unwrap_or("");
    let case = crate::case::load_case(case_name)
        .with_context(|| format!("{}: the case {case_name:?} of its summary", dir.display()))?;
    let p = &case.file.physical;
    let t_unit = (p.diameter_mm * 1e-3 / p.g_m_s2).sqrt();
    let path = dir.join("discharge.csv");
    // discharged mass in reference-particle masses m; results written before 888c929 have
    // the particle count, the same number for the one-size silos they hold
    let c = read_csv_columns(&path, &["time_sqrt_d_g", "discharged_mass_m"])
        .or_else(|_| read_csv_columns(&path, &["time_sqrt_d_g", "discharged_particles"]))?;
    let (t, n) = (&c[0], &c[1]);
    let t_end = t.iter().copied().fold(0.0, f64::max);
    let windows = 40;
    let dt = t_end / windows as f64;
    let count_before = |time: f64| {
        let k = t.partition_point(|&x| x <= time);
        if k == 0 { 0.0 } else { n[k - 1] }
    };
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for w in 0..windows {
        let (a, b) = (w as f64 * dt, (w + 1) as f64 * dt);
        xs.push(0.5 * (a + b) * t_unit);
        ys.push((count_before(b) - count_before(a)) / dt * r_si / r);
    }
    Ok((xs, ys))
}

/// The outlet profile (x / d, v_z / sqrt(g d)) of a stored result and its v_ref in
/// sqrt(g d): the continuum summary's `v_ref` (m/s) or, for a particle result,
/// ṁ / (ρ_b A) from its rate, initial solid fraction and the case's orifice.
fn outlet_profile(dir: &Path) -> Result<StoredProfile> {
    let path = dir.join("outlet_profile.csv");
    let mut c = read_csv_columns(&path, &["x_d", "vz"])?;
    let vz = c.pop().unwrap_or_default();
    let x = c.pop().unwrap_or_default();
    // results written before the profile carried its error have no `vz_stderr`: no bars
    let err = read_csv_columns(&path, &["vz_stderr"])
        .ok()
        .and_then(|mut c| c.pop())
        .unwrap_or_default();
    let s = read_summary(dir)?;
    let case_name = s.get("case").and_then(Value::as_str).unwrap_or("");
    let v_ref = match crate::case::load_any_case(case_name)
        .with_context(|| format!("{}: the case {case_name:?}", dir.display()))?
    {
        crate::case::AnyCase::Tfm(t) => {
            let (v, _) = quantity(&s, "v_ref").context("no v_ref")?;
            v / (t.file.material.gravity * t.d).sqrt()
        }
        crate::case::AnyCase::Dem(c) => {
            let (rate, _) = quantity(&s, "discharge_rate").context("no discharge_rate")?;
            let nu0 = s
                .get("solid_fraction_initial")
                .and_then(Value::as_f64)
                .context("no solid_fraction_initial")?;
            let spec = crate::case::dem::silo_specs(&c).0;
            // rate in reference-particle masses m per sqrt(d/g); ρ_s = m / (π d³ / 6)
            rate * spec.reference_mass() / (nu0 * spec.density * spec.orifice().area())
        }
    };
    Ok(StoredProfile { x, vz, err, v_ref })
}

/// A stored outlet profile: bin centres (d), v_z and its error (sqrt(g d); empty: none
/// stored) and v_ref (sqrt(g d)).
struct StoredProfile {
    x: Vec<f64>,
    vz: Vec<f64>,
    err: Vec<f64>,
    v_ref: f64,
}

/// One line of a figure: label, x, y and the error of y (empty: none).
type Line = (String, Vec<f64>, Vec<f64>, Vec<f64>);

/// Writes `<id>.svg` for one figure; returns the notes for the page.
fn write_figure(dir: &Path, f: &FigureSpec) -> Result<Vec<String>> {
    let mut data: Vec<Line> = Vec::new();
    let mut notes = Vec::new();
    let (xlabel, ylabel) = match f.kind.as_str() {
        "rate_series" => {
            for s in &f.series {
                let (x, y) = rate_series(&dir.join(&s.result))
                    .with_context(|| format!("figure {}: series {:?}", f.id, s.label))?;
                data.push((s.label.clone(), x, y, Vec::new()));
            }
            let t_max = data
                .iter()
                .flat_map(|d| d.1.iter().copied())
                .fold(0.0, f64::max);
            for p in &f.published {
                data.push((
                    format!("{} ({})", p.label, p.source),
                    vec![0.0, t_max],
                    vec![p.value; 2],
                    Vec::new(),
                ));
            }
            ("t, s", "discharge rate, g/s")
        }
        "outlet_profile" | "outlet_profile_normalised" => {
            let normalised = f.kind == "outlet_profile_normalised";
            for s in &f.series {
                let StoredProfile { x, vz, err, v_ref } = outlet_profile(&dir.join(&s.result))
                    .with_context(|| format!("figure {}: series {:?}", f.id, s.label))?;
                if err.is_empty() {
                    notes.push(format!(
                        "{}: no per-bin error stored (a result written before outlet_profile.csv had vz_stderr)",
                        s.label
                    ));
                }
                let (y, err) = if normalised {
                    notes.push(format!("{}: v_ref = {v_ref:.3} sqrt(g d)", s.label));
                    (
                        vz.iter().map(|v| v / v_ref).collect(),
                        err.iter().map(|e| e / v_ref).collect(),
                    )
                } else {
                    (vz, err)
                };
                data.push((s.label.clone(), x, y, err));
            }
            if normalised {
                ("x / d", "v_z / v_ref")
            } else {
                ("x / d", "v_z / sqrt(g d)")
            }
        }
        other => bail!(
            "figure {}: kind {other:?}: use rate_series, outlet_profile or outlet_profile_normalised",
            f.id
        ),
    };
    // the published values are the last series, dashed
    let published_from = data.len() - f.published.len().min(data.len());
    let series: Vec<svg::Series> = data
        .iter()
        .enumerate()
        .map(|(k, (label, x, y, err))| svg::Series {
            label,
            x,
            y,
            dashed: k >= published_from,
            err,
        })
        .collect();
    // a published value in the colour of the series it belongs to; others after them
    let mut spare = data.len() - f.published.len().min(data.len());
    let colours: Vec<usize> = (0..data.len())
        .map(|k| match k.checked_sub(published_from) {
            None => k,
            Some(p) => f.published[p].series.unwrap_or_else(|| {
                spare += 1;
                spare - 1
            }),
        })
        .collect();
    let chart = svg::line_chart_coloured(&f.title, xlabel, ylabel, &series, &colours);
    write_atomic(&dir.join(format!("{}.svg", f.id)), chart.as_bytes())?;
    Ok(notes)
}

/// The gap table: paper, ours, each experiment and its verdict (one line per experiment,
/// the quantity on the first), and a closing line per quantity when none explains it.
fn gap_table(dir: &Path, gaps: &[GapRow]) -> Result<Table> {
    let mut t = Table::new(
        "gap",
        "Gap to the paper",
        &[
            "quantity",
            "paper",
            "ours",
            "ours vs paper",
            "experiment that moves it",
            "its result",
            "verdict",
        ],
    );
    for g in gaps {
        let (ours, ours_se) = rate_in(&dir.join(&g.ours), &g.unit)
            .with_context(|| format!("gap row {:?}", g.quantity))?;
        let mut head = vec![
            Cell::text(&g.quantity),
            Cell::num(format!("{} {} ({})", g.paper, g.unit, g.paper_source)),
            Cell::link(
                format!("{ours:.3} ± {ours_se:.3}"),
                format!("{}/report.html", g.ours),
            ),
            Cell::num(format!("{:+.1} %", 100.0 * (ours - g.paper) / g.paper)),
        ];
        let blank = || vec![Cell::text(""); 4];
        if g.experiments.is_empty() {
            head.extend([
                Cell::text("none stored yet"),
                Cell::text("no experiment stored yet"),
                Cell::status(false, "not explained"),
            ]);
            t.rows.push(head);
            continue;
        }
        let mut explained = false;
        for (k, e) in g.experiments.iter().enumerate() {
            let (result, verdict) = match &e.result {
                Some(r) => {
                    let (v, se) = rate_in(&dir.join(r), &g.unit).with_context(|| {
                        format!("gap row {:?}: experiment {:?}", g.quantity, e.what)
                    })?;
                    let off = (v - g.paper) / g.paper;
                    let explains = off.abs() <= g.tolerance;
                    explained |= explains;
                    let tol = 100.0 * g.tolerance;
                    (
                        Cell::link(
                            format!("{v:.3} ± {se:.3} ({:+.1} % from the paper)", 100.0 * off),
                            format!("{r}/report.html"),
                        ),
                        Cell::status(
                            explains,
                            if explains {
                                format!("explained (within {tol:.0} %)")
                            } else {
                                format!("not explained (beyond {tol:.0} %)")
                            },
                        ),
                    )
                }
                None => (
                    Cell::text("not stored"),
                    Cell::status(false, "not explained"),
                ),
            };
            let mut row = if k == 0 {
                std::mem::take(&mut head)
            } else {
                blank()
            };
            row.extend([Cell::text(&e.what), result, verdict]);
            t.rows.push(row);
        }
        if !explained && g.experiments.len() > 1 {
            let mut row = blank();
            row.extend([
                Cell::text(format!("none of the {} experiments", g.experiments.len())),
                Cell::text(""),
                Cell::status(false, "not explained"),
            ]);
            t.rows.push(row);
        }
    }
    Ok(t)
}

/// Writes `paper-figures.html` (and its SVGs and `paper-figures.md`) for the stored
/// results in `dir` when `dir/paper-figures.toml` exists; None otherwise.
pub fn write_paper_figures(dir: &Path) -> Result<Option<PathBuf>> {
    let spec_path = dir.join("paper-figures.toml");
    if !spec_path.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&spec_path)
        .with_context(|| format!("reading {}", spec_path.display()))?;
    let spec: FiguresFile =
        toml::from_str(&text).with_context(|| format!("parsing {}", spec_path.display()))?;
    let mut page = Page::new("The paper's figures from stored results", &spec.description);
    let gap = gap_table(dir, &spec.gaps)?;
    let mut md = format!("# Gap to the paper\n\n{}", gap.markdown());
    page.table(gap);
    for f in &spec.figures {
        if f.kind == "snapshot_maps" {
            for s in &f.series {
                let n = page.figure_count();
                page.figures_from_under(dir, &s.result, "figure3_")?;
                if page.figure_count() == n {
                    bail!(
                        "figure {}: {} has no figure3_*.svg (a particle run with output.snapshots writes them)",
                        f.id,
                        dir.join(&s.result).display()
                    );
                }
            }
        } else {
            for n in write_figure(dir, f)? {
                page.note(format!("{}: {n}", f.id));
            }
            page.figures_from(dir, &format!("{}.svg", f.id))?;
        }
        if !f.note.is_empty() {
            page.note(format!("{}: {}", f.id, f.note));
            md += &format!("\n{}: {}\n", f.id, f.note);
        }
    }
    page.provenance("figures file", spec_path.display().to_string());
    write_atomic(&dir.join("paper-figures.md"), md.as_bytes())?;
    page.write(&dir.join("paper-figures.html")).map(Some)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(dir: &Path, name: &str, g_s: f64) {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).unwrap();
        let s = serde_json::json!({ "discharge_rate_si": { "value": g_s, "stderr": 0.01, "unit": "g/s" } });
        std::fs::write(d.join("summary.json"), s.to_string()).unwrap();
    }

    fn rows(toml_text: &str, dir: &Path) -> Vec<Vec<String>> {
        let spec: FiguresFile = toml::from_str(toml_text).unwrap();
        let t = gap_table(dir, &spec.gaps).unwrap();
        t.rows
            .iter()
            .map(|r| r.iter().map(|c| c.text.clone()).collect())
            .collect()
    }

    #[test]
    fn each_experiment_of_a_gap_row_gets_its_own_verdict() {
        let dir = tempfile::tempdir().unwrap();
        result(dir.path(), "ours", 6.0);
        result(dir.path(), "far", 9.0);
        result(dir.path(), "near", 7.8);
        let spec = r#"
            [[gap]]
            quantity = "rate"
            paper = 7.75
            paper_source = "sec. 3.3"
            unit = "g/s"
            ours = "ours"
            [[gap.experiment]]
            what = "far off"
            result = "far"
            [[gap.experiment]]
            what = "close"
            result = "near"
        "#;
        let r = rows(spec, dir.path());
        assert_eq!(
            r.len(),
            2,
            "one line per experiment, no closing line when explained"
        );
        assert_eq!(r[0][0], "rate");
        assert_eq!(r[0][3], "-22.6 %");
        assert_eq!(r[0][5], "9.000 ± 0.010 (+16.1 % from the paper)");
        assert_eq!(r[0][6], "not explained (beyond 2 %)");
        assert_eq!(r[1][0], "", "the quantity is named once");
        assert_eq!(r[1][6], "explained (within 2 %)");
    }

    #[test]
    fn a_gap_row_none_of_whose_experiments_explains_it_says_so() {
        let dir = tempfile::tempdir().unwrap();
        result(dir.path(), "ours", 6.0);
        result(dir.path(), "far", 9.0);
        let spec = r#"
            [[gap]]
            quantity = "rate"
            paper = 7.75
            paper_source = "sec. 3.3"
            unit = "g/s"
            ours = "ours"
            [[gap.experiment]]
            what = "far off"
            result = "far"
            [[gap.experiment]]
            what = "described only"
            [[gap]]
            quantity = "no experiment"
            paper = 7.75
            paper_source = "sec. 3.3"
            unit = "g/s"
            ours = "ours"
        "#;
        let r = rows(spec, dir.path());
        assert_eq!(r.len(), 4);
        assert_eq!(r[1][5], "not stored");
        assert_eq!(r[1][6], "not explained");
        assert_eq!(r[2][4], "none of the 2 experiments");
        assert_eq!(r[2][6], "not explained");
        assert_eq!(r[3][5], "no experiment stored yet");
    }

    #[test]
    fn a_gap_experiment_whose_result_is_missing_names_the_row() {
        let dir = tempfile::tempdir().unwrap();
        result(dir.path(), "ours", 6.0);
        let spec: FiguresFile = toml::from_str(
            r#"
            [[gap]]
            quantity = "rate"
            paper = 7.75
            paper_source = "sec. 3.3"
            unit = "g/s"
            ours = "ours"
            [[gap.experiment]]
            what = "gone"
            result = "missing"
        "#,
        )
        .unwrap();
        let e = format!("{:#}", gap_table(dir.path(), &spec.gaps).unwrap_err());
        assert!(e.contains("gap row \"rate\": experiment \"gone\""), "{e}");
        assert!(e.contains("missing"), "{e}");
    }

    #[test]
    fn snapshot_maps_embed_a_runs_figure3_files_with_links_into_its_directory() {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("campaign/silo-paper");
        std::fs::create_dir_all(&run).unwrap();
        for f in ["figure3_0025.svg", "figure3_0500.svg"] {
            std::fs::write(
                run.join(f),
                r#"<svg xmlns="http://www.w3.org/2000/svg"></svg>"#,
            )
            .unwrap();
        }
        let spec = r#"
            [[figure]]
            id = "figure3"
            title = "Figure 3"
            kind = "snapshot_maps"
            series = [{ label = "DEM", result = "campaign/silo-paper" }]
        "#;
        std::fs::write(dir.path().join("paper-figures.toml"), spec).unwrap();
        let page = write_paper_figures(dir.path()).unwrap().unwrap();
        let html = std::fs::read_to_string(page).unwrap();
        assert!(
            html.contains("campaign/silo-paper/figure3_0025.svg"),
            "{html}"
        );
        assert!(html.contains("campaign/silo-paper/figure3_0500.svg"));
        // a run without the maps is an error naming the directory
        std::fs::remove_file(run.join("figure3_0025.svg")).unwrap();
        std::fs::remove_file(run.join("figure3_0500.svg")).unwrap();
        let e = format!("{:#}", write_paper_figures(dir.path()).unwrap_err());
        assert!(e.contains("figure3") && e.contains("silo-paper"), "{e}");
    }
}

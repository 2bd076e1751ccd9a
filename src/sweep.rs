//! `silo-verify sweep`: one case across the values of one setting (a numerical parameter
//! such as `time.dt_over_tc`, `contact.kn`, `silo.skin`, `geometry.dx`, `numerics.cfl`,
//! or a physics switch such as `particles.rotation` or `model.granular_energy`).
//!
//! Per setting: the cost (wall seconds, and particle-steps per second or wall seconds per
//! simulated second) and the error of each headline quantity against the finest setting
//! and, where the case has a stored reference-code result (`[gate] reference`), against
//! that; a Pareto plot (cost against error), a table, and the cheapest setting whose
//! errors are within the stated tolerances. Every error is computed by
//! `report::compare`, the one comparison path of the project.
//!
//! Each setting is a case file `OUT/sweep-<case>-<key>/cases/<case>-<key>-<value>.toml`
//! (`base` = the swept case, the one key set), run and validated like any other case, so
//! its result lands in `OUT/<that name>/<backend>/` with its own provenance.

use crate::output::svg::{Series, line_chart};
use crate::page::{Cell, Page, Table, sig4};
use crate::report::{BackendResult, compare, load_result};
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// `key=v1,v2,...` of `--vary`.
#[derive(Clone, Debug, PartialEq)]
pub struct Vary {
    /// Dotted TOML key, e.g. `time.dt_over_tc`.
    pub key: String,
    /// The values as written (each a TOML value; a bare word is a string).
    pub values: Vec<String>,
}

impl std::str::FromStr for Vary {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Vary> {
        let Some((key, values)) = s.split_once('=') else {
            bail!("--vary {s:?}: expected key=v1,v2,... (e.g. --vary time.dt_over_tc=0.02,0.04)");
        };
        let key = key.trim();
        let key_ok = !key.is_empty()
            && key.split('.').all(|part| {
                !part.is_empty()
                    && part
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            });
        if !key_ok {
            bail!(
                "--vary {s:?}: the key {key:?} must be a dotted case key of letters, digits, `_` and `-` (e.g. time.dt_over_tc)"
            );
        }
        let values: Vec<String> = values.split(',').map(|v| v.trim().to_string()).collect();
        if values.len() < 2 || values.iter().any(String::is_empty) {
            bail!("--vary {s:?}: give at least two non-empty values, separated by commas");
        }
        for (k, v) in values.iter().enumerate() {
            if values[..k].contains(v) {
                bail!("--vary {s:?}: the value {v} is given twice");
            }
        }
        Ok(Vary {
            key: key.to_string(),
            values,
        })
    }
}

/// A value of `--vary` as TOML: a number, boolean or quoted string as written, else the
/// bare text as a string.
fn toml_value(v: &str) -> toml::Value {
    format!("x = {v}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("x"))
        .unwrap_or_else(|| toml::Value::String(v.to_string()))
}

/// `text` with every character outside `[A-Za-z0-9.-]` replaced by `_` (a result name).
fn name_part(text: &str) -> String {
    text.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The sweep's folder name under OUT: `sweep-<case>-<key>`.
pub fn sweep_dir_name(case: &str, key: &str) -> String {
    format!("sweep-{}-{}", name_part(case), name_part(key))
}

/// Writes one case file per value into `dir` (`base` = `base_ref`, the one key set) and
/// returns `(value, path)` in the order given.
pub fn write_setting_cases(
    base_name: &str,
    base_ref: &str,
    vary: &Vary,
    dir: &Path,
) -> Result<Vec<(String, PathBuf)>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut out = Vec::new();
    for v in &vary.values {
        let mut table = toml::Table::new();
        let parts: Vec<&str> = vary.key.split('.').collect();
        let mut inner = toml::Table::new();
        inner.insert(parts[parts.len() - 1].to_string(), toml_value(v));
        for p in parts[..parts.len() - 1].iter().rev() {
            let mut t = toml::Table::new();
            t.insert(p.to_string(), toml::Value::Table(inner));
            inner = t;
        }
        table.insert("base".into(), toml::Value::String(base_ref.to_string()));
        table.insert(
            "description".into(),
            toml::Value::String(format!("sweep of {base_name}: {} = {v}", vary.key)),
        );
        for (k, val) in inner {
            table.insert(k, val);
        }
        let name = format!(
            "{}-{}-{}",
            name_part(base_name),
            name_part(&vary.key),
            name_part(v)
        );
        let path = dir.join(format!("{name}.toml"));
        let text = format!(
            "# written by `silo-verify sweep`: {} with {} = {}\n{}",
            crate::output::one_line(base_name),
            vary.key,
            crate::output::one_line(v),
            toml::to_string(&table)?
        );
        crate::output::write_atomic(&path, text.as_bytes())?;
        out.push((v.clone(), path));
    }
    Ok(out)
}

/// The index of the finest setting and the rule that chose it: smallest time step,
/// stiffest contact, smallest skin, cell, Courant number or tolerance, most outer or inner
/// iterations; otherwise the first value listed (said so in the report).
pub fn finest_index(vary: &Vary) -> (usize, String) {
    let leaf = vary.key.rsplit('.').next().unwrap_or(&vary.key);
    let nums: Option<Vec<f64>> = vary
        .values
        .iter()
        .map(|v| {
            toml_value(v)
                .as_float()
                .or(toml_value(v).as_integer().map(|i| i as f64))
        })
        .collect();
    let smallest = [
        "dt",
        "dt_over_tc",
        "skin",
        "dx",
        "dz",
        "dz_below",
        "cfl",
        "outer_tol",
        "outer_accept",
        "pressure_tol",
        "momentum_tol",
        "first_outer_momentum_tol",
        "theta_tol",
    ];
    let largest = ["kn", "youngs_modulus", "cells", "outer_iterations"];
    if let Some(nums) = nums {
        let pick = |better: fn(f64, f64) -> bool| {
            (0..nums.len()).fold(0, |b, k| if better(nums[k], nums[b]) { k } else { b })
        };
        if smallest.contains(&leaf) {
            return (pick(|a, b| a < b), format!("the smallest {leaf}"));
        }
        if largest.contains(&leaf) {
            return (
                pick(|a, b| a > b),
                format!("the largest {leaf} (the stiffest contact)"),
            );
        }
        if ["max_outer", "outer_retry", "max_inner"].contains(&leaf) {
            return (
                pick(|a, b| a > b),
                format!("the largest {leaf} (the most iterations)"),
            );
        }
    }
    (
        0,
        format!("the first value listed (no finest rule for `{}`)", vary.key),
    )
}

/// One setting's cost and errors.
#[derive(Clone, Debug, Serialize)]
pub struct SweepRow {
    pub value: String,
    pub case: String,
    pub result: String,
    /// For a setting that ended without a result: what happened (e.g. the flow arrested,
    /// the solver failed), in one line; None for a completed run.
    pub outcome: Option<String>,
    /// Wall seconds of the whole run (fill and discharge for DEM).
    pub wall_seconds: f64,
    /// Particle-steps per second (DEM) or wall seconds per simulated second (continuum).
    pub speed: f64,
    pub speed_unit: &'static str,
    /// Discharge rate and its standard error, particles/sqrt(d/g).
    pub rate: f64,
    pub rate_stderr: f64,
    /// Against the finest setting: relative rate difference, in combined standard errors,
    /// outlet-profile relative L2, whole-field eq 28 midplane stress error.
    pub rate_error: f64,
    pub rate_error_in_stderr: f64,
    pub profile_l2: Option<f64>,
    pub stress_error: Option<f64>,
    /// Against the stored reference-code result, where the case names one.
    pub rate_error_reference: Option<f64>,
    pub profile_l2_reference: Option<f64>,
    /// |rate_error| ≤ tolerance and profile L2 ≤ its tolerance (where measured).
    pub within_tolerance: bool,
}

/// The sweep's report (`sweep.json`).
#[derive(Clone, Debug, Serialize)]
pub struct SweepReport {
    pub case: String,
    pub key: String,
    pub backend: String,
    pub finest: String,
    pub finest_rule: String,
    pub rate_tolerance: f64,
    pub profile_tolerance: f64,
    pub reference: Option<String>,
    pub rows: Vec<SweepRow>,
    /// The cheapest setting within both tolerances (the finest qualifies by definition).
    pub recommended: String,
    pub command: String,
}

/// Tolerances of the recommendation.
#[derive(Clone, Copy, Debug)]
pub struct Tolerances {
    /// Relative rate difference against the finest setting.
    pub rate: f64,
    /// Outlet-profile relative L2 against the finest setting.
    pub profile: f64,
}

/// What one setting's run gave: its result directory, or the outcome of a run that ended
/// without one (an arrested flow, a solver that failed), in one line.
pub type SettingRun = Result<PathBuf, String>;

/// Compares every setting's result with the finest and with `reference`, and picks the
/// recommendation. `results` are `(value, run)` in the order given; a setting without a
/// result is a row with its outcome (not recommended); the finest must have one.
pub fn analyse(
    case: &str,
    vary: &Vary,
    results: &[(String, SettingRun)],
    reference: Option<&Path>,
    tol: Tolerances,
    command: &str,
) -> Result<SweepReport> {
    let (finest, finest_rule) = finest_index(vary);
    let loaded: Vec<Option<BackendResult>> = results
        .iter()
        .map(|(_, run)| run.as_ref().ok().map(|d| load_result(d)).transpose())
        .collect::<Result<_>>()?;
    let reference_result = match reference {
        Some(r) => Some(
            load_result(r)
                .with_context(|| format!("the stored reference {} of `{case}`", r.display()))?,
        ),
        None => None,
    };
    let Some(fine) = &loaded[finest] else {
        bail!(
            "the finest setting {} = {} ({finest_rule}) has no result ({}): the sweep has nothing to measure errors against",
            vary.key,
            vary.values[finest],
            results[finest].1.as_ref().err().map_or("", String::as_str)
        );
    };
    let mut rows = Vec::new();
    for ((value, run), r) in results.iter().zip(&loaded) {
        let Some(r) = r else {
            rows.push(SweepRow {
                value: value.clone(),
                case: String::new(),
                result: String::new(),
                outcome: Some(run.as_ref().err().cloned().unwrap_or_default()),
                wall_seconds: f64::NAN,
                speed: f64::NAN,
                speed_unit: "",
                rate: f64::NAN,
                rate_stderr: f64::NAN,
                rate_error: f64::NAN,
                rate_error_in_stderr: f64::NAN,
                profile_l2: None,
                stress_error: None,
                rate_error_reference: None,
                profile_l2_reference: None,
                within_tolerance: false,
            });
            continue;
        };
        let dir = run.as_ref().map_err(|e| anyhow::anyhow!("{e}"))?;
        let c = compare(r, fine);
        let cr = reference_result.as_ref().map(|b| compare(r, b));
        let (speed, speed_unit) = match r.summary.particle_steps_per_second() {
            Some(s) => (s, "particle-steps/s"),
            None => (
                r.summary
                    .wall_seconds_per_simulated_second()
                    .unwrap_or(f64::NAN),
                "wall s per simulated s",
            ),
        };
        let rate = &r.summary.discharge_rate;
        if !rate.value.is_finite() {
            bail!(
                "{}: the discharge rate is not finite; the sweep cannot rank this setting",
                dir.display()
            );
        }
        let rate_error = if std::ptr::eq(r, fine) {
            0.0
        } else {
            c.rate_relative_difference
        };
        let within = rate_error.abs() <= tol.rate
            && profile_l2_or_zero(&c, std::ptr::eq(r, fine)) <= tol.profile;
        rows.push(SweepRow {
            value: value.clone(),
            case: r.summary.case.clone(),
            result: dir.display().to_string(),
            outcome: None,
            wall_seconds: r.summary.wall_seconds,
            speed,
            speed_unit,
            rate: rate.value,
            rate_stderr: rate.stderr.unwrap_or(f64::NAN),
            rate_error,
            rate_error_in_stderr: c.rate_difference_in_stderr,
            profile_l2: c.profile_relative_l2,
            stress_error: c.stress_error_field,
            rate_error_reference: cr.as_ref().map(|c| c.rate_relative_difference),
            profile_l2_reference: cr.as_ref().and_then(|c| c.profile_relative_l2),
            within_tolerance: within,
        });
    }
    let recommended = rows
        .iter()
        .filter(|r| r.within_tolerance)
        .min_by(|a, b| a.wall_seconds.total_cmp(&b.wall_seconds))
        .map(|r| r.value.clone())
        .unwrap_or_else(|| vary.values[finest].clone());
    Ok(SweepReport {
        case: case.to_string(),
        key: vary.key.clone(),
        backend: fine.summary.backend.clone(),
        finest: vary.values[finest].clone(),
        finest_rule,
        rate_tolerance: tol.rate,
        profile_tolerance: tol.profile,
        reference: reference.map(|p| p.display().to_string()),
        rows,
        recommended,
        command: command.to_string(),
    })
}

/// The outlet-profile L2 for the tolerance test: 0 for the finest setting itself, and 0
/// where a backend writes no profile (the test is then on the rate only).
fn profile_l2_or_zero(c: &crate::report::Comparison, is_finest: bool) -> f64 {
    if is_finest {
        0.0
    } else {
        c.profile_relative_l2.unwrap_or(0.0)
    }
}

fn pct(x: Option<f64>) -> String {
    x.map_or("n/a".into(), |v| format!("{:+.2} %", 100.0 * v))
}

/// Writes `sweep.{json,csv,md,html}` and `sweep-pareto.svg` into `dir`; returns the
/// Markdown table.
pub fn write_sweep_report(dir: &Path, r: &SweepReport) -> Result<String> {
    use crate::output::write_atomic;
    std::fs::create_dir_all(dir)?;
    write_atomic(
        &dir.join("sweep.json"),
        serde_json::to_string_pretty(r)?.as_bytes(),
    )?;
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "value",
        "case",
        "wall_seconds",
        "speed",
        "speed_unit",
        "rate",
        "rate_stderr",
        "rate_error_vs_finest",
        "rate_error_in_stderr",
        "profile_l2_vs_finest",
        "stress_error_vs_finest",
        "rate_error_vs_reference",
        "profile_l2_vs_reference",
        "within_tolerance",
        "outcome",
    ])?;
    let o = |x: Option<f64>| x.map_or(String::new(), |v| format!("{v:.6e}"));
    for row in &r.rows {
        w.write_record([
            row.value.clone(),
            row.case.clone(),
            format!("{:.3}", row.wall_seconds),
            format!("{:.6e}", row.speed),
            row.speed_unit.to_string(),
            format!("{:.6e}", row.rate),
            format!("{:.6e}", row.rate_stderr),
            format!("{:.6e}", row.rate_error),
            format!("{:.3}", row.rate_error_in_stderr),
            o(row.profile_l2),
            o(row.stress_error),
            o(row.rate_error_reference),
            o(row.profile_l2_reference),
            row.within_tolerance.to_string(),
            row.outcome.clone().unwrap_or_default(),
        ])?;
    }
    write_atomic(&dir.join("sweep.csv"), &w.into_inner()?)?;
    // Pareto: cost against |error|, settings in order of cost
    let mut by_cost: Vec<&SweepRow> = r.rows.iter().collect();
    by_cost.sort_by(|a, b| a.wall_seconds.total_cmp(&b.wall_seconds));
    let x: Vec<f64> = by_cost.iter().map(|r| r.wall_seconds).collect();
    let e_fine: Vec<f64> = by_cost.iter().map(|r| 100.0 * r.rate_error.abs()).collect();
    let e_ref: Vec<f64> = by_cost
        .iter()
        .map(|r| r.rate_error_reference.map_or(f64::NAN, |e| 100.0 * e.abs()))
        .collect();
    let err: Vec<f64> = by_cost
        .iter()
        .map(|r| 100.0 * r.rate_stderr / r.rate)
        .collect();
    let tol_line = [100.0 * r.rate_tolerance; 2];
    let tol_x = [
        x.first().copied().unwrap_or(0.0),
        x.last().copied().unwrap_or(1.0),
    ];
    // one point per setting, so that the legend names each
    let labels: Vec<String> = by_cost
        .iter()
        .map(|row| format!("{} = {}", r.key, row.value))
        .collect();
    let mut series: Vec<Series> = (0..by_cost.len())
        .map(|k| Series {
            label: &labels[k],
            x: &x[k..k + 1],
            y: &e_fine[k..k + 1],
            dashed: false,
            err: &err[k..k + 1],
        })
        .collect();
    if r.reference.is_some() {
        series.push(Series {
            label: "|rate error| vs reference code",
            x: &x,
            y: &e_ref,
            dashed: false,
            err: &[],
        });
    }
    series.push(Series {
        label: "tolerance",
        x: &tol_x,
        y: &tol_line,
        dashed: true,
        err: &[],
    });
    let svg = line_chart(
        &format!("{}: cost against error over {}", r.case, r.key),
        "wall seconds of the run",
        "|rate error| vs finest setting (%)",
        &series,
    );
    write_atomic(&dir.join("sweep-pareto.svg"), svg.as_bytes())?;
    let mut t = Table::new(
        "sweep",
        &format!(
            "{} across {} ({}; finest: {} = {}, {}; error bars: the setting's own standard error)",
            r.case, r.key, r.backend, r.key, r.finest, r.finest_rule
        ),
        &[
            r.key.as_str(),
            "wall s",
            "speed",
            "rate",
            "vs finest",
            "Δ/σ",
            "profile L2",
            "stress error",
            "vs reference",
            "profile L2 vs ref",
            "within tolerance",
        ],
    );
    for row in &r.rows {
        if let Some(outcome) = &row.outcome {
            let mut cells = vec![Cell::text(row.value.clone())];
            cells.push(Cell::text(format!("no result: {outcome}")));
            cells.extend((0..8).map(|_| Cell::text("")));
            cells.push(Cell::status(false, "no"));
            t.rows.push(cells);
            continue;
        }
        t.rows.push(vec![
            Cell::text(row.value.clone()),
            Cell::num(format!("{:.1}", row.wall_seconds)),
            Cell::num(format!("{} {}", sig4(row.speed), row.speed_unit)),
            Cell::num(format!("{:.3} ± {:.3}", row.rate, row.rate_stderr)),
            Cell::num(format!("{:+.2} %", 100.0 * row.rate_error)),
            Cell::num(format!("{:.1}", row.rate_error_in_stderr)),
            Cell::num(row.profile_l2.map_or("n/a".into(), |v| format!("{v:.3}"))),
            Cell::num(row.stress_error.map_or("n/a".into(), |v| format!("{v:.3}"))),
            Cell::num(pct(row.rate_error_reference)),
            Cell::num(
                row.profile_l2_reference
                    .map_or("n/a".into(), |v| format!("{v:.3}")),
            ),
            Cell::status(
                row.within_tolerance,
                if row.within_tolerance { "yes" } else { "no" },
            ),
        ]);
    }
    let md = format!(
        "# Sweep: {} across {}\n\n{}\nRecommended: **{} = {}**, the cheapest setting within {:.1} % of the finest setting's rate and {:.2} outlet-profile L2.\n",
        r.case,
        r.key,
        t.markdown(),
        r.key,
        r.recommended,
        100.0 * r.rate_tolerance,
        r.profile_tolerance
    );
    write_atomic(&dir.join("sweep.md"), md.as_bytes())?;
    let mut page = Page::new(
        &format!("Sweep: {} across {}", r.case, r.key),
        &format!(
            "recommended {} = {} (tolerances: rate {:.1} %, profile L2 {:.2} against the finest setting)",
            r.key,
            r.recommended,
            100.0 * r.rate_tolerance,
            r.profile_tolerance
        ),
    );
    page.table(t)
        .note(
            "Errors against the finest setting include the run-to-run statistical scatter: Δ/σ below about 2 is not resolved from noise.",
        )
        .provenance("command", r.command.clone())
        .provenance(
            "reference",
            r.reference.clone().unwrap_or_else(|| "none".into()),
        );
    page.figures_from(dir, "sweep-")?.links_from(dir, "sweep")?;
    page.write(&dir.join("sweep.html"))?;
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vary_parses_and_refuses_hostile_keys() {
        let v: Vary = "time.dt_over_tc=0.02, 0.04".parse().unwrap();
        assert_eq!(v.key, "time.dt_over_tc");
        assert_eq!(v.values, ["0.02", "0.04"]);
        for bad in [
            "time.dt_over_tc",
            "=1,2",
            "../x=1,2",
            "a..b=1,2",
            "a b=1,2",
            "k=1",
            "k=1,1",
            "k=1,",
        ] {
            assert!(bad.parse::<Vary>().is_err(), "{bad}");
        }
    }

    #[test]
    fn finest_rules() {
        let v: Vary = "time.dt_over_tc=0.04,0.01,0.02".parse().unwrap();
        assert_eq!(finest_index(&v).0, 1);
        let v: Vary = "contact.kn=2e4,2e5,2e6".parse().unwrap();
        assert_eq!(finest_index(&v).0, 2);
        let v: Vary = "particles.rotation=true,false".parse().unwrap();
        assert_eq!(finest_index(&v).0, 0);
        let v: Vary = "numerics.outer_retry=0,2".parse().unwrap();
        assert_eq!(finest_index(&v).0, 1);
    }

    #[test]
    fn setting_cases_inherit_the_base_and_set_one_key() {
        let dir = tempfile::tempdir().unwrap();
        let v: Vary = "time.dt_over_tc=0.02,0.04".parse().unwrap();
        let files = write_setting_cases("silo-quick", "silo-quick", &v, dir.path()).unwrap();
        let text = std::fs::read_to_string(&files[1].1).unwrap();
        let t: toml::Table = text.parse().unwrap();
        assert_eq!(t["base"].as_str(), Some("silo-quick"));
        assert_eq!(t["time"]["dt_over_tc"].as_float(), Some(0.04));
        assert!(files[1].1.ends_with("silo-quick-time.dt_over_tc-0.04.toml"));
        // a hostile value is a string in the file, never TOML syntax
        let v: Vary = "model.friction=schaeffer,\"x\\\"]\n[y\"".parse().unwrap();
        let files = write_setting_cases("b", "b", &v, dir.path()).unwrap();
        let t: toml::Table = std::fs::read_to_string(&files[1].1)
            .unwrap()
            .parse()
            .unwrap();
        assert!(t["model"]["friction"].is_str());
        assert!(!t.contains_key("y"));
    }
}

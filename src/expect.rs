//! Expected outcomes of hard cases (`[expect]` in a case file) and the table that checks
//! them: a case states whether it must run stably and conserve what it should, stop with
//! an arrested flow, or be refused with a named diagnosis; `silo-verify run <suite>`
//! writes `expectations-<suite>.{md,json,html}` with case, expected, observed, the energy
//! or mass error and the verdict, and fails when a verdict is not as expected.

pub use crate::case::expect::{ExpectSection, Outcome};
use crate::page::{Cell, Page, Table};
use anyhow::Result;
use serde::Serialize;
use std::path::Path;

/// What a run did.
#[derive(Clone, Debug, Serialize)]
pub struct Observed {
    pub outcome: Outcome,
    /// One line: the rate, the arrest, or the error.
    pub detail: String,
    /// The conservation measure and its value (energy gain, mass error), where one applies.
    pub conservation: Option<(String, f64)>,
    /// The limit it was held to.
    pub limit: Option<f64>,
    /// Largest overlap met (explicit scenes).
    pub overlap: Option<f64>,
}

/// What a finished run's `summary.json` (at `dir`) says, judged against `e`.
pub fn observe_result(dir: &Path, e: &ExpectSection) -> Observed {
    let summary = crate::page::summary_json(dir).unwrap_or_default();
    let num = |path: &[&str]| {
        path.iter()
            .try_fold(&summary, |v, k| v.get(k))
            .and_then(|v| v.as_f64())
    };
    let rate = num(&["discharge_rate", "value"]);
    if let Some(gain) = num(&["energy", "max_gain_relative"]) {
        let finite = summary["energy"]["finite"].as_bool().unwrap_or(false);
        return Observed {
            outcome: Outcome::Completes,
            detail: format!(
                "energy {} -> {} m g d{}",
                crate::page::sig4(num(&["energy", "initial"]).unwrap_or(f64::NAN)),
                crate::page::sig4(num(&["energy", "last"]).unwrap_or(f64::NAN)),
                if finite { "" } else { " (NOT FINITE)" }
            ),
            conservation: Some((
                "energy gain / dissipated".into(),
                if finite { gain } else { f64::INFINITY },
            )),
            limit: Some(e.max_energy_gain.unwrap_or(0.01)),
            overlap: num(&["max_relative_overlap"]),
        };
    }
    let mass = num(&["mass_balance", "relative_error"]);
    Observed {
        outcome: Outcome::Completes,
        detail: match rate {
            Some(r) => format!(
                "rate {} ± {} particles/sqrt(d/g), {:.0} % discharged",
                crate::page::sig4(r),
                crate::page::sig4(num(&["discharge_rate", "stderr"]).unwrap_or(f64::NAN)),
                100.0 * num(&["discharged_fraction"]).unwrap_or(f64::NAN)
            ),
            None => "finished (no discharge rate)".into(),
        },
        conservation: mass.map(|m| ("relative mass error".to_string(), m.abs())),
        limit: mass.map(|_| e.max_mass_error.unwrap_or(1e-6)),
        overlap: None,
    }
}

/// What a run that returned an error did: an arrested flow or a refusal.
pub fn observe_error(err: &anyhow::Error) -> Observed {
    if let Some(a) = err.downcast_ref::<crate::result::particles::FlowArrested>() {
        return Observed {
            outcome: Outcome::Arrested,
            detail: format!(
                "arrested at t = {:.1} sqrt(d/g), {:.1} % discharged",
                a.time,
                100.0 * a.fraction
            ),
            conservation: None,
            limit: None,
            overlap: None,
        };
    }
    Observed {
        outcome: Outcome::Refused,
        detail: crate::output::one_line(&format!("{err:#}")),
        conservation: None,
        limit: None,
        overlap: None,
    }
}

/// Whether `o` is what `e` expects.
pub fn verdict(e: &ExpectSection, o: &Observed) -> bool {
    if e.outcome != o.outcome {
        return false;
    }
    match e.outcome {
        Outcome::Completes => {
            let conserved = match (&o.conservation, o.limit) {
                (Some((_, v)), Some(l)) => v.is_finite() && *v <= l,
                _ => true,
            };
            let overlap_ok = o.overlap.is_none_or(|v| v <= e.max_overlap.unwrap_or(0.05));
            conserved && overlap_ok
        }
        Outcome::Arrested => true,
        Outcome::Refused => e.diagnosis.as_ref().is_none_or(|d| {
            o.detail
                .to_ascii_lowercase()
                .contains(&d.to_ascii_lowercase())
        }),
    }
}

/// One row of the table.
#[derive(Clone, Debug, Serialize)]
pub struct ExpectRow {
    pub case: String,
    pub expected: ExpectSection,
    pub observed: Observed,
    pub as_expected: bool,
}

/// Writes `expectations-<suite>.{md,json,html}` into `out`; returns the Markdown.
pub fn write_expectations(out: &Path, suite: &str, rows: &[ExpectRow]) -> Result<String> {
    let mut t = Table::new(
        "expectations",
        &format!(
            "Expected outcomes of suite `{suite}` (the expectation is in each case file's [expect] table)"
        ),
        &[
            "case",
            "expected",
            "observed",
            "detail",
            "energy or mass error",
            "limit",
            "max overlap",
            "verdict",
        ],
    );
    for r in rows {
        t.rows.push(vec![
            Cell::text(r.case.clone()),
            Cell::text(match &r.expected.diagnosis {
                Some(d) => format!("{} ({d})", r.expected.outcome),
                None => r.expected.outcome.to_string(),
            }),
            Cell::text(r.observed.outcome.to_string()),
            Cell::text(r.observed.detail.clone()),
            Cell::num(
                r.observed
                    .conservation
                    .as_ref()
                    .map_or("n/a".into(), |(k, v)| format!("{k}: {v:.2e}")),
            ),
            Cell::num(
                r.observed
                    .limit
                    .map_or("n/a".into(), |l| format!("{l:.0e}")),
            ),
            Cell::num(
                r.observed
                    .overlap
                    .map_or("n/a".into(), |v| format!("{:.2} %", 100.0 * v)),
            ),
            Cell::status(
                r.as_expected,
                if r.as_expected {
                    "as expected"
                } else {
                    "NOT as expected"
                },
            ),
        ]);
    }
    let md = format!("# Hard cases: suite `{suite}`\n\n{}", t.markdown());
    crate::output::write_atomic(&out.join(format!("expectations-{suite}.md")), md.as_bytes())?;
    crate::output::write_atomic(
        &out.join(format!("expectations-{suite}.json")),
        serde_json::to_string_pretty(rows)?.as_bytes(),
    )?;
    let mut page = Page::new(
        &format!("Hard cases: suite {suite}"),
        &format!(
            "{} of {} as expected",
            rows.iter().filter(|r| r.as_expected).count(),
            rows.len()
        ),
    );
    page.table(t);
    for r in rows.iter().filter(|r| !r.expected.note.is_empty()) {
        page.note(format!("{}: {}", r.case, r.expected.note));
    }
    page.write(&out.join(format!("expectations-{suite}.html")))?;
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn expect(outcome: Outcome, diagnosis: Option<&str>) -> ExpectSection {
        ExpectSection {
            outcome,
            diagnosis: diagnosis.map(str::to_string),
            max_energy_gain: None,
            max_overlap: None,
            max_mass_error: None,
            note: String::new(),
        }
    }

    #[test]
    fn verdicts_can_fail() {
        let refused = observe_error(&anyhow::anyhow!("x.toml: particles overlap by 10 %"));
        assert!(verdict(
            &expect(Outcome::Refused, Some("overlap")),
            &refused
        ));
        assert!(!verdict(
            &expect(Outcome::Refused, Some("unstable")),
            &refused
        ));
        assert!(!verdict(&expect(Outcome::Completes, None), &refused));
        let energy_grew = Observed {
            outcome: Outcome::Completes,
            detail: String::new(),
            conservation: Some(("energy gain / dissipated".into(), 0.2)),
            limit: Some(0.01),
            overlap: Some(0.01),
        };
        assert!(!verdict(&expect(Outcome::Completes, None), &energy_grew));
        let arrested = observe_error(&anyhow::Error::new(
            crate::result::particles::FlowArrested {
                case: "c".into(),
                backend: "native-dem".into(),
                time: 3.0,
                fraction: 0.02,
                fit_error: "window".into(),
            },
        ));
        assert_eq!(arrested.outcome, Outcome::Arrested);
        assert!(verdict(&expect(Outcome::Arrested, None), &arrested));
        assert!(!verdict(&expect(Outcome::Completes, None), &arrested));
    }
}

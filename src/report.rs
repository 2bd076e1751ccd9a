//! Comparison reports and CI gates between two result directories of the same case
//! (e.g. `native-dem` against `liggghts`, or against a stored reference in `reference/`).

use crate::analysis::compare::{
    difference_in_stderr, max_abs_difference, rate_within, relative_l2,
};
use crate::analysis::discharge::power_law_exponent;
use crate::case::GateSection;
use crate::output::{svg, write_atomic};
use crate::page::{Cell, Page, Table};
use crate::result::{Quantity, Summary};
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// One backend's result, as read back from its directory.
#[derive(Clone, Debug)]
pub struct BackendResult {
    pub dir: PathBuf,
    pub summary: Summary,
    /// Outlet profile: x (d), v_z (sqrt(g d)).
    pub profile: (Vec<f64>, Vec<f64>),
    /// Midplane speed per bin (row-major), NaN where empty.
    pub midplane_speed: Vec<f64>,
    /// Discharge curve: time, mass fraction.
    pub discharge: (Vec<f64>, Vec<f64>),
    /// Midplane stress of continuum results (`midplane_stress.csv`): bin centres x, z (d)
    /// and σ_xx, σ_yy, σ_zz, σ_xy, σ_xz, σ_yz (Pa) per bin.
    pub stress: Option<MidplaneStress>,
}

/// The midplane stress tensor on the comparison grid.
#[derive(Clone, Debug)]
pub struct MidplaneStress {
    pub x: Vec<f64>,
    pub z: Vec<f64>,
    pub sigma: Vec<[f64; 6]>,
    /// The standard error of each component (DEM results: batch means), where written.
    pub stderr: Option<Vec<[f64; 6]>>,
}

pub(crate) fn read_stress(dir: &Path) -> Result<Option<MidplaneStress>> {
    let p = dir.join("midplane_stress.csv");
    if !p.is_file() {
        return Ok(None);
    }
    let columns: Vec<&str> = ["x_d", "z_d"]
        .into_iter()
        .chain(crate::result::SIGMA_COLUMNS)
        .collect();
    let c = read_csv_columns(&p, &columns)?;
    let sigma = (0..c[0].len())
        .map(|i| [c[2][i], c[3][i], c[4][i], c[5][i], c[6][i], c[7][i]])
        .collect();
    let names: Vec<String> = crate::result::SIGMA_COLUMNS
        .iter()
        .map(|n| format!("{n}_stderr"))
        .collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let stderr = read_csv_columns(&p, &names).ok().map(|e| {
        (0..c[0].len())
            .map(|i| std::array::from_fn(|k| e[k][i]))
            .collect()
    });
    Ok(Some(MidplaneStress {
        x: c[0].clone(),
        z: c[1].clone(),
        sigma,
        stderr,
    }))
}

/// Where both stress fields carry standard errors: the fraction of (bin, component) values
/// whose difference is within 3 combined standard errors, and the median |difference| in
/// combined standard errors (a Gaussian's is 0.67), over the values with finite errors.
pub(crate) fn stress_agreement(
    a: &MidplaneStress,
    b: &MidplaneStress,
) -> Option<(f64, f64, usize)> {
    let (ea, eb) = (a.stderr.as_ref()?, b.stderr.as_ref()?);
    let mut z: Vec<f64> = Vec::new();
    for (((sa, sb), ea), eb) in a.sigma.iter().zip(&b.sigma).zip(ea).zip(eb) {
        for k in 0..6 {
            let se = ea[k].hypot(eb[k]);
            let d = sa[k] - sb[k];
            if se > 0.0 && se.is_finite() && d.is_finite() {
                z.push((d / se).abs());
            }
        }
    }
    if z.is_empty() {
        return None;
    }
    z.sort_by(f64::total_cmp);
    let within = z.iter().filter(|v| **v < 3.0).count() as f64 / z.len() as f64;
    Some((within, median_of_sorted(&z), z.len()))
}

/// The eq 28 map of `a` against `b` and `b`'s stress (for the bin positions), when both
/// results carry a midplane stress on the same grid.
fn stress_errors<'a>(
    a: &BackendResult,
    b: &'a BackendResult,
) -> Option<(Vec<f64>, &'a MidplaneStress)> {
    match (&a.stress, &b.stress) {
        (Some(sa), Some(sb)) if sa.sigma.len() == sb.sigma.len() => {
            Some((stress_error_map(sa, sb), sb))
        }
        _ => None,
    }
}

/// ‖σ‖₂² (Frobenius) of a symmetric tensor stored as xx, yy, zz, xy, xz, yz.
fn frobenius2(s: &[f64; 6]) -> f64 {
    s[0] * s[0] + s[1] * s[1] + s[2] * s[2] + 2.0 * (s[3] * s[3] + s[4] * s[4] + s[5] * s[5])
}

/// The paper's eq 28 per bin: ‖σ_a − σ_b‖₂ / ‖σ_b‖₂ with the Frobenius norm of the
/// symmetric tensor (off-diagonal components counted twice); NaN where either side has no
/// solids or σ_b vanishes.
pub fn stress_error_map(a: &MidplaneStress, b: &MidplaneStress) -> Vec<f64> {
    a.sigma
        .iter()
        .zip(&b.sigma)
        .map(|(sa, sb)| {
            let diff: [f64; 6] = std::array::from_fn(|k| sa[k] - sb[k]);
            let nb = frobenius2(sb);
            let e = (frobenius2(&diff) / nb).sqrt();
            if nb > 0.0 && e.is_finite() {
                e
            } else {
                f64::NAN
            }
        })
        .collect()
}

/// Summary statistics of an eq 28 map `e` of `a` against `b` over the bins where it is
/// defined (None when it is defined nowhere).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ErrorStatistics {
    pub bins: usize,
    pub max: f64,
    /// Bin centre (x, z in d) of the first bin with the largest error.
    pub max_at: [f64; 2],
    pub mean: f64,
    pub median: f64,
    pub field: Option<f64>,
}

pub(crate) fn error_statistics(
    a: &MidplaneStress,
    b: &MidplaneStress,
    e: &[f64],
) -> Option<ErrorStatistics> {
    let finite: Vec<(usize, f64)> = e
        .iter()
        .copied()
        .enumerate()
        .filter(|(_, v)| v.is_finite())
        .collect();
    let (imax, max) = finite
        .iter()
        .copied()
        .reduce(|best, p| if p.1 > best.1 { p } else { best })?;
    let mut sorted: Vec<f64> = finite.iter().map(|p| p.1).collect();
    sorted.sort_by(f64::total_cmp);
    Some(ErrorStatistics {
        bins: finite.len(),
        max,
        max_at: [b.x[imax], b.z[imax]],
        mean: sorted.iter().sum::<f64>() / sorted.len() as f64,
        median: median_of_sorted(&sorted),
        field: field_stress_error(a, b, e),
    })
}

pub(crate) fn median_of_sorted(v: &[f64]) -> f64 {
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Eq 28 with the norms summed over every bin where the per-bin error `e` is defined.
pub(crate) fn field_stress_error(a: &MidplaneStress, b: &MidplaneStress, e: &[f64]) -> Option<f64> {
    let (mut num, mut den) = (0.0, 0.0);
    for ((sa, sb), ek) in a.sigma.iter().zip(&b.sigma).zip(e) {
        if ek.is_finite() {
            num += frobenius2(&std::array::from_fn(|k| sa[k] - sb[k]));
            den += frobenius2(sb);
        }
    }
    (den > 0.0).then(|| (num / den).sqrt())
}

pub(crate) fn read_csv_columns(path: &Path, cols: &[&str]) -> Result<Vec<Vec<f64>>> {
    let mut rdr =
        csv::Reader::from_path(path).with_context(|| format!("reading {}", path.display()))?;
    let headers = rdr.headers()?.clone();
    let idx: Vec<usize> = cols
        .iter()
        .map(|c| {
            headers
                .iter()
                .position(|h| h == *c)
                .with_context(|| format!("{}: no column `{c}`", path.display()))
        })
        .collect::<Result<_>>()?;
    let mut out = vec![Vec::new(); cols.len()];
    for (row, rec) in rdr.records().enumerate() {
        let rec = rec.with_context(|| format!("{}: row {}", path.display(), row + 2))?;
        for (k, &i) in idx.iter().enumerate() {
            let v = rec.get(i).unwrap_or("NaN").trim();
            out[k].push(v.parse::<f64>().unwrap_or(f64::NAN));
        }
    }
    Ok(out)
}

/// Reads `summary.json`, `outlet_profile.csv`, `midplane_velocity.csv` and `discharge.csv`.
pub fn load_result(dir: &Path) -> Result<BackendResult> {
    let summary = Summary::read(dir)?;
    let p = read_csv_columns(&dir.join("outlet_profile.csv"), &["x_d", "vz"])?;
    let m = read_csv_columns(&dir.join("midplane_velocity.csv"), &["speed"])?;
    let d = read_csv_columns(
        &dir.join("discharge.csv"),
        &["time_sqrt_d_g", "discharged_mass_fraction"],
    )?;
    let mut p = p.into_iter();
    let mut d = d.into_iter();
    let stress = read_stress(dir)?;
    Ok(BackendResult {
        stress,
        dir: dir.to_path_buf(),
        summary,
        profile: (p.next().unwrap_or_default(), p.next().unwrap_or_default()),
        midplane_speed: m.into_iter().next().unwrap_or_default(),
        discharge: (d.next().unwrap_or_default(), d.next().unwrap_or_default()),
    })
}

/// A measured value of a comparison, written to JSON as `{value, stderr, unit}`.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Measured {
    pub value: f64,
    pub stderr: f64,
    pub unit: &'static str,
}

impl Measured {
    fn of(q: &Quantity, unit: &'static str) -> Measured {
        Measured {
            value: q.value,
            stderr: q.stderr.unwrap_or(f64::NAN),
            unit,
        }
    }
}

/// The comparison of backend `a` against reference `b`.
#[derive(Clone, Debug, Serialize)]
pub struct Comparison {
    pub case: String,
    pub a: String,
    pub b: String,
    /// Rates with their standard errors, particles/sqrt(d/g) and g/s.
    pub rate_a: Measured,
    pub rate_b: Measured,
    pub rate_a_si: Measured,
    pub rate_b_si: Measured,
    pub rate_difference: f64,
    pub rate_relative_difference: f64,
    /// (a − b) / combined standard error.
    pub rate_difference_in_stderr: f64,
    /// ‖v_z,a − v_z,b‖₂ / ‖v_z,b‖₂ of the outlet profiles.
    pub profile_relative_l2: Option<f64>,
    /// max |‖v‖_a − ‖v‖_b| over midplane bins, sqrt(g d).
    pub midplane_speed_max_abs_difference: Option<f64>,
    /// Particle-steps per second, a / b (same case; see each summary for cores).
    pub speed_ratio: f64,
    /// Wall seconds per simulated second, b / a (> 1: a is faster; continuum backends).
    pub wall_per_simulated_ratio: Option<f64>,
    /// Eq 28 stress error over the midplane bins where both have solids: max and mean.
    pub stress_error_max: Option<f64>,
    pub stress_error_mean: Option<f64>,
    /// Bin (x, z in d) of the largest stress error.
    pub stress_error_max_at: Option<[f64; 2]>,
    /// The median of the per-bin eq 28 errors (robust to the near-zero stresses at the free
    /// surface, where the per-bin ratio is dominated by noise).
    pub stress_error_median: Option<f64>,
    /// Eq 28 over the whole field: sqrt(Σ‖σ_a − σ_b‖² / Σ‖σ_b‖²) over the same bins.
    pub stress_error_field: Option<f64>,
    /// Both with standard errors: the fraction of (bin, component) differences within 3
    /// combined standard errors, the median |difference| in them, and how many values.
    pub stress_within_3_stderr: Option<f64>,
    pub stress_median_abs_z: Option<f64>,
    pub stress_values_with_stderr: Option<usize>,
    pub threads_a: f64,
    pub threads_b: f64,
}

pub fn compare(a: &BackendResult, b: &BackendResult) -> Comparison {
    let (ra, sa) = (
        a.summary.discharge_rate.value,
        a.summary.discharge_rate.stderr.unwrap_or(f64::NAN),
    );
    let (rb, sb) = (
        b.summary.discharge_rate.value,
        b.summary.discharge_rate.stderr.unwrap_or(f64::NAN),
    );
    let wa = a
        .summary
        .wall_seconds_per_simulated_second()
        .unwrap_or(f64::NAN);
    let wb = b
        .summary
        .wall_seconds_per_simulated_second()
        .unwrap_or(f64::NAN);
    let agreement = match (&a.stress, &b.stress) {
        (Some(sa), Some(sb)) if sa.sigma.len() == sb.sigma.len() => stress_agreement(sa, sb),
        _ => None,
    };
    let stats = match (&a.stress, stress_errors(a, b)) {
        (Some(sa), Some((e, sb))) => error_statistics(sa, sb, &e),
        _ => None,
    };
    Comparison {
        wall_per_simulated_ratio: (wa.is_finite() && wb.is_finite()).then_some(wb / wa),
        stress_error_max: stats.map(|s| s.max),
        stress_error_mean: stats.map(|s| s.mean),
        stress_error_max_at: stats.map(|s| s.max_at),
        stress_error_median: stats.map(|s| s.median),
        stress_error_field: stats.and_then(|s| s.field),
        stress_within_3_stderr: agreement.map(|g| g.0),
        stress_median_abs_z: agreement.map(|g| g.1),
        stress_values_with_stderr: agreement.map(|g| g.2),
        case: a.summary.case.clone(),
        a: a.summary.backend.clone(),
        b: b.summary.backend.clone(),
        rate_a: Measured::of(&a.summary.discharge_rate, "particles/sqrt(d/g)"),
        rate_b: Measured::of(&b.summary.discharge_rate, "particles/sqrt(d/g)"),
        rate_a_si: Measured::of(&a.summary.discharge_rate_si, "g/s"),
        rate_b_si: Measured::of(&b.summary.discharge_rate_si, "g/s"),
        rate_difference: ra - rb,
        rate_relative_difference: (ra - rb) / rb,
        rate_difference_in_stderr: difference_in_stderr(ra, sa, rb, sb),
        profile_relative_l2: relative_l2(&a.profile.1, &b.profile.1),
        midplane_speed_max_abs_difference: max_abs_difference(&a.midplane_speed, &b.midplane_speed),
        speed_ratio: a.summary.particle_steps_per_second().unwrap_or(f64::NAN)
            / b.summary.particle_steps_per_second().unwrap_or(f64::NAN),
        threads_a: a.summary.threads as f64,
        threads_b: b.summary.threads as f64,
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or("n/a".into(), |x| format!("{x:.4}"))
}

/// The file stem of a comparison of result `a` with result `b` (their labels: a backend
/// name, or `<case>-<backend>` for a result of another case).
pub fn comparison_stem(a: &str, b: &str) -> String {
    format!("comparison-{a}-vs-{b}")
}

/// Writes `comparison-<a>-vs-<b>.{md,json,svg}` into `dir`.
pub fn write_comparison(
    dir: &Path,
    c: &Comparison,
    a: &BackendResult,
    b: &BackendResult,
) -> Result<PathBuf> {
    let stem = comparison_stem(&c.a, &c.b);
    let table = comparison_table(c, a, b);
    let mut notes = String::new();
    for (name, r) in [(&c.a, a), (&c.b, b)] {
        if let Some(m) = r.summary.model() {
            notes.push_str(&format!("\n{name} ran: {m}."));
        }
    }
    notes.push_str(&format!(
        "\n\nResults: `{}` and `{}`. Both went through the same analysis code (silo-verify's observables).\n",
        a.dir.display(),
        b.dir.display()
    ));
    let md = format!(
        "# {}: {} vs {}\n\n{}{notes}",
        c.case,
        c.a,
        c.b,
        table.markdown()
    );
    write_atomic(&dir.join(format!("{stem}.md")), md.as_bytes())?;
    write_atomic(
        &dir.join(format!("{stem}.json")),
        serde_json::to_string_pretty(c)?.as_bytes(),
    )?;
    // both backends on one chart: a solid, b dashed
    let chart = |name: &str,
                 what: &str,
                 xlabel: &str,
                 ylabel: &str,
                 pa: &(Vec<f64>, Vec<f64>),
                 pb: &(Vec<f64>, Vec<f64>)| {
        let svg = svg::line_chart(
            &format!("{}: {what}, {} vs {}", c.case, c.a, c.b),
            xlabel,
            ylabel,
            &[
                svg::Series {
                    label: &c.a,
                    x: &pa.0,
                    y: &pa.1,
                    dashed: false,
                    err: &[],
                },
                svg::Series {
                    label: &c.b,
                    x: &pb.0,
                    y: &pb.1,
                    dashed: true,
                    err: &[],
                },
            ],
        );
        write_atomic(&dir.join(format!("{stem}-{name}.svg")), svg.as_bytes())
    };
    chart(
        "discharge",
        "discharged mass",
        "t / sqrt(d/g)",
        "m_d / m_0",
        &a.discharge,
        &b.discharge,
    )?;
    chart(
        "profile",
        "outlet v_z",
        "x / d",
        "v_z / sqrt(g d)",
        &a.profile,
        &b.profile,
    )?;
    if let Some((e, sb)) = stress_errors(a, b) {
        write_stress_error(dir, &stem, c, &e, sb)?;
    }
    write_speed_maps(dir, &stem, c, a, b)?;
    let mut page = Page::new(
        &format!("{}: {} vs {}", c.case, c.a, c.b),
        "Both results went through the same analysis code (silo-verify's observables).",
    );
    page.table(table);
    for (name, r) in [(&c.a, a), (&c.b, b)] {
        if let Some(m) = r.summary.model() {
            page.provenance(&format!("{name} model"), m);
        }
        page.provenance(&format!("{name} result"), r.dir.display().to_string());
    }
    page.figures_from(dir, &stem)?.links_from(dir, &stem)?;
    page.write(&dir.join(format!("{stem}.html")))?;
    print!("{md}");
    Ok(dir.join(format!("{stem}.md")))
}

/// The rows of a comparison, for its Markdown and its page alike.
fn comparison_table(c: &Comparison, a: &BackendResult, b: &BackendResult) -> Table {
    let mut t = Table::new(
        "comparison",
        "Comparison",
        &["quantity", &c.a, &c.b, "difference"],
    );
    let mut row = |q: &str, va: String, vb: String, d: String| {
        t.rows.push(vec![
            Cell::text(q),
            Cell::num(va),
            Cell::num(vb),
            Cell::text(d),
        ]);
    };
    row(
        "discharge rate (particles/sqrt(d/g))",
        format!("{:.3} ± {:.3}", c.rate_a.value, c.rate_a.stderr),
        format!("{:.3} ± {:.3}", c.rate_b.value, c.rate_b.stderr),
        format!(
            "{:+.3} ({:+.1} %, {:+.2} combined standard errors)",
            c.rate_difference,
            100.0 * c.rate_relative_difference,
            c.rate_difference_in_stderr
        ),
    );
    row(
        "discharge rate (g/s)",
        format!("{:.3} ± {:.3}", c.rate_a_si.value, c.rate_a_si.stderr),
        format!("{:.3} ± {:.3}", c.rate_b_si.value, c.rate_b_si.stderr),
        String::new(),
    );
    row(
        "outlet profile v_z, relative L2",
        String::new(),
        String::new(),
        opt(c.profile_relative_l2),
    );
    row(
        "midplane speed, max abs difference (sqrt(g d))",
        String::new(),
        String::new(),
        opt(c.midplane_speed_max_abs_difference),
    );
    let (psa, psb) = (
        a.summary.particle_steps_per_second().unwrap_or(f64::NAN),
        b.summary.particle_steps_per_second().unwrap_or(f64::NAN),
    );
    // a continuum result has no particle-steps: the row (and its ratio) needs both
    if psa.is_finite() && psb.is_finite() {
        row(
            "particle-steps/s",
            format!("{psa:.3e} ({})", counted(c.threads_a, "thread")),
            format!("{psb:.3e} ({})", counted(c.threads_b, "thread")),
            format!("ratio {:.2}", c.speed_ratio),
        );
    }
    if let Some(r) = c.wall_per_simulated_ratio {
        row(
            "wall s per simulated s",
            format!(
                "{:.1} ({})",
                a.summary
                    .wall_seconds_per_simulated_second()
                    .unwrap_or(f64::NAN),
                counted(c.threads_a, "core")
            ),
            format!(
                "{:.1} ({})",
                b.summary
                    .wall_seconds_per_simulated_second()
                    .unwrap_or(f64::NAN),
                counted(c.threads_b, "core")
            ),
            format!("{} is {r:.2} x as fast", c.a),
        );
    }
    if let Some(e) = c.stress_error_max {
        row(
            "midplane stress error, eq 28",
            String::new(),
            String::new(),
            format!(
                "max {e:.3}{}, mean {}, median {} over bins with solids; whole field {}",
                c.stress_error_max_at.map_or(String::new(), |p| format!(
                    " at x = {} d, z = {} d",
                    p[0], p[1]
                )),
                opt(c.stress_error_mean),
                opt(c.stress_error_median),
                opt(c.stress_error_field),
            ),
        );
        if let (Some(w), Some(z), Some(n)) = (
            c.stress_within_3_stderr,
            c.stress_median_abs_z,
            c.stress_values_with_stderr,
        ) {
            row(
                "midplane stress, statistical agreement",
                String::new(),
                String::new(),
                format!(
                    "{:.1} % of {n} (bin, component) differences within 3 combined standard errors; median {z:.2} (Gaussian: 0.67)",
                    100.0 * w
                ),
            );
        }
    }
    t
}

/// The midplane speed of both results side by side on one colour scale, and their
/// difference a − b in blue – white – red on a symmetric scale
/// (`<stem>-speed-{a,b,difference}.svg`), where both
/// have the same midplane grid.
fn write_speed_maps(
    dir: &Path,
    stem: &str,
    c: &Comparison,
    a: &BackendResult,
    b: &BackendResult,
) -> Result<()> {
    let grid = |r: &BackendResult| {
        read_csv_columns(&r.dir.join("midplane_velocity.csv"), &["x_d", "z_d"]).ok()
    };
    let (Some(ga), Some(gb)) = (grid(a), grid(b)) else {
        return Ok(());
    };
    if ga != gb || a.midplane_speed.len() != ga[0].len() || b.midplane_speed.len() != ga[0].len() {
        return Ok(());
    }
    let top = a
        .midplane_speed
        .iter()
        .chain(&b.midplane_speed)
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    for (tag, name, r) in [("a", &c.a, a), ("b", &c.b, b)] {
        if let Some(svg) = svg::heat_map_of_bins_on(
            &format!("{}: midplane |v|, {name}", c.case),
            "|v| / sqrt(g d)",
            &ga[0],
            &ga[1],
            &r.midplane_speed,
            Some((0.0, top.max(1e-12))),
        ) {
            write_atomic(&dir.join(format!("{stem}-speed-{tag}.svg")), svg.as_bytes())?;
        }
    }
    let diff: Vec<f64> = a
        .midplane_speed
        .iter()
        .zip(&b.midplane_speed)
        .map(|(x, y)| x - y)
        .collect();
    if let Some(svg) = svg::heat_map_of_differences(
        &format!("{}: midplane |v|, {} − {}", c.case, c.a, c.b),
        "difference / sqrt(g d)",
        &ga[0],
        &ga[1],
        &diff,
    ) {
        write_atomic(
            &dir.join(format!("{stem}-speed-difference.svg")),
            svg.as_bytes(),
        )?;
    }
    Ok(())
}

/// The eq 28 error map as CSV and SVG heat map (`<stem>-stress-error.*`).
fn write_stress_error(
    dir: &Path,
    stem: &str,
    c: &Comparison,
    e: &[f64],
    sb: &MidplaneStress,
) -> Result<()> {
    write_error_map(
        dir,
        stem,
        &format!("{}: stress error (eq 28), {} vs {}", c.case, c.a, c.b),
        e,
        sb,
    )
}

/// An eq 28 error map on `sb`'s bins as `<stem>-stress-error.csv` and `.svg`.
pub(crate) fn write_error_map(
    dir: &Path,
    stem: &str,
    title: &str,
    e: &[f64],
    sb: &MidplaneStress,
) -> Result<()> {
    let mut csv = String::from("x_d,z_d,stress_error\n");
    for ((x, z), v) in sb.x.iter().zip(&sb.z).zip(e) {
        csv.push_str(&format!("{x},{z},{v}\n"));
    }
    write_atomic(
        &dir.join(format!("{stem}-stress-error.csv")),
        csv.as_bytes(),
    )?;
    if let Some(svg) = svg::heat_map_of_bins(title, "relative error", &sb.x, &sb.z, e) {
        write_atomic(
            &dir.join(format!("{stem}-stress-error.svg")),
            svg.as_bytes(),
        )?;
    }
    Ok(())
}

/// One gated quantity.
#[derive(Clone, Debug, Serialize)]
pub struct GateCheck {
    pub quantity: String,
    pub value: f64,
    pub allowed: f64,
    pub pass: bool,
}

/// Checks `a` against the reference `b` with the gate's tolerances; with a recorded
/// `known_gap`, checks that the gap has not moved.
pub fn gate_checks(c: &Comparison, g: &GateSection) -> Vec<GateCheck> {
    if let Some(k) = &g.known_gap {
        return known_gap_checks(c, g, k);
    }
    let sigma = (c.rate_a.stderr.powi(2) + c.rate_b.stderr.powi(2)).sqrt();
    let allowed = (g.rate_sigma * sigma).max(g.rate_rel_floor * c.rate_b.value.abs());
    let mut v = vec![GateCheck {
        quantity: format!("discharge rate |{} - {}| (particles/sqrt(d/g))", c.a, c.b),
        value: c.rate_difference.abs(),
        allowed,
        pass: rate_within(
            c.rate_a.value,
            c.rate_a.stderr,
            c.rate_b.value,
            c.rate_b.stderr,
            g.rate_sigma,
            g.rate_rel_floor,
        ),
    }];
    if let Some(tol) = g.profile_l2 {
        let l2 = c.profile_relative_l2.unwrap_or(f64::INFINITY);
        v.push(GateCheck {
            quantity: "outlet profile relative L2".into(),
            value: l2,
            allowed: tol,
            pass: l2 <= tol,
        });
    }
    v
}

fn known_gap_checks(c: &Comparison, g: &GateSection, k: &crate::case::KnownGap) -> Vec<GateCheck> {
    // the relative difference's standard error from both rates' errors
    let (a, sa, b, sb) = (
        c.rate_a.value,
        c.rate_a.stderr,
        c.rate_b.value,
        c.rate_b.stderr,
    );
    let sigma_rel = (a / b) * ((sa / a).powi(2) + (sb / b).powi(2)).sqrt();
    let allowed = (g.rate_sigma * sigma_rel).max(g.rate_rel_floor);
    let moved = (c.rate_relative_difference - k.rate_relative_difference).abs();
    let l2 = c.profile_relative_l2.unwrap_or(f64::INFINITY);
    let l2_moved = (l2 - k.profile_l2).abs();
    vec![
        GateCheck {
            quantity: format!(
                "change of the recorded rate gap ({} - {}) / {} = {:+.3} (now {:+.3})",
                c.a, c.b, c.b, k.rate_relative_difference, c.rate_relative_difference
            ),
            value: moved,
            allowed,
            pass: moved <= allowed,
        },
        GateCheck {
            quantity: format!(
                "change of the recorded outlet profile L2 difference {:.3} (now {:.3})",
                k.profile_l2, l2
            ),
            value: l2_moved,
            allowed: k.profile_l2_tolerance,
            pass: l2_moved <= k.profile_l2_tolerance,
        },
    ]
}

/// Several runs of one case (different fill seeds) pooled into one result: the mean rate,
/// with the larger of two standard errors — the runs' own errors combined,
/// √(Σ se_i²)/n, and the scatter between runs, sd/√n (packing-to-packing variation that a
/// single run's batch-means error cannot see); the mean outlet profile and midplane speed;
/// the first run's discharge curve and other keys.
pub fn pool(results: &[BackendResult]) -> Result<BackendResult> {
    let first = results.first().context("no results to pool")?;
    if results.len() == 1 {
        return Ok(first.clone());
    }
    let n = results.len() as f64;
    let pooled_quantity = |get: &dyn Fn(&Summary) -> &Quantity| {
        let v: Vec<f64> = results.iter().map(|r| get(&r.summary).value).collect();
        let se: Vec<f64> = results
            .iter()
            .map(|r| get(&r.summary).stderr.unwrap_or(f64::NAN))
            .collect();
        let mean = v.iter().sum::<f64>() / n;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let combined = se.iter().map(|s| s * s).sum::<f64>().sqrt() / n;
        (mean, combined.max(sd / n.sqrt()))
    };
    let mean_of = |get: &dyn Fn(&BackendResult) -> &Vec<f64>| -> Vec<f64> {
        let len = get(first).len();
        (0..len)
            .map(|i| {
                results
                    .iter()
                    .map(|r| get(r).get(i).copied().unwrap_or(f64::NAN))
                    .sum::<f64>()
                    / n
            })
            .collect()
    };
    let mut pooled = first.clone();
    let (m, se) = pooled_quantity(&|s| &s.discharge_rate);
    pooled.summary.discharge_rate.value = m;
    pooled.summary.discharge_rate.stderr = Some(se);
    let (m, se) = pooled_quantity(&|s| &s.discharge_rate_si);
    pooled.summary.discharge_rate_si.value = m;
    pooled.summary.discharge_rate_si.stderr = Some(se);
    pooled.summary.pooled_runs = results
        .iter()
        .map(|r| r.dir.display().to_string())
        .collect();
    pooled.profile.1 = mean_of(&|r| &r.profile.1);
    pooled.midplane_speed = mean_of(&|r| &r.midplane_speed);
    Ok(pooled)
}

/// The reference directories of a gate: `reference`, then `<reference>-seed<s>` per extra
/// seed.
pub fn reference_dirs(g: &GateSection) -> Vec<PathBuf> {
    std::iter::once(g.reference.clone())
        .chain(g.seeds.iter().map(|s| format!("{}-seed{s}", g.reference)))
        .map(|r| reference_path(&r))
        .collect()
}

/// A stored reference's directory: relative to the working directory when it is there,
/// else relative to the source tree silo-verify was built from (so `gate ci` works from
/// any directory of a checkout and from an installed binary beside its checkout).
pub fn reference_path(reference: &str) -> PathBuf {
    let here = PathBuf::from(reference);
    if here.exists() || here.is_absolute() {
        return here;
    }
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join(reference);
    if built.exists() { built } else { here }
}

/// Loads a gate's reference directory, with an error that says how to regenerate it.
pub fn load_reference(g: &GateSection, case_source: &str) -> Result<BackendResult> {
    let mut all = Vec::new();
    for dir in reference_dirs(g) {
        if !dir.join("summary.json").is_file() {
            bail!(
                "{case_source}: key `gate.reference`/`gate.seeds`: {} holds no summary.json (looked in the working directory and in {}); run from a checkout of silo-verify, or regenerate it with the command in {}",
                dir.display(),
                env!("CARGO_MANIFEST_DIR"),
                reference_path(&g.reference).join("README.md").display()
            );
        }
        all.push(load_result(&dir)?);
    }
    pool(&all)
}

/// A run of a suite that failed: which case, on which backend (none: the case did not
/// load), and the error.
#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct SuiteFailure {
    pub case: String,
    pub backend: Option<String>,
    pub error: String,
}

impl SuiteFailure {
    pub fn new(
        case: &str,
        backend: Option<crate::backend::Backend>,
        e: &anyhow::Error,
    ) -> SuiteFailure {
        SuiteFailure {
            case: case.into(),
            backend: backend.map(|b| b.name().into()),
            error: format!("{e:#}"),
        }
    }
}

/// `OUT/suite-<name>.md` and `.json`: a table of the suite's rates, plus the power-law
/// exponent of rate against orifice size when the suite varies it (read from the cases).
/// Returns the Markdown.
pub fn write_suite_report(
    out: &Path,
    name: &str,
    rows: &[Summary],
    failures: &[SuiteFailure],
) -> Result<String> {
    let mut table = Table::new(
        "suite",
        &format!("Suite {name}"),
        &[
            "case",
            "rate (particles/sqrt(d/g))",
            "rate (g/s)",
            "Beverloo (g/s)",
            "nu0",
        ],
    );
    let mut orifice = Vec::new();
    let mut effective = Vec::new();
    let mut rates = Vec::new();
    let mut case_files = Vec::new();
    for s in rows {
        let (r, r_si) = (&s.discharge_rate, &s.discharge_rate_si);
        table.rows.push(vec![
            result_link(out, s),
            Cell::num(format!(
                "{:.3} ± {:.3}",
                r.value,
                r.stderr.unwrap_or(f64::NAN)
            )),
            Cell::num(format!(
                "{:.3} ± {:.3}",
                r_si.value,
                r_si.stderr.unwrap_or(f64::NAN)
            )),
            Cell::num(format!("{:.3}", s.beverloo_si.value)),
            Cell::num(format!("{:.3}", s.solid_fraction_initial)),
        ]);
        let case = crate::case::load_any_case(&s.case).ok();
        case_files.push(case.as_ref().map(case_parameters).unwrap_or_default());
        if let Some(crate::case::AnyCase::Dem(c)) = &case
            && let Some(silo) = &c.file.silo
        {
            orifice.push(silo.orifice_size);
            effective.push(silo.orifice_size - c.file.beverloo.k * c.file.particle().diameter);
            rates.push(r.value);
        }
    }
    let mut md = format!("# Suite `{name}`\n\n{}", table.markdown());
    let mut notes = Vec::new();
    let mut extra = serde_json::Map::new();
    if let (Some(first), Some(last)) = (rates.first(), rates.last()) {
        let change = (last - first) / first;
        notes.push(format!(
            "Rate change from the first to the last case: {:+.1} %",
            100.0 * change
        ));
        extra.insert(
            "relative_change_first_to_last".into(),
            serde_json::json!(change),
        );
    }
    let distinct = orifice.windows(2).any(|w| w[0] != w[1]);
    if distinct && let Some((b, se)) = power_law_exponent(&orifice, &rates) {
        notes.push(format!(
            "Fitted exponent of rate against D: {b:.2} ± {se:.2} (paper Figure 5a: 2.4)"
        ));
        extra.insert(
            "orifice_exponent".into(),
            serde_json::json!({"value": b, "stderr": se}),
        );
        if let Some((b, se)) = power_law_exponent(&effective, &rates) {
            notes.push(format!(
                "Fitted exponent of rate against D - k d (Beverloo's form, k from the case): {b:.2} ± {se:.2} (Beverloo: 2.5)"
            ));
            extra.insert(
                "orifice_exponent_beverloo_form".into(),
                serde_json::json!({"value": b, "stderr": se}),
            );
        }
    }
    md += &notes.iter().map(|n| format!("\n{n}\n")).collect::<String>();
    let mut failed = Table::new("failures", "Failed runs", &["case", "backend", "error"]);
    for f in failures {
        failed.rows.push(vec![
            Cell::text(&f.case),
            Cell::text(f.backend.as_deref().unwrap_or("-")),
            Cell::status(false, f.error.replace('\n', " ")),
        ]);
    }
    if !failures.is_empty() {
        md += &format!("\n## Failed runs\n\n{}", failed.markdown());
    }
    let json =
        serde_json::json!({"suite": name, "runs": rows, "failures": failures, "derived": extra});
    write_atomic(
        &out.join(format!("suite-{name}.json")),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    write_atomic(&out.join(format!("suite-{name}.md")), md.as_bytes())?;
    let varied = varied_parameter(&case_files);
    if let Some((key, x)) = &varied {
        let y: Vec<f64> = rows.iter().map(|s| s.discharge_rate_si.value).collect();
        let e: Vec<f64> = rows
            .iter()
            .map(|s| s.discharge_rate_si.stderr.unwrap_or(f64::NAN))
            .collect();
        let bev: Vec<f64> = rows.iter().map(|s| s.beverloo_si.value).collect();
        let mut series = vec![
            svg::Series {
                label: "this run (± 1 stderr)",
                x,
                y: &y,
                dashed: false,
                err: &e,
            },
            svg::Series {
                label: "Beverloo (eq 27)",
                x,
                y: &bev,
                dashed: true,
                err: &[],
            },
        ];
        let paper = paper_trend(key, x, &y);
        if let Some((label, px, py)) = &paper {
            series.push(svg::Series {
                label,
                x: px,
                y: py,
                dashed: true,
                err: &[],
            });
            notes.push(format!(
                "{label}: the paper's published trend, drawn through this suite's own point (the paper states the trend, not the absolute values of these runs)."
            ));
        }
        let svg = svg::line_chart(
            &format!("suite {name}: discharge rate against {key}"),
            key,
            "discharge rate, g/s",
            &series,
        );
        write_atomic(&out.join(format!("suite-{name}-trend.svg")), svg.as_bytes())?;
        notes.push(format!(
            "x axis: `{key}`, the one parameter the suite's cases vary (read from the cases)."
        ));
    }
    let mut page = Page::new(&format!("Suite {name}"), &format!("{} runs", rows.len()));
    page.table(table);
    for n in &notes {
        page.note(n);
    }
    if !failures.is_empty() {
        page.table(failed);
    }
    page.figures_from(out, &format!("suite-{name}"))?
        .links_from(out, &format!("suite-{name}"))?;
    page.write(&out.join(format!("suite-{name}.html")))?;
    Ok(md)
}

/// Rewrites the pages of every stored suite report (`suite-<name>.json`) in `dir` and in
/// the folders directly in it, from the JSON alone (no case is run): the page, its trend
/// plot, and the Markdown.
pub fn rewrite_suite_pages(dir: &Path) -> Result<Vec<PathBuf>> {
    #[derive(serde::Deserialize)]
    struct Stored {
        suite: String,
        runs: Vec<Summary>,
        #[serde(default)]
        failures: Vec<SuiteFailure>,
    }
    let mut out = Vec::new();
    let listing = |d: &Path| -> Result<Vec<PathBuf>> {
        Ok(std::fs::read_dir(d)
            .with_context(|| format!("listing {}", d.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect())
    };
    // the directory and, for a tree of campaigns (`reference/`), each folder in it
    let mut dirs = vec![dir.to_path_buf()];
    dirs.extend(listing(dir)?.into_iter().filter(|p| p.is_dir()));
    let mut names: Vec<PathBuf> = Vec::new();
    for d in &dirs {
        names.extend(listing(d)?.into_iter().filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("suite-") && n.ends_with(".json"))
        }));
    }
    names.sort();
    for path in names {
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        let s: Stored = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a suite report", path.display()))?;
        let here = path.parent().unwrap_or(dir);
        write_suite_report(here, &s.suite, &s.runs, &s.failures)?;
        out.push(here.join(format!("suite-{}.html", s.suite)));
    }
    Ok(out)
}

/// The case's name, linked to its run page where one is beside the suite report
/// (`<case>/<backend>/` under `runs`, `<case>/` in a stored campaign).
fn result_link(out: &Path, s: &Summary) -> Cell {
    [
        format!("{}/{}/report.html", s.case, s.backend),
        format!("{}/report.html", s.case),
    ]
    .into_iter()
    .find(|rel| out.join(rel).is_file())
    .map_or_else(|| Cell::text(&s.case), |rel| Cell::link(&s.case, rel))
}

/// The paper's stated trend for a suite varying `key`, anchored at this suite's point:
/// Figure 5a, rate ∝ D^2.4 (through the first case); section 2.2 on Figure 4, the rate
/// 30 % lower at μ_p = 0.5 than at μ_p = 0.1 (straight line through the μ_p = 0.1 case).
fn paper_trend(key: &str, x: &[f64], y: &[f64]) -> Option<(String, Vec<f64>, Vec<f64>)> {
    let (lo, hi) = x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    match key {
        "silo.orifice_size" => {
            let (x0, y0) = (*x.first()?, *y.first()?);
            let px: Vec<f64> = (0..=20).map(|i| lo + (hi - lo) * i as f64 / 20.0).collect();
            let py = px.iter().map(|d| y0 * (d / x0).powf(2.4)).collect();
            Some(("paper Fig. 5a: rate ∝ D^2.4".into(), px, py))
        }
        "contact.friction" => {
            let i = x.iter().position(|&m| (m - 0.1).abs() < 1e-12)?;
            let y0 = y[i];
            let px = vec![0.1, 0.5];
            let py = vec![y0, 0.7 * y0];
            Some(("paper Fig. 4: −30 %, 0.1 to 0.5".into(), px, py))
        }
        _ => None,
    }
}

/// A case's parameters as dotted keys (`silo.orifice_size`) with their numeric values.
fn case_parameters(case: &crate::case::AnyCase) -> Vec<(String, f64)> {
    let value = match case {
        crate::case::AnyCase::Dem(c) => toml::Value::try_from(&c.file).ok(),
        crate::case::AnyCase::Tfm(c) => toml::Value::try_from(&c.file).ok(),
    };
    let mut out = Vec::new();
    fn walk(v: &toml::Value, key: String, out: &mut Vec<(String, f64)>) {
        match v {
            toml::Value::Table(t) => {
                for (k, x) in t {
                    let key = if key.is_empty() {
                        k.clone()
                    } else {
                        format!("{key}.{k}")
                    };
                    walk(x, key, out);
                }
            }
            toml::Value::Float(f) => out.push((key, *f)),
            toml::Value::Integer(i) => out.push((key, *i as f64)),
            // a numeric array (silo.width = [W, W]): its first entry stands for it
            toml::Value::Array(a) => {
                if let Some(x) = a
                    .first()
                    .and_then(|x| x.as_float().or(x.as_integer().map(|i| i as f64)))
                {
                    out.push((format!("{key}[0]"), x));
                }
            }
            _ => {}
        }
    }
    if let Some(v) = value {
        walk(&v, String::new(), &mut out);
    }
    out
}

/// The first parameter (dotted key) whose value differs between the cases of a suite and
/// is set in all of them, with its value per case; published figures (`paper.*`) and the
/// gate are not parameters.
fn varied_parameter(cases: &[Vec<(String, f64)>]) -> Option<(String, Vec<f64>)> {
    let first = cases.first()?;
    let values_of = |key: &str| -> Option<Vec<f64>> {
        let xs: Option<Vec<f64>> = cases
            .iter()
            .map(|c| c.iter().find(|(k, _)| k == key).map(|(_, v)| *v))
            .collect();
        xs.filter(|xs| xs.windows(2).any(|w| w[0] != w[1]))
    };
    // the parameters of the paper's trend figures first (a box varies width, height and
    // particle count together: the width is its name), then any other
    const PREFERRED: [&str; 5] = [
        "silo.width[0]",
        "silo.orifice_size",
        "contact.friction",
        "wall.friction",
        "contact.restitution",
    ];
    PREFERRED
        .iter()
        .find_map(|k| values_of(k).map(|xs| (k.to_string(), xs)))
        .or_else(|| {
            first
                .iter()
                .filter(|(k, _)| !k.starts_with("paper.") && !k.starts_with("gate."))
                .find_map(|(key, _)| values_of(key).map(|xs| (key.clone(), xs)))
        })
}

#[cfg(test)]
mod pool_tests {
    use super::*;

    fn test_summary(rate: f64, se: f64) -> Summary {
        let q = Quantity {
            value: rate,
            stderr: Some(se),
            unit: "particles/sqrt(d/g)".into(),
        };
        Summary {
            case: "c".into(),
            description: String::new(),
            backend: "b".into(),
            program_version: String::new(),
            case_hash: String::new(),
            case_source: String::new(),
            command: String::new(),
            discharge_rate: q.clone(),
            discharge_rate_si: q.clone(),
            beverloo: q.clone(),
            beverloo_si: q,
            rate_fit: Default::default(),
            solid_fraction_initial: 0.6,
            discharge_time: 1.0,
            discharged_fraction: 1.0,
            steps: 1,
            threads: 1,
            wall_seconds: 1.0,
            warnings: Vec::new(),
            pooled_runs: Vec::new(),
            scene: crate::result::summary::SceneSummary::Continuum(Default::default()),
        }
    }

    fn result(rate: f64, se: f64, profile: Vec<f64>) -> BackendResult {
        BackendResult {
            dir: PathBuf::from(format!("r{rate}")),
            summary: test_summary(rate, se),
            profile: (vec![0.5, 1.5], profile),
            midplane_speed: vec![1.0],
            discharge: (vec![], vec![]),
            stress: None,
        }
    }

    #[test]
    fn a_suite_trend_is_plotted_against_the_parameter_its_cases_vary() {
        let params = |names: &[&str]| -> Vec<Vec<(String, f64)>> {
            names
                .iter()
                .map(|n| case_parameters(&crate::case::load_any_case(n).unwrap()))
                .collect()
        };
        let domain = params(&[
            "silo-domain-12",
            "silo-domain-15",
            "silo-domain-16",
            "silo-domain-18",
        ]);
        assert_eq!(
            varied_parameter(&domain),
            Some(("silo.width[0]".into(), vec![12.0, 15.0, 16.0, 18.0]))
        );
        let friction = params(&[
            "silo-reduced-mu-0.10",
            "silo-reduced-mu-0.25",
            "silo-reduced-mu-0.50",
        ]);
        assert_eq!(
            varied_parameter(&friction),
            Some(("contact.friction".into(), vec![0.1, 0.25, 0.5]))
        );
        assert_eq!(
            varied_parameter(&params(&["silo-quick", "silo-quick"])),
            None
        );
    }

    #[test]
    fn stress_error_is_eq_28_with_the_symmetric_tensor_norm() {
        let st = |sigma: Vec<[f64; 6]>| MidplaneStress {
            x: vec![1.0; sigma.len()],
            z: vec![1.0; sigma.len()],
            sigma,
            stderr: None,
        };
        // b = -p I (|b|² = 3 p²); a adds a shear τ_xz (counted twice: 2 τ²)
        let b = st(vec![[-2.0, -2.0, -2.0, 0.0, 0.0, 0.0], [0.0; 6]]);
        let a = st(vec![[-2.0, -2.0, -2.0, 0.0, 1.0, 0.0], [1.0; 6]]);
        let e = stress_error_map(&a, &b);
        assert!((e[0] - (2.0f64 / 12.0).sqrt()).abs() < 1e-12, "{e:?}");
        // statistical agreement: differences of 1 and 0 against errors of 1/sqrt(2) each
        let (mut a2, mut b2) = (a.clone(), b.clone());
        a2.stderr = Some(vec![[0.5f64.sqrt(); 6]; 2]);
        b2.stderr = Some(vec![[0.5f64.sqrt(); 6]; 2]);
        a2.sigma[1] = [4.0; 6]; // every component 4 standard errors off
        let (within, median, n) = stress_agreement(&a2, &b2).unwrap();
        assert_eq!(n, 12);
        assert!(
            (within - 0.5).abs() < 1e-12 && median > 0.0,
            "{within} {median}"
        );
        assert!(
            e[1].is_nan(),
            "a vanishing reference stress has no relative error"
        );
    }

    #[test]
    fn a_known_gap_gate_fails_when_the_gap_moves_either_way() {
        let gate: GateSection = toml::from_str(
            "reference = \"r\"\n[known_gap]\nrate_relative_difference = -0.6068\nprofile_l2 = 0.5465\nprofile_l2_tolerance = 0.05\nnote = \"n\"\n",
        )
        .unwrap();
        let b = result(49.281, 1.329, vec![1.0, 2.0]);
        let check = |rate: f64, profile: Vec<f64>| {
            gate_checks(&compare(&result(rate, 0.221, profile), &b), &gate)
                .iter()
                .map(|k| k.pass)
                .collect::<Vec<_>>()
        };
        // the stored figures: passes; profile L2 of [1.5, 1.0] against [1, 2] is 0.5
        assert_eq!(check(19.376, vec![1.5, 1.0]), vec![true, true]);
        // native 30 % faster: the gap moved
        assert_eq!(check(19.376 * 1.3, vec![1.5, 1.0]), vec![false, true]);
        // the gap closed (a fix): fails too, until the gate is updated with a note
        assert_eq!(check(49.281, vec![1.0, 2.0]), vec![false, false]);
    }

    #[test]
    fn pooling_averages_and_takes_the_larger_standard_error() {
        // runs that agree: the combined per-run error, √(Σ se²)/n
        let p = pool(&[
            result(6.0, 0.3, vec![1.0, 3.0]),
            result(6.0, 0.4, vec![3.0, 5.0]),
        ])
        .unwrap();
        assert!((p.summary.discharge_rate.value - 6.0).abs() < 1e-12);
        assert!((p.summary.discharge_rate.stderr.unwrap_or(f64::NAN) - 0.25).abs() < 1e-12);
        assert_eq!(p.profile.1, vec![2.0, 4.0]);
        // runs that scatter more than their errors say: the scatter, sd/√n
        let p = pool(&[
            result(5.0, 0.1, vec![0.0; 2]),
            result(7.0, 0.1, vec![0.0; 2]),
        ])
        .unwrap();
        let sd = 2f64.sqrt();
        assert!(
            (p.summary.discharge_rate.stderr.unwrap_or(f64::NAN) - sd / 2f64.sqrt()).abs() < 1e-12
        );
    }
}

/// One row of a shear comparison: a quantity of both results with its standard errors.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ShearRow {
    pub quantity: String,
    pub a: crate::analysis::shear::Estimate,
    pub b: crate::analysis::shear::Estimate,
    /// (a − b) / |b|.
    pub relative_difference: f64,
    /// (a − b) / combined standard error.
    pub difference_in_stderr: f64,
}

/// Two shear results of one case, quantity by quantity.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ShearComparison {
    pub case: String,
    pub a: String,
    pub b: String,
    pub rows: Vec<ShearRow>,
    /// Particle-steps per second of a and of b.
    pub particle_steps_per_second_a: f64,
    pub particle_steps_per_second_b: f64,
    /// Particle-steps per second, a / b.
    pub speed_ratio: f64,
    pub threads_a: usize,
    pub threads_b: usize,
}

pub fn compare_shear(
    a: &crate::result::shear::ShearSummary,
    b: &crate::result::shear::ShearSummary,
) -> ShearComparison {
    let (x, y) = (&a.averages, &b.averages);
    let names = [
        "sigma_xx", "sigma_yy", "sigma_zz", "sigma_xy", "sigma_xz", "sigma_yz",
    ];
    let mut pairs: Vec<(String, _, _)> = vec![
        (
            "shear stress sigma_xy (m g/d^2)".into(),
            x.shear_stress,
            y.shear_stress,
        ),
        ("pressure (m g/d^2)".into(), x.pressure, y.pressure),
        ("sigma_xy / p".into(), x.stress_ratio, y.stress_ratio),
        ("granular temperature (g d)".into(), x.theta, y.theta),
        ("coordination number".into(), x.coordination, y.coordination),
    ];
    for (k, n) in names.iter().enumerate() {
        pairs.push((format!("{n} (m g/d^2)"), x.sigma[k], y.sigma[k]));
    }
    let rows = pairs
        .into_iter()
        .map(|(quantity, a, b)| ShearRow {
            quantity,
            relative_difference: (a.value - b.value) / b.value.abs(),
            difference_in_stderr: (a.value - b.value)
                / (a.stderr.powi(2) + b.stderr.powi(2)).sqrt(),
            a,
            b,
        })
        .collect();
    ShearComparison {
        case: a.case.clone(),
        a: a.backend.clone(),
        b: b.backend.clone(),
        rows,
        particle_steps_per_second_a: a.particle_steps_per_second,
        particle_steps_per_second_b: b.particle_steps_per_second,
        speed_ratio: a.particle_steps_per_second / b.particle_steps_per_second,
        threads_a: a.threads,
        threads_b: b.threads,
    }
}

/// "1 thread", "2 threads": a count with its noun in the number it takes.
fn counted(n: f64, noun: &str) -> String {
    if n == 1.0 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// [`Backend::shear_stress_source`](crate::backend::Backend::shear_stress_source) of a
/// result's backend name.
fn shear_stress_source(backend: &str) -> &'static str {
    backend
        .parse::<crate::backend::Backend>()
        .map_or("from a backend this program does not know", |b| {
            b.shear_stress_source()
        })
}

/// `comparison-<a>-vs-<b>.{md,json}` of two shear results in `dir`; returns the Markdown
/// path.
pub fn write_shear_comparison(dir: &Path, c: &ShearComparison) -> Result<PathBuf> {
    let stem = comparison_stem(&c.a, &c.b);
    let mut md = format!(
        "# {}: {} vs {} (homogeneous shear)\n\n| quantity | {} | {} | difference |\n|---|---|---|---|\n",
        c.case, c.a, c.b, c.a, c.b
    );
    let cell = |e: &crate::analysis::shear::Estimate, backend: &str| {
        if e.value.is_finite() {
            format!("{:.5} ± {:.5}", e.value, e.stderr)
        } else {
            format!("not reported by {backend}")
        }
    };
    for r in &c.rows {
        let difference = if r.relative_difference.is_finite() {
            format!(
                "{:+.2} % ({:+.2} combined standard errors)",
                100.0 * r.relative_difference,
                r.difference_in_stderr
            )
        } else {
            "not compared".to_string()
        };
        md.push_str(&format!(
            "| {} | {} | {} | {difference} |\n",
            r.quantity,
            cell(&r.a, &c.a),
            cell(&r.b, &c.b),
        ));
    }
    md.push_str(&format!(
        "| particle-steps/s | {:.3e} ({}) | {:.3e} ({}) | ratio {:.2} |\n\n\
         Both series went through the same reduction (`analysis::shear`: block means, the \
         steady-state check, ratios of means). The stress of each sample: {} {}; {} {}.\n",
        c.particle_steps_per_second_a,
        counted(c.threads_a as f64, "thread"),
        c.particle_steps_per_second_b,
        counted(c.threads_b as f64, "thread"),
        c.speed_ratio,
        c.a,
        shear_stress_source(&c.a),
        c.b,
        shear_stress_source(&c.b),
    ));
    let path = dir.join(format!("{stem}.md"));
    crate::output::write_atomic(&path, md.as_bytes())?;
    crate::output::write_atomic(
        &dir.join(format!("{stem}.json")),
        serde_json::to_string_pretty(c)?.as_bytes(),
    )?;
    print!("{md}");
    Ok(path)
}

#[cfg(test)]
mod shear_comparison_tests {
    use super::*;
    use crate::analysis::shear::Estimate;

    /// A quantity one backend does not report (LAMMPS's coordination) reads as such, not as
    /// a NaN difference; the footer names each backend's source of the stress.
    #[test]
    fn a_quantity_one_backend_lacks_is_named_not_printed_as_nan() {
        let e = |value: f64, stderr: f64| Estimate { value, stderr };
        let row = |quantity: &str, a: Estimate, b: Estimate| ShearRow {
            quantity: quantity.into(),
            relative_difference: (a.value - b.value) / b.value.abs(),
            difference_in_stderr: (a.value - b.value) / a.stderr.hypot(b.stderr),
            a,
            b,
        };
        let c = ShearComparison {
            case: "shear-quick".into(),
            a: "native-dem".into(),
            b: "lammps".into(),
            rows: vec![
                row("pressure (m g/d^2)", e(2.0, 0.1), e(1.0, 0.1)),
                row("coordination number", e(3.9, 0.05), e(f64::NAN, f64::NAN)),
            ],
            particle_steps_per_second_a: 2.0e6,
            particle_steps_per_second_b: 1.0e6,
            speed_ratio: 2.0,
            threads_a: 2,
            threads_b: 1,
        };
        let dir = tempfile::tempdir().unwrap();
        let md = std::fs::read_to_string(write_shear_comparison(dir.path(), &c).unwrap()).unwrap();
        assert!(!md.contains("NaN"), "{md}");
        assert!(md.contains("| coordination number | 3.90000 ± 0.05000 | not reported by lammps | not compared |"), "{md}");
        assert!(
            md.contains("+100.00 % (+7.07 combined standard errors)"),
            "{md}"
        );
        assert!(
            md.contains("(2 threads)") && md.contains("(1 thread)"),
            "{md}"
        );
        assert!(
            md.contains("lammps from LAMMPS's `compute pressure`"),
            "{md}"
        );
        assert!(
            md.contains("native-dem from its contacts through `particle_stress::box_stress`"),
            "{md}"
        );
    }
}

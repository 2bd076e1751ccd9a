//! `silo-verify assess`: the paper's a-priori model assessment (section 3.3, eq 28,
//! Figure 8 a-c). Each continuum model's stress is evaluated bin by bin on the state a DEM
//! result measured in its midplane (ν, Θ, mean strain rate; `analysis::strain_rate`) by the
//! solver's own closures (`tfm::a_priori`), and compared with the DEM stress by eq 28
//! through the same error map and statistics as `compare`.

use crate::case::tfm::TfmCase;
use crate::report::{
    MidplaneStress, error_statistics, read_csv_columns, read_stress, stress_error_map,
    write_error_map,
};
use crate::tfm::a_priori::{BinState, model_stress};
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// One model's a-priori error against the DEM.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ModelError {
    pub case: String,
    pub model: String,
    /// Bins with a DEM state and stress.
    pub bins: usize,
    pub max: f64,
    /// Bin centre (x, z in d) of the largest error.
    pub max_at: [f64; 2],
    pub mean: f64,
    pub median: f64,
    /// Eq 28 with the norms summed over the bins.
    pub field: f64,
    /// The paper's reported maximum for this model (Figure 8), where it gives one.
    pub paper_max: Option<f64>,
}

/// The assessment of one DEM result.
#[derive(Clone, Debug, serde::Serialize)]
pub struct APriori {
    pub dem_result: String,
    pub models: Vec<ModelError>,
}

/// The paper's maxima of Figure 8 (text of section 3.3): Schaeffer 42 %, S&S 56 %, CSS 26 %.
fn paper_max(label: &str) -> Option<f64> {
    let l = label.to_ascii_lowercase();
    if l.contains("schaeffer") {
        Some(0.42)
    } else if l.contains("srivastava") || l.contains("s&s") {
        Some(0.56)
    } else if l.contains("css") {
        Some(0.26)
    } else {
        None
    }
}

/// Evaluates `models` on the DEM result in `dem_dir`; writes `a-priori.{md,json}` and one
/// error map per model into `out`.
pub fn assess(dem_dir: &Path, models: &[TfmCase], out: &Path) -> Result<(APriori, PathBuf)> {
    let dem = read_stress(dem_dir)?.with_context(|| {
        format!(
            "{}: no midplane_stress.csv (a DEM result with contacts)",
            dem_dir.display()
        )
    })?;
    let p = dem_dir.join("midplane_stress.csv");
    let cols = [
        "solid_fraction",
        "theta",
        "gamma_dot_xx",
        "gamma_dot_yy",
        "gamma_dot_zz",
        "gamma_dot_xy",
        "gamma_dot_xz",
        "gamma_dot_yz",
    ];
    let c = read_csv_columns(&p, &cols).with_context(|| {
        format!(
            "{}: the DEM state columns (rerun the DEM case with this version)",
            p.display()
        )
    })?;
    let states: Vec<Option<BinState>> = (0..dem.sigma.len())
        .map(|b| {
            let g = |k: usize| 0.5 * c[2 + k][b];
            let strain = [g(0), g(3), g(4), g(3), g(1), g(5), g(4), g(5), g(2)];
            let s = BinState {
                nu: c[0][b],
                theta: c[1][b],
                strain,
            };
            (s.nu.is_finite() && s.theta.is_finite() && strain.iter().all(|v| v.is_finite()))
                .then_some(s)
        })
        .collect();
    if states.iter().all(Option::is_none) {
        bail!("{}: no bin has a complete DEM state", p.display());
    }
    std::fs::create_dir_all(out)?;
    let mut result = APriori {
        dem_result: dem_dir.display().to_string(),
        models: Vec::new(),
    };
    for m in models {
        let sigma: Vec<[f64; 6]> = states
            .iter()
            .map(|s| match s {
                Some(s) => model_stress(&m.physics, m.numerics.mu_max, s),
                None => [f64::NAN; 6],
            })
            .collect();
        let ms = MidplaneStress {
            x: dem.x.clone(),
            z: dem.z.clone(),
            sigma,
            stderr: None,
        };
        let e = stress_error_map(&ms, &dem);
        let Some(st) = error_statistics(&ms, &dem, &e) else {
            bail!(
                "{}: no bin where both {} and the DEM have a stress",
                p.display(),
                m.name
            );
        };
        let label = m.model_label();
        write_error_map(
            out,
            &m.name,
            &format!("a priori: {label} against the DEM stress (eq 28)"),
            &e,
            &dem,
        )?;
        result.models.push(ModelError {
            case: m.name.clone(),
            model: label.clone(),
            bins: st.bins,
            max: st.max,
            max_at: st.max_at,
            mean: st.mean,
            median: st.median,
            field: st.field.unwrap_or(f64::NAN),
            paper_max: paper_max(&label),
        });
    }
    let mut md = format!(
        "# A-priori stress error of the continuum models (eq 28) on the DEM state of `{}`\n\nEach model's stress is evaluated in every midplane bin at the DEM's ν, Θ and mean strain rate with the two-fluid solver's closures, and compared with the DEM stress.\n\n| model (case) | bins | max (where) | paper max | mean | median | whole field |\n|---|---|---|---|---|---|---|\n",
        dem_dir.display()
    );
    for r in &result.models {
        md.push_str(&format!(
            "| {} ({}) | {} | {:.3} (x = {} d, z = {} d) | {} | {:.3} | {:.3} | {:.3} |\n",
            r.model,
            r.case,
            r.bins,
            r.max,
            r.max_at[0],
            r.max_at[1],
            r.paper_max.map_or("—".into(), |v| format!("{v:.2}")),
            r.mean,
            r.median,
            r.field
        ));
    }
    let path = out.join("a-priori.md");
    crate::output::write_atomic(&path, md.as_bytes())?;
    crate::output::write_atomic(
        &out.join("a-priori.json"),
        serde_json::to_string_pretty(&result)?.as_bytes(),
    )?;
    print!("{md}");
    Ok((result, path))
}

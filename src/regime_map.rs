//! `silo-verify regime-map`: runs the homogeneous-shear points of a map file
//! (`cases/maps/*.toml`: a base shear case and lists of ν, μ_p and k*), classifies them
//! (`analysis::regime`) and, given a DEM silo result, labels its midplane bins (Figure 6).
//!
//! Each point is written as a case file `OUT/regime-map-<map>/cases/<point>.toml` (based on
//! the map's base case, so it reruns alone with `silo-verify run <that file>`) and run on
//! the native solver; a point whose result has the same case hash is reused.

use crate::analysis::regime::{Labelled, MapPoint, Regime, classify_map, regime_of_bin};
use crate::backend::{Backend, ReferenceOptions};
use crate::case::builtin::{BUILTIN_MAPS, builtin};
use crate::case::{AnyCase, load_any_case};
use crate::options::RunOptions;
use crate::result::shear::ShearSummary;
use anyhow::{Context, Result, bail};
use std::path::{Path, PathBuf};

/// A map file.
#[derive(Clone, Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapFile {
    #[serde(default)]
    pub description: String,
    /// The shear case every point is based on (built-in name or path).
    pub base: String,
    pub solid_fraction: Vec<f64>,
    pub friction: Vec<f64>,
    pub k_star: Vec<f64>,
    /// Override of the base's contact restitution (the silo's e, for Figure 6).
    pub restitution: Option<f64>,
    /// Overrides of the base's [shear] strain and transient strain.
    pub strain: Option<f64>,
    pub transient_strain: Option<f64>,
}

/// Reads a map by path or built-in name (`cases/maps/<name>.toml`).
pub fn load_map(name: &str) -> Result<(String, MapFile)> {
    let bare = name.trim_end_matches(".toml");
    let path = Path::new(name);
    let (label, text) = if path.is_file() {
        (name.to_string(), std::fs::read_to_string(path)?)
    } else if let Some(t) = builtin(bare, BUILTIN_MAPS) {
        (format!("builtin:cases/maps/{bare}.toml"), t.to_string())
    } else {
        let names: Vec<&str> = BUILTIN_MAPS.iter().map(|(n, _)| *n).collect();
        bail!(
            "no regime map `{name}` (a path to a map file, or a built-in map: {})",
            names.join(", ")
        );
    };
    let map: MapFile = toml::from_str(&text).with_context(|| format!("{label}: not a map file"))?;
    for (key, v) in [
        ("solid_fraction", &map.solid_fraction),
        ("friction", &map.friction),
        ("k_star", &map.k_star),
    ] {
        if v.is_empty() || v.iter().any(|x| !x.is_finite() || *x < 0.0) {
            bail!("{label}: `{key}` must be a non-empty list of finite, non-negative numbers");
        }
    }
    if let Some(e) = map.restitution
        && !(e > 0.0 && e <= 1.0)
    {
        bail!("{label}: `restitution` = {e} must be in (0, 1]");
    }
    Ok((bare.rsplit('/').next().unwrap_or(bare).to_string(), map))
}

/// The case text of one point.
fn point_case(map: &MapFile, nu: f64, mu: f64, k: f64) -> String {
    let mut s = format!(
        "# a regime-map point written by silo-verify regime-map\nbase = {:?}\ndescription = \"regime map point: nu = {nu}, mu_p = {mu}, k* = {k:e}\"\n\n[contact]\nfriction = {mu:?}\n{}\n[shear]\nsolid_fraction = {nu:?}\nk_star = {k:?}\n",
        map.base,
        map.restitution
            .map_or(String::new(), |e| format!("restitution = {e:?}\n"))
    );
    if let Some(x) = map.strain {
        s.push_str(&format!("strain = {x:?}\n"));
    }
    if let Some(x) = map.transient_strain {
        s.push_str(&format!("transient_strain = {x:?}\n"));
    }
    s
}

/// Runs (or reuses) every point and writes `regime-map.{csv,md,json}`; returns the points.
pub fn run_map(name: &str, opts: &RunOptions) -> Result<(Vec<MapPoint>, PathBuf)> {
    let (stem, map) = load_map(name)?;
    let dir = opts.out.join(format!("regime-map-{stem}"));
    let cases_dir = dir.join("cases");
    std::fs::create_dir_all(&cases_dir)?;
    let mut points = Vec::new();
    let total = map.solid_fraction.len() * map.friction.len() * map.k_star.len();
    for &mu in &map.friction {
        for &nu in &map.solid_fraction {
            for &k in &map.k_star {
                let pname = format!("{stem}-nu{nu:.3}-mu{mu:.2}-k{k:.0e}").replace('+', "");
                let file = cases_dir.join(format!("{pname}.toml"));
                std::fs::write(&file, point_case(&map, nu, mu, k))?;
                let any = load_any_case(file.to_str().context("non-UTF-8 output path")?)?;
                let AnyCase::Dem(case) = &any else {
                    bail!("{}: the map's base must be a shear case", map.base);
                };
                let res = opts.out.join(&case.name).join("native-dem");
                let reuse = ShearSummary::read(&res).is_ok_and(|s| s.case_hash == case.hash);
                if !reuse {
                    eprintln!(
                        "regime map {stem}: point {}/{total}: nu = {nu}, mu_p = {mu}, k* = {k:e}",
                        points.len() + 1
                    );
                    Backend::NativeDem.run(&any, opts, &ReferenceOptions::default())?;
                }
                let s = ShearSummary::read(&res)?;
                if !s.averages.steady {
                    eprintln!(
                        "warning: {}: not steady (drift τ {:.1}, p {:.1} standard errors)",
                        case.name, s.averages.drift_shear_stress, s.averages.drift_pressure
                    );
                }
                points.push(MapPoint {
                    nu,
                    mu_p: mu,
                    k_star: s.k_star.unwrap_or(k),
                    shear_rate: s.shear_rate,
                    shear_stress: s.averages.shear_stress.value,
                    shear_stress_stderr: s.averages.shear_stress.stderr,
                    pressure: s.averages.pressure.value,
                    theta: s.averages.theta.value,
                    exponent: f64::NAN,
                    regime: None,
                });
            }
        }
    }
    classify_map(&mut points);
    let mut csv = String::from(
        "nu,mu_p,k_star,shear_rate,shear_stress,shear_stress_stderr,pressure,exponent,regime\n",
    );
    let mut md = format!(
        "# Regime map `{stem}`\n\n{}\n\nHomogeneous shear (native DEM, Lees-Edwards; stress in m g/d², shear rate in sqrt(g/d)). n = d ln τ / d ln γ̇ between neighbouring shear rates; quasi-static n < {}, inertial n > {}, intermediate between (`analysis::regime`).\n\n| ν | μ_p | k* | γ̇ | τ | n | regime |\n|---|---|---|---|---|---|---|\n",
        map.description,
        crate::analysis::regime::QUASI_STATIC_BELOW,
        crate::analysis::regime::INERTIAL_ABOVE
    );
    for p in &points {
        let label = p.regime.map_or("—".to_string(), |r| format!("{r:?}"));
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{},{}\n",
            p.nu,
            p.mu_p,
            p.k_star,
            p.shear_rate,
            p.shear_stress,
            p.shear_stress_stderr,
            p.pressure,
            p.exponent,
            p.regime.map_or(f64::NAN, Regime::value)
        ));
        md.push_str(&format!(
            "| {} | {} | {:.0e} | {:.4} | {:.4} ± {:.4} | {:.2} | {label} |\n",
            p.nu, p.mu_p, p.k_star, p.shear_rate, p.shear_stress, p.shear_stress_stderr, p.exponent
        ));
    }
    crate::output::write_atomic(&dir.join("regime-map.csv"), csv.as_bytes())?;
    crate::output::write_atomic(&dir.join("regime-map.md"), md.as_bytes())?;
    crate::output::write_atomic(
        &dir.join("regime-map.json"),
        serde_json::to_string_pretty(&points)?.as_bytes(),
    )?;
    print!("{md}");
    Ok((points, dir))
}

/// Reads a stored map (`regime-map.json`).
pub fn read_map(path: &Path) -> Result<Vec<MapPoint>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not a regime map", path.display()))
}

/// A regime label's letter on a map of bins (Figure 8d).
fn regime_letter(r: Regime) -> &'static str {
    match r {
        Regime::QuasiStatic => "Q",
        Regime::Intermediate => "I",
        Regime::Inertial => "R",
    }
}

/// The regime of every midplane bin of a DEM result (`midplane_stress.csv`: ν and k* per
/// bin) at the case's μ_p, by [`regime_of_bin`]'s rules; with the bins' centres.
pub struct RegimeField {
    pub x_d: Vec<f64>,
    pub z_d: Vec<f64>,
    pub solid_fraction: Vec<f64>,
    pub k_star: Vec<f64>,
    pub labels: Vec<Option<(Regime, Labelled)>>,
    /// The height (d) below which the bed stays full through the whole averaging window
    /// ([`bed_height_at_window_end`]); bins above it are time averages over a descending
    /// free surface, whose low mean ν reads as dilute (inertial) flow. None: not known.
    pub full_below: Option<f64>,
}

/// The mean bed height at the end of the rate window, d: the particles left,
/// (1 − f_end) N π d³/6, spread at the fill's mean solid fraction ν₀ over the box's cross
/// section w_x w_y, a flat free surface assumed (the crater over the orifice lies lower,
/// the bed at the walls higher; spheres of the mean diameter). Bins whose top is below it
/// are full through the window.
pub fn bed_height_at_window_end(
    particles: usize,
    fraction_end: f64,
    solid_fraction: f64,
    width: [f64; 2],
) -> f64 {
    (1.0 - fraction_end) * particles as f64 * std::f64::consts::PI
        / 6.0
        / (solid_fraction * width[0] * width[1])
}

/// Reads a DEM result's midplane bins and labels each by [`regime_of_bin`].
pub fn regime_field(
    map: &[MapPoint],
    dem_dir: &Path,
    mu_p: f64,
    full_below: Option<f64>,
) -> Result<RegimeField> {
    let p = dem_dir.join("midplane_stress.csv");
    let c = crate::report::read_csv_columns(&p, &["x_d", "z_d", "solid_fraction", "k_star"])?;
    let labels = (0..c[0].len())
        .map(|b| regime_of_bin(map, c[2][b], mu_p, c[3][b]))
        .collect();
    let [x_d, z_d, solid_fraction, k_star]: [Vec<f64>; 4] = c
        .try_into()
        .map_err(|_| anyhow::anyhow!("{}: columns missing", p.display()))?;
    Ok(RegimeField {
        x_d,
        z_d,
        solid_fraction,
        k_star,
        labels,
        full_below,
    })
}

impl RegimeField {
    /// The area fraction of each regime (quasi-static, intermediate, inertial) among the
    /// labelled bins (all bins are of equal area).
    pub fn area_fractions(&self) -> [f64; 3] {
        self.area_fractions_where(|_| true).0
    }

    /// Whether bin b lies wholly below the full-bed height (false when it is not known).
    pub fn in_full_bed(&self, b: usize) -> bool {
        self.below_full_bed(self.z_d[b])
    }

    /// Whether a bin centred at height z (d) lies wholly below the full-bed height.
    fn below_full_bed(&self, z: f64) -> bool {
        let dz = self.bin_height();
        self.full_below.is_some_and(|h| z + 0.5 * dz <= h)
    }

    /// The bins' height, d (the smallest spacing of their centres).
    fn bin_height(&self) -> f64 {
        let mut z = self.z_d.clone();
        z.sort_by(f64::total_cmp);
        z.dedup();
        z.windows(2)
            .map(|w| w[1] - w[0])
            .fold(f64::INFINITY, f64::min)
    }

    /// The area fractions among the labelled bins `keep` accepts, and how many those are.
    pub fn area_fractions_where(&self, keep: impl Fn(usize) -> bool) -> ([f64; 3], usize) {
        let kept: Vec<Regime> = (0..self.labels.len())
            .filter(|&b| keep(b))
            .filter_map(|b| self.labels[b].map(|l| l.0))
            .collect();
        let n = kept.len().max(1) as f64;
        let frac = [Regime::QuasiStatic, Regime::Intermediate, Regime::Inertial]
            .map(|r| kept.iter().filter(|&&k| k == r).count() as f64 / n);
        (frac, kept.len())
    }

    fn count(&self, how: Labelled) -> usize {
        self.labels.iter().flatten().filter(|l| l.1 == how).count()
    }

    /// The label of the bin centred at (x, z), d.
    fn at(&self, x: f64, z: f64) -> Option<Regime> {
        let b = (0..self.x_d.len())
            .find(|&b| (self.x_d[b] - x).abs() < 1e-6 && (self.z_d[b] - z).abs() < 1e-6)?;
        self.labels[b].map(|l| l.0)
    }
}

/// Figure 6: the regime of every midplane bin of a DEM silo result from its ν and k*
/// (`midplane_stress.csv`) and the case's μ_p; writes `regime-field.{csv,svg,md}` into
/// `out` and returns the field (its area fractions: [`RegimeField::area_fractions`]).
pub fn silo_regime_field(
    map: &[MapPoint],
    dem_dir: &Path,
    mu_p: f64,
    full_below: Option<f64>,
    out: &Path,
) -> Result<RegimeField> {
    let field = regime_field(map, dem_dir, mu_p, full_below)?;
    let values: Vec<f64> = field
        .labels
        .iter()
        .map(|l| l.map_or(f64::NAN, |l| l.0.value()))
        .collect();
    std::fs::create_dir_all(out)?;
    let mut csv = String::from("x_d,z_d,solid_fraction,k_star,regime,labelled\n");
    for (b, value) in values.iter().enumerate() {
        let how = field.labels[b].map_or("none".to_string(), |l| format!("{:?}", l.1));
        csv.push_str(&format!(
            "{},{},{},{},{},{how}\n",
            field.x_d[b], field.z_d[b], field.solid_fraction[b], field.k_star[b], value
        ));
    }
    crate::output::write_atomic(&out.join("regime-field.csv"), csv.as_bytes())?;
    // one colour scale for every field (0-2), so maps with a regime absent read alike
    if let Some(svg) = crate::output::svg::heat_map_of_bins_on(
        &format!("regime (0 quasi-static, 1 intermediate, 2 inertial), mu_p = {mu_p}"),
        "regime",
        &field.x_d,
        &field.z_d,
        &values,
        Some((0.0, 2.0)),
    ) {
        crate::output::write_atomic(&out.join("regime-field.svg"), svg.as_bytes())?;
    }
    let frac = field.area_fractions();
    let labelled = field.labels.iter().flatten().count();
    let mut md = format!(
        "# Regime field of `{}` (Figure 6)\n\n{labelled} of {} midplane bins labelled (the others have no solids or no strain rate, or no rule of `analysis::regime::regime_of_bin` applies): {} inside the map, {} read at the map's largest k* (rigid limit), {} more dilute than an inertial edge, {} denser than a quasi-static edge.\n\n| regime | area fraction, labelled bins |",
        dem_dir.display(),
        field.labels.len(),
        field.count(Labelled::Inside),
        field.count(Labelled::RigidLimit),
        field.count(Labelled::DiluteSide),
        field.count(Labelled::DenseSide),
    );
    let full = field
        .full_below
        .map(|h| (h, field.area_fractions_where(|b| field.in_full_bed(b))));
    if let Some((h, (_, n))) = full {
        md.push_str(&format!(
            " bins below z = {h:.1} d ({n}) |\n|---|---|---|\n"
        ));
    } else {
        md.push_str("\n|---|---|\n");
    }
    for (i, name) in ["quasi-static", "intermediate", "inertial"]
        .iter()
        .enumerate()
    {
        md.push_str(&format!("| {name} | {:.3} |", frac[i]));
        if let Some((_, (f, _))) = full {
            md.push_str(&format!(" {:.3} |", f[i]));
        }
        md.push('\n');
    }
    if let Some((h, _)) = full {
        md.push_str(&format!(
            "\nz = {h:.1} d is the mean bed height at the end of the rate window (`regime_map::bed_height_at_window_end`: flat surface assumed). Above it the bins are time averages over the descending free surface: their low mean ν reads as dilute, inertial flow, which they were not while full.\n"
        ));
    }
    crate::output::write_atomic(&out.join("regime-field.md"), md.as_bytes())?;
    print!("{md}");
    Ok(field)
}

/// The eq 28 error of one model by regime: (regime, bins, median, mean, max, where the
/// max is (x, z) in d).
pub type ErrorByRegime = (Regime, usize, f64, f64, f64, (f64, f64));

/// The columns of a comparison's `*-stress-error.csv`: x_d, z_d, stress_error.
fn read_error_field(error_csv: &Path) -> Result<Vec<Vec<f64>>> {
    crate::report::read_csv_columns(error_csv, &["x_d", "z_d", "stress_error"])
}

/// A model's a-posteriori stress error field (`e`: [`read_error_field`]'s columns) over
/// the DEM silo's regime field: the error's statistics per regime (Figure 8d; the paper's
/// claim to test: the largest errors lie where the flow is intermediate).
/// `full_bed_only`: only the bins below the field's full-bed height.
pub fn error_by_regime(
    field: &RegimeField,
    e: &[Vec<f64>],
    full_bed_only: bool,
) -> Vec<ErrorByRegime> {
    let mut out = Vec::new();
    for r in [Regime::QuasiStatic, Regime::Intermediate, Regime::Inertial] {
        let mut errs: Vec<(f64, (f64, f64))> = (0..e[0].len())
            .filter(|&b| e[2][b].is_finite() && field.at(e[0][b], e[1][b]) == Some(r))
            .filter(|&b| !full_bed_only || field.below_full_bed(e[1][b]))
            .map(|b| (e[2][b], (e[0][b], e[1][b])))
            .collect();
        if errs.is_empty() {
            out.push((r, 0, f64::NAN, f64::NAN, f64::NAN, (f64::NAN, f64::NAN)));
            continue;
        }
        errs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let n = errs.len();
        let median = if n % 2 == 1 {
            errs[n / 2].0
        } else {
            0.5 * (errs[n / 2 - 1].0 + errs[n / 2].0)
        };
        let mean = errs.iter().map(|e| e.0).sum::<f64>() / n as f64;
        let (max, at) = errs[n - 1];
        out.push((r, n, median, mean, max, at));
    }
    out
}

/// Writes Figure 8d for each (model, error csv) into `out`: `figure8d-<model>.svg` and one
/// `figure8d.md` table of the error by regime.
pub fn figure8d(field: &RegimeField, errors: &[(String, PathBuf)], out: &Path) -> Result<PathBuf> {
    std::fs::create_dir_all(out)?;
    let mut md = String::from(
        "# Figure 8d: the a-posteriori stress error (eq 28) by regime\n\nEach bin's error against the DEM stress, grouped by the bin's regime (Figure 6 rules), over all labelled bins and over those below the full-bed height (see `regime-field.md`). Q quasi-static, I intermediate, R inertial on the maps.\n\n| model | bins | regime | bins | median | mean | max | max at (x, z) / d |\n|---|---|---|---|---|---|---|---|\n",
    );
    let sets: Vec<(bool, String)> = std::iter::once((false, "all".to_string()))
        .chain(
            field
                .full_below
                .map(|h| (true, format!("below z = {h:.1} d"))),
        )
        .collect();
    for (model, csv) in errors {
        let e = read_error_field(csv)
            .with_context(|| format!("--errors-of {model}: run `silo-verify compare {model} --a native-tfm --b native-dem --b-case <the --silo case>` first"))?;
        for (full_only, set) in &sets {
            for (r, n, median, mean, max, at) in &error_by_regime(field, &e, *full_only) {
                md.push_str(&format!(
                    "| {model} | {set} | {r:?} | {n} | {median:.3} | {mean:.3} | {max:.3} | ({}, {}) |\n",
                    at.0, at.1
                ));
            }
        }
        let letters: Vec<&str> = (0..e[0].len())
            .map(|b| field.at(e[0][b], e[1][b]).map_or("", regime_letter))
            .collect();
        if let Some(svg) = crate::output::svg::heat_map_of_bins_labelled(
            &format!("{model}: stress error (eq 28), regime Q / I / R"),
            "eq 28 error",
            (&e[0], &e[1]),
            &e[2],
            &letters,
        ) {
            crate::output::write_atomic(
                &out.join(format!("figure8d-{model}.svg")),
                svg.as_bytes(),
            )?;
        }
    }
    let path = out.join("figure8d.md");
    crate::output::write_atomic(&path, md.as_bytes())?;
    print!("{md}");
    Ok(path)
}

/// Figure 9: σ_xy against γ̇ of the map's shear DEM points beside each continuum model's
/// σ_xy at the same ν, γ̇ and the DEM's Θ (simple shear D_xy = D_yx = γ̇/2; the solver's
/// `cell_stress` through `tfm::a_priori`), in SI units for each model case's particle (its
/// d, ρ_s and g; the model's restitution set to the DEM case's `restitution`). Writes
/// `figure9.{csv,md,svg}` into `out`, one series per (ν, μ_p).
pub fn figure9(
    points: &[MapPoint],
    models: &[crate::case::tfm::TfmCase],
    restitution: f64,
    out: &Path,
) -> Result<PathBuf> {
    use crate::output::svg::{Series, line_chart};
    use crate::tfm::a_priori::{BinState, model_stress};
    let Some(first) = models.first() else {
        bail!("figure 9 needs at least one continuum model (--models)");
    };
    let (d, rho, g) = (
        first.physics.material.d,
        first.physics.material.rho_s,
        -first.physics.gravity[2],
    );
    let mass = rho * std::f64::consts::PI / 6.0 * d.powi(3);
    let stress_pa = mass * g / (d * d);
    let rate_si = (g / d).sqrt();
    let mut csv = String::from("nu,mu_p,shear_rate_1_s,dem_shear_stress_pa,dem_stderr_pa");
    for m in models {
        csv.push_str(&format!(",{}_pa", m.name));
    }
    csv.push('\n');
    let mut md = format!(
        "# Figure 9: shear stress against shear rate, shear DEM and continuum models\n\nSI for d = {d} m, ρ_s = {rho} kg/m³, g = {g} m/s² (the model cases' particle); models evaluated at the DEM's ν, γ̇ and Θ with e = {restitution}.\n\n| ν | μ_p | γ̇ (1/s) | DEM σ_xy (Pa) |"
    );
    for m in models {
        md.push_str(&format!(" {} (Pa) |", m.model_label()));
    }
    md.push_str("\n|---|---|---|---|");
    md.push_str(&"---|".repeat(models.len()));
    md.push('\n');
    let mut keys: Vec<(f64, f64)> = points.iter().map(|p| (p.nu, p.mu_p)).collect();
    keys.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    keys.dedup();
    let mut owned: Vec<(String, Vec<f64>, Vec<f64>, bool)> = Vec::new();
    for (nu, mu) in keys {
        let mut series: Vec<&MapPoint> = points
            .iter()
            .filter(|p| p.nu == nu && p.mu_p == mu)
            .collect();
        series.sort_by(|a, b| a.shear_rate.total_cmp(&b.shear_rate));
        let xs: Vec<f64> = series
            .iter()
            .map(|p| (p.shear_rate * rate_si).log10())
            .collect();
        let dem: Vec<f64> = series.iter().map(|p| p.shear_stress * stress_pa).collect();
        let mut model_y = vec![Vec::new(); models.len()];
        for (p, &dem_pa) in series.iter().zip(&dem) {
            let gamma = p.shear_rate * rate_si;
            csv.push_str(&format!(
                "{nu},{mu},{gamma},{dem_pa},{}",
                p.shear_stress_stderr * stress_pa
            ));
            md.push_str(&format!("| {nu} | {mu} | {gamma:.4} | {dem_pa:.4} |"));
            for (k, m) in models.iter().enumerate() {
                let mut physics = m.physics;
                physics.material.e = restitution;
                let s = BinState {
                    nu,
                    theta: p.theta * g * d,
                    strain: [0.0, 0.5 * gamma, 0.0, 0.5 * gamma, 0.0, 0.0, 0.0, 0.0, 0.0],
                };
                let tau = model_stress(&physics, m.numerics.mu_max, &s)[3];
                csv.push_str(&format!(",{tau}"));
                md.push_str(&format!(" {tau:.4} |"));
                model_y[k].push(tau.abs().log10());
            }
            csv.push('\n');
            md.push('\n');
        }
        owned.push((
            format!("DEM nu {nu} mu {mu}"),
            xs.clone(),
            dem.iter().map(|v| v.abs().log10()).collect(),
            false,
        ));
        for (k, m) in models.iter().enumerate() {
            owned.push((
                format!("{} nu {nu}", m.name),
                xs.clone(),
                model_y[k].clone(),
                true,
            ));
        }
    }
    let series: Vec<Series<'_>> = owned
        .iter()
        .map(|(l, x, y, dashed)| Series {
            label: l,
            x,
            y,
            dashed: *dashed,
            err: &[],
        })
        .collect();
    std::fs::create_dir_all(out)?;
    crate::output::write_atomic(
        &out.join("figure9.svg"),
        line_chart(
            "Figure 9: shear stress against shear rate",
            "log10 shear rate (1/s)",
            "log10 |sigma_xy| (Pa)",
            &series,
        )
        .as_bytes(),
    )?;
    crate::output::write_atomic(&out.join("figure9.csv"), csv.as_bytes())?;
    let path = out.join("figure9.md");
    crate::output::write_atomic(&path, md.as_bytes())?;
    print!("{md}");
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A map's restitution reaches every point's case text; one outside (0, 1] is refused
    /// with the key.
    #[test]
    fn a_maps_restitution_is_written_into_its_points_and_checked() {
        let (_, map) = load_map("silo-e0.88").unwrap();
        assert!(point_case(&map, 0.6, 0.5, 1e5).contains("restitution = 0.88\n"));
        let (_, plain) = load_map("ci").unwrap();
        assert!(!point_case(&plain, 0.6, 0.5, 1e5).contains("restitution"));
        let dir = tempfile::tempdir().unwrap();
        let bad = dir.path().join("bad.toml");
        std::fs::write(
            &bad,
            "base = \"shear-quick\"\nrestitution = 1.5\nsolid_fraction = [0.6]\nfriction = [0.5]\nk_star = [1e5]\n",
        )
        .unwrap();
        let e = load_map(bad.to_str().unwrap()).unwrap_err().to_string();
        assert!(e.contains("`restitution` = 1.5"), "{e}");
    }

    /// Three bins, one per regime, and a fourth without a label: the error statistics per
    /// regime are the hand-computed ones and the unlabelled bin is in none.
    #[test]
    fn errors_are_grouped_by_the_bins_regime() {
        let field = RegimeField {
            x_d: vec![1.0, 3.0, 5.0, 7.0, 1.0],
            z_d: vec![1.0, 1.0, 1.0, 1.0, 3.0],
            solid_fraction: vec![0.6; 5],
            k_star: vec![1e5; 5],
            labels: vec![
                Some((Regime::QuasiStatic, Labelled::Inside)),
                Some((Regime::Intermediate, Labelled::Inside)),
                Some((Regime::Inertial, Labelled::RigidLimit)),
                None,
                Some((Regime::Intermediate, Labelled::Inside)),
            ],
            full_below: Some(2.0),
        };
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("e.csv");
        std::fs::write(
            &csv,
            "x_d,z_d,stress_error\n1,1,0.1\n3,1,0.5\n5,1,0.2\n7,1,9.0\n1,3,0.3\n",
        )
        .unwrap();
        let e = read_error_field(&csv).unwrap();
        let rows = error_by_regime(&field, &e, false);
        assert_eq!(rows[0].1, 1);
        assert_eq!(rows[0].4, 0.1);
        let (r, n, median, mean, max, at) = rows[1];
        assert_eq!((r, n), (Regime::Intermediate, 2));
        assert!((median - 0.4).abs() < 1e-12 && (mean - 0.4).abs() < 1e-12);
        assert_eq!((max, at), (0.5, (3.0, 1.0)));
        assert_eq!((rows[2].1, rows[2].4), (1, 0.2));
        // 9.0 sits in the unlabelled bin: no regime's maximum
        assert!(rows.iter().all(|r| r.4 < 1.0));
        assert_eq!(field.area_fractions(), [0.25, 0.5, 0.25]);
        // below z = 2 d: the z = 1 row only (its top at 2 d); the z = 3 bin drops out
        let low = error_by_regime(&field, &e, true);
        assert_eq!((low[1].1, low[1].4), (1, 0.5));
        let (frac, n) = field.area_fractions_where(|b| field.in_full_bed(b));
        assert_eq!((frac, n), ([1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0], 3));
    }
}

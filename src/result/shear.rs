//! The shear-scene result (`scene = "shear"`), the same for every particle backend: the
//! samples go through `analysis::shear`, then `summary.json`, `stress.csv` (the sample
//! series) and `case.toml` are committed atomically.

use crate::analysis::shear::{ShearAverages, ShearSample, shear_averages};
use crate::case::Case;
use crate::dem::shear::ShearSpec;
use crate::options::RunOptions;
use crate::output::AtomicDir;
use anyhow::{Result, bail};
use std::path::{Path, PathBuf};

/// What a backend hands over: its samples and its bookkeeping.
pub struct ShearRun {
    pub backend: &'static str,
    pub samples: Vec<ShearSample>,
    pub steps: u64,
    /// Neighbour-list rebuilds (native), None where the backend does not say.
    pub neighbor_rebuilds: Option<u64>,
    /// Contact-list selections between rebuilds (native only).
    pub contact_selections: Option<u64>,
    pub threads: usize,
    pub wall_seconds: f64,
    pub particle_steps: u64,
    pub warnings: Vec<String>,
    /// Backend-specific keys (e.g. the LAMMPS version).
    pub extra: serde_json::Map<String, serde_json::Value>,
    /// Files to keep beside the result (deck, log).
    pub keep: Vec<PathBuf>,
}

/// `summary.json` of a shear result (reduced units: d, m, g; stress in m g / d²).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct ShearSummary {
    pub case: String,
    pub description: String,
    pub backend: String,
    pub scene: String,
    pub program_version: String,
    pub case_hash: String,
    pub case_source: String,
    pub command: String,
    pub particles: usize,
    pub solid_fraction: f64,
    pub box_length: f64,
    /// γ̇, sqrt(g/d).
    pub shear_rate: f64,
    /// k* = k_n / (ρ_s d³ γ̇²), linear contacts.
    pub k_star: Option<f64>,
    pub friction: f64,
    pub restitution: f64,
    pub contact_model: String,
    pub collision_time: f64,
    pub dt: f64,
    pub strain: f64,
    pub transient_strain: f64,
    pub steady_state_rule: String,
    pub averages: ShearAverages,
    /// τ / (ρ_s d² γ̇²): Bagnold's scaled stress.
    pub bagnold_shear_stress: f64,
    pub steps: u64,
    #[serde(default)]
    pub neighbor_rebuilds: Option<u64>,
    /// Contact-list selections between rebuilds (native DEM only; absent in older results).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_selections: Option<u64>,
    pub threads: usize,
    pub wall_seconds: f64,
    pub particle_steps_per_second: f64,
    pub warnings: Vec<String>,
    #[serde(default)]
    pub extra: serde_json::Map<String, serde_json::Value>,
    pub units: String,
}

impl ShearSummary {
    pub fn read(dir: &Path) -> Result<ShearSummary> {
        let p = dir.join("summary.json");
        let text =
            std::fs::read_to_string(&p).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
        serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))
    }
}

/// Analyses `run` and commits `OUT/<case>/<backend>/`.
pub fn write_shear_result(
    case: &Case,
    spec: &ShearSpec,
    opts: &RunOptions,
    run: ShearRun,
) -> Result<PathBuf> {
    let a = shear_averages(
        &run.samples,
        spec.transient_strain,
        spec.blocks,
        spec.shear_rate,
        spec.diameter,
        spec.density,
    );
    let finite = a.sigma.iter().all(|e| e.value.is_finite()) && a.pressure.value.is_finite();
    if !finite || a.samples == 0 {
        bail!(
            "{} ({}): the shear run gave no finite stress ({} samples past strain {})",
            case.source,
            run.backend,
            a.samples,
            spec.transient_strain
        );
    }
    let mut warnings = case.warnings.clone();
    warnings.extend(run.warnings.iter().cloned());
    if !a.steady {
        warnings.push(format!(
            "not steady: between the two halves of the averaged strain, τ moved by {:.1} and p by {:.1} combined standard errors (|drift| < 3 is steady); run more strain or discard more transient",
            a.drift_shear_stress, a.drift_pressure
        ));
    }
    let dir = AtomicDir::create(&opts.out.join(&case.name).join(run.backend))?;
    let mut csv = String::from(
        "strain,sigma_xx,sigma_yy,sigma_zz,sigma_xy,sigma_xz,sigma_yz,theta,coordination\n",
    );
    for s in &run.samples {
        let row: Vec<String> = std::iter::once(s.strain)
            .chain(s.sigma)
            .chain([s.theta, s.coordination])
            .map(|v| v.to_string())
            .collect();
        csv.push_str(&row.join(","));
        csv.push('\n');
    }
    dir.write("stress.csv", csv)?;
    for f in &run.keep {
        if let Some(name) = f.file_name() {
            std::fs::copy(f, dir.path(&name.to_string_lossy()))?;
        }
    }
    let summary = ShearSummary {
        case: case.name.clone(),
        description: case.file.description.clone(),
        backend: run.backend.into(),
        scene: "shear".into(),
        program_version: env!("CARGO_PKG_VERSION").into(),
        case_hash: case.hash.clone(),
        case_source: case.source.clone(),
        command: opts.command.clone(),
        particles: spec.particles,
        solid_fraction: spec.solid_fraction,
        box_length: spec.box_length,
        shear_rate: spec.shear_rate,
        k_star: spec.k_star(),
        friction: case.file.contact.friction,
        restitution: case.file.contact.restitution,
        contact_model: case.contact.pair.name().into(),
        collision_time: case.contact.collision_time,
        dt: case.dt,
        strain: spec.strain,
        transient_strain: spec.transient_strain,
        steady_state_rule: format!(
            "samples every {} strain past strain {}{}; {} block means; steady when the halves' means of τ and p differ by less than 3 combined standard errors",
            spec.sample_strain,
            spec.transient_strain,
            match spec.sub_sample_time {
                Some(t) => format!(
                    ", each the mean over its interval of sub-samples every {} steps ({t:.4e} sqrt(d/g))",
                    spec.sub_steps(case.dt)
                ),
                None => String::new(),
            },
            spec.blocks
        ),
        bagnold_shear_stress: a.shear_stress.value
            / (spec.density * spec.diameter.powi(2) * spec.shear_rate.powi(2)),
        averages: a,
        steps: run.steps,
        neighbor_rebuilds: run.neighbor_rebuilds,
        contact_selections: run.contact_selections,
        threads: run.threads,
        wall_seconds: run.wall_seconds,
        particle_steps_per_second: run.particle_steps as f64 / run.wall_seconds.max(1e-9),
        warnings,
        extra: run.extra,
        units: "reduced: d, m (particle mass at density 6/pi), g; stress m g / d^2, theta g d, shear rate sqrt(g/d)".into(),
    };
    dir.write("case.toml", toml::to_string(&case.file).unwrap_or_default())?;
    dir.write("summary.json", serde_json::to_string_pretty(&summary)?)?;
    crate::page::write_run_page(&dir.tmp)?;
    Ok(dir.commit()?)
}

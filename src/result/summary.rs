//! `summary.json`: the one typed results contract. Every backend writes a [`Summary`];
//! every reader (`report`, `gate`, suites, the CLI) reads one back. The keys common to all
//! discharge results come first; what only particle or only continuum backends know is in
//! [`SceneSummary`], flattened into the same JSON object.

use super::{FillInfo, Quantity, SnapshotInfo};
use crate::analysis::discharge::RateFit;
use crate::dem::silo::EndReason;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A discharge result of any backend.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    pub case: String,
    pub description: String,
    /// Backend name (the result directory's name).
    pub backend: String,
    pub program_version: String,
    /// SHA-256 of the merged case text.
    pub case_hash: String,
    pub case_source: String,
    /// Command line that produced the result (relative to the repository for stored
    /// references).
    pub command: String,
    /// Fitted rate, particles (reference-particle masses) per sqrt(d/g).
    pub discharge_rate: Quantity,
    /// The same in g/s for the case's physical particle.
    pub discharge_rate_si: Quantity,
    pub beverloo: Quantity,
    pub beverloo_si: Quantity,
    pub rate_fit: RateFit,
    /// Solid fraction of the packing (DEM core region) or of the initial fill (continuum).
    pub solid_fraction_initial: f64,
    /// Duration of the discharge, sqrt(d/g).
    pub discharge_time: f64,
    pub discharged_fraction: f64,
    pub steps: u64,
    pub threads: usize,
    pub wall_seconds: f64,
    pub warnings: Vec<String>,
    /// Directories pooled into this result (a gate over several fill seeds); empty for a
    /// single run.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pooled_runs: Vec<String>,
    #[serde(flatten)]
    pub scene: SceneSummary,
}

/// What only one family of backends reports.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(untagged)]
pub enum SceneSummary {
    Particles(ParticleSummary),
    Continuum(ContinuumSummary),
}

/// Particle backends (native DEM, LIGGGHTS).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ParticleSummary {
    pub particles_initial: usize,
    /// Box of the core solid fraction, [[x, y, z] low, high], d.
    pub solid_fraction_region: [[f64; 3]; 2],
    pub fill: FillInfo,
    pub end_reason: EndReason,
    pub contact_model: String,
    /// Binary collision time, sqrt(d/g).
    pub collision_time: f64,
    /// Time step, sqrt(d/g).
    pub dt: f64,
    pub neighbor_rebuilds: Option<u64>,
    /// Contact-list selections between rebuilds (native DEM only; absent in older results).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_selections: Option<u64>,
    pub wall_seconds_fill: f64,
    pub wall_seconds_discharge: f64,
    pub particle_steps_per_second: f64,
    pub snapshots: Vec<SnapshotInfo>,
    /// The physical particle of the SI figures.
    pub si_particle: String,
    /// Backend-specific keys (e.g. `liggghts_version`, `deck`).
    #[serde(flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

/// Continuum backends (native TFM, OpenFOAM).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ContinuumSummary {
    /// The model the backend actually ran.
    pub model: String,
    /// The published rate of the case's `[paper]` table, g/s (native backend only).
    pub paper_rate_si: Option<f64>,
    pub end_reason: String,
    pub simulated_seconds: f64,
    pub cells: usize,
    pub wall_seconds_per_simulated_second: f64,
    /// Mean outflow velocity through the orifice, m/s (Figure 7c's v_ref).
    pub v_ref: Quantity,
    /// Backend-specific entries (caps, step statistics, mapping, logs).
    #[serde(flatten)]
    pub details: serde_json::Map<String, serde_json::Value>,
}

impl Summary {
    /// Reads `dir/summary.json`, naming the file in every error.
    pub fn read(dir: &Path) -> anyhow::Result<Summary> {
        use anyhow::Context;
        let path = dir.join("summary.json");
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!(
                "{}: no complete result here (run the case first: silo-verify run <case> --backend ...)",
                path.display()
            )
        })?;
        serde_json::from_str(&text)
            .with_context(|| format!("{}: not a silo-verify summary", path.display()))
    }

    /// Particle-steps per second (particle backends).
    pub fn particle_steps_per_second(&self) -> Option<f64> {
        match &self.scene {
            SceneSummary::Particles(p) => Some(p.particle_steps_per_second),
            SceneSummary::Continuum(_) => None,
        }
    }

    /// Wall seconds per simulated second (continuum backends).
    pub fn wall_seconds_per_simulated_second(&self) -> Option<f64> {
        match &self.scene {
            SceneSummary::Continuum(c) => Some(c.wall_seconds_per_simulated_second),
            SceneSummary::Particles(_) => None,
        }
    }

    /// A backend-specific entry (`extra` of particle, `details` of continuum results),
    /// e.g. `openfoam`, `mass_balance`, `liggghts_version`.
    pub fn detail(&self, key: &str) -> Option<&serde_json::Value> {
        match &self.scene {
            SceneSummary::Particles(p) => p.extra.get(key),
            SceneSummary::Continuum(c) => c.details.get(key),
        }
    }

    /// The model label of a continuum result.
    pub fn model(&self) -> Option<&str> {
        match &self.scene {
            SceneSummary::Continuum(c) => Some(&c.model),
            SceneSummary::Particles(_) => None,
        }
    }
}

/// Just enough of any `summary.json` (discharge or explicit-particles scene) to tell
/// whether a result is up to date.
#[derive(Clone, Debug, Deserialize)]
pub struct Provenance {
    pub case: String,
    pub case_hash: String,
    pub program_version: String,
}

impl Provenance {
    pub fn read(dir: &Path) -> Option<Provenance> {
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).ok()?).ok()
    }
}

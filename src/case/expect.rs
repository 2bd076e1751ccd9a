//! The `[expect]` table of a hard case (judged by `crate::expect`).

use serde::{Deserialize, Serialize};

/// What a hard case must do.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outcome {
    /// Runs to its end with finite results and conserves what it should.
    Completes,
    /// A silo whose flow stops (an arch over the orifice): recorded with the time and
    /// the fraction discharged.
    Arrested,
    /// Stops with an error naming the problem (`diagnosis`).
    Refused,
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Outcome::Completes => "completes",
            Outcome::Arrested => "arrested",
            Outcome::Refused => "refused",
        })
    }
}

/// The `[expect]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExpectSection {
    pub outcome: Outcome,
    /// `refused`: words the error message must contain (case-insensitive).
    pub diagnosis: Option<String>,
    /// `completes`, explicit-particle scenes: the largest rise of the mechanical energy
    /// relative to the energy dissipated over the run (default 0.01).
    pub max_energy_gain: Option<f64>,
    /// `completes`, explicit-particle scenes: the largest pair overlap met during the run,
    /// relative to the contact diameter (default 0.05).
    pub max_overlap: Option<f64>,
    /// `completes`, continuum: the largest relative mass-balance error (default 1e-6).
    pub max_mass_error: Option<f64>,
    /// Why this is the expected outcome.
    #[serde(default)]
    pub note: String,
}

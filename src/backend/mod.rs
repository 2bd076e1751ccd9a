//! Backends: one file per code that can run a case. Native solvers (`native_dem`,
//! `explicit`, `native_tfm`) and reference-code drivers (`liggghts`, `lammps`, `openfoam`,
//! `mfix`), which
//! write the same case for an established code, run it as a child process (`process`) and
//! parse its output into the types the native backends produce, so every result goes
//! through the same pipeline in `result`.

pub mod explicit;
pub mod lammps;
pub mod lammps_format;
pub mod liggghts;
pub mod mfix;
pub mod native_dem;
pub mod native_tfm;
pub mod openfoam;
pub mod openfoam_box;
pub mod openfoam_closures;
pub mod process;

use crate::case::AnyCase;
use crate::case::tfm::Gas;
use crate::options::RunOptions;
use anyhow::{Context, Result, bail};
use std::path::PathBuf;
use std::time::Duration;

/// Every backend, by the name the CLI, result directories and summaries use. No code
/// outside this enum matches backend names as strings.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Backend {
    /// The native DEM solver (`native_dem`; the explicit-particles scene too).
    NativeDem,
    /// The native two-fluid solver (`native_tfm`).
    NativeTfm,
    /// LIGGGHTS 3.8, discharging the native settled packing.
    Liggghts,
    /// LIGGGHTS 3.8, filling and discharging.
    LiggghtsFill,
    /// OpenFOAM's twoPhaseEulerFoam with the case's gas (air by default).
    OpenFoam,
    /// OpenFOAM with the nearly inert gas (ρ and μ 1/100 of air's).
    OpenFoamInert,
    /// LAMMPS (29 Sep 2021, GRANULAR), the homogeneous-shear scene.
    Lammps,
    /// MFIX 21.3 (the user's own `mfixsolver`), dry: the code the paper used.
    Mfix,
}

/// Which kind of case a backend runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CaseKind {
    Dem,
    Tfm,
}

impl CaseKind {
    pub fn of(case: &AnyCase) -> CaseKind {
        match case {
            AnyCase::Dem(_) => CaseKind::Dem,
            AnyCase::Tfm(_) => CaseKind::Tfm,
        }
    }
}

/// Options of the reference-code drivers.
#[derive(Clone, Copy, Debug)]
pub struct ReferenceOptions {
    /// MPI ranks (`mpirun -np N`; 1 runs the tool directly).
    pub ranks: usize,
    /// Wall-clock limit of one reference run.
    pub timeout: Duration,
    /// OpenFOAM: re-parse the kept case directory instead of running the solver.
    pub reanalyse: bool,
}

impl Default for ReferenceOptions {
    fn default() -> Self {
        ReferenceOptions {
            ranks: 1,
            timeout: Duration::from_secs(48 * 3600),
            reanalyse: false,
        }
    }
}

impl Backend {
    pub const ALL: [Backend; 8] = [
        Backend::NativeDem,
        Backend::NativeTfm,
        Backend::Liggghts,
        Backend::LiggghtsFill,
        Backend::OpenFoam,
        Backend::OpenFoamInert,
        Backend::Lammps,
        Backend::Mfix,
    ];

    /// The result directory's name, as in `OUT/<case>/<name>/`.
    pub fn name(self) -> &'static str {
        match self {
            Backend::NativeDem => "native-dem",
            Backend::NativeTfm => "native-tfm",
            Backend::Liggghts => "liggghts",
            Backend::LiggghtsFill => "liggghts-fill",
            Backend::OpenFoam => "openfoam",
            Backend::OpenFoamInert => "openfoam-inert",
            Backend::Lammps => "lammps",
            Backend::Mfix => "mfix",
        }
    }

    /// The kind of case the backend runs.
    pub fn runs(self) -> CaseKind {
        match self {
            Backend::NativeDem | Backend::Liggghts | Backend::LiggghtsFill | Backend::Lammps => {
                CaseKind::Dem
            }
            Backend::NativeTfm | Backend::OpenFoam | Backend::OpenFoamInert | Backend::Mfix => {
                CaseKind::Tfm
            }
        }
    }

    /// Why this backend cannot run `case`'s scene, if it cannot (the OpenFOAM driver
    /// writes silos and the ladder's boxes, a box only where its bed starts below
    /// OpenFOAM's alphaMax).
    pub fn unsupported(self, case: &AnyCase) -> Option<String> {
        match (self, case) {
            (Backend::OpenFoam | Backend::OpenFoamInert, AnyCase::Tfm(t)) if t.is_box() => {
                openfoam_box::unsupported(t)
            }
            _ => None,
        }
    }

    /// Where this backend's per-sample box stress of the shear scene comes from (the shear
    /// comparison says it): LAMMPS's own virial, read from its thermo table by
    /// `backend::lammps`; the native solver's contacts through
    /// `analysis::particle_stress::box_stress`.
    pub fn shear_stress_source(self) -> &'static str {
        match self {
            Backend::Lammps => {
                "from LAMMPS's `compute pressure` about the streaming velocity (its own virial)"
            }
            _ => "from its contacts through `particle_stress::box_stress`",
        }
    }

    /// One of this program's own solvers (its results go into suite tables).
    pub fn is_native(self) -> bool {
        matches!(self, Backend::NativeDem | Backend::NativeTfm)
    }

    /// Keeps a reference-code case directory that `--reanalyse` can parse again.
    pub fn can_reanalyse(self) -> bool {
        matches!(self, Backend::OpenFoam | Backend::OpenFoamInert)
    }

    /// The gas an OpenFOAM backend overrides the case's with (None: the case's own).
    pub fn openfoam_gas(self) -> Option<Gas> {
        match self {
            Backend::OpenFoamInert => Some(Gas::NearlyInert),
            _ => None,
        }
    }

    /// The concrete backend a name on the command line means for a case: `native` is the
    /// native solver of the case's kind.
    pub fn for_case(requested: &str, case: &AnyCase) -> Result<Backend> {
        let kind = CaseKind::of(case);
        let b = match requested {
            "native" => match kind {
                CaseKind::Dem => Backend::NativeDem,
                CaseKind::Tfm => Backend::NativeTfm,
            },
            other => other.parse()?,
        };
        if b.runs() != kind {
            match kind {
                CaseKind::Tfm => bail!(
                    "{}: backend `{b}` does not run two-fluid cases (use native-tfm, openfoam or mfix)",
                    case.name()
                ),
                CaseKind::Dem => bail!(
                    "{}: backend `{b}` does not run DEM cases (use native-dem or liggghts)",
                    case.name()
                ),
            }
        }
        Ok(b)
    }

    /// Runs `case` on this backend and returns the committed result directory.
    pub fn run(
        self,
        case: &AnyCase,
        opts: &RunOptions,
        refs: &ReferenceOptions,
    ) -> Result<PathBuf> {
        let b = self.name();
        crate::output::check_writable(&opts.out).with_context(|| {
            format!(
                "--out {}: results cannot be written there",
                opts.out.display()
            )
        })?;
        if let Some(why) = self.unsupported(case) {
            bail!("{why}");
        }
        let _lock = crate::output::ResultLock::acquire(&opts.out.join(case.name()).join(b))?;
        match (self, case) {
            (Backend::NativeDem, AnyCase::Dem(c)) => native_dem::run_case(c, opts)
                .with_context(|| format!("case `{}` ({})", c.name, c.source)),
            (Backend::Liggghts | Backend::LiggghtsFill, AnyCase::Dem(c)) => {
                let run = if self == Backend::LiggghtsFill {
                    liggghts::run_silo_case_with_fill
                } else {
                    liggghts::run_silo_case
                };
                run(c, opts, refs.ranks, refs.timeout)
                    .with_context(|| format!("case `{}` ({}), backend {b}", c.name, c.source))
            }
            (Backend::Lammps, AnyCase::Dem(c)) => lammps::run_shear_case(c, opts, refs.timeout)
                .with_context(|| format!("case `{}` ({}), backend {b}", c.name, c.source)),
            (Backend::NativeTfm, AnyCase::Tfm(t)) => native_tfm::run_tfm_case(t, opts)
                .with_context(|| format!("case `{}` ({}), backend {b}", t.name, t.source)),
            (Backend::OpenFoam | Backend::OpenFoamInert, AnyCase::Tfm(t)) if t.is_box() => {
                openfoam_box::run_openfoam_box(t, opts, self, refs.timeout)
                    .with_context(|| format!("case `{}` ({}), backend {b}", t.name, t.source))
            }
            (Backend::OpenFoam | Backend::OpenFoamInert, AnyCase::Tfm(t)) if refs.reanalyse => {
                openfoam::reanalyse_openfoam_case(t, opts, self)
                    .with_context(|| format!("case `{}` ({}), re-analysing {b}", t.name, t.source))
            }
            (Backend::OpenFoam | Backend::OpenFoamInert, AnyCase::Tfm(t)) => {
                openfoam::run_openfoam_case(t, opts, self, refs.ranks, refs.timeout)
                    .with_context(|| format!("case `{}` ({}), backend {b}", t.name, t.source))
            }
            (Backend::Mfix, AnyCase::Tfm(t)) => mfix::run_mfix_case(t, opts, refs.timeout)
                .with_context(|| format!("case `{}` ({}), backend {b}", t.name, t.source)),
            _ => bail!(
                "{}: backend `{b}` does not run this kind of case",
                case.name()
            ),
        }
    }
}

impl std::fmt::Display for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Backend {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Backend> {
        Backend::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .with_context(|| {
                let names: Vec<&str> = Backend::ALL.iter().map(|b| b.name()).collect();
                let hint = names
                    .iter()
                    .chain(std::iter::once(&"native"))
                    .map(|n| (edit_distance(s, n), *n))
                    .min()
                    .filter(|(d, _)| *d <= 3)
                    .map(|(_, n)| format!("did you mean `{n}`? "))
                    .unwrap_or_default();
                format!(
                    "unknown backend `{s}`: {hint}known: native, {}",
                    names.join(", ")
                )
            })
    }
}

/// Levenshtein distance, for "did you mean" (a handful of short names: no crate needed).
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            cur[j + 1] = (prev[j] + usize::from(ca != *cb))
                .min(prev[j + 1] + 1)
                .min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

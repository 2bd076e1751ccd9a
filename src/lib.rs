//! silo-verify: how far apart are particle (DEM) and continuum predictions of a silo
//! discharge? See the README for the data flow and the case format.
//!
//! Layers, imports pointing down only (checked by `tests/layers.rs`):
//! * numerics — `dem`, `tfm`, `analysis`: plain parameter structs in, numbers out; no
//!   files, processes or case formats.
//! * `output` — writers (VTK, HDF5, SVG, atomic directories) and the progress bar.
//! * `case` — case and suite files into the numerics' parameter structs.
//! * `options` — what a run needs that is not physics.
//! * `result` — the typed summary and the two observable pipelines (particles,
//!   continuum) every backend's run goes through.
//! * `backend` — one file per backend, `enum Backend`, child processes.
//! * `report` — comparisons and gates; `bench` — side-by-side speed.
//! * the binary (`src/main.rs`) — the CLI, one small function per command.

pub mod analysis;
pub mod assess;
pub mod backend;
pub mod bench;
pub mod case;
pub mod dem;
pub mod expect;
pub mod figures;
pub mod ladder;
pub mod options;
pub mod output;
pub mod page;
pub mod regime_map;
pub mod report;
pub mod result;
pub mod sweep;
pub mod tfm;

//! silo-verify: how far apart are particle (DEM) and continuum predictions of a silo
//! discharge? See the README for the data flow and the case format.
//!
//! Numerics (`dem`, `analysis`) never touch files; `case`, `run`, `explicit` and `output`
//! do the I/O; the binary (`src/main.rs`) is the CLI.

pub mod analysis;
pub mod bench;
pub mod case;
pub mod dem;
pub mod explicit;
pub mod output;
pub mod reference;
pub mod report;
pub mod run;
pub mod tfm;

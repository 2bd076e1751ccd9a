//! Options of a run that are not physics: where results go, threads, the packing cache,
//! the command line recorded in every summary. Shared by every backend and result writer.

use std::path::PathBuf;

/// Options of a run that are not physics.
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub out: PathBuf,
    pub threads: usize,
    pub quiet: bool,
    /// Directory of cached settled packings.
    pub packing_cache: PathBuf,
    /// Command line, recorded in the summary.
    pub command: String,
}

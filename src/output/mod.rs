//! Writers: VTK XML (ParaView), HDF5 (h5py), CSV, SVG plots, and atomic result directories.

pub mod h5;
pub mod progress;
pub mod svg;
pub mod vtk;

use std::path::{Path, PathBuf};

/// A result directory written atomically: everything goes into `<final>.partial` and the
/// directory is renamed into place by [`AtomicDir::commit`]. An interrupted run leaves only
/// the `.partial` directory, never a complete-looking result.
pub struct AtomicDir {
    pub tmp: PathBuf,
    pub target: PathBuf,
}

impl AtomicDir {
    pub fn create(target: &Path) -> std::io::Result<Self> {
        let mut name = target.file_name().unwrap_or_default().to_os_string();
        name.push(".partial");
        let tmp = target.with_file_name(name);
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp)?;
        }
        std::fs::create_dir_all(&tmp)?;
        Ok(AtomicDir {
            tmp,
            target: target.to_path_buf(),
        })
    }
    pub fn path(&self, file: &str) -> PathBuf {
        self.tmp.join(file)
    }
    /// Replaces any previous result with this one.
    pub fn commit(self) -> std::io::Result<PathBuf> {
        if self.target.exists() {
            std::fs::remove_dir_all(&self.target)?;
        }
        std::fs::rename(&self.tmp, &self.target)?;
        Ok(self.target)
    }
}

/// Writes a file atomically (temporary file in the same directory, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let mut tmp = tempfile_in(dir, path)?;
    use std::io::Write;
    tmp.1.write_all(bytes)?;
    tmp.1.sync_all()?;
    std::fs::rename(&tmp.0, path)
}

fn tempfile_in(dir: &Path, path: &Path) -> std::io::Result<(PathBuf, std::fs::File)> {
    let name = format!(
        ".{}.tmp{}",
        path.file_name().unwrap_or_default().to_string_lossy(),
        std::process::id()
    );
    let p = dir.join(name);
    Ok((p.clone(), std::fs::File::create(p)?))
}

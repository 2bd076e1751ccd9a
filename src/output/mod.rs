//! Writers: VTK XML (ParaView), HDF5 (h5py), CSV, SVG plots, and atomic result directories.

pub mod h5;
pub mod progress;
pub mod stl;
pub mod svg;
pub mod vtk;

use std::path::{Path, PathBuf};

/// A result directory written atomically: everything goes into
/// `<final>.partial-<pid>` and the directory is renamed into place by
/// [`AtomicDir::commit`]. An interrupted run leaves only its own `.partial-<pid>`
/// directory, never a complete-looking result; two processes never share a partial
/// directory (see also [`ResultLock`]).
pub struct AtomicDir {
    pub tmp: PathBuf,
    pub target: PathBuf,
}

impl AtomicDir {
    pub fn create(target: &Path) -> std::io::Result<Self> {
        let tmp = sibling(target, &format!("partial-{}", std::process::id()));
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp).map_err(|e| with_path(e, &tmp))?;
        }
        std::fs::create_dir_all(&tmp).map_err(|e| with_path(e, &tmp))?;
        Ok(AtomicDir {
            tmp,
            target: target.to_path_buf(),
        })
    }
    pub fn path(&self, file: &str) -> PathBuf {
        self.tmp.join(file)
    }
    /// Writes `file` in the partial directory; an error names the path.
    pub fn write(&self, file: &str, bytes: impl AsRef<[u8]>) -> std::io::Result<()> {
        let p = self.path(file);
        std::fs::write(&p, bytes).map_err(|e| with_path(e, &p))
    }
    /// Replaces any previous result with this one, by renames only: the old result is
    /// moved aside, the new one moved in, then the old one deleted.
    pub fn commit(self) -> std::io::Result<PathBuf> {
        let old = sibling(&self.target, &format!("old-{}", std::process::id()));
        let had_old = self.target.exists();
        if had_old {
            std::fs::rename(&self.target, &old).map_err(|e| with_path(e, &self.target))?;
        }
        if let Err(e) = std::fs::rename(&self.tmp, &self.target) {
            // put the previous result back rather than leave none
            if had_old {
                let _ = std::fs::rename(&old, &self.target);
            }
            return Err(with_path(e, &self.target));
        }
        if had_old {
            std::fs::remove_dir_all(&old).map_err(|e| with_path(e, &old))?;
        }
        Ok(self.target.clone())
    }
}

/// `<dir>/<name>.<suffix>` beside `path`.
fn sibling(path: &Path, suffix: &str) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".");
    name.push(suffix);
    path.with_file_name(name)
}

/// `s` on one line with control characters replaced by `?`, for comments and labels in
/// generated decks and dictionaries: whatever a string holds, it cannot start a line of
/// its own (defence in depth behind `case::check_name`).
pub fn one_line(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_control() { '?' } else { c })
        .collect()
}

/// The OS error with the path it concerns (bare OS messages name no file).
pub fn with_path(e: std::io::Error, path: &Path) -> std::io::Error {
    std::io::Error::new(e.kind(), format!("{}: {e}", path.display()))
}

/// An exclusive lock on one result directory (`<dir>.lock`, `flock`), held for a whole
/// run: a second run of the same case and backend into the same output folder fails at
/// once, before computing anything, instead of racing the first. Released on drop (and
/// by the OS when the process dies).
pub struct ResultLock {
    _file: std::fs::File,
    pub path: PathBuf,
}

impl ResultLock {
    pub fn acquire(target: &Path) -> std::io::Result<ResultLock> {
        let path = sibling(target, "lock");
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| with_path(e, dir))?;
        }
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|e| with_path(e, &path))?;
        use std::os::fd::AsRawFd;
        // SAFETY: flock on a descriptor this struct owns.
        let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if rc != 0 {
            return Err(std::io::Error::new(
                std::io::ErrorKind::WouldBlock,
                format!(
                    "another silo-verify run is writing {} (lock {}); wait for it to finish or use another --out",
                    target.display(),
                    path.display()
                ),
            ));
        }
        Ok(ResultLock { _file: file, path })
    }
}

/// Checks that results can be written under `out` before anything is computed: creates it
/// and writes and removes a probe file; the error names the path.
pub fn check_writable(out: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(out).map_err(|e| with_path(e, out))?;
    let probe = out.join(format!(".write-probe-{}", std::process::id()));
    std::fs::write(&probe, b"probe").map_err(|e| with_path(e, &probe))?;
    std::fs::remove_file(&probe).map_err(|e| with_path(e, &probe))
}

/// Writes a file atomically (temporary file in the same directory, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| with_path(e, dir))?;
    let (tmp, mut file) = tempfile_in(dir, path).map_err(|e| with_path(e, dir))?;
    use std::io::Write;
    let written = file
        .write_all(bytes)
        .and_then(|_| file.sync_all())
        .and_then(|_| std::fs::rename(&tmp, path));
    if let Err(e) = written {
        // a full or read-only disk leaves no temporary file behind
        let _ = std::fs::remove_file(&tmp);
        return Err(with_path(e, path));
    }
    Ok(())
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

/// The header of a contact dump (`contacts.csv`, `snapshots/contacts_*.csv`).
pub const CONTACT_COLUMNS: &str = "time,id_i,id_j,xc,yc,zc,fx,fy,fz,overlap";

/// Rows of a contact dump for one frame: particle ids (id_j = -1 for a wall), the contact
/// point (d), the force on particle i (m g) and the normal overlap δ (d: a_i + a_j − r_ij
/// for a pair, a_i − distance for a wall). Appended to `out`.
pub fn contact_rows(frame: &crate::analysis::ParticleFrame, out: &mut String) {
    use std::fmt::Write as _;
    let Some(contacts) = &frame.contacts else {
        return;
    };
    for c in contacts {
        let i = c.i as usize;
        let xc = frame.pos[i] + c.branch_i;
        let (id_j, overlap) = match c.j {
            Some(j) => {
                let j = j as usize;
                let r = (c.branch_i - c.branch_j).norm();
                (frame.id[j] as i64, frame.radius[i] + frame.radius[j] - r)
            }
            None => (-1, frame.radius[i] - c.branch_i.norm()),
        };
        let f = c.force_on_i;
        let _ = writeln!(
            out,
            "{},{},{id_j},{},{},{},{},{},{},{overlap}",
            frame.time, frame.id[i], xc.x, xc.y, xc.z, f.x, f.y, f.z
        );
    }
}

/// `&`, `<`, `>`, `"` and `'` as entities: text safe in HTML and SVG element content and in
/// double- or single-quoted attributes (the report pages and the plots).
pub fn escape_markup(t: &str) -> String {
    let mut s = String::with_capacity(t.len());
    for c in t.chars() {
        match c {
            '&' => s.push_str("&amp;"),
            '<' => s.push_str("&lt;"),
            '>' => s.push_str("&gt;"),
            '"' => s.push_str("&quot;"),
            '\'' => s.push_str("&#39;"),
            c => s.push(c),
        }
    }
    s
}

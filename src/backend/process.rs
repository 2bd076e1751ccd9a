//! Child processes of the reference drivers: PATH lookup and the root check, shared by
//! every driver.
/// The first `tool` in the directories of a PATH-like list.
pub(crate) fn on_path(path: &std::ffi::OsStr, tool: &str) -> Option<std::path::PathBuf> {
    std::env::split_paths(path)
        .map(|d| d.join(tool))
        .find(|p| p.is_file())
}

/// Running as root (mpirun then needs `--allow-run-as-root`).
pub(crate) fn is_root() -> bool {
    std::process::Command::new("id")
        .arg("-u")
        .output()
        .map(|o| o.stdout.starts_with(b"0"))
        .unwrap_or(false)
}

//! Child processes of the reference drivers, handled once for every driver: PATH lookup,
//! the root check, spawning with a log, supervision with a timeout, and cleanup.
//!
//! Each tool runs in a process group of its own (`mpirun` and its ranks included), with
//! `PR_SET_PDEATHSIG` so that it dies with silo-verify even when silo-verify is killed
//! with SIGKILL. A timeout, an error, SIGINT or SIGTERM of silo-verify while the tool
//! runs, or dropping the [`Running`] handle terminates the whole group (SIGTERM, then
//! SIGKILL after a grace period) and reaps it: no reference process outlives the run that
//! started it. Outside a supervised tool the signals keep their default action.

use anyhow::{Context, Result, bail};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The first `tool` in the directories of a PATH-like list.
pub(crate) fn on_path(path: &std::ffi::OsStr, tool: &str) -> Option<PathBuf> {
    std::env::split_paths(path)
        .map(|d| d.join(tool))
        .find(|p| p.is_file())
}

/// A reference tool's executable: the path in the environment variable `var` when set (an
/// error if it is not a file), else `tool` on `path`; `install` says how to get it.
pub(crate) fn find_tool(
    var: (&str, Option<std::ffi::OsString>),
    path: &std::ffi::OsStr,
    tool: &str,
    install: &str,
) -> anyhow::Result<PathBuf> {
    let (name, value) = var;
    if let Some(p) = value {
        let p = PathBuf::from(p);
        if p.is_file() {
            return Ok(p);
        }
        anyhow::bail!(
            "{name}={} is not a file; unset it or point it at the {tool} binary",
            p.display()
        );
    }
    on_path(path, tool).ok_or_else(|| {
        anyhow::anyhow!("`{tool}` is not on PATH; {install}, or set {name}=/path/to/{tool}")
    })
}

/// Running as root (mpirun then needs `--allow-run-as-root`).
pub(crate) fn is_root() -> bool {
    // SAFETY: geteuid has no preconditions and cannot fail.
    unsafe { libc::geteuid() == 0 }
}

/// The SIGINT/SIGTERM state: `interrupted` is set by either signal; while no tool is
/// supervised (`idle`), the signal's default action runs (the process ends, as a native run
/// should); while one is, the supervisor sees `interrupted`, stops the tool's group and fails
/// the run. A second signal while the first is handled exits at once (status 130).
struct Signals {
    interrupted: Arc<AtomicBool>,
    idle: Arc<AtomicBool>,
}

fn signals() -> &'static Signals {
    static S: std::sync::OnceLock<Signals> = std::sync::OnceLock::new();
    S.get_or_init(|| {
        let s = Signals {
            interrupted: Arc::new(AtomicBool::new(false)),
            idle: Arc::new(AtomicBool::new(true)),
        };
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            let _ = signal_hook::flag::register_conditional_default(sig, s.idle.clone());
            let _ =
                signal_hook::flag::register_conditional_shutdown(sig, 130, s.interrupted.clone());
            let _ = signal_hook::flag::register(sig, s.interrupted.clone());
        }
        s
    })
}

/// Installs the SIGINT/SIGTERM handlers (idempotent). Called before a tool is spawned.
pub fn watch_signals() {
    let _ = signals();
}

/// True once SIGINT or SIGTERM arrived while a tool was supervised.
pub fn interrupted() -> bool {
    signals().interrupted.load(Ordering::SeqCst)
}

/// Marks a tool as supervised for its lifetime (signals then stop the tool, not the
/// process at once).
struct Supervising;

impl Supervising {
    fn start() -> Supervising {
        signals().idle.store(false, Ordering::SeqCst);
        Supervising
    }
}

impl Drop for Supervising {
    fn drop(&mut self) {
        signals().idle.store(true, Ordering::SeqCst);
    }
}

/// A spawned tool: its process group is terminated when this is dropped.
pub struct Running {
    child: std::process::Child,
    /// What ran, for messages (`LIGGGHTS`, `OpenFOAM blockMesh`).
    pub label: String,
    pub log: PathBuf,
    done: bool,
}

/// Starts `cmd` in its own process group with stdout and stderr appended to `log`, stdin
/// closed, and the parent-death signal set.
pub fn spawn(mut cmd: Command, label: &str, log: &Path) -> Result<Running> {
    watch_signals();
    let f = std::fs::File::create(log)
        .with_context(|| format!("creating the log {}", log.display()))?;
    cmd.stdout(f.try_clone()?)
        .stderr(f)
        .stdin(Stdio::null())
        .process_group(0);
    // SAFETY: prctl is async-signal-safe; it only sets a flag of the child process.
    unsafe {
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL as libc::c_ulong);
            Ok(())
        });
    }
    let child = cmd
        .spawn()
        .with_context(|| format!("starting {label} ({:?})", cmd.get_program()))?;
    Ok(Running {
        child,
        label: label.to_string(),
        log: log.to_path_buf(),
        done: false,
    })
}

/// How a supervised tool ended.
#[derive(Debug)]
pub enum Ended {
    /// It exited by itself.
    Exited(ExitStatus),
    /// `on_tick` asked to stop it (e.g. the discharge reached its stop fraction); the group
    /// was terminated.
    Stopped,
}

/// What `on_tick` tells [`Running::supervise`].
pub enum Tick {
    Continue,
    Stop,
}

impl Running {
    /// The process-group id (the child's pid, as it leads its group).
    fn pgid(&self) -> libc::pid_t {
        self.child.id() as libc::pid_t
    }

    /// Waits for the tool, calling `on_tick` every `every`; past `timeout` (from `start`)
    /// or on SIGINT/SIGTERM the group is terminated and an error names the tool and its log.
    /// An error from `on_tick` terminates the group too.
    pub fn supervise(
        &mut self,
        start: Instant,
        timeout: Duration,
        every: Duration,
        mut on_tick: impl FnMut() -> Result<Tick>,
    ) -> Result<Ended> {
        let _supervising = Supervising::start();
        loop {
            if let Some(st) = self.child.try_wait()? {
                self.done = true;
                // ranks or helpers the tool left in its group go too
                self.kill_group();
                return Ok(Ended::Exited(st));
            }
            if interrupted() {
                self.terminate();
                bail!(
                    "interrupted: {} stopped (log: {}); no result written",
                    self.label,
                    self.log.display()
                );
            }
            if start.elapsed() > timeout {
                self.terminate();
                bail!(
                    "{} ran past its timeout of {:.0} s (log: {}); no result written; raise --timeout",
                    self.label,
                    timeout.as_secs_f64(),
                    self.log.display()
                );
            }
            match on_tick() {
                Ok(Tick::Continue) => {}
                Ok(Tick::Stop) => {
                    self.terminate();
                    return Ok(Ended::Stopped);
                }
                Err(e) => {
                    self.terminate();
                    return Err(e);
                }
            }
            std::thread::sleep(every);
        }
    }

    fn kill_group(&self) {
        // SAFETY: kill with a negative pid signals the group we created; it has no memory
        // effects in this process.
        unsafe {
            libc::kill(-self.pgid(), libc::SIGKILL);
        }
    }

    /// SIGTERM to the group, SIGKILL after a grace period of 2 s, and the child reaped.
    pub fn terminate(&mut self) {
        if self.done {
            return;
        }
        // SAFETY: as in kill_group.
        unsafe {
            libc::kill(-self.pgid(), libc::SIGTERM);
        }
        let grace = Instant::now();
        while grace.elapsed() < Duration::from_secs(2) {
            if let Ok(Some(_)) = self.child.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        self.kill_group();
        let _ = self.child.wait();
        self.done = true;
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        self.terminate();
    }
}

/// The complete lines a growing text file (a log, function-object output) gained since
/// the last call.
pub struct LogTail {
    pub path: PathBuf,
    pub offset: u64,
}

impl LogTail {
    pub fn read_new(&mut self) -> String {
        use std::io::{Read, Seek, SeekFrom};
        let Ok(mut f) = std::fs::File::open(&self.path) else {
            return String::new();
        };
        let mut buf = Vec::new();
        if f.seek(SeekFrom::Start(self.offset)).is_err() || f.read_to_end(&mut buf).is_err() {
            return String::new();
        }
        let complete = buf.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
        self.offset += complete as u64;
        String::from_utf8_lossy(&buf[..complete]).into_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Running or sleeping (a zombie waiting for init to reap it counts as gone).
    fn alive(pid: i32) -> bool {
        std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .map(|s| {
                let state = s.rsplit(')').next().unwrap_or("").trim_start();
                !state.starts_with('Z') && !state.starts_with('X')
            })
            .unwrap_or(false)
    }

    #[test]
    fn a_timeout_kills_the_whole_group_even_when_it_ignores_sigterm() {
        let dir = tempfile::tempdir().unwrap();
        let pidfile = dir.path().join("pids");
        // a tool that ignores SIGTERM and starts a grandchild that does too
        let mut cmd = Command::new("sh");
        cmd.arg("-c").arg(format!(
            "trap '' TERM; sh -c \"trap '' TERM; echo \\$\\$ >> {p}; sleep 60\" & echo $$ >> {p}; sleep 60",
            p = pidfile.display()
        ));
        let mut run = spawn(cmd, "fake tool", &dir.path().join("log")).unwrap();
        let start = Instant::now();
        let e = run
            .supervise(
                start,
                Duration::from_millis(300),
                Duration::from_millis(20),
                || Ok(Tick::Continue),
            )
            .unwrap_err();
        assert!(format!("{e}").contains("timeout"), "{e}");
        let pids: Vec<i32> = std::fs::read_to_string(&pidfile)
            .unwrap()
            .lines()
            .map(|l| l.trim().parse().unwrap())
            .collect();
        assert_eq!(pids.len(), 2, "{pids:?}");
        std::thread::sleep(Duration::from_millis(100));
        for p in pids {
            assert!(!alive(p), "process {p} of the group survived");
        }
    }

    #[test]
    fn dropping_the_handle_stops_the_tool() {
        let dir = tempfile::tempdir().unwrap();
        let mut cmd = Command::new("sleep");
        cmd.arg("60");
        let run = spawn(cmd, "sleep", &dir.path().join("log")).unwrap();
        let pid = run.child.id() as i32;
        drop(run);
        assert!(!alive(pid));
    }
}

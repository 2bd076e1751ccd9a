//! Progress of a long run: a bar on a terminal; on a batch job's log (stderr not a
//! terminal) one line every `SILO_VERIFY_PROGRESS_SECONDS` (default 30 s), as LIGGGHTS and
//! OpenFOAM users expect from a queued run; nothing with `--quiet`.

use crate::dem::silo::Progress;
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// Seconds between log lines when stderr is not a terminal.
fn log_interval() -> Duration {
    std::env::var("SILO_VERIFY_PROGRESS_SECONDS")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s >= 0.0)
        .map_or(Duration::from_secs(30), Duration::from_secs_f64)
}

/// Log lines for a run whose stderr is a file or a pipe.
struct LogLines {
    case: String,
    every: Duration,
    start: Instant,
    /// Start of the current phase (fill, relax, discharge, ...): the ETA extrapolates the
    /// phase's own pace, not the whole run's.
    phase_start: Instant,
    last: Option<Instant>,
}

impl LogLines {
    /// Seconds left in the phase at fraction `frac` done, at the phase's pace so far; None
    /// before 1 % (no pace yet).
    fn eta_seconds(&self, frac: f64, now: Instant) -> Option<f64> {
        let phase = now.duration_since(self.phase_start).as_secs_f64();
        (frac > 0.01).then(|| phase * (1.0 - frac) / frac)
    }
}

/// A progress display with indicatif's interface where the code uses it: the position
/// out of the length, a message, finish. The bar keeps its state even when hidden; the log
/// lines read it from there.
pub struct RunProgress {
    bar: indicatif::ProgressBar,
    log: Option<LogLines>,
}

pub fn progress_bar(quiet: bool, case: &str) -> RunProgress {
    let terminal = std::io::stderr().is_terminal();
    let bar = if quiet || !terminal {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(1000);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{prefix:>18} {wide_bar} {msg} [{elapsed_precise}, eta {eta}]",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    };
    bar.set_prefix(case.to_string());
    bar.set_length(1000); // positions are per mille unless set_length says otherwise
    RunProgress {
        bar,
        log: (!quiet && !terminal).then(|| LogLines {
            case: case.to_string(),
            every: log_interval(),
            start: Instant::now(),
            phase_start: Instant::now(),
            last: None,
        }),
    }
}

impl RunProgress {
    pub fn set_length(&mut self, n: u64) {
        self.bar.set_length(n.max(1));
    }
    /// A new phase: the bar (and its ETA) and the log's phase clock start again.
    pub fn reset(&mut self) {
        self.bar.reset();
        if let Some(l) = self.log.as_mut() {
            l.phase_start = Instant::now();
        }
    }
    pub fn position(&self) -> u64 {
        self.bar.position()
    }
    pub fn set_position(&mut self, p: u64) {
        self.bar.set_position(p);
        self.log_line();
    }
    pub fn set_message(&mut self, m: String) {
        self.bar.set_message(m);
    }
    pub fn finish_and_clear(&self) {
        self.bar.finish_and_clear();
        if let Some(l) = &self.log {
            eprintln!(
                "{}: done after {:.0} s",
                l.case,
                l.start.elapsed().as_secs_f64()
            );
        }
    }

    /// One line on the log when the interval has passed since the last one.
    fn log_line(&mut self) {
        let Some(l) = self.log.as_mut() else {
            return;
        };
        let now = Instant::now();
        if l.last.is_some_and(|t| now - t < l.every) {
            return;
        }
        l.last = Some(now);
        let length = self.bar.length().unwrap_or(1).max(1);
        let frac = (self.bar.position() as f64 / length as f64).clamp(0.0, 1.0);
        let elapsed = l.start.elapsed().as_secs_f64();
        let eta = l
            .eta_seconds(frac, now)
            .map_or(String::new(), |s| format!(", phase eta {s:.0} s"));
        eprintln!(
            "{}: {:.1} % {} (elapsed {elapsed:.0} s{eta})",
            l.case,
            100.0 * frac,
            self.bar.message()
        );
    }
}

/// The progress of a particle run, by phase (fill, relax, discharge, a reference code).
pub struct ProgressUi {
    bar: RunProgress,
    phase: &'static str,
}

impl ProgressUi {
    pub fn new(quiet: bool, case: &str) -> Self {
        ProgressUi {
            bar: progress_bar(quiet, case),
            phase: "",
        }
    }
    /// One report: the bar's position is the phase's fraction done, out of 1000, and
    /// never moves back within a phase (a stray log line cannot reset it).
    pub fn update(&mut self, p: Progress) {
        if p.phase != self.phase {
            self.phase = p.phase;
            self.bar.reset();
            self.bar.set_length(1000);
        }
        self.bar.set_message(format!(
            "{} t={:.1} particles={}",
            p.phase, p.time, p.particles
        ));
        let pos = (p.done.clamp(0.0, 1.0) * 1000.0) as u64;
        if pos >= self.bar.position() {
            self.bar.set_position(pos);
        }
    }
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_log_eta_follows_the_current_phase_not_the_whole_run() {
        let now = Instant::now();
        let ago = |s| now.checked_sub(Duration::from_secs(s)).unwrap_or(now);
        let l = LogLines {
            case: "c".into(),
            every: Duration::ZERO,
            start: ago(100), // a 90 s fill, then 10 s of discharge half done
            phase_start: ago(10),
            last: None,
        };
        let eta = l.eta_seconds(0.5, now).unwrap();
        assert!((eta - 10.0).abs() < 0.5, "{eta}");
        assert!(l.eta_seconds(0.005, now).is_none());
    }
}

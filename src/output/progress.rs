//! The progress bar every long run shows on the terminal (hidden with `--quiet`).

use crate::dem::silo::Progress;

pub fn progress_bar(quiet: bool, case: &str) -> indicatif::ProgressBar {
    let bar = if quiet {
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
    bar
}

pub struct ProgressUi {
    bar: indicatif::ProgressBar,
    phase: &'static str,
}

impl ProgressUi {
    pub fn new(quiet: bool, case: &str) -> Self {
        ProgressUi {
            bar: progress_bar(quiet, case),
            phase: "",
        }
    }
    pub fn update(&mut self, p: Progress) {
        if p.phase != self.phase {
            self.phase = p.phase;
            self.bar.reset();
            self.bar.set_length((p.end_time * 100.0).max(1.0) as u64);
        }
        self.bar.set_position((p.time * 100.0) as u64);
        self.bar.set_message(format!(
            "{} t={:.1} particles={}",
            p.phase, p.time, p.particles
        ));
    }
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

//! Progress bars on stderr (indicatif) for the long commands.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rulesim_schemas::batch::BatchRow;

/// The cores this process may use (1 when unknown): the default number of batch workers.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// A bar for a batch: episodes done of those to do, the measured episodes per minute and the
/// ETA from it, the last variant and scenario. Without a terminal (a log) the same figures go
/// to the log every tenth episode and at the end.
pub struct BatchBar {
    bar: ProgressBar,
    start: Instant,
    todo: AtomicU64,
    done: AtomicU64,
}

impl BatchBar {
    /// A visible bar, or a hidden one.
    pub fn new(visible: bool) -> Self {
        let bar = if visible {
            let b = ProgressBar::new(0);
            b.set_style(
                ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:40}] {pos}/{len} episodes, {msg}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
            );
            b
        } else {
            ProgressBar::hidden()
        };
        BatchBar {
            bar,
            start: Instant::now(),
            todo: AtomicU64::new(0),
            done: AtomicU64::new(0),
        }
    }

    /// Episodes per minute so far and the ETA (s) at that rate.
    pub fn rate(&self) -> (f64, f64) {
        let done = self.done.load(Ordering::Relaxed);
        let todo = self.todo.load(Ordering::Relaxed);
        let minutes = self.start.elapsed().as_secs_f64() / 60.0;
        let per_min = if minutes > 0.0 {
            done as f64 / minutes
        } else {
            0.0
        };
        let eta_s = if per_min > 0.0 {
            todo.saturating_sub(done) as f64 / per_min * 60.0
        } else {
            f64::INFINITY
        };
        (per_min, eta_s)
    }
}

/// A duration in seconds as `1h02m03s` / `2m03s` / `3s` (`?` when unknown).
fn hms(s: f64) -> String {
    if !s.is_finite() {
        return "?".into();
    }
    let s = s.round() as u64;
    match (s / 3600, s / 60 % 60, s % 60) {
        (0, 0, sec) => format!("{sec}s"),
        (0, m, sec) => format!("{m}m{sec:02}s"),
        (h, m, sec) => format!("{h}h{m:02}m{sec:02}s"),
    }
}

impl rulesim_eval::Progress for BatchBar {
    fn start(&self, todo: u64) {
        self.todo.store(todo, Ordering::Relaxed);
        self.bar.set_length(todo);
    }
    fn row(&self, row: &BatchRow) {
        let done = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        let (per_min, eta) = self.rate();
        self.bar.set_message(format!(
            "{per_min:.1} episodes/min, ETA {} ({} {})",
            hms(eta),
            row.variant,
            row.scenario
        ));
        self.bar.inc(1);
        if self.bar.is_hidden() && done.is_multiple_of(10) {
            tracing::info!(
                done,
                todo = self.todo.load(Ordering::Relaxed),
                episodes_per_min = format!("{per_min:.1}"),
                eta = hms(eta),
                "batch progress"
            );
        }
    }
    fn finish(&self) {
        let (per_min, _) = self.rate();
        let done = self.done.load(Ordering::Relaxed);
        self.bar.finish_and_clear();
        if done > 0 {
            tracing::info!(
                done,
                elapsed = hms(self.start.elapsed().as_secs_f64()),
                episodes_per_min = format!("{per_min:.1}"),
                "batch finished"
            );
        }
    }
}

/// A bar of generated frames.
pub fn frames_bar(frames: u64, message: &'static str) -> ProgressBar {
    let bar = ProgressBar::new(frames);
    bar.set_style(
        ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} frames")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message(message);
    bar
}

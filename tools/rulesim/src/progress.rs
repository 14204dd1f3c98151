//! Progress bars on stderr (indicatif) for the long commands.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use rulesim_schemas::batch::BatchRow;

/// The cores this process may use (1 when unknown): the default number of batch workers.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// A bar for a batch: episodes done of those to do, the measured episodes per minute, the ETA
/// and the last variant and scenario. The ETA is the work left over the work done per second
/// (work as [`rulesim_eval::job_work`] counts it: a 1000-iteration episode about five
/// 200-iteration ones), not the episodes left over the episode rate, which the batch's
/// dearest-first order would make far too long at the start. Without a terminal (a log) the
/// same figures go to stderr as plain lines every tenth episode, and a last line at the end.
pub struct BatchBar {
    bar: ProgressBar,
    start: Instant,
    todo: AtomicU64,
    done: AtomicU64,
    /// Work to do and done, in milli-units (atomics hold integers).
    work_todo: AtomicU64,
    work_done: AtomicU64,
}

/// Work in the bar's integer milli-units.
fn milli(work: f64) -> u64 {
    (work.max(0.0) * 1000.0).round() as u64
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
            work_todo: AtomicU64::new(0),
            work_done: AtomicU64::new(0),
        }
    }

    /// Episodes per minute so far and the ETA (s): the work left at the work rate so far.
    pub fn rate(&self) -> (f64, f64) {
        let done = self.done.load(Ordering::Relaxed);
        let seconds = self.start.elapsed().as_secs_f64();
        let per_min = if seconds > 0.0 {
            done as f64 / seconds * 60.0
        } else {
            0.0
        };
        let work_done = self.work_done.load(Ordering::Relaxed);
        let work_left = self
            .work_todo
            .load(Ordering::Relaxed)
            .saturating_sub(work_done);
        (per_min, eta(work_left as f64, work_done as f64, seconds))
    }
}

/// Seconds to do `left` work at the rate of `done` work in `seconds` (infinite before any).
fn eta(left: f64, done: f64, seconds: f64) -> f64 {
    if done > 0.0 && seconds > 0.0 {
        left / (done / seconds)
    } else {
        f64::INFINITY
    }
}

/// One progress line on stderr (a log that cannot take it loses it: progress is no result).
fn log_line(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr().lock(), "{line}");
}

/// A duration in seconds as `1h02m03s` / `2m03s` / `3s` (`?` when unknown).
pub fn hms(s: f64) -> String {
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
    fn start(&self, todo: u64, work: f64) {
        self.todo.store(todo, Ordering::Relaxed);
        self.work_todo.store(milli(work), Ordering::Relaxed);
        self.bar.set_length(todo);
    }
    fn row(&self, row: &BatchRow, work: f64) {
        self.work_done.fetch_add(milli(work), Ordering::Relaxed);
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
            // a log, not a terminal: a plain line (the default log level would drop an info
            // event, and a long batch would say nothing for an hour)
            log_line(&format!(
                "{done}/{} episodes, {per_min:.1} episodes/min, ETA {}, elapsed {}",
                self.todo.load(Ordering::Relaxed),
                hms(eta),
                hms(self.start.elapsed().as_secs_f64())
            ));
        }
    }
    fn finish(&self) {
        let (per_min, _) = self.rate();
        let done = self.done.load(Ordering::Relaxed);
        self.bar.finish_and_clear();
        if done > 0 {
            log_line(&format!(
                "{done} episodes in {}, {per_min:.1} episodes/min",
                hms(self.start.elapsed().as_secs_f64())
            ));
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_eta_is_the_work_left_at_the_work_rate() {
        // 300 units done in 60 s: 5 per second, 1000 left take 200 s
        assert_eq!(eta(1000.0, 300.0, 60.0), 200.0);
        assert_eq!(eta(0.0, 300.0, 60.0), 0.0);
        assert!(eta(1000.0, 0.0, 60.0).is_infinite());
        assert!(eta(1000.0, 300.0, 0.0).is_infinite());
        assert_eq!(milli(1.2345), 1235);
        assert_eq!(milli(-1.0), 0);
    }

    #[test]
    fn the_bar_counts_work_not_episodes() {
        // one 1000-iteration episode (1020) done and nine 200-iteration ones (220 each) left:
        // the ETA is 1980 / 1020 of the time so far, not 9 times it
        let bar = BatchBar::new(false);
        rulesim_eval::Progress::start(&bar, 10, 1020.0 + 9.0 * 220.0);
        assert!(bar.rate().1.is_infinite(), "no ETA before the first row");
        let job = rulesim_eval::Job {
            key: "set/s/sa/1000/0".into(),
            set: "set".into(),
            file: "s.toml".into(),
            variant: "sa".into(),
            planner: rulesim_eval::grid_planner(
                "sa",
                1000,
                rulesim_schemas::VariantSet::bundled(),
                &rulesim_eval::GridBase::new("."),
            )
            .unwrap(),
            iterations: 1000,
            seed: 0,
        };
        assert_eq!(rulesim_eval::job_work(&job), 1020.0);
        let row = rulesim_eval::batch::row_of(
            &job,
            Err(rulesim_eval::RequestError::Refused("test".into())),
            "merge",
        );
        rulesim_eval::Progress::row(&bar, &row, 1020.0);
        assert_eq!(bar.work_done.load(Ordering::Relaxed), 1_020_000);
        assert_eq!(bar.work_todo.load(Ordering::Relaxed), 3_000_000);
        assert_eq!(bar.done.load(Ordering::Relaxed), 1);
        let left =
            (bar.work_todo.load(Ordering::Relaxed) - bar.work_done.load(Ordering::Relaxed)) as f64;
        assert!((eta(left, 1_020_000.0, 10.0) - 1980.0 / 1020.0 * 10.0).abs() < 1e-9);
    }
}

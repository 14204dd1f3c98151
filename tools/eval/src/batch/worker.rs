//! The worker pool: the shared job counter, one server/planner pair per worker, and the row
//! of each finished (or failed) episode.

use super::*;

/// The jobs to do and what every worker shares: a counter that hands out the next job, a
/// stop flag, the options and the rule set.
pub(super) struct Pool<'a> {
    pub(super) jobs: &'a [Job],
    pub(super) next: AtomicUsize,
    pub(super) stop: AtomicBool,
    pub(super) opts: &'a BatchOptions,
    /// The grid's rule set file (absolute), `None` for the bundled rules.
    pub(super) rules: Option<String>,
    /// The rule set's name, for rows that failed before the server named it.
    pub(super) rule_set: String,
    /// The grid's behaviour defaults for every agent (an inline TOML table).
    pub(super) behavior: Option<String>,
}

impl Pool<'_> {
    /// Stopped by a failed write or from outside ([`BatchControl`]).
    pub(super) fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed) || self.opts.control.as_ref().is_some_and(|c| c.stopped())
    }

    /// The next job, or `None` when all are taken or the batch stops.
    pub(super) fn take(&self) -> Option<&Job> {
        if self.stopped() {
            return None;
        }
        self.jobs.get(self.next.fetch_add(1, Ordering::Relaxed))
    }

    /// Runs the workers; this thread appends their rows. Returns (rows written, failed).
    pub(super) fn run(
        &self,
        appender: &mut CsvAppender,
        progress: &dyn Progress,
    ) -> Result<(usize, usize), BatchError> {
        let workers = self.opts.workers.max(1);
        let (mut ran, mut failed) = (0, 0);
        // the workers' spans are children of the caller's (a daemon's job id is in every line)
        let parent = tracing::Span::current();
        std::thread::scope(|scope| {
            let (tx, rx) = mpsc::channel::<(BatchRow, f64)>();
            let handles: Vec<_> = (0..workers)
                .map(|w| {
                    let tx = tx.clone();
                    let parent = parent.clone();
                    let fault = if w == 0 {
                        self.opts.fault_first.clone()
                    } else {
                        None
                    };
                    scope.spawn(move || {
                        let _job = parent.enter();
                        Worker::new(self, fault).run(w, &tx)
                    })
                })
                .collect();
            drop(tx);
            let mut written = Ok(());
            for (row, work) in rx {
                if let Err(e) = appender.append(&row) {
                    // stop handing out jobs; the workers finish their current episode
                    self.stop.store(true, Ordering::Relaxed);
                    written = Err(e.into());
                    break;
                }
                ran += 1;
                if row.status == "failed" {
                    failed += 1;
                }
                progress.row(&row, work);
            }
            let mut result = written;
            for h in handles {
                let r = h.join().unwrap_or(Err(BatchError::Panicked));
                if result.is_ok() {
                    result = r;
                }
            }
            result
        })?;
        Ok((ran, failed))
    }
}

/// One worker: its server/planner pair (restarted for another planner or after a failure).
pub(super) struct Worker<'a> {
    pool: &'a Pool<'a>,
    /// `--fault` for the first pair's planner (testing aid).
    fault: Option<String>,
    /// The running pair and the planner arguments it was started with.
    pair: Option<(Vec<String>, Pair)>,
}

impl<'a> Worker<'a> {
    pub(super) fn new(pool: &'a Pool<'a>, fault: Option<String>) -> Self {
        Self {
            pool,
            fault,
            pair: None,
        }
    }

    /// Runs jobs until none is left, sending each row; then closes the pair.
    pub(super) fn run(
        mut self,
        w: usize,
        rows: &mpsc::Sender<(BatchRow, f64)>,
    ) -> Result<(), BatchError> {
        let _span = tracing::info_span!("worker", w).entered();
        while let Some(job) = self.pool.take() {
            let row = self.episode(job)?;
            if self.pool.stopped() && row.reason == rulesim_world::episode::CANCELLED {
                // cancelled from outside: not a result (a resumed batch runs it again)
                break;
            }
            if rows.send((row, job_work(job))).is_err() {
                break; // the writer stopped
            }
        }
        if let Some((_, p)) = self.pair.take() {
            p.close()?;
        }
        Ok(())
    }

    /// The pair for a planner: the running one if it has the same planner, else a new one.
    fn pair_for(&mut self, job: &Job) -> Result<&Pair, BatchError> {
        let mut spec = job.planner.clone();
        if let rulesim_schemas::PlannerSpec::Mcts(m) = &mut spec {
            let threads = self.pool.opts.planner_threads;
            m.threads = (threads > 1).then_some(threads);
            m.sets.extend(self.pool.opts.planner_sets.iter().cloned());
            m.rules = self.pool.opts.planner_rules.clone();
        }
        let mut args = rulesim_planners::plan_args(&spec)?;
        if let Some(f) = self.fault.take() {
            args.extend(["--fault".into(), f]);
        }
        if self.pair.as_ref().is_none_or(|(a, _)| *a != args) {
            if let Some((_, p)) = self.pair.take() {
                let _ = p.close();
            }
            // the server writes recordings under the batch's output folder only
            let data_dir = self.pool.opts.out.display().to_string();
            let p = Pair::spawn(
                &self.pool.opts.exe,
                &["--wait", "event", "--data-dir", &data_dir],
                &args,
            )?;
            self.pair = Some((args, p));
        }
        Ok(&self.pair.as_ref().expect("started above").1)
    }

    /// Runs one job and makes its row (a failed episode is a row too).
    fn episode(&mut self, job: &Job) -> Result<BatchRow, BatchError> {
        let opts = self.pool.opts;
        let rec = opts.record.then(|| {
            opts.out
                .join("recordings")
                .join(recording_name(&job.key))
                .with_extension("rsrec")
        });
        let absolute = |p: &Path| {
            std::path::absolute(p)
                .map(|a| a.display().to_string())
                .map_err(io(format!("cannot resolve {}", p.display())))
        };
        let req = EpisodeRequest {
            scenario: absolute(&job.file)?,
            seed: job.seed,
            ego: None,
            time_limit_s: None,
            step_timeout_ms: Some(60_000),
            attach_timeout_ms: Some(30_000),
            record: rec.as_deref().map(absolute).transpose()?,
            rules: self.pool.rules.clone(),
            no_rules: false,
            behavior: self.pool.behavior.clone(),
        };
        if let Some(d) = rec.as_deref().and_then(Path::parent) {
            std::fs::create_dir_all(d).map_err(io(format!("cannot create {}", d.display())))?;
        }
        let control = self.pool.opts.control.as_deref();
        let pair = self.pair_for(job)?;
        let running = (pair.instance.clone(), pair.prefix());
        if let Some(c) = control {
            c.set_running(running.clone(), true);
        }
        let result = request_episode(&pair.client, &req, EPISODE_TIMEOUT);
        if let Some(c) = control {
            c.set_running(running, false);
        }
        let row = row_of(job, result, &self.pool.rule_set);
        if row.status == "failed" {
            tracing::warn!(key = %job.key, reason = %row.reason, "episode failed");
            // the planner may be dead or stuck: start afresh
            if let Some((_, p)) = self.pair.take() {
                let _ = p.close();
            }
        }
        Ok(row)
    }
}

/// The result row of a job: the episode's result, or a failure with its reason (no rules'
/// violations: 0 and no tick in every rule's columns).
pub fn row_of(job: &Job, r: Result<EpisodeResult, RequestError>, rule_set: &str) -> BatchRow {
    let base = |status: &str, reason: String| BatchRow {
        key: job.key.clone(),
        scenario_set: job.set.clone(),
        scenario: job
            .file
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .into_owned(),
        variant: job.variant.clone(),
        iterations: job.iterations,
        seed: job.seed,
        status: status.into(),
        reason,
        rule_set: rule_set.into(),
        tool_version: env!("CARGO_PKG_VERSION").into(),
        ..BatchRow::default()
    };
    match r {
        Err(e) => base("failed", e.to_string()),
        Ok(r) => {
            let aborted = r.outcome == Outcome::Aborted;
            let mut row = base(
                if aborted { "failed" } else { "ok" },
                r.reason.clone().unwrap_or_default(),
            );
            row.ego = r.ego;
            row.outcome = r.outcome.to_string();
            row.collided = r.collided;
            row.reached_goal = r.reached_goal;
            row.steps = r.steps;
            row.sim_time_s = r.sim_time_s;
            row.violations = r
                .violations
                .keys()
                .chain(r.violation_first_tick.keys())
                .map(|rule| {
                    let v = RuleViolations {
                        count: r.violations.get(rule).copied().unwrap_or(0),
                        first_tick: r.violation_first_tick.get(rule).copied().flatten(),
                    };
                    (rule.clone(), v)
                })
                .collect();
            row.planning_ms_mean = r.planning_ms_mean.unwrap_or(0.0);
            row.planning_ms_max = r.planning_ms_max.unwrap_or(0.0);
            row.iterations_per_s = r.iterations_per_s.unwrap_or(0.0);
            row.final_digest = r.final_digest;
            row.recording = r.recording.unwrap_or_default();
            if let Some(rs) = r.rule_set {
                row.rule_set = rs;
            }
            row
        }
    }
}

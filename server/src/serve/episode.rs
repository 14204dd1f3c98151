//! One requested episode: prepared (scenario, overrides, rule set), announced to the attached
//! planner with its header, run lock-step with the [`RemotePlanner`], and closed with the end
//! message.

use std::path::Path;
use std::time::{Duration, Instant};

use rulesim_schemas::EpisodeResult;
use rulesim_schemas::wire::{EpisodeEnd, EpisodeRequest, SessionMsg};

use super::SimServer;
use super::remote::RemotePlanner;
use super::session::SessionError;
use rulesim_engine::prepare::{EpisodeSetup, prepare_episode};
use rulesim_engine::runner::run_episode;

/// The longest path a request may name (Linux's `PATH_MAX`).
pub(super) const MAX_PATH_BYTES: usize = 4096;

impl SimServer {
    /// Runs one requested episode. `Err` = refused before it started.
    pub(super) fn episode(&mut self, r: &EpisodeRequest) -> Result<EpisodeResult, String> {
        // paths longer than any file system allows are refused without echoing them (a
        // refusal carrying a 10 MB path would grow the reply port for good)
        for (what, p) in [
            ("scenario", Some(&r.scenario)),
            ("record", r.record.as_ref()),
            ("rules", r.rules.as_ref()),
        ] {
            if let Some(p) = p.filter(|p| p.len() > MAX_PATH_BYTES) {
                return Err(format!(
                    "{what} path of {} bytes refused: at most {MAX_PATH_BYTES}",
                    p.len()
                ));
            }
        }
        let inst = self.opts.instance.clone();
        let _span = tracing::info_span!("episode", scenario = %r.scenario, seed = r.seed).entered();
        let max_timeout = self.opts.max_request_timeout;
        for (what, ms) in [
            ("step timeout", r.step_timeout_ms),
            ("attach timeout", r.attach_timeout_ms),
        ] {
            if let Some(ms) = ms
                && Duration::from_millis(ms.into()) > max_timeout
            {
                return Err(format!(
                    "{what} of {ms} ms requested, this server allows at most {} ms",
                    max_timeout.as_millis()
                ));
            }
        }
        let rules = if r.no_rules {
            None
        } else {
            Some(
                match &r.rules {
                    Some(p) => rulesim_engine::rules::load_rules(Path::new(p)),
                    None => rulesim_engine::rules::bundled_rules(),
                }
                .map_err(|e| e.to_string())?,
            )
        };
        let prepared = prepare_episode(&EpisodeSetup {
            scenario: Path::new(&r.scenario),
            seed: r.seed,
            ego: r.ego,
            time_limit_s: r.time_limit_s,
            behavior: r.behavior.as_deref(),
            rules,
        })
        .map_err(|e| e.to_string())?;
        // the limit of the episode as prepared (the request's override or the scenario's)
        let limit_s = prepared.max_ticks as f64 * prepared.params.dt();
        if limit_s > self.opts.max_time_limit_s {
            return Err(format!(
                "an episode of {limit_s} s requested ({}), this server allows at most {} s \
                 (rulesim serve --max-time-limit-s)",
                r.scenario, self.opts.max_time_limit_s
            ));
        }
        let record = r
            .record
            .as_deref()
            .map(|p| rulesim_engine::record::inside_data_dir(&self.opts.data_dir, Path::new(p)))
            .transpose()?;
        let attach = r.attach_timeout_ms.map_or(self.opts.attach_timeout, |ms| {
            Duration::from_millis(ms.into())
        });
        let attach_deadline = Instant::now() + attach;
        let step_timeout = r.step_timeout_ms.map_or(self.opts.step_timeout, |ms| {
            Duration::from_millis(ms.into())
        });
        let episode_id = self.next_episode;
        self.next_episode += 1;
        let header = SessionMsg::Header(prepared.header(
            episode_id,
            u32::try_from(step_timeout.as_millis()).unwrap_or(u32::MAX),
            self.opts.wait_mode,
        ));
        let ack = loop {
            let left = attach_deadline.saturating_duration_since(Instant::now());
            if !self.wait_for_planner(left) {
                return Err(format!(
                    "no planner attached to instance '{inst}' within {} ms",
                    attach.as_millis()
                ));
            }
            match self.session_call_typed(&header, self.opts.session_timeout) {
                Ok(ack) => break ack,
                // the planner seen was one that just died: wait for the next one
                Err(SessionError::Vanished) if Instant::now() < attach_deadline => {}
                Err(e) => return Err(format!("the planner did not take the episode header: {e}")),
            }
        };
        if !ack.error.is_empty() {
            return Err(format!(
                "planner '{}' refused the episode: {}",
                ack.planner, ack.error
            ));
        }
        let n_rules = prepared.rules.as_ref().map_or(0, |b| b.rules().len());
        let mut remote = RemotePlanner::new(self, ack, episode_id, r.seed, step_timeout);
        remote.violations = vec![0; n_rules];
        let record = record.as_deref();
        let result = run_episode(&prepared, &mut remote, record, None);
        let final_snapshot = remote
            .final_snapshot
            .take()
            .map_or_else(Vec::new, |s| s.to_le_bytes());
        self.ports.cleanup();
        let result = result.map_err(|e| e.to_string())?;
        if self.ports.planner_attached() {
            let end = SessionMsg::End(EpisodeEnd {
                episode_id,
                outcome: result.outcome,
                reason: result.reason.clone(),
                steps: result.steps,
                final_digest: u64::from_str_radix(&result.final_digest, 16).unwrap_or(0),
                final_snapshot,
            });
            if let Err(e) = self.session_call(&end, Duration::from_millis(500)) {
                tracing::warn!("episode end not acknowledged: {e}");
            }
        }
        self.episodes_served += 1;
        tracing::info!(outcome = %result.outcome, steps = result.steps, "episode done");
        Ok(result)
    }
}

//! `rulesim bench ipc`: lock-step round trips with the attached planner on a fixed snapshot.

use std::time::{Duration, Instant};

use rulesim_schemas::wire::{EpisodeEnd, SessionMsg, Snapshot, WaitMode};

use super::SimServer;
use super::remote::RemotePlanner;
use rulesim_engine::prepare::header_base;

impl SimServer {
    /// Lock-step round trips with the attached planner on a fixed snapshot, for
    /// `rulesim bench ipc`: sends a bench header (scenario `bench`, no texts) with `mode`, then
    /// `steps` snapshot -> action exchanges; returns each round trip in nanoseconds and the wall
    /// time of the whole loop.
    pub fn bench_lockstep(
        &mut self,
        steps: u64,
        mode: WaitMode,
        snapshot: &Snapshot,
    ) -> Result<(Vec<u64>, Duration), String> {
        if !self.wait_for_planner(self.opts.attach_timeout) {
            return Err(format!(
                "no planner attached to instance '{}' within {} ms",
                self.opts.instance,
                self.opts.attach_timeout.as_millis()
            ));
        }
        self.opts.wait_mode = mode;
        let episode_id = self.next_episode;
        self.next_episode += 1;
        let step_timeout = self.opts.step_timeout;
        let mut header = header_base(
            episode_id,
            steps,
            u32::try_from(step_timeout.as_millis()).unwrap_or(u32::MAX),
            mode,
        );
        header.scenario_name = "bench".into();
        header.ego = snapshot.ego.id;
        let ack = self.session_call(&SessionMsg::Header(header), self.opts.session_timeout)?;
        if !ack.error.is_empty() {
            return Err(ack.error);
        }
        let mut remote = RemotePlanner::new(self, ack, episode_id, 0, step_timeout);
        let mut rtts = Vec::with_capacity(steps as usize);
        let t0 = Instant::now();
        for tick in 0..steps {
            let mut snap = *snapshot;
            snap.episode_id = episode_id;
            snap.tick = tick;
            let t = Instant::now();
            remote.exchange(snap).map_err(|e| e.0)?;
            rtts.push(t.elapsed().as_nanos() as u64);
        }
        let wall = t0.elapsed();
        let end = SessionMsg::End(EpisodeEnd {
            episode_id,
            outcome: rulesim_schemas::Outcome::Timeout,
            reason: None,
            steps,
            final_digest: 0,
            final_snapshot: Vec::new(),
        });
        self.session_call(&end, Duration::from_millis(500))?;
        Ok((rtts, wall))
    }
}

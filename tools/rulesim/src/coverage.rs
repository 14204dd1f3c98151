//! `rulesim rules lint FILE --scenarios DIR`: which rules a scenario set tests. Every scenario
//! of the set runs in this process (in parallel) with a planner, and for each rule the episodes
//! are counted in which an instance left its automaton's initial state or was violated (the
//! rule was activated), in which it was violated, and at whose end an instance was still under an
//! obligation (neither back in the initial state nor dead). A rule the set never activates is
//! not tested by it.

use std::path::Path;
use std::sync::Arc;
use std::sync::Mutex;

use anyhow::{Context, Result};
use rulesim_engine::{EpisodeSetup, prepare_episode, run_episode};
use rulesim_schemas::{EgoAction, PlannerSpec};
use rulesim_world::episode::PlanError;
use rulesim_world::{Episode, Policy, RuleBook, World};

/// One rule's coverage by a scenario set.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct Coverage {
    /// Episodes run.
    pub episodes: usize,
    /// Episodes in which an instance left the initial state.
    pub activated: usize,
    /// Episodes with a violation.
    pub violated: usize,
    /// Episodes that ended with an instance under an obligation.
    pub pending: usize,
}

/// A policy that watches the rules' instances after every step.
struct Watch<'a> {
    inner: Box<dyn Policy>,
    book: &'a RuleBook,
    activated: Vec<bool>,
    pending: Vec<bool>,
}

impl Policy for Watch<'_> {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn decide(&mut self, world: &World, seed: u64) -> Result<EgoAction, PlanError> {
        self.inner.decide(world, seed)
    }
    fn observe(&mut self, e: &Episode) {
        self.inner.observe(e);
        let Some(l) = e.ltl() else { return };
        for (r, rule) in self.book.rules().iter().enumerate() {
            let dfa = rule.rule.dfa();
            let open = |q: u32| q != dfa.initial() && !dfa.is_dead(q);
            let states: Vec<u32> = l
                .instances(r)
                .instances()
                .iter()
                .map(|i| i.state().q)
                .collect();
            self.activated[r] |= states.iter().any(|&q| q != dfa.initial());
            // overwritten after every step: the last one is the episode's end
            self.pending[r] = states.iter().any(|&q| open(q));
        }
    }
}

/// Runs every `*.toml` scenario of `dir` with `planner` and the rules of `book`, `workers` at
/// a time; the coverage of each rule, in the rule set's order.
pub fn coverage(
    book: &Arc<RuleBook>,
    dir: &Path,
    planner: &PlannerSpec,
    workers: usize,
) -> Result<Vec<Coverage>> {
    let files = rulesim_eval::scenario_files(dir)?;
    let n = book.rules().len();
    let total = Mutex::new(vec![Coverage::default(); n]);
    let next = std::sync::atomic::AtomicUsize::new(0);
    let one = |f: &Path| -> Result<()> {
        let prepared = prepare_episode(&EpisodeSetup {
            scenario: f,
            seed: 0,
            ego: None,
            time_limit_s: None,
            behavior: None,
            rules: Some(book.clone()),
        })?;
        let mut watch = Watch {
            inner: rulesim_planners::policy(planner, prepared.rules.clone(), &prepared.goal)?,
            book,
            activated: vec![false; n],
            pending: vec![false; n],
        };
        let result = run_episode(&prepared, &mut watch, None, None)?;
        let mut t = total
            .lock()
            .map_err(|_| anyhow::anyhow!("a worker panicked"))?;
        for (r, rule) in book.rules().iter().enumerate() {
            let c = &mut t[r];
            let violated = result.violations.get(rule.name()).copied().unwrap_or(0) > 0;
            c.episodes += 1;
            // a violation resets the instance at once (a safety rule's automaton is back in
            // its initial state after every step): a violated rule was activated too
            c.activated += usize::from(watch.activated[r] || violated);
            c.pending += usize::from(watch.pending[r]);
            c.violated += usize::from(violated);
        }
        Ok(())
    };
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..workers.max(1))
            .map(|_| {
                s.spawn(|| -> Result<()> {
                    while let Some(f) =
                        files.get(next.fetch_add(1, std::sync::atomic::Ordering::Relaxed))
                    {
                        one(f).with_context(|| format!("{}", f.display()))?;
                    }
                    Ok(())
                })
            })
            .collect();
        handles.into_iter().try_for_each(|h| {
            h.join()
                .unwrap_or_else(|_| Err(anyhow::anyhow!("a worker panicked")))
        })
    })?;
    total
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a worker panicked"))
}

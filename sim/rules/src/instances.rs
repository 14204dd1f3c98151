//! Multi-agent instantiation: one monitor instance per ordered tuple of distinct other agents.

use crate::monitor::{MonitorError, MonitorState, Rule, Valuation};
use std::sync::Arc;

/// One instance of a rule: the agents bound to its placeholders and its monitor state.
#[derive(Clone, Debug, PartialEq)]
pub struct Instance {
    tuple: Vec<u32>,
    state: MonitorState,
    last_penalty: f64,
}

impl Instance {
    /// The agents bound to `#0..#(K-1)`.
    pub fn tuple(&self) -> &[u32] {
        &self.tuple
    }
    /// The monitor state.
    pub fn state(&self) -> MonitorState {
        self.state
    }
    /// Violations counted since the instance was created.
    pub fn violations(&self) -> u32 {
        self.state.violations
    }
    /// The penalty returned by the last step (0 before any step).
    pub fn last_penalty(&self) -> f64 {
        self.last_penalty
    }
}

/// What [`RuleInstances::sync_agents`] changed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SyncSummary {
    /// Instances created (fresh, at the initial state).
    pub created: usize,
    /// Instances dropped because one of their agents left (nothing counted for them).
    pub dropped: usize,
}

/// All instances of one rule, in ascending lexicographic order of their agent tuples.
///
/// A rule without placeholders has exactly one instance (the empty tuple).
#[derive(Clone, Debug)]
pub struct RuleInstances {
    rule: Arc<Rule>,
    agents: Vec<u32>,
    instances: Vec<Instance>,
    letters: Vec<u64>,
}

fn fresh(rule: &Rule, tuple: Vec<u32>) -> Instance {
    Instance {
        tuple,
        state: rule.initial_state(),
        last_penalty: 0.0,
    }
}

/// All ordered `k`-tuples of distinct elements of `ids` (sorted), in lexicographic order.
fn tuples(ids: &[u32], k: usize) -> Vec<Vec<u32>> {
    let mut out = Vec::new();
    let mut cur = Vec::with_capacity(k);
    fn rec(ids: &[u32], k: usize, cur: &mut Vec<u32>, out: &mut Vec<Vec<u32>>) {
        if cur.len() == k {
            out.push(cur.clone());
            return;
        }
        for &id in ids {
            if !cur.contains(&id) {
                cur.push(id);
                rec(ids, k, cur, out);
                cur.pop();
            }
        }
    }
    rec(ids, k, &mut cur, &mut out);
    out
}

impl RuleInstances {
    /// Instances of `rule` for no other agents yet (one instance if the rule has no
    /// placeholders, none otherwise).
    pub fn new(rule: Arc<Rule>) -> RuleInstances {
        let instances = if rule.placeholders() == 0 {
            vec![fresh(&rule, Vec::new())]
        } else {
            Vec::new()
        };
        RuleInstances {
            rule,
            agents: Vec::new(),
            instances,
            letters: Vec::new(),
        }
    }

    /// The rule.
    pub fn rule(&self) -> &Arc<Rule> {
        &self.rule
    }

    /// The current other agents (sorted, distinct).
    pub fn agents(&self) -> &[u32] {
        &self.agents
    }

    /// The instances, sorted by tuple.
    pub fn instances(&self) -> &[Instance] {
        &self.instances
    }

    /// Number of instances.
    pub fn len(&self) -> usize {
        self.instances.len()
    }

    /// True when there is no instance.
    pub fn is_empty(&self) -> bool {
        self.instances.is_empty()
    }

    /// Sets the other agents (ids need not be sorted; duplicates are ignored). Instances of
    /// new tuples start fresh; instances whose agents all remain keep their state; those of
    /// agents that left are dropped without any penalty. Call between steps, never inside a
    /// planning tree.
    pub fn sync_agents(&mut self, agent_ids: &[u32]) -> SyncSummary {
        // steady state: the same (sorted) agents as before, nothing to allocate
        if agent_ids == self.agents.as_slice() {
            return SyncSummary::default();
        }
        let mut ids = agent_ids.to_vec();
        ids.sort_unstable();
        ids.dedup();
        if ids == self.agents {
            return SyncSummary::default();
        }
        let k = self.rule.placeholders() as usize;
        self.agents = ids;
        if k == 0 {
            return SyncSummary::default();
        }
        let wanted = tuples(&self.agents, k);
        let old = std::mem::take(&mut self.instances);
        let mut summary = SyncSummary::default();
        let mut old_iter = old.into_iter().peekable();
        let mut out = Vec::with_capacity(wanted.len());
        for t in wanted {
            // Both sequences are sorted: drop old tuples smaller than t, reuse an equal one.
            while let Some(o) = old_iter.peek() {
                if o.tuple < t {
                    summary.dropped += 1;
                    old_iter.next();
                } else {
                    break;
                }
            }
            match old_iter.peek() {
                Some(o) if o.tuple == t => out.push(old_iter.next().expect("peeked")),
                _ => {
                    summary.created += 1;
                    out.push(fresh(&self.rule, t));
                }
            }
        }
        summary.dropped += old_iter.count();
        self.instances = out;
        summary
    }

    /// Steps every instance with labels from `valuation`; returns the total penalty.
    ///
    /// All letters are built before any instance moves, so on an error (missing label) no
    /// state has changed.
    pub fn step<V: Valuation + ?Sized>(&mut self, valuation: &V) -> Result<f64, MonitorError> {
        self.letters.clear();
        for inst in &self.instances {
            let l = self.rule.letter(valuation, &inst.tuple)?;
            self.letters.push(l);
        }
        let monitor = self.rule.monitor();
        let mut total = 0.0;
        for (inst, &l) in self.instances.iter_mut().zip(&self.letters) {
            let p = monitor.step(&mut inst.state, l);
            inst.last_penalty = p;
            total += p;
        }
        Ok(total)
    }

    /// Fast path: steps every instance with the letter `letter_of(tuple)` built by the caller
    /// (bit `i` = `rule.atoms()[i]`); returns the total penalty.
    pub fn step_with(&mut self, mut letter_of: impl FnMut(&[u32]) -> u64) -> f64 {
        let monitor = self.rule.monitor();
        let mut total = 0.0;
        for inst in &mut self.instances {
            let p = monitor.step(&mut inst.state, letter_of(&inst.tuple));
            inst.last_penalty = p;
            total += p;
        }
        total
    }

    /// The sum of the final transits of all instances.
    pub fn final_transit(&self) -> f64 {
        let m = self.rule.monitor();
        self.instances
            .iter()
            .map(|i| m.final_transit(&i.state))
            .sum()
    }

    /// Total violations over the current instances.
    pub fn total_violations(&self) -> u64 {
        self.instances.iter().map(|i| i.violations() as u64).sum()
    }

    /// A copy of all instance states (in instance order), e.g. to store in a search node.
    pub fn states(&self) -> Vec<MonitorState> {
        self.instances.iter().map(|i| i.state).collect()
    }

    /// Restores states saved with [`RuleInstances::states`] for the same instances.
    pub fn restore_states(&mut self, states: &[MonitorState]) -> Result<(), MonitorError> {
        if states.len() != self.instances.len() {
            return Err(MonitorError::StateCount {
                expected: self.instances.len(),
                got: states.len(),
            });
        }
        for (i, s) in self.instances.iter_mut().zip(states) {
            i.state = *s;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tuples_are_ordered_and_distinct() {
        assert_eq!(
            tuples(&[1, 2, 3], 2),
            vec![
                vec![1, 2],
                vec![1, 3],
                vec![2, 1],
                vec![2, 3],
                vec![3, 1],
                vec![3, 2]
            ]
        );
        assert_eq!(tuples(&[4], 2), Vec::<Vec<u32>>::new());
        assert_eq!(tuples(&[4, 5], 1), vec![vec![4], vec![5]]);
        assert_eq!(tuples(&[20; 0], 0), vec![Vec::<u32>::new()]);
    }
}

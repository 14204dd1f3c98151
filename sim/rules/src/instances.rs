//! Multi-agent instantiation: one monitor instance per ordered tuple of distinct other agents,
//! combined into the rule's violations universally (today's rules) or existentially.
//!
//! # Existential rules
//!
//! "Some other agent such that ...": a rule with [`Quantifier::Exists`] is violated at a step
//! only when no instance holds there, i.e. when **every** instance's monitor signals a
//! violation at that step; it then counts **one** violation (one penalty) for the step,
//! however many instances there are. Each instance's monitor still resets on its own
//! violation. The final transit pays once when every instance's final transit fails.
//!
//! With no instance at all (nobody around), the rule is judged on the *absent agent*: an
//! instance whose `name#k` atoms are all false, stepped at every step from the start whatever
//! the other agents do (so it is ready, with its past memory, when the last agent leaves). This
//! is crmonitor's treatment: its `E a1: φ` over no vehicle is false (`visit_exist_node` returns
//! the minimum robustness when no vehicle is there, in both the online and offline evaluator),
//! and R_G2's `brakes_abruptly(a0) implies E a1: (precedes(a0,a1) and ...)` is then violated
//! exactly when the ego brakes abruptly; written in rulesim as the existential rule
//! `G (brakes_abruptly -> (precedes#0 & ...))`, the absent agent gives the same (its
//! `precedes#0` is false). Where `φ` with its `#k` atoms false is not false, the two differ:
//! rulesim judges the absent agent's formula, crmonitor takes `E` as false.
//!
//! Instances are created (fresh: their past memory starts when the agent appears) and dropped
//! (nothing counted for them) between steps, as for universal rules; a step counts the
//! instances present at it.

use crate::monitor::{MonitorError, MonitorState, Rule, Valuation};
use std::sync::Arc;

/// How the instances of a rule combine into the rule's violations.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Quantifier {
    /// For all other agents: every instance's violation counts (one penalty each).
    #[default]
    ForAll,
    /// For some other agent: a step is a violation (one penalty) when every instance (the
    /// absent agent's, when there is none) signals one at that step.
    Exists,
}

impl Quantifier {
    /// The rule's violations at one step (or at the final transit) from the number of
    /// instances present, how many of them signal a violation, and whether the absent agent
    /// does (read only for [`Quantifier::Exists`] without instances). The one definition the
    /// evaluators and the planners share.
    #[inline]
    pub fn violations(self, instances: usize, violating: u32, absent_violating: bool) -> u32 {
        match self {
            Quantifier::ForAll => violating,
            Quantifier::Exists if instances == 0 => u32::from(absent_violating),
            Quantifier::Exists => u32::from(violating as usize == instances),
        }
    }

    /// The name in rule set files and reports: `forall`, `exists`.
    pub fn name(self) -> &'static str {
        match self {
            Quantifier::ForAll => "forall",
            Quantifier::Exists => "exists",
        }
    }
}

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
    /// Violations of this instance's monitor since the instance was created (for an
    /// existential rule, the instance's own: [`RuleInstances::total_violations`] counts the
    /// rule's).
    pub fn violations(&self) -> u32 {
        self.state.violations
    }
    /// The penalty of this instance's monitor at the last step (0 before any step). For an
    /// existential rule that is the instance's own verdict, not the rule's
    /// ([`RuleInstances::last_violations`]).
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
/// A rule without placeholders has exactly one instance (the empty tuple), whatever its
/// quantifier. An existential rule with placeholders also has the absent agent's instance
/// ([`RuleInstances::absent`]).
#[derive(Clone, Debug)]
pub struct RuleInstances {
    rule: Arc<Rule>,
    agents: Vec<u32>,
    instances: Vec<Instance>,
    letters: Vec<u64>,
    /// The absent agent of an existential rule with placeholders.
    absent: Option<Instance>,
    /// The rule's violations at the last step.
    last: u32,
    /// The rule's violations so far, for an existential rule.
    counted: u64,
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
        let absent = (rule.placeholders() > 0 && rule.quantifier() == Quantifier::Exists)
            .then(|| fresh(&rule, Vec::new()));
        RuleInstances {
            rule,
            agents: Vec::new(),
            instances,
            letters: Vec::new(),
            absent,
            last: 0,
            counted: 0,
        }
    }

    /// How the instances combine: the rule's quantifier, [`Quantifier::ForAll`] for a rule
    /// without placeholders (its one instance decides alone either way).
    pub fn quantifier(&self) -> Quantifier {
        if self.absent.is_some() {
            Quantifier::Exists
        } else {
            Quantifier::ForAll
        }
    }

    /// The absent agent's instance of an existential rule with placeholders (empty tuple,
    /// every `#k` atom false), `None` otherwise.
    pub fn absent(&self) -> Option<&Instance> {
        self.absent.as_ref()
    }

    /// The rule's violations at the last step: the violating instances of a universal rule,
    /// 0 or 1 for an existential one.
    pub fn last_violations(&self) -> u32 {
        self.last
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
    ///
    /// Returns the rule's penalty: the sum of the instances' penalties for a universal rule,
    /// the weight once or 0 for an existential one (see the module documentation).
    pub fn step<V: Valuation + ?Sized>(&mut self, valuation: &V) -> Result<f64, MonitorError> {
        self.letters.clear();
        for inst in &self.instances {
            let l = self.rule.letter(valuation, &inst.tuple)?;
            self.letters.push(l);
        }
        let absent = match self.absent {
            Some(_) => Some(self.rule.absent_letter(valuation)?),
            None => None,
        };
        let letters = std::mem::take(&mut self.letters);
        let mut next = letters.iter();
        let total = self.step_with(|tuple| {
            if tuple.is_empty() && absent.is_some() {
                absent.unwrap_or_default()
            } else {
                *next.next().expect("one letter per instance")
            }
        });
        self.letters = letters;
        Ok(total)
    }

    /// Fast path: steps every instance with the letter `letter_of(tuple)` built by the caller
    /// (bit `i` = `rule.atoms()[i]`); returns the rule's penalty (see [`RuleInstances::step`]).
    ///
    /// For an existential rule with placeholders the absent agent is stepped too, last, with
    /// `letter_of(&[])`: the caller's letter of an empty tuple must be the atoms without
    /// placeholder alone (every `#k` atom false).
    pub fn step_with(&mut self, mut letter_of: impl FnMut(&[u32]) -> u64) -> f64 {
        let monitor = self.rule.monitor();
        if self.absent.is_none() {
            let mut total = 0.0;
            let mut hits = 0;
            for inst in &mut self.instances {
                let p = monitor.step(&mut inst.state, letter_of(&inst.tuple));
                inst.last_penalty = p;
                hits += u32::from(p != 0.0);
                total += p;
            }
            self.last = hits;
            return total;
        }
        let mut hits = 0;
        for inst in &mut self.instances {
            let v = monitor.step_violation(&mut inst.state, letter_of(&inst.tuple));
            inst.last_penalty = if v == 1 { monitor.weight() } else { 0.0 };
            hits += v;
        }
        let absent = self.absent.as_mut().expect("existential");
        let v = monitor.step_violation(&mut absent.state, letter_of(&[]));
        absent.last_penalty = if v == 1 { monitor.weight() } else { 0.0 };
        self.last = Quantifier::Exists.violations(self.instances.len(), hits, v == 1);
        self.counted += u64::from(self.last);
        if self.last == 1 {
            monitor.weight()
        } else {
            0.0
        }
    }

    /// The rule's final transit: the sum of the instances' final transits for a universal
    /// rule; for an existential one the weight when every instance's final transit fails
    /// (the absent agent's, when there is no instance), else 0.
    pub fn final_transit(&self) -> f64 {
        let m = self.rule.monitor();
        match &self.absent {
            None => self
                .instances
                .iter()
                .map(|i| m.final_transit(&i.state))
                .sum(),
            Some(absent) => {
                let failing = self
                    .instances
                    .iter()
                    .filter(|i| m.final_transit(&i.state) != 0.0)
                    .count() as u32;
                let absent_fails = m.final_transit(&absent.state) != 0.0;
                match Quantifier::Exists.violations(self.instances.len(), failing, absent_fails) {
                    1 => m.weight(),
                    _ => 0.0,
                }
            }
        }
    }

    /// Violations so far: over the current instances for a universal rule, the rule's
    /// violating steps for an existential one (final transits not included).
    pub fn total_violations(&self) -> u64 {
        match self.absent {
            None => self.instances.iter().map(|i| i.violations() as u64).sum(),
            Some(_) => self.counted,
        }
    }

    /// A copy of all instance states (in instance order, then the absent agent's for an
    /// existential rule), e.g. to store in a search node.
    pub fn states(&self) -> Vec<MonitorState> {
        self.instances
            .iter()
            .chain(&self.absent)
            .map(|i| i.state)
            .collect()
    }

    /// Restores states saved with [`RuleInstances::states`] for the same instances.
    pub fn restore_states(&mut self, states: &[MonitorState]) -> Result<(), MonitorError> {
        let expected = self.instances.len() + usize::from(self.absent.is_some());
        if states.len() != expected {
            return Err(MonitorError::StateCount {
                expected,
                got: states.len(),
            });
        }
        for (i, s) in self
            .instances
            .iter_mut()
            .chain(self.absent.as_mut())
            .zip(states)
        {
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

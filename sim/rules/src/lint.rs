//! What a rule's automaton says about the rule before any scenario runs: rules that every
//! trace violates or none can, ego labels whose obligation a planner can dodge by never making
//! them true (the loophole of the reference zipper rule: never merge), and atoms the automaton
//! never reads.
//!
//! All findings follow from the minimal DFA and the monitor's semantics (DESIGN.md §4): a
//! trace violates the rule iff it does not satisfy the formula (a dead state on the way, or a
//! rejected end). "Reachable" means where the monitor can be: the states reached from the
//! initial one, where entering a dead state (a violation) continues at its reset target, so
//! with past operators the states after a violation, which remember the past, are analysed
//! too. The analysis enumerates letters, so it is meant for rules of a few atoms (each atom
//! doubles the work; [`MAX_LINT_ATOMS`]). `tests/lint.rs` checks every finding against a
//! brute-force enumeration of traces run through a reference monitor built on the offline
//! evaluator.

use std::collections::BTreeSet;

use crate::Dfa;

/// Rules with more atoms are not analysed (2^n letters per state).
pub const MAX_LINT_ATOMS: u32 = 16;

/// The kind of a finding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum FindingKind {
    /// Every trace violates the rule.
    AlwaysViolated,
    /// No trace violates the rule.
    NeverViolable,
    /// An ego label carries an obligation a planner discharges by never making it true.
    Postponable,
    /// An atom of the formula that the automaton never reads.
    UnusedAtom,
    /// Too many atoms to analyse.
    NotAnalysed,
}

impl FindingKind {
    /// The kind's name in reports: `always_violated`, `never_violable`, `postponable`,
    /// `unused_atom`, `not_analysed`.
    pub fn name(self) -> &'static str {
        match self {
            FindingKind::AlwaysViolated => "always_violated",
            FindingKind::NeverViolable => "never_violable",
            FindingKind::Postponable => "postponable",
            FindingKind::UnusedAtom => "unused_atom",
            FindingKind::NotAnalysed => "not_analysed",
        }
    }
}

/// One finding about a rule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Finding {
    /// What was found.
    pub kind: FindingKind,
    /// The labels (atoms, as written) it is about.
    pub labels: Vec<String>,
    /// For people.
    pub message: String,
}

/// The findings of one rule's automaton (`rule`: its name, for the messages).
pub fn lint(rule: &str, dfa: &Dfa) -> Vec<Finding> {
    if dfa.num_atoms() > MAX_LINT_ATOMS {
        return vec![Finding {
            kind: FindingKind::NotAnalysed,
            labels: Vec::new(),
            message: format!(
                "{rule}: {} atoms, more than the {MAX_LINT_ATOMS} the lint enumerates",
                dfa.num_atoms()
            ),
        }];
    }
    let all = |_: u64| true;
    let after_one = reach(dfa, &[dfa.initial()], &all, false);
    let ok = |q: u32| dfa.accepts_end(q) && !dfa.is_dead(q);
    let mut out = Vec::new();
    if after_one.iter().all(|&q| !dfa.accepts_end(q)) {
        out.push(Finding {
            kind: FindingKind::AlwaysViolated,
            labels: Vec::new(),
            message: format!("{rule}: every trace violates it (the formula is unsatisfiable)"),
        });
    } else if after_one.iter().all(|&q| ok(q)) {
        out.push(Finding {
            kind: FindingKind::NeverViolable,
            labels: Vec::new(),
            message: format!(
                "{rule}: no trace violates it (the formula is valid): it constrains nothing"
            ),
        });
    }
    let name = |i: usize| {
        let a = &dfa.atoms()[i];
        match a.placeholder {
            Some(k) => format!("{}#{k}", a.name),
            None => a.name.clone(),
        }
    };
    // where the monitor can be after at least one step (a violation continues at its reset
    // target), and the initial state
    let resting = monitor_after_one(dfa);
    let starts: BTreeSet<u32> = resting.iter().copied().chain([dfa.initial()]).collect();
    for i in 0..dfa.num_atoms() as usize {
        let bit = 1u64 << i;
        if !read(dfa, &starts, bit) {
            out.push(Finding {
                kind: FindingKind::UnusedAtom,
                labels: vec![name(i)],
                message: format!(
                    "{rule}: the automaton never reads {}: the formula does not depend on it",
                    name(i)
                ),
            });
            continue;
        }
        if dfa.atoms()[i].placeholder.is_some()
            || !out.is_empty() && out[0].kind != FindingKind::UnusedAtom
        {
            continue;
        }
        // the initial state is judged as the start of a trace (the empty continuation does
        // not count there); reached again after a step, the stricter judgement is implied
        if starts
            .iter()
            .any(|&q| postponable_at(dfa, q, bit, q != dfa.initial()))
        {
            let l = name(i);
            out.push(Finding {
                kind: FindingKind::Postponable,
                labels: vec![l.clone()],
                message: format!(
                    "{rule}: keeping {l} false never violates it (from a reachable state), while \
                     making {l} true can: a planner discharges the rule by never making {l} true. \
                     If {l} must eventually happen (a merge before the lane ends), the rule needs \
                     a liveness part (F {l}) or a bound"
                ),
            });
        }
    }
    out
}

/// The monitor's step: the successor, or the reset target when the successor is dead.
fn monitor_step(dfa: &Dfa, q: u32, l: u64) -> u32 {
    let t = dfa.step(q, l);
    if dfa.is_dead(t) {
        dfa.reset_target(t)
    } else {
        t
    }
}

/// The states the monitor can be in after at least one step.
fn monitor_after_one(dfa: &Dfa) -> BTreeSet<u32> {
    let q0 = dfa.initial();
    let mut seen = BTreeSet::new();
    let mut todo: Vec<u32> = (0..dfa.num_letters())
        .map(|l| monitor_step(dfa, q0, l))
        .collect();
    while let Some(q) = todo.pop() {
        if seen.insert(q) {
            todo.extend((0..dfa.num_letters()).map(|l| monitor_step(dfa, q, l)));
        }
    }
    seen
}

/// From `q` (reached by at least one letter when `reached`): every continuation keeping the
/// atom `bit` false is never violated, and continuations making it true can end violated and
/// can end well.
fn postponable_at(dfa: &Dfa, q: u32, bit: u64, reached: bool) -> bool {
    if dfa.is_dead(q) || (reached && !dfa.accepts_end(q)) {
        return false;
    }
    let ok = |s: u32| dfa.accepts_end(s) && !dfa.is_dead(s);
    let keeps_false = |l: u64| l & bit == 0;
    if !reach(dfa, &[q], &keeps_false, false).iter().all(|&s| ok(s)) {
        return false;
    }
    // the states after a continuation with the atom true at least once
    let before: Vec<u32> = reach(dfa, &[q], &|_| true, true).into_iter().collect();
    let mut first = BTreeSet::new();
    for &s in &before {
        for l in 0..dfa.num_letters() {
            if l & bit != 0 {
                first.insert(dfa.step(s, l));
            }
        }
    }
    let first: Vec<u32> = first.into_iter().collect();
    let after = reach(dfa, &first, &|_| true, true);
    after.iter().any(|&s| !ok(s)) && after.iter().any(|&s| ok(s))
}

/// The states reached from `from` by at least one letter `keep` admits (with `with_start`:
/// also `from` themselves).
fn reach(dfa: &Dfa, from: &[u32], keep: &dyn Fn(u64) -> bool, with_start: bool) -> BTreeSet<u32> {
    let mut seen = BTreeSet::new();
    let mut todo: Vec<u32> = Vec::new();
    for &q in from {
        if with_start && seen.insert(q) {
            todo.push(q);
        }
        for l in (0..dfa.num_letters()).filter(|&l| keep(l)) {
            let s = dfa.step(q, l);
            if seen.insert(s) {
                todo.push(s);
            }
        }
    }
    while let Some(q) = todo.pop() {
        for l in (0..dfa.num_letters()).filter(|&l| keep(l)) {
            let s = dfa.step(q, l);
            if seen.insert(s) {
                todo.push(s);
            }
        }
    }
    seen
}

/// Whether the automaton reads the atom `bit` in a reachable state: some letter's successor
/// changes when the bit flips.
fn read(dfa: &Dfa, reachable: &BTreeSet<u32>, bit: u64) -> bool {
    reachable
        .iter()
        .any(|&q| (0..dfa.num_letters()).any(|l| dfa.step(q, l) != dfa.step(q, l ^ bit)))
}

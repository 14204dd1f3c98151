//! Rules and their monitors (the reference monitor semantics of DESIGN.md §4).
//!
//! A step reads one letter; if the automaton moves into a dead state, that is a violation: the
//! step returns the rule's weight and the automaton resets to its initial state. A final
//! transit returns the weight when the current state does not accept the end of the trace.

use crate::compile::{CompileError, CompileOptions, Dfa};
use crate::formula::{Atom, Formula};
use crate::instances::Quantifier;
use crate::parse::ParseError;
use std::collections::BTreeMap;
use std::sync::Arc;
use thiserror::Error;

/// Values of the labels at one step, provided by the caller.
///
/// `agent` is `None` for an atom without placeholder, `Some(id)` for `name#k` in an instance
/// whose `k`-th agent is `id`. `None` as the answer means the label is missing, which the
/// monitor reports as an error (never a silent false).
pub trait Valuation {
    /// The value of label `atom` (for `agent`), or `None` if it has none.
    fn value(&self, atom: &str, agent: Option<u32>) -> Option<bool>;
}

impl<F: Fn(&str, Option<u32>) -> Option<bool>> Valuation for F {
    fn value(&self, atom: &str, agent: Option<u32>) -> Option<bool> {
        self(atom, agent)
    }
}

/// Labels by name only (atoms with a placeholder are never found).
impl Valuation for BTreeMap<String, bool> {
    fn value(&self, atom: &str, agent: Option<u32>) -> Option<bool> {
        match agent {
            None => self.get(atom).copied(),
            Some(_) => None,
        }
    }
}

/// Labels by (name, agent).
impl Valuation for BTreeMap<(String, Option<u32>), bool> {
    fn value(&self, atom: &str, agent: Option<u32>) -> Option<bool> {
        self.get(&(atom.to_string(), agent)).copied()
    }
}

/// Errors while monitoring.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
pub enum MonitorError {
    /// The valuation has no value for an atom of the rule.
    #[error("{}", missing_message(atom, *agent))]
    MissingAtom {
        /// The label name.
        atom: String,
        /// The agent it is relative to, for `name#k` atoms.
        agent: Option<u32>,
    },
    /// An agent tuple of the wrong length was given for a rule.
    #[error("rule has {expected} agent placeholders but {got} agents were given")]
    TupleArity {
        /// The rule's placeholder count K.
        expected: usize,
        /// The tuple length given.
        got: usize,
    },
    /// Saved states do not match the instances.
    #[error("{got} saved states given for {expected} rule instances")]
    StateCount {
        /// Number of instances.
        expected: usize,
        /// Number of states given.
        got: usize,
    },
}

fn missing_message(atom: &str, agent: Option<u32>) -> String {
    match agent {
        Some(a) => format!("no value for atom `{atom}` of agent {a}"),
        None => format!("no value for atom `{atom}`"),
    }
}

/// Errors while building a rule.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum RuleError {
    /// The formula text does not parse.
    #[error("rule `{rule}`: {source}")]
    Parse {
        /// Rule name.
        rule: String,
        /// The syntax error.
        source: ParseError,
    },
    /// The formula does not compile within the limits.
    #[error("rule `{rule}`: {source}")]
    Compile {
        /// Rule name.
        rule: String,
        /// The compile error.
        source: CompileError,
    },
    /// The weight is not a finite number <= 0.
    #[error("rule `{rule}`: weight {weight} is not a finite non-positive number")]
    Weight {
        /// Rule name.
        rule: String,
        /// The rejected weight.
        weight: f64,
    },
}

/// The state of one rule instance: automaton state and violation count. Small and `Copy`, so
/// a search tree can store one per rule per node.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct MonitorState {
    /// Automaton state.
    pub q: u32,
    /// Violations counted so far.
    pub violations: u32,
}

impl MonitorState {
    /// The initial automaton state with `violations` already counted (for tests and replay).
    pub fn with_violations(self, violations: u32) -> MonitorState {
        MonitorState { violations, ..self }
    }
}

const VIOLATION: u32 = 1 << 31;
const TARGET: u32 = VIOLATION - 1;

/// The hot-path form of a rule: a fused transition table whose entries already hold the reset
/// target and a violation flag, so a step is one load, one add and one indexed penalty load.
#[derive(Clone, Debug)]
pub struct Monitor {
    table: Arc<[u32]>,
    accepts_end: Arc<[bool]>,
    shift: u32,
    mask: u64,
    penalty: [f64; 2],
}

impl Monitor {
    /// Builds the monitor of `dfa` with penalty `weight` per violation.
    ///
    /// # Panics
    /// If the automaton has 2^31 states or more (the compiler's limits keep it far below).
    pub fn new(dfa: &Dfa, weight: f64) -> Monitor {
        assert!(
            dfa.num_states() < VIOLATION,
            "automaton too large for a monitor"
        );
        // a violation restarts at the dead state's reset target: the initial state, with the
        // past memory kept for a formula with past operators
        let table: Vec<u32> = dfa
            .transition_table()
            .iter()
            .map(|&t| {
                if dfa.is_dead(t) {
                    dfa.reset_target(t) | VIOLATION
                } else {
                    t
                }
            })
            .collect();
        let accepts_end: Vec<bool> = (0..dfa.num_states()).map(|q| dfa.accepts_end(q)).collect();
        Monitor {
            table: table.into(),
            accepts_end: accepts_end.into(),
            shift: dfa.num_atoms(),
            mask: dfa.num_letters() - 1,
            penalty: [0.0, weight],
        }
    }

    /// A fresh state: initial automaton state, no violations.
    pub fn initial_state(&self) -> MonitorState {
        MonitorState {
            q: 0,
            violations: 0,
        }
    }

    /// The penalty weight per violation.
    pub fn weight(&self) -> f64 {
        self.penalty[1]
    }

    /// Reads one letter (bit mask over the rule's atoms): returns the weight on a violation
    /// (and resets to the initial state), 0 otherwise. Allocation-free and branch-free.
    ///
    /// # Panics
    /// If `state` does not belong to this monitor's automaton.
    #[inline]
    pub fn step(&self, state: &mut MonitorState, letter: u64) -> f64 {
        self.penalty[self.step_violation(state, letter) as usize]
    }

    /// [`Monitor::step`] returning 1 when the letter completes a violation, 0 otherwise,
    /// instead of the penalty: for loops that sum many instances' penalties, which add the
    /// weight once per 1 afterwards. The same sum bit for bit: the penalties left out are
    /// `+0.0`, and a sum of non-positive weights started at `+0.0` is never `-0.0`, so adding
    /// `+0.0` never changed it.
    #[inline]
    pub fn step_violation(&self, state: &mut MonitorState, letter: u64) -> u32 {
        let e = self.table[((state.q as usize) << self.shift) | (letter & self.mask) as usize];
        let v = e >> 31;
        state.q = e & TARGET;
        state.violations += v;
        v
    }

    /// The final transit: the weight when the steps read since the start or the last reset do
    /// not satisfy the rule, 0 otherwise.
    #[inline]
    pub fn final_transit(&self, state: &MonitorState) -> f64 {
        self.penalty[(!self.accepts_end[state.q as usize]) as usize]
    }
}

/// A traffic rule: a name, an LTLf formula, a negative weight and its compiled automaton.
#[derive(Clone, Debug)]
pub struct Rule {
    name: String,
    formula: Formula,
    dfa: Arc<Dfa>,
    monitor: Monitor,
    placeholders: u32,
    quantifier: Quantifier,
}

impl Rule {
    /// Parses and compiles a rule.
    pub fn parse(
        name: &str,
        formula: &str,
        weight: f64,
        options: &CompileOptions,
    ) -> Result<Rule, RuleError> {
        let f = Formula::parse(formula).map_err(|source| RuleError::Parse {
            rule: name.to_string(),
            source,
        })?;
        Rule::new(name, f, weight, options)
    }

    /// Compiles a rule from a parsed formula.
    pub fn new(
        name: &str,
        formula: Formula,
        weight: f64,
        options: &CompileOptions,
    ) -> Result<Rule, RuleError> {
        let dfa = Dfa::compile(&formula, options).map_err(|source| RuleError::Compile {
            rule: name.to_string(),
            source,
        })?;
        Rule::from_dfa(name, formula, weight, Arc::new(dfa))
    }

    /// Builds a rule around an already compiled automaton (shared, e.g. between rules that
    /// differ only in weight). `dfa` must be the compilation of `formula`.
    pub fn from_dfa(
        name: &str,
        formula: Formula,
        weight: f64,
        dfa: Arc<Dfa>,
    ) -> Result<Rule, RuleError> {
        if !weight.is_finite() || weight > 0.0 {
            return Err(RuleError::Weight {
                rule: name.to_string(),
                weight,
            });
        }
        let monitor = Monitor::new(&dfa, weight);
        let placeholders = formula.placeholders();
        Ok(Rule {
            name: name.to_string(),
            formula,
            dfa,
            monitor,
            placeholders,
            quantifier: Quantifier::ForAll,
        })
    }

    /// The rule with its instances combined by `quantifier` (default [`Quantifier::ForAll`]).
    pub fn with_quantifier(self, quantifier: Quantifier) -> Rule {
        Rule { quantifier, ..self }
    }

    /// How the rule's instances combine into its violations.
    pub fn quantifier(&self) -> Quantifier {
        self.quantifier
    }

    /// The rule's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The rule's formula.
    pub fn formula(&self) -> &Formula {
        &self.formula
    }

    /// The penalty per violation (<= 0).
    pub fn weight(&self) -> f64 {
        self.monitor.weight()
    }

    /// The compiled automaton.
    pub fn dfa(&self) -> &Arc<Dfa> {
        &self.dfa
    }

    /// The rule's atoms, in letter-bit order.
    pub fn atoms(&self) -> &[Atom] {
        self.dfa.atoms()
    }

    /// The monitor (hot path).
    pub fn monitor(&self) -> &Monitor {
        &self.monitor
    }

    /// Number of agent placeholders `K` (`#0..#(K-1)`).
    pub fn placeholders(&self) -> u32 {
        self.placeholders
    }

    /// Whether the rule is a safety rule (prefix-closed language).
    pub fn is_safety(&self) -> bool {
        self.dfa.is_safety()
    }

    /// A fresh monitor state.
    pub fn initial_state(&self) -> MonitorState {
        self.monitor.initial_state()
    }

    /// Builds the letter of the instance for agent tuple `agents` (`agents[k]` is the agent
    /// of placeholder `#k`) from a valuation.
    pub fn letter<V: Valuation + ?Sized>(
        &self,
        valuation: &V,
        agents: &[u32],
    ) -> Result<u64, MonitorError> {
        if agents.len() != self.placeholders as usize {
            return Err(MonitorError::TupleArity {
                expected: self.placeholders as usize,
                got: agents.len(),
            });
        }
        let mut letter = 0u64;
        for (i, a) in self.dfa.atoms().iter().enumerate() {
            let agent = a.placeholder.map(|k| agents[k as usize]);
            match valuation.value(&a.name, agent) {
                Some(true) => letter |= 1 << i,
                Some(false) => {}
                None => {
                    return Err(MonitorError::MissingAtom {
                        atom: a.name.clone(),
                        agent,
                    });
                }
            }
        }
        Ok(letter)
    }

    /// The letter of the absent agent of an existential rule ([`Quantifier::Exists`]): the
    /// atoms without placeholder from `valuation`, every `name#k` atom false.
    pub fn absent_letter<V: Valuation + ?Sized>(&self, valuation: &V) -> Result<u64, MonitorError> {
        let mut letter = 0u64;
        for (i, a) in self.dfa.atoms().iter().enumerate() {
            if a.placeholder.is_some() {
                continue;
            }
            match valuation.value(&a.name, None) {
                Some(true) => letter |= 1 << i,
                Some(false) => {}
                None => {
                    return Err(MonitorError::MissingAtom {
                        atom: a.name.clone(),
                        agent: None,
                    });
                }
            }
        }
        Ok(letter)
    }

    /// One monitor step from a valuation (see [`Monitor::step`]).
    pub fn step<V: Valuation + ?Sized>(
        &self,
        state: &mut MonitorState,
        valuation: &V,
        agents: &[u32],
    ) -> Result<f64, MonitorError> {
        let l = self.letter(valuation, agents)?;
        Ok(self.monitor.step(state, l))
    }

    /// One monitor step on a letter the caller built itself (fast path).
    #[inline]
    pub fn step_letter(&self, state: &mut MonitorState, letter: u64) -> f64 {
        self.monitor.step(state, letter)
    }

    /// The final transit (see [`Monitor::final_transit`]).
    #[inline]
    pub fn final_transit(&self, state: &MonitorState) -> f64 {
        self.monitor.final_transit(state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rule(f: &str) -> Rule {
        Rule::parse("r", f, -1.0, &CompileOptions::default()).unwrap()
    }

    #[test]
    fn monitor_state_is_small_and_copy() {
        fn is_copy<T: Copy>() {}
        is_copy::<MonitorState>();
        assert_eq!(std::mem::size_of::<MonitorState>(), 8);
    }

    #[test]
    fn penalties_are_positive_zero_or_the_weight() {
        let r = rule("G a");
        let mut s = r.initial_state();
        let p = r.step_letter(&mut s, 1);
        assert!(p == 0.0 && p.is_sign_positive());
        assert_eq!(r.step_letter(&mut s, 0), -1.0);
        assert_eq!(s, r.initial_state().with_violations(1));
    }

    #[test]
    fn missing_atom_names_it_and_agent() {
        let r = rule("G(a & b#0)");
        let v = |name: &str, _agent: Option<u32>| (name == "a").then_some(true);
        let mut s = r.initial_state();
        let e = r.step(&mut s, &v, &[7]).unwrap_err();
        assert_eq!(
            e,
            MonitorError::MissingAtom {
                atom: "b".into(),
                agent: Some(7)
            }
        );
        assert_eq!(e.to_string(), "no value for atom `b` of agent 7");
        assert_eq!(s, r.initial_state(), "state untouched on error");
        assert_eq!(
            r.step(&mut s, &v, &[]).unwrap_err(),
            MonitorError::TupleArity {
                expected: 1,
                got: 0
            }
        );
    }

    #[test]
    fn weights_must_be_finite_and_non_positive() {
        let o = CompileOptions::default();
        assert!(matches!(
            Rule::parse("r", "G a", 1.0, &o),
            Err(RuleError::Weight { .. })
        ));
        assert!(matches!(
            Rule::parse("r", "G a", f64::NAN, &o),
            Err(RuleError::Weight { .. })
        ));
        let e = Rule::parse("zip", "G (", -1.0, &o).unwrap_err();
        assert!(e.to_string().starts_with("rule `zip`: column 4"), "{e}");
    }
}

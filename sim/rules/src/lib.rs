//! `rulesim-rules`: traffic rules in LTL on finite traces.
//!
//! Owns: the rule language (Spot's infix LTL with bounded future operators `F[a,b]`, `G[a,b]`,
//! `X[n]` and past operators `Y Z O H S T`, bounds in steps or in seconds), its parser, the
//! LTLf -> DFA compiler (past memory folded into the states), rule monitors with the
//! reference semantics (violation = dead state, penalty, reset to the initial state with the
//! past memory kept; final transit), the offline evaluator (the truth of a formula at every
//! position of a trace), multi-agent instantiation (universal and existential rules), the
//! lint, and the `ltlf` CLI. Knows nothing about vehicles: atoms are names, their values come
//! from a caller-provided valuation.
//!
//! May depend on: no project crate (external crates only).
//!
//! # Overview
//!
//! ```
//! use rulesim_rules::{CompileOptions, Rule, StepSize};
//! let rule = Rule::parse("safe", "G sd_front", -1.0, &CompileOptions::default()).unwrap();
//! let mut s = rule.initial_state();
//! assert_eq!(rule.step_letter(&mut s, 1), 0.0); // sd_front true
//! assert_eq!(rule.step_letter(&mut s, 0), -1.0); // violated: penalty, reset
//! assert_eq!(rule.final_transit(&s), 0.0);
//!
//! // bounds in seconds need the trace's step: 0.5 s at 0.1 s is 5 steps
//! let o = CompileOptions::default().with_step(StepSize::from_seconds(0.1).unwrap());
//! let cut_in = Rule::parse("r", "G(p -> O[0,0.5s] q)", -1.0, &o).unwrap();
//! assert!(cut_in.dfa().has_memory());
//! ```
//!
//! * [`Formula::parse`] / `Display`: the syntax in and out (DESIGN.md §4).
//! * [`Dfa::compile`]: minimal complete DFA (see [`compile`] for the construction).
//! * [`Rule`], [`Monitor`], [`MonitorState`]: the per-instance monitor (hot path).
//! * [`RuleInstances`]: instantiation over ordered tuples of distinct other agents, combined
//!   by the rule's [`Quantifier`] (`ForAll`, `Exists`).
//! * [`Evaluator`]: the offline semantics at every position ([`eval`]).
//! * [`lint`]: what a rule's automaton says before any scenario runs.

pub mod bounds;
pub mod compile;
pub mod eval;
pub mod formula;
pub mod instances;
pub mod lint;
pub mod monitor;
pub mod parse;
mod past;

pub use bounds::{StepSize, StepSizeError};
pub use compile::{CompileError, CompileOptions, Dfa};
pub use eval::Evaluator;
pub use formula::{Amount, Atom, Bound, Formula, Interval, Strength};
pub use instances::{Instance, Quantifier, RuleInstances, SyncSummary};
pub use monitor::{Monitor, MonitorError, MonitorState, Rule, RuleError, Valuation};
pub use parse::{MAX_NESTING, MAX_TOKENS, ParseError};

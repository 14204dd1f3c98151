//! `rulesim-rules`: traffic rules in LTL on finite traces.
//!
//! Owns: the LTLf parser (Spot's infix syntax), the LTLf -> DFA compiler, rule monitors with the
//! reference semantics (violation = dead state, reset, final transit), multi-agent instantiation,
//! and the `ltlf` CLI. Knows nothing about vehicles: atoms are names, their values come from a
//! caller-provided valuation.
//!
//! May depend on: no project crate (external crates only).
//!
//! # Overview
//!
//! ```
//! use rulesim_rules::{CompileOptions, Rule};
//! let rule = Rule::parse("safe", "G sd_front", -1.0, &CompileOptions::default()).unwrap();
//! let mut s = rule.initial_state();
//! assert_eq!(rule.step_letter(&mut s, 1), 0.0); // sd_front true
//! assert_eq!(rule.step_letter(&mut s, 0), -1.0); // violated: penalty, reset
//! assert_eq!(rule.final_transit(&s), 0.0);
//! ```
//!
//! * [`Formula::parse`] / `Display`: Spot syntax in and out.
//! * [`Dfa::compile`]: minimal complete DFA (see [`compile`] for the construction).
//! * [`Rule`], [`Monitor`], [`MonitorState`]: the per-instance monitor (hot path).
//! * [`RuleInstances`]: instantiation over ordered tuples of distinct other agents.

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

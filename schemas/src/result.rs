//! The result of one episode, as printed by `rulesim run --json` and stored in batch results.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The whole ego polygon lay inside the goal region.
    Goal,
    /// The ego polygon intersected another vehicle's.
    Collision,
    /// The ego polygon left the drivable area.
    OffRoad,
    /// The time limit passed first.
    Timeout,
    /// The episode was stopped by a fault (planner error, invalid action, ...).
    Aborted,
}

impl Outcome {
    /// The snake_case name.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Goal => "goal",
            Outcome::Collision => "collision",
            Outcome::OffRoad => "off_road",
            Outcome::Timeout => "timeout",
            Outcome::Aborted => "aborted",
        }
    }
}

impl fmt::Display for Outcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// What the evaluators found over an episode.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EvaluatorData {
    /// The other vehicle the ego first collided with, and the tick.
    pub collision: Option<(u32, u64)>,
    /// The tick the ego first left the drivable area.
    pub off_road_tick: Option<u64>,
    /// The tick the goal was reached.
    pub goal_tick: Option<u64>,
    /// Collisions among the other vehicles: pairs that started to overlap (each pair counted
    /// once per contact), as `(tick, id_a, id_b)` with `id_a < id_b`.
    pub others_collisions: Vec<(u64, u32, u32)>,
    /// Minimum bumper-to-bumper gap from the ego to the vehicle directly ahead in its lane (m).
    pub min_front_gap_m: Option<f64>,
    /// Number of other vehicles that left the map at its exit during the episode.
    pub others_exited: u32,
}

/// One episode's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    /// Scenario name.
    pub scenario: String,
    /// Ego agent id.
    pub ego: u32,
    /// Episode seed.
    pub seed: u64,
    /// Planner name.
    pub planner: String,
    /// How it ended.
    pub outcome: Outcome,
    /// Why, for aborted episodes.
    pub reason: Option<String>,
    /// Number of world steps.
    pub steps: u64,
    /// Simulated time in seconds (steps x world step).
    pub sim_time_s: f64,
    /// The ego collided.
    pub collided: bool,
    /// The ego reached its goal.
    pub reached_goal: bool,
    /// Digest of the final state, 16 hex digits.
    pub final_digest: String,
    /// Path of the recording, if one was written.
    pub recording: Option<String>,
    /// Evaluator details.
    pub evaluators: EvaluatorData,
    /// Name of the rule set the LTL evaluators used (`None`: no rules).
    #[serde(default)]
    pub rule_set: Option<String>,
    /// Violations per rule over the episode, final transits included: rule name -> count.
    #[serde(default)]
    pub violations: BTreeMap<String, u32>,
    /// Per rule: the tick of the first violation (`None` if it was never violated).
    #[serde(default)]
    pub violation_first_tick: BTreeMap<String, Option<u64>>,
    /// Every violation, in the order they happened.
    #[serde(default)]
    pub violation_events: Vec<ViolationEvent>,
    /// Mean wall time of the planner's decisions (ms), measured around each call.
    #[serde(default)]
    pub planning_ms_mean: Option<f64>,
    /// Longest decision (ms).
    #[serde(default)]
    pub planning_ms_max: Option<f64>,
    /// Search iterations per second of planning time (search planners only): the runner's
    /// (`rulesim_engine::run_episode`), from the planner's budget per decision.
    #[serde(default)]
    pub iterations_per_s: Option<f64>,
}

/// One violation of one rule instance.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ViolationEvent {
    /// The rule's name.
    pub rule: String,
    /// The tick of the state whose labels completed the violation (for a final transit: the
    /// episode's last tick).
    pub tick: u64,
    /// The other agents bound to the rule's placeholders `#0..`, in order (empty for a rule
    /// about the ego alone).
    pub agents: Vec<u32>,
    /// True for a violation found by the final transit at the episode's end (the trace read
    /// since the last reset does not satisfy the rule), false for a dead automaton state.
    pub at_end: bool,
}

/// Formats a digest the way results and tools print it.
pub fn digest_hex(d: u64) -> String {
    format!("{d:016x}")
}

//! Planner variants and parameters, and the MCTS config file (TOML, `format = "rulesim-mcts"`,
//! `version = 1`; `scenarios/mcts/default.toml` is the defaults as a file, with the reasons).
//! Every key is optional; `rulesim ... --set key=value` overrides one (the value in TOML
//! syntax). The defaults follow the reference search (`klemense1/lexmamcts` with the parameters
//! of `bark-simulator/example_benchmark`'s merging configs, the only published ones; see
//! docs/FIDELITY.md for every difference):
//!
//! ```toml
//! format = "rulesim-mcts"
//! version = 1
//! iterations = 200          # search budget per planning step (never wall time)
//! horizon = 17              # edges from the root to the horizon: 17 x 0.6 s = 10.2 s ahead
//! edge_steps = 3            # world steps per edge: 3 x 0.2 s (the reference: 20 x 0.5 s)
//! discount = 0.9            # the reference γ
//! exploration = 1.41        # UCT constant per element: bonus c sqrt(2 ln N / n)
//! epsilon = 0.1             # ε-greedy: a random other action with this probability
//! collision_bounds = [-1.0, 0.0]   # return bounds for normalisation: a collision is -1
//! rule_bounds = [-1.0, 0.0]        # per rule element (penalty -1 per violation)
//! base_bounds = [-1000.0, 0.0]     # the comfort element (SA: its one element); the upper bound
//!                                  # of the last element is the largest mean at each node
//! collision_threshold = -0.19      # TLO threshold on the raw collision return (the reference)
//! rule_threshold = -0.3     # the same for every rule element; the base element has +infinity
//!                           # (a variant may give its own per element: rulesim-schemas' variant)
//! sa_collision_weight = 400.0 # SA has one element, r_col + r_base: a collision or leaving
//!                           # the road costs 400 (the reference's sa_mcts)
//! w_accel = 0.5             # r_base: -w_a a² Δt (the reference's acceleration weight)
//! w_lat = 0.0               # r_base: -w_lat |θ'| v² Δt (the reference: 0)
//! w_speed = 5.0             # r_base: -w_v |v - v_r| Δt, v at the start of the edge
//! w_potential = 32.0        # φ(s) = -w_φ |v - v_r| Δt (the reference potential weight)
//! desired_speed = 14.0      # v_r, the ego's desired speed (m/s)
//! threads = 1               # root-parallel search: N trees, iterations split between them
//! monitor = "edge"          # the rule monitors inside an edge: once at its end ("edge", as the
//!                           # reference) or at every world step ("tick", as the evaluators)
//! accel_cost = "edge"       # r_base's a: the edge's net speed change over its span ("edge", as
//!                           # the reference) or the commanded accelerations' mean square ("step")
//! predict_entries = false   # the prediction knows no vehicle that has not entered yet (the
//!                           # reference: BehaviorNotStarted); true lets them enter on time
//! predict_neighbours = "fresh" # the two others nearest to the ego are predicted as fresh
//!                           # clones of their model, losing a lane change in progress (the
//!                           # reference); "own" keeps every agent's state
//! ```
//!
//! `threads` is part of what a decision depends on: with `threads = 1` the search is the one
//! tree of the reference; with N > 1 it runs N independent trees (root parallelisation, see
//! [`crate::search::split_iterations`] and [`crate::search::thread_seed`]) and merges their root
//! statistics in thread order, so the action depends only on the seed and N, never on the
//! scheduling. The budget stays the total number of iterations.
//!
//! Which reward elements a planner optimises, and so which rules it monitors, is its variant's
//! ([`rulesim_schemas::VariantDef`], from a variants file; the paper's six are bundled): the
//! config holds the parameters every variant shares. (The former `zipper_rule` and
//! `safe_distance_rule` keys are gone: a variant names its rules itself.)

use serde::{Deserialize, Serialize};

/// The variants as data (names, labels, reward elements) live in `rulesim-schemas` (one
/// registry for the command line, the grid, the rows and the report); this crate turns each
/// element into its reward computation ([`crate::drive`]).
pub use rulesim_schemas::variant::{Element, VariantDef, VariantSet};

/// The planner's parameters (see the module docs for each one's meaning and default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MctsConfig {
    /// Must be "rulesim-mcts" in a file.
    pub format: String,
    /// Must be 1 in a file.
    pub version: u32,
    /// Iterations per search.
    pub iterations: u32,
    /// Edges to the horizon.
    pub horizon: u32,
    /// World steps per edge.
    pub edge_steps: u32,
    /// Discount γ.
    pub discount: f64,
    /// UCT exploration constant.
    pub exploration: f64,
    /// ε of the ε-greedy selection.
    pub epsilon: f64,
    /// Return bounds of the collision element.
    pub collision_bounds: [f64; 2],
    /// Return bounds of each rule element.
    pub rule_bounds: [f64; 2],
    /// Return bounds of the base element.
    pub base_bounds: [f64; 2],
    /// TLO threshold of the collision element (raw return).
    pub collision_threshold: f64,
    /// TLO threshold of each rule element (raw return).
    pub rule_threshold: f64,
    /// SA: the collision penalty's factor in r_col + r_base.
    pub sa_collision_weight: f64,
    /// Acceleration weight w_a.
    pub w_accel: f64,
    /// Lateral weight w_lat.
    pub w_lat: f64,
    /// Desired-velocity weight w_v.
    pub w_speed: f64,
    /// Potential weight w_φ.
    pub w_potential: f64,
    /// Desired speed v_r (m/s).
    pub desired_speed: f64,
    /// Search threads (root parallelisation; 1: the single tree).
    pub threads: u32,
    /// When the rule monitors of a tree edge step.
    pub monitor: MonitorSteps,
    /// What r_base's acceleration term squares.
    pub accel_cost: AccelCost,
    /// Whether the search's prediction lets the vehicles that have not entered yet enter at
    /// their entry ticks. `false` (the default, as the reference: BARK's `PredictionSettings`
    /// gives every agent not valid yet `BehaviorNotStarted`, so that it does not "suddenly
    /// show up" in the search) predicts only the vehicles on the map; `true` knows the
    /// scenario's future entries.
    pub predict_entries: bool,
    /// How the search predicts the agents nearest to the ego.
    pub predict_neighbours: PredictNeighbours,
}

/// How the search's root predicts the other agents nearest to the ego.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PredictNeighbours {
    /// The two others nearest to the ego get fresh clones of their behaviour model, as the
    /// reference's `BehaviorRulesMcts::Plan` (`GetNearestAgents(ego, 3)`, the ego included, with
    /// new `DefaultModel` instances): they forget a lane change in progress and track the lane
    /// of their centre until their MOBIL decides again (the default).
    #[default]
    Fresh,
    /// Every agent keeps its state, a change in progress included: the prediction is what
    /// would happen without noise (rulesim's profile).
    Own,
}

/// The number of nearest others [`PredictNeighbours::Fresh`] renews (the reference's
/// `GetNearestAgents(ego, 3)` less the ego).
pub const FRESH_NEIGHBOURS: usize = 2;

/// When the planner's rule monitors step inside a tree edge of `edge_steps` world steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MonitorSteps {
    /// After every world step, on the labels of each new state, as the episode's evaluators
    /// read the trace: a violation inside an edge is seen (rulesim's profile).
    Tick,
    /// Once per edge, on the labels of the edge's last state (the state where the edge ends:
    /// its last world step, or the step of a collision or of the goal), as the reference
    /// (`MvmctsState::Execute`) and DESIGN.md §5 step them (the default): about a third of the
    /// label and monitor work, blind to what happens between the ends of edges.
    #[default]
    Edge,
}

/// What the acceleration term `-w_a a² Δt` of r_base squares.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AccelCost {
    /// The edge's net speed change over its span, `a = (v_end - v_start) / Δt`, as the
    /// reference (`MvmctsState::Execute` reads its trajectory's first and last speed; the
    /// default): braking at a standstill costs nothing.
    #[default]
    Edge,
    /// The mean of the squared commanded accelerations of the edge's world steps (rulesim's
    /// first form; the same for a constant acceleration that the speed can follow).
    Step,
}

impl Default for MctsConfig {
    fn default() -> Self {
        MctsConfig {
            format: CONFIG_FORMAT.to_string(),
            version: CONFIG_VERSION,
            iterations: 200,
            horizon: 17,
            edge_steps: 3,
            discount: 0.9,
            exploration: 1.41,
            epsilon: 0.1,
            collision_bounds: [-1.0, 0.0],
            rule_bounds: [-1.0, 0.0],
            base_bounds: [-1000.0, 0.0],
            collision_threshold: -0.19,
            rule_threshold: -0.3,
            sa_collision_weight: 400.0,
            w_accel: 0.5,
            w_lat: 0.0,
            w_speed: 5.0,
            w_potential: 32.0,
            desired_speed: 14.0,
            threads: 1,
            monitor: MonitorSteps::Edge,
            accel_cost: AccelCost::Edge,
            predict_entries: false,
            predict_neighbours: PredictNeighbours::Fresh,
        }
    }
}

/// The config file's format tag.
pub const CONFIG_FORMAT: &str = "rulesim-mcts";
/// The most search threads a planner may use.
pub const MAX_THREADS: u32 = 256;
/// The config format version this build reads.
pub const CONFIG_VERSION: u32 = 1;

/// Why a configuration could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The file does not parse.
    #[error("{file}: {message}")]
    File {
        /// The file's name.
        file: String,
        /// What is wrong (with line and column where TOML gives them).
        message: String,
    },
    /// A `--set key=value` override is malformed.
    #[error("--set {0}: {1}")]
    Set(String, String),
    /// A value is out of range.
    #[error("{0}")]
    Range(String),
}

fn toml_message(text: &str, e: &toml::de::Error) -> String {
    match e.span() {
        Some(sp) => {
            let lc = rulesim_schemas::source::line_col(text, sp.start);
            format!("{lc}: {}", e.message().trim())
        }
        None => e.message().trim().to_string(),
    }
}

impl MctsConfig {
    /// Builds a configuration from an optional file (name, text) and `key=value` overrides.
    pub fn load(file: Option<(&str, &str)>, sets: &[String]) -> Result<MctsConfig, ConfigError> {
        let mut table: toml::Table = match file {
            Some((name, text)) => toml::from_str(text).map_err(|e| ConfigError::File {
                file: name.to_string(),
                message: toml_message(text, &e),
            })?,
            None => toml::Table::new(),
        };
        for s in sets {
            let Some((k, v)) = s.split_once('=') else {
                return Err(ConfigError::Set(
                    s.clone(),
                    "expected key=value (value in TOML syntax, e.g. horizon=30 or monitor=\"tick\")".into(),
                ));
            };
            let k = k.trim();
            let parsed: toml::Table = toml::from_str(&format!("{k} = {}", v.trim()))
                .or_else(|_| toml::from_str(&format!("{k} = \"{}\"", v.trim())))
                .map_err(|e| ConfigError::Set(s.clone(), e.message().trim().to_string()))?;
            table.extend(parsed);
        }
        let name = file.map_or("--set", |f| f.0).to_string();
        let text = toml::to_string(&table).unwrap_or_default();
        let c: MctsConfig = toml::from_str(&text).map_err(|e| {
            // name the override that broke it, if one did
            let culprit = sets.iter().find(|s| {
                let Some((k, _)) = s.split_once('=') else {
                    return false;
                };
                let mut only = toml::Table::new();
                if let Some(v) = table.get(k.trim()) {
                    only.insert(k.trim().to_string(), v.clone());
                }
                let t = toml::to_string(&only).unwrap_or_default();
                toml::from_str::<MctsConfig>(&t).is_err()
            });
            match culprit {
                Some(s) => ConfigError::Set(s.clone(), e.message().trim().to_string()),
                None => ConfigError::File {
                    file: name.clone(),
                    message: e.message().trim().to_string(),
                },
            }
        })?;
        c.check()?;
        Ok(c)
    }

    /// The configuration with a planner description's own budget and threads (typed, after
    /// the file and the overrides, which they win over), checked again.
    pub fn with_budget(
        mut self,
        iterations: Option<u32>,
        threads: Option<u32>,
    ) -> Result<MctsConfig, ConfigError> {
        if let Some(n) = iterations {
            self.iterations = n;
        }
        if let Some(n) = threads {
            self.threads = n;
        }
        self.check()?;
        Ok(self)
    }

    fn check(&self) -> Result<(), ConfigError> {
        let bad = |m: String| Err(ConfigError::Range(m));
        if self.format != CONFIG_FORMAT || self.version != CONFIG_VERSION {
            return bad(format!(
                "expected format = \"{CONFIG_FORMAT}\" and version = {CONFIG_VERSION}, found \"{}\" and {}",
                self.format, self.version
            ));
        }
        if self.iterations == 0 || self.horizon == 0 || self.edge_steps == 0 {
            return bad("iterations, horizon and edge_steps must be at least 1".into());
        }
        if !(1..=MAX_THREADS).contains(&self.threads) {
            return bad(format!(
                "threads must be in 1..={MAX_THREADS}, found {}",
                self.threads
            ));
        }
        if !(0.0..1.0).contains(&self.epsilon) {
            return bad(format!("epsilon must be in [0, 1), found {}", self.epsilon));
        }
        for (n, t) in [
            ("collision_threshold", self.collision_threshold),
            ("rule_threshold", self.rule_threshold),
        ] {
            if t.is_nan() {
                return bad(format!("{n} must be a number, found NaN"));
            }
        }
        if !(self.discount > 0.0 && self.discount <= 1.0) {
            return bad(format!(
                "discount must be in (0, 1], found {}",
                self.discount
            ));
        }
        for (n, b) in [
            ("collision_bounds", self.collision_bounds),
            ("rule_bounds", self.rule_bounds),
            ("base_bounds", self.base_bounds),
        ] {
            if !(b[0].is_finite() && b[1].is_finite() && b[0] < b[1]) {
                return bad(format!(
                    "{n} must be [low, high] with low < high, found {b:?}"
                ));
            }
        }
        for (n, x) in [
            ("exploration", self.exploration),
            ("sa_collision_weight", self.sa_collision_weight),
            ("w_accel", self.w_accel),
            ("w_lat", self.w_lat),
            ("w_speed", self.w_speed),
            ("w_potential", self.w_potential),
            ("desired_speed", self.desired_speed),
        ] {
            if !(x.is_finite() && x >= 0.0) {
                return bad(format!("{n} must be a finite number >= 0, found {x}"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_overrides_and_errors() {
        let c = MctsConfig::load(None, &[]).unwrap();
        assert_eq!(c, MctsConfig::default());
        let c = MctsConfig::load(
            Some((
                "c.toml",
                "format = \"rulesim-mcts\"\nversion = 1\nhorizon = 30\n",
            )),
            &["iterations=1000".into(), "monitor=tick".into()],
        )
        .unwrap();
        assert_eq!((c.horizon, c.iterations), (30, 1000));
        assert_eq!(c.monitor, MonitorSteps::Tick);
        let e = MctsConfig::load(None, &["horizon=x".into()]).unwrap_err();
        assert!(
            e.to_string().starts_with("--set horizon=x: invalid type"),
            "{e}"
        );
        let e = MctsConfig::load(None, &["horizn=3".into()]).unwrap_err();
        assert!(e.to_string().contains("unknown field `horizn`"), "{e}");
        let e = MctsConfig::load(None, &["discount=1.5".into()]).unwrap_err();
        assert!(e.to_string().contains("discount must be in (0, 1]"), "{e}");
        let e = MctsConfig::load(Some(("c.toml", "horizon = \n")), &[]).unwrap_err();
        assert!(e.to_string().starts_with("c.toml: 1:"), "{e}");
        let e = MctsConfig::load(None, &["threads=0".into()]).unwrap_err();
        assert!(e.to_string().contains("threads must be in 1..=256"), "{e}");
        assert_eq!(
            MctsConfig::load(None, &["monitor=edge".into()])
                .unwrap()
                .monitor,
            MonitorSteps::Edge
        );
        let e = MctsConfig::load(None, &["monitor=edges".into()]).unwrap_err();
        assert!(
            e.to_string().contains("--set monitor=edges")
                && e.to_string().contains("unknown variant `edges`"),
            "{e}"
        );
        assert_eq!(
            MctsConfig::load(None, &["threads=2".into()])
                .unwrap()
                .threads,
            2
        );
        let e = MctsConfig::load(None, &["iterations".into()]).unwrap_err();
        assert!(e.to_string().contains("expected key=value"), "{e}");
    }

    #[test]
    fn the_bundled_config_file_is_the_defaults() {
        let text = include_str!("../../../scenarios/mcts/default.toml");
        let c = MctsConfig::load(Some(("default.toml", text)), &[]).unwrap();
        assert_eq!(c, MctsConfig::default());
    }
}

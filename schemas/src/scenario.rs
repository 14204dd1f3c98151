//! The scenario file format (TOML, `format = "rulesim-scenario"`, `version = 1`).
//!
//! ```toml
//! format = "rulesim-scenario"
//! version = 1
//! name = "hand_01_single_merge"
//! description = "optional free text"
//! map = "../maps/merging_mt.toml"   # path relative to this file
//! ego = 2                          # must be one of the agents' ids
//! time_limit_s = 30.0              # optional, default 30 s
//!
//! [goal]                           # the whole ego polygon must lie inside
//! polygon = [[103.0, -6.0], [127.0, -6.0], [127.0, 6.0], [103.0, 6.0]]
//!
//! [[agents]]
//! id = 1
//! length = 4.2                     # m, > 0
//! width = 1.8                      # m, > 0
//! entry_tick = 0                   # optional: the tick the agent appears (default 0)
//! start = { lane = "left", s = 20.0, d = 0.0, v = 9.0 }    # lane-relative ...
//! # start = { x = 20.0, y = 0.0, theta = 0.0, v = 9.0 }   # ... or a pose
//! behavior = { v0 = 10.0 }         # optional overrides of the paper's IDM/MOBIL parameters
//! ```
//!
//! A top-level `behavior = { ... }` (before the first table) gives defaults for every agent;
//! an agent's own `behavior` keys win over it. `rulesim run --behavior`, an episode request's
//! `behavior` and a grid's `behavior` set it as if the file said so (the recording carries that
//! text), which is how a profile such as `grids/paper-rulesim.toml` switches the other agents'
//! behaviour without touching the scenarios.
//!
//! Every field is checked: unknown fields, wrong types, non-finite or negative sizes, unknown
//! lanes, overlapping starts and an ego that is not an agent are reported with file, line and
//! column (geometric checks happen when `rulesim-world` builds the world).

use serde::{Deserialize, Serialize};
use serde_spanned::Spanned;

use crate::source::{FormatError, SourceText, check_header};

/// The format tag every scenario file carries.
pub const SCENARIO_FORMAT: &str = "rulesim-scenario";
/// The scenario format version this build reads.
pub const SCENARIO_VERSION: u32 = 1;
/// Default episode time limit in seconds (the paper's 30 s).
pub const DEFAULT_TIME_LIMIT_S: f64 = 30.0;

/// A parsed scenario file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Must be `"rulesim-scenario"`.
    pub format: Spanned<String>,
    /// Must be 1.
    pub version: Spanned<u32>,
    /// Scenario name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// Map path, relative to the scenario file.
    pub map: Spanned<String>,
    /// The ego's agent id.
    pub ego: Spanned<u32>,
    /// Episode time limit in seconds.
    #[serde(default)]
    pub time_limit_s: Option<Spanned<f64>>,
    /// Behaviour defaults for every agent (an agent's own `behavior` keys win); already merged
    /// into each agent's [`AgentSpec::behavior`] by [`ScenarioFile::parse`].
    #[serde(default)]
    pub behavior: Option<Spanned<BehaviorSpec>>,
    /// The goal region.
    pub goal: Spanned<GoalSpec>,
    /// The agents (the ego included).
    pub agents: Vec<Spanned<AgentSpec>>,
}

/// The ego's goal region.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GoalSpec {
    /// A simple polygon, `[x, y]` points.
    pub polygon: Vec<[f64; 2]>,
}

/// One agent of a scenario.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AgentSpec {
    /// Agent id, unique in the scenario.
    pub id: u32,
    /// Vehicle length in m.
    pub length: f64,
    /// Vehicle width in m.
    pub width: f64,
    /// The tick at which the agent appears.
    #[serde(default)]
    pub entry_tick: u64,
    /// Initial state.
    pub start: StartSpec,
    /// Behavior parameter overrides.
    #[serde(default)]
    pub behavior: BehaviorSpec,
}

/// An initial state: either lane-relative (`lane`, `s`, optional `d`) or a pose (`x`, `y`,
/// `theta`); always a speed `v`.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StartSpec {
    /// Lane id for a lane-relative start.
    #[serde(default)]
    pub lane: Option<String>,
    /// Arc length along the lane's centerline (m).
    #[serde(default)]
    pub s: Option<f64>,
    /// Lateral offset from the centerline, left positive (m).
    #[serde(default)]
    pub d: Option<f64>,
    /// x of the box centre (m).
    #[serde(default)]
    pub x: Option<f64>,
    /// y of the box centre (m).
    #[serde(default)]
    pub y: Option<f64>,
    /// Heading (rad).
    #[serde(default)]
    pub theta: Option<f64>,
    /// Speed (m/s, >= 0).
    pub v: f64,
}

/// Overrides of the behavior parameters (`BehaviorMobilRuleBased`); absent ones take the
/// paper's defaults (see `rulesim-world`'s `BehaviorParams`).
#[derive(Debug, Clone, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BehaviorSpec {
    /// IDM desired velocity (m/s).
    pub v0: Option<f64>,
    /// IDM maximum acceleration (m/s²).
    pub a_max: Option<f64>,
    /// IDM desired time headway (s).
    pub headway: Option<f64>,
    /// IDM comfortable deceleration (m/s², positive).
    pub b_comf: Option<f64>,
    /// IDM minimum gap (m).
    pub s0: Option<f64>,
    /// IDM exponent.
    pub delta: Option<f64>,
    /// MOBIL politeness.
    pub politeness: Option<f64>,
    /// MOBIL safe deceleration (m/s², positive).
    pub b_safe: Option<f64>,
    /// MOBIL acceleration threshold (m/s²).
    pub a_thr: Option<f64>,
    /// Lane-change filter: minimum rear gap (m).
    pub min_rear_gap: Option<f64>,
    /// Lane-change filter: minimum front gap (m).
    pub min_front_gap: Option<f64>,
    /// Lane-change filter: time gap (s).
    pub time_gap: Option<f64>,
    /// Standard deviation of a per-step acceleration noise drawn from the agent's seeded stream
    /// (m/s²; default 0 = deterministic IDM).
    pub accel_noise_std: Option<f64>,
    /// How the lane-change decision measures distances: `"centre"` (the default, BARK's
    /// reference-point distances) or `"bumper"` (bumper to bumper, more cautious).
    pub lane_change_gaps: Option<LaneChangeGaps>,
    /// rulesim's physical check of a lane change (default false, BARK's decision: the
    /// lane-change filter and MOBIL alone): `true` starts one, and goes on with it while still
    /// in the old lane, only if the new follower can stop behind the vehicle.
    pub cut_in_check: Option<bool>,
    /// Where the IDM stops for the end of an ending lane: `"bark"` (the default: BARK's
    /// `BrakeForLaneEnd`, a standing obstacle `lane_end_stop_m` before the lane's end measured
    /// from the vehicle's centre, seen once it is within `lane_end_brake_within_m`) or
    /// `"bumper"` (rulesim's first rule: at the lane's usable end, from the front bumper, always
    /// seen).
    pub lane_end: Option<LaneEndRule>,
    /// With `lane_end = "bark"`: the stop point's distance before the lane's end (m; default
    /// 25 for the other agents, 30 for the ego's gap keeping, the reference configs').
    pub lane_end_stop_m: Option<f64>,
    /// With `lane_end = "bark"`: the stop point counts once it is this close (m; default 60).
    pub lane_end_brake_within_m: Option<f64>,
    /// The ego's macro actions after a lane change (only the ego's value is read): `"hold"`
    /// (the default, BARK's `BehaviorMPMacroActions`: a chosen change keeps its target lane
    /// under the following keep-lane actions; gap keeping returns to the lane of the ego's
    /// centre) or `"revert"` (every keep-lane action tracks the lane of the ego's centre).
    pub ego_lane_change: Option<EgoLaneChange>,
    /// Which vehicle the IDM follows: `"centre"` (the default, BARK's `GetAgentInFront`: the
    /// nearest vehicle ahead whose centre lies in the tracked lane; during a lane change only the
    /// target lane's) or `"overlap"` (rulesim's first rule: any vehicle overlapping the lane by
    /// more than 0.3 m, and during a change also the leader of the lane being left).
    pub idm_leader: Option<IdmLeader>,
    /// Which lanes a lane change may go to: `"bark"` (the default, BARK's
    /// `MinRemainingLaneCorridorDistance`: a lane is a candidate, the own one included, only
    /// while its corridor goes on for at least `lane_change_min_remaining_m` from the vehicle's
    /// centre; when none is, a change in progress is aborted) or `"longer"` (rulesim's first
    /// rule: never into a lane that ends sooner than the own one, exits endless).
    pub lane_change_targets: Option<LaneChangeTargets>,
    /// With `lane_change_targets = "bark"`: the remaining corridor length a lane needs (m;
    /// default 60, BARK's).
    pub lane_change_min_remaining_m: Option<f64>,
    /// How a vehicle steers along the lane it tracks: `"stanley"` (the default, BARK's
    /// `CalculateSteeringAngle`: Stanley on the front axle, the steering recomputed at each of
    /// ten Euler sub-steps of a world step, bounded by 0.2 rad and a 4 m/s² lateral
    /// acceleration) or `"pursuit"` (rulesim's first rule: pure pursuit, one steering per step,
    /// the world's sub-steps).
    pub tracking: Option<Tracking>,
    /// With `tracking = "stanley"`: the cross-track gain (default 1, BARK's class default).
    pub tracking_gain: Option<f64>,
}

/// `behavior.tracking`: how a vehicle steers along its lane.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Tracking {
    /// BARK's Stanley controller at ten Euler sub-steps.
    Stanley,
    /// Pure pursuit, one steering per step.
    Pursuit,
}

/// `behavior.idm_leader`: which vehicle the IDM follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum IdmLeader {
    /// The nearest vehicle ahead whose centre is in the lane (BARK's `GetAgentInFront`).
    Centre,
    /// Any vehicle overlapping the lane by more than 0.3 m (rulesim's first rule).
    Overlap,
}

/// `behavior.lane_change_targets`: which lanes a lane change may go to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LaneChangeTargets {
    /// BARK's `MinRemainingLaneCorridorDistance` filter.
    Bark,
    /// Never into a lane that ends sooner than the own one.
    Longer,
}

/// `behavior.lane_end`: where the IDM stops for an ending lane.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LaneEndRule {
    /// BARK's `BrakeForLaneEnd` with its distances.
    Bark,
    /// At the usable end, from the front bumper, always.
    Bumper,
}

/// `behavior.ego_lane_change`: what the ego's keep-lane actions track after a lane change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum EgoLaneChange {
    /// The target of the last change (BARK's macro actions).
    Hold,
    /// The lane of the ego's centre.
    Revert,
}

impl BehaviorSpec {
    /// This spec with every absent key taken from `defaults`.
    pub fn or(self, defaults: &BehaviorSpec) -> BehaviorSpec {
        let d = defaults;
        BehaviorSpec {
            v0: self.v0.or(d.v0),
            a_max: self.a_max.or(d.a_max),
            headway: self.headway.or(d.headway),
            b_comf: self.b_comf.or(d.b_comf),
            s0: self.s0.or(d.s0),
            delta: self.delta.or(d.delta),
            politeness: self.politeness.or(d.politeness),
            b_safe: self.b_safe.or(d.b_safe),
            a_thr: self.a_thr.or(d.a_thr),
            min_rear_gap: self.min_rear_gap.or(d.min_rear_gap),
            min_front_gap: self.min_front_gap.or(d.min_front_gap),
            time_gap: self.time_gap.or(d.time_gap),
            accel_noise_std: self.accel_noise_std.or(d.accel_noise_std),
            lane_change_gaps: self.lane_change_gaps.or(d.lane_change_gaps),
            cut_in_check: self.cut_in_check.or(d.cut_in_check),
            lane_end: self.lane_end.or(d.lane_end),
            lane_end_stop_m: self.lane_end_stop_m.or(d.lane_end_stop_m),
            lane_end_brake_within_m: self.lane_end_brake_within_m.or(d.lane_end_brake_within_m),
            ego_lane_change: self.ego_lane_change.or(d.ego_lane_change),
            idm_leader: self.idm_leader.or(d.idm_leader),
            lane_change_targets: self.lane_change_targets.or(d.lane_change_targets),
            lane_change_min_remaining_m: self
                .lane_change_min_remaining_m
                .or(d.lane_change_min_remaining_m),
            tracking: self.tracking.or(d.tracking),
            tracking_gain: self.tracking_gain.or(d.tracking_gain),
        }
    }
}

/// The distance measure of the lane-change decision (`behavior.lane_change_gaps`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LaneChangeGaps {
    /// Bumper to bumper.
    Bumper,
    /// Centre to centre, as BARK's `BehaviorLaneChangeRuleBased`/`BehaviorMobilRuleBased`.
    Centre,
}

impl ScenarioFile {
    /// Parses a scenario file's text, checking tag, version and the checks that need no map:
    /// finite positive sizes, finite speeds, unique ids, the ego among the agents, a complete
    /// start, a goal polygon with at least three finite points, a positive time limit.
    pub fn parse(src: &SourceText) -> Result<ScenarioFile, FormatError> {
        let sc: ScenarioFile =
            toml::from_str(&src.text).map_err(|e| FormatError::from_toml(src, &e))?;
        let err = |span, msg: String| Err(FormatError::at_span(src, Some(span), msg));
        check_header(
            src,
            &sc.format,
            &sc.version,
            SCENARIO_FORMAT,
            SCENARIO_VERSION,
        )?;
        if let Some(t) = &sc.time_limit_s
            && !(t.get_ref().is_finite() && *t.get_ref() > 0.0)
        {
            return err(
                t.span(),
                format!(
                    "time_limit_s: expected a finite number > 0, found {}",
                    t.get_ref()
                ),
            );
        }
        let goal = sc.goal.get_ref();
        if goal.polygon.len() < 3 {
            return err(
                sc.goal.span(),
                format!(
                    "goal.polygon: expected at least 3 points, found {}",
                    goal.polygon.len()
                ),
            );
        }
        if goal.polygon.iter().flatten().any(|c| !c.is_finite()) {
            return err(
                sc.goal.span(),
                "goal.polygon: expected finite coordinates".into(),
            );
        }
        if sc.agents.is_empty() {
            return err(
                sc.ego.span(),
                "expected at least one [[agents]] entry".into(),
            );
        }
        if let Some(b) = &sc.behavior
            && let Some(m) = check_behavior("", b.get_ref())
        {
            return err(b.span(), m);
        }
        let mut sc = sc;
        if let Some(defaults) = sc.behavior.as_ref().map(|b| b.get_ref().clone()) {
            for a in &mut sc.agents {
                let spec = a.get_mut();
                spec.behavior = std::mem::take(&mut spec.behavior).or(&defaults);
            }
        }
        let mut ids: Vec<u32> = Vec::with_capacity(sc.agents.len());
        for a in &sc.agents {
            let spec = a.get_ref();
            let id = spec.id;
            if ids.contains(&id) {
                return err(
                    a.span(),
                    format!("agent id {id} appears twice; ids must be unique"),
                );
            }
            ids.push(id);
            for (field, value) in [("length", spec.length), ("width", spec.width)] {
                if !(value.is_finite() && value > 0.0) {
                    return err(
                        a.span(),
                        format!("agent {id}: {field}: expected a finite number > 0, found {value}"),
                    );
                }
            }
            if let Some(m) = check_start(id, &spec.start)
                .or_else(|| check_behavior(&format!("agent {id}: "), &spec.behavior))
            {
                return err(a.span(), m);
            }
        }
        if !ids.contains(sc.ego.get_ref()) {
            return err(
                sc.ego.span(),
                format!(
                    "ego = {} is not among the agents' ids {:?}",
                    sc.ego.get_ref(),
                    ids
                ),
            );
        }
        Ok(sc)
    }

    /// The time limit in seconds (default 30 s).
    pub fn time_limit(&self) -> f64 {
        self.time_limit_s
            .as_ref()
            .map_or(DEFAULT_TIME_LIMIT_S, |t| *t.get_ref())
    }
}

fn check_start(id: u32, s: &StartSpec) -> Option<String> {
    let finite = |name: &str, v: Option<f64>| match v {
        Some(x) if !x.is_finite() => Some(format!(
            "agent {id}: start.{name}: expected a finite number, found {x}"
        )),
        _ => None,
    };
    for (n, v) in [
        ("s", s.s),
        ("d", s.d),
        ("x", s.x),
        ("y", s.y),
        ("theta", s.theta),
    ] {
        if let Some(m) = finite(n, v) {
            return Some(m);
        }
    }
    if !(s.v.is_finite() && s.v >= 0.0) {
        return Some(format!(
            "agent {id}: start.v: expected a finite speed >= 0, found {}",
            s.v
        ));
    }
    let lane_form = s.lane.is_some() || s.s.is_some() || s.d.is_some();
    let pose_form = s.x.is_some() || s.y.is_some() || s.theta.is_some();
    match (lane_form, pose_form) {
        (true, true) => Some(format!(
            "agent {id}: start: expected either lane/s/d or x/y/theta, not both"
        )),
        (false, false) => Some(format!(
            "agent {id}: start: expected lane and s (and optional d), or x, y and theta"
        )),
        (true, false) if s.lane.is_none() || s.s.is_none() => Some(format!(
            "agent {id}: start: a lane-relative start needs both lane and s"
        )),
        (false, true) if s.x.is_none() || s.y.is_none() || s.theta.is_none() => Some(format!(
            "agent {id}: start: a pose start needs x, y and theta"
        )),
        _ => None,
    }
}

/// The value checks of a behaviour table (finite, positive where it must be): the message of
/// the first that fails. `who` prefixes it (`"agent 3: "`, or nothing for the top-level
/// defaults and a grid's `behavior`).
pub fn check_behavior(who: &str, b: &BehaviorSpec) -> Option<String> {
    let fields = [
        ("v0", b.v0, true),
        ("a_max", b.a_max, true),
        ("headway", b.headway, false),
        ("b_comf", b.b_comf, true),
        ("s0", b.s0, false),
        ("delta", b.delta, true),
        ("politeness", b.politeness, false),
        ("b_safe", b.b_safe, true),
        ("a_thr", b.a_thr, false),
        ("min_rear_gap", b.min_rear_gap, false),
        ("min_front_gap", b.min_front_gap, false),
        ("time_gap", b.time_gap, false),
        ("accel_noise_std", b.accel_noise_std, false),
        ("lane_end_stop_m", b.lane_end_stop_m, false),
        ("lane_end_brake_within_m", b.lane_end_brake_within_m, false),
        (
            "lane_change_min_remaining_m",
            b.lane_change_min_remaining_m,
            false,
        ),
        ("tracking_gain", b.tracking_gain, true),
    ];
    for (name, v, strictly_positive) in fields {
        if let Some(x) = v {
            let ok = x.is_finite() && if strictly_positive { x > 0.0 } else { x >= 0.0 };
            if !ok {
                let want = if strictly_positive { "> 0" } else { ">= 0" };
                return Some(format!(
                    "{who}behavior.{name}: expected a finite number {want}, found {x}"
                ));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str = r#"format = "rulesim-scenario"
version = 1
name = "t"
map = "m.toml"
ego = 2

[goal]
polygon = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]

[[agents]]
id = 1
length = 4.0
width = 1.8
start = { lane = "left", s = 10.0, v = 9.0 }

[[agents]]
id = 2
length = 4.0
width = 1.8
start = { x = 1.0, y = 2.0, theta = 0.0, v = 9.0 }
behavior = { v0 = 14.0 }
"#;

    fn parse(t: &str) -> Result<ScenarioFile, FormatError> {
        ScenarioFile::parse(&SourceText::new("s.toml", t))
    }

    #[test]
    fn parses_both_start_forms() {
        let s = parse(OK).unwrap();
        assert_eq!(s.agents.len(), 2);
        assert_eq!(s.time_limit(), 30.0);
        assert_eq!(s.agents[1].get_ref().behavior.v0, Some(14.0));
    }

    #[test]
    fn ego_not_an_agent() {
        let e = parse(&OK.replace("ego = 2", "ego = 9")).unwrap_err();
        assert_eq!(e.at.unwrap().line, 5);
        assert!(e.message.contains("ego = 9 is not among"), "{e}");
    }

    #[test]
    fn nan_and_negative_sizes() {
        let e = parse(&OK.replacen("length = 4.0", "length = nan", 1)).unwrap_err();
        assert!(e.message.contains("agent 1: length"), "{e}");
        assert_eq!(e.at.unwrap().line, 10);
        let e = parse(&OK.replacen("width = 1.8", "width = -1.8", 2)).unwrap_err();
        assert!(e.message.contains("width"), "{e}");
        let e = parse(&OK.replace("v = 9.0 }\n\n", "v = -1.0 }\n\n")).unwrap_err();
        assert!(e.message.contains("start.v"), "{e}");
    }

    #[test]
    fn mixed_or_incomplete_starts() {
        let e = parse(&OK.replace("s = 10.0,", "s = 10.0, x = 3.0,")).unwrap_err();
        assert!(e.message.contains("not both"), "{e}");
        let e = parse(&OK.replace("lane = \"left\", s = 10.0,", "lane = \"left\",")).unwrap_err();
        assert!(e.message.contains("needs both lane and s"), "{e}");
    }

    #[test]
    fn duplicate_ids_and_typos() {
        let e = parse(&OK.replace("id = 2", "id = 1")).unwrap_err();
        assert!(e.message.contains("appears twice"), "{e}");
        let e = parse(&OK.replace("v0 = 14.0", "vo = 14.0")).unwrap_err();
        assert!(e.message.contains("unknown field `vo`"), "{e}");
        assert_eq!(e.at.unwrap().line, 21);
    }

    #[test]
    fn syntax_error_has_position() {
        let e = parse(&OK.replace("ego = 2", "ego = ")).unwrap_err();
        assert_eq!(e.at.unwrap().line, 5);
    }

    #[test]
    fn top_level_behavior_is_every_agents_default() {
        let t = OK.replace(
            "ego = 2\n",
            "ego = 2\nbehavior = { v0 = 11.0, cut_in_check = false }\n",
        );
        let s = parse(&t).unwrap();
        let (a, b) = (
            &s.agents[0].get_ref().behavior,
            &s.agents[1].get_ref().behavior,
        );
        assert_eq!((a.v0, a.cut_in_check), (Some(11.0), Some(false)));
        // the agent's own key wins, the rest comes from the defaults
        assert_eq!((b.v0, b.cut_in_check), (Some(14.0), Some(false)));
        let e = parse(&t.replace("v0 = 11.0", "b_safe = -1.0")).unwrap_err();
        assert!(e.message.starts_with("behavior.b_safe: expected"), "{e}");
        assert_eq!(e.at.unwrap().line, 6);
    }

    #[test]
    fn bad_behavior_and_goal() {
        let e = parse(&OK.replace("v0 = 14.0", "b_safe = 0.0")).unwrap_err();
        assert!(e.message.contains("behavior.b_safe"), "{e}");
        let e = parse(&OK.replace("[1.0, 1.0]]", "]")).unwrap_err();
        assert!(e.message.contains("at least 3 points"), "{e}");
    }
}

//! Traffic labels: the atomic propositions of the rules, computed from a world state
//! (DESIGN.md §4). All are relative to the ego; the `#k` ones to another agent k.
//!
//! Definitions. A vehicle's *lane* is the lane its box centre lies in, or the nearest lane; its
//! *corridor* is the corridor of that lane (BARK's nearest lane corridor). Arc lengths `s` and
//! lateral offsets `d` are of box centres (BARK's reference points); bumpers are
//! `s ± length/2`. Each label mirrors a BARK label function
//! (`bark/world/evaluation/ltl/label_functions/`, at the commit the paper's planner pinned);
//! where we differ, the last column says how (docs/FIDELITY.md has the ledger).
//!
//! | label | true when | BARK | difference |
//! |---|---|---|---|
//! | `in_direct_front#k` | k is the vehicle directly in front of the ego in the ego's corridor: the nearest vehicle whose centre is ahead of the ego's (larger `s`) and inside the lane (`\|d\|` at most half the lane width there), [`World::front_in_lane`] | `precedes#k` (`PrecedingAgentLabelFunction`: `GetAgentInFront` on the ego's nearest lane corridor) | none. IDM brakes for more (any vehicle overlapping the lane by more than [`crate::world::OCCUPY_OVERLAP`], [`World::leader_on`]) |
//! | `merged_ego`, `merged#k` | the vehicle's centre has passed the merge point along the continuing corridor ([`crate::road::Road::merge_corridor`]): its arc length on that corridor exceeds the merge point's. A vehicle still in the ending lane is never merged | `ego_merged`, `merged#k` (`EgoBeyondPointLabelFunction`, `AgentBeyondPointLabelFunction`, point (966, 1008) on DR_DEU_Merging_MT) | BARK projects onto the vehicle's own corridor, where the merge point projects onto the end of an ending lane; the same verdicts on the merge maps |
//! | `behind#k` | the ego is entirely behind k: both projected onto k's corridor, the ego's front bumper at or behind k's rear bumper | `behind#k` (`BehindOfLabelFunction`) | none |
//! | `front#k` | the ego is entirely ahead of k (the mirror of `behind#k`, on k's corridor) | `front#k` (`FrontOfLabelFunction`) | none |
//! | `right#k` | k's lane is the right neighbour of the ego's lane (no longitudinal condition) | `left#k` (`LeftOfLabelFunction`: "the ego is left of k") | the name: ours reads from k's side |
//! | `left#k` | k's lane is the left neighbour of the ego's lane | `right#k` (`RightOfLabelFunction`) | the name, as above |
//! | `near#k` | the distance between the two boxes (parry2d, 0 when they overlap) is below `near_distance_m` (the zipper rule: 6 m) | `near#k` (`AgentNearLabelFunction`) | none |
//! | `at_lane_end#k` | `\|L - (s + length/2)\|` is below `lane_end_distance_m` (the zipper rule: 55 m), `L` the length of k's corridor (its lane's end, or the map edge at an exit) | `near_lane_end#k` (`AgentAtLaneEndLabelFunction`: `LengthUntilEnd` minus the front distance) | none |
//! | `sd_front` | the ego keeps a safe distance (below) to the vehicle directly in front (`in_direct_front`'s); true without one, and true when the gap is negative (the boxes overlap longitudinally, e.g. a vehicle cutting in beside the ego) | `sd_front` (`SafeDistanceLabelFunction`, `to_rear` false) | each `d_i` is clamped at 0 (DESIGN.md §4; the paper's BARK did not clamp, which changes no verdict for gaps >= 0 except exactly 0) |
//! | `collide` | the ego's box intersects another vehicle's (parry2d) | `collision_ego` | BARK tests the 4 nearest agents only |
//! | `lane_change` | the ego's corridor differs from the one at the monitor's previous state (its centre crossed into a neighbour lane): the last tick's, or with a planner's monitors per edge the edge's start ([`LabelFrame::compute_since`]) | `lane_change` (the segment from the previous history entry, one per world step or MCTS edge, crosses a boundary of the ego's lane corridor) | measured on centres, not the path |
//! | `sd_rear` | the ego's follower keeps a safe distance to the ego: the formula below with the follower as the rear vehicle (reaction time `sd_reaction_time_s`, deceleration `sd_decel_rear`) and the ego as the front one (`sd_decel_ego`); the follower is the nearest vehicle behind the ego's centre among the occupants of the ego's corridor ([`World::follower_on`]); true without one and when the gap is negative | `sd_rear` (`SafeDistanceLabelFunction`, `to_rear` true: `GetAgentFrontRearForId`'s rear agent on the ego's nearest lane corridor, `a_o` for the rear vehicle, `a_e` for the ego) | the follower is any vehicle overlapping the lane (BARK: inside the lane corridor); `d_i` clamped at 0 as for `sd_front` |
//!
//! Safe distance (`sd_front`), with gap `d` (bumper to bumper), reaction time `δ`,
//! decelerations `a_r` (ego) and `a_f` (front), speeds `v_r`, `v_f`: `t_f = -v_f/a_f`;
//! `d0 = v_r δ - v_r²/(2 a_r)`; `d1 = d0 + v_f²/(2 a_f)`;
//! `d2 = (v_f + a_f δ - v_r)²/(2 (a_f - a_r)) - v_f δ - a_f δ²/2 + v_r δ`;
//! `d3 = d0 - v_f δ - a_f δ²/2`; `v_f* = v_f + a_f δ` if `δ <= t_f` else 0; `t_r = -v_r/a_r`;
//! `t_f* = -v_f*/a_r`. Safe if `d > d0`, or `δ <= t_f` and `d > d3`; otherwise, if
//! `δ <= t_f`, `a_f > a_r`, `v_f* < v_r` and `t_r < t_f*`, safe iff `d > d2`; else safe iff
//! `d > d1`.
//!
//! One place per label: each is a variant of [`Label`] (its key) and one [`LabelDef`] in
//! [`LABELS`]: its name, its parameters with their defaults and ranges ([`Param`]), what it
//! needs of the road and the frame ([`Requires`]) and its function ([`Eval`], whose kind gives
//! the arity). Everything else is derived from that table: the names formulas may use and the
//! placeholder checks (`ltl.rs`), the parameters a rule set may override and their range checks
//! ([`LabelParams`]), the road check (labels that need a merge point) and which expensive
//! quantities a rule set's frames compute ([`LabelNeeds`]). The table above lists every label
//! (a unit test keeps it in step with [`LABELS`]); docs/ARCHITECTURE.md's "Adding a label" is
//! the worked example.
//!
//! [`LabelFrame::compute`] evaluates everything once per world state, for all rule instances,
//! into reused buffers (no allocation in the steady state): the parameter-free agent labels
//! ([`Eval::AgentBit`]) into bits per agent, the quantities of the parameterised ones; those
//! (`sd_front`, `sd_rear`, `near`, `at_lane_end`) are compared against each rule's own
//! parameters when letters are built. The table's functions are plain `fn` pointers in a
//! `const` table: the per-agent loop over it is unrolled and inlined by the compiler.

use rulesim_schemas::{FormatError, LabelOverrides, SourceText};

use crate::collision::{collide, distance_within};
use crate::road::{CorridorIdx, LaneIdx};
use crate::world::{AgentId, World};

/// A label the rules may use: the key of its definition in [`LABELS`] (same order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Label {
    /// `in_direct_front#k`.
    InDirectFront,
    /// `merged#k`.
    Merged,
    /// `behind#k`.
    Behind,
    /// `front#k`.
    Front,
    /// `left#k`.
    Left,
    /// `right#k`.
    Right,
    /// `near#k`.
    Near,
    /// `at_lane_end#k`.
    AtLaneEnd,
    /// `merged_ego`.
    MergedEgo,
    /// `sd_front`.
    SdFront,
    /// `collide`.
    Collide,
    /// `lane_change`.
    LaneChange,
    /// `sd_rear`.
    SdRear,
}

/// The most parameters one label takes.
pub const MAX_PARAMS: usize = 3;

/// One label's parameter values, in the order of its [`LabelDef::params`].
pub type ParamValues = [f64; MAX_PARAMS];

/// The values a parameter may take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamRange {
    /// Finite and `>= 0`.
    NonNegative,
    /// Finite and `< 0`.
    Negative,
}

impl ParamRange {
    /// Whether `x` lies in the range.
    pub fn contains(self, x: f64) -> bool {
        match self {
            ParamRange::NonNegative => x.is_finite() && x >= 0.0,
            ParamRange::Negative => x.is_finite() && x < 0.0,
        }
    }
}

/// A label parameter: what a rule set may set in `[labels]` or a rule's `labels = {...}`.
/// Several labels may declare the same parameter (the same constant): one override sets it for
/// all of them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Param {
    /// The name in rule set files.
    pub name: &'static str,
    /// The reference default.
    pub default: f64,
    /// The values allowed.
    pub range: ParamRange,
    /// What a value must be, for the error message ("`name` must be ..., found x").
    pub expected: &'static str,
}

/// What a label needs of the road and of the frame's expensive quantities: the rule book
/// derives its road check ([`crate::ltl::RuleBook::check_road`]) and [`LabelNeeds`] from it.
#[derive(Debug, Clone, Copy)]
pub struct Requires {
    /// The map must have a merge point: without one the label has no value, and a rule set
    /// using it is refused for the road.
    pub merge_point: bool,
    /// Exact box distances ([`AgentLabels::distance`]) below the bound this function reads
    /// from the label's parameters (beyond it a cheap lower bound is kept).
    pub box_distance: Option<fn(&ParamValues) -> f64>,
    /// The ego's box intersected with every other box (the frame's collision flag).
    pub box_intersection: bool,
    /// The ego's follower in its lane ([`LabelFrame::rear`]).
    pub follower: bool,
}

impl Requires {
    /// Nothing beyond what every frame computes.
    pub const NOTHING: Requires = Requires {
        merge_point: false,
        box_distance: None,
        box_intersection: false,
        follower: false,
    };
}

/// How a label's value is computed: the function of its definition.
#[derive(Debug, Clone, Copy)]
pub enum Eval {
    /// A parameter-free label about another agent: computed once per frame and agent into a
    /// bit, from the pair's geometry.
    AgentBit(fn(&AgentGeometry) -> bool),
    /// A parameterised label about another agent: from the agent's stored quantities and the
    /// rule's parameters, when a letter is built.
    Agent(fn(&AgentLabels, &ParamValues) -> bool),
    /// A label about the ego, from the frame and the rule's parameters; `None`: no value on
    /// this frame (e.g. `merged_ego` on a map without merge point).
    Ego(fn(&LabelFrame, &ParamValues) -> Option<bool>),
}

/// One label: everything the rule book, the rule set files and the frame know about it.
#[derive(Debug, Clone, Copy)]
pub struct LabelDef {
    /// Its key.
    pub label: Label,
    /// The name in formulas (`name#k` for labels about another agent).
    pub name: &'static str,
    /// Its parameters with their defaults, in the order the function reads them.
    pub params: &'static [Param],
    /// What it needs of the road and the frame.
    pub requires: Requires,
    /// The function; its kind gives the arity (about the ego, or about another agent).
    pub eval: Eval,
}

impl LabelDef {
    /// True for labels about another agent (written `name#k`).
    pub const fn per_agent(&self) -> bool {
        !matches!(self.eval, Eval::Ego(_))
    }
}

/// `sd_front`, `sd_rear`: reaction time δ of the rear vehicle.
const SD_REACTION_TIME: Param = Param {
    name: "sd_reaction_time_s",
    default: 1.0,
    range: ParamRange::NonNegative,
    expected: "a finite number of seconds >= 0",
};
/// `sd_front`, `sd_rear`: the ego's braking deceleration (the rear vehicle of `sd_front`,
/// the front one of `sd_rear`).
const SD_DECEL_EGO: Param = Param {
    name: "sd_decel_ego",
    default: -7.84,
    range: ParamRange::Negative,
    expected: "a finite negative deceleration (m/s²)",
};
/// `sd_front`: the front vehicle's braking deceleration.
const SD_DECEL_FRONT: Param = Param {
    name: "sd_decel_front",
    default: -7.84,
    range: ParamRange::Negative,
    expected: "a finite negative deceleration (m/s²)",
};
/// `sd_rear`: the rear vehicle's (the ego's follower's) braking deceleration.
const SD_DECEL_REAR: Param = Param {
    name: "sd_decel_rear",
    default: -7.84,
    range: ParamRange::Negative,
    expected: "a finite negative deceleration (m/s²)",
};

/// Every label, in [`Label`]'s order (checked at compile time). A new label is a variant of
/// [`Label`] and its entry here (docs/ARCHITECTURE.md, "Adding a label"); names, arities,
/// parameters, road checks and [`LabelNeeds`] all derive from this table.
pub const LABELS: [LabelDef; 13] = [
    LabelDef {
        label: Label::InDirectFront,
        name: "in_direct_front",
        params: &[],
        requires: Requires::NOTHING,
        eval: Eval::AgentBit(|g| g.leader),
    },
    LabelDef {
        label: Label::Merged,
        name: "merged",
        params: &[],
        requires: Requires {
            merge_point: true,
            ..Requires::NOTHING
        },
        eval: Eval::AgentBit(|g| g.merged),
    },
    LabelDef {
        label: Label::Behind,
        name: "behind",
        params: &[],
        requires: Requires::NOTHING,
        eval: Eval::AgentBit(|g| g.exited || g.ego_s + g.ego_length / 2.0 <= g.s - g.length / 2.0),
    },
    LabelDef {
        label: Label::Front,
        name: "front",
        params: &[],
        requires: Requires::NOTHING,
        eval: Eval::AgentBit(|g| !g.exited && g.ego_s - g.ego_length / 2.0 >= g.s + g.length / 2.0),
    },
    LabelDef {
        label: Label::Left,
        name: "left",
        params: &[],
        requires: Requires::NOTHING,
        eval: Eval::AgentBit(|g| g.lane.is_some_and(|l| g.ego_left == Some(l))),
    },
    LabelDef {
        label: Label::Right,
        name: "right",
        params: &[],
        requires: Requires::NOTHING,
        eval: Eval::AgentBit(|g| g.lane.is_some_and(|l| g.ego_right == Some(l))),
    },
    LabelDef {
        label: Label::Near,
        name: "near",
        params: &[Param {
            name: "near_distance_m",
            default: 2.0,
            range: ParamRange::NonNegative,
            expected: "a finite distance >= 0",
        }],
        requires: Requires {
            box_distance: Some(|p| p[0]),
            ..Requires::NOTHING
        },
        eval: Eval::Agent(|a, p| a.distance < p[0]),
    },
    LabelDef {
        label: Label::AtLaneEnd,
        name: "at_lane_end",
        params: &[Param {
            name: "lane_end_distance_m",
            default: 10.0,
            range: ParamRange::NonNegative,
            expected: "a finite distance >= 0",
        }],
        requires: Requires::NOTHING,
        eval: Eval::Agent(|a, p| a.to_lane_end.abs() < p[0]),
    },
    LabelDef {
        label: Label::MergedEgo,
        name: "merged_ego",
        params: &[],
        requires: Requires {
            merge_point: true,
            ..Requires::NOTHING
        },
        eval: Eval::Ego(|f, _| f.merged_ego),
    },
    LabelDef {
        label: Label::SdFront,
        name: "sd_front",
        params: &[SD_REACTION_TIME, SD_DECEL_EGO, SD_DECEL_FRONT],
        // no vehicle in front, or one overlapping the ego longitudinally (cutting in beside
        // it), is safe, as in BARK
        eval: Eval::Ego(|f, p| {
            Some(f.front.is_none_or(|v| {
                v.gap < 0.0 || safe_distance(v.gap, f.ego_v, v.v, p[0], p[1], p[2])
            }))
        }),
        requires: Requires::NOTHING,
    },
    LabelDef {
        label: Label::Collide,
        name: "collide",
        params: &[],
        requires: Requires {
            box_intersection: true,
            ..Requires::NOTHING
        },
        eval: Eval::Ego(|f, _| Some(f.collide)),
    },
    LabelDef {
        label: Label::LaneChange,
        name: "lane_change",
        params: &[],
        requires: Requires::NOTHING,
        eval: Eval::Ego(|f, _| Some(f.lane_change)),
    },
    LabelDef {
        label: Label::SdRear,
        name: "sd_rear",
        params: &[SD_REACTION_TIME, SD_DECEL_EGO, SD_DECEL_REAR],
        requires: Requires {
            follower: true,
            ..Requires::NOTHING
        },
        // the follower is the rear vehicle (reaction time δ, deceleration `sd_decel_rear`),
        // the ego the front one; none, or an overlap, is safe, as for `sd_front`
        eval: Eval::Ego(|f, p| {
            Some(f.rear.is_none_or(|v| {
                v.gap < 0.0 || safe_distance(v.gap, v.v, f.ego_v, p[0], p[2], p[1])
            }))
        }),
    },
];

const _: () = {
    let mut i = 0;
    while i < LABELS.len() {
        assert!(
            LABELS[i].label as usize == i,
            "LABELS must list the labels in Label's order"
        );
        assert!(
            LABELS[i].params.len() <= MAX_PARAMS,
            "a label takes at most MAX_PARAMS parameters"
        );
        i += 1;
    }
};

impl Label {
    /// Every label, in table order.
    pub fn all() -> impl Iterator<Item = Label> {
        LABELS.iter().map(|d| d.label)
    }

    /// Its definition.
    #[inline]
    pub fn def(self) -> &'static LabelDef {
        &LABELS[self as usize]
    }

    /// The name used in formulas.
    pub fn name(self) -> &'static str {
        self.def().name
    }

    /// True for labels about another agent (written `name#k`).
    pub fn per_agent(self) -> bool {
        self.def().per_agent()
    }

    /// The label of a name.
    pub fn from_name(name: &str) -> Option<Label> {
        LABELS.iter().find(|d| d.name == name).map(|d| d.label)
    }

    /// Every label as written in formulas, for error messages.
    pub fn known_list() -> String {
        LABELS
            .iter()
            .map(|d| {
                if d.per_agent() {
                    format!("{}#k", d.name)
                } else {
                    d.name.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    fn bit(self) -> u32 {
        1 << (self as u32)
    }
}

/// Every label's parameter values (one rule's): the defaults of [`LABELS`], with a rule set's
/// overrides applied ([`LabelParams::overridden`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabelParams {
    values: [ParamValues; LABELS.len()],
}

impl Default for LabelParams {
    fn default() -> Self {
        let mut values = [[0.0; MAX_PARAMS]; LABELS.len()];
        for (v, d) in values.iter_mut().zip(&LABELS) {
            for (x, p) in v.iter_mut().zip(d.params) {
                *x = p.default;
            }
        }
        Self { values }
    }
}

/// Why a label parameter override was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// No label takes a parameter of that name.
    #[error("unknown label parameter '{name}'; known parameters: {known}")]
    Unknown {
        /// The name written.
        name: String,
        /// Every parameter name, for the message.
        known: String,
    },
    /// The value is outside the parameter's range.
    #[error("{name} must be {expected}, found {value}")]
    OutOfRange {
        /// The parameter.
        name: &'static str,
        /// What it must be.
        expected: &'static str,
        /// The value written.
        value: f64,
    },
}

impl LabelParams {
    /// One label's values, in the order of its [`LabelDef::params`].
    #[inline]
    pub fn of(&self, label: Label) -> &ParamValues {
        &self.values[label as usize]
    }

    /// The value of a parameter by name (the same for every label declaring it).
    pub fn get(&self, name: &str) -> Option<f64> {
        LABELS.iter().find_map(|d| {
            let i = d.params.iter().position(|p| p.name == name)?;
            Some(self.values[d.label as usize][i])
        })
    }

    /// Sets a parameter for every label declaring it, after checking its range.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), ParamError> {
        let mut found = false;
        for d in &LABELS {
            if let Some(i) = d.params.iter().position(|p| p.name == name) {
                let p = &d.params[i];
                if !p.range.contains(value) {
                    return Err(ParamError::OutOfRange {
                        name: p.name,
                        expected: p.expected,
                        value,
                    });
                }
                self.values[d.label as usize][i] = value;
                found = true;
            }
        }
        if found {
            Ok(())
        } else {
            Err(ParamError::Unknown {
                name: name.to_string(),
                known: Self::known_list(),
            })
        }
    }

    /// These values with a parameter set ([`LabelParams::set`]).
    pub fn with(mut self, name: &str, value: f64) -> Result<Self, ParamError> {
        self.set(name, value)?;
        Ok(self)
    }

    /// These values with a rule set file's overrides applied; an unknown name or a value out
    /// of range is refused at the value's position in `src`.
    pub fn overridden(
        mut self,
        src: &SourceText,
        overrides: &LabelOverrides,
    ) -> Result<Self, FormatError> {
        for (name, value, span) in overrides.iter() {
            self.set(name, value)
                .map_err(|e| FormatError::at_span(src, Some(span), e.to_string()))?;
        }
        Ok(self)
    }

    /// Every parameter name, in table order, each once.
    pub fn known_list() -> String {
        let mut names: Vec<&str> = Vec::new();
        for p in LABELS.iter().flat_map(|d| d.params) {
            if !names.contains(&p.name) {
                names.push(p.name);
            }
        }
        names.join(", ")
    }
}

/// Which expensive quantities a rule set needs (the others are always computed): derived from
/// the [`Requires`] of the labels its rules read ([`crate::ltl::RuleBook::needs_of`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabelNeeds {
    /// Box distances for `near#k`.
    pub distance: bool,
    /// Box intersection for `collide`.
    pub collide: bool,
    /// Box distances at or above this need not be exact (the largest `near` threshold of the
    /// rules): beyond it a cheap lower bound (centre distance minus both half diagonals) is
    /// kept, which gives every `near` label the same value. Infinity: every distance exact.
    pub near_limit: f64,
    /// The ego's follower for `sd_rear`.
    pub follower: bool,
}

impl Default for LabelNeeds {
    fn default() -> Self {
        Self {
            distance: false,
            collide: false,
            near_limit: f64::INFINITY,
            follower: false,
        }
    }
}

impl LabelNeeds {
    /// These needs with those of `label` read with parameters `p` added.
    pub fn add(&mut self, label: Label, p: &LabelParams) {
        let r = label.def().requires;
        self.collide |= r.box_intersection;
        self.follower |= r.follower;
        if let Some(bound) = r.box_distance {
            self.distance = true;
            let limit = bound(p.of(label));
            self.near_limit = if self.near_limit.is_finite() {
                self.near_limit.max(limit)
            } else {
                limit
            };
        }
    }
}

/// The geometry of the ego and one other agent k on a frame, what the parameter-free agent
/// labels ([`Eval::AgentBit`]) are computed from. For an agent that left through an exit
/// ([`AgentLabels::exited`]) only `exited`, `leader` and `merged` are meaningful.
#[derive(Debug, Clone, Copy)]
pub struct AgentGeometry {
    /// k left the map through an exit.
    pub exited: bool,
    /// k is the vehicle directly in front of the ego ([`World::front_in_lane`]); an exited k
    /// when it left through the ego's corridor and no vehicle on the map is directly in front.
    pub leader: bool,
    /// k's centre has passed the merge point along the continuing corridor (an exited k: the
    /// map has a merge point).
    pub merged: bool,
    /// The ego's centre arc length on k's corridor.
    pub ego_s: f64,
    /// k's centre arc length on its corridor.
    pub s: f64,
    /// The ego's length (m).
    pub ego_length: f64,
    /// k's length (m).
    pub length: f64,
    /// k's lane (`None` for an exited k).
    pub lane: Option<LaneIdx>,
    /// The left neighbour of the ego's lane.
    pub ego_left: Option<LaneIdx>,
    /// The right neighbour of the ego's lane.
    pub ego_right: Option<LaneIdx>,
}

/// The labels of one other agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentLabels {
    /// The agent's id.
    pub id: AgentId,
    bits: u32,
    /// Distance between the boxes (m); infinite when not computed.
    pub distance: f64,
    /// Distance from the front bumper to the end of its corridor (m); infinite for an agent
    /// that left.
    pub to_lane_end: f64,
    /// The agent left the map through an exit ([`World::gone`]): only rules that keep exited
    /// agents have instances for it. It reads as beyond the exit: `merged` (when the map has a
    /// merge point), `behind` (the ego is behind it), `in_direct_front` when it left through
    /// the ego's corridor and no vehicle on the map is directly in front; every other label
    /// false.
    pub exited: bool,
}

impl AgentLabels {
    /// The value of an agent label with a rule's parameters (`false` for ego labels).
    #[inline]
    pub fn get(&self, label: Label, p: &LabelParams) -> bool {
        match label.def().eval {
            Eval::AgentBit(_) => self.bits & label.bit() != 0,
            Eval::Agent(f) => f(self, p.of(label)),
            Eval::Ego(_) => false,
        }
    }
}

/// A neighbour of the ego in its lane as the safe-distance checks see it (the vehicle
/// directly in front, or the follower).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrontVehicle {
    /// Its id.
    pub id: AgentId,
    /// Bumper-to-bumper gap (m).
    pub gap: f64,
    /// Its speed (m/s).
    pub v: f64,
}

/// All labels of one world state.
#[derive(Debug, Clone, Default)]
pub struct LabelFrame {
    tick: u64,
    /// `None` when the map has no merge point.
    merged_ego: Option<bool>,
    collide: bool,
    lane_change: bool,
    ego_v: f64,
    front: Option<FrontVehicle>,
    rear: Option<FrontVehicle>,
    agents: Vec<AgentLabels>,
}

/// The parameter-free agent labels of a pair, as bits.
#[inline]
fn agent_bits(g: &AgentGeometry) -> u32 {
    let mut bits = 0u32;
    for d in &LABELS {
        if let Eval::AgentBit(f) = d.eval {
            bits |= u32::from(f(g)) << (d.label as u32);
        }
    }
    bits
}

/// The safe-distance check of DESIGN.md §4 (`a_r`, `a_f` negative).
pub fn safe_distance(d: f64, v_r: f64, v_f: f64, delta: f64, a_r: f64, a_f: f64) -> bool {
    let t_f = -v_f / a_f;
    let d0 = (v_r * delta - v_r * v_r / (2.0 * a_r)).max(0.0);
    if d > d0 {
        return true;
    }
    let react_before_stop = delta <= t_f;
    let d3 = (d0 - v_f * delta - a_f * delta * delta / 2.0).max(0.0);
    if react_before_stop && d > d3 {
        return true;
    }
    let v_f_star = if react_before_stop {
        v_f + a_f * delta
    } else {
        0.0
    };
    let t_r = -v_r / a_r;
    let t_f_star = -v_f_star / a_r;
    if react_before_stop && a_f > a_r && v_f_star < v_r && t_r < t_f_star {
        let d2 = (v_f + a_f * delta - v_r).powi(2) / (2.0 * (a_f - a_r))
            - v_f * delta
            - a_f * delta * delta / 2.0
            + v_r * delta;
        d > d2.max(0.0)
    } else {
        let d1 = (d0 + v_f * v_f / (2.0 * a_f)).max(0.0);
        d > d1
    }
}

impl LabelFrame {
    /// An empty frame (fill it with [`LabelFrame::compute`]).
    pub fn new() -> Self {
        Self::default()
    }

    /// Computes every label of `w`'s current state, reusing this frame's buffers; the previous
    /// state (of `lane_change`) is the world's last tick.
    pub fn compute(&mut self, w: &World, needs: LabelNeeds) {
        self.compute_since(w, needs, w.prev_ego_corridor());
    }

    /// [`LabelFrame::compute`] for a monitor that steps less often than the world: `since` is
    /// the ego's corridor at the monitor's previous state (a planner's edge start), so that
    /// `lane_change` holds when the ego changed lanes since then, as BARK's label compares the
    /// ego's position with its previous history entry (`lane_change_label_function.cpp`).
    pub fn compute_since(&mut self, w: &World, needs: LabelNeeds, since: CorridorIdx) {
        self.compute_as(w, needs, w.ego_index(), since);
    }

    /// [`LabelFrame::compute_since`] from the perspective of the vehicle at index `ei` of
    /// `w`: its labels as the ego's, the others' (the ego included) relative to it. A
    /// multi-agent planner's monitors of another planning agent read these.
    pub fn compute_as(&mut self, w: &World, needs: LabelNeeds, ei: usize, since: CorridorIdx) {
        let road = w.road();
        let ego = &w.vehicles()[ei];
        let ec = road.corridor_of(w.lane_of(ei));
        let ego_lane = &road.lanes[usize::from(w.lane_of(ei))];
        let merge = road.merge_corridor();
        let merged = |i: usize| merge.map(|(c, ms)| w.frame(i, c).s > ms);
        self.tick = w.tick();
        self.merged_ego = merged(ei);
        self.lane_change = ec != since;
        self.ego_v = ego.state.v;
        let neighbour = |(j, gap): (usize, f64)| FrontVehicle {
            id: w.vehicles()[j].id,
            gap,
            v: w.vehicles()[j].state.v,
        };
        // BARK's `GetAgentInFront`: centre inside the ego's lane, ahead of the ego's centre
        let leader = w.front_in_lane(ei, ec);
        self.front = leader.map(neighbour);
        self.rear = if needs.follower {
            w.follower_on(ei, ec).map(neighbour)
        } else {
            None
        };
        self.collide = false;
        self.agents.clear();
        for (j, o) in w.vehicles().iter().enumerate() {
            if j == ei {
                continue;
            }
            // behind/front: both vehicles projected onto k's own corridor, as BARK does
            let ol = w.lane_of(j);
            let oc = road.corridor_of(ol);
            let (es, os) = (w.frame(ei, oc).s, w.frame(j, oc).s);
            let bits = agent_bits(&AgentGeometry {
                exited: false,
                leader: leader.is_some_and(|(l, _)| l == j),
                merged: merged(j).unwrap_or(false),
                ego_s: es,
                s: os,
                ego_length: ego.length,
                length: o.length,
                lane: Some(ol),
                ego_left: ego_lane.left,
                ego_right: ego_lane.right,
            });
            // BARK's `LengthUntilEnd` of k's corridor from its front bumper (an exit counts)
            let to_lane_end = road.corridors[usize::from(oc)].length() - (os + o.length / 2.0);
            let dist = if needs.distance {
                distance_within(ego, o, needs.near_limit)
            } else {
                f64::INFINITY
            };
            if needs.collide && !self.collide && collide(ego, o) {
                self.collide = true;
            }
            self.agents.push(AgentLabels {
                id: o.id,
                bits,
                distance: dist,
                to_lane_end,
                exited: false,
            });
        }
        for g in w.gone() {
            let bits = agent_bits(&AgentGeometry {
                exited: true,
                leader: leader.is_none() && g.corridor == ec,
                merged: merge.is_some(),
                ego_s: f64::NAN,
                s: f64::NAN,
                ego_length: ego.length,
                length: f64::NAN,
                lane: None,
                ego_left: ego_lane.left,
                ego_right: ego_lane.right,
            });
            let at = self.agents.partition_point(|a| a.id < g.id);
            self.agents.insert(
                at,
                AgentLabels {
                    id: g.id,
                    bits,
                    distance: f64::INFINITY,
                    to_lane_end: f64::INFINITY,
                    exited: true,
                },
            );
        }
    }

    /// The tick of the state.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// The other agents' labels, ascending id, those that left through an exit included
    /// ([`AgentLabels::exited`]).
    pub fn agents(&self) -> &[AgentLabels] {
        &self.agents
    }

    /// The labels of one other agent.
    pub fn agent(&self, id: AgentId) -> Option<&AgentLabels> {
        self.agents
            .binary_search_by_key(&id, |a| a.id)
            .ok()
            .map(|i| &self.agents[i])
    }

    /// The ego's leader, if any.
    pub fn front(&self) -> Option<FrontVehicle> {
        self.front
    }

    /// The ego's follower in its lane ([`World::follower_on`] on the ego's corridor), if any
    /// and if the frame was computed with [`LabelNeeds::follower`].
    pub fn rear(&self) -> Option<FrontVehicle> {
        self.rear
    }

    /// Whether the map has a merge point (`merged` labels exist).
    pub fn has_merge(&self) -> bool {
        self.merged_ego.is_some()
    }

    /// The value of an ego label with a rule's parameters; `None` when it has no value
    /// (`merged_ego` on a map without merge point) or `label` is an agent label.
    #[inline]
    pub fn ego(&self, label: Label, p: &LabelParams) -> Option<bool> {
        match label.def().eval {
            Eval::Ego(f) => f(self, p.of(label)),
            _ => None,
        }
    }

    /// The value of any label (`agent` for `#k` labels) with a rule's parameters; `None` when
    /// missing (an unknown agent, an ego label asked per agent, or a label that needs a merge
    /// point on a map without one).
    pub fn value(&self, label: Label, agent: Option<AgentId>, p: &LabelParams) -> Option<bool> {
        if label.def().requires.merge_point && !self.has_merge() {
            return None;
        }
        match (label.per_agent(), agent) {
            (false, None) => self.ego(label, p),
            (true, Some(id)) => self.agent(id).map(|a| a.get(label, p)),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn safe_distance_acceptance_cases() {
        // both at 8 m/s, both -8 m/s², δ = 1 s
        let sd = |g: f64, delta: f64| safe_distance(g, 8.0, 8.0, delta, -8.0, -8.0);
        assert!(sd(11.0, 1.0));
        assert!(!sd(5.0, 1.0));
        assert!(!sd(2.0, 1.0));
        assert!(sd(4.5, 0.5));
        assert!(sd(6.0, 0.5));
    }

    #[test]
    fn safe_distance_is_monotone_in_the_gap() {
        for &(vr, vf) in &[
            (8.0, 8.0),
            (14.0, 5.0),
            (5.0, 14.0),
            (10.0, 0.0),
            (0.0, 10.0),
        ] {
            let mut was = false;
            for g in 0..400 {
                let now = safe_distance(g as f64 * 0.25, vr, vf, 1.0, -7.84, -7.84);
                assert!(
                    !was || now,
                    "not monotone at vr {vr} vf {vf} gap {}",
                    g as f64 * 0.25
                );
                was = now;
            }
            assert!(was, "never safe at vr {vr} vf {vf}");
        }
    }

    #[test]
    fn faster_rear_vehicle_needs_more_room() {
        assert!(!safe_distance(10.0, 14.0, 8.0, 1.0, -6.0, -4.0));
        assert!(safe_distance(30.0, 14.0, 8.0, 1.0, -6.0, -4.0));
        assert!(!safe_distance(20.0, 14.0, 8.0, 1.0, -7.84, -7.84));
    }

    /// As DESIGN.md states it, the `d2` branch needs `v_f* < v_r` and `t_r < t_f*`, but with
    /// `t_r = -v_r/a_r` and `t_f* = -v_f*/a_r` (`a_r < 0`) the second is `v_r < v_f*`: the
    /// branch can never be taken. This pins that finding down on a grid.
    #[test]
    fn d2_branch_is_unreachable_as_specified() {
        for vr in 0..30 {
            for vf in 0..30 {
                for &(a_r, a_f) in &[(-7.84, -7.84), (-8.0, -4.0), (-4.0, -8.0), (-9.0, -1.0)] {
                    let (vr, vf, delta) = (vr as f64, vf as f64, 1.0);
                    let t_f = -vf / a_f;
                    let vfs = if delta <= t_f { vf + a_f * delta } else { 0.0 };
                    let taken = delta <= t_f && a_f > a_r && vfs < vr && (-vr / a_r) < (-vfs / a_r);
                    assert!(!taken);
                }
            }
        }
    }

    /// The module's table (its docs) lists exactly the labels of [`LABELS`], in order.
    #[test]
    fn the_doc_table_lists_every_label() {
        let mut doc: Vec<String> = include_str!("labels.rs")
            .lines()
            .take_while(|l| l.starts_with("//!"))
            .filter_map(|l| l.strip_prefix("//! | `"))
            .map(|l| l.split('`').next().unwrap_or("").to_string())
            .collect();
        let mut want = Vec::new();
        for d in &LABELS {
            let name = if d.per_agent() {
                format!("{}#k", d.name)
            } else {
                d.name.to_string()
            };
            // `merged_ego` and `merged#k` share a row
            if d.label != Label::Merged {
                want.push(name);
            }
        }
        doc.sort();
        want.sort();
        assert_eq!(doc, want);
    }

    #[test]
    fn a_shared_parameter_is_the_same_everywhere() {
        for a in LABELS.iter().flat_map(|d| d.params) {
            for b in LABELS.iter().flat_map(|d| d.params) {
                assert!(
                    a.name != b.name || a == b,
                    "{} declared twice differently",
                    a.name
                );
            }
        }
    }

    /// The defaults are the reference's (DESIGN.md §4), as before the table existed.
    #[test]
    fn default_parameters_are_the_references() {
        let p = LabelParams::default();
        assert_eq!(p.of(Label::SdFront)[..3], [1.0, -7.84, -7.84]);
        assert_eq!(p.of(Label::SdRear)[..3], [1.0, -7.84, -7.84]);
        assert_eq!(p.of(Label::Near)[0], 2.0);
        assert_eq!(p.of(Label::AtLaneEnd)[0], 10.0);
        assert_eq!(
            LabelParams::known_list(),
            "near_distance_m, lane_end_distance_m, sd_reaction_time_s, sd_decel_ego, sd_decel_front, sd_decel_rear"
        );
    }

    #[test]
    fn overrides_set_every_label_declaring_the_parameter_and_check_ranges() {
        let p = LabelParams::default().with("sd_decel_ego", -4.0).unwrap();
        assert_eq!(p.of(Label::SdFront)[1], -4.0);
        assert_eq!(p.of(Label::SdRear)[1], -4.0);
        assert_eq!(p.get("sd_decel_ego"), Some(-4.0));
        let e = LabelParams::default()
            .with("sd_decel_ego", 1.0)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "sd_decel_ego must be a finite negative deceleration (m/s²), found 1"
        );
        let e = LabelParams::default().with("near_m", 1.0).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("unknown label parameter 'near_m'; known parameters: near_distance_m"),
            "{e}"
        );
    }

    #[test]
    fn names_round_trip_and_kinds() {
        for l in Label::all() {
            assert_eq!(Label::from_name(l.name()), Some(l));
        }
        assert!(Label::InDirectFront.per_agent() && Label::AtLaneEnd.per_agent());
        assert!(!Label::MergedEgo.per_agent() && !Label::LaneChange.per_agent());
        assert!(!Label::SdRear.per_agent());
        assert_eq!(Label::from_name("merged_x"), None);
        assert!(Label::known_list().starts_with("in_direct_front#k, merged#k"));
    }
}

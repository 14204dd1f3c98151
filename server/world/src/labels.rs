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
//! [`LabelFrame::compute`] evaluates everything once per world state, for all rule instances,
//! into reused buffers (no allocation in the steady state); parameterised labels (`sd_front`,
//! `near`, `at_lane_end`) are compared against each rule's own parameters when letters are
//! built.

use rulesim_schemas::LabelParams;

use crate::collision::{collide, distance_within};
use crate::road::CorridorIdx;
use crate::world::{AgentId, World};

/// A label name the rules may use.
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
}

impl Label {
    /// Every label, agent-relative ones first.
    pub const ALL: [Label; 12] = [
        Label::InDirectFront,
        Label::Merged,
        Label::Behind,
        Label::Front,
        Label::Left,
        Label::Right,
        Label::Near,
        Label::AtLaneEnd,
        Label::MergedEgo,
        Label::SdFront,
        Label::Collide,
        Label::LaneChange,
    ];

    /// The name used in formulas.
    pub fn name(self) -> &'static str {
        match self {
            Label::InDirectFront => "in_direct_front",
            Label::Merged => "merged",
            Label::Behind => "behind",
            Label::Front => "front",
            Label::Left => "left",
            Label::Right => "right",
            Label::Near => "near",
            Label::AtLaneEnd => "at_lane_end",
            Label::MergedEgo => "merged_ego",
            Label::SdFront => "sd_front",
            Label::Collide => "collide",
            Label::LaneChange => "lane_change",
        }
    }

    /// True for labels about another agent (written `name#k`).
    pub fn per_agent(self) -> bool {
        (self as u8) < (Label::MergedEgo as u8)
    }

    /// The label of a name.
    pub fn from_name(name: &str) -> Option<Label> {
        Label::ALL.iter().copied().find(|l| l.name() == name)
    }

    /// Every label as written in formulas, for error messages.
    pub fn known_list() -> String {
        Label::ALL
            .iter()
            .map(|l| {
                if l.per_agent() {
                    format!("{}#k", l.name())
                } else {
                    l.name().to_string()
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    fn bit(self) -> u16 {
        1 << (self as u8)
    }
}

/// Which expensive quantities a rule set needs (the others are always computed).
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
}

impl Default for LabelNeeds {
    fn default() -> Self {
        Self {
            distance: false,
            collide: false,
            near_limit: f64::INFINITY,
        }
    }
}

/// The labels of one other agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentLabels {
    /// The agent's id.
    pub id: AgentId,
    bits: u16,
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
    pub fn get(&self, label: Label, p: &LabelParams) -> bool {
        match label {
            Label::Near => self.distance < p.near_distance_m,
            Label::AtLaneEnd => self.to_lane_end.abs() < p.lane_end_distance_m,
            l => self.bits & l.bit() != 0,
        }
    }
}

/// The ego's leader as the safe-distance check sees it.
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
    agents: Vec<AgentLabels>,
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
        let road = w.road();
        let ei = w.ego_index();
        let ego = &w.vehicles()[ei];
        let ec = w.ego_corridor();
        let ego_lane = &road.lanes[usize::from(w.lane_of(ei))];
        let merge = road.merge_corridor();
        let merged = |i: usize| merge.map(|(c, ms)| w.frame(i, c).s > ms);
        self.tick = w.tick();
        self.merged_ego = merged(ei);
        self.lane_change = ec != since;
        self.ego_v = ego.state.v;
        // BARK's `GetAgentInFront`: centre inside the ego's lane, ahead of the ego's centre
        let leader = w.front_in_lane(ei, ec);
        self.front = leader.map(|(j, gap)| FrontVehicle {
            id: w.vehicles()[j].id,
            gap,
            v: w.vehicles()[j].state.v,
        });
        self.collide = false;
        self.agents.clear();
        for (j, o) in w.vehicles().iter().enumerate() {
            if j == ei {
                continue;
            }
            let mut bits = 0u16;
            let mut set = |l: Label, on: bool| {
                if on {
                    bits |= l.bit();
                }
            };
            set(Label::InDirectFront, leader.is_some_and(|(l, _)| l == j));
            set(Label::Merged, merged(j).unwrap_or(false));
            // behind/front: both vehicles projected onto k's own corridor, as BARK does
            let ol = w.lane_of(j);
            let oc = road.corridor_of(ol);
            let (es, os) = (w.frame(ei, oc).s, w.frame(j, oc).s);
            set(Label::Behind, es + ego.length / 2.0 <= os - o.length / 2.0);
            set(Label::Front, es - ego.length / 2.0 >= os + o.length / 2.0);
            set(Label::Left, ego_lane.left == Some(ol));
            set(Label::Right, ego_lane.right == Some(ol));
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
            let mut bits = Label::Behind.bit();
            if merge.is_some() {
                bits |= Label::Merged.bit();
            }
            if leader.is_none() && g.corridor == ec {
                bits |= Label::InDirectFront.bit();
            }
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

    /// Whether the map has a merge point (`merged` labels exist).
    pub fn has_merge(&self) -> bool {
        self.merged_ego.is_some()
    }

    /// The value of an ego label with a rule's parameters; `None` when it has no value
    /// (`merged_ego` on a map without merge point) or `label` is an agent label.
    pub fn ego(&self, label: Label, p: &LabelParams) -> Option<bool> {
        match label {
            Label::MergedEgo => self.merged_ego,
            // no vehicle in front, or one overlapping the ego longitudinally (cutting in
            // beside it), is safe, as in BARK
            Label::SdFront => Some(self.front.is_none_or(|f| {
                f.gap < 0.0
                    || safe_distance(
                        f.gap,
                        self.ego_v,
                        f.v,
                        p.sd_reaction_time_s,
                        p.sd_decel_ego,
                        p.sd_decel_front,
                    )
            })),
            Label::Collide => Some(self.collide),
            Label::LaneChange => Some(self.lane_change),
            _ => None,
        }
    }

    /// The value of any label (`agent` for `#k` labels) with a rule's parameters; `None` when
    /// missing (an unknown agent, an ego label asked per agent, or `merged` without a merge
    /// point).
    pub fn value(&self, label: Label, agent: Option<AgentId>, p: &LabelParams) -> Option<bool> {
        match (label.per_agent(), agent) {
            (false, None) => self.ego(label, p),
            (true, Some(id)) => {
                if label == Label::Merged && !self.has_merge() {
                    return None;
                }
                self.agent(id).map(|a| a.get(label, p))
            }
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

    #[test]
    fn names_round_trip_and_kinds() {
        for l in Label::ALL {
            assert_eq!(Label::from_name(l.name()), Some(l));
        }
        assert!(Label::InDirectFront.per_agent() && Label::AtLaneEnd.per_agent());
        assert!(!Label::MergedEgo.per_agent() && !Label::LaneChange.per_agent());
        assert_eq!(Label::from_name("merged_x"), None);
        assert!(Label::known_list().starts_with("in_direct_front#k, merged#k"));
    }
}

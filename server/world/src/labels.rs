//! Traffic labels: the atomic propositions of the rules, computed from a world state
//! (DESIGN.md §4). All are relative to the ego; the `#k` ones to another agent.
//!
//! Definitions (the ego's *lane* is the lane its box centre lies in, or the nearest lane;
//! its *corridor* is the corridor of that lane, [`World::ego_corridor`]; arc lengths `s` are
//! of box centres on the ego's corridor unless said otherwise; bumpers are `s ± length/2`):
//!
//! | label | true when |
//! |---|---|
//! | `in_direct_front#k` | k is the ego's leader on the ego's corridor: of the vehicles occupying it (laterally overlapping the lane by more than [`crate::world::OCCUPY_OVERLAP`]), the one with the smallest centre `s` ahead of the ego's (the leader IDM uses) |
//! | `merged_ego`, `merged#k` | the vehicle's centre has passed the merge point along the continuing corridor ([`crate::road::Road::merge_corridor`]): its centre's arc length on that corridor exceeds the merge point's. A vehicle still in the ending lane is never merged (the ending lane stops before the merge point) |
//! | `behind#k` | the ego's front bumper is behind k's rear bumper |
//! | `front#k` | the ego's rear bumper is ahead of k's front bumper |
//! | `left#k`, `right#k` | k's lane is the left/right neighbour lane of the ego's lane |
//! | `near#k` | the distance between the two boxes (parry2d) is below `near_distance_m` |
//! | `at_lane_end#k` | k's front bumper is less than `lane_end_distance_m` before the usable end of its own lane's corridor ([`crate::road::Corridor::lane_end`]); never at an exit |
//! | `sd_front` | the ego keeps a safe distance (below) to its leader on its corridor; true without a leader |
//! | `collide` | the ego's box intersects another vehicle's (parry2d) |
//! | `lane_change` | the ego's corridor differs from the one before the last step (its centre crossed into a neighbour lane) |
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

use crate::collision::{collide, distance};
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
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LabelNeeds {
    /// Box distances for `near#k`.
    pub distance: bool,
    /// Box intersection for `collide`.
    pub collide: bool,
}

/// The labels of one other agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentLabels {
    /// The agent's id.
    pub id: AgentId,
    bits: u16,
    /// Distance between the boxes (m); infinite when not computed.
    pub distance: f64,
    /// Distance from the front bumper to the usable end of its lane's corridor (m); infinite
    /// at an exit.
    pub to_lane_end: f64,
}

impl AgentLabels {
    /// The value of an agent label with a rule's parameters (`false` for ego labels).
    pub fn get(&self, label: Label, p: &LabelParams) -> bool {
        match label {
            Label::Near => self.distance < p.near_distance_m,
            Label::AtLaneEnd => self.to_lane_end < p.lane_end_distance_m,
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
    let d0 = v_r * delta - v_r * v_r / (2.0 * a_r);
    if d > d0 {
        return true;
    }
    let react_before_stop = delta <= t_f;
    let d3 = d0 - v_f * delta - a_f * delta * delta / 2.0;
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
        d > d2
    } else {
        let d1 = d0 + v_f * v_f / (2.0 * a_f);
        d > d1
    }
}

impl LabelFrame {
    /// An empty frame (fill it with [`LabelFrame::compute`]).
    pub fn new() -> Self {
        Self::default()
    }

    /// Computes every label of `w`'s current state, reusing this frame's buffers.
    pub fn compute(&mut self, w: &World, needs: LabelNeeds) {
        let road = w.road();
        let ei = w.ego_index();
        let ego = &w.vehicles()[ei];
        let ec = w.ego_corridor();
        let ego_lane = &road.lanes[usize::from(w.lane_of(ei))];
        let merge = road.merge_corridor();
        let merged = |i: usize| merge.map(|(c, ms)| w.frame(i, c).s > ms);
        self.tick = w.tick();
        self.merged_ego = merged(ei);
        self.lane_change = ec != w.prev_ego_corridor();
        self.ego_v = ego.state.v;
        let leader = w.leader_on(ei, ec);
        self.front = leader.map(|(j, gap)| FrontVehicle {
            id: w.vehicles()[j].id,
            gap,
            v: w.vehicles()[j].state.v,
        });
        let es = w.frame(ei, ec).s;
        let (e_rear, e_front) = (es - ego.length / 2.0, es + ego.length / 2.0);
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
            let os = w.frame(j, ec).s;
            set(Label::Behind, e_front < os - o.length / 2.0);
            set(Label::Front, e_rear > os + o.length / 2.0);
            let ol = w.lane_of(j);
            set(Label::Left, ego_lane.left == Some(ol));
            set(Label::Right, ego_lane.right == Some(ol));
            let oc = road.corridor_of(ol);
            let to_lane_end = road.corridors[usize::from(oc)]
                .lane_end()
                .map_or(f64::INFINITY, |e| e - (w.frame(j, oc).s + o.length / 2.0));
            let dist = if needs.distance {
                distance(ego, o)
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
            });
        }
    }

    /// The tick of the state.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// The other agents' labels, ascending id.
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
            Label::SdFront => Some(self.front.is_none_or(|f| {
                safe_distance(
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

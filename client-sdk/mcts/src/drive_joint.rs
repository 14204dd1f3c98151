//! The driving model of the multi-agent search ([`crate::joint`]): the ego and the `k` other
//! agents nearest it choose macro actions at every node, the joint action is stepped in the
//! predicted world ([`World::step_joint`]), the remaining agents drive by their behavior model
//! as in the single-agent model. As the reference's `MvmctsState` (planner-rules-mcts 8c3ec3e,
//! `src/mvmcts_state.cpp`):
//!
//! - every planning agent has its own reward vector (the variant's `others` elements, default
//!   the ego's) from its own perspective: its collision with anyone, its comfort and speed
//!   terms, and its own rule monitors, the variant's rules instantiated with that agent in the
//!   ego's place (labels from [`rulesim_world::observation::LabelFrame::compute_as`]);
//! - only the ego has a goal, and only the ego's collision, leaving the road or reaching its
//!   goal ends a path (the reference's `IsTerminal`);
//! - an other planning agent that collides is frozen for the rest of the path: its behavior
//!   model drives it and it gets no reward (the reference makes it invalid, with one action and
//!   no reward); one that leaves the map gets no reward either;
//! - the monitors step as in the single-agent model (`monitor = "edge"` or `"tick"`).

// Per-agent arrays (tallies, corridors, rewards, monitors) are indexed by the planning agent:
// index loops say that more plainly than zipped iterators.
#![allow(clippy::needless_range_loop)]

use rulesim_rules::MonitorState;
use rulesim_schemas::{EgoAction, MacroAction};
use rulesim_world::mechanics::{WHEELBASE, collide};
use rulesim_world::{AgentId, World};

use crate::drive::DriveModel;
use crate::joint::{JointModel, MAX_AGENTS};
use crate::search::{Model, Rewards};

const ACTIONS: [MacroAction; 7] = MacroAction::ALL;

/// A product state of the joint search: the predicted world, every planning agent's monitor
/// states, and which other planning agents are frozen (collided) on this path.
#[derive(Debug, Clone)]
pub struct JointState {
    /// The predicted world.
    pub world: World,
    /// Per planning agent (0: the ego), one monitor state per instance of its model.
    pub monitors: Vec<Vec<MonitorState>>,
    /// Per planning agent, frozen after a collision (the ego never is: it ends the path).
    pub frozen: [bool; MAX_AGENTS],
}

/// The joint model: one [`DriveModel`] per planning agent (0: the ego's, with its goal), each
/// with that agent's instances, and the agents' ids.
#[derive(Clone)]
pub struct JointDrive {
    /// Per planning agent, its model (elements, instances, scratch).
    pub models: Vec<DriveModel>,
    /// Per planning agent, its id (0: the ego).
    pub ids: Vec<AgentId>,
}

/// What one planning agent did in an edge's world steps.
#[derive(Debug, Clone, Copy, Default)]
struct Tally {
    v_before: f64,
    accel_sq: f64,
    lat: f64,
    crashed: bool,
    present: bool,
}

impl JointModel for JointDrive {
    type State = JointState;

    fn agents(&self) -> usize {
        self.models.len()
    }

    fn num_actions(&self) -> usize {
        ACTIONS.len()
    }

    fn elements(&self) -> usize {
        self.models[0].elements()
    }

    fn blank(&self, like: &JointState) -> JointState {
        like.clone()
    }

    fn copy_state(&self, dst: &mut JointState, src: &JointState) {
        dst.world.copy_from(&src.world);
        dst.monitors.resize_with(src.monitors.len(), Vec::new);
        for (d, s) in dst.monitors.iter_mut().zip(&src.monitors) {
            d.clone_from(s);
        }
        dst.frozen = src.frozen;
    }

    fn step(&mut self, s: &mut JointState, joint: &[usize], r: &mut [Rewards]) -> bool {
        let n = self.models.len();
        let (edge_steps, monitor) = {
            let c = self.models[0].config();
            (c.edge_steps, c.monitor)
        };
        let ego_action = EgoAction::Macro(ACTIONS[joint[0]]);
        let mut others = [(AgentId(0), MacroAction::KeepAccel0); MAX_AGENTS];
        let mut no = 0;
        for i in 1..n {
            if !s.frozen[i] {
                others[no] = (self.ids[i], ACTIONS[joint[i]]);
                no += 1;
            }
        }
        let mut tally = [Tally::default(); MAX_AGENTS];
        let mut since = [None; MAX_AGENTS];
        for i in 0..n {
            if let Some(x) = s.world.index_of(self.ids[i]) {
                tally[i].v_before = s.world.vehicles()[x].state.v;
                tally[i].present = true;
                since[i] = Some(s.world.road().corridor_of(s.world.lane_of(x)));
            }
        }
        let every_tick = monitor == crate::MonitorSteps::Tick;
        let mut goal = false;
        let mut ego_crashed = false;
        for tick in 1..=edge_steps {
            if s.world.step_joint(&ego_action, &others[..no]).is_err() {
                return true;
            }
            let w = &s.world;
            for i in 0..n {
                let Some(x) = w.index_of(self.ids[i]) else {
                    tally[i].present = false;
                    continue;
                };
                if i > 0 && s.frozen[i] {
                    continue;
                }
                let me = &w.vehicles()[x];
                let hit = w.vehicles().iter().any(|o| o.id != me.id && collide(me, o));
                let corners = me.corners();
                let off_road = !w.road().drivable.contains_convex(&corners);
                let t = &mut tally[i];
                t.crashed |= hit || off_road;
                let v = me.state.v;
                t.accel_sq += me.last_accel * me.last_accel;
                t.lat += (v * me.last_steer.tan() / WHEELBASE).abs() * v * v;
                if i == 0 {
                    ego_crashed = hit || off_road;
                    goal = !ego_crashed && self.models[0].goal().contains_convex(&corners);
                }
            }
            if every_tick || tick == edge_steps || ego_crashed || goal {
                for i in 0..n {
                    let (Some(x), Some(from)) = (w.index_of(self.ids[i]), since[i]) else {
                        continue;
                    };
                    if i > 0 && s.frozen[i] {
                        continue;
                    }
                    self.models[i].step_monitors_as(w, x, from, &mut s.monitors[i], &mut r[i]);
                    since[i] = Some(w.road().corridor_of(w.lane_of(x)));
                }
            }
            if ego_crashed || goal {
                break;
            }
        }
        for i in 0..n {
            let t = tally[i];
            if (i > 0 && s.frozen[i]) || !t.present {
                continue;
            }
            let Some(x) = s.world.index_of(self.ids[i]) else {
                continue;
            };
            let v = s.world.vehicles()[x].state.v;
            self.models[i].add_rewards(&mut r[i], t.crashed, t.v_before, v, t.accel_sq, t.lat);
            if i > 0 && t.crashed {
                s.frozen[i] = true;
            }
        }
        ego_crashed || goal
    }

    fn final_reward(&mut self, s: &JointState, r: &mut [Rewards]) {
        for (i, m) in self.models.iter().enumerate() {
            if i > 0 && s.frozen[i] {
                continue;
            }
            m.final_transits(&s.monitors[i], &mut r[i]);
        }
    }
}

/// What a multi-agent planner keeps besides the single-agent planner's: the other agents'
/// monitors of the real trace and the joint search.
pub(crate) struct JointPlanner {
    /// Other planning agents (the nearest `agents` to the ego at each decision).
    agents: usize,
    cooperation: f64,
    /// The other planning agents' model before its instances are set (their elements).
    template: DriveModel,
    /// Per other agent on the map, its monitors of the real trace (the reference keeps rule
    /// states for every valid agent across planning steps, `MakeRuleStates`): its lane's
    /// corridor at the last tick and per monitored rule its instances.
    real: std::collections::BTreeMap<AgentId, RealMonitors>,
    frame: rulesim_world::observation::LabelFrame,
    search: crate::joint::JointSearch<JointDrive>,
    /// The model and root of the last search (for tests and benchmarks).
    last: Option<(JointDrive, JointState)>,
}

struct RealMonitors {
    corridor: rulesim_world::map::CorridorIdx,
    rules: Vec<(usize, usize, rulesim_rules::RuleInstances)>,
}

impl JointPlanner {
    /// A joint planner for a multi-agent variant (`agents > 0`).
    pub(crate) fn new(
        cfg: &crate::MctsConfig,
        variant: &crate::VariantDef,
        book: Option<std::sync::Arc<rulesim_world::RuleBook>>,
        goal: rulesim_world::map::Polygon,
    ) -> Result<JointPlanner, crate::PlannerError> {
        let others = crate::VariantDef {
            elements: variant.others_elements().to_vec(),
            thresholds: vec![None; variant.others_elements().len()],
            others: None,
            agents: 0,
            ..variant.clone()
        };
        Ok(JointPlanner {
            agents: variant.agents as usize,
            cooperation: variant.cooperation,
            template: DriveModel::new(cfg.clone(), &others, book, goal)?,
            real: std::collections::BTreeMap::new(),
            frame: rulesim_world::observation::LabelFrame::new(),
            search: crate::joint::JointSearch::new(),
            last: None,
        })
    }

    /// Advances every other agent's monitors on the real state (once per tick: the caller
    /// checks), from that agent's perspective; forgets agents that left.
    pub(crate) fn observe(&mut self, w: &World) {
        let Some(book) = self.template.book().cloned() else {
            return;
        };
        let monitored: Vec<(usize, usize)> = self.template.monitored().collect();
        if monitored.is_empty() {
            return;
        }
        self.real.retain(|id, _| w.index_of(*id).is_some());
        let needs = self.template.needs();
        let ego = w.ego_index();
        let mut others = Vec::new();
        for x in 0..w.vehicles().len() {
            if x == ego {
                continue;
            }
            let id = w.vehicles()[x].id;
            let now = w.road().corridor_of(w.lane_of(x));
            let entry = self.real.entry(id).or_insert_with(|| RealMonitors {
                corridor: now,
                rules: monitored
                    .iter()
                    .map(|&(r, e)| {
                        (
                            r,
                            e,
                            rulesim_rules::RuleInstances::new(book.rules()[r].rule.clone()),
                        )
                    })
                    .collect(),
            });
            self.frame.compute_as(w, needs, x, entry.corridor);
            entry.corridor = now;
            for (r, _, inst) in &mut entry.rules {
                book.rules()[*r].agents_of(&self.frame, &mut others);
                inst.sync_agents(&others);
                let frame = &self.frame;
                let r = *r;
                inst.step_with(|tuple| book.letter(r, frame, tuple));
            }
        }
    }

    /// The ego's action of a joint search from the single-agent planner's root (`ego`: its
    /// model with the ego's instances set; `root`: the predicted world and the ego's monitors).
    pub(crate) fn decide(
        &mut self,
        ego: &DriveModel,
        root: &crate::DriveState,
        params: &crate::SearchParams,
        seed: u64,
    ) -> (usize, crate::search::SearchCounts) {
        let w = &root.world;
        let planning: Vec<usize> = w.nearest_others(self.agents);
        let mut models = Vec::with_capacity(planning.len() + 1);
        let mut ids = Vec::with_capacity(planning.len() + 1);
        let mut monitors = Vec::with_capacity(planning.len() + 1);
        models.push(ego.clone());
        ids.push(w.ego().id);
        monitors.push(root.monitors.clone());
        for x in planning {
            let id = w.vehicles()[x].id;
            let mut m = self.template.clone();
            let mut inst = Vec::new();
            let mut states = Vec::new();
            if let Some(real) = self.real.get(&id) {
                for (r, e, ri) in &real.rules {
                    for i in ri.instances() {
                        inst.push(crate::drive::PlannerInstance {
                            rule: *r,
                            element: *e,
                            tuple: i.tuple().to_vec(),
                        });
                        states.push(i.state());
                    }
                }
            }
            m.set_instances(inst);
            m.set_world_dt(ego.world_dt());
            models.push(m);
            ids.push(id);
            monitors.push(states);
        }
        let state = JointState {
            world: w.clone(),
            monitors,
            frozen: [false; MAX_AGENTS],
        };
        let mut model = JointDrive { models, ids };
        let a = self
            .search
            .run(&mut model, &state, params, self.cooperation, seed);
        let counts = self.search.counts();
        self.last = Some((model, state));
        (a, counts)
    }

    /// The model and root state of the last search.
    pub(crate) fn last(&self) -> Option<&(JointDrive, JointState)> {
        self.last.as_ref()
    }

    /// The joint search (for tests of the tree).
    pub(crate) fn search(&self) -> &crate::joint::JointSearch<JointDrive> {
        &self.search
    }
}

//! The driving model the search plans in, and the MCTS planner.
//!
//! A tree state is the product state `z = (s, q_1..q_m)`: the predicted world (the other agents
//! simulated with the same behavior model as the simulator, without acceleration noise) and
//! the automaton states of the planner's rule instances. An edge applies one macro action for
//! `edge_steps` world steps (the world's own step, read from the world: 0.2 s by default); after
//! every world step every monitor advances by one DFA step on the labels of the new state, as
//! the episode's evaluators do (`monitor = "edge"`: once, on the state where the edge ends, as
//! the reference), and the edge returns its reward vector. Terminal: collision,
//! leaving the road, goal; a terminal edge also pays the rules' final transits (the reference's
//! terminal reward). At the horizon the reward is the final transits of all instances.
//!
//! The reward elements are the variant's ([`VariantDef`], data from a variants file): r_col for
//! `collision`, r_base for `base`, `sa_collision_weight · r_col + r_base` for `collision+base`,
//! and for each rule element the penalties of that rule of the rule book. The monitored rules
//! are exactly those the elements name ([`element_rules`]).
//!
//! Before each search the planner advances its own monitors on the real state (the initial
//! state at tick 0 included), so rule history persists across re-planning; instances are
//! synchronised with the agents present between searches, never inside the tree.
//!
//! Letters are built per agent, not per instance ([`RuleBook::letter_parts`]): the model keeps
//! the distinct agents its instances name ("slots") and per instance the slot of each
//! placeholder, so a step costs one label pass over the agents plus one OR and one table
//! lookup per instance (380 instances of the two-placeholder zipper rule at 20 vehicles).

use std::sync::Arc;

use rulesim_rules::{MonitorState, RuleInstances};
use rulesim_schemas::{EgoAction, MacroAction};
use rulesim_world::episode::PlanError;
use rulesim_world::map::{CorridorIdx, Polygon};
use rulesim_world::mechanics::WHEELBASE;
use rulesim_world::mechanics::collide;
use rulesim_world::observation::{LabelFrame, LabelNeeds};
use rulesim_world::{Policy, RuleBook, World};

use crate::config::{
    AccelCost, Element, FRESH_NEIGHBOURS, MctsConfig, MonitorSteps, PredictNeighbours, VariantDef,
};
use crate::drive_joint::{JointDrive, JointState};
use crate::joint::JointSearch;
use crate::search::{
    MAX_ELEMENTS, Model, Rewards, RootTotals, Search, SearchCounts, SearchParams, merged_choice,
    split_iterations, thread_seed,
};

/// A product state: predicted world and monitor states of every planner instance.
#[derive(Debug, Clone)]
pub struct DriveState {
    /// The predicted world.
    pub world: World,
    /// One monitor state per instance, in [`DriveModel::instances`] order.
    pub monitors: Vec<MonitorState>,
}

/// One rule instance the planner monitors.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlannerInstance {
    /// Index of the rule in the rule book.
    pub rule: usize,
    /// Index of the reward element it pays into.
    pub element: usize,
    /// The agents bound to its placeholders.
    pub tuple: Vec<u32>,
}

/// Why a planner could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlannerError {
    /// A rule element of the variant is not a rule of the rule set (the message names the
    /// variants file, line and column of the element).
    #[error("{0}")]
    MissingRule(String),
    /// A combination of settings the planner cannot run.
    #[error("{0}")]
    Unsupported(String),
}

/// Per reward element of `variant`, the index in `book` of the rule it pays for (`None` for
/// the collision and base elements): what [`DriveModel::new`] looks up, for checking a
/// variant's rules before planners start.
pub fn element_rules(
    variant: &VariantDef,
    book: Option<&RuleBook>,
) -> Result<Vec<Option<usize>>, PlannerError> {
    let names: Vec<&str> =
        book.map_or(Vec::new(), |b| b.rules().iter().map(|r| r.name()).collect());
    let set = book.map_or("(none)", |b| b.name());
    variant
        .check_rules(set, &names)
        .map_err(|e| PlannerError::MissingRule(e.to_string()))?;
    Ok(variant
        .elements
        .iter()
        .map(|e| match e {
            Element::Rule(r) => names.iter().position(|n| n == r),
            _ => None,
        })
        .collect())
}

/// The model: how edges are simulated and rewarded.
#[derive(Clone)]
pub struct DriveModel {
    cfg: MctsConfig,
    elements: Vec<Element>,
    /// Per element, the variant's own TLO threshold (`None`: the config's).
    thresholds: Vec<Option<f64>>,
    book: Option<Arc<RuleBook>>,
    /// Rule index per element (None for collision/base elements).
    element_rule: Vec<Option<usize>>,
    instances: Vec<PlannerInstance>,
    /// Distinct agents named by the instances, ascending.
    slot_ids: Vec<u32>,
    /// Per instance: the position of its rule in `rules_used`, and its placeholders' slots
    /// (`MAX_PLACEHOLDERS` per instance).
    inst_rule: Vec<u16>,
    inst_slots: Vec<u16>,
    /// The book rules the instances use, ascending.
    rules_used: Vec<usize>,
    /// Maximal runs of consecutive instances of one rule (and so one element), in instance
    /// order: the monitor loop hoists what they share.
    runs: Vec<InstanceRun>,
    /// Scratch: per used rule, its ego part and its per-agent parts on the current frame.
    ego_parts: Vec<u64>,
    parts: Vec<Vec<u64>>,
    /// Scratch: per used rule, its per-agent parts by slot (`[k * slots + slot]`, 0 for an
    /// agent not in the frame).
    slot_parts: Vec<Vec<u64>>,
    /// Scratch: per slot, its index in the current frame's agents (`u32::MAX` if absent).
    slot_frame: Vec<u32>,
    goal: Polygon,
    frame: LabelFrame,
    needs: LabelNeeds,
    /// The world's step (s), set from the root state before each search.
    world_dt: f64,
    /// Time spent is not measured here (no clocks); these count the work.
    pub label_steps: u64,
}

/// Consecutive instances `start..end` of the book rule `rule` (position `used` in
/// `rules_used`), paying into reward element `element`.
#[derive(Debug, Clone, Copy)]
struct InstanceRun {
    start: usize,
    end: usize,
    rule: usize,
    used: usize,
    element: usize,
    /// The placeholders of each of its instances (the same for all: one rule).
    width: usize,
}

const ACTIONS: [MacroAction; 7] = MacroAction::ALL;

/// The most placeholders a rule may have for the planner.
pub const MAX_PLACEHOLDERS: usize = 4;
const NO_SLOT: u16 = u16::MAX;

impl DriveModel {
    /// A model for a variant; `book` must define the rules the variant uses.
    pub fn new(
        cfg: MctsConfig,
        variant: &VariantDef,
        book: Option<Arc<RuleBook>>,
        goal: Polygon,
    ) -> Result<DriveModel, PlannerError> {
        let elements = variant.elements.clone();
        let element_rule = element_rules(variant, book.as_deref())?;
        // only what the monitored rules read: e.g. the box intersections of the collision
        // rule's `collide` are not computed for a planner with its own collision element
        let needs = book
            .as_ref()
            .map(|b| b.needs_of(element_rule.iter().flatten().copied()))
            .unwrap_or_default();
        Ok(DriveModel {
            cfg,
            elements,
            thresholds: variant.thresholds.clone(),
            book,
            element_rule,
            instances: Vec::new(),
            slot_ids: Vec::new(),
            inst_rule: Vec::new(),
            inst_slots: Vec::new(),
            rules_used: Vec::new(),
            runs: Vec::new(),
            ego_parts: Vec::new(),
            parts: Vec::new(),
            slot_frame: Vec::new(),
            slot_parts: Vec::new(),
            goal,
            frame: LabelFrame::new(),
            needs,
            world_dt: rulesim_schemas::recording::SimParams::default().dt(),
            label_steps: 0,
        })
    }

    /// The MCTS parameters.
    pub fn config(&self) -> &MctsConfig {
        &self.cfg
    }

    /// The ego's goal region.
    pub fn goal(&self) -> &Polygon {
        &self.goal
    }

    /// The rule book, if any.
    pub(crate) fn book(&self) -> Option<&Arc<RuleBook>> {
        self.book.as_ref()
    }

    /// What the monitored rules' labels need.
    pub(crate) fn needs(&self) -> LabelNeeds {
        self.needs
    }

    /// The world's step (s) the edges are made of.
    pub(crate) fn world_dt(&self) -> f64 {
        self.world_dt
    }

    /// Sets the world's step (s) the edges are made of.
    pub(crate) fn set_world_dt(&mut self, dt: f64) {
        self.world_dt = dt;
    }

    /// The rules (book indices) the variant monitors, with their element.
    pub(crate) fn monitored(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.element_rule
            .iter()
            .enumerate()
            .filter_map(|(e, r)| r.map(|r| (r, e)))
    }

    /// The planner's instances (set before each search).
    pub fn instances(&self) -> &[PlannerInstance] {
        &self.instances
    }

    /// Sets the instances (the planner does this before each search; benchmarks use it to
    /// step a model on its own). Panics if a rule has more than [`MAX_PLACEHOLDERS`]
    /// placeholders or the instances name more than `u16::MAX` agents.
    pub fn set_instances(&mut self, instances: Vec<PlannerInstance>) {
        self.instances = instances;
        self.index_instances();
    }

    /// Makes this model plan what `other` plans (its instances and world step; a helper of a
    /// root-parallel search built as a clone of it).
    fn sync_from(&mut self, other: &DriveModel) {
        self.cfg.clone_from(&other.cfg);
        self.instances.clone_from(&other.instances);
        self.world_dt = other.world_dt;
        self.index_instances();
    }

    /// Builds the slot tables of the instances.
    fn index_instances(&mut self) {
        self.slot_ids.clear();
        self.rules_used.clear();
        for inst in &self.instances {
            self.slot_ids.extend_from_slice(&inst.tuple);
            self.rules_used.push(inst.rule);
        }
        self.slot_ids.sort_unstable();
        self.slot_ids.dedup();
        self.rules_used.sort_unstable();
        self.rules_used.dedup();
        self.inst_rule.clear();
        self.inst_slots.clear();
        for inst in &self.instances {
            assert!(
                inst.tuple.len() <= MAX_PLACEHOLDERS,
                "too many placeholders"
            );
            let r = self
                .rules_used
                .binary_search(&inst.rule)
                .expect("collected above");
            self.inst_rule.push(r as u16);
            for k in 0..MAX_PLACEHOLDERS {
                let slot = inst.tuple.get(k).map_or(NO_SLOT, |id| {
                    let s = self.slot_ids.binary_search(id).expect("collected above");
                    u16::try_from(s).expect("at most u16::MAX agents")
                });
                self.inst_slots.push(slot);
            }
        }
        self.runs.clear();
        for (x, inst) in self.instances.iter().enumerate() {
            match self.runs.last_mut() {
                Some(r)
                    if r.rule == inst.rule
                        && r.element == inst.element
                        && r.end == x
                        && r.width == inst.tuple.len() =>
                {
                    r.end = x + 1;
                }
                _ => self.runs.push(InstanceRun {
                    start: x,
                    end: x + 1,
                    rule: inst.rule,
                    used: usize::from(self.inst_rule[x]),
                    element: inst.element,
                    width: inst.tuple.len(),
                }),
            }
        }
        self.parts.resize_with(self.rules_used.len(), Vec::new);
        self.ego_parts.resize(self.rules_used.len(), 0);
    }

    /// Steps every instance's monitor on the labels of `w`'s current state, `since` the ego's
    /// corridor at the monitors' previous step; returns nothing, adds the penalties to `r`.
    fn step_monitors(
        &mut self,
        w: &World,
        since: CorridorIdx,
        monitors: &mut [MonitorState],
        r: &mut Rewards,
    ) {
        self.step_monitors_as(w, w.ego_index(), since, monitors, r);
    }

    /// [`DriveModel::step_monitors`] from the perspective of the vehicle at index `me` of `w`
    /// (a multi-agent search's other planning agent: its labels as the ego's).
    pub(crate) fn step_monitors_as(
        &mut self,
        w: &World,
        me: usize,
        since: CorridorIdx,
        monitors: &mut [MonitorState],
        r: &mut Rewards,
    ) {
        let Some(book) = &self.book else {
            return;
        };
        if self.instances.is_empty() {
            return;
        }
        self.frame.compute_as(w, self.needs, me, since);
        self.label_steps += 1;
        for (u, &rule) in self.rules_used.iter().enumerate() {
            self.ego_parts[u] = book.letter_parts(rule, &self.frame, &mut self.parts[u]);
        }
        // slot -> frame index: both lists ascend by id
        let agents = self.frame.agents();
        let n = agents.len();
        self.slot_frame.clear();
        let mut j = 0;
        for &id in &self.slot_ids {
            while j < n && agents[j].id.get() < id {
                j += 1;
            }
            self.slot_frame.push(if j < n && agents[j].id.get() == id {
                j as u32
            } else {
                u32::MAX
            });
        }
        // the parts by slot instead of by frame index (0 for an agent not in the frame): one
        // load per placeholder in the instance loop instead of two and a test
        let ns = self.slot_ids.len();
        self.slot_parts.resize_with(self.parts.len(), Vec::new);
        for ((sp, parts), &rule) in self
            .slot_parts
            .iter_mut()
            .zip(&self.parts)
            .zip(&self.rules_used)
        {
            // the rule's placeholders (not `parts.len() / n`: an empty frame has no parts)
            let width = book.rules()[rule].rule.placeholders() as usize;
            sp.clear();
            for k in 0..width {
                let row = &parts[k * n..(k + 1) * n];
                sp.extend(
                    self.slot_frame.iter().map(
                        |&fj| {
                            if fj == u32::MAX { 0 } else { row[fj as usize] }
                        },
                    ),
                );
            }
        }
        // per run of one rule: its monitor, parts and element once
        for run in &self.runs {
            let monitor = book.rules()[run.rule].rule.monitor();
            let sp = &self.slot_parts[run.used];
            let ego = self.ego_parts[run.used];
            let slots = &self.inst_slots[run.start * MAX_PLACEHOLDERS..run.end * MAX_PLACEHOLDERS];
            let instances = slots
                .chunks_exact(MAX_PLACEHOLDERS)
                .zip(&mut monitors[run.start..run.end]);
            // the part of placeholder k for the agent of `slot`
            let part = |k: usize, slot: u16| sp[k * ns + usize::from(slot)];
            // violations counted as integers, one loop per placeholder count (the rules have
            // one or two): no dependency from one instance to the next
            let mut hits = 0u32;
            match run.width {
                1 => {
                    for (sl, q) in instances {
                        hits += monitor.step_violation(q, ego | part(0, sl[0]));
                    }
                }
                2 => {
                    for (sl, q) in instances {
                        hits += monitor.step_violation(q, ego | part(0, sl[0]) | part(1, sl[1]));
                    }
                }
                width => {
                    for (sl, q) in instances {
                        let mut letter = ego;
                        for (k, &slot) in sl[..width].iter().enumerate() {
                            letter |= part(k, slot);
                        }
                        hits += monitor.step_violation(q, letter);
                    }
                }
            }
            // the weight once per violation, in instance order: the same additions as one
            // `r[e] += monitor.step(..)` per instance less the `+0.0`s, which never change
            // the sum (`Monitor::step_violation`)
            let w = monitor.weight();
            let mut acc = r[run.element];
            for _ in 0..hits {
                acc += w;
            }
            r[run.element] = acc;
        }
    }

    /// Adds every instance's final transit to `r`.
    pub(crate) fn final_transits(&self, monitors: &[MonitorState], r: &mut Rewards) {
        if let Some(book) = &self.book {
            for (inst, q) in self.instances.iter().zip(monitors) {
                r[inst.element] += book.rules()[inst.rule].rule.monitor().final_transit(q);
            }
        }
    }

    /// The reward elements.
    pub fn element_kinds(&self) -> &[Element] {
        &self.elements
    }

    /// The search parameters of this model's variant.
    pub fn search_params(&self) -> SearchParams {
        let c = &self.cfg;
        let mut bounds = Vec::new();
        let mut thresholds = Vec::new();
        for (e, own) in self.elements.iter().zip(&self.thresholds) {
            let (b, t) = match e {
                // SA's one element holds the collision cost and the base reward; its bounds
                // are the base element's, as the reference's sa_mcts
                Element::CollisionAndBase | Element::Base => (c.base_bounds, f64::INFINITY),
                Element::Collision => (c.collision_bounds, c.collision_threshold),
                Element::Rule(_) => (c.rule_bounds, c.rule_threshold),
            };
            bounds.push((b[0], b[1]));
            thresholds.push(own.unwrap_or(t));
        }
        if let Some(t) = thresholds.last_mut() {
            *t = f64::INFINITY;
        }
        SearchParams {
            iterations: c.iterations,
            horizon: c.horizon,
            discount: c.discount,
            exploration: c.exploration,
            epsilon: c.epsilon,
            bounds,
            thresholds,
        }
    }

    /// The duration of one edge (s).
    fn edge_dt(&self) -> f64 {
        self.world_dt * f64::from(self.cfg.edge_steps)
    }

    fn potential(&self, v: f64) -> f64 {
        -self.cfg.w_potential * (v - self.cfg.desired_speed).abs() * self.edge_dt()
    }
}

impl Model for DriveModel {
    type State = DriveState;

    fn num_actions(&self) -> usize {
        ACTIONS.len()
    }

    fn elements(&self) -> usize {
        self.elements.len()
    }

    fn blank(&self, like: &DriveState) -> DriveState {
        like.clone()
    }

    fn copy_state(&self, dst: &mut DriveState, src: &DriveState) {
        dst.world.copy_from(&src.world);
        dst.monitors.clone_from(&src.monitors);
    }

    fn step(&mut self, s: &mut DriveState, a: usize, r: &mut Rewards) -> bool {
        let v_before = s.world.ego().state.v;
        let action = EgoAction::Macro(ACTIONS[a]);
        let edge_steps = self.cfg.edge_steps;
        let (mut accel_sq, mut lat) = (0.0, 0.0);
        let mut crashed = false;
        let mut goal = false;
        let every_tick = self.cfg.monitor == MonitorSteps::Tick;
        // the ego's corridor at the monitors' last step (the edge's start): with monitors per
        // edge, `lane_change` compares the edge's end with its start, as the reference's
        // label compares with the previous history entry, one per edge
        let mut since = s.world.ego_corridor();
        for tick in 1..=edge_steps {
            // macro actions never fail
            if s.world.step(&action).is_err() {
                return true;
            }
            let w = &s.world;
            let ego = w.ego();
            let hit = w
                .vehicles()
                .iter()
                .any(|o| o.id != ego.id && collide(ego, o));
            let corners = ego.corners();
            let off_road = !w.road().drivable.contains_convex(&corners);
            crashed = hit || off_road;
            goal = !crashed && self.goal.contains_convex(&corners);
            let v = ego.state.v;
            accel_sq += ego.last_accel * ego.last_accel;
            lat += (v * ego.last_steer.tan() / WHEELBASE).abs() * v * v;
            if every_tick || tick == edge_steps || crashed || goal {
                let (world, monitors) = (&s.world, &mut s.monitors);
                self.step_monitors(world, since, monitors, r);
                since = world.ego_corridor();
            }
            if crashed || goal {
                break;
            }
        }
        let v = s.world.ego().state.v;
        self.add_rewards(r, crashed, v_before, v, accel_sq, lat);
        crashed || goal
    }

    fn final_reward(&mut self, s: &DriveState, r: &mut Rewards) {
        self.final_transits(&s.monitors, r);
    }
}

impl DriveModel {
    /// Adds an edge's collision and base rewards to the elements of `r`: r_base over the edge
    /// (the acceleration term per `accel_cost`, the lateral term as a per-step mean of the sums
    /// `accel_sq` and `lat` over its world steps; the speed term reads the speed at the start
    /// of the edge, as the reference), r_col −1 when `crashed`.
    pub(crate) fn add_rewards(
        &self,
        r: &mut Rewards,
        crashed: bool,
        v_before: f64,
        v: f64,
        accel_sq: f64,
        lat: f64,
    ) {
        let c = &self.cfg;
        let dt = self.edge_dt();
        let steps = f64::from(c.edge_steps);
        let accel_term = match c.accel_cost {
            // the reference: the net speed change of the edge over its span
            // (`MvmctsState::Execute`, a = (v_end - v_start) / PredictionTimeSpan)
            AccelCost::Edge => {
                let a = (v - v_before) / dt;
                a * a
            }
            AccelCost::Step => accel_sq / steps,
        };
        let base = -c.w_accel * accel_term * dt
            - c.w_lat * lat / steps * dt
            - c.w_speed * (v_before - c.desired_speed).abs() * dt
            + (c.discount * self.potential(v) - self.potential(v_before));
        let col = if crashed { -1.0 } else { 0.0 };
        for (i, e) in self.elements.iter().enumerate() {
            match e {
                Element::CollisionAndBase => r[i] += c.sa_collision_weight * col + base,
                Element::Collision => r[i] += col,
                Element::Base => r[i] += base,
                Element::Rule(_) => {}
            }
        }
    }
}

/// Planning statistics of one search.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PlanStats {
    /// Iterations run.
    pub iterations: u32,
    /// Counts of the search.
    pub counts: SearchCounts,
}

/// The MCTS planner (in-process: it implements the world's [`Planner`] trait).
pub struct MctsPlanner {
    /// The variant's name.
    variant: String,
    model: DriveModel,
    search: Search<DriveModel>,
    /// The planner's own monitors of the real trace, one per monitored rule.
    real: Vec<(usize, usize, RuleInstances)>,
    real_tick: Option<u64>,
    root: Option<DriveState>,
    last: PlanStats,
    real_frame: LabelFrame,
    /// The trees of threads 1.. of a root-parallel search (`threads > 1`), each with its own
    /// model (scratch buffers) and arena, kept from one decision to the next.
    helpers: Vec<(DriveModel, Search<DriveModel>)>,
    /// A multi-agent variant's joint search (`agents > 0`).
    joint: Option<Box<crate::drive_joint::JointPlanner>>,
}

impl MctsPlanner {
    /// A planner for a variant with a rule set (needed by the rule variants) and the ego's goal.
    pub fn new(
        cfg: MctsConfig,
        variant: &VariantDef,
        book: Option<Arc<RuleBook>>,
        goal: Polygon,
    ) -> Result<MctsPlanner, PlannerError> {
        if variant.agents > 0 && cfg.threads > 1 {
            return Err(PlannerError::Unsupported(format!(
                "variant '{}' plans {} other agents in its tree: the multi-agent search runs one tree, not {} threads",
                variant.name, variant.agents, cfg.threads
            )));
        }
        let joint = if variant.agents > 0 {
            Some(Box::new(crate::drive_joint::JointPlanner::new(
                &cfg,
                variant,
                book.clone(),
                goal.clone(),
            )?))
        } else {
            None
        };
        let model = DriveModel::new(cfg, variant, book.clone(), goal)?;
        let real = model
            .monitored()
            .map(|(r, e)| {
                let b = book.as_ref().expect("a monitored rule has a book");
                (r, e, RuleInstances::new(b.rules()[r].rule.clone()))
            })
            .collect();
        Ok(MctsPlanner {
            variant: variant.name.clone(),
            model,
            search: Search::new(),
            real,
            real_tick: None,
            root: None,
            last: PlanStats::default(),
            real_frame: LabelFrame::new(),
            helpers: Vec::new(),
            joint,
        })
    }

    /// Statistics of the last search.
    pub fn last_stats(&self) -> PlanStats {
        self.last
    }

    /// The search (for tests of the tree).
    pub fn search(&self) -> &Search<DriveModel> {
        &self.search
    }

    /// The model (for tests of the tree).
    pub fn model(&self) -> &DriveModel {
        &self.model
    }

    /// A multi-agent variant's last joint search: its model and root state (for tests and
    /// benchmarks of the joint search; `None` for a single-agent variant or before a search).
    pub fn joint_root(&self) -> Option<(JointDrive, JointState)> {
        self.joint.as_ref().and_then(|j| j.last().cloned())
    }

    /// A multi-agent variant's joint search (for tests of the tree).
    pub fn joint_search(&self) -> Option<&JointSearch<JointDrive>> {
        self.joint.as_ref().map(|j| j.search())
    }

    /// Advances the planner's own monitors on the real state, once per tick, the initial
    /// state (tick 0) included, as the evaluators do (and as the reference's `Plan` transits its
    /// automata on the current world before searching).
    fn observe(&mut self, w: &World) {
        if self.real_tick == Some(w.tick()) {
            return;
        }
        self.real_tick = Some(w.tick());
        if let Some(j) = &mut self.joint {
            j.observe(w);
        }
        if self.real.is_empty() {
            return;
        }
        let book = self
            .model
            .book
            .as_ref()
            .expect("monitored rules have a book");
        self.real_frame.compute(w, self.model.needs);
        let mut others = Vec::new();
        for (r, _, inst) in &mut self.real {
            book.rules()[*r].agents_of(&self.real_frame, &mut others);
            inst.sync_agents(&others);
            let frame = &self.real_frame;
            let r = *r;
            inst.step_with(|tuple| book.letter(r, frame, tuple));
        }
    }
}

impl Policy for MctsPlanner {
    fn name(&self) -> String {
        format!("mcts:{}:{}", self.variant, self.model.cfg.iterations)
    }

    fn iterations_per_decision(&self) -> Option<u32> {
        Some(self.model.cfg.iterations)
    }

    fn decide(&mut self, w: &World, seed: u64) -> Result<EgoAction, PlanError> {
        self.observe(w);
        self.model.world_dt = w.params().dt();
        // the root product state: the real world (without noise) and the real monitor states
        self.model.instances.clear();
        let mut monitors = Vec::new();
        for (r, e, inst) in &self.real {
            for i in inst.instances() {
                self.model.instances.push(PlannerInstance {
                    rule: *r,
                    element: *e,
                    tuple: i.tuple().to_vec(),
                });
                monitors.push(i.state());
            }
        }
        self.model.index_instances();
        let root = match &mut self.root {
            Some(root) => {
                root.world.copy_from(w);
                root.monitors.clone_from(&monitors);
                root
            }
            None => self.root.insert(DriveState {
                world: w.clone(),
                monitors,
            }),
        };
        root.world.clear_noise();
        if !self.model.cfg.predict_entries {
            root.world.forget_pending();
        }
        if self.model.cfg.predict_neighbours == PredictNeighbours::Fresh {
            for i in root.world.nearest_others(FRESH_NEIGHBOURS) {
                root.world.forget_lane_change(i);
            }
        }
        let params = self.model.search_params();
        if let Some(j) = &mut self.joint {
            let (a, counts) = j.decide(&self.model, root, &params, seed);
            self.last = PlanStats {
                iterations: params.iterations,
                counts,
            };
            return Ok(EgoAction::Macro(ACTIONS[a]));
        }
        let threads = self.model.cfg.threads.max(1);
        if threads == 1 {
            let a = self.search.run(&mut self.model, root, &params, seed);
            self.last = PlanStats {
                iterations: params.iterations,
                counts: self.search.counts(),
            };
            return Ok(EgoAction::Macro(ACTIONS[a]));
        }
        // root parallelisation: `threads` independent trees on the split budget, each seeded
        // from (seed, thread), merged in thread order: the same action whatever the scheduling
        let extra = threads as usize - 1;
        while self.helpers.len() < extra {
            self.helpers.push((self.model.clone(), Search::new()));
        }
        for (m, _) in &mut self.helpers[..extra] {
            m.sync_from(&self.model);
        }
        let root: &DriveState = root;
        let share = |t: u32| SearchParams {
            iterations: split_iterations(params.iterations, threads, t),
            ..params.clone()
        };
        let (model, search, helpers) = (&mut self.model, &mut self.search, &mut self.helpers);
        std::thread::scope(|sc| {
            let running: Vec<_> = helpers[..extra]
                .iter_mut()
                .zip(1u32..)
                .map(|((m, s), t)| {
                    let p = share(t);
                    sc.spawn(move || {
                        s.run(m, root, &p, thread_seed(seed, t));
                    })
                })
                .collect();
            search.run(model, root, &share(0), thread_seed(seed, 0));
            for h in running {
                if let Err(panic) = h.join() {
                    std::panic::resume_unwind(panic);
                }
            }
        });
        let mut totals: Vec<RootTotals> = Vec::with_capacity(threads as usize);
        let mut counts = self.search.counts();
        totals.push(self.search.root_totals());
        for (_, s) in &self.helpers[..extra] {
            totals.push(s.root_totals());
            let c = s.counts();
            counts.steps += c.steps;
            counts.nodes += c.nodes;
            counts.max_depth = counts.max_depth.max(c.max_depth);
        }
        let a = merged_choice(
            &totals,
            &params,
            self.model.elements(),
            self.model.num_actions(),
        );
        self.last = PlanStats {
            iterations: params.iterations,
            counts,
        };
        Ok(EgoAction::Macro(ACTIONS[a]))
    }
}

/// Number of reward elements of the largest variant (checked against the search's limit).
const _: () = assert!(MAX_ELEMENTS >= 4);

//! The driving model the search plans in, and the MCTS planner.
//!
//! A tree state is the product state `z = (s, q_1..q_m)`: the predicted world (the other agents
//! simulated with the same behavior model as the simulator, without acceleration noise) and
//! the automaton states of the planner's rule instances. An edge applies one macro action for
//! one world step (0.2 s), then advances every monitor by one DFA step on the labels of the new
//! state and returns the edge's reward vector. Terminal: collision, leaving the road, goal.
//! At the horizon the reward is the final transits of all instances.
//!
//! Before each search the planner advances its own monitors on the real state, so rule history
//! persists across re-planning; instances are synchronised with the agents present between
//! searches, never inside the tree.

use std::sync::Arc;

use rulesim_rules::{MonitorState, RuleInstances};
use rulesim_schemas::{EgoAction, MacroAction};
use rulesim_world::collision::collide;
use rulesim_world::episode::PlanError;
use rulesim_world::geom::Polygon;
use rulesim_world::labels::{LabelFrame, LabelNeeds};
use rulesim_world::world::WHEELBASE;
use rulesim_world::{AgentId, Planner, RuleBook, World};

use crate::config::{Element, MctsConfig, Variant};
use crate::search::{MAX_ELEMENTS, Model, Rewards, Search, SearchCounts, SearchParams};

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
    pub tuple: Vec<AgentId>,
}

/// Why a planner could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlannerError {
    /// The variant needs a rule the rule set does not have.
    #[error(
        "variant {variant} needs the rule '{rule}', which rule set '{set}' does not define (rules: {known})"
    )]
    MissingRule {
        /// The variant.
        variant: String,
        /// The rule name it needs.
        rule: String,
        /// The rule set.
        set: String,
        /// The rules it has.
        known: String,
    },
}

/// The model: how edges are simulated and rewarded.
pub struct DriveModel {
    cfg: MctsConfig,
    elements: Vec<Element>,
    book: Option<Arc<RuleBook>>,
    /// Rule index per element (None for collision/base elements).
    element_rule: Vec<Option<usize>>,
    instances: Vec<PlannerInstance>,
    goal: Polygon,
    frame: LabelFrame,
    needs: LabelNeeds,
    dt: f64,
    /// Time spent is not measured here (no clocks); these count the work.
    pub label_steps: u64,
}

const ACTIONS: [MacroAction; 7] = MacroAction::ALL;

impl DriveModel {
    /// A model for a variant; `book` must define the rules the variant uses.
    pub fn new(
        cfg: MctsConfig,
        variant: Variant,
        book: Option<Arc<RuleBook>>,
        goal: Polygon,
    ) -> Result<DriveModel, PlannerError> {
        let elements = variant.elements().to_vec();
        let mut element_rule = Vec::with_capacity(elements.len());
        for e in &elements {
            let name = match e {
                Element::Zipper => Some(&cfg.zipper_rule),
                Element::SafeDistance => Some(&cfg.safe_distance_rule),
                _ => None,
            };
            let idx = match name {
                None => None,
                Some(n) => {
                    let found = book
                        .as_ref()
                        .and_then(|b| b.rules().iter().position(|r| r.name() == n));
                    match found {
                        Some(i) => Some(i),
                        None => {
                            return Err(PlannerError::MissingRule {
                                variant: variant.name().into(),
                                rule: n.clone(),
                                set: book.as_ref().map_or("(none)".into(), |b| b.name().into()),
                                known: book.as_ref().map_or(String::new(), |b| {
                                    b.rules()
                                        .iter()
                                        .map(|r| r.name().to_string())
                                        .collect::<Vec<_>>()
                                        .join(", ")
                                }),
                            });
                        }
                    }
                }
            };
            element_rule.push(idx);
        }
        let needs = book.as_ref().map(|b| b.needs()).unwrap_or_default();
        Ok(DriveModel {
            cfg,
            elements,
            book,
            element_rule,
            instances: Vec::new(),
            goal,
            frame: LabelFrame::new(),
            needs,
            dt: 0.2,
            label_steps: 0,
        })
    }

    /// The rules (book indices) the variant monitors, with their element.
    fn monitored(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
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
    /// step a model on its own).
    pub fn set_instances(&mut self, instances: Vec<PlannerInstance>) {
        self.instances = instances;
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
        for e in &self.elements {
            let (b, t) = match e {
                // one element holding both: its range must hold a collision's penalty too,
                // or every collision would clamp to the same value as a poor comfort return
                Element::CollisionAndBase => (
                    [c.base_bounds[0] - c.sa_collision_weight, c.base_bounds[1]],
                    f64::INFINITY,
                ),
                Element::Collision => (c.collision_bounds, c.collision_threshold),
                Element::Zipper | Element::SafeDistance => (c.rule_bounds, c.rule_threshold),
                Element::Base => (c.base_bounds, f64::INFINITY),
            };
            bounds.push((b[0], b[1]));
            thresholds.push(t);
        }
        if let Some(t) = thresholds.last_mut() {
            *t = f64::INFINITY;
        }
        SearchParams {
            iterations: c.iterations,
            horizon: c.horizon,
            discount: c.discount,
            exploration: c.exploration,
            bounds,
            thresholds,
        }
    }

    fn potential(&self, v: f64) -> f64 {
        -self.cfg.w_potential * (v - self.cfg.desired_speed).abs() * self.dt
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
        let crashed = hit || off_road;
        let goal = !crashed && self.goal.contains_convex(&corners);
        // r_base
        let c = &self.cfg;
        let v = ego.state.v;
        let yaw_rate = (v * ego.last_steer.tan() / WHEELBASE).abs();
        let base = -c.w_accel * ego.last_accel * ego.last_accel * self.dt
            - c.w_lat * yaw_rate * v * v * self.dt
            - c.w_speed * (v - c.desired_speed).abs() * self.dt
            + (c.discount * self.potential(v) - self.potential(v_before));
        let col = if crashed { -1.0 } else { 0.0 };
        for (i, e) in self.elements.iter().enumerate() {
            match e {
                Element::CollisionAndBase => r[i] += c.sa_collision_weight * col + base,
                Element::Collision => r[i] += col,
                Element::Base => r[i] += base,
                _ => {}
            }
        }
        // rule monitors: one DFA step each on the labels of the new state
        if let Some(book) = &self.book
            && !self.instances.is_empty()
        {
            self.frame.compute(w, self.needs);
            self.label_steps += 1;
            for (inst, q) in self.instances.iter().zip(s.monitors.iter_mut()) {
                let letter = book.letter(inst.rule, &self.frame, &inst.tuple);
                let p = book.rules()[inst.rule].rule.monitor().step(q, letter);
                r[inst.element] += p;
            }
        }
        crashed || goal
    }

    fn horizon(&mut self, s: &DriveState, r: &mut Rewards) {
        if let Some(book) = &self.book {
            for (inst, q) in self.instances.iter().zip(&s.monitors) {
                r[inst.element] += book.rules()[inst.rule].rule.monitor().final_transit(q);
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
    variant: Variant,
    model: DriveModel,
    search: Search<DriveModel>,
    /// The planner's own monitors of the real trace, one per monitored rule.
    real: Vec<(usize, usize, RuleInstances)>,
    real_tick: Option<u64>,
    root: Option<DriveState>,
    last: PlanStats,
    real_frame: LabelFrame,
}

impl MctsPlanner {
    /// A planner for a variant with a rule set (needed by the rule variants) and the ego's goal.
    pub fn new(
        cfg: MctsConfig,
        variant: Variant,
        book: Option<Arc<RuleBook>>,
        goal: Polygon,
    ) -> Result<MctsPlanner, PlannerError> {
        let model = DriveModel::new(cfg, variant, book.clone(), goal)?;
        let real = model
            .monitored()
            .map(|(r, e)| {
                let b = book.as_ref().expect("a monitored rule has a book");
                (r, e, RuleInstances::new(b.rules()[r].rule.clone()))
            })
            .collect();
        Ok(MctsPlanner {
            variant,
            model,
            search: Search::new(),
            real,
            real_tick: None,
            root: None,
            last: PlanStats::default(),
            real_frame: LabelFrame::new(),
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

    /// Advances the planner's own monitors on the real state (once per tick, never at tick 0:
    /// trace positions are the states after each step, as for the evaluators).
    fn observe(&mut self, w: &World) {
        if self.real_tick == Some(w.tick()) {
            return;
        }
        self.real_tick = Some(w.tick());
        if w.tick() == 0 || self.real.is_empty() {
            return;
        }
        let book = self
            .model
            .book
            .as_ref()
            .expect("monitored rules have a book");
        self.real_frame.compute(w, book.needs());
        let others: Vec<AgentId> = self.real_frame.agents().iter().map(|a| a.id).collect();
        for (r, _, inst) in &mut self.real {
            inst.sync_agents(&others);
            let frame = &self.real_frame;
            let r = *r;
            inst.step_with(|tuple| book.letter(r, frame, tuple));
        }
    }
}

impl Planner for MctsPlanner {
    fn name(&self) -> String {
        format!("mcts:{}:{}", self.variant.name(), self.model.cfg.iterations)
    }

    fn iterations_per_decision(&self) -> Option<u32> {
        Some(self.model.cfg.iterations)
    }

    fn decide(&mut self, w: &World, seed: u64) -> Result<EgoAction, PlanError> {
        self.observe(w);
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
        let params = self.model.search_params();
        let a = self.search.run(&mut self.model, root, &params, seed);
        self.last = PlanStats {
            iterations: params.iterations,
            counts: self.search.counts(),
        };
        Ok(EgoAction::Macro(ACTIONS[a]))
    }
}

/// Number of reward elements of the largest variant (checked against the search's limit).
const _: () = assert!(MAX_ELEMENTS >= 4);

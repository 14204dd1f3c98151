//! Episodes: a world, a goal and limits, the evaluators, and the in-process loop
//! snapshot -> planner -> action -> step -> evaluate.
//!
//! Evaluators, checked after every step in this order (the first that fires ends the episode):
//! collision (ego box intersects another vehicle's, parry2d), drivable area (ego box not inside
//! the road polygon), goal (ego box entirely inside the goal polygon), time limit (the tick
//! reached `max_ticks`). Also recorded, without ending the episode: collisions among the other
//! vehicles, the minimum gap to the ego's leader, and how many vehicles left at the exit.

use rulesim_schemas::result::EvaluatorData;
use rulesim_schemas::{EgoAction, MacroAction, Outcome};

use std::sync::Arc;

use crate::collision::collide;
use crate::geom::Polygon;
use crate::ltl::{LtlEvaluators, RoadMismatch, RuleBook};
use crate::world::{StepError, World};

/// Limits of an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EpisodeLimits {
    /// The episode times out when the tick reaches this.
    pub max_ticks: u64,
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// The tick after the step.
    pub tick: u64,
    /// The state digest after the step.
    pub digest: u64,
    /// Set when the step ended the episode.
    pub outcome: Option<Outcome>,
    /// Rule violations this step added (the last ones of [`LtlEvaluators::events`]); for the
    /// last step they include the final transits.
    pub violations: usize,
}

/// Why an episode step was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EpisodeError {
    /// The episode has already ended.
    #[error("the episode already ended ({0})")]
    Finished(Outcome),
    /// The world refused the action.
    #[error(transparent)]
    Step(#[from] StepError),
}

/// The reason of an episode cancelled from outside (a planner error with this text ends the
/// episode `aborted` with exactly this reason).
pub const CANCELLED: &str = "cancelled";

/// A planner's failure to decide (ends the episode as aborted).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct PlanError(pub String);

/// An in-process ego planner: decides the ego's action from the current world state.
pub trait Policy {
    /// A short name for results and recordings.
    fn name(&self) -> String;
    /// The action for the current tick. `seed` is this tick's planner seed
    /// ([`planner_seed`]), for planners that sample.
    fn decide(&mut self, world: &World, seed: u64) -> Result<EgoAction, PlanError>;
    /// Search iterations per decision, for planners that search (for statistics).
    fn iterations_per_decision(&self) -> Option<u32> {
        None
    }
    /// Sees the episode before the first decision and after each step (its evaluators
    /// included), before the next decision.
    fn observe(&mut self, _episode: &Episode) {}
}

/// Keeps the current speed in the current lane (macro action `keep_0`).
#[derive(Debug, Clone, Copy, Default)]
pub struct ConstantPlanner;

impl Policy for ConstantPlanner {
    fn name(&self) -> String {
        "constant".into()
    }
    fn decide(&mut self, _: &World, _: u64) -> Result<EgoAction, PlanError> {
        Ok(EgoAction::Macro(MacroAction::KeepAccel0))
    }
}

/// Gap keeping with IDM at the ego's desired speed (macro action `gap_keeping`).
#[derive(Debug, Clone, Copy, Default)]
pub struct IdmPlanner;

impl Policy for IdmPlanner {
    fn name(&self) -> String {
        "idm".into()
    }
    fn decide(&mut self, _: &World, _: u64) -> Result<EgoAction, PlanError> {
        Ok(EgoAction::Macro(MacroAction::GapKeeping))
    }
}

/// Plays a fixed list of actions, one per tick from tick 0 (`--planner script:PATH`); fails
/// when the list runs out.
#[derive(Debug, Clone)]
pub struct ScriptPlanner {
    name: String,
    actions: Vec<EgoAction>,
}

impl ScriptPlanner {
    /// A script planner; `name` is shown in results (e.g. `script:path`).
    pub fn new(name: impl Into<String>, actions: Vec<EgoAction>) -> Self {
        Self {
            name: name.into(),
            actions,
        }
    }
}

impl Policy for ScriptPlanner {
    fn name(&self) -> String {
        self.name.clone()
    }
    fn decide(&mut self, w: &World, _: u64) -> Result<EgoAction, PlanError> {
        let t = w.tick();
        usize::try_from(t)
            .ok()
            .and_then(|i| self.actions.get(i))
            .copied()
            .ok_or_else(|| {
                PlanError(format!(
                    "the script has {} actions and ran out at tick {t}",
                    self.actions.len()
                ))
            })
    }
}

/// The ego driven like the other agents (`BehaviorMobilRuleBased` with the ego's parameters,
/// desired speed 14 m/s), through raw controls: MOBIL picks a target corridor, which is then
/// tracked (the ego's tracking mode, its steering held over the step) until the lateral offset is small; the acceleration is IDM on the
/// tracked corridor (and, while changing, also to the leader in the lane being left).
#[derive(Debug, Clone, Copy, Default)]
pub struct MobilPlanner {
    changing_to: Option<crate::road::CorridorIdx>,
}

impl Policy for MobilPlanner {
    fn name(&self) -> String {
        "mobil".into()
    }
    fn decide(&mut self, w: &World, _: u64) -> Result<EgoAction, PlanError> {
        let i = w.ego_index();
        let current = w.ego_corridor();
        if let Some(t) = self.changing_to {
            let done = w.frame(i, t).d.abs() < crate::world::LANE_CHANGE_DONE_D;
            // abort while still in the old lane if the target gap closed
            if done || (current != t && !w.change_safe(i, t)) {
                self.changing_to = None;
            }
        }
        if self.changing_to.is_none() {
            self.changing_to = w.mobil(i).filter(|c| *c != current);
        }
        let (accel, steer) = match self.changing_to {
            Some(t) => (w.idm_accel_changing(i, t, current), w.steering_now(i, t)),
            None => (w.idm_accel_on(i, current), w.steering_now(i, current)),
        };
        Ok(EgoAction::Raw { accel, steer })
    }
}

/// The planner seed of a tick: a splitmix of the episode seed and the tick, so that every
/// tick's planner stream is fixed by the episode seed alone.
pub fn planner_seed(episode_seed: u64, tick: u64) -> u64 {
    let mut d = crate::digest::Digest::new();
    d.u64(episode_seed);
    d.u64(tick);
    d.finish()
}

/// One episode in progress.
#[derive(Debug, Clone)]
pub struct Episode {
    world: World,
    goal: Polygon,
    limits: EpisodeLimits,
    seed: u64,
    outcome: Option<Outcome>,
    reason: Option<String>,
    eval: EvaluatorData,
    /// Pairs of other vehicles overlapping at the current tick, ascending.
    touching: Vec<(u32, u32)>,
    touching_scratch: Vec<(u32, u32)>,
    ltl: Option<LtlEvaluators>,
}

impl Episode {
    /// An episode over a world at its initial state.
    pub fn new(world: World, goal: Polygon, limits: EpisodeLimits, seed: u64) -> Self {
        Self {
            world,
            goal,
            limits,
            seed,
            outcome: None,
            reason: None,
            eval: EvaluatorData::default(),
            touching: Vec::new(),
            touching_scratch: Vec::new(),
            ltl: None,
        }
    }

    /// Adds LTL evaluators for a rule book (before the first step); they read the labels of
    /// the initial state at once, so an unsafe start is a violation at tick 0 (its events are
    /// the first of [`LtlEvaluators::events`]). Fails when the road lacks a label the rules
    /// read.
    pub fn with_rules(mut self, book: Arc<RuleBook>) -> Result<Self, RoadMismatch> {
        book.check_road(self.world.road())?;
        let mut ltl = LtlEvaluators::new(book);
        ltl.step(&self.world);
        self.ltl = Some(ltl);
        Ok(self)
    }

    /// The LTL evaluators, when the episode has rules.
    pub fn ltl(&self) -> Option<&LtlEvaluators> {
        self.ltl.as_ref()
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The goal region.
    pub fn goal(&self) -> &Polygon {
        &self.goal
    }

    /// The limits.
    pub fn limits(&self) -> EpisodeLimits {
        self.limits
    }

    /// The episode seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The outcome, once the episode ended.
    pub fn outcome(&self) -> Option<Outcome> {
        self.outcome
    }

    /// Why the episode was aborted.
    pub fn reason(&self) -> Option<&str> {
        self.reason.as_deref()
    }

    /// Evaluator data so far.
    pub fn evaluators(&self) -> &EvaluatorData {
        &self.eval
    }

    /// Ends the episode as aborted with a reason (keeps an earlier outcome). The LTL
    /// evaluators make their final transits at the current tick, as for any end.
    pub fn abort(&mut self, reason: impl Into<String>) {
        if self.outcome.is_none() {
            self.outcome = Some(Outcome::Aborted);
            self.reason = Some(reason.into());
            let tick = self.world.tick();
            if let Some(l) = &mut self.ltl {
                l.finish(tick);
            }
        }
    }

    /// Applies the ego's action for one step and runs the evaluators.
    pub fn step(&mut self, action: &EgoAction) -> Result<StepReport, EpisodeError> {
        if let Some(o) = self.outcome {
            return Err(EpisodeError::Finished(o));
        }
        self.world.step(action)?;
        let tick = self.world.tick();
        self.evaluate(tick);
        let mut violations = 0;
        if let Some(l) = &mut self.ltl {
            violations = l.step(&self.world);
            if self.outcome.is_some() {
                violations += l.finish(tick);
            }
        }
        Ok(StepReport {
            tick,
            digest: self.world.digest(),
            outcome: self.outcome,
            violations,
        })
    }

    fn evaluate(&mut self, tick: u64) {
        let w = &self.world;
        let ei = w.ego_index();
        let ego = &w.vehicles()[ei];
        let corners = ego.corners();
        if let Some((_, gap)) = w.leader_on(ei, w.ego_corridor()) {
            self.eval.min_front_gap_m = Some(self.eval.min_front_gap_m.map_or(gap, |m| m.min(gap)));
        }
        self.eval.others_exited = w.exited();
        let hit = w
            .vehicles()
            .iter()
            .find(|o| o.id != ego.id && collide(ego, o))
            .map(|o| o.id);
        if let Some(id) = hit {
            self.eval.collision = Some((id.get(), tick));
            self.outcome = Some(Outcome::Collision);
        } else if !w.road().drivable.contains_convex(&corners) {
            self.eval.off_road_tick = Some(tick);
            self.outcome = Some(Outcome::OffRoad);
        } else if self.goal.contains_convex(&corners) {
            self.eval.goal_tick = Some(tick);
            self.outcome = Some(Outcome::Goal);
        } else if tick >= self.limits.max_ticks {
            self.outcome = Some(Outcome::Timeout);
        }
        self.update_others_collisions();
    }

    fn update_others_collisions(&mut self) {
        let w = &self.world;
        let ego = w.ego_id();
        let vs = w.vehicles();
        self.touching_scratch.clear();
        for (i, a) in vs.iter().enumerate() {
            if a.id == ego {
                continue;
            }
            for b in &vs[i + 1..] {
                if b.id != ego && collide(a, b) {
                    self.touching_scratch.push((a.id.get(), b.id.get()));
                }
            }
        }
        for &(a, b) in &self.touching_scratch {
            if self.touching.binary_search(&(a, b)).is_err() {
                self.eval.others_collisions.push((w.tick(), a, b));
            }
        }
        std::mem::swap(&mut self.touching, &mut self.touching_scratch);
    }

    /// Runs the episode to its end with an in-process planner; `on_step` sees every applied
    /// action and its report (for recordings). A planner error or a refused action aborts the
    /// episode with the reason. `on_step` also sees the episode after the step (its world and
    /// its LTL evaluators).
    pub fn run(
        &mut self,
        planner: &mut dyn Policy,
        on_step: &mut dyn FnMut(u64, &EgoAction, &StepReport, &Episode),
    ) {
        // the planner sees the initial state's evaluators (violations at tick 0) too
        planner.observe(self);
        while self.outcome.is_none() {
            let tick = self.world.tick();
            let action = match planner.decide(&self.world, planner_seed(self.seed, tick)) {
                Ok(a) => a,
                Err(e) if e.0 == CANCELLED => {
                    self.abort(CANCELLED.to_string());
                    break;
                }
                Err(e) => {
                    self.abort(format!(
                        "planner '{}' failed at tick {tick}: {e}",
                        planner.name()
                    ));
                    break;
                }
            };
            match self.step(&action) {
                Ok(report) => {
                    on_step(tick, &action, &report, self);
                    planner.observe(self);
                }
                Err(e) => self.abort(format!("tick {tick}: {e}")),
            }
        }
    }
}

#[cfg(test)]
mod seed_tests {
    use super::planner_seed;

    /// The formula WIRE.md gives a client in another language, written out independently.
    #[test]
    fn planner_seed_is_the_documented_formula() {
        fn f(mut z: u64) -> u64 {
            z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^ (z >> 31)
        }
        const C: u64 = 0x243f_6a88_85a3_08d3;
        for (seed, tick) in [(0, 0), (7, 3), (u64::MAX, 149), (12_345, 0)] {
            assert_eq!(planner_seed(seed, tick), f(f(f(C ^ seed) ^ tick)));
        }
    }
}

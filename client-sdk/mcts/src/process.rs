//! Planner processes that plan on the world model (feature `client`): [`MirrorPlanner`] keeps
//! its own copy of the server's episode, rebuilt from the episode header
//! (`rulesim_world::episode`), checks every snapshot against it bit for bit, decides with an
//! in-process planner (MCTS, or any `rulesim_world::Planner` such as MOBIL or an action
//! script) and advances the copy with its own action. So the planner sees exactly what the
//! in-process planner sees, and an episode over IPC gives the same actions and digests. When it
//! cannot go on (a diverged copy, a planner error, a script that ran out) it gives up with the
//! reason through the wire (`ACTION_GIVE_UP`), and the episode ends `aborted` with it.

use rulesim_client::Planner;
use rulesim_schemas::wire::{Action, EpisodeEnd, EpisodeHeader, Snapshot};
use rulesim_schemas::{EgoAction, MacroAction};
use rulesim_world::Planner as WorldPlanner;
use rulesim_world::World;
use rulesim_world::episode::{HeaderEpisode, episode_of_header, snapshot_mismatch};

use crate::{MctsConfig, MctsPlanner, VariantDef};

/// Makes the in-process planner of an episode from its rebuilt copy.
pub type Factory = Box<dyn FnMut(&HeaderEpisode) -> Result<Box<dyn WorldPlanner>, String>>;

/// A planner process deciding on its own copy of the world.
pub struct MirrorPlanner {
    name: String,
    iterations: u32,
    make: Factory,
    world: Option<World>,
    planner: Option<Box<dyn WorldPlanner>>,
}

impl MirrorPlanner {
    /// A planner process named `name` (reported in results), whose decisions took `iterations`
    /// search iterations each (0: it does not search), with the planner `make` builds for
    /// every episode.
    pub fn new(name: impl Into<String>, iterations: u32, make: Factory) -> Self {
        Self {
            name: name.into(),
            iterations,
            make,
            world: None,
            planner: None,
        }
    }

    /// The MCTS planner of a variant and configuration (checked by the caller; the variant's
    /// rules against each episode's rule set when its header arrives).
    pub fn mcts(cfg: MctsConfig, variant: VariantDef) -> Self {
        let name = format!("mcts:{}:{}", variant.name, cfg.iterations);
        let iterations = cfg.iterations;
        Self::new(
            name,
            iterations,
            Box::new(move |copy: &HeaderEpisode| {
                MctsPlanner::new(
                    cfg.clone(),
                    &variant,
                    copy.rules.clone(),
                    copy.episode.goal().clone(),
                )
                .map(|p| Box::new(p) as Box<dyn WorldPlanner>)
                .map_err(|e| e.to_string())
            }),
        )
    }
}

impl Planner for MirrorPlanner {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn begin(&mut self, h: &EpisodeHeader) -> Result<(), String> {
        let copy = episode_of_header(h).map_err(|e| e.to_string())?;
        self.planner = Some((self.make)(&copy)?);
        self.world = Some(copy.episode.world().clone());
        Ok(())
    }

    fn act(&mut self, s: &Snapshot) -> EgoAction {
        self.try_act(s)
            .unwrap_or(EgoAction::Macro(MacroAction::KeepAccel0))
    }

    fn try_act(&mut self, s: &Snapshot) -> Result<EgoAction, String> {
        let (Some(w), Some(p)) = (self.world.as_mut(), self.planner.as_mut()) else {
            return Err("no episode header was received".into());
        };
        if let Some(m) = snapshot_mismatch(w, s) {
            return Err(format!(
                "the planner's world diverged from the server's: {m}"
            ));
        }
        let a = p.decide(w, s.planner_seed).map_err(|e| e.to_string())?;
        w.step(&a).map_err(|e| e.to_string())?;
        Ok(a)
    }

    fn act_wire(&mut self, s: &Snapshot) -> Action {
        match self.try_act(s) {
            Ok(a) => {
                let mut wire = Action::new(s.episode_id, s.tick, a);
                wire.iterations = self.iterations;
                wire
            }
            Err(why) => Action::give_up(s.episode_id, s.tick, &why),
        }
    }

    fn end(&mut self, _: &EpisodeEnd) {
        self.world = None;
        self.planner = None;
    }
}

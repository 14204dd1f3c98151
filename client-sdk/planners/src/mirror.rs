//! The planner process on the world model: [`MirrorPlanner`] keeps its own copy of the
//! server's episode, rebuilt from the episode header (`rulesim_world::episode`), checks every
//! snapshot against it bit for bit, decides with an in-process policy (MCTS, IDM, MOBIL, an
//! action script: any `rulesim_world::Policy`) and advances the copy with its own action. So
//! the planner sees exactly what the in-process policy sees, and an episode over IPC gives the
//! same actions and digests. When it cannot go on (a diverged copy, a policy error, a script
//! that ran out) it gives up with the reason through the wire (`ACTION_GIVE_UP`), and the
//! episode ends `aborted` with it.

use rulesim_client::Planner;
use rulesim_schemas::wire::{EpisodeEnd, EpisodeHeader, Snapshot};
use rulesim_schemas::{EgoAction, MacroAction};
use rulesim_world::episode::{HeaderEpisode, episode_of_header, snapshot_mismatch};
use rulesim_world::{Policy, World};

/// Makes the in-process policy of an episode from its rebuilt copy.
pub type Factory = Box<dyn FnMut(&HeaderEpisode) -> Result<Box<dyn Policy>, String>>;

/// A planner process deciding on its own copy of the world.
pub struct MirrorPlanner {
    name: String,
    make: Factory,
    world: Option<World>,
    policy: Option<Box<dyn Policy>>,
}

impl MirrorPlanner {
    /// A planner process named `name` (reported in results), with the policy `make` builds
    /// for every episode.
    pub fn new(name: impl Into<String>, make: Factory) -> Self {
        Self {
            name: name.into(),
            make,
            world: None,
            policy: None,
        }
    }
}

impl Planner for MirrorPlanner {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn begin(&mut self, h: &EpisodeHeader) -> Result<(), String> {
        let copy = episode_of_header(h).map_err(|e| e.to_string())?;
        self.policy = Some((self.make)(&copy)?);
        self.world = Some(copy.episode.world().clone());
        Ok(())
    }

    fn act(&mut self, s: &Snapshot) -> EgoAction {
        self.try_act(s)
            .unwrap_or(EgoAction::Macro(MacroAction::KeepAccel0))
    }

    fn try_act(&mut self, s: &Snapshot) -> Result<EgoAction, String> {
        let (Some(w), Some(p)) = (self.world.as_mut(), self.policy.as_mut()) else {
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

    fn end(&mut self, _: &EpisodeEnd) {
        self.world = None;
        self.policy = None;
    }

    /// The budget of the policy the last header made (the one the in-process runner reads).
    fn search_iterations(&self) -> Option<u32> {
        self.policy.as_ref()?.iterations_per_decision()
    }
}

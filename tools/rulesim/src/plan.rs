//! `rulesim plan`: a planner process attached to a server through `rulesim-client`.
//!
//! `idm` and `constant` send exactly the actions of the in-process `IdmPlanner` and
//! `ConstantPlanner` (`gap_keeping`, `keep_0`), so an episode over IPC gives the same digests
//! as in-process. `--fault` (hidden, for the end-to-end tests) injects one fault in the first
//! episode: `nan@T`, `unknown@T`, `wrong-tick@T`, `wrong-episode@T`, `stall@T:MS`, `abort@T`.

use std::io::Write;
use std::time::Duration;

use anyhow::{Result, anyhow, bail};
use rulesim_client::{Attachment, ClientOptions, Planner, Stop};
use rulesim_schemas::wire::{ACTION_MACRO, ACTION_RAW, Action, Snapshot};
use rulesim_schemas::{EgoAction, MacroAction};

/// The planners `rulesim plan` offers.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum WirePlannerKind {
    /// Gap keeping with IDM at 14 m/s (macro action `gap_keeping`).
    Idm,
    /// Keep the current speed and lane (macro action `keep_0`).
    Constant,
}

/// The fixed-action planners of `rulesim plan`.
pub struct FixedPlanner {
    name: &'static str,
    action: MacroAction,
}

impl FixedPlanner {
    /// The planner of a kind.
    pub fn new(kind: WirePlannerKind) -> Self {
        match kind {
            WirePlannerKind::Idm => Self {
                name: "idm",
                action: MacroAction::GapKeeping,
            },
            WirePlannerKind::Constant => Self {
                name: "constant",
                action: MacroAction::KeepAccel0,
            },
        }
    }
}

impl Planner for FixedPlanner {
    fn name(&self) -> String {
        self.name.into()
    }
    fn act(&mut self, _: &Snapshot) -> EgoAction {
        EgoAction::Macro(self.action)
    }
}

/// One injected fault.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fault {
    /// Raw control with a NaN acceleration.
    Nan(u64),
    /// Macro primitive index 99.
    Unknown(u64),
    /// Answers for the previous tick.
    WrongTick(u64),
    /// Answers for another episode.
    WrongEpisode(u64),
    /// Sleeps this many ms before answering.
    Stall(u64, u64),
    /// Aborts the process (no cleanup).
    Abort(u64),
}

impl std::str::FromStr for Fault {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        let (kind, rest) = s
            .split_once('@')
            .ok_or_else(|| anyhow!("--fault '{s}': expected KIND@TICK"))?;
        let (tick, ms) = match rest.split_once(':') {
            Some((t, m)) => (t, Some(m)),
            None => (rest, None),
        };
        let tick: u64 = tick
            .parse()
            .map_err(|_| anyhow!("--fault '{s}': '{tick}' is not a tick"))?;
        Ok(match (kind, ms) {
            ("nan", None) => Fault::Nan(tick),
            ("unknown", None) => Fault::Unknown(tick),
            ("wrong-tick", None) => Fault::WrongTick(tick),
            ("wrong-episode", None) => Fault::WrongEpisode(tick),
            ("abort", None) => Fault::Abort(tick),
            ("stall", Some(ms)) => Fault::Stall(
                tick,
                ms.parse()
                    .map_err(|_| anyhow!("--fault '{s}': '{ms}' is not a duration in ms"))?,
            ),
            _ => bail!(
                "--fault '{s}': expected nan@T, unknown@T, wrong-tick@T, wrong-episode@T, stall@T:MS or abort@T"
            ),
        })
    }
}

/// A planner with one fault in its first episode.
struct Faulty {
    inner: FixedPlanner,
    fault: Fault,
    fired: bool,
}

impl Planner for Faulty {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn act(&mut self, s: &Snapshot) -> EgoAction {
        self.inner.act(s)
    }
    fn act_wire(&mut self, s: &Snapshot) -> Action {
        let mut a = Action::new(s.episode_id, s.tick, self.inner.act(s));
        let at = match self.fault {
            Fault::Nan(t)
            | Fault::Unknown(t)
            | Fault::WrongTick(t)
            | Fault::WrongEpisode(t)
            | Fault::Stall(t, _)
            | Fault::Abort(t) => t,
        };
        if self.fired || s.tick != at {
            return a;
        }
        self.fired = true;
        let _ = writeln!(
            std::io::stderr(),
            "fault {:?} at tick {} of episode {}",
            self.fault,
            s.tick,
            s.episode_id
        );
        match self.fault {
            Fault::Nan(_) => {
                a.kind = ACTION_RAW;
                a.accel = f64::NAN;
                a.steer = 0.0;
            }
            Fault::Unknown(_) => {
                a.kind = ACTION_MACRO;
                a.macro_action = 99;
            }
            Fault::WrongTick(_) => a.tick = s.tick.wrapping_sub(1),
            Fault::WrongEpisode(_) => a.episode_id = s.episode_id + 1000,
            Fault::Stall(_, ms) => std::thread::sleep(Duration::from_millis(ms)),
            Fault::Abort(_) => std::process::abort(),
        }
        a
    }
}

/// Attaches and plans until the server shuts down (or `episodes` episodes ended).
pub fn command(
    instance: &str,
    kind: WirePlannerKind,
    episodes: Option<u64>,
    attach_timeout_ms: u64,
    server_timeout_ms: u64,
    fault: Option<Fault>,
) -> Result<()> {
    let _span = tracing::info_span!("plan", instance).entered();
    let mut opts = ClientOptions::new(instance);
    opts.attach_timeout = Duration::from_millis(attach_timeout_ms);
    opts.server_timeout = Duration::from_millis(server_timeout_ms);
    let mut att = Attachment::attach(&opts)?;
    tracing::info!("attached");
    let inner = FixedPlanner::new(kind);
    let summary = match fault {
        Some(fault) => att.run_episodes(
            &mut Faulty {
                inner,
                fault,
                fired: false,
            },
            episodes,
        )?,
        None => att.run_episodes(&mut { inner }, episodes)?,
    };
    tracing::info!(?summary, "planner done");
    if summary.stop == Stop::Signal {
        tracing::info!("stopped by a signal");
    }
    Ok(())
}

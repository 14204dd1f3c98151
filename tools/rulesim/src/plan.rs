//! `rulesim plan`: a planner process attached to a server through `rulesim-client`.
//!
//! Every planner decides on its own copy of the world with the in-process policy of its
//! description (`rulesim_planners::planner_process`), so an episode over IPC gives the same
//! digests as in-process, and gives up with a reason when it cannot go on (a script that ran
//! out). `--fault` (hidden, for the end-to-end tests) injects one fault in the first episode:
//! `nan@T`, `unknown@T`, `wrong-tick@T`, `wrong-episode@T`, `stall@T:MS`, `abort@T`.

use std::io::Write;
use std::time::Duration;

use anyhow::{Result, anyhow, bail};
use rulesim_client::{Attachment, ClientOptions, Planner, Stop};
use rulesim_planners::MirrorPlanner;
use rulesim_schemas::EgoAction;
use rulesim_schemas::wire::{
    ACTION_MACRO, ACTION_RAW, Action, EpisodeEnd, EpisodeHeader, Snapshot,
};

use crate::planner::PlannerArgs;

/// `rulesim plan`.
#[derive(clap::Args)]
pub struct Args {
    /// Instance name of the server.
    #[arg(long)]
    instance: String,
    /// The planner: idm, constant, mobil, script:PATH or mcts (with the MCTS options).
    #[command(flatten)]
    planner: PlannerArgs,
    /// The planner's whole description, as `rulesim run` and batch workers pass it to the
    /// planner processes they start (`rulesim_planners::plan_args`: JSON of the typed
    /// description), instead of --planner and the MCTS options.
    #[arg(long, hide = true, conflicts_with = "planner")]
    spec: Option<String>,
    /// Exit after this many episodes.
    #[arg(long)]
    episodes: Option<u64>,
    /// How long to wait for the server to appear (ms).
    #[arg(long, default_value_t = 10_000)]
    attach_timeout_ms: u64,
    /// How long the server may be gone before the planner exits with an error (ms).
    #[arg(long, default_value_t = 2000)]
    server_timeout_ms: u64,
    /// Inject one fault in the first episode (testing aid): nan@T, unknown@T,
    /// wrong-tick@T, wrong-episode@T, stall@T:MS, abort@T.
    #[arg(long, hide = true)]
    fault: Option<Fault>,
    /// Answer `keep_0` to every snapshot without a world (testing aid: the trivial planner of
    /// `rulesim bench ipc`, which sends snapshots of no episode).
    #[arg(long, hide = true)]
    echo: bool,
}

/// The trivial planner of `rulesim bench ipc`: `keep_0` for every snapshot, no world, no
/// header needed, so a round trip measures the wire alone.
pub struct Echo;

impl Planner for Echo {
    fn name(&self) -> String {
        "echo".into()
    }
    fn act(&mut self, _: &Snapshot) -> EgoAction {
        EgoAction::Macro(rulesim_schemas::MacroAction::KeepAccel0)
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
    inner: MirrorPlanner,
    fault: Fault,
    fired: bool,
}

impl Planner for Faulty {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn begin(&mut self, h: &EpisodeHeader) -> Result<(), String> {
        self.inner.begin(h)
    }
    fn act(&mut self, s: &Snapshot) -> EgoAction {
        self.inner.act(s)
    }
    fn end(&mut self, e: &EpisodeEnd) {
        self.inner.end(e);
    }
    fn act_wire(&mut self, s: &Snapshot) -> Action {
        let mut a = self.inner.act_wire(s);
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

/// Attaches and plans until the server shuts down (or `--episodes` episodes ended).
pub fn command(a: Args) -> Result<()> {
    let spec = match &a.spec {
        Some(json) => rulesim_planners::spec_of_plan_arg(json)?,
        None => a.planner.spec()?,
    };
    // everything the description names is read and checked before attaching
    let inner = rulesim_planners::planner_process(&spec)?;
    let mut opts = ClientOptions::new(&a.instance);
    opts.attach_timeout = Duration::from_millis(a.attach_timeout_ms);
    opts.server_timeout = Duration::from_millis(a.server_timeout_ms);
    let _span =
        tracing::info_span!("plan", instance = a.instance, planner = inner.name()).entered();
    let mut att = Attachment::attach(&opts)?;
    tracing::info!("attached");
    let summary = match a.fault {
        _ if a.echo => att.run_episodes(&mut Echo, a.episodes)?,
        Some(fault) => att.run_episodes(
            &mut Faulty {
                inner,
                fault,
                fired: false,
            },
            a.episodes,
        )?,
        None => att.run_episodes(&mut { inner }, a.episodes)?,
    };
    tracing::info!(?summary, "planner done");
    if summary.stop == Stop::Signal {
        tracing::info!("stopped by a signal");
    }
    Ok(())
}

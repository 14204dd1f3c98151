//! A minimal planner process in Rust: it attaches to a running server, keeps its lane for
//! every snapshot (IDM gap keeping, or braking when the vehicle ahead in its corridor is close)
//! and exits after a number of episodes.
//!
//! ```text
//! rulesim serve --instance demo &
//! cargo run -p rulesim-client --example keep_lane -- demo 1 &
//! rulesim episode --instance demo --scenario scenarios/hand/hand_03_zipper.toml
//! ```
//!
//! Everything a planner needs is here: a type implementing [`Planner`] (a name for results
//! and one action per snapshot) and an [`Attachment`] that runs the session loop. The end-to-end
//! suite runs this file (`tests/tests/sdk_example.rs`).

// a command-line program: its report goes to stderr
#![allow(clippy::print_stderr)]

use std::process::ExitCode;

use rulesim_client::{Attachment, ClientError, ClientOptions, Planner, RunSummary};
use rulesim_schemas::wire::Snapshot;
use rulesim_schemas::{EgoAction, MacroAction};

/// Below this gap to the vehicle in front (m) the planner brakes instead of gap keeping.
pub const BRAKE_GAP_M: f64 = 5.0;

/// Keeps its lane: IDM gap keeping, hard braking when the bumper-to-bumper gap to the nearest
/// vehicle ahead in the ego's corridor is below [`BRAKE_GAP_M`].
#[derive(Debug, Default)]
pub struct KeepLane {
    /// Snapshots answered with a brake.
    pub brakes: u64,
}

impl Planner for KeepLane {
    fn name(&self) -> String {
        "keep-lane-example".into()
    }

    fn act(&mut self, s: &Snapshot) -> EgoAction {
        if gap_ahead(s).is_some_and(|g| g < BRAKE_GAP_M) {
            self.brakes += 1;
            EgoAction::Macro(MacroAction::KeepDecel8)
        } else {
            EgoAction::Macro(MacroAction::GapKeeping)
        }
    }
}

/// The bumper-to-bumper gap (m) to the nearest vehicle ahead in the ego's corridor (the
/// agents' `s` are arc lengths along their own corridors), if there is one.
pub fn gap_ahead(s: &Snapshot) -> Option<f64> {
    let ego = &s.ego;
    s.others()
        .iter()
        .filter(|o| o.corridor == ego.corridor && o.s > ego.s)
        .map(|o| o.s - ego.s - (o.length + ego.length) / 2.0)
        .min_by(f64::total_cmp)
}

/// Attaches with `opts` and plans `episodes` episodes (or until the server shuts down).
pub fn plan(opts: &ClientOptions, episodes: u64) -> Result<RunSummary, ClientError> {
    let mut attachment = Attachment::attach(opts)?;
    attachment.run_episodes(&mut KeepLane::default(), Some(episodes))
}

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let (Some(instance), episodes) = (args.next(), args.next()) else {
        eprintln!("usage: keep_lane INSTANCE [EPISODES]");
        return ExitCode::from(2);
    };
    let Ok(episodes) = episodes.as_deref().unwrap_or("1").parse::<u64>() else {
        eprintln!("keep_lane: EPISODES must be a whole number");
        return ExitCode::from(2);
    };
    match plan(&ClientOptions::new(instance), episodes) {
        Ok(summary) => {
            eprintln!(
                "keep_lane: {} episodes, {} steps",
                summary.episodes, summary.steps
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("keep_lane: {e}");
            ExitCode::FAILURE
        }
    }
}

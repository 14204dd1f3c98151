//! `rulesim episode`: one episode on a running server with whatever planner is attached, or
//! (`--cancel`) cancel the episode it is running.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result};
use rulesim_client::ControlClient;
use rulesim_eval::request_episode;
use rulesim_schemas::wire::{ControlReply, ControlRequest, EpisodeRequest};

use crate::out;
use crate::rule_args::EpisodeArgs;

/// `rulesim episode`.
#[derive(clap::Args)]
pub struct Args {
    /// Instance name of the server.
    #[arg(long)]
    instance: String,
    /// The scenario file.
    #[arg(long, required_unless_present = "cancel")]
    scenario: Option<PathBuf>,
    /// Cancel the episode the server is running (it ends `aborted` with the reason
    /// `cancelled`, its recording kept) instead of starting one.
    #[arg(long, conflicts_with_all = ["scenario", "record", "rules", "no_rules"])]
    cancel: bool,
    /// Episode seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Another agent of the scenario as the ego (it must enter at tick 0).
    #[arg(long)]
    ego: Option<u32>,
    /// Episode time limit in seconds (default: the scenario's).
    #[arg(long)]
    time_limit_s: Option<f64>,
    /// The server writes a recording here.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Per-step planner timeout for this episode (ms; default: the server's).
    #[arg(long)]
    step_timeout_ms: Option<u32>,
    /// How long the server waits for a planner to attach (ms; default: the server's).
    #[arg(long)]
    attach_timeout_ms: Option<u32>,
    /// The server's rule set and the behaviour defaults.
    #[command(flatten)]
    episode: EpisodeArgs,
    /// How long to wait for the result (s).
    #[arg(long, default_value_t = 300)]
    timeout_s: u64,
    /// Print the result as one JSON object.
    #[arg(long)]
    json: bool,
}

fn absolute(p: &Path) -> Result<String> {
    let abs = if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir()
            .context("cannot read the current directory")?
            .join(p)
    };
    Ok(abs.display().to_string())
}

pub fn command(a: Args) -> Result<()> {
    // a bad rule set is reported here, with its positions, before the server sees it
    let rules = &a.episode.rules;
    if rules.rules.is_some() || rules.no_rules {
        rules.book()?;
    }
    let client = ControlClient::connect(&a.instance, None, Duration::from_secs(5))?;
    if a.cancel {
        return match client.request(&ControlRequest::Cancel, Duration::from_secs(10))? {
            ControlReply::Cancelled(id) => out(&format!("cancelling episode {id}")),
            ControlReply::Refused(why) => anyhow::bail!("{why}"),
            other => anyhow::bail!("unexpected reply to a cancel request: {other:?}"),
        };
    }
    let Some(scenario) = &a.scenario else {
        anyhow::bail!("--scenario is needed to start an episode");
    };
    // the server may run elsewhere: send absolute paths, print the recording path as given
    let req = EpisodeRequest {
        scenario: absolute(scenario)?,
        seed: a.seed,
        ego: a.ego,
        time_limit_s: a.time_limit_s,
        step_timeout_ms: a.step_timeout_ms,
        attach_timeout_ms: a.attach_timeout_ms,
        record: a.record.as_deref().map(absolute).transpose()?,
        rules: rules.server_path()?,
        no_rules: rules.no_rules,
        behavior: a.episode.behavior.clone(),
    };
    let mut r = request_episode(&client, &req, Duration::from_secs(a.timeout_s))?;
    if r.recording.is_some() {
        r.recording = a.record.map(|p| p.display().to_string());
    }
    out(&if a.json {
        serde_json::to_string(&r)?
    } else {
        crate::run::summary(&r)
    })
}

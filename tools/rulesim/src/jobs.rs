//! `rulesim evald` (the evaluation daemon, `rulesim_eval::daemon`) and `rulesim jobs` (its
//! client: submit, list, status, wait, cancel, report), over the daemon's control service.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use rulesim_client::{ClientError, ControlClient};
use rulesim_eval::daemon::{DaemonOptions, run};
use rulesim_schemas::wire::{ControlReply, ControlRequest, JobInfo, JobSubmission};

use crate::out;

/// `rulesim evald`.
#[derive(clap::Args)]
pub struct EvaldArgs {
    /// The instance name `rulesim jobs --daemon NAME` finds it by.
    #[arg(long)]
    instance: String,
    /// The data folder: its jobs (inputs, rows, reports, states) and its lock.
    #[arg(long)]
    data_dir: PathBuf,
    /// Server/planner pairs shared by the jobs (default: the number of cores).
    #[arg(long)]
    workers: Option<usize>,
}

/// `rulesim evald`: runs until `rulesim shutdown --instance NAME` or SIGTERM.
pub fn evald(a: EvaldArgs) -> Result<()> {
    let opts = DaemonOptions {
        instance: a.instance,
        prefix: None,
        data_dir: a.data_dir,
        workers: a.workers.unwrap_or_else(crate::progress::cores),
        exe: std::env::current_exe().context("cannot locate the rulesim binary")?,
    };
    Ok(run(&opts)?)
}

/// `rulesim jobs`.
#[derive(clap::Args)]
pub struct JobsArgs {
    #[command(subcommand)]
    command: JobsCommand,
    /// The daemon's instance name (`rulesim evald --instance NAME`).
    #[arg(long, global = true, default_value = "evald")]
    daemon: String,
    /// Print JSON (one job object, or an array for `list`).
    #[arg(long, global = true)]
    json: bool,
}

#[derive(clap::Subcommand)]
enum JobsCommand {
    /// Queue a grid (checked and copied now: later edits do not change the job); prints its id.
    Submit {
        /// The grid file (format "rulesim-grid").
        grid: PathBuf,
        /// Override one MCTS parameter of every MCTS planner (as `rulesim batch --set`).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Add the MCTS variants of this file (as `rulesim batch --variants`).
        #[arg(long = "variants", value_name = "FILE")]
        variants: Vec<PathBuf>,
        /// Search threads of each MCTS planner process.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=256))]
        threads: u32,
        /// Run the slice INDEX/COUNT of the grid (several daemons on shards of one grid; merge
        /// their rows with `rulesim report`).
        #[arg(long)]
        shard: Option<String>,
    },
    /// Every job, oldest first.
    List,
    /// One job: state, episodes done of all, rate, ETA, where its results are.
    Status {
        /// The job's id.
        id: u64,
    },
    /// Wait until a job is done, cancelled or failed; fails unless it is done.
    Wait {
        /// The job's id.
        id: u64,
        /// Give up after this many seconds (default: never).
        #[arg(long)]
        timeout_s: Option<u64>,
    },
    /// Cancel a queued or running job (its running episodes are cancelled, its rows kept).
    Cancel {
        /// The job's id.
        id: u64,
    },
    /// Print a finished job's report (Markdown; its figure is beside it).
    Report {
        /// The job's id.
        id: u64,
    },
}

const REPLY: Duration = Duration::from_secs(30);

pub fn jobs(a: JobsArgs) -> Result<()> {
    let client = match ControlClient::connect(&a.daemon, None, Duration::from_secs(2)) {
        Ok(c) => c,
        Err(ClientError::NoServer { .. }) => bail!(
            "no evaluation daemon '{}' is running (start one: rulesim evald --instance {} --data-dir DIR)",
            a.daemon,
            a.daemon
        ),
        Err(e) => return Err(e.into()),
    };
    let ask = |req: ControlRequest| -> Result<ControlReply> {
        match client.request(&req, REPLY)? {
            ControlReply::Refused(why) => bail!("{why}"),
            r => Ok(r),
        }
    };
    let job = |req: ControlRequest| -> Result<JobInfo> {
        match ask(req)? {
            ControlReply::Job(j) => Ok(j),
            other => bail!("unexpected reply from the daemon: {other:?}"),
        }
    };
    let show = |j: &JobInfo| -> Result<()> {
        if a.json {
            out(&serde_json::to_string(j)?)
        } else {
            out(&line(j))
        }
    };
    match a.command {
        JobsCommand::Submit {
            grid,
            sets,
            variants,
            threads,
            shard,
        } => {
            let cwd = std::env::current_dir().context("cannot read the working folder")?;
            let j = job(ControlRequest::SubmitJob(JobSubmission {
                grid: grid.display().to_string(),
                cwd: cwd.display().to_string(),
                sets,
                variants: variants.iter().map(|v| v.display().to_string()).collect(),
                threads,
                shard,
            }))?;
            if a.json {
                show(&j)
            } else {
                out(&j.id.to_string())
            }
        }
        JobsCommand::List => {
            let ControlReply::Jobs(js) = ask(ControlRequest::ListJobs)? else {
                bail!("unexpected reply from the daemon");
            };
            if a.json {
                return out(&serde_json::to_string(&js)?);
            }
            if js.is_empty() {
                return out("no jobs");
            }
            for j in &js {
                out(&line(j))?;
            }
            Ok(())
        }
        JobsCommand::Status { id } => show(&job(ControlRequest::JobStatus(id))?),
        JobsCommand::Cancel { id } => show(&job(ControlRequest::CancelJob(id))?),
        JobsCommand::Wait { id, timeout_s } => {
            let deadline = timeout_s.map(|s| std::time::Instant::now() + Duration::from_secs(s));
            let j = loop {
                let j = job(ControlRequest::JobStatus(id))?;
                if j.state.is_final() {
                    break j;
                }
                if deadline.is_some_and(|d| std::time::Instant::now() >= d) {
                    show(&j)?;
                    bail!(
                        "job {id} is still {} after {}s",
                        j.state.name(),
                        timeout_s.unwrap_or(0)
                    );
                }
                std::thread::sleep(Duration::from_millis(500));
            };
            show(&j)?;
            if j.state != rulesim_schemas::wire::JobState::Done {
                bail!("job {id} ended {}", j.state.name());
            }
            Ok(())
        }
        JobsCommand::Report { id } => {
            let j = job(ControlRequest::JobStatus(id))?;
            let Some(report) = &j.report else {
                bail!("job {id} has no report yet ({})", j.state.name());
            };
            if a.json {
                return show(&j);
            }
            let text =
                std::fs::read_to_string(report).with_context(|| format!("cannot read {report}"))?;
            out(text.trim_end())
        }
    }
}

/// One line of a job for people.
fn line(j: &JobInfo) -> String {
    let mut s = format!(
        "job {}: {}, {}/{} episodes ({} failed)",
        j.id,
        j.state.name(),
        j.done,
        j.episodes,
        j.failed
    );
    if let Some(r) = j.rate_per_min {
        s += &format!(", {r:.1}/min");
    }
    if let Some(e) = j.eta_s {
        s += &format!(", ETA {}", crate::progress::hms(e));
    }
    s += &format!("; {} -> {}", j.grid, j.results);
    if let Some(r) = &j.report {
        s += &format!(", report {r}");
    }
    if let Some(e) = &j.error {
        s += &format!("; error: {e}");
    }
    s
}

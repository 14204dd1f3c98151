//! `rulesim`: the one command line of rulesim.
//!
//! Owns: argument parsing (one module per subcommand, each with its clap `Args`), printing
//! results, and wiring the library crates together: `serve` (the simulator server of an
//! instance), `plan` (a planner process attached to it, with the MCTS planner process itself),
//! `episode` / `status` / `shutdown` (control requests to a running server), `run` (episodes of
//! a scenario file or folder: over IPC with a spawned server and planner, or `--in-process`),
//! `replay` (re-simulate a recording, optionally drawn), `rules check`, `variants` (the MCTS
//! variants there are, for the Python environment), `batch` and `experiment` (grids of
//! episodes), `report`, `scenarios record|build`, and `bench`. The binary
//! re-executes itself (`std::env::current_exe`) for the server and planner roles.
//!
//! May depend on: every rulesim crate.
// a command line reads the clock: process timeouts, benchmarks
#![allow(clippy::disallowed_types, clippy::disallowed_methods)]

mod batch;
mod bench;
mod coverage;
mod episode;
mod experiment;
mod jobs;
mod map;
mod plan;
mod planner;
mod progress;
mod replay;
mod report;
mod rule_args;
mod rules;
mod run;
mod scenarios;
mod serve;
mod shutdown;
mod status;
mod study;
mod variants;

use std::io::Write;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "rulesim",
    version,
    about = "Deterministic traffic simulation with LTLf rule monitors"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run one episode of a scenario.
    Run(run::Args),
    /// Run the simulator server of an instance until `rulesim shutdown` or SIGTERM.
    Serve(serve::Args),
    /// Attach a planner process to a server and plan until the server shuts down.
    Plan(plan::Args),
    /// Ask a running server for one episode with whatever planner is attached.
    Episode(episode::Args),
    /// Print the status of a running server.
    Status(status::Args),
    /// Stop a running server cleanly.
    Shutdown(shutdown::Args),
    /// Re-simulate a recording and check every tick's digest.
    Replay(replay::Args),
    /// Summarise batch result files (CSV or Parquet shards) as report.md and report.svg.
    Report(report::Args),
    /// The paper's experiment: six variants x 200/500/1000 iterations on the bundled scenarios,
    /// then the report and viewer files, under results/experiment/ (resumable).
    Experiment(experiment::Args),
    /// Run a grid of scenario sets x variants x iteration budgets x seeds (resumable).
    Batch(batch::Args),
    /// Rule set tools.
    Rules(rules::Args),
    /// Compare rule sets: one grid planned once per rule set, every episode evaluated with one
    /// set, a side-by-side report (study.md, study.svg) under results/study/ (resumable).
    Study(study::Args),
    /// Synthetic recordings (INTERACTION track format) and scenarios built from recordings.
    Scenarios(scenarios::Args),
    /// Quick benchmarks (the criterion suites are the reference).
    Bench(bench::Args),
    /// Maps: import Lanelet2, OpenDRIVE and CommonRoad maps (the importers' table) to rulesim
    /// maps; export rulesim maps as Lanelet2.
    Map(map::Args),
    /// The MCTS variants (bundled and of --variants files), checked against a rule set.
    Variants(variants::Args),
    /// Run the evaluation daemon: it takes grids as jobs and runs them on its worker pool,
    /// keeping everything in its data folder (resumes after any crash).
    Evald(jobs::EvaldArgs),
    /// Evaluation jobs of a running daemon: submit, list, status, wait, cancel, report.
    Jobs(jobs::JobsArgs),
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("RULESIM_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .init();
    // iceoryx2 logs to stderr on its own; only its errors belong there
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    match dispatch(Cli::parse().command) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn dispatch(command: Command) -> Result<()> {
    match command {
        Command::Run(a) => run::command(a),
        Command::Serve(a) => serve::command(a),
        Command::Plan(a) => plan::command(a),
        Command::Episode(a) => episode::command(a),
        Command::Status(a) => status::command(a),
        Command::Shutdown(a) => shutdown::command(a),
        Command::Replay(a) => replay::command(a),
        Command::Report(a) => report::command(a),
        Command::Experiment(a) => experiment::command(a),
        Command::Batch(a) => batch::command(a),
        Command::Rules(a) => rules::command(a),
        Command::Study(a) => study::command(a),
        Command::Scenarios(a) => scenarios::command(a),
        Command::Bench(a) => bench::command(a),
        Command::Map(a) => map::command(a),
        Command::Variants(a) => variants::command(a),
        Command::Evald(a) => jobs::evald(a),
        Command::Jobs(a) => jobs::jobs(a),
    }
}

/// Prints one line to stdout (the CLI's only output channel for results).
pub fn out(line: &str) -> Result<()> {
    let mut o = std::io::stdout().lock();
    writeln!(o, "{line}")?;
    o.flush()?;
    Ok(())
}

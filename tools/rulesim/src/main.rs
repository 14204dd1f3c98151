//! `rulesim`: the one command line of rulesim.
//!
//! Owns: argument parsing, file reading and writing (scenarios, maps, recordings, JSON
//! results), and wiring the library crates together. This commands run in-process:
//! `run` (one episode), `replay` (re-simulate a recording and check every digest) and
//! `bench world` (world steps per second on a dense merge).
//!
//! May depend on: every rulesim crate.

mod bench;
mod replay;
mod run;

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};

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
    Run {
        /// The scenario file, or a folder: then every `*.toml` in it runs in turn.
        #[arg(long)]
        scenario: PathBuf,
        /// Episode seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// The ego's planner.
        #[arg(long, value_enum, default_value_t = PlannerKind::Idm)]
        planner: PlannerKind,
        /// Write a recording here (a folder when --scenario is a folder).
        #[arg(long)]
        record: Option<PathBuf>,
        /// Write every vehicle's state at every tick as CSV here.
        #[arg(long)]
        trace_csv: Option<PathBuf>,
        /// Print the result as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Re-simulate a recording and check every tick's digest.
    Replay {
        /// The recording file.
        path: PathBuf,
        /// Print the result as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Quick benchmarks (the criterion suites are the reference).
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
}

#[derive(Subcommand)]
enum BenchCommand {
    /// World steps per second on a dense merge.
    World {
        /// Number of vehicles.
        #[arg(long, default_value_t = 20)]
        vehicles: usize,
        /// Number of world steps to time.
        #[arg(long, default_value_t = 20_000)]
        steps: u64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

/// The in-process planners.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum PlannerKind {
    /// Gap keeping with IDM at 14 m/s.
    Idm,
    /// Keep the current speed and lane.
    Constant,
    /// Drive like the other agents: MOBIL lane changes, IDM gap keeping at 14 m/s.
    Mobil,
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("RULESIM_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .init();
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let _ = writeln!(std::io::stderr(), "error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn dispatch(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run {
            scenario,
            seed,
            planner,
            record,
            trace_csv,
            json,
        } => run::command(
            &scenario,
            seed,
            planner,
            record.as_deref(),
            trace_csv.as_deref(),
            json,
        ),
        Command::Replay { path, json } => replay::command(&path, json),
        Command::Bench {
            what:
                BenchCommand::World {
                    vehicles,
                    steps,
                    json,
                },
        } => bench::world(vehicles, steps, json),
    }
}

/// Prints one line to stdout (the CLI's only output channel for results).
pub fn out(line: &str) -> Result<()> {
    let mut o = std::io::stdout().lock();
    writeln!(o, "{line}")?;
    o.flush()?;
    Ok(())
}

//! `rulesim`: the one command line of rulesim.
//!
//! Owns: argument parsing, file reading and writing (scenarios, maps, recordings, JSON
//! results), and wiring the library crates together. Commands: `run` (one episode, or a
//! folder of scenarios, with the LTL evaluators of a rule set), `replay` (re-simulate a
//! recording and check every digest and violation), `rules check` (validate a rule set) and
//! `bench world` (world steps per second on a dense merge).
//!
//! May depend on: every rulesim crate.

mod bench;
mod load;
mod record;
mod replay;
mod rules;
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
        /// The ego's planner: idm, constant, mobil, mcts, or script:PATH (an action script).
        #[arg(long, default_value = "idm")]
        planner: PlannerArg,
        #[command(flatten)]
        mcts: MctsArgs,
        /// The rule set the LTL evaluators use (default: the bundled merge rules).
        #[arg(long)]
        rules: Option<PathBuf>,
        /// Run without LTL evaluators.
        #[arg(long)]
        no_rules: bool,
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
    /// Rule set tools.
    Rules {
        #[command(subcommand)]
        what: RulesCommand,
    },
    /// Quick benchmarks (the criterion suites are the reference).
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
}

#[derive(Subcommand)]
enum RulesCommand {
    /// Validate a rule set file and print each rule's automaton size.
    Check {
        /// The rule set file.
        path: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Time per planning step and iterations/s of an MCTS variant on a dense merge.
    Mcts {
        /// The variant.
        #[arg(long, default_value = "sa-lex-zip-sd")]
        variant: rulesim_mcts::Variant,
        /// Iterations per planning step.
        #[arg(long, default_value_t = 1000)]
        iterations: u32,
        /// Number of vehicles.
        #[arg(long, default_value_t = 15)]
        vehicles: usize,
        /// Number of planning steps to time.
        #[arg(long, default_value_t = 10)]
        decisions: u32,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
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

/// Options of the MCTS planner (`--planner mcts`).
#[derive(clap::Args, Clone, Debug)]
pub struct MctsArgs {
    /// MCTS variant: sa, sa-lex, sa-lex-zip, sa-lex-sd, sa-lex-zip-sd, sa-lex-sd-zip.
    #[arg(long, default_value = "sa-lex-zip-sd")]
    pub variant: rulesim_mcts::Variant,
    /// MCTS iterations per planning step (overrides the config file).
    #[arg(long)]
    pub iterations: Option<u32>,
    /// MCTS config file (TOML, format "rulesim-mcts").
    #[arg(long = "config")]
    pub mcts_config: Option<PathBuf>,
    /// Override one MCTS parameter: --set key=value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

/// A planner named on the command line.
#[derive(Clone, Debug)]
pub enum PlannerArg {
    /// One of the built-in in-process planners.
    Builtin(PlannerKind),
    /// The MCTS planner family (variant and budget from [`MctsArgs`]).
    Mcts,
    /// A scripted ego reading an action script file.
    Script(PathBuf),
}

impl std::str::FromStr for PlannerArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if let Some(path) = s.strip_prefix("script:") {
            if path.is_empty() {
                return Err("script: needs a path, as in script:actions.txt".into());
            }
            return Ok(PlannerArg::Script(PathBuf::from(path)));
        }
        if s == "mcts" {
            return Ok(PlannerArg::Mcts);
        }
        PlannerKind::from_str(s, false)
            .map(PlannerArg::Builtin)
            .map_err(|_| {
                format!("unknown planner '{s}', expected idm, constant, mobil, mcts or script:PATH")
            })
    }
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
            mcts,
            rules,
            no_rules,
            record,
            trace_csv,
            json,
        } => run::command(
            &scenario,
            seed,
            &planner,
            &mcts,
            rules::choose(rules.as_deref(), no_rules)?,
            record.as_deref(),
            trace_csv.as_deref(),
            json,
        ),
        Command::Rules {
            what: RulesCommand::Check { path, json },
        } => rules::check(&path, json),
        Command::Replay { path, json } => replay::command(&path, json),
        Command::Bench {
            what:
                BenchCommand::World {
                    vehicles,
                    steps,
                    json,
                },
        } => bench::world(vehicles, steps, json),
        Command::Bench {
            what:
                BenchCommand::Mcts {
                    variant,
                    iterations,
                    vehicles,
                    decisions,
                    json,
                },
        } => bench::mcts(variant, iterations, vehicles, decisions, json),
    }
}

/// Prints one line to stdout (the CLI's only output channel for results).
pub fn out(line: &str) -> Result<()> {
    let mut o = std::io::stdout().lock();
    writeln!(o, "{line}")?;
    o.flush()?;
    Ok(())
}

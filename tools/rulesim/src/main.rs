//! `rulesim`: the one command line of rulesim.
//!
//! Owns: argument parsing, file reading and writing (scenarios, maps, recordings, JSON
//! results), and wiring the library crates together. Commands: `serve` (the simulator server
//! of an instance), `plan` (a planner process attached to it), `episode` / `status` /
//! `shutdown` (control requests to a running server), `run` (episodes of a scenario file or
//! folder with the LTL evaluators of a rule set: by default over IPC with a spawned server and
//! planner, or `--in-process`), `replay` (re-simulate a recording and check every digest and
//! violation), `rules check` (validate a rule set), `bench world`, `bench mcts` and
//! `bench ipc`. The binary re-executes itself (`std::env::current_exe`) for the server and
//! planner roles.
//!
//! May depend on: every rulesim crate.

mod batch;
mod bench;
mod control;
mod plan;
mod render;
mod replay;
mod report;
mod rows;
mod rules;
mod run;
mod scenarios;

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};
use rulesim_schemas::wire::WaitMode;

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
        /// Run the planner in this process instead of spawning a server and a planner process.
        #[arg(long)]
        in_process: bool,
    },
    /// Run the simulator server of an instance until `rulesim shutdown` or SIGTERM.
    Serve {
        /// Instance name: services are `rulesim/<instance>/...`.
        #[arg(long)]
        instance: String,
        /// How the lock-step loop waits for the planner.
        #[arg(long, value_enum, default_value_t = WaitArg::Spin)]
        wait: WaitArg,
        /// Default per-step planner timeout (ms).
        #[arg(long, default_value_t = 2000)]
        step_timeout_ms: u64,
        /// How long an episode request waits for a planner to attach (ms).
        #[arg(long, default_value_t = 10_000)]
        attach_timeout_ms: u64,
        /// Stop once the parent process is no longer this one (used by `rulesim run`).
        #[arg(long, hide = true)]
        parent_pid: Option<u32>,
    },
    /// Attach a planner process to a server and plan until the server shuts down.
    Plan {
        /// Instance name of the server.
        #[arg(long)]
        instance: String,
        /// The planner: idm, constant or mcts.
        #[arg(long, default_value = "idm")]
        planner: plan::PlanKind,
        #[command(flatten)]
        mcts: MctsArgs,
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
        fault: Option<plan::Fault>,
    },
    /// Ask a running server for one episode with whatever planner is attached.
    Episode {
        /// Instance name of the server.
        #[arg(long)]
        instance: String,
        /// The scenario file.
        #[arg(long)]
        scenario: PathBuf,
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
        /// The rule set the server's LTL evaluators use (default: the bundled merge rules).
        #[arg(long)]
        rules: Option<PathBuf>,
        /// Run without LTL evaluators.
        #[arg(long)]
        no_rules: bool,
        /// How long to wait for the result (s).
        #[arg(long, default_value_t = 300)]
        timeout_s: u64,
        /// Print the result as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Print the status of a running server.
    Status {
        /// Instance name of the server.
        #[arg(long)]
        instance: String,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Stop a running server cleanly.
    Shutdown {
        /// Instance name of the server.
        #[arg(long)]
        instance: String,
    },
    /// Re-simulate a recording and check every tick's digest.
    Replay {
        /// The recording file.
        path: PathBuf,
        /// Print the result as one JSON object.
        #[arg(long)]
        json: bool,
        /// Also draw the episode: OUT.html (animated viewer) or OUT.svg (one frame).
        #[arg(long, value_name = "OUT")]
        render: Option<PathBuf>,
        /// The tick to draw (.svg, default the last) or to open at (.html, default 0).
        #[arg(long, requires = "render")]
        frame: Option<u64>,
    },
    /// Summarise batch result files (CSV or Parquet shards) as report.md and report.svg.
    Report {
        /// Result files (.csv or .parquet); rows are merged by key.
        #[arg(required = true)]
        results: Vec<PathBuf>,
        /// Output folder (default: the folder of the first file).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The paper's experiment: six variants x 200/500/1000 iterations on the bundled scenarios,
    /// then the report and viewer files, under results/experiment/ (resumable).
    Experiment {
        /// Run every bundled scenario instead of the default subset (about 10 minutes).
        #[arg(long)]
        full: bool,
        /// Output folder.
        #[arg(long, default_value = "results/experiment")]
        out: PathBuf,
        /// Parallel server/planner pairs.
        #[arg(long, default_value_t = 2)]
        workers: usize,
    },
    /// Run a grid of scenario sets x variants x iteration budgets x seeds (resumable).
    Batch {
        /// The grid file (TOML, format "rulesim-grid").
        #[arg(long)]
        grid: PathBuf,
        /// Output folder: results*.csv, results*.parquet, recordings/.
        #[arg(long, default_value = "results/batch")]
        out: PathBuf,
        /// Parallel server/planner pairs.
        #[arg(long, default_value_t = 1)]
        workers: usize,
        /// Run the slice INDEX/COUNT of the grid.
        #[arg(long, conflicts_with = "shards")]
        shard: Option<String>,
        /// Run one of COUNT slices, the index from JOB_COMPLETION_INDEX or SLURM_ARRAY_TASK_ID.
        #[arg(long)]
        shards: Option<usize>,
        /// Write a recording per episode under OUT/recordings/.
        #[arg(long)]
        record: bool,
        /// Testing aid: inject this fault (see `plan --fault`) into the first planner process.
        #[arg(long, hide = true)]
        fault_first: Option<String>,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Rule set tools.
    Rules {
        #[command(subcommand)]
        what: RulesCommand,
    },
    /// Synthetic recordings (INTERACTION track format) and scenarios built from recordings.
    Scenarios {
        #[command(subcommand)]
        what: scenarios::ScenariosCommand,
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
    /// Lock-step round trip over iceoryx2 (spin and event waiting) against the same loop
    /// in-process.
    Ipc {
        /// Number of lock-step exchanges per mode.
        #[arg(long, default_value_t = 100_000)]
        steps: u64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

/// `--wait` of `rulesim serve`.
#[derive(Clone, Copy, Debug, ValueEnum)]
enum WaitArg {
    /// Busy polling with `yield_now` (lowest latency).
    Spin,
    /// iceoryx2 events (sleeps while waiting).
    Event,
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
    // iceoryx2 logs to stderr on its own; only its errors belong there
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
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
            in_process,
        } => run::command(
            &scenario,
            seed,
            &planner,
            &mcts,
            run::RulesChoice {
                book: rules::choose(rules.as_deref(), no_rules)?,
                path: rules.clone(),
            },
            record.as_deref(),
            trace_csv.as_deref(),
            json,
            in_process,
        ),
        Command::Rules {
            what: RulesCommand::Check { path, json },
        } => rules::check(&path, json),
        Command::Experiment { full, out, workers } => batch::experiment(full, &out, workers, true),
        Command::Batch {
            grid,
            out: out_dir,
            workers,
            shard,
            shards,
            record,
            fault_first,
            json,
        } => {
            let shard = match (shard, shards) {
                (Some(s), _) => batch::Shard::parse(&s)?,
                (None, Some(n)) => batch::Shard::from_env(Some(n))?,
                (None, None) => batch::Shard::ALL,
            };
            let summary = batch::run(&batch::BatchOptions {
                grid,
                out: out_dir,
                workers,
                shard,
                record,
                fault_first,
                progress: !json,
            })?;
            if json {
                out(&serde_json::to_string(&summary)?)
            } else {
                out(&format!(
                    "{} jobs: {} run now ({} failed), {} done before; results in {} and {}",
                    summary.jobs,
                    summary.ran,
                    summary.failed,
                    summary.skipped,
                    summary.csv,
                    summary.parquet
                ))
            }
        }
        Command::Serve {
            instance,
            wait,
            step_timeout_ms,
            attach_timeout_ms,
            parent_pid,
        } => control::serve(
            &instance,
            match wait {
                WaitArg::Spin => WaitMode::Spin,
                WaitArg::Event => WaitMode::Event,
            },
            step_timeout_ms,
            attach_timeout_ms,
            parent_pid,
        ),
        Command::Plan {
            instance,
            planner,
            mcts,
            episodes,
            attach_timeout_ms,
            server_timeout_ms,
            fault,
        } => plan::command(
            &instance,
            planner,
            &mcts,
            episodes,
            attach_timeout_ms,
            server_timeout_ms,
            fault,
        ),
        Command::Episode {
            instance,
            scenario,
            seed,
            ego,
            time_limit_s,
            record,
            step_timeout_ms,
            attach_timeout_ms,
            timeout_s,
            rules,
            no_rules,
            json,
        } => control::episode(
            &instance,
            &scenario,
            seed,
            ego,
            time_limit_s,
            record.as_deref(),
            step_timeout_ms,
            attach_timeout_ms,
            timeout_s,
            rules.as_deref(),
            no_rules,
            json,
        ),
        Command::Status { instance, json } => control::status(&instance, json),
        Command::Shutdown { instance } => control::shutdown(&instance),
        Command::Replay {
            path,
            json,
            render,
            frame,
        } => replay::command(&path, json, render.as_deref(), frame),
        Command::Scenarios { what } => scenarios::command(what),
        Command::Report { results, out } => report::command(&results, out.as_deref()),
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
        Command::Bench {
            what: BenchCommand::Ipc { steps, json },
        } => bench::ipc(steps, json),
    }
}

/// Prints one line to stdout (the CLI's only output channel for results).
pub fn out(line: &str) -> Result<()> {
    let mut o = std::io::stdout().lock();
    writeln!(o, "{line}")?;
    o.flush()?;
    Ok(())
}

//! `ltlf`: compile LTLf formulas to DFAs, monitor traces and evaluate them offline (the
//! formats are relied on by other tools: the cross-checks against Spot and rtamt in
//! `tests/`; DESIGN.md §4).
//!
//! * `ltlf dfa FORMULA [--format json|dot] [--step SECONDS]`
//! * `ltlf monitor FORMULA --traces FILE [--weight W] [--step SECONDS]`
//! * `ltlf eval FORMULA --traces FILE [--step SECONDS]`
#![allow(clippy::print_stdout, clippy::print_stderr)]

use anyhow::{Context, Result, anyhow, bail};
use clap::{Parser, Subcommand, ValueEnum};
use rulesim_rules::{CompileOptions, Dfa, Evaluator, Formula, Rule, StepSize};
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "ltlf",
    version,
    about = "LTLf -> DFA compiler and rule monitor (Spot syntax)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

/// The formula syntax, for the help of every command.
const SYNTAX: &str = "FORMULA is Spot's infix LTL (! & | xor -> <-> X X[!] F G U R W M) with \
bounded future F[a,b] (strong) G[a,b] (weak), Spot's F[a..b] G[a..b] (weak) F[a..b!] G[a..b!] \
(strong) X[n] X[n!], and past operators Y (previous, false at the first position), Z (weak \
previous, true there: rtamt's prev), O / O[a,b] (once), H / H[a,b] (historically), S (since), \
T (trigger); bounds in steps ([0,15]) or seconds ([0,3s], [0,500ms]: --step converts them, \
exactly)";

#[derive(Subcommand)]
enum Cmd {
    /// Compile FORMULA to a minimal complete DFA and print it.
    #[command(after_help = SYNTAX)]
    Dfa {
        /// The formula (see below).
        formula: String,
        /// Output format.
        #[arg(long, value_enum, default_value_t = Format::Json)]
        format: Format,
        /// The trace step in seconds, for bounds in seconds.
        #[arg(long, allow_negative_numbers = true)]
        step: Option<f64>,
    },
    /// Run the rule monitor of FORMULA over traces (one JSON array of steps per line).
    #[command(after_help = SYNTAX)]
    Monitor {
        /// The formula (see below).
        formula: String,
        /// File with one trace per line: a JSON array of steps, each an object atom -> bool.
        #[arg(long)]
        traces: PathBuf,
        /// Penalty per violation (<= 0).
        #[arg(long, default_value_t = -1.0, allow_negative_numbers = true)]
        weight: f64,
        /// The trace step in seconds, for bounds in seconds.
        #[arg(long, allow_negative_numbers = true)]
        step: Option<f64>,
    },
    /// Evaluate FORMULA offline at every position of traces (the direct semantics, no
    /// automaton): one line {"truth": [...], "holds": bool} per trace.
    #[command(after_help = SYNTAX)]
    Eval {
        /// The formula (see below).
        formula: String,
        /// File with one trace per line: a JSON array of steps, each an object atom -> bool.
        #[arg(long)]
        traces: PathBuf,
        /// The trace step in seconds, for bounds in seconds.
        #[arg(long, allow_negative_numbers = true)]
        step: Option<f64>,
    },
}

/// The compile options with the step given on the command line.
fn options(step: Option<f64>) -> Result<CompileOptions> {
    let options = CompileOptions::default();
    Ok(match step {
        None => options,
        Some(s) => options.with_step(StepSize::from_seconds(s).context("--step")?),
    })
}

#[derive(Clone, Copy, ValueEnum)]
enum Format {
    Json,
    Dot,
}

fn parse_formula(text: &str) -> Result<Formula> {
    Formula::parse(text).with_context(|| format!("cannot parse formula {text:?}"))
}

fn json_str(s: &str) -> String {
    serde_json::to_string(s).expect("strings serialise")
}

fn dfa_json(d: &Dfa) -> String {
    let atoms: Vec<String> = d.atoms().iter().map(|a| json_str(&a.to_string())).collect();
    let list = |v: Vec<u32>| {
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut tr = String::new();
    for q in 0..d.num_states() {
        for l in 0..d.num_letters() {
            if !tr.is_empty() {
                tr.push_str(", ");
            }
            let _ = write!(tr, "[{}, {}, {}]", q, l, d.step(q, l));
        }
    }
    let resets: Vec<String> = d
        .dead_states()
        .iter()
        .map(|&q| format!("[{q}, {}]", d.reset_target(q)))
        .collect();
    format!(
        "{{\"atoms\": [{}], \"states\": {}, \"initial\": {}, \"accepting\": [{}], \"dead\": [{}], \"resets\": [{}], \"safety\": {}, \"transitions\": [{}]}}",
        atoms.join(", "),
        d.num_states(),
        d.initial(),
        list(d.accepting_states()),
        list(d.dead_states()),
        resets.join(", "),
        d.is_safety(),
        tr
    )
}

/// A compact boolean expression for a set of letters (`member[l]` for every letter), by
/// Shannon expansion on the atoms from the highest bit down.
fn letters_label(d: &Dfa, member: &[bool]) -> String {
    fn rec(d: &Dfa, m: &[bool], bit: usize) -> String {
        if m.iter().all(|&x| x) {
            return "1".into();
        }
        if !m.iter().any(|&x| x) {
            return "0".into();
        }
        let half = m.len() / 2;
        let (lo, hi) = m.split_at(half);
        if lo == hi {
            return rec(d, lo, bit - 1);
        }
        let a = d.atoms()[bit - 1].to_string();
        let part = |lit: String, sub: String| -> Option<String> {
            match sub.as_str() {
                "0" => None,
                "1" => Some(lit),
                _ if sub.contains('|') => Some(format!("{lit} & ({sub})")),
                _ => Some(format!("{lit} & {sub}")),
            }
        };
        let parts: Vec<String> = [
            part(a.clone(), rec(d, hi, bit - 1)),
            part(format!("!{a}"), rec(d, lo, bit - 1)),
        ]
        .into_iter()
        .flatten()
        .collect();
        parts.join(" | ")
    }
    rec(d, member, d.num_atoms() as usize)
}

fn dfa_dot(d: &Dfa) -> String {
    let mut s = String::from(
        "digraph dfa {\n  rankdir=LR;\n  node [shape=circle];\n  start [shape=point];\n  start -> 0;\n",
    );
    for q in 0..d.num_states() {
        let shape = if d.accepts_end(q) {
            "doublecircle"
        } else {
            "circle"
        };
        let label = if d.is_dead(q) {
            format!("{q} (dead)")
        } else {
            q.to_string()
        };
        let _ = writeln!(s, "  {q} [shape={shape}, label={}];", json_str(&label));
    }
    for q in 0..d.num_states() {
        // Group letters by target, targets in ascending order.
        let mut by_target: std::collections::BTreeMap<u32, Vec<bool>> = Default::default();
        for l in 0..d.num_letters() {
            by_target
                .entry(d.step(q, l))
                .or_insert_with(|| vec![false; d.num_letters() as usize])[l as usize] = true;
        }
        for (t, member) in by_target {
            let label = letters_label(d, &member);
            let _ = writeln!(s, "  {q} -> {t} [label={}];", json_str(&label));
        }
    }
    s.push_str("}\n");
    s
}

/// The letters of one trace line over `atoms` (bit `i` = `atoms[i]`).
fn trace_letters(atoms: &[rulesim_rules::Atom], line: &str, lineno: usize) -> Result<Vec<u64>> {
    let value: serde_json::Value =
        serde_json::from_str(line).map_err(|e| anyhow!("line {lineno}: malformed trace: {e}"))?;
    let steps = value
        .as_array()
        .ok_or_else(|| anyhow!("line {lineno}: malformed trace: expected a JSON array of steps"))?;
    let mut letters = Vec::with_capacity(steps.len());
    for (si, step) in steps.iter().enumerate() {
        let obj = step.as_object().ok_or_else(|| {
            anyhow!(
                "line {lineno}: step {}: malformed step: expected a JSON object mapping atoms to booleans",
                si + 1
            )
        })?;
        let mut letter = 0u64;
        for (i, a) in atoms.iter().enumerate() {
            let key = a.to_string();
            match obj.get(&key) {
                Some(serde_json::Value::Bool(b)) => letter |= (*b as u64) << i,
                Some(other) => bail!(
                    "line {lineno}: step {}: atom `{key}` has value {other}, expected true or false",
                    si + 1
                ),
                None => bail!("line {lineno}: step {}: no value for atom `{key}`", si + 1),
            }
        }
        letters.push(letter);
    }
    Ok(letters)
}

fn eval_line(ev: &Evaluator, line: &str, lineno: usize) -> Result<String> {
    let letters = trace_letters(ev.atoms(), line, lineno)?;
    let truth: Vec<&str> = ev
        .truth(&letters)
        .iter()
        .map(|&b| if b { "true" } else { "false" })
        .collect();
    Ok(format!(
        "{{\"truth\": [{}], \"holds\": {}}}",
        truth.join(", "),
        ev.holds(&letters)
    ))
}

fn monitor_line(rule: &Rule, line: &str, lineno: usize) -> Result<String> {
    let letters = trace_letters(rule.atoms(), line, lineno)?;
    let mon = rule.monitor();
    let mut state = mon.initial_state();
    let mut penalties = Vec::with_capacity(letters.len());
    for &letter in &letters {
        penalties.push(mon.step(&mut state, letter));
    }
    let fin = mon.final_transit(&state);
    let ps: Vec<String> = penalties
        .iter()
        .map(|p| serde_json::to_string(p).expect("finite"))
        .collect();
    Ok(format!(
        "{{\"penalties\": [{}], \"violations\": {}, \"final_penalty\": {}}}",
        ps.join(", "),
        state.violations,
        serde_json::to_string(&fin).expect("finite")
    ))
}

/// Runs `line_of` over every non-empty line of `traces`, writing each result as it is
/// computed: the lines before a bad trace are kept when it stops the run.
fn per_line(
    traces: &PathBuf,
    mut line_of: impl FnMut(&str, usize) -> Result<String>,
) -> Result<()> {
    let text = std::fs::read_to_string(traces)
        .with_context(|| format!("cannot read traces file {}", traces.display()))?;
    let stdout = std::io::stdout();
    let mut lock = stdout.lock();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let l = line_of(line, i + 1).with_context(|| format!("in {}", traces.display()))?;
        writeln!(lock, "{l}")?;
        lock.flush()?;
    }
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    let out = match cli.cmd {
        Cmd::Dfa {
            formula,
            format,
            step,
        } => {
            let _span = tracing::info_span!("dfa", %formula).entered();
            let options = options(step)?;
            let f = parse_formula(&formula)?;
            let d = Dfa::compile(&f, &options).context("cannot compile formula")?;
            tracing::info!(states = d.num_states(), atoms = d.atoms().len(), "compiled");
            match format {
                Format::Json => dfa_json(&d) + "\n",
                Format::Dot => dfa_dot(&d),
            }
        }
        Cmd::Monitor {
            formula,
            traces,
            weight,
            step,
        } => {
            let _span =
                tracing::info_span!("monitor", %formula, traces = %traces.display()).entered();
            if !weight.is_finite() || weight > 0.0 {
                bail!("--weight must be a finite number <= 0, got {weight}");
            }
            let options = options(step)?;
            let f = parse_formula(&formula)?;
            let rule = Rule::new("ltlf", f, weight, &options)?;
            per_line(&traces, |line, n| monitor_line(&rule, line, n))?;
            String::new()
        }
        Cmd::Eval {
            formula,
            traces,
            step,
        } => {
            let _span = tracing::info_span!("eval", %formula, traces = %traces.display()).entered();
            let options = options(step)?;
            let f = parse_formula(&formula)?;
            let ev = Evaluator::new(&f, &options).context("cannot evaluate formula")?;
            per_line(&traces, |line, n| eval_line(&ev, line, n))?;
            String::new()
        }
    };
    let stdout = std::io::stdout();
    let mut lock = stdout.lock();
    lock.write_all(out.as_bytes())?;
    lock.flush()?;
    Ok(())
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
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ltlf: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

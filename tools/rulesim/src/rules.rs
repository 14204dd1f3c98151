//! Rule sets on the command line: loading (a file or the bundled merge rules),
//! `rulesim rules check FILE` and `rulesim rules lint FILE` (`rulesim_rules::lint`).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{Context, Result};
use rulesim_world::RuleBook;

use crate::out;

/// `rulesim rules`.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: RulesCommand,
}

#[derive(clap::Subcommand)]
enum RulesCommand {
    /// Validate a rule set file and print each rule's automaton size.
    Check {
        /// The rule set file.
        path: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Find loopholes from each rule's automaton, before any scenario: rules every trace
    /// violates or none can, ego labels a planner can dodge by never making them true
    /// (`postponable`), atoms the automaton never reads. Findings are warnings (exit 0).
    Lint {
        /// The rule set file.
        path: PathBuf,
        /// Print JSON: {"rules": [{"name", "findings": [{"kind", "labels", "message"}]}]}
        /// (with --scenarios, each rule also has "coverage").
        #[arg(long)]
        json: bool,
        /// Also run every scenario of this folder (in this process, in parallel) and report
        /// per rule in how many episodes it was activated, violated, and pending at the end.
        #[arg(long, value_name = "DIR")]
        scenarios: Option<PathBuf>,
        /// The ego's planner for --scenarios (as `rulesim run --planner`, with the bundled
        /// variants: idm, constant, mobil, script:PATH, mcts[:VARIANT[:ITERATIONS]] or a
        /// variant's name).
        #[arg(long, default_value = "idm")]
        planner: String,
    },
}

pub fn command(a: Args) -> Result<()> {
    match a.what {
        RulesCommand::Check { path, json } => check(&path, json),
        RulesCommand::Lint {
            path,
            json,
            scenarios,
            planner,
        } => lint(
            &path,
            json,
            scenarios.as_deref(),
            &rulesim_planners::parse(&planner, rulesim_schemas::VariantSet::bundled())?,
        ),
    }
}

/// `rulesim rules lint FILE`: one line per finding with the rule's file:line.
fn lint(
    path: &Path,
    json: bool,
    scenarios: Option<&Path>,
    planner: &rulesim_schemas::PlannerSpec,
) -> Result<()> {
    let _span = tracing::info_span!("rules_lint", path = %path.display()).entered();
    let book = load(path)?;
    rulesim_planners::check(planner, Some(&book))?;
    let coverage = match scenarios {
        Some(dir) => Some(crate::coverage::coverage(
            &book,
            dir,
            planner,
            crate::progress::cores(),
        )?),
        None => None,
    };
    let text = &book.source().text;
    // the line of a rule's `name = "..."` in its file
    let line_of = |name: &str| {
        let needle = format!("\"{name}\"");
        text.lines()
            .position(|l| l.trim_start().starts_with("name") && l.contains(&needle))
            .map(|i| i + 1)
    };
    let mut rules = Vec::new();
    let mut lines = Vec::new();
    let unused = book.unused_parameters();
    let unused_json = |u: &rulesim_world::UnusedParameter| {
        let whose = match &u.rule {
            Some(r) => format!("rule '{r}'"),
            None => "the rule set's [labels]".to_string(),
        };
        let message = format!(
            "{whose} sets `{}`, which no label of {} reads (it is read by {})",
            u.name,
            if u.rule.is_some() {
                "the rule"
            } else {
                "any rule"
            },
            u.read_by.join(", ")
        );
        (
            format!("{}: unused_parameter: {message}", u.at),
            serde_json::json!({
                "kind": "unused_parameter",
                "labels": u.read_by,
                "message": message,
            }),
        )
    };
    let mut set_findings = Vec::new();
    for u in unused.iter().filter(|u| u.rule.is_none()) {
        let (line, j) = unused_json(u);
        lines.push(line);
        set_findings.push(j);
    }
    for r in book.rules() {
        let findings = rulesim_rules::lint::lint(r.name(), r.rule.dfa());
        let at = match line_of(r.name()) {
            Some(n) => format!("{}:{n}", path.display()),
            None => path.display().to_string(),
        };
        for f in &findings {
            lines.push(format!("{at}: {}: {}", f.kind.name(), f.message));
        }
        let mut listed: Vec<serde_json::Value> = findings
            .iter()
            .map(|f| {
                serde_json::json!({
                    "kind": f.kind.name(),
                    "labels": f.labels,
                    "message": f.message,
                })
            })
            .collect();
        for u in unused
            .iter()
            .filter(|u| u.rule.as_deref() == Some(r.name()))
        {
            let (line, j) = unused_json(u);
            lines.push(line);
            listed.push(j);
        }
        let mut rule = serde_json::json!({
            "name": r.name(),
            "findings": listed,
        });
        if let (Some(cov), Some(dir)) = (&coverage, scenarios) {
            let c = &cov[rules.len()];
            rule["coverage"] = serde_json::to_value(c)?;
            lines.push(format!(
                "{at}: coverage: {} activated in {} of {} episodes of {}, violated in {}, pending at the end in {}{}",
                r.name(),
                c.activated,
                c.episodes,
                dir.display(),
                c.violated,
                c.pending,
                if c.activated == 0 {
                    ": never activated, this set does not test it"
                } else {
                    ""
                }
            ));
        }
        rules.push(rule);
    }
    if json {
        return out(&serde_json::json!({ "rules": rules, "findings": set_findings }).to_string());
    }
    if lines.is_empty() {
        return out(&format!(
            "{}: no findings in {} rules",
            path.display(),
            rules.len()
        ));
    }
    for l in &lines {
        out(l)?;
    }
    Ok(())
}

/// Loads a rule set file.
pub fn load(path: &Path) -> Result<Arc<RuleBook>> {
    Ok(rulesim_engine::load_rules(path)?)
}

/// The bundled merge rules.
pub fn bundled() -> Result<Arc<RuleBook>> {
    rulesim_engine::bundled_rules().context("the bundled rule set does not load")
}

/// What `rules check` reports per rule.
#[derive(Debug, serde::Serialize)]
struct RuleReport {
    name: String,
    formula: String,
    weight: f64,
    priority: Option<u32>,
    placeholders: u32,
    atoms: usize,
    states: u32,
    safety: bool,
}

/// `rulesim rules check FILE`: validates a rule set and prints each rule's automaton size.
fn check(path: &Path, json: bool) -> Result<()> {
    let _span = tracing::info_span!("rules_check", path = %path.display()).entered();
    let book = load(path)?;
    let reports: Vec<RuleReport> = book
        .rules()
        .iter()
        .map(|r| RuleReport {
            name: r.name().to_string(),
            formula: r.rule.formula().to_string(),
            weight: r.rule.weight(),
            priority: r.priority,
            placeholders: r.rule.placeholders(),
            atoms: r.rule.atoms().len(),
            states: r.rule.dfa().num_states(),
            safety: r.rule.is_safety(),
        })
        .collect();
    if json {
        out(&serde_json::to_string(&serde_json::json!({
            "rule_set": book.name(),
            "rules": reports,
        }))?)?;
        return Ok(());
    }
    out(&format!(
        "{}: rule set '{}' is valid, {} rules (loopholes: rulesim rules lint {})",
        path.display(),
        book.name(),
        reports.len(),
        path.display()
    ))?;
    for r in &reports {
        out(&format!(
            "  {}: {} states, {} atom{}, {} agent placeholder{}{}, weight {}{}",
            r.name,
            r.states,
            r.atoms,
            if r.atoms == 1 { "" } else { "s" },
            r.placeholders,
            if r.placeholders == 1 { "" } else { "s" },
            if r.safety { ", safety" } else { "" },
            r.weight,
            r.priority
                .map(|p| format!(", priority {p}"))
                .unwrap_or_default()
        ))?;
    }
    Ok(())
}

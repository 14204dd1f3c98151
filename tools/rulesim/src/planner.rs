//! The planner options of `rulesim run` and `rulesim plan` (one [`PlannerSpec`]), the variants
//! they name (the bundled six and `--variants FILE`), and the planners built from them in this
//! process.

use std::path::PathBuf;

use anyhow::{Context, Result};
use rulesim_engine::Prepared;
use rulesim_schemas::{ActionScript, MctsSpec, PlannerSpec, SourceText, VariantDef, VariantSet};
use rulesim_world::Planner;
use rulesim_world::episode::{ConstantPlanner, IdmPlanner, MobilPlanner, ScriptPlanner};

/// `--planner` and the MCTS options.
#[derive(clap::Args, Clone, Debug)]
pub struct PlannerArgs {
    /// The ego's planner: idm, constant, mobil, mcts[:VARIANT[:ITERATIONS]], or script:PATH
    /// (an action script).
    #[arg(long, default_value = "idm")]
    pub planner: PlannerSpec,
    /// MCTS variant: sa, sa-lex, sa-lex-zip, sa-lex-sd, sa-lex-zip-sd (default), sa-lex-sd-zip
    /// (scenarios/mcts/variants.toml), or one of a --variants file.
    #[arg(long)]
    pub variant: Option<String>,
    /// Add the MCTS variants of this file (TOML, format "rulesim-variants") to the bundled
    /// six (repeatable; a name may not clash, a rule element must be a rule of the rule set).
    #[arg(long = "variants", value_name = "FILE")]
    pub variants: Vec<PathBuf>,
    /// MCTS iterations per planning step (overrides the config file).
    #[arg(long)]
    pub iterations: Option<u32>,
    /// MCTS config file (TOML, format "rulesim-mcts").
    #[arg(long = "config")]
    pub mcts_config: Option<PathBuf>,
    /// Override one MCTS parameter: --set key=value (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
    /// MCTS search threads (root parallelisation; the action depends on the seed and this
    /// number only): the same as --set threads=N.
    #[arg(long)]
    pub threads: Option<u32>,
}

impl PlannerArgs {
    /// The planner these options name.
    pub fn spec(&self) -> Result<PlannerSpec> {
        let mut sets = self.sets.clone();
        if let Some(n) = self.threads {
            sets.push(format!("threads={n}"));
        }
        Ok(self.planner.clone().with_mcts_options(
            self.variant.clone(),
            self.iterations,
            self.mcts_config.clone(),
            sets,
            self.variants.clone(),
        )?)
    }
}

/// Checks the MCTS planners of a batch before any starts: the `--set` overrides are valid
/// MCTS parameters and none of those the batch decides itself (`iterations`: the grid;
/// `threads`: `--threads`), and the rule set has the rules each MCTS variant of the grid and
/// each added variant names. Otherwise every episode would fail alike.
pub fn check_batch_planners(
    set: &VariantSet,
    variants: &[String],
    book: &rulesim_world::RuleBook,
    sets: &[String],
) -> Result<()> {
    for s in sets {
        let key = s.split_once('=').map_or(s.as_str(), |(k, _)| k).trim();
        match key {
            "iterations" => anyhow::bail!("--set {s}: the grid gives the iteration budgets"),
            "threads" => anyhow::bail!("--set {s}: use --threads"),
            _ => {}
        }
    }
    rulesim_mcts::MctsConfig::load(None, sets).context("the MCTS settings of --set")?;
    for v in set.added_variants() {
        rulesim_mcts::drive::element_rules(v, Some(book))?;
    }
    for v in variants {
        if let Ok(PlannerSpec::Mcts(m)) = PlannerSpec::from_grid(v, 1, set) {
            rulesim_mcts::drive::element_rules(set.get(m.variant())?, Some(book))
                .with_context(|| format!("the grid's variant {v}"))?;
        }
    }
    Ok(())
}

/// The variants of an MCTS planner's options: the bundled ones and its `--variants` files.
pub fn variant_set(m: &MctsSpec) -> Result<VariantSet> {
    Ok(VariantSet::load(&m.variants)?)
}

/// The variant an MCTS planner runs, checked: its name is a variant's, and it and every added
/// variant name only rules of `book` (`None`: no rules). What a planner process would refuse,
/// said before any process starts.
pub fn check_mcts(m: &MctsSpec, book: Option<&rulesim_world::RuleBook>) -> Result<VariantDef> {
    mcts_config(m)?;
    let set = variant_set(m)?;
    for v in set.added_variants() {
        rulesim_mcts::drive::element_rules(v, book)?;
    }
    let v = set.get(m.variant())?.clone();
    rulesim_mcts::drive::element_rules(&v, book)?;
    Ok(v)
}

/// The MCTS configuration of the options (config file, overrides, budget).
pub fn mcts_config(m: &MctsSpec) -> Result<rulesim_mcts::MctsConfig> {
    let text = match &m.config {
        Some(p) => Some((
            p.display().to_string(),
            rulesim_schemas::input::read_text(p, rulesim_schemas::input::MAX_TEXT_BYTES)
                .with_context(|| format!("cannot read MCTS config {}", p.display()))?,
        )),
        None => None,
    };
    Ok(rulesim_mcts::MctsConfig::load(
        text.as_ref().map(|(n, t)| (n.as_str(), t.as_str())),
        &m.config_sets(),
    )?)
}

/// The scripted ego of an action script file.
pub fn script_planner(path: &std::path::Path) -> Result<ScriptPlanner> {
    let text = rulesim_schemas::input::read_text(path, rulesim_schemas::input::MAX_TEXT_BYTES)
        .with_context(|| format!("cannot read action script {}", path.display()))?;
    let script = ActionScript::parse(&SourceText::new(path.display().to_string(), text))?;
    Ok(ScriptPlanner::new(
        format!("script:{}", path.display()),
        script.actions,
    ))
}

/// An in-process planner for an episode (a script is read and checked here; MCTS needs the
/// ego's goal and the rule set).
pub fn in_process(spec: &PlannerSpec, prepared: &Prepared) -> Result<Box<dyn Planner>> {
    Ok(match spec {
        PlannerSpec::Idm => Box::new(IdmPlanner),
        PlannerSpec::Constant => Box::new(ConstantPlanner),
        PlannerSpec::Mobil => Box::new(MobilPlanner::default()),
        PlannerSpec::Script(path) => Box::new(script_planner(path)?),
        PlannerSpec::Mcts(m) => Box::new(rulesim_mcts::MctsPlanner::new(
            mcts_config(m)?,
            variant_set(m)?.get(m.variant())?,
            prepared.rules.clone(),
            prepared.goal.clone(),
        )?),
    })
}

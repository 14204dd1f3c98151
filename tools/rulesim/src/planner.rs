//! The planner options of `rulesim run` and `rulesim plan`: one [`PlannerSpec`] (what becomes
//! of it is `rulesim-planners`').

use std::path::PathBuf;

use anyhow::Result;
use rulesim_schemas::{PlannerSpec, VariantSet};

/// `--planner` and the MCTS options.
#[derive(clap::Args, Clone, Debug)]
pub struct PlannerArgs {
    /// The ego's planner (the help text is the table of built-in planners,
    /// `rulesim_planners::BUILTINS`).
    #[arg(long, default_value = "idm", help = rulesim_planners::builtin::help())]
    pub planner: String,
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
    /// number only); wins over --set threads=N and the config file.
    #[arg(long)]
    pub threads: Option<u32>,
    /// The rule set an MCTS planner optimises instead of the episode's (whose rules the
    /// evaluators count): plan with one formalisation, evaluate with another.
    #[arg(long = "planner-rules", value_name = "FILE")]
    pub planner_rules: Option<PathBuf>,
}

impl PlannerArgs {
    /// The planner these options name (the name parsed as a grid's are,
    /// `rulesim_planners::parse`, against the bundled variants and those of `--variants`).
    pub fn spec(&self) -> Result<PlannerSpec> {
        let variants = VariantSet::load(&self.variants)?;
        let planner = rulesim_planners::parse(&self.planner, &variants)?;
        let mut spec = planner.with_mcts_options(
            self.variant.clone(),
            self.iterations,
            self.mcts_config.clone(),
            self.sets.clone(),
            self.variants.clone(),
        )?;
        match &mut spec {
            PlannerSpec::Mcts(m) => {
                m.threads = self.threads;
                m.rules = self.planner_rules.clone();
            }
            _ if self.planner_rules.is_some() => {
                anyhow::bail!(
                    "--planner-rules: only an MCTS planner optimises rules, not '{}'",
                    self.planner
                )
            }
            _ => {}
        }
        Ok(spec)
    }
}

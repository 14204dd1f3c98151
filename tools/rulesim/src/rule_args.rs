//! The rule options of the commands that run or check episodes: [`RuleArgs`] (`--rules FILE`,
//! `--no-rules`: `run`, `episode`, `variants`) and [`EpisodeArgs`] (those and `--behavior`:
//! `run`, `episode`), one option group each, like `PlannerArgs`.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{Context, Result};
use rulesim_world::RuleBook;

/// Which rule set the LTL evaluators use.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct RuleArgs {
    /// The rule set the LTL evaluators use (default: the bundled merge rules).
    #[arg(long)]
    pub rules: Option<PathBuf>,
    /// Run without LTL evaluators.
    #[arg(long)]
    pub no_rules: bool,
}

impl RuleArgs {
    /// The rules these options name, read and compiled: `--no-rules` none, `--rules FILE` that
    /// file, else the bundled merge rules. Both together are refused.
    pub fn book(&self) -> Result<Option<Arc<RuleBook>>> {
        match (&self.rules, self.no_rules) {
            (Some(_), true) => anyhow::bail!("--rules and --no-rules exclude each other"),
            (_, true) => Ok(None),
            (Some(p), false) => crate::rules::load(p).map(Some),
            (None, false) => crate::rules::bundled().map(Some),
        }
    }

    /// `--rules FILE` made absolute, for a server that may run in another folder (`None`:
    /// the bundled rules, or none).
    pub fn server_path(&self) -> Result<Option<String>> {
        self.rules
            .as_deref()
            .map(|p| {
                std::path::absolute(p)
                    .map(|a| a.display().to_string())
                    .with_context(|| format!("cannot resolve {}", p.display()))
            })
            .transpose()
    }
}

/// What an episode is evaluated and played with besides its scenario and planner.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct EpisodeArgs {
    #[command(flatten)]
    pub rules: RuleArgs,
    /// Behaviour defaults for every agent, an inline TOML table, as if the scenario said
    /// `behavior = TABLE` at its top level (e.g. '{ cut_in_check = true }').
    #[arg(long)]
    pub behavior: Option<String>,
}

//! What is checked before a grid runs, by `rulesim batch`, `rulesim experiment` and an
//! evaluation daemon at submission: otherwise every episode of the batch would fail alike.

use super::*;

/// Checks a parsed grid (`path`: its file, for messages; `base`: the folder its paths are
/// relative to) with the command line's overrides `sets` and added variants files: its rule
/// set loads, its own `planner_set` is a set of MCTS parameters, its variants exist, and every
/// MCTS variant (and every added one) names only rules of the rule set the planners optimise
/// (`planner_rules` when given, which must load too, else the grid's). Returns the grid's
/// jobs (all shards), enumerated on the way.
pub fn check_grid(
    grid: &GridFile,
    path: &Path,
    base: &GridBase,
    sets: &[String],
    variants: &[PathBuf],
    planner_rules: Option<&Path>,
) -> Result<Vec<Job>, BatchError> {
    let book = match &grid.rules {
        Some(r) => rulesim_engine::load_rules(&base.join(r))?,
        None => rulesim_engine::bundled_rules()?,
    };
    let book = match planner_rules {
        Some(p) => rulesim_engine::load_rules(p)?,
        None => book,
    };
    // the grid's own values first, so that a bad one names the grid file (the rules they
    // need are checked with the command line's, which may override them)
    rulesim_mcts::MctsConfig::load(None, &grid.planner_set).map_err(|cause| {
        BatchError::PlannerSet {
            grid: path.display().to_string(),
            cause,
        }
    })?;
    let set = grid_variants(grid, base, variants)?;
    let all = jobs(grid, base, &set)?;
    let mut planners: Vec<(String, rulesim_schemas::PlannerSpec)> = Vec::new();
    for j in &all {
        if !planners.iter().any(|(n, _)| *n == j.variant) {
            planners.push((j.variant.clone(), j.planner.clone()));
        }
    }
    rulesim_planners::check_batch_planners(&set, &planners, &book, &planner_sets(grid, sets))?;
    Ok(all)
}

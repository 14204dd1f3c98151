//! The settings file beside a results file: what its rows depend on besides their keys
//! (search threads, MCTS overrides), checked when a batch resumes.

use super::*;

/// What the rows of a results file depend on besides their keys, kept beside it.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct BatchSettings {
    /// Search threads per MCTS planner process.
    pub(super) planner_threads: u32,
    /// MCTS parameter overrides (absent in files from before the option: none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub(super) planner_sets: Vec<String>,
    /// The variants files added to the bundled variants (the grid's `variants_file`, then the
    /// command line's `--variants`), absolute; absent: none, or a file from before the record.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub(super) variants_files: Vec<String>,
    /// The rule set the MCTS planners optimised instead of the grid's, absolute (absent: the
    /// grid's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) planner_rules: Option<String>,
}

/// The planner settings recorded beside a results file (`results*.csv` or `.parquet`), as a
/// sentence for the report; `None` without a settings file (results from before it, or not
/// from a batch), a note saying so when it does not parse.
pub(crate) fn settings_sentence(results: &Path) -> Option<String> {
    let name = results.display();
    Some(
        match read_settings(&results.with_extension("settings.json")) {
            Ok(None) => return None,
            Ok(Some(s)) => {
                let listed = |v: &[String]| {
                    v.iter()
                        .map(|x| format!("`{x}`"))
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                format!(
                    "Planner settings of `{name}`: {} search thread(s) per MCTS planner; {}{}{}.",
                    s.planner_threads,
                    if s.planner_sets.is_empty() {
                        "the MCTS defaults".to_string()
                    } else {
                        format!("MCTS overrides {}", listed(&s.planner_sets))
                    },
                    if s.variants_files.is_empty() {
                        String::new()
                    } else {
                        format!("; variants files {}", listed(&s.variants_files))
                    },
                    match &s.planner_rules {
                        None => String::new(),
                        Some(r) => format!("; planning with the rule set `{r}`"),
                    }
                )
            }
            Err(e) => format!("Planner settings of `{name}`: unreadable ({e})."),
        },
    )
}

/// The variants files recorded beside a results file (none without a readable settings file).
pub(crate) fn recorded_variants_files(results: &Path) -> Vec<PathBuf> {
    read_settings(&results.with_extension("settings.json"))
        .ok()
        .flatten()
        .map_or_else(Vec::new, |s| {
            s.variants_files.into_iter().map(PathBuf::from).collect()
        })
}

/// The settings file at `path`, if there is one.
pub(super) fn read_settings(path: &Path) -> Result<Option<BatchSettings>, BatchError> {
    if !path.exists() {
        return Ok(None);
    }
    let shown = path.display().to_string();
    let text = rulesim_schemas::input::read_text(path, 64 * 1024)
        .map_err(io(format!("cannot read {shown}")))?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| BatchError::Settings {
            path: shown,
            message: format!("line {} column {}: {e}", e.line(), e.column()),
        })
}

/// Checks the settings of the results to resume against this run's (a results file without a
/// settings file has 1 thread and no overrides: it predates the options; one without variants
/// files resumes with any: it may predate their record), then writes this run's.
pub(super) fn check_settings(
    csv: &Path,
    resuming: bool,
    now: &BatchSettings,
) -> Result<(), BatchError> {
    let (threads, sets) = (now.planner_threads, &now.planner_sets[..]);
    let path = csv.with_extension("settings.json");
    let shown = path.display().to_string();
    let recorded = read_settings(&path)?;
    if resuming {
        let recorded = recorded.unwrap_or(BatchSettings {
            planner_threads: 1,
            planner_sets: Vec::new(),
            variants_files: Vec::new(),
            planner_rules: None,
        });
        if recorded.planner_threads != threads.max(1) {
            return Err(BatchError::ThreadsDiffer {
                csv: csv.display().to_string(),
                recorded: recorded.planner_threads,
                requested: threads.max(1),
            });
        }
        if recorded.planner_sets != sets {
            return Err(BatchError::SetsDiffer {
                csv: csv.display().to_string(),
                recorded: recorded.planner_sets.join(", "),
                requested: sets.join(", "),
            });
        }
        if !recorded.variants_files.is_empty() && recorded.variants_files != now.variants_files {
            return Err(BatchError::VariantsDiffer {
                csv: csv.display().to_string(),
                recorded: recorded.variants_files.join(", "),
                requested: now.variants_files.join(", "),
            });
        }
        if recorded.planner_rules != now.planner_rules {
            return Err(BatchError::PlannerRulesDiffer {
                csv: csv.display().to_string(),
                recorded: recorded.planner_rules.unwrap_or_default(),
                requested: now.planner_rules.clone().unwrap_or_default(),
            });
        }
    }
    let text = serde_json::to_string(&BatchSettings {
        planner_threads: threads.max(1),
        ..now.clone()
    })
    .map_err(|e| BatchError::Settings {
        path: shown.clone(),
        message: e.to_string(),
    })?;
    std::fs::write(&path, text + "\n").map_err(io(format!("cannot write {shown}")))
}

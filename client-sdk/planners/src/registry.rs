//! The registry: a [`PlannerSpec`] to an in-process policy, to a planner process's planner
//! and to that process's arguments (through the table of [`crate::builtin`]); and the checks
//! made before any planner starts.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rulesim_mcts::config::ConfigError;
use rulesim_mcts::{MctsConfig, PlannerError};
use rulesim_schemas::input::{MAX_TEXT_BYTES, read_text};
use rulesim_schemas::variant::{LoadVariantsError, UnknownVariant};
use rulesim_schemas::{
    ActionScript, FormatError, MctsSpec, PlannerSpec, PlannerSpecError, SourceText, VariantDef,
    VariantSet,
};
use rulesim_world::episode::{HeaderEpisode, ScriptPlanner};
use rulesim_world::map::Polygon;
use rulesim_world::{Policy, RuleBook, RuleSetError};

use crate::builtin;
use crate::mirror::MirrorPlanner;

/// Why a planner description does not give a planner.
#[derive(Debug, thiserror::Error)]
pub enum RegistryError {
    /// An MCTS config file, an action script or a planner's rule set cannot be read.
    #[error("cannot read {what} {path}: {source}")]
    Read {
        /// "MCTS config", "action script" or "planner rule set".
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The MCTS configuration is refused (file, override or range).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A variants file is refused.
    #[error(transparent)]
    Variants(#[from] LoadVariantsError),
    /// No variant has this name.
    #[error(transparent)]
    Variant(#[from] UnknownVariant),
    /// A variant names a rule the rule set does not have.
    #[error(transparent)]
    Rules(#[from] PlannerError),
    /// An action script does not parse.
    #[error(transparent)]
    Script(#[from] FormatError),
    /// The rule set an MCTS planner optimises (`--planner-rules`) is refused.
    #[error("the planner's rule set: {0}")]
    PlannerRules(#[from] RuleSetError),
    /// A batch's `--set` names a parameter the batch decides itself.
    #[error("--set {set}: {why}")]
    BatchSet {
        /// The override.
        set: String,
        /// Who decides it instead.
        why: &'static str,
    },
    /// A variant of a batch grid names a rule the rule set does not have.
    #[error("the grid's variant {variant}: {source}")]
    GridVariant {
        /// The grid's variant.
        variant: String,
        /// What is missing.
        source: PlannerError,
    },
    /// A grid's planner other than MCTS is refused (its script does not read).
    #[error("the grid's planner {planner}: {source}")]
    GridPlanner {
        /// The grid's name of it.
        planner: String,
        /// Why.
        source: Box<RegistryError>,
    },
    /// A planner name or description is refused.
    #[error(transparent)]
    Spec(#[from] PlannerSpecError),
    /// MCTS options for a planner that is not MCTS.
    #[error("'{0}' is not an MCTS planner")]
    NotMcts(String),
    /// A planner process's description (`rulesim plan --spec`) does not decode.
    #[error("the planner description does not decode: {0}")]
    Description(String),
}

/// The variants an MCTS description can name: the bundled ones and its variants files.
pub fn variant_set(m: &MctsSpec) -> Result<VariantSet, RegistryError> {
    Ok(VariantSet::load(&m.variants)?)
}

/// The MCTS configuration of a description: its config file, its overrides, then its own
/// budget and threads (typed; they win over both).
pub fn mcts_config(m: &MctsSpec) -> Result<MctsConfig, RegistryError> {
    let text = match &m.config {
        Some(p) => Some((
            p.display().to_string(),
            read_text(p, MAX_TEXT_BYTES).map_err(|source| RegistryError::Read {
                what: "MCTS config",
                path: p.clone(),
                source,
            })?,
        )),
        None => None,
    };
    let cfg = MctsConfig::load(
        text.as_ref().map(|(n, t)| (n.as_str(), t.as_str())),
        &m.sets,
    )?;
    Ok(cfg.with_budget(m.iterations, m.threads)?)
}

/// The rule set an MCTS description optimises instead of the episode's (`MctsSpec::rules`),
/// read and compiled; `None` when it plans with the episode's.
pub fn planner_rules(m: &MctsSpec) -> Result<Option<Arc<RuleBook>>, RegistryError> {
    let Some(p) = &m.rules else {
        return Ok(None);
    };
    let text = read_text(p, MAX_TEXT_BYTES).map_err(|source| RegistryError::Read {
        what: "planner rule set",
        path: p.clone(),
        source,
    })?;
    let src = SourceText::new(p.display().to_string(), text);
    Ok(Some(Arc::new(RuleBook::load(&src)?)))
}

/// The variant an MCTS description runs, checked: its name is a variant's, and it and every
/// added variant name only rules of `book` (`None`: no rules). What a planner process would
/// refuse, said before any process starts.
pub fn check_mcts(m: &MctsSpec, book: Option<&RuleBook>) -> Result<VariantDef, RegistryError> {
    mcts_config(m)?;
    let own = planner_rules(m)?;
    let book = own.as_deref().or(book);
    let set = variant_set(m)?;
    for v in set.added_variants() {
        rulesim_mcts::drive::element_rules(v, book)?;
    }
    let v = set.get(m.variant())?.clone();
    rulesim_mcts::drive::element_rules(&v, book)?;
    Ok(v)
}

/// Checks the planners of a batch before any starts: the `--set` overrides are valid MCTS
/// parameters and none of those the batch decides itself (`iterations`: the grid; `threads`:
/// `--threads`), the rule set has the rules each MCTS variant of the grid and each added
/// variant names, and every other planner makes (a script reads). `planners` are the grid's
/// names with their descriptions. Otherwise every episode would fail alike.
pub fn check_batch_planners(
    set: &VariantSet,
    planners: &[(String, PlannerSpec)],
    book: &RuleBook,
    sets: &[String],
) -> Result<(), RegistryError> {
    for s in sets {
        let key = s.split_once('=').map_or(s.as_str(), |(k, _)| k).trim();
        let why = match key {
            "iterations" => "the grid gives the iteration budgets",
            "threads" => "use --threads",
            _ => continue,
        };
        return Err(RegistryError::BatchSet {
            set: s.clone(),
            why,
        });
    }
    MctsConfig::load(None, sets)?;
    for v in set.added_variants() {
        rulesim_mcts::drive::element_rules(v, Some(book))?;
    }
    for (name, spec) in planners {
        match spec {
            PlannerSpec::Mcts(m) => {
                rulesim_mcts::drive::element_rules(set.get(m.variant())?, Some(book)).map_err(
                    |source| RegistryError::GridVariant {
                        variant: name.clone(),
                        source,
                    },
                )?;
            }
            PlannerSpec::Builtin { .. } => {
                builtin::make(spec).map_err(|e| RegistryError::GridPlanner {
                    planner: name.clone(),
                    source: Box::new(e),
                })?;
            }
        }
    }
    Ok(())
}

/// What a planner process of `spec` would refuse, said before anything is spawned: an MCTS
/// description is checked against the rule set `book` ([`check_mcts`]), any other one is made
/// once (a script is read and parsed).
pub fn check(spec: &PlannerSpec, book: Option<&RuleBook>) -> Result<(), RegistryError> {
    match spec {
        PlannerSpec::Mcts(m) => check_mcts(m, book).map(|_| ()),
        PlannerSpec::Builtin { .. } => builtin::make(spec).map(|_| ()),
    }
}

/// The scripted ego of an action script file, named `script:PATH` in results.
pub fn script_policy(path: &Path) -> Result<ScriptPlanner, RegistryError> {
    let text = read_text(path, MAX_TEXT_BYTES).map_err(|source| RegistryError::Read {
        what: "action script",
        path: path.to_path_buf(),
        source,
    })?;
    let script = ActionScript::parse(&SourceText::new(path.display().to_string(), text))?;
    Ok(ScriptPlanner::new(
        format!("script:{}", path.display()),
        script.actions,
    ))
}

/// The in-process policy of a description for one episode (what it names is read and checked
/// here; MCTS needs the episode's rule set and the ego's goal).
pub fn policy(
    spec: &PlannerSpec,
    rules: Option<Arc<RuleBook>>,
    goal: &Polygon,
) -> Result<Box<dyn Policy>, RegistryError> {
    (builtin::make(spec)?.policy)(rules, goal)
}

/// The planner a planner process attaches with: the description's in-process policy on the
/// process's own copy of each episode (so over IPC it sends exactly the in-process actions).
/// Everything a description names is read and checked here, before attaching (an MCTS
/// variant's rules are checked against each episode's rule set when its header arrives).
pub fn planner_process(spec: &PlannerSpec) -> Result<MirrorPlanner, RegistryError> {
    let made = builtin::make(spec)?;
    let policy = made.policy;
    Ok(MirrorPlanner::new(
        made.name,
        Box::new(move |copy: &HeaderEpisode| {
            policy(copy.rules.clone(), copy.episode.goal()).map_err(|e| e.to_string())
        }),
    ))
}

/// The arguments of `rulesim plan` (after `--instance NAME`) that run `spec` in a planner
/// process: the description itself, its files made absolute, as its serde form (JSON), which
/// [`spec_of_plan_arg`] reads back into the same typed value.
pub fn plan_args(spec: &PlannerSpec) -> Result<Vec<String>, RegistryError> {
    let json = serde_json::to_string(&spec.resolved()?)
        .map_err(|e| RegistryError::Description(e.to_string()))?;
    Ok(vec!["--spec".into(), json])
}

/// The description [`plan_args`] passed to a planner process.
pub fn spec_of_plan_arg(json: &str) -> Result<PlannerSpec, RegistryError> {
    serde_json::from_str(json).map_err(|e| RegistryError::Description(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_description_crosses_to_the_planner_process_typed() {
        let mut m = MctsSpec::new(Some("sa"), Some(50));
        m.threads = Some(2);
        m.sets = vec!["horizon=10".into()];
        m.variants = vec!["rel/v.toml".into()];
        let spec = PlannerSpec::Mcts(m);
        let args = plan_args(&spec).unwrap();
        assert_eq!(args[0], "--spec");
        let back = spec_of_plan_arg(&args[1]).unwrap();
        let PlannerSpec::Mcts(b) = &back else {
            panic!("{back:?}")
        };
        assert_eq!((b.iterations, b.threads), (Some(50), Some(2)));
        assert!(b.variants[0].is_absolute(), "{:?}", b.variants);
        assert_eq!(back, spec.resolved().unwrap());
        let script = builtin::parse("script:dir/x.txt", VariantSet::bundled()).unwrap();
        assert_eq!(
            spec_of_plan_arg(&plan_args(&script).unwrap()[1]).unwrap(),
            script,
            "a script's path is kept as given"
        );
        assert!(spec_of_plan_arg("{").is_err());
    }
}

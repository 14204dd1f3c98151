//! The registry: a [`PlannerSpec`] to an in-process policy, to a planner process's planner, to
//! its search budget; and the checks made before any planner starts.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rulesim_mcts::config::ConfigError;
use rulesim_mcts::{MctsConfig, MctsPlanner, PlannerError};
use rulesim_schemas::input::{MAX_TEXT_BYTES, read_text};
use rulesim_schemas::variant::{LoadVariantsError, UnknownVariant};
use rulesim_schemas::{
    ActionScript, FormatError, MctsSpec, PlannerSpec, SourceText, VariantDef, VariantSet,
};
use rulesim_world::episode::{
    ConstantPlanner, HeaderEpisode, IdmPlanner, MobilPlanner, ScriptPlanner,
};
use rulesim_world::map::Polygon;
use rulesim_world::{Policy, RuleBook, RuleSetError};

use crate::mirror::{Factory, MirrorPlanner};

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

/// Checks the MCTS planners of a batch before any starts: the `--set` overrides are valid
/// MCTS parameters and none of those the batch decides itself (`iterations`: the grid;
/// `threads`: `--threads`), and the rule set has the rules each MCTS variant of the grid and
/// each added variant names. Otherwise every episode would fail alike.
pub fn check_batch_planners(
    set: &VariantSet,
    variants: &[String],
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
    for v in variants {
        if let Ok(PlannerSpec::Mcts(m)) = PlannerSpec::from_grid(v, 1, set) {
            rulesim_mcts::drive::element_rules(set.get(m.variant())?, Some(book)).map_err(
                |source| RegistryError::GridVariant {
                    variant: v.clone(),
                    source,
                },
            )?;
        }
    }
    Ok(())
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

/// The in-process policy of a description for one episode (a script is read and checked
/// here; MCTS needs the episode's rule set and the ego's goal).
pub fn policy(
    spec: &PlannerSpec,
    rules: Option<Arc<RuleBook>>,
    goal: &Polygon,
) -> Result<Box<dyn Policy>, RegistryError> {
    Ok(match spec {
        PlannerSpec::Idm => Box::new(IdmPlanner),
        PlannerSpec::Constant => Box::new(ConstantPlanner),
        PlannerSpec::Mobil => Box::new(MobilPlanner::default()),
        PlannerSpec::Script(path) => Box::new(script_policy(path)?),
        PlannerSpec::Mcts(m) => Box::new(MctsPlanner::new(
            mcts_config(m)?,
            variant_set(m)?.get(m.variant())?,
            planner_rules(m)?.or(rules),
            goal.clone(),
        )?),
    })
}

/// The planner a planner process attaches with: the description's in-process policy on the
/// process's own copy of each episode (so over IPC it sends exactly the in-process actions).
/// Everything a description names is read and checked here, before attaching (an MCTS
/// variant's rules are checked against each episode's rule set when its header arrives).
pub fn planner_process(spec: &PlannerSpec) -> Result<MirrorPlanner, RegistryError> {
    let (name, make): (String, Factory) = match spec {
        PlannerSpec::Idm => (
            "idm".into(),
            Box::new(|_: &HeaderEpisode| Ok(boxed(IdmPlanner))),
        ),
        PlannerSpec::Constant => (
            "constant".into(),
            Box::new(|_: &HeaderEpisode| Ok(boxed(ConstantPlanner))),
        ),
        PlannerSpec::Mobil => (
            "mobil".into(),
            Box::new(|_: &HeaderEpisode| Ok(boxed(MobilPlanner::default()))),
        ),
        PlannerSpec::Script(path) => {
            // read and checked once; every episode plays it from tick 0
            let script = script_policy(path)?;
            (
                script.name(),
                Box::new(move |_: &HeaderEpisode| Ok(boxed(script.clone()))),
            )
        }
        PlannerSpec::Mcts(m) => {
            let cfg = mcts_config(m)?;
            let variant = variant_set(m)?.get(m.variant())?.clone();
            let own = planner_rules(m)?;
            let name = match &own {
                None => format!("mcts:{}:{}", variant.name, cfg.iterations),
                Some(b) => format!(
                    "mcts:{}:{} rules={}",
                    variant.name,
                    cfg.iterations,
                    b.name()
                ),
            };
            (
                name,
                Box::new(move |copy: &HeaderEpisode| {
                    MctsPlanner::new(
                        cfg.clone(),
                        &variant,
                        own.clone().or_else(|| copy.rules.clone()),
                        copy.episode.goal().clone(),
                    )
                    .map(boxed)
                    .map_err(|e| e.to_string())
                }),
            )
        }
    };
    Ok(MirrorPlanner::new(name, make))
}

/// The search iterations behind each decision of a description's planner (`None`: it does
/// not search), for the planning statistics of whoever started it.
pub fn search_iterations(spec: &PlannerSpec) -> Result<Option<u32>, RegistryError> {
    Ok(match spec {
        PlannerSpec::Mcts(m) => Some(mcts_config(m)?.iterations),
        _ => None,
    })
}

fn boxed(p: impl Policy + 'static) -> Box<dyn Policy> {
    Box::new(p)
}

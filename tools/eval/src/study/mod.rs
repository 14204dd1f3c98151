//! `rulesim study`: one grid, several rule sets to plan with, one rule set to evaluate with, one
//! side-by-side report. It answers "what does this formalisation of a rule do to safety and
//! progress": the MCTS planners of a grid optimise each set's rules in turn, and every episode
//! is counted by the same evaluators, so the columns compare.
//!
//! - Each planner rule set is a batch of its own, on the batch machinery unchanged
//!   ([`run_grid`] with the grid's `rules` replaced by the evaluation set and
//!   [`BatchOptions::planner_rules`] set), in `OUT/sets/<i>-<stem>/`: resumable row by row, its
//!   settings file recording the planner's rule set, its progress shown as a batch's.
//! - `OUT/study.json` records what the study is (grid, evaluation set, planner sets); a rerun
//!   into the same folder with other arguments is refused, with both lists.
//! - `OUT/study.md`, `study.svg` and `study.csv` (every set's rows, a `planner_rules` column
//!   first) are written from all sets' results at the end ([`write_study`]).
//!
//! The episodes of two sets pair up by their job keys (the same grid, scenario, variant, budget
//! and seed), so beside the difference of two shares (Newcombe's hybrid score interval from the
//! two Wilson intervals) the report counts the episodes that changed each way.

mod write;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rulesim_schemas::batch::GridFile;

use crate::batch::{BatchError, BatchOptions, BatchSummary, Progress, check_grid, read_grid};
use crate::grid::GridBase;
use crate::rows::RowsError;

pub use write::{difference, write_study};

/// The format name of `study.json`.
pub const STUDY_FORMAT: &str = "rulesim-study";

/// What a study runs besides the batch options.
#[derive(Debug, Clone)]
pub struct StudyOptions {
    /// The grid file.
    pub grid: PathBuf,
    /// The rule sets the planners optimise, in the report's order (at least two).
    pub rule_sets: Vec<PathBuf>,
    /// The rule set the evaluators count; `None`: the first of `rule_sets`.
    pub evaluate: Option<PathBuf>,
    /// The batch options of every set's batch (`out` is the study's folder; `planner_rules`
    /// is set per set).
    pub batch: BatchOptions,
}

/// One rule set of a study.
#[derive(Debug, Clone, PartialEq)]
pub struct StudySet {
    /// `<i>-<file stem>`, 1-based: the set's folder under `OUT/sets/` and its name in the
    /// report.
    pub label: String,
    /// The file, absolute.
    pub file: PathBuf,
    /// The rule set's own name.
    pub name: String,
    /// Its description.
    pub description: String,
    /// Its rules: name, formula, and its parameters as text (the set's and the rule's label
    /// parameters, `keep_exited_agents`, weight, priority).
    pub rules: Vec<(String, String, Vec<String>)>,
    /// Its batch's folder.
    pub dir: PathBuf,
}

/// What a study ran.
#[derive(Debug, Clone)]
pub struct StudySummary {
    /// Per set, its batch's summary.
    pub batches: Vec<(String, BatchSummary)>,
    /// The report.
    pub written: StudyWritten,
}

/// The report's files.
#[derive(Debug, Clone)]
pub struct StudyWritten {
    /// `study.md`.
    pub markdown: PathBuf,
    /// `study.svg`.
    pub svg: PathBuf,
    /// `study.csv`.
    pub csv: PathBuf,
    /// Rows read, all sets.
    pub rows: usize,
}

/// Why a study cannot run or be reported.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// Fewer than two rule sets.
    #[error("a study compares rule sets: give at least two (--rules A.toml --rules B.toml)")]
    TooFew,
    /// The grid, or a set's check or batch.
    #[error("{context}: {source}")]
    Batch {
        /// Which part: the grid, or the rule set.
        context: String,
        /// What went wrong.
        source: Box<BatchError>,
    },
    /// A rule set file does not load.
    #[error(transparent)]
    Rules(#[from] rulesim_engine::RulesLoadError),
    /// `study.json` holds another study.
    #[error(
        "{path} holds a study of [{recorded}], this run asks for [{requested}]: rerun with the same --grid, --rules and --evaluate to resume it, or choose another --out"
    )]
    Differs {
        /// `study.json`.
        path: String,
        /// What it records.
        recorded: String,
        /// This run's.
        requested: String,
    },
    /// `study.json` does not parse.
    #[error("{path}: {message}: delete it only together with the study it describes")]
    Manifest {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A file or folder.
    #[error("{what}: {cause}")]
    Io {
        /// What was attempted.
        what: String,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// A set's results file.
    #[error(transparent)]
    Rows(#[from] RowsError),
}

fn io(what: String) -> impl FnOnce(std::io::Error) -> StudyError {
    move |cause| StudyError::Io { what, cause }
}

fn batch(context: impl Into<String>) -> impl FnOnce(BatchError) -> StudyError {
    let context = context.into();
    move |e| StudyError::Batch {
        context,
        source: Box::new(e),
    }
}

fn absolute(p: &Path) -> Result<PathBuf, StudyError> {
    std::path::absolute(p).map_err(io(format!("cannot resolve {}", p.display())))
}

/// `study.json`: what a study folder holds.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    format: String,
    version: u32,
    grid: String,
    evaluate: String,
    rule_sets: Vec<String>,
}

impl Manifest {
    fn describe(&self) -> String {
        format!(
            "grid {}, evaluated with {}, planned with {}",
            self.grid,
            self.evaluate,
            self.rule_sets.join(", ")
        )
    }
}

/// A study ready to run: its grid (the evaluation set in its `rules`), the folder its paths
/// are relative to, the evaluation set and the planner sets.
pub struct PreparedStudy {
    /// The grid with `rules` = the evaluation set (absolute).
    pub grid: GridFile,
    /// The grid's folder.
    pub base: GridBase,
    /// The evaluation set, as a [`StudySet`] (label `evaluation`).
    pub evaluation: StudySet,
    /// The planner sets.
    pub sets: Vec<StudySet>,
}

fn study_set(label: String, file: &Path, dir: PathBuf) -> Result<StudySet, StudyError> {
    let book = rulesim_engine::load_rules(file)?;
    let parsed =
        rulesim_schemas::RuleSetFile::parse(book.source()).map_err(|e| StudyError::Manifest {
            path: file.display().to_string(),
            message: e.to_string(),
        })?;
    Ok(StudySet {
        label,
        file: file.to_path_buf(),
        name: book.name().to_string(),
        description: parsed.description.unwrap_or_default(),
        rules: parsed
            .rules
            .iter()
            .map(|r| {
                let mut params = vec![
                    format!("keep_exited_agents = {}", r.keep_exited_agents),
                    format!("weight = {}", r.weight),
                    format!(
                        "priority = {}",
                        r.priority.map_or_else(|| "none".into(), |p| p.to_string())
                    ),
                ];
                // the rule's own label parameters win over the set's
                let mut labels: BTreeMap<&str, f64> = BTreeMap::new();
                for (k, v, _) in parsed.labels.iter().chain(r.labels.iter()) {
                    labels.insert(k, v);
                }
                params.extend(labels.iter().map(|(k, v)| format!("{k} = {v}")));
                (r.name.clone(), r.formula.clone(), params)
            })
            .collect(),
        dir,
    })
}

/// Reads and checks a study before anything runs: the grid, every rule set (it loads, the
/// grid's MCTS variants name only its rules, the evaluation set's on every scenario map is the
/// batch's check), and `study.json` (written when new, compared when there).
pub fn prepare_study(opts: &StudyOptions) -> Result<PreparedStudy, StudyError> {
    if opts.rule_sets.len() < 2 {
        return Err(StudyError::TooFew);
    }
    let out = &opts.batch.out;
    let (mut grid, base) =
        read_grid(&opts.grid).map_err(batch(format!("grid {}", opts.grid.display())))?;
    let files: Vec<PathBuf> = opts
        .rule_sets
        .iter()
        .map(|p| absolute(p))
        .collect::<Result<_, _>>()?;
    let eval_file = match &opts.evaluate {
        Some(e) => absolute(e)?,
        None => files[0].clone(),
    };
    grid.rules = Some(eval_file.display().to_string());
    let evaluation = study_set("evaluation".into(), &eval_file, out.clone())?;
    let mut sets = Vec::with_capacity(files.len());
    for (i, f) in files.iter().enumerate() {
        let stem = f
            .file_stem()
            .map_or_else(|| "rules".into(), |s| s.to_string_lossy().into_owned());
        let label = format!("{}-{stem}", i + 1);
        let dir = out.join("sets").join(&label);
        let set = study_set(label, f, dir)?;
        check_grid(
            &grid,
            &opts.grid,
            &base,
            &opts.batch.planner_sets,
            &opts.batch.variants,
            Some(f),
        )
        .map_err(batch(format!("rule set {}", f.display())))?;
        sets.push(set);
    }
    let manifest = Manifest {
        format: STUDY_FORMAT.into(),
        version: 1,
        grid: absolute(&opts.grid)?.display().to_string(),
        evaluate: eval_file.display().to_string(),
        rule_sets: files.iter().map(|f| f.display().to_string()).collect(),
    };
    std::fs::create_dir_all(out).map_err(io(format!("cannot create {}", out.display())))?;
    let path = out.join("study.json");
    let shown = path.display().to_string();
    if path.exists() {
        let text = rulesim_schemas::input::read_text(&path, 64 * 1024)
            .map_err(io(format!("cannot read {shown}")))?;
        let recorded: Manifest = serde_json::from_str(&text).map_err(|e| StudyError::Manifest {
            path: shown.clone(),
            message: format!("line {} column {}: {e}", e.line(), e.column()),
        })?;
        if recorded != manifest {
            return Err(StudyError::Differs {
                path: shown,
                recorded: recorded.describe(),
                requested: manifest.describe(),
            });
        }
    } else {
        let text = serde_json::to_string_pretty(&manifest).map_err(|e| StudyError::Manifest {
            path: shown.clone(),
            message: e.to_string(),
        })?;
        std::fs::write(&path, text + "\n").map_err(io(format!("cannot write {shown}")))?;
    }
    Ok(PreparedStudy {
        grid,
        base,
        evaluation,
        sets,
    })
}

/// Runs (or resumes) a prepared study: each set's batch in turn, `progress(i, set)` giving the
/// progress display of set `i`; then writes the report.
pub fn run_study(
    study: &PreparedStudy,
    opts: &StudyOptions,
    progress: &mut dyn FnMut(usize, &StudySet) -> Box<dyn Progress>,
) -> Result<StudySummary, StudyError> {
    let _span = tracing::info_span!("study", grid = %opts.grid.display(), sets = study.sets.len())
        .entered();
    let mut batches = Vec::with_capacity(study.sets.len());
    for (i, set) in study.sets.iter().enumerate() {
        let _span = tracing::info_span!("study_set", set = %set.label).entered();
        let bar = progress(i, set);
        let options = BatchOptions {
            out: set.dir.clone(),
            planner_rules: Some(set.file.clone()),
            ..opts.batch.clone()
        };
        let summary = crate::batch::run_grid(&study.grid, &study.base, &options, bar.as_ref())
            .map_err(batch(format!("rule set {}", set.label)))?;
        batches.push((set.label.clone(), summary));
    }
    let written = write_study(&opts.batch.out, study)?;
    Ok(StudySummary { batches, written })
}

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

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rulesim_schemas::batch::{BatchRow, GridFile};

use crate::batch::{BatchError, BatchOptions, BatchSummary, Progress, check_grid, read_grid};
use crate::grid::GridBase;
use crate::report::svg::{BarFigure, BarGroup, bar_figure};
use crate::report::{Share, label, metrics, summarize, variant_rank};
use crate::rows::{RowsError, read_csv_file};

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

/// One (variant, budget) group of one set.
#[derive(Debug, Clone)]
struct Cell {
    n_ok: usize,
    failed: usize,
    shares: Vec<Share>,
    /// Mean steps of the successful episodes, with a 95 % normal interval half-width.
    steps: Option<(f64, Option<f64>)>,
}

/// The mean and 95 % half-width (normal approximation; none below two values).
fn mean_interval(v: &[f64]) -> Option<(f64, Option<f64>)> {
    if v.is_empty() {
        return None;
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let half = (v.len() >= 2).then(|| {
        let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
        1.959_963_984_540_054 * (var / n).sqrt()
    });
    Some((mean, half))
}

/// The difference `a − b` of two shares with Newcombe's hybrid score interval (method 10),
/// from their Wilson intervals.
pub fn difference(a: &Share, b: &Share) -> (f64, f64, f64) {
    let d = a.p - b.p;
    let lo = d - ((a.p - a.lo).powi(2) + (b.hi - b.p).powi(2)).sqrt();
    let hi = d + ((a.hi - a.p).powi(2) + (b.p - b.lo).powi(2)).sqrt();
    (d, lo.max(-1.0), hi.min(1.0))
}

/// Per key, whether a row has the property.
type Flags = BTreeMap<String, bool>;

fn flags(rows: &[&BatchRow], f: &dyn Fn(&BatchRow) -> bool) -> Flags {
    rows.iter().map(|r| (r.key.clone(), f(r))).collect()
}

/// Episodes of both with the property here but not in `base`, and the reverse.
fn changed(here: &Flags, base: &Flags) -> (usize, usize) {
    let mut gained = 0;
    let mut lost = 0;
    for (k, &h) in here {
        if let Some(&b) = base.get(k) {
            gained += usize::from(h && !b);
            lost += usize::from(!h && b);
        }
    }
    (gained, lost)
}

/// A path as the report shows it: relative to the working folder when under it.
fn shown(p: &Path) -> String {
    std::env::current_dir()
        .ok()
        .and_then(|d| p.strip_prefix(d).ok().map(Path::to_path_buf))
        .unwrap_or_else(|| p.to_path_buf())
        .display()
        .to_string()
}

fn pct(p: f64) -> String {
    format!("{:.1}", p * 100.0)
}

/// Writes `study.md`, `study.svg` and `study.csv` of a study's sets from their results files
/// (a set without results yet counts no episodes).
pub fn write_study(out: &Path, study: &PreparedStudy) -> Result<StudyWritten, StudyError> {
    let eval_rules: Vec<String> = study
        .evaluation
        .rules
        .iter()
        .map(|(n, _, _)| n.clone())
        .collect();
    let mut all: Vec<Vec<BatchRow>> = Vec::with_capacity(study.sets.len());
    for set in &study.sets {
        let csv = set.dir.join("results.csv");
        all.push(if csv.exists() {
            read_csv_file(&csv)?.rows
        } else {
            Vec::new()
        });
    }
    // (variant, budget) groups in the report's order, from every set
    let mut groups: Vec<(String, u32)> = Vec::new();
    let mut stats = Vec::with_capacity(all.len());
    for rows in &all {
        let s = summarize(rows, &eval_rules);
        for g in &s {
            if !groups.contains(&(g.variant.clone(), g.iterations)) {
                groups.push((g.variant.clone(), g.iterations));
            }
        }
        stats.push(s);
    }
    groups.sort_by_key(|a| (variant_rank(&a.0), a.1));
    let cell = |si: usize, (v, it): &(String, u32)| -> Option<Cell> {
        let g = stats[si]
            .iter()
            .find(|g| &g.variant == v && g.iterations == *it)?;
        let steps: Vec<f64> = all[si]
            .iter()
            .filter(|r| &r.variant == v && r.iterations == *it && r.status == "ok")
            .filter(|r| r.reached_goal)
            .map(|r| r.steps as f64)
            .collect();
        Some(Cell {
            n_ok: g.ok,
            failed: g.failed,
            shares: metrics(g).into_iter().map(|(_, s)| s).collect(),
            steps: mean_interval(&steps),
        })
    };
    let titles: Vec<String> = std::iter::once("Collision".to_string())
        .chain(std::iter::once("Success".to_string()))
        .chain(eval_rules.iter().map(|r| crate::report::rule_title(r)))
        .collect();
    // per share, the property of a row (the same order as `metrics`)
    let property = |i: usize, r: &BatchRow| -> bool {
        match i {
            0 => r.collided,
            1 => r.reached_goal,
            k => r.count(&eval_rules[k - 2]) > 0,
        }
    };

    let mut md = String::new();
    let _ = writeln!(md, "# Rule-set study: {}\n", study.grid.name);
    let _ = writeln!(
        md,
        "Every episode of the grid `{}` was planned once per rule set below (its MCTS planners \
         optimise that set's rules) and evaluated with **{}** (`{}`), so the columns compare. \
         Shares are of the episodes that ran (status ok) with 95 % Wilson intervals; Δ is the \
         difference to the first set in percentage points with Newcombe's hybrid score interval, \
         and +a/−b counts the episodes (paired by scenario, variant, budget and seed) that gained \
         / lost the property against the first set. Steps to the goal: mean over the successful \
         episodes (0.2 s each) ± the 95 % normal half-width.\n",
        study.grid.name,
        study.evaluation.name,
        study.evaluation.file.display()
    );
    let _ = writeln!(md, "## Rule sets\n");
    let _ = writeln!(md, "| Set | Name | File | Description |");
    let _ = writeln!(md, "|---|---|---|---|");
    for s in &study.sets {
        let _ = writeln!(
            md,
            "| {} | {} | `{}` | {} |",
            s.label,
            s.name,
            shown(&s.file),
            s.description.replace('|', "\\|")
        );
    }
    let _ = writeln!(
        md,
        "\nWhere the sets' rules differ from the evaluation set's:\n"
    );
    let mut any = false;
    for s in &study.sets {
        for (name, formula, params) in &s.rules {
            let eval = study.evaluation.rules.iter().find(|(n, _, _)| n == name);
            let line = match eval {
                None => format!(
                    "not in the evaluation set: `{}`",
                    formula.replace('|', "\\|")
                ),
                Some((_, f, _)) if f != formula => {
                    format!("`{}`", formula.replace('|', "\\|"))
                }
                Some((_, _, p)) if p != params => {
                    let only = |a: &[String], b: &[String]| {
                        a.iter()
                            .filter(|x| !b.contains(x))
                            .cloned()
                            .collect::<Vec<_>>()
                            .join(", ")
                    };
                    format!(
                        "the same formula with {} (evaluation: {})",
                        only(params, p),
                        only(p, params)
                    )
                }
                Some(_) => continue,
            };
            any = true;
            let _ = writeln!(md, "- {} `{name}`: {line}", s.label);
        }
    }
    if !any {
        let _ = writeln!(md, "- nowhere: every set has the evaluation set's rules");
    }
    let _ = writeln!(md, "\n## Results\n");
    for gk in &groups {
        let _ = writeln!(md, "### {}, {} iterations\n", label(&gk.0), gk.1);
        let mut head = String::from("| Set | Episodes | Steps to the goal |");
        let mut rule = String::from("|---|---:|---:|");
        for t in &titles {
            let _ = write!(head, " {t} |");
            rule.push_str("---|");
        }
        let _ = writeln!(md, "{head}\n{rule}");
        let base = cell(0, gk);
        let rows_of = |si: usize| -> Vec<&BatchRow> {
            all[si]
                .iter()
                .filter(|r| r.variant == gk.0 && r.iterations == gk.1 && r.status == "ok")
                .collect()
        };
        let base_rows = rows_of(0);
        for (si, s) in study.sets.iter().enumerate() {
            let Some(c) = cell(si, gk) else {
                let _ = writeln!(md, "| {} | 0 | – |{}", s.label, " – |".repeat(titles.len()));
                continue;
            };
            let steps = match c.steps {
                None => "–".to_string(),
                Some((m, None)) => format!("{m:.1}"),
                Some((m, Some(h))) => format!("{m:.1} ± {h:.1}"),
            };
            let failed = if c.failed > 0 {
                format!(" ({} failed)", c.failed)
            } else {
                String::new()
            };
            let _ = write!(md, "| {} | {}{failed} | {steps} |", s.label, c.n_ok);
            let here_rows = rows_of(si);
            for (i, sh) in c.shares.iter().enumerate() {
                let _ = write!(md, " {} ({}/{})", sh.display(), sh.k, sh.n);
                if si > 0
                    && let Some(b) = base.as_ref().and_then(|b| b.shares.get(i))
                {
                    let (d, lo, hi) = difference(sh, b);
                    let (g, l) = changed(
                        &flags(&here_rows, &|r| property(i, r)),
                        &flags(&base_rows, &|r| property(i, r)),
                    );
                    let _ = write!(
                        md,
                        "<br>Δ {:+.1} pp [{}–{}], +{g}/−{l}",
                        d * 100.0,
                        pct(lo),
                        pct(hi)
                    );
                }
                md.push_str(" |");
            }
            md.push('\n');
        }
        md.push('\n');
    }
    let _ = writeln!(md, "## Files\n");
    for s in &study.sets {
        let _ = writeln!(
            md,
            "- {}: `{}` (and its `.parquet` and `.settings.json`)",
            s.label,
            shown(&s.dir.join("results.csv"))
        );
    }
    let _ = writeln!(
        md,
        "- every set's rows in one file: `study.csv` (the column `planner_rules` names the set)"
    );
    // the figure: a group per (variant, budget), a bar per set
    let bar_groups: Vec<BarGroup> = groups
        .iter()
        .map(|gk| BarGroup {
            label: format!("{} {}", label(&gk.0), gk.1),
            bars: (0..study.sets.len())
                .map(|si| cell(si, gk).map(|c| c.shares))
                .collect(),
        })
        .collect();
    let legend: Vec<String> = study.sets.iter().map(|s| s.label.clone()).collect();
    let n_ok: usize = stats.iter().flatten().map(|g| g.ok).sum();
    let svg = bar_figure(&BarFigure {
        title: &format!(
            "Rule-set study {}: shares per variant and budget, one bar per planner rule set, evaluated with {} (95 % Wilson CI)",
            study.grid.name, study.evaluation.name
        ),
        legend: &legend,
        panels: &titles,
        groups: &bar_groups,
        footer: &format!(
            "Bars: share of the episodes that ran (status ok; {n_ok} in all, every set); whiskers: 95 % Wilson score interval."
        ),
    });
    // the raw rows
    let mut csv = String::from(
        "planner_rules,key,scenario_set,scenario,variant,iterations,seed,status,outcome,collided,reached_goal,steps",
    );
    for r in &eval_rules {
        let _ = write!(csv, ",violations_{r}");
    }
    csv.push_str(",final_digest\n");
    for (si, rows) in all.iter().enumerate() {
        for r in rows {
            let quoted = |s: &str| {
                if s.contains([',', '"', '\n']) {
                    format!("\"{}\"", s.replace('"', "\"\""))
                } else {
                    s.to_string()
                }
            };
            let _ = write!(
                csv,
                "{},{},{},{},{},{},{},{},{},{},{},{}",
                quoted(&study.sets[si].label),
                quoted(&r.key),
                quoted(&r.scenario_set),
                quoted(&r.scenario),
                quoted(&r.variant),
                r.iterations,
                r.seed,
                r.status,
                r.outcome,
                r.collided,
                r.reached_goal,
                r.steps
            );
            for rule in &eval_rules {
                let _ = write!(csv, ",{}", r.count(rule));
            }
            let _ = writeln!(csv, ",{}", r.final_digest);
        }
    }
    std::fs::create_dir_all(out).map_err(io(format!("cannot create {}", out.display())))?;
    let write = |name: &str, text: &str| -> Result<PathBuf, StudyError> {
        let p = out.join(name);
        std::fs::write(&p, text).map_err(io(format!("cannot write {}", p.display())))?;
        Ok(p)
    };
    Ok(StudyWritten {
        markdown: write("study.md", &md)?,
        svg: write("study.svg", &svg)?,
        csv: write("study.csv", &csv)?,
        rows: all.iter().map(Vec::len).sum(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn newcombe_interval_of_a_hand_example() {
        // Newcombe (1998), table II, example (a): 56/70 against 48/80: d = 0.2, the hybrid
        // score interval 0.0524 to 0.3339
        let (d, lo, hi) = difference(&Share::wilson(56, 70), &Share::wilson(48, 80));
        assert!((d - 0.2).abs() < 1e-12);
        assert!((lo - 0.0524).abs() < 5e-4, "{lo}");
        assert!((hi - 0.3339).abs() < 5e-4, "{hi}");
        // equal shares: an interval around zero
        let (d, lo, hi) = difference(&Share::wilson(3, 10), &Share::wilson(3, 10));
        assert_eq!(d, 0.0);
        assert!(lo < 0.0 && hi > 0.0);
    }

    #[test]
    fn paired_changes_count_both_ways_and_only_common_keys() {
        let here: Flags = [("a", true), ("b", false), ("c", true), ("x", true)]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect();
        let base: Flags = [("a", false), ("b", true), ("c", true), ("y", false)]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect();
        assert_eq!(changed(&here, &base), (1, 1));
    }

    #[test]
    fn mean_interval_of_known_values() {
        assert_eq!(mean_interval(&[]), None);
        assert_eq!(mean_interval(&[4.0]), Some((4.0, None)));
        let (m, h) = mean_interval(&[1.0, 2.0, 3.0, 4.0]).unwrap();
        assert_eq!(m, 2.5);
        // s = sqrt(5/3), half = 1.96 s / 2
        assert!((h.unwrap() - 1.959_963_984_540_054 * (5.0f64 / 3.0).sqrt() / 2.0).abs() < 1e-12);
    }
}

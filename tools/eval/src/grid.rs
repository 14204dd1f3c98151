//! The jobs of a batch grid and their shards.
//!
//! Jobs are enumerated in a fixed order (set, scenario file, variant, iterations, seed) and
//! named by a key; `--shard i/n` (or `--shards n` with the index from `JOB_COMPLETION_INDEX`,
//! Kubernetes Indexed Jobs, or `SLURM_ARRAY_TASK_ID`, Slurm arrays) keeps the jobs whose index
//! is `i` modulo `n`: the shards partition the grid exactly.

use std::path::{Path, PathBuf};

use rulesim_schemas::batch::GridFile;
use rulesim_schemas::variant::LoadVariantsError;
use rulesim_schemas::{PlannerSpec, PlannerSpecError, VariantSet};

/// One episode of the grid.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Job {
    /// Unique key (`set/stem/variant/iterations/seed`).
    pub key: String,
    /// The scenario set as written in the grid.
    pub set: String,
    /// The scenario file.
    pub file: PathBuf,
    /// The grid's name of the planner (a variant's name, or a built-in planner such as `idm`,
    /// `mobil` or `script:PATH`, as `--planner` takes them): the result row's `variant` column.
    pub variant: String,
    /// The planner that runs it.
    pub planner: PlannerSpec,
    /// The grid's `iterations` value of this job: an MCTS planner's budget per planning step,
    /// and the row's `iterations` column for every planner (the grid's axis, which a planner
    /// that does not search ignores).
    pub iterations: u32,
    /// Episode seed.
    pub seed: u64,
}

/// Why the jobs of a grid or a shard could not be named.
#[derive(Debug, thiserror::Error)]
pub enum GridError {
    /// A variant is not a planner a planner process runs.
    #[error(transparent)]
    Planner(#[from] PlannerSpecError),
    /// The grid's variants file or an added one is refused.
    #[error(transparent)]
    Variants(#[from] LoadVariantsError),
    /// A scenario set folder cannot be listed or holds no scenarios.
    #[error("scenario set {set}: {source}")]
    Set {
        /// The set as written.
        set: String,
        /// What is wrong with its folder.
        source: ScenarioSetError,
    },
    /// A shard that is not a slice of the grid.
    #[error("{0}")]
    Shard(String),
}

/// Why a folder is not a scenario set.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioSetError {
    /// The folder cannot be listed.
    #[error("cannot list {dir}: {cause}")]
    List {
        /// The folder.
        dir: String,
        /// The I/O error.
        cause: std::io::Error,
    },
    /// The folder holds no scenario file.
    #[error("{dir} holds no *.toml scenario files")]
    Empty {
        /// The folder.
        dir: String,
    },
}

/// The scenario set of a folder: its `*.toml` files, sorted by name, at least one. The one
/// door from a folder to a scenario set: a grid's `scenario_sets`, `rulesim run --scenario DIR`,
/// `rules lint --scenarios DIR` and an evaluation daemon's snapshot list it here.
pub fn scenario_files(dir: &Path) -> Result<Vec<PathBuf>, ScenarioSetError> {
    let shown = || dir.display().to_string();
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|cause| ScenarioSetError::List {
            dir: shown(),
            cause,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(ScenarioSetError::Empty { dir: shown() });
    }
    Ok(files)
}

/// A slice of the grid: jobs whose index is `index` modulo `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 0-based.
    pub index: usize,
    /// At least 1.
    pub count: usize,
}

impl Shard {
    /// The whole grid.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `i/n`.
    pub fn parse(s: &str) -> Result<Shard, GridError> {
        let bad = |what: String| GridError::Shard(format!("--shard '{s}': {what}"));
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| bad("expected INDEX/COUNT, e.g. 0/4".into()))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| bad(format!("'{i}' is not an index")))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| bad(format!("'{n}' is not a count")))?;
        Shard::new(index, count).map_err(|e| bad(e.to_string()))
    }

    /// The shard `index` of `count`.
    pub fn new(index: usize, count: usize) -> Result<Shard, GridError> {
        if count == 0 || index >= count {
            return Err(GridError::Shard(format!(
                "the shard index must be below the shard count (got {index}/{count})"
            )));
        }
        Ok(Shard { index, count })
    }

    /// `--shards n`: the index from the scheduler's environment.
    pub fn from_env(count: Option<usize>) -> Result<Shard, GridError> {
        let var = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
        let (name, index) = match (var("JOB_COMPLETION_INDEX"), var("SLURM_ARRAY_TASK_ID")) {
            (Some(i), _) => ("JOB_COMPLETION_INDEX", i),
            (None, Some(i)) => ("SLURM_ARRAY_TASK_ID", i),
            (None, None) => {
                return Err(GridError::Shard(
                    "--shards needs the shard index from JOB_COMPLETION_INDEX (Kubernetes Indexed Job) or SLURM_ARRAY_TASK_ID (Slurm array); neither is set (use --shard INDEX/COUNT)".into(),
                ));
            }
        };
        let index: usize = index
            .parse()
            .map_err(|_| GridError::Shard(format!("{name}='{index}' is not an index")))?;
        let count = match count.or_else(|| var("SLURM_ARRAY_TASK_COUNT")?.parse().ok()) {
            Some(c) => c,
            None => {
                return Err(GridError::Shard(format!(
                    "--shards COUNT is needed with {name}"
                )));
            }
        };
        Shard::new(index, count)
    }

    /// The file name suffix of this shard's results.
    pub fn suffix(self) -> String {
        if self.count == 1 {
            String::new()
        } else {
            format!("-shard-{}-of-{}", self.index, self.count)
        }
    }
}

/// The folder a grid's paths are relative to, and where they resolve: the grid file's own
/// folder, or, for an evaluation daemon's job, its snapshot's copy of it, with the absolute
/// paths of the grid that lay under the submitter's folder `from` resolved under the snapshot's
/// `to` (the grid's text, and so its rows' keys, stay as submitted).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GridBase {
    dir: PathBuf,
    moved: Option<(PathBuf, PathBuf)>,
}

impl GridBase {
    /// Paths relative to `dir`, absolute ones as they are.
    pub fn new(dir: impl Into<PathBuf>) -> GridBase {
        GridBase {
            dir: dir.into(),
            moved: None,
        }
    }

    /// The same, with absolute paths under `from` resolved under `to`.
    pub fn moved(self, from: impl Into<PathBuf>, to: impl Into<PathBuf>) -> GridBase {
        GridBase {
            moved: Some((from.into(), to.into())),
            ..self
        }
    }

    /// The folder relative paths are relative to.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// A path the grid names, resolved.
    pub fn join(&self, p: impl AsRef<Path>) -> PathBuf {
        let p = p.as_ref();
        match &self.moved {
            Some((from, to)) if p.is_absolute() => match p.strip_prefix(from) {
                Ok(rest) => to.join(rest),
                Err(_) => p.to_path_buf(),
            },
            _ => self.dir.join(p),
        }
    }
}

impl From<PathBuf> for GridBase {
    fn from(dir: PathBuf) -> GridBase {
        GridBase::new(dir)
    }
}

/// The variants a grid's planners are named from: the bundled ones, the grid's
/// `variants_file` (relative to `base`, the grid file's folder), then the `extra` files (the
/// command line's `--variants`).
pub fn grid_variants(
    grid: &GridFile,
    base: &GridBase,
    extra: &[PathBuf],
) -> Result<VariantSet, GridError> {
    let files: Vec<PathBuf> = grid
        .variants_file
        .iter()
        .map(|f| base.join(f))
        .chain(extra.iter().cloned())
        .collect();
    Ok(VariantSet::load(&files)?)
}

/// The planner a grid names `name` with the budget `iterations`: the command line's parse
/// (`rulesim_planners::parse`: a built-in planner, or a variant of `variants`), an MCTS
/// planner with the grid's budget and the set's added variants files (a budget in the name is
/// refused: the grid's `iterations` give them), a file argument (`script:PATH`) relative to
/// the grid's folder.
pub fn grid_planner(
    name: &str,
    iterations: u32,
    variants: &VariantSet,
    base: &GridBase,
) -> Result<PlannerSpec, PlannerSpecError> {
    match rulesim_planners::parse(name, variants)? {
        PlannerSpec::Mcts(mut m) => {
            if m.iterations.is_some() {
                return Err(PlannerSpecError::GridBudget(name.to_string()));
            }
            variants.get(m.variant())?;
            m.iterations = Some(iterations);
            m.variants = variants.added_files().to_vec();
            Ok(PlannerSpec::Mcts(m))
        }
        spec => Ok(match rulesim_planners::builtin::file_arg(&spec) {
            Some(f) => PlannerSpec::Builtin {
                name: rulesim_planners::builtin::row(&spec)?.name.to_string(),
                arg: Some(base.join(f).display().to_string()),
            },
            None => spec,
        }),
    }
}

/// The jobs of a grid (paths relative to `base`, the grid file's folder), in the fixed order;
/// its planners are named as [`grid_planner`] reads them.
pub fn jobs(
    grid: &GridFile,
    base: &GridBase,
    variants: &VariantSet,
) -> Result<Vec<Job>, GridError> {
    for v in &grid.variants {
        grid_planner(v, 1, variants, base)?;
    }
    let mut out = Vec::new();
    for set in &grid.scenario_sets {
        let mut files = scenario_files(&base.join(set)).map_err(|source| GridError::Set {
            set: set.clone(),
            source,
        })?;
        if let Some(n) = grid.limit {
            files = pick(files, n, grid.spread);
        }
        for f in &files {
            let stem = f.file_stem().unwrap_or_default().to_string_lossy();
            for v in &grid.variants {
                for &it in &grid.iterations {
                    for &seed in &grid.seeds {
                        out.push(Job {
                            key: format!("{set}/{stem}/{v}/{it}/{seed}"),
                            set: set.clone(),
                            file: f.clone(),
                            variant: v.clone(),
                            planner: grid_planner(v, it, variants, base)?,
                            iterations: it,
                            seed,
                        });
                    }
                }
            }
        }
    }
    Ok(out)
}

/// `n` of `files`: the first `n`, or with `spread` file `i * len / n` for each `i < n`
/// (distinct and in order while `n <= len`; all of them when `n >= len`).
fn pick(files: Vec<PathBuf>, n: usize, spread: bool) -> Vec<PathBuf> {
    let len = files.len();
    if n >= len {
        return files;
    }
    if !spread {
        return files.into_iter().take(n).collect();
    }
    (0..n).map(|i| files[i * len / n].clone()).collect()
}

/// The jobs of one shard.
pub fn shard_jobs(all: Vec<Job>, shard: Shard) -> Vec<Job> {
    all.into_iter()
        .enumerate()
        .filter(|(i, _)| i % shard.count == shard.index)
        .map(|(_, j)| j)
        .collect()
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeSet;

    use super::*;

    fn grid(sets: &[&str], limit: Option<usize>) -> GridFile {
        GridFile {
            name: "t".into(),
            scenario_sets: sets.iter().map(|s| s.to_string()).collect(),
            variants: vec!["sa".into(), "sa-lex-zip-sd".into()],
            iterations: vec![200, 1000],
            seeds: vec![0, 1, 2],
            limit,
            spread: false,
            rules: None,
            variants_file: None,
            planner_set: Vec::new(),
            behavior: None,
        }
    }

    #[test]
    fn a_spread_limit_takes_scenarios_across_the_whole_set() {
        let files: Vec<PathBuf> = (0..10).map(|i| PathBuf::from(format!("s{i:02}"))).collect();
        let names = |v: Vec<PathBuf>| -> Vec<String> {
            v.iter().map(|p| p.display().to_string()).collect()
        };
        assert_eq!(names(pick(files.clone(), 3, false)), ["s00", "s01", "s02"]);
        assert_eq!(names(pick(files.clone(), 3, true)), ["s00", "s03", "s06"]);
        assert_eq!(
            names(pick(files.clone(), 4, true)),
            ["s00", "s02", "s05", "s07"]
        );
        assert_eq!(pick(files.clone(), 10, true), files);
        assert_eq!(pick(files.clone(), 12, true), files);
        // on the bundled hand set: first and spread differ, both give distinct scenarios
        let mut g = grid(&["scenarios/hand"], Some(3));
        let first = jobs(&g, &GridBase::new(root()), VariantSet::bundled()).unwrap();
        g.spread = true;
        let spread = jobs(&g, &GridBase::new(root()), VariantSet::bundled()).unwrap();
        assert_eq!(first.len(), spread.len());
        assert_eq!(first[0].file, spread[0].file);
        assert_ne!(first.last().unwrap().file, spread.last().unwrap().file);
        let distinct: BTreeSet<&PathBuf> = spread.iter().map(|j| &j.file).collect();
        assert_eq!(distinct.len(), 3);
    }

    fn root() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
    }

    #[test]
    fn jobs_are_ordered_unique_and_shards_partition_them() {
        let all = jobs(
            &grid(&["scenarios/hand"], Some(4)),
            &GridBase::new(root()),
            VariantSet::bundled(),
        )
        .unwrap();
        assert_eq!(all.len(), 4 * 2 * 2 * 3);
        let keys: BTreeSet<&str> = all.iter().map(|j| j.key.as_str()).collect();
        assert_eq!(keys.len(), all.len(), "keys are unique");
        for n in 1..=5 {
            let mut seen = Vec::new();
            for i in 0..n {
                seen.extend(shard_jobs(all.clone(), Shard::new(i, n).unwrap()));
            }
            seen.sort_by(|a, b| a.key.cmp(&b.key));
            let mut want = all.clone();
            want.sort_by(|a, b| a.key.cmp(&b.key));
            assert_eq!(seen, want, "{n} shards cover the grid exactly once");
        }
        assert_eq!(
            all[0].key, "scenarios/hand/hand_01_single_merge/sa/200/0",
            "{:?}",
            all[0]
        );
        assert_eq!(all[0].planner.to_string(), "mcts:sa:200");
    }

    #[test]
    fn bad_grids_and_shards_are_explained() {
        let mut g = grid(&["scenarios/hand"], None);
        g.variants.push("sa-lexx".into());
        let e = jobs(&g, &GridBase::new(root()), VariantSet::bundled())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("unknown planner 'sa-lexx', expected idm,"),
            "{e}"
        );
        assert!(e.contains("or a variant's name (sa, sa-lex,"), "{e}");
        // a grid's budgets are its `iterations`
        g.variants = vec!["mcts:sa:5".into()];
        let e = jobs(&g, &GridBase::new(root()), VariantSet::bundled())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("the grid's `iterations` give the budgets"),
            "{e}"
        );
        let e = jobs(
            &grid(&["scenarios/nope"], None),
            &GridBase::new(root()),
            VariantSet::bundled(),
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("scenario set scenarios/nope: cannot list"),
            "{e}"
        );
        assert!(Shard::parse("2/2").is_err());
        assert!(Shard::parse("x/2").is_err());
        assert_eq!(Shard::parse("1/3").unwrap(), Shard { index: 1, count: 3 });
        assert_eq!(Shard::parse("1/3").unwrap().suffix(), "-shard-1-of-3");
        let e = Shard::parse("2/2").unwrap_err().to_string();
        assert!(e.starts_with("--shard '2/2': the shard index"), "{e}");
    }
}

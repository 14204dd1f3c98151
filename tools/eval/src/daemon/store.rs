//! The daemon's data folder: one lock, one folder per job with a snapshot of its inputs, its
//! rows and report, and its state (`job.json`, replaced atomically).
//!
//! ```text
//! DIR/evald.lock             held while a daemon runs on DIR (a second one is refused)
//! DIR/jobs/000001/job.json   the job's record (state, what was submitted, episodes)
//! DIR/jobs/000001/input/...  the grid and every file it reads, at their places relative to
//!                            the deepest folder holding them all (`JobRecord::input_root`)
//! DIR/jobs/000001/out/...    results.csv, results.parquet, results.settings.json, report.*
//! ```

use std::collections::BTreeSet;
use std::fs::File;
use std::io::Write as _;
use std::path::{Component, Path, PathBuf};

use rulesim_schemas::ScenarioFile;
use rulesim_schemas::SourceText;
use rulesim_schemas::wire::{JobInfo, JobState, JobSubmission};
use serde::{Deserialize, Serialize};

use super::DaemonError;
use crate::batch::{check_grid, read_grid};
use crate::grid::{Shard, shard_jobs};

/// What the daemon keeps of a job (`job.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JobRecord {
    /// The job's id.
    pub id: u64,
    /// Where it is.
    pub state: JobState,
    /// The grid file as submitted (absolute).
    pub grid: String,
    /// The snapshot's grid file, relative to the job's folder.
    pub input_grid: String,
    /// The submitter's folder the snapshot (`input/`) is a copy of: the grid's absolute paths
    /// under it resolve into the snapshot.
    pub input_root: String,
    /// MCTS overrides after the grid's own.
    pub sets: Vec<String>,
    /// Added variants files, relative to the job's folder (in the snapshot).
    pub variants: Vec<String>,
    /// Search threads per MCTS planner process.
    pub threads: u32,
    /// The slice of the grid it runs (`None`: all of it).
    #[serde(default)]
    pub shard: Option<String>,
    /// Episodes of the grid (of its shard).
    pub episodes: u64,
    /// Why it failed.
    pub error: Option<String>,
}

impl JobRecord {
    /// The slice of the grid it runs.
    pub fn shard(&self) -> Shard {
        self.shard
            .as_deref()
            .and_then(|s| Shard::parse(s).ok())
            .unwrap_or(Shard::ALL)
    }
}

/// The data folder of one daemon, locked while it is open.
#[derive(Debug)]
pub struct Store {
    root: PathBuf,
    // held until the store is dropped (the kernel releases it when the process dies)
    _lock: File,
}

impl Store {
    /// Opens (creating) a data folder and takes its lock; another daemon holding it is an
    /// error. Removes what an interrupted submission left.
    pub fn open(root: &Path) -> Result<Store, DaemonError> {
        let io = |what: String| move |cause| DaemonError::Io { what, cause };
        std::fs::create_dir_all(root.join("jobs"))
            .map_err(io(format!("cannot create {}", root.join("jobs").display())))?;
        let root = root
            .canonicalize()
            .map_err(io(format!("cannot resolve {}", root.display())))?;
        let path = root.join("evald.lock");
        let mut lock = File::options()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(&path)
            .map_err(io(format!("cannot open {}", path.display())))?;
        match lock.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let holder = std::fs::read_to_string(&path).unwrap_or_default();
                return Err(DaemonError::Locked {
                    dir: root.display().to_string(),
                    holder: holder.trim().to_string(),
                });
            }
            Err(std::fs::TryLockError::Error(cause)) => {
                return Err(DaemonError::Io {
                    what: format!("cannot lock {}", path.display()),
                    cause,
                });
            }
        }
        lock.set_len(0)
            .and_then(|()| write!(lock, "pid {}", std::process::id()))
            .map_err(io(format!("cannot write {}", path.display())))?;
        let store = Store { root, _lock: lock };
        for e in std::fs::read_dir(store.root.join("jobs"))
            .into_iter()
            .flatten()
            .flatten()
        {
            if e.file_name().to_string_lossy().starts_with(".new-") {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
        Ok(store)
    }

    /// The data folder (absolute).
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// A job's folder.
    pub fn folder(&self, id: u64) -> PathBuf {
        self.root.join("jobs").join(format!("{id:06}"))
    }

    /// Every job, oldest first.
    pub fn list(&self) -> Result<Vec<JobRecord>, DaemonError> {
        let dir = self.root.join("jobs");
        let mut ids: Vec<u64> = std::fs::read_dir(&dir)
            .map_err(|cause| DaemonError::Io {
                what: format!("cannot list {}", dir.display()),
                cause,
            })?
            .flatten()
            .filter_map(|e| e.file_name().to_str().and_then(|n| n.parse().ok()))
            .collect();
        ids.sort_unstable();
        ids.into_iter().map(|id| self.load(id)).collect()
    }

    /// One job's record.
    pub fn load(&self, id: u64) -> Result<JobRecord, DaemonError> {
        let path = self.folder(id).join("job.json");
        let text = std::fs::read_to_string(&path).map_err(|_| DaemonError::NoJob(id))?;
        serde_json::from_str(&text).map_err(|e| DaemonError::Record {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }

    /// Replaces a job's record (written beside it, then renamed over it: a crash leaves the
    /// old or the new one, never half of one).
    pub fn save(&self, r: &JobRecord) -> Result<(), DaemonError> {
        write_record(&self.folder(r.id), r)
    }

    /// Checks a submission as `rulesim batch` checks a grid, then copies the grid and every
    /// file it reads into a new job's folder and queues it. Nothing is queued when a check
    /// fails.
    pub fn submit(&self, s: &JobSubmission) -> Result<JobRecord, DaemonError> {
        let cwd = Path::new(&s.cwd);
        let abs = |p: &str| {
            let p = Path::new(p);
            if p.is_absolute() {
                p.to_path_buf()
            } else {
                cwd.join(p)
            }
        };
        let grid_path = abs(&s.grid);
        let variants: Vec<PathBuf> = s.variants.iter().map(|v| abs(v)).collect();
        let (grid, base) = read_grid(&grid_path)?;
        let all = check_grid(&grid, &grid_path, &base, &s.sets, &variants, None)?;
        let shard = s
            .shard
            .as_deref()
            .map(Shard::parse)
            .transpose()?
            .unwrap_or(Shard::ALL);
        let episodes = shard_jobs(all.clone(), shard).len() as u64;

        // the grid and what it reads: its rule set, variants files, planners' files, every scenario of its sets
        // (all of them: `limit` picks among them) and every scenario's map
        let mut files: BTreeSet<PathBuf> = BTreeSet::new();
        files.insert(grid_path.clone());
        files.extend(grid.rules.iter().map(|r| base.join(r)));
        files.extend(grid.variants_file.iter().map(|f| base.join(f)));
        files.extend(variants.iter().cloned());
        // the files the grid's planners take as their argument (`script:PATH`), resolved
        files.extend(
            all.iter()
                .filter_map(|j| rulesim_planners::builtin::file_arg(&j.planner))
                .map(PathBuf::from),
        );
        for set in &grid.scenario_sets {
            let listed = crate::grid::scenario_files(&base.join(set)).map_err(|source| {
                crate::grid::GridError::Set {
                    set: set.clone(),
                    source,
                }
            })?;
            for f in listed {
                files.insert(scenario_map(&f)?);
                files.insert(f);
            }
        }
        let files: Vec<PathBuf> = files
            .into_iter()
            .map(|f| {
                f.canonicalize().map_err(|cause| DaemonError::Io {
                    what: format!("cannot resolve {}", f.display()),
                    cause,
                })
            })
            .collect::<Result<_, _>>()?;
        let common = common_ancestor(&files);
        let rel =
            |f: &Path| -> PathBuf { Path::new("input").join(f.strip_prefix(&common).unwrap_or(f)) };

        let id = self.list()?.last().map_or(1, |r| r.id + 1);
        let tmp = self.root.join("jobs").join(format!(".new-{id:06}"));
        let _ = std::fs::remove_dir_all(&tmp);
        for f in &files {
            let to = tmp.join(rel(f));
            if let Some(d) = to.parent() {
                std::fs::create_dir_all(d).map_err(|cause| DaemonError::Io {
                    what: format!("cannot create {}", d.display()),
                    cause,
                })?;
            }
            std::fs::copy(f, &to).map_err(|cause| DaemonError::Io {
                what: format!("cannot copy {} to {}", f.display(), to.display()),
                cause,
            })?;
        }
        let canon = |p: &Path| p.canonicalize().unwrap_or_else(|_| p.to_path_buf());
        let record = JobRecord {
            id,
            state: JobState::Queued,
            grid: grid_path.display().to_string(),
            input_grid: rel(&canon(&grid_path)).display().to_string(),
            input_root: common.display().to_string(),
            sets: s.sets.clone(),
            variants: variants
                .iter()
                .map(|v| rel(&canon(v)).display().to_string())
                .collect(),
            threads: s.threads.max(1),
            shard: s.shard.clone(),
            episodes,
            error: None,
        };
        write_record(&tmp, &record)?;
        let dest = self.folder(id);
        std::fs::rename(&tmp, &dest).map_err(|cause| DaemonError::Io {
            what: format!("cannot rename {} to {}", tmp.display(), dest.display()),
            cause,
        })?;
        Ok(record)
    }

    /// What the wire reports of a job: its record, its rows so far, and the rate of this run.
    pub fn info(&self, r: &JobRecord, rate_per_min: Option<f64>) -> JobInfo {
        let folder = self.folder(r.id);
        let csv = folder
            .join("out")
            .join(format!("results{}.csv", r.shard().suffix()));
        let (done, failed) = crate::rows::read_csv_file(&csv)
            .map(|f| {
                let failed = f.rows.iter().filter(|r| r.status == "failed").count();
                (f.rows.len() as u64, failed as u64)
            })
            .unwrap_or((0, 0));
        let report = folder.join("out").join("report.md");
        let report = report.is_file().then_some(report);
        let left = r.episodes.saturating_sub(done);
        JobInfo {
            id: r.id,
            state: r.state,
            grid: r.grid.clone(),
            folder: folder.display().to_string(),
            episodes: r.episodes,
            done,
            failed,
            rate_per_min,
            eta_s: rate_per_min
                .filter(|r| *r > 0.0 && left > 0)
                .map(|r| left as f64 / r * 60.0),
            results: csv.display().to_string(),
            report: report.map(|r| r.display().to_string()),
            error: r.error.clone(),
        }
    }
}

fn write_record(folder: &Path, r: &JobRecord) -> Result<(), DaemonError> {
    let path = folder.join("job.json");
    let tmp = folder.join(".job.json.tmp");
    let text = serde_json::to_string_pretty(r).unwrap_or_default() + "\n";
    std::fs::write(&tmp, text)
        .and_then(|()| std::fs::rename(&tmp, &path))
        .map_err(|cause| DaemonError::Io {
            what: format!("cannot write {}", path.display()),
            cause,
        })
}

/// The map file a scenario file names (relative to the scenario's folder).
fn scenario_map(scenario: &Path) -> Result<PathBuf, DaemonError> {
    let text = rulesim_schemas::input::read_text(scenario, rulesim_schemas::input::MAX_TEXT_BYTES)
        .map_err(|cause| DaemonError::Io {
            what: format!("cannot read {}", scenario.display()),
            cause,
        })?;
    let parsed = ScenarioFile::parse(&SourceText::new(scenario.display().to_string(), text))?;
    Ok(scenario
        .parent()
        .unwrap_or(Path::new("."))
        .join(parsed.map.get_ref()))
}

/// The deepest folder that holds every file of `files` (absolute paths).
fn common_ancestor(files: &[PathBuf]) -> PathBuf {
    let mut common: Vec<Component<'_>> = match files.first().and_then(|f| f.parent()) {
        Some(d) => d.components().collect(),
        None => return PathBuf::from("/"),
    };
    for f in &files[1..] {
        let dir: Vec<Component<'_>> = f
            .parent()
            .map(|d| d.components().collect())
            .unwrap_or_default();
        let n = common.iter().zip(&dir).take_while(|(a, b)| a == b).count();
        common.truncate(n);
    }
    common.iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_common_ancestor_is_the_deepest_shared_folder() {
        let p = |s: &str| PathBuf::from(s);
        assert_eq!(
            common_ancestor(&[p("/a/b/grid.toml"), p("/a/s/x/1.toml"), p("/a/b/c/r.toml")]),
            p("/a")
        );
        assert_eq!(
            common_ancestor(&[p("/a/b/g.toml"), p("/a/b/h.toml")]),
            p("/a/b")
        );
        assert_eq!(common_ancestor(&[p("/a/g.toml"), p("/z/h.toml")]), p("/"));
    }
}

//! The report of a batch: merges result-row files (CSV or Parquet shards of one batch, of any
//! result-row version the `rows` module reads) by key and writes `report.md` (tables with 95 %
//! Wilson intervals; [`markdown`]) and `report.svg` (the paper's benchmark figure: one panel
//! per share, [`svg`]). The shares ([`metrics`]) are collision and success, then one per rule
//! of the results' rule set, in its column order (rules of several files: in the order they
//! first appear): the episodes with at least one violation of it. Both take their numbers
//! from [`summarize`]. Variants are labelled and ordered as the bundled `rulesim_schemas::VariantSet` says
//! (an added variant after the bundled ones, labelled as the variants files recorded with the
//! results say, else by its name).

pub mod markdown;
pub mod svg;
#[cfg(test)]
mod tests;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Component, Path, PathBuf};

use rulesim_schemas::VariantSet;
use rulesim_schemas::batch::BatchRow;

use crate::rows::{RowsError, read_results};

pub use markdown::{markdown, markdown_with};
pub use svg::svg;

/// The label of a result row's variant: a bundled variant's label, else the name itself.
pub fn label(variant: &str) -> String {
    VariantSet::bundled().label(variant)
}

/// Sort key: bundled variants in the paper's order, then others by name.
pub(crate) fn variant_rank(variant: &str) -> (usize, String) {
    VariantSet::bundled().rank(variant)
}

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// No input.
    #[error("name at least one results file (.csv or .parquet)")]
    NoFiles,
    /// A results file does not read.
    #[error(transparent)]
    Rows(#[from] RowsError),
    /// The output folder or a file in it.
    #[error("{what}: {cause}")]
    Io {
        /// What was attempted, e.g. "writing out/report.md".
        what: String,
        /// The I/O error.
        cause: std::io::Error,
    },
}

/// What [`write`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Written {
    /// Episodes after merging.
    pub episodes: usize,
    /// (variant, iterations) groups.
    pub groups: usize,
    /// The Markdown report.
    pub markdown: PathBuf,
    /// The figure.
    pub svg: PathBuf,
}

/// z for a two-sided 95 % interval.
const Z95: f64 = 1.959_963_984_540_054;

/// A share `k / n` with its 95 % Wilson score interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Share {
    /// Episodes with the property.
    pub k: usize,
    /// Episodes.
    pub n: usize,
    /// `k / n` (0 when `n = 0`).
    pub p: f64,
    /// Lower bound of the interval.
    pub lo: f64,
    /// Upper bound of the interval.
    pub hi: f64,
}

impl Share {
    /// `k` of `n` with the Wilson score interval (`[0, 1]` when `n = 0`).
    pub fn wilson(k: usize, n: usize) -> Share {
        if n == 0 {
            return Share {
                k,
                n,
                p: 0.0,
                lo: 0.0,
                hi: 1.0,
            };
        }
        let nf = n as f64;
        let p = k as f64 / nf;
        let z2 = Z95 * Z95;
        let denom = 1.0 + z2 / nf;
        let center = (p + z2 / (2.0 * nf)) / denom;
        let half = Z95 * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt() / denom;
        // exact at the ends (the formula gives 1 - 1e-16 for k = n)
        Share {
            k,
            n,
            p,
            lo: if k == 0 {
                0.0
            } else {
                (center - half).max(0.0)
            },
            hi: if k >= n {
                1.0
            } else {
                (center + half).min(1.0)
            },
        }
    }

    /// `p % [lo–hi]`, one decimal.
    pub fn display(&self) -> String {
        if self.n == 0 {
            return "–".into();
        }
        format!(
            "{:.1} % [{:.1}–{:.1}]",
            self.p * 100.0,
            self.lo * 100.0,
            self.hi * 100.0
        )
    }
}

/// The statistics of one (variant, iterations) group.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupStats {
    /// Variant name.
    pub variant: String,
    /// What the report calls it ([`label`], or the recorded variants files' label).
    pub label: String,
    /// Iterations per planning step.
    pub iterations: u32,
    /// Rows (ok + failed).
    pub n: usize,
    /// Episodes that ran (`status = ok`): the denominator of every share.
    pub ok: usize,
    /// Failed rows.
    pub failed: usize,
    /// The ego collided.
    pub collision: Share,
    /// The ego reached its goal.
    pub success: Share,
    /// Per rule of the report, in its order: episodes with at least one violation of it (over
    /// the ok episodes whose rows have the rule).
    pub rules: Vec<(String, Share)>,
    /// Per rule of the report, in its order: the episodes whose initial state (tick 0) already
    /// violates it and those with a violation of it that began later (every rule gets the
    /// split; for the safe distance it is the paper's explanation of the violations that
    /// remain). `None` unless the recording of every ok episode was read (recordings of
    /// rulesim before version 3 evaluated no initial state).
    pub starts: Option<Vec<RuleStart>>,
    /// Mean of the episodes' mean planning times (ms); `None` without ok episodes.
    pub planning_ms_mean: Option<f64>,
    /// Failed rows: key and reason.
    pub failures: Vec<(String, String)>,
}

impl GroupStats {
    /// The share of episodes that violated `rule`, if the report has the rule.
    pub fn rule(&self, rule: &str) -> Option<Share> {
        self.rules.iter().find(|(r, _)| r == rule).map(|(_, s)| *s)
    }
}

/// The title of a rule's share: `<rule> violation`.
pub fn rule_title(rule: &str) -> String {
    format!("{rule} violation")
}

/// The shares of the tables and the figure, in column and panel order, with their titles:
/// collision, success, then every rule's.
pub fn metrics(g: &GroupStats) -> Vec<(String, Share)> {
    let mut m = vec![
        ("Collision".to_string(), g.collision),
        ("Success".to_string(), g.success),
    ];
    m.extend(g.rules.iter().map(|(r, s)| (rule_title(r), *s)));
    m
}

/// Sort key of a group: variant rank, variant, iterations.
type GroupKey = ((usize, String), String, u32);

/// One rule's violations of a group split by when they began.
#[derive(Debug, Clone, PartialEq)]
pub struct RuleStart {
    /// The rule.
    pub rule: String,
    /// Episodes whose initial state (tick 0) violates it: the scenario's doing, the same for
    /// every planner.
    pub initial: Share,
    /// Episodes with a violation of it that began after tick 0 (or at the end): the
    /// planner's doing.
    pub later: Share,
}

/// What an episode's recording says about when each rule's violations began.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Start {
    /// The rules violated in the state of tick 0 (not by a final transit).
    pub initial: BTreeSet<String>,
    /// The rules violated at a later tick, or by the final transits.
    pub later: BTreeSet<String>,
}

impl Start {
    /// Reads the violation timeline of a recording.
    pub fn of(events: &[rulesim_schemas::ViolationEvent]) -> Start {
        let mut s = Start::default();
        for e in events {
            let when = if e.tick == 0 && !e.at_end {
                &mut s.initial
            } else {
                &mut s.later
            };
            when.insert(e.rule.clone());
        }
        s
    }
}

/// Groups rows by (variant, iterations), in the paper's variant order then ascending budget,
/// with a share per rule of `rules` (in that order).
pub fn summarize(rows: &[BatchRow], rules: &[String]) -> Vec<GroupStats> {
    summarize_with(rows, rules, &BTreeMap::new())
}

/// [`summarize`] with what the recordings say (by row key): fills the initial-state shares of
/// the groups whose every ok episode has an entry.
pub fn summarize_with(
    rows: &[BatchRow],
    rules: &[String],
    starts: &BTreeMap<String, Start>,
) -> Vec<GroupStats> {
    let mut groups: BTreeMap<GroupKey, Vec<&BatchRow>> = BTreeMap::new();
    for r in rows {
        groups
            .entry((variant_rank(&r.variant), r.variant.clone(), r.iterations))
            .or_default()
            .push(r);
    }
    groups
        .into_iter()
        .map(|((_, variant, iterations), rs)| {
            let ok: Vec<&&BatchRow> = rs.iter().filter(|r| r.status == "ok").collect();
            let n_ok = ok.len();
            let count = |f: &dyn Fn(&BatchRow) -> bool| ok.iter().filter(|r| f(r)).count();
            let all_read = n_ok > 0 && ok.iter().all(|r| starts.contains_key(&r.key));
            let start_share = |f: &dyn Fn(&Start) -> bool| {
                Share::wilson(
                    ok.iter()
                        .filter(|r| starts.get(&r.key).is_some_and(f))
                        .count(),
                    n_ok,
                )
            };
            let planning_ms_mean = (n_ok > 0)
                .then(|| ok.iter().map(|r| r.planning_ms_mean).sum::<f64>() / n_ok as f64);
            GroupStats {
                label: label(&variant),
                variant,
                iterations,
                n: rs.len(),
                ok: n_ok,
                failed: rs.len() - n_ok,
                collision: Share::wilson(count(&|r| r.collided), n_ok),
                success: Share::wilson(count(&|r| r.reached_goal), n_ok),
                rules: rules
                    .iter()
                    .map(|rule| {
                        let with = ok.iter().filter(|r| r.violations.contains_key(rule));
                        let n = with.clone().count();
                        let k = with.filter(|r| r.count(rule) > 0).count();
                        (rule.clone(), Share::wilson(k, n))
                    })
                    .collect(),
                starts: all_read.then(|| {
                    rules
                        .iter()
                        .map(|rule| RuleStart {
                            rule: rule.clone(),
                            initial: start_share(&|s| s.initial.contains(rule)),
                            later: start_share(&|s| s.later.contains(rule)),
                        })
                        .collect()
                }),
                planning_ms_mean,
                failures: rs
                    .iter()
                    .filter(|r| r.status != "ok")
                    .map(|r| (r.key.clone(), r.reason.clone()))
                    .collect(),
            }
        })
        .collect()
}

/// A row with the file it came from.
pub struct Sourced {
    /// The row.
    pub row: BatchRow,
    /// The results file.
    pub file: PathBuf,
}

/// The rows of several results files, merged.
pub struct Merged {
    /// The rows, one per key, in the order their keys first appear.
    pub rows: Vec<Sourced>,
    /// The files' rules, in column order (those of a later file that an earlier one lacks
    /// after the earlier one's).
    pub rules: Vec<String>,
}

/// Reads every file and merges by `key`: exact duplicates are dropped; a key with different
/// contents warns and keeps the `ok` one, else the first.
pub fn merge(files: &[PathBuf]) -> Result<Merged, RowsError> {
    let mut out: Vec<Sourced> = Vec::new();
    let mut rules: Vec<String> = Vec::new();
    let mut index: BTreeMap<String, usize> = BTreeMap::new();
    for f in files {
        let file = read_results(f)?;
        tracing::info!(file = %f.display(), rows = file.rows.len(), version = file.version, "read");
        for r in file.layout.rules() {
            if !rules.contains(r) {
                rules.push(r.clone());
            }
        }
        for row in file.rows {
            match index.get(&row.key) {
                None => {
                    index.insert(row.key.clone(), out.len());
                    out.push(Sourced {
                        row,
                        file: f.clone(),
                    });
                }
                Some(&i) if out[i].row == row => {}
                Some(&i) => {
                    let replace = out[i].row.status != "ok" && row.status == "ok";
                    tracing::warn!(
                        "key {} appears with different contents in {} and {}; keeping the one from {}",
                        row.key,
                        out[i].file.display(),
                        f.display(),
                        if replace { f } else { &out[i].file }.display()
                    );
                    if replace {
                        out[i] = Sourced {
                            row,
                            file: f.clone(),
                        };
                    }
                }
            }
        }
    }
    Ok(Merged { rows: out, rules })
}

/// `rulesim report`.
/// Merges result files and writes `report.md` and `report.svg` into `out` (default: the folder
/// of the first file).
pub fn write(files: &[PathBuf], out: Option<&Path>) -> Result<Written, ReportError> {
    let _span = tracing::info_span!("report", files = files.len()).entered();
    if files.is_empty() {
        return Err(ReportError::NoFiles);
    }
    let Merged {
        rows: merged,
        rules,
    } = merge(files)?;
    let out_dir = match out {
        Some(d) => d.to_path_buf(),
        None => files[0]
            .parent()
            .map_or_else(|| PathBuf::from("."), Path::to_path_buf),
    };
    let out_dir = if out_dir.as_os_str().is_empty() {
        PathBuf::from(".")
    } else {
        out_dir
    };
    let io = |what: String| move |cause| ReportError::Io { what, cause };
    std::fs::create_dir_all(&out_dir).map_err(io(format!("creating {}", out_dir.display())))?;
    let rows: Vec<BatchRow> = merged.iter().map(|s| s.row.clone()).collect();
    let starts = read_starts(&merged);
    let mut stats = summarize_with(&rows, &rules, &starts);
    let mut links = violation_links(&merged, &rules, &out_dir);
    let variants = recorded_variants(files);
    for g in &mut stats {
        g.label = variants.label(&g.variant);
    }
    for l in &mut links {
        l.label = variants.label(&l.variant);
    }
    let settings: Vec<String> = files
        .iter()
        .filter_map(|f| crate::batch::settings_sentence(f))
        .collect();
    let md = markdown_with(&stats, files, &settings, &links);
    let svg = svg(&stats);
    let md_path = out_dir.join("report.md");
    let svg_path = out_dir.join("report.svg");
    std::fs::write(&md_path, md).map_err(io(format!("writing {}", md_path.display())))?;
    std::fs::write(&svg_path, svg).map_err(io(format!("writing {}", svg_path.display())))?;
    Ok(Written {
        episodes: rows.len(),
        groups: stats.len(),
        markdown: md_path,
        svg: svg_path,
    })
}

/// The bundled variants with those of the variants files recorded beside the results files
/// (the bundled ones alone, with a warning, if a recorded file no longer loads).
fn recorded_variants(files: &[PathBuf]) -> VariantSet {
    let mut recorded: Vec<PathBuf> = Vec::new();
    for f in files {
        for v in crate::batch::recorded_variants_files(f) {
            if !recorded.contains(&v) {
                recorded.push(v);
            }
        }
    }
    if recorded.is_empty() {
        return VariantSet::bundled().clone();
    }
    VariantSet::load(&recorded).unwrap_or_else(|e| {
        tracing::warn!(
            "the recorded variants files do not load ({e}): added variants are shown by name"
        );
        VariantSet::bundled().clone()
    })
}

/// An episode with a violation (or collision) and a viewer page beside its recording.
pub struct Link {
    /// The row's key.
    pub key: String,
    /// Variant and budget.
    pub variant: String,
    /// The variant's label.
    pub label: String,
    /// Iterations.
    pub iterations: u32,
    /// What happened: e.g. "collision, zipper 1, safe_distance 3".
    pub what: String,
    /// The viewer page, relative to the report folder.
    pub href: String,
}

/// Where a row's recording may be: absolute as written, else relative to the results file's
/// folder, then to the working folder (none when the row names no recording).
fn recording_candidates(s: &Sourced) -> Vec<PathBuf> {
    let r = &s.row;
    if r.recording.is_empty() {
        return Vec::new();
    }
    let rec = Path::new(&r.recording);
    if rec.is_absolute() {
        vec![rec.to_path_buf()]
    } else {
        let base = s.file.parent().unwrap_or(Path::new("."));
        vec![base.join(rec), rec.to_path_buf()]
    }
}

/// Reads the violation timelines of the ok rows' recordings. A recording that is missing or
/// does not decode (e.g. of an older version) leaves its row out, with one warning per batch.
pub fn read_starts(rows: &[Sourced]) -> BTreeMap<String, Start> {
    let mut starts = BTreeMap::new();
    let mut unread = 0usize;
    let mut first_error = None;
    for s in rows.iter().filter(|s| s.row.status == "ok") {
        let Some(path) = recording_candidates(s).into_iter().find(|p| p.is_file()) else {
            unread += 1;
            continue;
        };
        let read =
            rulesim_schemas::input::read_bytes(&path, rulesim_schemas::input::MAX_DATA_BYTES)
                .map_err(|e| e.to_string())
                .and_then(|b| {
                    rulesim_schemas::recording::Recording::decode(&b).map_err(|e| e.to_string())
                });
        match read {
            Ok(rec) => {
                starts.insert(s.row.key.clone(), Start::of(&rec.violations));
            }
            Err(e) => {
                unread += 1;
                first_error.get_or_insert_with(|| format!("{}: {e}", path.display()));
            }
        }
    }
    if unread > 0 {
        tracing::warn!(
            unread,
            first_error = first_error.as_deref().unwrap_or("no recording"),
            "recordings not read: the initial-state columns stay empty for their groups"
        );
    }
    starts
}

fn violation_links(rows: &[Sourced], rules: &[String], out_dir: &Path) -> Vec<Link> {
    let mut links = Vec::new();
    for s in rows {
        let r = &s.row;
        if r.status != "ok" || r.recording.is_empty() || !(r.collided || r.any_violation()) {
            continue;
        }
        let Some(html) = recording_candidates(s)
            .into_iter()
            .map(|p| p.with_extension("html"))
            .find(|p| p.is_file())
        else {
            continue;
        };
        let mut what = Vec::new();
        if r.collided {
            what.push("collision".to_string());
        }
        for rule in rules {
            let n = r.count(rule);
            if n > 0 {
                what.push(format!("{rule} {n}"));
            }
        }
        links.push(Link {
            label: label(&r.variant),
            key: r.key.clone(),
            variant: r.variant.clone(),
            iterations: r.iterations,
            what: what.join(", "),
            href: relative(out_dir, &html),
        });
    }
    links.sort_by(|a, b| {
        (variant_rank(&a.variant), a.iterations, &a.key).cmp(&(
            variant_rank(&b.variant),
            b.iterations,
            &b.key,
        ))
    });
    links
}

/// `to` relative to the folder `from` (absolute paths both, resolved when possible).
fn relative(from: &Path, to: &Path) -> String {
    let abs = |p: &Path| {
        p.canonicalize().unwrap_or_else(|_| {
            std::env::current_dir()
                .map(|c| c.join(p))
                .unwrap_or_else(|_| p.to_path_buf())
        })
    };
    let (from, to) = (abs(from), abs(to));
    let f: Vec<Component<'_>> = from.components().collect();
    let t: Vec<Component<'_>> = to.components().collect();
    let common = f.iter().zip(&t).take_while(|(a, b)| a == b).count();
    let mut parts: Vec<String> = vec!["..".into(); f.len() - common];
    parts.extend(
        t[common..]
            .iter()
            .map(|c| c.as_os_str().to_string_lossy().into_owned()),
    );
    parts.join("/")
}

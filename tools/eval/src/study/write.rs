//! The study's report from all sets' results: `study.md` (the rule sets, what differs from
//! the evaluation set, one table per variant and budget with the differences to the first
//! set), `study.svg` (a bar per set) and `study.csv` (every set's rows, through the result
//! rows' own layout, with a `planner_rules` column first).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rulesim_schemas::batch::{BatchRow, RowLayout};

use super::{PreparedStudy, StudyError, StudyWritten, io};
use crate::report::svg::{BarFigure, BarGroup, bar_figure};
use crate::report::{GroupStats, Share, label, metrics, summarize, variant_rank};
use crate::rows::{labelled_csv, read_csv_file};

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

/// A (variant, budget) group: a row of the report's tables, a group of the figure's bars.
type GroupKey = (String, u32);

/// Every set's rows with their summaries, as the report reads them.
struct Results<'a> {
    study: &'a PreparedStudy,
    /// The evaluation set's rules, in its order.
    rules: Vec<String>,
    /// Per set, its rows.
    rows: Vec<Vec<BatchRow>>,
    /// Per set, its (variant, budget) summaries.
    stats: Vec<Vec<GroupStats>>,
    /// Every set's groups, in the report's order.
    groups: Vec<GroupKey>,
    /// The share panels: collision, success, then a violation per rule.
    titles: Vec<String>,
}

impl<'a> Results<'a> {
    /// Reads every set's results file (a set without one yet counts no episodes).
    fn read(study: &'a PreparedStudy) -> Result<Results<'a>, StudyError> {
        let rules: Vec<String> = study
            .evaluation
            .rules
            .iter()
            .map(|(n, _, _)| n.clone())
            .collect();
        let mut rows = Vec::with_capacity(study.sets.len());
        for set in &study.sets {
            let csv = set.dir.join("results.csv");
            rows.push(if csv.exists() {
                read_csv_file(&csv)?.rows
            } else {
                Vec::new()
            });
        }
        let stats: Vec<Vec<GroupStats>> = rows.iter().map(|r| summarize(r, &rules)).collect();
        let mut groups: Vec<GroupKey> = Vec::new();
        for g in stats.iter().flatten() {
            if !groups.contains(&(g.variant.clone(), g.iterations)) {
                groups.push((g.variant.clone(), g.iterations));
            }
        }
        groups.sort_by_key(|a| (variant_rank(&a.0), a.1));
        let titles = ["Collision".to_string(), "Success".to_string()]
            .into_iter()
            .chain(rules.iter().map(|r| crate::report::rule_title(r)))
            .collect();
        Ok(Results {
            study,
            rules,
            rows,
            stats,
            groups,
            titles,
        })
    }

    /// Set `si`'s rows of a group that ran.
    fn ok_rows(&self, si: usize, (v, it): &GroupKey) -> Vec<&BatchRow> {
        self.rows[si]
            .iter()
            .filter(|r| &r.variant == v && r.iterations == *it && r.status == "ok")
            .collect()
    }

    /// Set `si`'s numbers of a group (`None`: it has no episode of it).
    fn cell(&self, si: usize, gk: &GroupKey) -> Option<Cell> {
        let g = self.stats[si]
            .iter()
            .find(|g| g.variant == gk.0 && g.iterations == gk.1)?;
        let steps: Vec<f64> = self
            .ok_rows(si, gk)
            .into_iter()
            .filter(|r| r.reached_goal)
            .map(|r| r.steps as f64)
            .collect();
        Some(Cell {
            n_ok: g.ok,
            failed: g.failed,
            shares: metrics(g).into_iter().map(|(_, s)| s).collect(),
            steps: mean_interval(&steps),
        })
    }

    /// Whether a row has the property of share `i` (the order of `metrics`).
    fn property(&self, i: usize, r: &BatchRow) -> bool {
        match i {
            0 => r.collided,
            1 => r.reached_goal,
            k => r.count(&self.rules[k - 2]) > 0,
        }
    }
}

/// The introduction and the rule sets with what differs from the evaluation set's rules.
fn rule_sets(md: &mut String, study: &PreparedStudy) {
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
}

/// One table per group: a line per set, its shares and, after the first set, the differences.
fn results(md: &mut String, r: &Results) {
    let _ = writeln!(md, "\n## Results\n");
    for gk in &r.groups {
        let _ = writeln!(md, "### {}, {} iterations\n", label(&gk.0), gk.1);
        let mut head = String::from("| Set | Episodes | Steps to the goal |");
        let mut rule = String::from("|---|---:|---:|");
        for t in &r.titles {
            let _ = write!(head, " {t} |");
            rule.push_str("---|");
        }
        let _ = writeln!(md, "{head}\n{rule}");
        let base = r.cell(0, gk);
        let base_rows = r.ok_rows(0, gk);
        for (si, s) in r.study.sets.iter().enumerate() {
            let Some(c) = r.cell(si, gk) else {
                let _ = writeln!(
                    md,
                    "| {} | 0 | – |{}",
                    s.label,
                    " – |".repeat(r.titles.len())
                );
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
            let here_rows = r.ok_rows(si, gk);
            for (i, sh) in c.shares.iter().enumerate() {
                let _ = write!(md, " {} ({}/{})", sh.display(), sh.k, sh.n);
                if si > 0
                    && let Some(b) = base.as_ref().and_then(|b| b.shares.get(i))
                {
                    let (d, lo, hi) = difference(sh, b);
                    let (g, l) = changed(
                        &flags(&here_rows, &|row| r.property(i, row)),
                        &flags(&base_rows, &|row| r.property(i, row)),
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
}

/// The figure: a group per (variant, budget), a bar per set.
fn figure(r: &Results) -> String {
    let study = r.study;
    let bar_groups: Vec<BarGroup> = r
        .groups
        .iter()
        .map(|gk| BarGroup {
            label: format!("{} {}", label(&gk.0), gk.1),
            bars: (0..study.sets.len())
                .map(|si| r.cell(si, gk).map(|c| c.shares))
                .collect(),
        })
        .collect();
    let legend: Vec<String> = study.sets.iter().map(|s| s.label.clone()).collect();
    let n_ok: usize = r.stats.iter().flatten().map(|g| g.ok).sum();
    bar_figure(&BarFigure {
        title: &format!(
            "Rule-set study {}: shares per variant and budget, one bar per planner rule set, evaluated with {} (95 % Wilson CI)",
            study.grid.name, study.evaluation.name
        ),
        legend: &legend,
        panels: &r.titles,
        groups: &bar_groups,
        footer: &format!(
            "Bars: share of the episodes that ran (status ok; {n_ok} in all, every set); whiskers: 95 % Wilson score interval."
        ),
    })
}

/// Writes `study.md`, `study.svg` and `study.csv` of a study's sets from their results files
/// (a set without results yet counts no episodes).
pub fn write_study(out: &Path, study: &PreparedStudy) -> Result<StudyWritten, StudyError> {
    let r = Results::read(study)?;
    let mut md = String::new();
    rule_sets(&mut md, study);
    results(&mut md, &r);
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
        "- every set's rows in one file: `study.csv` (the result rows' columns, the column \
         `planner_rules` first names the set)"
    );
    // the raw rows: the result rows' layout of the evaluation set, a set's label first
    let layout = RowLayout::new(r.rules.iter().cloned())
        .map_err(|e| StudyError::Rows(crate::rows::RowsError::Csv(e.to_string())))?;
    let labelled: Vec<(&str, &[BatchRow])> = study
        .sets
        .iter()
        .zip(&r.rows)
        .map(|(s, rows)| (s.label.as_str(), rows.as_slice()))
        .collect();
    let csv = labelled_csv("planner_rules", &layout, &labelled)?;
    std::fs::create_dir_all(out).map_err(io(format!("cannot create {}", out.display())))?;
    let write = |name: &str, text: &str| -> Result<PathBuf, StudyError> {
        let p = out.join(name);
        std::fs::write(&p, text).map_err(io(format!("cannot write {}", p.display())))?;
        Ok(p)
    };
    Ok(StudyWritten {
        markdown: write("study.md", &md)?,
        svg: write("study.svg", &figure(&r))?,
        csv: write("study.csv", &csv)?,
        rows: r.rows.iter().map(Vec::len).sum(),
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

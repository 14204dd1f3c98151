//! `report.md`: the tables of shares with their 95 % intervals, the failed episodes and links
//! to the viewer pages of the episodes with violations.

use std::fmt::Write as _;
use std::path::PathBuf;

use super::{GroupStats, Link, metrics};

/// Escapes a table cell (pipes, newlines).
fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace(['\n', '\r'], " ")
}

/// The Markdown report.
pub fn markdown(stats: &[GroupStats], files: &[PathBuf], links: &[Link]) -> String {
    markdown_with(stats, files, &[], links)
}

/// The Markdown report with sentences on the settings the results were made with (one per
/// results file that has them) after the sources.
pub fn markdown_with(
    stats: &[GroupStats],
    files: &[PathBuf],
    settings: &[String],
    links: &[Link],
) -> String {
    let mut s = String::from("# rulesim batch report\n\n");
    let _ = writeln!(
        s,
        "Sources: {}.\n",
        files
            .iter()
            .map(|f| format!("`{}`", f.display()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if !settings.is_empty() {
        let _ = writeln!(s, "{}\n", settings.join(" "));
    }
    let total: usize = stats.iter().map(|g| g.n).sum();
    let failed: usize = stats.iter().map(|g| g.failed).sum();
    let _ = writeln!(
        s,
        "{total} episodes after merging by key ({failed} failed). Shares are over the episodes that ran \
         (status `ok`), as `p % [lo–hi]` with the 95 % Wilson score interval. Success = reached the \
         goal; a violation = at least one violation of that rule in the episode.\n"
    );
    // every group has the same shares (the report's rules)
    let titles: Vec<String> = stats.first().map_or_else(
        || vec!["Collision".into(), "Success".into()],
        |g| metrics(g).into_iter().map(|(t, _)| cell(&t)).collect(),
    );
    let numbers = "---:|".repeat(titles.len());
    let _ = writeln!(
        s,
        "| Variant | Iterations | Episodes (ok/failed) | {} | Planning ms (mean) |",
        titles.join(" | ")
    );
    let _ = writeln!(s, "|---|---:|---:|{numbers}---:|");
    for g in stats {
        let _ = write!(
            s,
            "| {} | {} | {} ({}/{}) |",
            cell(&g.label),
            g.iterations,
            g.n,
            g.ok,
            g.failed,
        );
        for (_, m) in metrics(g) {
            let _ = write!(s, " {} |", m.display());
        }
        let _ = writeln!(
            s,
            " {} |",
            g.planning_ms_mean.map_or("–".into(), |m| format!("{m:.1}"))
        );
    }
    s.push_str("\nCounts (episodes with the property / episodes that ran):\n\n");
    let _ = writeln!(s, "| Variant | Iterations | {} |", titles.join(" | "));
    let _ = writeln!(s, "|---|---:|{numbers}");
    for g in stats {
        let _ = write!(s, "| {} | {} |", cell(&g.label), g.iterations);
        for (_, m) in metrics(g) {
            let _ = write!(s, " {}/{} |", m.k, m.n);
        }
        s.push('\n');
    }
    initial_states(&mut s, stats);
    if failed > 0 {
        s.push_str("\n## Failed episodes\n\n");
        for g in stats {
            for (key, reason) in &g.failures {
                let _ = writeln!(s, "- `{}`: {}", key, cell(reason));
            }
        }
    }
    if !links.is_empty() {
        s.push_str("\n## Episodes with violations\n\n");
        for l in links {
            let _ = writeln!(
                s,
                "- [{}]({}) ({}, {} iterations): {}",
                l.key,
                l.href.replace(' ', "%20"),
                l.label,
                l.iterations,
                l.what
            );
        }
    }
    s
}

/// The section that splits every rule's violations into those of the initial state and later
/// ones, for the groups whose recordings were all read (none: no section).
fn initial_states(s: &mut String, stats: &[GroupStats]) {
    let Some(rules) = stats.iter().find_map(|g| g.starts.as_ref()) else {
        return;
    };
    if rules.is_empty() {
        return;
    }
    s.push_str(
        "\n## Violations and the initial state\n\n\
         The initial state (tick 0) is evaluated like every other. Per rule, *initial*: episodes \
         whose first state already violates it (the scenario's doing, the same for every \
         planner); *later*: episodes with a violation of it that began after tick 0 (the \
         planner's doing). Read from the recordings.\n\n",
    );
    let names: Vec<&str> = rules.iter().map(|r| r.rule.as_str()).collect();
    s.push_str("| Variant | Iterations |");
    for r in &names {
        let _ = write!(s, " {r}: initial | {r}: later |");
    }
    let _ = writeln!(s, "\n|---|---:|{}", "---:|---:|".repeat(names.len()));
    let show = |m: &super::Share| format!("{}/{} ({:.1} %)", m.k, m.n, m.p * 100.0);
    for g in stats {
        let _ = write!(s, "| {} | {} |", cell(&g.label), g.iterations);
        for r in &names {
            match g.starts.iter().flatten().find(|x| x.rule == *r) {
                Some(x) => {
                    let _ = write!(s, " {} | {} |", show(&x.initial), show(&x.later));
                }
                None => s.push_str(" – | – |"),
            }
        }
        s.push('\n');
    }
}

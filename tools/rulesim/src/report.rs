//! `rulesim report RESULTS... [--out DIR]`: merges result-row files (CSV or Parquet shards of
//! one batch) and writes `report.md` (tables with 95 % Wilson intervals) and `report.svg` (the
//! paper's benchmark figure: collision, success, zipper and safe-distance violation shares per
//! variant and iteration budget). Both outputs take their numbers from [`summarize`].

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Component, Path, PathBuf};

use anyhow::{Context, Result, bail};
use rulesim_schemas::batch::BatchRow;

use crate::rows::read_rows;

/// The paper's variant order and labels.
pub const VARIANTS: &[(&str, &str)] = &[
    ("sa", "SA"),
    ("sa-lex", "SA-Lex"),
    ("sa-lex-zip", "SA-Lex (Zip)"),
    ("sa-lex-sd", "SA-Lex (SD)"),
    ("sa-lex-zip-sd", "SA-Lex (Zip > SD)"),
    ("sa-lex-sd-zip", "SA-Lex (SD > Zip)"),
];

/// The label of a variant (its name when unknown).
pub fn label(variant: &str) -> String {
    VARIANTS
        .iter()
        .find(|(v, _)| *v == variant)
        .map_or_else(|| variant.to_string(), |(_, l)| (*l).to_string())
}

/// Sort key: known variants in the paper's order, then unknown ones by name.
fn variant_rank(variant: &str) -> (usize, String) {
    match VARIANTS.iter().position(|(v, _)| *v == variant) {
        Some(i) => (i, String::new()),
        None => (VARIANTS.len(), variant.to_string()),
    }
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
    /// At least one zipper violation.
    pub zipper: Share,
    /// At least one safe-distance violation.
    pub safe_distance: Share,
    /// Mean of the episodes' mean planning times (ms); `None` without ok episodes.
    pub planning_ms_mean: Option<f64>,
    /// Failed rows: key and reason.
    pub failures: Vec<(String, String)>,
}

/// The four shares of the figure, in panel order, with their titles.
pub fn metrics(g: &GroupStats) -> [(&'static str, Share); 4] {
    [
        ("Collision", g.collision),
        ("Success", g.success),
        ("Zipper violation", g.zipper),
        ("Safe-distance violation", g.safe_distance),
    ]
}

/// Sort key of a group: variant rank, variant, iterations.
type GroupKey = ((usize, String), String, u32);

/// Groups rows by (variant, iterations), in the paper's variant order then ascending budget.
pub fn summarize(rows: &[BatchRow]) -> Vec<GroupStats> {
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
            let planning_ms_mean = (n_ok > 0)
                .then(|| ok.iter().map(|r| r.planning_ms_mean).sum::<f64>() / n_ok as f64);
            GroupStats {
                variant,
                iterations,
                n: rs.len(),
                ok: n_ok,
                failed: rs.len() - n_ok,
                collision: Share::wilson(count(&|r| r.collided), n_ok),
                success: Share::wilson(count(&|r| r.reached_goal), n_ok),
                zipper: Share::wilson(count(&|r| r.violations_zipper > 0), n_ok),
                safe_distance: Share::wilson(count(&|r| r.violations_safe_distance > 0), n_ok),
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

/// Reads every file and merges by `key`: exact duplicates are dropped; a key with different
/// contents warns and keeps the `ok` one, else the first.
pub fn merge(files: &[PathBuf]) -> Result<Vec<Sourced>> {
    let mut out: Vec<Sourced> = Vec::new();
    let mut index: BTreeMap<String, usize> = BTreeMap::new();
    for f in files {
        let rows = read_rows(f)?;
        tracing::info!(file = %f.display(), rows = rows.len(), "read");
        for row in rows {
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
    Ok(out)
}

/// `rulesim report`.
pub fn command(files: &[PathBuf], out: Option<&Path>) -> Result<()> {
    let _span = tracing::info_span!("report", files = files.len()).entered();
    if files.is_empty() {
        bail!("name at least one results file (.csv or .parquet)");
    }
    let merged = merge(files)?;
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
    std::fs::create_dir_all(&out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let rows: Vec<BatchRow> = merged.iter().map(|s| s.row.clone()).collect();
    let stats = summarize(&rows);
    let links = violation_links(&merged, &out_dir);
    let md = markdown(&stats, files, &links);
    let svg = svg(&stats);
    let md_path = out_dir.join("report.md");
    let svg_path = out_dir.join("report.svg");
    std::fs::write(&md_path, md).with_context(|| format!("writing {}", md_path.display()))?;
    std::fs::write(&svg_path, svg).with_context(|| format!("writing {}", svg_path.display()))?;
    crate::out(&format!(
        "{} episodes in {} groups: wrote {} and {}",
        rows.len(),
        stats.len(),
        md_path.display(),
        svg_path.display()
    ))
}

/// An episode with a violation (or collision) and a viewer page beside its recording.
pub struct Link {
    /// The row's key.
    pub key: String,
    /// Variant and budget.
    pub variant: String,
    /// Iterations.
    pub iterations: u32,
    /// What happened: e.g. "zipper 1, safe distance 3".
    pub what: String,
    /// The viewer page, relative to the report folder.
    pub href: String,
}

fn violation_links(rows: &[Sourced], out_dir: &Path) -> Vec<Link> {
    let mut links = Vec::new();
    for s in rows {
        let r = &s.row;
        if r.status != "ok"
            || r.recording.is_empty()
            || !(r.collided || r.violations_zipper > 0 || r.violations_safe_distance > 0)
        {
            continue;
        }
        let rec = Path::new(&r.recording);
        let candidates: Vec<PathBuf> = if rec.is_absolute() {
            vec![rec.to_path_buf()]
        } else {
            // relative to the results file's folder, else to the working folder
            let base = s.file.parent().unwrap_or(Path::new("."));
            vec![base.join(rec), rec.to_path_buf()]
        };
        let Some(html) = candidates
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
        if r.violations_zipper > 0 {
            what.push(format!("zipper {}", r.violations_zipper));
        }
        if r.violations_safe_distance > 0 {
            what.push(format!("safe distance {}", r.violations_safe_distance));
        }
        links.push(Link {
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

/// Escapes a table cell (pipes, newlines).
fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace(['\n', '\r'], " ")
}

/// The Markdown report.
pub fn markdown(stats: &[GroupStats], files: &[PathBuf], links: &[Link]) -> String {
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
    let total: usize = stats.iter().map(|g| g.n).sum();
    let failed: usize = stats.iter().map(|g| g.failed).sum();
    let _ = writeln!(
        s,
        "{total} episodes after merging by key ({failed} failed). Shares are over the episodes that ran \
         (status `ok`), as `p % [lo–hi]` with the 95 % Wilson score interval. Success = reached the \
         goal; a violation = at least one violation of that rule in the episode.\n"
    );
    s.push_str("| Variant | Iterations | Episodes (ok/failed) | Collision | Success | Zipper violation | Safe-distance violation | Planning ms (mean) |\n");
    s.push_str("|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for g in stats {
        let _ = writeln!(
            s,
            "| {} | {} | {} ({}/{}) | {} | {} | {} | {} | {} |",
            cell(&label(&g.variant)),
            g.iterations,
            g.n,
            g.ok,
            g.failed,
            g.collision.display(),
            g.success.display(),
            g.zipper.display(),
            g.safe_distance.display(),
            g.planning_ms_mean.map_or("–".into(), |m| format!("{m:.1}")),
        );
    }
    s.push_str("\nCounts (episodes with the property / episodes that ran):\n\n");
    s.push_str("| Variant | Iterations | Collision | Success | Zipper violation | Safe-distance violation |\n");
    s.push_str("|---|---:|---:|---:|---:|---:|\n");
    for g in stats {
        let _ = write!(s, "| {} | {} |", cell(&label(&g.variant)), g.iterations);
        for (_, m) in metrics(g) {
            let _ = write!(s, " {}/{} |", m.k, m.n);
        }
        s.push('\n');
    }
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
                label(&l.variant),
                l.iterations,
                l.what
            );
        }
    }
    s
}

/// XML text escaping.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Bar colours per budget rank: light to dark blue.
fn shade(i: usize, n: usize) -> &'static str {
    const RAMP: &[&str] = &["#9ecae1", "#4292c6", "#08519c", "#08306b"];
    const TWO: &[&str] = &["#9ecae1", "#08519c"];
    match n {
        1 => "#4292c6",
        2 => TWO[i.min(1)],
        _ => RAMP[i.min(RAMP.len() - 1)],
    }
}

/// The benchmark figure: four panels (2 x 2), grouped bars per variant, one bar per budget,
/// 95 % CI whiskers. Every bar is a `<rect class="bar">`, every whisker a `<g class="whisker">`.
pub fn svg(stats: &[GroupStats]) -> String {
    let mut variants: Vec<String> = Vec::new();
    let mut budgets: Vec<u32> = Vec::new();
    for g in stats {
        if !variants.contains(&g.variant) {
            variants.push(g.variant.clone());
        }
        if !budgets.contains(&g.iterations) {
            budgets.push(g.iterations);
        }
    }
    budgets.sort_unstable();
    let nv = variants.len().max(1) as f64;
    let nb = budgets.len().max(1) as f64;
    let (pw, ph) = (600.0, 330.0); // panel size
    let (ml, mr, mt, mb) = (56.0, 12.0, 34.0, 78.0); // plot margins inside a panel
    let (top, gap) = (56.0, 16.0);
    let width = 2.0 * pw + 3.0 * gap;
    let height = top + 2.0 * ph + 2.0 * gap + 14.0;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="DejaVu Sans, Helvetica, Arial, sans-serif" font-size="12">"##
    );
    let _ = writeln!(
        s,
        r##"<rect x="0" y="0" width="{width}" height="{height}" fill="white"/>"##
    );
    let _ = writeln!(
        s,
        r##"<text x="{gap}" y="24" font-size="16" font-weight="bold">Share of episodes per variant and iteration budget (95 % Wilson CI)</text>"##
    );
    // legend
    let mut lx = gap;
    for (i, b) in budgets.iter().enumerate() {
        let _ = writeln!(
            s,
            r##"<rect class="legend" x="{lx}" y="36" width="14" height="14" fill="{}" stroke="#333" stroke-width="0.5"/><text x="{}" y="47">{b} iterations</text>"##,
            shade(i, budgets.len()),
            lx + 20.0
        );
        lx += 130.0;
    }
    if stats.is_empty() {
        let _ = writeln!(
            s,
            r##"<text x="{}" y="{}" text-anchor="middle">no episodes</text>"##,
            width / 2.0,
            height / 2.0
        );
    }
    let panels = [
        "Collision",
        "Success",
        "Zipper violation",
        "Safe-distance violation",
    ];
    for (pi, title) in panels.iter().enumerate() {
        let ox = gap + (pi % 2) as f64 * (pw + gap);
        let oy = top + (pi / 2) as f64 * (ph + gap);
        let (x0, y0) = (ox + ml, oy + mt);
        let (w, h) = (pw - ml - mr, ph - mt - mb);
        let _ = writeln!(s, r##"<g class="panel">"##);
        let _ = writeln!(
            s,
            r##"<text x="{}" y="{}" text-anchor="middle" font-size="14" font-weight="bold">{}</text>"##,
            x0 + w / 2.0,
            oy + 20.0,
            esc(title)
        );
        // grid and y axis
        for t in 0..=5 {
            let v = t as f64 * 20.0;
            let y = y0 + h - v / 100.0 * h;
            let _ = writeln!(
                s,
                r##"<line x1="{x0}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="{}" stroke-width="1"/><text x="{:.1}" y="{:.1}" text-anchor="end">{v:.0} %</text>"##,
                x0 + w,
                if t == 0 { "#333" } else { "#ddd" },
                x0 - 6.0,
                y + 4.0
            );
        }
        let _ = writeln!(
            s,
            r##"<line x1="{x0}" y1="{y0}" x2="{x0}" y2="{:.1}" stroke="#333"/>"##,
            y0 + h
        );
        let gw = w / nv;
        let bw = (gw * 0.8 / nb).min(34.0);
        for (vi, v) in variants.iter().enumerate() {
            let cx = x0 + (vi as f64 + 0.5) * gw;
            let lx = cx;
            let ly = y0 + h + 14.0;
            let _ = writeln!(
                s,
                r##"<text x="{lx:.1}" y="{ly:.1}" text-anchor="end" transform="rotate(-30 {lx:.1} {ly:.1})">{}</text>"##,
                esc(&label(v))
            );
            for (bi, b) in budgets.iter().enumerate() {
                let Some(g) = stats.iter().find(|g| &g.variant == v && g.iterations == *b) else {
                    continue;
                };
                let m = metrics(g)[pi].1;
                if m.n == 0 {
                    continue;
                }
                let bx = cx - nb * bw / 2.0 + bi as f64 * bw;
                let bh = m.p * h;
                let _ = writeln!(
                    s,
                    r##"<rect class="bar" x="{bx:.1}" y="{:.1}" width="{:.1}" height="{bh:.1}" fill="{}" stroke="#333" stroke-width="0.5"><title>{} {b}: {} ({}/{})</title></rect>"##,
                    y0 + h - bh,
                    bw - 1.0,
                    shade(bi, budgets.len()),
                    esc(&label(v)),
                    esc(&m.display()),
                    m.k,
                    m.n
                );
                let wx = bx + (bw - 1.0) / 2.0;
                let (ylo, yhi) = (y0 + h - m.lo * h, y0 + h - m.hi * h);
                let cap = (bw * 0.25).max(2.0);
                let _ = writeln!(
                    s,
                    r##"<g class="whisker" stroke="#000" stroke-width="1"><line x1="{wx:.1}" y1="{ylo:.1}" x2="{wx:.1}" y2="{yhi:.1}"/><line x1="{:.1}" y1="{ylo:.1}" x2="{:.1}" y2="{ylo:.1}"/><line x1="{:.1}" y1="{yhi:.1}" x2="{:.1}" y2="{yhi:.1}"/></g>"##,
                    wx - cap,
                    wx + cap,
                    wx - cap,
                    wx + cap
                );
            }
        }
        let _ = writeln!(s, "</g>");
    }
    let n_ok: usize = stats.iter().map(|g| g.ok).sum();
    let _ = writeln!(
        s,
        r##"<text x="{gap}" y="{:.1}" fill="#444">Bars: share of the episodes that ran (status ok; {n_ok} in all); whiskers: 95 % Wilson score interval.</text>"##,
        height - 10.0
    );
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_a_hand_computation() {
        // k = 3, n = 10, z = 1.96: centre (0.3 + 0.19208) / 1.38416 = 0.35551,
        // half 1.96 * sqrt(0.021 + 0.009604) / 1.38416 = 0.24772 -> [0.1078, 0.6032]
        let s = Share::wilson(3, 10);
        assert!((s.lo - 0.1078).abs() < 1e-4, "{s:?}");
        assert!((s.hi - 0.6032).abs() < 1e-4, "{s:?}");
        assert_eq!(s.display(), "30.0 % [10.8–60.3]");
        let z = Share::wilson(0, 10);
        assert_eq!(z.lo, 0.0);
        assert!((z.hi - 0.2775).abs() < 1e-4, "{z:?}");
        let a = Share::wilson(10, 10);
        assert!((a.lo - 0.7225).abs() < 1e-4 && a.hi == 1.0, "{a:?}");
    }

    #[test]
    fn variant_order_and_labels() {
        let mut v = vec!["zz", "sa-lex-sd-zip", "aa", "sa", "sa-lex-zip"];
        v.sort_by_key(|v| variant_rank(v));
        assert_eq!(v, vec!["sa", "sa-lex-zip", "sa-lex-sd-zip", "aa", "zz"]);
        assert_eq!(label("sa-lex-zip-sd"), "SA-Lex (Zip > SD)");
        assert_eq!(label("mine"), "mine");
    }

    #[test]
    fn relative_links() {
        let d = std::env::temp_dir().join(format!("rulesim-rel-{}", std::process::id()));
        std::fs::create_dir_all(d.join("out")).unwrap();
        std::fs::create_dir_all(d.join("rec/a")).unwrap();
        assert_eq!(
            relative(&d.join("out"), &d.join("rec/a/x.html")),
            "../rec/a/x.html"
        );
        assert_eq!(relative(&d, &d.join("rec/a/x.html")), "rec/a/x.html");
    }

    fn fixture(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../tests/fixtures/report")
            .join(name)
    }

    /// The report without its list of sources (file names differ between formats).
    fn body(md: &str) -> String {
        md.lines()
            .filter(|l| !l.starts_with("Sources:"))
            .collect::<Vec<_>>()
            .join("\n")
    }

    #[test]
    fn golden_numbers_from_the_fixture_shards() {
        let files = vec![fixture("shard_a.csv"), fixture("shard_b.csv")];
        let merged = merge(&files).unwrap();
        // 21 + 22 rows, one identical duplicate, one key failed in a and ok in b
        assert_eq!(merged.len(), 41);
        let rows: Vec<BatchRow> = merged.iter().map(|s| s.row.clone()).collect();
        let kept = rows
            .iter()
            .find(|r| r.key == "merge/s03/sa-lex-zip-sd/200/0")
            .unwrap();
        assert_eq!(kept.status, "ok");
        let stats = summarize(&rows);
        let got: Vec<(String, u32, usize, usize, [usize; 4])> = stats
            .iter()
            .map(|g| {
                let k = metrics(g).map(|(_, m)| m.k);
                (g.variant.clone(), g.iterations, g.ok, g.failed, k)
            })
            .collect();
        assert_eq!(
            got,
            vec![
                ("sa".into(), 200, 10, 0, [1, 8, 3, 6]),
                ("sa".into(), 500, 10, 0, [0, 9, 2, 5]),
                ("sa-lex-zip-sd".into(), 200, 10, 0, [0, 10, 0, 1]),
                ("sa-lex-zip-sd".into(), 500, 10, 1, [1, 9, 0, 2]),
            ]
        );
        assert_eq!(stats[3].planning_ms_mean, Some(30.5));
        let md = markdown(&stats, &files, &[]);
        for line in [
            "| SA | 200 | 10 (10/0) | 10.0 % [1.8–40.4] | 80.0 % [49.0–94.3] | 30.0 % [10.8–60.3] | 60.0 % [31.3–83.2] | 10.0 |",
            "| SA | 500 | 10 (10/0) | 0.0 % [0.0–27.8] | 90.0 % [59.6–98.2] | 20.0 % [5.7–51.0] | 50.0 % [23.7–76.3] | 25.0 |",
            "| SA-Lex (Zip > SD) | 200 | 10 (10/0) | 0.0 % [0.0–27.8] | 100.0 % [72.2–100.0] | 0.0 % [0.0–27.8] | 10.0 % [1.8–40.4] | 12.0 |",
            "| SA-Lex (Zip > SD) | 500 | 11 (10/1) | 10.0 % [1.8–40.4] | 90.0 % [59.6–98.2] | 0.0 % [0.0–27.8] | 20.0 % [5.7–51.0] | 30.5 |",
            "- `merge/s11/sa-lex-zip-sd/500/0`: scenario merge/s11.toml: 3:1: unknown field `egoo`",
        ] {
            assert!(md.contains(line), "missing {line}\n{md}");
        }
        let svg = svg(&stats);
        // 4 panels x 4 groups, every group has ok episodes
        assert_eq!(svg.matches(r#"class="bar""#).count(), 16);
        assert_eq!(svg.matches(r#"class="whisker""#).count(), 16);
        assert_eq!(svg.matches(r#"class="legend""#).count(), 2);

        // the same rows as Parquet shards give the same report
        let d = std::env::temp_dir().join(format!("rulesim-golden-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let pq: Vec<PathBuf> = files
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let p = d.join(format!("shard{i}.parquet"));
                crate::rows::write_parquet(&p, &read_rows(f).unwrap()).unwrap();
                p
            })
            .collect();
        let rows_pq: Vec<BatchRow> = merge(&pq).unwrap().into_iter().map(|s| s.row).collect();
        assert_eq!(rows_pq, rows);
        let stats_pq = summarize(&rows_pq);
        assert_eq!(body(&markdown(&stats_pq, &pq, &[])), body(&md));
        assert_eq!(crate::report::svg(&stats_pq), svg);
    }

    #[test]
    fn committed_parquet_fixture_matches_its_csv() {
        // shard_b.parquet is shard_b.csv written by write_parquet (used by the e2e test);
        // regenerate with RULESIM_WRITE_FIXTURES=1
        let csv_rows = read_rows(&fixture("shard_b.csv")).unwrap();
        if std::env::var_os("RULESIM_WRITE_FIXTURES").is_some() {
            crate::rows::write_parquet(&fixture("shard_b.parquet"), &csv_rows).unwrap();
        }
        assert_eq!(read_rows(&fixture("shard_b.parquet")).unwrap(), csv_rows);
    }
}

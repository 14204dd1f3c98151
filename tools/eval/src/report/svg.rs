//! `report.svg`: the paper's benchmark figure, one panel of grouped bars with whiskers per
//! share of [`metrics`] (collision, success, each rule's violations).

use std::fmt::Write as _;

use super::{GroupStats, Share, metrics};

/// XML text escaping.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Bar colours per series rank: light to dark blue up to four series, a categorical palette
/// beyond.
fn shade(i: usize, n: usize) -> &'static str {
    const RAMP: &[&str] = &["#9ecae1", "#4292c6", "#08519c", "#08306b"];
    const TWO: &[&str] = &["#9ecae1", "#08519c"];
    const MANY: &[&str] = &[
        "#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#edc948", "#b07aa1", "#ff9da7",
    ];
    match n {
        1 => "#4292c6",
        2 => TWO[i.min(1)],
        3 | 4 => RAMP[i.min(RAMP.len() - 1)],
        _ => MANY[i % MANY.len()],
    }
}

/// The benchmark figure: one panel per share of [`metrics`] (`<g class="panel">`, row by row,
/// two a row up to four panels, else three), grouped bars per variant, one bar per budget, 95 %
/// CI whiskers. Every bar is a `<rect class="bar">`, every whisker a `<g class="whisker">`.
pub fn svg(stats: &[GroupStats]) -> String {
    // (name, label) in group order
    let mut variants: Vec<(String, String)> = Vec::new();
    let mut budgets: Vec<u32> = Vec::new();
    for g in stats {
        if !variants.iter().any(|(v, _)| *v == g.variant) {
            variants.push((g.variant.clone(), g.label.clone()));
        }
        if !budgets.contains(&g.iterations) {
            budgets.push(g.iterations);
        }
    }
    budgets.sort_unstable();
    // every group has the same shares (the report's rules)
    let panels: Vec<String> = stats.first().map_or_else(
        || vec!["Collision".into(), "Success".into()],
        |g| metrics(g).into_iter().map(|(t, _)| t).collect(),
    );
    let groups: Vec<BarGroup> = variants
        .iter()
        .map(|(v, label)| BarGroup {
            label: label.clone(),
            bars: budgets
                .iter()
                .map(|b| {
                    stats
                        .iter()
                        .find(|g| &g.variant == v && g.iterations == *b)
                        .map(|g| metrics(g).into_iter().map(|(_, m)| m).collect())
                })
                .collect(),
        })
        .collect();
    let legend: Vec<String> = budgets.iter().map(|b| format!("{b} iterations")).collect();
    let n_ok: usize = stats.iter().map(|g| g.ok).sum();
    bar_figure(&BarFigure {
        title: "Share of episodes per variant and iteration budget (95 % Wilson CI)",
        legend: &legend,
        panels: &panels,
        groups: &groups,
        footer: &format!(
            "Bars: share of the episodes that ran (status ok; {n_ok} in all); whiskers: 95 % Wilson score interval."
        ),
    })
}

/// One group of bars on the x axis of every panel: its label and, per series of the legend,
/// that series' share in each panel (`None`: the series has no bar in this group).
pub struct BarGroup {
    /// The label under the group.
    pub label: String,
    /// Per series, the shares in panel order.
    pub bars: Vec<Option<Vec<Share>>>,
}

/// A figure of grouped bars with 95 % whiskers, one panel per share.
pub struct BarFigure<'a> {
    /// The title line.
    pub title: &'a str,
    /// The series, one bar per group each, shaded in this order.
    pub legend: &'a [String],
    /// The panels' titles.
    pub panels: &'a [String],
    /// The groups, left to right.
    pub groups: &'a [BarGroup],
    /// The line under the panels.
    pub footer: &'a str,
}

/// Draws a [`BarFigure`]: panels row by row (two a row up to four panels, else three), every
/// bar a `<rect class="bar">` with its share as a tooltip, every whisker a `<g class="whisker">`.
pub fn bar_figure(f: &BarFigure<'_>) -> String {
    let (panels, groups) = (f.panels, f.groups);
    let nv = groups.len().max(1) as f64;
    let nb = f.legend.len().max(1) as f64;
    let (pw, ph) = (600.0, 330.0); // panel size
    let (ml, mr, mt, mb) = (56.0, 12.0, 34.0, 78.0); // plot margins inside a panel
    let (top, gap) = (56.0, 16.0);
    let cols = if panels.len() <= 4 { 2 } else { 3 };
    let rows = panels.len().div_ceil(cols);
    let width = cols as f64 * pw + (cols + 1) as f64 * gap;
    let height = top + rows as f64 * ph + rows as f64 * gap + 14.0;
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
        r##"<text x="{gap}" y="24" font-size="16" font-weight="bold">{}</text>"##,
        esc(f.title)
    );
    // legend
    let mut lx = gap;
    for (i, b) in f.legend.iter().enumerate() {
        let _ = writeln!(
            s,
            r##"<rect class="legend" x="{lx}" y="36" width="14" height="14" fill="{}" stroke="#333" stroke-width="0.5"/><text x="{}" y="47">{}</text>"##,
            shade(i, f.legend.len()),
            lx + 20.0,
            esc(b)
        );
        lx += 30.0 + 7.0 * b.chars().count() as f64;
    }
    if groups.is_empty() {
        let _ = writeln!(
            s,
            r##"<text x="{}" y="{}" text-anchor="middle">no episodes</text>"##,
            width / 2.0,
            height / 2.0
        );
    }
    for (pi, title) in panels.iter().enumerate() {
        let ox = gap + (pi % cols) as f64 * (pw + gap);
        let oy = top + (pi / cols) as f64 * (ph + gap);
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
        for (vi, group) in groups.iter().enumerate() {
            let label = &group.label;
            let cx = x0 + (vi as f64 + 0.5) * gw;
            let lx = cx;
            let ly = y0 + h + 14.0;
            let _ = writeln!(
                s,
                r##"<text x="{lx:.1}" y="{ly:.1}" text-anchor="end" transform="rotate(-30 {lx:.1} {ly:.1})">{}</text>"##,
                esc(label)
            );
            for (bi, b) in f.legend.iter().enumerate() {
                let Some(&m) = group
                    .bars
                    .get(bi)
                    .and_then(Option::as_ref)
                    .and_then(|v| v.get(pi))
                else {
                    continue;
                };
                if m.n == 0 {
                    continue;
                }
                let bx = cx - nb * bw / 2.0 + bi as f64 * bw;
                let bh = m.p * h;
                let _ = writeln!(
                    s,
                    r##"<rect class="bar" x="{bx:.1}" y="{:.1}" width="{:.1}" height="{bh:.1}" fill="{}" stroke="#333" stroke-width="0.5"><title>{} {}: {} ({}/{})</title></rect>"##,
                    y0 + h - bh,
                    bw - 1.0,
                    shade(bi, f.legend.len()),
                    esc(label),
                    esc(b),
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
    let _ = writeln!(
        s,
        r##"<text x="{gap}" y="{:.1}" fill="#444">{}</text>"##,
        height - 10.0,
        esc(f.footer)
    );
    s.push_str("</svg>\n");
    s
}

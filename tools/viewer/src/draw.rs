//! Drawing with SVG: the road and goal (drawn once), the vehicles of one tick, and one static
//! frame as a standalone document with a caption.

use std::fmt::Write as _;

use rulesim_schemas::ViolationEvent;
use rulesim_world::map::{Polyline, Vec2, box_corners};

use crate::EpisodeView;

/// A number with at most `dec` decimals, trailing zeros dropped.
pub(crate) fn num(x: f64, dec: usize) -> String {
    let mut s = format!("{x:.dec$}");
    if s.contains('.') {
        while s.ends_with('0') {
            s.pop();
        }
        if s.ends_with('.') {
            s.pop();
        }
    }
    if s == "-0" { "0".into() } else { s }
}

/// Screen point of a world point: metres, y negated.
fn pt(p: Vec2) -> String {
    format!("{},{}", num(p.x, 2), num(-p.y, 2))
}

fn points(ps: &[Vec2]) -> String {
    ps.iter().map(|&p| pt(p)).collect::<Vec<_>>().join(" ")
}

/// Escapes text for XML/HTML content and attribute values.
pub(crate) fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// World bounds of the picture: road, goal and every vehicle box, plus a margin.
pub(crate) fn bounds(view: &EpisodeView) -> (Vec2, Vec2) {
    let (mut lo, mut hi) = view.road.drivable.bounds();
    let mut add = |p: &Vec2| {
        lo = lo.inf(p);
        hi = hi.sup(p);
    };
    view.goal.iter().for_each(&mut add);
    for f in &view.frames {
        for v in f {
            let (l, w) = view.sizes[&v.id];
            box_corners(Vec2::new(v.x, v.y), v.theta, l, w)
                .iter()
                .for_each(&mut add);
        }
    }
    let m = Vec2::new(3.0, 3.0);
    (lo - m, hi + m)
}

/// The left and right edges of a lane.
fn lane_edges(line: &Polyline, widths: &[f64]) -> [Vec<Vec2>; 2] {
    let cum = line.cumulative();
    let edge = |sign: f64| {
        cum.iter()
            .zip(widths)
            .map(|(&s, &w)| line.to_cartesian(s, sign * w / 2.0))
            .collect()
    };
    [edge(1.0), edge(-1.0)]
}

/// The road (drivable area, lane edges, dashed centerlines) and the goal, as SVG elements.
pub(crate) fn static_layer(view: &EpisodeView) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<g id=\"road\"><polygon class=\"drivable\" points=\"{}\"/>",
        points(view.road.drivable.points())
    );
    for lane in &view.road.lanes {
        for e in lane_edges(&lane.centerline, &lane.widths) {
            let _ = writeln!(
                s,
                "<polyline class=\"lane-edge\" points=\"{}\"/>",
                points(&e)
            );
        }
    }
    for lane in &view.road.lanes {
        let _ = writeln!(
            s,
            "<polyline class=\"centerline\" data-lane=\"{}\" points=\"{}\"><title>lane {}</title></polyline>",
            esc(&lane.id),
            points(lane.centerline.points()),
            esc(&lane.id)
        );
    }
    s.push_str("</g>\n");
    let _ = writeln!(
        s,
        "<g id=\"goal\"><polygon class=\"goal\" points=\"{}\"><title>goal region</title></polygon></g>",
        points(&view.goal)
    );
    s
}

/// The agents involved in the violations at `tick` (the ego is always involved).
fn involved(view: &EpisodeView, tick: u64) -> Vec<u32> {
    let mut ids: Vec<u32> = view
        .violations
        .iter()
        .filter(|e| e.tick == tick)
        .flat_map(|e| e.agents.iter().copied().chain(std::iter::once(view.ego)))
        .collect();
    ids.sort_unstable();
    ids.dedup();
    ids
}

/// How far a vehicle's id label's baseline lies below the box centre (m): centres 1.3 m text.
pub(crate) const LABEL_DROP: f64 = 0.45;

/// Every active vehicle of a tick as a box with its id.
pub(crate) fn vehicle_layer(view: &EpisodeView, tick: u64) -> String {
    let hot = involved(view, tick);
    let mut s = String::new();
    for v in &view.frames[tick as usize] {
        let (l, w) = view.sizes[&v.id];
        let c = box_corners(Vec2::new(v.x, v.y), v.theta, l, w);
        let mut class = String::from("vehicle");
        if v.id == view.ego {
            class.push_str(" ego");
        }
        if hot.contains(&v.id) {
            class.push_str(" violating");
        }
        let _ = writeln!(
            s,
            "<g><polygon class=\"{class}\" data-id=\"{}\" points=\"{}\"><title>vehicle {}: {} m/s</title></polygon>\
             <text class=\"vid\" x=\"{}\" y=\"{}\">{}</text></g>",
            v.id,
            points(&c),
            v.id,
            num(v.v, 1),
            num(v.x, 2),
            num(-v.y + LABEL_DROP, 2),
            v.id
        );
    }
    s
}

/// Short text of one violation.
pub(crate) fn describe(e: &ViolationEvent) -> String {
    let who = match e.agents.as_slice() {
        [] => String::new(),
        [a] => format!(" with vehicle {a}"),
        many => format!(
            " with vehicles {}",
            many.iter()
                .map(u32::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    format!(
        "{}{}{}",
        e.rule,
        who,
        if e.at_end { " (final transit)" } else { "" }
    )
}

/// The styles of the drawing (`assets/frame.css`, one rule per line; written joined, as one
/// line).
pub(crate) fn style_svg() -> String {
    include_str!("../assets/frame.css").lines().collect()
}

/// One static frame as a standalone SVG document.
pub fn svg_frame(view: &EpisodeView, tick: u64) -> String {
    let (lo, hi) = bounds(view);
    let (w, h) = (hi.x - lo.x, hi.y - lo.y);
    let lines = {
        let at: Vec<String> = view
            .violations
            .iter()
            .filter(|e| e.tick == tick)
            .map(describe)
            .collect();
        let mut l = vec![format!(
            "{} · tick {} of {} · t = {} s · ego {} (blue)",
            view.report.scenario,
            tick,
            view.frames.len() - 1,
            format!("{:.1}", tick as f64 * view.dt),
            view.ego
        )];
        l.push(if at.is_empty() {
            "no rule violation at this tick".to_string()
        } else {
            format!("violations: {}", at.join("; "))
        });
        (l, !at.is_empty())
    };
    let cap_h = 2.2 * lines.0.len() as f64 + 1.0;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" \
         viewBox=\"{} {} {} {}\" width=\"{}\" height=\"{}\">",
        num(lo.x, 2),
        num(-hi.y, 2),
        num(w, 2),
        num(h + cap_h, 2),
        (w * 10.0).round(),
        ((h + cap_h) * 10.0).round()
    );
    let _ = writeln!(s, "<style>{}</style>", style_svg());
    let _ = writeln!(
        s,
        "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"#eef1ee\"/>",
        num(lo.x, 2),
        num(-hi.y, 2),
        num(w, 2),
        num(h + cap_h, 2)
    );
    s.push_str(&static_layer(view));
    let _ = writeln!(s, "<g id=\"vehicles\">\n{}</g>", vehicle_layer(view, tick));
    let _ = write!(s, "<g class=\"caption\">");
    for (i, line) in lines.0.iter().enumerate() {
        let _ = write!(
            s,
            "<text x=\"{}\" y=\"{}\"{}>{}</text>",
            num(lo.x + 1.0, 2),
            num(-lo.y + 1.9 + 2.2 * i as f64, 2),
            if i == 1 && lines.1 {
                " class=\"bad\""
            } else {
                ""
            },
            esc(line)
        );
    }
    s.push_str("</g>\n</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_short() {
        assert_eq!(num(1.0, 2), "1");
        assert_eq!(num(-0.001, 2), "0");
        assert_eq!(num(2.71349, 3), "2.713");
        assert_eq!(num(10.5, 2), "10.5");
    }
}

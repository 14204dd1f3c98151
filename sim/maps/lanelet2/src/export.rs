//! A rulesim map written as Lanelet2 OSM-XML in INTERACTION's conventions: nodes with lat/lon
//! only (UTM zone of the origin, local coordinates relative to it; or x/y for `.osm_xy`), one
//! lanelet per lane with left and right bound ways, neighbours sharing one `line_thin`
//! `dashed` way, outer edges `road_border`, successors sharing their end nodes, and the lane id
//! as the lanelet's `name`. Optionally bent along a circular arc, so a straight map becomes a
//! curved one with the same lane widths and topology.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use rulesim_schemas::map::MapFile;
use rulesim_world::map::{Vec2, segment_foot};

use crate::utm::LocalProjector;

/// How to export.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportOptions {
    /// The projection origin `(lat, lon)`; INTERACTION uses (0, 0).
    pub origin: (f64, f64),
    /// Bend the map along an arc of this radius (m) through its origin, turning left for a
    /// positive radius: the point (x, y) goes to the arc point at arc length x, at distance y
    /// to the left of it.
    pub bend_radius: Option<f64>,
    /// Write local x/y attributes (an `.osm_xy` copy) instead of lat/lon.
    pub xy: bool,
}

impl Default for ExportOptions {
    fn default() -> Self {
        ExportOptions {
            origin: (0.0, 0.0),
            bend_radius: None,
            xy: false,
        }
    }
}

/// Why a map cannot be written as Lanelet2.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExportError {
    /// Neighbour lanes whose facing edges do not coincide cannot share a bound way.
    #[error(
        "lanes '{a}' and '{b}' are neighbours but their facing edges are {gap:.3} m apart (at most 0.05 m): Lanelet2 neighbours share one bound"
    )]
    EdgesApart {
        /// One lane.
        a: String,
        /// Its neighbour.
        b: String,
        /// The largest gap.
        gap: f64,
    },
    /// The options are not usable.
    #[error("{0}")]
    Options(String),
    /// The map names a lane that does not exist (run it through the road builder first).
    #[error("lane '{0}' names an unknown lane")]
    UnknownLane(String),
}

fn bend(p: Vec2, r: f64) -> Vec2 {
    let th = p.x / r;
    let rad = r - p.y;
    Vec2::new(rad * th.sin(), r - rad * th.cos())
}

fn densify(pts: &[Vec2], step: f64) -> Vec<Vec2> {
    let mut p = vec![pts[0]];
    for w in pts.windows(2) {
        let k = ((w[1] - w[0]).norm() / step).ceil().max(1.0) as usize;
        for j in 1..=k {
            p.push(w[0] + (w[1] - w[0]) * (j as f64 / k as f64));
        }
    }
    p
}

/// The left and right edges of a chain of points with widths (normals averaged at vertices).
fn edges(pts: &[Vec2], ws: &[f64]) -> (Vec<Vec2>, Vec<Vec2>) {
    let n = pts.len();
    let mut l = Vec::with_capacity(n);
    let mut r = Vec::with_capacity(n);
    for i in 0..n {
        let a = pts[i.saturating_sub(1)];
        let b = pts[(i + 1).min(n - 1)];
        let t = (b - a).normalize();
        let nrm = Vec2::new(-t.y, t.x);
        l.push(pts[i] + nrm * (ws[i] / 2.0));
        r.push(pts[i] - nrm * (ws[i] / 2.0));
    }
    (l, r)
}

/// The distance from a point to a polyline and the arc length of the nearest foot.
fn dist_to(p: Vec2, line: &[Vec2]) -> (f64, f64) {
    let mut best = (f64::INFINITY, 0.0);
    let mut acc = 0.0;
    for w in line.windows(2) {
        let (d, u) = segment_foot(p, w[0], w[1]);
        let len = (w[1] - w[0]).norm();
        if d < best.0 {
            best = (d, acc + u * len);
        }
        acc += len;
    }
    best
}

/// Writes a parsed rulesim map as Lanelet2 OSM-XML.
pub fn export(map: &MapFile, opts: &ExportOptions) -> Result<String, ExportError> {
    if let Some(r) = opts.bend_radius
        && !(r.is_finite() && r.abs() >= 10.0)
    {
        return Err(ExportError::Options(format!(
            "bend radius {r}: expected a finite number of at least 10 m in magnitude"
        )));
    }
    let (lat, lon) = opts.origin;
    if !((-90.0..=90.0).contains(&lat) && (-180.0..=180.0).contains(&lon)) {
        return Err(ExportError::Options(format!(
            "origin {lat},{lon}: expected a latitude in [-90, 90] and a longitude in [-180, 180]"
        )));
    }
    let lanes: Vec<_> = map.lanes.iter().map(|l| l.get_ref()).collect();
    let index = |id: &str| lanes.iter().position(|l| l.id == id);
    let n = lanes.len();
    let mut succ: Vec<Option<usize>> = vec![None; n];
    for (i, l) in lanes.iter().enumerate() {
        if let Some(s) = l.successors.first() {
            succ[i] = Some(index(s).ok_or_else(|| ExportError::UnknownLane(l.id.clone()))?);
        }
    }
    // edges per lane, computed along each chain so that successors meet in one point
    let mut left: Vec<Option<Vec<Vec2>>> = vec![None; n];
    let mut right: Vec<Option<Vec<Vec2>>> = vec![None; n];
    let has_pred: Vec<bool> = (0..n).map(|j| succ.contains(&Some(j))).collect();
    for root in (0..n).filter(|&i| !has_pred[i]) {
        let mut chain = vec![root];
        while let Some(s) = succ[chain[chain.len() - 1]] {
            if chain.contains(&s) {
                break;
            }
            chain.push(s);
        }
        let mut pts: Vec<Vec2> = Vec::new();
        let mut ws: Vec<f64> = Vec::new();
        let mut ranges = Vec::new();
        for &i in &chain {
            let p: Vec<Vec2> = lanes[i]
                .centerline
                .iter()
                .map(|c| Vec2::new(c[0], c[1]))
                .collect();
            let skip = usize::from(!pts.is_empty());
            let start = pts.len() - skip;
            pts.extend_from_slice(&p[skip..]);
            ws.extend_from_slice(&lanes[i].widths[skip..]);
            ranges.push((i, start, pts.len()));
        }
        // edges in the map's own plane; a bend maps them afterwards (it keeps distances
        // across the arc, so the widths stay)
        let (l, r) = edges(&pts, &ws);
        let bent = |e: &[Vec2]| -> Vec<Vec2> {
            match opts.bend_radius {
                Some(rad) => densify(e, 1.0).into_iter().map(|q| bend(q, rad)).collect(),
                None => e.to_vec(),
            }
        };
        for (i, a, b) in ranges {
            if left[i].is_none() {
                left[i] = Some(bent(&l[a..b]));
                right[i] = Some(bent(&r[a..b]));
            }
        }
    }
    let left: Vec<Vec<Vec2>> = left.into_iter().map(Option::unwrap_or_default).collect();
    let right: Vec<Vec<Vec2>> = right.into_iter().map(Option::unwrap_or_default).collect();
    // ways: neighbours share the first lane's edge, with the other's vertices added on it
    struct WayOut {
        pts: Vec<Vec2>,
        shared: bool,
    }
    let mut ways: Vec<WayOut> = Vec::new();
    let mut lway = vec![usize::MAX; n];
    let mut rway = vec![usize::MAX; n];
    for i in 0..n {
        if let Some(j) = lanes[i]
            .right
            .as_deref()
            .map(|id| index(id).ok_or_else(|| ExportError::UnknownLane(lanes[i].id.clone())))
            .transpose()?
            && rway[i] == usize::MAX
            && lway[j] == usize::MAX
        {
            let base = &right[i];
            let mut on: Vec<(f64, Vec2)> = base.iter().map(|p| (dist_to(*p, base).1, *p)).collect();
            let mut gap: f64 = 0.0;
            for p in &left[j] {
                let (d, s) = dist_to(*p, base);
                gap = gap.max(d);
                on.push((s, *p));
            }
            for p in base {
                gap = gap.max(dist_to(*p, &left[j]).0);
            }
            if gap > 0.05 {
                return Err(ExportError::EdgesApart {
                    a: lanes[i].id.clone(),
                    b: lanes[j].id.clone(),
                    gap,
                });
            }
            on.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut pts: Vec<Vec2> = Vec::new();
            let mut last_s = f64::NEG_INFINITY;
            for (s, p) in on {
                if s - last_s > 0.01 {
                    // points of the neighbour are moved onto the base edge
                    let q = base_point(base, s);
                    pts.push(if base.contains(&p) { p } else { q });
                    last_s = s;
                }
            }
            ways.push(WayOut { pts, shared: true });
            rway[i] = ways.len() - 1;
            lway[j] = ways.len() - 1;
        }
    }
    for i in 0..n {
        if lway[i] == usize::MAX {
            ways.push(WayOut {
                pts: left[i].clone(),
                shared: false,
            });
            lway[i] = ways.len() - 1;
        }
        if rway[i] == usize::MAX {
            ways.push(WayOut {
                pts: right[i].clone(),
                shared: false,
            });
            rway[i] = ways.len() - 1;
        }
    }
    // nodes: one per distinct point (0.1 mm grid), so successors and tapers share nodes
    let proj = LocalProjector::new(lat, lon);
    let mut node_of: BTreeMap<(i64, i64), u64> = BTreeMap::new();
    let mut nodes: Vec<Vec2> = Vec::new();
    let mut way_nodes: Vec<Vec<u64>> = Vec::new();
    for w in &ways {
        let mut ids: Vec<u64> = Vec::new();
        for p in &w.pts {
            let key = ((p.x * 1e4).round() as i64, (p.y * 1e4).round() as i64);
            let id = *node_of.entry(key).or_insert_with(|| {
                nodes.push(*p);
                nodes.len() as u64
            });
            if ids.last() != Some(&id) {
                ids.push(id);
            }
        }
        way_nodes.push(ids);
    }
    let mut out = String::new();
    out.push_str(
        "<?xml version=\"1.0\"?>\n<osm version=\"0.6\" generator=\"rulesim map export\">\n",
    );
    for (k, p) in nodes.iter().enumerate() {
        if opts.xy {
            let _ = writeln!(
                out,
                "  <node id=\"{}\" visible=\"true\" version=\"1\" x=\"{:.4}\" y=\"{:.4}\" />",
                k + 1,
                p.x,
                p.y
            );
        } else {
            let (la, lo) = proj.to_geo(p.x, p.y);
            let _ = writeln!(
                out,
                "  <node id=\"{}\" visible=\"true\" version=\"1\" lat=\"{la:.11}\" lon=\"{lo:.11}\" />",
                k + 1
            );
        }
    }
    for (k, w) in ways.iter().enumerate() {
        let _ = writeln!(
            out,
            "  <way id=\"{}\" visible=\"true\" version=\"1\">",
            10_001 + k
        );
        for id in &way_nodes[k] {
            let _ = writeln!(out, "    <nd ref=\"{id}\" />");
        }
        if w.shared {
            out.push_str(
                "    <tag k=\"subtype\" v=\"dashed\" />\n    <tag k=\"type\" v=\"line_thin\" />\n",
            );
        } else {
            out.push_str("    <tag k=\"type\" v=\"road_border\" />\n");
        }
        out.push_str("  </way>\n");
    }
    for (i, l) in lanes.iter().enumerate() {
        let _ = writeln!(
            out,
            "  <relation id=\"{}\" visible=\"true\" version=\"1\">",
            20_001 + i
        );
        let _ = writeln!(
            out,
            "    <member type=\"way\" ref=\"{}\" role=\"left\" />",
            10_001 + lway[i]
        );
        let _ = writeln!(
            out,
            "    <member type=\"way\" ref=\"{}\" role=\"right\" />",
            10_001 + rway[i]
        );
        out.push_str("    <tag k=\"location\" v=\"city\" />\n");
        let _ = writeln!(out, "    <tag k=\"name\" v=\"{}\" />", l.id);
        out.push_str("    <tag k=\"one_way\" v=\"yes\" />\n    <tag k=\"region\" v=\"de\" />\n    <tag k=\"subtype\" v=\"road\" />\n    <tag k=\"type\" v=\"lanelet\" />\n  </relation>\n");
    }
    out.push_str("</osm>\n");
    Ok(out)
}

fn base_point(line: &[Vec2], s: f64) -> Vec2 {
    let mut acc = 0.0;
    for w in line.windows(2) {
        let len = (w[1] - w[0]).norm();
        if acc + len >= s {
            let u = if len > 0.0 { (s - acc) / len } else { 0.0 };
            return w[0] + (w[1] - w[0]) * u.clamp(0.0, 1.0);
        }
        acc += len;
    }
    line[line.len() - 1]
}

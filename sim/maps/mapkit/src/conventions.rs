//! The conventions every importer shares, on lanes it hands over as [`LaneIn`]s: one
//! successor per lane, the straightest ([`pick_successors`]); exits, lane ends, the corridor
//! order and the merge point ([`arrange`]); the drivable area as the union of the lanes'
//! outlines ([`union_outline`]); coordinates rounded as the file is written ([`r4`], [`pt`]).

use std::collections::BTreeMap;

use rulesim_schemas::map::LaneSpec;
use rulesim_world::map::{Polygon, Polyline, Vec2};

use crate::lines::dist_to;

/// How far apart the two corners of a point where the drivable area's outline touches itself
/// are moved (m): each half of it along its corner's bisector into the area, well under the
/// road builder's 1 mm edge tolerance.
pub const PINCH_GAP_M: f64 = 0.001;

/// The speed limit of a map whose file gives none (m/s): German urban, 50 km/h.
pub const DEFAULT_SPEED_LIMIT_MPS: f64 = 50.0 / 3.6;

/// A lanelet narrower than this at its end, without a successor, is a lane end (m).
pub const CLOSED_END_WIDTH_M: f64 = 1.0;

/// What the import did, for the summary line and the tests.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Report {
    /// Lanelets imported.
    pub lanelets: usize,
    /// Corridors (chains of lanes from a lane without predecessor).
    pub corridors: usize,
    /// Lanes at whose end vehicles leave the map.
    pub exits: usize,
    /// Lanes that end (vehicles must change lanes before).
    pub lane_ends: usize,
    /// The merge point, if found.
    pub merge_point: Option<[f64; 2]>,
    /// Relations skipped, by reason.
    pub skipped: BTreeMap<String, u32>,
    /// Notes on what rulesim's road cannot express (dropped successors, solid-line
    /// neighbours, holes).
    pub notes: Vec<String>,
}

/// Rounds to the 0.1 mm the map file is written with (and no negative zero).
pub fn r4(x: f64) -> f64 {
    // to the 0.1 mm the file is written with, and no negative zero
    (x * 1e4).round() / 1e4 + 0.0
}

/// A point rounded as the map file writes it ([`r4`]).
pub fn pt(p: Vec2) -> [f64; 2] {
    [r4(p.x), r4(p.y)]
}

/// True for a valid rulesim lane id (`[a-z0-9_]+`).
pub fn valid_id(s: &str) -> bool {
    !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
}

fn heading(a: Vec2, b: Vec2) -> f64 {
    (b.y - a.y).atan2(b.x - a.x)
}

fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d)
}

/// A lane as an importer hands it to the conventions both importers share ([`pick_successors`],
/// [`arrange`]): its rulesim id, centerline and widths in driving direction, and its relations
/// as indices into the importer's list.
#[derive(Debug, Clone)]
pub struct LaneIn {
    /// The rulesim lane id.
    pub id: String,
    /// Centerline in driving direction.
    pub center: Vec<Vec2>,
    /// Width at each centerline point.
    pub widths: Vec<f64>,
    /// Lanes that may continue this one, in file order (one is kept: the straightest).
    pub successors: Vec<usize>,
    /// Left neighbour a lane change may go to.
    pub left: Option<usize>,
    /// Right neighbour a lane change may go to.
    pub right: Option<usize>,
    /// Left neighbour over a line that forbids lane changes.
    pub adjacent_left: Option<usize>,
    /// Right neighbour over a line that forbids lane changes.
    pub adjacent_right: Option<usize>,
    /// The Lanelet2 lanelet it comes from.
    pub lanelet: Option<i64>,
}

impl LaneIn {
    /// The lanes beside it (left, right, then those over lines that forbid changes).
    fn beside(&self) -> impl Iterator<Item = usize> + '_ {
        [
            self.left,
            self.right,
            self.adjacent_left,
            self.adjacent_right,
        ]
        .into_iter()
        .flatten()
    }
}

/// The lanes in the order of the map file, with the merge point.
#[derive(Debug, Clone)]
pub struct Arranged {
    /// Corridor by corridor, the corridors ending at an exit first.
    pub lanes: Vec<LaneSpec>,
    /// Where the first lane end meets the lane beside it.
    pub merge_point: Option<[f64; 2]>,
    /// Every lane end (by lane id, in map order) with where it meets the corridor beside it.
    pub lane_ends: Vec<(String, [f64; 2])>,
}

/// One successor per lane, the straightest continuation; a note for each lane that had more,
/// naming lanes by `what` (`lanelet 20`) and the kept and dropped ones by their ids.
pub fn pick_successors(
    lanes: &[LaneIn],
    what: &dyn Fn(usize) -> String,
    report: &mut Report,
) -> Vec<Option<usize>> {
    let mut succ: Vec<Option<usize>> = vec![None; lanes.len()];
    for (a, lane) in lanes.iter().enumerate() {
        let cands = &lane.successors;
        let ca = &lane.center;
        let h_end = heading(ca[ca.len() - 2], ca[ca.len() - 1]);
        let best = cands.iter().copied().min_by(|&x, &y| {
            let hx = heading(lanes[x].center[0], lanes[x].center[1]);
            let hy = heading(lanes[y].center[0], lanes[y].center[1]);
            angle_diff(hx, h_end).total_cmp(&angle_diff(hy, h_end))
        });
        succ[a] = best;
        if cands.len() > 1 {
            let dropped: Vec<String> = cands
                .iter()
                .filter(|&&c| Some(c) != best)
                .map(|&c| lanes[c].id.clone())
                .collect();
            report.notes.push(format!(
                "{} has {} successors; rulesim lanes have one: kept {} (the straightest), dropped {}",
                what(a),
                cands.len(),
                lanes[best.unwrap_or(0)].id,
                dropped.join(", ")
            ));
        }
    }
    succ
}

/// The conventions both importers share, given one successor per lane ([`pick_successors`]): a
/// lane without successor is a lane end if it is narrower than [`CLOSED_END_WIDTH_M`] at its
/// end or a lane beside it goes on, else an exit; the lanes in corridor order (chains from the
/// lanes without predecessor, those ending at an exit first); the merge point where the first
/// lane end's end projects onto the corridor of the lane beside it (else onto the nearest lane
/// that goes on; else the start of a lane two lanes flow into). Fills the report's counts and
/// notes. `Err(i)`: lane `i` lies on a cycle of successors.
pub fn arrange(
    lanes: &[LaneIn],
    succ: &[Option<usize>],
    report: &mut Report,
) -> Result<Arranged, usize> {
    let n = lanes.len();
    // exits and lane ends
    let has_succ = |i: usize| succ[i].is_some();
    let exit: Vec<bool> = (0..n)
        .map(|i| {
            if has_succ(i) {
                return false;
            }
            let w_end = lanes[i].widths[lanes[i].widths.len() - 1];
            let neighbour_goes_on = lanes[i].beside().any(has_succ);
            !(w_end < CLOSED_END_WIDTH_M || neighbour_goes_on)
        })
        .collect();
    // chains from the lanes without predecessor; exit chains first, so that the corridor
    // continuing through the merge comes before the ending one
    let has_pred: Vec<bool> = (0..n).map(|j| succ.contains(&Some(j))).collect();
    let chain_of = |root: usize| {
        let mut c = vec![root];
        let mut cur = root;
        while let Some(s) = succ[cur] {
            if c.contains(&s) {
                break;
            }
            c.push(s);
            cur = s;
        }
        c
    };
    let mut chains: Vec<Vec<usize>> = (0..n).filter(|&i| !has_pred[i]).map(chain_of).collect();
    chains.sort_by_key(|c| !exit[c[c.len() - 1]]);
    report.corridors = chains.len();
    let mut order: Vec<usize> = Vec::with_capacity(n);
    for c in &chains {
        for &i in c {
            if !order.contains(&i) {
                order.push(i);
            }
        }
    }
    if let Some(i) = (0..n).find(|i| !order.contains(i)) {
        return Err(i);
    }
    report.exits = (0..n).filter(|&i| exit[i]).count();
    report.lane_ends = (0..n).filter(|&i| !has_succ(i) && !exit[i]).count();
    // the merge point: where the first lane end meets the lane beside it, projected onto
    // that lane's corridor; else the start of a lane two lanes flow into
    let corridor_line = |start: usize| -> Option<Polyline> {
        let mut pts: Vec<Vec2> = Vec::new();
        for i in chain_of(start) {
            let skip = usize::from(!pts.is_empty());
            pts.extend_from_slice(&lanes[i].center[skip..]);
        }
        Polyline::new(pts).ok()
    };
    let mut merge: Option<Vec2> = None;
    let mut lane_ends: Vec<(String, [f64; 2])> = Vec::new();
    for &i in &order {
        if has_succ(i) || exit[i] {
            continue;
        }
        let end = lanes[i].center[lanes[i].center.len() - 1];
        let own = chain_of(i);
        let beside = lanes[i].beside().next().or_else(|| {
            (0..n)
                .filter(|j| !own.contains(j) && has_succ(*j))
                .min_by(|&a, &b| {
                    dist_to(end, &lanes[a].center).total_cmp(&dist_to(end, &lanes[b].center))
                })
        });
        let Some(b) = beside else { continue };
        if let Some(line) = corridor_line(b) {
            let f = line.project(end);
            let p = line.to_cartesian(f.s.clamp(0.0, line.length()), 0.0);
            lane_ends.push((lanes[i].id.clone(), pt(p)));
            if merge.is_none() {
                merge = Some(p);
            } else {
                report.notes.push(format!(
                    "lane {} also ends (beside {}): rulesim maps have one merge point, the first is kept",
                    lanes[i].id, lanes[b].id
                ));
            }
        }
    }
    if merge.is_none()
        && let Some(j) = order
            .iter()
            .copied()
            .find(|&j| succ.iter().filter(|s| **s == Some(j)).count() >= 2)
    {
        merge = Some(lanes[j].center[0]);
    }
    report.merge_point = merge.map(pt);
    let specs = order
        .iter()
        .map(|&i| {
            let l = &lanes[i];
            LaneSpec {
                id: l.id.clone(),
                centerline: l.center.iter().map(|p| pt(*p)).collect(),
                widths: l.widths.iter().map(|w| r4(*w)).collect(),
                left: l.left.map(|j| lanes[j].id.clone()),
                right: l.right.map(|j| lanes[j].id.clone()),
                successors: succ[i].map(|j| lanes[j].id.clone()).into_iter().collect(),
                exit: exit[i],
                lanelet: l.lanelet,
                ..LaneSpec::default()
            }
        })
        .collect();
    Ok(Arranged {
        lanes: specs,
        merge_point: report.merge_point,
        lane_ends,
    })
}

/// A crossing on an edge: its parameter along the edge, its node and point.
type Cut = (f64, i64, Vec2);

/// The edges of rings split where edges of two rings cross (a new node at each crossing),
/// and the number of crossings. Rings that only share bounds (the same nodes) have none.
fn split_crossings(rings: &[Vec<(i64, Vec2)>]) -> (Vec<Vec<(i64, Vec2)>>, usize) {
    struct Edge {
        ring: usize,
        k: usize,
        a: (i64, Vec2),
        b: (i64, Vec2),
        lo: Vec2,
        hi: Vec2,
    }
    let mut es: Vec<Edge> = Vec::new();
    for (r, ring) in rings.iter().enumerate() {
        for k in 0..ring.len() {
            let (a, b) = (ring[k], ring[(k + 1) % ring.len()]);
            es.push(Edge {
                ring: r,
                k,
                a,
                b,
                lo: a.1.inf(&b.1),
                hi: a.1.sup(&b.1),
            });
        }
    }
    let mut order: Vec<usize> = (0..es.len()).collect();
    order.sort_by(|&x, &y| es[x].lo.x.total_cmp(&es[y].lo.x).then(x.cmp(&y)));
    let mut next_id = rings.iter().flatten().map(|(id, _)| *id).max().unwrap_or(0) + 1;
    // per edge: (parameter along it, node) of the crossings on it
    let mut cuts: BTreeMap<(usize, usize), Vec<Cut>> = BTreeMap::new();
    let mut crossings = 0;
    let mut made: Vec<(i64, Vec2)> = Vec::new();
    for (n, &i) in order.iter().enumerate() {
        let e = &es[i];
        for &j in &order[n + 1..] {
            let f = &es[j];
            if f.lo.x > e.hi.x {
                break;
            }
            if f.ring == e.ring || f.lo.y > e.hi.y || f.hi.y < e.lo.y {
                continue;
            }
            let ids = [e.a.0, e.b.0];
            if ids.contains(&f.a.0) || ids.contains(&f.b.0) {
                continue;
            }
            let (p, q) = (e.a.1, e.b.1 - e.a.1);
            let (s, d) = (f.a.1, f.b.1 - f.a.1);
            let den = q.perp(&d);
            if den.abs() < 1e-12 {
                continue;
            }
            let u = (s - p).perp(&d) / den;
            let v = (s - p).perp(&q) / den;
            let eps = 1e-9;
            if u > eps && u < 1.0 - eps && v > eps && v < 1.0 - eps {
                let x = p + q * u;
                crossings += 1;
                // three edges through one point meet at one node
                let id = match made.iter().find(|(_, y)| (*y - x).norm() < 1e-7) {
                    Some(&(id, _)) => id,
                    None => {
                        next_id += 1;
                        made.push((next_id, x));
                        next_id
                    }
                };
                cuts.entry((e.ring, e.k)).or_default().push((u, id, x));
                cuts.entry((f.ring, f.k)).or_default().push((v, id, x));
            }
        }
    }
    let split = rings
        .iter()
        .enumerate()
        .map(|(r, ring)| {
            let mut out = Vec::with_capacity(ring.len());
            for (k, node) in ring.iter().enumerate() {
                out.push(*node);
                if let Some(c) = cuts.get_mut(&(r, k)) {
                    c.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
                    c.dedup_by_key(|x| x.1);
                    out.extend(c.iter().map(|(_, id, p)| (*id, *p)));
                }
            }
            out
        })
        .collect();
    (split, crossings)
}

/// The outline of the union of rings (counter-clockwise or not, each a closed list of points
/// with node ids; points two rings share must have the same id): every ring as directed edges
/// between nodes, split where the edges of two rings cross (overlapping lanes: the edges inside
/// another ring are dropped); edges two rings share (a common bound, a successor's cap)
/// cancel, the rest chain into loops (through a point where the outline touches itself, the two
/// corners moved [`PINCH_GAP_M`] apart). One outer loop is the area (loops inside it are part of
/// it); inner loops (holes) are noted and count as drivable. Messages call the rings `noun`
/// (`lanelets`) and a node `at(id, point)`.
pub fn union_outline(
    rings: &[Vec<(i64, Vec2)>],
    noun: &str,
    at: &dyn Fn(i64, Vec2) -> String,
    report: &mut Report,
) -> Result<Vec<[f64; 2]>, String> {
    let (split, crossings) = split_crossings(rings);
    if crossings > 0 {
        report.notes.push(format!(
            "the {noun} overlap: their outlines cross at {crossings} point(s), the area is their union"
        ));
    }
    let rings = &split[..];
    // where rings overlap, an edge inside another ring is no edge of the union
    let polys: Vec<(Polygon, Vec2, Vec2)> = if crossings > 0 {
        rings
            .iter()
            .map(|r| {
                let p = Polygon::new_unchecked(r.iter().map(|(_, p)| *p).collect());
                let (lo, hi) = p.bounds();
                (p, lo, hi)
            })
            .collect()
    } else {
        Vec::new()
    };
    let inside_other = |r: usize, m: Vec2| {
        polys.iter().enumerate().any(|(j, (p, lo, hi))| {
            j != r
                && m.x > lo.x
                && m.x < hi.x
                && m.y > lo.y
                && m.y < hi.y
                && p.contains_point(m)
                && p.boundary_distance(m) > 1e-6
        })
    };
    let mut coord: BTreeMap<i64, Vec2> = BTreeMap::new();
    let mut edges: BTreeMap<(i64, i64), i32> = BTreeMap::new();
    let mut directed: std::collections::BTreeSet<(i64, i64)> = std::collections::BTreeSet::new();
    for (r, ring) in rings.iter().enumerate() {
        for (id, p) in ring {
            coord.insert(*id, *p);
        }
        for k in 0..ring.len() {
            let (a, pa) = ring[k];
            let (b, pb) = ring[(k + 1) % ring.len()];
            if a == b || (pa - pb).norm() < 1e-9 {
                continue;
            }
            if crossings > 0 && inside_other(r, (pa + pb) / 2.0) {
                continue;
            }
            if crossings > 0 {
                // overlapping rings: an edge two of them run the same way is one edge, and it
                // is the union's where no ring runs it the other way (below)
                directed.insert((a, b));
            } else if let Some(c) = edges.get_mut(&(b, a)) {
                *c -= 1;
                if *c == 0 {
                    edges.remove(&(b, a));
                }
            } else {
                *edges.entry((a, b)).or_insert(0) += 1;
            }
        }
    }
    for &(a, b) in &directed {
        if !directed.contains(&(b, a)) {
            edges.insert((a, b), 1);
        }
    }
    let mut next: BTreeMap<i64, Vec<i64>> = BTreeMap::new();
    for &(a, b) in edges.keys() {
        next.entry(a).or_default().push(b);
    }
    // a node with several outgoing edges is a point where the outline touches itself (two
    // lanes meeting at a corner only): the loop through it takes the rightmost turn, which
    // keeps to the outline of the union, and passes the point twice (separated below)
    let mut pinches: Vec<i64> = next
        .iter()
        .filter(|(_, out)| out.len() > 1)
        .map(|(a, _)| *a)
        .collect();
    let mut loops: Vec<Vec<(i64, Vec2)>> = Vec::new();
    while let Some(start) = next
        .iter()
        .find(|(_, out)| out.len() == 1)
        .or_else(|| next.iter().next())
        .map(|(a, _)| *a)
    {
        let mut ring: Vec<(i64, Vec2)> = Vec::new();
        let mut prev: Option<i64> = None;
        let mut cur = start;
        loop {
            let Some(outs) = next.get_mut(&cur).filter(|o| !o.is_empty()) else {
                return Err(format!(
                    "the {noun}' outline is open at {} (do neighbours share their bounds and successors their ends?)",
                    at(cur, coord[&cur])
                ));
            };
            let k = match prev {
                Some(pv) if outs.len() > 1 => {
                    let d_in = coord[&cur] - coord[&pv];
                    let turn = |b: i64| {
                        let d = coord[&b] - coord[&cur];
                        d_in.perp(&d).atan2(d_in.dot(&d))
                    };
                    (0..outs.len())
                        .min_by(|&x, &y| turn(outs[x]).total_cmp(&turn(outs[y])))
                        .unwrap_or(0)
                }
                _ => 0,
            };
            let nx = outs.remove(k);
            if outs.is_empty() {
                next.remove(&cur);
            }
            ring.push((cur, coord[&cur]));
            prev = Some(cur);
            cur = nx;
            if cur == start && next.get(&start).is_none_or(|o| o.is_empty()) {
                break;
            }
            if ring.len() > 4 * edges.len() + 4 {
                return Err(format!(
                    "the {noun}' outline does not close at {}",
                    at(cur, coord[&cur])
                ));
            }
        }
        loops.push(ring);
    }
    pinches.retain(|p| {
        loops
            .iter()
            .any(|l| l.iter().filter(|(id, _)| id == p).count() > 1)
    });
    for p in &pinches {
        report.notes.push(format!(
            "the {noun}' outline touches itself at {}: its two corners there are moved {PINCH_GAP_M} m apart into the area, so that it is one simple polygon",
            at(*p, coord[p])
        ));
    }
    let mut loops: Vec<Vec<Vec2>> = loops
        .into_iter()
        .map(|l| {
            let m = l.len();
            (0..m)
                .map(|i| {
                    let (id, b) = l[i];
                    if l.iter().filter(|(j, _)| *j == id).count() < 2 {
                        return b;
                    }
                    let (a, c) = (l[(i + m - 1) % m].1, l[(i + 1) % m].1);
                    let (u, v) = ((a - b).normalize(), (c - b).normalize());
                    let convex = (b - a).perp(&(c - b)) > 0.0;
                    let mut dir = u + v;
                    if dir.norm() < 1e-9 {
                        dir = Vec2::new(-v.y, v.x);
                    } else if !convex {
                        dir = -dir;
                    }
                    b + dir.normalize() * PINCH_GAP_M / 2.0
                })
                .collect()
        })
        .collect();
    let area = |p: &[Vec2]| Polygon::new_unchecked(p.to_vec()).signed_area();
    let mut outer: Vec<usize> = (0..loops.len())
        .filter(|&i| area(&loops[i]) > 0.0)
        .collect();
    // a loop inside the largest one (lanes overlapping a little: their edges do not cancel)
    // is part of it
    outer.sort_by(|&a, &b| area(&loops[b]).total_cmp(&area(&loops[a])));
    if outer.len() > 1 {
        let big = Polygon::new_unchecked(loops[outer[0]].clone());
        let inside: Vec<usize> = outer[1..]
            .iter()
            .copied()
            .filter(|&i| {
                loops[i]
                    .iter()
                    .all(|p| big.contains_point(*p) || big.boundary_distance(*p) < 1e-6)
            })
            .collect();
        if !inside.is_empty() {
            report.notes.push(format!(
                "the {noun} overlap in {} place(s) inside the area: counted as drivable",
                inside.len()
            ));
            loops = (0..loops.len())
                .filter(|i| !inside.contains(i))
                .map(|i| loops[i].clone())
                .collect();
            outer = (0..loops.len())
                .filter(|&i| area(&loops[i]) > 0.0)
                .collect();
        }
    }
    let [o] = outer.as_slice() else {
        return Err(format!(
            "the {noun} form {} separate areas: rulesim's drivable area is one simple polygon (import one road at a time)",
            outer.len()
        ));
    };
    let holes = loops.len() - 1;
    if holes > 0 {
        report.notes.push(format!(
            "the {noun} enclose {holes} hole(s); rulesim's drivable area has none, so they count as drivable"
        ));
    }
    // drop vertices on a straight line through their neighbours
    let ring = &loops[*o];
    let m = ring.len();
    let kept: Vec<[f64; 2]> = (0..m)
        .filter(|&i| {
            let (a, b, c) = (ring[(i + m - 1) % m], ring[i], ring[(i + 1) % m]);
            // keep it if it lies off the chord of its neighbours by more than the 0.1 mm the
            // file is written with, or turns back
            (b - a).perp(&(c - a)).abs() > 1e-4 * (c - a).norm() || (b - a).dot(&(c - b)) < 0.0
        })
        .map(|i| pt(ring[i]))
        .collect();
    Ok(kept)
}

//! Lanelets from relations: bounds oriented by their roles, centerlines and widths from the
//! bounds, and the routing topology (successors by shared end nodes, neighbours by shared
//! bound ways and whether their line allows a lane change).

use std::collections::BTreeMap;

use rulesim_mapkit::{CENTERLINE_TOLERANCE_M, ImportError, Pos, dist_to, simplify};
use rulesim_world::map::{Polyline, Vec2};

use crate::osm::{Osm, Relation, Way};

/// One bound of a lanelet, in driving direction.
#[derive(Debug, Clone)]
pub struct Bound {
    /// The way.
    pub way: i64,
    /// True if the way is stored against the driving direction (reversed here).
    pub reversed: bool,
    /// Node ids in driving direction.
    pub nodes: Vec<i64>,
    /// Points in driving direction.
    pub pts: Vec<Vec2>,
}

/// A lanelet with its computed centerline.
#[derive(Debug, Clone)]
pub struct Lanelet {
    /// The relation id.
    pub id: i64,
    /// Its `name` tag, if any.
    pub name: Option<String>,
    /// Left bound.
    pub left: Bound,
    /// Right bound.
    pub right: Bound,
    /// Centerline in driving direction.
    pub center: Vec<Vec2>,
    /// Width at each centerline point (distance to the left plus to the right bound).
    pub widths: Vec<f64>,
    /// Where the relation starts in the file.
    pub at: Pos,
}

/// What lanelets there are and how they connect (indices into `lanelets`).
#[derive(Debug, Clone, Default)]
pub struct Topology {
    /// Lanelets in file order.
    pub lanelets: Vec<Lanelet>,
    /// Successors of each lanelet, in file order.
    pub successors: Vec<Vec<usize>>,
    /// Left neighbour a lane change may go to.
    pub left: Vec<Option<usize>>,
    /// Right neighbour a lane change may go to.
    pub right: Vec<Option<usize>>,
    /// Left neighbour over a line that forbids lane changes.
    pub adjacent_left: Vec<Option<usize>>,
    /// Right neighbour over a line that forbids lane changes.
    pub adjacent_right: Vec<Option<usize>>,
    /// Relations skipped, by reason (`type=regulatory_element`, `lanelet subtype=crosswalk`).
    pub skipped: BTreeMap<String, u32>,
}

/// Lanelet subtypes a car may drive on (Lanelet2's German vehicle rules).
const VEHICLE_SUBTYPES: [&str; 3] = ["road", "highway", "play_street"];

fn polyline_len(p: &[Vec2]) -> f64 {
    p.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// Points at the arc-length fractions `ts` (sorted, in [0, 1]) of a polyline.
fn at_fractions(p: &[Vec2], ts: &[f64]) -> Vec<Vec2> {
    let total = polyline_len(p);
    let mut out = Vec::with_capacity(ts.len());
    let mut seg = 0;
    let mut start = 0.0;
    for &t in ts {
        let s = t * total;
        while seg + 2 < p.len() && start + (p[seg + 1] - p[seg]).norm() < s {
            start += (p[seg + 1] - p[seg]).norm();
            seg += 1;
        }
        let len = (p[seg + 1] - p[seg]).norm();
        let u = if len > 0.0 {
            ((s - start) / len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push(p[seg] + (p[seg + 1] - p[seg]) * u);
    }
    out
}

fn fractions(p: &[Vec2]) -> Vec<f64> {
    let total = polyline_len(p);
    let mut acc = 0.0;
    let mut out = vec![0.0];
    for w in p.windows(2) {
        acc += (w[1] - w[0]).norm();
        out.push(if total > 0.0 { acc / total } else { 0.0 });
    }
    out
}

/// The centerline of two bounds in driving direction: both resampled at the union of their
/// vertices' arc-length fractions, midpoints of equal fractions, then simplified (2 cm); the width at
/// each point is its distance to the left plus its distance to the right bound.
pub fn centerline(left: &[Vec2], right: &[Vec2]) -> (Vec<Vec2>, Vec<f64>) {
    let mut ts: Vec<f64> = fractions(left);
    ts.extend(fractions(right));
    ts.sort_by(f64::total_cmp);
    ts.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let l = at_fractions(left, &ts);
    let r = at_fractions(right, &ts);
    let mid: Vec<Vec2> = l.iter().zip(&r).map(|(a, b)| (a + b) / 2.0).collect();
    // drop coincident consecutive midpoints
    let mut pts: Vec<Vec2> = Vec::with_capacity(mid.len());
    for p in mid {
        if pts.last().is_none_or(|q| (p - q).norm() > 1e-6) {
            pts.push(p);
        }
    }
    let keep = if pts.len() > 2 {
        simplify(&pts, CENTERLINE_TOLERANCE_M)
    } else {
        (0..pts.len()).collect()
    };
    let center: Vec<Vec2> = keep.iter().map(|&i| pts[i]).collect();
    let widths = center
        .iter()
        .map(|c| dist_to(*c, left) + dist_to(*c, right))
        .collect();
    (center, widths)
}

fn signed_area(p: &[Vec2]) -> f64 {
    let n = p.len();
    (0..n)
        .map(|i| {
            let (a, b) = (p[i], p[(i + 1) % n]);
            a.x * b.y - b.x * a.y
        })
        .sum::<f64>()
        / 2.0
}

fn orient(a: Vec2, b: Vec2, c: Vec2) -> f64 {
    (b - a).perp(&(c - a))
}

/// The first proper crossing of a segment of `a` with one of `b` (touching does not count).
fn crossing(a: &[Vec2], b: &[Vec2]) -> Option<Vec2> {
    for s in a.windows(2) {
        for t in b.windows(2) {
            let (o1, o2) = (orient(s[0], s[1], t[0]), orient(s[0], s[1], t[1]));
            let (o3, o4) = (orient(t[0], t[1], s[0]), orient(t[0], t[1], s[1]));
            let eps = 1e-9;
            if ((o1 > eps && o2 < -eps) || (o1 < -eps && o2 > eps))
                && ((o3 > eps && o4 < -eps) || (o3 < -eps && o4 > eps))
            {
                let u = o3 / (o3 - o4);
                return Some(s[0] + (s[1] - s[0]) * u);
            }
        }
    }
    None
}

struct Ctx<'a> {
    file: &'a str,
    osm: &'a Osm,
}

impl Ctx<'_> {
    fn bound(&self, rel: &Relation, role: &str) -> Result<(i64, &Way), ImportError> {
        let what = format!("lanelet {}", rel.id);
        let ms: Vec<_> = rel.members.iter().filter(|m| m.role == role).collect();
        let [m] = ms.as_slice() else {
            return Err(ImportError::element(
                self.file,
                rel.at,
                &what,
                format!(
                    "expected exactly one member with role \"{role}\" (a way), found {}",
                    ms.len()
                ),
            ));
        };
        if m.kind != "way" {
            return Err(ImportError::element(
                self.file,
                rel.at,
                &what,
                format!(
                    "its {role} bound must be a way, found a {} ({})",
                    m.kind, m.id
                ),
            ));
        }
        let way = self.osm.ways.get(&m.id).ok_or_else(|| {
            ImportError::element(
                self.file,
                rel.at,
                &what,
                format!("its {role} bound, way {}, is not in the file", m.id),
            )
        })?;
        Ok((m.id, way))
    }

    fn points(
        &self,
        rel: &Relation,
        role: &str,
        id: i64,
        way: &Way,
    ) -> Result<Vec<Vec2>, ImportError> {
        let what = format!("way {id} ({role} bound of lanelet {})", rel.id);
        let mut pts: Vec<Vec2> = Vec::with_capacity(way.nodes.len());
        for n in &way.nodes {
            let node = self.osm.nodes.get(n).ok_or_else(|| {
                ImportError::element(
                    self.file,
                    way.at,
                    &what,
                    format!("node {n} is not in the file"),
                )
            })?;
            pts.push(Vec2::new(node.x, node.y));
        }
        let distinct = pts
            .windows(2)
            .filter(|w| (w[1] - w[0]).norm() > 1e-6)
            .count()
            + 1;
        if pts.len() < 2 || distinct < 2 {
            return Err(ImportError::element(
                self.file,
                way.at,
                &what,
                format!(
                    "a bound needs at least two distinct points, found {}",
                    if pts.is_empty() { 0 } else { distinct }
                ),
            ));
        }
        Ok(pts)
    }

    fn lanelet(&self, rel: &Relation) -> Result<Lanelet, ImportError> {
        let (lw, lway) = self.bound(rel, "left")?;
        let (rw, rway) = self.bound(rel, "right")?;
        let mut l = self.points(rel, "left", lw, lway)?;
        let mut r = self.points(rel, "right", rw, rway)?;
        let mut ln = lway.nodes.clone();
        let mut rn = rway.nodes.clone();
        let (mut lrev, mut rrev) = (false, false);
        // the right bound runs the way the left one does ...
        let (l0, l1, r0, r1) = (l[0], l[l.len() - 1], r[0], r[r.len() - 1]);
        if (l0 - r0).norm() + (l1 - r1).norm() > (l0 - r1).norm() + (l1 - r0).norm() {
            r.reverse();
            rn.reverse();
            rrev = true;
        }
        // ... and the left bound lies on the left: the ring left-forward, right-backward then
        // turns clockwise
        let ring: Vec<Vec2> = l.iter().chain(r.iter().rev()).copied().collect();
        if signed_area(&ring) > 0.0 {
            l.reverse();
            r.reverse();
            ln.reverse();
            rn.reverse();
            lrev = !lrev;
            rrev = !rrev;
        }
        if let Some(p) = crossing(&l, &r) {
            return Err(ImportError::element(
                self.file,
                rel.at,
                &format!("lanelet {}", rel.id),
                format!(
                    "its left bound (way {lw}) and right bound (way {rw}) cross at ({:.3}, {:.3})",
                    p.x, p.y
                ),
            ));
        }
        let (center, widths) = centerline(&l, &r);
        if center.len() < 2 || Polyline::new(center.clone()).is_err() {
            return Err(ImportError::element(
                self.file,
                rel.at,
                &format!("lanelet {}", rel.id),
                "its bounds enclose no length (the centerline has fewer than two distinct points)"
                    .into(),
            ));
        }
        Ok(Lanelet {
            id: rel.id,
            name: rel.tags.get("name").cloned(),
            left: Bound {
                way: lw,
                reversed: lrev,
                nodes: ln,
                pts: l,
            },
            right: Bound {
                way: rw,
                reversed: rrev,
                nodes: rn,
                pts: r,
            },
            center,
            widths,
            at: rel.at,
        })
    }
}

/// Whether a lane change across a way is allowed, seen from the lanelet that has it as its
/// `side` bound (Lanelet2's line types: `dashed` both ways, `solid`/`solid_solid` never,
/// `dashed_solid` from the way's left side only and `solid_dashed` from its right side only,
/// `virtual` always; borders and curbs never).
fn change_allowed(way: &Way, side_is_left_bound: bool, reversed: bool) -> bool {
    let ty = way.tags.get("type").map(String::as_str).unwrap_or("");
    let sub = way.tags.get("subtype").map(String::as_str).unwrap_or("");
    // the lanelet lies on the way's right side if the way is its left bound in the stored
    // direction (and the other way round)
    let lanelet_right_of_way = side_is_left_bound != reversed;
    match ty {
        "virtual" => true,
        "line_thin" | "line_thick" => match sub {
            "dashed" => true,
            "dashed_solid" => !lanelet_right_of_way,
            "solid_dashed" => lanelet_right_of_way,
            _ => false,
        },
        _ => false,
    }
}

/// Reads the lanelets of a parsed file and connects them.
pub fn topology(file: &str, osm: &Osm) -> Result<Topology, ImportError> {
    let ctx = Ctx { file, osm };
    let mut t = Topology::default();
    for rel in &osm.relations {
        let ty = rel.tags.get("type").map(String::as_str).unwrap_or("(none)");
        if ty != "lanelet" {
            *t.skipped.entry(format!("type={ty}")).or_insert(0) += 1;
            continue;
        }
        let sub = rel
            .tags
            .get("subtype")
            .map(String::as_str)
            .unwrap_or("road");
        if !VEHICLE_SUBTYPES.contains(&sub) {
            *t.skipped
                .entry(format!("lanelet subtype={sub}"))
                .or_insert(0) += 1;
            continue;
        }
        t.lanelets.push(ctx.lanelet(rel)?);
    }
    let n = t.lanelets.len();
    if n == 0 {
        return Err(ImportError::Map {
            file: file.to_string(),
            message: "the file has no lanelets (relations with type=lanelet for vehicles)".into(),
        });
    }
    let ll = &t.lanelets;
    let first = |b: &Bound| b.nodes[0];
    let last = |b: &Bound| b.nodes[b.nodes.len() - 1];
    t.successors = (0..n)
        .map(|a| {
            (0..n)
                .filter(|&b| {
                    b != a
                        && first(&ll[b].left) == last(&ll[a].left)
                        && first(&ll[b].right) == last(&ll[a].right)
                })
                .collect()
        })
        .collect();
    t.left = vec![None; n];
    t.right = vec![None; n];
    t.adjacent_left = vec![None; n];
    t.adjacent_right = vec![None; n];
    for a in 0..n {
        for b in 0..n {
            if a == b {
                continue;
            }
            // b is a's left neighbour: a's left bound is b's right bound, the same way run the
            // same way
            let (la, rb) = (&ll[a].left, &ll[b].right);
            if la.way == rb.way && la.reversed == rb.reversed {
                let way = &osm.ways[&la.way];
                if change_allowed(way, true, la.reversed) {
                    t.left[a] = Some(b);
                } else {
                    t.adjacent_left[a] = Some(b);
                }
            }
            let (ra, lb) = (&ll[a].right, &ll[b].left);
            if ra.way == lb.way && ra.reversed == lb.reversed {
                let way = &osm.ways[&ra.way];
                if change_allowed(way, false, ra.reversed) {
                    t.right[a] = Some(b);
                } else {
                    t.adjacent_right[a] = Some(b);
                }
            }
        }
    }
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> Vec2 {
        Vec2::new(x, y)
    }

    #[test]
    fn centerline_resamples_by_arc_length_not_index() {
        // left: two points; right: three, with a kink; the midpoints pair equal fractions
        let left = [v(0.0, 3.0), v(10.0, 3.0)];
        let right = [v(0.0, 0.0), v(1.0, 0.0), v(10.0, 0.0)];
        let (c, w) = centerline(&left, &right);
        assert_eq!(c, vec![v(0.0, 1.5), v(10.0, 1.5)]);
        assert!(w.iter().all(|w| (w - 3.0).abs() < 1e-12));
        // a taper: the right bound closes in on the left one
        let left = [v(0.0, 0.0), v(70.0, 0.0)];
        let right = [v(0.0, -3.0), v(35.0, -3.0), v(70.0, 0.0)];
        let (c, w) = centerline(&left, &right);
        assert_eq!(c.len(), 3, "{c:?}");
        assert!((w[0] - 3.0).abs() < 1e-9 && w[2].abs() < 1e-9);
        assert!(
            (c[1].x - 35.0).abs() < 0.2 && (c[1].y + 1.5).abs() < 0.01,
            "{:?}",
            c[1]
        );
    }

    #[test]
    fn simplify_keeps_corners_only() {
        let p: Vec<Vec2> = (0..=10)
            .map(|i| v(f64::from(i), 0.0))
            .chain([v(10.0, 5.0)])
            .collect();
        assert_eq!(simplify(&p, 0.01), vec![0, 10, 11]);
    }

    #[test]
    fn crossings_are_proper_intersections() {
        assert!(crossing(&[v(0.0, 0.0), v(10.0, 0.0)], &[v(0.0, -1.0), v(10.0, 1.0)]).is_some());
        // touching at an end point does not count
        assert!(crossing(&[v(0.0, 0.0), v(10.0, 0.0)], &[v(0.0, -3.0), v(10.0, 0.0)]).is_none());
    }
}

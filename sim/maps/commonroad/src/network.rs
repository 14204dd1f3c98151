//! A CommonRoad lanelet network to a rulesim road, by the conventions every importer shares
//! (`rulesim-mapkit`): one lane per vehicle lanelet (`l<id>`), its centre line the midpoints of
//! the bounds' paired points as commonroad-io's `center_vertices` (equal point counts
//! required), its width at each point the distance to the left plus to the right bound, both
//! simplified together to the importers' 0.02 m; successors from the file (one kept, the
//! straightest); `adjacentLeft`/`adjacentRight` with `drivingDir="same"` as neighbours, a lane
//! change allowed across the lanelet's own bound unless its `lineMarking` forbids it (then the
//! neighbour is written as `adjacent_left`/`adjacent_right`); opposite-direction lanelets are
//! lanes of their own and not neighbours; the lanelet types, line markings and per-lanelet
//! speed limits (traffic signs) on the lanes; exits, lane ends and merge points by the shared
//! rules; the drivable area as the union of the lanelets.
//!
//! Overlapping lanelets (a merge's converging lanelets, an intersection's crossing ones) are all
//! lanes; the drivable area is their union. What a rulesim road cannot hold is dropped and said
//! in the [`Report`]: non-vehicle lanelets (sidewalks, crosswalks, bicycle lanes, ...), lanelets
//! that share no edge with the largest connected part (a second carriageway: rulesim's drivable
//! area is one simple polygon), degenerate lanelets, successors that do not start where their
//! predecessor ends (the road builder joins within 0.05 m).

use std::collections::BTreeMap;

use rulesim_mapkit::{
    CENTERLINE_TOLERANCE_M, ImportError, LaneIn, MapDoc, arrange, dist_to, pick_successors, pt, r4,
    simplify_with_widths, union_outline,
};
use rulesim_schemas::map::{LaneType, LineMarking, MAP_FORMAT, MAP_VERSION, MapSource};
use rulesim_world::map::{Polygon, Vec2, segment_foot};

use crate::read::{CommonRoad, Lanelet};
use crate::signs::speed_limits;

/// Lanelet types no car drives on: such lanelets become no lanes.
pub const NON_VEHICLE_TYPES: [LaneType; 8] = [
    LaneType::Sidewalk,
    LaneType::Crosswalk,
    LaneType::BicycleLane,
    LaneType::BusStop,
    LaneType::Border,
    LaneType::Parking,
    LaneType::Restricted,
    LaneType::RestrictedArea,
];

/// Road users that are vehicles (commonroad-io's `RoadUser`): a lanelet whose users name none
/// of them becomes no lane.
const VEHICLE_USERS: [&str; 7] = [
    "vehicle",
    "car",
    "truck",
    "bus",
    "priorityVehicle",
    "motorcycle",
    "taxi",
];

/// Bound points closer than this are one point of the drivable area's outline, and a point this
/// close to another lanelet's bound segment is put into it (m).
const SNAP_M: f64 = 0.05;

/// What the import of the lanelet network did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Report {
    /// Lanelets in the file.
    pub lanelets: usize,
    /// Lanes written (one per imported lanelet).
    pub lanes: usize,
    /// Corridors.
    pub corridors: usize,
    /// Lanes at whose end vehicles leave the map.
    pub exits: usize,
    /// Lanes that end.
    pub lane_ends: usize,
    /// The map's merge point (the first lane end's).
    pub merge_point: Option<[f64; 2]>,
    /// Lanes with a speed limit of their own.
    pub speed_limits: usize,
    /// Lanelets that became no lane, by reason (`type sidewalk`, `overlaps another lanelet`).
    pub dropped: BTreeMap<String, u32>,
    /// Elements read but not imported, by kind (`trafficSign 206`, `intersection`).
    pub skipped: BTreeMap<String, u32>,
    /// What rulesim's road cannot express, one note each.
    pub notes: Vec<String>,
}

/// The parsed types of a lanelet, each named in an error if rulesim does not know it.
fn types_of(file: &str, l: &Lanelet) -> Result<Vec<LaneType>, ImportError> {
    l.types
        .iter()
        .map(|t| {
            LaneType::parse(t).ok_or_else(|| {
                ImportError::element(
                    file,
                    l.at,
                    &format!("lanelet {}", l.id),
                    format!(
                        "<laneletType>{t}</laneletType>: not a CommonRoad lanelet type (expected one of {})",
                        LaneType::NAMES.join(", ")
                    ),
                )
            })
        })
        .collect()
}

fn marking_of(
    file: &str,
    l: &Lanelet,
    side: &str,
    m: &Option<String>,
) -> Result<Option<LineMarking>, ImportError> {
    m.as_deref()
        .map(|m| {
            LineMarking::parse(m).ok_or_else(|| {
                ImportError::element(
                    file,
                    if side == "left" { l.left.at } else { l.right.at },
                    &format!("lanelet {} {side} bound", l.id),
                    format!(
                        "<lineMarking>{m}</lineMarking>: not a CommonRoad line marking (expected one of {})",
                        LineMarking::NAMES.join(", ")
                    ),
                )
            })
        })
        .transpose()
}

/// Whether a lane change across a lanelet's bound with `marking` is allowed, from the lanelet's
/// side (`left_bound`: the bound on its left). The bound runs in the lanelet's direction, so
/// the lanelet lies on the right of its left bound: `solid_dashed` (solid on the line's left,
/// dashed on its right) lets it cross its left bound and not its right one, `dashed_solid` the
/// other way round; dashed lines, unknown markings and no marking allow it; solid ones and
/// curbs do not.
pub fn change_allowed(marking: Option<LineMarking>, left_bound: bool) -> bool {
    use LineMarking as M;
    match marking {
        None | Some(M::Dashed | M::BroadDashed | M::DashedDashed | M::Unknown | M::NoMarking) => {
            true
        }
        Some(M::SolidDashed) => left_bound,
        Some(M::DashedSolid) => !left_bound,
        Some(M::Solid | M::BroadSolid | M::SolidSolid | M::Curb | M::LoweredCurb) => false,
    }
}

/// The id of lanelet `id`'s lane.
pub fn lane_id(id: i64) -> String {
    if id < 0 {
        format!("l_n{}", id.unsigned_abs())
    } else {
        format!("l{id}")
    }
}

/// One imported lanelet's geometry.
struct Geometry {
    center: Vec<Vec2>,
    widths: Vec<f64>,
    /// Right bound forward, then the left bound backward (counter-clockwise for a lanelet whose
    /// left bound lies on its left).
    ring: Vec<Vec2>,
}

fn geometry(l: &Lanelet) -> Option<Geometry> {
    let (lp, rp) = (&l.left.pts, &l.right.pts);
    let mut center: Vec<Vec2> = Vec::with_capacity(lp.len());
    for (a, b) in lp.iter().zip(rp) {
        let c = (a + b) / 2.0;
        if center.last().is_none_or(|q| (c - q).norm() > 1e-6) {
            center.push(c);
        }
    }
    if center.len() < 2 {
        return None;
    }
    let widths: Vec<f64> = center
        .iter()
        .map(|c| dist_to(*c, lp) + dist_to(*c, rp))
        .collect();
    let keep = simplify_with_widths(&center, &widths, CENTERLINE_TOLERANCE_M);
    let mut ring: Vec<Vec2> = Vec::with_capacity(lp.len() + rp.len());
    for p in rp.iter().chain(lp.iter().rev()) {
        if ring.last().is_none_or(|q| (p - q).norm() > 1e-9) {
            ring.push(*p);
        }
    }
    if ring.len() > 1 && (ring[0] - ring[ring.len() - 1]).norm() <= 1e-9 {
        ring.pop();
    }
    if ring.len() < 3 {
        return None;
    }
    let polygon = Polygon::new_unchecked(ring.clone());
    if polygon.signed_area() < 0.0 {
        ring.reverse();
    }
    Some(Geometry {
        center: keep.iter().map(|&i| center[i]).collect(),
        widths: keep.iter().map(|&i| widths[i]).collect(),
        ring,
    })
}

/// Node ids for the rings' points: points within [`SNAP_M`] share one, and a point that lies
/// within [`SNAP_M`] of another ring's segment is put into that segment, so that the bounds two
/// lanelets share become the same edges (and cancel in the union).
fn node_rings(rings: &[&[Vec2]]) -> Vec<Vec<(i64, Vec2)>> {
    // every point, snapped
    let mut nodes: Vec<Vec2> = Vec::new();
    let mut grid: BTreeMap<(i64, i64), Vec<usize>> = BTreeMap::new();
    let cell = |p: Vec2| ((p.x / SNAP_M).floor() as i64, (p.y / SNAP_M).floor() as i64);
    let mut node = |p: Vec2, nodes: &mut Vec<Vec2>| -> usize {
        let (cx, cy) = cell(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                if let Some(ids) = grid.get(&(cx + dx, cy + dy)) {
                    for &i in ids {
                        if (nodes[i] - p).norm() <= SNAP_M {
                            return i;
                        }
                    }
                }
            }
        }
        nodes.push(p);
        grid.entry((cx, cy)).or_default().push(nodes.len() - 1);
        nodes.len() - 1
    };
    let ids: Vec<Vec<usize>> = rings
        .iter()
        .map(|r| r.iter().map(|p| node(*p, &mut nodes)).collect())
        .collect();
    // a coarse grid of the nodes for the segment tests
    const COARSE_M: f64 = 5.0;
    let mut coarse: BTreeMap<(i64, i64), Vec<usize>> = BTreeMap::new();
    for (i, p) in nodes.iter().enumerate() {
        coarse
            .entry((
                (p.x / COARSE_M).floor() as i64,
                (p.y / COARSE_M).floor() as i64,
            ))
            .or_default()
            .push(i);
    }
    ids.iter()
        .map(|ring| {
            let mut out: Vec<(i64, Vec2)> = Vec::with_capacity(ring.len());
            for k in 0..ring.len() {
                let (a, b) = (ring[k], ring[(k + 1) % ring.len()]);
                let (pa, pb) = (nodes[a], nodes[b]);
                out.push((a as i64, pa));
                let len = (pb - pa).norm();
                if len <= 2.0 * SNAP_M {
                    continue;
                }
                let dir = (pb - pa) / len;
                let (lo, hi) = (pa.inf(&pb), pa.sup(&pb));
                let (x0, x1) = (
                    ((lo.x - SNAP_M) / COARSE_M).floor() as i64,
                    ((hi.x + SNAP_M) / COARSE_M).floor() as i64,
                );
                let (y0, y1) = (
                    ((lo.y - SNAP_M) / COARSE_M).floor() as i64,
                    ((hi.y + SNAP_M) / COARSE_M).floor() as i64,
                );
                let mut inner: Vec<(f64, usize)> = Vec::new();
                for cx in x0..=x1 {
                    for cy in y0..=y1 {
                        let Some(cands) = coarse.get(&(cx, cy)) else {
                            continue;
                        };
                        for &i in cands {
                            if i == a || i == b {
                                continue;
                            }
                            let q = nodes[i] - pa;
                            let t = q.dot(&dir);
                            if t > SNAP_M && t < len - SNAP_M && dir.perp(&q).abs() <= SNAP_M {
                                inner.push((t, i));
                            }
                        }
                    }
                }
                inner.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
                inner.dedup_by_key(|x| x.1);
                out.extend(inner.into_iter().map(|(_, i)| (i as i64, nodes[i])));
            }
            out
        })
        .collect()
}

/// Union-find root.
fn root(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// The road of a CommonRoad file's lanelet network.
pub fn build(
    file: &str,
    cr: &CommonRoad,
    name: String,
    speed_limit_mps: Option<f64>,
) -> Result<(MapDoc, Report), ImportError> {
    let mut report = Report {
        lanelets: cr.lanelets.len(),
        ..Report::default()
    };
    // references and bounds
    let mut index: BTreeMap<i64, usize> = BTreeMap::new();
    for (i, l) in cr.lanelets.iter().enumerate() {
        if index.insert(l.id, i).is_some() {
            return Err(ImportError::element(
                file,
                l.at,
                &format!("lanelet {}", l.id),
                "a second lanelet with this id".into(),
            ));
        }
    }
    let sign_ids: Vec<i64> = cr.signs.iter().map(|s| s.id).collect();
    for l in &cr.lanelets {
        let what = format!("lanelet {}", l.id);
        let refs = l
            .predecessors
            .iter()
            .map(|r| ("predecessor", *r))
            .chain(l.successors.iter().map(|r| ("successor", *r)))
            .chain(l.adjacent_left.map(|a| ("adjacentLeft", a.id)))
            .chain(l.adjacent_right.map(|a| ("adjacentRight", a.id)));
        for (kind, r) in refs {
            if !index.contains_key(&r) {
                return Err(ImportError::element(
                    file,
                    l.at,
                    &what,
                    format!("its {kind} {r} is not a lanelet of the file"),
                ));
            }
        }
        if let Some(s) = l.signs.iter().find(|s| !sign_ids.contains(s)) {
            return Err(ImportError::element(
                file,
                l.at,
                &what,
                format!("its trafficSignRef {s} is not a trafficSign of the file"),
            ));
        }
        if l.left.pts.len() != l.right.pts.len() {
            return Err(ImportError::element(
                file,
                l.at,
                &what,
                format!(
                    "its left bound has {} points and its right bound {}: CommonRoad pairs them point by point (expected equal counts)",
                    l.left.pts.len(),
                    l.right.pts.len()
                ),
            ));
        }
    }
    if cr.lanelets.is_empty() {
        return Err(ImportError::map(
            file,
            "the file has no lanelets (<lanelet> elements): nothing to drive on".into(),
        ));
    }
    let limits = speed_limits(file, cr)?;
    // which lanelets can be lanes
    let dropped = |report: &mut Report, why: String| {
        *report.dropped.entry(why).or_insert(0) += 1;
    };
    let n = cr.lanelets.len();
    let mut types: Vec<Vec<LaneType>> = Vec::with_capacity(n);
    let mut geo: Vec<Option<Geometry>> = Vec::with_capacity(n);
    for l in &cr.lanelets {
        let t = types_of(file, l)?;
        let _ = marking_of(file, l, "left", &l.left.marking)?;
        let _ = marking_of(file, l, "right", &l.right.marking)?;
        let non_vehicle = t.iter().find(|t| NON_VEHICLE_TYPES.contains(t));
        let g = if let Some(nv) = non_vehicle {
            dropped(&mut report, format!("type {}", nv.name()));
            None
        } else if !l.users.is_empty()
            && !l.users.iter().any(|u| VEHICLE_USERS.contains(&u.as_str()))
        {
            dropped(&mut report, format!("users {}", l.users.join(" ")));
            None
        } else {
            let g = geometry(l);
            if g.is_none() {
                dropped(&mut report, "encloses no length".into());
                report.notes.push(format!(
                    "lanelet {}: its bounds enclose no length (fewer than two distinct centre points): no lane",
                    l.id
                ));
            }
            g
        };
        types.push(t);
        geo.push(g);
    }
    // overlapping lanelets (a merge's converging lanelets, an intersection's) are all kept:
    // the drivable area is their union
    let kept: Vec<usize> = (0..n).filter(|&i| geo[i].is_some()).collect();
    // the largest connected part
    let rings: Vec<&[Vec2]> = kept
        .iter()
        .map(|&i| geo[i].as_ref().map_or(&[][..], |g| &g.ring[..]))
        .collect();
    let id_rings = node_rings(&rings);
    // connected: sharing an edge of the outline (touching at a point only does not connect,
    // rulesim's drivable area being one simple polygon)
    let mut parent: Vec<usize> = (0..kept.len()).collect();
    let mut owner: BTreeMap<(i64, i64), usize> = BTreeMap::new();
    for (k, ring) in id_rings.iter().enumerate() {
        for e in 0..ring.len() {
            let (a, b) = (ring[e].0, ring[(e + 1) % ring.len()].0);
            if a == b {
                continue;
            }
            let key = (a.min(b), a.max(b));
            if let Some(&o) = owner.get(&key) {
                let (x, y) = (root(&mut parent, o), root(&mut parent, k));
                parent[x.max(y)] = x.min(y);
            } else {
                owner.insert(key, k);
            }
        }
    }
    let mut size: BTreeMap<usize, usize> = BTreeMap::new();
    for k in 0..kept.len() {
        *size.entry(root(&mut parent, k)).or_insert(0) += 1;
    }
    let Some((&main, _)) = size.iter().max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0))) else {
        return Err(ImportError::map(
            file,
            "the file has no lanelets a vehicle drives on (all are sidewalks, crosswalks, bicycle lanes, ...)".into(),
        ));
    };
    let mut lanelets: Vec<usize> = Vec::new();
    let mut lane_rings: Vec<Vec<(i64, Vec2)>> = Vec::new();
    for (k, &i) in kept.iter().enumerate() {
        if root(&mut parent, k) == main {
            lanelets.push(i);
            lane_rings.push(id_rings[k].clone());
        } else {
            dropped(&mut report, "shares no edge with the largest part".into());
            report.notes.push(format!(
                "lanelet {} shares no edge with the largest connected part of the network: rulesim's drivable area is one simple polygon, so it is no lane",
                cr.lanelets[i].id
            ));
        }
    }
    let drivable = union_outline(
        &lane_rings,
        "lanelets",
        &|_, p| format!("({:.3}, {:.3})", p.x, p.y),
        &mut rulesim_mapkit::Report::default(),
    )
    .map_err(|m| ImportError::map(file, m))?;
    // a centre point just outside the area (the end of a taper whose bound points were joined
    // with a neighbour's, within SNAP_M) moves onto its edge
    let area_pts: Vec<Vec2> = drivable.iter().map(|p| Vec2::new(p[0], p[1])).collect();
    let area = Polygon::new_unchecked(area_pts.clone());
    let mut moved: Vec<String> = Vec::new();
    let mut onto_area = |lanelet: i64, p: Vec2| -> Vec2 {
        if area.contains_point(p) || area.boundary_distance(p) <= 1e-4 {
            return p;
        }
        let m = area_pts.len();
        let (mut best, mut foot) = (f64::INFINITY, p);
        for i in 0..m {
            let (a, b) = (area_pts[i], area_pts[(i + 1) % m]);
            let (d, u) = segment_foot(p, a, b);
            if d < best {
                best = d;
                foot = a + (b - a) * u;
            }
        }
        if best > SNAP_M {
            return p;
        }
        moved.push(format!(
            "lanelet {lanelet}: its centre point ({:.3}, {:.3}) lay {best:.3} m outside the drivable area (bound points within {SNAP_M} m are joined): moved onto its edge",
            p.x, p.y
        ));
        foot
    };
    let centers: Vec<Vec<Vec2>> = lanelets
        .iter()
        .map(|&i| {
            let id = cr.lanelets[i].id;
            geo[i].as_ref().map_or_else(Vec::new, |g| {
                g.center.iter().map(|p| onto_area(id, *p)).collect()
            })
        })
        .collect();
    report.notes.append(&mut moved);
    // lanes
    let pos: BTreeMap<i64, usize> = lanelets
        .iter()
        .enumerate()
        .map(|(k, &i)| (cr.lanelets[i].id, k))
        .collect();
    let g = |k: usize| {
        geo[lanelets[k]]
            .as_ref()
            .unwrap_or_else(|| unreachable!("kept"))
    };
    let mut lanes: Vec<LaneIn> = Vec::with_capacity(lanelets.len());
    for (k, &i) in lanelets.iter().enumerate() {
        let l = &cr.lanelets[i];
        let mut successors = Vec::new();
        for s in &l.successors {
            match pos.get(s) {
                None => report.notes.push(format!(
                    "lanelet {}: its successor {s} is no lane, so it has none there",
                    l.id
                )),
                Some(&j) => {
                    let (end, start) = (centers[k][centers[k].len() - 1], centers[j][0]);
                    if (end - start).norm() > 0.05 {
                        report.notes.push(format!(
                            "lanelet {}: its successor {s} starts {:.3} m from its end (rulesim joins within 0.05 m): not its successor",
                            l.id,
                            (end - start).norm()
                        ));
                    } else {
                        successors.push(j);
                    }
                }
            }
        }
        let side = |adj: Option<crate::read::Adjacent>,
                    marking: &Option<String>,
                    left_bound: bool,
                    report: &mut Report|
         -> (Option<usize>, Option<usize>) {
            let Some(a) = adj else { return (None, None) };
            let kind = if left_bound { "left" } else { "right" };
            let Some(&j) = pos.get(&a.id) else {
                report.notes.push(format!(
                    "lanelet {}: its {kind} neighbour {} is no lane",
                    l.id, a.id
                ));
                return (None, None);
            };
            if !a.same {
                report.notes.push(format!(
                    "lanelet {} and its {kind} neighbour {} run in opposite directions: not neighbours for rulesim (each is a lane of its own)",
                    l.id, a.id
                ));
                return (None, None);
            }
            let m = marking.as_deref().and_then(LineMarking::parse);
            if change_allowed(m, left_bound) {
                (Some(j), None)
            } else {
                (None, Some(j))
            }
        };
        let (left, adjacent_left) = side(l.adjacent_left, &l.left.marking, true, &mut report);
        let (right, adjacent_right) = side(l.adjacent_right, &l.right.marking, false, &mut report);
        lanes.push(LaneIn {
            id: lane_id(l.id),
            center: centers[k].clone(),
            widths: g(k).widths.clone(),
            successors,
            left,
            right,
            adjacent_left,
            adjacent_right,
            lanelet: Some(l.id),
        });
    }
    let mut shared = rulesim_mapkit::Report::default();
    let succ = pick_successors(
        &lanes,
        &|k| format!("lanelet {}", cr.lanelets[lanelets[k]].id),
        &mut shared,
    );
    let arranged = arrange(&lanes, &succ, &mut shared).map_err(|k| {
        let l = &cr.lanelets[lanelets[k]];
        ImportError::element(
            file,
            l.at,
            &format!("lanelet {}", l.id),
            "lies on a cycle of successors: rulesim roads need lanes that start somewhere".into(),
        )
    })?;
    report.notes.extend(
        shared
            .notes
            .into_iter()
            .filter(|n| !n.contains("rulesim maps have one merge point")),
    );
    report.corridors = shared.corridors;
    report.exits = shared.exits;
    report.lane_ends = shared.lane_ends;
    report.merge_point = arranged.merge_point;
    // what CommonRoad adds to each lane
    let by_id: BTreeMap<&str, usize> = lanes
        .iter()
        .enumerate()
        .map(|(k, l)| (l.id.as_str(), k))
        .collect();
    let several = arranged.lane_ends.len() > 1;
    let mut specs = arranged.lanes;
    for spec in &mut specs {
        let k = by_id[spec.id.as_str()];
        let i = lanelets[k];
        let l = &cr.lanelets[i];
        spec.adjacent_left = lanes[k].adjacent_left.map(|j| lanes[j].id.clone());
        spec.adjacent_right = lanes[k].adjacent_right.map(|j| lanes[j].id.clone());
        spec.types = types[i].clone();
        spec.left_line = l.left.marking.as_deref().and_then(LineMarking::parse);
        spec.right_line = l.right.marking.as_deref().and_then(LineMarking::parse);
        spec.speed_limit_mps = limits[i].map(r4);
        if several {
            spec.merge_point = arranged
                .lane_ends
                .iter()
                .find(|(id, _)| *id == spec.id)
                .map(|(_, p)| *p);
        }
    }
    report.lanes = specs.len();
    report.speed_limits = specs.iter().filter(|s| s.speed_limit_mps.is_some()).count();
    for (kind, _) in &cr.other {
        *report.skipped.entry(kind.clone()).or_insert(0) += 1;
    }
    let speed = speed_limit_mps
        .or_else(|| {
            specs
                .iter()
                .filter_map(|s| s.speed_limit_mps)
                .max_by(f64::total_cmp)
        })
        .unwrap_or(rulesim_mapkit::DEFAULT_SPEED_LIMIT_MPS);
    let base = std::path::Path::new(file)
        .file_name()
        .map_or_else(|| file.to_string(), |n| n.to_string_lossy().into_owned());
    let doc = MapDoc {
        format: MAP_FORMAT,
        version: MAP_VERSION,
        name,
        speed_limit_mps: r4(speed),
        source: MapSource {
            file: base,
            format: format!("commonroad-{}", cr.version),
            origin: None,
            zone: None,
        },
        drivable_area: drivable,
        merge_point: arranged.merge_point.map(|p| pt(Vec2::new(p[0], p[1]))),
        lanes: specs,
    };
    Ok((doc, report))
}

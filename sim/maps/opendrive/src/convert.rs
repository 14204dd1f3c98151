//! OpenDRIVE roads to a rulesim road: one rulesim lane per driving lane and lane section
//! (id `r<road>_s<section>_<m|p><|lane id|>`: `r0_s0_m2` is lane -2 of road 0's first section),
//! its centre line and widths sampled densely along the reference line (lane offset plus the
//! widths of the lanes inside it) and simplified until the centre line lies within
//! [`CENTERLINE_TOLERANCE_M`] of the samples and the widths within the same of theirs.
//! Right lanes (negative ids) run along the reference line, left lanes against it. Successors
//! follow lane links into the next section or, at a road's end, through the road link (its
//! contact point) into the linked road; neighbours are adjacent driving lanes of one section
//! and side, over a road mark whose `laneChange` allows the change (others are listed). Other
//! lane types (shoulder, border, ...) become no lanes but widen the drivable area: the union of
//! the roads' outer borders. Exits, lane ends and the merge point follow the conventions shared
//! with every importer (`rulesim-mapkit`).

use std::collections::BTreeMap;

use rulesim_mapkit::{
    CENTERLINE_TOLERANCE_M, LaneIn, MapDoc, Pos, arrange, pick_successors, pt, simplify,
    simplify_with_widths, union_outline,
};
use rulesim_schemas::map::{MAP_FORMAT, MAP_VERSION, MapSource};
use rulesim_world::map::Vec2;

use crate::geometry::pose_at;
use crate::xodr::{LaneChange, Offset, Road, Xodr, piecewise};
use crate::{ImportError, ImportOptions};

/// The longest step between two samples along the reference line (m); the chord of a sample
/// step deviates from the curve by κh²/8, under 0.2 mm for radii down to 6 m.
pub const SAMPLE_STEP_M: f64 = 0.1;

/// A lane narrower than this (m, a rounding of a width polynomial's zero) counts as 0 wide; a
/// lane narrower than its negative is an error.
const WIDTH_SLACK_M: f64 = 0.01;

/// How close two roads' corner points must be to count as one (m): the road builder's join
/// tolerance for successors.
const CORNER_SNAP_M: f64 = 0.05;

/// The most samples one lane section may take ([`SAMPLE_STEP_M`] apart: 200 km).
const MAX_SAMPLES: usize = 2_000_000;

/// What the import did, for the summary line and the tests.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Report {
    /// Roads read.
    pub roads: usize,
    /// Driving lanes imported as rulesim lanes (one per lane section).
    pub lanes: usize,
    /// Corridors (chains of lanes from a lane without predecessor).
    pub corridors: usize,
    /// Lanes at whose end vehicles leave the map.
    pub exits: usize,
    /// Lanes that end (vehicles must change lanes before).
    pub lane_ends: usize,
    /// The merge point written to the map.
    pub merge_point: Option<[f64; 2]>,
    /// The merge point by the importers' convention (written unless one was given).
    pub computed_merge_point: Option<[f64; 2]>,
    /// The header offset, if it was applied.
    pub header_offset: Option<Offset>,
    /// Centre line points per lane, in map order.
    pub points: Vec<(String, usize)>,
    /// Points of the drivable area.
    pub area_points: usize,
    /// What became no lane, by kind (`lane type=shoulder`, `junction`).
    pub skipped: BTreeMap<String, u32>,
    /// Notes on what rulesim's road cannot express.
    pub notes: Vec<String>,
}

/// A driving lane of one section, sampled.
struct Driving {
    road: usize,
    section: usize,
    id: i32,
    center: Vec<Vec2>,
    widths: Vec<f64>,
    at: Pos,
}

fn sanitize(id: &str) -> String {
    id.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect()
}

fn lane_name(road: &Road, section: usize, id: i32) -> String {
    format!(
        "r{}_s{section}_{}{}",
        sanitize(&road.id),
        if id < 0 { 'm' } else { 'p' },
        id.unsigned_abs()
    )
}

/// The sample positions of section `k`: its start and end, every place a geometry or a
/// polynomial record begins, and steps of at most [`SAMPLE_STEP_M`] in between.
fn sample_s(file: &str, road: &Road, k: usize) -> Result<Vec<f64>, ImportError> {
    let sec = &road.sections[k];
    let (s0, s1) = (sec.s, road.section_end(k));
    if (s1 - s0) / SAMPLE_STEP_M > MAX_SAMPLES as f64 {
        return Err(ImportError::element(
            file,
            sec.at,
            &format!("road {} laneSection", road.id),
            format!("{:.0} m long: more than rulesim samples", s1 - s0),
        ));
    }
    let mut breaks = vec![s0, s1];
    breaks.extend(road.geometries.iter().map(|g| g.s));
    breaks.extend(road.lane_offsets.iter().map(|o| o.s));
    for l in sec.left.iter().chain(&sec.right) {
        breaks.extend(l.widths.iter().map(|w| s0 + w.s));
    }
    breaks.retain(|s| (s0..=s1).contains(s));
    breaks.sort_by(f64::total_cmp);
    breaks.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
    let mut out = Vec::new();
    for w in breaks.windows(2) {
        let n = ((w[1] - w[0]) / SAMPLE_STEP_M).ceil().max(1.0) as usize;
        out.extend((0..n).map(|i| w[0] + (w[1] - w[0]) * i as f64 / n as f64));
    }
    out.push(s1);
    Ok(out)
}

/// The lateral positions of section `k`'s lane borders at `s`: `[left, right]`, each from the
/// centre lane (the lane offset) outwards, one border per lane.
pub(crate) fn borders(
    file: &str,
    road: &Road,
    k: usize,
    s: f64,
) -> Result<[Vec<f64>; 2], ImportError> {
    let sec = &road.sections[k];
    let off = piecewise(&road.lane_offsets, s);
    let mut out = [vec![off], vec![off]];
    for (side, lanes, sign) in [(0, &sec.left, 1.0), (1, &sec.right, -1.0)] {
        let mut t = off;
        for l in lanes {
            let w = piecewise(&l.widths, s - sec.s);
            if !(w.is_finite() && w >= -WIDTH_SLACK_M) {
                return Err(ImportError::element(
                    file,
                    l.at,
                    &format!("road {} lane {}", road.id, l.id),
                    format!("its width is {w:.3} m at s = {s:.3}: expected widths >= 0"),
                ));
            }
            t += sign * w.max(0.0);
            out[side].push(t);
        }
    }
    Ok(out)
}

/// Whether a vehicle may cross from lane `from` to lane `to` of one side over the border they
/// share, the outer border of the inner one, with these road marks.
fn change_allowed(marks: &[LaneChange], from: i32, to: i32) -> bool {
    marks.is_empty()
        || marks.iter().any(|m| match m {
            LaneChange::Both => true,
            LaneChange::Increase => to > from,
            LaneChange::Decrease => to < from,
            LaneChange::None => false,
        })
}

/// The road of a parsed OpenDRIVE file.
pub fn build(file: &str, x: &Xodr, opts: &ImportOptions) -> Result<(MapDoc, Report), ImportError> {
    let offset = x.offset.filter(|_| opts.header_offset);
    let frame = |p: Vec2| match offset {
        Some(o) => {
            let (sin, cos) = o.hdg.sin_cos();
            Vec2::new(cos * p.x - sin * p.y + o.x, sin * p.x + cos * p.y + o.y)
        }
        None => p,
    };
    let mut report = Report {
        roads: x.roads.len(),
        header_offset: offset,
        ..Report::default()
    };
    if x.junctions > 0 {
        report.skipped.insert("junction".into(), x.junctions as u32);
        report.notes.push(format!(
            "{} junction(s): junctions are not imported (their connecting roads are, as roads)",
            x.junctions
        ));
    }
    // every section sampled: driving lanes and the road's outer borders
    let mut driving: Vec<Driving> = Vec::new();
    // per road: its right and its left outer border, along s
    let mut edges: Vec<(Vec<Vec2>, Vec<Vec2>)> = Vec::new();
    for (r, road) in x.roads.iter().enumerate() {
        let (mut right_edge, mut left_edge): (Vec<Vec2>, Vec<Vec2>) = (Vec::new(), Vec::new());
        for (k, sec) in road.sections.iter().enumerate() {
            for l in sec.left.iter().chain(&sec.right) {
                if l.kind != "driving" {
                    *report
                        .skipped
                        .entry(format!("lane type={}", l.kind))
                        .or_insert(0) += 1;
                }
            }
            let ss = sample_s(file, road, k)?;
            let mut lanes: Vec<(i32, Vec<Vec2>, Vec<f64>)> = sec
                .left
                .iter()
                .chain(&sec.right)
                .filter(|l| l.kind == "driving")
                .map(|l| (l.id, Vec::new(), Vec::new()))
                .collect();
            for &s in &ss {
                let pose = pose_at(road, s);
                let [left, right] = borders(file, road, k, s)?;
                for (id, c, w) in lanes.iter_mut() {
                    let ts = if *id > 0 { &left } else { &right };
                    let j = id.unsigned_abs() as usize;
                    let (t_in, t_out) = (ts[j - 1], ts[j]);
                    c.push(frame(pose.lateral((t_in + t_out) / 2.0)));
                    w.push((t_out - t_in).abs());
                }
                right_edge.push(frame(pose.lateral(right[right.len() - 1])));
                left_edge.push(frame(pose.lateral(left[left.len() - 1])));
                if !(pose.p.x.is_finite() && pose.p.y.is_finite() && pose.hdg.is_finite()) {
                    return Err(ImportError::element(
                        file,
                        road.at,
                        &format!("road {}", road.id),
                        format!("its plan view gives no finite point at s = {s}"),
                    ));
                }
            }
            for (id, mut c, mut w) in lanes {
                if id > 0 {
                    c.reverse();
                    w.reverse();
                }
                let keep = simplify_with_widths(&c, &w, CENTERLINE_TOLERANCE_M);
                let lane = sec.lane(id).map_or(sec.at, |l| l.at);
                driving.push(Driving {
                    road: r,
                    section: k,
                    id,
                    center: keep.iter().map(|&i| c[i]).collect(),
                    widths: keep.iter().map(|&i| w[i]).collect(),
                    at: lane,
                });
            }
        }
        let simple = |p: &[Vec2]| -> Vec<Vec2> {
            simplify(p, CENTERLINE_TOLERANCE_M)
                .into_iter()
                .map(|i| p[i])
                .collect()
        };
        edges.push((simple(&right_edge), simple(&left_edge)));
    }
    if driving.is_empty() {
        return Err(ImportError::map(
            file,
            "the file has no driving lanes (<lane type=\"driving\">): nothing to drive on".into(),
        ));
    }
    report.lanes = driving.len();
    let index: BTreeMap<(usize, usize, i32), usize> = driving
        .iter()
        .enumerate()
        .map(|(i, d)| ((d.road, d.section, d.id), i))
        .collect();
    let road_index: BTreeMap<&str, usize> = x
        .roads
        .iter()
        .enumerate()
        .map(|(i, r)| (r.id.as_str(), i))
        .collect();
    // ids
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    for (i, d) in driving.iter().enumerate() {
        let name = lane_name(&x.roads[d.road], d.section, d.id);
        if let Some(&j) = seen.get(&name) {
            return Err(ImportError::map(
                file,
                format!(
                    "roads {} and {} give the same rulesim lane id {name}: rename one",
                    x.roads[driving[j].road].id, x.roads[d.road].id
                ),
            ));
        }
        seen.insert(name, i);
    }
    let what = |d: &Driving| format!("road {} lane {}", x.roads[d.road].id, d.id);
    // successors: the lane link in driving direction, into the next section or the linked road
    let mut successors: Vec<Vec<usize>> = vec![Vec::new(); driving.len()];
    for (i, d) in driving.iter().enumerate() {
        let road = &x.roads[d.road];
        let sec = &road.sections[d.section];
        let Some(lane) = sec.lane(d.id) else { continue };
        let forward = d.id < 0;
        let link = if forward {
            lane.successor
        } else {
            lane.predecessor
        };
        let Some((j, at)) = link else { continue };
        let last = road.sections.len() - 1;
        let (tr, tk, from_start) = if forward && d.section < last {
            (d.road, d.section + 1, true)
        } else if !forward && d.section > 0 {
            (d.road, d.section - 1, false)
        } else {
            let (rl, kind) = if forward {
                (&road.successor, "successor")
            } else {
                (&road.predecessor, "predecessor")
            };
            let Some(rl) = rl else {
                return Err(ImportError::element(
                    file,
                    at,
                    &what(d),
                    format!(
                        "links to lane {j} beyond the road's {}, but road {} has no {kind}",
                        if forward { "end" } else { "start" },
                        road.id
                    ),
                ));
            };
            if rl.element_type == "junction" {
                report.notes.push(format!(
                    "{} leads into junction {}: junctions are not imported, the lane has no successor",
                    what(d),
                    rl.element_id
                ));
                continue;
            }
            let Some(&tr) = road_index.get(rl.element_id.as_str()) else {
                return Err(ImportError::element(
                    file,
                    rl.at,
                    &format!("road {} {kind}", road.id),
                    format!("road {} is not in the file", rl.element_id),
                ));
            };
            let n = x.roads[tr].sections.len();
            (tr, if rl.at_start { 0 } else { n - 1 }, rl.at_start)
        };
        let target_road = &x.roads[tr];
        let target_sec = &target_road.sections[tk];
        let Some(target) = target_sec.lane(j) else {
            return Err(ImportError::element(
                file,
                at,
                &what(d),
                format!(
                    "links to lane {j}, which is not in road {}'s lane section at s = {}",
                    target_road.id, target_sec.s
                ),
            ));
        };
        if (j < 0) != from_start {
            return Err(ImportError::element(
                file,
                at,
                &what(d),
                format!(
                    "links to lane {j} of road {}, which runs the other way (traffic would meet head-on)",
                    target_road.id
                ),
            ));
        }
        if target.kind != "driving" {
            report.notes.push(format!(
                "{} continues into lane {j} of road {} of type {}: not a lane for rulesim, so it has no successor",
                what(d),
                target_road.id,
                target.kind
            ));
            continue;
        }
        successors[i].push(index[&(tr, tk, j)]);
    }
    // neighbours: adjacent driving lanes of one section and side; left is towards the centre
    let mut lanes: Vec<LaneIn> = Vec::with_capacity(driving.len());
    for (i, d) in driving.iter().enumerate() {
        let road = &x.roads[d.road];
        let sec = &road.sections[d.section];
        let sign = d.id.signum();
        let inner = d.id - sign;
        let outer = d.id + sign;
        let marks = |id: i32| sec.lane(id).map_or(&[][..], |l| &l.marks[..]);
        let beside = |other: i32, border_of: i32| -> (Option<usize>, Option<usize>) {
            match index.get(&(d.road, d.section, other)) {
                Some(&j) if other != 0 => {
                    if change_allowed(marks(border_of), d.id, other) {
                        (Some(j), None)
                    } else {
                        (None, Some(j))
                    }
                }
                _ => (None, None),
            }
        };
        let (left, adjacent_left) = beside(inner, inner);
        let (right, adjacent_right) = beside(outer, d.id);
        lanes.push(LaneIn {
            id: lane_name(road, d.section, d.id),
            center: driving[i].center.clone(),
            widths: driving[i].widths.clone(),
            successors: std::mem::take(&mut successors[i]),
            left,
            right,
            adjacent_left,
            adjacent_right,
            lanelet: None,
        });
    }
    let mut shared = rulesim_mapkit::Report::default();
    let succ = pick_successors(&lanes, &|a| what(&driving[a]), &mut shared);
    for (a, l) in lanes.iter().enumerate() {
        for (kind, nb) in [("left", l.adjacent_left), ("right", l.adjacent_right)] {
            if let Some(b) = nb {
                report.notes.push(format!(
                    "{} and its {kind} neighbour {} are separated by a road mark that forbids lane changes (laneChange): not neighbours for rulesim",
                    what(&driving[a]),
                    driving[b].id
                ));
            }
        }
    }
    let arranged = arrange(&lanes, &succ, &mut shared).map_err(|i| {
        ImportError::element(
            file,
            driving[i].at,
            &what(&driving[i]),
            "lies on a cycle of successors: rulesim roads need lanes that start somewhere".into(),
        )
    })?;
    report.notes.append(&mut shared.notes);
    // the drivable area: the roads' outlines, the corners of joining roads snapped together so
    // that the caps they share cancel
    let mut corners: Vec<(i64, Vec2)> = Vec::new();
    let mut next_id = 0i64;
    let mut node = |p: Vec2, corner: bool| -> (i64, Vec2) {
        if corner
            && let Some(&c) = corners
                .iter()
                .find(|(_, q)| (q - p).norm() <= CORNER_SNAP_M)
        {
            return c;
        }
        next_id += 1;
        if corner {
            corners.push((next_id, p));
        }
        (next_id, p)
    };
    let mut id_rings: Vec<Vec<(i64, Vec2)>> = Vec::with_capacity(edges.len());
    for (right, left) in &edges {
        let mut ring = Vec::with_capacity(right.len() + left.len());
        for (k, p) in right.iter().enumerate() {
            ring.push(node(*p, k == 0 || k + 1 == right.len()));
        }
        for (k, p) in left.iter().enumerate().rev() {
            ring.push(node(*p, k == 0 || k + 1 == left.len()));
        }
        id_rings.push(ring);
    }
    let drivable = union_outline(
        &id_rings,
        "roads",
        &|_, p| format!("({:.3}, {:.3})", p.x, p.y),
        &mut shared,
    )
    .map_err(|m| ImportError::map(file, m))?;
    report.notes.append(&mut shared.notes);
    report.corridors = shared.corridors;
    report.exits = shared.exits;
    report.lane_ends = shared.lane_ends;
    report.computed_merge_point = arranged.merge_point;
    report.merge_point = opts.merge_point.map(|m| pt(Vec2::new(m[0], m[1])));
    if report.merge_point.is_none() {
        report.merge_point = arranged.merge_point;
    }
    report.points = arranged
        .lanes
        .iter()
        .map(|l| (l.id.clone(), l.centerline.len()))
        .collect();
    report.area_points = drivable.len();
    let speed = opts
        .speed_limit_mps
        .or_else(|| x.roads.iter().find_map(|r| r.speed_mps))
        .unwrap_or(rulesim_mapkit::DEFAULT_SPEED_LIMIT_MPS);
    let base = std::path::Path::new(file)
        .file_name()
        .map_or_else(|| file.to_string(), |n| n.to_string_lossy().into_owned());
    let doc = MapDoc {
        format: MAP_FORMAT,
        version: MAP_VERSION,
        name: opts
            .name
            .clone()
            .unwrap_or_else(|| rulesim_mapkit::default_name(file)),
        speed_limit_mps: rulesim_mapkit::r4(speed),
        source: MapSource {
            file: base,
            format: "opendrive".into(),
            origin: None,
            zone: None,
        },
        drivable_area: drivable,
        merge_point: report.merge_point,
        lanes: arranged.lanes,
    };
    Ok((doc, report))
}

//! The road: lanes with centerlines and widths, neighbours and successors, lane corridors
//! (a lane and its chain of successors, one continuous reference line), Frenet projection,
//! lane ends, the drivable-area polygon and the merge point.
//!
//! A **corridor** starts at every lane without a predecessor and follows successors (a lane
//! has at most one). A lane reached by two corridors belongs primarily to the first (in map
//! order). A corridor either ends at an **exit** (vehicles leave the map there) or at a
//! **lane end** (vehicles must change lanes before it; behaviors brake for it).

use std::ops::Range;

use rulesim_schemas::map::MapFile;

use crate::geom::{Frenet, Polygon, Polyline, Vec2};

pub use crate::ids::{CorridorIdx, LaneIdx};

/// The typed index of lane `i` of a road (the road builder checked the lane count).
fn lane_idx(i: usize) -> LaneIdx {
    LaneIdx::from_index(i).unwrap_or_else(|| unreachable!("the lane count is checked first"))
}

/// The typed index of corridor `i` (there are at most as many corridors as lanes).
fn corridor_idx(i: usize) -> CorridorIdx {
    CorridorIdx::from_index(i)
        .unwrap_or_else(|| unreachable!("corridors are at most as many as lanes"))
}

/// One lane.
#[derive(Debug, Clone)]
pub struct Lane {
    /// The map's lane id.
    pub id: String,
    /// Centerline in driving direction.
    pub centerline: Polyline,
    /// Width at each centerline point.
    pub widths: Vec<f64>,
    /// Left neighbour.
    pub left: Option<LaneIdx>,
    /// Right neighbour.
    pub right: Option<LaneIdx>,
    /// Successor.
    pub successor: Option<LaneIdx>,
    /// Vehicles leave the map at this lane's end.
    pub exit: bool,
    /// The corridor this lane belongs to primarily.
    pub corridor: CorridorIdx,
    /// Half the largest of `widths` (the broad phase of [`Road::lane_at`]).
    max_half_width: f64,
    /// The corridor made of this lane alone, if any: its reference line is this centerline
    /// (same points, so the same projection to the bit) and its widths are this lane's.
    solo: Option<CorridorIdx>,
    /// Otherwise, a corridor whose reference line starts with this centerline, bit for bit
    /// (the first lane of a longer corridor): its projections give this lane's where
    /// [`Polyline::project_via_prefix`] says so.
    prefix: Option<CorridorIdx>,
}

impl Lane {
    /// Width at arc length `s` along the lane's centerline (clamped to the ends).
    pub fn width_at(&self, s: f64) -> f64 {
        interp_width(&self.centerline, &self.widths, s, 0)
    }
}

/// A chain of lanes with one reference line.
#[derive(Debug, Clone)]
pub struct Corridor {
    /// Lanes in driving order.
    pub lanes: Vec<LaneIdx>,
    /// Concatenated centerline.
    pub line: Polyline,
    /// Width at each point of `line`.
    pub widths: Vec<f64>,
    /// Arc length at which each lane of `lanes` starts.
    pub lane_starts: Vec<f64>,
    /// True if the corridor ends at an exit; false if it ends at a lane end.
    pub exit: bool,
    /// Arc length of the merge point's projection, if the map has one.
    pub merge_s: Option<f64>,
    /// For a corridor ending at a lane end: the arc length after which the lane stays
    /// narrower than [`MIN_USABLE_WIDTH`] (a vehicle cannot go on in it); `None` at an exit.
    pub usable_end: Option<f64>,
}

/// A lane narrower than this cannot hold a vehicle (m): every vehicle of the bundled data is at
/// most 1.8 m wide, plus 0.1 m each side.
pub const MIN_USABLE_WIDTH: f64 = 2.0;

/// The arc length after which a polyline's interpolated width stays below `min` (the end when
/// it never drops below).
fn usable_end(line: &Polyline, widths: &[f64], min: f64) -> f64 {
    let cum = line.cumulative();
    let last = widths.len() - 1;
    if widths[last] >= min {
        return line.length();
    }
    // walk back to the last point that is wide enough, then interpolate on the next segment
    let mut i = last;
    while i > 0 && widths[i] < min {
        i -= 1;
    }
    if widths[i] < min {
        return 0.0;
    }
    let (w0, w1) = (widths[i], widths[i + 1]);
    cum[i] + (cum[i + 1] - cum[i]) * (w0 - min) / (w0 - w1)
}

impl Corridor {
    /// Length of the reference line.
    pub fn length(&self) -> f64 {
        self.line.length()
    }

    /// Lane width at arc length `s` (clamped to the ends).
    pub fn width_at(&self, s: f64) -> f64 {
        interp_width(&self.line, &self.widths, s, 0)
    }

    /// [`Corridor::width_at`] of a projection onto this corridor (its segment as the guess):
    /// the same width.
    #[inline]
    pub fn width_at_frame(&self, f: Frenet) -> f64 {
        interp_width(&self.line, &self.widths, f.s, f.seg)
    }

    /// Projects a point onto the reference line.
    #[inline]
    pub fn project(&self, p: Vec2) -> Frenet {
        self.line.project(p)
    }

    /// Where the corridor's lane ends for driving, for behaviors to brake at: the point after
    /// which it is narrower than [`MIN_USABLE_WIDTH`]; `None` for an exit.
    pub fn lane_end(&self) -> Option<f64> {
        self.usable_end
    }

    /// The lane of this corridor at arc length `s` (clamped to its lanes).
    pub fn lane_at_s(&self, s: f64) -> LaneIdx {
        let i = self.lane_starts.partition_point(|&st| st <= s);
        self.lanes[i.saturating_sub(1)]
    }
}

/// The width at arc length `s`, interpolated between the points' widths; `hint` is a guess of
/// the segment (see [`Polyline::segment_at_hint`]), which does not change the result.
#[inline]
fn interp_width(line: &Polyline, widths: &[f64], s: f64, hint: usize) -> f64 {
    let cum = line.cumulative();
    if s <= 0.0 {
        return widths[0];
    }
    if s >= line.length() {
        return widths[widths.len() - 1];
    }
    let i = line.segment_at_hint(s, hint);
    if widths[i] == widths[i + 1] {
        // a segment of constant width: `w + 0 * t` with `t` in [0, 1] is `w + 0.0` (which
        // only turns a -0.0 into 0.0), without the division
        return widths[i] + 0.0;
    }
    let t = (s - cum[i]) / (cum[i + 1] - cum[i]);
    widths[i] + (widths[i + 1] - widths[i]) * t
}

/// The road network of one map.
#[derive(Debug, Clone)]
pub struct Road {
    /// Map name.
    pub name: String,
    /// Speed limit (m/s).
    pub speed_limit: f64,
    /// Lanes in map order.
    pub lanes: Vec<Lane>,
    /// Corridors in order of their first lane.
    pub corridors: Vec<Corridor>,
    /// The drivable area.
    pub drivable: Polygon,
    /// The merge point (end of the taper), if any.
    pub merge_point: Option<Vec2>,
}

/// A map that does not describe a usable road. `span` is the byte range in the map file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct MapError {
    /// What is wrong and what was expected.
    pub message: String,
    /// Where in the map file.
    pub span: Option<Range<usize>>,
}

fn map_err(span: Range<usize>, message: String) -> MapError {
    MapError {
        message,
        span: Some(span),
    }
}

/// The corridor of a lane before corridors are built.
/// (`u16::MAX`, beyond [`CorridorIdx::CAPACITY`]: never a valid index).
const UNSET_CORRIDOR: CorridorIdx = CorridorIdx::from_raw(u16::MAX);

/// How far outside the drivable area a centerline point may lie (its edge, rounded).
const EDGE_TOLERANCE_M: f64 = 1e-3;

/// The slack of [`Road::lane_at`]'s broad phase (m): far more than the rounding of a foot
/// point or an interpolated width, far less than anything a lane test could hinge on.
const LANE_AT_SLACK_M: f64 = 1e-6;

/// How far a successor's first point may be from its predecessor's last point.
const JOIN_TOLERANCE_M: f64 = 0.05;

impl Road {
    /// Builds and validates the road of a parsed map file.
    pub fn from_map(map: &MapFile) -> Result<Road, MapError> {
        let n = map.lanes.len();
        if n == 0 {
            return Err(MapError {
                message: "expected at least one [[lanes]] entry".into(),
                span: None,
            });
        }
        if n > LaneIdx::CAPACITY {
            return Err(map_err(
                map.lanes[0].span(),
                format!("too many lanes ({n})"),
            ));
        }
        let speed = *map.speed_limit_mps.get_ref();
        if !(speed.is_finite() && speed > 0.0) {
            return Err(map_err(
                map.speed_limit_mps.span(),
                format!("speed_limit_mps: expected a finite number > 0, found {speed}"),
            ));
        }
        let index_of = |id: &str| map.lanes.iter().position(|l| l.get_ref().id == id);
        let mut lanes = Vec::with_capacity(n);
        for (i, sp) in map.lanes.iter().enumerate() {
            let l = sp.get_ref();
            let span = sp.span();
            if l.id.is_empty()
                || !l
                    .id
                    .chars()
                    .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
            {
                return Err(map_err(
                    span,
                    format!("lane id '{}': expected [a-z0-9_]+", l.id),
                ));
            }
            if index_of(&l.id) != Some(i) {
                return Err(map_err(span, format!("lane id '{}' appears twice", l.id)));
            }
            let line = Polyline::new(l.centerline.iter().map(|p| Vec2::new(p[0], p[1])).collect())
                .map_err(|e| map_err(span.clone(), format!("lane '{}': centerline: {e}", l.id)))?;
            if l.widths.len() != l.centerline.len() {
                return Err(map_err(
                    span,
                    format!(
                        "lane '{}': expected one width per centerline point ({}), found {}",
                        l.id,
                        l.centerline.len(),
                        l.widths.len()
                    ),
                ));
            }
            if let Some(w) = l.widths.iter().find(|w| !(w.is_finite() && **w >= 0.0)) {
                return Err(map_err(
                    span,
                    format!(
                        "lane '{}': widths: expected finite numbers >= 0, found {w}",
                        l.id
                    ),
                ));
            }
            let resolve = |what: &str, id: &Option<String>| -> Result<Option<LaneIdx>, MapError> {
                match id {
                    None => Ok(None),
                    Some(id) => index_of(id).map(|j| Some(lane_idx(j))).ok_or_else(|| {
                        map_err(
                            span.clone(),
                            format!(
                                "lane '{}': {what} '{id}' is not a lane of this map (known: {})",
                                l.id,
                                known(map)
                            ),
                        )
                    }),
                }
            };
            let left = resolve("left neighbour", &l.left)?;
            let right = resolve("right neighbour", &l.right)?;
            if l.successors.len() > 1 {
                return Err(map_err(
                    span,
                    format!(
                        "lane '{}': at most one successor is supported, found {}",
                        l.id,
                        l.successors.len()
                    ),
                ));
            }
            let successor = resolve("successor", &l.successors.first().cloned())?;
            if successor.is_some() && l.exit {
                return Err(map_err(
                    span,
                    format!("lane '{}': an exit lane cannot have a successor", l.id),
                ));
            }
            lanes.push(Lane {
                id: l.id.clone(),
                centerline: line,
                max_half_width: l.widths.iter().fold(0.0f64, |m, &w| m.max(w)) / 2.0,
                solo: None,
                prefix: None,
                widths: l.widths.clone(),
                left,
                right,
                successor,
                exit: l.exit,
                corridor: UNSET_CORRIDOR,
            });
        }
        // successors must start where their predecessor ends
        for (i, l) in lanes.iter().enumerate() {
            if let Some(s) = l.successor {
                let end = l.centerline.points()[l.centerline.points().len() - 1];
                let start = lanes[usize::from(s)].centerline.points()[0];
                if (end - start).norm() > JOIN_TOLERANCE_M {
                    return Err(map_err(
                        map.lanes[i].span(),
                        format!(
                            "lane '{}': its successor '{}' starts {:.3} m away from its end (at most {JOIN_TOLERANCE_M} m)",
                            l.id,
                            lanes[usize::from(s)].id,
                            (end - start).norm()
                        ),
                    ));
                }
            }
        }
        let has_pred: Vec<bool> = (0..n)
            .map(|j| lanes.iter().any(|l| l.successor == Some(lane_idx(j))))
            .collect();
        let drivable = Polygon::new(
            map.drivable_area
                .get_ref()
                .iter()
                .map(|p| Vec2::new(p[0], p[1]))
                .collect(),
        )
        .map_err(|e| map_err(map.drivable_area.span(), format!("drivable_area: {e}")))?;
        let merge_point = map
            .merge_point
            .as_ref()
            .map(|m| Vec2::new(m.get_ref()[0], m.get_ref()[1]));
        if let (Some(m), Some(sp)) = (merge_point, &map.merge_point)
            && !(m.x.is_finite() && m.y.is_finite())
        {
            return Err(map_err(
                sp.span(),
                "merge_point: expected finite coordinates".into(),
            ));
        }
        let mut corridors = Vec::new();
        for root in 0..n {
            if has_pred[root] {
                continue;
            }
            let mut chain = vec![lane_idx(root)];
            let mut cur = root;
            while let Some(s) = lanes[cur].successor {
                if chain.contains(&s) {
                    return Err(map_err(
                        map.lanes[cur].span(),
                        format!("lane '{}': successors form a cycle", lanes[cur].id),
                    ));
                }
                chain.push(s);
                cur = usize::from(s);
            }
            let mut pts: Vec<Vec2> = Vec::new();
            let mut widths: Vec<f64> = Vec::new();
            let mut lane_starts = Vec::new();
            let mut offset = 0.0;
            for &li in &chain {
                let lane = &lanes[usize::from(li)];
                lane_starts.push(offset);
                let skip = usize::from(!pts.is_empty());
                pts.extend_from_slice(&lane.centerline.points()[skip..]);
                widths.extend_from_slice(&lane.widths[skip..]);
                offset += lane.centerline.length();
            }
            let line = Polyline::new(pts).map_err(|e| {
                map_err(
                    map.lanes[root].span(),
                    format!("corridor from lane '{}': {e}", lanes[root].id),
                )
            })?;
            let exit = chain.last().is_some_and(|&l| lanes[usize::from(l)].exit);
            let merge_s = merge_point.map(|m| line.project(m).s);
            let ci = corridor_idx(corridors.len());
            for &li in &chain {
                let lane = &mut lanes[usize::from(li)];
                if lane.corridor == UNSET_CORRIDOR {
                    lane.corridor = ci;
                }
            }
            if let [only] = chain[..] {
                lanes[usize::from(only)].solo = Some(ci);
            }
            let usable_end = (!exit).then(|| usable_end(&line, &widths, MIN_USABLE_WIDTH));
            corridors.push(Corridor {
                lanes: chain,
                line,
                widths,
                lane_starts,
                exit,
                merge_s,
                usable_end,
            });
        }
        if let Some(i) = lanes.iter().position(|l| l.corridor == UNSET_CORRIDOR) {
            return Err(map_err(
                map.lanes[i].span(),
                format!(
                    "lane '{}' lies on a successor cycle and starts no corridor",
                    lanes[i].id
                ),
            ));
        }
        for l in lanes.iter_mut().filter(|l| l.solo.is_none()) {
            l.prefix = corridors
                .iter()
                .position(|c| l.centerline.is_prefix_of(&c.line))
                .map(corridor_idx);
        }
        for (i, l) in lanes.iter().enumerate() {
            for p in l.centerline.points() {
                // a centerline may end on the area's edge (an exit's cap, written to 0.1 mm)
                if !drivable.contains_point(*p) && drivable.boundary_distance(*p) > EDGE_TOLERANCE_M
                {
                    return Err(map_err(
                        map.lanes[i].span(),
                        format!(
                            "lane '{}': centerline point ({}, {}) lies outside the drivable_area",
                            l.id, p.x, p.y
                        ),
                    ));
                }
            }
        }
        Ok(Road {
            name: map.name.clone(),
            speed_limit: speed,
            lanes,
            corridors,
            drivable,
            merge_point,
        })
    }

    /// The lane with a map id.
    pub fn lane_by_id(&self, id: &str) -> Option<LaneIdx> {
        self.lanes.iter().position(|l| l.id == id).map(lane_idx)
    }

    /// The comma-separated list of lane ids, for messages.
    pub fn lane_ids(&self) -> String {
        self.lanes
            .iter()
            .map(|l| l.id.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The lane a point lies in (inside its width, between its ends), preferring the lane
    /// whose centre is nearest relative to its half width; `None` when on no lane.
    pub fn lane_at(&self, p: Vec2) -> Option<(LaneIdx, Frenet)> {
        self.lane_at_framed(p, None)
    }

    /// The projection of `p` onto lane `l`: read from `frames` (the projections of `p` onto
    /// every corridor) when the lane is a corridor of its own, else computed; the same bits.
    fn lane_frame(&self, l: &Lane, p: Vec2, frames: Option<&[Frenet]>) -> Frenet {
        match (l.solo, l.prefix, frames) {
            (Some(c), _, Some(f)) => f[usize::from(c)],
            (None, Some(c), Some(f)) => l
                .centerline
                .project_via_prefix(p, f[usize::from(c)])
                .unwrap_or_else(|| l.centerline.project(p)),
            _ => l.centerline.project(p),
        }
    }

    fn lane_at_framed(&self, p: Vec2, frames: Option<&[Frenet]>) -> Option<(LaneIdx, Frenet)> {
        // the best so far as plain scalars (an `Option` of a tuple with a `u16` in it was
        // copied through misaligned stack slots: store-forwarding stalls)
        let mut found = false;
        let (mut best_i, mut best_f, mut best_margin) = (0usize, Frenet::default(), 0.0f64);
        for (i, l) in self.lanes.iter().enumerate() {
            // broad phase: a point that projects between the lane's ends has its foot on the
            // centerline, inside the points' bounding box (to rounding); farther from that box
            // than the lane's widest half width, it lies in no part of the lane
            let reach = l.max_half_width + LANE_AT_SLACK_M;
            if l.centerline.bbox_dist2(p) > reach * reach {
                continue;
            }
            let f = self.lane_frame(l, p, frames);
            if f.s < 0.0 || f.s > l.centerline.length() {
                continue;
            }
            let half = interp_width(&l.centerline, &l.widths, f.s, f.seg) / 2.0;
            let margin = f.d.abs() - half;
            if margin <= 0.0 && (!found || margin < best_margin) {
                found = true;
                (best_i, best_f, best_margin) = (i, f, margin);
            }
        }
        found.then(|| (lane_idx(best_i), best_f))
    }

    /// The lane nearest to a point (the one it lies in, else the one whose edge is nearest,
    /// with arc length clamped to the lane).
    pub fn nearest_lane(&self, p: Vec2) -> LaneIdx {
        self.nearest_lane_framed(p, None)
    }

    /// [`Road::nearest_lane`] given the projections of `p` onto every corridor (in corridor
    /// order), which it reuses for the lanes that are corridors of their own: the same lane.
    pub fn nearest_lane_with(&self, p: Vec2, corridor_frames: &[Frenet]) -> LaneIdx {
        debug_assert_eq!(corridor_frames.len(), self.corridors.len());
        self.nearest_lane_framed(p, Some(corridor_frames))
    }

    fn nearest_lane_framed(&self, p: Vec2, frames: Option<&[Frenet]>) -> LaneIdx {
        if let Some((i, _)) = self.lane_at_framed(p, frames) {
            return i;
        }
        let mut best = (LaneIdx::default(), f64::INFINITY);
        for (i, l) in self.lanes.iter().enumerate() {
            let f = self.lane_frame(l, p, frames);
            let s = f.s.clamp(0.0, l.centerline.length());
            let q = l.centerline.to_cartesian(s, 0.0);
            let dist = ((p - q).norm() - l.width_at(s) / 2.0).max(0.0);
            if dist < best.1 {
                best = (lane_idx(i), dist);
            }
        }
        best.0
    }

    /// The corridor that continues through the merge point, and the merge point's arc length
    /// on it: the first corridor (by index) whose reference line passes the merge point
    /// strictly inside (not at its end), i.e. the continuing lane. `None` without a merge
    /// point.
    pub fn merge_corridor(&self) -> Option<(CorridorIdx, f64)> {
        self.corridors.iter().enumerate().find_map(|(i, c)| {
            let s = c.merge_s?;
            (s > 0.0 && s < c.length() - 1e-6).then_some((corridor_idx(i), s))
        })
    }

    /// The corridor a lane belongs to primarily.
    pub fn corridor_of(&self, lane: LaneIdx) -> CorridorIdx {
        self.lanes[usize::from(lane)].corridor
    }
}

fn known(map: &MapFile) -> String {
    map.lanes
        .iter()
        .map(|l| l.get_ref().id.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rulesim_schemas::SourceText;

    /// The bundled map's text.
    pub(crate) const MERGE_MAP: &str = include_str!("../../../scenarios/maps/merging_mt.toml");

    pub(crate) fn merge_road() -> Road {
        let map = MapFile::parse(&SourceText::new("merging_mt.toml", MERGE_MAP)).unwrap();
        Road::from_map(&map).unwrap()
    }

    #[test]
    fn bundled_map_has_two_corridors() {
        let r = merge_road();
        assert_eq!(r.lanes.len(), 3);
        assert_eq!(r.corridors.len(), 2);
        let left = r.lane_by_id("left").unwrap();
        let right = r.lane_by_id("right").unwrap();
        let down = r.lane_by_id("down").unwrap();
        assert_eq!(r.corridor_of(left), r.corridor_of(down));
        assert_ne!(r.corridor_of(left), r.corridor_of(right));
        let main = &r.corridors[usize::from(r.corridor_of(left))];
        assert!(main.exit && (main.length() - 125.0).abs() < 1e-9);
        let ramp = &r.corridors[usize::from(r.corridor_of(right))];
        assert!(!ramp.exit);
        // 3.15 m tapering to 0 between 35 m and 70 m: 2.0 m wide at 35 + 35 * (1.15 / 3.15)
        let end = ramp.lane_end().unwrap();
        let expect_x = 35.0 + 35.0 * (1.15 / 3.15);
        let p = ramp.line.to_cartesian(end, 0.0);
        assert!((p.x - expect_x).abs() < 1e-9, "usable end at x = {}", p.x);
        assert!((ramp.width_at(end) - MIN_USABLE_WIDTH).abs() < 1e-9);
        assert_eq!(main.lane_end(), None);
        assert!((main.merge_s.unwrap() - 70.0).abs() < 1e-9);
        assert_eq!(main.lane_at_s(80.0), down);
        // the first lane of the main corridor reuses its projections, the second cannot
        let lane = |l: LaneIdx| &r.lanes[usize::from(l)];
        assert_eq!(
            (lane(left).prefix, lane(down).prefix, lane(right).prefix),
            (Some(r.corridor_of(left)), None, None)
        );
        assert_eq!(lane(right).solo, Some(r.corridor_of(right)));
        let p = Vec2::new(30.0, 0.4);
        assert!(
            lane(left)
                .centerline
                .project_via_prefix(p, main.project(p))
                .is_some()
        );
        assert_eq!(main.lane_at_s(10.0), left);
        // taper: full width, then zero at the end
        assert!((ramp.width_at(10.0) - 3.15).abs() < 1e-9);
        assert!(ramp.width_at(ramp.length()) < 1e-9);
    }

    #[test]
    fn lane_membership() {
        let r = merge_road();
        let left = r.lane_by_id("left").unwrap();
        let right = r.lane_by_id("right").unwrap();
        let down = r.lane_by_id("down").unwrap();
        assert_eq!(r.lane_at(Vec2::new(10.0, 0.3)).map(|x| x.0), Some(left));
        assert_eq!(r.lane_at(Vec2::new(10.0, -3.0)).map(|x| x.0), Some(right));
        assert_eq!(r.lane_at(Vec2::new(100.0, 0.0)).map(|x| x.0), Some(down));
        assert_eq!(r.lane_at(Vec2::new(100.0, -3.0)), None);
        assert_eq!(r.nearest_lane(Vec2::new(100.0, -3.0)), down);
        assert!(r.drivable.contains_point(Vec2::new(20.0, -4.0)));
        assert!(!r.drivable.contains_point(Vec2::new(90.0, -2.0)));
    }

    /// [`Road::lane_at`] and [`Road::nearest_lane`] as plain scans of every lane, without the
    /// broad phase or reused corridor projections (the definition the fast paths keep).
    fn lane_at_by_scan(r: &Road, p: Vec2) -> Option<(LaneIdx, Frenet)> {
        let mut best: Option<(LaneIdx, Frenet, f64)> = None;
        for (i, l) in r.lanes.iter().enumerate() {
            let f = l.centerline.project(p);
            if f.s < 0.0 || f.s > l.centerline.length() {
                continue;
            }
            let margin = f.d.abs() - l.width_at(f.s) / 2.0;
            if margin <= 0.0 && best.is_none_or(|b| margin < b.2) {
                best = Some((lane_idx(i), f, margin));
            }
        }
        best.map(|(i, f, _)| (i, f))
    }

    proptest::proptest! {
        /// The width lookup equals the plain interpolation bit for bit, segments of constant
        /// width (zero and `-0.0` among them) included.
        #[test]
        fn widths_equal_the_plain_interpolation(
            ws in proptest::collection::vec(proptest::prop_oneof![
                proptest::strategy::Just(0.0f64), proptest::strategy::Just(-0.0f64),
                proptest::strategy::Just(2.8f64), 0.0f64..5.0
            ], 4),
            s in -5.0f64..40.0, hint in 0usize..4,
        ) {
            let line = Polyline::new(vec![
                Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0), Vec2::new(20.0, 1.0), Vec2::new(35.0, 1.0),
            ]).unwrap();
            let plain = |s: f64| {
                let cum = line.cumulative();
                if s <= 0.0 {
                    return ws[0];
                }
                if s >= line.length() {
                    return ws[3];
                }
                let i = line.segment_at(s);
                let t = (s - cum[i]) / (cum[i + 1] - cum[i]);
                ws[i] + (ws[i + 1] - ws[i]) * t
            };
            proptest::prop_assert_eq!(interp_width(&line, &ws, s, hint).to_bits(), plain(s).to_bits());
        }

        /// The lane of a point is the plain scan's, with and without the corridor projections,
        /// on the bundled map and on a bent many-point one, near and far from the lanes.
        #[test]
        fn lane_lookups_equal_the_plain_scan(
            x in -10.0f64..140.0, y in -8.0f64..6.0, bent in proptest::bool::ANY,
        ) {
            let r = if bent { bent_road() } else { merge_road() };
            let p = if bent {
                // the bent map lies along an arc: sample around its lanes
                let c = &r.corridors[0];
                c.line.to_cartesian(x, y)
            } else {
                Vec2::new(x, y)
            };
            let frames: Vec<Frenet> = r.corridors.iter().map(|c| c.project(p)).collect();
            let want = lane_at_by_scan(&r, p);
            let got = r.lane_at(p);
            proptest::prop_assert_eq!(got.map(|g| (g.0, g.1.s.to_bits(), g.1.d.to_bits(), g.1.seg)),
                want.map(|g| (g.0, g.1.s.to_bits(), g.1.d.to_bits(), g.1.seg)));
            let framed = r.lane_at_framed(p, Some(&frames));
            proptest::prop_assert_eq!(framed.map(|g| (g.0, g.1.s.to_bits(), g.1.d.to_bits())),
                want.map(|g| (g.0, g.1.s.to_bits(), g.1.d.to_bits())));
            proptest::prop_assert_eq!(r.nearest_lane_with(p, &frames), r.nearest_lane(p));
        }
    }

    /// The bundled map's shape with many-point curved lanes (a lane that is its own corridor
    /// among them).
    fn bent_road() -> Road {
        let n = 40;
        let arc = |y0: f64, x0: f64, x1: f64| -> Vec<[f64; 2]> {
            (0..=n)
                .map(|k| {
                    let x = x0 + (x1 - x0) * k as f64 / n as f64;
                    [x, y0 + 0.002 * x * x]
                })
                .collect()
        };
        let fmt = |pts: &[[f64; 2]]| {
            pts.iter()
                .map(|p| format!("[{}, {}]", p[0], p[1]))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let left = arc(0.0, 0.0, 70.0);
        let right = arc(-2.975, 0.0, 70.0);
        let down = arc(0.0, 70.0, 125.0);
        let widths = |w: f64| vec![format!("{w}"); n + 1].join(", ");
        let text = format!(
            r#"format = "rulesim-map"
version = 1
name = "bent"
speed_limit_mps = 13.89
drivable_area = [[-1.0, 60.0], [-1.0, -8.0], [130.0, -8.0], [130.0, 60.0]]
[[lanes]]
id = "left"
centerline = [{}]
widths = [{}]
right = "right"
successors = ["down"]
[[lanes]]
id = "right"
centerline = [{}]
widths = [{}]
left = "left"
[[lanes]]
id = "down"
centerline = [{}]
widths = [{}]
exit = true
"#,
            fmt(&left),
            widths(2.8),
            fmt(&right),
            widths(3.15),
            fmt(&down),
            widths(2.8)
        );
        with(&text).unwrap()
    }

    fn with(text: &str) -> Result<Road, MapError> {
        let map = MapFile::parse(&SourceText::new("m.toml", text)).unwrap();
        Road::from_map(&map)
    }

    #[test]
    fn map_errors_are_precise() {
        let e = with(&MERGE_MAP.replace("successors = [\"down\"]", "successors = [\"dwn\"]"))
            .unwrap_err();
        assert!(
            e.message
                .contains("successor 'dwn' is not a lane of this map (known: left, right, down)"),
            "{}",
            e.message
        );
        let e = with(&MERGE_MAP.replacen("widths = [2.8, 2.8]", "widths = [2.8]", 1)).unwrap_err();
        assert!(
            e.message.contains("one width per centerline point"),
            "{}",
            e.message
        );
        let e =
            with(&MERGE_MAP.replacen("widths = [2.8, 2.8]", "widths = [2.8, nan]", 1)).unwrap_err();
        assert!(e.message.contains("finite numbers >= 0"), "{}", e.message);
        let e = with(&MERGE_MAP.replace("[125.0, 1.4]", "[125.0, -9.4]")).unwrap_err();
        assert!(e.message.contains("drivable_area"), "{}", e.message);
    }
}

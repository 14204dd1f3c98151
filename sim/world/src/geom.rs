//! Plane geometry on `nalgebra` vectors: polylines with arc length, Frenet projection, simple
//! polygons (point and polygon containment), oriented boxes.

use nalgebra::Vector2;

/// A point or vector in the plane (metres).
pub type Vec2 = Vector2<f64>;

/// Frenet coordinates relative to a polyline: arc length `s` and signed lateral offset `d`
/// (left of the driving direction positive).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Frenet {
    /// Arc length along the polyline (m); below 0 or above the length when the point lies
    /// before the first or after the last point (the end segments are extended).
    pub s: f64,
    /// Signed lateral offset (m), left positive.
    pub d: f64,
    /// Index of the segment the point projects onto.
    pub seg: usize,
}

/// The best foot point so far of [`Polyline::project`]'s search.
#[derive(Debug, Clone, Copy, Default)]
struct Best {
    s: f64,
    seg: usize,
}

/// A polyline with precomputed cumulative arc length and unit segment directions.
#[derive(Debug, Clone, PartialEq)]
pub struct Polyline {
    pts: Vec<Vec2>,
    cum: Vec<f64>,
    dirs: Vec<Vec2>,
    /// The heading of each segment (rad, `atan2` of its direction), then of each inner vertex
    /// (the mean direction of its two segments).
    heads: Vec<f64>,
    /// Bounding boxes of the inner segments `1..n-1` in groups of [`CHUNK`], for the
    /// projection's broad phase (empty for short polylines).
    boxes: Vec<(Vec2, Vec2)>,
    /// Bounding box (min, max) of all points.
    bbox: (Vec2, Vec2),
    /// For [`Polyline::project_hint`]: row `h` (entries `h * n .. (h + 1) * n`, `n` segments)
    /// holds every segment `j` with `(max(g - HINT_MARGIN, 0) / 2)²`, `g` a lower bound of the
    /// distance between the closed segment `h` and segment `j` as the projection sees it (the
    /// end segments extended beyond the ends), in ascending order of that bound (ties by
    /// index): compared with a squared distance, no square root needed, and the scan stops at
    /// the first that is too far. Empty for polylines of fewer than [`HINT_MIN_SEGMENTS`]
    /// segments or with the long lines' broad phase.
    gaps: Vec<(f64, u32)>,
}

/// A foot this close to an inner vertex along the line (m) is at the vertex for
/// [`Polyline::tangent_heading`]: a foot clamped to a segment's end lands there up to the
/// rounding of the arc length.
pub const VERTEX_TOLERANCE: f64 = 1e-9;

/// Polylines of fewer segments are projected by the full scan even with a hint.
const HINT_MIN_SEGMENTS: usize = 5;
/// Safety margin of [`Polyline::project_hint`]'s pruning (m): far above the rounding error of
/// a distance on a map of kilometres (about 1e-12 m), far below any segment gap that matters.
const HINT_MARGIN: f64 = 1e-6;

/// Inner segments per bounding box of [`Polyline::project`]'s broad phase; polylines with at
/// most `2 * CHUNK` segments are scanned whole.
const CHUNK: usize = 8;

/// A lower bound of the distance between the closed segments `a0 a1` and `b0 b1`: 0 when they
/// cross or touch, else the least of the four end-point-to-segment distances, less a relative
/// rounding allowance.
fn segment_gap(a0: Vec2, a1: Vec2, b0: Vec2, b1: Vec2) -> f64 {
    let orient = |p: Vec2, q: Vec2, r: Vec2| (q - p).perp(&(r - p));
    let (o1, o2) = (orient(a0, a1, b0), orient(a0, a1, b1));
    let (o3, o4) = (orient(b0, b1, a0), orient(b0, b1, a1));
    if o1 * o2 <= 0.0 && o3 * o4 <= 0.0 {
        return 0.0;
    }
    let point_seg = |p: Vec2, a: Vec2, b: Vec2| {
        let ab = b - a;
        let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
        (p - (a + ab * t)).norm()
    };
    let d = point_seg(a0, b0, b1)
        .min(point_seg(a1, b0, b1))
        .min(point_seg(b0, a0, a1))
        .min(point_seg(b1, a0, a1));
    (d - 1e-9 * (1.0 + d)).max(0.0)
}

/// Why a polyline could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolylineError {
    /// Fewer than two points.
    #[error("expected at least 2 points, found {0}")]
    TooFewPoints(usize),
    /// A coordinate is NaN or infinite.
    #[error("point {0} is not finite")]
    NotFinite(usize),
    /// Two consecutive points coincide.
    #[error("points {0} and {next} coincide (zero-length segment)", next = .0 + 1)]
    ZeroLength(usize),
}

impl Polyline {
    /// Builds a polyline from at least two distinct consecutive points.
    pub fn new(pts: Vec<Vec2>) -> Result<Self, PolylineError> {
        if pts.len() < 2 {
            return Err(PolylineError::TooFewPoints(pts.len()));
        }
        if let Some(i) = pts
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(PolylineError::NotFinite(i));
        }
        let mut cum = Vec::with_capacity(pts.len());
        let mut dirs = Vec::with_capacity(pts.len() - 1);
        cum.push(0.0);
        for (i, w) in pts.windows(2).enumerate() {
            let v = w[1] - w[0];
            let len = v.norm();
            if len < 1e-9 {
                return Err(PolylineError::ZeroLength(i));
            }
            dirs.push(v / len);
            cum.push(cum[i] + len);
        }
        let nseg = dirs.len();
        let boxes = if nseg > 2 * CHUNK {
            (1..nseg - 1)
                .step_by(CHUNK)
                .map(|a| {
                    let b = (a + CHUNK).min(nseg - 1);
                    let mut lo = pts[a];
                    let mut hi = pts[a];
                    for q in &pts[a..=b] {
                        lo = lo.inf(q);
                        hi = hi.sup(q);
                    }
                    (lo, hi)
                })
                .collect()
        } else {
            Vec::new()
        };
        let mut lo = pts[0];
        let mut hi = pts[0];
        for q in &pts {
            lo = lo.inf(q);
            hi = hi.sup(q);
        }
        let gaps = if boxes.is_empty() && nseg >= HINT_MIN_SEGMENTS {
            // the end segments as the projection sees them: extended beyond the ends, far
            // enough that the nearest point to any segment of the polyline is on the part kept
            // (a point of the extension at distance t from the polyline's bounding box's point
            // is at least t - diag from every segment, and the end point is at most diag away)
            let diag = (hi - lo).norm();
            let reach = 2.0 * diag + 1.0;
            let seen = |j: usize| {
                let (mut a, mut b) = (pts[j], pts[j + 1]);
                if j == 0 {
                    a -= dirs[0] * reach;
                }
                if j == nseg - 1 {
                    b += dirs[nseg - 1] * reach;
                }
                (a, b)
            };
            let mut g = Vec::with_capacity(nseg * nseg);
            for h in 0..nseg {
                let row = g.len();
                for j in 0..nseg {
                    let (b0, b1) = seen(j);
                    let d = segment_gap(pts[h], pts[h + 1], b0, b1);
                    let half = (d - HINT_MARGIN).max(0.0) / 2.0;
                    g.push((half * half, j as u32));
                }
                g[row..].sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
            }
            g
        } else {
            Vec::new()
        };
        let heads = dirs
            .iter()
            .map(|d| d.y.atan2(d.x))
            .chain(dirs.windows(2).map(|w| {
                let m = w[0] + w[1];
                m.y.atan2(m.x)
            }))
            .collect();
        Ok(Self {
            pts,
            cum,
            dirs,
            heads,
            boxes,
            bbox: (lo, hi),
            gaps,
        })
    }

    /// [`Polyline::project`], bit for bit, searched from a guess of the nearest segment (e.g.
    /// the one of the point's projection a step ago): with the foot on segment `hint` at distance
    /// `r`, a closed inner segment whose gap to `hint`'s is above `2 r` cannot be nearer (the
    /// triangle inequality), so only the others and the two extended end segments are measured.
    /// Any hint gives the same answer; a good one is cheaper.
    #[inline]
    pub fn project_hint(&self, p: Vec2, hint: usize) -> Frenet {
        let n = self.dirs.len();
        if self.gaps.is_empty() || hint >= n {
            return self.project(p);
        }
        let (d2, t) = self.segment_dist2(hint, p);
        let seg_len = self.cum[hint + 1] - self.cum[hint];
        // the bound holds for a foot on the closed segment (the end segments are extended)
        if !(0.0..=seg_len).contains(&t) {
            return self.project(p);
        }
        // segment i can be nearer only if its gap g to the hint's is at most 2 r + margin,
        // r² = d2: ((g - margin) / 2)² <= d2; the row is in ascending order of that bound
        let mut best = Best::default();
        let mut best_dist = f64::INFINITY;
        for &(half_sq, i) in &self.gaps[hint * n..(hint + 1) * n] {
            if half_sq > d2 {
                break;
            }
            self.consider(i as usize, p, &mut best, &mut best_dist);
        }
        self.finish(p, best)
    }

    /// Squared distance from `p` to segment `i` (the end segments extended beyond the ends),
    /// and the foot's parameter along it.
    #[inline]
    fn segment_dist2(&self, i: usize, p: Vec2) -> (f64, f64) {
        let last = self.dirs.len() - 1;
        let a = self.pts[i];
        let dir = self.dirs[i];
        let rel = p - a;
        let seg_len = self.cum[i + 1] - self.cum[i];
        let mut t = rel.dot(&dir);
        if i > 0 {
            t = t.max(0.0);
        }
        if i < last {
            t = t.min(seg_len);
        }
        let foot = a + dir * t;
        ((p - foot).norm_squared(), t)
    }

    /// The points.
    pub fn points(&self) -> &[Vec2] {
        &self.pts
    }

    /// Arc length at each point.
    pub fn cumulative(&self) -> &[f64] {
        &self.cum
    }

    /// Total length.
    pub fn length(&self) -> f64 {
        self.cum[self.cum.len() - 1]
    }

    /// Projects a point: the nearest point of the polyline (end segments extended beyond the
    /// ends), ties broken towards the lower segment index.
    #[inline]
    pub fn project(&self, p: Vec2) -> Frenet {
        // the search keeps (s, segment) in a small struct of its own and the result is built
        // once at the end; the short polylines' scan is inlined into the callers, so the
        // result stays in registers (writing `d` into a half-built `Frenet`, then copying it
        // out through memory, stalled on store forwarding: a third of the projection's time)
        let best = if self.boxes.is_empty() {
            let mut best = Best::default();
            let mut best_dist = f64::INFINITY;
            for i in 0..self.dirs.len() {
                self.consider(i, p, &mut best, &mut best_dist);
            }
            best
        } else {
            self.search_boxes(p)
        };
        self.finish(p, best)
    }

    /// The Frenet frame of `p` from its nearest segment and arc length.
    #[inline(always)]
    fn finish(&self, p: Vec2, best: Best) -> Frenet {
        // `d` is the signed distance to the foot point (left of the tangent positive).
        let i = best.seg;
        let (pt, dir) = self.point_dir_on_segment(i, best.s);
        let off = p - pt;
        let sign = if dir.x * off.y - dir.y * off.x >= 0.0 {
            1.0
        } else {
            -1.0
        };
        Frenet {
            s: best.s,
            d: sign * off.norm(),
            seg: i,
        }
    }

    /// True if `self` is `longer` cut after its first `n` points (`n` < its count), bit for
    /// bit: the same points, directions and arc lengths. Then [`Polyline::project_via_prefix`]
    /// may reuse `longer`'s projections.
    pub fn is_prefix_of(&self, longer: &Polyline) -> bool {
        let n = self.pts.len();
        let bits = |v: &Vec2| (v.x.to_bits(), v.y.to_bits());
        longer.pts.len() > n
            && self
                .pts
                .iter()
                .map(bits)
                .eq(longer.pts[..n].iter().map(bits))
            && self
                .dirs
                .iter()
                .map(bits)
                .eq(longer.dirs[..n - 1].iter().map(bits))
            && self
                .cum
                .iter()
                .map(|c| c.to_bits())
                .eq(longer.cum[..n].iter().map(|c| c.to_bits()))
    }

    /// [`Polyline::project`] of `p` from `f`, its projection onto a polyline of which `self` is
    /// a prefix ([`Polyline::is_prefix_of`]), bit for bit, when that follows from `f`: `f` lies
    /// on one of `self`'s segments and `p` does not project beyond the end of `self`'s last
    /// one. Then every segment of `self` gives the same distance as the same segment of the
    /// longer line (only the last one differs, extended here and clamped there, and it does not
    /// reach beyond its end), so the nearest, ties to the lowest index, is the same. `None`
    /// otherwise: project then.
    #[inline]
    pub fn project_via_prefix(&self, p: Vec2, f: Frenet) -> Option<Frenet> {
        let last = self.dirs.len() - 1;
        if f.seg > last {
            return None;
        }
        let t = (p - self.pts[last]).dot(&self.dirs[last]);
        (t <= self.cum[last + 1] - self.cum[last]).then_some(f)
    }

    /// [`Polyline::project`]'s search on a long polyline: the two extended end segments, then
    /// the box nearest to the point, then every box that could hold a nearer segment: the same
    /// answer as the full scan.
    #[inline(never)]
    fn search_boxes(&self, p: Vec2) -> Best {
        let nseg = self.dirs.len();
        let mut best = Best::default();
        let mut best_dist = f64::INFINITY;
        self.consider(0, p, &mut best, &mut best_dist);
        self.consider(nseg - 1, p, &mut best, &mut best_dist);
        let lower = |&(lo, hi): &(Vec2, Vec2)| {
            let dx = (lo.x - p.x).max(0.0).max(p.x - hi.x);
            let dy = (lo.y - p.y).max(0.0).max(p.y - hi.y);
            dx * dx + dy * dy
        };
        let scan = |k: usize, best: &mut Best, best_dist: &mut f64| {
            let a = 1 + k * CHUNK;
            let b = (a + CHUNK).min(nseg - 1);
            for i in a..b {
                self.consider(i, p, best, best_dist);
            }
        };
        let mut first = 0;
        let mut first_lb = f64::INFINITY;
        for (k, bx) in self.boxes.iter().enumerate() {
            let lb = lower(bx);
            if lb < first_lb {
                first_lb = lb;
                first = k;
            }
        }
        scan(first, &mut best, &mut best_dist);
        for (k, bx) in self.boxes.iter().enumerate() {
            if k != first && lower(bx) <= best_dist {
                scan(k, &mut best, &mut best_dist);
            }
        }
        best
    }

    /// One segment of [`Polyline::project`]'s search: the nearest segment, ties to the lowest
    /// index, whatever order segments are tried in.
    #[inline(always)]
    fn consider(&self, i: usize, p: Vec2, best: &mut Best, best_dist: &mut f64) {
        let (dist, t) = self.segment_dist2(i, p);
        if dist < *best_dist || (dist == *best_dist && i < best.seg) {
            *best_dist = dist;
            *best = Best {
                s: self.cum[i] + t,
                seg: i,
            };
        }
    }

    fn point_dir_on_segment(&self, i: usize, s: f64) -> (Vec2, Vec2) {
        let dir = self.dirs[i];
        (self.pts[i] + dir * (s - self.cum[i]), dir)
    }

    /// Index of the segment holding arc length `s` (clamped to the ends).
    pub fn segment_at(&self, s: f64) -> usize {
        let n = self.dirs.len();
        // cum is sorted; first index with cum > s, minus one
        let idx = self.cum.partition_point(|&c| c <= s);
        idx.saturating_sub(1).min(n - 1)
    }

    /// [`Polyline::segment_at`] with a guess (e.g. the segment of a projection nearby): the
    /// same index, found without the binary search when `s` lies on segment `hint`.
    #[inline]
    pub fn segment_at_hint(&self, s: f64, hint: usize) -> usize {
        let n = self.dirs.len();
        // cum is strictly increasing: cum[h] <= s < cum[h + 1] is exactly the binary search's
        // answer h (the last segment also takes every s beyond the end)
        if hint < n && self.cum[hint] <= s && (hint + 1 == n || s < self.cum[hint + 1]) {
            return hint;
        }
        self.segment_at(s)
    }

    /// The point at arc length `s` (extended beyond the ends) and the unit tangent there.
    pub fn point_at(&self, s: f64) -> (Vec2, Vec2) {
        self.point_dir_on_segment(self.segment_at(s), s)
    }

    /// [`Polyline::to_cartesian`] with a segment guess ([`Polyline::segment_at_hint`]): the
    /// same point.
    #[inline]
    pub fn to_cartesian_hint(&self, s: f64, d: f64, hint: usize) -> Vec2 {
        let (p, dir) = self.point_dir_on_segment(self.segment_at_hint(s, hint), s);
        p + Vec2::new(-dir.y, dir.x) * d
    }

    /// The squared distance from `p` to the bounding box of the points (0 inside).
    #[inline]
    pub fn bbox_dist2(&self, p: Vec2) -> f64 {
        let (lo, hi) = self.bbox;
        let dx = (lo.x - p.x).max(0.0).max(p.x - hi.x);
        let dy = (lo.y - p.y).max(0.0).max(p.y - hi.y);
        dx * dx + dy * dy
    }

    /// Converts Frenet coordinates back to a point.
    pub fn to_cartesian(&self, s: f64, d: f64) -> Vec2 {
        let (p, dir) = self.point_at(s);
        p + Vec2::new(-dir.y, dir.x) * d
    }

    /// The tangent's heading (rad, in (-π, π]) at a projection's foot, as BARK's
    /// `GetTangentAngleAtS`: the heading of the foot's segment, or at an inner vertex (the foot
    /// within [`VERTEX_TOLERANCE`] of it, as every point in a bend's outer wedge projects) the
    /// mean direction of the vertex's two segments.
    #[inline]
    pub fn tangent_heading(&self, f: &Frenet) -> f64 {
        let n = self.dirs.len();
        let i = f.seg;
        if i > 0 && f.s - self.cum[i] <= VERTEX_TOLERANCE {
            self.heads[n + i - 1]
        } else if i + 1 < n && self.cum[i + 1] - f.s <= VERTEX_TOLERANCE {
            self.heads[n + i]
        } else {
            self.heads[i]
        }
    }

    /// Heading (rad) of the tangent at `s`.
    pub fn heading_at(&self, s: f64) -> f64 {
        let (_, dir) = self.point_at(s);
        dir.y.atan2(dir.x)
    }
}

/// A simple polygon (no self-intersections), either orientation.
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    pts: Vec<Vec2>,
    min: Vec2,
    max: Vec2,
    /// Per edge `i` (from point `i` to the next), the tolerance of [`point_on_segment`] for it,
    /// computed once (the same value the test computes: no square root per point test).
    tol: Vec<f64>,
    /// For polygons of [`SLAB_MIN_EDGES`] edges or more (a map's drivable area, not a box):
    /// horizontal slabs between the sorted ends of the edges' y ranges (each widened by the
    /// bounds tolerance of [`point_on_segment_tol`]), slab `k` spanning `slab_y[k]..=slab_y[k + 1]`
    /// and listing, in ascending order, the edges whose range meets it in
    /// `slab_edges[slab_start[k]..slab_start[k + 1]]`. Only those edges can hold a point of that
    /// height or be crossed by the horizontal ray from it, so [`Polygon::contains_point`]
    /// tests them alone: the same answer as the scan of every edge.
    slab_y: Vec<f64>,
    slab_start: Vec<u32>,
    slab_edges: Vec<u32>,
}

/// Polygons with this many edges or more get the slab index of [`Polygon::contains_point`].
pub const SLAB_MIN_EDGES: usize = 12;

/// The bounds tolerance of [`point_on_segment_tol`] (m).
const BOUNDS_TOL: f64 = 1e-12;

/// Why a polygon could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolygonError {
    /// Fewer than three points.
    #[error("expected at least 3 points, found {0}")]
    TooFewPoints(usize),
    /// A coordinate is NaN or infinite.
    #[error("point {0} is not finite")]
    NotFinite(usize),
    /// Zero area.
    #[error("the polygon has zero area")]
    Degenerate,
    /// Two edges cross.
    #[error("edges {0} and {1} cross: the polygon must be simple")]
    SelfIntersecting(usize, usize),
}

impl Polygon {
    /// Builds a simple polygon; rejects degenerate and self-intersecting ones.
    pub fn new(pts: Vec<Vec2>) -> Result<Self, PolygonError> {
        let n = pts.len();
        if n < 3 {
            return Err(PolygonError::TooFewPoints(n));
        }
        if let Some(i) = pts
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(PolygonError::NotFinite(i));
        }
        let poly = Self::new_unchecked(pts);
        if poly.signed_area().abs() < 1e-12 {
            return Err(PolygonError::Degenerate);
        }
        for i in 0..n {
            for j in i + 2..n {
                if i == 0 && j == n - 1 {
                    continue; // adjacent through the closing edge
                }
                let (a, b) = poly.edge(i);
                let (c, d) = poly.edge(j);
                if segments_intersect(a, b, c, d) {
                    return Err(PolygonError::SelfIntersecting(i, j));
                }
            }
        }
        Ok(poly)
    }

    /// Builds a polygon without the simplicity checks (for boxes built by the world itself).
    pub fn new_unchecked(pts: Vec<Vec2>) -> Self {
        let mut min = Vec2::new(f64::INFINITY, f64::INFINITY);
        let mut max = Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
        for p in &pts {
            min = min.inf(p);
            max = max.sup(p);
        }
        let n = pts.len();
        let tol = (0..n)
            .map(|i| segment_tolerance(pts[i], pts[(i + 1) % n]))
            .collect();
        let mut poly = Self {
            pts,
            min,
            max,
            tol,
            slab_y: Vec::new(),
            slab_start: Vec::new(),
            slab_edges: Vec::new(),
        };
        if n >= SLAB_MIN_EDGES {
            poly.build_slabs();
        }
        poly
    }

    /// The y range of edge `i` as [`point_on_segment_tol`] bounds it.
    fn edge_y_range(&self, i: usize) -> (f64, f64) {
        let (a, b) = self.edge(i);
        (a.y.min(b.y) - BOUNDS_TOL, a.y.max(b.y) + BOUNDS_TOL)
    }

    fn build_slabs(&mut self) {
        let n = self.pts.len();
        let mut ys: Vec<f64> = (0..n)
            .flat_map(|i| {
                let (lo, hi) = self.edge_y_range(i);
                [lo, hi]
            })
            .collect();
        ys.sort_by(f64::total_cmp);
        ys.dedup();
        let mut start = vec![0u32];
        let mut edges = Vec::new();
        for k in 0..ys.len() - 1 {
            for i in 0..n {
                let (lo, hi) = self.edge_y_range(i);
                if lo <= ys[k + 1] && hi >= ys[k] {
                    edges.push(i as u32);
                }
            }
            start.push(edges.len() as u32);
        }
        self.slab_y = ys;
        self.slab_start = start;
        self.slab_edges = edges;
    }

    /// The vertices.
    pub fn points(&self) -> &[Vec2] {
        &self.pts
    }

    /// Axis-aligned bounds (min, max).
    pub fn bounds(&self) -> (Vec2, Vec2) {
        (self.min, self.max)
    }

    fn edge(&self, i: usize) -> (Vec2, Vec2) {
        (self.pts[i], self.pts[(i + 1) % self.pts.len()])
    }

    /// Signed area (positive when counter-clockwise).
    pub fn signed_area(&self) -> f64 {
        let n = self.pts.len();
        (0..n)
            .map(|i| {
                let (a, b) = self.edge(i);
                a.x * b.y - b.x * a.y
            })
            .sum::<f64>()
            / 2.0
    }

    /// The distance from a point to the polygon's boundary.
    pub fn boundary_distance(&self, p: Vec2) -> f64 {
        (0..self.pts.len())
            .map(|i| {
                let (a, b) = self.edge(i);
                segment_foot(p, a, b).0
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Point containment (even-odd rule); points on the boundary count as inside.
    pub fn contains_point(&self, p: Vec2) -> bool {
        if p.x < self.min.x || p.x > self.max.x || p.y < self.min.y || p.y > self.max.y {
            return false;
        }
        let mut inside = false;
        let mut test = |i: usize| {
            let (a, b) = self.edge(i);
            if point_on_segment_tol(p, a, b, self.tol[i]) {
                return true;
            }
            if (a.y > p.y) != (b.y > p.y) {
                let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
                if p.x < x {
                    inside = !inside;
                }
            }
            false
        };
        if self.slab_y.len() >= 2 {
            // slab_y[0] <= min.y <= p.y <= max.y < slab_y[last]: a slab holds p.y
            let k =
                (self.slab_y.partition_point(|&y| y <= p.y).max(1) - 1).min(self.slab_y.len() - 2);
            let (from, to) = (self.slab_start[k] as usize, self.slab_start[k + 1] as usize);
            for &i in &self.slab_edges[from..to] {
                if test(i as usize) {
                    return true;
                }
            }
        } else {
            for i in 0..self.pts.len() {
                if test(i) {
                    return true;
                }
            }
        }
        inside
    }

    /// True if the convex polygon `inner` (given by its corners) lies entirely inside this one:
    /// every corner inside and no edge of this polygon properly crossing an edge of `inner`
    /// (which also catches a reflex vertex poking into it).
    pub fn contains_convex(&self, inner: &[Vec2]) -> bool {
        if !inner.iter().all(|&p| self.contains_point(p)) {
            return false;
        }
        let m = inner.len();
        let n = self.pts.len();
        // `inner`'s bounding box: an edge of this polygon clear of it crosses no edge of
        // `inner`, and a vertex outside it is not inside `inner` (the tests skipped would say
        // false)
        let (mut lo, mut hi) = (inner[0], inner[0]);
        for q in inner {
            lo = lo.inf(q);
            hi = hi.sup(q);
        }
        // false if edge i crosses `inner` or its first vertex lies strictly inside it
        let fails = |i: usize| {
            let (a, b) = self.edge(i);
            let clear = a.x.max(b.x) < lo.x
                || a.x.min(b.x) > hi.x
                || a.y.max(b.y) < lo.y
                || a.y.min(b.y) > hi.y;
            if !clear {
                for j in 0..m {
                    let c = inner[j];
                    let d = inner[(j + 1) % m];
                    if segments_cross_properly(a, b, c, d) {
                        return true;
                    }
                }
            }
            // a vertex of this polygon strictly inside `inner`
            let in_box = a.x >= lo.x && a.x <= hi.x && a.y >= lo.y && a.y <= hi.y;
            in_box && strictly_inside_convex(a, inner)
        };
        if self.slab_y.len() >= 2 {
            // only the edges of the slabs `inner`'s box spans can fail: a crossing, or a vertex
            // in the box, has a y in [lo.y, hi.y], which lies in one of those slabs, and every
            // edge through that y is listed in its slab (an edge may be tried twice)
            let last = self.slab_y.len() - 2;
            let slab = |y: f64| (self.slab_y.partition_point(|&s| s <= y).max(1) - 1).min(last);
            let (from, to) = (
                self.slab_start[slab(lo.y)] as usize,
                self.slab_start[slab(hi.y) + 1] as usize,
            );
            return !self.slab_edges[from..to].iter().any(|&i| fails(i as usize));
        }
        !(0..n).any(fails)
    }
}

fn orient(a: Vec2, b: Vec2, c: Vec2) -> f64 {
    (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
}

/// The collinearity tolerance of [`point_on_segment`] for the segment `a`-`b`.
fn segment_tolerance(a: Vec2, b: Vec2) -> f64 {
    1e-12 * (b - a).norm().max(1.0)
}

fn point_on_segment(p: Vec2, a: Vec2, b: Vec2) -> bool {
    point_on_segment_tol(p, a, b, segment_tolerance(a, b))
}

/// [`point_on_segment`] with the segment's tolerance ([`segment_tolerance`]) given.
#[inline]
fn point_on_segment_tol(p: Vec2, a: Vec2, b: Vec2, tol: f64) -> bool {
    // the bounds first (most points of a containment test are far from most edges), then the
    // collinearity: the same conjunction
    p.x >= a.x.min(b.x) - 1e-12
        && p.x <= a.x.max(b.x) + 1e-12
        && p.y >= a.y.min(b.y) - 1e-12
        && p.y <= a.y.max(b.y) + 1e-12
        && orient(a, b, p).abs() <= tol
}

/// The distance from `p` to the segment `a`-`b` and the foot's parameter `u` in `[0, 1]`
/// (0 for a degenerate segment).
pub fn segment_foot(p: Vec2, a: Vec2, b: Vec2) -> (f64, f64) {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let u = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p - (a + ab * u)).norm(), u)
}

/// True if the closed segments ab and cd share a point.
pub fn segments_intersect(a: Vec2, b: Vec2, c: Vec2, d: Vec2) -> bool {
    let o1 = orient(a, b, c);
    let o2 = orient(a, b, d);
    let o3 = orient(c, d, a);
    let o4 = orient(c, d, b);
    if ((o1 > 0.0 && o2 < 0.0) || (o1 < 0.0 && o2 > 0.0))
        && ((o3 > 0.0 && o4 < 0.0) || (o3 < 0.0 && o4 > 0.0))
    {
        return true;
    }
    point_on_segment(c, a, b)
        || point_on_segment(d, a, b)
        || point_on_segment(a, c, d)
        || point_on_segment(b, c, d)
}

/// True if the segments cross at a single interior point of both.
fn segments_cross_properly(a: Vec2, b: Vec2, c: Vec2, d: Vec2) -> bool {
    let o1 = orient(a, b, c);
    let o2 = orient(a, b, d);
    let o3 = orient(c, d, a);
    let o4 = orient(c, d, b);
    ((o1 > 0.0 && o2 < 0.0) || (o1 < 0.0 && o2 > 0.0))
        && ((o3 > 0.0 && o4 < 0.0) || (o3 < 0.0 && o4 > 0.0))
}

fn strictly_inside_convex(p: Vec2, poly: &[Vec2]) -> bool {
    let m = poly.len();
    let mut sign = 0.0;
    for j in 0..m {
        let o = orient(poly[j], poly[(j + 1) % m], p);
        if o.abs() < 1e-12 {
            return false;
        }
        if sign == 0.0 {
            sign = o.signum();
        } else if o.signum() != sign {
            return false;
        }
    }
    true
}

/// The four corners (counter-clockwise) of a box of `length` x `width` centred at `c` with
/// heading `theta`.
pub fn box_corners(c: Vec2, theta: f64, length: f64, width: f64) -> [Vec2; 4] {
    let (sn, cs) = theta.sin_cos();
    let f = Vec2::new(cs, sn) * (length / 2.0);
    let l = Vec2::new(-sn, cs) * (width / 2.0);
    [c - f - l, c + f - l, c + f + l, c - f + l]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn bent() -> Polyline {
        Polyline::new(vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(10.0, 0.0),
            Vec2::new(20.0, 5.0),
            Vec2::new(30.0, 5.0),
        ])
        .unwrap()
    }

    /// On a grid of points around a bent line's three-point prefix, the prefix's projection
    /// is mostly taken from the line's (and then equal to its own: the proptest above).
    #[test]
    fn prefix_projections_are_mostly_reused() {
        let long = bent();
        let short = Polyline::new(long.points()[..3].to_vec()).unwrap();
        let (mut reused, mut all) = (0, 0);
        for i in 0..60 {
            for j in 0..20 {
                let p = Vec2::new(-5.0 + 0.5 * f64::from(i), -5.0 + 0.75 * f64::from(j));
                all += 1;
                if let Some(g) = short.project_via_prefix(p, long.project(p)) {
                    assert_eq!(g, short.project(p));
                    reused += 1;
                }
            }
        }
        assert!(reused * 3 > all * 2, "{reused} of {all} reused");
    }

    #[test]
    fn rejects_bad_polylines() {
        assert_eq!(
            Polyline::new(vec![Vec2::zeros()]),
            Err(PolylineError::TooFewPoints(1))
        );
        assert_eq!(
            Polyline::new(vec![Vec2::zeros(), Vec2::zeros()]),
            Err(PolylineError::ZeroLength(0))
        );
        assert_eq!(
            Polyline::new(vec![Vec2::zeros(), Vec2::new(f64::NAN, 0.0)]),
            Err(PolylineError::NotFinite(1))
        );
    }

    #[test]
    fn projects_left_positive_and_extends_ends() {
        let l = Polyline::new(vec![Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0)]).unwrap();
        let f = l.project(Vec2::new(3.0, 2.0));
        assert!((f.s - 3.0).abs() < 1e-12 && (f.d - 2.0).abs() < 1e-12);
        let f = l.project(Vec2::new(-4.0, -1.0));
        assert!((f.s + 4.0).abs() < 1e-12 && (f.d + 1.0).abs() < 1e-12);
        let f = l.project(Vec2::new(15.0, 0.5));
        assert!((f.s - 15.0).abs() < 1e-12 && (f.d - 0.5).abs() < 1e-12);
    }

    /// The projection as a full scan of every segment (the definition the broad phase keeps).
    fn project_by_scan(l: &Polyline, p: Vec2) -> (usize, f64) {
        let mut best = (0, f64::INFINITY, 0.0);
        for i in 0..l.dirs.len() {
            let (d, t) = l.segment_dist2(i, p);
            if d < best.1 {
                best = (i, d, l.cum[i] + t);
            }
        }
        (best.0, best.2)
    }

    /// [`Polygon::contains_convex`] and its point test as they were before the bounding-box
    /// shortcuts.
    fn contains_point_plain(poly: &Polygon, p: Vec2) -> bool {
        if p.x < poly.min.x || p.x > poly.max.x || p.y < poly.min.y || p.y > poly.max.y {
            return false;
        }
        let mut inside = false;
        for i in 0..poly.pts.len() {
            let (a, b) = poly.edge(i);
            // the tolerance computed per test, as before it was kept per edge
            if point_on_segment(p, a, b) {
                return true;
            }
            if (a.y > p.y) != (b.y > p.y) {
                let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
                if p.x < x {
                    inside = !inside;
                }
            }
        }
        inside
    }

    fn contains_convex_plain(poly: &Polygon, inner: &[Vec2]) -> bool {
        if !inner.iter().all(|&p| contains_point_plain(poly, p)) {
            return false;
        }
        let m = inner.len();
        for i in 0..poly.pts.len() {
            let (a, b) = poly.edge(i);
            for j in 0..m {
                if segments_cross_properly(a, b, inner[j], inner[(j + 1) % m]) {
                    return false;
                }
            }
            if strictly_inside_convex(a, inner) {
                return false;
            }
        }
        true
    }

    /// A star-shaped polygon with one vertex per radius, at equal angles (and its points).
    fn star(radii: &[f64]) -> (Vec<Vec2>, Polygon) {
        let n = radii.len();
        let pts: Vec<Vec2> = radii
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let a = i as f64 / n as f64 * std::f64::consts::TAU;
                Vec2::new(r * a.cos(), r * a.sin())
            })
            .collect();
        let poly = Polygon::new_unchecked(pts.clone());
        (pts, poly)
    }

    proptest! {
        /// A prefix's projection taken from the longer line's is its own bit for bit, and it
        /// is taken whenever the longer line's foot is on the prefix's inner segments
        /// (long lines with the box search among them).
        #[test]
        fn prefix_projections_are_the_prefix_own(
            turns in proptest::collection::vec(-0.6f64..0.6, 2..40), cut in 0.0f64..1.0,
            px in -20.0f64..80.0, py in -30.0f64..30.0,
        ) {
            let mut pts = vec![Vec2::new(0.0, 0.0)];
            let mut h = 0.0f64;
            for t in &turns {
                h += t;
                let q = pts[pts.len() - 1] + Vec2::new(h.cos(), h.sin()) * 2.5;
                pts.push(q);
            }
            let n = 2 + ((pts.len() - 2) as f64 * cut) as usize;
            let n = n.min(pts.len() - 1);
            let long = Polyline::new(pts.clone()).unwrap();
            let short = Polyline::new(pts[..n].to_vec()).unwrap();
            prop_assert!(short.is_prefix_of(&long));
            prop_assert!(!long.is_prefix_of(&short));
            let p = Vec2::new(px, py);
            let f = long.project(p);
            let own = short.project(p);
            // `None`: the caller projects, nothing to compare
            if let Some(g) = short.project_via_prefix(p, f) {
                prop_assert_eq!(
                    (g.s.to_bits(), g.d.to_bits(), g.seg),
                    (own.s.to_bits(), own.d.to_bits(), own.seg)
                );
            }
        }

        /// The shortcuts change no verdict: boxes of any heading near the merge's drivable
        /// area (concave, with a reflex vertex), on its edges and corners, with poses snapped
        /// to the edges' lines and to round headings half of the time.
        #[test]
        fn containment_equals_the_plain_test(
            x in proptest::prop_oneof![-3.0f64..128.0, proptest::sample::select(vec![0.0, 35.0, 70.0, 125.0])],
            y in -6.0f64..3.0, theta in -3.2f64..3.2,
            snap_y in proptest::sample::select(vec![None, Some(1.4 - 0.9), Some(-1.4 + 0.9), Some(-4.55 + 0.9), Some(0.0)]),
            round in proptest::bool::ANY, len in 0.5f64..6.0,
        ) {
            let area = Polygon::new(vec![
                Vec2::new(0.0, 1.4), Vec2::new(125.0, 1.4), Vec2::new(125.0, -1.4), Vec2::new(70.0, -1.4),
                Vec2::new(35.0, -4.55), Vec2::new(0.0, -4.55),
            ]).unwrap();
            let y = snap_y.unwrap_or(y);
            let theta = if round { (theta / std::f64::consts::FRAC_PI_2).round() * std::f64::consts::FRAC_PI_2 } else { theta };
            let corners = box_corners(Vec2::new(x, y), theta, len, 1.8);
            proptest::prop_assert_eq!(area.contains_convex(&corners), contains_convex_plain(&area, &corners));
            for c in corners {
                proptest::prop_assert_eq!(area.contains_point(c), contains_point_plain(&area, c));
            }
        }

        /// The slab index of many-edged polygons answers exactly what the scan of every edge
        /// answers: random star-shaped polygons of 12 to 60 points, points inside, outside,
        /// on vertices and on edges.
        #[test]
        fn slab_containment_equals_the_full_scan(
            radii in proptest::collection::vec(1.0f64..20.0, 12..60),
            px in -25.0f64..25.0, py in -25.0f64..25.0,
            vertex in any::<prop::sample::Index>(), t in 0.0f64..1.0, which in 0u8..3,
        ) {
            let n = radii.len();
            let (pts, poly) = star(&radii);
            prop_assert!(!poly.slab_y.is_empty());
            let i = vertex.index(n);
            let p = match which {
                0 => Vec2::new(px, py),
                1 => pts[i],
                _ => pts[i] + (pts[(i + 1) % n] - pts[i]) * t,
            };
            prop_assert_eq!(poly.contains_point(p), contains_point_plain(&poly, p));
        }

        /// The slab index's convex containment answers exactly what the scan of every edge
        /// answers: random star-shaped polygons of 12 to 60 points, boxes of any pose and size
        /// inside, outside, across the boundary and around vertices.
        #[test]
        fn slab_convex_containment_equals_the_full_scan(
            radii in proptest::collection::vec(4.0f64..20.0, 12..60),
            px in -22.0f64..22.0, py in -22.0f64..22.0, theta in -3.2f64..3.2,
            len in 0.2f64..9.0, wid in 0.2f64..4.0, vertex in any::<prop::sample::Index>(), at_vertex in any::<bool>(),
        ) {
            let n = radii.len();
            let (pts, poly) = star(&radii);
            prop_assert!(!poly.slab_y.is_empty());
            let centre = if at_vertex { pts[vertex.index(n)] * 0.9 } else { Vec2::new(px, py) };
            let corners = box_corners(centre, theta, len, wid);
            prop_assert_eq!(poly.contains_convex(&corners), contains_convex_plain(&poly, &corners));
        }

        /// The broad phase of long polylines answers exactly what the full scan answers
        /// (segment, arc length and offset), also for points far off and beyond the ends.
        #[test]
        fn projection_broad_phase_equals_the_full_scan(
            turns in proptest::collection::vec(-0.6f64..0.6, 17..120),
            px in -80.0f64..200.0, py in -120.0f64..120.0,
        ) {
            let mut pts = vec![Vec2::new(0.0, 0.0)];
            let mut h = 0.0f64;
            for (k, t) in turns.iter().enumerate() {
                h += t;
                let step = 0.5 + (k % 5) as f64;
                let q = pts[pts.len() - 1] + Vec2::new(h.cos(), h.sin()) * step;
                pts.push(q);
            }
            let l = Polyline::new(pts).unwrap();
            prop_assert!(!l.boxes.is_empty());
            let p = Vec2::new(px, py);
            let f = l.project(p);
            let (seg, s) = project_by_scan(&l, p);
            prop_assert_eq!(f.seg, seg);
            prop_assert_eq!(f.s.to_bits(), s.to_bits());
        }

        /// A projection hint never changes the answer, bit for bit: polylines of 5 to 16
        /// segments (the ones the hint prunes), with sharp turns, zigzags that come back near
        /// themselves, equal-distance ties at vertices; any hint, points near and far.
        #[test]
        fn projection_hints_change_nothing(
            turns in proptest::collection::vec(prop_oneof![-0.6f64..0.6, Just(std::f64::consts::FRAC_PI_2), Just(-2.8f64)], 5..16),
            steps in proptest::collection::vec(0.3f64..12.0, 16),
            near in any::<bool>(), along in 0.0f64..1.0, off in -6.0f64..6.0,
            px in -60.0f64..120.0, py in -60.0f64..60.0, hint in 0usize..20, at_vertex in any::<bool>(),
        ) {
            let mut pts = vec![Vec2::new(1000.0, -2000.0)];
            let mut h = 0.3f64;
            for (k, t) in turns.iter().enumerate() {
                h += t;
                let q = pts[pts.len() - 1] + Vec2::new(h.cos(), h.sin()) * steps[k];
                pts.push(q);
            }
            let l = Polyline::new(pts.clone()).unwrap();
            prop_assert!(!l.gaps.is_empty());
            let p = if at_vertex {
                pts[hint % pts.len()]
            } else if near {
                let (q, dir) = l.point_at(l.length() * along);
                q + Vec2::new(-dir.y, dir.x) * off
            } else {
                Vec2::new(1000.0 + px, -2000.0 + py)
            };
            let f = l.project(p);
            for g in [l.project_hint(p, hint), l.project_hint(p, f.seg)] {
                prop_assert_eq!(
                    (g.s.to_bits(), g.d.to_bits(), g.seg),
                    (f.s.to_bits(), f.d.to_bits(), f.seg)
                );
            }
        }

        /// A segment guess never changes the answer: any hint, any arc length (segment
        /// boundaries, beyond the ends, NaN), the same segment and point as without it.
        #[test]
        fn segment_hints_change_nothing(
            s in prop_oneof![-5.0f64..35.0, Just(0.0), Just(10.0), Just(f64::NAN), Just(1e9)],
            hint in 0usize..6, boundary in 0usize..4, on_boundary in any::<bool>(),
        ) {
            let l = bent();
            let s = if on_boundary { l.cumulative()[boundary] } else { s };
            prop_assert_eq!(l.segment_at_hint(s, hint), l.segment_at(s));
            let (a, b) = (l.to_cartesian_hint(s, 0.7, hint), l.to_cartesian(s, 0.7));
            prop_assert_eq!((a.x.to_bits(), a.y.to_bits()), (b.x.to_bits(), b.y.to_bits()));
            // and the projection's own segment as the guess
            let f = l.project(Vec2::new(s.clamp(-1e3, 1e3), 1.3));
            prop_assert_eq!(l.segment_at_hint(f.s, f.seg), l.segment_at(f.s));
        }

        #[test]
        fn frenet_round_trip(s in -5.0f64..35.0, d in -2.0f64..2.0) {
            let l = bent();
            let p = l.to_cartesian(s, d);
            let f = l.project(p);
            let back = l.to_cartesian(f.s, f.d);
            // the projection of a point is a point at the same place
            prop_assert!((back - p).norm() < 1e-9, "p={p:?} back={back:?}");
            // and, away from the bends (where several feet are equally near), the same (s, d)
            let near_bend = [10.0, l.cumulative()[2]].iter().any(|b| (s - b).abs() < 2.5);
            if !near_bend {
                prop_assert!((f.s - s).abs() < 1e-9 && (f.d - d).abs() < 1e-9, "s={s} d={d} f={f:?}");
            }
        }

        #[test]
        fn boxes_contain_their_centre(x in -50.0f64..50.0, y in -50.0f64..50.0, th in -4.0f64..4.0) {
            let c = Vec2::new(x, y);
            let corners = box_corners(c, th, 4.0, 1.8);
            let poly = Polygon::new(corners.to_vec()).unwrap();
            prop_assert!(poly.contains_point(c));
            prop_assert!((poly.signed_area() - 7.2).abs() < 1e-9);
        }
    }

    #[test]
    fn polygon_checks() {
        let sq = |pts: &[(f64, f64)]| {
            pts.iter()
                .map(|&(x, y)| Vec2::new(x, y))
                .collect::<Vec<_>>()
        };
        assert_eq!(
            Polygon::new(sq(&[(0.0, 0.0), (2.0, 2.0), (2.0, 0.0), (0.0, 1.0)])),
            Err(PolygonError::SelfIntersecting(0, 2))
        );
        assert_eq!(
            Polygon::new(sq(&[(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)])),
            Err(PolygonError::Degenerate)
        );
        // an L-shaped (concave) road: a box across the reflex corner is not inside
        let l = Polygon::new(sq(&[
            (0.0, 0.0),
            (10.0, 0.0),
            (10.0, 2.0),
            (2.0, 2.0),
            (2.0, 10.0),
            (0.0, 10.0),
        ]))
        .unwrap();
        assert!(l.contains_point(Vec2::new(1.0, 1.0)));
        assert!(!l.contains_point(Vec2::new(5.0, 5.0)));
        let inside = box_corners(Vec2::new(5.0, 1.0), 0.0, 4.0, 1.8);
        assert!(l.contains_convex(&inside));
        // corners all inside but the reflex vertex (2,2) pokes through the box
        let across = [
            Vec2::new(1.5, 1.5),
            Vec2::new(9.0, 1.5),
            Vec2::new(1.5, 9.0),
        ];
        assert!(across.iter().all(|p| l.contains_point(*p)));
        assert!(!l.contains_convex(&across));
    }
}

//! Polylines as the importers simplify them: the distance to a polyline and Douglas-Peucker,
//! with the tolerance every importer keeps its centre lines to.

use rulesim_world::map::{Vec2, segment_foot};

/// Distance from a point to a polyline.
pub fn dist_to(p: Vec2, line: &[Vec2]) -> f64 {
    line.windows(2)
        .map(|w| segment_foot(p, w[0], w[1]).0)
        .fold(f64::INFINITY, f64::min)
}

/// Drops interior points that lie within `tol` of the chord of their neighbours
/// (Douglas-Peucker), keeping the first and last.
pub fn simplify(p: &[Vec2], tol: f64) -> Vec<usize> {
    simplify_by(p.len(), tol, |a, b, i| dist_to(p[i], &[p[a], p[b]]))
}

/// Douglas-Peucker over `n` points with the error of a point measured by `err(a, b, i)`: how
/// far point `i` lies from what the kept points `a < i < b` make of it (the distance to their
/// chord, or more). Keeps the first and the last point and every point whose error exceeds
/// `tol`, splitting there; returns the kept indices, ascending.
pub fn simplify_by(n: usize, tol: f64, err: impl Fn(usize, usize, usize) -> f64) -> Vec<usize> {
    fn rec(
        a: usize,
        b: usize,
        tol: f64,
        err: &dyn Fn(usize, usize, usize) -> f64,
        keep: &mut Vec<bool>,
    ) {
        if b <= a + 1 {
            return;
        }
        let (mut best, mut far) = (0.0, a);
        for i in a + 1..b {
            let d = err(a, b, i);
            if d > best {
                best = d;
                far = i;
            }
        }
        if best > tol {
            keep[far] = true;
            rec(a, far, tol, err, keep);
            rec(far, b, tol, err, keep);
        }
    }
    if n == 0 {
        return Vec::new();
    }
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    rec(0, n - 1, tol, &err, &mut keep);
    (0..n).filter(|&i| keep[i]).collect()
}

/// How far a centerline may deviate from the resampled midpoints (m).
pub const CENTERLINE_TOLERANCE_M: f64 = 0.02;

/// Douglas-Peucker over a centre line and its widths together: a point is dropped only if it
/// lies within `tol` of the chord of the kept points around it and its width within `tol` of
/// the width interpolated there. Returns the kept indices.
pub fn simplify_with_widths(center: &[Vec2], widths: &[f64], tol: f64) -> Vec<usize> {
    simplify_by(center.len(), tol, |a, b, i| {
        let (d, u) = segment_foot(center[i], center[a], center[b]);
        let w = widths[a] + (widths[b] - widths[a]) * u;
        d.max((widths[i] - w).abs())
    })
}

//! Exact area of a union of axis-aligned rectangles (coordinate-compressed sweep over x).
//! The test oracle of the coverage raster, and cheap enough to call in benchmarks.

use crate::geometry::Rect;

/// Exact area of the union of `rects`, m². O(n² log n); exact up to floating point.
///
/// ```
/// use swarmcover::{geometry::Rect, union_area::union_area_m2};
/// let a = Rect { x0: 0.0, y0: 0.0, x1: 10.0, y1: 10.0 };
/// let b = Rect { x0: 5.0, y0: 0.0, x1: 15.0, y1: 10.0 };
/// assert_eq!(union_area_m2(&[a, b]), 150.0);
/// ```
pub fn union_area_m2(rects: &[Rect]) -> f64 {
    let rects: Vec<&Rect> = rects.iter().filter(|r| r.area_m2() > 0.0).collect();
    let mut xs: Vec<f64> = rects.iter().flat_map(|r| [r.x0, r.x1]).collect();
    xs.sort_by(|a, b| a.total_cmp(b));
    xs.dedup();
    let mut total = 0.0;
    let mut ivals: Vec<(f64, f64)> = Vec::with_capacity(rects.len());
    for w in xs.windows(2) {
        let (xa, xb) = (w[0], w[1]);
        let mid = 0.5 * (xa + xb);
        ivals.clear();
        ivals.extend(rects.iter().filter(|r| r.x0 <= mid && mid <= r.x1).map(|r| (r.y0, r.y1)));
        if ivals.is_empty() {
            continue;
        }
        ivals.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (mut lo, mut hi) = ivals[0];
        let mut len = 0.0;
        for &(a, b) in &ivals[1..] {
            if a > hi {
                len += hi - lo;
                lo = a;
                hi = b;
            } else if b > hi {
                hi = b;
            }
        }
        len += hi - lo;
        total += len * (xb - xa);
    }
    total
}

//! A simple polygon ring in the plane (metres): containment, area, crossings of a horizontal
//! line, the first hit of a moving point and the nearest boundary point. Vertices are listed
//! once (the ring closes implicitly); either orientation is accepted.

/// A closed polygon ring, vertices in metres.
#[derive(Clone, Debug, PartialEq)]
pub struct Ring {
    pub pts: Vec<[f64; 2]>,
    /// Bounding box `[x0, y0, x1, y1]`.
    pub bbox: [f64; 4],
}

impl Ring {
    pub fn new(pts: Vec<[f64; 2]>) -> Ring {
        let mut bbox = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
        for p in &pts {
            bbox = [bbox[0].min(p[0]), bbox[1].min(p[1]), bbox[2].max(p[0]), bbox[3].max(p[1])];
        }
        Ring { pts, bbox }
    }

    /// The axis-aligned box `[x0, x1] × [y0, y1]` as a ring.
    pub fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Ring {
        Ring::new(vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    }

    /// Edges `(a, b)` in order, the last one closing the ring.
    pub fn edges(&self) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
        let n = self.pts.len();
        (0..n).map(move |i| (self.pts[i], self.pts[(i + 1) % n]))
    }

    /// Signed area (shoelace), m²: positive when counter-clockwise.
    pub fn signed_area_m2(&self) -> f64 {
        0.5 * self.edges().map(|(a, b)| a[0] * b[1] - b[0] * a[1]).sum::<f64>()
    }

    /// Whether `(x, y)` lies inside (even–odd rule; points on the boundary may go either way).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let b = self.bbox;
        if x < b[0] || x > b[2] || y < b[1] || y > b[3] {
            return false;
        }
        let mut inside = false;
        for (a, c) in self.edges() {
            if (a[1] > y) != (c[1] > y) {
                let xc = a[0] + (y - a[1]) / (c[1] - a[1]) * (c[0] - a[0]);
                if x < xc {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// The x coordinates where the horizontal line at `y` crosses the boundary, sorted: the
    /// inside is `[x0, x1] ∪ [x2, x3] ∪ …` (same half-open vertex rule as [`Ring::contains`]).
    pub fn crossings(&self, y: f64, out: &mut Vec<f64>) {
        out.clear();
        if y < self.bbox[1] || y > self.bbox[3] {
            return;
        }
        for (a, c) in self.edges() {
            if (a[1] > y) != (c[1] > y) {
                out.push(a[0] + (y - a[1]) / (c[1] - a[1]) * (c[0] - a[0]));
            }
        }
        out.sort_unstable_by(f64::total_cmp);
    }

    /// Whether two non-adjacent edges intersect or any edge has zero length.
    pub fn self_intersects(&self) -> bool {
        let n = self.pts.len();
        let e: Vec<_> = self.edges().collect();
        if e.iter().any(|(a, b)| a == b) {
            return true;
        }
        for i in 0..n {
            for j in i + 1..n {
                let adjacent = j == i + 1 || (i == 0 && j == n - 1);
                if adjacent {
                    // Adjacent edges share one vertex; they overlap only when collinear and folded back.
                    let (a, b) = e[i];
                    let (_, d) = e[j];
                    let other = if j == i + 1 { d } else { e[j].0 };
                    let pivot = if j == i + 1 { b } else { a };
                    let far = if j == i + 1 { a } else { b };
                    if cross(far, pivot, other) == 0.0 && dot(sub(far, pivot), sub(other, pivot)) > 0.0 {
                        return true;
                    }
                    continue;
                }
                if segments_intersect(e[i].0, e[i].1, e[j].0, e[j].1) {
                    return true;
                }
            }
        }
        false
    }

    /// The smallest t ∈ [0, 1] at which the segment `p + t·d` crosses an edge, if any.
    pub fn first_hit(&self, p: [f64; 2], d: [f64; 2]) -> Option<f64> {
        let (qx0, qx1) = (p[0].min(p[0] + d[0]), p[0].max(p[0] + d[0]));
        let (qy0, qy1) = (p[1].min(p[1] + d[1]), p[1].max(p[1] + d[1]));
        let b = self.bbox;
        if qx1 < b[0] || qx0 > b[2] || qy1 < b[1] || qy0 > b[3] {
            return None;
        }
        let mut best: Option<f64> = None;
        for (a, c) in self.edges() {
            if let Some(t) = segment_hit(p, d, a, c) {
                best = Some(best.map_or(t, |b| b.min(t)));
            }
        }
        best
    }

    /// The boundary point nearest to `(x, y)` and its squared distance.
    pub fn nearest_boundary(&self, x: f64, y: f64) -> ([f64; 2], f64) {
        let mut best = ([x, y], f64::INFINITY);
        for (a, c) in self.edges() {
            let q = closest_on_segment([x, y], a, c);
            let d2 = (q[0] - x).powi(2) + (q[1] - y).powi(2);
            if d2 < best.1 {
                best = (q, d2);
            }
        }
        best
    }

    /// The ring as a geo polygon, counter-clockwise (geo's boolean operations want one
    /// orientation for every operand).
    pub fn to_geo(&self) -> geo::Polygon<f64> {
        use geo::orient::{Direction, Orient};
        let pts: Vec<geo::Coord<f64>> = self.pts.iter().map(|p| geo::coord! { x: p[0], y: p[1] }).collect();
        geo::Polygon::new(geo::LineString::new(pts), vec![]).orient(Direction::Default)
    }

    /// Lower bound of the squared distance from `(x, y)` to the ring (via the bounding box).
    pub fn bbox_dist2(&self, x: f64, y: f64) -> f64 {
        let b = self.bbox;
        let dx = (b[0] - x).max(0.0).max(x - b[2]);
        let dy = (b[1] - y).max(0.0).max(y - b[3]);
        dx * dx + dy * dy
    }
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// z of (b − a) × (c − a).
fn cross(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

fn on_segment(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> bool {
    p[0] >= a[0].min(b[0]) && p[0] <= a[0].max(b[0]) && p[1] >= a[1].min(b[1]) && p[1] <= a[1].max(b[1])
}

/// Whether the closed segments `ab` and `cd` share a point.
pub fn segments_intersect(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> bool {
    let (d1, d2, d3, d4) = (cross(c, d, a), cross(c, d, b), cross(a, b, c), cross(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0)) {
        return true;
    }
    (d1 == 0.0 && on_segment(c, d, a))
        || (d2 == 0.0 && on_segment(c, d, b))
        || (d3 == 0.0 && on_segment(a, b, c))
        || (d4 == 0.0 && on_segment(a, b, d))
}

/// Parameter t ∈ [0, 1] where `p + t·d` meets the segment `ac`, if it does (parallel overlaps
/// count at their first common point).
fn segment_hit(p: [f64; 2], d: [f64; 2], a: [f64; 2], c: [f64; 2]) -> Option<f64> {
    let e = sub(c, a);
    let denom = d[0] * e[1] - d[1] * e[0];
    let w = sub(a, p);
    if denom == 0.0 {
        if w[0] * d[1] - w[1] * d[0] != 0.0 {
            return None;
        }
        // Collinear: the nearest endpoint of ac along d, if within the move.
        let dd = dot(d, d);
        if dd == 0.0 {
            return None;
        }
        let (t0, t1) = (dot(w, d) / dd, dot(sub(c, p), d) / dd);
        let (lo, hi) = (t0.min(t1), t0.max(t1));
        return (hi >= 0.0 && lo <= 1.0).then(|| lo.max(0.0));
    }
    let t = (w[0] * e[1] - w[1] * e[0]) / denom;
    let s = (w[0] * d[1] - w[1] * d[0]) / denom;
    ((0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&s)).then_some(t)
}

/// The point of segment `ab` nearest to `p`.
pub fn closest_on_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let ab = sub(b, a);
    let l2 = dot(ab, ab);
    if l2 == 0.0 {
        return a;
    }
    let t = (dot(sub(p, a), ab) / l2).clamp(0.0, 1.0);
    [a[0] + t * ab[0], a[1] + t * ab[1]]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn l_shape() -> Ring {
        Ring::new(vec![[0.0, 0.0], [120.0, 0.0], [120.0, 40.0], [60.0, 40.0], [60.0, 100.0], [0.0, 100.0]])
    }

    #[test]
    fn area_and_containment_of_an_l() {
        let r = l_shape();
        assert_eq!(r.signed_area_m2(), 120.0 * 40.0 + 60.0 * 60.0);
        assert!(r.contains(10.0, 90.0) && r.contains(110.0, 10.0));
        assert!(!r.contains(100.0, 80.0) && !r.contains(-1.0, 5.0));
        let mut xs = vec![];
        r.crossings(20.0, &mut xs);
        assert_eq!(xs, vec![0.0, 120.0]);
        r.crossings(70.0, &mut xs);
        assert_eq!(xs, vec![0.0, 60.0]);
    }

    #[test]
    fn self_intersection_is_found() {
        assert!(!l_shape().self_intersects());
        let bow = Ring::new(vec![[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 10.0]]);
        assert!(bow.self_intersects());
        let folded = Ring::new(vec![[0.0, 0.0], [10.0, 0.0], [5.0, 0.0], [5.0, 5.0]]);
        assert!(folded.self_intersects());
    }

    #[test]
    fn first_hit_and_nearest_boundary() {
        let r = Ring::rect(10.0, 10.0, 20.0, 20.0);
        let t = r.first_hit([5.0, 15.0], [10.0, 0.0]).unwrap();
        assert!((t - 0.5).abs() < 1e-12);
        assert!(r.first_hit([5.0, 15.0], [4.0, 0.0]).is_none());
        let (q, d2) = r.nearest_boundary(15.0, 25.0);
        assert_eq!(q, [15.0, 20.0]);
        assert_eq!(d2, 25.0);
    }
}

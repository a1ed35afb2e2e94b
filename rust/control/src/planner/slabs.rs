//! A union of axis-aligned rectangles stored as vertical slabs, with exact areas (metres, m²).
//!
//! The set is a sorted list of x breakpoints x_0 < x_1 < … < x_S; slab i spans [x_i, x_{i+1}]
//! and holds the set's section there: sorted, disjoint, non-touching y-intervals. Every
//! rectilinear union of rectangles has this form, and areas are sums of slab width × interval
//! length, exact up to floating point (no snapping of coordinates, unlike a polygon overlay).
//!
//! The leader's union shape and explored polygon (Algorithm 1) are unions of footprints, which
//! are axis-aligned squares: the planner's p, the explored area and the turning phase's part
//! beyond the border are computed here instead of by general polygon Boolean operations.
//!
//! Cost: inserting a batch of B rectangles rebuilds the slabs under the batch's x-range only,
//! O(S_b + B·w) with S_b those slabs and w the slabs under one rectangle; the area of (union of k rectangles) ∩ set visits the slabs
//! under the k rectangles' bounding box, O((w + k)·k). Adjacent slabs with equal sections are
//! merged after every insertion, so S stays the number of x positions where the set's
//! boundary actually turns.

use swarmcover::geometry::Rect;

/// Merges `ivals` (any order, possibly overlapping or touching) into sorted disjoint intervals.
fn normalise(ivals: &mut Vec<[f64; 2]>) {
    ivals.sort_by(|a, b| a[0].total_cmp(&b[0]));
    let mut out = Vec::with_capacity(ivals.len());
    merge_sorted(ivals.iter().copied(), &mut out);
    *ivals = out;
}

/// Appends intervals given in order of their starts to `out`, merging overlapping and touching
/// ones.
fn merge_sorted(ivals: impl Iterator<Item = [f64; 2]>, out: &mut Vec<[f64; 2]>) {
    for [a, b] in ivals {
        match out.last_mut() {
            Some(last) if a <= last[1] => last[1] = last[1].max(b),
            _ => out.push([a, b]),
        }
    }
}

/// The union of two sorted disjoint interval lists, sorted and disjoint.
fn union_sorted(a: &[[f64; 2]], b: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let (mut i, mut j) = (0, 0);
    let mut out = Vec::with_capacity(a.len() + b.len());
    let by_start = std::iter::from_fn(|| {
        let take_a = match (a.get(i), b.get(j)) {
            (Some(x), Some(y)) => x[0] <= y[0],
            (Some(_), None) => true,
            (None, Some(_)) => false,
            (None, None) => return None,
        };
        if take_a {
            i += 1;
            Some(a[i - 1])
        } else {
            j += 1;
            Some(b[j - 1])
        }
    });
    merge_sorted(by_start, &mut out);
    out
}

/// Length of the intersection of two sorted disjoint interval lists.
fn overlap_len(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    let (mut i, mut j, mut len) = (0, 0, 0.0);
    while i < a.len() && j < b.len() {
        let lo = a[i][0].max(b[j][0]);
        let hi = a[i][1].min(b[j][1]);
        if hi > lo {
            len += hi - lo;
        }
        if a[i][1] < b[j][1] {
            i += 1;
        } else {
            j += 1;
        }
    }
    len
}

/// Total length of sorted disjoint intervals.
fn total_len(a: &[[f64; 2]]) -> f64 {
    a.iter().map(|iv| iv[1] - iv[0]).sum()
}

/// The sections of a few rectangles: breakpoints and, per slab, the merged y-intervals.
/// Used for the query side (k ≤ a few dozen rectangles).
fn sections(rects: &[Rect]) -> (Vec<f64>, Vec<Vec<[f64; 2]>>) {
    let mut xs: Vec<f64> = rects.iter().flat_map(|r| [r.x0, r.x1]).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let cols = xs
        .windows(2)
        .map(|w| {
            let mid = 0.5 * (w[0] + w[1]);
            let mut iv: Vec<[f64; 2]> = rects.iter().filter(|r| r.x0 <= mid && mid <= r.x1).map(|r| [r.y0, r.y1]).collect();
            normalise(&mut iv);
            iv
        })
        .collect();
    (xs, cols)
}

/// Exact area of the union of `rects` clipped to the box [x0, x1] × [y0, y1], m².
pub fn union_area_within(rects: &[Rect], clip: &Rect) -> f64 {
    let clipped: Vec<Rect> = rects.iter().filter_map(|r| r.intersection(clip)).filter(|r| r.area_m2() > 0.0).collect();
    swarmcover::union_area::union_area_m2(&clipped)
}

/// A union of axis-aligned rectangles as vertical slabs (module docs).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SlabSet {
    /// Breakpoints x_0 < … < x_S (empty for the empty set).
    xs: Vec<f64>,
    /// Section of slab i = [x_i, x_{i+1}]: sorted, disjoint y-intervals (may be empty).
    cols: Vec<Vec<[f64; 2]>>,
    area_m2: f64,
}

impl SlabSet {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn clear(&mut self) {
        self.xs.clear();
        self.cols.clear();
        self.area_m2 = 0.0;
    }
    /// Area of the set, m².
    pub fn area_m2(&self) -> f64 {
        self.area_m2
    }
    /// Number of slabs (cost indicator).
    pub fn slab_count(&self) -> usize {
        self.cols.len()
    }
    /// Number of corners of the stored rectangles (4 per slab interval; cost indicator).
    pub fn corner_count(&self) -> usize {
        4 * self.cols.iter().map(Vec::len).sum::<usize>()
    }

    /// Adds the rectangles of positive area in `rects` to the set. Only the slabs under the
    /// batch's x-range (and one on each side, so that equal neighbours still merge) are rebuilt.
    pub fn insert(&mut self, rects: &[Rect]) {
        let rects: Vec<&Rect> = rects.iter().filter(|r| r.x1 > r.x0 && r.y1 > r.y0).collect();
        if rects.is_empty() {
            return;
        }
        let bx0 = rects.iter().map(|r| r.x0).fold(f64::INFINITY, f64::min);
        let bx1 = rects.iter().map(|r| r.x1).fold(f64::NEG_INFINITY, f64::max);
        // The slabs lo..hi of the set that the batch can change, as a set of their own.
        let (lo, hi) = if self.cols.is_empty() {
            self.xs.clear();
            (0, 0)
        } else {
            let s = self.cols.len();
            let first = self.xs.partition_point(|&x| x <= bx0).saturating_sub(1);
            let last = self.xs.partition_point(|&x| x < bx1);
            (first.saturating_sub(1), (last + 1).min(s))
        };
        let mut local = SlabSet {
            xs: if self.xs.is_empty() { vec![] } else { self.xs[lo..=hi].to_vec() },
            cols: self.cols.drain(lo..hi).collect(),
            area_m2: 0.0,
        };
        let before = local.section_area_m2();
        local.split_at(rects.iter().flat_map(|r| [r.x0, r.x1]).collect());
        local.add_sweep(rects);
        local.merge_equal_slabs();
        self.area_m2 += local.section_area_m2() - before;
        if self.xs.is_empty() {
            self.xs = local.xs;
        } else {
            self.xs.splice(lo..=hi, local.xs);
        }
        self.cols.splice(lo..lo, local.cols);
        self.trim_empty_ends();
    }

    /// Adds `rects` (whose edges are all breakpoints already) by a sweep over the slabs: the
    /// y-intervals of the rectangles over a slab are merged once per change of that list, then
    /// joined with the slab's section.
    fn add_sweep(&mut self, mut rects: Vec<&Rect>) {
        rects.sort_by(|a, b| a.x0.total_cmp(&b.x0));
        let mut next = 0;
        // The rectangles over the current slab, by y0.
        let mut active: Vec<&Rect> = Vec::new();
        let mut merged: Vec<[f64; 2]> = Vec::new();
        let mut changed = false;
        for k in 0..self.cols.len() {
            let (xa, xb) = (self.xs[k], self.xs[k + 1]);
            let before = active.len();
            active.retain(|r| r.x1 > xa);
            changed |= active.len() != before;
            while next < rects.len() && rects[next].x0 <= xa {
                let r = rects[next];
                if r.x1 >= xb {
                    let at = active.partition_point(|a| a.y0 <= r.y0);
                    active.insert(at, r);
                    changed = true;
                }
                next += 1;
            }
            if changed {
                merged.clear();
                merge_sorted(active.iter().map(|r| [r.y0, r.y1]), &mut merged);
                changed = false;
            }
            if merged.is_empty() {
                continue;
            }
            let col = &mut self.cols[k];
            *col = if col.is_empty() { merged.clone() } else { union_sorted(col, &merged) };
        }
    }

    /// Σ slab width × section length, m².
    fn section_area_m2(&self) -> f64 {
        self.xs.windows(2).zip(&self.cols).map(|(w, c)| (w[1] - w[0]) * total_len(c)).sum()
    }

    /// Adds the breakpoints `new` (any order), splitting the slabs they fall in.
    fn split_at(&mut self, mut new: Vec<f64>) {
        new.sort_by(f64::total_cmp);
        new.dedup();
        let old_xs = std::mem::take(&mut self.xs);
        let mut old_cols = std::mem::take(&mut self.cols).into_iter();
        let mut xs = Vec::with_capacity(old_xs.len() + new.len());
        let mut cols = Vec::with_capacity(old_xs.len() + new.len());
        // The section left of the next breakpoint: empty outside the old span.
        let mut current: Vec<[f64; 2]> = vec![];
        let (mut i, mut j) = (0, 0);
        while i < old_xs.len() || j < new.len() {
            let take_old = j == new.len() || (i < old_xs.len() && old_xs[i] <= new[j]);
            let x = if take_old { old_xs[i] } else { new[j] };
            if !xs.is_empty() {
                // An old breakpoint replaces `current` below, so it can be moved.
                cols.push(if take_old { std::mem::take(&mut current) } else { current.clone() });
            }
            xs.push(x);
            if take_old {
                if i < old_xs.len() && j < new.len() && old_xs[i] == new[j] {
                    j += 1;
                }
                i += 1;
                current = if i < old_xs.len() { old_cols.next().unwrap_or_default() } else { vec![] };
            } else {
                j += 1;
            }
        }
        self.xs = xs;
        self.cols = cols;
    }

    /// Drops empty slabs at both ends.
    fn trim_empty_ends(&mut self) {
        let lead = self.cols.iter().take_while(|c| c.is_empty()).count();
        if lead > 0 {
            self.cols.drain(..lead);
            self.xs.drain(..lead);
        }
        while self.cols.last().is_some_and(Vec::is_empty) {
            self.cols.pop();
            self.xs.pop();
        }
        if self.cols.is_empty() {
            self.xs.clear();
        }
    }

    /// Merges adjacent slabs with equal sections (the outer breakpoints stay).
    fn merge_equal_slabs(&mut self) {
        if self.cols.is_empty() {
            return;
        }
        let mut xs = Vec::with_capacity(self.xs.len());
        let mut cols: Vec<Vec<[f64; 2]>> = Vec::with_capacity(self.cols.len());
        xs.push(self.xs[0]);
        for (k, col) in std::mem::take(&mut self.cols).into_iter().enumerate() {
            if cols.last() == Some(&col) {
                // Extend the previous slab: replace its right breakpoint.
                *xs.last_mut().unwrap() = self.xs[k + 1];
            } else {
                cols.push(col);
                xs.push(self.xs[k + 1]);
            }
        }
        self.xs = xs;
        self.cols = cols;
    }

    /// Exact area of (union of `rects`) ∩ set, m².
    pub fn overlap_area_m2(&self, rects: &[Rect]) -> f64 {
        if self.cols.is_empty() {
            return 0.0;
        }
        let rects: Vec<Rect> = rects.iter().copied().filter(|r| r.x1 > r.x0 && r.y1 > r.y0).collect();
        if rects.is_empty() {
            return 0.0;
        }
        let (qx, qcols) = sections(&rects);
        // Walk the query's slabs and the set's slabs together over the query's x-range.
        let mut s = self.xs.partition_point(|&x| x <= qx[0]).saturating_sub(1);
        let mut area = 0.0;
        for (q, qcol) in qcols.iter().enumerate() {
            if qcol.is_empty() {
                continue;
            }
            let (a, b) = (qx[q], qx[q + 1]);
            while s + 1 < self.xs.len() && self.xs[s + 1] <= a {
                s += 1;
            }
            let mut k = s;
            while k < self.cols.len() && self.xs[k] < b {
                let lo = a.max(self.xs[k]);
                let hi = b.min(self.xs[k + 1]);
                if hi > lo {
                    area += (hi - lo) * overlap_len(qcol, &self.cols[k]);
                }
                k += 1;
            }
        }
        area
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarmcover::union_area::union_area_m2;

    fn r(x0: f64, y0: f64, x1: f64, y1: f64) -> Rect {
        Rect { x0, y0, x1, y1 }
    }

    #[test]
    fn intervals_merge_when_they_overlap_or_touch() {
        let mut v = vec![[5.0, 6.0], [0.0, 1.0], [2.0, 3.0]];
        normalise(&mut v);
        assert_eq!(v, vec![[0.0, 1.0], [2.0, 3.0], [5.0, 6.0]]);
        v.push([1.0, 2.0]);
        normalise(&mut v);
        assert_eq!(v, vec![[0.0, 3.0], [5.0, 6.0]]);
        v.push([-1.0, 5.5]);
        normalise(&mut v);
        assert_eq!(v, vec![[-1.0, 6.0]]);
        assert_eq!(overlap_len(&[[0.0, 2.0], [3.0, 5.0]], &[[1.0, 4.0]]), 2.0);
        assert_eq!(union_sorted(&[[0.0, 1.0], [4.0, 5.0]], &[[1.0, 2.0], [3.0, 3.5], [4.5, 6.0]]), vec![[0.0, 2.0], [3.0, 3.5], [4.0, 6.0]]);
    }

    #[test]
    fn area_and_overlap_match_the_union_oracle() {
        // A wandering sweep of squares of varying size, inserted in batches.
        let mut set = SlabSet::new();
        let mut all = vec![];
        for batch in 0..40 {
            let mut b = vec![];
            for k in 0..16 {
                let t = (batch * 16 + k) as f64;
                let side = 8.0 + 3.0 * (0.05 * t).sin();
                let (cx, cy) = (5.0 + 0.2 * t, 80.0 - 0.01 * t + 2.0 * (0.03 * t).cos());
                b.push(Rect::square(cx, cy, side));
            }
            set.insert(&b);
            all.extend(b);
            let exact = union_area_m2(&all);
            assert!((set.area_m2() - exact).abs() < 1e-9 * exact, "{} vs {exact}", set.area_m2());
        }
        for probe in [vec![Rect::square(50.0, 76.0, 12.0)], vec![Rect::square(30.0, 85.0, 9.0), Rect::square(36.0, 80.0, 9.0)]] {
            let clipped: Vec<Rect> = all.iter().flat_map(|a| probe.iter().filter_map(move |p| a.intersection(p))).collect();
            let exact = union_area_m2(&clipped);
            let got = set.overlap_area_m2(&probe);
            assert!((got - exact).abs() < 1e-9 * exact.max(1.0), "{got} vs {exact}");
        }
        // Batches rebuild only their own range, yet give the canonical slabs of the whole union.
        let mut at_once = SlabSet::new();
        at_once.insert(&all);
        assert_eq!((&at_once.xs, &at_once.cols), (&set.xs, &set.cols));
        // Inserting the same squares again changes nothing; covering everything leaves one slab.
        let before = set.clone();
        set.insert(&all);
        assert_eq!(set, before);
        set.insert(&[r(-10.0, 0.0, 200.0, 200.0)]);
        assert_eq!(set.slab_count(), 1);
        assert!((set.area_m2() - 210.0 * 200.0).abs() < 1e-9 * 210.0 * 200.0);
    }

    #[test]
    fn disjoint_pieces_and_holes() {
        let mut set = SlabSet::new();
        set.insert(&[r(0.0, 0.0, 10.0, 10.0), r(20.0, 0.0, 30.0, 10.0)]);
        set.insert(&[r(0.0, 20.0, 30.0, 30.0)]);
        assert_eq!(set.area_m2(), 500.0);
        // A probe over the gap and the hole between the pieces.
        assert_eq!(set.overlap_area_m2(&[r(5.0, 5.0, 25.0, 25.0)]), 25.0 + 25.0 + 100.0);
        assert_eq!(set.overlap_area_m2(&[r(11.0, 11.0, 19.0, 19.0)]), 0.0);
        // Filling the gap and the hole leaves one slab.
        set.insert(&[r(10.0, 0.0, 20.0, 10.0), r(0.0, 10.0, 30.0, 20.0)]);
        assert_eq!(set.area_m2(), 900.0);
        assert_eq!(set.slab_count(), 1);
        assert_eq!(set.corner_count(), 4);
        assert_eq!(union_area_within(&[r(0.0, 0.0, 10.0, 10.0), r(5.0, 5.0, 15.0, 15.0)], &r(0.0, 8.0, 20.0, 20.0)), 20.0 + 70.0 - 10.0);
    }
}

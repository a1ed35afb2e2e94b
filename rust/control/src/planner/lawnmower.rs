//! The leader's bandwidth-aware lawnmower planner, Algorithm 1 (paper §III, SPEC §2.4).
//!
//! Each step the leader forms the **union shape** (the union of the current footprints, a geo
//! polygon) and the reference X̄ = X_1 + (d_x, d_y):
//! - d_x = (1 − 2·mod(flip, 2))·d_xmax (Algorithm 1, line 1);
//! - p = percentage of the union shape, projected by d_x along x, that overlaps the **overall
//!   polygon** (the explored area) or lies beyond the map border on the explored side;
//! - d_y = 0; p < L_p → d_y = d_ymax·(1 − p/L_p); p > H_p → d_y = −d_ymax·p/100 (lines 2–8).
//!   +y points to the explored side (the sweep starts at the top and moves down).
//! - When the union shape reaches a vertical border, a turning phase of ⌊γ·V⌋ steps (V = the
//!   union shape's extent along y) follows with d_y = −d_ymax and d_x proportional to the part
//!   of the union shape beyond the lateral border (pushing it back), then `flip` increments.
//!
//! **Recent shapes (§III, Fig. 3).** The union shapes of recent steps overlap the current one
//! laterally (the step forward is small) and would inflate p. They are kept in a buffer and join
//! the overall polygon only once they are older than `recent_steps` *and* their bounding box no
//! longer meets the current union shape's. Shapes of the previous passes (above) therefore
//! count, shapes of the current pass (beside) do not. That test also holds back the end of the
//! pass just flown while the next one starts below it (their boxes meet), so a new pass starts
//! with p ≈ 0 and climbs towards the pass above. With `planner.commit_pass_after_turn` the
//! shapes recorded before a turning phase began are committed when it ends: the pass above
//! counts from the next pass's first step, and only the turn's own shapes (beside the new
//! pass's start) wait.
//!
//! **Decisions where the paper is silent.** "The border of the map" counted in p is the border
//! on the explored side (y > H): counting the bottom border as overlap on the last pass would
//! push the swarm further down and leave a gap above it. The reference over the NMPC horizon is
//! the planner's step extrapolated, X̄(t+k) = X_1(t) + k·(d_x, d_y), clipped to the area.
//!
//! **Exact rectilinear geometry.** Footprints are axis-aligned squares, so the union shape and
//! the overall polygon are rectilinear unions of rectangles. The union shape is kept as its
//! footprints ([`UnionShape`]) and the overall polygon as vertical slabs of y-intervals
//! ([`super::slabs::SlabSet`]); every area of Algorithm 1 (p, the part beyond the top border,
//! the part beyond a lateral border while turning) is exact up to floating point, and a step
//! only visits the slabs under the union shape, so its cost does not grow with the explored
//! area (`benches/nmpc.rs`, `planner_step_early` / `_late`). docs/decisions.md has the history
//! (general polygon overlays and square tiles before).
//!
//! **Frames.** The borders of Algorithm 1 (the lateral borders where a pass ends, the top border
//! whose far side counts as overlap) are a [`Frame`] passed at every step: the area's rectangle
//! on the paper scenario, a cell of the decomposition on maps ([`super::cells`]).

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};
use swarmcover::config::PlannerConfig;
use swarmcover::geometry::Rect as FRect;
use swarmcover::union_area::union_area_m2;

use super::slabs::{union_area_within, SlabSet};

/// Released shapes are merged and committed this many at a time (they are ≥ `recent_steps`
/// old and behind the swarm, so the lag of ≤ 16 steps does not touch p).
pub const COMMIT_BATCH: usize = 16;

/// The union shape of one step: its footprints of positive area, their bounding box
/// [x0, y0, x1, y1] and the union's area (m²).
#[derive(Clone, Debug, PartialEq)]
pub struct UnionShape {
    rects: Vec<FRect>,
    bbox: Option<[f64; 4]>,
    area_m2: f64,
}

impl UnionShape {
    pub fn rects(&self) -> &[FRect] {
        &self.rects
    }
    /// Bounding box [x0, y0, x1, y1]; None for an empty shape.
    pub fn bbox(&self) -> Option<[f64; 4]> {
        self.bbox
    }
    pub fn area_m2(&self) -> f64 {
        self.area_m2
    }
    /// The shape moved by `dx` along x.
    pub fn translated(&self, dx: f64) -> UnionShape {
        UnionShape {
            rects: self.rects.iter().map(|r| FRect { x0: r.x0 + dx, x1: r.x1 + dx, ..*r }).collect(),
            bbox: self.bbox.map(|b| [b[0] + dx, b[1], b[2] + dx, b[3]]),
            area_m2: self.area_m2,
        }
    }
    /// Area of the shape inside the box [x0, y0, x1, y1], m².
    pub fn area_within(&self, b: [f64; 4]) -> f64 {
        union_area_within(&self.rects, &FRect { x0: b[0], y0: b[1], x1: b[2], y1: b[3] })
    }
}

/// The union shape of a set of footprints.
pub fn union_shape(footprints: &[FRect]) -> UnionShape {
    let rects: Vec<FRect> = footprints.iter().copied().filter(|r| r.width() > 0.0 && r.height() > 0.0).collect();
    let bbox = rects.iter().fold(None, |acc: Option<[f64; 4]>, r| {
        Some(match acc {
            None => [r.x0, r.y0, r.x1, r.y1],
            Some(b) => [b[0].min(r.x0), b[1].min(r.y0), b[2].max(r.x1), b[3].max(r.y1)],
        })
    });
    let area_m2 = union_area_m2(&rects);
    UnionShape { rects, bbox, area_m2 }
}

fn boxes_meet(a: &[f64; 4], b: &[f64; 4]) -> bool {
    a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3]
}

/// The overall (explored) polygon of Algorithm 1: the committed union shapes, clipped to the
/// area's extent [0, w] × [0, h].
#[derive(Clone, Debug)]
pub struct Explored {
    w: f64,
    h: f64,
    set: SlabSet,
}

impl Explored {
    pub fn new(w: f64, h: f64) -> Self {
        Explored { w, h, set: SlabSet::new() }
    }
    pub fn clear(&mut self) {
        self.set.clear();
    }
    /// Explored area, m² (inside the map).
    pub fn area_m2(&self) -> f64 {
        self.set.area_m2()
    }
    /// Corners of the rectangles the explored polygon is stored as (cost indicator).
    pub fn vertex_count(&self) -> usize {
        self.set.corner_count()
    }
    /// Adds shapes to the explored polygon.
    pub fn commit(&mut self, shapes: &[UnionShape]) {
        let extent = FRect { x0: 0.0, y0: 0.0, x1: self.w, y1: self.h };
        let rects: Vec<FRect> = shapes.iter().flat_map(|s| s.rects.iter().filter_map(|r| r.intersection(&extent))).collect();
        self.set.insert(&rects);
    }
    /// area(shape ∩ explored), m².
    pub fn overlap_area_m2(&self, shape: &UnionShape) -> f64 {
        self.set.overlap_area_m2(&shape.rects)
    }
}

/// p of Algorithm 1 against `explored` for `shape` projected by `dx` along x: the percentage of
/// the projection inside the explored polygon or above the top border y = `height`.
pub fn overlap_pct_on(explored: &Explored, height: f64, shape: &UnionShape, dx: f64) -> f64 {
    let proj = shape.translated(dx);
    let total = proj.area_m2();
    if total <= 0.0 {
        return 0.0;
    }
    let Some(b) = proj.bbox() else { return 0.0 };
    let above = if b[3] > height {
        proj.area_within([b[0] - 1.0, height, b[2] + 1.0, b[3] + 1.0])
    } else {
        0.0
    };
    // The explored polygon lies inside the map, so the two parts are disjoint.
    100.0 * ((explored.overlap_area_m2(&proj) + above) / total).min(1.0)
}

/// The borders Algorithm 1 sweeps between at one step: a pass ends where the union shape
/// reaches `x_lo` (leftward) or `x_hi` (rightward); ground above `y_top` counts as overlap in p.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub x_lo: f64,
    pub x_hi: f64,
    pub y_top: f64,
}

/// What the planner decided at one step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlannerOutput {
    pub dx: f64,
    pub dy: f64,
    /// p of Algorithm 1, percent (NaN when not computed, e.g. while turning).
    pub p: f64,
    pub turning: bool,
    pub flip: u64,
}

/// Algorithm 1's state.
#[derive(Clone, Debug)]
pub struct Lawnmower {
    cfg: PlannerConfig,
    flip: u64,
    /// Passes that reached their lateral border (each starts a turning phase).
    passes_ended: u64,
    turn_left: u64,
    /// The step at which the current (or last) turning phase began.
    turn_began: u64,
    step: u64,
    recent: VecDeque<(u64, [f64; 4], UnionShape)>,
    /// Shapes released from `recent`, committed [`COMMIT_BATCH`] at a time.
    pending: Vec<UnionShape>,
    explored: Explored,
    last: PlannerOutput,
}

impl Lawnmower {
    /// Algorithm 1 over an area of `width_m` × `height_m` (the explored polygon's extent).
    pub fn new(cfg: &PlannerConfig, width_m: f64, height_m: f64) -> Self {
        Lawnmower {
            cfg: cfg.clone(),
            flip: 0,
            passes_ended: 0,
            turn_left: 0,
            turn_began: 0,
            step: 0,
            recent: VecDeque::new(),
            pending: vec![],
            explored: Explored::new(width_m, height_m),
            last: PlannerOutput {
                dx: 0.0,
                dy: 0.0,
                p: f64::NAN,
                turning: false,
                flip: 0,
            },
        }
    }
    pub fn reset(&mut self) {
        self.flip = 0;
        self.passes_ended = 0;
        self.turn_left = 0;
        self.turn_began = 0;
        self.step = 0;
        self.recent.clear();
        self.pending.clear();
        self.explored.clear();
        self.last = PlannerOutput {
            dx: 0.0,
            dy: 0.0,
            p: f64::NAN,
            turning: false,
            flip: 0,
        };
    }
    /// Commits the released shapes to the explored polygon (one slab merge).
    fn flush_pending(&mut self) {
        if self.pending.is_empty() {
            return;
        }
        self.explored.commit(&self.pending);
        self.pending.clear();
    }

    pub fn explored(&self) -> &Explored {
        &self.explored
    }
    pub fn last(&self) -> PlannerOutput {
        self.last
    }
    pub fn recent_len(&self) -> usize {
        self.recent.len()
    }
    pub fn passes_ended(&self) -> u64 {
        self.passes_ended
    }
    /// Whether the current pass runs toward +x.
    pub fn rightward(&self) -> bool {
        self.flip.is_multiple_of(2)
    }
    /// Starts a new pass toward +x (`rightward`) or −x, ending any turning phase (a new cell).
    pub fn start_pass(&mut self, rightward: bool) {
        self.turn_left = 0;
        if self.rightward() != rightward {
            self.flip += 1;
        }
    }
    /// Records the union shape of a step that Algorithm 1 does not plan (a transit between
    /// cells): what the swarm sees on the way is explored all the same.
    pub fn observe(&mut self, footprints: &[FRect]) {
        self.step += 1;
        let shape = union_shape(footprints);
        if let Some(b) = shape.bbox() {
            self.release_recent(&b);
            self.recent.push_back((self.step, b, shape));
        }
    }

    /// Commits the buffered shapes that are old enough and no longer meet the current one's
    /// bounding box `b`.
    fn release_recent(&mut self, b: &[f64; 4]) {
        let min_age = self.cfg.recent_steps as u64;
        // `recent` is in step order: only its front is old enough.
        let mut i = 0;
        while i < self.recent.len() && self.step - self.recent[i].0 >= min_age {
            if boxes_meet(&self.recent[i].1, b) {
                i += 1;
            } else if let Some((_, _, poly)) = self.recent.remove(i) {
                self.pending.push(poly);
            }
        }
        if self.pending.len() >= COMMIT_BATCH {
            self.flush_pending();
        }
    }

    /// Commits every buffered shape recorded before step `step`.
    fn commit_before(&mut self, step: u64) {
        let n = self.recent.partition_point(|r| r.0 < step);
        self.pending.extend(self.recent.drain(..n).map(|(_, _, poly)| poly));
        self.flush_pending();
    }

    /// p of Algorithm 1 for the current union shape projected by `dx`: the percentage of it in
    /// the explored polygon or beyond the top border `y_top`.
    pub fn overlap_pct(&self, shape: &UnionShape, dx: f64, y_top: f64) -> f64 {
        overlap_pct_on(&self.explored, y_top, shape, dx)
    }

    /// One step of Algorithm 1 for the current footprints within `frame`. With `advance = false`
    /// (Recovery: the leader waits) the shape is recorded but the lawnmower state does not move
    /// and the step is zero.
    pub fn step(&mut self, footprints: &[FRect], advance: bool, frame: &Frame) -> PlannerOutput {
        self.step += 1;
        let shape = union_shape(footprints);
        let Some(b) = shape.bbox() else {
            self.last = PlannerOutput {
                dx: 0.0,
                dy: 0.0,
                p: f64::NAN,
                turning: self.turn_left > 0,
                flip: self.flip,
            };
            return self.last;
        };
        self.release_recent(&b);

        let dir = if self.flip.is_multiple_of(2) { 1.0 } else { -1.0 };
        let c = &self.cfg;
        let out = if !advance {
            PlannerOutput {
                dx: 0.0,
                dy: 0.0,
                p: self.last.p,
                turning: self.turn_left > 0,
                flip: self.flip,
            }
        } else if self.turn_left > 0 {
            // Turning phase: down at d_ymax, d_x pushes the part beyond the lateral border back.
            let area = shape.area_m2().max(1e-12);
            let beyond = if dir > 0.0 {
                if b[2] > frame.x_hi {
                    shape.area_within([frame.x_hi, b[1] - 1.0, b[2] + 1.0, b[3] + 1.0])
                } else {
                    0.0
                }
            } else if b[0] < frame.x_lo {
                shape.area_within([b[0] - 1.0, b[1] - 1.0, frame.x_lo, b[3] + 1.0])
            } else {
                0.0
            };
            self.turn_left -= 1;
            if self.turn_left == 0 {
                self.flip += 1;
                if self.cfg.commit_pass_after_turn {
                    self.commit_before(self.turn_began);
                }
            }
            PlannerOutput {
                dx: -dir * self.cfg.dx_max_m * (beyond / area),
                dy: -self.cfg.dy_max_m,
                p: f64::NAN,
                turning: true,
                flip: self.flip,
            }
        } else {
            let dx = dir * c.dx_max_m;
            let p = self.overlap_pct(&shape, dx, frame.y_top);
            let dy = if p < c.l_p_pct {
                c.dy_max_m * (1.0 - p / c.l_p_pct)
            } else if p > c.h_p_pct {
                -c.dy_max_m * p / 100.0
            } else {
                0.0
            };
            let at_border = if dir > 0.0 {
                b[2] >= frame.x_hi
            } else {
                b[0] <= frame.x_lo
            };
            if at_border {
                self.passes_ended += 1;
                let v = b[3] - b[1];
                self.turn_left = (c.gamma * v).floor().max(0.0) as u64;
                self.turn_began = self.step;
                if self.turn_left == 0 {
                    self.flip += 1;
                }
            }
            PlannerOutput {
                dx,
                dy,
                p,
                turning: false,
                flip: self.flip,
            }
        };
        self.recent.push_back((self.step, b, shape));
        self.last = out;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RECT: Frame = Frame {
        x_lo: 0.0,
        x_hi: 100.0,
        y_top: 100.0,
    };

    fn cfg() -> PlannerConfig {
        PlannerConfig::default()
    }

    #[test]
    fn union_shape_area_is_exact_for_overlapping_squares() {
        let r = [
            FRect::square(10.0, 10.0, 10.0),
            FRect::square(15.0, 10.0, 10.0),
            FRect::square(40.0, 40.0, 4.0),
        ];
        let u = union_shape(&r);
        assert_eq!(u.area_m2(), 150.0 + 16.0);
        assert_eq!(swarmcover::union_area::union_area_m2(&r), 166.0);
    }

    #[test]
    fn explored_area_and_overlap_are_exact() {
        let mut t = Explored::new(100.0, 100.0);
        let mut all = vec![];
        for k in 0..400 {
            let x = 5.0 + 0.2 * k as f64;
            let z = 8.0 + 3.0 * ((k as f64) * 0.05).sin();
            let r = FRect::square(x, 80.0, z);
            all.push(r);
            t.commit(&[union_shape(&[r])]);
        }
        let exact = swarmcover::union_area::union_area_m2(&all);
        assert!(
            (t.area_m2() - exact).abs() < 1e-6 * exact,
            "{} vs {exact}",
            t.area_m2()
        );
        let probe = union_shape(&[FRect::square(50.0, 76.0, 12.0)]);
        let inter = t.overlap_area_m2(&probe);
        let clipped: Vec<FRect> = all
            .iter()
            .filter_map(|r| r.intersection(&FRect::square(50.0, 76.0, 12.0)))
            .collect();
        let exact_i = swarmcover::union_area::union_area_m2(&clipped);
        assert!(
            (inter - exact_i).abs() < 1e-6 * exact_i.max(1.0),
            "{inter} vs {exact_i}"
        );
    }

    #[test]
    fn algorithm1_dy_rules() {
        let mut p = Lawnmower::new(&cfg(), 100.0, 100.0);
        let f = RECT;
        // Nothing explored, shape well inside: p = 0 < L_p → move toward the explored side at full d_ymax.
        let o = p.step(&[FRect::square(20.0, 50.0, 10.0)], true, &f);
        assert_eq!(o.p, 0.0);
        assert!((o.dy - 0.1).abs() < 1e-12 && (o.dx - 0.1).abs() < 1e-12);
        // Half the shape beyond the top border: p = 50 → within [20, 60] → dy = 0.
        let o = p.step(&[FRect::square(20.0, 100.0, 10.0)], true, &f);
        assert!((o.p - 50.0).abs() < 1e-9, "{}", o.p);
        assert_eq!(o.dy, 0.0);
        // 80 % beyond → dy = −0.1·0.8.
        let o = p.step(&[FRect::square(20.0, 103.0, 10.0)], true, &f);
        assert!((o.p - 80.0).abs() < 1e-9);
        assert!((o.dy + 0.08).abs() < 1e-12);
    }

    #[test]
    fn turning_phase_lasts_floor_gamma_v_and_flips() {
        let mut c = cfg();
        c.gamma = 2.0;
        let mut p = Lawnmower::new(&c, 100.0, 100.0);
        let f = RECT;
        let o = p.step(&[FRect::square(96.0, 50.0, 10.0)], true, &f);
        assert!(!o.turning);
        let mut n = 0;
        loop {
            let o = p.step(&[FRect::square(95.0, 50.0 - 0.1 * n as f64, 10.0)], true, &f);
            if !o.turning {
                assert!(o.dx < 0.0, "flipped to right→left");
                break;
            }
            assert!((o.dy + 0.1).abs() < 1e-12);
            n += 1;
        }
        assert_eq!(n, 20); // ⌊2·10⌋
    }

    /// A pass along y = 80 to the right border, a turn down to y = 74, then the first step of
    /// the pass back: with `commit_pass_after_turn` its p counts the pass above (the square's
    /// top 4 m over the 9.2 m of its width that the pass's committed squares reach, up to
    /// x = 99.5: 36.8 %, inside the band), without it p is 0 (every shape there is still
    /// recent) and the planner climbs.
    #[test]
    fn the_pass_above_counts_from_the_first_step_after_a_turn() {
        let first_p = |commit: bool| {
            let c = PlannerConfig { gamma: 1.0, commit_pass_after_turn: commit, ..cfg() };
            let mut p = Lawnmower::new(&c, 100.0, 100.0);
            let mut x = 10.0;
            while !p.step(&[FRect::square(x, 80.0, 10.0)], true, &RECT).turning {
                x += 0.5;
                assert!(x < 100.0, "the pass never ended");
            }
            let mut y = 80.0;
            while p.step(&[FRect::square(x, y, 10.0)], true, &RECT).turning {
                y = (y - 1.0).max(74.0);
            }
            p.step(&[FRect::square(x - 0.1, 74.0, 10.0)], true, &RECT)
        };
        let (on, off) = (first_p(true), first_p(false));
        assert!((on.p - 36.8).abs() < 1e-9 && on.dy == 0.0, "{on:?}");
        assert_eq!(off.p, 0.0);
        assert!(off.dy > 0.0, "{off:?}");
    }
}

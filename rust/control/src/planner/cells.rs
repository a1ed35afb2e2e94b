//! The leader's planner on maps: Algorithm 1 inside each cell of the boustrophedon
//! decomposition ([`super::decompose`]), cells in a tour of their adjacency graph, transits
//! between cells on shortest paths through the free space ([`super::transit`]).
//!
//! - **Sweep.** Inside a cell Algorithm 1 runs unchanged with the cell as its [`Frame`]: a pass
//!   ends where the union shape reaches the cell's lateral border (E's span on the rows the
//!   leader's footprint covers, widened by β: the obstacle's edge), and ground above the cell's
//!   top over the leader counts as overlap in p, as the map border does on the rectangle. Every cell is swept from its top
//!   down. The leader's reference is clamped to the cell.
//! - **Cell done.** At the end of a pass whose union shape reaches the cell's bottom (or whose
//!   leader stands on the cell's last row).
//! - **Tour.** From where the swarm is, the next cell is the unvisited cell adjacent to the
//!   current one with the nearest entry (its top-left or top-right corner) by path length; when
//!   none is adjacent, the nearest unvisited cell. Cells E holds but the swarm cannot reach are
//!   skipped and counted.
//! - **Transit.** The leader follows the waypoints at d_xmax per step; what the swarm sees on
//!   the way joins the explored polygon.

use swarmcover::config::PlannerConfig;
use swarmcover::geometry::Rect as FRect;

use super::decompose::Decomposition;
use super::lawnmower::{Frame, Lawnmower, PlannerOutput};
use super::transit::DistanceField;

/// A waypoint counts as reached within this distance, metres.
const WAYPOINT_TOL_M: f64 = 0.5;

#[derive(Clone, Debug, PartialEq)]
enum Phase {
    /// No cell chosen yet (episode start).
    Start,
    Transit { cell: usize, path: Vec<[f64; 2]>, next: usize, rightward: bool },
    Sweep { cell: usize },
    Done,
}

/// Counts of the map planner, for the controller's stats.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TourCounts {
    pub cells: usize,
    pub cells_done: usize,
    pub cells_unreachable: usize,
    pub transit_steps: u64,
}

/// Algorithm 1 over the cells of a map.
#[derive(Clone, Debug)]
pub struct CellPlanner {
    cfg: PlannerConfig,
    dec: Decomposition,
    lawn: Lawnmower,
    phase: Phase,
    visited: Vec<bool>,
    counts: TourCounts,
}

fn footprint_bbox(fps: &[FRect]) -> [f64; 4] {
    fps.iter().fold([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], |b, r| {
        [b[0].min(r.x0), b[1].min(r.y0), b[2].max(r.x1), b[3].max(r.y1)]
    })
}

impl CellPlanner {
    pub fn new(cfg: &PlannerConfig, dec: Decomposition, lawn: Lawnmower) -> CellPlanner {
        let n = dec.cells.len();
        CellPlanner {
            cfg: cfg.clone(),
            dec,
            lawn,
            phase: Phase::Start,
            visited: vec![false; n],
            counts: TourCounts { cells: n, ..TourCounts::default() },
        }
    }
    pub fn reset(&mut self) {
        self.lawn.reset();
        self.phase = Phase::Start;
        self.visited.fill(false);
        self.counts = TourCounts { cells: self.dec.cells.len(), ..TourCounts::default() };
    }
    pub fn lawnmower(&self) -> &Lawnmower {
        &self.lawn
    }
    pub fn decomposition(&self) -> &Decomposition {
        &self.dec
    }
    pub fn counts(&self) -> TourCounts {
        self.counts
    }

    /// y-range `[bottom, top]` of cell `c`'s rows.
    fn cell_y(&self, c: usize) -> [f64; 2] {
        let cell = &self.dec.cells[c];
        [self.dec.row_top(cell.k0 + cell.spans.len() - 1) - self.dec.delta_m, self.dec.row_top(cell.k0)]
    }
    /// Cell `c`'s span on the row holding `y` (clamped to its rows).
    fn span_at(&self, c: usize, y: f64) -> [f64; 2] {
        let cell = &self.dec.cells[c];
        let k = self.dec.row_of(y).clamp(cell.k0, cell.k0 + cell.spans.len() - 1);
        cell.spans[k - cell.k0]
    }
    /// The entry points of cell `c`: its top-left and top-right corners in E.
    fn entries(&self, c: usize) -> [[f64; 2]; 2] {
        let cell = &self.dec.cells[c];
        let s = cell.spans[0];
        let y = self.dec.row_top(cell.k0) - 0.5 * self.dec.delta_m;
        let inset = (0.5 * self.dec.delta_m).min(0.5 * (s[1] - s[0]));
        [[s[0] + inset, y], [s[1] - inset, y]]
    }

    /// Chooses the next cell from `at` (after `current`) and starts the transit to it.
    fn next_cell(&mut self, at: [f64; 2], current: Option<usize>) {
        let Some(field) = DistanceField::new(&self.dec, at) else {
            self.skip_remaining();
            return;
        };
        let adjacent: Vec<usize> = current.map_or(vec![], |c| self.dec.adjacent[c].clone());
        let mut best: Option<(bool, f64, usize, bool)> = None; // (not adjacent, length, cell, rightward)
        for c in (0..self.dec.cells.len()).filter(|&c| !self.visited[c]) {
            for (e, rightward) in self.entries(c).into_iter().zip([true, false]) {
                let l = field.distance_to(&self.dec, e);
                if !l.is_finite() {
                    continue;
                }
                let key = (!adjacent.contains(&c), l, c, rightward);
                if best.is_none_or(|b| (key.0, key.1) < (b.0, b.1)) {
                    best = Some(key);
                }
            }
        }
        let Some((_, _, cell, rightward)) = best else {
            self.skip_remaining();
            return;
        };
        let entry = self.entries(cell)[usize::from(!rightward)];
        match field.path_to(&self.dec, at, entry) {
            Some(path) => self.phase = Phase::Transit { cell, path, next: 0, rightward },
            None => self.skip_remaining(),
        }
    }

    fn skip_remaining(&mut self) {
        self.counts.cells_unreachable = self.visited.iter().filter(|v| !**v).count();
        self.phase = Phase::Done;
    }

    /// The frame of cell `c` for a union shape with bounding box `b`, the leader at `at` with
    /// footprint `own_fp`: the lateral borders are the narrowest of the cell's rows under the
    /// leader's footprint (a cell that widens below, as an L does, is swept to its full width).
    fn frame(&self, c: usize, b: &[f64; 4], at: [f64; 2], own_fp: &FRect) -> Frame {
        let cell = &self.dec.cells[c];
        let last = cell.k0 + cell.spans.len() - 1;
        let ka = self.dec.row_of(own_fp.y1).clamp(cell.k0, last);
        let kb = self.dec.row_of(own_fp.y0).clamp(cell.k0, last);
        let beta = self.dec.beta_m;
        let spans = &cell.spans[ka - cell.k0..=kb - cell.k0];
        let mut x_lo = spans.iter().map(|s| s[0]).fold(f64::NEG_INFINITY, f64::max) - beta;
        let mut x_hi = spans.iter().map(|s| s[1]).fold(f64::INFINITY, f64::min) + beta;
        // A leader held at its clamp ends the pass even if the shape is narrower than β.
        let own = self.span_at(c, at[1]);
        if at[0] >= own[1] - 0.05 {
            x_hi = x_hi.min(b[2]);
        }
        if at[0] <= own[0] + 0.05 {
            x_lo = x_lo.max(b[0]);
        }
        Frame { x_lo, x_hi, y_top: self.top_above(c, at) + beta }
    }

    /// The top of cell `c` above the leader at `at`: the highest row of the unbroken run of the
    /// cell's rows, from the leader's up, whose spans hold the leader's x (an L-shaped cell's top
    /// is lower on its wide side).
    fn top_above(&self, c: usize, at: [f64; 2]) -> f64 {
        let cell = &self.dec.cells[c];
        let last = cell.k0 + cell.spans.len() - 1;
        let mut k = self.dec.row_of(at[1]).clamp(cell.k0, last);
        let x = at[0].clamp(cell.spans[k - cell.k0][0], cell.spans[k - cell.k0][1]);
        while k > cell.k0 {
            let s = cell.spans[k - 1 - cell.k0];
            if x < s[0] || x > s[1] {
                break;
            }
            k -= 1;
        }
        self.dec.row_top(k)
    }

    /// One planner step for the leader at `at` and the current footprints.
    pub fn step(&mut self, at: [f64; 2], footprints: &[FRect], advance: bool) -> PlannerOutput {
        if self.phase == Phase::Start {
            self.next_cell(at, None);
        }
        if let Phase::Transit { .. } = self.phase {
            if let Some(out) = self.transit_step(at, footprints, advance) {
                return out;
            }
        }
        let Phase::Sweep { cell } = self.phase else {
            self.lawn.observe(footprints);
            return self.idle(f64::NAN);
        };
        let b = footprint_bbox(footprints);
        let frame = self.frame(cell, &b, at, &footprints[0]);
        let ended = self.lawn.passes_ended();
        let out = self.lawn.step(footprints, advance, &frame);
        let [y_bot, _] = self.cell_y(cell);
        let at_bottom = b[1] <= y_bot - self.dec.beta_m + 1e-9 || at[1] <= y_bot + 0.5 * self.dec.delta_m;
        if self.lawn.passes_ended() > ended && at_bottom {
            self.visited[cell] = true;
            self.counts.cells_done += 1;
            self.next_cell(at, Some(cell));
        }
        out
    }

    fn idle(&self, p: f64) -> PlannerOutput {
        PlannerOutput { dx: 0.0, dy: 0.0, p, turning: false, flip: self.lawn.last().flip }
    }

    /// A transit step; None when the entry is reached (the sweep starts this step).
    fn transit_step(&mut self, at: [f64; 2], footprints: &[FRect], advance: bool) -> Option<PlannerOutput> {
        let Phase::Transit { cell, path, next, rightward } = &mut self.phase else { return None };
        let dist = |p: [f64; 2]| ((p[0] - at[0]).powi(2) + (p[1] - at[1]).powi(2)).sqrt();
        while *next + 1 < path.len() && dist(path[*next]) < WAYPOINT_TOL_M {
            *next += 1;
        }
        let target = path[*next];
        if *next + 1 == path.len() && dist(target) < WAYPOINT_TOL_M {
            let (c, r) = (*cell, *rightward);
            self.lawn.start_pass(r);
            self.phase = Phase::Sweep { cell: c };
            return None;
        }
        self.lawn.observe(footprints);
        if !advance {
            return Some(self.idle(f64::NAN));
        }
        self.counts.transit_steps += 1;
        let l = dist(target).max(1e-12);
        let v = self.cfg.dx_max_m;
        Some(PlannerOutput {
            dx: v * (target[0] - at[0]) / l,
            dy: v * (target[1] - at[1]) / l,
            p: f64::NAN,
            turning: false,
            flip: self.lawn.last().flip,
        })
    }

    /// The reference X̄(t + k), k = 1…n_p, for the leader at `at` after step output `po`: the
    /// step extrapolated and clamped to the cell while sweeping; along the path, not beyond the
    /// waypoint, in transit.
    pub fn reference(&self, at: [f64; 2], po: &PlannerOutput, n_p: usize) -> Vec<[f64; 2]> {
        match &self.phase {
            Phase::Sweep { cell } => {
                let [y_bot, y_top] = self.cell_y(*cell);
                (1..=n_p)
                    .map(|k| {
                        let y = (at[1] + k as f64 * po.dy).clamp(y_bot, y_top);
                        let s = self.span_at(*cell, y);
                        [(at[0] + k as f64 * po.dx).clamp(s[0], s[1]), y]
                    })
                    .collect()
            }
            Phase::Transit { path, next, .. } => {
                let t = path[*next];
                let l = ((t[0] - at[0]).powi(2) + (t[1] - at[1]).powi(2)).sqrt();
                let v = (po.dx * po.dx + po.dy * po.dy).sqrt();
                (1..=n_p)
                    .map(|k| {
                        let s = if l > 0.0 { (k as f64 * v).min(l) / l } else { 0.0 };
                        [at[0] + s * (t[0] - at[0]), at[1] + s * (t[1] - at[1])]
                    })
                    .collect()
            }
            Phase::Start | Phase::Done => vec![at; n_p],
        }
    }
}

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
//!   leader stands on the cell's last row), or at the end of the cell's
//!   [`max_passes`]-th pass: in a cell lower than the union shape the turn's descent and p's
//!   climb back can alternate for good, the swarm flipping between the cell's lateral borders
//!   without its bottom ever counting (ground it leaves is the clean-up's).
//! - **Tour.** From where the swarm is, the next cell is the unvisited cell adjacent to the
//!   current one with the nearest entry (its top-left or top-right corner) by path length; when
//!   none is adjacent, the nearest unvisited cell. Cells E holds but the swarm cannot reach are
//!   skipped and counted.
//! - **Transit.** The leader follows the waypoints at d_xmax per step; what the swarm sees on
//!   the way joins the explored polygon.
//! - **Clean-up.** After the tour, the leader flies to the engine's frontier target (the
//!   nearest unfinished ground, [`swarmcover::frontier`]) one goal after the other, until the
//!   episode ends, no open ground is left or [`MAX_CLEANUP_GOALS`]. A goal that repeats (ground
//!   the free space cannot finish) or that E cannot reach is given up, and the next goal is
//!   the nearest open block not given up ([`super::Planner::cleanup_goal`]).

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
    /// To the entry of `cell` (None: to a clean-up goal).
    Transit { cell: Option<usize>, path: Vec<[f64; 2]>, next: usize, rightward: bool },
    /// `passes0`: the lawnmower's ended passes when the sweep began.
    Sweep { cell: usize, passes0: u64 },
    /// Every cell swept or skipped: waiting for a clean-up goal.
    Done,
}

/// Clean-up goals at most per episode, after the tour.
pub const MAX_CLEANUP_GOALS: u64 = 500;
/// A clean-up goal this close to the previous one (metres) ends the clean-up: the swarm cannot
/// finish that ground from the free space.
const CLEANUP_REPEAT_M: f64 = 1.0;

/// Counts of the map planner, for the controller's stats.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TourCounts {
    pub cells: usize,
    pub cells_done: usize,
    pub cells_unreachable: usize,
    pub transit_steps: u64,
    /// Clean-up goals (frontier targets) visited after the tour.
    pub cleanup_goals: u64,
    /// Clean-up goals given up: a goal that repeated the last one (ground the swarm could not
    /// finish from where E let it fly) or that E cannot reach.
    pub cleanup_skipped: u64,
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
    last_goal: Option<[f64; 2]>,
    /// The clean-up goals given up, in order ([`Self::given_up`]).
    given_up: Vec<[f64; 2]>,
    cleanup_over: bool,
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
            last_goal: None,
            given_up: vec![],
            cleanup_over: false,
        }
    }
    pub fn reset(&mut self) {
        self.lawn.reset();
        self.phase = Phase::Start;
        self.visited.fill(false);
        self.counts = TourCounts { cells: self.dec.cells.len(), ..TourCounts::default() };
        self.last_goal = None;
        self.given_up.clear();
        self.cleanup_over = false;
    }

    /// Whether the next step wants a clean-up goal: the tour is over and ground is left.
    pub fn wants_goal(&self) -> bool {
        self.phase == Phase::Done && !self.cleanup_over && self.counts.cleanup_goals < MAX_CLEANUP_GOALS
    }

    /// Starts the transit to clean-up goal `goal` (the nearest unfinished ground); a goal that
    /// repeats the last one, or that E cannot reach, is given up ([`Self::given_up`]: the
    /// caller skips its ground and offers the next), and after [`MAX_CLEANUP_GOALS`] given up
    /// the clean-up ends.
    fn start_cleanup(&mut self, at: [f64; 2], goal: [f64; 2]) {
        let repeat = self.last_goal.is_some_and(|g| (g[0] - goal[0]).hypot(g[1] - goal[1]) < CLEANUP_REPEAT_M);
        self.last_goal = Some(goal);
        let path = if repeat { None } else { DistanceField::new(&self.dec, at).and_then(|f| f.path_to(&self.dec, at, goal)) };
        match path {
            Some(path) => {
                self.counts.cleanup_goals += 1;
                self.phase = Phase::Transit { cell: None, path, next: 0, rightward: true };
            }
            None => {
                self.given_up.push(goal);
                self.cleanup_over = self.given_up.len() as u64 >= MAX_CLEANUP_GOALS;
            }
        }
    }

    /// The clean-up goals given up so far (at most [`MAX_CLEANUP_GOALS`]).
    pub fn given_up(&self) -> &[[f64; 2]] {
        &self.given_up
    }
    pub fn lawnmower(&self) -> &Lawnmower {
        &self.lawn
    }
    pub fn decomposition(&self) -> &Decomposition {
        &self.dec
    }
    pub fn counts(&self) -> TourCounts {
        TourCounts { cleanup_skipped: self.given_up.len() as u64, ..self.counts }
    }

    /// The most passes a sweep of cell `c` flies: two plus its height over the narrowest pass
    /// spacing Algorithm 1 allows, (1 − H_p)·2β (p ≤ H_p of a union shape at least one
    /// footprint at z_min high). Far above what a sweep needs (a 100 m cell: 39 against ~8).
    fn max_passes(&self, c: usize) -> u64 {
        let [y_bot, y_top] = self.cell_y(c);
        let spacing_m = ((1.0 - self.cfg.h_p_pct / 100.0) * 2.0 * self.dec.beta_m).max(1e-3);
        2 + ((y_top - y_bot) / spacing_m).ceil().max(0.0) as u64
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
            Some(path) => self.phase = Phase::Transit { cell: Some(cell), path, next: 0, rightward },
            None => self.skip_remaining(),
        }
    }

    fn skip_remaining(&mut self) {
        self.counts.cells_unreachable = self.visited.iter().filter(|v| !**v).count();
        self.phase = Phase::Done;
    }

    /// The rows `[ka, kb]` of cell `c` around the leader at `at`: from the leader's row, the
    /// unbroken run up to `y_up` and down to `y_down` whose spans hold the leader's x (on an
    /// L-shaped cell's wide side the narrow rows above do not count).
    fn rows_around(&self, c: usize, at: [f64; 2], y_up: f64, y_down: f64) -> (usize, usize) {
        let cell = &self.dec.cells[c];
        let last = cell.k0 + cell.spans.len() - 1;
        let k = self.dec.row_of(at[1]).clamp(cell.k0, last);
        let x = at[0].clamp(cell.spans[k - cell.k0][0], cell.spans[k - cell.k0][1]);
        let holds = |k: usize| {
            let s = cell.spans[k - cell.k0];
            x >= s[0] && x <= s[1]
        };
        let (top, bottom) = (self.dec.row_of(y_up).max(cell.k0), self.dec.row_of(y_down).min(last));
        let mut ka = k;
        while ka > top && holds(ka - 1) {
            ka -= 1;
        }
        let mut kb = k;
        while kb < bottom && holds(kb + 1) {
            kb += 1;
        }
        (ka, kb)
    }

    /// The frame of cell `c` for a union shape with bounding box `b`, the leader at `at` with
    /// footprint `own_fp`: the lateral borders are the narrowest of the cell's rows under the
    /// leader's footprint ([`Self::rows_around`]); the top is the cell's top above the leader.
    fn frame(&self, c: usize, b: &[f64; 4], at: [f64; 2], own_fp: &FRect) -> Frame {
        let cell = &self.dec.cells[c];
        let (ka, kb) = self.rows_around(c, at, own_fp.y1, own_fp.y0);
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

    /// The top of cell `c` above the leader at `at`, metres (see [`Self::rows_around`]).
    fn top_above(&self, c: usize, at: [f64; 2]) -> f64 {
        let (ka, _) = self.rows_around(c, at, f64::INFINITY, at[1]);
        self.dec.row_top(ka)
    }

    /// One planner step for the leader at `at` and the current footprints; `goal` is the
    /// clean-up goal when [`Self::wants_goal`] asked for one.
    pub fn step(&mut self, at: [f64; 2], footprints: &[FRect], advance: bool, goal: Option<[f64; 2]>) -> PlannerOutput {
        if self.phase == Phase::Start {
            self.next_cell(at, None);
        }
        if self.wants_goal() {
            match goal {
                Some(g) => self.start_cleanup(at, g),
                None => self.cleanup_over = true,
            }
        }
        if let Phase::Transit { .. } = self.phase {
            if let Some(out) = self.transit_step(at, footprints, advance) {
                return out;
            }
        }
        let Phase::Sweep { cell, passes0 } = self.phase else {
            self.lawn.observe(footprints);
            return self.idle(f64::NAN);
        };
        let b = footprint_bbox(footprints);
        let frame = self.frame(cell, &b, at, &footprints[0]);
        let ended = self.lawn.passes_ended();
        let out = self.lawn.step(footprints, advance, &frame);
        let [y_bot, _] = self.cell_y(cell);
        let at_bottom = b[1] <= y_bot - self.dec.beta_m + 1e-9 || at[1] <= y_bot + 0.5 * self.dec.delta_m;
        let passes = self.lawn.passes_ended();
        if passes > ended && (at_bottom || passes - passes0 >= self.max_passes(cell)) {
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
            let Some(c) = c else {
                // A clean-up goal reached: the next step asks for the next one.
                self.phase = Phase::Done;
                self.lawn.observe(footprints);
                return Some(self.idle(f64::NAN));
            };
            self.lawn.start_pass(r);
            self.phase = Phase::Sweep { cell: c, passes0: self.lawn.passes_ended() };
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

    /// The cell being swept as the room of a line abreast `length_m` long; None outside a sweep
    /// and when the cell is lower than the line (it would fold onto the leader's row).
    pub fn line_room(&self, length_m: f64) -> Option<super::LineRoom> {
        let Phase::Sweep { cell, .. } = self.phase else { return None };
        let c = &self.dec.cells[cell];
        let [y_bot, y_top] = self.cell_y(cell);
        let delta = self.dec.delta_m;
        let y_top = y_top - 0.5 * delta;
        if length_m > y_top - y_bot {
            return None;
        }
        let rows = c.spans.iter().enumerate().map(|(i, s)| (self.dec.row_top(c.k0 + i) - delta, *s)).collect();
        Some(super::LineRoom { y_bot, y_top, rows })
    }

    /// The reference X̄(t + k), k = 1…n_p, for the leader at `at` after step output `po`: the
    /// step extrapolated and clamped to the cell while sweeping; along the path, not beyond the
    /// waypoint, in transit.
    pub fn reference(&self, at: [f64; 2], po: &PlannerOutput, n_p: usize) -> Vec<[f64; 2]> {
        match &self.phase {
            Phase::Sweep { cell, .. } => {
                let y_bot = self.cell_y(*cell)[0];
                let y_top = self.top_above(*cell, at) - 0.5 * self.dec.delta_m;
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

#[cfg(test)]
mod tests {
    use super::super::decompose::Obstacles;
    use super::*;
    use swarmcover::map::Ring;

    fn l_field() -> CellPlanner {
        let outline = Ring::new(vec![[0.0, 0.0], [120.0, 0.0], [120.0, 40.0], [60.0, 40.0], [60.0, 100.0], [0.0, 100.0]]);
        let obs = Obstacles { outline, zones: vec![], beta_m: 3.0 };
        let cfg = PlannerConfig::default();
        let dec = Decomposition::new(&obs, 100.0, 0.5);
        CellPlanner::new(&cfg, dec, Lawnmower::new(&cfg, 120.0, 100.0))
    }

    #[test]
    fn a_sweep_that_never_reaches_its_cell_bottom_ends_after_max_passes() {
        // One 40 × 30 m cell; the swarm's shape is held at one height (as when the turn's
        // descent and p's climb back cancel), so the bottom never counts.
        let outline = Ring::new(vec![[0.0, 0.0], [40.0, 0.0], [40.0, 30.0], [0.0, 30.0]]);
        let cfg = PlannerConfig::default();
        let dec = Decomposition::new(&Obstacles { outline, zones: vec![], beta_m: 3.0 }, 30.0, 0.5);
        let mut p = CellPlanner::new(&cfg, dec, Lawnmower::new(&cfg, 40.0, 30.0));
        let cap = p.max_passes(0);
        let [y_bot, y_top] = p.cell_y(0);
        assert_eq!(cap, 2 + ((y_top - y_bot) / (0.4 * 6.0)).ceil() as u64, "{cap}");
        let mut x = 5.0;
        let (mut steps, y) = (0, 20.0);
        p.phase = Phase::Sweep { cell: 0, passes0: 0 };
        while matches!(p.phase, Phase::Sweep { .. }) && steps < 200_000 {
            let po = p.step([x, y], &[FRect::square(x, y, 8.0)], true, None);
            x = (x + po.dx).clamp(0.0, 40.0);
            steps += 1;
        }
        assert!(!matches!(p.phase, Phase::Sweep { .. }), "still sweeping after {steps} steps");
        assert_eq!(p.counts().cells_done, 1);
        assert_eq!(p.lawnmower().passes_ended(), cap);
    }

    #[test]
    fn an_l_shaped_cell_is_swept_to_its_full_width_below_the_corner() {
        let p = l_field();
        assert_eq!(p.dec.cells.len(), 1);
        let fp = FRect::square(90.0, 25.0, 10.0);
        let f = p.frame(0, &[85.0, 20.0, 95.0, 30.0], [90.0, 25.0], &fp);
        assert_eq!((f.x_lo, f.x_hi), (0.0, 120.0));
        assert!((f.y_top - 40.0).abs() < 0.6, "{f:?}");
        // Near the corner the footprint reaches above the wide part's top: still the full width.
        let fp = FRect::square(85.0, 32.0, 14.0);
        let f = p.frame(0, &[78.0, 25.0, 92.0, 39.0], [85.0, 32.0], &fp);
        assert_eq!((f.x_lo, f.x_hi), (0.0, 120.0));
        let fp = FRect::square(30.0, 70.0, 10.0);
        let f = p.frame(0, &[25.0, 65.0, 35.0, 75.0], [30.0, 70.0], &fp);
        assert_eq!((f.x_lo, f.x_hi), (0.0, 60.0));
        assert!((f.y_top - 100.0).abs() < 0.6, "{f:?}");
        // The reference in the wide part is clamped to the wide span, not the narrow one.
        let po = PlannerOutput { dx: 0.1, dy: 0.1, p: 0.0, turning: false, flip: 0 };
        let mut q = p.clone();
        q.phase = Phase::Sweep { cell: 0, passes0: 0 };
        let r = q.reference([116.9, 25.0], &po, 5);
        assert!(r.iter().all(|x| x[0] <= 117.0 && x[0] > 116.9), "{r:?}");
    }
}

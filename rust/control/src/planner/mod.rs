//! The leader's planner: the paper's adaptive lawnmower (Algorithm 1) on the rectangle, and on
//! maps inside the cells of a boustrophedon decomposition of the free space.
//!
//! | file | what |
//! |---|---|
//! | [`lawnmower`] | Algorithm 1: union shape, explored polygon, p, d_x/d_y, turning, flip, in a [`Frame`] |
//! | [`slabs`] | exact unions of axis-aligned rectangles as vertical slabs (the union shape's and explored polygon's areas) |
//! | [`decompose`] | free space E eroded by β on rows, boustrophedon cells and their adjacency |
//! | [`transit`] | shortest paths through E (Dijkstra on δ nodes, string pulling) |
//! | [`cells`] | the tour over the cells, transits, Algorithm 1 per cell |
//! | [`altitude`] | which buildings are overflown and the roof altitude floor |
//!
//! The paper's plain rectangle keeps the original planner, step for step: one frame (the
//! area), the reference clamped to the area. Every other map gets a [`CellPlanner`].

pub mod altitude;
pub mod cells;
pub mod decompose;
pub mod lawnmower;
pub mod slabs;
pub mod transit;

pub use cells::{CellPlanner, TourCounts};
pub use lawnmower::{overlap_pct_on, union_shape, Explored, Frame, Lawnmower, PlannerOutput, UnionShape, COMMIT_BATCH};

use swarmcover::geometry::Rect as FRect;
use swarmcover::map::Map;
use swarmcover::{ScenarioConfig, World};

use crate::error::ControlError;
use decompose::{Decomposition, Obstacles};

/// Most rows × columns of the decomposition and transit grid; δ grows to stay below.
pub const MAX_PLAN_NODES: f64 = 2.0e6;
/// Finest row height δ of the decomposition, metres.
pub const MIN_ROW_M: f64 = 0.5;

/// The erosion β of the leader's free space: half a footprint at z_min (one footprint fits
/// across the free space) and at least R_safe, metres.
pub fn erosion_m(cfg: &ScenarioConfig) -> f64 {
    let tan_half = (0.5 * cfg.drones.fov_deg.to_radians()).tan();
    (cfg.drones.z_min_m * tan_half).max(cfg.drones.r_safe_m)
}

/// Row height δ for an extent: [`MIN_ROW_M`], coarser where the grid would exceed [`MAX_PLAN_NODES`].
pub fn row_height_m(width_m: f64, height_m: f64) -> f64 {
    MIN_ROW_M.max((width_m * height_m / MAX_PLAN_NODES).sqrt())
}

/// The planner of one map.
#[derive(Clone, Debug)]
pub enum Planner {
    /// The plain rectangle: Algorithm 1 in the area's frame (the paper).
    Rect { lawn: Lawnmower, bounds: FRect },
    /// Any other map: Algorithm 1 per cell.
    /// `follow`: the followers' free space ([`crate::detour`]).
    Cells { plan: Box<CellPlanner>, map: Box<Map>, follow: Option<std::sync::Arc<crate::detour::FollowerSpace>> },
}

impl Planner {
    /// The planner for `map` under `cfg`; a map whose free space holds no footprint at z_min is
    /// [`ControlError::Plan`].
    pub fn new(cfg: &ScenarioConfig, map: &Map) -> Result<Planner, ControlError> {
        let bounds = map.bounds();
        let lawn = Lawnmower::new(&cfg.planner, bounds.x1, bounds.y1);
        if map.plain {
            return Ok(Planner::Rect { lawn, bounds });
        }
        let beta = erosion_m(cfg);
        let z_max = cfg.drones.z_max_m;
        let obs = Obstacles::of_map(map, beta, |h| altitude::overflown(h, z_max));
        let dec = Decomposition::new(&obs, bounds.y1, row_height_m(bounds.x1, bounds.y1));
        if dec.cells.is_empty() {
            return Err(ControlError::Plan(format!(
                "no cover: the free space is nowhere wide enough for the leader's footprint at z_min (needs {:.2} m clear of the outline and every no-fly zone)",
                2.0 * beta
            )));
        }
        let follow = crate::detour::FollowerSpace::of_map(map, cfg.drones.r_safe_m, |h| altitude::overflown(h, z_max)).map(std::sync::Arc::new);
        Ok(Planner::Cells { plan: Box::new(CellPlanner::new(&cfg.planner, dec, lawn)), map: Box::new(map.clone()), follow })
    }

    /// The followers' free space ([`crate::detour`]; None on the rectangle).
    pub fn follower_space(&self) -> Option<std::sync::Arc<crate::detour::FollowerSpace>> {
        match self {
            Planner::Rect { .. } => None,
            Planner::Cells { follow, .. } => follow.clone(),
        }
    }

    /// Whether this planner was built for `map`.
    pub fn is_for(&self, map: &Map) -> bool {
        match self {
            Planner::Rect { .. } => map.plain,
            Planner::Cells { map: m, .. } => **m == *map,
        }
    }

    pub fn reset(&mut self) {
        match self {
            Planner::Rect { lawn, .. } => lawn.reset(),
            Planner::Cells { plan, .. } => plan.reset(),
        }
    }

    pub fn lawnmower(&self) -> &Lawnmower {
        match self {
            Planner::Rect { lawn, .. } => lawn,
            Planner::Cells { plan, .. } => plan.lawnmower(),
        }
    }
    pub fn explored(&self) -> &Explored {
        self.lawnmower().explored()
    }
    /// The map planner's tour counts (zero on the rectangle).
    pub fn tour(&self) -> TourCounts {
        match self {
            Planner::Rect { .. } => TourCounts::default(),
            Planner::Cells { plan, .. } => plan.counts(),
        }
    }

    /// The clean-up goal of the next step for the leader (world index `leader`, measured at
    /// `at`), None when the planner wants none (on the rectangle, before the map planner's tour
    /// is over) or no open ground is left: the leader's frontier target, unless it lies in the
    /// frontier block of a goal the planner gave up (it repeated, or lay out of the free space's
    /// reach; [`CellPlanner::given_up`]), then the nearest open block not given up.
    pub fn cleanup_goal(&self, world: &World, at: [f64; 2], leader: usize) -> Option<[f64; 2]> {
        let Planner::Cells { plan, .. } = self else { return None };
        if !plan.wants_goal() {
            return None;
        }
        let blocks = world.raster().blocks();
        let skip: Vec<usize> = plan.given_up().iter().map(|&g| blocks.block_at(g)).collect();
        let target = world.frontier_targets()[leader]?;
        if !skip.contains(&blocks.block_at(target)) {
            return Some(target);
        }
        swarmcover::frontier::nearest_open_target(world.raster(), at, &skip)
    }

    /// One step for the leader at `at` and the current footprints (`advance = false`:
    /// Recovery); `goal`: the clean-up goal ([`Self::cleanup_goal`]).
    pub fn step(&mut self, at: [f64; 2], footprints: &[FRect], advance: bool, goal: Option<[f64; 2]>) -> PlannerOutput {
        match self {
            Planner::Rect { lawn, bounds } => {
                let frame = Frame { x_lo: 0.0, x_hi: bounds.x1, y_top: bounds.y1 };
                lawn.step(footprints, advance, &frame)
            }
            Planner::Cells { plan, .. } => plan.step(at, footprints, advance, goal),
        }
    }

    /// Where a line abreast (`nmpc.line_abreast_rho`) `length_m` long may hang below the leader
    /// this step: the area on the rectangle (a longer line folds at its bottom); on a map the
    /// cell being swept, if the line fits in it (None in transit, in clean-up and in a lower
    /// cell, where the followers keep the paper's ring).
    pub fn line_room(&self, length_m: f64) -> Option<LineRoom> {
        match self {
            Planner::Rect { bounds: b, .. } => Some(LineRoom { y_bot: b.y0, y_top: b.y1, rows: vec![(b.y0, [b.x0, b.x1])] }),
            Planner::Cells { plan, .. } => plan.line_room(length_m),
        }
    }

    /// The reference X̄(t + k), k = 1…n_p: on the rectangle the step extrapolated and clamped
    /// to the area.
    pub fn reference(&self, at: [f64; 2], po: &PlannerOutput, n_p: usize) -> Vec<[f64; 2]> {
        match self {
            Planner::Rect { bounds: b, .. } => (1..=n_p)
                .map(|k| [(at[0] + k as f64 * po.dx).clamp(b.x0, b.x1), (at[1] + k as f64 * po.dy).clamp(b.y0, b.y1)])
                .collect(),
            Planner::Cells { plan, .. } => plan.reference(at, po, n_p),
        }
    }
}

/// The room of a line abreast: the rows of the area or cell being swept, metres.
#[derive(Clone, Debug, PartialEq)]
pub struct LineRoom {
    /// The lowest and highest y a drone's centre may take.
    pub y_bot: f64,
    pub y_top: f64,
    /// (bottom y, [x_lo, x_hi]) of each row, from the top row down.
    pub rows: Vec<(f64, [f64; 2])>,
}

impl LineRoom {
    /// `x` clamped to the span of the row holding `y` (the lowest row below all rows).
    pub fn clamp_x(&self, x: f64, y: f64) -> f64 {
        let row = self.rows.iter().find(|r| y >= r.0).or(self.rows.last());
        row.map_or(x, |r| x.clamp(r.1[0], r.1[1]))
    }
}

#[cfg(test)]
mod line_room_tests {
    use super::LineRoom;

    #[test]
    fn clamp_x_takes_the_span_of_the_row_holding_y() {
        // Two rows: y ∈ [50, 100] spans x ∈ [0, 40], below it x ∈ [10, 100].
        let room = LineRoom { y_bot: 0.0, y_top: 100.0, rows: vec![(50.0, [0.0, 40.0]), (0.0, [10.0, 100.0])] };
        assert_eq!(room.clamp_x(60.0, 70.0), 40.0);
        assert_eq!(room.clamp_x(5.0, 20.0), 10.0);
        assert_eq!(room.clamp_x(60.0, 20.0), 60.0);
        // Below every row: the lowest row's span.
        assert_eq!(room.clamp_x(5.0, -3.0), 10.0);
    }
}

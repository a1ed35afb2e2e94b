//! The planner on maps: cells around no-fly zones, the plan errors, the tile limit.

use swarmcover::{ScenarioConfig, World};
use swarmcover_control::planner::Planner;
use swarmcover_control::{ControlError, ReferenceController, Variant};

fn cfg(toml: &str) -> ScenarioConfig {
    ScenarioConfig::from_toml_str(toml).unwrap()
}

const SMALL_MAP: &str = "n_drones = 3\nmax_cycles = 12000\n[area]\nwidth_m = 60.0\nheight_m = 40.0\n\
    [[no_fly]]\npolygon = [[25, 12], [35, 12], [35, 26], [25, 26]]\n";

#[test]
fn a_zone_splits_the_area_into_cells_that_are_all_swept() {
    let c = cfg(SMALL_MAP);
    let mut world = World::new(c.clone()).unwrap();
    world.reset(Some(0));
    let mut ctl = ReferenceController::new(&c, Variant::BandwidthAware).unwrap();
    let terminated = loop {
        let a = ctl.act(&world).unwrap();
        let info = world.step(&a).unwrap();
        if info.terminated || info.truncated {
            break info.terminated;
        }
    };
    let s = ctl.stats();
    let m = world.metrics();
    // The coverage target ends the episode, at the latest in the last cell.
    assert!(terminated, "truncated at {} steps", m.steps);
    assert_eq!(s.plan_cells, 4, "above, left, right, below the zone");
    assert!(s.plan_cells_done >= 3 && s.plan_cells_unreachable == 0 && s.fallbacks == 0, "{s:?}");
    assert!(s.transit_steps > 0);
    assert!(m.coverage >= 0.97, "coverage {}", m.coverage);
    assert_eq!(m.geofence_hits, 0);
}

#[test]
fn free_space_narrower_than_a_footprint_is_a_plan_error() {
    // A 4 m strip beside a zone: half a footprint at z_min = 6 m is 3.46 m, so no leader fits.
    let c = cfg("n_drones = 1\n[area]\nwidth_m = 60.0\nheight_m = 40.0\n[drones]\nstart_xy_m = [2.0, 38.0]\n\
        [[no_fly]]\npolygon = [[4, 0], [60, 0], [60, 40], [4, 40]]\n");
    let err = ReferenceController::new(&c, Variant::BandwidthAware).unwrap_err();
    match err {
        ControlError::Plan(msg) => assert!(msg.contains("no cover") && msg.contains("6.93"), "{msg}"),
        e => panic!("expected a plan error, got {e:?}"),
    }
}

#[test]
fn a_huge_rectangle_plans_without_a_grid_sized_from_the_area() {
    // A config the engine accepts (coarse cells): the rectangle's planner stores only what was
    // explored, so nothing is allocated from the 1e5 m extent.
    let c = cfg("n_drones = 1\n[area]\nwidth_m = 1.0e5\nheight_m = 1.0e5\n[coverage]\ncell_m = 100.0\nmap_cell_m = 100.0\n\
        [bandwidth]\ncell_m = 1000.0\n[observation]\nfrontier_cell_m = 100.0\n");
    c.validate().unwrap();
    let mut ctl = ReferenceController::new(&c, Variant::BandwidthAware).unwrap();
    let mut w = swarmcover::World::new(c.clone()).unwrap();
    w.reset(Some(0));
    for _ in 0..3 {
        let a = ctl.act(&w).unwrap();
        assert!(a.iter().flatten().all(|v| v.is_finite()));
        w.step(&a).unwrap();
    }
}

#[test]
fn the_paper_rectangle_keeps_the_original_planner() {
    let c = ScenarioConfig::default();
    let p = Planner::new(&c, &swarmcover::map::Map::from_config(&c)).unwrap();
    assert!(matches!(p, Planner::Rect { .. }));
}

/// One whole `corridor` mission of `n` drones from `seed` (the f64 path, as
/// `controller.step(engine)` flies it): (whether every drone got past the second wall, whose
/// east face is at x = 108 m, coverage, steps with an unsafe pair, geofence hits).
fn corridor_mission(n: usize, seed: u64) -> (bool, f64, u32, u64) {
    let path = format!("{}/../../pettingzoo_env/swarmcover/scenarios/corridor.toml", env!("CARGO_MANIFEST_DIR"));
    let c = ScenarioConfig {
        n_drones: n,
        max_cycles: 40_000,
        ..ScenarioConfig::from_toml_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    };
    let mut world = World::new(c.clone()).unwrap();
    world.reset(Some(seed));
    let mut ctl = ReferenceController::new(&c, Variant::BandwidthAware).unwrap();
    let mut unsafe_steps = 0;
    let mut crossed = vec![false; n];
    loop {
        let a = ctl.act(&world).unwrap();
        let info = world.step(&a).unwrap();
        unsafe_steps += (info.unsafe_pairs > 0) as u32;
        let done = info.terminated || info.truncated;
        for (k, s) in world.states().iter().enumerate() {
            crossed[k] |= s[0] > 110.0;
        }
        if done {
            break;
        }
    }
    let m = world.metrics();
    (crossed.iter().all(|&c| c), m.coverage, unsafe_steps, m.geofence_hits)
}

/// `corridor` with six and with ten drones, seed 0, the whole mission: in Recovery the
/// followers reach formation targets behind a wall through its 8 m passage (`detour`) and
/// queue through it, each pulled only by the follower nearest to it among those ahead of it
/// along the free space (`swarm::nearest_ahead`), so the swarm crosses both walls, back and forth, and
/// covers the map. Before the detours six drones pressed against the first wall for good
/// (48.9 %); before the queue, front and back of the swarm held each other at the passage
/// (70.8 % on the bench's float32 trajectory); with pulls only towards chain neighbours ahead,
/// ten drones jammed at the first passage's mouth (49.98 %).
#[test]
fn six_and_ten_drones_cover_the_corridor() {
    for n in [6, 10] {
        let (crossed, coverage, unsafe_steps, hits) = corridor_mission(n, 0);
        assert!(crossed, "N = {n}: not every drone got past the second wall");
        assert!(coverage >= 0.99, "N = {n}: coverage {coverage}");
        assert_eq!((unsafe_steps, hits), (0, 0), "N = {n}");
    }
}

/// The seeds on which six drones jammed at a passage before the queue followed the nearest
/// follower ahead (98.9 %, 67.6 % and 98.5 % at the 4000 s cap on seeds 1, 3 and 4).
#[test]
fn six_drones_cover_the_corridor_from_other_seeds() {
    for seed in 1..=4 {
        let (crossed, coverage, unsafe_steps, hits) = corridor_mission(6, seed);
        assert!(crossed && coverage >= 0.99, "seed {seed}: coverage {coverage}");
        assert_eq!((unsafe_steps, hits), (0, 0), "seed {seed}");
    }
}

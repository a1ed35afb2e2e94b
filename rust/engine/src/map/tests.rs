//! Map tests: the raster against the exact polygon oracle, validation errors naming their
//! fields, procedural layouts, and the frontier on maps.

use super::*;
use crate::config::{AreaKind, NoFlyConfig, ScenarioConfig};
use crate::coverage::CoverageRaster;
use crate::error::Error;
use crate::geometry::Area;
use crate::world::World;
use proptest::prelude::*;

fn square(x0: f64, y0: f64, s: f64) -> Vec<[f64; 2]> {
    vec![[x0, y0], [x0 + s, y0], [x0 + s, y0 + s], [x0, y0 + s]]
}

/// A star-shaped (so simple) outline around (50, 50) from sorted angles and radii.
fn star(radii: &[f64], jitter: &[f64]) -> Vec<[f64; 2]> {
    let n = radii.len();
    (0..n)
        .map(|k| {
            let t = (k as f64 + 0.8 * jitter[k]) * std::f64::consts::TAU / n as f64;
            [50.0 + radii[k] * t.cos(), 50.0 + radii[k] * t.sin()]
        })
        .collect()
}

fn polygon_cfg(outline: Vec<[f64; 2]>) -> ScenarioConfig {
    let mut c = ScenarioConfig::default();
    c.area.kind = AreaKind::Polygon;
    c.area.outline = outline;
    c.drones.start_xy_m = Some([50.0, 50.0]);
    c
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    /// On random polygons with a hole, an island in it and a no-fly zone, the raster's covered
    /// area stays within 0.5 % of the exact area of the footprints' union on coverable ground.
    #[test]
    fn raster_matches_the_exact_polygon_oracle(
        radii in prop::collection::vec(32.0f64..48.0, 6..11),
        jitter in prop::collection::vec(0.0f64..1.0, 11),
        hole in (38.0f64..44.0, 38.0f64..44.0, 12.0f64..16.0),
        zone in (56.0f64..60.0, 30.0f64..34.0, 5.0f64..8.0),
        sq in prop::collection::vec((25.0f64..75.0, 25.0f64..75.0, 7.0f64..35.0), 5..12),
    ) {
        let mut cfg = polygon_cfg(star(&radii, &jitter[..radii.len()]));
        let (hx, hy, hs) = hole;
        cfg.area.holes = vec![square(hx, hy, hs), square(hx + 0.3 * hs, hy + 0.3 * hs, 0.4 * hs)];
        cfg.no_fly = vec![NoFlyConfig { polygon: square(zone.0, zone.1, zone.2), height_m: f64::INFINITY }];
        let map = Map::from_config(&cfg);
        let area = Area::Rectangle { width_m: map.bounds().x1, height_m: map.bounds().y1 };
        let mut r = CoverageRaster::new(&area, 0.1, 1.0, sq.len());
        let (nx, ny) = r.dims();
        r.set_blocked(Some(mask::blocked_cells(&map, nx, ny, 0.1)));
        let rects: Vec<Rect> = sq.iter().map(|&(x, y, s)| Rect::square(x, y, s)).collect();
        for (k, rect) in rects.iter().enumerate() {
            r.update(k, rect, 0.5, 0);
        }
        let exact = coverable_union_area_m2(&map, &rects);
        prop_assume!(exact > 200.0);
        let err = (r.covered_area_m2() - exact).abs() / exact;
        prop_assert!(err < 0.005, "raster {} exact {} err {}", r.covered_area_m2(), exact, err);
        // The coverable cell count matches the exact coverable area too.
        let cells = r.total_cells() as f64 * 0.01;
        prop_assert!((cells - map.coverable_area_m2()).abs() / map.coverable_area_m2() < 0.005);
    }
}

fn err_field(cfg: ScenarioConfig) -> String {
    match cfg.validate() {
        Err(Error::Config { field, .. }) => field,
        other => panic!("expected a config error, got {other:?}"),
    }
}

fn zone(poly: Vec<[f64; 2]>, height_m: f64) -> NoFlyConfig {
    NoFlyConfig { polygon: poly, height_m }
}

#[test]
fn bad_outlines_name_area_outline() {
    let bow = vec![[0.0, 0.0], [50.0, 50.0], [50.0, 0.0], [0.0, 50.0]];
    for outline in [bow, vec![[0.0, 0.0], [10.0, 0.0]], vec![[0.0, 0.0], [f64::NAN, 0.0], [5.0, 5.0]], vec![[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]], vec![[0.0, 0.0], [-5.0, 0.0], [3.0, 9.0]]] {
        assert_eq!(err_field(polygon_cfg(outline)), "area.outline");
    }
    let mut c = ScenarioConfig::default();
    c.area.outline = square(0.0, 0.0, 10.0);
    assert_eq!(err_field(c), "area.outline", "an outline needs kind = polygon");
}

#[test]
fn bad_holes_and_zones_name_their_field() {
    let mut c = ScenarioConfig::default();
    c.area.holes = vec![square(90.0, 10.0, 20.0)];
    assert_eq!(err_field(c), "area.holes[0]", "a hole past the outline");
    let mut c = ScenarioConfig::default();
    c.area.holes = vec![square(30.0, 30.0, 20.0), square(40.0, 40.0, 20.0)];
    assert_eq!(err_field(c), "area.holes[1]", "crossing holes");
    let mut c = ScenarioConfig::default();
    c.no_fly = vec![zone(square(200.0, 200.0, 10.0), f64::INFINITY)];
    assert_eq!(err_field(c), "no_fly[0].polygon", "a zone outside");
    let mut c = ScenarioConfig::default();
    c.no_fly = vec![zone(square(40.0, 40.0, 10.0), f64::INFINITY), zone(square(45.0, 45.0, 10.0), 8.0)];
    assert_eq!(err_field(c), "no_fly[1].polygon", "overlapping zones");
    let mut c = ScenarioConfig::default();
    c.no_fly = vec![zone(square(0.0, 80.0, 20.0), f64::INFINITY)];
    assert_eq!(err_field(c), "no_fly[0].polygon", "a zone over the start");
    let mut c = ScenarioConfig::default();
    c.no_fly = vec![zone(square(40.0, 40.0, 10.0), -3.0)];
    assert_eq!(err_field(c), "no_fly[0].height_m");
    let mut c = ScenarioConfig::default();
    c.no_fly = vec![zone(square(0.0, 0.0, 100.0), f64::INFINITY)];
    assert_eq!(err_field(c), "no_fly[0].polygon", "a zone over the whole area (and so the start)");
    // A wall from border to border cuts the free space in two.
    let mut c = ScenarioConfig::default();
    c.no_fly = vec![zone(vec![[50.0, 0.0], [53.0, 0.0], [53.0, 100.0], [50.0, 100.0]], f64::INFINITY)];
    assert_eq!(err_field(c), "no_fly", "disconnected free space");
    // The same wall as a building below z_max can be overflown: valid.
    let mut c = ScenarioConfig::default();
    c.no_fly = vec![zone(vec![[50.0, 0.0], [53.0, 0.0], [53.0, 100.0], [50.0, 100.0]], 10.0)];
    c.validate().unwrap();
}

#[test]
fn impossible_generators_and_huge_maps_are_config_errors() {
    let mut c = ScenarioConfig::default();
    c.no_fly_random.count = 40;
    c.no_fly_random.size_min_m = 30.0;
    c.no_fly_random.size_max_m = 40.0;
    assert_eq!(err_field(c), "no_fly_random.count");
    let mut c = polygon_cfg(vec![[0.0, 0.0], [9000.0, 0.0], [9000.0, 9000.0]]);
    c.drones.start_xy_m = Some([8000.0, 1000.0]);
    assert_eq!(err_field(c), "coverage.cell_m", "the raster limit applies to polygons");
}

#[test]
fn procedural_layouts_are_deterministic_valid_and_differ_by_seed() {
    let mut c = ScenarioConfig::default();
    c.no_fly_random.count = 6;
    c.no_fly_random.shape = crate::config::ZoneShape::Convex;
    let mut w = World::new(c.clone()).unwrap();
    let mut maps = vec![];
    for seed in [3u64, 3, 4] {
        w.reset(Some(seed));
        let m = w.map().clone();
        assert_eq!(m.zones.len(), 6);
        assert!(reach::Reach::new(&m, &c).check(&start_positions(&c)[0]).is_ok());
        for s in w.states() {
            assert!(!m.blocked(s[0], s[1], s[2]), "start {s:?} is free");
        }
        assert_eq!(w.metrics().extra["zones_placed"], 6.0);
        maps.push(m);
    }
    assert_eq!(maps[0], maps[1]);
    assert_ne!(maps[0], maps[2]);
}

#[test]
fn frontier_targets_lie_on_coverable_ground() {
    let mut c = ScenarioConfig::default();
    c.area.holes = vec![square(10.0, 10.0, 60.0)];
    c.n_drones = 4;
    let mut w = World::new(c).unwrap();
    w.reset(Some(1));
    let map = w.map().clone();
    for t in 0..400 {
        w.step(&[[1.0, -1.0, 0.5]; 4]).unwrap();
        if t % 50 == 0 {
            for target in w.frontier_targets().into_iter().flatten() {
                // The target is a map-cell centre; its 1 m cell holds coverable ground.
                let near = (-1..=1).any(|dx| (-1..=1).any(|dy| map.coverable(target[0] + 0.4 * dx as f64, target[1] + 0.4 * dy as f64)));
                assert!(near, "target {target:?} in the hole");
            }
        }
    }
}

#[test]
fn a_map_episode_keeps_drones_free_and_counts_coverable_area() {
    let mut c = ScenarioConfig::default();
    c.n_drones = 6;
    c.no_fly = vec![zone(square(30.0, 30.0, 20.0), f64::INFINITY), zone(square(60.0, 60.0, 15.0), 9.0)];
    c.reward.w_geofence = 0.5;
    let mut w = World::new(c.clone()).unwrap();
    w.reset(Some(2));
    let map = w.map().clone();
    let mut rng = crate::rng::SimRng::seed_from_u64(5);
    let mut hits = 0;
    for _ in 0..3000 {
        let a: Vec<[f64; 3]> = (0..6).map(|_| [rng.uniform_in(-1.0, 1.5), rng.uniform_in(-1.5, 1.0), rng.uniform_in(-1.0, 1.0)]).collect();
        let info = w.step(&a).unwrap().clone();
        hits += info.geofence_hits as u64;
        assert!(info.reward.is_finite());
        for s in w.states() {
            assert!(!map.blocked(s[0], s[1], s[2]), "{s:?} in a zone");
        }
    }
    let m = w.metrics();
    assert!(hits > 0 && m.geofence_hits == hits);
    assert!((m.coverable_area_m2 - (10_000.0 - 400.0)).abs() < 1e-6);
    assert!(m.coverage <= 1.0 && m.coverage > 0.0);
    assert_eq!(m.extra["zones"], 2.0);
}

//! The planner's overlap p computed on polygons (exact rectangle unions, the planner's explored polygon) agrees with the engine's
//! coverage raster on a recorded reference run.
//!
//! Setup: an N = 4 reference mission (seed 3) records every step's footprints. At sample steps
//! t, the explored set is "everything first covered at or before t − K" (K = 400 steps, so the
//! current shape partly overlaps earlier passes and the top border): on the polygon side the
//! union shapes of steps 0…t−K committed to `Explored`; on the raster side the cells covered
//! after step t − K (its exact covered bits, kept then: `first_step` holds the step of the 1 m map
//! cell, too coarse for this). p of the current union shape projected by d_x = +0.1 m is computed both
//! ways. Stated tolerance: 1.5 percentage points (raster cell 0.1 m: each boundary moves by at
//! most h/2 = 5 cm against shapes ~20 m across).
use swarmcover::coverage::NEVER;
use swarmcover::geometry::Rect;
use swarmcover::union_area::union_area_m2;
use swarmcover::{ScenarioConfig, World};
use swarmcover_control::planner::{overlap_pct_on, union_shape, Explored};
use swarmcover_control::{ReferenceController, Variant};

const TOL_PCT: f64 = 1.5;

/// `first`: the raster's `first_step()` after step t − K (NEVER = not covered then).
fn raster_p(w: &World, fps: &[Rect], dx: f64, first: &[u32]) -> f64 {
    let r = w.raster();
    let h = r.cell_m();
    let (nx, ny) = r.dims();
    let area = w.area().bounds();
    let proj: Vec<Rect> = fps
        .iter()
        .map(|f| Rect {
            x0: f.x0 + dx,
            x1: f.x1 + dx,
            ..*f
        })
        .collect();
    let total = union_area_m2(&proj);
    let above_rects: Vec<Rect> = proj
        .iter()
        .filter_map(|f| {
            f.intersection(&Rect {
                x0: f.x0 - 1.0,
                x1: f.x1 + 1.0,
                y0: area.y1,
                y1: area.y1 + 1e3,
            })
        })
        .collect();
    let above = union_area_m2(&above_rects);
    let mut covered = 0u64;
    for j in 0..ny {
        let y = (j as f64 + 0.5) * h;
        for i in 0..nx {
            let x = (i as f64 + 0.5) * h;
            if proj
                .iter()
                .any(|f| x >= f.x0 && x <= f.x1 && y >= f.y0 && y <= f.y1)
            {
                if first[j * nx + i] != NEVER {
                    covered += 1;
                }
            }
        }
    }
    100.0 * (covered as f64 * h * h + above) / total
}

#[test]
fn polygon_p_matches_raster_p() {
    let cfg = ScenarioConfig {
        n_drones: 4,
        ..Default::default()
    };
    let mut w = World::new(cfg.clone()).unwrap();
    w.reset(Some(3));
    let mut c = ReferenceController::new(&cfg, Variant::BandwidthAware).unwrap();
    let mut history: Vec<Vec<Rect>> = vec![w.footprints().to_vec()];
    let k_lag = 400usize;
    let samples = [1500usize, 2200, 3000, 3600, 4300];
    let mut max_err: f64 = 0.0;
    let mut nontrivial = 0;
    let mut covered_then = std::collections::HashMap::new();
    for t in 1..=*samples.last().unwrap() {
        let a = c.act(&w).unwrap();
        w.step(&a).unwrap();
        history.push(w.footprints().to_vec());
        if samples.contains(&(t + k_lag)) {
            covered_then.insert(t, w.raster().first_step());
        }
        if samples.contains(&t) {
            let upto = t - k_lag;
            let mut tiles = Explored::new(cfg.area.width_m, cfg.area.height_m);
            let shapes: Vec<_> = history[..=upto].iter().map(|fps| union_shape(fps)).collect();
            tiles.commit(&shapes);
            let cur = w.footprints();
            let p_poly = overlap_pct_on(&tiles, cfg.area.height_m, &union_shape(cur), 0.1);
            let p_rast = raster_p(&w, cur, 0.1, &covered_then[&upto]);
            let err = (p_poly - p_rast).abs();
            eprintln!("t={t}: p polygon {p_poly:.3} %, raster {p_rast:.3} %, |Δ| {err:.3}");
            max_err = max_err.max(err);
            nontrivial += (p_poly > 1.0 && p_poly < 99.0) as usize;
            assert!(err <= TOL_PCT, "t={t}: polygon {p_poly} vs raster {p_rast}");
        }
    }
    assert!(
        nontrivial >= 2,
        "the samples should include partial overlaps"
    );
    eprintln!("max |p_polygon − p_raster| = {max_err:.3} percentage points");
}

//! Procedural keep-out zones (`[no_fly_random]`), drawn at every reset from the episode's RNG.
//!
//! Zones are placed one at a time by rejection: a candidate (a box, or a convex polygon on an
//! ellipse) of a size drawn from `[size_min_m, size_max_m]` is kept when it lies inside the
//! outline, keeps `clearance_m` from the holes, the other zones and the start grid, and leaves
//! the free space connected with every coverable cell reachable ([`super::reach`]). A share
//! `building_fraction` of the zones are buildings of a height drawn from the range.

use super::reach::Reach;
use super::validate::{disjoint, inside};
use super::{start_positions, Map, Ring, Zone};
use crate::config::{ScenarioConfig, ZoneShape};
use crate::error::{Error, Result};
use crate::rng::SimRng;

/// Candidates tried per zone before giving up on it.
pub const ATTEMPTS_PER_ZONE: usize = 200;

/// Seeds whose layouts must place every zone for a config to validate.
const PROBE_SEEDS: u64 = 4;

fn candidate(cfg: &ScenarioConfig, base: &Map, rng: &mut SimRng) -> Zone {
    let r = &cfg.no_fly_random;
    let b = base.bounds();
    let size = rng.uniform_in(r.size_min_m, r.size_max_m);
    let other = rng.uniform_in(r.size_min_m, r.size_max_m);
    let (cx, cy) = (rng.uniform_in(b.x0, b.x1), rng.uniform_in(b.y0, b.y1));
    let ring = match r.shape {
        ZoneShape::Boxes => Ring::rect(cx - 0.5 * size, cy - 0.5 * other, cx + 0.5 * size, cy + 0.5 * other),
        ZoneShape::Convex => {
            let n = 5 + (rng.next_u64() % 4) as usize;
            let rot = rng.uniform_in(0.0, std::f64::consts::TAU);
            // Sorted angles with a minimum gap: points on one ellipse are in convex position.
            let mut angles: Vec<f64> = (0..n).map(|k| (k as f64 + rng.uniform_in(0.1, 0.9)) * std::f64::consts::TAU / n as f64).collect();
            angles.sort_by(f64::total_cmp);
            let (ax, ay) = (0.5 * size, 0.5 * other);
            Ring::new(
                angles
                    .iter()
                    .map(|t| {
                        let (ex, ey) = (ax * t.cos(), ay * t.sin());
                        [cx + ex * rot.cos() - ey * rot.sin(), cy + ex * rot.sin() + ey * rot.cos()]
                    })
                    .collect(),
            )
        }
    };
    let building = rng.uniform() < r.building_fraction;
    let height = if building { rng.uniform_in(r.height_min_m, r.height_max_m) } else { f64::INFINITY };
    Zone::new(ring, height, cfg.drones.z_max_m)
}

/// `ring` grown by `d` metres around its bounding box (a conservative clearance test).
fn grown_box(ring: &Ring, d: f64) -> Ring {
    let b = ring.bbox;
    Ring::rect(b[0] - d, b[1] - d, b[2] + d, b[3] + d)
}

fn acceptable(cfg: &ScenarioConfig, map: &Map, z: &Zone, starts: &[[f64; 2]]) -> bool {
    let c = cfg.no_fly_random.clearance_m;
    if !inside(&z.ring, &map.outline) {
        return false;
    }
    let grown = grown_box(&z.ring, c);
    if map.holes.iter().any(|h| !disjoint(&grown, h)) || map.zones.iter().any(|o| !disjoint(&grown, &o.ring)) {
        return false;
    }
    starts.iter().all(|p| !grown.contains(p[0], p[1]) && z.ring.nearest_boundary(p[0], p[1]).1 > c * c)
}

/// Draws the zones onto `base` (the static map); returns the map and how many were placed.
pub fn draw(cfg: &ScenarioConfig, base: &Map, rng: &mut SimRng) -> (Map, usize) {
    let starts = start_positions(cfg);
    let mut map = base.clone();
    let mut placed = 0;
    for _ in 0..cfg.no_fly_random.count {
        for _ in 0..ATTEMPTS_PER_ZONE {
            let z = candidate(cfg, &map, rng);
            if !acceptable(cfg, &map, &z, &starts) {
                continue;
            }
            map.zones.push(z);
            if Reach::new(&map, cfg).check(&starts[0]).is_ok() {
                placed += 1;
                break;
            }
            map.zones.pop();
        }
    }
    (map, placed)
}

/// Fails when the generator cannot place every zone for the first few seeds: the ranges ask
/// for more than the area holds.
pub fn probe(cfg: &ScenarioConfig, base: &Map) -> Result<()> {
    for seed in 0..PROBE_SEEDS {
        let mut rng = SimRng::seed_from_u64(seed);
        let (_, placed) = draw(cfg, base, &mut rng);
        if placed < cfg.no_fly_random.count {
            return Err(Error::config(
                "no_fly_random.count",
                format!(
                    "could place only {placed} of {} zones ({ATTEMPTS_PER_ZONE} tries each, layout seed {seed}): lower count, size_max_m or clearance_m",
                    cfg.no_fly_random.count
                ),
            ));
        }
    }
    Ok(())
}

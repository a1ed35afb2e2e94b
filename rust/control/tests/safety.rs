//! (5) over missions: zero steps with a pair under 2·R_safe (the engine's `unsafe_steps`).
//!
//! Missions are cut at `STEPS` steps (the start, the first passes and turns, where the swarm is
//! most crowded), except the whole missions below; `cargo test --release -p swarmcover-control
//! --test safety`.
use swarmcover::{ScenarioConfig, World};
use swarmcover_control::{ReferenceController, Variant};

const STEPS: u64 = 1500;

/// Runs `steps` steps (or to the end) and returns (unsafe steps, geofence hits, min distance).
fn mission(cfg: &ScenarioConfig, seed: u64, steps: u64) -> (u64, u64, f64) {
    let mut w = World::new(cfg.clone()).unwrap();
    w.reset(Some(seed));
    let mut c = ReferenceController::new(cfg, Variant::BandwidthAware).unwrap();
    while w.step_count() < steps && w.phase() == swarmcover::world::Phase::Running {
        let a = c.act(&w).unwrap();
        w.step(&a).unwrap();
    }
    assert_eq!(c.stats().fallbacks, 0);
    let m = w.metrics();
    (m.unsafe_steps, m.geofence_hits, m.min_distance_m.unwrap_or(f64::INFINITY))
}

fn scenario(name: &str) -> ScenarioConfig {
    let path = format!("{}/../../pettingzoo_env/swarmcover/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    ScenarioConfig::from_toml_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn paper_scenario_every_pair_safe() {
    for n in [3, 4, 6, 8, 10, 12, 20] {
        let cfg = ScenarioConfig { n_drones: n, ..scenario("paper") };
        let (unsafe_steps, hits, d) = mission(&cfg, 0, STEPS);
        assert_eq!((unsafe_steps, hits), (0, 0), "N = {n}: min distance {d}");
    }
}

/// Whole N = 10 missions (to 99 %) on the two leaderboard test seeds that broke (5) while a
/// hard row cost only twice a yield row (8 and 27 steps under 2·R_safe, down to 3.958 m: a
/// follower took slack on its hard row rather than enter a later drone's cell,
/// `docs/decisions.md`).
#[test]
fn paper_n10_whole_missions_every_pair_safe() {
    for seed in [1_000_000_002, 1_000_000_005] {
        let cfg = ScenarioConfig { n_drones: 10, ..scenario("paper") };
        let (unsafe_steps, hits, d) = mission(&cfg, seed, u64::MAX);
        assert_eq!((unsafe_steps, hits), (0, 0), "seed {seed}: min distance {d}");
    }
}

/// The shipped `battery` scenario, seeds 0–2, the whole 1500 s missions: the homing drones are
/// obstacles of the formation, spares launch only onto a pad no drone can reach within the step
/// (seed 0: 10 steps under 2·R_safe before, down to 3.617 m), and a homing drone gives way to
/// the formation's next positions (seed 2: a follower caught between the leader and a homing
/// drone, 3.997 m, before).
#[test]
fn battery_whole_mission_every_pair_safe() {
    for seed in 0..3 {
        let (unsafe_steps, hits, d) = mission(&scenario("battery"), seed, u64::MAX);
        assert_eq!((unsafe_steps, hits), (0, 0), "seed {seed}: min distance {d}");
    }
}

/// The keep-out rows hold every drone out of the zones: no geofence hit on the maps whose
/// free space the rectangle planner's sweep does not drive the leader into (on `corridor` and
/// `l_field` it sweeps into walls and the concave corner: zone-aware planning is the planner's
/// part of issue 9). Pairs on maps: README, reference policy.
#[test]
fn maps_keep_every_drone_out_of_zones() {
    for (name, seed) in [("campus", 0), ("lake", 0), ("procedural", 0), ("procedural", 1), ("procedural", 2)] {
        let cfg = ScenarioConfig { n_drones: 6, ..scenario(name) };
        let (_, hits, _) = mission(&cfg, seed, STEPS);
        assert_eq!(hits, 0, "{name} seed {seed}");
    }
}

//! One NMPC solve per drone (leader / follower × Tracking / Recovery) on problems recorded from
//! a reference mission (N = 10, default config, seed 0, at step 1500), and one planner step early
//! and late in a mission (N = 3, steps 600 and 9000).
//!
//! `cargo bench -p swarmcover-control --bench nmpc`
use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use swarmcover::{ScenarioConfig, World};
use swarmcover_control::machine::SwarmState;
use swarmcover_control::nmpc::NmpcProblem;
use swarmcover_control::{ReferenceController, Variant};

fn run(n: usize, steps: usize) -> (World, ReferenceController) {
    let cfg = ScenarioConfig {
        n_drones: n,
        ..Default::default()
    };
    let mut w = World::new(cfg.clone()).unwrap();
    w.reset(Some(0));
    let mut c = ReferenceController::new(&cfg, Variant::BandwidthAware).unwrap();
    for _ in 0..steps {
        let a = c.act(&w).unwrap();
        w.step(&a).unwrap();
    }
    (w, c)
}

/// (leader problem, the follower problem with the most collision rows) of one `act`.
fn record(w: &World, c: &mut ReferenceController) -> (NmpcProblem, NmpcProblem) {
    c.set_recording(true);
    c.act(w).unwrap();
    let rec = c.recorded();
    let leader = rec[0].0.clone();
    let follower = rec[1..]
        .iter()
        .max_by_key(|(p, _)| p.collision.len())
        .unwrap()
        .0
        .clone();
    c.set_recording(false);
    (leader, follower)
}

fn bench_nmpc(cr: &mut Criterion) {
    let (w, mut c) = run(10, 1500);
    let (lt, ft) = record(&w, &mut c);
    c.set_state(SwarmState::Recovery);
    let (ls, fs) = record(&w, &mut c);
    let settings = c.solver_settings();
    let mut g = cr.benchmark_group("nmpc_solve");
    for (name, p) in [
        ("leader_T", &lt),
        ("follower_T", &ft),
        ("leader_S", &ls),
        ("follower_S", &fs),
    ] {
        let s = p.solve(&settings).unwrap();
        eprintln!(
            "{name}: {} collision rows, status {:?}, clarabel calls {}",
            p.collision.len(),
            s.status,
            s.clarabel_calls
        );
        g.bench_function(name, |b| {
            b.iter(|| std::hint::black_box(p.solve(&settings).unwrap()))
        });
    }
    // The same follower problems forced through Clarabel (no shortcut), for the solver's own cost.
    g.finish();
}

fn bench_planner(cr: &mut Criterion) {
    // Early (step 600) and late (step 9000) in the same N = 3 mission: the cost must not grow
    // with the explored polygon.
    let cfg = ScenarioConfig {
        n_drones: 3,
        ..Default::default()
    };
    let mut w = World::new(cfg.clone()).unwrap();
    w.reset(Some(0));
    let mut c = ReferenceController::new(&cfg, Variant::BandwidthAware).unwrap();
    for (name, until) in [("planner_step_early", 600u64), ("planner_step_late", 9000)] {
        while w.step_count() < until {
            let a = c.act(&w).unwrap();
            w.step(&a).unwrap();
        }
        eprintln!(
            "{name}: explored {:.0} m², {} vertices, {} buffered shapes",
            c.planner().explored().area_m2(),
            c.explored_vertices(),
            c.planner().recent_len()
        );
        let fps = w.footprints().to_vec();
        let planner = c.planner().clone();
        cr.bench_function(name, |b| {
            b.iter_batched(
                || planner.clone(),
                |mut p| std::hint::black_box(p.step(&fps, true)),
                BatchSize::SmallInput,
            )
        });
    }
}

criterion_group!(benches, bench_nmpc, bench_planner);
criterion_main!(benches);

//! One NMPC solve per drone (leader / follower × Tracking / Recovery) on problems recorded from
//! a reference mission (N = 10, default config, seed 0, at steps 1501 and 1503), and one planner
//! step early and late in a mission (N = 3, steps 600 and 9000). Followers: warm-started from
//! their active set of the step before (what the controller runs), cold (`_cold`), and by the
//! previous path without the active-set solver (`_previous`: box shortcut, then Clarabel).
//!
//! `cargo bench -p swarmcover-control --bench nmpc`
use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use swarmcover::{ScenarioConfig, World};
use swarmcover_control::machine::SwarmState;
use swarmcover_control::nmpc::{NmpcProblem, SolverSettings};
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

/// One `act` recorded twice in a row: (leader problem, the follower problem with the most
/// collision rows, that follower's active set at the step before: the warm start the controller
/// gives it).
fn record(w: &mut World, c: &mut ReferenceController) -> (NmpcProblem, NmpcProblem, Vec<u64>) {
    c.set_recording(true);
    let a = c.act(w).unwrap();
    let before: Vec<Vec<u64>> = c.recorded().iter().map(|(_, s)| s.active_set.clone()).collect();
    w.step(&a).unwrap();
    c.act(w).unwrap();
    let rec = c.recorded();
    let leader = rec[0].0.clone();
    let (i, follower) = rec[1..]
        .iter()
        .enumerate()
        .max_by_key(|(_, (p, _))| p.collision.len())
        .unwrap();
    let out = (leader, follower.0.clone(), before[i + 1].clone());
    c.set_recording(false);
    out
}

fn bench_nmpc(cr: &mut Criterion) {
    let (mut w, mut c) = run(10, 1500);
    let (lt, ft, ft_warm) = record(&mut w, &mut c);
    c.set_state(SwarmState::Recovery);
    let (ls, fs, fs_warm) = record(&mut w, &mut c);
    let settings = c.solver_settings();
    // The previous path: unconstrained and box-only shortcuts, then Clarabel.
    let previous = SolverSettings { active_set: false, ..settings };
    let mut g = cr.benchmark_group("nmpc_solve");
    for (name, p, warm) in [
        ("leader_T", &lt, &vec![]),
        ("follower_T", &ft, &ft_warm),
        ("leader_S", &ls, &vec![]),
        ("follower_S", &fs, &fs_warm),
    ] {
        let s = p.solve_warm(&settings, warm).unwrap();
        let old = p.solve(&previous).unwrap();
        eprintln!(
            "{name}: {} collision rows, status {:?} ({} active-set iterations), previous path {:?}, clarabel calls {}",
            p.collision.len(),
            s.status,
            s.active_set_iterations,
            old.status,
            old.clarabel_calls
        );
        g.bench_function(name, |b| {
            b.iter(|| std::hint::black_box(p.solve_warm(&settings, warm).unwrap()))
        });
        if name.starts_with("follower") {
            g.bench_function(format!("{name}_cold"), |b| {
                b.iter(|| std::hint::black_box(p.solve(&settings).unwrap()))
            });
            g.bench_function(format!("{name}_previous"), |b| {
                b.iter(|| std::hint::black_box(p.solve(&previous).unwrap()))
            });
        }
    }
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
            "{name}: explored {:.0} m², {} vertices",
            c.planner().explored().area_m2(),
            c.explored_vertices(),
        );
        let fps = w.footprints().to_vec();
        let at = [w.states()[0][0], w.states()[0][1]];
        let planner = c.planner().clone();
        cr.bench_function(name, |b| {
            b.iter_batched(
                || planner.clone(),
                |mut p| std::hint::black_box(p.step(at, &fps, true, None)),
                BatchSize::SmallInput,
            )
        });
    }
}

criterion_group!(benches, bench_nmpc, bench_planner);
criterion_main!(benches);

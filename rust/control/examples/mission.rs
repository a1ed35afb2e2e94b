//! Runs reference missions and prints the figures: `cargo run --release -p swarmcover-control --example mission -- [N ...] [--blind] [--seed S] [--gamma G]`.
use std::time::Instant;
use swarmcover::{ScenarioConfig, World};
use swarmcover_control::{ReferenceController, Variant};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut ns = vec![];
    let mut variant = Variant::BandwidthAware;
    let mut seed = 0u64;
    let mut gamma = None;
    let mut coupled = false;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--blind" => variant = Variant::Blind,
            "--coupled" => coupled = true,
            "--seed" => seed = it.next().unwrap().parse().unwrap(),
            "--gamma" => gamma = Some(it.next().unwrap().parse::<f64>().unwrap()),
            n => ns.push(n.parse::<usize>().unwrap()),
        }
    }
    if ns.is_empty() {
        ns = vec![3, 4, 6, 8, 10];
    }
    for n in ns {
        let mut cfg = ScenarioConfig {
            n_drones: n,
            ..Default::default()
        };
        if let Some(g) = gamma {
            cfg.planner.gamma = g;
        }
        let mut w = World::new(cfg.clone()).unwrap();
        w.reset(Some(seed));
        let mut c = ReferenceController::new(&cfg, variant).unwrap();
        if coupled {
            c.set_formation_altitude(swarmcover_control::FormationAltitude::Coupled);
        }
        let t0 = Instant::now();
        let mut min_ff = f64::INFINITY;
        loop {
            let a = c.act(&w).unwrap();
            let info = w.step(&a).unwrap().clone();
            let s = w.states();
            for i in 1..n {
                for j in i + 1..n {
                    min_ff = min_ff
                        .min(((s[i][0] - s[j][0]).powi(2) + (s[i][1] - s[j][1]).powi(2)).sqrt());
                }
            }
            if info.terminated || info.truncated {
                break;
            }
        }
        let wall = t0.elapsed().as_secs_f64();
        let m = w.metrics();
        let st = c.stats();
        println!(
            "  alt after climb {:.3} m, vs rate-limited {:.3} m, p in band {:.3}",
            st.altitude_rmse_after_climb_m,
            st.altitude_rmse_vs_rate_limited_m,
            st.p_in_band as f64 / st.p_samples.max(1) as f64
        );
        println!("N={n:2} {variant:?} cov={:.4} steps={} t99={:?} q={:.4} altRMSE={:?} minFF={:.3} minAll={:?} recov={:.3} unc={} box={} as={} sol={} alm={} fail={} fb={} slack={} maxslack={:.3} flips={} verts={} plan={:.2}s nmpc={:.2}s wall={:.2}s x{:.0}rt",
            m.coverage, m.steps, m.time_to_99_s, m.mean_quality, m.altitude_rmse_m, min_ff, m.min_distance_m,
            st.steps_in_recovery as f64 / st.steps as f64, st.qp_unconstrained, st.qp_box_active_set, st.qp_active_set, st.qp_solved, st.qp_almost_solved, st.qp_failed, st.fallbacks,
            st.slack_active, st.max_slack_m, st.flip, c.explored_vertices(), st.planner_time_s, st.nmpc_time_s, wall, m.sim_time_s / wall);
    }
}

//! Diagnostic: the first steps where two followers are closer than 2·R_safe − 0.3 m
//! (`--example slackdiag -- N steps`).
use swarmcover::{ScenarioConfig, World};
use swarmcover_control::{ReferenceController, Variant};
fn main() {
    let a: Vec<usize> = std::env::args()
        .skip(1)
        .map(|s| s.parse().unwrap())
        .collect();
    let (n, steps) = (a[0], a[1]);
    let cfg = ScenarioConfig {
        n_drones: n,
        ..Default::default()
    };
    let mut w = World::new(cfg.clone()).unwrap();
    w.reset(Some(0));
    let mut c = ReferenceController::new(&cfg, Variant::BandwidthAware).unwrap();
    c.set_recording(true);
    let mut shown = 0;
    for t in 0..steps {
        let prev = w.states().to_vec();
        let act = c.act(&w).unwrap();
        if w.step(&act).unwrap().terminated {
            break;
        }
        let s = w.states();
        for i in 1..n {
            for j in i + 1..n {
                let d = ((s[i][0] - s[j][0]).powi(2) + (s[i][1] - s[j][1]).powi(2)).sqrt();
                let d0 =
                    ((prev[i][0] - prev[j][0]).powi(2) + (prev[i][1] - prev[j][1]).powi(2)).sqrt();
                if d < 3.7 && shown < 6 {
                    shown += 1;
                    let (pi, si) = &c.recorded()[i];
                    let (pj, sj) = &c.recorded()[j];
                    println!("t={t} pair ({i},{j}) d0={d0:.3} d={d:.3} prev_i={:?} prev_j={:?} ui={:?} uj={:?} slack_i={:?} slack_j={:?} rows_i={} rows_j={} stat={:?}/{:?} turning={}",
                    prev[i], prev[j], &si.u[..3], &sj.u[..3], si.slack, sj.slack, pi.collision.len(), pj.collision.len(), si.status, sj.status, c.stats().turning);
                }
            }
        }
    }
}

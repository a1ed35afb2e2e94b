//! The dense active-set solver against Clarabel on QPs recorded from real missions (issue 9,
//! item 4): wherever the fast path certifies an answer, it is Clarabel's optimum (solution and
//! objective to 1e-6); where it declines with σ = 0, the QP needs slack (then the elastic path,
//! which frees one slack, is checked against Clarabel's objective), or its Hessian is singular.
//!
//! `cargo test --release -p swarmcover-control --test active_set -- --nocapture`
use swarmcover::{ScenarioConfig, World};
use swarmcover_control::active_set::Failure;
use swarmcover_control::machine::SwarmState;
use swarmcover_control::nmpc::{NmpcProblem, NmpcSolution, QpStatus};
use swarmcover_control::{ReferenceController, Variant};

fn scenario(name: &str) -> ScenarioConfig {
    let path = format!("{}/../../pettingzoo_env/swarmcover/scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    ScenarioConfig::from_toml_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Every drone's problem and solution at every `every`-th step of a mission cut at `steps`;
/// every third recorded step is forced into Recovery.
fn record(cfg: &ScenarioConfig, seed: u64, steps: u64, every: u64) -> Vec<(NmpcProblem, NmpcSolution)> {
    let mut w = World::new(cfg.clone()).unwrap();
    w.reset(Some(seed));
    let mut c = ReferenceController::new(cfg, Variant::BandwidthAware).unwrap();
    let mut out = vec![];
    while w.step_count() < steps && w.phase() == swarmcover::world::Phase::Running {
        let t = w.step_count();
        let rec = t % every == every - 1;
        c.set_recording(rec);
        if rec && (t / every) % 3 == 2 {
            c.set_state(SwarmState::Recovery);
        }
        let a = c.act(&w).unwrap();
        if rec {
            out.extend(c.recorded().iter().cloned());
        }
        w.step(&a).unwrap();
    }
    out
}

#[derive(Debug, Default)]
struct Tally {
    problems: usize,
    constrained: usize,
    certified: usize,
    /// Certified, off Clarabel's point by more than 1e-6 along a flat direction of P.
    flat: usize,
    warm_iterations: usize,
    cold_iterations: usize,
    infeasible: usize,
    slack_pays: usize,
    /// Of the two above, solved by the elastic path (one slack freed) and checked here.
    elastic: usize,
    not_pd: usize,
    other: usize,
    /// Constrained, with P (nearly) singular: not checked (Clarabel's path).
    singular: usize,
}

/// Checks one recorded problem's first QP (the one the controller solved: one Gauss–Newton
/// iteration) by both solvers.
fn check(p: &NmpcProblem, s: &NmpcSolution, t: &mut Tally) {
    t.problems += 1;
    let (pm, q) = p.gn_model(&p.u_lin);
    let rows = p.qp_rows();
    let nu = 3 * p.n_c;
    let (x, st) = p.clarabel_reference(&pm, &q, 1e-12).unwrap();
    assert!(matches!(st, clarabel::solver::SolverStatus::Solved | clarabel::solver::SolverStatus::AlmostSolved), "{st:?}");
    let (u_ref, s_ref) = (&x[..nu], &x[nu..]);
    let obj_ref = p.qp_objective(&pm, &q, u_ref, s_ref);
    let max_slack = s_ref.iter().fold(0.0f64, |m, v| m.max(*v));
    if s.status == QpStatus::Unconstrained {
        return;
    }
    t.constrained += 1;
    // A P without curvature in some direction (λ_min ≤ 1e-9·λ_max) is Clarabel's by design:
    // the fast path's Cholesky fails or its KKT check declines. On maps, in Recovery, a
    // follower queued behind one neighbour keeps a single formation pull (`swarm`), and every
    // residual's gradient then lies along it.
    let eig = pm.clone().symmetric_eigenvalues();
    let (lo, hi) = (eig.min(), eig.max());
    if !(lo > 1e-9 * hi) {
        t.singular += 1;
        return;
    }
    let cold = p.active_set_qp(&pm, &q, &rows, &[]);
    match cold {
        Ok(a) => {
            t.certified += 1;
            t.cold_iterations += a.iterations;
            let obj = p.qp_objective(&pm, &q, &a.x, &vec![0.0; p.n_slack]);
            // Clarabel, even at 1e-12, stops up to ~1e-5 off along P's flattest directions
            // (eigenvalues ~3e-3, with multipliers up to ~1e2 on the active rows); there the
            // distance is measured in P's norm, and our certified point must not be worse. For
            // the optimum u* of a strictly convex QP and any feasible u, f(u) − f(u*) ≥
            // ½‖u − u*‖²_P: Clarabel's excess objective bounds how far it may stop.
            let d: Vec<f64> = (0..nu).map(|i| a.x[i] - u_ref[i]).collect();
            let du = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let dp = (0..nu).map(|i| d[i] * (0..nu).map(|j| pm[(i, j)] * d[j]).sum::<f64>()).sum::<f64>().sqrt();
            if du > 1e-6 {
                t.flat += 1;
                let excess = (obj_ref - obj).max(0.0);
                // Clarabel's objective is itself accurate to ~1e-10 relative (at tol 1e-12), so
                // its excess is known to that much: one QP on `campus` whose P has an eigenvalue
                // near 3e-10 had ½‖·‖²_P 2e-12 above the excess (6e-11).
                let obj_tol = 1e-10 * (1.0 + obj_ref.abs());
                assert!((dp <= 1e-6 || dp * dp <= 2.0 * (excess + obj_tol)) && obj <= obj_ref + 1e-9 * (1.0 + obj_ref.abs()), "U differs by {du:e} (P-norm {dp:e}): {:?} vs Clarabel {:?}; objective {obj} vs {obj_ref}", a.x, u_ref);
            }
            assert!((obj - obj_ref).abs() <= 1e-6 * (1.0 + obj_ref.abs()), "objective {obj} vs Clarabel {obj_ref}");
            assert!(max_slack <= 1e-6, "Clarabel used slack {max_slack} where the fast path certified σ = 0");
            // Warm-started from the recorded solution's active rows: the same optimum.
            let warm = p.active_set_qp(&pm, &q, &rows, &s.active_set).unwrap();
            t.warm_iterations += warm.iterations;
            for i in 0..nu {
                assert!((warm.x[i] - a.x[i]).abs() <= 1e-7, "warm U[{i}] {} vs cold {}", warm.x[i], a.x[i]);
            }
        }
        // The QP with σ = 0 has no point, or a slack would pay: Clarabel's optimum uses slack.
        Err(Failure::Infeasible) => {
            t.infeasible += 1;
            assert!(max_slack > 1e-7, "fast path: infeasible; Clarabel: slack {max_slack}");
            check_elastic(p, &pm, &q, &rows, obj_ref, s_ref, t);
        }
        Err(Failure::NotCertified) if max_slack > 1e-7 => {
            t.slack_pays += 1;
            check_elastic(p, &pm, &q, &rows, obj_ref, s_ref, t);
        }
        Err(Failure::NotPositiveDefinite) => t.not_pd += 1,
        Err(e) => {
            t.other += 1;
            eprintln!("not certified ({e:?}): Clarabel slack {max_slack}, {} rows", rows.len());
        }
    }
}

/// Where the QP needs slack, the elastic path (when it answers) reaches Clarabel's objective to
/// 1e-6 and never undercuts it by more than Clarabel's own accuracy (its point is feasible).
fn check_elastic(p: &NmpcProblem, pm: &nalgebra::DMatrix<f64>, q: &nalgebra::DVector<f64>, rows: &[swarmcover_control::nmpc::QpRow], obj_ref: f64, s_ref: &[f64], t: &mut Tally) {
    let Ok((a, sigma)) = p.active_set_qp_elastic(pm, q, rows, &[]) else { return };
    t.elastic += 1;
    let obj = p.qp_objective(pm, q, &a.x, &sigma);
    assert!((obj - obj_ref).abs() <= 1e-6 * (1.0 + obj_ref.abs()), "elastic objective {obj} vs Clarabel {obj_ref}: σ {sigma:?} vs {s_ref:?}, weights {:?}", p.slack_weight);
    for r in rows {
        let lhs: f64 = (0..3 * p.n_c).map(|i| r.row.a[i] * a.x[i]).sum::<f64>() + r.slack.map_or(0.0, |s| sigma[s]);
        assert!(lhs >= r.row.b - 1e-9, "elastic point violates a row by {}", r.row.b - lhs);
    }
    assert!(sigma.iter().all(|&v| v >= 0.0) && sigma.iter().filter(|&&v| v > 0.0).count() == 1, "{sigma:?}");
}

#[test]
fn fast_path_matches_clarabel_on_recorded_missions() {
    let mut all = Tally::default();
    let runs = [
        ("paper N = 10", ScenarioConfig { n_drones: 10, ..scenario("paper") }, 0, 1500, 15),
        ("paper N = 6", ScenarioConfig { n_drones: 6, ..scenario("paper") }, 1, 3000, 60),
        ("campus N = 6", ScenarioConfig { n_drones: 6, ..scenario("campus") }, 0, 1500, 30),
    ];
    for (name, cfg, seed, steps, every) in runs {
        let mut t = Tally::default();
        for (p, s) in record(&cfg, seed, steps, every) {
            check(&p, &s, &mut t);
        }
        eprintln!("{name}: {t:?}");
        assert!(t.constrained > 50, "{name}: too few constrained QPs recorded ({t:?})");
        // The fast path takes the bulk of what reached Clarabel before, and rarely gives up for
        // numerical reasons. Singular QPs: none on the rectangle; on `campus` 80 of 298 (the
        // recording forces Recovery on a third of its steps, where every queued follower has
        // one pull; `docs/decisions.md`).
        let strict = t.constrained - t.singular;
        assert!(t.singular as f64 <= 0.3 * t.constrained as f64, "{name}: {t:?}");
        assert!(t.certified as f64 >= 0.8 * strict as f64, "{name}: {t:?}");
        assert!(t.other as f64 <= 0.01 * strict as f64, "{name}: {t:?}");
        all.problems += t.problems;
        all.constrained += t.constrained;
        all.certified += t.certified;
        all.flat += t.flat;
        all.warm_iterations += t.warm_iterations;
        all.infeasible += t.infeasible;
        all.slack_pays += t.slack_pays;
        all.elastic += t.elastic;
        all.cold_iterations += t.cold_iterations;
    }
    eprintln!("all: {all:?}");
    // Most QPs that need slack are answered by the elastic path (checked above).
    assert!(all.elastic as f64 >= 0.5 * (all.infeasible + all.slack_pays) as f64, "{all:?}");
}

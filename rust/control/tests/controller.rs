//! Controller-level checks: determinism, errors instead of panics, recorded problems.
use proptest::prelude::*;
use swarmcover::{ScenarioConfig, World};
use swarmcover_control::machine::SwarmState;
use swarmcover_control::nmpc::QpStatus;
use swarmcover_control::keep_out::ZONE_SLACK_WEIGHT;
use swarmcover_control::separation::{collision_rows, Obstacle, ObstacleKind, RowContext, Rows, SlackKind, BUFFER_SLACK_WEIGHT, YIELD_SLACK_WEIGHT};
use swarmcover_control::{ControlError, ReferenceController, Variant};

fn actions(seed: u64, steps: usize, variant: Variant) -> Vec<Vec<[f64; 3]>> {
    let cfg = ScenarioConfig {
        n_drones: 5,
        ..Default::default()
    };
    let mut w = World::new(cfg.clone()).unwrap();
    w.reset(Some(seed));
    let mut c = ReferenceController::new(&cfg, variant).unwrap();
    (0..steps)
        .map(|_| {
            let a = c.act(&w).unwrap();
            w.step(&a).unwrap();
            a
        })
        .collect()
}

#[test]
fn deterministic_bit_for_bit() {
    let a = actions(4, 300, Variant::BandwidthAware);
    let b = actions(4, 300, Variant::BandwidthAware);
    assert_eq!(a, b);
    assert!(a
        .iter()
        .flatten()
        .flatten()
        .all(|v| v.is_finite() && v.abs() <= 1.0 + 1e-12));
    assert_ne!(a, actions(4, 300, Variant::Blind));
}

#[test]
fn mismatched_or_unreset_world_is_an_error() {
    let cfg = ScenarioConfig::default();
    let mut c = ReferenceController::new(&cfg, Variant::BandwidthAware).unwrap();
    let w = World::new(cfg.clone()).unwrap();
    assert!(matches!(c.act(&w), Err(ControlError::World(_))));
    let mut w4 = World::new(ScenarioConfig {
        n_drones: 4,
        ..Default::default()
    })
    .unwrap();
    w4.reset(Some(0));
    assert!(matches!(c.act(&w4), Err(ControlError::World(_))));
    let mut bad = cfg.clone();
    bad.nmpc.n_c = 7;
    assert!(ReferenceController::new(&bad, Variant::BandwidthAware).is_err());
}

#[test]
fn recovery_weights_are_table_one_and_followers_get_chain_neighbours() {
    let cfg = ScenarioConfig {
        n_drones: 4,
        ..Default::default()
    };
    let mut w = World::new(cfg.clone()).unwrap();
    w.reset(Some(0));
    let mut c = ReferenceController::new(&cfg, Variant::BandwidthAware).unwrap();
    for _ in 0..50 {
        let a = c.act(&w).unwrap();
        w.step(&a).unwrap();
    }
    c.set_recording(true);
    c.set_state(SwarmState::Recovery);
    c.act(&w).unwrap();
    let rec = c.recorded();
    assert_eq!(rec[0].0.weights.w_p, 0.0, "the leader waits in S (14)");
    assert_eq!(rec[1].0.weights.w_f, 7.0);
    assert_eq!(rec[1].0.weights.w_u, 0.0, "(15) has no input penalty");
    assert_eq!(rec[1].0.neighbours.len(), 2); // drone 1: leader and drone 2
    assert_eq!(rec[3].0.neighbours.len(), 1); // last drone: its predecessor
    assert!(rec.iter().all(|(_, s)| s.status != QpStatus::Failed));
    // Cost recorded = exact cost at the solution.
    for (p, s) in rec {
        assert!((p.cost(&s.u, &s.slack) - s.cost).abs() <= 1e-12 * (1.0 + s.cost));
    }
}

proptest! {
    /// Drone i solved first with plan ui (its committed trajectory); drone j solved after it:
    /// if j's plan meets its hard rows at k = 1 with σ = 0, the pair is 2·R_safe apart at the
    /// next step, and j's yield row towards i is soft.
    #[test]
    fn committed_rows_imply_separation(ax in 0.0f64..20.0, ay in 0.0f64..20.0, ang in 0.0f64..6.28, d in 3.0f64..8.0,
                                       ui in prop::array::uniform2(-1.0f64..1.0), uj in prop::array::uniform2(-1.0f64..1.0)) {
        let si = [ax, ay, 8.0];
        let sj = [ax + d * ang.cos(), ay + d * ang.sin(), 8.0];
        let traj = |s: [f64; 3], u: [f64; 2]| (1..=5).map(|k| [s[0] + 0.1 * k as f64 * u[0], s[1] + 0.1 * k as f64 * u[1], 8.0]).collect::<Vec<_>>();
        let (ti, pj) = (traj(si, ui), vec![sj; 5]);
        let ctx = RowContext { s0: sj, own_pred: &pj, dt: 0.1, u_max: [1.0, 1.0, 0.1], n_c: 2, id: 2 };
        let mut rows = Rows::default();
        collision_rows(&ctx, &[Obstacle { id: 1, pos: si, traj: &ti, kind: ObstacleKind::Committed }], 2.0, 0.0, &mut rows);
        prop_assert!(rows.kinds.iter().all(|&k| k == SlackKind::Hard));
        let xj = [sj[0] + 0.1 * uj[0], sj[1] + 0.1 * uj[1]];
        let ok = rows.rows.iter().filter(|h| h.k == 1).all(|h| h.n[0] * xj[0] + h.n[1] * xj[1] >= h.c);
        if ok {
            let dist = (ti[0][0] - xj[0]).hypot(ti[0][1] - xj[1]);
            prop_assert!(dist >= 4.0, "{dist}");
        }
        let ctx_i = RowContext { s0: si, own_pred: &ti, ..ctx };
        let mut soft = Rows::default();
        collision_rows(&ctx_i, &[Obstacle { id: 2, pos: sj, traj: &[], kind: ObstacleKind::Yields }], 2.0, 0.0, &mut soft);
        prop_assert!(soft.kinds.iter().all(|&k| k != SlackKind::Hard) && soft.slack_weight.iter().all(|&w| w < 1.0));
    }
}

/// `nmpc.separation_buffer_m`: beside the hard row (5) at k = 1 against a committed drone, a
/// buffer row the buffer further out with a slack that is neither hard nor a yield's and is
/// priced between the yield rows and the zones; the hard rows do not move, and without a
/// buffer there are no buffer rows.
#[test]
fn a_buffer_row_sits_the_buffer_beyond_the_next_steps_hard_row() {
    let (si, sj) = ([10.0, 10.0, 8.0], [14.15, 10.0, 8.0]);
    let ti: Vec<[f64; 3]> = (1..=5).map(|k| [10.0 + 0.1 * k as f64, 10.0, 8.0]).collect();
    let pj = vec![sj; 5];
    let ctx = RowContext { s0: sj, own_pred: &pj, dt: 0.1, u_max: [1.0, 1.0, 0.1], n_c: 2, id: 2 };
    let obstacle = [Obstacle { id: 1, pos: si, traj: &ti, kind: ObstacleKind::Committed }];
    let (mut plain, mut buffered) = (Rows::default(), Rows::default());
    collision_rows(&ctx, &obstacle, 2.0, 0.0, &mut plain);
    collision_rows(&ctx, &obstacle, 2.0, 0.25, &mut buffered);
    assert!(plain.rows.len() == 5 && plain.kinds.iter().all(|&k| k != SlackKind::Buffer));
    let of = |want_buffer: bool| -> Vec<_> {
        buffered.rows.iter().filter(|h| (buffered.kinds[h.slack.unwrap()] == SlackKind::Buffer) == want_buffer).cloned().collect()
    };
    let key = |h: &swarmcover_control::nmpc::HalfPlane| (h.k, h.n, h.c);
    let (hard, buffer) = (of(false), of(true));
    assert_eq!(hard.iter().map(key).collect::<Vec<_>>(), plain.rows.iter().map(key).collect::<Vec<_>>());
    assert!(hard.iter().all(|h| buffered.kinds[h.slack.unwrap()] == SlackKind::Hard));
    assert_eq!(buffer.len(), 1);
    assert_eq!((buffer[0].k, buffer[0].n), (1, hard[0].n));
    assert!((buffer[0].c - hard[0].c - 0.25).abs() < 1e-12, "{} {}", buffer[0].c, hard[0].c);
    let s = buffer[0].slack.unwrap();
    assert!(buffered.kinds[s] != SlackKind::Hard && buffered.slack_weight[s] == BUFFER_SLACK_WEIGHT);
    assert!(YIELD_SLACK_WEIGHT < BUFFER_SLACK_WEIGHT && BUFFER_SLACK_WEIGHT < ZONE_SLACK_WEIGHT);
}

#[test]
fn configs_the_controller_cannot_fly_are_rejected_naming_the_field() {
    let mut cfg = ScenarioConfig::default();
    cfg.nmpc.leader_tracking.w_l = 1.0;
    let e = ReferenceController::new(&cfg, Variant::BandwidthAware).unwrap_err();
    assert!(matches!(&e, ControlError::Config(m) if m.starts_with("nmpc.leader_tracking.w_l")), "{e}");
    let mut cfg = ScenarioConfig::default();
    cfg.nmpc.follower_recovery.w_f = 1e300;
    let e = ReferenceController::new(&cfg, Variant::BandwidthAware).unwrap_err();
    assert!(matches!(&e, ControlError::Config(m) if m.starts_with("nmpc.follower_recovery.w_f")), "{e}");
    let mut cfg = ScenarioConfig::default();
    cfg.nmpc.slack_penalty = 1e200;
    assert!(ReferenceController::new(&cfg, Variant::BandwidthAware).is_err());
}

#[test]
fn extreme_valid_configs_give_finite_actions() {
    // The largest values validation accepts: act() neither fails nor returns NaN.
    let mut cfg = ScenarioConfig { n_drones: 4, ..Default::default() };
    cfg.drones.z_max_m = 1e4;
    for w in [&mut cfg.nmpc.leader_tracking, &mut cfg.nmpc.follower_tracking] {
        w.w_z = swarmcover_control::MAX_WEIGHT;
        w.w_du = swarmcover_control::MAX_WEIGHT;
    }
    cfg.nmpc.follower_tracking.w_l = swarmcover_control::MAX_WEIGHT;
    cfg.nmpc.slack_penalty = swarmcover_control::MAX_SLACK_PENALTY;
    let mut w = World::new(cfg.clone()).unwrap();
    w.reset(Some(0));
    let mut c = ReferenceController::new(&cfg, Variant::BandwidthAware).unwrap();
    for _ in 0..30 {
        let a = c.act(&w).unwrap();
        assert!(a.iter().flatten().all(|v| v.is_finite() && v.abs() <= 1.0 + 1e-9), "{a:?}");
        w.step(&a).unwrap();
    }
}

#[test]
fn the_line_abreast_is_deterministic_and_changes_only_the_formation() {
    let run = |rho: Option<f64>| {
        let mut cfg = ScenarioConfig { n_drones: 5, ..Default::default() };
        cfg.nmpc.line_abreast_rho = rho;
        let mut w = World::new(cfg.clone()).unwrap();
        w.reset(Some(4));
        let mut c = ReferenceController::new(&cfg, Variant::BandwidthAware).unwrap();
        (0..300).map(|_| {
            let a = c.act(&w).unwrap();
            w.step(&a).unwrap();
            a
        }).collect::<Vec<_>>()
    };
    let line = run(Some(0.6));
    assert_eq!(line, run(Some(0.6)));
    assert!(line.iter().flatten().flatten().all(|v| v.is_finite() && v.abs() <= 1.0 + 1e-12));
    let ring = run(None);
    assert_eq!(ring, actions(4, 300, Variant::BandwidthAware));
    assert_ne!(line, ring);
}

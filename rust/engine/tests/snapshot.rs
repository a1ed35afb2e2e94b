//! Snapshots: a restored world continues bit for bit like the uninterrupted one (observations,
//! rewards, infos, metrics, the RNG stream of the next unseeded reset), and a truncated,
//! corrupted, foreign or hostile blob is an error that leaves the world unchanged.

use swarmcover::batch::{BatchWorld, StepOutputs};
use swarmcover::config::ScenarioConfig;
use swarmcover::rng::SimRng;
use swarmcover::snapshot::reseal;
use swarmcover::world::World;
use swarmcover::Error;

fn actions(rng: &mut SimRng, n: usize) -> Vec<[f64; 3]> {
    (0..n).map(|_| [rng.uniform_in(-1.0, 1.2), rng.uniform_in(-1.2, 1.0), rng.uniform_in(-1.0, 1.0)]).collect()
}

/// Everything observable after a step: observations, state, info, metrics (as JSON, bit-exact
/// floats), states.
fn observe(w: &World) -> (Vec<f32>, Vec<f32>, String, String) {
    let mut obs = vec![0f32; w.n_drones() * w.obs_dim()];
    w.observe_all(&mut obs);
    let mut st = vec![0f32; w.state_dim()];
    w.state_into(&mut st);
    let info = format!("{:?} {:?} {:?}", w.last_info(), w.states(), w.geometry());
    (obs, st, info, serde_json::to_string(&w.metrics()).unwrap())
}

/// Steps `w` `steps` times with actions from `rng`, recording every observation.
fn run(w: &mut World, rng: &mut SimRng, steps: usize) -> Vec<(Vec<f32>, Vec<f32>, String, String)> {
    let mut out = Vec::new();
    for _ in 0..steps {
        if w.phase() != swarmcover::world::Phase::Running {
            w.reset(None);
        }
        let a = actions(rng, w.n_drones());
        w.step(&a).unwrap();
        out.push(observe(w));
    }
    out
}

fn check_continuation(cfg: ScenarioConfig, before: usize, after: usize) -> usize {
    let mut a = World::new(cfg.clone()).unwrap();
    a.reset(Some(3));
    let mut rng = SimRng::seed_from_u64(11);
    run(&mut a, &mut rng, before);
    let blob = a.snapshot(b"shell");
    let mut rng_b = rng.clone();
    let ref_run = run(&mut a, &mut rng, after);
    // A fresh world and the same world after it moved on both continue identically.
    let mut b = World::new(cfg).unwrap();
    assert_eq!(b.restore(&blob).unwrap(), b"shell");
    assert_eq!(run(&mut b, &mut rng_b.clone(), after), ref_run);
    assert_eq!(a.restore(&blob).unwrap(), b"shell");
    assert_eq!(run(&mut a, &mut rng_b, after), ref_run);
    // The RNG stream: the next unseeded reset draws the same field and map.
    a.reset(None);
    b.reset(None);
    assert_eq!(observe(&a), observe(&b));
    blob.len()
}

#[test]
fn restored_world_continues_bit_for_bit_paper() {
    let size = check_continuation(ScenarioConfig::default(), 400, 300);
    eprintln!("default-config snapshot after 400 steps: {size} bytes");
    assert!(size < 400_000, "run-length coding keeps a mid-episode blob small ({size} bytes)");
}

#[test]
fn restored_world_continues_bit_for_bit_smooth_field_and_procedural_zones() {
    let mut cfg = ScenarioConfig { n_drones: 4, ..Default::default() };
    cfg.bandwidth.field = serde_json::from_str("\"smooth\"").unwrap();
    check_continuation(cfg, 250, 250);
    let mut cfg = ScenarioConfig { n_drones: 5, ..Default::default() };
    cfg.no_fly_random.count = 3;
    check_continuation(cfg, 300, 200);
}

#[test]
fn restored_world_continues_across_the_episode_end() {
    // A short horizon: the episode ends and unseeded resets follow, in both runs.
    check_continuation(ScenarioConfig { max_cycles: 120, ..Default::default() }, 100, 300);
    check_continuation(ScenarioConfig { max_cycles: 50, ..Default::default() }, 50, 120);
}

#[test]
fn snapshot_before_reset_keeps_the_phase() {
    let a = World::new(ScenarioConfig::default()).unwrap();
    let blob = a.snapshot(&[]);
    let mut b = World::new(ScenarioConfig::default()).unwrap();
    b.reset(Some(1));
    b.restore(&blob).unwrap();
    assert!(matches!(b.step(&[[0.0; 3]; 3]), Err(Error::State(_))));
}

fn message(e: Error) -> String {
    match e {
        Error::Argument { name, message } => {
            assert_eq!(name, "snapshot");
            message
        }
        other => panic!("expected an argument error, got {other:?}"),
    }
}

fn running_world() -> (World, Vec<u8>) {
    let mut w = World::new(ScenarioConfig::default()).unwrap();
    w.reset(Some(5));
    run(&mut w, &mut SimRng::seed_from_u64(2), 150);
    let blob = w.snapshot(b"x");
    run(&mut w, &mut SimRng::seed_from_u64(3), 20);
    (w, blob)
}

#[test]
fn bad_blobs_are_named_errors_and_leave_the_world_unchanged() {
    let (mut w, blob) = running_world();
    let before = observe(&w);
    let mut expect = |b: &[u8], what: &str| {
        let m = message(w.restore(b).unwrap_err());
        assert!(m.contains(what), "{m:?} should mention {what:?}");
    };
    expect(b"hello", "not a swarmcover snapshot");
    expect(&blob[..20], "truncated");
    expect(&blob[..blob.len() - 1], "truncated");
    let mut c = blob.clone();
    c[blob.len() / 2] ^= 0x40;
    expect(&c, "corrupted");
    let mut c = blob.clone();
    c[8] = 9;
    reseal(&mut c);
    expect(&c, "version 9");
    let mut c = blob.clone();
    c[12] = 2;
    expect(&c, "wrong kind");
    let other = World::new(ScenarioConfig { n_drones: 4, ..Default::default() }).unwrap();
    expect(&other.snapshot(&[]), "config mismatch");
    assert_eq!(observe(&w), before);
}

#[test]
fn hostile_blobs_never_panic() {
    // Truncations, random bytes and random payload edits that pass the checksum (resealed):
    // each is an error or a valid state, never a panic; on error the world is unchanged.
    let (mut w, blob) = running_world();
    let before = observe(&w);
    let mut rng = SimRng::seed_from_u64(99);
    for cut in (0..blob.len()).step_by(blob.len() / 97 + 1) {
        assert!(w.restore(&blob[..cut]).is_err());
    }
    for _ in 0..200 {
        let len = (rng.next_u64() % 4096) as usize;
        let mut junk: Vec<u8> = (0..len).map(|_| rng.next_u64() as u8).collect();
        if len > 8 && rng.uniform() < 0.5 {
            junk[..8].copy_from_slice(&blob[..8]);
        }
        assert!(w.restore(&junk).is_err());
    }
    assert_eq!(observe(&w), before);
    for _ in 0..300 {
        let mut c = blob.clone();
        for _ in 0..1 + rng.next_u64() % 4 {
            let i = 29 + (rng.next_u64() as usize) % (blob.len() - 37);
            c[i] = rng.next_u64() as u8;
        }
        reseal(&mut c);
        if w.restore(&c).is_ok() {
            let _ = run(&mut w, &mut rng.clone(), 3);
            w.restore(&blob).unwrap();
        }
    }
}

fn batch_step(b: &mut BatchWorld, acts: &[f32]) -> (Vec<f32>, Vec<f32>, Vec<u8>) {
    let mut out = StepOutputs::new(b);
    b.step(acts, out.buffers()).unwrap();
    let StepOutputs { obs, mut reward, agent_reward, mut terminated, truncated, coverage, .. } = out;
    terminated.extend(truncated);
    reward.extend(coverage);
    reward.extend(agent_reward);
    (obs, reward, terminated)
}

fn batch_run(b: &mut BatchWorld, rng: &mut SimRng, steps: usize) -> Vec<(Vec<f32>, Vec<f32>, Vec<u8>)> {
    let len = b.num_envs() * b.n_drones() * 3;
    (0..steps)
        .map(|_| {
            let a: Vec<f32> = (0..len).map(|_| rng.uniform_in(-1.0, 1.0) as f32).collect();
            batch_step(b, &a)
        })
        .collect()
}

#[test]
fn batch_snapshots_continue_in_lock_step() {
    let mut cfg = ScenarioConfig { max_cycles: 90, ..Default::default() };
    cfg.coverage.cell_m = 0.5;
    let mut a = BatchWorld::new(cfg.clone(), 3, 1).unwrap();
    let mut obs = vec![0f32; 3 * a.n_drones() * a.obs_dim()];
    a.reset(Some(7), &mut obs).unwrap();
    let mut rng = SimRng::seed_from_u64(1);
    batch_run(&mut a, &mut rng, 130);
    let all = a.snapshot(b"all");
    let one = a.snapshot_env(1, b"one").unwrap();
    let expected = batch_run(&mut a, &mut rng.clone(), 150);
    let mut b = BatchWorld::new(cfg.clone(), 3, 2).unwrap();
    assert_eq!(b.restore(&all).unwrap(), b"all");
    assert_eq!(batch_run(&mut b, &mut rng.clone(), 150), expected);
    // One environment: restore env 1 into a batch that moved on, then it matches again.
    let mut c = BatchWorld::new(cfg.clone(), 3, 1).unwrap();
    c.restore(&all).unwrap();
    batch_run(&mut c, &mut SimRng::seed_from_u64(5), 10);
    assert_eq!(c.restore_env(1, &one).unwrap(), b"one");
    let d = {
        let mut d = BatchWorld::new(cfg.clone(), 3, 1).unwrap();
        d.restore(&all).unwrap();
        d
    };
    assert_eq!(observe(c.world(1).unwrap()), observe(d.world(1).unwrap()));
    assert_eq!(c.episode_seed(1).unwrap(), d.episode_seed(1).unwrap());
    assert_eq!(c.episodes_done(1).unwrap(), d.episodes_done(1).unwrap());
    assert!(matches!(c.restore_env(3, &one), Err(Error::Argument { .. })));
    assert!(c.restore(&one).is_err(), "a one-env blob is not a batch blob");
    let small = BatchWorld::new(cfg, 2, 1).unwrap();
    assert!(message(c.restore(&small.snapshot(&[])).unwrap_err()).contains("num_envs"));
}

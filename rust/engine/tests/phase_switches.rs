//! The phase switches the batch bench's `--phases` table times (`swarmcover::phases`, feature
//! `phase-switches`) leave out exactly the phase they name: the prefetches change nothing, a
//! step without its observation leaves the output buffer as it was and every other output as
//! the full step's, and a step without footprint updates covers nothing. One test, since the
//! switches are global to the process. Run by the test command with
//! `cargo test --release -p swarmcover --features phase-switches --test phase_switches`.
#![cfg(feature = "phase-switches")]

use swarmcover::batch::{BatchWorld, StepBuffers};
use swarmcover::config::ScenarioConfig;
use swarmcover::phases::{set, Skip};
use swarmcover::rng::SimRng;

/// A reset batch with its outputs.
struct Run {
    b: BatchWorld,
    obs: Vec<f32>,
    tobs: Vec<f32>,
    rew: Vec<f32>,
    agent_rew: Vec<f32>,
    term: Vec<u8>,
    trunc: Vec<u8>,
    cov: Vec<f32>,
}

impl Run {
    /// M = 320 of N = 3: 960 drones, where a batch step prefetches.
    fn new() -> Run {
        let m = 320;
        let mut b = BatchWorld::new(ScenarioConfig { n_drones: 3, ..Default::default() }, m, 2).unwrap();
        let (n, d) = (b.n_drones(), b.obs_dim());
        let mut obs = vec![0f32; m * n * d];
        b.reset(Some(7), &mut obs).unwrap();
        Run { b, obs, tobs: vec![0f32; m * n * d], rew: vec![0f32; m], agent_rew: vec![0f32; m * n], term: vec![0u8; m], trunc: vec![0u8; m], cov: vec![0f32; m] }
    }

    fn step(&mut self, skip: Skip, actions: &[f32]) {
        set(skip);
        let out = StepBuffers { obs: &mut self.obs, reward: &mut self.rew, agent_reward: &mut self.agent_rew, terminated: &mut self.term, truncated: &mut self.trunc, terminal_obs: &mut self.tobs, coverage: &mut self.cov };
        self.b.step(actions, out).unwrap();
        set(Skip::default());
    }
}

#[test]
fn each_switch_leaves_out_its_phase_only() {
    let mut rng = SimRng::seed_from_u64(3);
    let steps: Vec<Vec<f32>> = (0..12).map(|_| (0..320 * 3 * 3).map(|_| rng.uniform_in(-1.0, 1.0) as f32).collect()).collect();
    let none = Skip::default();
    let no_prefetch = Skip { step_prefetch: true, field_prefetch: true, ..none };

    let (mut full, mut unprefetched) = (Run::new(), Run::new());
    let mut first_cov = None;
    for a in &steps {
        full.step(none, a);
        unprefetched.step(no_prefetch, a);
        assert_eq!(full.obs, unprefetched.obs, "a prefetch changed an observation");
        assert_eq!((&full.rew, &full.cov), (&unprefetched.rew, &unprefetched.cov), "a prefetch changed a reward or the coverage");
        first_cov.get_or_insert_with(|| full.cov.clone());
    }
    let grew = |first: &[f32], last: &[f32]| first.iter().zip(last).all(|(f, l)| l > f);
    assert!(grew(first_cov.as_ref().unwrap(), &full.cov), "the full step covers new ground in every env");

    let (mut full, mut unobserved) = (Run::new(), Run::new());
    let after_reset = unobserved.obs.clone();
    for a in &steps {
        full.step(none, a);
        unobserved.step(Skip { observation: true, ..none }, a);
        assert_eq!(unobserved.obs, after_reset, "a step without its observation wrote one");
        assert_eq!((&full.rew, &full.cov), (&unobserved.rew, &unobserved.cov), "leaving the observation out changed the step");
    }
    assert_ne!(full.obs, after_reset, "the full step observes");

    // Coverage stays at what the reset covered.
    let mut uncovered = Run::new();
    let after_reset = uncovered.obs.clone();
    let mut first_cov = None;
    for a in &steps {
        uncovered.step(Skip { footprint_update: true, ..none }, a);
        assert_eq!(&uncovered.cov, first_cov.get_or_insert_with(|| uncovered.cov.clone()), "a step without footprint updates covered ground");
    }
    assert_ne!(uncovered.obs, after_reset, "the drones still move and are observed");
}

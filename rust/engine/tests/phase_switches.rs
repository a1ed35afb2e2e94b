//! The phase switches the batch bench's `--phases` table times (`swarmcover::phases`, feature
//! `phase-switches`) leave out exactly the phase they name: the prefetches change nothing, a
//! step without its observation leaves the output buffer as it was and every other output as
//! the full step's, and a step without footprint updates covers nothing. One test, since the
//! switches are global to the process. Run by the test command with
//! `cargo test --release -p swarmcover --features phase-switches --test phase_switches`.
#![cfg(feature = "phase-switches")]

use swarmcover::batch::{BatchWorld, StepOutputs};
use swarmcover::config::ScenarioConfig;
use swarmcover::phases::{set, Skip};
use swarmcover::rng::SimRng;

/// M = 320 of N = 3 (960 drones, where a batch step prefetches), reset, with its outputs.
fn batch() -> (BatchWorld, StepOutputs) {
    let mut b = BatchWorld::new(ScenarioConfig { n_drones: 3, ..Default::default() }, 320, 2).unwrap();
    let mut out = StepOutputs::new(&b);
    b.reset(Some(7), &mut out.obs).unwrap();
    (b, out)
}

/// One step of `b` with `skip`'s phases left out.
fn step((b, out): &mut (BatchWorld, StepOutputs), skip: Skip, actions: &[f32]) {
    set(skip);
    b.step(actions, out.buffers()).unwrap();
    set(Skip::NONE);
}

#[test]
fn each_switch_leaves_out_its_phase_only() {
    let mut rng = SimRng::seed_from_u64(3);
    let steps: Vec<Vec<f32>> = (0..12).map(|_| (0..320 * 3 * 3).map(|_| rng.uniform_in(-1.0, 1.0) as f32).collect()).collect();

    let (mut full, mut unprefetched) = (batch(), batch());
    let mut first_cov = None;
    for a in &steps {
        step(&mut full, Skip::NONE, a);
        step(&mut unprefetched, Skip::STEP_PREFETCH | Skip::FIELD_PREFETCH, a);
        assert_eq!(full.1.obs, unprefetched.1.obs, "a prefetch changed an observation");
        assert_eq!((&full.1.reward, &full.1.coverage), (&unprefetched.1.reward, &unprefetched.1.coverage), "a prefetch changed a reward or the coverage");
        first_cov.get_or_insert_with(|| full.1.coverage.clone());
    }
    let grew = |first: &[f32], last: &[f32]| first.iter().zip(last).all(|(f, l)| l > f);
    assert!(grew(first_cov.as_ref().unwrap(), &full.1.coverage), "the full step covers new ground in every env");

    let (mut full, mut unobserved) = (batch(), batch());
    let after_reset = unobserved.1.obs.clone();
    for a in &steps {
        step(&mut full, Skip::NONE, a);
        step(&mut unobserved, Skip::OBSERVATION, a);
        assert_eq!(unobserved.1.obs, after_reset, "a step without its observation wrote one");
        assert_eq!((&full.1.reward, &full.1.coverage), (&unobserved.1.reward, &unobserved.1.coverage), "leaving the observation out changed the step");
    }
    assert_ne!(full.1.obs, after_reset, "the full step observes");

    // Coverage stays at what the reset covered.
    let mut uncovered = batch();
    let after_reset = uncovered.1.obs.clone();
    let mut first_cov = None;
    for a in &steps {
        step(&mut uncovered, Skip::FOOTPRINT_UPDATE, a);
        assert_eq!(&uncovered.1.coverage, first_cov.get_or_insert_with(|| uncovered.1.coverage.clone()), "a step without footprint updates covered ground");
    }
    assert_ne!(uncovered.1.obs, after_reset, "the drones still move and are observed");
}

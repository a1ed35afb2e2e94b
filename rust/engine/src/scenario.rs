//! The scenario layer: rules that plug into the simulation core ([`crate::sim::Sim`]).
//!
//! A scenario is a list of [`Rules`], each a small set of hooks with do-nothing defaults (in the
//! manner of VMAS scenarios and rapier's physics hooks). The core simulates; the rules decide
//! where drones start, what the reward is, what an observation holds, when an episode ends and
//! what extra metrics it reports. [`build`] picks the rules a config asks for.
//!
//! **Adding a feature** is one module under `rules/` plus its config section:
//! 1. add the section to [`crate::config::ScenarioConfig`] (validated in `validate()`, off by
//!    default so the paper scenario stays bit-identical);
//! 2. write `rules/<feature>.rs` with a type implementing [`Rules`]: override only the hooks
//!    it needs (`on_reset` to change the map or the field, `reward` for a reward term,
//!    `obs_blocks` + `write_obs` for observation blocks, `terminated`, `on_step` + `metrics`
//!    for episode metrics);
//! 3. push it in [`build`] when its section is on.
//!
//! The observation layout is data: every block a rule declares gets a name, a size and a
//! description, and `World::observation_layout` lists them in order (the env's docstring and
//! the README tables are generated from it).

use std::collections::BTreeMap;

use crate::config::ScenarioConfig;
use crate::rules;
use crate::sim::{Advance, Sim};

/// One named block of an observation.
#[derive(Clone, Debug, PartialEq)]
pub struct ObsBlock {
    pub name: &'static str,
    pub len: usize,
    pub description: String,
}

impl ObsBlock {
    pub fn new(name: &'static str, len: usize, description: impl Into<String>) -> ObsBlock {
        ObsBlock { name, len, description: description.into() }
    }
}

/// What an observation writer may read besides the core.
#[derive(Clone, Copy, Debug)]
pub struct ObsFrame<'a> {
    pub sim: &'a Sim,
    /// Every drone's frontier target (see [`crate::frontier`]).
    pub frontier: &'a [Option<[f64; 2]>],
    pub max_cycles: u64,
}

/// Hooks of one scenario rule. Every method has a do-nothing default.
pub trait Rules: std::fmt::Debug + Send + Sync {
    /// A short name (for errors and docs).
    fn name(&self) -> &'static str;

    /// At reset, after the bandwidth field is drawn and before the drones are placed: may
    /// change the episode's map ([`Sim::set_map`]) using the episode's RNG.
    fn on_reset(&mut self, _sim: &mut Sim) {}

    /// Start positions (x, y) of the drones; the first rule that returns some wins.
    fn spawn(&self, _sim: &Sim) -> Option<Vec<[f64; 2]>> {
        None
    }

    /// After the start positions are chosen (`starts`, one per drone), before the drones are
    /// placed: may keep drones out of the mission at the start by clearing their entry of
    /// `active` (all `true` on entry; e.g. spare drones waiting on the ground).
    fn on_spawn(&mut self, _sim: &Sim, _starts: &[[f64; 2]], _active: &mut [bool]) {}

    /// The drones' launch points (x, y), metres, if this rule has them (the battery's homes).
    fn launch_points(&self) -> Option<&[[f64; 2]]> {
        None
    }

    /// This rule's term of the team reward for the step just taken.
    fn reward(&self, _sim: &Sim, _step: &Advance) -> f64 {
        0.0
    }

    /// Adds this rule's per-drone reward to `out` (one entry per drone), used when
    /// `reward.mode` is `individual` or `mixed`. The default gives every drone this rule's team
    /// term; a rule whose terms belong to single drones overrides it.
    fn agent_rewards(&self, sim: &Sim, step: &Advance, out: &mut [f64]) {
        let r = self.reward(sim, step);
        if r != 0.0 {
            out.iter_mut().for_each(|o| *o += r);
        }
    }

    /// Whether the episode is over (any rule may end it).
    fn terminated(&self, _sim: &Sim) -> bool {
        false
    }

    /// The observation blocks this rule writes, in order.
    fn obs_blocks(&self) -> Vec<ObsBlock> {
        Vec::new()
    }

    /// Writes this rule's blocks of drone `k`, in the order of [`Rules::obs_blocks`], into
    /// `out` (their summed length; a rule's blocks are contiguous in the layout); every value
    /// in [−1, 1]. One call per rule and drone keeps the per-drone cost of the layout flat.
    fn write_obs(&self, _frame: &ObsFrame<'_>, _k: usize, _out: &mut [f32]) {}

    /// Before every step, after the actions are checked: may take drones out of the mission or
    /// into it ([`Sim::set_active`]), e.g. failures and batteries.
    fn before_step(&mut self, _sim: &mut Sim) {}

    /// After every step (accumulate metrics).
    fn on_step(&mut self, _sim: &Sim, _step: &Advance) {}

    /// After every step's `on_step`: may change core flags that do not touch the step's geometry
    /// (the battery's returning flags, so the leader's role passes in the step the charge
    /// crosses the reserve).
    fn after_step(&mut self, _sim: &mut Sim) {}

    /// Extra episode metrics, by name.
    fn metrics(&self, _sim: &Sim, _out: &mut BTreeMap<String, f64>) {}

    /// Before every step: adds the velocity the air gives each drone this step (m/s) to `out`,
    /// which (3) adds to the commanded velocity; returns whether it added anything (a step no
    /// rule disturbs integrates the commanded velocity alone, bit for bit).
    fn air_velocity(&mut self, _sim: &Sim, _out: &mut [[f64; 3]]) -> bool {
        false
    }

    /// After every reset and step: adds this rule's measurement error to the positions that
    /// observations and controllers see (`measured` holds the true positions on entry, plus the
    /// errors of the rules before).
    fn measure(&self, _measured: &mut [[f64; 3]]) {}

    /// Number of values of episode state this rule keeps besides what `on_reset` rebuilds
    /// (state that evolves in the step hooks); snapshots store them.
    fn episode_state_len(&self) -> usize {
        0
    }

    /// Appends the [`Rules::episode_state_len`] values of that state to `out`.
    fn save_episode_state(&self, _out: &mut Vec<f64>) {}

    /// Installs values from [`Rules::save_episode_state`] (the right number, all finite).
    fn load_episode_state(&mut self, _values: &[f64]) {}

    /// After a snapshot's state is installed: may set core state derived from this rule's
    /// episode state (the battery's returning flags) that the snapshot does not store.
    fn on_restore(&mut self, _sim: &mut Sim) {}
}

/// The rules a config asks for, in hook order.
pub fn build(cfg: &ScenarioConfig) -> Vec<Box<dyn Rules>> {
    let mut out: Vec<Box<dyn Rules>> = vec![Box::new(rules::paper::PaperRules::new(cfg))];
    if cfg.no_fly_random.count > 0 {
        out.push(Box::new(rules::procedural_zones::ProceduralZones::new(cfg)));
    }
    if rules::keep_out::enabled(cfg) {
        out.push(Box::new(rules::keep_out::KeepOutRules::new(cfg)));
    }
    if rules::wind::enabled(cfg) {
        out.push(Box::new(rules::wind::WindRules::new(cfg)));
    }
    if rules::failures::enabled(cfg) {
        out.push(Box::new(rules::failures::FailureRules::new(cfg)));
    }
    if rules::battery::enabled(cfg) {
        out.push(Box::new(rules::battery::BatteryRules::new(cfg)));
    }
    if rules::comm_range::enabled(cfg) {
        out.push(Box::new(rules::comm_range::CommRangeRules::new(cfg)));
    }
    out
}

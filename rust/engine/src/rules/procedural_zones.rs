//! `[no_fly_random]`: a new layout of keep-out zones at every reset, drawn from the episode's
//! RNG after the bandwidth field (see [`crate::map::procedural`] for the generator and its
//! guarantees). Metric: `zones_placed` (the validated config places them all for its probe
//! seeds; a layout that could not place every zone says so here).

use std::collections::BTreeMap;

use crate::config::ScenarioConfig;
use crate::map::procedural;
use crate::scenario::Rules;
use crate::sim::Sim;

#[derive(Debug)]
pub struct ProceduralZones {
    cfg: ScenarioConfig,
    placed: usize,
}

impl ProceduralZones {
    pub fn new(cfg: &ScenarioConfig) -> ProceduralZones {
        ProceduralZones { cfg: cfg.clone(), placed: 0 }
    }
}

impl Rules for ProceduralZones {
    fn name(&self) -> &'static str {
        "procedural_zones"
    }

    fn on_reset(&mut self, sim: &mut Sim) {
        let (map, placed) = procedural::draw(&self.cfg, &sim.base_map, &mut sim.rng);
        self.placed = placed;
        sim.set_map(map);
    }

    fn metrics(&self, _sim: &Sim, out: &mut BTreeMap<String, f64>) {
        out.insert("zones_placed".into(), self.placed as f64);
    }
}

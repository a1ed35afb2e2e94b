//! Scenario rules, one module each (see [`crate::scenario`] for the hooks and how to add one).
//!
//! | module | on when | what |
//! |---|---|---|
//! | [`paper`] | always | the paper's task: start grid, team reward, coverage target, base observation |
//! | [`procedural_zones`] | `no_fly_random.count > 0` | new keep-out zones at every reset |
//! | [`keep_out`] | the map has more than the rectangle (or `observation.keep_out`) | keep-out observation blocks |
//! | [`wind`] | `[wind]` is not all zeros | mean wind and gusts added to (3); GPS error on observed positions |
//! | [`failures`] | `[failures]` has a schedule or a hazard rate | drones fail and leave the mission |
//! | [`battery`] | `battery.capacity_wh > 0` | energy drain (rotary-wing power model), reserve, return home, losses, spares |
//! | [`comm_range`] | `comm_range_m` is set | neighbours out of range invisible (zeros + mask); range-graph and lost-frame metrics |

pub mod battery;
pub mod comm_range;
pub mod failures;
pub mod keep_out;
pub mod paper;
pub mod procedural_zones;
pub mod wind;

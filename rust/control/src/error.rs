//! The controller's error type: bad input is an `Err`, never a panic.

use thiserror::Error;

#[derive(Debug, Clone, PartialEq, Error)]
pub enum ControlError {
    /// The scenario config is invalid (the engine's error, naming the field).
    #[error("{0}")]
    Engine(swarmcover::Error),
    /// The config is valid for the engine but not for the controller.
    #[error("invalid config: {0}")]
    Config(String),
    /// The world passed to `act` does not match the controller (size, state).
    #[error("world mismatch: {0}")]
    World(String),
    /// The planner finds no cover for the map (the free space holds no footprint at z_min), or
    /// the map is too large for its grids.
    #[error("no plan: {0}")]
    Plan(String),
    /// An NMPC problem has inconsistent or non-finite data.
    #[error("invalid NMPC problem: {0}")]
    Problem(String),
}

impl From<swarmcover::Error> for ControlError {
    fn from(e: swarmcover::Error) -> Self {
        ControlError::Engine(e)
    }
}

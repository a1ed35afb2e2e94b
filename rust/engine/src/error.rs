//! The engine's error type. Every fallible public function returns [`Error`]; the binding maps
//! each variant to one Python exception class (see `swarmcover.errors`), so nothing in the engine
//! ever panics on user input.

use thiserror::Error as ThisError;

/// Errors of the swarmcover engine, one variant per kind of misuse.
#[derive(Debug, Clone, PartialEq, ThisError)]
pub enum Error {
    /// A scenario configuration field is missing a valid value, is unknown or does not parse.
    /// `field` is the dotted path, for example `drones.z_min_m`.
    #[error("invalid config field `{field}`: {message}")]
    Config { field: String, message: String },
    /// An action given for one agent is unusable (NaN, infinite, wrong length).
    /// `agent` is the agent index (0 is the leader).
    #[error("invalid action for agent {agent}: {message}")]
    Action { agent: usize, message: String },
    /// The call does not fit the episode's state (step before reset, step after the end).
    #[error("{0}")]
    State(String),
    /// A buffer or batch argument has the wrong size.
    #[error("invalid argument `{name}`: {message}")]
    Argument { name: String, message: String },
}

impl Error {
    pub fn config(field: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Config { field: field.into(), message: message.into() }
    }
    pub fn argument(name: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Argument { name: name.into(), message: message.into() }
    }
}

/// Result alias of the engine.
pub type Result<T, E = Error> = std::result::Result<T, E>;

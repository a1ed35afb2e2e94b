//! The two-state machine Tracking T / Recovery S (paper §II-C, SPEC §2).
//!
//! The paper switches to S "if the risk of detachment exceeds a certain threshold" without
//! defining the risk. SPEC §2 decision: ρ_ij = ‖X_i − X_j‖ / (R_i + R_j) (R = L/2) over the
//! chain edges of §2.3 and every follower–leader pair; T→S when max ρ_ij > ρ_enter (0.8),
//! S→T when max ρ_ij < ρ_exit (0.6). ρ = 1 is the distance at which two footprints stop
//! overlapping along an axis; the nominal target is ρ = r = 0.4.

use serde::{Deserialize, Serialize};

/// The swarm state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SwarmState {
    /// T: the leader tracks the planner, followers track the leader.
    Tracking,
    /// S: the leader waits, followers gather along the chain.
    Recovery,
}

/// Hysteresis on the largest detachment ratio.
#[derive(Clone, Debug)]
pub struct StateMachine {
    pub rho_enter: f64,
    pub rho_exit: f64,
    pub state: SwarmState,
    pub last_rho: f64,
}

/// max ρ_ij over the chain edges and follower–leader pairs, for planar positions `xy` and
/// footprint half-sides `half` (R_i).
pub fn max_detachment(xy: &[[f64; 2]], half: &[f64]) -> f64 {
    let n = xy.len();
    let rho = |i: usize, j: usize| {
        let d = ((xy[i][0] - xy[j][0]).powi(2) + (xy[i][1] - xy[j][1]).powi(2)).sqrt();
        d / (half[i] + half[j]).max(1e-9)
    };
    let mut m: f64 = 0.0;
    for i in 1..n {
        m = m.max(rho(i, 0));
        m = m.max(rho(i - 1, i));
    }
    m
}

impl StateMachine {
    pub fn new(rho_enter: f64, rho_exit: f64) -> Self {
        StateMachine {
            rho_enter,
            rho_exit,
            state: SwarmState::Tracking,
            last_rho: 0.0,
        }
    }
    pub fn reset(&mut self) {
        self.state = SwarmState::Tracking;
        self.last_rho = 0.0;
    }
    /// Updates the state from the current max ρ and returns it.
    pub fn update(&mut self, max_rho: f64) -> SwarmState {
        self.last_rho = max_rho;
        self.state = match self.state {
            SwarmState::Tracking if max_rho > self.rho_enter => SwarmState::Recovery,
            SwarmState::Recovery if max_rho < self.rho_exit => SwarmState::Tracking,
            s => s,
        };
        self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hysteresis() {
        let mut m = StateMachine::new(0.8, 0.6);
        assert_eq!(m.update(0.7), SwarmState::Tracking);
        assert_eq!(m.update(0.81), SwarmState::Recovery);
        assert_eq!(m.update(0.7), SwarmState::Recovery);
        assert_eq!(m.update(0.59), SwarmState::Tracking);
        assert_eq!(m.update(0.79), SwarmState::Tracking);
    }

    #[test]
    fn detachment_uses_chain_and_leader_pairs_only() {
        // Drones 1 and 3 are far apart but neither pair is an edge (3 is near 2, 2 near 0).
        let xy = [[0.0, 0.0], [5.0, 0.0], [0.0, 5.0], [0.0, 8.0]];
        let half = [5.0; 4];
        let m = max_detachment(&xy, &half);
        // Edges: (1,0)=0.5, (2,0)=0.5, (3,0)=0.8, (0,1)=0.5, (1,2)=~0.707, (2,3)=0.3
        assert!((m - 0.8).abs() < 1e-12, "{m}");
    }
}

//! The two-state machine Tracking T / Recovery S (paper §II-C, SPEC §2).
//!
//! The paper switches to S "if the risk of detachment exceeds a certain threshold" without
//! defining the risk. SPEC §2 decision: ρ_ij = ‖X_i − X_j‖ / (R_i + R_j) (R = L/2) over the
//! chain edges of §2.3 and every follower–leader pair; T→S when max ρ_ij > ρ_enter (0.8),
//! S→T when max ρ_ij < ρ_exit (0.6). ρ < 1 implies that the two (axis-aligned, square)
//! footprints overlap; the nominal target is ρ = r = 0.4.
//!
//! **Departure.** The SPEC's pairs (chain edges and every follower–leader pair) kept N = 10 in
//! Recovery for almost the whole mission (`docs/decisions.md`). What detachment endangers is
//! stitching, i.e. a connected footprint-overlap graph, and
//! ρ_ij < 1 implies that footprints i and j overlap. The default
//! [`DetachmentPairs::SpanningTree`] therefore takes the bottleneck of the minimum spanning tree
//! over all pairs (the smallest threshold at which the ρ-graph is connected, whatever the chain
//! order); J_f keeps the chain graph of §2.3. [`DetachmentPairs::ChainAndLeader`] is SPEC §2 as
//! written, [`DetachmentPairs::Chain`] the chain alone.

use serde::{Deserialize, Serialize};

/// The swarm state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SwarmState {
    /// T: the leader tracks the planner, followers track the leader.
    Tracking,
    /// S: the leader waits, followers gather along the chain.
    Recovery,
}

/// Which pairs the detachment ratio is taken over.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum DetachmentPairs {
    /// The bottleneck of the minimum spanning tree over all pairs (default): the swarm is
    /// "attached" when some tree of pairs, each within its threshold, connects every drone.
    SpanningTree,
    /// The chain edges (i − 1, i) of §2.3.
    Chain,
    /// The chain edges and every follower–leader pair (SPEC §2 as written).
    ChainAndLeader,
}

/// Hysteresis on the largest detachment ratio.
#[derive(Clone, Debug)]
pub struct StateMachine {
    pub rho_enter: f64,
    pub rho_exit: f64,
    pub state: SwarmState,
    pub last_rho: f64,
}

/// max ρ_ij over the chain edges (and, with [`DetachmentPairs::ChainAndLeader`], the
/// follower–leader pairs), for planar positions `xy` and footprint half-sides `half` (R_i).
pub fn max_detachment(xy: &[[f64; 2]], half: &[f64], pairs: DetachmentPairs) -> f64 {
    let n = xy.len();
    let rho = |i: usize, j: usize| {
        let d = ((xy[i][0] - xy[j][0]).powi(2) + (xy[i][1] - xy[j][1]).powi(2)).sqrt();
        d / (half[i] + half[j]).max(1e-9)
    };
    let mut m: f64 = 0.0;
    for i in 1..n {
        if pairs == DetachmentPairs::ChainAndLeader {
            m = m.max(rho(i, 0));
        }
        m = m.max(rho(i - 1, i));
    }
    m
}

/// Band above the safety floor 2R_safe/(R_i + R_j) below which a pair counts as gathered.
pub const SAFETY_BAND: f64 = 0.1;

/// Per-pair thresholds (enter_ij, exit_ij) with the safety floor ρ_s = 2R_safe/(R_i + R_j):
/// exit_ij = max(ρ_exit, ρ_s + [`SAFETY_BAND`]), enter_ij = max(ρ_enter, exit_ij + ρ_enter − ρ_exit).
///
/// **Departure.** (5) forbids ρ_ij < ρ_s (0.577 at z = 6 m), so the SPEC's S→T at ρ < 0.6
/// would leave a 0.16 m band above the safety distance (`docs/decisions.md`); the thresholds
/// sit above the floor. At z_max they are the SPEC's (ρ_s = 0.23).
pub fn pair_thresholds(rho_enter: f64, rho_exit: f64, r_safe: f64, r_sum: f64) -> (f64, f64) {
    let floor = 2.0 * r_safe / r_sum.max(1e-9);
    let exit = rho_exit.max(floor + SAFETY_BAND);
    (rho_enter.max(exit + rho_enter - rho_exit), exit)
}

/// Over the detachment pairs: (max ρ_ij, max (ρ_ij − enter_ij), max (ρ_ij − exit_ij)).
pub fn detachment_excess(
    xy: &[[f64; 2]],
    half: &[f64],
    pairs: DetachmentPairs,
    rho_enter: f64,
    rho_exit: f64,
    r_safe: f64,
) -> (f64, f64, f64) {
    let n = xy.len();
    let (mut m, mut en, mut ex) = (0.0f64, f64::NEG_INFINITY, f64::NEG_INFINITY);
    let mut visit = |i: usize, j: usize| {
        let d = ((xy[i][0] - xy[j][0]).powi(2) + (xy[i][1] - xy[j][1]).powi(2)).sqrt();
        let rs = (half[i] + half[j]).max(1e-9);
        let rho = d / rs;
        let (te, tx) = pair_thresholds(rho_enter, rho_exit, r_safe, rs);
        m = m.max(rho);
        en = en.max(rho - te);
        ex = ex.max(rho - tx);
    };
    if pairs == DetachmentPairs::SpanningTree {
        return spanning_tree_excess(xy, half, rho_enter, rho_exit, r_safe);
    }
    for i in 1..n {
        if pairs == DetachmentPairs::ChainAndLeader {
            visit(i, 0);
        }
        visit(i - 1, i);
    }
    (m, en, ex)
}

/// Bottleneck (largest edge) of the minimum spanning tree of the complete graph with edge
/// weights `w(i, j)` (Prim, O(N²)); 0 for N ≤ 1.
pub fn mst_bottleneck(n: usize, w: impl Fn(usize, usize) -> f64) -> f64 {
    if n <= 1 {
        return 0.0;
    }
    let mut in_tree = vec![false; n];
    let mut best = vec![f64::INFINITY; n];
    in_tree[0] = true;
    for j in 1..n {
        best[j] = w(0, j);
    }
    let mut bottleneck = f64::NEG_INFINITY;
    for _ in 1..n {
        let (mut k, mut bk) = (usize::MAX, f64::INFINITY);
        for j in 0..n {
            if !in_tree[j] && (best[j] < bk || k == usize::MAX) {
                k = j;
                bk = best[j];
            }
        }
        in_tree[k] = true;
        bottleneck = bottleneck.max(bk);
        for j in 0..n {
            if !in_tree[j] {
                best[j] = best[j].min(w(k, j));
            }
        }
    }
    bottleneck
}

fn spanning_tree_excess(
    xy: &[[f64; 2]],
    half: &[f64],
    rho_enter: f64,
    rho_exit: f64,
    r_safe: f64,
) -> (f64, f64, f64) {
    let n = xy.len();
    let pair = |i: usize, j: usize| {
        let d = ((xy[i][0] - xy[j][0]).powi(2) + (xy[i][1] - xy[j][1]).powi(2)).sqrt();
        let rs = (half[i] + half[j]).max(1e-9);
        let (te, tx) = pair_thresholds(rho_enter, rho_exit, r_safe, rs);
        (d / rs, te, tx)
    };
    let m = mst_bottleneck(n, |i, j| pair(i, j).0);
    let en = mst_bottleneck(n, |i, j| {
        let (r, te, _) = pair(i, j);
        r - te
    });
    let ex = mst_bottleneck(n, |i, j| {
        let (r, _, tx) = pair(i, j);
        r - tx
    });
    (
        m.max(0.0),
        if n <= 1 { f64::NEG_INFINITY } else { en },
        if n <= 1 { f64::NEG_INFINITY } else { ex },
    )
}

#[cfg(test)]
mod mst_tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The MST bottleneck is the smallest threshold at which the graph is connected
        /// (checked against union-find over the sorted edges).
        #[test]
        fn bottleneck_is_the_connectivity_threshold(pts in prop::collection::vec((0.0f64..50.0, 0.0f64..50.0), 2..9)) {
            let n = pts.len();
            let d = |i: usize, j: usize| ((pts[i].0 - pts[j].0).powi(2) + (pts[i].1 - pts[j].1).powi(2)).sqrt();
            let b = mst_bottleneck(n, d);
            let mut edges: Vec<(f64, usize, usize)> = (0..n).flat_map(|i| (i + 1..n).map(move |j| (i, j))).map(|(i, j)| (d(i, j), i, j)).collect();
            edges.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut parent: Vec<usize> = (0..n).collect();
            fn find(p: &mut Vec<usize>, a: usize) -> usize { if p[a] == a { a } else { let r = find(p, p[a]); p[a] = r; r } }
            let mut comps = n;
            let mut thr = 0.0;
            for (w, i, j) in edges {
                let (a, c) = (find(&mut parent, i), find(&mut parent, j));
                if a != c { parent[a] = c; comps -= 1; thr = w; }
                if comps == 1 { break; }
            }
            prop_assert!((b - thr).abs() < 1e-12);
        }
    }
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
    /// Updates the state from per-pair excesses over the thresholds (see [`detachment_excess`]):
    /// T→S when some pair exceeds its enter threshold, S→T when every pair is below its exit one.
    pub fn update_excess(
        &mut self,
        max_rho: f64,
        enter_excess: f64,
        exit_excess: f64,
    ) -> SwarmState {
        self.last_rho = max_rho;
        self.state = match self.state {
            SwarmState::Tracking if enter_excess > 0.0 => SwarmState::Recovery,
            SwarmState::Recovery if exit_excess < 0.0 => SwarmState::Tracking,
            s => s,
        };
        self.state
    }

    /// Updates the state from the current max ρ (uniform thresholds) and returns it.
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
    fn safety_floor_raises_thresholds_only_at_low_altitude() {
        let tan = 30f64.to_radians().tan();
        let (e, x) = pair_thresholds(0.8, 0.6, 2.0, 2.0 * 15.0 * tan);
        assert_eq!((e, x), (0.8, 0.6));
        let (e, x) = pair_thresholds(0.8, 0.6, 2.0, 2.0 * 6.0 * tan);
        assert!(
            (x - (4.0 / (12.0 * tan) + 0.1)).abs() < 1e-12
                && (e - x - 0.2).abs() < 1e-12
                && e < 1.0
        );
        // Two drones 4.2 m apart at 6 m: gathered (exit), though ρ = 0.61 > 0.6.
        let xy = [[0.0, 0.0], [4.2, 0.0]];
        let half = [6.0 * tan; 2];
        let (m, en, ex) = detachment_excess(&xy, &half, DetachmentPairs::Chain, 0.8, 0.6, 2.0);
        assert!(m > 0.6 && ex < 0.0 && en < 0.0);
    }

    #[test]
    fn detachment_pairs() {
        // Drones 1 and 3 are far apart but neither pair is an edge (3 is near 2, 2 near 0).
        let xy = [[0.0, 0.0], [5.0, 0.0], [0.0, 5.0], [0.0, 8.0]];
        let half = [5.0; 4];
        let m = max_detachment(&xy, &half, DetachmentPairs::ChainAndLeader);
        // Edges: (1,0)=0.5, (2,0)=0.5, (3,0)=0.8, (0,1)=0.5, (1,2)=~0.707, (2,3)=0.3
        assert!((m - 0.8).abs() < 1e-12, "{m}");
        let m = max_detachment(&xy, &half, DetachmentPairs::Chain);
        assert!((m - 0.5f64.sqrt()).abs() < 1e-12, "{m}");
        // Spanning tree: 0-1 (0.5), 0-2 (0.5), 2-3 (0.3) → bottleneck 0.5.
        let (m, _, _) = detachment_excess(&xy, &half, DetachmentPairs::SpanningTree, 0.8, 0.6, 0.0);
        assert!((m - 0.5).abs() < 1e-12, "{m}");
    }
}

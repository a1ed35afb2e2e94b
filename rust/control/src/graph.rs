//! The communication graph of J_f (16), paper §II-C / SPEC §2.3: a chain (a tree with N nodes
//! and N − 1 edges). Agent 2 receives from the leader and exchanges with agent 3; agent i
//! exchanges with i − 1 and i + 1; the last agent with its predecessor. 0-based here: drone 1's
//! neighbours are {0, 2}, drone i's are {i − 1, i + 1}, the last drone's {N − 2}. The leader
//! has no J_f (it does not follow anyone).

/// N_i of (16) for drone `i` in a swarm of `n`, in ascending order (deterministic).
pub fn chain_neighbours(i: usize, n: usize) -> Vec<usize> {
    if i == 0 || i >= n {
        return vec![];
    }
    let mut v = vec![i - 1];
    if i + 1 < n {
        v.push(i + 1);
    }
    v
}

/// The undirected chain edges (i − 1, i), i = 1…N − 1.
pub fn chain_edges(n: usize) -> Vec<(usize, usize)> {
    (1..n).map(|i| (i - 1, i)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chain_is_a_tree() {
        for n in 1..12 {
            let e = chain_edges(n);
            assert_eq!(e.len(), n.saturating_sub(1));
            for i in 1..n {
                let nb = chain_neighbours(i, n);
                assert!(nb.contains(&(i - 1)));
                assert_eq!(nb.len(), if i + 1 < n { 2 } else { 1 });
            }
            assert!(chain_neighbours(0, n).is_empty());
        }
        assert_eq!(chain_neighbours(1, 4), vec![0, 2]);
        assert_eq!(chain_neighbours(3, 4), vec![2]);
    }
}

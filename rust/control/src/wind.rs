//! A wind observer with feed-forward (offset-free MPC for a single integrator): the NMPC plans
//! the drone's net velocity v with its still-air model s(k+1) = s(k) + T_s·v, and the drone is
//! commanded u = v − ŵ, where ŵ estimates the air's velocity from the measured motion:
//!
//! ŵ ← ŵ + (T_s/τ)·((ŝ(k) − ŝ(k−1))/T_s − u(k−1) − ŵ)   (horizontal axes only),
//!
//! a first-order low-pass of the velocity the commands do not explain (τ = `nmpc.wind_observer_tau_s`;
//! GPS error enters the differences, the low-pass averages it). Off unless that field is set:
//! the paper's controller has no disturbance model.

/// The observer's state for a swarm.
#[derive(Clone, Debug)]
pub struct WindObserver {
    /// T_s/τ, the low-pass gain.
    gain: f64,
    dt_s: f64,
    est: Vec<[f64; 2]>,
    /// The step and measured positions of the previous `observe`.
    prev: Option<(u64, Vec<[f64; 3]>)>,
    /// Each drone's last command, m/s (after the input bounds).
    sent: Vec<[f64; 3]>,
}

impl WindObserver {
    pub fn new(n: usize, dt_s: f64, tau_s: f64) -> WindObserver {
        WindObserver { gain: (dt_s / tau_s).min(1.0), dt_s, est: vec![[0.0; 2]; n], prev: None, sent: vec![[0.0; 3]; n] }
    }

    /// Forgets the episode.
    pub fn reset(&mut self) {
        self.est.iter_mut().for_each(|e| *e = [0.0; 2]);
        self.prev = None;
        self.sent.iter_mut().for_each(|s| *s = [0.0; 3]);
    }

    /// Updates the estimates from the measured positions at world step `step` (only across a
    /// single step: the previous command is what moved the drone).
    pub fn observe(&mut self, step: u64, measured: &[[f64; 3]]) {
        if let Some((last, prev)) = &self.prev {
            if step == last + 1 {
                for ((e, (s, p)), u) in self.est.iter_mut().zip(measured.iter().zip(prev)).zip(&self.sent) {
                    for a in 0..2 {
                        let unexplained = (s[a] - p[a]) / self.dt_s - u[a];
                        e[a] += self.gain * (unexplained - e[a]);
                    }
                }
            }
        }
        self.prev = Some((step, measured.to_vec()));
    }

    /// The command for drone `i` that yields the net velocity `v` under the estimated wind,
    /// within the input bounds `u_max`; remembered for the next `observe`.
    pub fn command(&mut self, i: usize, v: [f64; 3], u_max: &[f64; 3]) -> [f64; 3] {
        let e = self.est[i];
        let u = [(v[0] - e[0]).clamp(-u_max[0], u_max[0]), (v[1] - e[1]).clamp(-u_max[1], u_max[1]), v[2]];
        self.sent[i] = u;
        u
    }

    /// The current estimates (east, north), m/s.
    pub fn estimates(&self) -> &[[f64; 2]] {
        &self.est
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_steady_wind_is_estimated_and_cancelled() {
        let (dt, w) = (0.1, [0.8, -0.3]);
        let mut o = WindObserver::new(1, dt, 1.0);
        let mut s = [[0.0, 0.0, 10.0]];
        for k in 0..200 {
            o.observe(k, &s);
            let u = o.command(0, [0.2, 0.0, 0.0], &[5.0, 5.0, 0.1]);
            s[0][0] += dt * (u[0] + w[0]);
            s[0][1] += dt * (u[1] + w[1]);
        }
        let e = o.estimates()[0];
        assert!((e[0] - w[0]).abs() < 1e-3 && (e[1] - w[1]).abs() < 1e-3, "{e:?}");
        // The net velocity is what the NMPC asked for.
        let before = s[0];
        o.observe(200, &s);
        let u = o.command(0, [0.2, 0.0, 0.0], &[5.0, 5.0, 0.1]);
        assert!((u[0] + w[0] - 0.2).abs() < 1e-3 && (u[1] + w[1]).abs() < 1e-3, "{u:?} {before:?}");
    }
}

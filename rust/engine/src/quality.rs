//! Video quality model (SPEC §1). The paper only says quality is a bounded, increasing function
//! of the bitrate and that flying lower gives more detail; we model it through the ground bit
//! density ρ = b / L(z)² (kbit/s per m² of ground).

use crate::config::{QualityConfig, QualityKind};

/// A quality model q(b, L) ∈ [0, 1), increasing in b and decreasing in L.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum QualityModel {
    /// q = 1 − exp(−ρ/ρ₀).
    Exponential { rho0_kbps_per_m2: f64 },
    /// q = ρ/(ρ + ρ₀).
    Saturating { rho0_kbps_per_m2: f64 },
}

impl QualityModel {
    pub fn from_config(c: &QualityConfig) -> Self {
        match c.model {
            QualityKind::Exponential => QualityModel::Exponential { rho0_kbps_per_m2: c.rho0_kbps_per_m2 },
            QualityKind::Saturating => QualityModel::Saturating { rho0_kbps_per_m2: c.rho0_kbps_per_m2 },
        }
    }

    /// Quality of a frame streamed at `b_kbps` from a footprint of side `side_m`.
    ///
    /// ```
    /// use swarmcover::quality::QualityModel;
    /// let q = QualityModel::Exponential { rho0_kbps_per_m2: 10.0 };
    /// let low_and_poor = q.quality(500.0, 17.32);   // 15 m over a 500 kbit/s cell
    /// assert!((low_and_poor - 0.154).abs() < 0.01);
    /// assert!(q.quality(500.0, 6.93) > low_and_poor); // flying lower helps
    /// ```
    #[inline]
    pub fn quality(&self, b_kbps: f64, side_m: f64) -> f64 {
        let rho = b_kbps.max(0.0) / (side_m * side_m).max(1e-12);
        match *self {
            QualityModel::Exponential { rho0_kbps_per_m2 } => 1.0 - (-rho / rho0_kbps_per_m2).exp(),
            QualityModel::Saturating { rho0_kbps_per_m2 } => rho / (rho + rho0_kbps_per_m2),
        }
    }
}

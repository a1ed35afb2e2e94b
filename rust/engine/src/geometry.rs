//! Axis-aligned geometry: the area of interest and the camera footprint.

use crate::config::AreaConfig;

/// An axis-aligned rectangle `[x0, x1] × [y0, y1]`, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
}

impl Rect {
    /// The square of side `side_m` centred on `(cx, cy)`.
    pub fn square(cx: f64, cy: f64, side_m: f64) -> Rect {
        let h = 0.5 * side_m;
        Rect { x0: cx - h, y0: cy - h, x1: cx + h, y1: cy + h }
    }
    pub fn width(&self) -> f64 {
        (self.x1 - self.x0).max(0.0)
    }
    pub fn height(&self) -> f64 {
        (self.y1 - self.y0).max(0.0)
    }
    pub fn area_m2(&self) -> f64 {
        self.width() * self.height()
    }
    /// The intersection, or `None` when it is empty (zero area).
    pub fn intersection(&self, o: &Rect) -> Option<Rect> {
        let r = Rect { x0: self.x0.max(o.x0), y0: self.y0.max(o.y0), x1: self.x1.min(o.x1), y1: self.y1.min(o.y1) };
        (r.x1 > r.x0 && r.y1 > r.y0).then_some(r)
    }
}

/// Camera footprint side L = 2·z·tan(φ/2) (paper §II-C), metres, for altitude `z_m` and aperture
/// `fov_rad`.
///
/// ```
/// let l = swarmcover::geometry::footprint_side_m(15.0, 60f64.to_radians());
/// assert!((l - 17.3205).abs() < 1e-3);
/// ```
#[inline]
pub fn footprint_side_m(z_m: f64, fov_rad: f64) -> f64 {
    2.0 * z_m * (0.5 * fov_rad).tan()
}

/// The footprint of a drone at `(x, y, z)`: a square, axis-aligned (common yaw, SPEC §1).
#[inline]
pub fn footprint(state: &[f64; 3], fov_rad: f64) -> Rect {
    Rect::square(state[0], state[1], footprint_side_m(state[2], fov_rad))
}

/// The extent of the area: `[0, width_m] × [0, height_m]`, the paper's rectangle or the
/// bounding box of a polygon outline from the origin. The shape itself (outline, holes, zones)
/// is the [`crate::map::Map`]; the raster, bandwidth field and normalisations use this extent.
#[derive(Clone, Debug, PartialEq)]
pub enum Area {
    Rectangle { width_m: f64, height_m: f64 },
}

impl Area {
    pub fn from_config(c: &AreaConfig) -> Area {
        let [width_m, height_m] = crate::map::validate::bounds(c);
        Area::Rectangle { width_m, height_m }
    }
    /// Bounding box of the area.
    pub fn bounds(&self) -> Rect {
        match *self {
            Area::Rectangle { width_m, height_m } => Rect { x0: 0.0, y0: 0.0, x1: width_m, y1: height_m },
        }
    }
    pub fn area_m2(&self) -> f64 {
        self.bounds().area_m2()
    }
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let b = self.bounds();
        x >= b.x0 && x <= b.x1 && y >= b.y0 && y <= b.y1
    }
    /// Border rule: a drone's (x, y) is clamped to the area (the camera centre never leaves it).
    /// Returns whether a clamp happened on x and on y.
    pub fn clamp(&self, x: &mut f64, y: &mut f64) -> (bool, bool) {
        let b = self.bounds();
        let (cx, cy) = (x.clamp(b.x0, b.x1), y.clamp(b.y0, b.y1));
        let out = (cx != *x, cy != *y);
        *x = cx;
        *y = cy;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// L = 2·z·tan(φ/2), and the footprint is the axis-aligned square of that side.
        #[test]
        fn footprint_formula(z in 6.0f64..15.0, fov_deg in 10.0f64..120.0, x in 0.0f64..100.0, y in 0.0f64..100.0) {
            let fov = fov_deg.to_radians();
            let l = footprint_side_m(z, fov);
            prop_assert!((l - 2.0 * z * (fov / 2.0).tan()).abs() < 1e-12);
            let r = footprint(&[x, y, z], fov);
            prop_assert!((r.width() - l).abs() < 1e-9 && (r.height() - l).abs() < 1e-9);
            prop_assert!((0.5 * (r.x0 + r.x1) - x).abs() < 1e-9 && (0.5 * (r.y0 + r.y1) - y).abs() < 1e-9);
            prop_assert!((r.area_m2() - l * l).abs() < 1e-6);
        }
    }

    #[test]
    fn paper_footprint_at_the_altitude_limits() {
        let fov = 60f64.to_radians();
        assert!((footprint_side_m(6.0, fov) - 6.9282).abs() < 1e-4);
        assert!((footprint_side_m(15.0, fov) - 17.3205).abs() < 1e-4);
    }

    #[test]
    fn border_rule_clamps_into_the_area() {
        let a = Area::Rectangle { width_m: 100.0, height_m: 50.0 };
        let (mut x, mut y) = (-3.0, 70.0);
        assert_eq!(a.clamp(&mut x, &mut y), (true, true));
        assert_eq!((x, y), (0.0, 50.0));
    }
}

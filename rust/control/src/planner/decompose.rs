//! Boustrophedon decomposition (Choset 2000) of the leader's free space into cells that a
//! back-and-forth sweep with horizontal passes covers.
//!
//! The leader's free space E is the map's free space eroded by β (a square of half-side β
//! around the leader must be free): outline minus the zones the planner does not overfly
//! ([`Obstacles`]). E is taken on horizontal rows of height δ, top to bottom: a row's spans
//! are the x-intervals where the box [x ± β] × [row ± β] lies inside the outline and outside
//! every obstacle. The sweep line then walks the rows (Choset's critical events are the rows
//! where the span count changes): a span continues its cell when it meets exactly one span of
//! the row above and that span meets only it below; otherwise a new cell starts, adjacent to
//! the cells of the spans it meets. Every row of a cell is one interval, so horizontal passes
//! turning at the cell's lateral borders cover it.

use swarmcover::map::{Map, Ring};

/// The zones the leader must keep out of and the erosion β, metres.
#[derive(Clone, Debug)]
pub struct Obstacles {
    pub outline: Ring,
    pub zones: Vec<Ring>,
    pub beta_m: f64,
}

impl Obstacles {
    /// The obstacles of `map`: every zone except buildings that can be overflown
    /// (`overflown(height_m)` true).
    pub fn of_map(map: &Map, beta_m: f64, overflown: impl Fn(f64) -> bool) -> Obstacles {
        Obstacles {
            outline: map.outline.clone(),
            zones: map
                .zones
                .iter()
                .filter(|z| z.is_no_fly() || !overflown(z.height_m))
                .map(|z| z.ring.clone())
                .collect(),
            beta_m,
        }
    }
}

/// One cell: rows `k0, k0 + 1, …` (top to bottom), one span `[x0, x1]` of E per row.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    pub k0: usize,
    pub spans: Vec<[f64; 2]>,
}

/// The rows of E and their cells.
#[derive(Clone, Debug)]
pub struct Decomposition {
    /// Row height δ, metres; row k spans y ∈ [top − (k+1)δ, top − kδ].
    pub delta_m: f64,
    pub top_m: f64,
    pub x_min_m: f64,
    pub x_max_m: f64,
    pub beta_m: f64,
    pub rows: Vec<Vec<[f64; 2]>>,
    pub cells: Vec<Cell>,
    /// Cells whose rows touch (sorted, both directions).
    pub adjacent: Vec<Vec<usize>>,
}

/// x-intervals `[a, b]` where the horizontal line at `y` is inside `ring`.
fn line_spans(ring: &Ring, y: f64, buf: &mut Vec<f64>) -> Vec<[f64; 2]> {
    ring.crossings(y, buf);
    buf.chunks_exact(2).map(|c| [c[0], c[1]]).collect()
}

/// Intersection of two sorted, disjoint interval lists.
fn intersect(a: &[[f64; 2]], b: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut out = vec![];
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        let lo = a[i][0].max(b[j][0]);
        let hi = a[i][1].min(b[j][1]);
        if lo < hi {
            out.push([lo, hi]);
        }
        if a[i][1] < b[j][1] {
            i += 1;
        } else {
            j += 1;
        }
    }
    out
}

/// `a` minus the (unsorted, possibly overlapping) intervals `cut`.
fn subtract(a: &[[f64; 2]], cut: &mut [[f64; 2]]) -> Vec<[f64; 2]> {
    cut.sort_by(|p, q| p[0].total_cmp(&q[0]));
    let mut out = vec![];
    for s in a {
        let mut lo = s[0];
        for c in cut.iter() {
            if c[1] <= lo || c[0] >= s[1] {
                continue;
            }
            if c[0] > lo {
                out.push([lo, c[0]]);
            }
            lo = lo.max(c[1]);
        }
        if lo < s[1] {
            out.push([lo, s[1]]);
        }
    }
    out
}

/// The x-extent of `ring` within the band `ya ≤ y ≤ yb` (None if they do not meet): the extent
/// of its edges clipped to the band.
fn band_extent(ring: &Ring, ya: f64, yb: f64) -> Option<[f64; 2]> {
    if ring.bbox[3] < ya || ring.bbox[1] > yb {
        return None;
    }
    let mut ext: Option<[f64; 2]> = None;
    let mut add = |x: f64| {
        ext = Some(match ext {
            Some([a, b]) => [a.min(x), b.max(x)],
            None => [x, x],
        })
    };
    for (p, q) in ring.edges() {
        let (lo, hi) = if p[1] <= q[1] { (p, q) } else { (q, p) };
        if hi[1] < ya || lo[1] > yb {
            continue;
        }
        if hi[1] == lo[1] {
            add(p[0]);
            add(q[0]);
            continue;
        }
        let at = |y: f64| lo[0] + (y - lo[1]) / (hi[1] - lo[1]) * (hi[0] - lo[0]);
        add(at(lo[1].max(ya)));
        add(at(hi[1].min(yb)));
    }
    ext
}

/// The spans of E in the band `ya ≤ y ≤ yb`.
pub fn band_spans(obs: &Obstacles, ya: f64, yb: f64) -> Vec<[f64; 2]> {
    let b = obs.beta_m;
    let mut buf = vec![];
    // The outline holds the whole band where it holds the lines at the band's edges and at
    // every outline vertex inside it (the boundary is linear in between).
    let mut inside = line_spans(&obs.outline, ya, &mut buf);
    let vertex_ys = obs.outline.pts.iter().map(|p| p[1]).filter(|&y| y > ya && y < yb);
    for y in vertex_ys.chain([yb]) {
        inside = intersect(&inside, &line_spans(&obs.outline, y, &mut buf));
    }
    let inside: Vec<[f64; 2]> = inside
        .into_iter()
        .map(|s| [s[0] + b, s[1] - b])
        .filter(|s| s[0] < s[1])
        .collect();
    let mut cut: Vec<[f64; 2]> = obs
        .zones
        .iter()
        .filter_map(|z| band_extent(z, ya, yb))
        .map(|e| [e[0] - b, e[1] + b])
        .collect();
    subtract(&inside, &mut cut)
}

fn meets(a: &[f64; 2], b: &[f64; 2]) -> bool {
    a[0] < b[1] && b[0] < a[1]
}

impl Decomposition {
    /// Rows of height `delta_m` over `[x_min, x_max] × [0, top]` and their cells.
    pub fn new(obs: &Obstacles, top_m: f64, delta_m: f64) -> Decomposition {
        let n_rows = (top_m / delta_m).ceil() as usize;
        let b = obs.beta_m;
        let rows: Vec<Vec<[f64; 2]>> = (0..n_rows)
            .map(|k| {
                let y1 = top_m - k as f64 * delta_m;
                band_spans(obs, y1 - delta_m - b, y1 + b)
            })
            .collect();
        let (cells, adjacent) = sweep(&rows);
        Decomposition {
            delta_m,
            top_m,
            x_min_m: obs.outline.bbox[0],
            x_max_m: obs.outline.bbox[2],
            beta_m: b,
            rows,
            cells,
            adjacent,
        }
    }

    /// Top edge of row `k`, metres.
    pub fn row_top(&self, k: usize) -> f64 {
        self.top_m - k as f64 * self.delta_m
    }
    /// The row holding `y` (clamped to the rows).
    pub fn row_of(&self, y: f64) -> usize {
        let k = ((self.top_m - y) / self.delta_m).floor().max(0.0) as usize;
        k.min(self.rows.len().saturating_sub(1))
    }
    /// Whether `(x, y)` is in E.
    pub fn free(&self, x: f64, y: f64) -> bool {
        if y > self.top_m || y < self.top_m - self.rows.len() as f64 * self.delta_m {
            return false;
        }
        self.rows[self.row_of(y)]
            .iter()
            .any(|s| x >= s[0] && x <= s[1])
    }
    /// Area of E within cell `c`, m².
    pub fn cell_area_m2(&self, c: usize) -> f64 {
        let cell = &self.cells[c];
        cell.spans.iter().map(|s| s[1] - s[0]).sum::<f64>() * self.delta_m
    }
}

/// The boustrophedon sweep over the rows: cells and their adjacency.
fn sweep(rows: &[Vec<[f64; 2]>]) -> (Vec<Cell>, Vec<Vec<usize>>) {
    let mut cells: Vec<Cell> = vec![];
    let mut adjacent: Vec<Vec<usize>> = vec![];
    let mut prev: Vec<usize> = vec![]; // cell of each span of the row above
    for (k, row) in rows.iter().enumerate() {
        let above = if k > 0 { &rows[k - 1][..] } else { &[][..] };
        let mut cur = Vec::with_capacity(row.len());
        for s in row {
            let ups: Vec<usize> = (0..above.len()).filter(|&u| meets(&above[u], s)).collect();
            let continues = ups.len() == 1 && row.iter().filter(|t| meets(&above[ups[0]], t)).count() == 1;
            let id = if continues {
                prev[ups[0]]
            } else {
                cells.push(Cell { k0: k, spans: vec![] });
                adjacent.push(vec![]);
                let id = cells.len() - 1;
                for &u in &ups {
                    let other = prev[u];
                    adjacent[id].push(other);
                    adjacent[other].push(id);
                }
                id
            };
            cells[id].spans.push(*s);
            cur.push(id);
        }
        prev = cur;
    }
    for a in &mut adjacent {
        a.sort_unstable();
        a.dedup();
    }
    (cells, adjacent)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect_obs(zones: Vec<Ring>) -> Obstacles {
        Obstacles { outline: Ring::rect(0.0, 0.0, 100.0, 60.0), zones, beta_m: 3.0 }
    }

    #[test]
    fn an_empty_rectangle_is_one_cell_eroded_by_beta() {
        let d = Decomposition::new(&rect_obs(vec![]), 60.0, 0.5);
        assert_eq!(d.cells.len(), 1);
        let c = &d.cells[0];
        // Rows whose band (row ± β) reaches the border y = 60 or y = 0 are empty.
        assert_eq!(c.k0, 7);
        assert_eq!(c.spans.len(), 107);
        assert!(c.spans.iter().all(|s| *s == [3.0, 97.0]));
    }

    #[test]
    fn a_zone_in_the_middle_splits_and_merges() {
        let z = Ring::rect(40.0, 20.0, 60.0, 40.0);
        let d = Decomposition::new(&rect_obs(vec![z]), 60.0, 0.5);
        // above, left, right, below
        assert_eq!(d.cells.len(), 4, "{:?}", d.cells.iter().map(|c| (c.k0, c.spans.len())).collect::<Vec<_>>());
        assert_eq!(d.adjacent[0], vec![1, 2]);
        assert_eq!(d.adjacent[3], vec![1, 2]);
        let left = &d.cells[1];
        assert!(left.spans.iter().all(|s| *s == [3.0, 37.0]));
        assert!(!d.free(50.0, 30.0) && !d.free(38.0, 30.0) && d.free(36.0, 30.0));
        let total: f64 = (0..4).map(|c| d.cell_area_m2(c)).sum();
        let exact = 94.0 * 54.0 - 26.0 * 26.0;
        // Conservative: rows whose band leaves E are dropped whole (≤ δ along each border).
        assert!(total <= exact && total >= exact - 0.5 * (2.0 * 94.0 + 4.0 * 26.0), "{total} vs {exact}");
    }

    #[test]
    fn polygon_outlines_and_slanted_zones_are_eroded_conservatively() {
        let outline = Ring::new(vec![[0.0, 0.0], [120.0, 0.0], [120.0, 40.0], [60.0, 40.0], [60.0, 100.0], [0.0, 100.0]]);
        let obs = Obstacles { outline, zones: vec![Ring::new(vec![[20.0, 60.0], [40.0, 70.0], [30.0, 80.0]])], beta_m: 2.0 };
        let d = Decomposition::new(&obs, 100.0, 0.5);
        for k in 0..d.rows.len() {
            for s in &d.rows[k] {
                for x in [s[0], 0.5 * (s[0] + s[1]), s[1]] {
                    for (dx, dy) in [(-2.0, -2.0), (2.0, 2.0), (-2.0, 2.0), (2.0, -2.0)] {
                        let y = d.row_top(k) - 0.25;
                        let (px, py) = (x + 0.999 * dx, y + 0.999 * dy);
                        assert!(obs.outline.contains(px, py) && !obs.zones[0].contains(px, py), "({px}, {py})");
                    }
                }
            }
        }
        assert!(d.free(100.0, 20.0) && d.free(30.0, 90.0) && !d.free(100.0, 60.0));
    }
}

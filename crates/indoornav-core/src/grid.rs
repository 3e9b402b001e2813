//! A uniform grid over 2-D points (site east/north metres) for radius queries: the spatial index of the
//! magnetic candidate search and of the WiFi RPs. Built once per map by a counting sort (compressed rows:
//! the points of cell `c` are `entries[cell_start[c] .. cell_start[c + 1]]`, ascending).

/// Cells at most; very large sites with a small cell get a coarser one.
const MAX_CELLS: f64 = 4.0e6;

/// The grid. An empty one (no points) answers every query with nothing.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointGrid {
    x0_m: f64,
    y0_m: f64,
    cell_m: f64,
    nx: usize,
    ny: usize,
    /// `cell_start[c] .. cell_start[c + 1]` indexes `entries` for cell `c = iy * nx + ix`.
    cell_start: Vec<u32>,
    /// Point indices, ascending within each cell.
    entries: Vec<u32>,
}

impl PointGrid {
    /// Buckets `xy` into cells of `cell_m` (doubled until the grid has at most about four million cells)
    /// over the box `[x_min, y_min, x_max, y_max]`, metres; points outside the box go to its edge cells.
    pub fn build(xy: &[[f64; 2]], bbox_m: [f64; 4], cell_m: f64) -> PointGrid {
        if xy.is_empty() {
            return PointGrid::default();
        }
        let w = (bbox_m[2] - bbox_m[0]).max(0.0);
        let h = (bbox_m[3] - bbox_m[1]).max(0.0);
        let mut cell = cell_m;
        while (w / cell + 1.0) * (h / cell + 1.0) > MAX_CELLS {
            cell *= 2.0;
        }
        let nx = (w / cell).floor() as usize + 1;
        let ny = (h / cell).floor() as usize + 1;
        let (x0, y0) = (bbox_m[0], bbox_m[1]);
        let cell_of = |p: &[f64; 2]| {
            let cx = (((p[0] - x0) / cell).floor() as usize).min(nx - 1);
            let cy = (((p[1] - y0) / cell).floor() as usize).min(ny - 1);
            cy * nx + cx
        };
        let mut cell_start = vec![0u32; nx * ny + 1];
        for p in xy {
            cell_start[cell_of(p) + 1] += 1;
        }
        for c in 1..cell_start.len() {
            cell_start[c] += cell_start[c - 1];
        }
        let mut fill = cell_start.clone();
        let mut entries = vec![0u32; xy.len()];
        for (i, p) in xy.iter().enumerate() {
            let c = cell_of(p);
            entries[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        PointGrid { x0_m: x0, y0_m: y0, cell_m: cell, nx, ny, cell_start, entries }
    }

    /// Calls `visit(i, squared distance in m^2)` for every point `i` of `xy` (the points the grid was built
    /// from) within `radius_m` of (x, y), cell row by cell row and ascending within a cell (deterministic).
    /// A non-finite centre, a NaN or negative radius, or an empty grid visits nothing.
    pub fn for_each_within(&self, xy: &[[f64; 2]], x_m: f64, y_m: f64, radius_m: f64, mut visit: impl FnMut(u32, f64)) {
        if self.nx == 0 || !x_m.is_finite() || !y_m.is_finite() || radius_m.is_nan() || radius_m < 0.0 {
            return;
        }
        // Cells are clamped to the grid: a centre far outside the map reaches no point beyond the radius.
        let reach = (radius_m / self.cell_m).ceil().min(1e6) as i64;
        let cx = ((x_m - self.x0_m) / self.cell_m).floor().clamp(-1e9, 1e9) as i64;
        let cy = ((y_m - self.y0_m) / self.cell_m).floor().clamp(-1e9, 1e9) as i64;
        let r2 = radius_m * radius_m;
        for iy in (cy - reach).max(0)..=(cy + reach).min(self.ny as i64 - 1) {
            for ix in (cx - reach).max(0)..=(cx + reach).min(self.nx as i64 - 1) {
                let c = iy as usize * self.nx + ix as usize;
                for &i in &self.entries[self.cell_start[c] as usize..self.cell_start[c + 1] as usize] {
                    let [px, py] = xy[i as usize];
                    let d2 = (px - x_m) * (px - x_m) + (py - y_m) * (py - y_m);
                    if d2 <= r2 {
                        visit(i, d2);
                    }
                }
            }
        }
    }
}

/// `[x_min, y_min, x_max, y_max]` of `xy`, metres (infinite bounds for no points).
pub fn bounding_box_m(xy: &[[f64; 2]]) -> [f64; 4] {
    xy.iter().fold([f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY], |b, p| {
        [b[0].min(p[0]), b[1].min(p[1]), b[2].max(p[0]), b[3].max(p[1])]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radius_queries_equal_a_brute_force_scan() {
        // A deterministic scatter (no RNG crate needed): a low-discrepancy sequence over 60 x 40 m.
        let xy: Vec<[f64; 2]> =
            (0..500).map(|i| [(i as f64 * 0.618_034).fract() * 60.0, (i as f64 * 0.414_214).fract() * 40.0]).collect();
        let g = PointGrid::build(&xy, [0.0, 0.0, 60.0, 40.0], 2.5);
        for &(x, y, r) in
            &[(10.0, 10.0, 5.0), (0.0, 0.0, 12.0), (59.0, 39.0, 0.5), (-30.0, 20.0, 31.0), (30.0, 20.0, 100.0)]
        {
            let mut got = Vec::new();
            g.for_each_within(&xy, x, y, r, |i, d2| got.push((i, d2)));
            got.sort_by_key(|p| p.0);
            let want: Vec<(u32, f64)> = (0..xy.len() as u32)
                .map(|i| (i, (xy[i as usize][0] - x).powi(2) + (xy[i as usize][1] - y).powi(2)))
                .filter(|&(_, d2)| d2 <= r * r)
                .collect();
            assert_eq!(got, want, "centre ({x}, {y}), radius {r}");
        }
        let mut n = 0;
        g.for_each_within(&xy, f64::NAN, 0.0, 5.0, |_, _| n += 1);
        g.for_each_within(&xy, 1.0, 1.0, -1.0, |_, _| n += 1);
        PointGrid::default().for_each_within(&xy, 1.0, 1.0, 5.0, |_, _| n += 1);
        assert_eq!(n, 0);
    }

    #[test]
    fn a_huge_extent_gets_a_coarser_cell() {
        let xy = [[0.0, 0.0], [1.0e5, 1.0e5]];
        let g = PointGrid::build(&xy, [0.0, 0.0, 1.0e5, 1.0e5], 0.1);
        assert!(g.nx as f64 * g.ny as f64 <= MAX_CELLS && g.cell_m > 0.1);
        let mut got = Vec::new();
        g.for_each_within(&xy, 1.0e5, 1.0e5, 1.0, |i, _| got.push(i));
        assert_eq!(got, vec![1]);
    }
}

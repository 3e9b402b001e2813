//! Walkable space per floor: where a walker can be, as a raster in the site frame.
//!
//! Two sources, both in site east/north metres:
//! - the survey paths (every site has them): the cells within `buffer_m` of a surveyed position;
//! - the floor plan, where the site has one: the inside of its outline polygons minus its obstacle polygons
//!   (shops, walls, rooms drawn as closed shapes).
//!
//! With a plan the walkable space is the plan's free space united with the surveyed corridors (a survey walk
//! that entered a shop shows where its door is). Without one it is the surveyed corridors alone. Positioning
//! uses it as a constraint (`fusion::ParticleFilter`): a hypothesis that steps out of it is penalised, hard
//! where the plan says wall and softly where only the survey is missing, so a walker who leaves the surveyed
//! corridors is followed rather than lost.

use crate::error::{Error, Result};

/// What a closed polygon of a floor plan is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolygonKind {
    /// The floor's outline: inside is floor.
    Outline,
    /// An obstacle inside the outline (a shop, a room, a wall block): inside is not walkable.
    Obstacle,
}

impl PolygonKind {
    /// Stable name.
    pub fn name(self) -> &'static str {
        match self {
            PolygonKind::Outline => "outline",
            PolygonKind::Obstacle => "obstacle",
        }
    }

    /// Inverse of [`PolygonKind::name`].
    pub fn from_name(s: &str) -> Option<PolygonKind> {
        match s {
            "outline" => Some(PolygonKind::Outline),
            "obstacle" => Some(PolygonKind::Obstacle),
            _ => None,
        }
    }
}

/// One closed polygon of a floor plan, in the site frame.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanPolygon {
    /// Floor it belongs to.
    pub floor: i32,
    /// Outline or obstacle.
    pub kind: PolygonKind,
    /// Vertices (east, north), metres; the ring is closed implicitly (last to first).
    pub points_m: Vec<[f64; 2]>,
}

/// What a cell of the raster is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Cell {
    /// Neither surveyed nor free on the plan (outside the outline, or unknown ground).
    Unknown = 0,
    /// Free on the floor plan, not surveyed.
    PlanFree = 1,
    /// Inside an obstacle of the plan (a wall, a shop), not surveyed.
    Wall = 2,
    /// Within the buffer of a surveyed path.
    Surveyed = 3,
}

impl Cell {
    fn from_u8(v: u8) -> Cell {
        match v {
            1 => Cell::PlanFree,
            2 => Cell::Wall,
            3 => Cell::Surveyed,
            _ => Cell::Unknown,
        }
    }

    /// True for the cells a walker may be in (surveyed, or free on the plan).
    pub fn is_walkable(self) -> bool {
        matches!(self, Cell::Surveyed | Cell::PlanFree)
    }
}

/// The raster of one floor.
#[derive(Clone, Debug, PartialEq)]
pub struct WalkableGrid {
    /// Floor.
    pub floor: i32,
    /// Site-frame east of the grid's lower-left corner, metres.
    pub x0_m: f64,
    /// Site-frame north of the grid's lower-left corner, metres.
    pub y0_m: f64,
    /// Cell size, metres.
    pub cell_m: f64,
    /// Columns (east).
    pub cols: usize,
    /// Rows (north).
    pub rows: usize,
    /// One [`Cell`] per cell, row-major from the lower-left corner.
    pub cells: Vec<u8>,
    /// Whether a floor plan contributed.
    pub has_plan: bool,
}

/// Cells at most per floor: a 0.5 m raster of 1 km x 1 km.
const MAX_CELLS: usize = 4_000_000;

impl WalkableGrid {
    /// An empty raster covering `bbox_m` = [x_min, y_min, x_max, y_max] with `margin_m` around it.
    fn empty(floor: i32, bbox_m: [f64; 4], cell_m: f64, margin_m: f64) -> Result<WalkableGrid> {
        if !(cell_m.is_finite() && cell_m > 0.0) || bbox_m.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("walkable space", format!("cell {cell_m} m, box {bbox_m:?}")));
        }
        let x0 = bbox_m[0] - margin_m;
        let y0 = bbox_m[1] - margin_m;
        let cols = ((bbox_m[2] + margin_m - x0) / cell_m).ceil().max(1.0) as usize;
        let rows = ((bbox_m[3] + margin_m - y0) / cell_m).ceil().max(1.0) as usize;
        if cols.saturating_mul(rows) > MAX_CELLS {
            return Err(Error::invalid(
                "walkable space",
                format!("floor {floor}: {cols} x {rows} cells of {cell_m} m exceed {MAX_CELLS}"),
            ));
        }
        Ok(WalkableGrid { floor, x0_m: x0, y0_m: y0, cell_m, cols, rows, cells: vec![0; cols * rows], has_plan: false })
    }

    /// The cell at (x, y); [`Cell::Unknown`] outside the raster or for coordinates that are not finite.
    #[inline]
    pub fn cell(&self, x_m: f64, y_m: f64) -> Cell {
        let cx = (x_m - self.x0_m) / self.cell_m;
        let cy = (y_m - self.y0_m) / self.cell_m;
        if !(cx >= 0.0 && cy >= 0.0) {
            return Cell::Unknown;
        }
        let (ix, iy) = (cx as usize, cy as usize);
        if ix >= self.cols || iy >= self.rows {
            return Cell::Unknown;
        }
        Cell::from_u8(self.cells[iy * self.cols + ix])
    }

    /// Centre of cell (ix, iy), metres.
    pub fn centre_m(&self, ix: usize, iy: usize) -> [f64; 2] {
        [self.x0_m + (ix as f64 + 0.5) * self.cell_m, self.y0_m + (iy as f64 + 0.5) * self.cell_m]
    }

    /// Share of the raster's cells that are walkable.
    pub fn walkable_share(&self) -> f64 {
        let n = self.cells.iter().filter(|&&c| Cell::from_u8(c).is_walkable()).count();
        n as f64 / self.cells.len().max(1) as f64
    }

    /// Walkable area, m^2.
    pub fn walkable_area_m2(&self) -> f64 {
        let n = self.cells.iter().filter(|&&c| Cell::from_u8(c).is_walkable()).count();
        n as f64 * self.cell_m * self.cell_m
    }

    fn set(&mut self, ix: usize, iy: usize, c: Cell) {
        self.cells[iy * self.cols + ix] = c as u8;
    }

    fn get(&self, ix: usize, iy: usize) -> Cell {
        Cell::from_u8(self.cells[iy * self.cols + ix])
    }

    /// Fills the inside of `poly` (even-odd rule, cell centres) with `c`, one row at a time.
    fn fill_polygon(&mut self, poly: &[[f64; 2]], c: Cell) {
        let n = poly.len();
        if n < 3 {
            return;
        }
        let (mut ymin, mut ymax) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in poly {
            ymin = ymin.min(p[1]);
            ymax = ymax.max(p[1]);
        }
        let iy0 = (((ymin - self.y0_m) / self.cell_m).floor().max(0.0)) as usize;
        let iy1 = ((((ymax - self.y0_m) / self.cell_m).ceil()).max(0.0) as usize).min(self.rows);
        let mut xs: Vec<f64> = Vec::new();
        for iy in iy0..iy1 {
            let y = self.y0_m + (iy as f64 + 0.5) * self.cell_m;
            xs.clear();
            for k in 0..n {
                let (a, b) = (poly[k], poly[(k + 1) % n]);
                // Half-open in y so a vertex on the scan line counts once.
                if (a[1] <= y) != (b[1] <= y) {
                    xs.push(a[0] + (y - a[1]) / (b[1] - a[1]) * (b[0] - a[0]));
                }
            }
            xs.sort_by(f64::total_cmp);
            for pair in xs.chunks_exact(2) {
                let from = ((pair[0] - self.x0_m) / self.cell_m - 0.5).ceil().max(0.0) as usize;
                let to = (((pair[1] - self.x0_m) / self.cell_m - 0.5).floor() + 1.0).max(0.0) as usize;
                for ix in from..to.min(self.cols) {
                    self.set(ix, iy, c);
                }
            }
        }
    }

    /// Marks every cell whose centre lies within `radius_m` of `p` as surveyed.
    fn stamp(&mut self, p: [f64; 2], radius_m: f64) {
        let r = (radius_m / self.cell_m).ceil() as i64;
        let cx = ((p[0] - self.x0_m) / self.cell_m).floor() as i64;
        let cy = ((p[1] - self.y0_m) / self.cell_m).floor() as i64;
        let r2 = radius_m * radius_m;
        for iy in (cy - r).max(0)..=(cy + r).min(self.rows as i64 - 1) {
            for ix in (cx - r).max(0)..=(cx + r).min(self.cols as i64 - 1) {
                let c = self.centre_m(ix as usize, iy as usize);
                if (c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2) <= r2 {
                    self.set(ix as usize, iy as usize, Cell::Surveyed);
                }
            }
        }
    }
}

/// `[walkable]`-style settings of the raster (carried by the survey's configuration).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WalkableSettings {
    /// Cell size, metres.
    pub cell_m: f64,
    /// Surveyed positions make the cells within this distance walkable, metres.
    pub buffer_m: f64,
}

/// Builds the raster of one floor from its surveyed positions and its plan polygons (possibly none).
/// Errors: no surveyed position and no outline; a raster too large for the cell size.
pub fn build_floor(
    floor: i32,
    surveyed_m: &[[f64; 2]],
    polygons: &[PlanPolygon],
    s: &WalkableSettings,
) -> Result<WalkableGrid> {
    let polys: Vec<&PlanPolygon> = polygons.iter().filter(|p| p.floor == floor && p.points_m.len() >= 3).collect();
    let mut bbox = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    let mut grow = |p: &[f64; 2]| {
        if p[0].is_finite() && p[1].is_finite() {
            bbox[0] = bbox[0].min(p[0]);
            bbox[1] = bbox[1].min(p[1]);
            bbox[2] = bbox[2].max(p[0]);
            bbox[3] = bbox[3].max(p[1]);
        }
    };
    surveyed_m.iter().for_each(&mut grow);
    polys.iter().filter(|p| p.kind == PolygonKind::Outline).flat_map(|p| p.points_m.iter()).for_each(&mut grow);
    if !bbox[0].is_finite() {
        return Err(Error::insufficient(
            "walkable space",
            format!("floor {floor} has no surveyed position and no plan outline"),
        ));
    }
    let mut g = WalkableGrid::empty(floor, bbox, s.cell_m, s.buffer_m + 2.0 * s.cell_m)?;
    let outlines: Vec<&PlanPolygon> = polys.iter().copied().filter(|p| p.kind == PolygonKind::Outline).collect();
    if !outlines.is_empty() {
        g.has_plan = true;
        for p in &outlines {
            g.fill_polygon(&p.points_m, Cell::PlanFree);
        }
        for p in polys.iter().filter(|p| p.kind == PolygonKind::Obstacle) {
            g.fill_polygon(&p.points_m, Cell::Wall);
        }
    }
    for p in surveyed_m {
        if p[0].is_finite() && p[1].is_finite() {
            g.stamp(*p, s.buffer_m);
        }
    }
    Ok(g)
}

/// The walkable space of every floor of a site.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WalkableSpace {
    /// One raster per floor, by floor.
    pub floors: Vec<WalkableGrid>,
}

impl WalkableSpace {
    /// The raster of `floor`, if the space has one.
    pub fn grid(&self, floor: i32) -> Option<&WalkableGrid> {
        self.floors.iter().find(|g| g.floor == floor)
    }

    /// The cell at (x, y) on `floor` ([`Cell::Unknown`] where the space has no raster).
    pub fn cell(&self, floor: i32, x_m: f64, y_m: f64) -> Cell {
        self.grid(floor).map_or(Cell::Unknown, |g| g.cell(x_m, y_m))
    }

    /// True when no floor has a raster.
    pub fn is_empty(&self) -> bool {
        self.floors.is_empty()
    }

    /// The walkable cells of `floor` whose centres lie within `radius_m` of (x, y), as centres.
    pub fn walkable_near(&self, floor: i32, x_m: f64, y_m: f64, radius_m: f64, out: &mut Vec<[f64; 2]>) {
        out.clear();
        let Some(g) = self.grid(floor) else { return };
        let r = (radius_m / g.cell_m).ceil() as i64;
        let cx = ((x_m - g.x0_m) / g.cell_m).floor() as i64;
        let cy = ((y_m - g.y0_m) / g.cell_m).floor() as i64;
        for iy in (cy - r).max(0)..=(cy + r).min(g.rows as i64 - 1) {
            for ix in (cx - r).max(0)..=(cx + r).min(g.cols as i64 - 1) {
                let c = g.centre_m(ix as usize, iy as usize);
                if g.get(ix as usize, iy as usize).is_walkable()
                    && (c[0] - x_m).powi(2) + (c[1] - y_m).powi(2) <= radius_m * radius_m
                {
                    out.push(c);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x0: f64, y0: f64, x1: f64, y1: f64, kind: PolygonKind) -> PlanPolygon {
        PlanPolygon { floor: 0, kind, points_m: vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]] }
    }

    #[test]
    fn a_surveyed_corridor_is_walkable_within_its_buffer_only() {
        let path: Vec<[f64; 2]> = (0..=200).map(|k| [k as f64 * 0.1, 5.0]).collect();
        let s = WalkableSettings { cell_m: 0.5, buffer_m: 2.0 };
        let g = build_floor(0, &path, &[], &s).unwrap();
        assert!(!g.has_plan);
        assert!(g.cell(10.0, 5.0).is_walkable() && g.cell(10.0, 6.7).is_walkable());
        assert_eq!(g.cell(10.0, 7.6), Cell::Unknown);
        assert_eq!(g.cell(10.0, 2.4), Cell::Unknown);
        assert_eq!(g.cell(-1e9, 5.0), Cell::Unknown);
        assert_eq!(g.cell(f64::NAN, 5.0), Cell::Unknown);
        // A 20 m x 4 m band plus the round ends.
        let area = g.walkable_area_m2();
        assert!((area - (20.0 * 4.0 + std::f64::consts::PI * 4.0)).abs() < 10.0, "{area}");
    }

    #[test]
    fn a_plan_gives_free_floor_minus_obstacles_and_surveys_add_doors() {
        let outline = square(0.0, 0.0, 30.0, 20.0, PolygonKind::Outline);
        let shop = square(10.0, 10.0, 20.0, 20.0, PolygonKind::Obstacle);
        // A survey walk went into the shop through its lower wall at x = 15.
        let path: Vec<[f64; 2]> = (0..=60).map(|k| [15.0, 2.0 + k as f64 * 0.2]).collect();
        let s = WalkableSettings { cell_m: 0.5, buffer_m: 1.0 };
        let g = build_floor(0, &path, &[outline, shop], &s).unwrap();
        assert!(g.has_plan);
        assert_eq!(g.cell(5.0, 15.0), Cell::PlanFree);
        assert_eq!(g.cell(12.0, 15.0), Cell::Wall);
        assert_eq!(g.cell(15.0, 12.0), Cell::Surveyed);
        assert_eq!(g.cell(31.0, 5.0), Cell::Unknown);
        let other_floor = build_floor(1, &[[0.0, 0.0]], &[square(0.0, 0.0, 5.0, 5.0, PolygonKind::Outline)], &s);
        assert!(!other_floor.unwrap().has_plan, "polygons of floor 0 do not draw floor 1");
    }

    #[test]
    fn nothing_to_build_from_is_an_error() {
        let s = WalkableSettings { cell_m: 0.5, buffer_m: 1.0 };
        assert!(build_floor(3, &[], &[], &s).is_err());
        assert!(build_floor(0, &[[0.0, 0.0], [1e6, 1e6]], &[], &s).is_err(), "too many cells");
    }

    #[test]
    fn walkable_cells_near_a_point() {
        let path: Vec<[f64; 2]> = (0..=100).map(|k| [k as f64 * 0.1, 0.0]).collect();
        let space = WalkableSpace {
            floors: vec![build_floor(0, &path, &[], &WalkableSettings { cell_m: 1.0, buffer_m: 1.0 }).unwrap()],
        };
        let mut out = Vec::new();
        space.walkable_near(0, 5.0, 0.0, 2.0, &mut out);
        assert!(!out.is_empty() && out.iter().all(|c| (c[0] - 5.0).hypot(c[1]) <= 2.0 && c[1].abs() <= 1.5));
        space.walkable_near(7, 5.0, 0.0, 2.0, &mut out);
        assert!(out.is_empty());
    }
}

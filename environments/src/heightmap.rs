//! Height maps: a 2-D grid of absolute column-top heights over the bin (DESIGN §5–6).
//!
//! Cell `(r, c)` covers `x ∈ [x0 + r·dx, x0 + (r+1)·dx)`, `y ∈ [y0 + c·dy, y0 + (c+1)·dy)`
//! (rows along world x, columns along world y); its value is the absolute z (m) of the top of
//! everything in that cell. `floor_z` is the bin's inner floor. A height map can carry a **wall
//! mask** (set by [`HeightMap::pad_walls`]): wall cells are never carved.

use ndarray::Array2;
use parry3d_f64::shape::Capsule;
use serde::{Deserialize, Serialize};

use crate::error::{check_finite, check_positive, EnvError};
use crate::geometry::capsule_capsule_distance;
use crate::scene::{validate_boxes, Bin, BoxObject};
use nalgebra::{Point3, Vector3};

/// Default number of rows (along x) of a planning height map (the paper's 30 × 40).
pub const DEFAULT_ROWS: usize = 30;
/// Default number of columns (along y) of a planning height map.
pub const DEFAULT_COLS: usize = 40;
/// Default thickness, in cells, of the padded wall border (see [`HeightMap::pad_walls`]).
///
/// Two cells: at 30 × 40 over the default bin a cell is 18.7 × 26.5 mm, so one cell is thinner
/// than the real 20 mm wall along x; two cells cover the wall with margin everywhere.
pub const DEFAULT_WALL_PADDING_CELLS: usize = 2;

/// The geometry of a grid: where it is, how fine, how big, and the floor height.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// `[x0, y0]`: world coordinates of the lower corner of cell (0, 0) (m).
    pub origin: [f64; 2],
    /// `[dx, dy]`: cell size along x (rows) and y (columns) (m).
    pub cell_size: [f64; 2],
    /// Number of rows (along x).
    pub rows: usize,
    /// Number of columns (along y).
    pub cols: usize,
    /// z of the floor (m): the height of a cell with nothing in it.
    pub floor_z: f64,
}

impl GridSpec {
    /// The bin's inner footprint divided into `rows × cols` cells, floor at the bin's inner floor.
    pub fn for_bin(bin: &Bin, rows: usize, cols: usize) -> Result<Self, EnvError> {
        bin.validate()?;
        let spec = GridSpec {
            origin: bin.inner_min_xy(),
            cell_size: [
                bin.inner_size[0] / rows.max(1) as f64,
                bin.inner_size[1] / cols.max(1) as f64,
            ],
            rows,
            cols,
            floor_z: bin.floor_z(),
        };
        spec.validate()?;
        Ok(spec)
    }

    /// The default planning grid over the bin: [`DEFAULT_ROWS`] × [`DEFAULT_COLS`].
    pub fn default_for_bin(bin: &Bin) -> Result<Self, EnvError> {
        Self::for_bin(bin, DEFAULT_ROWS, DEFAULT_COLS)
    }

    /// Checks: finite origin and floor, positive cell sizes, at least one row and column.
    pub fn validate(&self) -> Result<(), EnvError> {
        check_finite("heightmap.origin", &self.origin)?;
        check_positive("heightmap.cell_size", &self.cell_size)?;
        check_finite("heightmap.floor_z", &[self.floor_z])?;
        if self.rows == 0 {
            return Err(EnvError::field(
                "heightmap.rows",
                "must be ≥ 1 (an empty grid has no cells)",
            ));
        }
        if self.cols == 0 {
            return Err(EnvError::field(
                "heightmap.cols",
                "must be ≥ 1 (an empty grid has no cells)",
            ));
        }
        Ok(())
    }

    /// The cell containing world point `(x, y)`, or `None` outside the grid.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let fr = ((x - self.origin[0]) / self.cell_size[0]).floor();
        let fc = ((y - self.origin[1]) / self.cell_size[1]).floor();
        if !(fr >= 0.0 && fc >= 0.0 && fr < self.rows as f64 && fc < self.cols as f64) {
            return None;
        }
        Some((fr as usize, fc as usize))
    }

    /// Centre `[x, y]` of cell `(r, c)` (not bounds-checked).
    pub fn cell_center(&self, r: usize, c: usize) -> [f64; 2] {
        [
            self.origin[0] + (r as f64 + 0.5) * self.cell_size[0],
            self.origin[1] + (c as f64 + 0.5) * self.cell_size[1],
        ]
    }

    /// Bounds `([xmin, ymin], [xmax, ymax])` of cell `(r, c)` (not bounds-checked).
    pub fn cell_bounds(&self, r: usize, c: usize) -> ([f64; 2], [f64; 2]) {
        let x = self.origin[0] + r as f64 * self.cell_size[0];
        let y = self.origin[1] + c as f64 * self.cell_size[1];
        ([x, y], [x + self.cell_size[0], y + self.cell_size[1]])
    }
}

/// The JSON form of a height map: exactly the `heightmap` field of `bomp.scene.v1` (DESIGN §6).
///
/// `heights[r][c]` is the column top of cell `(r, c)`; there are `rows` inner arrays of `cols`
/// values. Convert with `HeightMap::try_from` (validating) and `HeightMapJson::from`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeightMapJson {
    /// `[x0, y0]` (m).
    pub origin: [f64; 2],
    /// `[dx, dy]` (m).
    pub cell_size: [f64; 2],
    /// Number of rows (along x).
    pub rows: usize,
    /// Number of columns (along y).
    pub cols: usize,
    /// Floor height (m).
    pub floor_z: f64,
    /// Absolute column tops, `rows` arrays of `cols` values (m).
    pub heights: Vec<Vec<f64>>,
}

/// A validated height map (see the [module docs](self) for conventions).
///
/// Serialises to and from [`HeightMapJson`]; the wall mask is not part of the JSON format (a map
/// read from JSON has no wall cells; pad it with [`HeightMap::pad_walls`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "HeightMapJson", into = "HeightMapJson")]
pub struct HeightMap {
    spec: GridSpec,
    heights: Array2<f64>,
    walls: Array2<bool>,
}

impl TryFrom<HeightMapJson> for HeightMap {
    type Error = EnvError;
    fn try_from(j: HeightMapJson) -> Result<Self, EnvError> {
        let spec = GridSpec {
            origin: j.origin,
            cell_size: j.cell_size,
            rows: j.rows,
            cols: j.cols,
            floor_z: j.floor_z,
        };
        spec.validate()?;
        if j.heights.len() != j.rows {
            return Err(EnvError::field(
                "heightmap.heights",
                format!(
                    "has {} rows but heightmap.rows = {}; give one array per row",
                    j.heights.len(),
                    j.rows
                ),
            ));
        }
        let mut flat = Vec::with_capacity(j.rows * j.cols);
        for (r, row) in j.heights.iter().enumerate() {
            if row.len() != j.cols {
                return Err(EnvError::field(
                    format!("heightmap.heights[{r}]"),
                    format!(
                        "has {} values but heightmap.cols = {} (ragged rows)",
                        row.len(),
                        j.cols
                    ),
                ));
            }
            for (c, v) in row.iter().enumerate() {
                if !v.is_finite() {
                    return Err(EnvError::field(
                        format!("heightmap.heights[{r}][{c}]"),
                        format!("must be finite, got {v}"),
                    ));
                }
            }
            flat.extend_from_slice(row);
        }
        let heights = Array2::from_shape_vec((j.rows, j.cols), flat)
            .map_err(|e| EnvError::field("heightmap.heights", e.to_string()))?;
        HeightMap::new(spec, heights)
    }
}

impl From<HeightMap> for HeightMapJson {
    fn from(m: HeightMap) -> Self {
        HeightMapJson {
            origin: m.spec.origin,
            cell_size: m.spec.cell_size,
            rows: m.spec.rows,
            cols: m.spec.cols,
            floor_z: m.spec.floor_z,
            heights: m.heights.outer_iter().map(|row| row.to_vec()).collect(),
        }
    }
}

impl HeightMap {
    /// A height map from a grid spec and a `rows × cols` array of absolute column tops.
    ///
    /// Errors when the spec is invalid, the array shape differs from `(rows, cols)` or a height is
    /// not finite. Heights below `floor_z` are accepted as given.
    pub fn new(spec: GridSpec, heights: Array2<f64>) -> Result<Self, EnvError> {
        spec.validate()?;
        if heights.dim() != (spec.rows, spec.cols) {
            return Err(EnvError::field(
                "heightmap.heights",
                format!(
                    "has shape {:?} but rows × cols = {} × {}",
                    heights.dim(),
                    spec.rows,
                    spec.cols
                ),
            ));
        }
        if let Some(((r, c), v)) = heights.indexed_iter().find(|(_, v)| !v.is_finite()) {
            return Err(EnvError::field(
                format!("heightmap.heights[{r}][{c}]"),
                format!("must be finite, got {v}"),
            ));
        }
        let walls = Array2::from_elem((spec.rows, spec.cols), false);
        Ok(HeightMap {
            spec,
            heights,
            walls,
        })
    }

    /// A map with every cell at the floor.
    pub fn flat(spec: GridSpec) -> Result<Self, EnvError> {
        spec.validate()?;
        Self::new(
            spec,
            Array2::from_elem((spec.rows, spec.cols), spec.floor_z),
        )
    }

    /// Parses the JSON `heightmap` object (DESIGN §6), validating it.
    pub fn from_json_str(json: &str) -> Result<Self, EnvError> {
        let j: HeightMapJson = serde_json::from_str(json)?;
        HeightMap::try_from(j)
    }

    /// Writes the JSON `heightmap` object (DESIGN §6).
    pub fn to_json_string(&self) -> String {
        // Serialising plain numbers and arrays cannot fail.
        serde_json::to_string(&HeightMapJson::from(self.clone())).unwrap_or_default()
    }

    /// The grid geometry.
    pub fn spec(&self) -> &GridSpec {
        &self.spec
    }
    /// Number of rows (along x).
    pub fn rows(&self) -> usize {
        self.spec.rows
    }
    /// Number of columns (along y).
    pub fn cols(&self) -> usize {
        self.spec.cols
    }
    /// `[x0, y0]` (m).
    pub fn origin(&self) -> [f64; 2] {
        self.spec.origin
    }
    /// `[dx, dy]` (m).
    pub fn cell_size(&self) -> [f64; 2] {
        self.spec.cell_size
    }
    /// Floor height (m).
    pub fn floor_z(&self) -> f64 {
        self.spec.floor_z
    }
    /// The absolute column tops, shape `(rows, cols)`.
    pub fn heights(&self) -> &Array2<f64> {
        &self.heights
    }
    /// The wall mask, shape `(rows, cols)`: `true` for padded wall cells.
    pub fn wall_mask(&self) -> &Array2<bool> {
        &self.walls
    }
    /// Column top of cell `(r, c)`, or `None` outside the grid.
    pub fn height(&self, r: usize, c: usize) -> Option<f64> {
        self.heights.get((r, c)).copied()
    }
    /// Whether `(r, c)` is a wall cell (`false` outside the grid).
    pub fn is_wall(&self, r: usize, c: usize) -> bool {
        self.walls.get((r, c)).copied().unwrap_or(false)
    }
    /// Sets the column top of cell `(r, c)`. Errors outside the grid or for a non-finite value.
    pub fn set_height(&mut self, r: usize, c: usize, z: f64) -> Result<(), EnvError> {
        if !z.is_finite() {
            return Err(EnvError::field(
                format!("heightmap.heights[{r}][{c}]"),
                format!("must be finite, got {z}"),
            ));
        }
        match self.heights.get_mut((r, c)) {
            Some(h) => {
                *h = z;
                Ok(())
            }
            None => Err(EnvError::field(
                "cell",
                format!(
                    "({r}, {c}) is outside the {} × {} grid",
                    self.spec.rows, self.spec.cols
                ),
            )),
        }
    }
    /// The cell containing `(x, y)`, or `None` outside the grid.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        self.spec.cell_of(x, y)
    }
    /// Centre `[x, y]` of cell `(r, c)`.
    pub fn cell_center(&self, r: usize, c: usize) -> [f64; 2] {
        self.spec.cell_center(r, c)
    }
    /// Highest column top (m).
    pub fn max_height(&self) -> f64 {
        self.heights
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    }
    /// Lowest column top (m).
    pub fn min_height(&self) -> f64 {
        self.heights.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// The height map of a set of boxes (any orientation) over `spec`'s grid.
    ///
    /// Each cell gets the exact maximum z of all boxes over the cell's footprint (the highest
    /// point of `box ∩ (cell × ℝ)`), or `floor_z` when no box reaches into it (and never less
    /// than `floor_z`). The footprint is shrunk by 1 nm so that a box face lying exactly on a cell
    /// border does not raise the neighbouring cell.
    pub fn from_boxes(boxes: &[BoxObject], spec: &GridSpec) -> Result<Self, EnvError> {
        spec.validate()?;
        validate_boxes(boxes)?;
        let mut heights = Array2::from_elem((spec.rows, spec.cols), spec.floor_z);
        const SHRINK: f64 = 1e-9;
        for b in boxes {
            let corners = b.corners();
            let (mut xmin, mut xmax, mut ymin, mut ymax) = (
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
            );
            for p in &corners {
                xmin = xmin.min(p.x);
                xmax = xmax.max(p.x);
                ymin = ymin.min(p.y);
                ymax = ymax.max(p.y);
            }
            let Some((r0, r1)) =
                index_span(xmin, xmax, spec.origin[0], spec.cell_size[0], spec.rows)
            else {
                continue;
            };
            let Some((c0, c1)) =
                index_span(ymin, ymax, spec.origin[1], spec.cell_size[1], spec.cols)
            else {
                continue;
            };
            let pose = b.pose();
            let half = b.half_extents();
            for r in r0..=r1 {
                for c in c0..=c1 {
                    let (lo, hi) = spec.cell_bounds(r, c);
                    let rect = [
                        lo[0] + SHRINK,
                        hi[0] - SHRINK,
                        lo[1] + SHRINK,
                        hi[1] - SHRINK,
                    ];
                    if let Some(z) = box_max_z_over_rect(&corners, &pose, &half, rect) {
                        let h = &mut heights[(r, c)];
                        if z > *h {
                            *h = z;
                        }
                    }
                }
            }
        }
        Self::new(*spec, heights)
    }

    /// Max-pool (resample) to `rows × cols` over the same footprint.
    ///
    /// Each target cell takes the maximum of every source cell it overlaps (with positive area),
    /// so no column is ever lowered: every source cell's height is ≤ that of each target cell
    /// overlapping it. Works for any target size (down- or up-sampling). The wall mask is pooled
    /// with OR; pool before padding.
    pub fn max_pool(&self, rows: usize, cols: usize) -> Result<Self, EnvError> {
        if rows == 0 || cols == 0 {
            return Err(EnvError::field(
                "max_pool target",
                format!("must be at least 1 × 1, got {rows} × {cols}"),
            ));
        }
        let (sr, sc) = (self.spec.rows, self.spec.cols);
        let spec = GridSpec {
            origin: self.spec.origin,
            cell_size: [
                self.spec.cell_size[0] * sr as f64 / rows as f64,
                self.spec.cell_size[1] * sc as f64 / cols as f64,
            ],
            rows,
            cols,
            floor_z: self.spec.floor_z,
        };
        let mut heights = Array2::from_elem((rows, cols), f64::NEG_INFINITY);
        let mut walls = Array2::from_elem((rows, cols), false);
        for r in 0..rows {
            let (i0, i1) = pool_window(r, rows, sr);
            for c in 0..cols {
                let (j0, j1) = pool_window(c, cols, sc);
                let mut m = f64::NEG_INFINITY;
                let mut w = false;
                for i in i0..i1 {
                    for j in j0..j1 {
                        m = m.max(self.heights[(i, j)]);
                        w |= self.walls[(i, j)];
                    }
                }
                heights[(r, c)] = m;
                walls[(r, c)] = w;
            }
        }
        let mut out = Self::new(spec, heights)?;
        out.walls = walls;
        Ok(out)
    }

    /// Max-pool to the planning size [`DEFAULT_ROWS`] × [`DEFAULT_COLS`] (30 × 40).
    pub fn max_pool_default(&self) -> Result<Self, EnvError> {
        self.max_pool(DEFAULT_ROWS, DEFAULT_COLS)
    }

    /// Adds the bin walls as a border of `cells` cells on every side, at `rim_z`, and marks them in
    /// the wall mask (so carving can never cut them).
    ///
    /// The result has `(rows + 2·cells) × (cols + 2·cells)` cells with the same cell size; its
    /// origin moves by `−cells` cells. For a map over the bin's inner footprint the border lies
    /// over (and beyond) the real walls; see [`DEFAULT_WALL_PADDING_CELLS`]. `cells = 0` returns a
    /// copy.
    pub fn pad_walls(&self, cells: usize, rim_z: f64) -> Result<Self, EnvError> {
        check_finite("rim_z", &[rim_z])?;
        let n = cells;
        let (rows, cols) = (self.spec.rows + 2 * n, self.spec.cols + 2 * n);
        let spec = GridSpec {
            origin: [
                self.spec.origin[0] - n as f64 * self.spec.cell_size[0],
                self.spec.origin[1] - n as f64 * self.spec.cell_size[1],
            ],
            cell_size: self.spec.cell_size,
            rows,
            cols,
            floor_z: self.spec.floor_z,
        };
        let mut heights = Array2::from_elem((rows, cols), rim_z);
        let mut walls = Array2::from_elem((rows, cols), true);
        for ((r, c), h) in self.heights.indexed_iter() {
            heights[(r + n, c + n)] = *h;
            walls[(r + n, c + n)] = self.walls[(r, c)];
        }
        let mut out = Self::new(spec, heights)?;
        out.walls = walls;
        Ok(out)
    }

    /// Cells (not walls) whose column capsule comes closer than `margin` to any of `capsules`.
    ///
    /// The column capsule of a cell is vertical through the cell centre, from `world_bottom_z` to
    /// the column top, with radius `column_radius` (the capsule model of
    /// [`crate::CapsuleHeightMapEnv`]). `margin = 0` selects exactly the intersecting columns.
    /// Sorted by `(r, c)`, without duplicates.
    pub fn cells_hit_by(
        &self,
        capsules: &[Capsule],
        column_radius: f64,
        world_bottom_z: f64,
        margin: f64,
    ) -> Vec<(usize, usize)> {
        let mut hit = Array2::from_elem((self.spec.rows, self.spec.cols), false);
        for cap in capsules {
            let (a, b, rq) = (cap.segment.a, cap.segment.b, cap.radius);
            let reach = rq + column_radius + margin.max(0.0);
            let Some((r0, r1)) = center_span(
                a.x.min(b.x) - reach,
                a.x.max(b.x) + reach,
                self.spec.origin[0],
                self.spec.cell_size[0],
                self.spec.rows,
            ) else {
                continue;
            };
            let Some((c0, c1)) = center_span(
                a.y.min(b.y) - reach,
                a.y.max(b.y) + reach,
                self.spec.origin[1],
                self.spec.cell_size[1],
                self.spec.cols,
            ) else {
                continue;
            };
            for r in r0..=r1 {
                for c in c0..=c1 {
                    if self.walls[(r, c)] || hit[(r, c)] {
                        continue;
                    }
                    let [cx, cy] = self.spec.cell_center(r, c);
                    let top = self.heights[(r, c)];
                    let d = capsule_capsule_distance(
                        &a,
                        &b,
                        rq,
                        &Point3::new(cx, cy, world_bottom_z.min(top)),
                        &Point3::new(cx, cy, top),
                        column_radius,
                    );
                    if d.distance < margin {
                        hit[(r, c)] = true;
                    }
                }
            }
        }
        hit.indexed_iter()
            .filter(|(_, h)| **h)
            .map(|(rc, _)| rc)
            .collect()
    }

    /// Carving (paper §IV-D): sets every non-wall cell returned by [`HeightMap::cells_hit_by`] to
    /// `floor_z` and returns those cells. Wall cells are never carved.
    pub fn carve(
        &mut self,
        capsules: &[Capsule],
        column_radius: f64,
        world_bottom_z: f64,
        margin: f64,
    ) -> Vec<(usize, usize)> {
        let cells = self.cells_hit_by(capsules, column_radius, world_bottom_z, margin);
        for &(r, c) in &cells {
            self.heights[(r, c)] = self.spec.floor_z;
        }
        cells
    }
}

/// Source index window `[lo, hi)` of target cell `k` of `n_target` over `n_source` cells.
fn pool_window(k: usize, n_target: usize, n_source: usize) -> (usize, usize) {
    let lo = k * n_source / n_target;
    let hi = ((k + 1) * n_source).div_ceil(n_target);
    (lo, hi.max(lo + 1).min(n_source))
}

/// Indices of the cells whose extent `[o + i·d, o + (i+1)·d)` meets `[lo, hi]`, clamped to the grid.
pub(crate) fn index_span(lo: f64, hi: f64, o: f64, d: f64, n: usize) -> Option<(usize, usize)> {
    let a = ((lo - o) / d).floor();
    let b = ((hi - o) / d).floor();
    clamp_span(a, b, n)
}

/// Indices of the cells whose centre `o + (i + ½)·d` lies in `[lo, hi]`, clamped to the grid.
#[inline]
pub(crate) fn center_span(lo: f64, hi: f64, o: f64, d: f64, n: usize) -> Option<(usize, usize)> {
    let a = ((lo - o) / d - 0.5).ceil();
    let b = ((hi - o) / d - 0.5).floor();
    clamp_span(a, b, n)
}

#[inline]
fn clamp_span(a: f64, b: f64, n: usize) -> Option<(usize, usize)> {
    let top = (n as f64) - 1.0;
    // Written so that NaN bounds give None.
    if !(b >= 0.0 && a <= top && a <= b) {
        return None;
    }
    let a = if a > 0.0 { a } else { 0.0 };
    let b = if b < top { b } else { top };
    Some((a as usize, b as usize))
}

/// Exact maximum z of a box over the closed rectangle `[x0, x1] × [y0, y1]`, or `None` when the
/// box does not reach over it. The maximum of a linear function over the convex polytope
/// `box ∩ prism` is at one of its vertices, which are: box corners inside the prism, box edges
/// crossing a prism side plane, and the prism's vertical edges crossing the box.
pub(crate) fn box_max_z_over_rect(
    corners: &[Point3<f64>; 8],
    pose: &nalgebra::Isometry3<f64>,
    half: &Vector3<f64>,
    rect: [f64; 4],
) -> Option<f64> {
    box_extreme_z_over_rect(corners, pose, half, rect, false)
}

/// Exact minimum z of a box over the closed rectangle (the lowest point of its underside there),
/// or `None` when the box does not reach over it; the same vertex enumeration as
/// [`box_max_z_over_rect`].
pub(crate) fn box_min_z_over_rect(
    corners: &[Point3<f64>; 8],
    pose: &nalgebra::Isometry3<f64>,
    half: &Vector3<f64>,
    rect: [f64; 4],
) -> Option<f64> {
    box_extreme_z_over_rect(corners, pose, half, rect, true)
}

/// The extreme (highest, or with `lowest` the lowest) z of a box over a closed rectangle.
fn box_extreme_z_over_rect(
    corners: &[Point3<f64>; 8],
    pose: &nalgebra::Isometry3<f64>,
    half: &Vector3<f64>,
    rect: [f64; 4],
    lowest: bool,
) -> Option<f64> {
    let [x0, x1, y0, y1] = rect;
    if x0 > x1 || y0 > y1 {
        return None;
    }
    let inside = |x: f64, y: f64| x >= x0 && x <= x1 && y >= y0 && y <= y1;
    // `sign` turns the minimum into a maximum: max(sign·z).
    let sign = if lowest { -1.0 } else { 1.0 };
    let mut best = f64::NEG_INFINITY;
    // (a) corners.
    for p in corners {
        if inside(p.x, p.y) {
            best = best.max(sign * p.z);
        }
    }
    // (b) edges against the four side planes.
    for i in 0..8usize {
        for k in 0..3 {
            let j = i ^ (1 << k);
            if j < i {
                continue;
            }
            let (p, q) = (corners[i], corners[j]);
            let d = q - p;
            for (axis, plane) in [(0usize, x0), (0, x1), (1, y0), (1, y1)] {
                let (pa, da) = (p[axis], d[axis]);
                if da.abs() < 1e-15 {
                    continue;
                }
                let t = (plane - pa) / da;
                if !(0.0..=1.0).contains(&t) {
                    continue;
                }
                let x = p + d * t;
                let (ox, oy) = if axis == 0 {
                    (plane, x.y)
                } else {
                    (x.x, plane)
                };
                if inside(ox, oy) {
                    best = best.max(sign * x.z);
                }
            }
        }
    }
    // (c) the prism's vertical edges through the box (slab test in the box frame).
    let inv = pose.inverse();
    let dir = inv.rotation * Vector3::z();
    for (x, y) in [(x0, y0), (x0, y1), (x1, y0), (x1, y1)] {
        let o = inv * Point3::new(x, y, 0.0);
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        let mut empty = false;
        for k in 0..3 {
            if dir[k].abs() < 1e-15 {
                if o[k].abs() > half[k] {
                    empty = true;
                    break;
                }
            } else {
                let t1 = (-half[k] - o[k]) / dir[k];
                let t2 = (half[k] - o[k]) / dir[k];
                lo = lo.max(t1.min(t2));
                hi = hi.min(t1.max(t2));
            }
        }
        if !empty && lo <= hi && hi.is_finite() {
            best = best.max(if lowest { -lo } else { hi });
        }
    }
    best.is_finite().then_some(sign * best)
}

//! The paper's capsule height-map environment (§IV-D): every cell is a vertical capsule.
//!
//! # The capsule model
//!
//! Cell `(r, c)` with column top `z_rc` becomes a capsule whose axis runs vertically through the
//! cell centre `(cx, cy)` from the **world bottom** `z0` up to `z_rc`, with radius `rc`:
//!
//! - `rc` defaults to [`ColumnRadius::BoundingCircle`], half the cell diagonal
//!   `½·sqrt(dx² + dy²)`, the smallest radius whose disc covers the whole square column, so the
//!   model never misses an obstacle inside the cell (for 30 × 40 over the default bin,
//!   `rc ≈ 16.2 mm`). As in the paper, the hemispherical top cap adds up to `rc` above the
//!   column top: the model over-approximates, never under-approximates.
//! - `z0 = min(floor_z, lowest column) − world_bottom_depth` (default 1 m below), far outside the
//!   robot's reach, so the lower cap never matters (the move-up rule assumes this).
//!
//! # Queries
//!
//! [`CollisionEnv::clearance`] returns the closest column capsule with signed distance
//! `|p − q| − rq − rc` (`p` on the query axis, `q` on the column axis: `env_point` is on the
//! column's **axis**). `max_distance` filters on this plain distance; ties go to the lowest cell
//! index, so the answer never depends on the visiting order (the tests compare it with
//! [`CapsuleHeightMapEnv::clearance_brute_force`] for equality).
//!
//! Broad phase (no loop over all cells, no allocation):
//!
//! 1. The grid is stored twice, by rows and transposed by columns; a query sweeps the orientation
//!    whose lines its xy projection crosses fewest of.
//! 2. The cells under the query's middle and ends are tested first ("seeds"); then lines are
//!    swept outwards from the middle one. The horizontal reach `rq + rc + best` shrinks with the
//!    best distance so far, and a direction stops at the first line beyond it.
//! 3. Per line, only the part of the query segment within reach of the line is kept, minus the
//!    part higher than the line's tallest column + radii + best; per cell, a column whose top is
//!    lower than that part's lowest point by more than radii + best is skipped with one
//!    comparison.
//! 4. Surviving cells run the closed-form kernel against a vertical half-line
//!    ([`VerticalQuery`], no division per cell).
//!
//! Then the paper's **move-up rule**: when the query's axis intersects the closest column
//! capsule (`|p − q| ≤ rc`), the distance becomes `−δ`, `δ` the smallest upward shift of the query
//! capsule that clears that column (closed form, see [`crate::geometry::move_up_distance`]) and
//! the direction `+z`. `−δ` is never above the plain distance (a shift of length `δ` clears, and
//! the distance is 1-Lipschitz in translations).
//!
//! # Padding and carving
//!
//! [`CapsuleHeightMapEnv::for_bin`] pads the map with the bin walls (a border of
//! [`CapsuleModelSettings::wall_padding_cells`] cells at rim height, marked as walls).
//! [`CapsuleHeightMapEnv::carve`] removes every non-wall column that intersects the grasped box's
//! capsules at the start pose (paper §IV-D "Carving").

use nalgebra::{Point3, Vector3};
use parry3d_f64::shape::Capsule;
use serde::{Deserialize, Serialize};

use crate::carve::CarvedCell;
use crate::env::{capsule_is_finite, Clearance, CollisionEnv};
use crate::error::{check_finite, EnvError};
use crate::geometry::{
    closest_points_segment_segment, fallback_normal, move_up_distance, VerticalQuery,
};
use crate::heightmap::{center_span, HeightMap, DEFAULT_WALL_PADDING_CELLS};
use crate::range_max::LineRangeMax;
use crate::scene::Bin;
use crate::shape::{BoxColumnQuery, Contact, OrientedBox, QueryShape, MIN_MOVE_UP_NORMAL_Z};

/// How the radius of a column capsule is chosen from the cell size `dx × dy`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ColumnRadius {
    /// `½·sqrt(dx² + dy²)`: the disc covers the whole cell (conservative). (default)
    #[default]
    BoundingCircle,
    /// `½·min(dx, dy)`: the disc inscribed in the cell (tighter, may miss cell corners).
    Inscribed,
    /// A fixed radius (m), > 0.
    Fixed(f64),
}

/// What carving does to a carved cell of the capsule model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CarveMode {
    /// The column capsule is removed from the model (the paper: "carve out (remove) any capsule").
    /// The height map itself records the cell at `floor_z`. (default)
    ///
    /// Removing rather than lowering matters: a floor-level column still reaches `rc` above the
    /// floor, so a grasped box resting on the floor would stay "in collision" with the columns
    /// under it and every start would be in collision.
    #[default]
    Remove,
    /// The column is lowered to `floor_z` and stays in the model.
    SetToFloor,
}

/// Settings of the capsule height-map model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CapsuleModelSettings {
    /// Column capsule radius policy (default: `BoundingCircle`, half the cell diagonal).
    pub column_radius: ColumnRadius,
    /// Depth (m) of the world bottom `z0` below the lowest of the floor and every column top
    /// (default: 1.0).
    pub world_bottom_depth: f64,
    /// Thickness of the wall border added by [`CapsuleHeightMapEnv::for_bin`], in cells
    /// (default: 2, [`DEFAULT_WALL_PADDING_CELLS`]).
    pub wall_padding_cells: usize,
    /// What carving does to carved columns (default: `Remove`).
    pub carve_mode: CarveMode,
}

impl Default for CapsuleModelSettings {
    fn default() -> Self {
        CapsuleModelSettings {
            column_radius: ColumnRadius::BoundingCircle,
            world_bottom_depth: 1.0,
            wall_padding_cells: DEFAULT_WALL_PADDING_CELLS,
            carve_mode: CarveMode::Remove,
        }
    }
}

impl CapsuleModelSettings {
    /// Checks a positive finite fixed radius and a finite, positive world-bottom depth.
    pub fn validate(&self) -> Result<(), EnvError> {
        if let ColumnRadius::Fixed(r) = self.column_radius {
            if !(r.is_finite() && r > 0.0) {
                return Err(EnvError::field(
                    "capsule_model.column_radius",
                    format!("a fixed radius must be finite and > 0 m, got {r}"),
                ));
            }
        }
        if !(self.world_bottom_depth.is_finite() && self.world_bottom_depth > 0.0) {
            return Err(EnvError::field(
                "capsule_model.world_bottom_depth",
                format!("must be finite and > 0 m, got {}", self.world_bottom_depth),
            ));
        }
        Ok(())
    }
}

/// The capsule model of a height map (see the [module docs](self)).
#[derive(Clone, Debug)]
pub struct CapsuleHeightMapEnv {
    map: HeightMap,
    /// The grid swept by rows (lines at fixed x) and, transposed, by columns (lines at fixed
    /// y). Each query sweeps the orientation in which its xy projection crosses fewer lines.
    by_rows: Sweep,
    by_cols: Sweep,
    rows: usize,
    cols: usize,
    x0: f64,
    y0: f64,
    inv_dx: f64,
    inv_dy: f64,
    rows_f: f64,
    cols_f: f64,
    radius: f64,
    z0: f64,
    carve_mode: CarveMode,
    carved: Vec<(usize, usize)>,
    carved_mask: Vec<bool>,
    support_mask: Vec<bool>,
    name: String,
}

/// One orientation of the grid: `n_lines` lines of `n_cells` contiguous cells. For rows, a line
/// is a row (fixed x) and its cells run along y; transposed, a line is a column.
#[derive(Clone, Debug)]
struct Sweep {
    transposed: bool,
    n_lines: usize,
    n_cells: usize,
    /// Centre coordinate of each line (x for rows, y for columns).
    line_c: Vec<f64>,
    /// Centre coordinate of each cell along a line.
    cell_c: Vec<f64>,
    /// Column tops, line-major; `-∞` for removed (carved) columns.
    tops: Vec<f64>,
    /// Highest top of any window of a line (and so of each whole line, [`Sweep::line_max`]).
    range_max: LineRangeMax,
    u0: f64,
    inv_du: f64,
    v0: f64,
    inv_dv: f64,
    last_cell: f64,
}

impl Sweep {
    #[allow(clippy::too_many_arguments)]
    fn new(
        tops_rm: &[f64],
        rows: usize,
        cols: usize,
        xs: &[f64],
        ys: &[f64],
        origin: [f64; 2],
        cell: [f64; 2],
        transposed: bool,
    ) -> Self {
        let (n_lines, n_cells) = if transposed {
            (cols, rows)
        } else {
            (rows, cols)
        };
        let tops: Vec<f64> = if transposed {
            (0..cols)
                .flat_map(|c| (0..rows).map(move |r| tops_rm[r * cols + c]))
                .collect()
        } else {
            tops_rm.to_vec()
        };
        let (line_c, cell_c) = if transposed {
            (ys.to_vec(), xs.to_vec())
        } else {
            (xs.to_vec(), ys.to_vec())
        };
        let (u0, du, v0, dv) = if transposed {
            (origin[1], cell[1], origin[0], cell[0])
        } else {
            (origin[0], cell[0], origin[1], cell[1])
        };
        Sweep {
            transposed,
            n_lines,
            n_cells,
            line_c,
            cell_c,
            range_max: LineRangeMax::new(&tops, n_lines, n_cells),
            tops,
            u0,
            inv_du: 1.0 / du,
            v0,
            inv_dv: 1.0 / dv,
            last_cell: (n_cells - 1) as f64,
        }
    }

    /// The highest top of line `line` (`-∞` when every column of it is carved).
    #[inline(always)]
    fn line_max(&self, line: usize) -> f64 {
        self.range_max.max(line, 0, self.n_cells - 1)
    }

    /// Lines whose centre `u0 + (l + ½)·du` lies in `[lo, hi]` (no division, no libm call).
    #[inline(always)]
    fn line_span(&self, lo: f64, hi: f64) -> Option<(usize, usize)> {
        let f_lo = (lo - self.u0) * self.inv_du - 0.5;
        let f_hi = (hi - self.u0) * self.inv_du - 0.5;
        let last = (self.n_lines - 1) as f64;
        if !(f_hi >= 0.0 && f_lo <= last && f_lo <= f_hi) {
            return None;
        }
        let lo = f_lo.max(0.0);
        let mut l0 = lo as i64;
        if (l0 as f64) < lo {
            l0 += 1;
        }
        let l1 = f_hi.min(last) as i64;
        (l0 <= l1).then_some((l0 as usize, l1 as usize))
    }

    fn set_top(&mut self, r: usize, c: usize, top: f64) {
        let (line, cell) = if self.transposed { (c, r) } else { (r, c) };
        let start = line * self.n_cells;
        self.tops[start + cell] = top;
        self.range_max
            .set_line(line, &self.tops[start..start + self.n_cells]);
    }

    /// The row-major index `r * cols + c` of `(line, cell)`.
    #[inline(always)]
    fn canonical(&self, line: usize, cell: usize) -> usize {
        if self.transposed {
            cell * self.n_lines + line
        } else {
            line * self.n_cells + cell
        }
    }
}

/// Best candidate so far in a query (`index` is row-major).
struct Best {
    distance: f64,
    index: usize,
    t: f64,
    distance_sq: f64,
}

/// A query capsule in the coordinates `(u, v, z)` of one sweep (`u` across lines, `v` along
/// them).
struct Query {
    au: f64,
    av: f64,
    az: f64,
    wv: f64,
    wz: f64,
    inv_wz: f64,
    umin: f64,
    umax: f64,
    inv_wu: f64,
    /// Unit normal of the uv projection (u component) and the inverse of its v component (0 when
    /// the band gives no bound along v).
    nu: f64,
    inv_nv: f64,
    radius_sum: f64,
    zmin: f64,
    /// The kernel, built in the same `(u, v)` coordinates.
    vertical: VerticalQuery,
}

impl Query {
    fn new(a: &Point3<f64>, b: &Point3<f64>, radius_sum: f64, transposed: bool) -> Self {
        let (au, av, bu, bv) = if transposed {
            (a.y, a.x, b.y, b.x)
        } else {
            (a.x, a.y, b.x, b.y)
        };
        let (wu, wv) = (bu - au, bv - av);
        let len = (wu * wu + wv * wv).sqrt();
        let (nu, nv) = if len > 1e-12 {
            (-wv / len, wu / len)
        } else {
            (0.0, 0.0)
        };
        Query {
            au,
            av,
            az: a.z,
            wv,
            wz: b.z - a.z,
            inv_wz: if (b.z - a.z).abs() > 1e-12 {
                1.0 / (b.z - a.z)
            } else {
                0.0
            },
            umin: au.min(bu),
            umax: au.max(bu),
            inv_wu: if wu.abs() > 1e-12 { 1.0 / wu } else { 0.0 },
            nu,
            inv_nv: if nv.abs() > 1e-6 { 1.0 / nv } else { 0.0 },
            radius_sum,
            zmin: a.z.min(b.z),
            vertical: VerticalQuery::new(&Point3::new(au, av, a.z), &Point3::new(bu, bv, b.z)),
        }
    }
}

impl CapsuleHeightMapEnv {
    /// The capsule model of `map` as given (no padding added; the map's wall mask is kept).
    pub fn new(map: HeightMap, settings: &CapsuleModelSettings) -> Result<Self, EnvError> {
        settings.validate()?;
        let [dx, dy] = map.cell_size();
        let radius = match settings.column_radius {
            ColumnRadius::BoundingCircle => 0.5 * (dx * dx + dy * dy).sqrt(),
            ColumnRadius::Inscribed => 0.5 * dx.min(dy),
            ColumnRadius::Fixed(r) => r,
        };
        let z0 = map.floor_z().min(map.min_height()) - settings.world_bottom_depth;
        check_finite("capsule_model.world_bottom", &[z0])?;
        let [x0, y0] = map.origin();
        let (rows, cols) = (map.rows(), map.cols());
        let tops: Vec<f64> = map.heights().iter().copied().collect();
        let xs: Vec<f64> = (0..rows).map(|r| x0 + (r as f64 + 0.5) * dx).collect();
        let ys: Vec<f64> = (0..cols).map(|c| y0 + (c as f64 + 0.5) * dy).collect();
        let sweep = |t| Sweep::new(&tops, rows, cols, &xs, &ys, [x0, y0], [dx, dy], t);
        Ok(CapsuleHeightMapEnv {
            name: format!("capsule height map {rows}x{cols}"),
            by_rows: sweep(false),
            by_cols: sweep(true),
            map,
            rows,
            cols,
            x0,
            y0,
            inv_dx: 1.0 / dx,
            inv_dy: 1.0 / dy,
            rows_f: rows as f64,
            cols_f: cols as f64,
            radius,
            z0,
            carve_mode: settings.carve_mode,
            carved: Vec::new(),
            carved_mask: vec![false; rows * cols],
            support_mask: vec![false; rows * cols],
        })
    }

    /// Pads `map` (normally over the bin's inner footprint) with the bin walls at the rim height,
    /// [`CapsuleModelSettings::wall_padding_cells`] cells thick, then builds the model.
    pub fn for_bin(
        map: HeightMap,
        bin: &Bin,
        settings: &CapsuleModelSettings,
    ) -> Result<Self, EnvError> {
        bin.validate()?;
        let padded = map.pad_walls(settings.wall_padding_cells, bin.rim_z())?;
        Self::new(padded, settings)
    }

    /// Carving (paper §IV-D): removes (or lowers, per [`CarveMode`]) every non-wall column whose
    /// capsule comes closer than `margin` (m; 0 = intersecting) to one of `grasped` (the grasped
    /// box's world-frame capsules at the start pose). Returns the cells carved by this call, sorted
    /// by `(r, c)`; wall cells are never carved. The height map records carved cells at `floor_z`.
    pub fn carve(&mut self, grasped: &[Capsule], margin: f64) -> Vec<(usize, usize)> {
        let hits = self.map.cells_hit_by(grasped, self.radius, self.z0, margin);
        let floor = self.map.floor_z();
        let mut out = Vec::with_capacity(hits.len());
        for (r, c) in hits {
            if self.top(r, c) == f64::NEG_INFINITY || self.carved.contains(&(r, c)) {
                continue;
            }
            // The cell is inside the grid (it came from the map), so this cannot fail.
            if self.map.set_height(r, c, floor).is_err() {
                continue;
            }
            let top = match self.carve_mode {
                CarveMode::Remove => f64::NEG_INFINITY,
                CarveMode::SetToFloor => floor,
            };
            self.by_rows.set_top(r, c, top);
            self.by_cols.set_top(r, c, top);
            self.carved.push((r, c));
            self.carved_mask[r * self.cols + c] = true;
            out.push((r, c));
        }
        out
    }

    /// Carves only the target (see [`crate::carve`]): lowers each listed cell — computed on this
    /// model's own (padded) [`height_map`](Self::height_map) by
    /// [`target_cells_from_pose`](crate::target_cells_from_pose) or
    /// [`target_cells_from_instances`](crate::target_cells_from_instances) — to its new height,
    /// keeping the column in the model. Wall cells, cells outside the grid, non-finite heights
    /// and heights above the current top are skipped (carving never raises a column). Returns the
    /// cells lowered, in the given order.
    pub fn carve_cells(&mut self, cells: &[CarvedCell]) -> Vec<(usize, usize)> {
        let mut out = Vec::with_capacity(cells.len());
        for cell in cells {
            let (r, c, z) = (cell.row, cell.col, cell.height);
            if r >= self.rows || c >= self.cols || self.map.is_wall(r, c) || !z.is_finite() {
                continue;
            }
            let top = self.top(r, c);
            if !(z <= top) {
                continue;
            }
            if self.map.set_height(r, c, z).is_err() {
                continue;
            }
            self.by_rows.set_top(r, c, z);
            self.by_cols.set_top(r, c, z);
            if !self.carved_mask[r * self.cols + c] {
                self.carved.push((r, c));
                self.carved_mask[r * self.cols + c] = true;
            }
            self.support_mask[r * self.cols + c] = cell.support;
            out.push((r, c));
        }
        out
    }

    /// The (padded, carved) height map behind the model.
    pub fn height_map(&self) -> &HeightMap {
        &self.map
    }
    /// Radius of every column capsule (m).
    pub fn column_radius(&self) -> f64 {
        self.radius
    }
    /// The world bottom `z0` (m): the lower end of every column axis.
    pub fn world_bottom_z(&self) -> f64 {
        self.z0
    }
    /// Whether cell `(r, c)` was carved.
    #[inline]
    pub fn is_carved(&self, r: usize, c: usize) -> bool {
        self.carved_mask
            .get(r * self.cols + c)
            .copied()
            .unwrap_or(false)
    }

    /// Whether cell `(r, c)` was carved as a pure support of the grasped box (its new top is no
    /// higher than the box's underside over it; see [`CarvedCell::support`]).
    #[inline]
    pub fn is_support(&self, r: usize, c: usize) -> bool {
        self.support_mask
            .get(r * self.cols + c)
            .copied()
            .unwrap_or(false)
    }

    /// All cells carved so far, in carving order.
    pub fn carved_cells(&self) -> &[(usize, usize)] {
        &self.carved
    }
    /// Number of rows of the (padded) grid.
    pub fn rows(&self) -> usize {
        self.rows
    }
    /// Number of columns of the (padded) grid.
    pub fn cols(&self) -> usize {
        self.cols
    }
    /// `(r, c)` of an obstacle index `r * cols + c`.
    pub fn cell_of_index(&self, index: usize) -> (usize, usize) {
        (index / self.cols.max(1), index % self.cols.max(1))
    }
    /// The column capsule of cell `(r, c)`; `None` outside the grid or when it was removed.
    pub fn column_capsule(&self, r: usize, c: usize) -> Option<Capsule> {
        if r >= self.rows || c >= self.cols {
            return None;
        }
        let top = self.top(r, c);
        if top == f64::NEG_INFINITY {
            return None;
        }
        let (cx, cy) = self.center(r, c);
        Some(Capsule::new(
            Point3::new(cx, cy, self.z0),
            Point3::new(cx, cy, top),
            self.radius,
        ))
    }

    #[inline(always)]
    fn top(&self, r: usize, c: usize) -> f64 {
        self.by_rows.tops[r * self.cols + c]
    }

    #[inline(always)]
    fn center(&self, r: usize, c: usize) -> (f64, f64) {
        (self.by_rows.line_c[r], self.by_rows.cell_c[c])
    }

    #[inline(always)]
    fn cell_containing(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let fr = (x - self.x0) * self.inv_dx;
        let fc = (y - self.y0) * self.inv_dy;
        // Truncation equals floor for the non-negative values that pass the test.
        if fr >= 0.0 && fc >= 0.0 && fr < self.rows_f && fc < self.cols_f {
            Some((
                (fr as i64 as usize).min(self.rows - 1),
                (fc as i64 as usize).min(self.cols - 1),
            ))
        } else {
            None
        }
    }

    /// Records row-major cell `index` with kernel result `(t, d2)` if it beats `best` (ties: the
    /// lowest cell index wins, so the result does not depend on the visiting order).
    #[inline(always)]
    fn accept(index: usize, t: f64, d2: f64, radius_sum: f64, best: &mut Best) {
        let thr = best.distance + radius_sum;
        if thr < 0.0 || d2 > thr * thr {
            return;
        }
        let d = d2.sqrt() - radius_sum;
        if d < best.distance
            || (d == best.distance && best.index != usize::MAX && index < best.index)
        {
            *best = Best {
                distance: d,
                index,
                t,
                distance_sq: d2,
            };
        }
    }

    /// Tests the cells of line `line` of sweep `s` whose centre may lie within `reach` of the
    /// query's projection.
    #[inline(always)]
    fn sweep_line(&self, s: &Sweep, line: usize, reach: f64, q: &Query, best: &mut Best) {
        let cu = s.line_c[line];
        // Part of the query segment within `reach` of this line, across lines. Points of the
        // segment outside it are horizontally farther than `reach` from every cell centre of the
        // line, so they cannot beat `best` there.
        let (t_lo, t_hi) = if q.inv_wu != 0.0 {
            let t1 = (cu - reach - q.au) * q.inv_wu;
            let t2 = (cu + reach - q.au) * q.inv_wu;
            let (lo, hi) = if t1 <= t2 { (t1, t2) } else { (t2, t1) };
            let (lo, hi) = (lo.max(0.0), hi.min(1.0));
            if lo > hi {
                return;
            }
            (lo, hi)
        } else {
            (0.0, 1.0)
        };
        // Points higher than the line's tallest column + radii + best cannot beat `best` on this
        // line: trim them off (for a tilted tool this drops its upper part).
        let zcap = s.line_max(line) + q.radius_sum + best.distance;
        let (t_lo, t_hi) = if q.inv_wz != 0.0 {
            let tz = (zcap - q.az) * q.inv_wz;
            let (lo, hi) = if q.wz > 0.0 {
                (t_lo, t_hi.min(tz))
            } else {
                (t_lo.max(tz), t_hi)
            };
            if lo > hi {
                return;
            }
            (lo, hi)
        } else {
            (t_lo, t_hi)
        };
        // The lowest point of that part: a tighter z bound than the whole segment's.
        let zlo = (q.az + t_lo * q.wz).min(q.az + t_hi * q.wz);
        if zlo > zcap {
            return;
        }
        let (va, vb) = (q.av + t_lo * q.wv, q.av + t_hi * q.wv);
        let (mut vlo, mut vhi) = if va <= vb { (va, vb) } else { (vb, va) };
        vlo -= reach;
        vhi += reach;
        // The band of half-width `reach` around the projection's (infinite) line.
        if q.inv_nv != 0.0 {
            let off = q.nu * (cu - q.au);
            let v1 = q.av + (-reach - off) * q.inv_nv;
            let v2 = q.av + (reach - off) * q.inv_nv;
            let (b1, b2) = if v1 <= v2 { (v1, v2) } else { (v2, v1) };
            vlo = vlo.max(b1);
            vhi = vhi.min(b2);
        }
        // Cells whose centre v0 + (k + ½)·dv lies in [vlo, vhi].
        let f_lo = (vlo - s.v0) * s.inv_dv - 0.5;
        let f_hi = (vhi - s.v0) * s.inv_dv - 0.5;
        if !(f_hi >= 0.0 && f_lo <= s.last_cell && f_lo <= f_hi) {
            return;
        }
        // ceil / floor by truncation through i64 (one instruction each).
        let lo = f_lo.max(0.0);
        let mut k0 = lo as i64;
        if (k0 as f64) < lo {
            k0 += 1;
        }
        let k1 = f_hi.min(s.last_cell) as i64;
        if k0 > k1 {
            return;
        }
        let (k0, k1) = (k0 as usize, k1 as usize);
        let start = line * s.n_cells;
        let tops = &s.tops[start + k0..start + k1 + 1];
        let cells = &s.cell_c[k0..k1 + 1];
        for (k, (&top, &cv)) in tops.iter().zip(cells).enumerate() {
            // The relevant part of the query is above the column top by more than the best
            // distance (removed columns have top = -inf and are always skipped).
            if zlo - top - q.radius_sum > best.distance {
                continue;
            }
            let (t, d2) = q.vertical.closest(cu, cv, top);
            Self::accept(s.canonical(line, k0 + k), t, d2, q.radius_sum, best);
        }
    }

    /// Turns the best candidate into a clearance, applying the move-up rule.
    #[inline]
    fn finish(&self, best: &Best, a: &Point3<f64>, b: &Point3<f64>, radius_sum: f64) -> Clearance {
        let rc = self.radius;
        let (r, c) = (best.index / self.cols, best.index % self.cols);
        let top = self.top(r, c);
        let (cx, cy) = self.center(r, c);
        if best.distance_sq <= rc * rc {
            if let Some(mu) = move_up_distance(a, b, cx, cy, top, radius_sum) {
                return Clearance {
                    distance: -mu.delta,
                    param: mu.param,
                    point: a + (b - a) * mu.param,
                    env_point: Point3::new(cx, cy, top),
                    direction: Vector3::z(),
                    move_up: true,
                    obstacle: best.index,
                };
            }
        }
        let (p, e) = if a.z.min(b.z) <= self.z0 {
            // Below the world bottom: the general kernel was used.
            let pair = closest_points_segment_segment(
                a,
                b,
                &Point3::new(cx, cy, self.z0),
                &Point3::new(cx, cy, top),
            );
            (pair.p, pair.q)
        } else {
            let p = a + (b - a) * best.t;
            (p, Point3::new(cx, cy, p.z.min(top)))
        };
        let diff = p - e;
        let n = diff.norm();
        let direction = if n > 0.0 {
            diff / n
        } else {
            fallback_normal(&(b - a), &Vector3::z())
        };
        Clearance {
            distance: best.distance,
            param: best.t,
            point: p,
            env_point: e,
            direction,
            move_up: false,
            obstacle: best.index,
        }
    }

    fn new_best(max_distance: f64) -> Best {
        Best {
            distance: max_distance,
            index: usize::MAX,
            t: 0.0,
            distance_sq: f64::INFINITY,
        }
    }

    /// The same query as [`CollisionEnv::clearance`] by brute force over **every** cell (a test
    /// oracle for the broad phase; O(rows × cols)). Gives the identical result.
    pub fn clearance_brute_force(&self, capsule: &Capsule, max_distance: f64) -> Option<Clearance> {
        if !capsule_is_finite(capsule) || max_distance.is_nan() {
            return None;
        }
        let (a, b) = (capsule.segment.a, capsule.segment.b);
        let radius_sum = capsule.radius + self.radius;
        let general = a.z.min(b.z) <= self.z0;
        let vertical = VerticalQuery::new(&a, &b);
        let mut best = Self::new_best(max_distance);
        for r in 0..self.rows {
            for c in 0..self.cols {
                let (cx, cy) = self.center(r, c);
                let top = self.top(r, c);
                if top == f64::NEG_INFINITY {
                    continue;
                }
                let (t, d2) = if general {
                    let pair = closest_points_segment_segment(
                        &a,
                        &b,
                        &Point3::new(cx, cy, self.z0),
                        &Point3::new(cx, cy, top),
                    );
                    (pair.s, pair.distance_sq)
                } else {
                    vertical.closest(cx, cy, top)
                };
                Self::accept(r * self.cols + c, t, d2, radius_sum, &mut best);
            }
        }
        (best.index != usize::MAX).then(|| self.finish(&best, &a, &b, radius_sum))
    }
}

impl CapsuleHeightMapEnv {
    /// `(r0, r1, c0, c1)`: the cells whose centre lies within `[x_lo, x_hi] × [y_lo, y_hi]`
    /// ([`center_span`] per axis); `None` when none does.
    #[inline]
    fn cell_window(&self, x: [f64; 2], y: [f64; 2]) -> Option<(usize, usize, usize, usize)> {
        let [dx, dy] = self.map.cell_size();
        let (r0, r1) = center_span(x[0], x[1], self.x0, dx, self.rows)?;
        let (c0, c1) = center_span(y[0], y[1], self.y0, dy, self.cols)?;
        Some((r0, r1, c0, c1))
    }

    /// Every column capsule within `max_distance` of `capsule` (plain distance), with the move-up
    /// rule per column, appended to `out` in cell-index order.
    fn capsule_contacts(&self, capsule: &Capsule, max_distance: f64, out: &mut Vec<Contact>) {
        let (a, b) = (capsule.segment.a, capsule.segment.b);
        let radius_sum = capsule.radius + self.radius;
        let reach = radius_sum + max_distance;
        if !(reach >= 0.0) {
            return;
        }
        let general = a.z.min(b.z) <= self.z0;
        let Some((r0, r1, c0, c1)) = self.cell_window(
            [a.x.min(b.x) - reach, a.x.max(b.x) + reach],
            [a.y.min(b.y) - reach, a.y.max(b.y) + reach],
        ) else {
            return;
        };
        let zmin = a.z.min(b.z);
        let vertical = VerticalQuery::new(&a, &b);
        for r in r0..=r1 {
            // No column of this row's window reaches the query (the per-cell test below, on the
            // window's highest top).
            if self.by_rows.range_max.max(r, c0, c1) + reach < zmin {
                continue;
            }
            for c in c0..=c1 {
                let top = self.top(r, c);
                // Removed columns are -inf; columns whose cap cannot reach the query's bottom.
                if top + reach < zmin {
                    continue;
                }
                let (cx, cy) = self.center(r, c);
                let (t, d2) = if general {
                    let pair = closest_points_segment_segment(
                        &a,
                        &b,
                        &Point3::new(cx, cy, self.z0),
                        &Point3::new(cx, cy, top),
                    );
                    (pair.s, pair.distance_sq)
                } else {
                    vertical.closest(cx, cy, top)
                };
                let d = d2.sqrt() - radius_sum;
                if !(d < max_distance) {
                    continue;
                }
                let best = Best {
                    distance: d,
                    index: r * self.cols + c,
                    t,
                    distance_sq: d2,
                };
                let cl = self.finish(&best, &a, &b, radius_sum);
                let mut ct = self.contact_of(&cl, &best, &a, &b, radius_sum);
                ct.support = self.is_support(r, c);
                ct.wall = self.map.is_wall(r, c);
                out.push(ct);
            }
        }
    }

    /// Every column capsule within `max_distance` of the rounded box `q` (plain distance), with
    /// the move-up rule per column ([`BoxColumnQuery::column`]), appended in cell-index order.
    fn box_contacts(&self, b: &OrientedBox, max_distance: f64, out: &mut Vec<Contact>) {
        let q = BoxColumnQuery::new(b);
        let reach = q.radius + self.radius + max_distance;
        if !(reach >= 0.0) {
            return;
        }
        let hw = q.half_widths;
        let Some((r0, r1, c0, c1)) = self.cell_window(
            [q.center.x - hw.x - reach, q.center.x + hw.x + reach],
            [q.center.y - hw.y - reach, q.center.y + hw.y + reach],
        ) else {
            return;
        };
        let z_bottom = self.z0;
        for r in r0..=r1 {
            // As in `capsule_contacts`: the per-cell height test on the window's highest top.
            if self.by_rows.range_max.max(r, c0, c1) + reach < q.z_min {
                continue;
            }
            for c in c0..=c1 {
                let top = self.top(r, c);
                // Removed columns are -inf (tested apart: with an infinite reach, -inf + inf is
                // NaN and would pass the height test, and the kernel panics on z_top = -inf).
                if top == f64::NEG_INFINITY || top + reach < q.z_min {
                    continue;
                }
                let (cx, cy) = self.center(r, c);
                // The axis is at least the footprint gap from the core box: plain distance
                // ≥ gap − R ≥ max_distance, and no move-up (that needs the axis within rc).
                if q.footprint_gap(cx, cy) >= reach {
                    continue;
                }
                if let Some(h) = q.column(cx, cy, z_bottom, top, self.radius, max_distance) {
                    let mut ct = h.contact(r * self.cols + c);
                    ct.support = self.is_support(r, c);
                    ct.wall = self.map.is_wall(r, c);
                    out.push(ct);
                }
            }
        }
    }

    /// [`CollisionEnv::contacts`] by brute force over every cell with the general segment kernel
    /// and the move-up rule (a test oracle for the culling: the same contacts, to rounding).
    pub fn contacts_brute_force(
        &self,
        shape: &QueryShape,
        max_distance: f64,
        out: &mut Vec<Contact>,
    ) {
        out.clear();
        if !shape.is_valid() || max_distance.is_nan() {
            return;
        }
        for r in 0..self.rows {
            for c in 0..self.cols {
                let top = self.top(r, c);
                if top == f64::NEG_INFINITY {
                    continue;
                }
                let (cx, cy) = self.center(r, c);
                let index = r * self.cols + c;
                match shape {
                    QueryShape::Capsule(cap) => {
                        let (a, b) = (cap.segment.a, cap.segment.b);
                        let radius_sum = cap.radius + self.radius;
                        let pair = closest_points_segment_segment(
                            &a,
                            &b,
                            &Point3::new(cx, cy, self.z0),
                            &Point3::new(cx, cy, top),
                        );
                        let d = pair.distance_sq.sqrt() - radius_sum;
                        if d < max_distance {
                            let best = Best {
                                distance: d,
                                index,
                                t: pair.s,
                                distance_sq: pair.distance_sq,
                            };
                            let cl = self.finish(&best, &a, &b, radius_sum);
                            let mut ct = self.contact_of(&cl, &best, &a, &b, radius_sum);
                            ct.support = self.is_support(r, c);
                            ct.wall = self.map.is_wall(r, c);
                            out.push(ct);
                        }
                    }
                    QueryShape::Cuboid(bx) => {
                        let q = BoxColumnQuery::new(bx);
                        if let Some(h) = q.column(cx, cy, self.z0, top, self.radius, max_distance) {
                            let mut ct = h.contact(index);
                            ct.support = self.is_support(r, c);
                            ct.wall = self.map.is_wall(r, c);
                            out.push(ct);
                        }
                    }
                }
            }
        }
    }
}

impl CapsuleHeightMapEnv {
    /// A capsule clearance as a [`Contact`], with its plain distance (the axis-to-axis distance
    /// minus the radii, as [`Self::finish`] computes it without the move-up rule).
    fn contact_of(
        &self,
        cl: &Clearance,
        best: &Best,
        a: &Point3<f64>,
        b: &Point3<f64>,
        radius_sum: f64,
    ) -> Contact {
        let mut c = contact_of_clearance(cl, radius_sum);
        if cl.move_up {
            let (r, col) = (best.index / self.cols, best.index % self.cols);
            let (cx, cy) = self.center(r, col);
            let top = self.top(r, col);
            let pair = closest_points_segment_segment(
                a,
                b,
                &Point3::new(cx, cy, self.z0),
                &Point3::new(cx, cy, top),
            );
            let diff = pair.p - pair.q;
            let n = diff.norm();
            c.plain = best.distance;
            c.core_overlap = best.distance_sq <= crate::shape::GRAZING * crate::shape::GRAZING;
            c.plain_point = pair.p;
            c.plain_gradient = if n > 1e-12 {
                diff / n
            } else {
                fallback_normal(&(b - a), &Vector3::z())
            };
        }
        c
    }
}

/// A capsule clearance as a [`Contact`]: the plain direction, or under the move-up rule the
/// gradient `n / n_z` of the lift (see [`crate::shape`]). `radius_sum` is the query's plus the
/// column's radius.
pub(crate) fn contact_of_clearance(cl: &Clearance, radius_sum: f64) -> Contact {
    let gradient = if cl.move_up {
        // δ = z_top + s − p.z with s = √(R² − h²) at the axis point p that needs the largest lift;
        // ∇(−δ) = ((p − c)_xy / s, 1). s is recovered from the clearance itself.
        let s = (cl.point.z - cl.env_point.z - cl.distance).max(MIN_MOVE_UP_NORMAL_Z * radius_sum);
        Vector3::new(
            (cl.point.x - cl.env_point.x) / s,
            (cl.point.y - cl.env_point.y) / s,
            1.0,
        )
    } else {
        cl.direction
    };
    Contact {
        distance: cl.distance,
        point: cl.point,
        env_point: cl.env_point,
        gradient,
        move_up: cl.move_up,
        plain: cl.distance,
        plain_gradient: cl.direction,
        plain_point: cl.point,
        core_overlap: false,
        support: false,
        wall: false,
        obstacle: cl.obstacle,
    }
}

impl CollisionEnv for CapsuleHeightMapEnv {
    fn contacts(&self, shape: &QueryShape, max_distance: f64, out: &mut Vec<Contact>) {
        out.clear();
        if !shape.is_valid() || max_distance.is_nan() {
            return;
        }
        match shape {
            QueryShape::Capsule(c) => self.capsule_contacts(c, max_distance, out),
            QueryShape::Cuboid(b) => self.box_contacts(b, max_distance, out),
        }
    }

    fn clearance(&self, capsule: &Capsule, max_distance: f64) -> Option<Clearance> {
        if !capsule_is_finite(capsule) || max_distance.is_nan() {
            return None;
        }
        let (a, b) = (capsule.segment.a, capsule.segment.b);
        let radius_sum = capsule.radius + self.radius;
        if !(radius_sum + max_distance >= 0.0) {
            return None;
        }
        if a.z.min(b.z) <= self.z0 {
            // The query reaches below the world bottom (1 m under the floor by default): not a
            // planning query; answer exactly with the general kernel over every cell.
            return self.clearance_brute_force(capsule, max_distance);
        }
        // Sweep the orientation whose lines the query's projection crosses fewest of.
        let across_rows = (b.x - a.x).abs() * self.inv_dx;
        let across_cols = (b.y - a.y).abs() * self.inv_dy;
        let s = if across_rows <= across_cols {
            &self.by_rows
        } else {
            &self.by_cols
        };
        let q = Query::new(&a, &b, radius_sum, s.transposed);
        let mut best = Self::new_best(max_distance);
        // Seeds: the cells under the segment's middle and ends are usually the closest; testing
        // them first shrinks the reach before the sweep (re-testing a cell changes nothing).
        let mut seeded = [usize::MAX; 3];
        for (k, p) in [Point3::from(0.5 * (a.coords + b.coords)), a, b]
            .iter()
            .enumerate()
        {
            if let Some((r, c)) = self.cell_containing(p.x, p.y) {
                let i = r * self.cols + c;
                let top = self.top(r, c);
                if !seeded.contains(&i) && top != f64::NEG_INFINITY {
                    seeded[k] = i;
                    let (line, cell) = if s.transposed { (c, r) } else { (r, c) };
                    let (t, d2) = q.vertical.closest(s.line_c[line], s.cell_c[cell], top);
                    Self::accept(i, t, d2, radius_sum, &mut best);
                }
            }
        }
        // Lines whose centre lies within the initial reach of the projection's extent.
        let reach0 = radius_sum + best.distance;
        let Some((l0, l1)) = s.line_span(q.umin - reach0, q.umax + reach0) else {
            return (best.index != usize::MAX).then(|| self.finish(&best, &a, &b, radius_sum));
        };
        // Sweep lines outwards from the one under the segment's middle, in both directions, so
        // the best distance (and with it the reach) shrinks early; a direction stops at the first
        // line beyond the projection's extent plus the current reach (the reach only shrinks).
        let mid = (0.5 * (q.umin + q.umax) - s.u0) * s.inv_du;
        let lm = if mid <= l0 as f64 {
            l0
        } else if mid >= (l1 + 1) as f64 {
            l1
        } else {
            // 0 ≤ mid < n_lines here: truncation is the floor (the line containing the middle).
            (mid as i64 as usize).clamp(l0, l1)
        };
        let (mut up, mut down) = (lm, lm);
        let (mut up_open, mut down_open) = (true, lm > l0);
        while up_open || down_open {
            for dir_up in [true, false] {
                let line = if dir_up {
                    if !up_open {
                        continue;
                    }
                    let l = up;
                    if up >= l1 {
                        up_open = false;
                    } else {
                        up += 1;
                    }
                    l
                } else {
                    if !down_open {
                        continue;
                    }
                    down -= 1;
                    if down <= l0 {
                        down_open = false;
                    }
                    down
                };
                let reach = radius_sum + best.distance;
                if reach < 0.0 {
                    return (best.index != usize::MAX)
                        .then(|| self.finish(&best, &a, &b, radius_sum));
                }
                let cu = s.line_c[line];
                if dir_up && cu - reach > q.umax {
                    up_open = false;
                    continue;
                }
                if !dir_up && cu + reach < q.umin {
                    down_open = false;
                    continue;
                }
                // Whole line below the query by more than the best distance.
                if q.zmin - s.line_max(line) - radius_sum > best.distance {
                    continue;
                }
                self.sweep_line(s, line, reach, &q, &mut best);
            }
        }
        (best.index != usize::MAX).then(|| self.finish(&best, &a, &b, radius_sum))
    }

    /// The bound of the trait's docs, sharpened by the move-up rule's geometry. The rule applies
    /// to a column only while its axis is within the column radius `rc` of the query's core,
    /// that is at a plain distance `≤ −r` (`r` the query's own rounding radius): above that the
    /// distance is the plain one, 1-Lipschitz. Under the rule the distance is `−δ` with
    /// `δ = max(0, top − m)` and `m` the lowest point of the query's core rounded by `R = r + rc`
    /// on the column's line. For a box, `m` after the motion is at least the present core's
    /// lowest point within `R + eps` of that line ([`BoxColumnQuery::lowest_on_line`]); for a
    /// capsule, at least its axis' lowest point less `R + eps`. Off the rule a box's plain
    /// distance is above `−r` (its axis is farther than `rc`); a capsule's is bounded by the
    /// Lipschitz term only.
    fn distance_floor(
        &self,
        shape: &QueryShape,
        pair: Option<&Contact>,
        reach: f64,
        eps: f64,
    ) -> f64 {
        // (a nanometre of slack for the rounding of `plain = d_axis − rc − r`)
        const SLACK: f64 = 1e-9;
        let r = match shape {
            QueryShape::Capsule(c) => c.radius,
            QueryShape::Cuboid(b) => b.radius,
        };
        let lipschitz = pair.map_or(reach, |c| c.plain) - eps;
        if !lipschitz.is_finite() || !(eps >= 0.0) {
            return f64::NEG_INFINITY;
        }
        if lipschitz > -r + SLACK {
            return lipschitz;
        }
        let Some(c) = pair else {
            return f64::NEG_INFINITY;
        };
        let Some(&top) = self.by_rows.tops.get(c.obstacle) else {
            return f64::NEG_INFINITY;
        };
        let big_r = r + self.radius;
        let floor = match shape {
            QueryShape::Capsule(cap) => {
                let low = cap.segment.a.z.min(cap.segment.b.z);
                lipschitz.min((low - eps - big_r - top).min(0.0))
            }
            QueryShape::Cuboid(b) => {
                // The moved core is within `eps` of the present one, so where its `big_r`
                // rounding meets the line the present core's `big_r + eps` rounding does: the
                // bottom on the line can only be higher than this one's.
                let (row, col) = (c.obstacle / self.cols, c.obstacle % self.cols);
                let (cx, cy) = self.center(row, col);
                let off_rule = lipschitz.max(-r - SLACK);
                match BoxColumnQuery::new(b).lowest_on_line(cx, cy, big_r + eps) {
                    // (the line stays farther than `rc + eps` from the core: no move-up)
                    None => off_rule,
                    Some(m) => off_rule.min((m - top).min(0.0) - SLACK),
                }
            }
        };
        if floor.is_nan() {
            f64::NEG_INFINITY
        } else {
            floor
        }
    }

    fn name(&self) -> &str {
        &self.name
    }
}

//! The highest column top in any window of a grid line in O(1): a sparse table per line.
//!
//! The capsule model's [`contacts`](crate::CollisionEnv::contacts) queries walk the cells of a
//! window around the query shape and skip each column whose top cannot reach the shape's lowest
//! point. Above the bin most rows of a window have no such column, yet each cell still cost a
//! load and a comparison; with the window's maximum per row a whole row is skipped at once. The
//! skip tests the same inequality the per-cell test does, on the row's highest top, so the
//! answers do not change (`max` ignores nothing here: tops are finite or `-∞`).
//!
//! Written here: a sparse table is a few lines and no crate offers one for `f64` without
//! pulling in a general segment-tree library.

/// Range maxima of `n_lines` lines of `n_cells` values each.
#[derive(Clone, Debug)]
pub(crate) struct LineRangeMax {
    n_lines: usize,
    n_cells: usize,
    /// Level `k`, line `l`, cell `c` at `(k·n_lines + l)·n_cells + c`: the maximum of cells
    /// `c .. min(c + 2^k, n_cells)` of line `l`. Level 0 is the values themselves.
    table: Vec<f64>,
    levels: usize,
}

/// `⌊log₂ n⌋` for `n ≥ 1`.
#[inline(always)]
fn floor_log2(n: usize) -> usize {
    (usize::BITS - 1 - n.leading_zeros()) as usize
}

impl LineRangeMax {
    /// The table of `values` (line-major, `n_lines · n_cells` entries).
    pub(crate) fn new(values: &[f64], n_lines: usize, n_cells: usize) -> Self {
        debug_assert_eq!(values.len(), n_lines * n_cells);
        let levels = if n_cells == 0 {
            1
        } else {
            floor_log2(n_cells) + 1
        };
        let mut s = LineRangeMax {
            n_lines,
            n_cells,
            table: vec![f64::NEG_INFINITY; levels * n_lines * n_cells],
            levels,
        };
        for line in 0..n_lines {
            s.set_line(line, &values[line * n_cells..(line + 1) * n_cells]);
        }
        s
    }

    /// Rebuilds line `line` from its `n_cells` values (after a column changed).
    pub(crate) fn set_line(&mut self, line: usize, values: &[f64]) {
        let n = self.n_cells;
        let at = |k: usize| (k * self.n_lines + line) * n;
        let base = at(0);
        self.table[base..base + n].copy_from_slice(values);
        for k in 1..self.levels {
            let (prev, cur) = (at(k - 1), at(k));
            let half = 1 << (k - 1);
            for c in 0..n {
                let right = (c + half).min(n - 1);
                self.table[cur + c] = self.table[prev + c].max(self.table[prev + right]);
            }
        }
    }

    /// The largest value of cells `c0 ..= c1` of line `line` (`c0 ≤ c1 < n_cells`).
    #[inline(always)]
    pub(crate) fn max(&self, line: usize, c0: usize, c1: usize) -> f64 {
        debug_assert!(c0 <= c1 && c1 < self.n_cells && line < self.n_lines);
        let k = floor_log2(c1 - c0 + 1);
        let row = (k * self.n_lines + line) * self.n_cells;
        self.table[row + c0].max(self.table[row + c1 + 1 - (1 << k)])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SplitMix64;

    /// Every window of random lines (with `-∞` entries) against a direct scan, before and after
    /// changing one line.
    #[test]
    fn windows_equal_a_scan() {
        let mut rng = SplitMix64(7);
        for n_cells in [1, 2, 3, 5, 8, 13, 44] {
            let n_lines = 3;
            let mut v: Vec<f64> = (0..n_lines * n_cells)
                .map(|_| {
                    if rng.below(5) == 0 {
                        f64::NEG_INFINITY
                    } else {
                        rng.uniform(-1.0, 1.0)
                    }
                })
                .collect();
            let mut t = LineRangeMax::new(&v, n_lines, n_cells);
            for round in 0..2 {
                for line in 0..n_lines {
                    for c0 in 0..n_cells {
                        for c1 in c0..n_cells {
                            let scan = v[line * n_cells + c0..=line * n_cells + c1]
                                .iter()
                                .copied()
                                .fold(f64::NEG_INFINITY, f64::max);
                            assert_eq!(t.max(line, c0, c1), scan, "{n_cells} {line} {c0} {c1}");
                        }
                    }
                }
                if round == 0 {
                    let k = n_cells + n_cells / 2;
                    v[k] = 5.0;
                    t.set_line(1, &v[n_cells..2 * n_cells]);
                }
            }
        }
    }
}

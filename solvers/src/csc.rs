//! A compressed-sparse-column matrix of `f64`, the exchange format of this crate.

use crate::QpError;

/// A sparse matrix in compressed-sparse-column (CSC) form.
///
/// Column `j` holds the entries `colptr[j]..colptr[j + 1]` of `rowval` (row indices, strictly
/// increasing within a column) and `nzval` (values). Entries that are present in the pattern are
/// *structural*, even when their value is `0.0`: explicit zeros are kept everywhere in this crate,
/// so a pattern can be reserved once and filled in later with
/// [`QpBackend::update_values`](crate::QpBackend::update_values).
///
/// The fields are public for zero-copy interop; [`CscMatrix::new`] checks them, and
/// [`QpProblem::new`](crate::QpProblem::new) checks them again, so a matrix broken by direct field
/// edits is reported as [`QpError::InvalidCsc`] rather than causing undefined behaviour downstream.
///
/// ```
/// use bomp_solvers::CscMatrix;
/// // [[1, 0],
/// //  [2, 3]]
/// let m = CscMatrix::from_triplets(2, 2, &[(0, 0, 1.0), (1, 0, 2.0), (1, 1, 3.0)]).unwrap();
/// assert_eq!(m.colptr, vec![0, 2, 3]);
/// assert_eq!(m.rowval, vec![0, 1, 1]);
/// assert_eq!(m.position(1, 0), Some(1));
/// assert_eq!(m.position(0, 1), None);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct CscMatrix {
    /// Number of rows.
    pub nrows: usize,
    /// Number of columns.
    pub ncols: usize,
    /// Column pointers, length `ncols + 1`, starting at 0, nondecreasing, ending at `nnz`.
    pub colptr: Vec<usize>,
    /// Row index of each structural entry; strictly increasing within each column.
    pub rowval: Vec<usize>,
    /// Value of each structural entry (same length as `rowval`).
    pub nzval: Vec<f64>,
}

impl CscMatrix {
    /// Builds a matrix from raw CSC arrays, checking the structure (not the values: NaN is
    /// reported later by [`QpProblem::new`](crate::QpProblem::new), which knows the matrix's role).
    ///
    /// # Errors
    /// [`QpError::InvalidCsc`] if `colptr` does not have `ncols + 1` entries, does not start at 0,
    /// decreases, or does not end at `rowval.len()`; if `rowval` and `nzval` differ in length; or
    /// if a row index is out of range or not strictly increasing within its column.
    pub fn new(
        nrows: usize,
        ncols: usize,
        colptr: Vec<usize>,
        rowval: Vec<usize>,
        nzval: Vec<f64>,
    ) -> Result<Self, QpError> {
        let m = Self {
            nrows,
            ncols,
            colptr,
            rowval,
            nzval,
        };
        m.check_structure()?;
        Ok(m)
    }

    /// Builds a matrix from `(row, col, value)` triplets in any order.
    ///
    /// Duplicates are summed. Explicit zeros (and duplicates that sum to zero) are **kept** as
    /// structural entries, so a triplet `(i, j, 0.0)` reserves position `(i, j)` for later value
    /// updates.
    ///
    /// # Errors
    /// [`QpError::EntryOutOfBounds`] if a triplet lies outside `nrows × ncols`.
    pub fn from_triplets(
        nrows: usize,
        ncols: usize,
        triplets: &[(usize, usize, f64)],
    ) -> Result<Self, QpError> {
        for &(row, col, _) in triplets {
            if row >= nrows || col >= ncols {
                return Err(QpError::EntryOutOfBounds {
                    row,
                    col,
                    nrows,
                    ncols,
                });
            }
        }
        // Counting sort by column, then sort rows inside each column (stable, so the sum of
        // duplicates is deterministic).
        let mut counts = vec![0usize; ncols + 1];
        for &(_, col, _) in triplets {
            counts[col + 1] += 1;
        }
        for j in 0..ncols {
            counts[j + 1] += counts[j];
        }
        let mut next = counts.clone();
        let mut entries = vec![(0usize, 0.0f64); triplets.len()];
        for &(row, col, value) in triplets {
            entries[next[col]] = (row, value);
            next[col] += 1;
        }
        let mut colptr = Vec::with_capacity(ncols + 1);
        let mut rowval = Vec::with_capacity(triplets.len());
        let mut nzval = Vec::with_capacity(triplets.len());
        colptr.push(0);
        for j in 0..ncols {
            let column = &mut entries[counts[j]..counts[j + 1]];
            column.sort_by_key(|&(row, _)| row);
            for &(row, value) in column.iter() {
                if rowval.len() > colptr[j] && rowval.last() == Some(&row) {
                    if let Some(last) = nzval.last_mut() {
                        *last += value;
                    }
                } else {
                    rowval.push(row);
                    nzval.push(value);
                }
            }
            colptr.push(rowval.len());
        }
        Ok(Self {
            nrows,
            ncols,
            colptr,
            rowval,
            nzval,
        })
    }

    /// Builds a matrix from a dense row-major array, keeping only the nonzero entries.
    ///
    /// # Errors
    /// [`QpError::DimensionMismatch`] if `values.len() != nrows * ncols`.
    pub fn from_dense(nrows: usize, ncols: usize, values: &[f64]) -> Result<Self, QpError> {
        if values.len() != nrows * ncols {
            return Err(QpError::DimensionMismatch {
                what: "dense matrix values (length)",
                expected: nrows * ncols,
                found: values.len(),
            });
        }
        let mut colptr = Vec::with_capacity(ncols + 1);
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        colptr.push(0);
        for j in 0..ncols {
            for i in 0..nrows {
                let v = values[i * ncols + j];
                if v != 0.0 {
                    rowval.push(i);
                    nzval.push(v);
                }
            }
            colptr.push(rowval.len());
        }
        Ok(Self {
            nrows,
            ncols,
            colptr,
            rowval,
            nzval,
        })
    }

    /// An `nrows × ncols` matrix with no structural entries.
    pub fn zeros(nrows: usize, ncols: usize) -> Self {
        Self {
            nrows,
            ncols,
            colptr: vec![0; ncols + 1],
            rowval: Vec::new(),
            nzval: Vec::new(),
        }
    }

    /// The `n × n` identity.
    pub fn identity(n: usize) -> Self {
        Self {
            nrows: n,
            ncols: n,
            colptr: (0..=n).collect(),
            rowval: (0..n).collect(),
            nzval: vec![1.0; n],
        }
    }

    /// Number of structural entries (explicit zeros included).
    pub fn nnz(&self) -> usize {
        self.nzval.len()
    }

    /// `true` if the matrix is square and no structural entry lies below the diagonal.
    pub fn is_upper_triangular(&self) -> bool {
        self.nrows == self.ncols && self.first_below_diagonal().is_none()
    }

    /// The first structural entry `(row, col)` with `row > col`, if any.
    pub(crate) fn first_below_diagonal(&self) -> Option<(usize, usize)> {
        for col in 0..self.ncols {
            let (start, end) = self.column_range(col);
            for &row in &self.rowval[start..end] {
                if row > col {
                    return Some((row, col));
                }
            }
        }
        None
    }

    /// The upper triangle (diagonal included) of this matrix, keeping explicit zeros. Use it to
    /// pass a full symmetric P.
    pub fn upper_triangle(&self) -> Self {
        let mut colptr = Vec::with_capacity(self.ncols + 1);
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        colptr.push(0);
        for col in 0..self.ncols {
            let (start, end) = self.column_range(col);
            for k in start..end {
                if self.rowval[k] <= col {
                    rowval.push(self.rowval[k]);
                    nzval.push(self.nzval[k]);
                }
            }
            colptr.push(rowval.len());
        }
        Self {
            nrows: self.nrows,
            ncols: self.ncols,
            colptr,
            rowval,
            nzval,
        }
    }

    /// Index into `nzval` of the structural entry `(row, col)`, or `None` if the entry is not in
    /// the pattern (or out of range). Use it to write values in place before
    /// [`QpBackend::update_values`](crate::QpBackend::update_values).
    pub fn position(&self, row: usize, col: usize) -> Option<usize> {
        if col >= self.ncols || row >= self.nrows || self.colptr.len() != self.ncols + 1 {
            return None;
        }
        let (start, end) = self.column_range(col);
        let rows = self.rowval.get(start..end)?;
        rows.binary_search(&row).ok().map(|k| start + k)
    }

    /// The value at `(row, col)`: the stored value if structural, `0.0` otherwise (also `0.0`
    /// when out of range).
    pub fn get(&self, row: usize, col: usize) -> f64 {
        self.position(row, col)
            .and_then(|k| self.nzval.get(k).copied())
            .unwrap_or(0.0)
    }

    /// Iterates over the structural entries as `(row, col, value)`, column by column.
    pub fn iter(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        (0..self.ncols).flat_map(move |col| {
            let (start, end) = self.column_range(col);
            (start..end).map(move |k| (self.rowval[k], col, self.nzval[k]))
        })
    }

    /// `out = self · x`.
    ///
    /// # Errors
    /// [`QpError::InvalidCsc`] if the structure is broken, [`QpError::DimensionMismatch`] if
    /// `x.len() != ncols` or `out.len() != nrows`.
    pub fn mul_vec(&self, x: &[f64], out: &mut [f64]) -> Result<(), QpError> {
        self.check_structure()?;
        check_len("x (length)", self.ncols, x.len())?;
        check_len("out (length)", self.nrows, out.len())?;
        out.fill(0.0);
        for (row, col, v) in self.iter() {
            out[row] += v * x[col];
        }
        Ok(())
    }

    /// `out = selfᵀ · y`.
    ///
    /// # Errors
    /// [`QpError::InvalidCsc`] if the structure is broken, [`QpError::DimensionMismatch`] if
    /// `y.len() != nrows` or `out.len() != ncols`.
    pub fn mul_transpose_vec(&self, y: &[f64], out: &mut [f64]) -> Result<(), QpError> {
        self.check_structure()?;
        check_len("y (length)", self.nrows, y.len())?;
        check_len("out (length)", self.ncols, out.len())?;
        out.fill(0.0);
        for (row, col, v) in self.iter() {
            out[col] += v * y[row];
        }
        Ok(())
    }

    /// `out = S · x` where `S` is the symmetric matrix whose upper triangle is `self` (entries
    /// below the diagonal, if any, are ignored).
    ///
    /// # Errors
    /// [`QpError::InvalidCsc`] if the structure is broken, [`QpError::DimensionMismatch`] if the
    /// matrix is not square or a length is wrong.
    pub fn symmetric_upper_mul_vec(&self, x: &[f64], out: &mut [f64]) -> Result<(), QpError> {
        self.check_structure()?;
        check_len("matrix (columns, must equal rows)", self.nrows, self.ncols)?;
        check_len("x (length)", self.ncols, x.len())?;
        check_len("out (length)", self.nrows, out.len())?;
        out.fill(0.0);
        for (row, col, v) in self.iter() {
            if row < col {
                out[row] += v * x[col];
                out[col] += v * x[row];
            } else if row == col {
                out[row] += v * x[col];
            }
        }
        Ok(())
    }

    /// Checks the CSC invariants (see [`CscMatrix::new`]).
    ///
    /// # Errors
    /// [`QpError::InvalidCsc`] naming the first violation.
    pub fn check_structure(&self) -> Result<(), QpError> {
        let bad = |reason: String| Err(QpError::InvalidCsc { reason });
        if self.colptr.len() != self.ncols + 1 {
            return bad(format!(
                "colptr has {} entries but a matrix with {} columns needs {}",
                self.colptr.len(),
                self.ncols,
                self.ncols + 1
            ));
        }
        if self.colptr[0] != 0 {
            return bad(format!("colptr[0] is {} but must be 0", self.colptr[0]));
        }
        if self.rowval.len() != self.nzval.len() {
            return bad(format!(
                "rowval has {} entries but nzval has {}; they must be equal",
                self.rowval.len(),
                self.nzval.len()
            ));
        }
        for j in 0..self.ncols {
            if self.colptr[j + 1] < self.colptr[j] {
                return bad(format!(
                    "colptr decreases at column {j}: colptr[{j}] = {} > colptr[{}] = {}",
                    self.colptr[j],
                    j + 1,
                    self.colptr[j + 1]
                ));
            }
        }
        if self.colptr[self.ncols] != self.rowval.len() {
            return bad(format!(
                "colptr ends at {} but there are {} entries in rowval",
                self.colptr[self.ncols],
                self.rowval.len()
            ));
        }
        for j in 0..self.ncols {
            let (start, end) = self.column_range(j);
            let mut prev: Option<usize> = None;
            for &row in &self.rowval[start..end] {
                if row >= self.nrows {
                    return bad(format!(
                        "row index {row} in column {j} is out of range for {} rows",
                        self.nrows
                    ));
                }
                if let Some(p) = prev {
                    if row <= p {
                        return bad(format!(
                            "row indices in column {j} are not strictly increasing ({p} then {row}); \
                             sort them and merge duplicates (CscMatrix::from_triplets does both)"
                        ));
                    }
                }
                prev = Some(row);
            }
        }
        Ok(())
    }

    /// `true` if `other` has the same shape and the same structural entries (values may differ).
    pub fn same_pattern(&self, other: &CscMatrix) -> bool {
        self.nrows == other.nrows
            && self.ncols == other.ncols
            && self.colptr == other.colptr
            && self.rowval == other.rowval
    }

    /// The `rowval`/`nzval` index range of column `col`, clamped so that indexing with it never
    /// goes out of bounds even if the public fields were edited into an invalid state.
    #[inline]
    fn column_range(&self, col: usize) -> (usize, usize) {
        let nnz = self.rowval.len().min(self.nzval.len());
        let end = self.colptr.get(col + 1).copied().unwrap_or(0).min(nnz);
        let start = self.colptr.get(col).copied().unwrap_or(0).min(end);
        (start, end)
    }
}

fn check_len(what: &'static str, expected: usize, found: usize) -> Result<(), QpError> {
    if expected == found {
        Ok(())
    } else {
        Err(QpError::DimensionMismatch {
            what,
            expected,
            found,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triplets_sum_duplicates_and_keep_zeros() {
        let m = CscMatrix::from_triplets(
            3,
            2,
            &[
                (2, 0, 1.0),
                (0, 0, 0.0),
                (2, 0, 2.0),
                (1, 1, 0.0),
                (1, 1, 0.0),
            ],
        )
        .unwrap();
        assert_eq!(m.colptr, vec![0, 2, 3]);
        assert_eq!(m.rowval, vec![0, 2, 1]);
        assert_eq!(m.nzval, vec![0.0, 3.0, 0.0]);
        assert_eq!(m.nnz(), 3);
        assert_eq!(m.position(1, 1), Some(2));
        assert_eq!(m.get(2, 0), 3.0);
        m.check_structure().unwrap();
    }

    #[test]
    fn triplet_out_of_bounds() {
        let e = CscMatrix::from_triplets(2, 2, &[(2, 0, 1.0)]).unwrap_err();
        assert!(matches!(
            e,
            QpError::EntryOutOfBounds { row: 2, col: 0, .. }
        ));
    }

    #[test]
    fn structure_checks() {
        assert!(CscMatrix::new(2, 2, vec![0, 1], vec![0], vec![1.0]).is_err());
        assert!(CscMatrix::new(2, 2, vec![1, 1, 1], vec![0], vec![1.0]).is_err());
        assert!(CscMatrix::new(2, 2, vec![0, 2, 1], vec![0, 1], vec![1.0, 1.0]).is_err());
        assert!(CscMatrix::new(2, 2, vec![0, 2, 2], vec![1, 0], vec![1.0, 1.0]).is_err());
        assert!(CscMatrix::new(2, 2, vec![0, 2, 2], vec![0, 0], vec![1.0, 1.0]).is_err());
        assert!(CscMatrix::new(2, 2, vec![0, 1, 1], vec![2], vec![1.0]).is_err());
        assert!(CscMatrix::new(2, 2, vec![0, 1, 1], vec![0], vec![1.0, 2.0]).is_err());
        assert!(CscMatrix::new(2, 2, vec![0, 1, 2], vec![0], vec![1.0]).is_err());
        assert!(CscMatrix::new(2, 2, vec![0, 1, 2], vec![0, 1], vec![1.0, 2.0]).is_ok());
    }

    #[test]
    fn products() {
        // [[1, 2], [0, 3], [4, 0]]
        let a = CscMatrix::from_dense(3, 2, &[1.0, 2.0, 0.0, 3.0, 4.0, 0.0]).unwrap();
        let mut out = vec![0.0; 3];
        a.mul_vec(&[1.0, -1.0], &mut out).unwrap();
        assert_eq!(out, vec![-1.0, -3.0, 4.0]);
        let mut out = vec![0.0; 2];
        a.mul_transpose_vec(&[1.0, 1.0, 1.0], &mut out).unwrap();
        assert_eq!(out, vec![5.0, 5.0]);
        // S = [[2, 1], [1, 3]]
        let s = CscMatrix::from_dense(2, 2, &[2.0, 1.0, 1.0, 3.0]).unwrap();
        let p = s.upper_triangle();
        assert!(p.is_upper_triangular());
        assert!(!s.is_upper_triangular());
        let mut out = vec![0.0; 2];
        p.symmetric_upper_mul_vec(&[1.0, 2.0], &mut out).unwrap();
        assert_eq!(out, vec![4.0, 7.0]);
        assert!(a.mul_vec(&[1.0], &mut [0.0; 3]).is_err());
    }

    #[test]
    fn identity_and_zeros() {
        let i = CscMatrix::identity(3);
        i.check_structure().unwrap();
        assert!(i.is_upper_triangular());
        let z = CscMatrix::zeros(2, 3);
        z.check_structure().unwrap();
        assert_eq!(z.nnz(), 0);
        assert_eq!(z.position(0, 0), None);
        assert_eq!(z.position(5, 0), None);
    }
}

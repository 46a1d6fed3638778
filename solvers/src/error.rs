//! The error type of this crate.

/// What can go wrong when building, updating or solving a QP.
///
/// Errors are for bad input (wrong dimensions, NaN, crossed bounds, a malformed sparse matrix) and
/// for misuse (solving before `setup`). A QP that is infeasible, unbounded or numerically hard is
/// **not** an error: it is reported through [`QpStatus`](crate::QpStatus) in a
/// [`QpOutcome`](crate::QpOutcome).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum QpError {
    /// The problem has no variables (`q` is empty).
    #[error("the problem has no variables (q is empty); a QP needs at least one")]
    NoVariables,

    /// Two sizes that must agree do not.
    #[error(
        "dimension mismatch: {what} has {found} but {expected} were expected; \
         check that q, l, u and the matrices describe the same number of variables and rows"
    )]
    DimensionMismatch {
        /// Which quantity has the wrong size (e.g. `"q (length)"`, `"A (columns)"`).
        what: &'static str,
        /// The size implied by the rest of the problem.
        expected: usize,
        /// The size that was given.
        found: usize,
    },

    /// A vector holds NaN or ±infinity where only finite numbers are allowed (in `l`/`u` only
    /// NaN is rejected; ±infinity there means "no bound").
    #[error(
        "{what}[{index}] is {value}, which is not allowed there; \
         replace it by a finite number (use ±infinity only in l and u to drop a bound)"
    )]
    NonFinite {
        /// Which vector (`"q"`, `"l"`, `"u"`, `"warm-start x"`, …).
        what: &'static str,
        /// The offending index.
        index: usize,
        /// The offending value (NaN or ±infinity).
        value: f64,
    },

    /// A matrix entry is NaN or ±infinity.
    #[error("{what} entry at (row {row}, column {col}) is {value}; matrix entries must be finite")]
    NonFiniteEntry {
        /// Which matrix (`"P"` or `"A"`).
        what: &'static str,
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
        /// The offending value.
        value: f64,
    },

    /// `l[row] > u[row]`: no x can satisfy the row.
    #[error(
        "bounds of row {row} are crossed: lower {lower} > upper {upper}; \
         make l[{row}] <= u[{row}] (use l = u for an equality)"
    )]
    BoundsCrossed {
        /// The row of A.
        row: usize,
        /// Its lower bound.
        lower: f64,
        /// Its upper bound.
        upper: f64,
    },

    /// A bound is infinite on the wrong side (`l = +∞` or `u = −∞`), which no x can satisfy.
    #[error(
        "row {row} has lower bound {lower} and upper bound {upper}; \
         only l = -inf (no lower bound) and u = +inf (no upper bound) are meaningful"
    )]
    InvalidInfiniteBound {
        /// The row of A.
        row: usize,
        /// Its lower bound.
        lower: f64,
        /// Its upper bound.
        upper: f64,
    },

    /// P has a structural entry below the diagonal.
    #[error(
        "P has an entry below the diagonal at (row {row}, column {col}); \
         pass only the upper triangle of the symmetric P (CscMatrix::upper_triangle does that)"
    )]
    NotUpperTriangular {
        /// Row of the offending entry (`row > col`).
        row: usize,
        /// Column of the offending entry.
        col: usize,
    },

    /// A compressed-sparse-column matrix is structurally malformed.
    #[error("invalid CSC matrix: {reason}")]
    InvalidCsc {
        /// What is wrong, in words.
        reason: String,
    },

    /// A triplet or lookup refers to an entry outside the matrix.
    #[error(
        "entry (row {row}, column {col}) is outside a {nrows}x{ncols} matrix; \
         indices are zero-based"
    )]
    EntryOutOfBounds {
        /// Requested row.
        row: usize,
        /// Requested column.
        col: usize,
        /// Rows of the matrix.
        nrows: usize,
        /// Columns of the matrix.
        ncols: usize,
    },

    /// New values do not fit the sparsity pattern given at setup.
    #[error(
        "pattern mismatch: {what} has {found} values but the pattern fixed at setup has {expected}; \
         pass the nzval array of a matrix with exactly the setup pattern (or call setup again)"
    )]
    PatternMismatch {
        /// Which values (`"P values"` or `"A values"`).
        what: &'static str,
        /// Number of structural entries in the setup pattern.
        expected: usize,
        /// Number of values given.
        found: usize,
    },

    /// A [`StageStructure`](crate::StageStructure) does not match the problem it describes.
    #[error("the staged description does not match the problem: {what}")]
    StageMismatch {
        /// What does not match (naming the row, column or stage).
        what: String,
    },

    /// `update_values`, `warm_start` or `solve` was called before `setup`.
    #[error("the backend has no problem yet: call setup(&problem) first")]
    NotSetUp,

    /// A settings field is out of its valid range.
    #[error("invalid setting {field}: {reason}")]
    InvalidSettings {
        /// The field name.
        field: &'static str,
        /// What is wrong with it and what is allowed.
        reason: String,
    },

    /// The underlying solver library rejected the problem or failed outside of a solve.
    #[error("QP backend error: {message}")]
    Backend {
        /// The backend's message, prefixed with the backend's name.
        message: String,
    },
}

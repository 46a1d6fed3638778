//! The staged (optimal-control) description of a QP: which variables are the states and inputs
//! of which stage, and which rows are the dynamics.
//!
//! A [`QpProblem`](crate::QpProblem) is always the generic CSC form; a problem that comes from a
//! discrete-time optimal-control problem may carry a [`StageStructure`] beside it
//! ([`QpProblem::with_stages`](crate::QpProblem::with_stages)). Backends that exploit the
//! structure (the Riccati interior point, [`RiccatiBackend`](crate::RiccatiBackend)) read it;
//! generic backends (Clarabel, OSQP) ignore it. The description is *structural only*: every value
//! (the dynamics matrices, costs, constraint rows) is read from the CSC data, so in-place value
//! updates keep the two consistent by construction.
//!
//! The form, with `N` stages (segments), states `x_0 … x_N ∈ ℝ^{nx}` and inputs
//! `u_0 … u_{N−1} ∈ ℝ^{nu}` (every QP variable is exactly one of them):
//!
//! ```text
//! dynamics row (t, k):   x_{t+1}[k] · c  −  (row entries on x_t, u_t)  =  b      (an equality)
//! P:                     entries only between variables of one stage {x_t, u_t}
//! every other row:       anything (rows inside one stage and one channel are cheap, see below)
//! ```
//!
//! A dynamics row has exactly one entry on stage `t + 1` (its own `x_{t+1}[k]`, coefficient
//! `c ≠ 0`) and every other entry on `x_t` or `u_t`. Rows other than the dynamics may touch any
//! variables; the Riccati backend folds rows that lie inside one stage and one *channel* (a group
//! of state and input components that the dynamics and P never couple to the rest — for the
//! planner, one joint's `q, v̂, â, ĵ`, and the collision slack) into its stage recursions, and
//! handles the others (the planner's collision rows, the terminal state) by a dense Schur
//! complement.

use std::fmt;

use crate::{CscMatrix, QpError};

/// Where a variable sits in a staged problem.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StageVar {
    /// `x_stage[index]`, `stage ∈ 0..=N`, `index < nx`.
    State {
        /// Knot.
        stage: usize,
        /// Component.
        index: usize,
    },
    /// `u_stage[index]`, `stage ∈ 0..N`, `index < nu`.
    Input {
        /// Segment.
        stage: usize,
        /// Component.
        index: usize,
    },
}

impl fmt::Display for StageVar {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StageVar::State { stage, index } => write!(f, "x_{stage}[{index}]"),
            StageVar::Input { stage, index } => write!(f, "u_{stage}[{index}]"),
        }
    }
}

/// The staged description of a QP (see the module docs).
///
/// Built by the code that builds the QP (the planner's layout) and checked against the CSC
/// problem by [`QpProblem::with_stages`](crate::QpProblem::with_stages), which names the first
/// mismatch.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StageStructure {
    horizon: usize,
    nx: usize,
    nu: usize,
    /// QP column of `x_t[k]` at `t * nx + k`.
    state_cols: Vec<usize>,
    /// QP column of `u_t[k]` at `t * nu + k`.
    input_cols: Vec<usize>,
    /// QP row of the dynamics of `x_{t+1}[k]` at `t * nx + k`.
    dynamics_rows: Vec<usize>,
}

impl StageStructure {
    /// A description with `horizon` stages, `nx` states per knot and `nu` inputs per segment.
    ///
    /// `state_col(t, k)` gives the QP column of `x_t[k]` (`t ∈ 0..=horizon`), `input_col(t, k)`
    /// that of `u_t[k]` (`t < horizon`), `dynamics_row(t, k)` the row that defines `x_{t+1}[k]`.
    ///
    /// # Errors
    /// [`QpError::StageMismatch`] if `horizon` or `nx` is zero.
    pub fn new(
        horizon: usize,
        nx: usize,
        nu: usize,
        state_col: impl Fn(usize, usize) -> usize,
        input_col: impl Fn(usize, usize) -> usize,
        dynamics_row: impl Fn(usize, usize) -> usize,
    ) -> Result<Self, QpError> {
        if horizon == 0 || nx == 0 {
            return Err(QpError::StageMismatch {
                what: format!("a staged problem needs at least one stage and one state (horizon {horizon}, nx {nx})"),
            });
        }
        let state_cols = (0..=horizon)
            .flat_map(|t| (0..nx).map(move |k| (t, k)))
            .map(|(t, k)| state_col(t, k))
            .collect();
        let input_cols = (0..horizon)
            .flat_map(|t| (0..nu).map(move |k| (t, k)))
            .map(|(t, k)| input_col(t, k))
            .collect();
        let dynamics_rows = (0..horizon)
            .flat_map(|t| (0..nx).map(move |k| (t, k)))
            .map(|(t, k)| dynamics_row(t, k))
            .collect();
        Ok(Self {
            horizon,
            nx,
            nu,
            state_cols,
            input_cols,
            dynamics_rows,
        })
    }

    /// Number of stages (segments) N.
    pub fn horizon(&self) -> usize {
        self.horizon
    }
    /// States per knot.
    pub fn nx(&self) -> usize {
        self.nx
    }
    /// Inputs per segment.
    pub fn nu(&self) -> usize {
        self.nu
    }
    /// QP column of `x_t[k]`.
    pub fn state_col(&self, t: usize, k: usize) -> usize {
        self.state_cols[t * self.nx + k]
    }
    /// QP column of `u_t[k]`.
    pub fn input_col(&self, t: usize, k: usize) -> usize {
        self.input_cols[t * self.nu + k]
    }
    /// QP row of the dynamics of `x_{t+1}[k]`.
    pub fn dynamics_row(&self, t: usize, k: usize) -> usize {
        self.dynamics_rows[t * self.nx + k]
    }

    /// The role of every QP column (`None` for a column no stage names), or the first error.
    pub(crate) fn column_roles(&self, n: usize) -> Result<Vec<StageVar>, QpError> {
        let mut roles: Vec<Option<StageVar>> = vec![None; n];
        let vars = (0..=self.horizon)
            .flat_map(|t| {
                (0..self.nx)
                    .map(move |k| (self.state_col(t, k), StageVar::State { stage: t, index: k }))
            })
            .chain((0..self.horizon).flat_map(|t| {
                (0..self.nu)
                    .map(move |k| (self.input_col(t, k), StageVar::Input { stage: t, index: k }))
            }));
        for (col, var) in vars {
            if col >= n {
                return Err(mismatch(format!(
                    "{var} is column {col}, but the problem has {n} variables"
                )));
            }
            if let Some(other) = roles[col] {
                return Err(mismatch(format!("column {col} is both {other} and {var}")));
            }
            roles[col] = Some(var);
        }
        roles
            .into_iter()
            .enumerate()
            .map(|(col, r)| {
                r.ok_or_else(|| {
                    mismatch(format!(
                        "column {col} is neither a state nor an input of any stage"
                    ))
                })
            })
            .collect()
    }

    /// Checks the description against a problem's dimensions and patterns (P stage-block
    /// diagonal, dynamics rows with one entry on the next knot), naming the first mismatch.
    pub(crate) fn check(&self, p: &CscMatrix, a: &CscMatrix) -> Result<(), QpError> {
        let n = p.ncols;
        let roles = self.column_roles(n)?;
        let stage_of = |v: StageVar| match v {
            StageVar::State { stage, .. } | StageVar::Input { stage, .. } => stage,
        };
        // P couples only variables of one stage {x_t, u_t}.
        for (r, c, _) in p.iter() {
            if stage_of(roles[r]) != stage_of(roles[c]) {
                return Err(mismatch(format!(
                    "P has an entry at ({r}, {c}) between {} and {}, which are in different stages",
                    roles[r], roles[c]
                )));
            }
        }
        let m = a.nrows;
        let mut dyn_of_row: Vec<Option<(usize, usize)>> = vec![None; m];
        for t in 0..self.horizon {
            for k in 0..self.nx {
                let row = self.dynamics_row(t, k);
                if row >= m {
                    return Err(mismatch(format!(
                        "the dynamics of x_{}[{k}] are row {row}, but the problem has {m} rows",
                        t + 1
                    )));
                }
                if let Some((t2, k2)) = dyn_of_row[row] {
                    return Err(mismatch(format!(
                        "row {row} is the dynamics of both x_{}[{k2}] and x_{}[{k}]",
                        t2 + 1,
                        t + 1
                    )));
                }
                dyn_of_row[row] = Some((t, k));
            }
        }
        let mut own_entry = vec![0usize; m];
        for (row, col, _) in a.iter() {
            let Some((t, k)) = dyn_of_row[row] else {
                continue;
            };
            match roles[col] {
                StageVar::State { stage, index } if stage == t + 1 && index == k => {
                    own_entry[row] += 1;
                }
                StageVar::State { stage, .. } | StageVar::Input { stage, .. } if stage == t => {}
                other => {
                    return Err(mismatch(format!(
                        "row {row} (the dynamics of x_{}[{k}]) has an entry on {other} (column {col}); a dynamics row may touch only x_{t}, u_{t} and x_{}[{k}]",
                        t + 1,
                        t + 1
                    )))
                }
            }
        }
        for t in 0..self.horizon {
            for k in 0..self.nx {
                let row = self.dynamics_row(t, k);
                if own_entry[row] != 1 {
                    return Err(mismatch(format!(
                        "row {row} (the dynamics of x_{}[{k}]) has no entry on x_{}[{k}]",
                        t + 1,
                        t + 1
                    )));
                }
            }
        }
        Ok(())
    }
}

fn mismatch(what: String) -> QpError {
    QpError::StageMismatch { what }
}

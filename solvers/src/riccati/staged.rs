//! The staged Newton-system solver: Riccati recursions per channel and stage, and a dense Schur
//! complement (faer) for the rows that couple channels or stages.
//!
//! The interior point's Newton system is `[P, Aᵀ; A, −D] [dx; dy] = [b₁; b₂]`. With the
//! [`StageStructure`], its rows split into:
//!
//! - **dynamics rows** — eliminated by the recursion: `x_{t+1} = A_t x_t + B_t u_t + c_t`;
//! - **initial-state fixings** (a single-entry equality on `x_0[k]`) — eliminated: `x_0[k]` is
//!   known;
//! - **local rows** — inequalities whose entries lie in one stage and one *channel*; their
//!   `σ aaᵀ` (σ = 1/D) joins that stage's Hessian block;
//! - **coupling rows** — every other row (rows spanning channels or stages, e.g. the planner's
//!   collision rows, and equalities such as the terminal state). With `K` the system of the first
//!   three kinds and `C` these rows, `dy_C` solves the dense system
//!   `(C K⁻¹ Cᵀ + D_C) dy_C = C K⁻¹ r − b₂_C` (Cholesky in faer) and `dx = K⁻¹(r − Cᵀ dy_C)`.
//!
//! A **channel** is a set of state and input components that neither the dynamics nor P couple to
//! the others (found by union-find over the patterns): for the planner, each joint's
//! `(q, v̂, â; ĵ)` is one channel of 3 states and 1 input, and the collision slack another of 0
//! states and 1 input. `K⁻¹` is then one small backward Riccati recursion (value function
//! `½xᵀP_t x + p_tᵀx`, feedback `u = K_t x + k_t` from the Cholesky factor of `Q_uu`) and one
//! forward rollout per channel. The blocks are a few entries wide, so they are written out here
//! (a call into faer would cost more than their arithmetic); the Schur complement, of the size
//! of the coupling rows, is where faer's dense product and Cholesky are used.
//!
//! The Schur complement's columns are backward passes of right-hand sides with a few nonzeros
//! (a collision row touches two knots). Each factorization caches the closed-loop matrices
//! `M_t = A_t + B_t K_t` and `L_t⁻¹B_tᵀ`, so a stage without nonzeros costs one s×s and one r×s
//! product; a planner joint (3 states, 1 input) has a kernel on fixed-size arrays. Per-stage
//! blocks are stored flat, and the stage work allocates nothing (faer's product and Cholesky
//! of the Schur complement do, once per factorization).
//!
//! The multipliers of the eliminated equalities come last, from stationarity, stage by stage
//! backwards (each dynamics row has one entry on the next knot).

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};

use crate::staged::{StageStructure, StageVar};
use crate::{QpError, QpProblem};

/// Regularization added to every stage Hessian diagonal (keeps `Q_uu` and a free `x_0`
/// block positive definite when P is only semidefinite).
const DELTA: f64 = 1e-10;

/// Where an entry of a dynamics row sits.
#[derive(Clone, Copy, Debug)]
enum DynEntry {
    /// The row's own `x_{t+1}[k]`.
    Own,
    /// `x_t[k']` (channel-local index).
    State(usize),
    /// `u_t[j]` (channel-local index).
    Input(usize),
}

/// One channel's components and its per-stage factors. Per-stage blocks are stored flat, stage
/// after stage, row-major (`s` states, `r` inputs).
#[derive(Default)]
struct Channel {
    /// Stage-local state indices (`0..nx`) of this channel.
    states: Vec<usize>,
    /// Stage-local input indices (`0..nu`).
    inputs: Vec<usize>,
    /// Per stage t < N: A (s×s at `t·s²`), B (s×r at `t·s·r`).
    a: Vec<f64>,
    b: Vec<f64>,
    /// Per knot t ≤ N: the stage Hessian block ((s+r)² for t < N, s² for t = N, at
    /// [`Channel::h_offset`]), states first.
    h: Vec<f64>,
    /// Per knot: value-function Hessian P_t (s×s at `t·s²`).
    p: Vec<f64>,
    /// Per stage: Cholesky factor of Q_uu (r×r, lower), K_t (r×s), Q_xu (s×r).
    luu: Vec<f64>,
    k: Vec<f64>,
    qxu: Vec<f64>,
    /// Per stage: P_{t+1} A and P_{t+1} B (cached products of the backward pass).
    pa: Vec<f64>,
    pb: Vec<f64>,
    /// Per stage: the closed-loop matrix `M_t = A_t + B_t K_t` (s×s) and `L_t⁻¹ B_tᵀ` (r×s),
    /// which make a homogeneous backward pass `p_t = M_tᵀ p_{t+1}`, `w_t = L_t⁻¹B_tᵀ p_{t+1}`.
    mcl: Vec<f64>,
    lbt: Vec<f64>,
    /// Free initial states (channel-local) and the Cholesky factor of P_0 on them.
    free0: Vec<usize>,
    l0: Vec<f64>,
    /// Scratch of one solve: p_t ((N+1)·s) and k_t (N·r).
    pv: Vec<f64>,
    kv: Vec<f64>,
    /// QP columns of this channel's states (`t * s + i`) and inputs (`t * r + j`).
    cols_x: Vec<usize>,
    cols_u: Vec<usize>,
    /// Scratch: the rollout states ((N+1)·s), and three vectors of max(s, r).
    xv: Vec<f64>,
    t1: Vec<f64>,
    t2: Vec<f64>,
    t3: Vec<f64>,
    /// Scratch of the factorization: Q_uu (r×r), one column of K (r), and a free-initial-state
    /// right-hand side (s).
    quu: Vec<f64>,
    kcol: Vec<f64>,
    rhs0: Vec<f64>,
}

/// A row's entries: (nz index into A.nzval, column).
type RowEntries = Vec<(usize, usize)>;

/// The staged Newton-system solver (see the module docs).
pub(crate) struct StagedKkt {
    n: usize,
    horizon: usize,
    nx: usize,
    /// Column of every (stage, local) variable and the inverse map.
    roles: Vec<StageVar>,
    /// Channel and channel-local position of each stage-local state / input.
    state_channel: Vec<(usize, usize)>,
    channels: Vec<Channel>,
    /// Every row's entries (transposed pattern of A).
    row_entries: Vec<RowEntries>,
    /// QP column of `x_t[k]` at `t * nx + k`.
    state_cols: Vec<usize>,
    /// Per row: `Some((t, k))` for the dynamics of `x_{t+1}[k]`.
    dyn_of_row: Vec<Option<(usize, usize)>>,
    /// The dynamics row of `x_{t+1}[k]` at `t * nx + k`.
    dyn_index: Vec<usize>,
    /// Dynamics-row entry roles, parallel to `row_entries`.
    dyn_roles: Vec<Vec<DynEntry>>,
    /// The coefficient of each dynamics row on its own `x_{t+1}[k]` (`t * nx + k`), per
    /// factorization.
    own: Vec<f64>,
    /// Per row: `Some((stage, channel))` if the pattern lies in one stage and one channel.
    local_of_row: Vec<Option<(usize, usize)>>,
    /// Per row entry (parallel to `row_entries`): its position in its stage block, and its
    /// (stage, channel).
    entry_pos: Vec<Vec<usize>>,
    entry_stage: Vec<Vec<(usize, usize)>>,
    /// P's entries: (nz index, stage, channel, local i, local j) with local indices into the
    /// stage block (states first).
    p_entries: Vec<(usize, usize, usize, usize, usize)>,

    // --- per run: these depend on the bounds and A only, not on the row weights ---
    /// Whether `role`, `coupling`, `fixed0`, `local_rows`, `own` and the channels' dynamics
    /// matrices are those of the current values (set by the first factorization of a run,
    /// cleared by [`StagedKkt::values_changed`]).
    prepared: bool,

    // --- per factorization ---
    /// Row weights σ = 1/D of the local inequality rows (0 elsewhere).
    sigma: Vec<f64>,
    /// Row roles of this factorization.
    role: Vec<RowRole>,
    /// Coupling rows (Schur complement), their D, and K⁻¹Cᵀ (one n-vector per row).
    coupling: Vec<usize>,
    schur: Option<faer::linalg::solvers::Llt<f64>>,
    /// Whether each x_0 component is fixed (and by which row), and the same as a mask.
    fixed0: Vec<Option<usize>>,
    fixed0_mask: Vec<bool>,
    /// The local inequality rows of this factorization.
    local_rows: Vec<usize>,
    /// The square-root Schur factor W (one column per coupling row), and scratch: the
    /// current coupling row's terms per channel (knot, position in the stage block, value).
    w: Mat<f64>,
    row_terms: Vec<Vec<(usize, usize, f64)>>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum RowRole {
    Dynamics,
    Fix0,
    Local,
    Coupling,
    Free,
}

impl StagedKkt {
    pub(crate) fn new(qp: &QpProblem, stages: &StageStructure) -> Result<Self, QpError> {
        let (n, m) = (qp.num_vars(), qp.num_constraints());
        let roles = stages.column_roles(n)?;
        let (horizon, nx, nu) = (stages.horizon(), stages.nx(), stages.nu());
        // Transposed pattern of A.
        let a = qp.a();
        let mut row_entries: Vec<RowEntries> = vec![Vec::new(); m];
        for j in 0..n {
            for k in a.colptr[j]..a.colptr[j + 1] {
                row_entries[a.rowval[k]].push((k, j));
            }
        }
        let mut dyn_of_row = vec![None; m];
        let mut dyn_index = vec![0; horizon * nx];
        for t in 0..horizon {
            for k in 0..nx {
                dyn_of_row[stages.dynamics_row(t, k)] = Some((t, k));
                dyn_index[t * nx + k] = stages.dynamics_row(t, k);
            }
        }
        // Channels: union-find over stage-local indices (states 0..nx, inputs nx..nx+nu).
        let mut uf: Vec<usize> = (0..nx + nu).collect();
        fn find(uf: &mut [usize], mut i: usize) -> usize {
            while uf[i] != i {
                uf[i] = uf[uf[i]];
                i = uf[i];
            }
            i
        }
        let local = |v: StageVar| match v {
            StageVar::State { index, .. } => index,
            StageVar::Input { index, .. } => nx + index,
        };
        let union = |uf: &mut Vec<usize>, a: usize, b: usize| {
            let (ra, rb) = (find(uf, a), find(uf, b));
            if ra != rb {
                uf[ra.max(rb)] = ra.min(rb);
            }
        };
        for (row, entries) in row_entries.iter().enumerate() {
            if dyn_of_row[row].is_some() {
                for w in entries.windows(2) {
                    union(&mut uf, local(roles[w[0].1]), local(roles[w[1].1]));
                }
            }
        }
        let p = qp.p();
        for (r, c, _) in p.iter() {
            union(&mut uf, local(roles[r]), local(roles[c]));
        }
        let mut channel_of_root = vec![usize::MAX; nx + nu];
        let mut channels: Vec<Channel> = Vec::new();
        let mut state_channel = vec![(0, 0); nx];
        let mut input_channel = vec![(0, 0); nu];
        for i in 0..nx + nu {
            let r = find(&mut uf, i);
            if channel_of_root[r] == usize::MAX {
                channel_of_root[r] = channels.len();
                channels.push(Channel::default());
            }
            let c = channel_of_root[r];
            if i < nx {
                state_channel[i] = (c, channels[c].states.len());
                channels[c].states.push(i);
            } else {
                input_channel[i - nx] = (c, channels[c].inputs.len());
                channels[c].inputs.push(i - nx);
            }
        }
        for ch in &mut channels {
            let (s, r) = (ch.states.len(), ch.inputs.len());
            ch.xv = vec![0.0; (horizon + 1) * s];
            ch.t1 = vec![0.0; s.max(r)];
            ch.t2 = vec![0.0; s.max(r)];
            ch.t3 = vec![0.0; s.max(r)];
            ch.a = vec![0.0; horizon * s * s];
            ch.b = vec![0.0; horizon * s * r];
            ch.h = vec![0.0; horizon * (s + r) * (s + r) + s * s];
            ch.p = vec![0.0; (horizon + 1) * s * s];
            ch.luu = vec![0.0; horizon * r * r];
            ch.k = vec![0.0; horizon * r * s];
            ch.qxu = vec![0.0; horizon * s * r];
            ch.pa = vec![0.0; horizon * s * s];
            ch.pb = vec![0.0; horizon * s * r];
            ch.mcl = vec![0.0; horizon * s * s];
            ch.lbt = vec![0.0; horizon * r * s];
            ch.pv = vec![0.0; (horizon + 1) * s];
            ch.kv = vec![0.0; horizon * r];
            ch.quu = vec![0.0; r * r];
            ch.kcol = vec![0.0; r];
            ch.rhs0 = vec![0.0; s];
            ch.cols_x = (0..=horizon)
                .flat_map(|t| ch.states.iter().map(move |&k| stages.state_col(t, k)))
                .collect();
            ch.cols_u = (0..horizon)
                .flat_map(|t| ch.inputs.iter().map(move |&j| stages.input_col(t, j)))
                .collect();
        }
        // Where each variable sits: (stage, channel, block position).
        let place = |v: StageVar| -> (usize, usize, usize) {
            match v {
                StageVar::State { stage, index } => {
                    let (c, pos) = state_channel[index];
                    (stage, c, pos)
                }
                StageVar::Input { stage, index } => {
                    let (c, pos) = input_channel[index];
                    (stage, c, channels[c].states.len() + pos)
                }
            }
        };
        let dyn_roles: Vec<Vec<DynEntry>> = row_entries
            .iter()
            .enumerate()
            .map(|(row, entries)| match dyn_of_row[row] {
                None => Vec::new(),
                Some((t, k)) => entries
                    .iter()
                    .map(|&(_, col)| match roles[col] {
                        StageVar::State { stage, index } if stage == t + 1 && index == k => {
                            DynEntry::Own
                        }
                        StageVar::State { index, .. } => DynEntry::State(state_channel[index].1),
                        StageVar::Input { index, .. } => DynEntry::Input(input_channel[index].1),
                    })
                    .collect(),
            })
            .collect();
        let local_of_row = row_entries
            .iter()
            .enumerate()
            .map(|(row, entries)| {
                if dyn_of_row[row].is_some() || entries.is_empty() {
                    return None;
                }
                let (t0, c0, _) = place(roles[entries[0].1]);
                entries
                    .iter()
                    .all(|&(_, col)| {
                        let (t, c, _) = place(roles[col]);
                        t == t0 && c == c0
                    })
                    .then_some((t0, c0))
            })
            .collect();
        let mut p_entries = Vec::with_capacity(p.nnz());
        for j in 0..n {
            for k in p.colptr[j]..p.colptr[j + 1] {
                let (t, c, pi) = place(roles[p.rowval[k]]);
                let (_, _, pj) = place(roles[j]);
                p_entries.push((k, t, c, pi, pj));
            }
        }
        let entry_pos = row_entries
            .iter()
            .map(|entries| {
                entries
                    .iter()
                    .map(|&(_, col)| place(roles[col]).2)
                    .collect()
            })
            .collect();
        let entry_stage = row_entries
            .iter()
            .map(|entries| {
                entries
                    .iter()
                    .map(|&(_, col)| {
                        let (t, c, _) = place(roles[col]);
                        (t, c)
                    })
                    .collect()
            })
            .collect();
        Ok(Self {
            n,
            horizon,
            nx,
            roles,
            state_channel,
            channels,
            row_entries,
            state_cols: (0..=horizon)
                .flat_map(|t| (0..nx).map(move |k| (t, k)))
                .map(|(t, k)| stages.state_col(t, k))
                .collect(),
            own: vec![1.0; horizon * nx],
            dyn_of_row,
            dyn_index,
            dyn_roles,
            local_of_row,
            entry_pos,
            entry_stage,
            p_entries,
            sigma: vec![0.0; m],
            prepared: false,
            role: vec![RowRole::Free; m],
            coupling: Vec::new(),
            schur: None,
            fixed0: vec![None; nx],
            fixed0_mask: vec![false; nx],
            local_rows: Vec::new(),
            w: Mat::zeros(0, 0),
            row_terms: Vec::new(),
        })
    }

    /// Marks the problem's values (bounds, A, P) as changed: the next factorization classifies
    /// the rows and loads the dynamics again. Every interior-point run starts with it; within a
    /// run only the row weights change, and the roles and dynamics are kept.
    pub(crate) fn values_changed(&mut self) {
        self.prepared = false;
    }

    /// Factors the Newton matrix for row weights `d` (0: equality, large: free).
    pub(crate) fn factor(&mut self, qp: &QpProblem, d: &[f64]) -> Result<(), String> {
        let av = &qp.a().nzval;
        if !self.prepared {
            self.classify(qp)?;
            self.load_dynamics(av)?;
            self.prepared = true;
        }
        for &row in &self.local_rows {
            self.sigma[row] = 1.0 / d[row];
        }
        self.load_hessians(qp);
        let horizon = self.horizon;
        let fixed0 = &mut self.fixed0_mask;
        for (f, m) in self.fixed0.iter().zip(fixed0.iter_mut()) {
            *m = f.is_some();
        }
        for ch in &mut self.channels {
            ch.factor(horizon, fixed0)?;
        }
        self.factor_schur(av, d)
    }

    /// Row roles for these values: dynamics, initial-state fixings, local rows and coupling
    /// rows (the local rows' weights σ are set by each factorization).
    fn classify(&mut self, qp: &QpProblem) -> Result<(), String> {
        let (l, u) = (qp.l(), qp.u());
        let m = l.len();
        let av = &qp.a().nzval;
        self.fixed0.iter_mut().for_each(|f| *f = None);
        self.coupling.clear();
        self.local_rows.clear();
        for row in 0..m {
            let is_eq = l[row] == u[row];
            let free = !l[row].is_finite() && !u[row].is_finite();
            self.sigma[row] = 0.0;
            self.role[row] = if let Some((t, k)) = self.dyn_of_row[row] {
                if !is_eq {
                    return Err(format!(
                        "row {row} (the dynamics of x_{}[{k}]) is not an equality",
                        t + 1
                    ));
                }
                RowRole::Dynamics
            } else if free {
                RowRole::Free
            } else if let Some((t, _)) = self.local_of_row[row] {
                let entries = &self.row_entries[row];
                if is_eq {
                    match (t, entries.as_slice()) {
                        (0, [(_, col)]) => match self.roles[*col] {
                            StageVar::State { index, .. } if self.fixed0[index].is_none() => {
                                self.fixed0[index] = Some(row);
                                RowRole::Fix0
                            }
                            _ => RowRole::Coupling,
                        },
                        _ => RowRole::Coupling,
                    }
                } else {
                    self.local_rows.push(row);
                    RowRole::Local
                }
            } else {
                RowRole::Coupling
            };
            if self.role[row] == RowRole::Coupling {
                self.coupling.push(row);
            }
        }
        // A fixing row with a zero coefficient cannot fix anything.
        for k in 0..self.nx {
            if let Some(row) = self.fixed0[k] {
                if av[self.row_entries[row][0].0] == 0.0 {
                    self.fixed0[k] = None;
                    self.role[row] = RowRole::Coupling;
                    self.coupling.push(row);
                }
            }
        }
        Ok(())
    }

    /// The dynamics matrices `A_t`, `B_t` of every channel, and each dynamics row's own
    /// coefficient.
    fn load_dynamics(&mut self, av: &[f64]) -> Result<(), String> {
        for ch in &mut self.channels {
            ch.a.fill(0.0);
            ch.b.fill(0.0);
        }
        for t in 0..self.horizon {
            for k in 0..self.nx {
                let row = self.dynamics_row_of(t, k);
                let own = self.own_coefficient(row, av)?;
                self.own[t * self.nx + k] = own;
                let (c, kk) = self.state_channel[k];
                let ch = &mut self.channels[c];
                let (s, r) = (ch.states.len(), ch.inputs.len());
                let (a, b) = (&mut ch.a[t * s * s..], &mut ch.b[t * s * r..]);
                for (e, &(nz, _)) in self.row_entries[row].iter().enumerate() {
                    match self.dyn_roles[row][e] {
                        DynEntry::Own => {}
                        DynEntry::State(j) => a[kk * s + j] -= av[nz] / own,
                        DynEntry::Input(j) => b[kk * r + j] -= av[nz] / own,
                    }
                }
            }
        }
        Ok(())
    }

    /// The stage Hessian blocks: P, the local rows' `σ aaᵀ`, and the regularization.
    fn load_hessians(&mut self, qp: &QpProblem) {
        let horizon = self.horizon;
        for ch in &mut self.channels {
            ch.h.fill(0.0);
        }
        let pv = &qp.p().nzval;
        for &(nz, t, c, i, j) in &self.p_entries {
            let ch = &mut self.channels[c];
            let (off, w) = (ch.h_offset(t), ch.block_width(t, horizon));
            let v = pv[nz];
            ch.h[off + i * w + j] += v;
            if i != j {
                ch.h[off + j * w + i] += v;
            }
        }
        let av = &qp.a().nzval;
        for &row in &self.local_rows {
            let (t, c) = self.local_of_row[row].expect("local row");
            let sig = self.sigma[row];
            let (entries, pos) = (&self.row_entries[row], &self.entry_pos[row]);
            let ch = &mut self.channels[c];
            let (off, w) = (ch.h_offset(t), ch.block_width(t, horizon));
            let h = &mut ch.h[off..off + w * w];
            for (&(nz1, _), &p1) in entries.iter().zip(pos) {
                let v1 = sig * av[nz1];
                for (&(nz2, _), &p2) in entries.iter().zip(pos) {
                    h[p1 * w + p2] += v1 * av[nz2];
                }
            }
        }
        for ch in &mut self.channels {
            for t in 0..=horizon {
                let (off, w) = (ch.h_offset(t), ch.block_width(t, horizon));
                for i in 0..w {
                    ch.h[off + i * w + i] += DELTA;
                }
            }
        }
    }

    /// The Cholesky factor of the Schur complement over the coupling rows.
    fn factor_schur(&mut self, av: &[f64], d: &[f64]) -> Result<(), String> {
        let mc = self.coupling.len();
        self.schur = None;
        if mc == 0 {
            return Ok(());
        }
        // S = C K⁻¹ Cᵀ + D_C in square-root form: for a homogeneous right-hand side g the
        // backward pass gives w_t = L_t⁻¹ q_u,t (Q_uu = L Lᵀ) with gᵀK⁻¹g = Σ‖w_t‖², so by
        // linearity S = WᵀW with one column of W per coupling row (backward passes only,
        // each from the row's last stage in each channel it touches; faer does the product).
        let horizon = self.horizon;
        let nch = self.channels.len();
        let dim_w: usize = self.channels.iter().map(|c| c.w_len(horizon)).sum();
        if self.w.nrows() != dim_w || self.w.ncols() != mc {
            self.w = Mat::<f64>::zeros(dim_w, mc);
        } else {
            self.w.fill(0.0);
        }
        self.row_terms.resize_with(nch, Vec::new);
        for (a_i, &row) in self.coupling.iter().enumerate() {
            // The row's entries, by channel.
            self.row_terms.iter_mut().for_each(Vec::clear);
            for ((&(nz, _), &(t, c)), &pos) in self.row_entries[row]
                .iter()
                .zip(&self.entry_stage[row])
                .zip(&self.entry_pos[row])
            {
                self.row_terms[c].push((t, pos, av[nz]));
            }
            let col = self
                .w
                .col_mut(a_i)
                .try_as_col_major_mut()
                .expect("contiguous column")
                .as_slice_mut();
            let mut offset = 0;
            for (ch, terms) in self.channels.iter_mut().zip(&self.row_terms) {
                let len = ch.w_len(horizon);
                if let Some(last) = terms.iter().map(|&(t, _, _)| t).max() {
                    ch.sqrt_column(horizon, terms, last, &mut col[offset..offset + len]);
                }
                offset += len;
            }
        }
        let mut s = self.w.transpose() * &self.w;
        for (a_i, &row) in self.coupling.iter().enumerate() {
            s[(a_i, a_i)] += d[row] + DELTA;
        }
        let llt = s.llt(Side::Lower).map_err(|e| {
            format!("the Schur complement of the coupling rows is not positive definite ({e:?})")
        })?;
        self.schur = Some(llt);
        Ok(())
    }

    fn dynamics_row_of(&self, t: usize, k: usize) -> usize {
        self.dyn_index[t * self.nx + k]
    }

    fn own_coefficient(&self, row: usize, av: &[f64]) -> Result<f64, String> {
        for (e, &(nz, _)) in self.row_entries[row].iter().enumerate() {
            if let DynEntry::Own = self.dyn_roles[row][e] {
                let v = av[nz];
                if v == 0.0 {
                    break;
                }
                return Ok(v);
            }
        }
        let (t, k) = self.dyn_of_row[row].expect("dynamics row");
        Err(format!(
            "row {row} (the dynamics of x_{}[{k}]) has a zero coefficient on x_{}[{k}]",
            t + 1,
            t + 1
        ))
    }
}

impl StagedKkt {
    /// `out = K⁻¹ (g, c, x0)`: the minimizer of `½zᵀHz − gᵀz` subject to the dynamics with
    /// offsets `c` (per dynamics row, `t * nx + k`; zero if `None`) and the fixed initial states
    /// at `x0` (per state; zero if `None`). Channels with no data are zero without work, and a
    /// homogeneous solve starts its backward pass at the last stage with data.
    fn apply_k_inverse(
        &mut self,
        g: &[f64],
        c: Option<&[f64]>,
        x0: Option<&[f64]>,
        out: &mut [f64],
    ) {
        let (horizon, nx) = (self.horizon, self.nx);
        for ch in &mut self.channels {
            ch.solve(horizon, nx, g, c, x0, out);
        }
    }

    /// Solves the factored system for `(b1, b2)` into `dz`, `dy`.
    pub(crate) fn solve(
        &mut self,
        qp: &QpProblem,
        b1: &[f64],
        b2: &[f64],
        dz: &mut [f64],
        dy: &mut [f64],
    ) {
        let av = &qp.a().nzval;
        let mut g = b1.to_vec();
        for &row in &self.local_rows {
            let w = self.sigma[row] * b2[row];
            for &(nz, col) in &self.row_entries[row] {
                g[col] += av[nz] * w;
            }
        }
        let mut c = vec![0.0; self.horizon * self.nx];
        for t in 0..self.horizon {
            for k in 0..self.nx {
                let row = self.dyn_index[t * self.nx + k];
                let own = self.own[t * self.nx + k];
                c[t * self.nx + k] = b2[row] / own;
            }
        }
        let mut x0 = vec![0.0; self.nx];
        for k in 0..self.nx {
            if let Some(row) = self.fixed0[k] {
                let (nz, _) = self.row_entries[row][0];
                x0[k] = b2[row] / av[nz];
            }
        }
        self.apply_k_inverse(&g, Some(&c), Some(&x0), dz);
        for v in dy.iter_mut() {
            *v = 0.0;
        }
        if let Some(schur) = &self.schur {
            let mc = self.coupling.len();
            let mut rc = Mat::<f64>::zeros(mc, 1);
            for (a_i, &row) in self.coupling.iter().enumerate() {
                let mut acc = -b2[row];
                for &(nz, col) in &self.row_entries[row] {
                    acc += av[nz] * dz[col];
                }
                rc[(a_i, 0)] = acc;
            }
            let sol = schur.solve(&rc);
            // dz = K⁻¹(g − Cᵀ dy_C, c, x0)
            for (a_i, &row) in self.coupling.iter().enumerate() {
                let w = sol[(a_i, 0)];
                dy[row] = w;
                for &(nz, col) in &self.row_entries[row] {
                    g[col] -= av[nz] * w;
                }
            }
            self.apply_k_inverse(&g, Some(&c), Some(&x0), dz);
        }
        for &row in &self.local_rows {
            let mut acc = -b2[row];
            for &(nz, col) in &self.row_entries[row] {
                acc += av[nz] * dz[col];
            }
            dy[row] = self.sigma[row] * acc;
        }
        // Multipliers of the eliminated equalities from stationarity: ρ = b₁ − P dz − Σ a dy.
        let mut rho = vec![0.0; self.n];
        super::mul_sym(qp.p(), dz, &mut rho);
        for (r, b) in rho.iter_mut().zip(b1) {
            *r = b - *r;
        }
        for &row in self.local_rows.iter().chain(&self.coupling) {
            let w = dy[row];
            for &(nz, col) in &self.row_entries[row] {
                rho[col] -= av[nz] * w;
            }
        }
        for t in (0..self.horizon).rev() {
            for k in 0..self.nx {
                let row = self.dyn_index[t * self.nx + k];
                let own_col = self.state_cols[(t + 1) * self.nx + k];
                let own = self.own[t * self.nx + k];
                let w = rho[own_col] / own;
                dy[row] = w;
                for (e, &(nz, col)) in self.row_entries[row].iter().enumerate() {
                    if !matches!(self.dyn_roles[row][e], DynEntry::Own) {
                        rho[col] -= av[nz] * w;
                    }
                }
            }
        }
        for k in 0..self.nx {
            if let Some(row) = self.fixed0[k] {
                let (nz, col) = self.row_entries[row][0];
                dy[row] = rho[col] / av[nz];
            }
        }
    }
}

impl Channel {
    /// Length of this channel's part of a square-root column: r per stage, plus the free
    /// initial states.
    fn w_len(&self, horizon: usize) -> usize {
        horizon * self.inputs.len() + self.free0.len()
    }

    /// This channel's part of the square-root column of a homogeneous right-hand side g
    /// (no offsets, initial states at zero) whose nonzeros are `terms` — (knot, position in
    /// the stage block, value), none after knot `last`: `w_t = L_t⁻¹ q_u,t` for every stage
    /// t ≤ `last`, then `L_0⁻¹ p_0` on the free initial states (`out` starts zeroed).
    fn sqrt_column(
        &mut self,
        horizon: usize,
        terms: &[(usize, usize, f64)],
        last: usize,
        out: &mut [f64],
    ) {
        match (self.states.len(), self.inputs.len()) {
            (3, 1) if self.free0.is_empty() => self.sqrt_column_31(horizon, terms, last, out),
            (3, 1) => self.sqrt_column_sized(3, 1, horizon, terms, last, out),
            (0, 1) => self.sqrt_column_sized(0, 1, horizon, terms, last, out),
            (s, r) => self.sqrt_column_sized(s, r, horizon, terms, last, out),
        }
    }

    /// [`Channel::sqrt_column`] for a channel of 3 states and 1 input with a fixed initial
    /// state (each joint of the planner): the same recursion on fixed-size arrays, so that
    /// the homogeneous stages cost a 3×3 and a 1×3 product and nothing else.
    fn sqrt_column_31(
        &self,
        horizon: usize,
        terms: &[(usize, usize, f64)],
        last: usize,
        out: &mut [f64],
    ) {
        let mut p = [0.0f64; 3];
        if last == horizon {
            for &(t, pos, v) in terms {
                if t == horizon {
                    p[pos] -= v;
                }
            }
        }
        let stages = (last + 1).min(horizon);
        let blocks = self.mcl.chunks_exact(9).zip(self.lbt.chunks_exact(3));
        let blocks = blocks
            .zip(self.k.chunks_exact(3).zip(&self.luu))
            .zip(out.iter_mut());
        for (t, (((m, lb), (k, &l)), w)) in blocks.enumerate().take(stages).rev() {
            // w_t = L⁻¹(Bᵀp − g_u), p_t = Mᵀp − g_x − Kᵀg_u (with p = p_{t+1}).
            let (mut gx, mut gu) = ([0.0f64; 3], 0.0);
            for &(tt, pos, v) in terms {
                if tt == t {
                    if pos < 3 {
                        gx[pos] += v;
                    } else {
                        gu += v;
                    }
                }
            }
            *w = lb[0] * p[0] + lb[1] * p[1] + lb[2] * p[2] - gu / l;
            let mut pn = [0.0f64; 3];
            for (i, pi) in pn.iter_mut().enumerate() {
                *pi = m[i] * p[0] + m[3 + i] * p[1] + m[6 + i] * p[2] - gx[i] - k[i] * gu;
            }
            p = pn;
        }
    }

    /// [`Channel::sqrt_column`] for block sizes `s`, `r` (inlined at constant sizes so the
    /// small loops unroll: one joint of the planner is 3 states and 1 input).
    #[inline(always)]
    fn sqrt_column_sized(
        &mut self,
        s: usize,
        r: usize,
        horizon: usize,
        terms: &[(usize, usize, f64)],
        last: usize,
        out: &mut [f64],
    ) {
        let (p, pn, qu) = (&mut self.t1, &mut self.t2, &mut self.t3);
        p.fill(0.0);
        if last == horizon {
            for &(t, pos, v) in terms {
                if t == horizon {
                    p[pos] -= v;
                }
            }
        }
        let (ss, sr, rr) = (s * s, s * r, r * r);
        for t in (0..(last + 1).min(horizon)).rev() {
            let mcl = &self.mcl[t * ss..(t + 1) * ss];
            let lbt = &self.lbt[t * sr..(t + 1) * sr];
            // w_t = L⁻¹(Bᵀp − g_u), p_t = Mᵀp − g_x − Kᵀg_u (with p = p_{t+1}).
            // qu = −g_u, pn = −g_x − Kᵀg_u, then qu ← −L⁻¹g_u (only at knots with terms).
            qu[..r].fill(0.0);
            pn[..s].fill(0.0);
            if terms.iter().any(|&(tt, _, _)| tt == t) {
                for &(tt, pos, v) in terms {
                    if tt == t {
                        if pos < s {
                            pn[pos] -= v;
                        } else {
                            qu[pos - s] -= v;
                        }
                    }
                }
                let k = &self.k[t * sr..(t + 1) * sr];
                for i in 0..s {
                    for j in 0..r {
                        pn[i] += k[j * s + i] * qu[j];
                    }
                }
                forward_subst(&self.luu[t * rr..(t + 1) * rr], r, &mut qu[..r]);
            }
            for j in 0..r {
                let mut acc = qu[j];
                for i in 0..s {
                    acc += lbt[j * s + i] * p[i];
                }
                out[t * r + j] = acc;
            }
            for i in 0..s {
                let mut acc = pn[i];
                for k in 0..s {
                    acc += mcl[k * s + i] * p[k];
                }
                pn[i] = acc;
            }
            std::mem::swap(p, pn);
        }
        let p = &self.t1;
        let nf = self.free0.len();
        if nf > 0 {
            let base = horizon * r;
            for (fi, &i) in self.free0.iter().enumerate() {
                let mut v = p[i];
                for fk in 0..fi {
                    v -= self.l0[fi * nf + fk] * out[base + fk];
                }
                out[base + fi] = v / self.l0[fi * nf + fi];
            }
        }
    }

    /// This channel's part of [`StagedKkt::apply_k_inverse`].
    fn solve(
        &mut self,
        horizon: usize,
        nx: usize,
        g: &[f64],
        c: Option<&[f64]>,
        x0: Option<&[f64]>,
        out: &mut [f64],
    ) {
        match (self.states.len(), self.inputs.len()) {
            (3, 1) => self.solve_sized(3, 1, horizon, nx, g, c, x0, out),
            (0, 1) => self.solve_sized(0, 1, horizon, nx, g, c, x0, out),
            (s, r) => self.solve_sized(s, r, horizon, nx, g, c, x0, out),
        }
    }

    /// [`Channel::solve`] for block sizes `s`, `r` (see [`Channel::sqrt_column_sized`]).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn solve_sized(
        &mut self,
        s: usize,
        r: usize,
        horizon: usize,
        nx: usize,
        g: &[f64],
        c: Option<&[f64]>,
        x0: Option<&[f64]>,
        out: &mut [f64],
    ) {
        // The last knot with data (linear terms; offsets and initial values count everywhere).
        let last = if c.is_some() || x0.is_some() {
            Some(horizon)
        } else {
            (0..=horizon).rev().find(|&t| {
                self.cols_x[t * s..(t + 1) * s]
                    .iter()
                    .any(|&col| g[col] != 0.0)
                    || (t < horizon
                        && self.cols_u[t * r..(t + 1) * r]
                            .iter()
                            .any(|&col| g[col] != 0.0))
            })
        };
        let Some(last) = last else {
            for &col in self.cols_x.iter().chain(&self.cols_u) {
                out[col] = 0.0;
            }
            return;
        };
        let (pc, qu, cc) = (&mut self.t1, &mut self.t2, &mut self.t3);
        // Backward pass: p_t for t ≤ last (p_t = 0 and k_t = 0 above it).
        let pv = &mut self.pv;
        pv[..(horizon + 1) * s].fill(0.0);
        self.kv.fill(0.0);
        if last == horizon {
            for i in 0..s {
                pv[horizon * s + i] = -g[self.cols_x[horizon * s + i]];
            }
        }
        for t in (0..(last + 1).min(horizon)).rev() {
            // pc = P_{t+1} c_t + p_{t+1}
            if let Some(c) = c {
                for i in 0..s {
                    cc[i] = c[t * nx + self.states[i]];
                }
            }
            let p1 = &self.p[(t + 1) * s * s..(t + 2) * s * s];
            let (pnext, pcur) = {
                let (lo, hi) = pv.split_at_mut((t + 1) * s);
                (&hi[..s], &mut lo[t * s..])
            };
            for i in 0..s {
                let row = &p1[i * s..(i + 1) * s];
                let mut acc = pnext[i];
                if c.is_some() {
                    for (pij, cj) in row.iter().zip(&cc[..s]) {
                        acc += pij * cj;
                    }
                }
                pc[i] = acc;
            }
            // q_u = h_u + Bᵀ pc, k_t = −Q_uu⁻¹ q_u
            let b = &self.b[t * s * r..(t + 1) * s * r];
            for j in 0..r {
                let mut acc = -g[self.cols_u[t * r + j]];
                for i in 0..s {
                    acc += b[i * r + j] * pc[i];
                }
                qu[j] = -acc;
            }
            chol_solve(&self.luu[t * r * r..(t + 1) * r * r], r, &mut qu[..r]);
            self.kv[t * r..(t + 1) * r].copy_from_slice(&qu[..r]);
            // p_t = h_x + Aᵀ pc + Q_xu k_t
            let a = &self.a[t * s * s..(t + 1) * s * s];
            let qxu = &self.qxu[t * s * r..(t + 1) * s * r];
            for (i, pi) in pcur[..s].iter_mut().enumerate() {
                let mut acc = -g[self.cols_x[t * s + i]];
                for k in 0..s {
                    acc += a[k * s + i] * pc[k];
                }
                for j in 0..r {
                    acc += qxu[i * r + j] * qu[j];
                }
                *pi = acc;
            }
        }
        // Forward: x_0 (fixed values; the free part from the value function), then roll out.
        let xv = &mut self.xv;
        let us = &mut self.t1;
        for i in 0..s {
            xv[i] = x0.map_or(0.0, |x0| x0[self.states[i]]);
        }
        if !self.free0.is_empty() {
            let nf = self.free0.len();
            let rhs = &mut self.rhs0[..nf];
            for (fi, &i) in self.free0.iter().enumerate() {
                let mut acc = -pv[i];
                for j in 0..s {
                    if !self.free0.contains(&j) {
                        acc -= self.p[i * s + j] * xv[j];
                    }
                }
                rhs[fi] = acc;
            }
            chol_solve(&self.l0, nf, rhs);
            for (fi, &i) in self.free0.iter().enumerate() {
                xv[i] = rhs[fi];
            }
        }
        for t in 0..horizon {
            let (k, kv) = (
                &self.k[t * r * s..(t + 1) * r * s],
                &self.kv[t * r..(t + 1) * r],
            );
            let (cur, rest) = xv.split_at_mut((t + 1) * s);
            let (xs, next) = (&cur[t * s..], &mut rest[..s]);
            for j in 0..r {
                let mut acc = kv[j];
                for (kji, xi) in k[j * s..(j + 1) * s].iter().zip(xs) {
                    acc += kji * xi;
                }
                us[j] = acc;
            }
            let a = &self.a[t * s * s..(t + 1) * s * s];
            let b = &self.b[t * s * r..(t + 1) * s * r];
            for i in 0..s {
                let mut acc = c.map_or(0.0, |c| c[t * nx + self.states[i]]);
                for (aij, xj) in a[i * s..(i + 1) * s].iter().zip(xs) {
                    acc += aij * xj;
                }
                for (bij, uj) in b[i * r..(i + 1) * r].iter().zip(&us[..r]) {
                    acc += bij * uj;
                }
                next[i] = acc;
            }
            for j in 0..r {
                out[self.cols_u[t * r + j]] = us[j];
            }
        }
        for (&col, &x) in self.cols_x.iter().zip(xv.iter()) {
            out[col] = x;
        }
    }

    /// Where the stage block of knot t starts in `h`.
    fn h_offset(&self, t: usize) -> usize {
        let w = self.states.len() + self.inputs.len();
        t * w * w
    }

    /// Width of the stage block at knot t (states and inputs; states only at the last knot).
    fn block_width(&self, t: usize, horizon: usize) -> usize {
        if t < horizon {
            self.states.len() + self.inputs.len()
        } else {
            self.states.len()
        }
    }

    /// The backward Riccati factorization of this channel (H, A, B filled in).
    /// `fixed0[k]`: whether the global state k is fixed at the first knot.
    fn factor(&mut self, horizon: usize, fixed0: &[bool]) -> Result<(), String> {
        match (self.states.len(), self.inputs.len()) {
            (3, 1) => self.factor_sized(3, 1, horizon, fixed0),
            (0, 1) => self.factor_sized(0, 1, horizon, fixed0),
            (s, r) => self.factor_sized(s, r, horizon, fixed0),
        }
    }

    /// [`Channel::factor`] for block sizes `s`, `r` (see [`Channel::sqrt_column_sized`]).
    #[inline(always)]
    fn factor_sized(
        &mut self,
        s: usize,
        r: usize,
        horizon: usize,
        fixed0: &[bool],
    ) -> Result<(), String> {
        let w = s + r;
        let (ss, sr, rr) = (s * s, s * r, r * r);
        // P_N = H_N.
        let hn = self.h_offset(horizon);
        self.p[horizon * ss..(horizon + 1) * ss].copy_from_slice(&self.h[hn..hn + ss]);
        for t in (0..horizon).rev() {
            let a = &self.a[t * ss..(t + 1) * ss];
            let b = &self.b[t * sr..(t + 1) * sr];
            let h = &self.h[t * w * w..(t + 1) * w * w];
            let (p_lo, p_hi) = self.p.split_at_mut((t + 1) * ss);
            let (pt, p1) = (&mut p_lo[t * ss..], &p_hi[..ss]);
            let pa = &mut self.pa[t * ss..(t + 1) * ss];
            let pb = &mut self.pb[t * sr..(t + 1) * sr];
            // PA = P A, PB = P B
            for i in 0..s {
                for j in 0..s {
                    let mut acc = 0.0;
                    for k in 0..s {
                        acc += p1[i * s + k] * a[k * s + j];
                    }
                    pa[i * s + j] = acc;
                }
                for j in 0..r {
                    let mut acc = 0.0;
                    for k in 0..s {
                        acc += p1[i * s + k] * b[k * r + j];
                    }
                    pb[i * r + j] = acc;
                }
            }
            // Q_uu = H_uu + Bᵀ P B, Q_xu = H_xu + Aᵀ P B, Q_xx = H_xx + Aᵀ P A
            let quu = &mut self.quu[..rr];
            for i in 0..r {
                for j in 0..r {
                    let mut acc = h[(s + i) * w + s + j];
                    for k in 0..s {
                        acc += b[k * r + i] * pb[k * r + j];
                    }
                    quu[i * r + j] = acc;
                }
            }
            let qxu = &mut self.qxu[t * sr..(t + 1) * sr];
            for i in 0..s {
                for j in 0..r {
                    let mut acc = h[i * w + s + j];
                    for k in 0..s {
                        acc += a[k * s + i] * pb[k * r + j];
                    }
                    qxu[i * r + j] = acc;
                }
            }
            let luu = &mut self.luu[t * rr..(t + 1) * rr];
            luu.copy_from_slice(quu);
            if !chol_in_place(luu, r) {
                return Err(format!("Q_uu of stage {t} is not positive definite"));
            }
            // K = −Q_uu⁻¹ Q_ux (r×s), column by column.
            let k = &mut self.k[t * sr..(t + 1) * sr];
            let col = &mut self.kcol[..r];
            for i in 0..s {
                for j in 0..r {
                    col[j] = -qxu[i * r + j];
                }
                chol_solve(luu, r, col);
                for j in 0..r {
                    k[j * s + i] = col[j];
                }
            }
            // M = A + B K, and L⁻¹Bᵀ column by column.
            let mcl = &mut self.mcl[t * ss..(t + 1) * ss];
            for i in 0..s {
                for j in 0..s {
                    let mut acc = a[i * s + j];
                    for kk in 0..r {
                        acc += b[i * r + kk] * k[kk * s + j];
                    }
                    mcl[i * s + j] = acc;
                }
            }
            let lbt = &mut self.lbt[t * sr..(t + 1) * sr];
            for i in 0..s {
                col.copy_from_slice(&b[i * r..(i + 1) * r]);
                forward_subst(luu, r, col);
                for j in 0..r {
                    lbt[j * s + i] = col[j];
                }
            }
            // P_t = Q_xx + Q_xu K (symmetrized).
            for i in 0..s {
                for j in 0..s {
                    let mut acc = h[i * w + j];
                    for kk in 0..s {
                        acc += a[kk * s + i] * pa[kk * s + j];
                    }
                    for kk in 0..r {
                        acc += qxu[i * r + kk] * k[kk * s + j];
                    }
                    pt[i * s + j] = acc;
                }
            }
            for i in 0..s {
                for j in 0..i {
                    let v = 0.5 * (pt[i * s + j] + pt[j * s + i]);
                    pt[i * s + j] = v;
                    pt[j * s + i] = v;
                }
            }
        }
        // The free initial states.
        self.free0.clear();
        self.free0
            .extend((0..s).filter(|&i| !fixed0[self.states[i]]));
        let nf = self.free0.len();
        self.l0.resize(nf * nf, 0.0);
        for (fi, &i) in self.free0.iter().enumerate() {
            for (fj, &j) in self.free0.iter().enumerate() {
                self.l0[fi * nf + fj] = self.p[i * s + j];
            }
        }
        if nf > 0 && !chol_in_place(&mut self.l0, nf) {
            return Err(
                "the value function of the free initial states is not positive definite".into(),
            );
        }
        Ok(())
    }
}

/// In-place Cholesky `M = L Lᵀ` of a small row-major matrix (lower triangle written); `false`
/// if M is not positive definite.
#[inline(always)]
fn chol_in_place(m: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = m[j * n + j];
        for k in 0..j {
            d -= m[j * n + k] * m[j * n + k];
        }
        if d <= 0.0 || !d.is_finite() {
            return false;
        }
        let d = d.sqrt();
        m[j * n + j] = d;
        for i in j + 1..n {
            let mut v = m[i * n + j];
            for k in 0..j {
                v -= m[i * n + k] * m[j * n + k];
            }
            m[i * n + j] = v / d;
        }
    }
    true
}

/// Solves `L Lᵀ x = b` in place with the factor of [`chol_in_place`].
#[inline(always)]
fn chol_solve(l: &[f64], n: usize, b: &mut [f64]) {
    forward_subst(l, n, b);
    backward_subst(l, n, b);
}

/// `b ← L⁻¹ b` for the lower factor of [`chol_in_place`].
#[inline(always)]
fn forward_subst(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let mut v = b[i];
        for k in 0..i {
            v -= l[i * n + k] * b[k];
        }
        b[i] = v / l[i * n + i];
    }
}

/// `b ← L⁻ᵀ b` for the lower factor of [`chol_in_place`].
#[inline(always)]
fn backward_subst(l: &[f64], n: usize, b: &mut [f64]) {
    for i in (0..n).rev() {
        let mut v = b[i];
        for k in i + 1..n {
            v -= l[k * n + i] * b[k];
        }
        b[i] = v / l[i * n + i];
    }
}

#[cfg(test)]
mod tests {
    //! The staged Newton solve against a dense solve of the same KKT system, on random staged
    //! problems (property test, fixed seed).

    use super::*;
    use crate::{CscMatrix, QpProblem, StageStructure};
    use faer::linalg::solvers::Solve;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

    /// A random staged problem: `channels` independent channels of 1–3 states and 1 input
    /// (dense dynamics and stage costs inside a channel), fixed initial states (in a quarter
    /// of the problems some are free), box rows on
    /// some variables, coupling rows over random variables, and optionally a fixed terminal
    /// state. Returns the problem and the Newton weights D (0 on equalities).
    fn random_problem(seed: u64) -> (QpProblem, Vec<f64>) {
        let mut rng = crate::conformance::SplitMix64(seed);
        let horizon = 1 + rng.below(5);
        let channels = 1 + rng.below(3);
        // 1–3 states per channel (3 with one input is a joint of the planner, which has its
        // own kernel).
        let sizes: Vec<usize> = (0..channels).map(|_| 1 + rng.below(3)).collect();
        let nx: usize = sizes.iter().sum();
        let nu = channels;
        let x_col = |t: usize, k: usize| t * (nx + nu) + k;
        let u_col = |t: usize, k: usize| t * (nx + nu) + nx + k;
        let n = (horizon + 1) * nx + horizon * nu;
        let x_col = move |t: usize, k: usize| {
            if t < horizon {
                x_col(t, k)
            } else {
                horizon * (nx + nu) + k
            }
        };
        let mut p = Vec::new();
        let mut a = Vec::new();
        let mut l = Vec::new();
        let mut u = Vec::new();
        let mut d = Vec::new();
        let mut row = 0;
        let mut start = 0;
        let mut chan_states = Vec::new();
        for &sz in &sizes {
            chan_states.push((start..start + sz).collect::<Vec<_>>());
            start += sz;
        }
        // Stage costs: a random PSD block per channel and stage (states and its input).
        for t in 0..=horizon {
            for (c, states) in chan_states.iter().enumerate() {
                let mut vars: Vec<usize> = states.iter().map(|&k| x_col(t, k)).collect();
                if t < horizon {
                    vars.push(u_col(t, c));
                }
                let w = vars.len();
                let m: Vec<f64> = (0..w * w).map(|_| rng.uniform(-1.0, 1.0)).collect();
                for i in 0..w {
                    for j in i..w {
                        let mut v: f64 = (0..w).map(|k| m[i * w + k] * m[j * w + k]).sum();
                        if i == j {
                            v += if t < horizon && i == w - 1 { 0.5 } else { 0.0 };
                        }
                        let (r, cc) = (vars[i].min(vars[j]), vars[i].max(vars[j]));
                        p.push((r, cc, v));
                    }
                }
            }
        }
        let mut dyn_rows = vec![0; horizon * nx];
        for t in 0..horizon {
            for (c, states) in chan_states.iter().enumerate() {
                for &k in states {
                    a.push((row, x_col(t + 1, k), 1.0 + rng.next_f64()));
                    for &k2 in states {
                        a.push((row, x_col(t, k2), rng.uniform(-1.0, 1.0)));
                    }
                    a.push((row, u_col(t, c), rng.uniform(-1.0, 1.0)));
                    let b = rng.uniform(-1.0, 1.0);
                    l.push(b);
                    u.push(b);
                    d.push(0.0);
                    dyn_rows[t * nx + k] = row;
                    row += 1;
                }
            }
        }
        let fix = |row: &mut usize,
                   col: usize,
                   rng: &mut crate::conformance::SplitMix64,
                   a: &mut Vec<_>,
                   l: &mut Vec<f64>,
                   u: &mut Vec<f64>,
                   d: &mut Vec<f64>| {
            a.push((*row, col, 1.0 + rng.next_f64()));
            let v = rng.uniform(-1.0, 1.0);
            l.push(v);
            u.push(v);
            d.push(0.0);
            *row += 1;
        };
        // Most initial states fixed (as the planner's), some free.
        let free_start = rng.next_f64() < 0.25;
        for k in 0..nx {
            if free_start && rng.next_f64() < 0.5 {
                continue;
            }
            fix(
                &mut row,
                x_col(0, k),
                &mut rng,
                &mut a,
                &mut l,
                &mut u,
                &mut d,
            );
        }
        if rng.next_f64() < 0.5 {
            for k in 0..nx {
                fix(
                    &mut row,
                    x_col(horizon, k),
                    &mut rng,
                    &mut a,
                    &mut l,
                    &mut u,
                    &mut d,
                );
            }
        }
        // Box rows (local) and coupling rows, with random interior-point weights.
        for col in 0..n {
            if rng.next_f64() < 0.5 {
                a.push((row, col, 1.0));
                l.push(-1.0);
                u.push(1.0);
                d.push(10f64.powf(rng.uniform(-3.0, 3.0)));
                row += 1;
            }
        }
        for _ in 0..rng.below(4) {
            for col in 0..n {
                if rng.next_f64() < 0.3 {
                    a.push((row, col, rng.uniform(-1.0, 1.0)));
                }
            }
            l.push(f64::NEG_INFINITY);
            u.push(1.0);
            d.push(10f64.powf(rng.uniform(-3.0, 3.0)));
            row += 1;
        }
        let pm = CscMatrix::from_triplets(n, n, &p).unwrap();
        let am = CscMatrix::from_triplets(row, n, &a).unwrap();
        let stages =
            StageStructure::new(horizon, nx, nu, x_col, u_col, |t, k| dyn_rows[t * nx + k])
                .unwrap();
        let qp = QpProblem::new(pm, vec![0.0; n], am, l, u)
            .unwrap()
            .with_stages(stages)
            .unwrap();
        (qp, d)
    }

    #[test]
    fn staged_solve_equals_dense_kkt_solve() {
        let mut runner = TestRunner::new_with_rng(
            Config {
                cases: 200,
                failure_persistence: None,
                ..Config::default()
            },
            TestRng::from_seed(RngAlgorithm::ChaCha, b"bomp-solvers riccati vs dense 01"),
        );
        runner
            .run(&any::<u64>(), |seed| {
                let (qp, d) = random_problem(seed);
                let (n, m) = (qp.num_vars(), qp.num_constraints());
                let mut rng = crate::conformance::SplitMix64(seed ^ 1);
                let b1: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
                let b2: Vec<f64> = (0..m).map(|_| rng.uniform(-1.0, 1.0)).collect();
                let mut kkt = StagedKkt::new(&qp, qp.stages().unwrap()).unwrap();
                kkt.factor(&qp, &d).unwrap();
                let (mut dz, mut dy) = (vec![0.0; n], vec![0.0; m]);
                kkt.solve(&qp, &b1, &b2, &mut dz, &mut dy);
                // Dense [P, Aᵀ; A, −D].
                let dim = n + m;
                let mut k = faer::Mat::<f64>::zeros(dim, dim);
                for (r, c, v) in qp.p().iter() {
                    k[(r, c)] += v;
                    if r != c {
                        k[(c, r)] += v;
                    }
                }
                for (r, c, v) in qp.a().iter() {
                    k[(n + r, c)] += v;
                    k[(c, n + r)] += v;
                }
                // The staged solver's regularization: δ on every stage Hessian and on the
                // coupling rows' weights.
                for i in 0..n {
                    k[(i, i)] += DELTA;
                }
                for i in 0..m {
                    let reg = if kkt.role[i] == RowRole::Coupling {
                        DELTA
                    } else {
                        0.0
                    };
                    k[(n + i, n + i)] = -(d[i] + reg);
                }
                let mut rhs = faer::Mat::<f64>::zeros(dim, 1);
                for i in 0..n {
                    rhs[(i, 0)] = b1[i];
                }
                for i in 0..m {
                    rhs[(n + i, 0)] = b2[i];
                }
                let sol = k.partial_piv_lu().solve(&rhs);
                let scale = 1.0 + (0..dim).fold(0.0f64, |a, i| a.max(sol[(i, 0)].abs()));
                // A random terminal state may be (nearly) out of reach of the inputs: the KKT
                // matrix is then singular and the case says nothing.
                prop_assume!(scale < 1e6);
                for i in 0..n {
                    prop_assert!(
                        (dz[i] - sol[(i, 0)]).abs() <= 1e-8 * scale,
                        "dz[{i}] {} vs {}",
                        dz[i],
                        sol[(i, 0)]
                    );
                }
                for i in 0..m {
                    prop_assert!(
                        (dy[i] - sol[(n + i, 0)]).abs() <= 1e-8 * scale,
                        "dy[{i}] {} vs {}",
                        dy[i],
                        sol[(n + i, 0)]
                    );
                }
                Ok(())
            })
            .unwrap();
    }
}

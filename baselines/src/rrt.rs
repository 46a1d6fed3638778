//! RRT*, asymptotically optimal, minimizing joint-space path length — the paper's MPT PRRT*
//! baseline (MPT-1 and MPT-10: 1 s and 10 s budgets, three seeds per scene).
//!
//! One tree grows from the start (Karaman & Frazzoli's RRT*):
//!
//! - **sampling** uniformly in a joint box (default: the robot's position limits), the goal
//!   with probability [`RrtSettings::goal_bias`];
//! - **steering** from the nearest node towards the sample by at most [`RrtSettings::range`]
//!   (Euclidean, rad);
//! - **near set**: the `k = ⌈e (1 + 1/d) ln(n)⌉` nearest nodes (the k-nearest RRT* rule, `d` the
//!   number of joints, `n` the tree size); nearest and near neighbours from a k-d tree
//!   (kiddo; a linear scan for more than 8 joints), ties broken by node index;
//! - **choose parent** among the near nodes with a free edge, minimizing cost-to-come, then
//!   **rewire** every near node that is reached more cheaply through the new one (costs
//!   propagate to the rewired node's subtree). Edges are checked lazily: parent candidates in
//!   order of the cost they would give until one is free, and only those rewiring candidates
//!   that the new node would improve — the same tree as checking every near edge, at a
//!   fraction of the collision queries;
//! - **edge validation** by dense interpolation (at most [`RrtSettings::edge_resolution`] rad
//!   between checked configurations, max norm, midpoint first) with the planner's capsule model
//!   (1 cm inflation, 1 cm tolerance).
//!
//! **Parallelism and determinism.** The edges an iteration checks (parent candidates in batches
//! of the thread count, then the rewiring candidates) are validated in parallel with rayon and
//! their results combined in index order, so the tree — and the result — depends only on the seed and the
//! number of iterations, not on the number of threads or their timing. (MPT's PRRT* instead
//! shares one tree between lock-free threads, which is not reproducible.) With a time budget
//! the number of iterations depends on the machine; give an iteration cap
//! ([`RrtSettings::max_iterations`]) and a generous budget for reproducible runs. Because the
//! tree with `N₂ > N₁` iterations passes through the tree with `N₁`, and RRT* costs never
//! increase, a larger iteration cap never gives a longer tree path
//! ([`RrtDetails::tree_cost`]).
//!
//! The solution is then **shortcut** (random pairs of waypoints joined by a free straight edge,
//! seeded) and **timed** ([`TimingSettings`], TOTG by default, blends checked densely and
//! retried with smaller deviation when they collide).

use std::time::Instant;

use bomp_environments::CollisionEnv;
use bomp_robots::{AttachedCapsule, Robot};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::nearest::NodeIndex;
use super::{
    finish, path_length, time_and_check, BaselineDetails, BaselineError, BaselineResult,
    BaselineStatus, Checker, CollisionSettings, TimingSettings,
};
use bomp_planner::scene::{Pick, SplitMix64};

/// Settings of RRT*.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RrtSettings {
    /// Seed of the sampler and the shortcutting (default: 0).
    pub seed: u64,
    /// Wall-clock budget of the tree growth, s (default: 1.0, the paper's MPT-1; 10 for
    /// MPT-10).
    pub time_budget: f64,
    /// Iteration cap of the tree growth (default: 1 000 000).
    pub max_iterations: usize,
    /// Largest extension towards a sample, rad (joint-space Euclidean) (default: 1.0).
    pub range: f64,
    /// Probability of sampling the goal (default: 0.05).
    pub goal_bias: f64,
    /// Largest joint motion between checked configurations of an edge, rad (max norm)
    /// (default: 0.01).
    pub edge_resolution: f64,
    /// Shortcut attempts on the solution path (default: 100).
    pub shortcut_iterations: usize,
    /// Lower corner of the sampling box, rad (default: none, the robot's position limits).
    pub sample_min: Option<Vec<f64>>,
    /// Upper corner of the sampling box, rad (default: none, the robot's position limits).
    pub sample_max: Option<Vec<f64>>,
    /// Validate the near-set edges of an iteration in parallel (default: true; the result is
    /// the same either way).
    pub parallel: bool,
    /// Capsule inflation and acceptance tolerance (default: the planner's 1 cm and 1 cm).
    pub collision: CollisionSettings,
    /// Time parameterization and the dense check of the result (default: TOTG).
    pub timing: TimingSettings,
}

impl Default for RrtSettings {
    fn default() -> Self {
        Self {
            seed: 0,
            time_budget: 1.0,
            max_iterations: 1_000_000,
            range: 1.0,
            goal_bias: 0.05,
            edge_resolution: 0.01,
            shortcut_iterations: 100,
            sample_min: None,
            sample_max: None,
            parallel: true,
            collision: CollisionSettings::default(),
            timing: TimingSettings::default(),
        }
    }
}

impl RrtSettings {
    /// Checks every field (the sampling box against the robot in [`rrt_star_between`]).
    pub fn validate(&self) -> Result<(), BaselineError> {
        use super::positive;
        positive("rrt.time_budget", self.time_budget)?;
        positive("rrt.range", self.range)?;
        if !(self.goal_bias.is_finite() && (0.0..=1.0).contains(&self.goal_bias)) {
            return Err(BaselineError::invalid(
                "rrt.goal_bias",
                format!("is {}; give a probability in [0, 1]", self.goal_bias),
            ));
        }
        positive("rrt.edge_resolution", self.edge_resolution)?;
        self.collision.validate()?;
        self.timing.validate()
    }
}

/// What RRT* did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RrtDetails {
    /// The seed used.
    pub seed: u64,
    /// Iterations of the tree growth.
    pub iterations: usize,
    /// Nodes in the tree (the start included).
    pub nodes: usize,
    /// Near nodes moved under a new node that reaches them more cheaply (RRT*'s rewiring).
    pub rewires: usize,
    /// Whether the time budget (not the iteration cap) ended the growth.
    pub stopped_by_time: bool,
    /// Iteration at which the goal was first connected.
    pub first_solution_iteration: Option<usize>,
    /// Time from the start of the call to the first solution, s.
    pub first_solution_s: Option<f64>,
    /// Joint-space length of the tree's start-to-goal path at the end, rad (the RRT* cost).
    pub tree_cost: Option<f64>,
    /// Joint-space length of the path after shortcutting, rad.
    pub path_length: Option<f64>,
    /// Time of the tree growth, s.
    pub planning_s: f64,
}

/// The tree: flat configurations, parents, costs-to-come, children, and a nearest-neighbour
/// index of the configurations.
struct Tree {
    dof: usize,
    q: Vec<f64>,
    parent: Vec<usize>,
    cost: Vec<f64>,
    children: Vec<Vec<usize>>,
    index: Box<dyn NodeIndex>,
}

const ROOT: usize = usize::MAX;

impl Tree {
    fn len(&self) -> usize {
        self.parent.len()
    }
    fn node(&self, i: usize) -> &[f64] {
        &self.q[i * self.dof..(i + 1) * self.dof]
    }
    fn push(&mut self, q: &[f64], parent: usize, cost: f64) -> usize {
        self.q.extend_from_slice(q);
        self.index.add(q);
        self.parent.push(parent);
        self.cost.push(cost);
        self.children.push(Vec::new());
        let index = self.len() - 1;
        if parent != ROOT {
            self.children[parent].push(index);
        }
        index
    }
    /// Moves `child` under `new_parent` with cost `new_cost`, lowering its subtree's costs.
    fn reparent(&mut self, child: usize, new_parent: usize, new_cost: f64) {
        let old = self.parent[child];
        if old != ROOT {
            self.children[old].retain(|&c| c != child);
        }
        self.parent[child] = new_parent;
        self.children[new_parent].push(child);
        let delta = self.cost[child] - new_cost;
        let mut stack = vec![child];
        while let Some(i) = stack.pop() {
            self.cost[i] -= delta;
            stack.extend(self.children[i].iter().copied());
        }
    }
    fn path_to(&self, mut i: usize) -> Vec<Vec<f64>> {
        let mut path = Vec::new();
        while i != ROOT {
            path.push(self.node(i).to_vec());
            i = self.parent[i];
        }
        path.reverse();
        path
    }
}

/// RRT* from `pick.start` to `pick.goal` carrying `pick.capsules` in `env` (normally
/// `&pick.env`); see [`rrt_star_between`].
pub fn rrt_star<R, E>(
    robot: &R,
    env: &E,
    pick: &Pick,
    settings: &RrtSettings,
) -> Result<BaselineResult, BaselineError>
where
    R: Robot + ?Sized,
    E: CollisionEnv + ?Sized,
{
    let mut settings = settings.clone();
    if settings.collision.self_pairs.is_none() {
        settings.collision.self_pairs = Some(pick.self_pairs.clone());
    }
    rrt_star_between(
        robot,
        env,
        &pick.start,
        &pick.goal,
        &pick.capsules,
        &pick.boxes,
        &settings,
    )
}

/// RRT* between two configurations with the given tip capsules; see the
/// [module documentation](self).
///
/// Errors only for bad input (settings, a start or goal of the wrong length, NaN, outside the
/// limits, a sampling box of the wrong size) or a failing robot model; every planning outcome is
/// a [`BaselineStatus`].
pub fn rrt_star_between<R, E>(
    robot: &R,
    env: &E,
    start: &[f64],
    goal: &[f64],
    capsules: &[AttachedCapsule],
    boxes: &[bomp_robots::AttachedBox],
    settings: &RrtSettings,
) -> Result<BaselineResult, BaselineError>
where
    R: Robot + ?Sized,
    E: CollisionEnv + ?Sized,
{
    let started = Instant::now();
    settings.validate()?;
    let limits = robot.limits();
    let n = robot.dof();
    super::check_configuration("start", start, limits)?;
    super::check_configuration("goal", goal, limits)?;
    if capsules.is_empty() && boxes.is_empty() {
        return Err(BaselineError::invalid(
            "capsules",
            "no tool or box shapes to check for collisions",
        ));
    }
    let lo = settings
        .sample_min
        .clone()
        .unwrap_or_else(|| limits.position_min.clone());
    let hi = settings
        .sample_max
        .clone()
        .unwrap_or_else(|| limits.position_max.clone());
    for (what, v) in [("rrt.sample_min", &lo), ("rrt.sample_max", &hi)] {
        if v.len() != n || v.iter().any(|x| !x.is_finite()) {
            return Err(BaselineError::invalid(
                what,
                format!("must have {n} finite entries (rad), got {v:?}"),
            ));
        }
    }
    if let Some(i) = (0..n).find(|&i| lo[i] > hi[i]) {
        return Err(BaselineError::invalid(
            "rrt.sample_min",
            format!("joint {i}: {} is above sample_max {}", lo[i], hi[i]),
        ));
    }

    let checker = Checker::new(
        robot,
        env,
        capsules,
        boxes,
        &settings.collision,
        Some(start),
    )?;
    let mut details = RrtDetails {
        seed: settings.seed,
        ..RrtDetails::default()
    };
    let mut result = BaselineResult {
        baseline: "rrt*",
        status: BaselineStatus::Solved,
        path: Vec::new(),
        trajectory: None,
        compute_s: 0.0,
        execution_s: None,
        max_jerk: None,
        min_clearance: None,
        max_deviation_used: None,
        details: BaselineDetails::Rrt(RrtDetails::default()),
    };
    let d_start = checker.raw_distance(start, checker.report_horizon)?;
    let d_goal = checker.raw_distance(goal, checker.report_horizon)?;
    let early = if !checker.start_free(start, settings.collision.max_start_penetration)? {
        Some(BaselineStatus::StartInCollision { clearance: d_start })
    } else if !checker.is_free(goal)? {
        Some(BaselineStatus::GoalInCollision { clearance: d_goal })
    } else {
        None
    };
    if let Some(status) = early {
        result.status = status;
        result.details = BaselineDetails::Rrt(details);
        result.compute_s = started.elapsed().as_secs_f64();
        return Ok(result);
    }

    // --- tree growth ---
    let mut rng = SplitMix64(settings.seed ^ 0x5252_542A_5345_4544);
    let degenerate = (0..n).any(|i| hi[i] - lo[i] <= 0.0);
    let mut tree = Tree {
        dof: n,
        q: Vec::new(),
        parent: Vec::new(),
        cost: Vec::new(),
        children: Vec::new(),
        index: <dyn NodeIndex>::new(n, degenerate),
    };
    tree.push(start, ROOT, 0.0);
    let k_rrg = std::f64::consts::E * (1.0 + 1.0 / n as f64);
    let mut goal_node: Option<usize> = None;
    let mut dists: Vec<(f64, usize)> = Vec::new();
    let mut x = vec![0.0; n];
    let mut x_new = vec![0.0; n];
    let goal_equal = |q: &[f64]| super::max_norm(q, goal) <= 1e-12;
    for it in 0..settings.max_iterations {
        if started.elapsed().as_secs_f64() >= settings.time_budget {
            details.stopped_by_time = true;
            break;
        }
        details.iterations = it + 1;
        let goal_sample = rng.next_f64() < settings.goal_bias;
        if goal_sample {
            x.copy_from_slice(goal);
        } else {
            for i in 0..n {
                x[i] = lo[i] + (hi[i] - lo[i]) * rng.next_f64();
            }
        }
        let Some((d2, nearest)) = tree.index.nearest(&x) else {
            continue;
        };
        let d = d2.sqrt();
        if d <= 1e-12 {
            continue;
        }
        let reaches = d <= settings.range;
        if reaches {
            x_new.copy_from_slice(&x);
        } else {
            let f = settings.range / d;
            for i in 0..n {
                x_new[i] = tree.node(nearest)[i] + f * (x[i] - tree.node(nearest)[i]);
            }
        }
        let is_goal = reaches && goal_equal(&x_new);
        if is_goal && goal_node.is_some() {
            continue;
        }
        if !checker.is_free(&x_new)? {
            continue;
        }
        // the k nearest nodes of x_new, nearest first (ties by index)
        let k = ((k_rrg * (tree.len() as f64).ln()).ceil() as usize).clamp(1, tree.len());
        tree.index.k_nearest(&x_new, k, &mut dists);
        let near: Vec<(f64, usize)> = dists.iter().map(|&(d2, i)| (d2.sqrt(), i)).collect();
        let check = |tree: &Tree, m: usize| {
            checker.edge_free(tree.node(near[m].1), &x_new, settings.edge_resolution)
        };
        let mut free: Vec<Option<bool>> = vec![None; near.len()];
        // choose parent: candidates by the cost they would give (ties: nearer first), checked
        // in batches until one is free — the cheapest free one, as if every edge were checked
        let mut order: Vec<usize> = (0..near.len()).collect();
        order.sort_by(|&a, &b| {
            let (ca, cb) = (
                tree.cost[near[a].1] + near[a].0,
                tree.cost[near[b].1] + near[b].0,
            );
            ca.total_cmp(&cb).then(a.cmp(&b))
        });
        let batch = if settings.parallel {
            rayon::current_num_threads().max(1)
        } else {
            1
        };
        let mut best: Option<(f64, usize)> = None;
        for chunk in order.chunks(batch) {
            let ok: Vec<bool> = if settings.parallel && chunk.len() > 1 {
                chunk
                    .par_iter()
                    .map(|&m| check(&tree, m))
                    .collect::<Result<_, _>>()?
            } else {
                chunk
                    .iter()
                    .map(|&m| check(&tree, m))
                    .collect::<Result<_, _>>()?
            };
            for (&m, &f) in chunk.iter().zip(&ok) {
                free[m] = Some(f);
            }
            if let Some((&m, _)) = chunk.iter().zip(&ok).find(|(_, &f)| f) {
                best = Some((tree.cost[near[m].1] + near[m].0, near[m].1));
                break;
            }
        }
        let Some((cost_new, parent)) = best else {
            continue;
        };
        let new = tree.push(&x_new, parent, cost_new);
        // rewire: only the near nodes the new one would reach more cheaply need their edge
        // (costs only fall while rewiring, so no other node can become a candidate)
        let improves = |tree: &Tree, m: usize| {
            near[m].1 != parent && cost_new + near[m].0 < tree.cost[near[m].1] - 1e-12
        };
        let unknown: Vec<usize> = (0..near.len())
            .filter(|&m| free[m].is_none() && improves(&tree, m))
            .collect();
        let ok: Vec<bool> = if settings.parallel {
            unknown
                .par_iter()
                .map(|&m| check(&tree, m))
                .collect::<Result<_, _>>()?
        } else {
            unknown
                .iter()
                .map(|&m| check(&tree, m))
                .collect::<Result<_, _>>()?
        };
        for (&m, f) in unknown.iter().zip(ok) {
            free[m] = Some(f);
        }
        for m in 0..near.len() {
            if free[m] == Some(true) && improves(&tree, m) {
                tree.reparent(near[m].1, new, cost_new + near[m].0);
                details.rewires += 1;
            }
        }
        if is_goal {
            goal_node = Some(new);
            details.first_solution_iteration = Some(it + 1);
            details.first_solution_s = Some(started.elapsed().as_secs_f64());
        }
    }
    details.nodes = tree.len();
    details.planning_s = started.elapsed().as_secs_f64();
    let Some(g) = goal_node else {
        result.status = BaselineStatus::NoPathFound {
            iterations: details.iterations,
            nodes: details.nodes,
            elapsed_s: details.planning_s,
        };
        result.details = BaselineDetails::Rrt(details);
        result.compute_s = started.elapsed().as_secs_f64();
        return Ok(result);
    };
    details.tree_cost = Some(tree.cost[g]);
    let mut path = tree.path_to(g);

    // --- shortcutting ---
    let mut rng = SplitMix64(settings.seed ^ 0x5348_4F52_5443_5554);
    for _ in 0..settings.shortcut_iterations {
        if path.len() < 3 {
            break;
        }
        let m = path.len();
        let i = (rng.next_u64() % (m as u64 - 2)) as usize;
        let j = i + 2 + (rng.next_u64() % (m - i - 2) as u64) as usize;
        if checker.edge_free(&path[i], &path[j], settings.edge_resolution)? {
            path.drain(i + 1..j);
        }
    }
    details.path_length = Some(path_length(&path));
    result.path = path;

    // --- timing ---
    let timed = time_and_check(&result.path, limits, &settings.timing, &checker)?;
    result.details = BaselineDetails::Rrt(details);
    finish(&mut result, timed, &settings.timing, started);
    Ok(result)
}

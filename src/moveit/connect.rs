//! RRT-Connect (Kuffner & LaValle, 2000) in joint space, for seeds: two trees, one from the
//! start and one from the goal; each iteration extends one tree by a step towards a random
//! sample and then pulls the other tree greedily towards the new node, swapping their roles
//! every iteration. The path found is shortcut (random pairs of waypoints joined by a free
//! straight edge). Written here: a seed needs only a collision-free path, fast, and the
//! collision test is the problem's own (capsules against exact shapes, self pairs).
//!
//! Deterministic: the samples come from a seeded [`SplitMix64`] and the iteration cap, not a
//! time budget, bounds the work.

use super::MoveItProblem;
use crate::scene::SplitMix64;
use crate::BompError;

/// Settings of [`rrt_connect`].
#[derive(Clone, Debug, PartialEq)]
pub struct ConnectSettings {
    /// Iteration cap (default: 4000).
    pub max_iterations: usize,
    /// Largest step of an extension, rad (Euclidean in joint space; default: 0.4).
    pub range: f64,
    /// Largest joint motion between checked configurations of an edge, rad (max norm;
    /// default: 0.02).
    pub resolution: f64,
    /// Clearance every checked configuration keeps, m (default: 0.005; less near an endpoint
    /// that has less).
    pub margin: f64,
    /// Shortcut attempts (default: 100).
    pub shortcuts: usize,
    /// Seed (default: 0).
    pub seed: u64,
}

impl Default for ConnectSettings {
    fn default() -> Self {
        Self {
            max_iterations: 4000,
            range: 0.4,
            resolution: 0.02,
            margin: 0.005,
            shortcuts: 100,
            seed: 0,
        }
    }
}

struct Tree {
    nodes: Vec<Vec<f64>>,
    parent: Vec<usize>,
}

impl Tree {
    fn new(root: Vec<f64>) -> Self {
        Tree {
            nodes: vec![root],
            parent: vec![usize::MAX],
        }
    }
    fn nearest(&self, q: &[f64]) -> usize {
        let mut best = (0, f64::INFINITY);
        for (i, n) in self.nodes.iter().enumerate() {
            let d = dist2(n, q);
            if d < best.1 {
                best = (i, d);
            }
        }
        best.0
    }
    fn add(&mut self, q: Vec<f64>, parent: usize) -> usize {
        self.nodes.push(q);
        self.parent.push(parent);
        self.nodes.len() - 1
    }
    /// The nodes from the root to `i`.
    fn branch(&self, mut i: usize) -> Vec<Vec<f64>> {
        let mut out = Vec::new();
        while i != usize::MAX {
            out.push(self.nodes[i].clone());
            i = self.parent[i];
        }
        out.reverse();
        out
    }
}

fn dist2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

enum Step {
    Reached(usize),
    Advanced(usize),
    Trapped,
}

/// A collision-free path from `start` to `goal` (waypoints, rad), or `None` when the iteration
/// cap is reached first.
pub fn rrt_connect(
    p: &MoveItProblem,
    start: &[f64],
    goal: &[f64],
    settings: &ConnectSettings,
) -> Result<Option<Vec<Vec<f64>>>, BompError> {
    let n = start.len();
    let lim = bomp_robots::Robot::limits(&p.robot).clone();
    let floor = settings
        .margin
        .min(p.clearance(start)?)
        .min(p.clearance(goal)?)
        .max(0.0);
    let free = |q: &[f64]| -> Result<bool, BompError> { Ok(p.clearance(q)? >= floor) };
    let edge = |a: &[f64], b: &[f64]| -> Result<bool, BompError> {
        let span = a
            .iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        let k = (span / settings.resolution).ceil().max(1.0) as usize;
        let mut q = vec![0.0; n];
        for s in 1..=k {
            let t = s as f64 / k as f64;
            for i in 0..n {
                q[i] = a[i] + t * (b[i] - a[i]);
            }
            if !free(&q)? {
                return Ok(false);
            }
        }
        Ok(true)
    };
    // Sample around the start and the goal: within 1.5 rad of their span, inside the limits.
    let lo: Vec<f64> = (0..n)
        .map(|i| (start[i].min(goal[i]) - 1.5).max(lim.position_min[i]))
        .collect();
    let hi: Vec<f64> = (0..n)
        .map(|i| (start[i].max(goal[i]) + 1.5).min(lim.position_max[i]))
        .collect();
    let mut rng = SplitMix64(settings.seed ^ 0xc0_22ec7);
    let step_towards = |from: &[f64], to: &[f64]| -> Vec<f64> {
        let d = dist2(from, to).sqrt();
        if d <= settings.range {
            to.to_vec()
        } else {
            let f = settings.range / d;
            from.iter().zip(to).map(|(a, b)| a + f * (b - a)).collect()
        }
    };
    let extend = |t: &mut Tree, q: &[f64]| -> Result<Step, BompError> {
        let near = t.nearest(q);
        let new = step_towards(&t.nodes[near], q);
        if !edge(&t.nodes[near], &new)? {
            return Ok(Step::Trapped);
        }
        let reached = dist2(&new, q) < 1e-18;
        let i = t.add(new, near);
        Ok(if reached {
            Step::Reached(i)
        } else {
            Step::Advanced(i)
        })
    };
    let mut a = Tree::new(start.to_vec());
    let mut b = Tree::new(goal.to_vec());
    let mut a_is_start = true;
    if edge(start, goal)? {
        return Ok(Some(vec![start.to_vec(), goal.to_vec()]));
    }
    for _ in 0..settings.max_iterations {
        let sample: Vec<f64> = (0..n)
            .map(|i| lo[i] + (hi[i] - lo[i]) * rng.next_f64())
            .collect();
        if let Step::Reached(i) | Step::Advanced(i) = extend(&mut a, &sample)? {
            let target = a.nodes[i].clone();
            // Connect: pull the other tree towards the new node until it gets there or is stuck.
            loop {
                match extend(&mut b, &target)? {
                    Step::Reached(j) => {
                        let (mut pa, mut pb) = (a.branch(i), b.branch(j));
                        pb.pop();
                        pb.reverse();
                        pa.extend(pb);
                        if !a_is_start {
                            pa.reverse();
                        }
                        return Ok(Some(shortcut(pa, &edge, settings, &mut rng)?));
                    }
                    Step::Advanced(_) => continue,
                    Step::Trapped => break,
                }
            }
        }
        std::mem::swap(&mut a, &mut b);
        a_is_start = !a_is_start;
    }
    Ok(None)
}

/// Whether the straight edge between two configurations is free.
type EdgeTest<'a> = &'a dyn Fn(&[f64], &[f64]) -> Result<bool, BompError>;

fn shortcut(
    mut path: Vec<Vec<f64>>,
    edge: EdgeTest<'_>,
    settings: &ConnectSettings,
    rng: &mut SplitMix64,
) -> Result<Vec<Vec<f64>>, BompError> {
    for _ in 0..settings.shortcuts {
        if path.len() <= 2 {
            break;
        }
        let i = (rng.next_u64() % (path.len() as u64 - 2)) as usize;
        let j = i + 2 + (rng.next_u64() % (path.len() - i - 2) as u64) as usize;
        if j < path.len() && edge(&path[i], &path[j])? {
            path.drain(i + 1..j);
        }
    }
    Ok(path)
}

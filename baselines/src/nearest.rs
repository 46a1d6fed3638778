//! Nearest-neighbour queries over RRT*'s tree: a k-d tree (kiddo) for arms of 1 to 8 joints, a
//! linear scan otherwise.
//!
//! kiddo's trees are generic over a compile-time dimension, while a [`Robot`](bomp_robots::Robot)
//! reports its joint count at run time; [`NodeIndex::new`] picks the tree of the right dimension
//! behind one object-safe interface. Results are what a linear scan gives: squared Euclidean
//! joint-space distances (rad²), nearest first, ties broken by the lower node index, so the tree
//! RRT* grows does not depend on which index answered.
//!
//! The scan is also used when a joint's sampling range is a single value: every node then shares
//! that coordinate, and a bucketed k-d tree cannot split more than its bucket size of equal
//! values on one axis.

use kiddo::{KdTree, SquaredEuclidean};

/// Squared-distance queries over a growing set of configurations, indexed `0, 1, 2, …` in the
/// order they were added.
pub(crate) trait NodeIndex: Send + Sync {
    /// Adds configuration `q` as the next index.
    fn add(&mut self, q: &[f64]);
    /// The nearest configuration to `q`: `(squared distance, index)`, `None` when empty.
    fn nearest(&self, q: &[f64]) -> Option<(f64, usize)>;
    /// The `k` nearest configurations to `q` into `out`, nearest first (ties by index).
    fn k_nearest(&self, q: &[f64], k: usize, out: &mut Vec<(f64, usize)>);
}

impl dyn NodeIndex {
    /// The index for `dof` joints; `degenerate` (a joint whose samples are all equal) forces the
    /// linear scan.
    pub(crate) fn new(dof: usize, degenerate: bool) -> Box<dyn NodeIndex> {
        if degenerate {
            return Box::new(Scan::new(dof));
        }
        match dof {
            1 => Box::new(Kd::<1>::default()),
            2 => Box::new(Kd::<2>::default()),
            3 => Box::new(Kd::<3>::default()),
            4 => Box::new(Kd::<4>::default()),
            5 => Box::new(Kd::<5>::default()),
            6 => Box::new(Kd::<6>::default()),
            7 => Box::new(Kd::<7>::default()),
            8 => Box::new(Kd::<8>::default()),
            _ => Box::new(Scan::new(dof)),
        }
    }
}

fn by_distance_then_index(a: &(f64, usize), b: &(f64, usize)) -> std::cmp::Ordering {
    a.0.total_cmp(&b.0).then(a.1.cmp(&b.1))
}

/// A kiddo k-d tree of `K`-joint configurations.
struct Kd<const K: usize> {
    tree: KdTree<f64, K>,
    len: usize,
}

impl<const K: usize> Default for Kd<K> {
    fn default() -> Self {
        Self {
            tree: KdTree::new(),
            len: 0,
        }
    }
}

impl<const K: usize> Kd<K> {
    fn point(q: &[f64]) -> [f64; K] {
        let mut p = [0.0; K];
        p.copy_from_slice(&q[..K]);
        p
    }
}

impl<const K: usize> NodeIndex for Kd<K> {
    fn add(&mut self, q: &[f64]) {
        self.tree.add(&Self::point(q), self.len as u64);
        self.len += 1;
    }

    fn nearest(&self, q: &[f64]) -> Option<(f64, usize)> {
        if self.len == 0 {
            return None;
        }
        // Ask for two so that an exact tie resolves to the lower index, as the scan does.
        let p = Self::point(q);
        let found = self.tree.nearest_n::<SquaredEuclidean>(&p, 2);
        found
            .iter()
            .map(|n| (n.distance, n.item as usize))
            .min_by(by_distance_then_index)
    }

    fn k_nearest(&self, q: &[f64], k: usize, out: &mut Vec<(f64, usize)>) {
        out.clear();
        if k == 0 || self.len == 0 {
            return;
        }
        let p = Self::point(q);
        out.extend(
            self.tree
                .nearest_n::<SquaredEuclidean>(&p, k.min(self.len))
                .iter()
                .map(|n| (n.distance, n.item as usize)),
        );
        out.sort_by(by_distance_then_index);
    }
}

/// Every configuration, scanned.
struct Scan {
    dof: usize,
    q: Vec<f64>,
}

impl Scan {
    fn new(dof: usize) -> Self {
        Self { dof, q: Vec::new() }
    }

    fn distances<'a>(&'a self, x: &'a [f64]) -> impl Iterator<Item = (f64, usize)> + 'a {
        self.q
            .chunks_exact(self.dof)
            .enumerate()
            .map(move |(i, node)| {
                let d: f64 = node.iter().zip(x).map(|(a, b)| (a - b) * (a - b)).sum();
                (d, i)
            })
    }
}

impl NodeIndex for Scan {
    fn add(&mut self, q: &[f64]) {
        self.q.extend_from_slice(&q[..self.dof]);
    }

    fn nearest(&self, q: &[f64]) -> Option<(f64, usize)> {
        self.distances(q).min_by(by_distance_then_index)
    }

    fn k_nearest(&self, q: &[f64], k: usize, out: &mut Vec<(f64, usize)>) {
        out.clear();
        out.extend(self.distances(q));
        if k == 0 {
            out.clear();
            return;
        }
        if k < out.len() {
            out.select_nth_unstable_by(k - 1, by_distance_then_index);
            out.truncate(k);
        }
        out.sort_by(by_distance_then_index);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bomp_planner::scene::SplitMix64;

    /// The k-d tree answers exactly what the scan answers, for every dimension it covers.
    #[test]
    fn kd_tree_matches_the_scan() {
        for dof in 1..=8 {
            let mut rng = SplitMix64(dof as u64);
            let mut kd = <dyn NodeIndex>::new(dof, false);
            let mut scan = <dyn NodeIndex>::new(dof, true);
            assert_eq!(kd.nearest(&vec![0.0; dof]), None);
            let (mut a, mut b) = (Vec::new(), Vec::new());
            for n in 0..600 {
                let q: Vec<f64> = (0..dof).map(|_| rng.uniform(-3.0, 3.0)).collect();
                kd.add(&q);
                scan.add(&q);
                let x: Vec<f64> = (0..dof).map(|_| rng.uniform(-3.0, 3.0)).collect();
                assert_eq!(kd.nearest(&x), scan.nearest(&x), "dof {dof}, {n} nodes");
                let k = 1 + rng.below(40);
                kd.k_nearest(&x, k, &mut a);
                scan.k_nearest(&x, k, &mut b);
                assert_eq!(a.len(), k.min(n + 1));
                let ia: Vec<usize> = a.iter().map(|p| p.1).collect();
                let ib: Vec<usize> = b.iter().map(|p| p.1).collect();
                assert_eq!(ia, ib, "dof {dof}, {n} nodes, k {k}");
                for (p, r) in a.iter().zip(&b) {
                    assert!((p.0 - r.0).abs() <= 1e-12 * (1.0 + r.0));
                }
            }
        }
    }

    #[test]
    fn scan_breaks_ties_by_index() {
        let mut scan = <dyn NodeIndex>::new(2, true);
        for q in [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]] {
            scan.add(&q);
        }
        assert_eq!(scan.nearest(&[0.0, 0.0]), Some((1.0, 0)));
        let mut out = Vec::new();
        scan.k_nearest(&[0.0, 0.0], 2, &mut out);
        assert_eq!(out, vec![(1.0, 0), (1.0, 1)]);
    }
}

//! Which pairs of the robot's links are checked against each other (self-collision).
//!
//! MoveIt's rule, computed here or read from an SRDF: a pair of links is **not** checked when
//! the links are adjacent (one is the other's parent in the chain, counting links fixed to
//! another as that link), when an SRDF disables it (`<disable_collisions link1= link2= />`), or
//! when sampling `N` random configurations finds it never in contact (it cannot collide) or
//! always in contact (it touches by design). Every other pair is checked: the planner keeps
//! their capsules apart, `verify` checks them.

use std::collections::BTreeMap;

use nalgebra::Isometry3;
use parry3d_f64::shape::Capsule;

use crate::{AttachedCapsule, Robot, RobotError};

/// Why a pair of links is not checked.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum SkipReason {
    /// One link is the other's neighbour in the chain.
    Adjacent,
    /// The SRDF disables it.
    Srdf,
    /// Never in contact over the samples.
    Never,
    /// In contact in every sample.
    Always,
}

/// The link pairs of a robot, checked or skipped with the reason.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SelfCollisionPairs {
    /// Link-index pairs `(a, b)`, `a < b`, that are checked.
    pub checked: Vec<(usize, usize)>,
    /// Link-index pairs not checked, with why.
    pub skipped: BTreeMap<(usize, usize), SkipReason>,
}

impl SelfCollisionPairs {
    /// Whether links `a` and `b` are checked against each other.
    pub fn is_checked(&self, a: usize, b: usize) -> bool {
        let key = (a.min(b), a.max(b));
        self.checked.binary_search(&key).is_ok()
    }
}

/// The `<disable_collisions link1= link2= />` pairs of an SRDF document, by link name. A
/// malformed document is an error naming the line.
pub fn srdf_disabled_pairs(text: &str) -> Result<Vec<(String, String)>, RobotError> {
    let doc = roxmltree::Document::parse(text).map_err(|e| RobotError::Config {
        message: format!("the SRDF is not well-formed XML: {e}"),
    })?;
    let mut out = Vec::new();
    for node in doc
        .descendants()
        .filter(|n| n.has_tag_name("disable_collisions"))
    {
        let pos = doc.text_pos_at(node.range().start);
        let get = |k: &str| {
            node.attribute(k).ok_or_else(|| RobotError::Config {
                message: format!(
                    "SRDF line {}: <disable_collisions> has no {k} attribute",
                    pos.row
                ),
            })
        };
        out.push((get("link1")?.to_string(), get("link2")?.to_string()));
    }
    Ok(out)
}

/// Which link pairs among the links that carry a capsule in `capsules` are checked: adjacent
/// links (consecutive in the chain; a link rigidly fixed to its parent — found by comparing
/// its relative pose over random configurations — counts as its parent), `srdf` pairs (by
/// name) and pairs never or always in contact over `samples` random configurations (seeded by
/// `seed`, uniform within the position limits, ±π for unlimited joints) are skipped.
/// `inflation` (m) is the clearance the planner keeps (half of it is added to each radius).
pub fn self_collision_pairs(
    robot: &dyn Robot,
    capsules: &[AttachedCapsule],
    srdf: &[(String, String)],
    samples: usize,
    seed: u64,
    inflation: f64,
) -> Result<SelfCollisionPairs, RobotError> {
    let names = robot.link_names();
    let nl = names.len();
    let index = |n: &str| names.iter().position(|l| l == n);
    let mut skipped = BTreeMap::new();
    for (a, b) in srdf {
        // An SRDF names links of the whole robot; those outside the chain do not matter here.
        if let (Some(i), Some(j)) = (index(a), index(b)) {
            skipped.insert((i.min(j), i.max(j)), SkipReason::Srdf);
        }
    }
    let limits = robot.limits();
    let mut rng = bomp_rng::SplitMix64(seed);
    let mut q = vec![0.0; robot.dof()];
    let mut draw = |q: &mut [f64]| {
        for (i, x) in q.iter_mut().enumerate() {
            let (lo, hi) = (limits.position_min[i], limits.position_max[i]);
            let (lo, hi) = if lo.is_finite() && hi.is_finite() {
                (lo, hi)
            } else {
                (-std::f64::consts::PI, std::f64::consts::PI)
            };
            *x = rng.uniform(lo, hi);
        }
    };
    // A link is fixed to its parent when their relative pose is the same in a few random
    // configurations; it is then the parent for adjacency.
    let mut poses = vec![Isometry3::identity(); nl];
    let mut relative: Vec<Vec<Isometry3<f64>>> = Vec::new();
    for _ in 0..3 {
        draw(&mut q);
        robot.link_poses(&q, &mut poses)?;
        relative.push((1..nl).map(|i| poses[i - 1].inverse() * poses[i]).collect());
    }
    let fixed: Vec<bool> = std::iter::once(false)
        .chain((0..nl - 1).map(|i| {
            relative.iter().all(|r| {
                let d = r[i].inverse() * relative[0][i];
                d.translation.vector.norm() < 1e-9 && d.rotation.angle() < 1e-9
            })
        }))
        .collect();
    let rigid = |mut i: usize| {
        while i > 0 && fixed[i] {
            i -= 1;
        }
        i
    };
    let mut links: Vec<usize> = capsules.iter().map(|c| c.link.index(robot)).collect();
    links.sort_unstable();
    links.dedup();
    if let Some(&l) = links.iter().find(|&&l| l >= nl) {
        return Err(RobotError::LinkIndex {
            index: l,
            count: nl,
        });
    }
    let mut candidates = Vec::new();
    for (x, &a) in links.iter().enumerate() {
        for &b in &links[x + 1..] {
            let (ra, rb) = (rigid(a), rigid(b));
            if ra == rb || ra + 1 == rb || rb + 1 == ra {
                skipped.entry((a, b)).or_insert(SkipReason::Adjacent);
            } else if !skipped.contains_key(&(a, b)) {
                candidates.push((a, b));
            }
        }
    }
    // Sample: for each candidate pair, was it ever / always in contact?
    let mut ever = vec![false; candidates.len()];
    let mut always = vec![true; candidates.len()];
    let mut world: Vec<(usize, Capsule)> = Vec::with_capacity(capsules.len());
    for _ in 0..samples {
        draw(&mut q);
        robot.link_poses(&q, &mut poses)?;
        world.clear();
        world.extend(capsules.iter().map(|c| {
            let l = c.link.index(robot);
            // Half the inflation on each: the pair's clearance counts it once.
            (l, c.to_world(&poses[l], 0.5 * inflation))
        }));
        for (k, &(a, b)) in candidates.iter().enumerate() {
            let d = world
                .iter()
                .filter(|(l, _)| *l == a)
                .flat_map(|(_, ca)| {
                    world
                        .iter()
                        .filter(|(l, _)| *l == b)
                        .map(move |(_, cb)| capsule_distance(ca, cb))
                })
                .fold(f64::INFINITY, f64::min);
            if d < 0.0 {
                ever[k] = true;
            } else {
                always[k] = false;
            }
        }
    }
    let mut checked = Vec::new();
    for (k, pair) in candidates.into_iter().enumerate() {
        if samples > 0 && !ever[k] {
            skipped.insert(pair, SkipReason::Never);
        } else if samples > 0 && always[k] {
            skipped.insert(pair, SkipReason::Always);
        } else {
            checked.push(pair);
        }
    }
    checked.sort_unstable();
    Ok(SelfCollisionPairs { checked, skipped })
}

/// Signed distance between two capsules (m; negative: penetration depth).
pub fn capsule_distance(a: &Capsule, b: &Capsule) -> f64 {
    let (p, q) = segment_closest(&a.segment.a, &a.segment.b, &b.segment.a, &b.segment.b);
    (p - q).norm() - a.radius - b.radius
}

/// The closest points of segments `[p0, p1]` and `[q0, q1]`.
pub fn segment_closest(
    p0: &nalgebra::Point3<f64>,
    p1: &nalgebra::Point3<f64>,
    q0: &nalgebra::Point3<f64>,
    q1: &nalgebra::Point3<f64>,
) -> (nalgebra::Point3<f64>, nalgebra::Point3<f64>) {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.norm_squared(), d2.norm_squared(), d2.dot(&r));
    let eps = 1e-18;
    let (s, t) = if a <= eps && e <= eps {
        (0.0, 0.0)
    } else if a <= eps {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if e <= eps {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let mut s = if denom > eps {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    (p0 + d1 * s, q0 + d2 * t)
}

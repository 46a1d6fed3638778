//! The exact verification model: the grasped box as an exact cuboid and the tool as capsules,
//! against the exact boxes of a scene and the bin's floor and walls (parry).
//!
//! The planner's capsule height map over-approximates (capsules around boxes and columns) and
//! carving removes real obstacles near the grasped box, so a plan that is clear in the planner's
//! model is not proven clear of the real boxes. `bomp verify` samples the trajectory densely and
//! calls [`ExactBoxScene::check`] with the tool capsules and the grasped box's cuboid at each
//! sample, excluding the grasped box itself from the obstacles.
//!
//! Signed distances are parry's: `query::closest_points` when separated (exact for cuboid pairs,
//! GJK to ~1e-7 relative for capsule–cuboid), `query::contact` (EPA) for the depth when they
//! overlap. Touching contact (the grasped box resting on its neighbours at t = 0) gives ≈ 0.

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy, TraversalAction};
use parry3d_f64::query::{self, ClosestPoints};
use parry3d_f64::shape::{Capsule, Cuboid, Shape};

use crate::error::EnvError;
use crate::mesh::aabb_gap;
use crate::scene::{validate_boxes, Bin, BoxObject};

/// An obstacle of an [`ExactBoxScene`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExactObstacle {
    /// `boxes[i]` of the scene.
    Box(usize),
    /// The bin's floor slab.
    BinFloor,
    /// A bin wall: 0 = −x, 1 = +x, 2 = −y, 3 = +y.
    BinWall(usize),
}

/// A shape to verify: a world-frame capsule (tool) or an oriented cuboid (the grasped box).
#[derive(Clone, Copy, Debug)]
pub enum VerifyShape {
    /// A capsule in world coordinates.
    Capsule(Capsule),
    /// A cuboid with half extents (m) at a world pose.
    Cuboid {
        /// World-from-cuboid pose.
        pose: Isometry3<f64>,
        /// Half edge lengths (m).
        half_extents: Vector3<f64>,
    },
}

/// The closest pair found by [`ExactBoxScene::closest`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExactProximity {
    /// Signed distance (m); negative = penetration depth.
    pub distance: f64,
    /// Index of the query shape.
    pub query: usize,
    /// The obstacle.
    pub obstacle: ExactObstacle,
    /// Witness on the query shape's surface (world).
    pub point_query: Point3<f64>,
    /// Witness on the obstacle's surface (world).
    pub point_obstacle: Point3<f64>,
}

/// Exact boxes (and optionally the bin) as parry cuboids in a BVH.
#[derive(Clone)]
pub struct ExactBoxScene {
    shapes: Vec<(Isometry3<f64>, Cuboid, ExactObstacle)>,
    bvh: Bvh,
}

impl std::fmt::Debug for ExactBoxScene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExactBoxScene")
            .field("obstacles", &self.shapes.len())
            .finish()
    }
}

impl ExactBoxScene {
    /// The boxes (obstacle `Box(i)` = `boxes[i]`) plus, when given, the bin floor and walls.
    pub fn new(boxes: &[BoxObject], bin: Option<&Bin>) -> Result<Self, EnvError> {
        validate_boxes(boxes)?;
        let mut shapes: Vec<(Isometry3<f64>, Cuboid, ExactObstacle)> = boxes
            .iter()
            .enumerate()
            .map(|(i, b)| (b.pose(), b.cuboid(), ExactObstacle::Box(i)))
            .collect();
        if let Some(bin) = bin {
            bin.validate()?;
            for (k, (pose, cub)) in bin.cuboids().into_iter().enumerate() {
                let tag = if k == 0 {
                    ExactObstacle::BinFloor
                } else {
                    ExactObstacle::BinWall(k - 1)
                };
                shapes.push((pose, cub, tag));
            }
        }
        let aabbs: Vec<Aabb> = shapes.iter().map(|(p, s, _)| s.compute_aabb(p)).collect();
        let bvh = Bvh::from_leaves(BvhBuildStrategy::Binned, &aabbs);
        Ok(ExactBoxScene { shapes, bvh })
    }

    /// Number of obstacles (boxes + 5 bin parts when a bin was given).
    pub fn len(&self) -> usize {
        self.shapes.len()
    }

    /// Whether the scene has no obstacle.
    pub fn is_empty(&self) -> bool {
        self.shapes.is_empty()
    }

    /// Calls `hit` for every (query shape, obstacle) pair with signed distance `< bound`, skipping
    /// `Box(exclude_box)`; `bound` may shrink during the traversal (the closest-pair search).
    fn visit_pairs(
        &self,
        queries: &[VerifyShape],
        exclude_box: Option<usize>,
        bound: &std::cell::Cell<f64>,
        mut hit: impl FnMut(ExactProximity),
    ) {
        for (qi, q) in queries.iter().enumerate() {
            let (pose_q, shape_q): (Isometry3<f64>, Box<dyn Shape>) = match q {
                VerifyShape::Capsule(c) => (Isometry3::identity(), Box::new(*c)),
                VerifyShape::Cuboid { pose, half_extents } => {
                    (*pose, Box::new(Cuboid::new(*half_extents)))
                }
            };
            let qbox = shape_q.compute_aabb(&pose_q);
            self.bvh.traverse(|node| {
                let gap = aabb_gap(&node.aabb(), &qbox);
                if gap > 0.0 && gap >= bound.get() {
                    return TraversalAction::Prune;
                }
                if let Some(leaf) = node.leaf_data() {
                    let Some((pose_o, cub, tag)) = self.shapes.get(leaf as usize) else {
                        return TraversalAction::Continue;
                    };
                    if let (Some(ex), ExactObstacle::Box(i)) = (exclude_box, tag) {
                        if ex == *i {
                            return TraversalAction::Continue;
                        }
                    }
                    if let Some((d, p1, p2)) =
                        signed_distance(&pose_q, shape_q.as_ref(), pose_o, cub, bound.get())
                    {
                        hit(ExactProximity {
                            distance: d,
                            query: qi,
                            obstacle: *tag,
                            point_query: p1,
                            point_obstacle: p2,
                        });
                    }
                }
                TraversalAction::Continue
            });
        }
    }

    /// The closest (query shape, obstacle) pair with signed distance `< max_distance`, skipping
    /// `Box(exclude_box)`; `None` when nothing is that close. Non-finite shapes are reported as
    /// an error-free `None` only if nothing else is close: validate inputs upstream.
    pub fn closest(
        &self,
        queries: &[VerifyShape],
        exclude_box: Option<usize>,
        max_distance: f64,
    ) -> Option<ExactProximity> {
        let bound = std::cell::Cell::new(max_distance);
        let mut best: Option<ExactProximity> = None;
        self.visit_pairs(queries, exclude_box, &bound, |p| {
            if p.distance < bound.get() {
                bound.set(p.distance);
                best = Some(p);
            }
        });
        best
    }

    /// **Every** (query shape, obstacle) pair with signed distance `< max_distance`, skipping
    /// `Box(exclude_box)`, appended to `out` (cleared first) by query then obstacle order of
    /// the BVH traversal — the pairs a contact-by-contact check needs.
    pub fn contacts(
        &self,
        queries: &[VerifyShape],
        exclude_box: Option<usize>,
        max_distance: f64,
        out: &mut Vec<ExactProximity>,
    ) {
        out.clear();
        let bound = std::cell::Cell::new(max_distance);
        self.visit_pairs(queries, exclude_box, &bound, |p| out.push(p));
    }

    /// The minimum signed distance (m) between any query shape and any obstacle except
    /// `Box(exclude_box)`; `+∞` when there is no obstacle.
    pub fn min_signed_distance(&self, queries: &[VerifyShape], exclude_box: Option<usize>) -> f64 {
        self.closest(queries, exclude_box, f64::INFINITY)
            .map_or(f64::INFINITY, |p| p.distance)
    }

    /// Verification at one time sample: the minimum signed distance (m) of the tool capsules
    /// (world frame) and, when given, the grasped box's cuboid `(pose_world_box, half_extents)`
    /// against the scene, excluding `Box(exclude_box)` (the grasped box's own index). `+∞` when
    /// there is no obstacle.
    pub fn check(
        &self,
        tool_capsules: &[Capsule],
        grasped_box: Option<(&Isometry3<f64>, &Vector3<f64>)>,
        exclude_box: Option<usize>,
    ) -> f64 {
        let mut best = f64::INFINITY;
        for c in tool_capsules {
            best = best.min(self.min_signed_distance(&[VerifyShape::Capsule(*c)], exclude_box));
        }
        if let Some((pose, half)) = grasped_box {
            best = best.min(self.min_signed_distance(
                &[VerifyShape::Cuboid {
                    pose: *pose,
                    half_extents: *half,
                }],
                exclude_box,
            ));
        }
        best
    }
}

/// Signed distance between two shapes if below `limit`: `(distance, point1, point2)` (world).
fn signed_distance(
    pos1: &Isometry3<f64>,
    s1: &dyn Shape,
    pos2: &Isometry3<f64>,
    s2: &dyn Shape,
    limit: f64,
) -> Option<(f64, Point3<f64>, Point3<f64>)> {
    let margin = if limit.is_finite() {
        limit.max(0.0)
    } else {
        f64::MAX
    };
    match query::closest_points(pos1, s1, pos2, s2, margin).ok()? {
        ClosestPoints::WithinMargin(p1, p2) => {
            let d = (p1 - p2).norm();
            (d < limit).then_some((d, p1, p2))
        }
        ClosestPoints::Intersecting => {
            let c = query::contact(pos1, s1, pos2, s2, 0.0).ok()??;
            let d = c.dist.min(0.0);
            (d < limit).then_some((d, c.point1, c.point2))
        }
        ClosestPoints::Disjoint => None,
    }
}

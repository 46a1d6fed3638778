//! A planning problem: start and goal configurations and the capsules carried by the tip link.

use bomp_environments::HeightMap;
use bomp_robots::{AttachedBox, AttachedCapsule, GraspedBox, Robot};
use serde::{Deserialize, Serialize};

use crate::PlanError;

/// Where and how the box was grasped (recorded in the trajectory file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraspRecord {
    /// Index of the grasped box in the scene's box list, when known.
    pub box_index: Option<usize>,
    /// Suction point, world frame at t = 0, m.
    pub suction_point: [f64; 3],
    /// Outward normal of the grasped face, world frame at t = 0 (unit).
    pub normal: [f64; 3],
}

/// One pick motion to plan: from `start` (the grasp configuration) to `goal` (the drop-off),
/// carrying `capsules` (tool and grasped box, in the tip-link frame).
#[derive(Clone, Debug)]
pub struct PlanningProblem {
    start: Vec<f64>,
    goal: Vec<f64>,
    capsules: Vec<AttachedCapsule>,
    boxes: Vec<AttachedBox>,
    grasp: Option<GraspRecord>,
    heightmap: Option<HeightMap>,
    grasped: Option<GraspedBox>,
    self_pairs: Option<bomp_robots::SelfCollisionPairs>,
}

impl PlanningProblem {
    /// A validated problem: `start` and `goal` have `robot.dof()` finite entries inside the
    /// position limits, and every capsule is finite with a positive radius.
    pub fn new(
        robot: &dyn Robot,
        start: Vec<f64>,
        goal: Vec<f64>,
        capsules: Vec<AttachedCapsule>,
    ) -> Result<Self, PlanError> {
        let lim = robot.limits();
        for (what, q) in [("start", &start), ("goal", &goal)] {
            bomp_robots::check_q(q, robot.dof()).map_err(|e| PlanError::Invalid {
                what: what.into(),
                message: e.to_string(),
            })?;
            if !lim.contains(q, 1e-9) {
                return Err(PlanError::Invalid {
                    what: what.into(),
                    message: format!("configuration {q:?} lies outside the joint position limits"),
                });
            }
        }
        if capsules.is_empty() {
            return Err(PlanError::Invalid {
                what: "capsules".into(),
                message: "no tool or box capsules to check for collisions".into(),
            });
        }
        for (i, c) in capsules.iter().enumerate() {
            let s = &c.capsule.segment;
            let finite =
                s.a.coords
                    .iter()
                    .chain(s.b.coords.iter())
                    .all(|x| x.is_finite());
            if !(finite && c.capsule.radius.is_finite() && c.capsule.radius > 0.0) {
                return Err(PlanError::Invalid {
                    what: format!("capsules[{i}]"),
                    message: "endpoints must be finite and the radius > 0".into(),
                });
            }
        }
        Ok(Self {
            start,
            goal,
            capsules,
            boxes: Vec::new(),
            grasp: None,
            heightmap: None,
            grasped: None,
            self_pairs: None,
        })
    }

    /// Adds oriented boxes fixed to links (the grasped box as its real cuboid). Errors name the
    /// box with a non-finite or negative size, pose or radius.
    pub fn with_boxes(mut self, boxes: Vec<AttachedBox>) -> Result<Self, PlanError> {
        for (i, b) in boxes.iter().enumerate() {
            b.validate().map_err(|e| PlanError::Invalid {
                what: format!("boxes[{i}]"),
                message: e.to_string(),
            })?;
        }
        self.boxes = boxes;
        Ok(self)
    }

    /// Attaches the grasp record written into the trajectory file.
    pub fn with_grasp(mut self, grasp: GraspRecord) -> Self {
        self.grasp = Some(grasp);
        self
    }

    /// Attaches the scene's height map *before* carving: what a learned warm start sees of the
    /// bin (the planner's collision model is built from the carved one).
    pub fn with_heightmap(mut self, heightmap: HeightMap) -> Self {
        self.heightmap = Some(heightmap);
        self
    }

    /// Attaches the grasped box (size and pose in the tip frame), for warm starters; the
    /// collision model uses [`PlanningProblem::boxes`] and [`PlanningProblem::capsules`].
    pub fn with_grasped_box(mut self, grasped: GraspedBox) -> Result<Self, PlanError> {
        grasped.validate().map_err(|e| PlanError::Invalid {
            what: "grasped box".into(),
            message: e.to_string(),
        })?;
        self.grasped = Some(grasped);
        Ok(self)
    }

    /// The height map before carving, if attached.
    pub fn heightmap(&self) -> Option<&HeightMap> {
        self.heightmap.as_ref()
    }
    /// The grasped box, if attached.
    pub fn grasped_box(&self) -> Option<&GraspedBox> {
        self.grasped.as_ref()
    }

    /// Start configuration, rad.
    pub fn start(&self) -> &[f64] {
        &self.start
    }
    /// Goal configuration, rad.
    pub fn goal(&self) -> &[f64] {
        &self.goal
    }
    /// Capsules fixed to the tip link.
    pub fn capsules(&self) -> &[AttachedCapsule] {
        &self.capsules
    }
    /// Oriented boxes fixed to links.
    pub fn boxes(&self) -> &[AttachedBox] {
        &self.boxes
    }
    /// The grasp record, if any.
    pub fn grasp(&self) -> Option<&GraspRecord> {
        self.grasp.as_ref()
    }
    /// The link pairs checked for self-collision, if attached.
    pub fn self_pairs(&self) -> Option<&bomp_robots::SelfCollisionPairs> {
        self.self_pairs.as_ref()
    }
    /// Attaches the link pairs checked for self-collision (the workcell's
    /// [`self_pairs`](crate::LoadedWorkcell::self_pairs)): the planner keeps the capsules of
    /// every checked pair of links apart.
    pub fn with_self_pairs(mut self, pairs: bomp_robots::SelfCollisionPairs) -> Self {
        self.self_pairs = Some(pairs);
        self
    }
}

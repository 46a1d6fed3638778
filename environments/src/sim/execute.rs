//! Simulated execution of a pick: the grasped box and the tool move kinematically along the
//! planned motion while every other box stays dynamic, and every touch of something the plan
//! should have avoided is recorded (see [`BinSimulation::execute_pick`]).
//!
//! # What counts as a contact
//!
//! Rapier computes contact points between the carried shapes (the grasped box, the tool's
//! capsules) and every other collider: the boxes, the bin's floor and walls. A contact is
//! recorded when two shapes **interpenetrate** by more than
//! [`ExecutionSettings::contact_depth`] (default 0: any touch). What the grasped box rests on and leans against at
//! rest (in contact at `t = 0`) is its **support**: touching it is expected until the box has
//! left it (no contact for one step); a support touched again after that is a contact. The tool
//! and the box it carries never collide with each other.

use std::collections::{BTreeMap, BTreeSet};

use nalgebra::{Isometry3, Point3, Vector3};
use rapier3d_f64::prelude::{
    ActiveCollisionTypes, ColliderBuilder, ColliderHandle, RigidBodyBuilder, RigidBodyHandle,
    RigidBodyType,
};
use serde::{Deserialize, Serialize};

use super::{aabb, box_object, BinSimulation};
use crate::error::{check_positive, EnvError};

/// Settings of [`BinSimulation::execute_pick`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExecutionSettings {
    /// Rate at which the carried shapes follow the motion and the world is stepped, Hz
    /// (default: 1000, a controller's rate).
    pub rate_hz: f64,
    /// Interpenetration beyond which a touch counts as a contact, m (default: 0, any touch: a
    /// carried box pushing a loose neighbour overlaps it by well under a millimetre, because
    /// rapier pushes the neighbour away, so a larger threshold misses real collisions).
    pub contact_depth: f64,
    /// The world is stepped until every carried shape is this far above both the rim and the
    /// highest box, m; above that nothing can be touched and the rest of the motion is only
    /// timed (default: 0.02).
    pub clear_margin: f64,
    /// Boxes whose bounding box comes this close to a carried shape's are woken each step, m
    /// (default: 0.02); sleeping boxes further away cannot be touched in one step.
    pub wake_margin: f64,
}

impl Default for ExecutionSettings {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            contact_depth: 0.0,
            clear_margin: 0.02,
            wake_margin: 0.02,
        }
    }
}

impl ExecutionSettings {
    /// Checks that every field is finite and positive (the depth and margins may be 0).
    pub fn validate(&self) -> Result<(), EnvError> {
        check_positive("execution.rate_hz", &[self.rate_hz])?;
        for (name, v) in [
            ("execution.contact_depth", self.contact_depth),
            ("execution.clear_margin", self.clear_margin),
            ("execution.wake_margin", self.wake_margin),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(EnvError::InvalidField {
                    field: name.into(),
                    reason: format!("{v} must be finite and >= 0"),
                });
            }
        }
        Ok(())
    }
}

/// A capsule of the tool, in the tip-link frame (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToolCapsule {
    /// One end of the segment.
    pub a: Point3<f64>,
    /// The other end.
    pub b: Point3<f64>,
    /// Radius.
    pub radius: f64,
}

/// Which carried shape touched something.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CarriedShape {
    /// The grasped box.
    Box,
    /// A capsule of the tool.
    Tool,
}

/// What a carried shape touched.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "index")]
pub enum Touched {
    /// Box `i` of [`BinSimulation::boxes`] as they were when the execution started.
    Box(usize),
    /// The bin's floor.
    Floor,
    /// A wall of the bin: 0 = −x, 1 = +x, 2 = −y, 3 = +y.
    Wall(usize),
}

/// One contact of a carried shape with something else during an execution.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExecutedContact {
    /// The carried shape.
    pub shape: CarriedShape,
    /// What it touched.
    pub touched: Touched,
    /// When the contact began, s from the start of the motion.
    pub time_s: f64,
    /// The deepest interpenetration while it lasted, m.
    pub depth_m: f64,
}

/// What happened when a pick was executed.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Execution {
    /// The contacts, in order of their start (one per shape and thing touched: a contact that
    /// lasts is recorded once, with its deepest point).
    pub contacts: Vec<ExecutedContact>,
    /// How far the box that moved most was displaced while the pick was carried out of the bin
    /// (centre, m), before the pile settles after the release.
    pub displacement_m: f64,
    /// The box that moved most (index as in [`Touched::Box`]), if any moved.
    pub most_displaced: Option<usize>,
    /// Time of the motion that was simulated with physics, s (the rest, above the bin, is only
    /// timed).
    pub simulated_s: f64,
    /// Physics steps taken for the motion.
    pub steps: usize,
    /// Boxes that ended outside the bin when the pile settled after the release.
    pub removed_outside: usize,
}

impl BinSimulation {
    /// Carries box `target` out of the bin along a motion and takes it out of the simulation.
    ///
    /// The box is attached to the tool where it lies (its pose relative to the tip at `t = 0`,
    /// whatever the plan assumed about it); at every `1 / rate_hz` s the tip goes to
    /// `tip_pose(t)` (world frame, `t` in `[0, duration]`), the box and the `tool` capsules
    /// (tip frame) follow it kinematically, and the world is stepped with every other box
    /// dynamic. Contacts are recorded as the module docs say. Once every carried shape is
    /// above the rim and the pile (by [`ExecutionSettings::clear_margin`]) physics stops; the box
    /// is released (removed), and the pile settles as after [`BinSimulation::remove`].
    ///
    /// # Errors
    /// A bad index, invalid settings, a duration that is not finite and ≥ 0, a tool capsule or a
    /// tip pose that is not finite (nothing is changed when the error is found before the first
    /// step; a non-finite pose later leaves the box removed, as a robot stopped mid-motion
    /// would need a person).
    pub fn execute_pick(
        &mut self,
        target: usize,
        tool: &[ToolCapsule],
        duration: f64,
        tip_pose: &mut dyn FnMut(f64) -> Isometry3<f64>,
        settings: &ExecutionSettings,
    ) -> Result<Execution, EnvError> {
        settings.validate()?;
        let invalid = |what: &str, reason: String| EnvError::InvalidField {
            field: what.into(),
            reason,
        };
        let &(handle, size) = self.boxes.get(target).ok_or_else(|| {
            invalid(
                "execution.target",
                format!("box {target} of a bin with {} boxes", self.boxes.len()),
            )
        })?;
        if !(duration.is_finite() && duration >= 0.0) {
            return Err(invalid(
                "execution.duration",
                format!("{duration} s must be finite and >= 0"),
            ));
        }
        if let Some(c) = tool.iter().find(|c| {
            !(c.a.coords.iter().all(|x| x.is_finite())
                && c.b.coords.iter().all(|x| x.is_finite())
                && c.radius.is_finite()
                && c.radius > 0.0)
        }) {
            return Err(invalid(
                "execution.tool",
                format!("capsule {c:?} must be finite with a positive radius"),
            ));
        }
        let tip0 = tip_pose(0.0);
        if !pose_finite(&tip0) {
            return Err(invalid(
                "execution.tip_pose",
                "the tip pose at t = 0 is not finite".into(),
            ));
        }
        let body0 = *self
            .bodies
            .get(handle)
            .ok_or_else(|| invalid("execution.target", format!("box {target} has no body")))?
            .position();
        let tip_box = tip0.inverse() * body0;
        let start: Vec<Vector3<f64>> = self
            .boxes
            .iter()
            .map(|(h, _)| {
                self.bodies
                    .get(*h)
                    .map_or(Vector3::zeros(), |b| b.position().translation.vector)
            })
            .collect();
        let index_of: BTreeMap<(u32, u32), usize> = self
            .boxes
            .iter()
            .enumerate()
            .map(|(i, (h, _))| (h.into_raw_parts(), i))
            .collect();

        // The carried shapes: the box becomes kinematic, the tool is a second kinematic body.
        let carried_types =
            ActiveCollisionTypes::DYNAMIC_KINEMATIC | ActiveCollisionTypes::KINEMATIC_FIXED;
        if let Some(b) = self.bodies.get_mut(handle) {
            b.set_body_type(RigidBodyType::KinematicPositionBased, true);
        }
        let box_colliders: Vec<ColliderHandle> = self
            .bodies
            .get(handle)
            .map(|b| b.colliders().to_vec())
            .unwrap_or_default();
        for c in &box_colliders {
            if let Some(c) = self.colliders.get_mut(*c) {
                c.set_active_collision_types(carried_types);
            }
        }
        let tool_body = self.bodies.insert(
            RigidBodyBuilder::kinematic_position_based()
                .pose(tip0)
                .build(),
        );
        let mut tool_colliders = Vec::new();
        for c in tool {
            tool_colliders.push(
                self.colliders.insert_with_parent(
                    ColliderBuilder::capsule_from_endpoints(c.a, c.b, c.radius)
                        .active_collision_types(carried_types)
                        .build(),
                    tool_body,
                    &mut self.bodies,
                ),
            );
        }
        let shapes: Vec<(ColliderHandle, CarriedShape)> = box_colliders
            .iter()
            .map(|&c| (c, CarriedShape::Box))
            .chain(tool_colliders.iter().map(|&c| (c, CarriedShape::Tool)))
            .collect();

        let saved_dt = self.params.dt;
        self.params.dt = 1.0 / settings.rate_hz;
        let mut result = Execution::default();
        let outcome = self.carry(
            &CarryInput {
                handle,
                tool_body,
                tip_box,
                shapes: &shapes,
                index_of: &index_of,
                duration,
                settings,
            },
            tip_pose,
            &mut result,
        );
        self.params.dt = saved_dt;

        // Displacement of the others while the box was carried out.
        for (i, (h, _)) in self.boxes.iter().enumerate() {
            if *h == handle {
                continue;
            }
            if let Some(b) = self.bodies.get(*h) {
                let d = (b.position().translation.vector - start[i]).norm();
                if d > result.displacement_m {
                    result.displacement_m = d;
                    result.most_displaced = Some(i);
                }
            }
        }
        // Release: the tool and the box leave the simulation; the pile settles.
        self.bodies.remove(
            tool_body,
            &mut self.islands,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            true,
        );
        let outside_before = self.stats.removed_outside;
        if let Some(i) = self.boxes.iter().position(|(h, _)| *h == handle) {
            self.take_out(i, &box_object(&body0, size));
        }
        result.removed_outside = self.stats.removed_outside - outside_before;
        outcome.map(|()| result)
    }

    fn carry(
        &mut self,
        input: &CarryInput<'_>,
        tip_pose: &mut dyn FnMut(f64) -> Isometry3<f64>,
        result: &mut Execution,
    ) -> Result<(), EnvError> {
        let settings = input.settings;
        let clear_z =
            self.pile_top_without(input.handle).max(self.bin.rim_z()) + settings.clear_margin;
        // Step 0 finds what touches the box at rest: its support.
        let mut support: BTreeSet<(u32, u32)> = BTreeSet::new();
        let mut open: BTreeMap<(CarriedShape, (u32, u32)), usize> = BTreeMap::new();
        let steps = (input.duration * settings.rate_hz).ceil() as usize;
        for k in 0..=steps {
            let t = (k as f64 / settings.rate_hz).min(input.duration);
            let tip = tip_pose(t);
            if !pose_finite(&tip) {
                return Err(EnvError::InvalidField {
                    field: "execution.tip_pose".into(),
                    reason: format!("the tip pose at t = {t:.4} s is not finite"),
                });
            }
            let box_pose = tip * input.tip_box;
            if let Some(b) = self.bodies.get_mut(input.handle) {
                b.set_next_kinematic_position(box_pose);
            }
            if let Some(b) = self.bodies.get_mut(input.tool_body) {
                b.set_next_kinematic_position(tip);
            }
            let reach = self.carried_aabb(input.shapes, settings.wake_margin);
            self.wake_in(&reach, input.handle);
            self.step();
            result.steps += 1;
            result.simulated_s = t;
            let touching = self.touching(input.shapes, settings.contact_depth);
            if k == 0 {
                // Everything the box touches at rest is its support (the tool touches only the
                // box it grasps, which never registers).
                support.extend(touching.keys().map(|(_, c)| *c));
                continue;
            }
            let touched_support: BTreeSet<(u32, u32)> = touching.keys().map(|(_, c)| *c).collect();
            support.retain(|c| touched_support.contains(c));
            for (&(shape, other), &depth) in &touching {
                if support.contains(&other) {
                    continue;
                }
                match open.get(&(shape, other)) {
                    Some(&i) => {
                        let c = &mut result.contacts[i];
                        c.depth_m = c.depth_m.max(depth);
                    }
                    None => {
                        let handle = ColliderHandle::from_raw_parts(other.0, other.1);
                        let touched = match self.bin_parts.iter().position(|h| *h == handle) {
                            Some(0) => Touched::Floor,
                            Some(k) => Touched::Wall(k - 1),
                            None => self
                                .colliders
                                .get(handle)
                                .and_then(|c| c.parent())
                                .and_then(|p| input.index_of.get(&p.into_raw_parts()).copied())
                                .map_or(Touched::Floor, Touched::Box),
                        };
                        open.insert((shape, other), result.contacts.len());
                        result.contacts.push(ExecutedContact {
                            shape,
                            touched,
                            time_s: t,
                            depth_m: depth,
                        });
                    }
                }
            }
            // A contact that ended is closed: touching the same thing again is a new contact.
            open.retain(|key, _| touching.contains_key(key));
            if t >= input.duration || self.carried_aabb(input.shapes, 0.0).0.z > clear_z {
                break;
            }
        }
        Ok(())
    }

    /// Carried shape and the collider it penetrates deeper than `depth`, with the depth.
    fn touching(
        &self,
        shapes: &[(ColliderHandle, CarriedShape)],
        depth: f64,
    ) -> BTreeMap<(CarriedShape, (u32, u32)), f64> {
        let mut out = BTreeMap::new();
        for &(c, shape) in shapes {
            for pair in self.narrow_phase.contact_pairs_with(c) {
                let other = if pair.collider1 == c {
                    pair.collider2
                } else {
                    pair.collider1
                };
                if shapes.iter().any(|(s, _)| *s == other) {
                    continue;
                }
                let deepest = pair
                    .manifolds
                    .iter()
                    .flat_map(|m| m.points.iter())
                    .map(|p| -p.dist)
                    .fold(f64::NEG_INFINITY, f64::max);
                if deepest > depth {
                    let e = out
                        .entry((shape, other.into_raw_parts()))
                        .or_insert(deepest);
                    *e = f64::max(*e, deepest);
                }
            }
        }
        out
    }

    /// The world-frame bounding box of the carried shapes, grown by `margin`.
    fn carried_aabb(
        &self,
        shapes: &[(ColliderHandle, CarriedShape)],
        margin: f64,
    ) -> (Point3<f64>, Point3<f64>) {
        let mut lo = Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
        let mut hi = Point3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for (c, _) in shapes {
            let Some(c) = self.colliders.get(*c) else {
                continue;
            };
            // The collider's pose is the body's next kinematic pose only after the step;
            // compute the box from its parent's next position so waking sees the coming step.
            let pose = c
                .parent()
                .and_then(|p| self.bodies.get(p))
                .map(|b| b.next_position() * c.position_wrt_parent().copied().unwrap_or_default())
                .unwrap_or(*c.position());
            let bb = c.shape().compute_aabb(&pose);
            lo = lo.inf(&bb.mins);
            hi = hi.sup(&bb.maxs);
        }
        let m = Vector3::repeat(margin);
        (lo - m, hi + m)
    }

    /// Wakes the boxes (other than `skip`) whose bounding box overlaps `reach`.
    fn wake_in(&mut self, reach: &(Point3<f64>, Point3<f64>), skip: RigidBodyHandle) {
        let near: Vec<RigidBodyHandle> = self
            .boxes
            .iter()
            .filter(|(h, s)| {
                *h != skip
                    && self.bodies.get(*h).is_some_and(|b| {
                        b.is_sleeping() && {
                            let (bmin, bmax) = aabb(&box_object(b.position(), *s), 0.0);
                            (0..3).all(|k| bmin[k] <= reach.1[k] && reach.0[k] <= bmax[k])
                        }
                    })
            })
            .map(|(h, _)| *h)
            .collect();
        for h in near {
            if let Some(b) = self.bodies.get_mut(h) {
                b.wake_up(true);
            }
        }
    }

    /// Highest point of any box but `skip` (the floor when there is none).
    fn pile_top_without(&self, skip: RigidBodyHandle) -> f64 {
        self.boxes
            .iter()
            .filter(|(h, _)| *h != skip)
            .filter_map(|(h, s)| self.bodies.get(*h).map(|b| box_object(b.position(), *s)))
            .map(|b| super::highest_z(&b))
            .fold(self.bin.floor_z(), f64::max)
    }
}

struct CarryInput<'a> {
    handle: RigidBodyHandle,
    tool_body: RigidBodyHandle,
    tip_box: Isometry3<f64>,
    shapes: &'a [(ColliderHandle, CarriedShape)],
    index_of: &'a BTreeMap<(u32, u32), usize>,
    duration: f64,
    settings: &'a ExecutionSettings,
}

fn pose_finite(p: &Isometry3<f64>) -> bool {
    p.translation.vector.iter().all(|x| x.is_finite())
        && p.rotation.coords.iter().all(|x| x.is_finite())
}

//! Physics-simulated bins: boxes dropped into the bin with rapier3d-f64, settled, and taken out
//! one by one as in a picking cycle (the paper's training-data generation, §IV-E: "drop boxes
//! randomly in a simulated bin … repeatedly select the topmost box … and remove it").
//!
//! # The simulation
//!
//! - The bin is five **static, thick** cuboids ([`DropSettings::sim_wall_thickness`], 10 cm by
//!   default, grown outwards so their inner faces are the real bin's inner faces, up to the real
//!   rim): thin walls let fast boxes tunnel through them.
//! - Boxes are dynamic cuboids with CCD on, of the sizes and counts in
//!   [`DropSettings::box_types`] (default: the paper's four sizes, 5–15 of each). They are
//!   dropped **in layers**: each layer is placed just above the current pile (a gap of
//!   [`DropSettings::layer_gap`]) at random positions inside the inner footprint and random
//!   orientations (uniform on SO(3)), without overlapping each other, then simulated for
//!   [`DropSettings::layer_steps`] steps before the next layer comes. Drop heights therefore stay
//!   at a few decimetres, never metres.
//! - After the last layer the world is stepped until every body sleeps, or a step cap
//!   ([`DropSettings::max_steps`]) is reached (reported, never an error).
//! - Boxes that escape (their centre leaves the outer footprint of the walls, or falls below the
//!   floor) are deleted as soon as they do; after settling, boxes that are not inside the bin
//!   (a corner beyond the inner footprint or below the floor by more than
//!   [`DropSettings::inside_tolerance`], e.g. a box lying across the rim) are removed, the rest
//!   re-settled, and both are counted in [`SimStats::removed_outside`].
//!
//! **Determinism.** Everything random comes from one SplitMix64 stream seeded by the caller;
//! rapier is run single-threaded with a fixed insertion order, so the same seed and settings
//! give the same resting poses bit for bit (on the same build and platform).
//!
//! # The picking cycle
//!
//! [`BinSimulation::remove_topmost`] removes the box with the highest point (the paper's target
//! choice), wakes the boxes that touched it and steps until they sleep again (at most
//! [`DropSettings::settle_steps`] steps), so the bin evolves as in a real cycle where the rest of
//! the pile settles after each pick.
//!
//! # Example
//!
//! ```
//! use bomp_environments::{sim::{BinSimulation, BoxType, DropSettings}, Bin};
//!
//! let bin = Bin::default();
//! let settings = DropSettings {
//!     box_types: vec![BoxType { size: [0.1524, 0.1016, 0.0762], min_count: 4, max_count: 4 }],
//!     ..DropSettings::default()
//! };
//! let mut sim = BinSimulation::fill(&bin, &settings, 7)?;
//! assert_eq!(sim.len() + sim.stats().removed_outside, 4);
//! let before = sim.len();
//! let picked = sim.remove_topmost().expect("a box");
//! assert_eq!(sim.len(), before - 1);
//! assert!(picked.position[2] > bin.floor_z());
//! # Ok::<(), bomp_environments::EnvError>(())
//! ```

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d_f64::prelude::{
    CCDSolver, ColliderBuilder, ColliderHandle, ColliderSet, DefaultBroadPhase, ImpulseJointSet,
    IntegrationParameters, IslandManager, MultibodyJointSet, NarrowPhase, PhysicsPipeline,
    RigidBodyBuilder, RigidBodyHandle, RigidBodySet, SpringCoefficients,
};
use serde::{Deserialize, Serialize};

use crate::error::{check_positive, EnvError};
use crate::scene::{Bin, BoxObject};

mod execute;

pub use execute::{
    CarriedShape, ExecutedContact, Execution, ExecutionSettings, ToolCapsule, Touched,
};

pub use crate::scene::PAPER_BOX_SIZES;
pub use bomp_rng::SplitMix64;

/// One kind of box to drop: its size and how many (uniform in `[min_count, max_count]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxType {
    /// Full edge lengths (m).
    pub size: [f64; 3],
    /// Fewest boxes of this kind per bin.
    pub min_count: usize,
    /// Most boxes of this kind per bin (inclusive).
    pub max_count: usize,
}

/// Settings of the box-drop simulation (see the [module docs](self)).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DropSettings {
    /// The kinds of boxes and their counts (default: [`PAPER_BOX_SIZES`], 5–15 of each, as in
    /// the paper's experiments).
    pub box_types: Vec<BoxType>,
    /// Time step, s (default: 1/120; with 1/60 the pile penetrates more and settles less).
    pub dt: f64,
    /// Cap on the steps of one fill: layers and final settling together (default: 6000, 50 s of
    /// simulated time).
    pub max_steps: usize,
    /// Steps simulated after each layer before the next is placed (default: 60, 0.5 s).
    pub layer_steps: usize,
    /// Most boxes in one layer (default: 8).
    pub max_per_layer: usize,
    /// Gap between the top of the pile and the lowest point of a new layer, m (default: 0.03).
    pub layer_gap: f64,
    /// Least gap between the bounding boxes of boxes of the same layer and to the walls, m
    /// (default: 0.005).
    pub spawn_clearance: f64,
    /// Cap on the steps of settling after one removal in the picking cycle (default: 480, 4 s).
    pub settle_steps: usize,
    /// Velocity-solver iterations per step (rapier's `num_solver_iterations`; default: 4).
    pub solver_iterations: usize,
    /// Natural frequency of rapier's soft contacts, Hz (default: 200; rapier's own default, 30,
    /// lets boxes at the bottom of a pile sink up to 1 cm into each other and the floor).
    pub contact_frequency: f64,
    /// Position-stabilization iterations per step (rapier's
    /// `num_internal_stabilization_iterations`; default: 1).
    pub stabilization_iterations: usize,
    /// Box density, kg/m³ (default: 150: cardboard boxes with light contents).
    pub density: f64,
    /// Coulomb friction coefficient of boxes and bin (default: 0.5).
    pub friction: f64,
    /// Restitution of boxes and bin (default: 0.1).
    pub restitution: f64,
    /// Thickness of the simulated walls and floor slab, m; they grow outwards from the bin's
    /// inner faces (default: 0.10; thin walls let boxes tunnel).
    pub sim_wall_thickness: f64,
    /// A body may sleep below this linear speed, m/s (default: 0.1; lower values keep piles
    /// jittering awake until the step cap).
    pub sleep_linear_speed: f64,
    /// A body may sleep below this angular speed, rad/s (default: 0.5).
    pub sleep_angular_speed: f64,
    /// A body falls asleep after being below both speeds for this long, s (default: 0.5).
    pub sleep_time: f64,
    /// A settled box counts as inside the bin when no corner lies more than this beyond the
    /// inner footprint or below the floor, m (default: 0.003; contacts may penetrate ~1 mm).
    pub inside_tolerance: f64,
}

impl Default for DropSettings {
    fn default() -> Self {
        DropSettings {
            box_types: PAPER_BOX_SIZES
                .iter()
                .map(|&size| BoxType {
                    size,
                    min_count: 5,
                    max_count: 15,
                })
                .collect(),
            dt: 1.0 / 120.0,
            max_steps: 6000,
            layer_steps: 60,
            max_per_layer: 8,
            layer_gap: 0.03,
            spawn_clearance: 0.005,
            settle_steps: 480,
            solver_iterations: 4,
            contact_frequency: 200.0,
            stabilization_iterations: 1,
            density: 150.0,
            friction: 0.5,
            restitution: 0.1,
            sim_wall_thickness: 0.10,
            sleep_linear_speed: 0.1,
            sleep_angular_speed: 0.5,
            sleep_time: 0.5,
            inside_tolerance: 0.003,
        }
    }
}

impl DropSettings {
    /// Checks every field: positive sizes, `min_count ≤ max_count`, a positive finite time step,
    /// non-zero step caps, non-negative gaps, positive density, finite friction and restitution.
    pub fn validate(&self) -> Result<(), EnvError> {
        if self.box_types.is_empty() {
            return Err(EnvError::field(
                "drop.box_types",
                "is empty; give at least one box size",
            ));
        }
        for (i, t) in self.box_types.iter().enumerate() {
            check_positive(&format!("drop.box_types[{i}].size"), &t.size)?;
            if t.min_count > t.max_count {
                return Err(EnvError::field(
                    format!("drop.box_types[{i}]"),
                    format!(
                        "min_count = {} is more than max_count = {}",
                        t.min_count, t.max_count
                    ),
                ));
            }
        }
        check_positive("drop.dt", &[self.dt])?;
        check_positive("drop.density", &[self.density])?;
        check_positive("drop.contact_frequency", &[self.contact_frequency])?;
        check_positive("drop.sim_wall_thickness", &[self.sim_wall_thickness])?;
        check_positive("drop.sleep_time", &[self.sleep_time])?;
        for (name, v) in [
            ("drop.layer_gap", self.layer_gap),
            ("drop.spawn_clearance", self.spawn_clearance),
            ("drop.friction", self.friction),
            ("drop.restitution", self.restitution),
            ("drop.sleep_linear_speed", self.sleep_linear_speed),
            ("drop.sleep_angular_speed", self.sleep_angular_speed),
            ("drop.inside_tolerance", self.inside_tolerance),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(EnvError::field(
                    name,
                    format!("must be finite and ≥ 0, got {v}"),
                ));
            }
        }
        for (name, v) in [
            ("drop.max_steps", self.max_steps),
            ("drop.max_per_layer", self.max_per_layer),
            ("drop.solver_iterations", self.solver_iterations),
        ] {
            if v == 0 {
                return Err(EnvError::field(name, "must be ≥ 1"));
            }
        }
        Ok(())
    }
}

/// Counters of a simulation, for reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SimStats {
    /// Boxes dropped into the bin.
    pub dropped: usize,
    /// Boxes deleted because they ended (or fell) outside the bin.
    pub removed_outside: usize,
    /// Boxes taken out by the picking cycle ([`BinSimulation::remove`]).
    pub picked: usize,
    /// Physics steps taken in total.
    pub steps: usize,
    /// Layers dropped.
    pub layers: usize,
    /// Whether every body was asleep at the end of the last settling (false: a step cap hit).
    pub asleep: bool,
}

/// A rapier world of a bin and the boxes in it (see the [module docs](self)).
pub struct BinSimulation {
    bin: Bin,
    settings: DropSettings,
    params: IntegrationParameters,
    pipeline: PhysicsPipeline,
    islands: IslandManager,
    broad_phase: DefaultBroadPhase,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    ccd: CCDSolver,
    /// The dynamic boxes, in drop order: body handle and full size.
    boxes: Vec<(RigidBodyHandle, [f64; 3])>,
    /// The static parts: the floor slab, then the −x, +x, −y and +y walls.
    bin_parts: Vec<ColliderHandle>,
    stats: SimStats,
}

impl std::fmt::Debug for BinSimulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BinSimulation")
            .field("bin", &self.bin)
            .field("boxes", &self.boxes.len())
            .field("stats", &self.stats)
            .finish()
    }
}

impl BinSimulation {
    /// An empty bin: the floor slab and four walls as static thick cuboids.
    pub fn new(bin: &Bin, settings: &DropSettings) -> Result<Self, EnvError> {
        bin.validate()?;
        settings.validate()?;
        let mut colliders = ColliderSet::new();
        let [cx, cy, floor] = bin.center_bottom;
        let [sx, sy, sz] = bin.inner_size;
        let t = settings.sim_wall_thickness;
        let rim = floor + sz;
        let (hx, hy) = (0.5 * sx, 0.5 * sy);
        let wall_hz = 0.5 * (sz + t);
        let wall_z = 0.5 * (rim + floor - t);
        let parts = [
            // floor slab, under the inner floor and the walls
            ([hx + t, hy + t, 0.5 * t], [cx, cy, floor - 0.5 * t]),
            // -x / +x walls, covering the corners
            ([0.5 * t, hy + t, wall_hz], [cx - hx - 0.5 * t, cy, wall_z]),
            ([0.5 * t, hy + t, wall_hz], [cx + hx + 0.5 * t, cy, wall_z]),
            // -y / +y walls
            ([hx, 0.5 * t, wall_hz], [cx, cy - hy - 0.5 * t, wall_z]),
            ([hx, 0.5 * t, wall_hz], [cx, cy + hy + 0.5 * t, wall_z]),
        ];
        let mut bin_parts = Vec::new();
        for (h, p) in parts {
            bin_parts.push(
                colliders.insert(
                    ColliderBuilder::cuboid(h[0], h[1], h[2])
                        .translation(Vector3::new(p[0], p[1], p[2]))
                        .friction(settings.friction)
                        .restitution(settings.restitution)
                        .build(),
                ),
            );
        }
        let defaults = IntegrationParameters::default();
        let params = IntegrationParameters {
            dt: settings.dt,
            min_ccd_dt: settings.dt / 100.0,
            num_solver_iterations: settings.solver_iterations,
            num_internal_stabilization_iterations: settings.stabilization_iterations,
            contact_softness: SpringCoefficients {
                natural_frequency: settings.contact_frequency,
                ..defaults.contact_softness
            },
            ..defaults
        };
        Ok(BinSimulation {
            bin: *bin,
            settings: settings.clone(),
            params,
            pipeline: PhysicsPipeline::new(),
            islands: IslandManager::new(),
            broad_phase: DefaultBroadPhase::new(),
            narrow_phase: NarrowPhase::new(),
            bodies: RigidBodySet::new(),
            colliders,
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            ccd: CCDSolver::new(),
            boxes: Vec::new(),
            bin_parts,
            stats: SimStats {
                asleep: true,
                ..SimStats::default()
            },
        })
    }

    /// A filled bin: draws the number of boxes of each type from `seed`, drops them in layers in
    /// random order, settles, and removes the boxes that ended outside the bin.
    pub fn fill(bin: &Bin, settings: &DropSettings, seed: u64) -> Result<Self, EnvError> {
        let mut sim = Self::new(bin, settings)?;
        let mut rng = SplitMix64(seed);
        let mut sizes = Vec::new();
        for t in &settings.box_types {
            let n = rng.range_inclusive(t.min_count, t.max_count);
            sizes.extend(std::iter::repeat_n(t.size, n));
        }
        // Fisher–Yates shuffle: the types arrive mixed.
        for i in (1..sizes.len()).rev() {
            let j = rng.range_inclusive(0, i);
            sizes.swap(i, j);
        }
        sim.drop_boxes(&sizes, &mut rng);
        Ok(sim)
    }

    /// Drops boxes of the given sizes into the bin in layers (random poses from `rng`), then
    /// settles and removes boxes outside the bin. The step cap [`DropSettings::max_steps`]
    /// counts from the start of this call.
    pub fn drop_boxes(&mut self, sizes: &[[f64; 3]], rng: &mut SplitMix64) {
        let cap = self.stats.steps + self.settings.max_steps;
        let mut pending: Vec<[f64; 3]> = sizes.to_vec();
        let (lo, hi) = (self.bin.inner_min_xy(), self.bin.inner_max_xy());
        let clearance = self.settings.spawn_clearance;
        while !pending.is_empty() && self.stats.steps < cap {
            let base = self.pile_top() + self.settings.layer_gap;
            // (min xy, max xy) of this layer's placed boxes.
            let mut placed: Vec<([f64; 2], [f64; 2])> = Vec::new();
            let mut deferred = Vec::new();
            for size in pending.drain(..) {
                if placed.len() >= self.settings.max_per_layer {
                    deferred.push(size);
                    continue;
                }
                let mut done = false;
                for _ in 0..20 {
                    let rot = rng.rotation();
                    let half = rotated_half_extents(&rot, &size);
                    let x = rng.uniform(lo[0] + half.x + clearance, hi[0] - half.x - clearance);
                    let y = rng.uniform(lo[1] + half.y + clearance, hi[1] - half.y - clearance);
                    let bmin = [x - half.x - clearance, y - half.y - clearance];
                    let bmax = [x + half.x + clearance, y + half.y + clearance];
                    let overlaps = placed.iter().any(|(a, b)| {
                        bmin[0] < b[0] && a[0] < bmax[0] && bmin[1] < b[1] && a[1] < bmax[1]
                    });
                    if overlaps {
                        continue;
                    }
                    placed.push((bmin, bmax));
                    self.insert_box(
                        size,
                        Isometry3::from_parts(Translation3::new(x, y, base + half.z), rot),
                    );
                    done = true;
                    break;
                }
                if !done {
                    deferred.push(size);
                }
            }
            pending = deferred;
            if placed.is_empty() {
                // Nothing fits beside itself: cannot happen for boxes smaller than the bin, but
                // never loop forever.
                break;
            }
            self.stats.layers += 1;
            let steps = self
                .settings
                .layer_steps
                .min(cap.saturating_sub(self.stats.steps));
            for _ in 0..steps {
                self.step();
            }
        }
        let remaining = cap.saturating_sub(self.stats.steps);
        self.settle_and_clean(remaining);
    }

    /// Puts boxes into the bin at the given poses (e.g. a scene's boxes, or a test's), then
    /// settles (at most [`DropSettings::max_steps`] steps) and removes boxes outside the bin.
    ///
    /// # Errors
    /// A box with a non-positive or non-finite size, or a non-finite pose.
    pub fn place_boxes(&mut self, boxes: &[BoxObject]) -> Result<(), EnvError> {
        for (i, b) in boxes.iter().enumerate() {
            b.validate(i)?;
        }
        for b in boxes {
            let [x, y, z] = b.position;
            let [qx, qy, qz, qw] = b.quaternion_xyzw;
            let rot = UnitQuaternion::from_quaternion(Quaternion::new(qw, qx, qy, qz));
            self.insert_box(
                b.size,
                Isometry3::from_parts(Translation3::new(x, y, z), rot),
            );
        }
        self.settle_and_clean(self.settings.max_steps);
        Ok(())
    }

    /// Steps until every body sleeps, at most `max_steps` steps; deletes boxes that escape on
    /// the way. Returns whether everything sleeps.
    pub fn step_until_asleep(&mut self, max_steps: usize) -> bool {
        for _ in 0..max_steps {
            if self.all_asleep() {
                self.stats.asleep = true;
                return true;
            }
            self.step();
        }
        let asleep = self.all_asleep();
        self.stats.asleep = asleep;
        asleep
    }

    /// Wakes every box (e.g. to check that a settled pile stays put).
    pub fn wake_all(&mut self) {
        for (h, _) in &self.boxes {
            if let Some(b) = self.bodies.get_mut(*h) {
                b.wake_up(true);
            }
        }
        self.stats.asleep = self.boxes.is_empty();
    }

    /// The current boxes, in drop order (index `i` here is box `i` of the scene).
    pub fn boxes(&self) -> Vec<BoxObject> {
        self.boxes
            .iter()
            .filter_map(|(h, size)| self.bodies.get(*h).map(|b| box_object(b.position(), *size)))
            .collect()
    }

    /// Number of boxes in the bin.
    pub fn len(&self) -> usize {
        self.boxes.len()
    }

    /// Whether the bin is empty.
    pub fn is_empty(&self) -> bool {
        self.boxes.is_empty()
    }

    /// The bin.
    pub fn bin(&self) -> &Bin {
        &self.bin
    }

    /// The counters.
    pub fn stats(&self) -> SimStats {
        self.stats
    }

    /// Index of the box with the highest point (ties: the later one, as
    /// `Iterator::max_by`), or `None` when empty.
    pub fn topmost(&self) -> Option<usize> {
        self.boxes()
            .iter()
            .enumerate()
            .map(|(i, b)| (i, highest_z(b)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    }

    /// Takes box `index` out (as the robot would), wakes the boxes it touched, and lets the
    /// pile settle for at most [`DropSettings::settle_steps`] steps; boxes that end outside the
    /// bin are removed. Returns the box as it was, or `None` for a bad index.
    pub fn remove(&mut self, index: usize) -> Option<BoxObject> {
        let (handle, size) = *self.boxes.get(index)?;
        let taken = box_object(self.bodies.get(handle)?.position(), size);
        self.take_out(index, &taken);
        Some(taken)
    }

    /// Removes box `index`'s body (a pick), wakes the boxes near where it was (`was`), and lets
    /// the pile settle for at most [`DropSettings::settle_steps`] steps.
    fn take_out(&mut self, index: usize, was: &BoxObject) {
        let (handle, _) = self.boxes.remove(index);
        self.bodies.remove(
            handle,
            &mut self.islands,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            true,
        );
        self.stats.picked += 1;
        self.wake_near(was, 0.02);
        self.settle_and_clean(self.settings.settle_steps);
    }

    /// Wakes every box whose bounding box comes within `margin` (m) of `taken`'s.
    fn wake_near(&mut self, taken: &BoxObject, margin: f64) {
        let (tmin, tmax) = aabb(taken, margin);
        let near: Vec<RigidBodyHandle> = self
            .boxes
            .iter()
            .filter(|(h, s)| {
                self.bodies.get(*h).is_some_and(|b| {
                    let (bmin, bmax) = aabb(&box_object(b.position(), *s), 0.0);
                    (0..3).all(|k| bmin[k] <= tmax[k] && tmin[k] <= bmax[k])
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

    /// [`BinSimulation::remove`] of [`BinSimulation::topmost`].
    pub fn remove_topmost(&mut self) -> Option<BoxObject> {
        let i = self.topmost()?;
        self.remove(i)
    }

    /// Whether `b` lies inside the bin: every corner within the inner footprint and above the
    /// floor, up to [`DropSettings::inside_tolerance`].
    pub fn is_inside(&self, b: &BoxObject) -> bool {
        box_inside_bin(b, &self.bin, self.settings.inside_tolerance)
    }

    fn insert_box(&mut self, size: [f64; 3], pose: Isometry3<f64>) {
        let mut body = RigidBodyBuilder::dynamic()
            .pose(pose)
            .ccd_enabled(true)
            .build();
        let act = body.activation_mut();
        act.normalized_linear_threshold = self.settings.sleep_linear_speed;
        act.angular_threshold = self.settings.sleep_angular_speed;
        act.time_until_sleep = self.settings.sleep_time;
        let handle = self.bodies.insert(body);
        self.colliders.insert_with_parent(
            ColliderBuilder::cuboid(0.5 * size[0], 0.5 * size[1], 0.5 * size[2])
                .density(self.settings.density)
                .friction(self.settings.friction)
                .restitution(self.settings.restitution)
                .build(),
            handle,
            &mut self.bodies,
        );
        self.boxes.push((handle, size));
        self.stats.dropped += 1;
        self.stats.asleep = false;
    }

    fn step(&mut self) {
        let gravity = Vector3::new(0.0, 0.0, -9.81);
        self.pipeline.step(
            &gravity,
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.ccd,
            &(),
            &(),
        );
        self.stats.steps += 1;
        if self.stats.steps % 10 == 0 {
            self.delete_escaped();
        }
    }

    fn all_asleep(&self) -> bool {
        self.boxes
            .iter()
            .all(|(h, _)| self.bodies.get(*h).is_none_or(|b| b.is_sleeping()))
    }

    /// Highest point of any box (the floor when empty).
    fn pile_top(&self) -> f64 {
        self.boxes()
            .iter()
            .map(highest_z)
            .fold(self.bin.floor_z(), f64::max)
    }

    fn remove_where(&mut self, pred: impl Fn(&BoxObject) -> bool) -> usize {
        let doomed: Vec<usize> = self
            .boxes
            .iter()
            .enumerate()
            .filter(|(_, (h, s))| {
                self.bodies
                    .get(*h)
                    .is_none_or(|b| pred(&box_object(b.position(), *s)))
            })
            .map(|(i, _)| i)
            .collect();
        for &i in doomed.iter().rev() {
            let (h, _) = self.boxes.remove(i);
            self.bodies.remove(
                h,
                &mut self.islands,
                &mut self.colliders,
                &mut self.impulse_joints,
                &mut self.multibody_joints,
                true,
            );
        }
        self.stats.removed_outside += doomed.len();
        doomed.len()
    }

    /// Deletes boxes whose centre left the outer footprint of the walls or fell below the floor.
    fn delete_escaped(&mut self) {
        let (lo, hi) = (self.bin.inner_min_xy(), self.bin.inner_max_xy());
        let t = self.bin.wall_thickness;
        let floor = self.bin.floor_z();
        self.remove_where(|b| {
            let [x, y, z] = b.position;
            x < lo[0] - t || x > hi[0] + t || y < lo[1] - t || y > hi[1] + t || z < floor - 0.05
        });
    }

    /// Settles (at most `max_steps`), then removes boxes not inside the bin and re-settles the
    /// rest, up to three rounds.
    fn settle_and_clean(&mut self, max_steps: usize) {
        let tol = self.settings.inside_tolerance;
        let bin = self.bin;
        let mut budget = max_steps;
        for _ in 0..3 {
            let before = self.stats.steps;
            self.step_until_asleep(budget);
            budget = budget.saturating_sub(self.stats.steps - before);
            if self.remove_where(|b| !box_inside_bin(b, &bin, tol)) == 0 {
                break;
            }
            for (h, _) in &self.boxes {
                if let Some(b) = self.bodies.get_mut(*h) {
                    b.wake_up(true);
                }
            }
            // Give the re-settling at least a second even when the budget ran out.
            budget = budget.max((1.0 / self.settings.dt).ceil() as usize);
        }
        self.stats.asleep = self.all_asleep();
    }
}

/// Whether every corner of `b` lies within the bin's inner footprint and above its floor, up to
/// `tolerance` (m).
pub fn box_inside_bin(b: &BoxObject, bin: &Bin, tolerance: f64) -> bool {
    let (lo, hi) = (bin.inner_min_xy(), bin.inner_max_xy());
    b.corners().iter().all(|p| {
        p.x >= lo[0] - tolerance
            && p.x <= hi[0] + tolerance
            && p.y >= lo[1] - tolerance
            && p.y <= hi[1] + tolerance
            && p.z >= bin.floor_z() - tolerance
    })
}

fn box_object(pose: &Isometry3<f64>, size: [f64; 3]) -> BoxObject {
    let t = pose.translation.vector;
    let q = pose.rotation.coords;
    BoxObject {
        size,
        position: [t.x, t.y, t.z],
        quaternion_xyzw: [q.x, q.y, q.z, q.w],
    }
}

fn highest_z(b: &BoxObject) -> f64 {
    b.corners()
        .iter()
        .map(|p| p.z)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// World AABB of a box, grown by `margin`.
fn aabb(b: &BoxObject, margin: f64) -> ([f64; 3], [f64; 3]) {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in b.corners() {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k] - margin);
            hi[k] = hi[k].max(p[k] + margin);
        }
    }
    (lo, hi)
}

/// Half extents of the world AABB of a box of full `size` rotated by `rot`.
fn rotated_half_extents(rot: &UnitQuaternion<f64>, size: &[f64; 3]) -> Vector3<f64> {
    let m = rot.to_rotation_matrix();
    let h = Vector3::new(0.5 * size[0], 0.5 * size[1], 0.5 * size[2]);
    m.matrix().abs() * h
}

//! A jerk-limited alternative to [`Totg`](super::Totg): every waypoint-to-waypoint segment is a
//! rest-to-rest, time-synchronized, jerk-limited motion computed by rsruckig (a pure-Rust port
//! of Ruckig), so the robot stops at every waypoint.
//!
//! The segments are phase-synchronized ([`Synchronization::Phase`]): for a rest-to-rest move all
//! joints follow one scaled profile, so every segment is the straight joint-space line between
//! its waypoints — the same geometric path a collision check of the edges validated — and all
//! joints arrive together (time synchronization). Each segment is time-optimal under the
//! velocity, acceleration and jerk limits for that straight line.

use bomp_robots::JointLimits;
use rsruckig::prelude::*;

use super::{BaselineError, TimedTrajectory};

/// A sequence of jerk-limited rest-to-rest motions through waypoints.
///
/// ```
/// use bomp_baselines::{RuckigSegments, TimedTrajectory};
/// let path = vec![vec![0.0, 0.0], vec![1.0, 0.5], vec![0.0, 1.0]];
/// let t = RuckigSegments::new(&path, &[1.0, 1.0], &[2.0, 2.0], &[20.0, 20.0])?;
/// let mid = t.state_at(t.segment_end_times()[0]); // at rest at the first waypoint
/// assert!((mid.q[0] - 1.0).abs() < 1e-9 && mid.v.iter().all(|v| v.abs() < 1e-9));
/// # Ok::<(), bomp_baselines::BaselineError>(())
/// ```
#[derive(Clone, Debug)]
pub struct RuckigSegments {
    dof: usize,
    start: Vec<f64>,
    end: Vec<f64>,
    /// Start time of each segment and its rsruckig trajectory.
    segments: Vec<(f64, Trajectory<0>)>,
    duration: f64,
}

fn check(what: &str, v: &[f64], dof: usize) -> Result<(), BaselineError> {
    if v.len() != dof {
        return Err(BaselineError::invalid(
            what,
            format!("has {} entries, expected {dof} (one per joint)", v.len()),
        ));
    }
    if let Some((i, x)) = v
        .iter()
        .enumerate()
        .find(|(_, x)| !(x.is_finite() && **x > 0.0))
    {
        return Err(BaselineError::invalid(
            format!("{what}[{i}]"),
            format!("is {x}; limits must be finite and > 0"),
        ));
    }
    Ok(())
}

impl RuckigSegments {
    /// Times `waypoints` (at least 2, equal lengths, finite) with one jerk-limited rest-to-rest
    /// motion per consecutive pair under `max_velocity` (rad/s), `max_acceleration` (rad/s²)
    /// and `max_jerk` (rad/s³), one positive finite entry per joint. Repeated waypoints are
    /// skipped.
    pub fn new<W: AsRef<[f64]>>(
        waypoints: &[W],
        max_velocity: &[f64],
        max_acceleration: &[f64],
        max_jerk: &[f64],
    ) -> Result<Self, BaselineError> {
        let dof = super::check_waypoints(waypoints)?;
        check("max_velocity", max_velocity, dof)?;
        check("max_acceleration", max_acceleration, dof)?;
        check("max_jerk", max_jerk, dof)?;

        let mut otg = Ruckig::<0, ThrowErrorHandler>::new(Some(dof), 0.001);
        let mut segments = Vec::with_capacity(waypoints.len() - 1);
        let mut t = 0.0;
        for (k, pair) in waypoints.windows(2).enumerate() {
            let (a, b) = (pair[0].as_ref(), pair[1].as_ref());
            if super::max_norm(a, b) <= 1e-12 {
                continue;
            }
            let mut input = InputParameter::<0>::new(Some(dof));
            input.synchronization = Synchronization::Phase;
            for i in 0..dof {
                input.current_position[i] = a[i];
                input.target_position[i] = b[i];
                input.current_velocity[i] = 0.0;
                input.current_acceleration[i] = 0.0;
                input.target_velocity[i] = 0.0;
                input.target_acceleration[i] = 0.0;
                input.max_velocity[i] = max_velocity[i];
                input.max_acceleration[i] = max_acceleration[i];
                input.max_jerk[i] = max_jerk[i];
            }
            let mut traj = Trajectory::<0>::new(Some(dof));
            otg.calculate(&input, &mut traj)
                .map_err(|e| BaselineError::Ruckig {
                    message: format!("segment {k}: {e}"),
                })?;
            let d = traj.get_duration();
            if !d.is_finite() {
                return Err(BaselineError::Ruckig {
                    message: format!("segment {k}: duration {d}"),
                });
            }
            segments.push((t, traj));
            t += d;
        }
        Ok(Self {
            dof,
            start: waypoints[0].as_ref().to_vec(),
            end: waypoints[waypoints.len() - 1].as_ref().to_vec(),
            segments,
            duration: t,
        })
    }

    /// [`RuckigSegments::new`] with the velocity, acceleration and jerk limits of `limits`.
    pub fn from_limits<W: AsRef<[f64]>>(
        waypoints: &[W],
        limits: &JointLimits,
    ) -> Result<Self, BaselineError> {
        Self::new(
            waypoints,
            &limits.velocity,
            &limits.acceleration,
            &limits.jerk,
        )
    }

    /// Number of (non-empty) segments.
    pub fn segment_count(&self) -> usize {
        self.segments.len()
    }

    /// The time (s) at which each segment ends (the robot is at rest at a waypoint).
    pub fn segment_end_times(&self) -> Vec<f64> {
        self.segments
            .iter()
            .map(|(t0, tr)| t0 + tr.get_duration())
            .collect()
    }

    /// Positions, velocities, accelerations and jerks (rad/s³) at `time` (clamped).
    pub fn state_with_jerk(&self, time: f64) -> [Vec<f64>; 4] {
        let n = self.dof;
        let mut out = [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        let Some((k, tau)) = self.locate(time) else {
            out[0].copy_from_slice(if time > 0.0 { &self.end } else { &self.start });
            return out;
        };
        let mut p = DataArrayOrVec::<f64, 0>::new(Some(n), 0.0);
        let mut v = DataArrayOrVec::<f64, 0>::new(Some(n), 0.0);
        let mut a = DataArrayOrVec::<f64, 0>::new(Some(n), 0.0);
        let mut j = DataArrayOrVec::<f64, 0>::new(Some(n), 0.0);
        self.segments[k].1.at_time(
            tau,
            &mut Some(&mut p),
            &mut Some(&mut v),
            &mut Some(&mut a),
            &mut Some(&mut j),
            &mut None,
        );
        for i in 0..n {
            out[0][i] = p[i];
            out[1][i] = v[i];
            out[2][i] = a[i];
            out[3][i] = j[i];
        }
        out
    }

    fn locate(&self, time: f64) -> Option<(usize, f64)> {
        if self.segments.is_empty() {
            return None;
        }
        let t = if time.is_nan() {
            0.0
        } else {
            time.clamp(0.0, self.duration)
        };
        let k = self
            .segments
            .partition_point(|(t0, _)| *t0 <= t)
            .saturating_sub(1);
        let (t0, tr) = &self.segments[k];
        Some((k, (t - t0).clamp(0.0, tr.get_duration())))
    }
}

impl TimedTrajectory for RuckigSegments {
    fn dof(&self) -> usize {
        self.dof
    }
    fn duration(&self) -> f64 {
        self.duration
    }
    fn state_into(&self, time: f64, q: &mut [f64], v: &mut [f64], a: &mut [f64]) {
        let [qq, vv, aa, _] = self.state_with_jerk(time);
        for (dst, src) in [(q, qq), (v, vv), (a, aa)] {
            for (d, s) in dst.iter_mut().zip(src) {
                *d = s;
            }
        }
    }
}

//! Timed joint trajectories: the one interface every motion (the planner's, a baseline's) is
//! evaluated, sampled and verified through.
//!
//! [`Trajectory`](crate::Trajectory) implements it, and so do the baselines' time
//! parameterizations (`bomp-baselines`: TOTG, per-segment Ruckig), so [`crate::verify`] and the
//! benchmark treat them alike.

/// Joint state at one instant of a timed trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct TimedState {
    /// Time from the start, s.
    pub time: f64,
    /// Positions, rad.
    pub q: Vec<f64>,
    /// Velocities, rad/s.
    pub v: Vec<f64>,
    /// Accelerations, rad/s².
    pub a: Vec<f64>,
}

/// A joint trajectory that can be evaluated at any time: the common output of the time
/// parameterizations (the planner's [`Trajectory`](crate::Trajectory), the baselines' TOTG and per-segment Ruckig).
pub trait TimedTrajectory {
    /// Number of joints.
    fn dof(&self) -> usize;
    /// Total duration, s.
    fn duration(&self) -> f64;
    /// Writes positions (rad), velocities (rad/s) and accelerations (rad/s²) at `time` (s,
    /// clamped to `[0, duration]`) into `q`, `v`, `a` (each `dof()` long; only the first
    /// `min(len, dof())` entries of a shorter slice are written).
    fn state_into(&self, time: f64, q: &mut [f64], v: &mut [f64], a: &mut [f64]);

    /// The state at `time` (s, clamped to `[0, duration]`).
    fn state_at(&self, time: f64) -> TimedState {
        let n = self.dof();
        let t = if time.is_nan() {
            0.0
        } else {
            time.clamp(0.0, self.duration())
        };
        let mut s = TimedState {
            time: t,
            q: vec![0.0; n],
            v: vec![0.0; n],
            a: vec![0.0; n],
        };
        self.state_into(t, &mut s.q, &mut s.v, &mut s.a);
        s
    }

    /// Samples every `period` s from 0; the end state is always the last sample. A period that
    /// is not finite and positive gives the start and end states only.
    fn sample(&self, period: f64) -> Vec<TimedState> {
        let d = self.duration();
        if !(period.is_finite() && period > 0.0) {
            return vec![self.state_at(0.0), self.state_at(d)];
        }
        let count = (d / period).floor() as usize;
        let mut out: Vec<TimedState> = (0..=count)
            .map(|k| self.state_at(k as f64 * period))
            .collect();
        if d - count as f64 * period > 1e-12 {
            out.push(self.state_at(d));
        }
        out
    }
}

impl<T: TimedTrajectory + ?Sized> TimedTrajectory for &T {
    fn dof(&self) -> usize {
        (**self).dof()
    }
    fn duration(&self) -> f64 {
        (**self).duration()
    }
    fn state_into(&self, time: f64, q: &mut [f64], v: &mut [f64], a: &mut [f64]) {
        (**self).state_into(time, q, v, a)
    }
}

/// The largest jerk (rad/s³) of a trajectory, from finite differences of its acceleration
/// sampled every `period` s: `max_i max_k |a_i(t_{k+1}) − a_i(t_k)| / period`.
///
/// The robot rests before `t = 0` and after the end, so the jump from rest to the first
/// acceleration (and from the last one back to rest) counts: a trajectory that starts at full
/// acceleration, like a TOTG parameterization, has a jerk of about `a_max / period` there. Samples are at
/// `k·period`, `k = 0..=⌊duration/period⌋`, plus the end state; the value depends on `period`
/// (use the controller period: 8 ms for the UR5 CB3). Returns NaN for a period that is not
/// finite and positive.
pub fn max_jerk_fd(traj: &dyn TimedTrajectory, period: f64) -> f64 {
    if !(period.is_finite() && period > 0.0) {
        return f64::NAN;
    }
    let n = traj.dof();
    let d = traj.duration();
    let count = (d / period).floor() as usize;
    let (mut q, mut v, mut a) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut prev = vec![0.0; n];
    let mut jerk: f64 = 0.0;
    let mut times: Vec<f64> = (0..=count).map(|k| k as f64 * period).collect();
    if d - count as f64 * period > 1e-12 {
        times.push(d);
    }
    for &t in &times {
        traj.state_into(t, &mut q, &mut v, &mut a);
        for i in 0..n {
            jerk = jerk.max((a[i] - prev[i]).abs() / period);
        }
        prev.copy_from_slice(&a);
    }
    // back to rest after the end
    for p in &prev {
        jerk = jerk.max(p.abs() / period);
    }
    jerk
}

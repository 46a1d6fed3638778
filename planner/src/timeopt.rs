//! The search for the shortest feasible segment duration (paper §IV-C, "fixed H, binary search on
//! t_step").

/// Shortest time (s) for one joint to move `distance` from rest to rest under symmetric velocity,
/// acceleration and jerk limits (the classic seven-phase jerk-limited profile, phases dropped when
/// a limit is not reached). Any trajectory that respects the limits takes at least this long.
pub fn rest_to_rest_time(distance: f64, vmax: f64, amax: f64, jmax: f64) -> f64 {
    let d = distance.abs();
    if d == 0.0 {
        return 0.0;
    }
    // Time and distance to accelerate from rest to peak velocity vp (and, by symmetry, to stop).
    let accel = |vp: f64| -> (f64, f64) {
        let t = if vp * jmax >= amax * amax {
            vp / amax + amax / jmax
        } else {
            2.0 * (vp / jmax).sqrt()
        };
        (t, vp * t / 2.0)
    };
    let (ta, da) = accel(vmax);
    if 2.0 * da <= d {
        return 2.0 * ta + (d - 2.0 * da) / vmax;
    }
    // The peak velocity is below vmax: bisect on vp (distance grows monotonically with vp).
    let (mut lo, mut hi) = (0.0, vmax);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if 2.0 * accel(mid).1 < d {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    2.0 * accel(hi).0
}

/// The shortest rest-to-rest time (s) of the whole arm from `start` to `goal` (rad): the
/// slowest joint's [`rest_to_rest_time`] (joints move independently, so no motion between the
/// two configurations that respects `limits` is faster; collisions only make it longer).
pub fn rest_to_rest_bound(start: &[f64], goal: &[f64], limits: &bomp_robots::JointLimits) -> f64 {
    (0..start.len().min(goal.len()))
        .map(|i| {
            rest_to_rest_time(
                goal[i] - start[i],
                limits.velocity[i],
                limits.acceleration[i],
                limits.jerk[i],
            )
        })
        .fold(0.0, f64::max)
}

/// The lower bound on `t_step` for H segments: the slowest joint's rest-to-rest time over H.
pub fn t_step_lower_bound(
    start: &[f64],
    goal: &[f64],
    limits: &bomp_robots::JointLimits,
    horizon: usize,
) -> f64 {
    rest_to_rest_bound(start, goal, limits) / horizon as f64
}

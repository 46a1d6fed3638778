//! The network's inputs and targets, as flat vectors (no candle here: the dataset, the trainer
//! and the warm starter share these definitions, so what is trained on is what is asked).
//!
//! **Inputs.** The height map (rows × cols, m, row-major, *before* carving) and a feature vector
//! of `2·J + 13` numbers: start q and goal q (rad), the grasped box's size (m), its pose in the
//! tip frame (translation m, quaternion `[x, y, z, w]` with `w ≥ 0`: `q` and `−q` are the same
//! rotation, the network should see one), the box-model parameters (inflation m, 1 for the
//! cuboid model, 0 for capsules), and `ln t_bound`, the log of the jerk-limited rest-to-rest
//! bound on `t_step` for these endpoints and joint limits
//! ([`t_step_lower_bound`](crate::timeopt::t_step_lower_bound)).
//!
//! **Targets.** The interior knots `q_1 … q_{H−1}` as residuals to the straight joint-space line
//! from start to goal (rad; the endpoints are given, so only the shape of the path is learned),
//! then `ln(t_step / t_bound)`: the duration relative to the physics' bound, which carries most of
//! its variation (the optimum is within 4–20 % of the bound for most picks; measured on the
//! first 700 records, predicting `ln t_step` directly left a median error of 30 %).

/// Length of the feature vector for `dof` joints.
pub fn feature_len(dof: usize) -> usize {
    2 * dof + 13
}

/// The bound the duration is predicted relative to: the jerk-limited rest-to-rest bound on
/// `t_step`, floored at 1 ms (start = goal has a zero bound).
pub fn t_bound(
    start: &[f64],
    goal: &[f64],
    limits: &bomp_robots::JointLimits,
    horizon: usize,
) -> f64 {
    crate::timeopt::t_step_lower_bound(start, goal, limits, horizon).max(1e-3)
}

/// Length of the target vector for `horizon` segments of `dof` joints.
pub fn target_len(horizon: usize, dof: usize) -> usize {
    horizon.saturating_sub(1) * dof + 1
}

/// The feature vector (see the [module docs](self)).
pub fn features(
    start: &[f64],
    goal: &[f64],
    box_size: [f64; 3],
    box_pose_tip: [f64; 7],
    box_params: [f64; 2],
    t_bound: f64,
) -> Vec<f64> {
    let mut x = Vec::with_capacity(feature_len(start.len()));
    x.extend_from_slice(start);
    x.extend_from_slice(goal);
    x.extend_from_slice(&box_size);
    let mut pose = box_pose_tip;
    if pose[6] < 0.0 {
        for v in &mut pose[3..] {
            *v = -*v;
        }
    }
    x.extend_from_slice(&pose);
    x.extend_from_slice(&box_params);
    x.push(t_bound.ln());
    x
}

/// The target vector of a trajectory's knots `q` ((H+1) × J, rad) and `t_step` (s), with the
/// bound [`t_bound`].
pub fn targets(
    start: &[f64],
    goal: &[f64],
    q: &[f64],
    horizon: usize,
    t_step: f64,
    t_bound: f64,
) -> Vec<f64> {
    let n = start.len();
    let mut y = Vec::with_capacity(target_len(horizon, n));
    for t in 1..horizon {
        let s = t as f64 / horizon as f64;
        for i in 0..n {
            y.push(q[t * n + i] - (start[i] + s * (goal[i] - start[i])));
        }
    }
    y.push((t_step / t_bound).ln());
    y
}

/// The knots ((H+1) × J, rad, endpoints exactly `start` and `goal`) and `t_step` (s) of a
/// target vector, with the bound [`t_bound`].
pub fn knots(
    start: &[f64],
    goal: &[f64],
    y: &[f64],
    horizon: usize,
    t_bound: f64,
) -> (Vec<f64>, f64) {
    let n = start.len();
    let mut q = Vec::with_capacity((horizon + 1) * n);
    q.extend_from_slice(start);
    for t in 1..horizon {
        let s = t as f64 / horizon as f64;
        for i in 0..n {
            q.push(start[i] + s * (goal[i] - start[i]) + y[(t - 1) * n + i]);
        }
    }
    q.extend_from_slice(goal);
    (q, y[y.len() - 1].exp() * t_bound)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_and_knots_are_inverse() {
        let start = [0.1, -1.0, 1.2];
        let goal = [1.0, -0.5, 0.2];
        let h = 4;
        let q: Vec<f64> = (0..=h)
            .flat_map(|t| {
                (0..3).map(move |i| {
                    let s = t as f64 / h as f64;
                    start[i] + s * (goal[i] - start[i]) + 0.01 * (t * (h - t)) as f64 * i as f64
                })
            })
            .collect();
        let y = targets(&start, &goal, &q, h, 0.09, 0.08);
        assert_eq!(y.len(), target_len(h, 3));
        assert!((y[y.len() - 1] - (0.09f64 / 0.08).ln()).abs() < 1e-15);
        let (back, t) = knots(&start, &goal, &y, h, 0.08);
        assert!((t - 0.09).abs() < 1e-15);
        for (a, b) in back.iter().zip(&q) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    #[test]
    fn the_quaternion_sign_is_canonical() {
        let a = features(
            &[0.0],
            &[1.0],
            [0.1; 3],
            [0.0, 0.0, 0.1, 0.0, 0.0, 0.6, -0.8],
            [0.0; 2],
            0.1,
        );
        let b = features(
            &[0.0],
            &[1.0],
            [0.1; 3],
            [0.0, 0.0, 0.1, 0.0, 0.0, -0.6, 0.8],
            [0.0; 2],
            0.1,
        );
        assert_eq!(a, b);
        assert_eq!(a.len(), feature_len(1));
    }
}

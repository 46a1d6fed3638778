//! Property tests of the constant-jerk trajectory model and the time bounds.

use bomp::timeopt::rest_to_rest_time;
use bomp::Trajectory;
use bomp_robots::JointLimits;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

fn runner(cases: u32) -> TestRunner {
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &[11; 32]))
}

fn traj_strategy() -> impl Strategy<Value = (Vec<f64>, Vec<f64>, f64)> {
    (
        proptest::collection::vec(-2.0f64..2.0, 6),
        proptest::collection::vec(-50.0f64..50.0, 16 * 6),
        0.02f64..0.2,
    )
}

#[test]
fn integrated_jerks_satisfy_the_dynamics_rows() {
    runner(256)
        .run(&traj_strategy(), |(q0, j, dt)| {
            let t = Trajectory::from_jerk(&q0, &[0.0; 6], &[0.0; 6], j, dt);
            for s in 0..t.horizon() {
                for i in 0..6 {
                    let (q, v, a, jj) = (t.q_at(s)[i], t.v_at(s)[i], t.a_at(s)[i], t.j_at(s)[i]);
                    prop_assert!(
                        (t.q_at(s + 1)[i]
                            - (q + v * dt + a * dt * dt / 2.0 + jj * dt.powi(3) / 6.0))
                            .abs()
                            < 1e-12
                    );
                    prop_assert!(
                        (t.v_at(s + 1)[i] - (v + a * dt + jj * dt * dt / 2.0)).abs() < 1e-12
                    );
                    prop_assert!((t.a_at(s + 1)[i] - (a + jj * dt)).abs() < 1e-12);
                }
            }
            // The residual measures the dynamics rows: a knot moved by 1e-6 rad shows as 1e-6.
            let mut moved = t.clone();
            moved.q[5 * 6 + 2] += 1e-6;
            let r = moved.dynamics_residual();
            prop_assert!((r - 1e-6).abs() < 1e-9, "residual {r}");
            // state_at agrees with the knots
            let mid = t.state_at(3.0 * dt);
            for i in 0..6 {
                prop_assert!((mid.q[i] - t.q_at(3)[i]).abs() < 1e-9);
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn continuous_time_limit_usage_bounds_dense_sampling() {
    let limits = JointLimits::ur5();
    runner(128)
        .run(&traj_strategy(), |(q0, j, dt)| {
            let t = Trajectory::from_jerk(&q0, &[0.0; 6], &[0.0; 6], j, dt);
            let u = t.limit_usage(&limits);
            let mut vmax: f64 = 0.0;
            for k in 0..=4000 {
                let st = t.state_at(t.duration() * k as f64 / 4000.0);
                for i in 0..6 {
                    vmax = vmax.max(st.v[i].abs() / limits.velocity[i]);
                }
            }
            prop_assert!(
                u.velocity >= vmax - 1e-9,
                "exact {} < sampled {vmax}",
                u.velocity
            );
            prop_assert!(
                u.velocity <= vmax * 1.001 + 1e-9,
                "exact {} far above sampled {vmax}",
                u.velocity
            );
            // retiming to the saturating scale puts the worst rate exactly at its limit
            let alpha = u.saturating_scale();
            if alpha > 0.0 {
                let r = t.retimed(alpha).limit_usage(&limits);
                prop_assert!(
                    r.velocity <= 1.0 + 1e-9
                        && r.acceleration <= 1.0 + 1e-9
                        && r.jerk <= 1.0 + 1e-9
                );
                let worst = r.velocity.max(r.acceleration).max(r.jerk);
                prop_assert!((worst - 1.0).abs() < 1e-9);
                prop_assert!(t.retimed(alpha).dynamics_residual() < 1e-9);
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn rest_to_rest_bound_matches_ruckig() {
    use rsruckig::prelude::*;
    let strategy = (-4.0f64..4.0, 0.5f64..3.2, 2.0f64..15.0, 20.0f64..600.0);
    runner(128)
        .run(&strategy, |(d, v, a, j)| {
            let mut otg = Ruckig::<1, ThrowErrorHandler>::new(None, 0.008);
            let mut inp = InputParameter::<1>::new(None);
            inp.current_position[0] = 0.0;
            inp.target_position[0] = d;
            inp.max_velocity[0] = v;
            inp.max_acceleration[0] = a;
            inp.max_jerk[0] = j;
            let mut traj = rsruckig::prelude::Trajectory::<1>::new(None);
            otg.calculate(&inp, &mut traj).unwrap();
            let ours = rest_to_rest_time(d, v, a, j);
            prop_assert!(
                (ours - traj.get_duration()).abs() < 1e-6 * (1.0 + ours),
                "ours {ours} ruckig {}",
                traj.get_duration()
            );
            Ok(())
        })
        .unwrap();
}

#[test]
fn rest_end_correction_lands_exactly_with_a_small_change() {
    runner(128)
        .run(&traj_strategy(), |(q0, j, dt)| {
            let t = Trajectory::from_jerk(&q0, &[0.0; 6], &[0.0; 6], j, dt);
            // A goal 1e-6 rad from where it ends; the end is not at rest either.
            let goal: Vec<f64> = t.q_at(16).iter().map(|q| q + 1e-6).collect();
            let c = t.rest_end_corrected(&goal).unwrap();
            let scale = 1.0 + t.q.iter().map(|x| x.abs()).fold(0.0, f64::max);
            for i in 0..6 {
                prop_assert!((c.q_at(16)[i] - goal[i]).abs() < 1e-12 * scale);
                prop_assert!(c.v_at(16)[i].abs() * dt < 1e-12 * scale);
                prop_assert!(c.a_at(16)[i].abs() * dt * dt < 1e-12 * scale);
                // The start is untouched.
                prop_assert_eq!(c.q_at(0)[i], q0[i]);
                prop_assert_eq!(c.v_at(0)[i], 0.0);
            }
            // Least-norm: the jerk change is orthogonal to every change that leaves the end state
            // alone. The third differences [1, -3, 3, -1] of four consecutive segments span those
            // (they annihilate the end state's polynomial weights); checked through from_jerk.
            let h = t.horizon();
            for s0 in 0..h - 3 {
                let mut nudge = t.j.clone();
                for (k, w) in [1.0, -3.0, 3.0, -1.0].iter().enumerate() {
                    nudge[(s0 + k) * 6] += w;
                }
                let n = Trajectory::from_jerk(&q0, &[0.0; 6], &[0.0; 6], nudge, dt);
                let moved = (n.q_at(h)[0] - t.q_at(h)[0]).abs()
                    + (n.v_at(h)[0] - t.v_at(h)[0]).abs() * dt
                    + (n.a_at(h)[0] - t.a_at(h)[0]).abs() * dt * dt;
                prop_assert!(
                    moved < 1e-9 * scale,
                    "null direction {s0} moves the end by {moved}"
                );
                for i in 0..6 {
                    let d = |s: usize| c.j[s * 6 + i] - t.j[s * 6 + i];
                    let size = (0..h).map(|s| d(s).abs()).fold(1.0, f64::max);
                    let dot = d(s0) - 3.0 * d(s0 + 1) + 3.0 * d(s0 + 2) - d(s0 + 3);
                    prop_assert!(dot.abs() < 1e-9 * size, "joint {i}: not least-norm ({dot})");
                }
            }
            Ok(())
        })
        .unwrap();
    // A wrong goal length is refused.
    let t = Trajectory::from_jerk(&[0.0; 6], &[0.0; 6], &[0.0; 6], vec![1.0; 96], 0.1);
    assert!(t.rest_end_corrected(&[0.0; 5]).is_none());
}

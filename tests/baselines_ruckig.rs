//! The jerk-limited per-segment timing: closed-form durations, rest at every waypoint,
//! straight joint-space segments, all limits, comparison with TOTG, bad input.

use bomp::baselines::{
    max_jerk_fd, BaselineError, RuckigSegments, TimedTrajectory, Totg, TotgSettings,
};
use bomp::timeopt::rest_to_rest_time;

#[test]
fn one_joint_segments_take_the_closed_form_jerk_limited_time() {
    let (v, a, j) = (2.0, 5.0, 40.0);
    let path = vec![vec![0.0], vec![1.5], vec![1.4], vec![-0.6], vec![-0.6001]];
    let t = RuckigSegments::new(&path, &[v], &[a], &[j]).unwrap();
    let expected: f64 = path
        .windows(2)
        .map(|w| rest_to_rest_time(w[1][0] - w[0][0], v, a, j))
        .sum();
    assert!(
        (t.duration() - expected).abs() < 1e-6,
        "{} vs {expected}",
        t.duration()
    );
    assert_eq!(t.segment_count(), 4);
}

#[test]
fn multi_joint_segments_rest_at_waypoints_on_straight_lines_within_all_limits() {
    let path = vec![
        vec![0.0, -1.9, 1.9, -1.57, -1.57, 0.0],
        vec![0.8, -1.2, 1.0, -2.0, -1.57, 1.0],
        vec![1.5, -1.4, 1.3, -1.7, -1.2, 1.1],
        vec![1.5, -1.4, 1.3, -1.7, -1.2, 1.1],
        vec![0.2, -1.0, 1.6, -1.5, -1.57, -0.5],
    ];
    let v = [3.0, 3.0, 3.0, 3.1, 3.1, 3.1];
    let a = [12.0, 10.0, 12.0, 12.0, 8.0, 12.0];
    let j = [500.0, 400.0, 500.0, 500.0, 300.0, 500.0];
    let t = RuckigSegments::new(&path, &v, &a, &j).unwrap();
    assert_eq!(t.segment_count(), 3, "the repeated waypoint is skipped");
    // at rest at every waypoint
    let distinct = [&path[0], &path[1], &path[2], &path[4]];
    let ends = t.segment_end_times();
    for (k, &te) in ends.iter().enumerate() {
        let [q, vv, aa, _] = t.state_with_jerk(te);
        for i in 0..6 {
            assert!((q[i] - distinct[k + 1][i]).abs() < 1e-9);
            assert!(vv[i].abs() < 1e-9 && aa[i].abs() < 1e-9);
        }
    }
    // each segment is the straight line between its waypoints (phase synchronization), and
    // velocity, acceleration and jerk stay within their limits
    let mut seg_start = 0.0;
    for (k, &te) in ends.iter().enumerate() {
        let (p0, p1) = (distinct[k], distinct[k + 1]);
        for m in 0..=400 {
            let time = seg_start + (te - seg_start) * m as f64 / 400.0;
            let [q, vv, aa, jj] = t.state_with_jerk(time);
            let dir: Vec<f64> = p0.iter().zip(p1.iter()).map(|(x, y)| y - x).collect();
            let len2: f64 = dir.iter().map(|x| x * x).sum();
            let f: f64 = q
                .iter()
                .zip(p0.iter())
                .zip(&dir)
                .map(|((qi, pi), d)| (qi - pi) * d)
                .sum::<f64>()
                / len2;
            for i in 0..6 {
                assert!((q[i] - (p0[i] + f * dir[i])).abs() < 1e-6, "off the line");
                assert!(vv[i].abs() <= v[i] * (1.0 + 1e-6));
                assert!(aa[i].abs() <= a[i] * (1.0 + 1e-6));
                assert!(jj[i].abs() <= j[i] * (1.0 + 1e-6));
            }
        }
        seg_start = te;
    }
    // the finite-difference jerk of the trait's sampling agrees with the jerk limit
    assert!(max_jerk_fd(&t, 0.001) <= 500.0 * 1.001);
    // stopping with bounded jerk is slower than stopping with bounded acceleration only
    let stop_and_go = Totg::new(
        &path,
        &v,
        &a,
        &TotgSettings {
            max_deviation: 0.0,
            ..TotgSettings::default()
        },
    )
    .unwrap();
    assert!(t.duration() > stop_and_go.duration());
    // endpoints of the whole trajectory
    let (s, e) = (t.state_at(0.0), t.state_at(t.duration()));
    assert_eq!(s.q, path[0]);
    for (x, y) in e.q.iter().zip(&path[4]) {
        assert!((x - y).abs() < 1e-9);
    }
}

#[test]
fn bad_input_is_an_error() {
    let ok = vec![vec![0.0, 0.0], vec![1.0, 1.0]];
    let l = [1.0, 1.0];
    let invalid =
        |r: Result<RuckigSegments, BaselineError>| matches!(r, Err(BaselineError::Invalid { .. }));
    assert!(invalid(RuckigSegments::new(&ok[..1], &l, &l, &l)));
    assert!(invalid(RuckigSegments::new(
        &[vec![0.0, f64::NAN], vec![1.0, 1.0]],
        &l,
        &l,
        &l
    )));
    assert!(invalid(RuckigSegments::new(
        &[vec![0.0, 0.0], vec![1.0]],
        &l,
        &l,
        &l
    )));
    assert!(invalid(RuckigSegments::new(&ok, &[1.0], &l, &l)));
    assert!(invalid(RuckigSegments::new(&ok, &l, &[1.0, 0.0], &l)));
    assert!(invalid(RuckigSegments::new(&ok, &l, &l, &[1.0, f64::NAN])));
    let t = RuckigSegments::new(&[vec![0.5, 0.5], vec![0.5, 0.5]], &l, &l, &l).unwrap();
    assert_eq!(t.duration(), 0.0);
    assert_eq!(t.state_at(3.0).q, vec![0.5, 0.5]);
}

//! TOTG (Kunz & Stilman 2012): closed-form straight-line times, limits in continuous time,
//! blend deviation, agreement with a brute-force phase-plane search, input errors.

use bomp::baselines::{BaselineError, TimedTrajectory, Totg, TotgSettings};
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

fn settings(max_deviation: f64) -> TotgSettings {
    TotgSettings {
        max_deviation,
        ..TotgSettings::default()
    }
}

/// The minimum time of a straight rest-to-rest move under box limits: the path speed is
/// bounded by `V = min v_i/|u_i|`, the path acceleration by `A = min a_i/|u_i|` (u the unit
/// direction); bang-bang (triangular) when `L < V²/A`, else trapezoidal.
fn bang_bang_time(q0: &[f64], q1: &[f64], v: &[f64], a: &[f64]) -> f64 {
    let len = q0
        .iter()
        .zip(q1)
        .map(|(x, y)| (y - x) * (y - x))
        .sum::<f64>()
        .sqrt();
    let (mut vv, mut aa) = (f64::INFINITY, f64::INFINITY);
    for i in 0..q0.len() {
        let u = (q1[i] - q0[i]).abs() / len;
        if u > 0.0 {
            vv = vv.min(v[i] / u);
            aa = aa.min(a[i] / u);
        }
    }
    if len >= vv * vv / aa {
        len / vv + vv / aa
    } else {
        2.0 * (len / aa).sqrt()
    }
}

#[test]
fn straight_two_point_paths_match_the_closed_form_bang_bang_time() {
    // (start, end, velocity limits, acceleration limits)
    type Case = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);
    let cases: Vec<Case> = vec![
        // trapezoidal, one joint
        (vec![0.0], vec![3.0], vec![1.0], vec![2.0]),
        // triangular, one joint
        (vec![0.0], vec![0.2], vec![1.0], vec![2.0]),
        // six joints, UR5 limits, trapezoidal
        (
            vec![0.0, -1.9, 1.9, -1.57, -1.57, 0.0],
            vec![1.5, -1.2, 1.0, -2.0, -1.57, 2.0],
            vec![std::f64::consts::PI; 6],
            vec![12.0; 6],
        ),
        // different limits per joint, triangular
        (
            vec![0.1, 0.2, 0.3],
            vec![0.3, -0.1, 0.35],
            vec![2.0, 0.5, 1.0],
            vec![1.0, 4.0, 0.2],
        ),
        // one joint does not move
        (
            vec![0.0, 1.0],
            vec![2.0, 1.0],
            vec![1.5, 0.1],
            vec![3.0, 0.1],
        ),
    ];
    for (q0, q1, v, a) in cases {
        let t = Totg::new(&[q0.clone(), q1.clone()], &v, &a, &settings(0.1)).unwrap();
        let expected = bang_bang_time(&q0, &q1, &v, &a);
        assert!(
            (t.duration() - expected).abs() <= 1e-9 * expected,
            "{q0:?} -> {q1:?}: {} vs closed form {expected}",
            t.duration()
        );
        let (s0, e) = (t.state_at(0.0), t.state_at(t.duration()));
        for i in 0..q0.len() {
            assert!((s0.q[i] - q0[i]).abs() < 1e-12 && (e.q[i] - q1[i]).abs() < 1e-9);
            assert!(s0.v[i].abs() < 1e-12 && e.v[i].abs() < 1e-9);
        }
    }
}

/// Dense check of one trajectory: velocity and acceleration limits with relative tolerance
/// `1e-6`, end states, and that the reported velocity and acceleration are the derivatives of
/// the reported position (inside pieces).
fn check_trajectory(t: &Totg, path: &[Vec<f64>], v: &[f64], a: &[f64]) -> Result<(), String> {
    let n = v.len();
    let d = t.duration();
    let mut times: Vec<f64> = (0..=4000).map(|k| d * k as f64 / 4000.0).collect();
    for p in t.phase_pieces() {
        for f in [0.0, 1e-9, 0.25, 0.5, 0.75, 1.0 - 1e-9] {
            times.push(p.t_start + f * p.duration);
        }
    }
    for &time in &times {
        let s = t.state_at(time);
        for i in 0..n {
            if s.v[i].abs() > v[i] * (1.0 + 1e-6) {
                return Err(format!("t = {time}: |v{i}| = {} > {}", s.v[i].abs(), v[i]));
            }
            if s.a[i].abs() > a[i] * (1.0 + 1e-6) {
                return Err(format!("t = {time}: |a{i}| = {} > {}", s.a[i].abs(), a[i]));
            }
        }
    }
    // derivatives inside pieces
    for p in t.phase_pieces() {
        if p.duration < 1e-4 {
            continue;
        }
        let tm = p.t_start + 0.5 * p.duration;
        let h = 1e-6 * p.duration.max(1e-3);
        let (m, l, r) = (t.state_at(tm), t.state_at(tm - h), t.state_at(tm + h));
        for i in 0..n {
            let fd_v = (r.q[i] - l.q[i]) / (2.0 * h);
            let fd_a = (r.v[i] - l.v[i]) / (2.0 * h);
            if (fd_v - m.v[i]).abs() > 1e-5 * (1.0 + v[i]) {
                return Err(format!("t = {tm}: v{i} = {} but dq/dt = {fd_v}", m.v[i]));
            }
            if (fd_a - m.a[i]).abs() > 1e-4 * (1.0 + a[i]) {
                return Err(format!("t = {tm}: a{i} = {} but dv/dt = {fd_a}", m.a[i]));
            }
        }
    }
    let (s0, e) = (t.state_at(0.0), t.state_at(d));
    let (first, last) = (&path[0], &path[path.len() - 1]);
    for i in 0..n {
        if (s0.q[i] - first[i]).abs() > 1e-12 || (e.q[i] - last[i]).abs() > 1e-9 {
            return Err(format!(
                "ends {:?} .. {:?} vs {first:?} .. {last:?}",
                s0.q, e.q
            ));
        }
        if s0.v[i].abs() > 1e-12 || e.v[i].abs() > 1e-9 {
            return Err(format!("not at rest at the ends: {:?} .. {:?}", s0.v, e.v));
        }
    }
    Ok(())
}

#[test]
fn limits_hold_in_continuous_time_on_random_paths() {
    let strategy = (1usize..=6, 2usize..=8).prop_flat_map(|(dof, points)| {
        (
            proptest::collection::vec(proptest::collection::vec(-2.0f64..2.0, dof), points),
            proptest::collection::vec(0.3f64..3.2, dof),
            proptest::collection::vec(0.5f64..15.0, dof),
            prop_oneof![Just(0.0), 0.001f64..0.4],
        )
    });
    runner(64)
        .run(&strategy, |(path, v, a, dev)| {
            let t = Totg::new(&path, &v, &a, &settings(dev)).unwrap();
            prop_assert!(t.duration().is_finite() && t.duration() > 0.0);
            check_trajectory(&t, &path, &v, &a).map_err(TestCaseError::fail)?;
            Ok(())
        })
        .unwrap();
}

#[test]
fn limits_hold_on_a_dense_path_with_tiny_segments() {
    // like an inverse-kinematics path: 200 waypoints 5 mrad apart on a curve
    let path: Vec<Vec<f64>> = (0..200)
        .map(|k| {
            let s = k as f64 * 0.005;
            vec![s.sin(), 0.3 * (2.0 * s).cos(), 0.5 * s, -s * s * 0.2]
        })
        .collect();
    let v = [3.0, 2.0, 3.0, 1.0];
    let a = [12.0, 10.0, 8.0, 12.0];
    let t = Totg::new(&path, &v, &a, &settings(0.1)).unwrap();
    check_trajectory(&t, &path, &v, &a).unwrap();
}

/// Distance from `p` to the polyline through `path`.
fn distance_to_polyline(p: &[f64], path: &[Vec<f64>]) -> f64 {
    path.windows(2)
        .map(|w| {
            let (a, b) = (&w[0], &w[1]);
            let ab: Vec<f64> = a.iter().zip(b).map(|(x, y)| y - x).collect();
            let len2: f64 = ab.iter().map(|x| x * x).sum();
            let t = (p
                .iter()
                .zip(a)
                .zip(&ab)
                .map(|((pi, ai), d)| (pi - ai) * d)
                .sum::<f64>()
                / len2)
                .clamp(0.0, 1.0);
            p.iter()
                .zip(a)
                .zip(&ab)
                .map(|((pi, ai), d)| (pi - ai - t * d).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}

fn norm_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn a_sharp_corner_stays_within_its_blend_deviation() {
    let corner = vec![1.0, 0.0];
    let path = vec![vec![0.0, 0.0], corner.clone(), vec![0.1, 0.25]]; // a ~164° turn
    let v = [1.0, 1.0];
    let a = [3.0, 3.0];
    // densely sampled: how far the motion strays from the polyline, and how close to the corner
    let strays = |t: &Totg| {
        let samples = t.sample(t.duration() / 20_000.0);
        let worst = samples
            .iter()
            .map(|s| distance_to_polyline(&s.q, &path))
            .fold(0.0, f64::max);
        let closest = samples
            .iter()
            .map(|s| norm_diff(&s.q, &corner))
            .fold(f64::INFINITY, f64::min);
        (worst, closest)
    };
    for dev in [0.01, 0.05, 0.1] {
        let t = Totg::new(&path, &v, &a, &settings(dev)).unwrap();
        assert_eq!(t.blend_count(), 1);
        let (worst, closest) = strays(&t);
        assert!(worst <= dev + 1e-9, "deviation {dev}: path strays {worst}");
        // the corner is cut by exactly the allowed deviation (the segments are long enough)
        assert!(
            (closest - dev).abs() < 1e-4,
            "deviation {dev}: closest approach to the corner {closest}"
        );
        check_trajectory(&t, &path, &v, &a).unwrap();
    }
    // a larger deviation than the segments allow is capped by half the shorter segment: the arc
    // starts ℓ = min(|q₁ − q₀|, |q₂ − q₁|)/2 from the corner and so passes ℓ·tan(α/4) from it
    // (α: the turn angle)
    let t = Totg::new(&path, &v, &a, &settings(10.0)).unwrap();
    let (len1, len2) = (norm_diff(&path[0], &corner), norm_diff(&corner, &path[2]));
    let cos_turn = ((corner[0] - path[0][0]) * (path[2][0] - corner[0])
        + (corner[1] - path[0][1]) * (path[2][1] - corner[1]))
        / (len1 * len2);
    let capped = 0.5 * len1.min(len2) * (cos_turn.acos() / 4.0).tan();
    let (worst, closest) = strays(&t);
    assert!(
        (closest - capped).abs() < 1e-4,
        "closest approach {closest}, capped deviation {capped}"
    );
    assert!(worst <= capped + 1e-9, "{worst} > {capped}");
}

#[test]
fn random_corners_stay_within_the_deviation() {
    let strategy = (2usize..=6).prop_flat_map(|dof| {
        (
            proptest::collection::vec(proptest::collection::vec(-1.5f64..1.5, dof), 3..7),
            0.001f64..0.3,
        )
    });
    runner(48)
        .run(&strategy, |(path, dev)| {
            let n = path[0].len();
            let t = Totg::new(&path, &vec![2.0; n], &vec![8.0; n], &settings(dev)).unwrap();
            for s in t.sample(t.duration() / 5000.0) {
                let d = distance_to_polyline(&s.q, &path);
                prop_assert!(d <= dev + 1e-9, "strays {d} > {dev}");
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn unblended_corners_and_reversals_stop_at_the_waypoint() {
    let v = [1.0, 1.0];
    let a = [2.0, 2.0];
    // no blending: the motion stops exactly at the corner
    let path = vec![vec![0.0, 0.0], vec![1.0, 0.0], vec![1.0, 1.0]];
    let t = Totg::new(&path, &v, &a, &settings(0.0)).unwrap();
    assert_eq!(t.blend_count(), 0);
    let expected = 2.0 * bang_bang_time(&path[0], &path[1], &v, &a);
    assert!((t.duration() - expected).abs() < 1e-9 * expected);
    let mid = t.state_at(0.5 * t.duration());
    assert!(norm_diff(&mid.q, &path[1]) < 1e-9 && mid.v.iter().all(|x| x.abs() < 1e-9));
    // a reversal cannot be blended, whatever the deviation
    let path = vec![vec![0.0, 0.0], vec![1.0, 1.0], vec![0.5, 0.5]];
    let t = Totg::new(&path, &v, &a, &settings(0.2)).unwrap();
    assert_eq!(t.blend_count(), 0);
    let closest = t
        .sample(1e-4)
        .iter()
        .map(|s| norm_diff(&s.q, &path[1]))
        .fold(f64::INFINITY, f64::min);
    assert!(closest < 1e-6);
    check_trajectory(&t, &path, &v, &a).unwrap();
    // collinear and repeated waypoints merge into one straight segment
    let path = vec![
        vec![0.0, 0.0],
        vec![0.5, 0.5],
        vec![0.5, 0.5],
        vec![1.0, 1.0],
    ];
    let t = Totg::new(&path, &v, &a, &settings(0.2)).unwrap();
    let expected = bang_bang_time(&path[0], &path[3], &v, &a);
    assert!((t.duration() - expected).abs() < 1e-9 * expected);
}

/// Brute-force time-optimal parameterization of the same geometric path: dynamic programming
/// over a grid of `ns` path intervals and `nv + 1` path speeds, constant path acceleration on
/// each interval, the limits checked at both ends of every interval. The speed grid must be
/// fine relative to the path grid (`nv ≫ ns`): one speed step costs `s̈ ≈ ṡ Δṡ / Δs`, and a
/// coarse speed grid forces every speed change to full acceleration.
fn brute_force_time(t: &Totg, v: &[f64], a: &[f64], ns: usize, nv: usize) -> f64 {
    let n = v.len();
    let len = t.path_length();
    let ds = len / ns as f64;
    let eps = 1e-9 * len;
    let starts: Vec<_> = (0..ns).map(|k| t.path_point(k as f64 * ds + eps)).collect();
    let ends: Vec<_> = (0..ns)
        .map(|k| t.path_point((k + 1) as f64 * ds - eps))
        .collect();
    // a bound on the path speed: the velocity limit curve's maximum
    let smax = starts
        .iter()
        .map(|p| {
            (0..n)
                .filter(|&i| p.dq[i].abs() > 1e-12)
                .map(|i| v[i] / p.dq[i].abs())
                .fold(f64::INFINITY, f64::min)
        })
        .fold(0.0, f64::max);
    let speeds: Vec<f64> = (0..=nv).map(|j| smax * j as f64 / nv as f64).collect();
    let ok = |p: &bomp::baselines::PathPoint, sd: f64, sdd: f64| {
        (0..n).all(|i| {
            (p.dq[i] * sd).abs() <= v[i] * (1.0 + 1e-12)
                && (p.dq[i] * sdd + p.ddq[i] * sd * sd).abs() <= a[i] * (1.0 + 1e-12)
        })
    };
    let mut cost = vec![f64::INFINITY; nv + 1];
    cost[0] = 0.0;
    for k in 0..ns {
        let mut next = vec![f64::INFINITY; nv + 1];
        for (j, &c) in cost.iter().enumerate() {
            if !c.is_finite() {
                continue;
            }
            let v0 = speeds[j];
            for (j2, &v1) in speeds.iter().enumerate() {
                if v0 + v1 <= 0.0 {
                    continue;
                }
                let sdd = (v1 * v1 - v0 * v0) / (2.0 * ds);
                if ok(&starts[k], v0, sdd) && ok(&ends[k], v1, sdd) {
                    let total = c + 2.0 * ds / (v0 + v1);
                    if total < next[j2] {
                        next[j2] = total;
                    }
                }
            }
        }
        cost = next;
    }
    cost[0]
}

#[test]
fn agrees_with_a_brute_force_phase_plane_search() {
    // (waypoints, velocity limits, acceleration limits, blend deviation)
    type Case = (Vec<Vec<f64>>, Vec<f64>, Vec<f64>, f64);
    let cases: Vec<Case> = vec![
        // an L with a generous blend
        (
            vec![vec![0.0, 0.0], vec![1.0, 0.0], vec![1.0, 1.0]],
            vec![1.0, 1.0],
            vec![2.0, 2.0],
            0.2,
        ),
        // a zigzag with unequal limits
        (
            vec![
                vec![0.0, 0.0],
                vec![0.8, 0.3],
                vec![0.4, 1.0],
                vec![1.2, 1.3],
            ],
            vec![1.5, 0.8],
            vec![3.0, 5.0],
            0.1,
        ),
        // three joints, velocity-limited cruise and a blended corner
        (
            vec![
                vec![0.0, 0.0, 0.0],
                vec![2.0, 1.0, 0.5],
                vec![2.5, 2.5, -0.5],
            ],
            vec![1.0, 1.2, 0.8],
            vec![6.0, 6.0, 6.0],
            0.15,
        ),
    ];
    for (k, (path, v, a, dev)) in cases.into_iter().enumerate() {
        let t = Totg::new(&path, &v, &a, &settings(dev)).unwrap();
        let bf = brute_force_time(&t, &v, &a, 120, 800);
        let rel = (t.duration() - bf).abs() / bf;
        assert!(
            rel < 0.03,
            "case {k}: TOTG {} s vs brute force {bf} s ({:.2} %)",
            t.duration(),
            100.0 * rel
        );
    }
}

#[test]
fn bad_input_is_an_error() {
    let ok = vec![vec![0.0, 0.0], vec![1.0, 1.0]];
    let (v, a) = ([1.0, 1.0], [1.0, 1.0]);
    let s = TotgSettings::default();
    let invalid = |r: Result<Totg, BaselineError>| matches!(r, Err(BaselineError::Invalid { .. }));
    assert!(invalid(Totg::new(&ok[..1], &v, &a, &s)));
    assert!(invalid(Totg::new::<Vec<f64>>(&[], &v, &a, &s)));
    assert!(invalid(Totg::new(
        &[vec![0.0, f64::NAN], vec![1.0, 1.0]],
        &v,
        &a,
        &s
    )));
    assert!(invalid(Totg::new(
        &[vec![0.0, 0.0], vec![1.0, f64::INFINITY]],
        &v,
        &a,
        &s
    )));
    assert!(invalid(Totg::new(&[vec![0.0, 0.0], vec![1.0]], &v, &a, &s)));
    assert!(invalid(Totg::new(&ok, &[1.0, 0.0], &a, &s)));
    assert!(invalid(Totg::new(&ok, &[1.0, -1.0], &a, &s)));
    assert!(invalid(Totg::new(&ok, &v, &[1.0, f64::NAN], &s)));
    assert!(invalid(Totg::new(&ok, &v, &[1.0], &s)));
    assert!(invalid(Totg::new(&ok, &v, &a, &settings(-0.1))));
    assert!(invalid(Totg::new(&ok, &v, &a, &settings(f64::NAN))));
    let coarse = TotgSettings {
        arc_resolution: 0.0,
        ..TotgSettings::default()
    };
    assert!(invalid(Totg::new(&ok, &v, &a, &coarse)));
    // all waypoints equal: a valid, zero-duration trajectory
    let t = Totg::new(&[vec![0.5, 0.5], vec![0.5, 0.5]], &v, &a, &s).unwrap();
    assert_eq!(t.duration(), 0.0);
    assert_eq!(t.state_at(1.0).q, vec![0.5, 0.5]);
}

#[test]
fn limits_hold_on_degenerate_paths() {
    // nearly repeated waypoints, near-reversals, tiny steps after large ones, limits spanning
    // three decades, every blend setting: no NaN, limits within 1e-6, the end reached
    let mut rng = bomp::scene::SplitMix64(99);
    for case in 0..1000 {
        let dof = 1 + (rng.next_u64() % 7) as usize;
        let points = 2 + (rng.next_u64() % 12) as usize;
        let scale = [1e-4, 1e-2, 0.3, 3.0, 30.0][(rng.next_u64() % 5) as usize];
        let mut path = vec![(0..dof).map(|_| rng.next_f64() - 0.5).collect::<Vec<f64>>()];
        for _ in 1..points {
            let last = path[path.len() - 1].clone();
            let prev = if path.len() >= 2 {
                path[path.len() - 2].clone()
            } else {
                last.iter().map(|x| x + 0.1).collect()
            };
            let next: Vec<f64> = match rng.next_u64() % 4 {
                0 => last
                    .iter()
                    .map(|x| x - scale * (rng.next_f64() - 0.5))
                    .collect(),
                1 => last
                    .iter()
                    .zip(&prev)
                    .map(|(l, p)| l + 0.5 * (p - l) + 1e-7 * (rng.next_f64() - 0.5))
                    .collect(),
                2 => last
                    .iter()
                    .map(|x| x + 1e-9 * (rng.next_f64() - 0.5))
                    .collect(),
                _ => last
                    .iter()
                    .map(|x| x + 0.01 * scale * (rng.next_f64() - 0.5))
                    .collect(),
            };
            path.push(next);
        }
        let v: Vec<f64> = (0..dof)
            .map(|_| 10f64.powf(3.0 * rng.next_f64() - 1.5))
            .collect();
        let a: Vec<f64> = (0..dof)
            .map(|_| 10f64.powf(3.0 * rng.next_f64() - 1.0))
            .collect();
        let s = TotgSettings {
            max_deviation: [0.0, 1e-6, 0.01, 0.1, 1.0][(rng.next_u64() % 5) as usize],
            arc_resolution: [0.005, 0.05, 0.5][(rng.next_u64() % 3) as usize],
        };
        let t = Totg::new(&path, &v, &a, &s).unwrap();
        let d = t.duration();
        assert!(d.is_finite(), "case {case}");
        let mut times: Vec<f64> = (0..=300).map(|k| d * k as f64 / 300.0).collect();
        for p in t.phase_pieces() {
            times.push(p.t_start);
            times.push(p.t_start + 0.5 * p.duration);
        }
        for &time in &times {
            let st = t.state_at(time);
            for i in 0..dof {
                assert!(st.q[i].is_finite(), "case {case}");
                assert!(st.v[i].abs() <= v[i] * (1.0 + 1e-6), "case {case}: v{i}");
                assert!(st.a[i].abs() <= a[i] * (1.0 + 1e-6), "case {case}: a{i}");
            }
        }
        let (e, last) = (t.state_at(d), &path[path.len() - 1]);
        for (x, y) in e.q.iter().zip(last) {
            assert!((x - y).abs() < 1e-7 * (1.0 + y.abs()), "case {case}");
        }
    }
}

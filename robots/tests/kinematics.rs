//! Forward kinematics, Jacobians and inverse kinematics: properties and differential oracles.

use approx::assert_relative_eq;
use bomp_robots::{DlsIk, DlsSettings, InverseKinematics, Robot, SerialChain, Ur5, UR5_URDF};
use nalgebra::{Isometry3, Point3, Vector3};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

fn runner(cases: u32) -> TestRunner {
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]))
}

fn q_strategy() -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(-3.0f64..3.0, 6)
}

fn pose_dist(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let dp = (a.translation.vector - b.translation.vector).norm();
    let dr = a.rotation.angle_to(&b.rotation);
    (dp, dr)
}

#[test]
fn urdf_chain_matches_k_crate() {
    let chain = SerialChain::from_urdf_str(UR5_URDF, "base_link", "tool0").unwrap();
    let kchain: k::Chain<f64> = urdf_rs_09::read_from_string(UR5_URDF).unwrap().into();
    let tool0 = kchain.find_link("tool0").expect("tool0 in k chain");
    let serial = k::SerialChain::from_end(tool0);
    runner(64)
        .run(&q_strategy(), |q| {
            serial.set_joint_positions_clamped(&q);
            serial.update_transforms();
            let t = serial.end_transform();
            let ours = chain.tip_pose(&q).unwrap();
            let kt = [
                t.translation.vector.x,
                t.translation.vector.y,
                t.translation.vector.z,
            ];
            let kq = [
                t.rotation.coords.x,
                t.rotation.coords.y,
                t.rotation.coords.z,
                t.rotation.coords.w,
            ];
            for (i, k) in kt.iter().enumerate() {
                prop_assert!((ours.translation.vector[i] - k).abs() < 1e-12);
            }
            let oq = ours.rotation.coords;
            let dot: f64 = (0..4).map(|i| oq[i] * kq[i]).sum();
            prop_assert!(
                dot.abs() > 1.0 - 1e-12,
                "rotation differs: {oq:?} vs {kq:?}"
            );
            Ok(())
        })
        .unwrap();
}

#[test]
fn dh_model_matches_urdf_chain() {
    let ur5 = Ur5::new();
    runner(256)
        .run(&q_strategy(), |q| {
            let (dp, dr) = pose_dist(&ur5.dh_tip_pose(&q).unwrap(), &ur5.tip_pose(&q).unwrap());
            prop_assert!(dp < 1e-12 && dr < 1e-9, "dp {dp} dr {dr}");
            Ok(())
        })
        .unwrap();
}

#[test]
fn ur5_zero_pose_is_the_datasheet_pose() {
    // At q = 0 the arm is stretched out along +x of base_link (−x of the DH base): the flange
    // sits at x = −(a2 + a3), y = d4 + d6, z = d1 − d5, pointing along +y.
    let ur5 = Ur5::new();
    let p = ur5.tip_pose(&[0.0; 6]).unwrap().translation.vector;
    assert_relative_eq!(p.x, 0.81725, epsilon = 1e-9);
    assert_relative_eq!(p.y, 0.19145, epsilon = 1e-9);
    assert_relative_eq!(p.z, -0.005491, epsilon = 1e-9);
}

#[test]
fn point_jacobian_matches_central_differences() {
    let ur5 = Ur5::new();
    let strategy = (
        q_strategy(),
        1usize..8,
        proptest::array::uniform3(-0.3f64..0.3),
    );
    runner(128)
        .run(&strategy, |(q, link, offset)| {
            // A point fixed in `link`'s frame.
            let mut poses = vec![Isometry3::identity(); ur5.num_links()];
            ur5.link_poses(&q, &mut poses).unwrap();
            let local = Point3::new(offset[0], offset[1], offset[2]);
            let p = poses[link] * local;
            let mut jac = vec![Vector3::zeros(); 6];
            ur5.point_jacobian(&q, link, &p, &mut jac).unwrap();
            let h = 1e-6;
            for j in 0..6 {
                let (mut qp, mut qm) = (q.clone(), q.clone());
                qp[j] += h;
                qm[j] -= h;
                ur5.link_poses(&qp, &mut poses).unwrap();
                let pp = poses[link] * local;
                ur5.link_poses(&qm, &mut poses).unwrap();
                let pm = poses[link] * local;
                let fd = (pp - pm) / (2.0 * h);
                prop_assert!(
                    (fd - jac[j]).norm() < 1e-8,
                    "link {link} joint {j}: fd {fd:?} analytic {:?}",
                    jac[j]
                );
            }
            Ok(())
        })
        .unwrap();
}

/// The Jacobians of several points of one link in one walk of the chain equal one
/// `point_jacobian` call per point, bit for bit (the planner relies on it: its collision
/// gradients must not change), and a wrong output size is an error.
#[test]
fn point_jacobians_equal_one_call_per_point() {
    let ur5 = Ur5::new();
    let strategy = (
        q_strategy(),
        0usize..8,
        proptest::collection::vec(proptest::array::uniform3(-1.0f64..1.0), 1..5),
    );
    runner(64)
        .run(&strategy, |(q, link, points)| {
            let points: Vec<Point3<f64>> = points
                .iter()
                .map(|p| Point3::new(p[0], p[1], p[2]))
                .collect();
            let mut many = vec![vec![Vector3::zeros(); 6]; points.len()];
            ur5.point_jacobians(&q, link, &points, &mut many).unwrap();
            for (p, jac) in points.iter().zip(&many) {
                let mut one = vec![Vector3::zeros(); 6];
                ur5.point_jacobian(&q, link, p, &mut one).unwrap();
                prop_assert_eq!(&one, jac);
            }
            Ok(())
        })
        .unwrap();
    let mut short = vec![vec![Vector3::zeros(); 5]];
    assert!(ur5
        .point_jacobians(&[0.0; 6], 3, &[Point3::origin()], &mut short)
        .is_err());
    let mut two = vec![vec![Vector3::zeros(); 6]; 2];
    assert!(ur5
        .point_jacobians(&[0.0; 6], 3, &[Point3::origin()], &mut two)
        .is_err());
}

#[test]
fn spatial_jacobian_matches_central_differences() {
    let chain = SerialChain::from_urdf_str(UR5_URDF, "base_link", "tool0").unwrap();
    runner(64)
        .run(&q_strategy(), |q| {
            let mut jac = vec![[0.0; 6]; 6];
            let tip = chain.tip_link();
            let pose = chain.spatial_jacobian(&q, tip, &mut jac).unwrap();
            let h = 1e-6;
            for j in 0..6 {
                let (mut qp, mut qm) = (q.clone(), q.clone());
                qp[j] += h;
                qm[j] -= h;
                let (pp, pm) = (chain.tip_pose(&qp).unwrap(), chain.tip_pose(&qm).unwrap());
                let v = (pp.translation.vector - pm.translation.vector) / (2.0 * h);
                let w = (pp.rotation * pm.rotation.inverse()).scaled_axis() / (2.0 * h);
                for r in 0..3 {
                    prop_assert!((v[r] - jac[j][r]).abs() < 1e-8);
                    prop_assert!((w[r] - jac[j][r + 3]).abs() < 1e-7);
                }
            }
            prop_assert!(pose_dist(&pose, &chain.tip_pose(&q).unwrap()).0 < 1e-15);
            Ok(())
        })
        .unwrap();
}

#[test]
fn ur5_ik_round_trips_every_solution() {
    let ur5 = Ur5::new();
    let total = std::cell::Cell::new(0usize);
    let found = std::cell::Cell::new(0usize);
    runner(256)
        .run(&q_strategy(), |q| {
            let pose = ur5.tip_pose(&q).unwrap();
            let sols = ur5.solve_all(&pose).unwrap();
            prop_assert!(!sols.is_empty());
            prop_assert!(sols.len() <= 8);
            for s in &sols {
                let (dp, dr) = pose_dist(&ur5.tip_pose(s).unwrap(), &pose);
                prop_assert!(
                    dp < 1e-9 && dr < 1e-9,
                    "solution {s:?} misses the pose by {dp} m, {dr} rad"
                );
            }
            // The sampled configuration itself is among the solutions (up to 2π); near a
            // singularity two branches merge and it may come out as its neighbour, so count.
            let wrapped = |d: f64| {
                (d + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
            };
            let closest = sols
                .iter()
                .map(|s| {
                    s.iter()
                        .zip(&q)
                        .map(|(a, b)| wrapped(a - b).abs())
                        .fold(0.0, f64::max)
                })
                .fold(f64::INFINITY, f64::min);
            if closest < 1e-6 {
                found.set(found.get() + 1);
            }
            total.set(total.get() + sols.len());
            Ok(())
        })
        .unwrap();
    let total = total.get();
    assert!(
        total > 256 * 6,
        "generic poses have 8 solutions; got {total} over 256 poses"
    );
    let found = found.get();
    assert!(
        found >= 250,
        "the sampled configuration came back for {found} of 256 poses"
    );
}

#[test]
fn ur5_elbow_up_choice() {
    let ur5 = Ur5::new();
    let reference = bomp_robots::UR5_REFERENCE_Q;
    assert!(
        ur5.is_elbow_up(&reference).unwrap(),
        "the reference posture is elbow-up"
    );
    let pose = ur5.tip_pose(&[0.2, -1.7, 1.6, -1.5, -1.57, 0.1]).unwrap();
    let q = ur5.solve_elbow_up_nearest(&pose, &reference).unwrap();
    assert!(ur5.is_elbow_up(&q).unwrap());
    let sols = ur5.solve_all(&pose).unwrap();
    let ups = sols.iter().filter(|s| ur5.is_elbow_up(s).unwrap()).count();
    assert!(
        ups >= 1 && ups < sols.len(),
        "both elbow branches exist: {ups} of {}",
        sols.len()
    );
}

#[test]
fn dls_ik_converges_on_the_ur5_chain() {
    let chain = SerialChain::from_urdf_str(UR5_URDF, "base_link", "tool0").unwrap();
    let ik = DlsIk::new(
        chain.clone(),
        DlsSettings {
            restarts: 8,
            ..DlsSettings::default()
        },
    );
    runner(24)
        .run(&q_strategy(), |q| {
            let pose = chain.tip_pose(&q).unwrap();
            let sols = ik.solve_all(&pose).unwrap();
            for s in &sols {
                let (dp, dr) = pose_dist(&chain.tip_pose(s).unwrap(), &pose);
                prop_assert!(dp < 1e-9 && dr < 1e-9);
            }
            Ok(())
        })
        .unwrap();
}

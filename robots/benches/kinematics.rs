//! UR5 kinematics kernels: FK of all links + tip Jacobian, and closed-form IK.

use std::hint::black_box;

use bomp_robots::{InverseKinematics, Robot, Ur5};
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Isometry3, Point3, Vector3};

fn kinematics(c: &mut Criterion) {
    let ur5 = Ur5::new();
    let q = [0.1, -1.9, 1.7, -1.4, -1.57, 0.2];
    let mut poses = [Isometry3::identity(); 8];
    let mut jac = [Vector3::zeros(); 6];
    c.bench_function("ur5_fk_all_links_plus_tip_jacobian", |b| {
        b.iter(|| {
            ur5.link_poses(black_box(&q), &mut poses).unwrap();
            let tip = Point3::from(poses[7].translation.vector);
            ur5.point_jacobian(black_box(&q), 7, &tip, &mut jac)
                .unwrap();
            black_box(&jac);
        })
    });
    c.bench_function("ur5_tip_pose", |b| {
        b.iter(|| black_box(ur5.tip_pose(black_box(&q)).unwrap()))
    });
    let pose = ur5.tip_pose(&q).unwrap();
    c.bench_function("ur5_closed_form_ik_all_solutions", |b| {
        b.iter(|| black_box(ur5.solve_all(black_box(&pose)).unwrap()))
    });
}

criterion_group!(benches, kinematics);
criterion_main!(benches);

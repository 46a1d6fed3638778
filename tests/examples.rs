//! Every example runs (compiled into this test, so `cargo test` runs them all).

#[path = "../examples/plan_one_pick.rs"]
mod plan_one_pick;

#[path = "../examples/custom_qp_backend.rs"]
mod custom_qp_backend;

#[path = "../examples/custom_warm_starter.rs"]
mod custom_warm_starter;

#[path = "../examples/custom_urdf_robot.rs"]
mod custom_urdf_robot;

#[path = "../examples/custom_bench_method.rs"]
mod custom_bench_method;

#[allow(dead_code)]
#[path = "../examples/link_capsules.rs"]
mod link_capsules;

#[test]
fn link_capsules_lists_the_ur5_forearm_and_wrists() {
    let lines = link_capsules::run(None).unwrap();
    for l in [
        "forearm_link",
        "wrist_1_link",
        "wrist_2_link",
        "wrist_3_link",
    ] {
        assert!(
            lines.iter().any(|x| x.starts_with(l)),
            "{l} missing: {lines:?}"
        );
    }
}

// (Its `main` parses the command line; the test calls `run`.)
#[cfg(feature = "learned")]
#[allow(dead_code)]
#[path = "../examples/learned_warm_start.rs"]
mod learned_warm_start;

#[cfg(feature = "learned")]
#[test]
fn learned_warm_start_runs() {
    learned_warm_start::run(None).unwrap();
}

#[test]
fn plan_one_pick_runs() {
    plan_one_pick::main().unwrap();
}

#[test]
fn custom_qp_backend_runs() {
    custom_qp_backend::main().unwrap();
}

#[test]
fn custom_warm_starter_runs() {
    custom_warm_starter::main().unwrap();
}

#[test]
fn custom_urdf_robot_runs() {
    custom_urdf_robot::main().unwrap();
}

#[test]
fn custom_bench_method_runs() {
    custom_bench_method::main().unwrap();
}

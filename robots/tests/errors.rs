//! Bad input gets a clear error, never a panic.

use bomp_robots::{
    InverseKinematics, Robot, RobotError, RobotKind, RobotSpec, SerialChain, Ur5, UR5_URDF,
};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

const TWO_LINK: &str = r#"<robot name="two">
  <link name="a"/><link name="b"/><link name="c"/>
  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j2" type="JOINT2"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>"#;

#[test]
fn malformed_urdf_is_a_parse_error() {
    let err = SerialChain::from_urdf_str("<robot name='x'><link name='a'>", "a", "a").unwrap_err();
    assert!(matches!(err, RobotError::UrdfParse { .. }), "{err}");
    assert!(err.to_string().contains("could not be parsed"));
}

#[test]
fn missing_link_names_the_link_and_the_choices() {
    let err = SerialChain::from_urdf_str(UR5_URDF, "base_link", "flange").unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, RobotError::MissingLink { .. }));
    assert!(msg.contains("'flange'") && msg.contains("tool0"), "{msg}");
}

#[test]
fn no_path_from_base_to_tip() {
    let err = SerialChain::from_urdf_str(UR5_URDF, "tool0", "base_link").unwrap_err();
    assert!(matches!(err, RobotError::NoPath { .. }), "{err}");
}

#[test]
fn unsupported_joint_type_is_named() {
    for kind in ["floating", "planar"] {
        let urdf = TWO_LINK.replace("JOINT2", kind);
        let err = SerialChain::from_urdf_str(&urdf, "a", "c").unwrap_err();
        match err {
            RobotError::UnsupportedJoint { joint, kind: k } => {
                assert_eq!(joint, "j2");
                assert_eq!(k, kind);
            }
            other => panic!("expected UnsupportedJoint, got {other}"),
        }
    }
    // the supported prefix still works
    let urdf = TWO_LINK.replace("JOINT2", "prismatic");
    let chain = SerialChain::from_urdf_str(&urdf, "a", "c").unwrap();
    assert_eq!(chain.dof(), 2);
}

#[test]
fn a_loop_is_rejected() {
    let urdf = r#"<robot name="loop">
      <link name="a"/><link name="b"/>
      <joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>
      <joint name="j2" type="fixed"><parent link="b"/><child link="a"/></joint>
    </robot>"#;
    let err = SerialChain::from_urdf_str(urdf, "a", "b").unwrap_err();
    assert!(matches!(err, RobotError::Loop { .. }), "{err}");
    let urdf2 = r#"<robot name="twoparents">
      <link name="a"/><link name="b"/><link name="c"/>
      <joint name="j1" type="fixed"><parent link="a"/><child link="c"/></joint>
      <joint name="j2" type="fixed"><parent link="b"/><child link="c"/></joint>
    </robot>"#;
    let err = SerialChain::from_urdf_str(urdf2, "a", "c").unwrap_err();
    assert!(
        matches!(err, RobotError::Loop { ref link } if link == "c"),
        "{err}"
    );
}

#[test]
fn zero_axis_is_rejected() {
    let urdf = TWO_LINK.replace("JOINT2", "revolute").replacen(
        "axis xyz=\"0 0 1\"",
        "axis xyz=\"0 0 0\"",
        1,
    );
    let err = SerialChain::from_urdf_str(&urdf, "a", "c").unwrap_err();
    assert!(matches!(err, RobotError::BadAxis { .. }), "{err}");
}

#[test]
fn nan_and_wrong_length_q() {
    let ur5 = Ur5::new();
    let err = ur5
        .tip_pose(&[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0])
        .unwrap_err();
    assert!(
        matches!(err, RobotError::NonFinite { what: "q", index: 1, value } if value.is_nan()),
        "{err}"
    );
    assert!(err.to_string().contains("q[1]"));
    let err = ur5.tip_pose(&[0.0; 5]).unwrap_err();
    assert_eq!(
        err,
        RobotError::WrongLength {
            what: "q",
            expected: 6,
            got: 5
        }
    );
    let mut out = vec![Vector3::zeros(); 6];
    let err = ur5
        .point_jacobian(&[0.0; 6], 99, &Point3::origin(), &mut out)
        .unwrap_err();
    assert!(matches!(err, RobotError::LinkIndex { index: 99, .. }));
}

/// `point_jacobians` names a wrong output size the same way for a chain (which walks its joints
/// once) and for the trait's default (point by point): too few outputs, or one of too few columns.
#[test]
fn point_jacobians_wrong_output_sizes() {
    /// A robot that keeps the trait's default `point_jacobians`.
    struct Default(Ur5);
    impl Robot for Default {
        fn name(&self) -> &str {
            "default-jacobians"
        }
        fn dof(&self) -> usize {
            self.0.dof()
        }
        fn joint_names(&self) -> &[String] {
            self.0.joint_names()
        }
        fn link_names(&self) -> &[String] {
            self.0.link_names()
        }
        fn limits(&self) -> &bomp_robots::JointLimits {
            self.0.limits()
        }
        fn link_poses(&self, q: &[f64], out: &mut [Isometry3<f64>]) -> Result<(), RobotError> {
            self.0.link_poses(q, out)
        }
        fn tip_pose(&self, q: &[f64]) -> Result<Isometry3<f64>, RobotError> {
            self.0.tip_pose(q)
        }
        fn point_jacobian(
            &self,
            q: &[f64],
            link: usize,
            point_world: &Point3<f64>,
            out: &mut [Vector3<f64>],
        ) -> Result<(), RobotError> {
            self.0.point_jacobian(q, link, point_world, out)
        }
    }
    let points = [Point3::new(0.3, 0.1, 0.2), Point3::new(0.4, 0.0, 0.1)];
    let robots: [Box<dyn Robot>; 2] = [Box::new(Ur5::new()), Box::new(Default(Ur5::new()))];
    for robot in &robots {
        let mut one = vec![vec![Vector3::zeros(); 6]];
        let err = robot
            .point_jacobians(&[0.0; 6], 6, &points, &mut one)
            .unwrap_err();
        assert_eq!(
            err,
            RobotError::WrongLength {
                what: "jacobians output",
                expected: 2,
                got: 1
            }
        );
        let mut short = vec![vec![Vector3::zeros(); 6], vec![Vector3::zeros(); 5]];
        let err = robot
            .point_jacobians(&[0.0; 6], 6, &points, &mut short)
            .unwrap_err();
        assert_eq!(
            err,
            RobotError::WrongLength {
                what: "jacobian output",
                expected: 6,
                got: 5
            }
        );
        let mut good = vec![vec![Vector3::zeros(); 6]; 2];
        robot
            .point_jacobians(&[0.1; 6], 6, &points, &mut good)
            .unwrap();
        assert!(good[1].iter().any(|c| c.norm() > 1e-3));
    }
}

#[test]
fn unreachable_pose_says_why() {
    let ur5 = Ur5::new();
    let far = Isometry3::from_parts(Translation3::new(2.0, 0.0, 0.3), UnitQuaternion::identity());
    let err = ur5.solve_all(&far).unwrap_err();
    assert!(matches!(err, RobotError::Unreachable { .. }), "{err}");
    assert!(err.to_string().contains("out of reach"), "{err}");
    let nan = Isometry3::from_parts(
        Translation3::new(f64::NAN, 0.0, 0.3),
        UnitQuaternion::identity(),
    );
    assert!(matches!(
        ur5.solve_all(&nan).unwrap_err(),
        RobotError::NonFinite { .. }
    ));
}

#[test]
fn robot_spec_errors() {
    let spec = RobotSpec {
        model: RobotKind::urdf(),
        ..RobotSpec::default()
    };
    let err = spec.load(std::path::Path::new(".")).unwrap_err();
    assert!(err.to_string().contains("robot.urdf"), "{err}");
    let spec: Result<RobotSpec, _> = toml::from_str("model = \"ur5\"\nbogus = 1\n");
    assert!(spec.unwrap_err().to_string().contains("bogus"));
    let spec: RobotSpec = toml::from_str("[limits]\nvelocity = [1, 1, 1]\n").unwrap();
    let err = spec.load(std::path::Path::new(".")).unwrap_err();
    assert!(
        matches!(
            err,
            RobotError::WrongLength {
                what: "limits.velocity",
                expected: 6,
                got: 3
            }
        ),
        "{err}"
    );
    let spec: RobotSpec = toml::from_str("[limits]\njerk = [1, 1, 1, 1, 1, -1]\n").unwrap();
    assert!(matches!(
        spec.load(std::path::Path::new(".")).unwrap_err(),
        RobotError::BadLimits { joint: 5, .. }
    ));
}

/// A workcell may name a model a registry knows; an unknown one names the known ones.
#[test]
fn models_come_from_a_registry() {
    use bomp_robots::{Arm, ArmRegistry};
    let spec: RobotSpec = toml::from_str("model = \"ur5-slow\"\n").unwrap();
    let err = spec.load(std::path::Path::new(".")).unwrap_err();
    assert!(
        err.to_string().contains("unknown robot.model 'ur5-slow'")
            && err.to_string().contains("ur5, urdf"),
        "{err}"
    );
    fn slow(_: &RobotSpec, _: &std::path::Path) -> Result<Box<dyn Arm>, RobotError> {
        let mut limits = bomp_robots::JointLimits::ur5();
        limits.velocity = vec![0.5; 6];
        Ok(Box::new(Ur5::with_limits(limits)?))
    }
    let mut registry = ArmRegistry::default();
    registry.register("ur5-slow", slow);
    assert_eq!(registry.names(), ["ur5", "urdf", "ur5-slow"]);
    let (robot, reference) = spec
        .load_with(&registry, std::path::Path::new("."))
        .unwrap();
    assert_eq!(robot.limits().velocity, vec![0.5; 6]);
    // the UR5's own reference posture and elbow-up preference come with it
    assert_eq!(reference, bomp_robots::UR5_REFERENCE_Q.to_vec());
    assert_eq!(robot.arm().elbow_up(&reference), Some(true));
    assert_eq!(robot.clone().dof(), 6);
}

<?xml version="1.0"?>
<!--
  UR10 (CB3) kinematic model for bomp, written from Universal Robots' published DH parameters
  (d1 = 0.1273, a2 = -0.612, a3 = -0.5723, d4 = 0.163941, d5 = 0.1157, d6 = 0.0922 m) and joint
  limits (position +-2 pi, elbow +-pi; velocity 120 deg/s for the base and shoulder, 180 deg/s
  for the elbow and wrists). Joint and link names follow the ROS ur_description package.
  Offsets in the ur_description layout: shoulder offset 0.220941 - elbow offset 0.1719 + wrist
  offset 0.1149 = d4.
  Collision geometry: primitive cylinders written from UR's published outer dimensions, rounded
  up: base diameter 0.19 m, joint housings of diameter 0.16 m (shoulder), 0.15 m (elbow) and
  0.10 m (wrists), tubes of diameter 0.12 m (upper arm) and 0.10 m (forearm). In each link's
  frame: the upper arm and forearm run along z, the shoulder-lift and elbow axes are y, wrist 1
  and wrist 3 turn about y, wrist 2 about z; tool0 is 0.0922 m along wrist 3's y. No inertia or
  visuals.
-->
<robot name="ur10">
  <link name="base_link">
    <collision><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.095" length="0.10"/></geometry></collision>
  </link>
  <link name="shoulder_link">
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.19"/></geometry></collision>
  </link>
  <link name="upper_arm_link">
    <collision><origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.08" length="0.19"/></geometry></collision>
    <collision><origin xyz="0 0 0.306" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.612"/></geometry></collision>
  </link>
  <link name="forearm_link">
    <collision><origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.075" length="0.17"/></geometry></collision>
    <collision><origin xyz="0 0 0.28615" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.5723"/></geometry></collision>
  </link>
  <link name="wrist_1_link">
    <collision><origin xyz="0 0.02745 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.05" length="0.1749"/></geometry></collision>
  </link>
  <link name="wrist_2_link">
    <collision><origin xyz="0 0 0.02785" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.1757"/></geometry></collision>
  </link>
  <link name="wrist_3_link">
    <collision><origin xyz="0 0.0286 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.05" length="0.1272"/></geometry></collision>
  </link>
  <link name="tool0"/>

  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.1273" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="330.0" velocity="2.0943951023931953"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0.220941 0" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="330.0" velocity="2.0943951023931953"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0 -0.1719 0.612" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150.0" velocity="3.141592653589793"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="0 0 0.5723" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="56.0" velocity="3.141592653589793"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0.1149 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="56.0" velocity="3.141592653589793"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.1157" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="56.0" velocity="3.141592653589793"/>
  </joint>
  <joint name="wrist_3_link-tool0_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0.0922 0" rpy="-1.5707963267948966 0 0"/>
  </joint>
</robot>

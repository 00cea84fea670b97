<?xml version="1.0"?>
<!--
  Unimation PUMA 560, six revolute joints, rigid links (scara_drake.arm's six-axis example).

  Source of the numbers: the PUMA 560 model of Peter Corke's Robotics Toolbox
  (petercorke/robotics-toolbox-python, roboticstoolbox/models/DH/Puma560.py), whose
  dynamic parameters are those of B. Armstrong, O. Khatib and J. Burdick, "The explicit
  dynamic model and inertial parameters of the PUMA 560 arm", Proc. IEEE ICRA 1986,
  pp. 510-518, as collected in P. Corke and B. Armstrong-Helouvry, "A search for consensus
  among model parameters reported for the PUMA 560 robot", Proc. IEEE ICRA 1994,
  pp. 1608-1613 (kinematics: standard Denavit-Hartenberg; joint limits: Wang and Chen 1991).
  Only the published numbers are used; this file was written from them.

  Standard DH (d, a, alpha) [m, rad]: 1 (0.672, 0, pi/2), 2 (0, 0.4318, 0),
  3 (0.15005, 0.0203, -pi/2), 4 (0.4318, 0, pi/2), 5 (0, 0, -pi/2), 6 (0, 0, 0).
  Link i's inertial data (mass m, COM r and central inertia diag(Ixx, Iyy, Izz) in DH frame
  {i}) as published:
    1: m 0 (see below), r 0, I (0, 0.35, 0)       2: m 17.4, r (-0.3638, 0.006, 0.2275),
    I (0.13, 0.524, 0.539)                        3: m 4.8, r (-0.0203, -0.0141, 0.070),
    I (0.066, 0.086, 0.0125) (see below)          4: m 0.82, r (0, 0.019, 0),
    I (1.8e-3, 1.3e-3, 1.8e-3)                    5: m 0.34, r 0, I (0.3e-3, 0.4e-3, 0.3e-3)
    6: m 0.09, r (0, 0, 0.032), I (0.15e-3, 0.15e-3, 0.04e-3).

  Conversion to URDF: link "linkI"'s frame is DH frame {I-1} turned by joint I about its z;
  joint I's origin is the fixed part Tz(d) Tx(a) Rx(alpha) of DH row I-1, and link I's
  inertial origin is DH frame {I} in link I's frame (xyz = (a, 0, d) + Rx(alpha) r,
  rpy = (alpha, 0, 0)). q = 0 is the toolbox's zero angles (qz, the "L" pose).

  Our changes, both forced by the checks of scara_drake.arm (positive mass, Drake's
  triangle inequality), and both stated here:
  * link 1: Armstrong found no mass for it; its COM lies on joint 1's fixed vertical axis,
    so its mass and its moments about the other two axes do not enter the dynamics. We set
    m1 = 1.0 kg and Ixx = Izz = 0.2 kg m^2 (Iyy = 0.35 about the axis, as published).
  * link 3: the published moments (0.066, 0.086, 0.0125) break the triangle inequality
    (Iyy = 0.086 > Ixx + Izz = 0.0785); we use Izz = 0.0205 (0.086 <= 0.0865).
  Not modelled: the motors' armature inertia and gear ratios (reflected inertia), friction.
  Effort and velocity limits are placeholders (URDF requires them), not PUMA data.
  Gravity: -9.81 m/s^2 along the base's z (up).
-->
<robot name="puma560">
  <link name="world"/>
  <link name="base_link"/>
  <joint name="base_weld" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.0 0.0 0.672" rpy="1.5707963267948966 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.2" iyy="0.35" izz="0.2" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.0 0 0.0" rpy="0.0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.792526803190927" upper="2.792526803190927" effort="1000" velocity="10"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.068 0.006 0.2275" rpy="0.0 0 0"/>
      <mass value="17.4"/>
      <inertia ixx="0.13" iyy="0.524" izz="0.539" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.0 0 0.672" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.7853981633974483" upper="3.9269908169872414" effort="1000" velocity="10"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.0 0.07 0.16415" rpy="-1.5707963267948966 0 0"/>
      <mass value="4.8"/>
      <inertia ixx="0.066" iyy="0.086" izz="0.0205" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.4318 0 0.0" rpy="0.0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.9269908169872414" upper="0.7853981633974483" effort="1000" velocity="10"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0.0 0.0 0.45080000000000003" rpy="1.5707963267948966 0 0"/>
      <mass value="0.82"/>
      <inertia ixx="0.0018" iyy="0.0013" izz="0.0018" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.0203 0 0.15005" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.9198621771937625" upper="2.9670597283903604" effort="1000" velocity="10"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0.0 0.0 0.0" rpy="-1.5707963267948966 0 0"/>
      <mass value="0.34"/>
      <inertia ixx="0.0003" iyy="0.0004" izz="0.0003" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0.0 0 0.4318" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7453292519943295" upper="1.7453292519943295" effort="1000" velocity="10"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0.0 0.0 0.032" rpy="0.0 0 0"/>
      <mass value="0.09"/>
      <inertia ixx="0.00015" iyy="0.00015" izz="4e-05" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0.0 0 0.0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.642575810304916" upper="4.642575810304916" effort="1000" velocity="10"/>
  </joint>
</robot>

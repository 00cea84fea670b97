<?xml version="1.0"?>
<!--
  A small 4-joint test arm for tests/test_arm.py (the batched worst case against a brute-force
  enumeration): a vertical prismatic stage, then three revolute joints about z, y and x with
  offsets, so that gravity, prismatic and out-of-plane couplings all appear. Numbers are
  made up; COMs off the link lines and products of inertia non-zero on purpose. The root
  link has no joint to "world": the URDF convention makes it the fixed base.
-->
<robot name="four_link">
  <link name="base">
    <inertial><mass value="10.0"/><inertia ixx="0.5" iyy="0.5" izz="0.5" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="slider">
    <inertial>
      <origin xyz="0.01 -0.02 0.05" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.04" iyy="0.05" izz="0.03" ixy="0.002" ixz="0" iyz="0.001"/>
    </inertial>
  </link>
  <joint name="lift" type="prismatic">
    <parent link="base"/><child link="slider"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="0.5" effort="100" velocity="1"/>
  </joint>
  <link name="arm1">
    <inertial>
      <origin xyz="0.15 0.02 0.01" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.004" iyy="0.02" izz="0.021" ixy="0.001" ixz="0.0005" iyz="0"/>
    </inertial>
  </link>
  <joint name="swing" type="revolute">
    <parent link="slider"/><child link="arm1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="100" velocity="3"/>
  </joint>
  <link name="arm2">
    <inertial>
      <origin xyz="0.12 0 -0.01" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.002" iyy="0.011" izz="0.01" ixy="0" ixz="0.0008" iyz="0.0003"/>
    </inertial>
  </link>
  <joint name="pitch" type="revolute">
    <parent link="arm1"/><child link="arm2"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="50" velocity="3"/>
  </joint>
  <link name="hand">
    <inertial>
      <origin xyz="0.04 0.01 0.02" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0012" iyy="0.001" izz="0.0009" ixy="0.0001" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="roll" type="revolute">
    <parent link="arm2"/><child link="hand"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="20" velocity="5"/>
  </joint>
  <link name="tool0"/>
  <joint name="tool_weld" type="fixed">
    <parent link="hand"/><child link="tool0"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>
</robot>

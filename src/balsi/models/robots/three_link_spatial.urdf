<?xml version="1.0"?>
<!-- A spatial three-joint arm (revolute, revolute, prismatic: a spherical-coordinates arm).
     Centres of mass off the links' axes, non-diagonal inertias and rotated joint frames, so
     that every term of the rigid-body dynamics shows up. Masses in kg, lengths in m. -->
<robot name="three_link_spatial">
  <link name="base_link"/>
  <joint name="waist" type="revolute">
    <parent link="base_link"/>
    <child link="turret"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1416" upper="3.1416" effort="80" velocity="3"/>
  </joint>
  <link name="turret">
    <inertial>
      <origin xyz="0.02 -0.01 0.08" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.020" ixy="0.001" ixz="-0.002" iyy="0.022" iyz="0.0015" izz="0.015"/>
    </inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="turret"/>
    <child link="boom"/>
    <origin xyz="0.05 0 0.15" rpy="0.1 0 0.2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="80" velocity="3"/>
  </joint>
  <link name="boom">
    <inertial>
      <origin xyz="0.03 0.02 0.25" rpy="0.2 -0.1 0.3"/>
      <mass value="2.5"/>
      <inertia ixx="0.060" ixy="0.002" ixz="0.001" iyy="0.058" iyz="-0.003" izz="0.008"/>
    </inertial>
  </link>
  <joint name="extension" type="prismatic">
    <parent link="boom"/>
    <child link="slider"/>
    <origin xyz="0 0.04 0.45" rpy="0 0 0.5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.2" upper="0.3" effort="200" velocity="1"/>
  </joint>
  <link name="slider">
    <inertial>
      <origin xyz="0.01 -0.02 0.12" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.012" ixy="-0.0005" ixz="0.0004" iyy="0.011" iyz="0.0006" izz="0.002"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="slider"/>
    <child link="tool"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>

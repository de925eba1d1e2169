<?xml version="1.0"?>
<!-- A six-joint arm with the kinematic layout, link lengths and masses of a UR5 (after the
     values published in Universal Robots' ur_description), written for balsi's tests and
     examples. The centres of mass sit slightly off the links' axes and the inertias are
     full, physically consistent tensors, so no parameter vanishes by symmetry.
     A massless frame tool0 at the flange is where payloads go. Masses in kg, lengths in m. -->
<robot name="ur5_like">
  <link name="base_link"/>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.089159" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="150" velocity="3.15"/>
  </joint>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0.002 0.004 0.001" rpy="0 0 0"/>
      <mass value="3.7"/>
      <inertia ixx="0.0103" ixy="0.0001" ixz="0.0002" iyy="0.0102" iyz="-0.0001" izz="0.0067"/>
    </inertial>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0.13585 0" rpy="0 1.570796326795 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="150" velocity="3.15"/>
  </joint>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="0.003 -0.006 0.28" rpy="0 0 0"/>
      <mass value="8.393"/>
      <inertia ixx="0.2269" ixy="0.0004" ixz="-0.0012" iyy="0.2265" iyz="0.0009" izz="0.0151"/>
    </inertial>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0 -0.1197 0.425" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="150" velocity="3.15"/>
  </joint>
  <link name="forearm_link">
    <inertial>
      <origin xyz="-0.002 0.003 0.25" rpy="0 0 0"/>
      <mass value="2.275"/>
      <inertia ixx="0.0494" ixy="-0.0002" ixz="0.0003" iyy="0.0493" iyz="0.0005" izz="0.0041"/>
    </inertial>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="0 0 0.39225" rpy="0 1.570796326795 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="28" velocity="3.2"/>
  </joint>
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0.001 0.093 0.002" rpy="0 0 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.0026" ixy="0.0001" ixz="0.0001" iyy="0.0022" iyz="-0.0001" izz="0.0025"/>
    </inertial>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0.093 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="28" velocity="3.2"/>
  </joint>
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="-0.001 0.002 0.0946" rpy="0 0 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.0025" ixy="-0.0001" ixz="0.0001" iyy="0.0026" iyz="0.0001" izz="0.0022"/>
    </inertial>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.09465" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="28" velocity="3.2"/>
  </joint>
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0.001 0.065 -0.001" rpy="0 0 0"/>
      <mass value="0.1879"/>
      <inertia ixx="0.00012" ixy="0.000005" ixz="0.000003" iyy="0.00018" iyz="-0.000004" izz="0.00012"/>
    </inertial>
  </link>
  <joint name="tool0_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0.0823 0" rpy="-1.570796326795 0 0"/>
  </joint>
  <link name="tool0"/>
</robot>

<?xml version="1.0"?>
<!-- The drive of tests/fmu_sources/Drive as a one-joint robot: a shaft turning about z with
     J = 0.2 kg m^2 about its axis and a viscous damper d = 0.05 N m s/rad to ground
     (<dynamics damping>). Gravity along the axis does no work. -->
<robot name="drive">
  <link name="base"/>
  <link name="shaft">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.15" ixy="0" ixz="0" iyy="0.15" iyz="0" izz="0.2"/>
    </inertial>
  </link>
  <joint name="drive" type="continuous">
    <parent link="base"/>
    <child link="shaft"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>
</robot>

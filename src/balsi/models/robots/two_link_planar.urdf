<?xml version="1.0"?>
<!-- The planar two-link arm of the source paper (balsi.models.TwoLinkArm defaults):
     m1 = 1 kg, l1 = 1 m, lc1 = 0.5 m, I1 = 0.12 kg m^2 (about the centre of mass);
     link 2 with its payload: me = 2 kg, lce = 0.6 m, Ie = 0.25 kg m^2, delta_e = 0.
     Both joints turn about z; the arm moves in the x-y plane. Gravity is not part of a URDF:
     load with gravity=(0, 9.81, 0) for the paper's eq. (45) (gravity along +y), or
     gravity=(0, -9.81, 0) for the usual picture. Ixx and Iyy do not affect planar motion;
     they are chosen so that each link is a physically consistent rigid body. -->
<robot name="two_link_planar">
  <link name="base"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="100" velocity="10"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.12" iyz="0" izz="0.12"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="100" velocity="10"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.6 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.25" iyz="0" izz="0.25"/>
    </inertial>
  </link>
</robot>

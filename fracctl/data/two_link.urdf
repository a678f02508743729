<?xml version="1.0" encoding="utf-8"?>
<!-- The paper's two-link arm (section 7, eq 52) as a URDF: l1 = l2 = 1 m, lc1 = lc2 = 0.5 m,
     m1 = 15 kg, m2 = 6 kg, I1 = 5 kg m^2, I2 = 2 kg m^2 about the joint axes.  The arm moves
     in the vertical x-z plane of the base (z up, gravity -z): both joints turn about -y, so a
     positive angle lifts the link from +x towards +z, and the paper's (x, y) are the base's
     (x, z) (from_urdf(..., task="xz")).  The inertias about the other two axes are set equal
     to the planar one (they carry no load in planar motion). -->
<robot name="two_link">
  <link name="base_link"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159265359" upper="3.14159265359" effort="1000" velocity="10"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="15.0"/>
      <inertia ixx="5.0" ixy="0" ixz="0" iyy="5.0" iyz="0" izz="5.0"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159265359" upper="3.14159265359" effort="1000" velocity="10"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="6.0"/>
      <inertia ixx="2.0" ixy="0" ixz="0" iyy="2.0" iyz="0" izz="2.0"/>
    </inertial>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>

<?xml version="1.0"?>
<!-- A planar two-link arm for tests of Robot.from_urdf: limits and <dynamics damping friction> tags.
     Joint 1: friction 0.7 N·m, damping 0.3 N·m·s/rad; joint 2: friction 0.2, damping 0.05. -->
<robot name="two_link_friction">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="0.0833333" iyz="0" izz="0.0833333"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="0.0833333" iyz="0" izz="0.0833333"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28" upper="6.28" effort="20" velocity="5.0"/>
    <dynamics damping="0.3" friction="0.7"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28" upper="6.28" effort="10" velocity="6.0"/>
    <dynamics damping="0.05" friction="0.2"/>
  </joint>
</robot>

<?xml version="1.0"?>
<!-- tilt7: a test robot for tests/dynamics/test_chain.py. A mount that translates in x and y and tilts about an
     unaligned axis (0.6 0.8 0), then 7 arm joints: revolute about x, y, z and an unaligned axis (1 0 1, not unit
     as written), one prismatic about an unaligned axis, rotated joint origins, inertias with products of inertia
     in rotated inertial frames, a fixed link merged into its parent and a rotated tool frame. SI units. -->
<robot name="tilt7">
  <link name="world"/>
  <joint name="base_x" type="prismatic">
    <parent link="world"/><child link="sled_x"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.1" effort="0" velocity="10"/>
  </joint>
  <link name="sled_x">
    <inertial><origin xyz="0.01 0 0" rpy="0 0 0"/><mass value="5.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.07"/></inertial>
  </link>
  <joint name="base_y" type="prismatic">
    <parent link="sled_x"/><child link="sled_y"/>
    <origin xyz="0 0 0.02" rpy="0 0 0.1"/><axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="0.1" effort="0" velocity="10"/>
  </joint>
  <link name="sled_y">
    <inertial><origin xyz="0 0.02 0.01" rpy="0.1 0 0"/><mass value="3.0"/>
      <inertia ixx="0.03" ixy="0.001" ixz="0" iyy="0.03" iyz="0" izz="0.04"/></inertial>
  </link>
  <joint name="base_tilt" type="revolute">
    <parent link="sled_y"/><child link="plate"/>
    <origin xyz="0.01 0 0.05" rpy="0 0 0"/><axis xyz="0.6 0.8 0"/>
    <limit lower="-0.1" upper="0.1" effort="0" velocity="10"/>
  </joint>
  <link name="plate">
    <inertial><origin xyz="0.02 -0.01 0.03" rpy="0 0.2 0"/><mass value="2.0"/>
      <inertia ixx="0.02" ixy="0.002" ixz="-0.001" iyy="0.025" iyz="0.001" izz="0.03"/></inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="plate"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0.1 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <link name="l1">
    <inertial><origin xyz="0 0.01 0.08" rpy="0 0 0.3"/><mass value="3.0"/>
      <inertia ixx="0.03" ixy="0.001" ixz="0.002" iyy="0.028" iyz="-0.001" izz="0.012"/></inertial>
  </link>
  <joint name="j2" type="continuous">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.18" rpy="0 0 0"/><axis xyz="0 1 0"/>
  </joint>
  <link name="l2">
    <inertial><origin xyz="0.01 0 0.1" rpy="0 0 0"/><mass value="2.5"/>
      <inertia ixx="0.025" ixy="0" ixz="0.001" iyy="0.024" iyz="0" izz="0.008"/></inertial>
  </link>
  <joint name="j3" type="prismatic">
    <parent link="l2"/><child link="l3"/>
    <origin xyz="0 0 0.22" rpy="0 0.2 0"/><axis xyz="0 0.28 0.96"/>
    <limit lower="-0.1" upper="0.1" effort="50" velocity="1"/>
  </joint>
  <link name="l3">
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="1.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.011" iyz="0.0005" izz="0.004"/></inertial>
  </link>
  <joint name="j4" type="revolute">
    <parent link="l3"/><child link="l4"/>
    <origin xyz="0 0 0.12" rpy="0 0 0.4"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <link name="l4">
    <inertial><origin xyz="0 0.02 0.09" rpy="0.2 0.1 0"/><mass value="1.8"/>
      <inertia ixx="0.012" ixy="0.0005" ixz="0" iyy="0.013" iyz="0" izz="0.005"/></inertial>
  </link>
  <joint name="j5" type="revolute">
    <parent link="l4"/><child link="l5"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <link name="l5">
    <inertial><origin xyz="0 0 0.06" rpy="0 0 0"/><mass value="1.2"/>
      <inertia ixx="0.006" ixy="0" ixz="0" iyy="0.006" iyz="0" izz="0.003"/></inertial>
  </link>
  <joint name="l5_fixed" type="fixed">
    <parent link="l5"/><child link="l5_block"/>
    <origin xyz="0.03 0 0.1" rpy="0 0.5 0"/>
  </joint>
  <link name="l5_block">
    <inertial><origin xyz="0.01 0 0" rpy="0 0 0"/><mass value="0.4"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="j6" type="revolute">
    <parent link="l5"/><child link="l6"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <link name="l6">
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="0.9"/>
      <inertia ixx="0.003" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.0015"/></inertial>
  </link>
  <joint name="j7" type="revolute">
    <parent link="l6"/><child link="l7"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="1 0 1"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/>
  </joint>
  <link name="l7">
    <inertial><origin xyz="0.01 0.01 0.03" rpy="0 0 0"/><mass value="0.6"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.0012" iyz="0" izz="0.0008"/></inertial>
  </link>
  <joint name="tool_fixed" type="fixed">
    <parent link="l7"/><child link="tool"/>
    <origin xyz="0 0.02 0.1" rpy="0.3 -0.2 0.1"/>
  </joint>
  <link name="tool"/>
</robot>

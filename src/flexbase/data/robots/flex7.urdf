<?xml version="1.0"?>
<!-- flex7: a 7-joint arm (link masses and inertias of the order of a 7 kg-payload
     industrial arm, alternating z/y axes, joint frames aligned at zero) on an elastic mount
     that translates in x and y and tilts about x and y: joints mount_x, mount_y, mount_rx,
     mount_ry. SI units. Written for flexbase (src/flexbase/data/robots/flex7.toml). -->
<robot name="flex7">
  <link name="world"/>
  <joint name="mount_x" type="prismatic">
    <parent link="world"/>
    <child link="carriage_x"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.1" effort="0" velocity="10"/>
  </joint>
  <link name="carriage_x">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.04" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.04"/>
    </inertial>
  </link>
  <joint name="mount_y" type="prismatic">
    <parent link="carriage_x"/>
    <child link="carriage_y"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="0.1" effort="0" velocity="10"/>
  </joint>
  <link name="carriage_y">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.04" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.04"/>
    </inertial>
  </link>
  <joint name="mount_rx" type="revolute">
    <parent link="carriage_y"/>
    <child link="gimbal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.1" effort="0" velocity="10"/>
  </joint>
  <link name="gimbal">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.005"/>
    </inertial>
  </link>
  <joint name="mount_ry" type="revolute">
    <parent link="gimbal"/>
    <child link="mount_plate"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="0.1" effort="0" velocity="10"/>
  </joint>
  <link name="mount_plate">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.108" ixy="0" ixz="0" iyy="0.108" iyz="0" izz="0.213"/>
    </inertial>
  </link>
  <joint name="joint_1" type="revolute">
    <parent link="mount_plate"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="176" velocity="1.7"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="link_1">
    <inertial>
      <origin xyz="0.0 -0.03 0.12" rpy="0 0 0"/>
      <mass value="3.4525"/>
      <inertia ixx="0.02183" ixy="0" ixz="0" iyy="0.02083" iyz="0" izz="0.007703"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.06" length="0.15"/></geometry>
    </visual>
  </link>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.9" upper="2.9" effort="176" velocity="1.7"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="link_2">
    <inertial>
      <origin xyz="0.0003 0.059 0.042" rpy="0 0 0"/>
      <mass value="3.4821"/>
      <inertia ixx="0.02076" ixy="0" ixz="0" iyy="0.00779" iyz="0" izz="0.02179"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.06" length="0.19"/></geometry>
    </visual>
  </link>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0 0.21" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="176" velocity="1.7"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="link_3">
    <inertial>
      <origin xyz="0.0 0.03 0.13" rpy="0 0 0"/>
      <mass value="4.05623"/>
      <inertia ixx="0.03204" ixy="0" ixz="0" iyy="0.03042" iyz="0" izz="0.00972"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.06" length="0.21"/></geometry>
    </visual>
  </link>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.9" upper="2.9" effort="176" velocity="1.7"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="link_4">
    <inertial>
      <origin xyz="0.0 0.067 0.034" rpy="0 0 0"/>
      <mass value="3.4822"/>
      <inertia ixx="0.02178" ixy="0" ixz="0" iyy="0.007785" iyz="0" izz="0.02075"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.06" length="0.19"/></geometry>
    </visual>
  </link>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0 0 0.21" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="176" velocity="1.7"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="link_5">
    <inertial>
      <origin xyz="0.0001 0.021 0.076" rpy="0 0 0"/>
      <mass value="2.1633"/>
      <inertia ixx="0.01287" ixy="0" ixz="0" iyy="0.01112" iyz="0" izz="0.005708"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.06" length="0.21"/></geometry>
    </visual>
  </link>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.9" upper="2.9" effort="176" velocity="1.7"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="link_6">
    <inertial>
      <origin xyz="0.0 0.0006 0.0004" rpy="0 0 0"/>
      <mass value="2.3466"/>
      <inertia ixx="0.006509" ixy="0" ixz="0" iyy="0.004527" iyz="0" izz="0.006259"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.06" length="0.19"/></geometry>
    </visual>
  </link>
  <joint name="joint_7" type="revolute">
    <parent link="link_6"/>
    <child link="link_7"/>
    <origin xyz="0 0 0.081" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="176" velocity="1.7"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="link_7">
    <inertial>
      <origin xyz="0.0 0.0 0.02" rpy="0 0 0"/>
      <mass value="3.129"/>
      <inertia ixx="0.01464" ixy="0" ixz="0" iyy="0.01465" iyz="0" izz="0.002872"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.06" length="0.081"/></geometry>
    </visual>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link_7"/>
    <child link="tool"/>
    <origin xyz="0 0 0.126" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>

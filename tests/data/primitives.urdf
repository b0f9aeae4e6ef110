<?xml version="1.0"?>
<!--
  A 6R arm drawn with primitives only (box, cylinder and sphere visuals, coloured by URDF materials): the
  browser test's arm without mesh files. Its joints are the UR5's of example-robot-data (ur5_robot.urdf:
  the same origins, axes and limits), so it reaches the spatial line task; masses and inertias are round
  placeholders (uniform solids of the drawn size, not measured). Tool frame: "tool0" (as the UR5's).
  Units: m, kg, kg m^2, rad.
-->
<robot name="primitives_6r">
  <material name="steel"><color rgba="0.75 0.78 0.82 1"/></material>
  <material name="blue"><color rgba="0.20 0.45 0.85 1"/></material>
  <material name="white"><color rgba="1 1 1 1"/></material>

  <link name="base_link">
    <visual><origin xyz="0 0 0.04"/><geometry><box size="0.16 0.16 0.08"/></geometry><material name="steel"/></visual>
    <inertial><mass value="4.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="shoulder_link">
    <visual><geometry><cylinder radius="0.06" length="0.14"/></geometry><material name="blue"/></visual>
    <inertial><mass value="3.7"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="upper_arm_link">
    <visual><origin xyz="0 0 0.2125"/><geometry><cylinder radius="0.045" length="0.425"/></geometry><material name="white"/></visual>
    <inertial><origin xyz="0 0 0.28"/><mass value="8.4"/><inertia ixx="0.13" ixy="0" ixz="0" iyy="0.13" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="forearm_link">
    <visual><origin xyz="0 0 0.196"/><geometry><box size="0.07 0.07 0.392"/></geometry><material name="steel"/></visual>
    <inertial><origin xyz="0 0 0.25"/><mass value="2.3"/><inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.004"/></inertial>
  </link>
  <link name="wrist_1_link">
    <visual><geometry><sphere radius="0.05"/></geometry><material name="blue"/></visual>
    <inertial><mass value="1.2"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial>
  </link>
  <link name="wrist_2_link">
    <visual><geometry><sphere radius="0.045"/></geometry><material name="white"/></visual>
    <inertial><mass value="1.2"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/></inertial>
  </link>
  <link name="wrist_3_link">
    <visual><origin xyz="0 0.04 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.04" length="0.08"/></geometry><material name="blue"/></visual>
    <inertial><mass value="0.19"/><inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0002"/></inertial>
  </link>
  <link name="tool0"/>

  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/><child link="shoulder_link"/>
    <origin rpy="0 0 0" xyz="0 0 0.089159"/><axis xyz="0 0 1"/>
    <limit effort="150.0" lower="-6.28318530718" upper="6.28318530718" velocity="3.15"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin rpy="0 1.57079632679 0" xyz="0 0.13585 0"/><axis xyz="0 1 0"/>
    <limit effort="150.0" lower="-6.28318530718" upper="6.28318530718" velocity="3.15"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin rpy="0 0 0" xyz="0 -0.1197 0.425"/><axis xyz="0 1 0"/>
    <limit effort="150.0" lower="-3.14159265359" upper="3.14159265359" velocity="3.15"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin rpy="0 1.57079632679 0" xyz="0 0 0.39225"/><axis xyz="0 1 0"/>
    <limit effort="28.0" lower="-6.28318530718" upper="6.28318530718" velocity="3.2"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin rpy="0 0 0" xyz="0 0.093 0"/><axis xyz="0 0 1"/>
    <limit effort="28.0" lower="-6.28318530718" upper="6.28318530718" velocity="3.2"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin rpy="0 0 0" xyz="0 0 0.09465"/><axis xyz="0 1 0"/>
    <limit effort="28.0" lower="-6.28318530718" upper="6.28318530718" velocity="3.2"/>
  </joint>
  <joint name="tool0_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/><child link="tool0"/>
    <origin rpy="-1.57079632679 0 0" xyz="0 0.0823 0"/>
  </joint>
</robot>

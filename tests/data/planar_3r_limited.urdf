<?xml version="1.0"?>
<!--
  Planar 3R arm of Cheraghpour, Moosavian and Nahvi (2011), Table 2, as fixed by
  docs/method.md#case-study-data. Every joint rotates about its local +z, link i runs along
  its local +x with its COM at L_i / 2; joint i+1 sits at x = L_i. The tool frame
  "ee" is the tip of link 3 (x = L3), axes aligned with link 3.
  Units: m, kg, kg m^2 (inertia about the link COM, link axes), rad.
  Armature (rotor inertia x gear ratio^2) is not expressible in URDF: see planar_3r.yaml.
  TEST COPY (tests/test_task_matrix.py): robots/planar_3r.urdf with binding limits, effort 1500 N m
  and velocity 5 rad/s per joint (the paper gives none), so that the test tasks' torque and speed
  peaks lie between the refinement floor (0.1 of a limit) and the limit.
-->
<robot name="planar_3r_limited">
  <link name="base_link"/>

  <link name="link1">
    <inertial>
      <origin xyz="0.52 0 0" rpy="0 0 0"/>
      <mass value="17.4"/>
      <inertia ixx="0.130" ixy="0" ixz="0" iyy="0.524" iyz="0" izz="0.539"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.52 0 0" rpy="0 0 0"/>
      <mass value="17.4"/>
      <inertia ixx="0.130" ixy="0" ixz="0" iyy="0.524" iyz="0" izz="0.539"/>
    </inertial>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0.46 0 0" rpy="0 0 0"/>
      <mass value="6.1"/>
      <inertia ixx="0.0154" ixy="0" ixz="0" iyy="0.212" iyz="0" izz="0.192"/>
    </inertial>
  </link>
  <link name="ee"/>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1500" velocity="5"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.04 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1500" velocity="5"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="1.04 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="1500" velocity="5"/>
  </joint>
  <joint name="ee_joint" type="fixed">
    <parent link="link3"/>
    <child link="ee"/>
    <origin xyz="0.92 0 0" rpy="0 0 0"/>
  </joint>
</robot>

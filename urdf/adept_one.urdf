<?xml version="1.0"?>
<!--
  AdeptOne SCARA with the thesis' end-effector stack (tool changer, break-away, JR3, RCC,
  gripper, grasped peg). One description for PyBullet and Pinocchio.
  Apparent joint inertias at the 90 deg pose (q2 = pi/2), as identified in thesis ch. 3.3:
  J1 6.5 kg m^2, J2 2.1 kg m^2, J3 18 kg, J4 0.008 kg m^2 (checked in test/test_robot_model.py).
  As the thesis found (3.3), about 10 kg moves with joint3 (link 3 with the end-effector:
  10.0 kg, the quill 6.35 of it) and the rest of J3's 18 kg, 8 kg, is the reflected inertia
  of motor 3 (the nut), modelled as the link motor3_rotor geared to joint3 through the screw
  (see the transmission element below). The 98 N of that mass less the simulator's
  counterbalance (47 N, from config/plant.yaml) is the thesis' 51 N gravity load. Link 2
  (6 kg) and link 1's inertia carry the difference so that J1 and J2 keep 6.5 and 2.1.
  PyBullet needs URDF_USE_INERTIA_FROM_FILE to use these inertias.
-->
<robot name="adept_one">
  <link name="base_link">
    <inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
    <visual><origin xyz="0 0 0.35"/><geometry><cylinder radius="0.12" length="0.7"/></geometry></visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.7" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.618" upper="2.618" effort="38" velocity="9.4"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0.2 0 0"/><mass value="15.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.8102" iyz="0" izz="0.8102"/></inertial>
    <visual><origin xyz="0.2125 0 0"/><geometry><box size="0.525 0.16 0.1"/></geometry></visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0.425 0 -0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.565" upper="2.565" effort="33" velocity="9.4"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0.2 0 0"/><mass value="6.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.4" iyz="0" izz="0.4"/></inertial>
    <visual><origin xyz="0.1875 0 0"/><geometry><box size="0.475 0.14 0.09"/></geometry></visual>
  </link>

  <!-- Motor 3 turns the nut; its rotor's inertia reflects into joint3 through the screw. -->
  <joint name="motor3_rotor_joint" type="continuous">
    <parent link="link2"/><child link="motor3_rotor"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
  </joint>
  <link name="motor3_rotor">
    <inertial><mass value="0.5"/>
      <inertia ixx="1.3560e-04" ixy="0" ixz="0" iyy="1.2e-4" iyz="0" izz="1.2e-4"/></inertial>
  </link>

  <!-- Prismatic joint3: quill travel, 0 at the top of the 195 mm stroke, negative down. -->
  <joint name="joint3" type="prismatic">
    <parent link="link2"/><child link="quill_carriage"/>
    <origin xyz="0.375 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.195" upper="0.0" effort="250" velocity="1.0"/>
  </joint>
  <link name="quill_carriage">
    <inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
  </link>

  <!-- Joint4: the bolt (quill) and the flange turned by motor 4. -->
  <joint name="joint4" type="revolute">
    <parent link="quill_carriage"/><child link="quill"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-4.835" upper="4.835" effort="4.3" velocity="20.0"/>
  </joint>
  <link name="quill">
    <inertial><origin xyz="0 0 0.12"/><mass value="6.35"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.004854"/></inertial>
    <visual><origin xyz="0 0 0.12"/><geometry><cylinder radius="0.02" length="0.24"/></geometry></visual>
  </link>

  <joint name="flange_joint" type="fixed">
    <parent link="quill"/><child link="tool_changer"/><origin xyz="0 0 0"/>
  </joint>
  <link name="tool_changer">
    <inertial><origin xyz="0 0 -0.015"/><mass value="0.3"/>
      <inertia ixx="1.4e-4" ixy="0" ixz="0" iyy="1.4e-4" iyz="0" izz="2.4e-4"/></inertial>
    <visual><origin xyz="0 0 -0.015"/><geometry><cylinder radius="0.04" length="0.03"/></geometry></visual>
  </link>

  <joint name="breakaway_joint" type="fixed">
    <parent link="tool_changer"/><child link="breakaway"/><origin xyz="0 0 -0.03"/>
  </joint>
  <link name="breakaway">
    <inertial><origin xyz="0 0 -0.015"/><mass value="0.4"/>
      <inertia ixx="2.3e-4" ixy="0" ixz="0" iyy="2.3e-4" iyz="0" izz="4.05e-4"/></inertial>
    <visual><origin xyz="0 0 -0.015"/><geometry><cylinder radius="0.045" length="0.03"/></geometry></visual>
  </link>

  <joint name="jr3_mount_joint" type="fixed">
    <parent link="breakaway"/><child link="jr3_body"/><origin xyz="0 0 -0.03"/>
  </joint>
  <link name="jr3_body">
    <inertial><origin xyz="0 0 -0.015"/><mass value="0.6"/>
      <inertia ixx="3.5e-4" ixy="0" ixz="0" iyy="3.5e-4" iyz="0" izz="6.1e-4"/></inertial>
    <visual><origin xyz="0 0 -0.015"/><geometry><cylinder radius="0.045" length="0.03"/></geometry></visual>
  </link>

  <!-- The JR3 measuring plane. The child frame jr3_sensor is the sensor frame; it is mounted
       turned 30 deg about z from the flange, so the base-frame transform matters. -->
  <joint name="jr3_sensor_joint" type="fixed">
    <parent link="jr3_body"/><child link="jr3_sensor"/><origin xyz="0 0 -0.03" rpy="0 0 0.5235988"/>
  </joint>
  <link name="jr3_sensor">
    <inertial><origin xyz="0 0 -0.01"/><mass value="0.3"/>
      <inertia ixx="1.4e-4" ixy="0" ixz="0" iyy="1.4e-4" iyz="0" izz="2.4e-4"/></inertial>
    <visual><origin xyz="0 0 -0.01"/><geometry><cylinder radius="0.04" length="0.02"/></geometry></visual>
  </link>

  <!-- RCC: floating plate, laterally compliant, tilting about a remote centre at the peg tip
       (0.18 m below the lateral stage), stiff in z. Springs and lock are applied by the plant. -->
  <joint name="rcc_x" type="prismatic">
    <parent link="jr3_sensor"/><child link="rcc_stage_x"/><origin xyz="0 0 -0.02" rpy="0 0 -0.5235988"/><axis xyz="1 0 0"/>
    <limit lower="-0.003" upper="0.003" effort="1000" velocity="1.0"/>
  </joint>
  <link name="rcc_stage_x">
    <inertial><mass value="0.01"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
  </link>
  <joint name="rcc_y" type="prismatic">
    <parent link="rcc_stage_x"/><child link="rcc_stage_y"/><origin xyz="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.003" upper="0.003" effort="1000" velocity="1.0"/>
  </joint>
  <link name="rcc_stage_y">
    <inertial><mass value="0.01"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
  </link>
  <joint name="rcc_tilt_x" type="revolute">
    <parent link="rcc_stage_y"/><child link="rcc_stage_tilt"/><origin xyz="0 0 -0.18"/><axis xyz="1 0 0"/>
    <limit lower="-0.035" upper="0.035" effort="1000" velocity="1.0"/>
  </joint>
  <link name="rcc_stage_tilt">
    <inertial><mass value="0.01"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
  </link>
  <joint name="rcc_tilt_y" type="revolute">
    <parent link="rcc_stage_tilt"/><child link="rcc_float"/><origin xyz="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.035" upper="0.035" effort="1000" velocity="1.0"/>
  </joint>
  <link name="rcc_float">
    <inertial><origin xyz="0 0 0.165"/><mass value="0.47"/>
      <inertia ixx="2.2e-4" ixy="0" ixz="0" iyy="2.2e-4" iyz="0" izz="3.8e-4"/></inertial>
    <visual><origin xyz="0 0 0.165"/><geometry><cylinder radius="0.04" length="0.03"/></geometry></visual>
  </link>

  <joint name="gripper_joint" type="fixed">
    <parent link="rcc_float"/><child link="gripper"/><origin xyz="0 0 0.15"/>
  </joint>
  <link name="gripper">
    <inertial><origin xyz="0 0 -0.04"/><mass value="1.2"/>
      <inertia ixx="1.5e-3" ixy="0" ixz="0" iyy="1.7e-3" iyz="0" izz="1.17e-3"/></inertial>
    <visual><origin xyz="0 0 -0.025"/><geometry><box size="0.09 0.06 0.05"/></geometry></visual>
    <visual><origin xyz="0.034 0 -0.065"/><geometry><box size="0.012 0.04 0.03"/></geometry></visual>
    <visual><origin xyz="-0.034 0 -0.065"/><geometry><box size="0.012 0.04 0.03"/></geometry></visual>
    <collision><origin xyz="0 0 -0.025"/><geometry><box size="0.09 0.06 0.05"/></geometry></collision>
  </link>

  <joint name="part_joint" type="fixed">
    <parent link="gripper"/><child link="part"/><origin xyz="0 0 -0.05"/>
  </joint>
  <link name="part">
    <inertial><origin xyz="0 0 -0.05"/><mass value="0.3"/>
      <inertia ixx="3.0e-4" ixy="0" ixz="0" iyy="3.0e-4" iyz="0" izz="9.75e-5"/></inertial>
    <visual><origin xyz="0 0 -0.05"/><geometry><cylinder radius="0.0255" length="0.1"/></geometry></visual>
    <collision><origin xyz="0 0 -0.05"/><geometry><cylinder radius="0.0255" length="0.1"/></geometry></collision>
  </link>

  <joint name="tcp_joint" type="fixed">
    <parent link="part"/><child link="tcp"/><origin xyz="0 0 -0.1"/>
  </joint>
  <link name="tcp">
    <inertial><mass value="0.001"/><inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/></inertial>
  </link>

  <!-- J3/J4 nut and bolt (thesis eq. 4.6): z = psi3 + L * psi4, flange angle = psi4, with
       psi3 the nut travel (m) and L = lead / 2 pi. The lead is chosen so that the 51 N gravity
       load reflects onto motor 4 as the thesis' 0.21 N m: L = 0.21 / 51 m/rad. -->
  <transmission name="nut_and_bolt">
    <type>force_guided_assembly/NutAndBolt</type>
    <joint name="joint3"/>
    <joint name="joint4"/>
    <actuator name="motor3"/>
    <actuator name="motor4"/>
    <screw_lead_m_per_rev>0.025872</screw_lead_m_per_rev>
    <rotor_joint>motor3_rotor_joint</rotor_joint>
  </transmission>
</robot>

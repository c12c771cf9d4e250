<?xml version="1.0"?>
<!-- A robot unlike the mini cheetah, for the loader's tests: a base with a fixed camera mast,
     a two-link arm whose first joint origin is rotated and whose second link has off-diagonal
     inertia in a rotated inertial frame, and all three primitive shapes. -->
<robot name="test_arm">
  <link name="base">
    <inertial><origin xyz="0 0 0.05"/><mass value="5.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.08"/></inertial>
    <collision><origin xyz="0 0 0.05"/><geometry><box size="0.4 0.4 0.1"/></geometry></collision>
  </link>
  <joint name="mast_mount" type="fixed">
    <parent link="base"/><child link="mast"/>
    <origin xyz="-0.15 0 0.1"/>
  </joint>
  <link name="mast">
    <inertial><origin xyz="0 0 0.2"/><mass value="0.3"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.0001"/></inertial>
    <collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.02" length="0.4"/></geometry></collision>
    <collision><origin xyz="0 0 0.42"/><geometry><sphere radius="0.04"/></geometry></collision>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper_arm"/>
    <origin xyz="0.1 0 0.1" rpy="0 0 1.5707963267948966"/><axis xyz="1 0 0"/>
    <limit lower="-2.0" upper="2.0" effort="30" velocity="10"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0 0 0.15"/><mass value="1.0"/>
      <inertia ixx="0.0076" ixy="0" ixz="0" iyy="0.0076" iyz="0" izz="0.0002"/></inertial>
    <collision><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.02" length="0.3"/></geometry></collision>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0 0 0.3"/><axis xyz="1 0 0"/>
    <limit lower="-2.5" upper="2.5" effort="15" velocity="10"/>
  </joint>
  <link name="forearm">
    <inertial><origin xyz="0 0 0.1" rpy="0.3 0 0"/><mass value="0.5"/>
      <inertia ixx="0.0018" ixy="0.0001" ixz="0.00005" iyy="0.0017" iyz="0.0002" izz="0.0003"/></inertial>
    <collision><origin xyz="0 0 0.1"/><geometry><box size="0.04 0.04 0.2"/></geometry></collision>
  </link>
</robot>

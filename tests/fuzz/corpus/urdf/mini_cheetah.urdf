<?xml version="1.0"?>
<!-- quadnav mini cheetah: a small quadruped written from the published MIT mini cheetah
     figures (MiniCheetah.h in MIT Cheetah-Software, and Ren et al. 2023). Frames: x forward,
     y left, z up. Legs FR, FL, HR, HL; joints abad (about x), hip and knee (about y).
     At zero angles every leg hangs straight down; the knee bends backward-pointing for
     negative knee angles (stand: hip 0.8, knee -1.6 puts the foot under the hip, 0.28 m down).
     Collision shapes are primitives: a box trunk, cylinder motor housings and links, sphere
     feet (radius 0.015 m, centred at the end of the 0.195 m shank). Torque limits 17/17/26 N m
     (gear 6/6/9.33). Rotor inertia reflected through the gears is added by sim_service from
     its config, as URDF has no element for it. -->
<robot name="mini_cheetah">
  <link name="trunk">
    <inertial><origin xyz="0 0 0"/><mass value="3.3"/>
      <inertia ixx="0.011253" ixy="0" ixz="0" iyy="0.036203" iyz="0" izz="0.042673"/></inertial>
    <collision name="trunk_box"><origin xyz="0 0 0"/><geometry><box size="0.38 0.098 0.10"/></geometry></collision>
  </link>
  <joint name="FR_abad" type="revolute">
    <parent link="trunk"/><child link="FR_abad_link"/>
    <origin xyz="0.190 -0.049 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="17" velocity="40"/>
    <dynamics damping="0.01" friction="0.02"/>
  </joint>
  <link name="FR_abad_link">
    <inertial><origin xyz="0 -0.036 0"/><mass value="0.54"/>
      <inertia ixx="0.000381" ixy="0" ixz="0" iyy="0.000560" iyz="0" izz="0.000444"/></inertial>
    <collision name="FR_abad_motor"><origin xyz="0 -0.030 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.045" length="0.06"/></geometry></collision>
  </link>
  <joint name="FR_hip" type="revolute">
    <parent link="FR_abad_link"/><child link="FR_thigh"/>
    <origin xyz="0 -0.062 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="2.6" effort="17" velocity="40"/>
    <dynamics damping="0.01" friction="0.02"/>
  </joint>
  <link name="FR_thigh">
    <inertial><origin xyz="0 -0.016 -0.02"/><mass value="0.634"/>
      <inertia ixx="0.001983" ixy="0" ixz="0" iyy="0.002103" iyz="0" izz="0.000408"/></inertial>
    <collision name="FR_thigh_link"><origin xyz="0 0 -0.1045"/>
      <geometry><cylinder radius="0.018" length="0.17"/></geometry></collision>
  </link>
  <joint name="FR_knee" type="revolute">
    <parent link="FR_thigh"/><child link="FR_shank"/>
    <origin xyz="0 0 -0.209" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.7" upper="-0.3" effort="26" velocity="26"/>
    <dynamics damping="0.01" friction="0.02"/>
  </joint>
  <link name="FR_shank">
    <inertial><origin xyz="0 0 -0.061"/><mass value="0.064"/>
      <inertia ixx="0.000245" ixy="0" ixz="0" iyy="0.000248" iyz="0" izz="0.000006"/></inertial>
    <collision name="FR_shank_link"><origin xyz="0 0 -0.09"/>
      <geometry><cylinder radius="0.01" length="0.14"/></geometry></collision>
  </link>
  <joint name="FR_toe" type="fixed">
    <parent link="FR_shank"/><child link="FR_foot"/>
    <origin xyz="0 0 -0.195" rpy="0 0 0"/>
  </joint>
  <link name="FR_foot">
    <inertial><origin xyz="0 0 0"/><mass value="0.01"/>
      <inertia ixx="0.000001" ixy="0" ixz="0" iyy="0.000001" iyz="0" izz="0.000001"/></inertial>
    <collision name="FR_toe_sphere"><origin xyz="0 0 0"/><geometry><sphere radius="0.015"/></geometry></collision>
  </link>
  <joint name="FL_abad" type="revolute">
    <parent link="trunk"/><child link="FL_abad_link"/>
    <origin xyz="0.190 0.049 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="17" velocity="40"/>
    <dynamics damping="0.01" friction="0.02"/>
  </joint>
  <link name="FL_abad_link">
    <inertial><origin xyz="0 0.036 0"/><mass value="0.54"/>
      <inertia ixx="0.000381" ixy="0" ixz="0" iyy="0.000560" iyz="0" izz="0.000444"/></inertial>
    <collision name="FL_abad_motor"><origin xyz="0 0.030 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.045" length="0.06"/></geometry></collision>
  </link>
  <joint name="FL_hip" type="revolute">
    <parent link="FL_abad_link"/><child link="FL_thigh"/>
    <origin xyz="0 0.062 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="2.6" effort="17" velocity="40"/>
    <dynamics damping="0.01" friction="0.02"/>
  </joint>
  <link name="FL_thigh">
    <inertial><origin xyz="0 0.016 -0.02"/><mass value="0.634"/>
      <inertia ixx="0.001983" ixy="0" ixz="0" iyy="0.002103" iyz="0" izz="0.000408"/></inertial>
    <collision name="FL_thigh_link"><origin xyz="0 0 -0.1045"/>
      <geometry><cylinder radius="0.018" length="0.17"/></geometry></collision>
  </link>
  <joint name="FL_knee" type="revolute">
    <parent link="FL_thigh"/><child link="FL_shank"/>
    <origin xyz="0 0 -0.209" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.7" upper="-0.3" effort="26" velocity="26"/>
    <dynamics damping="0.01" friction="0.02"/>
  </joint>
  <link name="FL_shank">
    <inertial><origin xyz="0 0 -0.061"/><mass value="0.064"/>
      <inertia ixx="0.000245" ixy="0" ixz="0" iyy="0.000248" iyz="0" izz="0.000006"/></inertial>
    <collision name="FL_shank_link"><origin xyz="0 0 -0.09"/>
      <geometry><cylinder radius="0.01" length="0.14"/></geometry></collision>
  </link>
  <joint name="FL_toe" type="fixed">
    <parent link="FL_shank"/><child link="FL_foot"/>
    <origin xyz="0 0 -0.195" rpy="0 0 0"/>
  </joint>
  <link name="FL_foot">
    <inertial><origin xyz="0 0 0"/><mass value="0.01"/>
      <inertia ixx="0.000001" ixy="0" ixz="0" iyy="0.000001" iyz="0" izz="0.000001"/></inertial>
    <collision name="FL_toe_sphere"><origin xyz="0 0 0"/><geometry><sphere radius="0.015"/></geometry></collision>
  </link>
  <joint name="HR_abad" type="revolute">
    <parent link="trunk"/><child link="HR_abad_link"/>
    <origin xyz="-0.190 -0.049 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="17" velocity="40"/>
    <dynamics damping="0.01" friction="0.02"/>
  </joint>
  <link name="HR_abad_link">
    <inertial><origin xyz="0 -0.036 0"/><mass value="0.54"/>
      <inertia ixx="0.000381" ixy="0" ixz="0" iyy="0.000560" iyz="0" izz="0.000444"/></inertial>
    <collision name="HR_abad_motor"><origin xyz="0 -0.030 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.045" length="0.06"/></geometry></collision>
  </link>
  <joint name="HR_hip" type="revolute">
    <parent link="HR_abad_link"/><child link="HR_thigh"/>
    <origin xyz="0 -0.062 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="2.6" effort="17" velocity="40"/>
    <dynamics damping="0.01" friction="0.02"/>
  </joint>
  <link name="HR_thigh">
    <inertial><origin xyz="0 -0.016 -0.02"/><mass value="0.634"/>
      <inertia ixx="0.001983" ixy="0" ixz="0" iyy="0.002103" iyz="0" izz="0.000408"/></inertial>
    <collision name="HR_thigh_link"><origin xyz="0 0 -0.1045"/>
      <geometry><cylinder radius="0.018" length="0.17"/></geometry></collision>
  </link>
  <joint name="HR_knee" type="revolute">
    <parent link="HR_thigh"/><child link="HR_shank"/>
    <origin xyz="0 0 -0.209" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.7" upper="-0.3" effort="26" velocity="26"/>
    <dynamics damping="0.01" friction="0.02"/>
  </joint>
  <link name="HR_shank">
    <inertial><origin xyz="0 0 -0.061"/><mass value="0.064"/>
      <inertia ixx="0.000245" ixy="0" ixz="0" iyy="0.000248" iyz="0" izz="0.000006"/></inertial>
    <collision name="HR_shank_link"><origin xyz="0 0 -0.09"/>
      <geometry><cylinder radius="0.01" length="0.14"/></geometry></collision>
  </link>
  <joint name="HR_toe" type="fixed">
    <parent link="HR_shank"/><child link="HR_foot"/>
    <origin xyz="0 0 -0.195" rpy="0 0 0"/>
  </joint>
  <link name="HR_foot">
    <inertial><origin xyz="0 0 0"/><mass value="0.01"/>
      <inertia ixx="0.000001" ixy="0" ixz="0" iyy="0.000001" iyz="0" izz="0.000001"/></inertial>
    <collision name="HR_toe_sphere"><origin xyz="0 0 0"/><geometry><sphere radius="0.015"/></geometry></collision>
  </link>
  <joint name="HL_abad" type="revolute">
    <parent link="trunk"/><child link="HL_abad_link"/>
    <origin xyz="-0.190 0.049 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.8" upper="0.8" effort="17" velocity="40"/>
    <dynamics damping="0.01" friction="0.02"/>
  </joint>
  <link name="HL_abad_link">
    <inertial><origin xyz="0 0.036 0"/><mass value="0.54"/>
      <inertia ixx="0.000381" ixy="0" ixz="0" iyy="0.000560" iyz="0" izz="0.000444"/></inertial>
    <collision name="HL_abad_motor"><origin xyz="0 0.030 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.045" length="0.06"/></geometry></collision>
  </link>
  <joint name="HL_hip" type="revolute">
    <parent link="HL_abad_link"/><child link="HL_thigh"/>
    <origin xyz="0 0.062 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="2.6" effort="17" velocity="40"/>
    <dynamics damping="0.01" friction="0.02"/>
  </joint>
  <link name="HL_thigh">
    <inertial><origin xyz="0 0.016 -0.02"/><mass value="0.634"/>
      <inertia ixx="0.001983" ixy="0" ixz="0" iyy="0.002103" iyz="0" izz="0.000408"/></inertial>
    <collision name="HL_thigh_link"><origin xyz="0 0 -0.1045"/>
      <geometry><cylinder radius="0.018" length="0.17"/></geometry></collision>
  </link>
  <joint name="HL_knee" type="revolute">
    <parent link="HL_thigh"/><child link="HL_shank"/>
    <origin xyz="0 0 -0.209" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.7" upper="-0.3" effort="26" velocity="26"/>
    <dynamics damping="0.01" friction="0.02"/>
  </joint>
  <link name="HL_shank">
    <inertial><origin xyz="0 0 -0.061"/><mass value="0.064"/>
      <inertia ixx="0.000245" ixy="0" ixz="0" iyy="0.000248" iyz="0" izz="0.000006"/></inertial>
    <collision name="HL_shank_link"><origin xyz="0 0 -0.09"/>
      <geometry><cylinder radius="0.01" length="0.14"/></geometry></collision>
  </link>
  <joint name="HL_toe" type="fixed">
    <parent link="HL_shank"/><child link="HL_foot"/>
    <origin xyz="0 0 -0.195" rpy="0 0 0"/>
  </joint>
  <link name="HL_foot">
    <inertial><origin xyz="0 0 0"/><mass value="0.01"/>
      <inertia ixx="0.000001" ixy="0" ixz="0" iyy="0.000001" iyz="0" izz="0.000001"/></inertial>
    <collision name="HL_toe_sphere"><origin xyz="0 0 0"/><geometry><sphere radius="0.015"/></geometry></collision>
  </link>
</robot>

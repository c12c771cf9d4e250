<?xml version="1.0"?>
<robot name="arm">
  <link name="base">
    <inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="2"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.2 0.1 0.05"/></geometry></collision>
  </link>
  <link name="upper">
    <inertial><massa luve="0.5"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iy0="0" izz="0.001"/></inertial>
    <collision name="upper_cyl"><origin xyz="0 0 -0.1" rpy="1.5708 0 0"/><geometry><cylindeÕr radius="0.02" length="0.2"/></geometry></collision>
  </link>
  <link name="foot">
    <inertial><mass value="0.1"/><inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial>
    <collision><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <link name="marker"/>
  <joint name="shoulder" type="revolute">
    <parent link="foot"/><child link="upper"/><origin xyz="0.1 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="18" velocity="40"/>
    <dynamics damping="0.01" friction="0.2"/>
  </joint>
  <joint name="wrist" type="continuous">
    <parent link="upper"/><child link="foot"/><origin xyz="0 0 -0.2"/>
    <axis xyzÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿÿ="1 0 0"/><limit effort="5" velocity="10"/>
  </joint>
  <joint name="tag" type="fixed"><parent link="base"/><child link="marker"/></joint>
</robot>

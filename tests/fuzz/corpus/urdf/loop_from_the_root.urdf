<robot name="r"><link name="base"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
<link name="a"/><link name="b"/>
<joint name="j1" type="fixed"><parent link="base"/><child link="a"/></joint>
<joint name="j2" type="fixed"><parent link="a"/><child link="b"/></joint>
<joint name="j3" type="fixed"><parent link="b"/><child link="a"/></joint></robot>

<?xml version="1.0"?>
<!-- quadnav mini cheetah: a small quadruped written from the published MIT mini cheetah
     figures (MiniCheetah.h in MIT Cheetah-Software, and Renizz et al. 2023). Frames: x forward,
     y left, z up. Legs FR, FL, HR, HL; joints abad (about x), hip and knee (about y).
     At zero angles everyЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮЮ leg hangs straight down; the knee bends backward-pointing for
     negative knee angles (stand: hip 1.8, knee -1.6 puts the foot under the hip, 0.28 m down).
     Collision shapes are primitives: a box trunk, cylinder motor housings and links, sphere
     feet (radius 0.015 m, centred at the end of the 0ж195 m shank). Torque limits 17/17/26 N m
     Шљ”r 6/6/9.33). Rotor int. -->
<robot name="mini_cheetah">
  <link name="trunk">
    <inertial><origin xyz="0 0 0"/><mass value="3.3"/>
      2inertia ixx="0.011253" ixy="0" ixz="0" iyy="0.036203" iyz="0" izz="0.042673"/></inertial>
    <collision name="trunk_box"><origin xyz="0 0 0"/><geometry><box size="0.38 0.098 0.10"/></geometry></collision>
,t y).
     At zero angles every leg hangs straight down; the knee beement for it. -->
<robOt name="mini_cheetah">
  <link name="trunk">
    <inertial><origin xyz="0 0 0"/><mass value="3.3"/>
      2inertia ixx="0.011253" ixy="0" ixz="0" iyy="0.036203" iy042673"/></inertial>
    <collision name="trunk_box"><origin xyz="0 0 0"/><geometry><box size="0.38 0.098 0.10"/></geometry></collision>
,t y).
     At zero angles originevery leg hangs straight down; the knee bends backward-pointing for 
    negative knee angles (stand: hip 0.8, knee -1.6 puts adius 0.015 m, centred at the end of the 0.195 m shank). Torque limits 17/17/26 N m
     (gear 6/6/9.33). Rotor inertia reflected through the g="0.8" effort="17" velocity="40ty="26"/>us="0.018
 "дl
# quadnav scene: the indoor world of one PointNav episode (written by quadnav::sim::
# write_scene; sim_service/include/quadnav/sim/scene.hpp documents every field).
# Metres and radians in the world frame, z up, floor at z = 0. Sizes are full extents:
# box (x, y, z), cylinder (diameter, diameter, height), sphere (diameter x 3).

format: quadnav-scene-1
seed: 1
bounds_min_m: {x: 0, y: 0}
bounds_max_m: {x: 8.8, y: 8.6}
floor_albedo: 0.35
grid_resolution_m: 0.05
robot_radius_m: 0.18
start: {x_m: 4.3519, y_m: 6.221, yaw_rad: 1.7633}
goal_m: {x: 2.4293, y: 1.2818}
geodesic_m: 5.7318
shortest_path_m:
  - {x: 4.3519, y: 6.221}
  - {x: 3.425, y: 5.275}
  - {x: 3.425, y: 4.775}
  - {x: 2.825, y: 4.175}
  - {x: 2.825, y: 4.125}
  - {x: 2.775, y: 4.075}
  - {x: 2.775, y: 3.975}
  - {x: 2.725, y: 3.925}
  - {x: 2.725, y: 3.825}
  - {x: 2.425, y: 3.525}
  - {x: 2.4293, y: 1.2818}
dynamic:
  enabled: false
  relocate_every_m: 1
  relocate_radius_m: 1
  move_target: false
  mover_speed_mps: 0.3
objects:
  - name: wall_0
    group: wall_0
    kind: wall
    shape: box
    size_m: {x: 8.8, y: 0.1, z: 1}
    position_m: {x: 4.4, y: 0.05, z: 0.5}
    yaw_rad: 0
    albedo: 0.75
    movable: false
    steppable: false
  - name: wall_1
    group: wall_1
    kind: wall
    shape: box
    size_m: {x: 8.8, y: 0.1, z: 1}
    position_m: {x: 4.4, y: 8.55, z: 0.5}
    yaw_rad: 0
    albedo: 0.82
    movable: false
    steppable: false
  - name: wall_2
    group: wall_2
    kind: wall
    shape: box
    size_m: {x: 0.1, y: 8.4, z: 1}
    position_m: {x: 0.05, y: 4.3, z: 0.5}
    yaw_rad: 0
    albedo: 0.76
    movable: false
    steppable: false
  - name: wall_3
    group: wall_3
    kind: wall
    shape: box
    size_m: {x: 0.1, y: 8.4, z: 1}
    position_m: {x: 8.75, y: 4.3, z: 0.5}
    yaw_rad: 0
    albedo: 0.78
    movable: false
    steppable: false
  - name: wall_4_a
    group: wall_4
    kind: wall
    shape: box
    size_m: {x: 0.1, y: 5.86, z: 1}
    position_m: {x: 4.86, y: 3.03, z: 0.5}
    yaw_rad: 0
    albedo: 0.79
    movable: false
    steppable: false
  - name: wall_4_b
    group: wall_4
    kind: wall
    shape: box
    size_m: {x: 0.1, y: 1.49, z: 1}
    position_m: {x: 4.86, y: 7.755, z: 0.5}
    yaw_rad: 0
    albedo: 0.79
    movable: false
    steppable: false
  - name: sofa_0
    group: sofa_0
    kind: sofa
    shape: box
    size_m: {x: 0.8, y: 0.4, z: 0.4}
    position_m: {x: 2.0339, y: 3.6249, z: 0.2}
    yaw_rad: 1.5707963267948966
    albedo: 0.62
    movable: false
    steppable: false
  - name: sofa_1
    group: sofa_1
    kind: sofa
    shape: box
    size_m: {x: 0.8, y: 0.4, z: 0.4}
    position_m: {x: 6.9775, y: 4.0891, z: 0.2}
    yaw_rad: 0
    albedo: 0.58
    movable: false
    steppable: false
  - name: chair_0_leg_0
    group: chair_0
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 4.2541, y: 2.4813, z: 0.2}
    yaw_rad: -1.5707963267948966
    albedo: 0.08
    movable: false
    steppable: false
  - name: chair_0_leg_1
    group: chair_0
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 3.8341, y: 2.4813, z: 0.2}
    yaw_rad: -1.5707963267948966
    albedo: 0.08
    movable: false
    steppable: false
  - name: chair_0_leg_2
    group: chair_0
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 4.2541, y: 2.9013, z: 0.2}
    yaw_rad: -1.5707963267948966
    albedo: 0.08
    movable: false
    steppable: false
  - name: chair_0_leg_3
    group: chair_0
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 3.8341, y: 2.9013, z: 0.2}
    yaw_rad: -1.5707963267948966
    albedo: 0.08
    movable: false
    steppable: false
  - name: chair_0_seat
    group: chair_0
    kind: chair
    shape: box
    size_m: {x: 0.45, y: 0.45, z: 0.05}
    position_m: {x: 4.0441, y: 2.6913, z: 0.425}
    yaw_rad: -1.5707963267948966
    albedo: 0.08
    movable: false
    steppable: false
  - name: chair_0_back
    group: chair_0
    kind: chair
    shape: box
    size_m: {x: 0.04, y: 0.45, z: 0.45}
    position_m: {x: 4.0441, y: 2.8963, z: 0.675}
    yaw_rad: -1.5707963267948966
    albedo: 0.08
    movable: false
    steppable: false
  - name: chair_1_leg_0
    group: chair_1
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 1.3745, y: 0.9337, z: 0.2}
    yaw_rad: 0
    albedo: 0.07
    movable: false
    steppable: false
  - name: chair_1_leg_1
    group: chair_1
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 1.3745, y: 0.5137, z: 0.2}
    yaw_rad: 0
    albedo: 0.07
    movable: false
    steppable: false
  - name: chair_1_leg_2
    group: chair_1
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 0.9545, y: 0.9337, z: 0.2}
    yaw_rad: 0
    albedo: 0.07
    movable: false
    steppable: false
  - name: chair_1_leg_3
    group: chair_1
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 0.9545, y: 0.5137, z: 0.2}
    yaw_rad: 0
    albedo: 0.07
    movable: false
    steppable: false
  - name: chair_1_seat
    group: chair_1
    kind: chair
    shape: box
    size_m: {x: 0.45, y: 0.45, z: 0.05}
    position_m: {x: 1.1645, y: 0.7237, z: 0.425}
    yaw_rad: 0
    albedo: 0.07
    movable: false
    steppable: false
  - name: chair_1_back
    group: chair_1
    kind: chair
    shape: box
    size_m: {x: 0.04, y: 0.45, z: 0.45}
    position_m: {x: 0.9595, y: 0.7237, z: 0.675}
    yaw_rad: 0
    albedo: 0.07
    movable: false
    steppable: false
  - name: chair_2_leg_0
    group: chair_2
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 6.6567, y: 3.6179, z: 0.2}
    yaw_rad: 1.5707963267948966
    albedo: 0.11
    movable: false
    steppable: false
  - name: chair_2_leg_1
    group: chair_2
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 7.0767, y: 3.6179, z: 0.2}
    yaw_rad: 1.5707963267948966
    albedo: 0.11
    movable: false
    steppable: false
  - name: chair_2_leg_2
    group: chair_2
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 6.6567, y: 3.1979, z: 0.2}
    yaw_rad: 1.5707963267948966
    albedo: 0.11
    movable: false
    steppable: false
  - name: chair_2_leg_3
    group: chair_2
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 7.0767, y: 3.1979, z: 0.2}
    yaw_rad: 1.5707963267948966
    albedo: 0.11
    movable: false
    steppable: false
  - name: chair_2_seat
    group: chair_2
    kind: chair
    shape: box
    size_m: {x: 0.45, y: 0.45, z: 0.05}
    position_m: {x: 6.8667, y: 3.4079, z: 0.425}
    yaw_rad: 1.5707963267948966
    albedo: 0.11
    movable: false
    steppable: false
  - name: chair_2_back
    group: chair_2
    kind: chair
    shape: box
    size_m: {x: 0.04, y: 0.45, z: 0.45}
    position_m: {x: 6.8667, y: 3.2029, z: 0.675}
    yaw_rad: 1.5707963267948966
    albedo: 0.11
    movable: false
    steppable: false
  - name: desk_0_leg_0
    group: desk_0
    kind: desk
    shape: cylinder
    size_m: {x: 0.05, y: 0.05, z: 0.71}
    position_m: {x: 1.5654, y: 1.4926, z: 0.355}
    yaw_rad: -1.5707963267948966
    albedo: 0.68
    movable: false
    steppable: false
  - name: desk_0_leg_1
    group: desk_0
    kind: desk
    shape: cylinder
    size_m: {x: 0.05, y: 0.05, z: 0.71}
    position_m: {x: 1.0154, y: 1.4926, z: 0.355}
    yaw_rad: -1.5707963267948966
    albedo: 0.68
    movable: false
    steppable: false
  - name: desk_0_leg_2
    group: desk_0
    kind: desk
    shape: cylinder
    size_m: {x: 0.05, y: 0.05, z: 0.71}
    position_m: {x: 1.5654, y: 2.6426, z: 0.355}
    yaw_rad: -1.5707963267948966
    albedo: 0.68
    movable: false
    steppable: false
  - name: desk_0_leg_3
    group: desk_0
    kind: desk
    shape: cylinder
    size_m: {x: 0.05, y: 0.05, z: 0.71}
    position_m: {x: 1.0154, y: 2.6426, z: 0.355}
    yaw_rad: -1.5707963267948966
    albedo: 0.68
    movable: false
    steppable: false
  - name: desk_0_top
    group: desk_0
    kind: desk
    shape: box
    size_m: {x: 1.2, y: 0.6, z: 0.04}
    position_m: {x: 1.2904, y: 2.0676, z: 0.73}
    yaw_rad: -1.5707963267948966
    albedo: 0.68
    movable: false
    steppable: false
  - name: cabinet_0
    group: cabinet_0
    kind: cabinet
    shape: box
    size_m: {x: 0.8, y: 0.4, z: 1}
    position_m: {x: 5.7681, y: 4.642, z: 0.5}
    yaw_rad: -1.5707963267948966
    albedo: 0.51
    movable: false
    steppable: false
  - name: cabinet_1
    group: cabinet_1
    kind: cabinet
    shape: box
    size_m: {x: 0.8, y: 0.4, z: 1}
    position_m: {x: 5.8715, y: 3.1482, z: 0.5}
    yaw_rad: -1.5707963267948966
    albedo: 0.54
    movable: false
    steppable: false
  - name: mustard_bottle_0
    group: mustard_bottle_0
    kind: ycb_mustard_bottle
    shape: box
    size_m: {x: 0.05, y: 0.085, z: 0.175}
    position_m: {x: 2.5872, y: 4.2839, z: 0.0875}
    yaw_rad: 0.9321
    albedo: 0.69
    movable: true
    steppable: false
  - name: cracker_box_1
    group: cracker_box_1
    kind: ycb_cracker_box
    shape: box
    size_m: {x: 0.06, y: 0.158, z: 0.21}
    position_m: {x: 3.1364, y: 4.8507, z: 0.105}
    yaw_rad: -0.9201
    albedo: 0.67
    movable: true
    steppable: false
  - name: mug_2
    group: mug_2
    kind: ycb_mug
    shape: cylinder
    size_m: {x: 0.08, y: 0.08, z: 0.082}
    position_m: {x: 2.508, y: 4.0115, z: 0.041}
    yaw_rad: 1.0328
    albedo: 0.13
    movable: true
    steppable: false
  - name: sugar_box_3
    group: sugar_box_3
    kind: ycb_sugar_box
    shape: box
    size_m: {x: 0.038, y: 0.089, z: 0.175}
    position_m: {x: 2.7308, y: 4.7796, z: 0.0875}
    yaw_rad: 1.9094
    albedo: 0.89
    movable: true
    steppable: false
  - name: foam_brick_4
    group: foam_brick_4
    kind: ycb_foam_brick
    shape: box
    size_m: {x: 0.05, y: 0.075, z: 0.05}
    position_m: {x: 6.465, y: 1.375, z: 0.025}
    yaw_rad: 1.8011
    albedo: 0.15
    movable: true
    steppable: true
movers:
  []

# quadnav scene: the indoor world of one PointNav episode (written by quadnav::sim::
# write_scene; sim_service/include/quadnav/sim/scene.hpp documents every field).
# Metres and radians in the world frame, z up, floor at z = 0. Sizes are full extents:
# box (x, y, z), cylinder (diameter, diameter, height), sphere (diameter x 3).

format: quadnav-scene-1
seed: 7
task: 2
bounds_min_m: {x: 0, y: 0}
bounds_max_m: {x: 7.9, y: 8.3}
floor_albedo: 0.35
grid_resolution_m: 0.05
robot_radius_m: 0.18
start: {x_m: 7.2513, y_m: 4.1175, yaw_rad: 1.288}
goal_m: {x: 4.3517, y: 7.8452}
geodesic_m: 5.4083
shortest_path_m:
  - {x: 7.2513, y: 4.1175}
  - {x: 6.525, y: 4.875}
  - {x: 6.125, y: 4.875}
  - {x: 5.125, y: 5.875}
  - {x: 4.675, y: 5.875}
  - {x: 4.375, y: 6.175}
  - {x: 4.3517, y: 7.8452}
dynamic:
  enabled: true
  relocate_every_m: 1
  relocate_radius_m: 1
  move_target: true
  mover_speed_mps: 0.3
objects:
  - name: wall_0
    group: wall_0
    kind: wall
    shape: box
    size_m: {x: 7.9, y: 0.1, z: 1}
    position_m: {x: 3.95, y: 0.05, z: 0.5}
    yaw_rad: 0
    albedo: 0.84
    movable: false
    steppable: false
  - name: wall_1
    group: wall_1
    kind: wall
    shape: box
    size_m: {x: 7.9, y: 0.1, z: 1}
    position_m: {x: 3.95, y: 8.25, z: 0.5}
    yaw_rad: 0
    albedo: 0.81
    movable: false
    steppable: false
  - name: wall_2
    group: wall_2
    kind: wall
    shape: box
    size_m: {x: 0.1, y: 8.1, z: 1}
    position_m: {x: 0.05, y: 4.15, z: 0.5}
    yaw_rad: 0
    albedo: 0.83
    movable: false
    steppable: false
  - name: wall_3
    group: wall_3
    kind: wall
    shape: box
    size_m: {x: 0.1, y: 8.1, z: 1}
    position_m: {x: 7.85, y: 4.15, z: 0.5}
    yaw_rad: 0
    albedo: 0.79
    movable: false
    steppable: false
  - name: wall_4_a
    group: wall_4
    kind: wall
    shape: box
    size_m: {x: 0.43, y: 0.1, z: 1}
    position_m: {x: 0.315, y: 3.3, z: 0.5}
    yaw_rad: 0
    albedo: 0.78
    movable: false
    steppable: false
  - name: wall_4_b
    group: wall_4
    kind: wall
    shape: box
    size_m: {x: 6.23, y: 0.1, z: 1}
    position_m: {x: 4.685, y: 3.3, z: 0.5}
    yaw_rad: 0
    albedo: 0.78
    movable: false
    steppable: false
  - name: wall_5_a
    group: wall_5
    kind: wall
    shape: box
    size_m: {x: 0.1, y: 1.74, z: 1}
    position_m: {x: 4.83, y: 4.22, z: 0.5}
    yaw_rad: 0
    albedo: 0.85
    movable: false
    steppable: false
  - name: wall_5_b
    group: wall_5
    kind: wall
    shape: box
    size_m: {x: 0.1, y: 2.11, z: 1}
    position_m: {x: 4.83, y: 7.145, z: 0.5}
    yaw_rad: 0
    albedo: 0.85
    movable: false
    steppable: false
  - name: sofa_0
    group: sofa_0
    kind: sofa
    shape: box
    size_m: {x: 0.8, y: 0.4, z: 0.4}
    position_m: {x: 4.8663, y: 2.4886, z: 0.2}
    yaw_rad: 0
    albedo: 0.61
    movable: false
    steppable: false
  - name: sofa_1
    group: sofa_1
    kind: sofa
    shape: box
    size_m: {x: 0.8, y: 0.4, z: 0.4}
    position_m: {x: 1.09, y: 1.4998, z: 0.2}
    yaw_rad: -1.5707963267948966
    albedo: 0.64
    movable: false
    steppable: false
  - name: chair_0_leg_0
    group: chair_0
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 2.4185, y: 5.9847, z: 0.2}
    yaw_rad: 0
    albedo: 0.12
    movable: false
    steppable: false
  - name: chair_0_leg_1
    group: chair_0
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 2.4185, y: 5.5647, z: 0.2}
    yaw_rad: 0
    albedo: 0.12
    movable: false
    steppable: false
  - name: chair_0_leg_2
    group: chair_0
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 1.9985, y: 5.9847, z: 0.2}
    yaw_rad: 0
    albedo: 0.12
    movable: false
    steppable: false
  - name: chair_0_leg_3
    group: chair_0
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 1.9985, y: 5.5647, z: 0.2}
    yaw_rad: 0
    albedo: 0.12
    movable: false
    steppable: false
  - name: chair_0_seat
    group: chair_0
    kind: chair
    shape: box
    size_m: {x: 0.45, y: 0.45, z: 0.05}
    position_m: {x: 2.2085, y: 5.7747, z: 0.425}
    yaw_rad: 0
    albedo: 0.12
    movable: false
    steppable: false
  - name: chair_0_back
    group: chair_0
    kind: chair
    shape: box
    size_m: {x: 0.04, y: 0.45, z: 0.45}
    position_m: {x: 2.0035, y: 5.7747, z: 0.675}
    yaw_rad: 0
    albedo: 0.12
    movable: false
    steppable: false
  - name: chair_1_leg_0
    group: chair_1
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 5.9046, y: 1.091, z: 0.2}
    yaw_rad: 3.141592653589793
    albedo: 0.17
    movable: false
    steppable: false
  - name: chair_1_leg_1
    group: chair_1
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 5.9046, y: 1.511, z: 0.2}
    yaw_rad: 3.141592653589793
    albedo: 0.17
    movable: false
    steppable: false
  - name: chair_1_leg_2
    group: chair_1
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 6.3246, y: 1.091, z: 0.2}
    yaw_rad: 3.141592653589793
    albedo: 0.17
    movable: false
    steppable: false
  - name: chair_1_leg_3
    group: chair_1
    kind: chair
    shape: cylinder
    size_m: {x: 0.03, y: 0.03, z: 0.4}
    position_m: {x: 6.3246, y: 1.511, z: 0.2}
    yaw_rad: 3.141592653589793
    albedo: 0.17
    movable: false
    steppable: false
  - name: chair_1_seat
    group: chair_1
    kind: chair
    shape: box
    size_m: {x: 0.45, y: 0.45, z: 0.05}
    position_m: {x: 6.1146, y: 1.301, z: 0.425}
    yaw_rad: 3.141592653589793
    albedo: 0.17
    movable: false
    steppable: false
  - name: chair_1_back
    group: chair_1
    kind: chair
    shape: box
    size_m: {x: 0.04, y: 0.45, z: 0.45}
    position_m: {x: 6.3196, y: 1.301, z: 0.675}
    yaw_rad: 3.141592653589793
    albedo: 0.17
    movable: false
    steppable: false
  - name: desk_0_leg_0
    group: desk_0
    kind: desk
    shape: cylinder
    size_m: {x: 0.05, y: 0.05, z: 0.71}
    position_m: {x: 0.8348, y: 5.9615, z: 0.355}
    yaw_rad: 1.5707963267948966
    albedo: 0.69
    movable: false
    steppable: false
  - name: desk_0_leg_1
    group: desk_0
    kind: desk
    shape: cylinder
    size_m: {x: 0.05, y: 0.05, z: 0.71}
    position_m: {x: 1.3848, y: 5.9615, z: 0.355}
    yaw_rad: 1.5707963267948966
    albedo: 0.69
    movable: false
    steppable: false
  - name: desk_0_leg_2
    group: desk_0
    kind: desk
    shape: cylinder
    size_m: {x: 0.05, y: 0.05, z: 0.71}
    position_m: {x: 0.8348, y: 4.8115, z: 0.355}
    yaw_rad: 1.5707963267948966
    albedo: 0.69
    movable: false
    steppable: false
  - name: desk_0_leg_3
    group: desk_0
    kind: desk
    shape: cylinder
    size_m: {x: 0.05, y: 0.05, z: 0.71}
    position_m: {x: 1.3848, y: 4.8115, z: 0.355}
    yaw_rad: 1.5707963267948966
    albedo: 0.69
    movable: false
    steppable: false
  - name: desk_0_top
    group: desk_0
    kind: desk
    shape: box
    size_m: {x: 1.2, y: 0.6, z: 0.04}
    position_m: {x: 1.1098, y: 5.3865, z: 0.73}
    yaw_rad: 1.5707963267948966
    albedo: 0.69
    movable: false
    steppable: false
  - name: desk_1_leg_0
    group: desk_1
    kind: desk
    shape: cylinder
    size_m: {x: 0.05, y: 0.05, z: 0.71}
    position_m: {x: 2.7112, y: 1.3182, z: 0.355}
    yaw_rad: -1.5707963267948966
    albedo: 0.67
    movable: false
    steppable: false
  - name: desk_1_leg_1
    group: desk_1
    kind: desk
    shape: cylinder
    size_m: {x: 0.05, y: 0.05, z: 0.71}
    position_m: {x: 2.1612, y: 1.3182, z: 0.355}
    yaw_rad: -1.5707963267948966
    albedo: 0.67
    movable: false
    steppable: false
  - name: desk_1_leg_2
    group: desk_1
    kind: desk
    shape: cylinder
    size_m: {x: 0.05, y: 0.05, z: 0.71}
    position_m: {x: 2.7112, y: 2.4682, z: 0.355}
    yaw_rad: -1.5707963267948966
    albedo: 0.67
    movable: false
    steppable: false
  - name: desk_1_leg_3
    group: desk_1
    kind: desk
    shape: cylinder
    size_m: {x: 0.05, y: 0.05, z: 0.71}
    position_m: {x: 2.1612, y: 2.4682, z: 0.355}
    yaw_rad: -1.5707963267948966
    albedo: 0.67
    movable: false
    steppable: false
  - name: desk_1_top
    group: desk_1
    kind: desk
    shape: box
    size_m: {x: 1.2, y: 0.6, z: 0.04}
    position_m: {x: 2.4362, y: 1.8932, z: 0.73}
    yaw_rad: -1.5707963267948966
    albedo: 0.67
    movable: false
    steppable: false
  - name: cabinet_0
    group: cabinet_0
    kind: cabinet
    shape: box
    size_m: {x: 0.8, y: 0.4, z: 1}
    position_m: {x: 3.415, y: 6.9311, z: 0.5}
    yaw_rad: 3.141592653589793
    albedo: 0.5
    movable: false
    steppable: false
  - name: soup_can_0
    group: soup_can_0
    kind: ycb_soup_can
    shape: cylinder
    size_m: {x: 0.066, y: 0.066, z: 0.101}
    position_m: {x: 6.2682, y: 5.0965, z: 0.0505}
    yaw_rad: -1.1157
    albedo: 0.55
    movable: true
    steppable: false
  - name: banana_1
    group: banana_1
    kind: ycb_banana
    shape: box
    size_m: {x: 0.19, y: 0.036, z: 0.036}
    position_m: {x: 5.3575, y: 5.8659, z: 0.018}
    yaw_rad: 2.1354
    albedo: 0.68
    movable: true
    steppable: true
  - name: mustard_bottle_2
    group: mustard_bottle_2
    kind: ycb_mustard_bottle
    shape: box
    size_m: {x: 0.175, y: 0.085, z: 0.05}
    position_m: {x: 4.4605, y: 7.0452, z: 0.025}
    yaw_rad: 1.3331
    albedo: 0.73
    movable: true
    steppable: true
  - name: sugar_box_3
    group: sugar_box_3
    kind: ycb_sugar_box
    shape: box
    size_m: {x: 0.175, y: 0.089, z: 0.038}
    position_m: {x: 4.3974, y: 6.2746, z: 0.019}
    yaw_rad: 2.5766
    albedo: 0.87
    movable: true
    steppable: true
  - name: cracker_box_4
    group: cracker_box_4
    kind: ycb_cracker_box
    shape: box
    size_m: {x: 0.21, y: 0.158, z: 0.06}
    position_m: {x: 0.7204, y: 4.2067, z: 0.03}
    yaw_rad: -0.8208
    albedo: 0.62
    movable: true
    steppable: true
movers:
  - name: person_0
    shape: cylinder
    size_m: {x: 0.4, y: 0.4, z: 1.7}
    waypoints_m:
      - {x: 6.03, y: 5.1821}
      - {x: 5.1108, y: 4.2629}
    speed_mps: 0.3
    albedo: 0.53
  - name: person_1
    shape: cylinder
    size_m: {x: 0.4, y: 0.4, z: 1.7}
    waypoints_m:
      - {x: 4.6712, y: 5.8788}
      - {x: 3.5697, y: 4.7773}
    speed_mps: 0.3
    albedo: 0.56

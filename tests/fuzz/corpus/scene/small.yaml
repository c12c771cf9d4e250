format: quadnav-scene-1
seed: 3
bounds_min_m: {x: -1, y: -1}
bounds_max_m: {x: 4, y: 3}
start: {x_m: 0, y_m: 0, yaw_rad: 0.5}
goal_m: {x: 3, y: 2}
shortest_path_m: [{x: 0, y: 0}, {x: 3, y: 2}]
objects:
  - {name: box_0, kind: cabinet, shape: box, size_m: {x: 0.5, y: 0.4, z: 1}, position_m: {x: 1, y: 1, z: 0.5}}
  - {name: can_0, group: ycb, kind: ycb_can, shape: cylinder, size_m: {x: 0.07, y: 0.07, z: 0.1}, position_m: {x: 2, y: 0, z: 0.05}, yaw_rad: 1, albedo: 0.9, movable: true, steppable: false}
  - {name: ball_0, kind: ycb_ball, shape: sphere, size_m: {x: 0.05, y: 0.05, z: 0.05}, position_m: {x: 2, y: 1, z: 0.025}, steppable: true}
movers:
  - {name: person_0, shape: cylinder, size_m: {x: 0.4, y: 0.4, z: 1.7}, waypoints_m: [{x: 0, y: 2}, {x: 3, y: 2}], speed_mps: 0.5, albedo: 0.6}
dynamic: {enabled: true, relocate_every_m: 1, relocate_radius_m: 1, move_target: false, mover_speed_mps: 0.3}

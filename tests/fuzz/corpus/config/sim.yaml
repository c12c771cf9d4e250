clock: sim
mode: lockstep
scene_seed: 1000
episode_seed: 18446744073709551615
dynamic: false
front_camera:
  position_body_m: {x: 0.25, y: 0.0, z: 0.05}
  pitch_down_deg: 15
  width: 128
  height: 128
  fov_y_deg: 60.5
  min_range_m: 0.1
  max_range_m: 10
defaults: &d {rate_hz: 13, noise_sigma: 0}
foothold_camera: *d
list: [1, -2, 0x1F, .inf, .nan, ~, "text", [nested], {k: v}]

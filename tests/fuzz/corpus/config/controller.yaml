# controller_service keys, as services read them
clock: sim
health_period_ms: 200
gait: trot
gait_period_s: 0.26
gait_duty: 0.5
joint_gains: sim
body_height_m: 0.28
swing_height_m: 0.06
hind_imitate_front: true
latch_offsets_at_lift_off: false
max_offset_xy_m: 0.1
mpc_horizon: 10
estimator: kalman
stale_state_ms: 50

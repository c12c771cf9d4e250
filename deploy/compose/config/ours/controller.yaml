# controller_service config for policy ours, written by deploy/compose/generate (quadnav bench --configs-only); regenerate, do not edit
clock: sim
estimator: ground_truth
stale_state_ms: 12000

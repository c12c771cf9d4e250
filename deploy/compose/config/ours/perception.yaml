# perception_service config for policy ours, written by deploy/compose/generate (quadnav bench --configs-only); regenerate, do not edit
clock: sim
foothold_nice: 0
nav_enabled: true
foothold_enabled: true
foothold_mode: policy
nav_unstick: off
nav_model: /usr/local/share/quadnav/models/nav_policy.pt
foothold_model: /usr/local/share/quadnav/models/foothold_policy.pt

# perception_service config for policy ours, written by deploy/compose/generate; regenerate, do not edit
clock: sim
nav_enabled: true
foothold_enabled: true
foothold_mode: policy

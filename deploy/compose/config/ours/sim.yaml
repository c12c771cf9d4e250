# sim_service config for policy ours, written by deploy/compose/generate (quadnav bench --configs-only); regenerate, do not edit
mode: lockstep
clock: sim
autostart: false
lockstep_timeout_ms: 10000
nav_latency_ms: 12
foothold_latency_ms: 8
actuation_delay_ticks: 1

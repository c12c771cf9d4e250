# The embedded default process set: every quadnav service on this machine, over loopback DDS.
# `quadnav launch` with no file runs this one; `quadnav launch deploy/local.yaml` is the same.
# Keys (docs/launch.md has them all): name, domain, dds_config, ready_timeout_s,
# stop_timeout_s, health_timeout_s, and per process name, executable, args, env, domain,
# required, health, restart (never | on-failure | always), max_restarts, restart_delay_ms.
name: local
domain: 0
dds_config: loopback
processes:
  - name: sim
    executable: sim_service
    restart: on-failure
  - name: controller
    executable: controller_service
    restart: on-failure
  - name: perception
    executable: perception_service
    restart: on-failure

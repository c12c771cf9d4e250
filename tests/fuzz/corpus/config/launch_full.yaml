name: local                  # required
domain: 0                    # DDS domain of every process unless one overrides it
dds_config: loopback         # 'loopback' (built in) or a Cyclone XML file, relative to this file
ready_timeout_s: 15          # each process must report ready within this
stop_timeout_s: 3            # SIGTERM, then SIGKILL after this
health_timeout_s: 3          # a ready process silent this long is killed as hung
processes:
  - name: sim                # instance name (QUADNAV_NAME), log file name; unique
    executable: sim_service  # bare name: the launcher's own folder, then PATH; or a path
    args: [--log-level, info]
    env: {KEY: value}
    domain: 0
    required: true           # when it is gone for good, the set stops (exit 1)
    health: true             # false: ready once started (for programs without health)
    restart: on-failure      # never | on-failure | always
    max_restarts: 3
    restart_delay_ms: 500

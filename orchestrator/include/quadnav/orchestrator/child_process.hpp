#pragma once
// Starting and stopping one service process the way the orchestrator's workers do: its own
// process group, dying with its parent, its output appended to a log file.

#include <sys/types.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace quadnav::orchestrator {

struct ServiceLaunch {
  std::filesystem::path exe;     ///< the service binary
  uint32_t domain = 0;           ///< --domain
  std::string dds_config;        ///< --dds-config: loopback, lan or a file
  std::filesystem::path config;  ///< --config
  std::filesystem::path log;     ///< stdout and stderr, appended
  std::string log_level = "info";
  int cpu = -1;  ///< >= 0: the process (and every thread it starts) runs on this CPU only
};

/// Forks and execs the service; returns its pid (also its process group). Throws
/// std::runtime_error when it cannot fork or `cpu` is not one of usable_cpus(). An exec failure
/// shows as exit 127 with the reason in the log.
pid_t spawn_service(const ServiceLaunch& launch);

/// The CPUs this process may run on (its affinity mask), in ascending order.
std::vector<int> usable_cpus();

/// Pins the calling thread (and the threads it starts afterwards) to `cpu`. Throws
/// std::runtime_error naming the CPU when the kernel refuses.
void pin_this_thread(int cpu);

/// SIGTERM to the process group, SIGKILL after `grace`; reaps it. No-op for pid <= 0.
void stop_service(pid_t pid, std::chrono::milliseconds grace = std::chrono::seconds(3));

/// When the process has exited, how ("exited with 1", "was killed by signal 9") and reaps it;
/// empty while it runs.
std::string exit_reason(pid_t pid);

/// The last `bytes` of a log file, for error messages.
std::string log_tail(const std::filesystem::path& log, size_t bytes = 600);

}  // namespace quadnav::orchestrator

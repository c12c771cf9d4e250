#pragma once
// Starting and stopping one service process the way the orchestrator's workers do: its own
// process group, dying with its parent, its output appended to a log file.

#include <sys/types.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <string>

namespace quadnav::orchestrator {

struct ServiceLaunch {
  std::filesystem::path exe;     ///< the service binary
  uint32_t domain = 0;           ///< --domain
  std::string dds_config;        ///< --dds-config: loopback, lan or a file
  std::filesystem::path config;  ///< --config
  std::filesystem::path log;     ///< stdout and stderr, appended
  std::string log_level = "info";
};

/// Forks and execs the service; returns its pid (also its process group). Throws
/// std::runtime_error when it cannot fork. An exec failure shows as exit 127 with the reason in
/// the log.
pid_t spawn_service(const ServiceLaunch& launch);

/// SIGTERM to the process group, SIGKILL after `grace`; reaps it. No-op for pid <= 0.
void stop_service(pid_t pid, std::chrono::milliseconds grace = std::chrono::seconds(3));

/// When the process has exited, how ("exited with 1", "was killed by signal 9") and reaps it;
/// empty while it runs.
std::string exit_reason(pid_t pid);

/// The last `bytes` of a log file, for error messages.
std::string log_tail(const std::filesystem::path& log, size_t bytes = 600);

}  // namespace quadnav::orchestrator

#pragma once
// Starting and stopping one service process the way the orchestrator's workers do: its own
// process group, dying with its parent, its output appended to a log file.

#include <sys/types.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "quadnav/services/domain_lock.hpp"

namespace quadnav::orchestrator {

struct ServiceLaunch {
  std::filesystem::path exe;     ///< the service binary
  uint32_t domain = 0;           ///< --domain
  std::string dds_config;        ///< --dds-config: loopback, lan or a file
  std::filesystem::path config;  ///< --config
  std::filesystem::path log;     ///< stdout and stderr, appended
  std::string log_level = "info";
  /// The CPUs the process (and every thread it starts) may run on; empty: as its parent may.
  std::vector<int> cpus;
};

/// The CPUs this process may run on (its affinity mask), in ascending order.
std::vector<int> allowed_cpus();

/// How `workers` process sets share `cpus` (see allowed_cpus): none pinned (an empty list for
/// each) with one worker or one CPU, where a set's three processes gain from running on every
/// core at once; else each set on its own CPUs, `cpus` split into `workers` runs as even as
/// they can be (4 CPUs, 2 workers: {0, 1} and {2, 3}), or with more workers than CPUs worker k
/// on CPU k mod the count. A set in lockstep hands every tick from process to process: on one
/// core those hand-offs need no idle core woken, and two sets stop queueing behind each other
/// (docs/benchmarks.md, "benchmark").
std::vector<std::vector<int>> worker_cpu_sets(const std::vector<int>& cpus, int workers);

/// Forks and execs the service, on `launch.cpus` when given; returns its pid (also its process
/// group). Throws std::runtime_error when it cannot fork or when a CPU is out of range. An exec
/// failure shows as exit 127 with the reason in the log.
pid_t spawn_service(const ServiceLaunch& launch);

/// Moves every thread of process `pid` onto `cpus` (as spawn_service's `cpus`). False when
/// the process is gone or the kernel refuses the mask.
bool set_process_cpus(pid_t pid, const std::vector<int>& cpus);

/// SIGTERM to the process group, SIGKILL after `grace`; reaps it. No-op for pid <= 0.
void stop_service(pid_t pid, std::chrono::milliseconds grace = std::chrono::seconds(3));

/// When the process has exited, how ("exited with 1", "was killed by signal 9") and reaps it;
/// empty while it runs.
std::string exit_reason(pid_t pid);

// DomainLock and claim_domains live in quadnav_services, for the bench programs too
using services::claim_domains;
using services::DomainLock;

/// The last `bytes` of a log file, for error messages.
std::string log_tail(const std::filesystem::path& log, size_t bytes = 600);

}  // namespace quadnav::orchestrator

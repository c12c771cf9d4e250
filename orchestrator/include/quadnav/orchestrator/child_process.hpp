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

/// This machine's claim on one DDS domain for one process set, so that two process sets (two
/// benches, a bench and `quadnav launch`) never share a domain and read each other's topics.
/// It is an flock on `<lock dir>/domain-<N>.lock`, where the lock dir is $QUADNAV_LOCK_DIR or
/// /tmp/quadnav-locks; the file names the holder (pid and command). The kernel drops the lock
/// when the holder exits, however it exits, so a killed run leaves no stale claim, and the
/// services a holder starts die with it (PR_SET_PDEATHSIG). A process set on another host is
/// not seen: there the domain numbers are the deploy config's to keep apart.
class DomainLock {
 public:
  /// Takes the claim on `domain` for `holder` (e.g. the command line). Returns false, with
  /// *held_by naming the current holder, when another process has it. Throws
  /// std::runtime_error when the lock file cannot be created (naming it).
  static bool try_take(uint32_t domain, const std::string& holder, DomainLock* lock,
                       std::string* held_by);
  DomainLock() = default;
  DomainLock(DomainLock&& other) noexcept;
  DomainLock& operator=(DomainLock&& other) noexcept;
  DomainLock(const DomainLock&) = delete;
  DomainLock& operator=(const DomainLock&) = delete;
  ~DomainLock();
  uint32_t domain() const { return domain_; }

 private:
  int fd_ = -1;
  uint32_t domain_ = 0;
};

/// Claims `count` domains for `holder`. With `exact`, they are first, first + 1, ...: one held
/// elsewhere throws std::invalid_argument naming it, its holder and a free range. Without, the
/// first `count` free domains from `first` up (to 232) are taken. Throws std::invalid_argument
/// when there are not enough.
std::vector<DomainLock> claim_domains(uint32_t first, int count, bool exact,
                                      const std::string& holder);

/// The last `bytes` of a log file, for error messages.
std::string log_tail(const std::filesystem::path& log, size_t bytes = 600);

}  // namespace quadnav::orchestrator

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

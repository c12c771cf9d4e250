#pragma once
// Claims on DDS domains, so that two process sets on one machine never share one.

#include <sys/types.h>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace quadnav::services {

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
  /// A share of the claim, for one service of a set: any number of services hold shares of
  /// one domain at once (a set's sim, controller and perception), and while one does, nobody
  /// takes the whole claim (a bench or a launch refuses the domain, naming it). Returns false,
  /// with *held_by naming the holder, when another process has the whole claim.
  static bool try_share(uint32_t domain, const std::string& holder, DomainLock* lock,
                        std::string* held_by);
  /// Whether nobody holds `domain` now, found by an instant's whole claim that leaves the
  /// file's description as it was (a service starting in that instant retries its share).
  static bool is_free(uint32_t domain);
  DomainLock() = default;
  DomainLock(DomainLock&& other) noexcept;
  DomainLock& operator=(DomainLock&& other) noexcept;
  DomainLock(const DomainLock&) = delete;
  DomainLock& operator=(const DomainLock&) = delete;
  ~DomainLock();
  uint32_t domain() const { return domain_; }

 private:
  static bool try_lock(uint32_t domain, const std::string& holder, DomainLock* lock,
                       std::string* held_by, int operation, bool describe);
  int fd_ = -1;
  uint32_t domain_ = 0;
};

/// The environment variable a claim's holder gives the services it starts, holding its pid, so
/// that a service started through a wrapper (whose parent is not the holder) knows the claim
/// is its own set's.
inline constexpr const char* kClaimedByVariable = "QUADNAV_CLAIMED_BY";

/// The pid in a holder's description ("pid 123: quadnav bench ..."), or -1.
pid_t holder_pid(const std::string& held_by);

/// Claims `count` domains for `holder`. With `exact`, they are first, first + 1, ...: one held
/// elsewhere throws std::invalid_argument naming it, its holder and a free range. Without, the
/// first `count` free domains from `first` up (to 232) are taken. Throws std::invalid_argument
/// when there are not enough.
std::vector<DomainLock> claim_domains(uint32_t first, int count, bool exact,
                                      const std::string& holder);

/// For a program's main (the bench programs): claims `count` domains from `first` on exactly,
/// for `program`; when it cannot, prints why after "`program`: " to stderr and returns nothing.
std::optional<std::vector<DomainLock>> claim_domains_or_explain(const std::string& program,
                                                                uint32_t first, int count);

}  // namespace quadnav::services

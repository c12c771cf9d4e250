#pragma once
// Health: each process says periodically what it is, whether it is ready and what it refused.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <list>
#include <mutex>
#include <string>
#include <thread>

#include "quadnav/services/dds.hpp"
#include "quadnav/services/logging.hpp"

namespace quadnav::services {

/// Publishes this process's msg::Health on the `health` topic every `period` from its own
/// thread, and at once whenever the state changes.
///
/// The thread says the process and its participant are alive, not that the service works: a
/// main loop stuck in a call would go on looking ready. So each loop that does the service's
/// work holds a Loop and beats it on every turn (and inside each bounded wait). While a ready
/// or degraded service has a loop that has not beaten for `stall_timeout`, the samples say
/// FAILED, "main loop '<name>' stalled ...", and the systemd watchdog is no longer fed: the
/// launcher and systemd then kill and restart the process. A turn of the loop puts the
/// service's own state back. A zero stall_timeout turns the check off.
class HealthReporter final {
 public:
  HealthReporter(const Participant& participant, const std::string& name,
                 const std::string& service, const RejectLog& rejects,
                 std::chrono::milliseconds period, Logger logger = nullptr,
                 std::chrono::milliseconds stall_timeout = std::chrono::milliseconds(0));
  ~HealthReporter();
  HealthReporter(const HealthReporter&) = delete;
  HealthReporter& operator=(const HealthReporter&) = delete;

  struct LoopEntry {
    std::string name;
    std::atomic<int64_t> beat_ns{0};
  };
  /// One watched loop, from its construction (its first beat) to its destruction (a loop that
  /// ended is not a stalled one). beat() is one relaxed atomic store: cheap enough for every
  /// turn of a 1 kHz loop.
  class Loop final {
   public:
    Loop(HealthReporter& health, std::string name);
    ~Loop();
    Loop(const Loop&) = delete;
    Loop& operator=(const Loop&) = delete;
    void beat() { entry_->beat_ns.store(Clock::steady_ns(), std::memory_order_relaxed); }

   private:
    HealthReporter& health_;
    std::list<LoopEntry>::iterator entry_;
  };
  std::chrono::milliseconds stall_timeout() const { return stall_timeout_; }

  void set_state(quadnav_msg_HealthState state, const std::string& message = {});
  quadnav_msg_HealthState state() const { return state_.load(); }
  /// What the service was configured to run, sent in every sample from now on (Health.role).
  void set_role(const std::string& role);
  /// Counted by the service whenever a deadline passes unmet (e.g. a lockstep timeout).
  void count_deadline_miss() { ++deadline_misses_; }

 private:
  void publish();
  void loop();
  void notify_systemd(quadnav_msg_HealthState state, const std::string& message);  // under mutex_
  /// The loop that has not beaten for longest, and for how long, when that is over the stall
  /// timeout; under mutex_.
  const LoopEntry* stalled_loop(int64_t now_ns, int64_t* age_ns) const;

  Topic<msg::Health> topic_;
  Writer<msg::Health> writer_;
  std::string name_;
  std::string service_;
  const RejectLog& rejects_;
  std::chrono::milliseconds period_;
  Logger logger_;
  std::chrono::milliseconds stall_timeout_;
  int64_t start_ns_;
  std::atomic<quadnav_msg_HealthState> state_{quadnav_msg_HEALTH_STARTING};
  std::atomic<uint64_t> deadline_misses_{0};
  std::mutex mutex_;  // guards message_, role_, stop_, loops_ (not their beats) and publishing
  std::condition_variable cv_;
  std::string message_;
  std::string role_;
  std::list<LoopEntry> loops_;
  std::string stalled_;  // the loop reported stalled, empty when none
  bool stop_ = false;
  bool notified_ready_ = false;
  std::thread thread_;
};

std::string_view to_string(quadnav_msg_HealthState state);

}  // namespace quadnav::services

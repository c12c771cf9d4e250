#pragma once
// Health: each process says periodically what it is, whether it is ready and what it refused.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>

#include "quadnav/services/dds.hpp"

namespace quadnav::services {

/// Publishes this process's msg::Health on the `health` topic every `period` from its own
/// thread, and at once whenever the state changes.
class HealthReporter final {
 public:
  HealthReporter(const Participant& participant, const std::string& name,
                 const std::string& service, const RejectLog& rejects,
                 std::chrono::milliseconds period);
  ~HealthReporter();
  HealthReporter(const HealthReporter&) = delete;
  HealthReporter& operator=(const HealthReporter&) = delete;

  void set_state(quadnav_msg_HealthState state, const std::string& message = {});
  quadnav_msg_HealthState state() const { return state_.load(); }
  /// What the service was configured to run, sent in every sample from now on (Health.role).
  void set_role(const std::string& role);
  /// Counted by the service whenever a deadline passes unmet (e.g. a lockstep timeout).
  void count_deadline_miss() { ++deadline_misses_; }

 private:
  void publish();
  void loop();
  void notify_systemd(quadnav_msg_HealthState state);  // under mutex_

  Topic<msg::Health> topic_;
  Writer<msg::Health> writer_;
  std::string name_;
  std::string service_;
  const RejectLog& rejects_;
  std::chrono::milliseconds period_;
  int64_t start_ns_;
  std::atomic<quadnav_msg_HealthState> state_{quadnav_msg_HEALTH_STARTING};
  std::atomic<uint64_t> deadline_misses_{0};
  std::mutex mutex_;  // guards message_, role_, stop_ and publishing
  std::condition_variable cv_;
  std::string message_;
  std::string role_;
  bool stop_ = false;
  bool notified_ready_ = false;
  std::thread thread_;
};

std::string_view to_string(quadnav_msg_HealthState state);

}  // namespace quadnav::services

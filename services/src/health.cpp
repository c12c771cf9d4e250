#include "quadnav/services/health.hpp"

#include <systemd/sd-daemon.h>
#include <unistd.h>

#include <cstdint>

namespace quadnav::services {

std::string_view to_string(quadnav_msg_HealthState state) {
  switch (state) {
    case quadnav_msg_HEALTH_STARTING:
      return "starting";
    case quadnav_msg_HEALTH_READY:
      return "ready";
    case quadnav_msg_HEALTH_DEGRADED:
      return "degraded";
    case quadnav_msg_HEALTH_STOPPING:
      return "stopping";
    case quadnav_msg_HEALTH_FAILED:
      return "failed";
  }
  return "unknown";
}

HealthReporter::HealthReporter(const Participant& participant, const std::string& name,
                               const std::string& service, const RejectLog& rejects,
                               std::chrono::milliseconds period)
    : topic_(participant),
      // health is always stamped in wall time: it is about the process, not the episode
      writer_(participant, topic_, HeaderStamp{name, nullptr}),
      name_(name),
      service_(service),
      rejects_(rejects),
      period_(period),
      start_ns_(Clock::steady_ns()) {
  publish();
  thread_ = std::thread([this] { loop(); });
}

HealthReporter::~HealthReporter() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

void HealthReporter::set_state(quadnav_msg_HealthState state, const std::string& message) {
  {
    std::lock_guard lock(mutex_);
    state_.store(state);
    message_ = message;
  }
  publish();
}

void HealthReporter::set_role(const std::string& role) {
  std::lock_guard lock(mutex_);
  role_ = role;
}

void HealthReporter::publish() {
  std::lock_guard lock(mutex_);
  msg::Health h{};
  set_field(h.name, name_);
  set_field(h.service, service_);
  h.state = state_.load();
  h.pid = static_cast<int32_t>(getpid());
  h.uptime_s = static_cast<double>(Clock::steady_ns() - start_ns_) * 1e-9;
  h.samples_rejected = rejects_.total();
  h.deadline_misses = deadline_misses_.load();
  set_field(h.message, message_);
  set_field(h.role, role_);
  writer_.publish(h);
  notify_systemd(h.state);
}

// Under systemd (Type=notify): READY=1 once the service reports ready, STOPPING=1 when it
// stops, and the watchdog fed with every health sample while the service is ready or
// degraded. Without NOTIFY_SOCKET (not started by systemd) sd_notify does nothing.
void HealthReporter::notify_systemd(quadnav_msg_HealthState state) {
  const bool serving = state == quadnav_msg_HEALTH_READY || state == quadnav_msg_HEALTH_DEGRADED;
  if (serving && !notified_ready_) {
    notified_ready_ = true;
    sd_notifyf(0, "READY=1\nSTATUS=%s %s", std::string(to_string(state)).c_str(), message_.c_str());
  } else if (state == quadnav_msg_HEALTH_STOPPING) {
    sd_notify(0, "STOPPING=1");
  }
  uint64_t watchdog_usec = 0;
  if (serving && sd_watchdog_enabled(0, &watchdog_usec) > 0) sd_notify(0, "WATCHDOG=1");
}

void HealthReporter::loop() {
  std::unique_lock lock(mutex_);
  while (!stop_) {
    cv_.wait_for(lock, period_, [this] { return stop_; });
    if (stop_) break;
    lock.unlock();
    publish();
    lock.lock();
  }
}

}  // namespace quadnav::services

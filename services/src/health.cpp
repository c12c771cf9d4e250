#include "quadnav/services/health.hpp"

#include <unistd.h>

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
  writer_.publish(h);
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

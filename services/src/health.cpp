#include "quadnav/services/health.hpp"

#include <systemd/sd-daemon.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <iterator>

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
                               std::chrono::milliseconds period, Logger logger,
                               std::chrono::milliseconds stall_timeout)
    : topic_(participant),
      // health is always stamped in wall time: it is about the process, not the episode
      writer_(participant, topic_, HeaderStamp{name, nullptr}),
      name_(name),
      service_(service),
      rejects_(rejects),
      period_(period),
      logger_(std::move(logger)),
      stall_timeout_(stall_timeout),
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

namespace {
bool serving(quadnav_msg_HealthState s) {
  return s == quadnav_msg_HEALTH_READY || s == quadnav_msg_HEALTH_DEGRADED;
}
}  // namespace

void HealthReporter::set_state(quadnav_msg_HealthState state, const std::string& message) {
  {
    std::lock_guard lock(mutex_);
    // a loop made while the service started (a model loading, say) is watched from here on
    if (serving(state) && !serving(state_.load())) {
      const int64_t now_ns = Clock::steady_ns();
      for (LoopEntry& entry : loops_) entry.beat_ns.store(now_ns, std::memory_order_relaxed);
    }
    state_.store(state);
    message_ = message;
  }
  publish();
}

void HealthReporter::set_role(const std::string& role) {
  std::lock_guard lock(mutex_);
  role_ = role;
}

HealthReporter::Loop::Loop(HealthReporter& health, std::string name) : health_(health) {
  std::lock_guard lock(health_.mutex_);
  health_.loops_.emplace_back();
  entry_ = std::prev(health_.loops_.end());
  entry_->name = std::move(name);
  beat();
}

HealthReporter::Loop::~Loop() {
  std::lock_guard lock(health_.mutex_);
  health_.loops_.erase(entry_);
}

const HealthReporter::LoopEntry* HealthReporter::stalled_loop(int64_t now_ns,
                                                              int64_t* age_ns) const {
  if (stall_timeout_.count() <= 0) return nullptr;
  const LoopEntry* oldest = nullptr;
  for (const LoopEntry& entry : loops_) {
    const int64_t age = now_ns - entry.beat_ns.load(std::memory_order_relaxed);
    if (oldest == nullptr || age > *age_ns) {
      oldest = &entry;
      *age_ns = age;
    }
  }
  const int64_t limit = std::chrono::nanoseconds(stall_timeout_).count();
  return oldest != nullptr && *age_ns > limit ? oldest : nullptr;
}

void HealthReporter::publish() {
  std::lock_guard lock(mutex_);
  msg::Health h{};
  set_field(h.name, name_);
  set_field(h.service, service_);
  h.state = state_.load();
  const int64_t now_ns = Clock::steady_ns();
  h.pid = static_cast<int32_t>(getpid());
  h.uptime_s = static_cast<double>(now_ns - start_ns_) * 1e-9;
  h.samples_rejected = rejects_.total();
  h.deadline_misses = deadline_misses_.load();
  std::string message = message_;
  // only a service that says it serves can be stalled: starting, it may still load a model;
  // stopping, its loops are ending
  int64_t age_ns = 0;
  const LoopEntry* stalled = serving(h.state) ? stalled_loop(now_ns, &age_ns) : nullptr;
  bool recovered = false;
  if (stalled != nullptr) {
    h.state = quadnav_msg_HEALTH_FAILED;
    message =
        fmt::format("main loop '{}' stalled: no turn for {:.1f} s (stall_timeout_ms {})",
                    stalled->name, static_cast<double>(age_ns) * 1e-9, stall_timeout_.count());
    if (stalled_ != stalled->name && logger_) logger_->error("{}", message);
    stalled_ = stalled->name;
  } else if (!stalled_.empty()) {
    // turning again, or no longer watched (stopping)
    if (serving(h.state) && logger_) logger_->warn("main loop '{}' turns again", stalled_);
    recovered = serving(h.state);
    stalled_.clear();
  }
  set_field(h.message, message);
  set_field(h.role, role_);
  writer_.publish(h);
  notify_systemd(h.state, message);
  if (recovered) {
    sd_notifyf(0, "STATUS=%s %s", std::string(to_string(h.state)).c_str(), message.c_str());
  }
}

// Under systemd (Type=notify): READY=1 once the service reports ready, STOPPING=1 when it
// stops, and the watchdog fed with every health sample while the service is ready or
// degraded. A stalled main loop reads as failed: the feed stops, and systemd's watchdog kills
// the process. Without NOTIFY_SOCKET (not started by systemd) sd_notify does nothing.
void HealthReporter::notify_systemd(quadnav_msg_HealthState state, const std::string& message) {
  if (serving(state) && !notified_ready_) {
    notified_ready_ = true;
    sd_notifyf(0, "READY=1\nSTATUS=%s %s", std::string(to_string(state)).c_str(), message.c_str());
  } else if (state == quadnav_msg_HEALTH_STOPPING) {
    sd_notify(0, "STOPPING=1");
  } else if (state == quadnav_msg_HEALTH_FAILED) {
    sd_notifyf(0, "STATUS=failed %s", message.c_str());
  }
  uint64_t watchdog_usec = 0;
  if (serving(state) && sd_watchdog_enabled(0, &watchdog_usec) > 0) sd_notify(0, "WATCHDOG=1");
}

void HealthReporter::loop() {
  // systemd's watchdog (WatchdogSec 2-10 s in deploy/systemd) is fed at least four times in
  // its period, whatever health_period_ms says (up to 10 s): between two samples the feed
  // only checks that no main loop has stalled, and a stall it is first to see is published
  // at once, so the Health topic and systemd's STATUS say why before the watchdog kills
  using SteadyClock = std::chrono::steady_clock;
  uint64_t watchdog_usec = 0;
  std::chrono::milliseconds wake = period_;
  if (sd_watchdog_enabled(0, &watchdog_usec) > 0) {
    const auto quarter = std::chrono::milliseconds(watchdog_usec / 4000);
    wake = std::clamp(quarter, std::chrono::milliseconds(1), period_);
  }
  auto next_sample = SteadyClock::now() + period_;
  std::unique_lock lock(mutex_);
  while (!stop_) {
    cv_.wait_until(lock, std::min(SteadyClock::now() + wake, next_sample),
                   [this] { return stop_; });
    if (stop_) break;
    int64_t age_ns = 0;
    const bool due = SteadyClock::now() >= next_sample;
    const bool newly_stalled = !due && serving(state_.load()) && stalled_.empty() &&
                               stalled_loop(Clock::steady_ns(), &age_ns) != nullptr;
    if (due || newly_stalled) {
      next_sample = SteadyClock::now() + period_;
      lock.unlock();
      publish();
      lock.lock();
      continue;
    }
    if (serving(state_.load()) && stalled_loop(Clock::steady_ns(), &age_ns) == nullptr) {
      sd_notify(0, "WATCHDOG=1");
    }
  }
}

}  // namespace quadnav::services

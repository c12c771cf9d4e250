#pragma once
// The one clock of a process: simulated time (driven by sim/clock) or wall time.

#include <atomic>
#include <cstdint>
#include <string_view>

#include "quadnav/services/messages.hpp"

namespace quadnav::services {

/// Stamps and deadlines read this. In sim mode time stands still until advance_to() moves it;
/// in wall mode it is CLOCK_REALTIME, so stamps from different hosts compare (given NTP).
class Clock final {
 public:
  enum class Kind { kSim, kWall };

  explicit Clock(Kind kind) : kind_(kind) {}
  Clock(const Clock&) = delete;
  Clock& operator=(const Clock&) = delete;

  Kind kind() const { return kind_; }
  msg::ClockKind msg_kind() const {
    return kind_ == Kind::kSim ? quadnav_msg_CLOCK_SIM : quadnav_msg_CLOCK_WALL;
  }

  /// Nanoseconds: sim time since the episode began, or wall time since the UNIX epoch.
  int64_t now_ns() const;

  /// Moves sim time forward (ignored in wall mode; never moves backwards except by reset()).
  void advance_to(int64_t sim_time_ns);
  /// Sets sim time back to zero, as at an episode reset.
  void reset() { sim_ns_.store(0); }

  static int64_t wall_ns();
  /// Monotonic nanoseconds, for measuring intervals.
  static int64_t steady_ns();

 private:
  Kind kind_;
  std::atomic<int64_t> sim_ns_{0};
};

/// Parses "sim" or "wall"; throws std::invalid_argument otherwise.
Clock::Kind parse_clock_kind(std::string_view text);

}  // namespace quadnav::services

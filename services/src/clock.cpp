#include "quadnav/services/clock.hpp"

#include <chrono>
#include <stdexcept>
#include <string>

namespace quadnav::services {

int64_t Clock::now_ns() const { return kind_ == Kind::kSim ? sim_ns_.load() : wall_ns(); }

void Clock::advance_to(int64_t sim_time_ns) {
  int64_t current = sim_ns_.load();
  while (sim_time_ns > current && !sim_ns_.compare_exchange_weak(current, sim_time_ns)) {
  }
}

int64_t Clock::wall_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

int64_t Clock::steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

Clock::Kind parse_clock_kind(std::string_view text) {
  if (text == "sim") return Clock::Kind::kSim;
  if (text == "wall") return Clock::Kind::kWall;
  throw std::invalid_argument("expected 'sim' or 'wall', got '" + std::string(text) + "'");
}

}  // namespace quadnav::services

#include "quadnav/perception/nav_unstick.hpp"

#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace quadnav::perception {

NavUnstickMode nav_unstick_mode(const std::string& name) {
  if (name == "off") return NavUnstickMode::kOff;
  if (name == "hold") return NavUnstickMode::kHold;
  if (name == "back") return NavUnstickMode::kBack;
  throw std::invalid_argument(fmt::format("unstick mode '{}' is not one of off, hold, back", name));
}

const char* to_string(NavUnstickMode mode) {
  switch (mode) {
    case NavUnstickMode::kHold:
      return "hold";
    case NavUnstickMode::kBack:
      return "back";
    case NavUnstickMode::kOff:
      break;
  }
  return "off";
}

void validate(const NavUnstickConfig& c) {
  if (c.window < 2 || c.window > 10000) {
    throw std::invalid_argument(
        fmt::format("unstick window {} decisions is outside [2, 10000]", c.window));
  }
  if (!(c.min_progress_m > 0.0 && c.min_progress_m <= 10.0)) {
    throw std::invalid_argument(
        fmt::format("unstick min_progress_m {} is outside (0, 10] m", c.min_progress_m));
  }

  if (c.hold < 1 || c.hold > 1000) {
    throw std::invalid_argument(fmt::format("unstick hold {} is outside [1, 1000]", c.hold));
  }
  if (c.back < 1 || c.back > 1000) {
    throw std::invalid_argument(fmt::format("unstick back {} is outside [1, 1000]", c.back));
  }
}

NavUnstick::NavUnstick(NavUnstickConfig config) : config_(config) { validate(config_); }

void NavUnstick::reset() {
  recent_.clear();
  held_action_ = -1;
  left_ = 0;
  overridden_ = 0;
  stalls_ = 0;
}

namespace {

// The grid's slowest (most backward) speed with the yaw rate nearest zero.
int straight_back(const NavActionGrid& actions) {
  int best = 0;
  for (int a = 1; a < actions.size(); ++a) {
    const double dv = actions.v_mps(a) - actions.v_mps(best);
    if (dv < 0.0 ||
        (dv == 0.0 && std::abs(actions.yaw_rad_s(a)) < std::abs(actions.yaw_rad_s(best)))) {
      best = a;
    }
  }
  return best;
}

}  // namespace

int NavUnstick::choose(const Eigen::Vector2d& xy, int policy_action, const NavActionGrid& actions) {
  if (config_.mode == NavUnstickMode::kOff) return policy_action;
  const int stalls_before = stalls_;
  const int a = pick(xy, policy_action, actions);
  if (a != policy_action) {
    ++overridden_;
    ++overridden_total_;
  }
  stalls_total_ += static_cast<uint64_t>(stalls_ - stalls_before);
  return a;
}

int NavUnstick::pick(const Eigen::Vector2d& xy, int policy_action, const NavActionGrid& actions) {
  recent_.push_back(xy);
  while (static_cast<int>(recent_.size()) > config_.window + 1) recent_.pop_front();
  if (left_ > 0) {
    --left_;
    if (config_.mode == NavUnstickMode::kBack && left_ == 0) {
      // the window refills before another stall can be found: the policy gets its turn
      recent_.clear();
    }
    return held_action_;
  }
  const bool stalled = static_cast<int>(recent_.size()) > config_.window &&
                       (recent_.back() - recent_.front()).norm() < config_.min_progress_m;
  if (!stalled) {
    held_action_ = -1;
    return policy_action;
  }
  if (config_.mode == NavUnstickMode::kHold) {
    if (held_action_ < 0) ++stalls_;
    held_action_ = policy_action;
    left_ = config_.hold - 1;
    return policy_action;
  }
  ++stalls_;
  held_action_ = straight_back(actions);
  left_ = config_.back - 1;
  if (left_ == 0) recent_.clear();
  return held_action_;
}

}  // namespace quadnav::perception

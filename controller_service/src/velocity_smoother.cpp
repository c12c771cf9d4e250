#include "quadnav/controller/velocity_smoother.hpp"

#include <algorithm>
#include <cmath>

namespace quadnav::controller {
namespace {

double approach(double from, double to, double max_change) {
  return from + std::clamp(to - from, -max_change, max_change);
}

}  // namespace

bool VelocitySmoother::command(const ComVelocity& t, double now_s) {
  const bool finite = std::isfinite(t.v_forward_mps) && std::isfinite(t.v_lateral_mps) &&
                      std::isfinite(t.yaw_rate_rad_s);
  if (!finite || std::abs(t.v_forward_mps) > config_.max_forward_mps ||
      std::abs(t.v_lateral_mps) > config_.max_lateral_mps ||
      std::abs(t.yaw_rate_rad_s) > config_.max_yaw_rate_rad_s) {
    ++rejected_;
    return false;
  }
  target_ = t;
  last_command_s_ = now_s;
  has_command_ = true;
  return true;
}

const ComVelocity& VelocitySmoother::step(double now_s, double dt_s) {
  const ComVelocity goal = timed_out(now_s) ? ComVelocity{} : target_;
  out_.v_forward_mps = approach(out_.v_forward_mps, goal.v_forward_mps, config_.accel_mps2 * dt_s);
  out_.v_lateral_mps = approach(out_.v_lateral_mps, goal.v_lateral_mps, config_.accel_mps2 * dt_s);
  out_.yaw_rate_rad_s =
      approach(out_.yaw_rate_rad_s, goal.yaw_rate_rad_s, config_.yaw_accel_rad_s2 * dt_s);
  return out_;
}

void VelocitySmoother::reset() {
  target_ = {};
  out_ = {};
  has_command_ = false;
}

}  // namespace quadnav::controller

#pragma once
// COM command smoothing (acceleration limits, like ROS's velocity smoother) and the command
// deadline: without a fresh command the robot decelerates to a stand.

#include <cstdint>

namespace quadnav::controller {

struct ComVelocity {
  double v_forward_mps = 0.0;
  double v_lateral_mps = 0.0;
  double yaw_rate_rad_s = 0.0;
};

struct SmootherConfig {
  double max_forward_mps = 0.5;  ///< commands beyond these are rejected, not clamped
  double max_lateral_mps = 0.3;
  double max_yaw_rate_rad_s = 1.0;
  double accel_mps2 = 0.6;
  double yaw_accel_rad_s2 = 1.5;
  double deadline_s = 0.5;  ///< no command for this long: decelerate to zero
};

class VelocitySmoother final {
 public:
  explicit VelocitySmoother(const SmootherConfig& config) : config_(config) {}

  /// Takes a new target at time `now_s`; false (and counted) when it is non-finite or out of
  /// range, in which case the previous target stays.
  bool command(const ComVelocity& target, double now_s);
  /// Moves the output toward the target by at most the acceleration limits; returns it.
  const ComVelocity& step(double now_s, double dt_s);
  const ComVelocity& output() const { return out_; }
  bool timed_out(double now_s) const {
    return !has_command_ || now_s - last_command_s_ > config_.deadline_s;
  }
  uint64_t rejected() const { return rejected_; }
  void reset();

 private:
  SmootherConfig config_;
  ComVelocity target_;
  ComVelocity out_;
  double last_command_s_ = 0.0;
  bool has_command_ = false;
  uint64_t rejected_ = 0;
};

}  // namespace quadnav::controller

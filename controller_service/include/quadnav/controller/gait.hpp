#pragma once
// Gait scheduling: which legs are in stance, and how far through stance or swing each is.

#include <array>
#include <string>
#include <vector>

#include "quadnav/controller/leg_kinematics.hpp"

namespace quadnav::controller {

/// A periodic gait: each leg touches down at its phase offset and stays down for `duty` of the
/// period. A duty of 1 is standing.
struct GaitPattern {
  std::string name = "trot";
  double period_s = 0.26;
  double duty = 0.5;
  std::array<double, kLegs> offsets{0.0, 0.5, 0.5, 0.0};  ///< FR, FL, HR, HL: diagonal pairs

  static GaitPattern trot(double period_s = 0.26, double duty = 0.5);
  static GaitPattern stand();
};

/// One leg at one instant.
struct LegPhase {
  bool stance = true;
  double progress = 0.0;     ///< 0 .. 1 through the current stance or swing
  double remaining_s = 0.0;  ///< time left in it
};

class GaitScheduler final {
 public:
  explicit GaitScheduler(GaitPattern pattern);

  /// Switches pattern; the clock continues, so switching between gaits of one period is smooth.
  void set_pattern(const GaitPattern& pattern);
  const GaitPattern& pattern() const { return pattern_; }
  void advance(double dt_s) { time_s_ += dt_s; }
  void reset() { time_s_ = 0.0; }
  double time_s() const { return time_s_; }

  std::array<LegPhase, kLegs> phases() const { return phases_at(time_s_); }
  std::array<LegPhase, kLegs> phases_at(double t_s) const;
  /// The contact schedule over the next `steps` intervals of `dt_s`, as the MPC wants it.
  std::vector<std::array<bool, kLegs>> contact_schedule(int steps, double dt_s) const;
  double stance_duration_s() const { return pattern_.period_s * pattern_.duty; }
  double swing_duration_s() const { return pattern_.period_s * (1.0 - pattern_.duty); }

 private:
  GaitPattern pattern_;
  double time_s_ = 0.0;
};

}  // namespace quadnav::controller

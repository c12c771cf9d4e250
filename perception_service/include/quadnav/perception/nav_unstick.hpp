#pragma once
// What the navigation policy's commands become while the robot makes no way: the policy was
// trained on the abstract box, whose blocked moves are undone whole, and in front of a wall it
// alternates short backs and full-speed pushes that cancel out. On the concrete robot a leg
// hooked on a chair leg or a wall's corner, out of the camera's view, holds it the same way.
// NavUnstick watches the decisions' positions and, once the robot has stalled, commits to
// moves long enough to change something. Torch-free, shared by perception_service and the
// in-process evaluation (`quadnav eval nav --unstick`).

#include <Eigen/Core>

#include <cstdint>
#include <deque>
#include <string>

#include "quadnav/perception/nav_env.hpp"

namespace quadnav::perception {

enum class NavUnstickMode {
  kOff,   ///< the policy's action, always
  kHold,  ///< stalled: each action the policy picks is held for `hold` decisions
  kBack,  ///< stalled: back straight for `back` decisions, then the policy again
};

/// "off", "hold" or "back"; throws std::invalid_argument naming the text otherwise.
NavUnstickMode nav_unstick_mode(const std::string& name);
const char* to_string(NavUnstickMode mode);

struct NavUnstickConfig {
  NavUnstickMode mode = NavUnstickMode::kOff;
  /// Stalled: over the last `window` decisions (3 s at the policy's 13 Hz) the robot's position
  /// moved less than `min_progress_m`, start to end. A robot turning in place counts: a policy
  /// turning left and right by turns in front of a wall is stalled too.
  int window = 39;
  double min_progress_m = 0.10;
  int hold = 13;  ///< kHold: decisions each action is kept (1 s at 13 Hz)
  int back = 13;  ///< kBack: decisions of backing straight (1 s at 13 Hz)
};

/// Checks a config; throws std::invalid_argument naming the field that is out of range.
void validate(const NavUnstickConfig& c);

class NavUnstick final {
 public:
  explicit NavUnstick(NavUnstickConfig config = {});
  /// Forgets the episode (a new one, or the robot moved away in one jump).
  void reset();
  /// The action to execute at this decision, given where the robot stands (x, y) and the
  /// action the policy picked. Counts as one decision.
  int choose(const Eigen::Vector2d& xy, int policy_action, const NavActionGrid& actions);
  /// Decisions at which this episode's actions were not the policy's own.
  int overridden() const { return overridden_; }
  /// How many times this episode the robot was found stalled.
  int stalls() const { return stalls_; }
  /// The same two over every episode since construction (reset() keeps them).
  uint64_t overridden_total() const { return overridden_total_; }
  uint64_t stalls_total() const { return stalls_total_; }
  const NavUnstickConfig& config() const { return config_; }

 private:
  int pick(const Eigen::Vector2d& xy, int policy_action, const NavActionGrid& actions);
  NavUnstickConfig config_;
  std::deque<Eigen::Vector2d> recent_;  // the last `window` + 1 positions
  int held_action_ = -1;
  int left_ = 0;  // decisions the held action (kHold) or the back-up (kBack) still runs
  int overridden_ = 0;
  int stalls_ = 0;
  uint64_t overridden_total_ = 0;
  uint64_t stalls_total_ = 0;
};

}  // namespace quadnav::perception

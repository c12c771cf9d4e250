#pragma once
// The two policies as perception_service (and the orchestrator's in-process runs) use them: a
// checkpoint, the checks on each frame, the paper's optional 1% Gaussian noise on inputs and
// outputs, and the decision with its inference time.

#include <Eigen/Core>

#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "quadnav/perception/nav_env.hpp"
#include "quadnav/perception/nets.hpp"

namespace quadnav::perception {

/// A frame the policy cannot take: wrong size, NaN or out-of-range values. what() says which.
class InputError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// Gaussian noise as a fraction of each quantity's range (the paper: 0.01 on inputs and
/// outputs). 0 turns it off.
struct PolicyNoise {
  double input = 0.0;
  double output = 0.0;
  uint64_t seed = 1;
};

struct NavDecision {
  int action = 0;
  double v_forward_mps = 0.0;
  double yaw_rate_rad_s = 0.0;
  double inference_ms = 0.0;  ///< the forward pass alone
};

class NavigationPolicy final {
 public:
  /// Loads a navigation checkpoint; throws CheckpointError naming the file and the problem.
  explicit NavigationPolicy(const std::string& checkpoint, PolicyNoise noise = {});
  /// One decision from a depth frame (metres, row-major, square, a multiple of the net's input
  /// side), the goal in the body frame and the forward speed. Throws InputError for a frame it
  /// cannot take.
  NavDecision decide(const float* depth_m, int width, int height,
                     const Eigen::Vector2d& goal_body_m, double v_forward_mps);
  const CheckpointMeta& meta() const { return net_.meta(); }
  const NavActionGrid& actions() const { return actions_; }

 private:
  NavNet net_;
  NavActionGrid actions_;
  PolicyNoise noise_;
  std::mt19937_64 rng_;
  std::vector<float> frame_;
  std::vector<float> input_;
};

struct FootholdDecision {
  int label = 0;
  FrontOffsets offsets{};  ///< A_t of FR and FL, body frame
  double inference_ms = 0.0;
};

class FootholdPolicy final {
 public:
  explicit FootholdPolicy(const std::string& checkpoint, PolicyNoise noise = {});
  /// One decision from a gray frame of the net's input size. Throws InputError otherwise.
  FootholdDecision decide(const uint8_t* gray, int width, int height);
  const CheckpointMeta& meta() const { return net_.meta(); }

 private:
  FootholdNet net_;
  PolicyNoise noise_;
  std::mt19937_64 rng_;
  std::vector<uint8_t> input_;
};

/// The goal in the body frame of a robot at (x, y) with heading `yaw_rad`.
Eigen::Vector2d goal_in_body(const Eigen::Vector2d& goal_world_m, const Eigen::Vector2d& p_world_m,
                             double yaw_rad);

}  // namespace quadnav::perception

#pragma once
// The navigation policy's world in training: the abstract robot box of SimWorld in a generated
// scene, the observation the policy sees, the rewards of eq. 1-3 and the privileged planner
// whose actions the policy is first cloned from. Free of libtorch and DDS.

#include <Eigen/Core>

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "quadnav/sim/occupancy.hpp"
#include "quadnav/sim/scene.hpp"
#include "quadnav/sim/sim_world.hpp"

namespace quadnav::perception {

// The paper's action ranges (section 3.1).
inline constexpr double kMaxNavSpeedMps = 0.3;
inline constexpr double kMaxNavYawRateRadS = 0.5235987755982988;  // pi / 6
/// Success: within twice the agent's width of the goal (section 5.1.3).
inline constexpr double kSuccessRadiusM = 2 * 0.4875;
/// Depth the observation is scaled by: the front camera's far clip.
inline constexpr double kDepthFarM = 5.0;
/// Goal distances are divided by this in the task observation.
inline constexpr double kGoalScaleM = 5.0;

/// The discrete actions: every pair of a forward speed and a yaw rate.
class NavActionGrid final {
 public:
  /// The default: v in {-0.15, 0, 0.1, 0.2, 0.3} m/s x yaw rate in 5 steps over [-pi/6, pi/6].
  NavActionGrid();
  NavActionGrid(std::vector<double> v_mps, std::vector<double> yaw_rad_s);
  /// From a checkpoint's label_positions (v, yaw rate per class).
  static NavActionGrid from_labels(const std::vector<double>& labels);

  int size() const { return static_cast<int>(v_.size() * yaw_.size()); }
  double v_mps(int action) const { return v_[static_cast<size_t>(action) / yaw_.size()]; }
  double yaw_rad_s(int action) const { return yaw_[static_cast<size_t>(action) % yaw_.size()]; }
  /// The action closest to (v, yaw rate), each axis scaled by its range.
  int nearest(double v_mps, double yaw_rad_s) const;
  std::vector<double> labels() const;  ///< (v, yaw) per action, for CheckpointMeta

 private:
  std::vector<double> v_;
  std::vector<double> yaw_;
};

/// Rewards of eq. 1-3 and the episode limits.
struct NavRewardConfig {
  double potential_weight = -5.0;  ///< omega_0 (< 0): per metre of geodesic distance gained
  double collision_weight = -0.1;  ///< omega_1: per obstacle touched in a step
  double success_reward = 10.0;
  double blocked_penalty = 0.0;  ///< extra, when the box could not move as commanded
};

struct NavEnvConfig {
  int depth_size = 128;  ///< the net's input; the 128 x 128 frame is averaged down to it
  double action_period_s = 1.0 / 13.0;  ///< the paper's 13 Hz policy
  int substeps = 4;     ///< SimWorld steps per action (its step_s = period / substeps)
  int max_steps = 600;  ///< per episode: 46 s at 13 Hz
  NavRewardConfig reward;
  double dynamic_share = 0.3;        ///< of the generated scenes, with moving objects and people
  double moving_target_share = 0.0;  ///< of the dynamic ones, with a moving goal
  double depth_noise = 0.0;          ///< the front camera's noise (a fraction of depth)
};

/// Task observation: the goal in the robot frame and the forward speed, scaled to about [-1, 1].
std::array<float, 3> task_observation(const Eigen::Vector2d& goal_body_m, double v_forward_mps);

/// Averages a `side_in` square frame down to `side_out` (a divisor of side_in) and maps depth
/// to [0.1, 1] (depth / kDepthFarM). Non-finite values count as far.
void depth_observation(const float* frame, int side_in, int side_out, float* out);

/// Geodesic distance to the goal, robust near obstacles: the centre of the robot may stand in a
/// cell the grid inflated; then the nearest reachable cell within 0.5 m plus the step to it.
double geodesic_distance(const sim::GeodesicField& field, const sim::OccupancyGrid& grid,
                         const Eigen::Vector2d& p_m);

/// A privileged planner that sees the scene's occupancy grid and the geodesic field: it heads
/// for the free point 0.6 m ahead that is closest to the goal and picks the action nearest to
/// that heading. It is what the policy is cloned from before PPO (the paper's "pretrained").
int expert_action(const sim::GeodesicField& field, const sim::OccupancyGrid& grid,
                  const Eigen::Vector2d& p_m, double yaw_rad, const NavActionGrid& actions);

/// One step's outcome.
struct NavStep {
  float reward = 0.0f;
  bool done = false;
  bool success = false;
  bool timeout = false;
  int collisions = 0;  ///< obstacles touched this step
  bool blocked = false;
};

/// One training environment: scenes generated from seeds it draws itself.
class NavEnv final {
 public:
  /// `seed` fixes the sequence of scenes and noise. Scene seeds are drawn from
  /// [first_scene_seed, first_scene_seed + scene_seed_count).
  NavEnv(const NavEnvConfig& config, uint64_t seed, uint64_t first_scene_seed = 100000,
         uint64_t scene_seed_count = 1000000);
  ~NavEnv();
  NavEnv(const NavEnv&) = delete;
  NavEnv& operator=(const NavEnv&) = delete;

  /// Starts an episode in a fresh generated scene (or `scene` when given).
  void reset(const std::optional<sim::Scene>& scene = std::nullopt);
  /// Applies `action` for one period; the caller must reset() after a done step.
  NavStep step(int action, const NavActionGrid& actions);

  /// The current observation, written into depth_size^2 and 3 floats.
  void observe(float* depth, float* task);
  int expert(const NavActionGrid& actions) const;

  const sim::Scene& scene() const;
  uint64_t scene_seed() const { return scene_seed_; }
  int steps() const { return steps_; }
  double geodesic_start_m() const { return d_start_m_; }
  double path_length_m() const { return path_m_; }
  Eigen::Vector3d pose() const;  ///< x, y, yaw
  const NavEnvConfig& config() const { return config_; }

 private:
  void rebuild_field();
  void rebuild_expert_field();

  NavEnvConfig config_;
  std::unique_ptr<sim::SimWorld> world_;
  std::unique_ptr<sim::GeodesicField> field_;
  // the planner's own map: the small objects count as obstacles too, so that it walks around
  // them where it can (touching one costs reward) and over them only where it must
  std::unique_ptr<sim::OccupancyGrid> expert_grid_;
  std::unique_ptr<sim::GeodesicField> expert_field_;
  uint64_t rng_state_;
  uint64_t first_scene_seed_;
  uint64_t scene_seed_count_;
  uint64_t scene_seed_ = 0;
  int steps_ = 0;
  double d_prev_m_ = 0.0;
  double d_start_m_ = 0.0;
  double path_m_ = 0.0;
  double v_now_mps_ = 0.0;
  Eigen::Vector2d goal_m_ = Eigen::Vector2d::Zero();
  std::vector<float> frame_;
};

/// Success weighted by path length for one episode (Anderson et al. 2018).
double spl(bool success, double shortest_m, double taken_m);

}  // namespace quadnav::perception

#pragma once
// The two policies as perception_service (and the orchestrator's in-process runs) use them: a
// checkpoint, the checks on each frame, the paper's optional 1% Gaussian noise on inputs and
// outputs, and the decision with its inference time.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>

#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "quadnav/perception/nav_env.hpp"
#include "quadnav/perception/nav_unstick.hpp"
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

/// How the navigation policy turns its distribution into an action.
enum class NavActionChoice {
  kSample,      ///< draw from it, as in validation (the default: see NavigationPolicy)
  kMostLikely,  ///< its mode
};

/// What the navigation policy needs to know besides the frame, in the frame the state estimate
/// uses (the world in simulation, odometry on the robot).
struct NavTaskState {
  Eigen::Vector2d goal_world_m = Eigen::Vector2d::Zero();
  Eigen::Vector3d pose = Eigen::Vector3d::Zero();  ///< x, y (m), yaw (rad)
  double v_forward_mps = 0.0;
  uint64_t episode_id = 0;  ///< a new one clears the policy's memory
};

struct NavDecision {
  int action = 0;
  double v_forward_mps = 0.0;
  double yaw_rate_rad_s = 0.0;
  double inference_ms = 0.0;  ///< the forward pass alone
};

/// The navigation policy as deployed. It samples its action by default, as it was validated in
/// training: the most likely action alone can turn back and forth forever in front of an
/// obstacle it cannot see past. A checkpoint with memory (task_dims nav_task_dims(kPoses) or
/// nav_task_dims(kMap)) gets NavMemory (and its NavLocalMap), kept here from one decision to
/// the next and cleared when the episode changes or the robot jumps more than 1 m between two
/// decisions (a reset).
class NavigationPolicy final {
 public:
  /// Loads a navigation checkpoint; throws CheckpointError naming the file and the problem.
  /// `temperature` (> 0, kSample only): draws from softmax(logits / temperature); 1 is the
  /// policy's own distribution. `unstick`: what its actions become once the robot has stalled
  /// (NavUnstick; its window counts these decisions; std::invalid_argument when out of range).
  explicit NavigationPolicy(const std::string& checkpoint, PolicyNoise noise = {},
                            NavActionChoice choice = NavActionChoice::kSample,
                            double temperature = 1.0, NavUnstickConfig unstick = {});
  /// One decision from a depth frame (metres along the optical axis, row-major, square, a
  /// multiple of the net's input side; its vertical field of view and the range that reads
  /// "nothing there") and the task state. Throws InputError for a frame or state it cannot take
  /// (and then remembers nothing of it).
  /// Restarts the draws (action sampling, noise) from `episode_seed`, as each episode begins:
  /// an episode's decisions then do not depend on how many came before it in this process.
  void reseed(uint64_t episode_seed);
  NavDecision decide(const float* depth_m, int width, int height, double fov_y_deg,
                     double max_range_m, const NavTaskState& state);
  const CheckpointMeta& meta() const { return net_.meta(); }
  const NavActionGrid& actions() const { return actions_; }
  bool has_memory() const { return memory_ != NavMemoryKind::kNone; }
  NavMemoryKind memory() const { return memory_; }
  /// This episode's stalls and overridden decisions so far.
  const NavUnstick& unstick() const { return unstick_; }

 private:
  NavNet net_;
  FrozenNavNet frozen_;  // what decides: net_'s weights without libtorch
  std::vector<float> logits_;
  NavActionGrid actions_;
  PolicyNoise noise_;
  NavActionChoice choice_;
  double temperature_;
  NavMemoryKind memory_ = NavMemoryKind::kNone;
  NavMemory recall_;
  NavUnstick unstick_;
  bool decided_ = false;
  uint64_t episode_id_ = 0;
  Eigen::Vector3d last_pose_ = Eigen::Vector3d::Zero();
  std::mt19937_64 rng_;
  std::vector<float> frame_;
  std::vector<float> input_;
};

struct FootholdDecision {
  int label = 0;
  FrontOffsets offsets{};  ///< A_t of FR and FL, body frame
  double inference_ms = 0.0;
};

/// How the foothold classifier's outputs become a class.
struct FootholdRule {
  /// false: the most likely class (the paper). true: the class most likely to step free.
  /// Algorithm 1 keeps a sample only when its step was collision-free, so the net learns
  /// p(c | image, free), proportional to P(free | image, c) q_c with q_c the share of the
  /// exploration draw that lands in class c (exploration_shares); the class that most likely
  /// steps free maximises logit_c - log q_c.
  bool collision_free = false;
  /// With a nominal class (class 0 moves no foot): another class only when its score (logit,
  /// or logit - log q_c) beats class 0's by more than this, so weak evidence leaves the feet
  /// where the controller puts them. 0: no preference.
  double nominal_margin = 0.0;
  /// true: FootholdPolicy takes nominal_margin from its checkpoint
  /// (checkpoint_nominal_margin()), whatever the field above says.
  bool checkpoint_margin = false;
};

/// The margin a foothold checkpoint is meant to decide by: its metadata's `nominal_margin`,
/// kDefaultNominalMarginNats when it records none. perception_service and `quadnav eval
/// foothold` decide by it unless told otherwise. Throws CheckpointError naming `path` when the
/// value is not a number in [0, 50].
double checkpoint_nominal_margin(const CheckpointMeta& meta, const std::string& path);

/// The class `rule` picks from a classifier's `logits` (changed in place into the scores it
/// compared): `log_shares` (log q_c, exploration_shares) is needed under collision_free,
/// `nominal` says class 0 moves no foot. What FootholdPolicy and the walking rig decide by.
int foothold_class(std::vector<float>& logits, const FootholdRule& rule,
                   const std::vector<double>& log_shares, bool nominal);
/// log q_c of each class of a class table (6 values a class); throws std::invalid_argument
/// naming the class when no exploration draw lands in one.
std::vector<double> foothold_log_shares(const std::vector<double>& classes);
/// Whether class 0 of a class table moves no foot.
bool has_nominal_class(const std::vector<double>& classes);

class FootholdPolicy final {
 public:
  explicit FootholdPolicy(const std::string& checkpoint, PolicyNoise noise = {},
                          FootholdRule rule = {});
  /// One decision from a gray frame of the net's input size. Throws InputError otherwise.
  /// Restarts the draws (action sampling, noise) from `episode_seed`, as each episode begins:
  /// an episode's decisions then do not depend on how many came before it in this process.
  void reseed(uint64_t episode_seed);
  FootholdDecision decide(const uint8_t* gray, int width, int height);
  const CheckpointMeta& meta() const { return net_.meta(); }
  /// The rule it decides by, the checkpoint's margin filled in.
  const FootholdRule& rule() const { return rule_; }
  /// log q_c per class when the rule is collision_free (else empty).
  const std::vector<double>& log_shares() const { return log_shares_; }

 private:
  FootholdNet net_;
  FrozenFootholdNet frozen_;  // what decides: net_'s weights without libtorch
  FootholdRule rule_;
  bool nominal_ = false;  // class 0 moves no foot
  std::vector<double> log_shares_;
  std::vector<float> logits_;
  PolicyNoise noise_;
  std::mt19937_64 rng_;
  std::vector<uint8_t> input_;
};

/// What the RL foothold policy knows of the robot besides the image: the same in training
/// (the walking rig's ground truth) and in perception_service (sensor/joint_state and
/// state/estimate).
struct ProprioState {
  std::array<double, 12> q_rad{};     ///< FR, FL, HR, HL x abad, hip, knee
  std::array<double, 12> dq_rad_s{};  ///< the same order
  Eigen::Vector3d v_world_mps = Eigen::Vector3d::Zero();
  Eigen::Quaterniond world_from_body = Eigen::Quaterniond::Identity();
  double body_height_m = 0.0;  ///< trunk height above the (flat) floor
};

/// Length of proprio_observation(): 12 + 12 + 3 + 1.
inline constexpr int kProprioDims = 28;

/// The RL policy's proprioceptive input, one function for the trainer and the service so they
/// cannot drift: 12 joint angles (rad), 12 joint velocities x 0.1 (rad/s), the trunk velocity
/// in the body frame x 2 (m/s) and (body height - 0.29 m) x 10. Throws InputError naming the
/// first value that is not finite or outside what the robot can do (|q| > 3.5 rad,
/// |dq| > 60 rad/s, |v| > 3 m/s, height outside 0..1 m, a quaternion far from unit).
std::array<float, kProprioDims> proprio_observation(const ProprioState& state);

/// The RL foothold baseline as perception_service uses it: the most likely action of the
/// checkpoint's categorical for a gray frame and the proprioception, mapped through the
/// checkpoint's action table.
class RlFootholdPolicy final {
 public:
  /// Throws CheckpointError naming the file when it is not a "foothold_rl" checkpoint whose
  /// proprioceptive input is kProprioDims long.
  explicit RlFootholdPolicy(const std::string& checkpoint, PolicyNoise noise = {});
  /// Throws InputError for a frame of another size or a bad proprioceptive state.
  /// Restarts the draws (action sampling, noise) from `episode_seed`, as each episode begins:
  /// an episode's decisions then do not depend on how many came before it in this process.
  void reseed(uint64_t episode_seed);
  FootholdDecision decide(const uint8_t* gray, int width, int height, const ProprioState& state);
  const CheckpointMeta& meta() const { return net_.meta(); }

 private:
  FootholdRlNet net_;
  FrozenFootholdRlNet frozen_;  // what decides: net_'s weights without libtorch
  std::vector<float> logits_;
  PolicyNoise noise_;
  std::mt19937_64 rng_;
  std::vector<uint8_t> input_;
};

/// The goal in the body frame of a robot at (x, y) with heading `yaw_rad`.
Eigen::Vector2d goal_in_body(const Eigen::Vector2d& goal_world_m, const Eigen::Vector2d& p_world_m,
                             double yaw_rad);

/// What a perception_service runs, as its Health `role` says: "nav:on foothold:policy",
/// "nav:on foothold:off", "nav:off foothold:heuristic", ... (`foothold_mode` is policy,
/// heuristic, rl or fixed). An orchestrator attached to running services compares it with the
/// policy it was asked to score.
/// With navigation on, `nav_unstick` (off, hold, back) follows: "nav:on unstick:off
/// foothold:policy".
std::string perception_role(bool nav, bool foothold, const std::string& foothold_mode,
                            const std::string& nav_unstick);

}  // namespace quadnav::perception

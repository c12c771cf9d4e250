#pragma once
// `quadnav train foothold-rl`: the paper's RL baseline (section 5.1, after [41]). The same
// walking rig as Algorithm 1 (concrete robot, straight-path scenes with small objects, one
// decision at each front-foot lift-off), but A_t comes from an actor-critic on the foothold
// image plus proprioception, trained by PPO on a reward for following the speed command with
// a penalty for collisions, instead of from auto-annotated labels.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "quadnav/perception/foothold_learning.hpp"
#include "quadnav/perception/nets.hpp"
#include "quadnav/perception/policies.hpp"

namespace quadnav::perception {

/// The RL policy's actions, 6 values each (FR x, y, z, FL x, y, z; metres, body frame):
/// action 0 is no offset, action k (1..8) puts both front feet at label position k - 1 of
/// foothold_label_positions(). Only the foot that lifts off uses A_t before the next decision
/// replaces it, so one offset per decision is the whole action.
const std::vector<double>& rl_foothold_actions();
inline constexpr int kRlFootholdActions = 9;

/// The reward of one step (one front-foot swing).
struct FootholdRlReward {
  double target_speed_mps = 0.3;   ///< the trainer's forward command
  double collision_penalty = 1.0;  ///< per step in which a link touched an obstacle
  double fall_penalty = 5.0;
};

/// -|forward speed over the swing - target| - collision penalty (if it collided) - fall
/// penalty (if it fell).
double foothold_rl_reward(const FootholdStep& step, const FootholdRlReward& weights);

/// The RL policy's proprioceptive state on the walking rig: joints and the trunk's ground
/// truth, as the benchmark's controller (estimator: ground_truth) publishes them.
ProprioState rig_proprio_state(const WalkingRig& rig);

struct FootholdRlTrainConfig {
  std::string profile = "quick";
  FootholdRlNetSpec net;
  PpoConfig ppo;
  int rollout_steps = 512;       ///< decisions between PPO updates
  uint64_t total_steps = 60000;  ///< decisions in all (a time budget may stop it sooner)
  double time_budget_s = 0.0;    ///< 0: no limit
  double gamma = 0.9;            ///< per decision (about 0.25 s of walking)
  double gae_lambda = 0.9;
  FootholdRlReward reward;
  double path_length_m = 5.0;
  int path_objects = sim::kSmallObjectsPerScene;  ///< as FootholdTrainConfig::path_objects
  double dynamic_share = 0.5;
  bool loose_objects = false;  ///< as FootholdTrainConfig::loose_objects
  double episode_timeout_s = 30.0;
  std::vector<uint64_t> scene_seeds;  ///< as FootholdTrainConfig::scene_seeds
  int eval_steps = 600;               ///< per arm of the final comparison (policy, zero, random)
  int threads = 1;
  uint64_t seed = 1;
};

/// Profiles: `paper` (the paper's learning rate 1e-4, rollouts of 2048, 300k decisions),
/// `quick` (lr 3e-4, rollouts of 512, 60k decisions), `test` (a few dozen decisions). Throws
/// std::invalid_argument for another name.
FootholdRlTrainConfig foothold_rl_profile(const std::string& name);

/// How the actions of an evaluation are chosen: the RL policy's most likely action, no
/// offset, a uniformly random action of the 9, the supervised classifier's (Algorithm 1's)
/// most likely class, or one of the classifier's classes whatever the image (kFixed: what
/// the offsets alone are worth, without looking), or the counterfactual oracle (kOracle: every
/// class of the classifier's table walked on a copy of the rig at each lift-off, and the rig
/// walks counterfactual_label()'s class, no adaptation when none steps free: what a classifier
/// that learned those labels perfectly would walk).
enum class RlEvalArm { kPolicy, kZero, kRandom, kClassifier, kFixed, kOracle };
std::string to_string(RlEvalArm arm);

struct FootholdRlEval {
  int steps = 0;
  double collision_free = 0.0;  ///< share of steps without a collision
  double falls_per_step = 0.0;
  double mean_reward = 0.0;
  double mean_speed_mps = 0.0;
  /// share of decisions whose offsets differ from the previous decision's
  double changed_share = 0.0;
};

/// `steps` decisions on the rig (the scenes drawn from `seed`) with the actions of `arm`.
/// `net` is needed for kPolicy, `classifier` for kClassifier and kFixed (which holds its class
/// `fixed_class`); otherwise either may be null. kClassifier picks its class by `rule`, as
/// perception_service does (the default: the paper's most likely class). Throws
/// std::invalid_argument when the arm's net is missing or `fixed_class` is not one of the
/// classifier's classes. `stop` (may be empty) is asked before each decision: once it says
/// yes the evaluation covers the decisions made (`steps` says how many).
FootholdRlEval evaluate_foothold_rl(const FootholdRlTrainConfig& config,
                                    const sim::RobotModel& model, const FootholdRlNet* net,
                                    RlEvalArm arm, int steps, uint64_t seed,
                                    const FootholdNet* classifier = nullptr, int fixed_class = -1,
                                    const FootholdRule& rule = {},
                                    const std::function<bool()>& stop = {});

/// The scene seed of the trainer's final evaluation for a run seeded `seed`, so that
/// `quadnav eval foothold` can repeat it.
uint64_t foothold_rl_eval_seed(uint64_t seed);

struct FootholdRlLogRow {
  std::string event;  ///< ppo | eval-policy | eval-zero | eval-random | stopped
  uint64_t iteration = 0;
  uint64_t steps = 0;
  uint64_t episodes = 0;
  double collision_free = 0.0;  ///< of this rollout (ppo) or the evaluation
  double falls_per_step = 0.0;
  double mean_reward = 0.0;
  double mean_speed_mps = 0.0;
  UpdateStats update;
  double elapsed_s = 0.0;
};

/// Runs (or resumes) PPO into `out_dir`: foothold_rl_latest.pt (weights, optimiser, step count)
/// after each update, foothold_rl_log.csv, and at the end foothold_rl.pt with the evaluation
/// in its metadata. `stop` (may be empty) is polled between decisions: when it returns true the
/// run saves what it has and returns without the evaluation. Returns foothold_rl.pt's path.
std::string train_foothold_rl(const FootholdRlTrainConfig& config, const std::string& out_dir,
                              const std::string& robot_urdf, const std::string& command_line,
                              const std::function<void(const std::string&, int, int)>& progress,
                              const std::function<void(const FootholdRlLogRow&)>& on_row,
                              const std::function<bool()>& stop);

}  // namespace quadnav::perception

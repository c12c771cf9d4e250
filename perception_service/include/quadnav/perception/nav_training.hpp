#pragma once
// `quadnav train nav`: the navigation policy, first cloned from the privileged planner (the
// paper's "pretrained" start, done as DAgger so the policy also learns to recover from its own
// mistakes), then improved by PPO on the rewards of eq. 1-3, in N in-process environments.

#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "quadnav/perception/nav_env.hpp"
#include "quadnav/perception/nav_unstick.hpp"
#include "quadnav/perception/nets.hpp"

namespace quadnav::perception {

struct NavTrainConfig {
  std::string profile = "quick";
  NavEnvConfig env;
  int envs = 8;  ///< parallel environments (the paper: 8 processes)
  int threads = 2;
  uint64_t seed = 1;
  // behaviour cloning (DAgger): round k executes the planner with probability beta0 * decay^k
  int bc_rounds = 6;
  int bc_steps = 4096;  ///< environment steps per round, over all environments
  int bc_epochs = 3;    ///< passes over the aggregated data per round
  int bc_minibatch = 256;
  double bc_learning_rate = 3e-4;
  double bc_beta0 = 1.0;
  double bc_beta_decay = 0.6;
  // PPO
  int ppo_iterations = 20;
  int rollout_steps = 256;  ///< per environment per iteration: a batch of envs * rollout_steps
  double gamma = 0.99;      ///< the paper's
  double gae_lambda = 0.9;  ///< the paper's
  PpoConfig ppo;
  /// Stop PPO once the whole run has taken this long (0: no limit); the run stays resumable.
  double time_budget_s = 0.0;
  int eval_episodes = 16;  ///< episodes on validation scenes after BC and every eval_every
  int eval_every = 20;     ///< PPO iterations between validations; the best policy is kept
  /// Also keep every validated policy, as nav_<phase>_<iteration>.pt, to study the choice.
  bool keep_validated = false;
  /// Start PPO from this navigation checkpoint's weights instead of cloning the planner
  /// (empty: clone). DAgger is skipped, the optimiser starts fresh, and the checkpoint's own
  /// validation score on this run's scenes is the bar the kept policy must beat.
  std::string init_path;
  /// The robot the environments walk, as the run's recipe records it: "abstract" (the box,
  /// in-process or over DDS) or "concrete" (the legged robot over DDS, which the caller's
  /// environment factory provides). A rerun on the folder must ask for the same.
  std::string robot = "abstract";
};

/// Named profiles: `paper` (Table 1: batch 4096, lr 1e-4, gamma 0.99, GAE 0.9, 128 px depth),
/// `quick` (64 px depth, short DAgger and PPO: minutes on 2 cores) and `test` (seconds).
/// Throws std::invalid_argument naming the profile when it is unknown.
NavTrainConfig nav_profile(const std::string& name);

/// Generalised advantage estimates for one environment's rollout. `dones[t]` is true when the
/// episode ended at step t; `last_value` bootstraps the step after the rollout. An episode cut
/// off by the step limit did not end where the task did: `cut_values` (when given) holds, at
/// such a step, the value of the state it was cut in, and NaN elsewhere. That step bootstraps
/// from it (r + gamma V(s_T)) while the trace still stops there; without it a timeout would
/// read as a state worth nothing, and the same state worth more steps earlier (the policy sees
/// no clock), a biased target for the last hundred steps of every timed-out episode.
void compute_gae(const std::vector<float>& rewards, const std::vector<float>& values,
                 const std::vector<uint8_t>& dones, float last_value, double gamma, double lambda,
                 std::vector<float>* advantages, std::vector<float>* returns,
                 const std::vector<float>* cut_values = nullptr);

/// Greedy episodes of a policy (or of the planner when `net` is null) on scenes from seeds
/// first_seed, first_seed + 1, ...
struct NavEvaluation {
  int episodes = 0;
  double success = 0.0;
  double spl = 0.0;
  double collisions_per_step = 0.0;
  double mean_steps = 0.0;
  /// Why the failures failed, as shares of all episodes: out of time while stuck (the robot
  /// moved under 0.5 m in its last 150 steps) or while still moving.
  double timeout_stuck = 0.0;
  double timeout_moving = 0.0;
  double mean_geodesic_success_m = 0.0;  ///< start-to-goal geodesic of the successes
  double mean_geodesic_failure_m = 0.0;  ///< and of the failures
  /// With an unstick mode: the share of episodes in which the robot stalled at least once, and
  /// of all decisions the share whose action was not the policy's own.
  double stalled_episodes = 0.0;
  double overridden_decisions = 0.0;
};
/// One evaluated episode, for whoever wants to look at it (`quadnav eval nav --plot`).
struct NavEpisodeTrace {
  const sim::Scene* scene = nullptr;  ///< as generated (objects at their start positions)
  std::vector<Eigen::Vector2d> path;  ///< the robot's position after each step, start first
  Eigen::Vector2d goal_m = Eigen::Vector2d::Zero();  ///< where the goal was at the end
  bool success = false;
  bool stuck = false;  ///< out of time, under 0.5 m in the last 150 steps
  int steps = 0;
  int collisions = 0;       ///< obstacles touched, summed over the steps
  double spl = 0.0;         ///< this episode's SPL term
  double geodesic_m = 0.0;  ///< start-goal shortest path
};

/// `temperature`: 0 takes the most likely action; above 0 draws from softmax(logits /
/// temperature) (1: the policy's own distribution, as training validates it).
/// `dynamic`: the scenes' dynamic mode (people walking, small objects relocating as the robot
/// walks), as the benchmark's dynamic rows. `on_episode` (may be empty) sees each episode as it
/// ends. `stop` (may be empty) is asked before each episode: once it says yes the evaluation
/// covers the episodes done (`episodes` says how many). `unstick` (a policy only) turns the
/// policy's actions into what NavUnstick makes of them, as perception_service's nav_unstick.
/// Episode k runs scene first_seed + k with draws from that seed alone (since 2026-12-25): it
/// plays out the same in any evaluation that holds the scene, whatever ran before it.
NavEvaluation evaluate_nav(const NavNet* net, const NavActionGrid& actions, const NavEnvConfig& env,
                           int episodes, uint64_t first_seed, double temperature = 0.0,
                           bool dynamic = false,
                           const std::function<void(const NavEpisodeTrace&)>& on_episode = {},
                           const std::function<bool()>& stop = {},
                           const NavUnstickConfig& unstick = {});

/// Scene seeds the trainer evaluates on while it runs: disjoint from training draws and from
/// the held-out test seeds.
inline constexpr uint64_t kNavValidationSeed = 900000;

/// One line of the training log (nav_log.csv).
struct NavLogRow {
  std::string phase;  ///< bc | ppo | eval-planner | eval-init | eval-bc | eval-ppo
  int iteration = 0;
  uint64_t env_steps = 0;
  int episodes = 0;  ///< finished in this iteration
  double success = 0.0;
  double mean_return = 0.0;
  double collisions_per_step = 0.0;
  double spl = 0.0;
  UpdateStats update;
  double elapsed_s = 0.0;
};

/// Progress of a long run: (phase, done, total) in the phase's units.
using TrainProgress = std::function<void(const std::string& phase, int done, int total)>;

/// Runs (or resumes) the training into `out_dir`: nav_latest.pt after every round and
/// iteration, nav_log.csv, nav_best.pt (the policy with the best validation success so far:
/// after behaviour cloning, then every eval_every PPO iterations) and, at the end,
/// nav_policy.pt, the best one without optimiser state. A rerun on the same folder continues
/// from nav_latest.pt (its profile must match). With `init_path` the run starts from that
/// checkpoint (it must have this run's depth size, task inputs and actions; a rerun must name
/// the same one). Returns the final checkpoint's path.
/// Builds training environment `index` from its seed; empty: the in-process NavEnv.
using NavEnvFactory = std::function<std::unique_ptr<NavEnvironment>(int index, uint64_t env_seed)>;

/// Thrown by train_nav when `stop` returned true: nothing of the round or iteration under way
/// is kept, and nav_latest.pt (saved after every completed one) is where a rerun continues.
struct NavTrainingStopped : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::string train_nav(const NavTrainConfig& config, const std::string& out_dir,
                      const std::string& command_line, const TrainProgress& progress,
                      const std::function<void(const NavLogRow&)>& on_row,
                      const NavEnvFactory& make_env = {}, const std::function<bool()>& stop = {},
                      const std::function<void(const std::string&)>& notice = {});

}  // namespace quadnav::perception

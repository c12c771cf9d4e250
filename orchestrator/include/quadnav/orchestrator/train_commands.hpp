#pragma once
// `quadnav train nav`, `quadnav train foothold` and `quadnav train foothold-rl`: the training
// drivers, with progress, logs, learning curves and resumable checkpoints in one output folder.

#include <CLI/CLI.hpp>

#include <cstdint>
#include <limits>
#include <string>

namespace quadnav::orchestrator {

struct TrainOptions {
  std::string profile = "quick";
  std::string out;
  double minutes = -1.0;  ///< time budget; 0: none (iteration counts decide); < 0: the profile's
  int envs = 0;           ///< 0: the profile's
  int threads = 2;
  uint64_t seed = 1;
  int iterations = -1;  ///< nav: PPO iterations; -1: the profile's
  int bc_rounds = -1;
  int bc_epochs = -1;      ///< nav: passes over DAgger's aggregate per round; -1: the profile's
  int eval_episodes = -1;  ///< nav: validation episodes per evaluation; -1: the profile's
  std::string memory;      ///< nav: "on" | "off" | "" (the profile's)
  std::string teacher;     ///< nav: "global" | "seen" | "" (the profile's)
  double imitation = -1;   ///< nav: PPO's imitation_coef; < 0: the profile's
  bool keep_validated = false;  ///< nav: keep every validated policy beside nav_best.pt
  std::string init;             ///< nav: start PPO from this checkpoint instead of DAgger
  double dynamic_share = -1;    ///< nav: share of dynamic training scenes; < 0: the profile's
  double box_margin = 0.0;      ///< nav: NavEnvConfig::box_margin_m
  /// nav: NavRewardConfig::collision_weight (omega_1, per obstacle touched in a step); NaN:
  /// the paper's -0.1
  double collision_weight = std::numeric_limits<double>::quiet_NaN();
  double crash_reward = 0.0;   ///< nav, concrete robot: NavRewardConfig::crash_reward
  std::string backbone;        ///< foothold: override the profile's backbone
  int samples = 0;             ///< foothold: stop at this many buffer samples (0: the profile's)
  int epochs = -1;             ///< foothold: epochs per update (-1: the profile's)
  double indoor_share = -1;    ///< foothold: share of indoor episodes; < 0: the profile's
  std::string nominal_class;   ///< foothold: "on" | "off" | "" (the profile's)
  std::string labels;          ///< foothold: "algorithm1" | "counterfactual" | "" (the profile's)
  std::string label_rule;      ///< foothold, counterfactual labels: "fastest" | "nearest" | ""
  int update_every = -1;       ///< foothold: new samples between updates; < 0: the profile's
  int path_objects = -1;       ///< foothold: objects per straight path; < 0: the profile's
  bool loose_objects = false;  ///< foothold: the small objects are loose rigid bodies
  double nominal_margin = -1;  ///< foothold: the margin its checkpoints record; < 0: the default
  uint64_t steps = 0;          ///< foothold-rl: decisions in all (0: the profile's)
  int dds_envs = 0;       ///< nav: environments on sim_service processes over DDS (0: in-process)
  uint32_t domain = 150;  ///< nav --dds-envs: DDS domain of the first environment
  std::string dds_config = "loopback";  ///< nav --dds-envs
  std::string dds_robot = "abstract";   ///< nav --dds-envs: abstract | concrete
};

struct EvalNavOptions {
  std::string model;  ///< empty: the privileged planner
  int episodes = 20;
  uint64_t first_seed = 960000;  ///< unseen scenes; 900000-900039 are train nav's validation
  bool sample = false;
  double temperature = 1.0;        ///< with sample: softmax(logits / temperature)
  int substeps = 4;                ///< physics steps per action (NavEnvConfig::substeps)
  bool dynamic = false;            ///< dynamic scenes (people, relocating objects)
  double box_margin = 0.0;         ///< NavEnvConfig::box_margin_m
  std::string planner = "global";  ///< without a model: the planner's knowledge (global | seen)
  std::string plot_dir;            ///< a top view per episode goes here when set
  std::string csv;                 ///< one row per episode goes here when set
  int threads = 1;
  /// perception::NavUnstickConfig, as perception_service's nav_unstick keys
  std::string unstick = "off";
  int unstick_window = 39;
  double unstick_progress_m = 0.10;
  int unstick_hold = 13;
  int unstick_back = 13;
};

struct EvalFootholdOptions {
  std::string rl_model;    ///< empty: the shipped models/foothold_rl.pt
  std::string classifier;  ///< empty: the shipped models/foothold_policy.pt
  int decisions = 600;
  uint64_t seed = 1;      ///< the training run's seed: the same scene draws as its final evaluation
  bool held_out = false;  ///< the held-out test seeds' straight paths instead (as table4's)
  bool loose_objects = false;  ///< the small objects are loose rigid bodies
  int path_objects = -1;       ///< objects per straight path; < 0: the rig's 5
  /// rl, classifier, zero, random, fixed (one arm per classifier class, held whatever it sees)
  std::vector<std::string> arms{"rl", "classifier", "zero", "random"};
  int threads = 1;
  /// the classifier arm's decision, as perception_service's keys of the same names
  std::string foothold_rule = "most_likely";
  double foothold_nominal_margin = -1.0;  ///< < 0: the classifier checkpoint's own
};

class TrainCommands final {
 public:
  explicit TrainCommands(CLI::App& app);
  /// Runs the parsed subcommand and returns its exit code, or -1 when none was parsed.
  int run(const std::string& command_line) const;

 private:
  CLI::App* nav_ = nullptr;
  CLI::App* foothold_ = nullptr;
  CLI::App* foothold_rl_ = nullptr;
  TrainOptions nav_opts_;
  TrainOptions foothold_opts_;
  TrainOptions foothold_rl_opts_;
  CLI::App* eval_nav_ = nullptr;
  EvalNavOptions eval_opts_;
  CLI::App* eval_foothold_ = nullptr;
  EvalFootholdOptions eval_foothold_opts_;
};

int eval_nav_command(const EvalNavOptions& options);
int eval_foothold_command(const EvalFootholdOptions& options);
int train_nav_command(const TrainOptions& options, const std::string& command_line);
int train_foothold_command(const TrainOptions& options, const std::string& command_line);
int train_foothold_rl_command(const TrainOptions& options, const std::string& command_line);

}  // namespace quadnav::orchestrator

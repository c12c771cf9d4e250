#include "quadnav/orchestrator/train_commands.hpp"

#include <signal.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <iostream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "quadnav/orchestrator/child_process.hpp"
#include "quadnav/orchestrator/dds_nav_env.hpp"
#include "quadnav/orchestrator/output_paths.hpp"
#include "quadnav/orchestrator/plot.hpp"
#include "quadnav/orchestrator/progress.hpp"
#include "quadnav/orchestrator/report.hpp"
#include "quadnav/perception/foothold_learning.hpp"
#include "quadnav/perception/foothold_rl.hpp"
#include "quadnav/perception/nav_training.hpp"
#include "quadnav/perception/nets.hpp"
#include "quadnav/services/dds_config.hpp"
#include "quadnav/services/service_app.hpp"
#include "quadnav/services/shutdown.hpp"
#include "quadnav/sim/scene_split.hpp"
#include "quadnav/sim/sim_config.hpp"

namespace quadnav::orchestrator {
namespace fs = std::filesystem;

namespace {

// One bar per phase of a long run (a DAgger round, a PPO rollout, the collection between two
// updates). A phase that begins part-way (the collection after an update counts the buffer
// from 0, a resumed run) fills the bar with what was done before without counting it towards
// the rate, so the ETA is that of the work left.
class PhaseBar {
 public:
  void update(const std::string& phase, int done, int total) {
    if (phase != phase_) {
      end();
      phase_ = phase;
      bar_.begin(phase, total, std::max(0, done - 1));
    }
    bar_.update(done);
  }
  /// Ends the open phase's line, before other output.
  void end() {
    if (!phase_.empty()) bar_.finish();
    phase_.clear();
  }

 private:
  ProgressBar bar_;
  std::string phase_;
};

// a training log as columns: header name -> values, rows filtered by `keep`
std::map<std::string, std::vector<std::string>> read_csv(
    const fs::path& file,
    const std::function<bool(const std::map<std::string, std::string>&)>& keep) {
  std::ifstream in(file);
  std::string line;
  std::vector<std::string> header;
  std::map<std::string, std::vector<std::string>> cols;
  auto split = [](const std::string& s) {
    std::vector<std::string> out;
    std::stringstream ss(s);
    std::string item;
    while (std::getline(ss, item, ',')) out.push_back(item);
    return out;
  };
  if (std::getline(in, line)) header = split(line);
  while (std::getline(in, line)) {
    const auto cells = split(line);
    std::map<std::string, std::string> row;
    for (size_t i = 0; i < header.size() && i < cells.size(); ++i) row[header[i]] = cells[i];
    if (!keep(row)) continue;
    for (const auto& [k, v] : row) cols[k].push_back(v);
  }
  return cols;
}

std::vector<double> numbers(const std::vector<std::string>& v) {
  std::vector<double> out;
  for (const auto& s : v) out.push_back(std::strtod(s.c_str(), nullptr));
  return out;
}

// nav_curve.png: success of the training rollouts and of the validation episodes by env steps
void plot_nav_curve(const fs::path& out_dir) {
  const fs::path log = out_dir / "nav_log.csv";
  auto phase_is = [](std::initializer_list<const char*> names) {
    return [names](const std::map<std::string, std::string>& r) {
      const auto it = r.find("phase");
      if (it == r.end()) return false;
      for (const char* n : names) {
        if (it->second == n) return true;
      }
      return false;
    };
  };
  auto train = read_csv(log, phase_is({"bc", "ppo"}));
  auto eval = read_csv(log, phase_is({"eval-init", "eval-bc", "eval-ppo"}));
  std::vector<plot::Series> series;
  series.push_back({"rollout success", numbers(train["env_steps"]), numbers(train["success"]),
                    plot::palette(0)});
  series.push_back({"rollout collisions/step", numbers(train["env_steps"]),
                    numbers(train["collisions_per_step"]), plot::palette(1)});
  series.push_back({"validation success", numbers(eval["env_steps"]), numbers(eval["success"]),
                    plot::palette(2)});
  plot::line_chart((out_dir / "nav_curve.png").string(), "navigation policy: DAgger then PPO",
                   "environment steps", "share", series);
}

void plot_foothold_curve(const fs::path& out_dir) {
  auto rows =
      read_csv(out_dir / "foothold_log.csv", [](const std::map<std::string, std::string>& r) {
        const auto it = r.find("event");
        return it != r.end() && it->second == "update";
      });
  std::vector<plot::Series> series;
  series.push_back(
      {"training accuracy", numbers(rows["samples"]), numbers(rows["accuracy"]), plot::palette(0)});
  // NaN where not logged (the first update, a log begun before the column): not drawn
  std::vector<double> unseen = numbers(rows["unseen_accuracy"]);
  unseen.resize(rows["samples"].size(), std::numeric_limits<double>::quiet_NaN());
  series.push_back({"accuracy on new samples, before training on them", numbers(rows["samples"]),
                    unseen, plot::palette(3)});
  std::vector<double> majority = numbers(rows["unseen_majority"]);
  majority.resize(rows["samples"].size(), std::numeric_limits<double>::quiet_NaN());
  series.push_back(
      {"their most common label's share", numbers(rows["samples"]), majority, plot::palette(4)});
  series.push_back({"collision-free steps", numbers(rows["samples"]),
                    numbers(rows["success_share"]), plot::palette(2)});
  series.push_back({"loss", numbers(rows["samples"]), numbers(rows["loss"]), plot::palette(1)});
  plot::line_chart((out_dir / "foothold_curve.png").string(),
                   "foothold policy: auto-annotated supervised learning", "buffer samples", "value",
                   series);
}

}  // namespace

TrainCommands::TrainCommands(CLI::App& app) {
  CLI::App* train = app.add_subcommand(
      "train",
      "Train the policies in-process on generated scenes (never the held-out test seeds).");
  train->require_subcommand(1);

  nav_ = train->add_subcommand(
      "nav",
      "Navigation policy: behaviour cloning from a privileged planner on the global map (DAgger), "
      "then PPO with the rewards of eq. 1-3, in N in-process abstract-model environments. Writes "
      "OUT/nav_policy.pt, OUT/nav_latest.pt (resume point), OUT/nav_log.csv and "
      "OUT/nav_curve.png; rerun on the same OUT to continue.");
  CLI::App* eval = app.add_subcommand(
      "eval",
      "Quick in-process checks of a trained policy on generated scenes (the full "
      "benchmarks over DDS are `quadnav bench`).");
  eval->require_subcommand(1);
  eval_nav_ = eval->add_subcommand(
      "nav",
      "PointNav episodes of the navigation policy on the abstract robot; prints success, "
      "SPL and collisions per step. Without --model, the privileged planner.");
  eval_nav_->add_option("--model", eval_opts_.model, "navigation checkpoint")
      ->check(CLI::ExistingFile);
  eval_nav_->add_option("--episodes", eval_opts_.episodes, "episodes (one scene each)")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  eval_nav_
      ->add_option("--first-seed", eval_opts_.first_seed,
                   "scene seed of the first episode; the default 960000 starts scenes no "
                   "training run sees (900000-900039 are the validation scenes `train nav` "
                   "keeps its best checkpoint by: a score there flatters the policy)")
      ->transform(services::whole_number())
      ->capture_default_str();
  CLI::Option* sample = eval_nav_->add_flag("--sample", eval_opts_.sample,
                                            "sample actions instead of the most likely");
  eval_nav_
      ->add_option("--temperature", eval_opts_.temperature,
                   "with --sample, draw from softmax(logits / T): 1 is the policy's own "
                   "distribution (what training validates), towards 0 the most likely action")
      ->check(CLI::Range(0.01, 100.0))
      ->needs(sample);
  eval_nav_->add_option("--csv", eval_opts_.csv,
                        "write one row per episode to this file (seed, outcome, steps, SPL, "
                        "collisions, geodesic), to pair two policies scene by scene");
  eval_nav_->add_option("--plot", eval_opts_.plot_dir,
                        "write a top view of each episode's path into this folder "
                        "(episode_<seed>_<success|stuck|moving>.png)");
  eval_nav_
      ->add_option("--planner", eval_opts_.planner,
                   "without --model, which planner: global (the scene's exact grid, the "
                   "one DAgger clones by default) or seen (only the map the camera has "
                   "drawn this episode; unseen cells free)")
      ->check(CLI::IsMember({"global", "seen"}))
      ->excludes("--model");
  eval_nav_
      ->add_option("--substeps", eval_opts_.substeps,
                   "physics steps per action: 4 (19 ms, what in-process training steps) by "
                   "default; 38 steps at sim_service's 2 ms, as training over DDS does")
      ->check(CLI::Range(1, 100));
  eval_nav_
      ->add_option("--box-margin", eval_opts_.box_margin,
                   "metres added to each side of the abstract robot's collision box, as "
                   "`train nav --box-margin` (default: 0)")
      ->check(CLI::Range(0.0, 0.2));
  eval_nav_->add_flag("--dynamic", eval_opts_.dynamic,
                      "dynamic scenes: people walking, small objects relocating each metre the "
                      "robot walks (as the benchmark's dynamic rows); default static");
  eval_nav_->add_option("--threads", eval_opts_.threads, "libtorch threads")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  CLI::Option* unstick =
      eval_nav_
          ->add_option("--unstick", eval_opts_.unstick,
                       "what the policy's actions become once the robot has stalled (moved "
                       "under --unstick-progress over --unstick-window decisions), as "
                       "perception_service's nav_unstick: off, hold (each action held "
                       "--unstick-hold decisions) or back (backs straight --unstick-back "
                       "decisions)")
          ->check(CLI::IsMember({"off", "hold", "back"}))
          ->needs("--model")
          ->capture_default_str();
  eval_nav_
      ->add_option("--unstick-window", eval_opts_.unstick_window,
                   "decisions a stall is judged over (13 a second)")
      ->check(CLI::Range(2, 10000))
      ->needs(unstick)
      ->capture_default_str();
  eval_nav_
      ->add_option("--unstick-progress", eval_opts_.unstick_progress_m,
                   "metres the robot must move over the window not to be stalled")
      ->check(CLI::Range(0.001, 10.0))
      ->needs(unstick)
      ->capture_default_str();
  eval_nav_
      ->add_option("--unstick-hold", eval_opts_.unstick_hold,
                   "with --unstick hold: decisions each action is held")
      ->check(CLI::Range(1, 1000))
      ->needs(unstick)
      ->capture_default_str();
  eval_nav_
      ->add_option("--unstick-back", eval_opts_.unstick_back,
                   "with --unstick back: decisions of backing straight")
      ->check(CLI::Range(1, 1000))
      ->needs(unstick)
      ->capture_default_str();

  eval_foothold_ = eval->add_subcommand(
      "foothold",
      "Foothold policies on the walking rig (5 m straight paths with small objects, 0.3 m/s, "
      "one decision per front-foot swing): the RL baseline, the supervised classifier, no "
      "offset and random actions on the same scene draws; prints each one's collision-free "
      "share, falls, reward and speed.");
  eval_foothold_->add_option("--rl-model", eval_foothold_opts_.rl_model,
                             "RL checkpoint (default: the shipped foothold_rl.pt)");
  eval_foothold_->add_option("--classifier", eval_foothold_opts_.classifier,
                             "classifier checkpoint (default: the shipped foothold_policy.pt)");
  eval_foothold_->add_option("--decisions", eval_foothold_opts_.decisions, "decisions per arm")
      ->check(CLI::Range(1, 1000000))
      ->capture_default_str();
  eval_foothold_
      ->add_option("--seed", eval_foothold_opts_.seed,
                   "the training seed whose final evaluation scenes to use")
      ->transform(services::whole_number())
      ->capture_default_str();
  eval_foothold_->add_flag("--held-out", eval_foothold_opts_.held_out,
                           "walk the straight paths of the held-out test seeds (as table4: "
                           "seed x 1000 + task, tasks 0-3) instead of training-range draws");
  eval_foothold_->add_flag("--loose-objects", eval_foothold_opts_.loose_objects,
                           "the small objects are loose rigid bodies of their YCB masses, "
                           "which a foot can push, tip or slide off (as `quadnav bench "
                           "--loose-objects`), instead of fixed in place");
  eval_foothold_
      ->add_option("--path-objects", eval_foothold_opts_.path_objects,
                   "YCB objects lying on each straight path (default: 5, as table4 and "
                   "training)")
      ->check(CLI::Range(1, 40));
  eval_foothold_
      ->add_option("--arms", eval_foothold_opts_.arms,
                   "which to walk, comma-separated: rl, classifier, zero, random, "
                   "fixed (one arm per classifier class, held whatever the camera "
                   "sees: what the offsets are worth without looking), oracle (each "
                   "lift-off walked once per class of the classifier's table on a copy of the "
                   "rig, then with the counterfactual label's class: the most a classifier of "
                   "that table can reach); default rl,classifier,zero,random")
      ->delimiter(',')
      ->check(CLI::IsMember({"rl", "classifier", "zero", "random", "fixed", "oracle"}));
  eval_foothold_->add_option("--threads", eval_foothold_opts_.threads, "libtorch threads")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  eval_foothold_
      ->add_option("--foothold-rule", eval_foothold_opts_.foothold_rule,
                   "how the classifier arm picks its class, as perception_service's "
                   "foothold_rule: most_likely (default) or collision_free")
      ->check(CLI::IsMember({"most_likely", "collision_free"}));
  eval_foothold_
      ->add_option("--foothold-nominal-margin", eval_foothold_opts_.foothold_nominal_margin,
                   "as perception_service's foothold_nominal_margin: how many nats another class "
                   "must beat the no-adaptation class by (default: the classifier checkpoint's, "
                   "as the service's)")
      ->check(CLI::Range(0.0, 50.0));

  foothold_ = train->add_subcommand(
      "foothold",
      "Foothold adaptation classifier by auto-annotated supervised learning (Algorithm 1): the "
      "concrete robot walks 5 m straight paths with small objects at 0.3 m/s; A_t is random with "
      "probability epsilon (0.75) or the classifier's; collision-free steps go to "
      "OUT/foothold_buffer.qnrec; after the first 1000 samples the 4 most frequent label pairs "
      "become the classes (with the quick and test profiles beside class 0, no adaptation: "
      "--nominal-class), then the net is updated every 100 samples until 2000. Writes "
      "OUT/foothold_policy.pt, OUT/foothold_n<N>.pt (Table 4's n-step snapshots) and "
      "OUT/foothold_log.csv; rerun on the same OUT to continue.");
  foothold_
      ->add_option("--backbone", foothold_opts_.backbone,
                   "resnet34 | resnet18 | small (default: the profile's)")
      ->check(CLI::IsMember({"resnet34", "resnet18", "small"}));
  foothold_->add_option("--samples", foothold_opts_.samples, "stop at this many buffer samples")
      ->check(CLI::Range(1, 1000000));
  foothold_->add_option("--epochs", foothold_opts_.epochs, "epochs per update")
      ->check(CLI::Range(1, 10000));
  foothold_
      ->add_option("--indoor-share", foothold_opts_.indoor_share,
                   "share of episodes that walk a generated indoor scene (rooms, furniture, "
                   "small objects) to its goal along the planner's heading instead of a straight "
                   "path (default: the profile's)")
      ->check(CLI::Range(0.0, 1.0));
  foothold_
      ->add_option("--nominal-class", foothold_opts_.nominal_class,
                   "on: class 0 is no adaptation (the MPC's footholds) beside the most frequent "
                   "pairs, 5 classes; off: the paper's 4 most frequent pairs (default: the "
                   "profile's)")
      ->check(CLI::IsMember({"on", "off"}));
  foothold_
      ->add_option("--labels", foothold_opts_.labels,
                   "algorithm1: the paper's auto-annotation (the A_t of a collision-free step); "
                   "counterfactual: every lift-off is walked once per class on a forked copy of "
                   "the rig, labelled no adaptation when that steps free, else the fastest class "
                   "that does; 9 classes (default: the profile's)")
      ->check(CLI::IsMember({"algorithm1", "counterfactual"}));
  foothold_
      ->add_option("--label-rule", foothold_opts_.label_rule,
                   "with --labels counterfactual, the class a lift-off that collides with no "
                   "adaptation is trained on: fastest (the free class that walked fastest, the "
                   "default) or nearest (the free class that moves the feet least); applied to "
                   "the whole buffer at every update")
      ->check(CLI::IsMember({"fastest", "nearest"}));
  foothold_
      ->add_option("--nominal-margin", foothold_opts_.nominal_margin,
                   "recorded in every checkpoint of the run: how many nats another class must "
                   "beat the no-adaptation class by before perception_service moves the feet, "
                   "unless its foothold_nominal_margin says otherwise (default 1)")
      ->check(CLI::Range(0.0, 50.0));
  foothold_
      ->add_option("--update-every", foothold_opts_.update_every,
                   "new samples between updates of the net after the warm-up (default: the "
                   "profile's, 100 for quick); each update trains --epochs over the whole "
                   "buffer, so a large buffer wants a larger interval")
      ->check(CLI::Range(1, 1000000));
  foothold_
      ->add_option("--path-objects", foothold_opts_.path_objects,
                   "YCB objects lying on each straight path (default: the profile's, 5)")
      ->check(CLI::Range(1, 40));
  foothold_->add_flag("--loose-objects", foothold_opts_.loose_objects,
                      "the small objects are loose rigid bodies of their YCB masses, which a "
                      "foot can push, tip or slide off (as `quadnav bench --loose-objects`), "
                      "instead of fixed in place; recorded in the checkpoints");
  foothold_rl_ = train->add_subcommand(
      "foothold-rl",
      "The RL foothold baseline: the same walking rig as `train foothold` (5 m straight paths "
      "with small objects at 0.3 m/s, a decision at each front-foot lift-off), but an "
      "actor-critic on the foothold image plus joint angles and velocities, body-frame velocity "
      "and body height picks one of 9 actions (no offset or one of the 8 label positions) and "
      "learns by PPO from reward -|v - 0.3 m/s| - 1 per step with a collision - 5 for a fall. "
      "Writes OUT/foothold_rl.pt (with the policy, zero-offset and random-action evaluations in "
      "its metadata), OUT/foothold_rl_latest.pt (resume point) and OUT/foothold_rl_log.csv; "
      "Ctrl-C saves and stops; rerun on the same OUT to continue.");
  foothold_rl_
      ->add_option("--minutes", foothold_rl_opts_.minutes,
                   "stop PPO after this much wall time (0 or unset: no limit)")
      ->check(services::zero_or_more());
  foothold_rl_
      ->add_option("--steps", foothold_rl_opts_.steps, "decisions in all (default: the profile's)")
      ->check(CLI::Range(uint64_t{1}, uint64_t{100000000}));
  foothold_rl_opts_.threads = 1;
  for (auto [cmd, o] : {std::pair{nav_, &nav_opts_}, std::pair{foothold_, &foothold_opts_},
                        std::pair{foothold_rl_, &foothold_rl_opts_}}) {
    cmd->add_option("--profile", o->profile, "paper | quick | test")
        ->check(CLI::IsMember({"paper", "quick", "test"}))
        ->capture_default_str();
    cmd->add_option("--out", o->out, "output folder")->required();
    cmd->add_option("--threads", o->threads, "libtorch threads")
        ->check(CLI::Range(1, 64))
        ->capture_default_str();
    cmd->add_option("--seed", o->seed, "seed of weights, scenes and sampling")
        ->transform(services::whole_number())
        ->capture_default_str();
  }
  nav_->add_option("--minutes", nav_opts_.minutes,
                   "stop PPO once the run has taken this much wall time, resumed parts "
                   "included (0: no limit; default: the profile's, 55 for quick, none for paper)")
      ->check(services::zero_or_more());
  CLI::Option* envs =
      nav_->add_option("--envs", nav_opts_.envs, "parallel environments (default: the profile's)")
          ->check(CLI::Range(1, 64));
  nav_->add_option("--iterations", nav_opts_.iterations, "PPO iterations (default: the profile's)")
      ->transform(services::whole_number(std::numeric_limits<int>::max()));
  nav_->add_option("--bc-rounds", nav_opts_.bc_rounds, "DAgger rounds (default: the profile's)")
      ->transform(services::whole_number(std::numeric_limits<int>::max()));
  nav_->add_option("--bc-epochs", nav_opts_.bc_epochs,
                   "passes over DAgger's aggregated data after each round (default: the "
                   "profile's, 4 for quick)")
      ->check(CLI::Range(1, 1000));
  nav_->add_option("--eval-episodes", nav_opts_.eval_episodes,
                   "validation episodes (sampled actions) after DAgger and every 20 PPO "
                   "iterations; the best keeps nav_policy.pt (default: the profile's, 24 for "
                   "quick)")
      ->check(CLI::Range(1, 10000));
  nav_->add_flag("--keep-validated", nav_opts_.keep_validated,
                 "also keep every validated policy as nav_<phase>_<iteration>.pt (2 MB each, "
                 "about 21 for quick), to score them on other scenes; the choice of "
                 "nav_policy.pt is the same");
  nav_->add_option("--memory", nav_opts_.memory,
                   "map: the task observation carries the last commands, past positions "
                   "(NavMemory) and a scan of the map the camera has drawn (NavLocalMap); plan: "
                   "those and the way to the goal over that map; on: the commands and positions "
                   "alone; off: the paper's 3 task inputs (default: off for paper, plan "
                   "otherwise)")
      ->check(CLI::IsMember({"plan", "map", "on", "off"}));
  nav_->add_option("--teacher", nav_opts_.teacher,
                   "the planner DAgger clones (and --imitation follows): global knows the "
                   "scene's exact grid; seen knows only the map the camera has drawn this "
                   "episode, unseen cells free, so the student sees all its teacher used "
                   "(default: the profile's)")
      ->check(CLI::IsMember({"global", "seen"}));
  nav_->add_option("--imitation", nav_opts_.imitation,
                   "weight of a cross-entropy term towards the planner's action in every PPO "
                   "update (0: plain PPO; default: the profile's)")
      ->check(CLI::Range(0.0, 100.0));
  nav_->add_option("--dynamic-share", nav_opts_.dynamic_share,
                   "share of the training scenes in dynamic mode: people walking, small objects "
                   "relocating each metre (default: the profile's, 0.3); validation stays static")
      ->check(CLI::Range(0.0, 1.0));
  nav_->add_option("--box-margin", nav_opts_.box_margin,
                   "metres added to each side of the abstract robot's 0.485 x 0.275 m collision "
                   "box in training (not over --dds-envs), for clearance the concrete robot's "
                   "swinging legs need (default: 0, the paper's box)")
      ->check(CLI::Range(0.0, 0.2));
  nav_->add_option("--collision-weight", nav_opts_.collision_weight,
                   "reward per obstacle touched in a step (eq. 2's omega_1; default: the "
                   "paper's -0.1); the run's recipe records another value")
      ->check(CLI::Range(-10.0, 0.0))
      ->check(CLI::Validator(
          [](std::string& text) {
            return std::isfinite(std::strtod(text.c_str(), nullptr)) ? std::string()
                                                                     : "not a finite number";
          },
          "FINITE"));
  nav_->add_option("--crash-reward", nav_opts_.crash_reward,
                   "with --dds-robot concrete: reward at an episode's end the benchmark counts "
                   "as a crash, a fall or the robot held still 15 s against something (default: "
                   "0, none, as in the paper); the run's recipe records another value")
      ->check(CLI::Range(-100.0, 0.0));
  nav_->add_option("--init", nav_opts_.init,
                   "start PPO from this navigation checkpoint (e.g. the shipped "
                   "perception_service/models/nav_policy.pt) instead of cloning the planner: "
                   "no DAgger, a fresh optimiser, and the checkpoint's validation score is the "
                   "bar to beat; its depth size and task inputs must match --profile and "
                   "--memory");
  // --dds-envs sets the environment count itself, and the DDS options mean nothing without it:
  // refused rather than silently ignored
  CLI::Option* dds_envs =
      nav_->add_option("--dds-envs", nav_opts_.dds_envs,
                       "run N environments on N sim_service processes over DDS instead of "
                       "in-process (the abstract robot in lockstep, one DDS domain each)")
          ->check(CLI::Range(1, 64))
          ->excludes(envs);
  nav_->add_option("--domain", nav_opts_.domain,
                   "with --dds-envs: DDS domain of the first environment (the others follow)")
      ->check(CLI::Range(0, 200))
      ->capture_default_str()
      ->needs(dds_envs);
  nav_->add_option(
          "--dds-config", nav_opts_.dds_config,
          "with --dds-envs: loopback (default), env ($CYCLONEDDS_URI) or a Cyclone XML file "
          "(deploy/cyclonedds/lan.xml for a LAN)")
      ->needs(dds_envs);
  nav_->add_option("--dds-robot", nav_opts_.dds_robot,
                   "with --dds-envs: abstract (the paper's box, default) or concrete (the legged "
                   "robot walked by a controller_service beside each sim_service, as in the "
                   "benchmark; an episode also ends, failed, at a fall or 15 s stuck)")
      ->check(CLI::IsMember({"abstract", "concrete"}))
      ->capture_default_str()
      ->needs(dds_envs);
}

int TrainCommands::run(const std::string& command_line) const {
  if (nav_->parsed()) return train_nav_command(nav_opts_, command_line);
  if (foothold_->parsed()) return train_foothold_command(foothold_opts_, command_line);
  if (foothold_rl_->parsed()) return train_foothold_rl_command(foothold_rl_opts_, command_line);
  if (eval_nav_->parsed()) {
    // a number of a mode not asked for would be read and never used (perception_service
    // refuses the same keys)
    const std::string& mode = eval_opts_.unstick;
    const std::pair<const char*, bool> used[] = {
        {"--unstick-window", mode != "off"},
        {"--unstick-progress", mode != "off"},
        {"--unstick-hold", mode == "hold"},
        {"--unstick-back", mode == "back"},
    };
    for (const auto& [name, ok] : used) {
      if (ok || eval_nav_->count(name) == 0) continue;
      std::cerr << fmt::format("quadnav eval nav: {} does nothing with --unstick {}: give {}\n",
                               name, mode,
                               std::string(name) == "--unstick-hold"   ? "--unstick hold"
                               : std::string(name) == "--unstick-back" ? "--unstick back"
                                                                       : "--unstick hold or back");
      return services::kExitUsage;
    }
    return eval_nav_command(eval_opts_);
  }
  if (eval_foothold_->parsed()) return eval_foothold_command(eval_foothold_opts_);
  return -1;
}

int eval_nav_command(const EvalNavOptions& o) {
  if ((!o.csv.empty() && !output_file_ready("quadnav eval nav", o.csv, "--csv")) ||
      (!o.plot_dir.empty() && !output_dir_ready("quadnav eval nav", o.plot_dir, "--plot"))) {
    return services::kExitUsage;
  }
  try {
    perception::set_torch_threads(o.threads);
    std::unique_ptr<perception::NavNet> net;
    perception::NavEnvConfig env;
    perception::NavActionGrid actions;
    if (!o.model.empty()) {
      net = std::make_unique<perception::NavNet>(perception::NavNet::load(o.model));
      env.depth_size = net->spec().depth_size;
      const auto memory = perception::nav_memory_for_task_dims(net->spec().task_dims);
      if (!memory) {
        throw std::runtime_error(fmt::format("{}: {} task inputs; quadnav knows {}", o.model,
                                             net->spec().task_dims,
                                             perception::known_nav_task_dims()));
      }
      env.memory = *memory;
      actions = perception::NavActionGrid::from_labels(net->meta().label_positions);
    } else {
      env.teacher = *perception::parse_nav_teacher(o.planner);
    }
    env.substeps = o.substeps;
    env.box_margin_m = o.box_margin;
    std::ofstream csv;
    if (!o.csv.empty()) {
      if (const fs::path parent = fs::path(o.csv).parent_path(); !parent.empty()) {
        fs::create_directories(parent);
      }
      csv.open(o.csv);
      if (!csv) throw std::runtime_error(fmt::format("cannot write {}", o.csv));
      csv << "seed,outcome,steps,spl,collisions,geodesic_m\n";
    }
    if (!o.plot_dir.empty()) fs::create_directories(o.plot_dir);
    ProgressBar bar;
    bar.begin("episodes", o.episodes);
    int episodes_done = 0;
    const std::function<void(const perception::NavEpisodeTrace&)> on_episode =
        [&](const perception::NavEpisodeTrace& t) {
          bar.update(++episodes_done);
          const char* outcome = t.success ? "success" : t.stuck ? "stuck" : "moving";
          if (csv.is_open()) {
            csv << fmt::format("{},{},{},{:.4f},{},{:.3f}\n", t.scene->seed, outcome, t.steps,
                               t.spl, t.collisions, t.geodesic_m)
                << std::flush;
          }
          if (o.plot_dir.empty()) return;
          plot::Path2 path{o.model.empty() ? "planner" : "policy", {}, plot::palette(0)};
          for (const Eigen::Vector2d& p : t.path) path.xy.emplace_back(p.x(), p.y());
          const fs::path file =
              fs::path(o.plot_dir) / fmt::format("episode_{}_{}.png", t.scene->seed, outcome);
          write_scene_top_view(
              file,
              fmt::format("scene seed {}: {} after {} steps", t.scene->seed, outcome, t.steps),
              *t.scene, {path}, {t.scene->start_m.x(), t.scene->start_m.y()},
              {t.goal_m.x(), t.goal_m.y()});
        };
    const services::Shutdown& shutdown = services::Shutdown::install();
    if (!o.model.empty() && o.first_seed < perception::kNavValidationSeed + 40 &&
        o.first_seed + static_cast<uint64_t>(o.episodes) > perception::kNavValidationSeed) {
      std::cerr << fmt::format(
          "quadnav eval nav: note: scene seeds {}..{} are train nav's validation scenes, which "
          "picked the checkpoint; its score there is optimistic (unseen scenes: 960000 on)\n",
          perception::kNavValidationSeed, perception::kNavValidationSeed + 39);
    }
    perception::NavUnstickConfig unstick;
    unstick.mode = perception::nav_unstick_mode(o.unstick);
    unstick.window = o.unstick_window;
    unstick.min_progress_m = o.unstick_progress_m;
    unstick.hold = o.unstick_hold;
    unstick.back = o.unstick_back;
    const auto ev = perception::evaluate_nav(
        net.get(), actions, env, o.episodes, o.first_seed, o.sample ? o.temperature : 0.0,
        o.dynamic, on_episode, [&] { return shutdown.requested(); }, unstick);
    bar.finish();
    if (ev.episodes < o.episodes) {
      std::cerr << fmt::format(
          "quadnav eval nav: stopped after {} of {} episodes; what follows covers those\n",
          ev.episodes, o.episodes);
    }
    std::cout << fmt::format(
        "{}: {} {}episodes (scene seeds {}..{}): success {:.3f}, SPL {:.3f}, "
        "collisions/step {:.3f}, mean steps {:.0f}\n"
        "  failures: out of time stuck {:.3f}, out of time moving {:.3f}; mean start-goal "
        "geodesic: successes {:.2f} m, failures {:.2f} m\n",
        o.model.empty() ? fmt::format("planner ({})", o.planner) : o.model, ev.episodes,
        o.dynamic ? "dynamic " : "", o.first_seed, o.first_seed + std::max(ev.episodes, 1) - 1,
        ev.success, ev.spl, ev.collisions_per_step, ev.mean_steps, ev.timeout_stuck,
        ev.timeout_moving, ev.mean_geodesic_success_m, ev.mean_geodesic_failure_m);
    if (o.unstick != "off") {
      std::cout << fmt::format(
          "  unstick {}: stalled in {:.3f} of the episodes; {:.3f} of the decisions not the "
          "policy's own\n",
          o.unstick, ev.stalled_episodes, ev.overridden_decisions);
    }
    if (!o.plot_dir.empty()) std::cout << "top views of the episodes: " << o.plot_dir << "\n";
    if (csv.is_open()) std::cout << "one row per episode: " << o.csv << "\n";
    if (ev.episodes < o.episodes) return services::kExitFailure;  // stopped: not what was asked
  } catch (const perception::CheckpointError& e) {
    std::cerr << "quadnav eval nav: " << e.what() << "\n";
    return services::kExitUsage;  // a checkpoint given or found is missing, corrupt or wrong
  } catch (const std::exception& e) {
    std::cerr << "quadnav eval nav: " << e.what() << "\n";
    return services::kExitFailure;
  }
  return services::kExitOk;
}

int eval_foothold_command(const EvalFootholdOptions& o) {
  try {
    perception::set_torch_threads(o.threads);
    // each checkpoint is looked for only when an arm asked for walks with it
    const auto asked = [&](std::initializer_list<const char*> names) {
      return std::any_of(names.begin(), names.end(), [&](const char* n) {
        return std::find(o.arms.begin(), o.arms.end(), n) != o.arms.end();
      });
    };
    // a checkpoint named for an arm that is not walked would be taken for one in use
    const auto unused = [&](const std::string& path, const char* option, const char* arms) {
      if (path.empty()) return false;
      std::cerr << fmt::format(
          "quadnav eval foothold: {} {}: only an arm that walks with it uses it ({}); --arms "
          "asks for {}\n",
          option, path, arms, fmt::join(o.arms, ","));
      return true;
    };
    if ((!asked({"rl"}) && unused(o.rl_model, "--rl-model", "rl")) ||
        (!asked({"classifier", "oracle", "fixed"}) &&
         unused(o.classifier, "--classifier", "classifier, oracle, fixed"))) {
      return services::kExitUsage;
    }
    std::string rl_path;
    std::optional<perception::FootholdRlNet> rl;
    if (asked({"rl"})) {
      rl_path = o.rl_model.empty() ? sim::find_data_file("models/foothold_rl.pt") : o.rl_model;
      rl.emplace(perception::FootholdRlNet::load(rl_path));
    }
    std::string cls_path;
    std::optional<perception::FootholdNet> classifier;
    if (asked({"classifier", "oracle", "fixed"})) {
      cls_path =
          o.classifier.empty() ? sim::find_data_file("models/foothold_policy.pt") : o.classifier;
      classifier.emplace(perception::FootholdNet::load(cls_path));
    }
    const sim::RobotModel model = sim::load_urdf(sim::find_data_file("robots/mini_cheetah.urdf"));
    perception::FootholdRlTrainConfig c = perception::foothold_rl_profile("quick");
    if (o.held_out) {
      for (uint64_t task = 0; task < 4; ++task) {
        for (uint64_t s : sim::kTestSeeds) c.scene_seeds.push_back(s * 1000 + task);
      }
    }
    c.loose_objects = o.loose_objects;
    if (o.path_objects > 0) c.path_objects = o.path_objects;
    const uint64_t seed = perception::foothold_rl_eval_seed(o.seed);
    using Arm = perception::RlEvalArm;
    // the margin decides between the classifier's classes; the other arms do not use it
    const double margin = o.foothold_nominal_margin >= 0.0 ? o.foothold_nominal_margin
                          : classifier
                              ? perception::checkpoint_nominal_margin(classifier->meta(), cls_path)
                              : 0.0;
    const services::Shutdown& shutdown = services::Shutdown::install();
    auto walk = [&](Arm arm, int fixed_class, const std::string& name) {
      if (shutdown.requested()) return;
      const perception::FootholdRule rule{o.foothold_rule == "collision_free", margin};
      const auto ev =
          perception::evaluate_foothold_rl(c, model, rl ? &*rl : nullptr, arm, o.decisions, seed,
                                           classifier ? &*classifier : nullptr, fixed_class, rule,
                                           [&] { return shutdown.requested(); });
      if (ev.steps < o.decisions) {
        std::cerr << fmt::format(
            "quadnav eval foothold: stopped after {} of {} decisions; this arm's line covers "
            "those\n",
            ev.steps, o.decisions);
      }
      std::cout << fmt::format(
          "{}: {} decisions: collision-free {:.3f}, falls/step {:.4f}, reward {:.3f}, speed "
          "{:.3f} m/s, offsets changed at {:.2f} of decisions\n",
          name, ev.steps, ev.collision_free, ev.falls_per_step, ev.mean_reward, ev.mean_speed_mps,
          ev.changed_share);
    };
    for (const std::string& a : o.arms) {
      if (a == "rl") {
        walk(Arm::kPolicy, -1, "rl " + rl_path);
      } else if (a == "classifier") {
        walk(Arm::kClassifier, -1,
             fmt::format("classifier {} (nominal margin {} nats)", cls_path, margin));
      } else if (a == "zero") {
        walk(Arm::kZero, -1, "zero");
      } else if (a == "random") {
        walk(Arm::kRandom, -1, "random");
      } else if (a == "oracle") {
        walk(Arm::kOracle, -1, "oracle (counterfactual labels of " + cls_path + "'s classes)");
      } else {
        const auto& table = classifier->meta().label_positions;
        for (int k = 0; k < classifier->spec().classes; ++k) {
          const auto mm = [&](int i) { return 1e3 * table[static_cast<size_t>(k * 6 + i)]; };
          walk(Arm::kFixed, k,
               fmt::format("fixed class {} (FR {:+.0f} {:+.0f}, FL {:+.0f} {:+.0f} mm)", k, mm(0),
                           mm(1), mm(3), mm(4)));
        }
      }
    }
    if (shutdown.requested()) return services::kExitFailure;  // stopped: not every arm ran
  } catch (const perception::CheckpointError& e) {
    std::cerr << "quadnav eval foothold: " << e.what() << "\n";
    return services::kExitUsage;  // a checkpoint given or found is missing, corrupt or wrong
  } catch (const std::exception& e) {
    std::cerr << "quadnav eval foothold: " << e.what() << "\n";
    return services::kExitFailure;
  }
  return services::kExitOk;
}

// --dds-envs: one sim_service per environment (and a controller_service beside it for the
// concrete robot), each on its own domain, stopped with this
class DdsEnvProcesses final {
 public:
  DdsEnvProcesses(const TrainOptions& o, fs::path dir)
      : o_(o),
        dir_(std::move(dir)),
        robot_(o.dds_robot == "concrete" ? sim::RobotKind::kConcrete : sim::RobotKind::kAbstract) {
    // the environments' domains are this run's alone on this machine (refused when held)
    locks_ = claim_domains(o.domain, o.dds_envs, true, "quadnav train nav --out " + o.out);
    fs::create_directories(dir_);
    std::error_code ec;
    const fs::path bin = fs::read_symlink("/proc/self/exe", ec).parent_path();
    std::ofstream(dir_ / "sim.yaml") << sim_nav_env_config(robot_);
    std::vector<std::string> services{"sim"};
    if (robot_ == sim::RobotKind::kConcrete) {
      std::ofstream(dir_ / "controller.yaml") << controller_nav_env_config();
      services.emplace_back("controller");
    }
    try {
      for (int k = 0; k < o.dds_envs; ++k) {
        envs_.emplace_back();
        for (const std::string& name : services) {
          ServiceLaunch l;
          l.exe = bin / (name + "_service");
          l.domain = o.domain + static_cast<uint32_t>(k);
          l.dds_config = o.dds_config;
          l.config = dir_ / (name + ".yaml");
          l.log = dir_ / fmt::format("{}-{}.log", name, l.domain);
          l.log_level = "warn";
          envs_.back().push_back({name + "_service", spawn_service(l), l.log, {}});
        }
      }
    } catch (...) {
      stop_all();  // those started before the one that could not be are not left running
      throw;
    }
    std::cerr << fmt::format(
        "quadnav train nav: {} {} on DDS domains {}..{} ({} robot)\n", o.dds_envs,
        services.size() > 1 ? "sim_service + controller_service sets" : "sim_service processes",
        o.domain, o.domain + o.dds_envs - 1, o.dds_robot);
  }
  ~DdsEnvProcesses() { stop_all(); }
  DdsEnvProcesses(const DdsEnvProcesses&) = delete;
  DdsEnvProcesses& operator=(const DdsEnvProcesses&) = delete;

  void stop_all() {
    for (auto& env : envs_) {
      for (Service& s : env) {
        if (s.ended.empty()) kill(-s.pid, SIGTERM);
      }
    }
    for (auto& env : envs_) {
      for (Service& s : env) {
        if (s.ended.empty()) stop_service(s.pid);
        s.ended = "stopped";
      }
    }
  }

  std::unique_ptr<perception::NavEnvironment> make_env(const perception::NavEnvConfig& env,
                                                       int index, uint64_t seed) {
    if (index < 0 || index >= static_cast<int>(envs_.size())) {
      throw std::out_of_range(fmt::format("no sim_service for environment {}", index));
    }
    DdsNavEnvOptions opt;
    opt.domain = o_.domain + static_cast<uint32_t>(index);
    opt.dds_config = o_.dds_config;
    opt.work_dir = dir_;
    opt.robot = robot_;
    const auto i = static_cast<size_t>(index);
    // names the service: the environment's failure message begins "... domain D: sim_service"
    opt.dead = [this, i]() -> std::string {
      for (Service& s : envs_[i]) {
        if (!s.ended.empty()) return s.ended;  // reaped: said once, kept
        const std::string why = exit_reason(s.pid);
        if (why.empty()) continue;
        s.ended = fmt::format("{} {}; its log ends:\n{}", s.name, why, log_tail(s.log));
        return s.ended;
      }
      return {};
    };
    return std::make_unique<DdsNavEnv>(env, seed, std::move(opt));
  }

 private:
  struct Service {
    std::string name;
    pid_t pid = -1;
    fs::path log;
    std::string ended;  ///< how it ended, once reaped
  };
  std::vector<DomainLock> locks_;
  TrainOptions o_;
  fs::path dir_;
  sim::RobotKind robot_;
  std::vector<std::vector<Service>> envs_;  ///< per environment: sim, then controller
};

int train_nav_command(const TrainOptions& o, const std::string& command_line) {
  perception::NavTrainConfig c;
  try {
    c = perception::nav_profile(o.profile);
  } catch (const std::exception& e) {
    std::cerr << "quadnav train nav: " << e.what() << "\n";
    return services::kExitUsage;
  }
  if (o.envs > 0) c.envs = o.envs;
  if (o.iterations >= 0) c.ppo_iterations = o.iterations;
  if (o.bc_rounds >= 0) c.bc_rounds = o.bc_rounds;
  if (o.bc_epochs > 0) c.bc_epochs = o.bc_epochs;
  if (o.eval_episodes > 0) c.eval_episodes = o.eval_episodes;
  if (!o.memory.empty()) c.env.memory = *perception::parse_nav_memory(o.memory);
  if (o.imitation >= 0.0) c.ppo.imitation_coef = o.imitation;
  c.keep_validated = o.keep_validated;
  if (!o.teacher.empty()) c.env.teacher = *perception::parse_nav_teacher(o.teacher);
  if (o.dynamic_share >= 0.0) c.env.dynamic_share = o.dynamic_share;
  c.env.box_margin_m = o.box_margin;
  // + 0.0 makes -0 the 0 a rerun would record
  if (!std::isnan(o.collision_weight)) c.env.reward.collision_weight = o.collision_weight + 0.0;
  if (o.crash_reward != 0.0 && o.dds_robot != "concrete") {
    std::cerr << "quadnav train nav: --crash-reward needs --dds-robot concrete: the box's "
                 "episodes never end in a fall or held against something\n";
    return services::kExitUsage;
  }
  c.env.reward.crash_reward = o.crash_reward + 0.0;
  c.robot = o.dds_robot;
  c.threads = o.threads;
  c.seed = o.seed;
  if (o.minutes >= 0.0) c.time_budget_s = o.minutes * 60.0;
  if (!o.init.empty()) {
    if (o.bc_rounds >= 0 || o.bc_epochs > 0) {
      std::cerr << "quadnav train nav: --init starts from a checkpoint instead of DAgger; "
                   "--bc-rounds and --bc-epochs do not apply\n";
      return services::kExitUsage;
    }
    try {
      perception::require_checkpoint_file(o.init);
    } catch (const perception::CheckpointError& e) {
      std::cerr << "quadnav train nav: --init " << e.what() << "\n";
      return services::kExitUsage;
    }
    c.init_path = o.init;
  }
  if (o.dds_envs > 0) {
    if (o.box_margin > 0.0) {
      std::cerr << "quadnav train nav: --box-margin applies to the in-process box; the "
                   "environments of --dds-envs step sim_service's own\n";
      return services::kExitUsage;
    }
    try {
      services::refuse_shared_memory(o.dds_config, "quadnav train nav --dds-envs");
    } catch (const std::exception& e) {
      std::cerr << "quadnav train nav: " << e.what() << "\n";
      return services::kExitUsage;
    }
  }
  PhaseBar phases;
  auto progress = [&](const std::string& p, int done, int total) { phases.update(p, done, total); };
  auto on_row = [&](const perception::NavLogRow& r) {
    phases.end();
    std::cerr << fmt::format(
        "{} {}: {} steps, {} episodes, success {:.2f}, return {:.2f}, collisions/step {:.3f}{}, "
        "{:.0f} s\n",
        r.phase, r.iteration, r.env_steps, r.episodes, r.success, r.mean_return,
        r.collisions_per_step,
        r.phase == "bc" ? fmt::format(", accuracy {:.2f}", r.update.accuracy)
        : r.phase == "ppo"
            ? fmt::format(", entropy {:.2f}, kl {:.4f}", r.update.entropy, r.update.approx_kl)
            : fmt::format(", SPL {:.2f}", r.spl),
        r.elapsed_s);
  };
  if (!output_dir_ready("quadnav train nav", o.out, "--out")) return services::kExitUsage;
  if (o.dds_envs > 0) c.envs = o.dds_envs;  // before the line that says how many
  std::cerr << fmt::format(
      "quadnav train nav: profile {}, {} environments{}, {} px depth, memory {}, teacher {}, "
      "{}, PPO up to {} iterations x {} steps, {:.0f}% dynamic scenes, collision weight {}{}, "
      "{}, seed {} -> {}\n",
      c.profile, c.envs,
      o.dds_envs > 0 ? fmt::format(" over DDS ({} robot)", o.dds_robot) : std::string(),
      c.env.depth_size, perception::to_string(c.env.memory), perception::to_string(c.env.teacher),
      c.init_path.empty() ? fmt::format("DAgger {} rounds x {} steps ({} passes)", c.bc_rounds,
                                        c.bc_steps, c.bc_epochs)
                          : fmt::format("from {} (no DAgger)", c.init_path),
      c.ppo_iterations, c.rollout_steps * c.envs, 100.0 * c.env.dynamic_share,
      c.env.reward.collision_weight,
      c.env.reward.crash_reward != 0.0 ? fmt::format(", crash reward {}", c.env.reward.crash_reward)
                                       : std::string(),
      c.time_budget_s > 0 ? fmt::format("{:.0f} min budget", c.time_budget_s / 60.0)
                          : std::string("no time budget"),
      c.seed, o.out);
  if (o.dds_robot == "concrete") {
    std::cerr << "quadnav train nav: note: validation runs on the box, in-process, and "
                 "nav_policy.pt is the box's best; small objects block the box but not the "
                 "legs, so pick a concrete run's policy by the benchmark among those "
                 "--keep-validated keeps\n";
  }
  try {
    std::unique_ptr<DdsEnvProcesses> dds;
    perception::NavEnvFactory factory;
    if (o.dds_envs > 0) {
      dds = std::make_unique<DdsEnvProcesses>(o, fs::path(o.out) / "dds");
      factory = [&](int index, uint64_t env_seed) { return dds->make_env(c.env, index, env_seed); };
    }
    const services::Shutdown& shutdown = services::Shutdown::install();
    const std::string path = perception::train_nav(
        c, o.out, command_line, progress, on_row, factory, [&] { return shutdown.requested(); },
        [&](const std::string& notice) {
          phases.end();
          std::cerr << "quadnav train nav: " << notice << "\n";
        });
    plot_nav_curve(o.out);
    std::cout << "navigation policy: " << path << "\n"
              << "learning curve: " << (fs::path(o.out) / "nav_curve.png").string() << "\n"
              << "log: " << (fs::path(o.out) / "nav_log.csv").string() << "\n";
  } catch (const perception::NavTrainingStopped& e) {
    phases.end();
    std::cerr << "quadnav train nav: " << e.what() << "; rerun the same command to continue from "
              << (fs::path(o.out) / "nav_latest.pt").string() << "\n";
    return services::kExitFailure;  // no policy yet: `train nav && ...` must not go on
  } catch (const perception::CheckpointError& e) {
    std::cerr << "quadnav train nav: " << e.what() << "\n";
    return services::kExitUsage;  // a checkpoint given or found is missing, corrupt or wrong
  } catch (const std::exception& e) {
    std::cerr << "quadnav train nav: " << e.what() << "\n";
    return services::kExitFailure;
  }
  return services::kExitOk;
}

int train_foothold_command(const TrainOptions& o, const std::string& command_line) {
  perception::FootholdTrainConfig c;
  std::string urdf;
  try {
    c = perception::foothold_profile(o.profile);
    urdf = sim::find_data_file("robots/mini_cheetah.urdf");
  } catch (const std::exception& e) {
    std::cerr << "quadnav train foothold: " << e.what() << "\n";
    return services::kExitUsage;
  }
  if (!o.backbone.empty()) c.net.backbone = o.backbone;
  if (o.samples > 0) {
    c.total_samples = o.samples;
    c.warmup_samples = std::min(c.warmup_samples, o.samples);
  }
  if (o.epochs > 0) c.train.epochs = o.epochs;
  if (o.indoor_share >= 0.0) c.indoor_share = o.indoor_share;
  if (o.path_objects > 0) c.path_objects = o.path_objects;
  if (o.loose_objects) c.loose_objects = true;
  if (o.update_every > 0) c.update_every = o.update_every;
  if (o.nominal_margin >= 0.0) c.nominal_margin = o.nominal_margin;
  if (!o.nominal_class.empty()) {
    c.nominal_class = o.nominal_class == "on";
    c.net.classes = c.nominal_class ? 5 : 4;
  }
  if (!o.labels.empty()) c.labels = perception::parse_foothold_labels(o.labels);
  if (c.labels == perception::FootholdLabels::kCounterfactual) {
    if (!o.nominal_class.empty()) {
      std::cerr << "quadnav train foothold: --nominal-class chooses between Algorithm 1's class "
                   "tables; counterfactual labels have their own (class 0 is no adaptation)\n";
      return services::kExitUsage;
    }
    c.net.classes = static_cast<int>(perception::counterfactual_classes().size() / 6);
    if (!o.label_rule.empty())
      c.counterfactual_rule = perception::parse_counterfactual_rule(o.label_rule);
  } else if (!o.label_rule.empty()) {
    std::cerr << "quadnav train foothold: --label-rule chooses among counterfactual labels; "
                 "it needs --labels counterfactual\n";
    return services::kExitUsage;
  }
  c.threads = o.threads;
  c.seed = o.seed;
  PhaseBar phases;
  auto progress = [&](const std::string& p, int done, int total) { phases.update(p, done, total); };
  auto on_row = [&](const perception::FootholdLogRow& r) {
    phases.end();
    if (r.event == "classes" && r.samples == 0) {
      std::cerr << fmt::format("classes (counterfactual labels): {}\n", r.path);
    } else if (r.event == "classes") {
      std::cerr << fmt::format("classes from the first {} samples: {}\n", r.samples, r.path);
    } else if (r.event == "update" || r.event == "snapshot") {
      std::string unseen =
          std::isfinite(r.unseen_accuracy)
              ? fmt::format(
                    ", accuracy on the new samples before it {:.2f} (most common label {:.2f})",
                    r.unseen_accuracy, r.unseen_majority)
              : "";
      if (std::isfinite(r.unseen_free)) {
        unseen += fmt::format(", its class steps free at {:.2f} of them (no adaptation {:.2f})",
                              r.unseen_free, r.unseen_nominal_free);
      }
      std::cerr << fmt::format(
          "{} at {} samples: loss {:.3f}, training accuracy {:.2f}{}, "
          "collision-free steps {:.2f}, {:.0f} s -> {}\n",
          r.event, r.samples, r.loss, r.accuracy, unseen, r.success_share, r.elapsed_s, r.path);
    } else {
      std::cerr << r.event << "\n";
    }
  };
  if (!output_dir_ready("quadnav train foothold", o.out, "--out")) return services::kExitUsage;
  const services::Shutdown& shutdown = services::Shutdown::install();
  try {
    const std::string path = perception::train_foothold(
        c, o.out, urdf, command_line, progress, on_row, [&] { return shutdown.requested(); });
    plot_foothold_curve(o.out);
    std::cout << "foothold policy: " << path << "\n"
              << "learning curve: " << (fs::path(o.out) / "foothold_curve.png").string() << "\n"
              << "log: " << (fs::path(o.out) / "foothold_log.csv").string() << "\n";
  } catch (const perception::FootholdTrainingStopped& e) {
    phases.end();
    std::cerr << "quadnav train foothold: " << e.what() << "; rerun the same command to continue\n";
    return services::kExitFailure;
  } catch (const perception::CheckpointError& e) {
    std::cerr << "quadnav train foothold: " << e.what() << "\n";
    return services::kExitUsage;  // a checkpoint given or found is missing, corrupt or wrong
  } catch (const std::exception& e) {
    std::cerr << "quadnav train foothold: " << e.what() << "\n";
    return services::kExitFailure;
  }
  return services::kExitOk;
}

int train_foothold_rl_command(const TrainOptions& o, const std::string& command_line) {
  perception::FootholdRlTrainConfig c;
  std::string urdf;
  try {
    c = perception::foothold_rl_profile(o.profile);
    urdf = sim::find_data_file("robots/mini_cheetah.urdf");
  } catch (const std::exception& e) {
    std::cerr << "quadnav train foothold-rl: " << e.what() << "\n";
    return services::kExitUsage;
  }
  if (o.steps > 0) c.total_steps = o.steps;
  if (o.minutes >= 0.0) c.time_budget_s = o.minutes * 60.0;
  c.threads = o.threads;
  c.seed = o.seed;
  PhaseBar phases;
  auto progress = [&](const std::string& p, int done, int total) { phases.update(p, done, total); };
  auto on_row = [&](const perception::FootholdRlLogRow& r) {
    phases.end();
    if (r.event == "ppo") {
      std::cerr << fmt::format(
          "ppo {}: {} decisions, {} episodes ended, collision-free {:.3f}, falls/step {:.4f}, "
          "reward {:.3f}, speed {:.3f} m/s, entropy {:.2f}, kl {:.4f}, {:.0f} s\n",
          r.iteration, r.steps, r.episodes, r.collision_free, r.falls_per_step, r.mean_reward,
          r.mean_speed_mps, r.update.entropy, r.update.approx_kl, r.elapsed_s);
    } else if (r.event == "stopped") {
      std::cerr << fmt::format("stopped after {} updates, {} decisions; rerun to continue\n",
                               r.iteration, r.steps);
    } else {
      std::cerr << fmt::format(
          "{} over {} decisions: collision-free {:.3f}, falls/step {:.4f}, reward {:.3f}, "
          "speed {:.3f} m/s\n",
          r.event, r.steps, r.collision_free, r.falls_per_step, r.mean_reward, r.mean_speed_mps);
    }
  };
  if (!output_dir_ready("quadnav train foothold-rl", o.out, "--out")) return services::kExitUsage;
  const services::Shutdown& shutdown = services::Shutdown::install();
  try {
    const std::string path = perception::train_foothold_rl(
        c, o.out, urdf, command_line, progress, on_row, [&] { return shutdown.requested(); });
    std::cout << "RL foothold policy: " << path << "\n"
              << "log: " << (fs::path(o.out) / "foothold_rl_log.csv").string() << "\n";
  } catch (const perception::CheckpointError& e) {
    std::cerr << "quadnav train foothold-rl: " << e.what() << "\n";
    return services::kExitUsage;  // a checkpoint given or found is missing, corrupt or wrong
  } catch (const std::exception& e) {
    std::cerr << "quadnav train foothold-rl: " << e.what() << "\n";
    return services::kExitFailure;
  }
  return services::kExitOk;  // an interrupted run has saved its resume point
}

}  // namespace quadnav::orchestrator

#include "quadnav/perception/nav_training.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <deque>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <random>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>

#include "quadnav/perception/checkpoint_meta.hpp"
#include "quadnav/sim/scene_generator.hpp"

namespace quadnav::perception {
namespace fs = std::filesystem;

NavTrainConfig nav_profile(const std::string& name) {
  NavTrainConfig c;
  c.profile = name;
  // the paper's net is reactive; the profiles meant for this machine remember their commands
  // and past poses (NavMemory), what the camera saw (NavLocalMap) and the way over it (its plan)
  c.env.memory = name == "paper" ? NavMemoryKind::kNone : NavMemoryKind::kPlan;
  if (name == "paper") {
    // Table 1: gamma 0.99, lr 1e-4, batch 4096, GAE 0.9, 500 steps per iteration, pretrained;
    // 8 parallel environments, 1200 episodes
    c.env.depth_size = 128;
    c.envs = 8;
    c.bc_rounds = 8;
    c.bc_steps = 8192;
    c.ppo_iterations = 150;  // 150 x 4096 steps: about 1200 episodes of ~500 steps
    c.rollout_steps = 512;
    c.ppo.learning_rate = 1e-4;
    c.ppo.minibatch = 512;
    c.ppo.epochs = 4;
    c.ppo.entropy_coef = 0.002;
    c.eval_episodes = 40;
  } else if (name == "quick") {
    c.env.depth_size = 64;
    c.envs = 8;
    // DAgger's aggregate fit grows with every round, and with memory its rounds gained little
    // over PPO (14 rounds: 47 of 92 minutes); 6 leave PPO most of the 55-minute budget
    c.bc_rounds = 6;
    c.bc_steps = 8192;
    c.bc_epochs = 4;
    c.bc_beta_decay = 0.7;
    c.ppo_iterations = 400;  // about 800k steps; the time budget ends it first on 2 cores
    c.time_budget_s = 55 * 60.0;
    c.rollout_steps = 256;
    c.ppo.learning_rate = 1e-4;
    c.ppo.minibatch = 256;
    c.ppo.epochs = 4;
    c.ppo.entropy_coef = 0.002;
    c.eval_episodes = 24;
  } else if (name == "test") {
    c.env.depth_size = 64;
    c.env.max_steps = 40;
    c.envs = 2;
    c.bc_rounds = 1;
    c.bc_steps = 64;
    c.bc_epochs = 1;
    c.bc_minibatch = 32;
    c.ppo_iterations = 1;
    c.rollout_steps = 32;
    c.ppo.minibatch = 32;
    c.ppo.epochs = 1;
    c.eval_episodes = 1;
    c.eval_every = 1;
  } else {
    throw std::invalid_argument(
        fmt::format("unknown training profile '{}' (paper, quick, test)", name));
  }
  return c;
}

void compute_gae(const std::vector<float>& rewards, const std::vector<float>& values,
                 const std::vector<uint8_t>& dones, float last_value, double gamma, double lambda,
                 std::vector<float>* advantages, std::vector<float>* returns,
                 const std::vector<float>* cut_values) {
  const size_t n = rewards.size();
  if (values.size() != n || dones.size() != n || (cut_values && cut_values->size() != n)) {
    throw std::invalid_argument("compute_gae: rewards, values, dones and cuts differ in length");
  }
  advantages->assign(n, 0.0f);
  returns->assign(n, 0.0f);
  double gae = 0.0;
  for (size_t i = n; i-- > 0;) {
    const double live = dones[i] ? 0.0 : 1.0;
    double next = i + 1 < n ? values[i + 1] : last_value;
    double carry = live;  // whether the next state is this episode's
    if (dones[i] && cut_values && std::isfinite((*cut_values)[i])) {
      next = (*cut_values)[i];
      carry = 1.0;
    }
    const double delta = rewards[i] + gamma * next * carry - values[i];
    gae = delta + gamma * lambda * live * gae;
    (*advantages)[i] = static_cast<float>(gae);
    (*returns)[i] = static_cast<float>(gae + values[i]);
  }
}

namespace {

int sample(const float* logits, int n, std::mt19937_64& rng, float* log_prob) {
  const float top = *std::max_element(logits, logits + n);
  double z = 0.0;
  for (int i = 0; i < n; ++i) z += std::exp(static_cast<double>(logits[i] - top));
  double u = std::uniform_real_distribution<double>(0.0, 1.0)(rng) * z;
  int a = n - 1;
  for (int i = 0; i < n; ++i) {
    u -= std::exp(static_cast<double>(logits[i] - top));
    if (u <= 0.0) {
      a = i;
      break;
    }
  }
  if (log_prob) *log_prob = static_cast<float>(logits[a] - top - std::log(z));
  return a;
}

int argmax(const float* v, int n) { return static_cast<int>(std::max_element(v, v + n) - v); }

// all environments observed into one batch
struct Batch {
  std::vector<float> depth;
  std::vector<float> task;
};

void observe_all(std::vector<std::unique_ptr<NavEnvironment>>& envs, int side, int task_dims,
                 Batch* b) {
  const size_t px = static_cast<size_t>(side) * side;
  const auto td = static_cast<size_t>(task_dims);
  b->depth.resize(envs.size() * px);
  b->task.resize(envs.size() * td);
  for (size_t e = 0; e < envs.size(); ++e) envs[e]->observe(&b->depth[e * px], &b->task[e * td]);
}

// the value the net gives now to environments `which` (before they reset): an episode the step
// limit cut bootstraps from it
void value_cut_states(const NavNet& net, std::vector<std::unique_ptr<NavEnvironment>>& envs,
                      const std::vector<size_t>& which, int side, int task_dims,
                      std::vector<std::vector<float>>* cut) {
  if (which.empty()) return;
  const size_t px = static_cast<size_t>(side) * side;
  const auto td = static_cast<size_t>(task_dims);
  Batch last;
  last.depth.resize(which.size() * px);
  last.task.resize(which.size() * td);
  for (size_t k = 0; k < which.size(); ++k) {
    envs[which[k]]->observe(&last.depth[k * px], &last.task[k * td]);
  }
  std::vector<float> values;
  net.forward(last.depth.data(), last.task.data(), static_cast<int>(which.size()), nullptr,
              &values);
  for (size_t k = 0; k < which.size(); ++k) (*cut)[which[k]].back() = values[k];
}

std::string csv_header() {
  return "phase,iteration,env_steps,episodes,success,mean_return,collisions_per_step,spl,"
         "policy_loss,value_loss,entropy,approx_kl,clip_fraction,bc_accuracy,elapsed_s\n";
}

void append_csv(const fs::path& file, const NavLogRow& r) {
  const bool fresh = !fs::exists(file);
  std::ofstream out(file, std::ios::app);
  if (!out)
    throw std::runtime_error(fmt::format("{}: cannot append to the training log", file.string()));
  if (fresh) out << csv_header();
  out << fmt::format(
      "{},{},{},{},{:.4f},{:.4f},{:.5f},{:.4f},{:.5f},{:.5f},{:.4f},{:.5f},{:.4f},"
      "{:.4f},{:.1f}\n",
      r.phase, r.iteration, r.env_steps, r.episodes, r.success, r.mean_return,
      r.collisions_per_step, r.spl, r.update.policy_loss, r.update.value_loss, r.update.entropy,
      r.update.approx_kl, r.update.clip_fraction, r.update.accuracy, r.elapsed_s);
}

uint64_t extra_u64(const CheckpointMeta& m, const std::string& key) {
  const auto it = m.extra.find(key);
  return it == m.extra.end() ? 0 : std::stoull(it->second);
}

}  // namespace

NavEvaluation evaluate_nav(const NavNet* net, const NavActionGrid& actions,
                           const NavEnvConfig& env_config, int episodes, uint64_t first_seed,
                           double temperature, bool dynamic,
                           const std::function<void(const NavEpisodeTrace&)>& on_episode,
                           const std::function<bool()>& stop, const NavUnstickConfig& unstick) {
  if (!(temperature >= 0.0) || !std::isfinite(temperature)) {
    throw std::invalid_argument(
        fmt::format("evaluate_nav: temperature {} is not a finite number >= 0", temperature));
  }
  std::mt19937_64 rng;
  NavEvaluation ev;
  NavEnv env(env_config, first_seed ^ 0x5eedULL, first_seed, 1);
  const int side = env_config.depth_size;
  std::vector<float> depth(static_cast<size_t>(side) * side);
  if (net && net->spec().task_dims != env_config.task_dims()) {
    throw std::invalid_argument(fmt::format(
        "the navigation policy takes {} task inputs; the evaluation environment gives {} "
        "(memory {})",
        net->spec().task_dims, env_config.task_dims(), to_string(env_config.memory)));
  }
  std::vector<float> task(static_cast<size_t>(env_config.task_dims()));
  std::vector<float> logits;
  uint64_t steps = 0;
  uint64_t collisions = 0;
  NavUnstick guard(unstick);
  int done = 0;
  for (int k = 0; k < episodes; ++k, ++done) {
    if (stop && stop()) break;
    sim::GeneratorOptions opt;
    opt.seed = first_seed + static_cast<uint64_t>(k);
    opt.dynamic = dynamic;
    const sim::Scene scene = sim::generate_scene(opt);
    // an episode's draws (the world's noise, the sampled actions) come from its scene seed
    // alone, not from how long the episodes before it ran: a scene plays out the same in any
    // run that holds it, and two policies or settings differ only where they act differently
    env.reset(scene, opt.seed * 0x9e3779b97f4a7c15ULL + 0x5eedULL);
    rng.seed(opt.seed * 31 + 7);
    guard.reset();
    std::vector<Eigen::Vector2d> walked{env.pose().head<2>()};
    std::deque<Eigen::Vector2d> recent;  // the last 150 positions
    int episode_collisions = 0;
    for (;;) {
      int a = 0;
      if (net) {
        env.observe(depth.data(), task.data());
        net->forward(depth.data(), task.data(), 1, &logits, nullptr);
        if (temperature > 0.0) {
          for (float& l : logits) l = static_cast<float>(l / temperature);
          a = sample(logits.data(), actions.size(), rng, nullptr);
        } else {
          a = argmax(logits.data(), actions.size());
        }
        a = guard.choose(env.pose().head<2>(), a, actions);
      } else {
        // the planner that knows only the camera's map needs this decision's frame in it
        if (env_config.teacher == NavTeacher::kSeen) env.observe(depth.data(), task.data());
        a = env.expert(actions);
      }
      const NavStep s = env.step(a, actions);
      collisions += static_cast<uint64_t>(s.collisions);
      episode_collisions += s.collisions;
      recent.push_back(env.pose().head<2>());
      if (on_episode) walked.push_back(recent.back());
      if (recent.size() > 150) recent.pop_front();
      if (s.done) {
        ev.success += s.success ? 1.0 : 0.0;
        ev.stalled_episodes += guard.stalls() > 0 ? 1.0 : 0.0;
        ev.overridden_decisions += guard.overridden();
        bool stuck = false;
        if (s.success) {
          ev.mean_geodesic_success_m += env.geodesic_start_m();
        } else {
          ev.mean_geodesic_failure_m += env.geodesic_start_m();
          stuck = (recent.back() - recent.front()).norm() < 0.5;
          (stuck ? ev.timeout_stuck : ev.timeout_moving) += 1.0;
        }
        if (on_episode) {
          NavEpisodeTrace trace;
          trace.scene = &scene;
          trace.path = std::move(walked);
          trace.goal_m = env.goal_m();
          trace.success = s.success;
          trace.stuck = stuck;
          trace.steps = env.steps();
          trace.collisions = episode_collisions;
          trace.spl = spl(s.success, env.geodesic_start_m(), env.path_length_m());
          trace.geodesic_m = env.geodesic_start_m();
          on_episode(trace);
        }
        ev.spl += spl(s.success, env.geodesic_start_m(), env.path_length_m());
        steps += static_cast<uint64_t>(env.steps());
        break;
      }
    }
  }
  ev.episodes = done;
  if (done > 0) {
    ev.spl /= done;
    ev.mean_steps = static_cast<double>(steps) / done;
    ev.collisions_per_step = steps ? static_cast<double>(collisions) / steps : 0.0;
    ev.stalled_episodes /= done;
    ev.overridden_decisions = steps ? ev.overridden_decisions / static_cast<double>(steps) : 0.0;
    const double wins = ev.success;
    const double losses = done - wins;
    if (wins > 0) ev.mean_geodesic_success_m /= wins;
    if (losses > 0) ev.mean_geodesic_failure_m /= losses;
    ev.success /= done;
    ev.timeout_stuck /= done;
    ev.timeout_moving /= done;
  }
  return ev;
}

std::string train_nav(const NavTrainConfig& c, const std::string& out_dir_s,
                      const std::string& command_line, const TrainProgress& progress,
                      const std::function<void(const NavLogRow&)>& on_row,
                      const NavEnvFactory& make_env, const std::function<bool()>& stop,
                      const std::function<void(const std::string&)>& notice) {
  auto check_stop = [&](const char* where, int index) {
    if (stop && stop()) {
      throw NavTrainingStopped(fmt::format("stopped in {} {}", where, index));
    }
  };
  const fs::path out_dir(out_dir_s);
  fs::create_directories(out_dir);
  const fs::path latest = out_dir / "nav_latest.pt";
  const fs::path log_file = out_dir / "nav_log.csv";
  set_torch_threads(c.threads);
  const NavActionGrid actions;
  const int side = c.env.depth_size;
  const size_t px = static_cast<size_t>(side) * side;
  const int task_dims = c.env.task_dims();
  const auto td = static_cast<size_t>(task_dims);

  NavNetSpec spec;
  spec.depth_size = side;
  spec.task_dims = task_dims;
  spec.actions = actions.size();
  std::unique_ptr<NavNet> net;
  int bc_done = 0;
  int ppo_done = 0;
  uint64_t env_steps = 0;
  double elapsed_before = 0.0;
  std::string evaluation_due;  // "PHASE ITERATION": a validation the stopped run had not done
  std::vector<std::pair<std::string, std::string>> recipe{
      {"teacher", to_string(c.env.teacher)},
      {"dynamic_share", fmt::format("{}", c.env.dynamic_share)},
      {"imitation", fmt::format("{}", c.ppo.imitation_coef)},
      {"seed", std::to_string(c.seed)}};
  // recorded only when not the default, so the checkpoints of runs without them stay as they
  // were; a folder without one ran the default
  const std::vector<std::array<std::string, 3>> optional_recipe{
      {"box_margin_m", fmt::format("{}", c.env.box_margin_m), "0"},
      {"robot", c.robot, "abstract"},
      {"collision_weight", fmt::format("{}", c.env.reward.collision_weight),
       fmt::format("{}", NavRewardConfig{}.collision_weight)},
      {"crash_reward", fmt::format("{}", c.env.reward.crash_reward),
       fmt::format("{}", NavRewardConfig{}.crash_reward)}};
  for (const auto& [key, value, otherwise] : optional_recipe) {
    if (value != otherwise) recipe.emplace_back(key, value);
  }
  CheckpointMeta init_meta;  // the starting checkpoint's, when a fresh run has init_path
  if (fs::exists(latest)) {
    net = std::make_unique<NavNet>(NavNet::load(latest.string()));
    const CheckpointMeta& m = net->meta();
    if (m.profile != c.profile || m.input_width != side || net->spec().task_dims != task_dims) {
      throw std::runtime_error(fmt::format(
          "{}: holds a '{}' run at {} px with {} task inputs; this is a '{}' run at {} px with "
          "{}: use another --out folder",
          latest.string(), m.profile, m.input_width, net->spec().task_dims, c.profile, side,
          task_dims));
    }
    const auto init_it = m.extra.find("init_from");
    const std::string was_init = init_it == m.extra.end() ? "" : init_it->second;
    if (was_init != c.init_path) {
      throw std::runtime_error(fmt::format(
          "{}: holds a run started from {}; this one starts from {}: use another --out folder",
          latest.string(), was_init.empty() ? "DAgger" : was_init,
          c.init_path.empty() ? "DAgger" : c.init_path));
    }
    // the rest of the recipe (recorded since 2026-12-24): one checkpoint, one recipe
    for (const auto& [key, value] : recipe) {
      const auto it = m.extra.find(key);
      if (it != m.extra.end() && it->second != value) {
        throw std::runtime_error(fmt::format(
            "{}: holds a run with {} {}; this one has {}: use another --out folder or the same "
            "setting",
            latest.string(), key, it->second, value));
      }
    }
    for (const auto& [key, value, otherwise] : optional_recipe) {
      const auto it = m.extra.find(key);
      const std::string was = it == m.extra.end() ? otherwise : it->second;
      if (was != value) {
        throw std::runtime_error(fmt::format(
            "{}: holds a run with {} {}; this one has {}: use another --out folder or the same "
            "setting",
            latest.string(), key, was, value));
      }
    }
    bc_done = static_cast<int>(extra_u64(m, "bc_rounds_done"));
    ppo_done = static_cast<int>(extra_u64(m, "ppo_iterations_done"));
    env_steps = m.trained_samples;
    elapsed_before = static_cast<double>(extra_u64(m, "elapsed_s"));
    const auto due = m.extra.find("evaluation_due");
    if (due != m.extra.end()) evaluation_due = due->second;
    if (c.init_path.empty() && ppo_done == 0 && bc_done < c.bc_rounds) {
      // DAgger fits the data of every round so far, and that aggregate lives only in memory:
      // going on would fit the rounds after the stop alone, so the cloning starts over
      if (notice) {
        notice(fmt::format(
            "{}: stopped with {} of {} DAgger rounds done; the rounds' aggregated data is not "
            "kept, so the cloning starts over (the log so far is kept as {}.interrupted)",
            latest.string(), bc_done, c.bc_rounds, log_file.filename().string()));
      }
      net.reset();
      bc_done = ppo_done = 0;
      env_steps = 0;
      elapsed_before = 0.0;
      evaluation_due.clear();
      std::error_code ec;
      fs::rename(log_file, log_file.string() + ".interrupted", ec);
    }
  }
  if (!net && !c.init_path.empty()) {
    net = std::make_unique<NavNet>(NavNet::load(c.init_path));
    const NavNetSpec& have = net->spec();
    if (have.depth_size != side || have.task_dims != task_dims || have.actions != spec.actions) {
      throw CheckpointError(fmt::format(
          "{}: a net for {} px depth, {} task inputs and {} actions; this run needs {} px, {} "
          "and {} (--profile and --memory must match the checkpoint's)",
          c.init_path, have.depth_size, have.task_dims, have.actions, side, task_dims,
          spec.actions));
    }
    init_meta = net->meta();
    bc_done = c.bc_rounds;  // the checkpoint replaces the cloning
  } else if (!net) {
    net = std::make_unique<NavNet>(spec, c.seed);
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] {
    return elapsed_before +
           std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  CheckpointMeta meta;
  meta.profile = c.profile;
  meta.git_commit = build_git_commit();
  meta.command = command_line;
  meta.label_positions = actions.labels();
  meta.input_offset = 0.0;
  meta.input_scale = 1.0 / kDepthFarM;
  if (!c.init_path.empty()) {
    meta.extra["init_from"] = c.init_path;
    if (init_meta.command.empty()) {  // resumed: what the first part recorded of its start
      init_meta.git_commit = net->meta().extra.at("init_git_commit");
      init_meta.command = net->meta().extra.at("init_command");
    }
    meta.extra["init_git_commit"] = init_meta.git_commit;
    meta.extra["init_command"] = init_meta.command;
  }
  auto checkpoint = [&](const fs::path& path, bool with_optimizer = true) {
    meta.created_utc = utc_now();
    meta.trained_samples = env_steps;
    meta.updates = static_cast<uint64_t>(bc_done + ppo_done);
    meta.extra["bc_rounds_done"] = std::to_string(bc_done);
    meta.extra["ppo_iterations_done"] = std::to_string(ppo_done);
    meta.extra["elapsed_s"] = std::to_string(static_cast<uint64_t>(elapsed()));
    for (const auto& [key, value] : recipe) meta.extra[key] = value;
    meta.extra["task_observation"] =
        c.env.memory == NavMemoryKind::kPlan
            ? "goal_x_body/5, goal_y_body/5, v_forward/0.3, memory (NavMemory), map (NavLocalMap), "
              "plan (NavLocalMap::write_plan)"
        : c.env.memory == NavMemoryKind::kMap
            ? "goal_x_body/5, goal_y_body/5, v_forward/0.3, memory (NavMemory), map (NavLocalMap)"
        : c.env.memory == NavMemoryKind::kPoses
            ? "goal_x_body/5, goal_y_body/5, v_forward/0.3, memory (NavMemory)"
            : "goal_x_body/5, goal_y_body/5, v_forward/0.3";
    net->save(path.string(), meta, with_optimizer);
  };
  auto emit = [&](NavLogRow row) {
    row.elapsed_s = elapsed();
    append_csv(log_file, row);
    if (on_row) on_row(row);
  };
  const fs::path best_path = out_dir / "nav_best.pt";
  double best_success = -1.0;
  if (fs::exists(best_path)) {
    const CheckpointMeta bm = NavNet::load(best_path.string()).meta();
    const auto it = bm.extra.find("validation_success");
    if (it != bm.extra.end()) best_success = std::stod(it->second);
  }
  auto evaluate = [&](const std::string& phase, int iteration) {
    // sampled actions: how the policy is deployed (the most likely action alone can loop
    // forever in front of an obstacle it cannot see past)
    const NavEvaluation ev =
        evaluate_nav(net.get(), actions, c.env, c.eval_episodes, kNavValidationSeed, 1.0);
    NavLogRow row;
    row.phase = phase;
    row.iteration = iteration;
    row.env_steps = env_steps;
    row.episodes = ev.episodes;
    row.success = ev.success;
    row.spl = ev.spl;
    row.collisions_per_step = ev.collisions_per_step;
    emit(row);
    meta.extra["eval_" + phase + "_success"] = fmt::format("{:.3f}", ev.success);
    meta.extra["eval_" + phase + "_spl"] = fmt::format("{:.3f}", ev.spl);
    if (c.keep_validated) {
      checkpoint(out_dir / fmt::format("nav_{}_{}.pt", phase, iteration), false);
    }
    if (ev.success > best_success) {
      best_success = ev.success;
      meta.extra["validation_success"] = fmt::format("{:.4f}", ev.success);
      meta.extra["validation_spl"] = fmt::format("{:.4f}", ev.spl);
      meta.extra["validation_episodes"] = std::to_string(ev.episodes);
      meta.extra["best_from"] = fmt::format("{} {}", phase, iteration);
      checkpoint(best_path);
    }
  };

  // a validation is due once a round or iteration is done: the resume point names it first,
  // so a run stopped during the validation does it on resuming, before it trains on
  auto evaluate_due = [&](const std::string& phase, int iteration) {
    meta.extra["evaluation_due"] = fmt::format("{} {}", phase, iteration);
    checkpoint(latest);
    meta.extra.erase("evaluation_due");
    evaluate(phase, iteration);
    checkpoint(latest);
  };
  if (!evaluation_due.empty()) {
    std::istringstream due(evaluation_due);
    std::string phase;
    int iteration = 0;
    if (!(due >> phase >> iteration)) {
      throw std::runtime_error(fmt::format("{}: evaluation_due '{}' is not 'PHASE ITERATION'",
                                           latest.string(), evaluation_due));
    }
    evaluate_due(phase, iteration);
  }
  if (!c.init_path.empty() && ppo_done == 0 && best_success < 0.0) {
    // the starting policy on this run's validation scenes: PPO must beat it to replace it
    evaluate("eval-init", 0);
    checkpoint(latest);
  }
  if (bc_done == 0 && ppo_done == 0) {
    // the planner's own score on the validation scenes: the reference the policy is cloned from
    const NavEvaluation ev =
        evaluate_nav(nullptr, actions, c.env, c.eval_episodes, kNavValidationSeed);
    NavLogRow row;
    row.phase = "eval-planner";
    row.episodes = ev.episodes;
    row.success = ev.success;
    row.spl = ev.spl;
    row.collisions_per_step = ev.collisions_per_step;
    emit(row);
    meta.extra["eval_planner_success"] = fmt::format("{:.3f}", ev.success);
  }

  std::vector<std::unique_ptr<NavEnvironment>> envs;
  for (int e = 0; e < c.envs; ++e) {
    const uint64_t env_seed =
        c.seed * 1000003ULL + 7919ULL * e + static_cast<uint64_t>(bc_done + ppo_done) * 104729ULL;
    if (make_env) {
      envs.push_back(make_env(e, env_seed));
    } else {
      envs.push_back(std::make_unique<NavEnv>(c.env, env_seed));
    }
    envs.back()->new_episode();
  }
  std::mt19937_64 rng(c.seed + static_cast<uint64_t>(bc_done + ppo_done));
  Batch obs;
  std::vector<float> logits;
  std::vector<float> values;
  const int n_actions = actions.size();

  // ---- behaviour cloning with DAgger ----
  std::vector<float> bc_depth;
  std::vector<float> bc_task;
  std::vector<int64_t> bc_actions;
  std::vector<float> bc_returns;
  while (bc_done < c.bc_rounds) {
    const double beta = c.bc_beta0 * std::pow(c.bc_beta_decay, bc_done);
    const int per_env = std::max(1, c.bc_steps / c.envs);
    std::vector<std::vector<float>> rewards(envs.size());
    std::vector<std::vector<uint8_t>> dones(envs.size());
    std::vector<std::vector<float>> cut(envs.size());  // V(s_T) where the step limit cut
    const size_t first = bc_actions.size();
    NavLogRow row;
    row.phase = "bc";
    row.iteration = bc_done;
    double ret_sum = 0.0;
    int collisions = 0;
    std::vector<double> ep_return(envs.size(), 0.0);
    for (int t = 0; t < per_env; ++t) {
      check_stop("DAgger round", bc_done);
      observe_all(envs, side, task_dims, &obs);
      net->forward(obs.depth.data(), obs.task.data(), c.envs, &logits, nullptr);
      for (size_t e = 0; e < envs.size(); ++e) {
        const int expert = envs[e]->expert(actions);
        const bool use_expert = std::uniform_real_distribution<double>(0, 1)(rng) < beta;
        const int a = use_expert ? expert : sample(&logits[e * n_actions], n_actions, rng, nullptr);
        bc_depth.insert(bc_depth.end(), &obs.depth[e * px], &obs.depth[e * px] + px);
        bc_task.insert(bc_task.end(), &obs.task[e * td], &obs.task[e * td] + td);
        bc_actions.push_back(expert);
        envs[e]->send(a, actions);
      }
      std::vector<size_t> ended;
      std::vector<size_t> timed_out;
      for (size_t e = 0; e < envs.size(); ++e) {
        const NavStep s = envs[e]->receive();
        rewards[e].push_back(s.reward);
        dones[e].push_back(s.done ? 1 : 0);
        cut[e].push_back(std::numeric_limits<float>::quiet_NaN());
        collisions += s.collisions;
        ep_return[e] += s.reward;
        ++env_steps;
        if (s.done) {
          ++row.episodes;
          row.success += s.success ? 1.0 : 0.0;
          ret_sum += ep_return[e];
          ep_return[e] = 0.0;
          ended.push_back(e);
          if (s.timeout && !s.success) timed_out.push_back(e);
        }
      }
      // as in PPO: the value head's targets bootstrap where the step limit cut
      value_cut_states(*net, envs, timed_out, side, task_dims, &cut);
      for (const size_t e : ended) envs[e]->new_episode();
      if (progress)
        progress(fmt::format("bc round {}/{}", bc_done + 1, c.bc_rounds), t + 1, per_env);
    }
    // Monte-Carlo returns of what was executed, for the value head (samples are env-interleaved);
    // an episode cut by the step limit or by the round's end bootstraps from the value the net
    // gives its last state now
    observe_all(envs, side, task_dims, &obs);
    std::vector<float> round_end;
    net->forward(obs.depth.data(), obs.task.data(), c.envs, nullptr, &round_end);
    bc_returns.resize(bc_actions.size());
    for (size_t e = 0; e < envs.size(); ++e) {
      std::vector<float> adv;
      std::vector<float> ret;
      std::vector<float> zeros(rewards[e].size(), 0.0f);
      compute_gae(rewards[e], zeros, dones[e], round_end[e], c.gamma, 1.0, &adv, &ret, &cut[e]);
      for (size_t t = 0; t < ret.size(); ++t) bc_returns[first + t * envs.size() + e] = ret[t];
    }
    for (int epoch = 0; epoch < c.bc_epochs; ++epoch) {
      row.update = net->bc_update(bc_depth, bc_task, bc_actions, bc_returns, c.bc_minibatch,
                                  c.bc_learning_rate, c.seed + 31ULL * bc_done + epoch);
      if (progress)
        progress(fmt::format("bc fit {}/{}", bc_done + 1, c.bc_rounds), epoch + 1, c.bc_epochs);
    }
    row.env_steps = env_steps;
    row.mean_return = row.episodes ? ret_sum / row.episodes : 0.0;
    row.success = row.episodes ? row.success / row.episodes : 0.0;
    row.collisions_per_step = static_cast<double>(collisions) / (per_env * c.envs);
    emit(row);
    ++bc_done;  // the resume point comes after this round
    if (bc_done == c.bc_rounds) {
      evaluate_due("eval-bc", bc_done - 1);
    } else {
      checkpoint(latest);
    }
  }
  bc_depth = {};
  bc_task = {};

  // ---- PPO ----
  std::vector<double> ep_return(envs.size(), 0.0);
  while (ppo_done < c.ppo_iterations) {
    if (c.time_budget_s > 0.0 && elapsed() > c.time_budget_s) break;
    const int T = c.rollout_steps;
    PpoBatch b;
    std::vector<std::vector<float>> rew(envs.size());
    std::vector<std::vector<float>> val(envs.size());
    std::vector<std::vector<uint8_t>> done(envs.size());
    std::vector<std::vector<float>> cut(envs.size());  // V(s_T) where the step limit cut
    std::vector<std::vector<int64_t>> act(envs.size());
    std::vector<std::vector<float>> logp(envs.size());
    std::vector<std::vector<float>> dep(envs.size());
    std::vector<std::vector<float>> tsk(envs.size());
    std::vector<std::vector<int64_t>> expert(envs.size());
    const bool imitate = c.ppo.imitation_coef > 0.0;
    NavLogRow row;
    row.phase = "ppo";
    row.iteration = ppo_done;
    double ret_sum = 0.0;
    int collisions = 0;
    for (int t = 0; t < T; ++t) {
      check_stop("PPO iteration", ppo_done);
      observe_all(envs, side, task_dims, &obs);
      net->forward(obs.depth.data(), obs.task.data(), c.envs, &logits, &values);
      for (size_t e = 0; e < envs.size(); ++e) {
        float lp = 0.0f;
        const int a = sample(&logits[e * n_actions], n_actions, rng, &lp);
        dep[e].insert(dep[e].end(), &obs.depth[e * px], &obs.depth[e * px] + px);
        tsk[e].insert(tsk[e].end(), &obs.task[e * td], &obs.task[e * td] + td);
        if (imitate) expert[e].push_back(envs[e]->expert(actions));
        envs[e]->send(a, actions);
        act[e].push_back(a);
        logp[e].push_back(lp);
        val[e].push_back(values[e]);
      }
      std::vector<size_t> ended;
      std::vector<size_t> timed_out;
      for (size_t e = 0; e < envs.size(); ++e) {
        const NavStep s = envs[e]->receive();
        rew[e].push_back(s.reward);
        done[e].push_back(s.done ? 1 : 0);
        cut[e].push_back(std::numeric_limits<float>::quiet_NaN());
        collisions += s.collisions;
        ep_return[e] += s.reward;
        ++env_steps;
        if (s.done) {
          ++row.episodes;
          row.success += s.success ? 1.0 : 0.0;
          ret_sum += ep_return[e];
          ep_return[e] = 0.0;
          ended.push_back(e);
          if (s.timeout && !s.success) timed_out.push_back(e);
        }
      }
      // the states the step limit cut episodes in, valued before their environments reset
      value_cut_states(*net, envs, timed_out, side, task_dims, &cut);
      for (const size_t e : ended) envs[e]->new_episode();
      if (progress)
        progress(fmt::format("ppo {}/{} rollout", ppo_done + 1, c.ppo_iterations), t + 1, T);
    }
    observe_all(envs, side, task_dims, &obs);
    net->forward(obs.depth.data(), obs.task.data(), c.envs, nullptr, &values);
    for (size_t e = 0; e < envs.size(); ++e) {
      std::vector<float> adv;
      std::vector<float> ret;
      compute_gae(rew[e], val[e], done[e], values[e], c.gamma, c.gae_lambda, &adv, &ret, &cut[e]);
      b.depth.insert(b.depth.end(), dep[e].begin(), dep[e].end());
      b.task.insert(b.task.end(), tsk[e].begin(), tsk[e].end());
      b.actions.insert(b.actions.end(), act[e].begin(), act[e].end());
      b.log_prob.insert(b.log_prob.end(), logp[e].begin(), logp[e].end());
      b.advantages.insert(b.advantages.end(), adv.begin(), adv.end());
      b.returns.insert(b.returns.end(), ret.begin(), ret.end());
      b.old_values.insert(b.old_values.end(), val[e].begin(), val[e].end());
      b.expert_actions.insert(b.expert_actions.end(), expert[e].begin(), expert[e].end());
    }
    b.n = static_cast<int>(b.actions.size());
    if (progress) progress(fmt::format("ppo {}/{} update", ppo_done + 1, c.ppo_iterations), 0, 1);
    row.update = net->ppo_update(b, c.ppo, c.seed + 7ULL * ppo_done);
    row.env_steps = env_steps;
    row.mean_return = row.episodes ? ret_sum / row.episodes : 0.0;
    row.success = row.episodes ? row.success / row.episodes : 0.0;
    row.collisions_per_step = static_cast<double>(collisions) / (static_cast<double>(T) * c.envs);
    emit(row);
    ++ppo_done;  // the resume point comes after this iteration
    if (ppo_done % c.eval_every == 0) {
      evaluate_due("eval-ppo", ppo_done);
    } else {
      checkpoint(latest);
    }
  }
  if (ppo_done % c.eval_every != 0 || ppo_done == 0) evaluate("eval-ppo", ppo_done);
  checkpoint(latest);
  // the shipped policy: the best one on the validation scenes, weights only
  NavNet best = NavNet::load(best_path.string());
  const fs::path final_path = out_dir / "nav_policy.pt";
  CheckpointMeta best_meta = best.meta();
  best_meta.created_utc = utc_now();
  best.save(final_path.string(), best_meta, false);
  return final_path.string();
}

}  // namespace quadnav::perception

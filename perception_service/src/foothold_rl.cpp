#include "quadnav/perception/foothold_rl.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <stdexcept>

#include <fmt/format.h>

#include "quadnav/perception/checkpoint_meta.hpp"
#include "quadnav/perception/nav_training.hpp"

namespace quadnav::perception {
namespace fs = std::filesystem;

const std::vector<double>& rl_foothold_actions() {
  static const std::vector<double> table = [] {
    std::vector<double> t(6, 0.0);  // action 0: no offset
    for (const Eigen::Vector2d& p : foothold_label_positions()) {
      t.insert(t.end(), {p.x(), p.y(), 0.0, p.x(), p.y(), 0.0});
    }
    return t;
  }();
  return table;
}

double foothold_rl_reward(const FootholdStep& step, const FootholdRlReward& w) {
  double r = -std::abs(step.forward_speed_mps - w.target_speed_mps);
  if (step.collided) r -= w.collision_penalty;
  if (step.fell) r -= w.fall_penalty;
  return r;
}

ProprioState rig_proprio_state(const WalkingRig& rig) {
  const controller::ControllerInput in = rig.input();
  ProprioState s;
  for (int leg = 0; leg < controller::kLegs; ++leg) {
    for (int j = 0; j < 3; ++j) {
      s.q_rad[3 * leg + j] = in.q_rad[leg][j];
      s.dq_rad_s[3 * leg + j] = in.dq_rad_s[leg][j];
    }
  }
  s.v_world_mps = in.state.v_world_mps;
  s.world_from_body = in.state.orientation;
  s.body_height_m = in.state.p_world_m.z();  // the rig's floor is at z = 0
  return s;
}

FootholdRlTrainConfig foothold_rl_profile(const std::string& name) {
  FootholdRlTrainConfig c;
  c.profile = name;
  c.net.actions = kRlFootholdActions;
  c.net.proprio_dims = kProprioDims;
  c.ppo.epochs = 4;
  c.ppo.minibatch = 128;
  c.ppo.entropy_coef = 0.01;
  if (name == "paper") {
    c.ppo.learning_rate = 1e-4;  // Table 1's
    c.rollout_steps = 2048;
    c.ppo.minibatch = 256;
    c.total_steps = 300000;
    c.eval_steps = 2000;
  } else if (name == "quick") {
    c.ppo.learning_rate = 3e-4;
    c.rollout_steps = 512;
    c.total_steps = 60000;
    c.eval_steps = 600;
  } else if (name == "test") {
    c.ppo.learning_rate = 3e-4;
    c.ppo.epochs = 1;
    c.ppo.minibatch = 8;
    c.rollout_steps = 16;
    c.total_steps = 32;
    c.eval_steps = 8;
  } else {
    throw std::invalid_argument(
        fmt::format("unknown training profile '{}' (paper, quick, test)", name));
  }
  return c;
}

std::string to_string(RlEvalArm arm) {
  switch (arm) {
    case RlEvalArm::kPolicy:
      return "policy";
    case RlEvalArm::kZero:
      return "zero";
    case RlEvalArm::kRandom:
      return "random";
    case RlEvalArm::kClassifier:
      return "classifier";
    case RlEvalArm::kFixed:
      return "fixed";
    case RlEvalArm::kOracle:
      return "oracle";
  }
  return "unknown";
}

namespace {

// the rig's settings, as Algorithm 1's collector takes them
FootholdTrainConfig collector_config(const FootholdRlTrainConfig& c) {
  FootholdTrainConfig f;
  f.net.input_size = c.net.input_size;
  f.speed_mps = c.reward.target_speed_mps;
  f.path_length_m = c.path_length_m;
  f.path_objects = c.path_objects;
  f.dynamic_share = c.dynamic_share;
  f.loose_objects = c.loose_objects;
  f.episode_timeout_s = c.episode_timeout_s;
  f.scene_seeds = c.scene_seeds;
  return f;
}

FrontOffsets action_offsets(int action) {
  const auto& table = rl_foothold_actions();
  FrontOffsets o{};
  for (int i = 0; i < 6; ++i) o[i] = static_cast<float>(table[static_cast<size_t>(action) * 6 + i]);
  return o;
}

int sample(const std::vector<float>& logits, std::mt19937_64& rng, float* log_prob) {
  const float mx = *std::max_element(logits.begin(), logits.end());
  std::vector<double> p(logits.size());
  double sum = 0.0;
  for (size_t i = 0; i < logits.size(); ++i) sum += p[i] = std::exp(logits[i] - mx);
  const double u = std::uniform_real_distribution<double>(0.0, sum)(rng);
  double acc = 0.0;
  size_t a = 0;
  for (; a + 1 < p.size(); ++a) {
    acc += p[a];
    if (u < acc) break;
  }
  *log_prob = static_cast<float>(std::log(p[a] / sum));
  return static_cast<int>(a);
}

int argmax(const std::vector<float>& v) {
  return static_cast<int>(std::max_element(v.begin(), v.end()) - v.begin());
}

void append_csv(const fs::path& file, const FootholdRlLogRow& r) {
  const bool fresh = !fs::exists(file);
  std::ofstream out(file, std::ios::app);
  if (!out) {
    throw std::runtime_error(fmt::format("{}: cannot append to the training log", file.string()));
  }
  if (fresh) {
    out << "event,iteration,steps,episodes,collision_free,falls_per_step,mean_reward,"
           "mean_speed_mps,entropy,approx_kl,value_loss,clip_fraction,elapsed_s\n";
  }
  out << fmt::format("{},{},{},{},{:.4f},{:.4f},{:.4f},{:.4f},{:.4f},{:.5f},{:.5f},{:.4f},{:.1f}\n",
                     r.event, r.iteration, r.steps, r.episodes, r.collision_free, r.falls_per_step,
                     r.mean_reward, r.mean_speed_mps, r.update.entropy, r.update.approx_kl,
                     r.update.value_loss, r.update.clip_fraction, r.elapsed_s);
}

}  // namespace

FootholdRlEval evaluate_foothold_rl(const FootholdRlTrainConfig& c, const sim::RobotModel& model,
                                    const FootholdRlNet* net, RlEvalArm arm, int steps,
                                    uint64_t seed, const FootholdNet* classifier, int fixed_class,
                                    const FootholdRule& rule, const std::function<bool()>& stop) {
  if (arm == RlEvalArm::kPolicy && net == nullptr) {
    throw std::invalid_argument("evaluate_foothold_rl: the policy arm needs a net");
  }
  const bool uses_classifier =
      arm == RlEvalArm::kClassifier || arm == RlEvalArm::kFixed || arm == RlEvalArm::kOracle;
  if (uses_classifier && (classifier == nullptr || classifier->meta().label_positions.size() !=
                                                       6u * classifier->spec().classes)) {
    throw std::invalid_argument(
        fmt::format("evaluate_foothold_rl: the {} arm needs a classifier with its class table",
                    to_string(arm)));
  }
  if (arm == RlEvalArm::kFixed && (fixed_class < 0 || fixed_class >= classifier->spec().classes)) {
    throw std::invalid_argument(
        fmt::format("evaluate_foothold_rl: fixed class {} is not one of the classifier's 0..{}",
                    fixed_class, classifier->spec().classes - 1));
  }
  const bool nominal = uses_classifier && has_nominal_class(classifier->meta().label_positions);
  const std::vector<double> log_shares =
      uses_classifier && rule.collision_free
          ? foothold_log_shares(classifier->meta().label_positions)
          : std::vector<double>{};
  FootholdCollector env(collector_config(c), model, seed);
  std::mt19937_64 rng(seed ^ 0xe7a1ULL);
  FootholdRlEval ev;
  uint64_t collided = 0;
  uint64_t falls = 0;
  double reward = 0.0;
  double speed = 0.0;
  std::vector<float> logits;
  FrontOffsets previous{};
  uint64_t changed = 0;
  int done = 0;
  for (int k = 0; k < steps; ++k, ++done) {
    if (stop && stop()) break;
    const std::vector<uint8_t>& gray = env.observe();
    FrontOffsets offsets{};  // kZero
    if (arm == RlEvalArm::kPolicy) {
      const auto proprio = proprio_observation(rig_proprio_state(env.rig()));
      net->forward(gray.data(), proprio.data(), 1, &logits, nullptr);
      offsets = action_offsets(argmax(logits));
    } else if (arm == RlEvalArm::kRandom) {
      offsets = action_offsets(static_cast<int>(rng() % kRlFootholdActions));
    } else if (uses_classifier) {
      const auto& table = classifier->meta().label_positions;
      int cls = fixed_class;
      if (arm == RlEvalArm::kClassifier) {
        logits = classifier->logits(gray.data(), 1);
        cls = foothold_class(logits, rule, log_shares, nominal);
      } else if (arm == RlEvalArm::kOracle) {
        cls = std::max(0, counterfactual_label(env.try_classes(table)));
      }
      for (int i = 0; i < 6; ++i) offsets[i] = static_cast<float>(table[cls * 6 + i]);
    }
    if (k > 0 && offsets != previous) ++changed;
    previous = offsets;
    const FootholdStep step = env.act(offsets);
    collided += step.collided ? 1 : 0;
    falls += step.fell ? 1 : 0;
    reward += foothold_rl_reward(step, c.reward);
    speed += step.forward_speed_mps;
  }
  ev.steps = done;
  if (done > 0) {
    ev.collision_free = 1.0 - static_cast<double>(collided) / done;
    ev.falls_per_step = static_cast<double>(falls) / done;
    ev.mean_reward = reward / done;
    ev.mean_speed_mps = speed / done;
    ev.changed_share = static_cast<double>(changed) / done;
  }
  return ev;
}

uint64_t foothold_rl_eval_seed(uint64_t seed) { return seed * 31337ULL + 17; }

std::string train_foothold_rl(const FootholdRlTrainConfig& c, const std::string& out_dir_s,
                              const std::string& robot_urdf, const std::string& command_line,
                              const std::function<void(const std::string&, int, int)>& progress,
                              const std::function<void(const FootholdRlLogRow&)>& on_row,
                              const std::function<bool()>& stop) {
  if (c.rollout_steps < 2 || c.total_steps < 1 || c.eval_steps < 0) {
    throw std::invalid_argument(
        "foothold RL training: rollouts of at least 2 decisions, at least 1 decision in all");
  }
  const fs::path out_dir(out_dir_s);
  fs::create_directories(out_dir);
  const fs::path latest = out_dir / "foothold_rl_latest.pt";
  const fs::path final_path = out_dir / "foothold_rl.pt";
  const fs::path log_file = out_dir / "foothold_rl_log.csv";
  set_torch_threads(c.threads);
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  auto stopped = [&] { return stop && stop(); };

  CheckpointMeta meta;
  meta.profile = c.profile;
  meta.git_commit = build_git_commit();
  meta.command = command_line;
  meta.label_positions = rl_foothold_actions();
  meta.extra["proprio_layout"] = "q_rad[12], 0.1 dq_rad_s[12], 2 v_body_mps[3], 10 (h_m - 0.29)";
  meta.extra["reward"] = fmt::format("-|v - {}| - {} collided - {} fell", c.reward.target_speed_mps,
                                     c.reward.collision_penalty, c.reward.fall_penalty);
  meta.extra["gamma"] = fmt::format("{}", c.gamma);
  meta.extra["gae_lambda"] = fmt::format("{}", c.gae_lambda);

  std::unique_ptr<FootholdRlNet> net;
  uint64_t steps = 0;
  if (fs::exists(latest)) {
    net = std::make_unique<FootholdRlNet>(FootholdRlNet::load(latest.string()));
    if (net->meta().profile != c.profile || net->spec().input_size != c.net.input_size ||
        net->spec().actions != c.net.actions || net->spec().proprio_dims != c.net.proprio_dims) {
      throw std::runtime_error(fmt::format(
          "{}: holds a '{}' run of another shape; this is a '{}' run: use another --out folder",
          latest.string(), net->meta().profile, c.profile));
    }
    steps = net->meta().trained_samples;
    meta.updates = net->meta().updates;
  } else {
    net = std::make_unique<FootholdRlNet>(c.net, c.seed);
  }
  auto save = [&](const fs::path& path, bool with_optimizer) {
    meta.created_utc = utc_now();
    meta.trained_samples = steps;
    net->save(path.string(), meta, with_optimizer);
  };

  const sim::RobotModel model = sim::load_urdf(robot_urdf);
  // a resumed run walks other scenes than the first part did
  FootholdCollector env(collector_config(c), model, c.seed * 7919ULL + steps);
  std::mt19937_64 rng(c.seed * 104729ULL + steps);
  const int side = c.net.input_size;
  const size_t pixels = static_cast<size_t>(side) * side;
  bool interrupted = false;

  // PPO: rollouts of rollout_steps decisions from the one rig, then an update
  while (steps < c.total_steps && !interrupted) {
    if (c.time_budget_s > 0.0 && elapsed() > c.time_budget_s) break;
    FootholdRlBatch b;
    std::vector<float> rewards, values;
    std::vector<uint8_t> dones;
    // a fall ends the task; every other end (the path's end or goal, a timeout, the stuck
    // window) cuts a walk that could go on: it bootstraps from the state it was cut in
    std::vector<float> cut_values;
    uint64_t collided = 0, falls = 0, episodes = 0;
    double speed = 0.0;
    std::vector<float> logits, value;
    for (int k = 0; k < c.rollout_steps; ++k) {
      if (stopped()) {
        interrupted = true;
        break;
      }
      const std::vector<uint8_t>& gray = env.observe();
      const auto proprio = proprio_observation(rig_proprio_state(env.rig()));
      net->forward(gray.data(), proprio.data(), 1, &logits, &value);
      float logp = 0.0f;
      const int action = sample(logits, rng, &logp);
      b.gray.insert(b.gray.end(), gray.begin(), gray.end());
      b.proprio.insert(b.proprio.end(), proprio.begin(), proprio.end());
      const FootholdStep step = env.act(action_offsets(action));
      b.actions.push_back(action);
      b.log_prob.push_back(logp);
      b.old_values.push_back(value[0]);
      values.push_back(value[0]);
      rewards.push_back(static_cast<float>(foothold_rl_reward(step, c.reward)));
      dones.push_back(step.episode_end ? 1 : 0);
      cut_values.push_back(std::numeric_limits<float>::quiet_NaN());
      if (step.episode_end && !step.fell) {
        const std::vector<uint8_t>& end = env.observe_end();
        const auto end_proprio = proprio_observation(rig_proprio_state(env.rig()));
        net->forward(end.data(), end_proprio.data(), 1, nullptr, &value);
        cut_values.back() = value[0];
      }
      collided += step.collided ? 1 : 0;
      falls += step.fell ? 1 : 0;
      episodes += step.episode_end ? 1 : 0;
      speed += step.forward_speed_mps;
      if (progress) progress("rollout", k + 1, c.rollout_steps);
    }
    b.n = static_cast<int>(b.actions.size());
    if (b.n < 2) break;  // interrupted before there was anything to learn from
    if (b.gray.size() != pixels * static_cast<size_t>(b.n)) {
      throw std::runtime_error("foothold RL training: the camera's frames changed size");
    }
    // bootstrap from the state after the rollout unless the episode just ended
    float last_value = 0.0f;
    if (!dones.back()) {
      const std::vector<uint8_t>& gray = env.observe();
      const auto proprio = proprio_observation(rig_proprio_state(env.rig()));
      net->forward(gray.data(), proprio.data(), 1, nullptr, &value);
      last_value = value[0];
    }
    compute_gae(rewards, values, dones, last_value, c.gamma, c.gae_lambda, &b.advantages,
                &b.returns, &cut_values);
    const UpdateStats st = net->ppo_update(b, c.ppo, c.seed + meta.updates);
    steps += static_cast<uint64_t>(b.n);
    ++meta.updates;
    save(latest, true);
    FootholdRlLogRow row;
    row.event = "ppo";
    row.iteration = meta.updates;
    row.steps = steps;
    row.episodes = episodes;
    row.collision_free = 1.0 - static_cast<double>(collided) / b.n;
    row.falls_per_step = static_cast<double>(falls) / b.n;
    double r_sum = 0.0;
    for (float r : rewards) r_sum += r;
    row.mean_reward = r_sum / b.n;
    row.mean_speed_mps = speed / b.n;
    row.update = st;
    row.elapsed_s = elapsed();
    append_csv(log_file, row);
    if (on_row) on_row(row);
  }
  interrupted |= stopped();

  if (interrupted) {
    // the resume point is foothold_rl_latest.pt; the policy so far is usable as it is
    save(final_path, false);
    FootholdRlLogRow row;
    row.event = "stopped";
    row.iteration = meta.updates;
    row.steps = steps;
    row.elapsed_s = elapsed();
    append_csv(log_file, row);
    if (on_row) on_row(row);
    return final_path.string();
  }

  // the learnt policy against no adaptation and random actions, on the same scene draws
  const uint64_t eval_seed = foothold_rl_eval_seed(c.seed);
  for (RlEvalArm arm : {RlEvalArm::kPolicy, RlEvalArm::kZero, RlEvalArm::kRandom}) {
    if (progress) progress("evaluate " + to_string(arm), 0, 1);
    const FootholdRlEval ev =
        evaluate_foothold_rl(c, model, net.get(), arm, c.eval_steps, eval_seed);
    if (progress) progress("evaluate " + to_string(arm), 1, 1);
    FootholdRlLogRow row;
    row.event = "eval-" + to_string(arm);
    row.iteration = meta.updates;
    row.steps = static_cast<uint64_t>(ev.steps);
    row.collision_free = ev.collision_free;
    row.falls_per_step = ev.falls_per_step;
    row.mean_reward = ev.mean_reward;
    row.mean_speed_mps = ev.mean_speed_mps;
    row.elapsed_s = elapsed();
    append_csv(log_file, row);
    if (on_row) on_row(row);
    meta.extra["eval_" + to_string(arm)] = fmt::format(
        "collision-free {:.3f}, falls/step {:.4f}, reward {:.3f}, speed {:.3f} m/s "
        "over {} decisions",
        ev.collision_free, ev.falls_per_step, ev.mean_reward, ev.mean_speed_mps, ev.steps);
  }
  save(final_path, false);
  return final_path.string();
}

}  // namespace quadnav::perception

#include "quadnav/perception/policies.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>

#include <fmt/format.h>

#include "quadnav/perception/checkpoint_meta.hpp"
#include "quadnav/perception/foothold_learning.hpp"

namespace quadnav::perception {
namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

int argmax(const std::vector<float>& v) {
  return static_cast<int>(std::max_element(v.begin(), v.end()) - v.begin());
}

}  // namespace

Eigen::Vector2d goal_in_body(const Eigen::Vector2d& goal_world_m, const Eigen::Vector2d& p_world_m,
                             double yaw_rad) {
  const Eigen::Vector2d rel = goal_world_m - p_world_m;
  return {std::cos(yaw_rad) * rel.x() + std::sin(yaw_rad) * rel.y(),
          -std::sin(yaw_rad) * rel.x() + std::cos(yaw_rad) * rel.y()};
}

NavigationPolicy::NavigationPolicy(const std::string& checkpoint, PolicyNoise noise,
                                   NavActionChoice choice, double temperature,
                                   NavUnstickConfig unstick)
    : net_(NavNet::load(checkpoint)),
      frozen_(net_.frozen()),
      noise_(noise),
      choice_(choice),
      temperature_(temperature),
      unstick_(unstick),
      rng_(noise.seed) {
  if (!(temperature > 0.0) || !std::isfinite(temperature)) {
    throw std::invalid_argument(
        fmt::format("NavigationPolicy: temperature {} is not a finite number > 0", temperature));
  }
  const int dims = net_.spec().task_dims;
  const auto memory = nav_memory_for_task_dims(dims);
  if (!memory) {
    throw CheckpointError(fmt::format("{}: {} task inputs; this build knows {}", checkpoint, dims,
                                      known_nav_task_dims()));
  }
  memory_ = *memory;
  try {
    actions_ = NavActionGrid::from_labels(net_.meta().label_positions);
  } catch (const std::invalid_argument& e) {
    throw CheckpointError(fmt::format("{}: {}", checkpoint, e.what()));
  }
  if (actions_.size() != net_.spec().actions) {
    throw CheckpointError(fmt::format("{}: {} actions in the label table, {} in the net",
                                      checkpoint, actions_.size(), net_.spec().actions));
  }
}

NavDecision NavigationPolicy::decide(const float* depth_m, int width, int height, double fov_y_deg,
                                     double max_range_m, const NavTaskState& state) {
  const int side = net_.spec().depth_size;
  if (width != height || width < side || width % side != 0) {
    throw InputError(
        fmt::format("depth frame is {}x{}; the navigation policy takes square frames "
                    "of {} px or a multiple of it",
                    width, height, side));
  }
  const size_t n = static_cast<size_t>(width) * height;
  frame_.assign(depth_m, depth_m + n);
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(frame_[i]) || frame_[i] < 0.0f) {
      throw InputError(fmt::format("depth frame pixel {} is {}: not a finite depth", i, frame_[i]));
    }
  }
  if (!(fov_y_deg > 1.0 && fov_y_deg < 179.0) || !(max_range_m > 0.0)) {
    throw InputError(
        fmt::format("depth frame: field of view {} degrees and range {} m; need (1, 179) and > 0",
                    fov_y_deg, max_range_m));
  }
  if (!state.goal_world_m.allFinite() || !state.pose.allFinite() ||
      !std::isfinite(state.v_forward_mps)) {
    throw InputError("goal, pose or speed is not finite");
  }
  if (noise_.input > 0.0) {
    std::normal_distribution<float> g(0.0f, static_cast<float>(noise_.input));
    for (float& d : frame_) d *= 1.0f + g(rng_);
  }
  input_.resize(static_cast<size_t>(side) * side);
  depth_observation(frame_.data(), width, side, input_.data());
  const bool remembers = memory_ != NavMemoryKind::kNone;
  const bool jumped = (state.pose.head<2>() - last_pose_.head<2>()).norm() > 1.0;
  if (remembers && (state.episode_id != episode_id_ || (recall_.decisions() > 0 && jumped))) {
    recall_.reset();
  }
  if (state.episode_id != episode_id_ || (decided_ && jumped)) unstick_.reset();
  decided_ = true;
  episode_id_ = state.episode_id;
  const Eigen::Vector2d goal_body =
      goal_in_body(state.goal_world_m, state.pose.head<2>(), state.pose.z());
  std::array<float, kNavMaxTaskDims> task{};
  const auto t3 = task_observation(goal_body, state.v_forward_mps);
  std::copy(t3.begin(), t3.end(), task.begin());
  if (nav_memory_draws_map(memory_)) {
    recall_.see(state.pose, frame_.data(), width, height, fov_y_deg, max_range_m);
  }
  recall_.write_task(memory_, state.pose, state.goal_world_m, task.data() + kNavTaskDims);
  const auto t0 = std::chrono::steady_clock::now();
  frozen_.forward(input_.data(), task.data(), &logits_, nullptr);
  const std::vector<float>& logits = logits_;
  NavDecision d;
  d.inference_ms = ms_since(t0);
  if (choice_ == NavActionChoice::kSample) {
    // softmax over the logits / temperature, then one draw
    const float top = *std::max_element(logits.begin(), logits.end());
    std::vector<double> p(logits.size());
    for (size_t i = 0; i < p.size(); ++i) {
      p[i] = std::exp(static_cast<double>(logits[i] - top) / temperature_);
    }
    d.action = std::discrete_distribution<int>(p.begin(), p.end())(rng_);
  } else {
    d.action = argmax(logits);
  }
  d.action = unstick_.choose(state.pose.head<2>(), d.action, actions_);
  d.v_forward_mps = actions_.v_mps(d.action);
  d.yaw_rate_rad_s = actions_.yaw_rad_s(d.action);
  // memory holds the command executed (the net's, or what NavUnstick made of it), before the
  // output noise: as in training
  if (remembers) recall_.record(state.pose, d.v_forward_mps, d.yaw_rate_rad_s);
  last_pose_ = state.pose;
  if (noise_.output > 0.0) {
    std::normal_distribution<double> g(0.0, noise_.output);
    d.v_forward_mps =
        std::clamp(d.v_forward_mps + g(rng_) * kMaxNavSpeedMps, -kMaxNavSpeedMps, kMaxNavSpeedMps);
    d.yaw_rate_rad_s = std::clamp(d.yaw_rate_rad_s + g(rng_) * kMaxNavYawRateRadS,
                                  -kMaxNavYawRateRadS, kMaxNavYawRateRadS);
  }
  return d;
}

FootholdPolicy::FootholdPolicy(const std::string& checkpoint, PolicyNoise noise, FootholdRule rule)
    : net_(FootholdNet::load(checkpoint)),
      frozen_(net_.frozen()),
      rule_(rule),
      noise_(noise),
      rng_(noise.seed ^ 0xf007ULL) {
  const auto& table = net_.meta().label_positions;
  if (table.size() != 6u * static_cast<size_t>(net_.spec().classes)) {
    throw CheckpointError(fmt::format("{}: its class table holds {} values; {} classes need {}",
                                      checkpoint, table.size(), net_.spec().classes,
                                      6 * net_.spec().classes));
  }
  nominal_ = has_nominal_class(table);
  if (rule_.checkpoint_margin) {
    rule_.nominal_margin = checkpoint_nominal_margin(net_.meta(), checkpoint);
    rule_.checkpoint_margin = false;
  }
  if (rule_.collision_free) {
    try {
      log_shares_ = foothold_log_shares(table);
    } catch (const std::invalid_argument& e) {
      throw CheckpointError(fmt::format("{}: {}", checkpoint, e.what()));
    }
  }
}

double checkpoint_nominal_margin(const CheckpointMeta& meta, const std::string& path) {
  const auto it = meta.extra.find("nominal_margin");
  if (it == meta.extra.end()) return kDefaultNominalMarginNats;
  char* end = nullptr;
  const double m = std::strtod(it->second.c_str(), &end);
  if (it->second.empty() || end == nullptr || *end != '\0' || !(m >= 0.0 && m <= 50.0)) {
    throw CheckpointError(fmt::format(
        "{}: its nominal_margin '{}' is not a number of nats in [0, 50]", path, it->second));
  }
  return m;
}

bool has_nominal_class(const std::vector<double>& classes) {
  return classes.size() >= 6 &&
         std::all_of(classes.begin(), classes.begin() + 6, [](double v) { return v == 0.0; });
}

std::vector<double> foothold_log_shares(const std::vector<double>& classes) {
  std::vector<double> out;
  for (const double q : exploration_shares(classes)) {
    if (q <= 0.0) {
      throw std::invalid_argument(fmt::format(
          "class {} gets no share of the exploration draw, so foothold_rule: collision_free "
          "cannot weigh it; use foothold_rule: most_likely",
          out.size()));
    }
    out.push_back(std::log(q));
  }
  return out;
}

int foothold_class(std::vector<float>& logits, const FootholdRule& rule,
                   const std::vector<double>& log_shares, bool nominal) {
  if (rule.collision_free) {
    if (log_shares.size() != logits.size()) {
      throw std::invalid_argument(fmt::format("foothold_class: {} log shares for {} classes",
                                              log_shares.size(), logits.size()));
    }
    for (size_t c = 0; c < logits.size(); ++c) {
      logits[c] = static_cast<float>(logits[c] - log_shares[c]);
    }
  }
  int label = argmax(logits);
  if (nominal && label != 0 &&
      logits[static_cast<size_t>(label)] - logits[0] <= rule.nominal_margin) {
    label = 0;
  }
  return label;
}

FootholdDecision FootholdPolicy::decide(const uint8_t* gray, int width, int height) {
  const int side = net_.spec().input_size;
  if (width != side || height != side) {
    throw InputError(fmt::format("gray frame is {}x{}; the foothold policy takes {}x{}", width,
                                 height, side, side));
  }
  input_.assign(gray, gray + static_cast<size_t>(side) * side);
  if (noise_.input > 0.0) {
    std::normal_distribution<double> g(0.0, noise_.input * 255.0);
    for (uint8_t& p : input_) p = static_cast<uint8_t>(std::clamp(p + g(rng_), 0.0, 255.0));
  }
  const auto t0 = std::chrono::steady_clock::now();
  frozen_.forward(input_.data(), &logits_);
  FootholdDecision d;
  d.inference_ms = ms_since(t0);
  d.label = foothold_class(logits_, rule_, log_shares_, nominal_);
  const auto& table = net_.meta().label_positions;
  for (int i = 0; i < 6; ++i) d.offsets[i] = static_cast<float>(table[d.label * 6 + i]);
  if (noise_.output > 0.0) {
    std::normal_distribution<double> g(0.0, noise_.output * 0.1);
    for (int i = 0; i < 6; ++i) {
      if (i % 3 != 2) d.offsets[i] = static_cast<float>(d.offsets[i] + g(rng_));
    }
  }
  return d;
}

std::array<float, kProprioDims> proprio_observation(const ProprioState& s) {
  constexpr double kNominalHeightM = 0.29;  // ControllerConfig::body_height_m
  std::array<float, kProprioDims> out{};
  for (int j = 0; j < 12; ++j) {
    if (!std::isfinite(s.q_rad[j]) || std::abs(s.q_rad[j]) > 3.5) {
      throw InputError(
          fmt::format("joint {} angle {} rad: not finite or beyond 3.5 rad", j, s.q_rad[j]));
    }
    if (!std::isfinite(s.dq_rad_s[j]) || std::abs(s.dq_rad_s[j]) > 60.0) {
      throw InputError(fmt::format("joint {} velocity {} rad/s: not finite or beyond 60 rad/s", j,
                                   s.dq_rad_s[j]));
    }
    out[j] = static_cast<float>(s.q_rad[j]);
    out[12 + j] = static_cast<float>(0.1 * s.dq_rad_s[j]);
  }
  const double qn = s.world_from_body.coeffs().norm();
  if (!std::isfinite(qn) || std::abs(qn - 1.0) > 0.1) {
    throw InputError(fmt::format("trunk orientation quaternion of norm {}: not a rotation", qn));
  }
  if (!s.v_world_mps.allFinite() || s.v_world_mps.norm() > 3.0) {
    throw InputError(fmt::format("trunk velocity ({}, {}, {}) m/s: not finite or beyond 3 m/s",
                                 s.v_world_mps.x(), s.v_world_mps.y(), s.v_world_mps.z()));
  }
  if (!std::isfinite(s.body_height_m) || s.body_height_m < 0.0 || s.body_height_m > 1.0) {
    throw InputError(
        fmt::format("body height {} m: not finite or outside 0..1 m", s.body_height_m));
  }
  const Eigen::Vector3d v_body = s.world_from_body.normalized().conjugate() * s.v_world_mps;
  for (int i = 0; i < 3; ++i) out[24 + i] = static_cast<float>(2.0 * v_body[i]);
  out[27] = static_cast<float>(10.0 * (s.body_height_m - kNominalHeightM));
  return out;
}

RlFootholdPolicy::RlFootholdPolicy(const std::string& checkpoint, PolicyNoise noise)
    : net_(FootholdRlNet::load(checkpoint)),
      frozen_(net_.frozen()),
      noise_(noise),
      rng_(noise.seed ^ 0x71ULL) {
  require_meta(net_.meta(), checkpoint, "foothold_rl");
  if (net_.spec().proprio_dims != kProprioDims) {
    throw CheckpointError(
        fmt::format("{}: extra.proprio_dims is {}, but this build's proprioceptive vector has {}",
                    checkpoint, net_.spec().proprio_dims, kProprioDims));
  }
}

FootholdDecision RlFootholdPolicy::decide(const uint8_t* gray, int width, int height,
                                          const ProprioState& state) {
  const int side = net_.spec().input_size;
  if (width != side || height != side) {
    throw InputError(fmt::format("gray frame is {}x{}; the RL foothold policy takes {}x{}", width,
                                 height, side, side));
  }
  const auto proprio = proprio_observation(state);
  input_.assign(gray, gray + static_cast<size_t>(side) * side);
  if (noise_.input > 0.0) {
    std::normal_distribution<double> g(0.0, noise_.input * 255.0);
    for (uint8_t& p : input_) p = static_cast<uint8_t>(std::clamp(p + g(rng_), 0.0, 255.0));
  }
  const auto t0 = std::chrono::steady_clock::now();
  frozen_.forward(input_.data(), proprio.data(), &logits_, nullptr);
  FootholdDecision d;
  d.inference_ms = ms_since(t0);
  d.label = argmax(logits_);
  const auto& table = net_.meta().label_positions;
  for (int i = 0; i < 6; ++i) d.offsets[i] = static_cast<float>(table[d.label * 6 + i]);
  if (noise_.output > 0.0) {
    std::normal_distribution<double> g(0.0, noise_.output * 0.1);
    for (int i = 0; i < 6; ++i) {
      if (i % 3 != 2) d.offsets[i] = static_cast<float>(d.offsets[i] + g(rng_));
    }
  }
  return d;
}

// each policy's draws from its own stream of the episode's seed (the constants keep the three
// streams apart, as the per-process seeds 1, 2 and 3 did)
void NavigationPolicy::reseed(uint64_t episode_seed) { rng_.seed(episode_seed * 3 + 1); }
void FootholdPolicy::reseed(uint64_t episode_seed) {
  rng_.seed((episode_seed * 3 + 2) ^ 0xf007ULL);
}
void RlFootholdPolicy::reseed(uint64_t episode_seed) {
  rng_.seed((episode_seed * 3 + 3) ^ 0x71ULL);
}

std::string perception_role(bool nav, bool foothold, const std::string& foothold_mode,
                            const std::string& nav_unstick) {
  return std::string("nav:") + (nav ? "on unstick:" + nav_unstick : std::string("off")) +
         " foothold:" + (foothold ? foothold_mode : "off");
}

}  // namespace quadnav::perception

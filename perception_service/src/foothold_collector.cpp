// The foothold labels and class tables, the training profiles, and the walking rig's collector
// (Algorithm 1, lines 3-9): episodes on straight paths or indoor scenes, the step to the next
// front-foot lift-off, and the counterfactual copies of a step.
// No net here: the helper process `foothold_rig` (foothold_rig_main.cpp) runs this without
// libtorch.
#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstring>
#include <stdexcept>

#include <fmt/format.h>

#include "quadnav/perception/foothold_learning.hpp"
#include "quadnav/perception/nav_env.hpp"
#include "quadnav/sim/scene_generator.hpp"

namespace quadnav::perception {
using controller::kFL;
using controller::kFR;
using controller::kHL;
using controller::kHR;

// ---- labels ---------------------------------------------------------------------------------

const std::array<Eigen::Vector2d, 8>& foothold_label_positions() {
  static const std::array<Eigen::Vector2d, 8> positions = [] {
    std::array<Eigen::Vector2d, 8> p;
    int k = 0;
    for (double y : {-0.05, 0.05}) {
      for (double x : {-0.075, -0.025, 0.025, 0.075}) p[k++] = Eigen::Vector2d(x, y);
    }
    return p;
  }();
  return positions;
}

int nearest_label(const Eigen::Vector2d& a) {
  const auto& p = foothold_label_positions();
  int best = 0;
  for (int i = 1; i < 8; ++i) {
    if ((p[i] - a).squaredNorm() < (p[best] - a).squaredNorm() - 1e-15) best = i;
  }
  return best;
}

int label_pair(const float* o) {
  return nearest_label(Eigen::Vector2d(o[0], o[1])) * 8 +
         nearest_label(Eigen::Vector2d(o[3], o[4]));
}

std::vector<double> choose_classes(const std::vector<records::FootholdSample>& samples, int k) {
  std::map<int, int> counts;
  for (const auto& s : samples) {
    if (s.offset_m_size() != 6) continue;
    ++counts[label_pair(s.offset_m().data())];
  }
  if (static_cast<int>(counts.size()) < k) {
    throw std::invalid_argument(fmt::format(
        "choose_classes: only {} distinct label pairs among {} samples, {} classes wanted",
        counts.size(), samples.size(), k));
  }
  std::vector<std::pair<int, int>> order(counts.begin(), counts.end());
  std::stable_sort(order.begin(), order.end(),
                   [](const auto& a, const auto& b) { return a.second > b.second; });
  std::vector<double> classes;
  const auto& p = foothold_label_positions();
  for (int i = 0; i < k; ++i) {
    const int pair = order[static_cast<size_t>(i)].first;
    const Eigen::Vector2d& r = p[pair / 8];
    const Eigen::Vector2d& l = p[pair % 8];
    classes.insert(classes.end(), {r.x(), r.y(), 0.0, l.x(), l.y(), 0.0});
  }
  return classes;
}

int nearest_class(const std::vector<double>& classes, const float* o) {
  int best = 0;
  double best_d = std::numeric_limits<double>::infinity();
  for (size_t c = 0; c * 6 + 5 < classes.size(); ++c) {
    const double* q = &classes[c * 6];
    const double d = std::pow(q[0] - o[0], 2) + std::pow(q[1] - o[1], 2) +
                     std::pow(q[3] - o[3], 2) + std::pow(q[4] - o[4], 2);
    if (d < best_d - 1e-15) {
      best_d = d;
      best = static_cast<int>(c);
    }
  }
  return best;
}

std::vector<double> exploration_shares(const std::vector<double>& classes, int grid) {
  const size_t k = classes.size() / 6;
  if (k == 0 || classes.size() != 6 * k || grid < 2) {
    throw std::invalid_argument(fmt::format(
        "exploration_shares: a class table of 6 values a class and a grid of at least 2 (got {} "
        "values, grid {})",
        classes.size(), grid));
  }
  // the grid's cell centres over [-0.1, 0.1]^2, each pulled in to the 0.1 m disc as the
  // collector's draw is: every point stands for the same share of the draw
  std::vector<Eigen::Vector2f> foot;
  for (int i = 0; i < grid; ++i) {
    for (int j = 0; j < grid; ++j) {
      Eigen::Vector2f a(-0.1f + 0.2f * (static_cast<float>(i) + 0.5f) / static_cast<float>(grid),
                        -0.1f + 0.2f * (static_cast<float>(j) + 0.5f) / static_cast<float>(grid));
      if (a.norm() > 0.1f) a *= 0.1f / a.norm();
      foot.push_back(a);
    }
  }
  std::vector<double> counts(k, 0.0);
  float o[6] = {0, 0, 0, 0, 0, 0};
  for (const Eigen::Vector2f& fr : foot) {
    o[0] = fr.x();
    o[1] = fr.y();
    for (const Eigen::Vector2f& fl : foot) {
      o[3] = fl.x();
      o[4] = fl.y();
      counts[static_cast<size_t>(nearest_class(classes, o))] += 1.0;
    }
  }
  const double total = static_cast<double>(foot.size()) * static_cast<double>(foot.size());
  for (double& c : counts) c /= total;
  return counts;
}

std::optional<records::FootholdSample> annotate(const FootholdStep& step, uint64_t scene_seed,
                                                uint64_t episode, uint64_t step_index) {
  if (step.collided || step.fell || step.gray.empty()) return std::nullopt;
  records::FootholdSample s;
  const int side = static_cast<int>(std::lround(std::sqrt(static_cast<double>(step.gray.size()))));
  s.set_width(static_cast<uint32_t>(side));
  s.set_height(static_cast<uint32_t>(side));
  s.set_gray(step.gray.data(), step.gray.size());
  for (float v : step.offsets) s.add_offset_m(v);
  s.set_label(label_pair(step.offsets.data()));
  s.set_scene_seed(scene_seed);
  s.set_episode(episode);
  s.set_step(step_index);
  s.set_greedy(step.greedy);
  return s;
}

std::vector<double> counterfactual_classes() {
  std::vector<double> classes(6, 0.0);
  for (const Eigen::Vector2d& p : foothold_label_positions()) {
    classes.insert(classes.end(), {p.x(), p.y(), 0.0, p.x(), -p.y(), 0.0});
  }
  return classes;
}

int counterfactual_label(const std::vector<ClassOutcome>& outcomes) {
  auto is_free = [](const ClassOutcome& o) { return o.known && !o.collided && !o.fell; };
  if (outcomes.empty() || !outcomes[0].known) return -1;
  if (is_free(outcomes[0])) return 0;
  int best = -1;
  for (size_t c = 1; c < outcomes.size(); ++c) {
    if (!is_free(outcomes[c])) continue;
    if (best < 0 ||
        outcomes[c].forward_speed_mps > outcomes[static_cast<size_t>(best)].forward_speed_mps) {
      best = static_cast<int>(c);
    }
  }
  return best;
}

uint32_t free_class_mask(const std::vector<ClassOutcome>& outcomes) {
  uint32_t mask = 0;
  for (size_t c = 0; c < outcomes.size() && c < 32; ++c) {
    const ClassOutcome& o = outcomes[c];
    if (o.known && !o.collided && !o.fell) mask |= 1u << c;
  }
  return mask;
}

int nearest_free_label(uint32_t free_mask, const std::vector<double>& classes) {
  if (free_mask & 1u) return 0;
  int best = -1;
  double best_m = 0.0;
  for (size_t c = 1; c < classes.size() / 6 && c < 32; ++c) {
    if (!(free_mask >> c & 1u)) continue;
    const double m = std::hypot(classes[c * 6], classes[c * 6 + 1]);
    if (best < 0 || m < best_m - 1e-9) {
      best = static_cast<int>(c);
      best_m = m;
    }
  }
  return best;
}

CounterfactualRule parse_counterfactual_rule(const std::string& name) {
  if (name == "fastest") return CounterfactualRule::kFastest;
  if (name == "nearest") return CounterfactualRule::kNearest;
  throw std::invalid_argument(
      fmt::format("unknown counterfactual label rule '{}' (fastest, nearest)", name));
}

std::string to_string(CounterfactualRule rule) {
  return rule == CounterfactualRule::kNearest ? "nearest" : "fastest";
}

FootholdLabels parse_foothold_labels(const std::string& name) {
  if (name == "algorithm1") return FootholdLabels::kAlgorithm1;
  if (name == "counterfactual") return FootholdLabels::kCounterfactual;
  throw std::invalid_argument(
      fmt::format("unknown foothold labels '{}' (algorithm1, counterfactual)", name));
}

std::string to_string(FootholdLabels labels) {
  return labels == FootholdLabels::kCounterfactual ? "counterfactual" : "algorithm1";
}

// ---- profiles -------------------------------------------------------------------------------

FootholdTrainConfig foothold_profile(const std::string& name) {
  FootholdTrainConfig c;
  c.profile = name;
  if (name == "paper") {
    c.net.backbone = "resnet34";
    c.train.epochs = 100;
  } else if (name == "quick") {
    c.net.backbone = "small";
    c.train.epochs = 15;
  } else if (name == "test") {
    c.net.backbone = "small";
    c.train.epochs = 2;
    c.warmup_samples = 24;
    c.update_every = 8;
    c.total_samples = 40;
    c.snapshots = {16, 32};
  } else {
    throw std::invalid_argument(
        fmt::format("unknown training profile '{}' (paper, quick, test)", name));
  }
  // quick and test (the shipped policy's recipe) add the nominal class; paper keeps the
  // paper's four frequent pairs (docs/perception.md, "The nominal class")
  c.nominal_class = name != "paper";
  c.net.classes = c.nominal_class ? 5 : 4;
  return c;
}

// ---- collector ------------------------------------------------------------------------------

FootholdCollector::FootholdCollector(const FootholdTrainConfig& config,
                                     const sim::RobotModel& model, uint64_t seed)
    : config_(config), rig_(controller::ControllerConfig{}, model), rng_(seed) {
  const auto& in = rig_.world().config().foothold.intrinsics;
  if (in.width != config.net.input_size || in.height != config.net.input_size) {
    throw std::invalid_argument(fmt::format("foothold net input {} px, but the camera gives {}x{}",
                                            config.net.input_size, in.width, in.height));
  }
}

namespace {

// Indoor episodes: the planner's heading is refreshed every this many ticks (50 Hz), and an
// episode ends within this of the goal or after this long without this much progress.
constexpr int kPlanEveryTicks = 10;
constexpr double kIndoorGoalRadiusM = 0.5;
constexpr double kStuckWindowS = 10.0;
constexpr double kStuckProgressM = 0.2;

double wrap_angle(double a) { return std::remainder(a, 2.0 * M_PI); }

}  // namespace

bool FootholdCollector::start_indoor_episode() {
  sim::GeneratorOptions opt;
  opt.seed = kFootholdIndoorSeed + rng_() % 500000ULL;
  opt.task = static_cast<uint32_t>(rng_() % 8);
  opt.dynamic = std::uniform_real_distribution<double>(0, 1)(rng_) < config_.dynamic_share;
  sim::Scene scene;
  try {
    scene = sim::generate_scene(opt);
  } catch (const std::runtime_error&) {
    return false;  // no valid layout for this draw: the caller draws again
  }
  if (config_.loose_objects) sim::loosen_small_objects(scene);
  grid_ = std::make_unique<sim::OccupancyGrid>(scene);
  field_ = std::make_unique<sim::GeodesicField>(*grid_, scene.goal_m);
  goal_m_ = scene.goal_m;
  scene_seed_ = opt.seed;
  rig_.reset(scene, rng_());
  ticks_since_plan_ = kPlanEveryTicks;
  return true;
}

void FootholdCollector::new_episode() {
  // the draw only when indoor episodes are asked for, so straight-path runs repeat as before
  indoor_ = config_.scene_seeds.empty() && config_.indoor_share > 0.0 &&
            std::uniform_real_distribution<double>(0, 1)(rng_) < config_.indoor_share;
  bool started = false;
  for (int attempt = 0; indoor_ && !started && attempt < 20; ++attempt) {
    started = start_indoor_episode();
  }
  if (!started) {
    indoor_ = false;
    sim::StraightPathOptions opt;
    opt.seed = config_.scene_seeds.empty()
                   ? kFootholdTrainSeed + (rng_() % 1000000ULL)
                   : config_.scene_seeds[episode_ % config_.scene_seeds.size()];
    opt.length_m = config_.path_length_m;
    opt.objects = config_.path_objects;
    opt.dynamic = std::uniform_real_distribution<double>(0, 1)(rng_) < config_.dynamic_share;
    scene_seed_ = opt.seed;
    sim::Scene scene = sim::generate_straight_path_scene(opt);
    if (config_.loose_objects) sim::loosen_small_objects(scene);
    rig_.reset(scene, rng_());
  }
  episode_start_s_ = rig_.world().time_s();
  progress_from_m_ = rig_.pose().head<2>();
  progress_since_s_ = episode_start_s_;
  was_stance_ = {true, true};
  ++episode_;
  need_episode_ = false;
  // let it stand up and start trotting before the first recorded step
  for (int k = 0; k < 150; ++k) {
    drive();
    rig_.tick();
  }
}

void FootholdCollector::drive() {
  const Eigen::Vector3d p = rig_.pose();
  if (indoor_) {
    // the privileged planner's command, as the navigation policy was cloned from it: full speed
    // when heading its way, slow or turning on the spot when not
    if (++ticks_since_plan_ >= kPlanEveryTicks) {
      ticks_since_plan_ = 0;
      indoor_heading_rad_ = expert_heading(*field_, *grid_, p.head<2>(), p.z());
    }
    const double err = wrap_angle(indoor_heading_rad_ - p.z());
    const double yaw_rate = std::clamp(2.0 * err, -kMaxNavYawRateRadS, kMaxNavYawRateRadS);
    const double v = std::abs(err) < 0.3 ? config_.speed_mps : std::abs(err) < 0.7 ? 0.1 : 0.0;
    rig_.controller().set_com_command({v, 0.0, yaw_rate}, rig_.world().time_s());
    return;
  }
  // hold the line y = 0 heading +x: the controller has no lateral feedback of its own
  const double yaw_rate =
      std::clamp(-1.5 * p.y() - 2.0 * p.z(), -kMaxNavYawRateRadS, kMaxNavYawRateRadS);
  rig_.controller().set_com_command({config_.speed_mps, 0.0, yaw_rate}, rig_.world().time_s());
}

bool FootholdCollector::episode_over(const Eigen::Vector3d& p, double now_s) {
  if (!indoor_) {
    return p.x() > config_.path_length_m + 0.5 ||
           now_s - episode_start_s_ > config_.episode_timeout_s;
  }
  if ((p.head<2>() - progress_from_m_).norm() > kStuckProgressM) {
    progress_from_m_ = p.head<2>();
    progress_since_s_ = now_s;
  }
  return (p.head<2>() - goal_m_).norm() < kIndoorGoalRadiusM ||
         now_s - progress_since_s_ > kStuckWindowS ||
         now_s - episode_start_s_ > config_.indoor_timeout_s;
}

const std::vector<uint8_t>& FootholdCollector::observe() {
  if (need_episode_) new_episode();
  return observe_end();
}

const std::vector<uint8_t>& FootholdCollector::observe_end() {
  const auto& in = rig_.world().config().foothold.intrinsics;
  gray_.resize(static_cast<size_t>(in.width) * in.height);
  rig_.world().render_foothold(gray_.data());
  return gray_;
}

FootholdStep FootholdCollector::act(const FrontOffsets& a) {
  if (gray_.empty()) observe();
  FootholdStep step;
  step.gray = gray_;
  step.offsets = a;
  std::array<Eigen::Vector3d, controller::kLegs> offsets = controller::zero_leg_vectors();
  offsets[kFR] = Eigen::Vector3d(a[0], a[1], a[2]);
  offsets[kFL] = Eigen::Vector3d(a[3], a[4], a[5]);
  offsets[kHR] = offsets[kFR];
  offsets[kHL] = offsets[kFL];
  rig_.controller().set_foothold_offsets(offsets);
  const Eigen::Vector3d start = rig_.pose();
  const double start_s = rig_.world().time_s();
  // the legs in swing at this lift-off: a front foot and its diagonal hind foot
  std::array<bool, controller::kLegs> swinging{};
  {
    const auto phases = rig_.controller().gait().phases();
    for (int leg = 0; leg < controller::kLegs; ++leg) swinging[leg] = !phases[leg].stance;
  }
  auto swing_link = [&](const std::string& link) {
    static constexpr std::array<const char*, controller::kLegs> kPrefix = {"FR_", "FL_", "HR_",
                                                                           "HL_"};
    for (int leg = 0; leg < controller::kLegs; ++leg) {
      if (swinging[leg] && link.rfind(kPrefix[leg], 0) == 0) return true;
    }
    return false;
  };

  // run to the next lift-off of a front foot: that ends this step
  const int max_ticks = 2 * static_cast<int>(rig_.controller().gait().pattern().period_s / 0.002);
  for (int k = 0; k < max_ticks; ++k) {
    drive();
    const sim::StepResult r = rig_.tick();
    for (const auto& c : r.collisions) {
      if (c.other == "floor") continue;
      step.collided = true;
      if (c.started && swing_link(c.robot_link)) step.swing_collided = true;
    }
    if (r.fell) step.fell = true;
    const auto phases = rig_.controller().gait().phases();
    bool lift_off = false;
    for (int foot = 0; foot < 2; ++foot) {
      const int leg = foot == 0 ? kFR : kFL;
      if (was_stance_[foot] && !phases[leg].stance) lift_off = true;
      was_stance_[foot] = phases[leg].stance;
    }
    if (lift_off && k > 5) break;
  }
  ++steps_;
  if (step.collided) ++collided_steps_;
  const Eigen::Vector3d p = rig_.pose();
  step.duration_s = rig_.world().time_s() - start_s;
  if (step.duration_s > 0.0) {
    const Eigen::Vector2d heading(std::cos(start.z()), std::sin(start.z()));
    step.forward_speed_mps = heading.dot((p - start).head<2>()) / step.duration_s;
  }
  if (step.fell) ++falls_;
  if (step.fell || episode_over(p, rig_.world().time_s())) {
    need_episode_ = true;
    step.episode_end = true;
  }
  gray_.clear();
  return step;
}

namespace {

// what a forked copy sends back: its step's outcome
struct OutcomeMessage {
  uint8_t collided = 0;
  uint8_t fell = 0;
  double forward_speed_mps = 0.0;
};

bool read_all(int fd, void* buffer, size_t n) {
  auto* p = static_cast<char*>(buffer);
  while (n > 0) {
    const ssize_t r = ::read(fd, p, n);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    p += r;
    n -= static_cast<size_t>(r);
  }
  return true;
}

}  // namespace

std::vector<ClassOutcome> FootholdCollector::try_classes(const std::vector<double>& classes) {
  return try_classes_walking(classes, std::nullopt, nullptr);
}

std::vector<ClassOutcome> FootholdCollector::try_classes(const std::vector<double>& classes,
                                                         size_t walk, FootholdStep& walked) {
  if (walk >= classes.size() / 6) {
    throw std::out_of_range(fmt::format("try_classes: class {} of {}", walk, classes.size() / 6));
  }
  return try_classes_walking(classes, walk, &walked);
}

std::vector<ClassOutcome> FootholdCollector::try_classes_walking(const std::vector<double>& classes,
                                                                 std::optional<size_t> walk,
                                                                 FootholdStep* walked) {
  if (gray_.empty()) observe();
  const size_t k = classes.size() / 6;
  std::vector<ClassOutcome> outcomes(k);
  auto offsets_of = [&](size_t c) {
    FrontOffsets a{};
    for (size_t i = 0; i < 6; ++i) a[i] = static_cast<float>(classes[c * 6 + i]);
    return a;
  };
  // the copy's last calls, resolved here: a lazily bound symbol would be looked up again in
  // every copy, over every library this process has loaded
  static void (*const exit_now)(int) = &::_exit;
  static ssize_t (*const write_to)(int, const void*, size_t) = &::write;
  // one copy of the process per class, all at once: each walks the same step from the same
  // state (the rig repeats exactly), so the outcomes differ only by the class
  std::vector<pid_t> pids(k, -1);
  std::vector<int> fds(k, -1);
  auto reap = [&] {
    for (size_t c = 0; c < k; ++c) {
      if (fds[c] >= 0) ::close(fds[c]);
      if (pids[c] > 0) {
        ::kill(pids[c], SIGKILL);
        int status = 0;
        while (::waitpid(pids[c], &status, 0) < 0 && errno == EINTR) {
        }
      }
    }
  };
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::nanoseconds>(
                                             std::chrono::duration<double>(config_.copy_timeout_s));
  for (size_t c = 0; c < k; ++c) {
    if (walk && c == *walk) continue;
    int pipe_fds[2];
    if (::pipe(pipe_fds) != 0) {
      const int err = errno;
      reap();
      throw std::runtime_error(
          fmt::format("counterfactual labels: pipe failed: {}", std::strerror(err)));
    }
    const pid_t pid = ::fork();
    if (pid < 0) {
      const int err = errno;
      ::close(pipe_fds[0]);
      ::close(pipe_fds[1]);
      reap();
      throw std::runtime_error(fmt::format(
          "counterfactual labels: cannot fork a copy of the walking rig: {}", std::strerror(err)));
    }
    if (pid == 0) {
      // the copy: walk this class's step, report, and leave without running any destructor
      // or flushing anything the parent owns; an exception must not unwind into the
      // parent's code either, so it ends the copy with no outcome
      ::close(pipe_fds[0]);
      bool ok = false;
      try {
        const FootholdStep step = act(offsets_of(c));
        OutcomeMessage m;
        m.collided = step.swing_collided ? 1 : 0;
        m.fell = step.fell ? 1 : 0;
        m.forward_speed_mps = step.forward_speed_mps;
        ok = write_to(pipe_fds[1], &m, sizeof m) == static_cast<ssize_t>(sizeof m);
      } catch (...) {
        ok = false;
      }
      exit_now(ok ? 0 : 1);
    }
    ::close(pipe_fds[1]);
    pids[c] = pid;
    fds[c] = pipe_fds[0];
  }
  if (walk) {
    // the rig walks its own class beside the copies, from the state they were forked from
    try {
      *walked = act(offsets_of(*walk));
    } catch (...) {
      reap();
      throw;
    }
    ClassOutcome& own = outcomes[*walk];
    own.known = true;
    own.collided = walked->swing_collided;
    own.fell = walked->fell;
    own.forward_speed_mps = walked->forward_speed_mps;
  }

  // a copy's report is one write of a few bytes: it arrives whole, or the pipe closes without
  // it when the copy dies; a copy that has not reported by the deadline is killed
  auto finish = [&](size_t c, bool reported, const OutcomeMessage& m, bool timed_out) {
    ::close(fds[c]);
    fds[c] = -1;
    if (!reported) ::kill(pids[c], SIGKILL);
    int status = 0;
    while (::waitpid(pids[c], &status, 0) < 0 && errno == EINTR) {
    }
    pids[c] = -1;
    if (reported && WIFEXITED(status) && WEXITSTATUS(status) == 0) {
      outcomes[c].known = true;
      outcomes[c].collided = m.collided != 0;
      outcomes[c].fell = m.fell != 0;
      outcomes[c].forward_speed_mps = m.forward_speed_mps;
      return;
    }
    ++lost_copies_;
    if (timed_out) {
      last_copy_failure_ =
          fmt::format("class {}'s copy did not report within {} s", c, config_.copy_timeout_s);
    } else if (WIFSIGNALED(status)) {
      last_copy_failure_ = fmt::format("class {}'s copy was killed by signal {} ({})", c,
                                       WTERMSIG(status), ::strsignal(WTERMSIG(status)));
    } else {
      last_copy_failure_ = fmt::format("class {}'s copy exited with status {} without a report", c,
                                       WIFEXITED(status) ? WEXITSTATUS(status) : -1);
    }
  };
  size_t open = walk ? k - 1 : k;
  while (open > 0) {
    std::vector<pollfd> waiting;
    std::vector<size_t> which;
    for (size_t c = 0; c < k; ++c) {
      if (fds[c] < 0) continue;
      waiting.push_back(pollfd{fds[c], POLLIN, 0});
      which.push_back(c);
    }
    const auto left =
        std::chrono::ceil<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    const int ready = left.count() > 0
                          ? ::poll(waiting.data(), waiting.size(), static_cast<int>(left.count()))
                          : 0;
    if (ready < 0 && errno == EINTR) continue;
    if (ready <= 0) {
      // the deadline passed (or poll failed): whoever has not reported is lost
      for (size_t c : which) finish(c, false, OutcomeMessage{}, true);
      break;
    }
    for (size_t i = 0; i < waiting.size(); ++i) {
      if (waiting[i].revents == 0) continue;
      OutcomeMessage m;
      const bool got = read_all(waiting[i].fd, &m, sizeof m);
      finish(which[i], got, m, false);
      --open;
    }
  }
  return outcomes;
}

}  // namespace quadnav::perception

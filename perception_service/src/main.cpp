// perception_service: the learned half on DDS. The navigation policy turns each front depth
// frame (with the goal and the state estimate) into a COM command; the foothold policy turns
// each foothold gray frame into front-foot offsets A_t. They run in parallel, one thread each,
// at up to rate_hz, and stamp every output with the frame it came from.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string_view>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include "quadnav/perception/heuristic_foothold.hpp"
#include "quadnav/perception/nets.hpp"
#include "quadnav/perception/policies.hpp"
#include "quadnav/services/service_app.hpp"
#include "quadnav/sim/scene_io.hpp"
#include "quadnav/sim/sim_config.hpp"

namespace {

using namespace quadnav;
using namespace quadnav::services;
using namespace quadnav::perception;

// what a stalled robot's commands become unless nav_unstick says otherwise
constexpr NavUnstickMode kDefaultNavUnstick = NavUnstickMode::kOff;

// Lockstep (clock: sim): a frame is paired with the newest state estimate stamped at least
// msg::kFrameStateLagNs (two 2 ms ticks) before it, not with the newest in: which of the newer
// ones had arrived depended on thread timing, and taking them made runs differ.
constexpr int64_t kSimStateLagNs = msg::kFrameStateLagNs;
// A frame is paired once that estimate is certainly in, waiting up to kSimStateWait for it:
// once a later one is in, or one promising that none follows it up to the pairing moment
// (complete_to_ns: a controller on sim time sends only the estimates frames pair with). The
// state readers are reliable and deliver in order, so no earlier one can still come. One
// stamped more than kSimStateAheadNs after the frame belongs to the last episode (the sim clock
// restarted).
constexpr auto kSimStateWait = std::chrono::seconds(2);
constexpr int64_t kSimStateAheadNs = 1'000'000'000;

// Which episode a perception loop is in, from the goals the sim sends at each episode's start
// (before any of its frames; a moving target's later goals keep the episode's id).
// the last frame a loop took: its stamp (the robot's rate limit) and id (a resend on sim time)
struct LastFrame {
  double t_s = -1e9;
  std::optional<uint64_t> id{};
};

class EpisodeTracker final {
 public:
  /// Takes every goal waiting; true when one began a new episode.
  bool take(services::Reader<msg::NavGoal>& goals) {
    bool began = false;
    msg::NavGoal g{};
    dds_sample_info_t info{};
    while (goals.take(g, &info)) {
      seed_ = g.seed;
      if (g.episode_id != id_) {
        id_ = g.episode_id;
        began_at_ = info.source_timestamp;
        began = true;
      }
    }
    return began;
  }
  uint64_t seed() const { return seed_; }
  /// Whether a frame the sim wrote at `source_timestamp` belongs to an episode before this one
  /// (one still on its way when the new episode began): its answer is not wanted.
  bool before(dds_time_t source_timestamp) const { return source_timestamp < began_at_; }

 private:
  uint64_t id_ = UINT64_MAX;
  uint64_t seed_ = 1;
  dds_time_t began_at_ = 0;
};

// Takes every sample waiting and keeps the newest valid one, with its sample info.
template <class T>
bool take_newest(services::Reader<T>& reader, T& out, dds_sample_info_t* info) {
  bool any = false;
  while (reader.take(out, info)) any = true;
  return any;
}

// The moment up to which the samples in so far hold the newest one at or before any moment:
// a sample's stamp, or an estimate's promise that no other follows it until then.
int64_t complete_to(const msg::StateEstimate& s) {
  return std::max(s.header.stamp_ns, s.complete_to_ns);
}
template <class T>
int64_t complete_to(const T& s) {
  return s.header.stamp_ns;
}

// Samples kept by their sim-time stamp, so that a frame is paired with the state of its moment,
// not with whatever came in last.
template <class T>
class StampedHistory final {
 public:
  void add(const T& sample) {
    // an earlier stamp: the sim clock restarted with a new episode
    if (!items_.empty() && sample.header.stamp_ns < items_.back().header.stamp_ns) items_.clear();
    items_.push_back(sample);
    if (items_.size() > kKeep) items_.pop_front();
  }
  /// The newest sample stamped at or before `stamp_ns`; nullptr when there is none.
  const T* at_or_before(int64_t stamp_ns) const {
    for (auto it = items_.rbegin(); it != items_.rend(); ++it) {
      if (it->header.stamp_ns <= stamp_ns) return &*it;
    }
    return nullptr;
  }
  const T* newest() const { return items_.empty() ? nullptr : &items_.back(); }
  /// Whether the newest sample at or before `at_ns` is certainly in: one stamped after it is, or
  /// one that promises none follows it up to `at_ns` (and the newest is not stamped after
  /// `frame_ns` + kSimStateAheadNs).
  bool past(int64_t at_ns, int64_t frame_ns) const {
    if (items_.empty()) return false;
    const T& newest = items_.back();
    const bool complete = newest.header.stamp_ns > at_ns || complete_to(newest) >= at_ns;
    return complete && newest.header.stamp_ns <= frame_ns + kSimStateAheadNs;
  }

 private:
  static constexpr size_t kKeep = 64;
  std::deque<T> items_;
};

struct Settings {
  std::string nav_model;          ///< checkpoint path; empty: the shipped models/nav_policy.pt
  std::string foothold_model;     ///< checkpoint path; empty: models/foothold_policy.pt
  std::string foothold_rl_model;  ///< checkpoint path; empty: models/foothold_rl.pt
  bool foothold_enabled = true;   ///< false: Front-Only / Base-Nav, no offsets published
  bool nav_enabled = true;
  /// policy | heuristic (the baseline: a heightmap) | rl (the baseline: PPO on image and
  /// proprioception) | fixed (the same offsets for every frame: what not looking is worth)
  std::string foothold_mode = "policy";
  FrontOffsets fixed_offsets{};  ///< foothold_mode fixed: FR x, y, z, FL x, y, z (z stays 0)
  FootholdRule foothold_rule;    ///< foothold_mode policy: how the classifier's outputs decide
  /// sample (as validated in training) | most_likely
  std::string nav_actions = "sample";
  double nav_temperature = 1.0;  ///< nav_actions sample: softmax(logits / nav_temperature)
  NavUnstickConfig nav_unstick{kDefaultNavUnstick};  ///< what a stalled robot's commands become
  double rate_hz = 13.0;
  double input_noise = 0.0;
  double output_noise = 0.0;
  int threads_per_net = 1;
  /// how much nicer (lower priority) the foothold thread is than the service's other threads:
  /// above 0 the navigation thread (a few ms a frame) takes a core the long foothold forward
  /// holds whenever both want one
  int foothold_nice = 10;
  double stats_period_s = 10.0;
};

// lowers the calling thread's scheduling priority by `more` nice steps, up to 19 (Linux: nice
// is per thread; raising it needs no privilege)
void lower_thread_priority(int more, const Logger& log) {
  if (more == 0) return;
  const auto tid = static_cast<id_t>(syscall(SYS_gettid));
  errno = 0;
  const int now = getpriority(PRIO_PROCESS, tid);
  if ((now == -1 && errno != 0) || setpriority(PRIO_PROCESS, tid, std::min(19, now + more)) != 0) {
    log->warn("foothold_nice {}: cannot change the foothold thread's priority ({})", more,
              std::strerror(errno));
  }
}

std::string model_path(const std::string& configured, const std::string& shipped) {
  return configured.empty() ? sim::find_data_file("models/" + shipped) : configured;
}

// which foothold class each decision took, reported as shares every stats period: how often
// the feet are moved at all (class 0 of a table with the nominal class moves none)
class LabelLog final {
 public:
  void add(int label) {
    std::lock_guard lock(mutex_);
    if (label < 0) return;
    if (static_cast<size_t>(label) >= counts_.size()) counts_.resize(label + 1, 0);
    ++counts_[static_cast<size_t>(label)];
  }
  void report(const Logger& log) {
    std::vector<uint64_t> c;
    {
      std::lock_guard lock(mutex_);
      c.swap(counts_);
    }
    uint64_t total = 0;
    for (const uint64_t n : c) total += n;
    if (total == 0) return;
    std::string shares;
    for (size_t k = 0; k < c.size(); ++k) {
      shares += fmt::format("{}{} {:.0f}%", k == 0 ? "" : ", ", k,
                            100.0 * static_cast<double>(c[k]) / static_cast<double>(total));
    }
    log->info("foothold classes over {} decisions: {}", total, shares);
  }

 private:
  std::mutex mutex_;
  std::vector<uint64_t> counts_;
};

// how often nav_unstick changed the navigation commands, reported every stats period: a
// robot that stalls often is one to look at
class UnstickLog final {
 public:
  void add(uint64_t stalls, uint64_t held) {
    std::lock_guard lock(mutex_);
    ++decisions_;
    stalls_ += stalls;
    held_ += held;
  }
  void report(const Logger& log, NavUnstickMode mode) {
    uint64_t decisions = 0;
    uint64_t stalls = 0;
    uint64_t held = 0;
    {
      std::lock_guard lock(mutex_);
      std::swap(decisions, decisions_);
      std::swap(stalls, stalls_);
      std::swap(held, held_);
    }
    if (mode == NavUnstickMode::kOff || decisions == 0) return;
    log->info(
        "navigation unstick {} over {} decisions: {} stall{}, {} decisions not the "
        "policy's own ({:.0f}%)",
        to_string(mode), decisions, stalls, stalls == 1 ? "" : "s", held,
        100.0 * static_cast<double>(held) / static_cast<double>(decisions));
  }

 private:
  std::mutex mutex_;
  uint64_t decisions_ = 0;
  uint64_t stalls_ = 0;
  uint64_t held_ = 0;
};

// inference times of one net, reported as percentiles every stats period
class LatencyLog final {
 public:
  explicit LatencyLog(std::string name) : name_(std::move(name)) {}
  void add(double ms) {
    std::lock_guard lock(mutex_);
    samples_.push_back(ms);
  }
  void report(const Logger& log) {
    std::vector<double> v;
    {
      std::lock_guard lock(mutex_);
      v.swap(samples_);
    }
    if (v.empty()) return;
    std::sort(v.begin(), v.end());
    auto q = [&](double f) { return v[std::min(v.size() - 1, static_cast<size_t>(f * v.size()))]; };
    log->info("{} inference: {} calls, p50 {:.2f} ms, p99 {:.2f} ms, max {:.2f} ms", name_,
              v.size(), q(0.5), q(0.99), v.back());
  }

 private:
  std::string name_;
  std::mutex mutex_;
  std::vector<double> samples_;
};

double yaw_of(const double (&q)[4]) {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  return std::atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
}

// the paper's rule, with a nominal class kept unless another beats it by a margin
constexpr const char* kDefaultFootholdRule = "most_likely";

class PerceptionService final : public ServiceBody {
 public:
  void configure(const Config& c) override {
    s_.nav_model = c.get_path("nav_model");
    s_.foothold_model = c.get_path("foothold_model");
    s_.foothold_enabled = c.get<bool>("foothold_enabled", true);
    s_.nav_enabled = c.get<bool>("nav_enabled", true);
    s_.foothold_rl_model = c.get_path("foothold_rl_model");
    s_.foothold_mode =
        c.get_choice("foothold_mode", "policy", {"policy", "heuristic", "rl", "fixed"});
    // the fixed offsets have no defaults: a fixed run says which offsets it holds
    const char* fixed_keys[] = {"foothold_fixed_fr_x_m", "foothold_fixed_fr_y_m",
                                "foothold_fixed_fl_x_m", "foothold_fixed_fl_y_m"};
    const int fixed_index[] = {0, 1, 3, 4};
    for (int k = 0; k < 4; ++k) {
      const std::string key = fixed_keys[k];
      if (s_.foothold_mode == "fixed") {
        s_.fixed_offsets[fixed_index[k]] =
            static_cast<float>(c.require<double>(key, Range<double>{-0.15, 0.15}));
      } else if (c.find<double>(key)) {
        throw ConfigError(c.where(key) + ": only foothold_mode fixed holds fixed offsets");
      }
    }
    s_.foothold_rule.collision_free =
        c.get_choice("foothold_rule", kDefaultFootholdRule, {"most_likely", "collision_free"}) ==
        "collision_free";
    // unless configured, each checkpoint decides by the margin it was trained for
    s_.foothold_rule.checkpoint_margin = !c.find<double>("foothold_nominal_margin").has_value();
    s_.foothold_rule.nominal_margin = c.get<double>(
        "foothold_nominal_margin", kDefaultNominalMarginNats, Range<double>{0.0, 50.0});
    s_.nav_actions = c.get_choice("nav_actions", "sample", {"sample", "most_likely"});
    s_.nav_temperature =
        c.get<double>("nav_temperature", s_.nav_temperature, Range<double>{0.01, 100.0});
    NavUnstickConfig& unstick = s_.nav_unstick;
    unstick.mode = nav_unstick_mode(
        c.get_choice("nav_unstick", to_string(unstick.mode), {"off", "hold", "back"}));
    unstick.window = c.get<int>("nav_unstick_window", unstick.window, Range<int>{2, 10000});
    unstick.min_progress_m =
        c.get<double>("nav_unstick_progress_m", unstick.min_progress_m, Range<double>{0.001, 10.0});
    unstick.hold = c.get<int>("nav_unstick_hold", unstick.hold, Range<int>{1, 1000});
    unstick.back = c.get<int>("nav_unstick_back", unstick.back, Range<int>{1, 1000});
    if (!s_.nav_enabled && !s_.foothold_enabled) {
      throw ConfigError(c.where("nav_enabled") + ": both policies are off: nothing to run");
    }
    // a key of a net this config does not run would be read and never used: a user would take
    // that model or setting for the one in use
    const auto only_with = [&](const char* key, bool used, const std::string& when) {
      if (!used && c.has(key)) {
        throw ConfigError(c.where(key) + ": only with " + when +
                          ", which this config does not run");
      }
    };
    for (const char* key : {"nav_model", "nav_actions", "nav_temperature", "nav_unstick"}) {
      only_with(key, s_.nav_enabled, "nav_enabled: true");
    }
    for (const char* key : {"nav_unstick_window", "nav_unstick_progress_m"}) {
      only_with(key, s_.nav_enabled && unstick.mode != NavUnstickMode::kOff,
                "nav_enabled: true and nav_unstick: hold or back");
    }
    only_with("nav_unstick_hold", s_.nav_enabled && unstick.mode == NavUnstickMode::kHold,
              "nav_enabled: true and nav_unstick: hold");
    only_with("nav_unstick_back", s_.nav_enabled && unstick.mode == NavUnstickMode::kBack,
              "nav_enabled: true and nav_unstick: back");
    const bool classifier = s_.foothold_enabled && s_.foothold_mode == "policy";
    for (const char* key : {"foothold_model", "foothold_rule", "foothold_nominal_margin"}) {
      only_with(key, classifier, "foothold_enabled: true and foothold_mode: policy");
    }
    only_with("foothold_rl_model", s_.foothold_enabled && s_.foothold_mode == "rl",
              "foothold_enabled: true and foothold_mode: rl");
    s_.rate_hz = c.get<double>("rate_hz", s_.rate_hz, Range<double>{0.5, 200.0});
    s_.input_noise = c.get<double>("input_noise", 0.0, Range<double>{0.0, 0.5});
    s_.output_noise = c.get<double>("output_noise", 0.0, Range<double>{0.0, 0.5});
    s_.threads_per_net = c.get<int>("threads_per_net", 1, Range<int>{1, 16});
    s_.foothold_nice = c.get<int>("foothold_nice", s_.foothold_nice, Range<int>{0, 19});
    s_.stats_period_s = c.get<double>("stats_period_s", 10.0, Range<double>{0.5, 3600.0});
    c.finish();  // unknown keys first: they may be a misspelt model key
    // loading builds each net before its weights come in (an orthogonal init, a QR in
    // OpenBLAS): sized first, OpenBLAS's pool thread does not spin through it (0.25 s of CPU)
    set_torch_threads(s_.threads_per_net);
    // a missing or mismatched checkpoint is a configuration error: nothing starts
    if (s_.nav_enabled) {
      try {
        const std::string nav = model_path(s_.nav_model, "nav_policy.pt");
        nav_ = std::make_unique<NavigationPolicy>(
            nav, PolicyNoise{s_.input_noise, s_.output_noise, 1},
            s_.nav_actions == "sample" ? NavActionChoice::kSample : NavActionChoice::kMostLikely,
            s_.nav_temperature, s_.nav_unstick);
      } catch (const std::exception& e) {
        throw ConfigError(c.where("nav_model") + ": " + e.what());
      }
    }
    if (s_.foothold_enabled && s_.foothold_mode == "policy") {
      try {
        const std::string foot = model_path(s_.foothold_model, "foothold_policy.pt");
        foothold_ = std::make_unique<FootholdPolicy>(
            foot, PolicyNoise{s_.input_noise, s_.output_noise, 2}, s_.foothold_rule);
      } catch (const std::exception& e) {
        throw ConfigError(c.where("foothold_model") + ": " + e.what());
      }
    }
    if (s_.foothold_enabled && s_.foothold_mode == "rl") {
      try {
        const std::string rl = model_path(s_.foothold_rl_model, "foothold_rl.pt");
        foothold_rl_ =
            std::make_unique<RlFootholdPolicy>(rl, PolicyNoise{s_.input_noise, s_.output_noise, 3});
      } catch (const std::exception& e) {
        throw ConfigError(c.where("foothold_rl_model") + ": " + e.what());
      }
    }
  }

  int run(ServiceContext& ctx) override {
    ctx.health().set_role(perception_role(s_.nav_enabled, s_.foothold_enabled, s_.foothold_mode,
                                          to_string(s_.nav_unstick.mode)));
    set_torch_threads(s_.threads_per_net);
    Participant& p = ctx.participant();
    Topic<msg::DepthFrame> depth_t(p);
    Topic<msg::GrayFrame> gray_t(p);
    Topic<msg::StateEstimate> est_t(p);
    Topic<msg::NavGoal> goal_t(p);
    Topic<msg::ComCommand> com_t(p);
    Topic<msg::FootholdOffset> off_t(p);
    Reader<msg::DepthFrame> depth_r(p, depth_t, &ctx.rejects());
    Reader<msg::GrayFrame> gray_r(p, gray_t, &ctx.rejects());
    // the navigation loop keeps the estimates and goals since its last frame (see StampedHistory)
    // (on sim time every one of them: the pairing must not depend on a sample lost on the way)
    const QosProfile est_qos = ctx.clock().kind() == Clock::Kind::kSim
                                   ? QosProfile::kSensorComplete
                                   : TopicTraits<msg::StateEstimate>::kQos;
    Reader<msg::StateEstimate> est_r(p, est_t, &ctx.rejects(), est_qos, 64);
    Reader<msg::NavGoal> goal_r(p, goal_t, &ctx.rejects(), TopicTraits<msg::NavGoal>::kQos, 8);
    // the foothold baselines pair frames with state the same way
    Reader<msg::StateEstimate> est_foot_r(p, est_t, &ctx.rejects(), est_qos, 64);
    std::optional<Topic<msg::JointState>> joint_t;
    std::optional<Reader<msg::JointState>> joint_r;
    if (foothold_rl_) {  // only the RL baseline reads the joints
      joint_t.emplace(p);
      joint_r.emplace(p, *joint_t, &ctx.rejects(), TopicTraits<msg::JointState>::kQos, 64);
    }
    // only the heuristic reads episode/control (its scenes); its reader keeps every sample,
    // which would pile up for the process's life in the modes that never take them
    const bool heuristic = s_.foothold_enabled && s_.foothold_mode == "heuristic";
    std::optional<Topic<msg::EpisodeControl>> control_t;
    std::optional<Reader<msg::EpisodeControl>> control_r;
    if (heuristic) {
      control_t.emplace(p);
      control_r.emplace(p, *control_t, &ctx.rejects());
    }
    // the foothold threads learn each episode's seed from its goal, which the sim sends before
    // the episode's first frame
    Reader<msg::NavGoal> foot_goal_r(p, goal_t, &ctx.rejects());
    // a decision's draws come from the episode's seed and the frame's time alone, not from how
    // many decisions this process made before (other episodes', or a late frame of the last one)
    auto draw_seed = [](uint64_t seed, int64_t stamp_ns) {
      uint64_t z = seed * 0x9e3779b97f4a7c15ULL + static_cast<uint64_t>(stamp_ns);
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;  // SplitMix64's finaliser
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
      return z ^ (z >> 31);
    };
    Writer<msg::ComCommand> com_w(p, com_t, ctx.stamp());
    Writer<msg::FootholdOffset> off_w(p, off_t, ctx.stamp());

    LatencyLog nav_latency("navigation");
    LatencyLog foot_latency("foothold");
    LabelLog foot_labels;
    UnstickLog unstick_log;
    std::atomic<uint64_t> bad_frames{0};
    std::atomic<bool> waiting_for_goal{true};
    const double period_s = 1.0 / s_.rate_hz;
    // lockstep in simulation: frames meet the state of their moment (see kSimStateLagNs)
    const bool sim_clock = ctx.clock().kind() == Clock::Kind::kSim;
    // On the robot, frames closer than the policy's period (with slack) to the last one taken
    // are left. On sim time every frame is answered (the sim stands still until it is), at the
    // camera's rate, and only a frame sent again is left (the id of the last one taken: its
    // answer is out). Sim frames land on 2 ms ticks, 76 or 78 ms apart at 13 Hz; a frame
    // left unanswered held the sim for the 500 ms until it was sent again. Until 2026-12-24 a
    // resend was told by its stamp, and every episode's first frame is stamped 0: after an
    // episode whose only frame was taken, the next one's first frame was left unanswered.
    auto skip_frame = [&](double t, uint64_t frame_id, const LastFrame& last) {
      if (sim_clock) return last.id && frame_id == *last.id;
      return t - last.t_s < period_s * 0.9 && t >= last.t_s;
    };
    const auto wait = std::chrono::milliseconds(100);
    RateLimiter bad_frame_log;
    // Lockstep waits for the answer to every frame: one that cannot be computed (the episode's
    // first, before any estimate; a refused one) is answered with no offset or a stand, so the
    // sim steps on at once and the same way every run, not after lockstep_timeout_ms.
    auto answer_no_offset = [&](uint64_t frame_id) {
      if (!sim_clock) return;
      msg::FootholdOffset o{};
      o.source_frame_id = frame_id;
      for (auto& l : o.label) l = -1;
      off_w.publish(o);
    };
    auto answer_stand = [&](uint64_t frame_id) {
      if (!sim_clock) return;
      msg::ComCommand stand{};
      stand.source_frame_id = frame_id;
      com_w.publish(stand);
    };
    // A frame that gets no decision: refused (bad input), or not decided (not the frame's
    // fault: a net that cannot run, memory). Counted, logged at a limited rate and answered
    // safely (no offset, or a stand), and the service goes on rather than end its thread.
    // Frames of a kind refused one after another (a checkpoint whose input does not fit the
    // camera refuses every one, for the whole run) turn health DEGRADED with the reason, so a
    // bench worker's log or an operator sees more than a rate-limited line; the next frame of
    // that kind decided clears it.
    constexpr int kRefusedInARow = 10;
    std::atomic<int> depth_refused{0};
    std::atomic<int> gray_refused{0};
    std::atomic<bool> degraded_by_frames{false};
    auto refused_of = [&](std::string_view kind) -> std::atomic<int>& {
      return kind == "gray" ? gray_refused : depth_refused;
    };
    auto decided = [&](std::string_view frame_kind) {
      refused_of(frame_kind) = 0;
      if (depth_refused < kRefusedInARow && gray_refused < kRefusedInARow &&
          degraded_by_frames.exchange(false)) {
        ctx.health().set_state(quadnav_msg_HEALTH_READY, "frames decided again");
      }
    };
    auto not_answered = [&](const char* frame_kind, uint64_t frame_id, const char* how,
                            const std::exception& e) {
      ++bad_frames;
      if (++refused_of(frame_kind) == kRefusedInARow) {
        degraded_by_frames = true;
        ctx.health().set_state(
            quadnav_msg_HEALTH_DEGRADED,
            fmt::format("{} {} frames in a row {}: {}", kRefusedInARow, frame_kind, how, e.what()));
      }
      if (uint64_t held = 0; bad_frame_log.allow(&held)) {
        ctx.log()->error("{} frame {} {}: {} ({} bad frames so far, {} not logged)", frame_kind,
                         frame_id, how, e.what(), bad_frames.load(), held);
      }
      if (std::string_view(frame_kind) == "gray") {
        answer_no_offset(frame_id);
      } else {
        answer_stand(frame_id);
      }
    };
    // A frame the reader refuses on arrival (a NaN pixel, a depth outside the camera's range)
    // is answered as one the policy refuses: the lockstep sim waits for an answer to every
    // frame, and would hold still for lockstep_timeout_ms at each one sent again. The reader
    // calls this on the thread that takes its frames, the one that answers them.
    depth_r.on_rejected([&](const msg::DepthFrame& f) { answer_stand(f.frame_id); });
    gray_r.on_rejected([&](const msg::GrayFrame& f) { answer_no_offset(f.frame_id); });
    // On sim time: until `complete()` (the state past the frame's pairing moment is in; see
    // kSimStateWait), taking with `take`; a warning when it never comes. `state_ws` wakes on
    // the readers `take` drains, on the next episode's start and on shutdown: the sim stands
    // still until the answer is out, so every microsecond of this wait is one the whole set
    // waits too. False when the frame is not to be answered: shutdown, or `new_episode()` (a
    // new episode began: the sim stopped the one of this frame, perhaps before any state
    // after it went out, and the new episode's first frame must not wait out the 2 s). The
    // caller then forgets the frame: were it the new episode's own, taken a moment before its
    // goal, the sim sends it again after 500 ms.
    RateLimiter state_wait_log;
    auto await_state = [&](HealthReporter::Loop& loop, WaitSet& state_ws, const auto& complete,
                           const auto& take, const auto& new_episode, uint64_t frame_id) {
      if (!sim_clock || complete()) return true;
      const auto deadline = std::chrono::steady_clock::now() + kSimStateWait;
      for (;;) {
        const auto left = deadline - std::chrono::steady_clock::now();
        if (left <= std::chrono::steady_clock::duration::zero()) break;
        state_ws.wait(std::min<std::chrono::nanoseconds>(left, std::chrono::milliseconds(10)));
        loop.beat();
        // goals before states, as in the loops: the new episode's goal went out before any of
        // its states, which would otherwise be taken into the old episode's history
        if (ctx.shutdown().requested() || new_episode()) return false;
        take();
        if (complete()) return true;
      }
      uint64_t held = 0;
      if (state_wait_log.allow(&held)) {
        ctx.log()->warn(
            "frame {}: no state stamped after its moment within {} s (is the controller "
            "publishing state/estimate at 100 Hz?); pairing it with what is in ({} similar not "
            "logged)",
            frame_id, std::chrono::duration_cast<std::chrono::seconds>(kSimStateWait).count(),
            held);
      }
      return true;
    };

    // the Heuristic baseline: the heightmap of each episode's scene at its start, from the
    // scene file episode/control names
    auto heuristic_loop = [&] {
      WaitSet ws(p);
      ws.attach(gray_r);
      ws.attach(*control_r);
      ws.attach(ctx.shutdown_guard());
      WaitSet state_ws(p);
      state_ws.attach(est_foot_r);
      state_ws.attach(*control_r);
      state_ws.attach(foot_goal_r);
      state_ws.attach(ctx.shutdown_guard());
      auto frame = std::make_unique<msg::GrayFrame>();
      msg::EpisodeControl control{};
      StampedHistory<msg::StateEstimate> estimates;
      std::unique_ptr<HeightMap> map;
      LastFrame last;
      bool warned_no_map = false;  // once an episode
      // true when a RESET (a new episode) came: its scene's heightmap is loaded
      auto take_control = [&] {
        bool reset = false;
        while (control_r->take(control)) {
          if (control.command != quadnav_msg_EPISODE_RESET) continue;
          reset = true;
          warned_no_map = false;
          const std::string path(field_view(control.scene_path));
          try {
            map = std::make_unique<HeightMap>(sim::read_scene(path));
          } catch (const std::exception& e) {
            map.reset();
            ctx.log()->error("heuristic footholds: cannot read the scene {}: {}", path, e.what());
          }
        }
        return reset;
      };
      EpisodeTracker episode;
      auto new_episode = [&] {
        take_control();
        return episode.take(foot_goal_r);
      };
      HealthReporter::Loop loop(ctx.health(), "heuristic");
      while (!ctx.shutdown().requested()) {
        ws.wait(wait);
        loop.beat();
        new_episode();
        msg::StateEstimate sample{};
        auto take_estimates = [&] {
          while (est_foot_r.take(sample)) estimates.add(sample);
        };
        take_estimates();
        dds_sample_info_t info{};
        if (!take_newest(gray_r, *frame, &info)) continue;
        if (sim_clock && episode.before(info.source_timestamp)) continue;  // the last episode's
        const double t = static_cast<double>(frame->header.stamp_ns) * 1e-9;
        if (skip_frame(t, frame->frame_id, last)) continue;
        last = {t, frame->frame_id};
        if (!await_state(
                loop, state_ws,
                [&] {
                  return estimates.past(frame->header.stamp_ns - kSimStateLagNs,
                                        frame->header.stamp_ns);
                },
                take_estimates, new_episode, frame->frame_id)) {
          last = {};  // forgotten (see await_state)
          continue;
        }
        const msg::StateEstimate* est =
            sim_clock ? estimates.at_or_before(frame->header.stamp_ns - kSimStateLagNs)
                      : estimates.newest();
        if (!map || est == nullptr) {
          if (!map && !warned_no_map) {
            // not silent: the run would otherwise score as Base-Nav
            warned_no_map = true;
            ctx.log()->error(
                "heuristic footholds: no scene heightmap for frame {} (no episode/control RESET "
                "with a readable scene since this episode began: an autostarted sim sends "
                "none); answering with no offsets until one comes",
                frame->frame_id);
          }
          answer_no_offset(frame->frame_id);
          continue;
        }
        const auto t0 = std::chrono::steady_clock::now();
        const FrontOffsets a = heuristic_offsets(*map, {est->p_world_m[0], est->p_world_m[1]},
                                                 yaw_of(est->quat_world_body),
                                                 {est->v_world_mps[0], est->v_world_mps[1]});
        foot_latency.add(
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                .count());
        msg::FootholdOffset o{};
        o.source_frame_id = frame->frame_id;
        for (int i = 0; i < 3; ++i) {
          o.offset_m[0 + i] = o.offset_m[6 + i] = a[i];
          o.offset_m[3 + i] = o.offset_m[9 + i] = a[3 + i];
        }
        for (auto& l : o.label) l = -1;
        off_w.publish(o);
      }
    };

    // the RL baseline: the gray frame with a joint state and a state estimate, the
    // proprioception the policy was trained on. On sim time, those stamped two ticks before the
    // frame, as the navigation loop pairs them (a run repeats exactly); on the robot, the newest,
    // both of which must have moved on since the previous frame, by arrival. A frame whose
    // proprioception is missing, stale (kProprioWait) or impossible is refused and counted.
    auto rl_loop = [&] {
      set_torch_threads(s_.threads_per_net);  // per thread: see nets.hpp
      constexpr auto kProprioWait = std::chrono::milliseconds(50);
      WaitSet ws(p);
      ws.attach(gray_r);
      ws.attach(ctx.shutdown_guard());
      WaitSet state_ws(p);
      state_ws.attach(est_foot_r);
      state_ws.attach(*joint_r);
      state_ws.attach(foot_goal_r);
      state_ws.attach(ctx.shutdown_guard());
      auto frame = std::make_unique<msg::GrayFrame>();
      StampedHistory<msg::StateEstimate> estimates;
      StampedHistory<msg::JointState> joint_states;
      auto take_proprio = [&](bool* fresh_est, bool* fresh_joints) {
        msg::StateEstimate e{};
        while (est_foot_r.take(e)) {
          estimates.add(e);
          *fresh_est = true;
        }
        msg::JointState j{};
        while (joint_r->take(j)) {
          joint_states.add(j);
          *fresh_joints = true;
        }
      };
      bool fresh_est = false;  // a sample arrived since the last frame
      bool fresh_joints = false;
      LastFrame last;
      EpisodeTracker episode;
      auto take_goals = [&] { return episode.take(foot_goal_r); };
      HealthReporter::Loop loop(ctx.health(), "rl");
      while (!ctx.shutdown().requested()) {
        ws.wait(wait);
        loop.beat();
        take_goals();
        take_proprio(&fresh_est, &fresh_joints);
        dds_sample_info_t info{};
        if (!take_newest(gray_r, *frame, &info)) continue;
        if (sim_clock && episode.before(info.source_timestamp)) continue;  // the last episode's
        const double t = static_cast<double>(frame->header.stamp_ns) * 1e-9;
        if (skip_frame(t, frame->frame_id, last)) continue;
        last = {t, frame->frame_id};
        if (!sim_clock) {
          // the frame may overtake the state written at its tick: give that a moment to arrive
          const auto deadline = std::chrono::steady_clock::now() + kProprioWait;
          while ((!fresh_est || !fresh_joints) && std::chrono::steady_clock::now() < deadline &&
                 !ctx.shutdown().requested()) {
            std::this_thread::sleep_for(std::chrono::milliseconds(1));
            take_proprio(&fresh_est, &fresh_joints);
          }
        }
        const int64_t at = frame->header.stamp_ns - kSimStateLagNs;
        if (!await_state(
                loop, state_ws,
                [&] {
                  return estimates.past(at, frame->header.stamp_ns) &&
                         joint_states.past(at, frame->header.stamp_ns);
                },
                [&] { take_proprio(&fresh_est, &fresh_joints); }, take_goals, frame->frame_id)) {
          last = {};  // forgotten (see await_state)
          continue;
        }
        if (sim_clock &&
            (estimates.at_or_before(at) == nullptr || joint_states.at_or_before(at) == nullptr)) {
          answer_no_offset(frame->frame_id);  // the episode's first frame: no state yet
          continue;
        }
        try {
          const msg::StateEstimate* est = sim_clock   ? estimates.at_or_before(at)
                                          : fresh_est ? estimates.newest()
                                                      : nullptr;
          const msg::JointState* joints = sim_clock      ? joint_states.at_or_before(at)
                                          : fresh_joints ? joint_states.newest()
                                                         : nullptr;
          const int64_t stale_ns =
              std::chrono::duration_cast<std::chrono::nanoseconds>(kProprioWait).count();
          if (sim_clock && est != nullptr && at - est->header.stamp_ns > stale_ns) est = nullptr;
          if (sim_clock && joints != nullptr && at - joints->header.stamp_ns > stale_ns)
            joints = nullptr;
          if (est == nullptr || joints == nullptr) {
            throw InputError(fmt::format(
                "no {} {}", est != nullptr ? "sensor/joint_state" : "state/estimate",
                sim_clock ? "stamped within 50 ms before the frame" : "since the last frame"));
          }
          fresh_est = fresh_joints = false;
          ProprioState state;
          for (int j = 0; j < 12; ++j) {
            state.q_rad[j] = joints->q_rad[j];
            state.dq_rad_s[j] = joints->dq_rad_s[j];
          }
          state.v_world_mps =
              Eigen::Vector3d(est->v_world_mps[0], est->v_world_mps[1], est->v_world_mps[2]);
          state.world_from_body =
              Eigen::Quaterniond(est->quat_world_body[0], est->quat_world_body[1],
                                 est->quat_world_body[2], est->quat_world_body[3]);
          state.body_height_m = est->p_world_m[2];  // the floor is at z = 0
          foothold_rl_->reseed(draw_seed(episode.seed(), frame->header.stamp_ns));
          const FootholdDecision d =
              foothold_rl_->decide(frame->pixels, frame->width, frame->height, state);
          foot_latency.add(d.inference_ms);
          decided("gray");
          msg::FootholdOffset o{};
          o.source_frame_id = frame->frame_id;
          for (int i = 0; i < 3; ++i) {
            o.offset_m[0 + i] = o.offset_m[6 + i] = d.offsets[i];
            o.offset_m[3 + i] = o.offset_m[9 + i] = d.offsets[3 + i];
          }
          for (auto& l : o.label) l = static_cast<int16_t>(d.label);
          off_w.publish(o);
        } catch (const InputError& e) {
          not_answered("gray", frame->frame_id, "refused", e);
        } catch (const std::exception& e) {
          not_answered("gray", frame->frame_id, "not decided", e);
        }
      }
    };

    // the fixed-offset reference: every frame, at the policy rate, gets the same offsets
    auto fixed_loop = [&] {
      WaitSet ws(p);
      ws.attach(gray_r);
      ws.attach(ctx.shutdown_guard());
      auto frame = std::make_unique<msg::GrayFrame>();
      LastFrame last;
      HealthReporter::Loop loop(ctx.health(), "fixed");
      while (!ctx.shutdown().requested()) {
        ws.wait(wait);
        loop.beat();
        if (!gray_r.take_latest(*frame)) continue;
        const double t = static_cast<double>(frame->header.stamp_ns) * 1e-9;
        if (skip_frame(t, frame->frame_id, last)) continue;
        last = {t, frame->frame_id};
        msg::FootholdOffset o{};
        o.source_frame_id = frame->frame_id;
        for (int i = 0; i < 3; ++i) {
          o.offset_m[0 + i] = o.offset_m[6 + i] = s_.fixed_offsets[i];
          o.offset_m[3 + i] = o.offset_m[9 + i] = s_.fixed_offsets[3 + i];
        }
        for (auto& l : o.label) l = -1;
        off_w.publish(o);
      }
    };

    auto nav_loop = [&] {
      set_torch_threads(s_.threads_per_net);  // per thread: see nets.hpp
      WaitSet ws(p);
      ws.attach(depth_r);
      ws.attach(ctx.shutdown_guard());
      WaitSet state_ws(p);
      state_ws.attach(est_r);
      state_ws.attach(goal_r);
      state_ws.attach(ctx.shutdown_guard());
      auto frame = std::make_unique<msg::DepthFrame>();
      StampedHistory<msg::StateEstimate> estimates;
      StampedHistory<msg::NavGoal> goals;
      uint64_t episode_id = UINT64_MAX;
      dds_time_t episode_began = 0;  // the sim's source time of the episode's goal
      uint64_t nav_seed = 1;         // the episode's, from its goal
      LastFrame last;
      // takes the goals that came; true when one began a new episode
      auto take_goals = [&] {
        bool began = false;
        msg::NavGoal next_goal{};
        dds_sample_info_t goal_info{};
        while (goal_r.take(next_goal, &goal_info)) {
          if (next_goal.episode_id != episode_id) {
            // a new episode: the sim sent its goal after every frame (and the controller every
            // estimate) of the last one, and before any of this one's; goals are taken first
            began = true;
            episode_id = next_goal.episode_id;
            episode_began = goal_info.source_timestamp;
            goals = StampedHistory<msg::NavGoal>();
            estimates = StampedHistory<msg::StateEstimate>();
          }
          goals.add(next_goal);
          nav_seed = next_goal.seed;
        }
        return began;
      };
      HealthReporter::Loop loop(ctx.health(), "nav");
      while (!ctx.shutdown().requested()) {
        ws.wait(wait);
        loop.beat();
        take_goals();
        dds_sample_info_t info{};
        msg::StateEstimate sample{};
        auto take_estimates = [&] {
          while (est_r.take(sample)) estimates.add(sample);
        };
        take_estimates();
        bool got = false;
        while (depth_r.take(*frame, &info)) got = true;
        if (!got) continue;
        // a late frame of the last episode: its answer is not wanted, and the new episode's map
        // and memory must not take it in
        if (info.source_timestamp < episode_began) continue;
        const double t = static_cast<double>(frame->header.stamp_ns) * 1e-9;
        if (skip_frame(t, frame->frame_id, last)) continue;
        last = {t, frame->frame_id};
        if (!await_state(
                loop, state_ws,
                [&] {
                  return estimates.past(frame->header.stamp_ns - kSimStateLagNs,
                                        frame->header.stamp_ns);
                },
                take_estimates, take_goals, frame->frame_id)) {
          last = {};  // forgotten (see await_state)
          continue;
        }
        // on sim time, the state and goal of the frame's moment; on the robot, the newest
        const msg::StateEstimate* est =
            sim_clock ? estimates.at_or_before(frame->header.stamp_ns - kSimStateLagNs)
                      : estimates.newest();
        const msg::NavGoal* goal =
            sim_clock ? goals.at_or_before(frame->header.stamp_ns) : goals.newest();
        if (goal == nullptr || est == nullptr) {
          // idle, not a fault: nothing to navigate to yet
          if (!waiting_for_goal.exchange(true)) {
            ctx.health().set_state(quadnav_msg_HEALTH_READY, goal != nullptr
                                                                 ? "waiting for state/estimate"
                                                                 : "waiting for task/goal");
          }
          // on sim time every frame is answered (the sim waits for it): the episode's first
          // frame has no state of its moment yet, and one that came before the episode's goal
          // (a reader just matched) gets the answer the first frame gets anyway
          answer_stand(frame->frame_id);
          continue;
        }
        if (waiting_for_goal.exchange(false)) {
          ctx.health().set_state(quadnav_msg_HEALTH_READY, "navigating");
        }
        const Eigen::Vector2d p_xy(est->p_world_m[0], est->p_world_m[1]);
        const double yaw = yaw_of(est->quat_world_body);
        const double v_fwd =
            std::cos(yaw) * est->v_world_mps[0] + std::sin(yaw) * est->v_world_mps[1];
        NavTaskState task;
        task.goal_world_m = {goal->goal_world_m[0], goal->goal_world_m[1]};
        task.pose = {p_xy.x(), p_xy.y(), yaw};
        task.v_forward_mps = v_fwd;
        task.episode_id = goal->episode_id;
        try {
          nav_->reseed(draw_seed(nav_seed, frame->header.stamp_ns));
          const uint64_t stalls_before = nav_->unstick().stalls_total();
          const uint64_t held_before = nav_->unstick().overridden_total();
          const NavDecision d = nav_->decide(frame->depth_m, frame->width, frame->height,
                                             frame->fov_y_deg, frame->max_range_m, task);
          nav_latency.add(d.inference_ms);
          unstick_log.add(nav_->unstick().stalls_total() - stalls_before,
                          nav_->unstick().overridden_total() - held_before);
          decided("depth");
          msg::ComCommand c{};
          c.source_frame_id = frame->frame_id;
          c.v_forward_mps = d.v_forward_mps;
          c.yaw_rate_rad_s = d.yaw_rate_rad_s;
          com_w.publish(c);
        } catch (const InputError& e) {
          not_answered("depth", frame->frame_id, "refused", e);
        } catch (const std::exception& e) {
          not_answered("depth", frame->frame_id, "not decided", e);
        }
      }
    };

    auto foothold_loop = [&] {
      set_torch_threads(s_.threads_per_net);  // per thread: see nets.hpp
      WaitSet ws(p);
      ws.attach(gray_r);
      ws.attach(ctx.shutdown_guard());
      auto frame = std::make_unique<msg::GrayFrame>();
      LastFrame last;
      EpisodeTracker episode;  // the episode's seed, from its goal
      HealthReporter::Loop loop(ctx.health(), "foothold");
      while (!ctx.shutdown().requested()) {
        ws.wait(wait);
        loop.beat();
        episode.take(foot_goal_r);
        if (!gray_r.take_latest(*frame)) continue;
        const double t = static_cast<double>(frame->header.stamp_ns) * 1e-9;
        if (skip_frame(t, frame->frame_id, last)) continue;
        last = {t, frame->frame_id};
        try {
          foothold_->reseed(draw_seed(episode.seed(), frame->header.stamp_ns));
          const FootholdDecision d = foothold_->decide(frame->pixels, frame->width, frame->height);
          foot_latency.add(d.inference_ms);
          decided("gray");
          foot_labels.add(d.label);
          msg::FootholdOffset o{};
          o.source_frame_id = frame->frame_id;
          // FR, FL from the policy; the hind feet imitate them (section 4.1)
          for (int i = 0; i < 3; ++i) {
            o.offset_m[0 + i] = d.offsets[i];
            o.offset_m[3 + i] = d.offsets[3 + i];
            o.offset_m[6 + i] = d.offsets[i];
            o.offset_m[9 + i] = d.offsets[3 + i];
          }
          for (auto& l : o.label) l = static_cast<int16_t>(d.label);
          off_w.publish(o);
        } catch (const InputError& e) {
          not_answered("gray", frame->frame_id, "refused", e);
        } catch (const std::exception& e) {
          not_answered("gray", frame->frame_id, "not decided", e);
        }
      }
    };

    warm_up(ctx);
    if (sim_clock) {
      // Lockstep pairs each frame with the state of its moment, and what the peers send is
      // volatile: an estimate sent before this process's reader is matched never arrives, and
      // a frame would then meet an older one than on a rerun. So on sim time this process is
      // READY (what a bench worker waits for) only once every stream it reads has a writer and
      // each answer it sends a reader.
      auto missing = [&] {
        std::string m;
        auto need = [&](bool wanted, int matched, const char* what) {
          if (wanted && matched < 1) m += (m.empty() ? "" : ", ") + std::string(what);
        };
        const bool foothold = s_.foothold_enabled;
        need(s_.nav_enabled, depth_r.matched(), "sensor/front_depth");
        need(foothold, gray_r.matched(), "sensor/foothold_gray");
        need(true, est_r.matched(), "state/estimate");
        need(foothold, est_foot_r.matched(), "state/estimate");
        need(true, goal_r.matched(), "task/goal");
        need(joint_r.has_value(), joint_r ? joint_r->matched() : 0, "sensor/joint_state");
        // the heuristic reads each episode's scene from its RESET, which is volatile: sent
        // before this reader matched, it is gone, and the episode would run with no offsets
        need(heuristic, control_r ? control_r->matched() : 0,
             "episode/control (the heuristic's scenes)");
        need(s_.nav_enabled, com_w.matched(), "cmd/com_velocity readers");
        need(foothold, off_w.matched(), "cmd/foothold_offset readers");
        return m;
      };
      std::string last;
      for (std::string m = missing(); !m.empty() && !ctx.shutdown().requested(); m = missing()) {
        if (m != last) {
          ctx.health().set_state(quadnav_msg_HEALTH_STARTING, "waiting for its peers: " + m);
          last = m;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
    }
    ctx.health().set_state(quadnav_msg_HEALTH_READY, "policies loaded; waiting for task/goal");
    ctx.log()->info(
        "navigation policy {}; foothold policy {}; {} Hz",
        nav_ ? fmt::format("{} px, {} actions, profile {}, commit {}, unstick {}",
                           nav_->meta().input_width, nav_->meta().classes, nav_->meta().profile,
                           nav_->meta().git_commit, to_string(s_.nav_unstick.mode))
             : std::string("off"),
        foothold_
            ? fmt::format("{} {}, nominal margin {} nats ({})", foothold_->meta().backbone,
                          foothold_->meta().profile, foothold_->rule().nominal_margin,
                          s_.foothold_rule.checkpoint_margin ? "the checkpoint's" : "configured")
        : s_.foothold_enabled && s_.foothold_mode == "fixed"
            ? fmt::format("fixed (FR {:+.3f} {:+.3f}, FL {:+.3f} {:+.3f} m)", s_.fixed_offsets[0],
                          s_.fixed_offsets[1], s_.fixed_offsets[3], s_.fixed_offsets[4])
        : foothold_rl_
            ? fmt::format("rl ({} actions, profile {}, commit {})", foothold_rl_->meta().classes,
                          foothold_rl_->meta().profile, foothold_rl_->meta().git_commit)
        : s_.foothold_enabled ? std::string("heuristic (heightmap)")
                              : std::string("off"),
        s_.rate_hz);
    std::optional<std::thread> nav_thread;
    std::optional<std::thread> foot_thread;
    auto foot = [&](const auto& loop) {
      foot_thread.emplace([&, loop] {
        lower_thread_priority(s_.foothold_nice, ctx.log());
        loop();
      });
    };
    try {
      if (nav_) nav_thread.emplace(nav_loop);
      if (foothold_) foot(foothold_loop);
      if (s_.foothold_enabled && s_.foothold_mode == "heuristic") foot(heuristic_loop);
      if (s_.foothold_enabled && s_.foothold_mode == "fixed") foot(fixed_loop);
      if (foothold_rl_) foot(rl_loop);
    } catch (...) {
      // the second thread could not start: the first is stopped and joined, not abandoned
      ctx.shutdown().request();
      if (nav_thread) nav_thread->join();
      throw;
    }
    auto next_report = std::chrono::steady_clock::now() +
                       std::chrono::milliseconds(static_cast<int64_t>(s_.stats_period_s * 1000));
    while (!ctx.shutdown().wait_for(std::chrono::milliseconds(50))) {  // wakes at the signal
      if (std::chrono::steady_clock::now() >= next_report) {
        nav_latency.report(ctx.log());
        foot_latency.report(ctx.log());
        foot_labels.report(ctx.log());
        unstick_log.report(ctx.log(), s_.nav_unstick.mode);
        next_report += std::chrono::milliseconds(static_cast<int64_t>(s_.stats_period_s * 1000));
      }
    }
    if (nav_thread) nav_thread->join();
    if (foot_thread) foot_thread->join();
    nav_latency.report(ctx.log());
    foot_latency.report(ctx.log());
    foot_labels.report(ctx.log());
    unstick_log.report(ctx.log(), s_.nav_unstick.mode);
    return kExitOk;
  }

 private:
  // A net's first passes in a process are slow (TorchScript profiles, then optimises the
  // graph). Run before READY on blank inputs, they cost the first frame of the first episode
  // nothing; a sim in lockstep would otherwise wait out that first answer. The navigation
  // policy's memory is keyed by episode, so the blank one it saw is dropped with its own id.
  void warm_up(ServiceContext& ctx) {
    constexpr int kPasses = 3;
    const auto t0 = std::chrono::steady_clock::now();
    try {
      for (int k = 0; k < kPasses; ++k) {
        if (nav_) {
          const int side = nav_->meta().input_width;
          const std::vector<float> depth(static_cast<size_t>(side) * side, 4.0f);
          NavTaskState task;
          task.goal_world_m = {3.0, 0.0};
          task.episode_id = UINT64_MAX;
          nav_->decide(depth.data(), side, side, 60.0, 4.0, task);
        }
        if (foothold_) {
          const int w = foothold_->meta().input_width, h = foothold_->meta().input_height;
          const std::vector<uint8_t> gray(static_cast<size_t>(w) * h, 128);
          foothold_->decide(gray.data(), w, h);
        }
        if (foothold_rl_) {
          const int w = foothold_rl_->meta().input_width, h = foothold_rl_->meta().input_height;
          const std::vector<uint8_t> gray(static_cast<size_t>(w) * h, 128);
          ProprioState state;
          state.body_height_m = 0.29;
          foothold_rl_->decide(gray.data(), w, h, state);
        }
      }
    } catch (const std::exception& e) {
      // not fatal: the real frames say what is wrong with them, frame by frame
      ctx.log()->warn("warming the nets up failed: {}", e.what());
      return;
    }
    ctx.log()->info(
        "nets warmed up in {:.0f} ms ({} passes each)",
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count(),
        kPasses);
  }

  Settings s_;
  std::unique_ptr<NavigationPolicy> nav_;
  std::unique_ptr<FootholdPolicy> foothold_;
  std::unique_ptr<RlFootholdPolicy> foothold_rl_;
};

}  // namespace

int main(int argc, char** argv) {
  PerceptionService body;
  return run_service(
      argc, argv,
      {"perception_service",
       "perception_service: the navigation policy (sensor/front_depth + state/estimate + "
       "task/goal -> cmd/com_velocity) and the foothold policy (sensor/foothold_gray -> "
       "cmd/foothold_offset), in parallel at up to rate_hz (13). Outputs carry the frame id they "
       "came from. Config keys: nav_model, foothold_model, foothold_rl_model (checkpoints; default "
       "the shipped ones in <bin>/../share/quadnav/models or $QUADNAV_DATA_DIR/models), "
       "foothold_enabled, foothold_mode (policy | heuristic | rl: the RL "
       "baseline, which also reads sensor/joint_state | fixed: the offsets foothold_fixed_fr_x_m, "
       "foothold_fixed_fr_y_m, foothold_fixed_fl_x_m, foothold_fixed_fl_y_m for every frame), "
       "foothold_rule (most_likely | collision_free: the class most likely to step free, the "
       "exploration draw's share divided out), foothold_nominal_margin (how far another class "
       "must beat the no-adaptation class; default the checkpoint's), nav_enabled, nav_actions "
       "(sample | most_likely), nav_temperature, nav_unstick (off | hold | back: what the "
       "commands of a robot that has stalled become), nav_unstick_window, "
       "nav_unstick_progress_m, nav_unstick_hold, nav_unstick_back, rate_hz, input_noise, "
       "output_noise (the "
       "paper's 0.01), threads_per_net, foothold_nice, stats_period_s. See docs/perception.md."},
      body);
}

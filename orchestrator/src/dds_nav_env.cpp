#include "quadnav/orchestrator/dds_nav_env.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include <fmt/format.h>

#include "quadnav/services/dds.hpp"
#include "quadnav/services/dds_config.hpp"
#include "quadnav/services/logging.hpp"
#include "quadnav/sim/scene_generator.hpp"
#include "quadnav/sim/scene_io.hpp"

namespace quadnav::orchestrator {

namespace {

using Clock = std::chrono::steady_clock;

double yaw_of(const double (&q)[4]) {
  return std::atan2(2.0 * (q[0] * q[3] + q[1] * q[2]), 1.0 - 2.0 * (q[2] * q[2] + q[3] * q[3]));
}

uint64_t mix(uint64_t& s) {
  uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

}  // namespace

int bodies_touched(const std::vector<std::string>& contacts) {
  std::set<std::string> bodies;
  for (const std::string& c : contacts) bodies.insert(c.substr(c.find(':') + 1));
  return static_cast<int>(bodies.size());
}

std::string sim_nav_env_config(sim::RobotKind robot) {
  if (robot == sim::RobotKind::kConcrete) {
    return "robot: concrete\nmode: lockstep\nclock: sim\nautostart: false\n"
           // the trainer's updates hold the sim, and the controller waits on the sim longer
           // still (its stale_state_ms is at most a minute)
           "lockstep_timeout_ms: 50000\n"
           "nav_latency_ms: 12\n"  // the paper's, as the benchmark runs it
           "clock_rate_hz: 1\n"
           "foothold_camera:\n  rate_hz: 0.1\n";
  }
  return "robot: abstract\nmode: lockstep\nclock: sim\nautostart: false\n"
         // the trainer's updates hold the sim: it waits for the next command up to a minute
         "lockstep_timeout_ms: 60000\n"
         "nav_latency_ms: 2\n"  // one tick: the sim holds each frame for its command
         "ground_truth_rate_hz: 500\n"
         "imu_rate_hz: 1\nclock_rate_hz: 1\n"
         "foothold_camera:\n  rate_hz: 0.1\n";
}

std::string controller_nav_env_config() {
  return "clock: sim\nestimator: ground_truth\nstale_state_ms: 60000\n";
}

struct DdsNavEnv::Io {
  explicit Io(const DdsNavEnvOptions& o)
      : log(services::make_logger(fmt::format("dds-env-{}", o.domain), spdlog::level::warn)),
        rejects(log),
        p(o.domain, services::resolve_dds_config(o.dds_config)),
        control_t(p),
        status_t(p),
        event_t(p),
        truth_t(p),
        depth_t(p),
        com_t(p),
        control_w(p, control_t, stamp),
        com_w(p, com_t, stamp),
        status_r(p, status_t, &rejects),
        event_r(p, event_t, &rejects),
        truth_r(p, truth_t, &rejects),
        depth_r(p, depth_t, &rejects),
        ws(p) {
    ws.attach(depth_r);
    ws.attach(truth_r);
    ws.attach(status_r);
  }
  services::Logger log;
  services::RejectLog rejects;
  services::Participant p;
  services::HeaderStamp stamp{"quadnav-train", nullptr};
  services::Topic<msg::EpisodeControl> control_t;
  services::Topic<msg::EpisodeStatus> status_t;
  services::Topic<msg::EpisodeEvent> event_t;
  services::Topic<msg::GroundTruth> truth_t;
  services::Topic<msg::DepthFrame> depth_t;
  services::Topic<msg::ComCommand> com_t;
  services::Writer<msg::EpisodeControl> control_w;
  services::Writer<msg::ComCommand> com_w;
  services::Reader<msg::EpisodeStatus> status_r;
  services::Reader<msg::EpisodeEvent> event_r;
  services::Reader<msg::GroundTruth> truth_r;
  services::Reader<msg::DepthFrame> depth_r;
  services::WaitSet ws;
  std::unique_ptr<msg::DepthFrame> frame = std::make_unique<msg::DepthFrame>();
  std::unique_ptr<msg::DepthFrame> scratch = std::make_unique<msg::DepthFrame>();
  msg::GroundTruth truth{};
  /// CONTACT_HELD events not yet charged to a step: (stamp of their frame, body touched)
  std::vector<std::pair<int64_t, std::string>> held;
  int touched = 0;  ///< bodies touched in the period that ended at the current frame
};

DdsNavEnv::DdsNavEnv(const perception::NavEnvConfig& config, uint64_t seed,
                     DdsNavEnvOptions options, uint64_t first_scene_seed, uint64_t scene_seed_count)
    : config_(config),
      options_(std::move(options)),
      io_(std::make_unique<Io>(options_)),
      shadow_(config, seed ^ 0xd0d0ULL),
      rng_state_(seed),
      first_scene_seed_(first_scene_seed),
      scene_seed_count_(std::max<uint64_t>(1, scene_seed_count)) {
  std::filesystem::create_directories(options_.work_dir);
  episode_id_ = (static_cast<uint64_t>(options_.domain) << 32) + 1;
  // a control sample written before the service's reader matched would be lost
  Io& io = *io_;
  const auto deadline = Clock::now() + options_.timeout;
  while (io.control_w.matched() < 1 || io.com_w.matched() < 1 || io.status_r.matched() < 1 ||
         io.depth_r.matched() < 1 || io.truth_r.matched() < 1 || io.event_r.matched() < 1) {
    if (Clock::now() > deadline) {
      fail(fmt::format("no sim_service answered within {} ms", options_.timeout.count()));
    }
    if (options_.dead) {
      if (const std::string d = options_.dead(); !d.empty()) fail(d);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

DdsNavEnv::~DdsNavEnv() = default;

void DdsNavEnv::fail(const std::string& what) const {
  std::string why = what;
  if (options_.dead) {
    if (const std::string d = options_.dead(); !d.empty() && d != what) why += ": " + d;
  }
  throw std::runtime_error(
      fmt::format("DDS training environment on domain {}: {}", options_.domain, why));
}

void DdsNavEnv::new_episode() {
  Io& io = *io_;
  msg::EpisodeControl stop{};
  stop.episode_id = episode_id_;
  stop.command = quadnav_msg_EPISODE_STOP;
  io.control_w.publish(stop);

  scene_seed_ =
      perception::draw_training_scene_seed(rng_state_, first_scene_seed_, scene_seed_count_);
  sim::GeneratorOptions opt;
  opt.seed = scene_seed_;
  opt.dynamic = static_cast<double>(mix(rng_state_) >> 11) * 0x1.0p-53 < config_.dynamic_share;
  const sim::Scene scene = sim::generate_scene(opt);
  const auto path = options_.work_dir / fmt::format("domain{}.scene.yaml", options_.domain);
  sim::write_scene(scene, path);
  sim::Scene still = scene;
  still.movers.clear();  // the planner's probes see the furniture, not where people were
  shadow_.reset(still);
  goal_m_ = scene.goal_m;

  ++episode_id_;
  msg::EpisodeControl c{};
  c.episode_id = episode_id_;
  c.command = quadnav_msg_EPISODE_RESET;
  c.model = options_.robot == sim::RobotKind::kConcrete ? quadnav_msg_ROBOT_CONCRETE
                                                        : quadnav_msg_ROBOT_ABSTRACT;
  services::set_field(c.scene_path, path.string());
  c.seed = mix(rng_state_);
  c.max_duration_s = config_.max_steps * config_.action_period_s + 10.0;
  io.control_w.publish(c);
  const auto deadline = Clock::now() + options_.timeout;
  msg::EpisodeStatus st{};
  for (bool ready = false; !ready;) {
    if (Clock::now() > deadline) fail(fmt::format("no reset of episode {}", episode_id_));
    if (options_.dead) {
      if (const std::string d = options_.dead(); !d.empty()) fail(d);
    }
    io.ws.wait(std::chrono::milliseconds(100));
    while (io.status_r.take(st)) {
      if (st.episode_id != episode_id_) continue;
      if (st.state == quadnav_msg_EPISODE_FAILED) {
        fail("reset refused: " + std::string(services::field_view(st.reason)));
      }
      ready |= st.state == quadnav_msg_EPISODE_READY;
    }
  }
  // what is left from the previous episode goes; the frame after START opens this one
  msg::GroundTruth gt{};
  while (io.truth_r.take(gt)) {
  }
  msg::EpisodeEvent ev{};
  while (io.event_r.take(ev)) {
  }
  io.held.clear();
  while (io.depth_r.take(*io.scratch)) {
  }
  const uint64_t before = io.frame->frame_id;
  stuck_ = StuckDetector();
  ended_.clear();
  fell_ = false;
  c.command = quadnav_msg_EPISODE_START;
  io.control_w.publish(c);
  wait_for_frame(before);
  v_forward_mps_ = 0.0;  // at rest, as NavEnv begins
  steps_ = 0;
  path_m_ = 0.0;
  memory_.reset();
  d_prev_m_ = shadow_.geodesic_at(pose_.head<2>());
  d_start_m_ = scene.geodesic_m > 0.0 ? scene.geodesic_m : d_prev_m_;
  io.touched = 0;
}

void DdsNavEnv::take_events() {
  Io& io = *io_;
  msg::EpisodeEvent ev{};
  while (io.event_r.take(ev)) {
    if (ev.episode_id != episode_id_) continue;
    const std::string other(services::field_view(ev.other));
    const double t_s = static_cast<double>(ev.header.stamp_ns) * 1e-9;
    if (ev.kind == quadnav_msg_EVENT_CONTACT_HELD) {
      io.held.emplace_back(ev.header.stamp_ns, other);
      stuck_.collision(t_s, other);  // a contact that lasts starts once, as the benchmark sees
    } else if (ev.kind == quadnav_msg_EVENT_COLLISION) {
      stuck_.collision(t_s, other);
    } else if (ev.kind == quadnav_msg_EVENT_FALL) {
      fell_ = true;
      if (ended_.empty()) ended_ = fmt::format("fell at {:.2f} s", t_s);
    }
  }
}

// the next depth frame after `after_frame_id`, with the ground truth of its tick (or the next)
void DdsNavEnv::wait_for_frame(uint64_t after_frame_id) {
  Io& io = *io_;
  const auto deadline = Clock::now() + options_.timeout;
  bool have_frame = false;
  bool have_truth = false;
  msg::GroundTruth gt{};
  // Frames are best effort, and a reliable command can still miss a reader not yet matched
  // (a sim just restarted). The sim sends a frame whose answer it still waits for
  // again every 500 ms: a frame lost on its way here comes again, and one that comes again
  // after it was answered says the answer was lost, so it is answered again, naming that frame.
  // (Until 2026-12-25 this side sent its command after 300 ms as the answer to the next frame
  // too; on a loaded machine that frame was merely late, and the controller could apply the
  // old command for the step the policy had chosen a new one for.)
  // a fall ends the episode: no frame after it is waited for (a fallen robot's controller can
  // send joint commands the sim refuses; the sim steps on with its last command, but a sim
  // that did not would send no more frames)
  while ((!have_frame || !have_truth) && !fell_) {
    if (Clock::now() > deadline) {
      fail(fmt::format("no {} after frame {} within {} ms",
                       have_frame ? "state/ground_truth" : "sensor/front_depth", after_frame_id,
                       options_.timeout.count()));
    }
    if (options_.dead) {
      if (const std::string d = options_.dead(); !d.empty()) fail(d);
    }
    io.ws.wait(std::chrono::milliseconds(20));
    take_events();
    while (!have_frame && io.depth_r.take(*io.scratch)) {
      if (io.scratch->frame_id > after_frame_id) {
        std::swap(io.frame, io.scratch);
        have_frame = true;
      } else if (pending_command_ && io.scratch->frame_id == pending_command_->source_frame_id) {
        io.com_w.publish(*pending_command_);  // the sim sent it again: the answer was lost
      }
    }
    while (io.truth_r.take(gt)) {
      io.truth = gt;
      have_truth = have_frame && gt.header.stamp_ns >= io.frame->header.stamp_ns;
    }
    if (have_frame && !have_truth && io.truth.header.stamp_ns >= io.frame->header.stamp_ns) {
      have_truth = true;
    }
  }
  // the service sends a frame's contacts just before the frame; any still in flight are taken
  // now, and one that comes later still is charged to the next step rather than lost
  take_events();
  std::vector<std::string> contacts;
  // a fall that ended the wait charges the contacts up to the newest ground truth, not lost
  const int64_t stamp = fell_ && !have_frame
                            ? std::max(io.frame->header.stamp_ns, io.truth.header.stamp_ns)
                            : io.frame->header.stamp_ns;
  std::erase_if(io.held, [&](const auto& h) {
    if (h.first > stamp) return false;
    contacts.push_back(h.second);
    return true;
  });
  io.touched = bodies_touched(contacts);
  pose_ = {io.truth.p_world_m[0], io.truth.p_world_m[1], yaw_of(io.truth.quat_world_body)};
  if (options_.robot == sim::RobotKind::kConcrete && ended_.empty()) {
    ended_ = stuck_.update(static_cast<double>(stamp) * 1e-9, pose_.head<2>());
  }
}

void DdsNavEnv::send(int action, const perception::NavActionGrid& actions) {
  if (action < 0 || action >= actions.size()) {
    throw std::out_of_range(
        fmt::format("navigation action {} outside 0..{}", action, actions.size() - 1));
  }
  msg::ComCommand c{};
  c.source_frame_id = io_->frame->frame_id;
  c.v_forward_mps = actions.v_mps(action);
  c.yaw_rate_rad_s = actions.yaw_rad_s(action);
  io_->com_w.publish(c);
  pending_command_ = c;
  memory_.record(pose_, c.v_forward_mps, c.yaw_rate_rad_s);
  pending_action_ = action;
  pending_actions_ = &actions;
}

perception::NavStep DdsNavEnv::receive() {
  if (pending_actions_ == nullptr) throw std::logic_error("DdsNavEnv::receive without send");
  const double v = pending_actions_->v_mps(pending_action_);
  pending_actions_ = nullptr;
  const Eigen::Vector3d pose_before = pose_;
  const Eigen::Vector2d before = pose_.head<2>();
  const int64_t before_ns = io_->truth.header.stamp_ns;
  wait_for_frame(io_->frame->frame_id);
  pending_command_.reset();
  const Eigen::Vector2d after = pose_.head<2>();
  const double moved = (after - before).norm();
  // over the poses' sim time: a lost frame makes the period between two decisions longer
  const double dt_s = static_cast<double>(io_->truth.header.stamp_ns - before_ns) * 1e-9;
  v_forward_mps_ =
      perception::nav_speed_input(pose_before, pose_, dt_s > 0.0 ? dt_s : config_.action_period_s);
  path_m_ += moved;
  const bool blocked = std::abs(v) > 1e-6 && moved < 0.25 * std::abs(v) * config_.action_period_s;
  ++steps_;
  double d = shadow_.geodesic_at(after);
  if (!std::isfinite(d)) d = d_prev_m_ + moved;  // off the map: no gain
  perception::NavStep s =
      perception::score_nav_step(config_.reward, d, &d_prev_m_, after, goal_m_, io_->touched,
                                 blocked, steps_, config_.max_steps);
  if (!ended_.empty()) {
    // a fall or 15 s held still: the benchmark's crash, a failure with nothing more to earn
    // (not a step limit: the state it ended in is not bootstrapped)
    s.done = true;
    s.timeout = false;
    if (!s.success) s.reward += static_cast<float>(config_.reward.crash_reward);
  }
  if (s.done) {
    msg::EpisodeControl stop{};
    stop.episode_id = episode_id_;
    stop.command = quadnav_msg_EPISODE_STOP;
    io_->control_w.publish(stop);
  }
  return s;
}

void DdsNavEnv::observe(float* depth, float* task) {
  const msg::DepthFrame& f = *io_->frame;
  if (f.width != f.height || f.width % config_.depth_size != 0) {
    fail(fmt::format("depth frame is {}x{}; the policy takes {} px or a multiple", f.width,
                     f.height, config_.depth_size));
  }
  perception::depth_observation(f.depth_m, f.width, config_.depth_size, depth);
  const Eigen::Vector2d rel = goal_m_ - pose_.head<2>();
  const double c = std::cos(pose_.z());
  const double s = std::sin(pose_.z());
  const Eigen::Vector2d body(c * rel.x() + s * rel.y(), -s * rel.x() + c * rel.y());
  const auto t = perception::task_observation(body, v_forward_mps_);
  std::copy(t.begin(), t.end(), task);
  if (perception::nav_memory_draws_map(config_.memory) ||
      config_.teacher == perception::NavTeacher::kSeen) {
    memory_.see(pose_, f.depth_m, f.width, f.height, f.fov_y_deg, f.max_range_m);
  }
  memory_.write_task(config_.memory, pose_, goal_m_, task + perception::kNavTaskDims);
}

int DdsNavEnv::expert(const perception::NavActionGrid& actions) const {
  // the shadow holds the scene; the map is the one drawn from the service's frames
  return shadow_.expert_at(
      pose_, actions, config_.teacher == perception::NavTeacher::kSeen ? &memory_.map() : nullptr);
}

}  // namespace quadnav::orchestrator

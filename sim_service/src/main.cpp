// sim_service: the simulated world on DDS. Steps a SimWorld (Bullet physics of the robot in a
// scene, Embree cameras) and publishes what a robot's drivers would: clock, joint state, IMU,
// both cameras, ground truth, collision and fall events. Applies cmd/joint (concrete robot) or
// cmd/com_velocity (abstract box); resets to a scene on episode/control.

#include <algorithm>
#include <cmath>
#include <deque>
#include <filesystem>
#include <memory>
#include <optional>
#include <thread>

#include "quadnav/services/service_app.hpp"
#include "quadnav/sim/joint_commands.hpp"
#include "quadnav/sim/scene_generator.hpp"
#include "quadnav/sim/scene_io.hpp"
#include "quadnav/sim/sim_config.hpp"
#include "quadnav/sim/sim_world.hpp"

namespace {

using namespace quadnav;
using namespace quadnav::services;
using namespace quadnav::sim;

// lockstep: how long the sim waits for a perception answer before it sends the frame again
constexpr auto kFrameResendPeriod = std::chrono::milliseconds(500);
// the longest single wait of the step loop, which beats its health Loop after each
constexpr auto kWaitSlice = std::chrono::milliseconds(100);
// lockstep: how long an episode's start waits for the peers' readers and writers to match
constexpr auto kPeerMatchWait = std::chrono::milliseconds(3000);

// topics and their samples, allocated once
struct Io {
  explicit Io(ServiceContext& ctx)
      : p(ctx.participant()),
        clock_t(p),
        joint_t(p),
        imu_t(p),
        depth_t(p),
        gray_t(p),
        truth_t(p),
        status_t(p),
        event_t(p),
        goal_t(p),
        jcmd_t(p),
        com_t(p),
        offset_t(p),
        control_t(p),
        clock_w(p, clock_t, ctx.stamp()),
        joint_w(p, joint_t, ctx.stamp()),
        imu_w(p, imu_t, ctx.stamp()),
        depth_w(p, depth_t, ctx.stamp()),
        gray_w(p, gray_t, ctx.stamp()),
        truth_w(p, truth_t, ctx.stamp()),
        status_w(p, status_t, ctx.stamp()),
        event_w(p, event_t, ctx.stamp()),
        goal_w(p, goal_t, ctx.stamp()),
        jcmd_r(p, jcmd_t, &ctx.rejects()),
        com_r(p, com_t, &ctx.rejects()),
        offset_r(p, offset_t, &ctx.rejects()),
        control_r(p, control_t, &ctx.rejects()),
        commands(p),
        idle(p),
        answers(p),
        depth(std::make_unique<msg::DepthFrame>()),
        gray(std::make_unique<msg::GrayFrame>()) {
    commands.attach(jcmd_r);
    commands.attach(ctx.shutdown_guard());
    idle.attach(control_r);
    idle.attach(ctx.shutdown_guard());
    answers.attach(com_r);
    answers.attach(offset_r);
    answers.attach(control_r);
    answers.attach(ctx.shutdown_guard());
  }
  Participant& p;
  Topic<msg::Clock> clock_t;
  Topic<msg::JointState> joint_t;
  Topic<msg::Imu> imu_t;
  Topic<msg::DepthFrame> depth_t;
  Topic<msg::GrayFrame> gray_t;
  Topic<msg::GroundTruth> truth_t;
  Topic<msg::EpisodeStatus> status_t;
  Topic<msg::EpisodeEvent> event_t;
  Topic<msg::NavGoal> goal_t;
  Topic<msg::JointCommand> jcmd_t;
  Topic<msg::ComCommand> com_t;
  Topic<msg::FootholdOffset> offset_t;
  Topic<msg::EpisodeControl> control_t;
  Writer<msg::Clock> clock_w;
  Writer<msg::JointState> joint_w;
  Writer<msg::Imu> imu_w;
  Writer<msg::DepthFrame> depth_w;
  Writer<msg::GrayFrame> gray_w;
  Writer<msg::GroundTruth> truth_w;
  Writer<msg::EpisodeStatus> status_w;
  Writer<msg::EpisodeEvent> event_w;
  Writer<msg::NavGoal> goal_w;
  Reader<msg::JointCommand> jcmd_r;
  Reader<msg::ComCommand> com_r;
  Reader<msg::FootholdOffset> offset_r;
  Reader<msg::EpisodeControl> control_r;
  // A reader wakes its waitset for as long as it holds a sample not yet taken, so each wait
  // watches only what it takes: a cmd/joint left unread while the episode is stopped, or an
  // episode/control left for the next tick while a command is awaited, would otherwise turn
  // the wait into a spin on a core.
  WaitSet commands;  ///< cmd/joint: lockstep with the controller
  WaitSet idle;      ///< episode/control: stopped, awaiting a reset or start
  WaitSet answers;   ///< perception's answers and episode/control: lockstep with perception
  std::unique_ptr<msg::DepthFrame> depth;
  std::unique_ptr<msg::GrayFrame> gray;
};

void copy_quat(const Eigen::Quaterniond& q, double (&out)[4]) {
  out[0] = q.w();
  out[1] = q.x();
  out[2] = q.y();
  out[3] = q.z();
}

class SimService final : public ServiceBody {
 public:
  void configure(const Config& config) override {
    cfg_ = read_sim_config(config);
    if (cfg_.world.robot == RobotKind::kConcrete) {
      const std::string urdf =
          cfg_.urdf_path.empty() ? find_data_file("robots/mini_cheetah.urdf") : cfg_.urdf_path;
      try {
        model_ = load_urdf(urdf);
      } catch (const UrdfError& e) {
        throw ConfigError(config.where("urdf") + ": " + e.what());
      }
      // joint states and commands carry 3 joints a leg; another robot would have every state
      // rejected downstream (fewer) or its commands read past their arrays (more)
      if (model_->actuated.size() != static_cast<size_t>(msg::kNumJoints)) {
        throw ConfigError(fmt::format(
            "{}: {} has {} revolute joints; quadnav's joint states and commands carry {} (3 a "
            "leg)",
            config.where("urdf"), urdf, model_->actuated.size(), msg::kNumJoints));
      }
      // checked here, so --check refuses it too (SimWorld would, after DDS is up)
      if (cfg_.world.initial_q_rad.size() != model_->actuated.size()) {
        throw ConfigError(fmt::format("{}: {} joint angles, but the robot has {} joints",
                                      config.where("initial_q_rad"),
                                      cfg_.world.initial_q_rad.size(), model_->actuated.size()));
      }
      for (size_t j = 0; j < model_->actuated.size(); ++j) {
        const LinkSpec& link = model_->links[static_cast<size_t>(model_->actuated[j])];
        const double q = cfg_.world.initial_q_rad[j];
        if (link.lower_rad < link.upper_rad && (q < link.lower_rad || q > link.upper_rad)) {
          throw ConfigError(fmt::format("{}: angle {} ({}) is {} rad, outside its limits [{}, {}]",
                                        config.where("initial_q_rad"), j, link.joint_name, q,
                                        link.lower_rad, link.upper_rad));
        }
      }
    }
    if (!cfg_.scene_path.empty()) {
      try {
        default_scene_ = read_scene(cfg_.scene_path);
      } catch (const std::exception& e) {
        throw ConfigError(config.where("scene") + ": " + e.what());
      }
    }
  }

  int run(ServiceContext& ctx) override {
    ctx_ = &ctx;
    io_ = std::make_unique<Io>(ctx);
    // a refused joint command (a NaN, a joint speed past 500 rad/s: a fallen robot's flailing
    // legs) still answers its tick: lockstep steps on with the last command at once rather than
    // wait lockstep_timeout_ms for an answer that will not come (taken on this thread)
    io_->jcmd_r.on_rejected([this](const msg::JointCommand& c) {
      // one answering a state not sent this episode (a late answer to the last one's higher
      // ticks) answers nothing here
      if (world_ && c.tick > world_->tick()) return;
      refused_.push_back(c.tick);
      if (refused_.size() > kInboxSize) refused_.pop_front();
    });
    world_ = std::make_unique<SimWorld>(cfg_.world, model_);
    if (cfg_.autostart) {
      if (!default_scene_) {
        GeneratorOptions options;
        options.seed = cfg_.scene_seed;
        options.dynamic = cfg_.dynamic;
        default_scene_ = generate_scene(options);
      }
      start_episode(*default_scene_, cfg_.episode_seed, 0);
      // as after a reset: STOP then START resumes it, and the lockstep log measures from here
      world_ready_ = true;
      wall_ = WallShare{std::chrono::steady_clock::now(), {}, {}, world_->time_s()};
      running_ = true;
      publish_status(quadnav_msg_EPISODE_RUNNING, "autostart");
    }
    ctx.health().set_role(sim_role(cfg_.mode, cfg_.nav_latency_ms, cfg_.foothold_latency_ms,
                                   cfg_.actuation_delay_ticks));
    ctx.health().set_state(quadnav_msg_HEALTH_READY,
                           cfg_.mode == StepMode::kLockstep ? "lockstep" : "realtime");
    HealthReporter::Loop loop(ctx.health(), "step");
    loop_ = &loop;
    struct Forget {
      HealthReporter::Loop*& loop;
      ~Forget() { loop = nullptr; }
    } forget{loop_};
    auto next_tick = std::chrono::steady_clock::now();
    while (!ctx.shutdown().requested()) {
      loop.beat();
      handle_control();
      if (!running_) {
        io_->idle.wait(std::chrono::milliseconds(50));
        continue;
      }
      const bool lockstep =
          cfg_.world.robot == RobotKind::kConcrete && cfg_.mode == StepMode::kLockstep;
      // with a one-tick delay, state k goes out only once the answer to k - 1 is in, so the
      // controller never has two states waiting (its reader keeps the last one only)
      if (lockstep && cfg_.actuation_delay_ticks == 1) wait_for_command();
      // the perception answers due at this tick are in before its joint state goes out, which
      // names them (com_frame, foothold_frame): the controller applies them at this very tick
      drain_perception();
      if (cfg_.mode == StepMode::kLockstep) wait_for_perception();
      if (ctx.shutdown().requested()) break;
      if (!running_) continue;  // stopped or reset while it waited
      publish_sensors();
      if (cfg_.world.robot == RobotKind::kConcrete) {
        if (lockstep && cfg_.actuation_delay_ticks == 0) wait_for_command();
        apply_joint_command();
      }
      const StepResult r = world_->step();
      ctx.clock().advance_to(static_cast<int64_t>(std::llround(world_->time_s() * 1e9)));
      publish_events(r);
      if (cfg_.mode == StepMode::kRealtime) {
        next_tick +=
            std::chrono::nanoseconds(static_cast<int64_t>(cfg_.world.physics.step_s * 1e9));
        const auto now = std::chrono::steady_clock::now();
        if (next_tick < now - std::chrono::milliseconds(100))
          next_tick = now;  // fell behind: resync
        std::this_thread::sleep_until(next_tick);
      }
    }
    return kExitOk;
  }

 private:
  void start_episode(const Scene& scene, uint64_t seed, uint64_t episode_id) {
    world_->reset(scene, seed);
    episode_seed_ = seed;
    episode_id_ = episode_id;
    episode_events_ = 0;
    next_front_s_ = 0.0;
    next_foothold_s_ = 0.0;
    episode_front_frame_ = front_frames_;
    episode_foothold_frame_ = foothold_frames_;
    next_imu_s_ = 0.0;
    next_truth_s_ = 0.0;
    next_clock_s_ = 0.0;
    last_command_tick_ = UINT64_MAX;
    last_command_world_tick_ = 0;
    if (damping_) ctx_->health().set_state(quadnav_msg_HEALTH_READY, "new episode");
    damping_ = false;
    // commands still unread answer the last episode's joint states: its ticks ran higher than
    // this one's will for a while, and realtime takes the highest tick
    msg::JointCommand stale{};
    while (io_->jcmd_r.take(stale)) {
    }
    inbox_.clear();
    refused_.clear();
    held_.clear();
    ctx_->clock().reset();
    publish_goal();
    ctx_->log()->info(
        "episode {}: scene seed {} ({} objects, {} movers), start ({:.2f}, {:.2f}), goal ({:.2f}, "
        "{:.2f}), geodesic {:.2f} m",
        episode_id, scene.seed, scene.objects.size(), scene.movers.size(), scene.start_m.x(),
        scene.start_m.y(), scene.goal_m.x(), scene.goal_m.y(), scene.geodesic_m);
  }

  void handle_control() {
    msg::EpisodeControl c{};
    while (io_->control_r.take(c)) {
      switch (c.command) {
        case quadnav_msg_EPISODE_RESET:
          reset_from(c);
          break;
        case quadnav_msg_EPISODE_START:
          if (world_ready_) {
            if (cfg_.mode == StepMode::kLockstep) await_lockstep_peers();
            running_ = true;
            wall_ = WallShare{std::chrono::steady_clock::now(), {}, {}, world_->time_s()};
            publish_status(quadnav_msg_EPISODE_RUNNING, "started");
          } else {
            publish_status(quadnav_msg_EPISODE_FAILED, "start before a successful reset");
          }
          break;
        case quadnav_msg_EPISODE_STOP:
          if (running_) log_wall_share();
          running_ = false;
          publish_status(quadnav_msg_EPISODE_IDLE, "stopped");
          break;
      }
    }
  }

  // Lockstep waits on the controller and perception for every tick and frame, and what it
  // sends them is volatile: a sample written before a peer's reader is matched never reaches
  // it, and the sim would then wait out its lockstep timeout. Processes started together
  // (a bench worker set) may still be matching each other when the first episode starts, so
  // the first tick waits, briefly, until each writer the sim waits on has a reader.
  void await_lockstep_peers() {
    const bool concrete = cfg_.world.robot == RobotKind::kConcrete;
    auto missing = [&] {
      std::string m;
      auto need = [&](bool wanted, int matched, const char* what) {
        if (wanted && matched < 1) m += (m.empty() ? "" : ", ") + std::string(what);
      };
      need(concrete, io_->joint_w.matched(), "sensor/joint_state (controller_service)");
      need(concrete, io_->jcmd_r.matched(), "cmd/joint (controller_service)");
      need(cfg_.nav_latency_ms > 0.0, io_->depth_w.matched(), "sensor/front_depth (perception)");
      need(cfg_.nav_latency_ms > 0.0, io_->com_r.matched(), "cmd/com_velocity (perception)");
      need(cfg_.foothold_latency_ms > 0.0, io_->gray_w.matched(),
           "sensor/foothold_gray (perception)");
      need(cfg_.foothold_latency_ms > 0.0, io_->offset_r.matched(),
           "cmd/foothold_offset (perception)");
      return m;
    };
    const auto deadline = std::chrono::steady_clock::now() + kPeerMatchWait;
    std::string m = missing();
    while (!m.empty() && std::chrono::steady_clock::now() < deadline &&
           !ctx_->shutdown().requested()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      beat();
      m = missing();
    }
    if (!m.empty()) {
      ctx_->log()->warn("lockstep: nobody reads or writes {} after {} ms; starting anyway", m,
                        kPeerMatchWait.count());
    }
  }

  void reset_from(const msg::EpisodeControl& c) {
    running_ = false;
    const RobotKind asked =
        c.model == quadnav_msg_ROBOT_ABSTRACT ? RobotKind::kAbstract : RobotKind::kConcrete;
    episode_id_ = c.episode_id;
    episode_events_ = 0;
    if (asked != cfg_.world.robot) {
      fail_reset(fmt::format("this sim_service runs the {} robot; restart it with robot: {}",
                             cfg_.world.robot == RobotKind::kConcrete ? "concrete" : "abstract",
                             asked == RobotKind::kConcrete ? "concrete" : "abstract"));
      return;
    }
    try {
      const Scene scene = read_scene(std::string(field_view(c.scene_path)));
      start_episode(scene, c.seed, c.episode_id);
      world_ready_ = true;
      publish_status(quadnav_msg_EPISODE_READY, "reset");
    } catch (const std::exception& e) {
      fail_reset(e.what());
    }
  }

  void fail_reset(const std::string& why) {
    world_ready_ = false;
    ctx_->log()->error("episode {}: reset failed: {}", episode_id_, why);
    publish_status(quadnav_msg_EPISODE_FAILED, why);
    msg::EpisodeEvent e{};
    e.episode_id = episode_id_;
    e.kind = quadnav_msg_EVENT_RESET_FAILED;
    set_field(e.other, why);
    publish_event(e);
  }

  void publish_goal() {
    msg::NavGoal g{};
    g.episode_id = episode_id_;
    g.seed = episode_seed_;
    g.goal_world_m[0] = world_->goal_m().x();
    g.goal_world_m[1] = world_->goal_m().y();
    io_->goal_w.publish(g);
  }

  void publish_status(quadnav_msg_EpisodeState state, const std::string& reason) {
    msg::EpisodeStatus s{};
    s.episode_id = episode_id_;
    s.state = state;
    s.tick = world_ ? world_->tick() : 0;
    set_field(s.reason, reason);
    io_->status_w.publish(s);
  }

  void publish_sensors() {
    const double t = world_->time_s();
    const uint64_t tick = world_->tick();
    if (t + 1e-9 >= next_clock_s_) {
      next_clock_s_ += 1.0 / cfg_.clock_rate_hz;
      msg::Clock clock{};
      clock.tick = tick;
      clock.sim_time_ns = static_cast<int64_t>(std::llround(t * 1e9));
      clock.step_ns = static_cast<int64_t>(std::llround(cfg_.world.physics.step_s * 1e9));
      io_->clock_w.publish(clock);
    }
    // the state before the joint state of the same tick: a controller on ground truth, woken by
    // the joint state, finds the state of its moment already in
    const uint64_t com_frame = frame_due(cfg_.nav_latency_ms, front_frames_, front_frame_tick_,
                                         episode_front_frame_, nav_received_);
    if (t + 1e-9 >= next_truth_s_) {
      next_truth_s_ += 1.0 / cfg_.ground_truth_rate_hz;
      publish_truth(com_frame);
    }
    if (cfg_.world.robot == RobotKind::kConcrete) {
      msg::JointState js{};
      js.tick = tick;
      const bool lockstep_answers = cfg_.mode == StepMode::kLockstep;
      js.com_named = lockstep_answers && cfg_.nav_latency_ms > 0.0;
      js.foothold_named = lockstep_answers && cfg_.foothold_latency_ms > 0.0;
      js.com_frame = com_frame;
      js.foothold_frame =
          frame_due(cfg_.foothold_latency_ms, foothold_frames_, foothold_frame_tick_,
                    episode_foothold_frame_, foothold_received_);
      // taken below, after the joint state: the controller sends the frame's estimate meanwhile
      js.frame_taken = t + 1e-9 >= next_front_s_ || t + 1e-9 >= next_foothold_s_;
      js.joint_count = static_cast<uint8_t>(world_->joint_count());
      const auto q = world_->joint_q();
      const auto dq = world_->joint_dq();
      for (int j = 0; j < world_->joint_count() && j < msg::kNumJoints; ++j) {
        js.q_rad[j] = q[j];
        js.dq_rad_s[j] = dq[j];
        js.tau_nm[j] = world_->joint_tau()[j];
      }
      io_->joint_w.publish(js);
    }
    if (t + 1e-9 >= next_imu_s_) {
      next_imu_s_ += 1.0 / cfg_.imu_rate_hz;
      const ImuReading r = world_->imu();
      msg::Imu imu{};
      for (int i = 0; i < 3; ++i) {
        imu.accel_body_mps2[i] = r.accel_body_mps2[i];
        imu.gyro_body_rad_s[i] = r.gyro_body_rad_s[i];
      }
      copy_quat(r.orientation, imu.quat_world_body);
      io_->imu_w.publish(imu);
    }
    if (t + 1e-9 >= next_front_s_) {
      next_front_s_ += 1.0 / cfg_.world.front.rate_hz;
      const CameraIntrinsics& in = cfg_.world.front.intrinsics;
      msg::DepthFrame& d = *io_->depth;
      d.frame_id = ++front_frames_;
      front_frame_tick_ = tick;
      d.width = static_cast<uint16_t>(in.width);
      d.height = static_cast<uint16_t>(in.height);
      d.fov_y_deg = static_cast<float>(in.fov_y_deg);
      d.min_range_m = static_cast<float>(in.min_range_m);
      d.max_range_m = static_cast<float>(in.max_range_m);
      world_->render_front(d.depth_m);
      publish_held_contacts(tick);
      io_->depth_w.publish(d);
    }
    if (t + 1e-9 >= next_foothold_s_) {
      next_foothold_s_ += 1.0 / cfg_.world.foothold.rate_hz;
      const CameraIntrinsics& in = cfg_.world.foothold.intrinsics;
      msg::GrayFrame& g = *io_->gray;
      g.frame_id = ++foothold_frames_;
      foothold_frame_tick_ = tick;
      g.width = static_cast<uint16_t>(in.width);
      g.height = static_cast<uint16_t>(in.height);
      g.fov_y_deg = static_cast<float>(in.fov_y_deg);
      world_->render_foothold(g.pixels);
      io_->gray_w.publish(g);
    }
  }

  // every episode event goes out here, counted, so ground truth can say how many came before it
  void publish_event(msg::EpisodeEvent& e) {
    ++episode_events_;
    io_->event_w.publish(e);
  }

  void publish_truth(uint64_t com_frame) {
    const BodyState s = world_->ground_truth();
    msg::GroundTruth gt{};
    gt.tick = world_->tick();
    gt.episode_events = episode_events_;
    gt.com_frame = com_frame;
    for (int i = 0; i < 3; ++i) {
      gt.p_world_m[i] = s.world_from_body.translation()[i];
      gt.v_world_mps[i] = s.v_world_mps[i];
      gt.omega_body_rad_s[i] = s.omega_body_rad_s[i];
    }
    copy_quat(Eigen::Quaterniond(s.world_from_body.linear()).normalized(), gt.quat_world_body);
    for (size_t leg = 0; leg < s.feet_world_m.size() && leg < 4; ++leg) {
      for (int i = 0; i < 3; ++i) gt.p_feet_world_m[3 * leg + i] = s.feet_world_m[leg][i];
      gt.contact[leg] = s.foot_contact[leg];
    }
    io_->truth_w.publish(gt);
  }

  // perception's answers: the newest frame each policy has answered; the abstract box follows
  // the COM command itself. An answer naming a frame not taken yet is refused: from a foreign
  // publisher, a perception still answering a sim that ran here before, or an answer sent
  // ahead of its frame; counted as answered, it would end every lockstep wait for good.
  void drain_perception() {
    msg::ComCommand c{};
    while (io_->com_r.take(c)) {
      if (!answers_a_frame_taken(c, "cmd/com_velocity", front_frames_)) continue;
      nav_answered_ = std::max(nav_answered_, c.source_frame_id);
      nav_received_ = std::max(nav_received_, c.source_frame_id);
      if (cfg_.world.robot == RobotKind::kAbstract) {
        world_->set_com_command(c.v_forward_mps, c.yaw_rate_rad_s);
      }
    }
    msg::FootholdOffset o{};
    while (io_->offset_r.take(o)) {
      if (!answers_a_frame_taken(o, "cmd/foothold_offset", foothold_frames_)) continue;
      foothold_answered_ = std::max(foothold_answered_, o.source_frame_id);
      foothold_received_ = std::max(foothold_received_, o.source_frame_id);
    }
  }

  template <typename Answer>
  bool answers_a_frame_taken(const Answer& a, const char* topic, uint64_t frames_taken) {
    if (a.source_frame_id <= frames_taken) return true;
    ctx_->rejects().reject(
        topic, field_view(a.header.source),
        fmt::format("answers frame {}, but only {} were taken", a.source_frame_id, frames_taken));
    return false;
  }

  // Lockstep with a perception latency: the frame whose answer takes effect at this tick, the
  // newest whose latency has passed, if its answer is in (one given up on is not named: the
  // controller would wait for it in vain); 0 before this episode's first frame is due (and
  // without the latency or in realtime, where com_named / foothold_named are false).
  uint64_t frame_due(double latency_ms, uint64_t frames, uint64_t frame_tick,
                     uint64_t episode_first, uint64_t received) const {
    if (latency_ms <= 0.0 || cfg_.mode != StepMode::kLockstep || frames <= episode_first) return 0;
    const auto latency_ticks =
        static_cast<uint64_t>(std::llround(latency_ms * 1e-3 / cfg_.world.physics.step_s));
    const uint64_t due = world_->tick() >= frame_tick + latency_ticks ? frames : frames - 1;
    const uint64_t named = std::min(due, received);
    return named > episode_first ? named : 0;
  }

  // lockstep with perception: hold sim time at frame tick + latency until its answer is in
  void wait_for_perception() {
    auto due = [&](double latency_ms, uint64_t frame, uint64_t frame_tick, uint64_t answered) {
      if (latency_ms <= 0.0 || frame == 0 || answered >= frame) return false;
      const auto latency_ticks =
          static_cast<uint64_t>(std::llround(latency_ms * 1e-3 / cfg_.world.physics.step_s));
      return world_->tick() >= frame_tick + latency_ticks;
    };
    auto waiting = [&] {
      return due(cfg_.nav_latency_ms, front_frames_, front_frame_tick_, nav_answered_) ||
             due(cfg_.foothold_latency_ms, foothold_frames_, foothold_frame_tick_,
                 foothold_answered_);
    };
    if (!waiting()) return;
    const auto wait_began = std::chrono::steady_clock::now();
    struct Count {
      std::chrono::steady_clock::time_point began;
      std::chrono::steady_clock::duration* into;
      ~Count() { *into += std::chrono::steady_clock::now() - began; }
    } count{wait_began, &wall_.perception};
    const auto deadline = wait_began + std::chrono::milliseconds(cfg_.lockstep_timeout_ms);
    auto next_resend = wait_began;
    while (waiting() && !ctx_->shutdown().requested()) {
      const auto now = std::chrono::steady_clock::now();
      if (now >= deadline) {
        ctx_->health().count_deadline_miss();
        uint64_t suppressed = 0;
        if (perception_log_.allow(&suppressed)) {
          ctx_->log()->warn(
              "lockstep: no perception answer to frame {} within {} ms; stepping on "
              "({} similar not logged)",
              front_frames_, cfg_.lockstep_timeout_ms, suppressed);
        }
        nav_answered_ = front_frames_;  // give up on these frames
        foothold_answered_ = foothold_frames_;
        return;
      }
      // Camera frames are best effort: one lost on the way (a socket buffer full, or a reader
      // not yet matched when the episode's first frame went out) would hold the sim until the
      // deadline, and the episode would then play out without its answer. So an unanswered
      // frame goes out again now and then; perception answers a frame once (it skips one
      // stamped as the last it took).
      if (now >= next_resend) {
        if (next_resend > wait_began) resend_unanswered();
        next_resend = now + kFrameResendPeriod;
      }
      // blocks until an answer or a control sample is in: no polling beside the nets it waits on
      io_->answers.wait(std::min<std::chrono::steady_clock::duration>(
          std::min(deadline, next_resend) - now, std::chrono::milliseconds(5)));
      beat();
      drain_perception();
      // an episode/control (a STOP at the episode's end, a RESET) ends the wait
      handle_control();
      if (!running_) return;
    }
  }

  // the newest front and foothold frames again, where their answers are still out
  void resend_unanswered() {
    uint64_t suppressed = 0;
    if (resend_log_.allow(&suppressed)) {
      ctx_->log()->warn(
          "lockstep: no perception answer to frame {} (front) / {} (foothold) after {} ms; "
          "sending it again ({} similar not logged)",
          front_frames_, foothold_frames_, kFrameResendPeriod.count(), suppressed);
    }
    // the same sample, header and all: restamped with the sim's time now (its tick plus the
    // latency), it read as a newer frame, which perception paired with an estimate the
    // controller could not yet have sent, and each frame after it then waited 2.5 s
    if (cfg_.nav_latency_ms > 0.0 && front_frames_ > nav_answered_) {
      io_->depth_w.write_raw(*io_->depth);
    }
    if (cfg_.foothold_latency_ms > 0.0 && foothold_frames_ > foothold_answered_) {
      io_->gray_w.write_raw(*io_->gray);
    }
  }

  // the tick whose answer steps the current tick
  std::optional<uint64_t> wanted_tick() const {
    const uint64_t delay = static_cast<uint64_t>(cfg_.actuation_delay_ticks);
    if (world_->tick() < delay) return std::nullopt;  // nothing answered yet: the hold pose applies
    return world_->tick() - delay;
  }

  // an answer for `tick` came in: taken, or refused (then the last command steps the tick)
  bool inbox_has(uint64_t tick) const {
    return std::find(refused_.begin(), refused_.end(), tick) != refused_.end() ||
           std::any_of(inbox_.begin(), inbox_.end(),
                       [&](const msg::JointCommand& c) { return c.tick == tick; });
  }

  void drain_commands() {
    msg::JointCommand c{};
    while (io_->jcmd_r.take(c)) {
      inbox_.push_back(c);
      if (inbox_.size() > kInboxSize) inbox_.pop_front();
    }
  }

  void log_wall_share() const {
    if (cfg_.mode != StepMode::kLockstep) return;
    using Seconds = std::chrono::duration<double>;
    const double wall_s = Seconds(std::chrono::steady_clock::now() - wall_.began).count();
    if (wall_s <= 0.0) return;
    const double controller = Seconds(wall_.controller).count() / wall_s;
    const double perception = Seconds(wall_.perception).count() / wall_s;
    ctx_->log()->info(
        "episode {}: {:.2f} sim s in {:.2f} wall s ({:.1f}x); of the wall time the sim waited "
        "{:.0f}% for the controller, {:.0f}% for perception, and stepped, rendered and "
        "published {:.0f}%",
        episode_id_, world_->time_s() - wall_.sim_began_s, wall_s,
        (world_->time_s() - wall_.sim_began_s) / wall_s, 100.0 * controller, 100.0 * perception,
        100.0 * (1.0 - controller - perception));
  }

  void wait_for_command() {
    const std::optional<uint64_t> k = wanted_tick();
    if (!k) return;
    drain_commands();
    if (inbox_has(*k)) return;
    const auto began = std::chrono::steady_clock::now();
    const auto deadline = began + std::chrono::milliseconds(cfg_.lockstep_timeout_ms);
    for (;;) {
      const auto now = std::chrono::steady_clock::now();
      if (now >= deadline) break;
      // in slices, each a turn of the loop: a controller may take the whole (long) lockstep
      // timeout, and the sim waiting on it is not stalled
      io_->commands.wait(std::min<std::chrono::steady_clock::duration>(deadline - now, kWaitSlice));
      beat();
      drain_commands();
      if (inbox_has(*k) || ctx_->shutdown().requested()) {
        wall_.controller += std::chrono::steady_clock::now() - began;
        return;
      }
    }
    wall_.controller += std::chrono::steady_clock::now() - began;
    ctx_->health().count_deadline_miss();
    uint64_t suppressed = 0;
    if (timeout_log_.allow(&suppressed)) {
      ctx_->log()->warn(
          "lockstep: no cmd/joint for tick {} within {} ms; stepping with the last command "
          "({} similar not logged)",
          *k, cfg_.lockstep_timeout_ms, suppressed);
    }
  }

  void apply_joint_command() {
    drain_commands();
    const msg::JointCommand* chosen =
        choose_joint_command(inbox_, cfg_.mode, wanted_tick(), world_->tick());
    if (chosen == nullptr || chosen->tick == last_command_tick_) {
      watch_motor_commands();
      return;
    }
    last_command_tick_ = chosen->tick;
    last_command_world_tick_ = world_->tick();
    if (damping_) {
      damping_ = false;
      ctx_->log()->info("joint commands are back: the motors follow them again");
      ctx_->health().set_state(quadnav_msg_HEALTH_READY, "joint commands back");
    }
    const int n = world_->joint_count();
    JointTargets t;
    t.resize(static_cast<size_t>(n));
    for (int j = 0; j < n; ++j) {
      t.tau_ff_nm[j] = chosen->tau_ff_nm[j];
      t.q_des_rad[j] = chosen->q_des_rad[j];
      t.dq_des_rad_s[j] = chosen->dq_des_rad_s[j];
      t.kp[j] = chosen->kp_nm_rad[j];
      t.kd[j] = chosen->kd_nm_s_rad[j];
    }
    world_->set_joint_targets(t);
  }

  // the motor drivers' watchdog: a controller that stopped commanding leaves the joints damped,
  // not holding its last torques
  void watch_motor_commands() {
    if (damping_ || cfg_.joint_command_timeout_ms <= 0.0 || last_command_tick_ == UINT64_MAX) {
      return;
    }
    const double silent_ms = static_cast<double>(world_->tick() - last_command_world_tick_) *
                             cfg_.world.physics.step_s * 1e3;
    if (silent_ms < cfg_.joint_command_timeout_ms) return;
    damping_ = true;
    const int n = world_->joint_count();
    JointTargets t;
    t.resize(static_cast<size_t>(n));
    for (int j = 0; j < n; ++j) t.kd[j] = cfg_.motor_damping_kd;
    world_->set_joint_targets(t);
    ctx_->log()->warn(
        "no joint command for {:.0f} ms of sim time: the motors only damp (kd {}) until the "
        "controller is back",
        silent_ms, cfg_.motor_damping_kd);
    ctx_->health().set_state(quadnav_msg_HEALTH_DEGRADED, "no joint commands: motors damping");
  }

  // what the robot touched since the previous front frame, sent just before the next one
  void publish_held_contacts(uint64_t tick) {
    for (const std::string& other : held_) {
      msg::EpisodeEvent e{};
      e.episode_id = episode_id_;
      e.kind = quadnav_msg_EVENT_CONTACT_HELD;
      e.tick = tick;
      set_field(e.other, other);
      publish_event(e);
    }
    held_.clear();
  }

  void publish_events(const StepResult& r) {
    for (const Collision& c : r.collisions) {
      std::string pair = c.robot_link + ":" + c.other;
      if (std::find(held_.begin(), held_.end(), pair) == held_.end()) held_.push_back(pair);
      if (!c.started) continue;
      msg::EpisodeEvent e{};
      e.episode_id = episode_id_;
      e.kind = quadnav_msg_EVENT_COLLISION;
      e.tick = world_->tick();
      for (int i = 0; i < 3; ++i) e.p_world_m[i] = c.point_world_m[i];
      set_field(e.other, pair);
      e.magnitude = c.impulse_ns;
      publish_event(e);
    }
    if (r.fell) {
      msg::EpisodeEvent e{};
      e.episode_id = episode_id_;
      e.kind = quadnav_msg_EVENT_FALL;
      e.tick = world_->tick();
      const Eigen::Vector3d p = world_->ground_truth().world_from_body.translation();
      for (int i = 0; i < 3; ++i) e.p_world_m[i] = p[i];
      set_field(e.other, "trunk");
      publish_event(e);
      ctx_->log()->warn("episode {}: the robot fell at tick {}", episode_id_, world_->tick());
    }
    if (!r.runaway.empty()) ctx_->log()->warn("episode {}: {}", episode_id_, r.runaway);
    if (r.target_moved) {
      msg::EpisodeEvent e{};
      e.episode_id = episode_id_;
      e.kind = quadnav_msg_EVENT_TARGET_MOVED;
      e.tick = world_->tick();
      e.p_world_m[0] = world_->goal_m().x();
      e.p_world_m[1] = world_->goal_m().y();
      set_field(e.other, "goal");
      publish_event(e);
      publish_goal();
    }
  }

  SimServiceConfig cfg_;
  std::optional<RobotModel> model_;
  std::optional<Scene> default_scene_;
  ServiceContext* ctx_ = nullptr;
  std::unique_ptr<Io> io_;
  HealthReporter::Loop* loop_ = nullptr;  ///< the step loop's heartbeat, while run() runs
  void beat() {
    if (loop_ != nullptr) loop_->beat();
  }
  std::unique_ptr<SimWorld> world_;
  bool running_ = false;
  bool world_ready_ = false;
  uint64_t episode_id_ = 0;
  uint32_t episode_events_ = 0;  // events of this episode sent so far (GroundTruth names them)
  uint64_t episode_seed_ = 0;
  double next_front_s_ = 0, next_foothold_s_ = 0, next_imu_s_ = 0, next_truth_s_ = 0,
         next_clock_s_ = 0;
  uint64_t front_frames_ = 0, foothold_frames_ = 0;
  std::vector<std::string> held_;  // "link:body" contacts since the last front frame
  uint64_t front_frame_tick_ = 0, foothold_frame_tick_ = 0;  // the tick each frame was taken at
  uint64_t nav_answered_ = 0, foothold_answered_ = 0;  // newest frame ids answered or given up
  uint64_t nav_received_ = 0, foothold_received_ = 0;  // newest frame ids whose answer came in
  uint64_t episode_front_frame_ = 0, episode_foothold_frame_ = 0;  // the last ids before it
  static constexpr size_t kInboxSize = 8;
  std::deque<msg::JointCommand> inbox_;
  std::deque<uint64_t> refused_;  ///< ticks whose joint command was refused (the newest few)
  uint64_t last_command_tick_ = UINT64_MAX;
  uint64_t last_command_world_tick_ = 0;  ///< the sim tick at which the last command came in
  bool damping_ = false;                  ///< the motor watchdog holds the joints damped
  /// Lockstep: where a run's wall time goes, logged at each STOP (info): waiting for the
  /// controller's joint commands, waiting for perception's answers, and the rest (stepping,
  /// rendering, publishing). It tells a user which process holds the loop back.
  struct WallShare {
    std::chrono::steady_clock::time_point began;
    std::chrono::steady_clock::duration controller{}, perception{};
    double sim_began_s = 0.0;
  } wall_;
  RateLimiter timeout_log_;
  RateLimiter perception_log_;
  RateLimiter resend_log_;
};

}  // namespace

int main(int argc, char** argv) {
  SimService body;
  return run_service(
      argc, argv,
      {"sim_service",
       "sim_service: the simulated world. Bullet physics of the robot (the mini cheetah URDF, or "
       "the paper's "
       "abstract box) in a procedural indoor scene, both cameras ray cast with Embree.\n"
       "Publishes sim/clock, sensor/joint_state, sensor/imu, sensor/front_depth, "
       "sensor/foothold_gray, "
       "state/ground_truth, episode/status, episode/event (collisions, falls, target moves) and "
       "health; "
       "applies cmd/joint (concrete) or cmd/com_velocity (abstract); resets on episode/control. "
       "mode: lockstep waits for the cmd/joint answering each tick; realtime steps on the wall "
       "clock. "
       "Config keys: docs/sim.md."},
      body);
}

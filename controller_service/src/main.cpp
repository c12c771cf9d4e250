// controller_service: the locomotion controller on DDS. Answers every sensor/joint_state with a
// cmd/joint for the same tick: gait, footholds with the foothold policy's offsets (eq. 4), convex
// MPC stance forces, foot-space leg control; estimates the trunk state with a linear Kalman
// filter (or passes the simulator's ground truth through); smooths cmd/com_velocity and stops
// the robot safely when commands or joint states stop arriving.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <deque>
#include <exception>
#include <functional>
#include <iterator>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>

#include <spdlog/fmt/fmt.h>

#include "quadnav/controller/locomotion_controller.hpp"
#include "quadnav/controller/state_estimator.hpp"
#include "quadnav/services/service_app.hpp"

namespace {

using namespace quadnav;
using namespace quadnav::services;
using namespace quadnav::controller;

struct Settings {
  ControllerConfig control;
  EstimatorConfig estimator;
  bool ground_truth = false;  ///< estimator: ground_truth passes state/ground_truth through
  int stale_state_ms = 50;    ///< no joint state for this long: damping mode
  /// On ground truth: a sample stamped this much before or after the joint state (the previous
  /// episode's last one, whose sim clock ran further) is not the robot's state now.
  int ground_truth_max_age_ms = 50;
  double estimate_rate_hz = 100.0;
  bool sim_clock = false;  ///< clock: sim (the sim's stamps) rather than wall
  /// On sim time: send only the estimates camera frames pair with (FrameEstimates), not all.
  bool estimates_for_frames = true;
  /// Lockstep: how long a tick waits for the perception answer its joint state names (the sim
  /// holds that answer already, so it is on its way; a longer wait means a lost sample).
  int answer_wait_ms = 1000;
};

// On sim time perception pairs each camera frame with the newest estimate stamped
// msg::kFrameStateLagNs before the frame. Sending only those spares both services most of the
// 100 estimates a sim second: each is sent once the joint state says a frame is taken, with the
// promise (complete_to_ns) that perception has it and need not wait for a later one.
class FrameEstimates final {
 public:
  /// An estimate made (stamped) at its tick, kept for the frames to come.
  void made(const msg::StateEstimate& e) {
    recent_.push_back(e);
    if (recent_.size() > kKeep) recent_.pop_front();
  }
  /// A frame was taken at `frame_ns`: its estimate is owed.
  void frame_taken(int64_t frame_ns) {
    owed_ = true;
    owed_to_ns_ = std::max(owed_to_ns_, frame_ns - msg::kFrameStateLagNs);
  }
  /// The estimate owed, once one has been made: the newest at or before the frame's pairing
  /// moment, promising none follows it up to then. Before any (an episode's first frame), the
  /// first after it: perception then knows there is none to pair with.
  std::optional<msg::StateEstimate> take_owed() {
    if (!owed_ || recent_.empty()) return std::nullopt;
    std::optional<msg::StateEstimate> e;
    for (auto it = recent_.rbegin(); it != recent_.rend() && !e; ++it) {
      if (it->header.stamp_ns <= owed_to_ns_) {
        e = *it;
        e->complete_to_ns = owed_to_ns_;
      }
    }
    if (!e) e = recent_.front();
    owed_ = false;
    return e;
  }
  void reset() { *this = FrameEstimates(); }

 private:
  static constexpr size_t kKeep = 4;  // estimates 10 ms apart; frames pair with one 4-14 ms old
  std::deque<msg::StateEstimate> recent_;
  bool owed_ = false;
  int64_t owed_to_ns_ = std::numeric_limits<int64_t>::min();
};

// Lockstep: a camera takes at most 500 frames a second and an answer is due at most 1 s after
// its frame (the sim's limits), so an answer is for a frame at most this far past the one named.
constexpr uint64_t kMaxFramesAhead = 1024;
// Answers held for their tick, per topic: at the sim's limits, a second of frames and more.
constexpr size_t kMaxHeldAnswers = 2 * kMaxFramesAhead;

// The answer (cmd/com_velocity or cmd/foothold_offset) to apply at a tick, from those received
// (keyed by source frame id), which it takes out. Not `named`: the newest, applied on arrival.
// Named (lockstep): the answer to `frame`, or the newest one before it (the frame's
// own was given up on); answers to later frames wait for their tick.
template <class T>
std::optional<T> answer_for(std::map<uint64_t, T>& received, bool named, uint64_t frame) {
  if (received.empty()) return std::nullopt;
  if (!named) {
    T newest = received.rbegin()->second;
    received.clear();
    return newest;
  }
  const auto after = received.upper_bound(frame);
  if (after == received.begin()) return std::nullopt;
  T chosen = std::prev(after)->second;
  received.erase(received.begin(), after);
  return chosen;
}

Settings read_settings(const Config& c) {
  Settings s;
  ControllerConfig& k = s.control;
  k.gait = c.get_choice("gait", "trot", {"trot", "stand"});
  k.trot = GaitPattern::trot(c.get<double>("gait_period_s", 0.26, Range<double>{0.1, 1.0}),
                             c.get<double>("gait_duty", 0.5, Range<double>{0.3, 0.8}));
  k.gains = JointGains::named(c.get_choice("joint_gains", "sim", {"sim", "real", "none"}));
  k.body_height_m = c.get<double>("body_height_m", k.body_height_m, Range<double>{0.15, 0.4});
  k.swing_height_m = c.get<double>("swing_height_m", k.swing_height_m, Range<double>{0.0, 0.15});
  k.foothold.hind_imitate_front = c.get<bool>("hind_imitate_front", true);
  k.foothold.latch_at_lift_off =
      c.get<bool>("latch_offsets_at_lift_off", k.foothold.latch_at_lift_off);
  k.foothold.max_offset_xy_m = c.get<double>("max_offset_xy_m", 0.1, Range<double>{0.0, 0.2});
  k.foothold.max_offset_z_m = c.get<double>("max_offset_z_m", 0.03, Range<double>{0.0, 0.1});
  k.smoother.deadline_s =
      c.get<double>("command_deadline_s", k.smoother.deadline_s, Range<double>{0.05, 10.0});
  k.smoother.max_forward_mps =
      c.get<double>("max_forward_mps", k.smoother.max_forward_mps, Range<double>{0.0, 2.0});
  k.smoother.max_lateral_mps =
      c.get<double>("max_lateral_mps", k.smoother.max_lateral_mps, Range<double>{0.0, 2.0});
  k.smoother.max_yaw_rate_rad_s =
      c.get<double>("max_yaw_rate_rad_s", k.smoother.max_yaw_rate_rad_s, Range<double>{0.0, 4.0});
  k.smoother.accel_mps2 =
      c.get<double>("accel_mps2", k.smoother.accel_mps2, Range<double>{0.05, 10.0});
  // the URDF's joint speed limits by default; a robot whose motors allow less says so here
  const double abad_hip = c.get<double>("max_abad_hip_speed_rad_s", k.joint_speed_limit_rad_s[0],
                                        Range<double>{1.0, 200.0});
  k.joint_speed_limit_rad_s = {abad_hip, abad_hip,
                               c.get<double>("max_knee_speed_rad_s", k.joint_speed_limit_rad_s[2],
                                             Range<double>{1.0, 200.0})};
  k.mpc.horizon = c.get<int>("mpc_horizon", k.mpc.horizon, Range<int>{2, 30});
  // the control tick; on sim time every joint state is one, so it is the sim's step_s
  k.dt_s = c.get<double>("tick_s", k.dt_s, Range<double>{0.0005, 0.01});
  s.estimator.dt_s = k.dt_s;
  k.mpc_every_ticks = std::max(1, static_cast<int>(std::lround(k.mpc.dt_s / k.dt_s)));
  if (std::abs(k.mpc_every_ticks * k.dt_s - k.mpc.dt_s) > 1e-9) {
    k.mpc.dt_s = k.mpc_every_ticks * k.dt_s;  // an MPC step is a whole number of ticks
  }
  s.ground_truth =
      c.get_choice("estimator", "kalman", {"kalman", "ground_truth"}) == "ground_truth";
  s.stale_state_ms = c.get<int>("stale_state_ms", s.stale_state_ms, Range<int>{5, 60000});
  s.ground_truth_max_age_ms =
      c.get<int>("ground_truth_max_age_ms", s.ground_truth_max_age_ms, Range<int>{1, 5000});
  s.estimate_rate_hz =
      c.get<double>("estimate_rate_hz", s.estimate_rate_hz, Range<double>{1.0, 500.0});
  s.sim_clock = c.get_choice("clock", "wall", {"sim", "wall"}) == "sim";
  s.estimates_for_frames = c.get_choice("sim_estimates", "frames", {"frames", "all"}) == "frames";
  // with every estimate sent on sim time, perception pairs a frame once the estimate after its
  // moment is in, and waits for it while the sim stands still at the frame's tick plus its
  // latency (8 ms for the foothold frames): one must come at least every 10 ms, or every frame
  // waits out perception's 2 s and pairs with an older one
  if (s.sim_clock && !s.estimates_for_frames && s.estimate_rate_hz < 100.0) {
    throw ConfigError(fmt::format(
        "{}: {} Hz is too slow with clock: sim and sim_estimates: all: perception pairs every "
        "camera frame once the estimate after the frame's moment is in, so the controller must "
        "publish at least 100 Hz (the default), or send only the frames' estimates "
        "(sim_estimates: frames, the default)",
        c.where("estimate_rate_hz"), s.estimate_rate_hz));
  }
  s.answer_wait_ms = c.get<int>("answer_wait_ms", s.answer_wait_ms, Range<int>{1, 60000});
  return s;
}

Eigen::Quaterniond quat(const double (&q)[4]) {
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized();
}

class ControllerService final : public ServiceBody {
 public:
  void configure(const Config& config) override { settings_ = read_settings(config); }

  int run(ServiceContext& ctx) override {
    Participant& p = ctx.participant();
    Topic<msg::JointState> js_t(p);
    Topic<msg::Imu> imu_t(p);
    Topic<msg::GroundTruth> gt_t(p);
    Topic<msg::ComCommand> com_t(p);
    Topic<msg::FootholdOffset> off_t(p);
    Topic<msg::JointCommand> cmd_t(p);
    Topic<msg::StateEstimate> est_t(p);
    Reader<msg::JointState> js_r(p, js_t, &ctx.rejects());
    // each estimator subscribes only what it reads: on ground truth the simulator's 500 Hz IMU
    // samples would cost this process (and the machine) a wake-up each for nothing
    std::optional<Reader<msg::Imu>> imu_r;
    std::optional<Reader<msg::GroundTruth>> gt_r;
    if (settings_.ground_truth) {
      gt_r.emplace(p, gt_t, &ctx.rejects());
    } else {
      imu_r.emplace(p, imu_t, &ctx.rejects());
    }
    Reader<msg::ComCommand> com_r(p, com_t, &ctx.rejects());
    Reader<msg::FootholdOffset> off_r(p, off_t, &ctx.rejects());
    Writer<msg::JointCommand> cmd_w(p, cmd_t, ctx.stamp());
    Writer<msg::StateEstimate> est_w(p, est_t, ctx.stamp());

    // A joint state is answered on the DDS receive thread that delivers it (listeners), not by
    // a thread woken for it: in lockstep that is one thread hand-off less per tick. When what
    // the tick needs is not in yet (the ground truth of its moment, the perception answer the
    // joint state names) it stays pending, and the sample that completes it answers it; this
    // thread only gives up on what never comes and damps the joints when joint states stop.
    using SteadyClock = std::chrono::steady_clock;
    std::mutex mutex;  // everything below; the receive thread and this one both step the tick
    auto controller = std::make_unique<LocomotionController>(settings_.control);
    LinearKalmanEstimator kalman(settings_.estimator);
    GroundTruthEstimator passthrough;
    bool estimator_started = false;
    msg::JointState js{};
    bool pending = false;  // js still to be answered
    SteadyClock::time_point pending_since{};
    // each given up on once per tick
    bool waited_truth = false, waited_imu = false, waited_com = false, waited_offset = false;
    auto last_state_at = SteadyClock::now();
    msg::Imu imu{};
    bool have_imu = false;
    msg::GroundTruth gt{};
    bool have_gt = false;
    std::map<uint64_t, msg::ComCommand> coms;  // received, by source frame id, not yet applied
    std::map<uint64_t, msg::FootholdOffset> offsets;
    uint64_t com_frame_applied = 0;  // lockstep: the newest frame whose answer took effect
    uint64_t offset_frame_applied = 0;
    RateLimiter answer_log;
    // Answers wait here until the tick that names their frame. Applying one drops those of
    // older frames, so the legitimate ones held are the few taken since; those of frames far
    // ahead (a foreign publisher) would stay to the episode's end, so the furthest ahead go
    // beyond kMaxHeldAnswers.
    auto keep_answer = [&](auto& received, const auto& a, const char* topic) {
      received[a.source_frame_id] = a;
      if (received.size() <= kMaxHeldAnswers) return;
      const auto furthest = std::prev(received.end());
      ctx.rejects().reject(topic, field_view(furthest->second.header.source),
                           fmt::format("frame {} is the furthest ahead of {} answers held for "
                                       "frames not yet due",
                                       furthest->first, received.size()));
      received.erase(furthest);
    };
    auto drain_answers = [&] {
      msg::ComCommand c{};
      while (com_r.take(c)) keep_answer(coms, c, "cmd/com_velocity");
      msg::FootholdOffset o{};
      while (off_r.take(o)) keep_answer(offsets, o, "cmd/foothold_offset");
    };
    // A frame the joint state names (the sim holds its answer, so it is on its way) is waited
    // for up to answer_wait_ms. An answer to a newer frame ends the wait too: the named one was
    // skipped. Not one for a frame further ahead than a camera can take within the longest
    // latency: from no perception of this sim, it would end every wait.
    auto answer_in = [&](const auto& received, uint64_t named, uint64_t applied, bool* gave_up,
                         SteadyClock::time_point now, const char* topic) {
      if (named == 0 || named <= applied) return true;
      const auto at_or_after = received.lower_bound(named);
      if (at_or_after != received.end() && at_or_after->first - named <= kMaxFramesAhead) {
        return true;
      }
      if (now < pending_since + std::chrono::milliseconds(settings_.answer_wait_ms)) return false;
      uint64_t held = 0;
      if (!*gave_up && answer_log.allow(&held)) {
        ctx.log()->warn(
            "lockstep: no {} for frame {} within {} ms; going on without it ({} "
            "similar not logged)",
            topic, named, settings_.answer_wait_ms, held);
      }
      *gave_up = true;
      return true;
    };
    msg::JointCommand out{};
    out.joint_count = msg::kNumJoints;
    double next_estimate_s = 0.0;
    const bool estimates_for_frames = settings_.sim_clock && settings_.estimates_for_frames;
    FrameEstimates frame_estimates;
    bool stale = false;
    uint64_t last_tick = 0;
    std::optional<int64_t> last_tick_stamp_ns;  // on sim time: the stamp of last_tick
    const auto tick_ns = static_cast<int64_t>(std::llround(settings_.control.dt_s * 1e9));
    // a joint state came: from then on, none for stale_state_ms means damping (on hardware every
    // tick is 0, so the tick cannot say it)
    bool have_state = false;

    // takes the newest joint state, if one came, as the tick to answer
    auto accept = [&](SteadyClock::time_point now) {
      if (!js_r.take_latest(js)) return;
      have_state = true;
      pending = true;
      pending_since = last_state_at = now;
      waited_truth = waited_imu = waited_com = waited_offset = false;
      if (stale) {
        stale = false;
        ctx.health().set_state(quadnav_msg_HEALTH_READY, "joint states back");
        ctx.log()->info("sensor/joint_state is back");
      }
      if (js.tick < last_tick) {
        // the sim started a new episode (its ticks and clock restart): so does the controller,
        // else it would carry a gait phase, a command and an estimate over from the last one
        if (const uint64_t n = controller->clamped_joint_speeds(); n > 0) {
          ctx.log()->info("the episode before clamped {} target joint speeds to the joints' limits",
                          n);
        }
        controller = std::make_unique<LocomotionController>(settings_.control);
        estimator_started = false;
        have_gt = false;
        next_estimate_s = 0.0;
        frame_estimates.reset();
        coms.clear();
        offsets.clear();
        com_frame_applied = offset_frame_applied = 0;
        last_tick_stamp_ns.reset();
        ctx.clock().reset();
        ctx.log()->info("joint-state ticks restarted at {}: a new episode, controller reset",
                        js.tick);
      }
      // A sim stepping at another rate than this controller's tick would have it walk its gait,
      // swings and estimate at the wrong speed, however well it kept lockstep. Checked over
      // every gap, as a controller that falls behind takes only the newest joint state.
      if (settings_.sim_clock && last_tick_stamp_ns && js.tick > last_tick) {
        const uint64_t ticks = js.tick - last_tick;
        const double apart_ns = static_cast<double>(js.header.stamp_ns - *last_tick_stamp_ns);
        const double expected_ns = static_cast<double>(ticks) * static_cast<double>(tick_ns);
        if (std::abs(apart_ns - expected_ns) > 0.01 * expected_ns) {
          const double step_ms = apart_ns * 1e-6 / static_cast<double>(ticks);
          throw ConfigError(fmt::format(
              "sensor/joint_state ticks {} and {} are {} ms of sim time apart, {} ms a tick, but "
              "this controller's tick is {} ms (tick_s): give the sim a step_s of {} or the "
              "controller a tick_s of {} (and both clock: sim)",
              last_tick, js.tick, apart_ns * 1e-6, step_ms, static_cast<double>(tick_ns) * 1e-6,
              settings_.control.dt_s, step_ms * 1e-3));
        }
      }
      last_tick = js.tick;
      last_tick_stamp_ns = js.header.stamp_ns;
      // with `clock: sim` the joint states carry sim time: what this service's stamps say too
      ctx.clock().advance_to(js.header.stamp_ns);
      if (estimates_for_frames && js.frame_taken) frame_estimates.frame_taken(js.header.stamp_ns);
    };
    // whether the pending tick has what it needs, or has waited long enough for it
    auto ready = [&](SteadyClock::time_point now) {
      const int64_t max_age_ns = int64_t{settings_.ground_truth_max_age_ms} * 1000000;
      const auto waited_long = [&] {
        return now >= pending_since + std::chrono::milliseconds(settings_.ground_truth_max_age_ms);
      };
      if (imu_r) {
        // the sim publishes it with the joint state; one stamped ahead of this tick is the
        // previous episode's last sample on the restarted sim clock, and would start the
        // estimator from how the robot moved before the reset
        have_imu |= imu_r->take_latest(imu);
        if (have_imu && imu.header.stamp_ns - js.header.stamp_ns > max_age_ns) have_imu = false;
        if (!have_imu) {
          if (!waited_imu && !waited_long()) return false;
          waited_imu = true;  // none to estimate from yet: no command this tick
        }
      }
      if (gt_r) {
        // the state of this joint state's moment: the sim publishes it in the same tick, so in
        // lockstep it is in or on its way; one stamped far from this tick (the previous
        // episode's last sample, never taken, is seconds ahead on the restarted sim clock)
        // would have the controller plan footholds from where the robot stood before the reset
        have_gt |= gt_r->take_latest(gt);
        const int64_t age = js.header.stamp_ns - gt.header.stamp_ns;
        if (!have_gt || age < -max_age_ns || age > max_age_ns) {
          if (!waited_truth && !waited_long()) return false;
          waited_truth = true;
          have_gt = false;  // nothing to stand on yet: no command this tick
        }
      }
      // perception's answers: on arrival, or in lockstep at the tick the joint state names
      // (the frame's tick plus the modelled latency), whenever they happened to arrive
      drain_answers();
      return answer_in(coms, js.com_frame, com_frame_applied, &waited_com, now,
                       "cmd/com_velocity") &&
             answer_in(offsets, js.foothold_frame, offset_frame_applied, &waited_offset, now,
                       "cmd/foothold_offset");
    };
    // answers the pending tick
    auto answer = [&] {
      pending = false;
      const double now_s = static_cast<double>(js.header.stamp_ns) * 1e-9;
      if (!js.com_named || js.com_frame > com_frame_applied) {
        if (const auto com = answer_for(coms, js.com_named, js.com_frame)) {
          if (!controller->set_com_command(
                  {com->v_forward_mps, com->v_lateral_mps, com->yaw_rate_rad_s}, now_s)) {
            ctx.rejects().reject("cmd/com_velocity", field_view(com->header.source),
                                 "outside the controller's limits");
          }
        }
        com_frame_applied = js.com_frame;
      }
      if (!js.foothold_named || js.foothold_frame > offset_frame_applied) {
        if (const auto off = answer_for(offsets, js.foothold_named, js.foothold_frame)) {
          std::array<Eigen::Vector3d, kLegs> a = zero_leg_vectors();
          for (int leg = 0; leg < kLegs; ++leg) {
            a[leg] = Eigen::Vector3d(off->offset_m[3 * leg], off->offset_m[3 * leg + 1],
                                     off->offset_m[3 * leg + 2]);
          }
          controller->set_foothold_offsets(a);
        }
        offset_frame_applied = js.foothold_frame;
      }

      ControllerInput in;
      in.time_s = now_s;
      for (int leg = 0; leg < kLegs; ++leg) {
        in.q_rad[leg] =
            Eigen::Vector3d(js.q_rad[3 * leg], js.q_rad[3 * leg + 1], js.q_rad[3 * leg + 2]);
        in.dq_rad_s[leg] = Eigen::Vector3d(js.dq_rad_s[3 * leg], js.dq_rad_s[3 * leg + 1],
                                           js.dq_rad_s[3 * leg + 2]);
      }
      if (settings_.ground_truth) {
        if (!have_gt) return;  // nothing to stand on yet
        EstimatorOutput truth;
        truth.p_world_m = Eigen::Vector3d(gt.p_world_m[0], gt.p_world_m[1], gt.p_world_m[2]);
        truth.v_world_mps =
            Eigen::Vector3d(gt.v_world_mps[0], gt.v_world_mps[1], gt.v_world_mps[2]);
        truth.orientation = quat(gt.quat_world_body);
        truth.omega_body_rad_s =
            Eigen::Vector3d(gt.omega_body_rad_s[0], gt.omega_body_rad_s[1], gt.omega_body_rad_s[2]);
        in.state = passthrough.update(truth);
      } else {
        if (!have_imu) return;
        const EstimatorInput e = controller->estimator_input(
            in, quat(imu.quat_world_body),
            Eigen::Vector3d(imu.accel_body_mps2[0], imu.accel_body_mps2[1], imu.accel_body_mps2[2]),
            Eigen::Vector3d(imu.gyro_body_rad_s[0], imu.gyro_body_rad_s[1],
                            imu.gyro_body_rad_s[2]));
        if (!estimator_started) {
          kalman.reset(Eigen::Vector3d(0, 0, settings_.control.body_height_m), e);
          estimator_started = true;
        }
        in.state = kalman.update(e);
      }
      publish(cmd_w, out, controller->update(in), js.tick);
      if (now_s + 1e-9 >= next_estimate_s) {
        next_estimate_s = now_s + 1.0 / settings_.estimate_rate_hz;
        msg::StateEstimate e = estimate(in.state, *controller);
        if (estimates_for_frames) {
          est_w.stamp(e);
          frame_estimates.made(e);
        } else {
          est_w.publish(e);
        }
      }
      if (estimates_for_frames) {
        if (const auto e = frame_estimates.take_owed()) est_w.write_raw(*e);
      }
    };
    // The heartbeat: the loop below beats at each wake, and each answer is a turn too. A step
    // answers as long as new joint states keep it busy (when answers take longer than the
    // states' period it holds the lock for good) and is then making progress, not stalled; one
    // stuck in an answer holds the loop below at its lock, and the beats stop. Made before the
    // listeners, so it outlives them.
    HealthReporter::Loop loop(ctx.health(), "control");
    // on any sample that may complete the tick: a joint state, its ground truth, an answer
    std::exception_ptr failure;      // thrown on the receive thread, rethrown here
    GuardCondition left_pending(p);  // a tick waits: this thread is to give up on it in time
    auto step = [&] {
      std::lock_guard lock(mutex);
      if (failure) return;
      try {
        const auto now = SteadyClock::now();
        accept(now);
        // a newer joint state that came meanwhile replaces one still pending, as the newest is
        // taken; in lockstep the sim sends the next only once this one is answered
        while (pending && ready(now)) {
          answer();
          loop.beat();
          accept(now);
        }
        if (pending) left_pending.trigger();
      } catch (...) {
        failure = std::current_exception();
        ctx.shutdown().request();
      }
    };
    // the listeners go before anything they use does
    struct Unlisten {
      std::function<void()> undo;
      ~Unlisten() { undo(); }
    } unlisten{[&] {
      js_r.on_data(nullptr);
      if (imu_r) imu_r->on_data(nullptr);
      if (gt_r) gt_r->on_data(nullptr);
      com_r.on_data(nullptr);
      off_r.on_data(nullptr);
    }};
    js_r.on_data(step);
    if (imu_r) imu_r->on_data(step);
    if (gt_r) gt_r->on_data(step);
    com_r.on_data(step);
    off_r.on_data(step);
    ctx.health().set_state(quadnav_msg_HEALTH_READY,
                           settings_.ground_truth ? "ground-truth state" : "kalman state");
    step();  // what came before the listeners

    WaitSet ws(p);
    ws.attach(left_pending);
    ws.attach(ctx.shutdown_guard());
    const auto stale_after = std::chrono::milliseconds(settings_.stale_state_ms);
    const auto give_up_after = std::chrono::milliseconds(
        std::min(settings_.ground_truth_max_age_ms, settings_.answer_wait_ms));
    // the next moment something may fall due: a pending tick's first give-up (then every
    // millisecond until it is answered), the damping; at most 250 ms on, as deadlines move
    // and each wake beats the loop's heartbeat
    auto next_wake = [&](SteadyClock::time_point now) {
      const auto soon = now + std::chrono::milliseconds(1);
      SteadyClock::time_point due = now + std::chrono::milliseconds(250);
      if (pending) {
        due = std::min(due, std::max(pending_since + give_up_after, soon));
      } else if (!stale && have_state) {
        due = std::min(due, std::max(last_state_at + stale_after, soon));
      }
      return due;
    };
    auto wake_at = SteadyClock::now();
    while (!ctx.shutdown().requested()) {
      ws.wait(std::max<SteadyClock::duration>(wake_at - SteadyClock::now(),
                                              SteadyClock::duration::zero()));
      std::lock_guard lock(mutex);
      loop.beat();
      if (failure) break;
      left_pending.clear();
      const auto now = SteadyClock::now();
      if (pending && ready(now)) answer();  // given up on what it waited for
      if (!pending && !stale && have_state && now - last_state_at >= stale_after) {
        // no joint state: the robot's joints are only damped until states come back
        stale = true;
        ctx.health().set_state(quadnav_msg_HEALTH_DEGRADED, "no joint state: damping mode");
        ctx.log()->warn("no sensor/joint_state for {} ms: damping mode", settings_.stale_state_ms);
        ControllerInput hold;
        for (int leg = 0; leg < kLegs; ++leg) {
          hold.q_rad[leg] =
              Eigen::Vector3d(js.q_rad[3 * leg], js.q_rad[3 * leg + 1], js.q_rad[3 * leg + 2]);
        }
        publish(cmd_w, out, controller->damping(hold), last_tick);
      }
      wake_at = next_wake(now);
    }
    unlisten.undo();
    unlisten.undo = [] {};
    if (failure) std::rethrow_exception(failure);
    return kExitOk;
  }

 private:
  static void publish(Writer<msg::JointCommand>& w, msg::JointCommand& out,
                      const ControllerOutput& c, uint64_t tick) {
    out.tick = tick;
    for (int k = 0; k < 12; ++k) {
      out.tau_ff_nm[k] = c.tau_ff_nm[k];
      out.q_des_rad[k] = c.q_des_rad[k];
      out.dq_des_rad_s[k] = c.dq_des_rad_s[k];
      out.kp_nm_rad[k] = c.kp_nm_rad[k];
      out.kd_nm_s_rad[k] = c.kd_nm_s_rad[k];
    }
    w.publish(out);
  }

  static msg::StateEstimate estimate(const EstimatorOutput& s, const LocomotionController& c) {
    msg::StateEstimate e{};
    for (int i = 0; i < 3; ++i) {
      e.p_world_m[i] = s.p_world_m[i];
      e.v_world_mps[i] = s.v_world_mps[i];
      e.omega_body_rad_s[i] = s.omega_body_rad_s[i];
    }
    const Eigen::Quaterniond q = s.orientation.normalized();
    e.quat_world_body[0] = q.w();
    e.quat_world_body[1] = q.x();
    e.quat_world_body[2] = q.y();
    e.quat_world_body[3] = q.z();
    const auto phases = c.gait().phases();
    for (int leg = 0; leg < kLegs; ++leg) {
      for (int i = 0; i < 3; ++i) e.p_feet_world_m[3 * leg + i] = s.p_feet_world_m[leg][i];
      e.contact[leg] = phases[leg].stance;
    }
    return e;
  }

  Settings settings_;
};

}  // namespace

int main(int argc, char** argv) {
  ControllerService body;
  return run_service(argc, argv,
                     {"controller_service",
                      "controller_service: the 500 Hz locomotion controller. Answers each "
                      "sensor/joint_state with cmd/joint "
                      "(trot or stand gait, Raibert footholds plus the foothold policy's offsets "
                      "A_t from cmd/foothold_offset "
                      "(eq. 4), convex MPC stance forces, foot-space swing control), estimates the "
                      "trunk state with a linear "
                      "Kalman filter over sensor/imu and leg kinematics (or passes "
                      "state/ground_truth through) and publishes "
                      "state/estimate. Smooths cmd/com_velocity; without a command for "
                      "command_deadline_s it decelerates and "
                      "stands; without joint states for stale_state_ms it only damps the joints. "
                      "Publishes health. "
                      "Config keys: docs/controller.md."},
                     body);
}

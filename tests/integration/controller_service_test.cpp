// controller_service driving sim_service over DDS in lockstep: it walks where cmd/com_velocity
// says, stops when the commands stop, and refuses out-of-range commands.

#include <gtest/gtest.h>

#include <cmath>
#include <csignal>
#include <fstream>
#include <thread>
#include <vector>

#include <sys/wait.h>

#include "quadnav/services/clock.hpp"
#include "quadnav/services/dds.hpp"
#include "quadnav/services/logging.hpp"
#include "test_support.hpp"

namespace quadnav {
namespace {

using namespace services;
using testing::wait_until;

TEST(ControllerService, WalksOnCommandOverDdsAndStopsWhenCommandsStop) {
  const uint32_t domain = testing::domains::kControllerService;
  testing::TempDir dir;
  const auto sim_cfg = dir.path() / "sim.yaml";
  std::ofstream(sim_cfg)
      << "mode: lockstep\nclock: sim\nscene_seed: 1000\nlockstep_timeout_ms: 500\n";
  const auto ctl_cfg = dir.path() / "controller.yaml";
  std::ofstream(ctl_cfg) << "clock: sim\nestimator: ground_truth\n";
  const std::string dom = std::to_string(domain);
  testing::ChildProcess controller(
      {CONTROLLER_SERVICE_EXE, "--domain", dom, "--dds-config", "loopback", "--config",
       ctl_cfg.string(), "--log-level", "warn"},
      {}, (dir.path() / "controller.log").string());
  testing::ChildProcess sim({SIM_SERVICE_EXE, "--domain", dom, "--dds-config", "loopback",
                             "--config", sim_cfg.string(), "--log-level", "warn"},
                            {}, (dir.path() / "sim.log").string());

  Logger log = make_logger("controller_service_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::GroundTruth> truth_t(p);
  Topic<msg::ComCommand> com_t(p);
  Reader<msg::GroundTruth> truth(p, truth_t, &rejects);
  Writer<msg::ComCommand> com(p, com_t, HeaderStamp{"test-nav", nullptr});

  msg::GroundTruth gt{};
  ASSERT_TRUE(
      wait_until([&] { return truth.take_latest(gt) && gt.tick > 500; }, std::chrono::seconds(60)));
  const double x0 = gt.p_world_m[0], y0 = gt.p_world_m[1];
  const double yaw0 = 2 * std::atan2(gt.quat_world_body[3], gt.quat_world_body[0]);
  // 0.3 m/s forward for 4 s of sim time; lockstep runs ~10x faster than real time, so a command
  // goes out every few ms of wall time to stay well inside the 0.5 s (sim time) deadline
  const uint64_t until = gt.tick + 2000;
  msg::ComCommand c{};
  c.v_forward_mps = 0.3;
  ASSERT_TRUE(wait_until(
      [&] {
        com.publish(c);
        return wait_until([&] { return truth.take_latest(gt) && gt.tick >= until; },
                          std::chrono::milliseconds(2));
      },
      std::chrono::seconds(120)));
  const double travelled =
      (gt.p_world_m[0] - x0) * std::cos(yaw0) + (gt.p_world_m[1] - y0) * std::sin(yaw0);
  // scene 1000 has furniture near the start, so this checks that it walks on command; the
  // speed itself is checked in-process on an open floor (walking_test)
  EXPECT_GT(travelled, 0.3) << "walked " << travelled << " m in 4 s at 0.3 m/s";
  EXPECT_GT(gt.p_world_m[2], 0.2) << "fell";

  // no more commands: after the deadline it decelerates and stands
  const uint64_t stop_at = gt.tick + 1500;
  ASSERT_TRUE(wait_until([&] { return truth.take_latest(gt) && gt.tick >= stop_at; },
                         std::chrono::seconds(120)));
  EXPECT_LT(std::hypot(gt.v_world_mps[0], gt.v_world_mps[1]), 0.08);
  EXPECT_GT(gt.p_world_m[2], 0.2);
  EXPECT_TRUE(controller.running());
  EXPECT_TRUE(sim.running());

  // joint states stop (the sim is paused): the controller only damps the joints and says so
  Topic<msg::Health> health_t(p);
  Topic<msg::JointCommand> cmd_t(p);
  Reader<msg::Health> health(p, health_t, &rejects);
  Reader<msg::JointCommand> cmds(p, cmd_t, &rejects);
  sim.signal(SIGSTOP);
  msg::Health h{};
  const auto controller_health_is = [&](quadnav_msg_HealthState state) {
    return wait_until(
        [&] {
          while (health.take(h)) {
            if (field_view(h.name) == "controller_service" && h.state == state) return true;
          }
          return false;
        },
        std::chrono::seconds(10));
  };
  EXPECT_TRUE(controller_health_is(quadnav_msg_HEALTH_DEGRADED));
  msg::JointCommand last{};
  bool damping = false;
  wait_until(
      [&] {
        while (cmds.take(last))
          damping =
              last.kp_nm_rad[0] == 0.0 && last.kd_nm_s_rad[0] > 0.0 && last.tau_ff_nm[0] == 0.0;
        return damping;
      },
      std::chrono::seconds(5));
  EXPECT_TRUE(damping) << "no damping command after the joint states stopped";
  sim.signal(SIGCONT);
  EXPECT_TRUE(controller_health_is(quadnav_msg_HEALTH_READY));
}

TEST(ControllerService, OnHardwareWhereEveryTickIsZeroItDampsWhenJointStatesStop) {
  // the robot's drivers stamp every joint state with tick 0 (docs/contract.md): the damping
  // after stale_state_ms must not wait for a tick above 0 (it did until 2026-12-24)
  const uint32_t domain = testing::domains::kControllerHardwareTicks;
  testing::TempDir dir;
  const auto ctl_cfg = dir.path() / "controller.yaml";
  std::ofstream(ctl_cfg) << "estimator: ground_truth\n";
  testing::ChildProcess controller(
      {CONTROLLER_SERVICE_EXE, "--domain", std::to_string(domain), "--dds-config", "loopback",
       "--config", ctl_cfg.string(), "--log-level", "warn"},
      {}, (dir.path() / "controller.log").string());
  Logger log = make_logger("controller_service_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::JointState> js_t(p);
  Topic<msg::GroundTruth> gt_t(p);
  Topic<msg::JointCommand> cmd_t(p);
  Topic<msg::Health> health_t(p);
  const HeaderStamp stamp{"test-robot", nullptr};
  Writer<msg::JointState> js_w(p, js_t, stamp);
  Writer<msg::GroundTruth> gt_w(p, gt_t, stamp);
  Reader<msg::JointCommand> cmds(p, cmd_t, &rejects);
  Reader<msg::Health> health(p, health_t, &rejects);
  ASSERT_TRUE(wait_until([&] { return js_w.matched() > 0 && gt_w.matched() > 0; },
                         std::chrono::seconds(10)));
  msg::JointState js{};
  js.joint_count = msg::kNumJoints;
  for (int leg = 0; leg < 4; ++leg) {
    js.q_rad[3 * leg + 1] = 0.8;
    js.q_rad[3 * leg + 2] = -1.6;
  }
  msg::GroundTruth gt{};
  gt.quat_world_body[0] = 1.0;
  gt.p_world_m[2] = 0.29;
  // 0.4 s of joint states at 500 Hz, every one tick 0, then none
  for (int k = 0; k < 200; ++k) {
    gt_w.publish(gt);
    js_w.publish(js);
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  msg::JointCommand last{};
  int answered = 0;
  bool damping = false;
  wait_until(
      [&] {
        while (cmds.take(last)) {
          ++answered;
          damping =
              last.kp_nm_rad[0] == 0.0 && last.kd_nm_s_rad[0] > 0.0 && last.tau_ff_nm[0] == 0.0;
        }
        return damping;
      },
      std::chrono::seconds(5));
  EXPECT_GT(answered, 0) << testing::read_text((dir.path() / "controller.log").string());
  EXPECT_TRUE(damping) << "no damping command after the joint states stopped; log: "
                       << testing::read_text((dir.path() / "controller.log").string());
  msg::Health h{};
  EXPECT_TRUE(wait_until(
      [&] {
        while (health.take(h)) {
          if (field_view(h.name) == "controller_service" &&
              h.state == quadnav_msg_HEALTH_DEGRADED) {
            return true;
          }
        }
        return false;
      },
      std::chrono::seconds(5)));
  EXPECT_TRUE(controller.running());
}

TEST(ControllerService, OnGroundTruthItIgnoresThePreviousEpisodesLastState) {
  // An episode ends, the sim resets (its clock back to 0) and the controller's reader still
  // holds the last ground truth of the episode before: 5 m away, stamped 10 s. The first joint
  // state of the new episode comes before its own ground truth. The controller must wait for
  // that one, not plan from the old pose.
  const uint32_t domain = testing::domains::kControllerStaleTruth;
  testing::TempDir dir;
  const auto ctl_cfg = dir.path() / "controller.yaml";
  std::ofstream(ctl_cfg) << "clock: sim\nestimator: ground_truth\n";
  testing::ChildProcess controller(
      {CONTROLLER_SERVICE_EXE, "--domain", std::to_string(domain), "--dds-config", "loopback",
       "--config", ctl_cfg.string(), "--log-level", "warn"},
      {}, (dir.path() / "controller.log").string());
  Logger log = make_logger("controller_service_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::JointState> js_t(p);
  Topic<msg::GroundTruth> gt_t(p);
  Topic<msg::StateEstimate> est_t(p);
  Clock sim_clock(Clock::Kind::kSim);
  const HeaderStamp stamp{"test-sim", &sim_clock};
  Writer<msg::JointState> js_w(p, js_t, stamp);
  Writer<msg::GroundTruth> gt_w(p, gt_t, stamp);
  Reader<msg::StateEstimate> est_r(p, est_t, &rejects);
  ASSERT_TRUE(wait_until([&] { return js_w.matched() > 0 && gt_w.matched() > 0; },
                         std::chrono::seconds(10)));

  msg::GroundTruth gt{};
  gt.quat_world_body[0] = 1.0;
  gt.p_world_m[0] = 5.0;
  gt.p_world_m[1] = 5.0;
  gt.p_world_m[2] = 0.29;
  gt.tick = 5000;
  sim_clock.advance_to(10'000'000'000);
  gt_w.publish(gt);  // the old episode's last state
  std::this_thread::sleep_for(std::chrono::milliseconds(200));

  sim_clock.reset();
  msg::JointState js{};
  js.joint_count = msg::kNumJoints;
  gt.p_world_m[0] = 0.0;
  gt.p_world_m[1] = 0.0;
  int estimates = 0;
  msg::StateEstimate e{};
  for (uint64_t tick = 0; tick < 50; ++tick) {
    sim_clock.advance_to(static_cast<int64_t>(tick) * 2'000'000);
    js.tick = tick;
    js.frame_taken = tick % 5 == 0;  // the estimates that go out on sim time: the frames'
    gt.tick = tick;
    js_w.publish(js);
    // the new state comes late, but within the controller's 50 ms
    std::this_thread::sleep_for(std::chrono::milliseconds(tick == 0 ? 20 : 2));
    gt_w.publish(gt);
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    while (est_r.take(e)) {
      ++estimates;
      EXPECT_LT(std::hypot(e.p_world_m[0], e.p_world_m[1]), 0.5)
          << "the controller estimated the robot at (" << e.p_world_m[0] << ", " << e.p_world_m[1]
          << "): the previous episode's pose";
    }
  }
  EXPECT_GT(estimates, 0) << testing::read_text((dir.path() / "controller.log").string());
  EXPECT_TRUE(controller.running());
}

TEST(ControllerService, AnAnswerToAFrameFarAheadDoesNotEndTheWaitForTheNamedOne) {
  // In lockstep the joint state names the frame whose COM command takes effect at its tick, and
  // the controller waits for that answer. A command for a frame no camera has taken yet (from a
  // foreign publisher) used to count as "a newer frame answered" and end every wait for good.
  const uint32_t domain = testing::domains::kControllerStrayAnswer;
  testing::TempDir dir;
  const auto ctl_cfg = dir.path() / "controller.yaml";
  std::ofstream(ctl_cfg) << "clock: sim\nestimator: ground_truth\nanswer_wait_ms: 30000\n";
  testing::ChildProcess controller(
      {CONTROLLER_SERVICE_EXE, "--domain", std::to_string(domain), "--dds-config", "loopback",
       "--config", ctl_cfg.string(), "--log-level", "warn"},
      {}, (dir.path() / "controller.log").string());
  Logger log = make_logger("controller_service_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::JointState> js_t(p);
  Topic<msg::GroundTruth> gt_t(p);
  Topic<msg::ComCommand> com_t(p);
  Topic<msg::JointCommand> cmd_t(p);
  Clock sim_clock(Clock::Kind::kSim);
  const HeaderStamp stamp{"test-sim", &sim_clock};
  Writer<msg::JointState> js_w(p, js_t, stamp);
  Writer<msg::GroundTruth> gt_w(p, gt_t, stamp);
  Writer<msg::ComCommand> com_w(p, com_t, HeaderStamp{"test-perception", &sim_clock});
  Reader<msg::JointCommand> cmd_r(p, cmd_t, &rejects);
  ASSERT_TRUE(
      wait_until([&] { return js_w.matched() > 0 && gt_w.matched() > 0 && com_w.matched() > 0; },
                 std::chrono::seconds(10)));

  msg::GroundTruth gt{};
  gt.quat_world_body[0] = 1.0;
  gt.p_world_m[2] = 0.29;
  msg::JointState js{};
  js.joint_count = msg::kNumJoints;
  js.com_named = true;
  msg::JointCommand cmd{};
  auto answered = [&](uint64_t tick, std::chrono::milliseconds within) {
    return wait_until([&] { return cmd_r.take(cmd) && cmd.tick == tick; }, within);
  };
  // a warm-up tick naming frame 1, answered: once its command comes back, the controller's
  // readers know this test's writers (a writer matched is not yet a reader that knows it)
  js.com_frame = 1;
  ASSERT_TRUE(wait_until(
      [&] {
        gt_w.publish(gt);
        js_w.publish(js);
        msg::ComCommand first{};
        first.source_frame_id = 1;
        com_w.publish(first);
        return answered(0, std::chrono::milliseconds(200));
      },
      std::chrono::seconds(20)))
      << testing::read_text((dir.path() / "controller.log").string());

  msg::ComCommand stray{};
  stray.source_frame_id = uint64_t{1} << 60;
  com_w.publish(stray);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  constexpr uint64_t kNamed = 7;
  sim_clock.advance_to(2'000'000);  // the next tick
  gt_w.publish(gt);
  js.tick = 1;
  js.com_frame = kNamed;
  js_w.publish(js);
  EXPECT_FALSE(answered(1, std::chrono::milliseconds(500)))
      << "the tick was answered before the command of frame " << kNamed << " came";

  msg::ComCommand answer{};
  answer.source_frame_id = kNamed;
  com_w.publish(answer);
  EXPECT_TRUE(answered(1, std::chrono::seconds(10)))
      << testing::read_text((dir.path() / "controller.log").string());
  EXPECT_TRUE(controller.running());
}

TEST(ControllerService, StopsOnJointStatesASimStepOtherThanItsTickApartAndTicksAsTold) {
  // A sim stepping 1 ms drives a controller ticking 2 ms: it used to walk its gait, swings and
  // estimate at twice the sim's pace. It now stops, naming both steps; told tick_s: 0.001, it
  // answers the same joint states.
  const uint32_t domain = testing::domains::kControllerTick;
  testing::TempDir dir;
  Logger log = make_logger("controller_service_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::JointState> js_t(p);
  Topic<msg::GroundTruth> gt_t(p);
  Topic<msg::JointCommand> cmd_t(p);
  Clock sim_clock(Clock::Kind::kSim);
  const HeaderStamp stamp{"test-sim", &sim_clock};
  Writer<msg::JointState> js_w(p, js_t, stamp);
  Writer<msg::GroundTruth> gt_w(p, gt_t, stamp);
  Reader<msg::JointCommand> cmd_r(p, cmd_t, &rejects);
  msg::GroundTruth gt{};
  gt.quat_world_body[0] = 1.0;
  gt.p_world_m[2] = 0.29;
  msg::JointState js{};
  js.joint_count = msg::kNumJoints;
  msg::JointCommand cmd{};
  // ticks 1 ms of sim time apart, each sent once the one before is answered
  auto tick_at_1ms = [&](uint64_t tick,
                         std::chrono::milliseconds within = std::chrono::seconds(5)) {
    sim_clock.advance_to(static_cast<int64_t>(tick) * 1'000'000);
    gt_w.publish(gt);
    js.tick = tick;
    js_w.publish(js);
    return wait_until([&] { return cmd_r.take_latest(cmd) && cmd.tick == tick; }, within);
  };
  constexpr auto kRetry = std::chrono::milliseconds(200);

  const auto two_ms = dir.path() / "two_ms.yaml";
  std::ofstream(two_ms) << "clock: sim\nestimator: ground_truth\n";
  const auto two_ms_log = dir.path() / "two_ms.log";
  {
    testing::ChildProcess controller(
        {CONTROLLER_SERVICE_EXE, "--domain", std::to_string(domain), "--dds-config", "loopback",
         "--config", two_ms.string(), "--log-level", "warn"},
        {}, two_ms_log.string());
    ASSERT_TRUE(wait_until([&] { return js_w.matched() > 0 && gt_w.matched() > 0; },
                           std::chrono::seconds(10)));
    // the first tick answered (a writer matched is not yet a reader that knows it)
    ASSERT_TRUE(wait_until([&] { return tick_at_1ms(10, kRetry); }, std::chrono::seconds(20)))
        << testing::read_text(two_ms_log.string());
    sim_clock.advance_to(11'000'000);
    gt_w.publish(gt);
    js.tick = 11;
    js_w.publish(js);
    int status = 0;
    ASSERT_TRUE(controller.wait_exit(std::chrono::seconds(10), &status))
        << testing::read_text(two_ms_log.string());
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 2) << status;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    EXPECT_FALSE(cmd_r.take_latest(cmd) && cmd.tick == 11)
        << "a tick 1 ms after the last was answered";
    const std::string text = testing::read_text(two_ms_log.string());
    EXPECT_NE(text.find("ticks 10 and 11 are 1 ms of sim time apart, 1 ms a tick, but this "
                        "controller's tick is 2 ms (tick_s)"),
              std::string::npos)
        << text;
  }

  const auto one_ms = dir.path() / "one_ms.yaml";
  std::ofstream(one_ms) << "clock: sim\nestimator: ground_truth\ntick_s: 0.001\n";
  testing::ChildProcess controller(
      {CONTROLLER_SERVICE_EXE, "--domain", std::to_string(domain), "--dds-config", "loopback",
       "--config", one_ms.string(), "--log-level", "warn"},
      {}, (dir.path() / "one_ms.log").string());
  ASSERT_TRUE(wait_until([&] { return tick_at_1ms(20, kRetry); }, std::chrono::seconds(20)))
      << testing::read_text((dir.path() / "one_ms.log").string());
  for (uint64_t tick = 21; tick < 40; ++tick) {
    ASSERT_TRUE(tick_at_1ms(tick)) << "tick " << tick << " not answered\n"
                                   << testing::read_text((dir.path() / "one_ms.log").string());
  }
  EXPECT_TRUE(controller.running());
}

TEST(ControllerService, OnTheKalmanEstimatorItIgnoresThePreviousEpisodesLastImuSample) {
  // As above, with the IMU: the reader still holds the old episode's last sample, stamped
  // 10 s and turned a quarter turn. The first joint state of the new episode comes before its
  // own IMU sample; the estimator must start from that one, not from the old orientation.
  const uint32_t domain = testing::domains::kControllerKalmanReset;
  testing::TempDir dir;
  const auto ctl_cfg = dir.path() / "controller.yaml";
  std::ofstream(ctl_cfg) << "clock: sim\nestimator: kalman\n";
  testing::ChildProcess controller(
      {CONTROLLER_SERVICE_EXE, "--domain", std::to_string(domain), "--dds-config", "loopback",
       "--config", ctl_cfg.string(), "--log-level", "warn"},
      {}, (dir.path() / "controller.log").string());
  Logger log = make_logger("controller_service_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::JointState> js_t(p);
  Topic<msg::Imu> imu_t(p);
  Topic<msg::StateEstimate> est_t(p);
  Clock sim_clock(Clock::Kind::kSim);
  const HeaderStamp stamp{"test-sim", &sim_clock};
  Writer<msg::JointState> js_w(p, js_t, stamp);
  Writer<msg::Imu> imu_w(p, imu_t, stamp);
  Reader<msg::StateEstimate> est_r(p, est_t, &rejects);
  ASSERT_TRUE(wait_until([&] { return js_w.matched() > 0 && imu_w.matched() > 0; },
                         std::chrono::seconds(10)));

  msg::Imu imu{};
  imu.accel_body_mps2[2] = 9.81;
  imu.quat_world_body[0] = std::sqrt(0.5);  // yaw +90 degrees
  imu.quat_world_body[3] = std::sqrt(0.5);
  sim_clock.advance_to(10'000'000'000);
  imu_w.publish(imu);  // the old episode's last sample
  std::this_thread::sleep_for(std::chrono::milliseconds(200));

  sim_clock.reset();
  imu.quat_world_body[0] = 1.0;
  imu.quat_world_body[3] = 0.0;
  msg::JointState js{};
  js.joint_count = msg::kNumJoints;
  int estimates = 0;
  msg::StateEstimate e{};
  for (uint64_t tick = 0; tick < 50; ++tick) {
    sim_clock.advance_to(static_cast<int64_t>(tick) * 2'000'000);
    js.tick = tick;
    js.frame_taken = tick % 5 == 0;
    js_w.publish(js);
    // the new sample comes late, but within the controller's 50 ms
    std::this_thread::sleep_for(std::chrono::milliseconds(tick == 0 ? 20 : 2));
    imu_w.publish(imu);
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    while (est_r.take(e)) {
      ++estimates;
      EXPECT_LT(std::abs(e.quat_world_body[3]), 0.1)
          << "the estimate is turned (quaternion z " << e.quat_world_body[3]
          << "): the previous episode's orientation";
    }
  }
  EXPECT_GT(estimates, 0) << testing::read_text((dir.path() / "controller.log").string());
  EXPECT_TRUE(controller.running());
}

TEST(ControllerService, OnSimTimeSendsOnlyTheEstimatesFramesPairWith) {
  // Estimates are made every 10 ms; frames are taken at ticks 0, 38 and 76 (0, 76, 152 ms).
  // Perception pairs each with the newest estimate stamped 4 ms before it, so the controller
  // sends just those, each promising that none follows it up to that moment.
  const uint32_t domain = testing::domains::kControllerFrameEstimates;
  testing::TempDir dir;
  const auto ctl_cfg = dir.path() / "controller.yaml";
  std::ofstream(ctl_cfg) << "clock: sim\nestimator: ground_truth\n";
  testing::ChildProcess controller(
      {CONTROLLER_SERVICE_EXE, "--domain", std::to_string(domain), "--dds-config", "loopback",
       "--config", ctl_cfg.string(), "--log-level", "warn"},
      {}, (dir.path() / "controller.log").string());
  Logger log = make_logger("controller_service_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::JointState> js_t(p);
  Topic<msg::GroundTruth> gt_t(p);
  Topic<msg::JointCommand> cmd_t(p);
  Topic<msg::StateEstimate> est_t(p);
  Clock sim_clock(Clock::Kind::kSim);
  const HeaderStamp stamp{"test-sim", &sim_clock};
  Writer<msg::JointState> js_w(p, js_t, stamp);
  Writer<msg::GroundTruth> gt_w(p, gt_t, stamp);
  Reader<msg::JointCommand> cmd_r(p, cmd_t, &rejects, QosProfile::kCommand);
  Reader<msg::StateEstimate> est_r(p, est_t, &rejects, QosProfile::kSensorComplete, 64);
  ASSERT_TRUE(
      wait_until([&] { return js_w.matched() > 0 && gt_w.matched() > 0 && est_r.matched() > 0; },
                 std::chrono::seconds(10)));

  msg::GroundTruth gt{};
  gt.quat_world_body[0] = 1.0;
  gt.p_world_m[2] = 0.29;
  msg::JointState js{};
  js.joint_count = msg::kNumJoints;
  msg::JointCommand cmd{};
  // a writer matched is not yet a reader that knows it: until a tick is answered (its ground
  // truth and joint state both in), one the sequence below does not count, at 10 s of sim time
  ASSERT_TRUE(wait_until(
      [&] {
        sim_clock.advance_to(10'000'000'000);
        gt.tick = js.tick = 5000;
        gt_w.publish(gt);
        js_w.publish(js);
        return wait_until([&] { return cmd_r.take_latest(cmd) && cmd.tick == 5000; },
                          std::chrono::milliseconds(200));
      },
      std::chrono::seconds(20)))
      << testing::read_text((dir.path() / "controller.log").string());
  sim_clock.reset();  // the sequence starts a new episode: the controller resets
  std::vector<msg::StateEstimate> sent;
  msg::StateEstimate e{};
  for (uint64_t tick = 0; tick <= 80; ++tick) {
    sim_clock.advance_to(static_cast<int64_t>(tick) * 2'000'000);
    gt.tick = tick;
    gt.p_world_m[0] = 0.001 * static_cast<double>(tick);  // which tick an estimate is of
    gt_w.publish(gt);
    js.tick = tick;
    js.frame_taken = tick == 0 || tick == 38 || tick == 76;
    js_w.publish(js);
    // lockstep: the next tick once this one is answered
    ASSERT_TRUE(wait_until([&] { return cmd_r.take_latest(cmd) && cmd.tick == tick; },
                           std::chrono::seconds(10)))
        << "no cmd/joint for tick " << tick << "\n"
        << testing::read_text((dir.path() / "controller.log").string());
    while (est_r.take(e)) sent.push_back(e);
  }
  wait_until(
      [&] {
        while (est_r.take(e)) sent.push_back(e);
        return sent.size() >= 3;
      },
      std::chrono::seconds(5));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // and nothing more comes
  while (est_r.take(e)) sent.push_back(e);
  ASSERT_EQ(sent.size(), 3u) << "estimates sent for 3 frames";
  // tick 0: none stamped before -4 ms, so the first after it, with no promise
  EXPECT_EQ(sent[0].header.stamp_ns, 0);
  EXPECT_EQ(sent[0].complete_to_ns, 0);
  // 76 ms: the estimate of 70 ms (tick 35), complete to 72 ms
  EXPECT_EQ(sent[1].header.stamp_ns, 70'000'000);
  EXPECT_NEAR(sent[1].p_world_m[0], 0.035, 1e-9);
  EXPECT_EQ(sent[1].complete_to_ns, 72'000'000);
  // 152 ms: the estimate of 140 ms (tick 70), complete to 148 ms
  EXPECT_EQ(sent[2].header.stamp_ns, 140'000'000);
  EXPECT_NEAR(sent[2].p_world_m[0], 0.070, 1e-9);
  EXPECT_EQ(sent[2].complete_to_ns, 148'000'000);
  EXPECT_TRUE(controller.running());
}

TEST(ControllerService, RefusesAnEstimateRateTooSlowForSimTime) {
  testing::TempDir dir;
  const auto slow_sim = dir.path() / "slow_sim.yaml";
  std::ofstream(slow_sim) << "clock: sim\nsim_estimates: all\nestimate_rate_hz: 50\n";
  const auto frames_sim = dir.path() / "frames_sim.yaml";
  std::ofstream(frames_sim) << "clock: sim\nestimate_rate_hz: 50\n";
  const auto slow_wall = dir.path() / "slow_wall.yaml";
  std::ofstream(slow_wall) << "clock: wall\nestimate_rate_hz: 50\n";
  std::string output;
  EXPECT_EQ(testing::run_command({CONTROLLER_SERVICE_EXE, "--config", slow_sim.string(), "--check"},
                                 &output),
            2)
      << output;
  EXPECT_NE(output.find("key 'estimate_rate_hz'"), std::string::npos) << output;
  EXPECT_NE(output.find("at least 100 Hz"), std::string::npos) << output;
  // sending only the frames' estimates, perception need not wait for the next one
  EXPECT_EQ(testing::run_command(
                {CONTROLLER_SERVICE_EXE, "--config", frames_sim.string(), "--check"}, &output),
            0)
      << output;
  // on the wall clock perception pairs frames with the newest estimate: any rate will do
  EXPECT_EQ(testing::run_command(
                {CONTROLLER_SERVICE_EXE, "--config", slow_wall.string(), "--check"}, &output),
            0)
      << output;
}

}  // namespace
}  // namespace quadnav

// sim_service over DDS with a small controller process in lockstep: the robot stands, time
// advances, a reset to a missing scene fails cleanly, bad joint commands are refused.

#include <sys/stat.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <thread>

#include "quadnav/services/dds.hpp"
#include "quadnav/services/logging.hpp"
#include "quadnav/sim/sim_config.hpp"
#include "test_support.hpp"

namespace quadnav {
namespace {

using namespace services;
using ::testing::HasSubstr;
using testing::wait_until;

constexpr uint32_t kDomain = testing::domains::kSimService;

TEST(SimService, StandsInLockstepWithAControllerAndSurvivesBadInput) {
  testing::TempDir dir;
  const auto config = dir.path() / "sim.yaml";
  std::ofstream(config)
      << "mode: lockstep\nclock: sim\nscene_seed: 1000\nlockstep_timeout_ms: 200\n";
  const std::string dom = std::to_string(kDomain);
  testing::ChildProcess controller(
      {STAND_CONTROLLER_EXE, "--domain", dom, "--dds-config", "loopback", "--log-level", "warn"},
      {}, (dir.path() / "controller.log").string());
  testing::ChildProcess sim({SIM_SERVICE_EXE, "--domain", dom, "--dds-config", "loopback",
                             "--config", config.string(), "--log-level", "warn"},
                            {}, (dir.path() / "sim.log").string());

  Logger log = make_logger("sim_service_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(kDomain, testing::loopback_config());
  Topic<msg::GroundTruth> truth_t(p);
  Topic<msg::Health> health_t(p);
  Topic<msg::EpisodeControl> control_t(p);
  Topic<msg::EpisodeStatus> status_t(p);
  Topic<msg::EpisodeEvent> event_t(p);
  Topic<msg::JointCommand> cmd_t(p);
  Topic<msg::DepthFrame> depth_t(p);
  Reader<msg::GroundTruth> truth(p, truth_t, &rejects);
  Reader<msg::Health> health(p, health_t, &rejects);
  Reader<msg::EpisodeStatus> status(p, status_t, &rejects);
  Reader<msg::EpisodeEvent> events(p, event_t, &rejects);
  Reader<msg::DepthFrame> depth(p, depth_t, &rejects);
  Writer<msg::EpisodeControl> control(p, control_t, HeaderStamp{"test", nullptr});
  Writer<msg::JointCommand> bad_cmd(p, cmd_t, HeaderStamp{"intruder", nullptr});

  msg::GroundTruth gt{};
  ASSERT_TRUE(
      wait_until([&] { return truth.take_latest(gt) && gt.tick > 2500; }, std::chrono::seconds(60)))
      << "sim time did not reach 5 s";
  EXPECT_GT(gt.p_world_m[2], 0.2) << "the robot is not standing";
  auto frame = std::make_unique<msg::DepthFrame>();
  ASSERT_TRUE(wait_until([&] { return depth.take(*frame); }, std::chrono::seconds(10)));
  EXPECT_EQ(frame->width, 128);
  EXPECT_EQ(frame->height, 128);

  // a malformed joint command is refused and counted; the sim keeps stepping
  msg::JointCommand c{};
  c.joint_count = 12;
  c.tau_ff_nm[3] = std::nan("");
  // keep-last-1: the controller's next command can replace ours before the sim takes it, so
  // send until the sim's health counts a rejection
  msg::Health h{};
  EXPECT_TRUE(wait_until(
      [&] {
        bad_cmd.publish(c);
        return wait_until(
            [&] {
              while (health.take(h)) {
                if (field_view(h.name) == "sim_service" && h.samples_rejected >= 1) return true;
              }
              return false;
            },
            std::chrono::milliseconds(300));
      },
      std::chrono::seconds(20)));

  // a reset to a missing scene fails with a reason and the sim stays up
  msg::EpisodeControl reset{};
  reset.episode_id = 7;
  reset.command = quadnav_msg_EPISODE_RESET;
  reset.model = quadnav_msg_ROBOT_CONCRETE;
  set_field(reset.scene_path, "/nonexistent/scene.yaml");
  control.publish(reset);
  msg::EpisodeStatus s{};
  ASSERT_TRUE(wait_until(
      [&] {
        while (status.take(s)) {
          if (s.episode_id == 7) return true;
        }
        return false;
      },
      std::chrono::seconds(10)));
  EXPECT_EQ(s.state, quadnav_msg_EPISODE_FAILED);
  EXPECT_THAT(std::string(field_view(s.reason)), HasSubstr("/nonexistent/scene.yaml"));
  msg::EpisodeEvent e{};
  EXPECT_TRUE(wait_until(
      [&] {
        while (events.take(e)) {
          if (e.kind == quadnav_msg_EVENT_RESET_FAILED && e.episode_id == 7) return true;
        }
        return false;
      },
      std::chrono::seconds(5)));
  EXPECT_TRUE(sim.running());
}

// Lockstep with a perception latency: a frame whose answer does not come is sent again as it
// was (the same id and stamp: restamped, it read as a newer frame and perception paired it
// with an estimate the controller could not have sent yet), and sim time stands at the
// frame's tick plus the latency until the answer is in.
TEST(SimService, SendsAnUnansweredFrameAgainAsItWas) {
  constexpr uint32_t domain = testing::domains::kSimServiceResend;
  testing::TempDir dir;
  const auto config = dir.path() / "sim.yaml";
  std::ofstream(config) << "mode: lockstep\nclock: sim\nscene_seed: 1000\n"
                           "lockstep_timeout_ms: 20000\nnav_latency_ms: 12\n";
  const std::string dom = std::to_string(domain);
  testing::ChildProcess controller(
      {STAND_CONTROLLER_EXE, "--domain", dom, "--dds-config", "loopback", "--log-level", "warn"},
      {}, (dir.path() / "controller.log").string());
  testing::ChildProcess sim({SIM_SERVICE_EXE, "--domain", dom, "--dds-config", "loopback",
                             "--config", config.string(), "--log-level", "error"},
                            {}, (dir.path() / "sim.log").string());

  Logger log = make_logger("sim_service_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::DepthFrame> depth_t(p);
  Topic<msg::ComCommand> com_t(p);
  Topic<msg::GroundTruth> truth_t(p);
  Reader<msg::DepthFrame> depth(p, depth_t, &rejects);
  Reader<msg::GroundTruth> truth(p, truth_t, &rejects);
  Writer<msg::ComCommand> answers(p, com_t, HeaderStamp{"test", nullptr});
  auto frame = std::make_unique<msg::DepthFrame>();
  auto answer = [&](uint64_t frame_id) {
    msg::ComCommand stand{};
    stand.source_frame_id = frame_id;
    answers.publish(stand);
  };
  // frames newer than the last one answered (a copy of an answered one may still arrive)
  uint64_t answered = 0;
  auto next_frame = [&](std::chrono::milliseconds within) {
    return wait_until([&] { return depth.take(*frame) && frame->frame_id > answered; }, within);
  };

  // answer a few frames (the sim started before this reader matched may not have had one)
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(next_frame(std::chrono::seconds(30))) << "no depth frame";
    answered = frame->frame_id;
    answer(answered);
  }
  // this one stays unanswered: it comes again after 500 ms, as it was
  ASSERT_TRUE(next_frame(std::chrono::seconds(10)));
  // ... though an answer to a frame not taken yet comes, as a foreign publisher might send: it
  // used to count as every frame answered, and the sim went on without waiting again (sent
  // only now: the command topic keeps the last sample, and the stray would have taken the place
  // of the answer before)
  answer(uint64_t{1} << 60);
  const uint64_t id = frame->frame_id;
  const int64_t stamp = frame->header.stamp_ns;
  const uint64_t seq = frame->header.seq;
  const auto taken = std::chrono::steady_clock::now();
  ASSERT_TRUE(next_frame(std::chrono::seconds(5))) << "the unanswered frame was not sent again";
  EXPECT_GE(std::chrono::steady_clock::now() - taken, std::chrono::milliseconds(300));
  EXPECT_EQ(frame->frame_id, id);
  EXPECT_EQ(frame->header.stamp_ns, stamp) << "sent again with another stamp";
  EXPECT_EQ(frame->header.seq, seq);
  // sim time stands at the frame's tick plus the 12 ms latency (6 ticks) meanwhile
  msg::GroundTruth gt{};
  while (truth.take(gt)) {
  }
  EXPECT_LE(gt.header.stamp_ns, stamp + 12'000'000);
  // once answered, the sim goes on to the next frame, one camera period later
  answer(id);
  ASSERT_TRUE(wait_until(
      [&] {
        if (!depth.take(*frame)) return false;
        if (frame->frame_id == id) return false;  // a copy still on its way
        return true;
      },
      std::chrono::seconds(10)))
      << "the sim did not go on once the frame was answered";
  EXPECT_EQ(frame->frame_id, id + 1);
  EXPECT_NEAR(static_cast<double>(frame->header.stamp_ns - stamp) * 1e-9, 1.0 / 13.0, 0.003);
  EXPECT_TRUE(sim.running());
}

// A DDS reader wakes a waitset for as long as it holds a sample not yet taken: a wait that
// watched a topic it does not take turned into a spin on a core. How much CPU the sim uses
// over a couple of seconds tells the two apart by far (a spin uses about a core's second per
// second, a sleeping sim a few milliseconds).
constexpr auto kCpuWindow = std::chrono::seconds(2);
constexpr double kSleepingCpuS = 0.4;

double cpu_over_window(pid_t pid) {
  const double before = testing::cpu_seconds(pid);
  std::this_thread::sleep_for(kCpuWindow);
  const double after = testing::cpu_seconds(pid);
  EXPECT_GE(before, 0.0) << "cannot read the sim's CPU time";
  return after - before;
}

// stopped (no autostart), with a cmd/joint it leaves unread: it sleeps until a reset or start
TEST(SimService, AStoppedSimSleepsThoughACommandIsWaiting) {
  constexpr uint32_t domain = testing::domains::kSimServiceIdle;
  testing::TempDir dir;
  const auto config = dir.path() / "sim.yaml";
  std::ofstream(config) << "mode: lockstep\nclock: sim\nautostart: false\n";
  const std::string dom = std::to_string(domain);
  testing::ChildProcess sim({SIM_SERVICE_EXE, "--domain", dom, "--dds-config", "loopback",
                             "--config", config.string(), "--log-level", "warn"},
                            {}, (dir.path() / "sim.log").string());
  Logger log = make_logger("sim_service_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::Health> health_t(p);
  Topic<msg::JointCommand> cmd_t(p);
  Reader<msg::Health> health(p, health_t, &rejects);
  Writer<msg::JointCommand> cmd(p, cmd_t, HeaderStamp{"test", nullptr});
  msg::Health h{};
  ASSERT_TRUE(wait_until(
      [&] {
        while (health.take(h)) {
          if (field_view(h.name) == "sim_service" && h.state == quadnav_msg_HEALTH_READY) {
            return true;
          }
        }
        return false;
      },
      std::chrono::seconds(30)))
      << "the sim did not come up";
  ASSERT_TRUE(wait_until([&] { return cmd.matched() >= 1; }, std::chrono::seconds(10)));
  msg::JointCommand c{};
  c.joint_count = msg::kNumJoints;
  for (int i = 0; i < 5; ++i) {
    cmd.publish(c);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_LT(cpu_over_window(sim.pid()), kSleepingCpuS);
  EXPECT_TRUE(sim.running());
}

// running in lockstep with no controller, so waiting for the first tick's command, with an
// episode/control sample in that it handles at the next tick: it sleeps out the wait, and
// its heartbeat goes on through it (a wait of the whole 30 s would read as a stalled loop)
TEST(SimService, WaitingOnADeadControllerItSleepsThoughAControlSampleIsWaiting) {
  constexpr uint32_t domain = testing::domains::kSimServiceDeadController;
  testing::TempDir dir;
  const auto config = dir.path() / "sim.yaml";
  std::ofstream(config) << "mode: lockstep\nclock: sim\nscene_seed: 1000\n"
                           "lockstep_timeout_ms: 30000\nstall_timeout_ms: 1200\n";
  const std::string dom = std::to_string(domain);
  testing::ChildProcess sim({SIM_SERVICE_EXE, "--domain", dom, "--dds-config", "loopback",
                             "--config", config.string(), "--log-level", "error"},
                            {}, (dir.path() / "sim.log").string());
  Logger log = make_logger("sim_service_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::GroundTruth> truth_t(p);
  Topic<msg::EpisodeControl> control_t(p);
  Reader<msg::GroundTruth> truth(p, truth_t, &rejects);
  Writer<msg::EpisodeControl> control(p, control_t, HeaderStamp{"test", nullptr});
  Topic<msg::Health> health_t(p);
  Reader<msg::Health> health(p, health_t, &rejects, TopicTraits<msg::Health>::kQos, 64);
  msg::GroundTruth gt{};
  ASSERT_TRUE(wait_until([&] { return truth.take_latest(gt); }, std::chrono::seconds(30)))
      << "the sim did not start stepping";
  ASSERT_TRUE(wait_until([&] { return control.matched() >= 1; }, std::chrono::seconds(10)));
  msg::EpisodeControl stop{};
  stop.command = quadnav_msg_EPISODE_STOP;
  control.publish(stop);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  msg::Health h{};
  while (health.take(h)) {
  }
  EXPECT_LT(cpu_over_window(sim.pid()), kSleepingCpuS);
  int ready = 0;
  while (health.take(h)) {
    EXPECT_NE(h.state, quadnav_msg_HEALTH_FAILED) << field_view(h.message);
    ready += h.state == quadnav_msg_HEALTH_READY ? 1 : 0;
  }
  EXPECT_GE(ready, 3);
  // still waiting on the first command: no tick went by
  while (truth.take(gt)) {
  }
  EXPECT_LE(gt.tick, 1u);
  EXPECT_TRUE(sim.running());
}

// A joint command the sim refuses (here a joint speed past 500 rad/s, as a fallen robot's
// controller can send) still answers its tick: lockstep steps on with the last command at once.
// Before 2026-12-25 the sim waited lockstep_timeout_ms (here 30 s) for another answer, and a
// trainer waiting on its frames gave up first.
TEST(SimService, ARefusedJointCommandAnswersItsTickInLockstep) {
  testing::TempDir dir;
  const auto config = dir.path() / "sim.yaml";
  std::ofstream(config)
      << "mode: lockstep\nclock: sim\nscene_seed: 1000\nlockstep_timeout_ms: 30000\n";
  const uint32_t domain = testing::domains::kSimServiceRefusedCommand;
  testing::ChildProcess sim({SIM_SERVICE_EXE, "--domain", std::to_string(domain), "--dds-config",
                             "loopback", "--config", config.string(), "--log-level", "warn"},
                            {}, (dir.path() / "sim.log").string());
  Logger log = make_logger("sim_service_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::JointState> state_t(p);
  Topic<msg::JointCommand> cmd_t(p);
  Reader<msg::JointState> states(p, state_t, &rejects);
  Writer<msg::JointCommand> cmds(p, cmd_t, HeaderStamp{"controller", nullptr});
  constexpr uint64_t kRefusedTick = 40;
  msg::JointState js{};
  uint64_t newest = 0;
  bool refused_sent = false;
  auto refused_at = std::chrono::steady_clock::now();
  // answers every state; the one of kRefusedTick with a joint speed the sim refuses
  const bool went_on = wait_until(
      [&] {
        while (states.take(js)) {
          newest = std::max<uint64_t>(newest, js.tick);
          msg::JointCommand c{};
          c.tick = js.tick;
          c.joint_count = 12;
          if (js.tick == kRefusedTick) {
            c.dq_des_rad_s[0] = 1000.0;
            refused_sent = true;
            refused_at = std::chrono::steady_clock::now();
          }
          cmds.publish(c);
        }
        return newest > kRefusedTick + 20;
      },
      std::chrono::seconds(20));
  ASSERT_TRUE(refused_sent) << testing::read_text(dir.path() / "sim.log");
  ASSERT_TRUE(went_on) << "no joint state past tick " << newest << "\n"
                       << testing::read_text(dir.path() / "sim.log");
  EXPECT_LT(std::chrono::steady_clock::now() - refused_at, std::chrono::seconds(5));
  EXPECT_THAT(testing::read_text(dir.path() / "sim.log"), HasSubstr("dq_des_rad_s[0]"));
}

}  // namespace
}  // namespace quadnav

// `--check` refuses joint angles the robot cannot take, as a start would, before DDS is up:
// too few for its joints, or text that is not a finite number
TEST(SimService, CheckRefusesInitialJointAnglesTheRobotCannotTake) {
  quadnav::testing::TempDir dir;
  const auto check = [&](const std::string& yaml, std::string* out) {
    const auto file = dir.path() / "sim.yaml";
    std::ofstream(file) << yaml;
    return quadnav::testing::run_command({SIM_SERVICE_EXE, "--config", file.string(), "--check"},
                                         out);
  };
  std::string out;
  EXPECT_EQ(check("initial_q_rad: [0, 0.8]\n", &out), 2) << out;
  EXPECT_NE(out.find("'initial_q_rad': 2 joint angles, but the robot has 12 joints"),
            std::string::npos)
      << out;
  for (const std::string bad : {"nan", "inf", "0.8abc"}) {
    EXPECT_EQ(
        check("initial_q_rad: [" + bad + ", 0.8, -1.6, 0, 0.8, -1.6, 0, 0.8, -1.6, 0, 0.8, -1.6]\n",
              &out),
        2)
        << bad << ": " << out;
    EXPECT_NE(out.find("'" + bad + "' is not a finite number"), std::string::npos) << out;
  }
  EXPECT_EQ(
      check("initial_q_rad: [0, 0.8, -1.6, 0, 0.8, -1.6, 0, 0.8, -1.6, 0, 0.8, -1.6]\n", &out), 0)
      << out;
  // a knee beyond its URDF limits [-2.7, -0.3]
  EXPECT_EQ(check("initial_q_rad: [0, 0.8, 100, 0, 0.8, -1.6, 0, 0.8, -1.6, 0, 0.8, -1.6]\n", &out),
            2)
      << out;
  EXPECT_NE(out.find("angle 2 (FR_knee) is 100 rad, outside its limits [-2.7, -0.3]"),
            std::string::npos)
      << out;
  // an empty list is not the default pose
  EXPECT_EQ(check("initial_q_rad: []\n", &out), 2) << out;
  EXPECT_NE(out.find("'initial_q_rad': empty"), std::string::npos) << out;
}

// a robot without the 12 joints the messages carry, a key given twice and a config that is
// not a file are refused by --check, before DDS is up; none of them blocks it
TEST(SimService, CheckRefusesARobotOfOtherJointsARepeatedKeyAndAPipe) {
  quadnav::testing::TempDir dir;
  std::ifstream in(quadnav::sim::find_data_file("robots/mini_cheetah.urdf"));
  std::stringstream urdf;
  urdf << in.rdbuf();
  std::string text = urdf.str();
  const std::string knee = "<joint name=\"FR_knee\" type=\"revolute\"";
  ASSERT_NE(text.find(knee), std::string::npos);
  text.replace(text.find(knee), knee.size(), "<joint name=\"FR_knee\" type=\"fixed\"");
  const auto eleven = dir.path() / "eleven.urdf";
  std::ofstream(eleven) << text;
  const auto file = dir.path() / "sim.yaml";
  std::ofstream(file) << "urdf: " << eleven.string()
                      << "\ninitial_q_rad: [0, 0.8, -1.6, 0, 0.8, 0, 0.8, -1.6, 0, 0.8, -1.6]\n";
  std::string out;
  EXPECT_EQ(
      quadnav::testing::run_command({SIM_SERVICE_EXE, "--config", file.string(), "--check"}, &out),
      2)
      << out;
  EXPECT_NE(out.find("has 11 revolute joints; quadnav's joint states and commands carry 12"),
            std::string::npos)
      << out;

  // the abstract box has no joints to take them
  std::ofstream(file) << "robot: abstract\nurdf: " << eleven.string() << "\n";
  EXPECT_EQ(
      quadnav::testing::run_command({SIM_SERVICE_EXE, "--config", file.string(), "--check"}, &out),
      2)
      << out;
  EXPECT_NE(out.find("'urdf': only with robot: concrete"), std::string::npos) << out;

  std::ofstream(file) << "health_period_ms: 100\nhealth_period_ms: 5\n";
  EXPECT_EQ(
      quadnav::testing::run_command({SIM_SERVICE_EXE, "--config", file.string(), "--check"}, &out),
      2)
      << out;
  EXPECT_NE(out.find("key 'health_period_ms' appears twice (lines 1 and 2)"), std::string::npos)
      << out;

  const auto fifo = dir.path() / "fifo.yaml";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  std::ofstream(file) << "scene: " << fifo.string() << "\n";
  EXPECT_EQ(quadnav::testing::run_command({SIM_SERVICE_EXE, "--config", file.string(), "--check"},
                                          &out, {}, std::chrono::seconds(20)),
            2)
      << out;
  EXPECT_NE(out.find("not a regular file"), std::string::npos) << out;

  // a relative scene is the config file's neighbour, and a missing one is named by its key
  std::filesystem::create_directories(dir.path() / "etc");
  std::ofstream(dir.path() / "etc" / "sim.yaml") << "scene: scenes/missing.yaml\n";
  EXPECT_EQ(quadnav::testing::run_command({SIM_SERVICE_EXE, "--config",
                                           (dir.path() / "etc" / "sim.yaml").string(), "--check"},
                                          &out),
            2)
      << out;
  EXPECT_NE(
      out.find("key 'scene': " + (dir.path() / "etc" / "scenes" / "missing.yaml").string() + ": "),
      std::string::npos)
      << out;
}

// Faults, each survived without losing a record:
//   - kill -9 of sim_service, controller_service or perception_service in the middle of a
//     benchmark episode: the launcher restarts it, the orchestrator (attached to the launched
//     set) retries or finishes the episode, and every episode of the run is recorded;
//   - kill -9 of the controller with the sim in real time: the sim's motor watchdog damps the
//     joints (the body sinks, it does not drop) until a new controller is back;
//   - kill -9 of perception_service with the sim in real time: the controller's command
//     deadline stops the robot, standing, and it walks on with a new perception_service;
//   - a flood of depth frames at 1 kHz, with oversized and non-finite ones mixed in: the bad
//     ones are refused and counted, and perception_service keeps answering at its own rate.

#include <gtest/gtest.h>

#include <Eigen/Core>

#include <csignal>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <ostream>
#include <set>
#include <thread>

#include "quadnav/services/dds.hpp"
#include "quadnav/services/logging.hpp"
#include "quadnav/services/record_file.hpp"
#include "quadnav/sim/scene_generator.hpp"
#include "quadnav/sim/scene_io.hpp"
#include "records.pb.h"
#include "test_support.hpp"

namespace quadnav {
namespace {

namespace fs = std::filesystem;
using namespace services;
using testing::ChildProcess;
using testing::wait_until;
using Clock = std::chrono::steady_clock;

// the process set `quadnav bench --attach` expects, restarted by the launcher when it dies
fs::path write_launch_set(const fs::path& d, uint32_t domain) {
  std::ofstream(d / "sim.yaml") << "mode: lockstep\nclock: sim\nautostart: false\n"
                                   "lockstep_timeout_ms: 3000\nnav_latency_ms: 12\n"
                                   "foothold_latency_ms: 8\n";
  std::ofstream(d / "controller.yaml") << "clock: sim\nestimator: ground_truth\n";
  std::ofstream(d / "perception.yaml") << "clock: sim\nnav_enabled: true\nfoothold_enabled: "
                                          "true\nfoothold_mode: policy\n";
  const fs::path set = d / "set.yaml";
  std::ofstream out(set);
  out << "name: faults\ndomain: " << domain << "\ndds_config: loopback\nprocesses:\n";
  for (const char* name : {"sim", "controller", "perception"}) {
    out << "  - name: " << name << "\n    executable: " << name << "_service\n"
        << "    args: [--config, " << (d / (std::string(name) + ".yaml")).string() << "]\n"
        << "    restart: on-failure\n    max_restarts: 3\n    restart_delay_ms: 200\n";
  }
  return set;
}

struct KillCase {
  const char* service;
  uint32_t domain;
};

// names the case in ctest's list instead of its bytes
void PrintTo(const KillCase& k, std::ostream* os) { *os << k.service; }

class KillMidEpisode : public ::testing::TestWithParam<KillCase> {};

TEST_P(KillMidEpisode, TheLauncherRestartsItAndNoEpisodeIsLost) {
  const KillCase kc = GetParam();
  testing::TempDir dir;
  const fs::path& d = dir.path();
  ChildProcess launcher({QUADNAV_EXE, "launch", write_launch_set(d, kc.domain).string(),
                         "--run-dir", (d / "run").string()},
                        {}, (d / "launch.log").string());
  Logger log = make_logger("fault_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(kc.domain, testing::loopback_config());
  Topic<msg::Health> health_t(p);
  Topic<msg::GroundTruth> truth_t(p);
  Reader<msg::Health> health_r(p, health_t, &rejects);
  Reader<msg::GroundTruth> truth_r(p, truth_t, &rejects);
  std::map<std::string, long> ready_pid;  // service -> pid of its newest READY health
  auto pump_health = [&] {
    msg::Health h{};
    while (health_r.take(h)) {
      if (h.state == quadnav_msg_HEALTH_READY)
        ready_pid[std::string(field_view(h.service))] = h.pid;
    }
  };
  ASSERT_TRUE(wait_until(
      [&] {
        pump_health();
        return ready_pid.size() >= 3;
      },
      std::chrono::seconds(60)))
      << testing::read_text(d / "launch.log");

  const fs::path out = d / "bench";
  ChildProcess bench({QUADNAV_EXE, "bench", "--suite", "table2", "--attach", "--policy", "ours",
                      "--scene-type", "static", "--episodes", "2", "--seeds", "1003",
                      "--first-domain", std::to_string(kc.domain), "--out", out.string()},
                     {}, (d / "bench.log").string());
  // mid-episode: 2 s of sim time into the first one
  ASSERT_TRUE(wait_until(
      [&] {
        msg::GroundTruth gt{};
        bool mid = false;
        while (truth_r.take(gt)) mid = mid || gt.header.stamp_ns > 2'000'000'000LL;
        return mid;
      },
      std::chrono::seconds(90)))
      << "the episode never started\n"
      << testing::read_text(d / "bench.log");
  pump_health();
  const long victim = ready_pid.at(kc.service);
  ASSERT_EQ(kill(static_cast<pid_t>(victim), SIGKILL), 0);

  // a new process of the same service reports READY
  EXPECT_TRUE(wait_until(
      [&] {
        pump_health();
        return ready_pid.at(kc.service) != victim;
      },
      std::chrono::seconds(60)))
      << kc.service << " was not restarted\n"
      << testing::read_text(d / "launch.log");

  int status = 0;
  ASSERT_TRUE(bench.wait_exit(std::chrono::seconds(240), &status))
      << "the benchmark did not finish\n"
      << testing::read_text(d / "bench.log");
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << testing::read_text(d / "bench.log");
  const auto eps = records::read_all<records::EpisodeRecord>((out / "episodes.qnrec").string(),
                                                             records::kEpisodes);
  std::set<uint64_t> indices;
  for (const auto& e : eps) {
    indices.insert(e.episode());
    EXPECT_NE(e.outcome(), "failed") << e.reason();
  }
  EXPECT_EQ(eps.size(), 2u) << testing::read_text(d / "bench.log");
  EXPECT_EQ(indices.size(), eps.size()) << "an episode was recorded twice";
  EXPECT_NE(testing::read_text(d / "launch.log").find("restart"), std::string::npos)
      << testing::read_text(d / "launch.log");
}

INSTANTIATE_TEST_SUITE_P(
    EachService, KillMidEpisode,
    ::testing::Values(KillCase{"sim_service", testing::domains::kFaultKillSim},
                      KillCase{"controller_service", testing::domains::kFaultKillController},
                      KillCase{"perception_service", testing::domains::kFaultKillPerception}),
    [](const ::testing::TestParamInfo<KillCase>& p) {
      const std::string s = p.param.service;
      return s.substr(0, s.find('_'));
    });

TEST(KillController, InRealTimeTheMotorsDampUntilANewControllerIsBack) {
  const uint32_t domain = testing::domains::kFaultKillControllerRealtime;
  testing::TempDir dir;
  const fs::path& d = dir.path();
  sim::StraightPathOptions open_floor;
  open_floor.objects = 0;
  sim::write_scene(sim::generate_straight_path_scene(open_floor), d / "floor.yaml");
  std::ofstream(d / "sim.yaml") << "mode: realtime\nclock: sim\nautostart: true\nscene: "
                                << (d / "floor.yaml").string() << "\n";
  std::ofstream(d / "controller.yaml") << "clock: sim\nestimator: ground_truth\n";
  std::ofstream(d / "com.yaml") << "clock: sim\nv_forward_mps: 0.2\n";
  auto args = [&](const char* exe, const char* cfg) {
    return std::vector<std::string>{exe,        "--domain", std::to_string(domain), "--dds-config",
                                    "loopback", "--config", (d / cfg).string(),     "--log-level",
                                    "info"};
  };
  ChildProcess sim(args(SIM_SERVICE_EXE, "sim.yaml"), {}, (d / "sim.log").string());
  ChildProcess com(args(COM_SOURCE_EXE, "com.yaml"), {}, (d / "com.log").string());
  auto controller = std::make_unique<ChildProcess>(args(CONTROLLER_SERVICE_EXE, "controller.yaml"),
                                                   std::map<std::string, std::string>{},
                                                   (d / "controller.log").string());
  Logger log = make_logger("fault_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::Health> health_t(p);
  Topic<msg::GroundTruth> truth_t(p);
  Reader<msg::Health> health_r(p, health_t, &rejects);
  Reader<msg::GroundTruth> truth_r(p, truth_t, &rejects);
  msg::Health sim_health{};
  auto pump_health = [&] {
    msg::Health h{};
    while (health_r.take(h)) {
      if (field_view(h.service) == "sim_service") sim_health = h;
    }
  };
  double t_s = 0.0;
  double z_m = 0.0;
  double min_z_m = 1.0;
  double max_fall_mps = 0.0;  // the body's fastest downward speed
  auto pump_truth = [&] {
    msg::GroundTruth gt{};
    while (truth_r.take(gt)) {
      t_s = static_cast<double>(gt.header.stamp_ns) * 1e-9;
      z_m = gt.p_world_m[2];
      min_z_m = std::min(min_z_m, z_m);
      max_fall_mps = std::max(max_fall_mps, -gt.v_world_mps[2]);
    }
  };
  auto logs = [&] {
    return "\n--- sim:\n" + testing::read_text(d / "sim.log") + "\n--- controller:\n" +
           testing::read_text(d / "controller.log");
  };
  // walking for 3 s of sim time
  ASSERT_TRUE(wait_until(
      [&] {
        pump_truth();
        return t_s > 3.0;
      },
      std::chrono::seconds(60)))
      << logs();
  ASSERT_GT(z_m, 0.2) << "the robot is not up before the fault" << logs();
  controller->signal(SIGKILL);
  ASSERT_TRUE(controller->wait_exit(std::chrono::seconds(5)));
  const double killed_at_s = t_s;
  max_fall_mps = 0.0;
  min_z_m = 1.0;
  EXPECT_TRUE(wait_until(
      [&] {
        pump_health();
        return sim_health.state == quadnav_msg_HEALTH_DEGRADED &&
               std::string(field_view(sim_health.message)).find("damping") != std::string::npos;
      },
      std::chrono::seconds(10)))
      << "the sim's motor watchdog did not engage" << logs();
  // 2 s of a damped robot
  ASSERT_TRUE(wait_until(
      [&] {
        pump_truth();
        return t_s > killed_at_s + 2.0;
      },
      std::chrono::seconds(10)));
  std::cout << "controller killed: the damped body sank to " << min_z_m << " m, at most "
            << max_fall_mps << " m/s\n";
  EXPECT_LT(max_fall_mps, 1.0) << "the body dropped rather than sank" << logs();

  // a new controller takes the joints back
  controller = std::make_unique<ChildProcess>(args(CONTROLLER_SERVICE_EXE, "controller.yaml"),
                                              std::map<std::string, std::string>{},
                                              (d / "controller.log").string());
  EXPECT_TRUE(wait_until(
      [&] {
        pump_health();
        return sim_health.state == quadnav_msg_HEALTH_READY;
      },
      std::chrono::seconds(20)))
      << "the sim did not give the joints back to the new controller" << logs();
  EXPECT_TRUE(sim.running());
}

TEST(KillPerception, InRealTimeTheRobotStopsWithinTheCommandDeadlineAndWalksOnAfter) {
  const uint32_t domain = testing::domains::kFaultKillPerceptionRealtime;
  testing::TempDir dir;
  const fs::path& d = dir.path();
  // an open floor with the goal 8 m straight ahead: the shipped policy walks towards it
  sim::StraightPathOptions open_floor;
  open_floor.length_m = 8.0;
  open_floor.objects = 0;
  sim::write_scene(sim::generate_straight_path_scene(open_floor), d / "floor.yaml");
  std::ofstream(d / "sim.yaml") << "mode: realtime\nclock: sim\nautostart: true\nscene: "
                                << (d / "floor.yaml").string() << "\n";
  std::ofstream(d / "controller.yaml") << "clock: sim\nestimator: ground_truth\n";
  std::ofstream(d / "perception.yaml") << "clock: sim\nfoothold_enabled: false\n";
  auto args = [&](const char* exe, const char* cfg) {
    return std::vector<std::string>{exe,        "--domain", std::to_string(domain), "--dds-config",
                                    "loopback", "--config", (d / cfg).string(),     "--log-level",
                                    "info"};
  };
  ChildProcess sim(args(SIM_SERVICE_EXE, "sim.yaml"), {}, (d / "sim.log").string());
  ChildProcess controller(args(CONTROLLER_SERVICE_EXE, "controller.yaml"), {},
                          (d / "controller.log").string());
  auto perception = std::make_unique<ChildProcess>(args(PERCEPTION_SERVICE_EXE, "perception.yaml"),
                                                   std::map<std::string, std::string>{},
                                                   (d / "perception.log").string());
  Logger log = make_logger("fault_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::GroundTruth> truth_t(p);
  Reader<msg::GroundTruth> truth_r(p, truth_t, &rejects);
  // planar speed over the last 0.5 s of sim time, lowest body height
  std::deque<std::pair<double, Eigen::Vector2d>> recent;
  double min_z_m = 1.0;
  auto pump = [&] {
    msg::GroundTruth gt{};
    while (truth_r.take(gt)) {
      const double t = static_cast<double>(gt.header.stamp_ns) * 1e-9;
      recent.emplace_back(t, Eigen::Vector2d(gt.p_world_m[0], gt.p_world_m[1]));
      while (recent.size() > 2 && recent.front().first < t - 0.5) recent.pop_front();
      if (t > 1.0) min_z_m = std::min(min_z_m, gt.p_world_m[2]);
    }
  };
  auto speed = [&] {
    if (recent.size() < 2 || recent.back().first - recent.front().first < 0.4) return -1.0;
    return (recent.back().second - recent.front().second).norm() /
           (recent.back().first - recent.front().first);
  };
  auto wait_speed = [&](auto pred, std::chrono::seconds timeout) {
    return wait_until(
        [&] {
          pump();
          return speed() >= 0.0 && pred(speed());
        },
        timeout);
  };
  auto logs = [&] {
    return "\n--- perception:\n" + testing::read_text(d / "perception.log") +
           "\n--- controller:\n" + testing::read_text(d / "controller.log");
  };
  ASSERT_TRUE(wait_speed([](double v) { return v > 0.1; }, std::chrono::seconds(60)))
      << "the policy never walked the robot; speed " << speed() << logs();
  perception->signal(SIGKILL);
  const auto killed = Clock::now();
  // the controller's command deadline (0.5 s), then a deceleration to a stand
  // (a wall-clock bound with room: a loaded machine's real-time sim may lag the wall clock)
  EXPECT_TRUE(wait_speed([](double v) { return v < 0.05; }, std::chrono::seconds(10)))
      << "still at " << speed() << " m/s after perception died" << logs();
  const double stop_s = std::chrono::duration<double>(Clock::now() - killed).count();
  perception = std::make_unique<ChildProcess>(args(PERCEPTION_SERVICE_EXE, "perception.yaml"),
                                              std::map<std::string, std::string>{},
                                              (d / "perception.log").string());
  const auto restarted = Clock::now();
  EXPECT_TRUE(wait_speed([](double v) { return v > 0.1; }, std::chrono::seconds(60)))
      << "the robot did not walk again with a new perception_service" << logs();
  std::cout << "perception killed: stopped after " << stop_s << " s; walking again "
            << std::chrono::duration<double>(Clock::now() - restarted).count()
            << " s after the restart\n";
  EXPECT_GT(min_z_m, 0.15) << "the robot fell" << logs();
}

TEST(Flood, BadAndExcessFramesAreRefusedAndTheRateHolds) {
  const uint32_t domain = testing::domains::kFaultFlood;
  testing::TempDir dir;
  const fs::path cfg = dir.path() / "perception.yaml";
  std::ofstream(cfg) << "foothold_enabled: false\nstats_period_s: 1\n";  // the shipped nav net
  ChildProcess service({PERCEPTION_SERVICE_EXE, "--domain", std::to_string(domain), "--dds-config",
                        "loopback", "--config", cfg.string(), "--log-level", "info"},
                       {}, (dir.path() / "perception.log").string());
  Logger log = make_logger("fault_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::DepthFrame> depth_t(p);
  Topic<msg::StateEstimate> est_t(p);
  Topic<msg::NavGoal> goal_t(p);
  Topic<msg::ComCommand> com_t(p);
  Topic<msg::Health> health_t(p);
  const HeaderStamp stamp{"flood", nullptr};
  Writer<msg::DepthFrame> depth_w(p, depth_t, stamp);
  Writer<msg::StateEstimate> est_w(p, est_t, stamp);
  Writer<msg::NavGoal> goal_w(p, goal_t, stamp);
  Reader<msg::ComCommand> com_r(p, com_t, &rejects);
  Reader<msg::Health> health_r(p, health_t, &rejects);
  msg::Health h{};
  uint64_t rejected = 0;
  bool ready = false;
  auto pump_health = [&] {
    while (health_r.take(h)) {
      if (field_view(h.service) != "perception_service") continue;
      rejected = h.samples_rejected;
      ready = ready || h.state == quadnav_msg_HEALTH_READY;
    }
  };
  ASSERT_TRUE(wait_until(
      [&] {
        pump_health();
        return ready;
      },
      std::chrono::seconds(60)))
      << testing::read_text(dir.path() / "perception.log");
  msg::NavGoal goal{};
  goal.goal_world_m[0] = 3.0;
  msg::StateEstimate est{};
  est.quat_world_body[0] = 1.0;
  est.p_world_m[2] = 0.29;

  auto frame = std::make_unique<msg::DepthFrame>();
  uint64_t id = 0;
  auto send = [&](int side, float value) {
    *frame = msg::DepthFrame{};
    frame->frame_id = ++id;
    frame->width = frame->height = static_cast<uint16_t>(side);
    frame->fov_y_deg = 60;
    frame->min_range_m = 0.5f;
    frame->max_range_m = 5.0f;
    const int n = std::min(side * side, static_cast<int>(msg::kDepthMaxPixels));
    for (int i = 0; i < n; ++i) frame->depth_m[i] = value;
    depth_w.publish(*frame);
  };
  // answers to frames sent over `seconds` at `rate_hz`, one in `bad_every` of them bad
  auto run = [&](double seconds, double rate_hz, int bad_every, int* bad_sent) {
    int answers = 0;
    const auto start = Clock::now();
    const auto period = std::chrono::duration<double>(1.0 / rate_hz);
    for (long k = 0; Clock::now() - start < std::chrono::duration<double>(seconds); ++k) {
      goal_w.publish(goal);
      est_w.publish(est);
      if (bad_every > 0 && k % bad_every == 0) {
        send(k % (2 * bad_every) == 0 ? 4096 : 128, k % (2 * bad_every) == 0 ? 3.0f : NAN);
        ++*bad_sent;
      } else {
        send(128, 3.0f);
      }
      msg::ComCommand c{};
      while (com_r.take(c)) ++answers;
      std::this_thread::sleep_until(start + period * (k + 1));
    }
    return answers;
  };
  int bad = 0;
  // settle: the first frames may go before the readers match
  run(2.0, 30.0, 0, &bad);
  const int flood_answers = run(3.0, 1000.0, 10, &bad);
  const int after_answers = run(3.0, 30.0, 0, &bad);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // one stats period
  pump_health();
  std::cout << "flood: " << flood_answers << " answers in 3 s at 1 kHz, " << after_answers
            << " in 3 s at 30 Hz after; " << rejected << " of " << bad << " bad frames refused\n";
  // the service answers at most its 13 Hz (with its 10% slack on frame stamps), flood or
  // not, and keeps most of that rate; at 30 Hz input it takes every third frame
  const int most = static_cast<int>(13.0 / 0.9 * 3.0) + 2;
  EXPECT_LE(flood_answers, most);
  EXPECT_GE(flood_answers, 13 * 3 / 3) << testing::read_text(dir.path() / "perception.log");
  EXPECT_LE(after_answers, most);
  EXPECT_GE(after_answers, 13 * 3 * 2 / 3) << testing::read_text(dir.path() / "perception.log");
  EXPECT_GT(rejected, 0u) << "no bad frame was counted as refused";
  EXPECT_LE(rejected, static_cast<uint64_t>(bad));
  EXPECT_TRUE(service.running());
  const std::string text = testing::read_text(dir.path() / "perception.log");
  EXPECT_NE(text.find("4096"), std::string::npos) << "the oversized frame was not named\n" << text;
}

}  // namespace
}  // namespace quadnav

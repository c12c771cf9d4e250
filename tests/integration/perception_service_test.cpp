// perception_service over DDS: a depth frame with a goal and a state estimate becomes a COM
// command, a gray frame becomes foothold offsets, each stamped with its frame; frames it cannot
// take are refused without stopping it; a missing checkpoint stops it before it starts. The RL
// baseline (foothold_mode: rl) answers a gray frame once it has the joints and the estimate;
// the fixed reference (foothold_mode: fixed) answers every frame with its configured offsets.

#include <gtest/gtest.h>

#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "quadnav/perception/foothold_rl.hpp"
#include "quadnav/perception/nav_env.hpp"
#include "quadnav/perception/nets.hpp"
#include "quadnav/services/clock.hpp"
#include "quadnav/services/dds.hpp"
#include "quadnav/services/logging.hpp"
#include "test_support.hpp"

namespace quadnav {
namespace {

using namespace services;
using testing::wait_until;

// fresh (untrained) checkpoints: what is tested is the wiring, not the policy
void write_models(const std::filesystem::path& dir) {
  perception::NavNetSpec nav_spec;
  nav_spec.depth_size = 64;
  perception::NavNet nav(nav_spec, 1);
  perception::CheckpointMeta meta;
  meta.profile = "test";
  meta.label_positions = perception::NavActionGrid().labels();
  nav.save((dir / "nav.pt").string(), meta, false);
  perception::FootholdNetSpec foot_spec;
  foot_spec.backbone = "small";
  perception::FootholdNet foot(foot_spec, 2);
  perception::CheckpointMeta fm;
  fm.profile = "test";
  for (int c = 0; c < 4; ++c)
    fm.label_positions.insert(fm.label_positions.end(), {0.025 * c, 0.05, 0, -0.025 * c, -0.05, 0});
  foot.save((dir / "foot.pt").string(), fm, false);
  perception::FootholdRlNet rl(perception::FootholdRlNetSpec{}, 3);
  perception::CheckpointMeta rm;
  rm.profile = "test";
  rm.label_positions = perception::rl_foothold_actions();
  rl.save((dir / "rl.pt").string(), rm, false);
}

TEST(PerceptionService, TurnsFramesIntoCommandsStampedWithTheirFrame) {
  const uint32_t domain = testing::domains::kPerceptionService;
  testing::TempDir dir;
  write_models(dir.path());
  const auto cfg = dir.path() / "perception.yaml";
  std::ofstream(cfg) << "nav_model: " << (dir.path() / "nav.pt").string()
                     << "\nfoothold_model: " << (dir.path() / "foot.pt").string()
                     << "\nrate_hz: 50\nstats_period_s: 1\nfoothold_nice: 7\n"
                     << "nav_unstick: hold\nnav_unstick_window: 2\n";
  testing::ChildProcess service(
      {PERCEPTION_SERVICE_EXE, "--domain", std::to_string(domain), "--dds-config", "loopback",
       "--config", cfg.string(), "--log-level", "info"},
      {}, (dir.path() / "perception.log").string());

  Logger log = make_logger("perception_service_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::DepthFrame> depth_t(p);
  Topic<msg::GrayFrame> gray_t(p);
  Topic<msg::StateEstimate> est_t(p);
  Topic<msg::NavGoal> goal_t(p);
  Topic<msg::ComCommand> com_t(p);
  Topic<msg::FootholdOffset> off_t(p);
  Topic<msg::Health> health_t(p);
  const HeaderStamp stamp{"test-sim", nullptr};
  Writer<msg::DepthFrame> depth_w(p, depth_t, stamp);
  Writer<msg::GrayFrame> gray_w(p, gray_t, stamp);
  Writer<msg::StateEstimate> est_w(p, est_t, stamp);
  Writer<msg::NavGoal> goal_w(p, goal_t, stamp);
  Reader<msg::ComCommand> com_r(p, com_t, &rejects);
  Reader<msg::FootholdOffset> off_r(p, off_t, &rejects);
  Reader<msg::Health> health_r(p, health_t, &rejects);

  msg::Health h{};
  ASSERT_TRUE(wait_until(
      [&] {
        while (health_r.take(h)) {
          if (field_view(h.name) == "perception_service") return true;
        }
        return false;
      },
      std::chrono::seconds(30)))
      << "perception_service never reported health";

  msg::NavGoal goal{};
  goal.goal_world_m[0] = 3.0;
  goal_w.publish(goal);
  msg::StateEstimate est{};
  est.quat_world_body[0] = 1.0;
  est.p_world_m[2] = 0.29;
  est_w.publish(est);

  auto depth = std::make_unique<msg::DepthFrame>();
  auto send_depth = [&](uint64_t id, int side, float value) {
    *depth = msg::DepthFrame{};
    depth->frame_id = id;
    depth->width = depth->height = static_cast<uint16_t>(side);
    depth->fov_y_deg = 60;
    depth->min_range_m = 0.5f;
    depth->max_range_m = 5.0f;
    for (int i = 0; i < side * side; ++i) depth->depth_m[i] = value;
    depth_w.publish(*depth);
  };
  msg::ComCommand c{};
  auto command_for = [&](uint64_t id, std::chrono::milliseconds within) {
    return wait_until(
        [&] {
          est_w.publish(est);
          while (com_r.take(c)) {
            if (c.source_frame_id == id) return true;
          }
          return false;
        },
        within);
  };
  // the first frames may go before the service's readers are matched: resend until answered
  uint64_t id = 100;
  ASSERT_TRUE(wait_until(
      [&] {
        send_depth(++id, 128, 3.0f);
        return command_for(id, std::chrono::milliseconds(300));
      },
      std::chrono::seconds(20)))
      << "no cmd/com_velocity for a depth frame";
  EXPECT_LE(std::abs(c.v_forward_mps), perception::kMaxNavSpeedMps + 1e-9);
  EXPECT_LE(std::abs(c.yaw_rate_rad_s), perception::kMaxNavYawRateRadS + 1e-9);
  EXPECT_EQ(c.v_lateral_mps, 0.0);

  // a frame the net cannot take: refused, no command; the next good frame is answered
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  send_depth(500, 96, 3.0f);
  EXPECT_FALSE(command_for(500, std::chrono::milliseconds(800)));
  send_depth(501, 128, 2.0f);
  EXPECT_TRUE(command_for(501, std::chrono::seconds(5)));
  EXPECT_TRUE(service.running());
  // frames refused one after another (a checkpoint that does not fit the camera): health
  // DEGRADED with the reason, until a frame is decided again
  auto health_says = [&](int state, const std::string& reason) {
    return wait_until(
        [&] {
          while (health_r.take(h)) {
            if (field_view(h.name) == "perception_service" && h.state == state &&
                std::string(field_view(h.message)).find(reason) != std::string::npos) {
              return true;
            }
          }
          return false;
        },
        std::chrono::seconds(5));
  };
  for (uint64_t bad = 600; bad < 612; ++bad) {
    send_depth(bad, 96, 3.0f);
    std::this_thread::sleep_for(std::chrono::milliseconds(40));
  }
  EXPECT_TRUE(health_says(quadnav_msg_HEALTH_DEGRADED, "10 depth frames in a row refused"));
  send_depth(612, 128, 2.0f);
  EXPECT_TRUE(command_for(612, std::chrono::seconds(5)));
  EXPECT_TRUE(health_says(quadnav_msg_HEALTH_READY, "frames decided again"));
  // the robot never moves: after a window of two decisions it has stalled (logged below);
  // frames closer than 1 / rate_hz are skipped on the wall clock
  for (uint64_t still = 700; still < 705; ++still) {
    std::this_thread::sleep_for(std::chrono::milliseconds(60));
    send_depth(still, 128, 2.0f);
    EXPECT_TRUE(command_for(still, std::chrono::seconds(5))) << still;
  }

  auto gray = std::make_unique<msg::GrayFrame>();
  msg::FootholdOffset o{};
  uint64_t gid = 0;
  ASSERT_TRUE(wait_until(
      [&] {
        *gray = msg::GrayFrame{};
        gray->frame_id = ++gid;
        gray->width = gray->height = 64;
        gray->fov_y_deg = 80;
        for (int i = 0; i < 64 * 64; ++i) gray->pixels[i] = static_cast<uint8_t>(i % 251);
        gray_w.publish(*gray);
        return wait_until(
            [&] {
              while (off_r.take(o)) {
                if (o.source_frame_id == gid) return true;
              }
              return false;
            },
            std::chrono::milliseconds(300));
      },
      std::chrono::seconds(20)))
      << "no cmd/foothold_offset for a gray frame";
  // foothold_nice: the foothold thread alone runs 7 nice steps below the service's main thread
  // (field 19 of a thread's stat line)
  const std::filesystem::path tasks =
      std::filesystem::path("/proc") / std::to_string(service.pid()) / "task";
  auto nice_of = [](const std::filesystem::path& task) {
    const std::string stat = testing::read_text(task / "stat");
    std::istringstream rest(stat.substr(stat.rfind(')') + 2));  // after "pid (comm) "
    std::string field;
    for (int k = 3; k <= 19 && rest >> field; ++k) {
    }
    return std::stoi(field);
  };
  const int base = nice_of(tasks / std::to_string(service.pid()));
  int niced = 0;
  int threads = 0;
  for (const auto& task : std::filesystem::directory_iterator(tasks)) {
    ++threads;
    niced += nice_of(task.path()) == std::min(19, base + 7) ? 1 : 0;
  }
  EXPECT_EQ(niced, 1) << "of " << threads << " threads, main thread at nice " << base;
  ASSERT_GE(o.label[0], 0);
  ASSERT_LT(o.label[0], 4);
  EXPECT_NEAR(o.offset_m[0], 0.025 * o.label[0], 1e-6);
  for (int i = 0; i < 6; ++i)
    EXPECT_DOUBLE_EQ(o.offset_m[6 + i], o.offset_m[i]) << "hind imitate front";

  service.signal(SIGTERM);
  int status = 0;
  ASSERT_TRUE(service.wait_exit(std::chrono::seconds(5), &status));
  const std::string text = testing::read_text(dir.path() / "perception.log");
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "status " << status << "\n" << text;
  EXPECT_NE(text.find("depth frame 500 refused"), std::string::npos) << text;
  EXPECT_NE(text.find("navigation inference:"), std::string::npos) << text;
  EXPECT_NE(text.find("unstick hold"), std::string::npos) << text;  // at start
  EXPECT_NE(text.find("navigation unstick hold over "), std::string::npos) << text;
  EXPECT_NE(text.find(" decisions: 1 stall, "), std::string::npos) << text;
}

TEST(PerceptionService, AMissingOrWrongCheckpointIsAUsageError) {
  testing::TempDir dir;
  write_models(dir.path());
  const auto cfg = dir.path() / "p.yaml";
  std::ofstream(cfg) << "nav_model: " << (dir.path() / "missing.pt").string() << "\n";
  std::string out;
  EXPECT_EQ(testing::run_command({PERCEPTION_SERVICE_EXE, "--config", cfg.string()}, &out), 2);
  EXPECT_NE(out.find("missing.pt: no such checkpoint file"), std::string::npos) << out;
  std::ofstream(cfg) << "nav_model: " << (dir.path() / "foot.pt").string() << "\n";
  EXPECT_EQ(testing::run_command({PERCEPTION_SERVICE_EXE, "--config", cfg.string()}, &out), 2);
  EXPECT_NE(out.find("a 'foothold' checkpoint, but a 'nav' one is needed"), std::string::npos)
      << out;
  // a model of a net the config does not run: refused, not left unread
  std::ofstream(cfg) << "nav_enabled: false\nnav_model: /nonexistent.pt\n";
  EXPECT_EQ(testing::run_command({PERCEPTION_SERVICE_EXE, "--config", cfg.string()}, &out), 2);
  EXPECT_NE(out.find("'nav_model': only with nav_enabled: true"), std::string::npos) << out;
  std::ofstream(cfg) << "foothold_mode: rl\nfoothold_model: /nonexistent.pt\n";
  EXPECT_EQ(testing::run_command({PERCEPTION_SERVICE_EXE, "--config", cfg.string()}, &out), 2);
  EXPECT_NE(
      out.find("'foothold_model': only with foothold_enabled: true and foothold_mode: policy"),
      std::string::npos)
      << out;
  std::ofstream(cfg) << "foothold_enabled: false\nfoothold_rl_model: /nonexistent.pt\n";
  EXPECT_EQ(testing::run_command({PERCEPTION_SERVICE_EXE, "--config", cfg.string()}, &out), 2);
  EXPECT_NE(out.find("'foothold_rl_model': only with"), std::string::npos) << out;
}

TEST(PerceptionService, TheRlBaselineAnswersAGrayFrameOnceItHasTheProprioception) {
  const uint32_t domain = testing::domains::kPerceptionServiceRl;
  testing::TempDir dir;
  write_models(dir.path());
  const auto cfg = dir.path() / "perception.yaml";
  std::ofstream(cfg) << "nav_enabled: false\nfoothold_mode: rl\nfoothold_rl_model: "
                     << (dir.path() / "rl.pt").string() << "\nrate_hz: 50\nstats_period_s: 1\n";
  testing::ChildProcess service(
      {PERCEPTION_SERVICE_EXE, "--domain", std::to_string(domain), "--dds-config", "loopback",
       "--config", cfg.string(), "--log-level", "info"},
      {}, (dir.path() / "perception.log").string());

  Logger log = make_logger("perception_service_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::GrayFrame> gray_t(p);
  Topic<msg::StateEstimate> est_t(p);
  Topic<msg::JointState> joint_t(p);
  Topic<msg::FootholdOffset> off_t(p);
  Topic<msg::Health> health_t(p);
  const HeaderStamp stamp{"test-sim", nullptr};
  Writer<msg::GrayFrame> gray_w(p, gray_t, stamp);
  Writer<msg::StateEstimate> est_w(p, est_t, stamp);
  Writer<msg::JointState> joint_w(p, joint_t, stamp);
  Reader<msg::FootholdOffset> off_r(p, off_t, &rejects);
  Reader<msg::Health> health_r(p, health_t, &rejects);
  msg::Health h{};
  ASSERT_TRUE(wait_until(
      [&] {
        while (health_r.take(h)) {
          if (field_view(h.name) == "perception_service") return true;
        }
        return false;
      },
      std::chrono::seconds(30)))
      << "perception_service never reported health";

  auto gray = std::make_unique<msg::GrayFrame>();
  uint64_t gid = 0;
  msg::FootholdOffset o{};
  auto send_gray = [&] {
    *gray = msg::GrayFrame{};
    gray->frame_id = ++gid;
    gray->width = gray->height = 64;
    gray->fov_y_deg = 80;
    for (int i = 0; i < 64 * 64; ++i) gray->pixels[i] = static_cast<uint8_t>(i % 253);
    gray_w.publish(*gray);
  };
  auto answered = [&](std::chrono::milliseconds within) {
    return wait_until(
        [&] {
          while (off_r.take(o)) {
            if (o.source_frame_id == gid) return true;
          }
          return false;
        },
        within);
  };
  // no joint state yet: frames are refused, not answered
  for (int k = 0; k < 5; ++k) {
    send_gray();
    EXPECT_FALSE(answered(std::chrono::milliseconds(150)));
  }
  msg::StateEstimate est{};
  est.quat_world_body[0] = 1.0;
  est.p_world_m[2] = 0.29;
  est.v_world_mps[0] = 0.3;
  msg::JointState joints{};
  joints.joint_count = 12;
  for (int leg = 0; leg < 4; ++leg) {
    joints.q_rad[3 * leg + 1] = -0.8;
    joints.q_rad[3 * leg + 2] = 1.6;
  }
  ASSERT_TRUE(wait_until(
      [&] {
        est_w.publish(est);
        joint_w.publish(joints);
        send_gray();
        return answered(std::chrono::milliseconds(300));
      },
      std::chrono::seconds(20)))
      << "no cmd/foothold_offset for a gray frame with joints and estimate";
  ASSERT_GE(o.label[0], 0);
  ASSERT_LT(o.label[0], perception::kRlFootholdActions);
  const auto& table = perception::rl_foothold_actions();
  EXPECT_NEAR(o.offset_m[0], table[o.label[0] * 6], 1e-6);
  EXPECT_NEAR(o.offset_m[4], table[o.label[0] * 6 + 4], 1e-6);
  for (int i = 0; i < 6; ++i) EXPECT_DOUBLE_EQ(o.offset_m[6 + i], o.offset_m[i]);

  service.signal(SIGTERM);
  int status = 0;
  ASSERT_TRUE(service.wait_exit(std::chrono::seconds(5), &status));
  const std::string text = testing::read_text(dir.path() / "perception.log");
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "status " << status << "\n" << text;
  EXPECT_NE(text.find("refused: no "), std::string::npos) << text;
  EXPECT_NE(text.find("foothold policy rl (9 actions"), std::string::npos) << text;
  EXPECT_NE(text.find("foothold inference:"), std::string::npos) << text;

  // the classifier's checkpoint where the RL policy's belongs: nothing starts, the key is named
  std::ofstream(cfg) << "nav_enabled: false\nfoothold_mode: rl\nfoothold_rl_model: "
                     << (dir.path() / "foot.pt").string() << "\n";
  std::string out;
  EXPECT_EQ(testing::run_command({PERCEPTION_SERVICE_EXE, "--config", cfg.string()}, &out), 2);
  EXPECT_NE(out.find("foothold_rl_model"), std::string::npos) << out;
  EXPECT_NE(out.find("a 'foothold' checkpoint, but a 'foothold_rl' one is needed"),
            std::string::npos)
      << out;
}

TEST(PerceptionService, AFootholdRuleOrMarginOutOfItsSetIsRefusedByItsKey) {
  testing::TempDir dir;
  const auto cfg = dir.path() / "perception.yaml";
  std::string out;
  std::ofstream(cfg) << "nav_enabled: false\nfoothold_rule: safest\n";
  EXPECT_EQ(testing::run_command({PERCEPTION_SERVICE_EXE, "--config", cfg.string()}, &out), 2);
  EXPECT_NE(out.find("foothold_rule"), std::string::npos) << out;
  EXPECT_NE(out.find("collision_free"), std::string::npos) << out;  // what it may be
  std::ofstream(cfg) << "nav_enabled: false\nfoothold_nominal_margin: -1\n";
  EXPECT_EQ(testing::run_command({PERCEPTION_SERVICE_EXE, "--config", cfg.string()}, &out), 2);
  EXPECT_NE(out.find("foothold_nominal_margin"), std::string::npos) << out;
}

TEST(PerceptionService, AnUnstickSettingOutOfItsSetOrForAnotherModeIsRefusedByItsKey) {
  testing::TempDir dir;
  const auto cfg = dir.path() / "perception.yaml";
  std::string out;
  const auto refused = [&](const std::string& text, const std::string& says) {
    std::ofstream(cfg) << text;
    EXPECT_EQ(testing::run_command({PERCEPTION_SERVICE_EXE, "--config", cfg.string()}, &out), 2)
        << text;
    EXPECT_NE(out.find(says), std::string::npos) << text << out;
  };
  refused("nav_unstick: wiggle\n", "nav_unstick");
  refused("nav_unstick: hold\nnav_unstick_window: 1\n", "nav_unstick_window");
  refused("nav_unstick: hold\nnav_unstick_progress_m: 0\n", "nav_unstick_progress_m");
  refused("nav_unstick: hold\nnav_unstick_hold: 0\n", "nav_unstick_hold");
  // a number of a mode that is not the one configured would be read and never used
  refused("nav_unstick: hold\nnav_unstick_back: 10\n",
          "'nav_unstick_back': only with nav_enabled: true and nav_unstick: back");
  refused("nav_unstick: off\nnav_unstick_window: 20\n",
          "'nav_unstick_window': only with nav_enabled: true and nav_unstick: hold or back");
  refused("nav_enabled: false\nnav_unstick: hold\n", "'nav_unstick': only with nav_enabled");
}

TEST(PerceptionService, TheFixedReferenceAnswersEveryFrameWithItsOffsetsAndNeedsAllFour) {
  testing::TempDir dir;
  const auto cfg = dir.path() / "perception.yaml";
  const std::string offsets =
      "foothold_fixed_fr_x_m: -0.075\nfoothold_fixed_fr_y_m: 0.05\n"
      "foothold_fixed_fl_x_m: -0.025\nfoothold_fixed_fl_y_m: -0.05\n";
  std::string out;
  // a fixed run names all four offsets, in range; another mode takes none of them
  std::ofstream(cfg) << "nav_enabled: false\nfoothold_mode: fixed\nfoothold_fixed_fr_x_m: 0\n";
  EXPECT_EQ(testing::run_command({PERCEPTION_SERVICE_EXE, "--config", cfg.string()}, &out), 2);
  EXPECT_NE(out.find("foothold_fixed_fr_y_m"), std::string::npos) << out;
  std::string far = offsets;
  far.replace(far.find("-0.075"), 6, "0.4");
  std::ofstream(cfg) << "nav_enabled: false\nfoothold_mode: fixed\n" << far;
  EXPECT_EQ(testing::run_command({PERCEPTION_SERVICE_EXE, "--config", cfg.string()}, &out), 2);
  EXPECT_NE(out.find("foothold_fixed_fr_x_m"), std::string::npos) << out;
  std::ofstream(cfg) << "nav_enabled: false\nfoothold_mode: heuristic\nfoothold_fixed_fl_y_m: 0\n";
  EXPECT_EQ(testing::run_command({PERCEPTION_SERVICE_EXE, "--config", cfg.string()}, &out), 2);
  EXPECT_NE(out.find("only foothold_mode fixed"), std::string::npos) << out;

  const uint32_t domain = testing::domains::kPerceptionServiceFixed;
  std::ofstream(cfg) << "nav_enabled: false\nfoothold_mode: fixed\n" << offsets << "rate_hz: 50\n";
  testing::ChildProcess service(
      {PERCEPTION_SERVICE_EXE, "--domain", std::to_string(domain), "--dds-config", "loopback",
       "--config", cfg.string(), "--log-level", "info"},
      {}, (dir.path() / "perception.log").string());
  Logger log = make_logger("perception_service_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::GrayFrame> gray_t(p);
  Topic<msg::FootholdOffset> off_t(p);
  Writer<msg::GrayFrame> gray_w(p, gray_t, HeaderStamp{"test-sim", nullptr});
  Reader<msg::FootholdOffset> off_r(p, off_t, &rejects);
  auto gray = std::make_unique<msg::GrayFrame>();
  gray->width = gray->height = 64;
  gray->fov_y_deg = 80;
  msg::FootholdOffset o{};
  for (uint64_t id = 1; id <= 3; ++id) {
    gray->frame_id = id;
    for (int i = 0; i < 64 * 64; ++i) gray->pixels[i] = static_cast<uint8_t>((i * id) % 251);
    ASSERT_TRUE(wait_until(
        [&] {
          gray_w.publish(*gray);
          std::this_thread::sleep_for(std::chrono::milliseconds(30));
          while (off_r.take(o)) {
            if (o.source_frame_id == id) return true;
          }
          return false;
        },
        std::chrono::seconds(20)))
        << "no cmd/foothold_offset for gray frame " << id << "\n"
        << testing::read_text(dir.path() / "perception.log");
    // FR, FL as configured whatever the image, the hind feet as the front ones
    const float want[6] = {-0.075F, 0.05F, 0.0F, -0.025F, -0.05F, 0.0F};
    for (int i = 0; i < 6; ++i) {
      EXPECT_FLOAT_EQ(o.offset_m[i], want[i]) << i;
      EXPECT_FLOAT_EQ(o.offset_m[6 + i], want[i]) << i;
    }
  }
  service.signal(SIGTERM);
  int status = 0;
  ASSERT_TRUE(service.wait_exit(std::chrono::seconds(5), &status));
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  EXPECT_NE(testing::read_text(dir.path() / "perception.log")
                .find("foothold policy fixed (FR -0.075 +0.050, FL -0.025 -0.050 m)"),
            std::string::npos)
      << testing::read_text(dir.path() / "perception.log");
}

// On sim time a front frame waits (up to 2 s) for an estimate stamped after its moment. The
// last frame of an episode may never get one (the sim stopped right after it): the next
// episode's goal ends that wait, so the new episode's first frame is answered at once, not
// after the 2 s. And every frame is answered, at the camera's rate, whatever `rate_hz` says;
// one sent again with the same stamp is not answered twice.
TEST(PerceptionService, OnSimTimeANewEpisodeEndsTheWaitForTheLastOnesState) {
  const uint32_t domain = testing::domains::kPerceptionServiceEpisodes;
  testing::TempDir dir;
  write_models(dir.path());
  const auto cfg = dir.path() / "perception.yaml";
  std::ofstream(cfg) << "clock: sim\nnav_model: " << (dir.path() / "nav.pt").string()
                     << "\nfoothold_enabled: false\nrate_hz: 5\n";
  testing::ChildProcess service(
      {PERCEPTION_SERVICE_EXE, "--domain", std::to_string(domain), "--dds-config", "loopback",
       "--config", cfg.string(), "--log-level", "info"},
      {}, (dir.path() / "perception.log").string());

  Logger log = make_logger("perception_service_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, testing::loopback_config());
  Topic<msg::DepthFrame> depth_t(p);
  Topic<msg::StateEstimate> est_t(p);
  Topic<msg::NavGoal> goal_t(p);
  Topic<msg::ComCommand> com_t(p);
  Topic<msg::Health> health_t(p);
  Clock clock(Clock::Kind::kSim);
  const HeaderStamp stamp{"test-sim", &clock};
  Writer<msg::DepthFrame> depth_w(p, depth_t, stamp);
  Writer<msg::StateEstimate> est_w(p, est_t, stamp);
  Writer<msg::NavGoal> goal_w(p, goal_t, stamp);
  Reader<msg::ComCommand> com_r(p, com_t, &rejects);
  Reader<msg::Health> health_r(p, health_t, &rejects);
  // READY once its peers are matched: the estimates, frames and goals it reads, the commands
  ASSERT_TRUE(wait_until(
      [&] {
        msg::Health h{};
        while (health_r.take(h)) {
          if (field_view(h.name) == "perception_service" && h.state == quadnav_msg_HEALTH_READY)
            return true;
        }
        return false;
      },
      std::chrono::seconds(30)))
      << "perception_service never became READY";

  auto at = [&](int64_t ms) {
    if (ms == 0) clock.reset();
    clock.advance_to(ms * 1'000'000);
  };
  auto goal_of = [&](uint64_t episode) {
    msg::NavGoal goal{};
    goal.episode_id = episode;
    goal.seed = 7;
    goal.goal_world_m[0] = 3.0;
    goal_w.publish(goal);
  };
  msg::StateEstimate est{};
  est.quat_world_body[0] = 1.0;
  est.p_world_m[2] = 0.29;
  auto estimate = [&] { est_w.publish(est); };
  auto depth = std::make_unique<msg::DepthFrame>();
  uint64_t id = 0;
  auto frame = [&] {
    *depth = msg::DepthFrame{};
    depth->frame_id = ++id;
    depth->width = depth->height = 128;
    depth->fov_y_deg = 60;
    depth->min_range_m = 0.5f;
    depth->max_range_m = 5.0f;
    for (int i = 0; i < 128 * 128; ++i) depth->depth_m[i] = 3.0f;
    depth_w.publish(*depth);
    return id;
  };
  msg::ComCommand c{};
  auto answered = [&](uint64_t frame_id, std::chrono::milliseconds within) {
    return wait_until(
        [&] {
          while (com_r.take(c)) {
            if (c.source_frame_id == frame_id) return true;
          }
          return false;
        },
        within);
  };

  // episode 1: estimates every 10 ms up to 100 ms, then frames 77 ms apart (faster than
  // rate_hz 5): each one answered once its estimate is in
  at(0);
  goal_of(1);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  for (int ms = 0; ms <= 100; ms += 10) {
    at(ms);
    estimate();
  }
  at(100);
  const uint64_t first = frame();
  ASSERT_TRUE(answered(first, std::chrono::seconds(10))) << "the first frame was not answered";
  at(170);
  estimate();
  at(177);
  const uint64_t second = frame();
  at(180);
  estimate();
  ASSERT_TRUE(answered(second, std::chrono::seconds(5)))
      << "a frame 77 ms after the last was not answered";
  // the same frame again (same stamp): not answered twice
  depth_w.write_raw(*depth);
  EXPECT_FALSE(answered(second, std::chrono::milliseconds(300)));

  // its last frame: no estimate after it comes (the sim stopped the episode)
  at(254);
  const uint64_t last = frame();
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  // episode 2 begins: its goal, an estimate and its first frame are answered at once
  at(0);
  goal_of(2);
  estimate();
  const auto began = std::chrono::steady_clock::now();
  const uint64_t next = frame();
  at(10);
  estimate();
  ASSERT_TRUE(answered(next, std::chrono::seconds(5)));
  EXPECT_LT(std::chrono::steady_clock::now() - began, std::chrono::milliseconds(1500))
      << "the new episode's first frame waited out the last episode's 2 s";
  EXPECT_FALSE(answered(last, std::chrono::milliseconds(100)))
      << "the last episode's frame was answered";

  // the estimate a frame pairs with (stamped 4 ms or more before it) is certainly in once a
  // later one is, or once one promises none follows it up to then (complete_to_ns, what a
  // controller on sim time sends): without either the frame waits
  at(300);
  estimate();
  at(310);
  const uint64_t waits = frame();
  EXPECT_FALSE(answered(waits, std::chrono::milliseconds(300)))
      << "a frame was paired before its estimate was certainly in";
  msg::StateEstimate promise = est;  // the same estimate (stamped 300 ms), now with a promise
  promise.complete_to_ns = 306'000'000;
  est_w.write_raw(promise);
  ASSERT_TRUE(answered(waits, std::chrono::milliseconds(1500)))
      << "a promise up to the frame's pairing moment did not end its wait";
  at(500);
  est.complete_to_ns = 506'000'000;
  estimate();
  at(510);
  const uint64_t promised = frame();
  ASSERT_TRUE(answered(promised, std::chrono::milliseconds(1500)))
      << "a frame whose estimate came with a promise waited for a later one";

  // a frame the reader refuses (a NaN pixel) is answered with a stand all the same: the sim
  // waits for an answer to every frame it sends
  at(600);
  est.complete_to_ns = 0;
  estimate();
  at(610);
  *depth = msg::DepthFrame{};
  depth->frame_id = ++id;
  depth->width = depth->height = 128;
  depth->fov_y_deg = 60;
  depth->min_range_m = 0.5f;
  depth->max_range_m = 5.0f;
  for (int i = 0; i < 128 * 128; ++i) depth->depth_m[i] = 3.0f;
  depth->depth_m[5] = std::nanf("");
  depth_w.publish(*depth);
  ASSERT_TRUE(answered(id, std::chrono::seconds(2))) << "a refused frame got no answer";
  EXPECT_EQ(c.v_forward_mps, 0.0);
  EXPECT_EQ(c.yaw_rate_rad_s, 0.0);

  // an episode whose only frame came at its start, then the next one's first frame: both are
  // stamped 0, and the second is not a resend of the first
  at(0);
  goal_of(3);
  estimate();
  const uint64_t only = frame();
  ASSERT_TRUE(answered(only, std::chrono::seconds(5)));
  at(0);
  goal_of(4);
  estimate();
  const uint64_t after = frame();
  at(10);
  estimate();
  EXPECT_TRUE(answered(after, std::chrono::seconds(1)))
      << "the next episode's first frame, stamped as the last one taken, was left";

  service.signal(SIGTERM);
  int status = 0;
  ASSERT_TRUE(service.wait_exit(std::chrono::seconds(5), &status));
  const std::string text = testing::read_text(dir.path() / "perception.log");
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "status " << status << "\n" << text;
  EXPECT_EQ(text.find("no state stamped after its moment"), std::string::npos) << text;
}

}  // namespace
}  // namespace quadnav

// The navigation trainer's DDS environment charges a contact that lasts at every step it lasts
// through, as the in-process environment does: driven straight into the furniture, each step
// the box is held against it costs a collision in both. It measures the speed input alike, too.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <vector>

#include <fmt/format.h>

#include "quadnav/orchestrator/child_process.hpp"
#include "quadnav/orchestrator/dds_nav_env.hpp"
#include "quadnav/perception/nav_env.hpp"
#include "test_support.hpp"

namespace quadnav {
namespace {

namespace fs = std::filesystem;

struct Drive {
  int blocked = 0;           ///< steps the box could not move as commanded
  int blocked_unpaid = 0;    ///< of those, steps charged no collision
  int collisions = 0;        ///< summed over all steps
  std::vector<float> speed;  ///< the speed input (task observation 2) after each step
};

// full speed straight ahead for `steps` steps, or until the episode ends
Drive drive_straight(perception::NavEnvironment& env, const perception::NavEnvConfig& cfg,
                     int steps) {
  const perception::NavActionGrid actions;
  const int ahead = actions.nearest(0.3, 0.0);
  env.new_episode();
  Drive d;
  std::vector<float> depth(static_cast<size_t>(cfg.depth_size) * cfg.depth_size);
  std::vector<float> task(static_cast<size_t>(cfg.task_dims()));
  for (int k = 0; k < steps; ++k) {
    const perception::NavStep s = env.step(ahead, actions);
    env.observe(depth.data(), task.data());
    d.speed.push_back(task[2]);
    d.collisions += s.collisions;
    if (s.blocked) {
      ++d.blocked;
      if (s.collisions == 0) ++d.blocked_unpaid;
    }
    if (s.done) break;
  }
  return d;
}

TEST(DdsNavEnv, AContactThatLastsCostsACollisionAtEveryStepAsInProcess) {
  perception::NavEnvConfig cfg;
  cfg.dynamic_share = 0.0;
  // the first training scene in which the straight run ends held against something
  uint64_t scene = 0;
  Drive local;
  for (uint64_t s = 100000; s < 100040 && scene == 0; ++s) {
    perception::NavEnv env(cfg, 1, s, 1);
    local = drive_straight(env, cfg, 60);
    if (local.blocked >= 15) scene = s;
  }
  ASSERT_NE(scene, 0u) << "no scene in 40 stops a straight run";
  EXPECT_EQ(local.blocked_unpaid, 0);

  testing::TempDir dir;
  const uint32_t domain = testing::domains::kDdsNavEnvContacts;
  std::ofstream(dir.path() / "sim.yaml") << orchestrator::sim_nav_env_config();
  orchestrator::ServiceLaunch l;
  l.exe = SIM_SERVICE_EXE;
  l.domain = domain;
  l.dds_config = "loopback";
  l.config = dir.path() / "sim.yaml";
  l.log = dir.path() / "sim.log";
  l.log_level = "warn";
  const pid_t pid = orchestrator::spawn_service(l);
  struct StopAtExit {
    pid_t pid;
    ~StopAtExit() { orchestrator::stop_service(pid); }
  } stop{pid};
  Drive dds;
  {
    orchestrator::DdsNavEnvOptions opt;
    opt.domain = domain;
    opt.work_dir = dir.path();
    opt.dead = [pid, ended = std::string()]() mutable {
      if (ended.empty()) ended = orchestrator::exit_reason(pid);
      return ended.empty() ? ended : "sim_service " + ended;
    };
    orchestrator::DdsNavEnv env(cfg, 1, opt, scene, 1);
    dds = drive_straight(env, cfg, 60);
  }
  // the same scene over DDS: held as long, and paid for every step it was held
  EXPECT_GE(dds.blocked, 15) << testing::read_text(dir.path() / "sim.log");
  EXPECT_EQ(dds.blocked_unpaid, 0);
  EXPECT_GE(dds.collisions, dds.blocked);
  EXPECT_NEAR(dds.collisions, local.collisions, 0.25 * local.collisions + 3)
      << fmt::format("in-process {} collisions over {} held steps, over DDS {} over {}",
                     local.collisions, local.blocked, dds.collisions, dds.blocked);
  // and the speed input is measured alike: full speed on the way, about none while held
  ASSERT_GE(dds.speed.size(), 5u);
  for (size_t k = 1; k < 5; ++k) {
    EXPECT_NEAR(dds.speed[k], local.speed[k], 0.05) << "step " << k;
    EXPECT_NEAR(dds.speed[k], 1.0f, 0.05) << "step " << k;
  }
  EXPECT_LT(std::abs(dds.speed.back()), 0.2f);
}

// The concrete robot over DDS: a controller_service walks the legs beside the sim. Driven at
// full speed through a scene where the box runs free, it walks on at close to full speed;
// driven into the furniture, the episode ends once it has been held still for 15 s, failed and
// with the benchmark's reason, not at its last step.
TEST(DdsNavEnv, WalksTheConcreteRobotAndEndsAnEpisodeStuckAsTheBenchmarkJudgesIt) {
  perception::NavEnvConfig cfg;
  cfg.dynamic_share = 0.0;
  uint64_t free_scene = 0;
  uint64_t held_scene = 0;
  for (uint64_t s = 100000; s < 100040 && (free_scene == 0 || held_scene == 0); ++s) {
    perception::NavEnv env(cfg, 1, s, 1);
    const Drive d = drive_straight(env, cfg, 60);
    if (d.blocked == 0 && d.speed.size() == 60u && free_scene == 0) free_scene = s;
    if (d.blocked >= 15 && held_scene == 0) held_scene = s;
  }
  ASSERT_NE(free_scene, 0u) << "no scene in 40 lets a straight run go for 60 steps";
  ASSERT_NE(held_scene, 0u) << "no scene in 40 stops a straight run";

  testing::TempDir dir;
  const uint32_t domain = testing::domains::kDdsNavEnvConcrete;
  std::ofstream(dir.path() / "sim.yaml")
      << orchestrator::sim_nav_env_config(sim::RobotKind::kConcrete);
  std::ofstream(dir.path() / "controller.yaml") << orchestrator::controller_nav_env_config();
  std::vector<pid_t> pids;
  struct StopAtExit {
    std::vector<pid_t>& pids;
    ~StopAtExit() {
      for (pid_t p : pids) {
        if (p > 0) orchestrator::stop_service(p);
      }
    }
  } stop{pids};
  for (const char* name : {"sim", "controller"}) {
    orchestrator::ServiceLaunch l;
    l.exe = std::string(name) == "sim" ? SIM_SERVICE_EXE : CONTROLLER_SERVICE_EXE;
    l.domain = domain;
    l.dds_config = "loopback";
    l.config = dir.path() / (std::string(name) + ".yaml");
    l.log = dir.path() / (std::string(name) + ".log");
    l.log_level = "warn";
    pids.push_back(orchestrator::spawn_service(l));
  }
  auto logs = [&] {
    return testing::read_text(dir.path() / "sim.log") +
           testing::read_text(dir.path() / "controller.log");
  };
  for (const uint64_t scene : {free_scene, held_scene}) {
    orchestrator::DdsNavEnvOptions opt;
    opt.domain = domain;
    opt.work_dir = dir.path();
    opt.robot = sim::RobotKind::kConcrete;
    opt.dead = [&]() -> std::string {
      for (pid_t& p : pids) {
        if (const std::string why = orchestrator::exit_reason(p); !why.empty()) {
          p = -1;  // reaped: not to be stopped again
          return why;
        }
      }
      return {};
    };
    orchestrator::DdsNavEnv env(cfg, 1, opt, scene, 1);
    if (scene == free_scene) {
      const Drive d = drive_straight(env, cfg, 60);
      ASSERT_EQ(d.speed.size(), 60u) << env.ended() << logs();
      // the legs take the speed up within 2 s and hold it near the 0.3 m/s asked
      for (size_t k = 30; k < 60; ++k) EXPECT_GT(d.speed[k], 0.75f) << "step " << k << logs();
      EXPECT_GT(env.path_length_m(), 0.3 * 60 / 13.0 * 0.75) << logs();
      EXPECT_EQ(env.ended(), "");
    } else {
      const Drive d = drive_straight(env, cfg, cfg.max_steps);
      EXPECT_GT(d.collisions, 0);
      EXPECT_EQ(env.ended().rfind("stuck against ", 0), 0u) << env.ended() << logs();
      // ended 15 s after it stopped, at least 20 s in: before the episode's 600 steps
      EXPECT_GT(d.speed.size(), 20u * 13);
      EXPECT_LT(d.speed.size(), static_cast<size_t>(cfg.max_steps)) << env.ended();
    }
  }
}

}  // namespace
}  // namespace quadnav

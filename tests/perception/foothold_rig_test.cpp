// The walking rig's counterfactual copies, without libtorch (in the sanitizer build): every
// class walked on a forked copy reports what the rig itself then walks, the rig walking one
// class beside copies of the others, copies past their timeout killed and reaped, and a
// foothold_rig process that walks what the rig in this process walks, and says how it ended
// when it dies.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>

#include <cerrno>
#include <cstdio>
#include <string>
#include <vector>

#include "quadnav/perception/foothold_learning.hpp"
#include "quadnav/perception/foothold_rig.hpp"
#include "quadnav/sim/robot_model.hpp"
#include "test_support.hpp"

namespace {

using namespace quadnav;
using namespace quadnav::perception;

TEST(FootholdCollector, EveryClassWalksTheStepOnACopyOfTheRigAsTheRigItselfWould) {
  const sim::RobotModel model =
      sim::load_urdf(std::string(QUADNAV_ROBOTS_DIR) + "/mini_cheetah.urdf");
  FootholdTrainConfig cfg = foothold_profile("test");
  cfg.path_objects = 12;
  FootholdCollector collector(cfg, model, 11);
  const std::vector<double> table = counterfactual_classes();
  int informative = 0;
  int swing_collisions = 0;
  for (int k = 0; k < 60; ++k) {
    collector.observe();
    const Eigen::Vector3d before = collector.rig().pose();
    const double t = collector.rig().world().time_s();
    const std::vector<ClassOutcome> outcomes = collector.try_classes(table);
    ASSERT_EQ(outcomes.size(), 9u);
    // the copies walked; the rig did not
    EXPECT_EQ(collector.rig().world().time_s(), t);
    EXPECT_EQ(collector.rig().pose(), before);
    for (const ClassOutcome& o : outcomes) ASSERT_TRUE(o.known);
    const uint32_t mask = free_class_mask(outcomes);
    informative += mask != 0u && mask != 0x1ffu ? 1 : 0;
    // the rig walking a class itself does what its copy reported
    const size_t c = static_cast<size_t>(k % 9);
    FrontOffsets a{};
    for (size_t i = 0; i < 6; ++i) a[i] = static_cast<float>(table[c * 6 + i]);
    const FootholdStep step = collector.act(a);
    EXPECT_EQ(step.swing_collided, outcomes[c].collided) << "lift-off " << k << ", class " << c;
    EXPECT_EQ(step.forward_speed_mps, outcomes[c].forward_speed_mps) << "lift-off " << k;
    swing_collisions += step.swing_collided ? 1 : 0;
    if (step.swing_collided) {
      EXPECT_TRUE(step.collided);
    }
  }
  std::printf(
      "60 lift-offs: %d where the class decided whether the step collided, %d swing "
      "collisions walked\n",
      informative, swing_collisions);
  EXPECT_GT(informative, 0) << "no lift-off where the class mattered";
}

TEST(FootholdCollector, TheRigWalkingOneClassBesideTheCopiesGetsWhatACopyOfItWould) {
  const sim::RobotModel model =
      sim::load_urdf(std::string(QUADNAV_ROBOTS_DIR) + "/mini_cheetah.urdf");
  FootholdTrainConfig cfg = foothold_profile("test");
  cfg.path_objects = 12;
  // two rigs from one seed walk the same lift-offs: one tries every class on copies and then
  // walks one, the other walks that class itself beside copies of the other eight
  FootholdCollector copies_only(cfg, model, 11);
  FootholdCollector walking(cfg, model, 11);
  const std::vector<double> table = counterfactual_classes();
  int collided = 0;
  for (int k = 0; k < 40; ++k) {
    copies_only.observe();
    walking.observe();
    ASSERT_EQ(walking.rig().pose(), copies_only.rig().pose()) << "lift-off " << k;
    const size_t c = static_cast<size_t>((k * 5) % 9);
    const std::vector<ClassOutcome> expected = copies_only.try_classes(table);
    FrontOffsets a{};
    for (size_t i = 0; i < 6; ++i) a[i] = static_cast<float>(table[c * 6 + i]);
    const FootholdStep step = copies_only.act(a);
    FootholdStep walked;
    const std::vector<ClassOutcome> got = walking.try_classes(table, c, walked);
    ASSERT_EQ(got.size(), expected.size());
    for (size_t j = 0; j < got.size(); ++j) {
      EXPECT_TRUE(got[j].known);
      EXPECT_EQ(got[j].collided, expected[j].collided) << "lift-off " << k << ", class " << j;
      EXPECT_EQ(got[j].fell, expected[j].fell) << "lift-off " << k << ", class " << j;
      EXPECT_EQ(got[j].forward_speed_mps, expected[j].forward_speed_mps) << "lift-off " << k;
    }
    EXPECT_EQ(walked.swing_collided, step.swing_collided) << "lift-off " << k;
    EXPECT_EQ(walked.duration_s, step.duration_s) << "lift-off " << k;
    EXPECT_EQ(walked.episode_end, step.episode_end) << "lift-off " << k;
    EXPECT_EQ(walked.gray, step.gray) << "lift-off " << k;
    EXPECT_EQ(walking.rig().pose(), copies_only.rig().pose()) << "lift-off " << k;
    collided += step.swing_collided ? 1 : 0;
  }
  EXPECT_EQ(walking.lost_copies(), 0u);
  std::printf("40 lift-offs, %d walked into an object\n", collided);
  FootholdStep unused;
  EXPECT_THROW(walking.try_classes(table, 9, unused), std::out_of_range);
  EXPECT_EQ(::waitpid(-1, nullptr, WNOHANG), -1);
}

TEST(FootholdRig, AFootholdRigProcessWalksWhatTheRigInThisProcessWalks) {
  const std::string urdf = std::string(QUADNAV_ROBOTS_DIR) + "/mini_cheetah.urdf";
  const sim::RobotModel model = sim::load_urdf(urdf);
  FootholdTrainConfig cfg = foothold_profile("test");
  cfg.path_objects = 12;
  cfg.dynamic_share = 0.5;
  cfg.loose_objects = true;  // the rig process gets it too: the walks would part otherwise
  const std::string exe = find_foothold_rig();
  ASSERT_FALSE(exe.empty()) << "foothold_rig is built beside the tests";
  const auto local = local_foothold_rig(cfg, model, 11);
  const auto remote = spawn_foothold_rig(exe, cfg, urdf, 11);
  EXPECT_EQ(local->where(), "this process");
  EXPECT_EQ(remote->where().rfind("foothold_rig (pid ", 0), 0u) << remote->where();
  const std::vector<double> table = counterfactual_classes();
  for (int k = 0; k < 30; ++k) {
    ASSERT_EQ(remote->observe(), local->observe()) << "lift-off " << k;
    const size_t walk = static_cast<size_t>((k * 5) % 9);
    FootholdStep here;
    FootholdStep there;
    const std::vector<ClassOutcome> a = local->try_classes(table, walk, here);
    const std::vector<ClassOutcome> b = remote->try_classes(table, walk, there);
    ASSERT_EQ(a.size(), b.size());
    for (size_t c = 0; c < a.size(); ++c) {
      EXPECT_EQ(a[c].known, b[c].known) << "lift-off " << k << ", class " << c;
      EXPECT_EQ(a[c].collided, b[c].collided) << "lift-off " << k << ", class " << c;
      EXPECT_EQ(a[c].fell, b[c].fell) << "lift-off " << k << ", class " << c;
      EXPECT_EQ(a[c].forward_speed_mps, b[c].forward_speed_mps) << "lift-off " << k;
    }
    EXPECT_EQ(here.collided, there.collided) << "lift-off " << k;
    EXPECT_EQ(here.swing_collided, there.swing_collided) << "lift-off " << k;
    EXPECT_EQ(here.episode_end, there.episode_end) << "lift-off " << k;
    EXPECT_EQ(here.duration_s, there.duration_s) << "lift-off " << k;
    EXPECT_EQ(here.forward_speed_mps, there.forward_speed_mps) << "lift-off " << k;
    EXPECT_EQ(here.gray, there.gray) << "lift-off " << k;
    EXPECT_EQ(local->scene_seed(), remote->scene_seed());
    EXPECT_EQ(local->episode(), remote->episode());
    EXPECT_EQ(local->steps(), remote->steps());
    EXPECT_EQ(local->collisions(), remote->collisions());
    EXPECT_EQ(remote->lost_copies(), 0u);
  }
  EXPECT_GT(local->episode(), 0u) << "30 lift-offs should cross an episode";
}

TEST(FootholdRig, ARigProcessThatDiesOrCannotStartIsNamedWithWhy) {
  const std::string urdf = std::string(QUADNAV_ROBOTS_DIR) + "/mini_cheetah.urdf";
  FootholdTrainConfig cfg = foothold_profile("test");
  const std::string exe = find_foothold_rig();
  ASSERT_FALSE(exe.empty());
  {
    const auto remote = spawn_foothold_rig(exe, cfg, urdf, 3);
    remote->observe();
    const std::string where = remote->where();
    const pid_t pid = static_cast<pid_t>(std::stol(where.substr(where.find("pid ") + 4)));
    ASSERT_EQ(::kill(pid, SIGKILL), 0);
    // dead before the request goes out (a zombie, its socket closed): the request cannot be
    // sent, and the rig is named as one that died walking the classes all the same (which of
    // the two it was had been a race, and the message with it)
    ASSERT_TRUE(quadnav::testing::wait_until([&] { return !quadnav::testing::process_alive(pid); },
                                             std::chrono::seconds(5)));
    FootholdStep walked;
    try {
      remote->try_classes(counterfactual_classes(), 0, walked);
      FAIL() << "a dead rig answered";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("was killed by signal 9"), std::string::npos)
          << e.what();
      EXPECT_NE(std::string(e.what()).find("while walking the classes"), std::string::npos)
          << e.what();
    }
  }
  errno = 0;
  EXPECT_EQ(::waitpid(-1, nullptr, WNOHANG), -1) << "the dead rig was reaped";
  EXPECT_EQ(errno, ECHILD);
  // a robot it cannot load: its own error, named, and it leaves
  try {
    spawn_foothold_rig(exe, cfg, "/nonexistent/robot.urdf", 3);
    FAIL() << "a rig without its robot started";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("setting up"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("/nonexistent/robot.urdf"), std::string::npos) << e.what();
  }
  EXPECT_EQ(::waitpid(-1, nullptr, WNOHANG), -1);
  // and a program that is not a rig answers nothing it can read
  EXPECT_THROW(spawn_foothold_rig("/bin/true", cfg, urdf, 3), std::runtime_error);
  EXPECT_EQ(::waitpid(-1, nullptr, WNOHANG), -1);
}

TEST(FootholdCollector, CopiesThatDoNotReportInTimeAreKilledAndTheirOutcomesLeftUnknown) {
  const sim::RobotModel model =
      sim::load_urdf(std::string(QUADNAV_ROBOTS_DIR) + "/mini_cheetah.urdf");
  FootholdTrainConfig cfg = foothold_profile("test");
  // past before the first copy is forked: every copy is killed whatever it did
  cfg.copy_timeout_s = 1e-6;
  FootholdCollector collector(cfg, model, 11);
  collector.observe();
  const Eigen::Vector3d before = collector.rig().pose();
  const double t = collector.rig().world().time_s();
  EXPECT_TRUE(collector.last_copy_failure().empty());
  const std::vector<ClassOutcome> outcomes = collector.try_classes(counterfactual_classes());
  ASSERT_EQ(outcomes.size(), 9u);
  for (const ClassOutcome& o : outcomes) EXPECT_FALSE(o.known);
  EXPECT_EQ(counterfactual_label(outcomes), -1);
  EXPECT_EQ(free_class_mask(outcomes), 0u);
  EXPECT_EQ(collector.lost_copies(), 9u);
  EXPECT_NE(collector.last_copy_failure().find("copy did not report within 1e-06 s"),
            std::string::npos)
      << collector.last_copy_failure();
  // every copy was reaped, and the rig is where it was and walks on
  errno = 0;
  EXPECT_EQ(::waitpid(-1, nullptr, WNOHANG), -1);
  EXPECT_EQ(errno, ECHILD);
  EXPECT_EQ(collector.rig().world().time_s(), t);
  EXPECT_EQ(collector.rig().pose(), before);
  const FootholdStep step = collector.act(FrontOffsets{});
  EXPECT_GT(collector.rig().world().time_s(), t);
  EXPECT_GT(step.duration_s, 0.0);
}

}  // namespace

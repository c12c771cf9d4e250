// The benchmark suites' policy lists: which baselines each table runs and how perception is
// configured for them.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <string>

#include "quadnav/orchestrator/benchmark.hpp"

namespace {

using namespace quadnav::orchestrator;

std::vector<std::string> names(const SuiteSpec& s) {
  std::vector<std::string> out;
  for (const auto& p : s.policies) out.push_back(p.name);
  return out;
}

TEST(Suites, Tables2And3RunTheRlBaselineBesideTheOthers) {
  for (const char* table : {"table2", "table3"}) {
    const SuiteSpec s = suite_named(table, "");
    EXPECT_EQ(names(s), (std::vector<std::string>{"base-nav", "heuristic", "rl", "ours"})) << table;
    const auto rl = std::find_if(s.policies.begin(), s.policies.end(),
                                 [](const PolicySpec& p) { return p.name == "rl"; });
    ASSERT_NE(rl, s.policies.end());
    EXPECT_TRUE(rl->foothold);
    EXPECT_TRUE(rl->nav_policy);
    EXPECT_EQ(rl->foothold_mode, "rl");
    EXPECT_TRUE(rl->foothold_model.empty()) << "the shipped (or --models) foothold_rl.pt";
  }
  EXPECT_EQ(names(suite_named("ablation-cameras", "")),
            (std::vector<std::string>{"front-only", "foothold-front"}));
  // offsets without looking: the walking rig's best constant between no offsets and Ours
  const SuiteSpec offsets = suite_named("ablation-offsets", "");
  EXPECT_EQ(names(offsets), (std::vector<std::string>{"base-nav", "fixed", "ours"}));
  EXPECT_EQ(offsets.policies[1].foothold_mode, "fixed");
  EXPECT_EQ(offsets.policies[1].fixed_offsets_m,
            (std::array<double, 4>{-0.075, 0.05, -0.075, 0.05}));
  EXPECT_EQ(offsets.scene_types.size(), 2u);
}

// Table 3: the goal moves in both rows; in the static row nothing else does
TEST(Suites, Table3StaticRowMovesTheGoalAlone) {
  const SuiteSpec s = suite_named("table3", "");
  const std::vector<EpisodeJob> jobs = suite_jobs(s, 2, {2000}, {});
  int static_jobs = 0;
  int dynamic_jobs = 0;
  for (const EpisodeJob& j : jobs) {
    EXPECT_TRUE(j.scene.dynamic.enabled) << j.scene_type.name;
    EXPECT_TRUE(j.scene.dynamic.move_target) << j.scene_type.name;
    if (j.scene_type.name == "static") {
      ++static_jobs;
      EXPECT_FALSE(j.scene.dynamic.relocate_objects);
      EXPECT_TRUE(j.scene.movers.empty());
    } else {
      ++dynamic_jobs;
      EXPECT_TRUE(j.scene.dynamic.relocate_objects);
      EXPECT_FALSE(j.scene.movers.empty());
    }
  }
  EXPECT_GT(static_jobs, 0);
  EXPECT_GT(dynamic_jobs, 0);
}

TEST(Suites, Table2StaticRowMovesNothing) {
  for (const EpisodeJob& j : suite_jobs(suite_named("table2", ""), 1, {2000}, {})) {
    if (j.scene_type.name == "static") {
      EXPECT_FALSE(j.scene.dynamic.enabled);
    }
  }
  EXPECT_EQ(names(suite_named("ablation-cameras", "")),
            (std::vector<std::string>{"front-only", "foothold-front"}));
}

// the benchmark's stuck rule, fed at the ground truth's 100 Hz
TEST(StuckDetector, EndsAnEpisodeStoppedAgainstABodyAndNamesTheBody) {
  StuckDetector d;
  std::string reason;
  auto run_until = [&](double from_s, double to_s, auto x_of_t) {
    for (double t = from_s; t <= to_s + 1e-9; t += 0.01) {
      reason = d.update(t, Eigen::Vector2d(x_of_t(t), 0.0));
      if (!reason.empty()) return t;
    }
    return -1.0;
  };
  // walking at 0.3 m/s for 30 s, touching things now and then: never stuck
  auto walk = [](double t) { return 0.3 * std::min(t, 30.0); };
  for (double c = 0.0; c < 31.0; c += 1.0) {
    EXPECT_LT(run_until(c, c + 0.99, walk), 0.0) << c;
    d.collision(c + 0.99, "chair_2");
  }
  // then still, against a person: stuck once under 0.15 m in the 15 s window (t > 44.5)
  d.collision(31.0, "person_1");
  const double at = run_until(31.0, 60.0, walk);
  EXPECT_NEAR(at, 44.5, 0.02);
  EXPECT_EQ(reason, "stuck against person_1 for 15 s");

  // still from the start: not before 20 s, and not without a collision in the window
  StuckDetector quiet;
  auto still = [](double) { return 1.0; };
  quiet.collision(1.0, "");
  for (double t = 0.0; t <= 40.0; t += 0.01) {
    ASSERT_EQ(quiet.update(t, Eigen::Vector2d(still(t), 0.0)), "") << t;
  }
  quiet.collision(40.0, "");  // an unnamed body
  EXPECT_EQ(quiet.update(40.01, Eigen::Vector2d(1.0, 0.0)), "stuck against an obstacle for 15 s");
}

}  // namespace

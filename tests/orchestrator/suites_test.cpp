// The benchmark suites' policy lists: which baselines each table runs and how perception is
// configured for them.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>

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

}  // namespace

// The benchmark suites' policy lists: which baselines each table runs and how perception is
// configured for them.

#include <gtest/gtest.h>

#include <algorithm>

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
}

}  // namespace

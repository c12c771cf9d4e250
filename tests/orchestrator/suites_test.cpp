// The benchmark suites' policy lists: which baselines each table runs and how perception is
// configured for them.

#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <map>
#include <string>

#include <fmt/format.h>

#include "quadnav/orchestrator/benchmark.hpp"
#include "quadnav/orchestrator/dds_nav_env.hpp"
#include "quadnav/orchestrator/progress.hpp"
#include "quadnav/sim/scene_generator.hpp"
#include "quadnav/sim/scene_io.hpp"
#include "records.pb.h"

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

// Table 4: the n-step snapshots on the 5 m straight path, driven at 0.3 m/s without the
// navigation policy, each snapshot from --models
TEST(Suites, Table4WalksTheStraightPathWithEachSnapshot) {
  const SuiteSpec s = suite_named("table4", "/models");
  EXPECT_EQ(names(s), (std::vector<std::string>{"n100", "n300", "n500", "n900", "n1500"}));
  for (const auto& p : s.policies) {
    EXPECT_FALSE(p.nav_policy) << p.name;
    EXPECT_TRUE(p.foothold) << p.name;
    EXPECT_EQ(p.foothold_model, "/models/foothold_" + p.name + ".pt");
  }
  ASSERT_EQ(s.scene_types.size(), 2u);
  for (const auto& t : s.scene_types) EXPECT_TRUE(t.straight) << t.name;
  for (const EpisodeJob& j : suite_jobs(s, 1, {2000}, {})) {
    EXPECT_NEAR(j.scene.geodesic_m, 5.0, 0.5) << j.scene_type.name;
    EXPECT_EQ(j.scene.dynamic.enabled, j.scene_type.name == "dynamic");
    EXPECT_EQ(j.scene.objects.size(), 5u);
  }
  // --path-objects: denser paths, the same seeds
  for (const EpisodeJob& j : suite_jobs(s, 1, {2000}, {}, 30)) {
    EXPECT_EQ(j.scene.objects.size(), 30u) << j.scene_type.name;
  }
}

// table4 succeeds at the end of the path, not at the edge of the success circle a metre
// before it, where the objects of the last metre would go unmet
TEST(Suites, Table4SucceedsOnlyPastThePathsEnd) {
  const SuiteSpec s = suite_named("table4", "/models");
  const EpisodeJob job = suite_jobs(s, 1, {2000}, {}).front();
  const Eigen::Vector2d goal = job.scene.goal_m;
  ASSERT_NEAR(goal.x(), 5.0, 1e-9);
  double last_object_x = 0.0;
  for (const auto& o : job.scene.objects) last_object_x = std::max(last_object_x, o.position_m.x());
  EXPECT_FALSE(walked_the_path({goal.x() - kBenchSuccessRadiusM + 0.01, 0.0}, goal));
  EXPECT_FALSE(walked_the_path({last_object_x, 0.0}, goal));
  EXPECT_TRUE(walked_the_path({goal.x() + 0.01, 0.3}, goal));
  EXPECT_FALSE(walked_the_path({goal.x() + 0.01, 1.2}, goal));  // off the line
}

// episode i is the same task with the same noise seed for every policy and every run length,
// so a longer run extends a shorter one and policies compare task by task
TEST(Suites, EpisodeNumbersAndKeysDoNotDependOnTheRunsLength) {
  const SuiteSpec s = suite_named("table2", "");
  const auto short_run = suite_jobs(s, 2, {2000, 2001}, {});
  const auto long_run = suite_jobs(s, 5, {2000, 2001}, {});
  std::map<std::string, const EpisodeJob*> by_key;
  for (const auto& j : long_run) by_key[episode_key(j)] = &j;
  EXPECT_EQ(by_key.size(), long_run.size()) << "keys are unique";
  for (const auto& j : short_run) {
    const auto it = by_key.find(episode_key(j));
    ASSERT_NE(it, by_key.end()) << episode_key(j);
    EXPECT_EQ(it->second->number, j.number);
    EXPECT_EQ(it->second->seed, j.seed);
    EXPECT_EQ(it->second->scene.start_m, j.scene.start_m);
  }
  for (const auto& j : long_run) {
    EXPECT_EQ(j.seed, 7919 * j.number + 1);
    // episode 3 on two seeds: seed 2001's second task
    if (j.number == 3) {
      EXPECT_EQ(j.scene.seed, 2001u);
      EXPECT_EQ(j.scene.task, 1u);
    }
  }
  quadnav::records::EpisodeRecord r;
  r.set_policy("ours");
  r.set_scene_type("dynamic");
  r.set_episode(3);
  r.set_scene_seed(2001);
  r.set_task(1);
  EXPECT_EQ(episode_key(r), "ours/dynamic/3/2001/1");
}

// a scene file in a static row loses its people and relocations; a static file cannot make a
// dynamic row
TEST(Suites, SceneFilesTakeTheirRowsSwitches) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / fmt::format("quadnav_suites_{}", getpid());
  fs::create_directories(dir);
  quadnav::sim::GeneratorOptions o;
  o.seed = 2002;
  o.dynamic = true;
  quadnav::sim::write_scene(quadnav::sim::generate_scene(o), dir / "moving.yaml");
  o.dynamic = false;
  quadnav::sim::write_scene(quadnav::sim::generate_scene(o), dir / "still.yaml");
  const SuiteSpec s = suite_named("table2", "");
  const auto jobs = suite_jobs(s, 2, {}, {dir / "moving.yaml"});
  ASSERT_FALSE(jobs.empty());
  for (const auto& j : jobs) {
    EXPECT_EQ(j.scene.dynamic.enabled, j.scene_type.name == "dynamic");
    EXPECT_EQ(j.scene.movers.empty(), j.scene_type.name == "static");
  }
  auto refusal = [&](const char* suite, const fs::path& file) -> std::string {
    try {
      suite_jobs(suite_named(suite, ""), 1, {}, {file});
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(refusal("table2", dir / "still.yaml")
                .find("still.yaml: a static scene, and the "
                      "'dynamic' row of suite table2"),
            std::string::npos);
  // table3's static row moves the goal alone: a static file makes it, goal moving
  SuiteSpec table3 = suite_named("table3", "");
  table3.scene_types.resize(1);
  ASSERT_EQ(table3.scene_types[0].name, "static");
  for (const auto& j : suite_jobs(table3, 2, {}, {dir / "still.yaml"})) {
    EXPECT_TRUE(j.scene.dynamic.enabled);
    EXPECT_TRUE(j.scene.dynamic.move_target);
    EXPECT_FALSE(j.scene.dynamic.relocate_objects);
    EXPECT_TRUE(j.scene.movers.empty());
  }
  // a file whose shortest path is longer than the way pulled straight (as files written
  // before episode revision 7 store the grid's zigzag) is used, and said
  quadnav::sim::Scene zigzag = quadnav::sim::generate_scene(o);
  zigzag.geodesic_m *= 1.05;
  quadnav::sim::write_scene(zigzag, dir / "zigzag.yaml");
  SuiteSpec static_only = s;
  static_only.scene_types.resize(1);
  ASSERT_EQ(static_only.scene_types[0].name, "static");
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(suite_jobs(static_only, 1, {}, {dir / "still.yaml"}).size(), 4u);  // 4 policies
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  ::testing::internal::CaptureStderr();
  EXPECT_EQ(suite_jobs(static_only, 1, {}, {dir / "zigzag.yaml"}).size(), 4u);
  const std::string said = ::testing::internal::GetCapturedStderr();
  EXPECT_NE(said.find("zigzag.yaml: geodesic_m"), std::string::npos) << said;
  EXPECT_NE(said.find("5.0% longer"), std::string::npos) << said;
  ::testing::internal::CaptureStderr();  // said once a file
  EXPECT_EQ(suite_jobs(static_only, 1, {}, {dir / "zigzag.yaml"}).size(), 4u);
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  // table4 walks its own straight paths: scene files are refused, naming the suite
  EXPECT_NE(refusal("table4", dir / "still.yaml").find("suite table4 walks its own"),
            std::string::npos);
  fs::remove_all(dir);
}

// a resumed run's bar starts where the folder was, and its ETA counts only this run's work
TEST(ProgressBar, AResumedRunsEtaCountsOnlyItsOwnEpisodes) {
  char* text = nullptr;
  size_t size = 0;
  std::FILE* out = open_memstream(&text, &size);
  ASSERT_NE(out, nullptr);
  {
    ProgressBar bar(out);
    bar.begin("bench", 10, 8);
    bar.update(8);  // nothing new yet: no rate to tell an ETA from
    bar.finish();
  }
  std::fflush(out);
  const std::string drawn(text, size);
  EXPECT_NE(drawn.find("8/10 ETA ?"), std::string::npos) << drawn;
  EXPECT_NE(drawn.find("[###################.....]"), std::string::npos) << drawn;
  std::fclose(out);
  std::free(text);
}

// the benchmark's stuck rule, fed at the ground truth's 100 Hz
// the concrete robot's held contacts come one per link and body: the DDS training environment
// charges each body once, as the in-process one counts obstacles
TEST(DdsNavEnvContacts, ABodyTouchedByTwoLinksCountsOnce) {
  EXPECT_EQ(bodies_touched({}), 0);
  EXPECT_EQ(bodies_touched({"FR_foot:mug_2", "FR_shank:mug_2", "trunk:wall_3"}), 2);
  EXPECT_EQ(bodies_touched({"body:chair_1_leg_0", "chair_1_leg_0"}), 1);  // a body alone too
  EXPECT_EQ(bodies_touched({"FL_foot:mug_2", "FL_foot:mug_20"}), 2);
}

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
  d.collision(31.0, "FR_shank:person_1");
  const double at = run_until(31.0, 60.0, walk);
  EXPECT_NEAR(at, 44.5, 0.02);
  EXPECT_EQ(reason, "stuck against person_1 (FR_shank) for 15 s");

  // still from the start: not before 20 s, and not without a collision in the window
  StuckDetector quiet;
  auto still = [](double) { return 1.0; };
  quiet.collision(1.0, "");
  for (double t = 0.0; t <= 40.0; t += 0.01) {
    ASSERT_EQ(quiet.update(t, Eigen::Vector2d(still(t), 0.0)), "") << t;
  }
  quiet.collision(40.0, "");  // an unnamed body
  EXPECT_EQ(quiet.update(40.01, Eigen::Vector2d(1.0, 0.0)), "stuck against an obstacle for 15 s");
  quiet.collision(40.02, "sofa_0");  // a body without its link
  EXPECT_EQ(quiet.update(40.03, Eigen::Vector2d(1.0, 0.0)), "stuck against sofa_0 for 15 s");
}

TEST(PickJob, AWorkerKeepsToItsPolicyAndTwoStartOnTwo) {
  std::vector<EpisodeJob> jobs(6);
  const char* policy[] = {"base-nav", "base-nav", "base-nav", "ours", "ours", "heuristic"};
  for (size_t i = 0; i < jobs.size(); ++i) {
    jobs[i].index = i;
    jobs[i].policy.name = policy[i];
  }
  std::deque<const EpisodeJob*> queue;
  for (const auto& j : jobs) queue.push_back(&j);
  std::vector<std::string> policy_of(2);
  auto take = [&](int worker) {
    const auto it = pick_job(queue, worker, policy_of);
    const EpisodeJob* j = *it;
    queue.erase(it);
    policy_of[static_cast<size_t>(worker)] = j->policy.name;
    return j->index;
  };
  EXPECT_EQ(take(0), 0u);  // the front
  EXPECT_EQ(take(1), 3u);  // not base-nav, which worker 0 runs: the first of another policy
  EXPECT_EQ(take(1), 4u);  // its own policy, ahead of the front
  EXPECT_EQ(take(0), 1u);
  EXPECT_EQ(take(1), 5u);  // ours ran out: a policy nobody runs, not worker 0's base-nav
  EXPECT_EQ(take(1), 2u);  // nothing else left: the front, whoever runs it
  EXPECT_TRUE(queue.empty());
}

}  // namespace

// A record's strings are made whole before the bench writes it: text cut inside a character
// (a scene object's name at the sim's 63-byte limit) would make the record unreadable.
TEST(Records, StringsCutInsideACharacterAreMadeWholeSoTheRecordReadsBack) {
  const std::string name = "chair_caf\xc3\xa9_leg_0";  // "café" in UTF-8
  const std::string cut = "FR_foot:chair_caf\xc3";     // cut after the first byte of "é"
  EXPECT_EQ(valid_utf8(name), name);
  EXPECT_EQ(valid_utf8(cut), "FR_foot:chair_caf?");
  EXPECT_EQ(valid_utf8("a\xf0\x9f\x90\xb1z"), "a\xf0\x9f\x90\xb1z");  // a four-byte character
  EXPECT_EQ(valid_utf8("a\xf0\x9f\x90"), "a???");                     // the same, cut
  EXPECT_EQ(valid_utf8("\x80\xbf\xff"), "???");                       // no lead byte
  EXPECT_EQ(valid_utf8(""), "");
  quadnav::records::EpisodeRecord bad;
  bad.add_collision_contacts(cut);
  const std::string bytes = bad.SerializeAsString();
  quadnav::records::EpisodeRecord back;
  EXPECT_FALSE(back.ParseFromString(bytes)) << "Protobuf reads a string that is not UTF-8";
  quadnav::records::EpisodeRecord good;
  good.add_collision_contacts(valid_utf8(cut));
  ASSERT_TRUE(back.ParseFromString(good.SerializeAsString()));
  EXPECT_EQ(back.collision_contacts(0), "FR_foot:chair_caf?");
}

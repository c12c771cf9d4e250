// Benchmark metrics and the report: SPL and the intervals against hand values, one cell's
// metrics from hand-made records, the shape of results.json, and the files write_report() leaves.

#include "quadnav/orchestrator/metrics.hpp"
#include "quadnav/orchestrator/report.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "test_support.hpp"

namespace quadnav::orchestrator {
namespace {

namespace fs = std::filesystem;
using quadnav::testing::read_text;
using quadnav::testing::TempDir;
using ::testing::HasSubstr;
using ::testing::MatchesRegex;
using ::testing::Not;

records::EpisodeRecord episode(const std::string& policy, const std::string& scene_type,
                               const std::string& outcome, double geodesic_m, double path_m,
                               uint32_t steps, uint32_t collisions) {
  records::EpisodeRecord r;
  r.set_policy(policy);
  r.set_scene_type(scene_type);
  r.set_outcome(outcome);
  r.set_geodesic_m(geodesic_m);
  r.set_path_m(path_m);
  r.set_steps(steps);
  r.set_collisions(collisions);
  // deliberately wrong: the metrics recompute SPL
  r.set_spl(0.99);
  return r;
}

// the lines of `text`
std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

// the line that starts with `prefix`, or "" when there is none
std::string line_starting(const std::string& text, const std::string& prefix) {
  for (const std::string& line : lines_of(text))
    if (line.starts_with(prefix)) return line;
  return {};
}

// the cells of a markdown table row, trimmed: "| a | b |" -> {"a", "b"}
std::vector<std::string> cells_of(const std::string& row) {
  std::vector<std::string> out;
  std::istringstream in(row);
  std::string cell;
  std::getline(in, cell, '|');  // before the first bar
  while (std::getline(in, cell, '|')) {
    const auto first = cell.find_first_not_of(' ');
    const auto last = cell.find_last_not_of(' ');
    out.push_back(first == std::string::npos ? "" : cell.substr(first, last - first + 1));
  }
  return out;
}

bool is_png(const fs::path& path) {
  const std::string bytes = read_text(path);
  return bytes.size() > 8 && bytes.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0;
}

size_t count(const std::string& text, char c) { return std::count(text.begin(), text.end(), c); }

// ---------------------------------------------------------------------------------------------

TEST(Spl, MatchesHandCases) {
  EXPECT_NEAR(spl(true, 2.0, 3.0), 0.6667, 1e-4);
  EXPECT_EQ(spl(false, 2.0, 3.0), 0.0);
  EXPECT_EQ(spl(true, 2.0, 1.5), 1.0);
  EXPECT_EQ(spl(true, 2.0, 2.0), 1.0);
}

TEST(Spl, RejectsLengthsThatAreNoLengths) {
  EXPECT_THROW(spl(true, 0.0, 1.0), std::invalid_argument);
  EXPECT_THROW(spl(false, -1.0, 1.0), std::invalid_argument);
  EXPECT_THROW(spl(true, std::nan(""), 1.0), std::invalid_argument);
  EXPECT_THROW(spl(true, 1.0, -0.5), std::invalid_argument);
}

TEST(ProportionCi, WilsonIntervalMatchesHandValues) {
  const Interval seven = proportion_ci95(7, 10);
  EXPECT_DOUBLE_EQ(seven.value, 0.7);
  EXPECT_NEAR(seven.lo, 0.3968, 1e-4);
  EXPECT_NEAR(seven.hi, 0.8922, 1e-4);

  // z^2 / (n + z^2) at both ends for n = 5
  const double edge = 1.96 * 1.96 / (5.0 + 1.96 * 1.96);
  const Interval none = proportion_ci95(0, 5);
  EXPECT_EQ(none.value, 0.0);
  EXPECT_EQ(none.lo, 0.0);
  EXPECT_NEAR(none.hi, edge, 1e-12);
  const Interval all = proportion_ci95(5, 5);
  EXPECT_EQ(all.value, 1.0);
  EXPECT_NEAR(all.lo, 1.0 - edge, 1e-12);
  EXPECT_EQ(all.hi, 1.0);
}

TEST(ProportionCi, NothingToEstimateIsNaNAndNonsenseThrows) {
  const Interval empty = proportion_ci95(0, 0);
  EXPECT_TRUE(std::isnan(empty.value));
  EXPECT_TRUE(std::isnan(empty.lo));
  EXPECT_TRUE(std::isnan(empty.hi));
  EXPECT_THROW(proportion_ci95(6, 5), std::invalid_argument);
  EXPECT_THROW(proportion_ci95(-1, 5), std::invalid_argument);
  EXPECT_THROW(proportion_ci95(0, -1), std::invalid_argument);
}

TEST(MeanCi, NormalApproximation) {
  const Interval i = mean_ci95({1.0, 2.0, 3.0, 4.0});
  const double half = 1.96 * std::sqrt(5.0 / 3.0) / 2.0;  // sample sd 1.291, sqrt(4) = 2
  EXPECT_DOUBLE_EQ(i.value, 2.5);
  EXPECT_NEAR(i.lo, 2.5 - half, 1e-12);
  EXPECT_NEAR(i.hi, 2.5 + half, 1e-12);
  EXPECT_NEAR(half, 1.2652, 1e-4);

  // one sample says nothing of the spread: no bounds, not a zero-width interval
  const Interval one = mean_ci95({0.4});
  EXPECT_EQ(one.value, 0.4);
  EXPECT_TRUE(std::isnan(one.lo));
  EXPECT_TRUE(std::isnan(one.hi));

  const Interval none = mean_ci95({});
  EXPECT_TRUE(std::isnan(none.value));
  EXPECT_TRUE(std::isnan(none.lo));
  EXPECT_TRUE(std::isnan(none.hi));
}

// ---------------------------------------------------------------------------------------------

TEST(CellMetrics, FromHandMadeRecords) {
  const std::vector<records::EpisodeRecord> cell{
      episode("ours", "static", "success", 2.0, 3.0, 100, 5),  // spl 2/3, 0.05 per step
      episode("ours", "static", "success", 4.0, 4.0, 50, 0),   // spl 1, 0 per step
      episode("ours", "static", "crash", 3.0, 1.0, 50, 15),    // spl 0, 0.3 per step
      // could not be run: no geodesic, and it would count against every metric if measured
      episode("ours", "static", "failed", 0.0, 0.0, 0, 0),
  };
  const CellMetrics m = cell_metrics(cell);
  EXPECT_EQ(m.episodes, 3);
  EXPECT_EQ(m.failed, 1);

  EXPECT_NEAR(m.success.value, 2.0 / 3.0, 1e-12);
  EXPECT_DOUBLE_EQ(m.success.lo, proportion_ci95(2, 3).lo);
  EXPECT_DOUBLE_EQ(m.success.hi, proportion_ci95(2, 3).hi);
  EXPECT_NEAR(m.crash_rate.value, 1.0 / 3.0, 1e-12);

  // recomputed from the lengths, not the record's spl field (0.99)
  // the normal approximation's bounds (-0.02, 1.13) held inside [0, 1]
  const Interval spl_expected = mean_ci95({2.0 / 3.0, 1.0, 0.0});
  EXPECT_NEAR(m.spl.value, (2.0 / 3.0 + 1.0) / 3.0, 1e-12);
  EXPECT_LT(spl_expected.lo, 0.0);
  EXPECT_GT(spl_expected.hi, 1.0);
  EXPECT_EQ(m.spl.lo, 0.0);
  EXPECT_EQ(m.spl.hi, 1.0);

  // pooled 20 / 200, with the ratio estimator's interval: residuals 5 - 10, 0 - 5, 15 - 5
  // (x - 0.1 y), squares 25 + 25 + 100 = 150, over (n - 1) n = 6 and mean(y)^2 = (200 / 3)^2
  EXPECT_EQ(m.total_steps, 200);
  EXPECT_EQ(m.total_collisions, 20);
  const double half = 1.96 * std::sqrt(150.0 / 6.0) / (200.0 / 3.0);
  EXPECT_NEAR(half, 0.147, 1e-3);
  EXPECT_NEAR(m.collisions_per_step.value, 0.1, 1e-12);
  EXPECT_EQ(m.collisions_per_step.lo, 0.0) << "held at 0, not 0.1 - 0.147";
  EXPECT_NEAR(m.collisions_per_step.hi, 0.1 + half, 1e-12);
  // the SPL interval stays inside [0, 1]
  EXPECT_GE(m.spl.lo, 0.0);
  EXPECT_LE(m.spl.hi, 1.0);
}

TEST(CellMetrics, OnlyFailedEpisodesGiveNaN) {
  const CellMetrics m = cell_metrics({episode("rl", "dynamic", "failed", 0.0, 0.0, 0, 0)});
  EXPECT_EQ(m.episodes, 0);
  EXPECT_EQ(m.failed, 1);
  EXPECT_TRUE(std::isnan(m.spl.value));
  EXPECT_TRUE(std::isnan(m.success.value));
  EXPECT_TRUE(std::isnan(m.crash_rate.value));
  EXPECT_TRUE(std::isnan(m.collisions_per_step.value));
}

TEST(CellMetrics, ZeroStepEpisodesWeighNothingInTheRatio) {
  const CellMetrics m = cell_metrics({episode("rl", "static", "timeout", 2.0, 0.0, 0, 0),
                                      episode("rl", "static", "success", 2.0, 2.0, 40, 4)});
  EXPECT_EQ(m.episodes, 2);
  EXPECT_NEAR(m.success.value, 0.5, 1e-12);
  EXPECT_EQ(m.crash_rate.value, 0.0);
  // residuals 0 and 4 - 0.1 x 40 = 0: the pooled ratio fits both exactly
  EXPECT_NEAR(m.collisions_per_step.value, 0.1, 1e-12);
  EXPECT_NEAR(m.collisions_per_step.lo, 0.1, 1e-12);
  EXPECT_NEAR(m.collisions_per_step.hi, 0.1, 1e-12);
  // one episode alone: no interval
  const CellMetrics one = cell_metrics({episode("rl", "static", "success", 2.0, 2.0, 40, 4)});
  EXPECT_NEAR(one.collisions_per_step.value, 0.1, 1e-12);
  EXPECT_TRUE(std::isnan(one.collisions_per_step.lo));
  EXPECT_TRUE(std::isnan(one.spl.hi));
}

TEST(CellMetrics, NamesTheEpisodeWithoutAGeodesic) {
  records::EpisodeRecord bad = episode("heuristic", "static", "success", 0.0, 2.0, 10, 0);
  bad.set_episode(42);
  try {
    cell_metrics({bad});
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("episode 42"));
    EXPECT_THAT(e.what(), HasSubstr("heuristic"));
  }
}

TEST(Aggregate, GroupsByPolicyAndSceneType) {
  const Results r = aggregate({episode("ours", "static", "success", 2.0, 2.0, 10, 0),
                               episode("rl", "static", "crash", 2.0, 1.0, 10, 2),
                               episode("ours", "dynamic", "success", 2.0, 4.0, 10, 1),
                               episode("ours", "static", "crash", 2.0, 1.0, 10, 3)});
  ASSERT_EQ(r.size(), 2u);
  ASSERT_EQ(r.at("ours").size(), 2u);
  ASSERT_EQ(r.at("rl").size(), 1u);
  EXPECT_EQ(r.at("ours").at("static").episodes, 2);
  EXPECT_NEAR(r.at("ours").at("static").success.value, 0.5, 1e-12);
  EXPECT_NEAR(r.at("ours").at("dynamic").spl.value, 0.5, 1e-12);
  EXPECT_EQ(r.at("rl").at("static").crash_rate.value, 1.0);
}

// ---------------------------------------------------------------------------------------------

TEST(Paired, SignTestMatchesHandValues) {
  // 2 * sum_{i<=k} C(n, i) / 2^n
  EXPECT_NEAR(sign_test_p(4, 12), 2.0 * 794 / 4096, 1e-12);
  EXPECT_NEAR(sign_test_p(12 - 4, 12), 2.0 * 794 / 4096, 1e-12);  // symmetric
  EXPECT_NEAR(sign_test_p(5, 17), 2.0 * 9402 / 131072, 1e-12);
  EXPECT_NEAR(sign_test_p(0, 10), 2.0 / 1024, 1e-15);
  EXPECT_DOUBLE_EQ(sign_test_p(6, 12), 1.0);  // an even split: capped at 1
  EXPECT_DOUBLE_EQ(sign_test_p(0, 0), 1.0);
  EXPECT_THROW(sign_test_p(5, 3), std::invalid_argument);
  EXPECT_THROW(sign_test_p(-1, 2), std::invalid_argument);
}

TEST(Paired, PairsByTaskAndLeavesOutFailedOtherTypesAndEarlierAttempts) {
  auto run = [](const std::string& policy, const std::string& type, uint64_t seed, uint32_t task,
                const std::string& outcome) {
    records::EpisodeRecord r = episode(policy, type, outcome, 4.0, 5.0, 60, 0);
    r.set_scene_seed(seed);
    r.set_task(task);
    return r;
  };
  const std::vector<records::EpisodeRecord> recs = {
      run("a", "static", 1, 0, "success"),  run("b", "static", 1, 0, "crash"),
      run("a", "static", 1, 1, "success"),  run("b", "static", 1, 1, "success"),
      run("a", "static", 2, 0, "crash"),    run("b", "static", 2, 0, "success"),
      run("a", "static", 2, 1, "success"),  run("b", "static", 2, 1, "failed"),
      run("a", "static", 3, 0, "success"),  // b never ran it
      run("a", "dynamic", 1, 0, "success"), run("b", "dynamic", 1, 0, "crash"),
      run("a", "static", 1, 0, "timeout"),  // the same task again: the last record counts
  };
  const PairedComparison s = compare_paired(recs, "a", "b", "static");
  EXPECT_EQ(s.tasks, 3);
  EXPECT_EQ(s.both, 1);
  EXPECT_EQ(s.only_a, 0);
  EXPECT_EQ(s.only_b, 1);
  EXPECT_DOUBLE_EQ(s.p_value, 1.0);
  const PairedComparison d = compare_paired(recs, "a", "b", "dynamic");
  EXPECT_EQ(d.tasks, 1);
  EXPECT_EQ(d.only_a, 1);
  EXPECT_EQ(compare_paired(recs, "a", "c", "static").tasks, 0);
}

// with scene files used more than once (`--scenes`, fewer files than episodes) a seed and task
// repeat; the episode number keeps them apart
TEST(Paired, ASceneFileUsedTwiceGivesTwoTasks) {
  auto run = [](const std::string& policy, uint64_t number, const std::string& outcome) {
    records::EpisodeRecord r = episode(policy, "static", outcome, 4.0, 5.0, 60, 0);
    r.set_episode(number);
    r.set_scene_seed(7);
    r.set_task(0);
    return r;
  };
  const PairedComparison p = compare_paired(
      {run("a", 0, "success"), run("b", 0, "crash"), run("a", 1, "success"), run("b", 1, "crash")},
      "a", "b", "static");
  EXPECT_EQ(p.tasks, 2);
  EXPECT_EQ(p.only_a, 2);
}

TEST(ResultsJson, HasTheShapeAndWritesNaNAsNull) {
  Results results;
  CellMetrics measured;
  measured.episodes = 4;
  measured.spl = {0.5, 0.25, 0.75};
  measured.success = {0.75, 0.3, 0.95};
  measured.crash_rate = {0.0, 0.0, 0.49};
  measured.collisions_per_step = {0.125, 0.0625, 0.1875};
  results["ours"]["static"] = measured;
  results["ours"]["dynamic"] = cell_metrics({episode("ours", "dynamic", "failed", 0, 0, 0, 0),
                                             episode("ours", "dynamic", "failed", 0, 0, 0, 0)});
  results["base-nav"]["static"] = measured;

  const std::string json = results_json(results, "table2", "quadnav bench \"table2\"\t-j2");
  EXPECT_TRUE(json.starts_with("{"));
  EXPECT_THAT(json, HasSubstr("\"suite\": \"table2\""));
  EXPECT_THAT(json, HasSubstr(R"("command": "quadnav bench \"table2\"\t-j2")"));
  EXPECT_THAT(json, HasSubstr("\"policies\": {"));
  EXPECT_THAT(json, HasSubstr("\"spl\": 0.5, \"spl_ci95\": [0.25, 0.75]"));
  EXPECT_THAT(json, HasSubstr("\"success\": 0.75, \"success_ci95\": [0.3, 0.95]"));
  EXPECT_THAT(json, HasSubstr("\"crash_rate\": 0, \"crash_rate_ci95\": [0, 0.49]"));
  EXPECT_THAT(json, HasSubstr("\"collisions\": 0.125, \"collisions_ci95\": [0.0625, 0.1875]"));
  EXPECT_THAT(json, HasSubstr("\"episodes\": 4, \"failed\": 0"));
  // the all-failed cell
  EXPECT_THAT(json, HasSubstr("\"spl\": null, \"spl_ci95\": [null, null]"));
  EXPECT_THAT(json, HasSubstr("\"collisions\": null, \"collisions_ci95\": [null, null]"));
  EXPECT_THAT(json, HasSubstr("\"episodes\": 0, \"failed\": 2"));
  EXPECT_THAT(json, Not(HasSubstr("nan")));

  // keys in map order: base-nav before ours, dynamic before static
  EXPECT_LT(json.find("\"base-nav\": {"), json.find("\"ours\": {"));
  const auto ours = json.find("\"ours\": {");
  EXPECT_LT(json.find("\"dynamic\": {", ours), json.find("\"static\": {", ours));
  EXPECT_EQ(count(json, '{'), count(json, '}'));
  EXPECT_EQ(count(json, '['), count(json, ']'));
  // no trailing commas
  EXPECT_THAT(json, Not(HasSubstr(",\n}")));
  EXPECT_THAT(json, Not(HasSubstr(",\n  }")));
}

TEST(ResultsJson, EmptyResultsAreAnEmptyObject) {
  const std::string json = results_json({}, "x", "y");
  EXPECT_THAT(json, HasSubstr("\"policies\": {}"));
  EXPECT_EQ(count(json, '{'), count(json, '}'));
}

TEST(JsonString, EscapesQuotesBackslashesAndControls) {
  EXPECT_EQ(json_string("plain"), "\"plain\"");
  EXPECT_EQ(json_string("a\"b\\c"), R"("a\"b\\c")");
  EXPECT_EQ(json_string("l1\nl2\r\t"), R"("l1\nl2\r\t")");
  EXPECT_EQ(json_string(std::string("\x01", 1)), R"("\u0001")");
  EXPECT_EQ(json_string("\xc2\xb1"), "\"\xc2\xb1\"");  // UTF-8 as it is
}

// ---------------------------------------------------------------------------------------------

TEST(PaperTables, HoldThePapersNumbers) {
  const PaperTable* t2 = paper_table("table2");
  ASSERT_NE(t2, nullptr);
  EXPECT_EQ(paper_value(*t2, "static", "ours", 0), 0.65);
  EXPECT_EQ(paper_value(*t2, "dynamic", "heuristic", 2), 0.51);
  const PaperTable* t3 = paper_table("table3");
  ASSERT_NE(t3, nullptr);
  EXPECT_EQ(paper_value(*t3, "dynamic", "base-nav", 2), 0.6);
  EXPECT_EQ(t3->columns[1].metric, Metric::kCrashRate);
  const PaperTable* t4 = paper_table("table4");
  ASSERT_NE(t4, nullptr);
  EXPECT_EQ(paper_value(*t4, "", "n1500", 2), 0.79);
  EXPECT_EQ(paper_value(*t4, "", "n900", 0), 0.79);
  EXPECT_EQ(paper_value(*t4, "", "n900", 3), 0.18);
  const PaperTable* ablation = paper_table("ablation-cameras");
  ASSERT_NE(ablation, nullptr);
  EXPECT_TRUE(ablation->paper.empty());
  EXPECT_EQ(paper_table("nonsense"), nullptr);
}

// ---------------------------------------------------------------------------------------------

// a 6 x 4 m room with a wall, a chair leg and a YCB object
sim::Scene small_scene() {
  sim::Scene s;
  s.bounds_min_m = {0.0, 0.0};
  s.bounds_max_m = {6.0, 4.0};
  sim::SceneObject wall;
  wall.name = "wall_0";
  wall.kind = "wall";
  wall.size_m = {6.0, 0.1, 1.0};
  wall.position_m = {3.0, 0.05, 0.5};
  sim::SceneObject chair;
  chair.name = "chair_0_seat";
  chair.kind = "chair";
  chair.size_m = {0.5, 0.5, 0.45};
  chair.position_m = {2.0, 2.5, 0.4};
  chair.yaw_rad = 0.4;
  sim::SceneObject can;
  can.name = "ycb_can_0";
  can.kind = "ycb_tomato_soup_can";
  can.shape = sim::Shape::kCylinder;
  can.size_m = {0.07, 0.07, 0.1};
  can.position_m = {3.5, 1.5, 0.05};
  s.objects = {wall, chair, can};
  return s;
}

// runs of `policies` in both scene types, seeds 7 and 8, with a straight trajectory each
std::vector<records::EpisodeRecord> benchmark_episodes(const std::vector<std::string>& policies,
                                                       const std::vector<std::string>& scenes) {
  std::vector<records::EpisodeRecord> out;
  for (uint64_t seed : {7u, 8u})
    for (const std::string& scene : scenes)
      for (size_t p = 0; p < policies.size(); ++p) {
        const bool ok = (seed + p) % 2 == 0;
        records::EpisodeRecord r =
            episode(policies[p], scene, ok ? "success" : "crash", 4.0, 5.0, 60, 3);
        r.set_episode(seed - 7);  // numbered within its policy and scene type, as the bench does
        r.set_scene_seed(seed);
        r.set_task(0);
        r.set_start_x(1.0);
        r.set_start_y(1.0);
        r.set_goal_x(5.0);
        r.set_goal_y(3.0);
        for (int k = 0; k <= 10; ++k) {
          r.add_trajectory_xy(static_cast<float>(1.0 + 0.4 * k));
          r.add_trajectory_xy(static_cast<float>(1.0 + 0.2 * k + 0.1 * static_cast<double>(p)));
        }
        out.push_back(r);
      }
  return out;
}

ReportInput report_input(const std::string& suite, const std::vector<std::string>& policies,
                         const std::vector<std::string>& scenes, const fs::path& dir) {
  ReportInput in;
  in.suite = suite;
  in.command = "quadnav bench " + suite;
  in.date_utc = "2026-12-20T10:00:00Z";
  in.episodes = benchmark_episodes(policies, scenes);
  in.results = aggregate(in.episodes);
  in.out_dir = dir.string();
  in.notes = {{"scenes", "held-out test seeds"}};
  in.scene_of = [](const records::EpisodeRecord&) { return std::optional(small_scene()); };
  return in;
}

TEST(BodyParts, LinksNameTheFeetTheTrunkAndTheRestOfTheLegs) {
  EXPECT_EQ(body_part("FR_foot"), BodyPart::kFoot);
  EXPECT_EQ(body_part("HL_foot"), BodyPart::kFoot);
  EXPECT_EQ(body_part("trunk"), BodyPart::kTrunk);
  EXPECT_EQ(body_part("FL_shank"), BodyPart::kLeg);
  EXPECT_EQ(body_part("HR_abad_link"), BodyPart::kLeg);
  EXPECT_EQ(body_part("foot"), BodyPart::kLeg);  // no leg prefix: not one of the toe spheres
}

TEST(WriteReport, CollisionsByBodyPartWhenEveryRecordNamesItsLinks) {
  TempDir tmp;
  const fs::path dir = tmp.path() / "report";
  ReportInput in = report_input("table2", {"ours", "base-nav"}, {"static"}, dir);
  for (records::EpisodeRecord& r : in.episodes) {
    r.set_collisions(4);
    r.set_steps(100);
    for (const char* c :
         {"FR_foot:banana_0", "HL_foot:wall_0", "FL_shank:banana_0", "trunk:chair_0_seat"}) {
      r.add_collision_contacts(c);
    }
  }
  // one base-nav record lacks a link: its cell is left out, not counted short
  in.episodes.back().set_collisions(5);
  // the banana is a small object the robot could step over; the wall is not
  in.scene_of = [](const records::EpisodeRecord&) {
    sim::Scene s = small_scene();
    sim::SceneObject banana;
    banana.name = "banana_0";
    banana.kind = "ycb_banana";
    banana.steppable = true;
    s.objects.push_back(banana);
    return std::optional(s);
  };
  ASSERT_EQ(in.episodes.back().policy(), "base-nav");
  in.results = aggregate(in.episodes);
  write_report(in);

  const std::string md = read_text(dir / "report.md");
  EXPECT_THAT(md, HasSubstr("## Where the robot touched"));
  // feet 4 (2 on the banana), legs 2, trunk 2 over 200 steps
  EXPECT_THAT(md,
              HasSubstr("| static | ours | 2 | 4 (0.020) | 2 (0.010) | 2 (0.010) | 2 (0.010) |"));
  EXPECT_EQ(line_starting(md, "| static | base-nav | 2 |"), "") << md;
  const std::vector<std::string> csv = lines_of(read_text(dir / "episodes.csv"));
  ASSERT_EQ(csv.size(), in.episodes.size() + 1);
  EXPECT_THAT(csv[1], ::testing::EndsWith(",2,1,1"));
  EXPECT_THAT(csv.back(), ::testing::EndsWith(",,,"));

  // without the scenes the steppable count is not guessed
  in.scene_of = nullptr;
  write_report(in);
  EXPECT_THAT(read_text(dir / "report.md"), HasSubstr("| static | ours | 2 | 4 (0.020) | - |"));
}

TEST(WriteReport, Table2FilesAndPaperNumbers) {
  TempDir tmp;
  const fs::path dir = tmp.path() / "report";
  ReportInput in = report_input("table2", {"ours", "base-nav"}, {"static", "dynamic"}, dir);
  in.episodes.push_back(episode("ours", "static", "failed", 0.0, 0.0, 0, 0));
  in.results = aggregate(in.episodes);
  write_report(in);

  for (const char* name : {"results.json", "report.md", "metrics.png", "trajectories_static.png",
                           "trajectories_dynamic.png"})
    EXPECT_TRUE(fs::exists(dir / name)) << name;
  EXPECT_EQ(read_text(dir / "results.json"), results_json(in.results, in.suite, in.command));
  EXPECT_TRUE(is_png(dir / "metrics.png"));
  EXPECT_TRUE(is_png(dir / "trajectories_static.png"));
  EXPECT_TRUE(is_png(dir / "trajectories_dynamic.png"));

  const std::string md = read_text(dir / "report.md");
  // ours succeeds on seed 8, base-nav on seed 7: one task each alone, per scene type
  EXPECT_THAT(md, HasSubstr("## Paired by task, against base-nav"));
  EXPECT_THAT(md, HasSubstr("| static | ours | 2 | 0 | 1 | 1 | 1.00 |"));
  EXPECT_THAT(md, HasSubstr("| dynamic | ours | 2 | 0 | 1 | 1 | 1.00 |"));
  const std::vector<std::string> csv = lines_of(read_text(dir / "episodes.csv"));
  ASSERT_EQ(csv.size(), in.episodes.size() + 1);
  EXPECT_EQ(csv[0],
            "episode,policy,scene_type,scene_seed,task,outcome,reason,spl,geodesic_m,path_m,"
            "steps,collisions,falls,duration_s,wall_s,worker,attempt,collisions_feet,"
            "collisions_legs,collisions_trunk");
  EXPECT_THAT(csv[1], HasSubstr(",ours,static,7,0,"));
  EXPECT_THAT(md, HasSubstr("2026-12-20T10:00:00Z"));
  EXPECT_THAT(md, HasSubstr("quadnav bench table2"));
  EXPECT_THAT(md, HasSubstr("| Obstacles | Policy | SPL | Success | Collisions |"));
  const std::string ours_static = line_starting(md, "| static | ours |");
  ASSERT_FALSE(ours_static.empty()) << md;
  const std::vector<std::string> cells = cells_of(ours_static);
  ASSERT_EQ(cells.size(), 5u) << ours_static;
  EXPECT_THAT(cells[2], HasSubstr("(0.65)"));  // SPL
  // the interval's ends, as Wilson intervals are not symmetric
  EXPECT_THAT(cells[2], MatchesRegex("[0-9][.][0-9]{2} [[][0-9][.][0-9]{2}, [0-9][.][0-9]{2}[]] "
                                     "[(]0[.]65[)]"));
  EXPECT_THAT(cells[3], HasSubstr("(0.72)"));  // Success
  EXPECT_THAT(cells[4], HasSubstr("(0.35)"));  // Collisions
  EXPECT_THAT(line_starting(md, "| dynamic | base-nav |"), HasSubstr("(0.26)"));
  // the paper's order: base-nav before ours, static before dynamic; absent policies left out
  EXPECT_LT(md.find("| static | base-nav |"), md.find("| static | ours |"));
  EXPECT_LT(md.find("| static | ours |"), md.find("| dynamic | base-nav |"));
  EXPECT_THAT(md, Not(HasSubstr("| heuristic |")));
  EXPECT_THAT(md, HasSubstr("ours, static obstacles: 2 episodes run, 1 could not be run"));
  EXPECT_THAT(md, HasSubstr("- scenes: held-out test seeds"));
  EXPECT_THAT(md, HasSubstr("(trajectories_static.png)"));
}

TEST(EpisodesCsv, QuotesTextThatHoldsACommaOrAQuote) {
  records::EpisodeRecord r = episode("ours", "static", "crash", 4.0, 5.0, 60, 3);
  r.set_reason("stuck, against \"the\" sofa");
  const std::vector<std::string> csv = lines_of(episodes_csv({r}));
  ASSERT_EQ(csv.size(), 2u);
  EXPECT_THAT(
      csv[1],
      HasSubstr(",ours,static,0,0,crash,\"stuck, against \"\"the\"\" sofa\",0.99,4,5,60,3,"));
}

TEST(WriteReport, Table4RowsPerPolicyWithThePapersNumbers) {
  TempDir tmp;
  write_report(report_input("table4", {"n100", "n900"}, {"static", "dynamic"}, tmp.path()));
  const std::string md = read_text(tmp.path() / "report.md");
  EXPECT_THAT(md, HasSubstr("| Policy | Static Success | Static Collisions | Dynamic Success | "
                            "Dynamic Collisions |"));
  const std::vector<std::string> n100 = cells_of(line_starting(md, "| n100 |"));
  ASSERT_EQ(n100.size(), 5u);
  EXPECT_THAT(n100[1], HasSubstr("(0.19)"));
  EXPECT_THAT(n100[2], HasSubstr("(0.66)"));
  EXPECT_THAT(n100[4], HasSubstr("(0.59)"));
  const std::vector<std::string> n900 = cells_of(line_starting(md, "| n900 |"));
  ASSERT_EQ(n900.size(), 5u);
  EXPECT_THAT(n900[1], HasSubstr("(0.79)"));
  EXPECT_THAT(n900[4], HasSubstr("(0.18)"));
  EXPECT_THAT(md, Not(HasSubstr("does not give the n = 900 row")));
  EXPECT_TRUE(is_png(tmp.path() / "metrics.png"));
}

TEST(WriteReport, AblationHasNoPaperNumbers) {
  TempDir tmp;
  write_report(
      report_input("ablation-cameras", {"front-only", "foothold-front"}, {"static"}, tmp.path()));
  const std::string md = read_text(tmp.path() / "report.md");
  const std::string row = line_starting(md, "| static | front-only |");
  ASSERT_FALSE(row.empty()) << md;
  EXPECT_THAT(row, Not(HasSubstr("(")));
  EXPECT_THAT(md, HasSubstr("bar chart"));
  EXPECT_LT(md.find("| static | front-only |"), md.find("| static | foothold-front |"));
}

TEST(WriteReport, UnknownSuiteGetsEveryMetric) {
  TempDir tmp;
  write_report(report_input("smoke", {"ours"}, {"static"}, tmp.path()));
  const std::string md = read_text(tmp.path() / "report.md");
  EXPECT_THAT(md, HasSubstr("| Obstacles | Policy | SPL | Success | Crashes | Collisions |"));
  EXPECT_EQ(cells_of(line_starting(md, "| static | ours |")).size(), 6u);
}

TEST(WriteReport, NoSceneNoTrajectoryPlot) {
  TempDir tmp;
  ReportInput in = report_input("table3", {"ours", "rl"}, {"static"}, tmp.path());
  in.scene_of = [](const records::EpisodeRecord&) { return std::optional<sim::Scene>(); };
  write_report(in);
  EXPECT_TRUE(is_png(tmp.path() / "metrics.png"));
  EXPECT_FALSE(fs::exists(tmp.path() / "trajectories_static.png"));
  EXPECT_THAT(read_text(tmp.path() / "report.md"), HasSubstr("| Success | Crashes | Collisions |"));
}

TEST(WriteReport, NamesThePathItCannotWrite) {
  TempDir tmp;
  const fs::path blocker = tmp.path() / "a_file";
  { std::ofstream(blocker) << "x"; }
  const fs::path dir = blocker / "report";
  try {
    write_report(report_input("table2", {"ours"}, {"static"}, dir));
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr(dir.string()));
  }
}

TEST(WorkerSummary, RatesEachWorkerAndFlagsOneThatCrawls) {
  auto ran = [](uint32_t worker, double sim_s, double wall_s, const std::string& outcome) {
    records::EpisodeRecord r = episode("ours", "static", outcome, 5.0, 5.0, 100, 0);
    r.set_worker(worker);
    r.set_duration_s(sim_s);
    r.set_wall_s(wall_s);
    return r;
  };
  EXPECT_EQ(worker_summary({}, "/out"), "");
  // two workers at about the same rate; a failed episode's times are left out of the rate
  const std::string even =
      worker_summary({ran(0, 20.0, 1.0, "success"), ran(1, 30.0, 2.0, "crash"),
                      ran(1, 15.0, 0.5, "success"), ran(0, 1.0, 50.0, "failed")},
                     "/out");
  EXPECT_EQ(even, "workers: 0: 2 episodes at 20.0 sim s per wall s; 1: 2 at 18.0\n");
  // worker 2 at 1 sim s per wall s against the others' 20: named, with its log folder
  const std::string crawl = worker_summary(
      {ran(0, 20.0, 1.0, "success"), ran(1, 40.0, 2.0, "success"), ran(2, 10.0, 10.0, "timeout")},
      "/out");
  EXPECT_THAT(crawl, HasSubstr("; 2: 1 at 1.0\n"));
  EXPECT_THAT(crawl, HasSubstr("warning: worker 2 ran at 1.0 sim s per wall s, under half the "
                               "others' 20.0: its services' logs are in /out/workers/2\n"));
  EXPECT_THAT(crawl, Not(HasSubstr("worker 0 ran")));
  // one worker: nothing to compare with
  EXPECT_THAT(worker_summary({ran(0, 1.0, 10.0, "success")}, "/out"), Not(HasSubstr("warning")));
}

}  // namespace
}  // namespace quadnav::orchestrator

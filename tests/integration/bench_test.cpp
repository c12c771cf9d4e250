// `quadnav bench` end to end over loopback DDS: real sim, controller and perception processes,
// episodes recorded, a report written; a killed worker costs a retry, not an episode; a rerun
// resumes; bad input is refused with nothing lost.

#include <gtest/gtest.h>
#include <signal.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <thread>

#include "quadnav/services/record_file.hpp"
#include "records.pb.h"
#include "test_support.hpp"

namespace quadnav {
namespace {

namespace fs = std::filesystem;
using testing::run_command;

std::vector<records::EpisodeRecord> episodes_in(const fs::path& out) {
  return records::read_all<records::EpisodeRecord>((out / "episodes.qnrec").string(),
                                                   records::kEpisodes);
}

std::vector<std::string> bench_args(const fs::path& out, uint32_t first_domain, int episodes,
                                    const std::string& suite = "ablation-cameras") {
  // scene 2001 task 0: a short, reachable goal keeps the episodes to seconds
  return {QUADNAV_EXE,  "bench",          "--suite",
          suite,        "--episodes",     std::to_string(episodes),
          "--seeds",    "1003",           "--out",
          out.string(), "--first-domain", std::to_string(first_domain)};
}

TEST(Bench, TwoEpisodesEndToEndWriteRecordsAndAReport) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "bench";
  std::string output;
  const int code = run_command(bench_args(out, testing::domains::kBenchFirst, 1), &output, {},
                               std::chrono::seconds(300));
  ASSERT_EQ(code, 0) << output;
  const auto eps = episodes_in(out);
  ASSERT_EQ(eps.size(), 2u);
  for (const auto& e : eps) {
    EXPECT_NE(e.outcome(), "failed") << e.reason();
    EXPECT_GT(e.steps(), 0u);
    EXPECT_GT(e.trajectory_xy_size(), 2);
    EXPECT_GT(e.geodesic_m(), 0.0);
    // every collision names the robot link that touched and what it touched
    EXPECT_EQ(static_cast<uint32_t>(e.collision_contacts_size()), e.collisions());
    for (const std::string& c : e.collision_contacts()) {
      EXPECT_NE(c.find(':'), std::string::npos) << c;
    }
  }
  const std::string json = testing::read_text(out / "results.json");
  EXPECT_NE(json.find("\"front-only\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"foothold-front\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"static\""), std::string::npos) << json;
  EXPECT_TRUE(fs::exists(out / "report.md"));
  EXPECT_TRUE(fs::exists(out / "metrics.png"));
  EXPECT_NE(output.find("report:"), std::string::npos) << output;
  EXPECT_NE(output.find("workers: 0: 2 episodes at "), std::string::npos) << output;
  // nothing was killed, so every command that took effect is in the record (a reader made
  // too late for an episode's first samples once lost some)
  EXPECT_EQ(output.find("never reached"), std::string::npos) << output;
}

TEST(Bench, AKilledWorkerCostsARetryAndARerunResumes) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "bench";
  std::string output;
  auto args = bench_args(out, testing::domains::kBenchFirst + 4, 2);
  auto killing = args;
  killing.insert(killing.end(), {"--kill-worker-after", "1"});
  ASSERT_EQ(run_command(killing, &output, {}, std::chrono::seconds(400)), 0) << output;
  const auto eps = episodes_in(out);
  ASSERT_EQ(eps.size(), 4u) << output;
  int retried = 0;
  for (const auto& e : eps) {
    EXPECT_NE(e.outcome(), "failed") << e.reason();
    retried += e.attempt() == 2 ? 1 : 0;
  }
  EXPECT_EQ(retried, 1) << output;
  EXPECT_NE(output.find("retrying once"), std::string::npos) << output;
  // everything recorded: a rerun has nothing to do and keeps the records
  ASSERT_EQ(run_command(args, &output, {}, std::chrono::seconds(120)), 0) << output;
  EXPECT_NE(output.find("(4 recorded, 0 to run)"), std::string::npos) << output;
  EXPECT_EQ(episodes_in(out).size(), 4u);
  // a smaller run reports its own episodes and keeps the others in the file
  auto fewer = bench_args(out, testing::domains::kBenchFirst + 4, 1);
  ASSERT_EQ(run_command(fewer, &output, {}, std::chrono::seconds(120)), 0) << output;
  EXPECT_NE(output.find("(2 recorded, 0 to run)"), std::string::npos) << output;
  EXPECT_NE(output.find("2 of the 4 records"), std::string::npos) << output;
  EXPECT_NE(testing::read_text(out / "results.json").find("\"episodes\": 1"), std::string::npos)
      << testing::read_text(out / "results.json");
  EXPECT_EQ(episodes_in(out).size(), 4u);
  // a larger one runs only the episodes it adds: episode 2 of each policy
  auto more = bench_args(out, testing::domains::kBenchFirst + 4, 3);
  ASSERT_EQ(run_command(more, &output, {}, std::chrono::seconds(300)), 0) << output;
  EXPECT_NE(output.find("(4 recorded, 2 to run)"), std::string::npos) << output;
  const auto all = episodes_in(out);
  ASSERT_EQ(all.size(), 6u) << output;
  std::set<std::string> keys;
  for (const auto& e : all) {
    keys.insert(e.policy() + "/" + std::to_string(e.episode()));
    EXPECT_EQ(e.noise_seed(), 7919 * e.episode() + 1) << "episode i walks noise seed i";
  }
  EXPECT_EQ(keys.size(), 6u) << "an episode was run twice";
  EXPECT_TRUE(keys.count("front-only/2") && keys.count("foothold-front/2")) << output;
  // an episode recorded as failed fails every rerun until --retry-failed runs it again
  {
    records::EpisodeRecord failed = all.front();
    failed.set_outcome("failed");
    failed.set_reason("worker 0 failed (attempt 2): made up by the test");
    auto w = records::RecordWriter::open((out / "episodes.qnrec").string(), records::kEpisodes);
    w.append(failed);
    w.close();
  }
  ASSERT_EQ(run_command(more, &output, {}, std::chrono::seconds(120)), 1) << output;
  EXPECT_NE(output.find("(6 recorded, 0 to run)"), std::string::npos) << output;
  EXPECT_NE(output.find("1 episode(s) failed"), std::string::npos) << output;
  EXPECT_NE(output.find("--retry-failed"), std::string::npos) << output;
  auto retry = more;
  retry.push_back("--retry-failed");
  ASSERT_EQ(run_command(retry, &output, {}, std::chrono::seconds(300)), 0) << output;
  EXPECT_NE(output.find("(5 recorded, 1 to run)"), std::string::npos) << output;
  EXPECT_EQ(episodes_in(out).size(), 8u) << "the failed record is kept, its retry added";
  EXPECT_EQ(episodes_in(out).back().outcome() == "failed", false);
  // other scenes are another experiment: refused, the records kept
  auto other = bench_args(out, testing::domains::kBenchFirst + 4, 3);
  other[7] = "1004";  // --seeds
  EXPECT_EQ(run_command(other, &output), 2) << output;
  EXPECT_NE(output.find("holds episodes on other scenes (scenes: seeds 1003)"), std::string::npos)
      << output;
  EXPECT_EQ(episodes_in(out).size(), 8u);
  // so are other checkpoints: each record names what its perception_service loaded, and
  // another foothold_policy.pt for the policy that loaded one is refused, the records kept
  bool named = false;
  for (const auto& e : episodes_in(out)) {
    if (e.outcome() == "failed") continue;
    ASSERT_GE(e.checkpoints_size(), 1) << e.policy();
    EXPECT_EQ(e.checkpoints(0).rfind("nav_policy.pt=", 0), 0u) << e.checkpoints(0);
    if (e.policy() == "foothold-front") {
      ASSERT_EQ(e.checkpoints_size(), 2);
      EXPECT_EQ(e.checkpoints(1).rfind("foothold_policy.pt=", 0), 0u) << e.checkpoints(1);
      named = true;
    }
  }
  EXPECT_TRUE(named);
  const fs::path shipped =
      fs::path(QUADNAV_EXE).parent_path().parent_path() / "share" / "quadnav" / "models";
  const fs::path swapped = dir.path() / "swapped";
  fs::create_directories(swapped);
  fs::copy_file(shipped / "nav_policy.pt", swapped / "nav_policy.pt");
  fs::copy_file(shipped / "foothold_n100.pt", swapped / "foothold_policy.pt");
  auto other_net = bench_args(out, testing::domains::kBenchFirst + 4, 3);
  other_net.insert(other_net.end(), {"--models", swapped.string()});
  EXPECT_EQ(run_command(other_net, &output), 2) << output;
  EXPECT_NE(output.find("holds episodes of 'foothold-front' run with another foothold_policy.pt ("),
            std::string::npos)
      << output;
  EXPECT_EQ(episodes_in(out).size(), 8u);
  // front-only loads no foothold net: with the same navigation policy it runs on
  auto front_only = other_net;
  front_only.insert(front_only.end(), {"--policy", "front-only"});
  ASSERT_EQ(run_command(front_only, &output, {}, std::chrono::seconds(120)), 0) << output;
  EXPECT_NE(output.find("(3 recorded, 0 to run)"), std::string::npos) << output;
  // the report's "Rerun with" names every command that ran on the folder, each once
  const std::string commands = testing::read_text(out / "commands.txt");
  std::set<std::string> seen;
  std::istringstream lines(commands);
  for (std::string line; std::getline(lines, line);) {
    EXPECT_TRUE(seen.insert(line).second) << "twice: " << line;
  }
  EXPECT_GE(seen.size(), 3u) << commands;
  const std::string report = testing::read_text(out / "report.md");
  EXPECT_NE(report.find("--episodes 1 "), std::string::npos) << report;
  EXPECT_NE(report.find("--policy front-only"), std::string::npos) << report;
  EXPECT_NE(report.find("- settings: sim actuation_delay_ticks 1, perception nav_unstick off"),
            std::string::npos)
      << report;
}

TEST(Bench, BadInputIsRefusedAndKeepsWhatIsRecorded) {
  testing::TempDir dir;
  std::string output;
  EXPECT_EQ(
      run_command({QUADNAV_EXE, "bench", "--suite", "table9", "--out", (dir.path() / "x").string()},
                  &output),
      2);
  EXPECT_NE(output.find("unknown suite 'table9'"), std::string::npos) << output;
  const fs::path scene = dir.path() / "bad.yaml";
  std::ofstream(scene) << "format: quadnav-scene-1\nseed: [oops\n";
  EXPECT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--scenes", scene.string(),
                         "--out", (dir.path() / "y").string()},
                        &output),
            2);
  EXPECT_NE(output.find("bad.yaml"), std::string::npos) << output;
  // the same scene file twice would count as two samples; files and seeds are two sources
  const fs::path good = dir.path() / "good.yaml";
  ASSERT_EQ(
      run_command({QUADNAV_EXE, "scenes", "generate", "--seed", "1003", "--out", good.string()},
                  &output),
      0)
      << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--scenes", good.string(),
                         (dir.path() / "." / "good.yaml").string(), "--out",
                         (dir.path() / "twice").string()},
                        &output),
            2);
  EXPECT_NE(output.find("twice"), std::string::npos) << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--scenes", good.string(),
                         "--seeds", "7", "--out", (dir.path() / "both").string()},
                        &output),
            2);
  EXPECT_NE(output.find("excludes"), std::string::npos) << output;
  EXPECT_FALSE(fs::exists(dir.path() / "twice"));
  // so would a seed given twice
  EXPECT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--seeds", "7", "8", "7",
                         "--out", (dir.path() / "seeds").string()},
                        &output),
            2);
  EXPECT_NE(output.find("--seeds gives 7 twice (positions 1 and 3)"), std::string::npos) << output;
  EXPECT_FALSE(fs::exists(dir.path() / "seeds"));
  // a folder that holds another suite's results
  fs::create_directories(dir.path() / "z");
  std::ofstream(dir.path() / "z" / "suite.txt") << "table3\n";
  EXPECT_EQ(
      run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--out", (dir.path() / "z").string()},
                  &output),
      2);
  EXPECT_NE(output.find("holds results of suite 'table3'"), std::string::npos) << output;
  EXPECT_EQ(testing::read_text(dir.path() / "z" / "suite.txt"), "table3\n");
  // --models DIR: each chosen policy's files are checked before a worker starts, and only those
  const fs::path models = dir.path() / "models";
  fs::create_directories(models);
  auto bench_with_models = [&](const std::string& policy) {
    return run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--policy", policy, "--models",
                        models.string(), "--out", (dir.path() / ("m_" + policy)).string()},
                       &output);
  };
  EXPECT_EQ(bench_with_models("ours"), 2);
  EXPECT_NE(output.find("policy 'ours' needs " + (models / "nav_policy.pt").string()),
            std::string::npos)
      << output;
  std::ofstream(models / "nav_policy.pt") << "only its presence is checked here";
  EXPECT_EQ(bench_with_models("ours"), 2);
  EXPECT_NE(output.find("needs " + (models / "foothold_policy.pt").string() +
                        ": train it with `quadnav train foothold`"),
            std::string::npos)
      << output;
  EXPECT_EQ(output.find("foothold_rl.pt"), std::string::npos) << "rl was not chosen: " << output;
  EXPECT_EQ(bench_with_models("rl"), 2);
  EXPECT_NE(output.find("policy 'rl' needs " + (models / "foothold_rl.pt").string()),
            std::string::npos)
      << output;
  EXPECT_FALSE(fs::exists(dir.path() / "m_ours" / "episodes.qnrec"));
  // an --out that is a file; DDS domains past 232
  std::ofstream(dir.path() / "file") << "not a folder";
  EXPECT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--out",
                         (dir.path() / "file").string()},
                        &output),
            2);
  EXPECT_NE(output.find("is a file, not a folder"), std::string::npos) << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--first-domain", "200",
                         "--workers", "40", "--out", (dir.path() / "d").string()},
                        &output),
            2);
  EXPECT_NE(output.find("reaches DDS domain 239"), std::string::npos) << output;
  // scene files: none for table4's straight paths; a static one fits only the static row
  const fs::path room = dir.path() / "room.yaml";
  ASSERT_EQ(
      run_command({QUADNAV_EXE, "scenes", "generate", "--seed", "1003", "--out", room.string()},
                  &output),
      0)
      << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table4", "--scenes", room.string(),
                         "--out", (dir.path() / "t4").string()},
                        &output),
            2);
  EXPECT_NE(output.find("--scenes does not apply"), std::string::npos) << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--scenes", room.string(),
                         "--out", (dir.path() / "t2").string()},
                        &output),
            2);
  EXPECT_NE(output.find("room.yaml: a static scene, and the 'dynamic' row of suite table2"),
            std::string::npos)
      << output;
  // with --scene-type static it is taken (and the run stops at the next check, the domains)
  EXPECT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--scenes", room.string(),
                         "--scene-type", "static", "--first-domain", "200", "--workers", "40",
                         "--out", (dir.path() / "t2").string()},
                        &output),
            2);
  EXPECT_NE(output.find("reaches DDS domain"), std::string::npos) << output;
  // a scene without the shortest path SPL is scored on
  std::string text = testing::read_text(room);
  const size_t at = text.find("geodesic_m:");
  ASSERT_NE(at, std::string::npos) << text;
  text.erase(at, text.find('\n', at) - at + 1);
  const fs::path pathless = dir.path() / "pathless.yaml";
  std::ofstream(pathless) << text;
  EXPECT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--scenes", pathless.string(),
                         "--scene-type", "static", "--out", (dir.path() / "t2p").string()},
                        &output),
            2);
  EXPECT_NE(output.find("pathless.yaml: no geodesic_m"), std::string::npos) << output;
  // a folder whose records are another suite's, or numbered by an older quadnav bench
  auto folder_with = [&](const std::string& name, const std::string& suite,
                         const std::string& marker) {
    const fs::path f = dir.path() / name;
    fs::create_directories(f);
    if (!marker.empty()) std::ofstream(f / "suite.txt") << marker;
    records::EpisodeRecord r;
    r.set_suite(suite);
    r.set_policy("ours");
    r.set_scene_type("static");
    r.set_outcome("success");
    auto w = records::RecordWriter::open((f / "episodes.qnrec").string(), records::kEpisodes);
    w.append(r);
    w.close();
    return f;
  };
  const fs::path foreign = folder_with("foreign", "table3", "");
  EXPECT_EQ(
      run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--out", foreign.string()}, &output),
      2);
  EXPECT_NE(output.find("holds an episode of suite 'table3'"), std::string::npos) << output;
  EXPECT_EQ(episodes_in(foreign).size(), 1u);
  // this suite's episodes without the suite.txt that says what they were run on
  const fs::path unmarked = folder_with("unmarked", "table2", "");
  EXPECT_EQ(
      run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--out", unmarked.string()}, &output),
      2);
  EXPECT_NE(output.find("holds 1 episode but no suite.txt"), std::string::npos) << output;
  EXPECT_EQ(episodes_in(unmarked).size(), 1u);
  EXPECT_FALSE(fs::exists(unmarked / "suite.txt"));
  const fs::path older = folder_with("older", "table2", "table2\n");
  EXPECT_EQ(
      run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--out", older.string()}, &output),
      2);
  EXPECT_NE(output.find("written by an older quadnav bench"), std::string::npos) << output;
  EXPECT_EQ(episodes_in(older).size(), 1u);
  EXPECT_EQ(testing::read_text(older / "suite.txt"), "table2\n");
  // one recorded before a change that makes episodes play out differently (no revision line:
  // before people stopped at the robot), on the same scenes
  const std::string before_revision = "table2\nscenes: seeds 2000 2001 2002 2003 2004\n";
  const fs::path stale = folder_with("stale", "table2", before_revision);
  EXPECT_EQ(
      run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--out", stale.string()}, &output),
      2);
  EXPECT_NE(output.find("holds episodes run by a quadnav whose episodes play out differently "
                        "(no episode revision"),
            std::string::npos)
      << output;
  EXPECT_EQ(episodes_in(stale).size(), 1u);
  EXPECT_EQ(testing::read_text(stale / "suite.txt"), before_revision);
  // one run with the sims' actuation delay at 0: a rerun must ask for 0 too
  const std::string serial =
      "table2\nscenes: seeds 2000 2001 2002 2003 2004\nepisode revision: 7\n"  // kEpisodeRevision
      "actuation delay ticks: 0\n";
  const fs::path delayed = folder_with("delayed", "table2", serial);
  EXPECT_EQ(
      run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--out", delayed.string()}, &output),
      2);
  EXPECT_NE(output.find("holds episodes run with the sim's actuation_delay_ticks 0, and this "
                        "command asks for 1"),
            std::string::npos)
      << output;
  EXPECT_EQ(episodes_in(delayed).size(), 1u);
  EXPECT_EQ(testing::read_text(delayed / "suite.txt"), serial);
  EXPECT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--actuation-delay-ticks", "2",
                         "--out", (dir.path() / "two").string()},
                        &output),
            2);
  EXPECT_NE(output.find("--actuation-delay-ticks"), std::string::npos) << output;
  // one run with perception's nav_unstick hold: a rerun must ask for hold too (a folder
  // written before the option holds off, the policy's own commands)
  const std::string held =
      "table2\nscenes: seeds 2000 2001 2002 2003 2004\nepisode revision: 7\n"  // kEpisodeRevision
      "actuation delay ticks: 1\nnav unstick: hold\n";
  const fs::path holding = folder_with("holding", "table2", held);
  EXPECT_EQ(
      run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--out", holding.string()}, &output),
      2);
  EXPECT_NE(output.find("holds episodes run with perception's nav_unstick hold, and this command "
                        "asks for off"),
            std::string::npos)
      << output;
  EXPECT_NE(output.find("--nav-unstick hold"), std::string::npos) << output;
  EXPECT_EQ(episodes_in(holding).size(), 1u);
  EXPECT_EQ(testing::read_text(holding / "suite.txt"), held);
  EXPECT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--nav-unstick", "wiggle",
                         "--out", (dir.path() / "wiggle").string()},
                        &output),
            2);
  EXPECT_NE(output.find("--nav-unstick"), std::string::npos) << output;
  // one run with loose small objects: a rerun must ask for them too, and a folder written
  // before the option holds fixed ones
  const std::string loose =
      "table2\nscenes: seeds 2000 2001 2002 2003 2004\nepisode revision: 7\n"  // kEpisodeRevision
      "actuation delay ticks: 1\nnav unstick: off\nloose objects: on\n";
  const fs::path loosened = folder_with("loosened", "table2", loose);
  EXPECT_EQ(
      run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--out", loosened.string()}, &output),
      2);
  EXPECT_NE(output.find("holds episodes run with the small objects loose, and this command asks "
                        "for them fixed"),
            std::string::npos)
      << output;
  EXPECT_NE(output.find("give --loose-objects"), std::string::npos) << output;
  EXPECT_EQ(episodes_in(loosened).size(), 1u);
  EXPECT_EQ(testing::read_text(loosened / "suite.txt"), loose);
  const std::string fixed =
      "table2\nscenes: seeds 2000 2001 2002 2003 2004\nepisode revision: 7\n"  // kEpisodeRevision
      "actuation delay ticks: 1\nnav unstick: off\n";
  const fs::path still = folder_with("still", "table2", fixed);
  EXPECT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--loose-objects", "--out",
                         still.string()},
                        &output),
            2);
  EXPECT_NE(output.find("holds episodes run with the small objects fixed in place, and this "
                        "command asks for them loose"),
            std::string::npos)
      << output;
  EXPECT_EQ(episodes_in(still).size(), 1u);
  // objects a straight path are table4's alone
  EXPECT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--path-objects", "12", "--out",
                         (dir.path() / "dense").string()},
                        &output),
            2);
  EXPECT_NE(output.find("--path-objects 12: suite table2 has no straight paths"), std::string::npos)
      << output;
  EXPECT_FALSE(fs::exists(dir.path() / "dense" / "suite.txt"));
  // a folder another bench holds (its record file open for writing)
  const fs::path busy = dir.path() / "busy";
  fs::create_directories(busy);
  {
    auto holder =
        records::RecordWriter::open((busy / "episodes.qnrec").string(), records::kEpisodes);
    EXPECT_EQ(
        run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--out", busy.string()}, &output),
        2);
    EXPECT_NE(output.find("is another quadnav bench running on this folder?"), std::string::npos)
        << output;
    EXPECT_FALSE(fs::exists(busy / "suite.txt")) << "refused before writing";
  }
}

TEST(Bench, AWorkerThatNeverBecomesHealthyEndsTheRunWithItsReason) {
  testing::TempDir dir;
  const fs::path models = dir.path() / "models";
  fs::create_directories(models);
  std::ofstream(models / "nav_policy.pt") << "not a checkpoint";
  std::ofstream(models / "foothold_policy.pt") << "not a checkpoint";
  std::string output;
  auto args = bench_args(dir.path() / "out", testing::domains::kBenchFirst + 8, 1);
  args.insert(args.end(), {"--models", models.string()});
  EXPECT_EQ(run_command(args, &output, {}, std::chrono::seconds(120)), 1);
  EXPECT_NE(output.find("no worker could run the remaining 2 episodes"), std::string::npos)
      << output;
  EXPECT_NE(output.find("perception_service exited with 2"), std::string::npos) << output;
}

// A worker whose process hangs instead of starting (here a sim_service that only sleeps): the
// run gives up after --ready-timeout, says which service and why, and leaves nothing running.
TEST(Bench, AWorkerThatHangsAtStartTimesOutWithItsReason) {
  testing::TempDir dir;
  const fs::path bin = dir.path() / "bin";
  fs::create_directories(bin);
  const fs::path real = fs::path(QUADNAV_EXE).parent_path();
  fs::create_symlink(real / "controller_service", bin / "controller_service");
  fs::create_symlink(real / "perception_service", bin / "perception_service");
  const fs::path hang = bin / "sim_service";
  std::ofstream(hang) << "#!/bin/sh\nwhile :; do sleep 1; done\n";
  fs::permissions(hang, fs::perms::owner_all);
  std::string output;
  auto args = bench_args(dir.path() / "out", testing::domains::kBenchFirst + 12, 1);
  args.insert(args.end(), {"--bin-dir", bin.string(), "--ready-timeout", "3"});
  EXPECT_EQ(run_command(args, &output, {}, std::chrono::seconds(120)), 1);
  EXPECT_NE(output.find("sim_service never became healthy within 3 s (--ready-timeout)"),
            std::string::npos)
      << output;
  EXPECT_NE(output.find("no worker could run the remaining 2 episodes"), std::string::npos)
      << output;
  EXPECT_TRUE(episodes_in(dir.path() / "out").empty());
  // Ctrl-C while a worker waits for its services ends the run at once, not at the timeout
  auto waiting = bench_args(dir.path() / "out2", testing::domains::kBenchFirst + 12, 1);
  waiting.insert(waiting.end(), {"--bin-dir", bin.string(), "--ready-timeout", "300"});
  {
    testing::ChildProcess bench(waiting);
    const fs::path sim_log = dir.path() / "out2" / "workers" / "0" / "sim_service.log";
    ASSERT_TRUE(testing::wait_until([&] { return fs::exists(sim_log); }, std::chrono::seconds(60)));
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    bench.signal(SIGINT);
    EXPECT_TRUE(bench.wait_exit(std::chrono::seconds(20)))
        << "Ctrl-C waited for the services' --ready-timeout";
  }
  EXPECT_TRUE(episodes_in(dir.path() / "out2").empty());
  // the hung processes went with the runs
  for (const auto& entry : fs::directory_iterator("/proc")) {
    const std::string cmdline = testing::read_text(entry.path() / "cmdline");
    EXPECT_EQ(cmdline.find(hang.string()), std::string::npos)
        << entry.path() << " still runs: " << cmdline;
  }
}

// A service whose main loop stalls while its process runs on says FAILED in its health: the
// bench ends the episode as a worker failure at once (not at the reset's 30 s), restarts the
// worker, retries once and records the episode as failed with what the service said. Here the
// perception is the stall_service test peer, under perception's name (the others wait for no
// topic of its before they are READY): it becomes READY,
// turns its loop for 6 s, then stops turning it, in the episode (or, on a slow start, while
// the sim resets).
TEST(Bench, AServiceWhoseMainLoopStallsFailsTheEpisodeWithWhatItSaid) {
  testing::TempDir dir;
  const fs::path bin = dir.path() / "bin";
  fs::create_directories(bin);
  const fs::path real = fs::path(QUADNAV_EXE).parent_path();
  fs::create_symlink(real / "sim_service", bin / "sim_service");
  fs::create_symlink(real / "controller_service", bin / "controller_service");
  const fs::path config = dir.path() / "stall.yaml";
  std::ofstream(config) << "stall_after_ms: 6000\nstall_timeout_ms: 500\n";
  // the bench's arguments, with the peer's own config in place of perception's
  const fs::path perception = bin / "perception_service";
  std::ofstream(perception)
      << "#!/bin/sh\n"
      << "n=$#\n"
      << "while [ $n -gt 0 ]; do\n"
      << "  a=$1; shift; n=$((n-1))\n"
      << "  if [ \"$a\" = --config ]; then shift; n=$((n-1)); set -- \"$@\" --config "
      << config.string() << "\n"
      << "  else set -- \"$@\" \"$a\"; fi\n"
      << "done\n"
      << "exec " << STALL_SERVICE_EXE << " \"$@\" --name perception_service\n";
  fs::permissions(perception, fs::perms::owner_all);
  const fs::path out = dir.path() / "out";
  auto args = bench_args(out, testing::domains::kBenchFirst + 32, 1);
  args.insert(args.end(),
              {"--bin-dir", bin.string(), "--policy", "front-only", "--ready-timeout", "20"});
  std::string output;
  const auto began = std::chrono::steady_clock::now();
  EXPECT_EQ(run_command(args, &output, {}, std::chrono::seconds(240)), 1) << output;
  const auto eps = episodes_in(out);
  ASSERT_EQ(eps.size(), 1u) << output;  // the retry's record: the first attempt is in the output
  EXPECT_EQ(eps[0].outcome(), "failed");
  EXPECT_EQ(eps[0].attempt(), 2u);
  const std::string said = ") reports failure: main loop 'work' stalled: no turn for";
  EXPECT_NE(eps[0].reason().find("worker 0 failed (attempt 2): perception_service (pid "),
            std::string::npos)
      << eps[0].reason();
  EXPECT_NE(eps[0].reason().find(said), std::string::npos) << eps[0].reason();
  const size_t first = output.find("worker 0 failed (attempt 1): perception_service (pid ");
  ASSERT_NE(first, std::string::npos) << output;
  EXPECT_NE(output.find(said, first), std::string::npos) << output;
  EXPECT_NE(output.find("; retrying once"), std::string::npos) << output;
  EXPECT_NE(output.find("; marked failed"), std::string::npos) << output;
  EXPECT_NE(output.find("1 episode(s) failed"), std::string::npos) << output;
  // two attempts well within one reset timeout each
  EXPECT_LT(std::chrono::steady_clock::now() - began, std::chrono::seconds(60));
  for (const auto& entry : fs::directory_iterator("/proc")) {
    const std::string cmdline = testing::read_text(entry.path() / "cmdline");
    EXPECT_EQ(cmdline.find(config.string()), std::string::npos)
        << entry.path() << " still runs: " << cmdline;
  }
}

// `--configs-only` writes the service configs a policy's workers get, for sets started by
// compose, systemd or quadnav launch; it runs nothing and needs exactly one policy.
TEST(Bench, ConfigsOnlyWritesWhatAPolicysWorkersGet) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "rl";
  std::string output;
  ASSERT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--policy", "rl",
                         "--configs-only", "--models", "/opt/models", "--out", out.string()},
                        &output),
            0)
      << output;
  const std::string sim = testing::read_text(out / "sim.yaml");
  EXPECT_NE(sim.find("mode: lockstep\n"), std::string::npos) << sim;
  EXPECT_NE(sim.find("nav_latency_ms: 12\n"), std::string::npos) << sim;
  EXPECT_NE(sim.find("foothold_latency_ms: 8\n"), std::string::npos) << sim;
  const std::string controller = testing::read_text(out / "controller.yaml");
  EXPECT_NE(controller.find("estimator: ground_truth\n"), std::string::npos) << controller;
  const std::string perception = testing::read_text(out / "perception.yaml");
  EXPECT_NE(perception.find("foothold_mode: rl\n"), std::string::npos) << perception;
  EXPECT_NE(perception.find("foothold_rl_model: /opt/models/foothold_rl.pt\n"), std::string::npos)
      << perception;
  EXPECT_NE(perception.find("nav_model: /opt/models/nav_policy.pt\n"), std::string::npos)
      << perception;
  EXPECT_FALSE(fs::exists(out / "episodes.qnrec"));

  const fs::path base = dir.path() / "base";
  ASSERT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--policy", "base-nav",
                         "--configs-only", "--out", base.string()},
                        &output),
            0)
      << output;
  const std::string base_sim = testing::read_text(base / "sim.yaml");
  EXPECT_NE(base_sim.find("foothold_latency_ms: 0\n"), std::string::npos) << base_sim;
  EXPECT_NE(base_sim.find("actuation_delay_ticks: 1\n"), std::string::npos) << base_sim;
  const fs::path serial = dir.path() / "serial";
  ASSERT_EQ(
      run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--policy", "base-nav",
                   "--configs-only", "--actuation-delay-ticks", "0", "--out", serial.string()},
                  &output),
      0)
      << output;
  EXPECT_NE(testing::read_text(serial / "sim.yaml").find("actuation_delay_ticks: 0\n"),
            std::string::npos);
  // with --attach the option is what the attached sims must run (AnAttachedSetRunning...)
  // what a stalled robot's commands become: the policy's own unless told
  EXPECT_NE(testing::read_text(base / "perception.yaml").find("nav_unstick: off\n"),
            std::string::npos);
  const fs::path holding = dir.path() / "holding";
  ASSERT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--policy", "base-nav",
                         "--configs-only", "--nav-unstick", "hold", "--out", holding.string()},
                        &output),
            0)
      << output;
  EXPECT_NE(testing::read_text(holding / "perception.yaml").find("nav_unstick: hold\n"),
            std::string::npos);
  // table4 drives the robot itself: no navigation policy, no key for it
  const fs::path steps = dir.path() / "steps";
  ASSERT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table4", "--policy", "n100",
                         "--configs-only", "--out", steps.string()},
                        &output),
            0)
      << output;
  EXPECT_EQ(testing::read_text(steps / "perception.yaml").find("nav_unstick"), std::string::npos);
  // and one to change there is refused: recorded, it would refuse a rerun for nothing
  EXPECT_EQ(
      run_command({QUADNAV_EXE, "bench", "--suite", "table4", "--policy", "n100", "--configs-only",
                   "--nav-unstick", "hold", "--out", (dir.path() / "steps_held").string()},
                  &output),
      2);
  EXPECT_NE(output.find("no policy this run asks for navigates"), std::string::npos) << output;
  EXPECT_NE(testing::read_text(base / "perception.yaml").find("foothold_enabled: false\n"),
            std::string::npos);

  EXPECT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--configs-only", "--out",
                         (dir.path() / "none").string()},
                        &output),
            2);
  EXPECT_NE(output.find("give exactly one --policy"), std::string::npos) << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--policy", "nope",
                         "--configs-only", "--out", (dir.path() / "none").string()},
                        &output),
            2);
  EXPECT_NE(output.find("--policy nope: no such policy"), std::string::npos) << output;
}

// `--attach` scores the services already running on a domain under the --policy given; a
// perception_service running other policies (here Front-Only's: no foothold net), or a sim not
// waiting on the answers the policy's records depend on, would have its episodes recorded under
// the wrong name, so the run is refused naming both, before any episode.
TEST(Bench, AnAttachedSetRunningOtherPoliciesIsRefused) {
  testing::TempDir dir;
  const uint32_t domain = testing::domains::kBenchFirst + 28;
  const fs::path config = dir.path() / "perception.yaml";
  std::ofstream(config) << "clock: sim\nnav_enabled: true\nfoothold_enabled: false\n";
  testing::ChildProcess perception({PERCEPTION_SERVICE_EXE, "--domain", std::to_string(domain),
                                    "--dds-config", "loopback", "--config", config.string()},
                                   {}, (dir.path() / "perception.log").string());
  std::string output;
  const fs::path out = dir.path() / "out";
  EXPECT_EQ(run_command({QUADNAV_EXE, "bench", "--suite", "table2", "--attach", "--policy", "ours",
                         "--scene-type", "static", "--episodes", "1", "--first-domain",
                         std::to_string(domain), "--ready-timeout", "60", "--out", out.string()},
                        &output, {}, std::chrono::seconds(300)),
            1);
  EXPECT_NE(output.find("runs nav:on unstick:off foothold:off, but policy ours needs nav:on "
                        "unstick:off foothold:policy"),
            std::string::npos)
      << output;
  EXPECT_TRUE(episodes_in(out).empty());
  // a sim that does not wait for the foothold answers Ours' records depend on, likewise; and
  // the run's settings bind attached services too: a sim of another actuation delay is refused
  // (before 2026-12-25 the folder recorded delay 1 whatever the attached sim ran)
  auto refused_sim = [&](uint32_t sim_domain, const std::string& settings, const char* name,
                         const std::string& runs) {
    const fs::path sim_config = dir.path() / (std::string(name) + ".yaml");
    std::ofstream(sim_config) << "mode: lockstep\nclock: sim\nautostart: false\n" << settings;
    testing::ChildProcess sim({SIM_SERVICE_EXE, "--domain", std::to_string(sim_domain),
                               "--dds-config", "loopback", "--config", sim_config.string()},
                              {}, (dir.path() / (std::string(name) + ".log")).string());
    const fs::path sim_out = dir.path() / (std::string("out_") + name);
    EXPECT_EQ(run_command(
                  {QUADNAV_EXE, "bench", "--suite", "table2", "--attach", "--policy", "ours",
                   "--scene-type", "static", "--episodes", "1", "--first-domain",
                   std::to_string(sim_domain), "--ready-timeout", "60", "--out", sim_out.string()},
                  &output, {}, std::chrono::seconds(300)),
              1);
    EXPECT_NE(output.find("the sim_service on DDS domain " + std::to_string(sim_domain)),
              std::string::npos)
        << output;
    EXPECT_NE(output.find("runs " + runs +
                          ", but policy ours needs lockstep nav:12ms foothold:8ms delay:1"),
              std::string::npos)
        << output;
    EXPECT_TRUE(episodes_in(sim_out).empty());
  };
  refused_sim(domain + 1, "nav_latency_ms: 12\nfoothold_latency_ms: 0\n", "no_foothold",
              "lockstep nav:12ms foothold:0ms delay:1");
  refused_sim(domain + 2, "nav_latency_ms: 12\nfoothold_latency_ms: 8\nactuation_delay_ticks: 0\n",
              "serial", "lockstep nav:12ms foothold:8ms delay:0");
}

// A DDS domain held by another process set on this machine (here a `quadnav launch`) is not
// shared: a bench or a second launch given it is refused, naming the holder; once the holder
// stops, the domain is free again.
TEST(Bench, ADomainAnotherProcessSetHoldsIsRefusedNamingIt) {
  testing::TempDir dir;
  const std::map<std::string, std::string> env{
      {"QUADNAV_LOCK_DIR", (dir.path() / "locks").string()}};
  const uint32_t domain = testing::domains::kBenchFirst + 16;
  const fs::path set = dir.path() / "set.yaml";
  std::ofstream(set) << "name: holder\nprocesses:\n"
                     << "  - {name: idle, executable: /bin/sleep, args: ['60'], health: false}\n";
  const std::string d = std::to_string(domain);
  testing::ChildProcess launcher({QUADNAV_EXE, "launch", set.string(), "--run-dir",
                                  (dir.path() / "run").string(), "--domain", d},
                                 env, (dir.path() / "launch.log").string());
  const fs::path lock = dir.path() / "locks" / ("domain-" + d + ".lock");
  ASSERT_TRUE(testing::wait_until(
      [&] { return testing::read_text(lock).find("quadnav launch") != std::string::npos; },
      std::chrono::seconds(10)));
  const std::string holder = "pid " + std::to_string(launcher.pid()) + ": quadnav launch";

  std::string output;
  const fs::path out = dir.path() / "out";
  EXPECT_EQ(run_command(bench_args(out, domain, 1), &output, env), 2);
  EXPECT_NE(output.find("DDS domain " + d + " is in use on this machine by " + holder),
            std::string::npos)
      << output;
  EXPECT_TRUE(episodes_in(out).empty());
  EXPECT_EQ(run_command({QUADNAV_EXE, "launch", set.string(), "--run-dir",
                         (dir.path() / "run2").string(), "--domain", d},
                        &output, env),
            2);
  EXPECT_NE(output.find("DDS domain " + d + " is in use on this machine by " + holder),
            std::string::npos)
      << output;
  // a service started by hand there (not by the launch) would join the launch's set: exit 3,
  // which systemd retries until the domain is free
  EXPECT_EQ(run_command({SIM_SERVICE_EXE, "--domain", d, "--dds-config", "loopback"}, &output, env),
            3);
  EXPECT_NE(output.find("DDS domain " + d + " is claimed on this host by " + holder),
            std::string::npos)
      << output;
  {
    // one the launch started through a wrapper script (its parent is the script) knows the
    // claim is its set's by QUADNAV_CLAIMED_BY
    auto wrapped = env;
    wrapped["QUADNAV_CLAIMED_BY"] = std::to_string(launcher.pid());
    testing::ChildProcess joined({SIM_SERVICE_EXE, "--domain", d, "--dds-config", "loopback"},
                                 wrapped, (dir.path() / "joined.log").string());
    std::this_thread::sleep_for(std::chrono::seconds(2));
    EXPECT_TRUE(joined.running()) << testing::read_text(dir.path() / "joined.log");
  }

  launcher.signal(SIGINT);
  ASSERT_TRUE(launcher.wait_exit(std::chrono::seconds(10)));
  {
    // services started on their own (systemd, compose, by hand) hold shares of their domain:
    // two of one set run side by side, and a bench or a launch there is refused, naming one
    testing::ChildProcess sim({SIM_SERVICE_EXE, "--domain", d, "--dds-config", "loopback"}, env,
                              (dir.path() / "sim.log").string());
    ASSERT_TRUE(testing::wait_until(
        [&] { return testing::read_text(lock).find("sim_service") != std::string::npos; },
        std::chrono::seconds(10)));
    testing::ChildProcess controller(
        {CONTROLLER_SERVICE_EXE, "--domain", d, "--dds-config", "loopback"}, env,
        (dir.path() / "controller.log").string());
    EXPECT_EQ(run_command(bench_args(dir.path() / "out2", domain, 1), &output, env), 2);
    EXPECT_NE(output.find("DDS domain " + d + " is in use on this machine by pid "),
              std::string::npos)
        << output;
    EXPECT_NE(output.find("_service '"), std::string::npos) << output;
    EXPECT_TRUE(controller.running()) << testing::read_text(dir.path() / "controller.log");
    EXPECT_TRUE(sim.running()) << testing::read_text(dir.path() / "sim.log");
  }
  EXPECT_EQ(run_command({QUADNAV_EXE, "launch", set.string(), "--run-dir",
                         (dir.path() / "run3").string(), "--domain", d, "--duration", "0.5"},
                        &output, env),
            0)
      << output;
}

// Lockstep repeats exactly: the same episodes on one worker and on two (another order, other
// processes, other timing) give the same records, down to every trajectory point. Each answer
// takes effect at the tick its frame plus the modelled latency names, each frame is paired with
// the state of its moment, and the policies' draws come from the episode's seed and the frame's
// time, never from thread timing or what a process ran before.
void expect_same_runs(const std::string& suite, int episodes, const std::vector<std::string>& extra,
                      uint32_t domain) {
  testing::TempDir dir;
  auto run = [&](const std::string& name, int workers) {
    const fs::path out = dir.path() / name;
    auto args = bench_args(out, domain, episodes, suite);
    args.insert(args.end(), extra.begin(), extra.end());
    args.insert(args.end(), {"--workers", std::to_string(workers)});
    std::string output;
    EXPECT_EQ(run_command(args, &output, {}, std::chrono::seconds(300)), 0) << output;
    std::map<std::string, records::EpisodeRecord> by_key;
    for (const auto& r : episodes_in(out))
      by_key[r.policy() + "/" + r.scene_type() + "/" + std::to_string(r.episode())] = r;
    return by_key;
  };
  // on a mismatch, what the services warned of (a lockstep wait that ran out, a refused frame)
  auto warnings = [&] {
    std::string out = "\nwarnings and errors in the workers' logs:\n";
    for (const auto& entry : fs::recursive_directory_iterator(dir.path())) {
      if (entry.path().extension() != ".log") continue;
      std::istringstream lines(testing::read_text(entry.path()));
      for (std::string line; std::getline(lines, line);) {
        if (line.find("[warning]") != std::string::npos ||
            line.find("[error]") != std::string::npos)
          out += entry.path().lexically_relative(dir.path()).string() + ": " + line + "\n";
      }
    }
    return out;
  };
  const auto one = run("one", 1);
  const auto two = run("two", 2);
  ASSERT_EQ(one.size(), 4u);
  ASSERT_EQ(two.size(), 4u);
  for (const auto& [key, a] : one) {
    ASSERT_TRUE(two.count(key)) << key << warnings();
    const records::EpisodeRecord& b = two.at(key);
    EXPECT_EQ(a.outcome(), b.outcome()) << key << warnings();
    EXPECT_EQ(a.steps(), b.steps()) << key << warnings();
    EXPECT_EQ(a.collisions(), b.collisions()) << key << warnings();
    EXPECT_EQ(
        std::vector<std::string>(a.collision_contacts().begin(), a.collision_contacts().end()),
        std::vector<std::string>(b.collision_contacts().begin(), b.collision_contacts().end()))
        << key << warnings();
    EXPECT_EQ(a.duration_s(), b.duration_s()) << key << warnings();
    ASSERT_EQ(a.trajectory_xy_size(), b.trajectory_xy_size()) << key << warnings();
    for (int i = 0; i < a.trajectory_xy_size(); ++i) {
      ASSERT_EQ(a.trajectory_xy(i), b.trajectory_xy(i))
          << key << " trajectory value " << i << warnings();
    }
    ASSERT_EQ(a.commands_size(), b.commands_size()) << key << warnings();
    for (int i = 0; i < a.commands_size(); ++i) {
      ASSERT_EQ(a.commands(i), b.commands(i)) << key << " command value " << i << warnings();
    }
  }
}

TEST(Bench, ARunRepeatsExactlyWhateverTheWorkers) {
  expect_same_runs("ablation-cameras", 2, {}, testing::domains::kBenchFirst + 20);
}

// the foothold baselines too: the heuristic's heightmap and the RL policy's proprioception are
// read at the frame's moment
TEST(Bench, TheFootholdBaselinesRepeatExactlyToo) {
  expect_same_runs("table2", 1, {"--policy", "heuristic", "--policy", "rl"},
                   testing::domains::kBenchFirst + 24);
}

}  // namespace
}  // namespace quadnav

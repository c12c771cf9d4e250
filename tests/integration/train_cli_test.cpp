// `quadnav train`: runs end to end on the test profile, resumes after a kill and after a torn
// experience buffer, and refuses to mix runs in one folder; the RL foothold baseline trains,
// resumes and stops cleanly on Ctrl-C; `train nav --dds-envs` trains on sim_service processes
// and ends with the reason when one dies.

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>

#include "quadnav/services/record_file.hpp"
#include "records.pb.h"
#include "test_support.hpp"

namespace quadnav {
namespace {

namespace fs = std::filesystem;
using testing::run_command;

size_t buffer_samples(const fs::path& file, records::ReadResult* rr = nullptr) {
  return records::read_all<records::FootholdSample>(file.string(), records::kFootholdSamples, rr)
      .size();
}

TEST(TrainFoothold, ResumesAfterAKillAndKeepsEveryIntactSampleOfATornBuffer) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "foot";
  const fs::path buffer = out / "foothold_buffer.qnrec";
  // killed half way: SIGKILL once the buffer holds a few samples
  {
    testing::ChildProcess run({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--samples",
                               "400", "--out", out.string(), "--threads", "1"},
                              {}, (dir.path() / "killed.log").string());
    ASSERT_TRUE(
        testing::wait_until([&] { return fs::exists(buffer) && fs::file_size(buffer) > 20 * 4200; },
                            std::chrono::seconds(60)));
    run.signal(SIGKILL);
    run.wait_exit(std::chrono::seconds(5));
  }
  records::ReadResult rr;
  size_t after_kill = buffer_samples(buffer, &rr);
  EXPECT_GE(after_kill, 20u);
  // tear the last record, as a power cut would; when the kill itself tore a record mid-write,
  // the cut lands in that torn tail and the last intact record is the one to lose
  if (!rr.clean()) {
    fs::resize_file(buffer, rr.intact_bytes);
  }
  fs::resize_file(buffer, fs::file_size(buffer) - 100);
  std::string output;
  ASSERT_EQ(run_command({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--samples", "60",
                         "--out", out.string(), "--threads", "1"},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  EXPECT_NE(output.find("recovered: kept " + std::to_string(after_kill - 1) + " intact samples"),
            std::string::npos)
      << output;
  EXPECT_EQ(buffer_samples(buffer, &rr), after_kill > 60 ? after_kill - 1 : 60u);
  EXPECT_TRUE(rr.clean()) << rr.problem;
  EXPECT_TRUE(fs::exists(out / "foothold_policy.pt"));
  EXPECT_TRUE(fs::exists(out / "foothold_curve.png"));
  EXPECT_TRUE(fs::exists(out / "foothold_n16.pt"));
  // the rerun keeps the killed run's update schedule (the warm-up of 24, then every 8 new
  // samples), counting the samples collected after its last update, and ends with one at 60
  const std::string log_text = testing::read_text(out / "foothold_log.csv");
  std::vector<int> updates;
  for (size_t p = log_text.find("\nupdate,"); p != std::string::npos;
       p = log_text.find("\nupdate,", p + 1)) {
    updates.push_back(std::stoi(log_text.substr(p + 8)));
  }
  ASSERT_FALSE(updates.empty()) << log_text;
  EXPECT_EQ(updates.back(), 60) << log_text;
  for (const int n : updates) {
    EXPECT_TRUE(n == 60 || (n >= 24 && (n - 24) % 8 == 0)) << n << " in\n" << log_text;
  }
}

// Ctrl-C stops before the next sample, keeping every one; the rerun continues. A rerun with
// another profile is refused by the net it would continue, however few samples the buffer
// holds (a larger warm-up used to skip that check and collect on).
TEST(TrainFoothold, CtrlCKeepsEverySampleAndAnotherProfileCannotContinueTheFolder) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "foot";
  const fs::path buffer = out / "foothold_buffer.qnrec";
  testing::ChildProcess run({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--samples",
                             "100000", "--out", out.string(), "--threads", "1"},
                            {}, (dir.path() / "run.log").string());
  // past the warm-up (24 samples) and its update
  ASSERT_TRUE(testing::wait_until(
      [&] { return fs::exists(out / "foothold_latest.pt") && buffer_samples(buffer) > 26; },
      std::chrono::seconds(90)))
      << testing::read_text(dir.path() / "run.log");
  run.signal(SIGINT);
  int status = 0;
  ASSERT_TRUE(run.wait_exit(std::chrono::seconds(20), &status))
      << testing::read_text(dir.path() / "run.log");
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << status;
  EXPECT_NE(testing::read_text(dir.path() / "run.log").find("rerun the same command to continue"),
            std::string::npos)
      << testing::read_text(dir.path() / "run.log");
  records::ReadResult rr;
  const size_t kept = buffer_samples(buffer, &rr);
  EXPECT_TRUE(rr.clean()) << rr.problem;
  std::string output;
  ASSERT_EQ(run_command({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--samples",
                         std::to_string(kept + 4), "--out", out.string(), "--threads", "1"},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  EXPECT_EQ(buffer_samples(buffer), kept + 4);
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "foothold", "--profile", "quick", "--out",
                         out.string(), "--threads", "1"},
                        &output, {}, std::chrono::seconds(60)),
            1)
      << output;
  EXPECT_NE(output.find("holds a 'test'"), std::string::npos) << output;
  EXPECT_EQ(buffer_samples(buffer), kept + 4) << "the refused run collected";
}

// The policy written has trained on every sample in the buffer: a total off the update
// interval ends with one more update, and so does a rerun that collects less than an interval
// past the last one (its count of new samples starts from that update, not from 0)
TEST(TrainFoothold, EverySampleCollectedIsTrainedOnBeforeThePolicyIsWritten) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "foot";
  auto run = [&](const char* samples) {
    std::string output;
    EXPECT_EQ(run_command({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--samples",
                           samples, "--out", out.string(), "--threads", "1"},
                          &output, {}, std::chrono::seconds(120)),
              0)
        << output;
  };
  run("36");  // the warm-up of 24, an update every 8: 24, 32, then 36 at the end
  std::string log_text = testing::read_text(out / "foothold_log.csv");
  EXPECT_NE(log_text.find("\nupdate,32,"), std::string::npos) << log_text;
  EXPECT_NE(log_text.find("\nupdate,36,"), std::string::npos) << log_text;
  run("44");  // 8 more: the next update at 44, the interval counted from 36
  log_text = testing::read_text(out / "foothold_log.csv");
  EXPECT_NE(log_text.find("\nupdate,44,"), std::string::npos) << log_text;
  EXPECT_EQ(log_text.find("\nupdate,40,"), std::string::npos) << log_text;
  EXPECT_NE(testing::read_text(out / "foothold_policy.pt").find("trained_samples\t44\n"),
            std::string::npos);
}

// --update-every sets the interval: after the warm-up of 24, every 20 samples (24, 44); 0 is
// refused naming the option
TEST(TrainFoothold, UpdateEverySetsTheIntervalBetweenUpdates) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "foot";
  std::string output;
  ASSERT_EQ(run_command({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--samples", "44",
                         "--update-every", "20", "--out", out.string(), "--threads", "1"},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  const std::string log_text = testing::read_text(out / "foothold_log.csv");
  EXPECT_NE(log_text.find("\nupdate,24,"), std::string::npos) << log_text;
  EXPECT_NE(log_text.find("\nupdate,44,"), std::string::npos) << log_text;
  EXPECT_EQ(log_text.find("\nupdate,32,"), std::string::npos) << log_text;
  EXPECT_EQ(log_text.find("\nupdate,40,"), std::string::npos) << log_text;
  EXPECT_NE(run_command({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--update-every",
                         "0", "--out", out.string()},
                        &output),
            0);
  EXPECT_NE(output.find("--update-every"), std::string::npos) << output;
}

TEST(TrainFoothold, TheNominalClassIsNoAdaptationBesideTheFrequentPairs) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "foot";
  std::string output;
  ASSERT_EQ(run_command({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--out",
                         out.string(), "--threads", "1", "--nominal-class", "on", "--indoor-share",
                         "0.5", "--path-objects", "8"},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  // class 0 is the MPC's own footholds, then the four most frequent pairs
  const size_t at =
      output.find("classes from the first 24 samples: (+0.000 +0.000 | +0.000 +0.000) (");
  ASSERT_NE(at, std::string::npos) << output;
  const std::string line = output.substr(at, output.find('\n', at) - at);
  EXPECT_EQ(std::count(line.begin(), line.end(), '('), 5) << line;
  EXPECT_TRUE(fs::exists(out / "foothold_policy.pt"));
  // updates at 24, 32 and 40 samples: each after the first also scores the net on the 8
  // samples it had not trained on, before it trains on them
  const std::string log_text = testing::read_text(out / "foothold_log.csv");
  EXPECT_EQ(log_text.substr(0, log_text.find('\n')),
            "event,samples,steps,success_share,loss,accuracy,unseen_accuracy,unseen_majority,"
            "unseen_free,unseen_nominal_free,elapsed_s,path");
  std::vector<std::string> unseen;
  std::vector<std::string> majority;
  for (size_t p = log_text.find("\nupdate,"); p != std::string::npos;
       p = log_text.find("\nupdate,", p + 1)) {
    const size_t end = log_text.find('\n', p + 1);
    std::stringstream row(log_text.substr(p + 1, end - p - 1));
    std::vector<std::string> cells;
    for (std::string cell; std::getline(row, cell, ',');) cells.push_back(cell);
    ASSERT_EQ(cells.size(), 12u) << row.str();
    unseen.push_back(cells[6]);
    majority.push_back(cells[7]);
    // Algorithm 1's samples do not know which classes step free
    EXPECT_EQ(cells[8], "nan");
    EXPECT_EQ(cells[9], "nan");
  }
  ASSERT_EQ(unseen.size(), 3u) << log_text;
  EXPECT_EQ(unseen[0], "nan");
  EXPECT_EQ(majority[0], "nan");
  for (size_t k = 1; k < 3; ++k) {
    const double a = std::stod(unseen[k]);
    EXPECT_TRUE(a >= 0.0 && a <= 1.0) << unseen[k];
    // 8 samples: a multiple of 1/8
    EXPECT_NEAR(a * 8.0, std::round(a * 8.0), 1e-3) << unseen[k];
    // at least one of the 8 has the most common label
    const double m = std::stod(majority[k]);
    EXPECT_TRUE(m >= 0.125 && m <= 1.0) << majority[k];
    EXPECT_NEAR(m * 8.0, std::round(m * 8.0), 1e-3) << majority[k];
  }
  EXPECT_NE(output.find("update at 32 samples: loss "), std::string::npos) << output;
  EXPECT_NE(output.find(", accuracy on the new samples before it "), std::string::npos) << output;
  EXPECT_NE(testing::read_text(out / "foothold_policy.pt").find("extra.unseen_accuracy\t"),
            std::string::npos);
  // a snapshot is another net, trained on the first n samples alone: not the main net's score
  EXPECT_EQ(testing::read_text(out / "foothold_n16.pt").find("extra.unseen_accuracy"),
            std::string::npos);
  // the folder holds a 5-class run: the paper's 4 classes cannot continue it
  EXPECT_EQ(
      run_command({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--out", out.string(),
                   "--threads", "1", "--nominal-class", "off", "--samples", "60"},
                  &output, {}, std::chrono::seconds(60)),
      1);
  EXPECT_NE(output.find("with 5 classes; this is a 'test' small run with 4 classes"),
            std::string::npos)
      << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--out",
                         out.string(), "--indoor-share", "1.5"},
                        &output),
            2);
  EXPECT_NE(output.find("--indoor-share"), std::string::npos) << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--out",
                         out.string(), "--path-objects", "0"},
                        &output),
            2);
  EXPECT_NE(output.find("--path-objects"), std::string::npos) << output;
}

TEST(TrainFoothold, CounterfactualLabelsAreClassesOfTheirOwnTableAndDoNotMixWithAlgorithm1) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "foot";
  std::string output;
  ASSERT_EQ(
      run_command({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--out", out.string(),
                   "--threads", "1", "--labels", "counterfactual", "--path-objects", "12"},
                  &output, {}, std::chrono::seconds(180)),
      0)
      << output;
  EXPECT_NE(output.find("classes (counterfactual labels): (+0.000 +0.000 | +0.000 +0.000) "
                        "(-0.075 -0.050 | -0.075 +0.050)"),
            std::string::npos)
      << output;
  const auto samples = records::read_all<records::FootholdSample>(
      (out / "foothold_buffer.qnrec").string(), records::kFootholdSamples);
  ASSERT_EQ(samples.size(), 40u);
  for (const auto& s : samples) {
    EXPECT_TRUE(s.counterfactual());
    ASSERT_GE(s.label(), 0);
    ASSERT_LT(s.label(), 9);
    // the label's class stepped free, and class 0 is the label whenever it did
    EXPECT_TRUE(s.free_classes() >> s.label() & 1u) << s.free_classes() << " " << s.label();
    if (s.free_classes() & 1u) {
      EXPECT_EQ(s.label(), 0);
    }
    ASSERT_EQ(s.offset_m_size(), 6);
    if (s.label() == 0) {
      EXPECT_EQ(s.offset_m(0), 0.0f);
    }
  }
  EXPECT_TRUE(fs::exists(out / "foothold_policy.pt"));
  // the updates after the first score the net's classes on the lift-offs it has not seen by
  // whether they step free, beside no adaptation's
  EXPECT_NE(output.find("update at 32 samples: "), std::string::npos) << output;
  const size_t at = output.find(", its class steps free at ");
  ASSERT_NE(at, std::string::npos) << output;
  const double picked = std::stod(output.substr(at + 25));
  EXPECT_TRUE(picked >= 0.0 && picked <= 1.0) << output.substr(at, 80);
  EXPECT_NE(output.find(" of them (no adaptation ", at), std::string::npos) << output;
  // an Algorithm 1 run cannot continue the folder, and the nominal-class switch has no say
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--out",
                         out.string(), "--threads", "1", "--samples", "60"},
                        &output, {}, std::chrono::seconds(60)),
            1);
  EXPECT_NE(output.find("record 0 has counterfactual labels; this is a run with algorithm1 labels"),
            std::string::npos)
      << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--out",
                         (dir.path() / "other").string(), "--labels", "counterfactual",
                         "--nominal-class", "on"},
                        &output),
            2);
  EXPECT_NE(output.find("counterfactual labels have their own"), std::string::npos) << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--out",
                         (dir.path() / "other").string(), "--labels", "hindsight"},
                        &output),
            2);
  EXPECT_NE(output.find("--labels"), std::string::npos) << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--out",
                         (dir.path() / "other").string(), "--label-rule", "nearest"},
                        &output),
            2);
  EXPECT_NE(output.find("it needs --labels counterfactual"), std::string::npos) << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--out",
                         (dir.path() / "other").string(), "--labels", "counterfactual",
                         "--label-rule", "closest"},
                        &output),
            2);
  EXPECT_NE(output.find("--label-rule"), std::string::npos) << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--out",
                         (dir.path() / "other").string(), "--nominal-margin", "-1"},
                        &output),
            2);
  EXPECT_NE(output.find("--nominal-margin"), std::string::npos) << output;
  // the checkpoints record the margin they decide by (the metadata is stored uncompressed)
  EXPECT_NE(testing::read_text(out / "foothold_policy.pt").find("extra.nominal_margin\t1\n"),
            std::string::npos);
  // the same buffer trains by the nearest rule: the folder continues with one more update
  ASSERT_EQ(
      run_command({QUADNAV_EXE, "train", "foothold", "--profile", "test", "--out", out.string(),
                   "--threads", "1", "--labels", "counterfactual", "--label-rule", "nearest",
                   "--path-objects", "12", "--samples", "56", "--nominal-margin", "0"},
                  &output, {}, std::chrono::seconds(180)),
      0)
      << output;
  EXPECT_NE(output.find("update at 56"), std::string::npos) << output;
  const std::string policy = testing::read_text(out / "foothold_policy.pt");
  EXPECT_NE(policy.find("extra.nominal_margin\t0\n"), std::string::npos);
  EXPECT_NE(policy.find("extra.label_rule\tnearest\n"), std::string::npos);
}

TEST(TrainNav, ResumesFromItsLatestCheckpointAndRefusesAnotherProfilesFolder) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "nav";
  std::string output;
  ASSERT_EQ(run_command({QUADNAV_EXE, "train", "nav", "--profile", "test", "--out", out.string(),
                         "--threads", "1"},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  for (const char* f : {"nav_policy.pt", "nav_latest.pt", "nav_log.csv", "nav_curve.png"}) {
    EXPECT_TRUE(fs::exists(out / f)) << f;
  }
  const std::string log = testing::read_text(out / "nav_log.csv");
  EXPECT_NE(log.find("\nbc,0,"), std::string::npos) << log;
  EXPECT_NE(log.find("\nppo,0,"), std::string::npos) << log;
  // a rerun continues where the run stopped: nothing is trained twice
  ASSERT_EQ(run_command({QUADNAV_EXE, "train", "nav", "--profile", "test", "--out", out.string(),
                         "--threads", "1"},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  const std::string again = testing::read_text(out / "nav_log.csv");
  EXPECT_EQ(again.find("\nbc,0,", log.find("\nbc,0,") + 1), std::string::npos) << again;
  EXPECT_EQ(again.find("\nppo,0,", log.find("\nppo,0,") + 1), std::string::npos) << again;
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "nav", "--profile", "quick", "--out", out.string(),
                         "--threads", "1", "--bc-rounds", "0", "--iterations", "0"},
                        &output, {}, std::chrono::seconds(60)),
            1);
  EXPECT_NE(output.find("holds a 'test' run"), std::string::npos) << output;
  // the test profile remembers (NavMemory, its map and plan); a memoryless run cannot resume it
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "nav", "--profile", "test", "--out", out.string(),
                         "--threads", "1", "--memory", "off"},
                        &output, {}, std::chrono::seconds(60)),
            1);
  EXPECT_NE(output.find("with 62 task inputs; this is a 'test' run at 64 px with 3"),
            std::string::npos)
      << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "nav", "--profile", "huge", "--out", out.string()},
                        &output),
            2);
}

size_t count_of(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

// Stopped inside DAgger, then inside PPO, then run to the end: no round or iteration is
// trained twice (the resume point used to lag one behind its weights), and a stop inside
// DAgger starts the cloning over, as its aggregated data is not kept.
TEST(TrainNav, AStoppedRunResumesWithoutTrainingARoundOrIterationTwice) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "nav";
  const fs::path log_file = out / "nav_log.csv";
  const std::vector<std::string> args{
      QUADNAV_EXE, "train", "nav",         "--profile", "test",         "--out", out.string(),
      "--threads", "1",     "--bc-rounds", "4",         "--iterations", "10"};
  auto stop_once = [&](const std::string& row, const fs::path& log) {
    testing::ChildProcess run(args, {}, log.string());
    EXPECT_TRUE(testing::wait_until(
        [&] { return testing::read_text(log_file).find(row) != std::string::npos; },
        std::chrono::seconds(120)))
        << testing::read_text(log);
    run.signal(SIGTERM);
    int status = 0;
    EXPECT_TRUE(run.wait_exit(std::chrono::seconds(60), &status)) << testing::read_text(log);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << status;
    EXPECT_NE(testing::read_text(log).find("rerun the same command to continue"), std::string::npos)
        << testing::read_text(log);
  };
  stop_once("\nbc,0,", dir.path() / "first.log");
  const bool stopped_in_dagger = testing::read_text(log_file).find("\nbc,3,") == std::string::npos;
  stop_once("\nppo,2,", dir.path() / "second.log");
  if (stopped_in_dagger) {
    EXPECT_NE(testing::read_text(dir.path() / "second.log").find("the cloning starts over"),
              std::string::npos)
        << testing::read_text(dir.path() / "second.log");
    EXPECT_TRUE(fs::exists(out / "nav_log.csv.interrupted"));
  }
  std::string output;
  ASSERT_EQ(run_command(args, &output, {}, std::chrono::seconds(180)), 0) << output;
  const std::string log = testing::read_text(log_file);
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(count_of(log, fmt::format("\nbc,{},", k)), 1u) << "round " << k << "\n" << log;
  }
  for (int k = 0; k < 10; ++k) {
    EXPECT_EQ(count_of(log, fmt::format("\nppo,{},", k)), 1u) << "iteration " << k << "\n" << log;
  }
  EXPECT_TRUE(fs::exists(out / "nav_policy.pt"));
  // the rest of the recipe is the folder's too
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "nav", "--profile", "test", "--out", out.string(),
                         "--threads", "1", "--teacher", "seen"},
                        &output, {}, std::chrono::seconds(60)),
            1);
  EXPECT_NE(output.find("holds a run with teacher global; this one has seen"), std::string::npos)
      << output;
}

// Ctrl-C ends an evaluation between episodes with what they gave; a seed cannot be negative
// (CLI11 would read -5 as 2^64 - 5)
TEST(EvalNav, CtrlCEndsItWithTheEpisodesDoneAndASeedCannotBeNegative) {
  testing::TempDir dir;
  testing::ChildProcess run(
      {QUADNAV_EXE, "eval", "nav", "--episodes", "100000", "--first-seed", "960000"}, {},
      (dir.path() / "eval.log").string());
  std::this_thread::sleep_for(std::chrono::seconds(3));
  run.signal(SIGINT);
  int status = 0;
  ASSERT_TRUE(run.wait_exit(std::chrono::seconds(30), &status))
      << testing::read_text(dir.path() / "eval.log");
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << status;
  const std::string text = testing::read_text(dir.path() / "eval.log");
  EXPECT_NE(text.find("stopped after"), std::string::npos) << text;
  EXPECT_NE(text.find("of 100000 episodes"), std::string::npos) << text;
  std::string output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "eval", "nav", "--first-seed", "-5"}, &output), 2) << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "nav", "--out", dir.path().string(), "--seed", "-1"},
                        &output),
            2)
      << output;
}

// --dds-envs sets the environment count, and the DDS options mean nothing without it
TEST(TrainNav, DdsOptionsWithoutDdsEnvsAndTwoEnvironmentCountsAreRefused) {
  testing::TempDir dir;
  std::string output;
  const std::string out = (dir.path() / "nav").string();
  EXPECT_EQ(
      run_command({QUADNAV_EXE, "train", "nav", "--out", out, "--envs", "2", "--dds-envs", "1"},
                  &output),
      2)
      << output;
  EXPECT_NE(output.find("excludes"), std::string::npos) << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "nav", "--out", out, "--domain", "5"}, &output), 2)
      << output;
  EXPECT_EQ(
      run_command({QUADNAV_EXE, "train", "nav", "--out", out, "--dds-config", "env"}, &output), 2)
      << output;
  EXPECT_EQ(
      run_command({QUADNAV_EXE, "train", "nav", "--out", out, "--dds-robot", "concrete"}, &output),
      2)
      << output;
  EXPECT_NE(output.find("--dds-robot requires --dds-envs"), std::string::npos) << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "nav", "--out", out, "--dds-envs", "1",
                         "--dds-robot", "dog"},
                        &output),
            2)
      << output;
  EXPECT_FALSE(fs::exists(out)) << "a refused run made its folder";
}

TEST(TrainNav, SaysWhatItTrainsRefusesAnUnknownTeacherAndItsPolicyEvaluates) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "nav";
  std::string output;
  ASSERT_EQ(run_command({QUADNAV_EXE, "train", "nav", "--profile", "test", "--out", out.string(),
                         "--threads", "1", "--teacher", "seen", "--bc-epochs", "2",
                         "--dynamic-share", "1", "--keep-validated"},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  // every validated policy is kept beside the best, named by its phase and iteration: the
  // clone after its one round and PPO after its one iteration
  std::vector<std::string> kept;
  for (const auto& entry : fs::directory_iterator(out)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind("nav_eval-", 0) == 0) kept.push_back(name);
  }
  std::sort(kept.begin(), kept.end());
  EXPECT_EQ(kept, (std::vector<std::string>{"nav_eval-bc_0.pt", "nav_eval-ppo_1.pt"}));
  EXPECT_NE(output.find("profile test, 2 environments, 64 px depth, memory plan, teacher seen, "
                        "DAgger 1 rounds x 64 steps (2 passes), PPO up to 1 iterations x 64 "
                        "steps, 100% dynamic scenes"),
            std::string::npos)
      << output;
  EXPECT_TRUE(fs::exists(out / "nav_policy.pt"));
  EXPECT_NE(run_command({QUADNAV_EXE, "train", "nav", "--profile", "test", "--out", out.string(),
                         "--teacher", "oracle"},
                        &output),
            0);
  EXPECT_NE(output.find("--teacher"), std::string::npos) << output;
  // the trained policy evaluates with a sampling temperature; a temperature alone is refused
  const std::string model = (out / "nav_policy.pt").string();
  const fs::path csv = dir.path() / "eval" / "episodes.csv";
  ASSERT_EQ(run_command({QUADNAV_EXE, "eval", "nav", "--model", model, "--episodes", "2",
                         "--sample", "--temperature", "0.5", "--csv", csv.string()},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  EXPECT_NE(output.find("2 episodes (scene seeds 960000..960001): success"), std::string::npos)
      << output;
  // one row per episode, in seed order
  const std::string rows = testing::read_text(csv);
  EXPECT_EQ(rows.rfind("seed,outcome,steps,spl,collisions,geodesic_m\n960000,", 0), 0u) << rows;
  EXPECT_NE(rows.find("\n960001,"), std::string::npos) << rows;
  EXPECT_EQ(std::count(rows.begin(), rows.end(), '\n'), 3) << rows;
  EXPECT_EQ(output.find("validation scenes"), std::string::npos) << output;
  // by default unseen scenes; on the validation scenes a checkpoint was picked on, a note
  ASSERT_EQ(run_command({QUADNAV_EXE, "eval", "nav", "--model", model, "--episodes", "1",
                         "--first-seed", "900000"},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  EXPECT_NE(output.find("are train nav's validation scenes, which picked the checkpoint"),
            std::string::npos)
      << output;
  EXPECT_NE(
      run_command({QUADNAV_EXE, "eval", "nav", "--model", model, "--temperature", "0.5"}, &output),
      0);
  EXPECT_NE(output.find("--sample"), std::string::npos) << output;
  EXPECT_NE(
      run_command({QUADNAV_EXE, "eval", "nav", "--model", model, "--sample", "--temperature", "0"},
                  &output),
      0);
  EXPECT_NE(output.find("--temperature"), std::string::npos) << output;
  // what a stalled robot's actions become: a number of another mode is refused, not ignored
  EXPECT_EQ(run_command({QUADNAV_EXE, "eval", "nav", "--model", model, "--unstick", "hold",
                         "--unstick-back", "5"},
                        &output),
            2);
  EXPECT_NE(output.find("--unstick-back does nothing with --unstick hold: give --unstick back"),
            std::string::npos)
      << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "eval", "nav", "--model", model, "--unstick", "off",
                         "--unstick-window", "20"},
                        &output),
            2);
  EXPECT_NE(output.find("--unstick-window does nothing with --unstick off"), std::string::npos)
      << output;
  ASSERT_EQ(run_command({QUADNAV_EXE, "eval", "nav", "--model", model, "--episodes", "1",
                         "--sample", "--unstick", "hold", "--unstick-window", "10"},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  EXPECT_NE(output.find("unstick hold: stalled in"), std::string::npos) << output;
  // the physics step can be sim_service's 2 ms, as training over DDS steps it
  EXPECT_EQ(run_command({QUADNAV_EXE, "eval", "nav", "--model", model, "--episodes", "1",
                         "--substeps", "38"},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  // the benchmark's dynamic mode: people walking, small objects relocating
  EXPECT_EQ(run_command({QUADNAV_EXE, "eval", "nav", "--model", model, "--episodes", "1",
                         "--dynamic", "--first-seed", "960000"},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  EXPECT_NE(output.find("1 dynamic episodes (scene seeds 960000..960000)"), std::string::npos)
      << output;
  EXPECT_NE(run_command({QUADNAV_EXE, "eval", "nav", "--model", model, "--substeps", "0"}, &output),
            0);
  EXPECT_NE(output.find("--substeps"), std::string::npos) << output;
}

TEST(TrainNav, StartsPpoFromACheckpointWithoutDAggerAndRefusesOneThatDoesNotFit) {
  testing::TempDir dir;
  const fs::path first = dir.path() / "first";
  fs::path tuned = dir.path() / "tuned";
  std::string output;
  ASSERT_EQ(run_command({QUADNAV_EXE, "train", "nav", "--profile", "test", "--out", first.string(),
                         "--threads", "1"},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  const std::string start = (first / "nav_policy.pt").string();
  auto tune = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = {QUADNAV_EXE, "train",        "nav",       "--profile", "test",
                                     "--out",     tuned.string(), "--threads", "1"};
    args.insert(args.end(), extra.begin(), extra.end());
    return run_command(args, &output, {}, std::chrono::seconds(120));
  };
  ASSERT_EQ(tune({"--init", start}), 0) << output;
  EXPECT_NE(output.find("from " + start + " (no DAgger)"), std::string::npos) << output;
  const std::string log = testing::read_text(tuned / "nav_log.csv");
  // the start is scored first (the bar PPO must beat), nothing is cloned, PPO runs
  EXPECT_NE(log.find("\neval-init,0,"), std::string::npos) << log;
  EXPECT_EQ(log.find("\nbc,"), std::string::npos) << log;
  EXPECT_NE(log.find("\nppo,0,"), std::string::npos) << log;
  EXPECT_TRUE(fs::exists(tuned / "nav_policy.pt"));
  // a rerun must name the same start: the folder holds a run from that checkpoint
  EXPECT_EQ(tune({}), 1);
  EXPECT_NE(output.find("holds a run started from " + start + "; this one starts from DAgger"),
            std::string::npos)
      << output;
  ASSERT_EQ(tune({"--init", start}), 0) << output;
  const std::string again = testing::read_text(tuned / "nav_log.csv");
  EXPECT_EQ(again.find("\neval-init,", log.find("\neval-init,") + 1), std::string::npos) << again;
  // a checkpoint of another shape, a missing one, DAgger options beside it
  tuned = dir.path() / "other";
  EXPECT_EQ(tune({"--init", start, "--memory", "off"}), 2);
  EXPECT_NE(output.find(start + ": a net for 64 px depth, 62 task inputs and 25 actions; this run "
                                "needs 64 px, 3 and 25"),
            std::string::npos)
      << output;
  EXPECT_EQ(tune({"--init", (dir.path() / "none.pt").string()}), 2);
  EXPECT_NE(output.find("none.pt: no such checkpoint file"), std::string::npos) << output;
  // not a checkpoint: text, a pipe (it blocked the reader for ever)
  const fs::path text = dir.path() / "text.pt";
  std::ofstream(text) << "hello";
  EXPECT_EQ(tune({"--init", text.string()}), 2);
  EXPECT_NE(output.find("text.pt: not a readable checkpoint"), std::string::npos) << output;
  const fs::path pipe = dir.path() / "pipe.pt";
  ASSERT_EQ(mkfifo(pipe.c_str(), 0600), 0);
  EXPECT_EQ(tune({"--init", pipe.string()}), 2);
  EXPECT_NE(output.find("pipe.pt: not a regular file"), std::string::npos) << output;
  // the same to eval nav, which exited 1 for a bad checkpoint
  for (const fs::path& bad : {text, pipe}) {
    EXPECT_EQ(run_command({QUADNAV_EXE, "eval", "nav", "--model", bad.string(), "--episodes", "1"},
                          &output),
              2)
        << output;
    EXPECT_NE(output.find(bad.filename().string()), std::string::npos) << output;
  }
  EXPECT_EQ(tune({"--init", start, "--box-margin", "0.05", "--dds-envs", "2"}), 2);
  EXPECT_NE(output.find("--box-margin applies to the in-process box"), std::string::npos) << output;
  EXPECT_EQ(tune({"--init", start, "--box-margin", "0.3"}), 2) << output;
  // a margin is recorded, and a rerun must keep it
  tuned = dir.path() / "margin";
  ASSERT_EQ(tune({"--init", start, "--box-margin", "0.03"}), 0) << output;
  EXPECT_EQ(tune({"--init", start}), 1);
  EXPECT_NE(output.find("holds a run with box_margin_m 0.03; this one has 0"), std::string::npos)
      << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "eval", "nav", "--model", (tuned / "nav_policy.pt").string(),
                         "--episodes", "2", "--box-margin", "0.03"},
                        &output),
            0)
      << output;
  EXPECT_EQ(tune({"--init", start, "--bc-rounds", "2"}), 2);
  EXPECT_NE(output.find("--bc-rounds and --bc-epochs do not apply"), std::string::npos) << output;
}

// the pids of the `exe_name` processes running on `domain` (from /proc; empty when none)
std::vector<pid_t> processes_on(const std::string& exe_name, uint32_t domain) {
  std::vector<pid_t> pids;
  for (const auto& entry : fs::directory_iterator("/proc")) {
    const std::string name = entry.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    const std::string cmdline = testing::read_text(entry.path() / "cmdline");
    const std::string exe = cmdline.substr(0, cmdline.find('\0'));
    if (exe.size() >= exe_name.size() &&
        exe.compare(exe.size() - exe_name.size(), exe_name.size(), exe_name) == 0 &&
        cmdline.find(std::string("--domain") + '\0' + std::to_string(domain) + '\0') !=
            std::string::npos) {
      pids.push_back(static_cast<pid_t>(std::stoi(name)));
    }
  }
  return pids;
}

TEST(TrainNav, RunsItsEnvironmentsOnSimServiceProcessesOverDds) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "nav";
  const uint32_t d = testing::domains::kTrainNavDds;
  std::string output;
  ASSERT_EQ(run_command({QUADNAV_EXE, "train", "nav", "--profile", "test", "--out", out.string(),
                         "--threads", "1", "--dds-envs", "2", "--domain", std::to_string(d)},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  EXPECT_NE(output.find(fmt::format("2 sim_service processes on DDS domains {}..{}", d, d + 1)),
            std::string::npos)
      << output;
  const std::string log = testing::read_text(out / "nav_log.csv");
  EXPECT_NE(log.find("\nbc,0,"), std::string::npos) << log;
  EXPECT_NE(log.find("\nppo,0,"), std::string::npos) << log;
  EXPECT_TRUE(fs::exists(out / "nav_policy.pt"));
  // each environment sent its sim_service a generated scene, and the services ran it
  for (uint32_t k : {d, d + 1}) {
    EXPECT_TRUE(fs::exists(out / "dds" / fmt::format("domain{}.scene.yaml", k))) << k;
    EXPECT_TRUE(fs::exists(out / "dds" / fmt::format("sim-{}.log", k))) << k;
    EXPECT_TRUE(processes_on("sim_service", k).empty())
        << "a sim_service outlived the run on domain " << k;
  }
}

// --collision-weight sets eq. 2's omega_1: recorded, a rerun must keep it, a positive one is
// refused
TEST(TrainNav, ACollisionWeightIsRecordedAndARerunMustKeepIt) {
  testing::TempDir dir;
  const std::string out = (dir.path() / "nav").string();
  std::string output;
  auto train = [&](std::vector<std::string> extra) {
    std::vector<std::string> args{QUADNAV_EXE, "train", "nav",       "--profile", "test",
                                  "--out",     out,     "--threads", "1"};
    args.insert(args.end(), extra.begin(), extra.end());
    return run_command(args, &output, {}, std::chrono::seconds(120));
  };
  EXPECT_EQ(train({"--collision-weight", "0.5"}), 2) << output;
  EXPECT_EQ(train({"--collision-weight", "nan"}), 2) << output;
  // a crash reward where no episode ends in a crash would change nothing: refused
  EXPECT_EQ(train({"--crash-reward", "-5"}), 2) << output;
  EXPECT_NE(output.find("--crash-reward needs --dds-robot concrete"), std::string::npos) << output;
  EXPECT_EQ(train({"--crash-reward", "5"}), 2) << output;
  EXPECT_FALSE(fs::exists(out));
  ASSERT_EQ(train({"--collision-weight", "-0.5"}), 0) << output;
  EXPECT_NE(output.find("collision weight -0.5"), std::string::npos) << output;
  EXPECT_EQ(train({"--iterations", "2"}), 1) << output;
  EXPECT_NE(output.find("holds a run with collision_weight -0.5; this one has -0.1"),
            std::string::npos)
      << output;
}

// --dds-robot concrete: a controller_service walks the robot beside each sim_service
TEST(TrainNav, TrainsOnTheConcreteRobotWithAControllerBesideEachSim) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "nav";
  const uint32_t d = testing::domains::kTrainNavDdsConcrete;
  std::string output;
  ASSERT_EQ(run_command({QUADNAV_EXE, "train", "nav", "--profile", "test", "--out", out.string(),
                         "--threads", "1", "--dds-envs", "1", "--domain", std::to_string(d),
                         "--dds-robot", "concrete", "--bc-rounds", "0", "--crash-reward", "-5"},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  EXPECT_NE(output.find("collision weight -0.1, crash reward -5,"), std::string::npos) << output;
  EXPECT_NE(
      output.find(fmt::format(
          "1 sim_service + controller_service sets on DDS domains {}..{} (concrete robot)", d, d)),
      std::string::npos)
      << output;
  EXPECT_NE(testing::read_text(out / "nav_log.csv").find("\nppo,0,"), std::string::npos);
  EXPECT_NE(testing::read_text(out / "dds" / "sim.yaml").find("robot: concrete"),
            std::string::npos);
  EXPECT_TRUE(fs::exists(out / "dds" / fmt::format("controller-{}.log", d)));
  EXPECT_TRUE(processes_on("sim_service", d).empty()) << "a sim_service outlived the run";
  EXPECT_TRUE(processes_on("controller_service", d).empty())
      << "a controller_service outlived the run";
  EXPECT_NE(output.find("1 environments over DDS (concrete robot)"), std::string::npos) << output;
  EXPECT_NE(output.find("note: validation runs on the box"), std::string::npos) << output;
  // the folder holds a run on the concrete robot: a rerun on the box is refused, not mixed in
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "nav", "--profile", "test", "--out", out.string(),
                         "--threads", "1", "--bc-rounds", "0", "--iterations", "2"},
                        &output, {}, std::chrono::seconds(120)),
            1)
      << output;
  EXPECT_NE(output.find("holds a run with robot concrete; this one has abstract"),
            std::string::npos)
      << output;
  // and so is one on the concrete robot without the run's crash reward
  EXPECT_EQ(run_command({QUADNAV_EXE, "train", "nav", "--profile", "test", "--out", out.string(),
                         "--threads", "1", "--dds-envs", "1", "--domain", std::to_string(d),
                         "--dds-robot", "concrete", "--bc-rounds", "0", "--iterations", "2"},
                        &output, {}, std::chrono::seconds(120)),
            1)
      << output;
  EXPECT_NE(output.find("holds a run with crash_reward -5; this one has 0"), std::string::npos)
      << output;
  EXPECT_TRUE(processes_on("sim_service", d).empty()) << "a sim_service outlived the rerun";
}

TEST(TrainNav, ASimServiceKilledMidRunEndsItWithTheReasonNotAHang) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "nav";
  const uint32_t d = testing::domains::kTrainNavDdsKill;
  testing::ChildProcess run({QUADNAV_EXE, "train", "nav", "--profile", "quick", "--out",
                             out.string(), "--threads", "1", "--bc-rounds", "0", "--iterations",
                             "1000", "--dds-envs", "1", "--domain", std::to_string(d)},
                            {}, (dir.path() / "run.log").string());
  ASSERT_TRUE(testing::wait_until(
      [&] { return fs::exists(out / "dds" / fmt::format("domain{}.scene.yaml", d)); },
      std::chrono::seconds(60)))
      << testing::read_text(dir.path() / "run.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // into the rollout
  const std::vector<pid_t> pids = processes_on("sim_service", d);
  ASSERT_EQ(pids.size(), 1u);
  ASSERT_EQ(kill(pids[0], SIGKILL), 0);
  int status = 0;
  ASSERT_TRUE(run.wait_exit(std::chrono::seconds(30), &status))
      << testing::read_text(dir.path() / "run.log");
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << status;
  const std::string why = testing::read_text(dir.path() / "run.log");
  EXPECT_NE(why.find(fmt::format("DDS training environment on domain {}", d)), std::string::npos)
      << why;
  EXPECT_NE(why.find("sim_service was killed by signal 9"), std::string::npos) << why;
}

TEST(TrainNav, AControllerKilledMidRunEndsItWithTheReasonAndTakesTheSimWithIt) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "nav";
  const uint32_t d = testing::domains::kTrainNavDdsConcreteKill;
  testing::ChildProcess run(
      {QUADNAV_EXE, "train", "nav", "--profile", "quick", "--out", out.string(), "--threads", "1",
       "--bc-rounds", "0", "--iterations", "1000", "--dds-envs", "1", "--domain", std::to_string(d),
       "--dds-robot", "concrete"},
      {}, (dir.path() / "run.log").string());
  ASSERT_TRUE(testing::wait_until(
      [&] { return fs::exists(out / "dds" / fmt::format("domain{}.scene.yaml", d)); },
      std::chrono::seconds(60)))
      << testing::read_text(dir.path() / "run.log");
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // into the rollout
  const std::vector<pid_t> pids = processes_on("controller_service", d);
  ASSERT_EQ(pids.size(), 1u);
  ASSERT_EQ(kill(pids[0], SIGKILL), 0);
  int status = 0;
  ASSERT_TRUE(run.wait_exit(std::chrono::seconds(30), &status))
      << testing::read_text(dir.path() / "run.log");
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << status;
  const std::string why = testing::read_text(dir.path() / "run.log");
  EXPECT_NE(why.find(fmt::format("DDS training environment on domain {}", d)), std::string::npos)
      << why;
  EXPECT_NE(why.find("controller_service was killed by signal 9"), std::string::npos) << why;
  EXPECT_TRUE(testing::wait_until([&] { return processes_on("sim_service", d).empty(); },
                                  std::chrono::seconds(5)));
}

TEST(TrainNav, CtrlCStopsARunOverDdsAtOnceAndTakesItsSimServicesWithIt) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "nav";
  const uint32_t d = testing::domains::kTrainNavDdsStop;
  testing::ChildProcess run({QUADNAV_EXE, "train", "nav", "--profile", "quick", "--out",
                             out.string(), "--threads", "1", "--bc-rounds", "0", "--iterations",
                             "1000", "--dds-envs", "1", "--domain", std::to_string(d)},
                            {}, (dir.path() / "run.log").string());
  ASSERT_TRUE(testing::wait_until(
      [&] { return fs::exists(out / "dds" / fmt::format("domain{}.scene.yaml", d)); },
      std::chrono::seconds(60)))
      << testing::read_text(dir.path() / "run.log");
  ASSERT_EQ(processes_on("sim_service", d).size(), 1u);
  run.signal(SIGINT);
  int status = 0;
  ASSERT_TRUE(run.wait_exit(std::chrono::seconds(10), &status))
      << testing::read_text(dir.path() / "run.log");
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << status;
  EXPECT_NE(testing::read_text(dir.path() / "run.log").find("rerun the same command to continue"),
            std::string::npos)
      << testing::read_text(dir.path() / "run.log");
  EXPECT_TRUE(testing::wait_until([&] { return processes_on("sim_service", d).empty(); },
                                  std::chrono::seconds(5)));
}

// a checkpoint is looked for only when an arm asked for walks with it: the no-offset arm runs
// without either (it failed on the RL file before 2026-12-24); one named for an arm that is
// not walked is refused (since 2026-12-25: it would be taken for one in use), and the
// classifier arm refuses a missing one naming it
TEST(EvalFoothold, LooksOnlyForTheCheckpointsItsArmsWalkWith) {
  testing::TempDir dir;
  const std::string missing = (dir.path() / "missing.pt").string();
  std::string output;
  ASSERT_EQ(run_command({QUADNAV_EXE, "eval", "foothold", "--decisions", "4", "--arms", "zero"},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  EXPECT_NE(output.find("zero: 4 decisions: collision-free"), std::string::npos) << output;
  EXPECT_EQ(run_command({QUADNAV_EXE, "eval", "foothold", "--decisions", "4", "--arms", "zero",
                         "--rl-model", missing},
                        &output, {}, std::chrono::seconds(120)),
            2);
  EXPECT_NE(output.find("--rl-model " + missing + ": only an arm that walks with it uses it"),
            std::string::npos)
      << output;
  EXPECT_NE(run_command({QUADNAV_EXE, "eval", "foothold", "--decisions", "4", "--arms",
                         "classifier", "--classifier", missing},
                        &output, {}, std::chrono::seconds(120)),
            0);
  EXPECT_NE(output.find(missing), std::string::npos) << output;
}

TEST(TrainFootholdRl, TrainsResumesAndStopsCleanlyOnSigint) {
  testing::TempDir dir;
  const fs::path out = dir.path() / "rl";
  std::string output;
  ASSERT_EQ(run_command({QUADNAV_EXE, "train", "foothold-rl", "--profile", "test", "--out",
                         out.string(), "--threads", "1"},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  for (const char* f : {"foothold_rl.pt", "foothold_rl_latest.pt", "foothold_rl_log.csv"}) {
    EXPECT_TRUE(fs::exists(out / f)) << f;
  }
  const std::string log = testing::read_text(out / "foothold_rl_log.csv");
  EXPECT_NE(log.find("\nppo,1,16,"), std::string::npos) << log;
  EXPECT_NE(log.find("\nppo,2,32,"), std::string::npos) << log;
  for (const char* arm : {"\neval-policy,", "\neval-zero,", "\neval-random,"}) {
    EXPECT_NE(log.find(arm), std::string::npos) << arm << "\n" << log;
  }
  EXPECT_NE(output.find("eval-zero over 8 decisions: collision-free"), std::string::npos) << output;
  // a rerun with a larger budget continues from decision 32: nothing is trained twice
  ASSERT_EQ(run_command({QUADNAV_EXE, "train", "foothold-rl", "--profile", "test", "--out",
                         out.string(), "--threads", "1", "--steps", "64"},
                        &output, {}, std::chrono::seconds(120)),
            0)
      << output;
  const std::string again = testing::read_text(out / "foothold_rl_log.csv");
  EXPECT_NE(again.find("\nppo,4,64,"), std::string::npos) << again;
  EXPECT_EQ(again.find("\nppo,1,", again.find("\nppo,1,") + 1), std::string::npos) << again;

  // Ctrl-C in a long run: it saves what it has and ends at once
  const fs::path long_out = dir.path() / "long";
  testing::ChildProcess run({QUADNAV_EXE, "train", "foothold-rl", "--profile", "test", "--out",
                             long_out.string(), "--threads", "1", "--steps", "1000000"},
                            {}, (dir.path() / "long.log").string());
  ASSERT_TRUE(testing::wait_until(
      [&] {
        return testing::read_text(long_out / "foothold_rl_log.csv").find("\nppo,3,") !=
               std::string::npos;
      },
      std::chrono::seconds(60)));
  run.signal(SIGINT);
  int status = 0;
  ASSERT_TRUE(run.wait_exit(std::chrono::seconds(10), &status));
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  EXPECT_NE(testing::read_text(long_out / "foothold_rl_log.csv").find("\nstopped,"),
            std::string::npos);
  EXPECT_TRUE(fs::exists(long_out / "foothold_rl.pt"));
  EXPECT_NE(testing::read_text(dir.path() / "long.log").find("rerun to continue"),
            std::string::npos);

  EXPECT_EQ(
      run_command({QUADNAV_EXE, "train", "foothold-rl", "--profile", "huge", "--out", out.string()},
                  &output),
      2);
}

}  // namespace
}  // namespace quadnav

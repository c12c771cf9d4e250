// `quadnav launch` with real processes: readiness over DDS, a killed process noticed within
// 1 s, restart policy, clean stop on SIGINT, and bad launch files that start nothing.

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <fstream>
#include <regex>

#include "quadnav/services/clock.hpp"
#include "test_support.hpp"

namespace quadnav {
namespace {

using ::testing::HasSubstr;
using testing::wait_until;

struct Event {
  int64_t wall_ns = 0;
  std::string kind;
  std::string process;
  int pid = 0;
};

std::vector<Event> read_events(const std::filesystem::path& run_dir) {
  std::vector<Event> events;
  std::ifstream in(run_dir / "events.jsonl");
  static const std::regex re(
      R"re(\{"wall_ns": (\d+), "event": "([a-z_]+)", "process": "([^"]*)", "pid": (-?\d+))re");
  std::string line;
  while (std::getline(in, line)) {
    std::smatch m;
    if (std::regex_search(line, m, re)) {
      events.push_back({std::stoll(m[1]), m[2], m[3], std::stoi(m[4])});
    }
  }
  return events;
}

int count(const std::vector<Event>& events, const std::string& kind, const std::string& process) {
  int n = 0;
  for (const auto& e : events) n += (e.kind == kind && e.process == process) ? 1 : 0;
  return n;
}

const Event* last(const std::vector<Event>& events, const std::string& kind,
                  const std::string& process) {
  const Event* found = nullptr;
  for (const auto& e : events) {
    if (e.kind == kind && e.process == process) found = &e;
  }
  return found;
}

std::filesystem::path write_set(const testing::TempDir& dir, const std::string& restart,
                                const std::string& extra = "") {
  const auto file = dir.path() / "set.yaml";
  std::ofstream(file) << "name: test\n"
                      << extra << "processes:\n"
                      << "  - {name: sim, executable: " << SIM_SERVICE_EXE
                      << ", args: [--log-level, warn]}\n"
                      << "  - {name: controller, executable: " << CONTROLLER_SERVICE_EXE
                      << ", args: [--log-level, warn], restart: " << restart
                      << ", max_restarts: 1, restart_delay_ms: 100}\n";
  return file;
}

TEST(Launcher, KilledRequiredProcessIsNoticedWithinOneSecondAndStopsTheSet) {
  testing::TempDir dir;
  const auto set = write_set(dir, "never");
  const auto run = dir.path() / "run";
  testing::ChildProcess launcher({QUADNAV_EXE, "launch", set.string(), "--run-dir", run.string(),
                                  "--domain", std::to_string(testing::domains::kLauncherKill)},
                                 {}, (dir.path() / "launcher.out").string());
  ASSERT_TRUE(wait_until([&] { return count(read_events(run), "all_ready", "") == 1; },
                         std::chrono::seconds(20)));
  const auto events = read_events(run);
  const int ctl_pid = last(events, "started", "controller")->pid;
  const int sim_pid = last(events, "started", "sim")->pid;

  const int64_t killed_at = services::Clock::wall_ns();
  ASSERT_EQ(kill(ctl_pid, SIGKILL), 0);
  int status = 0;
  ASSERT_TRUE(launcher.wait_exit(std::chrono::seconds(5), &status)) << "the launcher kept running";
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << "status " << status;

  const std::vector<Event> after = read_events(run);
  const Event* exited = last(after, "exited", "controller");
  ASSERT_NE(exited, nullptr);
  const double noticed_s = static_cast<double>(exited->wall_ns - killed_at) * 1e-9;
  EXPECT_LT(noticed_s, 1.0) << "noticed after " << noticed_s << " s";
  EXPECT_FALSE(testing::process_alive(sim_pid)) << "sim_service left running";
  EXPECT_FALSE(testing::process_alive(ctl_pid));
}

TEST(Launcher, RestartPolicyBringsAProcessBackAndSigintStopsEverything) {
  testing::TempDir dir;
  const auto set = write_set(dir, "on-failure");
  const auto run = dir.path() / "run";
  testing::ChildProcess launcher({QUADNAV_EXE, "launch", set.string(), "--run-dir", run.string(),
                                  "--domain", std::to_string(testing::domains::kLauncherRestart)},
                                 {}, (dir.path() / "launcher.out").string());
  ASSERT_TRUE(wait_until([&] { return count(read_events(run), "all_ready", "") == 1; },
                         std::chrono::seconds(20)));
  const int first_pid = last(read_events(run), "started", "controller")->pid;
  ASSERT_EQ(kill(first_pid, SIGKILL), 0);
  ASSERT_TRUE(wait_until([&] { return count(read_events(run), "ready", "controller") == 2; },
                         std::chrono::seconds(20)))
      << "the controller was not restarted and ready again";
  const auto events = read_events(run);
  const int second_pid = last(events, "started", "controller")->pid;
  EXPECT_NE(second_pid, first_pid);
  EXPECT_EQ(count(events, "restarting", "controller"), 1);
  EXPECT_TRUE(launcher.running());

  launcher.signal(SIGINT);
  int status = 0;
  ASSERT_TRUE(launcher.wait_exit(std::chrono::seconds(5), &status));
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "status " << status;
  EXPECT_FALSE(testing::process_alive(second_pid));
  EXPECT_FALSE(testing::process_alive(last(events, "started", "sim")->pid));
}

TEST(Launcher, ProcessThatNeverBecomesHealthyFailsTheSet) {
  testing::TempDir dir;
  const auto set = dir.path() / "set.yaml";
  std::ofstream(set) << "name: t\nready_timeout_s: 1\nprocesses:\n"
                     << "  - {name: mute, executable: /bin/sleep, args: ['30']}\n";
  std::string out;
  const int64_t t0 = services::Clock::steady_ns();
  const int code = testing::run_command(
      {QUADNAV_EXE, "launch", set.string(), "--run-dir", (dir.path() / "run").string(), "--domain",
       std::to_string(testing::domains::kLauncherSignal)},
      &out);
  EXPECT_EQ(code, 1);
  EXPECT_THAT(out, HasSubstr("mute did not report healthy within 1.0 s"));
  EXPECT_LT(static_cast<double>(services::Clock::steady_ns() - t0) * 1e-9, 10.0);
  const std::vector<Event> events = read_events(dir.path() / "run");
  const Event* started = last(events, "started", "mute");
  ASSERT_NE(started, nullptr);
  EXPECT_FALSE(testing::process_alive(started->pid)) << "the silent process was left running";
}

// a process that is not required and misses its ready timeout is killed and left down, as
// one that crashed would be; the set runs on
TEST(Launcher, AnOptionalProcessThatNeverBecomesHealthyIsKilledAndTheSetRunsOn) {
  testing::TempDir dir;
  const auto set = dir.path() / "set.yaml";
  std::ofstream(set) << "name: t\nready_timeout_s: 1\nprocesses:\n"
                     << "  - {name: mute, executable: /bin/sleep, args: ['30'], required: false}\n"
                     << "  - {name: idle, executable: /bin/sleep, args: ['30'], health: false}\n";
  std::string out;
  const int code = testing::run_command(
      {QUADNAV_EXE, "launch", set.string(), "--run-dir", (dir.path() / "run").string(), "--domain",
       std::to_string(testing::domains::kLauncherOptional), "--duration", "3"},
      &out);
  EXPECT_EQ(code, 0) << out;
  EXPECT_THAT(out, HasSubstr("mute did not report healthy within 1.0 s: killing it"));
  EXPECT_THAT(out, HasSubstr("stays down"));
  const std::vector<Event> events = read_events(dir.path() / "run");
  const Event* started = last(events, "started", "mute");
  ASSERT_NE(started, nullptr);
  EXPECT_FALSE(testing::process_alive(started->pid));
}

// a process whose main loop stalls while its health thread runs on: its health says FAILED,
// the launcher kills it once it has not exited within health_timeout_s, and its restart
// policy applies as for a crash (here: one restart, which stalls too, then the set fails)
TEST(Launcher, AProcessWhoseMainLoopStallsIsKilledAndRestarted) {
  testing::TempDir dir;
  const auto config = dir.path() / "stall.yaml";
  std::ofstream(config) << "stall_after_ms: 2000\nstall_timeout_ms: 500\n";
  const auto set = dir.path() / "set.yaml";
  std::ofstream(set) << "name: t\nhealth_timeout_s: 1\nprocesses:\n"
                     << "  - {name: stuck, executable: " << STALL_SERVICE_EXE
                     << ", args: [--config, " << config.string()
                     << "], restart: on-failure, max_restarts: 1, restart_delay_ms: 100}\n";
  std::string out;
  const int64_t t0 = services::Clock::steady_ns();
  const int code = testing::run_command(
      {QUADNAV_EXE, "launch", set.string(), "--run-dir", (dir.path() / "run").string(), "--domain",
       std::to_string(testing::domains::kLauncherStall), "--duration", "30"},
      &out);
  EXPECT_EQ(code, 1) << out;
  EXPECT_LT(static_cast<double>(services::Clock::steady_ns() - t0) * 1e-9, 25.0);
  EXPECT_THAT(out, HasSubstr("stuck reports failure: main loop 'work' stalled: no turn for"));
  EXPECT_THAT(out, HasSubstr("still runs: killing it"));
  EXPECT_THAT(
      out,
      HasSubstr(
          "required process stuck was killed 1.0 s after it reported 'main loop 'work' stalled"));
  const std::vector<Event> events = read_events(dir.path() / "run");
  EXPECT_EQ(count(events, "failed", "stuck"), 2);
  EXPECT_EQ(count(events, "stuck", "stuck"), 2);
  EXPECT_EQ(count(events, "restarting", "stuck"), 1);
  EXPECT_EQ(count(events, "ready", "stuck"), 2);
  for (const auto& e : events) {
    if (e.kind == "started") {
      EXPECT_FALSE(testing::process_alive(e.pid)) << e.pid;
    }
  }
}

TEST(Launcher, BadLaunchFilesStartNothing) {
  testing::TempDir dir;
  const auto missing_exe = dir.path() / "missing_exe.yaml";
  std::ofstream(missing_exe) << "name: t\nprocesses:\n  - {name: a, executable: " << SIM_SERVICE_EXE
                             << "}\n  - {name: b, executable: no_such_binary_here}\n";
  std::string out;
  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "launch", missing_exe.string(), "--run-dir",
                                  (dir.path() / "r1").string()},
                                 &out),
            2);
  EXPECT_THAT(out, HasSubstr(missing_exe.string() + ": key 'processes[1].executable'"));
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "r1" / "events.jsonl"))
      << "something was started";

  const auto missing_dds = dir.path() / "missing_dds.yaml";
  std::ofstream(missing_dds) << "name: t\ndds_config: nope.xml\nprocesses:\n"
                             << "  - {name: a, executable: " << SIM_SERVICE_EXE << "}\n";
  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "launch", missing_dds.string()}, &out), 2);
  EXPECT_THAT(out, HasSubstr("nope.xml: DDS config file not found"));

  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "launch", "/nonexistent/set.yaml"}, &out), 2);
  EXPECT_THAT(out, HasSubstr("/nonexistent/set.yaml"));
}

}  // namespace
}  // namespace quadnav

// Launch files: what a valid one gives, and a clear error for each kind of mistake; the
// machine-wide claims on DDS domains that keep two process sets apart.

#include "quadnav/orchestrator/launch_set.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <fmt/format.h>

#include "quadnav/orchestrator/child_process.hpp"

#include "test_support.hpp"

namespace quadnav::orchestrator {
namespace {

namespace fs = std::filesystem;
using services::Config;
using services::ConfigError;
using ::testing::HasSubstr;

const std::filesystem::path kBinDir = std::filesystem::path(SIM_SERVICE_EXE).parent_path();

std::string error_of(const std::string& yaml, const std::filesystem::path& base = "/tmp") {
  try {
    load_launch_set(Config::from_string(yaml, "set.yaml"), base, kBinDir);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(LaunchSet, ReadsProcessesAndDefaults) {
  const LaunchSet set = load_launch_set(
      Config::from_string("name: two\ndomain: 9\nprocesses:\n"
                          "  - {name: sim, executable: sim_service, args: [--log-level, warn]}\n"
                          "  - {name: ctl, executable: controller_service, domain: 10,\n"
                          "     required: false, restart: on-failure, max_restarts: 2,\n"
                          "     env: {A: b}}\n",
                          "set.yaml"),
      "/tmp", kBinDir);
  ASSERT_EQ(set.processes.size(), 2u);
  EXPECT_EQ(set.name, "two");
  EXPECT_EQ(set.processes[0].executable, kBinDir / "sim_service");
  EXPECT_EQ(set.processes[0].domain, 9u);
  EXPECT_EQ(set.processes[0].args, (std::vector<std::string>{"--log-level", "warn"}));
  EXPECT_TRUE(set.processes[0].required);
  EXPECT_EQ(set.processes[0].restart, RestartPolicy::kNever);
  EXPECT_EQ(set.processes[1].domain, 10u);
  EXPECT_FALSE(set.processes[1].required);
  EXPECT_EQ(set.processes[1].restart, RestartPolicy::kOnFailure);
  EXPECT_EQ(set.processes[1].max_restarts, 2);
  EXPECT_EQ(set.processes[1].env.at("A"), "b");
  EXPECT_THAT(set.dds_config_xml, HasSubstr("127.0.0.1"));
}

TEST(LaunchSet, EmbeddedLocalSetHasEveryService) {
  const LaunchSet set = embedded_local_set(kBinDir);
  std::vector<std::string> exes;
  for (const auto& p : set.processes) exes.push_back(p.executable.filename().string());
  EXPECT_THAT(exes, ::testing::UnorderedElementsAre("sim_service", "controller_service",
                                                    "perception_service"));
}

TEST(LaunchSet, MissingExecutableIsNamed) {
  const std::string msg =
      error_of("name: x\nprocesses:\n  - {name: a, executable: no_such_service_exe}\n");
  EXPECT_THAT(msg, HasSubstr("set.yaml: key 'processes[0].executable'"));
  EXPECT_THAT(msg, HasSubstr("'no_such_service_exe' not found"));
  EXPECT_THAT(error_of("name: x\nprocesses:\n  - {name: a, executable: ./missing/bin}\n"),
              HasSubstr("does not exist"));
}

TEST(LaunchSet, OtherMistakes) {
  EXPECT_THAT(
      error_of("name: x\nprocesses:\n  - {name: a, executable: sim_service, restrat: always}\n"),
      HasSubstr("key 'processes[0].restrat'"));
  EXPECT_THAT(
      error_of("name: x\nprocesses:\n  - {name: a, executable: sim_service, restart: sometimes}\n"),
      HasSubstr("'sometimes' is not one of"));
  EXPECT_THAT(error_of("name: x\nprocesses:\n  - {name: a, executable: sim_service}\n"
                       "  - {name: a, executable: sim_service}\n"),
              HasSubstr("used twice"));
  EXPECT_THAT(error_of("name: x\nprocesses: []\n"), HasSubstr("at least one process"));
  EXPECT_THAT(error_of("processes:\n  - {name: a, executable: sim_service}\n"),
              HasSubstr("key 'name': is required"));
  EXPECT_THAT(
      error_of("name: x\ndomain: 500\nprocesses:\n  - {name: a, executable: sim_service}\n"),
      HasSubstr("out of range"));
  EXPECT_THAT(error_of("name: x\ndds_config: nowhere.xml\nprocesses:\n"
                       "  - {name: a, executable: sim_service}\n"),
              HasSubstr("DDS config file not found"));
  // what the launcher sets and watches a process by is not the process's to override
  EXPECT_THAT(error_of("name: x\nprocesses:\n"
                       "  - {name: a, executable: sim_service, args: [--domain, '7']}\n"),
              HasSubstr("processes[0].args': '--domain' is the launcher's to set"));
  EXPECT_THAT(error_of("name: x\nprocesses:\n"
                       "  - {name: a, executable: sim_service, args: ['--dds-config=lan.xml']}\n"),
              HasSubstr("is the launcher's to set"));
  EXPECT_THAT(error_of("name: x\nprocesses:\n"
                       "  - {name: a, executable: sim_service, env: {CYCLONEDDS_URI: x}}\n"),
              HasSubstr("processes[0].env': CYCLONEDDS_URI is the launcher's to set"));
}

TEST(LaunchSet, DdsConfigFileResolvesFromTheLaunchFolder) {
  testing::TempDir dir;
  std::ofstream(dir.path() / "dds.xml") << "<CycloneDDS><Domain id=\"any\"/></CycloneDDS>";
  const LaunchSet set =
      load_launch_set(Config::from_string("name: x\ndds_config: dds.xml\nprocesses:\n"
                                          "  - {name: a, executable: sim_service}\n",
                                          "set.yaml"),
                      dir.path(), kBinDir);
  EXPECT_EQ(set.dds_config_uri, "file://" + (dir.path() / "dds.xml").string());
}

// each case claims domains in its own lock folder, so it sees no other run's claims
class DomainLockTest : public ::testing::Test {
 protected:
  void SetUp() override { setenv("QUADNAV_LOCK_DIR", (dir_.path() / "locks").c_str(), 1); }
  void TearDown() override { unsetenv("QUADNAV_LOCK_DIR"); }
  testing::TempDir dir_;
};

TEST_F(DomainLockTest, AHeldDomainIsRefusedNamingItsHolderOrSkipped) {
  DomainLock held;
  std::string by;
  ASSERT_TRUE(DomainLock::try_take(41, "quadnav bench --out runs/a", &held, &by));
  DomainLock other;
  EXPECT_FALSE(DomainLock::try_take(41, "quadnav bench --out runs/b", &other, &by));
  EXPECT_THAT(by, HasSubstr("quadnav bench --out runs/a"));
  EXPECT_THAT(by, HasSubstr("pid " + std::to_string(getpid())));

  // given domains: refused, with the holder and where a free run of them starts
  try {
    claim_domains(40, 2, true, "quadnav bench --out runs/b");
    ADD_FAILURE() << "domain 41 is held";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("DDS domain 41 is in use on this machine by pid"));
    EXPECT_THAT(e.what(), HasSubstr("runs/a"));
    EXPECT_THAT(e.what(), HasSubstr("e.g. 42"));
  }
  // the refused claim let go of domain 40, which it had taken first
  {
    DomainLock free40;
    EXPECT_TRUE(DomainLock::try_take(40, "probe", &free40, &by));
  }
  // the default: the first free ones
  const std::vector<DomainLock> got = claim_domains(40, 2, false, "quadnav bench --out runs/b");
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].domain(), 40u);
  EXPECT_EQ(got[1].domain(), 42u);
  EXPECT_THROW(claim_domains(231, 3, false, "x"), std::invalid_argument);

  // released when the holder goes: a retake succeeds
  held = DomainLock();
  DomainLock again;
  EXPECT_TRUE(DomainLock::try_take(41, "quadnav launch", &again, &by));
}

TEST_F(DomainLockTest, AnotherProcessesClaimHoldsUntilItDies) {
  int ready[2];
  ASSERT_EQ(pipe(ready), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    DomainLock mine;
    std::string by;
    const bool ok = DomainLock::try_take(50, "the other run", &mine, &by);
    const char c = ok ? 'y' : 'n';
    if (write(ready[1], &c, 1) != 1) _exit(3);
    pause();  // until killed
    _exit(0);
  }
  char c = 0;
  ASSERT_EQ(read(ready[0], &c, 1), 1);
  ASSERT_EQ(c, 'y');
  std::string by;
  DomainLock lock;
  EXPECT_FALSE(DomainLock::try_take(50, "this run", &lock, &by));
  EXPECT_THAT(by, HasSubstr("pid " + std::to_string(child) + ": the other run"));
  kill(child, SIGKILL);  // no clean-up of its own: the kernel drops the lock
  waitpid(child, nullptr, 0);
  EXPECT_TRUE(DomainLock::try_take(50, "this run", &lock, &by));
  close(ready[0]);
  close(ready[1]);
}

TEST_F(DomainLockTest, AnUnusableLockFolderIsNamed) {
  setenv("QUADNAV_LOCK_DIR", "/proc/quadnav-cannot-be-here", 1);
  DomainLock lock;
  std::string by;
  try {
    DomainLock::try_take(40, "x", &lock, &by);
    ADD_FAILURE() << "no lock folder can be made there";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("/proc/quadnav-cannot-be-here/domain-40.lock"));
    EXPECT_THAT(e.what(), HasSubstr("QUADNAV_LOCK_DIR"));
  }
}

TEST(WorkerCpuSets, OneWorkerRunsAnywhereMoreShareTheCpus) {
  using Sets = std::vector<std::vector<int>>;
  // one worker, or one CPU: nothing pinned
  EXPECT_EQ(worker_cpu_sets({0, 1}, 1), Sets({{}}));
  EXPECT_EQ(worker_cpu_sets({3}, 2), Sets({{}, {}}));
  // as many or more CPUs than workers: even runs, the first ones a CPU longer
  EXPECT_EQ(worker_cpu_sets({0, 1}, 2), Sets({{0}, {1}}));
  EXPECT_EQ(worker_cpu_sets({0, 1, 2, 3}, 2), Sets({{0, 1}, {2, 3}}));
  EXPECT_EQ(worker_cpu_sets({2, 3, 5, 7, 8}, 2), Sets({{2, 3, 5}, {7, 8}}));
  // more workers than CPUs: round the CPUs
  EXPECT_EQ(worker_cpu_sets({4, 6}, 3), Sets({{4}, {6}, {4}}));
}

TEST(SpawnService, RunsOnTheCpusItIsGiven) {
  testing::TempDir dir;
  const fs::path exe = dir.path() / "report_cpus";
  std::ofstream(exe) << "#!/bin/sh\ngrep Cpus_allowed_list /proc/self/status\n";
  fs::permissions(exe, fs::perms::owner_all);
  const std::vector<int> cpus = allowed_cpus();
  ASSERT_FALSE(cpus.empty());
  ServiceLaunch l;
  l.exe = exe;
  l.log = dir.path() / "out.log";
  l.cpus = {cpus.back()};
  const pid_t pid = spawn_service(l);
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << log_tail(l.log);
  EXPECT_THAT(log_tail(l.log), HasSubstr("Cpus_allowed_list:\t" + std::to_string(cpus.back())));

  l.cpus = {-1};
  EXPECT_THROW(spawn_service(l), std::runtime_error);
}

// the CPUs of a worker that is done pass to a set still running: all of its threads move
TEST(SetProcessCpus, MovesEveryThreadOfARunningProcess) {
  const std::vector<int> cpus = allowed_cpus();
  if (cpus.size() < 2) GTEST_SKIP() << "one CPU: nothing to move to";
  testing::TempDir dir;
  const fs::path exe = dir.path() / "wait";
  std::ofstream(exe) << "#!/bin/sh\nexec sleep 30\n";
  fs::permissions(exe, fs::perms::owner_all);
  ServiceLaunch l;
  l.exe = exe;
  l.log = dir.path() / "out.log";
  l.cpus = {cpus.front()};
  const pid_t pid = spawn_service(l);
  // the child sets its mask before it execs: wait for the exec
  ASSERT_TRUE(testing::wait_until(
      [&] {
        std::ifstream cmdline("/proc/" + std::to_string(pid) + "/cmdline");
        std::string argv0;
        std::getline(cmdline, argv0, '\0');
        return argv0 == "sleep";
      },
      std::chrono::seconds(10)));
  auto allowed = [&] {
    std::ifstream status("/proc/" + std::to_string(pid) + "/status");
    std::string line;
    while (std::getline(status, line)) {
      if (line.rfind("Cpus_allowed_list:", 0) == 0) return line.substr(line.find('\t') + 1);
    }
    return std::string();
  };
  EXPECT_EQ(allowed(), std::to_string(cpus.front()));
  EXPECT_TRUE(set_process_cpus(pid, {cpus[0], cpus[1]}));
  EXPECT_EQ(allowed(), cpus[1] == cpus[0] + 1 ? fmt::format("{}-{}", cpus[0], cpus[1])
                                              : fmt::format("{},{}", cpus[0], cpus[1]));
  EXPECT_FALSE(set_process_cpus(pid, {-1}));
  stop_service(pid);
  EXPECT_FALSE(set_process_cpus(pid, cpus)) << "the process is gone";
}

}  // namespace
}  // namespace quadnav::orchestrator

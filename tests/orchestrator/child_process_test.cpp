// Worker processes as `quadnav bench` starts them: pinned to a CPU when asked, refused with a
// clear error for a CPU this process may not use.

#include "quadnav/orchestrator/child_process.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sched.h>
#include <sys/stat.h>

#include <chrono>
#include <fstream>
#include <string>
#include <thread>

#include <fmt/format.h>

namespace quadnav::orchestrator {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// a stand-in service: ignores the service arguments and sleeps
fs::path sleeper(const fs::path& dir) {
  fs::create_directories(dir);
  const fs::path exe = dir / "sleeper.sh";
  std::ofstream(exe) << "#!/bin/sh\nexec sleep 30\n";
  chmod(exe.c_str(), 0755);
  return exe;
}

std::string allowed_cpus(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("Cpus_allowed_list:", 0) == 0) {
      const size_t start = line.find_first_not_of(" \t", line.find(':') + 1);
      return line.substr(start);
    }
  }
  return "";
}

TEST(ChildProcess, RunsAPinnedServiceOnItsCpuOnly) {
  const std::vector<int> cpus = usable_cpus();
  ASSERT_FALSE(cpus.empty());
  const fs::path dir = fs::temp_directory_path() / ("quadnav_pin_" + std::to_string(getpid()));
  ServiceLaunch l;
  l.exe = sleeper(dir);
  l.log = dir / "sleeper.log";
  l.cpu = cpus.back();
  const pid_t pid = spawn_service(l);
  EXPECT_EQ(allowed_cpus(pid), std::to_string(cpus.back()));
  // and after exec, in the service itself
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(allowed_cpus(pid), std::to_string(cpus.back()));
  stop_service(pid, std::chrono::milliseconds(500));
  EXPECT_TRUE(allowed_cpus(pid).empty()) << "the child was not reaped";
  fs::remove_all(dir);
}

TEST(ChildProcess, RefusesACpuItMayNotUse) {
  ServiceLaunch l;
  l.exe = "/bin/true";
  l.cpu = CPU_SETSIZE - 1;
  try {
    spawn_service(l);
    FAIL() << "a CPU outside the affinity mask was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr(fmt::format("CPU {}", CPU_SETSIZE - 1)));
  }
}

TEST(ChildProcess, PinsTheCallingThread) {
  const int cpu = usable_cpus().front();
  int ran_on = -1;
  std::thread t([&] {
    pin_this_thread(cpu);
    ran_on = sched_getcpu();
  });
  t.join();
  EXPECT_EQ(ran_on, cpu);
}

}  // namespace
}  // namespace quadnav::orchestrator

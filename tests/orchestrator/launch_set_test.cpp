// Launch files: what a valid one gives, and a clear error for each kind of mistake.

#include "quadnav/orchestrator/launch_set.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>

#include "test_support.hpp"

namespace quadnav::orchestrator {
namespace {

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

}  // namespace
}  // namespace quadnav::orchestrator

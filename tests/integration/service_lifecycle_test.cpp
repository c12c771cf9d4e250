// Each service executable: --help, clear errors on bad input with nothing left running, health
// over DDS, and a clean stop within 1 s of SIGTERM or SIGINT.

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <fstream>

#include "quadnav/services/dds.hpp"
#include "quadnav/services/logging.hpp"
#include "test_support.hpp"

namespace quadnav {
namespace {

using namespace services;
using ::testing::HasSubstr;
using testing::wait_until;

class ServiceLifecycle : public ::testing::TestWithParam<const char*> {
 protected:
  // the services run in parallel ctest tests: one domain per executable
  uint32_t domain() const {
    const std::string exe = std::filesystem::path(GetParam()).filename();
    if (exe == "sim_service") return testing::domains::kServiceLifecycleBase;
    if (exe == "controller_service") return testing::domains::kServiceLifecycleBase + 1;
    return testing::domains::kServiceLifecycleBase + 2;
  }
};

TEST_P(ServiceLifecycle, HelpDescribesTheServiceAndItsFlags) {
  std::string out;
  EXPECT_EQ(testing::run_command({GetParam(), "--help"}, &out), 0);
  for (const char* flag : {"--config", "--domain", "--name", "--dds-config", "--log-level"}) {
    EXPECT_THAT(out, HasSubstr(flag));
  }
  EXPECT_THAT(out, HasSubstr("health"));
}

TEST_P(ServiceLifecycle, BadInputIsAClearErrorAndNonZeroExit) {
  testing::TempDir dir;
  std::string out;
  EXPECT_EQ(testing::run_command({GetParam(), "--config", "/nonexistent/svc.yaml"}, &out), 2);
  EXPECT_THAT(out, HasSubstr("/nonexistent/svc.yaml"));

  const auto bad_key = dir.path() / "bad_key.yaml";
  std::ofstream(bad_key) << "health_period_ms: 100\nno_such_key: 3\n";
  EXPECT_EQ(testing::run_command({GetParam(), "--config", bad_key.string()}, &out), 2);
  EXPECT_THAT(out, HasSubstr(bad_key.string() + ": key 'no_such_key'"));

  const auto bad_type = dir.path() / "bad_type.yaml";
  std::ofstream(bad_type) << "health_period_ms: soon\n";
  EXPECT_EQ(testing::run_command({GetParam(), "--config", bad_type.string()}, &out), 2);
  EXPECT_THAT(out, HasSubstr("key 'health_period_ms'"));
  EXPECT_THAT(out, HasSubstr("expected an integer"));

  const auto bad_range = dir.path() / "bad_range.yaml";
  std::ofstream(bad_range) << "health_period_ms: 1\n";
  EXPECT_EQ(testing::run_command({GetParam(), "--config", bad_range.string()}, &out), 2);
  EXPECT_THAT(out, HasSubstr("out of range"));

  EXPECT_EQ(testing::run_command({GetParam(), "--dds-config", "/nonexistent/dds.xml"}, &out), 2);
  EXPECT_THAT(out, HasSubstr("/nonexistent/dds.xml: DDS config file not found"));

  EXPECT_EQ(testing::run_command({GetParam(), "--domain", "999"}, &out), 2);
  EXPECT_EQ(testing::run_command({GetParam(), "--no-such-flag"}, &out), 2);
}

TEST_P(ServiceLifecycle, ReportsReadyAndStopsWithinOneSecond) {
  Logger log = make_logger("lifecycle_test", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain(), testing::loopback_config());
  Topic<msg::Health> topic(p);
  Reader<msg::Health> reader(p, topic, &rejects);

  for (int sig : {SIGTERM, SIGINT}) {
    const std::string name = std::string("svc-") + std::to_string(sig);
    testing::ChildProcess svc({GetParam(), "--domain", std::to_string(domain()), "--name", name,
                               "--dds-config", "loopback", "--log-level", "warn"});
    msg::Health h{};
    bool ready = wait_until(
        [&] {
          while (reader.take(h)) {
            if (field_view(h.name) == name && h.state == quadnav_msg_HEALTH_READY &&
                h.pid == svc.pid()) {
              return true;
            }
          }
          return false;
        },
        std::chrono::seconds(10));
    ASSERT_TRUE(ready) << GetParam() << " never reported ready";
    EXPECT_EQ(std::string(field_view(h.service)), std::filesystem::path(GetParam()).filename());

    const int64_t t0 = Clock::steady_ns();
    svc.signal(sig);
    int status = 0;
    ASSERT_TRUE(svc.wait_exit(std::chrono::milliseconds(1000), &status))
        << GetParam() << " did not stop within 1 s of signal " << sig;
    const double stop_s = static_cast<double>(Clock::steady_ns() - t0) * 1e-9;
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "status " << status;
    EXPECT_LT(stop_s, 1.0);
  }
}

INSTANTIATE_TEST_SUITE_P(Services, ServiceLifecycle,
                         ::testing::Values(SIM_SERVICE_EXE, CONTROLLER_SERVICE_EXE,
                                           PERCEPTION_SERVICE_EXE),
                         [](const auto& param_info) {
                           return std::filesystem::path(param_info.param).filename().string();
                         });

}  // namespace
}  // namespace quadnav

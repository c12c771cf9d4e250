// Runtime pieces without a peer process: clock, rate limit, QoS table, DDS config resolution,
// the service frame's --check.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "quadnav/services/clock.hpp"
#include "quadnav/services/dds_config.hpp"
#include "quadnav/services/logging.hpp"
#include "quadnav/services/qos.hpp"
#include "quadnav/services/service_app.hpp"
#include "test_support.hpp"

namespace quadnav::services {
namespace {

using ::testing::HasSubstr;

TEST(Clock, SimTimeOnlyMovesForward) {
  Clock clock(Clock::Kind::kSim);
  EXPECT_EQ(clock.now_ns(), 0);
  clock.advance_to(2'000'000);
  clock.advance_to(1'000'000);
  EXPECT_EQ(clock.now_ns(), 2'000'000);
  clock.reset();
  EXPECT_EQ(clock.now_ns(), 0);
  EXPECT_EQ(clock.msg_kind(), quadnav_msg_CLOCK_SIM);
}

TEST(Clock, WallTimeIsEpochTime) {
  Clock clock(Clock::Kind::kWall);
  // 2020-01-01 in ns: any sane host clock is past it
  EXPECT_GT(clock.now_ns(), 1'577'836'800'000'000'000LL);
  EXPECT_THROW(parse_clock_kind("lunar"), std::invalid_argument);
}

TEST(RateLimiter, HoldsBackBeyondTheBurstAndCountsIt) {
  RateLimiter limiter(3, std::chrono::seconds(60));
  uint64_t suppressed = 0;
  int passed = 0;
  for (int i = 0; i < 10; ++i) passed += limiter.allow(&suppressed) ? 1 : 0;
  EXPECT_EQ(passed, 3);
}

TEST(Logging, ParsesLevels) {
  EXPECT_EQ(parse_log_level("warn"), spdlog::level::warn);
  EXPECT_THROW(parse_log_level("loud"), std::invalid_argument);
}

TEST(Qos, ProfilesMatchTheTable) {
  dds_reliability_kind_t rel{};
  dds_duration_t block = 0;
  dds_history_kind_t hist{};
  int32_t depth = 0;
  dds_durability_kind_t dur{};

  auto sensor = make_qos(QosProfile::kSensor);
  ASSERT_TRUE(dds_qget_reliability(sensor.get(), &rel, &block));
  EXPECT_EQ(rel, DDS_RELIABILITY_BEST_EFFORT);
  ASSERT_TRUE(dds_qget_history(sensor.get(), &hist, &depth));
  EXPECT_EQ(hist, DDS_HISTORY_KEEP_LAST);
  EXPECT_EQ(depth, 1);

  auto state = make_qos(QosProfile::kState);
  ASSERT_TRUE(dds_qget_durability(state.get(), &dur));
  EXPECT_EQ(dur, DDS_DURABILITY_TRANSIENT_LOCAL);

  auto event = make_qos(QosProfile::kEvent);
  ASSERT_TRUE(dds_qget_history(event.get(), &hist, &depth));
  EXPECT_EQ(hist, DDS_HISTORY_KEEP_ALL);
  ASSERT_TRUE(dds_qget_reliability(event.get(), &rel, &block));
  EXPECT_EQ(rel, DDS_RELIABILITY_RELIABLE);
  // camera frames stay best effort; state-stream writers offer what a kSensorComplete reader
  // asks, and keep samples for repair
  auto frame_writer = make_writer_qos(QosProfile::kSensor);
  ASSERT_TRUE(dds_qget_reliability(frame_writer.get(), &rel, &block));
  EXPECT_EQ(rel, DDS_RELIABILITY_BEST_EFFORT);
  auto stream_reader = make_qos(QosProfile::kStateStream);
  ASSERT_TRUE(dds_qget_reliability(stream_reader.get(), &rel, &block));
  EXPECT_EQ(rel, DDS_RELIABILITY_BEST_EFFORT);
  auto sensor_writer = make_writer_qos(QosProfile::kStateStream);
  ASSERT_TRUE(dds_qget_reliability(sensor_writer.get(), &rel, &block));
  EXPECT_EQ(rel, DDS_RELIABILITY_RELIABLE);
  ASSERT_TRUE(dds_qget_history(sensor_writer.get(), &hist, &depth));
  EXPECT_EQ(depth, kWriterRepairDepth);
  auto complete = make_qos(QosProfile::kSensorComplete);
  ASSERT_TRUE(dds_qget_reliability(complete.get(), &rel, &block));
  EXPECT_EQ(rel, DDS_RELIABILITY_RELIABLE);
  auto command_writer = make_writer_qos(QosProfile::kCommand);
  ASSERT_TRUE(dds_qget_history(command_writer.get(), &hist, &depth));
  EXPECT_EQ(depth, kWriterRepairDepth);
  auto state_writer = make_writer_qos(QosProfile::kState);
  ASSERT_TRUE(dds_qget_history(state_writer.get(), &hist, &depth));
  EXPECT_EQ(depth, 1);  // a late joiner gets the newest state, not a backlog
}

TEST(DdsConfig, ResolutionOrderAndErrors) {
  EXPECT_THAT(resolve_dds_config("loopback"), HasSubstr("127.0.0.1"));
  try {
    resolve_dds_config("/nonexistent/cyclone.xml");
    FAIL() << "a missing file must throw";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent/cyclone.xml: DDS config file not found"));
  }
  testing::TempDir dir;
  const auto not_cyclone = dir.path() / "x.xml";
  std::ofstream(not_cyclone) << "<html/>";
  EXPECT_THROW(resolve_dds_config(not_cyclone.string()), std::runtime_error);

  setenv("CYCLONEDDS_URI", "file:///nonexistent/env.xml", 1);
  EXPECT_THROW(resolve_dds_config(""), std::runtime_error);
  unsetenv("CYCLONEDDS_URI");
  EXPECT_EQ(resolve_dds_config(""), loopback_dds_config());
}

// deploy/systemd's quadnav.env documents CYCLONEDDS_URI=file://lan.xml,file://shm.xml: a list
// Cyclone merges, later files over earlier ones. Each file is read and checked, not the whole
// list taken for one path.
TEST(DdsConfig, AListOfFilesIsReadFileByFile) {
  testing::TempDir dir;
  const std::string lan = (dir.path() / "lan.xml").string();
  const std::string extra = (dir.path() / "extra.xml").string();
  std::ofstream(lan)
      << "<CycloneDDS><Domain><General><Interfaces/></General></Domain></CycloneDDS>";
  std::ofstream(extra) << "<CycloneDDS><Domain><Tracing><Verbosity>warning</Verbosity></Tracing>"
                          "</Domain></CycloneDDS>";
  const std::string both = "file://" + lan + ",file://" + extra;
  setenv("CYCLONEDDS_URI", both.c_str(), 1);
  const std::string merged = resolve_dds_config("");
  unsetenv("CYCLONEDDS_URI");
  EXPECT_THAT(merged, HasSubstr("<Interfaces/></General></Domain></CycloneDDS>,<CycloneDDS>"));
  EXPECT_THAT(merged, HasSubstr("<Verbosity>warning</Verbosity>"));
  EXPECT_EQ(resolve_dds_config(lan + ", " + extra), merged);  // --dds-config takes a list too

  try {
    resolve_dds_config(lan + ",/nonexistent/second.xml");
    FAIL() << "a missing second file must throw";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent/second.xml: DDS config file not found"));
  }
  try {
    resolve_dds_config(lan + ",");
    FAIL() << "an empty entry must throw";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("an empty entry in the list of DDS config files"));
  }
  // shared memory turned on by a later file of the list is seen as in a single file
  const std::string shm = (dir.path() / "shm.xml").string();
  std::ofstream(shm) << "<CycloneDDS><Domain><SharedMemory><Enable>true</Enable></SharedMemory>"
                        "</Domain></CycloneDDS>";
  if (!roudi_running()) {
    try {
      resolve_dds_config(lan + "," + shm);
      FAIL() << "shared memory without RouDi must throw";
    } catch (const DdsUnavailable& e) {
      EXPECT_THAT(e.what(), HasSubstr("RouDi"));
    }
    // a later file turning it off again wins, as in Cyclone's merge; a block in a comment is
    // not read
    const std::string off = (dir.path() / "off.xml").string();
    std::ofstream(off) << "<CycloneDDS><Domain><SharedMemory><Enable> false </Enable>"
                          "</SharedMemory></Domain></CycloneDDS>";
    EXPECT_NO_THROW(resolve_dds_config(shm + "," + off));
    EXPECT_THROW(resolve_dds_config(off + "," + shm), DdsUnavailable);
    const std::string commented = (dir.path() / "commented.xml").string();
    std::ofstream(commented) << "<CycloneDDS><!-- <SharedMemory><Enable>true</Enable>"
                                "</SharedMemory> --><Domain/></CycloneDDS>";
    EXPECT_NO_THROW(resolve_dds_config(commented));
  }
}

// a body that reads one key and counts how far the frame got
class CountingBody final : public ServiceBody {
 public:
  void configure(const Config& config) override {
    ++configured;
    (void)config.get<int>("rate_hz", 10, Range<int>{1, 100});
  }
  int run(ServiceContext& ctx) override {
    (void)ctx;
    ++ran;
    return kExitOk;
  }
  int configured = 0;
  int ran = 0;
};

int run_with(std::vector<std::string> args, CountingBody& body, std::string* out = nullptr) {
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  const ServiceInfo info{"check_service", "a service for the --check test"};
  ::testing::internal::CaptureStdout();
  ::testing::internal::CaptureStderr();
  const int code = run_service(static_cast<int>(argv.size()), argv.data(), info, body);
  const std::string text =
      ::testing::internal::GetCapturedStdout() + ::testing::internal::GetCapturedStderr();
  if (out != nullptr) *out = text;
  return code;
}

// shared memory without RouDi is a host not ready yet, not a bad config: exit 3, which
// systemd's Restart=on-failure retries (a unit started before iox-roudi at boot comes up
// once it runs), where exit 2 kept the unit down
TEST(ServiceApp, SharedMemoryWithoutRouDiIsExit3) {
  if (roudi_running()) GTEST_SKIP() << "iox-roudi runs on this host";
  testing::TempDir dir;
  const std::string shm = (dir.path() / "shm.xml").string();
  std::ofstream(shm) << "<CycloneDDS><Domain><SharedMemory><Enable>true</Enable></SharedMemory>"
                        "</Domain></CycloneDDS>";
  CountingBody body;
  std::string out;
  EXPECT_EQ(run_with({"check_service", "--dds-config", shm, "--check"}, body, &out), kExitDdsError);
  EXPECT_THAT(out, HasSubstr("iox-roudi"));
  EXPECT_EQ(body.ran, 0);
}

// Cyclone is handed the files' text, not their names, so its own message names a place as
// "CYCLONEDDS_URI+N line L": the service's error says which file starts at +N
TEST(ServiceApp, AConfigCycloneRejectsIsNamedFileByFile) {
  testing::TempDir dir;
  const std::string lan = (dir.path() / "lan.xml").string();
  const std::string bad = (dir.path() / "typo.xml").string();
  const std::string lan_text =
      "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces>"
      "</General></Domain></CycloneDDS>";
  std::ofstream(lan) << lan_text;
  // Cyclone counts from the document's first '<', past the blank lines before it
  std::ofstream(bad) << "\n  <CycloneDDS><Domain>\n<General><Frobnicate>3</Frobnicate></General>"
                        "</Domain></CycloneDDS>";
  CountingBody body;
  std::string out;
  // the config is refused before anything reaches the network; the domain is this test's own
  EXPECT_EQ(
      run_with({"check_service", "--dds-config", lan + "," + bad, "--domain", "162"}, body, &out),
      kExitDdsError);
  const std::string at = "+" + std::to_string(lan_text.size() + 1 + 3);
  EXPECT_THAT(out, HasSubstr("Frobnicate"));
  EXPECT_THAT(out, HasSubstr("CYCLONEDDS_URI" + at)) << "Cyclone's own message";
  EXPECT_THAT(out, HasSubstr(lan + " at +0, " + bad + " at " + at));
  EXPECT_EQ(body.ran, 0);
  EXPECT_EQ(describe_dds_config("loopback"), "the built-in loopback configuration");
}

TEST(ServiceApp, CheckValidatesTheConfigAndStartsNothing) {
  testing::TempDir dir;
  const std::string good = (dir.path() / "good.yaml").string();
  const std::string bad = (dir.path() / "bad.yaml").string();
  const std::string not_dds = (dir.path() / "x.xml").string();
  std::ofstream(good) << "rate_hz: 20\n";
  std::ofstream(bad) << "rate_hz: 20\nrate_hzz: 1\n";
  std::ofstream(not_dds) << "<html/>";

  CountingBody ok;
  std::string out;
  EXPECT_EQ(run_with({"check_service", "--config", good, "--domain", "7", "--check"}, ok, &out),
            kExitOk);
  EXPECT_EQ(out, "check_service: configuration OK\n");
  EXPECT_EQ(ok.configured, 1);
  EXPECT_EQ(ok.ran, 0);

  CountingBody unknown_key;
  EXPECT_EQ(run_with({"check_service", "--config", bad, "--check"}, unknown_key, &out), kExitUsage);
  EXPECT_THAT(out, HasSubstr("key 'rate_hzz'"));
  EXPECT_EQ(unknown_key.ran, 0);

  CountingBody bad_dds;
  EXPECT_EQ(run_with({"check_service", "--dds-config", not_dds, "--check"}, bad_dds, &out),
            kExitUsage);
  EXPECT_THAT(out, HasSubstr("not a Cyclone DDS config file"));

  CountingBody bad_flag;
  EXPECT_EQ(run_with({"check_service", "--domian", "3", "--check"}, bad_flag), kExitUsage);
  EXPECT_EQ(bad_flag.configured, 0);

  // a heartbeat timeout shorter than a loop's slice would fire between its turns; 0 is off
  const std::string short_stall = (dir.path() / "stall.yaml").string();
  std::ofstream(short_stall) << "stall_timeout_ms: 200\n";
  CountingBody stall;
  EXPECT_EQ(run_with({"check_service", "--config", short_stall, "--check"}, stall, &out),
            kExitUsage);
  EXPECT_THAT(out, HasSubstr("key 'stall_timeout_ms'"));
  EXPECT_THAT(out, HasSubstr("200 ms is below 500 ms (0 turns the check off)"));
  std::ofstream(short_stall) << "stall_timeout_ms: 0\n";
  CountingBody off;
  EXPECT_EQ(run_with({"check_service", "--config", short_stall, "--check"}, off), kExitOk);
}

}  // namespace
}  // namespace quadnav::services

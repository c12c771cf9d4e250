// DDS wrappers inside one process: write/take, header stamping, rejection, waitset, domains.

#include "quadnav/services/dds.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <optional>
#include <thread>

#include "quadnav/services/dds_config.hpp"
#include "quadnav/services/health.hpp"
#include "quadnav/services/logging.hpp"
#include "test_support.hpp"

namespace quadnav::services {
namespace {

using testing::wait_until;
using testing::domains::kDdsUnit;

class DdsTest : public ::testing::Test {
 protected:
  Logger log_ = make_logger("dds_test", spdlog::level::warn);
  RejectLog rejects_{log_};
  Clock clock_{Clock::Kind::kSim};
};

TEST_F(DdsTest, PublishStampsTheHeaderAndTakeDelivers) {
  Participant p(kDdsUnit, testing::loopback_config());
  Topic<msg::ComCommand> topic(p, "unit/cmd");
  Writer<msg::ComCommand> writer(p, topic, HeaderStamp{"writer-a", &clock_});
  Reader<msg::ComCommand> reader(p, topic, &rejects_);
  ASSERT_TRUE(wait_until([&] { return writer.matched() == 1; }, std::chrono::seconds(5)));

  clock_.advance_to(42'000'000);
  msg::ComCommand c{};
  c.v_forward_mps = 0.3;
  c.yaw_rate_rad_s = -0.2;
  ASSERT_TRUE(writer.publish(c));
  msg::ComCommand got{};
  ASSERT_TRUE(wait_until([&] { return reader.take(got); }, std::chrono::seconds(5)));
  EXPECT_EQ(field_view(got.header.source), "writer-a");
  EXPECT_EQ(got.header.seq, 1u);
  EXPECT_EQ(got.header.stamp_ns, 42'000'000);
  EXPECT_EQ(got.header.clock, quadnav_msg_CLOCK_SIM);
  EXPECT_EQ(got.header.contract_version, msg::kContractVersion);
  EXPECT_DOUBLE_EQ(got.v_forward_mps, 0.3);
}

TEST_F(DdsTest, InvalidSampleIsDroppedCountedAndNotDelivered) {
  Participant p(kDdsUnit, testing::loopback_config());
  Topic<msg::JointState> topic(p, "unit/joint_state");
  Writer<msg::JointState> writer(p, topic, HeaderStamp{"bad-writer", &clock_},
                                 QosProfile::kCommand);
  Reader<msg::JointState> reader(p, topic, &rejects_, QosProfile::kCommand);
  ASSERT_TRUE(wait_until([&] { return writer.matched() == 1; }, std::chrono::seconds(5)));

  msg::JointState bad{};
  bad.joint_count = msg::kNumJoints;
  bad.q_rad[2] = std::nan("");
  ASSERT_TRUE(writer.publish(bad));
  msg::JointState got{};
  got.q_rad[2] = -7.0;
  // keep-last-1: let the bad sample arrive (and be refused) before the good one replaces it
  ASSERT_TRUE(wait_until(
      [&] {
        reader.take(got);
        return reader.rejected() == 1;
      },
      std::chrono::seconds(5)));
  EXPECT_DOUBLE_EQ(got.q_rad[2], -7.0);  // untouched by the refused sample
  msg::JointState good{};
  good.joint_count = msg::kNumJoints;
  good.q_rad[2] = 0.5;
  ASSERT_TRUE(writer.publish(good));
  ASSERT_TRUE(wait_until([&] { return reader.take(got); }, std::chrono::seconds(5)));
  EXPECT_DOUBLE_EQ(got.q_rad[2], 0.5);  // the good one, not the bad one
  EXPECT_EQ(reader.rejected(), 1u);
  EXPECT_EQ(rejects_.total(), 1u);
}

TEST_F(DdsTest, WaitSetTimesOutThenWakesOnDataAndOnGuard) {
  Participant p(kDdsUnit, testing::loopback_config());
  Topic<msg::Clock> topic(p, "unit/clock");
  Writer<msg::Clock> writer(p, topic, HeaderStamp{"clock", &clock_});
  Reader<msg::Clock> reader(p, topic, &rejects_);
  GuardCondition guard(p);
  WaitSet ws(p);
  ws.attach(reader);
  ws.attach(guard);
  ASSERT_TRUE(wait_until([&] { return writer.matched() == 1; }, std::chrono::seconds(5)));

  const int64_t t0 = Clock::steady_ns();
  EXPECT_EQ(ws.wait(std::chrono::milliseconds(50)), 0);
  EXPECT_GE(Clock::steady_ns() - t0, 45'000'000);

  msg::Clock c{};
  c.step_ns = 2'000'000;
  writer.publish(c);
  EXPECT_GE(ws.wait(std::chrono::seconds(5)), 1);
  msg::Clock got{};
  EXPECT_TRUE(reader.take(got));

  std::thread t([&] { guard.trigger(); });
  EXPECT_GE(ws.wait(std::chrono::seconds(5)), 1);
  EXPECT_TRUE(guard.triggered());
  t.join();
}

// A loop that stops beating turns a ready service's health FAILED, naming the loop; a beat
// puts its own state back; a loop that ended is not watched.
TEST_F(DdsTest, HealthSaysFailedWhileAWatchedLoopStallsAndReadyOnceItTurns) {
  Participant p(testing::domains::kHealthStall, testing::loopback_config());
  Topic<msg::Health> topic(p);
  Reader<msg::Health> reader(p, topic, &rejects_, TopicTraits<msg::Health>::kQos, 64);
  HealthReporter health(p, "stall-unit", "dds_test", rejects_, std::chrono::milliseconds(50), log_,
                        std::chrono::milliseconds(500));
  ASSERT_TRUE(wait_until([&] { return reader.matched() == 1; }, std::chrono::seconds(5)));
  msg::Health h{};
  auto next_state = [&](quadnav_msg_HealthState want, std::chrono::milliseconds within) {
    return wait_until(
        [&] {
          while (reader.take(h)) {
            if (h.state == want) return true;
          }
          return false;
        },
        within);
  };
  auto loop = std::make_unique<HealthReporter::Loop>(health, "work");
  health.set_state(quadnav_msg_HEALTH_READY, "working");
  // beating every 50 ms for 1.5 s: never FAILED
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(1500);
  int ready = 0;
  int64_t last_beat_ns = 0;
  while (std::chrono::steady_clock::now() < until) {
    loop->beat();
    last_beat_ns = Clock::steady_ns();
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    while (reader.take(h)) {
      EXPECT_NE(h.state, quadnav_msg_HEALTH_FAILED) << field_view(h.message);
      ready += h.state == quadnav_msg_HEALTH_READY ? 1 : 0;
    }
  }
  EXPECT_GT(ready, 10);
  // stalled: FAILED within the timeout and two periods, the loop named
  ASSERT_TRUE(next_state(quadnav_msg_HEALTH_FAILED, std::chrono::seconds(3)));
  EXPECT_GE(Clock::steady_ns() - last_beat_ns, 500'000'000);
  EXPECT_THAT(std::string(field_view(h.message)),
              ::testing::HasSubstr("main loop 'work' stalled: no turn for"));
  EXPECT_EQ(health.state(), quadnav_msg_HEALTH_READY);  // the service's own state is kept
  loop->beat();
  ASSERT_TRUE(next_state(quadnav_msg_HEALTH_READY, std::chrono::seconds(3)));
  EXPECT_EQ(field_view(h.message), "working");
  // a loop that ended is not stalled, however long ago it beat
  loop.reset();
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  while (reader.take(h)) EXPECT_EQ(h.state, quadnav_msg_HEALTH_READY) << field_view(h.message);
  // nor is a service that is stopping
  HealthReporter::Loop quiet(health, "quiet");
  health.set_state(quadnav_msg_HEALTH_STOPPING, "shutting down");
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  while (reader.take(h)) EXPECT_NE(h.state, quadnav_msg_HEALTH_FAILED) << field_view(h.message);
  // a loop made before the service was ready is watched from the moment it is, not before
  health.set_state(quadnav_msg_HEALTH_READY, "again");
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  while (reader.take(h)) EXPECT_NE(h.state, quadnav_msg_HEALTH_FAILED) << field_view(h.message);
}

TEST_F(DdsTest, ParticipantsOnOneDomainShareItAndOutliveEachOther) {
  auto first = std::make_unique<Participant>(kDdsUnit, testing::loopback_config());
  Participant second(kDdsUnit, testing::loopback_config());
  first.reset();  // must not take the domain (and `second`) with it
  Topic<msg::Imu> topic(second, "unit/imu");
  Writer<msg::Imu> writer(second, topic, HeaderStamp{"imu", &clock_});
  Reader<msg::Imu> reader(second, topic, &rejects_);
  ASSERT_TRUE(wait_until([&] { return writer.matched() == 1; }, std::chrono::seconds(5)));
  msg::Imu imu{};
  imu.quat_world_body[0] = 1.0;
  writer.publish(imu);
  msg::Imu got{};
  EXPECT_TRUE(wait_until([&] { return reader.take(got); }, std::chrono::seconds(5)));
}

// In a process of its own (RouDi sends SIGTERM to every process still registered with it when
// it stops, and Cyclone keeps a process registered until it exits): one depth frame over the
// shm configuration. Exits 0 when it arrived intact.
[[noreturn]] void exchange_a_depth_frame_over_shared_memory() {
  Logger log = make_logger("dds_test_shm", spdlog::level::warn);
  RejectLog rejects(log);
  Clock clock(Clock::Kind::kSim);
  Participant p(testing::domains::kDdsShm, resolve_dds_config("shm"));
  Topic<msg::DepthFrame> topic(p, "unit/depth_shm");
  Writer<msg::DepthFrame> writer(p, topic, HeaderStamp{"writer-shm", &clock});
  Reader<msg::DepthFrame> reader(p, topic, &rejects);
  if (!wait_until([&] { return writer.matched() == 1; }, std::chrono::seconds(5))) std::exit(2);
  auto frame = std::make_unique<msg::DepthFrame>();
  frame->frame_id = 9;
  frame->width = frame->height = 128;
  frame->fov_y_deg = 60;
  frame->min_range_m = 0.5f;
  frame->max_range_m = 5.0f;
  for (int i = 0; i < 128 * 128; ++i) frame->depth_m[i] = 0.5f + 0.0001f * static_cast<float>(i);
  auto got = std::make_unique<msg::DepthFrame>();
  const bool arrived = wait_until(
      [&] {
        writer.publish(*frame);  // best effort: again until one arrives
        return reader.take(*got);
      },
      std::chrono::seconds(5));
  if (!arrived) std::exit(3);
  const bool intact =
      got->frame_id == 9 && std::equal(got->depth_m, got->depth_m + 128 * 128, frame->depth_m);
  std::exit(intact ? 0 : 4);
}

TEST_F(DdsTest, SharedMemoryNeedsRouDiAndCarriesADepthFrameThroughIt) {
#if defined(__SANITIZE_ADDRESS__)
  // under AddressSanitizer iceoryx aborts in its futex wait ("The futex facility returned an
  // unexpected error code"); the normal build runs this test
  GTEST_SKIP() << "iceoryx shared memory does not run under AddressSanitizer";
#endif
  GTEST_FLAG_SET(death_test_style, "threadsafe");  // the exchange runs in a fresh process
  // a RouDi this test starts (and stops), unless one already serves this host. The death
  // test's process runs this body again up to EXPECT_EXIT, finds that RouDi, and ends in
  // std::exit, which runs no destructors: it must not make a folder of its own.
  std::optional<testing::TempDir> dir;
  std::unique_ptr<testing::ChildProcess> roudi;
  if (!roudi_running()) {
    dir.emplace();
    const auto log = dir->path() / "roudi.log";
    roudi =
        std::make_unique<testing::ChildProcess>(std::vector<std::string>{"/usr/bin/iox-roudi"},
                                                std::map<std::string, std::string>{}, log.string());
    ASSERT_TRUE(wait_until(
        [&] {
          return testing::read_text(log).find("RouDi is ready for clients") != std::string::npos;
        },
        std::chrono::seconds(10)))
        << "iox-roudi (apt package iceoryx) did not start";
    ASSERT_TRUE(roudi_running());
  }
  EXPECT_NE(resolve_dds_config("shm").find("<SharedMemory>"), std::string::npos);
  EXPECT_EXIT(exchange_a_depth_frame_over_shared_memory(), ::testing::ExitedWithCode(0), "");
  if (roudi) {
    roudi->signal(SIGINT);
    ASSERT_TRUE(roudi->wait_exit(std::chrono::seconds(10)));
    // without RouDi a participant would wait a minute and abort: the configuration is refused
    try {
      resolve_dds_config("shm");
      FAIL() << "the shm configuration was accepted without RouDi";
    } catch (const std::runtime_error& e) {
      EXPECT_THAT(e.what(), ::testing::HasSubstr("iox-roudi"));
    }
  }
}

TEST_F(DdsTest, LockstepRunnersRefuseSharedMemoryAndSayWhy) {
  try {
    refuse_shared_memory("shm", "quadnav bench");
    FAIL() << "shm was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("quadnav bench cannot run on shared memory"));
    EXPECT_THAT(e.what(), ::testing::HasSubstr("--dds-config loopback"));
  }
  EXPECT_NO_THROW(refuse_shared_memory("loopback", "quadnav bench"));
}

// a list of files, as quadnav.env's CYCLONEDDS_URI may give it, is a configuration Cyclone
// takes: the merged text makes a participant
TEST_F(DdsTest, AListOfConfigFilesMakesAParticipant) {
  testing::TempDir dir;
  const std::string base = (dir.path() / "loopback.xml").string();
  const std::string extra = (dir.path() / "tracing.xml").string();
  std::ofstream(base) << loopback_dds_config();
  std::ofstream(extra) << "<?xml version=\"1.0\"?>\n<!-- a second part -->\n"
                          "<CycloneDDS><Domain><Tracing><Verbosity>warning</Verbosity>"
                          "</Tracing></Domain></CycloneDDS>\n";
  const std::string merged = resolve_dds_config("file://" + base + ",file://" + extra);
  EXPECT_NO_THROW(Participant(kDdsUnit, merged));
}

TEST_F(DdsTest, BadConfigurationIsAnError) {
  EXPECT_THROW(
      Participant(kDdsUnit + 100, "<CycloneDDS><Domain><NotAnElement/></Domain></CycloneDDS>"),
      DdsError);
}

}  // namespace
}  // namespace quadnav::services

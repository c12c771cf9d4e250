// DDS wrappers inside one process: write/take, header stamping, rejection, waitset, domains.

#include "quadnav/services/dds.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <thread>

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

TEST_F(DdsTest, BadConfigurationIsAnError) {
  EXPECT_THROW(
      Participant(kDdsUnit + 100, "<CycloneDDS><Domain><NotAnElement/></Domain></CycloneDDS>"),
      DdsError);
}

}  // namespace
}  // namespace quadnav::services

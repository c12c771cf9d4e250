// Every contract type crosses a process boundary with all fields intact; a malformed sample is
// refused by the receiving process, counted in its health, and never delivered.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>

#include "contract_types.hpp"
#include "quadnav/services/dds.hpp"
#include "quadnav/services/logging.hpp"
#include "test_support.hpp"

namespace quadnav {
namespace {

using namespace services;
using testing::wait_until;

// one echo peer on its own domain, and this process's participant on the same domain
class EchoPeer {
 public:
  explicit EchoPeer(uint32_t domain) : domain_(domain) {}

  void start() {
    echo_ = std::make_unique<testing::ChildProcess>(
        std::vector<std::string>{TOPIC_ECHO_EXE, "--domain", std::to_string(domain_), "--name",
                                 "echo", "--dds-config", "loopback", "--log-level", "warn"});
    ASSERT_TRUE(wait_for_health([](const msg::Health& h) {
      return h.state == quadnav_msg_HEALTH_READY;
    })) << "topic_echo never became ready";
  }

  bool wait_for_health(const std::function<bool(const msg::Health&)>& pred,
                       std::chrono::milliseconds timeout = std::chrono::seconds(10)) {
    msg::Health h{};
    return wait_until(
        [&] {
          while (health_reader_.take(h)) {
            if (field_view(h.name) == "echo" && pred(h)) return true;
          }
          return false;
        },
        timeout);
  }

  template <class T>
  void expect_round_trip(std::mt19937_64& rng) {
    const char* name = TopicTraits<T>::kName;
    Topic<T> in(participant_, testing::echo_in_topic(name));
    Topic<T> out(participant_, testing::echo_out_topic(name));
    Writer<T> writer(participant_, in, HeaderStamp{"test", nullptr});
    Reader<T> reader(participant_, out, &rejects_);
    ASSERT_TRUE(wait_until([&] { return writer.matched() >= 1 && reader.matched() >= 1; },
                           std::chrono::seconds(10)))
        << name << ": the echo never matched";
    auto sent = std::make_unique<T>();
    auto got = std::make_unique<T>();
    for (int i = 0; i < 3; ++i) {
      std::memset(sent.get(), 0, sizeof(T));
      std::memset(got.get(), 0, sizeof(T));
      testing::fill_random(*sent, rng);
      // best-effort topics may drop a sample: resend until the echo arrives
      bool received = wait_until(
          [&] {
            writer.write_raw(*sent);
            return wait_until([&] { return reader.take(*got); }, std::chrono::milliseconds(200));
          },
          std::chrono::seconds(10));
      ASSERT_TRUE(received) << name << ": no echo";
      EXPECT_EQ(std::memcmp(sent.get(), got.get(), sizeof(T)), 0)
          << name << ": fields differ after the round trip";
    }
  }

  Logger log_ = make_logger("roundtrip_test", spdlog::level::warn);
  RejectLog rejects_{log_};
  uint32_t domain_;
  Participant participant_{domain_, testing::loopback_config()};
  Topic<msg::Health> health_topic_{participant_};
  Reader<msg::Health> health_reader_{participant_, health_topic_, &rejects_};
  std::unique_ptr<testing::ChildProcess> echo_;
};

class RoundTrip : public ::testing::Test, public EchoPeer {
 protected:
  RoundTrip() : EchoPeer(domain_for_test()) {}
  void SetUp() override { start(); }
  // each test case runs as its own ctest test, possibly in parallel: one domain each
  static uint32_t domain_for_test() {
    const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    return name == "EveryContractTypeKeepsAllFields" ? testing::domains::kRoundTrip
                                                     : testing::domains::kRoundTripMalformed;
  }
};

TEST_F(RoundTrip, EveryContractTypeKeepsAllFields) {
  std::mt19937_64 rng(2024);
  testing::for_each_contract_type([&](auto tag) {
    using T = typename decltype(tag)::type;
    expect_round_trip<T>(rng);
  });
  EXPECT_EQ(rejects_.total(), 0u);
}

TEST_F(RoundTrip, MalformedSampleIsRejectedCountedAndNotDelivered) {
  Topic<msg::JointState> in(participant_,
                            testing::echo_in_topic(TopicTraits<msg::JointState>::kName));
  Topic<msg::JointState> out(participant_,
                             testing::echo_out_topic(TopicTraits<msg::JointState>::kName));
  Writer<msg::JointState> writer(participant_, in, HeaderStamp{"test", nullptr});
  Reader<msg::JointState> reader(participant_, out, &rejects_);
  ASSERT_TRUE(wait_until([&] { return writer.matched() >= 1 && reader.matched() >= 1; },
                         std::chrono::seconds(10)));

  std::mt19937_64 rng(3);
  msg::JointState bad{};
  testing::fill_random(bad, rng);
  bad.dq_rad_s[7] = std::nan("");
  // send until the echo's health counts a rejection
  ASSERT_TRUE(wait_until(
      [&] {
        writer.write_raw(bad);
        return wait_for_health([](const msg::Health& h) { return h.samples_rejected >= 1; },
                               std::chrono::milliseconds(400));
      },
      std::chrono::seconds(20)))
      << "the echo never reported the rejection";
  msg::JointState got{};
  EXPECT_FALSE(wait_until([&] { return reader.take(got); }, std::chrono::milliseconds(300)))
      << "a malformed sample was delivered";

  // and a good one still goes through afterwards
  msg::JointState good{};
  testing::fill_random(good, rng);
  ASSERT_TRUE(wait_until(
      [&] {
        writer.write_raw(good);
        return wait_until([&] { return reader.take(got); }, std::chrono::milliseconds(200));
      },
      std::chrono::seconds(10)));
  EXPECT_EQ(std::memcmp(&good, &got, sizeof(good)), 0);
}

}  // namespace
}  // namespace quadnav

// Sample validation: valid samples pass, each kind of bad sample is refused with a reason.

#include "quadnav/services/validate.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>

#include "contract_types.hpp"
#include "test_support.hpp"

namespace quadnav::services {
namespace {

using ::testing::HasSubstr;

TEST(Validate, RandomValidSamplesOfEveryTypePass) {
  std::mt19937_64 rng(7);
  testing::for_each_contract_type([&](auto tag) {
    using T = typename decltype(tag)::type;
    auto sample = std::make_unique<T>();
    for (int i = 0; i < 20; ++i) {
      std::memset(sample.get(), 0, sizeof(T));
      testing::fill_random(*sample, rng);
      const Rejection r = validate(*sample);
      EXPECT_FALSE(r.has_value()) << TopicTraits<T>::kTypeName << ": " << r.value_or("");
    }
  });
}

TEST(Validate, HeaderOfAnotherContractVersionIsRefused) {
  std::mt19937_64 rng(1);
  msg::ComCommand c{};
  testing::fill_random(c, rng);
  c.header.contract_version = msg::kContractVersion + 1;
  EXPECT_THAT(validate(c).value_or(""), HasSubstr("contract version"));
}

TEST(Validate, UnterminatedOrEmptySourceIsRefused) {
  std::mt19937_64 rng(2);
  msg::Imu imu{};
  testing::fill_random(imu, rng);
  std::memset(imu.header.source, 'x', sizeof(imu.header.source));
  EXPECT_THAT(validate(imu).value_or(""), HasSubstr("NUL-terminated"));
  imu.header.source[0] = '\0';
  EXPECT_THAT(validate(imu).value_or(""), HasSubstr("empty"));
}

TEST(Validate, JointStateWithNanOrWrongCountIsRefused) {
  std::mt19937_64 rng(3);
  msg::JointState js{};
  testing::fill_random(js, rng);
  js.q_rad[4] = std::nan("");
  EXPECT_THAT(validate(js).value_or(""), HasSubstr("q_rad[4] is not finite"));
  testing::fill_random(js, rng);
  js.joint_count = 11;
  EXPECT_THAT(validate(js).value_or(""), HasSubstr("joint_count = 11"));
}

TEST(Validate, DepthOutsideClippingOrOversizedIsRefused) {
  std::mt19937_64 rng(4);
  auto d = std::make_unique<msg::DepthFrame>();
  testing::fill_random(*d, rng);
  d->depth_m[100] = 7.0f;
  EXPECT_THAT(validate(*d).value_or(""), HasSubstr("depth_m[100]"));
  testing::fill_random(*d, rng);
  d->width = 256;
  EXPECT_THAT(validate(*d).value_or(""), HasSubstr("exceeds"));
  testing::fill_random(*d, rng);
  d->depth_m[5] = std::numeric_limits<float>::infinity();
  EXPECT_THAT(validate(*d).value_or(""), HasSubstr("not finite"));
}

// found by tests/fuzz/samples_fuzz: a width x height past int used to wrap negative and pass
TEST(Validate, ImageSizesBeyondIntAreRefused) {
  std::mt19937_64 rng(9);
  auto d = std::make_unique<msg::DepthFrame>();
  testing::fill_random(*d, rng);
  d->width = 65280;  // a multiple of 128, square, as the navigation policy takes
  d->height = 65280;
  EXPECT_THAT(validate(*d).value_or(""), HasSubstr("exceeds"));
  auto g = std::make_unique<msg::GrayFrame>();
  testing::fill_random(*g, rng);
  g->width = 65535;
  g->height = 32769;
  EXPECT_THAT(validate(*g).value_or(""), HasSubstr("exceeds"));
}

TEST(Validate, CommandsOutOfRangeAreRefused) {
  std::mt19937_64 rng(5);
  msg::ComCommand c{};
  testing::fill_random(c, rng);
  c.v_forward_mps = 30.0;
  EXPECT_THAT(validate(c).value_or(""), HasSubstr("v_forward_mps"));
  msg::JointCommand j{};
  testing::fill_random(j, rng);
  j.kp_nm_rad[3] = -1.0;
  EXPECT_THAT(validate(j).value_or(""), HasSubstr("negative"));
  msg::FootholdOffset f{};
  testing::fill_random(f, rng);
  f.label[2] = 99;
  EXPECT_THAT(validate(f).value_or(""), HasSubstr("label[2]"));
}

TEST(Validate, QuaternionMustBeUnit) {
  std::mt19937_64 rng(6);
  msg::StateEstimate s{};
  testing::fill_random(s, rng);
  s.quat_world_body[0] = 0.0;
  s.quat_world_body[1] = 0.0;
  s.quat_world_body[2] = 0.0;
  s.quat_world_body[3] = 0.5;
  EXPECT_THAT(validate(s).value_or(""), HasSubstr("norm"));
}

TEST(Validate, AnEstimatesPromiseCannotEndBeforeItsStamp) {
  std::mt19937_64 rng(7);
  msg::StateEstimate s{};
  testing::fill_random(s, rng);
  s.complete_to_ns = 0;  // no promise
  EXPECT_FALSE(validate(s).has_value());
  s.complete_to_ns = s.header.stamp_ns;
  EXPECT_FALSE(validate(s).has_value());
  s.complete_to_ns = s.header.stamp_ns - 1;
  EXPECT_THAT(validate(s).value_or(""), HasSubstr("complete_to_ns"));
}

TEST(Validate, EnumOutOfRangeIsRefused) {
  std::mt19937_64 rng(8);
  msg::EpisodeEvent e{};
  testing::fill_random(e, rng);
  const int32_t off_the_wire = 42;  // bytes, as a peer could send them
  std::memcpy(&e.kind, &off_the_wire, sizeof off_the_wire);
  EXPECT_THAT(validate(e).value_or(""), HasSubstr("kind = 42"));
}

}  // namespace
}  // namespace quadnav::services

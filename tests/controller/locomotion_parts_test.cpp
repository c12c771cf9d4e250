// The controller's pure parts: leg kinematics, gait phases, footholds (eq. 4), swing, smoothing.

#include <gtest/gtest.h>

#include <cmath>

#include "quadnav/controller/foothold.hpp"
#include "quadnav/controller/gait.hpp"
#include "quadnav/controller/leg_kinematics.hpp"
#include "quadnav/controller/velocity_smoother.hpp"

namespace quadnav::controller {
namespace {

TEST(LegKinematics, StandPoseFootIsUnderTheHip) {
  LegGeometry g;
  const Eigen::Vector3d p = foot_position_body(g, kFR, {0.0, 0.8, -1.6});
  EXPECT_NEAR(p.x(), 0.19 - 0.209 * std::sin(0.8) + 0.195 * std::sin(0.8), 1e-12);
  EXPECT_NEAR(p.y(), -0.049 - 0.062, 1e-12);
  EXPECT_NEAR(p.z(), -(0.209 + 0.195) * std::cos(0.8), 1e-12);
}

TEST(LegKinematics, JacobianMatchesFiniteDifferences) {
  LegGeometry g;
  for (int leg = 0; leg < kLegs; ++leg) {
    const Eigen::Vector3d q(0.2 * (leg - 1.5), 0.7 + 0.1 * leg, -1.5 + 0.05 * leg);
    const Eigen::Matrix3d j = foot_jacobian_body(g, leg, q);
    for (int i = 0; i < 3; ++i) {
      Eigen::Vector3d dq = Eigen::Vector3d::Zero();
      dq[i] = 1e-6;
      const Eigen::Vector3d fd =
          (foot_position_body(g, leg, q + dq) - foot_position_body(g, leg, q - dq)) / 2e-6;
      EXPECT_TRUE(fd.isApprox(j.col(i), 1e-6)) << "leg " << leg << " joint " << i;
    }
  }
}

TEST(LegKinematics, InverseKinematicsInvertsForwardKinematics) {
  LegGeometry g;
  for (int leg = 0; leg < kLegs; ++leg) {
    for (double q0 : {-0.3, 0.0, 0.25}) {
      for (double q1 : {0.3, 0.8, 1.2}) {
        for (double q2 : {-2.2, -1.6, -0.8}) {
          const Eigen::Vector3d q(q0, q1, q2);
          const auto back = inverse_kinematics(g, leg, foot_position_body(g, leg, q));
          ASSERT_TRUE(back.has_value());
          EXPECT_TRUE(back->isApprox(q, 1e-9)) << back->transpose() << " vs " << q.transpose();
        }
      }
    }
  }
  EXPECT_FALSE(inverse_kinematics(g, kFR, {0.19, -0.111, -1.0}).has_value()) << "beyond reach";
}

TEST(Gait, TrotAlternatesDiagonalPairs) {
  GaitScheduler gait(GaitPattern::trot(0.26, 0.5));
  auto p = gait.phases_at(0.01);
  EXPECT_TRUE(p[kFR].stance);
  EXPECT_TRUE(p[kHL].stance);
  EXPECT_FALSE(p[kFL].stance);
  EXPECT_FALSE(p[kHR].stance);
  p = gait.phases_at(0.14);
  EXPECT_FALSE(p[kFR].stance);
  EXPECT_TRUE(p[kFL].stance);
  EXPECT_NEAR(gait.phases_at(0.065)[kFR].progress, 0.5, 1e-9);
  EXPECT_NEAR(gait.phases_at(0.065)[kFR].remaining_s, 0.065, 1e-9);
  const auto schedule = gait.contact_schedule(10, 0.026);
  int fr_stance = 0;
  for (const auto& s : schedule) fr_stance += s[kFR] ? 1 : 0;
  EXPECT_EQ(fr_stance, 5);
  GaitScheduler stand(GaitPattern::stand());
  for (const auto& leg : stand.phases_at(1.234)) EXPECT_TRUE(leg.stance);
  EXPECT_THROW(gait.set_pattern(GaitPattern::trot(0.26, 1.5)), std::invalid_argument);
}

TEST(Foothold, OffsetsAreClampedAndHindFeetImitateFrontFeet) {
  FootholdConfig cfg;
  FootholdOffsets offsets(cfg);
  std::array<Eigen::Vector3d, kLegs> a = zero_leg_vectors();
  a[kFR] = {0.3, -0.05, 0.1};
  a[kFL] = {0.02, 0.04, 0.0};
  a[kHR] = {9, 9, 9};  // ignored: the hind feet copy the front ones
  EXPECT_EQ(offsets.set(a), 2);
  EXPECT_TRUE(offsets.at(kFR).isApprox(Eigen::Vector3d(0.1, -0.05, 0.03)));
  EXPECT_TRUE(offsets.at(kHR).isApprox(offsets.at(kFR)));
  EXPECT_TRUE(offsets.at(kHL).isApprox(Eigen::Vector3d(0.02, 0.04, 0.0)));
  cfg.hind_imitate_front = false;
  FootholdOffsets own(cfg);
  a[kHR] = {0.01, 0.0, 0.0};
  own.set(a);
  EXPECT_TRUE(own.at(kHR).isApprox(Eigen::Vector3d(0.01, 0.0, 0.0)));
}

TEST(Foothold, EquationFourAtRestAndMoving) {
  FootholdConfig cfg;
  LegGeometry g;
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  // at rest the foot lands under the hip, laterally offset by d_l
  Eigen::Vector3d f = plan_foothold(cfg, g, kFL, zero, 0.0, zero, zero, 0.0, 0.1, 0.13, zero);
  EXPECT_NEAR(f.x(), 0.19, 1e-12);
  EXPECT_NEAR(f.y(), 0.049 + 0.062, 1e-12);
  // an adaptation A_t shifts it in the body-yaw frame
  const Eigen::Vector3d a(0.05, -0.03, 0.0);
  Eigen::Vector3d shifted =
      plan_foothold(cfg, g, kFL, zero, M_PI / 2, zero, zero, 0.0, 0.1, 0.13, a);
  Eigen::Vector3d base =
      plan_foothold(cfg, g, kFL, zero, M_PI / 2, zero, zero, 0.0, 0.1, 0.13, zero);
  EXPECT_TRUE((shifted - base).isApprox(Eigen::Vector3d(0.03, 0.05, 0.0), 1e-12));
  // moving at 0.3 m/s: ahead by v (remaining swing + half the stance)
  const Eigen::Vector3d v(0.3, 0, 0);
  f = plan_foothold(cfg, g, kFL, zero, 0.0, v, v, 0.0, 0.1, 0.13, zero);
  EXPECT_NEAR(f.x(), 0.19 + 0.3 * (0.1 + 0.065), 1e-12);
}

TEST(Swing, StartsAndEndsAtRestAndClearsTheGround) {
  SwingTrajectory s;
  s.start_m = {0, 0, 0.015};
  s.end_m = {0.1, 0.02, 0.015};
  s.height_m = 0.06;
  s.duration_s = 0.13;
  Eigen::Vector3d p, v;
  s.evaluate(0.0, &p, &v);
  EXPECT_TRUE(p.isApprox(s.start_m));
  EXPECT_LT(v.norm(), 1e-12);
  s.evaluate(1.0, &p, &v);
  EXPECT_TRUE(p.isApprox(s.end_m));
  EXPECT_LT(v.norm(), 1e-12);
  s.evaluate(0.5, &p, &v);
  EXPECT_NEAR(p.z(), 0.075, 1e-12);
  // velocity is the derivative of position
  Eigen::Vector3d p1, p2;
  s.evaluate(0.3, &p1, &v);
  s.evaluate(0.3 + 1e-6, &p2, nullptr);
  EXPECT_TRUE(((p2 - p1) / (1e-6 * s.duration_s)).isApprox(v, 1e-4));
}

TEST(VelocitySmoother, LimitsAccelerationRejectsBadCommandsAndTimesOut) {
  SmootherConfig cfg;
  VelocitySmoother s(cfg);
  EXPECT_TRUE(s.command({0.3, 0.0, 0.2}, 0.0));
  s.step(0.002, 0.002);
  EXPECT_NEAR(s.output().v_forward_mps, 0.6 * 0.002, 1e-12);
  for (int k = 0; k < 1000; ++k) s.step(0.002 * k, 0.002);
  EXPECT_FALSE(s.command({std::nan(""), 0, 0}, 0.1));
  EXPECT_FALSE(s.command({3.0, 0, 0}, 0.1));
  EXPECT_EQ(s.rejected(), 2u);
  for (int k = 0; k < 500; ++k) {
    s.command({0.3, 0.0, 0.2}, 2.0 + 0.002 * k);  // a fresh command every tick
    s.step(2.0 + 0.002 * k, 0.002);
  }
  EXPECT_NEAR(s.output().v_forward_mps, 0.3, 1e-9);
  // no command for longer than the deadline: back to zero
  for (int k = 0; k < 1000; ++k) s.step(3.0 + 0.002 * k, 0.002);
  EXPECT_GT(s.output().v_forward_mps, -1e-12);
  EXPECT_TRUE(s.timed_out(5.0));
  EXPECT_NEAR(s.output().v_forward_mps, 0.0, 1e-12);
  EXPECT_NEAR(s.output().yaw_rate_rad_s, 0.0, 1e-12);
}

}  // namespace
}  // namespace quadnav::controller

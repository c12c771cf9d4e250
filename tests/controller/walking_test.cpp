// The controller walking the simulated mini cheetah in-process: stand, trot in place, follow a
// forward command, turn, step over an obstacle with an offset schedule, lose the command
// stream, and the estimator's drift over a 10 m walk.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "quadnav/controller/locomotion_controller.hpp"
#include "quadnav/controller/state_estimator.hpp"
#include "quadnav/sim/sim_world.hpp"

namespace quadnav::controller {
namespace {

using sim::BodyState;
using sim::Scene;
using sim::SimWorld;

const std::string kCheetah = std::string(QUADNAV_ROBOTS_DIR) + "/mini_cheetah.urdf";

Scene open_floor() {
  Scene s;
  s.bounds_min_m = Eigen::Vector2d(-20, -20);
  s.bounds_max_m = Eigen::Vector2d(20, 20);
  s.goal_m = Eigen::Vector2d(5, 0);
  return s;
}

// the controller and the sim, ticking together
class Rig {
 public:
  explicit Rig(const ControllerConfig& config = ControllerConfig{},
               const Scene& scene = open_floor())
      : controller_(config), world_(sim_config(), sim::load_urdf(kCheetah)) {
    world_.reset(scene, 1);
  }

  static sim::SimConfig sim_config() {
    sim::SimConfig c;
    for (int leg = 0; leg < 4; ++leg)
      c.initial_q_rad.insert(c.initial_q_rad.end(), {0.0, 0.8, -1.6});
    return c;
  }

  ControllerInput input() const {
    ControllerInput in;
    in.time_s = world_.time_s();
    const auto q = world_.joint_q();
    const auto dq = world_.joint_dq();
    for (int leg = 0; leg < kLegs; ++leg) {
      in.q_rad[leg] = Eigen::Vector3d(q[3 * leg], q[3 * leg + 1], q[3 * leg + 2]);
      in.dq_rad_s[leg] = Eigen::Vector3d(dq[3 * leg], dq[3 * leg + 1], dq[3 * leg + 2]);
    }
    const BodyState s = world_.ground_truth();
    in.state.p_world_m = s.world_from_body.translation();
    in.state.v_world_mps = s.v_world_mps;
    in.state.orientation = Eigen::Quaterniond(s.world_from_body.linear());
    in.state.omega_body_rad_s = s.omega_body_rad_s;
    return in;
  }

  sim::StepResult tick() {
    const ControllerInput in = input();
    const ControllerOutput out = controller_.update(in);
    sim::JointTargets t;
    t.resize(12);
    for (int k = 0; k < 12; ++k) {
      t.tau_ff_nm[k] = out.tau_ff_nm[k];
      t.q_des_rad[k] = out.q_des_rad[k];
      t.dq_des_rad_s[k] = out.dq_des_rad_s[k];
      t.kp[k] = out.kp_nm_rad[k];
      t.kd[k] = out.kd_nm_s_rad[k];
    }
    world_.set_joint_targets(t);
    return world_.step();
  }

  LocomotionController& controller() { return controller_; }
  SimWorld& world() { return world_; }
  BodyState body() const { return world_.ground_truth(); }

 private:
  LocomotionController controller_;
  SimWorld world_;
};

double yaw_of(const Eigen::Isometry3d& t) { return std::atan2(t.linear()(1, 0), t.linear()(0, 0)); }

TEST(Walking, StandsTenSeconds) {
  ControllerConfig cfg;
  cfg.gait = "stand";
  Rig rig(cfg);
  for (int k = 0; k < 5000; ++k) ASSERT_FALSE(rig.tick().fell) << "fell at tick " << k;
  const BodyState s = rig.body();
  EXPECT_NEAR(s.world_from_body.translation().z(), cfg.body_height_m, 0.03);
  EXPECT_LT(s.world_from_body.translation().head<2>().norm(), 0.1);
  EXPECT_EQ(rig.controller().mpc_failures(), 0u);
}

TEST(Walking, TrotsInPlace) {
  Rig rig;
  for (int k = 0; k < 5000; ++k) {
    rig.controller().set_com_command({0, 0, 0}, rig.world().time_s());
    ASSERT_FALSE(rig.tick().fell) << "fell at tick " << k;
  }
  const BodyState s = rig.body();
  EXPECT_GT(s.world_from_body.translation().z(), 0.2);
  EXPECT_LT(s.world_from_body.translation().head<2>().norm(), 0.3)
      << "drifted away while trotting in place";
}

TEST(Walking, FollowsForwardVelocityWithinTenPercent) {
  Rig rig;
  const double v = 0.3;
  double x_start = 0.0;
  for (int k = 0; k < 6000; ++k) {  // 2 s to get going, then 10 s measured
    rig.controller().set_com_command({v, 0, 0}, rig.world().time_s());
    ASSERT_FALSE(rig.tick().fell) << "fell at tick " << k;
    if (k == 999) x_start = rig.body().world_from_body.translation().x();
  }
  const double mean = (rig.body().world_from_body.translation().x() - x_start) / 10.0;
  std::printf("mean forward speed %.3f m/s for a 0.3 m/s command\n", mean);
  EXPECT_LT(std::abs(mean - v) / v, 0.10);
  EXPECT_LT(std::abs(rig.body().world_from_body.translation().y()), 0.5);
}

TEST(Walking, TurnsAtThirtyDegreesPerSecond) {
  Rig rig;
  const double w = M_PI / 6;
  double yaw = 0.0, last = 0.0;
  for (int k = 0; k < 5000; ++k) {
    rig.controller().set_com_command({0, 0, w}, rig.world().time_s());
    ASSERT_FALSE(rig.tick().fell);
    const double now = yaw_of(rig.body().world_from_body);
    if (k >= 1000) yaw += std::remainder(now - last, 2 * M_PI);
    last = now;
  }
  const double rate = yaw / 8.0;
  std::printf("mean yaw rate %.3f rad/s for a %.3f rad/s command\n", rate, w);
  EXPECT_LT(std::abs(rate - w) / w, 0.15);
}

TEST(Walking, LosingTheCommandStreamStopsTheRobot) {
  Rig rig;
  for (int k = 0; k < 2000; ++k) {
    rig.controller().set_com_command({0.3, 0, 0}, rig.world().time_s());
    rig.tick();
  }
  ASSERT_GT(rig.body().v_world_mps.x(), 0.15);
  for (int k = 0; k < 2000; ++k) ASSERT_FALSE(rig.tick().fell);  // nothing arrives any more
  EXPECT_LT(rig.body().v_world_mps.head<2>().norm(), 0.05);
  EXPECT_EQ(rig.controller().gait().pattern().name, "stand");
}

// a low box on the line the right feet walk; with `adapt`, an offset schedule from an oracle
// that knows where the box is moves each foot whose foothold would land on it sideways
int box_collisions_over_five_metres(bool adapt, double* walked_m) {
  Scene scene = open_floor();
  sim::SceneObject box;
  box.name = "low_box";
  box.kind = "ycb_cracker_box";
  box.size_m = Eigen::Vector3d(0.20, 0.08, 0.04);  // longer than a stride: a foot lands on it
  box.position_m = Eigen::Vector3d(1.5, -0.111, 0.02);
  box.steppable = true;
  scene.objects.push_back(box);
  ControllerConfig cfg;
  cfg.foothold.hind_imitate_front = false;  // the oracle plans every foot itself
  Rig rig(cfg, scene);
  constexpr double kMarginM = 0.015 + 0.02;  // foot radius and clearance
  const double x_lo = box.position_m.x() - box.size_m.x() / 2 - kMarginM;
  const double x_hi = box.position_m.x() + box.size_m.x() / 2 + kMarginM;
  const double y_lo = box.position_m.y() - box.size_m.y() / 2 - kMarginM;
  const double y_hi = box.position_m.y() + box.size_m.y() / 2 + kMarginM;
  std::array<Eigen::Vector3d, kLegs> offsets = zero_leg_vectors();
  int hits = 0;
  for (int k = 0; k < 10000; ++k) {  // 20 s at 0.3 m/s: over 5 m with the start-up
    rig.controller().set_com_command({0.3, 0, 0}, rig.world().time_s());
    if (adapt) {
      const double yaw = yaw_of(rig.body().world_from_body);
      for (int leg = 0; leg < kLegs; ++leg) {
        // where the foot would land without adaptation: the plan minus the offset in use
        const Eigen::Vector2d shift_world = Eigen::Rotation2Dd(yaw) * offsets[leg].head<2>();
        const Eigen::Vector2d nominal =
            rig.controller().planned_footholds()[leg].head<2>() - shift_world;
        Eigen::Vector2d wanted_world(0, 0);
        if (nominal.x() > x_lo && nominal.x() < x_hi && nominal.y() > y_lo && nominal.y() < y_hi) {
          // always the outer side, so a foot never swings across the box from one side to the other
          const bool right_leg = leg == kFR || leg == kHR;
          wanted_world.y() = right_leg ? y_lo - nominal.y() : y_hi - nominal.y();
        }
        const Eigen::Vector2d body = Eigen::Rotation2Dd(-yaw) * wanted_world;
        offsets[leg] = Eigen::Vector3d(body.x(), body.y(), 0.0);
      }
    }
    rig.controller().set_foothold_offsets(offsets);
    const sim::StepResult r = rig.tick();
    if (r.fell) return 1000;
    for (const auto& c : r.collisions) {
      if (c.started && c.other == "low_box") {
        ++hits;
      }
    }
  }
  *walked_m = rig.body().world_from_body.translation().x();
  return hits;
}

TEST(Walking, StepsPastAnObstacleWithAnOffsetSchedule) {
  double walked = 0.0;
  const int with_schedule = box_collisions_over_five_metres(true, &walked);
  std::printf("with the offset schedule: %d collisions with the box, walked %.2f m\n",
              with_schedule, walked);
  EXPECT_GT(walked, 5.0);
  const int without = box_collisions_over_five_metres(false, &walked);
  std::printf("without adaptation: %d collisions with the box\n", without);
  EXPECT_GT(without, 0) << "the box was not in the way: the test proves nothing";
  // the adapted feet land beside the box; the first step onto the new line can still clip
  // its edge, so the bar is a large reduction, not zero
  EXPECT_LE(2 * with_schedule, without);
}

// An offset that arrives mid-swing: a latching controller finishes the swing on the offset it
// lifted off with and plans the foot's next swing with the new one; the replanning controller
// moves the swinging foot's target at once.
TEST(Walking, LatchedOffsetsHoldForTheSwingTheyLiftedOffWith) {
  ControllerConfig latched;
  latched.foothold.latch_at_lift_off = true;
  Rig a(latched);  // latches, and is given the offset
  Rig b(latched);  // latches, and is never given one
  Rig c;           // replans, and is given the offset
  std::array<Eigen::Vector3d, kLegs> offsets = zero_leg_vectors();
  offsets[kFR] = Eigen::Vector3d(0.0, 0.05, 0.0);  // the hind feet imitate: HR gets it too
  enum class Stage { kWalking, kSwinging, kWaitingForLiftOff, kDone } stage = Stage::kWalking;
  bool fr_was_stance = true;
  for (int k = 0; k < 5000 && stage != Stage::kDone; ++k) {
    for (Rig* r : {&a, &b, &c}) r->controller().set_com_command({0.3, 0, 0}, r->world().time_s());
    const LegPhase fr = a.controller().gait().phases()[kFR];
    // two seconds in, halfway through a swing of FR: the offset arrives
    if (stage == Stage::kWalking && k > 1000 && !fr.stance && fr.progress > 0.5) {
      a.controller().set_foothold_offsets(offsets);
      c.controller().set_foothold_offsets(offsets);
      stage = Stage::kSwinging;
    }
    for (Rig* r : {&a, &b, &c}) ASSERT_FALSE(r->tick().fell);
    const LegPhase now = a.controller().gait().phases()[kFR];
    if (stage == Stage::kSwinging) {
      // the rest of the swing: a plans exactly what b does, c moves the foot 5 cm left
      const Eigen::Vector3d pa = a.controller().planned_footholds()[kFR];
      const Eigen::Vector3d pb = b.controller().planned_footholds()[kFR];
      const Eigen::Vector3d pc = c.controller().planned_footholds()[kFR];
      ASSERT_EQ(pa, pb) << "tick " << k;
      const double yaw = yaw_of(c.body().world_from_body);
      const Eigen::Vector2d shift = Eigen::Rotation2Dd(-yaw) * (pc - pb).head<2>();
      EXPECT_NEAR(shift.y(), 0.05, 0.02) << "tick " << k;
      if (now.stance) stage = Stage::kWaitingForLiftOff;
    } else if (stage == Stage::kWaitingForLiftOff && fr_was_stance && !now.stance) {
      // FR lifts off again; its first swing tick is planned with the offset
      ASSERT_TRUE(a.tick().fell == false && b.tick().fell == false);
      const double yaw = yaw_of(a.body().world_from_body);
      const Eigen::Vector2d shift =
          Eigen::Rotation2Dd(-yaw) *
          (a.controller().planned_footholds()[kFR] - b.controller().planned_footholds()[kFR])
              .head<2>();
      EXPECT_NEAR(shift.y(), 0.05, 0.02);
      stage = Stage::kDone;
    }
    fr_was_stance = now.stance;
  }
  EXPECT_EQ(stage, Stage::kDone) << "FR never swung again after the offset arrived";
}

TEST(Walking, KalmanEstimatorDriftOverTenMetres) {
  Rig rig;
  LinearKalmanEstimator kalman{EstimatorConfig{}};
  bool started = false;
  for (int k = 0; k < 17500; ++k) {  // 35 s at 0.3 m/s: over 10 m
    ControllerInput in = rig.input();
    const sim::ImuReading imu = rig.world().imu();
    const EstimatorInput e = rig.controller().estimator_input(
        in, imu.orientation, imu.accel_body_mps2, imu.gyro_body_rad_s);
    if (!started) {
      kalman.reset(in.state.p_world_m, e);
      started = true;
    }
    const EstimatorOutput& est = kalman.update(e);
    in.state.p_world_m = est.p_world_m;  // the controller walks on the estimate
    in.state.v_world_mps = est.v_world_mps;
    rig.controller().set_com_command({0.3, 0, 0}, rig.world().time_s());
    const ControllerOutput out = rig.controller().update(in);
    sim::JointTargets t;
    t.resize(12);
    for (int j = 0; j < 12; ++j) {
      t.tau_ff_nm[j] = out.tau_ff_nm[j];
      t.q_des_rad[j] = out.q_des_rad[j];
      t.dq_des_rad_s[j] = out.dq_des_rad_s[j];
      t.kp[j] = out.kp_nm_rad[j];
      t.kd[j] = out.kd_nm_s_rad[j];
    }
    rig.world().set_joint_targets(t);
    ASSERT_FALSE(rig.world().step().fell) << "fell at tick " << k;
  }
  const Eigen::Vector3d truth = rig.body().world_from_body.translation();
  const double distance = rig.world().travelled_m();
  const double error = (kalman.output().p_world_m.head<2>() - truth.head<2>()).norm();
  std::printf("estimator: %.3f m error over a %.2f m walk = %.1f%% (the paper: 12.2%%)\n", error,
              distance, 100.0 * error / distance);
  EXPECT_GT(distance, 9.5);
  EXPECT_LT(error / distance, 0.122);
}

TEST(Walking, OutputsStayFiniteAndWithinLimitsOnBadInput) {
  Rig rig;
  ControllerInput in = rig.input();
  in.q_rad[1][2] = std::nan("");
  in.state.v_world_mps.x() = std::nan("");
  const ControllerOutput out = rig.controller().update(in);
  const ControllerConfig cfg;
  for (int k = 0; k < 12; ++k) {
    EXPECT_TRUE(std::isfinite(out.tau_ff_nm[k]));
    EXPECT_LE(std::abs(out.tau_ff_nm[k]), cfg.torque_limit_nm[k % 3]);
    EXPECT_TRUE(std::isfinite(out.q_des_rad[k]));
    EXPECT_LE(std::abs(out.dq_des_rad_s[k]), cfg.joint_speed_limit_rad_s[k % 3]);
  }
  EXPECT_FALSE(rig.controller().set_com_command({std::nan(""), 0, 0}, 0.0));
  EXPECT_FALSE(rig.controller().set_com_command({5.0, 0, 0}, 0.0));
  EXPECT_EQ(rig.controller().rejected_commands(), 2u);
}

// A swing leg near full stretch: J^-1 v_des grows without bound, the joint targets do not.
TEST(Walking, ASwingLegNearFullStretchGetsTargetSpeedsWithinTheJointsLimits) {
  auto swing_targets = [](const ControllerConfig& cfg, uint64_t* clamped) {
    Rig rig(cfg);
    for (int k = 0; k < 100; ++k) {
      rig.controller().set_com_command({0.3, 0, 0}, rig.world().time_s());
      rig.tick();
    }
    ControllerInput in = rig.input();
    in.state.v_world_mps.z() = 0.5;  // the trunk rising fast: every foot's target runs down
    for (int leg = 0; leg < kLegs; ++leg) in.q_rad[leg][2] = -0.004;  // knees all but straight
    const ControllerOutput out = rig.controller().update(in);
    *clamped = rig.controller().clamped_joint_speeds();
    double fastest = 0.0;
    for (double dq : out.dq_des_rad_s) fastest = std::max(fastest, std::abs(dq));
    return std::make_pair(out, fastest);
  };
  ControllerConfig unlimited;
  unlimited.joint_speed_limit_rad_s = {1e9, 1e9, 1e9};
  uint64_t clamped = 0;
  const double free_fastest = swing_targets(unlimited, &clamped).second;
  ASSERT_GT(free_fastest, 100.0) << "the case no longer asks for speeds past the limits";
  EXPECT_EQ(clamped, 0u);
  const ControllerConfig cfg;
  const auto [out, fastest] = swing_targets(cfg, &clamped);
  for (int k = 0; k < 12; ++k) {
    EXPECT_LE(std::abs(out.dq_des_rad_s[k]), cfg.joint_speed_limit_rad_s[k % 3]) << "joint " << k;
  }
  EXPECT_GT(clamped, 0u);
  EXPECT_GT(fastest, 20.0);  // clamped to the limit, not zeroed
}

}  // namespace
}  // namespace quadnav::controller

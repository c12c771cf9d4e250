// The trunk state estimators on a synthetic trot and standing still: drift, velocity, invalid
// input, config checks, and the ground-truth passthrough.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <iostream>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "quadnav/controller/state_estimator.hpp"

namespace quadnav::controller {
namespace {

constexpr double kDtS = 0.002;
constexpr double kGravityMps2 = 9.81;
constexpr double kPi = std::numbers::pi;

// the paper's linear KF: 12.2% position error over a 10 m walk
constexpr double kPaperDriftFraction = 0.122;
constexpr double kWalkDistanceM = 10.0;
// what this filter does on the synthetic trot, with margin: ~0.4% (swing_inflation 100, too
// little to free a swinging foot, gives ~3%)
constexpr double kSyntheticDriftFraction = 0.02;

/// A trunk walking or standing, with its feet: every quantity analytic, so the kinematics agree.
struct Motion {
  double speed_mps = 0.3;  ///< forward, along world x
  double period_s = 0.26;
  double duty = 0.5;                                      ///< 1: every foot always down
  std::array<double, kLegs> offsets{0.0, 0.5, 0.5, 0.0};  ///< FR, FL, HR, HL: diagonal pairs
  double height_m = 0.30;
  double sway_m = 0.005;    ///< lateral, once a period
  double bob_m = 0.005;     ///< vertical, twice a period
  double roll_rad = 0.02;   ///< once a period
  double pitch_rad = 0.01;  ///< twice a period
  double hip_x_m = 0.19;    ///< nominal footholds under the hips
  double hip_y_m = 0.11;
  double swing_height_m = 0.06;
  double foot_radius_m = 0.015;  ///< a stance foot's centre sits this high
  double trust_window = 0.2;     ///< trust ramps over this fraction of stance at each end

  static Motion standing() {
    Motion m;
    m.speed_mps = 0.0;
    m.duty = 1.0;
    m.sway_m = 0.0;
    m.bob_m = 0.0;
    m.roll_rad = 0.0;
    m.pitch_rad = 0.0;
    return m;
  }
};

struct TrunkTruth {
  Eigen::Vector3d p_world_m, v_world_mps, a_world_mps2;
  Eigen::Quaterniond orientation;  // world_from_body
  Eigen::Vector3d omega_body_rad_s;
};

struct FootTruth {
  Eigen::Vector3d p_world_m, v_world_mps;
  double trust = 0.0;
};

TrunkTruth trunk_at(const Motion& m, double t_s) {
  const double w = 2.0 * kPi / m.period_s;
  TrunkTruth truth;
  truth.p_world_m = {m.speed_mps * t_s, m.sway_m * std::sin(w * t_s),
                     m.height_m + m.bob_m * std::sin(2.0 * w * t_s)};
  truth.v_world_mps = {m.speed_mps, m.sway_m * w * std::cos(w * t_s),
                       2.0 * w * m.bob_m * std::cos(2.0 * w * t_s)};
  truth.a_world_mps2 = {0.0, -m.sway_m * w * w * std::sin(w * t_s),
                        -4.0 * w * w * m.bob_m * std::sin(2.0 * w * t_s)};
  const double roll = m.roll_rad * std::sin(w * t_s);
  const double roll_rate = m.roll_rad * w * std::cos(w * t_s);
  const double pitch = m.pitch_rad * std::sin(2.0 * w * t_s);
  const double pitch_rate = 2.0 * w * m.pitch_rad * std::cos(2.0 * w * t_s);
  // yaw 0: R = Ry(pitch) Rx(roll), omega_body = roll_rate x + pitch_rate Rx(roll)^T y
  truth.orientation = Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                      Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX());
  truth.omega_body_rad_s = {roll_rate, std::cos(roll) * pitch_rate, -std::sin(roll) * pitch_rate};
  return truth;
}

// where leg's k-th stance puts the foot: under the hip at mid-stance
Eigen::Vector3d foothold(const Motion& m, int leg, double k) {
  const double mid_stance_s = (k + m.offsets[leg] + 0.5 * m.duty) * m.period_s;
  const double front = (leg == kFR || leg == kFL) ? 1.0 : -1.0;
  const double side = (leg == kFL || leg == kHL) ? 1.0 : -1.0;
  return {m.speed_mps * mid_stance_s + front * m.hip_x_m, side * m.hip_y_m, m.foot_radius_m};
}

FootTruth foot_at(const Motion& m, int leg, double t_s) {
  const double cycles = t_s / m.period_s - m.offsets[leg];
  const double k = std::floor(cycles);
  const double phase = cycles - k;  // 0 at touchdown
  FootTruth foot;
  if (phase < m.duty) {
    foot.p_world_m = foothold(m, leg, k);
    foot.v_world_mps.setZero();
    const double stance_progress = phase / m.duty;
    foot.trust = m.duty >= 1.0 ? 1.0
                               : std::min({1.0, stance_progress / m.trust_window,
                                           (1.0 - stance_progress) / m.trust_window});
    return foot;
  }
  const double swing_s = (1.0 - m.duty) * m.period_s;
  const double s = (phase - m.duty) / (1.0 - m.duty);
  const Eigen::Vector3d from = foothold(m, leg, k);
  const Eigen::Vector3d step = foothold(m, leg, k + 1.0) - from;
  // smooth at both ends: the foot leaves and lands at rest
  foot.p_world_m =
      from + step * 0.5 * (1.0 - std::cos(kPi * s)) +
      Eigen::Vector3d::UnitZ() * m.swing_height_m * 0.5 * (1.0 - std::cos(2 * kPi * s));
  foot.v_world_mps =
      step * 0.5 * kPi * std::sin(kPi * s) / swing_s +
      Eigen::Vector3d::UnitZ() * m.swing_height_m * kPi * std::sin(2 * kPi * s) / swing_s;
  foot.trust = 0.0;
  return foot;
}

/// Sensor errors; all zero gives the exact kinematics.
struct SensorNoise {
  double accel_mps2 = 0.1;  ///< white, per sample
  Eigen::Vector3d accel_bias_mps2{0.05, -0.04, 0.08};
  double gyro_rad_s = 0.01;
  Eigen::Vector3d gyro_bias_rad_s{0.002, -0.001, 0.001};
  double orientation_rad = 0.003;  ///< the IMU filter's error, white, about each axis
  double foot_position_m = 0.002;  ///< joint encoders through the kinematics
  double foot_velocity_mps = 0.05;

  static SensorNoise none() {
    SensorNoise n;
    n.accel_mps2 = 0.0;
    n.accel_bias_mps2.setZero();
    n.gyro_rad_s = 0.0;
    n.gyro_bias_rad_s.setZero();
    n.orientation_rad = 0.0;
    n.foot_position_m = 0.0;
    n.foot_velocity_mps = 0.0;
    return n;
  }
};

/// Turns the motion into what the robot's sensors would read at t_s.
class SensorModel final {
 public:
  SensorModel(const Motion& motion, const SensorNoise& noise, uint32_t seed)
      : motion_(motion), noise_(noise), rng_(seed) {}

  EstimatorInput read(double t_s) {
    const TrunkTruth trunk = trunk_at(motion_, t_s);
    const Eigen::Matrix3d body_from_world = trunk.orientation.toRotationMatrix().transpose();
    EstimatorInput input;
    const Eigen::Vector3d tilt_error_rad = white(noise_.orientation_rad);
    input.orientation =
        trunk.orientation *
        Eigen::Quaterniond(Eigen::AngleAxisd(tilt_error_rad.norm(), tilt_error_rad.normalized()));
    input.accel_body_mps2 =
        body_from_world * (trunk.a_world_mps2 + Eigen::Vector3d(0.0, 0.0, kGravityMps2)) +
        noise_.accel_bias_mps2 + white(noise_.accel_mps2);
    input.gyro_body_rad_s =
        trunk.omega_body_rad_s + noise_.gyro_bias_rad_s + white(noise_.gyro_rad_s);
    for (int leg = 0; leg < kLegs; ++leg) {
      const FootTruth foot = foot_at(motion_, leg, t_s);
      const Eigen::Vector3d p_body_m = body_from_world * (foot.p_world_m - trunk.p_world_m);
      const Eigen::Vector3d v_body_mps = body_from_world * (foot.v_world_mps - trunk.v_world_mps) -
                                         trunk.omega_body_rad_s.cross(p_body_m);
      input.p_foot_body_m[leg] = p_body_m + white(noise_.foot_position_m);
      input.v_foot_body_mps[leg] = v_body_mps + white(noise_.foot_velocity_mps);
      input.contact_trust[leg] = foot.trust;
    }
    return input;
  }

 private:
  Eigen::Vector3d white(double stddev) {
    if (stddev == 0.0) return Eigen::Vector3d::Zero();
    std::normal_distribution<double> normal(0.0, stddev);
    return {normal(rng_), normal(rng_), normal(rng_)};
  }

  Motion motion_;
  SensorNoise noise_;
  std::mt19937 rng_;
};

struct RunResult {
  double distance_m = 0.0;               ///< horizontal, start to end
  double position_error_m = 0.0;         ///< at the end
  double mean_velocity_error_mps = 0.0;  ///< |v_est - v_true| averaged after the settling time
  Eigen::Vector3d mean_velocity_bias_mps = Eigen::Vector3d::Zero();
};

// the velocity starts at 0 while the trunk walks at speed; the mean leaves that out
constexpr double kVelocitySettlingS = 0.5;

RunResult run(const Motion& motion, const SensorNoise& noise, double duration_s,
              LinearKalmanEstimator& estimator, uint32_t seed = 7) {
  SensorModel sensors(motion, noise, seed);
  estimator.reset(trunk_at(motion, 0.0).p_world_m, sensors.read(0.0));
  RunResult result;
  int averaged = 0;
  const int steps = static_cast<int>(std::lround(duration_s / kDtS));
  for (int i = 1; i <= steps; ++i) {
    const double t_s = i * kDtS;
    const EstimatorOutput& out = estimator.update(sensors.read(t_s));
    const TrunkTruth truth = trunk_at(motion, t_s);
    if (t_s >= kVelocitySettlingS) {
      const Eigen::Vector3d error_mps = out.v_world_mps - truth.v_world_mps;
      result.mean_velocity_error_mps += error_mps.norm();
      result.mean_velocity_bias_mps += error_mps;
      ++averaged;
    }
    if (i == steps) {
      result.distance_m = (truth.p_world_m - trunk_at(motion, 0.0).p_world_m).head<2>().norm();
      result.position_error_m = (out.p_world_m - truth.p_world_m).norm();
    }
  }
  result.mean_velocity_error_mps /= averaged;
  result.mean_velocity_bias_mps /= averaged;
  return result;
}

double walk_duration_s(const Motion& motion) { return kWalkDistanceM / motion.speed_mps; }

TEST(SyntheticTrot, KinematicsAgreeWithFiniteDifferences) {
  const Motion motion;
  constexpr double kStepS = 1e-6;
  constexpr double kTolerance = 1e-4;  // central differences across a kink at 1.3 s
  for (const double t_s : {0.01, 0.05, 0.1, 0.17, 0.23, 1.3}) {
    const TrunkTruth before = trunk_at(motion, t_s - kStepS);
    const TrunkTruth now = trunk_at(motion, t_s);
    const TrunkTruth after = trunk_at(motion, t_s + kStepS);
    EXPECT_TRUE(
        now.v_world_mps.isApprox((after.p_world_m - before.p_world_m) / (2 * kStepS), kTolerance));
    EXPECT_LT(((after.v_world_mps - before.v_world_mps) / (2 * kStepS) - now.a_world_mps2).norm(),
              kTolerance);
    const Eigen::Matrix3d omega_hat =
        now.orientation.toRotationMatrix().transpose() *
        (after.orientation.toRotationMatrix() - before.orientation.toRotationMatrix()) /
        (2 * kStepS);
    EXPECT_LT(
        (Eigen::Vector3d(omega_hat(2, 1), omega_hat(0, 2), omega_hat(1, 0)) - now.omega_body_rad_s)
            .norm(),
        kTolerance);

    SensorModel sensors(motion, SensorNoise::none(), 1);
    const EstimatorInput in_before = sensors.read(t_s - kStepS);
    const EstimatorInput in_now = sensors.read(t_s);
    const EstimatorInput in_after = sensors.read(t_s + kStepS);
    for (int leg = 0; leg < kLegs; ++leg) {
      const Eigen::Vector3d dp_dt =
          (in_after.p_foot_body_m[leg] - in_before.p_foot_body_m[leg]) / (2 * kStepS);
      EXPECT_LT((dp_dt - in_now.v_foot_body_mps[leg]).norm(), kTolerance) << "leg " << leg;
      if (in_now.contact_trust[leg] > 0.0) {
        // a stance foot is still: the estimator's velocity measurement gives the trunk's
        const Eigen::Vector3d v_mps =
            -(now.orientation * (now.omega_body_rad_s.cross(in_now.p_foot_body_m[leg]) +
                                 in_now.v_foot_body_mps[leg]));
        EXPECT_LT((v_mps - now.v_world_mps).norm(), 1e-9) << "leg " << leg;
      }
    }
  }
}

TEST(SyntheticTrot, DiagonalPairsAlternateAndFeetLandWhereTheyLifted) {
  const Motion motion;
  for (const double t_s : {0.03, 0.1, 0.16, 0.2}) {
    const bool fr = foot_at(motion, kFR, t_s).p_world_m.z() <= motion.foot_radius_m;
    EXPECT_EQ(fr, foot_at(motion, kHL, t_s).p_world_m.z() <= motion.foot_radius_m);
    EXPECT_NE(fr, foot_at(motion, kFL, t_s).p_world_m.z() <= motion.foot_radius_m);
    EXPECT_EQ(fr, foot_at(motion, kHR, t_s).p_world_m.z() > motion.foot_radius_m);
  }
  // the foot's path is continuous at liftoff and touchdown
  const double stance_s = motion.duty * motion.period_s;
  for (const double event_s : {stance_s, motion.period_s}) {
    EXPECT_LT((foot_at(motion, kFR, event_s - 1e-9).p_world_m -
               foot_at(motion, kFR, event_s + 1e-9).p_world_m)
                  .norm(),
              1e-6);
  }
}

TEST(LinearKalmanEstimator, WalkingTenMetresDriftsLessThanThePaper) {
  const Motion motion;
  LinearKalmanEstimator estimator;
  const RunResult result = run(motion, SensorNoise{}, walk_duration_s(motion), estimator);
  const double drift_percent = 100.0 * result.position_error_m / result.distance_m;
  std::cout << "walk: " << result.distance_m << " m, final position error "
            << result.position_error_m << " m = " << drift_percent
            << "% (paper: " << 100.0 * kPaperDriftFraction << "%), mean velocity error "
            << result.mean_velocity_error_mps << " m/s, bias "
            << result.mean_velocity_bias_mps.transpose() << " m/s\n";
  RecordProperty("drift_percent", std::to_string(drift_percent));
  EXPECT_NEAR(result.distance_m, kWalkDistanceM, 0.05 * kWalkDistanceM);
  EXPECT_LT(result.position_error_m, kPaperDriftFraction * result.distance_m);
  // the paper's figure is from hardware; this one guards the filter against regressions here
  EXPECT_LT(result.position_error_m, kSyntheticDriftFraction * result.distance_m);
  EXPECT_LT(result.mean_velocity_error_mps, 0.03);
  EXPECT_LT(result.mean_velocity_bias_mps.norm(), 0.01);
  EXPECT_EQ(estimator.rejected_updates(), 0u);
}

TEST(LinearKalmanEstimator, ExactSensorsDriftAlmostNothing) {
  const Motion motion;
  LinearKalmanEstimator estimator;
  const RunResult result = run(motion, SensorNoise::none(), walk_duration_s(motion), estimator);
  // what is left is the prediction's Euler step (the accelerometer is sampled, not averaged)
  EXPECT_LT(result.position_error_m, 0.001 * result.distance_m);
  EXPECT_LT(result.mean_velocity_error_mps, 0.01);
  EXPECT_LT(result.mean_velocity_bias_mps.norm(), 0.002);
}

TEST(LinearKalmanEstimator, StandingTenSecondsDriftsUnderTwoCentimetres) {
  const Motion motion = Motion::standing();
  LinearKalmanEstimator estimator;
  const RunResult result = run(motion, SensorNoise{}, 10.0, estimator);
  std::cout << "standing 10 s: drift " << result.position_error_m << " m\n";
  EXPECT_LT(result.position_error_m, 0.02);
  EXPECT_LT(result.mean_velocity_error_mps, 0.01);
}

TEST(LinearKalmanEstimator, SwingFeetFollowTheLegsAndHorizontalPositionIsUnobservable) {
  const Motion motion;
  LinearKalmanEstimator estimator;
  SensorModel sensors(motion, SensorNoise{}, 3);
  estimator.reset(trunk_at(motion, 0.0).p_world_m, sensors.read(0.0));
  // t = 0.195 s: the middle of FL's and HR's first stance and of FR's and HL's first swing
  constexpr double kMidStepS = 0.195;
  const int steps = static_cast<int>(std::lround(kMidStepS / kDtS));
  for (int i = 1; i <= steps; ++i) estimator.update(sensors.read(i * kDtS));
  const double t_s = steps * kDtS;
  for (int leg = 0; leg < kLegs; ++leg) {
    EXPECT_LT((estimator.output().p_feet_world_m[leg] - foot_at(motion, leg, t_s).p_world_m).norm(),
              0.005)
        << "leg " << leg;
  }
  EXPECT_NEAR(estimator.output().p_feet_world_m[kFR].z(),
              motion.foot_radius_m + motion.swing_height_m, 0.005);

  const Eigen::Vector3d early_m2 = estimator.position_variance_m2();
  for (int i = steps + 1; i <= 10 * steps; ++i) estimator.update(sensors.read(i * kDtS));
  const Eigen::Vector3d late_m2 = estimator.position_variance_m2();
  EXPECT_GT(late_m2.x(), 2.0 * early_m2.x());
  EXPECT_GT(late_m2.y(), 2.0 * early_m2.y());
  EXPECT_LT(late_m2.z(), 1e-4);  // the feet on the ground hold the height
  EXPECT_LT(estimator.velocity_variance_m2_s2().maxCoeff(), 1e-3);
  EXPECT_EQ(estimator.covariance_diagonal().segment<3>(LinearKalmanEstimator::kPositionIndex),
            late_m2);
}

TEST(LinearKalmanEstimator, RejectsNonFiniteInputAndKeepsItsState) {
  const Motion motion;
  LinearKalmanEstimator estimator;
  SensorModel sensors(motion, SensorNoise{}, 5);
  estimator.reset(trunk_at(motion, 0.0).p_world_m, sensors.read(0.0));
  for (int i = 1; i <= 100; ++i) estimator.update(sensors.read(i * kDtS));
  const EstimatorOutput before = estimator.output();
  const LinearKalmanEstimator::StateVector variance_before = estimator.covariance_diagonal();

  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const EstimatorInput good = sensors.read(101 * kDtS);
  std::vector<EstimatorInput> bad(6, good);
  bad[0].accel_body_mps2.x() = nan;
  bad[1].gyro_body_rad_s.z() = inf;
  bad[2].p_foot_body_m[kHL].y() = nan;
  bad[3].v_foot_body_mps[kFR].x() = -inf;
  bad[4].contact_trust[kFL] = nan;
  bad[5].orientation.coeffs().setZero();
  for (size_t i = 0; i < bad.size(); ++i) {
    const EstimatorOutput& out = estimator.update(bad[i]);
    EXPECT_EQ(estimator.rejected_updates(), i + 1);
    EXPECT_EQ(out.p_world_m, before.p_world_m) << "input " << i;
    EXPECT_EQ(out.v_world_mps, before.v_world_mps) << "input " << i;
    EXPECT_EQ(out.p_feet_world_m[kHL], before.p_feet_world_m[kHL]) << "input " << i;
    EXPECT_EQ(estimator.covariance_diagonal(), variance_before) << "input " << i;
  }

  EstimatorInput out_of_range = good;
  out_of_range.contact_trust[kHR] = 1.5;
  estimator.update(out_of_range);
  EXPECT_EQ(estimator.rejected_updates(), bad.size() + 1);

  // the next good input carries on from the kept state
  const EstimatorOutput& after = estimator.update(good);
  EXPECT_EQ(estimator.rejected_updates(), bad.size() + 1);
  EXPECT_TRUE(after.p_world_m.allFinite());
  EXPECT_TRUE(estimator.covariance_diagonal().allFinite());
  EXPECT_LT((after.p_world_m - trunk_at(motion, 101 * kDtS).p_world_m).norm(), 0.01);
}

TEST(LinearKalmanEstimator, RejectsInputThatWouldOverflow) {
  const Motion motion;
  LinearKalmanEstimator estimator;
  SensorModel sensors(motion, SensorNoise{}, 5);
  estimator.reset(trunk_at(motion, 0.0).p_world_m, sensors.read(0.0));
  EstimatorInput huge = sensors.read(kDtS);
  huge.v_foot_body_mps[kFR].setConstant(std::numeric_limits<double>::max());
  huge.contact_trust[kFR] = 1.0;
  const EstimatorOutput& out = estimator.update(huge);
  EXPECT_EQ(estimator.rejected_updates(), 1u);
  EXPECT_TRUE(out.v_world_mps.allFinite());
}

TEST(LinearKalmanEstimator, ResetStartsFromTheKinematics) {
  const Motion motion;
  SensorModel sensors(motion, SensorNoise::none(), 1);
  const EstimatorInput first = sensors.read(0.0);
  LinearKalmanEstimator estimator;
  EXPECT_FALSE(estimator.initialised());
  EXPECT_THROW(estimator.update(first), std::logic_error);

  const Eigen::Vector3d p_world_m(1.0, -2.0, motion.height_m);
  estimator.reset(p_world_m, first);
  EXPECT_TRUE(estimator.initialised());
  const EstimatorOutput& out = estimator.output();
  EXPECT_EQ(out.p_world_m, p_world_m);
  EXPECT_EQ(out.v_world_mps, Eigen::Vector3d::Zero());
  for (int leg = 0; leg < kLegs; ++leg) {
    EXPECT_TRUE(
        out.p_feet_world_m[leg].isApprox(p_world_m + first.orientation * first.p_foot_body_m[leg]));
    EXPECT_NEAR(out.p_feet_world_m[leg].z(), motion.foot_radius_m, 1e-12);
  }
  EXPECT_TRUE(out.orientation.isApprox(first.orientation));
  EXPECT_EQ(out.omega_body_rad_s, first.gyro_body_rad_s);

  EstimatorInput bad = first;
  bad.accel_body_mps2.z() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(estimator.reset(p_world_m, bad), std::invalid_argument);
  EXPECT_THROW(
      estimator.reset(Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity()), first),
      std::invalid_argument);
}

std::string config_error(const EstimatorConfig& config) {
  try {
    LinearKalmanEstimator estimator(config);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(EstimatorConfig, DefaultsAreValid) {
  EXPECT_NO_THROW(validate(EstimatorConfig{}));
  EXPECT_EQ(EstimatorConfig{}.dt_s, kDtS);
}

TEST(EstimatorConfig, ErrorsNameTheField) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  struct Case {
    const char* field;
    double EstimatorConfig::*member;
    double bad;
  };
  const Case cases[] = {
      {"dt_s", &EstimatorConfig::dt_s, 0.0},
      {"gravity_mps2", &EstimatorConfig::gravity_mps2, -9.81},
      {"process_noise_position_m_per_sqrt_s", &EstimatorConfig::process_noise_position_m_per_sqrt_s,
       0.0},
      {"process_noise_velocity_mps_per_sqrt_s",
       &EstimatorConfig::process_noise_velocity_mps_per_sqrt_s, nan},
      {"process_noise_foot_m_per_sqrt_s", &EstimatorConfig::process_noise_foot_m_per_sqrt_s, -1.0},
      {"measurement_noise_foot_position_m", &EstimatorConfig::measurement_noise_foot_position_m,
       0.0},
      {"measurement_noise_foot_velocity_mps", &EstimatorConfig::measurement_noise_foot_velocity_mps,
       0.0},
      {"measurement_noise_foot_height_m", &EstimatorConfig::measurement_noise_foot_height_m,
       std::numeric_limits<double>::infinity()},
      {"ground_height_m", &EstimatorConfig::ground_height_m, nan},
      {"foot_radius_m", &EstimatorConfig::foot_radius_m, -0.01},
      {"swing_inflation", &EstimatorConfig::swing_inflation, -1.0},
      {"initial_velocity_stddev_mps", &EstimatorConfig::initial_velocity_stddev_mps, 0.0},
  };
  for (const Case& c : cases) {
    EstimatorConfig config;
    config.*c.member = c.bad;
    const std::string error = config_error(config);
    EXPECT_NE(error.find(std::string("EstimatorConfig.") + c.field), std::string::npos)
        << c.field << ": '" << error << "'";
  }
}

TEST(GroundTruthEstimator, ReturnsItsInput) {
  EstimatorOutput truth;
  truth.p_world_m = {1.0, 2.0, 0.3};
  truth.v_world_mps = {0.3, 0.0, -0.01};
  truth.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()));
  truth.omega_body_rad_s = {0.0, 0.1, 0.4};
  for (int leg = 0; leg < kLegs; ++leg) truth.p_feet_world_m[leg] = Eigen::Vector3d::Constant(leg);

  GroundTruthEstimator estimator;
  const EstimatorOutput& out = estimator.update(truth);
  EXPECT_EQ(&out, &estimator.output());
  EXPECT_EQ(out.p_world_m, truth.p_world_m);
  EXPECT_EQ(out.v_world_mps, truth.v_world_mps);
  EXPECT_EQ(out.orientation.coeffs(), truth.orientation.coeffs());
  EXPECT_EQ(out.omega_body_rad_s, truth.omega_body_rad_s);
  for (int leg = 0; leg < kLegs; ++leg)
    EXPECT_EQ(out.p_feet_world_m[leg], truth.p_feet_world_m[leg]);
}

}  // namespace
}  // namespace quadnav::controller

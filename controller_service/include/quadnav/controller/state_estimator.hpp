#pragma once
// Trunk state estimation: a linear Kalman filter fusing the IMU with leg kinematics, and a
// ground-truth passthrough for ablations.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cstdint>

#include "quadnav/controller/leg_kinematics.hpp"

namespace quadnav::controller {

/// One vector per leg, FR, FL, HR, HL.
using FootVectors = std::array<Eigen::Vector3d, kLegs>;

/// Four zero vectors: the default of every per-foot field.
FootVectors zero_foot_vectors();

/// One control tick's sensing, as the estimator takes it.
struct EstimatorInput {
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  ///< world_from_body, the IMU's
  /// Specific force: gravity included, as an accelerometer reads (1 g up when standing).
  Eigen::Vector3d accel_body_mps2 = Eigen::Vector3d::Zero();
  Eigen::Vector3d gyro_body_rad_s = Eigen::Vector3d::Zero();
  /// Foot position relative to the trunk origin, body frame, from leg kinematics.
  FootVectors p_foot_body_m = zero_foot_vectors();
  /// Foot velocity relative to the trunk, body frame, from J(q) dq.
  FootVectors v_foot_body_mps = zero_foot_vectors();
  /// 0 (swing: ignore) .. 1 (mid-stance: trust fully), from the gait phase.
  std::array<double, kLegs> contact_trust{};
};

/// The trunk's state as the controller uses it.
struct EstimatorOutput {
  Eigen::Vector3d p_world_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_world_mps = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  ///< world_from_body
  Eigen::Vector3d omega_body_rad_s = Eigen::Vector3d::Zero();
  FootVectors p_feet_world_m = zero_foot_vectors();
};

/// The linear Kalman filter's parameters.
///
/// Process noise is a white-noise density: a step of dt_s adds density^2 * dt_s to the variance.
/// Measurement noise is the standard deviation of one tick's measurement. A leg's trust t scales
/// its stance-only variances (foot process noise, foot velocity and height measurements) by
/// 1 + (1 - t) * swing_inflation; at t = 0 its velocity and height measurements are dropped.
struct EstimatorConfig {
  double dt_s = 0.002;  ///< one update: 500 Hz, the controller's rate
  double gravity_mps2 = 9.81;
  /// Position beyond p += v dt.
  double process_noise_position_m_per_sqrt_s = 0.01;
  /// Velocity beyond v += (R a + g) dt: accelerometer noise and bias, orientation error.
  double process_noise_velocity_mps_per_sqrt_s = 0.1;
  /// A stance foot slipping; in swing it grows by the swing inflation so the foot follows its
  /// kinematics freely.
  double process_noise_foot_m_per_sqrt_s = 0.01;
  /// Leg kinematics: p_foot_world - p = R p_foot_body.
  double measurement_noise_foot_position_m = 0.01;
  /// A stance foot is still: -v = R (omega x p_foot_body + v_foot_body).
  double measurement_noise_foot_velocity_mps = 0.1;
  /// A stance foot is on the ground.
  double measurement_noise_foot_height_m = 0.01;
  double ground_height_m = 0.0;  ///< world z of the flat ground
  /// How far above the ground the foot point of the kinematics is in stance: the foot sphere's
  /// radius when p_foot_body_m is its centre (as foot_position_body gives it), 0 for the sole.
  double foot_radius_m = 0.015;
  /// How much the stance-only variances grow as trust -> 0 (dimensionless, >= 0). It must free
  /// a swinging foot: a foot that lags its kinematics pulls the trunk along, and on a synthetic
  /// 0.3 m/s trot with exact sensors 100 (Cheetah-Software's figure) drifts 2.8%, 1e4 0.03%.
  double swing_inflation = 1e4;
  /// Velocity at reset is taken as 0 with this standard deviation; position as exact.
  double initial_velocity_stddev_mps = 0.5;
};

/// Throws std::invalid_argument naming the first field out of range.
void validate(const EstimatorConfig& config);

/// A linear Kalman filter over the trunk position and velocity and the four foot positions, all
/// in the world frame (the idea of Bledt et al. 2018, MIT Cheetah 3).
///
/// Orientation and angular velocity are the IMU's, passed through. Each update predicts with
/// the accelerometer (p += v dt, v += (R a + g) dt, feet still), then measures every foot
/// relative to the trunk, and the trunk velocity and the foot height from every foot in stance.
/// The horizontal position is not observable: it drifts like odometry, and its variance grows
/// without bound; the height and the velocity are observable while a foot is down.
///
/// An update whose input is not finite, whose orientation is not a unit quaternion (to within
/// 1%) or whose trust is outside [0, 1] is rejected, as is one whose result would not be finite
/// (finite input that overflows): the state is kept, the output not changed, and
/// rejected_updates() counts it. Updates allocate nothing.
class LinearKalmanEstimator final {
 public:
  static constexpr int kStateSize = 6 + 3 * kLegs;
  static constexpr int kPositionIndex = 0;  ///< p_world_m
  static constexpr int kVelocityIndex = 3;  ///< v_world_mps
  static constexpr int kFeetIndex = 6;      ///< foot `leg` at kFeetIndex + 3 * leg
  using StateVector = Eigen::Matrix<double, kStateSize, 1>;
  using StateMatrix = Eigen::Matrix<double, kStateSize, kStateSize>;

  /// Throws std::invalid_argument if the config is out of range (see validate).
  explicit LinearKalmanEstimator(const EstimatorConfig& config = {});

  LinearKalmanEstimator(const LinearKalmanEstimator&) = default;
  LinearKalmanEstimator& operator=(const LinearKalmanEstimator&) = default;
  LinearKalmanEstimator(LinearKalmanEstimator&&) = default;
  LinearKalmanEstimator& operator=(LinearKalmanEstimator&&) = default;

  /// Starts at `p_world_m` (taken as exact) at rest, each foot where the kinematics of `first`
  /// put it, and zeroes rejected_updates(). Throws std::invalid_argument if `p_world_m` or
  /// `first` would be rejected by update.
  void reset(const Eigen::Vector3d& p_world_m, const EstimatorInput& first);

  /// Advances one dt_s with `input`. Throws std::logic_error before the first reset.
  const EstimatorOutput& update(const EstimatorInput& input);

  const EstimatorOutput& output() const { return output_; }
  /// Variances in the state order (kPositionIndex, kVelocityIndex, kFeetIndex), m^2 and m^2/s^2.
  StateVector covariance_diagonal() const { return covariance_.diagonal(); }
  Eigen::Vector3d position_variance_m2() const {
    return covariance_.diagonal().segment<3>(kPositionIndex);
  }
  Eigen::Vector3d velocity_variance_m2_s2() const {
    return covariance_.diagonal().segment<3>(kVelocityIndex);
  }
  /// `leg` in [0, kLegs).
  Eigen::Vector3d foot_variance_m2(int leg) const {
    return covariance_.diagonal().segment<3>(kFeetIndex + 3 * leg);
  }
  /// Updates rejected (see above) since the last reset.
  uint64_t rejected_updates() const { return rejected_updates_; }
  bool initialised() const { return initialised_; }
  const EstimatorConfig& config() const { return config_; }

 private:
  void write_output(const Eigen::Quaterniond& orientation, const Eigen::Vector3d& omega_body_rad_s);

  EstimatorConfig config_;
  StateMatrix transition_;  // the prediction, constant
  StateVector state_ = StateVector::Zero();
  StateMatrix covariance_ = StateMatrix::Zero();
  EstimatorOutput output_;
  uint64_t rejected_updates_ = 0;
  bool initialised_ = false;
};

/// The estimator for ablations: the simulator's ground truth, stored as it comes, so the
/// controller can switch between it and LinearKalmanEstimator by config.
class GroundTruthEstimator final {
 public:
  const EstimatorOutput& update(const EstimatorOutput& truth) {
    output_ = truth;
    return output_;
  }
  const EstimatorOutput& output() const { return output_; }

 private:
  EstimatorOutput output_;
};

}  // namespace quadnav::controller

// The linear Kalman trunk estimator and the ground-truth passthrough.

#include "quadnav/controller/state_estimator.hpp"

#include <Eigen/Cholesky>

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace quadnav::controller {
namespace {

using StateVector = LinearKalmanEstimator::StateVector;
using StateMatrix = LinearKalmanEstimator::StateMatrix;
constexpr int kStateSize = LinearKalmanEstimator::kStateSize;
constexpr int kPositionIndex = LinearKalmanEstimator::kPositionIndex;
constexpr int kVelocityIndex = LinearKalmanEstimator::kVelocityIndex;
constexpr int kFeetIndex = LinearKalmanEstimator::kFeetIndex;

// measurements: each foot relative to the trunk, then the trunk velocity from each foot, then
// each foot's height
constexpr int kRelativeRow = 0;
constexpr int kVelocityRow = 3 * kLegs;
constexpr int kHeightRow = 6 * kLegs;
constexpr int kMeasurementSize = 7 * kLegs;
using MeasurementVector = Eigen::Matrix<double, kMeasurementSize, 1>;
using MeasurementMatrix = Eigen::Matrix<double, kMeasurementSize, kMeasurementSize>;
using MeasurementJacobian = Eigen::Matrix<double, kMeasurementSize, kStateSize>;
using GainMatrix = Eigen::Matrix<double, kStateSize, kMeasurementSize>;

// an IMU's quaternion is unit to rounding; one 1% off means something upstream is broken
constexpr double kQuaternionNormTolerance = 0.01;

int foot_index(int leg) { return kFeetIndex + 3 * leg; }

std::string field_error(const char* field, double value, const char* requirement) {
  std::ostringstream message;
  message << "EstimatorConfig." << field << " must be " << requirement << ", got " << value;
  return message.str();
}

void require_positive(const char* field, double value) {
  if (!(std::isfinite(value) && value > 0.0)) {
    throw std::invalid_argument(field_error(field, value, "positive and finite"));
  }
}

void require_non_negative(const char* field, double value) {
  if (!(std::isfinite(value) && value >= 0.0)) {
    throw std::invalid_argument(field_error(field, value, ">= 0 and finite"));
  }
}

void require_finite(const char* field, double value) {
  if (!std::isfinite(value)) throw std::invalid_argument(field_error(field, value, "finite"));
}

bool is_valid(const EstimatorInput& input) {
  const Eigen::Vector4d& q = input.orientation.coeffs();
  if (!q.allFinite() || std::abs(q.norm() - 1.0) > kQuaternionNormTolerance) return false;
  if (!input.accel_body_mps2.allFinite() || !input.gyro_body_rad_s.allFinite()) return false;
  for (int leg = 0; leg < kLegs; ++leg) {
    const double trust = input.contact_trust[leg];
    if (!(trust >= 0.0 && trust <= 1.0)) return false;  // false for NaN too
    if (!input.p_foot_body_m[leg].allFinite() || !input.v_foot_body_mps[leg].allFinite()) {
      return false;
    }
  }
  return true;
}

// p += v dt; v and the feet carry over (the acceleration enters as an input)
StateMatrix make_transition(double dt_s) {
  StateMatrix a = StateMatrix::Identity();
  a.block<3, 3>(kPositionIndex, kVelocityIndex) = Eigen::Matrix3d::Identity() * dt_s;
  return a;
}

// the rows of a foot measured in stance, zeroed for a foot in swing
MeasurementJacobian make_measurement_jacobian() {
  MeasurementJacobian h = MeasurementJacobian::Zero();
  for (int leg = 0; leg < kLegs; ++leg) {
    h.block<3, 3>(kRelativeRow + 3 * leg, kPositionIndex) = -Eigen::Matrix3d::Identity();
    h.block<3, 3>(kRelativeRow + 3 * leg, foot_index(leg)) = Eigen::Matrix3d::Identity();
    h.block<3, 3>(kVelocityRow + 3 * leg, kVelocityIndex) = Eigen::Matrix3d::Identity();
    h(kHeightRow + leg, foot_index(leg) + 2) = 1.0;
  }
  return h;
}

}  // namespace

FootVectors zero_foot_vectors() {
  FootVectors zero;
  zero.fill(Eigen::Vector3d::Zero());
  return zero;
}

void validate(const EstimatorConfig& config) {
  require_positive("dt_s", config.dt_s);
  require_positive("gravity_mps2", config.gravity_mps2);
  require_positive("process_noise_position_m_per_sqrt_s",
                   config.process_noise_position_m_per_sqrt_s);
  require_positive("process_noise_velocity_mps_per_sqrt_s",
                   config.process_noise_velocity_mps_per_sqrt_s);
  require_positive("process_noise_foot_m_per_sqrt_s", config.process_noise_foot_m_per_sqrt_s);
  require_positive("measurement_noise_foot_position_m", config.measurement_noise_foot_position_m);
  require_positive("measurement_noise_foot_velocity_mps",
                   config.measurement_noise_foot_velocity_mps);
  require_positive("measurement_noise_foot_height_m", config.measurement_noise_foot_height_m);
  require_finite("ground_height_m", config.ground_height_m);
  require_non_negative("foot_radius_m", config.foot_radius_m);
  require_non_negative("swing_inflation", config.swing_inflation);
  require_positive("initial_velocity_stddev_mps", config.initial_velocity_stddev_mps);
}

LinearKalmanEstimator::LinearKalmanEstimator(const EstimatorConfig& config)
    : config_(config), transition_(make_transition(config.dt_s)) {
  validate(config_);
}

void LinearKalmanEstimator::reset(const Eigen::Vector3d& p_world_m, const EstimatorInput& first) {
  if (!p_world_m.allFinite() || !is_valid(first)) {
    throw std::invalid_argument(
        "LinearKalmanEstimator::reset: the position or the first input is not finite, or the "
        "orientation is not a unit quaternion, or a trust is outside [0, 1]");
  }
  const Eigen::Quaterniond orientation = first.orientation.normalized();
  const Eigen::Matrix3d world_from_body = orientation.toRotationMatrix();
  const double foot_variance_m2 =
      config_.measurement_noise_foot_position_m * config_.measurement_noise_foot_position_m;

  state_.setZero();
  state_.segment<3>(kPositionIndex) = p_world_m;
  covariance_.setZero();
  covariance_.diagonal()
      .segment<3>(kVelocityIndex)
      .setConstant(config_.initial_velocity_stddev_mps * config_.initial_velocity_stddev_mps);
  for (int leg = 0; leg < kLegs; ++leg) {
    state_.segment<3>(foot_index(leg)) = p_world_m + world_from_body * first.p_foot_body_m[leg];
    covariance_.diagonal().segment<3>(foot_index(leg)).setConstant(foot_variance_m2);
  }
  rejected_updates_ = 0;
  initialised_ = true;
  write_output(orientation, first.gyro_body_rad_s);
}

const EstimatorOutput& LinearKalmanEstimator::update(const EstimatorInput& input) {
  if (!initialised_) throw std::logic_error("LinearKalmanEstimator::update before reset");
  if (!is_valid(input)) {
    ++rejected_updates_;
    return output_;
  }
  const double dt_s = config_.dt_s;
  const Eigen::Quaterniond orientation = input.orientation.normalized();
  const Eigen::Matrix3d world_from_body = orientation.toRotationMatrix();
  const Eigen::Vector3d gravity_world_mps2(0.0, 0.0, -config_.gravity_mps2);

  // predict
  const Eigen::Vector3d accel_world_mps2 =
      world_from_body * input.accel_body_mps2 + gravity_world_mps2;
  StateVector state = transition_ * state_;
  state.segment<3>(kVelocityIndex) += accel_world_mps2 * dt_s;
  StateVector process_variance = StateVector::Zero();
  process_variance.segment<3>(kPositionIndex)
      .setConstant(config_.process_noise_position_m_per_sqrt_s *
                   config_.process_noise_position_m_per_sqrt_s * dt_s);
  process_variance.segment<3>(kVelocityIndex)
      .setConstant(config_.process_noise_velocity_mps_per_sqrt_s *
                   config_.process_noise_velocity_mps_per_sqrt_s * dt_s);
  for (int leg = 0; leg < kLegs; ++leg) {
    const double inflation = 1.0 + (1.0 - input.contact_trust[leg]) * config_.swing_inflation;
    process_variance.segment<3>(foot_index(leg))
        .setConstant(config_.process_noise_foot_m_per_sqrt_s *
                     config_.process_noise_foot_m_per_sqrt_s * dt_s * inflation);
  }
  StateMatrix covariance = transition_ * covariance_ * transition_.transpose();
  covariance.diagonal() += process_variance;

  // measure: innovations and their variances, with a swinging foot's stance rows dropped
  MeasurementJacobian h = make_measurement_jacobian();
  MeasurementVector innovation;
  MeasurementVector measurement_variance;
  const double relative_variance_m2 =
      config_.measurement_noise_foot_position_m * config_.measurement_noise_foot_position_m;
  const double velocity_variance_m2_s2 =
      config_.measurement_noise_foot_velocity_mps * config_.measurement_noise_foot_velocity_mps;
  const double height_variance_m2 =
      config_.measurement_noise_foot_height_m * config_.measurement_noise_foot_height_m;
  const double stance_height_m = config_.ground_height_m + config_.foot_radius_m;
  for (int leg = 0; leg < kLegs; ++leg) {
    const Eigen::Vector3d& p_foot_body_m = input.p_foot_body_m[leg];
    const Eigen::Vector3d p_foot_world_m = state.segment<3>(foot_index(leg));
    const double trust = input.contact_trust[leg];
    const double inflation = 1.0 + (1.0 - trust) * config_.swing_inflation;
    const int relative_row = kRelativeRow + 3 * leg;
    const int velocity_row = kVelocityRow + 3 * leg;
    const int height_row = kHeightRow + leg;

    innovation.segment<3>(relative_row) =
        world_from_body * p_foot_body_m - (p_foot_world_m - state.segment<3>(kPositionIndex));
    measurement_variance.segment<3>(relative_row).setConstant(relative_variance_m2);

    measurement_variance.segment<3>(velocity_row).setConstant(velocity_variance_m2_s2 * inflation);
    measurement_variance(height_row) = height_variance_m2 * inflation;
    if (trust > 0.0) {
      const Eigen::Vector3d v_from_foot_world_mps =
          -world_from_body *
          (input.gyro_body_rad_s.cross(p_foot_body_m) + input.v_foot_body_mps[leg]);
      innovation.segment<3>(velocity_row) =
          v_from_foot_world_mps - state.segment<3>(kVelocityIndex);
      innovation(height_row) = stance_height_m - p_foot_world_m.z();
    } else {
      h.middleRows<3>(velocity_row).setZero();
      h.row(height_row).setZero();
      innovation.segment<3>(velocity_row).setZero();
      innovation(height_row) = 0.0;
    }
  }

  const GainMatrix covariance_ht = covariance * h.transpose();
  MeasurementMatrix s = h * covariance_ht;
  s.diagonal() += measurement_variance;
  const Eigen::LDLT<MeasurementMatrix> s_ldlt(s);
  const GainMatrix k = s_ldlt.solve(covariance_ht.transpose()).transpose();
  state += k * innovation;
  // Joseph form: stays symmetric positive semi-definite under rounding
  const StateMatrix i_minus_kh = StateMatrix::Identity() - k * h;
  covariance = i_minus_kh * covariance * i_minus_kh.transpose() +
               k * measurement_variance.asDiagonal() * k.transpose();
  covariance = 0.5 * (covariance + covariance.transpose()).eval();

  // finite input can still overflow; keep the last good state rather than propagate it
  if (!state.allFinite() || !covariance.allFinite()) {
    ++rejected_updates_;
    return output_;
  }
  state_ = state;
  covariance_ = covariance;
  write_output(orientation, input.gyro_body_rad_s);
  return output_;
}

void LinearKalmanEstimator::write_output(const Eigen::Quaterniond& orientation,
                                         const Eigen::Vector3d& omega_body_rad_s) {
  output_.p_world_m = state_.segment<3>(kPositionIndex);
  output_.v_world_mps = state_.segment<3>(kVelocityIndex);
  output_.orientation = orientation;
  output_.omega_body_rad_s = omega_body_rad_s;
  for (int leg = 0; leg < kLegs; ++leg) {
    output_.p_feet_world_m[leg] = state_.segment<3>(foot_index(leg));
  }
}

}  // namespace quadnav::controller

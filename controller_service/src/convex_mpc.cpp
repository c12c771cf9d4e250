// The convex MPC: dynamics, exact discretisation, condensing, and the QP call.

#include "quadnav/controller/convex_mpc.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace quadnav::controller {
namespace {

constexpr int kForces = 3 * kLegCount;
// offsets in the state vector
constexpr int kRpy = 0;
constexpr int kPos = 3;
constexpr int kOmega = 6;
constexpr int kVel = 9;
constexpr int kGravity = 12;
constexpr int kRowsPerFoot = 5;
constexpr int kMaxHorizon = 100;
constexpr double kInf = std::numeric_limits<double>::infinity();
// the previous forces are reused only where they carried at least this share of m g
constexpr double kMinSupportShare = 1e-3;
constexpr double kSymmetryTol = 1e-9;

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return s;
}

Eigen::Matrix3d yaw_rotation(double yaw_rad) {
  return Eigen::AngleAxisd(yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

[[noreturn]] void reject(const std::string& field, const std::string& rule) {
  throw std::invalid_argument("MpcConfig." + field + " must be " + rule);
}

[[noreturn]] void reject(const std::string& field, const std::string& rule, double value) {
  reject(field, rule + ", got " + std::to_string(value));
}

const MpcConfig& validated(const MpcConfig& config) {
  validate(config);
  return config;
}

double elapsed_us(std::chrono::steady_clock::time_point from,
                  std::chrono::steady_clock::time_point to) {
  return std::chrono::duration<double, std::micro>(to - from).count();
}

}  // namespace

void validate(const MpcConfig& config) {
  if (config.horizon < 1 || config.horizon > kMaxHorizon) {
    reject("horizon", "in [1, " + std::to_string(kMaxHorizon) + "]", config.horizon);
  }
  if (!(config.dt_s > 0.0) || !std::isfinite(config.dt_s)) reject("dt_s", "> 0", config.dt_s);
  if (!(config.mu > 0.0) || !std::isfinite(config.mu)) reject("mu", "> 0", config.mu);
  if (!(config.f_min_n >= 0.0) || !std::isfinite(config.f_min_n)) {
    reject("f_min_n", ">= 0", config.f_min_n);
  }
  if (!(config.f_max_n > config.f_min_n) || !std::isfinite(config.f_max_n)) {
    reject("f_max_n", "finite and > f_min_n", config.f_max_n);
  }
  if (!(config.mass_kg > 0.0) || !std::isfinite(config.mass_kg)) {
    reject("mass_kg", "> 0", config.mass_kg);
  }
  const Eigen::Matrix3d& inertia = config.inertia_body_kgm2;
  if (!inertia.allFinite() ||
      (inertia - inertia.transpose()).cwiseAbs().maxCoeff() > kSymmetryTol * inertia.norm()) {
    reject("inertia_body_kgm2", "finite and symmetric");
  }
  if (Eigen::LLT<Eigen::Matrix3d>(inertia).info() != Eigen::Success) {
    reject("inertia_body_kgm2", "positive definite");
  }
  for (size_t i = 0; i < config.state_weights.size(); ++i) {
    const double w = config.state_weights[i];
    if (!(w >= 0.0) || !std::isfinite(w)) {
      reject("state_weights[" + std::to_string(i) + "]", ">= 0", w);
    }
  }
  if (!(config.force_weight > 0.0) || !std::isfinite(config.force_weight)) {
    reject("force_weight", "> 0", config.force_weight);
  }
  if (!(config.gravity_mps2 >= 0.0) || !std::isfinite(config.gravity_mps2)) {
    reject("gravity_mps2", ">= 0", config.gravity_mps2);
  }
  if (config.qp_max_iterations < 1) {
    reject("qp_max_iterations", ">= 1", config.qp_max_iterations);
  }
}

void set_velocity_reference(const MpcConfig& config, const MpcVelocityCommand& command,
                            MpcInput& input) {
  const MpcState& now = input.state;
  const double yaw_rad = now.rpy_rad.z();
  const Eigen::Vector3d v_world_mps =
      yaw_rotation(yaw_rad) * Eigen::Vector3d(command.v_forward_mps, command.v_lateral_mps, 0.0);
  input.reference.resize(config.horizon);
  for (int k = 0; k < config.horizon; ++k) {
    const double t_s = (k + 1) * config.dt_s;
    MpcStateVector& target = input.reference[k];
    target.segment<3>(kRpy) << 0.0, 0.0, yaw_rad + t_s * command.yaw_rate_rad_s;
    target.segment<3>(kPos) << now.p_world_m.x() + t_s * v_world_mps.x(),
        now.p_world_m.y() + t_s * v_world_mps.y(), command.height_m;
    target.segment<3>(kOmega) << 0.0, 0.0, command.yaw_rate_rad_s;
    target.segment<3>(kVel) = v_world_mps;
  }
}

ConvexMpc::ConvexMpc(const MpcConfig& config)
    : config_(validated(config)),
      inertia_body_inv_(config.inertia_body_kgm2.inverse()),
      qp_(kForces * config.horizon, kRowsPerFoot * kLegCount * config.horizon,
          QpSettings{.max_iterations = config.qp_max_iterations}) {
  const int n = config_.horizon;
  weights_.head<12>() = Eigen::Map<const MpcStateVector>(config_.state_weights.data());
  weights_[kGravity] = 0.0;
  grad_full_.resize(n);
  l_error_.resize(n);
  block_step_.resize(kLegCount * n);
  block_leg_.resize(kLegCount * n);
  h_.resize(kForces * n, kForces * n);
  g_.resize(kForces * n);
  a_.resize(kRowsPerFoot * kLegCount * n, kForces * n);
  lb_.resize(kRowsPerFoot * kLegCount * n);
  ub_.resize(kRowsPerFoot * kLegCount * n);
  previous_contact_.resize(n);
  previous_active_.resize(kForces * n);
  guess_.resize(kForces * n);
}

bool ConvexMpc::input_ok(const MpcInput& input) const {
  const auto horizon = static_cast<size_t>(config_.horizon);
  if (input.reference.size() != horizon || input.contact.size() != horizon) return false;
  const MpcState& s = input.state;
  if (!s.rpy_rad.allFinite() || !s.p_world_m.allFinite() || !s.omega_world_rad_s.allFinite() ||
      !s.v_world_mps.allFinite()) {
    return false;
  }
  for (const auto& r : input.r_feet_world_m) {
    if (!r.allFinite()) return false;
  }
  for (const auto& target : input.reference) {
    if (!target.allFinite()) return false;
  }
  return true;
}

void ConvexMpc::build_dynamics(const MpcInput& input) {
  const double dt = config_.dt_s;
  const Eigen::Matrix3d r_yaw = yaw_rotation(input.state.rpy_rad.z());
  const Eigen::Matrix3d inertia_world_inv = r_yaw * inertia_body_inv_ * r_yaw.transpose();

  StateMatrix a_c = StateMatrix::Zero();
  a_c.block<3, 3>(kRpy, kOmega) = r_yaw.transpose();
  a_c.block<3, 3>(kPos, kVel).setIdentity();
  a_c(kVel + 2, kGravity) = 1.0;

  InputMatrix b_c = InputMatrix::Zero();
  for (int leg = 0; leg < kLegCount; ++leg) {
    b_c.block<3, 3>(kOmega, 3 * leg) = inertia_world_inv * skew(input.r_feet_world_m[leg]);
    b_c.block<3, 3>(kVel, 3 * leg) = Eigen::Matrix3d::Identity() / config_.mass_kg;
  }

  // exact because a_c^3 = 0 and a_c^2 b_c = 0 (see the header)
  a_d_ = StateMatrix::Identity() + dt * a_c + (0.5 * dt * dt) * (a_c * a_c);
  v_.noalias() = (dt * dt) * (a_c * b_c);
  u_ = dt * b_c + 0.5 * v_;
}

void ConvexMpc::build_condensed(const MpcInput& input) {
  const int n = config_.horizon;
  // the three Gram blocks every Hessian block is made of
  const InputMatrix l_u = weights_.asDiagonal() * u_;
  const InputMatrix l_v = weights_.asDiagonal() * v_;
  uu_.noalias() = u_.transpose() * l_u;
  uv_.noalias() = u_.transpose() * l_v;
  vv_.noalias() = v_.transpose() * l_v;

  // weighted free-response error L (A_d^{k+1} x_0 - x_ref,k)
  StateVector x;
  x << input.state.rpy_rad, input.state.p_world_m, input.state.omega_world_rad_s,
      input.state.v_world_mps, -config_.gravity_mps2;
  for (int k = 0; k < n; ++k) {
    x = a_d_ * x;
    StateVector error = x;
    error.head<12>() -= input.reference[k];
    l_error_[k] = weights_.cwiseProduct(error);
  }
  // gradient for all 12 forces of step j: 2 sum_{k>=j} (U + (k-j) V)' L e_k, by suffix sums
  StateVector sum = StateVector::Zero();
  StateVector step_weighted_sum = StateVector::Zero();
  for (int j = n - 1; j >= 0; --j) {
    sum += l_error_[j];
    step_weighted_sum += j * l_error_[j];
    const StateVector lag_weighted_sum = step_weighted_sum - j * sum;
    grad_full_[j].noalias() = 2.0 * (u_.transpose() * sum + v_.transpose() * lag_weighted_sum);
  }

  // decision blocks: the stance legs of each step, in step then leg order
  blocks_ = 0;
  for (int k = 0; k < n; ++k) {
    for (int leg = 0; leg < kLegCount; ++leg) {
      if (!input.contact[k][leg]) continue;
      block_step_[blocks_] = k;
      block_leg_[blocks_] = leg;
      ++blocks_;
    }
  }
  // block (j1 <= j2) of B_qp' L B_qp: sum_{s=0..M} (U + (s+d) V)' L (U + s V) with d = j2 - j1,
  // M = N-1-j2, = (M+1) U'LU + S1 U'LV + (S1 + (M+1) d) V'LU + (S2 + d S1) V'LV
  const double diagonal = 2.0 * config_.force_weight;
  for (int b1 = 0; b1 < blocks_; ++b1) {
    const int step1 = block_step_[b1];
    const int row = 3 * block_leg_[b1];
    g_.segment<3>(3 * b1) = grad_full_[step1].segment<3>(row);
    for (int b2 = b1; b2 < blocks_; ++b2) {
      const int col = 3 * block_leg_[b2];
      const double d = block_step_[b2] - step1;
      const double last = n - 1 - block_step_[b2];
      const double count = last + 1.0;
      const double s1 = last * (last + 1.0) / 2.0;
      const double s2 = last * (last + 1.0) * (2.0 * last + 1.0) / 6.0;
      const Eigen::Matrix3d block =
          2.0 * (count * uu_.block<3, 3>(row, col) + s1 * uv_.block<3, 3>(row, col) +
                 (s1 + count * d) * uv_.block<3, 3>(col, row).transpose() +
                 (s2 + d * s1) * vv_.block<3, 3>(row, col));
      h_.block<3, 3>(3 * b1, 3 * b2) = block;
      h_.block<3, 3>(3 * b2, 3 * b1) = block.transpose();
    }
    h_.block<3, 3>(3 * b1, 3 * b1).diagonal().array() += diagonal;
  }
}

// the rows depend only on the number of stance blocks
void ConvexMpc::build_constraints(int blocks) {
  if (blocks == constraint_blocks_) return;
  const int rows = kRowsPerFoot * blocks;
  a_.topLeftCorner(rows, 3 * blocks).setZero();
  const double mu = config_.mu;
  for (int b = 0; b < blocks; ++b) {
    const int row = kRowsPerFoot * b;
    const int fx = 3 * b;
    const int fy = fx + 1;
    const int fz = fx + 2;
    // f_x - mu f_z <= 0, f_x + mu f_z >= 0, the same for f_y, then the f_z bounds
    a_(row, fx) = 1.0;
    a_(row, fz) = -mu;
    a_(row + 1, fx) = 1.0;
    a_(row + 1, fz) = mu;
    a_(row + 2, fy) = 1.0;
    a_(row + 2, fz) = -mu;
    a_(row + 3, fy) = 1.0;
    a_(row + 3, fz) = mu;
    a_(row + 4, fz) = 1.0;
    lb_.segment<5>(row) << -kInf, 0.0, -kInf, 0.0, config_.f_min_n;
    ub_.segment<5>(row) << 0.0, kInf, 0.0, kInf, config_.f_max_n;
  }
  constraint_blocks_ = blocks;
}

// the previous active set when the schedule is unchanged, shifted by one step's rows when the
// schedule moved on by one step: its size (which may be 0); -1 (cold) otherwise
int ConvexMpc::warm_start_guess(const MpcInput& input) {
  if (!has_previous_qp_) return -1;
  int shift_rows = -1;
  if (std::equal(input.contact.begin(), input.contact.end(), previous_contact_.begin())) {
    shift_rows = 0;
  } else if (std::equal(input.contact.begin(), input.contact.end() - 1,
                        previous_contact_.begin() + 1)) {
    const auto& first = previous_contact_[0];
    shift_rows = kRowsPerFoot * static_cast<int>(std::count(first.begin(), first.end(), true));
  }
  if (shift_rows < 0) return -1;
  int size = 0;
  for (int k = 0; k < previous_active_size_; ++k) {
    QpActiveConstraint c = previous_active_[k];
    c.row -= shift_rows;
    if (c.row >= 0) guess_[size++] = c;
  }
  return size;
}

void ConvexMpc::remember(const MpcInput& input, const MpcOutput& output) {
  std::copy(input.contact.begin(), input.contact.end(), previous_contact_.begin());
  const auto active = qp_.active_set();
  previous_active_size_ = static_cast<int>(active.size());
  std::copy(active.begin(), active.end(), previous_active_.begin());
  has_previous_qp_ = true;
  previous_f_world_n_ = output.f_world_n;
  has_previous_f_ = true;
}

std::array<Eigen::Vector3d, kLegCount> ConvexMpc::fallback(
    const std::array<bool, kLegCount>& stance) const {
  std::array<Eigen::Vector3d, kLegCount> f = zero_leg_vectors();
  const int stance_legs = static_cast<int>(std::count(stance.begin(), stance.end(), true));
  if (stance_legs == 0) return f;
  const double weight_n = config_.mass_kg * config_.gravity_mps2;

  bool reuse = has_previous_f_;
  double previous_z_n = 0.0;
  for (int leg = 0; leg < kLegCount && reuse; ++leg) {
    if (!stance[leg]) continue;
    reuse = previous_f_world_n_[leg].z() > kMinSupportShare * weight_n;
    previous_z_n += previous_f_world_n_[leg].z();
  }
  for (int leg = 0; leg < kLegCount; ++leg) {
    if (!stance[leg]) continue;
    f[leg] = reuse ? Eigen::Vector3d(previous_f_world_n_[leg] * (weight_n / previous_z_n))
                   : Eigen::Vector3d(0.0, 0.0, weight_n / stance_legs);
    // scaling the whole force keeps it inside the friction pyramid
    if (f[leg].z() > config_.f_max_n) f[leg] *= config_.f_max_n / f[leg].z();
  }
  return f;
}

MpcOutput ConvexMpc::fail(MpcOutput output, MpcStatus status,
                          const std::array<bool, kLegCount>& stance) {
  output.status = status;
  output.f_world_n = fallback(stance);
  has_previous_qp_ = false;
  ++failures_;
  return output;
}

MpcOutput ConvexMpc::solve(const MpcInput& input) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  MpcOutput output;
  if (!input_ok(input)) {
    // without a usable schedule, assume all feet are down
    std::array<bool, kLegCount> stance;
    stance.fill(true);
    if (input.contact.size() == static_cast<size_t>(config_.horizon)) stance = input.contact[0];
    output.build_us = elapsed_us(start, Clock::now());
    return fail(output, MpcStatus::kInvalidInput, stance);
  }

  build_dynamics(input);
  build_condensed(input);
  build_constraints(blocks_);
  const int variables = 3 * blocks_;
  const int rows = kRowsPerFoot * blocks_;
  output.qp_variables = variables;
  output.qp_constraints = rows;
  if (blocks_ == 0) {  // all feet in the air over the whole horizon
    output.status = MpcStatus::kOptimal;
    output.qp_status = QpStatus::kOptimal;
    output.build_us = elapsed_us(start, Clock::now());
    return output;
  }
  const int guess_size = warm_start_guess(input);
  output.warm_started = guess_size >= 0;
  const auto built = Clock::now();
  output.build_us = elapsed_us(start, built);

  const QpProblem problem{h_.topLeftCorner(variables, variables), g_.head(variables),
                          a_.topLeftCorner(rows, variables), lb_.head(rows), ub_.head(rows)};
  const QpResult& result = qp_.solve(
      problem, std::span<const QpActiveConstraint>(guess_.data(), std::max(guess_size, 0)));
  output.solve_us = elapsed_us(built, Clock::now());
  output.qp_status = result.status;
  output.qp_iterations = result.iterations;
  if (result.status != QpStatus::kOptimal || !result.x.allFinite()) {
    return fail(output, MpcStatus::kSolverFailed, input.contact[0]);
  }
  for (int b = 0; b < blocks_ && block_step_[b] == 0; ++b) {
    output.f_world_n[block_leg_[b]] = result.x.segment<3>(3 * b);
  }
  output.status = MpcStatus::kOptimal;
  remember(input, output);
  return output;
}

}  // namespace quadnav::controller

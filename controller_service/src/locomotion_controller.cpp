#include "quadnav/controller/locomotion_controller.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

namespace quadnav::controller {
namespace {

// the swinging pair switches to stance only near touchdown, so no foot is dropped mid-air
constexpr double kStandSwitchProgress = 0.95;
// contact trust ramps up and down over this fraction of stance at either end
constexpr double kTrustRamp = 0.2;
constexpr double kStillCommand = 1e-3;

double yaw_of(const Eigen::Matrix3d& r) { return std::atan2(r(1, 0), r(0, 0)); }

Eigen::Vector3d rpy_of(const Eigen::Matrix3d& r) {
  return {std::atan2(r(2, 1), r(2, 2)), -std::asin(std::clamp(r(2, 0), -1.0, 1.0)), yaw_of(r)};
}

}  // namespace

JointGains JointGains::named(const std::string& name) {
  if (name == "sim") return {"sim", 3.0, 1.0};
  if (name == "real") return {"real", 10.0, 0.2};
  if (name == "none") return {"none", 0.0, 0.0};
  throw std::invalid_argument("joint gain profile '" + name + "' is not one of: sim, real, none");
}

LocomotionController::LocomotionController(const ControllerConfig& config)
    : config_(config),
      gait_(config.gait == "stand" ? GaitPattern::stand() : config.trot),
      smoother_(config.smoother),
      offsets_(config.foothold),
      mpc_(config.mpc) {
  if (config.gait != "trot" && config.gait != "stand") {
    throw std::invalid_argument("gait '" + config.gait + "' is not one of: trot, stand");
  }
  standing_ = config.gait == "stand";
}

bool LocomotionController::set_com_command(const ComVelocity& command, double now_s) {
  return smoother_.command(command, now_s);
}

int LocomotionController::set_foothold_offsets(
    const std::array<Eigen::Vector3d, kLegs>& offsets_m) {
  const int n = offsets_.set(offsets_m);
  clamped_offsets_ += static_cast<uint64_t>(n);
  return n;
}

void LocomotionController::run_mpc(const ControllerInput& in, const Eigen::Matrix3d& r) {
  const auto t0 = std::chrono::steady_clock::now();
  const ComVelocity& cmd = smoother_.output();
  const MpcConfig& m = config_.mpc;
  MpcInput mi;
  mi.state.rpy_rad = rpy_of(r);
  mi.state.p_world_m = in.state.p_world_m;
  mi.state.omega_world_rad_s = r * in.state.omega_body_rad_s;
  mi.state.v_world_mps = in.state.v_world_mps;
  mi.contact = gait_.contact_schedule(m.horizon, m.dt_s);
  for (int leg = 0; leg < kLegs; ++leg) {
    mi.r_feet_world_m[leg] = r * foot_position_body(config_.geometry, leg, in.q_rad[leg]);
  }
  set_velocity_reference(
      m, {cmd.v_forward_mps, cmd.v_lateral_mps, cmd.yaw_rate_rad_s, config_.body_height_m}, mi);
  const MpcOutput out = mpc_.solve(mi);
  if (out.status != MpcStatus::kOptimal) ++mpc_failures_;
  forces_world_n_ = out.f_world_n;
  last_mpc_us_ =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
}

ControllerOutput LocomotionController::update(const ControllerInput& in) {
  const double dt = config_.dt_s;
  const Eigen::Matrix3d r = in.state.orientation.normalized().toRotationMatrix();
  const double yaw = yaw_of(r);
  const ComVelocity& cmd = smoother_.step(in.time_s, dt);

  // stand once told nothing for the deadline and slowed to a halt; trot again on a command
  const bool still = std::abs(cmd.v_forward_mps) < kStillCommand &&
                     std::abs(cmd.v_lateral_mps) < kStillCommand &&
                     std::abs(cmd.yaw_rate_rad_s) < kStillCommand;
  const bool want_stand = config_.gait == "stand" || (smoother_.timed_out(in.time_s) && still);
  if (want_stand && !standing_) {
    const auto phases = gait_.phases();
    const bool near_touchdown = std::all_of(phases.begin(), phases.end(), [](const LegPhase& p) {
      return p.stance || p.progress >= kStandSwitchProgress;
    });
    if (near_touchdown) {
      gait_.set_pattern(GaitPattern::stand());
      standing_ = true;
    }
  } else if (!want_stand && standing_) {
    gait_.set_pattern(config_.trot);
    gait_.reset();
    standing_ = false;
  }

  if (tick_ % static_cast<uint64_t>(config_.mpc_every_ticks) == 0) run_mpc(in, r);
  const auto phases = gait_.phases();
  const Eigen::Vector3d v_des_world(
      std::cos(yaw) * cmd.v_forward_mps - std::sin(yaw) * cmd.v_lateral_mps,
      std::sin(yaw) * cmd.v_forward_mps + std::cos(yaw) * cmd.v_lateral_mps, 0.0);
  const Eigen::Vector3d omega_body = in.state.omega_body_rad_s;

  ControllerOutput out;
  for (int leg = 0; leg < kLegs; ++leg) {
    const Eigen::Vector3d& q = in.q_rad[leg];
    const Eigen::Vector3d p_foot = foot_position_body(config_.geometry, leg, q);
    const Eigen::Matrix3d j = foot_jacobian_body(config_.geometry, leg, q);
    const Eigen::Vector3d v_foot = j * in.dq_rad_s[leg];
    Eigen::Vector3d f_body = Eigen::Vector3d::Zero();
    Eigen::Vector3d q_des = q;
    Eigen::Vector3d dq_des = Eigen::Vector3d::Zero();
    const LegPhase& ph = phases[leg];
    if (ph.stance) {
      f_body = -r.transpose() * forces_world_n_[leg] - config_.stance_kd_n_s_m.cwiseProduct(v_foot);
    } else {
      SwingTrajectory& s = swings_[leg];
      if (was_stance_[leg]) {
        s.start_m = in.state.p_world_m + r * p_foot;
        s.height_m = config_.swing_height_m;
        s.duration_s = gait_.swing_duration_s();
        swing_offsets_[leg] = offsets_.at(leg);
      }
      const Eigen::Vector3d& offset =
          config_.foothold.latch_at_lift_off ? swing_offsets_[leg] : offsets_.at(leg);
      footholds_[leg] = plan_foothold(config_.foothold, config_.geometry, leg, in.state.p_world_m,
                                      yaw, in.state.v_world_mps, v_des_world, cmd.yaw_rate_rad_s,
                                      ph.remaining_s, gait_.stance_duration_s(), offset);
      s.end_m = footholds_[leg] + Eigen::Vector3d(0, 0, config_.geometry.foot_radius_m);
      Eigen::Vector3d p_w, v_w;
      s.evaluate(ph.progress, &p_w, &v_w);
      const Eigen::Vector3d p_des = r.transpose() * (p_w - in.state.p_world_m);
      const Eigen::Vector3d v_des =
          r.transpose() * (v_w - in.state.v_world_mps) - omega_body.cross(p_foot);
      f_body = config_.swing_kp_n_m.cwiseProduct(p_des - p_foot) +
               config_.swing_kd_n_s_m.cwiseProduct(v_des - v_foot);
      if (const auto ik = inverse_kinematics(config_.geometry, leg, p_des)) q_des = *ik;
      const Eigen::FullPivLU<Eigen::Matrix3d> lu(j);
      if (lu.isInvertible()) dq_des = lu.solve(v_des);
    }
    was_stance_[leg] = ph.stance;
    const Eigen::Vector3d tau = j.transpose() * f_body;
    for (int i = 0; i < 3; ++i) {
      const int k = 3 * leg + i;
      out.tau_ff_nm[k] = tau[i];
      out.q_des_rad[k] = q_des[i];
      out.dq_des_rad_s[k] = dq_des[i];
      out.kp_nm_rad[k] = config_.gains.kp_nm_rad;
      out.kd_nm_s_rad[k] = config_.gains.kd_nm_s_rad;
    }
  }
  gait_.advance(dt);
  ++tick_;
  finish(out);
  return out;
}

ControllerOutput LocomotionController::damping(const ControllerInput& in) const {
  ControllerOutput out;
  for (int leg = 0; leg < kLegs; ++leg) {
    for (int i = 0; i < 3; ++i) {
      const int k = 3 * leg + i;
      out.q_des_rad[k] = std::isfinite(in.q_rad[leg][i]) ? in.q_rad[leg][i] : 0.0;
      out.kd_nm_s_rad[k] = config_.damping_kd_nm_s_rad;
    }
  }
  return out;
}

void LocomotionController::finish(ControllerOutput& out) {
  for (int k = 0; k < 12; ++k) {
    const double limit = config_.torque_limit_nm[k % 3];
    double* values[] = {&out.tau_ff_nm[k], &out.q_des_rad[k], &out.dq_des_rad_s[k],
                        &out.kp_nm_rad[k], &out.kd_nm_s_rad[k]};
    for (double* v : values) {
      if (!std::isfinite(*v)) {
        *v = 0.0;
        ++non_finite_;
      }
    }
    out.tau_ff_nm[k] = std::clamp(out.tau_ff_nm[k], -limit, limit);
    const double speed = config_.joint_speed_limit_rad_s[k % 3];
    if (std::abs(out.dq_des_rad_s[k]) > speed) {
      out.dq_des_rad_s[k] = std::clamp(out.dq_des_rad_s[k], -speed, speed);
      ++clamped_speeds_;
    }
  }
}

EstimatorInput LocomotionController::estimator_input(const ControllerInput& in,
                                                     const Eigen::Quaterniond& orientation,
                                                     const Eigen::Vector3d& accel_body_mps2,
                                                     const Eigen::Vector3d& gyro_body_rad_s) const {
  EstimatorInput e;
  e.orientation = orientation;
  e.accel_body_mps2 = accel_body_mps2;
  e.gyro_body_rad_s = gyro_body_rad_s;
  const auto phases = gait_.phases();
  for (int leg = 0; leg < kLegs; ++leg) {
    e.p_foot_body_m[leg] = foot_position_body(config_.geometry, leg, in.q_rad[leg]);
    e.v_foot_body_mps[leg] =
        foot_jacobian_body(config_.geometry, leg, in.q_rad[leg]) * in.dq_rad_s[leg];
    const LegPhase& p = phases[leg];
    e.contact_trust[leg] =
        p.stance ? std::clamp(std::min(p.progress, 1.0 - p.progress) / kTrustRamp, 0.0, 1.0) : 0.0;
    if (standing_) e.contact_trust[leg] = 1.0;
  }
  return e;
}

}  // namespace quadnav::controller

#pragma once
// The 500 Hz locomotion controller: gait, footholds with adaptation (eq. 4), swing, convex MPC
// stance forces and foot-space leg control, as one pure computation free of DDS and threads.

#include <Eigen/Geometry>

#include <array>
#include <cstdint>
#include <string>

#include "quadnav/controller/convex_mpc.hpp"
#include "quadnav/controller/foothold.hpp"
#include "quadnav/controller/gait.hpp"
#include "quadnav/controller/leg_kinematics.hpp"
#include "quadnav/controller/state_estimator.hpp"
#include "quadnav/controller/velocity_smoother.hpp"

namespace quadnav::controller {

/// Joint PD gains sent with every command, as named profiles.
struct JointGains {
  std::string name = "sim";
  double kp_nm_rad = 3.0;  ///< the paper's sim [kp, kd] = [3, 1]
  double kd_nm_s_rad = 1.0;
  static JointGains named(const std::string& name);  ///< sim, real ([10, 0.2]) or none
};

struct ControllerConfig {
  double dt_s = 0.002;
  int mpc_every_ticks = 13;  ///< MPC at ~38 Hz with 2 ms ticks and its 26 ms steps
  MpcConfig mpc;
  GaitPattern trot = GaitPattern::trot();
  std::string gait = "trot";  ///< trot | stand: the gait while commanded to move
  double body_height_m = 0.29;
  double swing_height_m = 0.06;
  Eigen::Vector3d swing_kp_n_m{700, 700, 150};
  Eigen::Vector3d swing_kd_n_s_m{10, 10, 10};
  Eigen::Vector3d stance_kd_n_s_m{0, 0, 0};
  JointGains gains;
  FootholdConfig foothold;
  SmootherConfig smoother;
  LegGeometry geometry;
  std::array<double, 3> torque_limit_nm{17.0, 17.0, 26.0};  ///< abad, hip, knee
  /// the joints' speed limits (the URDF's 40 / 40 / 26 rad/s): a swing leg's target joint speed
  /// J^-1 v_des grows without bound as the leg nears full stretch, and is clamped to these
  std::array<double, 3> joint_speed_limit_rad_s{40.0, 40.0, 26.0};
  double damping_kd_nm_s_rad = 1.0;  ///< damping mode: joints only damped
};

/// What the controller reads each tick.
struct ControllerInput {
  double time_s = 0.0;
  std::array<Eigen::Vector3d, kLegs> q_rad = zero_leg_vectors();
  std::array<Eigen::Vector3d, kLegs> dq_rad_s = zero_leg_vectors();
  EstimatorOutput state;  ///< trunk pose and velocity (from the estimator or ground truth)
};

/// What it sends each tick (joint order: FR, FL, HR, HL x abad, hip, knee).
struct ControllerOutput {
  std::array<double, 12> tau_ff_nm{};
  std::array<double, 12> q_des_rad{};
  std::array<double, 12> dq_des_rad_s{};
  std::array<double, 12> kp_nm_rad{};
  std::array<double, 12> kd_nm_s_rad{};
};

enum class ControlMode { kLocomotion, kDamping };

class LocomotionController final {
 public:
  explicit LocomotionController(const ControllerConfig& config);

  /// A COM command (the navigation policy's); false when non-finite or out of range.
  bool set_com_command(const ComVelocity& command, double now_s);
  /// A_t per leg from cmd/foothold_offset; returns how many values had to be clamped.
  int set_foothold_offsets(const std::array<Eigen::Vector3d, kLegs>& offsets_m);
  /// One control tick.
  ControllerOutput update(const ControllerInput& input);
  /// Damping mode: joints only damped, no feed-forward (stale state, a fault).
  ControllerOutput damping(const ControllerInput& input) const;
  /// The estimator's input for this tick from the joints and the IMU (contact trust from the gait).
  EstimatorInput estimator_input(const ControllerInput& input,
                                 const Eigen::Quaterniond& orientation,
                                 const Eigen::Vector3d& accel_body_mps2,
                                 const Eigen::Vector3d& gyro_body_rad_s) const;

  const GaitScheduler& gait() const { return gait_; }
  const ComVelocity& smoothed_command() const { return smoother_.output(); }
  uint64_t mpc_failures() const { return mpc_failures_; }
  uint64_t rejected_commands() const { return smoother_.rejected(); }
  uint64_t clamped_offsets() const { return clamped_offsets_; }
  uint64_t non_finite_outputs() const { return non_finite_; }
  /// target joint speeds clamped to joint_speed_limit_rad_s so far
  uint64_t clamped_joint_speeds() const { return clamped_speeds_; }
  const std::array<Eigen::Vector3d, kLegs>& planned_footholds() const { return footholds_; }
  double last_mpc_us() const { return last_mpc_us_; }

 private:
  void run_mpc(const ControllerInput& in, const Eigen::Matrix3d& r);
  void finish(ControllerOutput& out);

  ControllerConfig config_;
  GaitScheduler gait_;
  VelocitySmoother smoother_;
  FootholdOffsets offsets_;
  ConvexMpc mpc_;
  std::array<Eigen::Vector3d, kLegs> forces_world_n_ = zero_leg_vectors();
  std::array<Eigen::Vector3d, kLegs> footholds_ = zero_leg_vectors();
  std::array<SwingTrajectory, kLegs> swings_{};
  std::array<Eigen::Vector3d, kLegs> swing_offsets_ = zero_leg_vectors();  ///< latched at lift-off
  std::array<bool, kLegs> was_stance_{true, true, true, true};
  uint64_t tick_ = 0;
  uint64_t mpc_failures_ = 0;
  uint64_t clamped_offsets_ = 0;
  uint64_t non_finite_ = 0;
  uint64_t clamped_speeds_ = 0;
  double last_mpc_us_ = 0.0;
  bool standing_ = false;
};

}  // namespace quadnav::controller

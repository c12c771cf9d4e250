#pragma once
// Where each swinging foot lands (a Raibert foothold plus the paper's adaptation, eq. 4), and
// the swing trajectory that takes it there.

#include <Eigen/Geometry>

#include <array>

#include "quadnav/controller/leg_kinematics.hpp"

namespace quadnav::controller {

struct FootholdConfig {
  double max_offset_xy_m = 0.1;  ///< |A_t| limits of the paper
  double max_offset_z_m = 0.03;
  double raibert_gain_s = 0.03;    ///< feedback on the velocity error, k (v - v_des)
  bool hind_imitate_front = true;  ///< hind feet copy the front feet's offsets, as the paper does
  double max_step_m = 0.25;        ///< the nominal step is clamped to this from the hip
  /// Each swing keeps the offset in force at its lift-off, as the foothold trainer decides
  /// once per step; false: every swing tick replans with the newest offset.
  bool latch_at_lift_off = false;
};

/// The adaptation offsets A_t per leg (body-yaw frame), clamped and mirrored as configured.
class FootholdOffsets final {
 public:
  explicit FootholdOffsets(const FootholdConfig& config) : config_(config) {}
  /// Stores the offsets from cmd/foothold_offset (FR, FL, HR, HL); returns how many values
  /// were clamped.
  int set(const std::array<Eigen::Vector3d, kLegs>& offsets_m);
  void clear() { offsets_.fill(Eigen::Vector3d::Zero()); }
  const Eigen::Vector3d& at(int leg) const { return offsets_[leg]; }

 private:
  FootholdConfig config_;
  std::array<Eigen::Vector3d, kLegs> offsets_ = zero_leg_vectors();
};

/// Eq. 4 of the paper: x_f = x_pre + v dt + R_z(psi) (A_t + d_l).
/// x_pre: the hip's position at touchdown (hip now, moved by the body velocity over the time
/// left in swing); v dt: half the stance duration at the body velocity (the Raibert symmetric
/// step) plus k (v - v_des); d_l: the leg's nominal lateral offset (the hip offset); A_t: the
/// adaptation. The result is on the ground (z = A_t z).
Eigen::Vector3d plan_foothold(const FootholdConfig& config, const LegGeometry& geometry, int leg,
                              const Eigen::Vector3d& p_body_world_m, double yaw_rad,
                              const Eigen::Vector3d& v_world_mps,
                              const Eigen::Vector3d& v_des_world_mps, double yaw_rate_rad_s,
                              double swing_remaining_s, double stance_duration_s,
                              const Eigen::Vector3d& offset_m);

/// A foot's swing from lift-off to touchdown: smooth in x and y, up to `height_m` and down in z,
/// zero velocity at both ends.
struct SwingTrajectory {
  Eigen::Vector3d start_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d end_m = Eigen::Vector3d::Zero();
  double height_m = 0.06;
  double duration_s = 0.13;

  /// Position and velocity at progress s in [0, 1].
  void evaluate(double s, Eigen::Vector3d* p_m, Eigen::Vector3d* v_mps) const;
};

}  // namespace quadnav::controller

#include "quadnav/controller/foothold.hpp"

#include <algorithm>
#include <cmath>

namespace quadnav::controller {

int FootholdOffsets::set(const std::array<Eigen::Vector3d, kLegs>& offsets_m) {
  int clamped = 0;
  const auto clamp = [&](double v, double limit) {
    if (!std::isfinite(v)) {
      ++clamped;
      return 0.0;
    }
    if (std::abs(v) > limit) ++clamped;
    return std::clamp(v, -limit, limit);
  };
  LegVectors limited = zero_leg_vectors();
  const int used = config_.hind_imitate_front ? 2 : kLegs;  // the hind offsets are ignored then
  for (int leg = 0; leg < used; ++leg) {
    const Eigen::Vector3d& o = offsets_m[leg];
    limited[leg] = Eigen::Vector3d(clamp(o.x(), config_.max_offset_xy_m),
                                   clamp(o.y(), config_.max_offset_xy_m),
                                   clamp(o.z(), config_.max_offset_z_m));
  }
  for (int leg = 0; leg < kLegs; ++leg) offsets_[leg] = limited[leg < used ? leg : leg - 2];
  return clamped;
}

Eigen::Vector3d plan_foothold(const FootholdConfig& config, const LegGeometry& geometry, int leg,
                              const Eigen::Vector3d& p_body_world_m, double yaw_rad,
                              const Eigen::Vector3d& v_world_mps,
                              const Eigen::Vector3d& v_des_world_mps, double yaw_rate_rad_s,
                              double swing_remaining_s, double stance_duration_s,
                              const Eigen::Vector3d& offset_m) {
  const Eigen::Matrix2d rz = Eigen::Rotation2Dd(yaw_rad).toRotationMatrix();
  // the hip at touchdown: the body moves on and turns at the yaw rate in the meantime
  const Eigen::Vector3d hip = geometry.hip_body_m(leg);
  const double yaw_td = yaw_rad + yaw_rate_rad_s * swing_remaining_s;
  const Eigen::Matrix2d rz_td = Eigen::Rotation2Dd(yaw_td).toRotationMatrix();
  const Eigen::Vector2d x_pre =
      p_body_world_m.head<2>() + v_world_mps.head<2>() * swing_remaining_s +
      rz_td * Eigen::Vector2d(hip.x(), geometry.side(leg) * geometry.abad_y_m);
  // v dt: the symmetric Raibert step and the velocity feedback
  Eigen::Vector2d step =
      v_world_mps.head<2>() * (0.5 * stance_duration_s) +
      config.raibert_gain_s * (v_world_mps.head<2>() - v_des_world_mps.head<2>());
  if (step.norm() > config.max_step_m) step *= config.max_step_m / step.norm();
  // d_l: the leg's lateral offset beyond the abad pivot; A_t: the adaptation
  const Eigen::Vector2d d_l(0.0, geometry.side(leg) * geometry.hip_offset_m);
  const Eigen::Vector2d xy = x_pre + step + rz * (offset_m.head<2>() + d_l);
  return {xy.x(), xy.y(), offset_m.z()};
}

void SwingTrajectory::evaluate(double s, Eigen::Vector3d* p_m, Eigen::Vector3d* v_mps) const {
  s = std::clamp(s, 0.0, 1.0);
  const double t = duration_s > 0.0 ? duration_s : 1e-3;
  // cubic with zero end velocities in x and y
  const double b = 3 * s * s - 2 * s * s * s;
  const double db = (6 * s - 6 * s * s) / t;
  Eigen::Vector3d p = start_m + (end_m - start_m) * b;
  Eigen::Vector3d v = (end_m - start_m) * db;
  // z: up to the apex in the first half, down in the second, each a cubic
  const double apex = std::max(start_m.z(), end_m.z()) + height_m;
  if (s < 0.5) {
    const double u = 2 * s;
    p.z() = start_m.z() + (apex - start_m.z()) * (3 * u * u - 2 * u * u * u);
    v.z() = (apex - start_m.z()) * (6 * u - 6 * u * u) * 2 / t;
  } else {
    const double u = 2 * s - 1;
    p.z() = apex + (end_m.z() - apex) * (3 * u * u - 2 * u * u * u);
    v.z() = (end_m.z() - apex) * (6 * u - 6 * u * u) * 2 / t;
  }
  if (p_m != nullptr) *p_m = p;
  if (v_mps != nullptr) *v_mps = v;
}

}  // namespace quadnav::controller

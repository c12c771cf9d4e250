#include "quadnav/controller/leg_kinematics.hpp"

#include <cmath>

namespace quadnav::controller {

Eigen::Vector3d LegGeometry::abad_pivot_body_m(int leg) const {
  return {front(leg) * abad_x_m, side(leg) * abad_y_m, 0.0};
}

Eigen::Vector3d LegGeometry::hip_body_m(int leg) const {
  return abad_pivot_body_m(leg) + Eigen::Vector3d(0.0, side(leg) * hip_offset_m, 0.0);
}

namespace {

// the leg in the abad frame, before the abad rotation
Eigen::Vector3d leg_vector(const LegGeometry& g, int leg, double q1, double q2) {
  return {-g.thigh_m * std::sin(q1) - g.shank_m * std::sin(q1 + q2), g.side(leg) * g.hip_offset_m,
          -g.thigh_m * std::cos(q1) - g.shank_m * std::cos(q1 + q2)};
}

Eigen::Vector3d rotate_x(double a, const Eigen::Vector3d& v) {
  const double c = std::cos(a), s = std::sin(a);
  return {v.x(), c * v.y() - s * v.z(), s * v.y() + c * v.z()};
}

}  // namespace

Eigen::Vector3d foot_position_body(const LegGeometry& g, int leg, const Eigen::Vector3d& q) {
  return g.abad_pivot_body_m(leg) + rotate_x(q[0], leg_vector(g, leg, q[1], q[2]));
}

Eigen::Matrix3d foot_jacobian_body(const LegGeometry& g, int leg, const Eigen::Vector3d& q) {
  const Eigen::Vector3d v = leg_vector(g, leg, q[1], q[2]);
  const double c0 = std::cos(q[0]), s0 = std::sin(q[0]);
  const double c1 = std::cos(q[1]), s1 = std::sin(q[1]);
  const double c12 = std::cos(q[1] + q[2]), s12 = std::sin(q[1] + q[2]);
  const Eigen::Vector3d dv1(-g.thigh_m * c1 - g.shank_m * c12, 0.0,
                            g.thigh_m * s1 + g.shank_m * s12);
  const Eigen::Vector3d dv2(-g.shank_m * c12, 0.0, g.shank_m * s12);
  Eigen::Matrix3d j;
  j.col(0) = Eigen::Vector3d(0.0, -s0 * v.y() - c0 * v.z(), c0 * v.y() - s0 * v.z());
  j.col(1) = rotate_x(q[0], dv1);
  j.col(2) = rotate_x(q[0], dv2);
  return j;
}

std::optional<Eigen::Vector3d> inverse_kinematics(const LegGeometry& g, int leg,
                                                  const Eigen::Vector3d& p_body_m) {
  const Eigen::Vector3d p = p_body_m - g.abad_pivot_body_m(leg);
  const double s = g.side(leg) * g.hip_offset_m;
  const double r2 = p.y() * p.y() + p.z() * p.z();
  if (r2 < s * s) return std::nullopt;
  const double z_leg = -std::sqrt(r2 - s * s);  // the leg's length below the hip, in the abad frame
  const double q0 = std::atan2(p.z(), p.y()) - std::atan2(z_leg, s);
  const double x = p.x();
  const double d = (x * x + z_leg * z_leg - g.thigh_m * g.thigh_m - g.shank_m * g.shank_m) /
                   (2.0 * g.thigh_m * g.shank_m);
  if (d < -1.0 || d > 1.0) return std::nullopt;
  const double q2 = -std::acos(d);
  const double q1 = std::atan2(-x, -z_leg) -
                    std::atan2(g.shank_m * std::sin(q2), g.thigh_m + g.shank_m * std::cos(q2));
  return Eigen::Vector3d(std::remainder(q0, 2 * M_PI), q1, q2);
}

}  // namespace quadnav::controller

#pragma once
// Kinematics of one mini cheetah leg (abad about x, hip and knee about y): foot position,
// Jacobian and inverse kinematics, in the body frame.

#include <Eigen/Core>

#include <array>
#include <optional>

#include "quadnav/controller/legs.hpp"

namespace quadnav::controller {

/// The geometry of the legs (the quadnav mini cheetah URDF's figures by default).
struct LegGeometry {
  double abad_x_m = 0.19;  ///< abad pivots at (+-abad_x_m, +-abad_y_m, 0)
  double abad_y_m = 0.049;
  double hip_offset_m = 0.062;  ///< abad pivot to hip pivot, along y, outward
  double thigh_m = 0.209;
  double shank_m = 0.195;
  double foot_radius_m = 0.015;

  double side(int leg) const { return (leg == kFL || leg == kHL) ? 1.0 : -1.0; }   ///< +1 left
  double front(int leg) const { return (leg == kFR || leg == kFL) ? 1.0 : -1.0; }  ///< +1 front
  Eigen::Vector3d abad_pivot_body_m(int leg) const;
  /// Where the foot is in the stand pose used as the nominal foothold: under the hip.
  Eigen::Vector3d hip_body_m(int leg) const;
};

/// Foot (sphere centre) position relative to the trunk origin, body frame.
Eigen::Vector3d foot_position_body(const LegGeometry& g, int leg, const Eigen::Vector3d& q_rad);
/// d(foot position) / dq, body frame.
Eigen::Matrix3d foot_jacobian_body(const LegGeometry& g, int leg, const Eigen::Vector3d& q_rad);
/// Joint angles putting the foot at `p_body_m` (knee bent backward, q_knee < 0); empty when the
/// point is out of reach.
std::optional<Eigen::Vector3d> inverse_kinematics(const LegGeometry& g, int leg,
                                                  const Eigen::Vector3d& p_body_m);

}  // namespace quadnav::controller

#pragma once
// The legs of the robot, in the contract's order.

#include <Eigen/Core>

#include <array>

namespace quadnav::controller {

enum Leg : int {
  kFR = 0,
  kFL = 1,
  kHR = 2,
  kHL = 3,
  kFrontRight = kFR,
  kFrontLeft = kFL,
  kHindRight = kHR,
  kHindLeft = kHL,
};
inline constexpr int kLegs = 4;
inline constexpr int kLegCount = kLegs;

/// One 3-vector per leg. Eigen leaves a default-constructed vector uninitialised, even inside a
/// value-initialised std::array, so every such array starts from zero_leg_vectors().
using LegVectors = std::array<Eigen::Vector3d, kLegs>;
inline LegVectors zero_leg_vectors() {
  LegVectors v;
  v.fill(Eigen::Vector3d::Zero());
  return v;
}

}  // namespace quadnav::controller

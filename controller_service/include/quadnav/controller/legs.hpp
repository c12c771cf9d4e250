#pragma once
// The legs of the robot, in the contract's order.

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

}  // namespace quadnav::controller

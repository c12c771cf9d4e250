// NavUnstick: what the navigation policy's actions become once the robot has stalled.

#include <gtest/gtest.h>

#include <limits>
#include <stdexcept>
#include <string>

#include "quadnav/perception/nav_unstick.hpp"

namespace {

using quadnav::perception::NavActionGrid;
using quadnav::perception::NavUnstick;
using quadnav::perception::NavUnstickConfig;
using quadnav::perception::NavUnstickMode;

NavUnstickConfig config(NavUnstickMode mode) {
  NavUnstickConfig c;
  c.mode = mode;
  c.window = 5;
  c.min_progress_m = 0.1;
  c.hold = 3;
  c.back = 4;
  return c;
}

// the default grid: v in {-0.15, 0, 0.1, 0.2, 0.3} x 5 yaw rates; action 22 is 0.3 m/s with
// the middle (zero) yaw rate, 2 is -0.15 m/s straight back
constexpr int kForward = 22;
constexpr int kStraightBack = 2;
constexpr int kTurnLeft = 9;  // 0 m/s, pi/6 rad/s: turning in place

// a forward action (0.3 m/s) with the yaw rate `k` of 5
int forward(int k) { return 20 + k % 5; }

TEST(NavUnstick, OffAndAMovingRobotLeaveThePolicysActions) {
  const NavActionGrid grid;
  ASSERT_DOUBLE_EQ(grid.v_mps(kStraightBack), -0.15);
  ASSERT_DOUBLE_EQ(grid.yaw_rad_s(kStraightBack), 0.0);
  NavUnstick off(config(NavUnstickMode::kOff));
  NavUnstick hold(config(NavUnstickMode::kHold));
  NavUnstick back(config(NavUnstickMode::kBack));
  for (int k = 0; k < 40; ++k) {
    const int a = (k * 7) % grid.size();
    EXPECT_EQ(off.choose({0.0, 0.0}, a, grid), a);  // standing still, but off
    // 3 cm a decision: 0.15 m over the window of 5
    const Eigen::Vector2d xy(0.03 * k, 0.0);
    EXPECT_EQ(hold.choose(xy, a, grid), a) << k;
    EXPECT_EQ(back.choose(xy, a, grid), a) << k;
  }
  EXPECT_EQ(hold.stalls(), 0);
  EXPECT_EQ(back.stalls(), 0);
  EXPECT_EQ(hold.overridden(), 0);
}

TEST(NavUnstick, TurningInPlaceForTheWholeWindowIsAStall) {
  const NavActionGrid grid;
  ASSERT_DOUBLE_EQ(grid.v_mps(kTurnLeft), 0.0);
  NavUnstick u(config(NavUnstickMode::kHold));
  for (int k = 0; k < 5; ++k) EXPECT_EQ(u.choose({1.0, 2.0}, kTurnLeft, grid), kTurnLeft) << k;
  EXPECT_EQ(u.stalls(), 0);
  // a policy turning left and right by turns in front of a wall: the left turn is kept
  EXPECT_EQ(u.choose({1.0, 2.0}, kTurnLeft, grid), kTurnLeft);
  EXPECT_EQ(u.stalls(), 1);
  EXPECT_EQ(u.choose({1.0, 2.0}, kTurnLeft - 4, grid), kTurnLeft);  // 0 m/s, -pi/6 rad/s
}

TEST(NavUnstick, HoldKeepsEachActionOfAStalledRobotForItsDecisions) {
  const NavActionGrid grid;
  NavUnstick u(config(NavUnstickMode::kHold));
  // five decisions fill the window: no judgement yet
  for (int k = 0; k < 5; ++k) EXPECT_EQ(u.choose({1.0, 2.0}, forward(k), grid), forward(k));
  // the sixth position, still within 0.1 m of the first: stalled; its action is held 3
  EXPECT_EQ(u.choose({1.05, 2.0}, 15, grid), 15);  // 0.2 m/s, the yaw rates of the grid
  EXPECT_EQ(u.choose({1.05, 2.0}, 16, grid), 15);
  EXPECT_EQ(u.choose({1.05, 2.0}, 17, grid), 15);
  EXPECT_EQ(u.stalls(), 1);
  EXPECT_EQ(u.overridden(), 2);
  // still stalled: the next pick is held in turn, within the same stall
  EXPECT_EQ(u.choose({1.05, 2.0}, kForward, grid), kForward);
  EXPECT_EQ(u.choose({1.05, 2.0}, 3, grid), kForward);
  EXPECT_EQ(u.choose({1.05, 2.0}, kForward, grid), kForward);  // the policy agreed
  EXPECT_EQ(u.stalls(), 1);
  EXPECT_EQ(u.overridden(), 3);
  // moving again (0.3 m beyond the window's first position): the policy's own actions
  for (int k = 0; k < 6; ++k) {
    EXPECT_EQ(u.choose({1.4 + 0.1 * k, 2.0}, forward(k), grid), forward(k)) << k;
  }
  // a second stall is counted as one
  for (int k = 0; k < 6; ++k) u.choose({5.0, 5.0}, kForward, grid);
  EXPECT_EQ(u.stalls(), 2);
  u.reset();
  EXPECT_EQ(u.stalls(), 0);
  EXPECT_EQ(u.overridden(), 0);
  EXPECT_EQ(u.stalls_total(), 2u);  // kept over episodes
  EXPECT_EQ(u.overridden_total(), 3u);
  // after a reset the window fills again before anything is judged
  for (int k = 0; k < 5; ++k) EXPECT_EQ(u.choose({5.0, 5.0}, forward(k), grid), forward(k));
}

TEST(NavUnstick, BackBacksAStalledRobotStraightThenWaitsAWindowBeforeTheNextStall) {
  const NavActionGrid grid;
  NavUnstick u(config(NavUnstickMode::kBack));
  for (int k = 0; k < 5; ++k) EXPECT_EQ(u.choose({0.0, 0.0}, kForward, grid), kForward);
  for (int k = 0; k < 4; ++k) EXPECT_EQ(u.choose({0.0, 0.0}, kForward, grid), kStraightBack) << k;
  EXPECT_EQ(u.stalls(), 1);
  EXPECT_EQ(u.overridden(), 4);
  // the window starts empty after a back-up: 5 decisions of the policy's, stalled or not
  for (int k = 0; k < 5; ++k) EXPECT_EQ(u.choose({0.0, 0.0}, kForward, grid), kForward) << k;
  EXPECT_EQ(u.choose({0.0, 0.0}, kForward, grid), kStraightBack);
  EXPECT_EQ(u.stalls(), 2);
}

TEST(NavUnstick, AConfigOutOfRangeOrAnUnknownModeIsRefusedByName) {
  auto refused = [](NavUnstickConfig c, const char* field) {
    try {
      NavUnstick u(c);
      ADD_FAILURE() << "accepted a bad " << field;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  NavUnstickConfig c = config(NavUnstickMode::kHold);
  c.window = 1;
  refused(c, "window");
  c = config(NavUnstickMode::kHold);
  c.min_progress_m = 0.0;
  refused(c, "min_progress_m");
  c.min_progress_m = std::numeric_limits<double>::quiet_NaN();
  refused(c, "min_progress_m");
  c = config(NavUnstickMode::kHold);
  c.hold = 0;
  refused(c, "hold");

  c = config(NavUnstickMode::kBack);
  c.back = 0;
  refused(c, "back");
  EXPECT_EQ(quadnav::perception::nav_unstick_mode("hold"), NavUnstickMode::kHold);
  EXPECT_EQ(quadnav::perception::nav_unstick_mode("back"), NavUnstickMode::kBack);
  EXPECT_EQ(quadnav::perception::nav_unstick_mode("off"), NavUnstickMode::kOff);
  try {
    quadnav::perception::nav_unstick_mode("wiggle");
    ADD_FAILURE() << "accepted 'wiggle'";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'wiggle'"), std::string::npos) << e.what();
  }
}

}  // namespace

// Which received cmd/joint drives the next step: lockstep takes the first answer to the tick
// its actuation delay names, realtime the newest of the ticks the episode has reached.

#include "quadnav/sim/joint_commands.hpp"

#include <gtest/gtest.h>

namespace quadnav::sim {
namespace {

// a command told apart by its kp: the tick it answers and which of that tick's answers it was
msg::JointCommand command(uint64_t tick, double kp) {
  msg::JointCommand c{};
  c.tick = tick;
  c.joint_count = msg::kNumJoints;
  for (double& k : c.kp_nm_rad) k = kp;
  return c;
}

double kp_of(const msg::JointCommand* c) { return c == nullptr ? -1.0 : c->kp_nm_rad[0]; }

TEST(JointCommands, LockstepTakesTheAnswerToTheWantedTickAndNothingNewer) {
  const std::deque<msg::JointCommand> received{command(4, 4.0), command(5, 5.0), command(6, 6.0)};
  EXPECT_EQ(kp_of(choose_joint_command(received, StepMode::kLockstep, 5, 6)), 5.0);
  // the wanted tick's answer is not in (the sim waited it out): the newest one before it
  EXPECT_EQ(
      kp_of(choose_joint_command({command(3, 3.0), command(9, 9.0)}, StepMode::kLockstep, 5, 6)),
      3.0);
  // nothing answered yet (the first tick, under a one-tick delay): the hold pose stays
  EXPECT_EQ(choose_joint_command(received, StepMode::kLockstep, std::nullopt, 0), nullptr);
  EXPECT_EQ(choose_joint_command({command(7, 7.0)}, StepMode::kLockstep, 5, 6), nullptr);
}

// The controller damps when no joint state came for stale_state_ms; in lockstep that happens
// while the sim waits on a slow perception answer, and the damping names the last tick
// answered. It comes after the real answer and must not replace it.
TEST(JointCommands, LockstepKeepsTheFirstAnswerToATickOverALaterDamping) {
  const std::deque<msg::JointCommand> received{command(4, 4.0), command(5, 50.0), command(5, 0.0)};
  EXPECT_EQ(kp_of(choose_joint_command(received, StepMode::kLockstep, 5, 6)), 50.0);
}

TEST(JointCommands, RealtimeTakesTheNewestArrivalOfTheHighestTick) {
  EXPECT_EQ(kp_of(choose_joint_command({command(4, 4.0), command(6, 6.0), command(5, 5.0)},
                                       StepMode::kRealtime, std::nullopt, 10)),
            6.0);
  // a controller that stamps every command with tick 0, as on hardware: the newest
  EXPECT_EQ(kp_of(choose_joint_command({command(0, 1.0), command(0, 2.0), command(0, 3.0)},
                                       StepMode::kRealtime, std::nullopt, 10)),
            3.0);
}

// After a reset the ticks restart at 0; an answer to one of the last episode's joint states
// still on its way has a tick this one has not reached, and would win over every new
// command until this episode caught up with it.
TEST(JointCommands, RealtimeIgnoresTicksTheEpisodeHasNotReached) {
  const std::deque<msg::JointCommand> received{command(5000, 0.0), command(1, 1.0),
                                               command(2, 2.0)};
  EXPECT_EQ(kp_of(choose_joint_command(received, StepMode::kRealtime, std::nullopt, 2)), 2.0);
  EXPECT_EQ(choose_joint_command({command(5000, 0.0)}, StepMode::kRealtime, std::nullopt, 0),
            nullptr);
}

}  // namespace
}  // namespace quadnav::sim

#include "quadnav/sim/joint_commands.hpp"

namespace quadnav::sim {

const msg::JointCommand* choose_joint_command(const std::deque<msg::JointCommand>& received,
                                              StepMode mode, std::optional<uint64_t> wanted,
                                              uint64_t world_tick) {
  const bool lockstep = mode == StepMode::kLockstep;
  if (lockstep && !wanted) return nullptr;
  const uint64_t limit = lockstep ? *wanted : world_tick;
  const msg::JointCommand* chosen = nullptr;
  for (const msg::JointCommand& c : received) {
    if (c.tick > limit) continue;
    const bool newer =
        chosen == nullptr || c.tick > chosen->tick || (!lockstep && c.tick == chosen->tick);
    if (newer) chosen = &c;
  }
  return chosen;
}

}  // namespace quadnav::sim

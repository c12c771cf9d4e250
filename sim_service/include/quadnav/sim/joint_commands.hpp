#pragma once
// Which received cmd/joint sample drives the next physics step.

#include <cstdint>
#include <deque>
#include <optional>

#include "quadnav/services/messages.hpp"
#include "quadnav/sim/sim_config.hpp"

namespace quadnav::sim {

/// The command for the step after `world_tick`, out of the last few received, oldest first;
/// nullptr when none applies (the motors keep what they were given).
///
/// Lockstep: the first answer to `wanted` (the tick its actuation delay names), else the first
/// answer to the newest tick before it; none while `wanted` is empty. A second answer to a
/// tick is the controller's stale-state damping, sent while the sim waited on perception
/// longer than the controller's stale_state_ms, and not an answer to the joint state.
///
/// Realtime: the newest arrival of the highest tick not above `world_tick`. A higher tick
/// answers the previous episode's joint states, whose ticks ran on before the reset; on
/// hardware-like controllers that send tick 0 always, the newest arrival wins.
const msg::JointCommand* choose_joint_command(const std::deque<msg::JointCommand>& received,
                                              StepMode mode, std::optional<uint64_t> wanted,
                                              uint64_t world_tick);

}  // namespace quadnav::sim

#pragma once
// sim_service's configuration: the YAML keys, their defaults and their checks.

#include <cstdint>
#include <string>

#include "quadnav/services/config.hpp"
#include "quadnav/sim/sim_world.hpp"

namespace quadnav::sim {

enum class StepMode { kLockstep, kRealtime };

struct SimServiceConfig {
  SimConfig world;
  StepMode mode = StepMode::kRealtime;
  std::string urdf_path;   ///< empty: the packaged mini cheetah
  std::string scene_path;  ///< empty: generate from scene_seed
  uint64_t scene_seed = 1000;
  bool dynamic = false;
  uint64_t episode_seed = 1;
  bool autostart = true;           ///< run the default scene at start-up
  int lockstep_timeout_ms = 1000;  ///< wait for cmd/joint of tick k this long, then step anyway
  /// Actuation delay in ticks: 0 steps tick k with the command answering state k; 1 steps it
  /// with the answer to state k - 1, so the sim steps while the controller computes (a real
  /// robot's one-cycle latency, and nearly twice the lockstep speed).
  int actuation_delay_ticks = 1;
  /// The motor drivers' watchdog: once a controller has commanded the joints, no new joint
  /// command for this long (sim time) switches every joint to pure damping (zero torque and
  /// stiffness, `motor_damping_kd`) until commands come back, as the robot's drivers do when
  /// the Upboard dies; 0: off (the last command stays applied).
  double joint_command_timeout_ms = 100.0;
  double motor_damping_kd = 1.0;  ///< N m s / rad, in the damping of that watchdog
  /// Lockstep with perception: after a front depth frame, sim time does not pass this many ms
  /// until a cmd/com_velocity computed from that frame (its source_frame_id) is in; 0: no wait.
  /// The paper's navigation policy takes 12 ms.
  double nav_latency_ms = 0.0;
  /// The same for foothold gray frames and cmd/foothold_offset (the paper: 8 ms); 0: no wait.
  double foothold_latency_ms = 0.0;
  double clock_rate_hz = 100.0;  ///< sim/clock; JointState carries every tick anyway
  double imu_rate_hz = 500.0;
  double ground_truth_rate_hz = 100.0;
};

/// Reads every sim_service key from `config` (see docs/sim.md for the list).
SimServiceConfig read_sim_config(const services::Config& config);

/// What a sim_service runs, as its Health `role` says: "lockstep nav:12ms foothold:8ms
/// delay:1", "realtime nav:0ms foothold:0ms delay:1", ... (delay: actuation_delay_ticks). An
/// orchestrator attached to running services compares it with what the policy it scores needs.
std::string sim_role(StepMode mode, double nav_latency_ms, double foothold_latency_ms,
                     int actuation_delay_ticks);

/// Finds a file shipped with quadnav (robots/, scenes/): $QUADNAV_DATA_DIR, then
/// <executable dir>/../share/quadnav, then the source tree it was built from. Throws
/// std::runtime_error naming every place tried.
std::string find_data_file(const std::string& relative);

}  // namespace quadnav::sim

#pragma once
// A navigation training environment that drives a sim_service over DDS: the trainer's PPO
// (or DAgger) steps run on the real service's robot, frames and events, instead of an
// in-process SimWorld. `quadnav train nav --dds-envs N` starts one sim_service per environment
// (and, with `--dds-robot concrete`, one controller_service walking the robot beside it).

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "quadnav/orchestrator/benchmark.hpp"
#include "quadnav/perception/nav_env.hpp"
#include "quadnav/services/messages.hpp"
#include "quadnav/sim/sim_world.hpp"

namespace quadnav::orchestrator {

struct DdsNavEnvOptions {
  uint32_t domain = 0;
  std::string dds_config = "loopback";  ///< as --dds-config takes it
  std::filesystem::path work_dir;       ///< where the episode scene files are written
  /// How long a reset, a start or an answer may take before the environment gives up.
  std::chrono::milliseconds timeout{15000};
  /// Why the sim_service (or a controller_service beside it) is gone, naming it ("sim_service
  /// was killed by signal 9; ..."), or empty while they run (checked while waiting); the same
  /// text every call once one is gone.
  std::function<std::string()> dead;
  /// kConcrete: the sim walks the legged robot, a controller_service on the same domain turns
  /// each command into joint torques (controller_nav_env_config()), and an episode also ends,
  /// failed, at a fall or when the robot is stuck as the benchmark judges it (StuckDetector).
  sim::RobotKind robot = sim::RobotKind::kAbstract;
};

/// sim_service must run in lockstep with a navigation latency of at least one tick
/// (sim_nav_env_config() writes such a config), so that it holds each frame until the command
/// answering it arrives. Observations are the service's 128 x 128 depth frames averaged
/// down to the net's size, and the pose in the task observation is its ground truth at the
/// frame's tick (or up to 10 ms after it, the concrete robot's ground truth coming at 100 Hz).
/// Rewards are eq. 1-3 on the scene's geodesic, computed here from the scene the environment
/// generated and sent; a step's collisions are the bodies the service reports touched (CONTACT_HELD
/// events) in the period ending at the step's frame, as the in-process NavEnv counts every obstacle
/// touched during a step.
class DdsNavEnv final : public perception::NavEnvironment {
 public:
  DdsNavEnv(const perception::NavEnvConfig& config, uint64_t seed, DdsNavEnvOptions options,
            uint64_t first_scene_seed = perception::kNavTrainSeedFirst,
            uint64_t scene_seed_count = perception::kNavTrainSeedEnd -
                                        perception::kNavTrainSeedFirst);
  ~DdsNavEnv() override;
  DdsNavEnv(const DdsNavEnv&) = delete;
  DdsNavEnv& operator=(const DdsNavEnv&) = delete;

  void new_episode() override;
  void send(int action, const perception::NavActionGrid& actions) override;
  perception::NavStep receive() override;
  void observe(float* depth, float* task) override;
  int expert(const perception::NavActionGrid& actions) const override;
  uint64_t scene_seed() const override { return scene_seed_; }
  int steps() const override { return steps_; }
  double geodesic_start_m() const override { return d_start_m_; }
  double path_length_m() const override { return path_m_; }
  /// Why the concrete robot's episode ended before its goal or its last step ("fell at 12.30
  /// s", "stuck against chair_0_leg_1 (FR_thigh) for 15 s"); empty otherwise.
  const std::string& ended() const { return ended_; }

 private:
  struct Io;
  void wait_for_frame(uint64_t after_frame_id);
  void take_events();
  [[noreturn]] void fail(const std::string& what) const;

  perception::NavEnvConfig config_;
  DdsNavEnvOptions options_;
  std::unique_ptr<Io> io_;
  /// The scene's grid, geodesic field and planner, with the movers left out; never stepped.
  perception::NavEnv shadow_;
  uint64_t rng_state_;
  uint64_t first_scene_seed_;
  uint64_t scene_seed_count_;
  uint64_t scene_seed_ = 0;
  uint64_t episode_id_ = 0;
  int steps_ = 0;
  double d_prev_m_ = 0.0;
  double d_start_m_ = 0.0;
  double path_m_ = 0.0;
  Eigen::Vector3d pose_ = Eigen::Vector3d::Zero();  ///< x, y, yaw at the current frame
  perception::NavMemory memory_;
  StuckDetector stuck_;  ///< the concrete robot's: held still against something for 15 s
  std::string ended_;    ///< why the concrete robot's episode ended early (a fall, stuck)
  bool fell_ = false;    ///< the sim said the robot fell: no frame is to be waited for
  double v_forward_mps_ = 0.0;
  Eigen::Vector2d goal_m_ = Eigen::Vector2d::Zero();
  std::optional<msg::ComCommand> pending_command_;  ///< sent, its next frame not yet in
  int pending_action_ = -1;
  const perception::NavActionGrid* pending_actions_ = nullptr;
};

/// The obstacles a step touched, from the sim's held contacts ("link:body", one per robot link
/// and body, or a body alone): each body once however many links touched it, as the
/// in-process environment counts them.
int bodies_touched(const std::vector<std::string>& contacts);

/// The sim_service config a DdsNavEnv expects: lockstep, sim clock, no autostart. The abstract
/// robot: ground truth every tick, a one-tick navigation latency. The concrete one: the
/// benchmark's 12 ms navigation latency (the paper's), ground truth at 100 Hz.
std::string sim_nav_env_config(sim::RobotKind robot = sim::RobotKind::kAbstract);

/// The controller_service config beside a concrete DdsNavEnv's sim: sim clock, the ground
/// truth as its estimate (as in the benchmark), and a stale-state wait longer than the sim's
/// lockstep wait, which the trainer's updates fill.
std::string controller_nav_env_config();

}  // namespace quadnav::orchestrator

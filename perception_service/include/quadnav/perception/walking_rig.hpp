#pragma once
// The concrete robot and its locomotion controller ticking together in one process, at the
// sim's 500 Hz: what the foothold trainer and the in-process tests walk. No DDS, no threads.

#include <Eigen/Geometry>

#include <string>

#include "quadnav/controller/locomotion_controller.hpp"
#include "quadnav/sim/robot_model.hpp"
#include "quadnav/sim/scene.hpp"
#include "quadnav/sim/sim_world.hpp"

namespace quadnav::perception {

/// SimWorld's config with the robot in the controller's stand pose.
sim::SimConfig standing_sim_config();

class WalkingRig final {
 public:
  /// `model` is the concrete robot (sim::load_urdf); the controller reads ground truth state.
  WalkingRig(const controller::ControllerConfig& config, const sim::RobotModel& model,
             const sim::SimConfig& sim_config = standing_sim_config());

  /// A new episode in `scene`: the world and the controller start afresh.
  void reset(const sim::Scene& scene, uint64_t seed);
  /// One 2 ms control tick and physics step.
  sim::StepResult tick();

  /// The controller's view of the world this tick (joints and ground-truth trunk state).
  controller::ControllerInput input() const;
  controller::LocomotionController& controller() { return *controller_; }
  sim::SimWorld& world() { return world_; }
  const sim::SimWorld& world() const { return world_; }
  /// Trunk x, y and yaw.
  Eigen::Vector3d pose() const;

 private:
  controller::ControllerConfig config_;
  std::unique_ptr<controller::LocomotionController> controller_;
  sim::SimWorld world_;
};

}  // namespace quadnav::perception

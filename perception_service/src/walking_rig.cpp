#include "quadnav/perception/walking_rig.hpp"

#include <cmath>

namespace quadnav::perception {

sim::SimConfig standing_sim_config() {
  sim::SimConfig c;
  for (int leg = 0; leg < controller::kLegs; ++leg) {
    c.initial_q_rad.insert(c.initial_q_rad.end(), {0.0, 0.8, -1.6});
  }
  return c;
}

WalkingRig::WalkingRig(const controller::ControllerConfig& config, const sim::RobotModel& model,
                       const sim::SimConfig& sim_config)
    : config_(config),
      controller_(std::make_unique<controller::LocomotionController>(config)),
      world_(sim_config, model) {}

void WalkingRig::reset(const sim::Scene& scene, uint64_t seed) {
  world_.reset(scene, seed);
  controller_ = std::make_unique<controller::LocomotionController>(config_);
}

controller::ControllerInput WalkingRig::input() const {
  controller::ControllerInput in;
  in.time_s = world_.time_s();
  const auto q = world_.joint_q();
  const auto dq = world_.joint_dq();
  for (int leg = 0; leg < controller::kLegs; ++leg) {
    in.q_rad[leg] = Eigen::Vector3d(q[3 * leg], q[3 * leg + 1], q[3 * leg + 2]);
    in.dq_rad_s[leg] = Eigen::Vector3d(dq[3 * leg], dq[3 * leg + 1], dq[3 * leg + 2]);
  }
  const sim::BodyState s = world_.ground_truth();
  in.state.p_world_m = s.world_from_body.translation();
  in.state.v_world_mps = s.v_world_mps;
  in.state.orientation = Eigen::Quaterniond(s.world_from_body.linear());
  in.state.omega_body_rad_s = s.omega_body_rad_s;
  return in;
}

sim::StepResult WalkingRig::tick() {
  const controller::ControllerOutput out = controller_->update(input());
  sim::JointTargets t;
  t.resize(12);
  for (int k = 0; k < 12; ++k) {
    t.tau_ff_nm[k] = out.tau_ff_nm[k];
    t.q_des_rad[k] = out.q_des_rad[k];
    t.dq_des_rad_s[k] = out.dq_des_rad_s[k];
    t.kp[k] = out.kp_nm_rad[k];
    t.kd[k] = out.kd_nm_s_rad[k];
  }
  world_.set_joint_targets(t);
  return world_.step();
}

Eigen::Vector3d WalkingRig::pose() const {
  const auto t = world_.ground_truth().world_from_body;
  return {t.translation().x(), t.translation().y(), std::atan2(t.linear()(1, 0), t.linear()(0, 0))};
}

}  // namespace quadnav::perception

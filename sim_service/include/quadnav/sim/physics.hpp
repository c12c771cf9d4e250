#pragma once
// The Bullet side of the simulator: a multibody robot built from a RobotModel, the floor, the
// scene's fixed and loose primitives and kinematic movers, stepped at a fixed rate.

#include <Eigen/Geometry>

#include <memory>
#include <string>
#include <vector>

#include "quadnav/sim/robot_model.hpp"
#include "quadnav/sim/scene.hpp"

class btMultiBody;
class btMultiBodyDynamicsWorld;
class btCollisionObject;
class btCollisionShape;

namespace quadnav::sim {

struct PhysicsConfig {
  double step_s = 0.002;  ///< 500 Hz, the controller's rate
  double gravity_mps2 = 9.81;
  double floor_friction = 1.0;
  double foot_friction = 0.8;  ///< links whose name ends in "_foot"
  double link_friction = 0.5;  ///< every other robot link and scene objects
  int solver_iterations = 30;
  /// Rotor inertia reflected through the gear, added about each actuated joint's axis; one
  /// value for all joints, or a pattern repeated over them (abad, hip, knee for a leg).
  std::vector<double> joint_armature_kgm2{0.00227, 0.00227, 0.0055};
};

/// What touched what in the last step.
struct Contact {
  enum class Other { kFloor, kObject, kMover, kRobot };
  int robot_link = -1;  ///< index into RobotModel::links, -1 if the robot is not involved
  Other other = Other::kFloor;
  int other_index = -1;  ///< scene object or mover index
  Eigen::Vector3d point_world_m = Eigen::Vector3d::Zero();
  double impulse_ns = 0.0;
};

/// Per-joint command law: tau = clamp(tau_ff + kp (q_des - q) + kd (dq_des - dq), +-effort),
/// then the joint's own damping and friction.
struct JointTargets {
  std::vector<double> tau_ff_nm, q_des_rad, dq_des_rad_s, kp, kd;
  void resize(size_t n);
};

/// A robot in the world. Joint index i means RobotModel::actuated[i].
class Robot final {
 public:
  Robot(btMultiBodyDynamicsWorld* world, const RobotModel& model, const PhysicsConfig& config,
        const Eigen::Isometry3d& world_from_base, const std::vector<double>& q0);
  ~Robot();
  Robot(const Robot&) = delete;
  Robot& operator=(const Robot&) = delete;

  const RobotModel& model() const { return model_; }
  int joint_count() const { return static_cast<int>(model_.actuated.size()); }
  double q(int joint) const;
  double dq(int joint) const;
  double effort_limit(int joint) const { return model_.links[model_.actuated[joint]].effort_nm; }

  /// Computes the torques of the command law and hands them to Bullet for the next step;
  /// returns them (after the clamp, before damping and friction) in `applied`.
  void apply(const JointTargets& targets, std::vector<double>* applied);

  /// Pose of a link's frame (the URDF link frame, not its COM).
  Eigen::Isometry3d link_pose(int link) const;
  Eigen::Isometry3d base_pose() const { return link_pose(0); }
  Eigen::Vector3d base_velocity_world() const;
  Eigen::Vector3d base_omega_world() const;

  /// Recomputes every link's world transform from the joint state (after a step or a reset).
  void refresh_kinematics();
  /// Sets the base pose (zero velocity) and joint angles, as at a reset.
  void reset_state(const Eigen::Isometry3d& world_from_base, const std::vector<double>& q);

  btMultiBody* body() const { return body_; }

 private:
  btMultiBodyDynamicsWorld* world_;
  RobotModel model_;
  btMultiBody* body_ = nullptr;
  std::vector<Eigen::Isometry3d> link_from_com_;  // per link
  std::vector<std::unique_ptr<btCollisionShape>> shapes_;
  std::vector<btCollisionObject*> colliders_;
  std::vector<void*> constraints_;
};

/// The Bullet world of one episode. Build it afresh for every reset: a new world steps
/// identically for identical inputs.
class PhysicsWorld final {
 public:
  explicit PhysicsWorld(const PhysicsConfig& config);
  ~PhysicsWorld();
  PhysicsWorld(const PhysicsWorld&) = delete;
  PhysicsWorld& operator=(const PhysicsWorld&) = delete;

  void add_floor();
  /// A scene primitive, fixed or (mass_kg > 0) a loose rigid body; returns its index. Throws
  /// std::invalid_argument for a negative or non-finite mass.
  int add_object(const SceneObject& object);
  bool object_is_loose(int object) const;
  /// Where an object stands now (a loose one where the last step left it).
  Eigen::Isometry3d object_pose(int object) const;
  /// A kinematic primitive moved by set_mover_pose(); returns its index.
  int add_mover(Shape shape, const Eigen::Vector3d& size_m, const Eigen::Isometry3d& pose);
  void set_mover_pose(int mover, const Eigen::Isometry3d& pose);
  Eigen::Isometry3d mover_pose(int mover) const;
  /// Moves an object (dynamic mode relocates small objects between steps); a loose one is put
  /// down at rest.
  void set_object_pose(int object, const Eigen::Isometry3d& pose);
  Robot& add_robot(const RobotModel& model, const Eigen::Isometry3d& world_from_base,
                   const std::vector<double>& q0);

  void step();
  double time_s() const { return time_s_; }
  /// Scene objects and movers a primitive at `pose` would touch (the floor is ignored), as
  /// contacts with other_index set and robot_link -1.
  std::vector<Contact> overlaps(Shape shape, const Eigen::Vector3d& size_m,
                                const Eigen::Isometry3d& pose) const;
  /// Contacts of the last step with penetration or touch (distance <= `slop_m`).
  std::vector<Contact> contacts(double slop_m = 0.002) const;

  btMultiBodyDynamicsWorld* bullet() const { return world_.get(); }
  const PhysicsConfig& config() const { return config_; }

 private:
  struct Impl;
  PhysicsConfig config_;
  std::unique_ptr<Impl> impl_;
  std::unique_ptr<btMultiBodyDynamicsWorld> world_;
  std::unique_ptr<Robot> robot_;
  std::vector<std::unique_ptr<btCollisionShape>> shapes_;
  std::vector<std::unique_ptr<btCollisionObject>> objects_;  // floor, objects, movers
  std::vector<btCollisionObject*> scene_objects_;
  std::vector<btCollisionObject*> movers_;
  double time_s_ = 0.0;
};

/// A Bullet shape for a primitive (cylinders along z).
std::unique_ptr<btCollisionShape> make_shape(Shape shape, const Eigen::Vector3d& size_m);

}  // namespace quadnav::sim

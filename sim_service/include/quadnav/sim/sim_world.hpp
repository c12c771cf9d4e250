#pragma once
// One episode's world: a scene, the robot in it (the URDF multibody, or the paper's abstract
// box that follows COM commands), both cameras, collisions and falls, dynamic obstacles.
// Free of DDS, so trainers and tests drive it in-process; sim_service wires it to topics.

#include <Eigen/Geometry>

#include <cstdint>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "quadnav/sim/occupancy.hpp"
#include "quadnav/sim/physics.hpp"
#include "quadnav/sim/renderer.hpp"
#include "quadnav/sim/robot_model.hpp"
#include "quadnav/sim/scene.hpp"

namespace quadnav::sim {

/// A camera fixed to the trunk (or to the abstract box).
struct CameraMount {
  Eigen::Vector3d position_body_m = Eigen::Vector3d::Zero();
  double pitch_down_deg = 0.0;  ///< rotation about body y; positive looks down
  CameraIntrinsics intrinsics;
  double rate_hz = 13.0;
  double noise_sigma = 0.0;  ///< depth: fraction of the value; gray: gray levels
};

enum class RobotKind { kConcrete, kAbstract };

struct SimConfig {
  PhysicsConfig physics;
  RobotKind robot = RobotKind::kConcrete;
  std::vector<double> initial_q_rad;  ///< joint angles at reset (the stand pose)
  double initial_height_m = 0.30;     ///< trunk height at reset
  /// The paper's front camera: 128 x 128 depth, 60 deg, clipped to [0.5, 5] m.
  CameraMount front{{0.23, 0.0, 0.04}, 0.0, {128, 128, 60.0, 0.5, 5.0}, 13.0, 0.0};
  /// The foothold camera: looks down at the front feet and the ground just ahead.
  CameraMount foothold{{0.30, 0.0, -0.02}, 80.0, {64, 64, 80.0, 0.05, 2.0}, 13.0, 0.0};
  float floor_albedo = 0.35f;
  float robot_albedo = 0.12f;
  double fall_height_m = 0.12;                         ///< trunk lower than this is a fall
  double fall_tilt_rad = 1.0;                          ///< trunk tilted more than this is a fall
  Eigen::Vector3d abstract_size_m{0.485, 0.275, 0.3};  ///< the paper's collision box
  double abstract_height_m = 0.28;  ///< where the abstract box carries its cameras
};

/// A robot-obstacle contact in one step (feet on the floor are not collisions).
struct Collision {
  std::string robot_link;
  std::string other;  ///< object name, mover name, or "floor"
  Eigen::Vector3d point_world_m = Eigen::Vector3d::Zero();
  double impulse_ns = 0.0;
  bool started = false;  ///< this pair was not touching the step before
};

struct StepResult {
  std::vector<Collision> collisions;
  bool fell = false;           ///< the fall detector fired this step (once per episode)
  bool objects_moved = false;  ///< dynamic mode relocated the small objects this step
  bool target_moved = false;
  /// The first step of an episode at which the physics ran away (a joint faster than
  /// kRunawayJointRadS or the trunk turning faster than kRunawayTrunkRadS, both far past what
  /// the robot can do): what was fastest and every contact at that step; empty otherwise.
  std::string runaway;
};

inline constexpr double kRunawayJointRadS = 100.0;  ///< the robot's joints reach about 40
inline constexpr double kRunawayTrunkRadS = 30.0;

struct BodyState {
  Eigen::Isometry3d world_from_body = Eigen::Isometry3d::Identity();
  Eigen::Vector3d v_world_mps = Eigen::Vector3d::Zero();
  Eigen::Vector3d omega_body_rad_s = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> feet_world_m;  ///< FR, FL, HR, HL (empty for the abstract box)
  std::vector<bool> foot_contact;
};

struct ImuReading {
  Eigen::Vector3d accel_body_mps2 = Eigen::Vector3d::Zero();  ///< specific force
  Eigen::Vector3d gyro_body_rad_s = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
};

class SimWorld final {
 public:
  /// `model` is required for the concrete robot and ignored for the abstract one.
  SimWorld(SimConfig config, std::optional<RobotModel> model);
  ~SimWorld();
  SimWorld(const SimWorld&) = delete;
  SimWorld& operator=(const SimWorld&) = delete;

  /// Builds the episode afresh: physics, camera mirror, movers, RNG from `seed`.
  void reset(const Scene& scene, uint64_t seed);

  /// Concrete robot: the joint command law for the next steps.
  void set_joint_targets(const JointTargets& targets);
  /// Abstract box: the COM command it follows.
  void set_com_command(double v_forward_mps, double yaw_rate_rad_s);

  /// One physics step (config.physics.step_s). The abstract box moves kinematically; touching
  /// anything is a collision, and it stops short of what it could not step over (anything
  /// but a steppable object).
  StepResult step();

  /// Abstract box: what the box would touch at pose (x, y, yaw) now: 0 nothing, 1 only
  /// steppable objects, 2 something that would stop it. For planners that look ahead.
  int abstract_probe(const Eigen::Vector3d& xy_yaw) const;

  int joint_count() const;
  std::vector<double> joint_q() const;
  std::vector<double> joint_dq() const;
  const std::vector<double>& joint_tau() const { return applied_tau_; }
  BodyState ground_truth() const;
  ImuReading imu() const;

  /// Renders into width * height values of the mount's intrinsics (noise from the episode RNG).
  void render_front(float* depth_m);
  void render_foothold(uint8_t* pixels);

  const Scene& scene() const { return scene_; }
  const SimConfig& config() const { return config_; }
  uint64_t tick() const { return tick_; }
  double time_s() const;
  Eigen::Vector2d goal_m() const { return goal_m_; }
  bool fallen() const { return fallen_; }
  /// Robot travel (trunk xy path length) since reset.
  double travelled_m() const { return travelled_m_; }
  /// The occupancy grid of the scene as it was at reset: the geodesic a training environment
  /// shapes its reward by, on which every relocated goal stays reachable. Where a relocated
  /// object or goal may go is decided on a grid of where things stand now.
  const OccupancyGrid& occupancy() const { return *grid_; }

 private:
  void build_ray_scene();
  void update_ray_poses();
  void move_movers();
  bool relocate_small_objects();
  bool relocate_target();
  // whether a primitive of footprint radius `radius_m` centred at `p` would stand within
  // kRelocatePersonClearanceM of a person where the people are now
  bool near_a_person(const Eigen::Vector2d& p, double radius_m) const;
  Eigen::Isometry3d camera_pose(const CameraMount& mount) const;
  Eigen::Isometry3d abstract_pose() const;
  std::vector<Collision> collect_collisions();
  // copies where the last step left each loose object into scene_
  void follow_loose_objects();
  std::string check_runaway();
  void check_fall(StepResult& result);

  SimConfig config_;
  std::optional<RobotModel> model_;
  Scene scene_;
  // the reset's: a relocated goal must be joined to the last on it
  std::unique_ptr<OccupancyGrid> grid_;
  // dynamic mode: the grid of where things stand now (each relocated small object where it
  // went), which a relocated object or goal must be free on
  std::unique_ptr<OccupancyGrid> placement_;
  std::unique_ptr<PhysicsWorld> physics_;
  Robot* robot_ = nullptr;
  std::unique_ptr<RayScene> rays_;
  std::mt19937_64 rng_;
  JointTargets targets_;
  std::vector<double> applied_tau_;
  uint64_t tick_ = 0;
  bool fallen_ = false;
  bool runaway_ = false;  ///< reported this episode
  Eigen::Vector2d goal_m_ = Eigen::Vector2d::Zero();

  // abstract box
  Eigen::Vector3d abstract_xy_yaw_ = Eigen::Vector3d::Zero();
  double command_v_mps_ = 0.0;
  double command_yaw_rate_ = 0.0;

  // IMU: trunk velocity of the previous step
  Eigen::Vector3d last_v_world_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_world_ = Eigen::Vector3d::Zero();

  // dynamic mode
  double travelled_m_ = 0.0;
  double next_relocation_m_ = 0.0;
  Eigen::Vector2d last_xy_ = Eigen::Vector2d::Zero();
  std::vector<double> mover_s_;        // arc length along each mover's waypoint loop
  std::vector<int> mover_wait_ticks_;  // steps each mover still stands, stopped by the robot
  std::vector<bool> mover_turning_;    // abstract box: turns round once its wait is over

  // camera mirror ids
  struct RayLink {
    int ray_id;
    int link;
    Eigen::Isometry3d link_from_shape;
  };
  std::vector<RayLink> ray_links_;
  std::vector<int> ray_objects_;
  std::vector<int> loose_objects_;  // scene object indices of the loose ones
  std::vector<int> ray_movers_;
  int ray_abstract_ = -1;
  std::vector<int> feet_links_;                        // FR, FL, HR, HL
  std::vector<std::pair<int, std::string>> touching_;  // pairs in contact last step
  std::vector<bool> feet_down_;  // per foot (feet_links_): touching anything last step
};

}  // namespace quadnav::sim

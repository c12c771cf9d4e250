#pragma once
// A scene: the indoor world one episode runs in, as the generator writes it and sim_service
// loads it. Pure data, free of Bullet and Embree.

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

namespace quadnav::sim {

/// Radius of the robot disc that occupancy grids inflate obstacles by (why: occupancy.hpp).
inline constexpr double kDefaultRobotRadiusM = 0.18;
/// What the robot walks under: the mini cheetah's trunk tops out at about 0.34 m standing, so
/// an underside at 0.5 m or more (a desk top) clears it, camera and gait bobbing included.
inline constexpr double kRobotClearanceM = 0.5;
/// What it walks over: its trunk's underside stands at about 0.24 m, so the small movable
/// objects (YCB, 0.21 m at most) pass under it between its legs, or are pushed aside. Keeping
/// the feet off them is the foothold adaptation's work.
inline constexpr double kRobotWalkOverM = 0.22;

/// Primitive shapes; every scene object and every robot link is made of these.
enum class Shape { kBox, kCylinder, kSphere };

/// One rigid primitive of the scene. Furniture is several primitives sharing a `group`
/// (a chair: a seat, four legs, a back).
struct SceneObject {
  std::string name;   ///< unique in the scene, e.g. "chair_2_leg_0"
  std::string group;  ///< the piece it belongs to, e.g. "chair_2"
  std::string kind;   ///< wall, sofa, chair, desk, cabinet, ycb_<object>
  Shape shape = Shape::kBox;
  /// Full extents: box (x, y, z); cylinder (diameter, diameter, height), axis along z;
  /// sphere (diameter, diameter, diameter).
  Eigen::Vector3d size_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();  ///< centre, world frame
  double yaw_rad = 0.0;                                  ///< about world z
  float albedo = 0.5f;     ///< gray reflectance in [0, 1] for the foothold camera
  bool movable = false;    ///< a small object that dynamic mode relocates
  bool steppable = false;  ///< low enough to step over with an adapted foothold
  /// 0: fixed in place, whatever touches it (the default, and every object before loose
  /// objects existed). Above 0: a loose rigid body of this mass that a foot can push, tip
  /// or slide off, as the paper's robot met the YCB objects; the robot and other objects
  /// move it, the people walk through it (a kinematic body would fling it).
  double mass_kg = 0.0;
};

/// A walking person (or another mover): a primitive going back and forth along waypoints.
struct MovingObstacle {
  std::string name;
  Shape shape = Shape::kCylinder;
  Eigen::Vector3d size_m{0.4, 0.4, 1.7};
  std::vector<Eigen::Vector2d> waypoints_m;  ///< at least two, world xy
  double speed_mps = 0.3;
  float albedo = 0.6f;
};

/// What dynamic mode changes during an episode.
struct DynamicRules {
  bool enabled = false;
  /// The small objects jump near the robot every relocate_every_m of its travel. Off for a
  /// scene where only the goal moves (Table 3's static-obstacle row).
  bool relocate_objects = true;
  double relocate_every_m = 1.0;   ///< robot travel between relocations of the small objects
  double relocate_radius_m = 1.0;  ///< they reappear within this of the robot
  bool move_target = false;        ///< the goal moves too (the paper's dynamic targets)
  double mover_speed_mps = 0.3;
};

/// The whole scene spec. Positions are metres in the world frame, z up, floor at z = 0.
struct Scene {
  uint64_t seed = 0;
  uint32_t task = 0;  ///< which episode in the seed's rooms (GeneratorOptions::task)
  Eigen::Vector2d bounds_min_m = Eigen::Vector2d::Zero();  ///< floor rectangle
  Eigen::Vector2d bounds_max_m = Eigen::Vector2d::Zero();
  std::vector<SceneObject> objects;
  std::vector<MovingObstacle> movers;
  DynamicRules dynamic;
  Eigen::Vector3d start_m = Eigen::Vector3d::Zero();  ///< robot start (x, y, yaw_rad)
  Eigen::Vector2d goal_m = Eigen::Vector2d::Zero();
  float floor_albedo = 0.35f;                    ///< gray reflectance of the floor
  double grid_resolution_m = 0.05;               ///< occupancy grid for the geodesic
  double robot_radius_m = kDefaultRobotRadiusM;  ///< robot disc the grid is inflated by
  double geodesic_m = 0.0;                       ///< shortest free path start -> goal
  std::vector<Eigen::Vector2d> shortest_path_m;  ///< its waypoints, start to goal
};

}  // namespace quadnav::sim

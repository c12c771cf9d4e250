#pragma once
// The procedural scene generator: indoor rooms, furniture, small YCB objects, a start and a goal
// for one PointNav episode, the same for a seed on every machine.

#include <cstdint>
#include <random>

#include "quadnav/sim/scene.hpp"

namespace quadnav::sim {

// Episode facts from Ren et al. 2023 (quadruped PointNav with adapted footholds).
inline constexpr double kMinStartGoalDistanceM = 3.0;  ///< Euclidean, start to goal
inline constexpr double kMaxStartGoalDistanceM = 7.0;
inline constexpr int kSmallObjectsPerScene = 5;  ///< YCB-sized objects on the floor
/// The feet swing about this high: an object no taller is passable with an adapted foothold.
inline constexpr double kSteppableHeightM = 0.06;
inline constexpr double kDefaultMoverSpeedMps = 0.3;  ///< a walking person; 0.5 m/s is the option
/// Generated positions, sizes and yaws are multiples of 1/kStoredStepsPerUnit (0.1 mm, 0.1 mrad)
/// so that files read well; the scene is built from the rounded values.
inline constexpr double kStoredStepsPerUnit = 1e4;

/// Random numbers that are the same with every standard library: std::mt19937_64's output is
/// fixed by the standard, the std distributions are not, so the conversions are written here.
class SceneRng final {
 public:
  explicit SceneRng(uint64_t seed) : engine_(seed) {}
  /// Uniform in [lo, hi), from the top 53 bits of one draw.
  double uniform(double lo, double hi);
  /// Uniform in [lo, hi], both inclusive, unbiased (rejection sampling). Requires lo <= hi.
  int uniform_int(int lo, int hi);
  /// True with probability `p`.
  bool chance(double p) { return uniform(0.0, 1.0) < p; }

 private:
  std::mt19937_64 engine_;
};

/// What to generate.
struct GeneratorOptions {
  uint64_t seed = 0;
  /// Which PointNav episode of the seed's rooms. Task 0 is the seed's own scene (the output
  /// before tasks existed, byte for byte). Task k > 0 keeps the walls, doorways and furniture
  /// of task 0 with the same options and draws the start, goal, small objects and movers from
  /// its own stream, SceneRng(task_stream_seed(seed, k)): another episode in the same rooms.
  uint32_t task = 0;
  /// Small objects relocate near the robot as it walks, and 1-2 people cross its path.
  bool dynamic = false;
  bool move_target = false;  ///< the goal moves too; needs `dynamic`
  double mover_speed_mps = kDefaultMoverSpeedMps;
  double grid_resolution_m = 0.05;
  double robot_radius_m = kDefaultRobotRadiusM;  ///< occupancy inflation, see occupancy.hpp
  /// Layouts tried before giving up; each retry draws on from the same random stream. For a
  /// task k > 0 also the episodes drawn in task 0's layout, each from where the last stopped.
  int max_attempts = 50;
};

/// The seed of task `task`'s random stream: splitmix64(splitmix64(seed) xor task), where
/// splitmix64(z) is the output of a SplitMix64 generator in state z, so that neighbouring seeds
/// and tasks get unrelated streams. Fixed: a change here changes every task k > 0 of every seed.
uint64_t task_stream_seed(uint64_t seed, uint32_t task);

/// Generates the scene for `options.seed` and `options.task`.
///
/// The floor is 7-10 m a side with outer walls, split into rooms by 1-3 interior walls, each
/// with a doorway at least 0.9 m wide kept clear of furniture. Furniture (sofas, chairs with
/// legs and a back, desks on four legs, cabinets) never overlaps. Five YCB-sized objects lie
/// mostly along the start-goal corridor, some low enough to step on (steppable), some upright.
/// Start and goal are 3-7 m apart (Euclidean), free for the robot (the start for any heading),
/// and the goal is reachable around everything but what can be stepped on; geodesic_m and
/// shortest_path_m are the shortest path on the grid the robot walks on (under desk tops, over
/// the small objects: kRobotClearanceM, kRobotWalkOverM), pulled straight
/// (OccupancyGrid::straightened), which SPL measures against. In
/// dynamic mode, 1-2 people walk back and forth across the start-goal path.
///
/// The result depends only on `options`, identically across machines and standard libraries
/// (given IEEE doubles without fused multiply-add contraction). A task k > 0 costs a task 0
/// generation and then its own draws. Throws std::invalid_argument for bad options,
/// std::runtime_error (naming seed and task) when no valid scene is found in max_attempts
/// layouts, or for a task k > 0 no valid episode in max_attempts draws in task 0's layout.
Scene generate_scene(const GeneratorOptions& options);

/// The paper's foothold study (section 5.3.2, Table 4): a straight path along +x on an open
/// floor, with small objects lying on it.
struct StraightPathOptions {
  uint64_t seed = 0;
  double length_m = 5.0;  ///< start (0, 0) facing +x, goal (length, 0)
  int objects = kSmallObjectsPerScene;
  double corridor_half_width_m = 0.2;  ///< objects lie within this of the path: under the feet
  bool dynamic = false;  ///< the objects relocate within 1 m of the robot every metre it walks
};

/// The straight-path scene for `options.seed`: every object is a YCB model lying flat, low
/// enough to step over (kSteppableHeightM), so what decides a collision is where the feet land.
/// Throws std::invalid_argument for a path under 1 m or a negative corridor.
Scene generate_straight_path_scene(const StraightPathOptions& options);

/// Makes the scene's small objects (`movable`) loose rigid bodies: each fixed one gets its YCB
/// model's mass (SceneObject::mass_kg, read from its kind `ycb_<model>`); one already loose
/// keeps its mass. Nothing else changes, so a loose scene is the same scene, the same for a
/// seed, with objects a foot can push. Throws std::invalid_argument naming an object of a
/// kind without a known mass.
void loosen_small_objects(Scene& scene);

}  // namespace quadnav::sim

#pragma once
// A 2D occupancy grid of a scene's floor for the robot disc, with shortest paths and a geodesic
// distance field to a goal. Pure computation, free of Bullet and Embree.

#include <Eigen/Core>

#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include "quadnav/sim/scene.hpp"

namespace quadnav::sim {

/// A path on the grid: the start, the corners between, the goal.
struct GridPath {
  double length_m = 0.0;                     ///< length of the polyline through the waypoints
  std::vector<Eigen::Vector2d> waypoints_m;  ///< world xy, start first, goal last
};

class GeodesicField;

/// Which cells of the floor the centre of the robot may occupy.
///
/// The grid covers [bounds_min_m, bounds_max_m] with square cells of scene.grid_resolution_m.
/// A cell is blocked when its centre lies within the robot radius of a primitive that is not
/// steppable (the exact footprint: a box's rotated rectangle, a cylinder's or sphere's disc,
/// whatever its height, so the floor under a desk counts as blocked), or within the robot
/// radius of the floor's edge. Moving obstacles are
/// not in the grid. Everything outside the floor is blocked.
///
/// Why the robot is a disc of 0.18 m (kDefaultRobotRadiusM): the mini cheetah's collision box is
/// 0.485 x 0.275 m. It walks forward along its path, so what must fit through a gap is its
/// width: half of it is 0.1375 m, and 0.18 m adds about 4 cm for tracking error and swinging
/// feet. The circumscribed radius (0.28 m) would be safe for any heading but would close gaps
/// the robot passes facing forward; the generator uses it only where the robot may have to turn
/// on the spot, at the start.
///
/// Paths are 8-connected with octile costs (a diagonal step costs sqrt(2) cells) and never cut a
/// blocked corner. Octile lengths exceed the Euclidean length of the same route by at most 8.2%
/// (a straight run at 22.5 degrees to the grid). The searches add integer costs, so the path
/// chosen among equally short ones is the same on every machine and compiler.
class OccupancyGrid final {
 public:
  /// Rasterises `scene` inflated by scene.robot_radius_m.
  explicit OccupancyGrid(const Scene& scene);
  /// Rasterises `scene` inflated by `robot_radius_m` (>= 0). Objects whose underside is at or
  /// above `clearance_m` (a desk top, for a robot lower than it), and movable ones no taller
  /// than `walk_over_m` (the small objects a legged robot walks over or pushes aside), block
  /// nothing; by default every object that cannot be stepped on blocks. Throws
  /// std::invalid_argument when the bounds are empty, the resolution is not positive or the
  /// radius is negative.
  OccupancyGrid(const Scene& scene, double robot_radius_m,
                double clearance_m = std::numeric_limits<double>::infinity(),
                double walk_over_m = 0.0);

  OccupancyGrid(const OccupancyGrid&) = default;
  OccupancyGrid& operator=(const OccupancyGrid&) = default;
  OccupancyGrid(OccupancyGrid&&) noexcept = default;
  OccupancyGrid& operator=(OccupancyGrid&&) noexcept = default;

  int cols() const { return cols_; }  ///< cells along x
  int rows() const { return rows_; }  ///< cells along y
  double resolution_m() const { return resolution_m_; }
  double robot_radius_m() const { return robot_radius_m_; }
  const Eigen::Vector2d& origin_m() const { return origin_m_; }  ///< corner of cell (0, 0)

  /// True when the robot centre may be at `p_world_m`: the cell it falls in is inside the floor
  /// and not blocked.
  bool free_at(const Eigen::Vector2d& p_world_m) const;
  /// True when `cell` (column, row) is inside the grid and not blocked.
  bool free_cell(const Eigen::Vector2i& cell) const;
  /// The cell `p_world_m` falls in, if it is inside the grid.
  std::optional<Eigen::Vector2i> cell_at(const Eigen::Vector2d& p_world_m) const;
  /// World xy of the centre of `cell`.
  Eigen::Vector2d cell_centre_m(const Eigen::Vector2i& cell) const;

  /// The shortest 8-connected path from `start_m` to `goal_m` (A* with the octile heuristic),
  /// or nothing when either end is blocked or no path exists. Waypoints keep only the corners:
  /// the start, the centres of the cells where the path turns, the goal.
  std::optional<GridPath> shortest_path(const Eigen::Vector2d& start_m,
                                        const Eigen::Vector2d& goal_m) const;

  /// `path` (one of shortest_path's) pulled straight: the route is taken about a cell at a
  /// time, and from each point kept, the next one kept is the last before the first point out
  /// of line of sight. The grid's 8-connected route
  /// zigzags through the open at up to 8.2% over the Euclidean length; pulled straight, it is
  /// within a few tenths of a percent of the shortest route through the same gaps, and is
  /// what SPL's shortest path should be (a robot walks straight, not along grid directions).
  GridPath straightened(const GridPath& path) const;

  /// True when every cell the segment from `a_m` to `b_m` passes through is free; at a cell
  /// corner it passes exactly, both cells beside it must be free too (no corner cut, as in the
  /// searches).
  bool line_of_sight(const Eigen::Vector2d& a_m, const Eigen::Vector2d& b_m) const;

  /// The geodesic distance from every cell to `goal_m`; see GeodesicField.
  GeodesicField geodesic_field(const Eigen::Vector2d& goal_m) const;

 private:
  friend class GeodesicField;
  int index_of(const Eigen::Vector2i& cell) const { return cell.y() * cols_ + cell.x(); }
  Eigen::Vector2i cell_of(int index) const { return {index % cols_, index / cols_}; }
  bool free_index(int index) const { return blocked_[index] == 0; }
  // a step from `cell` to a neighbour: onto a free cell, and diagonally only between free ones
  bool can_step(const Eigen::Vector2i& cell, int dx, int dy) const;
  void block_footprint(const SceneObject& object);
  void block_floor_edge(const Eigen::Vector2d& max_m);

  Eigen::Vector2d origin_m_;
  double resolution_m_ = 0.0;
  double robot_radius_m_ = 0.0;
  int cols_ = 0;
  int rows_ = 0;
  std::vector<uint8_t> blocked_;  // 1 when blocked, row-major from origin_m_
};

/// The geodesic distance from every free cell to a goal: Dijkstra from the goal over the same
/// 8-connected octile graph that OccupancyGrid::shortest_path searches.
///
/// Made to be queried every control step as a navigation potential: distance_m() is O(1), a
/// bilinear interpolation between the four nearest cell centres, so it changes smoothly as the
/// robot moves instead of jumping a cell at a time. It is accurate to about one cell; the goal's
/// cell and its neighbours hold their straight-line distance, so it is under 0.71 cells at the
/// goal and 0 when the goal is a cell centre.
class GeodesicField final {
 public:
  /// Builds the field on `grid` towards `goal_m`. Every cell is unreachable when the goal is
  /// blocked.
  GeodesicField(const OccupancyGrid& grid, const Eigen::Vector2d& goal_m);

  /// Geodesic distance from `p_world_m` to the goal; infinity when the cell `p_world_m` falls in
  /// is blocked, outside the floor or cut off from the goal.
  double distance_m(const Eigen::Vector2d& p_world_m) const;
  const Eigen::Vector2d& goal_m() const { return goal_m_; }

 private:
  double cell_distance_m(int col, int row) const;

  Eigen::Vector2d goal_m_;
  Eigen::Vector2d origin_m_;
  double resolution_m_ = 0.0;
  int cols_ = 0;
  int rows_ = 0;
  std::vector<double> distance_m_;  // per cell, row-major; infinity when unreachable
};

}  // namespace quadnav::sim

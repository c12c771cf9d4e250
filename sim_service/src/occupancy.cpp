// Occupancy grid rasterisation, A* shortest paths and the Dijkstra geodesic field.

#include "quadnav/sim/occupancy.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <queue>
#include <stdexcept>
#include <string>

namespace quadnav::sim {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

// Path costs are integers: a straight step costs kStraightCost, a diagonal one kDiagonalCost
// (8119 / 5741 is sqrt 2 to 1.5e-8; 8119^2 - 2 * 5741^2 = -1). Integer sums are exact, so the
// search order, and so the path chosen among equally short ones, is the same on every machine
// and with every compiler; floating-point sums are not once a compiler fuses multiply-adds.
using Cost = int64_t;
constexpr Cost kStraightCost = 5741;
constexpr Cost kDiagonalCost = 8119;
constexpr Cost kUnreached = std::numeric_limits<Cost>::max();

// the 8 neighbours
constexpr std::array<std::array<int, 2>, 8> kNeighbourSteps = {
    {{1, 0}, {-1, 0}, {0, 1}, {0, -1}, {1, 1}, {1, -1}, {-1, 1}, {-1, -1}}};

// A queue entry; ordering by (cost, index) leaves no ties, so the order entries leave the queue
// is the same with every standard library's heap.
struct QueueEntry {
  Cost cost;
  int index;
  bool operator>(const QueueEntry& other) const {
    return cost != other.cost ? cost > other.cost : index > other.index;
  }
};
using MinQueue = std::priority_queue<QueueEntry, std::vector<QueueEntry>, std::greater<>>;

Cost step_cost(int dx, int dy) { return dx != 0 && dy != 0 ? kDiagonalCost : kStraightCost; }

// the octile distance, the A* heuristic
Cost octile_cost(const Eigen::Vector2i& a, const Eigen::Vector2i& b) {
  const Cost dx = std::abs(a.x() - b.x());
  const Cost dy = std::abs(a.y() - b.y());
  return kStraightCost * std::max(dx, dy) + (kDiagonalCost - kStraightCost) * std::min(dx, dy);
}

int cell_count(double extent_m, double resolution_m) {
  // an extent that is a whole number of cells up to rounding gets exactly that many
  constexpr double kWholeCellTolerance = 1e-9;
  return static_cast<int>(std::ceil(extent_m / resolution_m - kWholeCellTolerance));
}

}  // namespace

OccupancyGrid::OccupancyGrid(const Scene& scene) : OccupancyGrid(scene, scene.robot_radius_m) {}

OccupancyGrid::OccupancyGrid(const Scene& scene, double robot_radius_m, double clearance_m,
                             double walk_over_m)
    : origin_m_(scene.bounds_min_m),
      resolution_m_(scene.grid_resolution_m),
      robot_radius_m_(robot_radius_m) {
  const Eigen::Vector2d extent_m = scene.bounds_max_m - scene.bounds_min_m;
  if (!(extent_m.x() > 0.0 && extent_m.y() > 0.0)) {
    throw std::invalid_argument("OccupancyGrid: the scene bounds are empty");
  }
  if (!(resolution_m_ > 0.0)) {
    throw std::invalid_argument("OccupancyGrid: grid_resolution_m must be positive, got " +
                                std::to_string(resolution_m_));
  }
  if (!(robot_radius_m_ >= 0.0)) {
    throw std::invalid_argument("OccupancyGrid: robot_radius_m must be >= 0, got " +
                                std::to_string(robot_radius_m_));
  }
  cols_ = cell_count(extent_m.x(), resolution_m_);
  rows_ = cell_count(extent_m.y(), resolution_m_);
  blocked_.assign(static_cast<size_t>(cols_) * rows_, 0);
  block_floor_edge(scene.bounds_max_m);
  for (const SceneObject& object : scene.objects) {
    const double underside_m = object.position_m.z() - 0.5 * object.size_m.z();
    const double top_m = object.position_m.z() + 0.5 * object.size_m.z();
    const bool walked_over = object.movable && top_m <= walk_over_m;
    if (!object.steppable && !walked_over && underside_m < clearance_m) block_footprint(object);
  }
}

void OccupancyGrid::block_floor_edge(const Eigen::Vector2d& max_m) {
  // the floor's edge is a drop or a wall: the robot centre keeps its radius away from it
  for (int row = 0; row < rows_; ++row) {
    for (int col = 0; col < cols_; ++col) {
      const Eigen::Vector2d c = cell_centre_m({col, row});
      const double margin_m = std::min(
          {c.x() - origin_m_.x(), c.y() - origin_m_.y(), max_m.x() - c.x(), max_m.y() - c.y()});
      if (margin_m <= robot_radius_m_) blocked_[index_of({col, row})] = 1;
    }
  }
}

void OccupancyGrid::block_footprint(const SceneObject& object) {
  const Eigen::Vector2d centre_m = object.position_m.head<2>();
  const double r_m = robot_radius_m_;
  const bool is_box = object.shape == Shape::kBox;
  const double half_x_m = 0.5 * object.size_m.x();
  const double half_y_m = 0.5 * object.size_m.y();
  const double cos_yaw = std::cos(object.yaw_rad);
  const double sin_yaw = std::sin(object.yaw_rad);

  // cells whose centres may lie in the inflated footprint: its axis-aligned bounding box
  Eigen::Vector2d reach_m = Eigen::Vector2d::Constant(half_x_m + r_m);
  if (is_box) {
    reach_m = {std::abs(cos_yaw) * half_x_m + std::abs(sin_yaw) * half_y_m + r_m,
               std::abs(sin_yaw) * half_x_m + std::abs(cos_yaw) * half_y_m + r_m};
  }
  const Eigen::Vector2d lo = (centre_m - reach_m - origin_m_) / resolution_m_;
  const Eigen::Vector2d hi = (centre_m + reach_m - origin_m_) / resolution_m_;
  const int col_lo = std::max(0, static_cast<int>(std::floor(lo.x())));
  const int row_lo = std::max(0, static_cast<int>(std::floor(lo.y())));
  const int col_hi = std::min(cols_ - 1, static_cast<int>(std::floor(hi.x())));
  const int row_hi = std::min(rows_ - 1, static_cast<int>(std::floor(hi.y())));

  for (int row = row_lo; row <= row_hi; ++row) {
    for (int col = col_lo; col <= col_hi; ++col) {
      const Eigen::Vector2d d = cell_centre_m({col, row}) - centre_m;
      double outside_sq_m2 = 0.0;
      if (is_box) {
        // distance from the cell centre to the rectangle, in the box frame
        const double local_x = cos_yaw * d.x() + sin_yaw * d.y();
        const double local_y = -sin_yaw * d.x() + cos_yaw * d.y();
        const double out_x = std::max(std::abs(local_x) - half_x_m, 0.0);
        const double out_y = std::max(std::abs(local_y) - half_y_m, 0.0);
        outside_sq_m2 = out_x * out_x + out_y * out_y;
      } else {
        // cylinders and spheres stand on the floor as discs
        const double out = std::max(d.norm() - half_x_m, 0.0);
        outside_sq_m2 = out * out;
      }
      if (outside_sq_m2 <= r_m * r_m) blocked_[index_of({col, row})] = 1;
    }
  }
}

bool OccupancyGrid::can_step(const Eigen::Vector2i& cell, int dx, int dy) const {
  if (!free_cell({cell.x() + dx, cell.y() + dy})) return false;
  const bool diagonal = dx != 0 && dy != 0;
  return !diagonal ||
         (free_cell({cell.x() + dx, cell.y()}) && free_cell({cell.x(), cell.y() + dy}));
}

bool OccupancyGrid::free_at(const Eigen::Vector2d& p_world_m) const {
  const std::optional<Eigen::Vector2i> cell = cell_at(p_world_m);
  return cell && free_index(index_of(*cell));
}

bool OccupancyGrid::free_cell(const Eigen::Vector2i& cell) const {
  return cell.x() >= 0 && cell.y() >= 0 && cell.x() < cols_ && cell.y() < rows_ &&
         free_index(index_of(cell));
}

std::optional<Eigen::Vector2i> OccupancyGrid::cell_at(const Eigen::Vector2d& p_world_m) const {
  const Eigen::Vector2d u = (p_world_m - origin_m_) / resolution_m_;
  if (!(u.x() >= 0.0 && u.y() >= 0.0 && u.x() < cols_ && u.y() < rows_)) return std::nullopt;
  return Eigen::Vector2i(static_cast<int>(u.x()), static_cast<int>(u.y()));
}

Eigen::Vector2d OccupancyGrid::cell_centre_m(const Eigen::Vector2i& cell) const {
  return origin_m_ + resolution_m_ * (cell.cast<double>() + Eigen::Vector2d::Constant(0.5));
}

std::optional<GridPath> OccupancyGrid::shortest_path(const Eigen::Vector2d& start_m,
                                                     const Eigen::Vector2d& goal_m) const {
  const std::optional<Eigen::Vector2i> start_cell = cell_at(start_m);
  const std::optional<Eigen::Vector2i> goal_cell = cell_at(goal_m);
  if (!start_cell || !goal_cell || !free_cell(*start_cell) || !free_cell(*goal_cell)) {
    return std::nullopt;
  }
  const int start = index_of(*start_cell);
  const int goal = index_of(*goal_cell);

  std::vector<Cost> cost(blocked_.size(), kUnreached);
  std::vector<int> parent(blocked_.size(), -1);
  std::vector<uint8_t> closed(blocked_.size(), 0);
  MinQueue open;
  cost[start] = 0;
  open.push({octile_cost(*start_cell, *goal_cell), start});
  while (!open.empty()) {
    const int index = open.top().index;
    open.pop();
    if (closed[index]) continue;
    closed[index] = 1;
    if (index == goal) break;
    const Eigen::Vector2i cell = cell_of(index);
    for (const auto& [dx, dy] : kNeighbourSteps) {
      if (!can_step(cell, dx, dy)) continue;
      const Eigen::Vector2i next(cell.x() + dx, cell.y() + dy);
      const int n = index_of(next);
      const Cost next_cost = cost[index] + step_cost(dx, dy);
      if (closed[n] || next_cost >= cost[n]) continue;
      cost[n] = next_cost;
      parent[n] = index;
      open.push({next_cost + octile_cost(next, *goal_cell), n});
    }
  }
  if (!closed[goal]) return std::nullopt;

  std::vector<int> cells;
  for (int index = goal; index != -1; index = parent[index]) cells.push_back(index);
  std::reverse(cells.begin(), cells.end());

  // keep the cells where the direction changes; the ends become the exact start and goal
  GridPath path;
  path.waypoints_m.push_back(start_m);
  for (size_t i = 1; i + 1 < cells.size(); ++i) {
    const Eigen::Vector2i in = cell_of(cells[i]) - cell_of(cells[i - 1]);
    const Eigen::Vector2i out = cell_of(cells[i + 1]) - cell_of(cells[i]);
    if (in != out) path.waypoints_m.push_back(cell_centre_m(cell_of(cells[i])));
  }
  path.waypoints_m.push_back(goal_m);
  for (size_t i = 1; i < path.waypoints_m.size(); ++i) {
    path.length_m += (path.waypoints_m[i] - path.waypoints_m[i - 1]).norm();
  }
  return path;
}

bool OccupancyGrid::line_of_sight(const Eigen::Vector2d& a_m, const Eigen::Vector2d& b_m) const {
  const std::optional<Eigen::Vector2i> from = cell_at(a_m);
  const std::optional<Eigen::Vector2i> to = cell_at(b_m);
  if (!from || !to || !free_cell(*from)) return false;
  // the cells the segment crosses, in order (Amanatides and Woo's traversal), in cell units
  const Eigen::Vector2d u = (a_m - origin_m_) / resolution_m_;
  const Eigen::Vector2d d = (b_m - a_m) / resolution_m_;
  Eigen::Vector2i cell = *from;
  const Eigen::Vector2i step(d.x() > 0.0 ? 1 : (d.x() < 0.0 ? -1 : 0),
                             d.y() > 0.0 ? 1 : (d.y() < 0.0 ? -1 : 0));
  // the segment's parameter t (0 at a, 1 at b) where it crosses the next column / row line
  const auto first_crossing = [](double at, double delta, int sign) {
    if (sign == 0) return kInfinity;
    const double line = sign > 0 ? std::floor(at) + 1.0 : std::floor(at);
    return (line - at) / delta;
  };
  double t_x = first_crossing(u.x(), d.x(), step.x());
  double t_y = first_crossing(u.y(), d.y(), step.y());
  const double dt_x = step.x() != 0 ? 1.0 / std::abs(d.x()) : kInfinity;
  const double dt_y = step.y() != 0 ? 1.0 / std::abs(d.y()) : kInfinity;
  constexpr double kCornerTolerance = 1e-9;
  // rounding cannot make the walk run on: it crosses at most this many lines
  const int most_steps = std::abs(to->x() - from->x()) + std::abs(to->y() - from->y()) + 2;
  for (int steps = 0; cell != *to; ++steps) {
    if (steps > most_steps) return false;
    // the segment ends in this cell by the walk's arithmetic though cell_at put its end in
    // `to`: the end lies on their shared edge or corner, within rounding (a point halfway
    // along a diagonal run lies on a corner), and it is in sight when `to` is free
    if (std::min(t_x, t_y) >= 1.0 - kCornerTolerance) return free_cell(*to);
    if (t_x < t_y - kCornerTolerance) {
      cell.x() += step.x();
      t_x += dt_x;
    } else if (t_y < t_x - kCornerTolerance) {
      cell.y() += step.y();
      t_y += dt_y;
    } else {  // through a corner: the cells on both sides of it as well
      if (!free_cell({cell.x() + step.x(), cell.y()}) ||
          !free_cell({cell.x(), cell.y() + step.y()})) {
        return false;
      }
      cell += step;
      t_x += dt_x;
      t_y += dt_y;
    }
    if (!free_cell(cell)) return false;
  }
  return true;
}

GridPath OccupancyGrid::straightened(const GridPath& path) const {
  if (path.waypoints_m.size() <= 2) return path;
  // the route a cell at a time: a corner alone as the place to turn would keep a 45 degree
  // run whole where the shortest way leaves it part way
  std::vector<Eigen::Vector2d> w{path.waypoints_m.front()};
  for (size_t i = 1; i < path.waypoints_m.size(); ++i) {
    const Eigen::Vector2d& a = path.waypoints_m[i - 1];
    const Eigen::Vector2d& b = path.waypoints_m[i];
    const int pieces = std::max(1, static_cast<int>(std::ceil((b - a).norm() / resolution_m_)));
    for (int k = 1; k < pieces; ++k) w.push_back(a + (b - a) * (static_cast<double>(k) / pieces));
    w.push_back(b);
  }
  GridPath out;
  out.waypoints_m.push_back(w.front());
  size_t kept = 0;
  while (kept + 1 < w.size()) {
    size_t next = kept + 1;
    while (next + 1 < w.size() && line_of_sight(w[kept], w[next + 1])) ++next;
    out.waypoints_m.push_back(w[next]);
    kept = next;
  }
  for (size_t i = 1; i < out.waypoints_m.size(); ++i) {
    out.length_m += (out.waypoints_m[i] - out.waypoints_m[i - 1]).norm();
  }
  return out;
}

GeodesicField OccupancyGrid::geodesic_field(const Eigen::Vector2d& goal_m) const {
  return GeodesicField(*this, goal_m);
}

GeodesicField::GeodesicField(const OccupancyGrid& grid, const Eigen::Vector2d& goal_m)
    : goal_m_(goal_m),
      origin_m_(grid.origin_m_),
      resolution_m_(grid.resolution_m_),
      cols_(grid.cols_),
      rows_(grid.rows_),
      distance_m_(grid.blocked_.size(), kInfinity) {
  const std::optional<Eigen::Vector2i> goal_cell = grid.cell_at(goal_m);
  if (!goal_cell || !grid.free_cell(*goal_cell)) return;
  const double metres_per_cost = resolution_m_ / kStraightCost;

  // the goal's cell and the neighbours it steps to start at their straight-line distance
  std::vector<Cost> cost(grid.blocked_.size(), kUnreached);
  MinQueue open;
  auto seed = [&](const Eigen::Vector2i& cell) {
    const int index = grid.index_of(cell);
    cost[index] = std::llround((grid.cell_centre_m(cell) - goal_m).norm() / metres_per_cost);
    open.push({cost[index], index});
  };
  seed(*goal_cell);
  for (const auto& [dx, dy] : kNeighbourSteps) {
    if (grid.can_step(*goal_cell, dx, dy)) seed({goal_cell->x() + dx, goal_cell->y() + dy});
  }
  while (!open.empty()) {
    const QueueEntry top = open.top();
    open.pop();
    if (top.cost > cost[top.index]) continue;  // a stale entry
    const Eigen::Vector2i cell = grid.cell_of(top.index);
    for (const auto& [dx, dy] : kNeighbourSteps) {
      if (!grid.can_step(cell, dx, dy)) continue;
      const int n = grid.index_of({cell.x() + dx, cell.y() + dy});
      const Cost next_cost = top.cost + step_cost(dx, dy);
      if (next_cost >= cost[n]) continue;
      cost[n] = next_cost;
      open.push({next_cost, n});
    }
  }
  for (size_t i = 0; i < cost.size(); ++i) {
    if (cost[i] != kUnreached) distance_m_[i] = static_cast<double>(cost[i]) * metres_per_cost;
  }
}

double GeodesicField::cell_distance_m(int col, int row) const {
  if (col < 0 || row < 0 || col >= cols_ || row >= rows_) return kInfinity;
  return distance_m_[row * cols_ + col];
}

double GeodesicField::distance_m(const Eigen::Vector2d& p_world_m) const {
  const Eigen::Vector2d u = (p_world_m - origin_m_) / resolution_m_;
  if (!(u.x() >= 0.0 && u.y() >= 0.0 && u.x() < cols_ && u.y() < rows_)) return kInfinity;
  const double own_m = cell_distance_m(static_cast<int>(u.x()), static_cast<int>(u.y()));
  if (!std::isfinite(own_m)) return kInfinity;
  // bilinear between the four surrounding cell centres, over those one step from the cell p
  // falls in (a neighbour reached only the long way round a corner would tear the surface);
  // p's own cell is one of them with weight >= 1/4
  const double step_limit_m = (kDiagonalCost + 1) * resolution_m_ / kStraightCost;  // +1: rounding
  const Eigen::Vector2d v = u - Eigen::Vector2d::Constant(0.5);
  const int col0 = static_cast<int>(std::floor(v.x()));
  const int row0 = static_cast<int>(std::floor(v.y()));
  const double fx = v.x() - col0;
  const double fy = v.y() - row0;
  const std::array<double, 4> weights = {(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy,
                                         fx * fy};
  const std::array<double, 4> values = {
      cell_distance_m(col0, row0), cell_distance_m(col0 + 1, row0), cell_distance_m(col0, row0 + 1),
      cell_distance_m(col0 + 1, row0 + 1)};
  double weighted_m = 0.0;
  double weight_sum = 0.0;
  for (size_t i = 0; i < weights.size(); ++i) {
    if (!(std::abs(values[i] - own_m) <= step_limit_m)) continue;
    weighted_m += weights[i] * values[i];
    weight_sum += weights[i];
  }
  return weighted_m / weight_sum;
}

}  // namespace quadnav::sim

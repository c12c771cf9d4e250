#include "quadnav/perception/nav_env.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <fmt/format.h>

#include "quadnav/sim/scene_generator.hpp"
#include "quadnav/sim/scene_split.hpp"

namespace quadnav::perception {
namespace {

double wrap(double a) { return std::atan2(std::sin(a), std::cos(a)); }

uint64_t splitmix(uint64_t& s) {
  uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

double unit(uint64_t& s) { return static_cast<double>(splitmix(s) >> 11) * 0x1.0p-53; }

}  // namespace

// ---- actions --------------------------------------------------------------------------------

NavActionGrid::NavActionGrid()
    : NavActionGrid({-0.15, 0.0, 0.1, 0.2, 0.3}, {-kMaxNavYawRateRadS, -kMaxNavYawRateRadS / 2, 0.0,
                                                  kMaxNavYawRateRadS / 2, kMaxNavYawRateRadS}) {}

NavActionGrid::NavActionGrid(std::vector<double> v_mps, std::vector<double> yaw_rad_s)
    : v_(std::move(v_mps)), yaw_(std::move(yaw_rad_s)) {
  if (v_.empty() || yaw_.empty() || size() < 2) {
    throw std::invalid_argument("NavActionGrid: needs at least two actions");
  }
  for (double v : v_) {
    if (!(std::abs(v) <= kMaxNavSpeedMps + 1e-9)) {
      throw std::invalid_argument(
          fmt::format("NavActionGrid: speed {} outside [-0.3, 0.3] m/s", v));
    }
  }
  for (double w : yaw_) {
    if (!(std::abs(w) <= kMaxNavYawRateRadS + 1e-9)) {
      throw std::invalid_argument(
          fmt::format("NavActionGrid: yaw rate {} outside [-pi/6, pi/6]", w));
    }
  }
}

NavActionGrid NavActionGrid::from_labels(const std::vector<double>& labels) {
  // labels are (v, yaw) for v-major, yaw-minor order: recover the two axes
  std::vector<double> v;
  std::vector<double> yaw;
  for (size_t i = 0; i + 1 < labels.size(); i += 2) {
    if (std::find(v.begin(), v.end(), labels[i]) == v.end()) v.push_back(labels[i]);
    if (std::find(yaw.begin(), yaw.end(), labels[i + 1]) == yaw.end()) yaw.push_back(labels[i + 1]);
  }
  NavActionGrid grid(v, yaw);
  if (grid.labels() != labels) {
    throw std::invalid_argument("navigation checkpoint: its actions are not a (v, yaw) grid");
  }
  return grid;
}

int NavActionGrid::nearest(double v_mps, double yaw_rad_s) const {
  int best = 0;
  double best_d = std::numeric_limits<double>::infinity();
  for (int a = 0; a < size(); ++a) {
    const double dv = (this->v_mps(a) - v_mps) / kMaxNavSpeedMps;
    const double dw = (this->yaw_rad_s(a) - yaw_rad_s) / kMaxNavYawRateRadS;
    const double d = dv * dv + dw * dw;
    if (d < best_d - 1e-12) {
      best_d = d;
      best = a;
    }
  }
  return best;
}

std::vector<double> NavActionGrid::labels() const {
  std::vector<double> out;
  for (int a = 0; a < size(); ++a) {
    out.push_back(v_mps(a));
    out.push_back(yaw_rad_s(a));
  }
  return out;
}

// ---- observations ---------------------------------------------------------------------------

std::array<float, kNavTaskDims> task_observation(const Eigen::Vector2d& goal_body_m,
                                                 double v_forward_mps) {
  auto clip = [](double x) { return static_cast<float>(std::clamp(x, -2.0, 2.0)); };
  return {clip(goal_body_m.x() / kGoalScaleM), clip(goal_body_m.y() / kGoalScaleM),
          clip(v_forward_mps / kMaxNavSpeedMps)};
}

double nav_speed_input(const Eigen::Vector3d& before, const Eigen::Vector3d& after, double dt_s) {
  if (!(dt_s > 0.0)) {
    throw std::invalid_argument(fmt::format("nav_speed_input: {} s between decisions", dt_s));
  }
  const double turned = std::remainder(after.z() - before.z(), 2.0 * M_PI);
  const double heading = before.z() + 0.5 * turned;
  const Eigen::Vector2d moved = after.head<2>() - before.head<2>();
  return (std::cos(heading) * moved.x() + std::sin(heading) * moved.y()) / dt_s;
}

namespace {
// NavMemory's lags, in decisions (13 Hz), and the distance full speed covers in each
constexpr std::array<int, 3> kMemoryLags = {13, 39, 130};
constexpr int kLongestLag = 130;
constexpr double kDecisionPeriodS = 1.0 / 13.0;
}  // namespace

std::optional<NavMemoryKind> nav_memory_for_task_dims(int task_dims) {
  for (NavMemoryKind k :
       {NavMemoryKind::kNone, NavMemoryKind::kPoses, NavMemoryKind::kMap, NavMemoryKind::kPlan}) {
    if (nav_task_dims(k) == task_dims) return k;
  }
  return std::nullopt;
}

std::string known_nav_task_dims() {
  return fmt::format(
      "{} (the paper's), {} (with memory), {} (with memory and map) and {} (with memory, map and "
      "plan)",
      nav_task_dims(NavMemoryKind::kNone), nav_task_dims(NavMemoryKind::kPoses),
      nav_task_dims(NavMemoryKind::kMap), nav_task_dims(NavMemoryKind::kPlan));
}

const char* to_string(NavMemoryKind memory) {
  switch (memory) {
    case NavMemoryKind::kNone:
      return "off";
    case NavMemoryKind::kPoses:
      return "on";
    case NavMemoryKind::kMap:
      return "map";
    case NavMemoryKind::kPlan:
      return "plan";
  }
  return "?";
}

std::optional<NavMemoryKind> parse_nav_memory(const std::string& text) {
  if (text == "off") return NavMemoryKind::kNone;
  if (text == "on") return NavMemoryKind::kPoses;
  if (text == "map") return NavMemoryKind::kMap;
  if (text == "plan") return NavMemoryKind::kPlan;
  return std::nullopt;
}

const char* to_string(NavTeacher teacher) {
  return teacher == NavTeacher::kSeen ? "seen" : "global";
}

std::optional<NavTeacher> parse_nav_teacher(const std::string& text) {
  if (text == "global") return NavTeacher::kGlobal;
  if (text == "seen") return NavTeacher::kSeen;
  return std::nullopt;
}

namespace {
// NavLocalMap's geometry
constexpr double kMapCellM = 0.1;
constexpr int kMapSide = 200;  // cells: 20 m
constexpr double kCameraForwardM = 0.23;
constexpr double kCameraHeightM = 0.32;
constexpr double kObstacleLowM = 0.07;   // above kSteppableHeightM (0.06)
constexpr double kObstacleHighM = 0.40;  // above the 0.3 m box
constexpr double kMarkRangeM = 3.0;
constexpr double kReadRangeM = 4.0;
constexpr double kFootprintRadiusM = 0.25;
constexpr int kColumnsPerRay = 4;
// write_plan grows the map's obstacles by the radius the scene grid plans for
constexpr double kPlanRadiusM = sim::kDefaultRobotRadiusM;
constexpr uint8_t kNeutral = 8;
constexpr uint8_t kMaxEvidence = 15;
constexpr int kHitEvidence = 3;
constexpr int kFreeEvidence = -1;
}  // namespace

NavLocalMap::NavLocalMap() : cells_(static_cast<size_t>(kMapSide) * kMapSide, 0) {}

void NavLocalMap::reset() {
  std::fill(cells_.begin(), cells_.end(), uint8_t{0});
  anchored_ = false;
}

int NavLocalMap::cell_index(const Eigen::Vector2d& xy_m) const {
  const Eigen::Vector2d q = (xy_m - origin_m_) / kMapCellM;
  const int ix = static_cast<int>(std::floor(q.x())) + kMapSide / 2;
  const int iy = static_cast<int>(std::floor(q.y())) + kMapSide / 2;
  if (ix < 0 || iy < 0 || ix >= kMapSide || iy >= kMapSide) return -1;
  return iy * kMapSide + ix;
}

void NavLocalMap::mark(const Eigen::Vector2d& xy_m, int evidence) {
  const int i = cell_index(xy_m);
  if (i < 0) return;
  uint8_t& c = cells_[static_cast<size_t>(i)];
  const int before = c == 0 ? kNeutral : c;
  c = static_cast<uint8_t>(std::clamp(before + evidence, 1, static_cast<int>(kMaxEvidence)));
}

int NavLocalMap::state_at(const Eigen::Vector2d& xy_m) const {
  const int i = cell_index(xy_m);
  if (i < 0) return 0;
  const uint8_t c = cells_[static_cast<size_t>(i)];
  return c == 0 ? 0 : (c > kNeutral ? 2 : 1);
}

void NavLocalMap::see(const Eigen::Vector3d& pose, const float* depth_m, int width, int height,
                      double fov_y_deg, double max_range_m) {
  if (width <= 0 || height <= 0 || !(fov_y_deg > 1.0 && fov_y_deg < 179.0)) {
    throw std::invalid_argument(fmt::format(
        "NavLocalMap: a {}x{} frame with a {} degree field of view", width, height, fov_y_deg));
  }
  if (!anchored_) {
    origin_m_ = pose.head<2>();
    anchored_ = true;
  }
  const double c = std::cos(pose.z());
  const double s = std::sin(pose.z());
  const Eigen::Vector2d camera = pose.head<2>() + kCameraForwardM * Eigen::Vector2d(c, s);
  const double f = 0.5 * height / std::tan(0.5 * fov_y_deg * M_PI / 180.0);
  const float far = static_cast<float>(max_range_m) * 0.999f;
  for (int col = kColumnsPerRay / 2; col < width; col += kColumnsPerRay) {
    const double dir_y = -(col + 0.5 - 0.5 * width) / f;
    double nearest = std::numeric_limits<double>::infinity();
    for (int row = 0; row < height; ++row) {
      const float d = depth_m[static_cast<size_t>(row) * width + col];
      if (!std::isfinite(d) || d >= far) continue;
      const double z = kCameraHeightM - d * (row + 0.5 - 0.5 * height) / f;
      if (z >= kObstacleLowM && z <= kObstacleHighM) nearest = std::min(nearest, double{d});
    }
    // along the optical axis -> along the ray in the floor plane
    const double stretch = std::sqrt(1.0 + dir_y * dir_y);
    const double hit_m = nearest * stretch;
    const double bearing = pose.z() + std::atan(dir_y);
    const Eigen::Vector2d u(std::cos(bearing), std::sin(bearing));
    const double free_to = std::min(hit_m - 0.5 * kMapCellM, kMarkRangeM);
    for (double t = 0.0; t < free_to; t += 0.5 * kMapCellM) mark(camera + t * u, kFreeEvidence);
    if (hit_m <= kMarkRangeM) mark(camera + hit_m * u, kHitEvidence);
  }
  // the robot stands where it stands
  const int reach = static_cast<int>(std::ceil(kFootprintRadiusM / kMapCellM));
  for (int dy = -reach; dy <= reach; ++dy) {
    for (int dx = -reach; dx <= reach; ++dx) {
      const Eigen::Vector2d off(dx * kMapCellM, dy * kMapCellM);
      if (off.norm() <= kFootprintRadiusM) mark(pose.head<2>() + off, kFreeEvidence);
    }
  }
}

NavLocalMap::Field NavLocalMap::field_to(const Eigen::Vector2d& goal_m,
                                         const Eigen::Vector2d& from_m, double robot_radius_m,
                                         double horizon_m) const {
  return search(goal_m, from_m, robot_radius_m, horizon_m, -1);
}

namespace {
// the octile distance between two cells in hundredths of a metre (10 along an axis, 14
// diagonally per 0.1 m cell): no way between them is shorter
uint32_t octile(int a, int b, int side) {
  const int dx = std::abs(a % side - b % side);
  const int dy = std::abs(a / side - b / side);
  return static_cast<uint32_t>(14 * std::min(dx, dy) + 10 * std::abs(dx - dy));
}
}  // namespace

NavLocalMap::Field NavLocalMap::search(const Eigen::Vector2d& goal_m, const Eigen::Vector2d& from_m,
                                       double robot_radius_m, double horizon_m,
                                       int near_cost) const {
  Field f;
  f.map_ = this;
  f.goal_m_ = goal_m;
  const int goal = anchored_ ? cell_index(goal_m) : -1;
  if (goal < 0) return f;
  const size_t n = cells_.size();
  f.blocked_.assign(n, 0);
  uint8_t* blocked = f.blocked_.data();
  // a cell is a wall when its centre lies within the radius of an occupied one: the offsets of
  // that disk, once, then stamped around every occupied cell (bounds checked near the edge only)
  const double grow = robot_radius_m;
  const int reach = static_cast<int>(std::ceil(grow / kMapCellM));
  std::vector<std::array<int, 2>> disk;
  for (int dy = -reach; dy <= reach; ++dy) {
    for (int dx = -reach; dx <= reach; ++dx) {
      if (std::hypot(dx, dy) * kMapCellM <= grow) disk.push_back({dx, dy});
    }
  }
  for (int y = 0; y < kMapSide; ++y) {
    const bool inner_y = y >= reach && y < kMapSide - reach;
    for (int x = 0; x < kMapSide; ++x) {
      const int i = y * kMapSide + x;
      if (cells_[static_cast<size_t>(i)] <= kNeutral) continue;
      if (inner_y && x >= reach && x < kMapSide - reach) {
        for (const auto& [dx, dy] : disk) blocked[i + dy * kMapSide + dx] = 1;
        continue;
      }
      for (const auto& [dx, dy] : disk) {
        const int cx = x + dx;
        const int cy = y + dy;
        if (cx >= 0 && cy >= 0 && cx < kMapSide && cy < kMapSide) blocked[cy * kMapSide + cx] = 1;
      }
    }
  }
  // where the robot stands is open whatever the map says, so the way out is always known
  for (int dy = -2; dy <= 2; ++dy) {
    for (int dx = -2; dx <= 2; ++dx) {
      const int i = cell_index(from_m + kMapCellM * Eigen::Vector2d(dx, dy));
      if (i >= 0 && std::hypot(dx, dy) <= 2.0) blocked[i] = 0;
    }
  }
  // integer octile costs (10 along an axis, 14 diagonally), so ties break the same everywhere.
  // Cells are settled in the order of their cost plus `guess`: 0 (Dijkstra), or, with
  // near_cost >= 0, how much farther than near_cost the robot's cell is. That guess never
  // exceeds the way left to any cell within near_cost of the robot, and changes by no more than
  // a step's cost from cell to cell, so those cells settle with the costs Dijkstra gives them
  // while the search leaves the rest of the map alone (A*). A step raises cost + guess by 0 to
  // 28, so 29 buckets by that sum modulo 29 order the search (Dial's queue).
  constexpr uint32_t kBuckets = 29;
  f.cost_.assign(n, Field::kUnreached);
  uint32_t* cost = f.cost_.data();
  std::array<std::vector<int>, kBuckets> bucket;
  const int robot = cell_index(from_m);
  const bool guided = near_cost >= 0 && robot >= 0;
  auto guess = [&](int i) -> uint32_t {
    if (!guided) return 0;
    const uint32_t d = octile(i, robot, kMapSide);
    return d > static_cast<uint32_t>(near_cost) ? d - static_cast<uint32_t>(near_cost) : 0;
  };
  uint32_t stop_at = Field::kUnreached;
  size_t queued = 1;
  cost[goal] = 0;
  bucket[guess(goal) % kBuckets].push_back(goal);
  // the 8 neighbours: offset in x, in y, and the step's cost
  static constexpr std::array<std::array<int, 3>, 8> kSteps = {{{-1, -1, 14},
                                                                {0, -1, 10},
                                                                {1, -1, 14},
                                                                {-1, 0, 10},
                                                                {1, 0, 10},
                                                                {-1, 1, 14},
                                                                {0, 1, 10},
                                                                {1, 1, 14}}};
  for (uint32_t key = guess(goal); queued > 0 && key <= stop_at; ++key) {
    std::vector<int>& now = bucket[key % kBuckets];
    // guided, a step straight toward the robot keeps cost + guess: such a cell joins the bucket
    // being read, and is read in this pass (by index: the vector may grow meanwhile)
    for (size_t q = 0; q < now.size(); ++q) {
      const int i = now[q];
      --queued;
      const uint32_t c = cost[i];
      if (c + guess(i) != key) continue;  // queued again since at a lower cost
      if (i == robot && std::isfinite(horizon_m)) {
        stop_at = c + static_cast<uint32_t>(std::ceil(horizon_m / (0.1 * kMapCellM)));
      }
      const int x = i % kMapSide;
      const int y = i / kMapSide;
      const bool inner = x > 0 && y > 0 && x < kMapSide - 1 && y < kMapSide - 1;
      for (const auto& [dx, dy, step] : kSteps) {
        if (!inner) {
          const int nx = x + dx;
          const int ny = y + dy;
          if (nx < 0 || ny < 0 || nx >= kMapSide || ny >= kMapSide) continue;
        }
        const int j = i + dy * kMapSide + dx;
        if (blocked[j]) continue;
        // diagonally only between two open cells: no cutting a wall's corner
        if (dx != 0 && dy != 0 && (blocked[i + dx] || blocked[i + dy * kMapSide])) continue;
        const uint32_t nc = c + static_cast<uint32_t>(step);
        if (nc < cost[j]) {
          cost[j] = nc;
          bucket[(nc + guess(j)) % kBuckets].push_back(j);
          ++queued;
        }
      }
    }
    now.clear();
  }
  // a cell the search stopped before settling may hold a cost that is not yet its own; guided,
  // so may one farther than near_cost from the robot, whatever its cost (see distance_m)
  f.settled_up_to_ = stop_at;
  if (guided) {
    f.near_cell_ = robot;
    f.near_cost_ = static_cast<uint32_t>(near_cost);
  }
  return f;
}

double NavLocalMap::Field::distance_m(const Eigen::Vector2d& xy_m) const {
  if (!valid()) return std::numeric_limits<double>::infinity();
  const int i = map_->cell_index(xy_m);
  if (i < 0) return std::numeric_limits<double>::infinity();
  const uint32_t c = cost_[static_cast<size_t>(i)];
  if (c == kUnreached || c > settled_up_to_) return std::numeric_limits<double>::infinity();
  if (near_cell_ >= 0 && octile(i, near_cell_, kMapSide) > near_cost_) {
    return std::numeric_limits<double>::infinity();  // a guided search's field ends there
  }
  // metres as a float, as the field has always held them
  const double d = static_cast<float>(c * (0.1 * kMapCellM));
  // from the cell's centre on: smooth enough for choosing among bearings 0.6 m away
  const Eigen::Vector2d q = (xy_m - map_->origin_m_) / kMapCellM;
  const Eigen::Vector2d centre(std::floor(q.x()) + 0.5, std::floor(q.y()) + 0.5);
  return d + (q - centre).norm() * kMapCellM;
}

bool NavLocalMap::Field::free_at(const Eigen::Vector2d& xy_m) const {
  if (!valid()) return false;
  const int i = map_->cell_index(xy_m);
  return i >= 0 && blocked_[static_cast<size_t>(i)] == 0;
}

void NavLocalMap::write_plan(const Eigen::Vector3d& pose, const Eigen::Vector2d& goal_m,
                             float* out) const {
  constexpr double kSectorRad = 2.0 * M_PI / kSectors;
  constexpr double kProbeM = 0.5;
  const Eigen::Vector2d at = pose.head<2>();
  const double straight = (goal_m - at).norm();
  // a probe can gain at most kProbeM, so the search need not go farther than that past the
  // robot; and only the robot's and the probes' cells are read, so it goes toward them only
  uint32_t near_cost = 0;
  const int robot = cell_index(at);
  for (int k = 0; k < kSectors && robot >= 0; ++k) {
    const double bearing = pose.z() + k * kSectorRad;
    const int probe =
        cell_index(at + kProbeM * Eigen::Vector2d(std::cos(bearing), std::sin(bearing)));
    if (probe >= 0) near_cost = std::max(near_cost, octile(probe, robot, kMapSide));
  }
  const Field field = search(goal_m, at, kPlanRadiusM, kProbeM + 0.1, static_cast<int>(near_cost));
  const double here = field.distance_m(at);
  const bool known = std::isfinite(here);
  for (int k = 0; k < kSectors; ++k) {
    const double bearing = pose.z() + k * kSectorRad;
    const Eigen::Vector2d probe =
        at + kProbeM * Eigen::Vector2d(std::cos(bearing), std::sin(bearing));
    const double there = known ? field.distance_m(probe) : (goal_m - probe).norm();
    const double gain = std::isfinite(there) ? (known ? here : straight) - there : -kProbeM;
    out[k] = static_cast<float>(std::clamp(gain / kProbeM, -1.0, 1.0));
  }
  out[kSectors] =
      static_cast<float>(known ? std::clamp((here - straight) / kGoalScaleM, 0.0, 1.0) : 0.0);
}

void NavLocalMap::write(const Eigen::Vector3d& pose, float* out) const {
  constexpr double kSectorRad = 2.0 * M_PI / kSectors;
  constexpr double kStepM = 0.05;
  for (int k = 0; k < kSectors; ++k) {
    double occupied = kReadRangeM;
    double free_run = 0.0;
    for (int r = -1; r <= 1; ++r) {
      const double bearing = pose.z() + (k + r / 3.0) * kSectorRad;
      const Eigen::Vector2d u(std::cos(bearing), std::sin(bearing));
      bool run_open = true;
      double run = 0.0;
      for (double t = 0.0; t <= kReadRangeM; t += kStepM) {
        const int state = anchored_ ? state_at(pose.head<2>() + t * u) : 0;
        if (state == 2) {
          occupied = std::min(occupied, t);
          break;
        }
        if (state != 1) run_open = false;
        if (run_open) run = t;
      }
      free_run = std::max(free_run, run);
    }
    out[2 * k] = static_cast<float>(std::min(occupied, kReadRangeM) / kReadRangeM);
    out[2 * k + 1] = static_cast<float>(std::min(free_run, kReadRangeM) / kReadRangeM);
  }
}

void NavMemory::see(const Eigen::Vector3d& pose, const float* depth_m, int width, int height,
                    double fov_y_deg, double max_range_m) {
  if (seen_at_ == recorded_) return;
  map_.see(pose, depth_m, width, height, fov_y_deg, max_range_m);
  seen_at_ = recorded_;
}

void NavMemory::reset() {
  map_.reset();
  seen_at_ = -1;
  poses_.clear();
  next_ = 0;
  recorded_ = 0;
  last_command_.setZero();
  command_before_.setZero();
}

void NavMemory::record(const Eigen::Vector3d& pose, double v_mps, double yaw_rad_s) {
  if (poses_.size() < static_cast<size_t>(kLongestLag)) {
    poses_.push_back(pose);
  } else {
    poses_[next_] = pose;
  }
  next_ = (next_ + 1) % static_cast<size_t>(kLongestLag);
  ++recorded_;
  command_before_ = last_command_;
  last_command_ = {v_mps / kMaxNavSpeedMps, yaw_rad_s / kMaxNavYawRateRadS};
}

void NavMemory::write(const Eigen::Vector3d& pose, float* out) const {
  auto clip = [](double x) { return static_cast<float>(std::clamp(x, -2.0, 2.0)); };
  out[0] = clip(last_command_.x());
  out[1] = clip(last_command_.y());
  out[2] = clip(command_before_.x());
  out[3] = clip(command_before_.y());
  const double c = std::cos(pose.z());
  const double s = std::sin(pose.z());
  const size_t held = poses_.size();
  for (size_t k = 0; k < kMemoryLags.size(); ++k) {
    Eigen::Vector2d rel = Eigen::Vector2d::Zero();
    if (held > 0) {
      // the pose `lag` decisions ago, or the oldest one held; the newest is at next_ - 1 (the
      // ring has not wrapped while held < kLongestLag, and then next_ == held)
      const size_t back = std::min(static_cast<size_t>(kMemoryLags[k]), held);
      const size_t at =
          (next_ + static_cast<size_t>(kLongestLag) - back) % static_cast<size_t>(kLongestLag);
      rel = poses_[at].head<2>() - pose.head<2>();
    }
    const double scale = kMaxNavSpeedMps * kDecisionPeriodS * kMemoryLags[k];
    out[4 + 2 * k] = clip((c * rel.x() + s * rel.y()) / scale);
    out[5 + 2 * k] = clip((-s * rel.x() + c * rel.y()) / scale);
  }
}

void NavMemory::write_task(NavMemoryKind kind, const Eigen::Vector3d& pose,
                           const Eigen::Vector2d& goal_m, float* out) const {
  if (kind == NavMemoryKind::kNone) return;
  write(pose, out);
  if (!nav_memory_draws_map(kind)) return;
  map_.write(pose, out + kNavMemoryDims);
  if (kind == NavMemoryKind::kPlan)
    map_.write_plan(pose, goal_m, out + kNavMemoryDims + kNavMapDims);
}

void depth_observation(const float* frame, int side_in, int side_out, float* out) {
  if (side_out <= 0 || side_in % side_out != 0) {
    throw std::invalid_argument(
        fmt::format("depth frame {} px cannot be averaged down to {} px", side_in, side_out));
  }
  const int k = side_in / side_out;
  const float inv = 1.0f / static_cast<float>(k * k * kDepthFarM);
  for (int r = 0; r < side_out; ++r) {
    for (int c = 0; c < side_out; ++c) {
      float sum = 0.0f;
      for (int i = 0; i < k; ++i) {
        const float* row = frame + static_cast<size_t>(r * k + i) * side_in + c * k;
        for (int j = 0; j < k; ++j) {
          const float d = row[j];
          sum += std::isfinite(d) ? std::clamp(d, 0.0f, static_cast<float>(kDepthFarM))
                                  : static_cast<float>(kDepthFarM);
        }
      }
      out[r * side_out + c] = sum * inv;
    }
  }
}

double geodesic_distance(const sim::GeodesicField& field, const sim::OccupancyGrid& grid,
                         const Eigen::Vector2d& p_m) {
  const double d = field.distance_m(p_m);
  if (std::isfinite(d)) return d;
  const auto cell = grid.cell_at(p_m);
  if (!cell) return std::numeric_limits<double>::infinity();
  const double res = grid.resolution_m();
  const int reach = static_cast<int>(std::ceil(0.5 / res));
  double best = std::numeric_limits<double>::infinity();
  for (int dy = -reach; dy <= reach; ++dy) {
    for (int dx = -reach; dx <= reach; ++dx) {
      const Eigen::Vector2i c = *cell + Eigen::Vector2i(dx, dy);
      if (!grid.free_cell(c)) continue;
      const Eigen::Vector2d q = grid.cell_centre_m(c);
      const double dq = field.distance_m(q);
      if (std::isfinite(dq)) best = std::min(best, dq + (q - p_m).norm());
    }
  }
  return best;
}

namespace {

// The planner's heading and action, over whatever it knows: `distance` to the goal and
// `free` for the robot's centre (the scene's grid, or the camera's map for NavTeacher::kSeen).
template <class Distance, class Free>
double expert_heading(const Eigen::Vector2d& goal_m, const Eigen::Vector2d& p_m, double yaw_rad,
                      const Distance& distance, const Free& free) {
  const Eigen::Vector2d to_goal = goal_m - p_m;
  double heading = std::atan2(to_goal.y(), to_goal.x());
  if (to_goal.norm() > 0.6) {
    // the free point 0.6 m away, on 48 bearings, with the smallest geodesic distance
    double best = std::numeric_limits<double>::infinity();
    const bool here_free = free(p_m);
    for (int k = 0; k < 48; ++k) {
      const double a = 2.0 * M_PI * k / 48.0;
      const Eigen::Vector2d dir(std::cos(a), std::sin(a));
      bool clear = true;
      for (double r = 0.15; r <= 0.6 + 1e-9; r += 0.15) {
        if (!free(p_m + r * dir) && here_free) clear = false;
      }
      if (!clear) continue;
      const double d = distance(p_m + 0.6 * dir);
      // prefer the current heading among near ties, so the planner does not dither
      const double cost = d + 0.02 * std::abs(wrap(a - yaw_rad));
      if (cost < best) {
        best = cost;
        heading = a;
      }
    }
  }
  return heading;
}

int expert_action_for(double heading, double yaw_rad, const NavActionGrid& actions) {
  const double err = wrap(heading - yaw_rad);
  const double yaw_rate = std::clamp(2.0 * err, -kMaxNavYawRateRadS, kMaxNavYawRateRadS);
  const double v = std::abs(err) < 0.3 ? kMaxNavSpeedMps : std::abs(err) < 0.7 ? 0.1 : 0.0;
  return actions.nearest(v, yaw_rate);
}

}  // namespace

double expert_heading(const sim::GeodesicField& field, const sim::OccupancyGrid& grid,
                      const Eigen::Vector2d& p_m, double yaw_rad) {
  return expert_heading(
      field.goal_m(), p_m, yaw_rad, [&](const Eigen::Vector2d& q) { return field.distance_m(q); },
      [&](const Eigen::Vector2d& q) { return grid.free_at(q); });
}

int expert_action(const sim::GeodesicField& field, const sim::OccupancyGrid& grid,
                  const Eigen::Vector2d& p_m, double yaw_rad, const NavActionGrid& actions) {
  return expert_action_for(expert_heading(field, grid, p_m, yaw_rad), yaw_rad, actions);
}

double spl(bool success, double shortest_m, double taken_m) {
  if (!success) return 0.0;
  return shortest_m / std::max(shortest_m, taken_m);
}

// ---- environment ----------------------------------------------------------------------------

uint64_t draw_training_scene_seed(uint64_t& state, uint64_t first, uint64_t count) {
  for (;;) {
    const uint64_t seed = first + splitmix(state) % std::max<uint64_t>(1, count);
    // a range holding nothing else would loop for ever: then only the test seeds are kept out
    const bool held_out_range =
        seed >= kNavHeldOutSeedFirst && seed < kNavHeldOutSeedEnd &&
        (first < kNavHeldOutSeedFirst || first + count > kNavHeldOutSeedEnd);
    if (held_out_range) continue;
    if (std::find(sim::kTestSeeds.begin(), sim::kTestSeeds.end(), seed) == sim::kTestSeeds.end()) {
      return seed;
    }
  }
}

NavStep score_nav_step(const NavRewardConfig& w, double d_m, double* d_prev_m,
                       const Eigen::Vector2d& after, const Eigen::Vector2d& goal, int collisions,
                       bool blocked, int steps, int max_steps) {
  NavStep out;
  out.collisions = collisions;
  out.blocked = blocked;
  double r = w.potential_weight * (d_m - *d_prev_m) + w.collision_weight * collisions;
  if (blocked) r += w.blocked_penalty;
  *d_prev_m = d_m;
  if ((after - goal).norm() <= kSuccessRadiusM) {
    out.success = true;
    out.done = true;
    r += w.success_reward;
  } else if (steps >= max_steps) {
    out.timeout = true;
    out.done = true;
  }
  out.reward = static_cast<float>(r);
  return out;
}

// scenes drawn at most to find one whose start leaves a box with a margin free
constexpr int kStartRedraws = 20;

NavEnv::NavEnv(const NavEnvConfig& config, uint64_t seed, uint64_t first_scene_seed,
               uint64_t scene_seed_count)
    : config_(config),
      rng_state_(seed),
      first_scene_seed_(first_scene_seed),
      scene_seed_count_(std::max<uint64_t>(1, scene_seed_count)) {
  if (config.substeps < 1 || !(config.action_period_s > 0.0) || config.max_steps < 1) {
    throw std::invalid_argument(
        "NavEnvConfig: substeps, action_period_s and max_steps must be > 0");
  }
  sim::SimConfig sc;
  sc.robot = sim::RobotKind::kAbstract;
  sc.physics.step_s = config.action_period_s / config.substeps;
  sc.front.noise_sigma = config.depth_noise;
  if (!(config.box_margin_m >= 0.0 && config.box_margin_m <= 0.2)) {
    throw std::invalid_argument(
        fmt::format("NavEnvConfig: box_margin_m {} is outside [0, 0.2]", config.box_margin_m));
  }
  sc.abstract_size_m.x() += 2.0 * config.box_margin_m;
  sc.abstract_size_m.y() += 2.0 * config.box_margin_m;
  world_ = std::make_unique<sim::SimWorld>(sc, std::nullopt);
  const auto& in = sc.front.intrinsics;
  if (in.width != in.height || in.width % config.depth_size != 0) {
    throw std::invalid_argument(
        fmt::format("NavEnvConfig: depth_size {} must divide the {}x{} "
                    "front frame",
                    config.depth_size, in.width, in.height));
  }
  frame_.resize(static_cast<size_t>(in.width) * in.height);
}

NavEnv::~NavEnv() = default;

void NavEnv::reset(const std::optional<sim::Scene>& scene, std::optional<uint64_t> noise_seed) {
  auto draw = [&] {
    scene_seed_ = draw_training_scene_seed(rng_state_, first_scene_seed_, scene_seed_count_);
    sim::GeneratorOptions opt;
    opt.seed = scene_seed_;
    opt.dynamic = unit(rng_state_) < config_.dynamic_share;
    opt.move_target = opt.dynamic && unit(rng_state_) < config_.moving_target_share;
    // a wider box needs wider ways: the grid the reward's geodesic and the planner use is
    // inflated by the margin too
    opt.robot_radius_m += config_.box_margin_m;
    return sim::generate_scene(opt);
  };
  sim::Scene s;
  if (scene) {
    s = *scene;
    scene_seed_ = s.seed;
  } else {
    s = draw();
  }
  world_->reset(s, noise_seed ? *noise_seed : splitmix(rng_state_));
  // The generator keeps the paper's box free at its start, whatever its heading; a wider one
  // can start against an obstacle, blocked for good. Such a draw is replaced (a given scene is
  // used as it is).
  for (int redraw = 0; !scene && config_.box_margin_m > 0.0 && redraw < kStartRedraws &&
                       world_->abstract_probe(pose()) != 0;
       ++redraw) {
    s = draw();
    world_->reset(s, splitmix(rng_state_));
  }
  goal_m_ = world_->goal_m();
  rebuild_field();
  steps_ = 0;
  path_m_ = 0.0;
  v_now_mps_ = 0.0;
  memory_.reset();
  const Eigen::Vector2d p = world_->ground_truth().world_from_body.translation().head<2>();
  d_prev_m_ = geodesic_distance(*field_, world_->occupancy(), p);
  d_start_m_ = s.geodesic_m > 0.0 ? s.geodesic_m : d_prev_m_;
}

void NavEnv::rebuild_field() {
  field_ = std::make_unique<sim::GeodesicField>(world_->occupancy().geodesic_field(goal_m_));
  rebuild_expert_field();
}

void NavEnv::rebuild_expert_field() {
  sim::Scene s = world_->scene();
  for (auto& o : s.objects) o.steppable = false;
  expert_grid_ = std::make_unique<sim::OccupancyGrid>(s);
  expert_field_ = std::make_unique<sim::GeodesicField>(expert_grid_->geodesic_field(goal_m_));
  const Eigen::Vector2d p = pose().head<2>();
  if (!std::isfinite(geodesic_distance(*expert_field_, *expert_grid_, p))) {
    expert_grid_.reset();  // the small objects close the way: the planner steps over them
    expert_field_.reset();
  }
}

Eigen::Vector3d NavEnv::pose() const {
  const auto t = world_->ground_truth().world_from_body;
  return {t.translation().x(), t.translation().y(), std::atan2(t.linear()(1, 0), t.linear()(0, 0))};
}

void NavEnv::send(int action, const NavActionGrid& actions) {
  if (action < 0 || action >= actions.size()) {
    throw std::out_of_range(
        fmt::format("navigation action {} outside 0..{}", action, actions.size() - 1));
  }
  pending_action_ = action;
  pending_actions_ = &actions;
  memory_.record(pose(), actions.v_mps(action), actions.yaw_rad_s(action));
}

NavStep NavEnv::receive() {
  if (pending_actions_ == nullptr) throw std::logic_error("NavEnv::receive without send");
  const NavActionGrid& actions = *pending_actions_;
  const int action = pending_action_;
  pending_actions_ = nullptr;
  const double v = actions.v_mps(action);
  world_->set_com_command(v, actions.yaw_rad_s(action));
  std::vector<std::string> touched;
  const Eigen::Vector3d pose_before = pose();
  const Eigen::Vector2d before = pose_before.head<2>();
  for (int k = 0; k < config_.substeps; ++k) {
    const sim::StepResult r = world_->step();
    for (const auto& c : r.collisions) {
      if (std::find(touched.begin(), touched.end(), c.other) == touched.end()) {
        touched.push_back(c.other);
      }
    }
    if (r.target_moved) {
      goal_m_ = world_->goal_m();
      rebuild_field();
      d_prev_m_ = geodesic_distance(*field_, world_->occupancy(), pose().head<2>());
    } else if (r.objects_moved) {
      rebuild_expert_field();
    }
  }
  const Eigen::Vector2d after = pose().head<2>();
  const double moved = (after - before).norm();
  path_m_ += moved;
  v_now_mps_ = nav_speed_input(pose_before, pose(), config_.action_period_s);
  const bool blocked = std::abs(v) > 1e-6 && moved < 0.25 * std::abs(v) * config_.action_period_s;
  ++steps_;
  double d = geodesic_distance(*field_, world_->occupancy(), after);
  if (!std::isfinite(d)) d = d_prev_m_ + moved;  // off the map: no gain
  return score_nav_step(config_.reward, d, &d_prev_m_, after, goal_m_,
                        static_cast<int>(touched.size()), blocked, steps_, config_.max_steps);
}

double NavEnv::geodesic_at(const Eigen::Vector2d& p_m) const {
  return geodesic_distance(*field_, world_->occupancy(), p_m);
}

void NavEnv::observe(float* depth, float* task) {
  world_->render_front(frame_.data());
  const int side = world_->config().front.intrinsics.width;
  depth_observation(frame_.data(), side, config_.depth_size, depth);
  const Eigen::Vector3d p = pose();
  const Eigen::Vector2d rel = goal_m_ - p.head<2>();
  const Eigen::Vector2d body(std::cos(p.z()) * rel.x() + std::sin(p.z()) * rel.y(),
                             -std::sin(p.z()) * rel.x() + std::cos(p.z()) * rel.y());
  const auto t = task_observation(body, v_now_mps_);
  std::copy(t.begin(), t.end(), task);
  if (nav_memory_draws_map(config_.memory) || config_.teacher == NavTeacher::kSeen) {
    const sim::CameraIntrinsics& in = world_->config().front.intrinsics;
    memory_.see(p, frame_.data(), in.width, in.height, in.fov_y_deg, in.max_range_m);
  }
  memory_.write_task(config_.memory, p, goal_m_, task + kNavTaskDims);
}

int NavEnv::expert(const NavActionGrid& actions) const {
  return expert_at(pose(), actions,
                   config_.teacher == NavTeacher::kSeen ? &memory_.map() : nullptr);
}

int NavEnv::expert_at(const Eigen::Vector3d& p, const NavActionGrid& actions,
                      const NavLocalMap* seen) const {
  const bool avoid_small = expert_field_ != nullptr;
  const sim::GeodesicField& field = avoid_small ? *expert_field_ : *field_;
  const sim::OccupancyGrid& grid = avoid_small ? *expert_grid_ : world_->occupancy();
  std::optional<NavLocalMap::Field> seen_field;
  if (seen != nullptr) {
    seen_field = seen->field_to(goal_m_, p.head<2>(), grid.robot_radius_m());
    // the goal off the map (20 m around the start) or walled off as far as the map knows:
    // what the robot sees is wrong about the way, so the scene's grid decides this once
    if (!seen_field->valid() || !std::isfinite(seen_field->distance_m(p.head<2>()))) {
      seen_field.reset();
    }
  }
  // geodesic metres from a point, on what the planner knows
  auto known_distance = [&](const Eigen::Vector2d& q) {
    return seen_field ? seen_field->distance_m(q) : geodesic_distance(field, grid, q);
  };
  const double heading =
      seen_field ? expert_heading(
                       goal_m_, p.head<2>(), p.z(),
                       [&](const Eigen::Vector2d& q) { return seen_field->distance_m(q); },
                       [&](const Eigen::Vector2d& q) { return seen_field->free_at(q); })
                 : expert_heading(field, grid, p.head<2>(), p.z());
  const int preferred = expert_action_for(heading, p.z(), actions);
  if (!config_.expert_lookahead) return preferred;
  // The grid plans for a disc; the box is 0.485 m long and a move that touches what it cannot
  // step over is undone whole, turn included. So each action is held for kHorizonS and the
  // box swept along it: the preferred action when that is clear, else the clear action whose
  // end is nearest the goal (geodesic) and best turned towards the planner's heading. Small
  // objects count as obstacles while the planner's own map avoids them.
  constexpr double kHorizonS = 0.8;
  constexpr int kProbes = 16;
  const int here = world_->abstract_probe(p);
  // the camera's map holds nothing the box steps over, so that planner steps over it too
  const int allowed = avoid_small && !seen_field ? std::min(here, 1) : 1;
  auto sweep = [&](int a, Eigen::Vector3d* end) {
    Eigen::Vector3d q = p;
    const double dt = kHorizonS / kProbes;
    for (int i = 0; i < kProbes; ++i) {
      q.z() += actions.yaw_rad_s(a) * dt;
      q.x() += actions.v_mps(a) * dt * std::cos(q.z());
      q.y() += actions.v_mps(a) * dt * std::sin(q.z());
      if (world_->abstract_probe(q) > allowed) return false;
    }
    *end = q;
    return true;
  };
  Eigen::Vector3d end;
  if (sweep(preferred, &end)) return preferred;
  int best = preferred;
  double best_cost = std::numeric_limits<double>::infinity();
  for (int a = 0; a < actions.size(); ++a) {
    if (a == preferred || !sweep(a, &end)) continue;
    // standing still changes nothing the planner knows, so it would be chosen again and again
    if (seen_field && actions.v_mps(a) == 0.0 && actions.yaw_rad_s(a) == 0.0) continue;
    double d = known_distance(end.head<2>());
    if (!std::isfinite(d) && !seen_field) {
      d = geodesic_distance(*field_, world_->occupancy(), end.head<2>());
    }
    if (!std::isfinite(d)) continue;
    const double cost = d + 0.15 * std::abs(wrap(heading - end.z()));
    if (cost < best_cost) {
      best_cost = cost;
      best = a;
    }
  }
  return best;
}

const sim::Scene& NavEnv::scene() const { return world_->scene(); }

}  // namespace quadnav::perception

// Procedural indoor scenes: rooms and doorways, furniture, small objects, start, goal, movers.

#include "quadnav/sim/scene_generator.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "quadnav/sim/occupancy.hpp"

namespace quadnav::sim {
namespace {

// floor and walls; the layout is drawn in whole centimetres so that wall edges, centres and
// doorways are exact in the file
constexpr int kMinFloorSideDm = 70;  // floor sides 7-10 m
constexpr int kMaxFloorSideDm = 100;
constexpr double kDecimetresPerMetre = 10.0;
constexpr double kCentimetresPerMetre = 100.0;
constexpr double kWallThicknessM = 0.1;
constexpr double kWallHeightM = 1.0;
constexpr int kMinInteriorWalls = 1;
constexpr int kMaxInteriorWalls = 3;
// an interior wall sits in the middle of the span it splits, so every room is >= 2.3 m deep
constexpr double kWallMinFraction = 0.35;
constexpr double kWallMaxFraction = 0.65;
constexpr double kMinDoorwayWidthM = 0.9;
constexpr double kMaxDoorwayWidthM = 1.2;
constexpr double kDoorJambM = 0.3;  // wall kept between a doorway and a wall end or junction
constexpr double kDoorwayKeepOutDepthM = 0.9;  // kept clear of furniture on both sides
constexpr double kDoorwayKeepOutSideM = 0.2;   // and this far beyond each jamb
constexpr int kDoorwayTries = 50;

// furniture; sofa and cabinet sizes from the paper
constexpr std::array<double, 3> kSofaSizeM = {0.8, 0.4, 0.4};
constexpr std::array<double, 3> kCabinetSizeM = {0.8, 0.4, 1.0};
constexpr double kChairSeatSideM = 0.45;
constexpr double kChairSeatTopM = 0.45;
constexpr double kChairSeatThicknessM = 0.05;
constexpr double kChairLegDiameterM = 0.03;
constexpr double kChairBackHeightM = 0.45;
constexpr double kChairBackThicknessM = 0.04;
constexpr double kDeskLengthM = 1.2;
constexpr double kDeskDepthM = 0.6;
constexpr double kDeskTopM = 0.75;
constexpr double kDeskTopThicknessM = 0.04;
constexpr double kDeskLegDiameterM = 0.05;
constexpr double kFurnitureGapM = 0.05;  // between pieces, and from walls
constexpr int kFurniturePlacementTries = 60;
constexpr int kQuarterTurns = 4;

// gray albedo: every group (a wall, a piece, a small object, a person) gets its own value in
// whole hundredths, within kAlbedoSpread of its kind's and far enough from the floor to stand out
constexpr double kAlbedoSteps = 100.0;
constexpr double kAlbedoSpread = 0.05;
constexpr double kMinFloorContrast = 0.15;
constexpr double kWallAlbedo = 0.80;  // painted plaster
constexpr double kSofaAlbedo = 0.60;
constexpr double kChairAlbedo = 0.12;  // dark wood
constexpr double kDeskAlbedo = 0.70;
constexpr double kCabinetAlbedo = 0.52;
constexpr double kPersonAlbedo = 0.55;

// the mini cheetah's collision box; at the start it may have to turn on the spot
constexpr double kRobotLengthM = 0.485;
constexpr double kRobotWidthM = 0.275;
constexpr int kStartTries = 20;
constexpr int kGoalTries = 60;

// small objects
constexpr int kCorridorObjects = 4;           // of the five, along the start-goal path
constexpr double kCorridorHalfWidthM = 0.25;  // their offset from the path
constexpr double kSmallClearOfStartM = 0.8;   // the robot does not start against one
constexpr double kSmallClearOfGoalM = 0.5;
constexpr double kSmallObjectGapM = 0.1;
constexpr double kLyingChance = 0.5;
constexpr int kSmallObjectSetTries = 20;
constexpr int kSmallObjectPositionTries = 50;

// movers: people crossing the start-goal path
constexpr int kMinMovers = 1;
constexpr int kMaxMovers = 2;
constexpr double kMoverMinPathFraction = 0.3;  // where along the path they cross it
constexpr double kMoverMaxPathFraction = 0.7;
constexpr double kMinMoverHalfSpanM = 0.5;  // how far they walk to either side of it
constexpr double kMaxMoverHalfSpanM = 2.0;
constexpr double kMoverClearOfStartM = 1.0;
constexpr double kMoverSeparationM = 1.0;  // between the points where two people cross
constexpr int kMoverTries = 30;

/// A YCB object as it lies on the floor; a zero size means it cannot take that pose.
struct SmallObjectModel {
  std::string_view name;
  Shape shape;
  std::array<double, 3> standing_size_m;
  std::array<double, 3> lying_size_m;  // resting on its thinnest side
  double albedo;
  double mass_kg;  // as a loose object (loosen_small_objects)
};

// sizes and masses from the YCB object set; boxes are (depth, width, height) standing
constexpr std::array<SmallObjectModel, 7> kSmallObjectModels = {{
    {"cracker_box", Shape::kBox, {0.060, 0.158, 0.210}, {0.210, 0.158, 0.060}, 0.62, 0.411},
    {"sugar_box", Shape::kBox, {0.038, 0.089, 0.175}, {0.175, 0.089, 0.038}, 0.85, 0.514},
    {"soup_can", Shape::kCylinder, {0.066, 0.066, 0.101}, {}, 0.58, 0.349},
    {"mustard_bottle", Shape::kBox, {0.050, 0.085, 0.175}, {0.175, 0.085, 0.050}, 0.74, 0.603},
    {"banana", Shape::kBox, {}, {0.190, 0.036, 0.036}, 0.68, 0.066},
    {"mug", Shape::kCylinder, {0.080, 0.080, 0.082}, {}, 0.18, 0.118},
    {"foam_brick", Shape::kBox, {0.050, 0.050, 0.075}, {0.050, 0.075, 0.050}, 0.10, 0.028},
}};

double stored(double value) {
  return std::round(value * kStoredStepsPerUnit) / kStoredStepsPerUnit;
}

Eigen::Vector2d stored(const Eigen::Vector2d& v) { return {stored(v.x()), stored(v.y())}; }

Eigen::Vector3d to_vector(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }

/// Whole centimetres uniform in [lo_m, hi_m] (lo_m when the range holds none).
double centimetres(SceneRng& rng, double lo_m, double hi_m) {
  // 0.9 m is 90.00000000000001 cm in doubles: that is still 90 cm
  constexpr double kRoundingSlack = 1e-9;
  const int lo = static_cast<int>(std::ceil(lo_m * kCentimetresPerMetre - kRoundingSlack));
  const int hi = static_cast<int>(std::floor(hi_m * kCentimetresPerMetre + kRoundingSlack));
  return rng.uniform_int(lo, std::max(lo, hi)) / kCentimetresPerMetre;
}

/// An axis-aligned rectangle on the floor.
struct Rect {
  Eigen::Vector2d min_m;
  Eigen::Vector2d max_m;

  bool overlaps(const Rect& other) const {
    return (min_m.array() < other.max_m.array()).all() &&
           (other.min_m.array() < max_m.array()).all();
  }
  bool contains(const Rect& other) const {
    return (min_m.array() <= other.min_m.array()).all() &&
           (other.max_m.array() <= max_m.array()).all();
  }
  bool contains(const Eigen::Vector2d& p) const {
    return (min_m.array() <= p.array()).all() && (p.array() <= max_m.array()).all();
  }
  Rect grown(double margin_m) const { return {min_m.array() - margin_m, max_m.array() + margin_m}; }
};

Rect rect_around(const Eigen::Vector2d& centre_m, const Eigen::Vector2d& size_m) {
  return {centre_m - 0.5 * size_m, centre_m + 0.5 * size_m};
}

/// A point uniform in `r`, rounded to the stored resolution.
Eigen::Vector2d uniform_in(SceneRng& rng, const Rect& r) {
  // two statements: the order in which function arguments are evaluated is unspecified, and
  // compilers differ, so two draws must never be arguments of one call
  const double x_m = rng.uniform(r.min_m.x(), r.max_m.x());
  const double y_m = rng.uniform(r.min_m.y(), r.max_m.y());
  return {stored(x_m), stored(y_m)};
}

/// Picks distinct albedos for the groups of one scene.
class AlbedoPicker final {
 public:
  /// `reuse`: once every value near a base is taken, values are given again (a straight path
  /// with more objects than distinct values; a room's counts never get there).
  explicit AlbedoPicker(float floor_albedo, bool reuse = false)
      : floor_(floor_albedo), reuse_(reuse) {}

  float pick(SceneRng& rng, double base) {
    std::vector<int> candidates;
    const int lo = static_cast<int>(std::lround((base - kAlbedoSpread) * kAlbedoSteps));
    const int hi = static_cast<int>(std::lround((base + kAlbedoSpread) * kAlbedoSteps));
    for (int pass = 0; pass < (reuse_ ? 2 : 1) && candidates.empty(); ++pass) {
      for (int step = std::max(lo, 0); step <= std::min(hi, static_cast<int>(kAlbedoSteps));
           ++step) {
        const double albedo = step / kAlbedoSteps;
        if ((pass == 1 || used_.count(step) == 0) &&
            std::abs(albedo - floor_) >= kMinFloorContrast) {
          candidates.push_back(step);
        }
      }
    }
    // the counts of walls and pieces keep every kind well below the values in its range
    if (candidates.empty()) {
      throw std::logic_error(fmt::format("generate_scene: no unused albedo left near {}", base));
    }
    const int step = candidates[rng.uniform_int(0, static_cast<int>(candidates.size()) - 1)];
    used_.insert(step);
    return static_cast<float>(step / kAlbedoSteps);
  }

 private:
  double floor_;
  bool reuse_;
  std::set<int> used_;
};

SceneObject make_object(std::string name, std::string group, std::string kind, Shape shape,
                        const Eigen::Vector3d& size_m, const Eigen::Vector3d& position_m,
                        double yaw_rad, float albedo) {
  SceneObject object;
  object.name = std::move(name);
  object.group = std::move(group);
  object.kind = std::move(kind);
  object.shape = shape;
  object.size_m = {stored(size_m.x()), stored(size_m.y()), stored(size_m.z())};
  object.position_m = {stored(position_m.x()), stored(position_m.y()), stored(position_m.z())};
  object.yaw_rad = yaw_rad;
  object.albedo = albedo;
  return object;
}

/// The walls, and the rectangles furniture keeps out of.
struct Layout {
  Eigen::Vector2d size_m;
  Rect interior;  // inside the outer walls
  std::vector<SceneObject> walls;
  std::vector<Rect> wall_rects;
  std::vector<Rect> doorways;  // the keep-out zone around each doorway
};

/// A straight wall along axis `along` (0: x, 1: y) at `across_m` on the other axis.
struct WallLine {
  int along = 0;
  double across_m = 0.0;
  double lo_m = 0.0;  // its ends along `along`
  double hi_m = 0.0;
};

class LayoutBuilder final {
 public:
  LayoutBuilder(SceneRng& rng, AlbedoPicker& albedos) : rng_(rng), albedos_(albedos) {}

  std::optional<Layout> build() {
    layout_.size_m = {rng_.uniform_int(kMinFloorSideDm, kMaxFloorSideDm) / kDecimetresPerMetre,
                      rng_.uniform_int(kMinFloorSideDm, kMaxFloorSideDm) / kDecimetresPerMetre};
    const Eigen::Vector2d& size_m = layout_.size_m;
    const double t = kWallThicknessM;
    layout_.interior = {Eigen::Vector2d::Constant(t), size_m.array() - t};
    add_wall({0, 0.5 * t, 0.0, size_m.x()});
    add_wall({0, size_m.y() - 0.5 * t, 0.0, size_m.x()});
    add_wall({1, 0.5 * t, t, size_m.y() - t});
    add_wall({1, size_m.x() - 0.5 * t, t, size_m.y() - t});

    // the first wall splits the longer side; the others split the rooms on either side of it
    const int split = size_m.x() >= size_m.y() ? 0 : 1;
    const int along = 1 - split;
    const WallLine first{
        along,
        centimetres(rng_, kWallMinFraction * size_m[split], kWallMaxFraction * size_m[split]), t,
        size_m[along] - t};
    const int interior_walls = rng_.uniform_int(kMinInteriorWalls, kMaxInteriorWalls);
    std::vector<WallLine> branches;
    const bool low_side_first = rng_.uniform_int(0, 1) == 0;
    for (int i = 1; i < interior_walls; ++i) {
      const bool low_side = (i == 1) == low_side_first;
      const double across_m =
          centimetres(rng_, kWallMinFraction * size_m[along], kWallMaxFraction * size_m[along]);
      branches.push_back(
          low_side ? WallLine{split, across_m, t, first.across_m - 0.5 * t}
                   : WallLine{split, across_m, first.across_m + 0.5 * t, size_m[split] - t});
    }
    std::vector<double> junctions_m;
    for (const WallLine& branch : branches) junctions_m.push_back(branch.across_m);
    if (!add_wall_with_doorway(first, junctions_m)) return std::nullopt;
    for (const WallLine& branch : branches) {
      if (!add_wall_with_doorway(branch, {})) return std::nullopt;
    }
    return std::move(layout_);
  }

 private:
  Rect rect_of(const WallLine& line, double lo_m, double hi_m) const {
    Rect r;
    r.min_m[line.along] = lo_m;
    r.max_m[line.along] = hi_m;
    r.min_m[1 - line.along] = line.across_m - 0.5 * kWallThicknessM;
    r.max_m[1 - line.along] = line.across_m + 0.5 * kWallThicknessM;
    return r;
  }

  void add_segment(const std::string& name, const std::string& group, const WallLine& line,
                   double lo_m, double hi_m, float albedo) {
    const Rect r = rect_of(line, lo_m, hi_m);
    const Eigen::Vector2d centre_m = 0.5 * (r.min_m + r.max_m);
    const Eigen::Vector2d size_m = r.max_m - r.min_m;
    layout_.walls.push_back(
        make_object(name, group, "wall", Shape::kBox, {size_m.x(), size_m.y(), kWallHeightM},
                    {centre_m.x(), centre_m.y(), 0.5 * kWallHeightM}, 0.0, albedo));
    layout_.wall_rects.push_back(r);
  }

  void add_wall(const WallLine& line) {
    const std::string group = fmt::format("wall_{}", wall_count_++);
    add_segment(group, group, line, line.lo_m, line.hi_m, albedos_.pick(rng_, kWallAlbedo));
  }

  // a wall in two segments around a doorway that keeps clear of the walls joining it
  bool add_wall_with_doorway(const WallLine& line, const std::vector<double>& junctions_m) {
    for (int attempt = 0; attempt < kDoorwayTries; ++attempt) {
      const double width_m = centimetres(rng_, kMinDoorwayWidthM, kMaxDoorwayWidthM);
      const double earliest_m = line.lo_m + kDoorJambM;
      const double latest_m = line.hi_m - kDoorJambM - width_m;
      if (latest_m < earliest_m) continue;
      const double lo_m = centimetres(rng_, earliest_m, latest_m);
      const double hi_m = stored(lo_m + width_m);
      const bool clear_of_junctions =
          std::all_of(junctions_m.begin(), junctions_m.end(), [&](double junction_m) {
            const double reach_m = 0.5 * kWallThicknessM + kDoorJambM;
            return junction_m + reach_m <= lo_m || junction_m - reach_m >= hi_m;
          });
      if (!clear_of_junctions) continue;

      const std::string group = fmt::format("wall_{}", wall_count_++);
      const float albedo = albedos_.pick(rng_, kWallAlbedo);
      add_segment(group + "_a", group, line, line.lo_m, lo_m, albedo);
      add_segment(group + "_b", group, line, hi_m, line.hi_m, albedo);
      Rect keep_out = rect_of(line, lo_m - kDoorwayKeepOutSideM, hi_m + kDoorwayKeepOutSideM);
      keep_out.min_m[1 - line.along] -= kDoorwayKeepOutDepthM;
      keep_out.max_m[1 - line.along] += kDoorwayKeepOutDepthM;
      layout_.doorways.push_back(keep_out);
      return true;
    }
    return false;
  }

  SceneRng& rng_;
  AlbedoPicker& albedos_;
  Layout layout_;
  int wall_count_ = 0;
};

/// One primitive of a piece of furniture, in the piece's frame (x forward, floor at z = 0).
struct Part {
  std::string suffix;  // appended to the piece name; empty for a one-part piece
  Shape shape;
  Eigen::Vector3d size_m;
  Eigen::Vector3d local_m;
};

struct FurnitureModel {
  std::string kind;
  std::vector<Part> parts;
  Eigen::Vector2d footprint_m;  // extents along the piece's x and y
  double albedo;
  int min_count;  // pieces per scene
  int max_count;
};

/// Four legs at the corners of a `length_m` x `width_m` rectangle, standing up to `top_m`.
std::vector<Part> legs(double length_m, double width_m, double diameter_m, double top_m) {
  std::vector<Part> out;
  const double x_m = 0.5 * (length_m - diameter_m);
  const double y_m = 0.5 * (width_m - diameter_m);
  const std::array<std::pair<double, double>, 4> corners = {
      {{x_m, y_m}, {x_m, -y_m}, {-x_m, y_m}, {-x_m, -y_m}}};
  for (size_t i = 0; i < corners.size(); ++i) {
    out.push_back({fmt::format("_leg_{}", i),
                   Shape::kCylinder,
                   {diameter_m, diameter_m, top_m},
                   {corners[i].first, corners[i].second, 0.5 * top_m}});
  }
  return out;
}

std::vector<FurnitureModel> furniture_models() {
  const Eigen::Vector3d sofa_m = to_vector(kSofaSizeM);
  const Eigen::Vector3d cabinet_m = to_vector(kCabinetSizeM);

  const double seat_bottom_m = kChairSeatTopM - kChairSeatThicknessM;
  std::vector<Part> chair =
      legs(kChairSeatSideM, kChairSeatSideM, kChairLegDiameterM, seat_bottom_m);
  chair.push_back({"_seat",
                   Shape::kBox,
                   {kChairSeatSideM, kChairSeatSideM, kChairSeatThicknessM},
                   {0.0, 0.0, seat_bottom_m + 0.5 * kChairSeatThicknessM}});
  chair.push_back({"_back",
                   Shape::kBox,
                   {kChairBackThicknessM, kChairSeatSideM, kChairBackHeightM},
                   {-0.5 * (kChairSeatSideM - kChairBackThicknessM), 0.0,
                    kChairSeatTopM + 0.5 * kChairBackHeightM}});

  const double desk_top_bottom_m = kDeskTopM - kDeskTopThicknessM;
  std::vector<Part> desk = legs(kDeskLengthM, kDeskDepthM, kDeskLegDiameterM, desk_top_bottom_m);
  desk.push_back({"_top",
                  Shape::kBox,
                  {kDeskLengthM, kDeskDepthM, kDeskTopThicknessM},
                  {0.0, 0.0, desk_top_bottom_m + 0.5 * kDeskTopThicknessM}});

  return {
      {"sofa",
       {{"", Shape::kBox, sofa_m, {0.0, 0.0, 0.5 * sofa_m.z()}}},
       sofa_m.head<2>(),
       kSofaAlbedo,
       1,
       2},
      {"chair", chair, {kChairSeatSideM, kChairSeatSideM}, kChairAlbedo, 2, 4},
      {"desk", desk, {kDeskLengthM, kDeskDepthM}, kDeskAlbedo, 1, 2},
      {"cabinet",
       {{"", Shape::kBox, cabinet_m, {0.0, 0.0, 0.5 * cabinet_m.z()}}},
       cabinet_m.head<2>(),
       kCabinetAlbedo,
       1,
       2},
  };
}

/// `v` turned by `quarter_turns` x 90 degrees, exactly.
Eigen::Vector2d quarter_turn(const Eigen::Vector2d& v, int quarter_turns) {
  switch (quarter_turns % kQuarterTurns) {
    case 1:
      return {-v.y(), v.x()};
    case 2:
      return {-v.x(), -v.y()};
    case 3:
      return {v.y(), -v.x()};
    default:
      return v;
  }
}

double quarter_turn_yaw_rad(int quarter_turns) {
  // in (-pi, pi]
  constexpr std::array<double, 4> kYawRad = {0.0, 0.5 * std::numbers::pi, std::numbers::pi,
                                             -0.5 * std::numbers::pi};
  return kYawRad[quarter_turns % kQuarterTurns];
}

/// Places furniture without overlaps and out of the doorways; a piece with no room is left out.
std::vector<SceneObject> place_furniture(SceneRng& rng, AlbedoPicker& albedos,
                                         const Layout& layout) {
  std::vector<SceneObject> out;
  std::vector<Rect> taken;
  for (const Rect& r : layout.wall_rects) taken.push_back(r.grown(kFurnitureGapM));
  for (const Rect& r : layout.doorways) taken.push_back(r);
  const Rect allowed = layout.interior.grown(-kFurnitureGapM);

  for (const FurnitureModel& model : furniture_models()) {
    const int count = rng.uniform_int(model.min_count, model.max_count);
    for (int i = 0; i < count; ++i) {
      for (int attempt = 0; attempt < kFurniturePlacementTries; ++attempt) {
        const Eigen::Vector2d centre_m = uniform_in(rng, allowed);
        const int turns = rng.uniform_int(0, kQuarterTurns - 1);
        const Eigen::Vector2d extent_m = quarter_turn(model.footprint_m, turns).cwiseAbs();
        const Rect footprint = rect_around(centre_m, extent_m);
        if (!allowed.contains(footprint)) continue;
        const Rect padded = footprint.grown(kFurnitureGapM);
        if (std::any_of(taken.begin(), taken.end(),
                        [&](const Rect& r) { return r.overlaps(padded); })) {
          continue;
        }
        taken.push_back(footprint);
        const std::string group = fmt::format("{}_{}", model.kind, i);
        const float albedo = albedos.pick(rng, model.albedo);
        for (const Part& part : model.parts) {
          const Eigen::Vector2d xy_m = centre_m + quarter_turn(part.local_m.head<2>(), turns);
          out.push_back(make_object(group + part.suffix, group, model.kind, part.shape, part.size_m,
                                    {xy_m.x(), xy_m.y(), part.local_m.z()},
                                    quarter_turn_yaw_rad(turns), albedo));
        }
        break;
      }
    }
  }
  return out;
}

/// A point on a polyline and the unit direction of the segment it is on.
struct LinePoint {
  Eigen::Vector2d point_m;
  Eigen::Vector2d direction;
  Eigen::Vector2d normal() const { return {-direction.y(), direction.x()}; }
};

/// The point `s_m` along `line` (clamped to its ends).
LinePoint point_along(const std::vector<Eigen::Vector2d>& line, double s_m) {
  for (size_t i = 1; i < line.size(); ++i) {
    const Eigen::Vector2d segment = line[i] - line[i - 1];
    const double length_m = segment.norm();
    if (length_m <= 0.0) continue;
    if (s_m <= length_m || i + 1 == line.size()) {
      const double f = std::clamp(s_m / length_m, 0.0, 1.0);
      return {line[i - 1] + f * segment, segment / length_m};
    }
    s_m -= length_m;
  }
  return {line.front(), Eigen::Vector2d::UnitX()};
}

double distance_to_segment_m(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                             const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double length_sq = ab.squaredNorm();
  const double f = length_sq > 0.0 ? std::clamp((p - a).dot(ab) / length_sq, 0.0, 1.0) : 0.0;
  return (a + f * ab - p).norm();
}

struct StartGoal {
  Eigen::Vector3d start_m;  // x, y, yaw
  Eigen::Vector2d goal_m;
};

/// A start free for the robot at any heading and a reachable goal, 3-7 m apart.
std::optional<StartGoal> sample_start_goal(SceneRng& rng, const Scene& scene,
                                           const OccupancyGrid& grid, const Rect& interior) {
  const double circumradius_m =
      0.5 * std::sqrt(kRobotLengthM * kRobotLengthM + kRobotWidthM * kRobotWidthM);
  const OccupancyGrid turn_grid(scene, std::max(grid.robot_radius_m(), circumradius_m));
  for (int s = 0; s < kStartTries; ++s) {
    const Eigen::Vector2d start_m = uniform_in(rng, interior);
    const double yaw_rad = stored(rng.uniform(-std::numbers::pi, std::numbers::pi));
    if (!turn_grid.free_at(start_m)) continue;
    const GeodesicField from_start(grid, start_m);
    for (int g = 0; g < kGoalTries; ++g) {
      const Eigen::Vector2d goal_m = uniform_in(rng, interior);
      const double distance_m = (goal_m - start_m).norm();
      if (distance_m < kMinStartGoalDistanceM || distance_m > kMaxStartGoalDistanceM) continue;
      if (!grid.free_at(goal_m) || !std::isfinite(from_start.distance_m(goal_m))) continue;
      return StartGoal{{start_m.x(), start_m.y(), yaw_rad}, goal_m};
    }
  }
  return std::nullopt;
}

/// The five small objects' models and poses: distinct models, at least one steppable and one
/// that must be walked around.
std::vector<SceneObject> small_object_set(SceneRng& rng, AlbedoPicker& albedos) {
  std::array<size_t, kSmallObjectModels.size()> order;
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  for (int i = 0; i < kSmallObjectsPerScene; ++i) {
    std::swap(order[i], order[rng.uniform_int(i, static_cast<int>(order.size()) - 1)]);
  }
  auto can_stand = [](const SmallObjectModel& m) { return m.standing_size_m[2] > 0.0; };
  auto can_lie = [](const SmallObjectModel& m) { return m.lying_size_m[2] > 0.0; };
  std::array<bool, kSmallObjectsPerScene> lying;
  for (int i = 0; i < kSmallObjectsPerScene; ++i) {
    const SmallObjectModel& m = kSmallObjectModels[order[i]];
    lying[i] = can_stand(m) && can_lie(m) ? rng.chance(kLyingChance) : can_lie(m);
  }
  // any five of the seven models include ones that can stand and ones that can lie
  auto ensure_some = [&](bool pose, auto can) {
    if (std::find(lying.begin(), lying.end(), pose) != lying.end()) return;
    for (int i = 0; i < kSmallObjectsPerScene; ++i) {
      if (can(kSmallObjectModels[order[i]])) {
        lying[i] = pose;
        return;
      }
    }
  };
  ensure_some(true, can_lie);
  ensure_some(false, can_stand);

  std::vector<SceneObject> out;
  for (int i = 0; i < kSmallObjectsPerScene; ++i) {
    const SmallObjectModel& m = kSmallObjectModels[order[i]];
    const Eigen::Vector3d size_m = to_vector(lying[i] ? m.lying_size_m : m.standing_size_m);
    const std::string name = fmt::format("{}_{}", m.name, i);
    SceneObject object =
        make_object(name, name, fmt::format("ycb_{}", m.name), m.shape, size_m,
                    {0.0, 0.0, 0.5 * size_m.z()}, 0.0, albedos.pick(rng, m.albedo));
    object.movable = true;
    object.steppable = object.size_m.z() <= kSteppableHeightM;
    out.push_back(std::move(object));
  }
  return out;
}

/// Places `objects` (from small_object_set) on the floor, most along `path`; false when one
/// finds no place.
bool place_small_objects(SceneRng& rng, std::vector<SceneObject>& objects, const Layout& layout,
                         const OccupancyGrid& grid, const StartGoal& ends, const GridPath& path) {
  const Eigen::Vector2d start_m = ends.start_m.head<2>();
  std::vector<std::pair<Eigen::Vector2d, double>> placed;  // centre, footprint radius
  for (size_t i = 0; i < objects.size(); ++i) {
    SceneObject& object = objects[i];
    const double radius_m = 0.5 * object.size_m.head<2>().norm();
    const bool in_corridor = static_cast<int>(i) < kCorridorObjects;
    bool done = false;
    for (int attempt = 0; attempt < kSmallObjectPositionTries && !done; ++attempt) {
      Eigen::Vector2d p_m;
      if (in_corridor) {
        const LinePoint on_path = point_along(
            path.waypoints_m, rng.uniform(kSmallClearOfStartM, path.length_m - kSmallClearOfGoalM));
        p_m = on_path.point_m +
              rng.uniform(-kCorridorHalfWidthM, kCorridorHalfWidthM) * on_path.normal();
      } else {
        p_m = uniform_in(rng, layout.interior);
      }
      p_m = stored(p_m);
      const double yaw_rad = stored(rng.uniform(-std::numbers::pi, std::numbers::pi));
      if (!grid.free_at(p_m) || (p_m - start_m).norm() < kSmallClearOfStartM ||
          (p_m - ends.goal_m).norm() < kSmallClearOfGoalM) {
        continue;
      }
      if (!object.steppable && std::any_of(layout.doorways.begin(), layout.doorways.end(),
                                           [&](const Rect& r) { return r.contains(p_m); })) {
        continue;
      }
      if (std::any_of(placed.begin(), placed.end(), [&](const auto& other) {
            return (other.first - p_m).norm() < other.second + radius_m + kSmallObjectGapM;
          })) {
        continue;
      }
      object.position_m.head<2>() = p_m;
      object.yaw_rad = yaw_rad;
      placed.emplace_back(p_m, radius_m);
      done = true;
    }
    if (!done) return false;
  }
  return true;
}

/// People walking back and forth across the start-goal path; empty when none fits.
std::vector<MovingObstacle> place_movers(SceneRng& rng, AlbedoPicker& albedos, const Scene& scene,
                                         const GridPath& path, double speed_mps) {
  std::vector<MovingObstacle> out;
  const double person_radius_m = 0.5 * MovingObstacle{}.size_m.x();
  // people walk around everything on the floor, the objects the robot may step on included
  Scene all_blocking = scene;
  for (SceneObject& object : all_blocking.objects) object.steppable = false;
  const OccupancyGrid grid(all_blocking, person_radius_m);
  const Eigen::Vector2d start_m = scene.start_m.head<2>();
  const int count = rng.uniform_int(kMinMovers, kMaxMovers);
  std::vector<Eigen::Vector2d> crossings_m;
  for (int i = 0; i < count; ++i) {
    for (int attempt = 0; attempt < kMoverTries; ++attempt) {
      const double s_m = rng.uniform(kMoverMinPathFraction, kMoverMaxPathFraction) * path.length_m;
      const double half_span_m = rng.uniform(kMinMoverHalfSpanM, kMaxMoverHalfSpanM);
      const LinePoint on_path = point_along(path.waypoints_m, s_m);
      const Eigen::Vector2d crossing_m = on_path.point_m;
      const Eigen::Vector2d normal = on_path.normal();
      // walk out to either side while the floor stays free
      auto free_reach_m = [&](double side) {
        double reach_m = 0.0;
        while (reach_m < half_span_m) {
          const double next_m = std::min(reach_m + grid.resolution_m(), half_span_m);
          if (!grid.free_at(crossing_m + side * next_m * normal)) break;
          reach_m = next_m;
        }
        return reach_m;
      };
      if (!grid.free_at(crossing_m) ||
          std::any_of(crossings_m.begin(), crossings_m.end(), [&](const Eigen::Vector2d& other) {
            return (other - crossing_m).norm() < kMoverSeparationM;
          })) {
        continue;
      }
      const double left_m = free_reach_m(1.0);
      const double right_m = free_reach_m(-1.0);
      if (left_m + right_m < 2.0 * kMinMoverHalfSpanM) continue;
      const Eigen::Vector2d a_m = stored(Eigen::Vector2d(crossing_m - right_m * normal));
      const Eigen::Vector2d b_m = stored(Eigen::Vector2d(crossing_m + left_m * normal));
      if (!grid.free_at(a_m) || !grid.free_at(b_m) ||
          distance_to_segment_m(start_m, a_m, b_m) < kMoverClearOfStartM) {
        continue;
      }
      MovingObstacle mover;
      mover.name = fmt::format("person_{}", i);
      mover.waypoints_m = {a_m, b_m};
      mover.speed_mps = speed_mps;
      mover.albedo = albedos.pick(rng, kPersonAlbedo);
      out.push_back(std::move(mover));
      crossings_m.push_back(crossing_m);
      break;
    }
  }
  return out;
}

std::vector<Eigen::Vector2d> stored(const std::vector<Eigen::Vector2d>& points) {
  std::vector<Eigen::Vector2d> out;
  for (const Eigen::Vector2d& p : points) out.push_back(stored(p));
  return out;
}

/// A layout and its furniture: what every task of a seed shares.
struct Furnished {
  Scene scene;  // walls and furniture; no start, goal, small objects or movers yet
  Layout layout;
  AlbedoPicker albedos;  // the walls' and the pieces' albedos taken
  OccupancyGrid grid;    // of the walls and furniture
};

/// One layout with its furniture; nothing when the layout finds no doorway.
std::optional<Furnished> try_furnish(SceneRng& rng, const GeneratorOptions& options) {
  Scene scene;
  scene.seed = options.seed;
  scene.grid_resolution_m = options.grid_resolution_m;
  scene.robot_radius_m = options.robot_radius_m;
  AlbedoPicker albedos(scene.floor_albedo);

  std::optional<Layout> layout = LayoutBuilder(rng, albedos).build();
  if (!layout) return std::nullopt;
  scene.bounds_max_m = layout->size_m;
  scene.objects = layout->walls;
  for (SceneObject& piece : place_furniture(rng, albedos, *layout)) {
    scene.objects.push_back(std::move(piece));
  }
  OccupancyGrid grid(scene);
  return Furnished{std::move(scene), std::move(*layout), std::move(albedos), std::move(grid)};
}

/// The episode in `furnished`: start, goal, small objects and movers, all drawn from `rng`;
/// nothing when some step finds no valid choice.
std::optional<Scene> try_populate(SceneRng& rng, const Furnished& furnished,
                                  const GeneratorOptions& options) {
  Scene scene = furnished.scene;
  AlbedoPicker albedos = furnished.albedos;
  const Layout& layout = furnished.layout;
  const OccupancyGrid& grid = furnished.grid;

  const std::optional<StartGoal> ends = sample_start_goal(rng, scene, grid, layout.interior);
  if (!ends) return std::nullopt;
  scene.start_m = ends->start_m;
  scene.goal_m = ends->goal_m;
  const std::optional<GridPath> corridor =
      grid.shortest_path(ends->start_m.head<2>(), ends->goal_m);
  if (!corridor) return std::nullopt;

  // the small objects may close the way (upright ones block): then a new set goes elsewhere,
  // and the albedos of a set that was dropped are free again
  const size_t furnished_count = scene.objects.size();
  std::optional<GridPath> path;
  for (int attempt = 0; attempt < kSmallObjectSetTries && !path; ++attempt) {
    AlbedoPicker trial_albedos = albedos;
    std::vector<SceneObject> small = small_object_set(rng, trial_albedos);
    if (!place_small_objects(rng, small, layout, grid, *ends, *corridor)) continue;
    scene.objects.resize(furnished_count);
    scene.objects.insert(scene.objects.end(), small.begin(), small.end());
    path = OccupancyGrid(scene).shortest_path(ends->start_m.head<2>(), ends->goal_m);
    if (path) albedos = std::move(trial_albedos);
  }
  if (!path) return std::nullopt;
  // SPL's shortest path is the one the robot can walk: under desk tops, and over (or through)
  // the small objects. The grid the generator places by keeps it off both, and its path was up
  // to two metres longer than routes robots took, whose SPL then read as 1. Only what is
  // stored changes: where things stand is decided on the grid above, as before, and the
  // people still cross the path they were placed by, so dynamic scenes stay the same too.
  // Pulled straight on its grid: the grid's route zigzags at up to 8.2% over what a robot
  // walks (episode revision 7).
  const OccupancyGrid walk_grid(scene, scene.robot_radius_m, kRobotClearanceM, kRobotWalkOverM);
  const std::optional<GridPath> walkable =
      walk_grid.shortest_path(ends->start_m.head<2>(), ends->goal_m);
  const GridPath shortest =
      walkable ? walk_grid.straightened(*walkable) : OccupancyGrid(scene).straightened(*path);
  scene.geodesic_m = stored(shortest.length_m);
  scene.shortest_path_m = stored(shortest.waypoints_m);

  if (options.dynamic) {
    scene.dynamic.enabled = true;
    scene.dynamic.move_target = options.move_target;
    scene.dynamic.mover_speed_mps = options.mover_speed_mps;
    scene.movers = place_movers(rng, albedos, scene, *path, options.mover_speed_mps);
    if (scene.movers.empty()) return std::nullopt;
  }
  return scene;
}

/// Task `options.task` (> 0) in task 0's rooms: episodes drawn from the task's own stream
/// until one is valid.
Scene populate_task(const Furnished& furnished, const GeneratorOptions& options) {
  SceneRng rng(task_stream_seed(options.seed, options.task));
  for (int draw = 0; draw < options.max_attempts; ++draw) {
    if (std::optional<Scene> scene = try_populate(rng, furnished, options)) {
      scene->task = options.task;
      return std::move(*scene);
    }
  }
  throw std::runtime_error(fmt::format(
      "generate_scene: seed {} task {}: no valid episode in {} draws in the seed's layout (each "
      "needs a start and a reachable goal {}-{} m apart, and small objects that leave the goal "
      "reachable)",
      options.seed, options.task, options.max_attempts, kMinStartGoalDistanceM,
      kMaxStartGoalDistanceM));
}

/// The output of a SplitMix64 generator (Steele, Lea and Flood 2014, as in
/// java.util.SplittableRandom) whose state is `z`: a step by the golden-ratio gamma, then
/// Stafford's variant-13 finalizer.
uint64_t splitmix64(uint64_t z) {
  constexpr uint64_t kGamma = 0x9e3779b97f4a7c15ULL;
  constexpr uint64_t kMul1 = 0xbf58476d1ce4e5b9ULL;
  constexpr uint64_t kMul2 = 0x94d049bb133111ebULL;
  z += kGamma;
  z = (z ^ (z >> 30)) * kMul1;
  z = (z ^ (z >> 27)) * kMul2;
  return z ^ (z >> 31);
}

}  // namespace

Scene generate_straight_path_scene(const StraightPathOptions& options) {
  if (!(options.length_m >= 1.0) || !(options.corridor_half_width_m >= 0.0)) {
    throw std::invalid_argument(
        "generate_straight_path_scene: length_m >= 1 and a corridor "
        "half width >= 0 are needed");
  }
  SceneRng rng(options.seed ^ 0x5712a16e7ULL);
  Scene scene;
  scene.seed = options.seed;
  scene.bounds_min_m = Eigen::Vector2d(-1.0, -1.5);
  scene.bounds_max_m = Eigen::Vector2d(options.length_m + 2.0, 1.5);
  scene.start_m = Eigen::Vector3d(0.0, 0.0, 0.0);
  scene.goal_m = Eigen::Vector2d(options.length_m, 0.0);
  AlbedoPicker albedos(scene.floor_albedo, /*reuse=*/true);
  // the five models that can lie flat: every object is low enough to step over
  std::vector<size_t> models;
  for (size_t i = 0; i < kSmallObjectModels.size(); ++i) {
    if (kSmallObjectModels[i].lying_size_m[2] > 0.0 &&
        kSmallObjectModels[i].lying_size_m[2] <= kSteppableHeightM) {
      models.push_back(i);
    }
  }
  std::vector<Eigen::Vector2d> placed;
  for (int i = 0; i < options.objects; ++i) {
    const SmallObjectModel& m = kSmallObjectModels[models[static_cast<size_t>(i) % models.size()]];
    const Eigen::Vector3d size_m = to_vector(m.lying_size_m);
    Eigen::Vector2d xy;
    for (int attempt = 0; attempt < 100; ++attempt) {
      // one draw a statement: the order of a call's arguments is the compiler's to choose.
      // y before x, as GCC evaluated them, so the scenes are those recorded before
      const double y =
          stored(rng.uniform(-options.corridor_half_width_m, options.corridor_half_width_m));
      const double x = stored(rng.uniform(0.8, options.length_m - 0.3));
      xy = Eigen::Vector2d(x, y);
      const bool clear = std::none_of(placed.begin(), placed.end(), [&](const Eigen::Vector2d& p) {
        return (p - xy).norm() < 0.3;
      });
      if (clear) break;
    }
    placed.push_back(xy);
    const std::string name = fmt::format("{}_{}", m.name, i);
    const float albedo = albedos.pick(rng, m.albedo);  // before the yaw, as above
    const double yaw = stored(rng.uniform(-M_PI, M_PI));
    SceneObject object = make_object(name, name, fmt::format("ycb_{}", m.name), m.shape, size_m,
                                     {xy.x(), xy.y(), 0.5 * size_m.z()}, yaw, albedo);
    object.movable = true;
    object.steppable = true;
    scene.objects.push_back(std::move(object));
  }
  scene.geodesic_m = options.length_m;
  scene.shortest_path_m = {scene.start_m.head<2>(), scene.goal_m};
  if (options.dynamic) {
    scene.dynamic.enabled = true;
    scene.dynamic.relocate_every_m = 1.0;
    scene.dynamic.relocate_radius_m = 1.0;
  }
  return scene;
}

void loosen_small_objects(Scene& scene) {
  for (SceneObject& object : scene.objects) {
    if (!object.movable || object.mass_kg > 0.0) continue;
    const auto model = std::find_if(
        kSmallObjectModels.begin(), kSmallObjectModels.end(),
        [&](const SmallObjectModel& m) { return object.kind == fmt::format("ycb_{}", m.name); });
    if (model == kSmallObjectModels.end()) {
      std::string known;
      for (const SmallObjectModel& m : kSmallObjectModels)
        known += fmt::format("{}ycb_{}", known.empty() ? "" : ", ", m.name);
      throw std::invalid_argument(fmt::format(
          "loose objects: the small object '{}' is of kind '{}', whose mass quadnav does not "
          "know ({}): give it a mass_kg in the scene file",
          object.name, object.kind, known));
    }
    object.mass_kg = model->mass_kg;
  }
}

double SceneRng::uniform(double lo, double hi) {
  constexpr int kMantissaBits = 53;
  constexpr double kUnit = 1.0 / static_cast<double>(uint64_t{1} << kMantissaBits);
  const double u = static_cast<double>(engine_() >> (64 - kMantissaBits)) * kUnit;
  return lo + (hi - lo) * u;
}

int SceneRng::uniform_int(int lo, int hi) {
  if (lo > hi)
    throw std::invalid_argument(fmt::format("uniform_int: empty range [{}, {}]", lo, hi));
  const uint64_t span = static_cast<uint64_t>(static_cast<int64_t>(hi) - lo) + 1;
  // draws at or above the largest multiple of span would favour the low values
  const uint64_t limit = UINT64_MAX - UINT64_MAX % span;
  uint64_t draw = engine_();
  while (draw >= limit) draw = engine_();
  return static_cast<int>(static_cast<int64_t>(lo) + static_cast<int64_t>(draw % span));
}

Scene generate_scene(const GeneratorOptions& options) {
  if (!(options.grid_resolution_m > 0.0)) {
    throw std::invalid_argument("generate_scene: grid_resolution_m must be positive");
  }
  if (!(options.robot_radius_m >= 0.0)) {
    throw std::invalid_argument("generate_scene: robot_radius_m must be >= 0");
  }
  if (!(options.mover_speed_mps > 0.0)) {
    throw std::invalid_argument("generate_scene: mover_speed_mps must be positive");
  }
  if (options.move_target && !options.dynamic) {
    throw std::invalid_argument("generate_scene: move_target needs dynamic");
  }
  if (options.max_attempts < 1) {
    throw std::invalid_argument("generate_scene: max_attempts must be at least 1");
  }
  // task 0 draws layouts and their episodes from the seed's stream until one is valid; the
  // first layout that holds a valid task 0 is every task's
  SceneRng rng(options.seed);
  for (int attempt = 0; attempt < options.max_attempts; ++attempt) {
    const std::optional<Furnished> furnished = try_furnish(rng, options);
    if (!furnished) continue;
    std::optional<Scene> scene = try_populate(rng, *furnished, options);
    if (!scene) continue;
    if (options.task == 0) return std::move(*scene);
    return populate_task(*furnished, options);
  }
  throw std::runtime_error(fmt::format(
      "generate_scene: seed {} task {}: no valid scene in {} layouts (each needs doorways, a "
      "start and a reachable goal {}-{} m apart, and small objects that leave the goal "
      "reachable)",
      options.seed, options.task, options.max_attempts, kMinStartGoalDistanceM,
      kMaxStartGoalDistanceM));
}

uint64_t task_stream_seed(uint64_t seed, uint32_t task) {
  return splitmix64(splitmix64(seed) ^ task);
}

}  // namespace quadnav::sim

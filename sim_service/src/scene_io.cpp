// Scene YAML: the yaml-cpp writer and the services::Config reader with its validation.

#include "quadnav/sim/scene_io.hpp"

#include <unistd.h>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <stdexcept>
#include <vector>

#include "quadnav/services/config.hpp"

namespace quadnav::sim {
namespace {

using services::Config;
using services::ConfigError;
using services::Range;

constexpr const char* kHeader =
    "quadnav scene: the indoor world of one PointNav episode (written by quadnav::sim::\n"
    "write_scene; sim_service/include/quadnav/sim/scene.hpp documents every field).\n"
    "Metres and radians in the world frame, z up, floor at z = 0. Sizes are full extents:\n"
    "box (x, y, z), cylinder (diameter, diameter, height), sphere (diameter x 3).";

const std::vector<std::string> kShapeNames = {"box", "cylinder", "sphere"};

const char* shape_name(Shape shape) {
  switch (shape) {
    case Shape::kBox:
      return "box";
    case Shape::kCylinder:
      return "cylinder";
    case Shape::kSphere:
      return "sphere";
  }
  throw std::logic_error("scene_to_yaml: unknown Shape value");
}

Shape shape_from_name(const std::string& name) {
  if (name == "cylinder") return Shape::kCylinder;
  if (name == "sphere") return Shape::kSphere;
  return Shape::kBox;
}

// ---- writing

// the shortest text that reads back to the same value
std::string number(double value) { return fmt::format("{}", value); }
std::string number(float value) { return fmt::format("{}", value); }

void emit_number(YAML::Emitter& out, const char* key, double value) {
  out << YAML::Key << key << YAML::Value << number(value);
}

void emit_xy(YAML::Emitter& out, const Eigen::Vector2d& v) {
  out << YAML::Flow << YAML::BeginMap;
  emit_number(out, "x", v.x());
  emit_number(out, "y", v.y());
  out << YAML::EndMap;
}

void emit_xy(YAML::Emitter& out, const char* key, const Eigen::Vector2d& v) {
  out << YAML::Key << key << YAML::Value;
  emit_xy(out, v);
}

void emit_xyz(YAML::Emitter& out, const char* key, const Eigen::Vector3d& v) {
  out << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginMap;
  emit_number(out, "x", v.x());
  emit_number(out, "y", v.y());
  emit_number(out, "z", v.z());
  out << YAML::EndMap;
}

void emit_points(YAML::Emitter& out, const char* key, const std::vector<Eigen::Vector2d>& points) {
  out << YAML::Key << key << YAML::Value << YAML::BeginSeq;
  for (const Eigen::Vector2d& p : points) emit_xy(out, p);
  out << YAML::EndSeq;
}

void emit_object(YAML::Emitter& out, const SceneObject& object) {
  out << YAML::BeginMap;
  out << YAML::Key << "name" << YAML::Value << object.name;
  out << YAML::Key << "group" << YAML::Value << object.group;
  out << YAML::Key << "kind" << YAML::Value << object.kind;
  out << YAML::Key << "shape" << YAML::Value << shape_name(object.shape);
  emit_xyz(out, "size_m", object.size_m);
  emit_xyz(out, "position_m", object.position_m);
  emit_number(out, "yaw_rad", object.yaw_rad);
  out << YAML::Key << "albedo" << YAML::Value << number(object.albedo);
  out << YAML::Key << "movable" << YAML::Value << object.movable;
  out << YAML::Key << "steppable" << YAML::Value << object.steppable;
  // written only for a loose object, so that a scene of fixed objects reads as it always has
  if (object.mass_kg > 0.0) emit_number(out, "mass_kg", object.mass_kg);
  out << YAML::EndMap;
}

void emit_mover(YAML::Emitter& out, const MovingObstacle& mover) {
  out << YAML::BeginMap;
  out << YAML::Key << "name" << YAML::Value << mover.name;
  out << YAML::Key << "shape" << YAML::Value << shape_name(mover.shape);
  emit_xyz(out, "size_m", mover.size_m);
  emit_points(out, "waypoints_m", mover.waypoints_m);
  emit_number(out, "speed_mps", mover.speed_mps);
  out << YAML::Key << "albedo" << YAML::Value << number(mover.albedo);
  out << YAML::EndMap;
}

// ---- reading

enum class Sign { kPositive, kNonNegative };

// the longest floor side, and the longest side of anything on it
constexpr double kMaxSideM = 200.0;
// how far from the origin anything may stand: beyond it a footprint's cells overflow an int
constexpr double kMaxCoordinateM = 1000.0;
// the heaviest loose object: far more than anything a 9 kg robot's foot could push
constexpr double kMaxObjectMassKg = 1000.0;

double checked(const Config& c, const std::string& key, double value, Sign sign) {
  const bool ok = sign == Sign::kPositive ? value > 0.0 : value >= 0.0;
  if (!ok) {
    throw ConfigError(fmt::format("{}: must be {}, got {}", c.where(key),
                                  sign == Sign::kPositive ? "positive" : "non-negative", value));
  }
  return value;
}

double require_positive(const Config& c, const std::string& key) {
  return checked(c, key, c.require<double>(key), Sign::kPositive);
}

double get_checked(const Config& c, const std::string& key, double fallback, Sign sign) {
  return checked(c, key, c.get<double>(key, fallback), sign);
}

float get_albedo(const Config& c, float fallback) {
  return static_cast<float>(c.get<double>("albedo", fallback, Range<double>{0.0, 1.0}));
}

// a mapping that may be absent: nothing then, so that a missing mapping can be told from an
// empty one (a key with no value is refused by section())
std::optional<Config> find_section(const Config& c, const std::string& key) {
  if (!c.has(key)) return std::nullopt;
  return c.section(key);
}

Config require_section(const Config& c, const std::string& key, const char* what) {
  std::optional<Config> section = find_section(c, key);
  if (!section) throw ConfigError(fmt::format("{}: is required ({})", c.where(key), what));
  return *section;
}

/// Where points must lie: the floor rectangle.
struct Bounds {
  Eigen::Vector2d min_m;
  Eigen::Vector2d max_m;
};

Eigen::Vector2d read_xy(const Config& c, const std::string& key) {
  const Config xy = require_section(c, key, "a mapping {x, y}");
  return {xy.require<double>("x"), xy.require<double>("y")};
}

// a point inside `bounds`; out of them names the coordinate
Eigen::Vector2d read_xy_in(const Config& c, const std::string& key, const Bounds& bounds) {
  const Config xy = require_section(c, key, "a mapping {x, y}");
  return {xy.require<double>("x", Range<double>{bounds.min_m.x(), bounds.max_m.x()}),
          xy.require<double>("y", Range<double>{bounds.min_m.y(), bounds.max_m.y()})};
}

Eigen::Vector3d read_xyz(const Config& c, const std::string& key) {
  const Config xyz = require_section(c, key, "a mapping {x, y, z}");
  const Range<double> range{-kMaxCoordinateM, kMaxCoordinateM};
  return {xyz.require<double>("x", range), xyz.require<double>("y", range),
          xyz.require<double>("z", range)};
}

// a size (all positive) when `key` is present; a cylinder's or sphere's extents must agree
std::optional<Eigen::Vector3d> find_size(const Config& c, const std::string& key, Shape shape) {
  const std::optional<Config> xyz = find_section(c, key);
  if (!xyz) return std::nullopt;
  const Eigen::Vector3d size_m(require_positive(*xyz, "x"), require_positive(*xyz, "y"),
                               require_positive(*xyz, "z"));
  for (int axis = 0; axis < 3; ++axis) {
    if (size_m[axis] > kMaxSideM) {
      throw ConfigError(fmt::format("{}: {} m along {}; at most {} m", c.where(key), size_m[axis],
                                    "xyz"[axis], kMaxSideM));
    }
  }
  if (shape == Shape::kCylinder && size_m.x() != size_m.y()) {
    throw ConfigError(
        fmt::format("{}: a cylinder's x and y are its diameter and must be equal, got {} and {}",
                    c.where(key), size_m.x(), size_m.y()));
  }
  if (shape == Shape::kSphere && (size_m.x() != size_m.y() || size_m.x() != size_m.z())) {
    throw ConfigError(
        fmt::format("{}: a sphere's x, y and z are its diameter and must be equal", c.where(key)));
  }
  return size_m;
}

Eigen::Vector3d require_size(const Config& c, const std::string& key, Shape shape) {
  const std::optional<Eigen::Vector3d> size_m = find_size(c, key, shape);
  if (!size_m) throw ConfigError(c.where(key) + ": is required (a mapping {x, y, z})");
  return *size_m;
}

Shape read_shape(const Config& c, const std::string& fallback) {
  return shape_from_name(c.get_choice("shape", fallback, kShapeNames));
}

// absent is an error, and then it must be one of kShapeNames
Shape require_shape(const Config& c) { return read_shape(c, c.require<std::string>("shape")); }

/// Object and mover names share one namespace; the first use of each is remembered.
class NameRegistry final {
 public:
  std::string claim(const Config& c) {
    std::string name = c.require<std::string>("name");
    const auto [it, fresh] = first_use_.emplace(name, c.path());
    if (!fresh) {
      throw ConfigError(fmt::format("{}: duplicate name '{}' (first used by {})", c.where("name"),
                                    name, it->second));
    }
    return name;
  }

 private:
  std::map<std::string, std::string> first_use_;
};

SceneObject read_object(const Config& c, NameRegistry& names) {
  SceneObject object;
  object.name = names.claim(c);
  object.group = c.get<std::string>("group", object.name);
  object.kind = c.require<std::string>("kind");
  object.shape = require_shape(c);
  object.size_m = require_size(c, "size_m", object.shape);
  object.position_m = read_xyz(c, "position_m");
  object.yaw_rad = c.get<double>("yaw_rad", object.yaw_rad);
  object.albedo = get_albedo(c, object.albedo);
  object.movable = c.get<bool>("movable", object.movable);
  object.steppable = c.get<bool>("steppable", object.steppable);
  object.mass_kg = c.get<double>("mass_kg", object.mass_kg, Range<double>{0.0, kMaxObjectMassKg});
  return object;
}

MovingObstacle read_mover(const Config& c, NameRegistry& names, const Bounds& bounds) {
  MovingObstacle mover;
  mover.name = names.claim(c);
  mover.shape = read_shape(c, shape_name(mover.shape));
  mover.size_m = find_size(c, "size_m", mover.shape).value_or(mover.size_m);
  const std::vector<Config> waypoints = c.sections("waypoints_m");
  if (waypoints.size() < 2) {
    throw ConfigError(fmt::format("{}: a mover needs at least 2 waypoints, got {}",
                                  c.where("waypoints_m"), waypoints.size()));
  }
  for (const Config& w : waypoints) {
    mover.waypoints_m.push_back(
        {w.require<double>("x", Range<double>{bounds.min_m.x(), bounds.max_m.x()}),
         w.require<double>("y", Range<double>{bounds.min_m.y(), bounds.max_m.y()})});
  }
  mover.speed_mps = get_checked(c, "speed_mps", mover.speed_mps, Sign::kPositive);
  mover.albedo = get_albedo(c, mover.albedo);
  return mover;
}

DynamicRules read_dynamic(const Config& c) {
  DynamicRules rules;
  rules.enabled = c.get<bool>("enabled", rules.enabled);
  rules.relocate_every_m =
      get_checked(c, "relocate_every_m", rules.relocate_every_m, Sign::kPositive);
  rules.relocate_radius_m =
      get_checked(c, "relocate_radius_m", rules.relocate_radius_m, Sign::kPositive);
  rules.move_target = c.get<bool>("move_target", rules.move_target);
  rules.relocate_objects = c.get<bool>("relocate_objects", rules.relocate_objects);
  rules.mover_speed_mps = get_checked(c, "mover_speed_mps", rules.mover_speed_mps, Sign::kPositive);
  return rules;
}

Scene scene_from(const Config& c) {
  // the format first, so that a file of another version is told so and not about its keys
  const std::string format = c.require<std::string>("format");
  if (format != kSceneFormat) {
    throw ConfigError(fmt::format("{}: unsupported scene format '{}'; this reader reads '{}'",
                                  c.where("format"), format, kSceneFormat));
  }
  Scene scene;
  scene.seed = c.get<uint64_t>("seed", scene.seed);
  scene.task = c.get<uint32_t>("task", scene.task);
  scene.bounds_min_m = read_xy(c, "bounds_min_m");
  scene.bounds_max_m = read_xy(c, "bounds_max_m");
  for (int axis = 0; axis < 2; ++axis) {
    if (!(scene.bounds_max_m[axis] > scene.bounds_min_m[axis])) {
      const char* name = axis == 0 ? "x" : "y";
      throw ConfigError(fmt::format("{}: must be greater than bounds_min_m.{} ({}), got {}",
                                    c.where(fmt::format("bounds_max_m.{}", name)), name,
                                    scene.bounds_min_m[axis], scene.bounds_max_m[axis]));
    }
  }
  // rooms: a typo's 7000 m floor would have a RESET allocate grids of many gigabytes
  constexpr double kMaxGridCells = 16e6;
  for (int axis = 0; axis < 2; ++axis) {
    const double side = scene.bounds_max_m[axis] - scene.bounds_min_m[axis];
    if (side > kMaxSideM) {
      const char* name = axis == 0 ? "x" : "y";
      throw ConfigError(fmt::format("{}: the floor is {} m along {}; at most {} m",
                                    c.where(fmt::format("bounds_max_m.{}", name)), side, name,
                                    kMaxSideM));
    }
  }
  const Bounds bounds{scene.bounds_min_m, scene.bounds_max_m};
  scene.floor_albedo = static_cast<float>(
      c.get<double>("floor_albedo", scene.floor_albedo, Range<double>{0.0, 1.0}));
  scene.grid_resolution_m =
      get_checked(c, "grid_resolution_m", scene.grid_resolution_m, Sign::kPositive);
  const Eigen::Vector2d side_m = scene.bounds_max_m - scene.bounds_min_m;
  const double cells = std::ceil(side_m.x() / scene.grid_resolution_m) *
                       std::ceil(side_m.y() / scene.grid_resolution_m);
  if (cells > kMaxGridCells) {
    throw ConfigError(fmt::format(
        "{}: {} m cells make {:.3g} of them on the {} x {} m floor; at most {:.3g} (a coarser "
        "grid or a smaller floor)",
        c.where("grid_resolution_m"), scene.grid_resolution_m, cells, side_m.x(), side_m.y(),
        kMaxGridCells));
  }
  scene.robot_radius_m = get_checked(c, "robot_radius_m", scene.robot_radius_m, Sign::kNonNegative);

  const Config start = require_section(c, "start", "a mapping {x_m, y_m, yaw_rad}");
  scene.start_m = {start.require<double>("x_m", Range<double>{bounds.min_m.x(), bounds.max_m.x()}),
                   start.require<double>("y_m", Range<double>{bounds.min_m.y(), bounds.max_m.y()}),
                   start.get<double>("yaw_rad", scene.start_m.z())};
  scene.goal_m = read_xy_in(c, "goal_m", bounds);
  scene.geodesic_m = get_checked(c, "geodesic_m", scene.geodesic_m, Sign::kNonNegative);
  for (const Config& p : c.sections("shortest_path_m")) {
    scene.shortest_path_m.push_back({p.require<double>("x"), p.require<double>("y")});
  }
  if (const std::optional<Config> dynamic = find_section(c, "dynamic")) {
    scene.dynamic = read_dynamic(*dynamic);
  }

  // write_scene always writes both lists (empty ones too): a file without them was cut short
  for (const char* list : {"objects", "movers"}) {
    if (!c.has(list)) {
      throw ConfigError(fmt::format(
          "{}: is required (a list, [] for none; a scene file without it may have been cut "
          "short)",
          c.where(list)));
    }
  }
  NameRegistry names;
  for (const Config& o : c.sections("objects")) scene.objects.push_back(read_object(o, names));
  for (const Config& m : c.sections("movers")) {
    scene.movers.push_back(read_mover(m, names, bounds));
  }
  c.finish();
  return scene;
}

}  // namespace

std::string scene_to_yaml(const Scene& scene) {
  YAML::Emitter out;
  out << YAML::Comment(kHeader) << YAML::Newline;
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << std::string(kSceneFormat);
  out << YAML::Key << "seed" << YAML::Value << fmt::format("{}", scene.seed);
  // only when nonzero, so that a task 0 file reads as it did before tasks
  if (scene.task != 0) out << YAML::Key << "task" << YAML::Value << fmt::format("{}", scene.task);
  emit_xy(out, "bounds_min_m", scene.bounds_min_m);
  emit_xy(out, "bounds_max_m", scene.bounds_max_m);
  out << YAML::Key << "floor_albedo" << YAML::Value << number(scene.floor_albedo);
  emit_number(out, "grid_resolution_m", scene.grid_resolution_m);
  emit_number(out, "robot_radius_m", scene.robot_radius_m);

  out << YAML::Key << "start" << YAML::Value << YAML::Flow << YAML::BeginMap;
  emit_number(out, "x_m", scene.start_m.x());
  emit_number(out, "y_m", scene.start_m.y());
  emit_number(out, "yaw_rad", scene.start_m.z());
  out << YAML::EndMap;
  emit_xy(out, "goal_m", scene.goal_m);
  emit_number(out, "geodesic_m", scene.geodesic_m);
  emit_points(out, "shortest_path_m", scene.shortest_path_m);

  out << YAML::Key << "dynamic" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "enabled" << YAML::Value << scene.dynamic.enabled;
  emit_number(out, "relocate_every_m", scene.dynamic.relocate_every_m);
  emit_number(out, "relocate_radius_m", scene.dynamic.relocate_radius_m);
  out << YAML::Key << "move_target" << YAML::Value << scene.dynamic.move_target;
  // written only when off, so that every scene file from before the key reads and hashes alike
  if (!scene.dynamic.relocate_objects) {
    out << YAML::Key << "relocate_objects" << YAML::Value << false;
  }
  emit_number(out, "mover_speed_mps", scene.dynamic.mover_speed_mps);
  out << YAML::EndMap;

  out << YAML::Key << "objects" << YAML::Value << YAML::BeginSeq;
  for (const SceneObject& object : scene.objects) emit_object(out, object);
  out << YAML::EndSeq;
  out << YAML::Key << "movers" << YAML::Value << YAML::BeginSeq;
  for (const MovingObstacle& mover : scene.movers) emit_mover(out, mover);
  out << YAML::EndSeq;
  out << YAML::EndMap;
  if (!out.good()) throw std::logic_error("scene_to_yaml: " + out.GetLastError());
  return std::string(out.c_str()) + "\n";
}

void write_scene(const Scene& scene, const std::filesystem::path& path) {
  const std::string text = scene_to_yaml(scene);
  // written beside it and renamed over it, so that a reader never finds half a scene
  std::filesystem::path partial = path;
  partial += fmt::format(".partial.{}", ::getpid());
  {
    std::ofstream file(partial, std::ios::binary | std::ios::trunc);
    file << text;
    file.close();
    if (!file) {
      std::error_code ignored;
      std::filesystem::remove(partial, ignored);
      throw std::runtime_error(fmt::format("write_scene: cannot write '{}'", path.string()));
    }
  }
  std::error_code ec;
  std::filesystem::rename(partial, path, ec);
  if (ec) {
    std::error_code ignored;
    std::filesystem::remove(partial, ignored);
    throw std::runtime_error(
        fmt::format("write_scene: cannot write '{}': {}", path.string(), ec.message()));
  }
}

Scene read_scene(const std::filesystem::path& path) { return scene_from(Config::load_file(path)); }

Scene parse_scene(const std::string& yaml, const std::string& origin) {
  return scene_from(Config::from_string(yaml, origin));
}

}  // namespace quadnav::sim

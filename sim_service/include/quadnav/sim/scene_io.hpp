#pragma once
// Scene files: a readable YAML form of Scene that reads back to identical values, and a strict
// reader that names the file and the key of every problem.

#include <filesystem>
#include <string>
#include <string_view>

#include "quadnav/sim/scene.hpp"

namespace quadnav::sim {

/// The `format:` of the files this code writes and reads.
inline constexpr std::string_view kSceneFormat = "quadnav-scene-1";

/// The scene as YAML: a comment header, `format: quadnav-scene-1`, then every field. Numbers are
/// written in the shortest form that reads back to the same double (or float), so
/// parse_scene(scene_to_yaml(s)) == s field by field. The same scene gives the same bytes.
std::string scene_to_yaml(const Scene& scene);

/// Writes scene_to_yaml(scene) to `path`. Throws std::runtime_error when it cannot.
void write_scene(const Scene& scene, const std::filesystem::path& path);

/// Reads a scene file. Throws services::ConfigError naming the file and the key when the file
/// is missing or not valid YAML, a key is unknown, missing or of the wrong type, the format is
/// not kSceneFormat, a size or speed is not positive, an albedo is outside [0, 1], a shape is
/// not box, cylinder or sphere (or a cylinder's or sphere's extents disagree), an object or
/// mover name repeats, a mover has fewer than two waypoints, or the start, goal or a waypoint
/// lies outside the floor bounds.
///
/// Required: format, bounds_min_m, bounds_max_m, start, goal_m; per object name, kind, shape,
/// size_m, position_m; per mover name and waypoints_m. Everything else defaults as in Scene.
Scene read_scene(const std::filesystem::path& path);

/// As read_scene, from YAML text; `origin` stands for the file name in messages.
Scene parse_scene(const std::string& yaml, const std::string& origin);

}  // namespace quadnav::sim

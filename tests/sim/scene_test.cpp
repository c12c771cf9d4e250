// Scenes: generator determinism and validity, tasks in one seed's rooms, occupancy grid and
// geodesics, YAML round trip, rejection of malformed specs, and the seed split.

#include <fmt/format.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "quadnav/services/config.hpp"
#include "quadnav/sim/occupancy.hpp"
#include "quadnav/sim/scene_generator.hpp"
#include "quadnav/sim/scene_io.hpp"
#include "quadnav/sim/scene_split.hpp"
#include "test_support.hpp"

namespace quadnav::sim {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

constexpr uint64_t kValidatedSeeds = 60;

using quadnav::testing::TempDir;

std::string file_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

template <class F>
std::string config_error_of(F&& f) {
  try {
    f();
  } catch (const services::ConfigError& e) {
    return e.what();
  }
  return "no ConfigError";
}

// the mean wall time of `runs` calls of f
template <class F>
double mean_ms(int runs, F&& f) {
  const auto begin = std::chrono::steady_clock::now();
  for (int i = 0; i < runs; ++i) f();
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - begin)
             .count() /
         runs;
}

GeneratorOptions options_for(uint64_t seed, bool dynamic = false) {
  GeneratorOptions options;
  options.seed = seed;
  options.dynamic = dynamic;
  return options;
}

// ---- generator

TEST(SceneRng, ConversionsAreFixedAndInRange) {
  // std::mt19937_64 with the default seed gives 14514284786278117030 first (the standard fixes
  // the engine); the conversions on top are ours, so their values are pinned here
  SceneRng rng(std::mt19937_64::default_seed);
  EXPECT_EQ(rng.uniform_int(0, 99), 30);  // 14514284786278117030 % 100
  std::mt19937_64 engine;
  engine.discard(1);
  EXPECT_EQ(rng.uniform(0.0, 1.0), static_cast<double>(engine() >> 11) * 0x1p-53);
  SceneRng a(7);
  for (int i = 0; i < 10000; ++i) {
    const double u = a.uniform(-2.0, 3.0);
    ASSERT_GE(u, -2.0);
    ASSERT_LT(u, 3.0);
  }
  std::set<int> seen;
  for (int i = 0; i < 1000; ++i) seen.insert(a.uniform_int(-1, 2));
  EXPECT_EQ(seen, (std::set<int>{-1, 0, 1, 2}));
}

TEST(SceneGenerator, SameSeedGivesByteIdenticalYaml) {
  const TempDir dir;
  for (const bool dynamic : {false, true}) {
    const std::filesystem::path first = dir.path() / fmt::format("same_seed_{}_a.yaml", dynamic);
    const std::filesystem::path second = dir.path() / fmt::format("same_seed_{}_b.yaml", dynamic);
    write_scene(generate_scene(options_for(kTrainSeeds[0], dynamic)), first);
    write_scene(generate_scene(options_for(kTrainSeeds[0], dynamic)), second);
    const std::string bytes = file_bytes(first);
    EXPECT_FALSE(bytes.empty());
    EXPECT_EQ(bytes, file_bytes(second)) << "dynamic " << dynamic;
  }
}

uint64_t fnv1a(const std::string& text) {
  constexpr uint64_t kOffsetBasis = 14695981039346656037ull;
  constexpr uint64_t kPrime = 1099511628211ull;
  uint64_t hash = kOffsetBasis;
  for (const unsigned char c : text) hash = (hash ^ c) * kPrime;
  return hash;
}

TEST(SceneGenerator, ScenesArePinnedAcrossMachines) {
  // the bytes of two scenes, the same with every compiler, standard library and machine; a
  // change here changes every scene, so update the hashes only for a deliberate change
  const std::string still = scene_to_yaml(generate_scene(options_for(kTrainSeeds[0])));
  const std::string dynamic = scene_to_yaml(generate_scene(options_for(kTrainSeeds[0], true)));
  // (2026-12-24: the stored shortest path walks over the small objects and under desk tops;
  // 2026-12-25: pulled straight)
  EXPECT_EQ(fnv1a(still), 17219416702868915599u);
  EXPECT_EQ(fnv1a(dynamic), 8656877215724741472u);
}

TEST(SceneGenerator, StraightPathScenesArePinnedAcrossMachines) {
  // table4's straight paths, as ScenesArePinnedAcrossMachines (until 2026-12-24 two draws sat
  // in one call's arguments, whose order another compiler may choose otherwise)
  StraightPathOptions o;
  o.seed = 2000000;
  const std::string text = scene_to_yaml(generate_straight_path_scene(o));
  EXPECT_EQ(fnv1a(text), 553679171922506298u);
}

TEST(SceneGenerator, DifferentSeedsGiveDifferentScenes) {
  const std::string a = scene_to_yaml(generate_scene(options_for(1)));
  const std::string b = scene_to_yaml(generate_scene(options_for(2)));
  EXPECT_NE(a, b);
}

bool footprints_overlap(const SceneObject& a, const SceneObject& b) {
  // furniture is turned by quarter turns, so footprints are axis-aligned
  auto extent = [](const SceneObject& o) {
    const bool turned = std::abs(std::sin(o.yaw_rad)) > 0.5;
    return turned ? Eigen::Vector2d(o.size_m.y(), o.size_m.x()) : o.size_m.head<2>().eval();
  };
  const Eigen::Vector2d gap = (a.position_m.head<2>() - b.position_m.head<2>()).cwiseAbs();
  return (gap.array() < 0.5 * (extent(a) + extent(b)).array()).all();
}

// checks what every generated scene promises
void expect_valid_scene(const Scene& scene) {
  const OccupancyGrid grid(scene);
  const Eigen::Vector2d start = scene.start_m.head<2>();
  const double euclidean_m = (scene.goal_m - start).norm();
  EXPECT_GE(euclidean_m, kMinStartGoalDistanceM);
  EXPECT_LE(euclidean_m, kMaxStartGoalDistanceM);
  EXPECT_TRUE(grid.free_at(start));
  EXPECT_TRUE(grid.free_at(scene.goal_m));
  EXPECT_GE(scene.geodesic_m, euclidean_m - scene.grid_resolution_m);

  // reachable without walking under anything; the stored shortest path is the one the robot
  // can walk, under desk tops too, and no longer
  const std::optional<GridPath> around = grid.shortest_path(start, scene.goal_m);
  ASSERT_TRUE(around.has_value()) << "goal unreachable";
  const OccupancyGrid walkable(scene, scene.robot_radius_m, kRobotClearanceM, kRobotWalkOverM);
  const std::optional<GridPath> path = walkable.shortest_path(start, scene.goal_m);
  ASSERT_TRUE(path.has_value());
  // that path pulled straight: never longer than the grid's route, never shorter than the
  // straight line
  const GridPath pulled = walkable.straightened(*path);
  EXPECT_NEAR(pulled.length_m, scene.geodesic_m, 1e-3);
  for (size_t i = 1; i < pulled.waypoints_m.size(); ++i) {
    EXPECT_TRUE(walkable.line_of_sight(pulled.waypoints_m[i - 1], pulled.waypoints_m[i]))
        << "leg " << i << " crosses a blocked cell";
  }
  EXPECT_LE(scene.geodesic_m, path->length_m + 1e-3);
  EXPECT_GE(scene.geodesic_m, euclidean_m - 1e-4);  // stored to 0.1 mm
  EXPECT_LE(scene.geodesic_m, around->length_m * 1.005 + 1e-3);
  ASSERT_GE(scene.shortest_path_m.size(), 2u);
  EXPECT_EQ(scene.shortest_path_m.front(), start);
  EXPECT_EQ(scene.shortest_path_m.back(), scene.goal_m);
  for (const Eigen::Vector2d& p : scene.shortest_path_m) {
    EXPECT_TRUE(walkable.free_at(p)) << "waypoint " << p.transpose() << " is blocked";
  }

  int small = 0, steppable = 0;
  std::set<std::string> names;
  std::map<std::string, float> group_albedo;
  std::set<float> albedos;
  std::map<std::string, int> chair_legs;
  std::vector<const SceneObject*> furniture;
  for (const SceneObject& o : scene.objects) {
    EXPECT_TRUE(names.insert(o.name).second) << "duplicate " << o.name;
    EXPECT_TRUE((o.size_m.array() > 0.0).all()) << o.name;
    EXPECT_GE(std::abs(o.albedo - scene.floor_albedo), 0.15f - 1e-6f) << o.name;
    if (group_albedo.emplace(o.group, o.albedo).second) {
      EXPECT_TRUE(albedos.insert(o.albedo).second) << "albedo of " << o.group << " reused";
    } else {
      EXPECT_EQ(group_albedo[o.group], o.albedo) << o.name;
    }
    if (o.kind.rfind("ycb_", 0) == 0) {
      ++small;
      EXPECT_TRUE(o.movable) << o.name;
      EXPECT_EQ(o.steppable, o.size_m.z() <= kSteppableHeightM) << o.name;
      EXPECT_DOUBLE_EQ(o.position_m.z(), 0.5 * o.size_m.z()) << o.name;
      steppable += o.steppable ? 1 : 0;
    } else {
      EXPECT_FALSE(o.movable) << o.name;
      EXPECT_FALSE(o.steppable) << o.name;
    }
    if (o.kind == "chair" && o.shape == Shape::kCylinder) ++chair_legs[o.group];
    if (o.name == o.group && (o.kind == "sofa" || o.kind == "cabinet")) furniture.push_back(&o);
    if (o.name.ends_with("_seat") || o.name.ends_with("_top")) furniture.push_back(&o);
  }
  // interior walls are two segments either side of a doorway
  int doorways = 0;
  for (const SceneObject& a : scene.objects) {
    if (a.kind != "wall" || !a.name.ends_with("_a")) continue;
    const auto b = std::find_if(scene.objects.begin(), scene.objects.end(),
                                [&](const SceneObject& o) { return o.name == a.group + "_b"; });
    ASSERT_NE(b, scene.objects.end()) << a.name;
    const int along = a.size_m.x() > a.size_m.y() ? 0 : 1;
    const double gap_m = std::abs(b->position_m[along] - a.position_m[along]) -
                         0.5 * (a.size_m[along] + b->size_m[along]);
    EXPECT_GE(gap_m, 0.9 - 1e-9) << a.group;
    ++doorways;
  }
  EXPECT_GE(doorways, 1);
  EXPECT_LE(doorways, 3);
  EXPECT_EQ(small, kSmallObjectsPerScene);
  EXPECT_GE(steppable, 1);
  EXPECT_LE(steppable, kSmallObjectsPerScene - 1);
  for (const auto& [chair, legs] : chair_legs) EXPECT_EQ(legs, 4) << chair;
  for (size_t i = 0; i < furniture.size(); ++i) {
    for (size_t j = i + 1; j < furniture.size(); ++j) {
      EXPECT_FALSE(footprints_overlap(*furniture[i], *furniture[j]))
          << furniture[i]->name << " overlaps " << furniture[j]->name;
    }
  }

  EXPECT_EQ(scene.dynamic.enabled, !scene.movers.empty());
  const OccupancyGrid person_grid(scene, 0.5 * MovingObstacle{}.size_m.x());
  for (const MovingObstacle& m : scene.movers) {
    ASSERT_EQ(m.waypoints_m.size(), 2u);
    const Eigen::Vector2d a = m.waypoints_m[0], b = m.waypoints_m[1];
    const int samples = static_cast<int>((b - a).norm() / (0.5 * scene.grid_resolution_m)) + 1;
    for (int k = 0; k <= samples; ++k) {
      const Eigen::Vector2d p = a + (b - a) * (static_cast<double>(k) / samples);
      EXPECT_TRUE(person_grid.free_at(p)) << m.name << " walks through " << p.transpose();
    }
    EXPECT_GE((a - start).norm(), 1.0) << m.name;
    EXPECT_EQ(m.speed_mps, scene.dynamic.mover_speed_mps);
  }
}

TEST(SceneGenerator, SeedsGiveValidEpisodes) {
  double euclidean_sum_m = 0.0, geodesic_sum_m = 0.0;
  for (uint64_t seed = 0; seed < kValidatedSeeds; ++seed) {
    SCOPED_TRACE(fmt::format("seed {}", seed));
    const Scene scene = generate_scene(options_for(seed, seed % 2 == 1));
    EXPECT_EQ(scene.seed, seed);
    expect_valid_scene(scene);
    euclidean_sum_m += (scene.goal_m - scene.start_m.head<2>()).norm();
    geodesic_sum_m += scene.geodesic_m;
  }
  fmt::print("[ info     ] {} seeds: mean start-goal {:.2f} m Euclidean, {:.2f} m geodesic\n",
             kValidatedSeeds, euclidean_sum_m / kValidatedSeeds, geodesic_sum_m / kValidatedSeeds);
}

TEST(SceneGenerator, SplitSeedsGiveValidEpisodes) {
  for (const uint64_t seed : kTrainSeeds) {
    SCOPED_TRACE(fmt::format("train seed {}", seed));
    expect_valid_scene(generate_scene(options_for(seed)));
  }
  for (const uint64_t seed : kTestSeeds) {
    SCOPED_TRACE(fmt::format("test seed {}", seed));
    expect_valid_scene(generate_scene(options_for(seed)));
  }
}

TEST(SceneGenerator, DynamicModeFillsRulesAndMovers) {
  GeneratorOptions options = options_for(kTrainSeeds[1], true);
  options.move_target = true;
  options.mover_speed_mps = 0.5;
  const Scene scene = generate_scene(options);
  EXPECT_TRUE(scene.dynamic.enabled);
  EXPECT_TRUE(scene.dynamic.move_target);
  EXPECT_EQ(scene.dynamic.relocate_every_m, 1.0);
  EXPECT_EQ(scene.dynamic.relocate_radius_m, 1.0);
  EXPECT_EQ(scene.dynamic.mover_speed_mps, 0.5);
  EXPECT_GE(scene.movers.size(), 1u);
  EXPECT_LE(scene.movers.size(), 2u);
  for (const MovingObstacle& m : scene.movers) {
    EXPECT_EQ(m.speed_mps, 0.5);
    EXPECT_EQ(m.size_m, Eigen::Vector3d(0.4, 0.4, 1.7));
  }
  const Scene still = generate_scene(options_for(kTrainSeeds[1]));
  EXPECT_FALSE(still.dynamic.enabled);
  EXPECT_TRUE(still.movers.empty());
}

TEST(SceneGenerator, RejectsBadOptions) {
  GeneratorOptions options;
  options.move_target = true;  // without dynamic
  EXPECT_THROW(generate_scene(options), std::invalid_argument);
  options = GeneratorOptions{};
  options.grid_resolution_m = 0.0;
  EXPECT_THROW(generate_scene(options), std::invalid_argument);
}

// ---- tasks: several episodes in one seed's rooms

GeneratorOptions task_options(uint64_t seed, uint32_t task, bool dynamic = false) {
  GeneratorOptions options = options_for(seed, dynamic);
  options.task = task;
  return options;
}

bool is_small_object(const SceneObject& o) { return o.kind.rfind("ycb_", 0) == 0; }

// the walls and furniture, in order
std::vector<SceneObject> rooms_of(const Scene& scene) {
  std::vector<SceneObject> out;
  for (const SceneObject& o : scene.objects) {
    if (!is_small_object(o)) out.push_back(o);
  }
  return out;
}

TEST(SceneTasks, TaskStreamSeedIsPinnedAndSpreads) {
  // splitmix64(splitmix64(seed) ^ task), the values from an independent implementation
  EXPECT_EQ(task_stream_seed(0, 0), 12035550249420947055u);
  EXPECT_EQ(task_stream_seed(0, 1), 627405149472732430u);
  EXPECT_EQ(task_stream_seed(1000, 1), 3695020153802490243u);
  EXPECT_EQ(task_stream_seed(2000, 7), 10816181968791765557u);
  EXPECT_EQ(task_stream_seed(UINT64_MAX, UINT32_MAX), 16813757279435679236u);
  std::set<uint64_t> streams;
  for (uint64_t seed = 0; seed < 10; ++seed) {
    for (uint32_t task = 0; task < 1000; ++task) streams.insert(task_stream_seed(seed, task));
  }
  EXPECT_EQ(streams.size(), 10u * 1000u);
}

TEST(SceneTasks, TasksShareTheRoomsOfTaskZeroWithOtherEpisodes) {
  for (const bool dynamic : {false, true}) {
    for (const uint64_t seed : {kTrainSeeds[0], kTrainSeeds[3], uint64_t{7}}) {
      const Scene base = generate_scene(task_options(seed, 0, dynamic));
      EXPECT_EQ(base.task, 0u);
      const std::vector<SceneObject> rooms = rooms_of(base);
      for (uint32_t task = 1; task <= 3; ++task) {
        SCOPED_TRACE(fmt::format("seed {} task {} dynamic {}", seed, task, dynamic));
        const Scene scene = generate_scene(task_options(seed, task, dynamic));
        EXPECT_EQ(scene.seed, seed);
        EXPECT_EQ(scene.task, task);
        EXPECT_EQ(scene.bounds_min_m, base.bounds_min_m);
        EXPECT_EQ(scene.bounds_max_m, base.bounds_max_m);
        const std::vector<SceneObject> same_rooms = rooms_of(scene);
        ASSERT_EQ(same_rooms.size(), rooms.size());
        for (size_t i = 0; i < rooms.size(); ++i) {
          SCOPED_TRACE(rooms[i].name);
          EXPECT_EQ(same_rooms[i].name, rooms[i].name);
          EXPECT_EQ(same_rooms[i].group, rooms[i].group);
          EXPECT_EQ(same_rooms[i].kind, rooms[i].kind);
          EXPECT_EQ(same_rooms[i].shape, rooms[i].shape);
          EXPECT_EQ(same_rooms[i].size_m, rooms[i].size_m);
          EXPECT_EQ(same_rooms[i].position_m, rooms[i].position_m);
          EXPECT_EQ(same_rooms[i].yaw_rad, rooms[i].yaw_rad);
          EXPECT_EQ(same_rooms[i].albedo, rooms[i].albedo);
        }
        EXPECT_TRUE(scene.start_m != base.start_m || scene.goal_m != base.goal_m);
        EXPECT_EQ(scene.dynamic.enabled, dynamic);
        expect_valid_scene(scene);
      }
    }
  }
}

TEST(SceneTasks, TaskSceneIsTheSameEveryTime) {
  for (const bool dynamic : {false, true}) {
    SCOPED_TRACE(fmt::format("dynamic {}", dynamic));
    const std::string first =
        scene_to_yaml(generate_scene(task_options(kTrainSeeds[0], 2, dynamic)));
    const std::string second =
        scene_to_yaml(generate_scene(task_options(kTrainSeeds[0], 2, dynamic)));
    EXPECT_EQ(first, second);
    EXPECT_THAT(first, HasSubstr("\ntask: 2\n"));
    EXPECT_NE(first, scene_to_yaml(generate_scene(task_options(kTrainSeeds[0], 3, dynamic))));
    const std::string base =
        scene_to_yaml(generate_scene(task_options(kTrainSeeds[0], 0, dynamic)));
    EXPECT_EQ(base.find("\ntask:"), std::string::npos);  // task 0 files are as before tasks
  }
}

TEST(SceneTasks, TaskScenesArePinnedAcrossMachines) {
  // as ScenesArePinnedAcrossMachines, for a task's own stream in the seed's rooms
  const std::string still = scene_to_yaml(generate_scene(task_options(kTrainSeeds[0], 1)));
  const std::string dynamic = scene_to_yaml(generate_scene(task_options(kTrainSeeds[0], 1, true)));
  EXPECT_EQ(fnv1a(still), 1459714984711802446u);
  EXPECT_EQ(fnv1a(dynamic), 2519502713138320483u);
}

TEST(SceneTasks, TasksGiveValidEpisodes) {
  constexpr uint32_t kTasks = 20;
  for (const uint64_t seed : {uint64_t{1}, uint64_t{42}, kTrainSeeds[5]}) {
    std::set<std::pair<double, double>> starts;
    for (uint32_t task = 1; task <= kTasks; ++task) {
      SCOPED_TRACE(fmt::format("seed {} task {}", seed, task));
      const Scene scene = generate_scene(task_options(seed, task, seed == 42));
      const double euclidean_m = (scene.goal_m - scene.start_m.head<2>()).norm();
      EXPECT_GE(euclidean_m, kMinStartGoalDistanceM);
      EXPECT_LE(euclidean_m, kMaxStartGoalDistanceM);
      expect_valid_scene(scene);
      starts.emplace(scene.start_m.x(), scene.start_m.y());
    }
    EXPECT_EQ(starts.size(), kTasks) << "seed " << seed << ": tasks repeat a start";
  }
}

TEST(SceneTasks, FailureNamesSeedAndTask) {
  // a robot too wide for any room: task 0's layouts all fail, so task 5 does too
  GeneratorOptions options = task_options(7, 5);
  options.robot_radius_m = 3.0;
  options.max_attempts = 2;
  try {
    generate_scene(options);
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(std::string(e.what()), HasSubstr("seed 7 task 5"));
  }
}

// ---- occupancy grid

Scene empty_floor(double x_m, double y_m) {
  Scene scene;
  scene.bounds_max_m = {x_m, y_m};
  return scene;
}

SceneObject box(const std::string& name, const Eigen::Vector3d& size_m, const Eigen::Vector2d& xy_m,
                double yaw_rad = 0.0) {
  SceneObject o;
  o.name = o.group = name;
  o.kind = "wall";
  o.size_m = size_m;
  o.position_m = {xy_m.x(), xy_m.y(), 0.5 * size_m.z()};
  o.yaw_rad = yaw_rad;
  return o;
}

TEST(OccupancyGrid, RotatedBoxIsRasterisedExactly) {
  Scene scene = empty_floor(4.0, 4.0);
  const Eigen::Vector2d c(2.025, 2.025);  // a cell centre
  scene.objects.push_back(box("bar", {1.0, 0.2, 0.5}, c, std::numbers::pi / 4));
  const OccupancyGrid grid(scene);
  const double res = scene.grid_resolution_m;
  // along the bar's long axis, cells step 0.0707 m; the inflated end is at 0.5 + 0.18 = 0.68
  EXPECT_FALSE(grid.free_at(c + 9 * res * Eigen::Vector2d(1, 1)));  // 0.636 m out
  EXPECT_TRUE(
      grid.free_at(c + 10 * res * Eigen::Vector2d(1, 1)));  // 0.707 m (its AABB would block)
  // across it the inflated side is at 0.1 + 0.18 = 0.28
  EXPECT_FALSE(grid.free_at(c + 3 * res * Eigen::Vector2d(-1, 1)));  // 0.212 m
  EXPECT_TRUE(grid.free_at(c + 4 * res * Eigen::Vector2d(-1, 1)));   // 0.283 m
}

TEST(OccupancyGrid, CornersAreRoundedCylindersAreDiscsAndSteppablesPass) {
  Scene scene = empty_floor(4.0, 4.0);
  const Eigen::Vector2d c(1.025, 1.025);
  scene.objects.push_back(box("square", {0.5, 0.5, 0.5}, c));
  SceneObject can = box("can", {0.2, 0.2, 0.3}, {3.025, 3.025});
  can.shape = Shape::kCylinder;
  scene.objects.push_back(can);
  SceneObject flat = box("flat", {1.0, 1.0, 0.05}, {3.025, 1.025});
  flat.steppable = true;
  scene.objects.push_back(flat);
  const OccupancyGrid grid(scene);
  // 0.15 m beyond both sides of a corner is 0.212 m from it: free; beyond one side only: blocked
  EXPECT_TRUE(grid.free_at(c + Eigen::Vector2d(0.4, 0.4)));
  EXPECT_FALSE(grid.free_at(c + Eigen::Vector2d(0.4, 0.25)));
  // the can's disc: radius 0.1 + 0.18
  EXPECT_FALSE(grid.free_at({3.025 + 0.25, 3.025}));
  EXPECT_FALSE(grid.free_at({3.025 + 0.15, 3.025 + 0.15}));  // 0.212 m
  EXPECT_TRUE(grid.free_at({3.025 + 0.2, 3.025 + 0.2}));     // 0.283 m
  EXPECT_TRUE(grid.free_at({3.025, 1.025}));                 // on the steppable one
  // off the floor, and within the robot radius of its edge
  EXPECT_FALSE(grid.free_at({-0.1, 2.0}));
  EXPECT_FALSE(grid.free_at({2.0, 4.1}));
  EXPECT_FALSE(grid.free_at({0.125, 2.0}));
  EXPECT_TRUE(grid.free_at({0.225, 2.0}));
}

// a desk top (underside 0.69 m) and a small movable box (0.21 m) block the grid the generator
// places by, not the one the robot walks on (kRobotClearanceM, kRobotWalkOverM); a crate, and
// a box as low but fixed, block both
TEST(OccupancyGrid, WhatTheRobotWalksUnderOrOverBlocksOnlyWhenAsked) {
  Scene scene = empty_floor(4.0, 4.0);
  SceneObject top = box("desk_top", {1.2, 0.6, 0.02}, {1.025, 1.025});
  top.position_m.z() = 0.70;
  scene.objects.push_back(top);
  scene.objects.push_back(box("crate", {0.4, 0.4, 0.4}, {3.025, 1.025}));
  SceneObject cracker = box("cracker_box", {0.06, 0.158, 0.21}, {1.025, 3.025});
  cracker.movable = true;
  scene.objects.push_back(cracker);
  scene.objects.push_back(box("kerb", {0.06, 0.158, 0.21}, {3.025, 3.025}));
  const OccupancyGrid placing(scene);
  const OccupancyGrid walking(scene, scene.robot_radius_m, kRobotClearanceM, kRobotWalkOverM);
  for (const Eigen::Vector2d& p : {Eigen::Vector2d(1.025, 1.025), Eigen::Vector2d(1.025, 3.025)}) {
    EXPECT_FALSE(placing.free_at(p)) << p.transpose();
    EXPECT_TRUE(walking.free_at(p)) << p.transpose();
  }
  for (const Eigen::Vector2d& p : {Eigen::Vector2d(3.025, 1.025), Eigen::Vector2d(3.025, 3.025)}) {
    EXPECT_FALSE(placing.free_at(p)) << p.transpose();
    EXPECT_FALSE(walking.free_at(p)) << p.transpose();
  }
}

// a 6 x 4 m floor split at x = 3 by a wall with a doorway for y in [2.5, 3.5]
Scene doorway_scene() {
  Scene scene = empty_floor(6.0, 4.0);
  scene.objects.push_back(box("wall_a", {0.1, 2.5, 1.0}, {3.0, 1.25}));
  scene.objects.push_back(box("wall_b", {0.1, 0.5, 1.0}, {3.0, 3.75}));
  return scene;
}

TEST(OccupancyGrid, ShortestPathThroughADoorway) {
  const Scene scene = doorway_scene();
  const OccupancyGrid grid(scene);
  const Eigen::Vector2d start(1.025, 1.025), goal(4.975, 1.025);  // cell centres
  const std::optional<GridPath> path = grid.shortest_path(start, goal);
  ASSERT_TRUE(path.has_value());
  // the first free row over the wall end is y = 2.725 (the inflated wall reaches 2.68); an
  // octile path advancing dx while rising and falling dy each costs dx + (sqrt 2 - 1) 2 dy
  const double dx_m = 4.975 - 1.025;
  const double dy_m = 2.725 - 1.025;
  const double expected_m = dx_m + (std::numbers::sqrt2 - 1.0) * 2.0 * dy_m;
  EXPECT_NEAR(path->length_m, expected_m, 2 * scene.grid_resolution_m);
  EXPECT_EQ(path->waypoints_m.front(), start);
  EXPECT_EQ(path->waypoints_m.back(), goal);
  const double top_m = std::max_element(path->waypoints_m.begin(), path->waypoints_m.end(),
                                        [](const auto& a, const auto& b) { return a.y() < b.y(); })
                           ->y();
  EXPECT_GT(top_m, 2.68);  // through the doorway
  EXPECT_LT(top_m, 3.32);
  for (const Eigen::Vector2d& p : path->waypoints_m) EXPECT_TRUE(grid.free_at(p));

  // both ends are cell centres, so the field and the path measure the same octile route
  const GeodesicField field = grid.geodesic_field(goal);
  EXPECT_NEAR(field.distance_m(start), path->length_m, 1e-6);
  EXPECT_NEAR(field.distance_m(goal), 0.0, 1e-9);
  // between cell centres it interpolates
  const double nearby_m = field.distance_m(start + Eigen::Vector2d(0.01, 0.02));
  EXPECT_NEAR(nearby_m, path->length_m, scene.grid_resolution_m);
  EXPECT_EQ(field.distance_m({3.0, 1.0}), std::numeric_limits<double>::infinity());  // the wall
}

// SPL's shortest path: the grid's zigzag pulled straight through the doorway
TEST(OccupancyGrid, APathPulledStraightCutsTheGridsZigzag) {
  const Scene scene = doorway_scene();
  const OccupancyGrid grid(scene);
  const Eigen::Vector2d start(1.025, 1.025), goal(4.975, 1.025);
  const std::optional<GridPath> path = grid.shortest_path(start, goal);
  ASSERT_TRUE(path.has_value());
  const GridPath pulled = grid.straightened(*path);
  EXPECT_EQ(pulled.waypoints_m.front(), start);
  EXPECT_EQ(pulled.waypoints_m.back(), goal);
  EXPECT_LT(pulled.waypoints_m.size(), path->waypoints_m.size());
  for (size_t i = 1; i < pulled.waypoints_m.size(); ++i) {
    EXPECT_TRUE(grid.line_of_sight(pulled.waypoints_m[i - 1], pulled.waypoints_m[i])) << i;
  }
  // no shorter than the taut string over the inflated wall's end (its top at y = 2.68, x = 3),
  // and clearly shorter than the octile route (5.36 m)
  const double taut_m = 2.0 * std::hypot(3.0 - 1.025, 2.68 - 1.025);
  EXPECT_GE(pulled.length_m, taut_m - 1e-9);
  EXPECT_LT(pulled.length_m, path->length_m - 0.08);
  EXPECT_LT(pulled.length_m, taut_m + 0.15);
  // through the wall there is no line of sight, along the open floor there is
  EXPECT_FALSE(grid.line_of_sight(start, goal));
  EXPECT_TRUE(grid.line_of_sight(start, {2.5, 3.5}));
  EXPECT_FALSE(grid.line_of_sight(start, {-1.0, 1.0}));  // off the grid
  // a segment ending halfway along a diagonal step between cell centres ends on a cell corner,
  // and rounding may put that end in a side cell: on open floor it is still in sight (until
  // the end was caught on a boundary, the walk jumped the corner past it and refused a quarter
  // of such segments)
  const OccupancyGrid open_floor(empty_floor(6.0, 4.0));
  int refused = 0;
  for (int x = 10; x < 100; ++x) {
    for (int y = 10; y < 60; y += 7) {
      const Eigen::Vector2d a = open_floor.cell_centre_m({x, y});
      const Eigen::Vector2d b = open_floor.cell_centre_m({x + 1, y + 1});
      const Eigen::Vector2d c = open_floor.cell_centre_m({x + 1, y - 1});
      const Eigen::Vector2d from = open_floor.cell_centre_m({x - 3, y - 1});
      const std::array<Eigen::Vector2d, 2> ends{Eigen::Vector2d(a + (b - a) * 0.5),
                                                Eigen::Vector2d(a + (c - a) * 0.5)};
      for (const Eigen::Vector2d& end : ends) {
        refused += open_floor.line_of_sight(from, end) ? 0 : 1;
        refused += open_floor.line_of_sight(end, from) ? 0 : 1;
      }
    }
  }
  EXPECT_EQ(refused, 0);
  // a path of its two ends alone is kept as it is
  GridPath two;
  two.waypoints_m = {start, {2.0, 1.025}};
  two.length_m = 0.975;
  EXPECT_EQ(grid.straightened(two).waypoints_m, two.waypoints_m);
}

TEST(OccupancyGrid, ClosedDoorwayMeansUnreachable) {
  Scene scene = doorway_scene();
  scene.objects.push_back(box("door", {0.1, 1.0, 1.0}, {3.0, 3.0}));
  const OccupancyGrid grid(scene);
  const Eigen::Vector2d start(1.0, 1.0), goal(5.0, 1.0);
  EXPECT_FALSE(grid.shortest_path(start, goal).has_value());
  EXPECT_EQ(grid.geodesic_field(goal).distance_m(start), std::numeric_limits<double>::infinity());
  EXPECT_FALSE(grid.shortest_path({3.0, 1.0}, goal).has_value());  // starting in the wall
}

TEST(OccupancyGrid, FieldAgreesWithShortestPathAndTimings) {
  Scene scene;
  const double generate_ms =
      mean_ms(1, [&] { scene = generate_scene(options_for(kTrainSeeds[0])); });
  const Eigen::Vector2d start = scene.start_m.head<2>();

  constexpr int kRuns = 10;
  std::optional<OccupancyGrid> grid;
  std::optional<GeodesicField> field;
  std::optional<GridPath> path;
  const double grid_ms = mean_ms(kRuns, [&] { grid.emplace(scene); });
  const double field_ms = mean_ms(kRuns, [&] { field.emplace(*grid, scene.goal_m); });
  const double path_ms = mean_ms(kRuns, [&] { path = grid->shortest_path(start, scene.goal_m); });
  ASSERT_TRUE(path.has_value());
  EXPECT_NEAR(field->distance_m(start), path->length_m, 2 * scene.grid_resolution_m);
  EXPECT_NEAR(field->distance_m(scene.goal_m), 0.0, scene.grid_resolution_m);

  // queries on a lattice over the whole floor, walls and furniture included
  constexpr int kQueriesPerSide = 1000;
  const Eigen::Vector2d step = (scene.bounds_max_m - scene.bounds_min_m) / kQueriesPerSide;
  int reachable = 0;
  const double queries_ms = mean_ms(1, [&] {
    for (int i = 0; i < kQueriesPerSide; ++i) {
      for (int j = 0; j < kQueriesPerSide; ++j) {
        const Eigen::Vector2d p = step.cwiseProduct(Eigen::Vector2d(i, j));
        reachable += std::isfinite(field->distance_m(p)) ? 1 : 0;
      }
    }
  });
  const double query_ns = queries_ms * 1e6 / (kQueriesPerSide * kQueriesPerSide);
  EXPECT_GT(reachable, 0);

  // the largest floor the generator makes, 10 x 10 m (40k cells), empty
  const OccupancyGrid big_grid(empty_floor(10.0, 10.0));
  const double big_field_ms =
      mean_ms(kRuns, [&] { field.emplace(big_grid, Eigen::Vector2d(9, 9)); });
  EXPECT_NEAR(field->distance_m({1.0, 1.0}), 8.0 * std::numbers::sqrt2, scene.grid_resolution_m);

  fmt::print("[ timing   ] GeodesicField on an empty 10 x 10 m floor ({} cells): {:.2f} ms\n",
             big_grid.cols() * big_grid.rows(), big_field_ms);
  fmt::print(
      "[ timing   ] {:.1f} x {:.1f} m floor, {} x {} cells: generate_scene {:.1f} ms, grid "
      "{:.2f} ms, GeodesicField {:.2f} ms, shortest_path {:.2f} ms, distance_m {:.1f} ns "
      "({:.0f}% of queries reachable)\n",
      scene.bounds_max_m.x(), scene.bounds_max_m.y(), grid->cols(), grid->rows(), generate_ms,
      grid_ms, field_ms, path_ms, query_ns,
      100.0 * reachable / (kQueriesPerSide * kQueriesPerSide));
}

// ---- scene files

void expect_same_scene(const Scene& a, const Scene& b) {
  EXPECT_EQ(a.seed, b.seed);
  EXPECT_EQ(a.task, b.task);
  EXPECT_EQ(a.bounds_min_m, b.bounds_min_m);
  EXPECT_EQ(a.bounds_max_m, b.bounds_max_m);
  EXPECT_EQ(a.start_m, b.start_m);
  EXPECT_EQ(a.goal_m, b.goal_m);
  EXPECT_EQ(a.floor_albedo, b.floor_albedo);
  EXPECT_EQ(a.grid_resolution_m, b.grid_resolution_m);
  EXPECT_EQ(a.robot_radius_m, b.robot_radius_m);
  EXPECT_EQ(a.geodesic_m, b.geodesic_m);
  EXPECT_EQ(a.shortest_path_m, b.shortest_path_m);
  EXPECT_EQ(a.dynamic.enabled, b.dynamic.enabled);
  EXPECT_EQ(a.dynamic.relocate_every_m, b.dynamic.relocate_every_m);
  EXPECT_EQ(a.dynamic.relocate_radius_m, b.dynamic.relocate_radius_m);
  EXPECT_EQ(a.dynamic.move_target, b.dynamic.move_target);
  EXPECT_EQ(a.dynamic.relocate_objects, b.dynamic.relocate_objects);
  EXPECT_EQ(a.dynamic.mover_speed_mps, b.dynamic.mover_speed_mps);
  ASSERT_EQ(a.objects.size(), b.objects.size());
  for (size_t i = 0; i < a.objects.size(); ++i) {
    const SceneObject& x = a.objects[i];
    const SceneObject& y = b.objects[i];
    SCOPED_TRACE(x.name);
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.group, y.group);
    EXPECT_EQ(x.kind, y.kind);
    EXPECT_EQ(x.shape, y.shape);
    EXPECT_EQ(x.size_m, y.size_m);
    EXPECT_EQ(x.position_m, y.position_m);
    EXPECT_EQ(x.yaw_rad, y.yaw_rad);
    EXPECT_EQ(x.albedo, y.albedo);
    EXPECT_EQ(x.movable, y.movable);
    EXPECT_EQ(x.steppable, y.steppable);
    EXPECT_EQ(x.mass_kg, y.mass_kg);
  }
  ASSERT_EQ(a.movers.size(), b.movers.size());
  for (size_t i = 0; i < a.movers.size(); ++i) {
    const MovingObstacle& x = a.movers[i];
    const MovingObstacle& y = b.movers[i];
    SCOPED_TRACE(x.name);
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.shape, y.shape);
    EXPECT_EQ(x.size_m, y.size_m);
    EXPECT_EQ(x.waypoints_m, y.waypoints_m);
    EXPECT_EQ(x.speed_mps, y.speed_mps);
    EXPECT_EQ(x.albedo, y.albedo);
  }
}

TEST(SceneIo, WriteThenReadGivesTheSameScene) {
  const TempDir dir;
  for (uint64_t seed = 0; seed < 10; ++seed) {
    SCOPED_TRACE(fmt::format("seed {}", seed));
    const Scene scene = generate_scene(options_for(seed, seed % 2 == 0));
    const std::filesystem::path path = dir.path() / fmt::format("round_trip_{}.yaml", seed);
    write_scene(scene, path);
    const Scene back = read_scene(path);
    expect_same_scene(scene, back);
    EXPECT_EQ(scene_to_yaml(back), file_bytes(path));
  }
}

TEST(SceneIo, NumbersThatNeedAllDigitsSurvive) {
  Scene scene = doorway_scene();
  scene.start_m = {0.1 + 0.2, 1.0 / 3.0, -std::numbers::pi};
  scene.goal_m = {5.0 - 1e-15, std::nextafter(2.0, 3.0)};
  scene.geodesic_m = std::numbers::sqrt2 * 4.0;
  scene.objects[0].albedo = 0.1f + 0.2f;
  scene.objects[0].yaw_rad = 1e-300;
  scene.seed = UINT64_MAX;
  expect_same_scene(scene, parse_scene(scene_to_yaml(scene), "digits.yaml"));
}

TEST(SceneIo, FileHasHeaderAndFormat) {
  const std::string text = scene_to_yaml(doorway_scene());
  EXPECT_EQ(text.rfind("# quadnav scene:", 0), 0u);
  EXPECT_THAT(text, HasSubstr("\nformat: quadnav-scene-1\n"));
}

constexpr const char* kValidSpec = R"(format: quadnav-scene-1
seed: 7
bounds_min_m: {x: 0, y: 0}
bounds_max_m: {x: 6, y: 4}
start: {x_m: 1, y_m: 1, yaw_rad: 0}
goal_m: {x: 5, y: 1}
objects:
  - name: sofa_0
    kind: sofa
    shape: box
    size_m: {x: 0.8, y: 0.4, z: 0.4}
    position_m: {x: 3, y: 3, z: 0.2}
    albedo: 0.6
  - name: can_0
    kind: ycb_soup_can
    shape: cylinder
    size_m: {x: 0.066, y: 0.066, z: 0.101}
    position_m: {x: 2, y: 2, z: 0.0505}
movers:
  - name: person_0
    waypoints_m:
      - {x: 2, y: 0.5}
      - {x: 2, y: 3.5}
)";

TEST(SceneIo, HandWrittenSpecReadsWithDefaults) {
  const Scene scene = parse_scene(kValidSpec, "spec.yaml");
  EXPECT_EQ(scene.seed, 7u);
  ASSERT_EQ(scene.objects.size(), 2u);
  EXPECT_EQ(scene.objects[1].shape, Shape::kCylinder);
  EXPECT_EQ(scene.objects[1].group, "can_0");
  EXPECT_FLOAT_EQ(scene.objects[0].albedo, 0.6f);
  EXPECT_EQ(scene.grid_resolution_m, 0.05);
  ASSERT_EQ(scene.movers.size(), 1u);
  EXPECT_EQ(scene.movers[0].size_m, Eigen::Vector3d(0.4, 0.4, 1.7));
  EXPECT_FALSE(scene.dynamic.enabled);
}

struct BadSpec {
  const char* what;
  const char* replace;  // this text of kValidSpec ...
  const char* with;     // ... by this
  const char* key;      // the key the message must name
  const char* message;  // and what it must say
};

TEST(SceneIo, MalformedSpecsAreRejectedNamingFileAndKey) {
  const std::vector<BadSpec> cases = {
      {"unknown top-level key", "seed: 7\n", "seed: 7\ncolour: red\n", "'colour'",
       "unknown key (colour)"},
      {"unknown object key", "    albedo: 0.6\n", "    albedo: 0.6\n    colour: red\n",
       "'objects[0].colour'", "unknown key"},
      {"unknown vector key", "{x: 0.8, y: 0.4, z: 0.4}", "{x: 0.8, y: 0.4, z: 0.4, w: 1}",
       "'objects[0].size_m.w'", "unknown key"},
      {"wrong type", "seed: 7", "seed: seven", "'seed'", "expected a non-negative integer"},
      {"wrong type in a vector", "{x: 0.8, y: 0.4", "{x: big, y: 0.4", "'objects[0].size_m.x'",
       "expected a number"},
      {"vector as a scalar", "position_m: {x: 3, y: 3, z: 0.2}", "position_m: 3",
       "'objects[0].position_m'", "expected a mapping"},
      {"missing format", "format: quadnav-scene-1\n", "", "'format'", "is required"},
      {"missing object kind", "    kind: sofa\n", "", "'objects[0].kind'", "is required"},
      {"missing object size", "    size_m: {x: 0.8, y: 0.4, z: 0.4}\n", "", "'objects[0].size_m'",
       "is required"},
      {"missing goal", "goal_m: {x: 5, y: 1}\n", "", "'goal_m'", "is required"},
      {"missing goal coordinate", "goal_m: {x: 5, y: 1}", "goal_m: {x: 5}", "'goal_m.y'",
       "is required"},
      {"missing bounds", "bounds_max_m: {x: 6, y: 4}\n", "", "'bounds_max_m'", "is required"},
      {"missing start", "start: {x_m: 1, y_m: 1, yaw_rad: 0}\n", "", "'start'", "is required"},
      {"missing mover name", "  - name: person_0\n    waypoints_m:", "  - waypoints_m:",
       "'movers[0].name'", "is required"},
      {"zero size", "{x: 0.8, y: 0.4, z: 0.4}", "{x: 0.8, y: 0, z: 0.4}", "'objects[0].size_m.y'",
       "must be positive, got 0"},
      {"negative size", "{x: 0.066, y: 0.066, z: 0.101}", "{x: 0.066, y: 0.066, z: -0.1}",
       "'objects[1].size_m.z'", "must be positive, got -0.1"},
      {"zero resolution", "seed: 7\n", "seed: 7\ngrid_resolution_m: 0\n", "'grid_resolution_m'",
       "must be positive"},
      {"albedo above 1", "albedo: 0.6", "albedo: 1.5", "'objects[0].albedo'",
       "out of range [0, 1]"},
      {"albedo below 0", "albedo: 0.6", "albedo: -0.1", "'objects[0].albedo'",
       "out of range [0, 1]"},
      {"negative mass", "    albedo: 0.6\n", "    albedo: 0.6\n    mass_kg: -0.2\n",
       "'objects[0].mass_kg'", "out of range [0, 1000]"},
      {"mass not a number", "    albedo: 0.6\n", "    albedo: 0.6\n    mass_kg: heavy\n",
       "'objects[0].mass_kg'", "expected a number"},
      {"unknown shape", "shape: box", "shape: cone", "'objects[0].shape'",
       "'cone' is not one of: box, cylinder, sphere"},
      {"cylinder of two diameters", "{x: 0.066, y: 0.066", "{x: 0.066, y: 0.07",
       "'objects[1].size_m'", "must be equal"},
      {"duplicate object name", "name: can_0", "name: sofa_0", "'objects[1].name'",
       "duplicate name 'sofa_0' (first used by objects[0])"},
      {"mover named like an object", "name: person_0", "name: can_0", "'movers[0].name'",
       "duplicate name 'can_0'"},
      {"one waypoint", "      - {x: 2, y: 3.5}\n", "", "'movers[0].waypoints_m'",
       "at least 2 waypoints, got 1"},
      {"waypoint off the floor", "{x: 2, y: 3.5}", "{x: 2, y: 4.5}", "'movers[0].waypoints_m[1].y'",
       "out of range [0, 4]"},
      {"non-positive mover speed", "  - name: person_0\n", "  - name: person_0\n    speed_mps: 0\n",
       "'movers[0].speed_mps'", "must be positive"},
      {"start off the floor", "x_m: 1, y_m: 1", "x_m: 7, y_m: 1", "'start.x_m'",
       "7 is out of range [0, 6]"},
      {"goal off the floor", "goal_m: {x: 5, y: 1}", "goal_m: {x: 5, y: -1}", "'goal_m.y'",
       "out of range [0, 4]"},
      {"empty bounds", "bounds_max_m: {x: 6, y: 4}", "bounds_max_m: {x: 6, y: 0}",
       "'bounds_max_m.y'", "must be greater than bounds_min_m.y"},
      {"a floor of 7 km", "bounds_max_m: {x: 6, y: 4}", "bounds_max_m: {x: 7000, y: 4}",
       "'bounds_max_m.x'", "the floor is 7000 m along x; at most 200 m"},
      {"a grid of a billion cells", "seed: 7\n", "seed: 7\ngrid_resolution_m: 0.0001\n",
       "'grid_resolution_m'", "make 2.4e+09 of them on the 6 x 4 m floor; at most 1.6e+07"},
      {"other format version", "format: quadnav-scene-1", "format: quadnav-scene-2", "'format'",
       "unsupported scene format 'quadnav-scene-2'; this reader reads 'quadnav-scene-1'"},
      {"not YAML", "seed: 7\n", "seed: [7\n", "bad.yaml", "not valid YAML"},
      {"an object of 400 m", "{x: 0.8, y: 0.4, z: 0.4}", "{x: 0.8, y: 400, z: 0.4}",
       "'objects[0].size_m'", "400 m along y; at most 200 m"},
      {"an object 3000 km away", "position_m: {x: 3, y: 3", "position_m: {x: 3e6, y: 3",
       "'objects[0].position_m.x'", "out of range [-1000, 1000]"},
      {"cut short before the movers", "movers:\n", "", "'movers'",
       "is required (a list, [] for none; a scene file without it may have been cut short)"},
      {"a key given twice", "seed: 7\n", "seed: 7\nseed: 8\n", "'seed'",
       "appears twice (lines 2 and 3)"},
  };
  ASSERT_NO_THROW(parse_scene(kValidSpec, "bad.yaml"));
  for (const BadSpec& c : cases) {
    SCOPED_TRACE(c.what);
    std::string spec = kValidSpec;
    const size_t at = spec.find(c.replace);
    ASSERT_NE(at, std::string::npos) << "the case does not apply to kValidSpec";
    spec.replace(at, std::string(c.replace).size(), c.with);
    const std::string message = config_error_of([&] { parse_scene(spec, "bad.yaml"); });
    EXPECT_THAT(message, AllOf(HasSubstr("bad.yaml"), HasSubstr(c.key), HasSubstr(c.message)));
  }
}

TEST(SceneIo, RelocationsOffRoundTripAndTheKeyIsOptional) {
  GeneratorOptions o;
  o.seed = kTrainSeeds[1];
  o.dynamic = true;
  o.move_target = true;
  Scene scene = generate_scene(o);
  EXPECT_TRUE(scene.dynamic.relocate_objects);
  EXPECT_EQ(scene_to_yaml(scene).find("relocate_objects"), std::string::npos)
      << "on is the default and is not written";
  scene.dynamic.relocate_objects = false;
  const TempDir dir;
  const std::filesystem::path path = dir.path() / "round_trip_still_objects.yaml";
  write_scene(scene, path);
  const Scene back = read_scene(path);
  EXPECT_FALSE(back.dynamic.relocate_objects);
  expect_same_scene(scene, back);
  EXPECT_TRUE(parse_scene(kValidSpec, "spec.yaml").dynamic.relocate_objects);
}

TEST(SceneIo, TaskSceneRoundTripsWithItsTask) {
  const Scene scene = generate_scene(task_options(kTrainSeeds[2], 4, true));
  ASSERT_EQ(scene.task, 4u);
  const TempDir dir;
  const std::filesystem::path path = dir.path() / "round_trip_task.yaml";
  write_scene(scene, path);
  const Scene back = read_scene(path);
  EXPECT_EQ(back.seed, kTrainSeeds[2]);
  EXPECT_EQ(back.task, 4u);
  expect_same_scene(scene, back);
  EXPECT_EQ(scene_to_yaml(back), file_bytes(path));

  // the key is optional, and a task is a non-negative 32-bit integer
  EXPECT_EQ(parse_scene(kValidSpec, "spec.yaml").task, 0u);
  std::string spec = kValidSpec;
  spec.replace(spec.find("seed: 7\n"), 8, "seed: 7\ntask: 4294967295\n");
  EXPECT_EQ(parse_scene(spec, "spec.yaml").task, UINT32_MAX);
  spec = kValidSpec;
  spec.replace(spec.find("seed: 7\n"), 8, "seed: 7\ntask: -1\n");
  EXPECT_THAT(config_error_of([&] { parse_scene(spec, "bad.yaml"); }),
              AllOf(HasSubstr("bad.yaml"), HasSubstr("'task'"),
                    HasSubstr("expected a non-negative integer")));
}

TEST(SceneIo, LooseObjectsRoundTripWithTheirMassesAndNothingElseChanges) {
  const auto yaml_of = [](const SceneObject& o) {
    Scene one;
    one.objects = {o};
    return scene_to_yaml(one);
  };
  const Scene fixed = generate_scene(options_for(kTrainSeeds[0]));
  EXPECT_EQ(scene_to_yaml(fixed).find("mass_kg"), std::string::npos)
      << "a fixed object writes no mass: scene files read as they always have";
  Scene loose = fixed;
  loosen_small_objects(loose);
  int loosened = 0;
  for (size_t i = 0; i < loose.objects.size(); ++i) {
    const SceneObject& o = loose.objects[i];
    SCOPED_TRACE(o.name);
    EXPECT_EQ(o.mass_kg > 0.0, o.movable) << "the small objects, and only they";
    if (o.kind == "ycb_foam_brick") {
      EXPECT_DOUBLE_EQ(o.mass_kg, 0.028);
    }
    if (o.kind == "ycb_cracker_box") {
      EXPECT_DOUBLE_EQ(o.mass_kg, 0.411);
    }
    loosened += o.mass_kg > 0.0;
    SceneObject same = o;
    same.mass_kg = 0.0;
    EXPECT_EQ(yaml_of(same), yaml_of(fixed.objects[i]));
  }
  EXPECT_EQ(loosened, kSmallObjectsPerScene);
  const TempDir dir;
  const std::filesystem::path path = dir.path() / "loose.yaml";
  write_scene(loose, path);
  const Scene back = read_scene(path);
  expect_same_scene(loose, back);
  EXPECT_EQ(scene_to_yaml(back), file_bytes(path));

  // a mass given in the file is kept; a small object of a kind without a known mass is named
  Scene own = back;
  for (SceneObject& o : own.objects) {
    if (o.movable) o.mass_kg = 1.5;
  }
  loosen_small_objects(own);
  for (const SceneObject& o : own.objects) {
    if (o.movable) {
      EXPECT_EQ(o.mass_kg, 1.5) << o.name;
    }
  }
  Scene odd = fixed;
  for (SceneObject& o : odd.objects) {
    if (o.movable) {
      o.kind = "ycb_teapot";
      o.name = "teapot_9";
      break;
    }
  }
  try {
    loosen_small_objects(odd);
    FAIL() << "a teapot got a mass from nowhere";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), AllOf(HasSubstr("teapot_9"), HasSubstr("ycb_teapot"),
                                HasSubstr("ycb_foam_brick"), HasSubstr("mass_kg")));
  }
}

TEST(SceneIo, MissingFileIsAConfigError) {
  const TempDir dir;
  const std::string message =
      config_error_of([&] { read_scene(dir.path() / "no_such_scene.yaml"); });
  EXPECT_THAT(message, AllOf(HasSubstr("no_such_scene.yaml"), HasSubstr("not found")));
}

// ---- seed split

TEST(SceneSplit, TrainAndTestSeedsAreDisjointAndLargeEnough) {
  EXPECT_GE(kTrainSeeds.size(), 10u);
  EXPECT_GE(kTestSeeds.size(), 5u);
  const std::set<uint64_t> train(kTrainSeeds.begin(), kTrainSeeds.end());
  const std::set<uint64_t> test(kTestSeeds.begin(), kTestSeeds.end());
  EXPECT_EQ(train.size(), kTrainSeeds.size());
  EXPECT_EQ(test.size(), kTestSeeds.size());
  for (const uint64_t seed : test) EXPECT_EQ(train.count(seed), 0u) << seed;
  // the seeds the generator tests look at are not test seeds either
  for (uint64_t seed = 0; seed < kValidatedSeeds; ++seed) EXPECT_EQ(test.count(seed), 0u);
}

}  // namespace
}  // namespace quadnav::sim

#include "quadnav/orchestrator/scene_commands.hpp"
#include "quadnav/orchestrator/output_paths.hpp"
#include "quadnav/services/config.hpp"

#include <cmath>
#include <filesystem>
#include <iostream>
#include <limits>
#include <vector>

#include <fmt/format.h>

#include "quadnav/perception/foothold_learning.hpp"
#include "quadnav/perception/nav_env.hpp"
#include "quadnav/services/service_app.hpp"
#include "quadnav/sim/image_io.hpp"
#include "quadnav/sim/scene_generator.hpp"
#include "quadnav/sim/scene_io.hpp"
#include "quadnav/sim/scene_split.hpp"
#include "quadnav/sim/sim_config.hpp"
#include "quadnav/sim/sim_world.hpp"

namespace quadnav::orchestrator {
namespace {

namespace fs = std::filesystem;
using namespace quadnav::sim;

// the walk `frames` takes: the paper's speed and turn-rate limits, following the stored path
constexpr double kWalkSpeedMps = 0.3;
constexpr double kWalkYawRateRadS = M_PI / 6;
constexpr double kLookaheadM = 0.15;
constexpr double kFrameRateHz = 13.0;

// steers the abstract box along the shortest path: turn toward the next waypoint not yet
// reached (within a lookahead), walk when facing it
class PathFollower final {
 public:
  explicit PathFollower(std::vector<Eigen::Vector2d> path) : path_(std::move(path)) {}

  void steer(SimWorld& world) {
    const BodyState s = world.ground_truth();
    const Eigen::Vector2d p = s.world_from_body.translation().head<2>();
    const double yaw =
        std::atan2(s.world_from_body.linear()(1, 0), s.world_from_body.linear()(0, 0));
    while (next_ + 1 < path_.size() && (path_[next_] - p).norm() < kLookaheadM) ++next_;
    const Eigen::Vector2d target = path_.empty() ? world.goal_m() : path_[next_];
    const Eigen::Vector2d d = target - p;
    const double error = std::remainder(std::atan2(d.y(), d.x()) - yaw, 2 * M_PI);
    const double yaw_rate = std::clamp(2.0 * error, -kWalkYawRateRadS, kWalkYawRateRadS);
    const bool arrived = d.norm() < kLookaheadM / 2;
    world.set_com_command(std::abs(error) < 0.2 && !arrived ? kWalkSpeedMps : 0.0,
                          arrived ? 0.0 : yaw_rate);
  }

 private:
  std::vector<Eigen::Vector2d> path_;
  size_t next_ = 0;
};

}  // namespace

SceneCommands::SceneCommands(CLI::App& app) {
  CLI::App* scenes =
      app.add_subcommand("scenes", "Procedural indoor scenes: generate specs, show the seed split");
  scenes->require_subcommand(1);
  generate_ = scenes->add_subcommand(
      "generate",
      "Write the scene spec (YAML) for a seed: rooms, walls with doorways, furniture, YCB-sized "
      "small objects, "
      "start and goal 3-7 m apart with the geodesic shortest path. Deterministic per seed and "
      "task.");
  generate_->add_option("--seed", generate_opts_.seed, "scene seed")
      ->required()
      ->transform(services::whole_number());
  generate_
      ->add_option("--task", generate_opts_.task,
                   "PointNav task of the seed (default 0, the seed's own scene): task N > 0 "
                   "keeps task 0's walls, doorways and furniture and draws another start, "
                   "goal, small objects and movers")
      ->transform(services::whole_number(std::numeric_limits<uint32_t>::max()));
  generate_->add_flag(
      "--dynamic", generate_opts_.dynamic,
      "small objects relocate near the robot every metre it walks; people cross its path");
  generate_->add_flag("--move-target", generate_opts_.move_target,
                      "the goal moves too (needs --dynamic)");
  generate_
      ->add_option("--mover-speed", generate_opts_.mover_speed_mps,
                   "people's speed, m/s (paper: 0.3, or 0.5; needs --dynamic)")
      ->check(CLI::Range(0.0, 2.0))
      ->needs("--dynamic");
  generate_->add_flag("--loose-objects", generate_opts_.loose_objects,
                      "the small objects are loose rigid bodies of their YCB masses (each gets "
                      "a mass_kg), which a foot can push, tip or slide off; the scene is "
                      "otherwise the seed's");
  generate_->add_option("--out", generate_opts_.out, "scene spec file to write")->required();
  split_ = scenes->add_subcommand("split", "Print the documented training and test seeds");
  frames_ = app.add_subcommand("frames",
                               "Dump both cameras as PNG along a short walk of the abstract robot "
                               "down the scene's shortest path "
                               "(front_NNN.png: depth, near white, 5 m black; foothold_NNN.png: "
                               "gray), plus foothold_stand.png of the "
                               "mini cheetah standing at the start, front feet in view.");
  frames_->add_option("--scene", frames_opts_.scene, "scene spec file")
      ->required()
      ->check(CLI::ExistingFile);
  frames_->add_option("--out", frames_opts_.out, "folder for the PNG files")->required();
  frames_->add_option("--frames", frames_opts_.frames, "frames to dump, at 13 Hz of sim time")
      ->check(CLI::Range(1, 10000))
      ->capture_default_str();
  frames_->add_option("--seed", frames_opts_.seed, "episode seed (camera noise, dynamic mode)")
      ->transform(services::whole_number())
      ->capture_default_str();
}

int SceneCommands::run() const {
  if (generate_->parsed()) return generate_scene_file(generate_opts_);
  if (split_->parsed()) return print_scene_split();
  if (frames_->parsed()) return dump_frames(frames_opts_);
  return -1;
}

int generate_scene_file(const SceneGenerateOptions& options) {
  if (options.move_target && !options.dynamic) {
    std::cerr << "quadnav scenes generate: --move-target needs --dynamic\n";
    return services::kExitUsage;
  }
  if (!output_file_ready("quadnav scenes generate", options.out, "--out")) {
    return services::kExitUsage;
  }
  try {
    GeneratorOptions g;
    g.seed = options.seed;
    g.task = options.task;
    g.dynamic = options.dynamic;
    g.move_target = options.move_target;
    g.mover_speed_mps = options.mover_speed_mps;
    Scene scene = generate_scene(g);
    if (options.loose_objects) loosen_small_objects(scene);
    const fs::path out(options.out);
    if (out.has_parent_path()) fs::create_directories(out.parent_path());
    write_scene(scene, out);
    std::cout << fmt::format(
        "wrote {}: seed {} task {}, {} objects, {} movers, start ({:.2f}, {:.2f}) goal ({:.2f}, "
        "{:.2f}), geodesic {:.2f} m\n",
        out.string(), scene.seed, scene.task, scene.objects.size(), scene.movers.size(),
        scene.start_m.x(), scene.start_m.y(), scene.goal_m.x(), scene.goal_m.y(), scene.geodesic_m);
    return services::kExitOk;
  } catch (const std::exception& e) {
    std::cerr << "quadnav scenes generate: " << e.what() << "\n";
    return services::kExitFailure;
  }
}

int print_scene_split() {
  std::cout << "test seeds (`quadnav bench`'s scenes unless --seeds or --scenes):";
  for (uint64_t s : kTestSeeds) std::cout << " " << s;
  std::cout << "\ndevelopment seeds (the tests' scenes; tune on these):";
  for (uint64_t s : kTrainSeeds) std::cout << " " << s;
  std::cout << fmt::format(
      "\nwhat the trainers draw:\n"
      "  train nav: indoor scenes {}-{}, never {}-{} nor a test seed\n"
      "  train foothold: straight paths {}-{}, indoor scenes {}-{}\n"
      "held out of training: {}-{} (train nav's validation scenes from {}; the unseen sets "
      "docs/benchmarks.md scores navigation on: 950000, 960000-990149)\n"
      "For a judgement on scenes no policy has met, give `quadnav bench --seeds` seeds outside "
      "all of these (such as 9000-99999); tune nothing on them or on the test seeds.\n",
      perception::kNavTrainSeedFirst, perception::kNavTrainSeedEnd - 1,
      perception::kNavHeldOutSeedFirst, perception::kNavHeldOutSeedEnd - 1,
      perception::kFootholdTrainSeed, perception::kFootholdTrainSeed + 999999,
      perception::kFootholdIndoorSeed, perception::kFootholdIndoorSeed + 499999,
      perception::kNavHeldOutSeedFirst, perception::kNavHeldOutSeedEnd - 1,
      perception::kNavHeldOutSeedFirst);
  return services::kExitOk;
}

int dump_frames(const FramesOptions& options) {
  if (!output_dir_ready("quadnav frames", options.out, "--out")) return services::kExitUsage;
  try {
    const Scene scene = read_scene(options.scene);
    fs::create_directories(options.out);
    SimConfig cfg;
    cfg.robot = RobotKind::kAbstract;
    SimWorld world(cfg, std::nullopt);
    world.reset(scene, options.seed);
    const CameraIntrinsics& fi = cfg.front.intrinsics;
    const CameraIntrinsics& gi = cfg.foothold.intrinsics;
    std::vector<float> depth(static_cast<size_t>(fi.width * fi.height));
    std::vector<uint8_t> gray(static_cast<size_t>(gi.width * gi.height));
    const int steps_per_frame =
        static_cast<int>(std::lround(1.0 / (kFrameRateHz * cfg.physics.step_s)));
    PathFollower follower(scene.shortest_path_m);
    int blocked_steps = 0;
    std::vector<std::string> touched;
    for (int f = 0; f < options.frames; ++f) {
      world.render_front(depth.data());
      world.render_foothold(gray.data());
      write_depth_png(fs::path(options.out) / fmt::format("front_{:03d}.png", f), depth.data(),
                      fi.width, fi.height, fi.min_range_m, fi.max_range_m);
      write_gray_png(fs::path(options.out) / fmt::format("foothold_{:03d}.png", f), gray.data(),
                     gi.width, gi.height);
      for (int k = 0; k < steps_per_frame; ++k) {
        follower.steer(world);
        for (const Collision& c : world.step().collisions) {
          ++blocked_steps;
          if (c.started) touched.push_back(c.other);
        }
      }
    }
    // the concrete robot standing at the start: the foothold camera shows its front feet
    SimConfig concrete;
    for (int leg = 0; leg < 4; ++leg)
      concrete.initial_q_rad.insert(concrete.initial_q_rad.end(), {0.0, 0.8, -1.6});
    SimWorld standing(concrete, load_urdf(find_data_file("robots/mini_cheetah.urdf")));
    standing.reset(scene, options.seed);
    for (int k = 0; k < 250; ++k) standing.step();  // settle under the hold pose
    standing.render_foothold(gray.data());
    write_gray_png(fs::path(options.out) / "foothold_stand.png", gray.data(), gi.width, gi.height);
    std::cout << fmt::format("wrote {} front and {} foothold frames to {} (walked {:.2f} m",
                             options.frames, options.frames + 1, options.out, world.travelled_m());
    if (!touched.empty()) {
      std::cout << fmt::format("; blocked for {} steps by {}", blocked_steps,
                               fmt::join(touched, ", "));
    }
    std::cout << ")\n";
    return services::kExitOk;
  } catch (const services::ConfigError& e) {
    // the scene file: bad input, nothing was rendered
    std::cerr << "quadnav frames: " << e.what() << "\n";
    return services::kExitUsage;
  } catch (const std::exception& e) {
    std::cerr << "quadnav frames: " << e.what() << "\n";
    return services::kExitFailure;
  }
}

}  // namespace quadnav::orchestrator

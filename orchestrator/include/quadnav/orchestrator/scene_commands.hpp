#pragma once
// `quadnav scenes ...` and `quadnav frames`: scene specs and a look through both cameras.

#include <CLI/CLI.hpp>

#include <cstdint>
#include <string>

namespace quadnav::orchestrator {

struct SceneGenerateOptions {
  uint64_t seed = 0;
  uint32_t task = 0;  ///< episode in the seed's rooms; see sim::GeneratorOptions::task
  bool dynamic = false;
  bool move_target = false;
  double mover_speed_mps = 0.3;
  bool loose_objects = false;  ///< the small objects get their YCB masses (mass_kg)
  std::string out;
};

struct FramesOptions {
  std::string scene;
  std::string out;
  int frames = 30;
  uint64_t seed = 1;
};

/// Adds `scenes generate`, `scenes split` and `frames` to `app`; run_scene_commands() runs
/// whichever was parsed and returns its exit code, or -1 when none was.
class SceneCommands final {
 public:
  explicit SceneCommands(CLI::App& app);
  int run() const;

 private:
  CLI::App* generate_ = nullptr;
  CLI::App* split_ = nullptr;
  CLI::App* frames_ = nullptr;
  SceneGenerateOptions generate_opts_;
  FramesOptions frames_opts_;
};

int generate_scene_file(const SceneGenerateOptions& options);
int print_scene_split();
int dump_frames(const FramesOptions& options);

}  // namespace quadnav::orchestrator

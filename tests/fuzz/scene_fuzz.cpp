// Fuzz target: sim::parse_scene on arbitrary text, and the round trip of what it accepts.
//
// A scene file is outside input: it parses or throws ConfigError naming the key. A scene it
// accepts writes back (scene_to_yaml) to text that parses to the same scene, as scene_io.hpp
// promises; anything else is a bug.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "quadnav/services/config.hpp"
#include "quadnav/sim/scene_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  quadnav::sim::Scene scene;
  try {
    scene = quadnav::sim::parse_scene(text, "fuzz.yaml");
  } catch (const quadnav::services::ConfigError&) {
    return 0;
  }
  const std::string written = quadnav::sim::scene_to_yaml(scene);
  try {
    const quadnav::sim::Scene again = quadnav::sim::parse_scene(written, "written.yaml");
    if (quadnav::sim::scene_to_yaml(again) != written) {
      std::fprintf(stderr, "scene_fuzz: the written scene reads back differently:\n%s\n",
                   written.c_str());
      std::abort();
    }
  } catch (const quadnav::services::ConfigError& e) {
    std::fprintf(stderr, "scene_fuzz: an accepted scene does not read back: %s\n%s\n", e.what(),
                 written.c_str());
    std::abort();
  }
  return 0;
}

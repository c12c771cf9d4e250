// Fuzz target: sim::parse_urdf on arbitrary text.
//
// A robot file is outside input: it parses to a model whose links and joints are usable, or
// throws UrdfError naming the element; nothing else may happen.

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "quadnav/sim/robot_model.hpp"

namespace {

// aborts, so libFuzzer keeps the input, when a promise of the reader is broken
void expect(bool ok, const char* broken) {
  if (ok) return;
  std::fprintf(stderr, "urdf_fuzz: broken: %s\n", broken);
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string xml(reinterpret_cast<const char*>(data), size);
  quadnav::sim::RobotModel model;
  try {
    model = quadnav::sim::parse_urdf(xml, "fuzz.urdf");
  } catch (const quadnav::sim::UrdfError&) {
    return 0;
  }
  // what robot_model.hpp promises of a parsed model
  expect(!model.links.empty() && model.links[0].parent == -1, "links[0] is the base");
  for (size_t i = 1; i < model.links.size(); ++i) {
    const int parent = model.links[i].parent;
    expect(parent >= 0 && static_cast<size_t>(parent) < i, "every parent comes before its child");
  }
  for (const int index : model.actuated) {
    expect(index > 0 && static_cast<size_t>(index) < model.links.size(), "actuated indexes links");
    expect(model.links[index].joint_type == quadnav::sim::JointType::kRevolute,
           "actuated joints are revolute");
  }
  for (const auto& link : model.links) {
    expect(model.link_index(link.name) >= 0, "every link is found by its name");
  }
  (void)model.total_mass_kg();
  return 0;
}

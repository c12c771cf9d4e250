#pragma once
// The Heuristic baseline of Ren et al. 2023 (after Kim et al.'s Vision-MPC): a heightmap built
// from the obstacles' initial positions, and for each front foot the foothold nearest to the
// planned one whose ground is lower than 0.03 m. It sees the scene's map, not the camera.

#include <Eigen/Core>

#include <vector>

#include "quadnav/perception/nets.hpp"
#include "quadnav/sim/scene.hpp"

namespace quadnav::perception {

/// Heights of the scene's static objects (as placed at the start) on a square grid.
class HeightMap final {
 public:
  /// `resolution_m` > 0; the grid covers the scene's floor.
  HeightMap(const sim::Scene& scene, double resolution_m = 0.01);
  /// The highest point within `radius_m` of `xy_m` (0 on bare floor or off the map).
  double max_height_m(const Eigen::Vector2d& xy_m, double radius_m) const;

 private:
  Eigen::Vector2d origin_m_;
  double resolution_m_;
  int cols_ = 0;
  int rows_ = 0;
  std::vector<float> height_m_;
};

/// Footholds the heuristic may move a foot to: no offset first, then the 8 label positions of
/// foothold_label_positions() by distance.
struct HeuristicConfig {
  double max_height_m = 0.03;       ///< the paper's threshold
  double foot_clearance_m = 0.035;  ///< toe radius and a margin around the foothold
  double half_period_s = 0.13;      ///< a trot's half period: how far ahead the foot lands
};

/// A_t for FR and FL of a robot at `p_world_m` with heading `yaw_rad` moving at `v_world_mps`.
FrontOffsets heuristic_offsets(const HeightMap& map, const Eigen::Vector2d& p_world_m,
                               double yaw_rad, const Eigen::Vector2d& v_world_mps,
                               const HeuristicConfig& config = {});

}  // namespace quadnav::perception

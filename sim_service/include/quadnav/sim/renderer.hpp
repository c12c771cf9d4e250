#pragma once
// The simulator's camera: an Embree mirror of the physics world, rendered as depth and gray images.

#include <Eigen/Geometry>

#include <cstdint>
#include <memory>
#include <random>

#include "quadnav/sim/scene.hpp"

namespace quadnav::sim {

/// A pinhole camera with square pixels and the principal point at the image centre.
///
/// Camera frame: x forward along the optical axis, y left, z up. Images are row-major, row 0 the
/// top row and column 0 the left column, so pixel (row, col) looks along
/// (1, -(col + 0.5 - width / 2) / f, -(row + 0.5 - height / 2) / f) in the camera frame, with the
/// focal length f = (height / 2) / tan(fov_y_deg / 2) in pixels.
struct CameraIntrinsics {
  int width = 0;             ///< pixels, 1..1024
  int height = 0;            ///< pixels, 1..1024
  double fov_y_deg = 0.0;    ///< vertical field of view, in (1, 179)
  double min_range_m = 0.0;  ///< depth nearer than this reads min_range_m; > 0
  double max_range_m = 0.0;  ///< no surface within this depth reads max_range_m; > min_range_m
};

/// Throws std::invalid_argument naming the first field out of range.
void validate(const CameraIntrinsics& intrinsics);

namespace detail {
struct RaySceneState;
}  // namespace detail

/// The world as the camera sees it: one Embree device and a top-level scene holding one instance
/// per primitive. Each primitive is its own prototype sub-scene, so moving a body is a transform
/// update plus a cheap rebuild of the top level. Modifications and commit() are single-threaded;
/// once committed, the scene may be rendered from several threads at a time.
///
/// Embree runs with one thread (device config "threads=1"), which caps TBB in the whole process.
/// Embree errors surface as std::runtime_error naming the operation and Embree's message.
class RayScene final {
 public:
  RayScene();
  ~RayScene();
  RayScene(const RayScene&) = delete;
  RayScene& operator=(const RayScene&) = delete;
  /// A moved-from scene may only be destroyed or assigned to.
  RayScene(RayScene&&) noexcept;
  RayScene& operator=(RayScene&&) noexcept;

  /// Adds a primitive centred on its body origin, at the identity pose and visible. Sizes are full
  /// extents as in SceneObject: box (x, y, z); cylinder (diameter, diameter, height) with its axis
  /// along body z (elliptic if the diameters differ); sphere (diameter, diameter, diameter).
  /// Returns its id for set_pose() and set_visible(). Throws std::invalid_argument for a
  /// non-positive size, a sphere whose diameters differ, or an albedo outside [0, 1].
  int add_primitive(Shape shape, const Eigen::Vector3d& size_m, float albedo);

  /// Adds a horizontal square floor at height z_m, centred on the world origin, large enough to
  /// look infinite within camera range. Throws std::invalid_argument for a bad albedo or extent.
  void add_floor(double z_m, float albedo, double half_extent_m = 100.0);

  /// Moves a primitive; seen by renders after the next commit(). Throws std::out_of_range for an
  /// unknown id and std::invalid_argument for a pose that is not rigid.
  void set_pose(int id, const Eigen::Isometry3d& world_from_body);

  /// Shows or hides a primitive; seen by renders after the next commit(). Throws
  /// std::out_of_range for an unknown id.
  void set_visible(int id, bool visible);

  /// Rebuilds the top level after additions, pose or visibility changes. Rendering a scene
  /// changed since its last commit() throws std::logic_error.
  void commit();

 private:
  friend void render_depth(const RayScene& scene, const Eigen::Isometry3d& world_from_camera,
                           const CameraIntrinsics& intrinsics, float* depth_m);
  friend void render_gray(const RayScene& scene, const Eigen::Isometry3d& world_from_camera,
                          const CameraIntrinsics& intrinsics, uint8_t* pixels);

  std::unique_ptr<detail::RaySceneState> state_;
};

/// Writes width * height depths, row-major: distance along the optical axis (not along the ray)
/// to the nearest surface, clipped to [min_range_m, max_range_m]; max_range_m where nothing is
/// hit. Throws std::invalid_argument for bad intrinsics, std::logic_error for an uncommitted
/// scene.
void render_depth(const RayScene& scene, const Eigen::Isometry3d& world_from_camera,
                  const CameraIntrinsics& intrinsics, float* depth_m);

/// Writes width * height gray levels, row-major, Lambertian-shaded:
/// 255 * clamp(albedo * (0.3 + 0.7 * max(0, n . l))), with n the surface normal turned to face
/// the camera and l = normalise(z_world - 0.4 * x_camera) a light from above and a little behind
/// the camera. A pixel whose ray hits nothing within max_range_m is 0. Throws as render_depth().
void render_gray(const RayScene& scene, const Eigen::Isometry3d& world_from_camera,
                 const CameraIntrinsics& intrinsics, uint8_t* pixels);

/// Adds zero-mean Gaussian noise with a standard deviation of sigma_fraction * depth to each of
/// the n depths, then clips to [min_m, max_m]. Depths at or beyond max_m (no return) are left
/// alone. Box-Muller on the raw engine output, so the same rng state gives the same noise
/// whichever standard library's distributions are in use.
/// Throws std::invalid_argument for n < 0, sigma_fraction < 0 or min_m >= max_m.
void add_gaussian_noise(float* depth_m, int n, double sigma_fraction, double min_m, double max_m,
                        std::mt19937_64& rng);

/// Adds zero-mean Gaussian noise of sigma_gray gray levels to each of the n pixels, rounding and
/// clipping to [0, 255]. Deterministic for a given rng state. Throws std::invalid_argument for
/// n < 0 or sigma_gray < 0.
void add_gaussian_noise(uint8_t* pixels, int n, double sigma_gray, std::mt19937_64& rng);

}  // namespace quadnav::sim

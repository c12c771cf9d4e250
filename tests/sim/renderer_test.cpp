// Camera renderer: depth geometry and clipping, poses and visibility, shading, noise, timing.

#include "quadnav/sim/renderer.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

namespace quadnav::sim {
namespace {

using ::testing::HasSubstr;

constexpr double kMinRangeM = 0.5;
constexpr double kMaxRangeM = 5.0;
constexpr double kBoxSideM = 0.5;
constexpr double kDepthToleranceM = 1e-4;

CameraIntrinsics test_camera() { return {128, 128, 60.0, kMinRangeM, kMaxRangeM}; }

double focal_px(const CameraIntrinsics& intrinsics) {
  return intrinsics.height / 2.0 / std::tan(intrinsics.fov_y_deg * std::numbers::pi / 360.0);
}

// the continuous image column where a camera-frame point projects (column 0 spans [0, 1))
double projected_column(const CameraIntrinsics& intrinsics, double x_m, double y_m) {
  return intrinsics.width / 2.0 - focal_px(intrinsics) * y_m / x_m;
}

// a camera at position_m, its optical axis pitched pitch_down_deg below the horizon
Eigen::Isometry3d camera_pose(const Eigen::Vector3d& position_m, double pitch_down_deg) {
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translate(position_m);
  pose.rotate(
      Eigen::AngleAxisd(pitch_down_deg * std::numbers::pi / 180.0, Eigen::Vector3d::UnitY()));
  return pose;
}

Eigen::Isometry3d translation(double x_m, double y_m, double z_m) {
  return Eigen::Isometry3d(Eigen::Translation3d(x_m, y_m, z_m));
}

struct DepthImage {
  CameraIntrinsics intrinsics;
  std::vector<float> depth_m;
  float at(int row, int col) const { return depth_m[row * intrinsics.width + col]; }
  float centre() const { return at(intrinsics.height / 2, intrinsics.width / 2); }
  // columns of the centre row that see something nearer than max range
  std::vector<int> hit_columns() const {
    std::vector<int> columns;
    for (int col = 0; col < intrinsics.width; ++col) {
      if (at(intrinsics.height / 2, col) < intrinsics.max_range_m) columns.push_back(col);
    }
    return columns;
  }
};

DepthImage depth_of(const RayScene& scene, const Eigen::Isometry3d& world_from_camera,
                    const CameraIntrinsics& intrinsics = test_camera()) {
  DepthImage image{intrinsics, std::vector<float>(intrinsics.width * intrinsics.height)};
  render_depth(scene, world_from_camera, intrinsics, image.depth_m.data());
  return image;
}

// a scene with one 0.5 m box centred at (x, y, z)
RayScene box_scene(double x_m, double y_m, double z_m, int* id = nullptr) {
  RayScene scene;
  const int box = scene.add_primitive(Shape::kBox, Eigen::Vector3d::Constant(kBoxSideM), 0.9f);
  scene.set_pose(box, translation(x_m, y_m, z_m));
  scene.commit();
  if (id) *id = box;
  return scene;
}

TEST(Renderer, BoxDepthIsAlongTheOpticalAxis) {
  const RayScene scene = box_scene(2.0, 0.0, 0.0);
  const DepthImage image = depth_of(scene, Eigen::Isometry3d::Identity());
  EXPECT_NEAR(image.centre(), 2.0 - kBoxSideM / 2, kDepthToleranceM);
  // a pixel off the centre looks along a longer ray to the same plane
  EXPECT_NEAR(image.at(image.intrinsics.height / 2 + 10, image.intrinsics.width / 2 + 10),
              2.0 - kBoxSideM / 2, kDepthToleranceM);
  const int last_row = image.intrinsics.height - 1;
  const int last_col = image.intrinsics.width - 1;
  EXPECT_FLOAT_EQ(image.at(0, 0), kMaxRangeM);
  EXPECT_FLOAT_EQ(image.at(0, last_col), kMaxRangeM);
  EXPECT_FLOAT_EQ(image.at(last_row, 0), kMaxRangeM);
  EXPECT_FLOAT_EQ(image.at(last_row, last_col), kMaxRangeM);
}

TEST(Renderer, BoxExtentMatchesThePinholeProjection) {
  const RayScene scene = box_scene(2.0, 0.0, 0.0);
  const DepthImage image = depth_of(scene, Eigen::Isometry3d::Identity());
  const double face_m = 2.0 - kBoxSideM / 2;
  const std::vector<int> columns = image.hit_columns();
  ASSERT_FALSE(columns.empty());
  // y = +0.25 is the left edge, y = -0.25 the right; compare pixel centres within one pixel
  EXPECT_NEAR(columns.front() + 0.5, projected_column(image.intrinsics, face_m, kBoxSideM / 2),
              1.0);
  EXPECT_NEAR(columns.back() + 0.5, projected_column(image.intrinsics, face_m, -kBoxSideM / 2),
              1.0);
  // and vertically: z up is row 0
  const int col = image.intrinsics.width / 2;
  int top_row = 0;
  while (image.at(top_row, col) >= kMaxRangeM) ++top_row;
  const double expected_top =
      image.intrinsics.height / 2.0 - focal_px(image.intrinsics) * (kBoxSideM / 2) / face_m;
  EXPECT_NEAR(top_row + 0.5, expected_top, 1.0);
}

TEST(Renderer, DepthIsClippedToRange) {
  const RayScene near_scene = box_scene(0.3 + kBoxSideM / 2, 0.0, 0.0);
  const DepthImage near_image = depth_of(near_scene, Eigen::Isometry3d::Identity());
  EXPECT_FLOAT_EQ(near_image.centre(), kMinRangeM);

  RayScene empty;
  empty.commit();
  const DepthImage empty_image = depth_of(empty, Eigen::Isometry3d::Identity());
  EXPECT_TRUE(std::all_of(empty_image.depth_m.begin(), empty_image.depth_m.end(),
                          [](float d) { return d == static_cast<float>(kMaxRangeM); }));

  // beyond max range reads max range
  const RayScene far_scene = box_scene(kMaxRangeM + 1.0, 0.0, 0.0);
  EXPECT_FLOAT_EQ(depth_of(far_scene, Eigen::Isometry3d::Identity()).centre(), kMaxRangeM);
}

TEST(Renderer, SetPoseMovesTheBoxInTheImage) {
  int box = -1;
  RayScene scene = box_scene(2.0, 0.0, 0.0, &box);
  constexpr double kLeftM = 0.6;
  scene.set_pose(box, translation(2.0, kLeftM, 0.0));
  EXPECT_THROW(depth_of(scene, Eigen::Isometry3d::Identity()), std::logic_error);
  scene.commit();

  const DepthImage image = depth_of(scene, Eigen::Isometry3d::Identity());
  EXPECT_FLOAT_EQ(image.centre(), kMaxRangeM);
  // the silhouette now runs from the front face's left edge to the back edge of the right face
  const std::vector<int> columns = image.hit_columns();
  ASSERT_FALSE(columns.empty());
  const double front_m = 2.0 - kBoxSideM / 2;
  const double back_m = 2.0 + kBoxSideM / 2;
  EXPECT_NEAR(columns.front() + 0.5,
              projected_column(image.intrinsics, front_m, kLeftM + kBoxSideM / 2), 1.0);
  EXPECT_NEAR(columns.back() + 0.5,
              projected_column(image.intrinsics, back_m, kLeftM - kBoxSideM / 2), 1.0);
  const auto face_col = static_cast<int>(projected_column(image.intrinsics, front_m, kLeftM));
  EXPECT_NEAR(image.at(image.intrinsics.height / 2, face_col), front_m, kDepthToleranceM);
}

TEST(Renderer, SetVisibleHidesAndShows) {
  int box = -1;
  RayScene scene = box_scene(2.0, 0.0, 0.0, &box);
  scene.set_visible(box, false);
  scene.commit();
  const DepthImage hidden = depth_of(scene, Eigen::Isometry3d::Identity());
  EXPECT_TRUE(std::all_of(hidden.depth_m.begin(), hidden.depth_m.end(),
                          [](float d) { return d == static_cast<float>(kMaxRangeM); }));
  scene.set_visible(box, true);
  scene.commit();
  EXPECT_NEAR(depth_of(scene, Eigen::Isometry3d::Identity()).centre(), 2.0 - kBoxSideM / 2,
              kDepthToleranceM);
}

TEST(Renderer, CylinderAndSphereShowAtTheirDepth) {
  constexpr double kDiameterM = 0.4;
  // the prism's flat sides sit slightly inside the true cylinder
  constexpr double kFacetToleranceM = 0.005;
  RayScene cylinder_scene;
  const int cylinder = cylinder_scene.add_primitive(
      Shape::kCylinder, Eigen::Vector3d(kDiameterM, kDiameterM, 1.0), 0.5f);
  cylinder_scene.set_pose(cylinder, translation(2.0, 0.0, 0.0));
  cylinder_scene.commit();
  const DepthImage upright = depth_of(cylinder_scene, Eigen::Isometry3d::Identity());
  EXPECT_NEAR(upright.centre(), 2.0 - kDiameterM / 2, kFacetToleranceM);
  // a point on the axis 0.4 m to the left is beyond the silhouette while the axis is upright...
  const auto left_col = static_cast<int>(projected_column(upright.intrinsics, 1.8, 0.4));
  EXPECT_FLOAT_EQ(upright.at(upright.intrinsics.height / 2, left_col), kMaxRangeM);
  // ...and on the cylinder once it lies along world y
  Eigen::Isometry3d lying = translation(2.0, 0.0, 0.0);
  lying.rotate(Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitX()));
  cylinder_scene.set_pose(cylinder, lying);
  cylinder_scene.commit();
  const DepthImage lying_image = depth_of(cylinder_scene, Eigen::Isometry3d::Identity());
  EXPECT_NEAR(lying_image.at(lying_image.intrinsics.height / 2, left_col), 2.0 - kDiameterM / 2,
              kFacetToleranceM);

  RayScene sphere_scene;
  const int sphere =
      sphere_scene.add_primitive(Shape::kSphere, Eigen::Vector3d::Constant(kDiameterM), 0.5f);
  sphere_scene.set_pose(sphere, translation(2.0, 0.0, 0.0));
  sphere_scene.commit();
  EXPECT_NEAR(depth_of(sphere_scene, Eigen::Isometry3d::Identity()).centre(), 2.0 - kDiameterM / 2,
              1e-3);
}

TEST(Renderer, TiltedCameraSeesTheFloorWhereTheGeometrySays) {
  constexpr double kHeightM = 0.3;
  constexpr double kPitchDownDeg = 45.0;
  RayScene scene;
  scene.add_floor(0.0, 0.2f);
  scene.commit();
  // odd sizes put the centre pixel exactly on the optical axis
  const CameraIntrinsics intrinsics{65, 49, 60.0, 0.1, kMaxRangeM};
  const Eigen::Isometry3d world_from_camera =
      camera_pose(Eigen::Vector3d(0.0, 0.0, kHeightM), kPitchDownDeg);
  const DepthImage image = depth_of(scene, world_from_camera, intrinsics);
  const double pitch_rad = kPitchDownDeg * std::numbers::pi / 180.0;
  EXPECT_NEAR(image.centre(), kHeightM / std::sin(pitch_rad), kDepthToleranceM);

  // any row: the ray (1, 0, slope) in the camera frame drops sin(pitch) - slope cos(pitch) per
  // metre of depth
  for (const int row : {0, 10, intrinsics.height - 1}) {
    const double up_slope = -(row + 0.5 - intrinsics.height / 2.0) / focal_px(intrinsics);
    const double drop = std::sin(pitch_rad) - up_slope * std::cos(pitch_rad);
    EXPECT_NEAR(image.at(row, intrinsics.width / 2), kHeightM / drop, kDepthToleranceM)
        << "row " << row;
  }
}

// the expected gray of a surface with a camera-facing normal, per the documented shading
double expected_gray(float albedo, const Eigen::Vector3d& normal_world,
                     const Eigen::Vector3d& camera_forward_world) {
  const Eigen::Vector3d to_light =
      (Eigen::Vector3d::UnitZ() - 0.4 * camera_forward_world).normalized();
  return 255.0 *
         std::clamp(albedo * (0.3 + 0.7 * std::max(0.0, normal_world.dot(to_light))), 0.0, 1.0);
}

TEST(Renderer, GrayShadingSetsBrightBoxOffDarkFloor) {
  constexpr float kBoxAlbedo = 0.9f;
  constexpr float kFloorAlbedo = 0.2f;
  RayScene scene;
  scene.add_floor(0.0, kFloorAlbedo);
  const int box =
      scene.add_primitive(Shape::kBox, Eigen::Vector3d::Constant(kBoxSideM), kBoxAlbedo);
  scene.set_pose(box, translation(2.0, 0.0, kBoxSideM / 2));
  scene.commit();
  const CameraIntrinsics intrinsics = test_camera();
  const Eigen::Isometry3d world_from_camera = translation(0.0, 0.0, 0.3);
  std::vector<uint8_t> gray(intrinsics.width * intrinsics.height);
  render_gray(scene, world_from_camera, intrinsics, gray.data());

  const int centre_col = intrinsics.width / 2;
  const int box_gray = gray[(intrinsics.height / 2) * intrinsics.width + centre_col];
  const int floor_gray = gray[(intrinsics.height - 1) * intrinsics.width + centre_col];
  const int sky_gray = gray[centre_col];
  EXPECT_GT(box_gray, floor_gray);
  EXPECT_GT(floor_gray, 0);
  EXPECT_EQ(sky_gray, 0);
  const Eigen::Vector3d forward = Eigen::Vector3d::UnitX();
  EXPECT_NEAR(box_gray, expected_gray(kBoxAlbedo, -Eigen::Vector3d::UnitX(), forward), 1.0);
  EXPECT_NEAR(floor_gray, expected_gray(kFloorAlbedo, Eigen::Vector3d::UnitZ(), forward), 1.0);
}

TEST(Renderer, GrayNormalsFollowTheInstanceRotation) {
  constexpr float kAlbedo = 0.9f;
  constexpr double kYawRad = std::numbers::pi / 4;
  RayScene scene;
  const int box = scene.add_primitive(Shape::kBox, Eigen::Vector3d::Constant(kBoxSideM), kAlbedo);
  Eigen::Isometry3d pose = translation(2.0, 0.0, 0.0);
  pose.rotate(Eigen::AngleAxisd(kYawRad, Eigen::Vector3d::UnitZ()));
  scene.set_pose(box, pose);
  scene.commit();
  const CameraIntrinsics intrinsics = test_camera();
  std::vector<uint8_t> gray(intrinsics.width * intrinsics.height);
  render_gray(scene, Eigen::Isometry3d::Identity(), intrinsics, gray.data());
  // a little left of centre the camera sees the face whose normal points at yaw 135 deg
  const int row = intrinsics.height / 2;
  const int col = intrinsics.width / 2 - 5;
  const Eigen::Vector3d normal(std::cos(kYawRad + std::numbers::pi / 2),
                               std::sin(kYawRad + std::numbers::pi / 2), 0.0);
  EXPECT_NEAR(gray[row * intrinsics.width + col],
              expected_gray(kAlbedo, normal, Eigen::Vector3d::UnitX()), 1.0);
}

TEST(Renderer, InvalidIntrinsicsThrowNamingTheField) {
  auto error_of = [](CameraIntrinsics intrinsics) -> std::string {
    try {
      validate(intrinsics);
    } catch (const std::invalid_argument& e) {
      return e.what();
    }
    return "";
  };
  CameraIntrinsics c = test_camera();
  EXPECT_EQ(error_of(c), "");
  c.width = 0;
  EXPECT_THAT(error_of(c), HasSubstr("width"));
  c = test_camera();
  c.height = 1025;
  EXPECT_THAT(error_of(c), HasSubstr("height"));
  c = test_camera();
  c.fov_y_deg = 179.0;
  EXPECT_THAT(error_of(c), HasSubstr("fov_y_deg"));
  c.fov_y_deg = 1.0;
  EXPECT_THAT(error_of(c), HasSubstr("fov_y_deg"));
  c = test_camera();
  c.min_range_m = 0.0;
  EXPECT_THAT(error_of(c), HasSubstr("min_range_m"));
  c = test_camera();
  c.max_range_m = c.min_range_m;
  EXPECT_THAT(error_of(c), HasSubstr("max_range_m"));

  RayScene scene;
  scene.commit();
  std::vector<float> depth(64 * 64);
  EXPECT_THROW(render_depth(scene, Eigen::Isometry3d::Identity(), c, depth.data()),
               std::invalid_argument);
}

TEST(Renderer, InvalidPrimitivesAndIdsThrow) {
  RayScene scene;
  EXPECT_THROW(scene.add_primitive(Shape::kBox, Eigen::Vector3d(1.0, 0.0, 1.0), 0.5f),
               std::invalid_argument);
  EXPECT_THROW(scene.add_primitive(Shape::kSphere, Eigen::Vector3d(0.2, 0.2, 0.3), 0.5f),
               std::invalid_argument);
  EXPECT_THROW(scene.add_primitive(Shape::kBox, Eigen::Vector3d::Ones(), 1.5f),
               std::invalid_argument);
  EXPECT_THROW(scene.set_pose(3, Eigen::Isometry3d::Identity()), std::out_of_range);
  EXPECT_THROW(scene.set_visible(-1, true), std::out_of_range);
  const int box = scene.add_primitive(Shape::kBox, Eigen::Vector3d::Ones(), 0.5f);
  Eigen::Isometry3d scaled = Eigen::Isometry3d::Identity();
  scaled.linear() *= 2.0;
  EXPECT_THROW(scene.set_pose(box, scaled), std::invalid_argument);
}

TEST(Renderer, MovedSceneStillRenders) {
  RayScene original = box_scene(2.0, 0.0, 0.0);
  const RayScene moved = std::move(original);
  EXPECT_NEAR(depth_of(moved, Eigen::Isometry3d::Identity()).centre(), 2.0 - kBoxSideM / 2,
              kDepthToleranceM);
}

TEST(Noise, ZeroSigmaChangesNothing) {
  std::mt19937_64 rng(7);
  std::vector<float> depth{0.5f, 1.25f, 3.0f, 5.0f};
  const std::vector<float> depth_before = depth;
  add_gaussian_noise(depth.data(), static_cast<int>(depth.size()), 0.0, kMinRangeM, kMaxRangeM,
                     rng);
  EXPECT_EQ(depth, depth_before);
  std::vector<uint8_t> gray{0, 17, 128, 255};
  const std::vector<uint8_t> gray_before = gray;
  add_gaussian_noise(gray.data(), static_cast<int>(gray.size()), 0.0, rng);
  EXPECT_EQ(gray, gray_before);
}

TEST(Noise, IsReproducibleForASeedAndStaysInRange) {
  constexpr int kCount = 1000;
  auto noisy_depth = [](uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::vector<float> depth(kCount, 4.8f);
    add_gaussian_noise(depth.data(), kCount, 0.05, kMinRangeM, kMaxRangeM, rng);
    return depth;
  };
  auto noisy_gray = [](uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::vector<uint8_t> gray(kCount, 250);
    add_gaussian_noise(gray.data(), kCount, 5.0, rng);
    return gray;
  };
  EXPECT_EQ(noisy_depth(42), noisy_depth(42));
  EXPECT_NE(noisy_depth(42), noisy_depth(43));
  EXPECT_EQ(noisy_gray(42), noisy_gray(42));
  EXPECT_NE(noisy_gray(42), noisy_gray(43));
  const std::vector<float> depth = noisy_depth(42);
  EXPECT_TRUE(std::all_of(depth.begin(), depth.end(),
                          [](float d) { return d >= kMinRangeM && d <= kMaxRangeM; }));
  EXPECT_TRUE(std::any_of(depth.begin(), depth.end(), [](float d) { return d == kMaxRangeM; }));
  const std::vector<uint8_t> gray = noisy_gray(42);
  EXPECT_TRUE(std::any_of(gray.begin(), gray.end(), [](uint8_t g) { return g == 255; }));

  // no return stays no return
  std::mt19937_64 rng(1);
  std::vector<float> far(kCount, kMaxRangeM);
  add_gaussian_noise(far.data(), kCount, 0.05, kMinRangeM, kMaxRangeM, rng);
  EXPECT_TRUE(std::all_of(far.begin(), far.end(), [](float d) { return d == kMaxRangeM; }));
}

TEST(Noise, HasTheRequestedSpread) {
  constexpr int kCount = 200000;
  constexpr double kDepthM = 2.0;
  constexpr double kSigmaFraction = 0.01;
  std::mt19937_64 rng(3);
  std::vector<float> depth(kCount, kDepthM);
  add_gaussian_noise(depth.data(), kCount, kSigmaFraction, kMinRangeM, kMaxRangeM, rng);
  double sum = 0.0, sum_sq = 0.0;
  for (const float d : depth) {
    const double z = (d - kDepthM) / (kSigmaFraction * kDepthM);
    sum += z;
    sum_sq += z * z;
  }
  const double mean = sum / kCount;
  EXPECT_NEAR(mean, 0.0, 0.01);
  EXPECT_NEAR(std::sqrt(sum_sq / kCount - mean * mean), 1.0, 0.01);
}

TEST(Noise, RejectsBadArguments) {
  std::mt19937_64 rng(1);
  float depth = 1.0f;
  uint8_t gray = 1;
  EXPECT_THROW(add_gaussian_noise(&depth, -1, 0.1, 0.5, 5.0, rng), std::invalid_argument);
  EXPECT_THROW(add_gaussian_noise(&depth, 1, -0.1, 0.5, 5.0, rng), std::invalid_argument);
  EXPECT_THROW(add_gaussian_noise(&depth, 1, 0.1, 5.0, 0.5, rng), std::invalid_argument);
  EXPECT_THROW(add_gaussian_noise(&gray, 1, -1.0, rng), std::invalid_argument);
}

// not a pass/fail test: prints the cost of a frame and of moving bodies in a furnished room
TEST(RendererTiming, FramesAndPoseUpdates) {
  constexpr int kPrimitives = 150;
  constexpr int kMovers = 10;
  constexpr double kRoomHalfM = 5.0;
  constexpr double kClearRadiusM = 1.0;  // keep the camera out of the furniture
  constexpr int kFrames = 200;
  std::mt19937_64 rng(2024);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto between = [&](double lo, double hi) { return lo + (hi - lo) * unit(rng); };

  RayScene scene;
  scene.add_floor(0.0, 0.2f);
  std::vector<int> ids;
  std::vector<Eigen::Isometry3d> poses;
  while (static_cast<int>(ids.size()) < kPrimitives) {
    const Eigen::Vector2d xy(between(-kRoomHalfM, kRoomHalfM), between(-kRoomHalfM, kRoomHalfM));
    if (xy.norm() < kClearRadiusM) continue;
    const bool box = ids.size() % 2 == 0;
    Eigen::Vector3d size_m;
    if (box) {
      size_m.x() = between(0.1, 1.0);
      size_m.y() = between(0.1, 1.0);
      size_m.z() = between(0.1, 1.5);
    } else {
      size_m.x() = size_m.y() = between(0.1, 0.5);
      size_m.z() = between(0.3, 1.7);
    }
    ids.push_back(scene.add_primitive(box ? Shape::kBox : Shape::kCylinder, size_m,
                                      static_cast<float>(between(0.3, 0.9))));
    Eigen::Isometry3d pose = translation(xy.x(), xy.y(), size_m.z() / 2);
    pose.rotate(
        Eigen::AngleAxisd(between(-std::numbers::pi, std::numbers::pi), Eigen::Vector3d::UnitZ()));
    scene.set_pose(ids.back(), pose);
    poses.push_back(pose);
  }
  scene.commit();

  using Clock = std::chrono::steady_clock;
  auto ms_per = [](Clock::time_point start, int count) {
    return std::chrono::duration<double, std::milli>(Clock::now() - start).count() / count;
  };
  const Eigen::Isometry3d world_from_camera = camera_pose(Eigen::Vector3d(0.0, 0.0, 0.3), 15.0);

  const CameraIntrinsics depth_camera{128, 128, 60.0, 0.1, kMaxRangeM};
  std::vector<float> depth(depth_camera.width * depth_camera.height);
  render_depth(scene, world_from_camera, depth_camera, depth.data());  // warm up
  auto start = Clock::now();
  for (int i = 0; i < kFrames; ++i) {
    render_depth(scene, world_from_camera, depth_camera, depth.data());
  }
  const double depth_ms = ms_per(start, kFrames);
  const auto hits =
      std::count_if(depth.begin(), depth.end(), [](float d) { return d < kMaxRangeM; });

  const CameraIntrinsics gray_camera{64, 64, 60.0, 0.1, kMaxRangeM};
  std::vector<uint8_t> gray(gray_camera.width * gray_camera.height);
  start = Clock::now();
  for (int i = 0; i < kFrames; ++i) {
    render_gray(scene, world_from_camera, gray_camera, gray.data());
  }
  const double gray_ms = ms_per(start, kFrames);

  start = Clock::now();
  for (int i = 0; i < kFrames; ++i) {
    for (int k = 0; k < kMovers; ++k) {
      const Eigen::Isometry3d moved = translation(0.001 * i, 0.0, 0.0) * poses[k];
      scene.set_pose(ids[k], moved);
    }
    scene.commit();
  }
  const double update_ms = ms_per(start, kFrames);

  std::cout << "[timing] " << kPrimitives << " primitives + floor, " << hits << "/" << depth.size()
            << " depth pixels hit\n"
            << "[timing] depth 128x128: " << depth_ms << " ms/frame\n"
            << "[timing] gray 64x64: " << gray_ms << " ms/frame\n"
            << "[timing] pose update of " << kMovers << " + commit: " << update_ms << " ms\n";
  RecordProperty("depth_128_ms", std::to_string(depth_ms));
  RecordProperty("gray_64_ms", std::to_string(gray_ms));
  RecordProperty("pose_update_ms", std::to_string(update_ms));
  EXPECT_GT(hits, 0);
}

}  // namespace
}  // namespace quadnav::sim

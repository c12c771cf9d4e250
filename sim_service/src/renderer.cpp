// The simulator's camera: Embree scene management, depth and gray ray casting, sensor noise.

#include "quadnav/sim/renderer.hpp"

#include <embree3/rtcore.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace quadnav::sim {
namespace {

constexpr int kMaxImageSide = 1024;
constexpr double kMinFovYDeg = 1.0;
constexpr double kMaxFovYDeg = 179.0;

// rays go to Embree as 16-ray packets covering 4x4 pixel tiles: on a 128x128 depth frame of ~150
// primitives this measured ~1.5x faster than 8-ray packets and ~5x faster than rtcIntersect1
constexpr int kTileWidth = 4;
constexpr int kTileHeight = 4;
constexpr int kPacketSize = kTileWidth * kTileHeight;
static_assert(kPacketSize == 16, "the packet type is RTCRayHit16");

// sides of the prism that stands in for a cylinder
constexpr int kCylinderSides = 32;

// shading: gray = 255 * clamp(albedo * (kAmbient + kDiffuse * max(0, n . l)))
constexpr float kAmbient = 0.3f;
constexpr float kDiffuse = 0.7f;
constexpr float kMaxGray = 255.0f;
// the light comes from above, tilted this much of the way back towards the camera
constexpr float kLightUpWeight = 1.0f;
constexpr float kLightBehindCameraWeight = 0.4f;

// how far a pose's rotation may be from orthonormal
constexpr double kRigidTolerance = 1e-6;
// how far a sphere's three diameters may differ, relative to the first
constexpr double kSphereRoundTolerance = 1e-9;

const char* error_name(RTCError code) {
  switch (code) {
    case RTC_ERROR_NONE:
      return "no error";
    case RTC_ERROR_UNKNOWN:
      return "unknown error";
    case RTC_ERROR_INVALID_ARGUMENT:
      return "invalid argument";
    case RTC_ERROR_INVALID_OPERATION:
      return "invalid operation";
    case RTC_ERROR_OUT_OF_MEMORY:
      return "out of memory";
    case RTC_ERROR_UNSUPPORTED_CPU:
      return "unsupported CPU";
    case RTC_ERROR_CANCELLED:
      return "cancelled";
  }
  return "unrecognised error";
}

struct DeviceDeleter {
  void operator()(RTCDevice device) const { rtcReleaseDevice(device); }
};
struct SceneDeleter {
  void operator()(RTCScene scene) const { rtcReleaseScene(scene); }
};
struct GeometryDeleter {
  void operator()(RTCGeometry geometry) const { rtcReleaseGeometry(geometry); }
};
using DeviceHandle = std::unique_ptr<RTCDeviceTy, DeviceDeleter>;
using SceneHandle = std::unique_ptr<RTCSceneTy, SceneDeleter>;
using GeometryHandle = std::unique_ptr<RTCGeometryTy, GeometryDeleter>;

struct Mesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<std::array<unsigned, 3>> triangles;
};

// a box of full extents size_m centred on the origin, two triangles per face
Mesh box_mesh(const Eigen::Vector3f& size_m) {
  const Eigen::Vector3f half = size_m / 2.0f;
  Mesh mesh;
  for (int i = 0; i < 8; ++i) {
    // bit 0 picks the x side, bit 1 the y side, bit 2 the z side
    mesh.vertices.emplace_back((i & 1) ? half.x() : -half.x(), (i & 2) ? half.y() : -half.y(),
                               (i & 4) ? half.z() : -half.z());
  }
  mesh.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                    {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return mesh;
}

// a closed prism of kCylinderSides sides around z, inscribed in the cylinder of size_m
Mesh cylinder_mesh(const Eigen::Vector3f& size_m) {
  const float half_height = size_m.z() / 2.0f;
  Mesh mesh;
  for (int i = 0; i < kCylinderSides; ++i) {
    const double angle_rad = 2.0 * std::numbers::pi * i / kCylinderSides;
    const float x = size_m.x() / 2.0f * static_cast<float>(std::cos(angle_rad));
    const float y = size_m.y() / 2.0f * static_cast<float>(std::sin(angle_rad));
    mesh.vertices.emplace_back(x, y, -half_height);
    mesh.vertices.emplace_back(x, y, half_height);
  }
  const unsigned bottom_centre = mesh.vertices.size();
  mesh.vertices.emplace_back(0.0f, 0.0f, -half_height);
  const unsigned top_centre = mesh.vertices.size();
  mesh.vertices.emplace_back(0.0f, 0.0f, half_height);
  for (unsigned i = 0; i < kCylinderSides; ++i) {
    const unsigned next = (i + 1) % kCylinderSides;
    const unsigned b0 = 2 * i, t0 = 2 * i + 1, b1 = 2 * next, t1 = 2 * next + 1;
    mesh.triangles.push_back({b0, b1, t1});
    mesh.triangles.push_back({b0, t1, t0});
    mesh.triangles.push_back({bottom_centre, b1, b0});
    mesh.triangles.push_back({top_centre, t0, t1});
  }
  return mesh;
}

Mesh floor_mesh(float z_m, float half_extent_m) {
  Mesh mesh;
  mesh.vertices = {{-half_extent_m, -half_extent_m, z_m},
                   {half_extent_m, -half_extent_m, z_m},
                   {half_extent_m, half_extent_m, z_m},
                   {-half_extent_m, half_extent_m, z_m}};
  mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  return mesh;
}

void check_albedo(float albedo) {
  if (!(albedo >= 0.0f && albedo <= 1.0f)) {
    throw std::invalid_argument("albedo must be in [0, 1], got " + std::to_string(albedo));
  }
}

}  // namespace

namespace detail {

// one primitive: its prototype sub-scene and the instance that places it in the world
struct Body {
  SceneHandle prototype;
  GeometryHandle instance;
  float albedo = 0.0f;
  Eigen::Matrix3f world_from_body_rotation = Eigen::Matrix3f::Identity();
};

struct RaySceneState {
  // the error callback writes here; the state lives on the heap so the address stays put
  std::string last_error_message;
  DeviceHandle device;
  SceneHandle top;
  std::vector<Body> bodies;
  bool committed = false;

  // throws if Embree recorded an error during `operation`
  void check(const char* operation) {
    const RTCError code = rtcGetDeviceError(device.get());
    if (code == RTC_ERROR_NONE) return;
    std::string message = std::string("Embree failed to ") + operation + ": " + error_name(code);
    if (!last_error_message.empty()) message += " (" + last_error_message + ")";
    last_error_message.clear();
    throw std::runtime_error(message);
  }

  SceneHandle new_prototype(GeometryHandle geometry) {
    SceneHandle scene(rtcNewScene(device.get()));
    rtcSetSceneFlags(scene.get(), RTC_SCENE_FLAG_ROBUST);
    rtcSetSceneBuildQuality(scene.get(), RTC_BUILD_QUALITY_HIGH);
    rtcCommitGeometry(geometry.get());
    rtcAttachGeometry(scene.get(), geometry.get());
    rtcCommitScene(scene.get());
    check("build a prototype scene");
    return scene;
  }

  GeometryHandle new_mesh(const Mesh& mesh) {
    GeometryHandle geometry(rtcNewGeometry(device.get(), RTC_GEOMETRY_TYPE_TRIANGLE));
    auto* vertices = static_cast<float*>(
        rtcSetNewGeometryBuffer(geometry.get(), RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                3 * sizeof(float), mesh.vertices.size()));
    auto* indices = static_cast<unsigned*>(
        rtcSetNewGeometryBuffer(geometry.get(), RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                3 * sizeof(unsigned), mesh.triangles.size()));
    check("allocate a mesh");
    for (const Eigen::Vector3f& v : mesh.vertices) {
      vertices = std::copy(v.data(), v.data() + 3, vertices);
    }
    for (const std::array<unsigned, 3>& t : mesh.triangles) {
      indices = std::copy(t.begin(), t.end(), indices);
    }
    return geometry;
  }

  GeometryHandle new_sphere(float radius_m) {
    GeometryHandle geometry(rtcNewGeometry(device.get(), RTC_GEOMETRY_TYPE_SPHERE_POINT));
    auto* point = static_cast<float*>(rtcSetNewGeometryBuffer(
        geometry.get(), RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 4 * sizeof(float), 1));
    check("allocate a sphere");
    point[0] = point[1] = point[2] = 0.0f;
    point[3] = radius_m;
    return geometry;
  }

  // instances the prototype at the identity pose; returns the new body's id
  int add_body(SceneHandle prototype, float albedo) {
    const auto id = static_cast<unsigned>(bodies.size());
    GeometryHandle instance(rtcNewGeometry(device.get(), RTC_GEOMETRY_TYPE_INSTANCE));
    rtcSetGeometryInstancedScene(instance.get(), prototype.get());
    const Eigen::Matrix<float, 3, 4> identity = Eigen::Matrix<float, 3, 4>::Identity();
    rtcSetGeometryTransform(instance.get(), 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, identity.data());
    rtcCommitGeometry(instance.get());
    rtcAttachGeometryByID(top.get(), instance.get(), id);
    check("add an instance");
    bodies.push_back({std::move(prototype), std::move(instance), albedo});
    committed = false;
    return static_cast<int>(id);
  }

  Body& body(int id) {
    if (id < 0 || id >= static_cast<int>(bodies.size())) {
      throw std::out_of_range("no primitive with id " + std::to_string(id) + " (" +
                              std::to_string(bodies.size()) + " in the scene)");
    }
    return bodies[id];
  }

  void require_committed() const {
    if (!committed) {
      throw std::logic_error("RayScene changed since its last commit(); call commit() first");
    }
  }
};

}  // namespace detail

namespace {

void record_error(void* user, RTCError /*code*/, const char* message) {
  static_cast<detail::RaySceneState*>(user)->last_error_message = message ? message : "";
}

// what one pixel's ray found; the normal is in the frame of the body it hit
struct RayHit {
  float depth_m;  // along the optical axis
  Eigen::Vector3f normal_body;
  unsigned body;
  Eigen::Vector3f direction_world;
};

// casts one ray per pixel, a packet per tile with the lanes outside the image masked off; calls
// on_hit(pixel, hit) for each hit and on_miss(pixel) for each miss
template <class OnHit, class OnMiss>
void cast_image(const detail::RaySceneState& state, const Eigen::Isometry3d& world_from_camera,
                const CameraIntrinsics& intrinsics, OnHit&& on_hit, OnMiss&& on_miss) {
  validate(intrinsics);
  state.require_committed();

  const double focal_px =
      intrinsics.height / 2.0 / std::tan(intrinsics.fov_y_deg * std::numbers::pi / 360.0);
  const Eigen::Matrix3f rotation = world_from_camera.linear().cast<float>();
  const Eigen::Vector3f origin = world_from_camera.translation().cast<float>();
  const Eigen::Vector3f forward = rotation.col(0);
  const Eigen::Vector3f left = rotation.col(1);
  const Eigen::Vector3f up = rotation.col(2);
  // a direction with unit forward component, so the hit distance is the depth along the axis
  auto direction = [&](int row, int col) -> Eigen::Vector3f {
    const auto left_slope = static_cast<float>(-(col + 0.5 - intrinsics.width / 2.0) / focal_px);
    const auto up_slope = static_cast<float>(-(row + 0.5 - intrinsics.height / 2.0) / focal_px);
    return forward + left_slope * left + up_slope * up;
  };
  const auto max_range_m = static_cast<float>(intrinsics.max_range_m);

  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;

  RTCRayHit16 packet;
  alignas(64) int valid[kPacketSize];
  int pixels[kPacketSize];
  Eigen::Vector3f directions_world[kPacketSize];
  for (int row0 = 0; row0 < intrinsics.height; row0 += kTileHeight) {
    for (int col0 = 0; col0 < intrinsics.width; col0 += kTileWidth) {
      for (int lane = 0; lane < kPacketSize; ++lane) {
        const int row = row0 + lane / kTileWidth;
        const int col = col0 + lane % kTileWidth;
        const bool inside = row < intrinsics.height && col < intrinsics.width;
        valid[lane] = inside ? -1 : 0;
        pixels[lane] = row * intrinsics.width + col;
        const Eigen::Vector3f d = inside ? direction(row, col) : forward;
        directions_world[lane] = d;
        packet.ray.org_x[lane] = origin.x();
        packet.ray.org_y[lane] = origin.y();
        packet.ray.org_z[lane] = origin.z();
        packet.ray.tnear[lane] = 0.0f;
        packet.ray.dir_x[lane] = d.x();
        packet.ray.dir_y[lane] = d.y();
        packet.ray.dir_z[lane] = d.z();
        packet.ray.time[lane] = 0.0f;
        packet.ray.tfar[lane] = max_range_m;
        packet.ray.mask[lane] = std::numeric_limits<unsigned>::max();
        packet.ray.id[lane] = lane;
        packet.ray.flags[lane] = 0;
        packet.hit.geomID[lane] = RTC_INVALID_GEOMETRY_ID;
        packet.hit.instID[0][lane] = RTC_INVALID_GEOMETRY_ID;
      }
      rtcIntersect16(valid, state.top.get(), &context, &packet);
      for (int lane = 0; lane < kPacketSize; ++lane) {
        if (!valid[lane]) continue;
        if (packet.hit.geomID[lane] == RTC_INVALID_GEOMETRY_ID) {
          on_miss(pixels[lane]);
        } else {
          on_hit(pixels[lane],
                 RayHit{packet.ray.tfar[lane],
                        {packet.hit.Ng_x[lane], packet.hit.Ng_y[lane], packet.hit.Ng_z[lane]},
                        packet.hit.instID[0][lane],
                        directions_world[lane]});
        }
      }
    }
  }
}

// zero-mean unit-variance normal deviates by Box-Muller on the raw 64-bit draws, so the sequence
// depends only on the (standard-specified) mt19937_64 engine
class GaussianSampler {
 public:
  explicit GaussianSampler(std::mt19937_64& rng) : rng_(rng) {}

  double next() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    // 53 random bits each: u_open in (0, 1] keeps the logarithm finite, u in [0, 1)
    constexpr double kScale = 1.0 / static_cast<double>(uint64_t{1} << 53);
    const double u_open = static_cast<double>((rng_() >> 11) + 1) * kScale;
    const double u = static_cast<double>(rng_() >> 11) * kScale;
    const double radius = std::sqrt(-2.0 * std::log(u_open));
    const double angle_rad = 2.0 * std::numbers::pi * u;
    spare_ = radius * std::sin(angle_rad);
    has_spare_ = true;
    return radius * std::cos(angle_rad);
  }

 private:
  std::mt19937_64& rng_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

void check_noise_arguments(int n, double sigma, const char* sigma_name) {
  if (n < 0) throw std::invalid_argument("pixel count must be >= 0, got " + std::to_string(n));
  if (!(sigma >= 0.0 && std::isfinite(sigma))) {
    throw std::invalid_argument(std::string(sigma_name) + " must be finite and >= 0, got " +
                                std::to_string(sigma));
  }
}

}  // namespace

void validate(const CameraIntrinsics& intrinsics) {
  auto fail = [](const char* field, const std::string& rule, double value) {
    throw std::invalid_argument("CameraIntrinsics." + std::string(field) + " must be " + rule +
                                ", got " + std::to_string(value));
  };
  const std::string side_rule = "in 1.." + std::to_string(kMaxImageSide);
  if (intrinsics.width < 1 || intrinsics.width > kMaxImageSide) {
    fail("width", side_rule, intrinsics.width);
  }
  if (intrinsics.height < 1 || intrinsics.height > kMaxImageSide) {
    fail("height", side_rule, intrinsics.height);
  }
  if (!(intrinsics.fov_y_deg > kMinFovYDeg && intrinsics.fov_y_deg < kMaxFovYDeg)) {
    fail("fov_y_deg", "in (1, 179)", intrinsics.fov_y_deg);
  }
  if (!(intrinsics.min_range_m > 0.0)) fail("min_range_m", "> 0", intrinsics.min_range_m);
  if (!(intrinsics.max_range_m > intrinsics.min_range_m && std::isfinite(intrinsics.max_range_m))) {
    fail("max_range_m", "finite and > min_range_m", intrinsics.max_range_m);
  }
}

RayScene::RayScene() : state_(std::make_unique<detail::RaySceneState>()) {
  state_->device.reset(rtcNewDevice("threads=1"));
  if (!state_->device) {
    throw std::runtime_error(std::string("Embree failed to create a device: ") +
                             error_name(rtcGetDeviceError(nullptr)));
  }
  rtcSetDeviceErrorFunction(state_->device.get(), record_error, state_.get());
  state_->top.reset(rtcNewScene(state_->device.get()));
  rtcSetSceneFlags(state_->top.get(), RTC_SCENE_FLAG_DYNAMIC | RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(state_->top.get(), RTC_BUILD_QUALITY_LOW);
  state_->check("create the top-level scene");
}

RayScene::~RayScene() = default;
RayScene::RayScene(RayScene&&) noexcept = default;
RayScene& RayScene::operator=(RayScene&&) noexcept = default;

int RayScene::add_primitive(Shape shape, const Eigen::Vector3d& size_m, float albedo) {
  if (!(size_m.minCoeff() > 0.0 && size_m.allFinite())) {
    throw std::invalid_argument("primitive size_m must be finite and > 0 on every axis");
  }
  check_albedo(albedo);
  const Eigen::Vector3f size_f = size_m.cast<float>();
  switch (shape) {
    case Shape::kBox:
      return state_->add_body(state_->new_prototype(state_->new_mesh(box_mesh(size_f))), albedo);
    case Shape::kCylinder:
      return state_->add_body(state_->new_prototype(state_->new_mesh(cylinder_mesh(size_f))),
                              albedo);
    case Shape::kSphere:
      if ((size_m.array() - size_m.x()).abs().maxCoeff() > kSphereRoundTolerance * size_m.x()) {
        throw std::invalid_argument("a sphere's size_m must be (d, d, d)");
      }
      return state_->add_body(state_->new_prototype(state_->new_sphere(size_f.x() / 2.0f)), albedo);
  }
  throw std::invalid_argument("unknown Shape");
}

void RayScene::add_floor(double z_m, float albedo, double half_extent_m) {
  check_albedo(albedo);
  if (!(half_extent_m > 0.0 && std::isfinite(half_extent_m) && std::isfinite(z_m))) {
    throw std::invalid_argument("floor z_m must be finite and half_extent_m finite and > 0");
  }
  const Mesh mesh = floor_mesh(static_cast<float>(z_m), static_cast<float>(half_extent_m));
  state_->add_body(state_->new_prototype(state_->new_mesh(mesh)), albedo);
}

void RayScene::set_pose(int id, const Eigen::Isometry3d& world_from_body) {
  detail::Body& body = state_->body(id);
  const Eigen::Matrix3d rotation = world_from_body.linear();
  if (!((rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() <
            kRigidTolerance &&
        rotation.determinant() > 0.0 && world_from_body.translation().allFinite())) {
    throw std::invalid_argument("set_pose: world_from_body must be a finite rigid transform");
  }
  const Eigen::Matrix<float, 3, 4> transform = world_from_body.matrix().topRows<3>().cast<float>();
  rtcSetGeometryTransform(body.instance.get(), 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR,
                          transform.data());
  rtcCommitGeometry(body.instance.get());
  state_->check("set a pose");
  body.world_from_body_rotation = rotation.cast<float>();
  state_->committed = false;
}

void RayScene::set_visible(int id, bool visible) {
  detail::Body& body = state_->body(id);
  if (visible) {
    rtcEnableGeometry(body.instance.get());
  } else {
    rtcDisableGeometry(body.instance.get());
  }
  state_->check("change visibility");
  state_->committed = false;
}

void RayScene::commit() {
  rtcCommitScene(state_->top.get());
  state_->check("commit the top-level scene");
  state_->committed = true;
}

void render_depth(const RayScene& scene, const Eigen::Isometry3d& world_from_camera,
                  const CameraIntrinsics& intrinsics, float* depth_m) {
  const auto min_m = static_cast<float>(intrinsics.min_range_m);
  const auto max_m = static_cast<float>(intrinsics.max_range_m);
  cast_image(
      *scene.state_, world_from_camera, intrinsics,
      [&](int pixel, const RayHit& hit) { depth_m[pixel] = std::clamp(hit.depth_m, min_m, max_m); },
      [&](int pixel) { depth_m[pixel] = max_m; });
}

void render_gray(const RayScene& scene, const Eigen::Isometry3d& world_from_camera,
                 const CameraIntrinsics& intrinsics, uint8_t* pixels) {
  const detail::RaySceneState& state = *scene.state_;
  const Eigen::Vector3f behind_camera = -world_from_camera.linear().col(0).cast<float>();
  const Eigen::Vector3f to_light =
      (kLightUpWeight * Eigen::Vector3f::UnitZ() + kLightBehindCameraWeight * behind_camera)
          .normalized();
  cast_image(
      state, world_from_camera, intrinsics,
      [&](int pixel, const RayHit& hit) {
        const detail::Body& body = state.bodies[hit.body];
        Eigen::Vector3f normal = (body.world_from_body_rotation * hit.normal_body).normalized();
        if (normal.dot(hit.direction_world) > 0.0f) normal = -normal;
        const float lit = kAmbient + kDiffuse * std::max(0.0f, normal.dot(to_light));
        const float gray = kMaxGray * std::clamp(body.albedo * lit, 0.0f, 1.0f);
        pixels[pixel] = static_cast<uint8_t>(std::lround(gray));
      },
      [&](int pixel) { pixels[pixel] = 0; });
}

void add_gaussian_noise(float* depth_m, int n, double sigma_fraction, double min_m, double max_m,
                        std::mt19937_64& rng) {
  check_noise_arguments(n, sigma_fraction, "sigma_fraction");
  if (!(min_m < max_m)) {
    throw std::invalid_argument("min_m must be < max_m, got " + std::to_string(min_m) + " and " +
                                std::to_string(max_m));
  }
  // compare in float, as the depths were clipped in float
  const auto no_return_m = static_cast<float>(max_m);
  GaussianSampler gaussian(rng);
  for (int i = 0; i < n; ++i) {
    if (depth_m[i] >= no_return_m) continue;
    const double depth = depth_m[i];
    const double noisy = depth + sigma_fraction * depth * gaussian.next();
    depth_m[i] = static_cast<float>(std::clamp(noisy, min_m, max_m));
  }
}

void add_gaussian_noise(uint8_t* pixels, int n, double sigma_gray, std::mt19937_64& rng) {
  check_noise_arguments(n, sigma_gray, "sigma_gray");
  GaussianSampler gaussian(rng);
  for (int i = 0; i < n; ++i) {
    const double noisy = std::round(pixels[i] + sigma_gray * gaussian.next());
    pixels[i] = static_cast<uint8_t>(std::clamp(noisy, 0.0, static_cast<double>(kMaxGray)));
  }
}

}  // namespace quadnav::sim

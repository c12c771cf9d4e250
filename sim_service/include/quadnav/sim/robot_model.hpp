#pragma once
// A robot as a tree of rigid links read from URDF: the part of the URDF quadnav simulates.

#include <Eigen/Geometry>

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "quadnav/sim/scene.hpp"

namespace quadnav::sim {

/// A malformed or unsupported URDF; what() names the file and the element.
class UrdfError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One collision primitive of a link, placed in the link frame.
struct CollisionShape {
  std::string name;
  Shape shape = Shape::kBox;
  Eigen::Vector3d size_m = Eigen::Vector3d::Zero();  ///< as SceneObject::size_m
  Eigen::Isometry3d link_from_shape = Eigen::Isometry3d::Identity();
};

enum class JointType { kRevolute, kFixed };

/// A link with the joint that attaches it to its parent (the base has no joint).
struct LinkSpec {
  std::string name;
  int parent = -1;  ///< index into RobotModel::links; -1 for the base
  std::string joint_name;
  JointType joint_type = JointType::kFixed;
  Eigen::Isometry3d parent_from_joint = Eigen::Isometry3d::Identity();  ///< at q = 0
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  ///< unit, joint (= link) frame
  double lower_rad = 0.0;
  double upper_rad = 0.0;
  double effort_nm = 0.0;
  double velocity_rad_s = 0.0;
  double damping_nm_s_rad = 0.0;
  double friction_nm = 0.0;
  double mass_kg = 0.0;
  Eigen::Isometry3d link_from_inertial = Eigen::Isometry3d::Identity();
  Eigen::Matrix3d inertia_kgm2 = Eigen::Matrix3d::Zero();  ///< about the COM, inertial frame
  std::vector<CollisionShape> collisions;
};

/// The whole tree: links[0] is the base; every parent comes before its children.
struct RobotModel {
  std::string name;
  std::vector<LinkSpec> links;
  /// Indices into `links` of the revolute joints, in the order the URDF lists them; this is
  /// the order of joint states and commands.
  std::vector<int> actuated;

  int link_index(const std::string& link_name) const;  ///< -1 when absent
  double total_mass_kg() const;
};

/// Parses URDF text. Supported: revolute, continuous and fixed joints; box, cylinder and
/// sphere collision geometry. Anything else (meshes, prismatic or floating joints, a link
/// with a joint but no mass) is a UrdfError naming `origin` and the element.
RobotModel parse_urdf(const std::string& xml, const std::string& origin);
RobotModel load_urdf(const std::filesystem::path& path);

}  // namespace quadnav::sim

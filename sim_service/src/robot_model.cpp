#include "quadnav/sim/robot_model.hpp"

#include <console_bridge/console.h>
#include <urdf_parser/urdf_parser.h>

#include <Eigen/Eigenvalues>

#include <cmath>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <regex>
#include <set>
#include <sstream>

#include <fmt/format.h>

namespace quadnav::sim {
namespace {

// urdfdom reports parse errors through console_bridge; collect them for our message
class CollectingHandler final : public console_bridge::OutputHandler {
 public:
  void log(const std::string& text, console_bridge::LogLevel level, const char*, int) override {
    if (level >= console_bridge::CONSOLE_BRIDGE_LOG_WARN) messages.push_back(text);
  }
  std::vector<std::string> messages;
};

// Clears every link's children when it goes out of scope (why: parse_urdf).
class CutChildLinks final {
 public:
  explicit CutChildLinks(urdf::ModelInterface* model) : model_(model) {}
  CutChildLinks(const CutChildLinks&) = delete;
  CutChildLinks& operator=(const CutChildLinks&) = delete;
  ~CutChildLinks() {
    for (auto& [name, link] : model_->links_) link->child_links.clear();
  }

 private:
  urdf::ModelInterface* model_;
};

Eigen::Isometry3d to_isometry(const urdf::Pose& pose) {
  double x = 0, y = 0, z = 0, w = 1;
  pose.rotation.getQuaternion(x, y, z, w);
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::Quaterniond(w, x, y, z).normalized().toRotationMatrix();
  t.translation() = Eigen::Vector3d(pose.position.x, pose.position.y, pose.position.z);
  return t;
}

CollisionShape to_collision(const urdf::Collision& c, const std::string& origin,
                            const std::string& link, size_t index) {
  CollisionShape shape;
  shape.name = c.name.empty() ? fmt::format("{}_collision_{}", link, index) : c.name;
  shape.link_from_shape = to_isometry(c.origin);
  const auto where = [&] {
    return fmt::format("{}: link '{}', collision {}", origin, link, index);
  };
  if (!c.geometry) throw UrdfError(where() + ": has no geometry");
  switch (c.geometry->type) {
    case urdf::Geometry::BOX: {
      const auto& b = dynamic_cast<const urdf::Box&>(*c.geometry);
      shape.shape = Shape::kBox;
      shape.size_m = Eigen::Vector3d(b.dim.x, b.dim.y, b.dim.z);
      break;
    }
    case urdf::Geometry::CYLINDER: {
      const auto& cyl = dynamic_cast<const urdf::Cylinder&>(*c.geometry);
      shape.shape = Shape::kCylinder;
      shape.size_m = Eigen::Vector3d(2 * cyl.radius, 2 * cyl.radius, cyl.length);
      break;
    }
    case urdf::Geometry::SPHERE: {
      const auto& s = dynamic_cast<const urdf::Sphere&>(*c.geometry);
      shape.shape = Shape::kSphere;
      shape.size_m = Eigen::Vector3d::Constant(2 * s.radius);
      break;
    }
    default:
      throw UrdfError(where() +
                      ": geometry is a mesh; only box, cylinder and sphere are supported");
  }
  if (!(shape.size_m.array() > 0.0).all() || !shape.size_m.allFinite()) {
    throw UrdfError(where() + ": geometry sizes must be positive");
  }
  return shape;
}

// revolute/continuous joint names in the order the document lists them
std::vector<std::string> joint_names_in_document_order(const std::string& xml) {
  static const std::regex re(R"re(<joint\s[^>]*name\s*=\s*["']([^"']+)["'])re");
  std::vector<std::string> names;
  for (auto it = std::sregex_iterator(xml.begin(), xml.end(), re); it != std::sregex_iterator();
       ++it) {
    names.push_back((*it)[1]);
  }
  return names;
}

// Where `text` stops being well-formed UTF-8 (or holds a NUL), if it does. TinyXML, under
// urdfdom, steps over a multi-byte character by its lead byte's length without checking the
// bytes it skips, so a stray lead byte near the end reads past the text (found by urdf_fuzz).
std::optional<size_t> first_bad_utf8(const std::string& text) {
  const auto* b = reinterpret_cast<const unsigned char*>(text.data());
  const size_t n = text.size();
  for (size_t i = 0; i < n;) {
    const unsigned char c = b[i];
    size_t len = 0;
    if (c == 0) return i;
    if (c < 0x80) {
      len = 1;
    } else if (c >= 0xC2 && c <= 0xDF) {
      len = 2;
    } else if (c >= 0xE0 && c <= 0xEF) {
      len = 3;
    } else if (c >= 0xF0 && c <= 0xF4) {
      len = 4;
    } else {
      return i;  // a continuation byte without a lead, or a lead UTF-8 does not have
    }
    if (i + len > n) return i;
    for (size_t k = 1; k < len; ++k) {
      if ((b[i + k] & 0xC0) != 0x80) return i;
    }
    // no overlong three- and four-byte forms, no surrogates, nothing past U+10FFFF
    if ((c == 0xE0 && b[i + 1] < 0xA0) || (c == 0xED && b[i + 1] > 0x9F) ||
        (c == 0xF0 && b[i + 1] < 0x90) || (c == 0xF4 && b[i + 1] > 0x8F)) {
      return i;
    }
    i += len;
  }
  return std::nullopt;
}

}  // namespace

int RobotModel::link_index(const std::string& link_name) const {
  for (size_t i = 0; i < links.size(); ++i) {
    if (links[i].name == link_name) return static_cast<int>(i);
  }
  return -1;
}

double RobotModel::total_mass_kg() const {
  double m = 0.0;
  for (const auto& l : links) m += l.mass_kg;
  return m;
}

RobotModel parse_urdf(const std::string& xml, const std::string& origin) {
  if (const std::optional<size_t> bad = first_bad_utf8(xml)) {
    throw UrdfError(fmt::format("{}: byte {} (0x{:02x}) is {}: a URDF file is UTF-8 text", origin,
                                *bad, static_cast<unsigned char>(xml[*bad]),
                                xml[*bad] == '\0' ? "a NUL" : "not well-formed UTF-8"));
  }
  urdf::ModelInterfaceSharedPtr urdf_model;
  CollectingHandler handler;
  {
    static std::mutex mutex;  // console_bridge's handler is process-global
    std::lock_guard lock(mutex);
    console_bridge::useOutputHandler(&handler);
    urdf_model = urdf::parseURDF(xml);
    console_bridge::restorePreviousOutputHandler();
  }
  if (!urdf_model) {
    std::string detail = handler.messages.empty()
                             ? "not a valid URDF document"
                             : fmt::format("{}", fmt::join(handler.messages, "; "));
    throw UrdfError(fmt::format("{}: {}", origin, detail));
  }
  // urdfdom links a parent to its children by shared_ptr, so a loop in the file is a reference
  // cycle: cut the links when done, or the whole model leaks
  const CutChildLinks cut{urdf_model.get()};
  const urdf::LinkConstSharedPtr root = urdf_model->getRoot();
  if (!root) throw UrdfError(origin + ": the URDF has no root link");

  RobotModel model;
  model.name = urdf_model->getName();
  // depth-first, parents before children. urdfdom accepts a link that is the child of two
  // joints, which makes a loop or a second path to it: each link must be reached once.
  std::set<std::string> reached;
  std::vector<std::pair<urdf::LinkConstSharedPtr, int>> stack{{root, -1}};
  while (!stack.empty()) {
    auto [link, parent] = stack.back();
    stack.pop_back();
    const std::string where = fmt::format("{}: link '{}'", origin, link->name);
    if (!reached.insert(link->name).second) {
      throw UrdfError(where + ": is the child of more than one joint; the links must form a tree");
    }
    LinkSpec spec;
    spec.name = link->name;
    spec.parent = parent;
    if (link->inertial) {
      const urdf::Inertial& in = *link->inertial;
      spec.mass_kg = in.mass;
      spec.link_from_inertial = to_isometry(in.origin);
      spec.inertia_kgm2 << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
      if (!(in.mass > 0.0) || !std::isfinite(in.mass))
        throw UrdfError(where + ": inertial mass must be positive");
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(spec.inertia_kgm2);
      if (!spec.inertia_kgm2.allFinite() || eig.eigenvalues().minCoeff() <= 0.0) {
        throw UrdfError(where + ": inertia must be positive definite");
      }
    }
    for (size_t i = 0; i < link->collision_array.size(); ++i) {
      spec.collisions.push_back(to_collision(*link->collision_array[i], origin, link->name, i));
    }
    if (parent >= 0) {
      const urdf::Joint& j = *link->parent_joint;
      spec.joint_name = j.name;
      const std::string jwhere = fmt::format("{}: joint '{}'", origin, j.name);
      spec.parent_from_joint = to_isometry(j.parent_to_joint_origin_transform);
      switch (j.type) {
        case urdf::Joint::REVOLUTE:
        case urdf::Joint::CONTINUOUS: {
          spec.joint_type = JointType::kRevolute;
          const Eigen::Vector3d axis(j.axis.x, j.axis.y, j.axis.z);
          if (!(axis.norm() > 1e-9)) throw UrdfError(jwhere + ": axis is zero");
          spec.axis = axis.normalized();
          if (j.type == urdf::Joint::REVOLUTE) {
            if (!j.limits) throw UrdfError(jwhere + ": a revolute joint needs <limit>");
            spec.lower_rad = j.limits->lower;
            spec.upper_rad = j.limits->upper;
            if (!(spec.lower_rad < spec.upper_rad))
              throw UrdfError(jwhere + ": limit lower must be below upper");
          } else {
            spec.lower_rad = -INFINITY;
            spec.upper_rad = INFINITY;
          }
          spec.effort_nm = j.limits ? j.limits->effort : 0.0;
          spec.velocity_rad_s = j.limits ? j.limits->velocity : 0.0;
          if (!(spec.effort_nm > 0.0)) throw UrdfError(jwhere + ": limit effort must be positive");
          if (j.dynamics) {
            spec.damping_nm_s_rad = j.dynamics->damping;
            spec.friction_nm = j.dynamics->friction;
            if (spec.damping_nm_s_rad < 0 || spec.friction_nm < 0) {
              throw UrdfError(jwhere + ": dynamics damping and friction must not be negative");
            }
          }
          if (!link->inertial)
            throw UrdfError(where + ": a link moved by a revolute joint needs <inertial>");
          break;
        }
        case urdf::Joint::FIXED:
          spec.joint_type = JointType::kFixed;
          break;
        default:
          throw UrdfError(jwhere + ": only revolute, continuous and fixed joints are supported");
      }
    }
    if (!link->inertial && !spec.collisions.empty() && parent < 0) {
      throw UrdfError(where + ": the base link needs <inertial>");
    }
    const int index = static_cast<int>(model.links.size());
    model.links.push_back(std::move(spec));
    // push children in reverse so the first child is visited first
    for (auto it = link->child_links.rbegin(); it != link->child_links.rend(); ++it) {
      stack.emplace_back(*it, index);
    }
  }
  // a link the walk did not reach is on a loop off the tree (urdfdom refuses a second root)
  for (const auto& [name, link] : urdf_model->links_) {
    if (reached.count(name) == 0) {
      throw UrdfError(fmt::format(
          "{}: link '{}' is not connected to the root link '{}'; the links must form a tree",
          origin, name, root->name));
    }
  }
  if (model.links[0].mass_kg <= 0.0)
    throw UrdfError(origin + ": the base link '" + model.links[0].name + "' needs <inertial>");

  std::map<std::string, int> by_joint;
  for (size_t i = 1; i < model.links.size(); ++i)
    by_joint[model.links[i].joint_name] = static_cast<int>(i);
  for (const std::string& name : joint_names_in_document_order(xml)) {
    auto it = by_joint.find(name);
    if (it != by_joint.end() && model.links[it->second].joint_type == JointType::kRevolute) {
      model.actuated.push_back(it->second);
    }
  }
  return model;
}

RobotModel load_urdf(const std::filesystem::path& path) {
  std::error_code ec;
  if (std::filesystem::exists(path, ec) && !std::filesystem::is_regular_file(path, ec)) {
    // a FIFO would block the open, a device never end
    throw UrdfError(path.string() + ": not a regular file (a directory, a pipe or a device?)");
  }
  std::ifstream in(path);
  if (!in) throw UrdfError(path.string() + ": URDF file not found or unreadable");
  std::stringstream text;
  text << in.rdbuf();
  return parse_urdf(text.str(), path.string());
}

}  // namespace quadnav::sim

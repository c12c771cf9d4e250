#include "quadnav/sim/sim_world.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <fmt/format.h>

namespace quadnav::sim {
namespace {

// joint PD that holds the stand pose until the first command arrives
constexpr double kHoldKp = 20.0;
constexpr double kHoldKd = 0.5;
// relocated objects keep this far from the trunk centre, so none appears under the robot
constexpr double kRelocateClearanceM = 0.4;
constexpr int kRelocateTries = 64;
// and this far from the people, footprint to footprint, so none appears inside one
constexpr double kRelocatePersonClearanceM = 0.1;
constexpr double kMoverWaitS = 1.0;      // a person stopped by the robot waits this long once clear
constexpr double kHeadingProbeM = 0.01;  // how far ahead a person's heading is read
const char* const kFeet[] = {"FR_foot", "FL_foot", "HR_foot", "HL_foot"};

// platform-independent uniform draws from raw generator bits
double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }
double uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * uniform01(rng);
}

Eigen::Isometry3d planar_pose(double x, double y, double z, double yaw) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  t.translation() = Eigen::Vector3d(x, y, z);
  return t;
}

Eigen::Isometry3d object_pose(const SceneObject& o) {
  return planar_pose(o.position_m.x(), o.position_m.y(), o.position_m.z(), o.yaw_rad);
}

// a person's way there along its waypoints
double waypoints_length_m(const MovingObstacle& m) {
  double total = 0.0;
  for (size_t k = 1; k < m.waypoints_m.size(); ++k)
    total += (m.waypoints_m[k] - m.waypoints_m[k - 1]).norm();
  return total;
}

// where a person walking there and back along its waypoints (`total_m` one way) stands `s_m`
// into the loop: out for s_m up to total_m, then back
Eigen::Vector2d along_waypoints(const MovingObstacle& m, double total_m, double s_m) {
  double s = s_m <= total_m ? s_m : 2.0 * total_m - s_m;
  Eigen::Vector2d p = m.waypoints_m.back();
  for (size_t k = 1; k < m.waypoints_m.size(); ++k) {
    const double len = (m.waypoints_m[k] - m.waypoints_m[k - 1]).norm();
    if (s <= len && len > 0.0) {
      p = m.waypoints_m[k - 1] + (m.waypoints_m[k] - m.waypoints_m[k - 1]) * (s / len);
      break;
    }
    s -= len;
  }
  return p;
}

// the radius of the disc a primitive's footprint fits in, whatever its yaw
double footprint_radius_m(Shape shape, const Eigen::Vector3d& size_m) {
  return shape == Shape::kBox ? 0.5 * size_m.head<2>().norm()
                              : 0.5 * std::max(size_m.x(), size_m.y());
}

}  // namespace

SimWorld::SimWorld(SimConfig config, std::optional<RobotModel> model)
    : config_(std::move(config)), model_(std::move(model)) {
  if (config_.robot == RobotKind::kConcrete && !model_) {
    throw std::invalid_argument("the concrete robot needs a robot model");
  }
  validate(config_.front.intrinsics);
  validate(config_.foothold.intrinsics);
  if (model_) {
    for (const char* foot : kFeet) feet_links_.push_back(model_->link_index(foot));
    if (config_.initial_q_rad.empty()) config_.initial_q_rad.assign(model_->actuated.size(), 0.0);
    if (config_.initial_q_rad.size() != model_->actuated.size()) {
      throw std::invalid_argument(
          "initial_q_rad has " + std::to_string(config_.initial_q_rad.size()) +
          " values; the robot has " + std::to_string(model_->actuated.size()) + " joints");
    }
  }
}

SimWorld::~SimWorld() = default;

int SimWorld::joint_count() const {
  return config_.robot == RobotKind::kConcrete ? static_cast<int>(model_->actuated.size()) : 0;
}

double SimWorld::time_s() const { return static_cast<double>(tick_) * config_.physics.step_s; }

void SimWorld::reset(const Scene& scene, uint64_t seed) {
  scene_ = scene;
  goal_m_ = scene.goal_m;
  rng_.seed(seed);
  tick_ = 0;
  fallen_ = false;
  runaway_ = false;
  travelled_m_ = 0.0;
  next_relocation_m_ = scene.dynamic.relocate_every_m;
  touching_.clear();
  feet_down_.clear();
  grid_ = std::make_unique<OccupancyGrid>(scene_);
  placement_.reset();
  if (scene_.dynamic.enabled) placement_ = std::make_unique<OccupancyGrid>(*grid_);

  robot_ = nullptr;
  physics_.reset();
  physics_ = std::make_unique<PhysicsWorld>(config_.physics);
  physics_->add_floor();
  loose_objects_.clear();
  for (const SceneObject& o : scene_.objects) {
    const int index = physics_->add_object(o);
    if (physics_->object_is_loose(index)) loose_objects_.push_back(index);
  }
  mover_s_.assign(scene_.movers.size(), 0.0);
  mover_wait_ticks_.assign(scene_.movers.size(), 0);
  mover_turning_.assign(scene_.movers.size(), false);
  for (const MovingObstacle& m : scene_.movers) {
    const Eigen::Vector2d p = m.waypoints_m.front();
    physics_->add_mover(m.shape, m.size_m, planar_pose(p.x(), p.y(), m.size_m.z() / 2, 0.0));
  }

  const Eigen::Vector3d& start = scene_.start_m;
  last_xy_ = start.head<2>();
  if (config_.robot == RobotKind::kConcrete) {
    robot_ = &physics_->add_robot(
        *model_, planar_pose(start.x(), start.y(), config_.initial_height_m, start.z()),
        config_.initial_q_rad);
    targets_.resize(model_->actuated.size());
    targets_.q_des_rad = config_.initial_q_rad;
    targets_.kp.assign(model_->actuated.size(), kHoldKp);
    targets_.kd.assign(model_->actuated.size(), kHoldKd);
    applied_tau_.assign(model_->actuated.size(), 0.0);
  } else {
    abstract_xy_yaw_ = start;
    command_v_mps_ = 0.0;
    command_yaw_rate_ = 0.0;
  }
  last_v_world_.setZero();
  accel_world_.setZero();
  build_ray_scene();
}

void SimWorld::set_joint_targets(const JointTargets& targets) {
  const size_t n = static_cast<size_t>(joint_count());
  if (targets.tau_ff_nm.size() != n || targets.q_des_rad.size() != n ||
      targets.dq_des_rad_s.size() != n || targets.kp.size() != n || targets.kd.size() != n) {
    throw std::invalid_argument("joint targets must have one value per joint (" +
                                std::to_string(n) + ")");
  }
  targets_ = targets;
}

void SimWorld::set_com_command(double v_forward_mps, double yaw_rate_rad_s) {
  command_v_mps_ = std::isfinite(v_forward_mps) ? v_forward_mps : 0.0;
  command_yaw_rate_ = std::isfinite(yaw_rate_rad_s) ? yaw_rate_rad_s : 0.0;
}

int SimWorld::abstract_probe(const Eigen::Vector3d& xy_yaw) const {
  Eigen::Isometry3d box =
      planar_pose(xy_yaw.x(), xy_yaw.y(), config_.abstract_height_m, xy_yaw.z());
  box.translation().z() = config_.abstract_size_m.z() / 2 + 0.005;  // as step() places it
  int worst = 0;
  for (const Contact& c : physics_->overlaps(Shape::kBox, config_.abstract_size_m, box)) {
    if (c.other == Contact::Other::kMover || !scene_.objects[c.other_index].steppable) return 2;
    worst = 1;
  }
  return worst;
}

Eigen::Isometry3d SimWorld::abstract_pose() const {
  return planar_pose(abstract_xy_yaw_.x(), abstract_xy_yaw_.y(), config_.abstract_height_m,
                     abstract_xy_yaw_.z());
}

StepResult SimWorld::step() {
  if (!physics_) throw std::logic_error("step() before reset()");
  StepResult result;
  const double dt = config_.physics.step_s;
  move_movers();
  if (config_.robot == RobotKind::kConcrete) {
    robot_->apply(targets_, &applied_tau_);
    physics_->step();
    follow_loose_objects();
    const Eigen::Vector3d v = robot_->base_velocity_world();
    accel_world_ = (v - last_v_world_) / dt;
    last_v_world_ = v;
    result.collisions = collect_collisions();
    if (!runaway_) result.runaway = check_runaway();
  } else {
    const Eigen::Vector3d before = abstract_xy_yaw_;
    abstract_xy_yaw_.z() += command_yaw_rate_ * dt;
    abstract_xy_yaw_.x() += command_v_mps_ * dt * std::cos(abstract_xy_yaw_.z());
    abstract_xy_yaw_.y() += command_v_mps_ * dt * std::sin(abstract_xy_yaw_.z());
    physics_->step();
    follow_loose_objects();
    Eigen::Isometry3d box = abstract_pose();
    box.translation().z() = config_.abstract_size_m.z() / 2 + 0.005;  // clear of the floor
    const std::vector<Contact> hits = physics_->overlaps(Shape::kBox, config_.abstract_size_m, box);
    // everything touched counts as a collision; what it could not step over also stops it
    const bool blocked = std::any_of(hits.begin(), hits.end(), [&](const Contact& c) {
      return c.other == Contact::Other::kMover || !scene_.objects[c.other_index].steppable;
    });
    if (blocked) abstract_xy_yaw_ = before;  // the box stays where it was
    std::vector<std::pair<int, std::string>> now;
    for (const Contact& c : hits) {
      Collision col;
      col.robot_link = "body";
      col.other = c.other == Contact::Other::kObject ? scene_.objects[c.other_index].name
                                                     : scene_.movers[c.other_index].name;
      col.point_world_m = c.point_world_m;
      const auto key = std::make_pair(0, col.other);
      if (std::find(now.begin(), now.end(), key) != now.end()) continue;
      now.push_back(key);
      col.started = std::find(touching_.begin(), touching_.end(), key) == touching_.end();
      result.collisions.push_back(col);
    }
    touching_ = now;
  }
  ++tick_;

  const Eigen::Vector2d xy = ground_truth().world_from_body.translation().head<2>();
  // the way walked, as the benchmark measures a path: in moves of 2 cm or more from where the
  // last one ended, so that the trot's sway and contact jitter at every 2 ms step add nothing
  // (summed step by step they made "every metre walked" come early, and a standing robot walk)
  constexpr double kTravelStepM = 0.02;
  if (const double moved = (xy - last_xy_).norm(); moved >= kTravelStepM) {
    travelled_m_ += moved;
    last_xy_ = xy;
  }
  if (scene_.dynamic.enabled && travelled_m_ >= next_relocation_m_) {
    next_relocation_m_ += scene_.dynamic.relocate_every_m;
    if (scene_.dynamic.relocate_objects) result.objects_moved = relocate_small_objects();
    if (scene_.dynamic.move_target) result.target_moved = relocate_target();
  }
  check_fall(result);
  return result;
}

void SimWorld::follow_loose_objects() {
  // the scene keeps where each loose object went: the relocations, the goal's placement and
  // scene() read it (a tipped object's roll and pitch are the renderer's alone)
  for (const int i : loose_objects_) {
    const Eigen::Isometry3d pose = physics_->object_pose(i);
    SceneObject& o = scene_.objects[static_cast<size_t>(i)];
    o.position_m = pose.translation();
    o.yaw_rad = std::atan2(pose.linear()(1, 0), pose.linear()(0, 0));
  }
}

std::vector<Collision> SimWorld::collect_collisions() {
  std::vector<Collision> out;
  std::vector<std::pair<int, std::string>> now;
  feet_down_.assign(feet_links_.size(), false);
  for (const Contact& c : physics_->contacts()) {
    if (c.robot_link < 0) continue;
    const auto foot = std::find(feet_links_.begin(), feet_links_.end(), c.robot_link);
    const bool is_foot = foot != feet_links_.end();
    // a foot down on anything, the floor included: ground truth's contact flags
    if (is_foot) feet_down_[static_cast<size_t>(foot - feet_links_.begin())] = true;
    if (c.other == Contact::Other::kFloor && is_foot) continue;
    Collision col;
    col.robot_link = model_->links[c.robot_link].name;
    switch (c.other) {
      case Contact::Other::kFloor:
        col.other = "floor";
        break;
      case Contact::Other::kObject:
        col.other = scene_.objects[c.other_index].name;
        break;
      case Contact::Other::kMover:
        col.other = scene_.movers[c.other_index].name;
        break;
      case Contact::Other::kRobot:
        col.other = "self";
        break;
    }
    const auto key = std::make_pair(c.robot_link, col.other);
    if (std::find(now.begin(), now.end(), key) != now.end()) continue;
    now.push_back(key);
    col.point_world_m = c.point_world_m;
    col.impulse_ns = c.impulse_ns;
    col.started = std::find(touching_.begin(), touching_.end(), key) == touching_.end();
    out.push_back(col);
  }
  touching_ = now;
  return out;
}

std::string SimWorld::check_runaway() {
  int fastest = 0;
  double fastest_dq = 0.0;
  for (int j = 0; j < robot_->joint_count(); ++j) {
    if (std::abs(robot_->dq(j)) > std::abs(fastest_dq)) {
      fastest = j;
      fastest_dq = robot_->dq(j);
    }
  }
  const double omega = robot_->base_omega_world().norm();
  if (std::abs(fastest_dq) <= kRunawayJointRadS && omega <= kRunawayTrunkRadS &&
      std::isfinite(fastest_dq) && std::isfinite(omega)) {
    return {};
  }
  runaway_ = true;
  std::string touching;
  for (const Contact& c : physics_->contacts()) {
    if (c.robot_link < 0) continue;  // a loose object on the floor or on another
    std::string other = "floor";
    if (c.other == Contact::Other::kObject) other = scene_.objects[c.other_index].name;
    if (c.other == Contact::Other::kMover) other = scene_.movers[c.other_index].name;
    if (c.other == Contact::Other::kRobot) other = "self";
    touching += fmt::format("{}{}:{} ({:.2f} N s)", touching.empty() ? "" : ", ",
                            c.robot_link >= 0 ? model_->links[c.robot_link].name : "?", other,
                            c.impulse_ns);
  }
  const Eigen::Vector3d p = robot_->base_pose().translation();
  return fmt::format(
      "physics ran away at tick {}: {} at {:.0f} rad/s, trunk turning at {:.1f} rad/s, trunk at "
      "({:.2f}, {:.2f}, {:.2f}); touching: {}",
      tick_, model_->links[model_->actuated[static_cast<size_t>(fastest)]].joint_name, fastest_dq,
      omega, p.x(), p.y(), p.z(), touching.empty() ? "nothing" : touching);
}

void SimWorld::check_fall(StepResult& result) {
  if (fallen_ || config_.robot != RobotKind::kConcrete) return;
  const Eigen::Isometry3d pose = robot_->base_pose();
  const double tilt = std::acos(std::clamp(pose.linear()(2, 2), -1.0, 1.0));
  if (pose.translation().z() < config_.fall_height_m || tilt > config_.fall_tilt_rad) {
    fallen_ = true;
    result.fell = true;
  }
}

void SimWorld::move_movers() {
  const double dt = config_.physics.step_s;
  for (size_t i = 0; i < scene_.movers.size(); ++i) {
    const MovingObstacle& m = scene_.movers[i];
    const double total = waypoints_length_m(m);
    // a person touching the robot stops, as people do, and walks on once the robot has been
    // clear of it for kMoverWaitS (stepping on at once would touch the robot again with every
    // stride: a fresh collision each time). A kinematic body walking on has no limit to its
    // force: it pushed the robot into the wall or chair behind it with impulses of hundreds
    // of N s a step, and the physics ran away (joints past 100 rad/s, the trunk spinning at
    // 80 rad/s).
    const bool touching = std::any_of(touching_.begin(), touching_.end(),
                                      [&](const auto& t) { return t.second == m.name; });
    const int wait_ticks = static_cast<int>(std::lround(kMoverWaitS / dt));
    if (config_.robot == RobotKind::kAbstract) {
      // The abstract box only moves where it touches nothing it cannot step over, so it
      // cannot back out of a person who walked into it; one waiting while touched kept it
      // there for good. Here a person who walks into it stops for kMoverWaitS, then turns
      // round and walks back the way it came. One walking away from it walks on: the box
      // never moves into a person (the move is refused), but a refused move counts as a
      // touch, and such a person turning round walked back through the box.
      if (touching && mover_wait_ticks_[i] == 0 && !mover_turning_[i] && total > 0.0) {
        const Eigen::Vector2d at = along_waypoints(m, total, mover_s_[i]);
        const Eigen::Vector2d ahead =
            along_waypoints(m, total, std::fmod(mover_s_[i] + kHeadingProbeM, 2.0 * total)) - at;
        if (ahead.dot(abstract_xy_yaw_.head<2>() - at) > 0.0) {
          mover_wait_ticks_[i] = wait_ticks;
          mover_turning_[i] = true;
        }
      }
    } else if (touching) {
      mover_wait_ticks_[i] = wait_ticks;
    }
    if (mover_wait_ticks_[i] > 0) {
      --mover_wait_ticks_[i];
      continue;
    }
    if (total <= 0.0) continue;
    if (mover_turning_[i]) {
      mover_turning_[i] = false;
      mover_s_[i] = 2.0 * total - mover_s_[i];  // the same place, walking the other way
    }
    mover_s_[i] = std::fmod(mover_s_[i] + m.speed_mps * dt, 2.0 * total);
    const Eigen::Vector2d p = along_waypoints(m, total, mover_s_[i]);
    physics_->set_mover_pose(static_cast<int>(i), planar_pose(p.x(), p.y(), m.size_m.z() / 2, 0.0));
  }
}

bool SimWorld::relocate_small_objects() {
  const Eigen::Vector2d robot_xy = last_xy_;
  bool moved = false;
  for (size_t i = 0; i < scene_.objects.size(); ++i) {
    SceneObject& o = scene_.objects[i];
    if (!o.movable) continue;
    for (int attempt = 0; attempt < kRelocateTries; ++attempt) {
      const double r = scene_.dynamic.relocate_radius_m * std::sqrt(uniform01(rng_));
      const double a = uniform(rng_, -M_PI, M_PI);
      const Eigen::Vector2d p = robot_xy + r * Eigen::Vector2d(std::cos(a), std::sin(a));
      if ((p - robot_xy).norm() < kRelocateClearanceM || !placement_->free_at(p) ||
          near_a_person(p, footprint_radius_m(o.shape, o.size_m))) {
        continue;
      }
      const double yaw = uniform(rng_, -M_PI, M_PI);
      // nor inside another object: the grid leaves out what can be stepped on
      SceneObject there = o;
      there.position_m.head<2>() = p;
      there.yaw_rad = yaw;
      const std::vector<Contact> touched =
          physics_->overlaps(o.shape, o.size_m, object_pose(there));
      if (std::any_of(touched.begin(), touched.end(), [&](const Contact& c) {
            return c.other == Contact::Other::kObject && c.other_index != static_cast<int>(i);
          })) {
        continue;
      }
      o.position_m.head<2>() = p;
      o.yaw_rad = yaw;
      // a loose one may lie tipped over where it was: it is put down upright, on the floor
      if (physics_->object_is_loose(static_cast<int>(i))) o.position_m.z() = 0.5 * o.size_m.z();
      physics_->set_object_pose(static_cast<int>(i), object_pose(o));
      rays_->set_pose(ray_objects_[i], object_pose(o));
      // the next object and the goal keep off where this one stands now, and no longer off
      // where it stood (until 2026-12-24 the reset's grid decided, episode revision 6)
      *placement_ = OccupancyGrid(scene_);
      moved = true;
      break;
    }
  }
  return moved;
}

bool SimWorld::near_a_person(const Eigen::Vector2d& p, double radius_m) const {
  for (size_t i = 0; i < scene_.movers.size(); ++i) {
    const MovingObstacle& m = scene_.movers[i];
    const Eigen::Vector2d at = physics_->mover_pose(static_cast<int>(i)).translation().head<2>();
    const double apart_m = footprint_radius_m(m.shape, m.size_m) + radius_m;
    if ((p - at).norm() < apart_m + kRelocatePersonClearanceM) return true;
  }
  return false;
}

bool SimWorld::relocate_target() {
  // A place the robot can get to: joined to where the goal was on the reset's grid (free alone,
  // it could be a pocket behind a wall or inside furniture, and the episode a certain
  // timeout), and free where things stand now (off the small objects where they went, as the
  // generator places a goal off them where they stand at reset). The goal of a generated scene
  // is reachable from its start, so every goal after it is too, on the grid the training
  // environment's reward is shaped on. Where a small object stood at reset stays out of bounds
  // for the goal: conservative, as the robot walks over small objects. Until 2026-12-24 being
  // free was decided on the reset's grid too, which did not know where the objects went
  // (episode revision 6). A goal in a blocked cell (a hand-written scene) has no field; it
  // moves to any free place.
  const std::optional<GeodesicField> from_goal =
      grid_->free_at(goal_m_) ? std::optional<GeodesicField>(grid_->geodesic_field(goal_m_))
                              : std::nullopt;
  for (int attempt = 0; attempt < kRelocateTries; ++attempt) {
    const double r = scene_.dynamic.relocate_radius_m * std::sqrt(uniform01(rng_));
    const double a = uniform(rng_, -M_PI, M_PI);
    const Eigen::Vector2d p = goal_m_ + r * Eigen::Vector2d(std::cos(a), std::sin(a));
    if (!placement_->free_at(p)) continue;
    if (from_goal && !std::isfinite(from_goal->distance_m(p))) continue;
    goal_m_ = p;
    return true;
  }
  return false;
}

std::vector<double> SimWorld::joint_q() const {
  std::vector<double> q;
  for (int j = 0; j < joint_count(); ++j) q.push_back(robot_->q(j));
  return q;
}

std::vector<double> SimWorld::joint_dq() const {
  std::vector<double> dq;
  for (int j = 0; j < joint_count(); ++j) dq.push_back(robot_->dq(j));
  return dq;
}

BodyState SimWorld::ground_truth() const {
  BodyState s;
  if (config_.robot == RobotKind::kConcrete) {
    s.world_from_body = robot_->base_pose();
    s.v_world_mps = robot_->base_velocity_world();
    s.omega_body_rad_s = s.world_from_body.linear().transpose() * robot_->base_omega_world();
    for (size_t k = 0; k < feet_links_.size(); ++k) {
      const int link = feet_links_[k];
      s.feet_world_m.push_back(link >= 0 ? Eigen::Vector3d(robot_->link_pose(link).translation())
                                         : Eigen::Vector3d::Zero());
      // until 2026-12-24 taken from the collisions, which leave the floor out: a foot read as
      // down only when it stood on an object
      s.foot_contact.push_back(k < feet_down_.size() && feet_down_[k]);
    }
  } else {
    s.world_from_body = abstract_pose();
    s.v_world_mps =
        Eigen::Vector3d(std::cos(abstract_xy_yaw_.z()), std::sin(abstract_xy_yaw_.z()), 0) *
        command_v_mps_;
    s.omega_body_rad_s = Eigen::Vector3d(0, 0, command_yaw_rate_);
  }
  return s;
}

ImuReading SimWorld::imu() const {
  const BodyState s = ground_truth();
  ImuReading r;
  const Eigen::Matrix3d body_from_world = s.world_from_body.linear().transpose();
  const Eigen::Vector3d gravity(0, 0, -config_.physics.gravity_mps2);
  r.accel_body_mps2 = body_from_world * (accel_world_ - gravity);
  r.gyro_body_rad_s = s.omega_body_rad_s;
  r.orientation = Eigen::Quaterniond(s.world_from_body.linear()).normalized();
  return r;
}

Eigen::Isometry3d SimWorld::camera_pose(const CameraMount& mount) const {
  const Eigen::Isometry3d body = ground_truth().world_from_body;
  Eigen::Isometry3d mount_pose = Eigen::Isometry3d::Identity();
  mount_pose.translation() = mount.position_body_m;
  mount_pose.linear() =
      Eigen::AngleAxisd(mount.pitch_down_deg * M_PI / 180.0, Eigen::Vector3d::UnitY())
          .toRotationMatrix();
  return body * mount_pose;
}

void SimWorld::build_ray_scene() {
  rays_ = std::make_unique<RayScene>();
  ray_links_.clear();
  ray_objects_.clear();
  ray_movers_.clear();
  rays_->add_floor(0.0, config_.floor_albedo);
  for (const SceneObject& o : scene_.objects) {
    const int id = rays_->add_primitive(o.shape, o.size_m, o.albedo);
    rays_->set_pose(id, object_pose(o));
    ray_objects_.push_back(id);
  }
  for (const MovingObstacle& m : scene_.movers)
    ray_movers_.push_back(rays_->add_primitive(m.shape, m.size_m, m.albedo));
  if (config_.robot == RobotKind::kConcrete) {
    for (size_t link = 0; link < model_->links.size(); ++link) {
      for (const CollisionShape& c : model_->links[link].collisions) {
        const int id = rays_->add_primitive(c.shape, c.size_m, config_.robot_albedo);
        ray_links_.push_back({id, static_cast<int>(link), c.link_from_shape});
      }
    }
  }
  update_ray_poses();
}

void SimWorld::update_ray_poses() {
  for (const RayLink& r : ray_links_)
    rays_->set_pose(r.ray_id, robot_->link_pose(r.link) * r.link_from_shape);
  for (size_t i = 0; i < ray_movers_.size(); ++i) {
    rays_->set_pose(ray_movers_[i], physics_->mover_pose(static_cast<int>(i)));
  }
  for (const int i : loose_objects_)
    rays_->set_pose(ray_objects_[static_cast<size_t>(i)], physics_->object_pose(i));
  rays_->commit();
}

void SimWorld::render_front(float* depth_m) {
  update_ray_poses();
  const CameraIntrinsics& in = config_.front.intrinsics;
  render_depth(*rays_, camera_pose(config_.front), in, depth_m);
  if (config_.front.noise_sigma > 0.0) {
    add_gaussian_noise(depth_m, in.width * in.height, config_.front.noise_sigma, in.min_range_m,
                       in.max_range_m, rng_);
  }
}

void SimWorld::render_foothold(uint8_t* pixels) {
  update_ray_poses();
  const CameraIntrinsics& in = config_.foothold.intrinsics;
  render_gray(*rays_, camera_pose(config_.foothold), in, pixels);
  if (config_.foothold.noise_sigma > 0.0) {
    add_gaussian_noise(pixels, in.width * in.height, config_.foothold.noise_sigma, rng_);
  }
}

}  // namespace quadnav::sim

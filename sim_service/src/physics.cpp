#include "quadnav/sim/physics.hpp"

#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>
#include <btBulletDynamicsCommon.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace quadnav::sim {
namespace {

// what a collision object is, in its user index
enum ObjectKind : int { kKindFloor = 0, kKindObject = 1, kKindMover = 2, kKindRobot = 3 };

// links without an inertial (pure frames) still need some mass in Featherstone
constexpr double kFrameMassKg = 1e-4;
constexpr double kFrameInertiaKgm2 = 1e-8;
// joint friction as a smooth sign: full friction above this speed
constexpr double kFrictionSpeedRadS = 0.01;
// a link frame named like this is a foot (its contact with the floor is not a collision)
constexpr const char* kFootSuffix = "_foot";

btVector3 bt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }
Eigen::Vector3d eig(const btVector3& v) { return Eigen::Vector3d(v.x(), v.y(), v.z()); }
btQuaternion bt(const Eigen::Quaterniond& q) { return btQuaternion(q.x(), q.y(), q.z(), q.w()); }
Eigen::Quaterniond eig(const btQuaternion& q) {
  return Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z());
}

btTransform bt(const Eigen::Isometry3d& t) {
  return btTransform(bt(Eigen::Quaterniond(t.linear()).normalized()),
                     bt(Eigen::Vector3d(t.translation())));
}
Eigen::Isometry3d eig(const btTransform& t) {
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = eig(t.getRotation()).normalized().toRotationMatrix();
  out.translation() = eig(t.getOrigin());
  return out;
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// the COM frame of a link: at the inertial origin, along the principal axes
struct MassFrame {
  Eigen::Isometry3d link_from_com = Eigen::Isometry3d::Identity();
  double mass = kFrameMassKg;
  Eigen::Vector3d principal = Eigen::Vector3d::Constant(kFrameInertiaKgm2);
};

MassFrame mass_frame(const LinkSpec& link, double armature, const Eigen::Vector3d& axis_link) {
  MassFrame f;
  if (link.mass_kg <= 0.0) return f;
  f.mass = link.mass_kg;
  // inertia about the COM expressed in the link frame, plus the rotor about the joint axis
  const Eigen::Matrix3d r = link.link_from_inertial.linear();
  Eigen::Matrix3d inertia = r * link.inertia_kgm2 * r.transpose();
  inertia += armature * axis_link * axis_link.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig_solver(inertia);
  Eigen::Matrix3d axes = eig_solver.eigenvectors();
  if (axes.determinant() < 0) axes.col(2) = -axes.col(2);
  f.principal = eig_solver.eigenvalues();
  f.link_from_com.linear() = axes;
  f.link_from_com.translation() = link.link_from_inertial.translation();
  return f;
}

double armature_for(const std::vector<double>& pattern, size_t joint) {
  if (pattern.empty()) return 0.0;
  return pattern[joint % pattern.size()];
}

}  // namespace

void JointTargets::resize(size_t n) {
  tau_ff_nm.assign(n, 0.0);
  q_des_rad.assign(n, 0.0);
  dq_des_rad_s.assign(n, 0.0);
  kp.assign(n, 0.0);
  kd.assign(n, 0.0);
}

std::unique_ptr<btCollisionShape> make_shape(Shape shape, const Eigen::Vector3d& size_m) {
  switch (shape) {
    case Shape::kBox:
      return std::make_unique<btBoxShape>(bt(size_m * 0.5));
    case Shape::kCylinder:
      return std::make_unique<btCylinderShapeZ>(
          btVector3(size_m.x() * 0.5, size_m.y() * 0.5, size_m.z() * 0.5));
    case Shape::kSphere:
      return std::make_unique<btSphereShape>(size_m.x() * 0.5);
  }
  throw std::invalid_argument("unknown shape");
}

// ---------------------------------------------------------------------------------------------
// Robot

Robot::Robot(btMultiBodyDynamicsWorld* world, const RobotModel& model, const PhysicsConfig& config,
             const Eigen::Isometry3d& world_from_base, const std::vector<double>& q0)
    : world_(world), model_(model) {
  const int n_links = static_cast<int>(model_.links.size()) - 1;
  std::vector<double> armature(model_.links.size(), 0.0);
  for (size_t j = 0; j < model_.actuated.size(); ++j) {
    armature[model_.actuated[j]] = armature_for(config.joint_armature_kgm2, j);
  }
  std::vector<MassFrame> frames;
  for (size_t i = 0; i < model_.links.size(); ++i) {
    frames.push_back(mass_frame(model_.links[i], armature[i], model_.links[i].axis));
    link_from_com_.push_back(frames.back().link_from_com);
  }

  body_ = new btMultiBody(n_links, frames[0].mass, bt(frames[0].principal), false, false);
  for (int i = 1; i <= n_links; ++i) {
    const LinkSpec& link = model_.links[i];
    const int parent = link.parent;
    const Eigen::Isometry3d& parent_from_pcom = frames[parent].link_from_com;
    const Eigen::Isometry3d& link_from_com = frames[i].link_from_com;
    // at q = 0 the link frame is the joint frame
    const Eigen::Matrix3d com_from_pcom = link_from_com.linear().transpose() *
                                          link.parent_from_joint.linear().transpose() *
                                          parent_from_pcom.linear();
    const Eigen::Quaterniond rot_parent_to_this(com_from_pcom);
    const Eigen::Vector3d parent_com_to_pivot =
        parent_from_pcom.linear().transpose() *
        (link.parent_from_joint.translation() - parent_from_pcom.translation());
    const Eigen::Vector3d pivot_to_com =
        link_from_com.linear().transpose() * link_from_com.translation();
    if (link.joint_type == JointType::kRevolute) {
      const Eigen::Vector3d axis_com = link_from_com.linear().transpose() * link.axis;
      body_->setupRevolute(i - 1, frames[i].mass, bt(frames[i].principal), parent - 1,
                           bt(rot_parent_to_this.normalized()), bt(axis_com),
                           bt(parent_com_to_pivot), bt(pivot_to_com), true);
    } else {
      body_->setupFixed(i - 1, frames[i].mass, bt(frames[i].principal), parent - 1,
                        bt(rot_parent_to_this.normalized()), bt(parent_com_to_pivot),
                        bt(pivot_to_com), true);
    }
  }
  body_->finalizeMultiDof();
  body_->setHasSelfCollision(false);
  body_->setLinearDamping(0.0);
  body_->setAngularDamping(0.0);
  body_->setUseGyroTerm(true);
  body_->setCanSleep(false);
  world_->addMultiBody(body_);

  for (size_t i = 0; i < model_.links.size(); ++i) {
    const LinkSpec& link = model_.links[i];
    if (link.collisions.empty()) continue;
    auto compound = std::make_unique<btCompoundShape>();
    for (const CollisionShape& c : link.collisions) {
      shapes_.push_back(make_shape(c.shape, c.size_m));
      compound->addChildShape(bt(frames[i].link_from_com.inverse() * c.link_from_shape),
                              shapes_.back().get());
    }
    auto* collider = new btMultiBodyLinkCollider(body_, static_cast<int>(i) - 1);
    collider->setCollisionShape(compound.get());
    shapes_.push_back(std::move(compound));
    collider->setFriction(ends_with(link.name, kFootSuffix) ? config.foot_friction
                                                            : config.link_friction);
    collider->setRestitution(0.0);
    collider->setUserIndex(kKindRobot);
    collider->setUserIndex2(static_cast<int>(i));
    world_->addCollisionObject(collider, btBroadphaseProxy::DefaultFilter,
                               btBroadphaseProxy::AllFilter);
    if (i == 0)
      body_->setBaseCollider(collider);
    else
      body_->getLink(static_cast<int>(i) - 1).m_collider = collider;
    colliders_.push_back(collider);
  }
  for (int j = 0; j < joint_count(); ++j) {
    const LinkSpec& link = model_.links[model_.actuated[j]];
    if (std::isfinite(link.lower_rad) && std::isfinite(link.upper_rad)) {
      auto* limit = new btMultiBodyJointLimitConstraint(body_, model_.actuated[j] - 1,
                                                        link.lower_rad, link.upper_rad);
      world_->addMultiBodyConstraint(limit);
      constraints_.push_back(limit);
    }
  }
  reset_state(world_from_base, q0);
}

Robot::~Robot() {
  for (void* c : constraints_) {
    auto* limit = static_cast<btMultiBodyJointLimitConstraint*>(c);
    world_->removeMultiBodyConstraint(limit);
    delete limit;
  }
  for (btCollisionObject* c : colliders_) {
    world_->removeCollisionObject(c);
    delete c;
  }
  world_->removeMultiBody(body_);
  delete body_;
}

void Robot::reset_state(const Eigen::Isometry3d& world_from_base, const std::vector<double>& q) {
  const Eigen::Isometry3d world_from_com = world_from_base * link_from_com_[0];
  body_->setBasePos(bt(Eigen::Vector3d(world_from_com.translation())));
  // Bullet keeps the base rotation as world-to-base
  body_->setWorldToBaseRot(bt(Eigen::Quaterniond(world_from_com.linear()).inverse().normalized()));
  body_->setBaseVel(btVector3(0, 0, 0));
  body_->setBaseOmega(btVector3(0, 0, 0));
  for (int i = 0; i < body_->getNumLinks(); ++i) {
    body_->setJointPos(i, 0.0);
    body_->setJointVel(i, 0.0);
  }
  for (int j = 0; j < joint_count() && j < static_cast<int>(q.size()); ++j) {
    body_->setJointPos(model_.actuated[j] - 1, q[j]);
  }
  body_->clearForcesAndTorques();
  refresh_kinematics();
}

void Robot::refresh_kinematics() {
  btAlignedObjectArray<btQuaternion> scratch_q;
  btAlignedObjectArray<btVector3> scratch_m;
  body_->forwardKinematics(scratch_q, scratch_m);
  body_->updateCollisionObjectWorldTransforms(scratch_q, scratch_m);
}

double Robot::q(int joint) const { return body_->getJointPos(model_.actuated[joint] - 1); }
double Robot::dq(int joint) const { return body_->getJointVel(model_.actuated[joint] - 1); }

void Robot::apply(const JointTargets& t, std::vector<double>* applied) {
  const int n = joint_count();
  if (applied != nullptr) applied->assign(n, 0.0);
  for (int j = 0; j < n; ++j) {
    const LinkSpec& link = model_.links[model_.actuated[j]];
    const double qj = q(j);
    const double dqj = dq(j);
    double tau =
        t.tau_ff_nm[j] + t.kp[j] * (t.q_des_rad[j] - qj) + t.kd[j] * (t.dq_des_rad_s[j] - dqj);
    if (!std::isfinite(tau)) tau = 0.0;
    tau = std::clamp(tau, -link.effort_nm, link.effort_nm);
    if (applied != nullptr) (*applied)[j] = tau;
    const double passive =
        -link.damping_nm_s_rad * dqj - link.friction_nm * std::tanh(dqj / kFrictionSpeedRadS);
    body_->addJointTorque(model_.actuated[j] - 1, tau + passive);
  }
}

Eigen::Isometry3d Robot::link_pose(int link) const {
  Eigen::Isometry3d world_from_com;
  if (link == 0) {
    world_from_com = Eigen::Isometry3d::Identity();
    world_from_com.linear() =
        eig(body_->getWorldToBaseRot()).inverse().normalized().toRotationMatrix();
    world_from_com.translation() = eig(body_->getBasePos());
  } else {
    world_from_com = eig(body_->getLink(link - 1).m_cachedWorldTransform);
  }
  return world_from_com * link_from_com_[link].inverse();
}

Eigen::Vector3d Robot::base_velocity_world() const { return eig(body_->getBaseVel()); }
Eigen::Vector3d Robot::base_omega_world() const { return eig(body_->getBaseOmega()); }

// ---------------------------------------------------------------------------------------------
// PhysicsWorld

struct PhysicsWorld::Impl {
  btDefaultCollisionConfiguration collision_config;
  btCollisionDispatcher dispatcher{&collision_config};
  btDbvtBroadphase broadphase;
  btMultiBodyConstraintSolver solver;
};

PhysicsWorld::PhysicsWorld(const PhysicsConfig& config)
    : config_(config), impl_(std::make_unique<Impl>()) {
  world_ = std::make_unique<btMultiBodyDynamicsWorld>(&impl_->dispatcher, &impl_->broadphase,
                                                      &impl_->solver, &impl_->collision_config);
  world_->setGravity(btVector3(0, 0, -config_.gravity_mps2));
  world_->getSolverInfo().m_numIterations = config_.solver_iterations;
  world_->getDispatchInfo().m_deterministicOverlappingPairs = true;
}

PhysicsWorld::~PhysicsWorld() {
  robot_.reset();
  for (auto& obj : objects_) world_->removeCollisionObject(obj.get());
}

void PhysicsWorld::add_floor() {
  shapes_.push_back(std::make_unique<btStaticPlaneShape>(btVector3(0, 0, 1), 0.0));
  auto floor = std::make_unique<btCollisionObject>();
  floor->setCollisionShape(shapes_.back().get());
  floor->setFriction(config_.floor_friction);
  floor->setRestitution(0.0);
  floor->setUserIndex(kKindFloor);
  floor->setUserIndex2(-1);
  world_->addCollisionObject(floor.get(), btBroadphaseProxy::StaticFilter,
                             btBroadphaseProxy::AllFilter ^ btBroadphaseProxy::StaticFilter);
  objects_.push_back(std::move(floor));
}

int PhysicsWorld::add_object(const SceneObject& object) {
  if (!(object.mass_kg >= 0.0) || !std::isfinite(object.mass_kg)) {
    throw std::invalid_argument("scene object '" + object.name + "': mass_kg must be >= 0");
  }
  shapes_.push_back(make_shape(object.shape, object.size_m));
  btCollisionShape* shape = shapes_.back().get();
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = Eigen::AngleAxisd(object.yaw_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  pose.translation() = object.position_m;
  const int index = static_cast<int>(scene_objects_.size());
  std::unique_ptr<btCollisionObject> obj;
  if (object.mass_kg > 0.0) {
    // a loose object: a rigid body about its centre (the primitives are uniform), never put to
    // sleep (Bullet's deactivation would freeze a slow slide where it stands), and out of the
    // people's way: a kinematic body has no limit to its force and would fling it
    btVector3 inertia(0, 0, 0);
    shape->calculateLocalInertia(object.mass_kg, inertia);
    btRigidBody::btRigidBodyConstructionInfo info(object.mass_kg, nullptr, shape, inertia);
    info.m_startWorldTransform = bt(pose);
    info.m_friction = config_.link_friction;
    info.m_restitution = 0.0;
    auto body = std::make_unique<btRigidBody>(info);
    body->setActivationState(DISABLE_DEACTIVATION);
    body->setUserIndex(kKindObject);
    body->setUserIndex2(index);
    world_->addRigidBody(body.get(), btBroadphaseProxy::DefaultFilter,
                         btBroadphaseProxy::AllFilter ^ btBroadphaseProxy::KinematicFilter);
    obj = std::move(body);
  } else {
    obj = std::make_unique<btCollisionObject>();
    obj->setCollisionShape(shape);
    obj->setWorldTransform(bt(pose));
    obj->setFriction(config_.link_friction);
    obj->setUserIndex(kKindObject);
    obj->setUserIndex2(index);
    world_->addCollisionObject(obj.get(), btBroadphaseProxy::StaticFilter,
                               btBroadphaseProxy::AllFilter ^ btBroadphaseProxy::StaticFilter);
  }
  scene_objects_.push_back(obj.get());
  objects_.push_back(std::move(obj));
  return index;
}

bool PhysicsWorld::object_is_loose(int object) const {
  return btRigidBody::upcast(scene_objects_.at(object)) != nullptr;
}

Eigen::Isometry3d PhysicsWorld::object_pose(int object) const {
  return eig(scene_objects_.at(object)->getWorldTransform());
}

int PhysicsWorld::add_mover(Shape shape, const Eigen::Vector3d& size_m,
                            const Eigen::Isometry3d& pose) {
  shapes_.push_back(make_shape(shape, size_m));
  auto obj = std::make_unique<btCollisionObject>();
  obj->setCollisionShape(shapes_.back().get());
  obj->setWorldTransform(bt(pose));
  obj->setCollisionFlags(obj->getCollisionFlags() | btCollisionObject::CF_KINEMATIC_OBJECT);
  obj->setActivationState(DISABLE_DEACTIVATION);
  obj->setUserIndex(kKindMover);
  const int index = static_cast<int>(movers_.size());
  obj->setUserIndex2(index);
  world_->addCollisionObject(obj.get(), btBroadphaseProxy::KinematicFilter,
                             btBroadphaseProxy::AllFilter ^ btBroadphaseProxy::StaticFilter);
  movers_.push_back(obj.get());
  objects_.push_back(std::move(obj));
  return index;
}

void PhysicsWorld::set_mover_pose(int mover, const Eigen::Isometry3d& pose) {
  movers_.at(mover)->setWorldTransform(bt(pose));
}

Eigen::Isometry3d PhysicsWorld::mover_pose(int mover) const {
  return eig(movers_.at(mover)->getWorldTransform());
}

void PhysicsWorld::set_object_pose(int object, const Eigen::Isometry3d& pose) {
  btCollisionObject* obj = scene_objects_.at(object);
  if (btRigidBody* body = btRigidBody::upcast(obj)) {
    // put down at rest where it is set, as a fixed object is
    body->setCenterOfMassTransform(bt(pose));
    body->setLinearVelocity(btVector3(0, 0, 0));
    body->setAngularVelocity(btVector3(0, 0, 0));
    body->clearForces();
  } else {
    obj->setWorldTransform(bt(pose));
  }
  world_->updateSingleAabb(obj);
}

Robot& PhysicsWorld::add_robot(const RobotModel& model, const Eigen::Isometry3d& world_from_base,
                               const std::vector<double>& q0) {
  if (robot_) throw std::logic_error("the world already has a robot");
  robot_ = std::make_unique<Robot>(world_.get(), model, config_, world_from_base, q0);
  return *robot_;
}

void PhysicsWorld::step() {
  world_->stepSimulation(config_.step_s, 0, config_.step_s);
  if (robot_) {
    robot_->body()->clearForcesAndTorques();
    robot_->refresh_kinematics();
  }
  time_s_ += config_.step_s;
}

namespace {

struct OverlapCallback final : btCollisionWorld::ContactResultCallback {
  std::vector<Contact>* out;
  explicit OverlapCallback(std::vector<Contact>* o) : out(o) {}
  btScalar addSingleResult(btManifoldPoint& pt, const btCollisionObjectWrapper* a, int, int,
                           const btCollisionObjectWrapper* b, int, int) override {
    const btCollisionObject* other = b->getCollisionObject();
    const bool a_is_probe = a->getCollisionObject()->getUserIndex() < 0;
    if (!a_is_probe) other = a->getCollisionObject();
    const int kind = other->getUserIndex();
    if (kind != kKindObject && kind != kKindMover) return 0;
    if (pt.getDistance() > 0) return 0;
    Contact c;
    c.other = kind == kKindObject ? Contact::Other::kObject : Contact::Other::kMover;
    c.other_index = other->getUserIndex2();
    c.point_world_m = eig(pt.getPositionWorldOnB());
    out->push_back(c);
    return 0;
  }
};

}  // namespace

std::vector<Contact> PhysicsWorld::overlaps(Shape shape, const Eigen::Vector3d& size_m,
                                            const Eigen::Isometry3d& pose) const {
  std::unique_ptr<btCollisionShape> probe_shape = make_shape(shape, size_m);
  btCollisionObject probe;
  probe.setCollisionShape(probe_shape.get());
  probe.setWorldTransform(bt(pose));
  probe.setUserIndex(-1);
  std::vector<Contact> out;
  OverlapCallback callback(&out);
  world_->contactTest(&probe, callback);
  return out;
}

std::vector<Contact> PhysicsWorld::contacts(double slop_m) const {
  std::vector<Contact> out;
  btCollisionDispatcher* dispatcher = &impl_->dispatcher;
  const int manifolds = dispatcher->getNumManifolds();
  for (int m = 0; m < manifolds; ++m) {
    const btPersistentManifold* manifold = dispatcher->getManifoldByIndexInternal(m);
    const btCollisionObject* a = manifold->getBody0();
    const btCollisionObject* b = manifold->getBody1();
    if (b->getUserIndex() == kKindRobot && a->getUserIndex() != kKindRobot) std::swap(a, b);
    for (int p = 0; p < manifold->getNumContacts(); ++p) {
      const btManifoldPoint& pt = manifold->getContactPoint(p);
      if (pt.getDistance() > slop_m) continue;
      Contact c;
      const bool swapped = a != manifold->getBody0();
      c.robot_link = a->getUserIndex() == kKindRobot ? a->getUserIndex2() : -1;
      switch (b->getUserIndex()) {
        case kKindFloor:
          c.other = Contact::Other::kFloor;
          break;
        case kKindObject:
          c.other = Contact::Other::kObject;
          break;
        case kKindMover:
          c.other = Contact::Other::kMover;
          break;
        default:
          c.other = Contact::Other::kRobot;
          break;
      }
      c.other_index = b->getUserIndex2();
      c.point_world_m = eig(swapped ? pt.getPositionWorldOnB() : pt.getPositionWorldOnA());
      c.impulse_ns = pt.getAppliedImpulse();
      out.push_back(c);
    }
  }
  return out;
}

}  // namespace quadnav::sim

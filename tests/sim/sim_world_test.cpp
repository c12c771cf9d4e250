// SimWorld: cameras through the whole world, lockstep determinism, collisions, falls, the
// abstract box, dynamic mode.

#include "quadnav/sim/sim_world.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

namespace quadnav::sim {
namespace {

const std::string kCheetah = std::string(QUADNAV_ROBOTS_DIR) + "/mini_cheetah.urdf";

Scene empty_room() {
  Scene s;
  s.seed = 1;
  s.bounds_min_m = Eigen::Vector2d(-5, -5);
  s.bounds_max_m = Eigen::Vector2d(5, 5);
  s.start_m = Eigen::Vector3d(0, 0, 0);
  s.goal_m = Eigen::Vector2d(4, 0);
  return s;
}

SceneObject box(const std::string& name, const Eigen::Vector3d& size,
                const Eigen::Vector3d& centre) {
  SceneObject o;
  o.name = name;
  o.group = name;
  o.kind = "cabinet";
  o.shape = Shape::kBox;
  o.size_m = size;
  o.position_m = centre;
  o.albedo = 0.8f;
  return o;
}

SimConfig concrete_config() {
  SimConfig c;
  for (int leg = 0; leg < 4; ++leg) c.initial_q_rad.insert(c.initial_q_rad.end(), {0.0, 0.8, -1.6});
  return c;
}

JointTargets stand(double kp, double kd, double wobble_rad = 0.0) {
  JointTargets t;
  t.resize(12);
  for (int leg = 0; leg < 4; ++leg) {
    t.q_des_rad[3 * leg + 1] = 0.8 + wobble_rad;
    t.q_des_rad[3 * leg + 2] = -1.6 - 2 * wobble_rad;
  }
  t.kp.assign(12, kp);
  t.kd.assign(12, kd);
  return t;
}

TEST(SimWorld, FrontCameraSeesABoxAtItsDistance) {
  SimConfig cfg;
  cfg.robot = RobotKind::kAbstract;
  SimWorld world(cfg, std::nullopt);
  Scene scene = empty_room();
  scene.objects.push_back(box("cabinet_0", {0.4, 2.0, 1.0}, {2.5, 0.0, 0.5}));
  world.reset(scene, 3);
  std::vector<float> depth(128 * 128);
  world.render_front(depth.data());
  // camera 0.23 m ahead of the box centre line; the cabinet's face at x = 2.3
  const float centre = depth[64 * 128 + 64];
  EXPECT_NEAR(centre, 2.3 - 0.23, 0.02);
  // the top rows look over the 1 m cabinet (camera at 0.32 m, 30 deg up): max range
  EXPECT_FLOAT_EQ(depth[0 * 128 + 64], 5.0f);
  for (float d : depth) {
    EXPECT_GE(d, 0.5f);
    EXPECT_LE(d, 5.0f);
  }
}

TEST(SimWorld, FootholdCameraSeesTheFrontFeet) {
  SimWorld world(concrete_config(), load_urdf(kCheetah));
  world.reset(empty_room(), 1);
  for (int k = 0; k < 200; ++k) {
    world.set_joint_targets(stand(40, 1));
    world.step();
  }
  std::vector<uint8_t> gray(64 * 64);
  world.render_foothold(gray.data());
  // the floor (albedo 0.35) and the dark legs (0.12) both appear: two clearly different levels
  int dark = 0, floor = 0;
  for (uint8_t g : gray) {
    if (g < 45) ++dark;
    if (g > 60) ++floor;
  }
  EXPECT_GT(dark, 20) << "no leg in view";
  EXPECT_GT(floor, 1000) << "no floor in view";
}

TEST(SimWorld, LockstepRunsWithTheSameSeedAreBitIdentical) {
  Scene scene = empty_room();
  scene.objects.push_back(box("brick", {0.05, 0.075, 0.05}, {0.25, -0.12, 0.025}));
  const auto run = [&] {
    SimWorld world(concrete_config(), load_urdf(kCheetah));
    world.reset(scene, 42);
    std::vector<double> trace;
    for (int k = 0; k < 2500; ++k) {  // 5 s
      world.set_joint_targets(stand(40, 1, 0.2 * std::sin(k * 0.01)));
      world.step();
      const BodyState s = world.ground_truth();
      for (int i = 0; i < 3; ++i) trace.push_back(s.world_from_body.translation()[i]);
      for (double q : world.joint_q()) trace.push_back(q);
    }
    return trace;
  };
  const std::vector<double> a = run();
  const std::vector<double> b = run();
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(double)), 0);
}

TEST(SimWorld, AbstractBoxIsBlockedByAWallAndCountsTheCollision) {
  SimConfig cfg;
  cfg.robot = RobotKind::kAbstract;
  SimWorld world(cfg, std::nullopt);
  Scene scene = empty_room();
  scene.objects.push_back(box("wall_0", {0.1, 4.0, 1.0}, {1.0, 0.0, 0.5}));
  world.reset(scene, 1);
  world.set_com_command(0.3, 0.0);
  int collision_steps = 0, started = 0;
  for (int k = 0; k < 2500; ++k) {  // 5 s at 0.3 m/s would be 1.5 m
    const StepResult r = world.step();
    collision_steps += r.collisions.empty() ? 0 : 1;
    for (const auto& c : r.collisions) started += c.started ? 1 : 0;
  }
  const double x = world.ground_truth().world_from_body.translation().x();
  EXPECT_LT(x, 1.0 - 0.05 - 0.2425 + 0.01) << "the box went through the wall";
  EXPECT_GT(x, 0.6);
  EXPECT_GT(collision_steps, 100);
  EXPECT_EQ(started, 1);
}

TEST(SimWorld, AFootOnAnObjectIsACollisionAndOnTheFloorIsNot) {
  SimWorld world(concrete_config(), load_urdf(kCheetah));
  Scene scene = empty_room();
  world.reset(scene, 1);
  for (int k = 0; k < 500; ++k) {
    world.set_joint_targets(stand(40, 1));
    EXPECT_TRUE(world.step().collisions.empty()) << "standing on the floor is not a collision";
  }
  // but the feet are down, as ground truth says
  const std::vector<bool> down = world.ground_truth().foot_contact;
  ASSERT_EQ(down.size(), 4u);
  for (size_t leg = 0; leg < 4; ++leg) EXPECT_TRUE(down[leg]) << "foot " << leg;
  const Eigen::Vector3d foot = world.ground_truth().feet_world_m[0];
  scene.objects.push_back(box("ycb_foam_brick", {0.075, 0.05, 0.05}, {foot.x(), foot.y(), 0.025}));
  world.reset(scene, 1);  // the FR foot now comes down on the brick
  bool hit = false;
  for (int k = 0; k < 500 && !hit; ++k) {
    world.set_joint_targets(stand(40, 1));
    for (const auto& c : world.step().collisions) hit |= c.other == "ycb_foam_brick";
  }
  EXPECT_TRUE(hit);
}

// the FR foot comes down on the edge of a lying brick: fixed, it stays; loose, it is pushed
// or tipped, and the scene and the cameras follow it
TEST(SimWorld, AFootOnTheEdgeOfALooseObjectMovesItAndTheSceneFollows) {
  SimWorld world(concrete_config(), load_urdf(kCheetah));
  Scene scene = empty_room();
  world.reset(scene, 1);
  for (int k = 0; k < 500; ++k) {
    world.set_joint_targets(stand(40, 1));
    world.step();
  }
  const Eigen::Vector3d foot = world.ground_truth().feet_world_m[0];
  SceneObject brick =
      box("ycb_foam_brick", {0.075, 0.05, 0.05}, {foot.x() + 0.03, foot.y(), 0.025});
  brick.kind = "ycb_foam_brick";
  brick.movable = true;
  const auto moved_m = [&](double mass_kg) {
    Scene with = scene;
    with.objects.push_back(brick);
    with.objects.back().mass_kg = mass_kg;
    world.reset(with, 1);
    for (int k = 0; k < 500; ++k) {
      world.set_joint_targets(stand(40, 1));
      world.step();
    }
    const SceneObject& now = world.scene().objects.back();
    return (now.position_m - brick.position_m).norm() + std::abs(now.yaw_rad);
  };
  EXPECT_EQ(moved_m(0.0), 0.0);
  EXPECT_GT(moved_m(0.028), 0.01) << "a 28 g brick under a 9 kg robot's foot";
}

TEST(SimWorld, TheCamerasSeeALooseObjectWhereItWent) {
  SimConfig cfg;
  cfg.robot = RobotKind::kAbstract;
  SimWorld world(cfg, std::nullopt);
  Scene scene = empty_room();
  // a loose panel held up in front of the camera's centre ray at first, then fallen below it
  SceneObject panel = box("panel", {0.4, 2.0, 0.2}, {2.5, 0.0, 0.32});
  panel.mass_kg = 2.0;
  scene.objects.push_back(panel);
  world.reset(scene, 3);
  std::vector<float> depth(128 * 128);
  world.render_front(depth.data());
  EXPECT_NEAR(depth[64 * 128 + 64], 2.3 - 0.23, 0.02);
  world.set_com_command(0.0, 0.0);
  for (int k = 0; k < 500; ++k) world.step();
  EXPECT_NEAR(world.scene().objects[0].position_m.z(), 0.1, 0.002);
  world.render_front(depth.data());
  EXPECT_GT(depth[64 * 128 + 64], 2.5f) << "the centre ray passes over the panel on the floor";
}

TEST(SimWorld, RunsWithALooseObjectAreBitIdentical) {
  const auto run = [] {
    SimWorld world(concrete_config(), load_urdf(kCheetah));
    Scene scene = empty_room();
    SceneObject brick = box("ycb_foam_brick", {0.075, 0.05, 0.05}, {0.22, -0.1, 0.025});
    brick.mass_kg = 0.028;
    scene.objects.push_back(brick);
    world.reset(scene, 3);
    for (int k = 0; k < 800; ++k) {
      world.set_joint_targets(stand(40, 1, 0.2 * std::sin(0.02 * k)));
      world.step();
    }
    const SceneObject& o = world.scene().objects.back();
    return std::vector<double>{o.position_m.x(), o.position_m.y(), o.position_m.z(), o.yaw_rad,
                               world.ground_truth().world_from_body.translation().x()};
  };
  EXPECT_EQ(run(), run());
}

TEST(SimWorld, ALimpRobotFallsAndIsDetected) {
  SimWorld world(concrete_config(), load_urdf(kCheetah));
  world.reset(empty_room(), 1);
  bool fell = false;
  for (int k = 0; k < 1500 && !fell; ++k) {
    world.set_joint_targets(stand(0, 0));
    fell = world.step().fell;
  }
  EXPECT_TRUE(fell);
  EXPECT_TRUE(world.fallen());
}

// A person walks across the robot's side while a wall stands at its other side. A kinematic
// person walking on would press the robot into the wall without limit (hundreds of N s a step;
// the physics ran away, joints past 100 rad/s); one that stops while touching the robot leaves
// it standing where it stood.
TEST(SimWorld, APersonTouchingTheRobotStopsInsteadOfCrushingItIntoAWall) {
  SimWorld world(concrete_config(), load_urdf(kCheetah));
  Scene scene = empty_room();
  scene.dynamic.enabled = true;
  scene.dynamic.relocate_objects = false;
  scene.objects.push_back(box("wall_0", {3.0, 0.1, 1.0}, {0.0, -0.28, 0.5}));
  MovingObstacle person;
  person.name = "person_0";
  person.waypoints_m = {Eigen::Vector2d(0, 1.5), Eigen::Vector2d(0, -1.5)};
  person.speed_mps = 0.3;
  scene.movers.push_back(person);
  world.reset(scene, 1);
  for (int k = 0; k < 250; ++k) {  // settle onto the feet
    world.set_joint_targets(stand(40, 1));
    world.step();
  }
  const Eigen::Vector3d before = world.ground_truth().world_from_body.translation();
  bool touched = false;
  std::string runaway;
  for (int k = 0; k < 4000; ++k) {  // 8 s: the person arrives after about 4 s
    world.set_joint_targets(stand(40, 1));
    const StepResult r = world.step();
    for (const auto& c : r.collisions) touched |= c.other == "person_0";
    if (!r.runaway.empty()) runaway = r.runaway;
  }
  EXPECT_TRUE(touched) << "the person never reached the robot";
  EXPECT_EQ(runaway, "");
  const Eigen::Vector3d after = world.ground_truth().world_from_body.translation();
  EXPECT_LT((after - before).head<2>().norm(), 0.05)
      << "pushed from " << before.transpose() << " to " << after.transpose();
  EXPECT_FALSE(world.fallen());
}

// The abstract box moves only where it touches nothing it cannot step over: a person who walked
// into it and waited there while touched (as people wait for the concrete robot) kept it stuck
// for good. A person turns round instead, once it has stood for a second.
TEST(SimWorld, APersonWhoWalksIntoTheAbstractBoxTurnsRoundAndLetsItGo) {
  SimConfig cfg;
  cfg.robot = RobotKind::kAbstract;
  SimWorld world(cfg, std::nullopt);
  Scene scene = empty_room();
  scene.dynamic.enabled = true;
  scene.dynamic.relocate_objects = false;
  MovingObstacle person;
  person.name = "person_0";
  person.waypoints_m = {Eigen::Vector2d(1.5, 0), Eigen::Vector2d(-1.5, 0)};
  person.speed_mps = 0.3;
  scene.movers.push_back(person);
  world.reset(scene, 1);
  int contacts = 0;
  const auto run = [&](int steps) {
    for (int k = 0; k < steps; ++k) {
      for (const Collision& c : world.step().collisions) contacts += c.started ? 1 : 0;
    }
  };
  world.set_com_command(0.0, 0.0);
  run(3000);  // 6 s: the person walks into the box's front after about 3.5 s
  ASSERT_EQ(contacts, 1) << "the person never reached the box, or came back";
  world.set_com_command(0.3, 0.0);  // after it, as it walks back
  run(1000);
  EXPECT_GT(world.travelled_m(), 0.25) << "the box stayed stuck with the person";
}

// A person the box catches up with from behind walks on: the box's refused moves into it count
// as touches, and a person turning round at them walked back through the box
TEST(SimWorld, APersonTheAbstractBoxCatchesUpWithWalksOn) {
  SimConfig cfg;
  cfg.robot = RobotKind::kAbstract;
  SimWorld world(cfg, std::nullopt);
  Scene scene = empty_room();
  scene.dynamic.enabled = true;
  scene.dynamic.relocate_objects = false;
  MovingObstacle person;
  person.name = "person_0";
  person.waypoints_m = {Eigen::Vector2d(1.0, 0), Eigen::Vector2d(4.5, 0)};
  person.speed_mps = 0.3;
  scene.movers.push_back(person);
  world.reset(scene, 1);
  world.set_com_command(0.5, 0.0);  // faster than the person: it catches up after about 2.8 s
  bool touched = false;
  for (int k = 0; k < 3000; ++k) {  // 6 s
    for (const Collision& c : world.step().collisions) touched |= c.other == "person_0";
  }
  EXPECT_TRUE(touched) << "the box never caught up";
  // 1.4 m to catch up, then at the person's pace
  EXPECT_GT(world.travelled_m(), 2.0) << "the person stood in the box's way";
}

// the empty room in dynamic mode with one soup can, away from the robot's path
Scene dynamic_room_with_a_can() {
  Scene scene = empty_room();
  scene.dynamic.enabled = true;
  SceneObject can = box("ycb_soup_can", {0.066, 0.066, 0.101}, {-3, 3, 0.05});
  can.shape = Shape::kCylinder;
  can.movable = true;
  scene.objects.push_back(can);
  return scene;
}

TEST(SimWorld, DynamicModeRelocatesSmallObjectsEveryMetreAndMoversWalk) {
  SimConfig cfg;
  cfg.robot = RobotKind::kAbstract;
  SimWorld world(cfg, std::nullopt);
  Scene scene = dynamic_room_with_a_can();
  MovingObstacle person;
  person.name = "person_0";
  person.waypoints_m = {Eigen::Vector2d(-4, -4), Eigen::Vector2d(-4, 4)};
  person.speed_mps = 0.3;
  scene.movers.push_back(person);
  world.reset(scene, 9);
  world.set_com_command(0.3, 0.0);
  int relocations = 0;
  for (int k = 0; k < 2500; ++k) {  // 1.5 m of travel
    const StepResult r = world.step();
    if (r.objects_moved) {
      ++relocations;
      const Eigen::Vector2d robot = world.ground_truth().world_from_body.translation().head<2>();
      EXPECT_LE((world.scene().objects[0].position_m.head<2>() - robot).norm(), 1.0 + 1e-9);
    }
  }
  // one relocation after the first metre (the can may then land in the box's way and stop it)
  EXPECT_GT(world.travelled_m(), 1.0);
  EXPECT_EQ(relocations, 1);
}

// a loose object that fell over is put down upright, on the floor, where it is relocated: at
// the height it lay at it would stand half in the floor
TEST(SimWorld, ALooseObjectThatFellOverIsRelocatedUprightOnTheFloor) {
  SimConfig cfg;
  cfg.robot = RobotKind::kAbstract;
  SimWorld world(cfg, std::nullopt);
  Scene scene = empty_room();
  scene.dynamic.enabled = true;
  scene.objects.push_back(box("step", {0.2, 0.2, 0.1}, {-3, 3, 0.05}));
  // a tall box standing half over the step's edge: it topples off at once
  SceneObject tall = box("ycb_tall", {0.05, 0.05, 0.3}, {-2.88, 3, 0.25});
  tall.movable = true;
  tall.mass_kg = 0.3;
  scene.objects.push_back(tall);
  world.reset(scene, 9);
  world.set_com_command(0.3, 0.0);
  bool moved = false;
  for (int k = 0; k < 2500 && !moved; ++k) {
    if (k == 1500) {
      ASSERT_LT(world.scene().objects[1].position_m.z(), 0.06) << "lying on the floor";
    }
    moved = world.step().objects_moved;
  }
  ASSERT_TRUE(moved);
  EXPECT_DOUBLE_EQ(world.scene().objects[1].position_m.z(), 0.15);
  for (int k = 0; k < 100; ++k) world.step();
  EXPECT_NEAR(world.scene().objects[1].position_m.z(), 0.15, 0.002) << "standing, at rest";
}

TEST(SimWorld, WithRelocationsOffOnlyTheGoalMoves) {
  SimConfig cfg;
  cfg.robot = RobotKind::kAbstract;
  SimWorld world(cfg, std::nullopt);
  Scene scene = dynamic_room_with_a_can();
  scene.dynamic.move_target = true;
  scene.dynamic.relocate_objects = false;
  world.reset(scene, 9);
  const Eigen::Vector2d goal = world.goal_m();
  world.set_com_command(0.3, 0.0);
  int target_moves = 0;
  for (int k = 0; k < 2500; ++k) {  // 1.5 m of travel
    const StepResult r = world.step();
    EXPECT_FALSE(r.objects_moved);
    target_moves += r.target_moved ? 1 : 0;
  }
  EXPECT_GT(world.travelled_m(), 1.0);
  EXPECT_EQ(target_moves, 1);
  EXPECT_NE(world.goal_m(), goal);
  EXPECT_EQ(world.scene().objects[0].position_m.head<2>(), Eigen::Vector2d(-3, 3));
}

// A wall across the room seals off its south side, a free band within reach of the goal: the
// goal relocates only to places a path joins to where it was (free alone, it had landed there
// and the episode could only time out)
TEST(SimWorld, ADynamicTargetMovesOnlyWhereThePathFromTheStartReaches) {
  SimConfig cfg;
  cfg.robot = RobotKind::kAbstract;
  SimWorld world(cfg, std::nullopt);
  Scene scene = empty_room();
  scene.goal_m = Eigen::Vector2d(4, -3.0);
  SceneObject wall = box("wall_0", {10, 0.1, 1.0}, {0, -3.5, 0.5});
  wall.kind = "wall";
  scene.objects.push_back(wall);
  scene.dynamic.enabled = true;
  scene.dynamic.move_target = true;
  scene.dynamic.relocate_objects = false;
  scene.dynamic.relocate_every_m = 0.05;
  scene.dynamic.relocate_radius_m = 2.0;
  world.reset(scene, 9);
  const OccupancyGrid grid(scene);
  const GeodesicField from_start = grid.geodesic_field(scene.start_m.head<2>());
  ASSERT_TRUE(std::isfinite(from_start.distance_m(scene.goal_m)));
  ASSERT_TRUE(grid.free_at(Eigen::Vector2d(4, -4.2))) << "the sealed band is free";
  ASSERT_FALSE(std::isfinite(from_start.distance_m(Eigen::Vector2d(4, -4.2))));
  world.set_com_command(0.3, 0.0);
  int target_moves = 0;
  for (int k = 0; k < 2500; ++k) {  // 1.5 m of travel: about 30 relocations
    const StepResult r = world.step();
    if (!r.target_moved) continue;
    ++target_moves;
    EXPECT_TRUE(std::isfinite(from_start.distance_m(world.goal_m())))
        << "relocation " << target_moves << " put the goal at " << world.goal_m().transpose()
        << ", which no path from the start reaches";
  }
  EXPECT_GE(target_moves, 25);
}

// the empty room in dynamic mode with five small objects in a far corner, relocated every 5 cm
// of travel within 1 m of the robot, and a person standing beside the robot's way. Upright
// (0.1 m) objects block the occupancy grid; steppable ones (0.05 m, lying) do not.
Scene crowded_dynamic_room(bool steppable) {
  Scene scene = empty_room();
  scene.dynamic.enabled = true;
  scene.dynamic.relocate_every_m = 0.05;
  scene.dynamic.relocate_radius_m = 1.0;
  const double height = steppable ? 0.05 : 0.1;
  for (int i = 0; i < 5; ++i) {
    SceneObject b =
        box("small_" + std::to_string(i), {0.12, 0.12, height}, {-4.0 + 0.3 * i, 4, height / 2});
    b.kind = "ycb_can";
    b.shape = Shape::kCylinder;
    b.movable = true;
    b.steppable = steppable;
    scene.objects.push_back(b);
  }
  MovingObstacle person;
  person.name = "person_0";
  person.waypoints_m = {Eigen::Vector2d(0.8, 0.7), Eigen::Vector2d(0.8, 2.0)};
  person.speed_mps = 0.0;  // stands where it is
  scene.movers.push_back(person);
  return scene;
}

double footprint_radius(const SceneObject& o) { return 0.5 * std::max(o.size_m.x(), o.size_m.y()); }

// Each relocated object keeps off the people where they are and off the other objects where
// they went: the grid the places were checked on had no people, and leaves out the objects
// that can be stepped on (the abstract box walks over them, so it never stops here)
TEST(SimWorld, RelocatedSmallObjectsKeepOffThePeopleAndOffEachOther) {
  SimConfig cfg;
  cfg.robot = RobotKind::kAbstract;
  SimWorld world(cfg, std::nullopt);
  world.reset(crowded_dynamic_room(true), 3);
  world.set_com_command(0.3, 0.0);
  const Eigen::Vector2d person(0.8, 0.7);
  const double person_radius = 0.2;  // the default cylinder, d 0.4
  int relocations = 0;
  for (int k = 0; k < 2500 && relocations < 25; ++k) {
    if (!world.step().objects_moved) continue;
    ++relocations;
    const std::vector<SceneObject>& o = world.scene().objects;
    for (size_t i = 0; i < o.size(); ++i) {
      const Eigen::Vector2d at = o[i].position_m.head<2>();
      EXPECT_GE((at - person).norm(), person_radius + footprint_radius(o[i]) + 0.1 - 1e-9)
          << o[i].name << " at " << at.transpose() << " stands in the person, relocation "
          << relocations;
      for (size_t j = i + 1; j < o.size(); ++j) {
        EXPECT_GE((at - o[j].position_m.head<2>()).norm(),
                  footprint_radius(o[i]) + footprint_radius(o[j]))
            << o[i].name << " and " << o[j].name << " overlap, relocation " << relocations;
      }
    }
  }
  EXPECT_EQ(relocations, 25);
}

// A moving goal keeps off the small objects where they stand now, as the generator's goal
// keeps off them where they stand at reset, and stays joined to the start on the reset's grid,
// which a training environment shapes its reward on (where an object stood at reset is blocked
// there: a goal in that spot had no geodesic, and the reward went NaN). The robot circles near
// the goal, so the objects land about it; each episode's first moves are checked, before the
// goal wanders off.
TEST(SimWorld, ARelocatedGoalKeepsOffTheSmallObjectsWhereTheyStandNow) {
  SimConfig cfg;
  cfg.robot = RobotKind::kAbstract;
  SimWorld world(cfg, std::nullopt);
  Scene scene = crowded_dynamic_room(false);
  scene.movers.clear();
  scene.goal_m = Eigen::Vector2d(0.3, 0.5);
  scene.objects[0].position_m.head<2>() = Eigen::Vector2d(0.4, 0.9);  // where goals go
  scene.dynamic.move_target = true;
  const GeodesicField from_start = OccupancyGrid(scene).geodesic_field(scene.start_m.head<2>());
  int target_moves = 0;
  for (uint64_t seed = 1; seed <= 12; ++seed) {
    world.reset(scene, seed);
    world.set_com_command(0.3, 0.6);  // a circle of 0.5 m radius
    for (int k = 0, moves = 0; k < 2500 && moves < 4; ++k) {
      if (!world.step().target_moved) continue;
      ++moves;
      ++target_moves;
      EXPECT_TRUE(OccupancyGrid(world.scene()).free_at(world.goal_m()))
          << "seed " << seed << ", relocation " << moves << " put the goal at "
          << world.goal_m().transpose() << ", within the robot's radius of a small object";
      EXPECT_TRUE(std::isfinite(from_start.distance_m(world.goal_m())))
          << "seed " << seed << ", relocation " << moves << " put the goal at "
          << world.goal_m().transpose() << ", off the reset's grid";
    }
  }
  EXPECT_GE(target_moves, 40);  // the box may run into an object and stop
}

}  // namespace
}  // namespace quadnav::sim

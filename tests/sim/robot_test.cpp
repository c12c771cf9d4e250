// URDF loading and the Bullet robot: joint order, frames, standing under joint PD, a drop.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include <fmt/format.h>

#include "quadnav/sim/physics.hpp"
#include "quadnav/sim/robot_model.hpp"

namespace quadnav::sim {
namespace {

using ::testing::HasSubstr;

const std::string kCheetah = std::string(QUADNAV_ROBOTS_DIR) + "/mini_cheetah.urdf";
const std::string kArm = std::string(QUADNAV_TEST_DATA_DIR) + "/test_arm.urdf";

std::string urdf_error(const std::string& xml) {
  try {
    parse_urdf(xml, "bad.urdf");
  } catch (const UrdfError& e) {
    return e.what();
  }
  return "";
}

std::vector<double> stand_pose() {
  std::vector<double> q;
  for (int leg = 0; leg < 4; ++leg) q.insert(q.end(), {0.0, 0.8, -1.6});
  return q;
}

JointTargets stand_targets(double kp, double kd) {
  JointTargets t;
  t.resize(12);
  t.q_des_rad = stand_pose();
  t.kp.assign(12, kp);
  t.kd.assign(12, kd);
  return t;
}

Eigen::Isometry3d at_height(double z) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(0, 0, z);
  return t;
}

double tilt_rad(const Eigen::Isometry3d& pose) {
  return std::acos(std::clamp(pose.linear()(2, 2), -1.0, 1.0));
}

TEST(Urdf, MiniCheetahHasTwelveJointsInContractOrder) {
  const RobotModel m = load_urdf(kCheetah);
  ASSERT_EQ(m.actuated.size(), 12u);
  const char* legs[] = {"FR", "FL", "HR", "HL"};
  const char* joints[] = {"abad", "hip", "knee"};
  for (int i = 0; i < 12; ++i) {
    EXPECT_EQ(m.links[m.actuated[i]].joint_name, std::string(legs[i / 3]) + "_" + joints[i % 3]);
  }
  EXPECT_NEAR(m.total_mass_kg(), 3.3 + 4 * (0.54 + 0.634 + 0.064 + 0.01), 1e-9);
  EXPECT_EQ(m.links[m.actuated[2]].effort_nm, 26.0);
  EXPECT_EQ(m.links[m.actuated[0]].effort_nm, 17.0);
  EXPECT_GE(m.link_index("FR_foot"), 0);
}

TEST(Urdf, ASecondDifferentRobotLoadsWithFixedJointsAndOffDiagonalInertia) {
  const RobotModel m = load_urdf(kArm);
  EXPECT_EQ(m.name, "test_arm");
  ASSERT_EQ(m.actuated.size(), 2u);
  EXPECT_EQ(m.links[m.actuated[0]].joint_name, "shoulder");
  EXPECT_EQ(m.links[m.actuated[1]].joint_name, "elbow");
  EXPECT_EQ(m.links[m.link_index("mast")].collisions.size(), 2u);
  EXPECT_EQ(m.links[m.link_index("mast")].joint_type, JointType::kFixed);
}

TEST(Urdf, BadUrdfNamesTheElement) {
  EXPECT_THAT(urdf_error("<robot name='x'><link name='a'"), HasSubstr("bad.urdf"));
  EXPECT_THAT(urdf_error("<robot name='r'><link name='base'><inertial><mass value='1'/>"
                         "<inertia ixx='1' iyy='1' izz='1' ixy='0' ixz='0' iyz='0'/></inertial>"
                         "<collision><geometry><mesh filename='a.stl'/></geometry></collision>"
                         "</link></robot>"),
              HasSubstr("link 'base', collision 0: geometry is a mesh"));
  EXPECT_THAT(
      urdf_error("<robot name='r'><link name='base'><inertial><mass value='1'/>"
                 "<inertia ixx='1' iyy='1' izz='1' ixy='0' ixz='0' iyz='0'/></inertial></link>"
                 "<link name='c'><inertial><mass value='1'/>"
                 "<inertia ixx='1' iyy='1' izz='1' ixy='0' ixz='0' iyz='0'/></inertial></link>"
                 "<joint name='slide' type='prismatic'><parent link='base'/><child link='c'/>"
                 "<limit lower='0' upper='1' effort='1' velocity='1'/></joint></robot>"),
      HasSubstr("joint 'slide': only revolute, continuous and fixed"));
  EXPECT_THAT(
      urdf_error("<robot name='r'><link name='base'><inertial><mass value='1'/>"
                 "<inertia ixx='1' iyy='1' izz='1' ixy='0' ixz='0' iyz='0'/></inertial></link>"
                 "<link name='c'/><joint name='j' type='revolute'><parent link='base'/>"
                 "<child link='c'/><limit lower='0' upper='1' effort='1' velocity='1'/>"
                 "</joint></robot>"),
      HasSubstr("link 'c': a link moved by a revolute joint needs <inertial>"));
  EXPECT_THAT(
      urdf_error(
          "<robot name='r'><link name='base'><inertial><mass value='-1'/>"
          "<inertia ixx='1' iyy='1' izz='1' ixy='0' ixz='0' iyz='0'/></inertial></link></robot>"),
      HasSubstr("link 'base'"));
  EXPECT_THROW(load_urdf("/nonexistent/robot.urdf"), UrdfError);
}

// found by tests/fuzz/urdf_fuzz: TinyXML (under urdfdom) read past the text after a stray
// UTF-8 lead byte; such text is refused, naming the byte, before it reaches the parser
TEST(Urdf, TextThatIsNotUtf8IsRefusedByItsByte) {
  const std::string base =
      "<robot name='r'><link name='base'><inertial><mass value='1'/>"
      "<inertia ixx='1' iyy='1' izz='1' ixy='0' ixz='0' iyz='0'/></inertial></link></robot>";
  EXPECT_EQ(parse_urdf("<!-- caf\xc3\xa9, \xe2\x82\xac, \xf0\x9f\x90\x95 -->" + base, "ok.urdf")
                .links.size(),
            1u)
      << "well-formed multi-byte characters parse";
  EXPECT_THAT(urdf_error(base + "<!-- \xde"),
              HasSubstr("bad.urdf: byte 150 (0xde) is not well-formed UTF-8"));
  EXPECT_THAT(urdf_error("<!-- \xde\xde\xde -->" + base), HasSubstr("byte 5 (0xde)"));
  EXPECT_THAT(urdf_error("<!-- \x80 -->" + base), HasSubstr("byte 5 (0x80)"));
  EXPECT_THAT(urdf_error("<!-- \xc0\xaf -->" + base), HasSubstr("byte 5 (0xc0)"));
  EXPECT_THAT(urdf_error("<!-- \xed\xa0\x80 -->" + base), HasSubstr("byte 5 (0xed)"));
  EXPECT_THAT(urdf_error(std::string("<!-- \0 -->", 10) + base),
              HasSubstr("byte 5 (0x00) is a NUL"));
}

// found by tests/fuzz/urdf_fuzz: urdfdom accepts a link that is the child of two joints
TEST(Urdf, LinksThatDoNotFormATreeAreRefused) {
  const std::string base =
      "<robot name='r'><link name='base'><inertial><mass value='1'/>"
      "<inertia ixx='1' iyy='1' izz='1' ixy='0' ixz='0' iyz='0'/></inertial></link>"
      "<link name='a'/><link name='b'/>";
  const auto joint = [](const char* name, const char* parent, const char* child) {
    return fmt::format(
        "<joint name='{}' type='fixed'><parent link='{}'/><child link='{}'/></joint>", name, parent,
        child);
  };
  // a loop off the tree: its links used to be left out silently (and leaked)
  EXPECT_THAT(urdf_error(base + joint("j1", "a", "b") + joint("j2", "b", "a") + "</robot>"),
              HasSubstr("is not connected to the root link 'base'"));
  // a loop reached from the root: the walk used to go round it for ever
  EXPECT_THAT(urdf_error(base + joint("j1", "base", "a") + joint("j2", "a", "b") +
                         joint("j3", "b", "a") + "</robot>"),
              HasSubstr("link 'a': is the child of more than one joint"));
}

TEST(Physics, LinkFramesFollowTheUrdfKinematics) {
  const RobotModel m = load_urdf(kArm);
  PhysicsConfig cfg;
  cfg.gravity_mps2 = 0.0;
  cfg.joint_armature_kgm2 = {0.0};
  PhysicsWorld world(cfg);
  Robot& arm = world.add_robot(m, at_height(1.0), {0.4, -0.7});
  // expected: base at z 1; shoulder origin (0.1, 0, 0.1) rotated 90 deg about z, axis x
  const auto rot = [](double a, const Eigen::Vector3d& axis) {
    return Eigen::Isometry3d(Eigen::AngleAxisd(a, axis));
  };
  Eigen::Isometry3d expected = at_height(1.0);
  expected = expected * Eigen::Translation3d(0.1, 0, 0.1) *
             rot(M_PI / 2, Eigen::Vector3d::UnitZ()) * rot(0.4, Eigen::Vector3d::UnitX());
  Eigen::Isometry3d fore =
      expected * Eigen::Translation3d(0, 0, 0.3) * rot(-0.7, Eigen::Vector3d::UnitX());
  EXPECT_TRUE(arm.link_pose(m.link_index("upper_arm")).isApprox(expected, 1e-6));
  EXPECT_TRUE(arm.link_pose(m.link_index("forearm")).isApprox(fore, 1e-6));
  EXPECT_TRUE(arm.link_pose(m.link_index("mast"))
                  .isApprox(at_height(1.0) * Eigen::Translation3d(-0.15, 0, 0.1), 1e-6));
  EXPECT_NEAR(arm.q(0), 0.4, 1e-12);
  EXPECT_NEAR(arm.q(1), -0.7, 1e-12);
}

TEST(Physics, MiniCheetahStandsUnderJointPdForTenSeconds) {
  const RobotModel m = load_urdf(kCheetah);
  PhysicsWorld world(PhysicsConfig{});
  world.add_floor();
  Robot& robot = world.add_robot(m, at_height(0.30), stand_pose());
  const JointTargets targets = stand_targets(40.0, 1.0);
  double min_z = 1e9, max_z = -1e9, max_tilt = 0.0;
  for (int k = 0; k < 5000; ++k) {
    robot.apply(targets, nullptr);
    world.step();
    if (k > 500) {
      min_z = std::min(min_z, robot.base_pose().translation().z());
      max_z = std::max(max_z, robot.base_pose().translation().z());
      max_tilt = std::max(max_tilt, tilt_rad(robot.base_pose()));
    }
  }
  EXPECT_GT(min_z, 0.20) << "the trunk sagged";
  EXPECT_LT(max_z - min_z, 0.01) << "the trunk kept moving";
  EXPECT_LT(max_tilt, 0.05);
  EXPECT_LT(robot.base_velocity_world().norm(), 0.01);
  EXPECT_LT(robot.base_pose().translation().head<2>().norm(), 0.05) << "it slid away";
}

TEST(Physics, MiniCheetahDroppedFromFortyCentimetresSettles) {
  const RobotModel m = load_urdf(kCheetah);
  PhysicsWorld world(PhysicsConfig{});
  world.add_floor();
  Robot& robot = world.add_robot(m, at_height(0.40 + 0.28), stand_pose());
  const JointTargets targets = stand_targets(40.0, 1.0);
  for (int k = 0; k < 2000; ++k) {
    robot.apply(targets, nullptr);
    world.step();
  }
  EXPECT_GT(robot.base_pose().translation().z(), 0.15);
  EXPECT_LT(tilt_rad(robot.base_pose()), 0.1);
  EXPECT_LT(robot.base_velocity_world().norm(), 0.02);
  int feet_on_floor = 0;
  for (const Contact& c : world.contacts()) {
    if (c.other == Contact::Other::kFloor &&
        m.links[c.robot_link].name.find("_foot") != std::string::npos) {
      ++feet_on_floor;
    }
  }
  EXPECT_GE(feet_on_floor, 4);
}

TEST(Physics, TorquesAreClampedToTheEffortLimit) {
  const RobotModel m = load_urdf(kCheetah);
  PhysicsWorld world(PhysicsConfig{});
  Robot& robot = world.add_robot(m, at_height(1.0), stand_pose());
  JointTargets t = stand_targets(0.0, 0.0);
  t.tau_ff_nm.assign(12, 1000.0);
  t.tau_ff_nm[5] = std::nan("");
  std::vector<double> applied;
  robot.apply(t, &applied);
  for (int j = 0; j < 12; ++j) {
    EXPECT_LE(std::abs(applied[j]), robot.effort_limit(j) + 1e-12);
  }
  EXPECT_EQ(applied[5], 0.0);
}

SceneObject brick(const std::string& name, const Eigen::Vector3d& centre, double mass_kg) {
  SceneObject o;
  o.name = name;
  o.kind = "ycb_foam_brick";
  o.shape = Shape::kBox;
  o.size_m = Eigen::Vector3d(0.05, 0.075, 0.05);
  o.position_m = centre;
  o.movable = true;
  o.mass_kg = mass_kg;
  return o;
}

TEST(Physics, ALooseObjectFallsAndRestsAndAFixedOneStaysWhereItIs) {
  PhysicsWorld world(PhysicsConfig{});
  world.add_floor();
  const int loose = world.add_object(brick("loose", {0, 0, 0.1}, 0.028));
  const int fixed = world.add_object(brick("fixed", {1, 0, 0.1}, 0.0));
  EXPECT_TRUE(world.object_is_loose(loose));
  EXPECT_FALSE(world.object_is_loose(fixed));
  for (int k = 0; k < 1000; ++k) world.step();
  const Eigen::Vector3d rest = world.object_pose(loose).translation();
  EXPECT_NEAR(rest.z(), 0.025, 0.002) << "on the floor, on its 5 cm side";
  EXPECT_NEAR(rest.head<2>().norm(), 0.0, 1e-3) << "straight down";
  EXPECT_EQ(world.object_pose(fixed).translation(), Eigen::Vector3d(1, 0, 0.1));
}

TEST(Physics, ALooseObjectOnAnEdgeTipsOffIt) {
  // a foot on the edge of a lying box turns it over; here the box itself, dropped with its
  // centre past the edge of a fixed step
  PhysicsWorld world(PhysicsConfig{});
  world.add_floor();
  SceneObject step = brick("step", {0, 0, 0.05}, 0.0);
  step.size_m = Eigen::Vector3d(0.2, 0.2, 0.1);
  world.add_object(step);
  const int loose = world.add_object(brick("loose", {0.12, 0, 0.13}, 0.411));
  for (int k = 0; k < 1500; ++k) world.step();
  const Eigen::Isometry3d pose = world.object_pose(loose);
  EXPECT_LT(pose.translation().z(), 0.09) << "off the 0.1 m step";
  EXPECT_GT(pose.translation().x(), 0.1) << "on the side its centre was";
  EXPECT_GT(tilt_rad(pose), 0.1) << "tipped as it went";
}

TEST(Physics, PeopleWalkThroughLooseObjects) {
  PhysicsWorld world(PhysicsConfig{});
  world.add_floor();
  const int loose = world.add_object(brick("loose", {0, 0, 0.025}, 0.028));
  Eigen::Isometry3d person = Eigen::Isometry3d::Identity();
  person.translation() = Eigen::Vector3d(-0.5, 0, 0.85);
  const int mover = world.add_mover(Shape::kCylinder, {0.4, 0.4, 1.7}, person);
  for (int k = 0; k < 1000; ++k) {
    person.translation().x() = -0.5 + 0.001 * k;  // 0.5 m/s, through the brick
    world.set_mover_pose(mover, person);
    world.step();
  }
  EXPECT_NEAR(world.object_pose(loose).translation().x(), 0.0, 1e-3);
  EXPECT_NEAR(world.object_pose(loose).translation().z(), 0.025, 2e-3);
}

TEST(Physics, ALooseObjectMovedIsPutDownAtRest) {
  PhysicsWorld world(PhysicsConfig{});
  world.add_floor();
  const int loose = world.add_object(brick("loose", {0, 0, 0.5}, 0.028));
  for (int k = 0; k < 100; ++k) world.step();  // falling at about 2 m/s
  Eigen::Isometry3d there = Eigen::Isometry3d::Identity();
  there.translation() = Eigen::Vector3d(2, 0, 0.025);
  world.set_object_pose(loose, there);
  for (int k = 0; k < 50; ++k) world.step();
  EXPECT_NEAR((world.object_pose(loose).translation() - there.translation()).norm(), 0.0, 1e-3);
}

TEST(Physics, ANegativeMassIsRefusedNamingTheObject) {
  PhysicsWorld world(PhysicsConfig{});
  try {
    world.add_object(brick("brick_3", {0, 0, 0.025}, -1.0));
    FAIL() << "a negative mass was taken";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("brick_3"));
    EXPECT_THAT(e.what(), HasSubstr("mass_kg"));
  }
}

}  // namespace
}  // namespace quadnav::sim

// What the trainers are built from: auto-annotation and labels (Algorithm 1), the navigation
// environment's rewards (eq. 1-3) and planner, and the checks the policies make on frames.

#include <gtest/gtest.h>

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <filesystem>
#include <map>

#include <sys/wait.h>

#include "quadnav/perception/foothold_learning.hpp"
#include "quadnav/perception/nav_env.hpp"
#include "quadnav/perception/nav_training.hpp"
#include "quadnav/perception/policies.hpp"
#include "quadnav/sim/scene_generator.hpp"
#include "test_support.hpp"

namespace {

using namespace quadnav;
using namespace quadnav::perception;

FootholdStep step_with(float rx, float ry, float lx, float ly, bool collided) {
  FootholdStep s;
  s.gray.assign(64 * 64, 100);
  s.offsets = {rx, ry, 0.0f, lx, ly, 0.0f};
  s.collided = collided;
  return s;
}

TEST(Annotation, KeepsOnlyCollisionFreeSteps) {
  EXPECT_FALSE(annotate(step_with(0, 0, 0, 0, true), 1, 1, 1).has_value());
  FootholdStep fell = step_with(0, 0, 0, 0, false);
  fell.fell = true;
  EXPECT_FALSE(annotate(fell, 1, 1, 1).has_value());
  const auto kept = annotate(step_with(0.07f, 0.04f, -0.09f, -0.06f, false), 5, 6, 7);
  ASSERT_TRUE(kept.has_value());
  EXPECT_EQ(kept->width(), 64u);
  EXPECT_EQ(kept->gray().size(), 64u * 64u);
  EXPECT_EQ(kept->scene_seed(), 5u);
  EXPECT_EQ(kept->offset_m_size(), 6);
  // nearest neighbours: (0.075, 0.05) is label 7, (-0.075, -0.05) is label 0
  EXPECT_EQ(kept->label(), 7 * 8 + 0);
}

TEST(Annotation, LabelPositionsSplitTheAreaUniformly) {
  const auto& p = foothold_label_positions();
  // each label owns a 5 x 10 cm cell of [-0.1, 0.1]^2: its nearest points are inside it
  for (int i = 0; i < 8; ++i) {
    EXPECT_EQ(nearest_label(p[i]), i);
    EXPECT_EQ(nearest_label(p[i] + Eigen::Vector2d(0.024, 0.049)), i);
    EXPECT_EQ(nearest_label(p[i] + Eigen::Vector2d(-0.024, -0.049)), i);
  }
  EXPECT_EQ(nearest_label({-0.1, -0.1}), 0);
  EXPECT_EQ(nearest_label({0.1, 0.1}), 7);
}

TEST(Annotation, ClassesAreTheMostFrequentPairsAndSamplesMapToTheNearest) {
  std::vector<records::FootholdSample> samples;
  auto add = [&](float rx, float ry, float lx, float ly, int times) {
    for (int i = 0; i < times; ++i)
      samples.push_back(*annotate(step_with(rx, ry, lx, ly, false), 0, 0, 0));
  };
  add(0.075f, 0.05f, 0.075f, 0.05f, 9);
  add(-0.075f, -0.05f, -0.075f, -0.05f, 7);
  add(0.025f, 0.05f, -0.025f, -0.05f, 5);
  add(-0.025f, 0.05f, 0.025f, -0.05f, 3);
  add(0.075f, -0.05f, 0.075f, -0.05f, 1);
  const auto classes = choose_classes(samples, 4);
  ASSERT_EQ(classes.size(), 24u);
  EXPECT_DOUBLE_EQ(classes[0], 0.075);  // the 9-times pair first
  EXPECT_DOUBLE_EQ(classes[6], -0.075);
  const float o[6] = {0.07f, 0.04f, 0.0f, 0.06f, 0.05f, 0.0f};
  EXPECT_EQ(nearest_class(classes, o), 0);
  EXPECT_THROW(choose_classes(samples, 6), std::invalid_argument);
}

TEST(Annotation, ExplorationSharesAreWhereTheDrawLands) {
  // one class: the whole draw
  EXPECT_EQ(exploration_shares(std::vector<double>(6, 0.0)), std::vector<double>{1.0});
  // FR forward or back, mirror images of each other: half each
  const std::vector<double> two = {0.05, 0, 0, 0, 0, 0, -0.05, 0, 0, 0, 0, 0};
  const auto halves = exploration_shares(two);
  ASSERT_EQ(halves.size(), 2u);
  EXPECT_NEAR(halves[0], 0.5, 1e-9);
  EXPECT_NEAR(halves[1], 0.5, 1e-9);
  // no adaptation beside a corner pair: the nominal class holds most of the draw
  const std::vector<double> corner = {0, 0, 0, 0, 0, 0, 0.075, 0.05, 0, 0.075, 0.05, 0};
  const auto shares = exploration_shares(corner, 64);
  EXPECT_GT(shares[0], 0.8);
  EXPECT_NEAR(shares[0] + shares[1], 1.0, 1e-9);
  EXPECT_NEAR(exploration_shares(corner, 32)[0], shares[0], 0.01);  // the grid has converged
  EXPECT_THROW(exploration_shares({0.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(exploration_shares(corner, 1), std::invalid_argument);
}

TEST(FootholdRule, TheCollisionFreeRuleDividesOutTheDrawAndTheMarginKeepsTheNominalClass) {
  quadnav::testing::TempDir dir;
  FootholdNetSpec spec;
  spec.backbone = "small";
  spec.classes = 5;
  FootholdNet net(spec, 3);
  CheckpointMeta meta;
  // the shipped checkpoint's kind of table: no adaptation, then four label pairs
  // clang-format off
  meta.label_positions = {0,      0,     0, 0,      0,     0,
                          0.025,  0.05,  0, -0.075, 0.05,  0,
                          -0.075, -0.05, 0, -0.025, -0.05, 0,
                          0.025,  -0.05, 0, -0.025, 0.05,  0,
                          -0.075, 0.05,  0, -0.075, 0.05,  0};
  // clang-format on
  const std::string path = (dir.path() / "foot.pt").string();
  net.save(path, meta, false);

  const FootholdPolicy likely(path);
  const FootholdPolicy free(path, {}, FootholdRule{true, 0.0});
  EXPECT_TRUE(likely.log_shares().empty());
  const std::vector<double> q = exploration_shares(meta.label_positions);
  ASSERT_EQ(free.log_shares().size(), 5u);
  for (int c = 0; c < 5; ++c) EXPECT_DOUBLE_EQ(free.log_shares()[c], std::log(q[c]));

  int rules_differ = 0;
  for (const uint8_t level : {20, 90, 160, 240}) {
    std::vector<uint8_t> frame(static_cast<size_t>(spec.input_size) * spec.input_size, level);
    for (size_t i = 0; i < frame.size(); i += 7) frame[i] = static_cast<uint8_t>(255 - level);
    const std::vector<float> logits = net.logits(frame.data(), 1);
    std::vector<double> scores(logits.begin(), logits.end());
    for (int c = 0; c < 5; ++c) scores[c] -= std::log(q[c]);
    const int want_free =
        static_cast<int>(std::max_element(scores.begin(), scores.end()) - scores.begin());
    const int want_likely =
        static_cast<int>(std::max_element(logits.begin(), logits.end()) - logits.begin());
    rules_differ += want_free != want_likely ? 1 : 0;
    const int side = spec.input_size;
    FootholdPolicy a(path), b(path, {}, FootholdRule{true, 0.0});
    FootholdPolicy m(path, {}, FootholdRule{false, 50.0});
    EXPECT_EQ(a.decide(frame.data(), side, side).label, want_likely) << int(level);
    EXPECT_EQ(b.decide(frame.data(), side, side).label, want_free) << int(level);
    const FootholdDecision kept = m.decide(frame.data(), side, side);
    EXPECT_EQ(kept.label, 0) << int(level);  // no class beats the nominal one by 50
    for (float o : kept.offsets) EXPECT_EQ(o, 0.0f);
  }
  EXPECT_GT(rules_differ, 0) << "no frame where dividing out the draw changes the class";

  // without a nominal class the margin has nothing to keep
  meta.label_positions[0] = 0.025;
  net.save(path, meta, false);
  std::vector<uint8_t> frame(static_cast<size_t>(spec.input_size) * spec.input_size, 90);
  const std::vector<float> logits = net.logits(frame.data(), 1);
  FootholdPolicy m(path, {}, FootholdRule{false, 50.0});
  EXPECT_EQ(m.decide(frame.data(), spec.input_size, spec.input_size).label,
            std::max_element(logits.begin(), logits.end()) - logits.begin());
}

TEST(FootholdRule, EachCheckpointDecidesByTheMarginItRecordsUnlessTheCallerSetsOne) {
  quadnav::testing::TempDir dir;
  FootholdNetSpec spec;
  spec.backbone = "small";
  spec.classes = 9;
  FootholdNet net(spec, 5);
  CheckpointMeta meta;
  meta.label_positions = counterfactual_classes();
  const std::string path = (dir.path() / "foot.pt").string();
  const int side = spec.input_size;
  FootholdRule from_checkpoint;
  from_checkpoint.checkpoint_margin = true;

  // none recorded (a checkpoint from before the field): the default
  net.save(path, meta, false);
  EXPECT_EQ(checkpoint_nominal_margin(FootholdNet::load(path).meta(), path),
            kDefaultNominalMarginNats);
  EXPECT_EQ(FootholdPolicy(path, {}, from_checkpoint).rule().nominal_margin,
            kDefaultNominalMarginNats);

  // 50 recorded: no class beats no adaptation, unless the caller decides by its own margin
  meta.extra["nominal_margin"] = "50";
  net.save(path, meta, false);
  FootholdPolicy kept(path, {}, from_checkpoint);
  FootholdPolicy argmax(path, {}, FootholdRule{false, 0.0});
  EXPECT_EQ(kept.rule().nominal_margin, 50.0);
  EXPECT_FALSE(kept.rule().checkpoint_margin);
  EXPECT_EQ(argmax.rule().nominal_margin, 0.0);
  int moved = 0;
  for (const uint8_t level : {20, 60, 90, 130, 160, 200, 240}) {
    std::vector<uint8_t> frame(static_cast<size_t>(side) * side, level);
    for (size_t i = 0; i < frame.size(); i += 5) frame[i] = static_cast<uint8_t>(255 - level);
    const std::vector<float> logits = net.logits(frame.data(), 1);
    const int want =
        static_cast<int>(std::max_element(logits.begin(), logits.end()) - logits.begin());
    EXPECT_EQ(kept.decide(frame.data(), side, side).label, 0) << int(level);
    EXPECT_EQ(argmax.decide(frame.data(), side, side).label, want) << int(level);
    moved += want != 0 ? 1 : 0;
  }
  EXPECT_GT(moved, 0) << "no frame where the most likely class moves the feet";

  for (const char* bad : {"-1", "51", "one", "", "1x"}) {
    meta.extra["nominal_margin"] = bad;
    net.save(path, meta, false);
    try {
      FootholdPolicy p(path, {}, from_checkpoint);
      FAIL() << "nominal_margin '" << bad << "' was accepted";
    } catch (const CheckpointError& e) {
      EXPECT_NE(std::string(e.what()).find(path + ": its nominal_margin '" + bad + "'"),
                std::string::npos)
          << e.what();
    }
    // a caller with its own margin does not read it
    EXPECT_NO_THROW(FootholdPolicy(path, {}, FootholdRule{false, 1.0}));
  }
}

sim::Scene open_room(const Eigen::Vector2d& goal) {
  sim::Scene s;
  s.seed = 1;
  s.bounds_min_m = Eigen::Vector2d(-1, -3);
  s.bounds_max_m = Eigen::Vector2d(8, 3);
  s.start_m = Eigen::Vector3d(0, 0, 0);
  s.goal_m = goal;
  s.geodesic_m = goal.norm();
  return s;
}

TEST(NavEnv, PotentialRewardIsPositiveTowardsTheGoalAndSuccessEndsTheEpisode) {
  NavEnvConfig cfg;
  cfg.depth_size = 64;
  NavEnv env(cfg, 1);
  env.reset(open_room({4, 0}));
  const NavActionGrid actions;
  const int forward = actions.nearest(0.3, 0.0);
  const int backward = actions.nearest(-0.15, 0.0);
  const NavStep ahead = env.step(forward, actions);
  EXPECT_GT(ahead.reward, 0.0f);
  // eq. 2 with omega_0 = -5: 0.3 m/s for 1/13 s is 0.023 m nearer
  EXPECT_NEAR(ahead.reward, 5.0 * 0.3 / 13.0, 0.02);
  EXPECT_LT(env.step(backward, actions).reward, 0.0f);
  NavStep s;
  int steps = 0;
  while (!s.done && steps < 400) {
    s = env.step(forward, actions);
    ++steps;
  }
  EXPECT_TRUE(s.success);
  EXPECT_GT(s.reward, 9.0f);  // the success reward
  EXPECT_NEAR(env.pose().x(), 4.0 - kSuccessRadiusM, 0.05);
}

TEST(NavEnv, CollisionsArePenalised) {
  sim::Scene scene = open_room({6, 0});
  sim::SceneObject wall;
  wall.name = "wall";
  wall.group = "wall";
  wall.kind = "wall";
  wall.size_m = Eigen::Vector3d(0.2, 4.0, 1.0);
  wall.position_m = Eigen::Vector3d(0.5, 0, 0.5);
  scene.objects.push_back(wall);
  NavEnvConfig cfg;
  cfg.depth_size = 64;
  NavEnv env(cfg, 1);
  env.reset(scene);
  const NavActionGrid actions;
  NavStep s;
  for (int k = 0; k < 40; ++k) s = env.step(actions.nearest(0.3, 0), actions);
  EXPECT_TRUE(s.blocked);
  EXPECT_EQ(s.collisions, 1);
  EXPECT_LT(s.reward, 0.0f);
}

TEST(NavEnv, ABoxMarginStopsTheBoxThatMuchEarlierAtAWall) {
  sim::Scene scene = open_room({6, 0});
  sim::SceneObject wall;
  wall.name = "wall";
  wall.group = "wall";
  wall.kind = "wall";
  wall.size_m = Eigen::Vector3d(0.2, 4.0, 1.0);
  wall.position_m = Eigen::Vector3d(0.8, 0, 0.5);  // its face at x = 0.7
  scene.objects.push_back(wall);
  const NavActionGrid actions;
  auto stop_at = [&](double margin_m) {
    NavEnvConfig cfg;
    cfg.depth_size = 64;
    cfg.box_margin_m = margin_m;
    NavEnv env(cfg, 1);
    env.reset(scene);
    NavStep s;
    for (int k = 0; k < 60 && !s.blocked; ++k) s = env.step(actions.nearest(0.3, 0), actions);
    EXPECT_TRUE(s.blocked) << margin_m;
    return env.pose().x();
  };
  // the paper's box is 0.485 m long: it stops with its front (0.2425 m ahead) at the face
  const double paper = stop_at(0.0);
  EXPECT_NEAR(paper, 0.7 - 0.2425, 0.03);
  EXPECT_NEAR(stop_at(0.05), paper - 0.05, 0.01);
  NavEnvConfig too_wide;
  too_wide.box_margin_m = 0.25;
  EXPECT_THROW(NavEnv(too_wide, 1), std::invalid_argument);
}

TEST(NavEnv, AWiderBoxStartsEveryTrainingSceneFree) {
  // the generator keeps the paper's box free at the start; one 0.2 m wider on each side would
  // start against a wall or a chair now and then, blocked for good: such draws are replaced
  NavEnvConfig cfg;
  cfg.depth_size = 64;
  cfg.box_margin_m = 0.2;
  NavEnv env(cfg, 5);
  const NavActionGrid actions;
  const int stand = actions.nearest(0.0, 0.0);
  for (int k = 0; k < 80; ++k) {
    env.reset();
    const NavStep s = env.step(stand, actions);
    EXPECT_EQ(s.collisions, 0) << "draw " << k << ", scene seed " << env.scene_seed();
    EXPECT_FALSE(s.blocked) << "draw " << k << ", scene seed " << env.scene_seed();
  }
}

TEST(NavEnv, WithMemoryTheTaskObservationCarriesTheLastCommandAndTheWayWalked) {
  NavEnvConfig cfg;
  cfg.depth_size = 64;
  cfg.memory = NavMemoryKind::kPoses;
  ASSERT_EQ(cfg.task_dims(), kNavTaskDims + kNavMemoryDims);
  NavEnv env(cfg, 1);
  env.reset(open_room({6, 0}));
  const NavActionGrid actions;
  std::vector<float> depth(64 * 64);
  std::vector<float> task(cfg.task_dims(), -9.0f);
  env.observe(depth.data(), task.data());
  for (int k = kNavTaskDims; k < cfg.task_dims(); ++k) EXPECT_EQ(task[k], 0.0f) << k;
  for (int k = 0; k < 20; ++k) env.step(actions.nearest(0.3, 0.0), actions);
  env.observe(depth.data(), task.data());
  EXPECT_FLOAT_EQ(task[kNavTaskDims], 1.0f);  // last command: full speed, no turn
  EXPECT_FLOAT_EQ(task[kNavTaskDims + 1], 0.0f);
  // 13 decisions ago it stood 13 full-speed steps behind: -1 along the body x axis
  EXPECT_NEAR(task[kNavTaskDims + 4], -1.0f, 0.05);
  EXPECT_NEAR(task[kNavTaskDims + 5], 0.0f, 0.05);
  // a new episode forgets
  env.reset(open_room({6, 0}));
  env.observe(depth.data(), task.data());
  for (int k = kNavTaskDims; k < cfg.task_dims(); ++k) EXPECT_EQ(task[k], 0.0f) << k;
}

TEST(NavEnv, ThePlannerReachesGoalsInGeneratedScenes) {
  NavEnvConfig cfg;
  cfg.depth_size = 64;
  const NavEvaluation ev = evaluate_nav(nullptr, NavActionGrid(), cfg, 6, kNavValidationSeed);
  EXPECT_GE(ev.success, 0.5) << "the planner BC clones from fails in most scenes";
}

// A scene's episode draws from its seed alone: evaluated after two other scenes or first, a
// sampling policy walks it the same way step by step (before 2026-12-25 one sampler ran across
// the episodes, so a scene's walk depended on how long the ones before it ran).
TEST(NavEnv, AnEvaluatedSceneWalksTheSameWhateverRanBeforeIt) {
  NavEnvConfig cfg;
  cfg.depth_size = 64;
  cfg.max_steps = 120;
  NavNetSpec spec;
  spec.depth_size = cfg.depth_size;
  spec.task_dims = cfg.task_dims();
  const NavActionGrid actions;
  spec.actions = actions.size();
  const NavNet net(spec, 3);
  auto walk = [&](uint64_t first, int episodes) {
    std::map<uint64_t, std::vector<Eigen::Vector2d>> paths;
    evaluate_nav(&net, actions, cfg, episodes, first, 1.0, true,
                 [&](const NavEpisodeTrace& t) { paths[t.scene->seed] = t.path; });
    return paths;
  };
  const auto all = walk(960000, 4);
  const auto late = walk(960002, 2);
  ASSERT_EQ(all.size(), 4u);
  ASSERT_EQ(late.size(), 2u);
  for (const uint64_t seed : {960002ULL, 960003ULL}) {
    const auto& a = all.at(seed);
    const auto& b = late.at(seed);
    ASSERT_EQ(a.size(), b.size()) << "scene " << seed;
    for (size_t k = 0; k < a.size(); ++k)
      ASSERT_EQ(a[k], b[k]) << "scene " << seed << " step " << k;
  }
}

TEST(NavEnv, DepthObservationAveragesAndScales) {
  std::vector<float> frame(128 * 128, 2.5f);
  frame[0] = NAN;  // counts as far
  std::vector<float> out(64 * 64);
  depth_observation(frame.data(), 128, 64, out.data());
  EXPECT_NEAR(out[1], 0.5f, 1e-6);
  EXPECT_NEAR(out[0], (3 * 2.5f + 5.0f) / 4 / 5.0f, 1e-6);
  EXPECT_THROW(depth_observation(frame.data(), 128, 48, out.data()), std::invalid_argument);
}

TEST(NavActionGrid, RoundTripsThroughCheckpointLabels) {
  const NavActionGrid grid;
  EXPECT_EQ(grid.size(), 25);
  const NavActionGrid back = NavActionGrid::from_labels(grid.labels());
  EXPECT_EQ(back.labels(), grid.labels());
  EXPECT_DOUBLE_EQ(grid.v_mps(grid.nearest(0.29, 0.51)), 0.3);
  EXPECT_THROW(NavActionGrid({0.5}, {0.0, 0.1}), std::invalid_argument);
}

TEST(Policies, RefuseFramesOfTheWrongSizeOrWithNan) {
  quadnav::testing::TempDir dir;
  NavNetSpec spec;
  spec.depth_size = 64;
  NavNet net(spec, 1);
  CheckpointMeta meta;
  meta.profile = "test";
  meta.label_positions = NavActionGrid().labels();
  const std::string path = (std::filesystem::path(dir.path()) / "nav.pt").string();
  net.save(path, meta);
  NavigationPolicy policy(path);
  EXPECT_FALSE(policy.has_memory());
  std::vector<float> frame(128 * 128, 3.0f);
  NavTaskState state;
  state.goal_world_m = {2, 0};
  const NavDecision d = policy.decide(frame.data(), 128, 128, 60.0, 5.0, state);
  EXPECT_LE(std::abs(d.v_forward_mps), kMaxNavSpeedMps);
  EXPECT_THROW(policy.decide(frame.data(), 96, 96, 60.0, 5.0, state), InputError);
  EXPECT_THROW(policy.decide(frame.data(), 128, 64, 60.0, 5.0, state), InputError);
  NavTaskState lost = state;
  lost.pose.x() = NAN;
  EXPECT_THROW(policy.decide(frame.data(), 128, 128, 60.0, 5.0, lost), InputError);
  frame[77] = NAN;
  EXPECT_THROW(policy.decide(frame.data(), 128, 128, 60.0, 5.0, state), InputError);
}

namespace {
std::string save_nav(const std::string& dir, int task_dims, uint64_t seed = 1) {
  NavNetSpec spec;
  spec.depth_size = 64;
  spec.task_dims = task_dims;
  NavNet net(spec, seed);
  CheckpointMeta meta;
  meta.profile = "test";
  meta.label_positions = NavActionGrid().labels();
  const std::string path =
      (std::filesystem::path(dir) / fmt::format("nav{}.pt", task_dims)).string();
  net.save(path, meta);
  return path;
}
}  // namespace

TEST(NavMemory, RemembersTheLastTwoCommandsAndWhereTheRobotStoodInItsBodyFrame) {
  NavMemory m;
  std::array<float, kNavMemoryDims> out{};
  m.write({1, 2, 0.3}, out.data());
  for (float v : out) EXPECT_EQ(v, 0.0f);  // nothing yet: no command, no displacement
  // 140 decisions driving along +x at full speed, 1/13 s each, then one turn command
  const double step = kMaxNavSpeedMps / 13.0;
  for (int k = 0; k < 140; ++k) m.record({k * step, 0, 0}, kMaxNavSpeedMps, 0.0);
  m.record({140 * step, 0, 0}, 0.0, -kMaxNavYawRateRadS);
  EXPECT_EQ(m.decisions(), 141);
  // the robot now stands at 141 steps, facing +y: what lay behind it (-x) is to its left (+y)
  const Eigen::Vector3d now(141 * step, 0, M_PI / 2);
  m.write(now, out.data());
  EXPECT_FLOAT_EQ(out[0], 0.0f);   // last command: v
  EXPECT_FLOAT_EQ(out[1], -1.0f);  // last command: yaw rate, full right
  EXPECT_FLOAT_EQ(out[2], 1.0f);   // the one before: full speed
  EXPECT_FLOAT_EQ(out[3], 0.0f);
  // 13, 39 and 130 decisions ago it stood 13, 39 and 130 steps back: -1 in each lag's units,
  // which in the body frame facing +y is (0, 1)
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(out[4 + 2 * k], 0.0f, 1e-5) << "lag " << k;
    EXPECT_NEAR(out[5 + 2 * k], 1.0f, 1e-5) << "lag " << k;
  }
  m.reset();
  EXPECT_EQ(m.decisions(), 0);
  m.write(now, out.data());
  for (float v : out) EXPECT_EQ(v, 0.0f);
}

TEST(NavMemory, ShortEpisodesFallBackToTheirFirstPose) {
  NavMemory m;
  m.record({0, 0, 0}, 0.3, 0.0);
  m.record({0.5, 0, 0}, 0.3, 0.0);
  std::array<float, kNavMemoryDims> out{};
  m.write({1.0, 0, 0}, out.data());
  // every lag reaches back past the start: all see the first pose, 1 m behind
  for (int k = 0; k < 3; ++k) {
    const double scale = kMaxNavSpeedMps / 13.0 * std::array{13, 39, 130}[k];
    EXPECT_NEAR(out[4 + 2 * k], std::max(-2.0, -1.0 / scale), 1e-5) << "lag " << k;
  }
}

namespace {
// What the front camera (0.32 m up, level, 60 degrees) sees of a wall `wall_m` ahead along its
// optical axis: the wall, or the floor where that is nearer.
std::vector<float> wall_frame(double wall_m, int side = 128) {
  const double f = 0.5 * side / std::tan(M_PI / 6);
  std::vector<float> frame(static_cast<size_t>(side) * side);
  for (int r = 0; r < side; ++r) {
    const double down = (r + 0.5 - 0.5 * side) / f;
    const double floor_m = down > 0 ? 0.32 / down : 1e9;
    for (int c = 0; c < side; ++c) {
      frame[static_cast<size_t>(r) * side + c] = static_cast<float>(std::min(wall_m, floor_m));
    }
  }
  return frame;
}
}  // namespace

TEST(NavLocalMap, AWallAheadIsOccupiedTheWayToItFreeAndWhatIsBehindUnseen) {
  NavLocalMap map;
  const Eigen::Vector3d pose(1.0, 2.0, M_PI / 2);  // facing +y
  const auto frame = wall_frame(2.0);
  map.see(pose, frame.data(), 128, 128, 60.0, 5.0);
  EXPECT_EQ(map.state_at({1.0, 2.0 + 0.23 + 2.0 + 0.03}), 2);
  EXPECT_EQ(map.state_at({1.3, 2.0 + 0.23 + 2.0 + 0.03}), 2);  // within the 60 degrees
  EXPECT_EQ(map.state_at({1.0, 3.0}), 1);
  EXPECT_EQ(map.state_at({1.0, 2.0}), 1);  // the footprint
  EXPECT_EQ(map.state_at({1.0, 1.0}), 0);  // behind
  EXPECT_EQ(map.state_at({3.0, 2.0}), 0);  // to the right
  std::array<float, kNavMapDims> out{};
  map.write(pose, out.data());
  EXPECT_NEAR(out[0], 2.23 / 4.0, 0.04);  // ahead: the wall
  EXPECT_NEAR(out[1], 2.23 / 4.0, 0.06);  // and free up to it
  const int behind = NavLocalMap::kSectors / 2;
  EXPECT_FLOAT_EQ(out[2 * behind], 1.0f);       // nothing occupied behind
  EXPECT_LE(out[2 * behind + 1], 0.3f / 4.0f);  // and only the footprint known free
  // seen from a step to the left and turned, the same wall is still ahead-left
  const Eigen::Vector3d turned(0.5, 2.0, M_PI / 2 + M_PI / 4);
  map.write(turned, out.data());
  const double wall = std::hypot(0.5, 2.23 + 0.03);
  EXPECT_LT(out[2 * 14], out[2 * 8]);  // sector 14 (45 degrees right) meets it, 8 does not
  EXPECT_LT(out[2 * 14], static_cast<float>((wall + 0.5) / 4.0 * std::sqrt(2.0)));
  // nothing there: a frame of far depths draws free rays to 3 m and no obstacle
  NavLocalMap open;
  const std::vector<float> far(128 * 128, 5.0f);
  open.see(pose, far.data(), 128, 128, 60.0, 5.0);
  open.write(pose, out.data());
  EXPECT_FLOAT_EQ(out[0], 1.0f);
  EXPECT_NEAR(out[1], 3.23 / 4.0, 0.06);
  EXPECT_THROW(open.see(pose, far.data(), 128, 128, 0.0, 5.0), std::invalid_argument);
  map.reset();
  EXPECT_EQ(map.state_at({1.0, 3.0}), 0);
}

TEST(NavLocalMap, TakesOneFramePerDecisionAndAgreesWithTheSceneItWasDrawnIn) {
  NavMemory m;
  const Eigen::Vector3d pose(0, 0, 0);
  const auto wall = wall_frame(1.5);
  const std::vector<float> far(128 * 128, 5.0f);
  m.see(pose, wall.data(), 128, 128, 60.0, 5.0);
  m.see(pose, far.data(), 128, 128, 60.0, 5.0);  // the same decision: ignored
  EXPECT_EQ(m.map().state_at({0.23 + 1.5 + 0.03, 0}), 2);
  m.record(pose, 0.0, 0.0);
  m.see(pose, far.data(), 128, 128, 60.0, 5.0);  // the next decision sees through it
  m.record(pose, 0.0, 0.0);
  m.see(pose, far.data(), 128, 128, 60.0, 5.0);
  EXPECT_EQ(m.map().state_at({0.23 + 1.5 + 0.03, 0}), 1);
  m.reset();
  EXPECT_EQ(m.map().state_at({1.0, 0}), 0);
  // the planner walks a generated static scene; what the map holds as occupied is furniture,
  // walls or objects the box cannot step over
  NavEnvConfig cfg;
  cfg.depth_size = 64;
  cfg.memory = NavMemoryKind::kMap;
  cfg.dynamic_share = 0.0;
  ASSERT_EQ(cfg.task_dims(), kNavTaskDims + kNavMemoryDims + kNavMapDims);
  NavEnv env(cfg, 3);
  const NavActionGrid actions;
  std::vector<float> depth(64 * 64);
  std::vector<float> task(cfg.task_dims());
  int occupied = 0;
  int near_blocked = 0;
  for (int episode = 0; episode < 2; ++episode) {
    env.reset();
    const sim::OccupancyGrid exact(env.scene(), 0.0);
    for (int k = 0; k < 200; ++k) {
      env.observe(depth.data(), task.data());
      if (env.step(env.expert(actions), actions).done) break;
    }
    env.observe(depth.data(), task.data());
    const sim::Scene& scene = env.scene();
    for (double x = scene.bounds_min_m.x(); x < scene.bounds_max_m.x(); x += 0.1) {
      for (double y = scene.bounds_min_m.y(); y < scene.bounds_max_m.y(); y += 0.1) {
        if (env.memory().map().state_at({x, y}) != 2) continue;
        ++occupied;
        bool blocked = false;
        for (double dx = -0.15; dx <= 0.15 && !blocked; dx += 0.05) {
          for (double dy = -0.15; dy <= 0.15 && !blocked; dy += 0.05) {
            const auto cell = exact.cell_at({x + dx, y + dy});
            blocked = !cell || !exact.free_cell(*cell);
          }
        }
        near_blocked += blocked ? 1 : 0;
      }
    }
  }
  ASSERT_GT(occupied, 50);
  EXPECT_GT(near_blocked, 0.9 * occupied) << near_blocked << " of " << occupied;
}

TEST(NavLocalMap, ItsFieldGoesAroundWhatWasSeenAndThroughWhatWasNot) {
  NavLocalMap map;
  const Eigen::Vector3d pose(0.0, 0.0, 0.0);  // facing +x
  const auto wall = wall_frame(1.5);
  map.see(pose, wall.data(), 128, 128, 60.0, 5.0);
  const double wall_x = 0.23 + 1.5;
  const Eigen::Vector2d goal(wall_x + 1.0, 0.0);  // behind the wall
  const NavLocalMap::Field f = map.field_to(goal, pose.head<2>(), 0.18);
  ASSERT_TRUE(f.valid());
  EXPECT_FALSE(f.free_at({wall_x + 0.03, 0.0}));  // the wall, grown by the radius
  EXPECT_FALSE(f.free_at({wall_x - 0.12, 0.0}));
  EXPECT_TRUE(f.free_at({0.5, 0.0}));
  EXPECT_TRUE(f.free_at({-1.0, 0.0}));  // never seen: free
  EXPECT_NEAR(f.distance_m(goal), 0.0, 0.08);
  // the wall spans the 60 degree view at 1.73 m (about +-1 m): the way goes round its end
  const double d = f.distance_m(pose.head<2>());
  ASSERT_TRUE(std::isfinite(d));
  EXPECT_GT(d, (goal - pose.head<2>()).norm() + 0.5);
  EXPECT_LT(d, 6.0);
  // a goal off the 20 m map, and a map that has seen nothing: no field
  EXPECT_FALSE(map.field_to({50.0, 0.0}, pose.head<2>(), 0.18).valid());
  EXPECT_FALSE(NavLocalMap().field_to(goal, pose.head<2>(), 0.18).valid());
  EXPECT_EQ(parse_nav_teacher("seen"), NavTeacher::kSeen);
  EXPECT_EQ(parse_nav_teacher("global"), NavTeacher::kGlobal);
  EXPECT_FALSE(parse_nav_teacher("oracle"));
  EXPECT_STREQ(to_string(NavTeacher::kSeen), "seen");
}

TEST(NavLocalMap, ItsPlanIsWhatTheWholeFieldGivesWhereverTheRobotStands) {
  // write_plan searches only toward the robot's cell and its probes' (A*): what it writes must
  // be what the whole search gives at those cells, to the bit, from anywhere on a cluttered map
  NavLocalMap map;
  const auto wall = wall_frame(1.2);
  for (const Eigen::Vector3d& seen :
       {Eigen::Vector3d(0.0, 0.0, 0.0), Eigen::Vector3d(0.0, 0.0, 1.6),
        Eigen::Vector3d(1.0, 1.0, -2.4), Eigen::Vector3d(-1.0, 0.5, 3.1)}) {
    map.see(seen, wall.data(), 128, 128, 60.0, 5.0);
  }
  constexpr double kProbeM = 0.5;
  const double radius = sim::kDefaultRobotRadiusM;
  int compared = 0;
  int detours = 0;
  for (const Eigen::Vector2d& goal : {Eigen::Vector2d(3.0, 0.2), Eigen::Vector2d(-2.5, 2.0)}) {
    for (double x = -2.0; x <= 2.0; x += 0.37) {
      for (double y = -2.0; y <= 2.0; y += 0.41) {
        const Eigen::Vector3d pose(x, y, 0.3 * x - 0.7 * y);
        std::array<float, kNavPlanDims> plan{};
        map.write_plan(pose, goal, plan.data());
        const NavLocalMap::Field whole = map.field_to(goal, pose.head<2>(), radius, kProbeM + 0.1);
        const double here = whole.distance_m(pose.head<2>());
        const double straight = (goal - pose.head<2>()).norm();
        const bool known = std::isfinite(here);
        for (int k = 0; k < NavLocalMap::kSectors; ++k) {
          const double bearing = pose.z() + k * 2.0 * M_PI / NavLocalMap::kSectors;
          const Eigen::Vector2d probe =
              pose.head<2>() + kProbeM * Eigen::Vector2d(std::cos(bearing), std::sin(bearing));
          const double there = known ? whole.distance_m(probe) : (goal - probe).norm();
          const double gain = std::isfinite(there) ? (known ? here : straight) - there : -kProbeM;
          EXPECT_EQ(plan[k], static_cast<float>(std::clamp(gain / kProbeM, -1.0, 1.0)))
              << "sector " << k << " at (" << x << ", " << y << ")";
        }
        const float detour =
            static_cast<float>(known ? std::clamp((here - straight) / kGoalScaleM, 0.0, 1.0) : 0.0);
        EXPECT_EQ(plan[NavLocalMap::kSectors], detour) << "at (" << x << ", " << y << ")";
        ++compared;
        detours += detour > 0.01f ? 1 : 0;
      }
    }
  }
  EXPECT_GT(compared, 200);
  EXPECT_GT(detours, 20) << "the walls should stand in the way from many of the poses";
}

TEST(NavLocalMap, ItsPlanTurnsRoundTheWallItSawAndGoesStraightWhereItSawNothing) {
  const Eigen::Vector3d pose(0.0, 0.0, 0.0);  // facing +x
  const double wall_x = 0.23 + 1.5;
  const Eigen::Vector2d goal(wall_x + 1.0, 0.0);  // behind the wall
  std::array<float, kNavPlanDims> plan{};
  // nothing seen: the straight line, full gain ahead, full loss behind, no detour
  NavLocalMap blank;
  blank.write_plan(pose, goal, plan.data());
  EXPECT_NEAR(plan[0], 1.0f, 0.05f);
  EXPECT_NEAR(plan[NavLocalMap::kSectors / 2], -1.0f, 0.05f);
  EXPECT_NEAR(plan[NavLocalMap::kSectors / 4], 0.0f, 0.25f);  // to the left: little either way
  EXPECT_FLOAT_EQ(plan[NavLocalMap::kSectors], 0.0f);
  // a wall seen ahead and 30 degrees to either side, from 60 degrees right to 60 degrees left
  // of ahead: the best bearings lead round one of its ends, 45-90 degrees to a side
  NavLocalMap map;
  const auto wall = wall_frame(1.5);
  for (double yaw : {0.0, 0.52, -0.52}) {
    map.see({0.0, 0.0, yaw}, wall.data(), 128, 128, 60.0, 5.0);
  }
  map.write_plan(pose, goal, plan.data());
  const auto best = std::max_element(plan.begin(), plan.begin() + NavLocalMap::kSectors);
  const int sector = static_cast<int>(best - plan.begin());
  EXPECT_TRUE((sector >= 2 && sector <= 4) || (sector >= 12 && sector <= 14)) << sector;
  EXPECT_GT(*best, plan[0] + 0.2f);
  EXPECT_GT(plan[NavLocalMap::kSectors], 0.05f);  // the way is longer than the line
  for (float v : plan) {
    EXPECT_GE(v, -1.0f);
    EXPECT_LE(v, 1.0f);
  }
  // the search that stops past the robot agrees with the whole one where it went
  const NavLocalMap::Field whole = map.field_to(goal, pose.head<2>(), 0.18);
  const NavLocalMap::Field near = map.field_to(goal, pose.head<2>(), 0.18, 0.6);
  const double here = whole.distance_m(pose.head<2>());
  EXPECT_DOUBLE_EQ(near.distance_m(pose.head<2>()), here);
  for (double y = -0.5; y <= 0.5; y += 0.1) {
    EXPECT_DOUBLE_EQ(near.distance_m({0.3, y}), whole.distance_m({0.3, y})) << y;
  }
  EXPECT_TRUE(std::isinf(near.distance_m({-3.0, 0.0})));  // beyond where it stopped
  EXPECT_TRUE(std::isfinite(whole.distance_m({-3.0, 0.0})));
  // the task observation of kPlan is the memory, the map scan and the plan, in that order
  NavMemory memory;
  memory.see(pose, wall.data(), 128, 128, 60.0, 5.0);
  memory.map().write_plan(pose, goal, plan.data());
  std::array<float, kNavMaxTaskDims - kNavTaskDims> task{};
  memory.write_task(NavMemoryKind::kPlan, pose, goal, task.data());
  std::array<float, kNavMapDims> scan{};
  memory.map().write(pose, scan.data());
  EXPECT_TRUE(std::equal(scan.begin(), scan.end(), task.begin() + kNavMemoryDims));
  EXPECT_TRUE(std::equal(plan.begin(), plan.end(), task.begin() + kNavMemoryDims + kNavMapDims));
  EXPECT_EQ(parse_nav_memory("plan"), NavMemoryKind::kPlan);
  EXPECT_EQ(nav_memory_for_task_dims(nav_task_dims(NavMemoryKind::kPlan)), NavMemoryKind::kPlan);
  EXPECT_NE(known_nav_task_dims().find("62 (with memory, map and plan)"), std::string::npos)
      << known_nav_task_dims();
}

TEST(NavEnv, ThePlannerThatKnowsOnlyTheCameraMapReachesGoals) {
  // it explores: worse than the planner on the exact grid, far better than no plan
  NavEnvConfig cfg;
  cfg.depth_size = 64;
  cfg.dynamic_share = 0.0;
  cfg.teacher = NavTeacher::kSeen;
  const NavEvaluation ev = evaluate_nav(nullptr, NavActionGrid(), cfg, 6, kNavValidationSeed);
  EXPECT_GE(ev.success, 0.5) << ev.success;
}

TEST(NavEnv, WithThePlanTheTaskObservationPointsTheWayToTheGoal) {
  NavEnvConfig cfg;
  cfg.depth_size = 64;
  cfg.memory = NavMemoryKind::kPlan;
  ASSERT_EQ(cfg.task_dims(), kNavMaxTaskDims);
  NavEnv env(cfg, 1);
  env.reset(open_room({6, 0}));  // facing the goal across an empty room
  std::vector<float> depth(64 * 64);
  std::vector<float> task(cfg.task_dims(), -9.0f);
  env.observe(depth.data(), task.data());
  const float* plan = task.data() + kNavTaskDims + kNavMemoryDims + kNavMapDims;
  EXPECT_GT(plan[0], 0.9f);                           // ahead: the full 0.5 m gained
  EXPECT_LT(plan[NavLocalMap::kSectors / 2], -0.9f);  // behind: lost
  EXPECT_LT(plan[NavLocalMap::kSectors], 0.05f);      // no detour
  for (float v : task) EXPECT_TRUE(v >= -2.0f && v <= 2.0f) << v;
  // and a policy trained on it loads and decides
  quadnav::testing::TempDir dir;
  NavigationPolicy policy(save_nav(dir.path(), kNavMaxTaskDims), {}, NavActionChoice::kMostLikely);
  EXPECT_TRUE(policy.has_memory());
  std::vector<float> frame(64 * 64, 2.0f);
  NavTaskState s;
  s.goal_world_m = {3, 1};
  const NavDecision d = policy.decide(frame.data(), 64, 64, 60.0, 5.0, s);
  EXPECT_GE(d.action, 0);
  EXPECT_LT(d.action, NavActionGrid().size());
}

TEST(Policies, MemoryPoliciesRememberWithinAnEpisodeAndForgetAcrossOrAJump) {
  quadnav::testing::TempDir dir;
  const std::string path = save_nav(dir.path(), nav_task_dims(NavMemoryKind::kMap));
  NavigationPolicy a(path, {}, NavActionChoice::kMostLikely);
  NavigationPolicy b(path, {}, NavActionChoice::kMostLikely);
  ASSERT_TRUE(a.has_memory());
  std::vector<float> frame(64 * 64, 2.0f);
  NavTaskState s;
  s.goal_world_m = {3, 1};
  s.episode_id = 7;
  // the same episode, walked by both, decides alike
  for (int k = 0; k < 20; ++k) {
    s.pose = {0.02 * k, 0.0, 0.01 * k};
    EXPECT_EQ(a.decide(frame.data(), 64, 64, 60.0, 5.0, s).action,
              b.decide(frame.data(), 64, 64, 60.0, 5.0, s).action);
  }
  // a fresh policy and one whose episode changed must agree: the memory was cleared
  NavigationPolicy fresh(path, {}, NavActionChoice::kMostLikely);
  s.episode_id = 8;
  s.pose = {0.4, 0.0, 0.2};
  EXPECT_EQ(a.decide(frame.data(), 64, 64, 60.0, 5.0, s).action,
            fresh.decide(frame.data(), 64, 64, 60.0, 5.0, s).action);
  // a jump of more than 1 m (the robot was reset) clears it too
  for (int k = 0; k < 5; ++k) {
    s.pose = {0.4 + 0.02 * k, 0.0, 0.2};
    a.decide(frame.data(), 64, 64, 60.0, 5.0, s);
  }
  NavigationPolicy fresh2(path, {}, NavActionChoice::kMostLikely);
  s.pose = {5.0, 5.0, 0.0};
  EXPECT_EQ(a.decide(frame.data(), 64, 64, 60.0, 5.0, s).action,
            fresh2.decide(frame.data(), 64, 64, 60.0, 5.0, s).action);
}

TEST(Policies, TheDeployedPolicyHoldsItsActionsOnceTheRobotStallsAndForgetsOnANewEpisode) {
  quadnav::testing::TempDir dir;
  const std::string path = save_nav(dir.path(), nav_task_dims(NavMemoryKind::kMap));
  NavUnstickConfig hold;
  hold.mode = NavUnstickMode::kHold;
  hold.window = 5;
  hold.hold = 4;
  NavigationPolicy p(path, {}, NavActionChoice::kSample, 1.0, hold);
  NavigationPolicy free_policy(path, {}, NavActionChoice::kSample, 1.0);
  std::vector<float> frame(64 * 64, 2.0f);
  NavTaskState s;
  s.goal_world_m = {3, 1};
  s.episode_id = 7;
  s.pose = {0.5, 0.5, 0.0};  // standing still
  std::vector<int> held;
  std::vector<int> own;
  for (int k = 0; k < 25; ++k) {
    p.reseed(k);
    free_policy.reseed(k);
    held.push_back(p.decide(frame.data(), 64, 64, 60.0, 5.0, s).action);
    own.push_back(free_policy.decide(frame.data(), 64, 64, 60.0, 5.0, s).action);
  }
  // the first six decisions (the window, then the stall's first) are the policy's own draws;
  // from the sixth each is kept for four decisions
  for (int k = 0; k < 6; ++k) EXPECT_EQ(held[k], own[k]) << k;
  for (int k = 5; k < 25; ++k) EXPECT_EQ(held[k], held[5 + (k - 5) / 4 * 4]) << k;
  EXPECT_EQ(p.unstick().stalls(), 1);
  EXPECT_GT(p.unstick().overridden(), 0);  // 25 random draws from 25 actions rarely repeat
  // a new episode starts with nothing held and an empty window: the window's first five
  // decisions are the policy's own draws (kept, the window of the last episode would have the
  // second and later ones held)
  s.episode_id = 8;
  for (int k = 0; k < 5; ++k) {
    p.reseed(99 + k);
    free_policy.reseed(99 + k);
    EXPECT_EQ(p.decide(frame.data(), 64, 64, 60.0, 5.0, s).action,
              free_policy.decide(frame.data(), 64, 64, 60.0, 5.0, s).action)
        << k;
  }
  EXPECT_EQ(p.unstick().stalls(), 0);
  // so does a jump of more than 1 m within an episode (the robot was put elsewhere)
  for (int k = 0; k < 6; ++k) p.decide(frame.data(), 64, 64, 60.0, 5.0, s);
  EXPECT_EQ(p.unstick().stalls(), 1);
  s.pose = {3.0, 0.5, 0.0};
  p.decide(frame.data(), 64, 64, 60.0, 5.0, s);
  EXPECT_EQ(p.unstick().stalls(), 0);
  hold.window = 1;
  EXPECT_THROW(NavigationPolicy(path, {}, NavActionChoice::kSample, 1.0, hold),
               std::invalid_argument);
}

TEST(NavEnv, TheSpeedInputIsTheDisplacementAlongTheHeading) {
  // the displacement along the mean heading over the period between two decisions
  EXPECT_NEAR(nav_speed_input({0, 0, 0}, {0.05, 0, 0}, 0.25), 0.2, 1e-12);
  EXPECT_NEAR(nav_speed_input({1, 1, M_PI / 2}, {1, 0.95, M_PI / 2}, 0.25), -0.2, 1e-12);
  EXPECT_NEAR(nav_speed_input({0, 0, 0}, {0, 0.05, 0}, 0.25), 0.0, 1e-12);  // sway, not speed
  // turning through +-pi: the mean heading is pi, not 0
  EXPECT_NEAR(nav_speed_input({0, 0, M_PI - 0.1}, {-0.05, 0, -M_PI + 0.1}, 0.25), 0.2, 1e-3);
  EXPECT_THROW(nav_speed_input({0, 0, 0}, {0, 0, 0}, 0.0), std::invalid_argument);
  // the environment gives it: 0 at rest, then the box's speed
  NavEnvConfig cfg;
  cfg.depth_size = 64;
  NavEnv env(cfg, 1);
  env.reset(open_room({6, 0}));
  std::vector<float> depth(64 * 64);
  std::vector<float> task(cfg.task_dims());
  env.observe(depth.data(), task.data());
  EXPECT_FLOAT_EQ(task[2], 0.0f);
  const NavActionGrid actions;
  env.step(actions.nearest(0.2, 0.0), actions);
  env.observe(depth.data(), task.data());
  EXPECT_NEAR(task[2], 0.2 / kMaxNavSpeedMps, 0.02);
  env.step(actions.nearest(-0.15, 0.0), actions);
  env.observe(depth.data(), task.data());
  EXPECT_NEAR(task[2], -0.15 / kMaxNavSpeedMps, 0.02);
}

TEST(Policies, SamplingDrawsFromTheDistributionAndIsSeeded) {
  quadnav::testing::TempDir dir;
  const std::string path = save_nav(dir.path(), nav_task_dims(NavMemoryKind::kNone));
  std::vector<float> frame(64 * 64, 2.0f);
  NavTaskState s;
  s.goal_world_m = {3, 1};
  auto draws = [&](NavActionChoice choice, uint64_t seed) {
    NavigationPolicy p(path, PolicyNoise{0.0, 0.0, seed}, choice);
    std::vector<int> out;
    for (int k = 0; k < 40; ++k) out.push_back(p.decide(frame.data(), 64, 64, 60.0, 5.0, s).action);
    return out;
  };
  const auto mode = draws(NavActionChoice::kMostLikely, 1);
  EXPECT_TRUE(std::all_of(mode.begin(), mode.end(), [&](int a) { return a == mode[0]; }));
  const auto sampled = draws(NavActionChoice::kSample, 1);
  EXPECT_EQ(sampled, draws(NavActionChoice::kSample, 1));  // seeded
  // a fresh net is close to uniform over 25 actions: 40 draws are not all one action
  EXPECT_FALSE(std::all_of(sampled.begin(), sampled.end(), [&](int a) { return a == sampled[0]; }));
}

TEST(Policies, ALowerTemperatureDrawsTheMostLikelyActionMoreOften) {
  quadnav::testing::TempDir dir;
  const std::string path = save_nav(dir.path(), nav_task_dims(NavMemoryKind::kNone));
  std::vector<float> frame(64 * 64, 2.0f);
  NavTaskState s;
  s.goal_world_m = {3, 1};
  const int mode = NavigationPolicy(path, {}, NavActionChoice::kMostLikely)
                       .decide(frame.data(), 64, 64, 60.0, 5.0, s)
                       .action;
  auto share_of_mode = [&](double temperature) {
    NavigationPolicy p(path, PolicyNoise{0.0, 0.0, 7}, NavActionChoice::kSample, temperature);
    int hits = 0;
    for (int k = 0; k < 200; ++k)
      hits += p.decide(frame.data(), 64, 64, 60.0, 5.0, s).action == mode;
    return hits / 200.0;
  };
  // a fresh net's logits differ by little, so its own distribution is near uniform over the 25
  // actions, and a tiny temperature leaves only the mode
  EXPECT_LT(share_of_mode(1.0), 0.2);
  EXPECT_EQ(share_of_mode(1e-6), 1.0);
  for (double bad : {0.0, -1.0, std::nan("")}) {
    EXPECT_THROW(NavigationPolicy(path, {}, NavActionChoice::kSample, bad), std::invalid_argument)
        << bad;
  }
}

TEST(Policies, RefuseACheckpointWithATaskSizeTheyDoNotKnow) {
  quadnav::testing::TempDir dir;
  const std::string path = save_nav(dir.path(), 5);
  try {
    NavigationPolicy p(path);
    FAIL() << "a 5-input checkpoint was accepted";
  } catch (const CheckpointError& e) {
    EXPECT_NE(std::string(e.what()).find("5 task inputs"), std::string::npos) << e.what();
  }
  // the size survives the round trip
  EXPECT_EQ(
      NavNet::load(save_nav(dir.path(), nav_task_dims(NavMemoryKind::kPoses))).spec().task_dims,
      nav_task_dims(NavMemoryKind::kPoses));
}

TEST(FootholdCollector, StepsEndAtFrontFootLiftOffAndObjectsUnderFootCollide) {
  const sim::RobotModel model =
      sim::load_urdf(std::string(QUADNAV_ROBOTS_DIR) + "/mini_cheetah.urdf");
  FootholdTrainConfig cfg = foothold_profile("test");
  FootholdCollector collector(cfg, model, 3);
  int collided = 0;
  int kept = 0;
  for (int k = 0; k < 200; ++k) {
    const FootholdStep s = collector.next_step(nullptr, nullptr);
    EXPECT_EQ(s.gray.size(), 64u * 64u);
    for (int i = 0; i < 6; i += 3)
      EXPECT_LE(std::hypot(s.offsets[i], s.offsets[i + 1]), 0.1f + 1e-6f);
    collided += s.collided ? 1 : 0;
    kept += annotate(s, 0, 0, 0).has_value() ? 1 : 0;
  }
  std::printf("200 steps: %d collided, %d kept, %llu falls, %llu episodes\n", collided, kept,
              static_cast<unsigned long long>(collector.falls()),
              static_cast<unsigned long long>(collector.episode()));
  EXPECT_EQ(collided + kept, 200);  // no falls: a fall would also count as collided
  EXPECT_EQ(collector.falls(), 0u);
  EXPECT_GT(collided, 0) << "the straight-path objects never touched the robot";
  EXPECT_GT(kept, 100);
  EXPECT_EQ(collector.steps(), 200u);
}

TEST(Counterfactual, TheTableIsNoAdaptationThenEveryLabelPositionMirrored) {
  const std::vector<double> t = counterfactual_classes();
  ASSERT_EQ(t.size(), 9u * 6u);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(t[static_cast<size_t>(i)], 0.0);
  const auto& p = foothold_label_positions();
  for (size_t c = 1; c < 9; ++c) {
    EXPECT_EQ(t[c * 6 + 0], p[c - 1].x());
    EXPECT_EQ(t[c * 6 + 1], p[c - 1].y());
    EXPECT_EQ(t[c * 6 + 3], p[c - 1].x());
    EXPECT_EQ(t[c * 6 + 4], -p[c - 1].y());
    EXPECT_EQ(t[c * 6 + 2], 0.0);
    EXPECT_EQ(t[c * 6 + 5], 0.0);
    // a sample carrying a class's offsets is trained on that class
    std::array<float, 6> o{};
    for (int i = 0; i < 6; ++i)
      o[static_cast<size_t>(i)] = static_cast<float>(t[c * 6 + static_cast<size_t>(i)]);
    EXPECT_EQ(nearest_class(t, o.data()), static_cast<int>(c));
  }
}

TEST(Counterfactual, LabelsNoAdaptationWhenItStepsFreeElseTheFastestFreeClass) {
  auto outcome = [](bool collided, double speed, bool fell = false) {
    ClassOutcome o;
    o.known = true;
    o.collided = collided;
    o.fell = fell;
    o.forward_speed_mps = speed;
    return o;
  };
  std::vector<ClassOutcome> o = {outcome(false, 0.1), outcome(false, 0.3), outcome(true, 0.4)};
  EXPECT_EQ(counterfactual_label(o), 0);  // free with no adaptation, however slow
  EXPECT_EQ(free_class_mask(o), 0b011u);
  o[0].collided = true;
  EXPECT_EQ(counterfactual_label(o), 1);  // class 2 is faster but collided
  o[2] = outcome(false, 0.4);
  EXPECT_EQ(counterfactual_label(o), 2);
  o[1] = outcome(false, 0.4);
  EXPECT_EQ(counterfactual_label(o), 1);  // a tie goes to the lower index
  o[1].fell = true;
  o[2].known = false;
  EXPECT_EQ(counterfactual_label(o), -1);  // nothing known to step free
  EXPECT_EQ(free_class_mask(o), 0u);
  o = {ClassOutcome{}, outcome(false, 0.3)};
  EXPECT_EQ(counterfactual_label(o), -1);  // class 0's outcome unknown: no label
  EXPECT_EQ(counterfactual_label({}), -1);
}

TEST(Counterfactual, TheNearestRuleTakesTheFreeClassThatMovesTheFeetLeast) {
  const std::vector<double> t = counterfactual_classes();
  // class c is bit c; classes 2, 3, 6, 7 move FR by 25 mm along x, 1, 4, 5, 8 by 75 mm
  EXPECT_EQ(nearest_free_label(0b1'0000'0001u, t), 0);  // no adaptation steps free
  EXPECT_EQ(nearest_free_label(0b1'0001'0010u, t), 1);  // 1, 4, 8: all 75 mm; the lowest
  EXPECT_EQ(nearest_free_label(0b1'0100'0010u, t), 6);  // 6 is 25 mm, 1 and 8 are 75 mm
  EXPECT_EQ(nearest_free_label(0b0'1000'0000u, t), 7);
  EXPECT_EQ(nearest_free_label(0u, t), -1);
  EXPECT_EQ(parse_counterfactual_rule("nearest"), CounterfactualRule::kNearest);
  EXPECT_EQ(to_string(parse_counterfactual_rule("fastest")), "fastest");
  EXPECT_THROW(parse_counterfactual_rule("closest"), std::invalid_argument);
}

TEST(NavTraining, SceneSeedsKeepOutOfTheTestValidationAndEvaluationScenes) {
  uint64_t state = 17;
  int below = 0;
  int above = 0;
  for (int k = 0; k < 200000; ++k) {
    // NavEnv's range: 100000 + [0, 10^6)
    const uint64_t seed = draw_training_scene_seed(state, 100000, 1000000);
    ASSERT_GE(seed, 100000u);
    ASSERT_LT(seed, 1100000u);
    ASSERT_FALSE(seed >= kNavHeldOutSeedFirst && seed < kNavHeldOutSeedEnd) << seed;
    below += seed < kNavHeldOutSeedFirst ? 1 : 0;
    above += seed >= kNavHeldOutSeedEnd ? 1 : 0;
  }
  EXPECT_GT(below, 150000);
  EXPECT_GT(above, 15000);
  // a range of nothing but test seeds and held-out ones still draws (the test seeds kept out)
  for (int k = 0; k < 100; ++k) {
    const uint64_t s = draw_training_scene_seed(state, 2003, 3);
    EXPECT_EQ(s, 2005u);
    const uint64_t h = draw_training_scene_seed(state, 950000, 10);
    EXPECT_GE(h, 950000u);
    EXPECT_LT(h, 950010u);
  }
}

TEST(TrainFoothold, CopiesLostAtEveryLiftOffEndTheRunWithTheReasonInsteadOfCollectingForEver) {
  quadnav::testing::TempDir dir;
  const std::string urdf = std::string(QUADNAV_ROBOTS_DIR) + "/mini_cheetah.urdf";
  FootholdTrainConfig cfg = foothold_profile("test");
  cfg.labels = FootholdLabels::kCounterfactual;
  cfg.net.classes = 9;
  cfg.nominal_class = false;
  cfg.threads = 1;
  cfg.copy_timeout_s = 1e-6;
  try {
    train_foothold(cfg, (dir.path() / "foot").string(), urdf, "test", nullptr, nullptr);
    FAIL() << "a run whose copies were all lost finished";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    // the rig walks one class itself at each lift-off: 8 copies a lift-off were lost
    EXPECT_NE(what.find("lost at 10 lift-offs in a row (80 in all; the last: class "),
              std::string::npos)
        << what;
    EXPECT_NE(what.find("'s copy did not report within 1e-06 s); the 0 samples collected are "
                        "kept in"),
              std::string::npos)
        << what;
  }
  EXPECT_EQ(::waitpid(-1, nullptr, WNOHANG), -1);
  for (double bad : {0.0, -1.0, std::nan("")}) {
    cfg.copy_timeout_s = bad;
    EXPECT_THROW(train_foothold(cfg, (dir.path() / "bad").string(), urdf, "test", nullptr, nullptr),
                 std::invalid_argument)
        << bad;
  }
}

TEST(FootholdCollector, LooseObjectsAreLooseOnStraightPathsAndIndoors) {
  const sim::RobotModel model =
      sim::load_urdf(std::string(QUADNAV_ROBOTS_DIR) + "/mini_cheetah.urdf");
  for (const double indoor : {0.0, 1.0}) {
    for (const bool loose : {false, true}) {
      FootholdTrainConfig cfg = foothold_profile("test");
      cfg.indoor_share = indoor;
      cfg.loose_objects = loose;
      FootholdCollector collector(cfg, model, 5);
      collector.observe();
      int small = 0;
      for (const sim::SceneObject& o : collector.rig().world().scene().objects) {
        if (!o.movable) continue;
        ++small;
        EXPECT_EQ(o.mass_kg > 0.0, loose) << o.name << (indoor > 0 ? " indoors" : " on a path");
      }
      EXPECT_GT(small, 0);
    }
  }
}

TEST(FootholdCollector, IndoorEpisodesWalkGeneratedScenesTowardsTheirGoals) {
  const sim::RobotModel model =
      sim::load_urdf(std::string(QUADNAV_ROBOTS_DIR) + "/mini_cheetah.urdf");
  FootholdTrainConfig cfg = foothold_profile("test");
  cfg.indoor_share = 1.0;
  FootholdCollector collector(cfg, model, 5);
  collector.observe();
  const uint64_t seed = collector.scene_seed();
  EXPECT_GE(seed, kFootholdIndoorSeed);
  EXPECT_LT(seed, kFootholdIndoorSeed + 500000);
  // the planner's heading takes the robot nearer its goal: the geodesic distance shrinks
  const sim::Scene& scene = collector.rig().world().scene();
  const sim::OccupancyGrid grid(scene);
  const sim::GeodesicField field(grid, scene.goal_m);
  const double before = field.distance_m(collector.rig().pose().head<2>());
  ASSERT_TRUE(std::isfinite(before));
  int steps = 0;
  for (; steps < 60; ++steps) {
    const FootholdStep s = collector.next_step(nullptr, nullptr);
    EXPECT_FALSE(s.fell);
    if (s.episode_end) break;
  }
  const double after = field.distance_m(collector.rig().pose().head<2>());
  EXPECT_LT(after, before - 0.5) << "60 steps from " << before << " m to " << after << " m";
  EXPECT_EQ(collector.scene_seed(), seed) << "the episode ended early";
  // the share is a draw per episode: 0 keeps every episode on the straight path
  cfg.indoor_share = 0.0;
  FootholdCollector straight(cfg, model, 5);
  straight.observe();
  EXPECT_GE(straight.scene_seed(), kFootholdTrainSeed);
  EXPECT_LT(straight.scene_seed(), kFootholdTrainSeed + 1000000);
}

}  // namespace

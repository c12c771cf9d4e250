// The RL foothold baseline's parts: the proprioceptive vector the trainer and the service share,
// the reward, the action table, the actor-critic's checkpoint and update, and the rig's state.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "quadnav/perception/foothold_learning.hpp"
#include "quadnav/perception/foothold_rl.hpp"
#include "quadnav/perception/policies.hpp"
#include "test_support.hpp"

namespace {

using namespace quadnav;
using namespace quadnav::perception;

ProprioState standing() {
  ProprioState s;
  for (int leg = 0; leg < 4; ++leg) {
    s.q_rad[3 * leg] = 0.0;
    s.q_rad[3 * leg + 1] = -0.8;
    s.q_rad[3 * leg + 2] = 1.6;
  }
  s.body_height_m = 0.29;
  return s;
}

TEST(Proprio, LaysOutJointsBodyVelocityAndHeightScaled) {
  ProprioState s = standing();
  s.dq_rad_s[4] = 12.0;
  // heading +y (yaw 90 deg) walking forward at 0.3 m/s: body-frame x velocity
  s.world_from_body = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  s.v_world_mps = {0.0, 0.3, 0.05};
  s.body_height_m = 0.34;
  const auto v = proprio_observation(s);
  ASSERT_EQ(v.size(), static_cast<size_t>(kProprioDims));
  EXPECT_FLOAT_EQ(v[1], -0.8f);
  EXPECT_FLOAT_EQ(v[2], 1.6f);
  EXPECT_FLOAT_EQ(v[12 + 4], 1.2f);  // 0.1 dq
  EXPECT_NEAR(v[24], 0.6, 1e-6);     // 2 v_body
  EXPECT_NEAR(v[25], 0.0, 1e-6);
  EXPECT_NEAR(v[26], 0.1, 1e-6);
  EXPECT_NEAR(v[27], 0.5, 1e-6);  // 10 (h - 0.29)
  EXPECT_NEAR(proprio_observation(standing())[27], 0.0, 1e-6);
}

TEST(Proprio, RefusesWhatNoRobotCouldBeInAndSaysWhich) {
  auto message = [](const ProprioState& s) {
    try {
      proprio_observation(s);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  ProprioState s = standing();
  s.q_rad[7] = NAN;
  EXPECT_NE(message(s).find("joint 7 angle"), std::string::npos) << message(s);
  s = standing();
  s.dq_rad_s[3] = 100.0;
  EXPECT_NE(message(s).find("joint 3 velocity"), std::string::npos) << message(s);
  s = standing();
  s.v_world_mps.x() = INFINITY;
  EXPECT_NE(message(s).find("trunk velocity"), std::string::npos) << message(s);
  s = standing();
  s.body_height_m = -0.1;
  EXPECT_NE(message(s).find("body height"), std::string::npos) << message(s);
  s = standing();
  s.world_from_body.coeffs().setZero();
  EXPECT_NE(message(s).find("quaternion"), std::string::npos) << message(s);
  EXPECT_EQ(message(standing()), "accepted");
}

TEST(FootholdRlReward, FollowsTheSpeedAndPenalisesCollisionsAndFalls) {
  FootholdStep step;
  step.forward_speed_mps = 0.3;
  const FootholdRlReward w;
  EXPECT_DOUBLE_EQ(foothold_rl_reward(step, w), 0.0);
  step.forward_speed_mps = 0.2;
  EXPECT_NEAR(foothold_rl_reward(step, w), -0.1, 1e-12);
  step.forward_speed_mps = 0.45;
  EXPECT_NEAR(foothold_rl_reward(step, w), -0.15, 1e-12);
  step.collided = true;
  EXPECT_NEAR(foothold_rl_reward(step, w), -1.15, 1e-12);
  step.fell = true;
  EXPECT_NEAR(foothold_rl_reward(step, w), -6.15, 1e-12);
}

TEST(FootholdRlActions, ZeroThenTheEightLabelPositionsForBothFrontFeet) {
  const auto& t = rl_foothold_actions();
  ASSERT_EQ(t.size(), static_cast<size_t>(6 * kRlFootholdActions));
  for (int i = 0; i < 6; ++i) EXPECT_EQ(t[i], 0.0);
  const auto& labels = foothold_label_positions();
  for (int a = 1; a < kRlFootholdActions; ++a) {
    EXPECT_EQ(t[a * 6 + 0], labels[a - 1].x());
    EXPECT_EQ(t[a * 6 + 1], labels[a - 1].y());
    EXPECT_EQ(t[a * 6 + 3], labels[a - 1].x());
    EXPECT_EQ(t[a * 6 + 4], labels[a - 1].y());
    EXPECT_EQ(t[a * 6 + 2], 0.0);
  }
}

FootholdRlBatch batch_favouring(int good_action, int n, int side) {
  FootholdRlBatch b;
  b.n = n;
  for (int i = 0; i < n; ++i) {
    b.gray.insert(b.gray.end(), static_cast<size_t>(side) * side, static_cast<uint8_t>(i * 7));
    for (int k = 0; k < kProprioDims; ++k) b.proprio.push_back(0.01f * static_cast<float>(k));
    const int a = i % kRlFootholdActions;
    b.actions.push_back(a);
    b.log_prob.push_back(std::log(1.0f / kRlFootholdActions));
    b.advantages.push_back(a == good_action ? 1.0f : -0.2f);
    b.returns.push_back(a == good_action ? 1.0f : -0.2f);
    b.old_values.push_back(0.0f);
  }
  return b;
}

TEST(FootholdRlNet, PpoRaisesTheAdvantagedActionAndTheCheckpointRoundTrips) {
  quadnav::testing::TempDir dir;
  FootholdRlNetSpec spec;
  FootholdRlNet net(spec, 3);
  const FootholdRlBatch b = batch_favouring(4, 72, spec.input_size);
  std::vector<float> before, after, values;
  net.forward(b.gray.data(), b.proprio.data(), 1, &before, &values);
  ASSERT_EQ(before.size(), static_cast<size_t>(kRlFootholdActions));
  ASSERT_EQ(values.size(), 1u);
  PpoConfig c;
  c.minibatch = 24;
  c.learning_rate = 1e-3;
  c.epochs = 8;
  const UpdateStats st = net.ppo_update(b, c, 5);
  EXPECT_GT(st.minibatches, 0);
  net.forward(b.gray.data(), b.proprio.data(), 1, &after, nullptr);
  EXPECT_GT(after[4] - after[0], before[4] - before[0]);

  CheckpointMeta meta;
  meta.profile = "test";
  meta.label_positions = rl_foothold_actions();
  const auto path = (dir.path() / "rl.pt").string();
  net.save(path, meta, false);
  const FootholdRlNet loaded = FootholdRlNet::load(path);
  EXPECT_EQ(loaded.meta().model, "foothold_rl");
  EXPECT_EQ(loaded.meta().extra.at("proprio_dims"), std::to_string(kProprioDims));
  std::vector<float> again;
  loaded.forward(b.gray.data(), b.proprio.data(), 1, &again, nullptr);
  for (int i = 0; i < kRlFootholdActions; ++i) EXPECT_FLOAT_EQ(again[i], after[i]);

  // the service's wrapper: a decision from the table, frames and states it refuses
  RlFootholdPolicy policy(path);
  std::vector<uint8_t> frame(64 * 64, 90);
  const FootholdDecision d = policy.decide(frame.data(), 64, 64, standing());
  ASSERT_GE(d.label, 0);
  ASSERT_LT(d.label, kRlFootholdActions);
  EXPECT_FLOAT_EQ(d.offsets[0], static_cast<float>(rl_foothold_actions()[d.label * 6]));
  EXPECT_THROW(policy.decide(frame.data(), 32, 32, standing()), InputError);
  ProprioState bad = standing();
  bad.dq_rad_s[0] = NAN;
  EXPECT_THROW(policy.decide(frame.data(), 64, 64, bad), InputError);

  // the classifier's checkpoint is not an RL policy
  FootholdNetSpec fs;
  fs.backbone = "small";
  FootholdNet foot(fs, 1);
  CheckpointMeta fm;
  fm.label_positions.assign(24, 0.0);
  foot.save((dir.path() / "foot.pt").string(), fm, false);
  try {
    RlFootholdPolicy wrong((dir.path() / "foot.pt").string());
    ADD_FAILURE() << "a foothold classifier loaded as the RL policy";
  } catch (const CheckpointError& e) {
    EXPECT_NE(std::string(e.what()).find("a 'foothold' checkpoint, but a 'foothold_rl' one"),
              std::string::npos)
        << e.what();
  }
}

// an RL trainer bootstraps a cut episode from the state it ended in: observe_end() shows that
// lift-off without starting the next episode, which the next observe() still does
TEST(FootholdRlEnv, AnEndedEpisodeCanBeObservedWhereItEndedBeforeTheNextBegins) {
  const sim::RobotModel model =
      sim::load_urdf(std::string(QUADNAV_ROBOTS_DIR) + "/mini_cheetah.urdf");
  FootholdTrainConfig fc;
  fc.episode_timeout_s = 2.0;  // a few steps of the straight path
  fc.path_objects = 0;
  FootholdCollector env(fc, model, 11);
  env.observe();
  const uint64_t first = env.episode();
  FootholdStep step;
  for (int k = 0; k < 40 && !step.episode_end; ++k) {
    env.observe();
    step = env.act(FrontOffsets{});
  }
  ASSERT_TRUE(step.episode_end);
  ASSERT_FALSE(step.fell);
  const double x_end = env.rig().pose().x();
  const std::vector<uint8_t> end = env.observe_end();
  EXPECT_EQ(env.episode(), first);
  EXPECT_EQ(env.rig().pose().x(), x_end);
  const auto& in = env.rig().world().config().foothold.intrinsics;
  EXPECT_EQ(end.size(), static_cast<size_t>(in.width) * in.height);
  // the same state renders the same image; the next observe() is a new episode's start
  EXPECT_EQ(env.observe_end(), end);
  env.observe();
  EXPECT_EQ(env.episode(), first + 1);
  EXPECT_LT(env.rig().pose().x(), x_end - 0.1);
}

TEST(FootholdRlEnv, TheRigsProprioceptionIsAcceptedAndStepsCarryTheirSpeed) {
  const sim::RobotModel model =
      sim::load_urdf(std::string(QUADNAV_ROBOTS_DIR) + "/mini_cheetah.urdf");
  FootholdRlTrainConfig c = foothold_rl_profile("test");
  FootholdTrainConfig fc;
  FootholdCollector env(fc, model, 11);
  double speed = 0.0;
  for (int k = 0; k < 40; ++k) {
    env.observe();
    const ProprioState s = rig_proprio_state(env.rig());
    const auto v = proprio_observation(s);  // throws if the rig gave something out of range
    EXPECT_NEAR(s.body_height_m, 0.29, 0.06);
    EXPECT_TRUE(std::isfinite(v[24]));
    const FootholdStep step = env.act(FrontOffsets{});
    EXPECT_GT(step.duration_s, 0.05);
    EXPECT_LT(step.duration_s, 1.0);
    speed += step.forward_speed_mps;
  }
  // the straight-path drive commands 0.3 m/s
  EXPECT_NEAR(speed / 40, c.reward.target_speed_mps, 0.1);
  // held-out scenes: episodes walk the given seeds in turn
  fc.scene_seeds = {2000000, 2001000};
  FootholdCollector held_out(fc, model, 11);
  held_out.observe();
  EXPECT_EQ(held_out.scene_seed(), 2000000u);
  const FootholdRlEval zero = evaluate_foothold_rl(c, model, nullptr, RlEvalArm::kZero, 20, 5);
  EXPECT_EQ(zero.steps, 20);
  EXPECT_GE(zero.collision_free, 0.0);
  EXPECT_LE(zero.collision_free, 1.0);
  EXPECT_THROW(evaluate_foothold_rl(c, model, nullptr, RlEvalArm::kPolicy, 1, 5),
               std::invalid_argument);
  // the supervised classifier as the comparison arm: its own class table
  FootholdNetSpec fs;
  fs.backbone = "small";
  FootholdNet classifier(fs, 4);
  EXPECT_THROW(evaluate_foothold_rl(c, model, nullptr, RlEvalArm::kClassifier, 1, 5, &classifier),
               std::invalid_argument)
      << "a classifier without a class table";
  quadnav::testing::TempDir dir;
  CheckpointMeta fm;
  fm.label_positions = {0.075, 0.05, 0, 0.075, 0.05, 0, -0.075, -0.05, 0, -0.075, -0.05, 0,
                        0.025, 0.05, 0, 0.025, 0.05, 0, 0,      0,     0, 0,      0,     0};
  classifier.save((dir.path() / "c.pt").string(), fm, false);
  const FootholdNet loaded = FootholdNet::load((dir.path() / "c.pt").string());
  EXPECT_EQ(evaluate_foothold_rl(c, model, nullptr, RlEvalArm::kClassifier, 10, 5, &loaded).steps,
            10);
  // a class held whatever the image: class 3 is no offset, so it walks as the zero arm does
  const FootholdRlEval zero10 = evaluate_foothold_rl(c, model, nullptr, RlEvalArm::kZero, 10, 5);
  const FootholdRlEval held =
      evaluate_foothold_rl(c, model, nullptr, RlEvalArm::kFixed, 10, 5, &loaded, 3);
  EXPECT_EQ(held.collision_free, zero10.collision_free);
  EXPECT_EQ(held.mean_reward, zero10.mean_reward);
  EXPECT_EQ(held.changed_share, 0.0);
  EXPECT_GT(evaluate_foothold_rl(c, model, nullptr, RlEvalArm::kRandom, 10, 5).changed_share, 0.5)
      << "random actions hardly ever repeat";
  const FootholdRlEval wide =
      evaluate_foothold_rl(c, model, nullptr, RlEvalArm::kFixed, 10, 5, &loaded, 0);
  EXPECT_NE(wide.mean_speed_mps, zero10.mean_speed_mps) << "class 0's offsets were not applied";
  for (int bad : {-1, 4}) {
    EXPECT_THROW(evaluate_foothold_rl(c, model, nullptr, RlEvalArm::kFixed, 1, 5, &loaded, bad),
                 std::invalid_argument)
        << bad;
  }
  // the counterfactual oracle walks, at each lift-off, a class that steps free when one does:
  // over the same scenes it collides no more often than no adaptation
  FootholdNetSpec cs;
  cs.backbone = "small";
  cs.classes = 9;
  FootholdNet counterfactual(cs, 4);
  CheckpointMeta cm;
  cm.label_positions = counterfactual_classes();
  counterfactual.save((dir.path() / "cf.pt").string(), cm, false);
  const FootholdNet cf = FootholdNet::load((dir.path() / "cf.pt").string());
  const FootholdRlEval zero100 = evaluate_foothold_rl(c, model, nullptr, RlEvalArm::kZero, 100, 5);
  const FootholdRlEval oracle =
      evaluate_foothold_rl(c, model, nullptr, RlEvalArm::kOracle, 100, 5, &cf);
  std::printf("100 decisions: oracle %.3f collision-free, no offset %.3f\n", oracle.collision_free,
              zero100.collision_free);
  EXPECT_GE(oracle.collision_free, zero100.collision_free);
  EXPECT_GT(oracle.changed_share, 0.0) << "the oracle never moved a foot";
  EXPECT_THROW(evaluate_foothold_rl(c, model, nullptr, RlEvalArm::kOracle, 1, 5),
               std::invalid_argument)
      << "the oracle needs a class table";
}

}  // namespace

// The networks: shapes, learning on a tiny batch, PPO on a toy task, checkpoints.

#include <dlfcn.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numeric>
#include <random>
#include <thread>

#include "quadnav/perception/checkpoint_meta.hpp"
#include "quadnav/perception/nav_training.hpp"
#include "quadnav/perception/nets.hpp"
#include "test_support.hpp"

namespace {

using namespace quadnav::perception;
using quadnav::testing::TempDir;

std::vector<float> random_floats(size_t n, uint64_t seed, float lo = 0.1f, float hi = 1.0f) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(lo, hi);
  std::vector<float> v(n);
  for (float& x : v) x = u(rng);
  return v;
}

// OpenBLAS (Debian's libtorch does its matrix products there) keeps its own process-wide
// thread pool that torch::set_num_threads does not size; left at every core, two threads
// running nets at once queued on it and spun (two 0.3 ms nets took 4-9 ms each).
TEST(TorchThreads, SetTorchThreadsAlsoSizesOpenBlasPool) {
  using GetThreads = int (*)();
  const auto openblas_get =
      reinterpret_cast<GetThreads>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
  if (openblas_get == nullptr) GTEST_SKIP() << "libtorch here does not use OpenBLAS";
  set_torch_threads(2);
  EXPECT_EQ(openblas_get(), std::min(2, static_cast<int>(std::thread::hardware_concurrency())));
  set_torch_threads(1);
  EXPECT_EQ(openblas_get(), 1);
  EXPECT_EQ(torch_threads(), 1);
}

// The OpenMP team size is per thread: a thread that sets it runs its nets on that many.
TEST(TorchThreads, ANewThreadThatSetsItRunsOnOne) {
  set_torch_threads(1);
  int inside = -1;
  std::thread t([&] {
    set_torch_threads(1);
    inside = torch_threads();
  });
  t.join();
  EXPECT_EQ(inside, 1);
}

TEST(NavNet, OutputsOneLogitPerActionAndOneValueAtBothInputSizes) {
  for (int side : {128, 64}) {
    NavNetSpec spec;
    spec.depth_size = side;
    spec.actions = 25;
    NavNet net(spec, 1);
    const auto depth = random_floats(3 * side * side, 2);
    const auto task = random_floats(3 * 3, 3);
    std::vector<float> logits;
    std::vector<float> values;
    net.forward(depth.data(), task.data(), 3, &logits, &values);
    EXPECT_EQ(logits.size(), 75u);
    EXPECT_EQ(values.size(), 3u);
    for (float x : logits) EXPECT_TRUE(std::isfinite(x));
  }
}

TEST(NavNet, RejectsAnInputTooSmallForTheEncoder) {
  NavNetSpec spec;
  spec.depth_size = 16;
  EXPECT_THROW(NavNet(spec, 1), std::invalid_argument);
}

TEST(FootholdNet, EveryBackboneGivesOneLogitPerClass) {
  for (const std::string& backbone : foothold_backbones()) {
    FootholdNetSpec spec;
    spec.backbone = backbone;
    spec.classes = 4;
    FootholdNet net(spec, 1);
    std::vector<uint8_t> gray(2 * 64 * 64, 90);
    EXPECT_EQ(net.logits(gray.data(), 2).size(), 8u) << backbone;
  }
  FootholdNetSpec bad;
  bad.backbone = "vgg";
  EXPECT_THROW(FootholdNet(bad, 1), std::invalid_argument);
}

TEST(FootholdNet, OverfitsATinyBatch) {
  FootholdNetSpec spec;
  spec.backbone = "small";
  FootholdNet net(spec, 3);
  // four classes, each a bright square in another quadrant
  std::vector<uint8_t> gray;
  std::vector<int64_t> labels;
  for (int i = 0; i < 16; ++i) {
    const int c = i % 4;
    std::vector<uint8_t> img(64 * 64, 40);
    for (int r = 0; r < 32; ++r)
      for (int k = 0; k < 32; ++k) img[(r + 32 * (c / 2)) * 64 + k + 32 * (c % 2)] = 200;
    img[i] = 0;  // no two images alike
    gray.insert(gray.end(), img.begin(), img.end());
    labels.push_back(c);
  }
  ClassifierTrainConfig tc;
  tc.epochs = 60;
  tc.batch = 8;
  tc.learning_rate = 3e-3;
  const UpdateStats st = net.train(gray, labels, tc, 1);
  EXPECT_GT(st.accuracy, 0.99);
  const auto logits = net.logits(gray.data(), 16);
  int right = 0;
  for (int i = 0; i < 16; ++i) {
    const auto* row = &logits[i * 4];
    right += std::max_element(row, row + 4) - row == labels[i] ? 1 : 0;
  }
  EXPECT_EQ(right, 16) << "eval-mode predictions disagree with training";
}

// The frozen copies the policies decide with give what libtorch gives, to float rounding:
// the navigation net, every foothold backbone (batch norm trained away from its initial
// statistics, so folding it is tested), the RL foothold net.
void expect_same_logits(const std::vector<float>& frozen, const std::vector<float>& torch_out) {
  ASSERT_EQ(frozen.size(), torch_out.size());
  for (size_t i = 0; i < frozen.size(); ++i) {
    EXPECT_NEAR(frozen[i], torch_out[i], 2e-4 * (1.0 + std::abs(torch_out[i]))) << "logit " << i;
  }
}

TEST(FrozenNets, DecideAsTheLibtorchForwardPassDoes) {
  for (int side : {64, 128}) {
    NavNetSpec spec;
    spec.depth_size = side;
    spec.task_dims = 7;
    const NavNet net(spec, 5);
    FrozenNavNet frozen = net.frozen();
    for (uint64_t seed : {1u, 2u}) {
      const auto depth = random_floats(static_cast<size_t>(side) * side, seed, 0.0f, 1.0f);
      const auto task = random_floats(7, seed + 10, -1.0f, 1.0f);
      std::vector<float> logits, values, frozen_logits;
      float value = 0.0f;
      net.forward(depth.data(), task.data(), 1, &logits, &values);
      frozen.forward(depth.data(), task.data(), &frozen_logits, &value);
      SCOPED_TRACE(testing::Message() << "nav, side " << side);
      expect_same_logits(frozen_logits, logits);
      EXPECT_NEAR(value, values.at(0), 2e-4 * (1.0 + std::abs(values[0])));
    }
  }

  std::mt19937_64 rng(9);
  std::uniform_int_distribution<int> level(0, 255);
  std::vector<uint8_t> gray(8 * 64 * 64);
  for (uint8_t& g : gray) g = static_cast<uint8_t>(level(rng));
  std::vector<int64_t> labels{0, 1, 2, 3, 0, 1, 2, 3};
  for (const std::string& backbone : foothold_backbones()) {
    FootholdNetSpec spec;
    spec.backbone = backbone;
    FootholdNet net(spec, 4);
    ClassifierTrainConfig tc;
    tc.epochs = 1;
    tc.batch = 4;
    net.train(gray, labels, tc, 2);  // moves the batch norms' running statistics
    FrozenFootholdNet frozen = net.frozen();
    for (int i = 0; i < 2; ++i) {
      std::vector<float> frozen_logits;
      frozen.forward(gray.data() + i * 64 * 64, &frozen_logits);
      SCOPED_TRACE(testing::Message() << "foothold " << backbone << ", image " << i);
      expect_same_logits(frozen_logits, net.logits(gray.data() + i * 64 * 64, 1));
    }
  }

  const FootholdRlNet rl(FootholdRlNetSpec{}, 6);
  FrozenFootholdRlNet frozen_rl = rl.frozen();
  const auto proprio = random_floats(static_cast<size_t>(rl.spec().proprio_dims), 3, -1.0f, 1.0f);
  std::vector<float> logits, values, frozen_logits;
  float value = 0.0f;
  rl.forward(gray.data(), proprio.data(), 1, &logits, &values);
  frozen_rl.forward(gray.data(), proprio.data(), &frozen_logits, &value);
  SCOPED_TRACE("foothold rl");
  expect_same_logits(frozen_logits, logits);
  EXPECT_NEAR(value, values.at(0), 2e-4 * (1.0 + std::abs(values[0])));
}

TEST(NavNet, BehaviourCloningOverfitsATinyBatch) {
  NavNetSpec spec;
  spec.depth_size = 64;
  spec.actions = 5;
  NavNet net(spec, 4);
  const int n = 20;
  const auto depth = random_floats(static_cast<size_t>(n) * 64 * 64, 5);
  const auto task = random_floats(n * 3, 6, -1.0f, 1.0f);
  std::vector<int64_t> actions(n);
  for (int i = 0; i < n; ++i) actions[i] = i % 5;
  UpdateStats st;
  for (int epoch = 0; epoch < 150 && st.accuracy < 1.0; ++epoch) {
    st = net.bc_update(depth, task, actions, {}, 20, 1e-3, epoch);
  }
  EXPECT_GT(st.accuracy, 0.99);
}

// a contextual bandit: the task input says which of 4 actions pays 1
TEST(NavNet, PpoWithImitationPullsThePolicyTowardsTheExpertAndNeedsItsActions) {
  set_torch_threads(1);
  NavNetSpec spec;
  spec.depth_size = 36;
  spec.actions = 4;
  NavNet net(spec, 3);
  const int n = 64;
  PpoBatch b;
  b.n = n;
  b.depth.assign(static_cast<size_t>(n) * 36 * 36, 0.5f);
  b.task.assign(static_cast<size_t>(n) * 3, 0.1f);
  b.actions.assign(n, 0);
  b.log_prob.assign(n, std::log(0.25f));
  b.advantages.assign(n, 0.0f);  // no reward signal: only the imitation term moves the policy
  b.returns.assign(n, 0.0f);
  b.old_values.assign(n, 0.0f);
  PpoConfig pc;
  pc.epochs = 4;
  pc.minibatch = 32;
  pc.learning_rate = 1e-3;
  pc.entropy_coef = 0.0;
  pc.imitation_coef = 1.0;
  EXPECT_THROW(net.ppo_update(b, pc, 1), std::invalid_argument);  // no expert actions
  b.expert_actions.assign(n, 2);
  UpdateStats st;
  for (int it = 0; it < 10; ++it) st = net.ppo_update(b, pc, it);
  EXPECT_GT(st.accuracy, 0.99);
  std::vector<float> logits;
  net.forward(b.depth.data(), b.task.data(), 1, &logits, nullptr);
  EXPECT_EQ(std::max_element(logits.begin(), logits.end()) - logits.begin(), 2);
}

TEST(NavNet, PpoRaisesTheReturnOnAToyTask) {
  set_torch_threads(1);  // the same sums in whatever order the tests run
  NavNetSpec spec;
  spec.depth_size = 36;
  spec.actions = 4;
  NavNet net(spec, 7);
  std::mt19937_64 rng(8);
  const int n = 256;
  const size_t px = 36 * 36;
  auto mean_reward = [&](PpoBatch* out) {
    PpoBatch b;
    b.n = n;
    b.depth.assign(n * px, 0.5f);
    double total = 0.0;
    for (int i = 0; i < n; ++i) {
      const int good = static_cast<int>(rng() % 4);
      const float t[3] = {good == 0 || good == 2 ? 1.0f : -1.0f, good < 2 ? 1.0f : -1.0f, 0.0f};
      b.task.insert(b.task.end(), t, t + 3);
    }
    std::vector<float> logits;
    std::vector<float> values;
    net.forward(b.depth.data(), b.task.data(), n, &logits, &values);
    for (int i = 0; i < n; ++i) {
      const float* row = &logits[i * 4];
      const float top = *std::max_element(row, row + 4);
      double z = 0;
      for (int a = 0; a < 4; ++a) z += std::exp(row[a] - top);
      double u = std::uniform_real_distribution<double>(0, z)(rng);
      int a = 3;
      for (int k = 0; k < 4; ++k) {
        u -= std::exp(row[k] - top);
        if (u <= 0) {
          a = k;
          break;
        }
      }
      const float* t = &b.task[i * 3];
      const int good = (t[0] > 0 ? (t[1] > 0 ? 0 : 2) : (t[1] > 0 ? 1 : 3));
      const float r = a == good ? 1.0f : 0.0f;
      total += r;
      b.actions.push_back(a);
      b.log_prob.push_back(static_cast<float>(row[a] - top - std::log(z)));
      b.old_values.push_back(values[i]);
      b.advantages.push_back(r - values[i]);
      b.returns.push_back(r);
    }
    if (out) *out = std::move(b);
    return total / n;
  };
  const double before = mean_reward(nullptr);
  PpoConfig pc;
  pc.epochs = 4;
  pc.minibatch = 64;
  // 1e-3 let one action's probability collapse before its reward was found on some machines
  // (seed 7 stalled at 0.78 on an AVX-512 CPU); at 3e-4 seven seeds end at 0.98-1.00
  pc.learning_rate = 3e-4;
  for (int it = 0; it < 40; ++it) {
    PpoBatch b;
    mean_reward(&b);
    net.ppo_update(b, pc, it);
  }
  const double after = mean_reward(nullptr);
  std::printf("toy task mean reward: %.3f before, %.3f after\n", before, after);
  EXPECT_LT(before, 0.45);
  EXPECT_GT(after, 0.8);
}

TEST(Gae, MatchesAHandComputedRollout) {
  // rewards 1, 0, 2; values 0.5, 0.4, 0.3; the episode ends after step 1; bootstrap 1.0
  std::vector<float> adv;
  std::vector<float> ret;
  compute_gae({1, 0, 2}, {0.5f, 0.4f, 0.3f}, {0, 1, 0}, 1.0f, 0.9, 0.5, &adv, &ret);
  const double d2 = 2 + 0.9 * 1.0 - 0.3;  // step 2 bootstraps
  const double d1 = 0 - 0.4;              // step 1 ends the episode
  const double d0 = 1 + 0.9 * 0.4 - 0.5;
  EXPECT_NEAR(adv[2], d2, 1e-6);
  EXPECT_NEAR(adv[1], d1, 1e-6);
  EXPECT_NEAR(adv[0], d0 + 0.9 * 0.5 * d1, 1e-6);
  EXPECT_NEAR(ret[0], adv[0] + 0.5, 1e-6);
}

TEST(Gae, AnEpisodeCutByTheStepLimitBootstrapsFromTheStateItWasCutIn) {
  // as above, but step 1 is a timeout in a state valued 2.0: its target is r + gamma * 2.0,
  // and the trace still stops there (step 0 sees step 1's delta, not step 2's)
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<float> cuts{nan, 2.0f, nan};
  std::vector<float> adv;
  std::vector<float> ret;
  compute_gae({1, 0, 2}, {0.5f, 0.4f, 0.3f}, {0, 1, 0}, 1.0f, 0.9, 0.5, &adv, &ret, &cuts);
  const double d2 = 2 + 0.9 * 1.0 - 0.3;
  const double d1 = 0 + 0.9 * 2.0 - 0.4;  // cut, not ended: the state still had a future
  const double d0 = 1 + 0.9 * 0.4 - 0.5;
  EXPECT_NEAR(adv[2], d2, 1e-6);
  EXPECT_NEAR(adv[1], d1, 1e-6);
  EXPECT_NEAR(adv[0], d0 + 0.9 * 0.5 * d1, 1e-6);
  EXPECT_NEAR(ret[1], adv[1] + 0.4, 1e-6);
  // a NaN cut is an ending: the same as no cuts at all
  const std::vector<float> none(3, nan);
  std::vector<float> adv_none;
  std::vector<float> ret_none;
  compute_gae({1, 0, 2}, {0.5f, 0.4f, 0.3f}, {0, 1, 0}, 1.0f, 0.9, 0.5, &adv_none, &ret_none,
              &none);
  EXPECT_NEAR(adv_none[1], 0 - 0.4, 1e-6);
  EXPECT_THROW(compute_gae({1, 0}, {0.5f, 0.4f}, {0, 1}, 1.0f, 0.9, 0.5, &adv, &ret, &cuts),
               std::invalid_argument);
}

CheckpointMeta nav_meta() {
  CheckpointMeta m;
  m.profile = "test";
  m.git_commit = "abc";
  m.command = "quadnav train nav --profile test";
  const NavActionGrid grid;
  m.label_positions = grid.labels();
  m.extra["note"] = "a\ttab and\na newline";
  return m;
}

TEST(Checkpoint, RoundTripKeepsWeightsAndMetadata) {
  TempDir dir;
  NavNetSpec spec;
  spec.depth_size = 64;
  NavNet net(spec, 11);
  const std::string path = (std::filesystem::path(dir.path()) / "nav.pt").string();
  net.save(path, nav_meta());
  NavNet back = NavNet::load(path);
  EXPECT_EQ(back.meta().profile, "test");
  EXPECT_EQ(back.meta().input_width, 64);
  EXPECT_EQ(back.meta().classes, 25);
  EXPECT_EQ(back.meta().extra.at("note"), "a\ttab and\na newline");
  EXPECT_EQ(back.meta().label_positions, NavActionGrid().labels());
  const auto depth = random_floats(64 * 64, 12);
  const auto task = random_floats(3, 13);
  std::vector<float> a;
  std::vector<float> b;
  net.forward(depth.data(), task.data(), 1, &a, nullptr);
  back.forward(depth.data(), task.data(), 1, &b, nullptr);
  EXPECT_EQ(a, b);

  FootholdNetSpec fs;
  fs.backbone = "small";
  FootholdNet foot(fs, 3);
  CheckpointMeta fm;
  fm.profile = "test";
  fm.label_positions.assign(24, 0.025);
  const std::string fpath = (std::filesystem::path(dir.path()) / "foot.pt").string();
  foot.save(fpath, fm, false);
  FootholdNet fback = FootholdNet::load(fpath);
  std::vector<uint8_t> gray(64 * 64, 77);
  EXPECT_EQ(foot.logits(gray.data(), 1), fback.logits(gray.data(), 1));
  EXPECT_EQ(fback.meta().backbone, "small");
}

TEST(Checkpoint, MissingCorruptOrWrongKindIsAClearError) {
  TempDir dir;
  const std::filesystem::path d(dir.path());
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const CheckpointError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message([&] { NavNet::load((d / "none.pt").string()); }).find("no such checkpoint"),
            std::string::npos);

  NavNetSpec spec;
  spec.depth_size = 64;
  NavNet net(spec, 1);
  const std::string path = (d / "nav.pt").string();
  net.save(path, nav_meta());
  // truncated: what a kill during a copy leaves
  std::filesystem::copy_file(path, d / "cut.pt");
  std::filesystem::resize_file(d / "cut.pt", std::filesystem::file_size(path) / 2);
  const std::string cut = message([&] { NavNet::load((d / "cut.pt").string()); });
  EXPECT_NE(cut.find("cut.pt"), std::string::npos) << cut;
  EXPECT_NE(cut.find("corrupt"), std::string::npos) << cut;
  // a navigation checkpoint where a foothold one is needed
  const std::string kind = message([&] { FootholdNet::load(path); });
  EXPECT_NE(kind.find("'nav' checkpoint, but a 'foothold' one"), std::string::npos) << kind;
  // not a checkpoint at all
  std::ofstream(d / "text.pt") << "hello";
  EXPECT_NE(message([&] { NavNet::load((d / "text.pt").string()); }).find("text.pt"),
            std::string::npos);
}

TEST(CheckpointMeta, DecodeRejectsUnknownKeysAndOtherVersions) {
  CheckpointMeta m = nav_meta();
  m.model = "nav";
  m.classes = 25;
  const std::string text = encode_meta(m);
  EXPECT_EQ(decode_meta(text, "x").command, m.command);
  EXPECT_THROW(decode_meta(text + "surprise\t1\n", "x"), CheckpointError);
  EXPECT_THROW(decode_meta("meta_version\t99\n", "x"), CheckpointError);
  EXPECT_THROW(decode_meta("model\tnav\n", "x"), CheckpointError);
  // a label position or input scale that is not a finite number (strtod reads nan and inf)
  for (const std::string bad : {"nan", "inf", "-inf", "1e999"}) {
    std::string labels = text;
    const std::string key = "label_positions\t";
    const size_t at = labels.find(key);
    ASSERT_NE(at, std::string::npos);
    labels.insert(at + key.size(), bad + ",");
    try {
      decode_meta(labels, "x");
      ADD_FAILURE() << bad << " was read as a label position";
    } catch (const CheckpointError& e) {
      EXPECT_NE(std::string(e.what()).find("'label_positions' is not a finite number: '" + bad),
                std::string::npos)
          << e.what();
    }
    std::string scale = text;
    const size_t s_at = scale.find("input_scale\t");
    ASSERT_NE(s_at, std::string::npos);
    scale.replace(s_at, scale.find('\n', s_at) - s_at, "input_scale\t" + bad);
    EXPECT_THROW(decode_meta(scale, "x"), CheckpointError) << bad;
  }
  CheckpointMeta short_table = m;
  short_table.label_positions.resize(10);
  EXPECT_THROW(require_meta(short_table, "x", "nav"), CheckpointError);
}

}  // namespace

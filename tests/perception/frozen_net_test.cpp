// The frozen nets' layers against direct loops written from their definitions.
#include "quadnav/perception/frozen_net.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

namespace quadnav::perception {
namespace {

std::vector<float> random_values(size_t n, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<float> v(n);
  for (float& x : v) x = u(rng);
  return v;
}

FrozenConv random_conv(int in, int out, int kernel, int stride, int pad, bool relu,
                       std::mt19937& rng) {
  FrozenConv c;
  c.in = in;
  c.out = out;
  c.kernel = kernel;
  c.stride = stride;
  c.pad = pad;
  c.relu = relu;
  c.weight = random_values(static_cast<size_t>(out) * in * kernel * kernel, rng);
  c.bias = random_values(static_cast<size_t>(out), rng);
  return c;
}

struct Image {
  int c = 0, h = 0, w = 0;
  std::vector<float> v;
  float at(int ch, int y, int x) const { return v[(static_cast<size_t>(ch) * h + y) * w + x]; }
};

// the definition: a sum over the kernel window, zero outside the input
Image direct_conv(const FrozenConv& k, const Image& x) {
  Image y;
  y.c = k.out;
  y.h = (x.h + 2 * k.pad - k.kernel) / k.stride + 1;
  y.w = (x.w + 2 * k.pad - k.kernel) / k.stride + 1;
  y.v.resize(static_cast<size_t>(y.c) * y.h * y.w);
  for (int o = 0; o < k.out; ++o) {
    for (int oy = 0; oy < y.h; ++oy) {
      for (int ox = 0; ox < y.w; ++ox) {
        double s = k.bias[o];
        for (int i = 0; i < k.in; ++i) {
          for (int ky = 0; ky < k.kernel; ++ky) {
            for (int kx = 0; kx < k.kernel; ++kx) {
              const int iy = oy * k.stride - k.pad + ky, ix = ox * k.stride - k.pad + kx;
              if (iy < 0 || iy >= x.h || ix < 0 || ix >= x.w) continue;
              s += static_cast<double>(
                       k.weight[((static_cast<size_t>(o) * k.in + i) * k.kernel + ky) * k.kernel +
                                kx]) *
                   x.at(i, iy, ix);
            }
          }
        }
        y.v[(static_cast<size_t>(o) * y.h + oy) * y.w + ox] =
            static_cast<float>(k.relu ? std::max(s, 0.0) : s);
      }
    }
  }
  return y;
}

Image run(FrozenFeatures& f, const Image& x) {
  Image y;
  y.v = f.forward(x.v.data(), x.c, x.h, x.w, &y.c, &y.h, &y.w);
  return y;
}

void expect_near(const Image& a, const Image& b) {
  ASSERT_EQ(a.c, b.c);
  ASSERT_EQ(a.h, b.h);
  ASSERT_EQ(a.w, b.w);
  ASSERT_EQ(a.v.size(), b.v.size());
  for (size_t i = 0; i < a.v.size(); ++i) {
    ASSERT_NEAR(a.v[i], b.v[i], 1e-4f * (1.0f + std::abs(b.v[i]))) << "element " << i;
  }
}

Image random_image(int c, int h, int w, std::mt19937& rng) {
  Image x{c, h, w, random_values(static_cast<size_t>(c) * h * w, rng)};
  return x;
}

TEST(FrozenNet, ConvolutionsAreTheirDefinitionForEveryKernelStrideAndPadding) {
  std::mt19937 rng(7);
  struct Case {
    int in, out, kernel, stride, pad, side;
    bool relu;
  };
  // the nav encoder's three, the small backbone's, ResNet's stem and its 1x1 shortcuts
  const Case cases[] = {{1, 32, 8, 4, 2, 64, true}, {32, 64, 4, 2, 1, 16, true},
                        {64, 64, 3, 1, 0, 8, true}, {1, 16, 3, 2, 1, 64, false},
                        {1, 8, 7, 2, 3, 20, false}, {8, 16, 1, 2, 0, 9, false},
                        {8, 16, 1, 1, 0, 5, true},  {3, 4, 3, 1, 1, 1, false}};
  for (const Case& k : cases) {
    SCOPED_TRACE(testing::Message() << k.in << "->" << k.out << " kernel " << k.kernel << " stride "
                                    << k.stride << " pad " << k.pad);
    const FrozenConv conv = random_conv(k.in, k.out, k.kernel, k.stride, k.pad, k.relu, rng);
    const Image x = random_image(k.in, k.side, k.side, rng);
    FrozenFeatures f;
    f.add_conv(conv);
    expect_near(run(f, x), direct_conv(conv, x));
    // and again: the buffers it keeps between calls carry nothing over
    const Image x2 = random_image(k.in, k.side, k.side, rng);
    expect_near(run(f, x2), direct_conv(conv, x2));
  }
}

TEST(FrozenNet, MaxPoolResidualBlocksAndAveragePoolAreTheirDefinitions) {
  std::mt19937 rng(11);
  const FrozenConv stem = random_conv(1, 4, 3, 1, 1, true, rng);
  const FrozenConv a1 = random_conv(4, 4, 3, 1, 1, true, rng);
  const FrozenConv a2 = random_conv(4, 4, 3, 1, 1, false, rng);
  const FrozenConv b1 = random_conv(4, 6, 3, 2, 1, true, rng);
  const FrozenConv b2 = random_conv(6, 6, 3, 1, 1, false, rng);
  const FrozenConv bd = random_conv(4, 6, 1, 2, 0, false, rng);
  FrozenFeatures f;
  f.add_conv(stem);
  f.add_max_pool();
  f.add_residual(a1, a2, std::nullopt);
  f.add_residual(b1, b2, bd);
  f.add_global_avg_pool();
  const Image x = random_image(1, 13, 11, rng);

  Image y = direct_conv(stem, x);
  Image pooled{y.c, (y.h - 1) / 2 + 1, (y.w - 1) / 2 + 1, {}};
  for (int c = 0; c < y.c; ++c) {
    for (int oy = 0; oy < pooled.h; ++oy) {
      for (int ox = 0; ox < pooled.w; ++ox) {
        float m = -std::numeric_limits<float>::infinity();
        for (int iy = 2 * oy - 1; iy <= 2 * oy + 1; ++iy) {
          for (int ix = 2 * ox - 1; ix <= 2 * ox + 1; ++ix) {
            if (iy >= 0 && iy < y.h && ix >= 0 && ix < y.w) m = std::max(m, y.at(c, iy, ix));
          }
        }
        pooled.v.push_back(m);
      }
    }
  }
  auto block = [](const FrozenConv& c1, const FrozenConv& c2, const FrozenConv* down,
                  const Image& in) {
    Image out = direct_conv(c2, direct_conv(c1, in));
    const Image sc = down ? direct_conv(*down, in) : in;
    for (size_t i = 0; i < out.v.size(); ++i) out.v[i] = std::max(out.v[i] + sc.v[i], 0.0f);
    return out;
  };
  const Image r = block(b1, b2, &bd, block(a1, a2, nullptr, pooled));
  Image mean{r.c, 1, 1, {}};
  for (int c = 0; c < r.c; ++c) {
    double s = 0.0;
    for (int i = 0; i < r.h * r.w; ++i) s += r.v[static_cast<size_t>(c) * r.h * r.w + i];
    mean.v.push_back(static_cast<float>(s / (r.h * r.w)));
  }
  expect_near(run(f, x), mean);
}

TEST(FrozenNet, NavNetIsItsLayersInOrder) {
  std::mt19937 rng(3);
  FrozenNavNet net;
  net.depth_size = 8;
  net.task_dims = 3;
  const FrozenConv conv = random_conv(1, 2, 3, 2, 1, true, rng);  // 2 x 4 x 4 = 32 features
  net.encoder.add_conv(conv);
  auto linear = [&](int in, int out, bool relu) {
    FrozenLinear l;
    l.in = in;
    l.out = out;
    l.relu = relu;
    l.weight = random_values(static_cast<size_t>(in) * out, rng);
    l.bias = random_values(static_cast<size_t>(out), rng);
    return l;
  };
  net.task1 = linear(3, 5, true);
  net.task2 = linear(5, 4, true);
  net.merge1 = linear(36, 6, true);
  net.merge2 = linear(6, 6, true);
  net.pi = linear(6, 3, false);
  net.v = linear(6, 1, false);
  const Image depth = random_image(1, 8, 8, rng);
  const std::vector<float> task = random_values(3, rng);
  std::vector<float> logits;
  float value = 0.0f;
  net.forward(depth.v.data(), task.data(), &logits, &value);

  auto apply = [](const FrozenLinear& l, const std::vector<float>& x) {
    std::vector<float> y(static_cast<size_t>(l.out));
    for (int o = 0; o < l.out; ++o) {
      double s = l.bias[o];
      for (int i = 0; i < l.in; ++i) s += static_cast<double>(l.weight[o * l.in + i]) * x[i];
      y[o] = static_cast<float>(l.relu ? std::max(s, 0.0) : s);
    }
    return y;
  };
  std::vector<float> merged = direct_conv(conv, depth).v;
  const std::vector<float> t = apply(net.task2, apply(net.task1, task));
  merged.insert(merged.end(), t.begin(), t.end());
  const std::vector<float> h = apply(net.merge2, apply(net.merge1, merged));
  const std::vector<float> want = apply(net.pi, h);
  ASSERT_EQ(logits.size(), want.size());
  for (size_t i = 0; i < want.size(); ++i) EXPECT_NEAR(logits[i], want[i], 1e-4f);
  EXPECT_NEAR(value, apply(net.v, h)[0], 1e-4f);
}

TEST(FrozenNet, ShapesThatDoNotFitAreRefusedByName) {
  std::mt19937 rng(5);
  FrozenConv bad = random_conv(2, 3, 3, 1, 1, false, rng);
  bad.weight.pop_back();
  FrozenFeatures f;
  EXPECT_THROW(f.add_conv(bad), std::invalid_argument);
  try {
    check_layer(bad, "conv1");
    FAIL() << "a short weight array passed";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("conv1"), std::string::npos) << e.what();
  }
  // a shortcut-less block must keep its shape
  EXPECT_THROW(f.add_residual(random_conv(2, 3, 3, 1, 1, true, rng),
                              random_conv(3, 3, 3, 1, 1, false, rng), std::nullopt),
               std::invalid_argument);

  f.add_conv(random_conv(2, 3, 5, 1, 0, false, rng));
  const Image x = random_image(2, 4, 4, rng);  // smaller than the kernel
  int c = 0, h = 0, w = 0;
  EXPECT_THROW(f.forward(x.v.data(), 2, 4, 4, &c, &h, &w), std::invalid_argument);
  const Image wrong = random_image(1, 8, 8, rng);  // one channel, the layer takes two
  EXPECT_THROW(f.forward(wrong.v.data(), 1, 8, 8, &c, &h, &w), std::invalid_argument);

  FrozenLinear l;
  l.in = 4;
  l.out = 2;
  l.weight.resize(7);
  l.bias.resize(2);
  EXPECT_THROW(check_layer(l, "fc"), std::invalid_argument);
}

}  // namespace
}  // namespace quadnav::perception

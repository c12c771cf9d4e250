// bench_perception: inference speed of both networks. For now: a bare forward at batch 1 (the
// service's case) and at the training batch sizes, and the training environment's step costs.

#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <vector>

#include "quadnav/perception/nav_env.hpp"
#include "quadnav/perception/nets.hpp"

namespace {
using namespace quadnav;
using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app("bench_perception: network inference latency");
  int threads = 2;
  app.add_option("--threads", threads);
  CLI11_PARSE(app, argc, argv);
  perception::set_torch_threads(threads);
  for (int side : {64, 128}) {
    perception::NavNetSpec s;
    s.depth_size = side;
    perception::NavNet net(s, 1);
    for (int b : {1, 8, 64}) {
      std::vector<float> d(static_cast<size_t>(b) * side * side, 0.5f), t(b * 3, 0.1f), lg, v;
      net.forward(d.data(), t.data(), b, &lg, &v);
      const auto t0 = Clock::now();
      for (int i = 0; i < 20; ++i) net.forward(d.data(), t.data(), b, &lg, &v);
      std::printf("nav side %d batch %d: %.3f ms/forward\n", side, b, ms_since(t0) / 20);
    }
  }
  for (const char* bb : {"resnet34", "resnet18", "small"}) {
    perception::FootholdNetSpec s;
    s.backbone = bb;
    perception::FootholdNet net(s, 1);
    std::vector<uint8_t> g(64 * 64, 100);
    net.logits(g.data(), 1);
    const auto t0 = Clock::now();
    for (int i = 0; i < 20; ++i) net.logits(g.data(), 1);
    std::printf("foothold %s: %.3f ms/forward\n", bb, ms_since(t0) / 20);
  }
  perception::NavEnvConfig ec;
  ec.depth_size = 64;
  perception::NavEnv env(ec, 1);
  auto t0 = Clock::now();
  env.reset();
  std::printf("env reset %.1f ms\n", ms_since(t0));
  perception::NavActionGrid g;
  std::vector<float> d(64 * 64), t(3);
  t0 = Clock::now();
  for (int i = 0; i < 200; ++i) env.observe(d.data(), t.data());
  std::printf("observe %.3f ms\n", ms_since(t0) / 200);
  t0 = Clock::now();
  for (int i = 0; i < 200; ++i) env.step(g.nearest(0.3, 0.1), g);
  std::printf("step %.3f ms\n", ms_since(t0) / 200);
  t0 = Clock::now();
  for (int i = 0; i < 200; ++i) env.expert(g);
  std::printf("expert %.3f ms\n", ms_since(t0) / 200);
  t0 = Clock::now();
  for (int i = 0; i < 5; ++i) env.reset();
  std::printf("reset %.1f ms\n", ms_since(t0) / 5);
  return 0;
}

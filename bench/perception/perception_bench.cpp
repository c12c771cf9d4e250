// bench_perception: inference latency of both networks, as a bare forward in this process
// (libtorch's, and the frozen copy the policies decide with) and through perception_service
// over loopback DDS (frame published -> command received), in the same run, with 1 and 2
// threads. Writes bench-results/perception.json.
//
// Pairs measured: the paper's nets (the 128 px depth policy and ResNet34) and the quick
// profile's (64 px depth policy and the small CNN). Weights are freshly initialised: latency
// does not depend on training.

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>
#include <vector>

#include <fmt/chrono.h>
#include <fmt/format.h>

#include "quadnav/perception/nav_env.hpp"
#include "quadnav/perception/nets.hpp"
#include "quadnav/services/dds.hpp"
#include "quadnav/services/dds_config.hpp"
#include "quadnav/services/domain_lock.hpp"
#include "quadnav/services/logging.hpp"
#include "quadnav/services/shutdown.hpp"

namespace {
using namespace quadnav;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

struct Pair {
  std::string name;
  int depth_size;
  std::string backbone;
};

void write_models(const Pair& pair, const fs::path& dir) {
  perception::NavNetSpec ns;
  ns.depth_size = pair.depth_size;
  // the paper's net is reactive; the quick profile's remembers, draws the camera's map and
  // plans over it, which the service computes per frame and the bare forward does not
  ns.task_dims = perception::nav_task_dims(pair.name == "paper" ? perception::NavMemoryKind::kNone
                                                                : perception::NavMemoryKind::kPlan);
  perception::NavNet nav(ns, 1);
  perception::CheckpointMeta m;
  m.profile = "bench";
  m.label_positions = perception::NavActionGrid().labels();
  nav.save((dir / "nav.pt").string(), m, false);
  perception::FootholdNetSpec fs_;
  fs_.backbone = pair.backbone;
  perception::FootholdNet foot(fs_, 2);
  perception::CheckpointMeta fm;
  fm.profile = "bench";
  fm.label_positions.assign(24, 0.0);
  foot.save((dir / "foot.pt").string(), fm, false);
}

struct Raw {
  double nav_p50 = 0, foot_p50 = 0;
  double nav_frozen_p50 = 0, foot_frozen_p50 = 0;  ///< raw_forward: the frozen copies too
};

// back to back: libtorch's forward, then the frozen copy the policies decide with
Raw raw_forward(const fs::path& dir, int threads, int iterations) {
  perception::set_torch_threads(threads);
  perception::NavNet nav = perception::NavNet::load((dir / "nav.pt").string());
  perception::FootholdNet foot = perception::FootholdNet::load((dir / "foot.pt").string());
  perception::FrozenNavNet nav_frozen = nav.frozen();
  perception::FrozenFootholdNet foot_frozen = foot.frozen();
  const int s = nav.spec().depth_size;
  std::vector<float> depth(static_cast<size_t>(s) * s, 0.6f);
  std::vector<float> task(static_cast<size_t>(nav.spec().task_dims), 0.1f);
  std::vector<uint8_t> gray(64 * 64, 100);
  std::vector<float> logits;
  std::vector<double> a, b, fa, fb;
  for (int i = 0; i < iterations + 5; ++i) {
    auto t0 = Clock::now();
    nav.forward(depth.data(), task.data(), 1, &logits, nullptr);
    if (i >= 5) a.push_back(ms_since(t0));
    t0 = Clock::now();
    foot.logits(gray.data(), 1);
    if (i >= 5) b.push_back(ms_since(t0));
  }
  for (int i = 0; i < iterations + 5; ++i) {
    auto t0 = Clock::now();
    nav_frozen.forward(depth.data(), task.data(), &logits, nullptr);
    if (i >= 5) fa.push_back(ms_since(t0));
    t0 = Clock::now();
    foot_frozen.forward(gray.data(), &logits);
    if (i >= 5) fb.push_back(ms_since(t0));
  }
  return {percentile(a, 0.5), percentile(b, 0.5), percentile(fa, 0.5), percentile(fb, 0.5)};
}

// the frozen forwards (what the service decides with) on the service's schedule: both nets at
// once, one thread each, one forward per period. A forward after 100 ms of idle runs on cold
// caches (and, on a shared machine, on a core another process just had), which a back-to-back
// loop never sees; this is the reference the service's overhead is measured against.
Raw paced_forward(const fs::path& dir, int threads, int iterations, double rate_hz) {
  perception::set_torch_threads(threads);
  perception::FrozenNavNet nav = perception::NavNet::load((dir / "nav.pt").string()).frozen();
  perception::FrozenFootholdNet foot =
      perception::FootholdNet::load((dir / "foot.pt").string()).frozen();
  const int s = nav.depth_size;
  const auto period = std::chrono::duration<double>(1.0 / rate_hz);
  const auto start = Clock::now() + std::chrono::milliseconds(50);
  std::vector<double> a, b;
  std::thread nav_thread([&] {
    perception::set_torch_threads(threads);  // the OpenMP team size is per thread
    std::vector<float> depth(static_cast<size_t>(s) * s, 0.6f);
    std::vector<float> task(static_cast<size_t>(nav.task_dims), 0.1f);
    std::vector<float> logits;
    for (int i = 0; i < iterations + 5; ++i) {
      std::this_thread::sleep_until(start + i * period);
      const auto t0 = Clock::now();
      nav.forward(depth.data(), task.data(), &logits, nullptr);
      if (i >= 5) a.push_back(ms_since(t0));
    }
  });
  std::vector<uint8_t> gray(64 * 64, 100);
  std::vector<float> logits;
  for (int i = 0; i < iterations + 5; ++i) {
    std::this_thread::sleep_until(start + i * period);
    const auto t0 = Clock::now();
    foot.forward(gray.data(), &logits);
    if (i >= 5) b.push_back(ms_since(t0));
  }
  nav_thread.join();
  return {percentile(a, 0.5), percentile(b, 0.5)};
}

// "navigation inference: N calls, p50 X ms" from the service's log: its forward, as it timed it
double logged_p50(const std::string& log, const std::string& net) {
  std::ifstream in(log);
  std::string line;
  double p50 = 0.0;
  const std::string key = net + " inference: ";
  while (std::getline(in, line)) {
    const auto k = line.find(key);
    const auto q = line.find("p50 ", k == std::string::npos ? 0 : k);
    if (k != std::string::npos && q != std::string::npos) p50 = std::atof(line.c_str() + q + 4);
  }
  return p50;
}

struct Service {
  double nav_p50 = 0, nav_p99 = 0, foot_p50 = 0, foot_p99 = 0;
  double nav_inside_p50 = 0, foot_inside_p50 = 0;  ///< the forward as the service timed it
  int answered_nav = 0, answered_foot = 0, sent = 0;
};

// publishes both frames together at `rate_hz` and times each answer, as the robot's cameras would
Service through_service(const fs::path& bin, const fs::path& dir, const std::string& dds_config,
                        int threads, uint32_t domain, int frames, double rate_hz, int foothold_nice,
                        bool nav_only = false) {
  const auto cfg = dir / fmt::format("perception-{}.yaml", threads);
  std::ofstream(cfg) << "nav_model: " << (dir / "nav.pt").string()
                     << "\nfoothold_model: " << (dir / "foot.pt").string()
                     << "\nrate_hz: 200\nstats_period_s: 3600\nthreads_per_net: " << threads
                     << "\nfoothold_enabled: " << (nav_only ? "false" : "true")
                     << "\nfoothold_nice: " << foothold_nice << "\n";
  const std::string log = (dir / fmt::format("perception-{}.log", threads)).string();
  const pid_t pid = fork();
  if (pid == 0) {
    // dies with this program, which holds the domain claim the service relies on
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    services::Shutdown::restore_signal_mask();
    std::FILE* out = std::fopen(log.c_str(), "w");
    if (out != nullptr) {
      dup2(fileno(out), STDOUT_FILENO);
      dup2(fileno(out), STDERR_FILENO);
    }
    const std::string exe = (bin / "perception_service").string();
    const std::string dom = std::to_string(domain);
    const std::string c = cfg.string();
    execl(exe.c_str(), exe.c_str(), "--domain", dom.c_str(), "--dds-config", dds_config.c_str(),
          "--config", c.c_str(), "--log-level", "info", static_cast<char*>(nullptr));
    _exit(127);
  }
  services::Logger logger = services::make_logger("bench_perception", spdlog::level::warn);
  services::RejectLog rejects(logger);
  services::Participant p(domain, services::resolve_dds_config(dds_config));
  services::Topic<msg::DepthFrame> depth_t(p);
  services::Topic<msg::GrayFrame> gray_t(p);
  services::Topic<msg::StateEstimate> est_t(p);
  services::Topic<msg::NavGoal> goal_t(p);
  services::Topic<msg::ComCommand> com_t(p);
  services::Topic<msg::FootholdOffset> off_t(p);
  const services::HeaderStamp stamp{"bench", nullptr};
  services::Writer<msg::DepthFrame> depth_w(p, depth_t, stamp);
  services::Writer<msg::GrayFrame> gray_w(p, gray_t, stamp);
  services::Writer<msg::StateEstimate> est_w(p, est_t, stamp);
  services::Writer<msg::NavGoal> goal_w(p, goal_t, stamp);
  services::Reader<msg::ComCommand> com_r(p, com_t, &rejects);
  services::Reader<msg::FootholdOffset> off_r(p, off_t, &rejects);
  msg::NavGoal goal{};
  goal.goal_world_m[0] = 3.0;
  msg::StateEstimate est{};
  est.quat_world_body[0] = 1.0;
  auto depth = std::make_unique<msg::DepthFrame>();
  depth->width = depth->height = 128;
  depth->fov_y_deg = 60;
  depth->min_range_m = 0.5f;
  depth->max_range_m = 5.0f;
  std::fill(depth->depth_m, depth->depth_m + 128 * 128, 2.0f);
  auto gray = std::make_unique<msg::GrayFrame>();
  gray->width = gray->height = 64;
  gray->fov_y_deg = 80;
  std::fill(gray->pixels, gray->pixels + 64 * 64, uint8_t{100});

  Service r;
  std::vector<double> nav_ms, foot_ms;
  msg::ComCommand c{};
  msg::FootholdOffset o{};
  // warm-up until both answer (the service may still be loading and matching)
  uint64_t id = 0;
  const auto deadline = Clock::now() + std::chrono::seconds(30);
  bool warm = false;
  while (!warm && Clock::now() < deadline) {
    goal_w.publish(goal);
    est_w.publish(est);
    depth->frame_id = gray->frame_id = ++id;
    depth_w.publish(*depth);
    gray_w.publish(*gray);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    bool a = false, b = nav_only;
    while (com_r.take(c)) a |= c.source_frame_id == id;
    while (off_r.take(o)) b |= o.source_frame_id == id;
    warm = a && b;
  }
  if (!warm) {
    kill(pid, SIGTERM);
    waitpid(pid, nullptr, 0);
    throw std::runtime_error("perception_service did not answer within 30 s; see " + log);
  }
  services::WaitSet answers(p);
  answers.attach(com_r);
  answers.attach(off_r);
  const auto period = std::chrono::duration<double>(1.0 / rate_hz);
  for (int k = 0; k < frames; ++k) {
    const auto start = Clock::now();
    ++id;
    depth->frame_id = gray->frame_id = id;
    est_w.publish(est);
    depth_w.publish(*depth);
    gray_w.publish(*gray);
    ++r.sent;
    bool got_nav = false, got_foot = nav_only;
    while ((!got_nav || !got_foot) && Clock::now() - start < period) {
      while (com_r.take(c)) {
        if (c.source_frame_id == id && !got_nav) {
          got_nav = true;
          nav_ms.push_back(ms_since(start));
        }
      }
      while (off_r.take(o)) {
        if (o.source_frame_id == id && !got_foot) {
          got_foot = true;
          foot_ms.push_back(ms_since(start));
        }
      }
      // block, not poll: a polling loop would take a core from the service it is timing
      if (!got_nav || !got_foot) answers.wait(std::chrono::milliseconds(5));
    }
    std::this_thread::sleep_until(start + period);
  }
  kill(pid, SIGTERM);
  waitpid(pid, nullptr, 0);
  r.answered_nav = static_cast<int>(nav_ms.size());
  r.answered_foot = static_cast<int>(foot_ms.size());
  r.nav_p50 = percentile(nav_ms, 0.5);
  r.nav_p99 = percentile(nav_ms, 0.99);
  r.foot_p50 = percentile(foot_ms, 0.5);
  r.foot_p99 = percentile(foot_ms, 0.99);
  r.nav_inside_p50 = logged_p50(log, "navigation");
  r.foot_inside_p50 = logged_p50(log, "foothold");
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app(
      "bench_perception: network latency bare and through perception_service; writes JSON.",
      "bench_perception");
  std::string out_path = "bench-results/perception.json";
  int frames = 100;
  double rate_hz = 10.0;
  uint32_t domain = 208;
  bool quick_only = false;
  std::string dds_config = "loopback";
  int foothold_nice = 10;  // perception_service's default
  app.add_option("--out", out_path, "JSON result file");
  app.add_option("--foothold-nice", foothold_nice,
                 "perception_service's foothold_nice: the foothold thread's nice value")
      ->check(CLI::Range(0, 19));
  app.add_option("--frames", frames, "frame pairs per service run")->check(CLI::Range(10, 100000));
  app.add_option("--rate", rate_hz, "frame pairs per second")->check(CLI::Range(1.0, 100.0));
  app.add_option("--domain", domain, "DDS domain of the service runs")->check(CLI::Range(0, 232));
  app.add_flag("--quick-only", quick_only, "skip the paper's nets (ResNet34 is slow)");
  app.add_option("--dds-config", dds_config,
                 "DDS configuration of the bench and the service: loopback (default), shm "
                 "(needs iox-roudi) or a Cyclone XML file");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  const auto claims = services::claim_domains_or_explain("bench_perception", domain, 1);
  if (!claims) return 2;
  services::Shutdown::install();
  try {
    std::error_code ec;
    const auto bin = fs::read_symlink("/proc/self/exe", ec).parent_path();
    const auto work =
        fs::temp_directory_path() / fmt::format("quadnav-bench-perception-{}", getpid());
    std::vector<Pair> pairs{{"quick", 64, "small"}};
    if (!quick_only) pairs.insert(pairs.begin(), Pair{"paper", 128, "resnet34"});
    std::string rows;
    double worst_ratio = 0.0;
    for (const Pair& pair : pairs) {
      const fs::path dir = work / pair.name;
      fs::create_directories(dir);
      write_models(pair, dir);
      for (int threads : {1, 2}) {
        std::cerr << fmt::format("bench_perception: {} nets, {} thread(s): bare forward\n",
                                 pair.name, threads);
        const Raw hot = raw_forward(dir, threads, frames);
        std::cerr << fmt::format(
            "bench_perception: {} nets, {} thread(s): bare forward on the service's schedule\n",
            pair.name, threads);
        const Raw raw = paced_forward(dir, threads, frames, rate_hz);
        std::cerr << fmt::format("bench_perception: {} nets, {} thread(s): through the service\n",
                                 pair.name, threads);
        const Service s =
            through_service(bin, dir, dds_config, threads, domain, frames, rate_hz, foothold_nice);
        const double nav_ratio = raw.nav_p50 > 0 ? s.nav_p50 / raw.nav_p50 : 0.0;
        const double foot_ratio = raw.foot_p50 > 0 ? s.foot_p50 / raw.foot_p50 : 0.0;
        if (pair.name == "paper") worst_ratio = std::max({worst_ratio, nav_ratio, foot_ratio});
        rows += fmt::format(
            "{}    {{\"nets\": \"{}\", \"depth_px\": {}, \"foothold_backbone\": \"{}\", "
            "\"threads\": {},\n"
            "     \"nav_hot_p50_ms\": {:.3f}, \"nav_raw_p50_ms\": {:.3f}, "
            "\"nav_service_forward_p50_ms\": {:.3f}, \"nav_service_p50_ms\": {:.3f}, "
            "\"nav_service_p99_ms\": {:.3f}, \"nav_service_over_raw\": {:.2f},\n"
            "     \"foothold_hot_p50_ms\": {:.3f}, \"foothold_raw_p50_ms\": {:.3f}, "
            "\"foothold_service_forward_p50_ms\": {:.3f}, \"foothold_service_p50_ms\": {:.3f}, "
            "\"foothold_service_p99_ms\": {:.3f}, \"foothold_service_over_raw\": {:.2f},\n"
            "     \"nav_frozen_hot_p50_ms\": {:.3f}, \"nav_frozen_over_libtorch\": {:.2f}, "
            "\"foothold_frozen_hot_p50_ms\": {:.3f}, \"foothold_frozen_over_libtorch\": {:.2f},\n"
            "     \"frames_sent\": {}, \"nav_answered\": {}, \"foothold_answered\": {}}}",
            rows.empty() ? "" : ",\n", pair.name, pair.depth_size, pair.backbone, threads,
            hot.nav_p50, raw.nav_p50, s.nav_inside_p50, s.nav_p50, s.nav_p99, nav_ratio,
            hot.foot_p50, raw.foot_p50, s.foot_inside_p50, s.foot_p50, s.foot_p99, foot_ratio,
            hot.nav_frozen_p50, hot.nav_p50 > 0 ? hot.nav_frozen_p50 / hot.nav_p50 : 0.0,
            hot.foot_frozen_p50, hot.foot_p50 > 0 ? hot.foot_frozen_p50 / hot.foot_p50 : 0.0,
            s.sent, s.answered_nav, s.answered_foot);
      }
    }
    // the navigation net alone in the service: what the second policy's thread costs the first
    std::string alone;
    {
      const Pair quick{"quick", 64, "small"};
      const fs::path dir = work / "alone";
      fs::create_directories(dir);
      write_models(quick, dir);
      std::cerr << "bench_perception: quick navigation net alone through the service\n";
      const Raw hot = raw_forward(dir, 1, frames);
      const Service s =
          through_service(bin, dir, dds_config, 1, domain, frames, rate_hz, foothold_nice, true);
      alone = fmt::format(
          "{{\"nav_hot_p50_ms\": {:.3f}, \"nav_service_forward_p50_ms\": {:.3f}, "
          "\"nav_service_p50_ms\": {:.3f}, \"nav_service_p99_ms\": {:.3f}, "
          "\"nav_service_over_its_forward\": {:.2f}}}",
          hot.nav_p50, s.nav_inside_p50, s.nav_p50, s.nav_p99,
          s.nav_inside_p50 > 0 ? s.nav_p50 / s.nav_inside_p50 : 0.0);
    }
    fs::remove_all(work, ec);
    const std::string json = fmt::format(
        "{{\n  \"bench\": \"perception\",\n  \"date\": \"{:%Y-%m-%dT%H:%M:%SZ}\",\n"
        "  \"command\": \"build/bin/bench_perception --frames {} --rate {}{}{}{}\",\n"
        "  \"dds_config\": \"{}\",\n"
        "  \"foothold_nice\": {},\n"
        "  \"service_over_raw\": {:.2f},\n"
        "  \"service_over_raw_means\": \"worst p50 ratio of the paper's nets: time from "
        "publishing a frame to receiving its answer, over the bare forward run on the service's "
        "schedule (both nets at once, one forward per frame period) in this process, as the "
        "service runs it: the frozen copy (frozen_net.hpp). *_hot_*: libtorch's forward back to "
        "back; *_frozen_hot_*: the frozen copy back to back, *_frozen_over_libtorch the ratio "
        "of the two; *_service_forward_*: the forward as the service timed it\",\n"
        "  \"runs\": [\n{}\n  ],\n"
        "  \"quick_nav_alone\": {},\n"
        "  \"reference\": \"Ren et al. 2023: 12 ms (navigation) and 8 ms (foothold) on a TITAN X, "
        "47 ms "
        "and 36 ms on a Jetson TX2\",\n"
        "  \"target\": \"service_over_raw <= 1.2\"\n}}\n",
        fmt::gmtime(std::time(nullptr)), frames, rate_hz, quick_only ? " --quick-only" : "",
        dds_config == "loopback" ? "" : " --dds-config " + dds_config,
        foothold_nice != 10 ? fmt::format(" --foothold-nice {}", foothold_nice) : std::string(),
        dds_config, foothold_nice, worst_ratio, rows, alone);
    const fs::path out(out_path);
    if (out.has_parent_path()) fs::create_directories(out.parent_path());
    std::ofstream(out) << json;
    std::cout << json;
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "bench_perception: " << e.what() << "\n";
    return 1;
  }
}

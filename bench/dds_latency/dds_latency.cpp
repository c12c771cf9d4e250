// bench_dds_latency: the lockstep round trip through quadnav's DDS wrappers against Cyclone's
// own ddsperf, at the same sample size, in the same run.
//
// Four measurements, each one-way latency = round trip / 2 (ddsperf's definition):
//   ours lockstep      ping -> pong -> next ping, back to back, as the lockstep sim runs
//   ddsperf lockstep   `ddsperf ping size S waitset` against `ddsperf pong waitset`
//   ours paced         one ping every 2 ms (500 Hz wall time), as the real-time mode runs
//   ddsperf paced      `ddsperf ping 500Hz size S waitset`
// Our sample is a msg::GrayFrame with all 16384 pixels (a 16 KiB payload plus the header);
// ddsperf is given the same serialized size. Both sides are separate processes on loopback,
// reliable, keep-last-1, woken by a waitset. Statistics are taken per 1 s window (as ddsperf
// prints them) and the median over windows is reported, the first window skipped as warm-up.

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <regex>
#include <thread>

#include <fmt/chrono.h>
#include <fmt/format.h>

#include "quadnav/services/dds.hpp"
#include "quadnav/services/dds_config.hpp"
#include "quadnav/services/domain_lock.hpp"
#include "quadnav/services/logging.hpp"
#include "quadnav/services/service_app.hpp"
#include "quadnav/services/shutdown.hpp"

namespace {

using namespace quadnav;
using namespace quadnav::services;

constexpr const char* kPingTopic = "bench/ping";
constexpr const char* kPongTopic = "bench/pong";

struct Percentiles {
  double p50_us = 0;
  double p99_us = 0;
  size_t samples = 0;
};

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

double median(std::vector<double> v) { return percentile(std::move(v), 0.5); }

// per-window p50/p99, then the median over windows; the first window is warm-up
Percentiles summarise_windows(const std::vector<std::pair<double, double>>& windows,
                              size_t samples) {
  std::vector<double> p50, p99;
  for (size_t i = 1; i < windows.size(); ++i) {
    p50.push_back(windows[i].first);
    p99.push_back(windows[i].second);
  }
  return {median(p50), median(p99), samples};
}

std::unique_ptr<msg::GrayFrame> full_frame() {
  auto f = std::make_unique<msg::GrayFrame>();
  f->width = 128;
  f->height = 128;
  f->fov_y_deg = 60.0f;
  for (size_t i = 0; i < sizeof(f->pixels); ++i) f->pixels[i] = static_cast<uint8_t>(i * 31);
  return f;
}

// the answering side: a separate process, like the controller answering the sim
int run_pong(uint32_t domain) {
  Shutdown& shutdown = Shutdown::install();
  Logger log = make_logger("pong", spdlog::level::warn);
  RejectLog rejects(log);
  Participant p(domain, loopback_dds_config());
  Topic<msg::GrayFrame> ping_topic(p, kPingTopic);
  Topic<msg::GrayFrame> pong_topic(p, kPongTopic);
  Reader<msg::GrayFrame> reader(p, ping_topic, &rejects, QosProfile::kCommand);
  Writer<msg::GrayFrame> writer(p, pong_topic, HeaderStamp{"pong", nullptr}, QosProfile::kCommand);
  GuardCondition guard(p);
  shutdown.on_request([&] { guard.trigger(); });
  WaitSet ws(p);
  ws.attach(reader);
  ws.attach(guard);
  auto frame = std::make_unique<msg::GrayFrame>();
  while (!shutdown.requested()) {
    ws.wait(std::chrono::seconds(1));
    while (reader.take(*frame)) writer.publish(*frame);
  }
  shutdown.clear_wakeups();
  return 0;
}

struct Ping {
  Ping(uint32_t domain)
      : participant(domain, loopback_dds_config()),
        ping_topic(participant, kPingTopic),
        pong_topic(participant, kPongTopic),
        writer(participant, ping_topic, HeaderStamp{"ping", nullptr}, QosProfile::kCommand),
        reader(participant, pong_topic, &rejects, QosProfile::kCommand),
        waitset(participant),
        frame(full_frame()),
        answer(std::make_unique<msg::GrayFrame>()) {
    waitset.attach(reader);
  }

  // one round trip; the one-way latency in microseconds, or a negative value on timeout
  double round_trip(uint64_t id) {
    frame->frame_id = id;
    const int64_t t0 = Clock::steady_ns();
    writer.publish(*frame);
    for (;;) {
      if (waitset.wait(std::chrono::seconds(2)) == 0) return -1.0;
      while (reader.take(*answer)) {
        if (answer->frame_id == id)
          return static_cast<double>(Clock::steady_ns() - t0) * 1e-3 / 2.0;
      }
    }
  }

  // runs for `seconds`, one round trip per `period` (zero: back to back)
  Percentiles run(double seconds, std::chrono::nanoseconds period) {
    std::vector<std::pair<double, double>> windows;
    std::vector<double> window;
    size_t total = 0;
    uint64_t id = 1'000'000 * static_cast<uint64_t>(period.count() > 0 ? 2 : 1);
    const int64_t start = Clock::steady_ns();
    int64_t window_start = start;
    auto next = std::chrono::steady_clock::now();
    while (Clock::steady_ns() - start < static_cast<int64_t>(seconds * 1e9)) {
      if (period.count() > 0) {
        next += period;
        std::this_thread::sleep_until(next);
      }
      const double us = round_trip(++id);
      if (us < 0) throw std::runtime_error("the pong process stopped answering");
      window.push_back(us);
      ++total;
      if (Clock::steady_ns() - window_start >= 1'000'000'000) {
        windows.emplace_back(percentile(window, 0.5), percentile(window, 0.99));
        window.clear();
        window_start = Clock::steady_ns();
      }
    }
    return summarise_windows(windows, total);
  }

  Logger log = make_logger("ping", spdlog::level::warn);
  RejectLog rejects{log};
  Participant participant;
  Topic<msg::GrayFrame> ping_topic;
  Topic<msg::GrayFrame> pong_topic;
  Writer<msg::GrayFrame> writer;
  Reader<msg::GrayFrame> reader;
  WaitSet waitset;
  std::unique_ptr<msg::GrayFrame> frame;
  std::unique_ptr<msg::GrayFrame> answer;
};

pid_t spawn(const std::vector<std::string>& args, bool quiet) {
  std::vector<std::string> copy = args;
  std::vector<char*> argv;
  for (auto& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    // dies with this program, which holds the domain claim the service relies on
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    Shutdown::restore_signal_mask();
    if (quiet) {
      std::FILE* null = std::fopen("/dev/null", "w");
      if (null != nullptr) dup2(fileno(null), STDOUT_FILENO);
    }
    execvp(argv[0], argv.data());
    std::perror(argv[0]);
    _exit(127);
  }
  return pid;
}

void stop(pid_t pid) {
  if (pid <= 0) return;
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
}

// runs `ddsperf ping` against a `ddsperf pong` and reads its per-second statistics
Percentiles run_ddsperf(uint32_t domain, double seconds, int rate_hz, size_t size) {
  const std::string dom = std::to_string(domain);
  const pid_t pong = spawn({"ddsperf", "-i", dom, "pong", "waitset"}, true);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  std::string cmd = fmt::format("ddsperf -i {} -D {} ping {}size {} waitset 2>&1", dom,
                                static_cast<int>(seconds + 1.0),
                                rate_hz > 0 ? fmt::format("{}Hz ", rate_hz) : "", size);
  std::FILE* out = popen(cmd.c_str(), "r");
  if (out == nullptr) {
    stop(pong);
    throw std::runtime_error("cannot run ddsperf");
  }
  static const std::regex re(
      R"(size (\d+) mean .* 50% ([0-9.]+)us 90% [0-9.]+us 99% ([0-9.]+)us .* cnt (\d+))");
  std::vector<std::pair<double, double>> windows;
  size_t total = 0;
  std::array<char, 1024> line{};
  while (std::fgets(line.data(), line.size(), out) != nullptr) {
    std::cmatch m;
    if (std::regex_search(line.data(), m, re)) {
      windows.emplace_back(std::stod(m[2]), std::stod(m[3]));
      total += std::stoul(m[4]);
    }
  }
  const int rc = pclose(out);
  stop(pong);
  if (windows.size() < 2) {
    throw std::runtime_error(
        fmt::format("ddsperf gave {} statistics lines (exit {}); is "
                    "cyclonedds-tools installed?",
                    windows.size(), rc));
  }
  return summarise_windows(windows, total);
}

Percentiles run_ours(uint32_t domain, double seconds, std::chrono::nanoseconds period) {
  std::error_code ec;
  const std::string self = std::filesystem::read_symlink("/proc/self/exe", ec).string();
  const pid_t pong = spawn({self, "--domain", std::to_string(domain), "pong"}, false);
  try {
    Ping ping(domain);
    const int64_t t0 = Clock::steady_ns();
    while (ping.writer.matched() < 1 || ping.reader.matched() < 1) {
      if (Clock::steady_ns() - t0 > 10'000'000'000)
        throw std::runtime_error("the pong process never matched");
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    const Percentiles result = ping.run(seconds, period);
    stop(pong);
    return result;
  } catch (...) {
    stop(pong);
    throw;
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app(
      "bench_dds_latency: lockstep and 500 Hz round trips through quadnav's DDS wrappers "
      "against ddsperf at the same sample size; writes JSON.",
      "bench_dds_latency");
  std::string out_path = "bench-results/dds_latency.json";
  double seconds = 5.0;
  uint32_t domain = 201;
  app.add_option("--out", out_path, "JSON result file");
  app.add_option("--seconds", seconds, "duration of each of the four runs")
      ->check(CLI::Range(2.0, 600.0));
  app.add_option("--domain", domain, "first of the two DDS domains used")
      ->check(CLI::Range(0, 231));
  CLI::App* pong_cmd =
      app.add_subcommand("pong", "the answering process (started by the bench itself)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (pong_cmd->parsed()) return run_pong(domain);
  // the pings' domain and ddsperf's, this machine's alone while the bench runs
  const auto claims = services::claim_domains_or_explain("bench_dds_latency", domain, 2);
  if (!claims) return 2;
  Shutdown::install();

  // ddsperf reads its configuration from the environment: the same loopback one as ours
  setenv("CYCLONEDDS_URI", loopback_dds_config().c_str(), 1);
  const size_t size = sizeof(msg::GrayFrame{}.pixels) + 64;  // payload + header, serialized
  const auto period = std::chrono::nanoseconds(2'000'000);
  try {
    std::cerr << "bench_dds_latency: ours, lockstep (" << seconds << " s)\n";
    const Percentiles ours = run_ours(domain, seconds, std::chrono::nanoseconds(0));
    std::cerr << "bench_dds_latency: ddsperf, lockstep\n";
    const Percentiles ref = run_ddsperf(domain + 1, seconds, 0, size);
    std::cerr << "bench_dds_latency: ours, 500 Hz\n";
    const Percentiles ours_paced = run_ours(domain, seconds, period);
    std::cerr << "bench_dds_latency: ddsperf, 500 Hz\n";
    const Percentiles ref_paced = run_ddsperf(domain + 1, seconds, 500, size);

    const std::time_t now = std::time(nullptr);
    const std::string json = fmt::format(
        "{{\n"
        "  \"bench\": \"dds_latency\",\n"
        "  \"date\": \"{:%Y-%m-%dT%H:%M:%SZ}\",\n"
        "  \"command\": \"build/bin/bench_dds_latency --seconds {}\",\n"
        "  \"sample_bytes\": {},\n"
        "  \"latency\": \"one-way = round trip / 2, median over 1 s windows of each window's "
        "percentile\",\n"
        "  \"ours_p50_us\": {:.2f},\n  \"ours_p99_us\": {:.2f},\n  \"ours_samples\": {},\n"
        "  \"ddsperf_p50_us\": {:.2f},\n  \"ddsperf_p99_us\": {:.2f},\n  \"ddsperf_samples\": {},\n"
        "  \"ratio_p50\": {:.3f},\n  \"ratio_p99\": {:.3f},\n"
        "  \"paced_ours_p50_us\": {:.2f},\n  \"paced_ours_p99_us\": {:.2f},\n"
        "  \"paced_ddsperf_p50_us\": {:.2f},\n  \"paced_ddsperf_p99_us\": {:.2f},\n"
        "  \"paced_ratio_p50\": {:.3f},\n"
        "  \"target\": \"ratio_p50 <= 1.5 and paced_ratio_p50 <= 1.5\"\n"
        "}}\n",
        fmt::gmtime(now), seconds, size, ours.p50_us, ours.p99_us, ours.samples, ref.p50_us,
        ref.p99_us, ref.samples, ours.p50_us / ref.p50_us, ours.p99_us / ref.p99_us,
        ours_paced.p50_us, ours_paced.p99_us, ref_paced.p50_us, ref_paced.p99_us,
        ours_paced.p50_us / ref_paced.p50_us);
    const std::filesystem::path out(out_path);
    if (out.has_parent_path()) std::filesystem::create_directories(out.parent_path());
    std::ofstream(out) << json;
    std::cout << json;
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "bench_dds_latency: " << e.what() << "\n";
    return 1;
  }
}

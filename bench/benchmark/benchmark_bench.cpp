// bench_benchmark: how fast the full stack runs episodes. Runs `quadnav bench` on the same
// episodes with 1 and with 2 workers (episodes per minute, and their ratio), and reports the
// full stack's real-time factor in lockstep (sim time over wall time inside episodes) with the
// quick profile's foothold net and with the paper's ResNet34 (latency only: its weights are
// fresh, so its success is not measured here). Writes bench-results/benchmark.json.

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <utility>
#include <vector>

#include <fmt/chrono.h>
#include <fmt/format.h>

#include "quadnav/perception/nets.hpp"
#include "quadnav/services/record_file.hpp"
#include "records.pb.h"

namespace {
namespace fs = std::filesystem;
using namespace quadnav;

struct Run {
  double wall_s = 0.0;
  double cpu_s = 0.0;  ///< user + system of quadnav bench and every process it waited for
  int episodes = 0;
  double sim_s = 0.0;
  double episode_wall_s = 0.0;
  int success = 0;
  // the foothold-front episodes alone: the loop with the foothold net in it
  double foothold_sim_s = 0.0;
  double foothold_wall_s = 0.0;
  std::map<uint32_t, std::pair<double, double>> by_worker;  ///< sim s, wall s in its episodes
  /// The sets' rates inside their episodes, summed: the throughput of a long run, where
  /// start-up, the scenes written before, the report after and the last episode's wait weigh
  /// nothing.
  double in_episode_rate() const {
    double rate = 0.0;
    for (const auto& [worker, t] : by_worker) rate += t.second > 0 ? t.first / t.second : 0.0;
    return rate;
  }
};

Run bench(const fs::path& quadnav, const fs::path& out, int workers, int episodes,
          const std::string& seeds, const fs::path& models, uint32_t domain,
          const std::string& dds_config) {
  fs::remove_all(out);
  std::vector<std::string> args{quadnav.string(), "bench",
                                "--suite",        "ablation-cameras",
                                "--episodes",     std::to_string(episodes),
                                "--workers",      std::to_string(workers),
                                "--seeds",        seeds,
                                "--out",          out.string(),
                                "--first-domain", std::to_string(domain),
                                "--dds-config",   dds_config};
  if (!models.empty()) args.insert(args.end(), {"--models", models.string()});
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string log = (out.parent_path() / (out.filename().string() + ".log")).string();
    std::FILE* f = std::fopen(log.c_str(), "w");
    if (f != nullptr) {
      dup2(fileno(f), STDOUT_FILENO);
      dup2(fileno(f), STDERR_FILENO);
    }
    execv(argv[0], argv.data());
    _exit(127);
  }
  int status = 0;
  rusage usage{};
  wait4(pid, &status, 0, &usage);
  Run r;
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  auto seconds = [](const timeval& t) { return static_cast<double>(t.tv_sec) + t.tv_usec * 1e-6; };
  r.cpu_s = seconds(usage.ru_utime) + seconds(usage.ru_stime);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    throw std::runtime_error(
        fmt::format("quadnav bench with {} worker(s) failed (exit {}); see {}.log", workers,
                    WEXITSTATUS(status), out.string()));
  }
  for (const auto& e : records::read_all<records::EpisodeRecord>((out / "episodes.qnrec").string(),
                                                                 records::kEpisodes)) {
    ++r.episodes;
    r.sim_s += e.duration_s();
    r.episode_wall_s += e.wall_s();
    r.success += e.outcome() == "success" ? 1 : 0;
    r.by_worker[e.worker()].first += e.duration_s();
    r.by_worker[e.worker()].second += e.wall_s();
    if (e.policy() == "foothold-front") {
      r.foothold_sim_s += e.duration_s();
      r.foothold_wall_s += e.wall_s();
    }
  }
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("bench_benchmark: episodes per minute with 1 and 2 workers, full-stack RTF; JSON.",
               "bench_benchmark");
  std::string out_path = "bench-results/benchmark.json";
  int episodes = 8;  // 4 a side moved the rate by a third between identical runs
  std::string seeds = "1003";
  uint32_t domain = 120;
  app.add_option("--out", out_path, "JSON result file");
  app.add_option("--episodes", episodes, "episodes per policy (2 policies)")
      ->check(CLI::Range(1, 1000));
  app.add_option("--seeds", seeds, "scene seed of the episodes (a training seed)");
  app.add_option("--domain", domain, "first DDS domain")->check(CLI::Range(0, 200));
  std::string dds_config = "loopback";
  app.add_option("--dds-config", dds_config,
                 "loopback or a Cyclone XML file, for every process of the runs (quadnav "
                 "bench refuses shared memory: docs/runtime.md)");
  bool skip_resnet34 = false;
  app.add_flag("--skip-resnet34", skip_resnet34,
               "leave out the third run (one worker with the paper's ResNet34)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    std::error_code ec;
    const fs::path bin = fs::read_symlink("/proc/self/exe", ec).parent_path();
    const fs::path quadnav = bin / "quadnav";
    const fs::path work =
        fs::temp_directory_path() / fmt::format("quadnav-bench-episodes-{}", getpid());
    fs::create_directories(work);
    std::cerr << "bench_benchmark: 1 worker\n";
    const Run one = bench(quadnav, work / "w1", 1, episodes, seeds, {}, domain, dds_config);
    std::cerr << "bench_benchmark: 2 workers\n";
    const Run two = bench(quadnav, work / "w2", 2, episodes, seeds, {}, domain + 4, dds_config);
    // the paper's ResNet34 in place of the quick foothold net, for its cost in the loop
    const fs::path models = work / "resnet34";
    fs::create_directories(models);
    fs::copy_file(bin.parent_path() / "share" / "quadnav" / "models" / "nav_policy.pt",
                  models / "nav_policy.pt", fs::copy_options::overwrite_existing);
    perception::FootholdNetSpec spec;
    spec.backbone = "resnet34";
    perception::CheckpointMeta meta;
    meta.profile = "bench";
    meta.label_positions.assign(24, 0.0);
    perception::FootholdNet(spec, 1).save((models / "foothold_policy.pt").string(), meta, false);
    Run r34;
    if (!skip_resnet34) {
      std::cerr << "bench_benchmark: 1 worker with ResNet34\n";
      r34 = bench(quadnav, work / "r34", 1, episodes, seeds, models, domain + 8, dds_config);
    }
    fs::remove_all(work, ec);
    auto per_min = [](const Run& r) { return r.wall_s > 0 ? 60.0 * r.episodes / r.wall_s : 0.0; };
    // the real-time factor of the full stack: foothold-front episodes only, since front-only
    // runs no foothold net and would dilute the backbone's cost by half
    auto rtf = [](const Run& r) {
      return r.foothold_wall_s > 0 ? r.foothold_sim_s / r.foothold_wall_s : 0.0;
    };
    auto rtf_all = [](const Run& r) {
      return r.episode_wall_s > 0 ? r.sim_s / r.episode_wall_s : 0.0;
    };
    const std::string shipped_backbone =
        perception::FootholdNet::load(
            (bin.parent_path() / "share" / "quadnav" / "models" / "foothold_policy.pt").string())
            .meta()
            .backbone;
    // how long episodes walk differs between runs (their outcomes do): simulated seconds per
    // wall second is the throughput that does not depend on it
    auto sim_rate = [](const Run& r) { return r.wall_s > 0 ? r.sim_s / r.wall_s : 0.0; };
    auto cpu_rate = [](const Run& r) { return r.sim_s > 0 ? r.cpu_s / r.sim_s : 0.0; };
    const std::string json = fmt::format(
        "{{\n  \"bench\": \"benchmark\",\n  \"date\": \"{:%Y-%m-%dT%H:%M:%SZ}\",\n"
        "  \"command\": \"build/bin/bench_benchmark --episodes {} --seeds {} --dds-config {}{}\",\n"
        "  \"dds_config\": \"{}\",\n"
        "  \"episodes_per_min_1\": {:.2f},\n  \"episodes_per_min_2\": {:.2f},\n"
        "  \"speedup_2_over_1\": {:.2f},\n"
        "  \"sim_s_per_wall_s_1\": {:.2f},\n  \"sim_s_per_wall_s_2\": {:.2f},\n"
        "  \"sim_speedup_2_over_1\": {:.2f},\n"
        "  \"sim_s_per_wall_s_in_episodes_1\": {:.2f},\n"
        "  \"sim_s_per_wall_s_in_episodes_2\": {:.2f},\n"
        "  \"sim_speedup_in_episodes\": {:.2f},\n"
        "  \"cpu_s_per_sim_s_1\": {:.3f},\n  \"cpu_s_per_sim_s_2\": {:.3f},\n"
        "  \"full_stack_rtf\": {:.2f},\n  \"full_stack_rtf_backbone\": \"{}\",\n"
        "  \"full_stack_rtf_resnet34\": {},\n  \"full_stack_rtf_both_policies\": {:.2f},\n"
        "  \"episodes_each\": {},\n  \"success_1\": {},\n  \"success_2\": {},\n"
        "  \"wall_s_1\": {:.1f},\n  \"wall_s_2\": {:.1f},\n  \"wall_s_resnet34\": {},\n"
        "  \"notes\": \"ablation-cameras suite (front-only and foothold-front) on one scene; "
        "episodes per minute include process start-up; sim_s_per_wall_s is simulated time "
        "over the whole run's wall time, sim_s_per_wall_s_in_episodes each set's rate inside its "
        "episodes summed over the sets (what a long run approaches), cpu_s_per_sim_s the CPU (user "
        "+ system) of every "
        "process over simulated time; full_stack_rtf is sim time over wall time inside the "
        "foothold-front episodes of the 1-worker run (the shipped foothold net, "
        "full_stack_rtf_backbone), lockstep with 12/8 ms perception latency; "
        "full_stack_rtf_resnet34 the same with the paper's ResNet34 in its place, fresh "
        "weights (latency only); full_stack_rtf_both_policies counts the front-only episodes "
        "too\",\n"
        "  \"target\": \"speedup_2_over_1 >= 1.6\"\n}}\n",
        fmt::gmtime(std::time(nullptr)), episodes, seeds, dds_config,
        skip_resnet34 ? " --skip-resnet34" : "", dds_config, per_min(one), per_min(two),
        per_min(one) > 0 ? per_min(two) / per_min(one) : 0.0, sim_rate(one), sim_rate(two),
        sim_rate(one) > 0 ? sim_rate(two) / sim_rate(one) : 0.0, one.in_episode_rate(),
        two.in_episode_rate(),
        one.in_episode_rate() > 0 ? two.in_episode_rate() / one.in_episode_rate() : 0.0,
        cpu_rate(one), cpu_rate(two), rtf(one), shipped_backbone,
        skip_resnet34 ? std::string("null") : fmt::format("{:.2f}", rtf(r34)), rtf_all(one),
        one.episodes, one.success, two.success, one.wall_s, two.wall_s,
        skip_resnet34 ? std::string("null") : fmt::format("{:.1f}", r34.wall_s));
    const fs::path out(out_path);
    if (out.has_parent_path()) fs::create_directories(out.parent_path());
    std::ofstream(out) << json;
    std::cout << json;
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "bench_benchmark: " << e.what() << "\n";
    return 1;
  }
}

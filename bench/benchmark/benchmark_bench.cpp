// bench_benchmark: how fast the full stack runs episodes. Runs `quadnav bench` on the same
// episodes with 1 and with 2 workers (episodes per minute, and their ratio), and reports the
// full stack's real-time factor in lockstep (sim time over wall time inside episodes) with the
// quick profile's foothold net and with the paper's ResNet34 (latency only: its weights are
// fresh, so its success is not measured here). The 1- and 2-worker runs alternate `--repeats`
// times (1, 2, 1, 2, ...) and are pooled: a host whose speed drifts by a fifth within minutes
// moves both alike, and each pair's ratio is reported beside the pooled one to show the spread.
// Writes bench-results/benchmark.json.

#include <sched.h>
#include <signal.h>
#include <sys/prctl.h>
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
#include <fmt/ranges.h>

#include "quadnav/perception/nets.hpp"
#include "quadnav/services/record_file.hpp"
#include "quadnav/services/service_app.hpp"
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
  /// Adds another run of the same configuration: rates over the sum are the pooled rates.
  void add(const Run& o) {
    wall_s += o.wall_s;
    cpu_s += o.cpu_s;
    episodes += o.episodes;
    sim_s += o.sim_s;
    episode_wall_s += o.episode_wall_s;
    success += o.success;
    foothold_sim_s += o.foothold_sim_s;
    foothold_wall_s += o.foothold_wall_s;
    for (const auto& [worker, t] : o.by_worker) {
      by_worker[worker].first += t.first;
      by_worker[worker].second += t.second;
    }
  }
};

double per_min(const Run& r) { return r.wall_s > 0 ? 60.0 * r.episodes / r.wall_s : 0.0; }
double ratio(double a, double b) { return b > 0 ? a / b : 0.0; }

Run bench(const fs::path& quadnav, const fs::path& out, int workers, int episodes,
          const std::string& seeds, const fs::path& models, uint32_t domain,
          const std::string& dds_config, int actuation_delay_ticks) {
  fs::remove_all(out);
  std::vector<std::string> args{quadnav.string(),
                                "bench",
                                "--suite",
                                "ablation-cameras",
                                "--episodes",
                                std::to_string(episodes),
                                "--workers",
                                std::to_string(workers),
                                "--seeds",
                                seeds,
                                "--out",
                                out.string(),
                                "--first-domain",
                                std::to_string(domain),
                                "--dds-config",
                                dds_config,
                                "--actuation-delay-ticks",
                                std::to_string(actuation_delay_ticks)};
  if (!models.empty()) args.insert(args.end(), {"--models", models.string()});
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = fork();
  if (pid == 0) {
    // dies with this program, which holds the domain claim the service relies on
    prctl(PR_SET_PDEATHSIG, SIGKILL);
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
  int repeats = 2;
  app.add_option("--repeats", repeats,
                 "how many times the 1- and 2-worker runs alternate (pooled; each pair's ratio "
                 "is reported too)")
      ->check(CLI::Range(1, 20));
  int delay = 1;
  app.add_option("--actuation-delay-ticks", delay,
                 "the sims' actuation_delay_ticks (quadnav bench --actuation-delay-ticks): 0 "
                 "makes one set run serially, which bounds what a second set can add less")
      ->check(CLI::Range(0, 1));
  bool skip_resnet34 = false;
  app.add_flag("--skip-resnet34", skip_resnet34,
               "leave out the third run (one worker with the paper's ResNet34)");
  try {
    app.parse(argc, argv);
    quadnav::services::check_finite_numbers(app);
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
    Run one;
    Run two;
    std::vector<double> pair_speedups;
    std::vector<double> walls_1;
    std::vector<double> walls_2;
    for (int k = 0; k < repeats; ++k) {
      std::cerr << fmt::format("bench_benchmark: 1 worker (run {} of {})\n", k + 1, repeats);
      const Run a = bench(quadnav, work / "w1", 1, episodes, seeds, {}, domain, dds_config, delay);
      std::cerr << fmt::format("bench_benchmark: 2 workers (run {} of {})\n", k + 1, repeats);
      const Run b =
          bench(quadnav, work / "w2", 2, episodes, seeds, {}, domain + 4, dds_config, delay);
      pair_speedups.push_back(ratio(per_min(b), per_min(a)));
      walls_1.push_back(a.wall_s);
      walls_2.push_back(b.wall_s);
      std::cerr << fmt::format("bench_benchmark: {:.1f} and {:.1f} episodes/min: {:.2f}x\n",
                               per_min(a), per_min(b), pair_speedups.back());
      one.add(a);
      two.add(b);
    }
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
      r34 = bench(quadnav, work / "r34", 1, episodes, seeds, models, domain + 8, dds_config, delay);
    }
    fs::remove_all(work, ec);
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
    // the CPUs this process may use (taskset or a cgroup narrows them): what quadnav bench pins to
    cpu_set_t mask;
    CPU_ZERO(&mask);
    const int cores = sched_getaffinity(0, sizeof(mask), &mask) == 0
                          ? CPU_COUNT(&mask)
                          : static_cast<int>(sysconf(_SC_NPROCESSORS_ONLN));
    const std::string json = fmt::format(
        "{{\n  \"bench\": \"benchmark\",\n  \"date\": \"{:%Y-%m-%dT%H:%M:%SZ}\",\n"
        "  \"command\": \"build/bin/bench_benchmark --episodes {} --seeds {} --dds-config "
        "{}{}{}{}\",\n"
        "  \"dds_config\": \"{}\",\n  \"actuation_delay_ticks\": {},\n"
        "  \"episodes_per_min_1\": {:.2f},\n  \"episodes_per_min_2\": {:.2f},\n"
        "  \"speedup_2_over_1\": {:.2f},\n  \"speedup_2_over_1_each_pair\": [{:.2f}],\n"
        "  \"repeats\": {},\n"
        "  \"sim_s_per_wall_s_1\": {:.2f},\n  \"sim_s_per_wall_s_2\": {:.2f},\n"
        "  \"sim_speedup_2_over_1\": {:.2f},\n"
        "  \"sim_s_per_wall_s_in_episodes_1\": {:.2f},\n"
        "  \"sim_s_per_wall_s_in_episodes_2\": {:.2f},\n"
        "  \"sim_speedup_in_episodes\": {:.2f},\n"
        "  \"cpu_s_per_sim_s_1\": {:.3f},\n  \"cpu_s_per_sim_s_2\": {:.3f},\n"
        "  \"cores_busy_1\": {:.2f},\n  \"cores_busy_2\": {:.2f},\n  \"cores\": {},\n"

        "  \"full_stack_rtf\": {:.2f},\n  \"full_stack_rtf_backbone\": \"{}\",\n"
        "  \"full_stack_rtf_resnet34\": {},\n  \"full_stack_rtf_both_policies\": {:.2f},\n"
        "  \"episodes_each\": {},\n  \"success_1\": {},\n  \"success_2\": {},\n"
        "  \"wall_s_1\": [{:.1f}],\n  \"wall_s_2\": [{:.1f}],\n  \"wall_s_resnet34\": {},\n"
        "  \"notes\": \"ablation-cameras suite (front-only and foothold-front) on one scene; "
        "the 1- and 2-worker runs alternate `repeats` times and are pooled "
        "(speedup_2_over_1_each_pair: "
        "each pair alone; episodes_each per run, success_* over every run, wall_s_* each run's); "
        "episodes per minute include process start-up; cores_busy_* is the CPU of every process "
        "over the run's wall time, of the `cores` this process may use (one set alone keeping "
        "c of them busy leaves room for at most cores / c times its rate at the same CPU per "
        "simulated second); sim_s_per_wall_s is simulated "
        "time "
        "over the whole run's wall time, sim_s_per_wall_s_in_episodes each set's rate inside its "
        "episodes summed over the sets (what a long run approaches), cpu_s_per_sim_s the CPU (user "
        "+ system) of every "
        "process over simulated time; full_stack_rtf is sim time over wall time inside the "
        "foothold-front episodes of the 1-worker run (the shipped foothold net, "
        "full_stack_rtf_backbone), lockstep with 12/8 ms perception latency; "
        "full_stack_rtf_resnet34 the same with the paper's ResNet34 in its place, fresh "
        "weights (latency only); full_stack_rtf_both_policies counts the front-only episodes "
        "too; actuation_delay_ticks is the sims' (1: a command acts a tick after its state, "
        "so the sim steps while the controller computes and one set keeps more than a core "
        "busy; 0: one set runs serially)\",\n"
        "  \"target\": \"speedup_2_over_1 >= 1.6\"\n}}\n",
        fmt::gmtime(std::time(nullptr)), episodes, seeds, dds_config,
        repeats != 2 ? fmt::format(" --repeats {}", repeats) : std::string(),
        skip_resnet34 ? " --skip-resnet34" : "",
        delay != 1 ? fmt::format(" --actuation-delay-ticks {}", delay) : std::string(), dds_config,
        delay, per_min(one), per_min(two), ratio(per_min(two), per_min(one)),
        fmt::join(pair_speedups, ", "), repeats, sim_rate(one), sim_rate(two),
        sim_rate(one) > 0 ? sim_rate(two) / sim_rate(one) : 0.0, one.in_episode_rate(),
        two.in_episode_rate(),
        one.in_episode_rate() > 0 ? two.in_episode_rate() / one.in_episode_rate() : 0.0,
        cpu_rate(one), cpu_rate(two), ratio(one.cpu_s, one.wall_s), ratio(two.cpu_s, two.wall_s),
        cores, rtf(one), shipped_backbone,
        skip_resnet34 ? std::string("null") : fmt::format("{:.2f}", rtf(r34)), rtf_all(one),
        one.episodes / repeats, one.success, two.success, fmt::join(walls_1, ", "),
        fmt::join(walls_2, ", "),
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

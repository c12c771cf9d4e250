// quadnav: the orchestrator's command line.

#include <unistd.h>

#include <CLI/CLI.hpp>

#include <chrono>
#include <ctime>
#include <filesystem>
#include <iostream>
#include <optional>
#include <set>

#include <fmt/chrono.h>
#include <fmt/format.h>

#include "quadnav/orchestrator/benchmark.hpp"
#include "quadnav/orchestrator/child_process.hpp"
#include "quadnav/orchestrator/launch_set.hpp"
#include "quadnav/orchestrator/scene_commands.hpp"
#include "quadnav/orchestrator/supervisor.hpp"
#include "quadnav/orchestrator/train_commands.hpp"
#include "quadnav/services/config.hpp"
#include "quadnav/services/logging.hpp"
#include "quadnav/services/service_app.hpp"
#include "quadnav/services/shutdown.hpp"

namespace {

using namespace quadnav;
namespace fs = std::filesystem;

fs::path executable_dir() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path() : self.parent_path();
}

std::string default_run_dir(const std::string& set_name) {
  const std::time_t now = std::time(nullptr);
  return fmt::format("runs/{:%Y%m%d-%H%M%S}-{}-{}", fmt::localtime(now), set_name, getpid());
}

struct LaunchOptions {
  std::string file;
  std::string run_dir;
  double duration_s = 0.0;
  int domain = -1;
  std::string log_level = "info";
};

int launch(const LaunchOptions& opts, services::Shutdown& shutdown) {
  orchestrator::LaunchSet set;
  try {
    if (opts.file.empty()) {
      set = orchestrator::embedded_local_set(executable_dir());
    } else {
      const fs::path file = fs::absolute(opts.file);
      const services::Config cfg = services::Config::load_file(file);
      set = orchestrator::load_launch_set(cfg, file.parent_path(), executable_dir());
    }
  } catch (const std::exception& e) {
    std::cerr << "quadnav launch: " << e.what() << "\n";
    return services::kExitUsage;
  }
  if (opts.domain >= 0) {
    for (auto& p : set.processes) p.domain = static_cast<uint32_t>(opts.domain);
  }
  // the set's domains are this launch's alone on this machine: a second set on one of them
  // (another launch, a bench) would read and write the same topics
  std::vector<orchestrator::DomainLock> domain_locks;
  try {
    std::set<uint32_t> domains;
    for (const auto& p : set.processes) domains.insert(p.domain);
    std::string command = "quadnav launch " + set.origin;
    for (const uint32_t d : domains) {
      for (auto& l : orchestrator::claim_domains(d, 1, true, command)) {
        domain_locks.push_back(std::move(l));
      }
    }
  } catch (const std::exception& e) {
    std::cerr << "quadnav launch: " << e.what() << " (--domain N runs the set on another)\n";
    return services::kExitUsage;
  }
  const fs::path run_dir = opts.run_dir.empty() ? default_run_dir(set.name) : opts.run_dir;
  try {
    fs::create_directories(run_dir);
  } catch (const std::exception& e) {
    std::cerr << "quadnav launch: " << run_dir.string()
              << ": cannot create the run folder: " << e.what() << "\n";
    return services::kExitUsage;
  }
  auto log = services::make_logger("launch", services::parse_log_level(opts.log_level),
                                   (run_dir / "launcher.log").string());
  log->info("launch set '{}' from {}: {} processes, logs in {}", set.name, set.origin,
            set.processes.size(), run_dir.string());
  try {
    orchestrator::Supervisor supervisor(std::move(set), run_dir, log);
    std::optional<std::chrono::milliseconds> duration;
    if (opts.duration_s > 0.0) {
      duration = std::chrono::milliseconds(static_cast<int64_t>(opts.duration_s * 1000.0));
    }
    return supervisor.run(shutdown, duration);
  } catch (const std::exception& e) {
    log->error("{}", e.what());
    return services::kExitFailure;
  }
}

// CLI11 answers `quadnav benchmark` or `quadnav eval navv` with "A subcommand is required":
// this names the word it did not know, and the commands there are
std::optional<std::string> unknown_command(CLI::App& app, int argc, char** argv) {
  CLI::App* at = &app;
  std::string path = "quadnav";
  for (int i = 1; i < argc; ++i) {
    const std::string word = argv[i];
    const auto subs = at->get_subcommands([](CLI::App*) { return true; });
    if (subs.empty()) return std::nullopt;
    std::string names;
    CLI::App* next = nullptr;
    for (CLI::App* sub : subs) {
      if (sub->get_name().empty()) continue;
      names += (names.empty() ? "" : ", ") + sub->get_name();
      if (sub->get_name() == word) next = sub;
    }
    if (next == nullptr) {
      if (!word.empty() && word[0] == '-') {
        if (word == "--help" || word == "-h" || word == "--version") return std::nullopt;
        return fmt::format("{}: '{}' is not an option here; give a command first: {}", path, word,
                           names);
      }
      return fmt::format("{}: unknown command '{}'; the commands are: {} (`{} --help` says more)",
                         path, word, names, path);
    }
    at = next;
    path += " " + word;
  }
  return std::nullopt;
}

}  // namespace

int main(int argc, char** argv) {
  services::Shutdown& shutdown = services::Shutdown::install();

  CLI::App app(
      "quadnav: hierarchical vision navigation for a mini-cheetah class quadruped.\n"
      "Runs process sets, generates scenes and looks through the cameras; episodes, training and "
      "benchmarks "
      "build on it.",
      "quadnav");
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string(QUADNAV_VERSION));

  LaunchOptions launch_opts;
  CLI::App* launch_cmd = app.add_subcommand(
      "launch",
      "Start the processes a launch file names, wait until each reports healthy over DDS, "
      "supervise them (restart policy; each one's log in the run folder) and stop them all on "
      "Ctrl-C, after --duration, or when a required one is gone. Without FILE, the embedded "
      "deploy/local.yaml: every service on this machine over loopback DDS.");
  launch_cmd->add_option("file", launch_opts.file, "launch file (YAML)")->check(CLI::ExistingFile);
  launch_cmd->add_option("--run-dir", launch_opts.run_dir,
                         "folder for logs and events (default: runs/<time>-<set>-<pid>)");
  launch_cmd
      ->add_option("--duration", launch_opts.duration_s,
                   "stop after this many seconds (0 or left out: run until Ctrl-C)")
      ->check(CLI::Range(0.0, 1e9));
  launch_cmd
      ->add_option("--domain", launch_opts.domain,
                   "DDS domain for every process, overriding the file")
      ->check(CLI::Range(0, 232));
  launch_cmd
      ->add_option("--log-level", launch_opts.log_level,
                   "the launcher's own log level (a child's is in its args)")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}));

  orchestrator::SceneCommands scene_commands(app);
  orchestrator::TrainCommands train_commands(app);

  orchestrator::BenchOptions bench_opts;
  std::vector<std::string> bench_scenes;
  std::string models_dir;
  CLI::App* bench_cmd = app.add_subcommand(
      "bench",
      "Run one of the paper's evaluation suites as PointNav episodes over DDS: table2 (static "
      "targets), table3 (dynamic targets), table4 (the n-step foothold study on a 5 m straight "
      "path), ablation-cameras (Front-Only against Foothold-Front), ablation-offsets (Base-Nav, "
      "one fixed offset for every step, Ours). Each of W workers is a "
      "sim_service + controller_service + perception_service set on its own DDS domain. Every "
      "finished episode is recorded in OUT/episodes.qnrec; a rerun on the same OUT continues "
      "(and may change --episodes, --policy or --scene-type, not the scenes). "
      "Writes OUT/results.json, OUT/report.md and PNG plots. Exit status: 0 done, 1 an "
      "episode or worker failed or the run was interrupted, 2 bad input.");
  bench_cmd
      ->add_option("--suite", bench_opts.suite,
                   "table2 | table3 | table4 | ablation-cameras | ablation-offsets")
      ->required();
  bench_cmd
      ->add_option("--episodes", bench_opts.episodes,
                   "episodes per policy and scene type (default: the suite's; the paper: 500)")
      ->check(CLI::Range(1, 1000000));
  bench_cmd->add_option("--workers", bench_opts.workers, "parallel process sets (default: 1)")
      ->check(CLI::Range(1, 64));
  bench_cmd
      ->add_option("--cpu-affinity", bench_opts.cpu_affinity,
                   "auto: with 2 or more workers, each started set runs on its own share of "
                   "the CPUs quadnav may use (2 workers on 2 cores: one core each); off: "
                   "wherever the kernel puts them (default: auto)")
      ->check(CLI::IsMember({"auto", "off"}));
  bench_cmd
      ->add_option("--actuation-delay-ticks", bench_opts.actuation_delay_ticks,
                   "ticks from a state to its joint command taking effect in the sims started: "
                   "1 as on the robot (the sim steps while the controller computes, so one set "
                   "keeps two cores partly busy), 0 at once (one set runs serially); a folder "
                   "holds one value (default: 1)")
      ->check(CLI::Range(0, 1));
  bench_cmd
      ->add_option("--nav-unstick", bench_opts.nav_unstick,
                   "perception_service's nav_unstick in the sets started: off (its default: "
                   "the policy's own commands, as in the paper), hold (once the robot has "
                   "stalled, each command the policy picks is kept 1 s) or back (it backs "
                   "straight 1 s); a folder holds one value (default: off)")
      ->check(CLI::IsMember({"hold", "off", "back"}));
  bench_cmd
      ->add_option("--path-objects", bench_opts.path_objects,
                   "small objects on each of table4's 5 m straight paths (default: 5, the "
                   "paper's; at most 20, which keep 0.3 m apart on the path); other counts "
                   "are other scenes, and a folder holds one")
      ->check(CLI::Range(1, 20));
  bench_cmd->add_flag("--loose-objects", bench_opts.loose_objects,
                      "make the small objects loose rigid bodies of their YCB masses, which a "
                      "foot can push, tip or slide off, instead of fixed in place; a folder "
                      "holds one setting (default: fixed)");
  bench_cmd->add_option("--scenes", bench_scenes, "scene files to use instead of the test seeds")
      ->check(CLI::ExistingFile);
  bench_cmd
      ->add_option("--seeds", bench_opts.seeds,
                   "scene seeds (default: the held-out test seeds 2000-2004)")
      ->transform(services::whole_number())
      ->excludes("--scenes");
  bench_cmd->add_option("--out", bench_opts.out, "output folder")->required();
  bench_cmd->add_option("--models", models_dir,
                        "folder with nav_policy.pt, foothold_policy.pt, foothold_rl.pt and "
                        "foothold_n<N>.pt (default: the shipped models)");
  auto* first_domain_opt =
      bench_cmd
          ->add_option("--first-domain", bench_opts.first_domain,
                       "DDS domain of worker 0; worker k uses this + k (default: the first "
                       "domains from 40 that no other process set on this machine holds)")
          ->check(CLI::Range(0, 200));
  bench_cmd
      ->add_option("--ready-timeout", bench_opts.ready_timeout_s,
                   "seconds a worker's services have to report healthy (default: 60)")
      ->check(CLI::Range(0.5, 3600.0));
  std::string bench_bin_dir;
  bench_cmd
      ->add_option("--bin-dir", bench_bin_dir,
                   "folder with the sim_service, controller_service and perception_service to "
                   "start (default: the one quadnav is in)")
      ->check(CLI::ExistingDirectory);
  bench_cmd->add_option("--policy", bench_opts.policies,
                        "run only this policy of the suite (repeatable; default: all)");
  bench_cmd->add_option("--scene-type", bench_opts.scene_types,
                        "run only this scene type, static or dynamic (repeatable; default: all)");
  bench_cmd
      ->add_flag("--attach", bench_opts.attach,
                 "run on worker process sets already up on domains first-domain + k "
                 "(systemd, quadnav launch, compose, other hosts) instead of starting "
                 "them; needs one --policy")
      ->excludes("--bin-dir")
      ->excludes("--models")
      ->excludes("--cpu-affinity");
  bench_cmd
      ->add_flag("--configs-only", bench_opts.configs_only,
                 "write the sim.yaml, controller.yaml and perception.yaml the workers of the "
                 "one --policy get (model paths under --models) to OUT and run nothing: for "
                 "process sets started by compose, systemd or quadnav launch and used with "
                 "--attach")
      ->excludes("--attach")
      ->excludes("--scenes")
      ->excludes("--seeds");
  bench_cmd->add_option("--dds-config", bench_opts.dds_config,
                        "Cyclone DDS XML file, 'loopback' or 'env', for the orchestrator and "
                        "the workers it starts (default: loopback)");
  bench_cmd->add_flag("--retry-failed", bench_opts.retry_failed,
                      "run again the episodes recorded as failed (their worker died twice)");
  bench_cmd->add_option("--log-level", bench_opts.log_level, "the services' log level")
      ->capture_default_str()
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}));
  bench_cmd
      ->add_option("--kill-worker-after", bench_opts.kill_worker_after,
                   "testing: SIGKILL worker 0's sim_service after this many episodes")
      ->group("");

  try {
    app.parse(argc, argv);
    services::check_finite_numbers(app);
  } catch (const CLI::ParseError& e) {
    if (dynamic_cast<const CLI::RequiredError*>(&e) != nullptr) {
      if (const auto what = unknown_command(app, argc, argv)) {
        std::cerr << *what << "\n";
        return services::kExitUsage;
      }
    }
    return app.exit(e) == 0 ? services::kExitOk : services::kExitUsage;
  }
  if (launch_cmd->parsed()) return launch(launch_opts, shutdown);
  if (const int code = scene_commands.run(); code >= 0) return code;
  std::string command_line = "quadnav";
  for (int i = 1; i < argc; ++i) command_line += std::string(" ") + argv[i];
  if (const int code = train_commands.run(command_line); code >= 0) return code;
  if (bench_cmd->parsed()) {
    bench_opts.bin_dir = bench_bin_dir.empty() ? executable_dir() : fs::absolute(bench_bin_dir);
    bench_opts.first_domain_given = first_domain_opt->count() > 0;
    for (const auto& f : bench_scenes) bench_opts.scene_files.emplace_back(f);
    if (!models_dir.empty()) {
      bench_opts.models_dir = fs::absolute(models_dir);
      bench_opts.models_given = true;
    } else {
      bench_opts.models_dir = executable_dir().parent_path() / "share" / "quadnav" / "models";
    }
    bench_opts.command_line = command_line;
    return orchestrator::run_benchmark(bench_opts, shutdown);
  }
  return services::kExitUsage;
}

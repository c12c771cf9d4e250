#include "quadnav/orchestrator/benchmark.hpp"

#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <ctime>
#include <deque>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <fmt/chrono.h>
#include <fmt/format.h>

#include "quadnav/orchestrator/child_process.hpp"
#include "quadnav/orchestrator/metrics.hpp"
#include "quadnav/orchestrator/progress.hpp"
#include "quadnav/orchestrator/report.hpp"
#include "quadnav/perception/policies.hpp"
#include "quadnav/services/dds.hpp"
#include "quadnav/services/dds_config.hpp"
#include "quadnav/services/health.hpp"
#include "quadnav/services/logging.hpp"
#include "quadnav/services/record_file.hpp"
#include "quadnav/services/service_app.hpp"
#include "quadnav/sim/occupancy.hpp"
#include "quadnav/sim/scene_generator.hpp"
#include "quadnav/sim/scene_io.hpp"
#include "quadnav/sim/scene_split.hpp"
#include "quadnav/sim/sim_config.hpp"

namespace quadnav::orchestrator {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// ---- suites -----------------------------------------------------------------------------------

std::vector<std::string> suite_names() {
  return {"table2", "table3", "table4", "ablation-cameras", "ablation-offsets"};
}

SuiteSpec suite_named(const std::string& name, const fs::path& models_dir) {
  SuiteSpec s;
  s.name = name;
  const PolicySpec ours{"ours", true, "", "policy", true};
  const PolicySpec base{"base-nav", false, "", "policy", true};
  const PolicySpec heuristic{"heuristic", true, "", "heuristic", true};
  const PolicySpec rl{"rl", true, "", "rl", true};
  const SceneType static_type{"static", false, false, false, true};
  const SceneType dynamic_type{"dynamic", false, true, false, true};
  if (name == "table2") {
    s.description = "Table 2: PointNav with static targets, static and dynamic obstacles";
    s.policies = {base, heuristic, rl, ours};
    s.scene_types = {static_type, dynamic_type};
  } else if (name == "table3") {
    s.description = "Table 3: PointNav with dynamic targets, static and dynamic obstacles";
    s.policies = {base, heuristic, rl, ours};
    // the goal moves in both rows; in the static row nothing else moves: nobody walks through
    // the scene and the small objects stay where they are
    s.scene_types = {{"static", false, true, true, false, false},
                     {"dynamic", false, true, true, true, true}};
  } else if (name == "table4") {
    s.description =
        "Table 4: foothold policies trained on n successful steps, 5 m straight path at "
        "0.3 m/s";
    for (int n : {100, 300, 500, 900, 1500}) {
      s.policies.push_back({fmt::format("n{}", n), true,
                            (models_dir / fmt::format("foothold_n{}.pt", n)).string(), "policy",
                            false});
    }
    s.scene_types = {{"static", true, false, false, false}, {"dynamic", true, true, false, false}};
    s.max_duration_s = 40.0;
  } else if (name == "ablation-cameras") {
    s.description = "Fig. 7: Front-Only (no foothold camera) against Foothold-Front";
    s.policies = {{"front-only", false, "", "policy", true},
                  {"foothold-front", true, "", "policy", true}};
    s.scene_types = {static_type};
  } else if (name == "ablation-offsets") {
    s.description =
        "Foothold offsets with and without looking: Base-Nav (none), Fixed (both front feet "
        "75 mm short and 50 mm left for every step, the walking rig's best constant) and Ours";
    PolicySpec fixed{"fixed", true, "", "fixed", true};
    fixed.fixed_offsets_m = {-0.075, 0.05, -0.075, 0.05};
    s.policies = {base, fixed, ours};
    s.scene_types = {static_type, dynamic_type};
  } else {
    std::string known;
    for (const auto& n : suite_names()) known += (known.empty() ? "" : ", ") + n;
    throw std::invalid_argument(fmt::format("unknown suite '{}' (known: {})", name, known));
  }
  return s;
}

namespace {
// A scene file written before episode revision 7 stores the occupancy grid's 8-connected
// route as its shortest path, up to 8.2% longer than the way pulled straight, and SPL is
// scored on what the file says: said, not refused (a file may give a length of its own).
void warn_of_a_zigzag_geodesic(const sim::Scene& scene, const fs::path& file) {
  const sim::OccupancyGrid walk(scene, scene.robot_radius_m, sim::kRobotClearanceM,
                                sim::kRobotWalkOverM);
  const std::optional<sim::GridPath> path =
      walk.shortest_path(scene.start_m.head<2>(), scene.goal_m);
  if (!path) return;
  const double straight_m = walk.straightened(*path).length_m;
  // generated files agree to their 0.1 mm rounding; said once a file, though the bench reads
  // the files again for each row of the suite
  static std::mutex said_mutex;
  static std::set<std::string> said;
  const std::lock_guard lock(said_mutex);
  if (scene.geodesic_m > straight_m * 1.01 + 0.01 && said.insert(file.string()).second) {
    std::cerr << fmt::format(
        "quadnav bench: warning: {}: geodesic_m {:.2f} m is {:.1f}% longer than the shortest "
        "way on its grid pulled straight ({:.2f} m), as in files written before episode "
        "revision 7; SPL is scored on the file's length: write the scene again with `quadnav "
        "scenes generate`\n",
        file.string(), scene.geodesic_m, 100.0 * (scene.geodesic_m / straight_m - 1.0), straight_m);
  }
}
}  // namespace

std::vector<EpisodeJob> suite_jobs(const SuiteSpec& suite, int episodes,
                                   const std::vector<uint64_t>& seeds,
                                   const std::vector<fs::path>& scene_files, int path_objects) {
  std::vector<sim::Scene> files;
  files.reserve(scene_files.size());
  std::map<fs::path, fs::path> given;  // the same file twice would be counted as two samples
  for (const auto& f : scene_files) {
    std::error_code ec;
    const fs::path same = fs::weakly_canonical(f, ec);
    if (const auto [at, fresh] = given.emplace(ec ? f : same, f); !fresh) {
      throw std::invalid_argument(
          fmt::format("--scenes names {} twice ({} and {}): give each scene file once",
                      same.string(), at->second.string(), f.string()));
    }
    files.push_back(sim::read_scene(f));  // throws naming the file
    // SPL divides by it: without one every success would score about 0, found only at the
    // report, after the whole run
    if (!(files.back().geodesic_m > 0.0)) {
      throw std::invalid_argument(fmt::format(
          "{}: no geodesic_m (the start-goal shortest path SPL is scored on; it is {}): write "
          "the scene with `quadnav scenes generate`, or add the path's length",
          f.string(), files.back().geodesic_m));
    }
    warn_of_a_zigzag_geodesic(files.back(), f);
  }
  // a seed given twice would make two episodes of every task it draws: counted as two samples
  for (size_t i = 0; i < seeds.size(); ++i) {
    for (size_t j = 0; j < i; ++j) {
      if (seeds[j] == seeds[i]) {
        throw std::invalid_argument(
            fmt::format("--seeds gives {} twice (positions {} and {}): give each seed once",
                        seeds[i], j + 1, i + 1));
      }
    }
  }
  std::vector<EpisodeJob> jobs;
  std::map<std::string, sim::Scene> cache;
  for (const auto& type : suite.scene_types) {
    if (!files.empty() && type.straight) {
      throw std::invalid_argument(fmt::format(
          "suite {} walks its own 5 m straight paths: --scenes does not apply to it (give "
          "--seeds to choose their seeds)",
          suite.name));
    }
    for (int i = 0; i < episodes; ++i) {
      sim::Scene scene;
      if (!files.empty()) {
        // the file as it is, with what this row leaves out taken out and a moving goal where
        // the row has one
        const size_t k = static_cast<size_t>(i) % files.size();
        scene = files[k];
        if (type.dynamic && (type.movers || type.relocations) && !scene.dynamic.enabled) {
          throw std::invalid_argument(fmt::format(
              "{}: a static scene, and the '{}' row of suite {} has people or relocating "
              "objects: give scene files made with `quadnav scenes generate --dynamic`, or "
              "leave the row out with --scene-type",
              scene_files[k].string(), type.name, suite.name));
        }
        if (type.dynamic && !scene.dynamic.enabled) {
          // a row where only the goal moves (table3's static one): dynamic rules, no more
          scene.dynamic = sim::DynamicRules{};
          scene.dynamic.enabled = true;
          scene.dynamic.relocate_objects = false;
          scene.movers.clear();
        }
        if (!type.dynamic) {
          scene.dynamic = sim::DynamicRules{};
          scene.movers.clear();
        } else {
          if (!type.movers) scene.movers.clear();
          if (!type.relocations) scene.dynamic.relocate_objects = false;
          scene.dynamic.move_target = type.move_target;
        }
      } else {
        const uint64_t seed = seeds[static_cast<size_t>(i) % seeds.size()];
        const auto task = static_cast<uint32_t>(static_cast<size_t>(i) / seeds.size());
        const std::string key = fmt::format("{}/{}/{}", type.name, seed, task);
        if (!cache.count(key)) {
          if (type.straight) {
            sim::StraightPathOptions o;
            o.seed = seed * 1000 + task;
            o.dynamic = type.dynamic;
            o.objects = path_objects;
            cache[key] = sim::generate_straight_path_scene(o);
          } else {
            sim::GeneratorOptions o;
            o.seed = seed;
            o.task = task;
            o.dynamic = type.dynamic;
            o.move_target = type.move_target;
            sim::Scene sc = sim::generate_scene(o);
            if (!type.movers) sc.movers.clear();
            if (!type.relocations) sc.dynamic.relocate_objects = false;
            cache[key] = sc;
          }
        }
        scene = cache[key];
      }
      for (const auto& policy : suite.policies) {
        EpisodeJob job;
        job.policy = policy;
        job.scene_type = type;
        job.scene = scene;
        job.number = static_cast<uint64_t>(i);
        job.seed = 7919ULL * static_cast<uint64_t>(i) + 1;
        jobs.push_back(std::move(job));
      }
    }
  }
  // by policy, so that a worker restarts its processes as rarely as possible
  std::stable_sort(jobs.begin(), jobs.end(), [&](const EpisodeJob& a, const EpisodeJob& b) {
    auto rank = [&](const std::string& p) {
      for (size_t k = 0; k < suite.policies.size(); ++k) {
        if (suite.policies[k].name == p) return k;
      }
      return suite.policies.size();
    };
    return rank(a.policy.name) < rank(b.policy.name);
  });
  for (size_t k = 0; k < jobs.size(); ++k) jobs[k].index = k;
  return jobs;
}

// ---- worker process sets ----------------------------------------------------------------------

namespace {

// What the three services of a worker set running `policy` are configured with: the files
// WorkerSet::start writes, and `quadnav bench --configs-only` writes for sets started by
// others (compose, systemd, quadnav launch) that --attach then uses.
// The paper's latencies (12 ms navigation, 8 ms foothold) a policy's sim waits on in lockstep;
// 0 for a net it does not run.
int nav_latency_ms(const PolicySpec& policy) { return policy.nav_policy ? 12 : 0; }
int foothold_latency_ms(const PolicySpec& policy) { return policy.foothold ? 8 : 0; }

std::map<std::string, std::string> worker_configs(const PolicySpec& policy,
                                                  const fs::path& models_dir,
                                                  int actuation_delay_ticks,
                                                  const std::string& nav_unstick) {
  std::map<std::string, std::string> files;
  files["sim.yaml"] = fmt::format(
      "mode: lockstep\nclock: sim\nautostart: false\nlockstep_timeout_ms: 10000\n"
      "nav_latency_ms: {}\nfoothold_latency_ms: {}\nactuation_delay_ticks: {}\n",
      nav_latency_ms(policy), foothold_latency_ms(policy), actuation_delay_ticks);
  // Lockstep waits up to 10 s for an answer: one later than that makes the sim step on without
  // it, and the episode then plays out as it would not on a quieter machine. A sim standing
  // still that long waiting on perception (a machine busy with other work) is not a dead one,
  // so the controller's stale_state_ms is longer still: the damping command it sends for a
  // dead sim would race the real one.
  files["controller.yaml"] = "clock: sim\nestimator: ground_truth\nstale_state_ms: 12000\n";
  // in lockstep the sim waits for every answer, so neither policy's thread should yield
  std::string perception = fmt::format(
      "clock: sim\nfoothold_nice: 0\nnav_enabled: {}\nfoothold_enabled: {}\nfoothold_mode: {}\n",
      policy.nav_policy, policy.foothold, policy.foothold_mode);
  if (policy.nav_policy) perception += fmt::format("nav_unstick: {}\n", nav_unstick);
  if (policy.foothold && policy.foothold_mode == "fixed") {
    const char* keys[] = {"fr_x", "fr_y", "fl_x", "fl_y"};
    for (int k = 0; k < 4; ++k) {
      perception += fmt::format("foothold_fixed_{}_m: {}\n", keys[k],
                                policy.fixed_offsets_m[static_cast<size_t>(k)]);
    }
  }
  // the RL baseline's checkpoint has its own key
  const char* model_key = policy.foothold_mode == "rl" ? "foothold_rl_model" : "foothold_model";
  if (policy.foothold && !policy.foothold_model.empty()) {
    perception += fmt::format("{}: {}\n", model_key, policy.foothold_model);
  }
  if (!models_dir.empty() && policy.nav_policy) {
    perception += fmt::format("nav_model: {}\n", (models_dir / "nav_policy.pt").string());
  }
  if (policy.foothold && policy.foothold_model.empty() && !models_dir.empty()) {
    if (policy.foothold_mode == "policy") {
      perception +=
          fmt::format("foothold_model: {}\n", (models_dir / "foothold_policy.pt").string());
    } else if (policy.foothold_mode == "rl") {
      perception +=
          fmt::format("foothold_rl_model: {}\n", (models_dir / "foothold_rl.pt").string());
    }
  }
  files["perception.yaml"] = perception;
  return files;
}

void write_worker_configs(const PolicySpec& policy, const fs::path& models_dir,
                          int actuation_delay_ticks, const std::string& nav_unstick,
                          const fs::path& dir) {
  for (const auto& [name, text] :
       worker_configs(policy, models_dir, actuation_delay_ticks, nav_unstick)) {
    const fs::path path = dir / name;
    std::ofstream out(path);
    out << text;
    out.close();
    if (!out) throw std::runtime_error(fmt::format("cannot write {}", path.string()));
  }
}

struct WorkerFailure : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// How long the orchestrator waits for an event or a command that a ground-truth sample says was
// sent before it. Both topics are reliable, so only a dead or wedged peer runs this out.
constexpr auto kSentBeforeTruthWait = std::chrono::seconds(2);
// During an episode: how long the orchestrator sleeps when no ground truth is in, and how often
// it checks that the worker's services still run. 4 ms is 60-80 samples a batch at 15-20 sim s
// per wall s (the reader keeps 1024) and 250 wake-ups a wall second per worker, each of which
// takes a pinned set's core for a moment; an episode's end is seen at most that much later.
constexpr auto kTruthBatchWait = std::chrono::milliseconds(4);
constexpr auto kLivenessCheckPeriod = std::chrono::milliseconds(100);

std::string tail_of(const fs::path& log) { return log_tail(log); }

// "60", "2.5": a timeout as the user gave it
std::string seconds(std::chrono::milliseconds t) { return fmt::format("{:g}", t.count() / 1000.0); }

// Which CPUs each started worker set runs on (worker_cpu_sets), and how the CPUs of a worker
// that is done pass to the sets still running: without that, a run's last episodes would
// leave a core idle while one set works on one core.
class CpuShare final {
 public:
  explicit CpuShare(std::vector<std::vector<int>> sets)
      : sets_(std::move(sets)), done_(sets_.size(), false), pids_(sets_.size()) {}

  std::vector<int> cpus(int k) const {
    std::lock_guard lock(mutex_);
    return sets_.at(static_cast<size_t>(k));
  }
  void started(int k, pid_t pid) {
    std::lock_guard lock(mutex_);
    pids_.at(static_cast<size_t>(k)).push_back(pid);
  }
  void stopped(int k, pid_t pid) {
    std::lock_guard lock(mutex_);
    auto& v = pids_.at(static_cast<size_t>(k));
    v.erase(std::remove(v.begin(), v.end(), pid), v.end());
  }
  /// Worker k takes no more episodes: its CPUs join those of every set still running, whose
  /// processes move onto them at once (each thread of each), and whose next starts use them.
  void done(int k) {
    std::lock_guard lock(mutex_);
    const auto me = static_cast<size_t>(k);
    if (done_.at(me) || sets_[me].empty()) return;
    done_[me] = true;
    for (size_t other = 0; other < sets_.size(); ++other) {
      if (done_[other]) continue;
      std::vector<int>& set = sets_[other];
      set.insert(set.end(), sets_[me].begin(), sets_[me].end());
      std::sort(set.begin(), set.end());
      set.erase(std::unique(set.begin(), set.end()), set.end());
      for (const pid_t pid : pids_[other]) set_process_cpus(pid, set);
    }
  }

 private:
  mutable std::mutex mutex_;
  std::vector<std::vector<int>> sets_;
  std::vector<bool> done_;
  std::vector<std::vector<pid_t>> pids_;
};

class WorkerSet final {
 public:
  WorkerSet(int id, uint32_t domain, fs::path dir, const BenchOptions& o, CpuShare& cpus,
            const services::Shutdown& shutdown)
      : id_(id),
        domain_(domain),
        cpus_(cpus),
        shutdown_(shutdown),
        dir_(std::move(dir)),
        bin_(o.bin_dir),
        level_(o.log_level),
        dds_config_(o.dds_config),
        attach_(o.attach),
        ready_timeout_(std::chrono::milliseconds(static_cast<int64_t>(o.ready_timeout_s * 1000))) {
    fs::create_directories(dir_);
  }
  ~WorkerSet() { stop(); }

  const PolicySpec* running_policy() const { return running_ ? &policy_ : nullptr; }
  uint32_t domain() const { return domain_; }
  int id() const { return id_; }

  void start(const PolicySpec& policy, const BenchOptions& o, services::Participant& p) {
    stop();
    policy_ = policy;
    if (attach_) {
      wait_attached(p, o);
      running_ = true;
      return;
    }
    write_worker_configs(policy, o.models_dir, o.actuation_delay_ticks, o.nav_unstick, dir_);
    for (const char* name : {"sim_service", "controller_service", "perception_service"}) {
      spawn(name);
    }
    wait_ready(p);
    running_ = true;
  }

  void stop() {
    for (auto& [name, pid] : pids_) {
      if (pid > 0) kill(-pid, SIGTERM);  // all at once, then each waited for
    }
    for (auto& [name, pid] : pids_) {
      cpus_.stopped(id_, pid);
      stop_service(pid);
      pid = -1;
    }
    pids_.clear();
    running_ = false;
  }

  /// The first process found dead, with how it ended; empty when all run.
  std::string dead() {
    for (auto& [name, pid] : pids_) {
      if (const std::string why = exit_reason(pid); !why.empty()) {
        cpus_.stopped(id_, pid);  // reaped: its pid may soon be another process's
        pid = -1;
        return fmt::format("{} {} (log: {})", name, why, (dir_ / (name + ".log")).string());
      }
    }
    return {};
  }

  /// What one of the worker's services reports as its failure (a stalled main loop, which
  /// runs on and would hold the episode, one slow tick at a time), in the samples `r` holds;
  /// empty when none does. Attached, any process on the domain is the worker's.
  std::string reported_failure(services::Reader<msg::Health>& r) const {
    msg::Health h{};
    std::string failure;
    while (r.take(h)) {
      if (h.state != quadnav_msg_HEALTH_FAILED) continue;
      const std::string name(services::field_view(h.name));
      if (attach_) {
        // the three services, whatever their instance names; not another process on the domain
        const std::string_view service = services::field_view(h.service);
        if (service != "sim_service" && service != "controller_service" &&
            service != "perception_service") {
          continue;
        }
        failure = fmt::format("{} (pid {}) on DDS domain {} reports failure: {}", name, h.pid,
                              domain_, services::field_view(h.message));
        continue;
      }
      const auto it = pids_.find(name);
      if (it == pids_.end() || it->second != h.pid) continue;  // an earlier start's last word
      failure = fmt::format("{} (pid {}) reports failure: {} (log: {})", name, h.pid,
                            services::field_view(h.message), (dir_ / (name + ".log")).string());
    }
    return failure;
  }

  void kill_sim() {
    if (pids_.count("sim_service") && pids_["sim_service"] > 0) kill(pids_["sim_service"], SIGKILL);
  }

 private:
  void spawn(const std::string& name) {
    ServiceLaunch l;
    l.exe = bin_ / name;
    l.domain = domain_;
    l.dds_config = dds_config_;
    l.config = dir_ / (name.substr(0, name.find('_')) + ".yaml");
    l.log = dir_ / (name + ".log");
    l.log_level = level_;
    l.cpus = cpus_.cpus(id_);
    try {
      pids_[name] = spawn_service(l);
      cpus_.started(id_, pids_[name]);
    } catch (const std::exception& e) {
      throw WorkerFailure(fmt::format("worker {}: {}", id_, e.what()));
    }
  }

  void wait_ready(services::Participant& p) {
    services::Logger log = services::make_logger("bench", spdlog::level::warn);
    services::RejectLog rejects(log);
    services::Topic<msg::Health> t(p);
    services::Reader<msg::Health> r(p, t, &rejects);
    std::set<std::string> ready;
    // READY twice: the first READY sample may come a moment after the process matched its
    // peers' readers, before they have matched its writers (see perception_service's READY)
    std::map<std::string, int> ready_samples;
    std::map<std::string, std::string> last_health;  // for the error: what it said last
    const auto deadline = Clock::now() + ready_timeout_;
    msg::Health h{};
    while (ready.size() < pids_.size()) {
      if (shutdown_.requested()) throw WorkerFailure(fmt::format("worker {}: interrupted", id_));
      if (const std::string d = dead(); !d.empty()) {
        throw WorkerFailure(fmt::format("worker {}: {} while starting", id_, d));
      }
      if (Clock::now() > deadline) {
        std::string missing;
        std::string tails;
        for (const auto& [name, pid] : pids_) {
          if (ready.count(name)) continue;
          missing += (missing.empty() ? "" : ", ") + name;
          if (const auto it = last_health.find(name); it != last_health.end()) {
            missing += " (last health: " + it->second + ")";
          }
          const fs::path log_file = dir_ / (name + ".log");
          const std::string tail = tail_of(log_file);
          tails += tail.empty()
                       ? fmt::format("\n--- {} wrote nothing to {}", name, log_file.string())
                       : fmt::format("\n--- {} log ends:\n{}", name, tail);
        }
        throw WorkerFailure(
            fmt::format("worker {}: {} never became healthy within {} s (--ready-timeout){}", id_,
                        missing, seconds(ready_timeout_), tails));
      }
      while (r.take(h)) {
        const std::string name(services::field_view(h.name));
        if (!pids_.count(name) || h.pid != pids_[name]) continue;
        last_health[name] =
            fmt::format("{}, {}", services::to_string(h.state), services::field_view(h.message));
        if (h.state == quadnav_msg_HEALTH_READY && ++ready_samples[name] >= 2) {
          ready.insert(name);
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }

  // attach mode: the three services already run somewhere on this domain. A READY (or
  // DEGRADED) health counts only from a process seen publishing twice, so the last sample of
  // one that just died (still held by DDS until its lease ends) does not. A perception that
  // runs other policies than the one asked for is refused: its episodes would be scored under
  // the wrong name.
  void wait_attached(services::Participant& p, const BenchOptions& o) {
    // what the services must run for this policy and this folder's settings, as their Health
    // `role` says it
    const std::map<std::string, std::string> want_role{
        {"perception_service", perception::perception_role(policy_.nav_policy, policy_.foothold,
                                                           policy_.foothold_mode, o.nav_unstick)},
        {"sim_service", sim::sim_role(sim::StepMode::kLockstep, nav_latency_ms(policy_),
                                      foothold_latency_ms(policy_), o.actuation_delay_ticks)}};
    services::Logger log = services::make_logger("bench", spdlog::level::warn);
    services::RejectLog rejects(log);
    services::Topic<msg::Health> t(p);
    services::Reader<msg::Health> r(p, t, &rejects);
    const std::set<std::string> wanted{"sim_service", "controller_service", "perception_service"};
    std::map<std::string, std::map<int64_t, int>> seen;  // service -> pid -> READY samples
    std::set<std::string> ready;
    const auto deadline = Clock::now() + ready_timeout_;
    msg::Health h{};
    while (ready.size() < wanted.size()) {
      if (shutdown_.requested()) throw WorkerFailure(fmt::format("worker {}: interrupted", id_));
      if (Clock::now() > deadline) {
        std::string missing;
        for (const auto& name : wanted) {
          if (!ready.count(name)) missing += (missing.empty() ? "" : ", ") + name;
        }
        throw WorkerFailure(fmt::format(
            "worker {}: no running {} on DDS domain {} within {} s (--attach expects them "
            "running there: check the launcher, the hosts and the DDS config)",
            id_, missing, domain_, seconds(ready_timeout_)));
      }
      while (r.take(h)) {
        const std::string service(services::field_view(h.service));
        // DEGRADED runs too: a controller whose sim just restarted waits for joint states
        const bool up =
            h.state == quadnav_msg_HEALTH_READY || h.state == quadnav_msg_HEALTH_DEGRADED;
        if (!wanted.count(service)) continue;
        // the role is known from the start (a sample before it is set says nothing yet)
        const std::string role(services::field_view(h.role));
        if (const auto want = want_role.find(service);
            want != want_role.end() && (up || !role.empty()) && role != want->second) {
          throw WorkerFailure(fmt::format(
              "worker {}: the {} on DDS domain {} (pid {}) runs {}, but policy {} needs {}: "
              "restart it with the config `quadnav bench --suite S --policy {} --configs-only` "
              "writes (docs/deploy.md; with this run's --actuation-delay-ticks and "
              "--nav-unstick), or pass the --policy, --actuation-delay-ticks and --nav-unstick "
              "it runs",
              id_, service, domain_, h.pid,
              role.empty() ? "an unnamed role (an older build?)" : role, policy_.name, want->second,
              policy_.name));
        }
        if (up && ++seen[service][h.pid] >= 2) ready.insert(service);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }

  int id_;
  uint32_t domain_;
  CpuShare& cpus_;                      // where its services run
  const services::Shutdown& shutdown_;  // Ctrl-C ends a wait for the services at once
  fs::path dir_;
  fs::path bin_;
  std::string level_;
  std::string dds_config_;
  bool attach_ = false;
  std::chrono::milliseconds ready_timeout_;
  std::map<std::string, pid_t> pids_;
  PolicySpec policy_;
  bool running_ = false;
};

double yaw_of(const double (&q)[4]) {
  return std::atan2(2.0 * (q[0] * q[3] + q[1] * q[2]), 1.0 - 2.0 * (q[2] * q[2] + q[3] * q[3]));
}

// The orchestrator's end of a worker's episodes, made once per worker before its services
// start. A reader made per episode could miss the episode's first samples: a remote writer
// sends to a new reader only once discovery has told it of the reader, and with volatile
// durability what it sent before is gone. Made this early, the readers are matched while the
// worker waits for its services' health.
struct EpisodeIo {
  explicit EpisodeIo(services::Participant& p)
      : log(services::make_logger("bench", spdlog::level::warn)),
        rejects(log),
        control_t(p),
        status_t(p),
        event_t(p),
        truth_t(p),
        com_t(p),
        control_w(p, control_t, stamp),
        com_w(p, com_t, stamp),
        status_r(p, status_t, &rejects),
        event_r(p, event_t, &rejects),
        // every sample, not the newest, and none lost on the way: the path length and the
        // recorded trajectory and commands must not depend on how promptly this thread runs
        // (a run repeats exactly)
        truth_r(p, truth_t, &rejects, services::QosProfile::kSensorComplete, 1024),
        com_r(p, com_t, &rejects, services::TopicTraits<msg::ComCommand>::kQos, 256),
        health_t(p),
        // the three services' samples between two looks, not only the newest of one
        health_r(p, health_t, &rejects, services::TopicTraits<msg::Health>::kQos, 64) {}
  services::Logger log;
  services::RejectLog rejects;
  services::Topic<msg::EpisodeControl> control_t;
  services::Topic<msg::EpisodeStatus> status_t;
  services::Topic<msg::EpisodeEvent> event_t;
  services::Topic<msg::GroundTruth> truth_t;
  services::Topic<msg::ComCommand> com_t;
  const services::HeaderStamp stamp{"quadnav-bench", nullptr};
  services::Writer<msg::EpisodeControl> control_w;
  services::Writer<msg::ComCommand> com_w;
  services::Reader<msg::EpisodeStatus> status_r;
  services::Reader<msg::EpisodeEvent> event_r;
  services::Reader<msg::GroundTruth> truth_r;
  services::Reader<msg::ComCommand> com_r;
  services::Topic<msg::Health> health_t;
  services::Reader<msg::Health> health_r;
};

// one episode over DDS on a running worker; throws WorkerFailure when the worker stops answering
records::EpisodeRecord run_episode(WorkerSet& w, EpisodeIo& io, const EpisodeJob& job,
                                   const fs::path& scene_path, const SuiteSpec& suite,
                                   uint64_t episode_id, const services::Shutdown& shutdown) {
  auto& control_w = io.control_w;
  auto& com_w = io.com_w;
  auto& status_r = io.status_r;
  auto& event_r = io.event_r;
  auto& truth_r = io.truth_r;
  auto& com_r = io.com_r;

  auto send = [&](quadnav_msg_EpisodeCommand cmd) {
    msg::EpisodeControl c{};
    c.episode_id = episode_id;
    c.command = cmd;
    c.model = quadnav_msg_ROBOT_CONCRETE;
    services::set_field(c.scene_path, scene_path.string());
    c.seed = job.seed;
    c.max_duration_s = suite.max_duration_s;
    control_w.publish(c);
  };
  auto wait_state = [&](quadnav_msg_EpisodeState want, std::string* why) {
    msg::EpisodeStatus s{};
    const auto deadline = Clock::now() + std::chrono::seconds(30);
    auto next_health_check = Clock::now();
    while (Clock::now() < deadline && !shutdown.requested()) {
      while (status_r.take(s)) {
        if (s.episode_id != episode_id) continue;
        if (s.state == want) return true;
        if (s.state == quadnav_msg_EPISODE_FAILED) {
          *why = std::string(services::field_view(s.reason));
          return false;
        }
      }
      if (const std::string d = w.dead(); !d.empty()) throw WorkerFailure(d);
      // a service that says FAILED (a stalled main loop) ends the wait now, not in 30 s
      if (const auto now = Clock::now(); now >= next_health_check) {
        next_health_check = now + kLivenessCheckPeriod;
        if (const std::string f = w.reported_failure(io.health_r); !f.empty()) {
          throw WorkerFailure(f);
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    throw WorkerFailure(
        fmt::format("sim_service on domain {} did not report episode {} within "
                    "30 s",
                    w.domain(), episode_id));
  };

  records::EpisodeRecord rec;
  rec.set_episode(job.number);
  rec.set_noise_seed(job.seed);
  rec.set_scene_seed(job.scene.seed);
  rec.set_task(job.scene.task);
  rec.set_policy(job.policy.name);
  rec.set_suite(suite.name);
  rec.set_scene_type(job.scene_type.name);
  rec.set_geodesic_m(job.scene.geodesic_m);
  rec.set_start_x(job.scene.start_m.x());
  rec.set_start_y(job.scene.start_m.y());
  rec.set_worker(static_cast<uint32_t>(w.id()));
  for (const std::string& c : job.policy.checkpoints) rec.add_checkpoints(c);
  const auto wall0 = Clock::now();
  {
    // what the services said before this episode: a failure that lasts is said again
    msg::Health h{};
    while (io.health_r.take(h)) {
    }
  }
  std::string why;
  send(quadnav_msg_EPISODE_RESET);
  if (!wait_state(quadnav_msg_EPISODE_READY, &why)) {
    rec.set_outcome("failed");
    rec.set_reason("reset failed: " + why);
    return rec;
  }
  msg::GroundTruth gt{};
  while (truth_r.take(gt)) {
  }
  msg::EpisodeEvent ev{};
  while (event_r.take(ev)) {
  }
  msg::ComCommand cmd{};
  while (com_r.take(cmd)) {
  }
  send(quadnav_msg_EPISODE_START);
  Eigen::Vector2d goal = job.scene.goal_m;
  std::vector<Eigen::Vector2d> path{job.scene.start_m.head<2>()};
  StuckDetector stuck;
  double next_command_s = 0.0;  // Table 4: when the next command the orchestrator sends is recorded
  double path_m = 0.0;
  double t = 0.0;
  uint32_t collisions = 0;
  uint32_t falls = 0;
  std::string outcome;
  auto last_truth = Clock::now();
  auto next_liveness_check = last_truth;
  // Everything is taken in the order of the episode's ticks, never in the order the topics
  // happen to deliver: a ground-truth sample counts the events sent before it and names the
  // command in effect, and is handled only once those are in. A run then repeats exactly.
  std::deque<msg::EpisodeEvent> events;  // this episode's, in the order sent
  uint32_t events_used = 0;
  std::map<uint64_t, std::array<float, 2>> commands;  // by depth frame
  std::vector<std::array<float, 2>> arrived;          // when the sim names no frames
  uint64_t last_named = 0;
  auto take_events = [&] {
    while (event_r.take(ev)) {
      if (ev.episode_id == episode_id) events.push_back(ev);
    }
  };
  auto take_commands = [&] {
    while (com_r.take(cmd)) {
      const std::array<float, 2> c{static_cast<float>(cmd.v_forward_mps),
                                   static_cast<float>(cmd.yaw_rate_rad_s)};
      commands[cmd.source_frame_id] = c;
      arrived.push_back(c);
    }
  };
  // waits, briefly, for what a ground-truth sample says was sent before it; false if it never
  // came
  auto await_sent = [&](const std::function<bool()>& in) {
    const auto deadline = Clock::now() + kSentBeforeTruthWait;
    while (!in()) {
      if (Clock::now() > deadline) return false;
      std::this_thread::sleep_for(std::chrono::microseconds(200));
      take_events();
      take_commands();
    }
    return true;
  };
  const auto wait_ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(kSentBeforeTruthWait).count();
  bool command_missing = false;
  auto next_health_check = last_truth;
  while (outcome.empty()) {
    if (shutdown.requested()) throw WorkerFailure("interrupted");
    if (const auto now = Clock::now(); now >= next_health_check) {
      next_health_check = now + kLivenessCheckPeriod;
      if (const std::string f = w.reported_failure(io.health_r); !f.empty()) throw WorkerFailure(f);
    }
    bool any = false;
    take_events();
    take_commands();
    while (truth_r.take(gt)) {
      any = true;
      t = static_cast<double>(gt.header.stamp_ns) * 1e-9;
      if (!await_sent([&] { return events_used + events.size() >= gt.episode_events; })) {
        // events are kept whole (reliable, keep all): only a sim gone or wedged loses them
        throw WorkerFailure(fmt::format(
            "domain {}: ground truth at {:.3f} s counts {} episode events, {} arrived within {} "
            "ms",
            w.domain(), t, gt.episode_events, events_used + events.size(), wait_ms));
      }
      for (; events_used < gt.episode_events; ++events_used) {
        const msg::EpisodeEvent e = events.front();
        events.pop_front();
        if (e.kind == quadnav_msg_EVENT_COLLISION) {
          ++collisions;
          const std::string other(services::field_view(e.other));
          rec.add_collision_contacts(other);
          stuck.collision(t, other);
        } else if (e.kind == quadnav_msg_EVENT_CONTACT_HELD) {
          // a contact that lasts (pressed against a wall, a person who waits while touched)
          // starts once but is in the window all along; it counts no collision again
          stuck.collision(t, std::string(services::field_view(e.other)));
        } else if (e.kind == quadnav_msg_EVENT_FALL) {
          ++falls;
        } else if (e.kind == quadnav_msg_EVENT_TARGET_MOVED) {
          goal = Eigen::Vector2d(e.p_world_m[0], e.p_world_m[1]);
        }
      }
      if (job.policy.nav_policy && gt.com_frame != 0 && gt.com_frame != last_named) {
        if (!await_sent([&] { return commands.count(gt.com_frame) > 0; }) && !command_missing) {
          // the sim had it, so perception sent it: a perception killed mid-send, say. The
          // episode goes on; its record lacks that command.
          command_missing = true;
          std::cerr << fmt::format(
              "\nepisode {} ({}): the command of depth frame {} never reached the orchestrator "
              "within {} ms; the record's commands leave it out\n",
              job.number, job.policy.name, gt.com_frame, wait_ms);
        }
        // every command that took effect since the last sample, in frame order
        for (auto it = commands.upper_bound(last_named);
             it != commands.end() && it->first <= gt.com_frame; ++it) {
          if (last_named == 0 && it->first != gt.com_frame) continue;  // an earlier episode's
          rec.add_commands(it->second[0]);
          rec.add_commands(it->second[1]);
        }
        last_named = gt.com_frame;
      }
      const Eigen::Vector2d xy(gt.p_world_m[0], gt.p_world_m[1]);
      if ((xy - path.back()).norm() > 0.02) {
        path_m += (xy - path.back()).norm();
        path.push_back(xy);
      }
      const std::string stuck_reason = stuck.update(t, xy);
      if (!job.policy.nav_policy) {
        // Table 4: straight ahead at 0.3 m/s, holding the line y = 0
        msg::ComCommand c{};
        c.v_forward_mps = 0.3;
        c.yaw_rate_rad_s = std::clamp(-1.5 * xy.y() - 2.0 * yaw_of(gt.quat_world_body), -0.5, 0.5);
        com_w.publish(c);
        if (t >= next_command_s) {  // recorded at the navigation policy's 13 Hz, as its are
          next_command_s = t + 1.0 / 13.0;
          rec.add_commands(static_cast<float>(c.v_forward_mps));
          rec.add_commands(static_cast<float>(c.yaw_rate_rad_s));
        }
      }
      // a fall in the sample that reaches the goal is a crash: the robot is down
      if (falls > 0) {
        outcome = "crash";
        rec.set_reason("fell");
      } else if (job.scene_type.straight ? walked_the_path(xy, goal)
                                         : (xy - goal).norm() <= kBenchSuccessRadiusM) {
        outcome = "success";
        rec.set_reason(job.scene_type.straight ? "walked the whole path" : "reached the goal");
      } else if (!stuck_reason.empty()) {
        outcome = "crash";
        rec.set_reason(stuck_reason);
      } else if (t >= suite.max_duration_s) {
        outcome = "timeout";
        rec.set_reason(fmt::format("no goal within {} s", suite.max_duration_s));
      }
      if (!outcome.empty()) break;
    }
    if (any) {
      last_truth = Clock::now();
    } else {
      const auto now = Clock::now();
      if (now >= next_liveness_check) {
        next_liveness_check = now + kLivenessCheckPeriod;
        if (const std::string d = w.dead(); !d.empty()) throw WorkerFailure(d);
      }
      if (now - last_truth > std::chrono::seconds(15)) {
        throw WorkerFailure(
            fmt::format("no state/ground_truth from domain {} for 15 s", w.domain()));
      }
      // Ground truth comes hundreds of times a wall second. Woken for each sample (a waitset),
      // this thread and the receive thread paid a futex round trip per sample, and a waitpid
      // per service when none was in: system calls, dear in a VM guest, that took CPU from the
      // sets. A short sleep (blocking, so the stack keeps the cores) takes them in batches; the
      // record is the same, as samples are handled in tick order, and an episode's end is seen
      // at most that much later.
      std::this_thread::sleep_for(kTruthBatchWait);
    }
  }
  if (job.policy.nav_policy && last_named == 0) {
    // a sim that names no frames (realtime, or no modelled latency): the commands as they came
    for (const auto& c : arrived) {
      rec.add_commands(c[0]);
      rec.add_commands(c[1]);
    }
  }
  send(quadnav_msg_EPISODE_STOP);
  rec.set_outcome(outcome);
  rec.set_path_m(path_m);
  rec.set_duration_s(t);
  rec.set_steps(static_cast<uint32_t>(std::lround(t * 13.0)));
  rec.set_collisions(collisions);
  rec.set_falls(falls);
  rec.set_goal_x(goal.x());
  rec.set_goal_y(goal.y());
  rec.set_spl(spl(outcome == "success", std::max(1e-6, job.scene.geodesic_m), path_m));
  for (const auto& q : path) {
    rec.add_trajectory_xy(static_cast<float>(q.x()));
    rec.add_trajectory_xy(static_cast<float>(q.y()));
  }
  rec.set_wall_s(std::chrono::duration<double>(Clock::now() - wall0).count());
  return rec;
}

// the results as a plain table for the terminal
std::string summary_table(const Results& results) {
  std::string out = fmt::format("{:<16} {:<8} {:>8} {:>8} {:>8} {:>11} {:>9}\n", "policy", "scenes",
                                "SPL", "success", "crash", "collisions", "episodes");
  for (const auto& [policy, types] : results) {
    for (const auto& [type, m] : types) {
      out += fmt::format("{:<16} {:<8} {:>8.3f} {:>8.3f} {:>8.3f} {:>11.3f} {:>9}\n", policy, type,
                         m.spl.value, m.success.value, m.crash_rate.value,
                         m.collisions_per_step.value, m.episodes);
    }
  }
  return out;
}

// every name in `only` must be one of `known`; the message lists them
template <typename T, typename NameOf>
void check_filter(const char* flag, const char* what, const std::vector<std::string>& only,
                  const std::vector<T>& known, NameOf name_of) {
  for (const auto& want : only) {
    std::string names;
    bool found = false;
    for (const auto& k : known) {
      found = found || name_of(k) == want;
      names += (names.empty() ? "" : ", ") + name_of(k);
    }
    if (!found) {
      throw std::invalid_argument(
          fmt::format("{} {}: no such {} in this suite (it has: {})", flag, want, what, names));
    }
  }
}

// what the folder's episodes were drawn from: the scene seeds, or the scene files' contents
std::string scene_source(const std::vector<uint64_t>& seeds,
                         const std::vector<fs::path>& scene_files) {
  if (scene_files.empty()) return fmt::format("scenes: seeds {}", fmt::join(seeds, " "));
  std::string out = "scenes: files";
  for (const auto& f : scene_files) {
    std::ifstream in(f, std::ios::binary);
    std::ostringstream buffer;
    buffer << in.rdbuf();
    const std::string text = buffer.str();
    uint64_t h = 14695981039346656037ULL;  // FNV-1a over the file's bytes
    for (const char c : text) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ULL;
    out += fmt::format(" {}:{:016x}", f.filename().string(), h);
  }
  return out;
}

}  // namespace

std::string episode_key(const records::EpisodeRecord& r) {
  return fmt::format("{}/{}/{}/{}/{}", r.policy(), r.scene_type(), r.episode(), r.scene_seed(),
                     r.task());
}

std::string episode_key(const EpisodeJob& j) {
  return fmt::format("{}/{}/{}/{}/{}", j.policy.name, j.scene_type.name, j.number, j.scene.seed,
                     j.scene.task);
}

// ---- the run ------------------------------------------------------------------------------------

void StuckDetector::collision(double t_s, std::string body) {
  last_collision_s_ = t_s;
  last_body_ = std::move(body);
}

std::string StuckDetector::update(double t_s, const Eigen::Vector2d& xy) {
  constexpr double kWindowS = 15.0;
  recent_.emplace_back(t_s, xy);
  while (recent_.front().first < t_s - kWindowS) recent_.pop_front();
  if (t_s <= 20.0 || last_collision_s_ <= t_s - kWindowS ||
      (recent_.back().second - recent_.front().second).norm() >= 0.15) {
    return {};
  }
  if (last_body_.empty()) return "stuck against an obstacle for 15 s";
  // the sim names a contact "link:body" (a URDF link has no colon); the reason names the body
  // first
  const size_t colon = last_body_.find(':');
  if (colon == std::string::npos) return fmt::format("stuck against {} for 15 s", last_body_);
  return fmt::format("stuck against {} ({}) for 15 s", last_body_.substr(colon + 1),
                     last_body_.substr(0, colon));
}

std::string valid_utf8(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    const size_t n = c < 0x80           ? 1
                     : (c >> 5) == 0x6  ? 2
                     : (c >> 4) == 0xe  ? 3
                     : (c >> 3) == 0x1e ? 4
                                        : 0;
    bool whole = n > 0 && i + n <= s.size();
    for (size_t k = 1; whole && k < n; ++k) {
      whole = (static_cast<unsigned char>(s[i + k]) & 0xc0) == 0x80;
    }
    if (whole) {
      out.append(s, i, n);
      i += n;
    } else {
      out += '?';
      ++i;
    }
  }
  return out;
}

namespace {

// Protobuf will not read back a string field that is not UTF-8, and text from DDS is cut at a
// byte limit, perhaps inside a character (a scene object's name, a reason naming a path): every
// string of a record is made whole before it is written.
void make_strings_valid(records::EpisodeRecord& r) {
  r.set_policy(valid_utf8(r.policy()));
  r.set_outcome(valid_utf8(r.outcome()));
  r.set_reason(valid_utf8(r.reason()));
  r.set_suite(valid_utf8(r.suite()));
  r.set_scene_type(valid_utf8(r.scene_type()));
  for (auto& c : *r.mutable_collision_contacts()) c = valid_utf8(c);
  for (auto& c : *r.mutable_checkpoints()) c = valid_utf8(c);
}

// FNV-1a over the file's bytes, as 16 hex digits: enough to tell two checkpoints apart
std::string file_digest(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error(fmt::format("cannot read {}", file.string()));
  uint64_t h = 1469598103934665603ULL;
  std::vector<char> buffer(1 << 16);
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    for (std::streamsize i = 0; i < in.gcount(); ++i) {
      h ^= static_cast<unsigned char>(buffer[static_cast<size_t>(i)]);
      h *= 1099511628211ULL;
    }
  }
  return fmt::format("{:016x}", h);
}

// The checkpoints a policy's perception_service loads (as worker_configs names them), each as
// "file=digest": what its episodes are run with.
std::map<std::string, std::vector<std::string>> model_digests(const SuiteSpec& suite,
                                                              const std::set<std::string>& chosen,
                                                              const fs::path& models_dir) {
  std::map<std::string, std::vector<std::string>> out;
  std::vector<std::string>* into = nullptr;
  auto add = [&](const fs::path& file) {
    into->push_back(fmt::format("{}={}", file.filename().string(), file_digest(file)));
  };
  // no folder: the services load the shipped ones, where they find them
  auto in_models = [&](const std::string& name) {
    return models_dir.empty() ? fs::path(sim::find_data_file("models/" + name)) : models_dir / name;
  };
  for (const auto& pol : suite.policies) {
    if (!chosen.count(pol.name)) continue;
    into = &out[pol.name];
    if (pol.nav_policy) add(in_models("nav_policy.pt"));
    if (!pol.foothold) continue;
    if (!pol.foothold_model.empty()) {
      add(pol.foothold_model);
    } else if (pol.foothold_mode == "policy") {
      add(in_models("foothold_policy.pt"));
    } else if (pol.foothold_mode == "rl") {
      add(in_models("foothold_rl.pt"));
    }
  }
  return out;
}

// The commands that ran on `out`, this one last unless it ran before: a folder that several
// runs filled (one --policy each) is rerun by all of them, not by the last alone. Kept in
// OUT/commands.txt, one a line, written aside and renamed.
std::string folder_commands(const fs::path& out, const std::string& command) {
  const fs::path file = out / "commands.txt";
  std::vector<std::string> commands;
  {
    std::ifstream in(file);
    for (std::string line; std::getline(in, line);) {
      if (!line.empty()) commands.push_back(line);
    }
  }
  std::string flat = command;
  std::replace(flat.begin(), flat.end(), '\n', ' ');
  if (std::find(commands.begin(), commands.end(), flat) == commands.end()) {
    commands.push_back(flat);
    const fs::path aside = out / "commands.txt.new";
    {
      std::ofstream w(aside, std::ios::trunc);
      for (const std::string& c : commands) w << c << "\n";
      if (!w) throw std::runtime_error(fmt::format("cannot write {}", aside.string()));
    }
    fs::rename(aside, file);
  }
  std::string joined;
  for (const std::string& c : commands) joined += (joined.empty() ? "" : "\n") + c;
  return joined;
}

// Checks that `out` may take this run: it holds nothing, or this suite's episodes drawn from the
// same scenes, and the policies this run runs have their recorded episodes' checkpoints (a
// folder is one experiment; --episodes may grow or shrink it, and policies may be added).
// Returns what it holds; with `write_marker`, records the suite and scenes in suite.txt.
// `models` is the run's checkpoints by policy (empty with --attach, whose services load their
// own). Throws std::runtime_error saying what does not fit, having changed nothing.
std::vector<records::EpisodeRecord> check_run_folder(
    const BenchOptions& o, const std::string& suite_name, const std::string& source,
    const std::map<std::string, std::vector<std::string>>& models, const fs::path& episodes_file,
    bool write_marker) {
  if (fs::exists(o.out) && !fs::is_directory(o.out)) {
    throw std::runtime_error(fmt::format("--out {} is a file, not a folder", o.out.string()));
  }
  fs::create_directories(o.out);
  std::vector<records::EpisodeRecord> done;
  if (fs::exists(episodes_file)) {
    records::ReadResult rr;
    done =
        records::read_all<records::EpisodeRecord>(episodes_file.string(), records::kEpisodes, &rr);
    if (!rr.problem.empty()) {
      std::cerr << fmt::format("quadnav bench: {}: kept {} intact episodes ({})\n",
                               episodes_file.string(), rr.records, rr.problem);
    }
  }
  const fs::path marker = o.out / "suite.txt";
  const std::string revision = fmt::format("episode revision: {}", kEpisodeRevision);
  const std::string delay = fmt::format("actuation delay ticks: {}", o.actuation_delay_ticks);
  const std::string unstick = fmt::format("nav unstick: {}", o.nav_unstick);
  const std::string loose = fmt::format("loose objects: {}", o.loose_objects ? "on" : "off");
  if (fs::exists(marker)) {
    std::ifstream in(marker);
    std::string held_suite;
    std::string held_source;
    std::string held_revision;
    std::getline(in, held_suite);
    std::getline(in, held_source);
    std::getline(in, held_revision);
    std::string held_delay;
    std::getline(in, held_delay);
    if (held_delay.empty()) held_delay = "actuation delay ticks: 1";  // written before the option
    std::string held_unstick;
    std::getline(in, held_unstick);
    if (held_unstick.empty()) held_unstick = "nav unstick: off";  // written before the option
    std::string held_loose;
    std::getline(in, held_loose);
    if (held_loose.empty()) held_loose = "loose objects: off";  // written before the option
    if (held_suite != suite_name) {
      throw std::runtime_error(
          fmt::format("{} holds results of suite '{}', not '{}': use another --out folder",
                      o.out.string(), held_suite, suite_name));
    }
    if (held_source.empty() && !done.empty()) {
      throw std::runtime_error(fmt::format(
          "{} was written by an older quadnav bench, which numbered its episodes differently: "
          "use another --out folder",
          o.out.string()));
    }
    if (!held_source.empty() && held_source != source && !done.empty()) {
      throw std::runtime_error(fmt::format(
          "{} holds episodes on other scenes ({}), and this command asks for {}: use another "
          "--out folder, or the same --seeds / --scenes",
          o.out.string(), held_source, source));
    }
    if (held_revision != revision && !done.empty()) {
      throw std::runtime_error(fmt::format(
          "{} holds episodes run by a quadnav whose episodes play out differently ({}; this "
          "quadnav: episode revision {}; docs/benchmark.md lists the changes): their results "
          "would not mix with this run's. Use another --out folder",
          o.out.string(),
          held_revision.empty() ? "no episode revision: before revision 1" : held_revision,
          kEpisodeRevision));
    }
    if (held_delay != delay && !done.empty()) {
      throw std::runtime_error(fmt::format(
          "{} holds episodes run with the sim's actuation_delay_ticks {}, and this command asks "
          "for {}: their episodes play out differently. Use another --out folder, or "
          "--actuation-delay-ticks {}",
          o.out.string(), held_delay.substr(held_delay.rfind(' ') + 1), o.actuation_delay_ticks,
          held_delay.substr(held_delay.rfind(' ') + 1)));
    }
    if (held_unstick != unstick && !done.empty()) {
      const std::string held_mode = held_unstick.substr(held_unstick.rfind(' ') + 1);
      throw std::runtime_error(fmt::format(
          "{} holds episodes run with perception's nav_unstick {}, and this command asks for {}: "
          "their episodes play out differently. Use another --out folder, or --nav-unstick {}",
          o.out.string(), held_mode, o.nav_unstick, held_mode));
    }
    if (held_loose != loose && !done.empty()) {
      const bool held_on = held_loose == "loose objects: on";
      throw std::runtime_error(fmt::format(
          "{} holds episodes run with the small objects {}, and this command asks for them {}: "
          "their episodes play out differently. Use another --out folder, or {} --loose-objects",
          o.out.string(), held_on ? "loose" : "fixed in place", held_on ? "fixed" : "loose",
          held_on ? "give" : "leave out"));
    }
  }
  for (const auto& r : done) {
    if (r.suite() != suite_name) {
      throw std::runtime_error(
          fmt::format("{} holds an episode of suite '{}', not '{}': use another --out folder",
                      episodes_file.string(), r.suite(), suite_name));
    }
  }
  if (!fs::exists(marker) && !done.empty()) {
    // suite.txt goes in before the first episode is recorded, so someone removed it
    throw std::runtime_error(fmt::format(
        "{} holds {} episode{} but no suite.txt, which says the scenes, revision, actuation "
        "delay, nav_unstick and loose objects they were run with, so this run cannot tell "
        "whether its episodes "
        "would mix with them: put suite.txt back, or use another --out folder",
        o.out.string(), done.size(), done.size() == 1 ? "" : "s"));
  }
  for (const auto& r : done) {
    // an episode of a policy this run runs, recorded with other bytes under a checkpoint's name
    const auto now = models.find(r.policy());
    if (now == models.end()) continue;
    for (const std::string& held : r.checkpoints()) {
      const std::string name = held.substr(0, held.find('='));
      for (const std::string& mine : now->second) {
        if (mine.substr(0, mine.find('=')) != name || mine == held) continue;
        throw std::runtime_error(fmt::format(
            "{} holds episodes of '{}' run with another {} ({}; this run's: {}): their results "
            "would not mix with this run's. Use another --out folder, or --models with the "
            "checkpoints that folder was run with",
            o.out.string(), r.policy(), name, held.substr(name.size() + 1),
            mine.substr(name.size() + 1)));
      }
    }
  }
  if (write_marker) {
    // written aside and renamed over the old one: a kill mid-write leaves the old marker whole
    const fs::path aside = o.out / "suite.txt.new";
    {
      std::ofstream m(aside);
      m << suite_name << "\n"
        << source << "\n"
        << revision << "\n"
        << delay << "\n"
        << unstick << "\n"
        << loose << "\n";
      if (!m.flush()) throw std::runtime_error(fmt::format("cannot write {}", aside.string()));
    }
    std::error_code ec;
    fs::rename(aside, marker, ec);
    if (ec) {
      throw std::runtime_error(fmt::format("cannot replace {}: {}", marker.string(), ec.message()));
    }
  }
  return done;
}

// The latest record of each episode the suite asks for at this size (a retried episode's new
// record replaces its old one; episodes beyond --episodes stay in the file, out of the report).
std::vector<records::EpisodeRecord> current_records(const std::vector<records::EpisodeRecord>& all,
                                                    int episodes) {
  std::map<std::string, size_t> latest;
  std::vector<records::EpisodeRecord> out;
  for (const auto& r : all) {
    if (r.episode() >= static_cast<uint64_t>(episodes)) continue;
    const auto [it, fresh] = latest.emplace(episode_key(r), out.size());
    if (fresh) {
      out.push_back(r);
    } else {
      out[it->second] = r;
    }
  }
  return out;
}

}  // namespace

std::deque<const EpisodeJob*>::iterator pick_job(std::deque<const EpisodeJob*>& queue, int worker,
                                                 const std::vector<std::string>& policy_of) {
  const std::string& mine = policy_of.at(static_cast<size_t>(worker));
  auto of_policy = [&](const std::string& name) {
    return std::find_if(queue.begin(), queue.end(),
                        [&](const EpisodeJob* j) { return j->policy.name == name; });
  };
  if (!mine.empty()) {
    if (const auto same = of_policy(mine); same != queue.end()) return same;
  }
  const auto unclaimed = std::find_if(queue.begin(), queue.end(), [&](const EpisodeJob* j) {
    for (size_t other = 0; other < policy_of.size(); ++other) {
      if (static_cast<int>(other) != worker && policy_of[other] == j->policy.name) return false;
    }
    return true;
  });
  return unclaimed != queue.end() ? unclaimed : queue.begin();
}

namespace {

int run_jobs(const BenchOptions& o, const SuiteSpec& suite, const std::vector<EpisodeJob>& jobs,
             const std::vector<const EpisodeJob*>& chosen, const std::string& dds_xml,
             int episodes_asked, const std::vector<records::EpisodeRecord>& done,
             records::RecordWriter& writer, const fs::path& episodes_file,
             services::Shutdown& shutdown) {
  // what is already recorded is kept and skipped (a failed one too, unless asked to retry it)
  std::set<std::string> recorded;
  for (const auto& r : current_records(done, episodes_asked)) {
    if (r.outcome() != "failed" || !o.retry_failed) recorded.insert(episode_key(r));
  }
  std::deque<const EpisodeJob*> queue;
  for (const EpisodeJob* j : chosen) {
    if (!recorded.count(episode_key(*j))) queue.push_back(j);
  }
  // the scene files the workers load: written afresh by every run, one per job's scene
  fs::create_directories(o.out / "scenes");
  std::map<size_t, fs::path> scene_paths;
  std::map<std::string, const sim::Scene*> scene_by_episode;  // type/number -> scene
  std::set<fs::path> written;
  for (const auto& j : jobs) {
    const fs::path p = fs::absolute(
        o.out / "scenes" /
        (o.scene_files.empty()
             ? fmt::format("{}_{}_{}.yaml", j.scene_type.name, j.scene.seed, j.scene.task)
             : fmt::format("{}_file{}.yaml", j.scene_type.name, j.number % o.scene_files.size())));
    if (written.insert(p).second) sim::write_scene(j.scene, p);
    scene_paths[j.index] = p;
    scene_by_episode[fmt::format("{}/{}", j.scene_type.name, j.number)] = &j.scene;
  }
  const size_t resumed = chosen.size() - queue.size();
  // each started worker's domain is this machine's alone while the run lasts: a second bench
  // (or a launch) on the same domain would mix its topics with this one's
  std::vector<uint32_t> domains;
  std::vector<DomainLock> domain_locks;
  if (o.attach) {
    for (int k = 0; k < o.workers; ++k)
      domains.push_back(o.first_domain + static_cast<uint32_t>(k));
  } else if (!queue.empty()) {
    try {
      domain_locks = claim_domains(o.first_domain, o.workers, o.first_domain_given, o.command_line);
    } catch (const std::exception& e) {
      std::cerr << fmt::format("quadnav bench: {}; what is recorded in {} is kept\n", e.what(),
                               episodes_file.string());
      return services::kExitUsage;
    }
    for (const auto& l : domain_locks) domains.push_back(l.domain());
  }
  std::string domain_list;
  for (const uint32_t d : domains)
    domain_list += (domain_list.empty() ? "" : ", ") + std::to_string(d);
  // each started set on its own CPUs (see worker_cpu_sets); attached ones run where they run
  const std::vector<std::vector<int>> cpu_sets = o.attach || o.cpu_affinity == "off"
                                                     ? std::vector<std::vector<int>>(o.workers)
                                                     : worker_cpu_sets(allowed_cpus(), o.workers);
  CpuShare cpu_share(cpu_sets);
  std::string cpu_list;
  for (const auto& set : cpu_sets) {
    if (set.empty()) continue;
    cpu_list += cpu_list.empty() ? "; CPUs " : " | ";
    for (size_t i = 0; i < set.size(); ++i) cpu_list += (i ? "," : "") + std::to_string(set[i]);
  }
  std::cerr << fmt::format(
      "quadnav bench {}: {} episodes ({} recorded, {} to run) on {} worker(s){}; "
      "results in {}\n",
      suite.name, chosen.size(), resumed, queue.size(), o.workers,
      domains.empty() ? ""
                      : fmt::format(" (DDS domain{} {}{})", domains.size() > 1 ? "s" : "",
                                    domain_list, cpu_list),
      o.out.string());

  std::mutex mutex;
  std::atomic<int> finished{0};
  std::atomic<bool> killed_once{false};
  ProgressBar bar;
  bar.begin("bench " + suite.name, static_cast<long>(chosen.size()), static_cast<long>(resumed));
  bar.update(static_cast<long>(resumed));
  std::vector<records::EpisodeRecord> new_records;
  std::vector<std::string> worker_errors;
  // one worker's loop; `job` is the episode in its hands, which goes back to the queue if the
  // loop throws
  // the episodes workers hold; one put back wakes the workers waiting on an empty queue
  int in_hand = 0;
  std::vector<std::string> policy_of(static_cast<size_t>(o.workers));  // each one's last pick
  std::condition_variable handed_back;
  auto release = [&](const EpisodeJob*& job, bool put_back) {  // with `mutex` held
    if (put_back) queue.push_front(job);
    job = nullptr;
    --in_hand;
    handed_back.notify_all();
  };
  auto worker_loop = [&](int k, const EpisodeJob*& job) {
    const uint32_t domain = domains.at(static_cast<size_t>(k));
    // this thread, and the DDS threads its participant's domain starts (they inherit the
    // mask), on the set's CPUs: the ground truth it reads at every tick stays on that core
    if (const auto& cpus = cpu_sets.at(static_cast<size_t>(k)); !cpus.empty()) {
      cpu_set_t mask;
      CPU_ZERO(&mask);
      for (const int cpu : cpus) CPU_SET(cpu, &mask);
      pthread_setaffinity_np(pthread_self(), sizeof mask, &mask);
    }
    std::optional<services::Participant> p;
    try {
      p.emplace(domain, dds_xml);
    } catch (const std::exception& e) {
      std::lock_guard lock(mutex);
      worker_errors.push_back(
          fmt::format("worker {}: no DDS participant on domain {}: {}", k, domain, e.what()));
      return;
    }
    EpisodeIo io(*p);  // before the services start: see EpisodeIo
    WorkerSet w(k, domain, o.out / "workers" / std::to_string(k), o, cpu_share, shutdown);
    for (;;) {
      job = nullptr;
      {
        std::unique_lock lock(mutex);
        // an empty queue is the end only once no other worker holds an episode it may put back
        if (queue.empty() && in_hand > 0) cpu_share.done(k);  // the others may use its CPUs
        while (queue.empty() && in_hand > 0 && !shutdown.requested()) {
          handed_back.wait_for(lock, std::chrono::milliseconds(200));
        }
        if (queue.empty() || shutdown.requested()) return;
        const auto pick = pick_job(queue, k, policy_of);
        job = *pick;
        queue.erase(pick);
        policy_of[static_cast<size_t>(k)] = job->policy.name;
        ++in_hand;
      }
      records::EpisodeRecord rec;
      bool cannot_start = false;
      for (int attempt = 1; attempt <= 2; ++attempt) {
        try {
          if (!w.running_policy() || w.running_policy()->name != job->policy.name) {
            try {
              w.start(job->policy, o, *p);
            } catch (const WorkerFailure& e) {
              // twice in a row: this worker cannot run; its job goes back for the others and a
              // rerun, and is not recorded as the episode's failure
              if (attempt == 2) {
                cannot_start = true;
                std::lock_guard lock(mutex);
                worker_errors.push_back(e.what());
                release(job, true);
                break;
              }
              throw;
            }
          }
          if (o.kill_worker_after >= 0 && k == 0 && finished.load() >= o.kill_worker_after &&
              !killed_once.exchange(true)) {
            w.kill_sim();  // the test hook: this episode's worker dies under it
          }
          rec = run_episode(w, io, *job, scene_paths.at(job->index), suite,
                            job->index * 10 + static_cast<uint64_t>(attempt), shutdown);
          rec.set_attempt(static_cast<uint32_t>(attempt));
          break;
        } catch (const WorkerFailure& e) {
          w.stop();
          if (shutdown.requested()) return;  // not recorded: a rerun runs it
          rec = records::EpisodeRecord{};
          rec.set_episode(job->number);
          rec.set_policy(job->policy.name);
          rec.set_scene_type(job->scene_type.name);
          rec.set_suite(suite.name);
          rec.set_scene_seed(job->scene.seed);
          rec.set_task(job->scene.task);
          rec.set_noise_seed(job->seed);
          rec.set_outcome("failed");
          rec.set_attempt(static_cast<uint32_t>(attempt));
          rec.set_reason(fmt::format("worker {} failed (attempt {}): {}", k, attempt, e.what()));
          std::lock_guard lock(mutex);
          std::cerr << "\n"
                    << rec.reason() << (attempt == 1 ? "; retrying once\n" : "; marked failed\n");
        }
      }
      if (cannot_start) {
        std::lock_guard lock(mutex);
        std::cerr << fmt::format("\nworker {} stops: its processes did not start twice\n", k);
        return;
      }
      make_strings_valid(rec);
      std::lock_guard lock(mutex);
      writer.append(rec);
      release(job, false);
      new_records.push_back(rec);
      ++finished;
      bar.update(static_cast<long>(resumed) + finished.load(),
                 fmt::format("{} {}: {}", rec.policy(), rec.scene_type(), rec.outcome()));
    }
  };
  auto worker_main = [&](int k) {
    const EpisodeJob* job = nullptr;
    try {
      worker_loop(k, job);
      std::lock_guard lock(mutex);
      if (job != nullptr) release(job, false);  // interrupted: not recorded, a rerun runs it
    } catch (const std::exception& e) {
      std::lock_guard lock(mutex);
      worker_errors.push_back(fmt::format("worker {}: {}", k, e.what()));
      if (job != nullptr) release(job, true);
      std::cerr << fmt::format("\nworker {} stops: {}\n", k, e.what());
    }
    cpu_share.done(k);  // its services have stopped: the others may use its CPUs
  };
  std::vector<std::thread> threads;
  try {
    // nothing left to run (every episode recorded): no worker, so no domain is needed
    const int starting = queue.empty() ? 0 : o.workers;
    for (int k = 0; k < starting; ++k) threads.emplace_back(worker_main, k);
  } catch (const std::system_error& e) {
    // the threads that did start finish the queue; the error is reported with the rest
    std::lock_guard lock(mutex);
    worker_errors.push_back(fmt::format("cannot start worker {}: {}", threads.size(), e.what()));
  }
  for (auto& th : threads) th.join();
  bar.finish();
  writer.close();
  if (!queue.empty() && !shutdown.requested()) {
    std::cerr << fmt::format(
        "quadnav bench: no worker could run the remaining {} episodes; {} "
        "recorded in {} are kept. Why:\n",
        queue.size(), done.size() + new_records.size(), episodes_file.string());
    for (const auto& e : worker_errors) std::cerr << "  " << e << "\n";
    return services::kExitFailure;
  }
  if (shutdown.requested()) {
    std::cerr << fmt::format(
        "quadnav bench: interrupted; {} episodes recorded in {}; rerun the same "
        "command to continue\n",
        done.size() + new_records.size(), episodes_file.string());
    return services::kExitFailure;
  }

  std::vector<records::EpisodeRecord> everything = done;
  everything.insert(everything.end(), new_records.begin(), new_records.end());
  const std::vector<records::EpisodeRecord> all = current_records(everything, episodes_asked);
  if (all.size() < everything.size()) {
    std::cerr << fmt::format(
        "quadnav bench: {} of the {} records in {} are left out of the report (episodes beyond "
        "--episodes {}, or replaced by a retry); the file keeps them\n",
        everything.size() - all.size(), everything.size(), episodes_file.string(), episodes_asked);
  }
  try {
    ReportInput in;
    in.suite = suite.name;
    in.command = folder_commands(o.out, o.command_line);
    in.date_utc = fmt::format("{:%Y-%m-%d %H:%M UTC}", fmt::gmtime(std::time(nullptr)));
    in.results = aggregate(all);
    in.episodes = all;
    in.out_dir = o.out.string();
    in.notes["description"] = suite.description;
    in.notes["machine"] =
        o.attach ? fmt::format("{} attached worker(s) from domain {}", o.workers, o.first_domain)
                 : fmt::format("{} worker(s) on this machine", o.workers);
    // what the folder holds one value of, besides the scenes and checkpoints
    // with --attach the services' roles were checked against them
    in.notes["settings"] =
        fmt::format("sim actuation_delay_ticks {}, perception nav_unstick {}, small objects {}{}",
                    o.actuation_delay_ticks, o.nav_unstick, o.loose_objects ? "loose" : "fixed",
                    o.path_objects > 0 ? fmt::format(", {} a straight path", o.path_objects) : "");
    in.scene_of = [&](const records::EpisodeRecord& r) -> std::optional<sim::Scene> {
      const auto it = scene_by_episode.find(fmt::format("{}/{}", r.scene_type(), r.episode()));
      if (it != scene_by_episode.end()) return *it->second;
      return std::nullopt;
    };
    write_report(in);
  } catch (const std::exception& e) {
    std::cerr << "quadnav bench: writing the report: " << e.what() << "\n";
    return services::kExitFailure;
  }
  std::cout << summary_table(aggregate(all)) << "report: " << (o.out / "report.md").string() << "\n"
            << worker_summary(new_records, o.out.string());
  // failed episodes fail the run however many runs ago they were recorded
  std::set<std::string> wanted;
  for (const EpisodeJob* j : chosen) wanted.insert(episode_key(*j));
  size_t failed = 0;
  for (const auto& r : all) failed += wanted.count(episode_key(r)) && r.outcome() == "failed";
  if (failed > 0) {
    std::cerr << fmt::format(
        "quadnav bench: {} episode(s) failed (their worker died twice under them; reasons in "
        "{}/report.md): rerun with --retry-failed to run them again\n",
        failed, o.out.string());
    return services::kExitFailure;
  }
  return services::kExitOk;
}

}  // namespace

int run_benchmark(const BenchOptions& o, services::Shutdown& shutdown) {
  SuiteSpec suite;
  std::vector<EpisodeJob> jobs;
  std::vector<const EpisodeJob*> chosen;  // the jobs this run asks for (--policy, --scene-type)
  std::string dds_xml;
  std::string source;  // what the episodes are drawn from, as the folder records it
  std::map<std::string, std::vector<std::string>> models;  // "file=digest" by policy
  int episodes_asked = 0;                                  // per policy and scene type
  try {
    suite = suite_named(o.suite, o.models_dir);
    const int episodes = o.episodes > 0 ? o.episodes : suite.default_episodes;
    const int path_objects = o.path_objects > 0 ? o.path_objects : sim::kSmallObjectsPerScene;
    std::vector<uint64_t> seeds = o.seeds;
    if (seeds.empty()) seeds.assign(sim::kTestSeeds.begin(), sim::kTestSeeds.end());
    check_filter("--policy", "policy", o.policies, suite.policies,
                 [](const PolicySpec& x) { return x.name; });
    const bool navigates =
        std::any_of(suite.policies.begin(), suite.policies.end(), [&](const PolicySpec& x) {
          return x.nav_policy &&
                 (o.policies.empty() ||
                  std::find(o.policies.begin(), o.policies.end(), x.name) != o.policies.end());
        });
    if (!navigates && o.nav_unstick != kDefaultBenchNavUnstick) {
      // recorded, it would refuse a rerun whose episodes play out the same
      throw std::invalid_argument(fmt::format(
          "--nav-unstick {}: no policy this run asks for navigates (suite {} drives the robot "
          "itself), so there is nothing for it to change",
          o.nav_unstick, suite.name));
    }
    if (o.configs_only) {
      if (o.policies.size() != 1) {
        throw std::invalid_argument(
            "--configs-only writes one policy's service configs: give exactly one --policy");
      }
      const auto it = std::find_if(suite.policies.begin(), suite.policies.end(),
                                   [&](const PolicySpec& x) { return x.name == o.policies[0]; });
      fs::create_directories(o.out);
      write_worker_configs(*it, o.models_dir, o.actuation_delay_ticks, o.nav_unstick, o.out);
      std::cout << fmt::format("{} {}: sim.yaml, controller.yaml, perception.yaml in {}\n",
                               suite.name, it->name, o.out.string());
      return services::kExitOk;
    }
    check_filter("--scene-type", "scene type", o.scene_types, suite.scene_types,
                 [](const SceneType& x) { return x.name; });
    const bool straight = std::any_of(suite.scene_types.begin(), suite.scene_types.end(),
                                      [](const SceneType& x) { return x.straight; });
    if (o.path_objects > 0 && !straight) {
      throw std::invalid_argument(fmt::format(
          "--path-objects {}: suite {} has no straight paths (its scenes come with their own "
          "small objects); it is for table4",
          o.path_objects, suite.name));
    }
    const auto selected = [&](const std::vector<std::string>& only, const std::string& name) {
      return only.empty() || std::find(only.begin(), only.end(), name) != only.end();
    };
    // row by row: a row the scene files do not fit is an error only when this run asks for it
    // (its recorded episodes, if any, are still reported)
    for (const auto& type : suite.scene_types) {
      SuiteSpec one = suite;
      one.scene_types = {type};
      try {
        for (auto& j : suite_jobs(one, episodes, seeds, o.scene_files, path_objects)) {
          if (o.loose_objects) sim::loosen_small_objects(j.scene);
          jobs.push_back(std::move(j));
        }
      } catch (const std::invalid_argument&) {
        if (selected(o.scene_types, type.name)) throw;
      }
    }
    std::stable_sort(jobs.begin(), jobs.end(), [&](const EpisodeJob& a, const EpisodeJob& b) {
      auto rank = [&](const std::string& name) {
        for (size_t k = 0; k < suite.policies.size(); ++k) {
          if (suite.policies[k].name == name) return k;
        }
        return suite.policies.size();
      };
      return rank(a.policy.name) < rank(b.policy.name);
    });
    for (size_t k = 0; k < jobs.size(); ++k) jobs[k].index = k;
    source = scene_source(seeds, o.scene_files);
    if (path_objects != sim::kSmallObjectsPerScene) {
      source += fmt::format(", {} objects a path", path_objects);
    }
    episodes_asked = episodes;
    // episode i runs on file (or seed) i modulo their count
    const size_t pool = o.scene_files.empty() ? seeds.size() : o.scene_files.size();
    if (static_cast<size_t>(episodes) < pool) {
      std::cout << fmt::format(
          "quadnav bench: note: {} episode{} per policy and scene type use only the first {} of "
          "the {} {} given\n",
          episodes, episodes == 1 ? "" : "s", episodes, pool,
          o.scene_files.empty() ? "seeds" : "scene files");
    }
    const uint32_t last_domain = o.first_domain + static_cast<uint32_t>(std::max(o.workers, 1)) - 1;
    if (last_domain > 232) {
      throw std::invalid_argument(fmt::format(
          "--first-domain {} with {} workers reaches DDS domain {}; Cyclone's domains end at "
          "232",
          o.first_domain, o.workers, last_domain));
    }
    for (const auto& j : jobs) {
      if (selected(o.policies, j.policy.name) && selected(o.scene_types, j.scene_type.name)) {
        chosen.push_back(&j);
      }
    }
    std::set<std::string> chosen_policies;
    for (const EpisodeJob* j : chosen) chosen_policies.insert(j->policy.name);
    if (o.attach && chosen_policies.size() != 1) {
      std::string names;
      for (const auto& pol : suite.policies) names += (names.empty() ? "" : ", ") + pol.name;
      throw std::invalid_argument(fmt::format(
          "--attach runs on services that are already configured, so it runs one policy: give "
          "--policy NAME (suite {} has: {}) and configure perception_service for it",
          suite.name, names));
    }
    services::refuse_shared_memory(o.dds_config, "quadnav bench");
    dds_xml = services::resolve_dds_config(o.dds_config);
    // every file the chosen policies' perception_service will load, before any worker starts
    for (const auto& pol : suite.policies) {
      if (!chosen_policies.count(pol.name)) continue;
      if (!pol.foothold_model.empty() && !fs::exists(pol.foothold_model)) {
        throw std::invalid_argument(fmt::format(
            "policy '{}' needs {}: train it with `quadnav train foothold` (the n-step snapshots) "
            "or pass --models DIR",
            pol.name, pol.foothold_model));
      }
      if (o.models_dir.empty()) continue;  // the shipped models
      const char* trained_by = nullptr;
      std::string file;
      if (pol.nav_policy && !fs::exists(o.models_dir / "nav_policy.pt")) {
        file = "nav_policy.pt";
        trained_by = "quadnav train nav";
      } else if (pol.foothold && pol.foothold_model.empty() && pol.foothold_mode == "policy" &&
                 !fs::exists(o.models_dir / "foothold_policy.pt")) {
        file = "foothold_policy.pt";
        trained_by = "quadnav train foothold";
      } else if (pol.foothold && pol.foothold_model.empty() && pol.foothold_mode == "rl" &&
                 !fs::exists(o.models_dir / "foothold_rl.pt")) {
        file = "foothold_rl.pt";
        trained_by = "quadnav train foothold-rl";
      }
      if (trained_by != nullptr) {
        const std::string need =
            fmt::format("policy '{}' needs {}", pol.name, (o.models_dir / file).string());
        throw std::invalid_argument(
            o.models_given
                ? fmt::format("{}: train it with `{}`, copy it there, or leave out --models", need,
                              trained_by)
                : fmt::format("{}, a shipped model missing from this install: train it with "
                              "`{}` and pass --models DIR, or reinstall",
                              need, trained_by));
      }
    }
    // attached services load their own checkpoints, which this host cannot see
    if (!o.attach) {
      models = model_digests(suite, chosen_policies, o.models_dir);
      for (auto& j : jobs) j.policy.checkpoints = models[j.policy.name];
    }
  } catch (const std::exception& e) {
    std::cerr << "quadnav bench: " << e.what() << "\n";
    return services::kExitUsage;
  }
  if (o.workers < 1) {
    std::cerr << "quadnav bench: --workers must be at least 1\n";
    return services::kExitUsage;
  }
  // the folder and what it holds: a problem here is the user's to fix, and loses nothing
  const fs::path episodes_file = o.out / "episodes.qnrec";
  std::vector<records::EpisodeRecord> done;
  std::optional<records::RecordWriter> writer;
  try {
    // checked before anything is written; then again under the record file's lock (a second
    // bench on the same folder is refused by it), and only then is suite.txt written
    check_run_folder(o, suite.name, source, models, episodes_file, false);
    try {
      writer.emplace(records::RecordWriter::open(episodes_file.string(), records::kEpisodes));
    } catch (const records::RecordError& e) {
      throw std::runtime_error(
          fmt::format("cannot take {} (is another quadnav bench running on this folder?): {}",
                      o.out.string(), e.what()));
    }
    done = check_run_folder(o, suite.name, source, models, episodes_file, true);
  } catch (const std::exception& e) {
    std::cerr << "quadnav bench: " << e.what() << "\n";
    return services::kExitUsage;
  }
  try {
    return run_jobs(o, suite, jobs, chosen, dds_xml, episodes_asked, done, *writer, episodes_file,
                    shutdown);
  } catch (const std::exception& e) {
    std::cerr << fmt::format("\nquadnav bench: {}; what was recorded in {} is kept\n", e.what(),
                             episodes_file.string());
    return services::kExitFailure;
  }
}

}  // namespace quadnav::orchestrator

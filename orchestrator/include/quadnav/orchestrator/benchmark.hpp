#pragma once
// `quadnav bench`: the paper's evaluation suites as PointNav episodes over DDS, on W worker
// process sets (sim_service + controller_service + perception_service, each set on its own DDS
// domain), recorded episode by episode so that a rerun resumes and a dead worker loses nothing.

#include <array>
#include <cmath>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "quadnav/services/shutdown.hpp"
#include "quadnav/sim/scene.hpp"
#include "quadnav/sim/scene_generator.hpp"
#include "records.pb.h"

namespace quadnav::orchestrator {

/// One foothold/navigation combination under test.
struct PolicySpec {
  std::string name;            ///< ours | base-nav | heuristic | rl | n100 | front-only | ...
  bool foothold = true;        ///< perception publishes foothold offsets
  std::string foothold_model;  ///< checkpoint; empty: the shipped one
  std::string foothold_mode = "policy";  ///< policy | heuristic | rl | fixed
  bool nav_policy = true;  ///< false: the orchestrator drives straight at 0.3 m/s (Table 4)
  /// foothold_mode fixed: FR x, FR y, FL x, FL y in metres, held for every frame
  std::array<double, 4> fixed_offsets_m{};
  /// What the run's perception_service loads for it, as "file=digest" (EpisodeRecord's
  /// `checkpoints`); filled by run_benchmark, empty with --attach.
  std::vector<std::string> checkpoints{};
};

/// How the scenes of one row of a table are made.
struct SceneType {
  std::string name;       ///< static | dynamic
  bool straight = false;  ///< the 5 m straight path of Table 4 instead of a PointNav room
  bool dynamic = false;   ///< small objects relocate, people walk
  bool move_target = false;
  bool movers = true;       ///< keep the walking people of dynamic scenes
  bool relocations = true;  ///< keep the small objects' relocations of dynamic scenes
};

struct SuiteSpec {
  std::string name;
  std::string description;
  std::vector<PolicySpec> policies;
  std::vector<SceneType> scene_types;
  int default_episodes = 20;     ///< per (policy, scene type); the paper: 500
  double max_duration_s = 90.0;  ///< sim time before an episode is a timeout
};

/// The named suites: table2, table3, table4, ablation-cameras. `models_dir` holds the
/// foothold snapshots table4 uses (foothold_n<N>.pt). Throws std::invalid_argument naming the
/// known suites for any other name.
SuiteSpec suite_named(const std::string& name, const std::filesystem::path& models_dir);
std::vector<std::string> suite_names();

/// One episode to run.
struct EpisodeJob {
  size_t index = 0;     ///< position in this run's job list (the order workers take them in)
  uint64_t number = 0;  ///< the episode's number within its policy and scene type, 0..n-1
  PolicySpec policy;
  SceneType scene_type;
  sim::Scene scene;
  uint64_t seed = 0;  ///< the episode's noise seed
};

/// The episodes of a suite: for each policy and scene type, episodes 0..n-1 on the scene seeds
/// `seeds` in turn (task k of a seed on its k-th visit), or on the given scene files in turn
/// (with the scene type's switches applied: a static row drops a file's people and
/// relocations). Episode i is the same task, on the same scene with the same noise seed, for
/// every policy and whatever n is, so a longer run extends a shorter one. Throws
/// std::invalid_argument for scene files given to a suite that makes its own (table4's
/// straight paths), or a file that does not parse (naming it).
std::vector<EpisodeJob> suite_jobs(const SuiteSpec& suite, int episodes,
                                   const std::vector<uint64_t>& seeds,
                                   const std::vector<std::filesystem::path>& scene_files,
                                   int path_objects = sim::kSmallObjectsPerScene);

/// The episode worker `worker` takes next from a non-empty `queue`, given each worker's
/// policy (`policy_of`, "" before its first): the first of its own policy; else the first of
/// a policy no other worker runs; else the front. A worker then restarts its services only
/// when its policy runs out, not whenever the queue's order changes policy, and two workers
/// start on two policies rather than share one and both restart for the next.
std::deque<const EpisodeJob*>::iterator pick_job(std::deque<const EpisodeJob*>& queue, int worker,
                                                 const std::vector<std::string>& policy_of);

/// The nav_unstick the benchmark's perception_service runs with unless --nav-unstick says
/// otherwise: perception_service's own default.
inline constexpr const char* kDefaultBenchNavUnstick = "off";

struct BenchOptions {
  std::string suite;
  int episodes = -1;  ///< per cell; -1: the suite's default
  int workers = 1;
  std::filesystem::path out;
  std::vector<std::filesystem::path> scene_files;
  std::vector<uint64_t> seeds;    ///< empty: the held-out test seeds
  std::filesystem::path bin_dir;  ///< where the service executables are
  std::filesystem::path models_dir;
  bool models_given = false;  ///< --models was given (else models_dir is the shipped folder)
  /// Worker k's DDS domain: given (first_domain_given), first_domain + k, each refused when
  /// another process set on this machine holds it; else the first free ones from first_domain.
  uint32_t first_domain = 40;
  bool first_domain_given = false;
  /// How long a started (or, with attach, an awaited) worker's services have to report READY.
  double ready_timeout_s = 60.0;
  /// Run on process sets that are already up (started by systemd, `quadnav launch`, compose or
  /// on other hosts) instead of starting them: worker k is the sim_service,
  /// controller_service and perception_service that report READY on first_domain + k. A
  /// running perception_service cannot be reconfigured, so this needs exactly one policy.
  bool attach = false;
  /// auto: with 2 or more started workers, each set's processes (and the orchestrator's
  /// thread for it) run on their own share of the CPUs (worker_cpu_sets); off: wherever the
  /// kernel puts them. Attached workers are never pinned.
  std::string cpu_affinity = "auto";
  /// The sim's actuation_delay_ticks in every started set (and --configs-only's sim.yaml): 1,
  /// as on the robot, applies the answer to a state one tick later, so the sim steps while the
  /// controller computes and one set is a two-stage pipeline; 0 applies it at once, and one
  /// set runs serially. Episodes play out differently, so a folder holds one value.
  int actuation_delay_ticks = 1;
  /// perception_service's nav_unstick in every started set that navigates (and --configs-only's
  /// perception.yaml): what the commands of a robot that has stalled become (off: the policy's
  /// own, as in the paper). Episodes play out differently, so a folder holds one value.
  std::string nav_unstick = kDefaultBenchNavUnstick;
  /// The small objects are loose rigid bodies of their YCB masses (sim::loosen_small_objects)
  /// that a foot can push, tip or slide off, instead of fixed in place. Episodes play out
  /// differently, so a folder holds one value. A scene file's own mass_kg is used either way.
  bool loose_objects = false;
  /// Small objects on each of table4's straight paths; 0: the paper's 5. Other counts are other
  /// scenes (recorded with the seeds in suite.txt). Refused for a suite without straight paths.
  int path_objects = 0;
  std::vector<std::string> policies;     ///< run only these policies; empty: all of the suite
  std::vector<std::string> scene_types;  ///< run only these scene types; empty: all
  /// The orchestrator's DDS config (and the started workers'): a file, 'loopback' or 'env'.
  std::string dds_config = "loopback";
  std::string log_level = "warn";
  std::string command_line;
  bool progress = true;
  /// Run again the episodes recorded as failed (a worker died twice under them); the new
  /// record replaces the old one in the report.
  bool retry_failed = false;
  /// Test hook: after this many finished episodes, SIGKILL worker 0's sim_service once.
  int kill_worker_after = -1;
  /// Write the configs the services of the one policy's workers get (sim.yaml,
  /// controller.yaml, perception.yaml) to `out` and run nothing: for process sets started by
  /// others (compose, systemd, quadnav launch) that attach then uses.
  bool configs_only = false;
};

/// Runs the suite into options.out: episodes.qnrec (one EpisodeRecord per finished episode),
/// scenes/, workers/<k>/ (process logs), results.json, report.md, plots. Resumes when out
/// already holds this suite. Returns the exit code: 0 done, 1 failed, 2 bad input.
int run_benchmark(const BenchOptions& options, services::Shutdown& shutdown);

/// `s` with every byte that is not part of a whole UTF-8 character replaced by '?'. The bench
/// passes every string of an episode record through it before writing: Protobuf will not read
/// back a string field that is not UTF-8, and text from DDS is cut at a byte limit, perhaps
/// inside a character.
std::string valid_utf8(const std::string& s);

/// What identifies a recorded episode across runs of one folder: policy, scene type, episode
/// number, scene seed and task. A rerun skips the jobs whose key is recorded.
std::string episode_key(const records::EpisodeRecord& r);
std::string episode_key(const EpisodeJob& j);

/// What an episode does, as far as a run folder is concerned: raised by every change that
/// makes the same episode (task, noise seed, policy) play out differently (the physics, the
/// scenes, the controller, the services' timing, the shipped models), so that a rerun on a folder
/// recorded before it is refused instead of mixing two versions' results. docs/benchmark.md
/// lists each revision.
inline constexpr int kEpisodeRevision = 7;

/// Success: within 2 x 0.4875 m of the goal (Ren et al. 2023, section 5.1.3).
inline constexpr double kBenchSuccessRadiusM = 2 * 0.4875;

/// Success on Table 4's straight path: the trunk has crossed the path's end (the goal), within
/// the success radius of the line. The radius alone ended the walk about a metre short, before
/// the objects on the path's last metre (they lie up to 0.3 m before its end).
inline bool walked_the_path(const Eigen::Vector2d& xy, const Eigen::Vector2d& goal) {
  return xy.x() >= goal.x() && std::abs(xy.y() - goal.y()) <= kBenchSuccessRadiusM;
}

/// Ends an episode whose robot has stopped against something: after the first 20 s, under
/// 0.15 m travelled in the last 15 s of sim time with a collision in that window (a contact's
/// start, or a contact held through a front frame: the benchmark calls collision() for both,
/// since revision 4). It remembers
/// the body of the latest collision, so the reason names what the robot was stuck against
/// (a person, a piece of furniture, a wall).
class StuckDetector {
 public:
  void collision(double t_s, std::string body);
  /// The position at sim time t_s; returns the reason when the robot is stuck, else "".
  std::string update(double t_s, const Eigen::Vector2d& xy);

 private:
  std::deque<std::pair<double, Eigen::Vector2d>> recent_;
  double last_collision_s_ = -1e300;
  std::string last_body_;
};

}  // namespace quadnav::orchestrator

#pragma once
// Helpers shared by quadnav tests: child processes, waiting, random samples, domain ids.

#include <signal.h>
#include <sys/types.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "quadnav/services/messages.hpp"

namespace quadnav::testing {

/// DDS domain ids: each test that touches DDS owns one, so tests run in parallel without
/// seeing each other. Keep them unique across the tree.
namespace domains {
inline constexpr uint32_t kDdsUnit = 101;
inline constexpr uint32_t kRoundTrip = 102;
inline constexpr uint32_t kIsolationA = 103;
inline constexpr uint32_t kIsolationB = 104;
inline constexpr uint32_t kLauncherKill = 106;
inline constexpr uint32_t kLauncherRestart = 107;
inline constexpr uint32_t kLauncherSignal = 108;
inline constexpr uint32_t kRoundTripMalformed = 109;
// one per service executable: sim, controller, perception
inline constexpr uint32_t kServiceLifecycleBase = 110;
inline constexpr uint32_t kSimService = 113;
inline constexpr uint32_t kControllerService = 114;
inline constexpr uint32_t kPerceptionService = 115;
inline constexpr uint32_t kSystemdNotify = 116;
// DDS Security: one per case of integration/security_test (its governance covers 117-119)
inline constexpr uint32_t kSecurity = 117;
inline constexpr uint32_t kSecurityUnauthenticated = 118;
inline constexpr uint32_t kSecurityOtherCa = 119;
// hosts in network namespaces (integration/multihost_test)
inline constexpr uint32_t kMultiHostEpisode = 120;
inline constexpr uint32_t kMultiHostLinkCut = 121;
// integration/fault_test: kill -9 of one service mid-benchmark, one domain per service
inline constexpr uint32_t kFaultKillSim = 122;
inline constexpr uint32_t kFaultKillController = 123;
inline constexpr uint32_t kFaultKillPerception = 124;
inline constexpr uint32_t kFaultFlood = 125;
inline constexpr uint32_t kFaultKillControllerRealtime = 126;
inline constexpr uint32_t kFaultKillPerceptionRealtime = 127;
// integration/perception_service_test: the RL foothold baseline's case
inline constexpr uint32_t kPerceptionServiceRl = 128;
// integration/train_cli_test: `quadnav train nav --dds-envs` (2 environments: 129, 130)
inline constexpr uint32_t kTrainNavDds = 129;
inline constexpr uint32_t kTrainNavDdsKill = 131;
inline constexpr uint32_t kTrainNavDdsStop = 132;
// services/dds_test: the shm configuration over iceoryx
inline constexpr uint32_t kDdsShm = 133;
// integration/controller_service_test: a stale ground truth at an episode's start
inline constexpr uint32_t kControllerStaleTruth = 134;
// integration/dds_nav_env_test: contacts held over DDS
inline constexpr uint32_t kDdsNavEnvContacts = 135;
// integration/perception_service_test: foothold_mode fixed
inline constexpr uint32_t kPerceptionServiceFixed = 136;
// integration/sim_service_test: an unanswered frame sent again
inline constexpr uint32_t kSimServiceResend = 137;
// integration/perception_service_test: on sim time, a new episode ends the wait for a state
inline constexpr uint32_t kPerceptionServiceEpisodes = 138;
// integration/controller_service_test: on sim time, the estimates frames pair with
inline constexpr uint32_t kControllerFrameEstimates = 139;
// integration/controller_service_test: joint states whose tick is 0, as on hardware, stop
inline constexpr uint32_t kControllerHardwareTicks = 140;
// integration/sim_service_test: a stopped sim, and one waiting on a dead controller, sleep
inline constexpr uint32_t kSimServiceIdle = 141;
inline constexpr uint32_t kSimServiceDeadController = 142;
// integration/controller_service_test: Kalman mode does not start from the last episode's IMU
inline constexpr uint32_t kControllerKalmanReset = 143;
// integration/launcher_test: an optional process that never becomes healthy
inline constexpr uint32_t kLauncherOptional = 144;
// services/dds_test: a health loop that stops beating; integration/launcher_test and
// deploy_test: a stalled process under the launcher and under systemd's watchdog
inline constexpr uint32_t kHealthStall = 145;
inline constexpr uint32_t kLauncherStall = 146;
inline constexpr uint32_t kSystemdStall = 147;
// integration/controller_service_test: an answer to a frame far ahead of the one named
inline constexpr uint32_t kControllerStrayAnswer = 148;
// integration/controller_service_test: joint states a sim step other than the tick apart
inline constexpr uint32_t kControllerTick = 149;
// integration/dds_nav_env_test and train_cli_test: the concrete robot over DDS (past 150 +
// a few, where `quadnav train nav --dds-envs` starts by default)
inline constexpr uint32_t kDdsNavEnvConcrete = 155;
inline constexpr uint32_t kTrainNavDdsConcrete = 156;
inline constexpr uint32_t kTrainNavDdsConcreteKill = 157;
// integration/sim_service_test: a refused joint command answers its tick
inline constexpr uint32_t kSimServiceRefusedCommand = 158;
// integration/deploy_test: health samples rarer than systemd's watchdog period
inline constexpr uint32_t kSystemdSlowHealth = 159;
inline constexpr uint32_t kSystemdSlowHealthStall = 105;
/// `quadnav bench` workers use kBenchFirst + k; each test gets its own block of 4
/// (0, 4, 8: the bench tests; 12: the hung worker; 16: the held domain; 20, 24: runs that
/// repeat; 28, 29: attached sets running other policies; 32: a perception whose main loop stalls)
inline constexpr uint32_t kBenchFirst = 160;
}  // namespace domains

/// The loopback DDS config every test uses.
std::string loopback_config();

/// A child process started with fork/exec; killed (SIGKILL) and reaped on destruction unless
/// it already ended.
class ChildProcess final {
 public:
  /// Starts `argv[0]` with its output appended to `log_path` (or inherited when empty) and
  /// `env` added to this process's environment.
  ChildProcess(std::vector<std::string> argv, const std::map<std::string, std::string>& env = {},
               const std::string& log_path = {});
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  pid_t pid() const { return pid_; }
  void signal(int sig) const;
  /// Waits up to `timeout` for the process to end; true with `status` set when it did.
  bool wait_exit(std::chrono::milliseconds timeout, int* status = nullptr);
  bool running();

 private:
  pid_t pid_ = -1;
  bool reaped_ = false;
  int status_ = 0;
};

/// Runs a command to completion; returns its exit code (128 + signal when killed) and puts
/// stdout and stderr together in `output`.
int run_command(const std::vector<std::string>& argv, std::string* output,
                const std::map<std::string, std::string>& env = {},
                std::chrono::milliseconds timeout = std::chrono::seconds(30));

/// Polls `condition` every 5 ms until it holds or `timeout` passes.
bool wait_until(const std::function<bool()>& condition, std::chrono::milliseconds timeout);

/// The whole file as a string (empty when it cannot be read).
std::string read_text(const std::filesystem::path& path);

/// A fresh temporary folder, removed on destruction.
class TempDir final {
 public:
  TempDir();
  ~TempDir();
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

/// True while a process with this pid exists (and is not a zombie of ours).
bool process_alive(pid_t pid);

/// The CPU time (user and system) a live process has used so far, in seconds; -1 when it
/// cannot be read.
double cpu_seconds(pid_t pid);

// Valid samples with every field set from `rng`, for round trips.
void fill_random(msg::Clock& s, std::mt19937_64& rng);
void fill_random(msg::DepthFrame& s, std::mt19937_64& rng);
void fill_random(msg::GrayFrame& s, std::mt19937_64& rng);
void fill_random(msg::Imu& s, std::mt19937_64& rng);
void fill_random(msg::JointState& s, std::mt19937_64& rng);
void fill_random(msg::StateEstimate& s, std::mt19937_64& rng);
void fill_random(msg::GroundTruth& s, std::mt19937_64& rng);
void fill_random(msg::ComCommand& s, std::mt19937_64& rng);
void fill_random(msg::FootholdOffset& s, std::mt19937_64& rng);
void fill_random(msg::NavGoal& s, std::mt19937_64& rng);
void fill_random(msg::JointCommand& s, std::mt19937_64& rng);
void fill_random(msg::EpisodeControl& s, std::mt19937_64& rng);
void fill_random(msg::EpisodeStatus& s, std::mt19937_64& rng);
void fill_random(msg::EpisodeEvent& s, std::mt19937_64& rng);
void fill_random(msg::Health& s, std::mt19937_64& rng);

}  // namespace quadnav::testing

#pragma once
// Starts the processes of a launch set, waits until each is healthy, and keeps them running.

#include <sys/types.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "quadnav/orchestrator/launch_set.hpp"
#include "quadnav/services/dds.hpp"
#include "quadnav/services/logging.hpp"
#include "quadnav/services/shutdown.hpp"

namespace quadnav::orchestrator {

/// Runs one launch set. Each child gets its own process group, its output in
/// RUN_DIR/<name>.log, QUADNAV_NAME, QUADNAV_DOMAIN and CYCLONEDDS_URI, and dies with the
/// supervisor (PR_SET_PDEATHSIG). Every start, readiness, exit and restart is written to
/// RUN_DIR/events.jsonl with a wall-clock stamp.
class Supervisor final {
 public:
  Supervisor(LaunchSet set, std::filesystem::path run_dir, services::Logger log);
  ~Supervisor();
  Supervisor(const Supervisor&) = delete;
  Supervisor& operator=(const Supervisor&) = delete;

  /// Starts every process and supervises until `shutdown` is requested, `duration` passes,
  /// a required process is gone for good, or a process misses its ready timeout. Stops them
  /// all before returning 0 (asked to stop) or 1 (a failure, logged).
  int run(services::Shutdown& shutdown, std::optional<std::chrono::milliseconds> duration);

  /// Stops every running child: SIGTERM, then SIGKILL after the set's stop timeout.
  void stop_all();

  const std::filesystem::path& run_dir() const { return run_dir_; }

 private:
  struct Child {
    const ProcessSpec* spec = nullptr;
    pid_t pid = -1;
    int restarts = 0;
    bool ready = false;
    int64_t started_ns = 0;
    int64_t restart_at_ns = 0;  // when a pending restart is due; 0: none pending
    int64_t last_health_ns = 0;
    bool gone = false;  // exited and will not be restarted
    // why this launcher killed it (no ready in time, no health, a failure it did not exit
    // on), until it is reaped; empty: not killed by the launcher
    std::string killed_for;
    int64_t failed_since_ns = 0;  // the first of the FAILED samples it sends now; 0: none
    std::string failure;          // what that sample said
  };

  void start(Child& child);
  void reap();
  void on_exit(Child& child, int status);
  void poll_health();
  void event(const std::string& kind, const Child* child, const std::string& detail = {});
  services::Participant& participant_for(uint32_t domain);

  LaunchSet set_;
  std::filesystem::path run_dir_;
  services::Logger log_;
  std::vector<Child> children_;
  std::FILE* events_ = nullptr;
  std::map<uint32_t, std::unique_ptr<services::Participant>> participants_;
  std::map<uint32_t, std::unique_ptr<services::Topic<msg::Health>>> health_topics_;
  std::map<uint32_t, std::unique_ptr<services::Reader<msg::Health>>> health_readers_;
  std::unique_ptr<services::RejectLog> rejects_;
  bool failed_ = false;
  std::string failure_;
};

}  // namespace quadnav::orchestrator

#pragma once
// SIGINT and SIGTERM turned into a flag and a wake-up, so a service stops cleanly within 1 s.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace quadnav::services {

/// The process's shutdown request. install() must run first in main, before any thread is
/// started: it blocks SIGINT and SIGTERM in the calling thread (threads started later inherit
/// the mask) and starts a watcher thread that waits for them with sigwait.
class Shutdown final {
 public:
  static Shutdown& install();

  bool requested() const { return requested_.load(); }
  /// The signal that asked for shutdown, or 0 if none did (yet, or it was asked by code).
  int signal_number() const { return signal_.load(); }
  /// Asks for shutdown from code, as a signal would.
  void request();
  /// Sleeps up to `timeout`; true when shutdown was requested.
  bool wait_for(std::chrono::nanoseconds timeout);
  /// Runs `wake` once shutdown is requested (at once if it already was), e.g. to trigger a
  /// guard condition a waitset sleeps on.
  void on_request(std::function<void()> wake);
  /// Removes every registered wake-up (call before the objects they touch go away).
  void clear_wakeups();

  /// Unblocks SIGINT and SIGTERM: for a forked child just before exec.
  static void restore_signal_mask();

 private:
  Shutdown() = default;
  void start_watcher();

  std::atomic<bool> requested_{false};
  std::atomic<int> signal_{0};
  std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<std::function<void()>> wakeups_;
};

}  // namespace quadnav::services

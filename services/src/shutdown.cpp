#include "quadnav/services/shutdown.hpp"

#include <pthread.h>
#include <signal.h>

namespace quadnav::services {
namespace {

sigset_t shutdown_signals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  return set;
}

}  // namespace

Shutdown& Shutdown::install() {
  static Shutdown* instance = [] {
    auto* s = new Shutdown();  // lives until exit: the watcher thread refers to it
    s->start_watcher();
    return s;
  }();
  return *instance;
}

void Shutdown::start_watcher() {
  sigset_t set = shutdown_signals();
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  std::thread([this, set] {
    int sig = 0;
    if (sigwait(&set, &sig) == 0) {
      signal_.store(sig);
      request();
    }
  }).detach();
}

void Shutdown::request() {
  // wake-ups run under the lock so clear_wakeups() cannot race with them
  std::lock_guard lock(mutex_);
  requested_.store(true);
  cv_.notify_all();
  for (auto& wake : wakeups_) wake();
}

bool Shutdown::wait_for(std::chrono::nanoseconds timeout) {
  std::unique_lock lock(mutex_);
  return cv_.wait_for(lock, timeout, [this] { return requested_.load(); });
}

void Shutdown::on_request(std::function<void()> wake) {
  {
    std::lock_guard lock(mutex_);
    if (!requested_.load()) {
      wakeups_.push_back(std::move(wake));
      return;
    }
  }
  wake();
}

void Shutdown::clear_wakeups() {
  std::lock_guard lock(mutex_);
  wakeups_.clear();
}

void Shutdown::restore_signal_mask() {
  sigset_t set = shutdown_signals();
  pthread_sigmask(SIG_UNBLOCK, &set, nullptr);
}

}  // namespace quadnav::services

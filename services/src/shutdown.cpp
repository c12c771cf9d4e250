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

pthread_t g_watcher;

// A thread that was started before install() (a library's static initialiser, libtorch's pool
// among them) does not block the signals; the kernel may hand SIGTERM to it, where the default
// action would end the process without a clean stop. This handler passes it on to the watcher.
void forward_to_watcher(int sig) { pthread_kill(g_watcher, sig); }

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
  std::thread watcher([this, set] {
    // the first signal asks for the stop; later ones are swallowed while it runs, and the
    // thread stays alive so that forward_to_watcher() always has a target
    for (;;) {
      int sig = 0;
      if (sigwait(&set, &sig) == 0 && !requested_.load()) {
        signal_.store(sig);
        request();
      }
    }
  });
  g_watcher = watcher.native_handle();
  watcher.detach();
  struct sigaction action {};
  action.sa_handler = forward_to_watcher;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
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

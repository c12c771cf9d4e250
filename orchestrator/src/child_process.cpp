#include "quadnav/orchestrator/child_process.hpp"

#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <fmt/format.h>

#include "quadnav/services/shutdown.hpp"

namespace quadnav::orchestrator {

pid_t spawn_service(const ServiceLaunch& l) {
  // everything the child needs is built before fork: only async-signal-safe calls after it
  const std::string exe = l.exe.string();
  const std::string domain = std::to_string(l.domain);
  const std::string config = l.config.string();
  const std::string log = l.log.string();
  cpu_set_t cpus;
  CPU_ZERO(&cpus);
  for (const int cpu : l.cpus) {
    if (cpu < 0 || cpu >= CPU_SETSIZE) {
      throw std::runtime_error(fmt::format("cannot run {} on CPU {}: no such CPU", exe, cpu));
    }
    CPU_SET(cpu, &cpus);
  }
  // the log is opened here, close-on-exec (the service gets it as stdout and stderr only)
  const int out = open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (out < 0) {
    throw std::runtime_error(
        fmt::format("cannot open {}'s log {}: {}", exe, log, std::strerror(errno)));
  }
  const std::string exec_failed = "cannot run " + exe + "\n";
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) {
    const int err = errno;
    close(out);
    throw std::runtime_error(fmt::format("cannot fork {}: {}", exe, std::strerror(err)));
  }
  if (pid == 0) {
    setpgid(0, 0);
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() != parent) _exit(1);  // the parent died before the line above
    // the parent's handlers forward to a thread this process does not have: a stop signal
    // before the exec must stop it, not vanish
    signal(SIGINT, SIG_DFL);
    signal(SIGTERM, SIG_DFL);
    services::Shutdown::restore_signal_mask();
    // a mask the kernel refuses (CPUs gone offline since) leaves the service where its
    // parent runs: slower, not wrong
    if (!l.cpus.empty()) sched_setaffinity(0, sizeof cpus, &cpus);
    dup2(out, STDOUT_FILENO);
    dup2(out, STDERR_FILENO);
    execl(exe.c_str(), exe.c_str(), "--domain", domain.c_str(), "--dds-config",
          l.dds_config.c_str(), "--config", config.c_str(), "--log-level", l.log_level.c_str(),
          static_cast<char*>(nullptr));
    [[maybe_unused]] const ssize_t n = write(STDERR_FILENO, exec_failed.data(), exec_failed.size());
    _exit(127);
  }
  close(out);
  setpgid(pid, pid);
  return pid;
}

bool set_process_cpus(pid_t pid, const std::vector<int>& cpus) {
  cpu_set_t set;
  CPU_ZERO(&set);
  for (const int cpu : cpus) {
    if (cpu < 0 || cpu >= CPU_SETSIZE) return false;
    CPU_SET(cpu, &set);
  }
  std::error_code ec;
  bool all = true;
  bool any = false;
  for (const auto& task :
       std::filesystem::directory_iterator(fmt::format("/proc/{}/task", pid), ec)) {
    const pid_t tid = static_cast<pid_t>(std::atoi(task.path().filename().c_str()));
    if (tid <= 0) continue;
    any = true;
    // a thread that ended meanwhile is no failure
    if (sched_setaffinity(tid, sizeof set, &set) != 0 && errno != ESRCH) all = false;
  }
  return any && all;
}

std::vector<int> allowed_cpus() {
  std::vector<int> cpus;
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) != 0) return cpus;
  for (int cpu = 0; cpu < CPU_SETSIZE; ++cpu) {
    if (CPU_ISSET(cpu, &set)) cpus.push_back(cpu);
  }
  return cpus;
}

std::vector<std::vector<int>> worker_cpu_sets(const std::vector<int>& cpus, int workers) {
  std::vector<std::vector<int>> sets(static_cast<size_t>(std::max(workers, 0)));
  const size_t n = cpus.size();
  if (workers < 2 || n < 2) return sets;
  const auto w = static_cast<size_t>(workers);
  if (n < w) {
    for (size_t k = 0; k < w; ++k) sets[k] = {cpus[k % n]};
    return sets;
  }
  size_t next = 0;
  for (size_t k = 0; k < w; ++k) {
    const size_t take = n / w + (k < n % w ? 1 : 0);
    sets[k].assign(cpus.begin() + static_cast<std::ptrdiff_t>(next),
                   cpus.begin() + static_cast<std::ptrdiff_t>(next + take));
    next += take;
  }
  return sets;
}

void stop_service(pid_t pid, std::chrono::milliseconds grace) {
  if (pid <= 0) return;
  kill(-pid, SIGTERM);
  const auto deadline = std::chrono::steady_clock::now() + grace;
  int status = 0;
  while (waitpid(pid, &status, WNOHANG) == 0) {
    if (std::chrono::steady_clock::now() > deadline) {
      kill(-pid, SIGKILL);
      waitpid(pid, &status, 0);
      return;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

std::string exit_reason(pid_t pid) {
  int status = 0;
  if (pid <= 0 || waitpid(pid, &status, WNOHANG) != pid) return {};
  return WIFSIGNALED(status) ? fmt::format("was killed by signal {}", WTERMSIG(status))
                             : fmt::format("exited with {}", WEXITSTATUS(status));
}

namespace {

std::filesystem::path lock_dir() {
  const char* env = std::getenv("QUADNAV_LOCK_DIR");
  return (env != nullptr && *env != '\0') ? std::filesystem::path(env)
                                          : std::filesystem::path("/tmp/quadnav-locks");
}

std::string read_holder(int fd) {
  char buf[512];
  const ssize_t n = pread(fd, buf, sizeof buf - 1, 0);
  std::string s(buf, n > 0 ? static_cast<size_t>(n) : 0);
  while (!s.empty() && (s.back() == '\n' || s.back() == '\0')) s.pop_back();
  return s.empty() ? "another process" : s;
}

}  // namespace

bool DomainLock::try_take(uint32_t domain, const std::string& holder, DomainLock* lock,
                          std::string* held_by) {
  const std::filesystem::path dir = lock_dir();
  std::error_code ec;
  if (std::filesystem::create_directories(dir, ec)) {
    // shared by every user of the machine, as the DDS domains are
    chmod(dir.c_str(), 01777);
  }
  const std::filesystem::path file = dir / fmt::format("domain-{}.lock", domain);
  // An existing lock is opened without O_CREAT: with fs.protected_regular (Debian sets 2) an
  // O_CREAT open of another user's file in a sticky world-writable folder fails with EACCES,
  // root's too. A new one is made with O_EXCL (another process may make it first: open that).
  // One this user may not write (made 0644 by an older quadnav) is locked read-only: flock
  // does not need write access, only the holder's description goes unwritten.
  int fd = -1;
  for (int attempt = 0; attempt < 3 && fd < 0; ++attempt) {
    fd = open(file.c_str(), O_RDWR | O_CLOEXEC);
    if (fd < 0 && errno == EACCES) fd = open(file.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0 && errno == ENOENT) {
      fd = open(file.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
      if (fd < 0 && errno != EEXIST) break;
    }
  }
  if (fd < 0) {
    throw std::runtime_error(
        fmt::format("cannot open the DDS domain lock {}: {} (set "
                    "QUADNAV_LOCK_DIR to a writable folder)",
                    file.string(), std::strerror(errno)));
  }
  // every user takes the same locks: not the umask's 0644 (the owner alone may change it)
  (void)fchmod(fd, 0666);
  if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    if (err == EWOULDBLOCK) *held_by = read_holder(fd);
    close(fd);
    if (err != EWOULDBLOCK) {
      throw std::runtime_error(
          fmt::format("cannot lock {}: {}", file.string(), std::strerror(err)));
    }
    return false;
  }
  const std::string text = fmt::format("pid {}: {}\n", getpid(), holder);
  if (ftruncate(fd, 0) != 0 || pwrite(fd, text.data(), text.size(), 0) < 0) {
    // the claim holds without its description; a refused run then says "another process"
  }
  *lock = DomainLock();
  lock->fd_ = fd;
  lock->domain_ = domain;
  return true;
}

DomainLock::DomainLock(DomainLock&& other) noexcept : fd_(other.fd_), domain_(other.domain_) {
  other.fd_ = -1;
}

DomainLock& DomainLock::operator=(DomainLock&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) close(fd_);
    fd_ = other.fd_;
    domain_ = other.domain_;
    other.fd_ = -1;
  }
  return *this;
}

DomainLock::~DomainLock() {
  if (fd_ >= 0) close(fd_);  // the description stays in the file; the lock is what counts
}

std::vector<DomainLock> claim_domains(uint32_t first, int count, bool exact,
                                      const std::string& holder) {
  constexpr uint32_t kLastDomain = 232;  // Cyclone's domain ids end here
  std::vector<DomainLock> locks;
  std::string held_by;
  for (uint32_t d = first; static_cast<int>(locks.size()) < count; ++d) {
    if (d > kLastDomain) {
      throw std::invalid_argument(
          fmt::format("only {} of the {} DDS domains needed are free on this machine from {} to {}",
                      locks.size(), count, first, kLastDomain));
    }
    DomainLock lock;
    if (DomainLock::try_take(d, holder, &lock, &held_by)) {
      locks.push_back(std::move(lock));
      continue;
    }
    if (exact) {
      // where the next `count` free domains in a row start, for the message
      uint32_t free_from = d + 1;
      for (uint32_t e = d + 1; e <= kLastDomain && e - free_from < static_cast<uint32_t>(count);
           ++e) {
        DomainLock probe;
        std::string ignored;
        if (!DomainLock::try_take(e, holder, &probe, &ignored)) free_from = e + 1;
      }
      throw std::invalid_argument(fmt::format(
          "DDS domain {} is in use on this machine by {}; two process sets on one domain would "
          "read each other's topics: wait for it, stop it, or start from a free domain (e.g. "
          "{})",
          d, held_by, free_from));
    }
  }
  return locks;
}

std::string log_tail(const std::filesystem::path& log, size_t bytes) {
  std::ifstream in(log);
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  return text.size() > bytes ? text.substr(text.size() - bytes) : text;
}

}  // namespace quadnav::orchestrator

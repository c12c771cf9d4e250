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

extern char** environ;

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
  // this environment, and this process as the holder of the domain the service joins
  // (services::DomainLock::try_share)
  const std::string claimed_by = fmt::format("{}={}", services::kClaimedByVariable, getpid());
  std::vector<std::string> env;
  for (char** e = environ; *e != nullptr; ++e) {
    if (std::strncmp(*e, claimed_by.c_str(), std::strlen(services::kClaimedByVariable) + 1) != 0)
      env.emplace_back(*e);
  }
  env.push_back(claimed_by);
  std::vector<char*> envp;
  for (std::string& e : env) envp.push_back(e.data());
  envp.push_back(nullptr);
  const char* const argv[] = {exe.c_str(),          "--domain", domain.c_str(), "--dds-config",
                              l.dds_config.c_str(), "--config", config.c_str(), "--log-level",
                              l.log_level.c_str(),  nullptr};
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
    execve(exe.c_str(), const_cast<char* const*>(argv), envp.data());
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

std::string log_tail(const std::filesystem::path& log, size_t bytes) {
  std::ifstream in(log);
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  return text.size() > bytes ? text.substr(text.size() - bytes) : text;
}

}  // namespace quadnav::orchestrator

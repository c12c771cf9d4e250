#include "quadnav/orchestrator/child_process.hpp"

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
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
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("cannot fork " + exe);
  if (pid == 0) {
    setpgid(0, 0);
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    services::Shutdown::restore_signal_mask();
    std::FILE* out = std::fopen(log.c_str(), "a");
    if (out != nullptr) {
      dup2(fileno(out), STDOUT_FILENO);
      dup2(fileno(out), STDERR_FILENO);
    }
    execl(exe.c_str(), exe.c_str(), "--domain", domain.c_str(), "--dds-config",
          l.dds_config.c_str(), "--config", config.c_str(), "--log-level", l.log_level.c_str(),
          static_cast<char*>(nullptr));
    std::fprintf(stderr, "cannot run %s\n", exe.c_str());
    _exit(127);
  }
  setpgid(pid, pid);
  return pid;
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

#include "quadnav/orchestrator/supervisor.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <thread>

#include <fmt/format.h>

#include "quadnav/services/domain_lock.hpp"
#include "quadnav/services/health.hpp"

extern char** environ;

namespace quadnav::orchestrator {
namespace {

using services::Clock;

constexpr auto kPollPeriod = std::chrono::milliseconds(20);
// how long a restarted process must run for its restart budget (max_restarts) to fill again
constexpr double kRestartBudgetResetS = 600.0;

std::string describe_status(int status) {
  if (WIFEXITED(status)) return fmt::format("exited with code {}", WEXITSTATUS(status));
  if (WIFSIGNALED(status)) {
    return fmt::format("killed by signal {} ({})", WTERMSIG(status), strsignal(WTERMSIG(status)));
  }
  return fmt::format("ended with status {}", status);
}

std::string json_escape(const std::string& text) {
  std::string out;
  for (char c : text) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      out += fmt::format("\\u{:04x}", static_cast<int>(c));
    } else {
      out += c;
    }
  }
  return out;
}

// the environment a child gets: ours, with the spec's and the launcher's variables on top
std::vector<std::string> child_environment(const ProcessSpec& spec, const std::string& dds_uri) {
  std::map<std::string, std::string> vars;
  for (char** e = environ; *e != nullptr; ++e) {
    const std::string entry(*e);
    const size_t eq = entry.find('=');
    if (eq != std::string::npos) vars[entry.substr(0, eq)] = entry.substr(eq + 1);
  }
  vars["CYCLONEDDS_URI"] = dds_uri;
  vars["QUADNAV_NAME"] = spec.name;
  vars["QUADNAV_DOMAIN"] = std::to_string(spec.domain);
  // quadnav launch holds the set's domains: a service started through a wrapper knows the
  // claim is its set's (services::DomainLock::try_share)
  vars[services::kClaimedByVariable] = std::to_string(getpid());
  for (const auto& [key, value] : spec.env) vars[key] = value;
  std::vector<std::string> out;
  for (const auto& [key, value] : vars) out.push_back(key + "=" + value);
  return out;
}

}  // namespace

Supervisor::Supervisor(LaunchSet set, std::filesystem::path run_dir, services::Logger log)
    : set_(std::move(set)), run_dir_(std::move(run_dir)), log_(std::move(log)) {
  std::filesystem::create_directories(run_dir_);
  const std::string events_path = (run_dir_ / "events.jsonl").string();
  events_ = std::fopen(events_path.c_str(), "a");
  if (events_ == nullptr) {
    throw std::runtime_error(events_path + ": cannot open for writing: " + std::strerror(errno));
  }
  rejects_ = std::make_unique<services::RejectLog>(log_);
  children_.resize(set_.processes.size());
  for (size_t i = 0; i < children_.size(); ++i) children_[i].spec = &set_.processes[i];
  // one participant per domain the set uses, each reading health
  for (const auto& spec : set_.processes) {
    if (spec.health) participant_for(spec.domain);
  }
}

Supervisor::~Supervisor() {
  stop_all();
  if (events_ != nullptr) std::fclose(events_);
}

services::Participant& Supervisor::participant_for(uint32_t domain) {
  auto it = participants_.find(domain);
  if (it != participants_.end()) return *it->second;
  auto participant = std::make_unique<services::Participant>(domain, set_.dds_config_xml);
  auto topic = std::make_unique<services::Topic<msg::Health>>(*participant);
  health_readers_[domain] =
      std::make_unique<services::Reader<msg::Health>>(*participant, *topic, rejects_.get());
  health_topics_[domain] = std::move(topic);
  return *(participants_[domain] = std::move(participant));
}

void Supervisor::event(const std::string& kind, const Child* child, const std::string& detail) {
  const std::string line = fmt::format(
      "{{\"wall_ns\": {}, \"event\": \"{}\", \"process\": \"{}\", \"pid\": {}, \"detail\": "
      "\"{}\"}}\n",
      Clock::wall_ns(), kind, child != nullptr ? child->spec->name : "",
      child != nullptr ? child->pid : 0, json_escape(detail));
  std::fputs(line.c_str(), events_);
  std::fflush(events_);
}

void Supervisor::start(Child& child) {
  const ProcessSpec& spec = *child.spec;
  const std::string log_path = (run_dir_ / (spec.name + ".log")).string();

  // everything the child needs is built before fork: after it, only async-signal-safe calls
  std::vector<std::string> args{spec.executable.string()};
  args.insert(args.end(), spec.args.begin(), spec.args.end());
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::vector<std::string> env = child_environment(spec, set_.dds_config_uri);
  std::vector<char*> envp;
  for (auto& e : env) envp.push_back(e.data());
  envp.push_back(nullptr);
  const std::string cwd = set_.base_dir.string();
  const int log_fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (log_fd < 0) throw std::runtime_error(log_path + ": cannot open: " + std::strerror(errno));
  const pid_t parent = getpid();

  const pid_t pid = fork();
  if (pid < 0) {
    close(log_fd);
    throw std::runtime_error(
        fmt::format("cannot start '{}': fork failed: {}", spec.name, std::strerror(errno)));
  }
  if (pid == 0) {
    // in its own group before any signal can reach it, with the default actions: the parent's
    // handlers forward to a thread this process does not have
    setpgid(0, 0);
    signal(SIGINT, SIG_DFL);
    signal(SIGTERM, SIG_DFL);
    services::Shutdown::restore_signal_mask();
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() != parent) _exit(126);
    dup2(log_fd, STDOUT_FILENO);
    dup2(log_fd, STDERR_FILENO);
    if (chdir(cwd.c_str()) != 0) {
      static const char msg[] = "quadnav launch: cannot enter the launch folder\n";
      (void)!write(STDERR_FILENO, msg, sizeof(msg) - 1);
      _exit(126);
    }
    execve(argv[0], argv.data(), envp.data());
    static const char msg[] = "quadnav launch: exec failed\n";
    (void)!write(STDERR_FILENO, msg, sizeof(msg) - 1);
    _exit(127);
  }
  close(log_fd);
  setpgid(pid, pid);  // also from the parent, so kill(-pid) works at once
  child.pid = pid;
  child.ready = !spec.health;
  child.started_ns = Clock::steady_ns();
  child.last_health_ns = 0;
  child.restart_at_ns = 0;
  log_->info("started {} (pid {}): {} {}", spec.name, pid, spec.executable.string(),
             fmt::join(spec.args, " "));
  event("started", &child, spec.executable.string());
  if (child.ready) event("ready", &child, "no health reporting");
}

void Supervisor::on_exit(Child& child, int status) {
  const ProcessSpec& spec = *child.spec;
  const std::string how = child.killed_for.empty() ? describe_status(status) : child.killed_for;
  child.killed_for.clear();
  child.failed_since_ns = 0;
  const double ran_s = static_cast<double>(Clock::steady_ns() - child.started_ns) * 1e-9;
  event("exited", &child, how);
  child.pid = -1;
  child.ready = false;
  const bool clean = WIFEXITED(status) && WEXITSTATUS(status) == 0;
  const bool wants_restart = spec.restart == RestartPolicy::kAlways ||
                             (spec.restart == RestartPolicy::kOnFailure && !clean);
  // a process that ran for a while since its last start has its whole budget again: four
  // crashes days apart are not a crash loop, and would otherwise stop the set for good
  if (ran_s >= kRestartBudgetResetS) child.restarts = 0;
  if (wants_restart && child.restarts < spec.max_restarts) {
    ++child.restarts;
    // each restart in a row waits twice as long as the one before, up to 30 s
    const auto delay = std::min<std::chrono::milliseconds>(
        spec.restart_delay * (int64_t{1} << std::min(child.restarts - 1, 16)),
        std::max<std::chrono::milliseconds>(spec.restart_delay, std::chrono::seconds(30)));
    child.restart_at_ns = Clock::steady_ns() + std::chrono::nanoseconds(delay).count();
    log_->warn("{} {} after {:.1f} s; restart {} of {} in {} ms (log: {})", spec.name, how, ran_s,
               child.restarts, spec.max_restarts, delay.count(),
               (run_dir_ / (spec.name + ".log")).string());
    return;
  }
  child.gone = true;
  const std::string why = wants_restart
                              ? fmt::format("no restarts left ({} used)", child.restarts)
                              : fmt::format("restart policy '{}'", to_string(spec.restart));
  if (spec.required) {
    failed_ = true;
    failure_ = fmt::format("required process {} {} after {:.1f} s; {}; see {}", spec.name, how,
                           ran_s, why, (run_dir_ / (spec.name + ".log")).string());
    log_->error("{}", failure_);
  } else {
    log_->warn("{} {} after {:.1f} s and stays down ({})", spec.name, how, ran_s, why);
  }
}

void Supervisor::reap() {
  for (;;) {
    int status = 0;
    const pid_t pid = waitpid(-1, &status, WNOHANG);
    if (pid <= 0) return;
    for (auto& child : children_) {
      if (child.pid == pid) on_exit(child, status);
    }
  }
}

void Supervisor::poll_health() {
  for (auto& [domain, reader] : health_readers_) {
    msg::Health h{};
    while (reader->take(h)) {
      const std::string_view name = services::field_view(h.name);
      for (auto& child : children_) {
        if (child.spec->domain != domain || child.spec->name != name || child.pid != h.pid)
          continue;
        child.last_health_ns = Clock::steady_ns();
        if (!child.ready && h.state == quadnav_msg_HEALTH_READY) {
          child.ready = true;
          const double after_s =
              static_cast<double>(child.last_health_ns - child.started_ns) * 1e-9;
          log_->info("{} is ready after {:.2f} s: {}", child.spec->name, after_s,
                     services::field_view(h.message));
          event("ready", &child, std::string(services::field_view(h.message)));
        }
        if (h.state == quadnav_msg_HEALTH_FAILED) {
          if (child.failed_since_ns == 0) {
            child.failed_since_ns = child.last_health_ns;
            child.failure = std::string(services::field_view(h.message));
            log_->error("{} reports failure: {}", child.spec->name, child.failure);
            event("failed", &child, child.failure);
          }
        } else if (child.failed_since_ns != 0) {
          // a stalled main loop that turns again, say
          log_->warn("{} recovered: {} {}", child.spec->name, services::to_string(h.state),
                     services::field_view(h.message));
          event("recovered", &child, std::string(services::field_view(h.message)));
          child.failed_since_ns = 0;
        }
      }
    }
  }
}

int Supervisor::run(services::Shutdown& shutdown,
                    std::optional<std::chrono::milliseconds> duration) {
  const int64_t begin_ns = Clock::steady_ns();
  event("launch", nullptr, set_.name);
  for (auto& child : children_) start(child);
  bool all_ready_logged = false;

  while (!shutdown.requested() && !failed_) {
    reap();
    poll_health();
    const int64_t now = Clock::steady_ns();
    bool all_ready = true;
    for (auto& child : children_) {
      if (child.gone) continue;
      if (child.pid < 0) {
        all_ready = false;
        if (child.restart_at_ns != 0 && now >= child.restart_at_ns) {
          event("restarting", &child, fmt::format("restart {}", child.restarts));
          start(child);
        }
        continue;
      }
      if (!child.ready) {
        all_ready = false;
        if (child.killed_for.empty() &&
            now - child.started_ns > std::chrono::nanoseconds(set_.ready_timeout).count()) {
          // a failed start: killed, and then restarted, left down or the set's end as its
          // restart policy and `required` say, as for any other crash (a slow restart of a
          // process that is not required used to stop the whole set)
          log_->error("{} did not report healthy within {:.1f} s: killing it (log: {})",
                      child.spec->name, set_.ready_timeout.count() / 1000.0,
                      (run_dir_ / (child.spec->name + ".log")).string());
          event("ready_timeout", &child);
          child.killed_for = fmt::format("did not report healthy within {:.1f} s and was killed",
                                         set_.ready_timeout.count() / 1000.0);
          kill(-child.pid, SIGKILL);
        }
      } else if (!child.killed_for.empty()) {
        continue;  // killed: awaiting its reaping
      } else if (child.spec->health && child.last_health_ns != 0 &&
                 now - child.last_health_ns >
                     std::chrono::nanoseconds(set_.health_timeout).count()) {
        log_->error("{} sent no health for {:.1f} s: killing it as hung", child.spec->name,
                    set_.health_timeout.count() / 1000.0);
        event("hung", &child);
        child.killed_for = fmt::format("sent no health for {:.1f} s and was killed as hung",
                                       set_.health_timeout.count() / 1000.0);
        kill(-child.pid, SIGKILL);
        child.last_health_ns = 0;
      } else if (child.spec->health && child.failed_since_ns != 0 &&
                 now - child.failed_since_ns >
                     std::chrono::nanoseconds(set_.health_timeout).count()) {
        // a service that fails exits at once; one that says FAILED and runs on (a stalled main
        // loop, which its health thread reports) would hold the set as it is
        log_->error("{} reported failure {:.1f} s ago and still runs: killing it ({})",
                    child.spec->name, set_.health_timeout.count() / 1000.0, child.failure);
        event("stuck", &child, child.failure);
        child.killed_for = fmt::format("was killed {:.1f} s after it reported '{}' and ran on",
                                       set_.health_timeout.count() / 1000.0, child.failure);
        kill(-child.pid, SIGKILL);
      }
    }
    if (all_ready && !all_ready_logged) {
      all_ready_logged = true;
      log_->info("all {} processes of '{}' are ready after {:.2f} s", children_.size(), set_.name,
                 static_cast<double>(now - begin_ns) * 1e-9);
      event("all_ready", nullptr, set_.name);
    }
    if (!all_ready) all_ready_logged = false;
    if (duration && now - begin_ns >= std::chrono::nanoseconds(*duration).count()) {
      log_->info("duration of {:.1f} s reached", duration->count() / 1000.0);
      break;
    }
    shutdown.wait_for(kPollPeriod);
  }
  if (shutdown.requested()) log_->info("stopping on request");
  stop_all();
  event("stopped", nullptr, failed_ ? failure_ : "");
  return failed_ ? 1 : 0;
}

void Supervisor::stop_all() {
  bool any = false;
  for (auto& child : children_) {
    if (child.pid > 0) {
      kill(-child.pid, SIGTERM);
      event("stopping", &child);
      any = true;
    }
  }
  if (!any) return;
  const int64_t deadline = Clock::steady_ns() + std::chrono::nanoseconds(set_.stop_timeout).count();
  for (;;) {
    bool running = false;
    for (auto& child : children_) {
      if (child.pid <= 0) continue;
      int status = 0;
      const pid_t r = waitpid(child.pid, &status, WNOHANG);
      if (r == child.pid || (r < 0 && errno == ECHILD)) {
        // ECHILD: reaped elsewhere, its status unknown
        const std::string how = r == child.pid ? describe_status(status) : "status unknown";
        log_->info("{} stopped ({})", child.spec->name, how);
        event("exited", &child, how);
        child.pid = -1;
      } else {
        running = true;
      }
    }
    if (!running) return;
    if (Clock::steady_ns() > deadline) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  for (auto& child : children_) {
    if (child.pid <= 0) continue;
    log_->warn("{} did not stop within {:.1f} s: killing it", child.spec->name,
               set_.stop_timeout.count() / 1000.0);
    kill(-child.pid, SIGKILL);
    int status = 0;
    waitpid(child.pid, &status, 0);
    event("killed", &child);
    child.pid = -1;
  }
}

}  // namespace quadnav::orchestrator

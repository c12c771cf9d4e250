#include "quadnav/perception/foothold_rig.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <thread>
#include <type_traits>

#include <fmt/format.h>

#include "quadnav/sim/robot_model.hpp"

namespace quadnav::perception {
namespace {

// ---- the wire: little-endian values in one buffer per message ---------------------------------

class Message {
 public:
  template <class T>
  void put(T v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* p = reinterpret_cast<const char*>(&v);
    bytes_.append(p, sizeof v);
  }
  void put_string(const std::string& s) {
    put(static_cast<uint32_t>(s.size()));
    bytes_ += s;
  }
  void put_bytes(const std::vector<uint8_t>& b) {
    put(static_cast<uint32_t>(b.size()));
    bytes_.append(reinterpret_cast<const char*>(b.data()), b.size());
  }
  const std::string& bytes() const { return bytes_; }

 private:
  std::string bytes_;
};

// `socket`: send without SIGPIPE (the trainer's side, where a dead rig must be an error, not
// the end of the trainer); else a plain write (the rig's side: a trainer gone ends it)
bool write_all(int fd, const char* p, size_t n, bool socket = false) {
  while (n > 0) {
    const ssize_t w = socket ? ::send(fd, p, n, MSG_NOSIGNAL) : ::write(fd, p, n);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) return false;
    p += w;
    n -= static_cast<size_t>(w);
  }
  return true;
}

// Reads exactly n bytes before `deadline` (none: no limit). false at end of file or timeout,
// with *timed_out saying which.
bool read_exact(int fd, char* p, size_t n,
                std::optional<std::chrono::steady_clock::time_point> deadline, bool* timed_out) {
  *timed_out = false;
  while (n > 0) {
    if (deadline) {
      const auto left = std::chrono::ceil<std::chrono::milliseconds>(
          *deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) {
        *timed_out = true;
        return false;
      }
      pollfd pfd{fd, POLLIN, 0};
      const int ready = ::poll(&pfd, 1, static_cast<int>(left.count()));
      if (ready < 0 && errno == EINTR) continue;
      if (ready == 0) continue;  // the deadline is checked again above
      if (ready < 0) return false;
    }
    const ssize_t r = ::read(fd, p, n);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    p += r;
    n -= static_cast<size_t>(r);
  }
  return true;
}

// Reads a message's values in order from an fd; the first failure is kept and every read after
// it returns zeros, so a caller checks ok() once at the end.
class Reader {
 public:
  Reader(int fd, std::optional<std::chrono::steady_clock::time_point> deadline)
      : fd_(fd), deadline_(deadline) {}
  template <class T>
  T get() {
    T v{};
    if (ok_) ok_ = read_exact(fd_, reinterpret_cast<char*>(&v), sizeof v, deadline_, &timed_out_);
    return v;
  }
  std::string get_string() {
    const auto n = get<uint32_t>();
    if (!ok_ || n > (1u << 20)) {
      ok_ = false;
      return {};
    }
    std::string s(n, '\0');
    if (n > 0) ok_ = read_exact(fd_, s.data(), n, deadline_, &timed_out_);
    return s;
  }
  std::vector<uint8_t> get_bytes() {
    const auto n = get<uint32_t>();
    if (!ok_ || n > (64u << 20)) {
      ok_ = false;
      return {};
    }
    std::vector<uint8_t> b(n);
    if (n > 0) ok_ = read_exact(fd_, reinterpret_cast<char*>(b.data()), n, deadline_, &timed_out_);
    return b;
  }
  bool ok() const { return ok_; }
  bool timed_out() const { return timed_out_; }

 private:
  int fd_;
  std::optional<std::chrono::steady_clock::time_point> deadline_;
  bool ok_ = true;
  bool timed_out_ = false;
};

constexpr char kObserve = 'O';
constexpr char kTry = 'T';
constexpr char kQuit = 'Q';
constexpr char kOk = 'K';
constexpr char kError = 'E';

// What every answer ends with: the collector's counters.
struct RigState {
  uint64_t scene_seed = 0;
  uint64_t episode = 0;
  uint64_t steps = 0;
  uint64_t collisions = 0;
  uint64_t lost_copies = 0;
  std::string last_copy_failure;
};

void put_state(Message& m, const FootholdCollector& c) {
  m.put(c.scene_seed());
  m.put(c.episode());
  m.put(c.steps());
  m.put(c.collisions());
  m.put(c.lost_copies());
  m.put_string(c.last_copy_failure());
}

RigState get_state(Reader& r) {
  RigState s;
  s.scene_seed = r.get<uint64_t>();
  s.episode = r.get<uint64_t>();
  s.steps = r.get<uint64_t>();
  s.collisions = r.get<uint64_t>();
  s.lost_copies = r.get<uint64_t>();
  s.last_copy_failure = r.get_string();
  return s;
}

void put_config(Message& m, const FootholdTrainConfig& c, const std::string& urdf, uint64_t seed) {
  m.put(seed);
  m.put_string(urdf);
  m.put(static_cast<int32_t>(c.net.input_size));
  m.put(c.copy_timeout_s);
  m.put(c.dynamic_share);
  m.put(static_cast<uint8_t>(c.loose_objects ? 1 : 0));
  m.put(c.episode_timeout_s);
  m.put(c.indoor_share);
  m.put(c.indoor_timeout_s);
  m.put(c.path_length_m);
  m.put(c.speed_mps);
  m.put(static_cast<int32_t>(c.path_objects));
  m.put(static_cast<uint32_t>(c.scene_seeds.size()));
  for (const uint64_t s : c.scene_seeds) m.put(s);
}

// ---- in this process ---------------------------------------------------------------------------

class LocalRig final : public FootholdRig {
 public:
  LocalRig(const FootholdTrainConfig& config, const sim::RobotModel& model, uint64_t seed)
      : collector_(config, model, seed) {}
  const std::vector<uint8_t>& observe() override { return collector_.observe(); }
  std::vector<ClassOutcome> try_classes(const std::vector<double>& classes, size_t walk,
                                        FootholdStep& walked) override {
    return collector_.try_classes(classes, walk, walked);
  }
  uint64_t scene_seed() const override { return collector_.scene_seed(); }
  uint64_t episode() const override { return collector_.episode(); }
  uint64_t steps() const override { return collector_.steps(); }
  uint64_t collisions() const override { return collector_.collisions(); }
  uint64_t lost_copies() const override { return collector_.lost_copies(); }
  const std::string& last_copy_failure() const override { return collector_.last_copy_failure(); }
  std::string where() const override { return "this process"; }

 private:
  FootholdCollector collector_;
};

// ---- in a foothold_rig process ------------------------------------------------------------------

class RemoteRig final : public FootholdRig {
 public:
  RemoteRig(const std::string& exe, const FootholdTrainConfig& config, const std::string& urdf,
            uint64_t seed)
      : exe_(exe),
        answer_within_(std::chrono::duration_cast<std::chrono::steady_clock::duration>(
            std::chrono::duration<double>(config.copy_timeout_s + 60.0))) {
    // one socket both ways: the rig's standard input and output
    int sv[2];
    if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0) {
      fail_errno("cannot make a socket pair");
    }
    const pid_t parent = ::getpid();
    const std::string name = "foothold_rig";
    pid_ = ::fork();
    if (pid_ < 0) {
      const int err = errno;
      ::close(sv[0]);
      ::close(sv[1]);
      errno = err;
      fail_errno("cannot fork");
    }
    if (pid_ == 0) {
      // only async-signal-safe calls from here to the exec
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);
      if (::getppid() != parent) ::_exit(126);
      ::signal(SIGINT, SIG_IGN);  // the trainer decides when it stops: it closes the socket
      ::signal(SIGTERM, SIG_DFL);
      sigset_t none;
      sigemptyset(&none);
      ::sigprocmask(SIG_SETMASK, &none, nullptr);
      ::dup2(sv[1], STDIN_FILENO);
      ::dup2(sv[1], STDOUT_FILENO);
      ::execl(exe.c_str(), name.c_str(), static_cast<char*>(nullptr));
      static const char msg[] = "foothold_rig: exec failed\n";
      (void)!::write(STDERR_FILENO, msg, sizeof msg - 1);
      ::_exit(127);
    }
    ::close(sv[1]);
    fd_ = sv[0];
    try {
      Message m;
      put_config(m, config, urdf, seed);
      send(m, "setting up");
      Reader r(fd_, std::chrono::steady_clock::now() + answer_within_);
      answer(r, "setting up");
    } catch (...) {
      stop_rig();
      throw;
    }
  }

  ~RemoteRig() override { stop_rig(); }

  const std::vector<uint8_t>& observe() override {
    Message m;
    m.put(kObserve);
    send(m, "observing");
    Reader r(fd_, std::chrono::steady_clock::now() + answer_within_);
    answer(r, "observing");
    gray_ = r.get_bytes();
    state_ = get_state(r);
    if (!r.ok()) lost(r, "observing");
    return gray_;
  }

  std::vector<ClassOutcome> try_classes(const std::vector<double>& classes, size_t walk,
                                        FootholdStep& walked) override {
    Message m;
    m.put(kTry);
    m.put(static_cast<uint32_t>(classes.size()));
    for (const double v : classes) m.put(v);
    m.put(static_cast<uint64_t>(walk));
    send(m, "walking the classes");
    Reader r(fd_, std::chrono::steady_clock::now() + answer_within_);
    answer(r, "walking the classes");
    const auto k = r.get<uint32_t>();
    std::vector<ClassOutcome> outcomes(r.ok() && k <= 4096 ? k : 0);
    for (ClassOutcome& o : outcomes) {
      o.known = r.get<uint8_t>() != 0;
      o.collided = r.get<uint8_t>() != 0;
      o.fell = r.get<uint8_t>() != 0;
      o.forward_speed_mps = r.get<double>();
    }
    walked = FootholdStep{};
    walked.gray = gray_;
    walked.collided = r.get<uint8_t>() != 0;
    walked.swing_collided = r.get<uint8_t>() != 0;
    walked.fell = r.get<uint8_t>() != 0;
    walked.episode_end = r.get<uint8_t>() != 0;
    walked.duration_s = r.get<double>();
    walked.forward_speed_mps = r.get<double>();
    state_ = get_state(r);
    if (!r.ok()) lost(r, "walking the classes");
    gray_.clear();
    return outcomes;
  }

  uint64_t scene_seed() const override { return state_.scene_seed; }
  uint64_t episode() const override { return state_.episode; }
  uint64_t steps() const override { return state_.steps; }
  uint64_t collisions() const override { return state_.collisions; }
  uint64_t lost_copies() const override { return state_.lost_copies; }
  const std::string& last_copy_failure() const override { return state_.last_copy_failure; }
  std::string where() const override { return fmt::format("foothold_rig (pid {})", pid_); }

 private:
  [[noreturn]] void fail_errno(const std::string& what) const {
    throw std::runtime_error(fmt::format("{}: {}: {}", exe_, what, std::strerror(errno)));
  }

  // a rig that died before the request went out is named as one that died answering it: which
  // of the two it was is a race, not news
  void send(const Message& m, const char* doing) {
    if (!write_all(fd_, m.bytes().data(), m.bytes().size(), true)) {
      Reader dead(fd_, std::chrono::steady_clock::now());
      lost(dead, doing);
    }
  }

  // the first byte of an answer: ok, or an error the rig reports (thrown here)
  void answer(Reader& r, const char* doing) {
    const auto code = r.get<char>();
    if (!r.ok()) lost(r, doing);
    if (code == kOk) return;
    const std::string why = code == kError ? r.get_string() : "an answer it cannot read";
    throw std::runtime_error(fmt::format("{} (pid {}), {}: {}", exe_, pid_, doing, why));
  }

  // the rig died or stopped answering: kill and reap it, and say how it ended
  [[noreturn]] void lost(const Reader& r, const char* doing) {
    std::string how;
    if (r.timed_out()) {
      ::kill(pid_, SIGKILL);
      how = fmt::format("did not answer within {} s and was killed",
                        std::chrono::duration<double>(answer_within_).count());
    }
    int status = 0;
    pid_t got = -1;
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while ((got = ::waitpid(pid_, &status, WNOHANG)) == 0 &&
           std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    if (got == 0) {
      ::kill(pid_, SIGKILL);
      got = ::waitpid(pid_, &status, 0);
    }
    if (how.empty()) {
      how = got != pid_           ? std::string("stopped answering")
            : WIFSIGNALED(status) ? fmt::format("was killed by signal {} ({})", WTERMSIG(status),
                                                ::strsignal(WTERMSIG(status)))
            : WIFEXITED(status)   ? fmt::format("exited with status {}", WEXITSTATUS(status))
                                  : std::string("ended");
    }
    const pid_t was = pid_;
    pid_ = -1;
    throw std::runtime_error(fmt::format("{} (pid {}) {} while {}", exe_, was, how, doing));
  }

  // told to leave, then given 5 s before it is killed; reaped either way
  void stop_rig() noexcept {
    if (fd_ >= 0) {
      const char quit = kQuit;
      (void)write_all(fd_, &quit, 1, true);
      ::close(fd_);
      fd_ = -1;
    }
    if (pid_ <= 0) return;
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    int status = 0;
    pid_t got = 0;
    while ((got = ::waitpid(pid_, &status, WNOHANG)) == 0 &&
           std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    if (got == 0) {
      ::kill(pid_, SIGKILL);
      while (::waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
      }
    }
    pid_ = -1;
  }

  std::string exe_;
  std::chrono::steady_clock::duration answer_within_;
  pid_t pid_ = -1;
  int fd_ = -1;
  std::vector<uint8_t> gray_;
  RigState state_;
};

}  // namespace

std::unique_ptr<FootholdRig> local_foothold_rig(const FootholdTrainConfig& config,
                                                const sim::RobotModel& model, uint64_t seed) {
  return std::make_unique<LocalRig>(config, model, seed);
}

std::unique_ptr<FootholdRig> spawn_foothold_rig(const std::string& exe,
                                                const FootholdTrainConfig& config,
                                                const std::string& urdf, uint64_t seed) {
  return std::make_unique<RemoteRig>(exe, config, urdf, seed);
}

std::string find_foothold_rig() {
  std::error_code ec;
  const auto self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return {};
  const auto exe = self.parent_path() / "foothold_rig";
  return ::access(exe.c_str(), X_OK) == 0 ? exe.string() : std::string();
}

// ---- the helper's side
// ------------------------------------------------------------------------------

int serve_foothold_rig(int in, int out) {
  auto reply_error = [&](const std::string& why) {
    Message m;
    m.put(kError);
    m.put_string(why);
    return write_all(out, m.bytes().data(), m.bytes().size());
  };
  // the set-up
  Reader r(in, std::nullopt);
  FootholdTrainConfig c;
  const auto seed = r.get<uint64_t>();
  const std::string urdf = r.get_string();
  c.net.input_size = r.get<int32_t>();
  c.copy_timeout_s = r.get<double>();
  c.dynamic_share = r.get<double>();
  c.loose_objects = r.get<uint8_t>() != 0;
  c.episode_timeout_s = r.get<double>();
  c.indoor_share = r.get<double>();
  c.indoor_timeout_s = r.get<double>();
  c.path_length_m = r.get<double>();
  c.speed_mps = r.get<double>();
  c.path_objects = r.get<int32_t>();
  const auto seeds = r.get<uint32_t>();
  for (uint32_t k = 0; k < seeds && r.ok() && k < (1u << 20); ++k) {
    c.scene_seeds.push_back(r.get<uint64_t>());
  }
  if (!r.ok()) return 2;  // nobody to tell: the trainer went away
  std::optional<FootholdCollector> collector;
  try {
    collector.emplace(c, sim::load_urdf(urdf), seed);
  } catch (const std::exception& e) {
    reply_error(e.what());
    return 1;
  }
  {
    Message ready;
    ready.put(kOk);
    if (!write_all(out, ready.bytes().data(), ready.bytes().size())) return 2;
  }
  for (;;) {
    Reader req(in, std::nullopt);
    const auto what = req.get<char>();
    if (!req.ok() || what == kQuit) return 0;
    Message m;
    try {
      if (what == kObserve) {
        const std::vector<uint8_t>& gray = collector->observe();
        m.put(kOk);
        m.put_bytes(gray);
      } else if (what == kTry) {
        const auto n = req.get<uint32_t>();
        if (!req.ok() || n > (1u << 16) || n % 6 != 0) return 2;
        std::vector<double> classes(n);
        for (double& v : classes) v = req.get<double>();
        const auto walk = req.get<uint64_t>();
        if (!req.ok()) return 2;
        FootholdStep walked;
        const std::vector<ClassOutcome> outcomes =
            collector->try_classes(classes, static_cast<size_t>(walk), walked);
        m.put(kOk);
        m.put(static_cast<uint32_t>(outcomes.size()));
        for (const ClassOutcome& o : outcomes) {
          m.put(static_cast<uint8_t>(o.known));
          m.put(static_cast<uint8_t>(o.collided));
          m.put(static_cast<uint8_t>(o.fell));
          m.put(o.forward_speed_mps);
        }
        m.put(static_cast<uint8_t>(walked.collided));
        m.put(static_cast<uint8_t>(walked.swing_collided));
        m.put(static_cast<uint8_t>(walked.fell));
        m.put(static_cast<uint8_t>(walked.episode_end));
        m.put(walked.duration_s);
        m.put(walked.forward_speed_mps);
      } else {
        reply_error(fmt::format("unknown request '{}'", what));
        return 2;
      }
      put_state(m, *collector);
    } catch (const std::exception& e) {
      if (!reply_error(e.what())) return 2;
      continue;
    }
    if (!write_all(out, m.bytes().data(), m.bytes().size())) return 2;
  }
}

}  // namespace quadnav::perception

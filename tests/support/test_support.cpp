#include "test_support.hpp"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "quadnav/services/clock.hpp"
#include "quadnav/services/dds.hpp"
#include "quadnav/services/dds_config.hpp"
#include "quadnav/services/shutdown.hpp"

extern char** environ;

namespace quadnav::testing {
namespace {

std::vector<std::string> merged_env(const std::map<std::string, std::string>& extra) {
  std::map<std::string, std::string> vars;
  for (char** e = environ; *e != nullptr; ++e) {
    const std::string entry(*e);
    const size_t eq = entry.find('=');
    if (eq != std::string::npos) vars[entry.substr(0, eq)] = entry.substr(eq + 1);
  }
  for (const auto& [k, v] : extra) vars[k] = v;
  std::vector<std::string> out;
  for (const auto& [k, v] : vars) out.push_back(k + "=" + v);
  return out;
}

pid_t spawn(const std::vector<std::string>& argv, const std::map<std::string, std::string>& env,
            int out_fd) {
  std::vector<std::string> args = argv;
  std::vector<char*> cargv;
  for (auto& a : args) cargv.push_back(a.data());
  cargv.push_back(nullptr);
  std::vector<std::string> envs = merged_env(env);
  std::vector<char*> cenv;
  for (auto& e : envs) cenv.push_back(e.data());
  cenv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("fork failed");
  if (pid == 0) {
    services::Shutdown::restore_signal_mask();
    if (out_fd >= 0) {
      dup2(out_fd, STDOUT_FILENO);
      dup2(out_fd, STDERR_FILENO);
    }
    execve(cargv[0], cargv.data(), cenv.data());
    _exit(127);
  }
  return pid;
}

double uniform(std::mt19937_64& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

template <size_t N>
void fill(double (&values)[N], std::mt19937_64& rng, double lo, double hi) {
  for (auto& v : values) v = uniform(rng, lo, hi);
}

void fill_quat(double (&q)[4], std::mt19937_64& rng) {
  fill(q, rng, -1.0, 1.0);
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (auto& v : q) v /= n;
}

void fill_header(msg::Header& h, std::mt19937_64& rng) {
  h.contract_version = static_cast<uint16_t>(msg::kContractVersion);
  services::set_field(h.source, "test-" + std::to_string(rng() % 100000));
  h.seq = rng();
  h.stamp_ns = static_cast<int64_t>(rng() >> 2);
  h.clock = (rng() & 1) ? quadnav_msg_CLOCK_SIM : quadnav_msg_CLOCK_WALL;
}

template <class S>
void fill_body(S& s, std::mt19937_64& rng) {
  fill(s.p_world_m, rng, -10, 10);
  fill_quat(s.quat_world_body, rng);
  fill(s.v_world_mps, rng, -2, 2);
  fill(s.omega_body_rad_s, rng, -3, 3);
  fill(s.p_feet_world_m, rng, -10, 10);
  for (auto& c : s.contact) c = (rng() & 1) != 0;
}

}  // namespace

std::string loopback_config() { return services::loopback_dds_config(); }

ChildProcess::ChildProcess(std::vector<std::string> argv,
                           const std::map<std::string, std::string>& env,
                           const std::string& log_path) {
  int fd = -1;
  if (!log_path.empty())
    fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  pid_ = spawn(argv, env, fd);
  if (fd >= 0) close(fd);
}

ChildProcess::~ChildProcess() {
  if (pid_ > 0 && !reaped_) {
    kill(pid_, SIGKILL);
    waitpid(pid_, &status_, 0);
  }
}

void ChildProcess::signal(int sig) const {
  if (pid_ > 0 && !reaped_) kill(pid_, sig);
}

bool ChildProcess::wait_exit(std::chrono::milliseconds timeout, int* status) {
  if (reaped_) {
    if (status) *status = status_;
    return true;
  }
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const pid_t r = waitpid(pid_, &status_, WNOHANG);
    if (r == pid_) {
      reaped_ = true;
      if (status) *status = status_;
      return true;
    }
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
}

bool ChildProcess::running() { return !wait_exit(std::chrono::milliseconds(0)); }

int run_command(const std::vector<std::string>& argv, std::string* output,
                const std::map<std::string, std::string>& env, std::chrono::milliseconds timeout) {
  char path[] = "/tmp/quadnav-test-out-XXXXXX";
  const int fd = mkstemp(path);
  if (fd < 0) throw std::runtime_error("mkstemp failed");
  int code = -1;
  {
    ChildProcess child(argv, env, path);
    int status = 0;
    if (child.wait_exit(timeout, &status)) {
      code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    } else {
      code = -1;  // timed out; the destructor kills it
    }
  }
  if (output != nullptr) {
    std::ifstream in(path);
    std::stringstream text;
    text << in.rdbuf();
    *output = text.str();
  }
  close(fd);
  unlink(path);
  return code;
}

bool wait_until(const std::function<bool()>& condition, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!condition()) {
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

TempDir::TempDir() {
  char templ[] = "/tmp/quadnav-test-XXXXXX";
  if (mkdtemp(templ) == nullptr) throw std::runtime_error("mkdtemp failed");
  path_ = templ;
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

bool process_alive(pid_t pid) {
  if (kill(pid, 0) != 0) return false;
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string content;
  std::getline(stat, content);
  const size_t close_paren = content.rfind(')');
  return close_paren == std::string::npos || content.size() < close_paren + 2 ||
         content[close_paren + 2] != 'Z';
}

double cpu_seconds(pid_t pid) {
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string content;
  std::getline(stat, content);
  // the fields after the name in parentheses (which may hold spaces): state is the 3rd field,
  // utime and stime the 14th and 15th
  const size_t close_paren = content.rfind(')');
  if (close_paren == std::string::npos) return -1.0;
  std::istringstream fields(content.substr(close_paren + 1));
  std::string field;
  double ticks = 0.0;
  int i = 3;
  for (; i <= 15 && fields >> field; ++i) {
    if (i >= 14) ticks += std::stod(field);
  }
  if (i <= 15) return -1.0;
  return ticks / static_cast<double>(sysconf(_SC_CLK_TCK));
}

void fill_random(msg::Clock& s, std::mt19937_64& rng) {
  fill_header(s.header, rng);
  s.tick = rng();
  s.sim_time_ns = static_cast<int64_t>(rng() >> 2);
  s.step_ns = 1 + static_cast<int64_t>(rng() % 10000000);
}

void fill_random(msg::DepthFrame& s, std::mt19937_64& rng) {
  fill_header(s.header, rng);
  s.frame_id = rng();
  s.width = 128;
  s.height = 128;
  s.fov_y_deg = 60.0f;
  s.min_range_m = 0.5f;
  s.max_range_m = 5.0f;
  for (auto& d : s.depth_m) d = static_cast<float>(uniform(rng, 0.5, 5.0));
}

void fill_random(msg::GrayFrame& s, std::mt19937_64& rng) {
  fill_header(s.header, rng);
  s.frame_id = rng();
  s.width = 64 + static_cast<uint16_t>(rng() % 65);
  s.height = 128;
  s.fov_y_deg = static_cast<float>(uniform(rng, 30, 120));
  for (auto& p : s.pixels) p = static_cast<uint8_t>(rng());
}

void fill_random(msg::Imu& s, std::mt19937_64& rng) {
  fill_header(s.header, rng);
  fill(s.accel_body_mps2, rng, -30, 30);
  fill(s.gyro_body_rad_s, rng, -5, 5);
  fill_quat(s.quat_world_body, rng);
}

void fill_random(msg::JointState& s, std::mt19937_64& rng) {
  fill_header(s.header, rng);
  s.tick = rng();
  s.com_named = (rng() & 1) != 0;
  s.foothold_named = (rng() & 1) != 0;
  s.com_frame = rng();
  s.foothold_frame = rng();
  s.frame_taken = (rng() & 1) != 0;
  s.joint_count = msg::kNumJoints;
  fill(s.q_rad, rng, -3, 3);
  fill(s.dq_rad_s, rng, -30, 30);
  fill(s.tau_nm, rng, -20, 20);
}

void fill_random(msg::StateEstimate& s, std::mt19937_64& rng) {
  fill_header(s.header, rng);
  fill_body(s, rng);
  // no promise, or one up to a moment at most a second after the sample's own
  s.complete_to_ns =
      (rng() & 1) != 0 ? s.header.stamp_ns + static_cast<int64_t>(rng() % 1'000'000'000) : 0;
}

void fill_random(msg::GroundTruth& s, std::mt19937_64& rng) {
  fill_header(s.header, rng);
  s.tick = rng();
  fill_body(s, rng);
}

void fill_random(msg::ComCommand& s, std::mt19937_64& rng) {
  fill_header(s.header, rng);
  s.source_frame_id = rng();
  s.v_forward_mps = uniform(rng, -0.3, 0.3);
  s.v_lateral_mps = uniform(rng, -0.3, 0.3);
  s.yaw_rate_rad_s = uniform(rng, -0.5, 0.5);
}

void fill_random(msg::FootholdOffset& s, std::mt19937_64& rng) {
  fill_header(s.header, rng);
  s.source_frame_id = rng();
  fill(s.offset_m, rng, -0.1, 0.1);
  for (auto& l : s.label) l = static_cast<int16_t>(static_cast<int>(rng() % 9) - 1);
}

void fill_random(msg::NavGoal& s, std::mt19937_64& rng) {
  fill_header(s.header, rng);
  s.episode_id = rng();
  s.seed = rng();
  fill(s.goal_world_m, rng, -20.0, 20.0);
}

void fill_random(msg::JointCommand& s, std::mt19937_64& rng) {
  fill_header(s.header, rng);
  s.tick = rng();
  s.joint_count = msg::kNumJoints;
  fill(s.tau_ff_nm, rng, -17, 17);
  fill(s.q_des_rad, rng, -3, 3);
  fill(s.dq_des_rad_s, rng, -10, 10);
  fill(s.kp_nm_rad, rng, 0, 100);
  fill(s.kd_nm_s_rad, rng, 0, 5);
}

void fill_random(msg::EpisodeControl& s, std::mt19937_64& rng) {
  fill_header(s.header, rng);
  s.episode_id = rng();
  s.command = static_cast<quadnav_msg_EpisodeCommand>(rng() % 3);
  s.model = static_cast<quadnav_msg_RobotModel>(rng() % 2);
  services::set_field(s.scene_path, "/scenes/scene-" + std::to_string(rng()) + ".yaml");
  s.seed = rng();
  s.max_duration_s = uniform(rng, 1, 600);
}

void fill_random(msg::EpisodeStatus& s, std::mt19937_64& rng) {
  fill_header(s.header, rng);
  s.episode_id = rng();
  s.state = static_cast<quadnav_msg_EpisodeState>(rng() % 8);
  s.tick = rng();
  services::set_field(s.reason, "reason " + std::to_string(rng()));
}

void fill_random(msg::EpisodeEvent& s, std::mt19937_64& rng) {
  fill_header(s.header, rng);
  s.episode_id = rng();
  s.kind = static_cast<quadnav_msg_EventKind>(rng() % 7);
  s.tick = rng();
  fill(s.p_world_m, rng, -10, 10);
  services::set_field(s.other, "body-" + std::to_string(rng() % 1000));
  s.magnitude = uniform(rng, 0, 50);
}

void fill_random(msg::Health& s, std::mt19937_64& rng) {
  fill_header(s.header, rng);
  services::set_field(s.name, "proc-" + std::to_string(rng() % 1000));
  services::set_field(s.service, "svc");
  s.state = static_cast<quadnav_msg_HealthState>(rng() % 5);
  s.pid = static_cast<int32_t>(rng() % 100000);
  s.uptime_s = uniform(rng, 0, 1000);
  s.samples_rejected = rng();
  s.deadline_misses = rng();
  services::set_field(s.message, "message " + std::to_string(rng()));
}

std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace quadnav::testing

// bench_controller: the controller's speed. In-process against the simulated mini cheetah
// trotting at 0.3 m/s: control tick and MPC call (problem build included) percentiles; over
// DDS: the closed-loop real-time factor of sim_service + controller_service in lockstep; and,
// as the same-run reference, the physics-only step rate of the same model.

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

#include <fmt/chrono.h>
#include <fmt/format.h>

#include "quadnav/controller/locomotion_controller.hpp"
#include "quadnav/services/dds.hpp"
#include "quadnav/services/dds_config.hpp"
#include "quadnav/services/domain_lock.hpp"
#include "quadnav/services/logging.hpp"
#include "quadnav/services/shutdown.hpp"
#include "quadnav/sim/scene_generator.hpp"
#include "quadnav/sim/scene_io.hpp"
#include "quadnav/sim/sim_config.hpp"
#include "quadnav/sim/sim_world.hpp"

namespace {

using namespace quadnav;
using Clock = std::chrono::steady_clock;

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * static_cast<double>(v.size())));
  std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
  return v[k];
}

sim::SimConfig stand_config() {
  sim::SimConfig c;
  for (int leg = 0; leg < 4; ++leg) c.initial_q_rad.insert(c.initial_q_rad.end(), {0.0, 0.8, -1.6});
  return c;
}

struct InProcess {
  std::vector<double> tick_us, mpc_us;
  double physics_steps_per_s = 0.0;
  double distance_m = 0.0;
};

InProcess run_in_process(const sim::RobotModel& model, int ticks) {
  InProcess r;
  sim::Scene floor;
  floor.bounds_min_m = Eigen::Vector2d(-50, -50);
  floor.bounds_max_m = Eigen::Vector2d(50, 50);
  sim::SimWorld world(stand_config(), model);
  world.reset(floor, 1);
  controller::LocomotionController ctl{controller::ControllerConfig{}};
  sim::JointTargets t;
  t.resize(12);
  double physics_s = 0.0;
  uint64_t mpc_calls_seen = 0;
  for (int k = 0; k < ticks; ++k) {
    controller::ControllerInput in;
    in.time_s = world.time_s();
    const auto q = world.joint_q();
    const auto dq = world.joint_dq();
    for (int leg = 0; leg < 4; ++leg) {
      in.q_rad[leg] = Eigen::Vector3d(q[3 * leg], q[3 * leg + 1], q[3 * leg + 2]);
      in.dq_rad_s[leg] = Eigen::Vector3d(dq[3 * leg], dq[3 * leg + 1], dq[3 * leg + 2]);
    }
    const sim::BodyState s = world.ground_truth();
    in.state.p_world_m = s.world_from_body.translation();
    in.state.v_world_mps = s.v_world_mps;
    in.state.orientation = Eigen::Quaterniond(s.world_from_body.linear());
    in.state.omega_body_rad_s = s.omega_body_rad_s;
    ctl.set_com_command({0.3, 0.0, 0.0}, in.time_s);
    const auto t0 = Clock::now();
    const controller::ControllerOutput out = ctl.update(in);
    const double us = std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
    r.tick_us.push_back(us);
    if (k % 13 == 0) {
      r.mpc_us.push_back(ctl.last_mpc_us());
      ++mpc_calls_seen;
    }
    for (int j = 0; j < 12; ++j) {
      t.tau_ff_nm[j] = out.tau_ff_nm[j];
      t.q_des_rad[j] = out.q_des_rad[j];
      t.dq_des_rad_s[j] = out.dq_des_rad_s[j];
      t.kp[j] = out.kp_nm_rad[j];
      t.kd[j] = out.kd_nm_s_rad[j];
    }
    world.set_joint_targets(t);
    const auto p0 = Clock::now();
    world.step();
    physics_s += std::chrono::duration<double>(Clock::now() - p0).count();
  }
  r.physics_steps_per_s = ticks / physics_s;
  r.distance_m = world.ground_truth().world_from_body.translation().x();
  return r;
}

pid_t spawn(const std::vector<std::string>& args, const std::string& log) {
  std::vector<std::string> copy = args;
  std::vector<char*> argv;
  for (auto& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    // dies with this program, which holds the domain claim the service relies on
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    services::Shutdown::restore_signal_mask();
    std::FILE* out = std::fopen(log.c_str(), "w");
    if (out != nullptr) {
      dup2(fileno(out), STDOUT_FILENO);
      dup2(fileno(out), STDERR_FILENO);
    }
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

void stop(pid_t pid) {
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
}

double closed_loop_rtf(const std::filesystem::path& bin, uint32_t domain, double seconds,
                       const std::filesystem::path& work) {
  const auto sim_cfg = work / "sim.yaml";
  std::ofstream(sim_cfg) << "mode: lockstep\nclock: sim\nscene_seed: 1000\n";
  const auto ctl_cfg = work / "controller.yaml";
  std::ofstream(ctl_cfg) << "clock: sim\n";
  const std::string dom = std::to_string(domain);
  const pid_t ctl = spawn({(bin / "controller_service").string(), "--domain", dom, "--dds-config",
                           "loopback", "--config", ctl_cfg.string(), "--log-level", "warn"},
                          (work / "controller.log").string());
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const pid_t sim = spawn({(bin / "sim_service").string(), "--domain", dom, "--dds-config",
                           "loopback", "--config", sim_cfg.string(), "--log-level", "warn"},
                          (work / "sim.log").string());
  services::Logger log = services::make_logger("bench_controller", spdlog::level::warn);
  services::RejectLog rejects(log);
  services::Participant p(domain, services::loopback_dds_config());
  services::Topic<msg::GroundTruth> topic(p);
  services::Reader<msg::GroundTruth> reader(p, topic, &rejects);
  msg::GroundTruth gt{};
  const auto latest = [&] {
    const auto give_up = Clock::now() + std::chrono::seconds(20);
    while (!reader.take_latest(gt)) {
      if (Clock::now() > give_up) {
        stop(sim);
        stop(ctl);
        throw std::runtime_error("no state/ground_truth from sim_service; see " +
                                 (work / "sim.log").string());
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  };
  std::this_thread::sleep_for(std::chrono::seconds(2));
  latest();
  const uint64_t tick0 = gt.tick;
  const auto t0 = Clock::now();
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  latest();
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  const double rtf = static_cast<double>(gt.tick - tick0) * 0.002 / wall;
  stop(sim);
  stop(ctl);
  return rtf;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("bench_controller: control tick, MPC and closed-loop speed; writes JSON.",
               "bench_controller");
  std::string out_path = "bench-results/controller.json";
  int ticks = 10000;
  double seconds = 5.0;
  uint32_t domain = 207;
  app.add_option("--out", out_path, "JSON result file");
  app.add_option("--ticks", ticks, "control ticks of the in-process run")
      ->check(CLI::Range(1000, 10000000));
  app.add_option("--seconds", seconds, "wall time of the closed-loop run")
      ->check(CLI::Range(1.0, 600.0));
  app.add_option("--domain", domain, "DDS domain of the closed-loop run")
      ->check(CLI::Range(0, 232));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  const auto claims = services::claim_domains_or_explain("bench_controller", domain, 1);
  if (!claims) return 2;
  services::Shutdown::install();
  try {
    const sim::RobotModel model = sim::load_urdf(sim::find_data_file("robots/mini_cheetah.urdf"));
    std::cerr << "bench_controller: in-process trot at 0.3 m/s (" << ticks << " ticks)\n";
    const InProcess r = run_in_process(model, ticks);
    std::cerr << "bench_controller: closed loop over DDS (" << seconds << " s)\n";
    const auto work =
        std::filesystem::temp_directory_path() / fmt::format("quadnav-bench-ctl-{}", getpid());
    std::filesystem::create_directories(work);
    std::error_code ec;
    const auto bin = std::filesystem::read_symlink("/proc/self/exe", ec).parent_path();
    const double rtf = closed_loop_rtf(bin, domain, seconds, work);
    std::filesystem::remove_all(work, ec);
    const std::string json = fmt::format(
        "{{\n  \"bench\": \"controller\",\n  \"date\": \"{:%Y-%m-%dT%H:%M:%SZ}\",\n"
        "  \"command\": \"build/bin/bench_controller --ticks {} --seconds {}\",\n"
        "  \"tick_p50_us\": {:.1f},\n  \"tick_p99_us\": {:.1f},\n"
        "  \"mpc_p50_us\": {:.1f},\n  \"mpc_p99_us\": {:.1f},\n  \"mpc_calls\": {},\n"
        "  \"closed_loop_rtf\": {:.2f},\n  \"physics_steps_per_s\": {:.0f},\n"
        "  \"walked_m\": {:.2f},\n"
        "  \"reference\": \"MIT Cheetah-Software convex MPC with qpOASES on this kind of machine: "
        "p50 250 us, p99 "
        "360 us per full call\",\n"
        "  \"targets\": \"tick_p99_us < 500, mpc_p99_us < 2000, closed_loop_rtf >= 10\"\n}}\n",
        fmt::gmtime(std::time(nullptr)), ticks, seconds, percentile(r.tick_us, 0.5),
        percentile(r.tick_us, 0.99), percentile(r.mpc_us, 0.5), percentile(r.mpc_us, 0.99),
        r.mpc_us.size(), rtf, r.physics_steps_per_s, r.distance_m);
    const std::filesystem::path out(out_path);
    if (out.has_parent_path()) std::filesystem::create_directories(out.parent_path());
    std::ofstream(out) << json;
    std::cout << json;
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "bench_controller: " << e.what() << "\n";
    return 1;
  }
}

// bench_sim: sim_service's speed against references measured in the same run.
//   physics_ratio   steps/s of SimWorld (robot, scene, command law, contacts, fall check) over
//                   steps/s of a bare Bullet loop stepping the same multibody on a floor
//   render_speedup  ms per 128x128 front depth frame with Bullet's rayTest over ms with Embree,
//                   same scene, same camera pose
//   lockstep_rtf    sim time over wall time of sim_service in lockstep over DDS against a
//                   minimal controller process, both cameras at 13 Hz (default one-tick
//                   actuation delay; lockstep_rtf_no_delay without it)

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <btBulletDynamicsCommon.h>
#include <CLI/CLI.hpp>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

#include <fmt/chrono.h>
#include <fmt/format.h>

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
using namespace quadnav::sim;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

SimConfig stand_config() {
  SimConfig c;
  for (int leg = 0; leg < 4; ++leg) c.initial_q_rad.insert(c.initial_q_rad.end(), {0.0, 0.8, -1.6});
  return c;
}

JointTargets stand_targets() {
  JointTargets t;
  t.resize(12);
  for (int leg = 0; leg < 4; ++leg) {
    t.q_des_rad[3 * leg + 1] = 0.8;
    t.q_des_rad[3 * leg + 2] = -1.6;
  }
  t.kp.assign(12, 40.0);
  t.kd.assign(12, 1.0);
  return t;
}

double ours_steps_per_s(const RobotModel& model, const Scene& scene, int steps) {
  SimWorld world(stand_config(), model);
  world.reset(scene, 1);
  const JointTargets t = stand_targets();
  const auto t0 = Clock::now();
  for (int k = 0; k < steps; ++k) {
    world.set_joint_targets(t);
    world.step();
  }
  return steps / seconds_since(t0);
}

// the reference: Bullet alone, the same multibody, PD torques computed inline
double bare_steps_per_s(const RobotModel& model, const Scene& scene, int steps) {
  PhysicsWorld world(PhysicsConfig{});
  world.add_floor();
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  base.translation() = Eigen::Vector3d(scene.start_m.x(), scene.start_m.y(), 0.30);
  std::vector<double> q0;
  for (int leg = 0; leg < 4; ++leg) q0.insert(q0.end(), {0.0, 0.8, -1.6});
  Robot& robot = world.add_robot(model, base, q0);
  btMultiBody* mb = robot.body();
  btMultiBodyDynamicsWorld* bw = world.bullet();
  std::vector<int> links;
  for (int j : model.actuated) links.push_back(j - 1);
  const double dt = world.config().step_s;
  const auto t0 = Clock::now();
  for (int k = 0; k < steps; ++k) {
    for (size_t j = 0; j < links.size(); ++j) {
      const double tau =
          40.0 * (q0[j] - mb->getJointPos(links[j])) - 1.0 * mb->getJointVel(links[j]);
      mb->addJointTorque(links[j], tau);
    }
    bw->stepSimulation(dt, 0, dt);
    mb->clearForcesAndTorques();
  }
  return steps / seconds_since(t0);
}

double embree_ms(SimWorld& world, int frames) {
  std::vector<float> depth(128 * 128);
  const auto t0 = Clock::now();
  for (int i = 0; i < frames; ++i) world.render_front(depth.data());
  return 1000.0 * seconds_since(t0) / frames;
}

// the same image through btCollisionWorld::rayTest, one ray per pixel
double bullet_raytest_ms(const RobotModel& model, const Scene& scene, const SimWorld& reference,
                         int frames) {
  PhysicsWorld world(PhysicsConfig{});
  world.add_floor();
  for (const SceneObject& o : scene.objects) world.add_object(o);
  Eigen::Isometry3d base = reference.ground_truth().world_from_body;
  std::vector<double> q0;
  for (int leg = 0; leg < 4; ++leg) q0.insert(q0.end(), {0.0, 0.8, -1.6});
  world.add_robot(model, base, q0);
  const CameraMount& mount = reference.config().front;
  Eigen::Isometry3d cam = Eigen::Isometry3d::Identity();
  cam.translation() = mount.position_body_m;
  cam.linear() = Eigen::AngleAxisd(mount.pitch_down_deg * M_PI / 180, Eigen::Vector3d::UnitY())
                     .toRotationMatrix();
  const Eigen::Isometry3d world_from_cam = base * cam;
  const CameraIntrinsics& in = mount.intrinsics;
  const double f = (in.height / 2.0) / std::tan(in.fov_y_deg * M_PI / 360.0);
  std::vector<float> depth(static_cast<size_t>(in.width * in.height));
  const Eigen::Vector3d from = world_from_cam.translation();
  const auto t0 = Clock::now();
  for (int i = 0; i < frames; ++i) {
    for (int r = 0; r < in.height; ++r) {
      for (int c = 0; c < in.width; ++c) {
        const Eigen::Vector3d dir_cam(1.0, -(c + 0.5 - in.width / 2.0) / f,
                                      -(r + 0.5 - in.height / 2.0) / f);
        const Eigen::Vector3d to = world_from_cam * (dir_cam * in.max_range_m);
        const btVector3 a(from.x(), from.y(), from.z()), b(to.x(), to.y(), to.z());
        btCollisionWorld::ClosestRayResultCallback hit(a, b);
        world.bullet()->rayTest(a, b, hit);
        const double d = hit.hasHit() ? hit.m_closestHitFraction * in.max_range_m : in.max_range_m;
        depth[static_cast<size_t>(r * in.width + c)] =
            static_cast<float>(std::clamp(d, in.min_range_m, in.max_range_m));
      }
    }
  }
  return 1000.0 * seconds_since(t0) / frames;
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

double lockstep_rtf(const std::filesystem::path& bin, uint32_t domain, double seconds,
                    const std::string& scene_path, const std::filesystem::path& work, int delay) {
  const auto config = work / "sim_lockstep.yaml";
  std::ofstream(config) << "mode: lockstep\nclock: sim\nactuation_delay_ticks: " << delay
                        << "\nscene: " << scene_path
                        << "\nfront_camera: {rate_hz: 13}\nfoothold_camera: {rate_hz: 13}\n";
  const std::string dom = std::to_string(domain);
  const pid_t ctl = spawn({(bin / "stand_controller").string(), "--domain", dom, "--dds-config",
                           "loopback", "--log-level", "warn"},
                          (work / "stand_controller.log").string());
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const pid_t sim = spawn({(bin / "sim_service").string(), "--domain", dom, "--dds-config",
                           "loopback", "--config", config.string(), "--log-level", "warn"},
                          (work / "sim_service.log").string());
  services::Logger log = services::make_logger("bench_sim", spdlog::level::warn);
  services::RejectLog rejects(log);
  services::Participant p(domain, services::loopback_dds_config());
  services::Topic<msg::Clock> topic(p);
  services::Reader<msg::Clock> reader(p, topic, &rejects, services::QosProfile::kSensor);
  msg::Clock c{};
  const auto latest = [&] {
    const auto give_up = Clock::now() + std::chrono::seconds(10);
    while (!reader.take_latest(c)) {
      if (Clock::now() > give_up) {
        stop(sim);
        stop(ctl);
        throw std::runtime_error("no sim/clock from sim_service; see " +
                                 (work / "sim_service.log").string());
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  };
  // let it warm up, then measure sim time against wall time
  std::this_thread::sleep_for(std::chrono::seconds(2));
  latest();
  const int64_t sim0 = c.sim_time_ns;
  const auto t0 = Clock::now();
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  latest();
  const double wall = seconds_since(t0);
  const double sim_s = static_cast<double>(c.sim_time_ns - sim0) * 1e-9;
  stop(sim);
  stop(ctl);
  return sim_s / wall;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app(
      "bench_sim: physics, rendering and lockstep speed of sim_service, with same-run references.",
      "bench_sim");
  std::string out_path = "bench-results/sim.json";
  double seconds = 5.0;
  uint32_t domain = 205;
  int steps = 20000;
  app.add_option("--out", out_path, "JSON result file");
  app.add_option("--seconds", seconds, "wall time of the lockstep run")
      ->check(CLI::Range(1.0, 600.0));
  app.add_option("--steps", steps, "physics steps of each physics run")
      ->check(CLI::Range(1000, 10000000));
  app.add_option("--domain", domain, "DDS domain of the lockstep run")->check(CLI::Range(0, 232));
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  const auto claims = services::claim_domains_or_explain("bench_sim", domain, 1);
  if (!claims) return 2;
  services::Shutdown::install();
  try {
    const RobotModel model = load_urdf(find_data_file("robots/mini_cheetah.urdf"));
    GeneratorOptions options;
    options.seed = 1000;
    const Scene scene = generate_scene(options);
    const auto work =
        std::filesystem::temp_directory_path() / fmt::format("quadnav-bench-sim-{}", getpid());
    std::filesystem::create_directories(work);
    const auto scene_path = work / "scene.yaml";
    write_scene(scene, scene_path);

    std::cerr << "bench_sim: physics, ours then bare Bullet (" << steps << " steps each)\n";
    const double bare_warm = bare_steps_per_s(model, scene, steps / 10);
    (void)bare_warm;
    const double ours = ours_steps_per_s(model, scene, steps);
    const double bare = bare_steps_per_s(model, scene, steps);
    std::cerr << "bench_sim: rendering, Embree then Bullet rayTest\n";
    SimWorld world(stand_config(), model);
    world.reset(scene, 1);
    const double embree = embree_ms(world, 200);
    const double raytest = bullet_raytest_ms(model, scene, world, 3);
    std::cerr << "bench_sim: lockstep over DDS (" << seconds << " s)\n";
    std::error_code ec;
    const auto bin = std::filesystem::read_symlink("/proc/self/exe", ec).parent_path();
    const double rtf = lockstep_rtf(bin, domain, seconds, scene_path.string(), work, 1);
    std::cerr << "bench_sim: lockstep without actuation delay (" << seconds << " s)\n";
    const double rtf_strict = lockstep_rtf(bin, domain, seconds, scene_path.string(), work, 0);
    std::filesystem::remove_all(work, ec);

    const std::string json = fmt::format(
        "{{\n  \"bench\": \"sim\",\n  \"date\": \"{:%Y-%m-%dT%H:%M:%SZ}\",\n"
        "  \"command\": \"build/bin/bench_sim --steps {} --seconds {}\",\n"
        "  \"scene_seed\": 1000,\n  \"scene_objects\": {},\n"
        "  \"ours_steps_per_s\": {:.0f},\n  \"bare_bullet_steps_per_s\": {:.0f},\n  "
        "\"physics_ratio\": {:.3f},\n"
        "  \"embree_depth_ms\": {:.3f},\n  \"bullet_raytest_depth_ms\": {:.2f},\n  "
        "\"render_speedup\": {:.1f},\n"
        "  \"lockstep_rtf\": {:.2f},\n  \"lockstep_rtf_no_delay\": {:.2f},\n"
        "  \"lockstep\": \"lockstep_rtf: the default one-tick actuation delay (the sim steps while "
        "the controller "
        "computes); no_delay: each tick waits for the answer to its own state\",\n"
        "  \"targets\": \"physics_ratio >= 0.8, lockstep_rtf >= 20\"\n}}\n",
        fmt::gmtime(std::time(nullptr)), steps, seconds, scene.objects.size(), ours, bare,
        ours / bare, embree, raytest, raytest / embree, rtf, rtf_strict);
    const std::filesystem::path out(out_path);
    if (out.has_parent_path()) std::filesystem::create_directories(out.parent_path());
    std::ofstream(out) << json;
    std::cout << json;
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "bench_sim: " << e.what() << "\n";
    return 1;
  }
}

#include "quadnav/sim/sim_config.hpp"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>

#include <fmt/format.h>

namespace quadnav::sim {
namespace {

using services::Config;
using services::Range;

CameraMount read_mount(const Config& c, CameraMount m) {
  const Config pos = c.section("position_body_m");
  m.position_body_m.x() = pos.get<double>("x", m.position_body_m.x(), Range<double>{-1, 1});
  m.position_body_m.y() = pos.get<double>("y", m.position_body_m.y(), Range<double>{-1, 1});
  m.position_body_m.z() = pos.get<double>("z", m.position_body_m.z(), Range<double>{-1, 1});
  m.pitch_down_deg = c.get<double>("pitch_down_deg", m.pitch_down_deg, Range<double>{-90, 90});
  m.intrinsics.width = c.get<int>("width", m.intrinsics.width, Range<int>{8, 128});
  m.intrinsics.height = c.get<int>("height", m.intrinsics.height, Range<int>{8, 128});
  m.intrinsics.fov_y_deg =
      c.get<double>("fov_y_deg", m.intrinsics.fov_y_deg, Range<double>{10, 150});
  m.intrinsics.min_range_m =
      c.get<double>("min_range_m", m.intrinsics.min_range_m, Range<double>{0.01, 10});
  m.intrinsics.max_range_m =
      c.get<double>("max_range_m", m.intrinsics.max_range_m, Range<double>{0.1, 100});
  if (m.intrinsics.max_range_m <= m.intrinsics.min_range_m) {
    throw services::ConfigError(c.where("max_range_m") + ": must exceed min_range_m");
  }
  m.rate_hz = c.get<double>("rate_hz", m.rate_hz, Range<double>{0.1, 500});
  m.noise_sigma = c.get<double>("noise_sigma", m.noise_sigma, Range<double>{0, 50});
  return m;
}

}  // namespace

SimServiceConfig read_sim_config(const Config& c) {
  SimServiceConfig s;
  s.mode = c.get_choice("mode", "realtime", {"lockstep", "realtime"}) == "lockstep"
               ? StepMode::kLockstep
               : StepMode::kRealtime;
  s.world.robot = c.get_choice("robot", "concrete", {"concrete", "abstract"}) == "abstract"
                      ? RobotKind::kAbstract
                      : RobotKind::kConcrete;
  s.urdf_path = c.get_path("urdf");
  // the abstract box has no legs: a robot file or joint angles for it would go unread
  if (s.world.robot == RobotKind::kAbstract) {
    for (const char* key : {"urdf", "initial_q_rad"}) {
      if (c.has(key)) {
        throw services::ConfigError(c.where(key) +
                                    ": only with robot: concrete (the abstract box has no joints)");
      }
    }
  }
  s.scene_path = c.get_path("scene");
  s.scene_seed = c.get<uint64_t>("scene_seed", s.scene_seed);
  s.dynamic = c.get<bool>("dynamic", s.dynamic);
  s.episode_seed = c.get<uint64_t>("episode_seed", s.episode_seed);
  s.autostart = c.get<bool>("autostart", s.autostart);
  s.lockstep_timeout_ms =
      c.get<int>("lockstep_timeout_ms", s.lockstep_timeout_ms, Range<int>{1, 60000});
  s.actuation_delay_ticks =
      c.get<int>("actuation_delay_ticks", s.actuation_delay_ticks, Range<int>{0, 1});
  s.joint_command_timeout_ms = c.get<double>("joint_command_timeout_ms", s.joint_command_timeout_ms,
                                             Range<double>{0, 10000});
  s.motor_damping_kd = c.get<double>("motor_damping_kd", s.motor_damping_kd, Range<double>{0, 50});
  s.nav_latency_ms = c.get<double>("nav_latency_ms", 0.0, Range<double>{0.0, 1000.0});
  s.foothold_latency_ms = c.get<double>("foothold_latency_ms", 0.0, Range<double>{0.0, 1000.0});
  s.clock_rate_hz = c.get<double>("clock_rate_hz", s.clock_rate_hz, Range<double>{1, 500});
  s.imu_rate_hz = c.get<double>("imu_rate_hz", s.imu_rate_hz, Range<double>{1, 500});
  s.ground_truth_rate_hz =
      c.get<double>("ground_truth_rate_hz", s.ground_truth_rate_hz, Range<double>{1, 500});
  s.world.physics.step_s =
      c.get<double>("step_s", s.world.physics.step_s, Range<double>{0.0005, 0.01});
  s.world.physics.foot_friction =
      c.get<double>("foot_friction", s.world.physics.foot_friction, Range<double>{0, 3});
  s.world.physics.floor_friction =
      c.get<double>("floor_friction", s.world.physics.floor_friction, Range<double>{0, 3});
  s.world.initial_height_m =
      c.get<double>("initial_height_m", s.world.initial_height_m, Range<double>{0.05, 2});
  const std::vector<std::string> q = c.strings("initial_q_rad");
  if (q.empty() && c.has("initial_q_rad")) {
    throw services::ConfigError(c.where("initial_q_rad") +
                                ": empty; give one angle per joint, or leave the key out for the "
                                "standing pose");
  }
  if (!q.empty()) {
    s.world.initial_q_rad.clear();
    for (const auto& v : q) {
      // the whole text a finite number (stod alone takes "nan", "inf" and "0.8abc")
      size_t used = 0;
      double angle = 0.0;
      try {
        angle = std::stod(v, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != v.size() || !std::isfinite(angle)) {
        throw services::ConfigError(c.where("initial_q_rad") + ": '" + v +
                                    "' is not a finite number");
      }
      s.world.initial_q_rad.push_back(angle);
    }

  } else {
    for (int leg = 0; leg < 4; ++leg)
      s.world.initial_q_rad.insert(s.world.initial_q_rad.end(), {0.0, 0.8, -1.6});
  }
  s.world.front = read_mount(c.section("front_camera"), s.world.front);
  s.world.foothold = read_mount(c.section("foothold_camera"), s.world.foothold);
  s.world.fall_height_m =
      c.get<double>("fall_height_m", s.world.fall_height_m, Range<double>{0, 1});
  s.world.fall_tilt_rad =
      c.get<double>("fall_tilt_rad", s.world.fall_tilt_rad, Range<double>{0.1, 3.2});
  return s;
}

std::string sim_role(StepMode mode, double nav_latency_ms, double foothold_latency_ms,
                     int actuation_delay_ticks) {
  return fmt::format("{} nav:{}ms foothold:{}ms delay:{}",
                     mode == StepMode::kLockstep ? "lockstep" : "realtime", nav_latency_ms,
                     foothold_latency_ms, actuation_delay_ticks);
}

std::string find_data_file(const std::string& relative) {
  std::vector<std::filesystem::path> tried;
  if (const char* dir = std::getenv("QUADNAV_DATA_DIR"))
    tried.emplace_back(std::filesystem::path(dir) / relative);
  std::error_code ec;
  const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (!ec) tried.push_back(exe.parent_path().parent_path() / "share" / "quadnav" / relative);
  tried.push_back(std::filesystem::path(QUADNAV_SOURCE_DATA_DIR) / relative);
  for (const auto& p : tried) {
    if (std::filesystem::is_regular_file(p, ec)) return p.string();
  }
  std::string places;
  for (const auto& p : tried) places += (places.empty() ? "" : ", ") + p.string();
  throw std::runtime_error("data file '" + relative + "' not found; tried " + places);
}

}  // namespace quadnav::sim

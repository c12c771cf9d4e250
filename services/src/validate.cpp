#include "quadnav/services/validate.hpp"

#include <cmath>
#include <cstring>

#include <fmt/format.h>

namespace quadnav::services {
namespace {

// bounds a physically possible sample stays within; tighter limits belong to the consumer
constexpr double kMaxJointAngleRad = 4.0 * M_PI;
constexpr double kMaxJointSpeedRadS = 500.0;
constexpr double kMaxTorqueNm = 200.0;
constexpr double kMaxGainKp = 1000.0;
constexpr double kMaxGainKd = 100.0;
constexpr double kMaxPositionM = 1000.0;
constexpr double kMaxSpeedMps = 20.0;
constexpr double kMaxRateRadS = 50.0;
constexpr double kMaxAccelMps2 = 1000.0;
constexpr double kMaxCommandSpeedMps = 2.0;
constexpr double kMaxCommandYawRateRadS = 4.0;
constexpr double kMaxFootholdOffsetM = 0.5;
constexpr double kQuatNormTolerance = 1e-2;

bool terminated(const char* text, size_t capacity) {
  return std::memchr(text, '\0', capacity) != nullptr;
}

template <size_t N>
Rejection check_string(const char (&text)[N], const char* field, bool non_empty) {
  if (!terminated(text, N)) return fmt::format("{} is not NUL-terminated", field);
  if (non_empty && text[0] == '\0') return fmt::format("{} is empty", field);
  return std::nullopt;
}

template <class T, size_t N>
Rejection check_finite(const T (&values)[N], const char* field, double bound) {
  for (size_t i = 0; i < N; ++i) {
    const double v = static_cast<double>(values[i]);
    if (!std::isfinite(v)) return fmt::format("{}[{}] is not finite", field, i);
    if (std::abs(v) > bound) return fmt::format("{}[{}] = {} exceeds {}", field, i, v, bound);
  }
  return std::nullopt;
}

Rejection check_value(double v, const char* field, double lo, double hi) {
  if (!std::isfinite(v)) return fmt::format("{} is not finite", field);
  if (v < lo || v > hi) return fmt::format("{} = {} is outside [{}, {}]", field, v, lo, hi);
  return std::nullopt;
}

Rejection check_quat(const double (&q)[4], const char* field) {
  if (auto r = check_finite(q, field, 2.0)) return r;
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (std::abs(norm - 1.0) > kQuatNormTolerance) {
    return fmt::format("{} has norm {}, expected 1", field, norm);
  }
  return std::nullopt;
}

// reads the enum's bytes as an integer: a sample off the wire may hold any value, and loading
// one outside the enumerators through the enum type is undefined behaviour
template <class E>
Rejection check_enum(const E& value, int count, const char* field) {
  static_assert(sizeof(E) == sizeof(int32_t), "IDL enums are 32-bit");
  int32_t v = 0;
  std::memcpy(&v, &value, sizeof v);
  if (v < 0 || v >= count) return fmt::format("{} = {} is not a known value", field, v);
  return std::nullopt;
}

Rejection check_joint_count(uint8_t count) {
  if (count != msg::kNumJoints) {
    return fmt::format("joint_count = {}, expected {}", count, msg::kNumJoints);
  }
  return std::nullopt;
}

// the pixel count of a width x height image: in 64 bits, as two 16-bit sizes can exceed int
uint64_t pixel_count(unsigned width, unsigned height) { return uint64_t{width} * height; }

Rejection check_image(unsigned width, unsigned height, int max_pixels, float fov_deg) {
  if (width == 0 || height == 0) return fmt::format("image size {}x{} is empty", width, height);
  if (pixel_count(width, height) > static_cast<uint64_t>(max_pixels)) {
    return fmt::format("image size {}x{} exceeds {} pixels", width, height, max_pixels);
  }
  return check_value(fov_deg, "fov_y_deg", 1.0, 179.0);
}

// body state shared by the estimate and the ground truth
template <class S>
Rejection check_body_state(const S& s) {
  if (auto r = check_finite(s.p_world_m, "p_world_m", kMaxPositionM)) return r;
  if (auto r = check_quat(s.quat_world_body, "quat_world_body")) return r;
  if (auto r = check_finite(s.v_world_mps, "v_world_mps", kMaxSpeedMps)) return r;
  if (auto r = check_finite(s.omega_body_rad_s, "omega_body_rad_s", kMaxRateRadS)) return r;
  return check_finite(s.p_feet_world_m, "p_feet_world_m", kMaxPositionM);
}

}  // namespace

Rejection validate(const msg::Header& h) {
  if (h.contract_version != msg::kContractVersion) {
    return fmt::format("contract version {}, expected {}", h.contract_version,
                       msg::kContractVersion);
  }
  if (auto r = check_string(h.source, "header.source", true)) return r;
  return check_enum(h.clock, 2, "header.clock");
}

Rejection validate(const msg::Clock& s) {
  if (auto r = validate(s.header)) return r;
  if (s.sim_time_ns < 0) return std::string("sim_time_ns is negative");
  if (s.step_ns <= 0) return std::string("step_ns is not positive");
  return std::nullopt;
}

Rejection validate(const msg::DepthFrame& s) {
  if (auto r = validate(s.header)) return r;
  if (auto r = check_image(s.width, s.height, msg::kDepthMaxPixels, s.fov_y_deg)) return r;
  if (!(s.min_range_m > 0.0f && s.max_range_m > s.min_range_m && s.max_range_m < 1000.0f)) {
    return fmt::format("range [{}, {}] m is not a valid clipping range", s.min_range_m,
                       s.max_range_m);
  }
  // check_image() bounded it by the array's size
  const uint64_t n = pixel_count(s.width, s.height);
  for (uint64_t i = 0; i < n; ++i) {
    const float d = s.depth_m[i];
    if (!std::isfinite(d)) return fmt::format("depth_m[{}] is not finite", i);
    if (d < s.min_range_m || d > s.max_range_m) {
      return fmt::format("depth_m[{}] = {} is outside the clipping range", i, d);
    }
  }
  return std::nullopt;
}

Rejection validate(const msg::GrayFrame& s) {
  if (auto r = validate(s.header)) return r;
  return check_image(s.width, s.height, msg::kGrayMaxPixels, s.fov_y_deg);
}

Rejection validate(const msg::Imu& s) {
  if (auto r = validate(s.header)) return r;
  if (auto r = check_finite(s.accel_body_mps2, "accel_body_mps2", kMaxAccelMps2)) return r;
  if (auto r = check_finite(s.gyro_body_rad_s, "gyro_body_rad_s", kMaxRateRadS)) return r;
  return check_quat(s.quat_world_body, "quat_world_body");
}

Rejection validate(const msg::JointState& s) {
  if (auto r = validate(s.header)) return r;
  if (auto r = check_joint_count(s.joint_count)) return r;
  if (auto r = check_finite(s.q_rad, "q_rad", kMaxJointAngleRad)) return r;
  if (auto r = check_finite(s.dq_rad_s, "dq_rad_s", kMaxJointSpeedRadS)) return r;
  return check_finite(s.tau_nm, "tau_nm", kMaxTorqueNm);
}

Rejection validate(const msg::StateEstimate& s) {
  if (auto r = validate(s.header)) return r;
  if (s.complete_to_ns != 0 && s.complete_to_ns < s.header.stamp_ns) {
    // a promise about estimates after this one cannot end before it
    return fmt::format("complete_to_ns = {} is before the sample's stamp_ns = {} (0: none)",
                       s.complete_to_ns, s.header.stamp_ns);
  }
  return check_body_state(s);
}

Rejection validate(const msg::GroundTruth& s) {
  if (auto r = validate(s.header)) return r;
  return check_body_state(s);
}

Rejection validate(const msg::ComCommand& s) {
  if (auto r = validate(s.header)) return r;
  if (auto r = check_value(s.v_forward_mps, "v_forward_mps", -kMaxCommandSpeedMps,
                           kMaxCommandSpeedMps)) {
    return r;
  }
  if (auto r = check_value(s.v_lateral_mps, "v_lateral_mps", -kMaxCommandSpeedMps,
                           kMaxCommandSpeedMps)) {
    return r;
  }
  return check_value(s.yaw_rate_rad_s, "yaw_rate_rad_s", -kMaxCommandYawRateRadS,
                     kMaxCommandYawRateRadS);
}

Rejection validate(const msg::FootholdOffset& s) {
  if (auto r = validate(s.header)) return r;
  if (auto r = check_finite(s.offset_m, "offset_m", kMaxFootholdOffsetM)) return r;
  for (int leg = 0; leg < msg::kNumLegs; ++leg) {
    if (s.label[leg] < -1 || s.label[leg] > 63) {
      return fmt::format("label[{}] = {} is outside [-1, 63]", leg, s.label[leg]);
    }
  }
  return std::nullopt;
}

Rejection validate(const msg::NavGoal& s) {
  if (auto r = validate(s.header)) return r;
  return check_finite(s.goal_world_m, "goal_world_m", kMaxPositionM);
}

Rejection validate(const msg::JointCommand& s) {
  if (auto r = validate(s.header)) return r;
  if (auto r = check_joint_count(s.joint_count)) return r;
  if (auto r = check_finite(s.tau_ff_nm, "tau_ff_nm", kMaxTorqueNm)) return r;
  if (auto r = check_finite(s.q_des_rad, "q_des_rad", kMaxJointAngleRad)) return r;
  if (auto r = check_finite(s.dq_des_rad_s, "dq_des_rad_s", kMaxJointSpeedRadS)) return r;
  if (auto r = check_finite(s.kp_nm_rad, "kp_nm_rad", kMaxGainKp)) return r;
  if (auto r = check_finite(s.kd_nm_s_rad, "kd_nm_s_rad", kMaxGainKd)) return r;
  for (int j = 0; j < msg::kNumJoints; ++j) {
    if (s.kp_nm_rad[j] < 0.0 || s.kd_nm_s_rad[j] < 0.0) {
      return fmt::format("gains of joint {} are negative", j);
    }
  }
  return std::nullopt;
}

Rejection validate(const msg::EpisodeControl& s) {
  if (auto r = validate(s.header)) return r;
  if (auto r = check_enum(s.command, 3, "command")) return r;
  if (auto r = check_enum(s.model, 2, "model")) return r;
  if (auto r = check_string(s.scene_path, "scene_path", false)) return r;
  return check_value(s.max_duration_s, "max_duration_s", 0.0, 1e6);
}

Rejection validate(const msg::EpisodeStatus& s) {
  if (auto r = validate(s.header)) return r;
  if (auto r = check_enum(s.state, 8, "state")) return r;
  return check_string(s.reason, "reason", false);
}

Rejection validate(const msg::EpisodeEvent& s) {
  if (auto r = validate(s.header)) return r;
  if (auto r = check_enum(s.kind, 7, "kind")) return r;
  if (auto r = check_finite(s.p_world_m, "p_world_m", kMaxPositionM)) return r;
  if (auto r = check_string(s.other, "other", false)) return r;
  return check_value(s.magnitude, "magnitude", -1e9, 1e9);
}

Rejection validate(const msg::Health& s) {
  if (auto r = validate(s.header)) return r;
  if (auto r = check_string(s.name, "name", true)) return r;
  if (auto r = check_string(s.service, "service", true)) return r;
  if (auto r = check_enum(s.state, 5, "state")) return r;
  if (auto r = check_string(s.message, "message", false)) return r;
  return check_value(s.uptime_s, "uptime_s", 0.0, 1e12);
}

void RejectLog::reject(std::string_view topic, std::string_view source, std::string_view reason) {
  const uint64_t total = ++total_;
  uint64_t suppressed = 0;
  if (limiter_.allow(&suppressed)) {
    if (suppressed > 0) {
      logger_->warn("rejected a sample on '{}' from '{}': {} ({} total; {} similar not logged)",
                    topic, source, reason, total, suppressed);
    } else {
      logger_->warn("rejected a sample on '{}' from '{}': {} ({} total)", topic, source, reason,
                    total);
    }
  }
}

}  // namespace quadnav::services

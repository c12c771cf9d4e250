#pragma once
// Sample validation: what every reader checks before a sample reaches service code.

#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "quadnav/services/logging.hpp"
#include "quadnav/services/messages.hpp"

namespace quadnav::services {

/// Why a sample was refused; empty when it is fine.
using Rejection = std::optional<std::string>;

// Each returns the first reason the sample is not fit to use: a header of another contract
// version or without a source, a size beyond the bounds, a non-finite value, an enum out of
// range or a value no robot could produce.
Rejection validate(const msg::Header& header);
Rejection validate(const msg::Clock& sample);
Rejection validate(const msg::DepthFrame& sample);
Rejection validate(const msg::GrayFrame& sample);
Rejection validate(const msg::Imu& sample);
Rejection validate(const msg::JointState& sample);
Rejection validate(const msg::StateEstimate& sample);
Rejection validate(const msg::GroundTruth& sample);
Rejection validate(const msg::ComCommand& sample);
Rejection validate(const msg::FootholdOffset& sample);
Rejection validate(const msg::NavGoal& sample);
Rejection validate(const msg::JointCommand& sample);
Rejection validate(const msg::EpisodeControl& sample);
Rejection validate(const msg::EpisodeStatus& sample);
Rejection validate(const msg::EpisodeEvent& sample);
Rejection validate(const msg::Health& sample);

/// Counts the samples a process refused and logs why, at a bounded rate. Shared by all the
/// readers of one process; the health topic reports the total.
class RejectLog final {
 public:
  explicit RejectLog(Logger logger) : logger_(std::move(logger)) {}
  RejectLog(const RejectLog&) = delete;
  RejectLog& operator=(const RejectLog&) = delete;

  void reject(std::string_view topic, std::string_view source, std::string_view reason);
  uint64_t total() const { return total_.load(); }

 private:
  Logger logger_;
  std::atomic<uint64_t> total_{0};
  RateLimiter limiter_;
};

}  // namespace quadnav::services

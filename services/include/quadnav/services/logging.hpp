#pragma once
// One logger per service (spdlog), and a rate limit for messages that could flood it.

#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>

namespace quadnav::services {

using Logger = std::shared_ptr<spdlog::logger>;

/// A logger named `name` writing to stderr (and to `file` when not empty), at `level`.
Logger make_logger(const std::string& name, spdlog::level::level_enum level,
                   const std::string& file = {});

/// Parses trace|debug|info|warn|error|critical|off; throws std::invalid_argument otherwise.
spdlog::level::level_enum parse_log_level(std::string_view text);

/// Lets through at most `burst` messages per `period`; counts the ones it held back so the
/// next message that passes can say how many were suppressed. Thread-safe.
class RateLimiter final {
 public:
  explicit RateLimiter(int burst = 5, std::chrono::milliseconds period = std::chrono::seconds(1))
      : burst_(burst), period_ns_(period.count() * 1000000) {}

  /// True when a message may be logged now; `suppressed` gets the count held back since the
  /// last message that passed.
  bool allow(uint64_t* suppressed);

 private:
  int burst_;
  int64_t period_ns_;
  std::mutex mutex_;
  int64_t window_start_ns_ = 0;
  int used_ = 0;
  uint64_t held_back_ = 0;
};

}  // namespace quadnav::services

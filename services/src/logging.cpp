#include "quadnav/services/logging.hpp"

#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>

#include <stdexcept>
#include <vector>

#include "quadnav/services/clock.hpp"

namespace quadnav::services {

Logger make_logger(const std::string& name, spdlog::level::level_enum level,
                   const std::string& file) {
  std::vector<spdlog::sink_ptr> sinks;
  sinks.push_back(std::make_shared<spdlog::sinks::stderr_color_sink_mt>());
  if (!file.empty()) sinks.push_back(std::make_shared<spdlog::sinks::basic_file_sink_mt>(file));
  auto logger = std::make_shared<spdlog::logger>(name, sinks.begin(), sinks.end());
  logger->set_pattern("[%Y-%m-%d %H:%M:%S.%e] [%n] [%^%l%$] %v");
  logger->set_level(level);
  logger->flush_on(spdlog::level::info);
  return logger;
}

spdlog::level::level_enum parse_log_level(std::string_view text) {
  static constexpr std::string_view kNames[] = {"trace", "debug",    "info", "warn",
                                                "error", "critical", "off"};
  for (size_t i = 0; i < std::size(kNames); ++i) {
    if (text == kNames[i]) return static_cast<spdlog::level::level_enum>(i);
  }
  throw std::invalid_argument(
      "expected one of trace, debug, info, warn, error, critical, off; got '" + std::string(text) +
      "'");
}

bool RateLimiter::allow(uint64_t* suppressed) {
  std::lock_guard lock(mutex_);
  const int64_t now = Clock::steady_ns();
  if (now - window_start_ns_ >= period_ns_) {
    window_start_ns_ = now;
    used_ = 0;
  }
  if (used_ >= burst_) {
    ++held_back_;
    return false;
  }
  ++used_;
  if (suppressed != nullptr) *suppressed = held_back_;
  held_back_ = 0;
  return true;
}

}  // namespace quadnav::services

#pragma once
// The frame every quadnav service runs in: common flags, config, logging, DDS, health, shutdown.

#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>

#include "quadnav/services/clock.hpp"
#include "quadnav/services/config.hpp"
#include "quadnav/services/dds.hpp"
#include "quadnav/services/health.hpp"
#include "quadnav/services/logging.hpp"
#include "quadnav/services/shutdown.hpp"
#include "quadnav/services/validate.hpp"

namespace quadnav::services {

/// Exit codes shared by every quadnav executable.
enum ExitCode : int {
  kExitOk = 0,
  kExitFailure = 1,  ///< the service ran and failed
  kExitUsage = 2,    ///< bad flags, bad config, missing file: nothing was started; or a ConfigError
                     ///< from run(), a setting its peers show wrong (the service stopped)
  kExitDdsError = 3,  ///< DDS could not be set up
};

/// Refuses a floating-point option given as nan or inf, which CLI11's range checks let through
/// (every comparison with NaN is false): throws CLI::ValidationError naming the option. Call it
/// on the parsed top-level app inside the try that catches CLI::ParseError; it walks every
/// subcommand.
void check_finite_numbers(const CLI::App& app);

/// An option that takes a whole number from 0 to `max` (a seed, a count). CLI11's
/// NonNegativeNumber answers -1 with a range up to the largest double, 300 digits long, and a
/// number past the option's type with "Could not convert"; this says what it wants. Use it
/// with `->transform(...)`: it drops a leading '+' and leading zeros, which CLI11 would read
/// as octal ("010" is 10).
CLI::Validator whole_number(uint64_t max = std::numeric_limits<uint64_t>::max());
/// An option that takes a number of 0 or more (minutes, metres), said as plainly.
CLI::Validator zero_or_more();

/// The flags every service takes. Defaults come from the environment a launcher sets
/// (QUADNAV_NAME, QUADNAV_DOMAIN), then from built-in values.
struct ServiceOptions {
  std::string name;         ///< instance name: header.source and the health key
  uint32_t domain = 0;      ///< DDS domain id
  std::string config_path;  ///< YAML config; empty: every key at its default
  std::string dds_config;   ///< see resolve_dds_config()
  std::string log_level = "info";
};

/// What a service sees while it runs.
class ServiceContext final {
 public:
  ServiceContext(const ServiceOptions& options, const std::string& service, Clock::Kind clock,
                 Logger logger, const std::string& dds_config,
                 std::chrono::milliseconds health_period, std::chrono::milliseconds stall_timeout);
  ~ServiceContext();
  ServiceContext(const ServiceContext&) = delete;
  ServiceContext& operator=(const ServiceContext&) = delete;

  const ServiceOptions& options() const { return options_; }
  const std::string& name() const { return options_.name; }
  Participant& participant() { return participant_; }
  Clock& clock() { return clock_; }
  const Logger& log() const { return logger_; }
  RejectLog& rejects() { return rejects_; }
  HealthReporter& health() { return *health_; }
  Shutdown& shutdown() { return shutdown_; }
  /// A guard condition triggered on shutdown, for a service's waitset.
  GuardCondition& shutdown_guard() { return shutdown_guard_; }
  /// The header stamp for this service's writers.
  HeaderStamp stamp() const { return HeaderStamp{options_.name, &clock_}; }

 private:
  ServiceOptions options_;
  Logger logger_;
  Clock clock_;
  Shutdown& shutdown_;
  Participant participant_;
  RejectLog rejects_;
  GuardCondition shutdown_guard_;
  std::unique_ptr<HealthReporter> health_;
};

/// A service's own part. The frame calls add_flags(), then configure() with the loaded
/// config, then finish() on it (unknown keys are errors), then run().
class ServiceBody {
 public:
  virtual ~ServiceBody() = default;
  /// Extra command-line flags.
  virtual void add_flags(CLI::App& app) { (void)app; }
  /// Reads the service's keys; throws ConfigError (or std::invalid_argument) on bad values.
  virtual void configure(const Config& config) = 0;
  /// Does the work until ctx.shutdown() is requested; returns an exit code. Set health to
  /// READY once the service does what it says.
  virtual int run(ServiceContext& ctx) = 0;
};

/// Describes a service for --help.
struct ServiceInfo {
  std::string executable;   ///< e.g. "sim_service"
  std::string description;  ///< what it does, what it publishes and subscribes
};

/// main() of a service: parses flags, loads and validates the config, sets up logging, DDS and
/// health, runs `body`, and turns every error into a message and an exit code. With --check it
/// stops after the config and the DDS config are validated: "<exe>: configuration OK" and
/// kExitOk, or the error and kExitUsage; no DDS entity is created.
int run_service(int argc, char** argv, const ServiceInfo& info, ServiceBody& body);

}  // namespace quadnav::services

namespace quadnav::services {

/// main() of a service whose real work has not been built yet: it runs the frame (flags,
/// config, DDS, health) and reports READY with `ready_message` until asked to stop.
int run_frame_only(int argc, char** argv, const ServiceInfo& info,
                   const std::string& ready_message);

}  // namespace quadnav::services

#include "quadnav/services/service_app.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <thread>

#include <unistd.h>

#include <fmt/format.h>

#include "quadnav/services/dds_config.hpp"
#include "quadnav/services/domain_lock.hpp"

namespace quadnav::services {
namespace {

std::string env_or(const char* name, const std::string& fallback) {
  const char* value = std::getenv(name);
  return value != nullptr && value[0] != '\0' ? value : fallback;
}

}  // namespace

ServiceContext::ServiceContext(const ServiceOptions& options, const std::string& service,
                               Clock::Kind clock, Logger logger, const std::string& dds_config,
                               std::chrono::milliseconds health_period,
                               std::chrono::milliseconds stall_timeout)
    : options_(options),
      logger_(std::move(logger)),
      clock_(clock),
      shutdown_(Shutdown::install()),
      participant_(options.domain, dds_config),
      rejects_(logger_),
      shutdown_guard_(participant_) {
  health_ = std::make_unique<HealthReporter>(participant_, options_.name, service, rejects_,
                                             health_period, logger_, stall_timeout);
  shutdown_.on_request([this] { shutdown_guard_.trigger(); });
}

ServiceContext::~ServiceContext() { shutdown_.clear_wakeups(); }

void check_finite_numbers(const CLI::App& app) {
  for (const CLI::Option* option : app.get_options()) {
    if (option->count() == 0 || option->get_type_name().find("FLOAT") == std::string::npos) {
      continue;
    }
    for (const std::string& text : option->results()) {
      char* end = nullptr;
      const double value = std::strtod(text.c_str(), &end);
      if (end != text.c_str() && !std::isfinite(value)) {
        throw CLI::ValidationError(option->get_name(),
                                   "must be a finite number, got '" + text + "'");
      }
    }
  }
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; })) {
    check_finite_numbers(*sub);
  }
}

CLI::Validator whole_number(uint64_t max) {
  return CLI::Validator(
      [max](std::string& text) -> std::string {
        // CLI11 reads "010" as octal and "+5" is a number too: the decimal digits alone go on
        if (!text.empty() && text[0] == '+') text.erase(0, 1);
        while (text.size() > 1 && text[0] == '0') text.erase(0, 1);
        const bool digits = !text.empty() && std::all_of(text.begin(), text.end(), [](char c) {
          return c >= '0' && c <= '9';
        });
        errno = 0;
        const unsigned long long value = digits ? std::strtoull(text.c_str(), nullptr, 10) : 0;
        if (!digits || errno == ERANGE || value > max) {
          return fmt::format("must be a whole number from 0 to {}, got '{}'", max, text);
        }
        return "";
      },
      "UINT");
}

CLI::Validator zero_or_more() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        char* end = nullptr;
        const double value = std::strtod(text.c_str(), &end);
        if (text.empty() || end == text.c_str() || *end != '\0' || !(value >= 0.0) ||
            !std::isfinite(value)) {
          return fmt::format("must be a finite number of 0 or more, got '{}'", text);
        }
        return "";
      },
      "NUMBER >= 0");
}

int run_service(int argc, char** argv, const ServiceInfo& info, ServiceBody& body) {
  Shutdown& shutdown = Shutdown::install();

  ServiceOptions options;
  options.name = env_or("QUADNAV_NAME", info.executable);
  const std::string domain_env = env_or("QUADNAV_DOMAIN", "0");

  CLI::App app(info.description, info.executable);
  app.get_formatter()->column_width(32);
  int64_t domain = 0;
  try {
    size_t used = 0;
    domain = std::stoll(domain_env, &used);
    if (used != domain_env.size()) throw std::invalid_argument("trailing characters");
  } catch (const std::exception&) {
    std::cerr << info.executable << ": QUADNAV_DOMAIN='" << domain_env
              << "' is not a whole number\n";
    return kExitUsage;
  }
  app.add_option("--config", options.config_path, "YAML config file (default: built-in values)")
      ->check(CLI::ExistingFile);
  app.add_option("--domain", domain, "DDS domain id (default: $QUADNAV_DOMAIN or 0)")
      ->check(CLI::Range(0, 232));
  app.add_option("--name", options.name,
                 "instance name in headers and health (default: $QUADNAV_NAME or the executable)");
  app.add_option("--dds-config", options.dds_config,
                 "Cyclone DDS XML file, 'loopback', 'shm' (shared memory; needs iox-roudi, "
                 "docs/runtime.md) or 'env' (default: $CYCLONEDDS_URI, else loopback)");
  app.add_option("--log-level", options.log_level, "trace|debug|info|warn|error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "critical", "off"}));
  bool check_only = false;
  app.add_flag("--check", check_only,
               "load and validate the flags, the config file and the DDS config, print "
               "'<exe>: configuration OK' and exit without starting anything");
  body.add_flags(app);
  try {
    app.parse(argc, argv);
    check_finite_numbers(app);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitUsage;
  }
  if (domain < 0 || domain > 232) {
    std::cerr << info.executable << ": domain " << domain << " is outside [0, 232]\n";
    return kExitUsage;
  }
  options.domain = static_cast<uint32_t>(domain);
  if (options.name.empty() || options.name.size() > 31) {
    std::cerr << info.executable << ": --name must have 1 to 31 characters\n";
    return kExitUsage;
  }

  // configuration: every problem is reported before anything starts
  Clock::Kind clock_kind = Clock::Kind::kWall;
  std::chrono::milliseconds health_period{200};
  std::chrono::milliseconds stall_timeout{5000};
  std::string dds_config;
  try {
    const Config config = options.config_path.empty() ? Config::empty("<built-in defaults>")
                                                      : Config::load_file(options.config_path);
    clock_kind = parse_clock_kind(config.get_choice("clock", "wall", {"sim", "wall"}));
    health_period =
        std::chrono::milliseconds(config.get<int>("health_period_ms", 200, Range<int>{20, 10000}));
    // 0 turns the heartbeat check off; below 500 ms it would fire between the turns of a loop
    // that waits its full slice (100 ms in the sim and perception, 250 ms in the controller)
    stall_timeout =
        std::chrono::milliseconds(config.get<int>("stall_timeout_ms", 5000, Range<int>{0, 600000}));
    if (stall_timeout.count() > 0 && stall_timeout.count() < 500) {
      throw ConfigError(fmt::format("{}: {} ms is below 500 ms (0 turns the check off)",
                                    config.where("stall_timeout_ms"), stall_timeout.count()));
    }
    body.configure(config);
    config.finish();
    dds_config = resolve_dds_config(options.dds_config);
  } catch (const DdsUnavailable& e) {
    // sound, but not yet servable on this host (RouDi starting after this service at boot):
    // an exit systemd's Restart=on-failure retries, where exit 2 would keep the unit down
    std::cerr << info.executable << ": " << e.what() << "\n";
    return kExitDdsError;
  } catch (const std::exception& e) {
    std::cerr << info.executable << ": " << e.what() << "\n";
    return kExitUsage;
  }
  // --check stops here: everything a start would refuse has been refused, no DDS entity exists
  if (check_only) {
    std::cout << info.executable << ": configuration OK\n";
    return kExitOk;
  }

  Logger logger = make_logger(options.name, parse_log_level(options.log_level));
  // This service's share of its domain on this host: a bench or a launch on the same domain
  // would mix its topics with this set's, and is refused while any service holds a share. The
  // whole claim held by this process's parent is the parent's set's (a bench's worker, a
  // launch); held by anyone else, this service would join another set.
  DomainLock share;
  try {
    std::string held_by;
    const std::string me =
        fmt::format("{} '{}' on domain {}", info.executable, options.name, options.domain);
    // the whole claim is this set's when its holder started this service: the parent, or
    // (through a wrapper script) the process named in QUADNAV_CLAIMED_BY, which only a
    // holder sets (a holder that could not write its description, in a lock file another
    // user made read-only, is taken at its word). A claim about to go (a bench ending, a
    // probe for a free domain) is waited for a second.
    const char* claimed_by = std::getenv(kClaimedByVariable);
    const long named = claimed_by != nullptr ? std::strtol(claimed_by, nullptr, 10) : 0;
    bool ours = false;
    for (int attempt = 0; attempt < 10; ++attempt) {
      held_by.clear();
      if (DomainLock::try_share(options.domain, me, &share, &held_by)) break;
      const pid_t holder = holder_pid(held_by);
      ours = holder == getppid() || (named > 0 && (holder == named || holder < 0));
      if (ours) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    if (!held_by.empty() && !ours) {
      const std::string why = fmt::format(
          "DDS domain {} is claimed on this host by {}, another process set: this service "
          "would read and write its topics. Stop that one, or give this set another --domain",
          options.domain, held_by);
      logger->error("{}", why);
      return kExitDdsError;
    }
  } catch (const std::exception& e) {
    // the claim guards against a mistake; without a lock folder the service still runs
    logger->warn("{} (this service runs without its claim on domain {})", e.what(), options.domain);
  }
  try {
    ServiceContext ctx(options, info.executable, clock_kind, logger, dds_config, health_period,
                       stall_timeout);
    logger->info("{} '{}' on DDS domain {} ({} clock)", info.executable, options.name,
                 options.domain, clock_kind == Clock::Kind::kSim ? "sim" : "wall");
    int code = kExitFailure;
    try {
      code = body.run(ctx);
    } catch (const DdsError& e) {
      // the service's own topics, readers and writers are made in run(): a refusal there (a
      // DDS Security permission, say) is DDS that could not be set up, as documented
      logger->error("{}", e.what());
      ctx.health().set_state(quadnav_msg_HEALTH_FAILED, e.what());
      return kExitDdsError;
    } catch (const ConfigError& e) {
      // a setting found wrong only once peers speak (a tick that is not the sim's step): a
      // restart would meet it again, so it exits as bad config does
      logger->error("stopped by its configuration: {}", e.what());
      ctx.health().set_state(quadnav_msg_HEALTH_FAILED, e.what());
      return kExitUsage;
    } catch (const std::exception& e) {
      logger->error("stopped by an error: {}", e.what());
      ctx.health().set_state(quadnav_msg_HEALTH_FAILED, e.what());
      return kExitFailure;
    }
    ctx.health().set_state(quadnav_msg_HEALTH_STOPPING, "shutting down");
    if (shutdown.signal_number() != 0) {
      logger->info("stopping on signal {}", shutdown.signal_number());
    }
    return code;
  } catch (const DdsError& e) {
    // the domain or participant: Cyclone's own message, above, names a place in the text it was
    // handed, which this says the files of
    logger->error("{}; the configuration: {}", e.what(), describe_dds_config(options.dds_config));
    return kExitDdsError;
  }
}

}  // namespace quadnav::services

namespace quadnav::services {
namespace {

class FrameOnlyBody final : public ServiceBody {
 public:
  explicit FrameOnlyBody(std::string message) : message_(std::move(message)) {}
  void configure(const Config& config) override { (void)config; }
  int run(ServiceContext& ctx) override {
    ctx.health().set_state(quadnav_msg_HEALTH_READY, message_);
    HealthReporter::Loop loop(ctx.health(), "main");
    while (!ctx.shutdown().wait_for(std::chrono::milliseconds(100))) loop.beat();
    return kExitOk;
  }

 private:
  std::string message_;
};

}  // namespace

int run_frame_only(int argc, char** argv, const ServiceInfo& info,
                   const std::string& ready_message) {
  FrameOnlyBody body(ready_message);
  return run_service(argc, argv, info, body);
}

}  // namespace quadnav::services

#include "quadnav/orchestrator/launch_set.hpp"

#include <unistd.h>

#include <cstdlib>
#include <set>
#include <sstream>

#include <fmt/format.h>

#include "quadnav/services/dds_config.hpp"

namespace quadnav::embedded {
extern const std::string_view local_yaml;
}

namespace quadnav::orchestrator {
namespace {

using services::Config;
using services::ConfigError;
using services::Range;

bool is_executable(const std::filesystem::path& path) {
  std::error_code ec;
  return std::filesystem::is_regular_file(path, ec) && access(path.c_str(), X_OK) == 0;
}

std::filesystem::path find_executable(const Config& cfg, const std::string& key,
                                      const std::string& name,
                                      const std::filesystem::path& base_dir,
                                      const std::filesystem::path& exe_dir) {
  if (name.find('/') != std::string::npos) {
    const std::filesystem::path given(name);
    const std::filesystem::path path = given.is_absolute() ? given : base_dir / given;
    if (!is_executable(path)) {
      throw ConfigError(fmt::format("{}: executable '{}' does not exist or is not executable",
                                    cfg.where(key), path.string()));
    }
    return std::filesystem::absolute(path).lexically_normal();
  }
  std::vector<std::filesystem::path> searched;
  if (!exe_dir.empty()) searched.push_back(exe_dir);
  if (const char* path_env = std::getenv("PATH")) {
    std::stringstream dirs(path_env);
    std::string dir;
    while (std::getline(dirs, dir, ':')) {
      if (!dir.empty()) searched.emplace_back(dir);
    }
  }
  for (const auto& dir : searched) {
    if (is_executable(dir / name)) return std::filesystem::absolute(dir / name);
  }
  throw ConfigError(fmt::format("{}: executable '{}' not found in {} or on PATH", cfg.where(key),
                                name, exe_dir.empty() ? "(no build dir)" : exe_dir.string()));
}

RestartPolicy parse_restart(const Config& cfg) {
  const std::string value = cfg.get_choice("restart", "never", {"never", "on-failure", "always"});
  if (value == "on-failure") return RestartPolicy::kOnFailure;
  if (value == "always") return RestartPolicy::kAlways;
  return RestartPolicy::kNever;
}

}  // namespace

std::string_view to_string(RestartPolicy policy) {
  switch (policy) {
    case RestartPolicy::kNever:
      return "never";
    case RestartPolicy::kOnFailure:
      return "on-failure";
    case RestartPolicy::kAlways:
      return "always";
  }
  return "unknown";
}

LaunchSet load_launch_set(const Config& cfg, const std::filesystem::path& base_dir,
                          const std::filesystem::path& exe_dir) {
  LaunchSet set;
  set.origin = cfg.origin();
  set.base_dir = base_dir;
  set.name = cfg.require<std::string>("name");
  const auto domain = cfg.get<uint32_t>("domain", 0, Range<uint32_t>{0, 232});

  const std::string dds = cfg.get<std::string>("dds_config", "loopback");
  if (dds == "loopback" || dds == "shm") {
    try {
      set.dds_config_xml = services::resolve_dds_config(dds);
    } catch (const std::exception& e) {
      throw ConfigError(cfg.where("dds_config") + ": " + e.what());
    }
    set.dds_config_uri = set.dds_config_xml;
  } else {
    const std::filesystem::path path =
        std::filesystem::path(dds).is_absolute() ? std::filesystem::path(dds) : base_dir / dds;
    try {
      set.dds_config_xml = services::resolve_dds_config(path.string());
    } catch (const std::exception& e) {
      throw ConfigError(cfg.where("dds_config") + ": " + e.what());
    }
    set.dds_config_uri = "file://" + std::filesystem::absolute(path).lexically_normal().string();
  }
  set.ready_timeout = std::chrono::milliseconds(static_cast<int64_t>(
      1000.0 * cfg.get<double>("ready_timeout_s", 15.0, Range<double>{0.1, 600.0})));
  set.stop_timeout = std::chrono::milliseconds(static_cast<int64_t>(
      1000.0 * cfg.get<double>("stop_timeout_s", 3.0, Range<double>{0.1, 60.0})));
  set.health_timeout = std::chrono::milliseconds(static_cast<int64_t>(
      1000.0 * cfg.get<double>("health_timeout_s", 3.0, Range<double>{0.2, 600.0})));

  std::set<std::string> names;
  const std::vector<Config> procs = cfg.sections("processes");
  if (procs.empty())
    throw ConfigError(cfg.where("processes") + ": a launch set needs at least one process");
  for (const Config& p : procs) {
    ProcessSpec spec;
    spec.name = p.require<std::string>("name");
    if (spec.name.empty() || spec.name.size() > 31 ||
        spec.name.find_first_of("/ \t") != std::string::npos) {
      throw ConfigError(p.where("name") + ": '" + spec.name +
                        "' must be 1 to 31 characters without '/' or spaces");
    }
    if (!names.insert(spec.name).second) {
      throw ConfigError(p.where("name") + ": '" + spec.name + "' is used twice");
    }
    spec.executable =
        find_executable(p, "executable", p.require<std::string>("executable"), base_dir, exe_dir);
    spec.args = p.strings("args");
    spec.env = p.string_map("env");
    // the launcher names each process's domain, name and DDS config, watches that domain and
    // claims it: a process told otherwise would run where the launcher does not look
    for (const std::string& arg : spec.args) {
      for (const char* owned : {"--domain", "--name", "--dds-config"}) {
        if (arg == owned || arg.rfind(std::string(owned) + "=", 0) == 0) {
          throw ConfigError(fmt::format(
              "{}: '{}' is the launcher's to set (the process's `domain`, `name` and the set's "
              "`dds_config` keys)",
              p.where("args"), arg));
        }
      }
    }
    for (const auto& [key, value] : spec.env) {
      if (key == "QUADNAV_DOMAIN" || key == "QUADNAV_NAME" || key == "CYCLONEDDS_URI") {
        throw ConfigError(fmt::format(
            "{}: {} is the launcher's to set (the process's `domain`, `name` and the set's "
            "`dds_config` keys)",
            p.where("env"), key));
      }
    }
    spec.domain = p.get<uint32_t>("domain", domain, Range<uint32_t>{0, 232});
    spec.required = p.get<bool>("required", true);
    spec.health = p.get<bool>("health", true);
    spec.restart = parse_restart(p);
    spec.max_restarts = p.get<int>("max_restarts", 3, Range<int>{0, 1000});
    spec.restart_delay =
        std::chrono::milliseconds(p.get<int>("restart_delay_ms", 500, Range<int>{0, 60000}));
    set.processes.push_back(std::move(spec));
  }
  cfg.finish();
  return set;
}

LaunchSet embedded_local_set(const std::filesystem::path& exe_dir) {
  const Config cfg =
      Config::from_string(std::string(embedded::local_yaml), "<embedded deploy/local.yaml>");
  return load_launch_set(cfg, std::filesystem::current_path(), exe_dir);
}

}  // namespace quadnav::orchestrator

#pragma once
// A process set: the processes one `quadnav launch` starts, read from a YAML launch file.

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "quadnav/services/config.hpp"

namespace quadnav::orchestrator {

enum class RestartPolicy { kNever, kOnFailure, kAlways };

/// One process of a set, with its executable already found on disk.
struct ProcessSpec {
  std::string name;                  ///< instance name (QUADNAV_NAME), log file name
  std::filesystem::path executable;  ///< absolute path
  std::vector<std::string> args;
  std::map<std::string, std::string> env;  ///< added to the launcher's environment
  uint32_t domain = 0;
  bool required = true;  ///< when it is gone for good, the whole set stops
  bool health = true;    ///< reports msg::Health; the launcher waits for it to be ready
  RestartPolicy restart = RestartPolicy::kNever;
  int max_restarts = 3;
  std::chrono::milliseconds restart_delay{500};
};

struct LaunchSet {
  std::string name;
  std::string origin;              ///< the launch file, or "<embedded local.yaml>"
  std::filesystem::path base_dir;  ///< children run here; relative paths resolve from here
  std::string dds_config_uri;      ///< CYCLONEDDS_URI for children: file://... or inline XML
  std::string dds_config_xml;      ///< the same configuration, for the launcher's own use
  std::chrono::milliseconds ready_timeout{15000};
  std::chrono::milliseconds stop_timeout{3000};
  std::chrono::milliseconds health_timeout{3000};
  std::vector<ProcessSpec> processes;
};

/// Reads a launch set. `base_dir` is the launch file's folder; executables without a '/' are
/// looked up in `exe_dir` (where quadnav itself lives), then on PATH. Throws
/// services::ConfigError naming the file and the key on any problem: an unknown key, a missing
/// executable, a missing DDS config file, a duplicate name.
LaunchSet load_launch_set(const services::Config& config, const std::filesystem::path& base_dir,
                          const std::filesystem::path& exe_dir);

/// The built-in process set (deploy/local.yaml): every service on this machine over loopback.
LaunchSet embedded_local_set(const std::filesystem::path& exe_dir);

std::string_view to_string(RestartPolicy policy);

}  // namespace quadnav::orchestrator

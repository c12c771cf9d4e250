#include "quadnav/services/dds_config.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <utility>
#include <vector>

namespace quadnav::embedded {
extern const std::string_view loopback_xml;
extern const std::string_view shm_xml;
}  // namespace quadnav::embedded

namespace quadnav::services {
namespace {

std::string read_config_file(const std::string& path, const std::string& what) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw std::runtime_error(path + ": DDS config file not found (" + what + ")");
  }
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot read the DDS config file (" + what + ")");
  std::stringstream text;
  text << in.rdbuf();
  if (text.str().find("<CycloneDDS") == std::string::npos) {
    throw std::runtime_error(path + ": not a Cyclone DDS config file (no <CycloneDDS> element; " +
                             what + ")");
  }
  return text.str();
}

// a configuration (XML, or a list of documents Cyclone merges) that turns shared memory on:
// the last <Enable> of a <SharedMemory> block outside comments decides, as a later part of a
// list overrides an earlier one
bool enables_shared_memory(const std::string& with_comments) {
  std::string config;
  for (std::string::size_type from = 0; from < with_comments.size();) {
    const auto open = with_comments.find("<!--", from);
    config.append(with_comments, from, open == std::string::npos ? open : open - from);
    if (open == std::string::npos) break;
    const auto close = with_comments.find("-->", open + 4);
    if (close == std::string::npos) break;
    from = close + 3;
  }
  bool enabled = false;
  for (auto at = config.find("<SharedMemory>"); at != std::string::npos;
       at = config.find("<SharedMemory>", at + 1)) {
    const auto end = config.find("</SharedMemory>", at);
    const std::string block = config.substr(at, end == std::string::npos ? end : end - at);
    const auto enable = block.find("<Enable>");
    if (enable == std::string::npos) continue;
    const auto value = block.find_first_not_of(" \t\r\n", enable + 8);
    enabled = value != std::string::npos && block.compare(value, 4, "true") == 0;
  }
  return enabled;
}

std::string checked(std::string config, const std::string& what) {
  if (enables_shared_memory(config) && !roudi_running()) {
    throw DdsUnavailable(
        what +
        " enables shared memory, but iceoryx's RouDi daemon is not running on this host: "
        "start `iox-roudi` (apt package iceoryx) first, or use --dds-config loopback");
  }
  return config;
}

// `value` read as Cyclone reads a configuration: XML as it is; otherwise one file, or a
// comma-separated list of files (each a path or a file:// URI), each checked and read, joined
// with commas for Cyclone to merge, later files over earlier ones. An XML fragment's text may
// hold commas, so a value with XML in it is not split.
// `sources`, when given, gets each file's path and where its text starts in the result
std::string read_config_list(const std::string& value, const std::string& what,
                             std::vector<std::pair<size_t, std::string>>* sources = nullptr) {
  if (value.empty() || value.find('<') != std::string::npos) return value;
  constexpr std::string_view kFile = "file://";
  std::string out;
  std::string::size_type from = 0;
  while (from <= value.size()) {
    const auto comma = value.find(',', from);
    const auto to = comma == std::string::npos ? value.size() : comma;
    std::string part = value.substr(from, to - from);
    part.erase(0, part.find_first_not_of(" \t"));
    part.erase(part.find_last_not_of(" \t") + 1);
    if (part.empty()) {
      throw std::runtime_error("'" + value + "': an empty entry in the list of DDS config files (" +
                               what + ")");
    }
    if (part.rfind(kFile, 0) == 0) part.erase(0, kFile.size());
    if (!out.empty()) out += ',';
    const std::string text = read_config_file(part, what);
    // Cyclone skips what comes before the document's first '<' and counts from there
    if (sources != nullptr) sources->emplace_back(out.size() + text.find('<'), part);
    out += text;
    if (comma == std::string::npos) break;
    from = comma + 1;
  }
  return out;
}

std::string from_environment(std::vector<std::pair<size_t, std::string>>* sources = nullptr) {
  const char* uri = std::getenv("CYCLONEDDS_URI");
  return read_config_list(uri == nullptr ? "" : uri, "from CYCLONEDDS_URI", sources);
}

// a list's files as Cyclone's messages number them: "CYCLONEDDS_URI+N line L" is line L of the
// document that starts at character N of what it was handed
std::string describe_files(const std::vector<std::pair<size_t, std::string>>& sources,
                           const std::string& what) {
  if (sources.empty()) {
    const char* uri = std::getenv("CYCLONEDDS_URI");
    return what == "CYCLONEDDS_URI" && (uri == nullptr || uri[0] == '\0')
               ? "CYCLONEDDS_URI, which is not set (Cyclone's own defaults)"
               : what + " (XML given in place)";
  }
  std::string files;
  for (const auto& [offset, path] : sources) {
    files += (files.empty() ? "" : ", ") + path + " at +" + std::to_string(offset);
  }
  return what + ": " + files +
         " (Cyclone names a place as 'CYCLONEDDS_URI+N line L': line L of the file at +N)";
}

}  // namespace

const std::string& loopback_dds_config() {
  static const std::string xml(embedded::loopback_xml);
  return xml;
}

std::string resolve_dds_config(const std::string& flag_value) {
  if (flag_value == "loopback") return loopback_dds_config();
  // Cyclone merges a comma-separated list of configurations, later ones over earlier ones
  if (flag_value == "shm") {
    return checked(loopback_dds_config() + "," + std::string(embedded::shm_xml),
                   "--dds-config shm");
  }
  if (flag_value == "env") return checked(from_environment(), "CYCLONEDDS_URI");
  if (!flag_value.empty()) {
    return checked(read_config_list(flag_value, "given with --dds-config"), flag_value);
  }
  const char* uri = std::getenv("CYCLONEDDS_URI");
  if (uri != nullptr && uri[0] != '\0') return checked(from_environment(), "CYCLONEDDS_URI");
  return loopback_dds_config();
}

std::string describe_dds_config(const std::string& flag_value) {
  if (flag_value == "loopback") return "the built-in loopback configuration";
  if (flag_value == "shm") return "the built-in loopback and shared-memory configurations";
  std::vector<std::pair<size_t, std::string>> sources;
  try {
    if (flag_value == "env") {
      from_environment(&sources);
      return describe_files(sources, "CYCLONEDDS_URI");
    }
    if (!flag_value.empty()) {
      read_config_list(flag_value, "given with --dds-config", &sources);
      return describe_files(sources, "--dds-config");
    }
    const char* uri = std::getenv("CYCLONEDDS_URI");
    if (uri != nullptr && uri[0] != '\0') {
      from_environment(&sources);
      return describe_files(sources, "CYCLONEDDS_URI");
    }
  } catch (const std::exception& e) {
    return e.what();
  }
  return "the built-in loopback configuration";
}

void refuse_shared_memory(const std::string& flag_value, const std::string& who) {
  if (flag_value == "shm" || enables_shared_memory(resolve_dds_config(flag_value))) {
    throw std::invalid_argument(
        who + " cannot run on shared memory (--dds-config " + flag_value +
        "): it reads state/ground_truth at every 2 ms tick, and Cyclone's iceoryx reader runs "
        "out of chunks under that flood (TOO_MANY_CHUNKS_HELD_IN_PARALLEL) and stops "
        "delivering, so every worker would fail; use --dds-config loopback (services started "
        "on their own, and bench_perception, do run on shm)");
  }
}

bool roudi_running() {
  // RouDi holds an exclusive flock on its lock file for as long as it runs
  const int fd = ::open("/tmp/roudi.lock", O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const bool held = ::flock(fd, LOCK_EX | LOCK_NB) != 0 && errno == EWOULDBLOCK;
  ::close(fd);  // releases the lock if this process took it
  return held;
}

}  // namespace quadnav::services

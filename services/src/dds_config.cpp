#include "quadnav/services/dds_config.hpp"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string_view>

namespace quadnav::embedded {
extern const std::string_view loopback_xml;
}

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

std::string from_environment() {
  const char* uri = std::getenv("CYCLONEDDS_URI");
  std::string value = uri == nullptr ? "" : uri;
  constexpr std::string_view kFile = "file://";
  if (value.rfind(kFile, 0) == 0) {
    return read_config_file(value.substr(kFile.size()), "from CYCLONEDDS_URI");
  }
  if (!value.empty() && value.find('<') == std::string::npos) {
    return read_config_file(value, "from CYCLONEDDS_URI");
  }
  return value;
}

}  // namespace

const std::string& loopback_dds_config() {
  static const std::string xml(embedded::loopback_xml);
  return xml;
}

std::string resolve_dds_config(const std::string& flag_value) {
  if (flag_value == "loopback") return loopback_dds_config();
  if (flag_value == "env") return from_environment();
  if (!flag_value.empty()) return read_config_file(flag_value, "given with --dds-config");
  const char* uri = std::getenv("CYCLONEDDS_URI");
  if (uri != nullptr && uri[0] != '\0') return from_environment();
  return loopback_dds_config();
}

}  // namespace quadnav::services

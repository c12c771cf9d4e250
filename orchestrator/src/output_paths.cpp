#include "quadnav/orchestrator/output_paths.hpp"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <iostream>

#include <fmt/format.h>

namespace quadnav::orchestrator {

namespace fs = std::filesystem;

void prepare_output_dir(const fs::path& dir, const std::string& option) {
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec)) {
    throw OutputPathError(fmt::format("{} {}: is a file, not a folder", option, dir.string()));
  }
  fs::create_directories(dir, ec);
  if (ec) {
    throw OutputPathError(
        fmt::format("{} {}: cannot create the folder: {}", option, dir.string(), ec.message()));
  }
  if (::access(dir.c_str(), W_OK | X_OK) != 0) {
    throw OutputPathError(fmt::format("{} {}: cannot write in the folder: {}", option, dir.string(),
                                      std::strerror(errno)));
  }
}

void prepare_output_file(const fs::path& file, const std::string& option) {
  std::error_code ec;
  if (fs::is_directory(file, ec)) {
    throw OutputPathError(
        fmt::format("{} {}: is a folder; give a file name", option, file.string()));
  }
  const fs::path parent = file.parent_path().empty() ? fs::path(".") : file.parent_path();
  fs::create_directories(parent, ec);
  if (ec) {
    throw OutputPathError(fmt::format("{} {}: cannot create its folder {}: {}", option,
                                      file.string(), parent.string(), ec.message()));
  }
  if (::access(parent.c_str(), W_OK | X_OK) != 0) {
    throw OutputPathError(fmt::format("{} {}: cannot write in its folder {}: {}", option,
                                      file.string(), parent.string(), std::strerror(errno)));
  }
  if (fs::exists(file, ec) && ::access(file.c_str(), W_OK) != 0) {
    throw OutputPathError(
        fmt::format("{} {}: cannot write it: {}", option, file.string(), std::strerror(errno)));
  }
}

namespace {

template <class F>
bool ready(const std::string& command, F&& prepare) {
  try {
    prepare();
    return true;
  } catch (const OutputPathError& e) {
    std::cerr << command << ": " << e.what() << "\n";
    return false;
  }
}

}  // namespace

bool output_dir_ready(const std::string& command, const fs::path& dir, const std::string& option) {
  return ready(command, [&] { prepare_output_dir(dir, option); });
}

bool output_file_ready(const std::string& command, const fs::path& file,
                       const std::string& option) {
  return ready(command, [&] { prepare_output_file(file, option); });
}

}  // namespace quadnav::orchestrator

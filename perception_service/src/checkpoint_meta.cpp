#include "quadnav/perception/checkpoint_meta.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <sstream>

#include <fmt/format.h>

// the build-time stamp (cmake/GitCommit.cmake)
extern const char* quadnav_git_commit();

namespace quadnav::perception {
namespace {

std::string escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '\\')
      out += "\\\\";
    else if (c == '\t')
      out += "\\t";
    else if (c == '\n')
      out += "\\n";
    else
      out += c;
  }
  return out;
}

std::string unescape(const std::string& s) {
  std::string out;
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '\\' || i + 1 == s.size()) {
      out += s[i];
      continue;
    }
    const char n = s[++i];
    out += n == 't' ? '\t' : n == 'n' ? '\n' : n;
  }
  return out;
}

[[noreturn]] void bad(const std::string& path, const std::string& what) {
  throw CheckpointError(fmt::format("{}: checkpoint metadata: {}", path, what));
}

long long to_int(const std::string& v, const std::string& key, const std::string& path) {
  char* end = nullptr;
  errno = 0;
  const long long x = std::strtoll(v.c_str(), &end, 10);
  if (v.empty() || *end != '\0' || errno != 0)
    bad(path, fmt::format("'{}' is not an integer: '{}'", key, v));
  return x;
}

double to_double(const std::string& v, const std::string& key, const std::string& path) {
  char* end = nullptr;
  errno = 0;
  const double x = std::strtod(v.c_str(), &end);
  // nan and inf parse, and would reach the controller as a foothold or scale every input
  if (v.empty() || *end != '\0' || errno != 0 || !std::isfinite(x))
    bad(path, fmt::format("'{}' is not a finite number: '{}'", key, v));
  return x;
}

}  // namespace

std::string encode_meta(const CheckpointMeta& m) {
  std::string out;
  auto line = [&](const std::string& k, const std::string& v) {
    out += k + "\t" + escape(v) + "\n";
  };
  line("meta_version", std::to_string(kCheckpointMetaVersion));
  line("model", m.model);
  line("backbone", m.backbone);
  line("profile", m.profile);
  line("git_commit", m.git_commit);
  line("created_utc", m.created_utc);
  line("command", m.command);
  line("input_width", std::to_string(m.input_width));
  line("input_height", std::to_string(m.input_height));
  line("classes", std::to_string(m.classes));
  std::string labels;
  for (size_t i = 0; i < m.label_positions.size(); ++i) {
    if (i > 0) labels += ',';
    labels += fmt::format("{:.17g}", m.label_positions[i]);
  }
  line("label_positions", labels);
  line("input_offset", fmt::format("{:.17g}", m.input_offset));
  line("input_scale", fmt::format("{:.17g}", m.input_scale));
  line("trained_samples", std::to_string(m.trained_samples));
  line("updates", std::to_string(m.updates));
  for (const auto& [k, v] : m.extra) line("extra." + k, v);
  return out;
}

CheckpointMeta decode_meta(const std::string& text, const std::string& path) {
  CheckpointMeta m;
  std::istringstream in(text);
  std::string row;
  int line_no = 0;
  bool versioned = false;
  while (std::getline(in, row)) {
    ++line_no;
    if (row.empty()) continue;
    const size_t tab = row.find('\t');
    if (tab == std::string::npos) bad(path, fmt::format("line {} has no key: '{}'", line_no, row));
    const std::string key = row.substr(0, tab);
    const std::string value = unescape(row.substr(tab + 1));
    if (key == "meta_version") {
      if (to_int(value, key, path) != kCheckpointMetaVersion) {
        bad(path, fmt::format("metadata version {} (this build reads {})", value,
                              kCheckpointMetaVersion));
      }
      versioned = true;
    } else if (key == "model")
      m.model = value;
    else if (key == "backbone")
      m.backbone = value;
    else if (key == "profile")
      m.profile = value;
    else if (key == "git_commit")
      m.git_commit = value;
    else if (key == "created_utc")
      m.created_utc = value;
    else if (key == "command")
      m.command = value;
    else if (key == "input_width")
      m.input_width = static_cast<int>(to_int(value, key, path));
    else if (key == "input_height")
      m.input_height = static_cast<int>(to_int(value, key, path));
    else if (key == "classes")
      m.classes = static_cast<int>(to_int(value, key, path));
    else if (key == "label_positions") {
      std::stringstream ss(value);
      std::string item;
      while (std::getline(ss, item, ',')) m.label_positions.push_back(to_double(item, key, path));
    } else if (key == "input_offset")
      m.input_offset = to_double(value, key, path);
    else if (key == "input_scale")
      m.input_scale = to_double(value, key, path);
    else if (key == "trained_samples")
      m.trained_samples = static_cast<uint64_t>(to_int(value, key, path));
    else if (key == "updates")
      m.updates = static_cast<uint64_t>(to_int(value, key, path));
    else if (key.rfind("extra.", 0) == 0)
      m.extra[key.substr(6)] = value;
    else
      bad(path, fmt::format("unknown key '{}' on line {}", key, line_no));
  }
  if (!versioned) bad(path, "no meta_version line: not a quadnav checkpoint");
  return m;
}

void require_meta(const CheckpointMeta& meta, const std::string& path, const std::string& model,
                  int width, int height) {
  if (meta.model != model) {
    throw CheckpointError(
        fmt::format("{}: a '{}' checkpoint, but a '{}' one is needed", path, meta.model, model));
  }
  if ((width > 0 && meta.input_width != width) || (height > 0 && meta.input_height != height)) {
    throw CheckpointError(fmt::format("{}: the net takes {}x{} input, but the frames are {}x{}",
                                      path, meta.input_width, meta.input_height, width, height));
  }
  const size_t per_class = model == "nav" ? 2 : 6;
  if (meta.classes < 2 || meta.label_positions.size() != per_class * meta.classes) {
    throw CheckpointError(fmt::format("{}: {} classes but {} label values (want {} per class)",
                                      path, meta.classes, meta.label_positions.size(), per_class));
  }
}

std::string build_git_commit() { return quadnav_git_commit(); }

std::string utc_now() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace quadnav::perception

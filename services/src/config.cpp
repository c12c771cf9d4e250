#include "quadnav/services/config.hpp"

#include <cmath>
#include <cstdint>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <type_traits>

#include <fmt/format.h>

namespace quadnav::services {
namespace {

// far above any config, scene or launch file quadnav writes (a scene is a few kB)
constexpr std::uintmax_t kMaxFileBytes = std::uintmax_t{16} << 20;

std::string join_path(const std::string& base, const std::string& key) {
  return base.empty() ? key : base + "." + key;
}

std::string kind_of(const YAML::Node& node) {
  switch (node.Type()) {
    case YAML::NodeType::Null:
      return "null";
    case YAML::NodeType::Scalar:
      return "'" + node.Scalar() + "'";
    case YAML::NodeType::Sequence:
      return "a list";
    case YAML::NodeType::Map:
      return "a mapping";
    default:
      return "nothing";
  }
}

// A mapping that names one key twice: yaml-cpp keeps both, a lookup finds the first, and
// the second (a value that was meant, or a block with a typo in it) would go unread.
void refuse_repeated_keys(const YAML::Node& node, const std::string& origin,
                          const std::string& path) {
  if (node.IsSequence()) {
    for (size_t i = 0; i < node.size(); ++i) {
      refuse_repeated_keys(node[i], origin, fmt::format("{}[{}]", path, i));
    }
    return;
  }
  if (!node.IsMap()) return;
  std::map<std::string, int> first_line;
  for (const auto& item : node) {
    if (!item.first.IsScalar()) continue;
    const std::string& key = item.first.Scalar();
    const int line = item.first.Mark().line + 1;
    if (const auto [at, fresh] = first_line.emplace(key, line); !fresh) {
      throw ConfigError(fmt::format("{}: key '{}' appears twice (lines {} and {}); give it once",
                                    origin, join_path(path, key), at->second, line));
    }
    refuse_repeated_keys(item.second, origin, join_path(path, key));
  }
}

template <class T>
const char* type_name() {
  if constexpr (std::is_same_v<T, bool>)
    return "true or false";
  else if constexpr (std::is_same_v<T, std::string>)
    return "a string";
  else if constexpr (std::is_floating_point_v<T>)
    return "a number";
  else if constexpr (std::is_unsigned_v<T>)
    return "a non-negative integer";
  else
    return "an integer";
}

}  // namespace

std::shared_ptr<Config::State> Config::make_state(std::string origin, std::string path,
                                                  YAML::Node node) {
  auto state = std::make_shared<State>();
  state->origin = std::move(origin);
  state->path = std::move(path);
  state->node = std::move(node);
  return state;
}

Config Config::load_file(const std::filesystem::path& path) {
  const std::string name = path.string();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw ConfigError(name + ": config file not found");
  if (std::filesystem::is_directory(path, ec))
    throw ConfigError(name + ": is a directory, not a config file");
  // a FIFO or a device would block the open or never end: only files are read
  if (!std::filesystem::is_regular_file(path, ec))
    throw ConfigError(name + ": not a regular file (a pipe or a device?), not a config file");
  if (const auto bytes = std::filesystem::file_size(path, ec); !ec && bytes > kMaxFileBytes) {
    throw ConfigError(
        fmt::format("{}: {} bytes; a config file has at most {}", name, bytes, kMaxFileBytes));
  }
  std::ifstream in(path);
  if (!in) throw ConfigError(name + ": cannot open the config file");
  std::stringstream text;
  text << in.rdbuf();
  Config c = from_string(text.str(), name);
  c.state_->base_dir = std::filesystem::absolute(path, ec).parent_path();
  return c;
}

Config Config::from_string(const std::string& yaml, const std::string& origin) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw ConfigError(fmt::format("{}: not valid YAML (line {}, column {}): {}", origin,
                                  e.mark.line + 1, e.mark.column + 1, e.msg));
  }
  if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  refuse_repeated_keys(root, origin, "");
  if (!root.IsMap()) {
    throw ConfigError(origin + ": the top level must be a mapping of keys to values, got " +
                      kind_of(root));
  }
  return Config(make_state(origin, "", root));
}

Config Config::empty(const std::string& origin) {
  return Config(make_state(origin, "", YAML::Node(YAML::NodeType::Map)));
}

const std::string& Config::origin() const { return state_->origin; }
const std::string& Config::path() const { return state_->path; }

std::string Config::where(const std::string& key) const {
  return fmt::format("{}: key '{}'", state_->origin, join_path(state_->path, key));
}

void Config::fail(const std::string& key, const std::string& what) const {
  // the key's own line: an empty value's mark is where the next token starts
  std::string line;
  if (state_->node.IsMap()) {
    for (const auto& item : state_->node) {
      if (item.first.IsScalar() && item.first.Scalar() == key && item.first.Mark().line >= 0) {
        line = fmt::format(" (line {})", item.first.Mark().line + 1);
        break;
      }
    }
  }
  throw ConfigError(where(key) + line + ": " + what);
}

bool Config::has(const std::string& key) const {
  const YAML::Node& map = state_->node;
  return map[key].IsDefined();  // given, if empty: reading it says so
}

YAML::Node Config::node_at(const std::string& key) const {
  state_->used.insert(key);
  const YAML::Node& map = state_->node;  // const: a lookup must not add the key
  return map[key];
}

template <class T>
T Config::convert(const std::string& key, const YAML::Node& node) const {
  if (!node.IsScalar())
    fail(key, fmt::format("expected {}, got {}", type_name<T>(), kind_of(node)));
  try {
    if constexpr (std::is_unsigned_v<T> && !std::is_same_v<T, bool>) {
      // yaml-cpp wraps negative numbers into unsigned ones; refuse them first
      if (!node.Scalar().empty() && node.Scalar()[0] == '-') throw YAML::BadConversion(node.Mark());
    }
    T value = node.as<T>();
    if constexpr (std::is_floating_point_v<T>) {
      if (!std::isfinite(value)) fail(key, "expected a finite number, got " + kind_of(node));
    }
    return value;
  } catch (const YAML::BadConversion&) {
    fail(key, fmt::format("expected {}, got {}", type_name<T>(), kind_of(node)));
  }
}

template <class T>
void Config::check_range(const std::string& key, T value, Range<T> range) const {
  if (value < range.lo || value > range.hi) {
    fail(key, fmt::format("{} is out of range [{}, {}]", value, range.lo, range.hi));
  }
}

template <class T>
std::optional<T> Config::find(const std::string& key) const {
  const YAML::Node node = node_at(key);
  if (!node.IsDefined()) return std::nullopt;
  // `key:` with nothing after it (or `~`) is more often a blank left in a template than a wish
  // for the default, which leaving the key out gives
  if (node.IsNull()) {
    fail(key, fmt::format("has no value: give {}, or leave the key out for its default",
                          type_name<T>()));
  }
  return convert<T>(key, node);
}

template <class T>
T Config::get(const std::string& key, T fallback) const {
  return find<T>(key).value_or(std::move(fallback));
}

template <class T>
T Config::get(const std::string& key, T fallback, Range<T> range) const {
  const T value = get<T>(key, fallback);
  check_range(key, value, range);
  return value;
}

template <class T>
T Config::require(const std::string& key) const {
  std::optional<T> value = find<T>(key);
  if (!value) fail(key, fmt::format("is required ({})", type_name<T>()));
  return *value;
}

template <class T>
T Config::require(const std::string& key, Range<T> range) const {
  const T value = require<T>(key);
  check_range(key, value, range);
  return value;
}

std::string Config::get_path(const std::string& key) const {
  const std::string value = get<std::string>(key, "");
  if (value.empty() || state_->base_dir.empty()) return value;
  const std::filesystem::path p(value);
  return p.is_absolute() ? value : (state_->base_dir / p).lexically_normal().string();
}

std::string Config::get_choice(const std::string& key, const std::string& fallback,
                               const std::vector<std::string>& choices) const {
  const std::string value = get<std::string>(key, fallback);
  for (const auto& c : choices) {
    if (c == value) return value;
  }
  fail(key, fmt::format("'{}' is not one of: {}", value, fmt::join(choices, ", ")));
}

Config Config::section(const std::string& key) const {
  const YAML::Node found = node_at(key);
  const bool absent = !found.IsDefined();
  if (!absent && found.IsNull()) fail(key, "has no value: give a mapping ({} for none)");
  if (!absent && !found.IsMap()) fail(key, "expected a mapping, got " + kind_of(found));
  auto child = make_state(state_->origin, join_path(state_->path, key),
                          absent ? YAML::Node(YAML::NodeType::Map) : found);
  child->base_dir = state_->base_dir;
  state_->children.push_back(child);
  return Config(child);
}

std::vector<Config> Config::sections(const std::string& key) const {
  const YAML::Node node = node_at(key);
  std::vector<Config> out;
  if (!node.IsDefined()) return out;
  if (node.IsNull()) fail(key, "has no value: give a list of mappings ([] for none)");
  if (!node.IsSequence()) fail(key, "expected a list of mappings, got " + kind_of(node));
  for (size_t i = 0; i < node.size(); ++i) {
    const std::string path = fmt::format("{}[{}]", join_path(state_->path, key), i);
    if (!node[i].IsMap()) {
      throw ConfigError(fmt::format("{}: key '{}': expected a mapping, got {}", state_->origin,
                                    path, kind_of(node[i])));
    }
    auto child = make_state(state_->origin, path, node[i]);
    child->base_dir = state_->base_dir;
    state_->children.push_back(child);
    out.push_back(Config(child));
  }
  return out;
}

std::vector<std::string> Config::strings(const std::string& key) const {
  const YAML::Node node = node_at(key);
  std::vector<std::string> out;
  if (!node.IsDefined()) return out;
  if (node.IsNull()) fail(key, "has no value: give a list ([] for none)");
  if (!node.IsSequence()) fail(key, "expected a list, got " + kind_of(node));
  for (size_t i = 0; i < node.size(); ++i) {
    if (!node[i].IsScalar()) {
      fail(key, fmt::format("item {} must be a scalar, got {}", i, kind_of(node[i])));
    }
    out.push_back(node[i].Scalar());
  }
  return out;
}

std::map<std::string, std::string> Config::string_map(const std::string& key) const {
  const YAML::Node node = node_at(key);
  std::map<std::string, std::string> out;
  if (!node.IsDefined()) return out;
  if (node.IsNull()) fail(key, "has no value: give a mapping ({} for none)");
  if (!node.IsMap()) fail(key, "expected a mapping, got " + kind_of(node));
  for (const auto& item : node) {
    if (!item.second.IsScalar()) {
      fail(key, fmt::format("value of '{}' must be a scalar, got {}", item.first.Scalar(),
                            kind_of(item.second)));
    }
    out[item.first.Scalar()] = item.second.Scalar();
  }
  return out;
}

void Config::finish() const {
  std::vector<std::string> unknown;
  for (const auto& item : state_->node) {
    const std::string key = item.first.Scalar();
    if (state_->used.count(key) == 0) unknown.push_back(key);
  }
  if (!unknown.empty()) {
    std::vector<std::string> known(state_->used.begin(), state_->used.end());
    fail(unknown.front(),
         fmt::format("unknown key{} ({}); known keys here: {}", unknown.size() > 1 ? "s" : "",
                     fmt::join(unknown, ", "),
                     known.empty() ? "none" : fmt::format("{}", fmt::join(known, ", "))));
  }
  for (const auto& child : state_->children) Config(child).finish();
}

#define QUADNAV_CONFIG_DEFINE(T)                           \
  template T Config::get<T>(const std::string&, T) const;  \
  template T Config::require<T>(const std::string&) const; \
  template std::optional<T> Config::find<T>(const std::string&) const;
QUADNAV_CONFIG_TYPES(QUADNAV_CONFIG_DEFINE)
#undef QUADNAV_CONFIG_DEFINE
#define QUADNAV_CONFIG_DEFINE_RANGE(T)                              \
  template T Config::get<T>(const std::string&, T, Range<T>) const; \
  template T Config::require<T>(const std::string&, Range<T>) const;
QUADNAV_CONFIG_DEFINE_RANGE(int)
QUADNAV_CONFIG_DEFINE_RANGE(int64_t)
QUADNAV_CONFIG_DEFINE_RANGE(uint32_t)
QUADNAV_CONFIG_DEFINE_RANGE(uint64_t)
QUADNAV_CONFIG_DEFINE_RANGE(double)
#undef QUADNAV_CONFIG_DEFINE_RANGE

}  // namespace quadnav::services

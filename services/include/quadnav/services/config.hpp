#pragma once
// Typed configuration from YAML, validated at load time.
//
// A service reads every key it knows through get()/require(), then calls finish(): any key left
// unread is an error, as is a wrong type or an out-of-range value. Every message names the file
// and the full key path, so "parameter X wasn't found" at run time cannot happen.

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace quadnav::services {

/// A configuration problem; what() names the file and the key.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// An inclusive range a numeric value must lie in.
template <class T>
struct Range {
  T lo;
  T hi;
};

/// One YAML mapping with the keys read from it tracked. Cheap to copy: copies share state.
class Config final {
 public:
  /// Loads a YAML file whose top level is a mapping. Throws ConfigError when the file is
  /// missing, not a regular file, over 16 MiB, unreadable or not valid YAML, or names a key
  /// twice in one mapping (from_string too).
  static Config load_file(const std::filesystem::path& path);
  /// Parses YAML text; `origin` stands for the file name in messages.
  static Config from_string(const std::string& yaml, const std::string& origin);
  /// An empty mapping: every get() returns its default.
  static Config empty(const std::string& origin);

  bool has(const std::string& key) const;

  /// The value at `key`, or `fallback` when the key is absent.
  template <class T>
  T get(const std::string& key, T fallback) const;
  /// As get(), and the value must lie in `range`.
  template <class T>
  T get(const std::string& key, T fallback, Range<T> range) const;
  /// The value at `key`; absent is an error.
  template <class T>
  T require(const std::string& key) const;
  /// As require(), and the value must lie in `range`.
  template <class T>
  T require(const std::string& key, Range<T> range) const;
  /// The value at `key` if present.
  template <class T>
  std::optional<T> find(const std::string& key) const;
  /// A file path at `key` ("" when absent). A relative one is taken from the folder of the
  /// config file it was written in (as launch files take theirs), not from the process's
  /// working directory, which a systemd unit or a container sets elsewhere; from text, as is.
  std::string get_path(const std::string& key) const;
  /// A string that must be one of `choices`.
  std::string get_choice(const std::string& key, const std::string& fallback,
                         const std::vector<std::string>& choices) const;

  /// The nested mapping at `key` (an empty one when absent).
  Config section(const std::string& key) const;
  /// The list of mappings at `key` (empty when absent).
  std::vector<Config> sections(const std::string& key) const;
  /// A list of scalars at `key` (empty when absent).
  std::vector<std::string> strings(const std::string& key) const;
  /// A mapping of scalar to scalar at `key` (empty when absent).
  std::map<std::string, std::string> string_map(const std::string& key) const;

  /// Throws ConfigError naming every key in this mapping (and in the sections taken from it)
  /// that nothing read.
  void finish() const;

  /// "FILE: key 'a.b'" for messages about `key`.
  std::string where(const std::string& key) const;
  const std::string& origin() const;
  const std::string& path() const;

 private:
  struct State;
  explicit Config(std::shared_ptr<State> state) : state_(std::move(state)) {}
  static std::shared_ptr<State> make_state(std::string origin, std::string path, YAML::Node node);
  YAML::Node node_at(const std::string& key) const;
  [[noreturn]] void fail(const std::string& key, const std::string& what) const;
  template <class T>
  T convert(const std::string& key, const YAML::Node& node) const;
  template <class T>
  void check_range(const std::string& key, T value, Range<T> range) const;

  std::shared_ptr<State> state_;
};

struct Config::State {
  std::string origin;              // file name or "<text>"
  std::string path;                // key path of this mapping, "" at the top
  std::filesystem::path base_dir;  // the config file's folder; empty for text
  YAML::Node node;
  mutable std::set<std::string> used;
  mutable std::vector<std::shared_ptr<State>> children;
};

// explicit instantiations live in config.cpp
#define QUADNAV_CONFIG_TYPES(X) \
  X(bool) X(int) X(int64_t) X(uint32_t) X(uint64_t) X(double) X(std::string)
#define QUADNAV_CONFIG_DECLARE(T)                                 \
  extern template T Config::get<T>(const std::string&, T) const;  \
  extern template T Config::require<T>(const std::string&) const; \
  extern template std::optional<T> Config::find<T>(const std::string&) const;
QUADNAV_CONFIG_TYPES(QUADNAV_CONFIG_DECLARE)
#undef QUADNAV_CONFIG_DECLARE
#define QUADNAV_CONFIG_DECLARE_RANGE(T)                                    \
  extern template T Config::get<T>(const std::string&, T, Range<T>) const; \
  extern template T Config::require<T>(const std::string&, Range<T>) const;
QUADNAV_CONFIG_DECLARE_RANGE(int)
QUADNAV_CONFIG_DECLARE_RANGE(int64_t)
QUADNAV_CONFIG_DECLARE_RANGE(uint32_t)
QUADNAV_CONFIG_DECLARE_RANGE(uint64_t)
QUADNAV_CONFIG_DECLARE_RANGE(double)
#undef QUADNAV_CONFIG_DECLARE_RANGE

}  // namespace quadnav::services

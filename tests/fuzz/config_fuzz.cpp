// Fuzz target: services::Config from YAML text, and every typed getter on every key it holds.
//
// A service config is outside input: whatever the text, loading it and reading any key as any
// type either works or throws ConfigError naming the key; nothing else may happen.

#include <yaml-cpp/yaml.h>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <iterator>
#include <string>
#include <vector>

#include "quadnav/services/config.hpp"

namespace {

using quadnav::services::Config;
using quadnav::services::ConfigError;
using quadnav::services::Range;

// bounds the work per input: aliases can make a small text a wide, deep tree
constexpr int kMaxDepth = 4;
constexpr int kMaxKeys = 256;

// ranges as the services use them
constexpr Range<int> kPeriodMs{20, 10000};
constexpr Range<int> kPercent{0, 100};
constexpr Range<int64_t> kSmall{-5, 5};
constexpr Range<uint32_t> kDomain{0u, 232u};
constexpr Range<uint64_t> kCount{1u, 1u << 20};
constexpr Range<double> kUnit{-1.0, 1.0};
constexpr Range<double> kAlbedo{0.0, 1.0};

// runs one getter; a ConfigError is the answer to a bad type, range or shape
template <class F>
void attempt(F&& f) {
  try {
    f();
  } catch (const ConfigError&) {
  }
}

// every getter with every type on `key`, then the same on the mappings below it
void exercise(const Config& c, const std::string& key, const YAML::Node& node, int depth,
              int& budget);

void exercise_mapping(const Config& c, const YAML::Node& map, int depth, int& budget) {
  if (depth > kMaxDepth || !map.IsMap()) return;
  for (const auto& item : map) {
    if (--budget < 0) return;
    // a non-scalar key reads as "", as Config::finish() sees it
    const std::string key = item.first.IsScalar() ? item.first.Scalar() : std::string();
    exercise(c, key, item.second, depth, budget);
  }
  // keys the document does not have, as a service asks for them
  exercise(c, "health_period_ms", YAML::Node(), depth, budget);
  exercise(c, "clock", YAML::Node(), depth, budget);
}

void exercise(const Config& c, const std::string& key, const YAML::Node& node, int depth,
              int& budget) {
  (void)c.has(key);
  (void)c.where(key);
  // every getter on every key would throw hundreds of exceptions per input and crawl; the key
  // picks the rarer ones, so mutating it reaches them all
  const size_t pick = std::hash<std::string>{}(key);
  const bool scalar_or_absent = node.IsScalar() || !node.IsDefined() || node.IsNull();
  if (scalar_or_absent) {
    attempt([&] { c.get<bool>(key, false); });
    attempt([&] { c.get<int>(key, 0); });
    attempt([&] { c.get<int64_t>(key, 0); });
    attempt([&] { c.get<uint32_t>(key, 0u); });
    attempt([&] { c.get<uint64_t>(key, 0u); });
    attempt([&] { c.get<double>(key, 0.0); });
    attempt([&] { c.get<std::string>(key, ""); });
    attempt([&] { c.get_choice(key, "wall", {"sim", "wall"}); });
  }
  const std::function<void()> required[] = {
      [&] { c.require<bool>(key); },
      [&] { c.require<int>(key, kPercent); },
      [&] { c.require<int64_t>(key); },
      [&] { c.require<uint32_t>(key); },
      [&] { c.require<uint64_t>(key, kCount); },
      [&] { c.require<double>(key, kUnit); },
      [&] { c.require<std::string>(key); },
      [&] { c.find<double>(key); },
  };
  const std::function<void()> ranged[] = {
      [&] { c.get<int>(key, 200, kPeriodMs); },   [&] { c.get<int64_t>(key, 0, kSmall); },
      [&] { c.get<uint32_t>(key, 1u, kDomain); }, [&] { c.get<uint64_t>(key, 1u, kCount); },
      [&] { c.get<double>(key, 0.5, kAlbedo); },
  };
  attempt(required[pick % std::size(required)]);
  attempt(ranged[pick / 8 % std::size(ranged)]);
  if (node.IsMap()) {
    attempt([&] { exercise_mapping(c.section(key), node, depth + 1, budget); });
    attempt([&] { c.string_map(key); });
  } else if (node.IsSequence()) {
    attempt([&] {
      const std::vector<Config> children = c.sections(key);
      for (size_t i = 0; i < children.size() && i < node.size(); ++i) {
        exercise_mapping(children[i], node[i], depth + 1, budget);
      }
    });
    attempt([&] { c.strings(key); });
  } else {
    // the structure getters on a scalar or an absent key
    const std::function<void()> structure[] = {
        [&] { c.section(key); },
        [&] { c.sections(key); },
        [&] { c.strings(key); },
        [&] { c.string_map(key); },
    };
    attempt(structure[pick / 40 % std::size(structure)]);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  Config config = Config::empty("<unused>");
  try {
    config = Config::from_string(text, "fuzz.yaml");
  } catch (const ConfigError&) {
    return 0;
  }
  // the same text as yaml-cpp parses it, for the keys to ask for; from_string succeeded
  const YAML::Node root = YAML::Load(text);
  int budget = kMaxKeys;
  exercise_mapping(config, root, 0, budget);
  attempt([&] { config.finish(); });
  return 0;
}

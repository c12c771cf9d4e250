// Typed config: defaults, types, ranges, unknown keys, nested sections, file errors.

#include "quadnav/services/config.hpp"

#include <sys/stat.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>

#include "test_support.hpp"

namespace quadnav::services {
namespace {

using ::testing::HasSubstr;

template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(Config, ReadsTypedValuesAndDefaults) {
  const Config c = Config::from_string(
      "rate_hz: 13\nname: front\nenabled: true\ngain: 0.5\nbig: 5000000000\n", "a.yaml");
  EXPECT_EQ(c.get<int>("rate_hz", 1), 13);
  EXPECT_EQ(c.get<std::string>("name", "x"), "front");
  EXPECT_TRUE(c.get<bool>("enabled", false));
  EXPECT_DOUBLE_EQ(c.get<double>("gain", 0.0), 0.5);
  EXPECT_EQ(c.get<uint64_t>("big", 0), 5000000000ULL);
  EXPECT_EQ(c.get<int>("absent", 7), 7);
  EXPECT_NO_THROW(c.finish());
}

TEST(Config, WrongTypeNamesFileKeyAndLine) {
  const Config c = Config::from_string("a: 1\nrate_hz: fast\n", "svc.yaml");
  const std::string msg = error_of([&] { c.get<int>("rate_hz", 13); });
  EXPECT_THAT(msg, HasSubstr("svc.yaml"));
  EXPECT_THAT(msg, HasSubstr("'rate_hz'"));
  EXPECT_THAT(msg, HasSubstr("line 2"));
  EXPECT_THAT(msg, HasSubstr("expected an integer"));
}

TEST(Config, RejectsFractionsForIntegersAndNegativesForUnsigned) {
  const Config c = Config::from_string("n: 1.5\nu: -3\n", "f.yaml");
  EXPECT_THAT(error_of([&] { c.get<int>("n", 0); }), HasSubstr("expected an integer"));
  EXPECT_THAT(error_of([&] { c.get<uint32_t>("u", 0); }), HasSubstr("non-negative"));
}

TEST(Config, RejectsNonFiniteNumbers) {
  const Config c = Config::from_string("x: .nan\ny: .inf\n", "f.yaml");
  EXPECT_THAT(error_of([&] { c.get<double>("x", 0); }), HasSubstr("finite"));
  EXPECT_THAT(error_of([&] { c.get<double>("y", 0); }), HasSubstr("finite"));
}

TEST(Config, AKeyWithNoValueIsRefusedNotReadAsItsDefault) {
  const Config c = Config::from_string("nav_model:\nrate_hz: ~\n", "p.yaml");
  EXPECT_TRUE(c.has("nav_model"));
  const std::string msg = error_of([&] { c.get<std::string>("nav_model", "shipped.pt"); });
  EXPECT_THAT(msg, HasSubstr("p.yaml: key 'nav_model' (line 1): has no value"));
  EXPECT_THAT(error_of([&] {
                c.get<int>("rate_hz", 13, Range<int>{1, 100});
              }),
              HasSubstr("'rate_hz' (line 2): has no value: give an integer"));
  EXPECT_THAT(error_of([&] { c.get_choice("rate_hz", "a", {"a", "b"}); }), HasSubstr("no value"));
  EXPECT_THAT(error_of([&] { c.require<double>("rate_hz"); }), HasSubstr("no value"));
  // lists and mappings too: `movers:` cut short after its key is not "no movers"
  const Config lists = Config::from_string("movers:\nnames: ~\nenv:\ngait:\n", "s.yaml");
  EXPECT_THAT(error_of([&] { lists.sections("movers"); }),
              HasSubstr("'movers' (line 1): has no value: give a list of mappings ([] for none)"));
  EXPECT_THAT(error_of([&] { lists.strings("names"); }), HasSubstr("'names' (line 2): has no"));
  EXPECT_THAT(error_of([&] { lists.string_map("env"); }), HasSubstr("'env' (line 3): has no"));
  EXPECT_THAT(error_of([&] { lists.section("gait"); }), HasSubstr("'gait' (line 4): has no"));
  EXPECT_TRUE(Config::from_string("movers: []\n", "s.yaml").sections("movers").empty());
}

TEST(Config, RangeIsChecked) {
  const Config c = Config::from_string("swing_height_m: 0.5\n", "ctl.yaml");
  const std::string msg = error_of([&] {
    c.get<double>("swing_height_m", 0.06, Range<double>{0.0, 0.2});
  });
  EXPECT_THAT(msg, HasSubstr("ctl.yaml: key 'swing_height_m'"));
  EXPECT_THAT(msg, HasSubstr("out of range [0, 0.2]"));
  // the default is checked too, so a bad default cannot hide
  EXPECT_NO_THROW(c.get<double>("other_m", 0.1, Range<double>{0.0, 0.2}));
}

TEST(Config, UnknownKeysAreErrorsAtEveryLevel) {
  const Config top = Config::from_string("known: 1\ntypo_key: 2\n", "t.yaml");
  top.get<int>("known", 0);
  EXPECT_THAT(error_of([&] { top.finish(); }), HasSubstr("unknown key (typo_key)"));

  const Config nested = Config::from_string("gait:\n  period_s: 0.26\n  duty: 0.5\n", "n.yaml");
  nested.section("gait").get<double>("period_s", 0.3);
  const std::string msg = error_of([&] { nested.finish(); });
  EXPECT_THAT(msg, HasSubstr("n.yaml: key 'gait.duty'"));
  EXPECT_THAT(msg, HasSubstr("known keys here: period_s"));
}

TEST(Config, RequiredKeyMissing) {
  const Config c = Config::from_string("{}", "r.yaml");
  EXPECT_THAT(error_of([&] { c.require<std::string>("name"); }),
              HasSubstr("r.yaml: key 'name': is required"));
}

TEST(Config, ChoicesAndLists) {
  const Config c = Config::from_string(
      "mode: trot\nargs: [--a, b]\nenv: {A: '1'}\nitems:\n  - {x: 1}\n  - {x: 2}\n", "l.yaml");
  EXPECT_EQ(c.get_choice("mode", "stand", {"stand", "trot"}), "trot");
  EXPECT_EQ(c.strings("args"), (std::vector<std::string>{"--a", "b"}));
  EXPECT_EQ(c.string_map("env").at("A"), "1");
  const auto items = c.sections("items");
  ASSERT_EQ(items.size(), 2u);
  EXPECT_EQ(items[0].get<int>("x", 0), 1);
  EXPECT_EQ(items[1].get<int>("x", 0), 2);
  EXPECT_NO_THROW(c.finish());
  const Config bad = Config::from_string("mode: gallop\n", "l.yaml");
  EXPECT_THAT(error_of([&] {
                bad.get_choice("mode", "stand", {"stand", "trot"});
              }),
              HasSubstr("'gallop' is not one of: stand, trot"));
}

TEST(Config, UnknownKeyInsideAListItemNamesItsIndex) {
  const Config c = Config::from_string("items:\n  - {x: 1}\n  - {x: 2, y: 3}\n", "l.yaml");
  for (const auto& item : c.sections("items")) item.get<int>("x", 0);
  EXPECT_THAT(error_of([&] { c.finish(); }), HasSubstr("key 'items[1].y'"));
}

TEST(Config, FileErrors) {
  EXPECT_THAT(error_of([] { Config::load_file("/nonexistent/q.yaml"); }),
              HasSubstr("/nonexistent/q.yaml: config file not found"));
  testing::TempDir dir;
  const auto bad = dir.path() / "bad.yaml";
  std::ofstream(bad) << "a: [1, 2\n";
  EXPECT_THAT(error_of([&] { Config::load_file(bad); }), HasSubstr("not valid YAML"));
  const auto list = dir.path() / "list.yaml";
  std::ofstream(list) << "- 1\n- 2\n";
  EXPECT_THAT(error_of([&] { Config::load_file(list); }), HasSubstr("top level must be a mapping"));
}

// a relative path is the config file's neighbour wherever the process runs
TEST(Config, RelativePathsAreTakenFromTheConfigFilesFolder) {
  testing::TempDir dir;
  std::filesystem::create_directories(dir.path() / "etc");
  const auto file = dir.path() / "etc" / "p.yaml";
  std::ofstream(file) << "nav_model: models/nav.pt\nurdf: /abs/robot.urdf\ninner:\n  scene: "
                         "../s.yaml\n";
  const Config c = Config::load_file(file);
  EXPECT_EQ(c.get_path("nav_model"), (dir.path() / "etc" / "models" / "nav.pt").string());
  EXPECT_EQ(c.get_path("urdf"), "/abs/robot.urdf");
  EXPECT_EQ(c.section("inner").get_path("scene"), (dir.path() / "s.yaml").string());
  EXPECT_EQ(c.get_path("absent"), "");
  // text has no folder: as written
  EXPECT_EQ(Config::from_string("m: a/b.pt\n", "<text>").get_path("m"), "a/b.pt");
}

// a pipe would block the open and a device never end; neither is read
TEST(Config, OnlyRegularFilesAreRead) {
  testing::TempDir dir;
  const auto fifo = dir.path() / "fifo.yaml";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_THAT(error_of([&] { Config::load_file(fifo); }), HasSubstr("not a regular file"));
  EXPECT_THAT(error_of([] { Config::load_file("/dev/zero"); }), HasSubstr("not a regular file"));
}

// yaml-cpp keeps both entries of a repeated key and a lookup finds the first, so the second
// (or a block with a typo in it) would go unread: refused wherever it is, naming both lines
TEST(Config, AKeyGivenTwiceIsRefusedNamingBothLines) {
  EXPECT_THAT(error_of([] { Config::from_string("a: 1\nb: 2\na: 3\n", "top.yaml"); }),
              HasSubstr("top.yaml: key 'a' appears twice (lines 1 and 3)"));
  EXPECT_THAT(
      error_of([] { Config::from_string("cam: {width: 64}\ncam: {widht: 64}\n", "block.yaml"); }),
      HasSubstr("key 'cam' appears twice"));
  EXPECT_THAT(
      error_of([] { Config::from_string("items:\n  - {x: 1}\n  - {x: 2, x: 3}\n", "list.yaml"); }),
      HasSubstr("key 'items[1].x' appears twice (lines 3 and 3)"));
  EXPECT_THAT(error_of([] { Config::from_string("outer:\n  x: 1\n  x: 2\n", "nested.yaml"); }),
              HasSubstr("key 'outer.x' appears twice (lines 2 and 3)"));
  EXPECT_EQ(error_of([] { Config::from_string("a: {x: 1}\nb: {x: 1}\n", "ok.yaml"); }), "");
}

TEST(Config, AbsentSectionReadsDefaults) {
  const Config c = Config::from_string("other: 1\n", "s.yaml");
  c.get<int>("other", 0);
  const Config gait = c.section("gait");
  EXPECT_DOUBLE_EQ(gait.section("inner").get<double>("period_s", 0.26), 0.26);
  EXPECT_NO_THROW(c.finish());
}

TEST(Config, WrongShapeForSection) {
  const Config c = Config::from_string("gait: 3\n", "s.yaml");
  EXPECT_THAT(error_of([&] { c.section("gait"); }), HasSubstr("expected a mapping"));
}

}  // namespace
}  // namespace quadnav::services

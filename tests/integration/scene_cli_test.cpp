// `quadnav scenes generate`, `scenes split` and `frames` as a user runs them.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "test_support.hpp"

namespace quadnav {
namespace {

using ::testing::HasSubstr;

std::string slurp(const std::filesystem::path& p) { return testing::read_text(p); }

TEST(SceneCli, GenerateIsDeterministicPerSeedAndFramesWritesPngs) {
  testing::TempDir dir;
  const auto a = dir.path() / "a.yaml";
  const auto b = dir.path() / "b.yaml";
  const auto c = dir.path() / "c.yaml";
  std::string out;
  ASSERT_EQ(testing::run_command(
                {QUADNAV_EXE, "scenes", "generate", "--seed", "77", "--out", a.string()}, &out),
            0)
      << out;
  EXPECT_THAT(out, HasSubstr("geodesic"));
  ASSERT_EQ(testing::run_command(
                {QUADNAV_EXE, "scenes", "generate", "--seed", "77", "--out", b.string()}, &out),
            0);
  ASSERT_EQ(testing::run_command({QUADNAV_EXE, "scenes", "generate", "--seed", "78", "--dynamic",
                                  "--out", c.string()},
                                 &out),
            0);
  EXPECT_EQ(slurp(a), slurp(b));
  EXPECT_NE(slurp(a), slurp(c));
  EXPECT_THAT(slurp(c), HasSubstr("movers"));
  // loose objects: the same scene, with a mass on each of the five small objects
  const auto loose = dir.path() / "loose.yaml";
  ASSERT_EQ(testing::run_command({QUADNAV_EXE, "scenes", "generate", "--seed", "77",
                                  "--loose-objects", "--out", loose.string()},
                                 &out),
            0)
      << out;
  const std::string loose_text = slurp(loose);
  size_t masses = 0;
  for (size_t at = loose_text.find("mass_kg:"); at != std::string::npos;
       at = loose_text.find("mass_kg:", at + 1)) {
    ++masses;
  }
  EXPECT_EQ(masses, 5u);
  std::istringstream lines(loose_text);
  std::string without_masses;
  for (std::string line; std::getline(lines, line);) {
    if (line.find("mass_kg:") == std::string::npos) without_masses += line + "\n";
  }
  EXPECT_EQ(without_masses, slurp(a)) << "nothing but the masses changes";

  const auto frames = dir.path() / "frames";
  ASSERT_EQ(testing::run_command({QUADNAV_EXE, "frames", "--scene", a.string(), "--out",
                                  frames.string(), "--frames", "3"},
                                 &out),
            0)
      << out;
  for (const char* f :
       {"front_000.png", "front_002.png", "foothold_000.png", "foothold_stand.png"}) {
    const auto path = frames / f;
    ASSERT_TRUE(std::filesystem::exists(path)) << f;
    EXPECT_EQ(slurp(path).substr(1, 3), "PNG") << f;
  }
}

// CLI11's range checks let nan and inf through (every comparison with NaN is false): every
// floating-point option of every command refuses them by name
TEST(SceneCli, ANonFiniteNumberIsRefusedByName) {
  testing::TempDir dir;
  std::string out;
  EXPECT_EQ(
      testing::run_command({QUADNAV_EXE, "scenes", "generate", "--seed", "1", "--dynamic",
                            "--mover-speed", "nan", "--out", (dir.path() / "s.yaml").string()},
                           &out),
      2);
  EXPECT_THAT(out, HasSubstr("--mover-speed: must be a finite number, got 'nan'"));
  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "train", "nav", "--profile", "test", "--minutes",
                                  "NaN", "--out", (dir.path() / "nav").string()},
                                 &out),
            2);
  EXPECT_THAT(out, HasSubstr("--minutes: must be a finite number of 0 or more, got 'NaN'"));
  // infinity is beyond every range's upper end already
  EXPECT_EQ(
      testing::run_command({QUADNAV_EXE, "scenes", "generate", "--seed", "1", "--dynamic",
                            "--mover-speed", "inf", "--out", (dir.path() / "s.yaml").string()},
                           &out),
      2);
  EXPECT_THAT(out, HasSubstr("--mover-speed"));
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "s.yaml"));
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "nav"));
}

TEST(SceneCli, BadInputIsAClearError) {
  testing::TempDir dir;
  std::string out;
  const auto bad = dir.path() / "bad.yaml";
  std::ofstream(bad) << "format: quadnav-scene-1\nseed: [1, 2]\n";
  EXPECT_NE(testing::run_command({QUADNAV_EXE, "frames", "--scene", bad.string(), "--out",
                                  (dir.path() / "f").string()},
                                 &out),
            0);
  EXPECT_THAT(out, HasSubstr(bad.string()));
  EXPECT_EQ(testing::run_command(
                {QUADNAV_EXE, "frames", "--scene", "/nonexistent/s.yaml", "--out", "x"}, &out),
            2);
  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "scenes", "generate", "--out", "x.yaml"}, &out), 2);
  EXPECT_THAT(out, HasSubstr("--seed"));
  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "scenes", "generate", "--seed", "1", "--move-target",
                                  "--out", (dir.path() / "m.yaml").string()},
                                 &out),
            2);
  EXPECT_THAT(out, HasSubstr("--move-target needs --dynamic"));
  // people's speed in a scene without people would be dropped without a word
  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "scenes", "generate", "--seed", "1", "--mover-speed",
                                  "0.5", "--out", (dir.path() / "m.yaml").string()},
                                 &out),
            2);
  EXPECT_THAT(out, HasSubstr("--mover-speed requires --dynamic"));
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "m.yaml"));

  // half a scene file (a copy cut short): the objects left parse, the movers' list is missing
  const auto whole = dir.path() / "whole.yaml";
  ASSERT_EQ(testing::run_command({QUADNAV_EXE, "scenes", "generate", "--seed", "7", "--dynamic",
                                  "--out", whole.string()},
                                 &out),
            0)
      << out;
  const std::string text = slurp(whole);
  const auto half = dir.path() / "half.yaml";
  std::ofstream(half) << text.substr(0, text.find("\nmovers:"));
  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "frames", "--scene", half.string(), "--out",
                                  (dir.path() / "f").string()},
                                 &out),
            2);
  EXPECT_THAT(out, HasSubstr("key 'movers': is required"));
  EXPECT_THAT(out, HasSubstr("cut short"));
  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "scenes", "split"}, &out), 0);
  EXPECT_THAT(out, HasSubstr("scenes unless --seeds or --scenes): 2000 2001"));
  EXPECT_THAT(out, HasSubstr("train nav: indoor scenes 100000-1099999, never 900000-999999"));
  EXPECT_THAT(out, HasSubstr("train foothold: straight paths 300000-1299999"));
}

// a mistyped command, a negative seed, an output that cannot be written: exit 2, naming it
TEST(SceneCli, MistakesOnTheCommandLineAreNamed) {
  testing::TempDir dir;
  std::string out;
  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "benchmark", "--suite", "table2"}, &out), 2);
  EXPECT_THAT(out, HasSubstr("quadnav: unknown command 'benchmark'; the commands are: launch"));
  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "eval", "navv"}, &out), 2);
  EXPECT_THAT(out, HasSubstr("quadnav eval: unknown command 'navv'; the commands are: nav"));
  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "--bogus"}, &out), 2);
  EXPECT_THAT(out, HasSubstr("'--bogus' is not an option here; give a command first"));
  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "scenes", "generate", "--seed", "-1", "--out",
                                  (dir.path() / "s.yaml").string()},
                                 &out),
            2);
  EXPECT_THAT(out, HasSubstr("--seed: must be a whole number from 0 to 18446744073709551615, "
                             "got '-1'"));
  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "scenes", "generate", "--seed", "1", "--task",
                                  "4294967296", "--out", (dir.path() / "s.yaml").string()},
                                 &out),
            2);
  EXPECT_THAT(out, HasSubstr("--task: must be a whole number from 0 to 4294967295"));
  // leading zeros are decimal, not CLI11's octal
  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "scenes", "generate", "--seed", "010", "--out",
                                  (dir.path() / "ten.yaml").string()},
                                 &out),
            0)
      << out;
  EXPECT_THAT(out, HasSubstr("seed 10 task 0"));
  // a file where a folder must go
  std::ofstream(dir.path() / "file") << "x";
  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "scenes", "generate", "--seed", "1", "--out",
                                  (dir.path() / "file" / "s.yaml").string()},
                                 &out),
            2);
  EXPECT_THAT(out, HasSubstr("--out " + (dir.path() / "file" / "s.yaml").string() +
                             ": cannot create its folder"));
  EXPECT_EQ(
      testing::run_command(
          {QUADNAV_EXE, "eval", "nav", "--episodes", "1", "--csv", dir.path().string()}, &out),
      2);
  EXPECT_THAT(out, HasSubstr("--csv " + dir.path().string() + ": is a folder"));
  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "train", "nav", "--profile", "test", "--out",
                                  (dir.path() / "file").string()},
                                 &out),
            2);
  EXPECT_THAT(out, HasSubstr("quadnav train nav: --out " + (dir.path() / "file").string() +
                             ": is a file, not a folder"));
}

}  // namespace
}  // namespace quadnav

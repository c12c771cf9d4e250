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
  EXPECT_EQ(testing::run_command({QUADNAV_EXE, "scenes", "split"}, &out), 0);
  EXPECT_THAT(out, HasSubstr("test seeds: 2000"));
}

}  // namespace
}  // namespace quadnav

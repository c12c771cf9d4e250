// Plotting: nice ticks, the canvas primitives and font, and that each chart puts its data where
// its plot area says and writes a PNG that decodes to the same pixels.

#include "quadnav/orchestrator/plot.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <png.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <numbers>
#include <set>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include "quadnav/orchestrator/report.hpp"
#include "quadnav/sim/scene.hpp"

namespace quadnav::orchestrator::plot {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr Rgb kRed{220, 0, 0};
constexpr Rgb kBlue{0, 0, 220};

void expect_ticks(const Ticks& ticks, double step, const std::vector<double>& expected) {
  EXPECT_NEAR(ticks.step, step, 1e-12);
  ASSERT_EQ(ticks.values.size(), expected.size());
  for (size_t i = 0; i < expected.size(); ++i) EXPECT_NEAR(ticks.values[i], expected[i], 1e-12);
}

bool is_white(Rgb c) { return c == kWhite; }

// every pixel of `canvas` that is not white, as (x, y)
std::vector<Pixel> inked(const Canvas& canvas) {
  std::vector<Pixel> out;
  for (int y = 0; y < canvas.height(); ++y)
    for (int x = 0; x < canvas.width(); ++x)
      if (!is_white(canvas.pixel(x, y))) out.push_back({x, y});
  return out;
}

struct Decoded {
  int width = 0;
  int height = 0;
  bool colour = false;
  std::vector<uint8_t> rgb;
};

// reads a PNG back through libpng's simplified API, as RGB
Decoded read_png(const fs::path& path) {
  png_image image{};
  image.version = PNG_IMAGE_VERSION;
  if (png_image_begin_read_from_file(&image, path.c_str()) == 0)
    throw std::runtime_error(path.string() + ": " + image.message);
  Decoded out;
  out.width = static_cast<int>(image.width);
  out.height = static_cast<int>(image.height);
  out.colour = (image.format & PNG_FORMAT_FLAG_COLOR) != 0;
  image.format = PNG_FORMAT_RGB;
  out.rgb.resize(static_cast<size_t>(image.width) * image.height * 3);
  if (png_image_finish_read(&image, nullptr, out.rgb.data(), 0, nullptr) == 0)
    throw std::runtime_error(path.string() + ": " + image.message);
  return out;
}

// a fresh directory per test, removed afterwards
class PlotFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    dir_ = fs::temp_directory_path() /
           ("quadnav_plot_test_" + std::to_string(::getpid()) + "_" + name);
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path dir_;
};

// ---------------------------------------------------------------------------------------------

TEST(NiceTicks, CoverRangesAtOneTwoFiveSteps) {
  expect_ticks(nice_ticks(0.0, 1.0), 0.2, {0.0, 0.2, 0.4, 0.6, 0.8, 1.0});
  expect_ticks(nice_ticks(3.0, 97.0), 20.0, {0.0, 20.0, 40.0, 60.0, 80.0, 100.0});
  expect_ticks(nice_ticks(-0.37, 0.12), 0.1, {-0.4, -0.3, -0.2, -0.1, 0.0, 0.1, 0.2});
  expect_ticks(nice_ticks(0.0, 4.0, 2), 2.0, {0.0, 2.0, 4.0});
  expect_ticks(nice_ticks(1200.0, 1800.0), 200.0, {1200.0, 1400.0, 1600.0, 1800.0});
  const Ticks tiny = nice_ticks(2e-6, 9e-6);
  EXPECT_NEAR(tiny.step, 2e-6, 1e-18);
  EXPECT_LE(tiny.values.front(), 2e-6);
  EXPECT_GE(tiny.values.back(), 9e-6);
}

TEST(NiceTicks, WidenADegenerateRange) {
  for (double v : {0.0, 5.0, -3.0, 1e9}) {
    const Ticks t = nice_ticks(v, v);
    EXPECT_GT(t.step, 0.0) << v;
    EXPECT_LT(t.values.front(), v) << v;
    EXPECT_GT(t.values.back(), v) << v;
  }
}

TEST(NiceTicks, RejectBadRanges) {
  EXPECT_THROW(nice_ticks(1.0, 0.0), std::invalid_argument);
  EXPECT_THROW(nice_ticks(kNaN, 1.0), std::invalid_argument);
  EXPECT_THROW(nice_ticks(0.0, std::numeric_limits<double>::infinity()), std::invalid_argument);
  EXPECT_THROW(nice_ticks(0.0, 1.0, 0), std::invalid_argument);
}

TEST(FormatTick, UsesTheDecimalsOfTheStep) {
  EXPECT_EQ(format_tick(0.6000000000000001, 0.2), "0.6");
  EXPECT_EQ(format_tick(20.0, 20.0), "20");
  EXPECT_EQ(format_tick(-1.5, 0.5), "-1.5");
  EXPECT_EQ(format_tick(0.05, 0.05), "0.05");
  EXPECT_EQ(format_tick(-1e-17, 0.2), "0.0");
  EXPECT_EQ(format_tick(-0.0, 1.0), "0");
}

TEST(Palette, HasEightDistinctColoursAndWraps) {
  std::set<std::tuple<int, int, int>> seen;
  for (int i = 0; i < 8; ++i) {
    const Rgb c = palette(i);
    EXPECT_FALSE(is_white(c));
    seen.insert({c.r, c.g, c.b});
  }
  EXPECT_EQ(seen.size(), 8u);
  EXPECT_EQ(palette(8), palette(0));
  EXPECT_EQ(palette(-1), palette(7));
}

// ---------------------------------------------------------------------------------------------

TEST(Canvas, StartsWhiteAndRejectsBadSizes) {
  const Canvas canvas(4, 3);
  EXPECT_EQ(canvas.width(), 4);
  EXPECT_EQ(canvas.height(), 3);
  EXPECT_TRUE(inked(canvas).empty());
  EXPECT_THROW(canvas.pixel(4, 0), std::out_of_range);
  EXPECT_THROW(Canvas(0, 10), std::invalid_argument);
  EXPECT_THROW(Canvas(10, Canvas::kMaxSide + 1), std::invalid_argument);
}

TEST(Canvas, DrawsLinesWithBothEndsAndThickness) {
  Canvas canvas(20, 20);
  canvas.line({2, 3}, {15, 9}, kRed);
  EXPECT_EQ(canvas.pixel(2, 3), kRed);
  EXPECT_EQ(canvas.pixel(15, 9), kRed);
  // one pixel per column for a shallow line
  EXPECT_EQ(inked(canvas).size(), 14u);

  Canvas thick(20, 20);
  thick.line({5, 10}, {14, 10}, kBlue, 3);
  for (int y = 9; y <= 11; ++y) EXPECT_EQ(thick.pixel(10, y), kBlue) << y;
  EXPECT_TRUE(is_white(thick.pixel(10, 8)));
  EXPECT_TRUE(is_white(thick.pixel(10, 12)));
}

TEST(Canvas, ClipsDrawingToTheCanvasAndTheClipBox) {
  Canvas canvas(10, 10);
  canvas.line({-5, 5}, {20, 5}, kRed);
  EXPECT_EQ(inked(canvas).size(), 10u);
  canvas.set_clip({2, 2}, {4, 4});
  canvas.fill_rect({0, 0}, {9, 9}, kBlue);
  EXPECT_EQ(canvas.pixel(3, 3), kBlue);
  EXPECT_EQ(canvas.pixel(1, 1), kWhite);
  canvas.clear_clip();
  canvas.set_pixel(0, 0, kBlue);
  EXPECT_EQ(canvas.pixel(0, 0), kBlue);
}

TEST(Canvas, FillsRectanglesCirclesAndPolygons) {
  Canvas canvas(40, 40);
  canvas.fill_rect({12, 8}, {10, 5}, kRed);
  EXPECT_EQ(inked(canvas).size(), 3u * 4u);

  Canvas disc(40, 40);
  disc.fill_circle({20, 20}, 5, kBlue);
  EXPECT_EQ(disc.pixel(25, 20), kBlue);
  EXPECT_EQ(disc.pixel(20, 15), kBlue);
  EXPECT_TRUE(is_white(disc.pixel(24, 24)));
  EXPECT_TRUE(is_white(disc.pixel(26, 20)));

  Canvas ring(40, 40);
  ring.circle({20, 20}, 10, kBlue, 2);
  EXPECT_EQ(ring.pixel(30, 20), kBlue);
  EXPECT_EQ(ring.pixel(20, 10), kBlue);
  EXPECT_TRUE(is_white(ring.pixel(20, 20)));

  // a diamond: centres inside by the even-odd rule
  Canvas diamond(40, 40);
  diamond.fill_polygon({{20.0, 10.0}, {30.0, 20.0}, {20.0, 30.0}, {10.0, 20.0}}, kRed);
  EXPECT_EQ(diamond.pixel(20, 20), kRed);
  EXPECT_EQ(diamond.pixel(25, 20), kRed);
  EXPECT_TRUE(is_white(diamond.pixel(12, 12)));
  EXPECT_TRUE(is_white(diamond.pixel(27, 27)));
  // a polygon's area in pixels is about its true area (200 square pixels)
  EXPECT_NEAR(static_cast<double>(inked(diamond).size()), 200.0, 20.0);
}

TEST(Canvas, TextStaysInsideItsBox) {
  const std::string text = "Ab9.-_:/%()+=,<>gjy";
  for (int scale : {1, 3}) {
    Canvas canvas(400, 60);
    const Pixel at{7, 11};
    canvas.text(at, text, kBlack, scale);
    const Size size = Canvas::text_size(text, scale);
    EXPECT_EQ(size.height, Canvas::kGlyphHeight * scale);
    EXPECT_EQ(size.width, (static_cast<int>(text.size()) * 6 - 1) * scale);
    const std::vector<Pixel> ink = inked(canvas);
    ASSERT_FALSE(ink.empty());
    for (const Pixel& p : ink) {
      EXPECT_GE(p.x, at.x);
      EXPECT_LT(p.x, at.x + size.width);
      EXPECT_GE(p.y, at.y);
      EXPECT_LT(p.y, at.y + size.height);
      EXPECT_EQ(canvas.pixel(p.x, p.y), kBlack);
    }
  }
}

TEST(Canvas, UpwardTextStaysInsideItsTurnedBox) {
  const std::string text = "y [m]";
  Canvas canvas(50, 80);
  const Pixel at{5, 9};
  canvas.text_up(at, text, kBlack, 2);
  const Size size = Canvas::text_size(text, 2);
  const std::vector<Pixel> ink = inked(canvas);
  ASSERT_FALSE(ink.empty());
  for (const Pixel& p : ink) {
    EXPECT_GE(p.x, at.x);
    EXPECT_LT(p.x, at.x + size.height);
    EXPECT_GE(p.y, at.y);
    EXPECT_LT(p.y, at.y + size.width);
  }
  // reading upwards: the first glyph ('y') is at the bottom of the box
  bool bottom_inked = false;
  for (const Pixel& p : ink) bottom_inked |= p.y >= at.y + size.width - 12;
  EXPECT_TRUE(bottom_inked);
}

TEST(Canvas, EveryPrintableCharacterHasAGlyph) {
  for (char c = '!'; c <= '~'; ++c) {
    Canvas canvas(8, 9);
    canvas.text({1, 1}, std::string(1, c), kBlack);
    EXPECT_FALSE(inked(canvas).empty()) << c;
  }
  Canvas space(8, 9);
  space.text({1, 1}, " ", kBlack);
  EXPECT_TRUE(inked(space).empty());
  // digits are told apart
  std::set<std::vector<uint8_t>> digits;
  for (char c = '0'; c <= '9'; ++c) {
    Canvas canvas(8, 9);
    canvas.text({1, 1}, std::string(1, c), kBlack);
    digits.insert(canvas.rgb());
  }
  EXPECT_EQ(digits.size(), 10u);
}

TEST_F(PlotFiles, CanvasSavesAPngThatDecodesToItsPixels) {
  Canvas canvas(31, 17);
  canvas.fill_rect({3, 2}, {10, 12}, kRed);
  canvas.text({12, 4}, "Hi", kBlue);
  const fs::path path = dir_ / "canvas.png";
  canvas.save_png(path);
  const Decoded png = read_png(path);
  EXPECT_EQ(png.width, 31);
  EXPECT_EQ(png.height, 17);
  EXPECT_TRUE(png.colour);
  EXPECT_EQ(png.rgb, canvas.rgb());
}

// ---------------------------------------------------------------------------------------------

TEST_F(PlotFiles, LineChartPutsPointsWhereItsAreaMapsThem) {
  const Series series{"speed", {0.0, 1.0, 2.0, 3.0, 4.0}, {3.0, 40.0, 97.0, 55.0, 10.0}, kRed};
  const Chart chart = render_line_chart("Speed", "time [s]", "v [mm/s]", {series});
  EXPECT_EQ(chart.canvas.width(), 800);
  EXPECT_EQ(chart.canvas.height(), 500);
  EXPECT_DOUBLE_EQ(chart.area.y_min, 0.0);
  EXPECT_DOUBLE_EQ(chart.area.y_max, 100.0);
  EXPECT_DOUBLE_EQ(chart.area.x_min, 0.0);
  EXPECT_DOUBLE_EQ(chart.area.x_max, 4.0);
  for (size_t i = 0; i < series.x.size(); ++i) {
    const Pixel p = chart.area.to_pixel(series.x[i], series.y[i]);
    EXPECT_EQ(chart.canvas.pixel(p.x, p.y), kRed) << i;
  }
  // the middle of a segment is on the line too
  const Pixel mid = chart.area.to_pixel(2.5, 76.0);
  EXPECT_EQ(chart.canvas.pixel(mid.x, mid.y), kRed);
  // the title is drawn above the plot area
  bool title_inked = false;
  for (int y = 0; y < chart.area.top; ++y)
    for (int x = 0; x < chart.canvas.width(); ++x)
      title_inked |= chart.canvas.pixel(x, y) == kBlack;
  EXPECT_TRUE(title_inked);

  const fs::path path = dir_ / "line.png";
  line_chart(path.string(), "Speed", "time [s]", "v [mm/s]", {series});
  const Decoded png = read_png(path);
  EXPECT_EQ(png.width, 800);
  EXPECT_EQ(png.height, 500);
  EXPECT_EQ(png.rgb, chart.canvas.rgb());
}

TEST(LineChart, SkipsNaNsAndDrawsLonePointsAsDots) {
  const Series gappy{
      "gappy", {0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0}, {0.0, 1.0, kNaN, 3.0, 4.0, kNaN, 6.0}, kBlue};
  const Chart chart = render_line_chart("", "", "", {gappy});
  const auto at = [&](double x, double y) {
    const Pixel p = chart.area.to_pixel(x, y);
    return chart.canvas.pixel(p.x, p.y);
  };
  EXPECT_EQ(at(0.5, 0.5), kBlue);
  EXPECT_EQ(at(3.5, 3.5), kBlue);
  // nothing bridges the gaps
  EXPECT_NE(at(2.0, 2.0), kBlue);
  EXPECT_NE(at(5.0, 5.0), kBlue);
  // the lone last point is a dot, wider than a line
  const Pixel lone = chart.area.to_pixel(6.0, 6.0);
  EXPECT_EQ(chart.canvas.pixel(lone.x, lone.y), kBlue);
  EXPECT_EQ(chart.canvas.pixel(lone.x - 2, lone.y), kBlue);
}

TEST(LineChart, DrawsASinglePointAsADot) {
  const Chart chart = render_line_chart("one", "x", "y", {{"one", {2.0}, {7.0}, kRed}});
  EXPECT_LT(chart.area.x_min, 2.0);
  EXPECT_GT(chart.area.x_max, 2.0);
  const Pixel p = chart.area.to_pixel(2.0, 7.0);
  for (const auto& [dx, dy] : {std::pair{0, 0}, {2, 0}, {-2, 0}, {0, 2}, {0, -2}})
    EXPECT_EQ(chart.canvas.pixel(p.x + dx, p.y + dy), kRed) << dx << "," << dy;
}

TEST(LineChart, HandlesNoDataAndConstantData) {
  for (const std::vector<Series>& none :
       {std::vector<Series>{}, std::vector<Series>{{"empty", {}, {}, kRed}},
        std::vector<Series>{{"nan", {kNaN}, {1.0}, kRed}}}) {
    const Chart chart = render_line_chart("Nothing yet", "x", "y", none);
    EXPECT_DOUBLE_EQ(chart.area.x_min, 0.0);
    EXPECT_DOUBLE_EQ(chart.area.x_max, 1.0);
    EXPECT_DOUBLE_EQ(chart.area.y_min, 0.0);
    EXPECT_DOUBLE_EQ(chart.area.y_max, 1.0);
    EXPECT_FALSE(inked(chart.canvas).empty());
  }
  const Chart flat =
      render_line_chart("flat", "x", "y", {{"flat", {0.0, 1.0, 2.0}, {5.0, 5.0, 5.0}, kRed}});
  EXPECT_LT(flat.area.y_min, 5.0);
  EXPECT_GT(flat.area.y_max, 5.0);
  const Pixel p = flat.area.to_pixel(1.0, 5.0);
  EXPECT_EQ(flat.canvas.pixel(p.x, p.y), kRed);
}

TEST(LineChart, NamesASeriesWithMismatchedLengths) {
  try {
    render_line_chart("t", "x", "y",
                      {{"ok", {1.0}, {1.0}, kRed}, {"lopsided", {1.0, 2.0}, {1.0}, kBlue}});
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("lopsided"));
  }
}

TEST(LineChart, RejectsASizeTooSmallForItsAxes) {
  EXPECT_THROW(render_line_chart("t", "x", "y", {}, 60, 40), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------

TEST_F(PlotFiles, BarChartGroupsBarsWithWhiskers) {
  const std::vector<Bar> bars{
      {"office", "rl", 0.8, 0.7, 0.9, kRed},
      {"office", "classic", 0.6, 0.6, 0.6, kBlue},
      {"home", "rl", 0.5, 0.3, 0.7, kRed},
      {"home", "classic", 0.4, 0.35, 0.45, kBlue},
  };
  const Chart chart = render_bar_chart("Success rate", "success", bars);
  EXPECT_DOUBLE_EQ(chart.area.y_min, 0.0);
  EXPECT_DOUBLE_EQ(chart.area.x_min, 0.0);
  EXPECT_DOUBLE_EQ(chart.area.x_max, 2.0);
  // two bars a group: centres 0.2 either side of the group's middle, 0.36 wide
  const auto at = [&](double x, double y) {
    const Pixel p = chart.area.to_pixel(x, y);
    return chart.canvas.pixel(p.x, p.y);
  };
  EXPECT_EQ(at(0.3 - 0.1, 0.4), kRed);         // office rl, beside its whisker
  EXPECT_EQ(at(0.7 + 0.1, 0.3), kBlue);        // office classic
  EXPECT_EQ(at(1.3 - 0.1, 0.25), kRed);        // home rl
  EXPECT_EQ(at(1.7 + 0.1, 0.2), kBlue);        // home classic
  EXPECT_TRUE(is_white(at(0.3 - 0.1, 0.85)));  // above the office rl bar
  // the whisker of office rl reaches above its bar
  const Rgb whisker = at(0.3, 0.85);
  EXPECT_FALSE(is_white(whisker));
  EXPECT_NE(whisker, kRed);
  // no whisker where the interval is the value
  EXPECT_TRUE(is_white(at(0.7, 0.62)));

  const fs::path path = dir_ / "bars.png";
  bar_chart(path.string(), "Success rate", "success", bars);
  EXPECT_EQ(read_png(path).rgb, chart.canvas.rgb());
}

TEST(BarChart, ReachesBelowZeroForNegativeValues) {
  const Chart chart = render_bar_chart(
      "delta", "m", {{"a", "x", -2.0, -3.0, -1.0, kRed}, {"b", "x", 1.0, 0.5, 1.5, kRed}});
  EXPECT_LE(chart.area.y_min, -3.0);
  EXPECT_GE(chart.area.y_max, 1.5);
  const Pixel p = chart.area.to_pixel(0.3, -1.5);
  EXPECT_EQ(chart.canvas.pixel(p.x, p.y), kRed);
}

TEST(BarChart, DrawsEmptyAxesWithoutBars) {
  const Chart chart = render_bar_chart("none", "y", {});
  EXPECT_DOUBLE_EQ(chart.area.y_min, 0.0);
  EXPECT_DOUBLE_EQ(chart.area.y_max, 1.0);
}

// ---------------------------------------------------------------------------------------------

TEST_F(PlotFiles, TopViewDrawsTheSceneAtEqualScale) {
  constexpr int kPpm = 50;
  const std::vector<TopViewBox> obstacles{
      {1.0, 1.0, 2.0, 0.4, std::numbers::pi / 2, palette(7)},  // turned: long along y
  };
  const std::vector<Path2> paths{{"policy", {{-1.5, -1.5}, {0.0, -1.0}, {2.5, 2.0}}, kBlue}};
  const Chart chart = render_top_view("scene 7", -2.0, -2.0, 3.0, 3.0, obstacles, paths,
                                      std::pair{-1.5, -1.5}, std::pair{2.5, 2.5}, 0.3, kPpm);
  // both axes at the same pixels per metre
  EXPECT_EQ(chart.area.right - chart.area.left, 5 * kPpm);
  EXPECT_EQ(chart.area.bottom - chart.area.top, 5 * kPpm);
  const auto at = [&](double x, double y) {
    const Pixel p = chart.area.to_pixel(x, y);
    return chart.canvas.pixel(p.x, p.y);
  };
  EXPECT_EQ(at(1.0, 1.0), palette(7));
  EXPECT_EQ(at(1.0, 1.8), palette(7));
  EXPECT_TRUE(is_white(at(1.8, 1.0)));  // where it would be unturned
  EXPECT_EQ(at(-0.75, -1.25), kBlue);   // on the path
  EXPECT_EQ(at(-1.5, -1.5), kStartColor);
  EXPECT_EQ(at(2.5 + 0.3, 2.5), kGoalColor);
  EXPECT_TRUE(is_white(at(2.5 + 0.15, 2.5 + 0.15)));  // inside the goal circle

  const fs::path path = dir_ / "top.png";
  top_view(path.string(), "scene 7", -2.0, -2.0, 3.0, 3.0, obstacles, paths, std::pair{-1.5, -1.5},
           std::pair{2.5, 2.5}, 0.3, kPpm);
  const Decoded png = read_png(path);
  EXPECT_EQ(png.width, chart.canvas.width());
  EXPECT_EQ(png.rgb, chart.canvas.rgb());
}

TEST_F(PlotFiles, ASceneTopViewShowsItsPeopleAndTheLinesTheyWalk) {
  sim::Scene scene;
  scene.bounds_max_m = {4.0, 4.0};
  sim::MovingObstacle person;
  person.name = "person_0";
  person.waypoints_m = {{1.0, 1.0}, {3.0, 1.0}, {3.0, 3.0}};
  scene.movers.push_back(person);
  auto person_pixels = [&](const fs::path& file) {
    const Decoded png = read_png(file);
    int n = 0;
    for (size_t i = 0; i + 2 < png.rgb.size(); i += 3) {
      n += png.rgb[i] == kPersonColor.r && png.rgb[i + 1] == kPersonColor.g &&
                   png.rgb[i + 2] == kPersonColor.b
               ? 1
               : 0;
    }
    return n;
  };
  write_scene_top_view(dir_ / "people.png", "people", scene, {}, {0.5, 0.5}, {3.5, 3.5});
  // the 0.4 m person at its first waypoint and 4 m of walk line, at tens of pixels per metre
  EXPECT_GT(person_pixels(dir_ / "people.png"), 400);
  scene.movers.clear();
  write_scene_top_view(dir_ / "nobody.png", "nobody", scene, {}, {0.5, 0.5}, {3.5, 3.5});
  EXPECT_EQ(person_pixels(dir_ / "nobody.png"), 0);
}

TEST(TopView, AStraightPathsGoalIsAFinishLineAcrossIt) {
  // table4: start (0, 0), goal (5, 0), success past x = 5 within 0.975 m of the line
  const auto chart = [](GoalMark mark) {
    return render_top_view("", -1.0, -1.5, 7.0, 1.5, {}, {}, std::pair{0.0, 0.0},
                           std::pair{5.0, 0.0}, 0.975, 40, mark);
  };
  const Chart line = chart(GoalMark::kFinishLine);
  const Chart ring = chart(GoalMark::kCircle);
  const auto at = [](const Chart& c, double x, double y) {
    const Pixel p = c.area.to_pixel(x, y);
    return c.canvas.pixel(p.x, p.y);
  };
  // goal-coloured pixels in a window of the world
  const auto red = [](const Chart& c, double x0, double y0, double x1, double y1) {
    const Pixel a = c.area.to_pixel(x0, y1);
    const Pixel b = c.area.to_pixel(x1, y0);
    int n = 0;
    for (int y = a.y; y <= b.y; ++y) {
      for (int x = a.x; x <= b.x; ++x) n += c.canvas.pixel(x, y) == kGoalColor ? 1 : 0;
    }
    return n;
  };
  for (const double y : {-0.9, -0.5, 0.5, 0.9}) EXPECT_EQ(at(line, 5.0, y), kGoalColor) << y;
  EXPECT_EQ(red(line, 4.8, 1.0, 5.2, 1.5), 0) << "no further than the success radius";
  EXPECT_EQ(red(line, 5.3, 0.2, 6.2, 0.9), 0) << "no circle ahead";
  EXPECT_EQ(red(line, 3.8, 0.2, 4.7, 0.9), 0) << "nor behind";
  EXPECT_GT(red(ring, 5.3, 0.2, 6.2, 0.9), 10) << "where the circle runs";
  EXPECT_EQ(red(ring, 4.95, 0.2, 5.05, 0.9), 0) << "inside the circle";
}

TEST(TopView, ClipsObstaclesToTheWindow) {
  const Chart chart = render_top_view("", 0.0, 0.0, 2.0, 2.0, {{0.0, 1.0, 3.0, 0.5, 0.0, kRed}}, {},
                                      std::nullopt, std::nullopt, 0.0, 40);
  const Pixel inside = chart.area.to_pixel(0.5, 1.0);
  EXPECT_EQ(chart.canvas.pixel(inside.x, inside.y), kRed);
  for (int x = 0; x < chart.area.left; ++x) EXPECT_NE(chart.canvas.pixel(x, inside.y), kRed) << x;
}

TEST(TopView, RejectsAnEmptyWindowOrScale) {
  EXPECT_THROW(render_top_view("", 1.0, 0.0, 1.0, 2.0, {}, {}, std::nullopt, std::nullopt, 0.5),
               std::invalid_argument);
  EXPECT_THROW(render_top_view("", 0.0, 0.0, 1.0, 2.0, {}, {}, std::nullopt, std::nullopt, 0.5, 0),
               std::invalid_argument);
  EXPECT_THROW(render_top_view("", 0.0, 0.0, 1e4, 1.0, {}, {}, std::nullopt, std::nullopt, 0.5),
               std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------

TEST_F(PlotFiles, WritingIntoAMissingDirectoryNamesThePath) {
  const std::string path = (dir_ / "no_such_dir" / "chart.png").string();
  const auto expect_named = [&](const auto& write) {
    try {
      write();
      ADD_FAILURE() << "expected std::runtime_error";
    } catch (const std::runtime_error& e) {
      EXPECT_THAT(e.what(), HasSubstr(path));
    }
  };
  expect_named([&] { line_chart(path, "t", "x", "y", {{"s", {0.0, 1.0}, {0.0, 1.0}, kRed}}); });
  expect_named([&] { bar_chart(path, "t", "y", {{"g", "b", 1.0, 1.0, 1.0, kRed}}); });
  expect_named(
      [&] { top_view(path, "t", 0.0, 0.0, 1.0, 1.0, {}, {}, std::nullopt, std::nullopt, 0.1); });
  EXPECT_FALSE(fs::exists(path));
}

}  // namespace
}  // namespace quadnav::orchestrator::plot

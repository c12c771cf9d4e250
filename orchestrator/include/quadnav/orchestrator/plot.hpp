#pragma once
// Charts for reports written as PNG files: line charts, grouped bar charts with confidence
// whiskers and a top view of a scene with trajectories, drawn on a plain RGB canvas.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace quadnav::orchestrator::plot {

/// An 8-bit RGB colour.
struct Rgb {
  uint8_t r = 0;
  uint8_t g = 0;
  uint8_t b = 0;
  bool operator==(const Rgb&) const = default;
};

inline constexpr Rgb kWhite{255, 255, 255};
inline constexpr Rgb kBlack{0, 0, 0};

/// Eight colours told apart easily on white; `i` wraps around (negative too).
Rgb palette(int i);

/// A pixel position: x to the right, y down, (0, 0) the top-left pixel.
struct Pixel {
  int x = 0;
  int y = 0;
  bool operator==(const Pixel&) const = default;
};

/// A size in pixels.
struct Size {
  int width = 0;
  int height = 0;
  bool operator==(const Size&) const = default;
};

/// An RGB image to draw on, white when made. Drawing outside it, or outside the clip box when
/// one is set, is dropped silently. Pixel (x, y) has its centre at coordinates (x, y).
class Canvas final {
 public:
  /// Throws std::invalid_argument unless both sides are in [1, kMaxSide].
  Canvas(int width, int height, Rgb background = kWhite);
  Canvas(const Canvas&) = default;
  Canvas& operator=(const Canvas&) = default;
  Canvas(Canvas&&) = default;
  Canvas& operator=(Canvas&&) = default;

  static constexpr int kMaxSide = 16384;
  /// The built-in font: each glyph is kGlyphWidth x kGlyphHeight cells, one cell apart; seven
  /// rows stand on the baseline and the eighth holds descenders (g, j, p, q, y, comma).
  static constexpr int kGlyphWidth = 5;
  static constexpr int kGlyphHeight = 8;

  int width() const { return width_; }
  int height() const { return height_; }
  /// The colour at (x, y); throws std::out_of_range outside the canvas.
  Rgb pixel(int x, int y) const;
  /// Row-major RGB bytes, 3 per pixel.
  const std::vector<uint8_t>& rgb() const { return rgb_; }

  /// Limits drawing to the box between two corners (both included) until clear_clip().
  void set_clip(Pixel a, Pixel b);
  void clear_clip();

  void set_pixel(int x, int y, Rgb color);
  /// A straight line from `a` to `b`, both ends included, `thickness` pixels wide.
  void line(Pixel a, Pixel b, Rgb color, int thickness = 1);
  /// Connected lines through `points`; a single point is drawn as one brush stamp.
  void polyline(const std::vector<Pixel>& points, Rgb color, int thickness = 1);
  /// The rectangle between two corners, both included, in either order.
  void fill_rect(Pixel a, Pixel b, Rgb color);
  /// The outline of the rectangle between two corners.
  void rect(Pixel a, Pixel b, Rgb color, int thickness = 1);
  /// A disc of pixels whose centres lie within `radius` of `centre`.
  void fill_circle(Pixel centre, int radius, Rgb color);
  /// A ring `thickness` pixels wide centred on the circle of `radius`.
  void circle(Pixel centre, int radius, Rgb color, int thickness = 1);
  /// A filled polygon with vertices in (fractional) pixel coordinates: the pixels whose centres
  /// lie inside, by the even-odd rule.
  void fill_polygon(const std::vector<std::pair<double, double>>& vertices, Rgb color);

  /// The box text covers when drawn with `scale` (each font cell `scale` x `scale` pixels).
  /// Characters outside printable ASCII are drawn as '?'; the text is one line.
  static Size text_size(std::string_view text, int scale = 1);
  /// Draws text with its box's top-left corner at `top_left`.
  void text(Pixel top_left, std::string_view text, Rgb color, int scale = 1);
  /// Draws text turned a quarter anticlockwise (reading upwards); its box is text_size()
  /// with the sides swapped, top-left corner at `top_left`.
  void text_up(Pixel top_left, std::string_view text, Rgb color, int scale = 1);

  /// Writes the canvas as an RGB PNG; throws std::runtime_error naming `path` on failure.
  void save_png(const std::filesystem::path& path) const;

 private:
  void stamp(int x, int y, Rgb color, int thickness);

  int width_;
  int height_;
  std::vector<uint8_t> rgb_;
  Pixel clip_min_;
  Pixel clip_max_;
};

/// Tick values at a "nice" step (1, 2 or 5 times a power of ten) covering a range.
struct Ticks {
  double step = 1.0;
  std::vector<double> values;  ///< ascending; the first <= lo and the last >= hi
};

/// About `target_intervals` intervals covering [lo, hi]; lo == hi is widened first so the
/// range is never empty. Throws std::invalid_argument for non-finite bounds or lo > hi.
Ticks nice_ticks(double lo, double hi, int target_intervals = 5);

/// A tick label with as many decimals as `step` needs ("0.2", "20", "-1.5", never "-0").
std::string format_tick(double value, double step);

/// Where a chart's data lands: the data rectangle [x_min, x_max] x [y_min, y_max] maps
/// linearly onto the pixel box [left, right] x [top, bottom], data y growing upwards.
struct PlotArea {
  int left = 0;
  int top = 0;
  int right = 0;
  int bottom = 0;
  double x_min = 0.0;
  double x_max = 1.0;
  double y_min = 0.0;
  double y_max = 1.0;

  double px(double x) const;
  double py(double y) const;
  /// The pixel nearest the data point (x, y).
  Pixel to_pixel(double x, double y) const;
};

/// A drawn chart and where its data went, so callers and tests can find points on it.
struct Chart {
  Canvas canvas;
  PlotArea area;
};

/// One line of a line chart. Points with a non-finite x or y are skipped and break the line;
/// a point with no neighbour is drawn as a dot. An empty label keeps it out of the legend.
struct Series {
  std::string label;
  std::vector<double> x;
  std::vector<double> y;
  Rgb color;
};

/// Axes with nice ticks covering every finite point, a legend to the right. No points at all
/// gives empty axes over [0, 1] x [0, 1]. Throws std::invalid_argument naming a series whose
/// x and y differ in length, or for a size too small to hold the axes.
Chart render_line_chart(const std::string& title, const std::string& x_label,
                        const std::string& y_label, const std::vector<Series>& series,
                        int width = 800, int height = 500);

/// render_line_chart() written to `path`; throws std::runtime_error naming it on failure.
void line_chart(const std::string& path, const std::string& title, const std::string& x_label,
                const std::string& y_label, const std::vector<Series>& series, int width = 800,
                int height = 500);

/// One bar of a grouped bar chart; [lo, hi] is its 95% confidence interval (it may equal the
/// value, then no whisker is drawn). A non-finite value leaves an empty slot.
struct Bar {
  std::string group;
  std::string label;
  double value = 0.0;
  double lo = 0.0;
  double hi = 0.0;
  Rgb color;
};

/// Bars sharing a `group` stand side by side, groups in order of first appearance and labelled
/// under the axis; each distinct (label, colour) gets a legend entry. The y axis starts at 0,
/// or below it when a value or interval is negative. The area's x runs over group slots:
/// group g covers [g, g + 1]. Throws std::invalid_argument for a size too small for the axes.
Chart render_bar_chart(const std::string& title, const std::string& y_label,
                       const std::vector<Bar>& bars, int width = 800, int height = 500);

/// render_bar_chart() written to `path`; throws std::runtime_error naming it on failure.
void bar_chart(const std::string& path, const std::string& title, const std::string& y_label,
               const std::vector<Bar>& bars, int width = 800, int height = 500);

/// An obstacle seen from above: a box centred at (cx, cy) with full extents (sx, sy) along its
/// own axes, turned by yaw about z, in metres and radians (as a scene's SceneObject).
struct TopViewBox {
  double cx = 0.0;
  double cy = 0.0;
  double sx = 0.0;
  double sy = 0.0;
  double yaw = 0.0;
  Rgb color;
};

/// A trajectory in the world plane, metres; non-finite points break the line.
struct Path2 {
  std::string label;
  std::vector<std::pair<double, double>> xy;
  Rgb color;
};

/// The colours of the start dot and the goal circle in a top view.
inline constexpr Rgb kStartColor{0, 150, 60};
inline constexpr Rgb kGoalColor{200, 20, 20};
/// The colour of people (a dynamic scene's movers) and the lines they walk in a scene's top view.
inline constexpr Rgb kPersonColor{150, 80, 200};

/// How a top view marks the goal: the circle of the success radius round it (a PointNav
/// episode), or a finish line across the start-goal line, the success radius to either side
/// (a straight-path walk, which succeeds past its end).
enum class GoalMark { kCircle, kFinishLine };

/// The world window [xmin, xmax] x [ymin, ymax] drawn at `pixels_per_m` on both axes (so the
/// canvas size follows from the window), obstacles under paths, the start as a dot, the goal
/// as a cross in a circle of `goal_radius_m` (or across a finish line that long either side),
/// a legend and a metre scale bar to the right. Throws std::invalid_argument for an empty
/// window, a non-positive scale or a canvas over Canvas::kMaxSide.
Chart render_top_view(const std::string& title, double xmin, double ymin, double xmax, double ymax,
                      const std::vector<TopViewBox>& obstacles, const std::vector<Path2>& paths,
                      std::optional<std::pair<double, double>> start,
                      std::optional<std::pair<double, double>> goal, double goal_radius_m,
                      int pixels_per_m = 60, GoalMark goal_mark = GoalMark::kCircle);

/// render_top_view() written to `path`; throws std::runtime_error naming it on failure.
void top_view(const std::string& path, const std::string& title, double xmin, double ymin,
              double xmax, double ymax, const std::vector<TopViewBox>& obstacles,
              const std::vector<Path2>& paths, std::optional<std::pair<double, double>> start,
              std::optional<std::pair<double, double>> goal, double goal_radius_m,
              int pixels_per_m = 60, GoalMark goal_mark = GoalMark::kCircle);

}  // namespace quadnav::orchestrator::plot

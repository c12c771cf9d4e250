#include "quadnav/orchestrator/plot.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>

#include "quadnav/sim/image_io.hpp"

namespace quadnav::orchestrator::plot {
namespace {

// one glyph per printable ASCII character from ' ' (32) to '~' (126): eight rows, top first, the
// last for descenders; bit 4 of a row is the leftmost column
using Glyph = std::array<uint8_t, Canvas::kGlyphHeight>;
constexpr char kFirstGlyph = ' ';
constexpr char kLastGlyph = '~';
// clang-format off
constexpr std::array<Glyph, kLastGlyph - kFirstGlyph + 1> kGlyphs{{
    {0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000},  // ' '
    {0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00000, 0b00100, 0b00000},  // '!'
    {0b01010, 0b01010, 0b01010, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000},  // '"'
    {0b01010, 0b01010, 0b11111, 0b01010, 0b11111, 0b01010, 0b01010, 0b00000},  // '#'
    {0b00100, 0b01111, 0b10100, 0b01110, 0b00101, 0b11110, 0b00100, 0b00000},  // '$'
    {0b11000, 0b11001, 0b00010, 0b00100, 0b01000, 0b10011, 0b00011, 0b00000},  // '%'
    {0b01100, 0b10010, 0b10100, 0b01000, 0b10101, 0b10010, 0b01101, 0b00000},  // '&'
    {0b00100, 0b00100, 0b01000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000},  // '\''
    {0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00100, 0b00010, 0b00000},  // '('
    {0b01000, 0b00100, 0b00010, 0b00010, 0b00010, 0b00100, 0b01000, 0b00000},  // ')'
    {0b00000, 0b00100, 0b10101, 0b01110, 0b10101, 0b00100, 0b00000, 0b00000},  // '*'
    {0b00000, 0b00100, 0b00100, 0b11111, 0b00100, 0b00100, 0b00000, 0b00000},  // '+'
    {0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b00100, 0b01000},  // ','
    {0b00000, 0b00000, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000, 0b00000},  // '-'
    {0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b01100, 0b00000},  // '.'
    {0b00000, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b00000, 0b00000},  // '/'
    {0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110, 0b00000},  // '0'
    {0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110, 0b00000},  // '1'
    {0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111, 0b00000},  // '2'
    {0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110, 0b00000},  // '3'
    {0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010, 0b00000},  // '4'
    {0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110, 0b00000},  // '5'
    {0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110, 0b00000},  // '6'
    {0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00000},  // '7'
    {0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110, 0b00000},  // '8'
    {0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100, 0b00000},  // '9'
    {0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b01100, 0b00000, 0b00000},  // ':'
    {0b00000, 0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b00100, 0b01000},  // ';'
    {0b00010, 0b00100, 0b01000, 0b10000, 0b01000, 0b00100, 0b00010, 0b00000},  // '<'
    {0b00000, 0b00000, 0b11111, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000},  // '='
    {0b01000, 0b00100, 0b00010, 0b00001, 0b00010, 0b00100, 0b01000, 0b00000},  // '>'
    {0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b00000, 0b00100, 0b00000},  // '?'
    {0b01110, 0b10001, 0b10111, 0b10101, 0b10111, 0b10000, 0b01111, 0b00000},  // '@'
    {0b01110, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001, 0b00000},  // 'A'
    {0b11110, 0b10001, 0b10001, 0b11110, 0b10001, 0b10001, 0b11110, 0b00000},  // 'B'
    {0b01110, 0b10001, 0b10000, 0b10000, 0b10000, 0b10001, 0b01110, 0b00000},  // 'C'
    {0b11100, 0b10010, 0b10001, 0b10001, 0b10001, 0b10010, 0b11100, 0b00000},  // 'D'
    {0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b11111, 0b00000},  // 'E'
    {0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b10000, 0b00000},  // 'F'
    {0b01110, 0b10001, 0b10000, 0b10111, 0b10001, 0b10001, 0b01111, 0b00000},  // 'G'
    {0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001, 0b00000},  // 'H'
    {0b01110, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110, 0b00000},  // 'I'
    {0b00111, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100, 0b00000},  // 'J'
    {0b10001, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b10001, 0b00000},  // 'K'
    {0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b11111, 0b00000},  // 'L'
    {0b10001, 0b11011, 0b10101, 0b10101, 0b10001, 0b10001, 0b10001, 0b00000},  // 'M'
    {0b10001, 0b10001, 0b11001, 0b10101, 0b10011, 0b10001, 0b10001, 0b00000},  // 'N'
    {0b01110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110, 0b00000},  // 'O'
    {0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000, 0b10000, 0b00000},  // 'P'
    {0b01110, 0b10001, 0b10001, 0b10001, 0b10101, 0b10010, 0b01101, 0b00000},  // 'Q'
    {0b11110, 0b10001, 0b10001, 0b11110, 0b10100, 0b10010, 0b10001, 0b00000},  // 'R'
    {0b01111, 0b10000, 0b10000, 0b01110, 0b00001, 0b00001, 0b11110, 0b00000},  // 'S'
    {0b11111, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00000},  // 'T'
    {0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110, 0b00000},  // 'U'
    {0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100, 0b00000},  // 'V'
    {0b10001, 0b10001, 0b10001, 0b10101, 0b10101, 0b10101, 0b01010, 0b00000},  // 'W'
    {0b10001, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b10001, 0b00000},  // 'X'
    {0b10001, 0b10001, 0b01010, 0b00100, 0b00100, 0b00100, 0b00100, 0b00000},  // 'Y'
    {0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b11111, 0b00000},  // 'Z'
    {0b01110, 0b01000, 0b01000, 0b01000, 0b01000, 0b01000, 0b01110, 0b00000},  // '['
    {0b00000, 0b10000, 0b01000, 0b00100, 0b00010, 0b00001, 0b00000, 0b00000},  // backslash
    {0b01110, 0b00010, 0b00010, 0b00010, 0b00010, 0b00010, 0b01110, 0b00000},  // ']'
    {0b00100, 0b01010, 0b10001, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000},  // '^'
    {0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b11111, 0b00000},  // '_'
    {0b01000, 0b00100, 0b00010, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000},  // '`'
    {0b00000, 0b00000, 0b01110, 0b00001, 0b01111, 0b10001, 0b01111, 0b00000},  // 'a'
    {0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b11110, 0b00000},  // 'b'
    {0b00000, 0b00000, 0b01110, 0b10000, 0b10000, 0b10001, 0b01110, 0b00000},  // 'c'
    {0b00001, 0b00001, 0b01101, 0b10011, 0b10001, 0b10001, 0b01111, 0b00000},  // 'd'
    {0b00000, 0b00000, 0b01110, 0b10001, 0b11111, 0b10000, 0b01110, 0b00000},  // 'e'
    {0b00110, 0b01001, 0b01000, 0b11100, 0b01000, 0b01000, 0b01000, 0b00000},  // 'f'
    {0b00000, 0b00000, 0b01111, 0b10001, 0b10001, 0b01111, 0b00001, 0b01110},  // 'g'
    {0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001, 0b00000},  // 'h'
    {0b00100, 0b00000, 0b01100, 0b00100, 0b00100, 0b00100, 0b01110, 0b00000},  // 'i'
    {0b00010, 0b00000, 0b00110, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100},  // 'j'
    {0b10000, 0b10000, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b00000},  // 'k'
    {0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110, 0b00000},  // 'l'
    {0b00000, 0b00000, 0b11010, 0b10101, 0b10101, 0b10001, 0b10001, 0b00000},  // 'm'
    {0b00000, 0b00000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001, 0b00000},  // 'n'
    {0b00000, 0b00000, 0b01110, 0b10001, 0b10001, 0b10001, 0b01110, 0b00000},  // 'o'
    {0b00000, 0b00000, 0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000},  // 'p'
    {0b00000, 0b00000, 0b01111, 0b10001, 0b10001, 0b01111, 0b00001, 0b00001},  // 'q'
    {0b00000, 0b00000, 0b10110, 0b11001, 0b10000, 0b10000, 0b10000, 0b00000},  // 'r'
    {0b00000, 0b00000, 0b01111, 0b10000, 0b01110, 0b00001, 0b11110, 0b00000},  // 's'
    {0b01000, 0b01000, 0b11100, 0b01000, 0b01000, 0b01001, 0b00110, 0b00000},  // 't'
    {0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b10011, 0b01101, 0b00000},  // 'u'
    {0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100, 0b00000},  // 'v'
    {0b00000, 0b00000, 0b10001, 0b10001, 0b10101, 0b10101, 0b01010, 0b00000},  // 'w'
    {0b00000, 0b00000, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b00000},  // 'x'
    {0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b01111, 0b00001, 0b01110},  // 'y'
    {0b00000, 0b00000, 0b11111, 0b00010, 0b00100, 0b01000, 0b11111, 0b00000},  // 'z'
    {0b00010, 0b00100, 0b00100, 0b01000, 0b00100, 0b00100, 0b00010, 0b00000},  // '{'
    {0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00000},  // '|'
    {0b01000, 0b00100, 0b00100, 0b00010, 0b00100, 0b00100, 0b01000, 0b00000},  // '}'
    {0b00000, 0b00000, 0b01000, 0b10101, 0b00010, 0b00000, 0b00000, 0b00000},  // '~'
}};
// clang-format on

const Glyph& glyph_of(char c) {
  if (c < kFirstGlyph || c > kLastGlyph) c = '?';
  return kGlyphs[static_cast<size_t>(c - kFirstGlyph)];
}

constexpr Rgb kGridColor{225, 225, 225};
constexpr Rgb kLegendFrameColor{170, 170, 170};
constexpr Rgb kWhiskerColor{40, 40, 40};

Rgb darker(Rgb c) {
  const auto scale = [](uint8_t v) { return static_cast<uint8_t>(v * 3 / 5); };
  return {scale(c.r), scale(c.g), scale(c.b)};
}

// lengths of one chart in pixels, growing with the chart so big charts stay legible
struct Style {
  int scale = 1;  // font cell size of labels; the title uses twice this
  int pad = 10;   // between the canvas edge and anything on it
  int gap = 4;    // between a label and what it labels
  int tick_len = 5;
  int line_width = 2;  // of series and paths
  int dot_radius = 3;  // of isolated points
  int glyph_h() const { return Canvas::kGlyphHeight * scale; }
  int title_h() const { return Canvas::kGlyphHeight * 2 * scale; }
  int row_h() const { return glyph_h() + 2 * gap; }
  int swatch_w() const { return 20 * scale; }
};

Style style_for(int short_side_px) {
  Style s;
  s.scale = std::max(1, short_side_px / 500);
  s.pad = 10 * s.scale;
  s.gap = 4 * s.scale;
  s.tick_len = 5 * s.scale;
  s.line_width = 2 * s.scale;
  s.dot_radius = 3 * s.scale;
  return s;
}

// the longest prefix of `text` that fits `max_width_px`, ".." marking a cut
std::string fit_text(const std::string& text, int max_width_px, int scale) {
  if (Canvas::text_size(text, scale).width <= max_width_px) return text;
  std::string cut = text;
  while (!cut.empty() && Canvas::text_size(cut + "..", scale).width > max_width_px) cut.pop_back();
  return cut.empty() ? "" : cut + "..";
}

enum class Swatch { kLine, kBox, kDot, kRing };

struct LegendEntry {
  std::string label;
  Rgb color;
  Swatch swatch = Swatch::kLine;
};

// legend labels are cut to this share of the canvas width
constexpr int kLegendWidthDivisor = 4;

Size legend_size(const std::vector<LegendEntry>& entries, const Style& s) {
  if (entries.empty()) return {0, 0};
  int label_w = 0;
  for (const LegendEntry& e : entries)
    label_w = std::max(label_w, Canvas::text_size(e.label, s.scale).width);
  return {s.gap * 2 + s.swatch_w() + s.gap + label_w + s.gap * 2,
          s.gap + static_cast<int>(entries.size()) * s.row_h() + s.gap};
}

void draw_legend(Canvas& canvas, Pixel top_left, const std::vector<LegendEntry>& entries,
                 const Style& s) {
  if (entries.empty()) return;
  const Size size = legend_size(entries, s);
  canvas.fill_rect(top_left, {top_left.x + size.width - 1, top_left.y + size.height - 1}, kWhite);
  canvas.rect(top_left, {top_left.x + size.width - 1, top_left.y + size.height - 1},
              kLegendFrameColor);
  for (size_t i = 0; i < entries.size(); ++i) {
    const LegendEntry& e = entries[i];
    const int row_top = top_left.y + s.gap + static_cast<int>(i) * s.row_h();
    const int mid_y = row_top + s.row_h() / 2;
    const int x0 = top_left.x + s.gap * 2;
    const int x1 = x0 + s.swatch_w();
    const Pixel centre{(x0 + x1) / 2, mid_y};
    switch (e.swatch) {
      case Swatch::kLine:
        canvas.line({x0, mid_y}, {x1, mid_y}, e.color, s.line_width);
        break;
      case Swatch::kBox:
        canvas.fill_rect({x0 + s.gap, row_top + s.gap}, {x1 - s.gap, row_top + s.row_h() - s.gap},
                         e.color);
        break;
      case Swatch::kDot:
        canvas.fill_circle(centre, s.dot_radius * 2, e.color);
        break;
      case Swatch::kRing:
        canvas.circle(centre, s.dot_radius * 2, e.color, s.line_width);
        break;
    }
    canvas.text({x1 + s.gap, mid_y - s.glyph_h() / 2}, e.label, kBlack, s.scale);
  }
}

std::vector<LegendEntry> fitted(std::vector<LegendEntry> entries, int canvas_width,
                                const Style& s) {
  for (LegendEntry& e : entries)
    e.label = fit_text(e.label, canvas_width / kLegendWidthDivisor, s.scale);
  return entries;
}

int widest_label(const std::vector<double>& values, double step, int scale) {
  int widest = 0;
  for (double v : values)
    widest = std::max(widest, Canvas::text_size(format_tick(v, step), scale).width);
  return widest;
}

// pixel margins around the plot box that leave room for labels, ticks and a right column
struct Margins {
  int left = 0;
  int top = 0;
  int right = 0;
  int bottom = 0;
};

Margins margins_for(const Style& s, bool has_title, bool has_x_label, bool has_y_label,
                    int y_tick_label_w, int right_column_w) {
  Margins m;
  m.left =
      s.pad + (has_y_label ? s.glyph_h() + 2 * s.gap : 0) + y_tick_label_w + s.gap + s.tick_len;
  m.top = s.pad + (has_title ? s.title_h() + s.pad : 0) + s.glyph_h() / 2;
  m.bottom = s.tick_len + s.gap + s.glyph_h() + (has_x_label ? 3 * s.gap + s.glyph_h() : 0) + s.pad;
  m.right = right_column_w > 0 ? right_column_w + 2 * s.pad : 3 * s.pad;
  return m;
}

// the plot box inside a canvas, checked to leave the data some room
PlotArea area_within(int width, int height, const Margins& m) {
  constexpr int kMinPlotSidePx = 40;
  PlotArea area;
  area.left = m.left;
  area.top = m.top;
  area.right = width - 1 - m.right;
  area.bottom = height - 1 - m.bottom;
  if (area.right - area.left < kMinPlotSidePx || area.bottom - area.top < kMinPlotSidePx)
    throw std::invalid_argument(
        fmt::format("a {}x{} chart is too small for its axes and labels", width, height));
  return area;
}

bool inside(double v, double lo, double hi) {
  const double tolerance = 1e-9 * (hi - lo);
  return v >= lo - tolerance && v <= hi + tolerance;
}

void draw_grid_and_ticks(Canvas& canvas, const PlotArea& a, const Ticks* x_ticks,
                         const Ticks& y_ticks, const Style& s) {
  for (double v : y_ticks.values) {
    if (!inside(v, a.y_min, a.y_max)) continue;
    const int y = a.to_pixel(a.x_min, v).y;
    canvas.line({a.left, y}, {a.right, y}, kGridColor);
    canvas.line({a.left - s.tick_len, y}, {a.left, y}, kBlack);
    const std::string label = format_tick(v, y_ticks.step);
    const Size size = Canvas::text_size(label, s.scale);
    canvas.text({a.left - s.tick_len - s.gap - size.width, y - size.height / 2}, label, kBlack,
                s.scale);
  }
  if (x_ticks == nullptr) return;
  for (double v : x_ticks->values) {
    if (!inside(v, a.x_min, a.x_max)) continue;
    const int x = a.to_pixel(v, a.y_min).x;
    canvas.line({x, a.top}, {x, a.bottom}, kGridColor);
    canvas.line({x, a.bottom}, {x, a.bottom + s.tick_len}, kBlack);
    const std::string label = format_tick(v, x_ticks->step);
    const Size size = Canvas::text_size(label, s.scale);
    canvas.text({x - size.width / 2, a.bottom + s.tick_len + s.gap}, label, kBlack, s.scale);
  }
}

void draw_labels(Canvas& canvas, const PlotArea& a, const std::string& title,
                 const std::string& x_label, const std::string& y_label, const Style& s) {
  const int title_scale = 2 * s.scale;
  const std::string shown_title = fit_text(title, canvas.width() - 2 * s.pad, title_scale);
  const Size title_size = Canvas::text_size(shown_title, title_scale);
  canvas.text({(canvas.width() - title_size.width) / 2, s.pad}, shown_title, kBlack, title_scale);

  const Size x_size = Canvas::text_size(x_label, s.scale);
  canvas.text({(a.left + a.right - x_size.width) / 2,
               a.bottom + s.tick_len + s.gap + s.glyph_h() + 2 * s.gap},
              x_label, kBlack, s.scale);

  const std::string shown_y = fit_text(y_label, a.bottom - a.top, s.scale);
  const Size y_size = Canvas::text_size(shown_y, s.scale);
  canvas.text_up({s.pad, (a.top + a.bottom - y_size.width) / 2}, shown_y, kBlack, s.scale);
}

void draw_frame(Canvas& canvas, const PlotArea& a) {
  canvas.rect({a.left, a.top}, {a.right, a.bottom}, kBlack);
}

void clip_to(Canvas& canvas, const PlotArea& a) {
  canvas.set_clip({a.left, a.top}, {a.right, a.bottom});
}

// draws finite runs of points as lines and lone points as dots
template <typename PointAt>
void draw_runs(Canvas& canvas, size_t count, const PointAt& point_at, Rgb color, const Style& s) {
  std::vector<Pixel> run;
  const auto flush = [&] {
    if (run.size() == 1) canvas.fill_circle(run.front(), s.dot_radius, color);
    if (run.size() > 1) canvas.polyline(run, color, s.line_width);
    run.clear();
  };
  for (size_t i = 0; i < count; ++i) {
    const std::optional<Pixel> p = point_at(i);
    if (p.has_value()) {
      run.push_back(*p);
    } else {
      flush();
    }
  }
  flush();
}

constexpr double kInf = std::numeric_limits<double>::infinity();

// [lo, hi] over the finite values seen, or nothing when there were none
struct Extent {
  double lo = kInf;
  double hi = -kInf;
  void add(double v) {
    if (!std::isfinite(v)) return;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  bool empty() const { return lo > hi; }
};

int round_px(double v) { return static_cast<int>(std::lround(v)); }

// the longest of 1, 2 or 5 x 10^k not over `limit` (> 0)
double nice_length_at_most(double limit) {
  const double power = std::pow(10.0, std::floor(std::log10(limit)));
  for (double m : {5.0, 2.0, 1.0})
    if (m * power <= limit * (1.0 + 1e-9)) return m * power;
  return power / 2.0;
}

bool bit_set(const Glyph& glyph, int row, int col) {
  return ((glyph[static_cast<size_t>(row)] >> (Canvas::kGlyphWidth - 1 - col)) & 1) != 0;
}

}  // namespace

Rgb palette(int i) {
  // the Okabe-Ito colour-blind-safe set, its yellow darkened to read on white
  static constexpr std::array<Rgb, 8> kColors{{{0, 114, 178},
                                               {213, 94, 0},
                                               {0, 158, 115},
                                               {204, 121, 167},
                                               {86, 180, 233},
                                               {230, 159, 0},
                                               {0, 0, 0},
                                               {170, 150, 0}}};
  const int n = static_cast<int>(kColors.size());
  return kColors[static_cast<size_t>(((i % n) + n) % n)];
}

// ---------------------------------------------------------------------------------------------
// Canvas

Canvas::Canvas(int width, int height, Rgb background) : width_(width), height_(height) {
  if (width < 1 || height < 1 || width > kMaxSide || height > kMaxSide)
    throw std::invalid_argument(
        fmt::format("canvas size {}x{} is outside [1, {}] on a side", width, height, kMaxSide));
  rgb_.resize(static_cast<size_t>(width) * static_cast<size_t>(height) * 3);
  for (size_t i = 0; i < rgb_.size(); i += 3) {
    rgb_[i] = background.r;
    rgb_[i + 1] = background.g;
    rgb_[i + 2] = background.b;
  }
  clear_clip();
}

Rgb Canvas::pixel(int x, int y) const {
  if (x < 0 || y < 0 || x >= width_ || y >= height_)
    throw std::out_of_range(
        fmt::format("pixel ({}, {}) is outside the {}x{} canvas", x, y, width_, height_));
  const size_t i = (static_cast<size_t>(y) * static_cast<size_t>(width_) + x) * 3;
  return {rgb_[i], rgb_[i + 1], rgb_[i + 2]};
}

void Canvas::set_clip(Pixel a, Pixel b) {
  clip_min_ = {std::max(0, std::min(a.x, b.x)), std::max(0, std::min(a.y, b.y))};
  clip_max_ = {std::min(width_ - 1, std::max(a.x, b.x)), std::min(height_ - 1, std::max(a.y, b.y))};
}

void Canvas::clear_clip() {
  clip_min_ = {0, 0};
  clip_max_ = {width_ - 1, height_ - 1};
}

void Canvas::set_pixel(int x, int y, Rgb color) {
  if (x < clip_min_.x || y < clip_min_.y || x > clip_max_.x || y > clip_max_.y) return;
  const size_t i = (static_cast<size_t>(y) * static_cast<size_t>(width_) + x) * 3;
  rgb_[i] = color.r;
  rgb_[i + 1] = color.g;
  rgb_[i + 2] = color.b;
}

void Canvas::stamp(int x, int y, Rgb color, int thickness) {
  if (thickness <= 1) {
    set_pixel(x, y, color);
    return;
  }
  // a square brush, centred (one pixel right and down of centre for even sizes)
  const int lo = -(thickness - 1) / 2;
  const int hi = thickness / 2;
  for (int dy = lo; dy <= hi; ++dy)
    for (int dx = lo; dx <= hi; ++dx) set_pixel(x + dx, y + dy, color);
}

void Canvas::line(Pixel a, Pixel b, Rgb color, int thickness) {
  // Bresenham: step along the longer axis, carry the error of the shorter one
  const int dx = std::abs(b.x - a.x);
  const int dy = -std::abs(b.y - a.y);
  const int step_x = a.x < b.x ? 1 : -1;
  const int step_y = a.y < b.y ? 1 : -1;
  int error = dx + dy;
  Pixel p = a;
  while (true) {
    stamp(p.x, p.y, color, thickness);
    if (p == b) break;
    const int twice = 2 * error;
    if (twice >= dy) {
      error += dy;
      p.x += step_x;
    }
    if (twice <= dx) {
      error += dx;
      p.y += step_y;
    }
  }
}

void Canvas::polyline(const std::vector<Pixel>& points, Rgb color, int thickness) {
  if (points.size() == 1) stamp(points.front().x, points.front().y, color, thickness);
  for (size_t i = 1; i < points.size(); ++i) line(points[i - 1], points[i], color, thickness);
}

void Canvas::fill_rect(Pixel a, Pixel b, Rgb color) {
  const int x0 = std::max(std::min(a.x, b.x), clip_min_.x);
  const int x1 = std::min(std::max(a.x, b.x), clip_max_.x);
  const int y0 = std::max(std::min(a.y, b.y), clip_min_.y);
  const int y1 = std::min(std::max(a.y, b.y), clip_max_.y);
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) set_pixel(x, y, color);
}

void Canvas::rect(Pixel a, Pixel b, Rgb color, int thickness) {
  line({a.x, a.y}, {b.x, a.y}, color, thickness);
  line({b.x, a.y}, {b.x, b.y}, color, thickness);
  line({b.x, b.y}, {a.x, b.y}, color, thickness);
  line({a.x, b.y}, {a.x, a.y}, color, thickness);
}

void Canvas::fill_circle(Pixel centre, int radius, Rgb color) {
  const double reach = radius + 0.5;
  for (int dy = -radius; dy <= radius; ++dy)
    for (int dx = -radius; dx <= radius; ++dx)
      if (dx * dx + dy * dy <= reach * reach) set_pixel(centre.x + dx, centre.y + dy, color);
}

void Canvas::circle(Pixel centre, int radius, Rgb color, int thickness) {
  const double half = std::max(thickness, 1) / 2.0;
  const int reach = radius + std::max(thickness, 1);
  // only rows that can meet the ring, so a huge circle around a small canvas stays cheap
  const int y0 = std::max(centre.y - reach, clip_min_.y);
  const int y1 = std::min(centre.y + reach, clip_max_.y);
  const int x0 = std::max(centre.x - reach, clip_min_.x);
  const int x1 = std::min(centre.x + reach, clip_max_.x);
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const double d = std::hypot(x - centre.x, y - centre.y);
      if (std::abs(d - radius) <= half) set_pixel(x, y, color);
    }
  }
}

void Canvas::fill_polygon(const std::vector<std::pair<double, double>>& vertices, Rgb color) {
  if (vertices.size() < 3) return;
  double top = kInf;
  double bottom = -kInf;
  for (const auto& [x, y] : vertices) {
    top = std::min(top, y);
    bottom = std::max(bottom, y);
  }
  const int y0 = std::max(static_cast<int>(std::ceil(top)), clip_min_.y);
  const int y1 = std::min(static_cast<int>(std::floor(bottom)), clip_max_.y);
  std::vector<double> crossings;
  for (int y = y0; y <= y1; ++y) {
    // where the row through the pixel centres crosses the edges
    const double yc = y;
    crossings.clear();
    for (size_t i = 0; i < vertices.size(); ++i) {
      const auto& [ax, ay] = vertices[i];
      const auto& [bx, by] = vertices[(i + 1) % vertices.size()];
      if ((ay <= yc) == (by <= yc)) continue;
      crossings.push_back(ax + (yc - ay) * (bx - ax) / (by - ay));
    }
    std::sort(crossings.begin(), crossings.end());
    for (size_t i = 0; i + 1 < crossings.size(); i += 2) {
      // pixels whose centres fall in [enter, leave)
      const double first = std::max(std::ceil(crossings[i]), static_cast<double>(clip_min_.x));
      const double last =
          std::min(std::ceil(crossings[i + 1]) - 1.0, static_cast<double>(clip_max_.x));
      for (int x = static_cast<int>(first); x <= static_cast<int>(last); ++x)
        set_pixel(x, y, color);
    }
  }
}

Size Canvas::text_size(std::string_view text, int scale) {
  if (text.empty()) return {0, 0};
  const int n = static_cast<int>(text.size());
  return {(n * (kGlyphWidth + 1) - 1) * scale, kGlyphHeight * scale};
}

void Canvas::text(Pixel top_left, std::string_view text, Rgb color, int scale) {
  for (size_t i = 0; i < text.size(); ++i) {
    const Glyph& glyph = glyph_of(text[i]);
    const int cell_x = top_left.x + static_cast<int>(i) * (kGlyphWidth + 1) * scale;
    for (int row = 0; row < kGlyphHeight; ++row) {
      for (int col = 0; col < kGlyphWidth; ++col) {
        if (!bit_set(glyph, row, col)) continue;
        fill_rect({cell_x + col * scale, top_left.y + row * scale},
                  {cell_x + (col + 1) * scale - 1, top_left.y + (row + 1) * scale - 1}, color);
      }
    }
  }
}

void Canvas::text_up(Pixel top_left, std::string_view text, Rgb color, int scale) {
  // cell (u, v) of the upright text lands at (v, width - 1 - u) of the turned box
  const int length = text_size(text, scale).width;
  for (size_t i = 0; i < text.size(); ++i) {
    const Glyph& glyph = glyph_of(text[i]);
    const int cell_u = static_cast<int>(i) * (kGlyphWidth + 1) * scale;
    for (int row = 0; row < kGlyphHeight; ++row) {
      for (int col = 0; col < kGlyphWidth; ++col) {
        if (!bit_set(glyph, row, col)) continue;
        const int u = cell_u + col * scale;
        const int v = row * scale;
        fill_rect({top_left.x + v, top_left.y + length - u - scale},
                  {top_left.x + v + scale - 1, top_left.y + length - 1 - u}, color);
      }
    }
  }
}

void Canvas::save_png(const std::filesystem::path& path) const {
  sim::write_rgb_png(path, rgb_.data(), width_, height_);
}

// ---------------------------------------------------------------------------------------------
// ticks and mapping

Ticks nice_ticks(double lo, double hi, int target_intervals) {
  if (!std::isfinite(lo) || !std::isfinite(hi) || lo > hi)
    throw std::invalid_argument(fmt::format("cannot place ticks over [{}, {}]", lo, hi));
  if (target_intervals < 1)
    throw std::invalid_argument(
        fmt::format("ticks need at least one interval, not {}", target_intervals));
  // a range too thin to divide becomes a tenth of its value either side (or +-1 around 0)
  const double magnitude = std::max(std::abs(lo), std::abs(hi));
  if (hi - lo <= 1e-9 * magnitude || hi == lo) {
    const double half = magnitude > 0.0 ? 0.1 * magnitude : 1.0;
    lo -= half;
    hi += half;
  }
  const double raw_step = (hi - lo) / target_intervals;
  const int exponent = static_cast<int>(std::floor(std::log10(raw_step)));
  const double power = std::pow(10.0, std::abs(exponent));
  const double mantissa = exponent < 0 ? raw_step * power : raw_step / power;
  // the smallest of 1, 2, 5, 10 not below the mantissa (slack for rounding in log10)
  constexpr double kSlack = 1e-9;
  double nice = 10.0;
  for (double candidate : {1.0, 2.0, 5.0}) {
    if (mantissa <= candidate * (1.0 + kSlack)) {
      nice = candidate;
      break;
    }
  }
  // values as multiples of nice / 10^k, so 0.6 is 6 / 10 and not 3 * 0.2
  const auto value_of = [&](double k) {
    return exponent < 0 ? k * nice / power : k * nice * power;
  };
  Ticks ticks;
  ticks.step = value_of(1.0);
  const double first = std::floor(lo / ticks.step + kSlack);
  const double last = std::ceil(hi / ticks.step - kSlack);
  for (double k = first; k <= last; k += 1.0) ticks.values.push_back(value_of(k));
  return ticks;
}

std::string format_tick(double value, double step) {
  if (!std::isfinite(value)) return fmt::format("{}", value);
  step = std::abs(step);
  if (step > 0.0 && std::abs(value) < 1e-6 * step) value = 0.0;
  // very large or very fine values read better in exponent form
  constexpr double kLargest = 1e7;
  constexpr double kFinest = 1e-5;
  if (std::abs(value) >= kLargest || (step > 0.0 && step < kFinest))
    return fmt::format("{:.3g}", value);
  const int decimals =
      step >= 1.0 || step <= 0.0 ? 0 : static_cast<int>(std::ceil(-std::log10(step) - 1e-9));
  std::string text = fmt::format("{:.{}f}", value, decimals);
  // a tiny negative value rounds to "-0.0"
  if (text.front() == '-' && text.find_first_not_of("-0.") == std::string::npos) text.erase(0, 1);
  return text;
}

double PlotArea::px(double x) const {
  return left + (x - x_min) / (x_max - x_min) * (right - left);
}

double PlotArea::py(double y) const {
  return bottom - (y - y_min) / (y_max - y_min) * (bottom - top);
}

Pixel PlotArea::to_pixel(double x, double y) const { return {round_px(px(x)), round_px(py(y))}; }

// ---------------------------------------------------------------------------------------------
// line chart

Chart render_line_chart(const std::string& title, const std::string& x_label,
                        const std::string& y_label, const std::vector<Series>& series, int width,
                        int height) {
  Extent xs;
  Extent ys;
  std::vector<LegendEntry> legend;
  for (const Series& s : series) {
    if (s.x.size() != s.y.size())
      throw std::invalid_argument(fmt::format("line chart series '{}': {} x values but {} y values",
                                              s.label, s.x.size(), s.y.size()));
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      xs.add(s.x[i]);
      ys.add(s.y[i]);
    }
    if (!s.label.empty()) legend.push_back({s.label, s.color, Swatch::kLine});
  }
  if (xs.empty()) xs = {0.0, 1.0};
  if (ys.empty()) ys = {0.0, 1.0};
  const Ticks x_ticks = nice_ticks(xs.lo, xs.hi);
  const Ticks y_ticks = nice_ticks(ys.lo, ys.hi);

  // checked here so style_for() never sees a nonsense size
  Canvas canvas(width, height);
  const Style style = style_for(std::min(width, height));
  legend = fitted(std::move(legend), width, style);
  const Size legend_box = legend_size(legend, style);
  Margins margins =
      margins_for(style, !title.empty(), !x_label.empty(), !y_label.empty(),
                  widest_label(y_ticks.values, y_ticks.step, style.scale), legend_box.width);
  // the last x tick label is centred on the right edge of the box
  margins.right = std::max(margins.right,
                           widest_label(x_ticks.values, x_ticks.step, style.scale) / 2 + style.pad);
  PlotArea area = area_within(width, height, margins);
  area.x_min = x_ticks.values.front();
  area.x_max = x_ticks.values.back();
  area.y_min = y_ticks.values.front();
  area.y_max = y_ticks.values.back();

  draw_grid_and_ticks(canvas, area, &x_ticks, y_ticks, style);
  draw_frame(canvas, area);
  clip_to(canvas, area);
  for (const Series& s : series) {
    draw_runs(
        canvas, s.x.size(),
        [&](size_t i) -> std::optional<Pixel> {
          if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) return std::nullopt;
          return area.to_pixel(s.x[i], s.y[i]);
        },
        s.color, style);
  }
  canvas.clear_clip();
  draw_labels(canvas, area, title, x_label, y_label, style);
  draw_legend(canvas, {area.right + style.pad, area.top}, legend, style);
  return {std::move(canvas), area};
}

void line_chart(const std::string& path, const std::string& title, const std::string& x_label,
                const std::string& y_label, const std::vector<Series>& series, int width,
                int height) {
  render_line_chart(title, x_label, y_label, series, width, height).canvas.save_png(path);
}

// ---------------------------------------------------------------------------------------------
// bar chart

Chart render_bar_chart(const std::string& title, const std::string& y_label,
                       const std::vector<Bar>& bars, int width, int height) {
  // groups in order of first appearance, each with its bars in order
  std::vector<std::string> groups;
  std::vector<std::vector<const Bar*>> members;
  std::vector<LegendEntry> legend;
  Extent ys;
  ys.add(0.0);
  for (const Bar& bar : bars) {
    const auto g =
        static_cast<size_t>(std::find(groups.begin(), groups.end(), bar.group) - groups.begin());
    if (g == groups.size()) {
      groups.push_back(bar.group);
      members.emplace_back();
    }
    members[g].push_back(&bar);
    if (!std::isfinite(bar.value)) continue;
    ys.add(bar.value);
    ys.add(bar.lo);
    ys.add(bar.hi);
    const bool listed = std::any_of(legend.begin(), legend.end(), [&](const LegendEntry& e) {
      return e.label == bar.label && e.color == bar.color;
    });
    if (!bar.label.empty() && !listed) legend.push_back({bar.label, bar.color, Swatch::kBox});
  }
  // nothing but zeros still gets a unit axis upwards
  if (ys.hi <= ys.lo) ys.hi = 1.0;
  const Ticks y_ticks = nice_ticks(ys.lo, ys.hi);

  Canvas canvas(width, height);
  const Style style = style_for(std::min(width, height));
  legend = fitted(std::move(legend), width, style);
  const Size legend_box = legend_size(legend, style);
  const Margins margins =
      margins_for(style, !title.empty(), false, !y_label.empty(),
                  widest_label(y_ticks.values, y_ticks.step, style.scale), legend_box.width);
  PlotArea area = area_within(width, height, margins);
  area.x_min = 0.0;
  area.x_max = std::max<double>(1.0, static_cast<double>(groups.size()));
  area.y_min = y_ticks.values.front();
  area.y_max = y_ticks.values.back();

  draw_grid_and_ticks(canvas, area, nullptr, y_ticks, style);
  draw_frame(canvas, area);

  size_t most = 1;
  for (const auto& m : members) most = std::max(most, m.size());
  // a group fills kGroupShare of its slot; bars keep kBarShare of their own width
  constexpr double kGroupShare = 0.8;
  constexpr double kBarShare = 0.9;
  const double bar_w = kGroupShare / static_cast<double>(most);
  const int zero_y = area.to_pixel(0.0, 0.0).y;
  clip_to(canvas, area);
  for (size_t g = 0; g < groups.size(); ++g) {
    const size_t n = members[g].size();
    for (size_t k = 0; k < n; ++k) {
      const Bar& bar = *members[g][k];
      if (!std::isfinite(bar.value)) continue;
      const double centre = static_cast<double>(g) + 0.5 +
                            (static_cast<double>(k) - (static_cast<double>(n) - 1.0) / 2.0) * bar_w;
      const int x0 = round_px(area.px(centre - bar_w * kBarShare / 2));
      const int x1 = std::max(x0, round_px(area.px(centre + bar_w * kBarShare / 2)) - 1);
      canvas.fill_rect({x0, zero_y}, {x1, area.to_pixel(0.0, bar.value).y}, bar.color);
      if (!std::isfinite(bar.lo) || !std::isfinite(bar.hi) || bar.lo == bar.hi) continue;
      const int cx = round_px(area.px(centre));
      const int y_lo = area.to_pixel(0.0, bar.lo).y;
      const int y_hi = area.to_pixel(0.0, bar.hi).y;
      const int cap = std::max(2, (x1 - x0) / 4);
      canvas.line({cx, y_lo}, {cx, y_hi}, kWhiskerColor, style.scale + 1);
      canvas.line({cx - cap, y_lo}, {cx + cap, y_lo}, kWhiskerColor, style.scale + 1);
      canvas.line({cx - cap, y_hi}, {cx + cap, y_hi}, kWhiskerColor, style.scale + 1);
    }
  }
  canvas.clear_clip();
  if (area.y_min < 0.0) canvas.line({area.left, zero_y}, {area.right, zero_y}, kBlack);

  const double slot_px = (area.right - area.left) / area.x_max;
  for (size_t g = 0; g < groups.size(); ++g) {
    const std::string label =
        fit_text(groups[g], static_cast<int>(slot_px) - style.gap, style.scale);
    const Size size = Canvas::text_size(label, style.scale);
    const int cx = round_px(area.px(static_cast<double>(g) + 0.5));
    canvas.text({cx - size.width / 2, area.bottom + style.tick_len + style.gap}, label, kBlack,
                style.scale);
  }
  draw_labels(canvas, area, title, "", y_label, style);
  draw_legend(canvas, {area.right + style.pad, area.top}, legend, style);
  return {std::move(canvas), area};
}

void bar_chart(const std::string& path, const std::string& title, const std::string& y_label,
               const std::vector<Bar>& bars, int width, int height) {
  render_bar_chart(title, y_label, bars, width, height).canvas.save_png(path);
}

// ---------------------------------------------------------------------------------------------
// top view

Chart render_top_view(const std::string& title, double xmin, double ymin, double xmax, double ymax,
                      const std::vector<TopViewBox>& obstacles, const std::vector<Path2>& paths,
                      std::optional<std::pair<double, double>> start,
                      std::optional<std::pair<double, double>> goal, double goal_radius_m,
                      int pixels_per_m, GoalMark goal_mark) {
  if (!(std::isfinite(xmin) && std::isfinite(xmax) && std::isfinite(ymin) && std::isfinite(ymax) &&
        xmin < xmax && ymin < ymax))
    throw std::invalid_argument(
        fmt::format("top view window [{}, {}] x [{}, {}] m is empty", xmin, xmax, ymin, ymax));
  if (pixels_per_m < 1)
    throw std::invalid_argument(
        fmt::format("top view scale {} pixels_per_m must be positive", pixels_per_m));
  const double plot_w_px = (xmax - xmin) * pixels_per_m;
  const double plot_h_px = (ymax - ymin) * pixels_per_m;
  if (plot_w_px > Canvas::kMaxSide || plot_h_px > Canvas::kMaxSide)
    throw std::invalid_argument(
        fmt::format("top view of {} x {} m at {} pixels_per_m exceeds {} pixels on a side",
                    xmax - xmin, ymax - ymin, pixels_per_m, Canvas::kMaxSide));
  const int plot_w = std::max(1, round_px(plot_w_px));
  const int plot_h = std::max(1, round_px(plot_h_px));
  const Style style = style_for(std::min(plot_w, plot_h));

  // about one tick every kTickSpacingPx, only those inside the window
  constexpr int kTickSpacingPx = 80;
  const auto ticks_within = [&](double lo, double hi, int length_px) {
    Ticks t = nice_ticks(lo, hi, std::max(2, length_px / (kTickSpacingPx * style.scale)));
    std::erase_if(t.values, [&](double v) { return !inside(v, lo, hi); });
    return t;
  };
  const Ticks x_ticks = ticks_within(xmin, xmax, plot_w);
  const Ticks y_ticks = ticks_within(ymin, ymax, plot_h);

  std::vector<LegendEntry> legend;
  for (const Path2& p : paths)
    if (!p.label.empty()) legend.push_back({p.label, p.color, Swatch::kLine});
  if (start.has_value()) legend.push_back({"start", kStartColor, Swatch::kDot});
  if (goal.has_value()) {
    legend.push_back(goal_mark == GoalMark::kFinishLine
                         ? LegendEntry{"finish line", kGoalColor, Swatch::kLine}
                         : LegendEntry{"goal", kGoalColor, Swatch::kRing});
  }

  // the scale bar: the longest nice length that fits scale_bar_max_px
  const int scale_bar_max_px = 100 * style.scale;
  const double bar_m = nice_length_at_most(static_cast<double>(scale_bar_max_px) / pixels_per_m);
  const int bar_px = std::max(1, round_px(bar_m * pixels_per_m));
  const std::string bar_label = format_tick(bar_m, bar_m) + " m";

  // legend labels are cut against the plot width, as the canvas width is not known yet
  legend = fitted(std::move(legend), std::max(plot_w, 400 * style.scale), style);
  const Size legend_box = legend_size(legend, style);
  const int column_w = std::max(
      {legend_box.width, bar_px + 2 * style.gap, Canvas::text_size(bar_label, style.scale).width});
  const Margins margins =
      margins_for(style, !title.empty(), true, true,
                  widest_label(y_ticks.values, y_ticks.step, style.scale), column_w);
  const int width = margins.left + plot_w + 1 + margins.right;
  // the right column: legend, then the scale bar with its label under it
  const int bar_y_offset = legend_box.height + style.pad + style.glyph_h();
  const int column_h = bar_y_offset + style.tick_len + style.gap + style.glyph_h() + style.pad;
  const int height = margins.top + std::max(plot_h + 1 + margins.bottom, column_h);
  if (width > Canvas::kMaxSide || height > Canvas::kMaxSide)
    throw std::invalid_argument(fmt::format("top view would be {}x{} pixels, over {} on a side",
                                            width, height, Canvas::kMaxSide));
  Canvas canvas(width, height);
  PlotArea area;
  area.left = margins.left;
  area.top = margins.top;
  area.right = margins.left + plot_w;
  area.bottom = margins.top + plot_h;
  area.x_min = xmin;
  area.x_max = xmax;
  area.y_min = ymin;
  area.y_max = ymax;

  draw_grid_and_ticks(canvas, area, &x_ticks, y_ticks, style);
  clip_to(canvas, area);
  // a box's corners in its own frame, in units of its half extents
  constexpr std::array<std::pair<double, double>, 4> kBoxCorners{
      {{1.0, 1.0}, {-1.0, 1.0}, {-1.0, -1.0}, {1.0, -1.0}}};
  for (const TopViewBox& box : obstacles) {
    if (!(std::isfinite(box.cx) && std::isfinite(box.cy) && std::isfinite(box.sx) &&
          std::isfinite(box.sy) && std::isfinite(box.yaw)))
      continue;
    const double c = std::cos(box.yaw);
    const double s = std::sin(box.yaw);
    std::vector<std::pair<double, double>> corners;
    for (const auto& [u, v] : kBoxCorners) {
      const double bx = u * box.sx / 2;
      const double by = v * box.sy / 2;
      corners.emplace_back(area.px(box.cx + c * bx - s * by), area.py(box.cy + s * bx + c * by));
    }
    canvas.fill_polygon(corners, box.color);
    std::vector<Pixel> outline;
    for (const auto& [x, y] : corners) outline.push_back({round_px(x), round_px(y)});
    outline.push_back(outline.front());
    canvas.polyline(outline, darker(box.color));
  }
  if (goal.has_value()) {
    const Pixel g = area.to_pixel(goal->first, goal->second);
    const double r_m = std::isfinite(goal_radius_m) ? std::max(goal_radius_m, 0.0) : 0.0;
    if (goal_mark == GoalMark::kFinishLine) {
      // across the way from the start (along y without one)
      double ux = 0.0;
      double uy = 1.0;
      if (start.has_value()) {
        const double dx = goal->first - start->first;
        const double dy = goal->second - start->second;
        if (const double n = std::hypot(dx, dy); n > 0.0) {
          ux = -dy / n;
          uy = dx / n;
        }
      }
      canvas.line(area.to_pixel(goal->first + ux * r_m, goal->second + uy * r_m),
                  area.to_pixel(goal->first - ux * r_m, goal->second - uy * r_m), kGoalColor,
                  style.line_width);
    } else {
      canvas.circle(g, std::max(style.dot_radius, round_px(r_m * pixels_per_m)), kGoalColor,
                    style.line_width);
    }
    const int arm = 2 * style.dot_radius;
    canvas.line({g.x - arm, g.y}, {g.x + arm, g.y}, kGoalColor);
    canvas.line({g.x, g.y - arm}, {g.x, g.y + arm}, kGoalColor);
  }
  for (const Path2& p : paths) {
    draw_runs(
        canvas, p.xy.size(),
        [&](size_t i) -> std::optional<Pixel> {
          const auto& [x, y] = p.xy[i];
          if (!std::isfinite(x) || !std::isfinite(y)) return std::nullopt;
          return area.to_pixel(x, y);
        },
        p.color, style);
  }
  if (start.has_value()) {
    const Pixel s = area.to_pixel(start->first, start->second);
    canvas.fill_circle(s, 2 * style.dot_radius, kBlack);
    canvas.fill_circle(s, 2 * style.dot_radius - 1, kStartColor);
  }
  canvas.clear_clip();
  draw_frame(canvas, area);
  draw_labels(canvas, area, title, "x [m]", "y [m]", style);

  const int column_x = area.right + style.pad;
  draw_legend(canvas, {column_x, area.top}, legend, style);
  const int bar_y = area.top + bar_y_offset;
  const Pixel bar_a{column_x + style.gap, bar_y};
  const Pixel bar_b{bar_a.x + bar_px - 1, bar_y};
  canvas.line(bar_a, bar_b, kBlack, style.line_width + 1);
  canvas.line({bar_a.x, bar_y - style.tick_len}, {bar_a.x, bar_y + style.tick_len}, kBlack);
  canvas.line({bar_b.x, bar_y - style.tick_len}, {bar_b.x, bar_y + style.tick_len}, kBlack);
  const Size label_size = Canvas::text_size(bar_label, style.scale);
  canvas.text({(bar_a.x + bar_b.x - label_size.width) / 2, bar_y + style.tick_len + style.gap},
              bar_label, kBlack, style.scale);
  return {std::move(canvas), area};
}

void top_view(const std::string& path, const std::string& title, double xmin, double ymin,
              double xmax, double ymax, const std::vector<TopViewBox>& obstacles,
              const std::vector<Path2>& paths, std::optional<std::pair<double, double>> start,
              std::optional<std::pair<double, double>> goal, double goal_radius_m, int pixels_per_m,
              GoalMark goal_mark) {
  render_top_view(title, xmin, ymin, xmax, ymax, obstacles, paths, start, goal, goal_radius_m,
                  pixels_per_m, goal_mark)
      .canvas.save_png(path);
}

}  // namespace quadnav::orchestrator::plot

#include "quadnav/orchestrator/progress.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>

#include <fmt/format.h>

namespace quadnav::orchestrator {

ProgressBar::ProgressBar(std::FILE* out) : out_(out), tty_(isatty(fileno(out)) != 0) {}

void ProgressBar::begin(const std::string& label, long total, long already) {
  if (open_line_) finish();
  label_ = label;
  total_ = std::max(1L, total);
  already_ = std::clamp(already, 0L, total_);
  done_ = already_;
  start_ = last_draw_ = std::chrono::steady_clock::now();
  last_decile_ = -1;
}

std::string ProgressBar::format_duration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  if (s < 60) return fmt::format("{:.0f} s", s);
  if (s < 3600)
    return fmt::format("{} min {:02d} s", static_cast<int>(s / 60), static_cast<int>(s) % 60);
  return fmt::format("{} h {:02d} min", static_cast<int>(s / 3600), static_cast<int>(s / 60) % 60);
}

void ProgressBar::update(long done, const std::string& note) {
  done_ = std::clamp(done, 0L, total_);
  const auto now = std::chrono::steady_clock::now();
  if (tty_) {
    if (now - last_draw_ < std::chrono::milliseconds(200) && done_ < total_) return;
  } else {
    const int decile = static_cast<int>(10 * done_ / total_);
    if (decile == last_decile_ && now - last_draw_ < std::chrono::seconds(30)) return;
    last_decile_ = decile;
  }
  last_draw_ = now;
  draw(false, note);
}

void ProgressBar::finish(const std::string& note) {
  draw(true, note);
  open_line_ = false;
}

void ProgressBar::draw(bool final_line, const std::string& note) {
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double frac = static_cast<double>(done_) / static_cast<double>(total_);
  // the rate of this phase's own work: what a resumed run found done took no time here
  const long fresh = done_ - already_;
  const double eta =
      fresh > 0 ? elapsed * static_cast<double>(total_ - done_) / static_cast<double>(fresh) : NAN;
  constexpr int kWidth = 24;
  const int filled = static_cast<int>(frac * kWidth);
  const std::string bar = std::string(filled, '#') + std::string(kWidth - filled, '.');
  const std::string tail = final_line ? fmt::format("done in {}", format_duration(elapsed))
                                      : fmt::format("ETA {}", format_duration(eta));
  const std::string text =
      fmt::format("{} [{}] {}/{} {} {}", label_, bar, done_, total_, tail, note);
  if (tty_) {
    std::fprintf(out_, "\r\033[K%s%s", text.c_str(), final_line ? "\n" : "");
    open_line_ = !final_line;
  } else {
    std::fprintf(out_, "%s\n", text.c_str());
  }
  std::fflush(out_);
}

}  // namespace quadnav::orchestrator

#pragma once
// A progress bar with rate and ETA for long commands (training, benchmarks), on stderr.

#include <chrono>
#include <cstdio>
#include <string>

namespace quadnav::orchestrator {

/// Draws `label [#####.....] done/total  rate  ETA` on one terminal line, at most 5 times a
/// second; when stderr is not a terminal (CI, a log file) it prints a plain line every 10% or
/// 30 s instead, so logs stay readable.
class ProgressBar final {
 public:
  explicit ProgressBar(std::FILE* out = stderr);
  /// Starts a new phase; the rate and ETA restart with it. `already` of `total` were done
  /// before it (a resumed run): they fill the bar but do not count towards the rate.
  void begin(const std::string& label, long total, long already = 0);
  void update(long done, const std::string& note = {});
  /// Ends the phase's line.
  void finish(const std::string& note = {});

  static std::string format_duration(double seconds);  ///< "42 s", "3 min 05 s", "2 h 10 min"

 private:
  void draw(bool final_line, const std::string& note);

  std::FILE* out_;
  bool tty_;
  std::string label_;
  long total_ = 0;
  long done_ = 0;
  long already_ = 0;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
  int last_decile_ = -1;
  bool open_line_ = false;
};

}  // namespace quadnav::orchestrator

#include "quadnav/controller/gait.hpp"

#include <cmath>
#include <stdexcept>

namespace quadnav::controller {

GaitPattern GaitPattern::trot(double period_s, double duty) {
  GaitPattern g;
  g.name = "trot";
  g.period_s = period_s;
  g.duty = duty;
  g.offsets = {0.0, 0.5, 0.5, 0.0};
  return g;
}

GaitPattern GaitPattern::stand() {
  GaitPattern g;
  g.name = "stand";
  g.duty = 1.0;
  g.offsets = {0.0, 0.0, 0.0, 0.0};
  return g;
}

GaitScheduler::GaitScheduler(GaitPattern pattern) { set_pattern(pattern); }

void GaitScheduler::set_pattern(const GaitPattern& pattern) {
  if (!(pattern.period_s > 0.0) || !(pattern.duty > 0.0 && pattern.duty <= 1.0)) {
    throw std::invalid_argument("gait '" + pattern.name +
                                "': period must be positive and duty in (0, 1]");
  }
  pattern_ = pattern;
}

std::array<LegPhase, kLegs> GaitScheduler::phases_at(double t_s) const {
  std::array<LegPhase, kLegs> out;
  const double period = pattern_.period_s;
  for (int leg = 0; leg < kLegs; ++leg) {
    LegPhase& p = out[leg];
    if (pattern_.duty >= 1.0) {
      p.stance = true;
      p.progress = 0.5;
      p.remaining_s = period;
      continue;
    }
    double phase = std::fmod(t_s / period - pattern_.offsets[leg], 1.0);
    if (phase < 0.0) phase += 1.0;
    if (phase < pattern_.duty) {
      p.stance = true;
      p.progress = phase / pattern_.duty;
      p.remaining_s = (pattern_.duty - phase) * period;
    } else {
      p.stance = false;
      p.progress = (phase - pattern_.duty) / (1.0 - pattern_.duty);
      p.remaining_s = (1.0 - phase) * period;
    }
  }
  return out;
}

std::vector<std::array<bool, kLegs>> GaitScheduler::contact_schedule(int steps, double dt_s) const {
  std::vector<std::array<bool, kLegs>> out(static_cast<size_t>(steps));
  for (int k = 0; k < steps; ++k) {
    const auto phases = phases_at(time_s_ + k * dt_s);
    for (int leg = 0; leg < kLegs; ++leg) out[k][leg] = phases[leg].stance;
  }
  return out;
}

}  // namespace quadnav::controller

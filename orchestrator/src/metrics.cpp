#include "quadnav/orchestrator/metrics.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <tuple>
#include <utility>

namespace quadnav::orchestrator {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr Interval kNoEstimate{kNaN, kNaN, kNaN};

// cell_metrics() over records held elsewhere, so aggregate() need not copy them
CellMetrics metrics_of(const std::vector<const records::EpisodeRecord*>& cell) {
  CellMetrics out;
  int successes = 0;
  int crashes = 0;
  std::vector<double> spls;
  std::vector<std::pair<double, double>> collisions_steps;  // per measured episode
  for (const records::EpisodeRecord* r : cell) {
    if (r->outcome() == kOutcomeFailed) {
      ++out.failed;
      continue;
    }
    ++out.episodes;
    const bool success = r->outcome() == kOutcomeSuccess;
    if (success) ++successes;
    if (r->outcome() == kOutcomeCrash) ++crashes;
    try {
      spls.push_back(spl(success, r->geodesic_m(), r->path_m()));
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(fmt::format("episode {} (policy '{}', scene type '{}'): {}",
                                              r->episode(), r->policy(), r->scene_type(),
                                              e.what()));
    }
    out.total_steps += static_cast<int>(r->steps());
    out.total_collisions += static_cast<int>(r->collisions());
    collisions_steps.emplace_back(static_cast<double>(r->collisions()),
                                  static_cast<double>(r->steps()));
  }
  // SPL lies in [0, 1]; the normal approximation's bounds need not
  out.spl = mean_ci95(spls);
  if (std::isfinite(out.spl.lo)) out.spl.lo = std::max(0.0, out.spl.lo);
  if (std::isfinite(out.spl.hi)) out.spl.hi = std::min(1.0, out.spl.hi);
  out.success = proportion_ci95(successes, out.episodes);
  out.crash_rate = proportion_ci95(crashes, out.episodes);
  out.collisions_per_step = ratio_ci95(collisions_steps);
  return out;
}

// a JSON number, or null for what JSON cannot hold
std::string json_number(double x) { return std::isfinite(x) ? fmt::format("{}", x) : "null"; }

std::string json_interval(const Interval& i) {
  return fmt::format("[{}, {}]", json_number(i.lo), json_number(i.hi));
}

}  // namespace

double spl(bool success, double shortest_m, double taken_m) {
  if (!(std::isfinite(shortest_m) && shortest_m > 0.0))
    throw std::invalid_argument(
        fmt::format("spl: shortest path {} m must be a positive length", shortest_m));
  if (!(std::isfinite(taken_m) && taken_m >= 0.0))
    throw std::invalid_argument(
        fmt::format("spl: path taken {} m must be a non-negative length", taken_m));
  if (!success) return 0.0;
  return shortest_m / std::max(taken_m, shortest_m);
}

Interval mean_ci95(const std::vector<double>& samples) {
  if (samples.empty()) return kNoEstimate;
  const auto n = static_cast<double>(samples.size());
  double sum = 0.0;
  for (double x : samples) sum += x;
  const double mean = sum / n;
  if (samples.size() == 1) return {mean, kNaN, kNaN};  // one sample says nothing of the spread
  double squares = 0.0;
  for (double x : samples) squares += (x - mean) * (x - mean);
  const double sd = std::sqrt(squares / (n - 1.0));
  const double half = kZ95 * sd / std::sqrt(n);
  return {mean, mean - half, mean + half};
}

Interval ratio_ci95(const std::vector<std::pair<double, double>>& pairs) {
  double numerator = 0.0;
  double denominator = 0.0;
  for (const auto& [x, y] : pairs) {
    numerator += x;
    denominator += y;
  }
  if (!(denominator > 0.0)) return kNoEstimate;
  const double r = numerator / denominator;
  if (pairs.size() < 2) return {r, kNaN, kNaN};
  // the ratio estimator's variance (delta method): the spread of x_i - r y_i around 0, over
  // the squared mean of y
  const auto n = static_cast<double>(pairs.size());
  double squares = 0.0;
  for (const auto& [x, y] : pairs) squares += (x - r * y) * (x - r * y);
  const double mean_y = denominator / n;
  const double half = kZ95 * std::sqrt(squares / ((n - 1.0) * n)) / mean_y;
  return {r, std::max(0.0, r - half), r + half};
}

Interval proportion_ci95(int successes, int n) {
  if (n < 0 || successes < 0 || successes > n)
    throw std::invalid_argument(
        fmt::format("proportion_ci95: {} successes out of {} is not a proportion", successes, n));
  if (n == 0) return kNoEstimate;
  const double trials = n;
  const double p = successes / trials;
  const double z2 = kZ95 * kZ95;
  const double denominator = 1.0 + z2 / trials;
  const double centre = (p + z2 / (2.0 * trials)) / denominator;
  const double half =
      kZ95 * std::sqrt(p * (1.0 - p) / trials + z2 / (4.0 * trials * trials)) / denominator;
  // at 0 or n successes a bound is exactly 0 or 1; keep rounding from moving it past p or out
  // of [0, 1]
  return {p, std::clamp(centre - half, 0.0, p), std::clamp(centre + half, p, 1.0)};
}

CellMetrics cell_metrics(const std::vector<records::EpisodeRecord>& records) {
  std::vector<const records::EpisodeRecord*> cell;
  cell.reserve(records.size());
  for (const records::EpisodeRecord& r : records) cell.push_back(&r);
  return metrics_of(cell);
}

Results aggregate(const std::vector<records::EpisodeRecord>& records) {
  std::map<std::pair<std::string, std::string>, std::vector<const records::EpisodeRecord*>> cells;
  for (const records::EpisodeRecord& r : records) cells[{r.policy(), r.scene_type()}].push_back(&r);
  Results out;
  for (const auto& [key, cell] : cells) out[key.first][key.second] = metrics_of(cell);
  return out;
}

double sign_test_p(int k, int n) {
  if (n < 0 || k < 0 || k > n) {
    throw std::invalid_argument(fmt::format("sign test: {} of {} is not a split", k, n));
  }
  if (n == 0) return 1.0;
  // P(X <= min(k, n - k)) for X ~ Binomial(n, 1/2), doubled; terms in logs so n can be large
  const int low = std::min(k, n - k);
  double tail = 0.0;
  for (int i = 0; i <= low; ++i) {
    tail += std::exp(std::lgamma(n + 1.0) - std::lgamma(i + 1.0) - std::lgamma(n - i + 1.0) -
                     n * std::log(2.0));
  }
  return std::min(1.0, 2.0 * tail);
}

PairedComparison compare_paired(const std::vector<records::EpisodeRecord>& records,
                                std::string_view a, std::string_view b,
                                std::string_view scene_type) {
  // (episode, scene seed, task) -> success, per policy; later records replace earlier ones.
  // The episode number tells apart the tasks of scene files used more than once (`--scenes`,
  // fewer files than episodes), whose seed and task repeat
  using Task = std::tuple<uint64_t, uint64_t, uint32_t>;
  std::map<Task, bool> of_a;
  std::map<Task, bool> of_b;
  for (const records::EpisodeRecord& r : records) {
    if (r.scene_type() != scene_type || r.outcome() == kOutcomeFailed) continue;
    auto* side = r.policy() == a ? &of_a : r.policy() == b ? &of_b : nullptr;
    if (side != nullptr) {
      (*side)[{r.episode(), r.scene_seed(), r.task()}] = r.outcome() == kOutcomeSuccess;
    }
  }
  PairedComparison out;
  for (const auto& [task, a_won] : of_a) {
    const auto it = of_b.find(task);
    if (it == of_b.end()) continue;
    ++out.tasks;
    out.both += a_won && it->second ? 1 : 0;
    out.only_a += a_won && !it->second ? 1 : 0;
    out.only_b += !a_won && it->second ? 1 : 0;
  }
  out.p_value = sign_test_p(out.only_a, out.only_a + out.only_b);
  return out;
}

std::string json_string(std::string_view text) {
  std::string out = "\"";
  out.reserve(text.size() + 2);
  for (const char c : text) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\t':
        out += "\\t";
        break;
      case '\b':
        out += "\\b";
        break;
      case '\f':
        out += "\\f";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20)
          out += fmt::format("\\u{:04x}", static_cast<unsigned>(static_cast<unsigned char>(c)));
        else
          out += c;
    }
  }
  out += '"';
  return out;
}

std::string results_json(const Results& results, const std::string& suite,
                         const std::string& command) {
  std::string out = "{\n";
  out += fmt::format("  \"suite\": {},\n", json_string(suite));
  out += fmt::format("  \"command\": {},\n", json_string(command));
  out += "  \"policies\": {";
  const char* policy_sep = "\n";
  for (const auto& [policy, cells] : results) {
    out += fmt::format("{}    {}: {{", policy_sep, json_string(policy));
    const char* cell_sep = "\n";
    for (const auto& [scene_type, m] : cells) {
      out += fmt::format("{}      {}: {{\n", cell_sep, json_string(scene_type));
      out += fmt::format("        \"spl\": {}, \"spl_ci95\": {},\n", json_number(m.spl.value),
                         json_interval(m.spl));
      out += fmt::format("        \"success\": {}, \"success_ci95\": {},\n",
                         json_number(m.success.value), json_interval(m.success));
      out += fmt::format("        \"crash_rate\": {}, \"crash_rate_ci95\": {},\n",
                         json_number(m.crash_rate.value), json_interval(m.crash_rate));
      out += fmt::format("        \"collisions\": {}, \"collisions_ci95\": {},\n",
                         json_number(m.collisions_per_step.value),
                         json_interval(m.collisions_per_step));
      out +=
          fmt::format("        \"episodes\": {}, \"failed\": {}\n      }}", m.episodes, m.failed);
      cell_sep = ",\n";
    }
    out += cells.empty() ? "}" : "\n    }";
    policy_sep = ",\n";
  }
  out += results.empty() ? "}\n}\n" : "\n  }\n}\n";
  return out;
}

}  // namespace quadnav::orchestrator

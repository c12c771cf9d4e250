#pragma once
// Benchmark metrics over episode records: SPL, 95% confidence intervals, the summary of one
// (policy, scene type) cell and the results.json they are written as. Pure computation, free of
// DDS and threads.

#include <map>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "records.pb.h"

namespace quadnav::orchestrator {

/// EpisodeRecord::outcome values the metrics read. Any other outcome (a timeout) is an episode
/// that ran and neither succeeded nor crashed; the bench records a fall as a crash.
inline constexpr std::string_view kOutcomeSuccess = "success";
inline constexpr std::string_view kOutcomeCrash = "crash";
/// The orchestrator could not run the episode (a service died, a scene would not load): it says
/// nothing about the policy and is left out of every metric.
inline constexpr std::string_view kOutcomeFailed = "failed";

/// The z of a two-sided 95% interval under the normal approximation.
inline constexpr double kZ95 = 1.96;

/// Success weighted by path length for one episode (Anderson et al. 2018, "On Evaluation of
/// Embodied Navigation Agents"): l / max(p, l) with l the shortest path `shortest_m` and p the
/// path taken `taken_m` when `success`, 0 otherwise. Throws std::invalid_argument when
/// `shortest_m` is not a positive finite length or `taken_m` is negative or not finite.
double spl(bool success, double shortest_m, double taken_m);

/// A point estimate with its 95% confidence interval [lo, hi]; NaN throughout when there is
/// nothing to estimate from.
struct Interval {
  double value = 0.0;
  double lo = 0.0;
  double hi = 0.0;
};

/// The mean of `samples` with the normal-approximation 95% interval mean +- 1.96 s / sqrt(n),
/// s the sample standard deviation (no Student t). No samples: NaN value, lo and hi; one
/// sample: its value, NaN lo and hi (one sample says nothing of the spread).
Interval mean_ci95(const std::vector<double>& samples);

/// The ratio sum(x) / sum(y) of pairs (x, y) with its 95% interval from the ratio estimator's
/// (delta-method) variance, sum((x - r y)^2) / ((n - 1) n mean(y)^2), the lower bound held at
/// 0 for x >= 0. sum(y) = 0: NaN value, lo and hi; one pair: NaN lo and hi.
Interval ratio_ci95(const std::vector<std::pair<double, double>>& pairs);

/// The fraction successes / n with its Wilson score 95% interval (z = 1.96), which stays inside
/// [0, 1] and is not empty at 0 or n successes. n = 0: NaN value, lo and hi. Throws
/// std::invalid_argument unless 0 <= successes <= n.
Interval proportion_ci95(int successes, int n);

/// The metrics of one (policy, scene type) cell of a benchmark table.
struct CellMetrics {
  /// Episodes that ran and are measured; the denominators below. `failed` ones are not in it.
  int episodes = 0;
  /// Episodes the orchestrator could not run (outcome kOutcomeFailed); in no metric.
  int failed = 0;
  /// Mean SPL, recomputed per episode from its outcome, geodesic_m and path_m; the interval
  /// held inside [0, 1].
  Interval spl;
  /// Fraction of episodes with outcome kOutcomeSuccess, Wilson interval.
  Interval success;
  /// Fraction of episodes with outcome kOutcomeCrash, Wilson interval.
  Interval crash_rate;
  /// The pooled ratio total_collisions / total_steps, with ratio_ci95()'s interval over the
  /// measured episodes' (collisions, steps): a long episode weighs as much as its steps, as in
  /// the pooled value. Until 2026-12-24 the half-width came from the unweighted mean of the
  /// per-episode ratios, another estimator, and was up to 15% too narrow. NaN when there are
  /// no steps.
  Interval collisions_per_step;
  /// Sums over the measured episodes.
  int total_steps = 0;
  int total_collisions = 0;
};

/// The metrics of the records of one cell. Records with outcome kOutcomeFailed are counted in
/// `failed` and otherwise ignored. Throws std::invalid_argument naming the episode when a
/// measured record's geodesic_m is not positive or its path_m is negative (spl()).
CellMetrics cell_metrics(const std::vector<records::EpisodeRecord>& records);

/// Cells by policy, then by scene type.
using Results = std::map<std::string, std::map<std::string, CellMetrics>>;

/// cell_metrics() of every (record.policy(), record.scene_type()) group of `records`.
Results aggregate(const std::vector<records::EpisodeRecord>& records);

/// Two policies on the same tasks: every policy of a suite runs the same (scene seed, task)
/// list, so their successes can be compared task by task, which separates two policies with
/// far fewer episodes than their intervals can.
struct PairedComparison {
  int tasks = 0;       ///< tasks both ran (failed episodes left out)
  int both = 0;        ///< tasks both succeeded in
  int only_a = 0;      ///< tasks `a` alone succeeded in
  int only_b = 0;      ///< tasks `b` alone succeeded in
  double p_value = 1;  ///< the exact two-sided sign test on only_a against only_b
};

/// Pairs the records of policies `a` and `b` of `scene_type` by (scene seed, task); a task run
/// more than once by a policy counts its last record.
PairedComparison compare_paired(const std::vector<records::EpisodeRecord>& records,
                                std::string_view a, std::string_view b,
                                std::string_view scene_type);

/// The two-sided exact sign test (binomial, p = 1/2) of `k` against `n - k`: the chance of a
/// split at least that uneven. 1 for n = 0. Throws std::invalid_argument unless 0 <= k <= n.
double sign_test_p(int k, int n);

/// A JSON string literal of `text`, quotes included: ", \ and control characters escaped, other
/// bytes (UTF-8) as they are.
std::string json_string(std::string_view text);

/// The results as JSON:
///
///   {"suite": ..., "command": ...,
///    "policies": {"<policy>": {"<scene type>": {"spl": x, "spl_ci95": [lo, hi],
///        "success": x, "success_ci95": [lo, hi], "crash_rate": x, "crash_rate_ci95": [lo, hi],
///        "collisions": x, "collisions_ci95": [lo, hi], "episodes": n, "failed": k}}}}
///
/// with "collisions" the collisions per step, keys in Results order and non-finite numbers
/// written as null. Numbers round-trip (shortest form that reads back to the same double).
std::string results_json(const Results& results, const std::string& suite,
                         const std::string& command);

}  // namespace quadnav::orchestrator

#pragma once
// The benchmark report: results.json, a report.md with tables laid out like the paper's (our
// numbers beside the paper's) and PNG charts of the metrics and of trajectories. Pure
// computation and files, free of DDS.

#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "quadnav/orchestrator/metrics.hpp"
#include "quadnav/orchestrator/plot.hpp"
#include "quadnav/sim/scene.hpp"
#include "records.pb.h"

namespace quadnav::orchestrator {

/// A metric of CellMetrics a table column shows.
enum class Metric { kSpl, kSuccess, kCrashRate, kCollisions };

/// The interval of `metric` in `cell`.
const Interval& metric_of(const CellMetrics& cell, Metric metric);

/// One column of a report table.
struct TableColumn {
  std::string heading;  ///< "SPL", "Static Success"
  Metric metric = Metric::kSuccess;
  /// The scene type the column reads; empty: the row's.
  std::string scene_type;
};

/// One row of the paper's table.
struct PaperRow {
  /// The scene type of the row; empty when the columns name it (Table 4).
  std::string scene_type;
  std::string policy;
  /// The paper's number per column, NaN where our copy of the paper gives none.
  std::vector<double> values;
};

/// How a suite's table is laid out, with the paper's numbers where it has them.
struct PaperTable {
  std::string suite;  ///< "table2", "table3", "table4", "ablation-cameras"
  std::string title;
  std::vector<TableColumn> columns;
  /// Scene types of rows, in the paper's order; empty when the columns name them.
  std::vector<std::string> scene_types;
  /// Policies in the paper's order.
  std::vector<std::string> policies;
  /// The paper's rows; empty when it gives no numbers.
  std::vector<PaperRow> paper;
  /// Said under the table, e.g. where the paper's numbers are when the table has none.
  std::string note;
};

/// The paper's tables (Ren et al. 2023): Table 2 (static targets), Table 3 (dynamic targets),
/// Table 4 (foothold policy trained on n samples) and the Fig. 7 camera ablation, which has no
/// numbers.
const std::vector<PaperTable>& paper_tables();

/// The table of `suite`, or nullptr for a suite the paper has no table for.
const PaperTable* paper_table(std::string_view suite);

/// The paper's number for (scene type, policy, column) of `table`; NaN when it has none.
double paper_value(const PaperTable& table, std::string_view scene_type, std::string_view policy,
                   size_t column);

/// What a report is made of.
struct ReportInput {
  std::string suite;
  /// The command line that reruns the benchmark.
  std::string command;
  std::string date_utc;
  Results results;
  /// The records the results came from, for trajectory plots.
  std::vector<records::EpisodeRecord> episodes;
  std::string out_dir;
  /// Remarks listed at the end of report.md as "key: value".
  std::map<std::string, std::string> notes;
  /// The scene an episode ran in, for the trajectory plots; nothing (or no callback) skips
  /// the plot of that scene type.
  std::function<std::optional<sim::Scene>(const records::EpisodeRecord&)> scene_of;
};

/// Where a collision touched the robot, by its URDF link: a foot ("*_foot", the toe sphere),
/// the trunk ("trunk"), or the rest of a leg (abad link, thigh, shank).
enum class BodyPart { kFoot, kLeg, kTrunk };
BodyPart body_part(std::string_view link);

struct BodyPartCounts {
  uint32_t feet = 0;
  uint32_t legs = 0;
  uint32_t trunk = 0;
};

/// A record's collisions by body part; nothing when its links do not account for every
/// collision (a record written before they were kept).
std::optional<BodyPartCounts> collisions_by_part(const records::EpisodeRecord& r);

/// One line per record: episode, policy, scene_type, scene_seed, task, outcome, reason, spl,
/// geodesic_m, path_m, steps, collisions, falls, duration_s, wall_s, worker, attempt,
/// collisions_feet, collisions_legs, collisions_trunk (the last three empty for a record
/// without its collisions' links), after a header naming them. Text fields are quoted when
/// they hold a comma, quote or line break.
std::string episodes_csv(const std::vector<records::EpisodeRecord>& episodes);

/// How each worker of a run did, for the end of `quadnav bench`: "workers: 0: 186 episodes at
/// 21.3 sim s per wall s; 1: 214 at 20.9" (sim time over wall time of its episodes that ran,
/// failed ones left out), then a warning line for each worker under half the median rate of
/// the others, naming `out_dir`/workers/K where its services' logs are: a worker set that
/// crawls (its services waiting out a timeout at every frame, say) shows there. Empty without
/// records.
std::string worker_summary(const std::vector<records::EpisodeRecord>& records,
                           const std::string& out_dir);

/// Writes into `input.out_dir` (created when missing):
///   results.json              results_json()
///   report.md                 title, date, the command to rerun, the suite's table laid out
///                             like the paper's with "ours +- half the 95% interval (paper)"
///                             per cell (a table of every metric for a suite the paper has no
///                             table for), the episodes and failed counts per cell, each
///                             policy paired with the reference (base-nav, else the first) by
///                             task (compare_paired), the notes and links to the plots
///   episodes.csv              episodes_csv(): one row per episode, for analyses of one's own
///   metrics.png               success and SPL (and crash rate for table3) per scene type,
///                             one bar per policy with its 95% whisker
///   trajectories_<type>.png   per scene type, a top view of the first (scene seed, task) that
///                             every policy of that type ran, one COM path per policy
/// Throws std::runtime_error naming the path that could not be written.
void write_report(const ReportInput& input);

/// A PNG top view of `scene` (walls, furniture, small objects at their start positions) with
/// `paths` over it, the start as a dot and the goal marked as `goal_mark` says, at the success
/// radius; the window fits the scene and the paths. Throws std::runtime_error naming `path` on
/// failure.
void write_scene_top_view(const std::filesystem::path& path, const std::string& title,
                          const sim::Scene& scene, const std::vector<plot::Path2>& paths,
                          std::pair<double, double> start, std::pair<double, double> goal,
                          plot::GoalMark goal_mark = plot::GoalMark::kCircle);

}  // namespace quadnav::orchestrator

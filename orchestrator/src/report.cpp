#include "quadnav/orchestrator/report.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <stdexcept>
#include <system_error>
#include <utility>

#include "quadnav/orchestrator/plot.hpp"
#include "quadnav/perception/nav_env.hpp"

namespace quadnav::orchestrator {
namespace {

namespace fs = std::filesystem;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// obstacle colours of the trajectory plots
constexpr plot::Rgb kWallColor{70, 70, 70};
constexpr plot::Rgb kFurnitureColor{150, 150, 150};
constexpr plot::Rgb kYcbColor{240, 140, 30};
// the top view spans about this many pixels along its longer side
constexpr double kTopViewSidePx = 800.0;
constexpr double kTopViewMarginM = 0.3;

std::vector<PaperTable> make_paper_tables() {
  const std::vector<std::string> obstacles{"static", "dynamic"};
  const std::vector<std::string> baselines{"base-nav", "heuristic", "rl", "ours"};
  std::vector<PaperTable> tables;

  tables.push_back({
      .suite = "table2",
      .title = "Table 2: navigation to static targets",
      .columns = {{"SPL", Metric::kSpl, ""},
                  {"Success", Metric::kSuccess, ""},
                  {"Collisions", Metric::kCollisions, ""}},
      .scene_types = obstacles,
      .policies = baselines,
      .paper = {{"static", "base-nav", {0.27, 0.29, 0.63}},
                {"static", "heuristic", {0.64, 0.71, 0.39}},
                {"static", "rl", {0.41, 0.47, 0.44}},
                {"static", "ours", {0.65, 0.72, 0.35}},
                {"dynamic", "base-nav", {0.26, 0.28, 0.63}},
                {"dynamic", "heuristic", {0.45, 0.50, 0.51}},
                {"dynamic", "rl", {0.45, 0.49, 0.48}},
                {"dynamic", "ours", {0.57, 0.65, 0.39}}},
      .note = {},
  });

  tables.push_back({
      .suite = "table3",
      .title = "Table 3: navigation to dynamic targets",
      .columns = {{"Success", Metric::kSuccess, ""},
                  {"Crashes", Metric::kCrashRate, ""},
                  {"Collisions", Metric::kCollisions, ""}},
      .scene_types = obstacles,
      .policies = baselines,
      .paper = {{"static", "base-nav", {0.25, 0.57, 0.63}},
                {"static", "heuristic", {0.59, 0.21, 0.41}},
                {"static", "rl", {0.42, 0.49, 0.46}},
                {"static", "ours", {0.62, 0.20, 0.38}},
                {"dynamic", "base-nav", {0.29, 0.56, 0.6}},
                {"dynamic", "heuristic", {0.45, 0.39, 0.46}},
                {"dynamic", "rl", {0.42, 0.51, 0.50}},
                {"dynamic", "ours", {0.54, 0.34, 0.41}}},
      .note = {},
  });

  tables.push_back({
      .suite = "table4",
      .title = "Table 4: foothold policy trained on the first n samples",
      .columns = {{"Static Success", Metric::kSuccess, "static"},
                  {"Static Collisions", Metric::kCollisions, "static"},
                  {"Dynamic Success", Metric::kSuccess, "dynamic"},
                  {"Dynamic Collisions", Metric::kCollisions, "dynamic"}},
      .scene_types = {},
      .policies = {"n100", "n300", "n500", "n900", "n1500"},
      .paper = {{"", "n100", {0.19, 0.66, 0.19, 0.59}},
                {"", "n300", {0.19, 0.62, 0.26, 0.55}},
                {"", "n500", {0.50, 0.41, 0.56, 0.29}},
                {"", "n900", {0.79, 0.26, 0.80, 0.18}},
                {"", "n1500", {0.75, 0.27, 0.79, 0.21}}},
      .note = {},
  });

  tables.push_back({
      .suite = "ablation-cameras",
      .title = "Fig. 7: camera ablation",
      .columns = {{"SPL", Metric::kSpl, ""},
                  {"Success", Metric::kSuccess, ""},
                  {"Collisions", Metric::kCollisions, ""}},
      .scene_types = obstacles,
      .policies = {"front-only", "foothold-front"},
      .paper = {},
      .note = "The paper gives the camera ablation only as a bar chart (Fig. 7), without "
              "numbers, so there is nothing to print beside ours.",
  });
  return tables;
}

// the table of a suite the paper has no table for: every metric, rows per scene type
PaperTable generic_table(const std::string& suite) {
  return {
      .suite = suite,
      .title = fmt::format("Suite {}", suite),
      .columns = {{"SPL", Metric::kSpl, ""},
                  {"Success", Metric::kSuccess, ""},
                  {"Crashes", Metric::kCrashRate, ""},
                  {"Collisions", Metric::kCollisions, ""}},
      .scene_types = {},
      .policies = {},
      .paper = {},
      .note = "The paper has no table for this suite.",
  };
}

const CellMetrics* find_cell(const Results& results, const std::string& policy,
                             const std::string& scene_type) {
  const auto p = results.find(policy);
  if (p == results.end()) return nullptr;
  const auto c = p->second.find(scene_type);
  return c == p->second.end() ? nullptr : &c->second;
}

void append_unique(std::vector<std::string>& list, const std::string& item) {
  if (std::find(list.begin(), list.end(), item) == list.end()) list.push_back(item);
}

// the table's policies that have results, in its order, then any others in Results order
std::vector<std::string> policy_order(const PaperTable& table, const Results& results) {
  std::vector<std::string> out;
  for (const std::string& p : table.policies)
    if (results.contains(p)) out.push_back(p);
  for (const auto& [policy, cells] : results) append_unique(out, policy);
  return out;
}

// the scene types that have results: the table's rows, then its columns', then any others
std::vector<std::string> scene_order(const PaperTable& table, const Results& results) {
  std::vector<std::string> wanted = table.scene_types;
  for (const TableColumn& c : table.columns)
    if (!c.scene_type.empty()) append_unique(wanted, c.scene_type);
  for (const auto& [policy, cells] : results)
    for (const auto& [scene_type, cell] : cells) append_unique(wanted, scene_type);
  std::vector<std::string> out;
  for (const std::string& s : wanted) {
    const bool present = std::any_of(results.begin(), results.end(),
                                     [&](const auto& entry) { return entry.second.contains(s); });
    if (present) out.push_back(s);
  }
  return out;
}

// one measured cell: "0.62 [0.54, 0.69]", then " (0.65)" with the paper's value when the table
// has any. The interval's ends, not "± half its width": Wilson intervals are not symmetric
// (9 of 10 is [0.60, 0.98]), and those held inside [0, 1] or above 0 are cut on one side.
// Collisions per step take three decimals: at two, 0.032 and 0.028 both read 0.03
std::string cell_text(const CellMetrics* cell, Metric metric, bool with_paper, double paper) {
  const int digits = metric == Metric::kCollisions ? 3 : 2;
  std::string out = "not run";
  if (cell != nullptr) {
    const Interval& i = metric_of(*cell, metric);
    if (!std::isfinite(i.value))
      out = "n/a";
    else if (std::isfinite(i.lo) && std::isfinite(i.hi))
      out = fmt::format("{:.{}f} [{:.{}f}, {:.{}f}]", i.value, digits, i.lo, digits, i.hi, digits);
    else
      out = fmt::format("{:.{}f}", i.value, digits);
  }
  if (with_paper) {
    out += std::isfinite(paper) ? fmt::format(" ({:.2f})", paper) : " (n/a)";  // as printed
  }
  return out;
}

std::string table_markdown(const PaperTable& table, const Results& results) {
  const bool rows_by_scene = std::any_of(table.columns.begin(), table.columns.end(),
                                         [](const TableColumn& c) { return c.scene_type.empty(); });
  const bool with_paper = !table.paper.empty();
  const std::vector<std::string> policies = policy_order(table, results);

  std::string out = fmt::format("## {}\n\n", table.title);
  out += rows_by_scene ? "| Obstacles | Policy |" : "| Policy |";
  std::string rule = rows_by_scene ? "|---|---|" : "|---|";
  for (const TableColumn& c : table.columns) {
    out += fmt::format(" {} |", c.heading);
    rule += "---|";
  }
  out += "\n" + rule + "\n";

  const auto row = [&](const std::string& scene_type, const std::string& policy) {
    std::string line = scene_type.empty() ? fmt::format("| {} |", policy)
                                          : fmt::format("| {} | {} |", scene_type, policy);
    for (size_t c = 0; c < table.columns.size(); ++c) {
      const TableColumn& column = table.columns[c];
      const std::string& cell_scene = column.scene_type.empty() ? scene_type : column.scene_type;
      line +=
          fmt::format(" {} |", cell_text(find_cell(results, policy, cell_scene), column.metric,
                                         with_paper, paper_value(table, scene_type, policy, c)));
    }
    return line + "\n";
  };
  if (rows_by_scene) {
    for (const std::string& scene_type : scene_order(table, results))
      for (const std::string& policy : policies)
        if (find_cell(results, policy, scene_type) != nullptr) out += row(scene_type, policy);
  } else {
    for (const std::string& policy : policies) out += row("", policy);
  }

  out += with_paper
             ? "\nEach cell: this run's value [its 95% confidence interval], the paper's "
               "value in parentheses. The paper counts collision points per step, quadnav the "
               "starts of contact per step (docs/benchmark.md), so only the collisions' trends "
               "compare with the paper's.\n"
             : "\nEach cell: this run's value [its 95% confidence interval].\n";
  out +=
      "Success and crash rates are fractions of the episodes run, with Wilson intervals; SPL is "
      "the mean over episodes (normal approximation, held inside [0, 1]); Collisions are "
      "collisions per step pooled over the cell, the interval the ratio estimator's (each "
      "episode weighed by its steps). A cell of one episode has no interval.\n";
  if (!table.note.empty()) out += "\n" + table.note + "\n";
  return out;
}

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream file(path, std::ios::binary | std::ios::trunc);
  if (!file) throw std::runtime_error(fmt::format("cannot open {} for writing", path.string()));
  file << text;
  file.close();
  if (!file) throw std::runtime_error(fmt::format("cannot write {}", path.string()));
}

// runs a plot call, turning what it refuses into an error that names the file
template <class Draw>
void draw_plot(const fs::path& path, Draw&& draw) {
  try {
    draw();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(fmt::format("cannot draw {}: {}", path.string(), e.what()));
  }
}

std::string metric_label(Metric metric) {
  switch (metric) {
    case Metric::kSpl:
      return "SPL";
    case Metric::kSuccess:
      return "success";
    case Metric::kCrashRate:
      return "crash rate";
    case Metric::kCollisions:
      return "collisions/step";
  }
  return "?";
}

// returns the file name written
std::string write_metrics_plot(const PaperTable& table, const Results& results,
                               const fs::path& dir) {
  // SPL for static targets only, as the paper gives it: a target that moves (table3) leaves
  // SPL measured against the first target's way, and table4's straight path has no way to choose
  std::vector<Metric> metrics{Metric::kSuccess};
  if (table.suite != "table3" && table.suite != "table4") metrics.push_back(Metric::kSpl);
  if (table.suite == "table3") metrics.push_back(Metric::kCrashRate);
  const std::vector<std::string> policies = policy_order(table, results);
  const std::vector<std::string> scenes = scene_order(table, results);

  std::vector<plot::Bar> bars;
  for (const std::string& scene_type : scenes) {
    for (const Metric metric : metrics) {
      const std::string group = fmt::format("{} {}", scene_type, metric_label(metric));
      for (size_t p = 0; p < policies.size(); ++p) {
        const CellMetrics* cell = find_cell(results, policies[p], scene_type);
        // a policy without the cell keeps its slot empty, so bars line up across groups
        const Interval i = cell != nullptr ? metric_of(*cell, metric) : Interval{kNaN, kNaN, kNaN};
        bars.push_back(
            {group, policies[p], i.value, i.lo, i.hi, plot::palette(static_cast<int>(p))});
      }
    }
  }
  const auto groups = static_cast<int>(scenes.size() * metrics.size());
  const int width =
      std::clamp(200 + groups * (static_cast<int>(policies.size()) + 1) * 24, 800, 2400);
  const std::string name = "metrics.png";
  const fs::path path = dir / name;
  draw_plot(path, [&] {
    plot::bar_chart(path.string(), fmt::format("{}: metrics with 95% intervals", table.suite),
                    "fraction", bars, width, 500);
  });
  return name;
}

bool is_failed(const records::EpisodeRecord& r) { return r.outcome() == kOutcomeFailed; }

plot::Rgb obstacle_color(const std::string& kind) {
  if (kind == "wall") return kWallColor;
  if (kind.starts_with("ycb_")) return kYcbColor;
  return kFurnitureColor;
}

// a scene type as it may stand in a file name
std::string file_safe(const std::string& text) {
  std::string out = text.empty() ? "none" : text;
  for (char& c : out)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_')) c = '_';
  return out;
}

struct Extent2 {
  double xmin = std::numeric_limits<double>::infinity();
  double ymin = std::numeric_limits<double>::infinity();
  double xmax = -std::numeric_limits<double>::infinity();
  double ymax = -std::numeric_limits<double>::infinity();

  void add(double x, double y) {
    if (!(std::isfinite(x) && std::isfinite(y))) return;
    xmin = std::min(xmin, x);
    ymin = std::min(ymin, y);
    xmax = std::max(xmax, x);
    ymax = std::max(ymax, y);
  }
};

// the runs a trajectory plot shows: for the first (scene seed, task), in record order, that
// every policy with a run episode of `scene_type` ran, each policy's first run of it
struct CommonRuns {
  uint64_t scene_seed = 0;
  uint32_t task = 0;
  std::vector<std::string> policies;  ///< in the report's order
  std::vector<size_t> episodes;       ///< indices into ReportInput::episodes, one per policy
};

std::optional<CommonRuns> common_runs(const std::vector<records::EpisodeRecord>& episodes,
                                      const std::string& scene_type,
                                      const std::vector<std::string>& all_policies) {
  std::vector<std::string> policies;
  std::vector<std::pair<uint64_t, uint32_t>> tasks;  // in order of first appearance
  for (const records::EpisodeRecord& r : episodes) {
    if (r.scene_type() != scene_type || is_failed(r)) continue;
    append_unique(policies, r.policy());
    const std::pair<uint64_t, uint32_t> task{r.scene_seed(), r.task()};
    if (std::find(tasks.begin(), tasks.end(), task) == tasks.end()) tasks.push_back(task);
  }
  // the report's colour order, so a policy has the same colour in every chart
  CommonRuns out;
  for (const std::string& p : all_policies)
    if (std::find(policies.begin(), policies.end(), p) != policies.end()) out.policies.push_back(p);
  for (const std::string& p : policies) append_unique(out.policies, p);
  if (out.policies.empty()) return std::nullopt;

  for (const auto& [seed, task] : tasks) {
    out.episodes.clear();
    for (const std::string& policy : out.policies) {
      for (size_t i = 0; i < episodes.size(); ++i) {
        const records::EpisodeRecord& r = episodes[i];
        if (r.scene_type() == scene_type && r.policy() == policy && !is_failed(r) &&
            r.scene_seed() == seed && r.task() == task) {
          out.episodes.push_back(i);
          break;
        }
      }
    }
    if (out.episodes.size() == out.policies.size()) {
      out.scene_seed = seed;
      out.task = task;
      return out;
    }
  }
  return std::nullopt;
}

// the top view of one scene type's common runs; returns the file name written, or an empty
// one when there is nothing to draw
}  // namespace

void write_scene_top_view(const fs::path& path, const std::string& title, const sim::Scene& scene,
                          const std::vector<plot::Path2>& paths, std::pair<double, double> start,
                          std::pair<double, double> goal, plot::GoalMark goal_mark) {
  Extent2 extent;
  extent.add(scene.bounds_min_m.x(), scene.bounds_min_m.y());
  extent.add(scene.bounds_max_m.x(), scene.bounds_max_m.y());
  std::vector<plot::TopViewBox> obstacles;
  for (const sim::SceneObject& o : scene.objects)
    obstacles.push_back({o.position_m.x(), o.position_m.y(), o.size_m.x(), o.size_m.y(), o.yaw_rad,
                         obstacle_color(o.kind)});
  // people: where each starts, and the line it walks back and forth (under the robot's paths)
  std::vector<plot::Path2> drawn;
  if (!scene.movers.empty()) {
    plot::Path2 walks{"people's walks", {}, plot::kPersonColor};
    for (const sim::MovingObstacle& m : scene.movers) {
      if (m.waypoints_m.empty()) continue;
      obstacles.push_back({m.waypoints_m.front().x(), m.waypoints_m.front().y(), m.size_m.x(),
                           m.size_m.y(), 0.0, plot::kPersonColor});
      if (!walks.xy.empty()) walks.xy.emplace_back(std::nan(""), std::nan(""));
      for (const Eigen::Vector2d& w : m.waypoints_m) walks.xy.emplace_back(w.x(), w.y());
    }
    drawn.push_back(std::move(walks));
  }
  drawn.insert(drawn.end(), paths.begin(), paths.end());
  for (const plot::Path2& p : paths)
    for (const auto& [x, y] : p.xy) extent.add(x, y);
  extent.add(start.first, start.second);
  extent.add(goal.first, goal.second);
  if (!(extent.xmin < extent.xmax && extent.ymin < extent.ymax)) {
    throw std::runtime_error(fmt::format("cannot draw {}: the scene has no extent", path.string()));
  }
  extent.xmin -= kTopViewMarginM;
  extent.ymin -= kTopViewMarginM;
  extent.xmax += kTopViewMarginM;
  extent.ymax += kTopViewMarginM;
  const double side_m = std::max(extent.xmax - extent.xmin, extent.ymax - extent.ymin);
  const int pixels_per_m = std::clamp(static_cast<int>(kTopViewSidePx / side_m), 10, 100);
  draw_plot(path, [&] {
    plot::top_view(path.string(), title, extent.xmin, extent.ymin, extent.xmax, extent.ymax,
                   obstacles, drawn, start, goal, perception::kSuccessRadiusM, pixels_per_m,
                   goal_mark);
  });
}

namespace {

std::string write_trajectory_plot(const ReportInput& input, const std::string& scene_type,
                                  const std::vector<std::string>& all_policies,
                                  const fs::path& dir) {
  if (!input.scene_of) return {};
  const std::optional<CommonRuns> runs = common_runs(input.episodes, scene_type, all_policies);
  if (!runs.has_value()) return {};
  const records::EpisodeRecord& first = input.episodes[runs->episodes[0]];
  const std::optional<sim::Scene> scene = input.scene_of(first);
  if (!scene.has_value()) return {};

  std::vector<plot::Path2> paths;
  for (size_t i = 0; i < runs->policies.size(); ++i) {
    const std::string& policy = runs->policies[i];
    const auto colour_index =
        std::find(all_policies.begin(), all_policies.end(), policy) - all_policies.begin();
    plot::Path2 path{policy, {}, plot::palette(static_cast<int>(colour_index))};
    const auto& xy = input.episodes[runs->episodes[i]].trajectory_xy();
    for (int k = 0; k + 1 < xy.size(); k += 2) path.xy.emplace_back(xy[k], xy[k + 1]);
    paths.push_back(std::move(path));
  }
  const std::string name = fmt::format("trajectories_{}.png", file_safe(scene_type));
  const std::string title =
      fmt::format("{} obstacles: scene seed {}, task {}", scene_type, runs->scene_seed, runs->task);
  // table4 walks its straight paths past their end (walked_the_path): a finish line
  write_scene_top_view(
      dir / name, title, *scene, paths, {first.start_x(), first.start_y()},
      {first.goal_x(), first.goal_y()},
      input.suite == "table4" ? plot::GoalMark::kFinishLine : plot::GoalMark::kCircle);
  return name;
}

// every policy against the reference one, task by task: what intervals of 50 episodes a cell
// cannot separate, pairs often can
std::string paired_markdown(const ReportInput& input, const PaperTable& table) {
  const std::vector<std::string> policies = policy_order(table, input.results);
  if (policies.size() < 2) return "";
  const bool has_base = std::find(policies.begin(), policies.end(), "base-nav") != policies.end();
  const std::string reference = has_base ? "base-nav" : policies.front();
  std::string rows;
  for (const std::string& scene_type : scene_order(table, input.results)) {
    for (const std::string& policy : policies) {
      if (policy == reference) continue;
      const PairedComparison c = compare_paired(input.episodes, policy, reference, scene_type);
      if (c.tasks == 0) continue;
      rows += fmt::format("| {} | {} | {} | {} | {} | {} | {:.2f} |\n", scene_type, policy, c.tasks,
                          c.both, c.only_a, c.only_b, c.p_value);
    }
  }
  if (rows.empty()) return "";
  return fmt::format(
      "\n## Paired by task, against {0}\n\nEvery policy runs the same episodes (number, "
      "scene seed and task), so successes compare task by task. p: the exact two-sided sign test "
      "of the two "
      "'alone' counts (small: the difference is unlikely to be chance).\n\n| Obstacles | Policy "
      "| Tasks | Both succeeded | Policy alone | {0} alone | p "
      "|\n|---|---|---|---|---|---|---|\n{1}",
      reference, rows);
}

// a record's foot collisions with objects of its scene marked steppable
uint32_t feet_on_steppable(const records::EpisodeRecord& r, const sim::Scene& scene) {
  std::set<std::string_view> steppable;
  for (const sim::SceneObject& o : scene.objects) {
    if (o.steppable) steppable.insert(o.name);
  }
  uint32_t n = 0;
  for (const std::string& contact : r.collision_contacts()) {
    const size_t colon = contact.find(':');
    if (colon == std::string::npos) continue;
    const std::string_view link = std::string_view(contact).substr(0, colon);
    if (body_part(link) == BodyPart::kFoot &&
        steppable.count(std::string_view(contact).substr(colon + 1)) > 0) {
      ++n;
    }
  }
  return n;
}

// which part of the robot touched, per policy: foothold adaptation is meant to keep the feet
// (and the shanks above them) off small obstacles, the navigation policy the trunk off walls
std::string body_parts_markdown(const ReportInput& input, const PaperTable& table) {
  std::string rows;
  for (const std::string& scene_type : scene_order(table, input.results)) {
    for (const std::string& policy : policy_order(table, input.results)) {
      BodyPartCounts sum;
      uint32_t feet_steppable = 0;
      bool scenes_known = static_cast<bool>(input.scene_of);
      uint64_t steps = 0;
      size_t episodes = 0;
      bool complete = true;
      for (const records::EpisodeRecord& r : input.episodes) {
        if (r.policy() != policy || r.scene_type() != scene_type || is_failed(r)) continue;
        const std::optional<BodyPartCounts> c = collisions_by_part(r);
        if (!c) {
          complete = false;
          break;
        }
        sum.feet += c->feet;
        sum.legs += c->legs;
        sum.trunk += c->trunk;
        steps += r.steps();
        ++episodes;
        if (!scenes_known || c->feet == 0) continue;
        const std::optional<sim::Scene> scene = input.scene_of(r);
        if (!scene) {
          scenes_known = false;
          continue;
        }
        feet_steppable += feet_on_steppable(r, *scene);
      }
      if (!complete || episodes == 0 || steps == 0) continue;
      const double n = static_cast<double>(steps);
      const std::string steppable =
          scenes_known ? fmt::format("{} ({:.3f})", feet_steppable, feet_steppable / n) : "-";
      rows += fmt::format("| {} | {} | {} | {} ({:.3f}) | {} | {} ({:.3f}) | {} ({:.3f}) |\n",
                          scene_type, policy, episodes, sum.feet, sum.feet / n, steppable, sum.legs,
                          sum.legs / n, sum.trunk, sum.trunk / n);
    }
  }
  if (rows.empty()) return "";
  return "\n## Where the robot touched\n\nCollisions by the link that touched, summed over "
         "the episodes that ran, with collisions per step in parentheses: feet (the toe "
         "spheres), of them the feet on steppable objects (the small objects low enough to "
         "step over, which foothold adaptation is for; - when a scene is not at hand), legs "
         "(abad links, thighs, shanks) and the trunk. A cell whose records predate this count "
         "is left out.\n\n| Obstacles | Policy | Episodes | Feet | Feet on steppable objects | "
         "Legs | Trunk |\n|---|---|---|---|---|---|---|\n" +
         rows;
}

std::string report_markdown(const ReportInput& input, const PaperTable& table,
                            const std::vector<std::string>& plots) {
  std::string out = fmt::format("# quadnav benchmark: {}\n\n", input.suite);
  out +=
      "Measured by quadnav, beside the numbers of Ren et al. 2023, \"Hierarchical Vision "
      "Navigation System for Quadruped Robots with Foothold Adaptation Learning\".\n\n";
  out += fmt::format("Date (UTC): {}\n\n", input.date_utc);
  out += fmt::format("Rerun with:\n\n```sh\n{}\n```\n\n", input.command);
  out += table_markdown(table, input.results);

  out += "\n## Episodes\n\n";
  const std::vector<std::string> scenes = scene_order(table, input.results);
  for (const std::string& policy : policy_order(table, input.results))
    for (const std::string& scene_type : scenes)
      if (const CellMetrics* cell = find_cell(input.results, policy, scene_type); cell != nullptr)
        out += fmt::format("- {}, {} obstacles: {} episodes run, {} could not be run\n", policy,
                           scene_type, cell->episodes, cell->failed);

  out += paired_markdown(input, table);
  out += body_parts_markdown(input, table);

  if (!plots.empty()) {
    out += "\n## Plots\n\n";
    for (const std::string& p : plots) out += fmt::format("![{}]({})\n", p, p);
  }
  if (!input.notes.empty()) {
    out += "\n## Notes\n\n";
    for (const auto& [key, value] : input.notes) out += fmt::format("- {}: {}\n", key, value);
  }
  return out;
}

}  // namespace

const Interval& metric_of(const CellMetrics& cell, Metric metric) {
  switch (metric) {
    case Metric::kSpl:
      return cell.spl;
    case Metric::kSuccess:
      return cell.success;
    case Metric::kCrashRate:
      return cell.crash_rate;
    case Metric::kCollisions:
      return cell.collisions_per_step;
  }
  throw std::invalid_argument("metric_of: unknown metric");
}

const std::vector<PaperTable>& paper_tables() {
  static const std::vector<PaperTable> tables = make_paper_tables();
  return tables;
}

const PaperTable* paper_table(std::string_view suite) {
  const std::vector<PaperTable>& tables = paper_tables();
  const auto it = std::find_if(tables.begin(), tables.end(),
                               [&](const PaperTable& t) { return t.suite == suite; });
  return it == tables.end() ? nullptr : &*it;
}

double paper_value(const PaperTable& table, std::string_view scene_type, std::string_view policy,
                   size_t column) {
  for (const PaperRow& row : table.paper)
    if (row.scene_type == scene_type && row.policy == policy && column < row.values.size())
      return row.values[column];
  return kNaN;
}

BodyPart body_part(std::string_view link) {
  if (link == "trunk") return BodyPart::kTrunk;
  constexpr std::string_view kFoot = "_foot";
  if (link.size() >= kFoot.size() && link.substr(link.size() - kFoot.size()) == kFoot) {
    return BodyPart::kFoot;
  }
  return BodyPart::kLeg;
}

std::optional<BodyPartCounts> collisions_by_part(const records::EpisodeRecord& r) {
  if (static_cast<uint32_t>(r.collision_contacts_size()) != r.collisions()) return std::nullopt;
  BodyPartCounts c;
  for (const std::string& contact : r.collision_contacts()) {
    switch (body_part(std::string_view(contact).substr(0, contact.find(':')))) {
      case BodyPart::kFoot:
        ++c.feet;
        break;
      case BodyPart::kLeg:
        ++c.legs;
        break;
      case BodyPart::kTrunk:
        ++c.trunk;
        break;
    }
  }
  return c;
}

std::string episodes_csv(const std::vector<records::EpisodeRecord>& episodes) {
  auto text = [](const std::string& s) {
    if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
    std::string q = "\"";
    for (const char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
    return q + "\"";
  };
  std::string out =
      "episode,policy,scene_type,scene_seed,task,outcome,reason,spl,geodesic_m,path_m,steps,"
      "collisions,falls,duration_s,wall_s,worker,attempt,collisions_feet,collisions_legs,"
      "collisions_trunk\n";
  for (const records::EpisodeRecord& r : episodes) {
    // a record from before the links were kept leaves the three counts empty
    std::string parts = ",,";
    if (const std::optional<BodyPartCounts> c = collisions_by_part(r)) {
      parts = fmt::format("{},{},{}", c->feet, c->legs, c->trunk);
    }
    out += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", r.episode(),
                       text(r.policy()), text(r.scene_type()), r.scene_seed(), r.task(),
                       text(r.outcome()), text(r.reason()), r.spl(), r.geodesic_m(), r.path_m(),
                       r.steps(), r.collisions(), r.falls(), r.duration_s(), r.wall_s(), r.worker(),
                       r.attempt(), parts);
  }
  return out;
}

void write_report(const ReportInput& input) {
  if (input.out_dir.empty()) throw std::runtime_error("report: no output directory given");
  const fs::path dir = input.out_dir;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec)
    throw std::runtime_error(
        fmt::format("cannot create report directory {}: {}", dir.string(), ec.message()));

  const PaperTable* known = paper_table(input.suite);
  const PaperTable table = known != nullptr ? *known : generic_table(input.suite);

  write_text(dir / "results.json", results_json(input.results, input.suite, input.command));
  write_text(dir / "episodes.csv", episodes_csv(input.episodes));

  std::vector<std::string> plots;
  plots.push_back(write_metrics_plot(table, input.results, dir));
  const std::vector<std::string> policies = policy_order(table, input.results);
  for (const std::string& scene_type : scene_order(table, input.results)) {
    std::string name = write_trajectory_plot(input, scene_type, policies, dir);
    if (!name.empty()) plots.push_back(std::move(name));
  }

  write_text(dir / "report.md", report_markdown(input, table, plots));
}

std::string worker_summary(const std::vector<records::EpisodeRecord>& records,
                           const std::string& out_dir) {
  struct Share {
    size_t episodes = 0;
    double sim_s = 0.0;
    double wall_s = 0.0;
    double rate() const { return wall_s > 0.0 ? sim_s / wall_s : 0.0; }
  };
  std::map<uint32_t, Share> by_worker;
  for (const auto& r : records) {
    Share& s = by_worker[r.worker()];
    ++s.episodes;
    if (r.outcome() == "failed") continue;
    s.sim_s += r.duration_s();
    s.wall_s += r.wall_s();
  }
  if (by_worker.empty()) return {};
  std::string out = "workers:";
  bool first = true;
  for (const auto& [worker, s] : by_worker) {
    out += first ? fmt::format(" {}: {} episodes at {:.1f} sim s per wall s", worker, s.episodes,
                               s.rate())
                 : fmt::format("; {}: {} at {:.1f}", worker, s.episodes, s.rate());
    first = false;
  }
  out += "\n";
  for (const auto& [worker, s] : by_worker) {
    std::vector<double> others;
    for (const auto& [other, o] : by_worker) {
      if (other != worker && o.wall_s > 0.0) others.push_back(o.rate());
    }
    if (others.empty() || s.wall_s <= 0.0) continue;
    std::sort(others.begin(), others.end());
    const size_t n = others.size();
    const double median = n % 2 == 1 ? others[n / 2] : 0.5 * (others[n / 2 - 1] + others[n / 2]);
    if (s.rate() < 0.5 * median) {
      out += fmt::format(
          "warning: worker {} ran at {:.1f} sim s per wall s, under half the others' {:.1f}: "
          "its services' logs are in {}\n",
          worker, s.rate(), median,
          (fs::path(out_dir) / "workers" / std::to_string(worker)).string());
    }
  }
  return out;
}

}  // namespace quadnav::orchestrator

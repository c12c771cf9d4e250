#include "quadnav/perception/foothold_learning.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <stdexcept>

#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstring>

#include <fmt/format.h>

#include "quadnav/perception/checkpoint_meta.hpp"
#include "quadnav/perception/foothold_rig.hpp"
#include "quadnav/perception/nav_env.hpp"
#include "quadnav/services/record_file.hpp"
#include "quadnav/sim/scene_generator.hpp"

namespace quadnav::perception {
namespace fs = std::filesystem;
using controller::kFL;
using controller::kFR;
using controller::kHL;
using controller::kHR;

// ---- collector (the rest is foothold_collector.cpp) -----------------------------------------

FootholdStep FootholdCollector::next_step(const FootholdNet* policy,
                                          const std::vector<double>* classes) {
  const std::vector<uint8_t>& gray = observe();
  // A_t: random in the area of section 4.2 with probability epsilon, else the policy's class
  const bool explore = policy == nullptr || classes == nullptr ||
                       std::uniform_real_distribution<double>(0, 1)(rng_) < config_.epsilon;
  FrontOffsets offsets{};
  if (explore) {
    std::uniform_real_distribution<float> u(-0.1f, 0.1f);
    for (int foot = 0; foot < 2; ++foot) {
      Eigen::Vector2f a(u(rng_), u(rng_));
      if (a.norm() > 0.1f) a *= 0.1f / a.norm();  // what the controller would clamp it to
      const size_t at = 3 * static_cast<size_t>(foot);
      offsets[at] = a.x();
      offsets[at + 1] = a.y();
      offsets[at + 2] = 0.0f;
    }
  } else {
    const std::vector<float> logits = policy->logits(gray.data(), 1);
    const int c = static_cast<int>(std::max_element(logits.begin(), logits.end()) - logits.begin());
    for (int i = 0; i < 6; ++i) offsets[i] = static_cast<float>((*classes)[c * 6 + i]);
  }
  FootholdStep step = act(offsets);
  step.greedy = !explore;
  return step;
}

// ---- Algorithm 1 ----------------------------------------------------------------------------

namespace {

// the path last: it is the one free-form cell
constexpr const char* kLogHeader =
    "event,samples,steps,success_share,loss,accuracy,unseen_accuracy,unseen_majority,unseen_free,"
    "unseen_nominal_free,elapsed_s,path";

void append_csv(const fs::path& file, const FootholdLogRow& r) {
  // a log begun before unseen_accuracy was logged keeps its columns
  bool with_unseen = true;
  if (fs::exists(file)) {
    std::ifstream in(file);
    std::string header;
    std::getline(in, header);
    with_unseen = header.empty() || header == kLogHeader;
  }
  const bool fresh = !fs::exists(file) || fs::file_size(file) == 0;
  std::ofstream out(file, std::ios::app);
  if (!out)
    throw std::runtime_error(fmt::format("{}: cannot append to the training log", file.string()));
  if (fresh) out << kLogHeader << "\n";
  out << fmt::format("{},{},{},{:.4f},{:.5f},{:.4f},", r.event, r.samples, r.steps, r.success_share,
                     r.loss, r.accuracy);
  if (with_unseen) {
    out << fmt::format("{:.4f},{:.4f},{:.4f},{:.4f},", r.unseen_accuracy, r.unseen_majority,
                       r.unseen_free, r.unseen_nominal_free);
  }
  out << fmt::format("{:.1f},{}\n", r.elapsed_s, r.path);
}

// the most likely class of each of the n images
std::vector<int64_t> most_likely_classes(const FootholdNet& net, const std::vector<uint8_t>& gray,
                                         size_t n_images) {
  std::vector<int64_t> out;
  if (n_images == 0) return out;
  const size_t pixels = gray.size() / n_images;
  const int classes = net.spec().classes;
  constexpr size_t kChunk = 256;
  for (size_t at = 0; at < n_images; at += kChunk) {
    const size_t n = std::min(kChunk, n_images - at);
    const std::vector<float> logits = net.logits(gray.data() + at * pixels, static_cast<int>(n));
    for (size_t i = 0; i < n; ++i) {
      const auto row = logits.begin() + static_cast<std::ptrdiff_t>(i * classes);
      out.push_back(std::max_element(row, row + classes) - row);
    }
  }
  return out;
}

// images and class labels of samples [first, n)
void training_set(const std::vector<records::FootholdSample>& buffer, size_t first, size_t n,
                  const std::vector<double>& classes, int side, CounterfactualRule rule,
                  std::vector<uint8_t>* gray, std::vector<int64_t>* labels) {
  gray->clear();
  labels->clear();
  for (size_t i = first; i < n && i < buffer.size(); ++i) {
    const auto& s = buffer[i];
    if (static_cast<int>(s.width()) != side || static_cast<int>(s.height()) != side ||
        s.gray().size() != static_cast<size_t>(side) * side || s.offset_m_size() != 6) {
      throw std::runtime_error(fmt::format(
          "experience buffer record {}: a {}x{} image with {} offsets, but the net takes {}x{} "
          "and 6",
          i, s.width(), s.height(), s.offset_m_size(), side, side));
    }
    int label = nearest_class(classes, s.offset_m().data());
    if (s.counterfactual() && rule == CounterfactualRule::kNearest) {
      label = nearest_free_label(s.free_classes(), classes);
      if (label < 0) {
        throw std::runtime_error(fmt::format(
            "experience buffer record {}: a counterfactual sample with no free class", i));
      }
    }
    gray->insert(gray->end(), s.gray().begin(), s.gray().end());
    labels->push_back(label);
  }
}

}  // namespace

std::string train_foothold(const FootholdTrainConfig& c, const std::string& out_dir_s,
                           const std::string& robot_urdf, const std::string& command_line,
                           const std::function<void(const std::string&, int, int)>& progress,
                           const std::function<void(const FootholdLogRow&)>& on_row,
                           const std::function<bool()>& stop) {
  auto stopped = [&] { return stop && stop(); };
  if (c.warmup_samples < 1 || c.update_every < 1 || c.total_samples < c.warmup_samples) {
    throw std::invalid_argument(
        "foothold training: warm-up, update interval and total samples "
        "must be positive, total >= warm-up");
  }
  if (!(c.nominal_margin >= 0.0 && c.nominal_margin <= 50.0)) {
    throw std::invalid_argument(fmt::format(
        "foothold training: the nominal margin must be in [0, 50] nats, not {}", c.nominal_margin));
  }
  if (!(c.copy_timeout_s > 0.0) || !std::isfinite(c.copy_timeout_s)) {
    throw std::invalid_argument(fmt::format(
        "foothold training: the copies' timeout must be a positive number of seconds, not {}",
        c.copy_timeout_s));
  }
  const bool counterfactual = c.labels == FootholdLabels::kCounterfactual;
  if (counterfactual && c.net.classes != static_cast<int>(counterfactual_classes().size() / 6)) {
    throw std::invalid_argument(
        fmt::format("foothold training: counterfactual labels train {} classes, the net has {}",
                    counterfactual_classes().size() / 6, c.net.classes));
  }
  const fs::path out_dir(out_dir_s);
  fs::create_directories(out_dir);
  const fs::path buffer_path = out_dir / "foothold_buffer.qnrec";
  const fs::path latest = out_dir / "foothold_latest.pt";
  const fs::path log_file = out_dir / "foothold_log.csv";
  set_torch_threads(c.threads);
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };

  // the buffer so far: a crash or a kill loses at most the record being written
  std::vector<records::FootholdSample> buffer;
  if (fs::exists(buffer_path)) {
    records::ReadResult rr;
    buffer = records::read_all<records::FootholdSample>(buffer_path.string(),
                                                        records::kFootholdSamples, &rr);
    if (!rr.problem.empty()) {
      FootholdLogRow row;
      row.event = fmt::format("recovered: kept {} intact samples, dropped {} bytes ({})",
                              rr.records, rr.dropped_bytes, rr.problem);
      row.samples = static_cast<int>(buffer.size());
      if (on_row) on_row(row);
    }
  }
  records::RecordWriter writer =
      records::RecordWriter::open(buffer_path.string(), records::kFootholdSamples);

  const sim::RobotModel model = sim::load_urdf(robot_urdf);
  const uint64_t rig_seed = c.seed * 7919ULL + buffer.size();
  // Algorithm 1 walks its steps here. Counterfactual labels fork the rig once per class at
  // every lift-off, which costs half as much from the small foothold_rig process (beside this
  // executable) as from this one; it walks the same lift-offs bit for bit. Made when the first
  // lift-off is collected.
  std::optional<FootholdCollector> collector;
  if (!counterfactual) collector.emplace(c, model, rig_seed);
  std::unique_ptr<FootholdRig> rig;
  auto the_rig = [&]() -> FootholdRig& {
    if (rig) return *rig;
    const std::string helper = find_foothold_rig();
    if (helper.empty()) {
      rig = local_foothold_rig(c, model, rig_seed);
      FootholdLogRow row;
      row.event =
          "counterfactual labels: no foothold_rig beside this executable; the copies are forked "
          "from this process, about 1.4 times slower";
      row.samples = static_cast<int>(buffer.size());
      if (on_row) on_row(row);
    } else {
      rig = spawn_foothold_rig(helper, c, robot_urdf, rig_seed);
    }
    return *rig;
  };
  auto steps_walked = [&]() -> uint64_t {
    return collector ? collector->steps() : rig ? rig->steps() : 0;
  };
  auto steps_collided = [&]() -> uint64_t {
    return collector ? collector->collisions() : rig ? rig->collisions() : 0;
  };
  const int side = c.net.input_size;
  std::unique_ptr<FootholdNet> net;
  std::vector<double> classes;
  size_t classes_from = static_cast<size_t>(c.warmup_samples);  // the samples they came from
  CheckpointMeta meta;
  meta.profile = c.profile;
  meta.git_commit = build_git_commit();
  meta.command = command_line;
  auto save = [&](FootholdNet& n, const fs::path& path, size_t samples, bool with_optimizer) {
    meta.created_utc = utc_now();
    meta.label_positions = classes;
    meta.trained_samples = samples;
    meta.extra["epsilon"] = fmt::format("{}", c.epsilon);
    meta.extra["indoor_share"] = fmt::format("{}", c.indoor_share);
    meta.extra["nominal_class"] = c.nominal_class || counterfactual ? "true" : "false";
    meta.extra["labels"] = to_string(c.labels);
    if (counterfactual) meta.extra["label_rule"] = to_string(c.counterfactual_rule);
    meta.extra["nominal_margin"] = fmt::format("{}", c.nominal_margin);
    meta.extra["path_objects"] = std::to_string(c.path_objects);
    meta.extra["loose_objects"] = c.loose_objects ? "true" : "false";
    meta.extra["epochs_per_update"] = std::to_string(c.train.epochs);
    meta.extra["classes_from_first_samples"] = std::to_string(classes_from);
    n.save(path.string(), meta, with_optimizer);
  };
  // the samples the net was last trained on: those after them are new to it
  size_t trained_on = 0;
  auto update = [&](size_t n_samples) {
    std::vector<uint8_t> gray;
    std::vector<int64_t> labels;
    // before it learns them: the net on the samples collected since its last update
    double unseen = std::numeric_limits<double>::quiet_NaN();
    double majority = std::numeric_limits<double>::quiet_NaN();
    double unseen_free = std::numeric_limits<double>::quiet_NaN();
    double nominal_free = std::numeric_limits<double>::quiet_NaN();
    if (meta.updates > 0 && n_samples > trained_on) {
      training_set(buffer, trained_on, n_samples, classes, side, c.counterfactual_rule, &gray,
                   &labels);
      const std::vector<int64_t> picked = most_likely_classes(*net, gray, labels.size());
      size_t right = 0;
      std::map<int64_t, size_t> count;  // what always answering the most common label scores
      size_t free_picked = 0;           // counterfactual samples: the net's class steps free
      size_t free_nominal = 0;          // ... and no adaptation (class 0) does
      for (size_t i = 0; i < labels.size(); ++i) {
        right += picked[i] == labels[i] ? 1 : 0;
        ++count[labels[i]];
        const uint32_t mask = buffer[trained_on + i].free_classes();
        free_picked += (mask >> picked[i]) & 1u;
        free_nominal += mask & 1u;
      }
      size_t most = 0;
      for (const auto& [label, n] : count) most = std::max(most, n);
      const auto share = [&](size_t k) { return static_cast<double>(k) / labels.size(); };
      unseen = share(right);
      majority = share(most);
      if (counterfactual) {
        unseen_free = share(free_picked);
        nominal_free = share(free_nominal);
      }
      meta.extra["unseen_accuracy"] = fmt::format(
          "{:.4f} on samples {}-{}, before the update that trained on them (their most common "
          "label: {:.4f})",
          unseen, trained_on, n_samples - 1, majority);
    }
    training_set(buffer, 0, n_samples, classes, side, c.counterfactual_rule, &gray, &labels);
    const UpdateStats st =
        net->train(gray, labels, c.train, c.seed + n_samples, [&](int epoch, double, double) {
          if (progress) progress(fmt::format("update at {}", n_samples), epoch, c.train.epochs);
          return !stopped();
        });
    if (stopped()) {
      // the update under way is not kept: foothold_latest.pt stays the last whole one
      throw FootholdTrainingStopped(
          fmt::format("stopped during the update at {} samples; the buffer keeps all {}", n_samples,
                      buffer.size()));
    }
    ++meta.updates;
    trained_on = n_samples;
    save(*net, latest, n_samples, true);
    FootholdLogRow row;
    row.event = "update";
    row.samples = static_cast<int>(n_samples);
    row.steps = steps_walked();
    row.success_share =
        steps_walked() ? 1.0 - static_cast<double>(steps_collided()) / steps_walked() : 0.0;
    row.loss = st.policy_loss;
    row.accuracy = st.accuracy;
    row.unseen_accuracy = unseen;
    row.unseen_majority = majority;
    row.unseen_free = unseen_free;
    row.unseen_nominal_free = nominal_free;
    row.elapsed_s = elapsed();
    row.path = latest.string();
    append_csv(log_file, row);
    if (on_row) on_row(row);
  };
  auto pick_classes = [&] {
    const std::vector<records::FootholdSample> first(
        buffer.begin(), buffer.begin() + std::min<size_t>(buffer.size(), c.warmup_samples));
    if (counterfactual) {
      classes = counterfactual_classes();
    } else if (c.nominal_class) {
      classes = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
      const std::vector<double> frequent = choose_classes(first, c.net.classes - 1);
      classes.insert(classes.end(), frequent.begin(), frequent.end());
    } else {
      classes = choose_classes(first, c.net.classes);
    }
    FootholdLogRow row;
    row.event = "classes";
    row.samples = counterfactual ? 0 : c.warmup_samples;
    for (size_t k = 0; k < static_cast<size_t>(c.net.classes); ++k) {
      row.path += fmt::format("{}({:+.3f} {:+.3f} | {:+.3f} {:+.3f})", k ? " " : "", classes[k * 6],
                              classes[k * 6 + 1], classes[k * 6 + 3], classes[k * 6 + 4]);
    }
    append_csv(log_file, row);
    if (on_row) on_row(row);
  };

  for (size_t i = 0; i < buffer.size(); ++i) {
    if (buffer[i].counterfactual() != counterfactual) {
      throw std::runtime_error(fmt::format(
          "{}: record {} has {} labels; this is a run with {} labels (--labels): use another "
          "--out folder",
          buffer_path.string(), i, buffer[i].counterfactual() ? "counterfactual" : "algorithm1",
          to_string(c.labels)));
    }
  }
  if (counterfactual) pick_classes();  // a fixed table, known before the first step
  if (fs::exists(latest)) {
    // checked whatever the buffer holds: a rerun whose warm-up is larger (another profile,
    // another --samples) would otherwise collect on and then replace the net with its own
    net = std::make_unique<FootholdNet>(FootholdNet::load(latest.string()));
    if (net->meta().profile != c.profile || net->spec().backbone != c.net.backbone ||
        net->spec().classes != c.net.classes) {
      throw std::runtime_error(fmt::format(
          "{}: holds a '{}' {} run with {} classes; this is a '{}' {} run with {} classes "
          "(--nominal-class): use another --out folder",
          latest.string(), net->meta().profile, net->spec().backbone, net->spec().classes,
          c.profile, c.net.backbone, c.net.classes));
    }
    // the classes the net's outputs stand for: picked again from this run's warm-up (a rerun
    // with another --samples) they would pair the net with another table
    const std::vector<double>& table = net->meta().label_positions;
    if (table.size() != 6u * static_cast<size_t>(c.net.classes)) {
      throw std::runtime_error(
          fmt::format("{}: holds {} label positions, not the 6 of each of its {} classes",
                      latest.string(), table.size(), c.net.classes));
    }
    if (counterfactual && table != classes) {
      throw std::runtime_error(fmt::format(
          "{}: its counterfactual class table is not this build's: use another --out folder",
          latest.string()));
    }
    classes = table;
    const auto from = net->meta().extra.find("classes_from_first_samples");
    if (from != net->meta().extra.end()) classes_from = std::stoull(from->second);
    meta.updates = net->meta().updates;
    trained_on = net->meta().trained_samples;
    if (const auto u = net->meta().extra.find("unseen_accuracy"); u != net->meta().extra.end()) {
      meta.extra["unseen_accuracy"] = u->second;
    }
  } else if (static_cast<int>(buffer.size()) >= c.warmup_samples) {
    if (classes.empty()) pick_classes();
    net = std::make_unique<FootholdNet>(c.net, c.seed);
    update(buffer.size());
  }

  // counterfactual labels: the rig walks with a random class (epsilon) or the net's, and every
  // lift-off is labelled by what each class would have done from it
  std::mt19937_64 pick_rng(c.seed * 104729ULL + buffer.size());
  uint64_t unlabelled = 0;
  // a few copies lost now and then cost a few lift-offs; copies lost at every lift-off (no
  // memory for them, a step that never ends) would collect nothing for ever
  constexpr int kLostInARow = 10;
  int lost_in_a_row = 0;
  auto counterfactual_step = [&]() -> std::optional<records::FootholdSample> {
    FootholdRig& walker = the_rig();
    const std::vector<uint8_t> gray = walker.observe();
    // the class the rig walks on with: drawn (epsilon) or the net's; the rig walks it itself
    // while the copies walk the others
    const int k = static_cast<int>(classes.size() / 6);
    int walk = static_cast<int>(pick_rng() % static_cast<uint64_t>(k));
    const bool explore = !net || std::uniform_real_distribution<double>(0, 1)(pick_rng) < c.epsilon;
    if (!explore) {
      const std::vector<float> logits = net->logits(gray.data(), 1);
      walk = static_cast<int>(std::max_element(logits.begin(), logits.end()) - logits.begin());
    }
    const uint64_t lost_before = walker.lost_copies();
    FootholdStep walked;
    const std::vector<ClassOutcome> outcomes =
        walker.try_classes(classes, static_cast<size_t>(walk), walked);
    lost_in_a_row = walker.lost_copies() > lost_before ? lost_in_a_row + 1 : 0;
    if (lost_in_a_row >= kLostInARow) {
      throw std::runtime_error(fmt::format(
          "counterfactual labels: copies of the walking rig were lost at {} lift-offs in a row "
          "({} in all; the last: {}); the {} samples collected are kept in {}",
          lost_in_a_row, walker.lost_copies(), walker.last_copy_failure(), buffer.size(),
          buffer_path.string()));
    }
    // a lift-off some copy did not report on has no label: the class it walked may have been
    // the free one, or the fastest
    const bool all_known = std::all_of(outcomes.begin(), outcomes.end(),
                                       [](const ClassOutcome& o) { return o.known; });
    const int label = all_known ? counterfactual_label(outcomes) : -1;
    if (label < 0) {
      ++unlabelled;
      return std::nullopt;
    }
    // most lift-offs step free with no adaptation: keep a share of them, which lowers class
    // 0's logit by log(1 / share) against the others (perception_service's nominal margin
    // puts it back)
    if (label == 0 &&
        std::uniform_real_distribution<double>(0, 1)(pick_rng) >= c.counterfactual_nominal_keep) {
      return std::nullopt;
    }
    records::FootholdSample s;
    s.set_width(static_cast<uint32_t>(side));
    s.set_height(static_cast<uint32_t>(side));
    s.set_gray(gray.data(), gray.size());
    for (int i = 0; i < 6; ++i)
      s.add_offset_m(
          static_cast<float>(classes[static_cast<size_t>(label) * 6 + static_cast<size_t>(i)]));
    s.set_label(label);
    s.set_scene_seed(walker.scene_seed());
    s.set_episode(walker.episode());
    s.set_step(walker.steps());
    s.set_greedy(!explore);
    s.set_free_classes(free_class_mask(outcomes));
    s.set_counterfactual(true);
    return s;
  };

  // lines 2-17: collect, and update every `update_every` new samples after the warm-up
  // on a rerun, the samples collected after the last update count towards the next one, so the
  // updates fall where an uninterrupted run's would (below 0 when a torn tail took samples the
  // last update had)
  int64_t since_update =
      net ? static_cast<int64_t>(buffer.size()) - static_cast<int64_t>(trained_on) : 0;
  while (static_cast<int>(buffer.size()) < c.total_samples) {
    if (stopped()) {
      throw FootholdTrainingStopped(fmt::format("stopped at {} of {} samples, all kept in {}",
                                                buffer.size(), c.total_samples,
                                                buffer_path.string()));
    }
    std::optional<records::FootholdSample> sample;
    if (counterfactual) {
      sample = counterfactual_step();
    } else {
      const FootholdStep step =
          collector->next_step(net.get(), classes.empty() ? nullptr : &classes);
      sample = annotate(step, collector->scene_seed(), collector->episode(), collector->steps());
    }
    if (!sample) continue;
    writer.append(*sample);
    buffer.push_back(std::move(*sample));
    ++since_update;
    if (progress) progress("collect", static_cast<int>(buffer.size()), c.total_samples);
    if (static_cast<int>(buffer.size()) == c.warmup_samples && !net) {
      if (classes.empty()) pick_classes();
      net = std::make_unique<FootholdNet>(c.net, c.seed);
      update(buffer.size());
      since_update = 0;
    } else if (net && since_update >= c.update_every) {
      update(buffer.size());
      since_update = 0;
    }
  }
  writer.close();
  const uint64_t lost = rig ? rig->lost_copies() : 0;
  if (counterfactual && (unlabelled > 0 || lost > 0) && on_row) {
    FootholdLogRow row;
    row.event = fmt::format(
        "counterfactual labels: {} lift-offs left out, no class of the table known to step free "
        "or a copy lost ({} copies of the rig died before reporting)",
        unlabelled, lost);
    row.samples = static_cast<int>(buffer.size());
    on_row(row);
  }
  if (classes.empty()) pick_classes();
  if (!net) {
    net = std::make_unique<FootholdNet>(c.net, c.seed);
    update(buffer.size());
  } else if (trained_on < buffer.size()) {
    // samples no update has trained on: a total off the update interval, or a rerun on a
    // buffer collected past the last update
    update(buffer.size());
  }
  const fs::path final_path = out_dir / "foothold_policy.pt";
  save(*net, final_path, buffer.size(), false);
  // a snapshot is its own net: the main net's score on unseen samples is not its
  meta.extra.erase("unseen_accuracy");

  // Table 4's n-step study: a policy trained on only the first n successful steps
  for (int n : c.snapshots) {
    if (n > static_cast<int>(buffer.size())) continue;
    const fs::path path = out_dir / fmt::format("foothold_n{}.pt", n);
    if (fs::exists(path)) continue;
    FootholdNet snap(c.net, c.seed + static_cast<uint64_t>(n));
    std::vector<uint8_t> gray;
    std::vector<int64_t> labels;
    training_set(buffer, 0, static_cast<size_t>(n), classes, side, c.counterfactual_rule, &gray,
                 &labels);
    // as many optimiser steps as the main run spent on its updates, at least one pass a round
    ClassifierTrainConfig tc = c.train;
    tc.epochs = std::max(c.train.epochs, c.train.epochs * c.total_samples / std::max(1, n) / 4);
    const UpdateStats st = snap.train(
        gray, labels, tc, c.seed + static_cast<uint64_t>(n), [&](int epoch, double, double) {
          if (progress) progress(fmt::format("snapshot n={}", n), epoch, tc.epochs);
          return !stopped();
        });
    if (stopped()) {
      throw FootholdTrainingStopped(fmt::format(
          "stopped while training the snapshot on the first {} samples; foothold_policy.pt is "
          "written, a rerun trains the snapshots left",
          n));
    }
    save(snap, path, static_cast<size_t>(n), false);
    FootholdLogRow row;
    row.event = "snapshot";
    row.samples = n;
    row.loss = st.policy_loss;
    row.accuracy = st.accuracy;
    row.elapsed_s = elapsed();
    row.path = path.string();
    append_csv(log_file, row);
    if (on_row) on_row(row);
  }
  return final_path.string();
}

}  // namespace quadnav::perception

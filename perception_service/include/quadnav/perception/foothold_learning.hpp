#pragma once
// `quadnav train foothold`: the paper's Algorithm 1. The concrete robot walks straight-path
// scenes with small objects under its feet; at each front-foot lift-off it takes a foothold
// image and picks A_t (random with probability epsilon, else the classifier's); a step that
// ends without a collision is an auto-annotated sample (image, A_t) in the experience buffer.

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "quadnav/perception/nets.hpp"
#include "quadnav/perception/walking_rig.hpp"
#include "quadnav/sim/occupancy.hpp"
#include "quadnav/sim/scene_generator.hpp"
#include "records.pb.h"

namespace quadnav::perception {

/// The 8 label positions per front foot: the centres of a uniform 4 x 2 split of the area
/// A_t is drawn from, [-0.1, 0.1] m in x and y (section 4.2), so that a uniformly random A_t
/// falls on each with the same probability and label frequencies measure only success.
const std::array<Eigen::Vector2d, 8>& foothold_label_positions();
/// The label position nearest to `a_xy_m` (nearest neighbour, section 4.2).
int nearest_label(const Eigen::Vector2d& a_xy_m);
/// Both front feet's labels as one of 64 pairs: right (FR) * 8 + left (FL).
int label_pair(const float* offset6_m);

/// The `k` label pairs seen most often among `samples` (ties to the lower pair index), as a
/// class table of k x 6 values (FR xyz, FL xyz at the label positions, z = 0). Throws
/// std::invalid_argument when fewer than k distinct pairs occur.
std::vector<double> choose_classes(const std::vector<records::FootholdSample>& samples, int k);
/// The class whose offsets are nearest to `offset6_m` (Euclidean over both feet's xy).
int nearest_class(const std::vector<double>& classes, const float* offset6_m);
/// The share of the exploration draw (each front foot's A_t uniform in [-0.1, 0.1]^2 m,
/// pulled in to 0.1 m from the nominal foothold, as the collector draws it) that
/// nearest_class puts in each class of `classes`: the prior q_c of a class among samples
/// that step free when the offset does not matter. Integrated over a grid of `grid` x
/// `grid` points per foot; the shares sum to 1.
std::vector<double> exploration_shares(const std::vector<double>& classes, int grid = 32);

/// The class table of counterfactual labels: class 0 no adaptation, then both front feet at
/// each of the 8 label positions, mirrored across the body so that a class moves the right and
/// the left foot the same way relative to the trunk (FR at (x, y), FL at (x, -y)): 9 classes.
std::vector<double> counterfactual_classes();

/// What one class of the table did from one lift-off to the next, walked on a copy of the rig.
struct ClassOutcome {
  bool known = false;     ///< the copy finished the step and reported back
  bool collided = false;  ///< FootholdStep::swing_collided: the swinging legs touched an object
  bool fell = false;
  double forward_speed_mps = 0.0;
};
/// The counterfactual label of a lift-off: class 0 when its step was collision-free, else the
/// collision-free class that walked fastest (ties to the lower index); -1 when no class of the
/// table stepped free or class 0's outcome is unknown.
int counterfactual_label(const std::vector<ClassOutcome>& outcomes);
/// Bit c set: class c's step was collision-free and known.
uint32_t free_class_mask(const std::vector<ClassOutcome>& outcomes);
/// The label by the "nearest" rule from a sample's free-class mask: class 0 when it stepped
/// free, else the free class whose front feet move least from the nominal footholds (the
/// length of FR's x, y offset in `classes`; ties to the lower index); -1 when the mask is 0.
int nearest_free_label(uint32_t free_mask, const std::vector<double>& classes);

/// One step's outcome, as Algorithm 1 sees it. A step is one swing of a front foot.
struct FootholdStep {
  std::vector<uint8_t> gray;  ///< the foothold image at lift-off
  FrontOffsets offsets{};     ///< A_t applied during the step
  bool greedy = false;        ///< A_t came from the policy
  bool collided = false;      ///< a robot link touched an obstacle during the step
  /// A link of the legs that lifted off at the step's start (a front foot and its diagonal
  /// hind foot) began to touch an obstacle during the step: what this step's A_t can change.
  bool swing_collided = false;
  bool fell = false;
  double duration_s = 0.0;         ///< lift-off to the next front-foot lift-off
  double forward_speed_mps = 0.0;  ///< trunk displacement along its lift-off heading / duration
  bool episode_end = false;        ///< the episode ended with this step (fall, path end, timeout)
};

/// Auto-annotation (lines 10-13): a sample only for a step without collision.
std::optional<records::FootholdSample> annotate(const FootholdStep& step, uint64_t scene_seed,
                                                uint64_t episode, uint64_t step_index);

/// How the trainer labels a lift-off's image.
enum class FootholdLabels {
  /// Algorithm 1: the A_t the step was walked with, kept only when the step was collision-free.
  kAlgorithm1,
  /// Every class of counterfactual_classes() walks the step on a forked copy of the rig, and
  /// the image is labelled with counterfactual_label() (docs/perception.md, "Counterfactual
  /// labels").
  kCounterfactual,
};
/// "algorithm1" or "counterfactual"; throws std::invalid_argument naming the choices.
FootholdLabels parse_foothold_labels(const std::string& name);
std::string to_string(FootholdLabels labels);

/// Which free class a counterfactual lift-off that collides with no adaptation is trained on.
/// The buffer stores the fastest rule's label and every sample's free classes, so either rule
/// trains from the same buffer; the rule is applied when the training set is built.
enum class CounterfactualRule {
  kFastest,  ///< counterfactual_label(): the free class that walked fastest (the stored label)
  kNearest,  ///< nearest_free_label(): the free class that moves the feet least
};
/// "fastest" or "nearest"; throws std::invalid_argument naming the choices.
CounterfactualRule parse_counterfactual_rule(const std::string& name);
std::string to_string(CounterfactualRule rule);

struct FootholdTrainConfig {
  std::string profile = "quick";
  FootholdLabels labels = FootholdLabels::kAlgorithm1;
  /// Counterfactual labels: the share of the samples labelled class 0 that the buffer keeps.
  /// e^-1 = 0.368: class 0's logit comes out 1 nat low, which perception_service's default
  /// nominal margin (1 nat) takes back, and the buffer holds about three times as many
  /// lift-offs where no adaptation collides.
  double counterfactual_nominal_keep = 0.36787944117144233;
  CounterfactualRule counterfactual_rule = CounterfactualRule::kFastest;
  /// Recorded in every checkpoint as `nominal_margin`: the margin perception_service and
  /// `quadnav eval foothold` decide by unless told otherwise (FootholdRule).
  double nominal_margin = kDefaultNominalMarginNats;
  FootholdNetSpec net;        ///< backbone, input size (the foothold camera's), 4 classes
  double epsilon = 0.75;      ///< the paper's greedy factor
  int warmup_samples = 1000;  ///< collected before the first update; classes chosen from them
  /// Class 0 is no adaptation (the MPC's own footholds) and the rest are the most frequent
  /// pairs, net.classes in all. A random A_t near zero is nearest to it, so on open floor,
  /// where every class steps free, it is the one most collision-free samples carry, and the
  /// net moves the feet only where the image shows the nominal footholds collide. false: the
  /// paper's rule, every class a frequent pair.
  bool nominal_class = false;
  int update_every = 100;  ///< new samples between updates
  int total_samples = 2000;
  ClassifierTrainConfig train;  ///< epochs per update, batch 32, lr 1e-4
  /// Buffer sizes at which a policy trained on that many samples is kept (Table 4's n-step).
  std::vector<int> snapshots{100, 300, 500, 900, 1500};
  double speed_mps = 0.3;
  double path_length_m = 5.0;
  int path_objects = sim::kSmallObjectsPerScene;  ///< objects lying on each straight path
  double dynamic_share = 0.5;  ///< of the scenes, with objects relocating as the robot walks
  /// The small objects are loose rigid bodies of their YCB masses (sim::loosen_small_objects),
  /// as in `quadnav bench --loose-objects`, instead of fixed in place.
  bool loose_objects = false;
  double episode_timeout_s = 30.0;
  /// Of the episodes, those that walk a generated indoor scene (rooms, furniture, YCB objects,
  /// the benchmark's kind) from its start to its goal along the privileged planner's heading,
  /// turning and slowing as navigation does, instead of a straight path. 0: straight paths
  /// only, as the paper's foothold study.
  double indoor_share = 0.0;
  double indoor_timeout_s = 60.0;  ///< an indoor episode ends here if the goal is not reached
  /// Counterfactual labels: a copy of the rig that has not reported its step this many
  /// seconds after the copies were forked is killed and its outcome left unknown (a step
  /// takes about 10 ms of one core), so a copy that never ends cannot stall the collection.
  double copy_timeout_s = 60.0;
  /// Empty: each episode draws its scene seed from kFootholdTrainSeed on. Otherwise episodes
  /// walk these straight-path seeds in turn (an evaluation on held-out scenes).
  std::vector<uint64_t> scene_seeds;
  int threads = 2;
  uint64_t seed = 1;
};

/// Profiles: `paper` (ResNet34, 100 epochs per update), `quick` (small CNN, 15 epochs),
/// `test` (small CNN, a few dozen samples). Throws std::invalid_argument for another name.
FootholdTrainConfig foothold_profile(const std::string& name);

/// Walks episodes and yields steps (Algorithm 1, lines 3-9).
class FootholdCollector final {
 public:
  FootholdCollector(const FootholdTrainConfig& config, const sim::RobotModel& model, uint64_t seed);
  /// Runs the robot to the end of its next front-foot step. `policy` and `classes` may be null
  /// (the warm-up): then A_t is always random.
  FootholdStep next_step(const FootholdNet* policy, const std::vector<double>* classes);
  /// The two halves of next_step() for a caller that picks A_t itself (the RL trainer):
  /// observe() starts a new episode if the last one ended and renders the foothold image at
  /// this lift-off; act() applies A_t (FR, FL; the hind feet imitate them) and runs to the
  /// next front-foot lift-off. The returned step carries the image of the last observe().
  const std::vector<uint8_t>& observe();
  FootholdStep act(const FrontOffsets& offsets);
  /// After an act() that ended the episode: the image at the lift-off it ended on, without
  /// starting the next episode (the next observe() still does). An RL trainer bootstraps an
  /// episode cut by its path end, goal, timeout or stuck window from this state.
  const std::vector<uint8_t>& observe_end();
  /// After observe(): walks the step once per class of `classes` (6 values a class), each on
  /// a forked copy of this process, and reports what each did. The rig itself does not move.
  /// Throws std::runtime_error when the process cannot fork; a copy that dies, or that has not
  /// reported within FootholdTrainConfig::copy_timeout_s (it is killed then), leaves its
  /// outcome unknown, and no copy outlives the call.
  std::vector<ClassOutcome> try_classes(const std::vector<double>& classes);
  /// try_classes(), but the rig itself walks class `walk` (as act() would) while the copies
  /// walk the others: one copy fewer, and the rig's own step is its class's outcome (the rig
  /// repeats exactly, so a copy would have reported the same). Returns the rig's step in
  /// `walked`. Throws std::out_of_range for a `walk` outside the classes.
  std::vector<ClassOutcome> try_classes(const std::vector<double>& classes, size_t walk,
                                        FootholdStep& walked);
  /// The robot and its controller (joint and trunk state at the last observe(), for instance).
  const WalkingRig& rig() const { return rig_; }
  uint64_t episode() const { return episode_; }
  uint64_t scene_seed() const { return scene_seed_; }
  uint64_t steps() const { return steps_; }
  uint64_t collisions() const { return collided_steps_; }
  uint64_t falls() const { return falls_; }
  /// Copies of try_classes() that died or did not report.
  uint64_t lost_copies() const { return lost_copies_; }
  /// Why the last lost copy was lost (its class, and the signal, exit status or timeout);
  /// empty while none was.
  const std::string& last_copy_failure() const { return last_copy_failure_; }

 private:
  std::vector<ClassOutcome> try_classes_walking(const std::vector<double>& classes,
                                                std::optional<size_t> walk, FootholdStep* walked);
  void new_episode();
  void drive();  // the command: along the straight path, or the planner's heading indoors
  bool start_indoor_episode();  // draws an indoor scene; false when the draw has no scene
  bool episode_over(const Eigen::Vector3d& pose, double now_s);  // path end, goal, stuck, time

  FootholdTrainConfig config_;
  WalkingRig rig_;
  std::mt19937_64 rng_;
  uint64_t episode_ = 0;
  uint64_t scene_seed_ = 0;
  uint64_t steps_ = 0;
  uint64_t collided_steps_ = 0;
  uint64_t falls_ = 0;
  uint64_t lost_copies_ = 0;
  std::string last_copy_failure_;
  double episode_start_s_ = 0.0;
  std::array<bool, 2> was_stance_{true, true};
  std::vector<uint8_t> gray_;  // the image of the last observe()
  bool need_episode_ = true;
  // indoor episodes: the scene's static grid and the geodesic field towards its goal
  bool indoor_ = false;
  std::unique_ptr<sim::OccupancyGrid> grid_;
  std::unique_ptr<sim::GeodesicField> field_;
  Eigen::Vector2d goal_m_ = Eigen::Vector2d::Zero();
  double indoor_heading_rad_ = 0.0;  // the planner's heading, refreshed every few ticks
  int ticks_since_plan_ = 0;
  Eigen::Vector2d progress_from_m_ = Eigen::Vector2d::Zero();  // where it last made progress
  double progress_since_s_ = 0.0;
};

/// Seeds of the straight-path scenes the trainer walks (Table 4 evaluates on others).
inline constexpr uint64_t kFootholdTrainSeed = 300000;
/// Seeds of the indoor scenes it walks (`indoor_share`): 5000000-5499999, apart from the test
/// seeds, the navigation trainer's and evaluations' ranges and the straight paths'.
inline constexpr uint64_t kFootholdIndoorSeed = 5000000;

struct FootholdLogRow {
  std::string event;  ///< update | snapshot | classes
  int samples = 0;
  uint64_t steps = 0;
  double success_share = 0.0;  ///< collision-free steps / steps so far
  double loss = 0.0;
  double accuracy = 0.0;  ///< on the samples trained on (training accuracy)
  /// update: the net before it, on the samples collected since the previous update, which it
  /// had not trained on (the generalisation check; NaN at the first update)
  double unseen_accuracy = std::numeric_limits<double>::quiet_NaN();
  /// the share of those samples with their most common label: what a net that always answered
  /// it would score (the bar unseen_accuracy has to clear to say the image told it something)
  double unseen_majority = std::numeric_limits<double>::quiet_NaN();
  /// counterfactual labels (NaN otherwise): of those samples, the share where the class the
  /// net picks steps free, and where no adaptation (class 0) does. Their difference is what the
  /// net adds at lift-offs it has never seen (the samples keep class 0's free steps at
  /// counterfactual_nominal_keep, so the shares are not the rig's rates)
  double unseen_free = std::numeric_limits<double>::quiet_NaN();
  double unseen_nominal_free = std::numeric_limits<double>::quiet_NaN();
  double elapsed_s = 0.0;
  std::string path;
};

/// Thrown by train_foothold when `stop` returned true: every sample collected is in the buffer
/// and foothold_latest.pt is the last whole update; a rerun on the folder continues.
struct FootholdTrainingStopped : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Runs (or resumes) Algorithm 1 into `out_dir`: foothold_buffer.qnrec (the experience buffer,
/// appended as it grows), foothold_latest.pt after each update, foothold_policy.pt at the end,
/// foothold_n<N>.pt for each snapshot size, foothold_log.csv. Returns the final policy's path.
/// A rerun on the folder continues with the net and class table of foothold_latest.pt (its
/// profile, backbone and class count must be the run's). `stop` is asked before each sample
/// and each training epoch.
std::string train_foothold(const FootholdTrainConfig& config, const std::string& out_dir,
                           const std::string& robot_urdf, const std::string& command_line,
                           const std::function<void(const std::string&, int, int)>& progress,
                           const std::function<void(const FootholdLogRow&)>& on_row,
                           const std::function<bool()>& stop = {});

}  // namespace quadnav::perception

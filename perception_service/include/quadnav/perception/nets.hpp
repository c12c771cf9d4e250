#pragma once
// The two learned networks, their training steps and their checkpoints, behind an interface
// free of libtorch: only nets.cpp includes torch, so one translation unit pays its compile time.

#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "quadnav/perception/frozen_net.hpp"

namespace quadnav::perception {

/// A checkpoint that is missing, corrupt, of the other model, or does not match what the caller
/// needs. what() names the file and the mismatch.
/// Commands take it for bad input (exit 2); failing to write one is a std::runtime_error.
class CheckpointError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Throws CheckpointError unless `path` is a regular file: missing, or a folder, pipe or device
/// (a pipe would block its reader for ever).
void require_checkpoint_file(const std::string& path);

/// What a checkpoint says about itself: enough to use it without the command that trained it.
struct CheckpointMeta {
  std::string model;     ///< "nav", "foothold" or "foothold_rl"
  std::string backbone;  ///< nav: "depth-cnn"; foothold: resnet34 | resnet18 | small
  std::string profile;   ///< the training profile: paper | quick | test
  std::string git_commit;
  std::string created_utc;
  std::string command;  ///< the command line that trained it
  int input_width = 0;  ///< pixels the net takes (after any resize of the camera frame)
  int input_height = 0;
  int classes = 0;  ///< nav: actions; foothold: offset classes
  /// nav: the (v, yaw rate) of each action, 2 per class. foothold: A_t of the front feet for
  /// each class, 6 per class (FR x, y, z, FL x, y, z), metres in the body frame.
  std::vector<double> label_positions;
  double input_offset = 0.0;  ///< the net sees (value - offset) * scale
  double input_scale = 1.0;
  uint64_t trained_samples = 0;              ///< env steps (nav) or buffer samples (foothold) seen
  uint64_t updates = 0;                      ///< optimiser updates so far
  std::map<std::string, std::string> extra;  ///< free-form notes (training curve summary, ...)
};

/// The nominal margin of a foothold checkpoint that records none (those trained before
/// `quadnav train foothold --nominal-margin` existed), and that command's default: chosen for
/// Algorithm 1's classifier on unseen selection seeds, checked on others (docs/benchmarks.md,
/// "foothold decision rule").
inline constexpr double kDefaultNominalMarginNats = 1.0;

/// Threads libtorch uses inside one forward or backward pass, for the calling thread. The
/// OpenMP team size is per thread: a thread that did not call this runs oneDNN's convolutions
/// on every core, whatever the main thread set. Every thread that runs a net calls it first.
void set_torch_threads(int threads);
int torch_threads();

// ---------------------------------------------------------------------------------------------
// Navigation policy (Ren et al. 2023, section 5.2.1)

/// The navigation policy's shape. The paper's: a 128 x 128 depth frame, 3 task inputs.
struct NavNetSpec {
  int depth_size = 128;  ///< square depth input; the paper's 128, the quick profile 64
  int task_dims = 3;
  int actions = 25;
};

/// One PPO update's data: `n` samples laid out row-major.
struct PpoBatch {
  int n = 0;
  std::vector<float> depth;       ///< n * depth_size^2, already normalised
  std::vector<float> task;        ///< n * task_dims
  std::vector<int64_t> actions;   ///< n
  std::vector<float> log_prob;    ///< n: of the action under the policy that took it
  std::vector<float> advantages;  ///< n
  std::vector<float> returns;     ///< n
  std::vector<float> old_values;  ///< n
  /// n, or empty: the privileged planner's action at each state, for PpoConfig::imitation_coef
  std::vector<int64_t> expert_actions;
};

struct PpoConfig {
  int epochs = 4;
  int minibatch = 512;
  double learning_rate = 1e-4;  ///< the paper's
  double clip = 0.2;
  double value_coef = 0.5;
  double entropy_coef = 0.01;
  double max_grad_norm = 0.5;
  /// Weight of a cross-entropy term towards PpoBatch::expert_actions (0: plain PPO). It keeps
  /// the policy near the planner it was cloned from while PPO improves on it.
  double imitation_coef = 0.0;
};

struct UpdateStats {
  double policy_loss = 0.0;
  double value_loss = 0.0;
  double entropy = 0.0;
  double approx_kl = 0.0;
  double clip_fraction = 0.0;
  double accuracy = 0.0;  ///< behaviour cloning: share of expert actions the policy picks
  int minibatches = 0;
};

/// Conv encoder (1,32,8,4,pad 2)(32,64,4,2,pad 1)(64,64,3,1) on the depth frame, task MLP
/// (3,256)(256,256), merged MLP (128,128), then a discrete action head and a value head.
class NavNet final {
 public:
  /// A freshly initialised net (weights from `seed`).
  NavNet(const NavNetSpec& spec, uint64_t seed);
  /// Loads a checkpoint written by save(); throws CheckpointError when the file is missing,
  /// corrupt or not a navigation policy.
  static NavNet load(const std::string& path);
  ~NavNet();
  NavNet(NavNet&&) noexcept;
  NavNet& operator=(NavNet&&) noexcept;

  /// Writes the weights, the optimiser state (for resuming; `with_optimizer`) and `meta`
  /// (model, classes and input size are filled in from the spec) atomically: a temporary file
  /// renamed over `path`.
  void save(const std::string& path, CheckpointMeta meta, bool with_optimizer = true) const;

  const NavNetSpec& spec() const;
  const CheckpointMeta& meta() const;  ///< as loaded (empty for a fresh net)

  /// Action logits (n * actions) and values (n) for `n` samples, without gradients.
  void forward(const float* depth, const float* task, int n, std::vector<float>* logits,
               std::vector<float>* values) const;

  /// A copy of the weights as they are now, for deciding on one frame at a time without
  /// libtorch (frozen_net.hpp).
  FrozenNavNet frozen() const;

  /// Clipped-surrogate PPO on `batch` for config.epochs passes in shuffled minibatches.
  UpdateStats ppo_update(const PpoBatch& batch, const PpoConfig& config, uint64_t seed);

  /// Behaviour cloning: cross-entropy towards `expert_actions`, plus value regression towards
  /// `returns` when it is not empty. One pass over the n samples in shuffled minibatches.
  UpdateStats bc_update(const std::vector<float>& depth, const std::vector<float>& task,
                        const std::vector<int64_t>& expert_actions,
                        const std::vector<float>& returns, int minibatch, double learning_rate,
                        uint64_t seed);

 private:
  struct Impl;
  explicit NavNet(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// ---------------------------------------------------------------------------------------------
// Foothold adaptation classifier (Ren et al. 2023, section 4.2)

/// The foothold classifier's shape: a gray image in, a class of front-foot offsets out.
struct FootholdNetSpec {
  std::string backbone = "resnet34";  ///< resnet34 (the paper) | resnet18 | small
  int input_size = 64;
  int classes = 4;
};

/// A_t of both front feet, FR then FL, each (x, y, z) metres in the body frame.
using FrontOffsets = std::array<float, 6>;

/// Backbones FootholdNet accepts.
const std::vector<std::string>& foothold_backbones();

struct ClassifierTrainConfig {
  int epochs = 100;  ///< the paper's 100 per update
  int batch = 32;    ///< the paper's
  double learning_rate = 1e-4;
};

class FootholdNet final {
 public:
  /// Throws std::invalid_argument for an unknown backbone, a size under 16 or fewer than 2
  /// classes.
  FootholdNet(const FootholdNetSpec& spec, uint64_t seed);
  static FootholdNet load(const std::string& path);
  ~FootholdNet();
  FootholdNet(FootholdNet&&) noexcept;
  FootholdNet& operator=(FootholdNet&&) noexcept;

  void save(const std::string& path, CheckpointMeta meta, bool with_optimizer = true) const;
  const FootholdNetSpec& spec() const;
  const CheckpointMeta& meta() const;

  /// Class logits (n * classes) for n images of input_size^2 gray levels (0-255).
  std::vector<float> logits(const uint8_t* gray, int n) const;

  /// A copy of the weights as they are now, batch norm as in eval mode (frozen_net.hpp).
  FrozenFootholdNet frozen() const;

  /// Supervised training on n labelled images; `progress` (may be empty) is called after each
  /// epoch with (epoch, mean loss, training accuracy) and may return false to stop early.
  UpdateStats train(const std::vector<uint8_t>& gray, const std::vector<int64_t>& labels,
                    const ClassifierTrainConfig& config, uint64_t seed,
                    const std::function<bool(int, double, double)>& progress = {});

 private:
  struct Impl;
  explicit FootholdNet(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// ---------------------------------------------------------------------------------------------
// RL foothold policy (the paper's baseline 3, after [41]): actor-critic on image + proprioception

/// The RL foothold policy's shape: a gray foothold image and a proprioceptive vector in, a
/// categorical over foothold actions and a value out.
struct FootholdRlNetSpec {
  int input_size = 64;    ///< the foothold camera's square gray frame
  int proprio_dims = 28;  ///< see proprio_observation() in policies.hpp
  int actions = 9;        ///< the zero offset and the 8 label positions
};

/// One PPO update's data for FootholdRlNet: `n` samples laid out row-major.
struct FootholdRlBatch {
  int n = 0;
  std::vector<uint8_t> gray;      ///< n * input_size^2 gray levels (0-255)
  std::vector<float> proprio;     ///< n * proprio_dims, already normalised
  std::vector<int64_t> actions;   ///< n
  std::vector<float> log_prob;    ///< n: of the action under the policy that took it
  std::vector<float> advantages;  ///< n
  std::vector<float> returns;     ///< n
  std::vector<float> old_values;  ///< n
};

/// The `small` backbone's four stride-2 3x3 convolutions (16, 32, 64, 64) without batch norm
/// (PPO's probability ratio needs the same function at rollout and update), global average
/// pooling; a proprioception MLP (proprio_dims, 64)(64, 64); merged (128, 128); then a
/// categorical action head and a value head. Checkpoint model kind "foothold_rl".
class FootholdRlNet final {
 public:
  /// Throws std::invalid_argument for a size under 16, no proprio inputs or fewer than 2
  /// actions.
  FootholdRlNet(const FootholdRlNetSpec& spec, uint64_t seed);
  /// Throws CheckpointError when the file is missing, corrupt or not a "foothold_rl" policy.
  static FootholdRlNet load(const std::string& path);
  ~FootholdRlNet();
  FootholdRlNet(FootholdRlNet&&) noexcept;
  FootholdRlNet& operator=(FootholdRlNet&&) noexcept;

  /// As NavNet::save; model, backbone, input size, classes and the gray normalisation are
  /// filled in from the spec, extra["proprio_dims"] too.
  void save(const std::string& path, CheckpointMeta meta, bool with_optimizer = true) const;
  const FootholdRlNetSpec& spec() const;
  const CheckpointMeta& meta() const;

  /// Action logits (n * actions) and values (n) for n samples, without gradients.
  void forward(const uint8_t* gray, const float* proprio, int n, std::vector<float>* logits,
               std::vector<float>* values) const;

  /// A copy of the weights as they are now (frozen_net.hpp).
  FrozenFootholdRlNet frozen() const;

  /// Clipped-surrogate PPO on `batch`, as NavNet::ppo_update.
  UpdateStats ppo_update(const FootholdRlBatch& batch, const PpoConfig& config, uint64_t seed);

 private:
  struct Impl;
  explicit FootholdRlNet(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// The gray normalisation every foothold net uses: (value / 255 - 0.5) * 4.
inline constexpr double kGrayOffset = 127.5;
inline constexpr double kGrayScale = 4.0 / 255.0;

}  // namespace quadnav::perception

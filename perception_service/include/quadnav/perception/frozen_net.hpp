#pragma once
// Inference-only copies of the perception nets, run on the CPU without libtorch.
//
// A policy decides on one frame at a time. libtorch spends most of such a small forward pass on
// dispatching, allocating and packing, not on arithmetic: the navigation net and the `small`
// foothold classifier are a few million multiply-adds each. A frozen net holds its weights in
// plain arrays (batch norm folded into the convolutions), convolves by im2col and one BLAS
// matrix product per layer, multiplies its fully connected layers as matrix-vector products and
// reuses its buffers, so a decision allocates nothing once the first has run.
//
// NavNet::frozen(), FootholdNet::frozen() and FootholdRlNet::frozen() build them from a net's
// weights as they are at that moment (batch norm as in eval mode); training the net afterwards
// does not change the copy. Results agree with the libtorch forward pass to float rounding
// (tests/perception/nets_test.cpp checks every backbone). One frozen net serves one thread at a
// time: forward() writes its buffers.

#include <cstdint>
#include <optional>
#include <vector>

namespace quadnav::perception {

/// A 2-D convolution over a (channels, height, width) activation, batch norm folded in.
struct FrozenConv {
  int in = 0;   ///< input channels
  int out = 0;  ///< output channels
  int kernel = 1;
  int stride = 1;
  int pad = 0;
  bool relu = false;          ///< max(0, .) after the bias
  std::vector<float> weight;  ///< out x in x kernel x kernel (libtorch's order)
  std::vector<float> bias;    ///< out
};

/// y = W x + b, then max(0, .) when relu.
struct FrozenLinear {
  int in = 0;
  int out = 0;
  bool relu = false;
  std::vector<float> weight;  ///< out x in, row-major
  std::vector<float> bias;    ///< out
};

/// Throws std::invalid_argument naming `what` when the layer's arrays do not match its shape.
void check_layer(const FrozenConv& c, const char* what);
void check_layer(const FrozenLinear& l, const char* what);

/// A feature extractor: convolutions, 3x3 stride-2 max pooling, residual blocks and a final
/// global average pool, in order.
class FrozenFeatures final {
 public:
  void add_conv(FrozenConv conv);
  /// max over 3 x 3 windows, stride 2, padding 1 (ResNet's stem)
  void add_max_pool();
  /// max(0, conv2(conv1(x)) + shortcut(x)); the shortcut is `down` (a 1x1 convolution) or x
  /// itself. conv1 carries its own ReLU, conv2 none.
  void add_residual(FrozenConv conv1, FrozenConv conv2, std::optional<FrozenConv> down);
  /// the mean of each channel: the output is a vector of channels
  void add_global_avg_pool();

  /// Runs on one (channels, height, width) input, channel-major; returns the output, valid
  /// until the next call, and its shape. Throws std::invalid_argument when the channels do not
  /// match the first layer or a layer would leave no pixels.
  const std::vector<float>& forward(const float* input, int channels, int height, int width,
                                    int* out_channels, int* out_height, int* out_width);

  bool empty() const { return stages_.empty(); }

 private:
  enum class Kind { kConv, kMaxPool, kResidual, kGlobalAvgPool };
  struct Stage {
    Kind kind = Kind::kConv;
    FrozenConv conv;   ///< kConv; kResidual: its first convolution
    FrozenConv conv2;  ///< kResidual
    std::optional<FrozenConv> down;
  };
  std::vector<Stage> stages_;
  // ping-pong activations and the residual blocks' temporaries, kept between calls
  std::vector<float> a_, b_, mid_, shortcut_, cols_;
};

/// The navigation policy's net (NavNet) frozen: logits over the actions and the value.
class FrozenNavNet final {
 public:
  int depth_size = 0;  ///< square depth input, one channel
  int task_dims = 0;
  FrozenFeatures encoder;  ///< its output is flattened channel-major
  FrozenLinear task1, task2, merge1, merge2, pi, v;

  /// One sample: depth_size^2 normalised depths and task_dims task inputs. `logits` gets
  /// pi.out values; `value` (may be null) the value estimate.
  void forward(const float* depth, const float* task, std::vector<float>* logits, float* value);

 private:
  std::vector<float> t1_, t2_, merged_, h1_, h2_;
};

/// The foothold classifier (FootholdNet) frozen: class logits for one gray image.
class FrozenFootholdNet final {
 public:
  int input_size = 0;
  FrozenFeatures features;  ///< ends in a global average pool
  FrozenLinear fc;

  /// input_size^2 gray levels (0-255), normalised as the net was trained (kGrayOffset,
  /// kGrayScale); `logits` gets fc.out values.
  void forward(const uint8_t* gray, std::vector<float>* logits);

 private:
  std::vector<float> input_;
};

/// The RL foothold policy's net (FootholdRlNet) frozen.
class FrozenFootholdRlNet final {
 public:
  int input_size = 0;
  int proprio_dims = 0;
  FrozenFeatures features;  ///< ends in a global average pool
  FrozenLinear proprio1, proprio2, merge1, merge2, pi, v;

  void forward(const uint8_t* gray, const float* proprio, std::vector<float>* logits, float* value);

 private:
  std::vector<float> input_, p1_, p2_, merged_, h1_, h2_;
};

}  // namespace quadnav::perception

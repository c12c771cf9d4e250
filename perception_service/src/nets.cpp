// The only translation unit that includes libtorch (about 40 s to compile): the navigation
// policy, the foothold classifier, their updates and their checkpoint files.

#include "quadnav/perception/nets.hpp"

#include <dlfcn.h>
#include <malloc.h>

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <mutex>
#include <numeric>
#include <random>

#include <fmt/format.h>

#include "quadnav/perception/checkpoint_meta.hpp"
#include "quadnav/perception/frozen_net.hpp"

namespace quadnav::perception {
namespace {

namespace nn = torch::nn;
namespace F = torch::nn::functional;

// glibc returns big tensor buffers to the OS on every free and faults them back in on the next
// pass; keeping them in the heap makes training steps several times steadier.
void tune_malloc_once() {
  static std::once_flag once;
  std::call_once(once, [] {
    mallopt(M_MMAP_THRESHOLD, 256 << 20);
    mallopt(M_TRIM_THRESHOLD, 512 << 20);
  });
}

std::vector<int64_t> shuffled(int n, uint64_t seed) {
  std::vector<int64_t> idx(static_cast<size_t>(n));
  std::iota(idx.begin(), idx.end(), 0);
  std::mt19937_64 rng(seed);
  for (int i = n - 1; i > 0; --i) {  // Fisher-Yates with our own draw: the same everywhere
    const auto j = static_cast<int>(rng() % static_cast<uint64_t>(i + 1));
    std::swap(idx[i], idx[j]);
  }
  return idx;
}

torch::Tensor rows(const torch::Tensor& all, const std::vector<int64_t>& idx, size_t from,
                   size_t to) {
  const std::vector<int64_t> part(idx.begin() + static_cast<long>(from),
                                  idx.begin() + static_cast<long>(to));
  return all.index_select(0, torch::tensor(part, torch::kLong));
}

void set_lr(torch::optim::Adam& opt, double lr) {
  for (auto& group : opt.param_groups()) {
    static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);
  }
}

void save_archive(const std::string& path, const nn::Module& module,
                  const torch::optim::Optimizer* opt, const CheckpointMeta& meta) {
  torch::serialize::OutputArchive archive;
  archive.write("meta", c10::IValue(encode_meta(meta)));
  torch::serialize::OutputArchive net;
  module.save(net);
  archive.write("net", net);
  if (opt) {
    torch::serialize::OutputArchive optim;
    opt->save(optim);
    archive.write("optim", optim);
  }
  const std::string tmp = path + ".tmp";
  try {
    archive.save_to(tmp);
  } catch (const c10::Error& e) {
    throw std::runtime_error(
        fmt::format("{}: cannot write the checkpoint: {}", path, e.what_without_backtrace()));
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec)
    throw std::runtime_error(
        fmt::format("{}: cannot write the checkpoint: {}", path, ec.message()));
}

// Opens `path` and returns its metadata; `archive` stays open for the weights.
CheckpointMeta open_archive(const std::string& path, const std::string& model,
                            torch::serialize::InputArchive& archive) {
  require_checkpoint_file(path);
  try {
    archive.load_from(path);
    c10::IValue text;
    archive.read("meta", text);
    CheckpointMeta meta = decode_meta(text.toStringRef(), path);
    require_meta(meta, path, model);
    return meta;
  } catch (const c10::Error& e) {
    throw CheckpointError(fmt::format("{}: not a readable checkpoint (corrupt or truncated?): {}",
                                      path, e.what_without_backtrace()));
  }
}

void load_weights(const std::string& path, torch::serialize::InputArchive& archive,
                  nn::Module& module, torch::optim::Optimizer& opt) {
  try {
    torch::serialize::InputArchive net;
    archive.read("net", net);
    module.load(net);
    torch::serialize::InputArchive optim;
    if (archive.try_read("optim", optim)) opt.load(optim);
  } catch (const c10::Error& e) {
    throw CheckpointError(
        fmt::format("{}: weights do not match the network its metadata "
                    "describes: {}",
                    path, e.what_without_backtrace()));
  }
}

// Clipped-surrogate PPO (Schulman et al. 2017) for config.epochs passes over n samples in
// shuffled minibatches: the one update both PPO-trained nets use. `forward` maps a minibatch's
// sample indices (a kLong tensor) to its (logits, values).
using PpoForward = std::function<std::pair<torch::Tensor, torch::Tensor>(const torch::Tensor&)>;
UpdateStats run_ppo(nn::Module& module, torch::optim::Adam& opt, int n, const int64_t* actions_p,
                    const float* log_prob_p, const float* advantages_p, const float* returns_p,
                    const PpoConfig& c, uint64_t seed, const PpoForward& forward,
                    const int64_t* expert_p = nullptr) {
  set_lr(opt, c.learning_rate);
  auto actions = torch::from_blob(const_cast<int64_t*>(actions_p), {n}, torch::kLong);
  auto old_logp = torch::from_blob(const_cast<float*>(log_prob_p), {n});
  auto adv_all = torch::from_blob(const_cast<float*>(advantages_p), {n});
  auto ret_all = torch::from_blob(const_cast<float*>(returns_p), {n});
  const bool imitate = expert_p != nullptr && c.imitation_coef > 0.0;
  torch::Tensor expert_all;
  if (imitate) expert_all = torch::from_blob(const_cast<int64_t*>(expert_p), {n}, torch::kLong);
  UpdateStats st;
  const int mb = std::max(1, std::min(c.minibatch, n));
  for (int epoch = 0; epoch < c.epochs; ++epoch) {
    const auto idx = shuffled(n, seed + static_cast<uint64_t>(epoch) * 7919);
    for (size_t from = 0; from + mb <= static_cast<size_t>(n); from += mb) {
      const size_t to = from + mb;
      const std::vector<int64_t> part(idx.begin() + static_cast<long>(from),
                                      idx.begin() + static_cast<long>(to));
      const auto sel = torch::tensor(part, torch::kLong);
      auto [logits, value] = forward(sel);
      auto logp_all = torch::log_softmax(logits, 1);
      auto a = actions.index_select(0, sel);
      auto logp = logp_all.gather(1, a.unsqueeze(1)).squeeze(1);
      auto adv = adv_all.index_select(0, sel);
      adv = (adv - adv.mean()) / (adv.std() + 1e-8);
      auto old = old_logp.index_select(0, sel);
      auto ratio = torch::exp(logp - old);
      auto surrogate =
          torch::min(ratio * adv, torch::clamp(ratio, 1.0 - c.clip, 1.0 + c.clip) * adv);
      auto policy_loss = -surrogate.mean();
      auto value_loss = 0.5 * (value - ret_all.index_select(0, sel)).pow(2).mean();
      auto entropy = -(logp_all.exp() * logp_all).sum(1).mean();
      auto loss = policy_loss + c.value_coef * value_loss - c.entropy_coef * entropy;
      torch::Tensor expert;
      if (imitate) {
        expert = expert_all.index_select(0, sel);
        loss = loss + c.imitation_coef * torch::nll_loss(logp_all, expert);
      }
      opt.zero_grad();
      loss.backward();
      nn::utils::clip_grad_norm_(module.parameters(), c.max_grad_norm);
      opt.step();
      torch::NoGradGuard guard;
      st.policy_loss += policy_loss.item<double>();
      st.value_loss += value_loss.item<double>();
      st.entropy += entropy.item<double>();
      st.approx_kl += (old - logp).mean().item<double>();
      st.clip_fraction += ((ratio - 1.0).abs() > c.clip).to(torch::kFloat).mean().item<double>();
      if (imitate) {
        st.accuracy += (logits.argmax(1) == expert).to(torch::kFloat).mean().item<double>();
      }
      ++st.minibatches;
    }
  }
  if (st.minibatches > 0) {
    const double k = 1.0 / st.minibatches;
    st.policy_loss *= k;
    st.value_loss *= k;
    st.entropy *= k;
    st.approx_kl *= k;
    st.clip_fraction *= k;
    st.accuracy *= k;
  }
  return st;
}

// ---- navigation policy ----------------------------------------------------------------------

int conv_out(int in, int kernel, int stride, int pad) {
  return (in + 2 * pad - kernel) / stride + 1;
}

struct NavModuleImpl : nn::Module {
  explicit NavModuleImpl(const NavNetSpec& s) {
    conv1 = register_module("conv1", nn::Conv2d(nn::Conv2dOptions(1, 32, 8).stride(4).padding(2)));
    conv2 = register_module("conv2", nn::Conv2d(nn::Conv2dOptions(32, 64, 4).stride(2).padding(1)));
    conv3 = register_module("conv3", nn::Conv2d(nn::Conv2dOptions(64, 64, 3).stride(1)));
    const int side = conv_out(conv_out(conv_out(s.depth_size, 8, 4, 2), 4, 2, 1), 3, 1, 0);
    if (side < 1) throw std::invalid_argument("depth_size too small for the conv encoder");
    task1 = register_module("task1", nn::Linear(s.task_dims, 256));
    task2 = register_module("task2", nn::Linear(256, 256));
    merge1 = register_module("merge1", nn::Linear(64 * side * side + 256, 128));
    merge2 = register_module("merge2", nn::Linear(128, 128));
    pi = register_module("pi", nn::Linear(128, s.actions));
    v = register_module("v", nn::Linear(128, 1));
    for (auto& p : named_parameters()) {
      if (p.key().find("weight") != std::string::npos) {
        nn::init::orthogonal_(p.value(), std::sqrt(2.0));
      } else {
        nn::init::zeros_(p.value());
      }
    }
    // small initial logits: the fresh policy is near uniform (standard PPO practice)
    torch::NoGradGuard guard;
    pi->weight.mul_(0.005);
    v->weight.mul_(0.5);
  }
  std::pair<torch::Tensor, torch::Tensor> forward(torch::Tensor depth, torch::Tensor task) {
    auto x = torch::relu(conv1(depth));
    x = torch::relu(conv2(x));
    x = torch::relu(conv3(x)).flatten(1);
    auto t = torch::relu(task2(torch::relu(task1(task))));
    auto h = torch::relu(merge2(torch::relu(merge1(torch::cat({x, t}, 1)))));
    return {pi(h), v(h).squeeze(1)};
  }
  nn::Conv2d conv1{nullptr}, conv2{nullptr}, conv3{nullptr};
  nn::Linear task1{nullptr}, task2{nullptr}, merge1{nullptr}, merge2{nullptr}, pi{nullptr},
      v{nullptr};
};
TORCH_MODULE(NavModule);

// ---- foothold classifier --------------------------------------------------------------------

struct BasicBlockImpl : nn::Module {
  BasicBlockImpl(int in, int out, int stride) {
    conv1 = register_module(
        "conv1", nn::Conv2d(nn::Conv2dOptions(in, out, 3).stride(stride).padding(1).bias(false)));
    bn1 = register_module("bn1", nn::BatchNorm2d(out));
    conv2 =
        register_module("conv2", nn::Conv2d(nn::Conv2dOptions(out, out, 3).padding(1).bias(false)));
    bn2 = register_module("bn2", nn::BatchNorm2d(out));
    if (stride != 1 || in != out) {
      down = register_module(
          "down",
          nn::Sequential(nn::Conv2d(nn::Conv2dOptions(in, out, 1).stride(stride).bias(false)),
                         nn::BatchNorm2d(out)));
    }
  }
  torch::Tensor forward(torch::Tensor x) {
    auto y = torch::relu(bn1(conv1(x)));
    y = bn2(conv2(y));
    return torch::relu(y + (down ? down->forward(x) : x));
  }
  nn::Conv2d conv1{nullptr}, conv2{nullptr};
  nn::BatchNorm2d bn1{nullptr}, bn2{nullptr};
  nn::Sequential down{nullptr};
};
TORCH_MODULE(BasicBlock);

struct FootholdModuleImpl : nn::Module {
  explicit FootholdModuleImpl(const FootholdNetSpec& s) {
    nn::Sequential f;
    int width = 0;
    if (s.backbone == "small") {
      int in = 1;
      for (int out : {16, 32, 64, 64}) {
        f->push_back(nn::Conv2d(nn::Conv2dOptions(in, out, 3).stride(2).padding(1).bias(false)));
        f->push_back(nn::BatchNorm2d(out));
        f->push_back(nn::ReLU());
        in = out;
      }
      width = 64;
    } else {
      // ResNet (He et al. 2016): the 7x7 stem, then stages of basic blocks
      const std::vector<int> blocks =
          s.backbone == "resnet34" ? std::vector<int>{3, 4, 6, 3} : std::vector<int>{2, 2, 2, 2};
      f->push_back(nn::Conv2d(nn::Conv2dOptions(1, 64, 7).stride(2).padding(3).bias(false)));
      f->push_back(nn::BatchNorm2d(64));
      f->push_back(nn::ReLU());
      f->push_back(nn::MaxPool2d(nn::MaxPool2dOptions(3).stride(2).padding(1)));
      int in = 64;
      const int outs[4] = {64, 128, 256, 512};
      for (int stage = 0; stage < 4; ++stage) {
        for (int b = 0; b < blocks[stage]; ++b) {
          f->push_back(BasicBlock(in, outs[stage], b == 0 && stage > 0 ? 2 : 1));
          in = outs[stage];
        }
      }
      width = 512;
    }
    f->push_back(nn::AdaptiveAvgPool2d(nn::AdaptiveAvgPool2dOptions(1)));
    f->push_back(nn::Flatten());
    features = register_module("features", f);
    fc = register_module("fc", nn::Linear(width, s.classes));
  }
  torch::Tensor forward(torch::Tensor x) { return fc(features->forward(x)); }
  nn::Sequential features{nullptr};
  nn::Linear fc{nullptr};
};
TORCH_MODULE(FootholdModule);

// ---- RL foothold policy ---------------------------------------------------------------------

struct FootholdRlModuleImpl : nn::Module {
  explicit FootholdRlModuleImpl(const FootholdRlNetSpec& s) {
    nn::Sequential f;
    int in = 1;
    for (int out : {16, 32, 64, 64}) {
      f->push_back(nn::Conv2d(nn::Conv2dOptions(in, out, 3).stride(2).padding(1)));
      f->push_back(nn::ReLU());
      in = out;
    }
    f->push_back(nn::AdaptiveAvgPool2d(nn::AdaptiveAvgPool2dOptions(1)));
    f->push_back(nn::Flatten());
    features = register_module("features", f);
    proprio1 = register_module("proprio1", nn::Linear(s.proprio_dims, 64));
    proprio2 = register_module("proprio2", nn::Linear(64, 64));
    merge1 = register_module("merge1", nn::Linear(64 + 64, 128));
    merge2 = register_module("merge2", nn::Linear(128, 128));
    pi = register_module("pi", nn::Linear(128, s.actions));
    v = register_module("v", nn::Linear(128, 1));
    for (auto& p : named_parameters()) {
      if (p.key().find("weight") != std::string::npos) {
        nn::init::orthogonal_(p.value(), std::sqrt(2.0));
      } else {
        nn::init::zeros_(p.value());
      }
    }
    // near-uniform initial policy, as NavModule
    torch::NoGradGuard guard;
    pi->weight.mul_(0.005);
    v->weight.mul_(0.5);
  }
  std::pair<torch::Tensor, torch::Tensor> forward(torch::Tensor gray, torch::Tensor proprio) {
    auto x = features->forward(gray);
    auto p = torch::relu(proprio2(torch::relu(proprio1(proprio))));
    auto h = torch::relu(merge2(torch::relu(merge1(torch::cat({x, p}, 1)))));
    return {pi(h), v(h).squeeze(1)};
  }
  nn::Sequential features{nullptr};
  nn::Linear proprio1{nullptr}, proprio2{nullptr}, merge1{nullptr}, merge2{nullptr}, pi{nullptr},
      v{nullptr};
};
TORCH_MODULE(FootholdRlModule);

// ---- frozen copies (frozen_net.hpp) ---------------------------------------------------------

std::vector<float> float_values(const torch::Tensor& t) {
  const torch::Tensor c = t.detach().to(torch::kFloat).contiguous();
  return {c.data_ptr<float>(), c.data_ptr<float>() + c.numel()};
}

// A square convolution with one stride and padding in both directions, and the batch norm
// after it (eval mode: its running statistics) folded into its weights and bias.
FrozenConv freeze_conv(const nn::Conv2dImpl& conv, const nn::BatchNorm2dImpl* bn, bool relu) {
  const auto& o = conv.options;
  const auto* pad = c10::get_if<torch::ExpandingArray<2>>(&o.padding());
  if (pad == nullptr || (*o.kernel_size())[0] != (*o.kernel_size())[1] ||
      (*o.stride())[0] != (*o.stride())[1] || (**pad)[0] != (**pad)[1] || (*o.dilation())[0] != 1 ||
      (*o.dilation())[1] != 1 || o.groups() != 1) {
    throw std::invalid_argument(
        "freeze: a convolution that is not square, or is dilated, "
        "grouped or padded by mode");
  }
  FrozenConv c;
  c.in = static_cast<int>(o.in_channels());
  c.out = static_cast<int>(o.out_channels());
  c.kernel = static_cast<int>((*o.kernel_size())[0]);
  c.stride = static_cast<int>((*o.stride())[0]);
  c.pad = static_cast<int>((**pad)[0]);
  c.relu = relu;
  c.weight = float_values(conv.weight);
  c.bias = conv.bias.defined() ? float_values(conv.bias) : std::vector<float>(c.out, 0.0f);
  if (bn != nullptr) {
    const std::vector<float> mean = float_values(bn->running_mean);
    const std::vector<float> var = float_values(bn->running_var);
    const std::vector<float> gamma = float_values(bn->weight);
    const std::vector<float> beta = float_values(bn->bias);
    const size_t per = c.weight.size() / static_cast<size_t>(c.out);
    for (size_t k = 0; k < static_cast<size_t>(c.out); ++k) {
      const float scale = gamma[k] / std::sqrt(var[k] + static_cast<float>(bn->options.eps()));
      for (size_t i = 0; i < per; ++i) c.weight[k * per + i] *= scale;
      c.bias[k] = (c.bias[k] - mean[k]) * scale + beta[k];
    }
  }
  return c;
}

FrozenLinear freeze_linear(const nn::Linear& l, bool relu) {
  FrozenLinear f;
  f.in = static_cast<int>(l->options.in_features());
  f.out = static_cast<int>(l->options.out_features());
  f.relu = relu;
  f.weight = float_values(l->weight);
  f.bias = float_values(l->bias);
  return f;
}

template <typename Block>
FrozenFeatures freeze_sequential(const nn::Sequential& seq) {
  FrozenFeatures f;
  const auto children = seq->children();
  for (size_t i = 0; i < children.size(); ++i) {
    const auto& m = children[i];
    if (const auto* conv = m->as<nn::Conv2dImpl>()) {
      const nn::BatchNorm2dImpl* bn =
          i + 1 < children.size() ? children[i + 1]->as<nn::BatchNorm2dImpl>() : nullptr;
      if (bn != nullptr) ++i;
      const bool relu = i + 1 < children.size() && children[i + 1]->as<nn::ReLUImpl>() != nullptr;
      if (relu) ++i;
      f.add_conv(freeze_conv(*conv, bn, relu));
    } else if (const auto* pool = m->as<nn::MaxPool2dImpl>()) {
      const auto& o = pool->options;
      if ((*o.kernel_size())[0] != 3 || (*o.stride())[0] != 2 || (*o.padding())[0] != 1) {
        throw std::invalid_argument("freeze: a max pool other than 3x3, stride 2, padding 1");
      }
      f.add_max_pool();
    } else if (const auto* block = m->as<Block>()) {
      std::optional<FrozenConv> down;
      if (block->down) {
        const auto parts = block->down->children();
        down = freeze_conv(*parts.at(0)->template as<nn::Conv2dImpl>(),
                           parts.at(1)->template as<nn::BatchNorm2dImpl>(), false);
      }
      f.add_residual(freeze_conv(*block->conv1, block->bn1.get(), true),
                     freeze_conv(*block->conv2, block->bn2.get(), false), std::move(down));
    } else if (m->as<nn::AdaptiveAvgPool2dImpl>() != nullptr) {
      f.add_global_avg_pool();
    } else if (m->as<nn::FlattenImpl>() == nullptr) {
      throw std::invalid_argument("freeze: a layer the frozen nets do not have: " + m->name());
    }
  }
  return f;
}

}  // namespace

void require_checkpoint_file(const std::string& path) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec && ec != std::errc::no_such_file_or_directory) {
    throw CheckpointError(fmt::format("{}: cannot be read: {}", path, ec.message()));
  }
  if (!std::filesystem::exists(status)) {
    throw CheckpointError(fmt::format("{}: no such checkpoint file", path));
  }
  if (!std::filesystem::is_regular_file(status)) {
    throw CheckpointError(
        fmt::format("{}: not a regular file (a folder, pipe or device), so no checkpoint", path));
  }
}

void set_torch_threads(int threads) {
  threads = std::max(1, threads);
  torch::set_num_threads(threads);
  // Debian's libtorch does its matrix products in OpenBLAS, which keeps its own pthread pool,
  // sized to every core and shared by the whole process; torch::set_num_threads does not reach
  // it. Two threads running nets at once then queue on that pool and spin: two 0.3 ms nets took
  // 4-9 ms each. Its size is process-wide; the last caller sets it. Looked up, not linked, so a
  // libtorch on another BLAS works unchanged.
  using SetThreads = void (*)(int);
  static const auto openblas_set =
      reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"));
  if (openblas_set != nullptr) openblas_set(threads);
}
int torch_threads() { return torch::get_num_threads(); }

// ---- NavNet -----------------------------------------------------------------------------------

struct NavNet::Impl {
  Impl(const NavNetSpec& s, uint64_t seed)
      : spec(s),
        net((tune_malloc_once(), torch::manual_seed(seed), NavModule(s))),
        opt(net->parameters(), torch::optim::AdamOptions(1e-4).eps(1e-5)) {}
  NavNetSpec spec;
  NavModule net;
  torch::optim::Adam opt;
  CheckpointMeta meta;
  mutable std::mutex forward_mutex;  // forward() is const but torch modules are not reentrant-safe
};

namespace {
void check_nav_spec(const NavNetSpec& spec) {
  if (spec.depth_size < 36 || spec.task_dims < 1 || spec.actions < 2) {
    throw std::invalid_argument(
        fmt::format("NavNetSpec: depth_size {} (>= 36), task_dims {} "
                    "(>= 1), actions {} (>= 2)",
                    spec.depth_size, spec.task_dims, spec.actions));
  }
}
}  // namespace

NavNet::NavNet(const NavNetSpec& spec, uint64_t seed)
    : impl_((check_nav_spec(spec), std::make_unique<Impl>(spec, seed))) {}
NavNet::NavNet(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
NavNet::~NavNet() = default;
NavNet::NavNet(NavNet&&) noexcept = default;
NavNet& NavNet::operator=(NavNet&&) noexcept = default;

NavNet NavNet::load(const std::string& path) {
  torch::serialize::InputArchive archive;
  CheckpointMeta meta = open_archive(path, "nav", archive);
  if (meta.input_width != meta.input_height || meta.input_width < 36) {
    throw CheckpointError(
        fmt::format("{}: a navigation policy needs a square depth input of at "
                    "least 36, not {}x{}",
                    path, meta.input_width, meta.input_height));
  }
  NavNetSpec spec;
  spec.depth_size = meta.input_width;
  spec.actions = meta.classes;
  // written since the task observation may carry memory; a checkpoint without it has the
  // paper's 3 task inputs
  if (const auto dims = meta.extra.find("task_dims"); dims != meta.extra.end()) {
    char* end = nullptr;
    const long v = std::strtol(dims->second.c_str(), &end, 10);
    if (end == dims->second.c_str() || *end != '\0' || v < 1 || v > 4096) {
      throw CheckpointError(fmt::format("{}: extra.task_dims is '{}', not a count of task inputs",
                                        path, dims->second));
    }
    spec.task_dims = static_cast<int>(v);
  }
  auto impl = std::make_unique<Impl>(spec, 0);
  load_weights(path, archive, *impl->net, impl->opt);
  impl->meta = std::move(meta);
  return NavNet(std::move(impl));
}

void NavNet::save(const std::string& path, CheckpointMeta meta, bool with_optimizer) const {
  meta.model = "nav";
  meta.backbone = "depth-cnn";
  meta.extra["task_dims"] = std::to_string(impl_->spec.task_dims);
  meta.input_width = meta.input_height = impl_->spec.depth_size;
  meta.classes = impl_->spec.actions;
  save_archive(path, *impl_->net, with_optimizer ? &impl_->opt : nullptr, meta);
  impl_->meta = meta;
}

const NavNetSpec& NavNet::spec() const { return impl_->spec; }
const CheckpointMeta& NavNet::meta() const { return impl_->meta; }

void NavNet::forward(const float* depth, const float* task, int n, std::vector<float>* logits,
                     std::vector<float>* values) const {
  const int s = impl_->spec.depth_size;
  std::lock_guard lock(impl_->forward_mutex);
  torch::NoGradGuard guard;
  auto d = torch::from_blob(const_cast<float*>(depth), {n, 1, s, s});
  auto t = torch::from_blob(const_cast<float*>(task), {n, impl_->spec.task_dims});
  auto [lg, v] = impl_->net->forward(d, t);
  lg = lg.contiguous();
  v = v.contiguous();
  if (logits) logits->assign(lg.data_ptr<float>(), lg.data_ptr<float>() + lg.numel());
  if (values) values->assign(v.data_ptr<float>(), v.data_ptr<float>() + v.numel());
}

FrozenNavNet NavNet::frozen() const {
  std::lock_guard lock(impl_->forward_mutex);
  torch::NoGradGuard guard;
  const NavModuleImpl& m = *impl_->net;
  FrozenNavNet f;
  f.depth_size = impl_->spec.depth_size;
  f.task_dims = impl_->spec.task_dims;
  f.encoder.add_conv(freeze_conv(*m.conv1, nullptr, true));
  f.encoder.add_conv(freeze_conv(*m.conv2, nullptr, true));
  f.encoder.add_conv(freeze_conv(*m.conv3, nullptr, true));
  f.task1 = freeze_linear(m.task1, true);
  f.task2 = freeze_linear(m.task2, true);
  f.merge1 = freeze_linear(m.merge1, true);
  f.merge2 = freeze_linear(m.merge2, true);
  f.pi = freeze_linear(m.pi, false);
  f.v = freeze_linear(m.v, false);
  return f;
}

UpdateStats NavNet::ppo_update(const PpoBatch& b, const PpoConfig& c, uint64_t seed) {
  const int s = impl_->spec.depth_size;
  const int n = b.n;
  if (n <= 0 || b.depth.size() != static_cast<size_t>(n) * s * s ||
      b.task.size() != static_cast<size_t>(n) * impl_->spec.task_dims ||
      b.actions.size() != static_cast<size_t>(n) || b.log_prob.size() != b.actions.size() ||
      b.advantages.size() != b.actions.size() || b.returns.size() != b.actions.size() ||
      b.old_values.size() != b.actions.size() ||
      (!b.expert_actions.empty() && b.expert_actions.size() != b.actions.size())) {
    throw std::invalid_argument("ppo_update: batch arrays do not match n");
  }
  if (c.imitation_coef > 0.0 && b.expert_actions.empty()) {
    throw std::invalid_argument("ppo_update: imitation_coef > 0 needs the batch's expert_actions");
  }
  std::lock_guard lock(impl_->forward_mutex);
  auto depth = torch::from_blob(const_cast<float*>(b.depth.data()), {n, 1, s, s});
  auto task = torch::from_blob(const_cast<float*>(b.task.data()), {n, impl_->spec.task_dims});
  return run_ppo(
      *impl_->net, impl_->opt, n, b.actions.data(), b.log_prob.data(), b.advantages.data(),
      b.returns.data(), c, seed,
      [&](const torch::Tensor& sel) {
        return impl_->net->forward(depth.index_select(0, sel), task.index_select(0, sel));
      },
      b.expert_actions.empty() ? nullptr : b.expert_actions.data());
}

UpdateStats NavNet::bc_update(const std::vector<float>& depth_v, const std::vector<float>& task_v,
                              const std::vector<int64_t>& expert, const std::vector<float>& returns,
                              int minibatch, double learning_rate, uint64_t seed) {
  const int s = impl_->spec.depth_size;
  const int n = static_cast<int>(expert.size());
  if (n == 0 || depth_v.size() != static_cast<size_t>(n) * s * s ||
      task_v.size() != static_cast<size_t>(n) * impl_->spec.task_dims ||
      (!returns.empty() && returns.size() != expert.size())) {
    throw std::invalid_argument("bc_update: arrays do not match the number of expert actions");
  }
  std::lock_guard lock(impl_->forward_mutex);
  set_lr(impl_->opt, learning_rate);
  auto depth = torch::from_blob(const_cast<float*>(depth_v.data()), {n, 1, s, s});
  auto task = torch::from_blob(const_cast<float*>(task_v.data()), {n, impl_->spec.task_dims});
  auto actions = torch::from_blob(const_cast<int64_t*>(expert.data()), {n}, torch::kLong);
  torch::Tensor ret_all;
  if (!returns.empty()) ret_all = torch::from_blob(const_cast<float*>(returns.data()), {n});
  UpdateStats st;
  const int mb = std::max(1, std::min(minibatch, n));
  const auto idx = shuffled(n, seed);
  for (size_t from = 0; from < static_cast<size_t>(n); from += mb) {
    const size_t to = std::min(from + mb, static_cast<size_t>(n));
    auto [logits, value] =
        impl_->net->forward(rows(depth, idx, from, to), rows(task, idx, from, to));
    auto a = rows(actions, idx, from, to);
    auto loss = F::cross_entropy(logits, a);
    torch::Tensor value_loss;
    if (ret_all.defined()) {
      value_loss = 0.5 * (value - rows(ret_all, idx, from, to)).pow(2).mean();
      loss = loss + 0.5 * value_loss;
    }
    impl_->opt.zero_grad();
    loss.backward();
    nn::utils::clip_grad_norm_(impl_->net->parameters(), 1.0);
    impl_->opt.step();
    torch::NoGradGuard guard;
    st.policy_loss += loss.item<double>();
    if (value_loss.defined()) st.value_loss += value_loss.item<double>();
    st.accuracy += (logits.argmax(1) == a).to(torch::kFloat).mean().item<double>();
    ++st.minibatches;
  }
  if (st.minibatches > 0) {
    st.policy_loss /= st.minibatches;
    st.value_loss /= st.minibatches;
    st.accuracy /= st.minibatches;
  }
  return st;
}

// ---- FootholdNet ------------------------------------------------------------------------------

const std::vector<std::string>& foothold_backbones() {
  static const std::vector<std::string> names{"resnet34", "resnet18", "small"};
  return names;
}

struct FootholdNet::Impl {
  Impl(const FootholdNetSpec& s, uint64_t seed)
      : spec(s),
        net((tune_malloc_once(), torch::manual_seed(seed), FootholdModule(s))),
        opt(net->parameters(), torch::optim::AdamOptions(1e-4)) {}
  FootholdNetSpec spec;
  FootholdModule net;
  torch::optim::Adam opt;
  CheckpointMeta meta;
  mutable std::mutex mutex;
};

namespace {
void check_foothold_spec(const FootholdNetSpec& s) {
  const auto& names = foothold_backbones();
  if (std::find(names.begin(), names.end(), s.backbone) == names.end()) {
    throw std::invalid_argument(
        fmt::format("unknown foothold backbone '{}' (resnet34, resnet18, "
                    "small)",
                    s.backbone));
  }
  if (s.input_size < 16 || s.classes < 2) {
    throw std::invalid_argument(fmt::format(
        "foothold net: input_size {} (>= 16), classes {} (>= 2)", s.input_size, s.classes));
  }
}

torch::Tensor gray_tensor(const uint8_t* gray, int n, int size) {
  auto t = torch::from_blob(const_cast<uint8_t*>(gray), {n, 1, size, size}, torch::kUInt8);
  return (t.to(torch::kFloat) - kGrayOffset) * kGrayScale;
}
}  // namespace

FootholdNet::FootholdNet(const FootholdNetSpec& spec, uint64_t seed)
    : impl_((check_foothold_spec(spec), std::make_unique<Impl>(spec, seed))) {}
FootholdNet::FootholdNet(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
FootholdNet::~FootholdNet() = default;
FootholdNet::FootholdNet(FootholdNet&&) noexcept = default;
FootholdNet& FootholdNet::operator=(FootholdNet&&) noexcept = default;

FootholdNet FootholdNet::load(const std::string& path) {
  torch::serialize::InputArchive archive;
  CheckpointMeta meta = open_archive(path, "foothold", archive);
  FootholdNetSpec spec;
  spec.backbone = meta.backbone;
  spec.input_size = meta.input_width;
  spec.classes = meta.classes;
  if (meta.input_width != meta.input_height) {
    throw CheckpointError(fmt::format("{}: foothold input must be square, not {}x{}", path,
                                      meta.input_width, meta.input_height));
  }
  try {
    check_foothold_spec(spec);
  } catch (const std::invalid_argument& e) {
    throw CheckpointError(fmt::format("{}: {}", path, e.what()));
  }
  auto impl = std::make_unique<Impl>(spec, 0);
  load_weights(path, archive, *impl->net, impl->opt);
  impl->meta = std::move(meta);
  return FootholdNet(std::move(impl));
}

void FootholdNet::save(const std::string& path, CheckpointMeta meta, bool with_optimizer) const {
  meta.model = "foothold";
  meta.backbone = impl_->spec.backbone;
  meta.input_width = meta.input_height = impl_->spec.input_size;
  meta.classes = impl_->spec.classes;
  meta.input_offset = kGrayOffset;
  meta.input_scale = kGrayScale;
  std::lock_guard lock(impl_->mutex);
  save_archive(path, *impl_->net, with_optimizer ? &impl_->opt : nullptr, meta);
  impl_->meta = meta;
}

const FootholdNetSpec& FootholdNet::spec() const { return impl_->spec; }
const CheckpointMeta& FootholdNet::meta() const { return impl_->meta; }

std::vector<float> FootholdNet::logits(const uint8_t* gray, int n) const {
  std::lock_guard lock(impl_->mutex);
  torch::NoGradGuard guard;
  impl_->net->eval();
  auto out = impl_->net->forward(gray_tensor(gray, n, impl_->spec.input_size)).contiguous();
  return {out.data_ptr<float>(), out.data_ptr<float>() + out.numel()};
}

FrozenFootholdNet FootholdNet::frozen() const {
  std::lock_guard lock(impl_->mutex);
  torch::NoGradGuard guard;
  FrozenFootholdNet f;
  f.input_size = impl_->spec.input_size;
  f.features = freeze_sequential<BasicBlockImpl>(impl_->net->features);
  f.fc = freeze_linear(impl_->net->fc, false);
  return f;
}

UpdateStats FootholdNet::train(const std::vector<uint8_t>& gray, const std::vector<int64_t>& labels,
                               const ClassifierTrainConfig& c, uint64_t seed,
                               const std::function<bool(int, double, double)>& progress) {
  const int size = impl_->spec.input_size;
  const int n = static_cast<int>(labels.size());
  if (n == 0 || gray.size() != static_cast<size_t>(n) * size * size) {
    throw std::invalid_argument(fmt::format("foothold train: {} labels but {} pixels ({}x{} each)",
                                            n, gray.size(), size, size));
  }
  for (int64_t l : labels) {
    if (l < 0 || l >= impl_->spec.classes) {
      throw std::invalid_argument(
          fmt::format("foothold train: label {} outside 0..{}", l, impl_->spec.classes - 1));
    }
  }
  std::lock_guard lock(impl_->mutex);
  set_lr(impl_->opt, c.learning_rate);
  impl_->net->train();
  auto x_all = gray_tensor(gray.data(), n, size);
  auto y_all = torch::from_blob(const_cast<int64_t*>(labels.data()), {n}, torch::kLong);
  UpdateStats st;
  const int mb = std::max(2, std::min(c.batch, n));  // batch norm needs two samples
  for (int epoch = 0; epoch < c.epochs; ++epoch) {
    const auto idx = shuffled(n, seed + static_cast<uint64_t>(epoch) * 104729);
    double loss_sum = 0.0;
    double correct = 0.0;
    int seen = 0;
    for (size_t from = 0; from + mb <= static_cast<size_t>(n) || from == 0; from += mb) {
      const size_t to = std::min(from + mb, static_cast<size_t>(n));
      if (to - from < 2) break;
      auto logits = impl_->net->forward(rows(x_all, idx, from, to));
      auto y = rows(y_all, idx, from, to);
      auto loss = F::cross_entropy(logits, y);
      impl_->opt.zero_grad();
      loss.backward();
      impl_->opt.step();
      torch::NoGradGuard guard;
      const auto k = static_cast<double>(to - from);
      loss_sum += loss.item<double>() * k;
      correct += (logits.argmax(1) == y).to(torch::kFloat).sum().item<double>();
      seen += static_cast<int>(to - from);
      ++st.minibatches;
      if (to == static_cast<size_t>(n)) break;
    }
    st.policy_loss = seen ? loss_sum / seen : 0.0;
    st.accuracy = seen ? correct / seen : 0.0;
    if (progress && !progress(epoch + 1, st.policy_loss, st.accuracy)) break;
  }
  impl_->net->eval();
  return st;
}

// ---- FootholdRlNet ----------------------------------------------------------------------------

struct FootholdRlNet::Impl {
  Impl(const FootholdRlNetSpec& s, uint64_t seed)
      : spec(s),
        net((tune_malloc_once(), torch::manual_seed(seed), FootholdRlModule(s))),
        opt(net->parameters(), torch::optim::AdamOptions(3e-4).eps(1e-5)) {}
  FootholdRlNetSpec spec;
  FootholdRlModule net;
  torch::optim::Adam opt;
  CheckpointMeta meta;
  mutable std::mutex mutex;
};

namespace {
void check_rl_spec(const FootholdRlNetSpec& s) {
  if (s.input_size < 16 || s.proprio_dims < 1 || s.actions < 2) {
    throw std::invalid_argument(
        fmt::format("RL foothold net: input_size {} (>= 16), proprio_dims {} (>= 1), actions {} "
                    "(>= 2)",
                    s.input_size, s.proprio_dims, s.actions));
  }
}
}  // namespace

FootholdRlNet::FootholdRlNet(const FootholdRlNetSpec& spec, uint64_t seed)
    : impl_((check_rl_spec(spec), std::make_unique<Impl>(spec, seed))) {}
FootholdRlNet::FootholdRlNet(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
FootholdRlNet::~FootholdRlNet() = default;
FootholdRlNet::FootholdRlNet(FootholdRlNet&&) noexcept = default;
FootholdRlNet& FootholdRlNet::operator=(FootholdRlNet&&) noexcept = default;

FootholdRlNet FootholdRlNet::load(const std::string& path) {
  torch::serialize::InputArchive archive;
  CheckpointMeta meta = open_archive(path, "foothold_rl", archive);
  FootholdRlNetSpec spec;
  spec.input_size = meta.input_width;
  spec.actions = meta.classes;
  const auto dims = meta.extra.find("proprio_dims");
  if (dims == meta.extra.end()) {
    throw CheckpointError(fmt::format("{}: no extra.proprio_dims in the metadata", path));
  }
  spec.proprio_dims = std::atoi(dims->second.c_str());
  if (meta.input_width != meta.input_height) {
    throw CheckpointError(fmt::format("{}: foothold input must be square, not {}x{}", path,
                                      meta.input_width, meta.input_height));
  }
  try {
    check_rl_spec(spec);
  } catch (const std::invalid_argument& e) {
    throw CheckpointError(fmt::format("{}: {}", path, e.what()));
  }
  auto impl = std::make_unique<Impl>(spec, 0);
  load_weights(path, archive, *impl->net, impl->opt);
  impl->meta = std::move(meta);
  return FootholdRlNet(std::move(impl));
}

void FootholdRlNet::save(const std::string& path, CheckpointMeta meta, bool with_optimizer) const {
  meta.model = "foothold_rl";
  meta.backbone = "small-actor-critic";
  meta.input_width = meta.input_height = impl_->spec.input_size;
  meta.classes = impl_->spec.actions;
  meta.input_offset = kGrayOffset;
  meta.input_scale = kGrayScale;
  meta.extra["proprio_dims"] = std::to_string(impl_->spec.proprio_dims);
  std::lock_guard lock(impl_->mutex);
  save_archive(path, *impl_->net, with_optimizer ? &impl_->opt : nullptr, meta);
  impl_->meta = meta;
}

const FootholdRlNetSpec& FootholdRlNet::spec() const { return impl_->spec; }
const CheckpointMeta& FootholdRlNet::meta() const { return impl_->meta; }

void FootholdRlNet::forward(const uint8_t* gray, const float* proprio, int n,
                            std::vector<float>* logits, std::vector<float>* values) const {
  std::lock_guard lock(impl_->mutex);
  torch::NoGradGuard guard;
  auto g = gray_tensor(gray, n, impl_->spec.input_size);
  auto p = torch::from_blob(const_cast<float*>(proprio), {n, impl_->spec.proprio_dims});
  auto [lg, v] = impl_->net->forward(g, p);
  lg = lg.contiguous();
  v = v.contiguous();
  if (logits) logits->assign(lg.data_ptr<float>(), lg.data_ptr<float>() + lg.numel());
  if (values) values->assign(v.data_ptr<float>(), v.data_ptr<float>() + v.numel());
}

FrozenFootholdRlNet FootholdRlNet::frozen() const {
  std::lock_guard lock(impl_->mutex);
  torch::NoGradGuard guard;
  const FootholdRlModuleImpl& m = *impl_->net;
  FrozenFootholdRlNet f;
  f.input_size = impl_->spec.input_size;
  f.proprio_dims = impl_->spec.proprio_dims;
  f.features = freeze_sequential<BasicBlockImpl>(m.features);
  f.proprio1 = freeze_linear(m.proprio1, true);
  f.proprio2 = freeze_linear(m.proprio2, true);
  f.merge1 = freeze_linear(m.merge1, true);
  f.merge2 = freeze_linear(m.merge2, true);
  f.pi = freeze_linear(m.pi, false);
  f.v = freeze_linear(m.v, false);
  return f;
}

UpdateStats FootholdRlNet::ppo_update(const FootholdRlBatch& b, const PpoConfig& c, uint64_t seed) {
  const int s = impl_->spec.input_size;
  const int n = b.n;
  if (n <= 0 || b.gray.size() != static_cast<size_t>(n) * s * s ||
      b.proprio.size() != static_cast<size_t>(n) * impl_->spec.proprio_dims ||
      b.actions.size() != static_cast<size_t>(n) || b.log_prob.size() != b.actions.size() ||
      b.advantages.size() != b.actions.size() || b.returns.size() != b.actions.size() ||
      b.old_values.size() != b.actions.size()) {
    throw std::invalid_argument("FootholdRlNet::ppo_update: batch arrays do not match n");
  }
  for (int64_t a : b.actions) {
    if (a < 0 || a >= impl_->spec.actions) {
      throw std::invalid_argument(fmt::format("FootholdRlNet::ppo_update: action {} outside 0..{}",
                                              a, impl_->spec.actions - 1));
    }
  }
  std::lock_guard lock(impl_->mutex);
  auto gray = gray_tensor(b.gray.data(), n, s);  // a normalised copy
  auto proprio =
      torch::from_blob(const_cast<float*>(b.proprio.data()), {n, impl_->spec.proprio_dims});
  return run_ppo(*impl_->net, impl_->opt, n, b.actions.data(), b.log_prob.data(),
                 b.advantages.data(), b.returns.data(), c, seed, [&](const torch::Tensor& sel) {
                   return impl_->net->forward(gray.index_select(0, sel),
                                              proprio.index_select(0, sel));
                 });
}

}  // namespace quadnav::perception

// The frozen nets' layers: im2col convolutions and matrix-vector products on BLAS.
#include "quadnav/perception/frozen_net.hpp"

#include <cblas.h>

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <utility>

#include <fmt/format.h>

#include "quadnav/perception/nets.hpp"

namespace quadnav::perception {
namespace {

int conv_side(int in, int kernel, int stride, int pad) {
  return (in + 2 * pad - kernel) / stride + 1;
}

// out (c.out x oh x ow) = c applied to in (c.in x h x w); cols is scratch
void run_conv(const FrozenConv& c, const float* in, int h, int w, std::vector<float>* cols,
              std::vector<float>* out, int* oh_out, int* ow_out) {
  const int oh = conv_side(h, c.kernel, c.stride, c.pad);
  const int ow = conv_side(w, c.kernel, c.stride, c.pad);
  if (oh < 1 || ow < 1) {
    throw std::invalid_argument(
        fmt::format("frozen net: a {}x{} input is too small for a {}x{} "
                    "convolution with stride {} and padding {}",
                    h, w, c.kernel, c.kernel, c.stride, c.pad));
  }
  const int n = oh * ow;
  const int k = c.in * c.kernel * c.kernel;
  out->resize(static_cast<size_t>(c.out) * n);
  const float* b = in;
  if (c.kernel != 1 || c.stride != 1 || c.pad != 0) {
    // im2col: row (channel, ky, kx), column (oy, ox); zero outside the input. For one kx the
    // columns that read inside a row of the input are one run, ox0 <= ox < ox1.
    cols->resize(static_cast<size_t>(k) * n);
    float* row = cols->data();
    for (int ch = 0; ch < c.in; ++ch) {
      const float* plane = in + static_cast<size_t>(ch) * h * w;
      for (int ky = 0; ky < c.kernel; ++ky) {
        for (int kx = 0; kx < c.kernel; ++kx, row += n) {
          const int first = c.pad - kx;  // ox * stride >= first reads column >= 0
          const int ox0 = std::min(first <= 0 ? 0 : (first + c.stride - 1) / c.stride, ow);
          const int last = w - 1 + c.pad - kx;  // ox * stride <= last reads column < w
          const int ox1 = std::clamp(last < 0 ? 0 : last / c.stride + 1, ox0, ow);
          float* dst = row;
          for (int oy = 0; oy < oh; ++oy, dst += ow) {
            const int iy = oy * c.stride - c.pad + ky;
            if (iy < 0 || iy >= h || ox0 == ox1) {
              std::fill(dst, dst + ow, 0.0f);
              continue;
            }
            std::fill(dst, dst + ox0, 0.0f);
            const float* src = plane + static_cast<size_t>(iy) * w + (ox0 * c.stride - c.pad + kx);
            if (c.stride == 1) {
              std::copy(src, src + (ox1 - ox0), dst + ox0);
            } else {
              for (int ox = ox0; ox < ox1; ++ox, src += c.stride) dst[ox] = *src;
            }
            std::fill(dst + ox1, dst + ow, 0.0f);
          }
        }
      }
    }
    b = cols->data();
  }
  cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, c.out, n, k, 1.0f, c.weight.data(), k, b,
              n, 0.0f, out->data(), n);
  for (int o = 0; o < c.out; ++o) {
    float* y = out->data() + static_cast<size_t>(o) * n;
    const float bias = c.bias[static_cast<size_t>(o)];
    if (c.relu) {
      for (int i = 0; i < n; ++i) y[i] = std::max(y[i] + bias, 0.0f);
    } else {
      for (int i = 0; i < n; ++i) y[i] += bias;
    }
  }
  *oh_out = oh;
  *ow_out = ow;
}

// y (l.out) = l applied to x (l.in)
void run_linear(const FrozenLinear& l, const float* x, std::vector<float>* y) {
  y->assign(l.bias.begin(), l.bias.end());
  cblas_sgemv(CblasRowMajor, CblasNoTrans, l.out, l.in, 1.0f, l.weight.data(), l.in, x, 1, 1.0f,
              y->data(), 1);
  if (l.relu) {
    for (float& v : *y) v = std::max(v, 0.0f);
  }
}

void require_input(const FrozenLinear& l, size_t size, const char* what) {
  if (static_cast<size_t>(l.in) != size) {
    throw std::invalid_argument(
        fmt::format("frozen net: {} takes {} inputs, given {}", what, l.in, size));
  }
}

void gray_input(const uint8_t* gray, int size, std::vector<float>* out) {
  const auto offset = static_cast<float>(kGrayOffset);
  const auto scale = static_cast<float>(kGrayScale);
  out->resize(static_cast<size_t>(size) * size);
  for (size_t i = 0; i < out->size(); ++i)
    (*out)[i] = (static_cast<float>(gray[i]) - offset) * scale;
}

}  // namespace

void check_layer(const FrozenConv& c, const char* what) {
  if (c.in < 1 || c.out < 1 || c.kernel < 1 || c.stride < 1 || c.pad < 0 ||
      c.weight.size() != static_cast<size_t>(c.out) * c.in * c.kernel * c.kernel ||
      c.bias.size() != static_cast<size_t>(c.out)) {
    throw std::invalid_argument(fmt::format(
        "frozen net: convolution {} ({} -> {} channels, kernel {}, stride {}, padding {}) has {} "
        "weights and {} biases",
        what, c.in, c.out, c.kernel, c.stride, c.pad, c.weight.size(), c.bias.size()));
  }
}

void check_layer(const FrozenLinear& l, const char* what) {
  if (l.in < 1 || l.out < 1 || l.weight.size() != static_cast<size_t>(l.out) * l.in ||
      l.bias.size() != static_cast<size_t>(l.out)) {
    throw std::invalid_argument(
        fmt::format("frozen net: layer {} ({} -> {}) has {} weights and {} biases", what, l.in,
                    l.out, l.weight.size(), l.bias.size()));
  }
}

void FrozenFeatures::add_conv(FrozenConv conv) {
  check_layer(conv, "conv");
  Stage s;
  s.kind = Kind::kConv;
  s.conv = std::move(conv);
  stages_.push_back(std::move(s));
}

void FrozenFeatures::add_max_pool() {
  Stage s;
  s.kind = Kind::kMaxPool;
  stages_.push_back(std::move(s));
}

void FrozenFeatures::add_residual(FrozenConv conv1, FrozenConv conv2,
                                  std::optional<FrozenConv> down) {
  check_layer(conv1, "residual conv1");
  check_layer(conv2, "residual conv2");
  if (down) check_layer(*down, "residual shortcut");
  const bool shapes =
      conv2.in == conv1.out && conv2.stride == 1 && conv2.pad * 2 + 1 == conv2.kernel &&
      (down ? down->in == conv1.in && down->out == conv2.out && down->stride == conv1.stride &&
                  down->kernel == 1 && down->pad == 0
            : conv1.in == conv2.out && conv1.stride == 1) &&
      conv1.pad * 2 + 1 == conv1.kernel;
  if (!shapes) {
    throw std::invalid_argument(
        "frozen net: a residual block's convolutions and shortcut do not give one shape");
  }
  Stage s;
  s.kind = Kind::kResidual;
  s.conv = std::move(conv1);
  s.conv2 = std::move(conv2);
  s.down = std::move(down);
  stages_.push_back(std::move(s));
}

void FrozenFeatures::add_global_avg_pool() {
  Stage s;
  s.kind = Kind::kGlobalAvgPool;
  stages_.push_back(std::move(s));
}

const std::vector<float>& FrozenFeatures::forward(const float* input, int channels, int height,
                                                  int width, int* out_channels, int* out_height,
                                                  int* out_width) {
  a_.assign(input, input + static_cast<size_t>(channels) * height * width);
  int c = channels, h = height, w = width;
  for (const Stage& s : stages_) {
    switch (s.kind) {
      case Kind::kConv:
      case Kind::kResidual: {
        if (s.conv.in != c) {
          throw std::invalid_argument(
              fmt::format("frozen net: a layer takes {} channels, given {}", s.conv.in, c));
        }
        int oh = 0, ow = 0;
        if (s.kind == Kind::kConv) {
          run_conv(s.conv, a_.data(), h, w, &cols_, &b_, &oh, &ow);
        } else {
          run_conv(s.conv, a_.data(), h, w, &cols_, &mid_, &oh, &ow);
          int h2 = 0, w2 = 0;
          run_conv(s.conv2, mid_.data(), oh, ow, &cols_, &b_, &h2, &w2);
          const float* sc = a_.data();
          if (s.down) {
            int hd = 0, wd = 0;
            run_conv(*s.down, a_.data(), h, w, &cols_, &shortcut_, &hd, &wd);
            sc = shortcut_.data();
          }
          for (size_t i = 0; i < b_.size(); ++i) b_[i] = std::max(b_[i] + sc[i], 0.0f);
        }
        c = s.kind == Kind::kConv ? s.conv.out : s.conv2.out;
        h = oh;
        w = ow;
        std::swap(a_, b_);
        break;
      }
      case Kind::kMaxPool: {
        const int oh = conv_side(h, 3, 2, 1), ow = conv_side(w, 3, 2, 1);
        b_.resize(static_cast<size_t>(c) * oh * ow);
        float* y = b_.data();
        for (int ch = 0; ch < c; ++ch) {
          const float* plane = a_.data() + static_cast<size_t>(ch) * h * w;
          for (int oy = 0; oy < oh; ++oy) {
            for (int ox = 0; ox < ow; ++ox) {
              float m = -std::numeric_limits<float>::infinity();
              for (int iy = std::max(oy * 2 - 1, 0); iy <= std::min(oy * 2 + 1, h - 1); ++iy) {
                for (int ix = std::max(ox * 2 - 1, 0); ix <= std::min(ox * 2 + 1, w - 1); ++ix) {
                  m = std::max(m, plane[static_cast<size_t>(iy) * w + ix]);
                }
              }
              *y++ = m;
            }
          }
        }
        h = oh;
        w = ow;
        std::swap(a_, b_);
        break;
      }
      case Kind::kGlobalAvgPool: {
        const size_t n = static_cast<size_t>(h) * w;
        b_.resize(static_cast<size_t>(c));
        for (int ch = 0; ch < c; ++ch) {
          const float* plane = a_.data() + ch * n;
          float sum = 0.0f;
          for (size_t i = 0; i < n; ++i) sum += plane[i];
          b_[static_cast<size_t>(ch)] = sum / static_cast<float>(n);
        }
        h = w = 1;
        std::swap(a_, b_);
        break;
      }
    }
  }
  *out_channels = c;
  *out_height = h;
  *out_width = w;
  return a_;
}

void FrozenNavNet::forward(const float* depth, const float* task, std::vector<float>* logits,
                           float* value) {
  for (const auto* l : {&task1, &task2, &merge1, &merge2, &pi, &v})
    check_layer(*l, "of the nav net");
  int c = 0, h = 0, w = 0;
  const std::vector<float>& x = encoder.forward(depth, 1, depth_size, depth_size, &c, &h, &w);
  require_input(task1, static_cast<size_t>(task_dims), "task1");
  run_linear(task1, task, &t1_);
  run_linear(task2, t1_.data(), &t2_);
  merged_.assign(x.begin(), x.end());
  merged_.insert(merged_.end(), t2_.begin(), t2_.end());
  require_input(merge1, merged_.size(), "merge1");
  run_linear(merge1, merged_.data(), &h1_);
  run_linear(merge2, h1_.data(), &h2_);
  run_linear(pi, h2_.data(), logits);
  if (value != nullptr) {
    std::vector<float> out;
    run_linear(v, h2_.data(), &out);
    *value = out[0];
  }
}

void FrozenFootholdNet::forward(const uint8_t* gray, std::vector<float>* logits) {
  check_layer(fc, "fc");
  gray_input(gray, input_size, &input_);
  int c = 0, h = 0, w = 0;
  const std::vector<float>& x =
      features.forward(input_.data(), 1, input_size, input_size, &c, &h, &w);
  require_input(fc, x.size(), "fc");
  run_linear(fc, x.data(), logits);
}

void FrozenFootholdRlNet::forward(const uint8_t* gray, const float* proprio,
                                  std::vector<float>* logits, float* value) {
  for (const auto* l : {&proprio1, &proprio2, &merge1, &merge2, &pi, &v}) {
    check_layer(*l, "of the RL foothold net");
  }
  gray_input(gray, input_size, &input_);
  int c = 0, h = 0, w = 0;
  const std::vector<float>& x =
      features.forward(input_.data(), 1, input_size, input_size, &c, &h, &w);
  require_input(proprio1, static_cast<size_t>(proprio_dims), "proprio1");
  run_linear(proprio1, proprio, &p1_);
  run_linear(proprio2, p1_.data(), &p2_);
  merged_.assign(x.begin(), x.end());
  merged_.insert(merged_.end(), p2_.begin(), p2_.end());
  require_input(merge1, merged_.size(), "merge1");
  run_linear(merge1, merged_.data(), &h1_);
  run_linear(merge2, h1_.data(), &h2_);
  run_linear(pi, h2_.data(), logits);
  if (value != nullptr) {
    std::vector<float> out;
    run_linear(v, h2_.data(), &out);
    *value = out[0];
  }
}

}  // namespace quadnav::perception

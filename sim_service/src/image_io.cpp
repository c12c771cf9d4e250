#include "quadnav/sim/image_io.hpp"

#include <png.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <vector>

namespace quadnav::sim {
namespace {

// gray and RGB differ only in the colour type and the bytes a pixel takes
void write_png(const std::filesystem::path& path, const uint8_t* pixels, int width, int height,
               int color_type, size_t channels) {
  std::FILE* file = std::fopen(path.c_str(), "wb");
  if (file == nullptr)
    throw std::runtime_error(path.string() + ": cannot write: " + std::strerror(errno));
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png != nullptr ? png_create_info_struct(png) : nullptr;
  if (png == nullptr || info == nullptr || setjmp(png_jmpbuf(png)) != 0) {
    png_destroy_write_struct(&png, &info);
    std::fclose(file);
    throw std::runtime_error(path.string() + ": libpng failed to write the image");
  }
  png_init_io(png, file);
  png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), 8,
               color_type, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int r = 0; r < height; ++r)
    png_write_row(png, pixels + static_cast<size_t>(r) * static_cast<size_t>(width) * channels);
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  if (std::fclose(file) != 0) throw std::runtime_error(path.string() + ": cannot finish writing");
}

}  // namespace

void write_gray_png(const std::filesystem::path& path, const uint8_t* pixels, int width,
                    int height) {
  write_png(path, pixels, width, height, PNG_COLOR_TYPE_GRAY, 1);
}

void write_rgb_png(const std::filesystem::path& path, const uint8_t* pixels, int width,
                   int height) {
  write_png(path, pixels, width, height, PNG_COLOR_TYPE_RGB, 3);
}

void write_depth_png(const std::filesystem::path& path, const float* depth_m, int width, int height,
                     double min_m, double max_m) {
  std::vector<uint8_t> gray(static_cast<size_t>(width) * static_cast<size_t>(height));
  for (size_t i = 0; i < gray.size(); ++i) {
    const double t = std::clamp((depth_m[i] - min_m) / (max_m - min_m), 0.0, 1.0);
    gray[i] = static_cast<uint8_t>(std::lround(255.0 * (1.0 - t)));
  }
  write_gray_png(path, gray.data(), width, height);
}

}  // namespace quadnav::sim

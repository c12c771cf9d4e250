#pragma once
// Writing camera images as PNG files a person can look at.

#include <cstdint>
#include <filesystem>

namespace quadnav::sim {

/// Writes an 8-bit gray image (row-major). Throws std::runtime_error naming the file on failure.
void write_gray_png(const std::filesystem::path& path, const uint8_t* pixels, int width,
                    int height);

/// Writes an 8-bit RGB image (row-major, 3 bytes a pixel). Throws std::runtime_error naming the
/// file on failure.
void write_rgb_png(const std::filesystem::path& path, const uint8_t* pixels, int width, int height);

/// Writes a depth image as 8-bit gray: min_m white, max_m (no return) black.
void write_depth_png(const std::filesystem::path& path, const float* depth_m, int width, int height,
                     double min_m, double max_m);

}  // namespace quadnav::sim

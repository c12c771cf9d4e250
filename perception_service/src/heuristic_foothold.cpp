#include "quadnav/perception/heuristic_foothold.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "quadnav/perception/foothold_learning.hpp"

namespace quadnav::perception {

HeightMap::HeightMap(const sim::Scene& scene, double resolution_m)
    : origin_m_(scene.bounds_min_m), resolution_m_(resolution_m) {
  if (!(resolution_m > 0.0)) throw std::invalid_argument("HeightMap: resolution must be positive");
  const Eigen::Vector2d size = scene.bounds_max_m - scene.bounds_min_m;
  cols_ = std::max(1, static_cast<int>(std::ceil(size.x() / resolution_m)));
  rows_ = std::max(1, static_cast<int>(std::ceil(size.y() / resolution_m)));
  height_m_.assign(static_cast<size_t>(cols_) * rows_, 0.0f);
  for (const sim::SceneObject& o : scene.objects) {
    const double top = o.position_m.z() + 0.5 * o.size_m.z();
    const Eigen::Vector2d c = o.position_m.head<2>();
    const double reach = 0.5 * o.size_m.head<2>().norm();
    const int c0 = std::max(0, static_cast<int>((c.x() - reach - origin_m_.x()) / resolution_m));
    const int c1 =
        std::min(cols_ - 1, static_cast<int>((c.x() + reach - origin_m_.x()) / resolution_m));
    const int r0 = std::max(0, static_cast<int>((c.y() - reach - origin_m_.y()) / resolution_m));
    const int r1 =
        std::min(rows_ - 1, static_cast<int>((c.y() + reach - origin_m_.y()) / resolution_m));
    const double cy = std::cos(o.yaw_rad), sy = std::sin(o.yaw_rad);
    for (int r = r0; r <= r1; ++r) {
      for (int k = c0; k <= c1; ++k) {
        const Eigen::Vector2d p = origin_m_ + resolution_m * Eigen::Vector2d(k + 0.5, r + 0.5);
        const Eigen::Vector2d d = p - c;
        bool inside = false;
        if (o.shape == sim::Shape::kBox) {
          const double lx = cy * d.x() + sy * d.y();
          const double ly = -sy * d.x() + cy * d.y();
          inside = std::abs(lx) <= 0.5 * o.size_m.x() && std::abs(ly) <= 0.5 * o.size_m.y();
        } else {
          inside = d.norm() <= 0.5 * o.size_m.x();
        }
        if (inside) {
          float& h = height_m_[static_cast<size_t>(r) * cols_ + k];
          h = std::max(h, static_cast<float>(top));
        }
      }
    }
  }
}

double HeightMap::max_height_m(const Eigen::Vector2d& xy, double radius_m) const {
  const int reach = static_cast<int>(std::ceil(radius_m / resolution_m_));
  const int ck = static_cast<int>(std::floor((xy.x() - origin_m_.x()) / resolution_m_));
  const int cr = static_cast<int>(std::floor((xy.y() - origin_m_.y()) / resolution_m_));
  double best = 0.0;
  for (int r = cr - reach; r <= cr + reach; ++r) {
    for (int k = ck - reach; k <= ck + reach; ++k) {
      if (r < 0 || k < 0 || r >= rows_ || k >= cols_) continue;
      const Eigen::Vector2d p = origin_m_ + resolution_m_ * Eigen::Vector2d(k + 0.5, r + 0.5);
      if ((p - xy).norm() > radius_m + 0.5 * resolution_m_) continue;
      best = std::max(best, static_cast<double>(height_m_[static_cast<size_t>(r) * cols_ + k]));
    }
  }
  return best;
}

FrontOffsets heuristic_offsets(const HeightMap& map, const Eigen::Vector2d& p, double yaw,
                               const Eigen::Vector2d& v, const HeuristicConfig& cfg) {
  // where each front foot lands without adaptation: below its hip (0.19 m ahead of the trunk,
  // 0.111 m to the side) moved by the body's velocity over about half a trot period
  const Eigen::Rotation2Dd r(yaw);
  std::vector<Eigen::Vector2d> candidates{Eigen::Vector2d::Zero()};
  for (const auto& l : foothold_label_positions()) candidates.push_back(l);
  std::stable_sort(
      candidates.begin() + 1, candidates.end(),
      [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return a.norm() < b.norm(); });
  FrontOffsets out{};
  const double side[2] = {-0.111, 0.111};  // FR, FL
  for (int foot = 0; foot < 2; ++foot) {
    const Eigen::Vector2d nominal =
        p + r * Eigen::Vector2d(0.19, side[foot]) + v * cfg.half_period_s;
    for (const Eigen::Vector2d& a : candidates) {
      if (map.max_height_m(nominal + r * a, cfg.foot_clearance_m) < cfg.max_height_m) {
        out[3 * foot] = static_cast<float>(a.x());
        out[3 * foot + 1] = static_cast<float>(a.y());
        break;
      }
    }
  }
  return out;
}

}  // namespace quadnav::perception

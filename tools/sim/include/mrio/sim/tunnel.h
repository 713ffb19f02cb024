#pragma once
// Tunnel geometry around the base curve: a horseshoe cross-section (flat floor, vertical walls, round
// arch) with slowly varying size and a smooth rough relief, sampled into static radar scatterers with
// random reflectivity. Scatterers are indexed by station so a scan only visits its neighbourhood.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <vector>

#include "mrio/sim/motion.h"
#include "mrio/sim/rng.h"

namespace mrio::sim {

struct TunnelOptions {
  double width = 4.5;             ///< [m] nominal
  double height = 3.8;            ///< [m] nominal, floor to crown
  double size_variation = 0.04;   ///< relative slow variation of width and height
  double centre_offset = 0.35;    ///< [m] amplitude of the robot's lateral offset from the centre line
  double base_height = 0.12;      ///< [m] body origin above the floor
  double wall_roughness = 0.12;   ///< [m] std of the smooth relief of walls and roof
  double floor_roughness = 0.03;  ///< [m]
  double wall_density = 5.0;      ///< scatterers per m^2 of wall and roof
  double floor_density = 2.0;     ///< scatterers per m^2 of floor
  double bolt_density = 0.5;      ///< strong point reflectors (rock bolts, plates) per m of tunnel
  double objects_per_100m = 4.0;  ///< boxes / equipment along the walls
  bool cable_tray = true;         ///< cable tray along one wall
  double rock_rcs_db = -12.0, rock_rcs_sigma_db = 5.0;
  double floor_rcs_db = -16.0;
  double bolt_rcs_db = 2.0;
  double object_rcs_db = -6.0;
  bool end_walls = true;  ///< closed ends on open tunnels
};

struct Scatterer {
  Eigen::Vector3d p;  ///< world position
  Eigen::Vector3d n;  ///< unit surface normal pointing into the tunnel
  float rcs_db = 0.0f;
  float u = 0.0f;  ///< station
};

class Tunnel {
 public:
  /// Covers stations [u_begin, u_end] of `base` (the whole period on closed curves).
  Tunnel(std::shared_ptr<const BaseCurve> base, double u_begin, double u_end, const TunnelOptions& options,
         Rng rng);

  /// Local frame at a station: e1 along the tunnel, e2 horizontal to the left, e3 = e1 x e2 (floor normal).
  struct Section {
    Eigen::Vector3d floor_centre, e1, e2, e3;
    double width = 0.0, height = 0.0;
    double wallHeight() const { return height - 0.5 * width; }
  };
  Section section(double u) const;
  /// Whether x lies inside the (nominal) tunnel, grown by `margin`; `u_guess` is a nearby station.
  bool inside(const Eigen::Vector3d& x, double u_guess, double margin) const;
  /// Calls f(const Scatterer&) for every scatterer whose station is within `radius` of u.
  template <typename F>
  void forEachNear(double u, double radius, F&& f) const;

  const std::vector<Scatterer>& scatterers() const { return scatterers_; }
  bool closed() const { return period_ > 0.0; }
  double period() const { return period_; }
  double uBegin() const { return u_begin_; }
  double uEnd() const { return u_end_; }
  /// Shortest station difference (wraps on closed tunnels).
  double stationDelta(double from, double to) const;
  /// Lateral offset of the robot's path from the tunnel centre line at u.
  double centreOffset(double u) const;

 private:
  void sampleSurfaces(const TunnelOptions& o, Rng& rng);
  void index();
  double wrap(double u) const { return base_->wrap(u); }

  std::shared_ptr<const BaseCurve> base_;
  double u_begin_, u_end_, period_;
  double base_height_;
  SineSum offset_, width_, height_;
  double width0_, height0_;
  double table_step_ = 0.1;
  std::vector<Section> table_;
  std::vector<Scatterer> scatterers_;  // sorted by station
  double bin_ = 1.0;
  std::vector<std::uint32_t> bin_start_;
};

template <typename F>
void Tunnel::forEachNear(double u, double radius, F&& f) const {
  const int nbins = static_cast<int>(bin_start_.size()) - 1;
  auto visit = [&](double lo, double hi) {
    const int b0 = std::max(0, static_cast<int>(std::floor((lo - u_begin_) / bin_)));
    const int b1 = std::min(nbins - 1, static_cast<int>(std::floor((hi - u_begin_) / bin_)));
    for (int b = b0; b <= b1; ++b) {
      for (std::uint32_t i = bin_start_[b]; i < bin_start_[b + 1]; ++i) f(scatterers_[i]);
    }
  };
  if (period_ > 0.0) {
    const double c = wrap(u);
    if (2.0 * radius >= period_) {
      visit(0.0, period_);
      return;
    }
    visit(std::max(0.0, c - radius), std::min(period_, c + radius));
    if (c - radius < 0.0) visit(c - radius + period_, period_);
    if (c + radius > period_) visit(0.0, c + radius - period_);
  } else {
    visit(u - radius, u + radius);
  }
}

}  // namespace mrio::sim

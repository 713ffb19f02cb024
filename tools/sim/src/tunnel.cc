#include "mrio/sim/tunnel.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace mrio::sim {

namespace {

constexpr double kTwoPi = 2.0 * M_PI;

// Smooth unit-variance relief over (station, perimeter coordinate).
class Relief {
 public:
  Relief(Rng& rng, double period) {
    double var = 0.0;
    for (int i = 0; i < 10; ++i) {
      Term t;
      const double lambda_u = rng.uniform(0.6, 6.0);
      t.ku = kTwoPi / lambda_u * rng.sign();
      if (period > 0.0) t.ku = kTwoPi * std::round(t.ku * period / kTwoPi) / period;
      t.kc = kTwoPi / rng.uniform(0.6, 5.0) * rng.sign();
      t.phi = rng.uniform(0.0, kTwoPi);
      t.a = rng.uniform(0.5, 1.0) * std::sqrt(lambda_u);  // longer waves carry more relief
      var += 0.5 * t.a * t.a;
      terms_.push_back(t);
    }
    for (Term& t : terms_) t.a /= std::sqrt(var);
  }
  double operator()(double u, double c) const {
    double f = 0.0;
    for (const Term& t : terms_) f += t.a * std::sin(t.ku * u + t.kc * c + t.phi);
    return f;
  }

 private:
  struct Term {
    double ku, kc, phi, a;
  };
  std::vector<Term> terms_;
};

// Wavelength adjusted to fit a whole number of times into a closed tunnel.
double fitWavelength(double lambda, double period) {
  if (period <= 0.0) return lambda;
  return period / std::max(1.0, std::round(period / lambda));
}

Eigen::Vector3d tiltNormal(const Eigen::Vector3d& n, Rng& rng, double sigma) {
  Eigen::Vector3d m = (n + rng.normal3(sigma)).normalized();
  return m.dot(n) > 0.3 ? m : n;
}

}  // namespace

Tunnel::Tunnel(std::shared_ptr<const BaseCurve> base, double u_begin, double u_end, const TunnelOptions& o,
               Rng rng)
    : base_(std::move(base)),
      u_begin_(u_begin),
      u_end_(u_end),
      period_(base_->closed() ? base_->period() : 0.0),
      base_height_(o.base_height),
      width0_(o.width),
      height0_(o.height) {
  if (period_ > 0.0) {
    u_begin_ = 0.0;
    u_end_ = period_;
  }
  if (!(u_end_ > u_begin_)) throw std::invalid_argument("Tunnel: empty station range");
  if (!(o.height > 0.5 * o.width + 0.3))
    throw std::invalid_argument("Tunnel: height must exceed half the width");
  for (int i = 0; i < 2; ++i) {
    const double amp = (i == 0 ? 0.7 : 0.3) * o.centre_offset;
    offset_.add(amp, kTwoPi / fitWavelength(rng.uniform(20.0, 45.0), period_), rng.uniform(0.0, kTwoPi));
    width_.add((i == 0 ? 0.7 : 0.3) * o.size_variation * o.width,
               kTwoPi / fitWavelength(rng.uniform(15.0, 40.0), period_), rng.uniform(0.0, kTwoPi));
    height_.add((i == 0 ? 0.7 : 0.3) * o.size_variation * o.height,
                kTwoPi / fitWavelength(rng.uniform(15.0, 40.0), period_), rng.uniform(0.0, kTwoPi));
  }
  const int n = static_cast<int>(std::ceil((u_end_ - u_begin_) / table_step_)) + 1;
  table_.reserve(static_cast<std::size_t>(n));
  for (int k = 0; k < n; ++k) {
    const double u = u_begin_ + k * table_step_;
    const BaseCurve::Point bp = base_->eval(u);
    Section s;
    s.e1 = bp.t;
    s.e2 = bp.left;
    s.e3 = s.e1.cross(s.e2);
    s.floor_centre = bp.p - centreOffset(u) * s.e2 - base_height_ * s.e3;
    s.width = width0_ + width_.eval(u).f;
    s.height = height0_ + height_.eval(u).f;
    table_.push_back(s);
  }
  sampleSurfaces(o, rng);
  index();
}

double Tunnel::centreOffset(double u) const { return offset_.eval(u).f; }

double Tunnel::stationDelta(double from, double to) const {
  const double d = to - from;
  if (period_ <= 0.0) return d;
  return d - period_ * std::floor(d / period_ + 0.5);
}

Tunnel::Section Tunnel::section(double u) const {
  const double x = (wrap(u) - u_begin_) / table_step_;
  const int n = static_cast<int>(table_.size());
  const int k = std::clamp(static_cast<int>(std::floor(x)), 0, n - 2);
  const double f = x - k;
  const Section& a = table_[k];
  const Section& b = table_[k + 1];
  Section s;
  if (f >= 0.0 && f <= 1.0) {
    s.floor_centre = a.floor_centre + f * (b.floor_centre - a.floor_centre);
  } else {  // beyond an open end: continue straight
    const Section& end = f < 0.0 ? a : b;
    s.floor_centre = end.floor_centre + (f < 0.0 ? f : f - 1.0) * table_step_ * end.e1;
  }
  const double g = std::clamp(f, 0.0, 1.0);
  s.e1 = (a.e1 + g * (b.e1 - a.e1)).normalized();
  s.e2 = (a.e2 + g * (b.e2 - a.e2)).normalized();
  s.e3 = s.e1.cross(s.e2).normalized();
  s.width = a.width + g * (b.width - a.width);
  s.height = a.height + g * (b.height - a.height);
  return s;
}

bool Tunnel::inside(const Eigen::Vector3d& x, double u_guess, double margin) const {
  double u = u_guess;
  for (int i = 0; i < 2; ++i) {
    const Section s = section(u);
    u += (x - s.floor_centre).dot(s.e1);
  }
  if (period_ <= 0.0 && (u < u_begin_ - margin || u > u_end_ + margin)) return false;
  const Section s = section(u);
  const Eigen::Vector3d d = x - s.floor_centre;
  const double y = d.dot(s.e2), z = d.dot(s.e3);
  const double r = 0.5 * s.width + margin, hw = s.wallHeight();
  if (z < -margin) return false;
  if (z <= hw) return std::abs(y) <= r;
  return y * y + (z - hw) * (z - hw) <= r * r;
}

void Tunnel::sampleSurfaces(const TunnelOptions& o, Rng& rng) {
  const Relief relief(rng, period_);
  const double du = 0.5;
  const double tray_side = rng.sign();
  auto add = [&](const Section& s, double u, double y, double z, double ny, double nz, double rough,
                 double rcs_db) {
    const Eigen::Vector3d n_in = ny * s.e2 + nz * s.e3;
    Scatterer sc;
    sc.p = s.floor_centre + y * s.e2 + z * s.e3 + rough * n_in;
    sc.n = tiltNormal(n_in, rng, 0.35);
    sc.rcs_db = static_cast<float>(rcs_db);
    sc.u = static_cast<float>(u);
    scatterers_.push_back(sc);
  };
  // Point on the perimeter: region 0 floor, 1 left wall, 2 arch, 3 right wall; c runs around it.
  struct Spot {
    double y, z, ny, nz, c;
  };
  auto spot = [&](int region, const Section& s) {
    const double r = 0.5 * s.width, hw = s.wallHeight();
    Spot p{};
    if (region == 0) {
      p = {rng.uniform(-r, r), 0.0, 0.0, 1.0, 0.0};
      p.c = p.y + r;
    } else if (region == 1 || region == 3) {
      const double z = rng.uniform(0.0, hw), side = region == 1 ? 1.0 : -1.0;
      p = {side * r, z, -side, 0.0, region == 1 ? 2.0 * r + z : 2.0 * r + 2.0 * hw + M_PI * r - z};
    } else {
      const double th = rng.uniform(0.0, M_PI);
      p = {r * std::cos(th), hw + r * std::sin(th), -std::cos(th), -std::sin(th), 2.0 * r + hw + th * r};
    }
    return p;
  };

  for (double u0 = u_begin_; u0 < u_end_; u0 += du) {
    const double u1 = std::min(u_end_, u0 + du);
    const Section mid = section(0.5 * (u0 + u1));
    const double r = 0.5 * mid.width, hw = mid.wallHeight();
    const double kmax = std::max(std::abs(base_->curvature(u0)), std::abs(base_->curvature(u1)));
    const double stretch_max = 1.0 + kmax * (r + std::abs(centreOffset(u0)) + 0.5);
    const double region_len[4] = {2.0 * r, hw, M_PI * r, hw};
    double total = 0.0;
    for (int i = 0; i < 4; ++i) total += region_len[i] * (i == 0 ? o.floor_density : o.wall_density);
    const int count = rng.poisson(total * (u1 - u0) * stretch_max);
    for (int k = 0; k < count; ++k) {
      double pick = rng.uniform(0.0, total);
      int region = 0;
      while (region < 3 && pick >= region_len[region] * (region == 0 ? o.floor_density : o.wall_density)) {
        pick -= region_len[region] * (region == 0 ? o.floor_density : o.wall_density);
        ++region;
      }
      const double u = rng.uniform(u0, u1);
      const Section s = section(u);
      const Spot p = spot(region, s);
      // Area element of a surface offset laterally from the base curve on a bend.
      const double stretch = 1.0 - base_->curvature(u) * (p.y - centreOffset(u));
      if (!rng.bernoulli(std::max(0.0, stretch) / stretch_max)) continue;
      const bool floor = region == 0;
      const double rough =
          (floor ? o.floor_roughness : o.wall_roughness) * relief(u, p.c) + rng.normal(0.0, 0.02);
      add(s, u, p.y, p.z, p.ny, p.nz, rough,
          rng.normal(floor ? o.floor_rcs_db : o.rock_rcs_db, o.rock_rcs_sigma_db));
    }
    // Rock bolts and plates on walls and roof.
    const int bolts = rng.poisson(o.bolt_density * (u1 - u0));
    for (int k = 0; k < bolts; ++k) {
      const double u = rng.uniform(u0, u1);
      const Section s = section(u);
      const Spot p = spot(rng.uniform() < 0.6 ? 2 : (rng.bernoulli(0.5) ? 1 : 3), s);
      if (p.z < 1.0) continue;
      add(s, u, p.y, p.z, p.ny, p.nz, o.wall_roughness * relief(u, p.c), rng.normal(o.bolt_rcs_db, 3.0));
    }
    if (o.cable_tray) {
      const int links = rng.poisson((u1 - u0) / 0.3);
      for (int k = 0; k < links; ++k) {
        const double u = rng.uniform(u0, u1);
        const Section s = section(u);
        const double z = std::min(1.4, s.wallHeight() - 0.1) + rng.normal(0.0, 0.04);
        add(s, u, tray_side * (0.5 * s.width - 0.15), z, -tray_side, 0.0, 0.0, rng.normal(-4.0, 3.0));
      }
    }
    if (rng.bernoulli(o.objects_per_100m * (u1 - u0) / 100.0)) {
      // A box against one wall: its inner face, top and ends face the tunnel.
      const double side = rng.sign();
      const double len = rng.uniform(0.5, 1.5), depth = rng.uniform(0.3, 0.7), tall = rng.uniform(0.4, 1.5);
      const double uc = rng.uniform(u0, u1);
      const Section s = section(uc);
      const double y_wall = side * 0.5 * s.width, y_in = y_wall - side * depth;
      const double area[3] = {len * tall, len * depth, 2.0 * depth * tall};
      for (int face = 0; face < 3; ++face) {
        const int pts = rng.poisson(8.0 * area[face]);
        for (int k = 0; k < pts; ++k) {
          const double a = rng.uniform(-0.5 * len, 0.5 * len);
          const double rcs = rng.normal(o.object_rcs_db, 4.0);
          Scatterer sc;
          Eigen::Vector3d n;
          Eigen::Vector3d local;
          if (face == 0) {
            local = {a, y_in, rng.uniform(0.0, tall)};
            n = -side * s.e2;
          } else if (face == 1) {
            local = {a, rng.uniform(std::min(y_in, y_wall), std::max(y_in, y_wall)), tall};
            n = s.e3;
          } else {
            const double end = rng.sign();
            local = {end * 0.5 * len, rng.uniform(std::min(y_in, y_wall), std::max(y_in, y_wall)),
                     rng.uniform(0.0, tall)};
            n = end * s.e1;
          }
          sc.p = s.floor_centre + local.x() * s.e1 + local.y() * s.e2 + local.z() * s.e3;
          sc.n = tiltNormal(n, rng, 0.2);
          sc.rcs_db = static_cast<float>(rcs);
          sc.u = static_cast<float>(uc + local.x());
          scatterers_.push_back(sc);
        }
      }
    }
  }
  if (period_ <= 0.0 && o.end_walls) {
    for (int end = 0; end < 2; ++end) {
      const double u = end == 0 ? u_begin_ : u_end_;
      const Section s = section(u);
      const double r = 0.5 * s.width, hw = s.wallHeight();
      const int count = rng.poisson(o.wall_density * (2.0 * r * hw + 0.5 * M_PI * r * r));
      const Eigen::Vector3d n = end == 0 ? s.e1 : Eigen::Vector3d(-s.e1);
      for (int k = 0; k < count; ++k) {
        const double y = rng.uniform(-r, r), z = rng.uniform(0.0, s.height);
        if (z > hw && y * y + (z - hw) * (z - hw) > r * r) continue;
        Scatterer sc;
        sc.p = s.floor_centre + y * s.e2 + z * s.e3 + o.wall_roughness * relief(y, z) * n;
        sc.n = tiltNormal(n, rng, 0.35);
        sc.rcs_db = static_cast<float>(rng.normal(o.rock_rcs_db, o.rock_rcs_sigma_db));
        sc.u = static_cast<float>(u);
        scatterers_.push_back(sc);
      }
    }
  }
}

void Tunnel::index() {
  for (Scatterer& s : scatterers_) {
    s.u = static_cast<float>(std::clamp(wrap(s.u), u_begin_, u_end_));
  }
  std::stable_sort(scatterers_.begin(), scatterers_.end(),
                   [](const Scatterer& a, const Scatterer& b) { return a.u < b.u; });
  // Bin b holds the stations [u_begin + b * bin, u_begin + (b + 1) * bin); the last one also the rest.
  const int nbins = std::max(1, static_cast<int>(std::ceil((u_end_ - u_begin_) / bin_)));
  bin_start_.assign(static_cast<std::size_t>(nbins + 1), static_cast<std::uint32_t>(scatterers_.size()));
  for (int b = 0; b < nbins; ++b) {
    const float lo = static_cast<float>(u_begin_ + b * bin_);
    const auto it = std::lower_bound(scatterers_.begin(), scatterers_.end(), lo,
                                     [](const Scatterer& s, float v) { return s.u < v; });
    bin_start_[b] = static_cast<std::uint32_t>(it - scatterers_.begin());
  }
  bin_start_[0] = 0;
}

}  // namespace mrio::sim

#include "mrio/sim/radar_model.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "mrio/core/conventions.h"

namespace mrio::sim {

namespace {
// Gap between a wall scatterer and the nominal section that still counts as line of sight.
constexpr double kOcclusionMargin = 0.4;
}  // namespace

void visitOptions(OptionsVisitor& v, RadarModelOptions& o) {
  v.field("rate_hz", o.rate_hz);
  v.field("jitter_sigma_s", o.jitter_sigma_s);
  v.field("fov_azimuth_deg", o.fov_azimuth_deg);
  v.field("fov_elevation_deg", o.fov_elevation_deg);
  v.field("min_range", o.min_range);
  v.field("max_range", o.max_range);
  v.field("range_resolution", o.range_resolution);
  v.field("doppler_resolution", o.doppler_resolution);
  v.field("range_sigma", o.range_sigma);
  v.field("azimuth_sigma_deg", o.azimuth_sigma_deg);
  v.field("elevation_sigma_deg", o.elevation_sigma_deg);
  v.field("doppler_sigma", o.doppler_sigma);
  v.field("radar_constant_db", o.radar_constant_db);
  v.field("snr_threshold_db", o.snr_threshold_db);
  v.field("dropout", o.dropout);
  v.field("max_points_min", o.max_points_min);
  v.field("max_points_max", o.max_points_max);
  v.field("multipath_rate", o.multipath_rate);
  v.field("mirror_rate", o.mirror_rate);
  v.field("noise_free", o.noise_free);
}

std::string validateRadarModel(const RadarModelOptions& r) {
  std::string err;
  // Closed range [lo, hi]; NaN and infinities fail. The first failure is reported.
  const auto in = [&err](const char* key, double v, double lo, double hi) {
    if (err.empty() && !(v >= lo && v <= hi))
      err = fmt::format("radar model: {} = {} is out of range [{}, {}]", key, v, lo, hi);
  };
  in("rate_hz", r.rate_hz, 0.5, 100.0);
  in("jitter_sigma_s", r.jitter_sigma_s, 0.0, 0.1 / std::max(r.rate_hz, 0.5));  // frames stay in order
  in("fov_azimuth_deg", r.fov_azimuth_deg, 1.0, 179.0);
  in("fov_elevation_deg", r.fov_elevation_deg, 1.0, 179.0);
  in("min_range", r.min_range, 0.0, 1000.0);
  in("max_range", r.max_range, r.min_range + 1e-3, 1000.0);
  in("range_resolution", r.range_resolution, 1e-4, 10.0);
  in("doppler_resolution", r.doppler_resolution, 1e-4, 10.0);
  in("range_sigma", r.range_sigma, 0.0, 10.0);
  in("azimuth_sigma_deg", r.azimuth_sigma_deg, 0.0, 45.0);
  in("elevation_sigma_deg", r.elevation_sigma_deg, 0.0, 45.0);
  in("doppler_sigma", r.doppler_sigma, 0.0, 10.0);
  in("radar_constant_db", r.radar_constant_db, -100.0, 300.0);
  in("snr_threshold_db", r.snr_threshold_db, -100.0, 300.0);
  in("dropout", r.dropout, 0.0, 0.999);
  in("max_points_min", r.max_points_min, 0.0, 10000.0);
  in("max_points_max", r.max_points_max, r.max_points_min, 10000.0);
  in("multipath_rate", r.multipath_rate, 0.0, 1000.0);
  in("mirror_rate", r.mirror_rate, 0.0, 1000.0);
  return err;
}

const char* pointKindName(PointKind k) {
  switch (k) {
    case PointKind::kStatic:
      return "static";
    case PointKind::kPerson:
      return "person";
    case PointKind::kMultipath:
      return "multipath";
    case PointKind::kMirror:
      return "mirror";
  }
  return "?";
}

RadarSimulator::RadarSimulator(const RadarModelOptions& options, const Pose3& T_br, Rng rng)
    : o_(options), T_br_(T_br), rng_(std::move(rng)) {
  half_az_ = 0.5 * o_.fov_azimuth_deg * kRadPerDeg;
  half_el_ = 0.5 * o_.fov_elevation_deg * kRadPerDeg;
  tan_az_ = std::tan(half_az_);
  tan_el_ = std::tan(half_el_);
}

bool RadarSimulator::inFov(const Eigen::Vector3d& p, double* az, double* el) const {
  if (p.x() <= 0.0 || std::abs(p.y()) > p.x() * tan_az_) return false;
  const double rho = std::hypot(p.x(), p.y());
  if (std::abs(p.z()) > rho * tan_el_) return false;
  *az = std::atan2(p.y(), p.x());
  *el = std::atan2(p.z(), rho);
  return true;
}

double RadarSimulator::gainDb(double az, double el) const {
  const double a = az / half_az_, e = el / half_el_;
  return -3.0 * (a * a + e * e);
}

void RadarSimulator::scan(const BodyState& st, const Tunnel& tunnel, const std::vector<Pedestrian>& people,
                          SimScan* out) {
  out->points.clear();
  out->kinds.clear();
  cands_.clear();
  const Eigen::Matrix3d R_wr = st.R_wb * T_br_.R();
  const Eigen::Matrix3d R_rw = R_wr.transpose();
  const Eigen::Vector3d p_wr = st.p_w + st.R_wb * T_br_.p;
  const Eigen::Vector3d v_wr = st.pointVelocity(T_br_.p);
  const double gate = 0.5 * o_.doppler_resolution;  // static clutter removal empties the zero-Doppler bin
  const double rmin2 = o_.min_range * o_.min_range, rmax2 = o_.max_range * o_.max_range;
  const double u_r = st.u;

  auto visible = [&](const Eigen::Vector3d& target, double u_target) {
    const double du = tunnel.stationDelta(u_r, u_target);
    for (double f : {0.25, 0.5, 0.75}) {
      if (!tunnel.inside(p_wr + f * (target - p_wr), u_r + f * du, kOcclusionMargin)) return false;
    }
    return true;
  };
  // Swerling I: exponentially distributed echo power, so weak targets flicker in and out.
  auto detect = [&](double snr_mean_db, double* snr_db) {
    const double margin = o_.snr_threshold_db - snr_mean_db;
    if (margin > 16.0) return false;  // hopeless: P(detect) < 1e-10
    *snr_db = snr_mean_db + 10.0 * std::log10(std::max(1e-12, rng_.exponential(1.0)));
    return *snr_db >= o_.snr_threshold_db;
  };

  tunnel.forEachNear(u_r, o_.max_range + 1.5, [&](const Scatterer& sc) {
    const Eigen::Vector3d d = sc.p - p_wr;
    const double r2 = d.squaredNorm();
    if (r2 > rmax2 || r2 < rmin2) return;
    const double nd = sc.n.dot(d);
    if (nd >= 0.0) return;  // surface faces away
    const Eigen::Vector3d p_r = R_rw * d;
    double az = 0.0, el = 0.0;
    if (!inFov(p_r, &az, &el)) return;
    const double r = std::sqrt(r2);
    const double doppler = -d.dot(v_wr) / r;
    if (std::abs(doppler) < gate) return;
    const double incidence_db = 10.0 * std::log10(std::max(-nd / r, 0.05));
    const double snr_mean =
        sc.rcs_db + o_.radar_constant_db - 40.0 * std::log10(r) + gainDb(az, el) + incidence_db;
    double snr = 0.0;
    if (!detect(snr_mean, &snr)) return;
    if (!visible(sc.p, sc.u)) return;
    Candidate c;
    c.p_r = p_r;
    c.p_w = sc.p;
    c.range = r;
    c.doppler = doppler;
    c.snr_db = snr;
    c.kind = PointKind::kStatic;
    cands_.push_back(c);
  });
  const std::size_t n_static = cands_.size();

  movers_.clear();
  for (const Pedestrian& person : people) {
    if (std::abs(tunnel.stationDelta(u_r, person.station(tunnel, st.t))) > o_.max_range + 2.0) continue;
    person.points(tunnel, st.t, &movers_);
  }
  for (const MovingPoint& m : movers_) {
    const Eigen::Vector3d d = m.p - p_wr;
    const double r2 = d.squaredNorm();
    if (r2 > rmax2 || r2 < rmin2) continue;
    const Eigen::Vector3d p_r = R_rw * d;
    double az = 0.0, el = 0.0;
    if (!inFov(p_r, &az, &el)) continue;
    const double r = std::sqrt(r2);
    const double doppler = d.dot(m.v - v_wr) / r;
    if (std::abs(doppler) < gate) continue;
    double snr = 0.0;
    if (!detect(m.rcs_db + o_.radar_constant_db - 40.0 * std::log10(r) + gainDb(az, el), &snr)) continue;
    Candidate c;
    c.p_r = p_r;
    c.p_w = m.p;
    c.range = r;
    c.doppler = doppler;
    c.snr_db = snr;
    c.kind = PointKind::kPerson;
    cands_.push_back(c);
  }

  // Ghosts need motion: standing still, their Doppler is zero and clutter removal eats them too.
  const double motion = std::min(1.0, v_wr.norm() / 0.3);
  const int n_mirror = n_static > 0 ? rng_.poisson(o_.mirror_rate * motion) : 0;
  if (n_mirror > 0) {
    const Tunnel::Section sec = tunnel.section(u_r);
    for (int k = 0; k < n_mirror; ++k) {
      const Candidate src =
          cands_[static_cast<std::size_t>(rng_.uniformInt(0, static_cast<int>(n_static) - 1))];
      const double pick = rng_.uniform();
      Eigen::Vector3d p0, n_out;
      if (pick < 0.4) {
        p0 = sec.floor_centre + 0.5 * sec.width * sec.e2;
        n_out = sec.e2;
      } else if (pick < 0.8) {
        p0 = sec.floor_centre - 0.5 * sec.width * sec.e2;
        n_out = -sec.e2;
      } else {
        p0 = sec.floor_centre;
        n_out = -sec.e3;
      }
      // A planar reflector images a static target into a static point behind it.
      const Eigen::Vector3d p_g = src.p_w - 2.0 * (src.p_w - p0).dot(n_out) * n_out;
      const Eigen::Vector3d d = p_g - p_wr;
      const double r = d.norm();
      if (r < o_.min_range || r > o_.max_range) continue;
      const Eigen::Vector3d p_r = R_rw * d;
      double az = 0.0, el = 0.0;
      if (!inFov(p_r, &az, &el)) continue;
      const double doppler = -d.dot(v_wr) / r;
      if (std::abs(doppler) < gate) continue;
      const double snr = src.snr_db - rng_.uniform(6.0, 14.0);
      if (snr < o_.snr_threshold_db) continue;
      Candidate c;
      c.p_r = p_r;
      c.p_w = p_g;
      c.range = r;
      c.doppler = doppler;
      c.snr_db = snr;
      c.kind = PointKind::kMirror;
      cands_.push_back(c);
    }
  }
  const int n_multipath = rng_.poisson(o_.multipath_rate * motion);
  for (int k = 0; k < n_multipath; ++k) {
    const double r = rng_.uniform(o_.min_range, std::min(1.0, o_.max_range));
    const double az = 0.95 * rng_.uniform(-half_az_, half_az_), el = 0.95 * rng_.uniform(-half_el_, half_el_);
    const double doppler = rng_.uniform(-1.5, 1.5);
    const double snr = o_.snr_threshold_db + rng_.uniform(0.0, 10.0);
    if (std::abs(doppler) < gate) continue;
    Candidate c;
    c.p_r = r * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    c.p_w = p_wr + R_wr * c.p_r;
    c.range = r;
    c.doppler = doppler;
    c.snr_db = snr;
    c.kind = PointKind::kMultipath;
    cands_.push_back(c);
  }

  // Measured Doppler bin; what lands in the zero bin is removed with the static clutter.
  std::size_t kept = 0;
  for (Candidate& c : cands_) {
    const double measured = o_.noise_free ? c.doppler : c.doppler + rng_.normal(0.0, o_.doppler_sigma);
    c.dbin = std::llround(measured / o_.doppler_resolution);
    c.rbin = static_cast<long long>(std::floor(c.range / o_.range_resolution));
    if (c.dbin == 0) continue;
    cands_[kept++] = c;
  }
  cands_.resize(kept);
  // One detection per range-Doppler cell: the strongest.
  std::sort(cands_.begin(), cands_.end(), [](const Candidate& a, const Candidate& b) {
    if (a.rbin != b.rbin) return a.rbin < b.rbin;
    if (a.dbin != b.dbin) return a.dbin < b.dbin;
    return a.snr_db > b.snr_db;
  });
  kept = 0;
  for (std::size_t i = 0; i < cands_.size(); ++i) {
    if (kept > 0 && cands_[kept - 1].rbin == cands_[i].rbin && cands_[kept - 1].dbin == cands_[i].dbin)
      continue;
    cands_[kept++] = cands_[i];
  }
  cands_.resize(kept);
  kept = 0;
  for (std::size_t i = 0; i < cands_.size(); ++i) {
    if (!rng_.bernoulli(o_.dropout)) cands_[kept++] = cands_[i];
  }
  cands_.resize(kept);
  const std::size_t budget = static_cast<std::size_t>(rng_.uniformInt(o_.max_points_min, o_.max_points_max));
  if (cands_.size() > budget) {
    std::nth_element(cands_.begin(), cands_.begin() + static_cast<std::ptrdiff_t>(budget), cands_.end(),
                     [](const Candidate& a, const Candidate& b) { return a.snr_db > b.snr_db; });
    cands_.resize(budget);
  }
  std::sort(cands_.begin(), cands_.end(),
            [](const Candidate& a, const Candidate& b) { return a.range < b.range; });

  for (const Candidate& c : cands_) {
    RadarPoint pt;
    if (o_.noise_free) {
      pt.p_r = c.p_r;
      pt.doppler = c.doppler;
    } else {
      const double rho = std::hypot(c.p_r.x(), c.p_r.y());
      const double az =
          std::atan2(c.p_r.y(), c.p_r.x()) + rng_.normal(0.0, o_.azimuth_sigma_deg * kRadPerDeg);
      const double el = std::atan2(c.p_r.z(), rho) + rng_.normal(0.0, o_.elevation_sigma_deg * kRadPerDeg);
      const double r = std::max(0.05, c.range + rng_.normal(0.0, o_.range_sigma));
      pt.p_r = r * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
      pt.doppler = static_cast<double>(c.dbin) * o_.doppler_resolution;
    }
    pt.intensity = c.snr_db;
    out->points.push_back(pt);
    out->kinds.push_back(c.kind);
  }
}

}  // namespace mrio::sim

#include "mrio/sim/motion.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace mrio::sim {

namespace {

// 8-point Gauss-Legendre on [-1, 1].
constexpr double kGlX[4] = {0.1834346424956498, 0.5255324099163290, 0.7966664774136267, 0.9602898564975363};
constexpr double kGlW[4] = {0.3626837833783620, 0.3137066458778873, 0.2223810344533745, 0.1012285362903763};

}  // namespace

BaseCurve::BaseCurve(SmoothProfile curvature, SmoothProfile grade, double u_min, double u_max, double period)
    : kappa_(std::move(curvature)), grade_(std::move(grade)), u_min_(u_min), u_max_(u_max), period_(period) {
  if (period_ > 0.0) {
    u_min_ = 0.0;
    u_max_ = period_;
    turn_per_period_ = kappa_.integral(period_) - kappa_.integral(0.0);
  }
  if (!(u_max_ > u_min_) || u_min_ > 0.0 || u_max_ < 0.0) {
    throw std::invalid_argument("BaseCurve: the station range must contain 0");
  }
  // Nodes at multiples of step_ so that u = 0 (the origin) is one of them.
  const int k_lo = static_cast<int>(std::floor(u_min_ / step_));
  const int k_hi = static_cast<int>(std::ceil(u_max_ / step_));
  table_.assign(static_cast<std::size_t>(k_hi - k_lo + 1), Eigen::Vector3d::Zero());
  const int k0 = -k_lo;
  for (int k = k0 + 1; k <= k_hi - k_lo; ++k) {
    const double a = (k - 1 + k_lo) * step_;
    table_[k] = table_[k - 1] + integrate(a, a + step_);
  }
  for (int k = k0 - 1; k >= 0; --k) {
    const double a = (k + k_lo) * step_;
    table_[k] = table_[k + 1] - integrate(a, a + step_);
  }
  u_min_ = k_lo * step_;
}

double BaseCurve::wrap(double u) const {
  if (period_ <= 0.0) return u;
  return u - period_ * std::floor(u / period_);
}

double BaseCurve::yaw(double u) const {
  if (period_ <= 0.0) return kappa_.integral(u);
  const double laps = std::floor(u / period_);
  return kappa_.integral(u - laps * period_) + laps * turn_per_period_;
}

Eigen::Vector3d BaseCurve::tangent(double u) const {
  const double psi = yaw(u);
  const double g = grade_.value(wrap(u));
  return {std::cos(psi) * std::cos(g), std::sin(psi) * std::cos(g), std::sin(g)};
}

Eigen::Vector3d BaseCurve::integrate(double a, double b) const {
  const double half = 0.5 * (b - a), mid = 0.5 * (a + b);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (int i = 0; i < 4; ++i) {
    sum += kGlW[i] * (tangent(mid - half * kGlX[i]) + tangent(mid + half * kGlX[i]));
  }
  return half * sum;
}

Eigen::Vector3d BaseCurve::position(double u) const {
  const double uw = wrap(u);
  const int n = static_cast<int>(table_.size());
  const int k = std::clamp(static_cast<int>(std::floor((uw - u_min_) / step_)), 0, n - 1);
  const double uk = u_min_ + k * step_;
  return table_[k] + integrate(uk, uw);
}

BaseCurve::Point BaseCurve::eval(double u) const {
  Point pt;
  const double uw = wrap(u);
  pt.p = position(u);
  pt.yaw = yaw(u);
  const SmoothProfile::Eval k = kappa_.eval(uw);
  const SmoothProfile::Eval g = grade_.eval(uw);
  pt.kappa = k.f;
  pt.dkappa = k.d1;
  pt.grade = g.f;
  pt.dgrade = g.d1;
  pt.d2grade = g.d2;
  const double cp = std::cos(pt.yaw), sp = std::sin(pt.yaw), cg = std::cos(g.f), sg = std::sin(g.f);
  pt.t = {cp * cg, sp * cg, sg};
  const Eigen::Vector3d dt_dpsi(-sp * cg, cp * cg, 0.0);
  const Eigen::Vector3d dt_dgamma(-cp * sg, -sp * sg, cg);
  pt.dt_du = k.f * dt_dpsi + g.d1 * dt_dgamma;
  pt.left = {-sp, cp, 0.0};
  return pt;
}

void Route::add(double u0, double length, int dir) {
  if (!(length > 0.0)) throw std::invalid_argument("Route: piece length must be positive");
  pieces_.push_back({length_, length, u0, dir >= 0 ? 1 : -1});
  length_ += length;
}

const RoutePiece& Route::pieceAt(double s) const {
  if (pieces_.empty()) throw std::logic_error("Route: empty");
  auto it = std::upper_bound(pieces_.begin(), pieces_.end(), s,
                             [](double v, const RoutePiece& p) { return v < p.s0; });
  return it == pieces_.begin() ? pieces_.front() : *(it - 1);
}

double Route::stationAt(double s) const {
  const RoutePiece& p = pieceAt(s);
  return p.u0 + p.dir * (s - p.s0);
}

Motion::Motion(std::shared_ptr<const BaseCurve> base, Route route, SmoothProfile speed, SmoothProfile pivot,
               BodyWobble wobble)
    : base_(std::move(base)),
      route_(std::move(route)),
      speed_(std::move(speed)),
      pivot_(std::move(pivot)),
      wobble_(std::move(wobble)) {}

namespace {

struct Angle {
  double f = 0.0, d1 = 0.0, d2 = 0.0;
  Angle& operator+=(const Angle& o) {
    f += o.f;
    d1 += o.d1;
    d2 += o.d2;
    return *this;
  }
};

// f(s(t)) with s' = v, s'' = a.
Angle alongRoute(const SineSum& fn, double s, double v, double a) {
  const SineSum::Eval e = fn.eval(s);
  return {e.f, e.d1 * v, e.d2 * v * v + e.d1 * a};
}

// envelope(t) * g(t).
Angle modulated(const SineSum& fn, double t, const Angle& env) {
  const SineSum::Eval g = fn.eval(t);
  return {env.f * g.f, env.d1 * g.f + env.f * g.d1, env.d2 * g.f + 2.0 * env.d1 * g.d1 + env.f * g.d2};
}

}  // namespace

BodyState Motion::state(double t) const {
  BodyState st;
  st.t = t;
  const SmoothProfile::Eval sp = speed_.eval(t);
  const double s = speed_.integral(t);
  const double v = sp.f, a = sp.d1, jerk = sp.d2;
  const RoutePiece& piece = route_.pieceAt(s);
  const int dir = piece.dir;
  const double u = piece.u0 + dir * (s - piece.s0);
  const double ud = dir * v, udd = dir * a;
  const BaseCurve::Point bp = base_->eval(u);

  const SmoothProfile::Eval pv = pivot_.eval(t);
  const double sgn = pv.d1 > 0.0 ? 1.0 : (pv.d1 < 0.0 ? -1.0 : 0.0);
  const Angle env{v / wobble_.speed_ref + sgn * pv.d1 / wobble_.pivot_rate_ref,
                  a / wobble_.speed_ref + sgn * pv.d2 / wobble_.pivot_rate_ref,
                  jerk / wobble_.speed_ref + sgn * pv.d3 / wobble_.pivot_rate_ref};

  Angle yaw{bp.yaw + pv.f, bp.kappa * ud + pv.d1, bp.dkappa * ud * ud + bp.kappa * udd + pv.d2};
  yaw += modulated(wobble_.yaw_t, t, env);
  // Nose up on an upward grade: pitch = -gamma when driving forward along the curve, +gamma backward.
  Angle pitch{-dir * bp.grade, -dir * bp.dgrade * ud, -dir * (bp.d2grade * ud * ud + bp.dgrade * udd)};
  pitch += alongRoute(wobble_.pitch_s, s, v, a);
  pitch += modulated(wobble_.pitch_t, t, env);
  Angle roll = alongRoute(wobble_.roll_s, s, v, a);
  roll += modulated(wobble_.roll_t, t, env);
  const Angle bounce = modulated(wobble_.bounce_t, t, env);

  st.p_w = bp.p + bounce.f * Eigen::Vector3d::UnitZ();
  st.v_w = bp.t * ud + bounce.d1 * Eigen::Vector3d::UnitZ();
  st.a_w = bp.dt_du * ud * ud + bp.t * udd + bounce.d2 * Eigen::Vector3d::UnitZ();

  // R = Rz(yaw) Ry(pitch) Rx(roll) and its ZYX body rates, differentiated once more for alpha.
  const double cr = std::cos(roll.f), sr = std::sin(roll.f);
  const double cp = std::cos(pitch.f), spt = std::sin(pitch.f);
  const double cy = std::cos(yaw.f), sy = std::sin(yaw.f);
  st.R_wb << cy * cp, cy * spt * sr - sy * cr, cy * spt * cr + sy * sr,  //
      sy * cp, sy * spt * sr + cy * cr, sy * spt * cr - cy * sr,         //
      -spt, cp * sr, cp * cr;
  st.q_wb = Eigen::Quaterniond(st.R_wb).normalized();
  const double rd = roll.d1, pd = pitch.d1, yd = yaw.d1;
  const double rdd = roll.d2, pdd = pitch.d2, ydd = yaw.d2;
  st.omega_b = {rd - yd * spt, pd * cr + yd * cp * sr, -pd * sr + yd * cp * cr};
  st.alpha_b = {rdd - ydd * spt - yd * pd * cp,
                pdd * cr - pd * rd * sr + ydd * cp * sr - yd * pd * spt * sr + yd * rd * cp * cr,
                -pdd * sr - pd * rd * cr + ydd * cp * cr - yd * pd * spt * cr - yd * rd * cp * sr};
  st.s = s;
  st.speed = v;
  st.u = u;
  st.dir = dir;
  return st;
}

}  // namespace mrio::sim

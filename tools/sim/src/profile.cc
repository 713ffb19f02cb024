#include "mrio/sim/profile.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace mrio::sim {

double Smoothstep::value(double u) {
  const double u2 = u * u, u4 = u2 * u2;
  return u4 * (35.0 + u * (-84.0 + u * (70.0 - 20.0 * u)));
}
double Smoothstep::d1(double u) {
  const double w = u * (1.0 - u);
  return 140.0 * w * w * w;
}
double Smoothstep::d2(double u) {
  const double w = u * (1.0 - u);
  return 420.0 * w * w * (1.0 - 2.0 * u);
}
double Smoothstep::d3(double u) {
  const double w = u * (1.0 - u);
  const double b = 1.0 - 2.0 * u;
  return 840.0 * w * b * b - 840.0 * w * w;
}
double Smoothstep::integral(double u) {
  const double u2 = u * u, u5 = u2 * u2 * u;
  return u5 * (7.0 + u * (-14.0 + u * (10.0 - 2.5 * u)));
}

SmoothProfile::SmoothProfile(double x0, double value0) : x0_(x0), v0_(value0), x_end_(x0), v_end_(value0) {}

void SmoothProfile::hold(double length) { ramp(length, v_end_); }

void SmoothProfile::ramp(double length, double value) {
  if (!(length > 0.0) || !std::isfinite(length) || !std::isfinite(value)) {
    throw std::invalid_argument("SmoothProfile: piece length must be positive and finite");
  }
  Piece p{x_end_, length, v_end_, value, integral_end_};
  pieces_.push_back(p);
  integral_end_ += length * (p.v0 + 0.5 * (p.v1 - p.v0));
  x_end_ += length;
  v_end_ = value;
}

const SmoothProfile::Piece* SmoothProfile::find(double x) const {
  if (pieces_.empty() || x < x0_ || x >= x_end_) return nullptr;
  auto it =
      std::upper_bound(pieces_.begin(), pieces_.end(), x, [](double v, const Piece& p) { return v < p.x0; });
  return &*(it - 1);
}

SmoothProfile::Eval SmoothProfile::eval(double x) const {
  Eval e;
  const Piece* p = find(x);
  if (!p) {
    e.f = x < x0_ ? v0_ : v_end_;
    return e;
  }
  const double u = (x - p->x0) / p->length;
  const double dv = p->v1 - p->v0;
  if (dv == 0.0) {
    e.f = p->v0;
    return e;
  }
  const double L = p->length;
  e.f = p->v0 + dv * Smoothstep::value(u);
  e.d1 = dv / L * Smoothstep::d1(u);
  e.d2 = dv / (L * L) * Smoothstep::d2(u);
  e.d3 = dv / (L * L * L) * Smoothstep::d3(u);
  return e;
}

double SmoothProfile::integral(double x) const {
  if (x < x0_) return (x - x0_) * v0_;
  if (x >= x_end_) return integral_end_ + (x - x_end_) * v_end_;
  const Piece* p = find(x);
  const double tau = x - p->x0;
  return p->integral0 + p->v0 * tau + (p->v1 - p->v0) * p->length * Smoothstep::integral(tau / p->length);
}

void SineSum::add(double amplitude, double angular_frequency, double phase) {
  terms_.push_back({amplitude, angular_frequency, phase});
}

SineSum::Eval SineSum::eval(double x) const {
  Eval e;
  for (const Term& t : terms_) {
    const double arg = t.w * x + t.phi;
    const double s = std::sin(arg), c = std::cos(arg);
    e.f += t.a * s;
    e.d1 += t.a * t.w * c;
    e.d2 -= t.a * t.w * t.w * s;
  }
  return e;
}

}  // namespace mrio::sim

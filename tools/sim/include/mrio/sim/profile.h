#pragma once
// Smooth one-dimensional profiles: constant pieces joined by septic smoothstep ramps. The ramp's
// first three derivatives vanish at both ends, so speed, curvature, grade and heading built from it
// are C3 and everything the IMU sees (acceleration, angular rate and its derivative) is continuous.
#include <vector>

namespace mrio::sim {

/// S(u) = 35u^4 - 84u^5 + 70u^6 - 20u^7 on [0, 1] and its derivatives and integral.
struct Smoothstep {
  static double value(double u);
  static double d1(double u);
  static double d2(double u);
  static double d3(double u);
  static double integral(double u);  ///< int_0^u S; 1/2 at u = 1
};

class SmoothProfile {
 public:
  explicit SmoothProfile(double x0 = 0.0, double value0 = 0.0);

  /// Keeps the current value for `length`.
  void hold(double length);
  /// Goes from the current value to `value` over `length` (> 0).
  void ramp(double length, double value);

  double begin() const { return x0_; }
  double end() const { return x_end_; }
  double endValue() const { return v_end_; }

  struct Eval {
    double f = 0.0, d1 = 0.0, d2 = 0.0, d3 = 0.0;
  };
  /// Constant extrapolation outside [begin, end].
  Eval eval(double x) const;
  double value(double x) const { return eval(x).f; }
  /// int_begin^x f (linear extrapolation outside).
  double integral(double x) const;

 private:
  struct Piece {
    double x0, length, v0, v1, integral0;
  };
  const Piece* find(double x) const;
  double x0_, v0_, x_end_, v_end_, integral_end_ = 0.0;
  std::vector<Piece> pieces_;
};

/// Sum of sinusoids a_k sin(w_k x + phi_k) with analytic derivatives.
class SineSum {
 public:
  void add(double amplitude, double angular_frequency, double phase);
  bool empty() const { return terms_.empty(); }
  struct Eval {
    double f = 0.0, d1 = 0.0, d2 = 0.0;
  };
  Eval eval(double x) const;

 private:
  struct Term {
    double a, w, phi;
  };
  std::vector<Term> terms_;
};

}  // namespace mrio::sim

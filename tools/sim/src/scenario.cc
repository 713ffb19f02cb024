#include "mrio/sim/scenario.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "mrio/core/conventions.h"
#include "mrio/sim/rng.h"

namespace mrio::sim {

namespace {

constexpr double kTwoPi = 2.0 * M_PI;
constexpr double kFar = 1e9;

double rampTime(double dv, double a_max) {
  // The septic ramp peaks at 2.1875 * dv / T.
  return std::max(2.0, 2.1875 * std::abs(dv) / a_max);
}

struct RunSection {
  double length, v;
};

// One rest-to-rest run over consecutive sections, appended to `speed`; returns its duration.
double planRun(std::vector<RunSection> secs, double a_max, SmoothProfile* speed) {
  const std::size_t n = secs.size();
  std::vector<double> need(n, 0.0);
  auto rampDistance = [&](double v0, double v1) { return 0.5 * (v0 + v1) * rampTime(v1 - v0, a_max); };
  for (int iter = 0;; ++iter) {
    std::fill(need.begin(), need.end(), 0.0);
    need[0] += rampDistance(0.0, secs[0].v);
    need[n - 1] += rampDistance(secs[n - 1].v, 0.0);
    for (std::size_t i = 0; i + 1 < n; ++i) {
      const double dv = secs[i + 1].v - secs[i].v;
      if (dv == 0.0) continue;
      // Slow down before a slower section, speed up after leaving it.
      need[dv < 0.0 ? i : i + 1] += rampDistance(secs[i].v, secs[i + 1].v);
    }
    bool ok = true;
    for (std::size_t i = 0; i < n && ok; ++i) {
      if (need[i] > secs[i].length + 1e-9) {
        secs[i].v *= 0.9;
        ok = false;
      }
    }
    if (ok) break;
    if (iter > 2000 || secs[0].v < 0.02) throw std::runtime_error("planMotion: a run is too short to drive");
  }
  double t = 0.0;
  double v = 0.0;
  auto ramp = [&](double v1) {
    const double T = rampTime(v1 - v, a_max);
    speed->ramp(T, v1);
    t += T;
    v = v1;
  };
  for (std::size_t i = 0; i < n; ++i) {
    if (secs[i].v != v) ramp(secs[i].v);
    const double cruise = secs[i].length - need[i];
    if (cruise > 1e-9) {
      speed->hold(cruise / secs[i].v);
      t += cruise / secs[i].v;
    }
  }
  ramp(0.0);
  return t;
}

struct BaseSection {
  double u0, u1, v_fwd, v_bwd;
};

// Speeds along the route from speeds along the base curve (per direction of travel).
std::vector<SpeedSection> mapSections(const Route& route, const std::vector<BaseSection>& base,
                                      double period) {
  std::vector<SpeedSection> out;
  for (const RoutePiece& piece : route.pieces()) {
    const double ua = piece.dir > 0 ? piece.u0 : piece.u0 - piece.length;
    const double ub = ua + piece.length;
    const int k0 = period > 0.0 ? static_cast<int>(std::floor(ua / period)) : 0;
    const int k1 = period > 0.0 ? static_cast<int>(std::floor(ub / period)) : 0;
    for (int k = k0; k <= k1; ++k) {
      for (const BaseSection& b : base) {
        const double lo = std::max(ua, b.u0 + k * period), hi = std::min(ub, b.u1 + k * period);
        if (hi <= lo) continue;
        SpeedSection s;
        s.s0 = piece.dir > 0 ? piece.s0 + lo - piece.u0 : piece.s0 + piece.u0 - hi;
        s.s1 = piece.dir > 0 ? piece.s0 + hi - piece.u0 : piece.s0 + piece.u0 - lo;
        s.v = piece.dir > 0 ? b.v_fwd : b.v_bwd;
        out.push_back(s);
      }
    }
  }
  std::sort(out.begin(), out.end(), [](const SpeedSection& a, const SpeedSection& b) { return a.s0 < b.s0; });
  return out;
}

BodyWobble makeWobble(Rng& rng) {
  BodyWobble w;
  for (int i = 0; i < 3; ++i) {
    w.roll_s.add(rng.uniform(0.15, 0.45) * kRadPerDeg, kTwoPi / rng.uniform(1.5, 8.0),
                 rng.uniform(0.0, kTwoPi));
    w.pitch_s.add(rng.uniform(0.10, 0.35) * kRadPerDeg, kTwoPi / rng.uniform(1.5, 8.0),
                  rng.uniform(0.0, kTwoPi));
  }
  for (int i = 0; i < 2; ++i) {
    w.roll_t.add(rng.uniform(0.01, 0.03) * kRadPerDeg, kTwoPi * rng.uniform(4.0, 11.0),
                 rng.uniform(0.0, kTwoPi));
    w.pitch_t.add(rng.uniform(0.01, 0.03) * kRadPerDeg, kTwoPi * rng.uniform(4.0, 11.0),
                  rng.uniform(0.0, kTwoPi));
    w.yaw_t.add(rng.uniform(0.005, 0.015) * kRadPerDeg, kTwoPi * rng.uniform(4.0, 11.0),
                rng.uniform(0.0, kTwoPi));
    w.bounce_t.add(rng.uniform(0.5e-4, 1.2e-4), kTwoPi * rng.uniform(7.0, 14.0), rng.uniform(0.0, kTwoPi));
  }
  return w;
}

TunnelOptions tunnelOptions(Rng& rng) {
  TunnelOptions o;
  o.width = rng.uniform(4.2, 4.8);
  o.height = rng.uniform(3.5, 4.0);
  return o;
}

Pedestrian makePerson(Rng& rng, const TunnelOptions& t, double u_lo, double u_hi) {
  const double lateral = rng.sign() * rng.uniform(1.2, 0.5 * t.width - 0.6);
  return Pedestrian(rng.uniform(u_lo, u_hi), u_lo, u_hi, rng.bernoulli(0.5) ? 1 : -1, rng.uniform(1.0, 1.4),
                    lateral, rng);
}

struct Draft {
  std::shared_ptr<const BaseCurve> base;
  Route route;
  std::vector<BaseSection> sections;
  std::vector<Stop> stops;
  double tunnel_begin = 0.0, tunnel_end = 0.0;
  int people = 0;
  double people_lo = 0.0, people_hi = 0.0, people_span = 0.0;  // span > 0: each walks a random stretch
  std::string description;
};

Draft tunnelLoop(Rng& rng, double scale) {
  Draft d;
  const double long_side = rng.uniform(22.5, 26.0), short_side = rng.uniform(9.5, 11.0);
  const double radius = rng.uniform(4.3, 5.0);
  const double ramp = 2.0, arc = 0.5 * M_PI * radius - ramp;  // kappa (arc + ramp) = pi / 2 per corner
  const double grade = std::atan(rng.uniform(0.02, 0.035));
  // The run starts (u = 0, the odometry origin) `lead` metres into the first long side; that
  // piece of side is appended at the end so the curve closes.
  const double lead = 2.0;
  SmoothProfile kappa(0.0, 0.0), gamma(0.0, 0.0);
  double u = 0.0;
  // Up on the first long side, down on the third: the loop closes in x, y and z.
  const double sides[4] = {long_side - lead, short_side, long_side, short_side};
  const double grades[4] = {grade, 0.0, -grade, 0.0};
  double side3 = 0.0;
  for (int i = 0; i < 4; ++i) {
    if (i == 2) side3 = u;
    kappa.hold(sides[i]);
    if (grades[i] != 0.0) {
      const double before = i == 0 ? 3.0 - lead : 3.0;
      gamma.hold(before);
      gamma.ramp(5.0, grades[i]);
      gamma.hold(long_side - 16.0);
      gamma.ramp(5.0, 0.0);
      gamma.hold(3.0);
    } else {
      gamma.hold(sides[i]);
    }
    const double v = rng.uniform(0.55, 0.7);
    d.sections.push_back({u, u + sides[i], v, v});
    u += sides[i];
    kappa.ramp(ramp, 1.0 / radius);
    kappa.hold(arc);
    kappa.ramp(ramp, 0.0);
    gamma.hold(2.0 * ramp + arc);
    const double vc = rng.uniform(0.35, 0.45);
    d.sections.push_back({u, u + 2.0 * ramp + arc, vc, vc});
    u += 2.0 * ramp + arc;
  }
  kappa.hold(lead);
  gamma.hold(lead);
  d.sections.push_back({u, u + lead, d.sections.front().v_fwd, d.sections.front().v_fwd});
  u += lead;
  const double L = u;
  d.base = std::make_shared<BaseCurve>(kappa, gamma, 0.0, L, L);
  d.route.add(0.0, L * scale, 1);
  for (int lap = 0;; ++lap) {
    const double s = side3 + 0.5 * long_side + lap * L;
    if (s > d.route.length() - 5.0) break;
    d.stops.push_back({s, rng.uniform(3.0, 6.0), 0.0});
  }
  d.tunnel_begin = 0.0;
  d.tunnel_end = L;
  d.people = 3;
  d.people_lo = 0.0;
  d.people_hi = L;
  d.description =
      "rounded tunnel loop, " + std::to_string(static_cast<int>(std::lround(L))) + " m per lap, gentle grade";
  return d;
}

Draft slope(Rng& rng, double scale) {
  Draft d;
  const double grade = std::atan(rng.uniform(0.10, 0.15));
  const double bend = rng.sign() / rng.uniform(30.0, 40.0);
  SmoothProfile kappa(0.0, 0.0), gamma(0.0, 0.0);
  kappa.hold(14.0);
  kappa.ramp(4.0, bend);
  kappa.hold(6.0);
  kappa.ramp(4.0, 0.0);
  kappa.hold(12.0);
  kappa.ramp(4.0, -bend);
  kappa.hold(6.0);
  kappa.ramp(4.0, 0.0);
  kappa.hold(200.0);
  const double flat = 10.0, ramp = 8.0, steep = 53.0;
  gamma.hold(flat);
  gamma.ramp(ramp, grade);
  gamma.hold(steep);
  gamma.ramp(ramp, 0.0);
  gamma.hold(200.0);
  const double top = flat + 2.0 * ramp + steep;  // the grade is back to zero here
  const double L_out = top + 6.0;                // pivot on the flat top
  d.base = std::make_shared<BaseCurve>(kappa, gamma, -25.0, L_out + 20.0);
  const double total = 2.0 * L_out * scale;
  double u = 0.0, left = total;
  int dir = 1;
  while (left > 1e-6) {
    const double len = std::min(L_out, left);
    d.route.add(u, len, dir);
    const double s_end = d.route.length();
    if (left - len > 1e-6) {
      const double pivot_time = rng.uniform(8.0, 10.0);
      d.stops.push_back({s_end, 1.0 + pivot_time + 1.5, rng.sign() * M_PI});
    }
    if (dir < 0 && len > 45.0) d.stops.push_back({s_end - len + 40.0, rng.uniform(3.0, 5.0), 0.0});
    u += dir * len;
    dir = -dir;
    left -= len;
  }
  const double v_flat = rng.uniform(0.55, 0.65);
  d.sections = {{-kFar, flat, v_flat, v_flat},
                {flat, top, rng.uniform(0.4, 0.5), rng.uniform(0.35, 0.45)},
                {top, kFar, rng.uniform(0.5, 0.6), rng.uniform(0.5, 0.6)}};
  d.tunnel_begin = -15.0;
  d.tunnel_end = L_out + 7.0;
  d.people = 2;
  d.people_lo = -10.0;
  d.people_hi = L_out + 4.0;
  d.description = "steep sloped tunnel (" +
                  std::to_string(static_cast<int>(std::lround(100.0 * std::tan(grade)))) +
                  " % grade) driven up and back down with a pivot turn at the top";
  return d;
}

Draft longRun(Rng& rng, double scale) {
  Draft d;
  const double target = 330.0 * scale;
  SmoothProfile kappa(0.0, 0.0);
  kappa.hold(15.0);
  double u = 15.0, heading = 0.0;
  d.sections.push_back({-kFar, 15.0, 0.6, 0.6});
  const double max_heading = 80.0 * kRadPerDeg;  // x keeps growing: the path never crosses itself
  while (u < target + 25.0) {
    const double straight = rng.uniform(12.0, 35.0);
    kappa.hold(straight);
    d.sections.push_back({u, u + straight, rng.uniform(0.6, 0.7), 0.0});
    d.sections.back().v_bwd = d.sections.back().v_fwd;
    u += straight;
    const bool corner = rng.bernoulli(0.2);
    const double radius = corner ? rng.uniform(6.0, 8.0) : rng.uniform(15.0, 45.0);
    const double angle = (corner ? rng.uniform(70.0, 90.0) : rng.uniform(15.0, 60.0)) * kRadPerDeg;
    const double wanted = heading + rng.sign() * angle;
    const double reached = std::clamp(wanted, -max_heading, max_heading);
    const double turn = reached - heading;
    if (std::abs(turn) < 10.0 * kRadPerDeg) continue;
    const double arc_total = std::abs(turn) * radius;
    const double ramp = std::min(3.0, 0.3 * arc_total);
    const double sign = turn > 0.0 ? 1.0 : -1.0;
    kappa.ramp(ramp, sign / radius);
    kappa.hold(arc_total - ramp);
    kappa.ramp(ramp, 0.0);
    const double v = corner ? rng.uniform(0.35, 0.45) : rng.uniform(0.5, 0.6);
    d.sections.push_back({u, u + arc_total + ramp, v, v});
    u += arc_total + ramp;
    heading = reached;
  }
  kappa.hold(40.0);
  d.sections.push_back({u, kFar, 0.6, 0.6});
  SmoothProfile gamma(0.0, 0.0);
  gamma.hold(10.0);
  while (gamma.end() < kappa.end()) {
    const double len = rng.uniform(25.0, 60.0);
    gamma.ramp(6.0, std::atan(rng.uniform(-0.06, 0.06)));
    gamma.hold(len - 6.0);
  }
  d.base = std::make_shared<BaseCurve>(kappa, gamma, -25.0, kappa.end());
  d.route.add(0.0, target, 1);
  d.stops.push_back({target / 3.0, rng.uniform(3.0, 6.0), 0.0});
  d.stops.push_back({2.0 * target / 3.0, rng.uniform(3.0, 6.0), 0.0});
  d.tunnel_begin = -15.0;
  d.tunnel_end = target + 15.0;
  d.people = 5;
  d.people_lo = 0.0;
  d.people_hi = std::max(10.0, target - 40.0);
  d.people_span = 60.0;
  d.description = "long meandering tunnel, " + std::to_string(static_cast<int>(std::lround(target))) + " m";
  return d;
}

}  // namespace

MotionPlan planMotion(double route_length, const std::vector<SpeedSection>& sections, std::vector<Stop> stops,
                      double start_hold, double end_hold, double a_max) {
  MotionPlan plan;
  plan.speed = SmoothProfile(0.0, 0.0);
  plan.pivot = SmoothProfile(0.0, 0.0);
  double t = 0.0;
  plan.speed.hold(start_hold);
  plan.pivot.hold(start_hold);
  t = start_hold;
  plan.standstills.push_back({0.0, t});
  plan.motion_start = t;
  std::sort(stops.begin(), stops.end(), [](const Stop& a, const Stop& b) { return a.s < b.s; });
  stops.erase(std::remove_if(stops.begin(), stops.end(),
                             [&](const Stop& s) { return s.s < 1.0 || s.s > route_length - 1.0; }),
              stops.end());
  stops.push_back({route_length, end_hold, 0.0});
  double s_a = 0.0;
  for (const Stop& stop : stops) {
    std::vector<RunSection> run;
    double covered = s_a;
    for (const SpeedSection& sec : sections) {
      const double lo = std::max(covered, sec.s0), hi = std::min(stop.s, sec.s1);
      if (hi <= lo + 1e-9) continue;
      if (lo > covered + 1e-9) run.push_back({lo - covered, run.empty() ? sec.v : run.back().v});
      if (!run.empty() && run.back().v == sec.v) {
        run.back().length += hi - lo;
      } else {
        run.push_back({hi - lo, sec.v});
      }
      covered = hi;
    }
    if (covered < stop.s - 1e-9) run.push_back({stop.s - covered, run.empty() ? 0.5 : run.back().v});
    const double duration = planRun(run, a_max, &plan.speed);
    plan.pivot.hold(duration);
    t += duration;
    const double begin = t;
    plan.speed.hold(stop.hold);
    if (stop.pivot != 0.0) {
      const double pre = 1.0, turn = std::max(3.0, stop.hold - 2.5);
      plan.pivot.hold(pre);
      plan.pivot.ramp(turn, plan.pivot.endValue() + stop.pivot);
      plan.pivot.hold(std::max(0.5, stop.hold - pre - turn));
      t += stop.hold;
      plan.pivots.push_back({begin, t});
    } else {
      plan.pivot.hold(stop.hold);
      t += stop.hold;
      plan.standstills.push_back({begin, t});
    }
    s_a = stop.s;
  }
  return plan;
}

const std::vector<std::string>& scenarioNames() {
  static const std::vector<std::string> names = {"tunnel_loop", "slope", "long"};
  return names;
}

Scenario makeScenario(const ScenarioOptions& options) {
  if (!(options.duration_scale >= 0.05 && options.duration_scale <= 20.0)) {
    throw std::invalid_argument("duration scale must be in [0.05, 20]");
  }
  Rng rng = Rng::stream(options.seed, "scenario/" + options.name);
  Draft d;
  if (options.name == "tunnel_loop") {
    d = tunnelLoop(rng, options.duration_scale);
  } else if (options.name == "slope") {
    d = slope(rng, options.duration_scale);
  } else if (options.name == "long") {
    d = longRun(rng, options.duration_scale);
  } else {
    throw std::invalid_argument("unknown scenario '" + options.name + "' (known: tunnel_loop, slope, long)");
  }
  Scenario sc;
  sc.name = options.name;
  sc.description = d.description;
  sc.base = d.base;
  sc.path_length = d.route.length();
  const double start_hold = rng.uniform(5.0, 8.0), end_hold = rng.uniform(3.0, 5.0);
  MotionPlan plan = planMotion(d.route.length(), mapSections(d.route, d.sections, d.base->period()), d.stops,
                               start_hold, end_hold, 0.25);
  sc.standstills = plan.standstills;
  sc.pivots = plan.pivots;
  sc.motion_start = plan.motion_start;
  Rng wobble_rng = Rng::stream(options.seed, "wobble");
  sc.motion = std::make_shared<Motion>(d.base, d.route, plan.speed, plan.pivot, makeWobble(wobble_rng));
  Rng tunnel_rng = Rng::stream(options.seed, "tunnel");
  const TunnelOptions topt = tunnelOptions(tunnel_rng);
  sc.tunnel = std::make_shared<Tunnel>(d.base, d.tunnel_begin, d.tunnel_end, topt, tunnel_rng);
  if (options.people) {
    Rng people_rng = Rng::stream(options.seed, "people");
    for (int i = 0; i < d.people; ++i) {
      double lo = d.people_lo, hi = d.people_hi;
      if (d.people_span > 0.0) {
        lo = people_rng.uniform(d.people_lo, std::max(d.people_lo, d.people_hi - d.people_span));
        hi = lo + d.people_span;
      }
      sc.people.push_back(makePerson(people_rng, topt, lo, hi));
    }
  }
  return sc;
}

}  // namespace mrio::sim

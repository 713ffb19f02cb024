#include "mrio/sim/simulator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <stdexcept>
#include <thread>

namespace mrio::sim {

namespace {

std::string validate(const SimOptions& o) {
  if (o.rig.imu_frame.empty() || o.rig.body_frame.empty()) return "the rig needs body and imu frame names";
  if (!(o.ground_truth_rate_hz >= 1.0 && o.ground_truth_rate_hz <= 1000.0))
    return "ground truth rate out of range";
  if (!(o.bias_history_rate_hz > 0.0)) return "bias history rate must be > 0";
  if (const std::string e = o.imu.validate(); !e.empty()) return "imu profile: " + e;
  if (const std::string e = validateRadarModel(o.radar); !e.empty()) return e;
  if (o.baro.enabled && !(o.baro.rate_hz > 0.0 && o.baro.rate_hz <= 1000.0 && o.baro.noise_m >= 0.0 &&
                          o.baro.drift_m_per_sqrt_s >= 0.0 && o.baro.site_pressure_pa > 0.0))
    return "barometer: rate in (0, 1000] Hz, noise and drift >= 0, site pressure > 0";
  return "";
}

// Stamps start at a plausible wall-clock time that differs between seeds.
Timestamp startStamp(std::uint64_t seed) {
  const std::uint64_t h = splitmix64(seed ^ 0x5EEDULL);
  const std::int64_t offset_s = static_cast<std::int64_t>(h % (86400ULL * 200ULL));
  const std::int64_t frac_ns = static_cast<std::int64_t>((h >> 20) % 1'000'000'000ULL);
  return 1'700'000'000LL * 1'000'000'000LL + offset_s * 1'000'000'000LL + frac_ns;
}

std::vector<SimScan> runRadar(const SimOptions& o, const SimResult& r, int index, double* phase) {
  const SimRadar& mount = o.rig.radars[static_cast<std::size_t>(index)];
  Rng timing = Rng::stream(o.seed, "radar-timing/" + mount.name);
  RadarModelOptions ro = o.radar;
  ro.noise_free = ro.noise_free || o.noise_free;
  if (!o.ghosts) {
    ro.multipath_rate = 0.0;
    ro.mirror_rate = 0.0;
  }
  RadarSimulator radar(ro, mount.T_br, Rng::stream(o.seed, "radar/" + mount.name));
  const double period = 1.0 / ro.rate_hz;
  *phase = timing.uniform(0.0, period);
  std::vector<SimScan> scans;
  scans.reserve(static_cast<std::size_t>(r.duration / period) + 2);
  for (int k = 0;; ++k) {
    const double jitter =
        std::clamp(timing.normal(0.0, ro.jitter_sigma_s), -3.0 * ro.jitter_sigma_s, 3.0 * ro.jitter_sigma_s);
    const double t_nominal = *phase + k * period + jitter;
    if (t_nominal > r.duration) break;
    SimScan scan;
    scan.t = r.stamp(std::max(0.0, t_nominal));
    scan.t_rel = toSeconds(scan.t - r.t0);  // physics at exactly the stamped time
    scan.radar = index;
    radar.scan(r.scenario.motion->state(scan.t_rel), *r.scenario.tunnel, r.scenario.people, &scan);
    scans.push_back(std::move(scan));
  }
  return scans;
}

}  // namespace

SimResult simulate(const SimOptions& options) {
  const auto wall0 = std::chrono::steady_clock::now();
  if (const std::string e = validate(options); !e.empty()) throw std::invalid_argument("simulator: " + e);
  SimResult r;
  r.options = options;
  ScenarioOptions so;
  so.name = options.scenario;
  so.seed = options.seed;
  so.duration_scale = options.duration_scale;
  so.people = options.people;
  r.scenario = makeScenario(so);
  r.t0 = startStamp(options.seed);
  r.duration = r.scenario.duration();
  const Motion& motion = *r.scenario.motion;

  // IMU and bias history.
  {
    ImuSimulator imu(options.imu, options.rig.T_bi, options.noise_free, Rng::stream(options.seed, "imu"));
    const Timestamp period = fromSeconds(1.0 / options.imu.rate_hz);
    const Timestamp bias_period = fromSeconds(1.0 / options.bias_history_rate_hz);
    const std::int64_t n = static_cast<std::int64_t>(std::floor(r.duration / toSeconds(period))) + 1;
    r.imu.reserve(static_cast<std::size_t>(n));
    Timestamp next_bias = 0;
    for (std::int64_t k = 0; k < n; ++k) {
      const Timestamp dt = k * period;
      r.imu.push_back(imu.sample(motion.state(toSeconds(dt)), r.t0 + dt));
      if (dt >= next_bias) {
        r.bias_history.push_back(imu.bias());
        next_bias += bias_period;
      }
    }
    r.ahrs_yaw_offset = imu.ahrsYawOffset();
  }
  // Barometer: the body's true height through the standard atmosphere's isothermal formula
  // (scale height R T_0 / (g_0 M), 15 C), with white noise and a random-walk wander.
  if (options.baro.enabled) {
    constexpr double kScaleHeight = 8.3144598 * 288.15 / (9.80665 * 0.0289644);  // ~8434 m
    Rng rng = Rng::stream(options.seed, "baro");
    const double dt = 1.0 / options.baro.rate_hz;
    const bool noisy = !options.noise_free;
    double wander = 0.0;
    // Free-running: its stamps never coincide with the IMU's grid (whose period divides 20 ms).
    constexpr double kPhase = 0.0013;
    for (std::int64_t k = 0; kPhase + k * dt <= r.duration; ++k) {
      const double t = kPhase + k * dt;
      if (noisy) wander += options.baro.drift_m_per_sqrt_s * std::sqrt(dt) * rng.normal();
      const double h = motion.state(t).p_w.z() + (noisy ? wander + options.baro.noise_m * rng.normal() : 0.0);
      PressureSample p;
      p.t = r.t0 + fromSeconds(t);
      p.pressure_pa = options.baro.site_pressure_pa * std::exp(-h / kScaleHeight);
      const double sigma_pa = options.baro.noise_m * p.pressure_pa / kScaleHeight;
      p.variance_pa2 = sigma_pa * sigma_pa;
      r.pressure.push_back(p);
    }
  }
  // Ground truth.
  {
    const Timestamp period = fromSeconds(1.0 / options.ground_truth_rate_hz);
    for (Timestamp dt = 0; toSeconds(dt) <= r.duration; dt += period) {
      const BodyState st = motion.state(toSeconds(dt));
      StampedPose p;
      p.t = r.t0 + dt;
      p.T_wb.q = st.q_wb;
      p.T_wb.p = st.p_w;
      r.ground_truth.push_back(p);
    }
  }
  // Radars: independent random streams, so they can run in parallel and stay deterministic.
  const int n_radars = static_cast<int>(options.rig.radars.size());
  std::vector<std::vector<SimScan>> per_radar(static_cast<std::size_t>(n_radars));
  r.radar_phase.assign(static_cast<std::size_t>(n_radars), 0.0);
  const int hw = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int threads = std::clamp(options.threads > 0 ? options.threads : hw, 1, std::max(1, n_radars));
  std::vector<std::thread> pool;
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(threads));
  for (int w = 0; w < threads; ++w) {
    pool.emplace_back([&, w]() {
      try {
        for (int i = w; i < n_radars; i += threads) {
          per_radar[static_cast<std::size_t>(i)] =
              runRadar(options, r, i, &r.radar_phase[static_cast<std::size_t>(i)]);
        }
      } catch (...) {
        errors[static_cast<std::size_t>(w)] = std::current_exception();
      }
    });
  }
  for (std::thread& t : pool) t.join();
  for (const std::exception_ptr& e : errors) {
    if (e) std::rethrow_exception(e);
  }
  for (auto& scans : per_radar) {
    for (SimScan& s : scans) r.scans.push_back(std::move(s));
  }
  std::stable_sort(r.scans.begin(), r.scans.end(),
                   [](const SimScan& a, const SimScan& b) { return a.t < b.t; });
  r.generation_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return r;
}

PointStats pointStats(const SimResult& result, int radar, double t_from, double t_to) {
  PointStats s;
  std::vector<double> counts;
  for (const SimScan& scan : result.scans) {
    if ((radar >= 0 && scan.radar != radar) || scan.t_rel < t_from || scan.t_rel > t_to) continue;
    counts.push_back(static_cast<double>(scan.points.size()));
    s.points += scan.points.size();
    if (scan.points.empty()) ++s.empty_frames;
    for (PointKind k : scan.kinds) ++s.by_kind[static_cast<int>(k)];
  }
  s.frames = counts.size();
  if (counts.empty()) return s;
  std::sort(counts.begin(), counts.end());
  auto pct = [&](double p) {
    return counts[static_cast<std::size_t>(p * static_cast<double>(counts.size() - 1))];
  };
  s.mean = static_cast<double>(s.points) / static_cast<double>(s.frames);
  s.p10 = pct(0.1);
  s.p50 = pct(0.5);
  s.p90 = pct(0.9);
  s.max = counts.back();
  return s;
}

}  // namespace mrio::sim

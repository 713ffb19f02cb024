#include "mrio/sim/imu_model.h"

#include <cmath>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"

namespace mrio::sim {

namespace {

void visitTriad(OptionsVisitor& v, ImuTriadModel& m) {
  v.field("noise_density", m.noise_density);
  v.field("bias_turn_on", m.bias_turn_on);
  v.field("bias_instability", m.bias_instability);
  v.field("bias_time_constant", m.bias_time_constant);
  v.field("bias_random_walk", m.bias_random_walk);
  v.field("thermal_amplitude", m.thermal_amplitude);
  v.field("thermal_sine_amplitude", m.thermal_sine_amplitude);
}

std::string validateTriad(const ImuTriadModel& m, const std::string& name) {
  if (!(m.noise_density >= 0.0)) return name + ".noise_density must be >= 0";
  if (!(m.bias_turn_on >= 0.0)) return name + ".bias_turn_on must be >= 0";
  if (!(m.bias_instability >= 0.0)) return name + ".bias_instability must be >= 0";
  if (!(m.bias_time_constant > 0.0)) return name + ".bias_time_constant must be > 0";
  if (!(m.bias_random_walk >= 0.0)) return name + ".bias_random_walk must be >= 0";
  if (!m.thermal_amplitude.allFinite() || !m.thermal_sine_amplitude.allFinite())
    return name + ": thermal amplitudes must be finite";
  return "";
}

}  // namespace

void visitOptions(OptionsVisitor& v, ImuProfile& p) {
  v.field("name", p.name);
  v.field("description", p.description);
  v.field("rate_hz", p.rate_hz);
  v.section("gyro", [&](OptionsVisitor& s) { visitTriad(s, p.gyro); });
  v.section("accel", [&](OptionsVisitor& s) { visitTriad(s, p.accel); });
  v.section("thermal", [&](OptionsVisitor& s) {
    s.field("time_constant", p.thermal.time_constant);
    s.field("sine_period", p.thermal.sine_period);
    s.field("amplitude_spread", p.thermal.amplitude_spread);
  });
  v.section("ahrs", [&](OptionsVisitor& s) {
    s.field("enabled", p.ahrs.enabled);
    s.field("tilt_sigma_deg", p.ahrs.tilt_sigma_deg);
    s.field("tilt_time_constant", p.ahrs.tilt_time_constant);
    s.field("accel_coupling", p.ahrs.accel_coupling);
    s.field("yaw_drift_deg_per_min", p.ahrs.yaw_drift_deg_per_min);
    s.field("yaw_random_walk_deg_per_sqrt_s", p.ahrs.yaw_random_walk_deg_per_sqrt_s);
    s.field("random_yaw_offset", p.ahrs.random_yaw_offset);
  });
}

std::string ImuProfile::validate() const {
  if (!(rate_hz >= 10.0 && rate_hz <= 4000.0)) return "rate_hz must be in [10, 4000]";
  if (std::string e = validateTriad(gyro, "gyro"); !e.empty()) return e;
  if (std::string e = validateTriad(accel, "accel"); !e.empty()) return e;
  if (!(thermal.time_constant > 0.0)) return "thermal.time_constant must be > 0";
  if (!(thermal.sine_period > 0.0)) return "thermal.sine_period must be > 0";
  if (!(thermal.amplitude_spread >= 0.0 && thermal.amplitude_spread < 1.0))
    return "thermal.amplitude_spread must be in [0, 1)";
  if (!(ahrs.tilt_sigma_deg >= 0.0)) return "ahrs.tilt_sigma_deg must be >= 0";
  if (!(ahrs.tilt_time_constant > 0.0)) return "ahrs.tilt_time_constant must be > 0";
  if (!(ahrs.accel_coupling >= 0.0 && ahrs.accel_coupling <= 1.0))
    return "ahrs.accel_coupling must be in [0, 1]";
  if (!(ahrs.yaw_drift_deg_per_min >= 0.0)) return "ahrs.yaw_drift_deg_per_min must be >= 0";
  if (!(ahrs.yaw_random_walk_deg_per_sqrt_s >= 0.0))
    return "ahrs.yaw_random_walk_deg_per_sqrt_s must be >= 0";
  return "";
}

ImuSimulator::ImuSimulator(const ImuProfile& profile, const Pose3& T_bi, bool noise_free, Rng rng)
    : p_(profile), T_bi_(T_bi), noise_free_(noise_free), rng_(std::move(rng)) {
  ba0_ = rng_.normal3(p_.accel.bias_turn_on);
  bg0_ = rng_.normal3(p_.gyro.bias_turn_on);
  ba_gm_ = rng_.normal3(p_.accel.bias_instability);
  bg_gm_ = rng_.normal3(p_.gyro.bias_instability);
  ba_rw_.setZero();
  bg_rw_.setZero();
  auto spread = [&]() { return std::max(0.0, 1.0 + p_.thermal.amplitude_spread * rng_.normal()); };
  auto amplitudes = [&](const Eigen::Vector3d& nominal) {
    Eigen::Vector3d a;
    for (int i = 0; i < 3; ++i) a[i] = nominal[i] * spread() * rng_.sign();
    return a;
  };
  auto phases = [&]() {
    return Eigen::Vector3d(rng_.uniform(0.0, 2.0 * M_PI), rng_.uniform(0.0, 2.0 * M_PI),
                           rng_.uniform(0.0, 2.0 * M_PI));
  };
  a_amp_ = amplitudes(p_.accel.thermal_amplitude);
  a_sine_ = amplitudes(p_.accel.thermal_sine_amplitude);
  a_phase_ = phases();
  g_amp_ = amplitudes(p_.gyro.thermal_amplitude);
  g_sine_ = amplitudes(p_.gyro.thermal_sine_amplitude);
  g_phase_ = phases();
  yaw_offset_ = p_.ahrs.random_yaw_offset ? rng_.uniform(-M_PI, M_PI) : 0.0;
  yaw_rate_ = rng_.normal(0.0, p_.ahrs.yaw_drift_deg_per_min * kRadPerDeg / 60.0);
  tilt_gm_ = Eigen::Vector2d(rng_.normal(), rng_.normal()) * p_.ahrs.tilt_sigma_deg * kRadPerDeg;
  if (noise_free_) yaw_offset_ = 0.0;
}

Eigen::Vector3d ImuSimulator::thermal(const Eigen::Vector3d& amp, const Eigen::Vector3d& sine,
                                      const Eigen::Vector3d& phase, double t) const {
  const double settle = 1.0 - std::exp(-t / p_.thermal.time_constant);
  const double w = 2.0 * M_PI / p_.thermal.sine_period;
  Eigen::Vector3d b;
  for (int i = 0; i < 3; ++i)
    b[i] = amp[i] * settle + sine[i] * (std::sin(w * t + phase[i]) - std::sin(phase[i]));
  return b;
}

void ImuSimulator::ideal(const BodyState& st, const Pose3& T_bi, Eigen::Vector3d* accel_i,
                         Eigen::Vector3d* gyro_i) {
  const Eigen::Matrix3d R_bi = T_bi.R();
  const Eigen::Matrix3d R_wi = st.R_wb * R_bi;
  *accel_i = R_wi.transpose() * (st.pointAcceleration(T_bi.p) - gravityWorld());
  *gyro_i = R_bi.transpose() * st.omega_b;
}

ImuSample ImuSimulator::sample(const BodyState& st, Timestamp stamp) {
  ImuSample out;
  out.t = stamp;
  const double t = st.t;
  const double dt = last_t_ < 0.0 ? 0.0 : t - last_t_;
  last_t_ = t;
  Eigen::Vector3d accel, gyro;
  ideal(st, T_bi_, &accel, &gyro);
  bias_.t = t;
  if (noise_free_) {
    bias_.accel.setZero();
    bias_.gyro.setZero();
    out.accel_i = accel;
    out.gyro_i = gyro;
    out.has_orientation = p_.ahrs.enabled;
    out.q_wi = (st.q_wb * T_bi_.q).normalized();
    return out;
  }
  auto gaussMarkov = [&](Eigen::Vector3d& b, const ImuTriadModel& m) {
    const double phi = std::exp(-dt / m.bias_time_constant);
    b = phi * b + rng_.normal3(m.bias_instability * std::sqrt(std::max(0.0, 1.0 - phi * phi)));
  };
  gaussMarkov(ba_gm_, p_.accel);
  gaussMarkov(bg_gm_, p_.gyro);
  ba_rw_ += rng_.normal3(p_.accel.bias_random_walk * std::sqrt(dt));
  bg_rw_ += rng_.normal3(p_.gyro.bias_random_walk * std::sqrt(dt));
  bias_.accel = ba0_ + ba_gm_ + ba_rw_ + thermal(a_amp_, a_sine_, a_phase_, t);
  bias_.gyro = bg0_ + bg_gm_ + bg_rw_ + thermal(g_amp_, g_sine_, g_phase_, t);
  const double sqrt_rate = std::sqrt(p_.rate_hz);
  out.accel_i = accel + bias_.accel + rng_.normal3(p_.accel.noise_density * sqrt_rate);
  out.gyro_i = gyro + bias_.gyro + rng_.normal3(p_.gyro.noise_density * sqrt_rate);

  // AHRS: the attitude filter's own errors, not derived from the noisy samples above.
  out.has_orientation = p_.ahrs.enabled;
  yaw_rw_ += rng_.normal(0.0, p_.ahrs.yaw_random_walk_deg_per_sqrt_s * kRadPerDeg * std::sqrt(dt));
  const double tilt_phi = std::exp(-dt / p_.ahrs.tilt_time_constant);
  const double tilt_sigma =
      p_.ahrs.tilt_sigma_deg * kRadPerDeg * std::sqrt(std::max(0.0, 1.0 - tilt_phi * tilt_phi));
  tilt_gm_ = tilt_phi * tilt_gm_ + Eigen::Vector2d(rng_.normal(), rng_.normal()) * tilt_sigma;
  // A filter that trusts the accelerometer tilts towards the (low-passed) horizontal acceleration.
  const Eigen::Vector3d a_h(st.a_w.x(), st.a_w.y(), 0.0);
  accel_lp_ += (a_h - accel_lp_) * (1.0 - std::exp(-dt / 2.0));
  const Eigen::Vector3d delta = p_.ahrs.accel_coupling * Eigen::Vector3d::UnitZ().cross(accel_lp_) / kGravity;
  const double yaw_err = yaw_offset_ + yaw_rate_ * t + yaw_rw_;
  const Eigen::Quaterniond err = Eigen::Quaterniond(Eigen::AngleAxisd(yaw_err, Eigen::Vector3d::UnitZ())) *
                                 expQuat(Eigen::Vector3d(tilt_gm_.x(), tilt_gm_.y(), 0.0)) * expQuat(-delta);
  out.q_wi = (err * st.q_wb * T_bi_.q).normalized();
  return out;
}

}  // namespace mrio::sim

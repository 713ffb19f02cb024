// ekf-rio: the radar and barometer measurements' analytic Jacobians against numeric differences
// of the full measurement functions, the published front end, online extrinsic and temporal
// calibration, and the barometer bounding a vertical drift, on a synthetic handheld-like run (3D
// motion, two lever-armed radars seeing static scatterers, a barometer).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <iostream>
#include <memory>
#include <random>
#include <vector>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"
#include "mrio/estimators/ekf_rio/ekf_rio.h"
#include "mrio/estimators/factory/factory.h"

namespace mrio {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// ---- measurement Jacobians ----------------------------------------------------------------------

struct JacobianCase {
  RioCloneState x;
  Pose3 T_br;
  RioRadarInputs in;
};

JacobianCase randomCase(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  const auto rv = [&](double s) { return Vec3(s * n(rng), s * n(rng), s * n(rng)); };
  JacobianCase c;
  c.x.q_wb = expQuat(rv(1.0));
  c.x.p_w = rv(5.0);
  c.x.v_w = rv(1.5);
  c.x.b_g = rv(0.02);
  c.T_br.q = expQuat(rv(1.5));
  c.T_br.p = rv(0.3);
  c.in.gyro_mean_b = rv(0.8);
  c.in.accel_b = rv(2.0) + c.x.q_wb.conjugate() * Vec3(0.0, 0.0, 9.81);
  c.in.gravity_w = Vec3(0.0, 0.0, -9.81);
  return c;
}

// Central differences of predictRadarVelocity in each error-state direction (boxplus per
// conventions.h: right perturbations of both rotations).
Eigen::Matrix<double, 3, 19> numericJacobian(const JacobianCase& c) {
  Eigen::Matrix<double, 3, 19> J;
  const double h = 1e-6;
  for (int k = 0; k < 19; ++k) {
    Vec3 y[2];
    for (int s = 0; s < 2; ++s) {
      const double e = s == 0 ? h : -h;
      RioCloneState x = c.x;
      Pose3 T = c.T_br;
      double dtd = 0.0;
      Vec3 d = Vec3::Zero();
      if (k < 18) d(k % 3) = e;
      switch (k / 3) {
        case 0:
          x.p_w += d;
          break;
        case 1:
          x.v_w += d;
          break;
        case 2:
          x.q_wb = x.q_wb * expQuat(d);
          break;
        case 3:
          x.b_g += d;
          break;
        case 4:
          T.p += d;
          break;
        case 5:
          T.q = T.q * expQuat(d);
          break;
        default:
          dtd = e;
      }
      y[s] = predictRadarVelocity(x, T, c.in, dtd);
    }
    J.col(k) = (y[0] - y[1]) / (2.0 * h);
  }
  return J;
}

TEST(EkfRioModel, RadarJacobiansMatchNumericDifferences) {
  std::mt19937 rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    for (bool use_omega : {true, false}) {
      JacobianCase c = randomCase(rng);
      c.in.use_omega = use_omega;
      const RioRadarJacobian A = radarVelocityJacobian(c.x, c.T_br, c.in);
      Eigen::Matrix<double, 3, 19> J;
      J << A.d_p, A.d_v, A.d_theta, A.d_bg, A.d_l, A.d_phi, A.d_td;
      const Eigen::Matrix<double, 3, 19> N = numericJacobian(c);
      const char* names[] = {"clone position",  "clone velocity",        "clone attitude",
                             "clone gyro bias", "extrinsic translation", "extrinsic rotation",
                             "time offset"};
      for (int b = 0; b < 7; ++b) {
        const int cols = b < 6 ? 3 : 1;
        EXPECT_LT((J.middleCols(3 * b, cols) - N.middleCols(3 * b, cols)).norm(), 1e-6)
            << names[b] << " (use_omega " << use_omega << ")\nanalytic\n"
            << J.middleCols(3 * b, cols) << "\nnumeric\n"
            << N.middleCols(3 * b, cols);
      }
      // The lever-arm terms vanish without omega; the rest of the model does not depend on it.
      if (!use_omega) {
        EXPECT_EQ(A.d_l.norm(), 0.0);
        EXPECT_EQ(A.d_bg.norm(), 0.0);
      }
    }
  }
}

TEST(EkfRioModel, PredictionIsTheRadarVelocity) {
  // A radar 0.5 m to the left, looking left (its x = body y, its y = body -x), on a body moving
  // forward at 1 m/s and turning left at 1 rad/s: the radar moves forward at 1 - 0.5 m/s, which
  // is -0.5 m/s along its own y.
  RioCloneState x;
  x.v_w = Vec3(1.0, 0.0, 0.0);
  Pose3 T;
  T.p = Vec3(0.0, 0.5, 0.0);
  T.q = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Vec3::UnitZ()));
  RioRadarInputs in;
  in.gyro_mean_b = Vec3(0.0, 0.0, 1.0);
  const Vec3 v_r = predictRadarVelocity(x, T, in);
  EXPECT_NEAR(v_r.x(), 0.0, 1e-12);
  EXPECT_NEAR(v_r.y(), -0.5, 1e-12);  // omega x l = (-0.5, 0, 0) in the body
  EXPECT_NEAR(v_r.z(), 0.0, 1e-12);
}

TEST(EkfRioModel, BaroJacobianMatchesNumericDifferences) {
  std::mt19937 rng(4);
  std::normal_distribution<double> n(0.0, 1.0);
  const double h = 1e-6;
  for (int trial = 0; trial < 20; ++trial) {
    const Vec3 p(5.0 * n(rng), 5.0 * n(rng), 50.0 * n(rng));
    const double b = 300.0 * n(rng);
    const RioBaroJacobian A = baroJacobian(p, b);
    // Error states are additive for position and offset (EkfRio::correct).
    Eigen::RowVector4d N, J;
    for (int k = 0; k < 4; ++k) {
      Vec3 dp = Vec3::Zero();
      double db = 0.0;
      (k < 3 ? dp(k) : db) = h;
      N(k) =
          (predictBaroNegativeHeight(p + dp, b + db) - predictBaroNegativeHeight(p - dp, b - db)) / (2.0 * h);
    }
    J << A.d_p, A.d_b_alt;
    EXPECT_LT((J - N).norm(), 1e-6) << "analytic " << J << "\nnumeric " << N;
  }
  // World z is up: rising lowers the (negative-height) reading one for one.
  EXPECT_DOUBLE_EQ(predictBaroNegativeHeight(Vec3(0.0, 0.0, 2.0), -300.0), -302.0);
}

TEST(EkfRioModel, PressureIsTheNegativeHeightOfTheStandardAtmosphere) {
  // The isothermal barometric formula p = P_0 exp(-g_0 M h / (R T_0)), solved for -h.
  const double k = 8.3144598 * 288.15 / (9.80665 * 0.0289644);  // ~8434 m scale height
  EXPECT_NEAR(baroNegativeHeight(101320.0), 0.0, 1e-12);
  for (double height : {-20.0, 1.0, 115.0, 2500.0})
    EXPECT_NEAR(baroNegativeHeight(101320.0 * std::exp(-height / k)), -height, 1e-9) << height;
  // Near sea level 1 Pa is ~8.3 cm: a pressure 12 Pa lower is ~1 m higher.
  EXPECT_NEAR(baroNegativeHeight(101308.0), -0.999, 0.002);
  EXPECT_FALSE(std::isfinite(baroNegativeHeight(0.0)));
}

// ---- front end --------------------------------------------------------------------------------

RadarScan syntheticScan(const Vec3& v_r, std::mt19937& rng, int n, double noise, double outlier_share = 0.0) {
  std::uniform_real_distribution<double> az(-50.0 * kRadPerDeg, 50.0 * kRadPerDeg),
      el(-40.0 * kRadPerDeg, 40.0 * kRadPerDeg), range(1.0, 15.0), u(0.0, 1.0);
  std::normal_distribution<double> nz(0.0, noise);
  RadarScan s;
  for (int i = 0; i < n; ++i) {
    const double a = az(rng), e = el(rng);
    const Vec3 d(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));
    RadarPoint p;
    p.p_r = range(rng) * d;
    p.doppler = -d.dot(v_r) + nz(rng);
    if (u(rng) < outlier_share) p.doppler += 1.5;  // a walking person
    p.intensity = 20.0;
    s.points.push_back(p);
  }
  return s;
}

TEST(EkfRioFrontend, RansacLeastSquaresWithThePublishedSigmas) {
  std::mt19937 rng(5);
  EkfRioRadarOptions o;
  RioRadarFrontend fe(o);
  const Vec3 v(1.2, -0.3, 0.1);
  const RioRadarVelocity r = fe.estimate(syntheticScan(v, rng, 60, 0.02, 0.2), nullptr);
  ASSERT_EQ(r.status, RioRadarVelocity::Status::kOk);
  EXPECT_LT((r.v_r - v).norm(), 0.05);
  // Each sigma is at least the published offset (its square is added to the variance) and, with
  // 2 cm/s Doppler noise, below the published limit.
  for (int k = 0; k < 3; ++k) {
    EXPECT_GE(r.sigma(k), o.sigma_offset(k));
    EXPECT_LT(r.sigma(k), std::hypot(o.max_sigma(k), o.sigma_offset(k)));
    EXPECT_DOUBLE_EQ(r.cov(k, k), r.sigma(k) * r.sigma(k));
  }
  EXPECT_LT(static_cast<int>(r.inliers_r.size()), 60);  // the person's points are out
}

TEST(EkfRioFrontend, ZeroVelocityAndGates) {
  std::mt19937 rng(6);
  EkfRioRadarOptions o;
  RioRadarFrontend fe(o);
  // Three quarters of the points at zero Doppler: zero velocity with the published sigma.
  RadarScan s = syntheticScan(Vec3::Zero(), rng, 40, 0.0);
  for (int i = 0; i < 8; ++i) s.points[static_cast<std::size_t>(i)].doppler = 0.7;
  RioRadarVelocity r = fe.estimate(s, nullptr);
  EXPECT_EQ(r.status, RioRadarVelocity::Status::kZeroVelocity);
  EXPECT_EQ(r.v_r, Vec3::Zero());
  EXPECT_EQ(r.sigma, o.sigma_zero_velocity);
  // Points behind, too close, too weak, too far off boresight or more than 3 m off the radar's
  // plane (filter_min_z / filter_max_z; 35 deg of elevation passes the angle gate) do not count.
  RadarScan bad;
  for (const Vec3& p : {Vec3(-3.0, 0.0, 0.0), Vec3(0.1, 0.0, 0.0), Vec3(1.0, 3.0, 0.0), Vec3(1.0, 0.0, 3.0),
                        Vec3(5.0, 0.0, 3.5), Vec3(5.0, 0.0, -3.5)}) {
    RadarPoint q;
    q.p_r = p;
    q.intensity = 20.0;
    bad.points.push_back(q);
  }
  RadarPoint weak;
  weak.p_r = Vec3(3.0, 0.0, 0.0);
  weak.intensity = 2.0;
  bad.points.push_back(weak);
  r = fe.estimate(bad, nullptr);
  EXPECT_EQ(r.n_valid, 0);
  EXPECT_EQ(r.status, RioRadarVelocity::Status::kTooFewPoints);
}

// x-RIO's height band is measured in world axes at the radar (reve's C_stab_r = C_n_b C_b_r): a
// radar pitched 45 deg up sees a point 2 m along its boresight 1.41 m above it, outside the +-1 m
// band, though its own z is 0.
TEST(EkfRioFrontend, XRiosHeightBandIsLevelNotTheRadarsZ) {
  EkfRioRadarOptions o = xRioPublishedOptions().radar;
  ASSERT_TRUE(o.filter_z_level);
  RioRadarFrontend fe(o);
  RadarScan s;
  for (const Vec3& p :
       {Vec3(2.0, 0.0, 0.0), Vec3(3.0, 0.5, 0.0), Vec3(2.5, -0.5, 0.0), Vec3(1.5, 0.0, -0.9)}) {
    RadarPoint q;
    q.p_r = p;
    q.intensity = 20.0;
    s.points.push_back(q);
  }
  // Level: all four are within +-1 m of the radar's height.
  EXPECT_EQ(fe.estimate(s, nullptr).n_valid, 4);
  // Pitched 45 deg up (a right rotation about y by -45 deg turns the boresight up).
  const Eigen::Matrix3d R_up = Eigen::AngleAxisd(-45.0 * kRadPerDeg, Vec3::UnitY()).toRotationMatrix();
  ASSERT_NEAR((R_up * Vec3::UnitX()).z(), std::sqrt(0.5), 1e-12);
  // Heights 1.41, 2.12, 1.77 and 0.42 m: only the last is inside the band.
  EXPECT_EQ(fe.estimate(s, nullptr, R_up).n_valid, 1);
  // EKF-RIO's band is the radar's own z and does not care about the attitude.
  RioRadarFrontend ekf_rio(EkfRioRadarOptions{});
  EXPECT_EQ(ekf_rio.estimate(s, nullptr, R_up).n_valid, 4);
}

// x-RIO passes reve's full least-squares covariance (use_diagonal_noise: False) where EKF-RIO's node
// takes its per-axis sigmas: same velocity and variances, correlations only in the full one.
TEST(EkfRioFrontend, XRioKeepsTheFullCovariance) {
  EkfRioRadarOptions full = EkfRioRadarOptions{}, diagonal = EkfRioRadarOptions{};
  full.use_diagonal_noise = false;
  std::mt19937 rng(8);
  // Points over +-50 deg of azimuth and +-40 of elevation: the axes' estimates are correlated.
  RadarScan s = syntheticScan(Vec3(0.9, 0.2, 0.05), rng, 30, 0.05);
  RioRadarFrontend fe_full(full), fe_diag(diagonal);
  const RioRadarVelocity a = fe_full.estimate(s, nullptr), b = fe_diag.estimate(s, nullptr);
  ASSERT_EQ(a.status, RioRadarVelocity::Status::kOk);
  ASSERT_EQ(b.status, RioRadarVelocity::Status::kOk);
  EXPECT_EQ(a.v_r, b.v_r);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(a.cov(k, k), b.cov(k, k), 1e-15);
  EXPECT_EQ(b.cov, Eigen::Matrix3d(b.cov.diagonal().asDiagonal()));
  const Eigen::Matrix3d off = a.cov - Eigen::Matrix3d(a.cov.diagonal().asDiagonal());
  EXPECT_GT(off.cwiseAbs().maxCoeff(), 1e-3 * a.cov.diagonal().maxCoeff());
  EXPECT_LT((a.cov - a.cov.transpose()).norm(), 1e-15);
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(a.cov).eigenvalues().minCoeff(), 0.0);
}

// A source without an intensity field (the decoder fills in 0): the min_db gate would reject every
// point and leave the filter on the IMU alone, so it is skipped; the geometric gates still apply.
TEST(EkfRioFrontend, NoIntensityFieldSkipsOnlyTheIntensityGate) {
  std::mt19937 rng(7);
  EkfRioRadarOptions o;
  RioRadarFrontend fe(o);
  const Vec3 v(0.8, 0.1, 0.0);
  RadarScan s = syntheticScan(v, rng, 40, 0.01);
  const int n_geometric = fe.estimate(s, nullptr).n_valid;  // intensity 20: the geometric gates only
  ASSERT_GT(n_geometric, 10);
  for (RadarPoint& p : s.points) p.intensity = 0.0;
  RadarPoint behind;
  behind.p_r = Vec3(-3.0, 0.0, 0.0);
  s.points.push_back(behind);
  EXPECT_EQ(fe.estimate(s, nullptr).n_valid, 0);  // with the flag at its default: all too weak
  s.has_intensity = false;
  RunStats stats;
  const RioRadarVelocity r = fe.estimate(s, &stats);
  EXPECT_EQ(r.n_valid, n_geometric);  // the point behind the radar is still out
  ASSERT_EQ(r.status, RioRadarVelocity::Status::kOk);
  EXPECT_LT((r.v_r - v).norm(), 0.05);
  EXPECT_EQ(stats.counter("ekf_rio/scans_without_intensity"), 1);
}

// ---- synthetic run ----------------------------------------------------------------------------

// Handheld-like 3D motion: static for t_static, then smooth translation and rotation about every
// axis (extrinsics and the time offset need both to be observable).
struct HandheldMotion {
  double t_static = 3.0;
  double ramp(double t) const {
    const double x = std::clamp((t - t_static) / 2.0, 0.0, 1.0);
    return x * x * x * (10.0 + x * (-15.0 + 6.0 * x));  // C2 smoothstep
  }
  Vec3 position(double t) const {
    const double s = ramp(t), tt = t - t_static;
    return s * Vec3(2.0 * std::sin(0.4 * tt), 1.5 * std::sin(0.31 * tt + 0.3) - 1.5 * std::sin(0.3),
                    0.3 * std::sin(0.7 * tt));
  }
  Mat3 R_wb(double t) const {
    const double s = ramp(t), tt = t - t_static;
    return rotationFromRpy(s * 0.35 * std::sin(1.1 * tt), s * 0.3 * std::sin(0.9 * tt + 1.0),
                           s * 1.2 * std::sin(0.45 * tt));
  }
  Vec3 velocity(double t) const { return (position(t + 1e-5) - position(t - 1e-5)) / 2e-5; }
  Vec3 accel(double t) const { return (position(t + 1e-4) - 2.0 * position(t) + position(t - 1e-4)) / 1e-8; }
  Vec3 omega(double t) const { return logSO3(R_wb(t - 1e-5).transpose() * R_wb(t + 1e-5)) / 2e-5; }
};

struct SyntheticRun {
  Rig rig;                    ///< what the filter is told
  std::vector<Pose3> T_true;  ///< the true extrinsics
  double td_true = 0.0;       ///< radar time stamps are this much early
  double duration = 60.0;
  /// [s] the radars see nothing from outage_from on (their scans come, empty) and the
  /// accelerometer's z offset grows by accel_z_step [m/s^2] then: the IMU alone drifts in height.
  double outage_from = 1e9;
  double accel_z_step = 0.0;
  // Barometer at 50 Hz: the standard-atmosphere pressure at altitude + the rig's height.
  bool pressure = false;
  double pressure_from = 0.0;     ///< [s] first reading
  double altitude = 300.0;        ///< [m] of the odometry origin
  double pressure_noise_m = 0.5;  ///< [m] reading noise, as height
  /// [s] radar 0's first scan from then holds only ghosts: five points whose Doppler reads 5 m/s
  double ghost_at = -1.0;
};

double standardPressure(double height_m) {
  return 101320.0 * std::exp(-height_m * 9.80665 * 0.0289644 / (8.3144598 * 288.15));
}

// Feeds the estimator in time order; returns nothing, the estimator holds the result.
void simulate(const SyntheticRun& run, Estimator& est, std::uint32_t seed) {
  const HandheldMotion m;
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  // World-fixed scatterers around the path.
  std::vector<Vec3> scatterers;
  while (scatterers.size() < 3000) {
    const Vec3 p(12.0 * u(rng), 12.0 * u(rng), 4.0 * u(rng));
    if (p.head<2>().norm() > 3.5) scatterers.push_back(p);
  }
  const double imu_dt = 1.0 / 200.0, radar_dt = 0.1, gyro_noise = 2e-4, accel_noise = 2e-3;
  const Vec3 g_w(0.0, 0.0, -9.81);
  const Vec3 b_a(0.05, -0.03, 0.04), b_g(0.002, -0.001, 0.0015);
  int k_imu = 1;
  std::vector<double> next_scan(run.rig.radars.size());
  for (std::size_t i = 0; i < next_scan.size(); ++i) next_scan[i] = 0.05 + 0.03 * static_cast<double>(i);
  double next_pressure = run.pressure_from + 0.003;
  while (true) {
    const double t_imu = k_imu * imu_dt;
    if (t_imu > run.duration) break;
    while (run.pressure && next_pressure <= t_imu) {
      PressureSample p;
      p.t = fromSeconds(next_pressure);
      p.pressure_pa =
          standardPressure(run.altitude + m.position(next_pressure).z() + run.pressure_noise_m * n(rng));
      est.addPressure(p);
      next_pressure += 0.02;
    }
    // Radar scans stamped before this IMU sample go first.
    for (std::size_t i = 0; i < next_scan.size(); ++i) {
      while (next_scan[i] - run.td_true <= t_imu) {
        const double t_meas = next_scan[i];
        const double t_stamp = t_meas - run.td_true;
        next_scan[i] += radar_dt;
        const Mat3 R = m.R_wb(t_meas);
        const Vec3 p = m.position(t_meas), v_b = R.transpose() * m.velocity(t_meas), w = m.omega(t_meas);
        const Pose3& T = run.T_true[i];
        const Vec3 v_r = T.R().transpose() * (v_b + w.cross(T.p));
        RadarScan scan;
        scan.t = fromSeconds(t_stamp);
        scan.radar_id = static_cast<int>(i);
        if (i == 0 && run.ghost_at >= 0.0 && t_meas >= run.ghost_at && t_meas < run.ghost_at + radar_dt) {
          for (int g = 0; g < 5; ++g) {
            const Vec3 d = Vec3(1.0, 0.3 * u(rng), 0.3 * u(rng)).normalized();
            RadarPoint q;
            q.p_r = (2.0 + 3.0 * std::abs(u(rng))) * d;
            q.doppler = -d.dot(Vec3(5.0, 0.0, 0.0)) + 0.03 * n(rng);
            q.intensity = 15.0;
            scan.points.push_back(q);
          }
          est.addRadarScan(scan);
          continue;
        }
        for (const Vec3& s : scatterers) {
          if (t_meas >= run.outage_from) break;
          const Vec3 p_r = T.R().transpose() * (R.transpose() * (s - p) - T.p);
          const double r = p_r.norm();
          if (r < 1.0 || r > 15.0 || p_r.x() < 0.5 * r) continue;  // ~60 deg cone
          if (scan.points.size() >= 70) break;
          RadarPoint q;
          q.p_r = p_r;
          q.doppler = -p_r.dot(v_r) / r + 0.03 * n(rng);
          q.intensity = 15.0;
          scan.points.push_back(q);
        }
        est.addRadarScan(scan);
      }
    }
    // Each sample is the mean over the interval it ends (as a sampling IMU reports it): the
    // midpoint value.
    ImuSample s;
    s.t = fromSeconds(t_imu);
    const double t_mid = t_imu - 0.5 * imu_dt;
    const Mat3 R = m.R_wb(t_mid);
    s.gyro_i = m.omega(t_mid) + b_g + gyro_noise / std::sqrt(imu_dt) * Vec3(n(rng), n(rng), n(rng));
    s.accel_i = R.transpose() * (m.accel(t_mid) - g_w) + b_a +
                accel_noise / std::sqrt(imu_dt) * Vec3(n(rng), n(rng), n(rng));
    if (t_imu >= run.outage_from) s.accel_i.z() += run.accel_z_step;
    est.addImu(s);
    ++k_imu;
  }
  est.finish();
}

SyntheticRun twoRadarRun() {
  SyntheticRun run;
  for (int i = 0; i < 2; ++i) {
    RadarExtrinsic r;
    r.name = i == 0 ? "front" : "left";
    r.T_br.q = Eigen::Quaterniond(rotationFromRpy(0.0, -0.1, i == 0 ? 0.0 : M_PI / 2));
    r.T_br.p = i == 0 ? Vec3(0.15, 0.02, 0.05) : Vec3(0.0, 0.12, 0.04);
    run.rig.radars.push_back(r);
    run.T_true.push_back(r.T_br);
  }
  return run;
}

EkfRioOptions testOptions() {
  EkfRioOptions o;
  o.radar_frame_ms = 0.0;  // the synthetic radar measures at an instant
  return o;
}

double angleBetween(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return logQuat(a.conjugate() * b).norm();
}

// x-RIO's gate is 100 times looser for radar velocities of at most 0.05 m/s: a zero-velocity
// update after the velocity has drifted under an unmodelled accelerometer step (here 0.16 m/s^2
// for 1.5 s without radar) is rejected by EKF-RIO's 95 % gate and accepted by x-RIO's 99.95 % one.
TEST(EkfRio, XRiosSlowVelocityGateLetsAZeroVelocityUpdateThrough) {
  Rig rig;
  rig.radars.resize(1);
  rig.radars[0].name = "front";
  const auto gatedZupts = [&](double divisor) {
    EkfRioOptions o = testOptions();
    o.outlier_percentil_radar_slow_divisor = divisor;
    o.altimeter_update = false;
    o.init_mode = "fixed";  // the rig never moves: no end of a standstill to initialise at
    o.init_duration_s = 2.0;
    EkfRio est(o, rig);
    std::mt19937 rng(3);
    std::normal_distribution<double> n(0.0, 1.0);
    RadarScan zupt;
    zupt.radar_id = 0;
    for (int i = 0; i < 12; ++i) {
      RadarPoint q;
      q.p_r = Vec3(3.0, 0.4 * (i - 6), 0.1 * (i % 3 - 1));
      q.intensity = 20.0;
      zupt.points.push_back(q);  // Doppler 0: standing
    }
    for (int k = 1; k <= 2400; ++k) {  // 6 s at 400 Hz: 3 s still, then the step, then radar again
      const double t = 0.0025 * k;
      ImuSample imu;
      imu.t = fromSeconds(t);
      imu.accel_i = Vec3(t > 3.0 ? 0.16 : 0.0, 0.0, 9.81) + 0.002 * Vec3(n(rng), n(rng), n(rng));
      imu.gyro_i = 0.0005 * Vec3(n(rng), n(rng), n(rng));
      est.addImu(imu);
      if (k % 40 == 0 && (t < 3.0 || t > 4.5)) {
        zupt.t = fromSeconds(t);
        est.addRadarScan(zupt);
      }
    }
    EXPECT_TRUE(est.initialized());
    EXPECT_GT(est.stats().counter("ekf_rio/radar_updates"), 0);
    return est.stats().counter("ekf_rio/radar_gated");
  };
  EXPECT_GT(gatedZupts(1.0), 0);    // EKF-RIO: the first updates after the gap are gated
  EXPECT_EQ(gatedZupts(100.0), 0);  // x-RIO: none
}

// ---- x-RIO's Manhattan-world yaw aid -------------------------------------------------------------

// Close horizontal detections on walls at gamma + k 90 deg (normal incidence, the strongest echo of
// a real wall), plus clutter at any azimuth, seen by a level radar looking along the body's x axis.
std::vector<ManhattanYawAid::Detection> manhattanScan(double gamma, double yaw_true, std::mt19937& rng,
                                                      int on_axis, int clutter) {
  std::normal_distribution<double> n(0.0, 0.5 * kRadPerDeg);
  std::uniform_real_distribution<double> range(0.8, 2.8), any(-M_PI, M_PI);
  std::uniform_int_distribution<int> axis(0, 3);
  std::vector<ManhattanYawAid::Detection> out;
  for (int i = 0; i < on_axis + clutter; ++i) {
    const double world_azimuth = i < on_axis ? gamma + axis(rng) * M_PI / 2.0 + n(rng) : any(rng);
    const double body_azimuth = world_azimuth - yaw_true;
    const double r = range(rng);
    out.push_back({Vec3(r * std::cos(body_azimuth), r * std::sin(body_azimuth), 0.05 * r), 12.0});
  }
  return out;
}

TEST(ManhattanYaw, FindsTheAxesAngleAndMeasuresTheYawAgainstThem) {
  ManhattanYawOptions o = xRioPublishedOptions().yaw_aiding;
  ASSERT_TRUE(o.enabled);
  ManhattanYawAid aid(o);
  const double gamma = 20.0 * kRadPerDeg, yaw_true = 65.0 * kRadPerDeg;
  std::mt19937 rng(4);
  const std::vector<Mat3> R_br = {Mat3::Identity()};
  const Vec3 v_w(0.5 * std::cos(yaw_true), 0.5 * std::sin(yaw_true), 0.0);
  const Mat3 R_true = Eigen::AngleAxisd(yaw_true, Vec3::UnitZ()).toRotationMatrix();
  int scans = 0;
  while (!aid.initialized() && scans < 1000) {
    const std::optional<double> yaw_m =
        aid.measure(0, manhattanScan(gamma, yaw_true, rng, 2, 2), R_true, v_w, R_br);
    if (!aid.initialized()) {
      EXPECT_FALSE(yaw_m);  // (the scan that finds the angle may measure)
    }
    ++scans;
  }
  ASSERT_TRUE(aid.initialized());
  // Not before n_init scans; later than the first try, as with this heading (mostly along the
  // world y axis) x_rio's azimuth test keeps only detections within 60 deg of the body x axis.
  EXPECT_GT(scans, o.n_init);
  EXPECT_NEAR(aid.manhattanAngle(), gamma, 0.3 * kRadPerDeg);
  // A clone 3 deg off in yaw: the measurement is the true yaw (within the detections' spread). (A
  // clutter detection nearer the clone's axes than the wall's would be taken instead: the filter's
  // gate is what stops those.)
  const Mat3 R_clone = Eigen::AngleAxisd(yaw_true + 3.0 * kRadPerDeg, Vec3::UnitZ()).toRotationMatrix();
  double worst = 0.0;
  int measured = 0;
  for (int k = 0; k < 20; ++k) {
    const std::optional<double> yaw_m =
        aid.measure(0, manhattanScan(gamma, yaw_true, rng, 4, 0), R_clone, v_w, R_br);
    if (!yaw_m) continue;
    ++measured;
    worst = std::max(worst, std::abs(std::remainder(*yaw_m - yaw_true, 2.0 * M_PI)));
  }
  EXPECT_GE(measured, 15);
  EXPECT_LT(worst, 1.5 * kRadPerDeg);
  // Standing, or detections out of range or not horizontal: nothing.
  EXPECT_FALSE(aid.measure(0, manhattanScan(gamma, yaw_true, rng, 2, 2), R_clone, Vec3(0.1, 0.1, 0.0), R_br));
  const std::vector<ManhattanYawAid::Detection> far = {
      {Vec3(4.0, 0.0, 0.0), 12.0}, {Vec3(1.0, 0.0, 1.0), 12.0}, {Vec3(1.0, 0.0, 0.0), 2.0}};
  EXPECT_FALSE(aid.measure(0, far, R_clone, v_w, R_br));
}

// Without walls at right angles (detections at any azimuth) no angle stands out of the histogram
// at first.
TEST(ManhattanYaw, FindsNoAngleInClutter) {
  ManhattanYawAid aid(xRioPublishedOptions().yaw_aiding);
  std::mt19937 rng(5);
  const std::vector<Mat3> R_br = {Mat3::Identity()};
  for (int k = 0; k < 400; ++k)
    (void)aid.measure(0, manhattanScan(0.0, 0.0, rng, 0, 3), Mat3::Identity(), Vec3(0.5, 0, 0), R_br);
  EXPECT_FALSE(aid.initialized());
  EXPECT_EQ(aid.initScans(), 400);
  // But x_rio's peak threshold is absolute (60): with enough detections clutter alone passes it, as
  // in our simulators, whose wall echoes have no preferred bearing (estimators/README.md).
  for (int k = 0; k < 5000 && !aid.initialized(); ++k)
    (void)aid.measure(0, manhattanScan(0.0, 0.0, rng, 0, 3), Mat3::Identity(), Vec3(0.5, 0, 0), R_br);
  EXPECT_TRUE(aid.initialized());
  EXPECT_GT(aid.initScans(), 1000);
}

// Wired into the filter, the aid holds the heading that an unmodelled gyro bias turns: a robot
// drives 60 s along a wall, its left radar seeing the wall at normal incidence, while the gyro's z
// bias steps by 0.1 deg/s after initialisation. Without the aid the yaw drifts with it (6.1 deg);
// with it (a short initialisation for the test) it settles at 1.7 deg: each measurement takes the
// detection nearest the filter's own axes, wall points along the wall among them, so a drift is
// under-reported (x_rio's selection). A wrong sign in the update would let it run away.
TEST(EkfRio, XRiosYawAidHoldsTheHeadingAlongAWall) {
  Rig rig;
  rig.radars.resize(2);
  rig.radars[0].name = "front";
  rig.radars[0].T_br.p = Vec3(0.3, 0.0, 0.0);
  rig.radars[1].name = "left";
  rig.radars[1].T_br.p = Vec3(0.0, 0.2, 0.0);
  rig.radars[1].T_br.q = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2.0, Vec3::UnitZ()));
  const auto finalYawError = [&](bool aid) {
    EkfRioOptions o = xRioPublishedOptions();
    o.yaw_aiding.enabled = aid;
    o.yaw_aiding.n_init = 50;
    o.yaw_aiding.min_n_peak = 10;
    o.init_mode = "fixed";
    o.init_duration_s = 2.0;
    EkfRio est(o, rig);
    std::mt19937 rng(9);
    std::normal_distribution<double> n(0.0, 1.0);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    const double speed = 0.5, t_go = 3.0, ramp = 2.0, t_end = 63.0;
    // x(t): still until t_go, a smooth ramp to `speed` over `ramp` s, then constant.
    const auto vel = [&](double t) {
      if (t < t_go) return 0.0;
      if (t > t_go + ramp) return speed;
      const double a = (t - t_go) / ramp;
      return speed * a * a * (3.0 - 2.0 * a);
    };
    const auto acc = [&](double t) {
      if (t < t_go || t > t_go + ramp) return 0.0;
      const double a = (t - t_go) / ramp;
      return speed * 6.0 * a * (1.0 - a) / ramp;
    };
    double x = 0.0;
    const double dt = 0.0025;
    for (int k = 1; k * dt <= t_end; ++k) {
      const double t = k * dt;
      x += vel(t) * dt;
      ImuSample imu;
      imu.t = fromSeconds(t);
      imu.accel_i = Vec3(acc(t), 0.0, 9.81) + 0.003 * Vec3(n(rng), n(rng), n(rng));
      imu.gyro_i = Vec3(0.0, 0.0, t > 2.5 ? 0.1 * kRadPerDeg : 0.0) + 0.0005 * Vec3(n(rng), n(rng), n(rng));
      est.addImu(imu);
      if (k % 40 != 0) continue;
      const Vec3 v_b(vel(t), 0.0, 0.0);
      for (int id = 0; id < 2; ++id) {
        const Pose3& T = rig.radars[static_cast<std::size_t>(id)].T_br;
        const Vec3 v_r = T.R().transpose() * v_b;  // no rotation: no lever-arm term
        RadarScan scan;
        scan.t = imu.t;
        scan.radar_id = id;
        for (int i = 0; i < 12; ++i) {
          Vec3 p_w;  // world points: a wall at y = 1.5 m, or scatterers ahead
          if (id == 1) {
            p_w = Vec3(x + (i < 4 ? 0.02 * n(rng) : 4.0 * (u(rng) - 0.5)), 1.5, 0.1 * n(rng));
          } else {
            p_w = Vec3(x + 3.0 + 6.0 * u(rng), 3.0 * (u(rng) - 0.5), 0.5 * (u(rng) - 0.5));
          }
          const Vec3 p_r = T.R().transpose() * (p_w - Vec3(x, 0.0, 0.0) - T.p);
          if (p_r.x() < 0.3 || std::abs(std::atan2(p_r.y(), p_r.x())) > 55.0 * kRadPerDeg) continue;
          RadarPoint q;
          q.p_r = p_r;
          q.doppler = -p_r.normalized().dot(v_r) + 0.01 * n(rng);
          q.intensity = 12.0;
          scan.points.push_back(q);
        }
        est.addRadarScan(scan);
      }
    }
    est.finish();
    EXPECT_TRUE(est.initialized());
    if (aid) {
      EXPECT_GT(est.stats().counter("ekf_rio/yaw_updates"), 50);
    }
    return std::abs(yawOf(est.currentState().q_wb.toRotationMatrix()));
  };
  const double without = finalYawError(false), with = finalYawError(true);
  EXPECT_GT(without, 4.0 * kRadPerDeg);
  EXPECT_LT(with, 2.5 * kRadPerDeg);
  EXPECT_LT(with, 0.35 * without);
}

TEST(EkfRio, TracksASyntheticHandheldRun) {
  SyntheticRun run = twoRadarRun();
  auto est = createEstimator(
      "ekf-rio",
      [] {
        EstimatorSettings s;
        s.ekf_rio = testOptions();
        return s;
      }(),
      run.rig);
  simulate(run, *est, 11);
  const std::vector<EstimatorOutput> out = est->takeOutputs();
  ASSERT_GT(out.size(), 1000u);  // one state per radar update, two radars at 10 Hz
  const HandheldMotion m;
  double max_err = 0.0;
  for (const EstimatorOutput& o : out) {
    const double t = toSeconds(o.state.t);
    max_err = std::max(max_err, (o.state.p_wb - (m.position(t) - m.position(0.0))).norm());
  }
  EXPECT_LT(max_err, 0.5);
  const NavState& last = out.back().state;
  EXPECT_LT((last.gyro_bias - Vec3(0.002, -0.001, 0.0015)).norm(), 3e-4);
  ASSERT_FALSE(est->notes().empty());
  EXPECT_THAT(est->notes(), ::testing::Contains(::testing::HasSubstr("published defaults: EKF-RIO's")));
  EXPECT_THAT(est->notes(), ::testing::Contains(::testing::HasSubstr("initialised at t=")));
  EXPECT_THAT(est->notes(), ::testing::Contains(::testing::HasSubstr("on the standstill detected")));
  // altimeter_update is on by default: a run without a barometer says so.
  EXPECT_THAT(est->notes(), ::testing::Contains(::testing::HasSubstr("no pressure readings")));
}

TEST(EkfRio, RecoversPerturbedExtrinsicsOfEachRadar) {
  SyntheticRun run = twoRadarRun();
  // The filter is told extrinsics 2 cm and 0.5 deg off (two of the published sigmas, 1 cm and
  // 0.25 deg).
  const Vec3 dl[2] = {Vec3(0.02, -0.015, 0.01), Vec3(-0.015, 0.02, -0.01)};
  const Vec3 dphi[2] = {Vec3(0.5, -0.4, 0.5) * kRadPerDeg, Vec3(-0.4, 0.5, -0.5) * kRadPerDeg};
  for (int i = 0; i < 2; ++i) {
    Pose3& T = run.rig.radars[static_cast<std::size_t>(i)].T_br;
    T.p += dl[i];
    T.q = T.q * expQuat(dphi[i]);
  }
  run.duration = 120.0;
  EkfRio est(testOptions(), run.rig);
  simulate(run, est, 12);
  for (int i = 0; i < 2; ++i) {
    const Pose3 T = est.radarExtrinsic(i);
    const Pose3& Tt = run.T_true[static_cast<std::size_t>(i)];
    const double rot0 = dphi[i].norm(), rot1 = angleBetween(T.q, Tt.q);
    const double tr0 = dl[i].norm(), tr1 = (T.p - Tt.p).norm();
    std::cout << "radar " << i << ": rotation error " << rot0 / kRadPerDeg << " -> " << rot1 / kRadPerDeg
              << " deg, translation error " << tr0 << " -> " << tr1 << " m (residual rotation "
              << (logQuat(T.q.conjugate() * Tt.q) / kRadPerDeg).transpose() << " deg, sigma "
              << (est.covariance().diagonal().segment<3>(est.radarIndex(i) + 3).cwiseSqrt() / kRadPerDeg)
                     .transpose()
              << " deg)\n";
    // With the published radar noise (sigma offsets of 2.5-5 cm/s per axis) two minutes of
    // handheld motion take the rotation sigma from the published 0.25 deg to ~0.19 deg: the
    // rotation error shrinks by at least a quarter (it halves, measured), the translation error
    // at least halves, and both stay within three of the filter's own sigmas, per axis.
    EXPECT_LT(rot1, 0.75 * rot0) << "radar " << i;
    EXPECT_LT(tr1, 0.5 * tr0) << "radar " << i;
    const Vec3 residual = logQuat(T.q.conjugate() * Tt.q);
    const Vec3 sigma = est.covariance().diagonal().segment<3>(est.radarIndex(i) + 3).cwiseSqrt();
    for (int k = 0; k < 3; ++k)
      EXPECT_LT(std::abs(residual(k)), 3.0 * sigma(k)) << "radar " << i << " axis " << k;
  }
  // The run summary reports each radar's calibrated extrinsic against the configured one.
  int calibration_notes = 0;
  for (const std::string& n : est.notes())
    calibration_notes += n.find("after online calibration") != std::string::npos;
  EXPECT_EQ(calibration_notes, 2);
}

TEST(EkfRio, TimeOffsetConvergesToTheTrueOffset) {
  for (double td : {0.025, -0.015}) {
    SyntheticRun run = twoRadarRun();
    run.td_true = td;
    EkfRioOptions o = testOptions();
    o.estimate_time_offset = true;  // the EKF-RIO-TC extension
    EkfRio est(o, run.rig);
    simulate(run, est, 13);
    for (int i = 0; i < 2; ++i) {
      std::cout << "true time offset " << td * 1e3 << " ms, radar " << i << " estimate "
                << est.radarTimeOffset(i) * 1e3 << " ms\n";
      EXPECT_NEAR(est.radarTimeOffset(i), td, 0.003) << "radar " << i;
    }
  }
}

TEST(EkfRio, TimeOffsetIsFrozenWhileStatic) {
  SyntheticRun run = twoRadarRun();
  run.duration = 2.9;  // the standstill only (the motion starts at 3 s)
  EkfRioOptions o = testOptions();
  o.estimate_time_offset = true;
  o.standstill.init_static_s = 0.5;
  o.init_duration_s = 1.0;
  EkfRio est(o, run.rig);
  simulate(run, est, 14);
  ASSERT_TRUE(est.initialized());
  for (int i = 0; i < 2; ++i) {
    const int k = est.radarIndex(i) + 6;
    EXPECT_DOUBLE_EQ(est.covariance()(k, k), o.sigma_t_d * o.sigma_t_d);
    EXPECT_EQ(est.radarTimeOffset(i), o.t_d_0);
  }
  EXPECT_GT(est.stats().counter("ekf_rio/time_offset_frozen"), 10);
}

TEST(EkfRio, FixedInitialPeriodAsPublished) {
  SyntheticRun run = twoRadarRun();
  run.duration = 12.0;
  EkfRioOptions o = testOptions();
  o.init_mode = "fixed";
  o.init_duration_s = 2.0;
  EkfRio est(o, run.rig);
  simulate(run, est, 15);
  ASSERT_TRUE(est.initialized());
  ASSERT_FALSE(est.notes().empty());
  EXPECT_THAT(est.notes(),
              ::testing::Contains(::testing::HasSubstr("after the fixed initial static period")));
  EXPECT_NEAR(toSeconds(est.stats().counter("init/time_ns")), 2.0, 0.02);
}

// One scan of ghosts at rest (5 m/s from five coherent points, as multipath behind static clutter
// removal produces) must not end the initial standstill: that radar's next solve, static again,
// does not confirm it. Taken as motion, it ended the standstill 1.4 s early here (initialised at
// ~1.5 s); on a simulated Pixhawk loop the filter then integrated the IMU for 4.4 s with no radar
// to hold it and left the innovation gate for good (66 m).
TEST(EkfRio, AGhostScanAtRestDoesNotEndTheInitialStandstill) {
  SyntheticRun run = twoRadarRun();
  run.duration = 8.0;
  run.ghost_at = 1.9;
  EkfRio est(testOptions(), run.rig);
  simulate(run, est, 17);
  ASSERT_TRUE(est.initialized());
  const double t_init = toSeconds(est.stats().counter("init/time_ns"));
  std::cout << "initialised at " << t_init << " s (the rig moves from 3.0 s); "
            << est.stats().counter("standstill/unconfirmed_moving_verdicts")
            << " unconfirmed moving verdicts\n";
  EXPECT_GT(t_init, 2.6);
  EXPECT_LT(t_init, 4.0);
  EXPECT_GE(est.stats().counter("standstill/unconfirmed_moving_verdicts"), 1);
}

// A radar outage (20 s of empty scans) with an accelerometer z offset the filter has not seen
// (0.05 m/s^2): the IMU alone drifts ~10 m in height, and the filter knows it (its sigma grows).
// With the barometer at the published sigma of 5 m the height error and the filter's own sigma
// stay below 1 m. A dropped update fails the first expectation, a sign-flipped one the second.
TEST(EkfRio, BarometerBoundsTheHeightDriftOfARadarOutage) {
  SyntheticRun run = twoRadarRun();
  run.duration = 30.0;
  run.outage_from = 10.0;
  run.accel_z_step = 0.05;
  run.pressure = true;
  const HandheldMotion m;
  double end_error[2] = {0.0, 0.0}, end_sigma[2] = {0.0, 0.0};
  for (bool baro : {false, true}) {
    EkfRioOptions o = testOptions();
    o.altimeter_update = baro;
    EkfRio est(o, run.rig);
    simulate(run, est, 16);
    ASSERT_TRUE(est.initialized());
    const NavState s = est.currentState();
    end_error[baro] = s.p_wb.z() - m.position(toSeconds(s.t)).z();
    end_sigma[baro] = std::sqrt(est.covariance()(EkfRio::kP + 2, EkfRio::kP + 2));
    std::cout << (baro ? "with" : "without") << " the barometer: height error at the end " << end_error[baro]
              << " m (filter sigma " << end_sigma[baro] << " m), offset b_alt " << est.baroOffset() << " m, "
              << est.stats().counter("ekf_rio/baro_updates") << " barometer updates\n";
    if (baro) {
      EXPECT_GT(est.stats().counter("ekf_rio/baro_updates"), 1300);
      // The offset starts at the mean reading of the standstill: the origin's negative height.
      EXPECT_GT(est.stats().counter("baro/reference_samples"), 100);
      EXPECT_THAT(est.notes(), ::testing::Contains(::testing::HasSubstr("barometer: offset")));
      EXPECT_NEAR(est.baroOffset(), -run.altitude, 0.5);
    } else {
      EXPECT_EQ(est.stats().counter("ekf_rio/baro_updates"), 0);
      EXPECT_GT(est.stats().counter("baro/samples"), 1400);  // counted, not used
      EXPECT_EQ(est.baroOffset(), 0.0);
    }
  }
  EXPECT_GT(std::abs(end_error[0]), 5.0);
  EXPECT_GT(end_sigma[0], 2.0);
  EXPECT_LT(std::abs(end_error[1]), 1.0);
  EXPECT_LT(end_sigma[1], 1.0);
}

TEST(EkfRio, FirstBarometerReadingIsTheReferenceWithoutInitialOnes) {
  SyntheticRun run = twoRadarRun();
  run.duration = 8.0;
  run.pressure = true;
  run.pressure_from = 5.0;  // after the standstill
  EkfRio est(testOptions(), run.rig);
  simulate(run, est, 17);
  ASSERT_TRUE(est.initialized());
  EXPECT_EQ(est.stats().counter("baro/reference_samples"), 0);
  EXPECT_THAT(est.notes(), ::testing::Contains(::testing::HasSubstr("first reading")));
  // 150 readings, the first one the reference, the rest updates; the offset stays near the truth.
  EXPECT_EQ(est.stats().counter("ekf_rio/baro_updates"), est.stats().counter("baro/samples") - 1);
  EXPECT_NEAR(est.baroOffset(), -run.altitude, 1.5);
}

TEST(EkfRio, RejectsInvalidOptionsAndRadarIds) {
  Rig rig = twoRadarRun().rig;
  EkfRioOptions o;
  o.init_mode = "sometime";
  EXPECT_THROW(EkfRio(o, rig), std::invalid_argument);
  o = EkfRioOptions();
  o.radar.outlier_prob = 1.5;
  EXPECT_THROW(EkfRio(o, rig), std::invalid_argument);
  o = EkfRioOptions();
  o.sigma_altimeter = 0.0;
  EXPECT_THROW(EkfRio(o, rig), std::invalid_argument);
  o = EkfRioOptions();
  o.noise_psd_b_alt = -1.0;
  EXPECT_THROW(EkfRio(o, rig), std::invalid_argument);
  o = EkfRioOptions();
  o.clone_timing = "nearest";
  EXPECT_THROW(EkfRio(o, rig), std::invalid_argument);
  EXPECT_THROW(EkfRio(EkfRioOptions(), Rig()), std::invalid_argument);
  EkfRio est(EkfRioOptions(), rig);
  RadarScan s;
  s.radar_id = 2;
  EXPECT_THROW(est.addRadarScan(s), std::invalid_argument);
  EXPECT_EQ(est.name(), "ekf-rio");
}

}  // namespace
}  // namespace mrio

// Radar ego-velocity: the joint multi-radar solve with lever arms, the sensing-radius filter, outlier
// rejection, degenerate geometry, zero-velocity detection, covariance consistency and the
// errors-in-variables bias of least squares against total least squares.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdint>
#include <iostream>
#include <limits>
#include <ostream>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"
#include "mrio/estimators/common/doppler_bins.h"
#include "mrio/estimators/ego_velocity/ego_velocity.h"

namespace mrio {

// gtest prints parameters with this (found by ADL, so in namespace mrio; internal linkage).
[[maybe_unused]] static void PrintTo(EgoVelocityMethod m, std::ostream* os) { *os << toString(m); }

namespace {

using Status = EgoVelocityResult::Status;

RadarExtrinsic radar(const std::string& name, double roll, double pitch, double yaw,
                     const Eigen::Vector3d& p) {
  RadarExtrinsic r;
  r.name = name;
  r.T_br.q = Eigen::Quaterniond(rotationFromRpy(roll, pitch, yaw));
  r.T_br.p = p;
  return r;
}

// Four radars facing front / left / rear / right, the right one tilted 45 deg up, all mounted ahead
// of the body origin (as on a robot whose body frame sits on the rear axle), so that the lever-arm
// velocity omega x p_br does not average out over the rig.
Rig fourRadarRig() {
  Rig rig;
  rig.radars.push_back(radar("front", 0.0, 0.0, 0.0, {0.30, 0.00, 0.15}));
  rig.radars.push_back(radar("left", 0.0, 0.0, 90.0 * kRadPerDeg, {0.20, 0.22, 0.12}));
  rig.radars.push_back(radar("rear", 0.0, 0.0, 180.0 * kRadPerDeg, {0.10, 0.00, 0.25}));
  // Positive pitch is nose down (REP-103), so -45 deg looks up.
  rig.radars.push_back(radar("right_up", 0.0, -45.0 * kRadPerDeg, -90.0 * kRadPerDeg, {0.20, -0.20, 0.20}));
  return rig;
}

// Radar-frame velocity of a radar on the rig: R_br^T (v_b + omega_b x p_br).
Eigen::Vector3d radarVelocity(const RadarExtrinsic& r, const Eigen::Vector3d& v_b,
                              const Eigen::Vector3d& omega_b) {
  return r.T_br.R().transpose() * (v_b + omega_b.cross(r.T_br.p));
}

Eigen::Vector3d direction(double azimuth, double elevation) {
  return {std::cos(elevation) * std::cos(azimuth), std::cos(elevation) * std::sin(azimuth),
          std::sin(elevation)};
}

struct SceneOptions {
  int points_per_radar = 30;
  double doppler_sigma = 0.0;  ///< [m/s] Gaussian Doppler noise
  double azimuth_sigma = 0.0;  ///< [rad] noise of the reported direction (the Doppler stays exact)
  double elevation_sigma = 0.0;
  double max_azimuth = 60.0 * kRadPerDeg;  ///< field of view of a TI IWR6843-class radar
  double max_elevation = 20.0 * kRadPerDeg;
};

// Static scatterers in each radar's field of view, with the Doppler a static target gives:
// v_d = -d_r . v_r (conventions.h).
std::vector<RadarScan> staticScans(const Rig& rig, const Eigen::Vector3d& v_b, const Eigen::Vector3d& omega_b,
                                   const SceneOptions& o, std::mt19937& rng) {
  std::uniform_real_distribution<double> az(-o.max_azimuth, o.max_azimuth),
      el(-o.max_elevation, o.max_elevation);
  std::uniform_real_distribution<double> range(1.0, 9.0);
  std::normal_distribution<double> unit(0.0, 1.0);
  std::vector<RadarScan> scans;
  for (std::size_t k = 0; k < rig.radars.size(); ++k) {
    RadarScan scan;
    scan.radar_id = static_cast<int>(k);
    const Eigen::Vector3d v_r = radarVelocity(rig.radars[k], v_b, omega_b);
    for (int i = 0; i < o.points_per_radar; ++i) {
      const double a = az(rng), e = el(rng), r = range(rng);
      const Eigen::Vector3d d_true = direction(a, e);
      const Eigen::Vector3d d_meas =
          direction(a + o.azimuth_sigma * unit(rng), e + o.elevation_sigma * unit(rng));
      RadarPoint p;
      p.p_r = r * d_meas;
      p.doppler = -d_true.dot(v_r) + o.doppler_sigma * unit(rng);
      p.intensity = 10.0;
      scan.points.push_back(p);
    }
    scans.push_back(scan);
  }
  return scans;
}

std::vector<const RadarScan*> slotOf(const std::vector<RadarScan>& scans) {
  std::vector<const RadarScan*> slot;
  for (const RadarScan& s : scans) slot.push_back(&s);
  return slot;
}

EgoVelocityOptions optionsFor(EgoVelocityMethod method) {
  EgoVelocityOptions o;
  o.method = method;
  return o;
}

std::string name(EgoVelocityMethod m) { return toString(m); }

// Non-trivial body motion: all three velocity components and a yaw rate of 0.6 rad/s (a robot
// turning on the spot while driving), plus some roll/pitch rate.
const Eigen::Vector3d kVb(1.2, -0.3, 0.15);
const Eigen::Vector3d kOmega(0.1, -0.15, 0.6);

class EgoVelocityMethods : public ::testing::TestWithParam<EgoVelocityMethod> {};

// Noise-free data determine v_b exactly; 1e-9 m/s leaves room for round-off only (the normal equations
// of ~120 unit-norm rows have a condition number of a few, so errors are ~1e-14).
TEST_P(EgoVelocityMethods, ExactRecoveryNoiseFreeAcrossRotatedLeverArmedRadars) {
  const Rig rig = fourRadarRig();
  std::mt19937 rng(1);
  const std::vector<RadarScan> scans = staticScans(rig, kVb, kOmega, {}, rng);
  EgoVelocitySolver solver(optionsFor(GetParam()), rig);
  RunStats stats;
  const EgoVelocityResult res = solver.solve(slotOf(scans), kOmega, &stats);
  ASSERT_EQ(res.status, Status::kOk) << toString(res.status);
  EXPECT_LT((res.v_b - kVb).norm(), 1e-9) << res.v_b.transpose();
  EXPECT_EQ(res.n_points, 120);
  EXPECT_EQ(res.n_inliers, 120);
  EXPECT_EQ(stats.counter("reject/doppler_outlier"), 0);
  EXPECT_LT(res.residual_rms, 1e-9);
  ASSERT_EQ(res.inliers_b.size(), 120u);
  // Inliers are reported in the body frame: T_br * p_r of the first point of the first radar.
  const Eigen::Vector3d p0_b = rig.radars[0].T_br * scans[0].points[0].p_r;
  EXPECT_LT((res.inliers_b[0].cast<double>() - p0_b).norm(), 1e-5);
  const Eigen::Vector3d pl_b = rig.radars[3].T_br * scans[3].points.back().p_r;
  EXPECT_LT((res.inliers_b.back().cast<double>() - pl_b).norm(), 1e-5);
}

// The same data solved without the lever-arm term (omega = 0) or with omega of the wrong sign must
// be visibly wrong: the radars sit on average 0.2 m ahead of the body origin, so omega_z = 0.6 rad/s
// alone gives them ~0.12 m/s of lateral velocity the body does not have. 0.06 m/s (half of that) is
// far above the 1e-9 of the correct solve, so a dropped or sign-flipped lever arm cannot pass the
// exact-recovery test above.
TEST_P(EgoVelocityMethods, DroppingTheLeverArmIsVisiblyWrong) {
  const Rig rig = fourRadarRig();
  std::mt19937 rng(2);
  const std::vector<RadarScan> scans = staticScans(rig, kVb, kOmega, {}, rng);
  // The residual test may flag these solves; here the error itself is measured.
  EgoVelocityOptions o = optionsFor(GetParam());
  o.residual_test_z = 0.0;
  EgoVelocitySolver solver(o, rig);
  const EgoVelocityResult no_lever = solver.solve(slotOf(scans), Eigen::Vector3d::Zero(), nullptr);
  const EgoVelocityResult flipped = solver.solve(slotOf(scans), -kOmega, nullptr);
  ASSERT_TRUE(no_lever.ok());
  ASSERT_TRUE(flipped.ok());
  const double err0 = (no_lever.v_b - kVb).norm(), err_flip = (flipped.v_b - kVb).norm();
  std::cout << "[ " << name(GetParam()) << " ] velocity error without lever arm " << err0
            << " m/s, with omega sign flipped " << err_flip << " m/s\n";
  EXPECT_GT(err0, 0.06);
  EXPECT_GT(err_flip, 0.12);
}

INSTANTIATE_TEST_SUITE_P(AllMethods, EgoVelocityMethods,
                         ::testing::Values(EgoVelocityMethod::kLeastSquares,
                                           EgoVelocityMethod::kTotalLeastSquares, EgoVelocityMethod::kRansac),
                         [](const ::testing::TestParamInfo<EgoVelocityMethod>& info) {
                           return name(info.param);
                         });

// Moving people: 20 % of the points move with their own velocity (walking at 1.3-1.6 m/s towards or
// away from the radar). Their Doppler errors are ~1 m/s against 0.03 m/s of noise on the static
// points, so they must all be rejected. With ~100 inliers of 0.03 m/s noise the velocity error is
// ~0.03/sqrt(100/3) ~ 0.005 m/s per axis; 0.03 m/s is > 5 sigma of that and well below the ~0.2 m/s
// that keeping the outliers costs (checked below with rejection switched off).
class EgoVelocityOutliers : public ::testing::TestWithParam<EgoVelocityMethod> {};

TEST_P(EgoVelocityOutliers, MovingPeopleAreRejected) {
  const Rig rig = fourRadarRig();
  std::mt19937 rng(3);
  SceneOptions so;
  so.points_per_radar = 24;
  so.doppler_sigma = 0.03;
  std::vector<RadarScan> scans = staticScans(rig, kVb, kOmega, so, rng);
  // Replace 6 of each radar's 30 points (20 %) by a walking person in its view.
  std::uniform_real_distribution<double> speed(1.3, 1.6), jitter(-0.3, 0.3);
  int n_outliers = 0;
  for (std::size_t k = 0; k < scans.size(); ++k) {
    const RadarExtrinsic& r = rig.radars[k];
    const Eigen::Vector3d center_r = 3.0 * direction(20.0 * kRadPerDeg * (k % 2 ? 1.0 : -1.0), 0.0);
    // Walking along the line of sight (k even: towards the radar, k odd: away).
    const Eigen::Vector3d walk_r = (k % 2 ? 1.0 : -1.0) * speed(rng) * center_r.normalized();
    const Eigen::Vector3d v_r = radarVelocity(r, kVb, kOmega);
    for (int i = 0; i < 6; ++i) {
      RadarPoint p;
      p.p_r = center_r + Eigen::Vector3d(jitter(rng), jitter(rng), jitter(rng));
      const Eigen::Vector3d d = p.p_r.normalized();
      p.doppler = d.dot(walk_r - v_r);  // relative radial velocity, positive = moving away
      scans[k].points.push_back(p);
      ++n_outliers;
    }
  }
  EgoVelocitySolver solver(optionsFor(GetParam()), rig);
  RunStats stats;
  const EgoVelocityResult res = solver.solve(slotOf(scans), kOmega, &stats);
  ASSERT_EQ(res.status, Status::kOk) << toString(res.status);
  const double err = (res.v_b - kVb).norm();
  std::cout << "[ " << name(GetParam()) << " ] with 20 % movers: error " << err << " m/s, rejected "
            << stats.counter("reject/doppler_outlier") << " of " << n_outliers << " movers\n";
  EXPECT_LT(err, 0.03) << res.v_b.transpose();
  EXPECT_GE(stats.counter("reject/doppler_outlier"), n_outliers);
  // ... and not many static points with them: at most 3 % of 96 static points lie beyond the gate.
  EXPECT_LE(stats.counter("reject/doppler_outlier"), n_outliers + 3);
  EXPECT_EQ(res.n_inliers + stats.counter("reject/doppler_outlier"), res.n_points);

  // Without any rejection the movers pull the solution far off: the test above can fail.
  if (GetParam() == EgoVelocityMethod::kLeastSquares) {
    EgoVelocityOptions o = optionsFor(GetParam());
    o.outlier_iterations = 0;
    o.residual_test_z = 0.0;  // it would refuse this solve; the point here is how far off it is
    EgoVelocitySolver plain(o, rig);
    const EgoVelocityResult bad = plain.solve(slotOf(scans), kOmega, nullptr);
    ASSERT_TRUE(bad.ok());
    std::cout << "[ least_squares ] without outlier rejection: error " << (bad.v_b - kVb).norm() << " m/s\n";
    EXPECT_GT((bad.v_b - kVb).norm(), 0.1);
  }
}

INSTANTIATE_TEST_SUITE_P(RobustMethods, EgoVelocityOutliers,
                         ::testing::Values(EgoVelocityMethod::kLeastSquares,
                                           EgoVelocityMethod::kTotalLeastSquares, EgoVelocityMethod::kRansac,
                                           EgoVelocityMethod::kErrorsInVariables),
                         [](const ::testing::TestParamInfo<EgoVelocityMethod>& info) {
                           return name(info.param);
                         });

// Ghosts: multipath inside the inner radius and clutter beyond the outer radius, with absurd Doppler;
// each reason counted exactly, and the remaining clean points still give the exact velocity.
TEST(EgoVelocity, GhostPointsRejectedWithPerReasonCounts) {
  Rig rig = fourRadarRig();
  for (RadarExtrinsic& r : rig.radars) {
    r.filter.inner_radius = 0.5;
    r.filter.outer_radius = 10.0;
    r.filter.max_abs_doppler = 5.0;
    r.filter.min_intensity = 3.0;
    r.filter.z_min = -2.0;
    r.filter.z_max = 8.0;
  }
  std::mt19937 rng(4);
  SceneOptions so;
  so.max_elevation = 10.0 * kRadPerDeg;  // body z of the clean points stays inside [-1.6, 7.6] m
  std::vector<RadarScan> scans = staticScans(rig, kVb, kOmega, so, rng);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto ghost = [](const Eigen::Vector3d& p, double doppler, double intensity = 10.0) {
    RadarPoint g;
    g.p_r = p;
    g.doppler = doppler;
    g.intensity = intensity;
    return g;
  };
  // Radar 0: 3 inner, 2 outer; radar 1: 1 inner, 4 outer; radar 2: 2 NaN, 1 Doppler beyond range;
  // radar 3 (looking 45 deg up): 2 below the intensity threshold, 2 above z_max (body z 8.7 and 9.4 m).
  for (int i = 0; i < 3; ++i) scans[0].points.push_back(ghost({0.1 + 0.1 * i, 0.05, 0.0}, 3.0));
  for (int i = 0; i < 2; ++i) scans[0].points.push_back(ghost({12.0 + i, 1.0, 0.0}, -4.0));
  scans[1].points.push_back(ghost({0.3, 0.2, 0.1}, 2.5));
  for (int i = 0; i < 4; ++i) scans[1].points.push_back(ghost({8.0, 7.0 + i, 0.0}, 1.0));
  scans[2].points.push_back(ghost({nan, 1.0, 0.0}, 0.5));
  scans[2].points.push_back(ghost({2.0, 1.0, 0.0}, nan));
  scans[2].points.push_back(ghost({3.0, 0.0, 0.0}, 7.5));
  for (int i = 0; i < 2; ++i) scans[3].points.push_back(ghost({4.0, 0.5 * i, 0.0}, 2.0, 1.0));
  for (int i = 0; i < 2; ++i) scans[3].points.push_back(ghost({6.0, 0.0, 6.0 + i}, 0.0));

  EgoVelocitySolver solver(optionsFor(EgoVelocityMethod::kLeastSquares), rig);
  RunStats stats;
  const EgoVelocityResult res = solver.solve(slotOf(scans), kOmega, &stats);
  ASSERT_EQ(res.status, Status::kOk);
  EXPECT_LT((res.v_b - kVb).norm(), 1e-9);
  EXPECT_EQ(res.n_points, 120);
  EXPECT_EQ(stats.counter("reject/inner_radius"), 4);
  EXPECT_EQ(stats.counter("reject/outer_radius"), 6);
  EXPECT_EQ(stats.counter("reject/non_finite"), 2);
  EXPECT_EQ(stats.counter("reject/doppler_range"), 1);
  EXPECT_EQ(stats.counter("reject/intensity"), 2);
  EXPECT_EQ(stats.counter("reject/z_band"), 2);
  EXPECT_EQ(stats.counter("reject/doppler_outlier"), 0);

  // filterPoints alone, one radar: keeps exactly the clean points, in order.
  RunStats s0;
  const std::vector<RadarPoint> kept = filterPoints(rig.radars[0], scans[0].points, &s0);
  ASSERT_EQ(kept.size(), 30u);
  EXPECT_EQ(kept.front().p_r, scans[0].points.front().p_r);
  EXPECT_EQ(s0.counter("reject/inner_radius"), 3);
  EXPECT_EQ(s0.counter("reject/outer_radius"), 2);
  EXPECT_EQ(filterPoints(rig.radars[0], scans[0].points, nullptr).size(), 30u);  // stats optional
}

// A radar far from the body origin with z band in the *body* frame: a point at 1 m height in the
// radar frame of a radar mounted 1 m up is 2 m up in the body.
TEST(EgoVelocity, ZBandIsInTheBodyFrame) {
  RadarExtrinsic r = radar("up", 0.0, 0.0, 0.0, {0.0, 0.0, 1.0});
  r.filter.z_min = -0.5;
  r.filter.z_max = 1.5;
  RadarPoint a, b;
  a.p_r = {3.0, 0.0, 0.4};  // body z 1.4: kept
  b.p_r = {3.0, 0.0, 0.6};  // body z 1.6: rejected
  RunStats stats;
  const std::vector<RadarPoint> kept = filterPoints(r, {a, b}, &stats);
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_EQ(kept[0].p_r, a.p_r);
  EXPECT_EQ(stats.counter("reject/z_band"), 1);
}

// A cloud without an intensity field reads intensity 0: a min_intensity threshold would reject every
// point, so it applies only where the source had the field.
TEST(EgoVelocity, IntensityThresholdOnlyWhereTheSourceHadIntensity) {
  RadarExtrinsic r = radar("front", 0.0, 0.0, 0.0, {0.3, 0.0, 0.1});
  r.filter.min_intensity = 3.0;
  RadarPoint a;
  a.p_r = {3.0, 0.0, 0.2};
  a.intensity = 0.0;
  RunStats stats;
  EXPECT_TRUE(filterPoints(r, {a}, &stats).empty());
  EXPECT_EQ(stats.counter("reject/intensity"), 1);
  EXPECT_EQ(filterPoints(r, {a}, &stats, /*has_intensity=*/false).size(), 1u);
  EXPECT_EQ(stats.counter("reject/intensity"), 1);
}

// Degenerate geometry: every point on one line of sight (rank 1), or all points in the radar's
// horizontal plane (vertical velocity unobservable, rank 2): kDegenerate, not a made-up velocity.
TEST(EgoVelocity, DegenerateGeometryIsReported) {
  Rig rig;
  rig.radars.push_back(radar("front", 0.0, 0.0, 0.0, {0.3, 0.0, 0.1}));
  const Eigen::Vector3d v_r = radarVelocity(rig.radars[0], kVb, kOmega);
  RadarScan line, plane;
  const Eigen::Vector3d d = direction(15.0 * kRadPerDeg, 5.0 * kRadPerDeg);
  for (int i = 0; i < 20; ++i) {
    RadarPoint p;
    p.p_r = (1.0 + 0.4 * i) * d;
    p.doppler = -d.dot(v_r);
    line.points.push_back(p);
    const Eigen::Vector3d dp = direction((-50.0 + 5.0 * i) * kRadPerDeg, 0.0);
    p.p_r = (2.0 + 0.1 * i) * dp;
    p.doppler = -dp.dot(v_r);
    plane.points.push_back(p);
  }
  for (EgoVelocityMethod m : {EgoVelocityMethod::kLeastSquares, EgoVelocityMethod::kTotalLeastSquares,
                              EgoVelocityMethod::kRansac}) {
    EgoVelocitySolver solver(optionsFor(m), rig);
    const EgoVelocityResult r1 = solver.solve({&line}, kOmega, nullptr);
    EXPECT_EQ(r1.status, Status::kDegenerate) << name(m) << ": " << toString(r1.status);
    EXPECT_FALSE(r1.ok());
    const EgoVelocityResult r2 = solver.solve({&plane}, kOmega, nullptr);
    EXPECT_EQ(r2.status, Status::kDegenerate) << name(m) << ": " << toString(r2.status);
    EXPECT_GT(r2.condition, solver.options().max_condition);
  }
}

TEST(EgoVelocity, TooFewPointsIsReported) {
  const Rig rig = fourRadarRig();
  std::mt19937 rng(5);
  SceneOptions so;
  so.points_per_radar = 1;  // 4 points over the rig, min_points is 5
  const std::vector<RadarScan> scans = staticScans(rig, kVb, kOmega, so, rng);
  for (EgoVelocityMethod m : {EgoVelocityMethod::kLeastSquares, EgoVelocityMethod::kTotalLeastSquares,
                              EgoVelocityMethod::kRansac}) {
    EgoVelocitySolver solver(optionsFor(m), rig);
    const EgoVelocityResult res = solver.solve(slotOf(scans), kOmega, nullptr);
    EXPECT_EQ(res.status, Status::kTooFewPoints) << name(m) << ": " << toString(res.status);
    EXPECT_EQ(res.n_points, 4);
    EXPECT_FALSE(res.ok());
    // An empty slot too.
    EXPECT_EQ(solver.solve({}, kOmega, nullptr).status, Status::kTooFewPoints);
  }
  // Five points are enough.
  so.points_per_radar = 2;
  const std::vector<RadarScan> more = staticScans(fourRadarRig(), kVb, kOmega, so, rng);
  EgoVelocitySolver solver(optionsFor(EgoVelocityMethod::kLeastSquares), rig);
  const EgoVelocityResult ok = solver.solve(slotOf(more), kOmega, nullptr);
  EXPECT_EQ(ok.status, Status::kOk);
  EXPECT_LT((ok.v_b - kVb).norm(), 1e-9);
}

// Standstill: many points all at zero Doppler -> kStatic with v = 0; a handful of zero-Doppler points
// (TI static clutter removal leaves little) -> kStatic without a full solve; a handful of points that
// are not zero -> kTooFewPoints, and a moving scan is never static.
TEST(EgoVelocity, ZeroVelocityDetection) {
  const Rig rig = fourRadarRig();
  std::mt19937 rng(6);
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  for (EgoVelocityMethod m : {EgoVelocityMethod::kLeastSquares, EgoVelocityMethod::kTotalLeastSquares,
                              EgoVelocityMethod::kRansac}) {
    EgoVelocitySolver solver(optionsFor(m), rig);
    const std::vector<RadarScan> still = staticScans(rig, zero, zero, {}, rng);
    const EgoVelocityResult a = solver.solve(slotOf(still), zero, nullptr);
    EXPECT_EQ(a.status, Status::kStatic) << name(m) << ": " << toString(a.status);
    EXPECT_TRUE(a.ok());
    EXPECT_LT(a.v_b.norm(), 1e-12);

    SceneOptions few;
    few.points_per_radar = 1;
    std::vector<RadarScan> sparse = staticScans(rig, zero, zero, few, rng);
    sparse.resize(3);  // 3 points, below min_points = 5
    const EgoVelocityResult b = solver.solve(slotOf(sparse), zero, nullptr);
    EXPECT_EQ(b.status, Status::kStatic) << name(m) << ": " << toString(b.status);
    EXPECT_EQ(b.v_b, zero);
    EXPECT_EQ(b.n_inliers, 3);
    EXPECT_EQ(b.inliers_b.size(), 3u);
    const double s2 = solver.options().doppler_sigma * solver.options().doppler_sigma;
    EXPECT_LT((b.cov - Eigen::Matrix3d::Identity() * s2).norm(), 1e-15);

    std::vector<RadarScan> sparse_moving = staticScans(rig, kVb, zero, few, rng);
    sparse_moving.resize(3);
    EXPECT_EQ(solver.solve(slotOf(sparse_moving), zero, nullptr).status, Status::kTooFewPoints) << name(m);

    // One point alone is below zero_min_points = 2: no verdict.
    sparse.resize(1);
    EXPECT_EQ(solver.solve(slotOf(sparse), zero, nullptr).status, Status::kTooFewPoints) << name(m);

    // Crawling at 0.2 m/s: most points exceed 0.05 m/s of Doppler, so not static.
    const std::vector<RadarScan> slow = staticScans(rig, {0.2, 0.0, 0.0}, zero, {}, rng);
    EXPECT_EQ(solver.solve(slotOf(slow), zero, nullptr).status, Status::kOk) << name(m);
  }
}

// The reported covariance against the scatter of the estimates. 2000 scans of the same geometry with
// 0.1 m/s Doppler noise (above the 0.05 floor, so sigma comes from the residuals). The empirical
// covariance of 2000 samples has a relative standard error of sqrt(2/2000) ~ 3 %, so the whitened
// covariance's eigenvalues should all be within a few % of 1; [0.75, 1.33] leaves room for the slight
// trimming of the 3-sigma outlier gate while a covariance off by a factor ~2 (e.g. sigma instead of
// sigma^2, or the offset left in) fails.
TEST(EgoVelocity, CovarianceIsConsistentMonteCarlo) {
  const Rig rig = fourRadarRig();
  std::mt19937 rng(7);
  SceneOptions so;
  so.points_per_radar = 15;
  const std::vector<RadarScan> clean = staticScans(rig, kVb, kOmega, so, rng);
  EgoVelocityOptions o = optionsFor(EgoVelocityMethod::kLeastSquares);
  o.velocity_sigma_offset = 0.0;
  EgoVelocitySolver solver(o, rig);
  std::normal_distribution<double> noise(0.0, 0.1);
  const int n = 2000;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero(), reported = Eigen::Matrix3d::Zero();
  for (int trial = 0; trial < n; ++trial) {
    std::vector<RadarScan> scans = clean;
    for (RadarScan& s : scans)
      for (RadarPoint& p : s.points) p.doppler += noise(rng);
    const EgoVelocityResult res = solver.solve(slotOf(scans), kOmega, nullptr);
    ASSERT_EQ(res.status, Status::kOk);
    const Eigen::Vector3d e = res.v_b - kVb;
    mean += e;
    second += e * e.transpose();
    reported += res.cov;
  }
  mean /= n;
  const Eigen::Matrix3d empirical = second / n - mean * mean.transpose();
  reported /= n;
  const Eigen::Matrix3d L_inv = reported.llt().matrixL().solve(Eigen::Matrix3d::Identity());
  const Eigen::Vector3d ratios =
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(L_inv * empirical * L_inv.transpose()).eigenvalues();
  std::cout << "empirical / reported covariance, whitened eigenvalues: " << ratios.transpose() << "\n";
  EXPECT_GT(ratios.minCoeff(), 0.75);
  EXPECT_LT(ratios.maxCoeff(), 1.33);
  // Unbiased with Doppler noise alone: |mean| ~ sqrt(cov / 2000) ~ 5e-4 m/s.
  EXPECT_LT(mean.norm(), 3e-3);

  // The sigma offset is added in quadrature on each axis, nothing else changes.
  EgoVelocityOptions with_offset = o;
  with_offset.velocity_sigma_offset = 0.04;
  EgoVelocitySolver solver2(with_offset, rig);
  EgoVelocitySolver solver1(o, rig);
  std::vector<RadarScan> scans = clean;
  for (RadarScan& s : scans)
    for (RadarPoint& p : s.points) p.doppler += noise(rng);
  const EgoVelocityResult r1 = solver1.solve(slotOf(scans), kOmega, nullptr);
  const EgoVelocityResult r2 = solver2.solve(slotOf(scans), kOmega, nullptr);
  EXPECT_LT((r2.cov - r1.cov - 0.04 * 0.04 * Eigen::Matrix3d::Identity()).norm(), 1e-15);
  EXPECT_EQ(r1.v_b, r2.v_b);
}

// Errors in variables: the point directions are noisy, the Doppler exact (it is the radial velocity
// along the true direction), forward speed 1 m/s, the 4-radar rig. LS and TLS are solved on the same
// points of 3000 scans of 4 x 30 points; the per-scan forward error scatters by ~0.003 m/s, so each
// mean is resolved to ~6e-5 m/s (0.006 % of speed), far below the effects measured (0.06-0.4 %).
struct EivBias {
  double ls = 0.0, tls = 0.0, eiv = 0.0;           ///< mean forward-speed error / speed
  double ls_se = 0.0, tls_se = 0.0, eiv_se = 0.0;  ///< standard errors of those means
  std::string text;
};

EivBias measureEivBias(double azimuth_sigma, double elevation_sigma, std::uint32_t seed) {
  const Rig rig = fourRadarRig();
  const Eigen::Vector3d v_b(1.0, 0.0, 0.0), omega = Eigen::Vector3d::Zero();
  SceneOptions so;
  so.azimuth_sigma = azimuth_sigma;
  so.elevation_sigma = elevation_sigma;
  std::mt19937 rng(seed);
  EgoVelocitySolver ls(optionsFor(EgoVelocityMethod::kLeastSquares), rig);
  EgoVelocitySolver tls(optionsFor(EgoVelocityMethod::kTotalLeastSquares), rig);
  EgoVelocityOptions eiv_options = optionsFor(EgoVelocityMethod::kErrorsInVariables);
  eiv_options.azimuth_sigma = azimuth_sigma;
  eiv_options.elevation_sigma = elevation_sigma;
  EgoVelocitySolver eiv(eiv_options, rig);
  const int n = 3000;
  double sum_ls = 0.0, sum_tls = 0.0, sum2_ls = 0.0, sum2_tls = 0.0, sum_eiv = 0.0, sum2_eiv = 0.0;
  for (int trial = 0; trial < n; ++trial) {
    const std::vector<RadarScan> scans = staticScans(rig, v_b, omega, so, rng);
    const EgoVelocityResult a = ls.solve(slotOf(scans), omega, nullptr);
    const EgoVelocityResult b = tls.solve(slotOf(scans), omega, nullptr);
    EXPECT_EQ(a.status, Status::kOk);
    EXPECT_EQ(b.status, Status::kOk);
    const EgoVelocityResult c = eiv.solve(slotOf(scans), omega, nullptr);
    EXPECT_EQ(c.status, Status::kOk);
    const double ec = c.v_b.x() - 1.0;
    sum_eiv += ec;
    sum2_eiv += ec * ec;
    const double ea = a.v_b.x() - 1.0, eb = b.v_b.x() - 1.0;
    sum_ls += ea;
    sum_tls += eb;
    sum2_ls += ea * ea;
    sum2_tls += eb * eb;
  }
  EivBias r;
  r.ls = sum_ls / n;
  r.tls = sum_tls / n;
  r.ls_se = std::sqrt((sum2_ls / n - r.ls * r.ls) / n);
  r.tls_se = std::sqrt((sum2_tls / n - r.tls * r.tls) / n);
  r.eiv = sum_eiv / n;
  r.eiv_se = std::sqrt((sum2_eiv / n - r.eiv * r.eiv) / n);
  std::ostringstream msg;
  msg.precision(3);
  msg << std::fixed << "direction noise " << azimuth_sigma / kRadPerDeg << " deg azimuth / "
      << elevation_sigma / kRadPerDeg << " deg elevation, forward-speed bias over " << n
      << " scans: least squares " << 100.0 * r.ls << " % (+- " << 100.0 * r.ls_se << "), total least squares "
      << 100.0 * r.tls << " % (+- " << 100.0 * r.tls_se << "), errors-in-variables " << 100.0 * r.eiv
      << " % (+- " << 100.0 * r.eiv_se << ")";
  r.text = msg.str();
  std::cout << r.text << "\n";
  return r;
}

// The radars' noise: ~2 deg azimuth, ~5 deg elevation. The directions stay unit vectors, so near the
// velocity direction the noisy d.v is always *smaller* than the true one (a projection on the sphere
// shrinks by ~(1 - sigma^2/2)) while the Doppler is not: y/h grows and least squares comes out biased
// HIGH, not low. For an elevation span of +-20 deg the elevation term alone predicts about
// +0.44 sigma_el^2 = +0.33 %; azimuth noise over the full 360 deg of the rig contributes -sigma_az^2/2 =
// -0.06 %. Measured (seed 8): LS +0.29 %, TLS +0.38 %. The bounds [0.15, 0.5] % bracket that prediction
// and the "0.2-0.3 % of speed" in magnitude; the sign pins the physics of the scene.
TEST(EgoVelocity, ErrorsInVariablesBiasMeasuredWithRadarAngleNoise) {
  const EivBias b = measureEivBias(2.0 * kRadPerDeg, 5.0 * kRadPerDeg, 8);
  ::testing::Test::RecordProperty("ls_bias_pct", std::to_string(100.0 * b.ls));
  ::testing::Test::RecordProperty("tls_bias_pct", std::to_string(100.0 * b.tls));
  EXPECT_GT(b.ls, 0.0015) << b.text;
  EXPECT_LT(b.ls, 0.005) << b.text;
  EXPECT_GT(b.ls, 10.0 * b.ls_se) << b.text;  // resolved, not Monte Carlo noise
}

// Azimuth noise alone, over directions all around the rig: the textbook attenuation case (tangential
// scatter of the regressors, sphere curvature cancels over the 4 radars): LS biased low by
// ~sigma_az^2/2 = 0.06 %, and TLS, which corrects exactly that, removes most of it. Measured: LS
// -0.057 %, TLS +0.014 %; asserting LS < 0 at > 5 standard errors and |TLS| < |LS| / 2.
TEST(EgoVelocity, ErrorsInVariablesAzimuthNoiseLeastSquaresLowTotalLeastSquaresRemovesIt) {
  const EivBias b = measureEivBias(2.0 * kRadPerDeg, 0.0, 9);
  EXPECT_LT(b.ls, -5.0 * b.ls_se) << b.text;
  EXPECT_LT(std::abs(b.tls), 0.5 * std::abs(b.ls)) << b.text;
}

// What the issue asks of an errors-in-variables solve: a smaller bias than plain least squares with
// the radars' angle noise. TLS does not manage it (it corrects only additive regressor noise, not the
// shrinkage of unit directions); the moment-corrected solve on the sphere does. Bound: a third of the
// LS bias (LS is ~+0.29 %, so |EIV| < ~0.1 %), and resolved against Monte Carlo noise.
TEST(EgoVelocity, ErrorsInVariablesSolveHasSmallerBiasThanLeastSquares) {
  const EivBias b = measureEivBias(2.0 * kRadPerDeg, 5.0 * kRadPerDeg, 8);
  ::testing::Test::RecordProperty("eiv_bias_pct", std::to_string(100.0 * b.eiv));
  EXPECT_LT(std::abs(b.eiv), std::abs(b.ls) / 3.0) << b.text;
  EXPECT_GT(std::abs(b.ls - b.eiv), 10.0 * b.ls_se) << b.text;
}

// Doppler rounded to TI-like bins (0.1249 m/s) after 0.03 m/s of noise: too little noise to dither the
// rounding, so least squares on the binned values is biased by a speed-dependent amount (where the
// true Doppler values fall within their bins). Solving for the intervals (EM on the conditional
// means) must remove most of it. Forward 0.2 / 0.25 / 0.3 m/s (a robot slowing into a corner or a
// stop), 2 / 5 deg angle noise as the solver assumes, 300 slots of 4 x 15 points each. Measured
// (seed 11): plain -1.52 / +1.52 / -0.92 %, intervals -0.12 / +0.68 / -0.17 %. Bounds: plain beyond
// 0.5 % at every speed (the effect is there), intervals below half of plain in sum.
TEST(EgoVelocity, QuantisedDopplerIsSolvedAsIntervals) {
  const Rig rig = fourRadarRig();
  const Eigen::Vector3d omega = Eigen::Vector3d::Zero();
  const double bin = 0.1249;
  SceneOptions so;
  so.points_per_radar = 15;
  so.doppler_sigma = 0.03;
  so.azimuth_sigma = 2.0 * kRadPerDeg;
  so.elevation_sigma = 5.0 * kRadPerDeg;
  EgoVelocityOptions plain = optionsFor(EgoVelocityMethod::kLeastSquares);
  plain.quantization_iterations = 0;
  std::mt19937 rng(11);
  RunStats stats;
  double sum_abs_plain = 0.0, sum_abs_em = 0.0;
  for (const double speed : {0.2, 0.25, 0.3}) {
    EgoVelocitySolver solver_plain(plain, rig);
    EgoVelocitySolver solver_em(optionsFor(EgoVelocityMethod::kLeastSquares), rig);
    const Eigen::Vector3d v_b(speed, 0.0, 0.0);
    double sum_plain = 0.0, sum_em = 0.0;
    const int n = 300;
    for (int trial = 0; trial < n; ++trial) {
      std::vector<RadarScan> scans = staticScans(rig, v_b, omega, so, rng);
      for (RadarScan& s : scans)
        for (RadarPoint& p : s.points) p.doppler = bin * std::round(p.doppler / bin);
      const EgoVelocityResult a = solver_plain.solve(slotOf(scans), omega, nullptr);
      const EgoVelocityResult b = solver_em.solve(slotOf(scans), omega, &stats);
      ASSERT_EQ(a.status, Status::kOk);
      ASSERT_EQ(b.status, Status::kOk);
      sum_plain += a.v_b.x() / speed - 1.0;
      sum_em += b.v_b.x() / speed - 1.0;
    }
    const double bias_plain = sum_plain / n, bias_em = sum_em / n;
    std::cout << speed << " m/s, speed bias on binned Doppler: plain " << 100.0 * bias_plain
              << " %, intervals " << 100.0 * bias_em << " %\n";
    EXPECT_GT(std::abs(bias_plain), 0.005) << speed;
    sum_abs_plain += std::abs(bias_plain);
    sum_abs_em += std::abs(bias_em);
  }
  EXPECT_GT(stats.counter("ego_velocity/quantized_scans"), 0);
  EXPECT_LT(sum_abs_em, 0.5 * sum_abs_plain);
}

// Static clutter removal empties the zero-Doppler bin: a point nearly perpendicular to the motion is
// reported only when its noise pushed it into the next bin, so what remains reads too fast. No angle
// noise here (that bias is the tests above); 0.5 m/s forward, 0.03 m/s noise, 0.1249 m/s bins, the
// zero bin deleted, 3000 slots of 4 x 30 points. zero_bin: removed solves with the likelihood given
// that a point was reported. Measured (seed 12): kept +0.164 % (standard error 0.022 %), removed
// +0.040 %. Bounds: kept above 0.1 % (the effect is there), removed below 40 % of it.
// The selection term pulls towards the removed bin, and only near it: at a predicted Doppler of
// 0.05 m/s (inside the zero bin of 0.1249 m/s bins, 0.03 m/s noise) the expected reported value
// moves down; four bins away it does not move; mirrored below zero it moves up.
TEST(DopplerBins, ZeroBinSelectionShiftPullsTowardsTheRemovedBinOnlyNearIt) {
  const double bin = 0.1249, s = 0.03;
  EXPECT_LT(zeroBinSelectionShift(0.0, bin, 0.05, s), -0.005);
  EXPECT_GT(zeroBinSelectionShift(0.0, bin, -0.05, s), 0.005);
  EXPECT_NEAR(zeroBinSelectionShift(0.0, bin, 0.05, s), -zeroBinSelectionShift(0.0, bin, -0.05, s), 1e-12);
  EXPECT_LT(std::abs(zeroBinSelectionShift(0.0, bin, 4.0 * bin, s)), 1e-9);
  // The zero bin sits where the raw Doppler is zero, wherever that is on the solve's scale.
  EXPECT_NEAR(zeroBinSelectionShift(0.3, bin, 0.35, s), zeroBinSelectionShift(0.0, bin, 0.05, s), 1e-12);
}

TEST(EgoVelocity, ZeroBinRemovalIsCorrectedForWhenDeclared) {
  const Rig rig = fourRadarRig();
  const Eigen::Vector3d omega = Eigen::Vector3d::Zero(), v_b(0.5, 0.0, 0.0);
  const double bin = 0.1249;
  SceneOptions so;
  so.doppler_sigma = 0.03;
  EgoVelocityOptions kept = optionsFor(EgoVelocityMethod::kLeastSquares);
  kept.zero_bin = "kept";
  EgoVelocityOptions removed = kept;
  removed.zero_bin = "removed";
  EgoVelocityOptions automatic = kept;
  automatic.zero_bin = "auto";
  EgoVelocitySolver solver_kept(kept, rig), solver_removed(removed, rig), solver_auto(automatic, rig);
  std::mt19937 rng(12);
  double sum_kept = 0.0, sum_removed = 0.0, sum2_kept = 0.0;
  const int n = 3000;
  for (int trial = 0; trial < n; ++trial) {
    std::vector<RadarScan> scans = staticScans(rig, v_b, omega, so, rng);
    for (RadarScan& s : scans) {
      std::vector<RadarPoint> reported;
      for (RadarPoint p : s.points) {
        p.doppler = bin * std::round(p.doppler / bin);
        if (std::abs(p.doppler) > 0.5 * bin) reported.push_back(p);
      }
      s.points = reported;
    }
    const EgoVelocityResult a = solver_kept.solve(slotOf(scans), omega, nullptr);
    const EgoVelocityResult b = solver_removed.solve(slotOf(scans), omega, nullptr);
    const EgoVelocityResult c = solver_auto.solve(slotOf(scans), omega, nullptr);
    ASSERT_EQ(a.status, Status::kOk);
    ASSERT_EQ(b.status, Status::kOk);
    EXPECT_EQ(c.v_b, b.v_b);  // auto: no zero-Doppler point was ever reported
    sum_kept += a.v_b.x() / v_b.x() - 1.0;
    sum2_kept += std::pow(a.v_b.x() / v_b.x() - 1.0, 2);
    sum_removed += b.v_b.x() / v_b.x() - 1.0;
  }
  const double bias_kept = sum_kept / n, bias_removed = sum_removed / n;
  std::cout << "zero bin removed, speed bias: kept " << 100.0 * bias_kept << " %, removed "
            << 100.0 * bias_removed << " % (standard error "
            << 100.0 * std::sqrt((sum2_kept / n - bias_kept * bias_kept) / n) << " %)\n";
  EXPECT_GT(bias_kept, 0.001);
  EXPECT_LT(std::abs(bias_removed), 0.4 * bias_kept);
}

// A slot whose points do not fit one ego-motion (random Doppler: people and ghosts only) fails the
// residual test instead of becoming a confident wrong velocity; the next clean slot is solved again.
TEST(EgoVelocity, InconsistentSlotFailsTheResidualTest) {
  const Rig rig = fourRadarRig();
  SceneOptions so;
  so.points_per_radar = 10;
  so.doppler_sigma = 0.05;
  EgoVelocitySolver solver(optionsFor(EgoVelocityMethod::kLeastSquares), rig);
  std::mt19937 rng(12);
  for (int i = 0; i < 30; ++i)
    ASSERT_EQ(solver.solve(slotOf(staticScans(rig, kVb, kOmega, so, rng)), kOmega, nullptr).status,
              Status::kOk);
  std::vector<RadarScan> junk = staticScans(rig, kVb, kOmega, so, rng);
  std::uniform_real_distribution<double> doppler(-1.5, 1.5);
  for (RadarScan& s : junk)
    for (RadarPoint& p : s.points) p.doppler = doppler(rng);
  RunStats stats;
  EXPECT_EQ(solver.solve(slotOf(junk), kOmega, &stats).status, Status::kDegenerate);
  EXPECT_EQ(stats.counter("ego_velocity/residual_test_failed"), 1);
  const EgoVelocityResult clean =
      solver.solve(slotOf(staticScans(rig, kVb, kOmega, so, rng)), kOmega, nullptr);
  ASSERT_EQ(clean.status, Status::kOk);
  EXPECT_LT((clean.v_b - kVb).norm(), 0.1);
}

TEST(EgoVelocity, OptionsValidationAndNames) {
  EXPECT_EQ(EgoVelocityOptions().validate(), "");
  EgoVelocityOptions o;
  o.min_points = 2;
  EXPECT_NE(o.validate().find("min_points"), std::string::npos);
  EXPECT_THROW(EgoVelocitySolver(o, fourRadarRig()), std::invalid_argument);
  o = {};
  o.zero_fraction = 1.5;
  EXPECT_NE(o.validate().find("zero_fraction"), std::string::npos);
  o = {};
  o.velocity_sigma_offset = -0.1;
  EXPECT_NE(o.validate().find("velocity_sigma_offset"), std::string::npos);
  o = {};
  o.zero_bin = "gone";
  EXPECT_NE(o.validate().find("zero_bin"), std::string::npos);
  for (EgoVelocityMethod m :
       {EgoVelocityMethod::kLeastSquares, EgoVelocityMethod::kTotalLeastSquares, EgoVelocityMethod::kRansac})
    EXPECT_EQ(egoVelocityMethodFromString(toString(m)), m);
  try {
    egoVelocityMethodFromString("lsq");
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'lsq'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("total_least_squares"), std::string::npos) << e.what();
  }
  EXPECT_STREQ(toString(RejectReason::kInnerRadius), "inner_radius");
  EXPECT_STREQ(toString(RejectReason::kOutlier), "doppler_outlier");
  EXPECT_STREQ(toString(Status::kDegenerate), "degenerate");
}

TEST(EgoVelocity, ScanOfUnknownRadarThrows) {
  const Rig rig = fourRadarRig();
  RadarScan scan;
  scan.radar_id = 4;
  EgoVelocitySolver solver(EgoVelocityOptions{}, rig);
  EXPECT_THROW(solver.solve({&scan}, kOmega, nullptr), std::out_of_range);
}

}  // namespace
}  // namespace mrio

// Window smoother building blocks: the pose manifold (Ceres' invariants), IMU preintegration
// against exact motion, and every cost function's analytic Jacobian against numeric differences.
#include <ceres/manifold_test_utils.h>
#include <gtest/gtest.h>

#include <random>

#include "estimators/window_test_utils.h"
#include "mrio/core/conventions.h"
#include "mrio/estimators/window/factors.h"
#include "mrio/estimators/window/imu_preintegration.h"
#include "mrio/estimators/window/pose_manifold.h"

namespace mrio {
namespace {

using test::Block;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// Jacobian entries agree to this (relative) with central differences of step 1e-6: far below
// any dropped term or wrong sign, which shows up at O(1).
constexpr double kJacobianTol = 1e-5;

TEST(PoseManifold, CeresInvariantsHold) {
  using namespace ceres;  // NOLINT: Ceres' invariant macros name their matchers unqualified
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  const PoseManifold manifold;
  for (int trial = 0; trial < 20; ++trial) {
    const Block bx = test::randomPose(rng), by = test::randomPose(rng);
    ceres::Vector x = Eigen::Map<const ceres::Vector>(bx.x.data(), 7);
    ceres::Vector y = Eigen::Map<const ceres::Vector>(by.x.data(), 7);
    ceres::Vector delta(6);
    for (int i = 0; i < 6; ++i) delta(i) = 0.5 * n(rng);
    EXPECT_THAT_MANIFOLD_INVARIANTS_HOLD(manifold, x, delta, y, 1e-9);
  }
}

TEST(PoseManifold, MinusIsTheRightPerturbation) {
  std::mt19937 rng(4);
  const PoseManifold manifold;
  const Block x = test::randomPose(rng);
  const double delta[6] = {0.1, -0.2, 0.3, 1.0, 2.0, -3.0};
  double y[7], back[6];
  manifold.Plus(x.x.data(), delta, y);
  // y = x * Exp(dtheta): the body-frame (right) perturbation of conventions.h.
  const Eigen::Quaterniond expected = poseQuat(x.x.data()) * expQuat(Vec3(0.1, -0.2, 0.3));
  EXPECT_LT(poseQuat(y).angularDistance(expected), 1e-12);
  manifold.Minus(y, x.x.data(), back);
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(back[i], delta[i], 1e-12);
}

/// Constant body rate, constant world acceleration: exact state at any time.
struct ExactMotion {
  Mat3 R0 = expSO3(Vec3(0.1, -0.05, 0.7));
  Vec3 omega_b{0.3, -0.2, 0.5}, p0{1.0, 2.0, 0.5}, v0{0.6, -0.1, 0.05}, a_w{0.3, 0.2, -0.1};
  Mat3 R(double t) const { return R0 * expSO3(omega_b * t); }
  Vec3 v(double t) const { return v0 + a_w * t; }
  Vec3 p(double t) const { return p0 + v0 * t + 0.5 * a_w * t * t; }
  Vec3 specificForce(double t) const { return R(t).transpose() * (a_w - gravityWorld()); }
};

ImuPreintegration integrateExact(const ExactMotion& m, double T, const Vec3& b_a, const Vec3& b_g,
                                 const Vec3& lin_b_a, const Vec3& lin_b_g) {
  ImuPreintegration pre(ImuNoise{}, lin_b_a, lin_b_g);
  const double dt = 0.005;
  for (double t = 0.0; t + 0.5 * dt < T; t += dt) {
    const Vec3 f = 0.5 * (m.specificForce(t) + m.specificForce(t + dt)) + b_a;
    pre.integrate(dt, f, m.omega_b + b_g);
  }
  return pre;
}

TEST(ImuPreintegration, ReproducesExactMotion) {
  const ExactMotion m;
  const Vec3 b_a(0.05, -0.03, 0.1), b_g(0.002, -0.001, 0.003);
  const ImuPreintegration pre = integrateExact(m, 1.0, b_a, b_g, b_a, b_g);
  Mat3 R1;
  Vec3 p1, v1;
  pre.predict(m.R(0), m.p(0), m.v(0), b_a, b_g, &R1, &p1, &v1);
  // 200 Hz trapezoidal inputs with a midpoint rotation: sub-millimetre over a second.
  EXPECT_LT(logSO3(R1.transpose() * m.R(1.0)).norm(), 1e-9);
  EXPECT_LT((v1 - m.v(1.0)).norm(), 2e-4);
  EXPECT_LT((p1 - m.p(1.0)).norm(), 1e-4);
  EXPECT_NEAR(pre.dt(), 1.0, 1e-9);
}

TEST(ImuPreintegration, BiasJacobiansPredictReintegration) {
  const ExactMotion m;
  const Vec3 b_a(0.05, -0.03, 0.1), b_g(0.002, -0.001, 0.003);
  ImuPreintegration pre = integrateExact(m, 0.5, b_a, b_g, b_a, b_g);
  const Vec3 db_a(0.02, -0.01, 0.015), db_g(0.001, 0.0015, -0.001);
  const Mat3 dR = pre.correctedDR(b_g + db_g);
  const Vec3 dv = pre.correctedDv(b_a + db_a, b_g + db_g), dp = pre.correctedDp(b_a + db_a, b_g + db_g);
  const Vec3 dv0 = pre.dv(), dp0 = pre.dp();
  pre.reintegrate(b_a + db_a, b_g + db_g);
  // First order in the bias change: what is left (~2e-5 here) is two orders below the change the
  // correction accounts for (the uncorrected terms are off by ~5e-3).
  EXPECT_LT(logSO3(dR.transpose() * pre.dR()).norm(), 1e-6);
  EXPECT_LT((dv - pre.dv()).norm(), 5e-5);
  EXPECT_LT((dp - pre.dp()).norm(), 5e-5);
  EXPECT_GT((dv0 - pre.dv()).norm(), 5e-3);
  EXPECT_GT((dp0 - pre.dp()).norm(), 1e-3);
}

std::vector<double> poseOf(const Mat3& R, const Vec3& p) {
  const Eigen::Quaterniond q(R);
  return {q.x(), q.y(), q.z(), q.w(), p.x(), p.y(), p.z()};
}
std::vector<double> speedBiasOf(const Vec3& v, const Vec3& b_a, const Vec3& b_g) {
  return {v.x(), v.y(), v.z(), b_a.x(), b_a.y(), b_a.z(), b_g.x(), b_g.y(), b_g.z()};
}

TEST(ImuFactor, ZeroOnConsistentStatesAndJacobiansMatch) {
  const ExactMotion m;
  const Vec3 lin_b_a(0.05, -0.03, 0.1), lin_b_g(0.002, -0.001, 0.003);
  const ImuPreintegration pre = integrateExact(m, 0.1, lin_b_a, lin_b_g, lin_b_a, lin_b_g);
  const ImuFactor factor(pre);
  // States predicted from the preintegration with biases away from its linearisation point.
  const Vec3 b_a = lin_b_a + Vec3(0.01, 0.02, -0.01), b_g = lin_b_g + Vec3(-0.001, 0.0005, 0.001);
  Mat3 R1;
  Vec3 p1, v1;
  pre.predict(m.R(0), m.p(0), m.v(0), b_a, b_g, &R1, &p1, &v1);
  std::vector<Block> blocks = {{poseOf(m.R(0), m.p(0)), true},
                               {speedBiasOf(m.v(0), b_a, b_g), false},
                               {poseOf(R1, p1), true},
                               {speedBiasOf(v1, b_a, b_g), false}};
  Eigen::Matrix<double, 15, 1> r;
  const double* params[] = {blocks[0].x.data(), blocks[1].x.data(), blocks[2].x.data(), blocks[3].x.data()};
  ASSERT_TRUE(factor.Evaluate(params, r.data(), nullptr));
  EXPECT_LT(r.norm(), 1e-6) << r.transpose();

  // Off the consistent states, every block's Jacobian against numeric differences.
  std::mt19937 rng(5);
  for (int trial = 0; trial < 5; ++trial) {
    std::vector<Block> b = {test::randomPose(rng), test::randomVector(rng, 9, 0.3), test::randomPose(rng),
                            test::randomVector(rng, 9, 0.3)};
    for (Block* sb : {&b[1], &b[3]}) {
      for (int i = 3; i < 6; ++i) sb->x[static_cast<std::size_t>(i)] *= 0.1;   // b_a ~ 0.03 m/s^2
      for (int i = 6; i < 9; ++i) sb->x[static_cast<std::size_t>(i)] *= 0.01;  // b_g ~ 3e-3 rad/s
    }
    // sqrt-information entries are ~1e3-1e5: compare relative to them.
    EXPECT_LT(test::jacobianError(factor, b, 1e-7), 1e-4) << "trial " << trial;
    // Without its accel-walk rows (an AccelBiasRateFactor takes them over) the other rows are unchanged.
    const ImuFactor no_walk(pre, false);
    Eigen::Matrix<double, 15, 1> r_full, r_cut;
    const double* p[] = {b[0].x.data(), b[1].x.data(), b[2].x.data(), b[3].x.data()};
    ASSERT_TRUE(factor.Evaluate(p, r_full.data(), nullptr));
    ASSERT_TRUE(no_walk.Evaluate(p, r_cut.data(), nullptr));
    EXPECT_GT(r_full.segment<3>(9).norm(), 0.0);
    EXPECT_EQ(r_cut.segment<3>(9).norm(), 0.0);
    EXPECT_LT((r_cut.head<9>() - r_full.head<9>()).norm(), 1e-9 * r_full.norm());
    EXPECT_LT((r_cut.tail<3>() - r_full.tail<3>()).norm(), 1e-9 * r_full.norm());
    EXPECT_LT(test::jacobianError(no_walk, b, 1e-7), 1e-4) << "trial " << trial;
  }
}

std::vector<DopplerScanFactor::Point> randomPoints(std::mt19937& rng, int n) {
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<DopplerScanFactor::Point> pts;
  for (int i = 0; i < n; ++i) pts.push_back({Vec3(g(rng), g(rng), g(rng)).normalized(), 0.5 * g(rng)});
  return pts;
}

/// One slot of three radars (random points, off one line), the state to linearise the compressed rows
/// at, and a Cauchy loss: the setting of the SlotDopplerFactor tests.
struct ThreeRadarSlot {
  explicit ThreeRadarSlot(std::mt19937& rng)
      : pts{randomPoints(rng, 10), randomPoints(rng, 8), randomPoints(rng, 9)}, pose(test::randomPose(rng)) {
    loss.kind = RowLoss::Kind::kCauchy;
    loss.scale = 2.0;
    model.sigma = 0.1;  // no angle noise, no bins: the plain per-point rows compressed
    for (int k = 0; k < 3; ++k) scans.push_back({&pts[static_cast<std::size_t>(k)], p_br[k], omega, dv[k]});
  }
  DopplerScanFactor perPoint(int k, bool calibrated = false) const {
    return DopplerScanFactor(pts[static_cast<std::size_t>(k)], p_br[k], omega, dv[k], 0.1, loss, calibrated);
  }
  std::vector<std::vector<DopplerScanFactor::Point>> pts;
  Vec3 p_br[3] = {Vec3(0.25, 0.05, 0.23), Vec3(-0.2, 0.1, 0.3), Vec3(0.0, -0.2, 0.25)};
  Vec3 omega{0.1, 0.2, -0.3};
  Vec3 dv[3] = {Vec3::Zero(), Vec3(0.02, 0.0, -0.01), Vec3(0.0, 0.01, 0.0)};
  RowLoss loss;
  SlotDopplerFactor::Model model;
  Block pose;
  std::vector<double> sb = speedBiasOf(Vec3(0.5, -0.4, 0.1), Vec3::Zero(), Vec3(0.01, -0.02, 0.005));
  std::vector<SlotDopplerFactor::Scan> scans;
};

/// Away from the solution, where the robust rows bend: a random pose, a fast speed and a large gyro bias.
std::vector<Block> awayFromTheSolution(std::mt19937& rng) {
  return {test::randomPose(rng),
          {speedBiasOf(Vec3(1.0, 0.5, -0.3), Vec3::Zero(), Vec3(0.05, -0.1, 0.02)), false}};
}

TEST(DopplerScanFactor, ZeroForAStaticWorldAndJacobiansMatch) {
  std::mt19937 rng(6);
  const Block pose = test::randomPose(rng);
  const Vec3 v_w(0.7, -0.2, 0.1), b_g(0.003, -0.002, 0.001), omega_true(0.2, -0.1, 0.4);
  const Vec3 p_br(0.25, 0.05, 0.23), dv_b(0.01, -0.02, 0.0);
  const Mat3 R = poseQuat(pose.x.data()).toRotationMatrix();
  // Static targets seen from the radar moving with v_b + dv + omega x p_br: v_d = -h . v_radar.
  std::vector<DopplerScanFactor::Point> pts = randomPoints(rng, 12);
  const Vec3 v_radar_b = R.transpose() * v_w + dv_b + omega_true.cross(p_br);
  for (auto& p : pts) p.doppler = -p.h_b.dot(v_radar_b);
  for (RowLoss::Kind kind : {RowLoss::Kind::kNone, RowLoss::Kind::kHuber, RowLoss::Kind::kCauchy}) {
    RowLoss loss;
    loss.kind = kind;
    loss.scale = 1.5;
    const DopplerScanFactor f(pts, p_br, omega_true + b_g, dv_b, 0.1, loss);
    const std::vector<double> sb = speedBiasOf(v_w, Vec3(0.1, 0.2, 0.3), b_g);
    Eigen::VectorXd r(12);
    const double* params[] = {pose.x.data(), sb.data()};
    ASSERT_TRUE(f.Evaluate(params, r.data(), nullptr));
    EXPECT_LT(r.norm(), 1e-12);
    EXPECT_LT(test::jacobianError(f, awayFromTheSolution(rng)), kJacobianTol);
  }
}

TEST(SlotDopplerFactor, SameGradientAsThePerPointRowsAndJacobiansMatch) {
  std::mt19937 rng(7);
  const ThreeRadarSlot t(rng);
  const Block& pose = t.pose;
  const std::vector<double>& sb = t.sb;
  const SlotDopplerFactor slot(t.scans, pose.x.data(), sb.data(), t.model, t.loss);
  // Three radars off one line observe v and all of the rotation rate; two leave the rate about
  // the line through them unobserved (u + p_k x b_g is the same for both radars).
  EXPECT_EQ(slot.rank(), 6);
  EXPECT_EQ(SlotDopplerFactor({t.scans[0], t.scans[1]}, pose.x.data(), sb.data(), t.model, t.loss).rank(), 5);
  // Gradient (tangent) of both formulations at the linearisation point of the weights.
  const auto gradient = [&](const ceres::CostFunction& f) {
    const int n = f.num_residuals();
    Eigen::VectorXd r(n);
    Eigen::Matrix<double, Eigen::Dynamic, 7, Eigen::RowMajor> Jp(n, 7);
    Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor> Js(n, 9);
    const double* params[] = {pose.x.data(), sb.data()};
    double* jac[] = {Jp.data(), Js.data()};
    f.Evaluate(params, r.data(), jac);
    Eigen::Matrix<double, 15, 1> g;
    g << (Jp * PoseManifold::plusJacobian(pose.x.data())).transpose() * r, Js.transpose() * r;
    return g;
  };
  Eigen::Matrix<double, 15, 1> g_points = Eigen::Matrix<double, 15, 1>::Zero();
  for (int k = 0; k < 3; ++k) g_points += gradient(t.perPoint(k));
  const Eigen::Matrix<double, 15, 1> g_slot = gradient(slot);
  EXPECT_LT((g_points - g_slot).norm(), 1e-9 * std::max(1.0, g_points.norm())) << g_points.transpose() << "\n"
                                                                               << g_slot.transpose();
  EXPECT_GT(g_points.norm(), 1.0);  // a real test: the point is far from the minimum
  std::vector<Block> b = {test::randomPose(rng), {sb, false}};
  EXPECT_LT(test::jacobianError(slot, b), kJacobianTol);
}

// A radar whose rotation is calibrated: its directions turn by Exp(phi). Points simulated through a
// radar turned by phi_true are explained exactly at phi = phi_true, not at 0, and the rotation's
// Jacobian (with its left Jacobian J_l(phi)) matches numeric differences away from it.
TEST(DopplerScanFactor, ACalibratedRotationExplainsATurnedRadarAndJacobiansMatch) {
  std::mt19937 rng(12);
  const Block pose = test::randomPose(rng);
  const Vec3 v_w(0.7, -0.2, 0.1), b_g(0.003, -0.002, 0.001), omega_true(0.2, -0.1, 0.4);
  const Vec3 p_br(0.25, 0.05, 0.23), dv_b(0.01, -0.02, 0.0), phi_true(0.01, -0.04, 0.03);
  const Mat3 R = poseQuat(pose.x.data()).toRotationMatrix();
  std::vector<DopplerScanFactor::Point> pts = randomPoints(rng, 12);  // configured directions
  const Vec3 v_radar_b = R.transpose() * v_w + dv_b + omega_true.cross(p_br);
  for (auto& p : pts) p.doppler = -(expSO3(phi_true) * p.h_b).dot(v_radar_b);
  RowLoss loss;
  loss.kind = RowLoss::Kind::kCauchy;
  loss.scale = 1.5;
  const DopplerScanFactor f(pts, p_br, omega_true + b_g, dv_b, 0.1, loss, true);
  ASSERT_EQ(f.parameter_block_sizes().size(), 3u);
  const std::vector<double> sb = speedBiasOf(v_w, Vec3(0.1, 0.2, 0.3), b_g);
  Eigen::VectorXd r(12);
  for (const Vec3& phi : {phi_true, Vec3::Zero().eval()}) {
    const double* params[] = {pose.x.data(), sb.data(), phi.data()};
    ASSERT_TRUE(f.Evaluate(params, r.data(), nullptr));
    if (phi == phi_true)
      EXPECT_LT(r.norm(), 1e-12);
    else
      EXPECT_GT(r.norm(), 0.1);  // 2.9 deg at 0.7 m/s: ~3 cm/s per point, 0.1 sigma
  }
  std::vector<Block> b = awayFromTheSolution(rng);
  b.push_back({{0.2, -0.3, 0.1}, false});
  EXPECT_LT(test::jacobianError(f, b), kJacobianTol);
}

// The compressed rows with two of three radars calibrated (rotation blocks 0 and 1): the same
// gradient as the calibrated per-point rows at the linearisation point, in every block, and Jacobians
// that match. A scan's rows, calibrated or not, are linear in its directions: each scan tells its
// radar's velocity (3) and nothing more, so one slot is rank 9 of 12; the slots add up.
TEST(SlotDopplerFactor, CalibratedRotationsKeepThePerPointGradient) {
  std::mt19937 rng(13);
  ThreeRadarSlot t(rng);
  const Block& pose = t.pose;
  const std::vector<double>& sb = t.sb;
  const Vec3 phi[2] = {Vec3(0.02, -0.03, 0.01), Vec3(-0.01, 0.0, 0.04)};
  // Scans 0 and 2 are calibrated, as rotation blocks 1 and 0: the order is the caller's.
  t.scans[0].rotation_block = 1;
  t.scans[0].rotation = phi[1];
  t.scans[2].rotation_block = 0;
  t.scans[2].rotation = phi[0];
  const SlotDopplerFactor slot(t.scans, pose.x.data(), sb.data(), t.model, t.loss);
  ASSERT_EQ(slot.num_residuals(), 9);  // one per observed direction
  ASSERT_EQ(slot.parameter_block_sizes().size(), 4u);
  EXPECT_EQ(slot.rank(), 9);
  const auto gradient = [&](const ceres::CostFunction& f, std::vector<int> rotation_of_block) {
    const int n = f.num_residuals();
    Eigen::VectorXd r(n);
    Eigen::Matrix<double, Eigen::Dynamic, 7, Eigen::RowMajor> Jp(n, 7);
    Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor> Js(n, 9);
    std::vector<Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>> Jr(
        rotation_of_block.size(), Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>(n, 3));
    std::vector<const double*> params = {pose.x.data(), sb.data()};
    std::vector<double*> jac = {Jp.data(), Js.data()};
    for (std::size_t k = 0; k < rotation_of_block.size(); ++k) {
      params.push_back(phi[rotation_of_block[k]].data());
      jac.push_back(Jr[k].data());
    }
    f.Evaluate(params.data(), r.data(), jac.data());
    Eigen::Matrix<double, 21, 1> g = Eigen::Matrix<double, 21, 1>::Zero();
    g.head<15>() << (Jp * PoseManifold::plusJacobian(pose.x.data())).transpose() * r, Js.transpose() * r;
    for (std::size_t k = 0; k < rotation_of_block.size(); ++k)
      g.segment<3>(15 + 3 * rotation_of_block[k]) = Jr[k].transpose() * r;
    return g;
  };
  const Eigen::Matrix<double, 21, 1> g_points =
      gradient(t.perPoint(0, true), {1}) + gradient(t.perPoint(1), {}) + gradient(t.perPoint(2, true), {0});
  const Eigen::Matrix<double, 21, 1> g_slot = gradient(slot, {0, 1});
  EXPECT_LT((g_points - g_slot).norm(), 1e-9 * std::max(1.0, g_points.norm())) << g_points.transpose() << "\n"
                                                                               << g_slot.transpose();
  EXPECT_GT(g_points.tail<6>().norm(), 0.1);  // the rotations' part is there to compare
  std::vector<Block> b = {
      test::randomPose(rng), {sb, false}, {{0.1, 0.0, -0.2}, false}, {{0.0, 0.3, 0.1}, false}};
  EXPECT_LT(test::jacobianError(slot, b), kJacobianTol);
}

// Static clutter removal empties the zero-Doppler bin, so what is reported of slow points reads too
// fast. The compressed rows take the same selection term as the front end's solve when the point's
// radar is known to remove the bin. Three radars, 0.5 m/s, 0.03 m/s noise, 0.1249 m/s bins, 10000
// slots of 3 x 30 points, the bin deleted; the slot's least-squares speed along track from its rows
// at the true state. Measured: +0.119 % without the term (standard error 0.012 %), +0.056 % with
// it (the term is capped where a point should hardly have been reported, which these near-
// perpendicular directions often are). Bounds: the effect is there (4 standard errors), the term
// takes away at least 40 % of it.
TEST(SlotDopplerFactor, ZeroBinRemovalIsCorrectedForWhenFlagged) {
  std::mt19937 rng(11);
  std::normal_distribution<double> g(0.0, 1.0);
  const double bin = 0.1249, noise = 0.03;
  const Vec3 v_w(0.5, 0.0, 0.0), p_br[3] = {Vec3(0.3, 0.0, 0.2), Vec3(0.0, 0.25, 0.2), Vec3(-0.3, -0.1, 0.2)};
  const std::vector<double> pose = poseOf(Mat3::Identity(), Vec3::Zero());
  const std::vector<double> sb = speedBiasOf(v_w, Vec3::Zero(), Vec3::Zero());
  SlotDopplerFactor::Model model;
  model.sigma = 0.1;
  model.bin_sigma = noise;
  const RowLoss loss;  // plain least squares: the bias under test is not an outlier effect
  double sum[2] = {0.0, 0.0}, sum2 = 0.0;
  const int slots = 10000;
  for (int k = 0; k < slots; ++k) {
    std::vector<std::vector<DopplerScanFactor::Point>> pts(3);
    for (std::size_t r = 0; r < 3; ++r) {
      while (pts[r].size() < 30) {
        const Vec3 h = Vec3(g(rng), g(rng), 0.3 * g(rng)).normalized();
        const double q = bin * std::round((-h.dot(v_w) + noise * g(rng)) / bin);
        if (std::abs(q) < 0.5 * bin) continue;  // the removed bin
        DopplerScanFactor::Point pt{h, q};
        pt.bin = bin;
        pts[r].push_back(pt);
      }
    }
    for (int flagged = 0; flagged < 2; ++flagged) {
      for (auto& scan : pts)
        for (auto& pt : scan) pt.zero_bin_removed = flagged == 1;
      std::vector<SlotDopplerFactor::Scan> scans;
      for (std::size_t r = 0; r < 3; ++r) scans.push_back({&pts[r], p_br[r], Vec3::Zero(), Vec3::Zero()});
      const SlotDopplerFactor f(scans, pose.data(), sb.data(), model, loss);
      Eigen::Matrix<double, 6, 1> res;
      Eigen::Matrix<double, 6, 9, Eigen::RowMajor> J;
      Eigen::Matrix<double, 6, 7, Eigen::RowMajor> Jp;
      const double* params[] = {pose.data(), sb.data()};
      double* jac[] = {Jp.data(), J.data()};
      ASSERT_TRUE(f.Evaluate(params, res.data(), jac));
      const Eigen::Matrix<double, 9, 1> step = -J.completeOrthogonalDecomposition().solve(res);
      const double e = (v_w + step.head<3>()).x() / v_w.x() - 1.0;  // along track: a norm adds noise^2
      sum[flagged] += e;
      if (flagged == 0) sum2 += e * e;
    }
  }
  const double plain = sum[0] / slots, corrected = sum[1] / slots;
  const double standard_error = std::sqrt((sum2 / slots - plain * plain) / slots);
  std::cout << "slot speed bias with the zero bin removed: " << 100.0 * plain << " % plain, "
            << 100.0 * corrected << " % with the selection term (standard error " << 100.0 * standard_error
            << " %)\n";
  EXPECT_GT(plain, 4.0 * standard_error);
  EXPECT_LT(std::abs(corrected), 0.6 * plain);
}

TEST(UnaryFactors, JacobiansMatch) {
  std::mt19937 rng(8);
  for (int trial = 0; trial < 5; ++trial) {
    const Block pose = test::randomPose(rng);
    const Block sb = test::randomVector(rng, 9, 0.5);
    const GravityDirectionFactor gravity(Vec3(0.1, -0.05, 1.0).normalized(), 0.05);
    EXPECT_LT(test::jacobianError(gravity, {pose}), kJacobianTol);
    const BodyVelocityFactor velocity(Vec3(0.5, 0.1, -0.1), Mat3::Identity() * 20.0);
    EXPECT_LT(test::jacobianError(velocity, {pose, sb}), kJacobianTol);
    Eigen::Matrix<double, 6, 1> b0;
    b0 << 0.1, 0.2, 0.3, 0.01, 0.02, 0.03;
    const BiasFactor bias(b0, Eigen::Matrix<double, 6, 6>::Identity() * 10.0);
    EXPECT_LT(test::jacobianError(bias, {sb}), kJacobianTol);
    const Block anchor = test::randomPose(rng);
    const GaugeFactor gauge(anchor.x.data(), 0.1, 0.1);
    EXPECT_LT(test::jacobianError(gauge, {pose}), kJacobianTol);
    const HeightFactor height(0.3, 0.2);
    const Block offset = test::randomVector(rng, 1, 0.5);
    EXPECT_LT(test::jacobianError(height, {pose, offset}), kJacobianTol);
    const ScalarWalkFactor walk(0.1, 0.005);
    EXPECT_LT(test::jacobianError(walk, {offset, test::randomVector(rng, 1, 0.5)}), kJacobianTol);
  }
}

// The barometer's row sees the height plus the offset and nothing else of the pose.
TEST(HeightFactor, ResidualIsTheWhitenedHeightError) {
  std::mt19937 rng(4);
  Block pose = test::randomPose(rng);
  const HeightFactor f(1.5, 0.25);
  double r = 0.0;
  double offset = 0.0;
  const double* params[] = {pose.x.data(), &offset};
  pose.x[6] = 2.0;
  ASSERT_TRUE(f.Evaluate(params, &r, nullptr));
  EXPECT_NEAR(r, (2.0 - 1.5) / 0.25, 1e-12);
  pose.x[4] += 3.0;  // x and y
  pose.x[5] -= 1.0;
  ASSERT_TRUE(f.Evaluate(params, &r, nullptr));
  EXPECT_NEAR(r, 2.0, 1e-12);
  offset = -0.5;  // the barometer reads 0.5 m low: a 1.5 m reading is a 2 m height
  ASSERT_TRUE(f.Evaluate(params, &r, nullptr));
  EXPECT_NEAR(r, 0.0, 1e-12);
}

TEST(AccelBiasRateFactor, ZeroOnARampAndJacobiansMatch) {
  std::mt19937 rng(9);
  for (int trial = 0; trial < 5; ++trial) {
    const Block sb_i = test::randomVector(rng, 9, 0.5), rate_i = test::randomVector(rng, 3, 0.01);
    const double dt = 0.1;
    Block sb_j = test::randomVector(rng, 9, 0.5), rate_j = rate_i;
    for (int a = 0; a < 3; ++a) sb_j.x[3 + a] = sb_i.x[3 + a] + rate_i.x[a] * dt;  // on the ramp
    const AccelBiasRateFactor f(dt, 2e-3, 1e-4);
    double r[6];
    const double* params[] = {sb_i.x.data(), rate_i.x.data(), sb_j.x.data(), rate_j.x.data()};
    ASSERT_TRUE(f.Evaluate(params, r, nullptr));
    for (double v : r) EXPECT_NEAR(v, 0.0, 1e-9);
    rate_j.x[1] += 1e-3;  // the rate walked: only the rate rows see it, by 1e-3 / (1e-4 sqrt(dt))
    ASSERT_TRUE(f.Evaluate(params, r, nullptr));
    EXPECT_NEAR(r[4], 1e-3 / (1e-4 * std::sqrt(dt)), 1e-6);
    EXPECT_NEAR(r[1], 0.0, 1e-9);
    EXPECT_LT(test::jacobianError(f, {sb_i, rate_i, sb_j, rate_j}), kJacobianTol);
  }
}

TEST(GravityDirectionFactor, IgnoresYaw) {
  std::mt19937 rng(9);
  const Block pose = test::randomPose(rng);
  const GravityDirectionFactor gravity(poseQuat(pose.x.data()).conjugate() * Vec3::UnitZ(), 0.05);
  std::vector<double> yawed = pose.x;
  Eigen::Map<Eigen::Quaterniond>(yawed.data()) =
      Eigen::AngleAxisd(1.0, Vec3::UnitZ()) * poseQuat(pose.x.data());
  Eigen::Vector3d r;
  const double* p[] = {yawed.data()};
  gravity.Evaluate(p, r.data(), nullptr);
  EXPECT_LT(r.norm(), 1e-12);
  Eigen::Map<Eigen::Quaterniond>(yawed.data()) =
      Eigen::AngleAxisd(0.1, Vec3::UnitX()) * poseQuat(pose.x.data());
  gravity.Evaluate(p, r.data(), nullptr);
  EXPECT_GT(r.norm(), 1.0);  // 0.1 rad of roll is two sigmas
}

TEST(LinearPriorFactor, JacobiansMatchAndZeroAtTheLinearisationPoint) {
  std::mt19937 rng(10);
  const Block pose = test::randomPose(rng), sb = test::randomVector(rng, 9, 0.5);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::MatrixXd J(15, 15);
  for (int i = 0; i < 15; ++i)
    for (int j = 0; j < 15; ++j) J(i, j) = n(rng);
  const LinearPriorFactor prior(J, Eigen::VectorXd::Zero(15), {true, false}, {pose.x, sb.x});
  Eigen::VectorXd r(15);
  const double* p[] = {pose.x.data(), sb.x.data()};
  prior.Evaluate(p, r.data(), nullptr);
  EXPECT_LT(r.norm(), 1e-12);
  std::vector<Block> away = {test::randomPose(rng), test::randomVector(rng, 9, 0.5)};
  EXPECT_LT(test::jacobianError(prior, away), kJacobianTol);
}

TEST(RowLoss, CostAndGradientAreTheLoss) {
  for (RowLoss::Kind kind : {RowLoss::Kind::kHuber, RowLoss::Kind::kCauchy}) {
    RowLoss loss;
    loss.kind = kind;
    loss.scale = 1.3;
    for (double r : {-5.0, -0.7, 0.2, 1.0, 3.0, 10.0}) {
      double f;
      const double rr = loss.apply(r, &f);
      const double s = r * r, c2 = loss.scale * loss.scale;
      const double rho = kind == RowLoss::Kind::kCauchy ? c2 * std::log1p(s / c2)
                                                        : (s <= c2 ? s : 2 * loss.scale * std::abs(r) - c2);
      EXPECT_NEAR(rr * rr, rho, 1e-12);
      // d/dr of rr^2 / 2 = rr * drr/dr must equal rho'(s) r.
      const double h = 1e-6;
      double f1, f2;
      const double numeric =
          (std::pow(loss.apply(r + h, &f1), 2) - std::pow(loss.apply(r - h, &f2), 2)) / (4 * h);
      EXPECT_NEAR(rr * f, numeric, 1e-6);
    }
  }
}

}  // namespace
}  // namespace mrio

// The sliding window on synthetic slots with exact physics: the marginalisation prior adds no
// information along global position and yaw, a window marginalised down to one slot agrees with
// one holding every slot (its newest slot, and with the trail every slot), and a ramping
// accelerometer bias and a constant gyro bias are recovered.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <iostream>
#include <optional>
#include <random>
#include <utility>
#include <vector>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"
#include "mrio/estimators/window/marginalization.h"
#include "mrio/estimators/window/pose_manifold.h"
#include "mrio/estimators/window/sliding_window.h"

namespace mrio {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

/// A tilted body yawing at a varying rate (a constant rate would leave pitch, body-x gyro bias and
/// body-x accel bias indistinguishable: the tilt error settles at b_g / rate), constant world
/// velocity; accelerometer bias ramping, gyro bias constant.
struct Scenario {
  Mat3 R0 = expSO3(Vec3(0.05, -0.03, 0.4));
  Vec3 p0{1.0, 2.0, 0.0}, v0{0.5, 0.1, 0.0};
  Vec3 b_a0{0.08, -0.06, 0.05}, b_a_rate{0.002, 0.001, 0.0}, b_g{0.002, -0.0015, 0.012};
  double imu_dt = 0.005, slot_dt = 0.1, doppler_noise = 0.03;
  double yaw(double t) const { return 0.3 * t + (0.25 / 0.3) * (1.0 - std::cos(0.3 * t)); }
  double yawRate(double t) const { return 0.3 + 0.25 * std::sin(0.3 * t); }
  Mat3 R(double t) const { return Eigen::AngleAxisd(yaw(t), Vec3::UnitZ()).toRotationMatrix() * R0; }
  Vec3 omega(double t) const { return R0.transpose() * Vec3::UnitZ() * yawRate(t); }
  Vec3 v(double) const { return v0; }
  Vec3 p(double t) const { return p0 + v0 * t; }
  Vec3 accelBias(double t) const { return b_a0 + b_a_rate * t; }
  BodyImu imu(double t) const {
    BodyImu s;
    s.t = fromSeconds(t);
    s.accel_b = R(t).transpose() * (-gravityWorld()) + accelBias(t);
    s.gyro_b = omega(t) + b_g;
    return s;
  }
};

Rig sixRadarRig() {
  Rig rig;
  const Vec3 positions[] = {{0.25, 0.05, 0.23}, {0.02, 0.2, 0.23}, {-0.25, 0.0, 0.23},
                            {0.02, -0.2, 0.23}, {0.2, 0.0, 0.3},   {-0.2, 0.0, 0.3}};
  for (const Vec3& p : positions) {
    RadarExtrinsic r;
    r.T_br.p = p;
    rig.radars.push_back(r);
  }
  return rig;
}

class SlotFeeder {
 public:
  SlotFeeder(const Scenario& sc, const Rig& rig, std::uint32_t seed) : sc_(sc), rig_(rig), rng_(seed) {}
  /// Every slot also carries a barometric height: the true height read `offset` too high (the
  /// front end's offset estimate exact), 0.2 m noise.
  void setBarometer(double offset) { baro_offset_ = offset; }
  /// Radar r is mounted turned by phi from its configured rotation (body frame: R_br = Exp(phi) R_br0):
  /// its Doppler comes from the turned directions, the window is handed the configured ones.
  void setRadarRotationError(int r, const Vec3& phi) {
    rotation_error_.resize(rig_.radars.size(), Vec3::Zero());
    rotation_error_[static_cast<std::size_t>(r)] = phi;
  }

  /// Slot k at t = k * slot_dt, its IMU samples since the previous one, guess perturbed from truth
  /// (biases start at zero and are carried over from the window: the window must find them).
  void add(SlidingWindow& w, int k) {
    const double t = k * sc_.slot_dt;
    SlotInput in;
    in.t = fromSeconds(t);
    in.imu = sc_.imu(t);
    std::normal_distribution<double> n(0.0, 1.0);
    in.guess.t = in.t;
    in.guess.q_wb =
        Eigen::Quaterniond(sc_.R(t) * expSO3(Vec3(0.01 * n(rng_), 0.01 * n(rng_), 0.01 * n(rng_))));
    in.guess.p_wb = sc_.p(t) + 0.02 * Vec3(n(rng_), n(rng_), n(rng_));
    in.guess.v_w = sc_.v(t) + 0.02 * Vec3(n(rng_), n(rng_), n(rng_));
    if (!w.empty()) {  // as mrio-window does: biases carried over from the window
      in.guess.accel_bias = w.newest().accel_bias;
      in.guess.gyro_bias = w.newest().gyro_bias;
    }
    if (baro_offset_) {
      in.terms.baro_started = true;
      in.terms.baro_offset = *baro_offset_;
      in.terms.baro_reference_sigma = 0.1;
      in.terms.baro_sigma = 0.2;
      in.terms.baro_z = sc_.p(t).z() + *baro_offset_ + 0.2 * n(rng_);
    }
    const Vec3 v_b = sc_.R(t).transpose() * sc_.v(t);
    for (int r = 0; r < static_cast<int>(rig_.radars.size()); ++r) {
      WindowScan scan;
      scan.radar_id = r;
      scan.omega_m_b = in.imu.gyro_b;
      const Vec3 v_radar = v_b + sc_.omega(t).cross(rig_.radars[static_cast<std::size_t>(r)].T_br.p);
      const Mat3 turn =
          rotation_error_.empty() ? Mat3::Identity() : expSO3(rotation_error_[static_cast<std::size_t>(r)]);
      for (int i = 0; i < 12; ++i) {
        const Vec3 h = Vec3(n(rng_), n(rng_), 0.3 * n(rng_)).normalized();
        scan.points.push_back({h, -(turn * h).dot(v_radar) + sc_.doppler_noise * n(rng_)});
      }
      in.scans.push_back(std::move(scan));
    }
    std::vector<BodyImu> imu;
    if (k > 0)
      for (double s = t - sc_.slot_dt + sc_.imu_dt; s < t + 0.5 * sc_.imu_dt; s += sc_.imu_dt)
        imu.push_back(sc_.imu(s));
    w.addSlot(std::move(in), imu);
  }

 private:
  Scenario sc_;
  Rig rig_;
  std::mt19937 rng_;
  std::optional<double> baro_offset_;
  std::vector<Vec3> rotation_error_;
};

/// Tangent directions [pose 6, speed-bias 9, accel-bias rate 3 if the window has it] of a global
/// translation along axis i and a global yaw (biases and their rate are body-frame: untouched).
Eigen::MatrixXd unobservable(const NavState& s, int dim) {
  Eigen::MatrixXd N = Eigen::MatrixXd::Zero(dim, 4);
  for (int i = 0; i < 3; ++i) N(3 + i, i) = 1.0;
  const Vec3 z = Vec3::UnitZ();
  N.block<3, 1>(0, 3) = s.q_wb.conjugate() * z;
  N.block<3, 1>(3, 3) = z.cross(s.p_wb);
  N.block<3, 1>(6, 3) = z.cross(s.v_w);
  return N;
}

NavState oldestOf(const SlidingWindow& w) {
  NavState s;
  const auto& slot = w.slots().front();
  s.q_wb = poseQuat(slot.pose.data());
  s.p_wb = posePos(slot.pose.data());
  s.v_w = Eigen::Map<const Vec3>(slot.speed_bias.data());
  return s;
}

/// r = A [x_0; x_1; ...] + b over Euclidean blocks: the quadratic marginalisation linearises, exact.
class LinearCost : public ceres::CostFunction {
 public:
  LinearCost(Eigen::MatrixXd A, Eigen::VectorXd b, const std::vector<int>& sizes)
      : A_(std::move(A)), b_(std::move(b)) {
    set_num_residuals(static_cast<int>(A_.rows()));
    *mutable_parameter_block_sizes() = sizes;
  }
  bool Evaluate(double const* const* x, double* r, double** J) const override {
    using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    Eigen::Map<Eigen::VectorXd> res(r, A_.rows());
    res = b_;
    int c = 0;
    for (std::size_t k = 0; k < parameter_block_sizes().size(); ++k) {
      const int n = parameter_block_sizes()[k];
      res += A_.middleCols(c, n) * Eigen::Map<const Eigen::VectorXd>(x[k], n);
      if (J && J[k]) Eigen::Map<RowMajor>(J[k], A_.rows(), n) = A_.middleCols(c, n);
      c += n;
    }
    return true;
  }

 private:
  Eigen::MatrixXd A_;
  Eigen::VectorXd b_;
};

/// Matrices of standard normal entries from a seeded generator.
class RandomMatrices {
 public:
  explicit RandomMatrices(std::uint32_t seed) : rng_(seed) {}
  Eigen::MatrixXd operator()(int rows, int cols) {
    Eigen::MatrixXd A(rows, cols);
    for (int i = 0; i < A.size(); ++i) A.data()[i] = n_(rng_);
    return A;
  }

 private:
  std::mt19937 rng_;
  std::normal_distribution<double> n_{0.0, 1.0};
};

// One removed block (3) and two kept ones (3, 2) with a nullspace, as global position has: shifting
// coordinate 0 of the removed and of the first kept block together changes no residual. The prior is
// the Schur complement, the removed block's gain and step are its conditional minimum, and its
// covariance agrees with the pseudo-inverse of all of H where that is defined by the data alone.
TEST(Marginalization, PriorIsTheSchurComplementAndTheCovarianceThePseudoInverse) {
  RandomMatrices random(7);
  Eigen::MatrixXd A1 = random(4, 6);  // removed (3) and kept 1 (3)
  A1.col(3) = -A1.col(0);
  Eigen::MatrixXd A2 = random(4, 5);  // kept 1 and kept 2 (2)
  A2.col(0).setZero();
  Eigen::MatrixXd A3 = random(3, 3);  // the removed block alone
  A3.col(0).setZero();
  const LinearCost t1(A1, random(4, 1), {3, 3}), t2(A2, random(4, 1), {3, 2}), t3(A3, random(3, 1), {3});
  std::vector<double> x_r{0.1, -0.2, 0.3}, x_k1{1.0, 2.0, -1.0}, x_k2{0.5, -0.5};
  const std::vector<MarginalBlock> blocks{
      {x_r.data(), 3, false}, {x_k1.data(), 3, false}, {x_k2.data(), 2, false}};
  const std::vector<MarginalTerm> terms{{&t1, {0, 1}}, {&t2, {1, 2}}, {&t3, {0}}};
  const MarginalizationResult result = marginalize(blocks, 1, terms);

  // The same quadratic stacked by hand: J dx + r in the layout [removed, kept 1, kept 2].
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(11, 8);
  J.block(0, 0, 4, 6) = A1;
  J.block(4, 3, 4, 5) = A2;
  J.block(8, 0, 3, 3) = A3;
  Eigen::VectorXd x(8), r(11);
  x << Eigen::Map<Eigen::Vector3d>(x_r.data()), Eigen::Map<Eigen::Vector3d>(x_k1.data()),
      Eigen::Map<Eigen::Vector2d>(x_k2.data());
  double* params1[] = {x_r.data(), x_k1.data()};
  double* params2[] = {x_k1.data(), x_k2.data()};
  double* params3[] = {x_r.data()};
  t1.Evaluate(params1, r.data(), nullptr);
  t2.Evaluate(params2, r.data() + 4, nullptr);
  t3.Evaluate(params3, r.data() + 8, nullptr);
  const Eigen::MatrixXd H = J.transpose() * J;
  const Eigen::VectorXd g = J.transpose() * r;
  const Eigen::Matrix3d Hmm_inv = H.topLeftCorner<3, 3>().inverse();
  const Eigen::MatrixXd Hkm = H.bottomLeftCorner(5, 3);
  const Eigen::MatrixXd schur = H.bottomRightCorner(5, 5) - Hkm * Hmm_inv * Hkm.transpose();
  EXPECT_LT((result.information() - schur).norm(), 1e-9 * schur.norm());
  EXPECT_EQ(result.rank, 4) << "the kept half of the shift is unobservable";
  const Eigen::VectorXd schur_gradient = g.tail(5) - Hkm * Hmm_inv * g.head(3);
  EXPECT_LT((result.J.transpose() * result.r0 - schur_gradient).norm(), 1e-9 * schur_gradient.norm());

  const Eigen::VectorXd dx_kept = random(5, 1);
  const Eigen::Vector3d conditional = -Hmm_inv * (g.head(3) + Hkm.transpose() * dx_kept);
  EXPECT_LT((result.removed_step + result.removed_gain * dx_kept - conditional).norm(), 1e-9);

  // Coordinates 1 and 2 of the removed block are orthogonal to the nullspace: there the covariance
  // is the data's, whichever generalised inverse computes it.
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(H);
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(8);
  for (int i = 0; i < 8; ++i)
    if (es.eigenvalues()(i) > 1e-10 * es.eigenvalues().maxCoeff()) inv(i) = 1.0 / es.eigenvalues()(i);
  ASSERT_EQ((inv.array() == 0.0).count(), 1) << "the test's H has exactly the one shift unobservable";
  const Eigen::MatrixXd pinv = es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose();
  ASSERT_EQ(result.marginalized_cov.rows(), 3);
  const Eigen::Matrix2d cov = result.marginalized_cov.bottomRightCorner<2, 2>();
  const Eigen::Matrix2d expected = pinv.block<2, 2>(1, 1);
  EXPECT_LT((cov - expected).norm(), 1e-9 * expected.norm());
  EXPECT_GT(cov.determinant(), 0.0);
}

// The first-slot gauge's position anchor (PositionAnchor): a prior whose only hold on the kept pose's
// position is ten decades weaker than its best-known direction (a long drive without a standstill:
// metres against the gyro bias's 1e-5 rad/s) would lose that position under the eigenvalue floor.
// With the anchor it holds the position at the linearisation point instead, and says exactly what it
// said before about everything else given the position.
TEST(Marginalization, APositionAnchorReplacesAHoldTheFloorWouldDrop) {
  RandomMatrices random(11);
  // Blocks: removed (3), kept pose (ambient 7, tangent [dtheta, dp]), kept Euclidean (2).
  std::vector<double> x_r{0.1, -0.2, 0.3}, x_e{0.5, -0.5};
  std::vector<double> pose(7);
  const Eigen::Quaterniond q(expSO3(Vec3(0.1, -0.2, 0.7)));
  pose = {q.x(), q.y(), q.z(), q.w(), 3.0, -4.0, 0.5};
  // Tangent-space terms lifted to the ambient pose with the manifold's MinusJacobian.
  const Eigen::Matrix<double, 6, 7> lift = PoseManifold::minusJacobian(pose.data());
  const auto onPose = [&](const Eigen::MatrixXd& tangent_cols) {
    return Eigen::MatrixXd(tangent_cols * lift);
  };
  // t1: the removed block against the pose's attitude and the Euclidean block, strongly (1e5).
  Eigen::MatrixXd A1 = 1e5 * random(8, 3 + 6 + 2);
  A1.middleCols(3 + 3, 3).setZero();  // ...but not the position
  Eigen::MatrixXd A1_amb(8, 3 + 7 + 2);
  A1_amb << A1.leftCols(3), onPose(A1.middleCols(3, 6)), A1.rightCols(2);
  // t2: the position, weakly (1e-1) and tied to the attitude: position information 1e-2 against 1e10.
  const Eigen::MatrixXd A2 = 1e-1 * random(3, 6);
  const LinearCost t1(A1_amb, random(8, 1), {3, 7, 2}), t2(onPose(A2), random(3, 1), {7});
  const std::vector<MarginalBlock> blocks{
      {x_r.data(), 3, false}, {pose.data(), 7, true}, {x_e.data(), 2, false}};
  const std::vector<MarginalTerm> terms{{&t1, {0, 1, 2}}, {&t2, {1}}};

  const MarginalizationResult plain = marginalize(blocks, 1, terms, 1e-10);
  EXPECT_LT(plain.rank, 8) << "without the anchor the floor drops the position";
  EXPECT_FALSE(plain.reanchored);

  PositionAnchor anchor;
  anchor.block = 1;
  anchor.sigma = 1e-3;
  const MarginalizationResult held = marginalize(blocks, 1, terms, 1e-10, &anchor);
  EXPECT_TRUE(held.reanchored);
  EXPECT_EQ(held.rank, 8);
  const Eigen::MatrixXd H = held.information();
  // Position: the anchor's 1/sigma^2, and nothing tying it to the other states.
  EXPECT_LT((H.block<3, 3>(3, 3) - 1e6 * Eigen::Matrix3d::Identity()).norm(), 1e-3);
  EXPECT_LT(H.block(3, 0, 3, 3).norm() + H.block(3, 6, 3, 2).norm(), 1e-3);
  // Everything else given the position: the plain Schur complement's, by hand in double precision.
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(11, 3 + 6 + 2);
  J.topRows(8) = A1;
  J.block(8, 3, 3, 6) = A2;
  const Eigen::MatrixXd Hf = J.transpose() * J;
  const Eigen::MatrixXd Hk = Hf.bottomRightCorner(8, 8) - Hf.bottomLeftCorner(8, 3) *
                                                              Hf.topLeftCorner(3, 3).inverse() *
                                                              Hf.topRightCorner(3, 8);
  // Kept tangent order: [dtheta 0-2, dp 3-5, e 6-7]; condition on dp.
  const std::vector<int> other{0, 1, 2, 6, 7};
  Eigen::MatrixXd Hoo(5, 5), Hop(5, 3);
  for (int a = 0; a < 5; ++a) {
    for (int b = 0; b < 5; ++b) Hoo(a, b) = Hk(other[a], other[b]);
    for (int c = 0; c < 3; ++c) Hop(a, c) = Hk(other[a], 3 + c);
  }
  const Eigen::MatrixXd given_position = Hoo - Hop * Hk.block<3, 3>(3, 3).inverse() * Hop.transpose();
  Eigen::MatrixXd Hoo_held(5, 5);
  for (int a = 0; a < 5; ++a)
    for (int b = 0; b < 5; ++b) Hoo_held(a, b) = H(other[a], other[b]);
  EXPECT_LT((Hoo_held - given_position).norm(), 1e-6 * given_position.norm());

  // With a barometer the height is observed: plan_only re-anchors x and y and keeps what the prior
  // says about z (here a strong term on z alone, 1e2: information 1e4).
  Eigen::MatrixXd A3 = Eigen::MatrixXd::Zero(1, 6);
  A3(0, 5) = 1e2;
  const LinearCost t3(onPose(A3), random(1, 1), {7});
  const std::vector<MarginalTerm> with_height{{&t1, {0, 1, 2}}, {&t2, {1}}, {&t3, {1}}};
  PositionAnchor plan = anchor;
  plan.plan_only = true;
  const MarginalizationResult baro = marginalize(blocks, 1, with_height, 1e-10, &plan);
  EXPECT_TRUE(baro.reanchored);
  EXPECT_EQ(baro.rank, 8);
  const Eigen::MatrixXd Hb = baro.information();
  EXPECT_LT((Hb.block<2, 2>(3, 3) - 1e6 * Eigen::Matrix2d::Identity()).norm(), 1e-3);
  EXPECT_NEAR(Hb(5, 5), 1e4, 1.0) << "the height's information stays";

  // A position held well is left alone: the same prior as without the anchor.
  const LinearCost t2_strong(onPose(1e4 * A2), random(3, 1), {7});
  const std::vector<MarginalTerm> strong{{&t1, {0, 1, 2}}, {&t2_strong, {1}}};
  const MarginalizationResult a = marginalize(blocks, 1, strong, 1e-10);
  const MarginalizationResult b = marginalize(blocks, 1, strong, 1e-10, &anchor);
  EXPECT_FALSE(b.reanchored);
  EXPECT_EQ(a.rank, 8);
  EXPECT_LT((a.information() - b.information()).norm(), 1e-12 * a.information().norm());
}

// gauge: oldest_slot holds position and yaw in each solve, so its prior must not hold them too.
TEST(WindowPrior, AddsNoInformationAlongPositionAndYaw) {
  const Scenario sc;
  const Rig rig = sixRadarRig();
  // With and without the accelerometer bias's rate, and with the radar rotations calibrated (six
  // blocks of 3 after the slot's: body-frame, untouched by a global translation or yaw).
  for (const auto& [rate_walk, rotation_sigma] : {std::pair{1e-4, 0.0}, {0.0, 0.0}, {1e-4, 0.05}})
    for (const char* factor : {"compressed", "per_point"}) {
      WindowOptions o;
      o.max_solve_time_s = 10.0;  // iterations, not the machine's load, bound the solves in tests
      o.doppler_factor = factor;
      o.gauge = "oldest_slot";
      o.accel_bias_rate_walk = rate_walk;
      o.radar_rotation_sigma = Vec3::Constant(rotation_sigma);
      SlidingWindow w(o, rig);
      SlotFeeder feed(sc, rig, 1);
      for (int k = 0; k < 4; ++k) feed.add(w, k);
      for (int m = 0; m < 2; ++m) {  // the second prior is built on the first one
        w.marginalizeOldest();
        const Eigen::MatrixXd H = w.prior()->information();
        const NavState oldest = oldestOf(w);
        const int dim = static_cast<int>(H.rows());
        // pose, speed-bias (, bias rate) (, six radar rotations)
        EXPECT_EQ(dim, (rate_walk > 0.0 ? 18 : 15) + (rotation_sigma > 0.0 ? 18 : 0)) << factor;
        const Eigen::MatrixXd N = unobservable(oldest, dim);
        for (int c = 0; c < 4; ++c)
          EXPECT_LT((H * N.col(c)).norm(), 1e-8 * H.norm() * N.col(c).norm())
              << factor << " marginalisation " << m << " direction " << c;
        // Roll is observed (gravity): the test would notice a prior that is simply empty.
        Eigen::VectorXd roll = Eigen::VectorXd::Zero(dim);
        const Vec3 x = Vec3::UnitX();
        roll.segment<3>(0) = oldest.q_wb.conjugate() * x;
        roll.segment<3>(3) = x.cross(oldest.p_wb);
        roll.segment<3>(6) = x.cross(oldest.v_w);
        EXPECT_GT((H * roll).norm(), 1e-3 * H.norm() * roll.norm()) << factor;
        EXPECT_EQ(w.prior()->rank, dim - 4) << factor;  // all but the four unobservable directions
      }
    }
}

// With a barometer each slot also has its offset b_h (one more tangent dimension, last): the heights
// and the offset's start prior observe global height, so the prior holds it, but still nothing along
// plan position or yaw.
TEST(WindowPrior, WithABarometerItHoldsTheHeightButNotPlanPositionOrYaw) {
  const Scenario sc;
  const Rig rig = sixRadarRig();
  WindowOptions o;
  o.max_solve_time_s = 10.0;
  o.gauge = "oldest_slot";
  SlidingWindow w(o, rig);
  SlotFeeder feed(sc, rig, 1);
  feed.setBarometer(0.3);
  for (int k = 0; k < 4; ++k) feed.add(w, k);
  for (int m = 0; m < 2; ++m) {
    w.marginalizeOldest();
    const Eigen::MatrixXd H = w.prior()->information();
    const int dim = static_cast<int>(H.rows());
    ASSERT_EQ(dim, 19) << "pose, speed-bias, bias rate, barometer offset";
    const Eigen::MatrixXd N = unobservable(oldestOf(w), dim);
    for (int c : {0, 1, 3})
      EXPECT_LT((H * N.col(c)).norm(), 1e-8 * H.norm() * N.col(c).norm())
          << "marginalisation " << m << " direction " << c;
    EXPECT_GT(N.col(2).dot(H * N.col(2)), 1.0) << "height, marginalisation " << m;
    EXPECT_EQ(w.prior()->rank, dim - 3);
  }
}

// gauge: first_slot anchors the first slot and the prior carries the anchor: full rank, with
// information along position and yaw that the nullspace test above shows the data never adds.
TEST(WindowPrior, CarriesTheFirstSlotAnchor) {
  const Scenario sc;
  const Rig rig = sixRadarRig();
  for (const double rate_walk : {1e-4, 0.0}) {
    WindowOptions o;
    o.max_solve_time_s = 10.0;
    o.gauge = "first_slot";
    o.accel_bias_rate_walk = rate_walk;
    SlidingWindow w(o, rig);
    SlotFeeder feed(sc, rig, 1);
    for (int k = 0; k < 4; ++k) feed.add(w, k);
    for (int m = 0; m < 2; ++m) {
      w.marginalizeOldest();
      const Eigen::MatrixXd H = w.prior()->information();
      EXPECT_EQ(w.prior()->rank, rate_walk > 0.0 ? 18 : 15) << "marginalisation " << m;
      const Eigen::MatrixXd N = unobservable(oldestOf(w), static_cast<int>(H.rows()));
      for (int c = 0; c < 4; ++c)
        EXPECT_GT(N.col(c).dot(H * N.col(c)), 1e3 * N.col(c).squaredNorm())
            << "marginalisation " << m << " direction " << c;
    }
  }
}

NavState solvedNewest(const Scenario& sc, const WindowOptions& o, int slots) {
  const Rig rig = sixRadarRig();
  SlidingWindow w(o, rig);
  SlotFeeder feed(sc, rig, 2);
  for (int k = 0; k < slots; ++k) {
    feed.add(w, k);
    w.update();
  }
  w.solve();
  return w.newest();
}

TEST(SlidingWindow, OneSlotWindowAgreesWithTheFullWindow) {
  WindowOptions full;
  full.window_s = 50.0;  // longer than the run: nothing is marginalised
  full.solve_every_slots = 1;
  full.max_iterations = 20;
  full.max_solve_time_s = 1.0;
  WindowOptions one = full;
  one.window_s = 1e-3;  // marginalise down to a single slot after every solve
  const int slots = 20;
  Scenario sc;
  sc.b_g.z() = 0.001;  // 2 s cannot resolve a larger yaw-rate bias (see the next test)
  const NavState a = solvedNewest(sc, full, slots), b = solvedNewest(sc, one, slots);
  const double t = (slots - 1) * sc.slot_dt;
  // Marginalisation is exact for a linear problem; what differs is linearisation (FEJ) only.
  EXPECT_LT((a.p_wb - b.p_wb).norm(), 0.01);
  EXPECT_LT((a.v_w - b.v_w).norm(), 0.005);
  EXPECT_LT(a.q_wb.angularDistance(b.q_wb), 2e-3);
  EXPECT_LT((a.accel_bias - b.accel_bias).norm(), 0.01);
  // And both are right: 3 cm/s Doppler noise on 72 points per slot.
  for (const NavState* s : {&a, &b}) {
    EXPECT_LT((s->v_w - sc.v(t)).norm(), 0.02);
    EXPECT_LT(s->q_wb.angularDistance(Eigen::Quaterniond(sc.R(t))), 0.01);
  }
}

// Every slot's output of a window that keeps its slots waiting (output_lag_s) after marginalising
// them, flushed at the end.
std::vector<NavState> allOutputs(const Scenario& sc, const WindowOptions& o, int slots,
                                 const Vec3& radar0_turn = Vec3::Zero()) {
  const Rig rig = sixRadarRig();
  SlidingWindow w(o, rig);
  SlotFeeder feed(sc, rig, 2);
  feed.setRadarRotationError(0, radar0_turn);
  std::vector<NavState> out;
  const auto take = [&](std::vector<SmoothedSlot>&& smoothed) {
    for (SmoothedSlot& s : smoothed) out.push_back(s.output.state);
  };
  for (int k = 0; k < slots; ++k) {
    feed.add(w, k);
    take(w.update());
  }
  take(w.flush());
  return out;
}

// The trail's back-substitution (a Rauch-Tung-Striebel pass through the conditionals the
// marginalisation left) turns the one-slot window into the full smoother for every slot, not just
// the newest; handed out as they leave, the early slots carry only what was known then.
TEST(SlidingWindow, TheTrailSmoothsEverySlotAsTheFullWindowDoes) {
  // Also with radar 0 turned by 2 deg and the rotations calibrated: the trail's conditionals then
  // follow the rotations' later estimates too.
  for (const double rotation_sigma : {0.0, 0.05}) {
    WindowOptions full;
    full.window_s = 50.0;
    full.solve_every_slots = 1;
    full.max_iterations = 20;
    full.max_solve_time_s = 1.0;
    full.output_blend_s = 0.0;
    full.radar_rotation_sigma = Vec3::Constant(rotation_sigma);
    WindowOptions trail = full;
    trail.window_s = 1e-3;
    trail.output_lag_s = 50.0;  // every slot waits for the end
    WindowOptions no_trail = trail;
    no_trail.output_lag_s = 0.0;
    const int slots = 20;
    Scenario sc;
    sc.b_g.z() = 0.001;
    const Vec3 turn = rotation_sigma > 0.0 ? Vec3(0.0, -0.035, 0.0) : Vec3::Zero();
    const std::vector<NavState> a = allOutputs(sc, full, slots, turn), b = allOutputs(sc, trail, slots, turn),
                                c = allOutputs(sc, no_trail, slots, turn);
    ASSERT_EQ(a.size(), static_cast<std::size_t>(slots));
    ASSERT_EQ(b.size(), a.size());
    ASSERT_EQ(c.size(), a.size());
    double trail_p = 0.0, trail_v = 0.0, trail_ba = 0.0, lag0_v = 0.0, lag0_ba = 0.0;
    for (std::size_t k = 0; k < a.size(); ++k) {
      ASSERT_EQ(a[k].t, b[k].t);
      ASSERT_EQ(a[k].t, c[k].t);
      trail_p = std::max(trail_p, (a[k].p_wb - b[k].p_wb).norm());
      trail_v = std::max(trail_v, (a[k].v_w - b[k].v_w).norm());
      trail_ba = std::max(trail_ba, (a[k].accel_bias - b[k].accel_bias).norm());
      EXPECT_LT(a[k].q_wb.angularDistance(b[k].q_wb), 2e-3) << k;
      lag0_v = std::max(lag0_v, (a[k].v_w - c[k].v_w).norm());
      lag0_ba = std::max(lag0_ba, (a[k].accel_bias - c[k].accel_bias).norm());
    }
    std::cout << "radar_rotation_sigma " << rotation_sigma
              << ": largest difference to the full window, trail / no trail: velocity " << trail_v << " / "
              << lag0_v << " m/s, accel bias " << trail_ba << " / " << lag0_ba << " m/s^2; trail position "
              << trail_p << " m\n";
    // Measured: 7e-5 m, 1.6e-4 m/s, 2.3e-4 m/s^2 (linearisation is all that differs); the bounds are
    // ~10x that. A gain of the wrong sign, or one left out, leaves the slots where the no-trail run has
    // them: 0.011 m/s and 0.044 m/s^2 off, as only the slots up to their own told.
    EXPECT_LT(trail_p, 1e-3) << rotation_sigma;
    EXPECT_LT(trail_v, 2e-3) << rotation_sigma;
    EXPECT_LT(trail_ba, 3e-3) << rotation_sigma;
    EXPECT_GT(lag0_ba, 0.01) << rotation_sigma;
  }
}

// Radar 0 pitched by 2 deg and radar 3 yawed by 1.5 deg from their configured rotations: the
// calibrated window finds both against the other radars, and its velocity is closer to the truth
// than with the extrinsics taken as exact.
TEST(SlidingWindow, RecoversTurnedRadarsRotations) {
  const Scenario sc;
  const Rig rig = sixRadarRig();
  const Vec3 turn0(0.0, -0.035, 0.0), turn3(0.0, 0.0, 0.026);
  double velocity_rms[2] = {0.0, 0.0};
  for (int calibrated = 0; calibrated < 2; ++calibrated) {
    WindowOptions o;
    o.max_solve_time_s = 10.0;
    o.output_lag_s = 0.0;
    o.radar_rotation_sigma = Vec3::Constant(calibrated ? 0.05 : 0.0);
    SlidingWindow w(o, rig);
    SlotFeeder feed(sc, rig, 4);
    feed.setRadarRotationError(0, turn0);
    feed.setRadarRotationError(3, turn3);
    const int slots = 300;  // 30 s, 1.5 turns
    double sum = 0.0;
    int count = 0;
    const auto take = [&](std::vector<SmoothedSlot>&& out) {
      for (const SmoothedSlot& s : out) {
        const double t = toSeconds(s.output.state.t);
        if (t < 5.0) continue;
        sum += (s.output.state.v_w - sc.v(t)).squaredNorm();
        ++count;
      }
    };
    for (int k = 0; k < slots; ++k) {
      feed.add(w, k);
      take(w.update());
    }
    take(w.flush());
    ASSERT_GT(count, 200);
    velocity_rms[calibrated] = std::sqrt(sum / count);
    if (!calibrated) {
      EXPECT_EQ(w.radarRotation(0).norm(), 0.0);
      continue;
    }
    // All radars turned together look like a turned body, which only the gyro and gravity tell apart
    // from a tilt and an accelerometer bias (measured here: ~0.25 deg off in common, sigma 1.2 deg);
    // each radar against the others is what the Doppler rows fix.
    Vec3 common = Vec3::Zero();
    std::vector<Vec3> error;
    for (std::size_t r = 0; r < rig.radars.size(); ++r) {
      error.push_back(w.radarRotation(r) - (r == 0 ? turn0 : r == 3 ? turn3 : Vec3::Zero()));
      common += error.back() / static_cast<double>(rig.radars.size());
    }
    for (std::size_t r = 0; r < rig.radars.size(); ++r) {
      std::cout << "radar " << r << " rotation error [deg] " << (error[r] / kRadPerDeg).transpose()
                << ", against the others' " << ((error[r] - common) / kRadPerDeg).transpose() << ", sigma "
                << (w.radarRotationSigma(r) / kRadPerDeg).transpose() << "\n";
      // Measured at most 0.4 deg against the others; 2 and 1.5 deg uncalibrated, 4 and 3 with the sign
      // of the rotation's rows flipped.
      EXPECT_LT((error[r] - common).norm(), 0.01) << r << ": " << w.radarRotation(r).transpose();
      // The reported sigma covers the error and says the data told more than the start prior.
      EXPECT_LT(error[r].norm(), 4.0 * w.radarRotationSigma(r).norm()) << r;
      EXPECT_LT(w.radarRotationSigma(r).maxCoeff(), 0.05) << r;
    }
  }
  std::cout << "velocity RMS after 5 s: extrinsics as configured " << velocity_rms[0] << " m/s, calibrated "
            << velocity_rms[1] << " m/s\n";
  EXPECT_LT(velocity_rms[1], velocity_rms[0]);
}

TEST(SlidingWindow, RecoversRampingAccelBiasAndGyroBias) {
  const Scenario sc;
  const Rig rig = sixRadarRig();
  WindowOptions o;
  o.max_solve_time_s = 10.0;  // iterations, not the machine's load, bound the solves in tests
  o.ahrs_tilt_sigma = 0.0;    // no AHRS: tilt and bias are told apart by the turning alone
  o.output_lag_s = 0.0;       // the window's own estimate as each slot leaves it
  SlidingWindow w(o, rig);
  SlotFeeder feed(sc, rig, 3);
  // 90 s, 4.5 turns: converged solves take longer from this cold start than capped ones did (30 s).
  const int slots = 900;
  std::vector<SmoothedSlot> out;
  for (int k = 0; k < slots; ++k) {
    feed.add(w, k);
    for (SmoothedSlot& s : w.update()) out.push_back(std::move(s));
  }
  ASSERT_GT(out.size(), 200u);
  const NavState& last = out.back().output.state;
  const double t = toSeconds(last.t);
  // Started from zero biases (0.15 m/s^2 and 1.2e-2 rad/s off, 4.2e-3 of it horizontal). Accel bias
  // and the horizontal gyro bias are seen through gravity as the yaw rate varies: measured 1.4e-3
  // m/s^2 (the ramp is what the bias-rate state models; 6e-3 without it, which this bound rejects)
  // and 8.4e-5 rad/s at 87 s; a sign error or a dropped bias term leaves them where they started.
  // (With solves capped at 6 iterations, before session 13, 30 s gave 5e-4 and 4e-5; converged, 30 s
  // give 2.6e-4 rad/s, falling as ~1/t. On the 20 simulated runs, which start on a standstill, the
  // bias errors after the first minute did not change.)
  EXPECT_LT((last.accel_bias - sc.accelBias(t)).norm(), 2e-3) << last.accel_bias.transpose();
  // The ramp itself (measured within 1e-4 m/s^2/s per axis of the scenario's).
  const Eigen::Map<const Vec3> rate(w.slots().front().accel_bias_rate.data());
  EXPECT_LT((rate - sc.b_a_rate).norm(), 5e-4) << rate.transpose();
  EXPECT_LT((last.gyro_bias - sc.b_g).head<2>().norm(), 1.5e-4) << last.gyro_bias.transpose();
  // The yaw-rate bias only through the Doppler lever arms (0.2 m, 3 cm/s noise): 30 s resolve it
  // to ~2e-3 rad/s (1 sigma) by that argument, from 1.2e-2 at the start (measured here 1.3e-3 at 87
  // s; 4.4e-3 at 30 s, and 3e-5 there with solves capped at 6 iterations); standstills do better in
  // real runs.
  EXPECT_LT(std::abs(last.gyro_bias.z() - sc.b_g.z()), 6e-3) << last.gyro_bias.transpose();
  const Vec3 up_est = last.q_wb.conjugate() * Vec3::UnitZ(), up_true = sc.R(t).transpose() * Vec3::UnitZ();
  EXPECT_LT((up_est - up_true).norm(), 0.005);  // tilt: what the accel bias would corrupt
  EXPECT_TRUE(last.q_wb.coeffs().allFinite());
}

// Per axis of the radar's own frame: calibrating only the pitch (about the radar's y) finds a pitched
// radar whose y is body -x (mounted facing left), and holds a yawed one at its configured rotation.
// With the axes taken in the body frame instead, the first would be read as a roll and not be found.
TEST(SlidingWindow, CalibratesOnlyTheRadarAxesItIsGiven) {
  const Scenario sc;
  Rig rig = sixRadarRig();
  rig.radars[0].T_br.q = Eigen::Quaterniond(Eigen::AngleAxisd(kPi / 2, Vec3::UnitZ()));
  const Vec3 pitch0 = rig.radars[0].T_br.R() * Vec3(0.0, -0.035, 0.0), yaw3(0.0, 0.0, 0.026);
  WindowOptions o;
  o.max_solve_time_s = 10.0;
  o.output_lag_s = 0.0;
  o.radar_rotation_sigma = Vec3(0.0, 0.05, 0.0);
  SlidingWindow w(o, rig);
  SlotFeeder feed(sc, rig, 5);
  feed.setRadarRotationError(0, pitch0);
  feed.setRadarRotationError(3, yaw3);
  for (int k = 0; k < 300; ++k) {
    feed.add(w, k);
    w.update();
  }
  w.flush();
  std::cout << "pitch-only calibration [deg]: radar 0 " << (w.radarRotation(0) / kRadPerDeg).transpose()
            << " (truth " << (pitch0 / kRadPerDeg).transpose() << "), radar 3 "
            << (w.radarRotation(3) / kRadPerDeg).transpose() << "\n";
  // Measured 0.37 deg off (the six pitches' common part is weakly observed, as in the test above);
  // 2 deg if the axis were taken in the body frame.
  EXPECT_LT((w.radarRotation(0) - pitch0).norm(), 0.01);
  EXPECT_LT(std::abs(w.radarRotation(3).z()), 1e-4);  // its yaw is held (measured 8e-6); 0.026 is its error
}

// Adds the slot `in` of a rig at rest: every radar sees 12 static points (Doppler noise
// `doppler_sigma` only), and unless it is the first, the 20 IMU samples (200 Hz) since the last slot.
template <class ImuAt>
void addRestingSlot(SlidingWindow& w, const Rig& rig, SlotInput in, bool with_imu, const ImuAt& imuAt,
                    double doppler_sigma, std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  for (int r = 0; r < static_cast<int>(rig.radars.size()); ++r) {
    WindowScan scan;
    scan.radar_id = r;
    scan.omega_m_b = in.imu.gyro_b;
    for (int i = 0; i < 12; ++i) {
      const Vec3 h = Vec3(n(rng), n(rng), 0.3 * n(rng)).normalized();
      scan.points.push_back({h, doppler_sigma * n(rng)});
    }
    in.scans.push_back(std::move(scan));
  }
  std::vector<BodyImu> imu;
  const double t = toSeconds(in.t);
  if (with_imu)
    for (int j = 1; j <= 20; ++j) imu.push_back(imuAt(t - 0.1 + j * 0.005));
  w.addSlot(std::move(in), imu);
  w.update();
}

// At rest the gyro reads its bias. A robot still rolling to a stop is quiet (no turn) before it is
// static (its specific force settled, zero velocity taken), and as in the front end its quiet slots
// calibrate the gyro once the quiet outlasts them by the lookahead (0.6 s) and a zero velocity has
// been taken. Here 4 s at rest, quiet from the start, static only in the last 0.5 s: the bias is
// found to 1e-6 rad/s (measured) from a 1.2e-2 start. Counting only static slots (quiet = is_static,
// as before session 10) none of them has 0.6 s of standstill after it: the yaw-rate bias stays at
// 1.16e-2 (the radars' lever arms barely see it in 4 s), the horizontal ones 6e-4 and 2e-4.
TEST(SlidingWindow, QuietSlotsCalibrateTheGyroBeforeTheStandstillSettles) {
  const Rig rig = sixRadarRig();
  const Mat3 R = expSO3(Vec3(0.05, -0.03, 0.4));
  const Vec3 b_a(0.08, -0.06, 0.05), b_g(0.002, -0.0015, 0.012);
  const auto imuAt = [&](double t) {
    BodyImu s;
    s.t = fromSeconds(t);
    s.accel_b = R.transpose() * (-gravityWorld()) + b_a;
    s.gyro_b = b_g;
    return s;
  };
  const auto run = [&](bool quiet_before_static) {
    WindowOptions o;
    o.max_solve_time_s = 10.0;
    SlidingWindow w(o, rig);
    std::mt19937 rng(5);
    const int slots = 40;
    for (int k = 0; k < slots; ++k) {
      const double t = k * 0.1;
      SlotInput in;
      in.t = fromSeconds(t);
      in.imu = imuAt(t);
      in.guess.t = in.t;
      in.guess.q_wb = Eigen::Quaterniond(R);
      in.guess.p_wb = Vec3(1.0, 2.0, 0.0);
      if (!w.empty()) in.guess.gyro_bias = w.newest().gyro_bias;
      in.is_static = k >= slots - 5;
      in.terms.quiet = quiet_before_static || in.is_static;
      addRestingSlot(w, rig, std::move(in), k > 0, imuAt, 0.03, rng);
    }
    return Vec3(w.newest().gyro_bias - b_g);
  };
  const Vec3 quiet = run(true), static_only = run(false);
  std::cout << "gyro bias error: quiet slots " << quiet.transpose() << " rad/s; static slots only "
            << static_only.transpose() << " rad/s\n";
  EXPECT_LT(quiet.norm(), 2e-4);
  EXPECT_GT(static_only.norm(), 5.0 * quiet.norm());
}

// A recording that starts with the robot at rest: its standstill began before the window's first
// slot, and the front end says how long before (SlotTerms::standstill_age_s). The settling time
// then does not hold back the first slots' gyro samples, as it does not in the front end: over
// 1.4 s of slots 8 calibrate instead of 1, and the yaw-rate bias comes out sqrt(8) times closer
// (RMS over 40 noise draws; measured ratio 3.0, sqrt(8) = 2.8 expected). Taking the age as zero
// leaves one slot, with the wrong sign none: both fail the ratio.
TEST(SlidingWindow, AStandstillThatBeganBeforeTheFirstSlotCalibratesFromItsStart) {
  const Rig rig = sixRadarRig();
  const Vec3 b_g(0.002, -0.0015, 0.012);
  const auto run = [&](double age_s, unsigned seed) {
    WindowOptions o;
    o.max_solve_time_s = 10.0;
    SlidingWindow w(o, rig);
    std::mt19937 rng(seed);
    std::normal_distribution<double> n(0.0, 1.0);
    const auto imuAt = [&](double t) {
      BodyImu s;
      s.t = fromSeconds(t);
      s.accel_b = -gravityWorld();
      s.gyro_b = b_g + 0.002 * Vec3(n(rng), n(rng), n(rng));
      return s;
    };
    for (int k = 0; k < 15; ++k) {
      const double t = k * 0.1;
      SlotInput in;
      in.t = fromSeconds(t);
      in.imu = imuAt(t);
      in.guess.t = in.t;
      if (!w.empty()) in.guess.gyro_bias = w.newest().gyro_bias;
      in.is_static = true;
      in.terms.quiet = true;
      in.terms.standstill_age_s = age_s + t;
      addRestingSlot(w, rig, std::move(in), k > 0, imuAt, 0.0, rng);
    }
    w.solve();
    return w.newest().gyro_bias.z() - b_g.z();
  };
  double sq_from_start = 0.0, sq_from_first_slot = 0.0;
  for (unsigned seed = 1; seed <= 40; ++seed) {
    sq_from_start += std::pow(run(2.0, seed), 2);
    sq_from_first_slot += std::pow(run(0.0, seed), 2);
  }
  const double ratio = std::sqrt(sq_from_first_slot / sq_from_start);
  std::cout << "yaw-rate bias RMS: standstill from before the first slot " << std::sqrt(sq_from_start / 40)
            << " rad/s, from the first slot " << std::sqrt(sq_from_first_slot / 40) << " rad/s (ratio "
            << ratio << ")\n";
  EXPECT_GT(ratio, 1.8);
}

}  // namespace
}  // namespace mrio

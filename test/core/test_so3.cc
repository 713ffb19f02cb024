// SO(3) helpers: exp/log, the right Jacobian against numeric differences, attitude from gravity and
// the ZYX Euler conventions of conventions.h (REP-103).
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"

namespace mrio {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

// Rotation vectors over all scales: tiny (series branches), small, large, close to pi.
std::vector<Vec3> testVectors() {
  std::vector<Vec3> out = {Vec3(1e-12, -2e-12, 5e-13), Vec3(3e-8, 1e-8, -2e-8),    Vec3(4e-7, -3e-7, 2e-7),
                           Vec3(2e-6, 1e-6, -1e-6),    Vec3(0.1, -0.2, 0.05),      Vec3(0.0, 0.0, 1.5),
                           Vec3(1.0, 1.0, -1.0),       Vec3(0.0, M_PI - 1e-4, 0.0)};
  std::mt19937 rng(3);
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_real_distribution<double> angle(0.0, M_PI - 1e-3);
  for (int i = 0; i < 50; ++i) out.push_back(Vec3(n01(rng), n01(rng), n01(rng)).normalized() * angle(rng));
  return out;
}

TEST(So3, ExpLogRoundTrip) {
  for (const Vec3& phi : testVectors()) {
    const Vec3 back = logQuat(expQuat(phi));
    EXPECT_LT((back - phi).norm(), 1e-12 + 1e-12 * phi.norm()) << phi.transpose();
    EXPECT_LT((logSO3(expSO3(phi)) - phi).norm(), 1e-9) << phi.transpose();
    EXPECT_NEAR(expQuat(phi).norm(), 1.0, 1e-15);
  }
}

// expSO3 is the rotation by |phi| about phi / |phi| (Rodrigues), the active, right-handed one.
TEST(So3, ExpMatchesAngleAxis) {
  for (const Vec3& phi : testVectors()) {
    if (phi.norm() < 1e-9) continue;
    const Mat3 expected = Eigen::AngleAxisd(phi.norm(), phi.normalized()).toRotationMatrix();
    EXPECT_LT((expSO3(phi) - expected).norm(), 1e-14) << phi.transpose();
  }
  // Counter-clockwise: a quarter turn about z takes x to y.
  EXPECT_LT((expSO3(Vec3(0.0, 0.0, M_PI / 2.0)) * Vec3::UnitX() - Vec3::UnitY()).norm(), 1e-15);
  EXPECT_EQ(expSO3(Vec3::Zero()), Mat3::Identity());
}

// log returns the short rotation: angle in [0, pi], the same for q and -q, and a rotation by more
// than pi comes back as the equivalent one the other way round.
TEST(So3, LogIsTheShortRotation) {
  const Vec3 axis = Vec3(1.0, -2.0, 0.5).normalized();
  const Eigen::Quaterniond q = expQuat(0.7 * axis);
  EXPECT_LT((logQuat(q) - logQuat(Eigen::Quaterniond(-q.coeffs()))).norm(), 1e-14);
  const Vec3 long_way = 1.5 * M_PI * axis;
  EXPECT_LT((logQuat(expQuat(long_way)) - (-0.5 * M_PI) * axis).norm(), 1e-12);
  for (const Vec3& phi : testVectors()) EXPECT_LE(logQuat(expQuat(phi)).norm(), M_PI + 1e-12);
  // Non-unit input is normalised first.
  Eigen::Quaterniond scaled = q;
  scaled.coeffs() *= 3.0;
  EXPECT_LT((logQuat(scaled) - 0.7 * axis).norm(), 1e-14);
}

// Right Jacobian, by definition Exp(phi + d) = Exp(phi) Exp(Jr(phi) d) to first order: column i by
// central differences of Log(Exp(phi)^T Exp(phi +- h e_i)) / 2h with h = 1e-5 (truncation ~h^2 = 1e-10,
// round-off ~1e-16 / h = 1e-11). 1e-8 then separates it from the left Jacobian (its transpose), which
// differs by ~|phi| for the larger vectors, and from a dropped second-order term (~|phi|^2 / 6).
TEST(So3, RightJacobianMatchesNumericDifferences) {
  const double h = 1e-5;
  for (const Vec3& phi : testVectors()) {
    Mat3 numeric;
    for (int i = 0; i < 3; ++i) {
      const Vec3 d = h * Vec3::Unit(i);
      const Vec3 plus = logQuat(expQuat(phi).conjugate() * expQuat(phi + d));
      const Vec3 minus = logQuat(expQuat(phi).conjugate() * expQuat(phi - d));
      numeric.col(i) = (plus - minus) / (2.0 * h);
    }
    EXPECT_LT((rightJacobianSO3(phi) - numeric).norm(), 1e-8) << phi.transpose();
    EXPECT_LT((rightJacobianInvSO3(phi) * rightJacobianSO3(phi) - Mat3::Identity()).norm(), 1e-10)
        << phi.transpose();
  }
  // Continuous across the small-angle branch at |phi| = 1e-6: the two sides differ by the change of
  // the linear term, 0.5 |d phi| ~ 1e-15 here, plus the closed form's cancellation error (~1e-10).
  const Vec3 axis = Vec3(0.3, -0.4, 0.5).normalized();
  EXPECT_LT((rightJacobianSO3((1e-6 - 1e-15) * axis) - rightJacobianSO3((1e-6 + 1e-15) * axis)).norm(), 1e-9);
  EXPECT_LT((rightJacobianInvSO3((1e-6 - 1e-15) * axis) - rightJacobianInvSO3((1e-6 + 1e-15) * axis)).norm(),
            1e-9);
}

// Specific force at rest is +g along world z seen in the body: f_b = R_wb^T (0, 0, g). The attitude
// from it has the same roll and pitch, yaw 0, and maps f_b back to straight up; the magnitude of f
// does not matter (an accelerometer scale error or offset along z).
TEST(So3, AttitudeFromGravity) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> yaw(-M_PI, M_PI);
  for (double roll = -80.0; roll <= 80.0; roll += 20.0) {
    for (double pitch = -80.0; pitch <= 80.0; pitch += 20.0) {
      const Mat3 R = rotationFromRpy(roll * kRadPerDeg, pitch * kRadPerDeg, yaw(rng));
      const Vec3 f = 1.01 * (R.transpose() * -gravityWorld());
      const Mat3 R_est = attitudeFromGravity(f).toRotationMatrix();
      EXPECT_NEAR(rollOf(R_est), roll * kRadPerDeg, 1e-12) << roll << " " << pitch;
      EXPECT_NEAR(pitchOf(R_est), pitch * kRadPerDeg, 1e-12) << roll << " " << pitch;
      EXPECT_NEAR(yawOf(R_est), 0.0, 1e-12) << roll << " " << pitch;
      EXPECT_LT((R_est * f.normalized() - Vec3::UnitZ()).norm(), 1e-12) << roll << " " << pitch;
    }
  }
  // Level: identity. Upside down (a flight controller mounted 180 deg about x): roll pi.
  EXPECT_LT(attitudeFromGravity(Vec3(0.0, 0.0, kGravity)).angularDistance(Eigen::Quaterniond::Identity()),
            1e-15);
  const Mat3 flipped = attitudeFromGravity(Vec3(0.0, 0.0, -kGravity)).toRotationMatrix();
  EXPECT_LT((flipped * Vec3(0.0, 0.0, -1.0) - Vec3::UnitZ()).norm(), 1e-12);
  EXPECT_NEAR(std::abs(rollOf(flipped)), M_PI, 1e-12);
  // Nose down (positive pitch, REP-103): the specific force leans backwards, f_x = -g sin(pitch) < 0.
  const Vec3 f_nose_down = rotationFromRpy(0.0, 0.3, 0.0).transpose() * -gravityWorld();
  EXPECT_LT(f_nose_down.x(), 0.0);
  EXPECT_NEAR(pitchOf(attitudeFromGravity(f_nose_down).toRotationMatrix()), 0.3, 1e-12);
}

// rotationFromRpy is R = Rz(yaw) Ry(pitch) Rx(roll); rollOf / pitchOf / yawOf invert it for
// |pitch| < pi/2, checked against the explicit ZYX matrix entries.
TEST(So3, EulerRoundTripAndConventions) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> full(-M_PI + 1e-9, M_PI),
      half(-M_PI / 2.0 + 1e-3, M_PI / 2.0 - 1e-3);
  for (int i = 0; i < 200; ++i) {
    const double r = full(rng), p = half(rng), y = full(rng);
    const Mat3 R = rotationFromRpy(r, p, y);
    EXPECT_NEAR(rollOf(R), r, 1e-9);
    EXPECT_NEAR(pitchOf(R), p, 1e-9);
    EXPECT_NEAR(yawOf(R), y, 1e-9);
    EXPECT_NEAR(yawOf(Eigen::Quaterniond(R)), y, 1e-9);
    EXPECT_NEAR(R(0, 0), std::cos(y) * std::cos(p), 1e-15);
    EXPECT_NEAR(R(1, 0), std::sin(y) * std::cos(p), 1e-15);
    EXPECT_NEAR(R(2, 0), -std::sin(p), 1e-15);
    EXPECT_NEAR(R(2, 1), std::cos(p) * std::sin(r), 1e-15);
    EXPECT_NEAR(R(2, 2), std::cos(p) * std::cos(r), 1e-15);
  }
  // REP-103: positive yaw turns the nose left (x -> y), positive pitch puts the nose down, positive
  // roll lifts the left side (y -> z).
  EXPECT_LT((rotationFromRpy(0.0, 0.0, M_PI / 2.0) * Vec3::UnitX() - Vec3::UnitY()).norm(), 1e-15);
  EXPECT_LT((rotationFromRpy(0.0, M_PI / 2.0, 0.0) * Vec3::UnitX() - (-Vec3::UnitZ())).norm(), 1e-15);
  EXPECT_LT((rotationFromRpy(M_PI / 2.0, 0.0, 0.0) * Vec3::UnitY() - Vec3::UnitZ()).norm(), 1e-15);
  // Yaw is read about world z even when pitched and rolled.
  EXPECT_NEAR(yawOf(rotationFromRpy(0.4, -0.6, 2.5)), 2.5, 1e-12);
}

// x-RIO's yaw measurement needs d yaw / d dtheta for the right perturbation, at any attitude
// (on a 12 deg ramp the body z is not the world's).
TEST(So3, YawJacobianMatchesNumericDifferences) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Matrix3d R = rotationFromRpy(0.6 * u(rng), 0.6 * u(rng), 3.0 * u(rng));
    const Eigen::RowVector3d J = yawJacobian(R);
    for (int k = 0; k < 3; ++k) {
      const double h = 1e-6;
      const Eigen::Vector3d d = h * Eigen::Vector3d::Unit(k);
      const double numeric =
          wrapAngle(yawOf(Eigen::Matrix3d(R * expSO3(d))) - yawOf(Eigen::Matrix3d(R * expSO3(-d)))) /
          (2.0 * h);
      EXPECT_NEAR(J(k), numeric, 1e-7) << "trial " << trial << " axis " << k;
    }
  }
  // Level: only a turn about z moves the yaw, one for one.
  EXPECT_LT((yawJacobian(Eigen::Matrix3d::Identity()) - Eigen::RowVector3d(0, 0, 1)).norm(), 1e-15);
}

TEST(So3, WrapAngleAndSkew) {
  EXPECT_DOUBLE_EQ(wrapAngle(0.0), 0.0);
  EXPECT_NEAR(wrapAngle(M_PI), M_PI, 1e-15);
  EXPECT_NEAR(wrapAngle(-M_PI), M_PI, 1e-15);  // (-pi, pi]
  EXPECT_NEAR(wrapAngle(3.0 * M_PI), M_PI, 1e-12);
  EXPECT_NEAR(wrapAngle(-1.5 * M_PI), 0.5 * M_PI, 1e-12);
  EXPECT_NEAR(wrapAngle(2.0 * M_PI + 0.1), 0.1, 1e-12);
  EXPECT_NEAR(wrapAngle(-0.1), -0.1, 1e-15);
  EXPECT_NEAR(wrapAngle(1000.0), 1000.0 - 159.0 * 2.0 * M_PI, 1e-9);
  EXPECT_NEAR(wrapAngle(-1000.0), -1000.0 + 159.0 * 2.0 * M_PI, 1e-9);
  for (double a = -20.0; a < 20.0; a += 0.37) {
    const double w = wrapAngle(a);
    EXPECT_GT(w, -M_PI);
    EXPECT_LE(w, M_PI);
    EXPECT_NEAR(std::remainder(w - a, 2.0 * M_PI), 0.0, 1e-12);
  }
  const Vec3 a(0.3, -1.2, 2.0), b(-0.7, 0.4, 1.1);
  EXPECT_LT((skew(a) * b - a.cross(b)).norm(), 1e-15);
  EXPECT_EQ(skew(a).transpose(), -skew(a));
}

}  // namespace
}  // namespace mrio

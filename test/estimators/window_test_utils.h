#pragma once
// Helpers for the window smoother tests: random states and a numeric-difference check of a cost
// function's Jacobians in the tangent space (pose blocks perturbed through PoseManifold::Plus).
#include <ceres/cost_function.h>
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <random>
#include <vector>

#include "mrio/core/so3.h"
#include "mrio/estimators/window/pose_manifold.h"

namespace mrio::test {

struct Block {
  std::vector<double> x;
  bool is_pose;
};

inline Block randomPose(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  const Eigen::Quaterniond q = expQuat(Eigen::Vector3d(n(rng), n(rng), n(rng)));
  return {{q.x(), q.y(), q.z(), q.w(), 3 * n(rng), 3 * n(rng), n(rng)}, true};
}

inline Block randomVector(std::mt19937& rng, int size, double scale) {
  std::normal_distribution<double> n(0.0, scale);
  Block b{std::vector<double>(static_cast<std::size_t>(size)), false};
  for (double& v : b.x) v = n(rng);
  return b;
}

/// Largest |analytic - numeric| over all tangent Jacobian entries, relative to max(1, |numeric|).
inline double jacobianError(const ceres::CostFunction& cost, const std::vector<Block>& blocks,
                            double step = 1e-6) {
  const int rows = cost.num_residuals();
  std::vector<const double*> params;
  for (const Block& b : blocks) params.push_back(b.x.data());
  std::vector<std::vector<double>> J_amb(blocks.size());
  std::vector<double*> J_ptr;
  for (std::size_t k = 0; k < blocks.size(); ++k) {
    J_amb[k].assign(static_cast<std::size_t>(rows) * blocks[k].x.size(), 0.0);
    J_ptr.push_back(J_amb[k].data());
  }
  Eigen::VectorXd r(rows);
  EXPECT_TRUE(cost.Evaluate(params.data(), r.data(), J_ptr.data()));
  const PoseManifold manifold;
  double worst = 0.0;
  for (std::size_t k = 0; k < blocks.size(); ++k) {
    const int ambient = static_cast<int>(blocks[k].x.size());
    const int tangent = blocks[k].is_pose ? 6 : ambient;
    const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> Ja(
        J_amb[k].data(), rows, ambient);
    Eigen::MatrixXd J_analytic = blocks[k].is_pose
                                     ? Eigen::MatrixXd(Ja * PoseManifold::plusJacobian(blocks[k].x.data()))
                                     : Eigen::MatrixXd(Ja);
    for (int d = 0; d < tangent; ++d) {
      std::vector<Eigen::VectorXd> rs;
      for (double sign : {1.0, -1.0}) {
        std::vector<double> x = blocks[k].x;
        if (blocks[k].is_pose) {
          Eigen::VectorXd delta = Eigen::VectorXd::Zero(6);
          delta(d) = sign * step;
          manifold.Plus(blocks[k].x.data(), delta.data(), x.data());
        } else {
          x[static_cast<std::size_t>(d)] += sign * step;
        }
        std::vector<const double*> p = params;
        p[k] = x.data();
        Eigen::VectorXd rr(rows);
        EXPECT_TRUE(cost.Evaluate(p.data(), rr.data(), nullptr));
        rs.push_back(rr);
      }
      const Eigen::VectorXd numeric = (rs[0] - rs[1]) / (2 * step);
      for (int i = 0; i < rows; ++i)
        worst =
            std::max(worst, std::abs(J_analytic(i, d) - numeric(i)) / std::max(1.0, std::abs(numeric(i))));
    }
  }
  return worst;
}

}  // namespace mrio::test

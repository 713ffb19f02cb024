#pragma once
// Marginalisation by Schur complement. The factors touching the blocks to remove are linearised
// at the current estimates, the removed blocks are eliminated, and what remains becomes a linear
// prior on the kept blocks in square-root form, with eigenvalues below a threshold clamped to zero
// so it stays positive semi-definite and adds nothing along directions nothing observed.
#include <ceres/cost_function.h>

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "mrio/estimators/window/factors.h"

namespace mrio {

struct MarginalBlock {
  const double* values = nullptr;
  int ambient_size = 0;
  bool is_pose = false;  ///< PoseManifold tangent; else Euclidean
  int tangentSize() const { return is_pose ? 6 : ambient_size; }
};

struct MarginalTerm {
  const ceres::CostFunction* cost = nullptr;
  std::vector<int> blocks;  ///< indices into the block list, in the cost function's order
};

struct MarginalizationResult {
  Eigen::MatrixXd J;   ///< square-root information of the prior (rank x kept tangent)
  Eigen::VectorXd r0;  ///< prior residual at the linearisation point
  std::vector<bool> is_pose;
  std::vector<std::vector<double>> x0;  ///< linearisation point of each kept block
  /// Covariance of the removed blocks: a generalised inverse of the information, equal to its
  /// pseudo-inverse along directions orthogonal to the unobservable ones (global position, yaw).
  Eigen::MatrixXd marginalized_cov;
  /// The removed blocks given the kept ones, for smoothing them later (a Rauch-Tung-Striebel step):
  /// their tangent step from their linearisation point is removed_step + removed_gain * (the kept
  /// blocks' tangent step from x0), the Gauss-Newton minimum of the eliminated terms.
  Eigen::MatrixXd removed_gain;  ///< removed tangent x kept tangent
  Eigen::VectorXd removed_step;  ///< removed tangent
  int rank = 0;
  bool reanchored = false;  ///< PositionAnchor acted
  /// The prior as a cost function over the kept blocks (in their order).
  std::unique_ptr<LinearPriorFactor> makeFactor() const;
  Eigen::MatrixXd information() const { return J.transpose() * J; }
};

/// The first-slot gauge's hold on position (gauge: first_slot). After a long drive without a
/// standstill the run's first slot holds the newest slots' position only to metres (heading
/// uncertainty times distance), while the prior knows the gyro bias to 1e-5 rad/s: the eigenvalue
/// floor then takes the position out of the prior, the solves lose their gauge and turn the heading
/// by tens of degrees at once. So when the kept pose's position is held worse than `max_sigma`, or
/// by directions the floor would take out, the prior lets go of where the kept slot is
/// relative to the first one (a global translation of the kept states is marginalised out; all else
/// it says stays, heading and biases with their correlations) and holds the kept pose's position at
/// its linearisation point with `sigma` instead: re-anchoring.
struct PositionAnchor {
  int block = -1;          ///< the kept pose block (index into the block list); -1: none
  double max_sigma = 4.0;  ///< [m] <= 0: only the floor test
  double sigma = 1e-3;     ///< [m] the new anchor
  /// The plan position only: with a barometer the height is observed, not a gauge direction, and
  /// re-anchoring it would throw the barometer's information away.
  bool plan_only = false;
};

/// Pseudo-inverse of a symmetric positive semi-definite matrix: eigenvalues below relative_eps times
/// the largest are taken as zero, as the prior's square root takes them.
Eigen::MatrixXd pseudoInverse(const Eigen::MatrixXd& H, double relative_eps);

/// Eliminates blocks [0, num_marginalized) and returns the prior on the others.
/// `relative_eps`: eigenvalues below relative_eps * the largest are treated as zero.
/// With `anchor`, re-anchors the kept pose's position when its hold has worn thin (PositionAnchor).
MarginalizationResult marginalize(const std::vector<MarginalBlock>& blocks, int num_marginalized,
                                  const std::vector<MarginalTerm>& terms, double relative_eps = 1e-10,
                                  const PositionAnchor* anchor = nullptr);

}  // namespace mrio

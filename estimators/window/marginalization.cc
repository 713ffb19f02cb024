#include "mrio/estimators/window/marginalization.h"

#include <Eigen/Eigenvalues>
#include <stdexcept>

#include "mrio/estimators/window/pose_manifold.h"

namespace mrio {

namespace {
using RowMajorMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Pseudo-inverse of a symmetric positive semi-definite matrix.
Eigen::MatrixXd pseudoInverse(const Eigen::MatrixXd& H, double relative_eps) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (H + H.transpose()));
  const Eigen::VectorXd& l = es.eigenvalues();
  const double eps = relative_eps * std::max(l.maxCoeff(), 0.0);
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(l.size());
  for (int i = 0; i < l.size(); ++i)
    if (l(i) > eps && l(i) > 0.0) inv(i) = 1.0 / l(i);
  return es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose();
}
}  // namespace

std::unique_ptr<LinearPriorFactor> MarginalizationResult::makeFactor() const {
  return std::make_unique<LinearPriorFactor>(J, r0, is_pose, x0);
}

MarginalizationResult marginalize(const std::vector<MarginalBlock>& blocks, int num_marginalized,
                                  const std::vector<MarginalTerm>& terms, double relative_eps) {
  if (num_marginalized <= 0 || num_marginalized >= static_cast<int>(blocks.size()))
    throw std::invalid_argument("marginalize: need at least one block to remove and one to keep");
  std::vector<int> offset;
  int n = 0;
  for (const MarginalBlock& b : blocks) {
    offset.push_back(n);
    n += b.tangentSize();
  }
  const int m = offset[static_cast<std::size_t>(num_marginalized)];

  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n);
  for (const MarginalTerm& term : terms) {
    const int rows = term.cost->num_residuals();
    const std::size_t nb = term.blocks.size();
    std::vector<const double*> params(nb);
    std::vector<RowMajorMatrix> J_amb(nb);
    std::vector<double*> J_ptr(nb);
    for (std::size_t k = 0; k < nb; ++k) {
      const MarginalBlock& b = blocks[static_cast<std::size_t>(term.blocks[k])];
      params[k] = b.values;
      J_amb[k].resize(rows, b.ambient_size);
      J_ptr[k] = J_amb[k].data();
    }
    Eigen::VectorXd r(rows);
    if (!term.cost->Evaluate(params.data(), r.data(), J_ptr.data()))
      throw std::runtime_error("marginalize: a cost function failed to evaluate");
    // Tangent Jacobian of the whole term, in the global tangent layout.
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(rows, n);
    for (std::size_t k = 0; k < nb; ++k) {
      const int bi = term.blocks[k];
      const MarginalBlock& b = blocks[static_cast<std::size_t>(bi)];
      if (b.is_pose) {
        J.middleCols(offset[static_cast<std::size_t>(bi)], 6) +=
            J_amb[k] * PoseManifold::plusJacobian(b.values);
      } else {
        J.middleCols(offset[static_cast<std::size_t>(bi)], b.ambient_size) += J_amb[k];
      }
    }
    H.noalias() += J.transpose() * J;
    g.noalias() += J.transpose() * r;
  }

  const int k = n - m;
  // The removed blocks are fully determined given the kept ones (the IMU factor ties them), so
  // their block is positive definite; an LDLT keeps the precision a clamped eigen-inverse loses
  // across the 1e10 spread of position, velocity and bias information.
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(H.topLeftCorner(m, m));
  const Eigen::MatrixXd Hmm_inv = ldlt.info() == Eigen::Success && ldlt.isPositive()
                                      ? Eigen::MatrixXd(ldlt.solve(Eigen::MatrixXd::Identity(m, m)))
                                      : pseudoInverse(H.topLeftCorner(m, m), relative_eps);
  const Eigen::MatrixXd Hrm = H.bottomLeftCorner(k, m);
  Eigen::MatrixXd Hp = H.bottomRightCorner(k, k) - Hrm * Hmm_inv * Hrm.transpose();
  const Eigen::VectorXd gp = g.tail(k) - Hrm * Hmm_inv * g.head(m);

  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (Hp + Hp.transpose()));
  const Eigen::VectorXd& l = es.eigenvalues();
  const double eps = relative_eps * std::max(l.maxCoeff(), 0.0);
  std::vector<int> keep;
  for (int i = 0; i < k; ++i)
    if (l(i) > eps && l(i) > 0.0) keep.push_back(i);

  MarginalizationResult out;
  out.rank = static_cast<int>(keep.size());
  out.J.resize(out.rank, k);
  out.r0.resize(out.rank);
  for (int row = 0; row < out.rank; ++row) {
    const int i = keep[static_cast<std::size_t>(row)];
    const double s = std::sqrt(l(i));
    out.J.row(row) = s * es.eigenvectors().col(i).transpose();
    out.r0(row) = es.eigenvectors().col(i).dot(gp) / s;
  }
  for (std::size_t b = static_cast<std::size_t>(num_marginalized); b < blocks.size(); ++b) {
    out.is_pose.push_back(blocks[b].is_pose);
    out.x0.emplace_back(blocks[b].values, blocks[b].values + blocks[b].ambient_size);
  }
  out.removed_gain = -Hmm_inv * Hrm.transpose();
  out.removed_step = -Hmm_inv * g.head(m);
  // The removed blocks' covariance by the block inverse of H, with the prior's own pseudo-inverse
  // for the kept part: a generalised inverse of H, so it equals H's pseudo-inverse along every
  // direction orthogonal to the unobservable ones (the biases are), without a second
  // eigendecomposition of all of H.
  Eigen::MatrixXd Hp_pinv = Eigen::MatrixXd::Zero(k, k);
  for (int i : keep)
    Hp_pinv.noalias() += es.eigenvectors().col(i) * es.eigenvectors().col(i).transpose() / l(i);
  out.marginalized_cov = Hmm_inv + out.removed_gain * Hp_pinv * out.removed_gain.transpose();
  return out;
}

}  // namespace mrio

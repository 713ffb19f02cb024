#include "mrio/estimators/window/marginalization.h"

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <cmath>
#include <stdexcept>

#include "mrio/estimators/window/pose_manifold.h"

namespace mrio {

namespace {
using RowMajorMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using EigenSolver = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>;
EigenSolver eigenOf(const Eigen::MatrixXd& H) { return EigenSolver(0.5 * (H + H.transpose())); }

/// J with J^T J = H and r0 with J^T r0 = g, and H's pseudo-inverse, over the directions H holds:
/// eigenvalues below relative_eps times the largest are taken as zero, so the prior stays positive
/// semi-definite and adds nothing along directions nothing observed. (Scaling H to a unit diagonal
/// first would keep weakly held directions, but it also lifts the rounding noise of the truly
/// unobservable ones above the floor; the first-slot gauge re-anchors instead: PositionAnchor.)
struct SquareRoot {
  Eigen::MatrixXd J;
  Eigen::VectorXd r0;
  Eigen::MatrixXd pinv;
  int rank = 0;
};

SquareRoot squareRoot(const EigenSolver& es, const Eigen::VectorXd& g, double relative_eps) {
  const int n = static_cast<int>(es.eigenvalues().size());
  const Eigen::VectorXd& l = es.eigenvalues();
  SquareRoot out;
  const double eps = relative_eps * std::max(l.maxCoeff(), 0.0);
  std::vector<int> keep;
  for (int i = 0; i < n; ++i)
    if (l(i) > eps && l(i) > 0.0) keep.push_back(i);
  out.rank = static_cast<int>(keep.size());
  out.J.resize(out.rank, n);
  out.r0.resize(out.rank);
  out.pinv = Eigen::MatrixXd::Zero(n, n);
  for (int row = 0; row < out.rank; ++row) {
    const int i = keep[static_cast<std::size_t>(row)];
    const double s = std::sqrt(l(i));
    const auto v = es.eigenvectors().col(i);
    out.J.row(row) = s * v.transpose();
    out.r0(row) = v.dot(g) / s;
    out.pinv.noalias() += v * v.transpose() / l(i);
  }
  return out;
}

/// Whether the prior (eigen-decomposed) holds the position at tangent offset `po` worse than the
/// anchor allows.
bool positionWorn(const EigenSolver& es, int po, double relative_eps, const PositionAnchor& a) {
  const Eigen::VectorXd& l = es.eigenvalues();
  const double lmax = std::max(l.maxCoeff(), 0.0), floor = relative_eps * lmax;
  const int axes = a.plan_only ? 2 : 3;
  double var = 0.0;
  for (int i = 0; i < l.size(); ++i) {
    const double along = es.eigenvectors().col(i).segment(po, axes).squaredNorm();
    if (along < 1e-4) continue;
    if (!(l(i) > floor)) return true;  // the floor would take it out
    var = std::max(var, along / l(i));
  }
  return a.max_sigma > 0.0 && var > a.max_sigma * a.max_sigma;
}

/// Re-anchors H, g (PositionAnchor): marginalises a free translation of the kept states out (only
/// the pose's position moves under one) and holds the position at the linearisation point (the
/// plan position only, with plan_only).
void reanchorPosition(Eigen::MatrixXd* H, Eigen::VectorXd* g, int po, const PositionAnchor& a) {
  const int axes = a.plan_only ? 2 : 3;
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(H->rows(), axes);
  G.middleRows(po, axes).setIdentity();
  const Eigen::MatrixXd HG = *H * G;
  const Eigen::MatrixXd M_inv =
      Eigen::MatrixXd(G.transpose() * HG).completeOrthogonalDecomposition().pseudoInverse();
  *g -= HG * (M_inv * (G.transpose() * *g));
  *H -= HG * M_inv * HG.transpose();
  for (int c = 0; c < axes; ++c) (*H)(po + c, po + c) += 1.0 / (a.sigma * a.sigma);  // residual zero at x0
}
}  // namespace

std::unique_ptr<LinearPriorFactor> MarginalizationResult::makeFactor() const {
  return std::make_unique<LinearPriorFactor>(J, r0, is_pose, x0);
}

Eigen::MatrixXd pseudoInverse(const Eigen::MatrixXd& H, double relative_eps) {
  return squareRoot(eigenOf(H), Eigen::VectorXd::Zero(H.rows()), relative_eps).pinv;
}

MarginalizationResult marginalize(const std::vector<MarginalBlock>& blocks, int num_marginalized,
                                  const std::vector<MarginalTerm>& terms, double relative_eps,
                                  const PositionAnchor* anchor) {
  if (anchor && (anchor->block < num_marginalized || anchor->block >= static_cast<int>(blocks.size()) ||
                 !blocks[static_cast<std::size_t>(anchor->block)].is_pose || !(anchor->sigma > 0.0)))
    throw std::invalid_argument("marginalize: the position anchor needs a kept pose block and sigma > 0");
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
  Eigen::VectorXd gp = g.tail(k) - Hrm * Hmm_inv * g.head(m);

  MarginalizationResult out;
  EigenSolver es = eigenOf(Hp);
  if (anchor) {
    const int po = offset[static_cast<std::size_t>(anchor->block)] - m + 3;  // pose tangent [dtheta, dp]
    if (positionWorn(es, po, relative_eps, *anchor)) {
      reanchorPosition(&Hp, &gp, po, *anchor);
      es = eigenOf(Hp);
      out.reanchored = true;
    }
  }
  SquareRoot sr = squareRoot(es, gp, relative_eps);
  out.rank = sr.rank;
  out.J = std::move(sr.J);
  out.r0 = std::move(sr.r0);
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
  const Eigen::MatrixXd& Hp_pinv = sr.pinv;
  out.marginalized_cov = Hmm_inv + out.removed_gain * Hp_pinv * out.removed_gain.transpose();
  return out;
}

}  // namespace mrio

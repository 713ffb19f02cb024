#include "mrio/estimators/window/factors.h"

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"
#include "mrio/estimators/common/doppler_bins.h"
#include "mrio/estimators/window/pose_manifold.h"

namespace mrio {

namespace {
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
template <int Rows>
using TangentJacobian = Eigen::Matrix<double, Rows, PoseManifold::kTangent>;

/// Writes the ambient (row-major, rows x 7) Jacobian of a pose block from its tangent one.
template <typename Derived>
void liftPoseJacobian(const Eigen::MatrixBase<Derived>& J_tangent, const double* pose, double* out) {
  const int rows = static_cast<int>(J_tangent.rows());
  Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, kPoseSize, Eigen::RowMajor>>{out, rows, kPoseSize} =
      J_tangent * PoseManifold::minusJacobian(pose);
}
}  // namespace

// ---------------------------------------------------------------- robust rows

double RowLoss::apply(double r, double* jacobian_factor) const {
  const double s = r * r;
  if (kind == Kind::kNone || s < 1e-300) {
    *jacobian_factor = 1.0;
    return r;
  }
  const double c2 = scale * scale;
  double rho, drho;
  if (kind == Kind::kHuber) {
    if (s <= c2) {
      *jacobian_factor = 1.0;
      return r;
    }
    const double root = std::sqrt(s);
    rho = 2.0 * scale * root - c2;
    drho = scale / root;
  } else {
    rho = c2 * std::log1p(s / c2);
    drho = 1.0 / (1.0 + s / c2);
  }
  *jacobian_factor = drho * std::sqrt(s / rho);
  return std::copysign(std::sqrt(rho), r);
}

double RowLoss::weight(double r) const {
  const double s = r * r, c2 = scale * scale;
  if (kind == Kind::kNone || s <= (kind == Kind::kHuber ? c2 : 0.0)) return 1.0;
  return kind == Kind::kHuber ? scale / std::abs(r) : 1.0 / (1.0 + s / c2);
}

RowLoss::Kind rowLossFromString(const std::string& name) {
  if (name == "none") return RowLoss::Kind::kNone;
  if (name == "huber") return RowLoss::Kind::kHuber;
  if (name == "cauchy") return RowLoss::Kind::kCauchy;
  throw std::invalid_argument("unknown robust loss '" + name + "' (none, huber, cauchy)");
}

// ---------------------------------------------------------------- IMU

ImuFactor::ImuFactor(const ImuPreintegration& preintegration, bool accel_bias_walk_rows)
    : pre_(preintegration) {
  Eigen::Matrix<double, 15, 15> cov = Eigen::Matrix<double, 15, 15>::Zero();
  cov.topLeftCorner<9, 9>() = pre_.covariance();
  const double dt = pre_.dt();
  const ImuNoise& n = pre_.noise();
  cov.block<3, 3>(9, 9) = Mat3::Identity() * n.accel_bias_walk * n.accel_bias_walk * dt;
  cov.block<3, 3>(12, 12) = Mat3::Identity() * n.gyro_bias_walk * n.gyro_bias_walk * dt;
  // One IMU step leaves dp exactly correlated with dv (rank 6 of 9): a floor far below any real
  // noise keeps the information finite for slots only one sample apart (after an IMU gap).
  cov.diagonal().array() += 1e-9 * cov.diagonal().maxCoeff() + 1e-15;
  const Eigen::Matrix<double, 15, 15> info = cov.inverse();
  // L^T with L L^T = info: ||L^T r||^2 = r^T info r.
  sqrt_info_ =
      Eigen::LLT<Eigen::Matrix<double, 15, 15>>(0.5 * (info + info.transpose())).matrixL().transpose();
  // The covariance is block diagonal (preintegration, accel walk, gyro walk), so is its square-root
  // information: the accel-walk rows can be dropped alone.
  if (!accel_bias_walk_rows) sqrt_info_.middleRows<3>(9).setZero();
}

AccelBiasRateFactor::AccelBiasRateFactor(double dt, double bias_walk, double rate_walk)
    : dt_(dt),
      inv_sigma_b_(1.0 / (bias_walk * std::sqrt(dt))),
      inv_sigma_r_(1.0 / (rate_walk * std::sqrt(dt))) {}

bool AccelBiasRateFactor::Evaluate(double const* const* parameters, double* residuals,
                                   double** jacobians) const {
  const Eigen::Map<const Vec3> ba_i(parameters[0] + 3), rate_i(parameters[1]), ba_j(parameters[2] + 3),
      rate_j(parameters[3]);
  Eigen::Map<Eigen::Matrix<double, 6, 1>> r(residuals);
  r.head<3>() = (ba_j - ba_i - rate_i * dt_) * inv_sigma_b_;
  r.tail<3>() = (rate_j - rate_i) * inv_sigma_r_;
  if (!jacobians) return true;
  using SpeedBiasJ = Eigen::Matrix<double, 6, kSpeedBiasSize, Eigen::RowMajor>;
  using RateJ = Eigen::Matrix<double, 6, 3, Eigen::RowMajor>;
  if (jacobians[0]) {
    Eigen::Map<SpeedBiasJ> J(jacobians[0]);
    J.setZero();
    J.block<3, 3>(0, 3) = -Mat3::Identity() * inv_sigma_b_;
  }
  if (jacobians[1]) {
    Eigen::Map<RateJ> J(jacobians[1]);
    J.topRows<3>() = -Mat3::Identity() * dt_ * inv_sigma_b_;
    J.bottomRows<3>() = -Mat3::Identity() * inv_sigma_r_;
  }
  if (jacobians[2]) {
    Eigen::Map<SpeedBiasJ> J(jacobians[2]);
    J.setZero();
    J.block<3, 3>(0, 3) = Mat3::Identity() * inv_sigma_b_;
  }
  if (jacobians[3]) {
    Eigen::Map<RateJ> J(jacobians[3]);
    J.topRows<3>().setZero();
    J.bottomRows<3>() = Mat3::Identity() * inv_sigma_r_;
  }
  return true;
}

bool ImuFactor::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const Mat3 R_i = poseQuat(parameters[0]).toRotationMatrix();
  const Vec3 p_i = posePos(parameters[0]);
  const Eigen::Map<const Vec3> v_i(parameters[1]), ba_i(parameters[1] + 3), bg_i(parameters[1] + 6);
  const Mat3 R_j = poseQuat(parameters[2]).toRotationMatrix();
  const Vec3 p_j = posePos(parameters[2]);
  const Eigen::Map<const Vec3> v_j(parameters[3]), ba_j(parameters[3] + 3), bg_j(parameters[3] + 6);

  const double dt = pre_.dt();
  const Vec3 g = gravityWorld();
  const Vec3 dbg = bg_i - pre_.gyroBias();
  const Mat3 E = pre_.dR().transpose() * R_i.transpose() * R_j;  // before the bias correction
  const Mat3 dR_corr = pre_.correctedDR(bg_i);
  const Vec3 r_theta = logSO3(dR_corr.transpose() * R_i.transpose() * R_j);
  const Vec3 dv_w = v_j - v_i - g * dt;
  const Vec3 dp_w = p_j - p_i - v_i * dt - 0.5 * g * dt * dt;
  const Vec3 dv_b = R_i.transpose() * dv_w;
  const Vec3 dp_b = R_i.transpose() * dp_w;

  Eigen::Matrix<double, 15, 1> r;
  r.segment<3>(0) = r_theta;
  r.segment<3>(3) = dv_b - pre_.correctedDv(ba_i, bg_i);
  r.segment<3>(6) = dp_b - pre_.correctedDp(ba_i, bg_i);
  r.segment<3>(9) = ba_j - ba_i;
  r.segment<3>(12) = bg_j - bg_i;
  Eigen::Map<Eigen::Matrix<double, 15, 1>>{residuals} = sqrt_info_ * r;
  if (!jacobians) return true;

  const Mat3 Jr_inv = rightJacobianInvSO3(r_theta);
  if (jacobians[0]) {
    TangentJacobian<15> J = TangentJacobian<15>::Zero();
    J.block<3, 3>(0, 0) = -Jr_inv * R_j.transpose() * R_i;
    J.block<3, 3>(3, 0) = skew(dv_b);
    J.block<3, 3>(6, 0) = skew(dp_b);
    J.block<3, 3>(6, 3) = -R_i.transpose();
    liftPoseJacobian(sqrt_info_ * J, parameters[0], jacobians[0]);
  }
  if (jacobians[1]) {
    Eigen::Matrix<double, 15, 9> J = Eigen::Matrix<double, 15, 9>::Zero();
    J.block<3, 3>(0, 6) = -Jr_inv * E.transpose() * rightJacobianSO3(-pre_.dR_dbg() * dbg) * pre_.dR_dbg();
    J.block<3, 3>(3, 0) = -R_i.transpose();
    J.block<3, 3>(3, 3) = -pre_.dv_dba();
    J.block<3, 3>(3, 6) = -pre_.dv_dbg();
    J.block<3, 3>(6, 0) = -R_i.transpose() * dt;
    J.block<3, 3>(6, 3) = -pre_.dp_dba();
    J.block<3, 3>(6, 6) = -pre_.dp_dbg();
    J.block<3, 3>(9, 3) = -Mat3::Identity();
    J.block<3, 3>(12, 6) = -Mat3::Identity();
    Eigen::Map<Eigen::Matrix<double, 15, 9, Eigen::RowMajor>>{jacobians[1]} = sqrt_info_ * J;
  }
  if (jacobians[2]) {
    TangentJacobian<15> J = TangentJacobian<15>::Zero();
    J.block<3, 3>(0, 0) = Jr_inv;
    J.block<3, 3>(6, 3) = R_i.transpose();
    liftPoseJacobian(sqrt_info_ * J, parameters[2], jacobians[2]);
  }
  if (jacobians[3]) {
    Eigen::Matrix<double, 15, 9> J = Eigen::Matrix<double, 15, 9>::Zero();
    J.block<3, 3>(3, 0) = R_i.transpose();
    J.block<3, 3>(9, 3) = Mat3::Identity();
    J.block<3, 3>(12, 6) = Mat3::Identity();
    Eigen::Map<Eigen::Matrix<double, 15, 9, Eigen::RowMajor>>{jacobians[3]} = sqrt_info_ * J;
  }
  return true;
}

// ---------------------------------------------------------------- Doppler

DopplerScanFactor::DopplerScanFactor(std::vector<Point> points, const Vec3& p_br, const Vec3& omega_m_b,
                                     const Vec3& velocity_offset_b, double sigma, const RowLoss& loss,
                                     bool calibrated)
    : points_(std::move(points)),
      p_br_(p_br),
      omega_m_b_(omega_m_b),
      velocity_offset_b_(velocity_offset_b),
      inv_sigma_(1.0 / sigma),
      loss_(loss),
      calibrated_(calibrated) {
  const Vec3 lever_velocity = omega_m_b.cross(p_br);
  // Calibrated, the directions move with the rotation: Evaluate turns them first.
  if (!calibrated_) {
    offset_.reserve(points_.size());
    h_cross_p_.reserve(points_.size());
    for (const Point& pt : points_) {
      offset_.push_back(pt.doppler + pt.h_b.dot(velocity_offset_b + lever_velocity));
      h_cross_p_.push_back(pt.h_b.cross(p_br));
    }
  }
  set_num_residuals(static_cast<int>(points_.size()));
  mutable_parameter_block_sizes()->assign({kPoseSize, kSpeedBiasSize});
  if (calibrated_) mutable_parameter_block_sizes()->push_back(3);
}

bool DopplerScanFactor::Evaluate(double const* const* parameters, double* residuals,
                                 double** jacobians) const {
  const Mat3 R = poseQuat(parameters[0]).toRotationMatrix();
  const Eigen::Map<const Vec3> v_w(parameters[1]), b_g(parameters[1] + 6);
  const Vec3 u = R.transpose() * v_w;
  const int n = static_cast<int>(points_.size());
  // With the rotation calibrated every direction turns by Exp(phi); Exp(phi + e) = Exp(J_l e) Exp(phi).
  Mat3 R_cal = Mat3::Identity(), J_l = Mat3::Identity();
  if (calibrated_) {
    const Eigen::Map<const Vec3> phi(parameters[2]);
    R_cal = expSO3(phi);
    J_l = rightJacobianSO3(-phi);
  }
  const Vec3 lever_velocity = omega_m_b_.cross(p_br_);
  const Vec3 v_radar = u + velocity_offset_b_ + (omega_m_b_ - b_g).cross(p_br_);
  Eigen::Matrix<double, Eigen::Dynamic, PoseManifold::kTangent> J_pose;
  if (jacobians && jacobians[0]) J_pose.setZero(n, PoseManifold::kTangent);
  for (int k = 0; k < n; ++k) {
    Vec3 h = points_[k].h_b, h_cross_p;
    double offset;
    if (calibrated_) {
      h = R_cal * h;
      h_cross_p = h.cross(p_br_);
      offset = points_[k].doppler + h.dot(velocity_offset_b_ + lever_velocity);
    } else {
      h_cross_p = h_cross_p_[k];
      offset = offset_[k];
    }
    const double r = (offset + h.dot(u) + b_g.dot(h_cross_p)) * inv_sigma_;
    double w;
    residuals[k] = loss_.apply(r, &w);
    if (!jacobians) continue;
    const double s = w * inv_sigma_;
    // d(h.u)/dtheta = h^T [u]x = (u x h)^T... with u(theta) = Exp(-theta) R^T v: du = u x dtheta.
    if (jacobians[0]) J_pose.row(k).head<3>() = s * h.cross(u).transpose();
    if (jacobians[1]) {
      Eigen::Map<Eigen::Matrix<double, 1, kSpeedBiasSize>> row(jacobians[1] + k * kSpeedBiasSize);
      row.setZero();
      row.head<3>() = s * (R * h).transpose();
      row.tail<3>() = s * h_cross_p.transpose();
    }
    // dh = (J_l e) x h: d(h . v)/de = (h x v)^T J_l.
    if (calibrated_ && jacobians[2])
      Eigen::Map<Eigen::RowVector3d>(jacobians[2] + 3 * k) = s * h.cross(v_radar).transpose() * J_l;
  }
  if (jacobians && jacobians[0]) liftPoseJacobian(J_pose, parameters[0], jacobians[0]);
  return true;
}

namespace {
/// Rows of ||U x + d||^2 = x^T info x + 2 g^T x + const from the eigenvectors of info (N x N), the
/// directions below 1e-12 of its largest eigenvalue left out: calls emit(row of U, entry of d).
template <int N, class Emit>
void squareRootRows(const Eigen::Matrix<double, N, N>& info, const Eigen::Matrix<double, N, 1>& g,
                    Emit&& emit) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, N, N>> es(info);
  const double floor = 1e-12 * std::max(es.eigenvalues().maxCoeff(), 0.0);
  for (int i = 0; i < N; ++i) {
    const double l = es.eigenvalues()(i);
    if (!(l > floor && l > 0.0)) continue;
    const double s = std::sqrt(l);
    emit(Eigen::Matrix<double, 1, N>(s * es.eigenvectors().col(i).transpose()),
         es.eigenvectors().col(i).dot(g) / s);
  }
}

/// A calibrated slot's rows, one scan at a time. Every row of a scan is linear in its direction h,
///   a = M h / sigma with M = [I; -[p]x; -J_l^T [v]x] (the rotation's part only if calibrated),
/// so the scan's rows sum to M S M^T / sigma^2 with S = sum w h h^T (3 x 3): at most three rows per
/// scan, from S's eigenvectors, each touching [u; b_g] and the scan's own rotation only. The
/// angle-noise correction subtracts its covariance from S, for the rotation's rows too.
void appendScanRows(const Eigen::Matrix<double, 9, 3>& M, int cols, int rotation_col, const Mat3& S,
                    const Vec3& t, double inv_sigma, std::vector<Eigen::RowVectorXd>* U,
                    std::vector<double>* d) {
  squareRootRows<3>(S, t, [&](const Eigen::RowVector3d& s_v, double d_i) {
    const Eigen::Matrix<double, 9, 1> row = inv_sigma * (M * s_v.transpose());
    Eigen::RowVectorXd r = Eigen::RowVectorXd::Zero(cols);
    r.head<6>() = row.head<6>().transpose();
    if (rotation_col >= 0) r.segment<3>(rotation_col) = row.tail<3>().transpose();
    U->push_back(std::move(r));
    d->push_back(d_i);
  });
}
}  // namespace

SlotDopplerFactor::SlotDopplerFactor(const std::vector<Scan>& scans, const double* pose,
                                     const double* speed_bias, const Model& model, const RowLoss& loss) {
  const Vec3 u = poseQuat(pose).conjugate() * Eigen::Map<const Vec3>(speed_bias);
  const Eigen::Map<const Vec3> b_g(speed_bias + 6);
  Eigen::Matrix<double, 6, 1> x;
  x << u, b_g;
  int rotations = 0;
  for (const Scan& scan : scans) rotations = std::max(rotations, scan.rotation_block + 1);
  const int dim = 6 + 3 * rotations;
  Eigen::Matrix<double, 6, 6> info = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
  std::vector<Eigen::RowVectorXd> rows;  // with rotations: appendScanRows
  std::vector<double> offsets;
  const double inv_sigma = 1.0 / model.sigma;
  const double sa2 = model.azimuth_sigma * model.azimuth_sigma,
               se2 = model.elevation_sigma * model.elevation_sigma;
  const double shrink = 1.0 - 0.5 * (sa2 + se2);  // E[h] = shrink * h0 for noisy unit directions
  const bool eiv = sa2 + se2 > 0.0;
  for (const Scan& scan : scans) {
    const Vec3 lever_velocity = scan.omega_m_b.cross(scan.p_br);
    const Vec3 v_radar = u + scan.velocity_offset_b + (scan.omega_m_b - b_g).cross(scan.p_br);
    const bool calibrated = scan.rotation_block >= 0;
    const Mat3 R_cal = calibrated ? expSO3(scan.rotation) : Mat3::Identity();
    // a = M h: the direction (and its noise) enters every part of the row.
    Eigen::Matrix<double, 9, 3> M = Eigen::Matrix<double, 9, 3>::Zero();
    M << Mat3::Identity(), -skew(scan.p_br), Mat3::Zero();
    if (calibrated) M.bottomRows<3>() = -rightJacobianSO3(-scan.rotation).transpose() * skew(v_radar);
    Mat3 S = Mat3::Zero(), T_sum = Mat3::Zero();  // sum w h h^T, and the direction-noise covariances
    Vec3 t = Vec3::Zero();                        // sum w c h
    for (const DopplerScanFactor::Point& pt : *scan.points) {
      const Vec3 h = calibrated ? Vec3(R_cal * pt.h_b) : pt.h_b;
      const Vec3 t_az = calibrated ? Vec3(R_cal * pt.t_az_b) : pt.t_az_b;
      const Vec3 t_el = calibrated ? Vec3(R_cal * pt.t_el_b) : pt.t_el_b;
      const Eigen::Matrix<double, 9, 1> a = (M * h) * inv_sigma;
      double doppler = pt.doppler;
      if (pt.bin > 0.0) {
        const double ta = t_az.dot(v_radar), te = t_el.dot(v_radar);
        const double s = std::sqrt(model.bin_sigma * model.bin_sigma + sa2 * ta * ta + se2 * te * te);
        const double mu = -h.dot(v_radar);
        doppler = binnedDopplerMean(pt.doppler, pt.bin, mu, s);
        if (pt.zero_bin_removed) doppler += zeroBinSelectionShift(0.0, pt.bin, mu, s);
      }
      double c = (doppler + h.dot(scan.velocity_offset_b + lever_velocity)) * inv_sigma;
      const double w = loss.weight(c + a.head<6>().dot(x));
      // Linearised in the rotation too: r ~ c + a^T [x; phi - phi0].
      if (calibrated) c -= a.tail<3>().dot(scan.rotation);
      // Points without tangents (unknown angle noise) get neither half of the correction.
      const bool correct = eiv && (t_az.squaredNorm() > 0.0 || t_el.squaredNorm() > 0.0);
      if (correct) T_sum.noalias() += w * (sa2 * t_az * t_az.transpose() + se2 * t_el * t_el.transpose());
      const double f = correct ? shrink : 1.0;
      if (rotations == 0) {
        info.noalias() += w * a.head<6>() * a.head<6>().transpose();
        g.noalias() += (w * c * f) * a.head<6>();
      } else {
        S.noalias() += w * h * h.transpose();
        t.noalias() += (w * c * f) * h;
      }
    }
    if (rotations == 0) {
      if (eiv)
        info.noalias() -= (inv_sigma * inv_sigma) * M.topRows<6>() * T_sum * M.topRows<6>().transpose();
    } else {
      appendScanRows(M, dim, calibrated ? 6 + 3 * scan.rotation_block : -1, S - T_sum, t, inv_sigma, &rows,
                     &offsets);
    }
  }
  if (rotations == 0) {
    U_.setZero(6, 6);
    d_.setZero(6);
    int kept = 0;
    squareRootRows<6>(info, g, [&](const Eigen::Matrix<double, 1, 6>& row, double d_i) {
      U_.row(kept) = row;
      d_(kept++) = d_i;
    });
  } else {
    // Rows per observed direction of each scan; their span is the slot's rank.
    const int n = std::max(static_cast<int>(rows.size()), 1);
    U_.setZero(n, dim);
    d_.setZero(n);
    for (std::size_t i = 0; i < rows.size(); ++i) {
      U_.row(static_cast<Eigen::Index>(i)) = rows[i];
      d_(static_cast<Eigen::Index>(i)) = offsets[i];
    }
  }
  set_num_residuals(static_cast<int>(d_.size()));
  mutable_parameter_block_sizes()->assign({kPoseSize, kSpeedBiasSize});
  for (int k = 0; k < rotations; ++k) mutable_parameter_block_sizes()->push_back(3);
}

int SlotDopplerFactor::rank() const { return static_cast<int>(Eigen::FullPivLU<Eigen::MatrixXd>(U_).rank()); }

bool SlotDopplerFactor::Evaluate(double const* const* parameters, double* residuals,
                                 double** jacobians) const {
  const Mat3 R = poseQuat(parameters[0]).toRotationMatrix();
  const Eigen::Map<const Vec3> v_w(parameters[1]), b_g(parameters[1] + 6);
  const Vec3 u = R.transpose() * v_w;
  const int rows = static_cast<int>(d_.size());
  const int rotations = (static_cast<int>(U_.cols()) - 6) / 3;
  Eigen::Map<Eigen::VectorXd> r(residuals, rows);
  r = d_;
  r.noalias() += U_.leftCols<3>() * u;
  r.noalias() += U_.middleCols<3>(3) * b_g;
  for (int k = 0; k < rotations; ++k)
    r.noalias() += U_.middleCols<3>(6 + 3 * k) * Eigen::Map<const Vec3>(parameters[2 + k]);
  if (!jacobians) return true;
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  if (jacobians[0]) {
    Eigen::Matrix<double, Eigen::Dynamic, PoseManifold::kTangent> J =
        Eigen::Matrix<double, Eigen::Dynamic, PoseManifold::kTangent>::Zero(rows, PoseManifold::kTangent);
    J.leftCols<3>() = U_.leftCols<3>() * skew(u);
    liftPoseJacobian(J, parameters[0], jacobians[0]);
  }
  if (jacobians[1]) {
    Eigen::Map<RowMajor> J(jacobians[1], rows, kSpeedBiasSize);
    J.setZero();
    J.leftCols<3>() = U_.leftCols<3>() * R.transpose();
    J.rightCols<3>() = U_.middleCols<3>(3);
  }
  for (int k = 0; k < rotations; ++k)
    if (jacobians[2 + k]) Eigen::Map<RowMajor>(jacobians[2 + k], rows, 3) = U_.middleCols<3>(6 + 3 * k);
  return true;
}

// ---------------------------------------------------------------- unary factors

bool GravityDirectionFactor::Evaluate(double const* const* parameters, double* residuals,
                                      double** jacobians) const {
  const Eigen::Quaterniond q = poseQuat(parameters[0]);
  const Vec3 up_b = q.conjugate() * Vec3::UnitZ();
  Eigen::Map<Vec3>{residuals} = (up_b - up_b_) * inv_sigma_;
  if (jacobians && jacobians[0]) {
    TangentJacobian<3> J = TangentJacobian<3>::Zero();
    J.leftCols<3>() = skew(up_b) * inv_sigma_;
    liftPoseJacobian(J, parameters[0], jacobians[0]);
  }
  return true;
}

bool HeightFactor::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  residuals[0] = (posePos(parameters[0]).z() + parameters[1][0] - z_) * inv_sigma_;
  if (jacobians && jacobians[0]) {
    TangentJacobian<1> J = TangentJacobian<1>::Zero();
    J(0, 5) = inv_sigma_;  // tangent [dtheta, dp]: p_w.z
    liftPoseJacobian(J, parameters[0], jacobians[0]);
  }
  if (jacobians && jacobians[1]) jacobians[1][0] = inv_sigma_;
  return true;
}

bool ScalarWalkFactor::Evaluate(double const* const* parameters, double* residuals,
                                double** jacobians) const {
  residuals[0] = (parameters[1][0] - parameters[0][0]) * inv_sigma_;
  if (jacobians && jacobians[0]) jacobians[0][0] = -inv_sigma_;
  if (jacobians && jacobians[1]) jacobians[1][0] = inv_sigma_;
  return true;
}

bool BodyVelocityFactor::Evaluate(double const* const* parameters, double* residuals,
                                  double** jacobians) const {
  const Mat3 R = poseQuat(parameters[0]).toRotationMatrix();
  const Vec3 u = R.transpose() * Eigen::Map<const Vec3>(parameters[1]);
  Eigen::Map<Vec3>{residuals} = L_ * (u - v_b_);
  if (!jacobians) return true;
  if (jacobians[0]) {
    TangentJacobian<3> J = TangentJacobian<3>::Zero();
    J.leftCols<3>() = L_ * skew(u);
    liftPoseJacobian(J, parameters[0], jacobians[0]);
  }
  if (jacobians[1]) {
    Eigen::Map<Eigen::Matrix<double, 3, kSpeedBiasSize, Eigen::RowMajor>> J(jacobians[1]);
    J.setZero();
    J.leftCols<3>() = L_ * R.transpose();
  }
  return true;
}

bool BiasFactor::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const Eigen::Map<const Eigen::Matrix<double, 6, 1>> b(parameters[0] + 3);
  Eigen::Map<Eigen::Matrix<double, 6, 1>>{residuals} = L_ * (b - b0_);
  if (jacobians && jacobians[0]) {
    Eigen::Map<Eigen::Matrix<double, 6, kSpeedBiasSize, Eigen::RowMajor>> J(jacobians[0]);
    J.setZero();
    J.rightCols<6>() = L_;
  }
  return true;
}

GaugeFactor::GaugeFactor(const double* pose0, double sigma_p, double sigma_yaw)
    : q0_(poseQuat(pose0)),
      p0_(posePos(pose0)),
      inv_sigma_p_(1.0 / sigma_p),
      inv_sigma_yaw_(1.0 / sigma_yaw) {}

bool GaugeFactor::Evaluate(double const* const* parameters, double* residuals, double** jacobians) const {
  const Eigen::Quaterniond q = poseQuat(parameters[0]);
  const Vec3 phi = logQuat(q * q0_.conjugate());  // world-frame rotation from the anchor
  Eigen::Map<Vec3>{residuals} = (posePos(parameters[0]) - p0_) * inv_sigma_p_;
  residuals[3] = phi.z() * inv_sigma_yaw_;
  if (jacobians && jacobians[0]) {
    // R Exp(dtheta) R0^T = (R R0^T) Exp(R0 dtheta)
    TangentJacobian<4> J = TangentJacobian<4>::Zero();
    J.block<3, 3>(0, 3) = Mat3::Identity() * inv_sigma_p_;
    J.block<1, 3>(3, 0) = (rightJacobianInvSO3(phi) * q0_.toRotationMatrix()).row(2) * inv_sigma_yaw_;
    liftPoseJacobian(J, parameters[0], jacobians[0]);
  }
  return true;
}

// ---------------------------------------------------------------- linear prior

LinearPriorFactor::LinearPriorFactor(const Eigen::MatrixXd& J, const Eigen::VectorXd& r0,
                                     std::vector<bool> block_is_pose, std::vector<std::vector<double>> x0)
    : J_(J), r0_(r0), is_pose_(std::move(block_is_pose)), x0_(std::move(x0)) {
  int offset = 0;
  for (std::size_t b = 0; b < is_pose_.size(); ++b) {
    tangent_offset_.push_back(offset);
    offset += is_pose_[b] ? PoseManifold::kTangent : static_cast<int>(x0_[b].size());
    mutable_parameter_block_sizes()->push_back(static_cast<int>(x0_[b].size()));
  }
  if (offset != J_.cols() || r0_.size() != J_.rows())
    throw std::invalid_argument("LinearPriorFactor: J, r0 and the blocks disagree in size");
  set_num_residuals(static_cast<int>(J_.rows()));
}

bool LinearPriorFactor::Evaluate(double const* const* parameters, double* residuals,
                                 double** jacobians) const {
  Eigen::VectorXd dx(J_.cols());
  std::vector<Mat3> Jr_inv(is_pose_.size(), Mat3::Identity());
  for (std::size_t b = 0; b < is_pose_.size(); ++b) {
    const int o = tangent_offset_[b];
    const double* x = parameters[b];
    const double* x0 = x0_[b].data();
    if (is_pose_[b]) {
      const Vec3 phi = logQuat(poseQuat(x0).conjugate() * poseQuat(x));
      dx.segment<3>(o) = phi;
      dx.segment<3>(o + 3) = posePos(x) - posePos(x0);
      Jr_inv[b] = rightJacobianInvSO3(phi);
    } else {
      for (std::size_t k = 0; k < x0_[b].size(); ++k) dx(o + static_cast<int>(k)) = x[k] - x0[k];
    }
  }
  Eigen::Map<Eigen::VectorXd>{residuals, J_.rows()} = r0_ + J_ * dx;
  if (!jacobians) return true;
  for (std::size_t b = 0; b < is_pose_.size(); ++b) {
    if (!jacobians[b]) continue;
    const int o = tangent_offset_[b];
    if (is_pose_[b]) {
      Eigen::MatrixXd J = J_.middleCols(o, PoseManifold::kTangent);
      J.leftCols(3) = J.leftCols(3) * Jr_inv[b];
      liftPoseJacobian(J, parameters[b], jacobians[b]);
    } else {
      const int n = static_cast<int>(x0_[b].size());
      Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
          jacobians[b], J_.rows(), n) = J_.middleCols(o, n);
    }
  }
  return true;
}

}  // namespace mrio

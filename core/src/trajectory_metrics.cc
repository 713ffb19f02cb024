#include "mrio/core/trajectory_metrics.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"

namespace mrio {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// [m^2] weight of one pose's orientation against its position in the least-squares alignment:
// negligible for any real path, decisive only when positions leave the rotation undetermined.
constexpr double kOrientationWeight = 1e-6;
// [m] slack on travelled distance so summation noise does not shift RTE segment starts and ends.
constexpr double kDistanceSlack = 1e-6;

bool byTime(const StampedPose& a, const StampedPose& b) { return a.t < b.t; }

const Trajectory& sortedView(const Trajectory& traj, Trajectory* storage) {
  if (std::is_sorted(traj.begin(), traj.end(), byTime)) return traj;
  *storage = traj;
  std::stable_sort(storage->begin(), storage->end(), byTime);
  return *storage;
}

double yawErrorRad(const Pose3& est, const Pose3& gt) { return wrapAngle(yawOf(est.q) - yawOf(gt.q)); }

// Cumulative ground-truth distance at every match.
std::vector<double> gtDistances(const std::vector<PoseMatch>& matches) {
  std::vector<double> d(matches.size(), 0.0);
  for (std::size_t i = 1; i < matches.size(); ++i) {
    d[i] = d[i - 1] + (matches[i].gt.p - matches[i - 1].gt.p).norm();
  }
  return d;
}

// Mean estimated and mean ground-truth position of the matches.
std::pair<Eigen::Vector3d, Eigen::Vector3d> centroids(const std::vector<PoseMatch>& m) {
  Eigen::Vector3d mu_e = Eigen::Vector3d::Zero(), mu_g = Eigen::Vector3d::Zero();
  for (const PoseMatch& x : m) {
    mu_e += x.est.p;
    mu_g += x.gt.p;
  }
  const double n = static_cast<double>(m.size());
  return {mu_e / n, mu_g / n};
}

Pose3 alignSe2(const std::vector<PoseMatch>& m) {
  const auto [mu_e, mu_g] = centroids(m);
  // Maximise sum b.R(theta)a = C cos(theta) + S sin(theta) over centred xy positions a (est), b (gt).
  double c = 0.0, s = 0.0;
  for (const PoseMatch& x : m) {
    const Eigen::Vector2d a = (x.est.p - mu_e).head<2>();
    const Eigen::Vector2d b = (x.gt.p - mu_g).head<2>();
    c += a.dot(b);
    s += a.x() * b.y() - a.y() * b.x();
    const double dyaw = yawOf(x.gt.q) - yawOf(x.est.q);
    c += kOrientationWeight * std::cos(dyaw);
    s += kOrientationWeight * std::sin(dyaw);
  }
  const double theta = std::atan2(s, c);
  Pose3 T;
  T.q = Eigen::Quaterniond(Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitZ()));
  T.p = mu_g - T.q * mu_e;  // xy from the centroids; z is the mean offset as Rz keeps z
  return T;
}

Pose3 alignSe3(const std::vector<PoseMatch>& m) {
  const auto [mu_e, mu_g] = centroids(m);
  // Maximise tr(R H): positions give sum a b^T, orientations sum R_est R_gt^T.
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (const PoseMatch& x : m) {
    H += (x.est.p - mu_e) * (x.gt.p - mu_g).transpose();
    H += kOrientationWeight * x.est.R() * x.gt.R().transpose();
  }
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d U = svd.matrixU(), V = svd.matrixV();
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (V * U.transpose()).determinant() < 0.0 ? -1.0 : 1.0;  // no reflections
  const Eigen::Matrix3d R = V * D * U.transpose();
  Pose3 T;
  T.q = Eigen::Quaterniond(R).normalized();
  T.p = mu_g - T.q * mu_e;
  return T;
}

}  // namespace

const char* alignmentName(Alignment a) {
  switch (a) {
    case Alignment::kNone:
      return "none";
    case Alignment::kOrigin:
      return "origin";
    case Alignment::kSe2:
      return "se2";
    case Alignment::kSe3:
      return "se3";
  }
  return "?";
}

std::optional<Alignment> parseAlignment(const std::string& name) {
  for (const Alignment a : {Alignment::kNone, Alignment::kOrigin, Alignment::kSe2, Alignment::kSe3}) {
    if (name == alignmentName(a)) return a;
  }
  return std::nullopt;
}

Pose3 interpolatePose(const Pose3& a, const Pose3& b, double s) {
  Pose3 out;
  out.p = (1.0 - s) * a.p + s * b.p;
  out.q = a.q.slerp(s, b.q).normalized();  // Eigen's slerp takes the shorter arc
  return out;
}

std::optional<Pose3> poseAt(const Trajectory& traj, Timestamp t, double max_dt) {
  if (traj.empty() || t < traj.front().t || t > traj.back().t) return std::nullopt;
  const auto hi = std::lower_bound(traj.begin(), traj.end(), t,
                                   [](const StampedPose& p, Timestamp x) { return p.t < x; });
  if (hi->t == t) return hi->T_wb;
  const auto lo = hi - 1;  // exists: t > front().t
  const Timestamp d_lo = t - lo->t, d_hi = hi->t - t;
  // Huge tolerances mean "any gap"; fromSeconds would overflow.
  const Timestamp tol = max_dt >= 9e9 ? std::numeric_limits<Timestamp>::max() : fromSeconds(max_dt);
  if (std::min(d_lo, d_hi) > tol) return std::nullopt;
  const double s = static_cast<double>(d_lo) / static_cast<double>(hi->t - lo->t);
  return interpolatePose(lo->T_wb, hi->T_wb, s);
}

std::vector<PoseMatch> associate(const Trajectory& est_in, const Trajectory& gt_in, double max_dt) {
  Trajectory est_storage, gt_storage;
  const Trajectory& est = sortedView(est_in, &est_storage);
  const Trajectory& gt = sortedView(gt_in, &gt_storage);
  std::vector<PoseMatch> out;
  out.reserve(est.size());
  for (const StampedPose& e : est) {
    if (const std::optional<Pose3> g = poseAt(gt, e.t, max_dt)) out.push_back({e.t, e.T_wb, *g});
  }
  return out;
}

Pose3 computeAlignment(const std::vector<PoseMatch>& matches, Alignment alignment) {
  if (alignment == Alignment::kNone) return Pose3{};
  if (matches.empty()) throw std::invalid_argument("computeAlignment: no matched poses");
  switch (alignment) {
    case Alignment::kOrigin:
      return matches.front().gt * matches.front().est.inverse();
    case Alignment::kSe2:
      return alignSe2(matches);
    case Alignment::kSe3:
      return alignSe3(matches);
    case Alignment::kNone:
      break;
  }
  return Pose3{};
}

std::vector<PoseMatch> applyAlignment(const std::vector<PoseMatch>& matches, const Pose3& T_gt_est) {
  std::vector<PoseMatch> out = matches;
  for (PoseMatch& m : out) m.est = T_gt_est * m.est;
  return out;
}

double pathLength(const Trajectory& traj) {
  double len = 0.0;
  for (std::size_t i = 1; i < traj.size(); ++i) len += (traj[i].T_wb.p - traj[i - 1].T_wb.p).norm();
  return len;
}

void relativeErrors(const std::vector<PoseMatch>& matches, const std::vector<double>& lengths, double step,
                    TrajectoryErrors* out) {
  out->rte_by_length.clear();
  out->rte_segments = 0;
  out->rte_pct = kNaN;
  out->rre_deg_per_m = kNaN;
  if (matches.size() < 2) return;
  const std::vector<double> d = gtDistances(matches);
  std::vector<std::size_t> starts;
  double next_start = 0.0;
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (d[i] >= next_start - kDistanceSlack) {
      starts.push_back(i);
      next_start = d[i] + step;
    }
  }
  double sum_trans = 0.0, sum_rot = 0.0;
  for (const double len : lengths) {
    if (!(len > 0.0) || len > d.back() + kDistanceSlack) continue;
    SegmentError seg;
    seg.length = len;
    double seg_trans = 0.0, seg_rot = 0.0;
    for (const std::size_t i : starts) {
      const auto it =
          std::lower_bound(d.begin() + static_cast<std::ptrdiff_t>(i), d.end(), d[i] + len - kDistanceSlack);
      if (it == d.end()) break;  // later starts reach even less far
      const std::size_t j = static_cast<std::size_t>(it - d.begin());
      const double dist = d[j] - d[i];
      if (!(dist > 0.0)) continue;
      const Pose3 rel_gt = matches[i].gt.inverse() * matches[j].gt;
      const Pose3 rel_est = matches[i].est.inverse() * matches[j].est;
      const Pose3 err = rel_gt.inverse() * rel_est;
      seg_trans += err.p.norm() / dist;
      seg_rot += logQuat(err.q).norm() * kDegPerRad / dist;
      ++seg.count;
    }
    if (seg.count == 0) continue;
    sum_trans += seg_trans;
    sum_rot += seg_rot;
    out->rte_segments += seg.count;
    seg.trans_pct = 100.0 * seg_trans / static_cast<double>(seg.count);
    seg.rot_deg_per_m = seg_rot / static_cast<double>(seg.count);
    out->rte_by_length.push_back(seg);
  }
  if (out->rte_segments > 0) {
    out->rte_pct = 100.0 * sum_trans / static_cast<double>(out->rte_segments);
    out->rre_deg_per_m = sum_rot / static_cast<double>(out->rte_segments);
  }
}

TrajectoryErrors computeErrors(const std::vector<PoseMatch>& matches, const EvalOptions& options) {
  if (matches.empty()) throw std::invalid_argument("computeErrors: no matched poses");
  TrajectoryErrors r;
  r.alignment = options.alignment;
  r.T_gt_est = computeAlignment(matches, options.alignment);
  r.n_matched = matches.size();
  r.duration_s = toSeconds(matches.back().t - matches.front().t);
  const std::vector<PoseMatch> aligned = applyAlignment(matches, r.T_gt_est);

  double sx = 0.0, sy = 0.0, sz = 0.0, syaw = 0.0, srot = 0.0, s2d = 0.0;
  for (const PoseMatch& m : aligned) {
    const Eigen::Vector3d d = m.est.p - m.gt.p;
    sx += d.x() * d.x();
    sy += d.y() * d.y();
    sz += d.z() * d.z();
    const double e2d = d.head<2>().norm();
    s2d += e2d;
    r.max_2d = std::max(r.max_2d, e2d);
    const double dyaw = yawErrorRad(m.est, m.gt);
    syaw += dyaw * dyaw;
    const double drot = logQuat(m.gt.q.conjugate() * m.est.q).norm();
    srot += drot * drot;
  }
  const double n = static_cast<double>(aligned.size());
  r.rmse_x = std::sqrt(sx / n);
  r.rmse_y = std::sqrt(sy / n);
  r.rmse_z = std::sqrt(sz / n);
  r.rmse_2d = std::sqrt((sx + sy) / n);
  r.ate_3d = std::sqrt((sx + sy + sz) / n);
  r.rmse_yaw_deg = std::sqrt(syaw / n) * kDegPerRad;
  r.rmse_rot_deg = std::sqrt(srot / n) * kDegPerRad;
  r.mean_2d = s2d / n;

  for (std::size_t i = 1; i < matches.size(); ++i) {
    r.gt_path_length += (matches[i].gt.p - matches[i - 1].gt.p).norm();
    r.est_path_length += (matches[i].est.p - matches[i - 1].est.p).norm();
  }

  const PoseMatch& last = aligned.back();
  r.final_error_2d = (last.est.p - last.gt.p).head<2>().norm();
  r.final_error_3d = (last.est.p - last.gt.p).norm();
  r.final_yaw_error_deg = yawErrorRad(last.est, last.gt) * kDegPerRad;
  const Pose3 T_origin = computeAlignment(matches, Alignment::kOrigin);
  const double end_origin = ((T_origin * matches.back().est).p - matches.back().gt.p).norm();
  r.final_drift_pct = r.gt_path_length > 0.0 ? 100.0 * end_origin / r.gt_path_length : kNaN;

  relativeErrors(matches, options.segment_lengths, options.segment_step, &r);
  return r;
}

TrajectoryErrors evaluate(const Trajectory& est, const Trajectory& gt, const EvalOptions& options) {
  const std::vector<PoseMatch> matches = associate(est, gt, options.max_dt);
  if (matches.empty()) {
    throw std::invalid_argument("no estimate pose lies within the ground-truth time span and " +
                                std::to_string(options.max_dt) + " s of a ground-truth sample");
  }
  TrajectoryErrors r = computeErrors(matches, options);
  r.n_est = est.size();
  r.n_gt = gt.size();
  return r;
}

std::vector<ErrorSample> errorOverDistance(const std::vector<PoseMatch>& matches, Alignment alignment) {
  std::vector<ErrorSample> out;
  if (matches.empty()) return out;
  const std::vector<PoseMatch> aligned = applyAlignment(matches, computeAlignment(matches, alignment));
  const std::vector<double> d = gtDistances(matches);
  out.reserve(aligned.size());
  for (std::size_t i = 0; i < aligned.size(); ++i) {
    const Eigen::Vector3d e = aligned[i].est.p - aligned[i].gt.p;
    out.push_back({aligned[i].t, d[i], e.head<2>().norm(), e.norm(),
                   yawErrorRad(aligned[i].est, aligned[i].gt) * kDegPerRad});
  }
  return out;
}

ClosedLoopError closedLoop(const Trajectory& est_in) {
  if (est_in.empty()) throw std::invalid_argument("closedLoop: empty trajectory");
  Trajectory storage;
  const Trajectory& est = sortedView(est_in, &storage);
  const Pose3& first = est.front().T_wb;
  const Pose3& last = est.back().T_wb;
  ClosedLoopError r;
  r.n = est.size();
  r.duration_s = toSeconds(est.back().t - est.front().t);
  r.path_length = pathLength(est);
  const Eigen::Vector3d d = last.p - first.p;
  r.error_2d = d.head<2>().norm();
  r.error_3d = d.norm();
  r.yaw_error_deg = yawErrorRad(last, first) * kDegPerRad;
  r.error_pct_2d = r.path_length > 0.0 ? 100.0 * r.error_2d / r.path_length : kNaN;
  r.error_pct_3d = r.path_length > 0.0 ? 100.0 * r.error_3d / r.path_length : kNaN;
  return r;
}

}  // namespace mrio

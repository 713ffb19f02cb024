#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "mrio/core/conventions.h"
#include "mrio/core/so3.h"
#include "mrio/core/trajectory.h"
#include "mrio/core/trajectory_metrics.h"

namespace mrio {
namespace {

Pose3 pose(double x, double y, double z, double yaw, double roll = 0.0, double pitch = 0.0) {
  Pose3 p;
  p.p = {x, y, z};
  p.q = Eigen::Quaterniond(rotationFromRpy(roll, pitch, yaw));
  return p;
}

// A non-degenerate 3D path at 10 Hz: a loop with a hill, heading along the motion, some roll/pitch.
Trajectory curvyPath(int n = 600) {
  Trajectory traj;
  for (int i = 0; i < n; ++i) {
    const double s = 0.01 * i;
    const double x = 20.0 * std::sin(s), y = 10.0 * std::sin(2.0 * s), z = 1.5 * std::sin(0.5 * s);
    const double yaw = std::atan2(20.0 * std::cos(2.0 * s), 20.0 * std::cos(s));
    traj.push_back(
        {fromSeconds(100.0 + 0.1 * i), pose(x, y, z, yaw, 0.02 * std::sin(3.0 * s), 0.05 * std::cos(s))});
  }
  return traj;
}

Trajectory transformed(const Trajectory& traj, const Pose3& T) {
  Trajectory out = traj;
  for (StampedPose& p : out) p.T_wb = T * p.T_wb;
  return out;
}

TEST(Metrics, InterpolationLinearPositionSlerpRotation) {
  Trajectory gt = {{0, pose(0.0, 0.0, 0.0, 0.0)}, {fromSeconds(1.0), pose(2.0, 4.0, 6.0, 90.0 * kRadPerDeg)}};
  const std::optional<Pose3> p = poseAt(gt, fromSeconds(0.25), 1.0);
  ASSERT_TRUE(p);
  EXPECT_LT((p->p - Eigen::Vector3d(0.5, 1.0, 1.5)).norm(), 1e-12);
  EXPECT_NEAR(yawOf(p->q), 22.5 * kRadPerDeg, 1e-12);
  // The short arc across +-180 deg.
  gt = {{0, pose(0.0, 0.0, 0.0, 170.0 * kRadPerDeg)},
        {fromSeconds(1.0), pose(0.0, 0.0, 0.0, -170.0 * kRadPerDeg)}};
  EXPECT_NEAR(std::fabs(yawOf(poseAt(gt, fromSeconds(0.5), 1.0)->q)), M_PI, 1e-9);
  // Exact sample times return the samples.
  EXPECT_NEAR(yawOf(poseAt(gt, fromSeconds(1.0), 0.0)->q), -170.0 * kRadPerDeg, 1e-12);
  EXPECT_NEAR(yawOf(poseAt(gt, 0, 0.0)->q), 170.0 * kRadPerDeg, 1e-12);
}

TEST(Metrics, InterpolationRejectsOutsideSpanAndInsideGaps) {
  const Trajectory gt = {{0, pose(0.0, 0.0, 0.0, 0.0)}, {fromSeconds(1.0), pose(1.0, 0.0, 0.0, 0.0)}};
  EXPECT_FALSE(poseAt(gt, -1, 10.0));
  EXPECT_FALSE(poseAt(gt, fromSeconds(1.0) + 1, 10.0));
  EXPECT_FALSE(poseAt(gt, fromSeconds(0.5), 0.1));  // 0.5 s from either sample
  const std::optional<Pose3> near_end = poseAt(gt, fromSeconds(0.95), 0.1);
  ASSERT_TRUE(near_end);
  EXPECT_NEAR(near_end->p.x(), 0.95, 1e-12);
  EXPECT_FALSE(poseAt(Trajectory{}, 0, 1.0));
}

TEST(Metrics, AssociateInterpolatesGroundTruthAtEstimateTimes) {
  const Trajectory gt = curvyPath(100);
  Trajectory est;
  // Offset by 13 ms from the ground-truth stamps; the last one falls after the ground truth ends.
  for (std::size_t i = 0; i < gt.size(); ++i) est.push_back({gt[i].t + fromSeconds(0.013), gt[i].T_wb});
  const std::vector<PoseMatch> m = associate(est, gt, 0.05);
  ASSERT_EQ(m.size(), gt.size() - 1);
  for (std::size_t i = 0; i < m.size(); ++i) {
    EXPECT_EQ(m[i].t, est[i].t);
    const Pose3 expect = interpolatePose(gt[i].T_wb, gt[i + 1].T_wb, 0.13);
    EXPECT_LT((m[i].gt.p - expect.p).norm(), 1e-9);
    EXPECT_LT(m[i].gt.q.angularDistance(expect.q), 1e-9);
  }
  // Unsorted inputs are sorted first.
  Trajectory shuffled(est.rbegin(), est.rend());
  const std::vector<PoseMatch> m2 = associate(shuffled, Trajectory(gt.rbegin(), gt.rend()), 0.05);
  ASSERT_EQ(m2.size(), m.size());
  EXPECT_EQ(m2.front().t, m.front().t);
  EXPECT_LT((m2.back().gt.p - m.back().gt.p).norm(), 1e-12);
}

TEST(Metrics, IdenticalTrajectoriesGiveZeroError) {
  const Trajectory gt = curvyPath();
  for (const Alignment a : {Alignment::kNone, Alignment::kOrigin, Alignment::kSe2, Alignment::kSe3}) {
    EvalOptions opt;
    opt.alignment = a;
    const TrajectoryErrors r = evaluate(gt, gt, opt);
    SCOPED_TRACE(alignmentName(a));
    EXPECT_EQ(r.n_matched, gt.size());
    EXPECT_EQ(r.n_est, gt.size());
    EXPECT_NEAR(r.rmse_2d, 0.0, 1e-9);
    EXPECT_NEAR(r.rmse_x, 0.0, 1e-9);
    EXPECT_NEAR(r.rmse_y, 0.0, 1e-9);
    EXPECT_NEAR(r.rmse_yaw_deg, 0.0, 1e-7);
    EXPECT_NEAR(r.rmse_rot_deg, 0.0, 1e-5);
    EXPECT_NEAR(r.ate_3d, 0.0, 1e-9);
    EXPECT_NEAR(r.max_2d, 0.0, 1e-9);
    EXPECT_NEAR(r.rte_pct, 0.0, 1e-9);
    EXPECT_GT(r.rte_segments, 0u);
    EXPECT_NEAR(r.final_error_3d, 0.0, 1e-9);
    EXPECT_NEAR(r.final_drift_pct, 0.0, 1e-9);
    EXPECT_NEAR(r.gt_path_length, r.est_path_length, 1e-9);
    EXPECT_GT(r.gt_path_length, 50.0);
  }
}

TEST(Metrics, ConstantOffsetRemovedByAlignment) {
  const Trajectory gt = curvyPath();
  const Eigen::Vector3d c(0.3, -0.4, 0.5);
  Trajectory est = gt;
  for (StampedPose& p : est) p.T_wb.p += c;

  EvalOptions opt;
  opt.alignment = Alignment::kNone;
  TrajectoryErrors r = evaluate(est, gt, opt);
  EXPECT_NEAR(r.rmse_x, 0.3, 1e-9);
  EXPECT_NEAR(r.rmse_y, 0.4, 1e-9);
  EXPECT_NEAR(r.rmse_z, 0.5, 1e-9);
  EXPECT_NEAR(r.rmse_2d, 0.5, 1e-9);
  EXPECT_NEAR(r.ate_3d, std::sqrt(0.5), 1e-9);
  EXPECT_NEAR(r.rte_pct, 0.0, 1e-9);  // a constant offset has no relative error

  for (const Alignment a : {Alignment::kOrigin, Alignment::kSe2, Alignment::kSe3}) {
    opt.alignment = a;
    r = evaluate(est, gt, opt);
    SCOPED_TRACE(alignmentName(a));
    EXPECT_NEAR(r.ate_3d, 0.0, 1e-9);
    EXPECT_LT((r.T_gt_est.p + c).norm(), 1e-9);
  }

  // The estimate starts exactly on the ground truth and jumps by c afterwards: origin alignment keeps
  // the full jump on every later pose.
  est[0].T_wb.p -= c;
  opt.alignment = Alignment::kOrigin;
  r = evaluate(est, gt, opt);
  const double frac = static_cast<double>(gt.size() - 1) / static_cast<double>(gt.size());
  EXPECT_NEAR(r.rmse_x, 0.3 * std::sqrt(frac), 1e-9);
  EXPECT_NEAR(r.rmse_y, 0.4 * std::sqrt(frac), 1e-9);
  EXPECT_NEAR(r.rmse_2d, 0.5 * std::sqrt(frac), 1e-9);
  EXPECT_NEAR(r.max_2d, 0.5, 1e-9);
  EXPECT_NEAR(r.final_error_2d, 0.5, 1e-9);
  EXPECT_NEAR(r.final_error_3d, std::sqrt(0.5), 1e-9);
  EXPECT_NEAR(r.final_drift_pct, 100.0 * std::sqrt(0.5) / r.gt_path_length, 1e-9);
}

TEST(Metrics, Se2AndSe3RecoverYawRotation) {
  const Trajectory gt = curvyPath();
  const Pose3 T_est_gt = pose(5.0, -3.0, 0.7, 30.0 * kRadPerDeg);  // estimate world seen from ground truth
  const Trajectory est = transformed(gt, T_est_gt);
  for (const Alignment a : {Alignment::kSe2, Alignment::kSe3}) {
    EvalOptions opt;
    opt.alignment = a;
    const TrajectoryErrors r = evaluate(est, gt, opt);
    SCOPED_TRACE(alignmentName(a));
    EXPECT_NEAR(yawOf(r.T_gt_est.q), -30.0 * kRadPerDeg, 1e-9);
    const Pose3 expect = T_est_gt.inverse();
    EXPECT_LT((r.T_gt_est.p - expect.p).norm(), 1e-8);
    EXPECT_LT(r.T_gt_est.q.angularDistance(expect.q), 1e-9);
    EXPECT_NEAR(r.rmse_2d, 0.0, 1e-8);
    EXPECT_NEAR(r.rmse_yaw_deg, 0.0, 1e-6);
    EXPECT_NEAR(r.ate_3d, 0.0, 1e-8);
  }
  // Without alignment the rotation shows as a 30 deg yaw error everywhere.
  EvalOptions none;
  none.alignment = Alignment::kNone;
  EXPECT_NEAR(evaluate(est, gt, none).rmse_yaw_deg, 30.0, 1e-9);
}

TEST(Metrics, Se3RecoversFullRotation) {
  const Trajectory gt = curvyPath();
  Pose3 T_est_gt;
  T_est_gt.q = Eigen::Quaterniond(rotationFromRpy(0.2, -0.3, 1.0));
  T_est_gt.p = {1.0, 2.0, 3.0};
  EvalOptions opt;
  opt.alignment = Alignment::kSe3;
  const TrajectoryErrors r = evaluate(transformed(gt, T_est_gt), gt, opt);
  EXPECT_NEAR(r.ate_3d, 0.0, 1e-8);
  EXPECT_NEAR(r.rmse_rot_deg, 0.0, 1e-5);
  EXPECT_LT(r.T_gt_est.q.angularDistance(T_est_gt.q.conjugate()), 1e-9);
}

TEST(Metrics, DegeneratePathsStillAlign) {
  // Straight line: positions leave the roll about the line free; orientations settle it.
  Trajectory line;
  for (int i = 0; i < 200; ++i) line.push_back({fromSeconds(0.1 * i), pose(0.2 * i, 0.0, 0.0, 0.0)});
  const Pose3 T = pose(1.0, 2.0, 0.0, 40.0 * kRadPerDeg, 0.1, 0.0);
  EvalOptions opt;
  opt.alignment = Alignment::kSe3;
  TrajectoryErrors r = evaluate(transformed(line, T), line, opt);
  EXPECT_NEAR(r.ate_3d, 0.0, 1e-6);
  EXPECT_NEAR(r.rmse_rot_deg, 0.0, 1e-3);
  // Standing still: only orientations determine the yaw.
  Trajectory still;
  for (int i = 0; i < 50; ++i) still.push_back({fromSeconds(0.1 * i), pose(1.0, 1.0, 0.0, 0.0)});
  for (const Alignment a : {Alignment::kSe2, Alignment::kSe3}) {
    opt.alignment = a;
    r = evaluate(transformed(still, pose(0.0, 0.0, 0.0, 40.0 * kRadPerDeg)), still, opt);
    SCOPED_TRACE(alignmentName(a));
    EXPECT_NEAR(r.ate_3d, 0.0, 1e-9);
    EXPECT_NEAR(r.rmse_yaw_deg, 0.0, 1e-6);
    EXPECT_TRUE(std::isnan(r.rte_pct));
    EXPECT_EQ(r.rte_segments, 0u);
    EXPECT_TRUE(std::isnan(r.final_drift_pct));
  }
}

TEST(Metrics, HandComputedRmse) {
  // Ground truth along x; estimate errors (dx, dy, dyaw) chosen by hand, one yaw wraps across 180 deg.
  const Trajectory gt = {{0, pose(0.0, 0.0, 0.0, 0.0)},
                         {fromSeconds(1.0), pose(1.0, 0.0, 0.0, 0.0)},
                         {fromSeconds(2.0), pose(2.0, 0.0, 0.0, 0.0)},
                         {fromSeconds(3.0), pose(3.0, 0.0, 0.0, 0.0)},
                         {fromSeconds(4.0), pose(4.0, 0.0, 0.0, 179.0 * kRadPerDeg)}};
  const Trajectory est = {{0, pose(0.0, 0.0, 0.0, 0.0)},
                          {fromSeconds(1.0), pose(1.3, 0.0, 0.0, 0.0)},
                          {fromSeconds(2.0), pose(2.0, 0.4, 0.0, 10.0 * kRadPerDeg)},
                          {fromSeconds(3.0), pose(2.7, -0.4, 0.0, -10.0 * kRadPerDeg)},
                          {fromSeconds(4.0), pose(4.0, 0.0, 0.0, -179.0 * kRadPerDeg)}};
  EvalOptions opt;
  opt.alignment = Alignment::kNone;
  const TrajectoryErrors r = evaluate(est, gt, opt);
  ASSERT_EQ(r.n_matched, 5u);
  // dx^2: 0.09 + 0.09 = 0.18; dy^2: 0.16 + 0.16 = 0.32; dyaw^2: 100 + 100 + 4 deg^2.
  EXPECT_NEAR(r.rmse_x, std::sqrt(0.18 / 5.0), 1e-12);
  EXPECT_NEAR(r.rmse_y, std::sqrt(0.32 / 5.0), 1e-12);
  EXPECT_NEAR(r.rmse_2d, std::sqrt(0.50 / 5.0), 1e-12);
  EXPECT_NEAR(r.rmse_yaw_deg, std::sqrt(204.0 / 5.0), 1e-9);
  EXPECT_NEAR(r.mean_2d, (0.3 + 0.4 + 0.5) / 5.0, 1e-12);
  EXPECT_NEAR(r.max_2d, 0.5, 1e-12);
  EXPECT_NEAR(r.final_yaw_error_deg, 2.0, 1e-9);  // wrapped, not -358
  EXPECT_NEAR(r.gt_path_length, 4.0, 1e-12);
  EXPECT_NEAR(r.duration_s, 4.0, 1e-12);
  // Origin alignment is the identity here, so the numbers do not change.
  opt.alignment = Alignment::kOrigin;
  EXPECT_NEAR(evaluate(est, gt, opt).rmse_2d, r.rmse_2d, 1e-12);
}

TEST(Metrics, StraightPathWithOnePercentScaleErrorGivesOnePercentRte) {
  Trajectory gt, est;
  for (int i = 0; i <= 1000; ++i) {
    const double x = 0.1 * i;  // 100 m at 1 m/s
    gt.push_back({fromSeconds(0.1 * i), pose(x, 0.0, 0.0, 0.0)});
    est.push_back({fromSeconds(0.1 * i), pose(1.01 * x, 0.0, 0.0, 0.0)});
  }
  for (const Alignment a : {Alignment::kOrigin, Alignment::kSe3}) {
    EvalOptions opt;
    opt.alignment = a;
    const TrajectoryErrors r = evaluate(est, gt, opt);
    SCOPED_TRACE(alignmentName(a));
    EXPECT_NEAR(r.rte_pct, 1.0, 1e-6);
    EXPECT_NEAR(r.rre_deg_per_m, 0.0, 1e-9);
    EXPECT_NEAR(r.gt_path_length, 100.0, 1e-9);
    EXPECT_NEAR(r.est_path_length, 101.0, 1e-9);
    ASSERT_GE(r.rte_by_length.size(), 3u);
    EXPECT_DOUBLE_EQ(r.rte_by_length[0].length, 10.0);
    EXPECT_DOUBLE_EQ(r.rte_by_length[2].length, 50.0);
    for (const SegmentError& s : r.rte_by_length) EXPECT_NEAR(s.trans_pct, 1.0, 1e-6);
    EXPECT_EQ(r.rte_by_length[0].count, 91u);  // starts every metre that still fit 10 m: 0..90
    EXPECT_NEAR(r.final_drift_pct, 1.0, 1e-9);
  }
}

TEST(Metrics, RelativeErrorSeesHeadingDriftAsGrowingTranslation) {
  // Estimate turns 1 deg per 10 m more than the truth on a straight 100 m line.
  Trajectory gt, est;
  Pose3 e;
  const double rate = 0.1 * kRadPerDeg;  // per metre
  for (int i = 0; i <= 1000; ++i) {
    gt.push_back({fromSeconds(0.1 * i), pose(0.1 * i, 0.0, 0.0, 0.0)});
    est.push_back({fromSeconds(0.1 * i), e});
    e = e * pose(0.1, 0.0, 0.0, rate * 0.1);
  }
  const TrajectoryErrors r = evaluate(est, gt);
  EXPECT_NEAR(r.rre_deg_per_m, 0.1, 1e-6);
  ASSERT_FALSE(r.rte_by_length.empty());
  // Over an arc of length L and angle th = rate * L the end misses the straight end by
  // (L - sin(th) / rate, (1 - cos(th)) / rate); 0.1 m steps make it ~0.1 / L smaller.
  for (const SegmentError& s : r.rte_by_length) {
    const double th = rate * s.length;
    const double miss = std::hypot(s.length - std::sin(th) / rate, (1.0 - std::cos(th)) / rate);
    const double expect = 100.0 * miss / s.length;
    EXPECT_NEAR(s.trans_pct, expect, 0.02 * expect) << s.length << " m";
  }
}

TEST(Metrics, ErrorOverDistance) {
  Trajectory gt, est;
  for (int i = 0; i <= 100; ++i) {
    gt.push_back({fromSeconds(0.1 * i), pose(0.1 * i, 0.0, 0.0, 0.0)});
    est.push_back({fromSeconds(0.1 * i), pose(0.1 * i, 0.01 * i, 0.0, 0.0)});
  }
  const std::vector<ErrorSample> s = errorOverDistance(associate(est, gt), Alignment::kOrigin);
  ASSERT_EQ(s.size(), 101u);
  EXPECT_DOUBLE_EQ(s.front().distance, 0.0);
  EXPECT_NEAR(s.back().distance, 10.0, 1e-9);
  EXPECT_NEAR(s[50].distance, 5.0, 1e-9);
  EXPECT_NEAR(s[50].error_2d, 0.5, 1e-9);
  EXPECT_NEAR(s.back().error_3d, 1.0, 1e-9);
  EXPECT_EQ(s[50].t, gt[50].t);
  EXPECT_TRUE(errorOverDistance({}, Alignment::kSe3).empty());
}

TEST(Metrics, ClosedLoopSquareEndingNearStart) {
  // 10 m square driven counter-clockwise, stopping 0.3 m short of the start, then turning back to 2 deg.
  Trajectory est;
  Timestamp t = 0;
  auto drive = [&](Eigen::Vector2d from, Eigen::Vector2d to, double yaw) {
    const int steps = static_cast<int>(std::lround((to - from).norm() / 0.1));
    for (int k = 0; k < steps; ++k) {
      const Eigen::Vector2d p = from + (to - from) * (static_cast<double>(k) / steps);
      est.push_back({t, pose(p.x(), p.y(), 0.0, yaw)});
      t += fromSeconds(0.1);
    }
  };
  drive({0, 0}, {10, 0}, 0.0);
  drive({10, 0}, {10, 10}, 90.0 * kRadPerDeg);
  drive({10, 10}, {0, 10}, 180.0 * kRadPerDeg);
  drive({0, 10}, {0, 0.3}, -90.0 * kRadPerDeg);
  est.push_back({t, pose(0.0, 0.3, 0.0, 2.0 * kRadPerDeg)});
  const ClosedLoopError r = closedLoop(est);
  EXPECT_NEAR(r.error_2d, 0.3, 1e-9);
  EXPECT_NEAR(r.error_3d, 0.3, 1e-9);
  EXPECT_NEAR(r.yaw_error_deg, 2.0, 1e-9);
  EXPECT_NEAR(r.path_length, 39.7, 1e-9);
  EXPECT_NEAR(r.error_pct_2d, 100.0 * 0.3 / 39.7, 1e-9);
  EXPECT_EQ(r.n, est.size());

  // Climbing 0.4 m on the way separates the 2D and 3D errors.
  est.back().T_wb.p.z() = 0.4;
  const ClosedLoopError r3 = closedLoop(est);
  EXPECT_NEAR(r3.error_2d, 0.3, 1e-9);
  EXPECT_NEAR(r3.error_3d, 0.5, 1e-9);
  EXPECT_NEAR(r3.error_pct_3d, 100.0 * 0.5 / r3.path_length, 1e-9);

  EXPECT_THROW(closedLoop(Trajectory{}), std::invalid_argument);
  const ClosedLoopError single = closedLoop(Trajectory{est.front()});
  EXPECT_DOUBLE_EQ(single.error_3d, 0.0);
  EXPECT_TRUE(std::isnan(single.error_pct_3d));
}

TEST(Metrics, NoOverlapThrows) {
  const Trajectory gt = curvyPath(10);
  Trajectory est = gt;
  for (StampedPose& p : est) p.t += fromSeconds(100.0);
  EXPECT_TRUE(associate(est, gt).empty());
  EXPECT_THROW(evaluate(est, gt), std::invalid_argument);
  EXPECT_THROW(computeErrors({}), std::invalid_argument);
}

TEST(Metrics, AlignmentNames) {
  for (const Alignment a : {Alignment::kNone, Alignment::kOrigin, Alignment::kSe2, Alignment::kSe3}) {
    EXPECT_EQ(parseAlignment(alignmentName(a)), a);
  }
  EXPECT_FALSE(parseAlignment("sim3"));
}

}  // namespace
}  // namespace mrio

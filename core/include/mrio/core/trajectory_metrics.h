#pragma once
// Trajectory evaluation: association with ground truth, alignment, absolute and relative errors,
// and closed-loop end-point error when no ground truth exists. Eigen only.
//
// Errors are estimate minus ground truth after mapping the estimate into the ground-truth world
// with the alignment T_gt_est. Yaw errors are wrapped to (-180, 180] degrees.
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "mrio/core/rig.h"
#include "mrio/core/time.h"
#include "mrio/core/trajectory.h"

namespace mrio {

/// How the estimate is mapped into the ground-truth world before absolute errors are taken.
enum class Alignment {
  kNone,    ///< frames already agree
  kOrigin,  ///< full SE(3) of the first matched pose: T = T_gt0 * T_est0^-1 (odometry-from-start)
  kSe2,     ///< least squares rotation about z + xy translation + z offset (ground robots)
  kSe3,     ///< least squares rigid transform without scale (Horn / Umeyama)
};
const char* alignmentName(Alignment a);
/// "none", "origin", "se2", "se3"; returns std::nullopt for anything else.
std::optional<Alignment> parseAlignment(const std::string& name);

/// One estimate pose and the ground truth interpolated at its time.
struct PoseMatch {
  Timestamp t = 0;
  Pose3 est;  ///< T_wb of the estimate (estimate world)
  Pose3 gt;   ///< T_wb of the ground truth (ground-truth world)
};

/// Linear position, slerp rotation; s in [0, 1].
Pose3 interpolatePose(const Pose3& a, const Pose3& b, double s);
/// Pose of a time-sorted trajectory at t, or nullopt when t is outside its span or no sample lies
/// within max_dt [s] of t (so long gaps are not bridged).
std::optional<Pose3> poseAt(const Trajectory& traj, Timestamp t, double max_dt = 0.05);
/// Matches every estimate pose (in time order) to the ground truth at its time; see poseAt.
/// Unsorted inputs are sorted by time.
std::vector<PoseMatch> associate(const Trajectory& est, const Trajectory& gt, double max_dt = 0.05);

/// T_gt_est that maps the estimate world into the ground-truth world. Positions drive se2/se3;
/// orientations enter with a tiny weight only to settle degenerate (stationary, straight) paths.
/// Throws std::invalid_argument on an empty match list (except for kNone).
Pose3 computeAlignment(const std::vector<PoseMatch>& matches, Alignment alignment);
/// Copy of the matches with every estimate pose replaced by T_gt_est * est.
std::vector<PoseMatch> applyAlignment(const std::vector<PoseMatch>& matches, const Pose3& T_gt_est);

/// Sum of distances between consecutive positions.
double pathLength(const Trajectory& traj);

struct EvalOptions {
  Alignment alignment = Alignment::kOrigin;
  /// [s] association tolerance, see poseAt
  double max_dt = 0.05;
  /// [m] RTE segment lengths; those longer than the path are skipped
  std::vector<double> segment_lengths = {10.0, 20.0, 50.0, 100.0};
  /// [m] ground-truth distance between RTE segment starts
  double segment_step = 1.0;
};

/// KITTI-style relative error for one segment length.
struct SegmentError {
  double length = 0.0;         ///< [m] nominal segment length
  std::size_t count = 0;       ///< segments evaluated
  double trans_pct = 0.0;      ///< mean relative translation error [% of distance travelled]
  double rot_deg_per_m = 0.0;  ///< mean relative rotation error [deg/m]
};

struct TrajectoryErrors {
  Alignment alignment = Alignment::kOrigin;
  Pose3 T_gt_est;         ///< alignment applied to the estimate
  std::size_t n_est = 0;  ///< estimate poses (set by evaluate)
  std::size_t n_gt = 0;   ///< ground-truth poses (set by evaluate)
  std::size_t n_matched = 0;
  double duration_s = 0.0;  ///< time between first and last match

  // Absolute errors over all matches after alignment.
  double rmse_2d = 0.0;       ///< [m] sqrt(mean(dx^2 + dy^2))
  double rmse_x = 0.0;        ///< [m]
  double rmse_y = 0.0;        ///< [m]
  double rmse_z = 0.0;        ///< [m]
  double rmse_yaw_deg = 0.0;  ///< [deg] wrapped yaw difference
  double rmse_rot_deg = 0.0;  ///< [deg] full rotation angle of R_gt^T R_est
  double ate_3d = 0.0;        ///< [m] sqrt(mean(|dp|^2))
  double mean_2d = 0.0;       ///< [m]
  double max_2d = 0.0;        ///< [m]

  double gt_path_length = 0.0;   ///< [m] over the matched ground-truth poses
  double est_path_length = 0.0;  ///< [m] over the matched estimate poses

  // Relative errors (alignment independent). NaN when the path is shorter than every segment length.
  double rte_pct = 0.0;        ///< mean over all segments of all lengths [%]
  double rre_deg_per_m = 0.0;  ///< [deg/m]
  std::size_t rte_segments = 0;
  std::vector<SegmentError> rte_by_length;  ///< lengths not longer than the path only

  // End of the run.
  double final_error_2d = 0.0;       ///< [m] after the chosen alignment
  double final_error_3d = 0.0;       ///< [m] after the chosen alignment
  double final_yaw_error_deg = 0.0;  ///< [deg] after the chosen alignment
  double final_drift_pct = 0.0;      ///< end 3D error after *origin* alignment / gt path length [%]
};

/// Relative errors: for every segment length L (not longer than the path) and every start pose spaced
/// `step` metres along the ground truth, the translation of the relative pose error between the start
/// and the first pose at least L further, divided by the ground-truth distance between them.
/// Fills rte_pct, rre_deg_per_m, rte_segments and rte_by_length of `out`.
void relativeErrors(const std::vector<PoseMatch>& matches, const std::vector<double>& lengths, double step,
                    TrajectoryErrors* out);

/// All metrics from already associated matches. Throws std::invalid_argument when empty.
TrajectoryErrors computeErrors(const std::vector<PoseMatch>& matches, const EvalOptions& options = {});
/// associate + computeErrors; throws std::invalid_argument when nothing matches.
TrajectoryErrors evaluate(const Trajectory& est, const Trajectory& gt, const EvalOptions& options = {});

/// One point of the error-over-distance series (for plots).
struct ErrorSample {
  Timestamp t = 0;
  double distance = 0.0;       ///< [m] travelled along the ground truth since the first match
  double error_2d = 0.0;       ///< [m]
  double error_3d = 0.0;       ///< [m]
  double yaw_error_deg = 0.0;  ///< [deg] signed, est - gt
};
std::vector<ErrorSample> errorOverDistance(const std::vector<PoseMatch>& matches, Alignment alignment);

/// End-point error of a run that returns to its start, without ground truth: the start pose is
/// taken as the true end pose.
struct ClosedLoopError {
  std::size_t n = 0;
  double duration_s = 0.0;
  double path_length = 0.0;    ///< [m]
  double error_2d = 0.0;       ///< [m] xy distance between first and last position
  double error_3d = 0.0;       ///< [m]
  double yaw_error_deg = 0.0;  ///< [deg] wrapped yaw(last) - yaw(first)
  double error_pct_2d = 0.0;   ///< error_2d / path_length [%] (NaN for zero path length)
  double error_pct_3d = 0.0;   ///< error_3d / path_length [%]
};
/// Throws std::invalid_argument for an empty trajectory.
ClosedLoopError closedLoop(const Trajectory& est);

}  // namespace mrio

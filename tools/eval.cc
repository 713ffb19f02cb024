// `mrio eval`: trajectory errors against ground truth (the paper's table) or, without ground truth,
// the closed-loop end-point error.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.h"
#include "mrio/core/conventions.h"
#include "mrio/core/options_visitor.h"
#include "mrio/core/so3.h"
#include "mrio/core/trajectory.h"
#include "mrio/core/trajectory_metrics.h"

namespace {

struct EvalArgs {
  std::string est;
  std::string gt;
  std::string align = "origin";
  double max_dt = 0.05;
  std::vector<double> segments = {10.0, 20.0, 50.0, 100.0};
  std::string series_csv;
  bool json = false;
};

// JSON helpers from the core; jsonNumber writes null for NaN (e.g. RTE on a short path).
using mrio::jsonEscape;
using mrio::jsonNumber;

// Table cell: fixed precision, "n/a" for undefined values.
std::string cell(double v, int precision) {
  return std::isfinite(v) ? fmt::format("{:.{}f}", v, precision) : "n/a";
}

void printRow(const std::vector<std::string>& header, const std::vector<std::string>& values) {
  std::string h = "|", sep = "|", row = "|";
  for (std::size_t i = 0; i < header.size(); ++i) {
    const std::size_t w = std::max(header[i].size(), values[i].size());
    h += fmt::format(" {:<{}} |", header[i], w);
    sep += fmt::format("-{:-<{}}-|", "", w);
    row += fmt::format(" {:>{}} |", values[i], w);
  }
  fmt::print("{}\n{}\n{}\n", h, sep, row);
}

mrio::Trajectory load(const std::string& path, const char* what) {
  mrio::Trajectory traj = mrio::readTum(path);
  if (traj.empty()) throw std::runtime_error(fmt::format("{} trajectory '{}' contains no poses", what, path));
  return traj;
}

void runClosedLoop(const EvalArgs& args, const mrio::Trajectory& est) {
  const mrio::ClosedLoopError r = mrio::closedLoop(est);
  if (args.json) {
    fmt::print(
        "{{\n  \"mode\": \"closed_loop\",\n  \"est\": {},\n  \"n_poses\": {},\n  \"duration_s\": {},\n",
        jsonEscape(args.est), r.n, jsonNumber(r.duration_s));
    fmt::print("  \"path_length_m\": {},\n  \"end_error_2d_m\": {},\n  \"end_error_3d_m\": {},\n",
               jsonNumber(r.path_length), jsonNumber(r.error_2d), jsonNumber(r.error_3d));
    fmt::print("  \"end_yaw_error_deg\": {},\n  \"end_error_pct_2d\": {},\n  \"end_error_pct_3d\": {}\n}}\n",
               jsonNumber(r.yaw_error_deg), jsonNumber(r.error_pct_2d), jsonNumber(r.error_pct_3d));
    return;
  }
  fmt::print(
      "Closed-loop end-point error of {} ({} poses, {:.1f} s; start pose taken as the true end pose)\n",
      args.est, r.n, r.duration_s);
  printRow({"Path [m]", "End error 2D [m]", "End error 3D [m]", "End yaw [deg]", "2D [% of path]",
            "3D [% of path]"},
           {cell(r.path_length, 2), cell(r.error_2d, 3), cell(r.error_3d, 3), cell(r.yaw_error_deg, 2),
            cell(r.error_pct_2d, 2), cell(r.error_pct_3d, 2)});
}

void writeSeries(const std::string& path, const std::vector<mrio::ErrorSample>& series) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (!f) throw std::runtime_error(fmt::format("cannot open '{}' for writing", path));
  fmt::print(f, "t_s,distance_m,error_2d_m,error_3d_m,yaw_error_deg\n");
  for (const mrio::ErrorSample& s : series) {
    fmt::print(f, "{},{:.6f},{:.6f},{:.6f},{:.6f}\n", mrio::formatTime(s.t), s.distance, s.error_2d,
               s.error_3d, s.yaw_error_deg);
  }
  const bool ok = std::fflush(f) == 0 && !std::ferror(f);
  std::fclose(f);
  if (!ok) throw std::runtime_error(fmt::format("error while writing '{}'", path));
}

void runAgainstGroundTruth(const EvalArgs& args, const mrio::Trajectory& est, const mrio::Trajectory& gt) {
  mrio::EvalOptions opt;
  opt.alignment = *mrio::parseAlignment(args.align);
  opt.max_dt = args.max_dt;
  opt.segment_lengths = args.segments;
  const std::vector<mrio::PoseMatch> matches = mrio::associate(est, gt, args.max_dt);
  if (matches.empty()) {
    throw std::runtime_error(fmt::format(
        "no estimate pose of '{}' ({} .. {} s) lies within the ground-truth span of '{}' ({} .. {} s) and "
        "{} s of a ground-truth sample; are both in the same clock?",
        args.est, mrio::formatTime(est.front().t), mrio::formatTime(est.back().t), args.gt,
        mrio::formatTime(gt.front().t), mrio::formatTime(gt.back().t), args.max_dt));
  }
  mrio::TrajectoryErrors r = mrio::computeErrors(matches, opt);
  r.n_est = est.size();
  r.n_gt = gt.size();
  if (!args.series_csv.empty()) writeSeries(args.series_csv, mrio::errorOverDistance(matches, opt.alignment));

  const Eigen::Vector3d& ap = r.T_gt_est.p;
  const double a_yaw = mrio::yawOf(r.T_gt_est.q) * mrio::kDegPerRad;
  if (args.json) {
    fmt::print("{{\n  \"mode\": \"ground_truth\",\n  \"est\": {},\n  \"gt\": {},\n  \"alignment\": \"{}\",\n",
               jsonEscape(args.est), jsonEscape(args.gt), mrio::alignmentName(r.alignment));
    fmt::print(
        "  \"max_dt_s\": {},\n  \"n_est\": {},\n  \"n_gt\": {},\n  \"n_matched\": {},\n  \"duration_s\": "
        "{},\n",
        jsonNumber(args.max_dt), r.n_est, r.n_gt, r.n_matched, jsonNumber(r.duration_s));
    fmt::print("  \"rmse_2d_m\": {},\n  \"rmse_x_m\": {},\n  \"rmse_y_m\": {},\n  \"rmse_z_m\": {},\n",
               jsonNumber(r.rmse_2d), jsonNumber(r.rmse_x), jsonNumber(r.rmse_y), jsonNumber(r.rmse_z));
    fmt::print(
        "  \"rmse_yaw_deg\": {},\n  \"rmse_rot_deg\": {},\n  \"ate_3d_m\": {},\n  \"mean_2d_m\": {},\n",
        jsonNumber(r.rmse_yaw_deg), jsonNumber(r.rmse_rot_deg), jsonNumber(r.ate_3d), jsonNumber(r.mean_2d));
    fmt::print("  \"max_2d_m\": {},\n  \"gt_path_length_m\": {},\n  \"est_path_length_m\": {},\n",
               jsonNumber(r.max_2d), jsonNumber(r.gt_path_length), jsonNumber(r.est_path_length));
    fmt::print(
        "  \"rte_pct\": {},\n  \"rre_deg_per_m\": {},\n  \"rte_segments\": {},\n  \"rte_by_length\": [",
        jsonNumber(r.rte_pct), jsonNumber(r.rre_deg_per_m), r.rte_segments);
    for (std::size_t i = 0; i < r.rte_by_length.size(); ++i) {
      const mrio::SegmentError& s = r.rte_by_length[i];
      fmt::print("{}\n    {{\"length_m\": {}, \"segments\": {}, \"trans_pct\": {}, \"rot_deg_per_m\": {}}}",
                 i ? "," : "", jsonNumber(s.length), s.count, jsonNumber(s.trans_pct),
                 jsonNumber(s.rot_deg_per_m));
    }
    fmt::print("{}],\n", r.rte_by_length.empty() ? "" : "\n  ");
    fmt::print("  \"final_error_2d_m\": {},\n  \"final_error_3d_m\": {},\n  \"final_yaw_error_deg\": {},\n",
               jsonNumber(r.final_error_2d), jsonNumber(r.final_error_3d), jsonNumber(r.final_yaw_error_deg));
    fmt::print("  \"final_drift_pct\": {},\n", jsonNumber(r.final_drift_pct));
    fmt::print(
        "  \"alignment_transform\": {{\"x\": {}, \"y\": {}, \"z\": {}, \"qx\": {}, \"qy\": {}, \"qz\": {}, "
        "\"qw\": {}, \"yaw_deg\": {}}}\n}}\n",
        jsonNumber(ap.x()), jsonNumber(ap.y()), jsonNumber(ap.z()), jsonNumber(r.T_gt_est.q.x()),
        jsonNumber(r.T_gt_est.q.y()), jsonNumber(r.T_gt_est.q.z()), jsonNumber(r.T_gt_est.q.w()),
        jsonNumber(a_yaw));
    return;
  }

  fmt::print("{} vs ground truth {}\n", args.est, args.gt);
  fmt::print("alignment {}, {} of {} estimate poses matched (max dt {:.3f} s) over {:.1f} s\n",
             mrio::alignmentName(r.alignment), r.n_matched, r.n_est, args.max_dt, r.duration_s);
  printRow({"2D RMSE [m]", "RMSE X [m]", "RMSE Y [m]", "RMSE Yaw [deg]", "ATE 3D [m]", "RTE [%]", "Path [m]"},
           {cell(r.rmse_2d, 2), cell(r.rmse_x, 2), cell(r.rmse_y, 2), cell(r.rmse_yaw_deg, 2),
            cell(r.ate_3d, 2), cell(r.rte_pct, 2), cell(r.gt_path_length, 1)});
  fmt::print("\nmax 2D error {} m, mean 2D error {} m, RMSE Z {} m, rotation RMSE {} deg\n",
             cell(r.max_2d, 3), cell(r.mean_2d, 3), cell(r.rmse_z, 3), cell(r.rmse_rot_deg, 2));
  fmt::print(
      "end: 2D error {} m, 3D error {} m, yaw error {} deg; drift from origin {} % of {} m "
      "(estimate path {} m)\n",
      cell(r.final_error_2d, 3), cell(r.final_error_3d, 3), cell(r.final_yaw_error_deg, 2),
      cell(r.final_drift_pct, 2), cell(r.gt_path_length, 1), cell(r.est_path_length, 1));
  if (r.rte_by_length.empty()) {
    fmt::print("RTE: path shorter than every segment length\n");
  } else {
    fmt::print("RTE by segment length:");
    for (const mrio::SegmentError& s : r.rte_by_length) {
      fmt::print("  {:g} m: {} % ({} segments, {} deg/m)", s.length, cell(s.trans_pct, 2), s.count,
                 cell(s.rot_deg_per_m, 4));
    }
    fmt::print("\n");
  }
  if (opt.alignment != mrio::Alignment::kNone) {
    fmt::print("alignment T_gt_est: p = ({:.3f}, {:.3f}, {:.3f}) m, yaw {:.2f} deg\n", ap.x(), ap.y(), ap.z(),
               a_yaw);
  }
}

void runEval(const EvalArgs& args) {
  try {
    const mrio::Trajectory est = load(args.est, "estimate");
    if (args.gt.empty()) {
      runClosedLoop(args, est);
    } else {
      runAgainstGroundTruth(args, est, load(args.gt, "ground-truth"));
    }
    std::fflush(stdout);
  } catch (const std::exception& e) {
    std::fflush(stdout);
    fmt::print(stderr, "mrio eval: error: {}\n", e.what());
    throw CLI::RuntimeError(2);  // app.exit() returns 2 without printing again
  }
}

}  // namespace

namespace mrio {

void registerEvalCommand(CLI::App& app) {
  auto args = std::make_shared<EvalArgs>();
  CLI::App* sub = app.add_subcommand(
      "eval",
      "Evaluate a TUM trajectory. With --gt: 2D RMSE, RMSE X/Y/yaw, 3D ATE, RTE and path length against "
      "ground truth. Without --gt: closed-loop end-point error (start pose taken as the true end pose).");
  sub->add_option("--est", args->est, "Estimated trajectory (TUM: t x y z qx qy qz qw)")->required();
  sub->add_option("--gt", args->gt,
                  "Ground-truth trajectory (TUM); omit for the closed-loop end-point error");
  sub->add_option(
         "--align", args->align,
         "How the estimate is mapped onto the ground truth: origin = first matched pose (full SE(3); "
         "odometry-from-start, the default), se2 = least-squares yaw + translation (ground robots), "
         "se3 = least-squares rigid transform, none = frames already agree")
      ->check(CLI::IsMember({"origin", "se2", "se3", "none"}))
      ->capture_default_str();
  sub->add_option(
         "--max-dt", args->max_dt,
         "[s] an estimate pose is matched when a ground-truth sample lies this close; ground truth is "
         "interpolated at its time")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_option("--segments", args->segments,
                  "[m] RTE segment lengths (those not longer than the path are used)")
      ->delimiter(',')
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_option("--series-csv", args->series_csv,
                  "Write the error over distance travelled (t, distance, 2D/3D/yaw error) as CSV for plots");
  sub->add_flag("--json", args->json, "Print JSON instead of a table");
  sub->callback([args]() { runEval(*args); });
}

}  // namespace mrio

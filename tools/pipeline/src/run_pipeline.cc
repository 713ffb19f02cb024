#include "mrio/pipeline/run_pipeline.h"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "mrio/core/trajectory.h"
#include "mrio/drivers/bag_reader.h"

namespace mrio {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

/// Output files, flushed as the run goes so a failure loses nothing already computed.
class RunWriter {
 public:
  explicit RunWriter(const std::string& dir) : dir_(dir) {
    std::filesystem::create_directories(dir);
    open(traj_, "trajectory.tum", "# t x y z qx qy qz qw (body pose in the odometry frame)\n");
    open(vel_, "velocity.csv",
         "t,vx_b,vy_b,vz_b,vx_w,vy_w,vz_w,radar_ok,radar_vx_b,radar_vy_b,radar_vz_b,radar_sx,radar_sy,radar_"
         "sz,"
         "static\n");
    open(bias_, "bias.csv", "t,bax,bay,baz,sigma_bax,sigma_bay,sigma_baz,bgx,bgy,bgz\n");
  }
  ~RunWriter() {
    main_row_.release();
    realtime_row_.release();
    for (FILE* f : {traj_, vel_, bias_, gt_, realtime_})
      if (f) std::fclose(f);
  }
  /// A smoother's real-time outputs go to trajectory_realtime.tum, its smoothed ones everywhere else.
  void setSmoother() {
    if (!realtime_)
      open(realtime_, "trajectory_realtime.tum", "# t x y z qx qy qz qw (real-time filter estimate)\n");
  }
  /// True for the outputs that make the trajectory, velocity, bias and map files.
  bool isMain(const EstimatorOutput& o) const { return !realtime_ || o.smoothed; }
  void write(const EstimatorOutput& o) {
    const NavState& s = o.state;
    const std::string tum = tumLine(StampedPose{s.t, {s.q_wb, s.p_wb}}) + "\n";
    if (!isMain(o)) {
      realtime_row_.put(s.t, {{realtime_, tum}});
      return;
    }
    const Eigen::Vector3d rs = s.radar_velocity_cov.diagonal().cwiseMax(0.0).cwiseSqrt();
    const Eigen::Vector3d sb = s.accel_bias_var.cwiseMax(0.0).cwiseSqrt();
    const std::string t = formatTime(s.t);
    std::string vel = fmt::format("{},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{},", t, s.v_b.x(), s.v_b.y(),
                                  s.v_b.z(), s.v_w.x(), s.v_w.y(), s.v_w.z(), s.has_radar_velocity ? 1 : 0);
    vel += fmt::format("{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{}\n", s.radar_velocity_b.x(),
                       s.radar_velocity_b.y(), s.radar_velocity_b.z(), rs.x(), rs.y(), rs.z(),
                       s.is_static ? 1 : 0);
    std::string bias = fmt::format("{},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.6f},{:.8f},{:.8f},{:.8f}\n", t,
                                   s.accel_bias.x(), s.accel_bias.y(), s.accel_bias.z(), sb.x(), sb.y(),
                                   sb.z(), s.gyro_bias.x(), s.gyro_bias.y(), s.gyro_bias.z());
    if (main_row_.put(s.t, {{traj_, tum}, {vel_, std::move(vel)}, {bias_, std::move(bias)}})) ++rows_;
  }
  void writeGroundTruth(const StampedPose& p) {
    if (!gt_) open(gt_, "groundtruth.tum", "# t x y z qx qy qz qw (ground truth from the bag)\n");
    std::fprintf(gt_, "%s\n", tumLine(p).c_str());
  }
  /// Writes the rows still held back (HeldRow) and flushes every file.
  void flush() {
    if (main_row_.release()) ++rows_;
    realtime_row_.release();
    for (FILE* f : {traj_, vel_, bias_, gt_, realtime_})
      if (f) std::fflush(f);
  }
  std::string path(const std::string& name) const { return (std::filesystem::path(dir_) / name).string(); }
  std::int64_t rows() const { return rows_; }
  bool hasGroundTruth() const { return gt_ != nullptr; }

 private:
  // Outputs that share a time (ekf-rio updates scan by scan, and scans of several radars can be
  // taken at one IMU time) make one row in each file: the last, the state after all of them. TUM
  // tools (evo, the TUM scripts) expect strictly increasing stamps, so a row is held back until a
  // later time arrives or the run ends.
  class HeldRow {
   public:
    using Lines = std::vector<std::pair<FILE*, std::string>>;
    /// Holds `lines` for time t; true when this wrote the held row of an earlier time.
    bool put(Timestamp t, Lines lines) {
      const bool wrote = t_ && *t_ != t && release();
      t_ = t;
      lines_ = std::move(lines);
      return wrote;
    }
    bool release() {
      if (!t_) return false;
      for (const auto& [f, line] : lines_)
        if (f) std::fputs(line.c_str(), f);
      t_.reset();
      return true;
    }

   private:
    std::optional<Timestamp> t_;
    Lines lines_;
  };
  void open(FILE*& f, const std::string& name, const char* header) {
    f = std::fopen(path(name).c_str(), "w");
    if (!f) throw std::runtime_error(path(name) + ": cannot open for writing");
    std::fputs(header, f);
  }
  std::string dir_;
  FILE* traj_ = nullptr;
  FILE* vel_ = nullptr;
  FILE* bias_ = nullptr;
  FILE* gt_ = nullptr;
  FILE* realtime_ = nullptr;
  HeldRow main_row_;
  HeldRow realtime_row_;
  std::int64_t rows_ = 0;
};

class Progress {
 public:
  explicit Progress(bool enabled) : enabled_(enabled && isatty(STDERR_FILENO)) {}
  void update(double fraction) {
    if (!enabled_) return;
    const int pct = static_cast<int>(100.0 * std::clamp(fraction, 0.0, 1.0));
    if (pct == last_) return;
    last_ = pct;
    const int bar = pct / 4;
    std::fprintf(stderr, "\r[%.*s%*s] %3d%%", bar, "=========================", 25 - bar, "", pct);
    if (pct == 100) std::fputc('\n', stderr);
  }

 private:
  bool enabled_;
  int last_ = -1;
};

std::string statsJson(const RunStats& stats) {
  std::string counters, timings;
  for (const auto& [k, v] : stats.counters())
    counters += fmt::format("{}{}: {}", counters.empty() ? "" : ", ", jsonEscape(k), v);
  for (const auto& [k, v] : stats.timings())
    timings += fmt::format("{}{}: {{\"total_s\": {}, \"calls\": {}, \"mean_us\": {}, \"max_us\": {}}}",
                           timings.empty() ? "" : ", ", jsonEscape(k), jsonNumber(v.total_s), v.calls,
                           jsonNumber(v.meanUs()), jsonNumber(1e6 * v.max_s));
  return fmt::format("{{\"counters\": {{{}}}, \"timings\": {{{}}}}}", counters, timings);
}

std::string stringList(const std::vector<std::string>& items) {
  std::string s;
  for (const auto& i : items) s += (s.empty() ? "" : ", ") + jsonEscape(i);
  return "[" + s + "]";
}

/// Why a run that went through the whole bag has no state: what reached the estimator, what the
/// reader dropped (e.g. late_dropped: beyond input.reorder_window_s) and the estimator's notes.
std::string noStatesError(const RunConfig& config, const RunResult& result, const RunStats& reader,
                          const std::vector<std::string>& estimator_notes) {
  std::vector<std::string> dropped;
  bool late = false;
  for (const auto& [key, n] : reader.counters()) {
    if (n <= 0 || key.find("dropped") == std::string::npos) continue;
    dropped.push_back(fmt::format("{} {}", key, n));
    late = late || key.find("late_dropped") != std::string::npos;
  }
  std::string msg =
      fmt::format("no states: {} output nothing ({} radar scans reached it over {:.1f} s of data)",
                  config.estimator, result.scans, result.data_duration_s);
  if (!dropped.empty()) msg += fmt::format("; the reader dropped {}", fmt::join(dropped, ", "));
  if (late)
    msg += fmt::format(
        " (late_dropped: header stamps further behind the messages already passed on than "
        "input.reorder_window_s = {} s; raise it if the recording delays a topic)",
        config.input.reorder_window_s);
  if (!estimator_notes.empty()) msg += fmt::format("; estimator: {}", fmt::join(estimator_notes, "; "));
  return msg;
}

// IMU gaps the estimators bridge with one step: said once per run, with the longest.
class ImuGaps {
 public:
  void add(Timestamp t) {
    if (last_ != 0) {
      const double gap = toSeconds(t - last_);
      if (gap > kGapS) {
        ++count_;
        total_s_ += gap;
        if (gap > longest_s_) {
          longest_s_ = gap;
          longest_at_ = last_;
        }
      }
    }
    last_ = t;
  }
  std::string warning() const {
    if (count_ == 0) return "";
    return fmt::format(
        "warning: {} IMU gap{} longer than {} s ({:.2f} s in all; the longest {:.2f} s after t={}); the "
        "estimators bridge each with one propagation step, so expect drift there",
        count_, count_ == 1 ? "" : "s", kGapS, total_s_, longest_s_, formatTime(longest_at_));
  }

 private:
  static constexpr double kGapS = 0.1;
  Timestamp last_ = 0, longest_at_ = 0;
  int count_ = 0;
  double total_s_ = 0.0, longest_s_ = 0.0;
};

}  // namespace

void addToEstimator(Estimator& estimator, const BagMessage& message) {
  if (const auto* imu = std::get_if<ImuSample>(&message))
    estimator.addImu(*imu);
  else if (const auto* scan = std::get_if<RadarScan>(&message))
    estimator.addRadarScan(*scan);
  else if (const auto* pressure = std::get_if<PressureSample>(&message))
    estimator.addPressure(*pressure);
}

RunResult runBag(const RunRequest& req) {
  RunResult result;
  std::unique_ptr<RunWriter> writer;
  std::unique_ptr<Estimator> estimator;
  std::unique_ptr<BagReader> reader;
  std::string config_json = "null";
  std::vector<std::string> notes;
  RunStats loop_stats;
  std::unique_ptr<RadarMap> map;
  std::size_t map_points = 0;
  try {
    writer = std::make_unique<RunWriter>(req.out_dir);
    const BagInventory inventory = inspectBag(req.bag);
    const ResolvedRun resolved = resolveRun(req.config, inventory, req.ground_truth_option);
    notes = resolved.notes;
    config_json = effectiveConfigJson(req.config, resolved);
    estimator =
        createEstimator(req.config.estimator, estimatorSettingsFor(req.config, resolved.rig), resolved.rig);
    if (estimator->emitsSmoothed()) writer->setSmoother();
    map = std::make_unique<RadarMap>(req.config.map);
    reader = std::make_unique<BagReader>(req.bag, resolved.input);
    result.trajectory_path = writer->path("trajectory.tum");

    // Time span for progress: the sensor topics' message counts give a cheap fraction.
    std::int64_t total_msgs = 0;
    for (const auto& t : inventory.topics)
      if (t.topic == resolved.input.imu_topic) total_msgs += t.message_count;
    Progress progress(req.progress);

    const auto drain = [&]() {
      for (EstimatorOutput& o : estimator->takeOutputs()) {
        writer->write(o);
        if (writer->isMain(o)) map->add({o.state.q_wb, o.state.p_wb}, o.inliers_b);
      }
    };
    const auto t_loop = Clock::now();
    double t_est = 0.0;
    Timestamp t_first = 0, t_last = 0;
    bool any = false;
    std::int64_t imu_count = 0;
    ImuGaps imu_gaps;
    BagMessage msg;
    while (reader->next(&msg)) {
      if (auto* gt = std::get_if<GroundTruthPose>(&msg)) {
        writer->writeGroundTruth(gt->pose);
        continue;
      }
      const Timestamp t = messageTime(msg);
      if (std::holds_alternative<ImuSample>(msg)) {
        imu_gaps.add(t);
        ++imu_count;
      } else if (std::holds_alternative<RadarScan>(msg)) {
        ++result.scans;
      }
      const auto t0 = Clock::now();
      addToEstimator(*estimator, msg);
      t_est += since(t0);
      if (!any) t_first = t;
      any = true;
      t_last = std::max(t_last, t);
      drain();
      if (total_msgs > 0 && (imu_count & 255) == 0)
        progress.update(static_cast<double>(imu_count) / total_msgs);
    }
    const auto t0 = Clock::now();
    estimator->finish();
    t_est += since(t0);
    drain();
    progress.update(1.0);
    result.loop_s = since(t_loop);
    result.estimator_s = t_est;
    result.data_duration_s = any ? toSeconds(t_last - t_first) : 0.0;
    result.data_start = t_first;
    result.data_end = t_last;
    writer->flush();
    if (req.config.map.enabled) map_points = map->writePcd(writer->path("map.pcd"));
    result.input_warnings = reader->notes();
    if (const std::string gaps = imu_gaps.warning(); !gaps.empty()) result.input_warnings.push_back(gaps);
    result.ok = true;
  } catch (const std::exception& e) {
    result.error = e.what();
    if (estimator) {
      try {
        estimator->finish();
        for (EstimatorOutput& o : estimator->takeOutputs()) writer->write(o);
      } catch (const std::exception&) {
        // keep the first error; outputs so far are already flushed below
      }
    }
  }
  if (writer) {
    writer->flush();
    result.states = writer->rows();
    if (result.ok && result.states == 0) {
      result.ok = false;
      result.error = noStatesError(req.config, result, reader ? reader->stats() : RunStats{},
                                   estimator ? estimator->notes() : std::vector<std::string>{});
    }
    if (writer->hasGroundTruth()) result.ground_truth_path = writer->path("groundtruth.tum");
    result.summary_path = writer->path("summary.json");
    std::ofstream sum(result.summary_path);
    const RunStats empty;
    const std::string reader_stats = statsJson(reader ? reader->stats() : empty);
    const std::string est_stats = statsJson(estimator ? estimator->stats() : empty);
    std::vector<std::string> est_notes = estimator ? estimator->notes() : std::vector<std::string>{};
    result.estimator_notes = est_notes;
    const double per_scan_us =
        result.scans ? 1e6 * result.estimator_s / static_cast<double>(result.scans) : 0.0;
    sum << fmt::format(
        "{{\n  \"ok\": {},\n  \"error\": {},\n  \"bag\": {},\n  \"estimator\": {},\n  \"discovered\": {},\n"
        "  \"input_warnings\": {},\n"
        "  \"estimator_notes\": {},\n  \"data_duration_s\": {},\n  \"loop_s\": {},\n  \"estimator_s\": {},\n"
        "  \"real_time_factor_loop\": {},\n  \"real_time_factor_estimator\": {},\n  "
        "\"estimator_us_per_scan\": {},\n"
        "  \"states\": {},\n  \"radar_scans\": {},\n  \"map_points_raw\": {},\n  \"map_points_written\": "
        "{},\n"
        "  \"reader\": {},\n  \"estimator_stats\": {},\n  \"config\": {}\n}}\n",
        result.ok ? "true" : "false", result.ok ? "null" : jsonEscape(result.error), jsonEscape(req.bag),
        jsonEscape(req.config.estimator), stringList(notes), stringList(result.input_warnings),
        stringList(est_notes), jsonNumber(result.data_duration_s), jsonNumber(result.loop_s),
        jsonNumber(result.estimator_s), jsonNumber(result.realTimeFactor()),
        jsonNumber(result.estimatorRealTimeFactor()), jsonNumber(per_scan_us), result.states, result.scans,
        map ? map->rawSize() : 0, map_points, reader_stats, est_stats, config_json);
  }
  return result;
}

}  // namespace mrio

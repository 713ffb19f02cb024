#include "mrio/pipeline/compare.h"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <map>
#include <set>
#include <stdexcept>
#include <thread>

#include "mrio/core/conventions.h"

namespace mrio {

namespace fs = std::filesystem;

namespace {

std::string bagStem(const std::string& bag) { return fs::path(bag).stem().string(); }

void writeErrorSeries(const std::string& path, const std::vector<ErrorSample>& series) {
  FILE* f = std::fopen(path.c_str(), "w");
  if (!f) return;
  std::fprintf(f, "t,distance,error_2d,error_3d,yaw_error_deg\n");
  for (const ErrorSample& e : series)
    std::fprintf(f, "%s,%.4f,%.5f,%.5f,%.4f\n", formatTime(e.t).c_str(), e.distance, e.error_2d, e.error_3d,
                 e.yaw_error_deg);
  std::fclose(f);
}

void evaluateRow(CompareRow& row, Alignment alignment) {
  if (!row.run.ok && row.run.states == 0) return;
  try {
    const Trajectory est = readTum(row.run.trajectory_path);
    if (est.empty()) {
      row.eval_error = "no states";
      return;
    }
    row.loop = closedLoop(est);
    const Trajectory gt =
        row.run.ground_truth_path.empty() ? Trajectory{} : readTum(row.run.ground_truth_path);
    const RunCoverage c = coverageOf(est, gt, row.run.data_start, row.run.data_end);
    row.coverage = c.fraction;
    row.coverage_by_path = c.by_path;
    row.start_offset_s = c.start_offset_s;
    if (!row.run.ground_truth_path.empty()) {
      EvalOptions opt;
      opt.alignment = alignment;
      row.errors = evaluate(est, gt, opt);
      writeErrorSeries((fs::path(row.run_dir) / "errors.csv").string(),
                       errorOverDistance(associate(est, gt, opt.max_dt), alignment));
    }
  } catch (const std::exception& e) {
    row.eval_error = e.what();
  }
}

/// The true biases beside a simulated bag, if it has them: `mrio sim` writes FILE.json,
/// tools/scripts/independent_sim.py FILE.truth.json (nullopt too for some other JSON there).
std::optional<TrueBiasHistory> trueBiasesOf(const std::string& bag) {
  for (const char* ext : {".json", ".truth.json"}) {
    const fs::path sidecar = fs::path(bag).replace_extension(ext);
    if (fs::exists(sidecar)) return readSimSidecar(sidecar.string());
  }
  return std::nullopt;
}

void evaluateBias(CompareRow& row, const std::optional<TrueBiasHistory>& truth) {
  if (row.run.states == 0 || !truth) return;
  try {
    row.bias = biasErrors((fs::path(row.run_dir) / "bias.csv").string(), *truth, kBiasAfterS);
  } catch (const std::exception& e) {
    if (row.eval_error.empty()) row.eval_error = e.what();
  }
}

std::string findPlotScript() {
  std::vector<fs::path> candidates;
  if (const char* env = std::getenv("MRIO_PLOT_SCRIPT")) candidates.emplace_back(env);
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    candidates.push_back(exe.parent_path() / "../share/mrio/tools/plot_run.py");
    candidates.push_back(exe.parent_path() / "../../tools/plot_run.py");  // build tree: build/tools/mrio
  }
  candidates.emplace_back(fs::path(MRIO_SOURCE_DIR) / "tools/plot_run.py");
  for (const fs::path& p : candidates)
    if (fs::exists(p)) return fs::weakly_canonical(p).string();
  return "";
}

std::string shellQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

}  // namespace

RunCoverage coverageOf(const Trajectory& est, const Trajectory& gt, Timestamp data_start,
                       Timestamp data_end) {
  if (est.empty()) throw std::invalid_argument("coverageOf: empty estimate");
  Timestamp est_first = est.front().t, est_last = est.front().t;
  for (const StampedPose& p : est) {
    est_first = std::min(est_first, p.t);
    est_last = std::max(est_last, p.t);
  }
  // [m] ground truth driven inside [from, to]: segments with both ends inside.
  const auto path = [&](Timestamp from, Timestamp to) {
    double length = 0.0;
    for (std::size_t i = 1; i < gt.size(); ++i)
      if (gt[i - 1].t >= from && gt[i].t <= to) length += (gt[i].T_wb.p - gt[i - 1].T_wb.p).norm();
    return length;
  };
  RunCoverage c;
  c.start_offset_s = toSeconds(est_first - data_start);
  const Timestamp from = std::max(est_first, data_start), to = std::min(est_last, data_end);
  const double data_path = path(data_start, data_end);
  if (data_path >= kCoveragePathMinM) {
    c.by_path = true;
    c.fraction = to > from ? std::min(1.0, path(from, to) / data_path) : 0.0;
  } else {
    const double data_s = toSeconds(data_end - data_start);
    c.fraction = data_s > 0.0 && to > from ? std::min(1.0, toSeconds(to - from) / data_s) : 0.0;
  }
  return c;
}

std::string rowFailure(const CompareRow& row) {
  if (!row.run.ok) return row.run.error.empty() ? "failed without an error message" : row.run.error;
  if (!row.loop) return row.eval_error.empty() ? "no states" : row.eval_error;
  if (!row.run.ground_truth_path.empty() && !row.errors)
    return row.eval_error.empty() ? "not evaluated against the ground truth" : row.eval_error;
  return "";
}

std::vector<std::string> bagFolders(const std::vector<std::string>& bags) {
  std::map<std::string, std::set<std::string>> paths_by_stem;  // distinct bags sharing a stem
  for (const std::string& bag : bags)
    paths_by_stem[bagStem(bag)].insert(fs::absolute(bag).lexically_normal().string());
  std::set<std::string> taken;
  std::vector<std::string> out;
  for (const std::string& bag : bags) {
    std::string name = bagStem(bag);
    if (paths_by_stem[name].size() > 1) {
      const std::string parent = fs::absolute(bag).lexically_normal().parent_path().filename().string();
      if (!parent.empty()) name = parent + "_" + name;
    }
    std::string unique = name;
    for (int k = 2; taken.count(unique); ++k) unique = fmt::format("{}_{}", name, k);
    taken.insert(unique);
    out.push_back(unique);
  }
  return out;
}

std::vector<CompareRow> compareRuns(const CompareRequest& req) {
  std::vector<CompareRow> rows;
  const std::vector<std::string> folders = bagFolders(req.bags);
  for (std::size_t b = 0; b < req.bags.size(); ++b)
    for (const std::string& est : req.estimators) {
      CompareRow row;
      row.bag = req.bags[b];
      row.estimator = est;
      row.bag_dir = (fs::path(req.out_dir) / folders[b]).string();
      row.run_dir = (fs::path(row.bag_dir) / est).string();
      rows.push_back(row);
    }
  // Each bag's sidecar is read once, before the runs; the workers only read the map.
  std::map<std::string, std::optional<TrueBiasHistory>> truths;
  for (const std::string& bag : req.bags) truths.emplace(bag, trueBiasesOf(bag));
  const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
  const unsigned jobs = std::min<unsigned>(req.jobs > 0 ? static_cast<unsigned>(req.jobs) : hw,
                                           static_cast<unsigned>(std::max<std::size_t>(1, rows.size())));
  std::atomic<std::size_t> next{0};
  auto worker = [&]() {
    for (std::size_t i = next++; i < rows.size(); i = next++) {
      CompareRow& row = rows[i];
      RunRequest run;
      run.bag = row.bag;
      run.config = req.config;
      run.config.estimator = row.estimator;
      if (run.config.input.ground_truth_topic.empty()) {
        run.config.input.ground_truth_topic = req.ground_truth_topic;
        run.ground_truth_option = req.ground_truth_option;
      }
      run.out_dir = row.run_dir;
      run.progress = false;
      row.run = runBag(run);
      evaluateRow(row, req.alignment);
      evaluateBias(row, truths.at(row.bag));
    }
  };
  std::vector<std::thread> threads;
  for (unsigned j = 0; j < jobs; ++j) threads.emplace_back(worker);
  for (auto& t : threads) t.join();
  return rows;
}

namespace {

bool lowCoverage(const CompareRow& r) { return std::isfinite(r.coverage) && r.coverage < kMinCoverage; }

std::string formatNumber(double v, int prec) {
  return std::isfinite(v) ? fmt::format("{:.{}f}", v, prec) : "-";
}

double meanOf(const std::vector<double>& v) {
  double sum = 0.0;
  int n = 0;
  for (double x : v)
    if (std::isfinite(x)) sum += x, ++n;
  return n > 0 ? sum / n : std::numeric_limits<double>::quiet_NaN();
}

double medianOf(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const std::size_t h = v.size() / 2;
  return v.size() % 2 == 1 ? v[h] : 0.5 * (v[h - 1] + v[h]);
}

}  // namespace

std::string formatCompareTables(const std::vector<CompareRow>& rows) {
  std::map<std::string, std::vector<const CompareRow*>> by_bag;  // by folder: the same bag twice is two
  std::vector<std::string> order;
  for (const CompareRow& r : rows) {
    if (!by_bag.count(r.bag_dir)) order.push_back(r.bag_dir);
    by_bag[r.bag_dir].push_back(&r);
  }
  std::string out;
  const auto num = formatNumber;
  const auto low = [](const CompareRow* r) { return lowCoverage(*r); };
  const auto coverage = [&](const CompareRow* r) {
    return std::isfinite(r->coverage) ? fmt::format("{:.1f}{}", 100.0 * r->coverage, low(r) ? " LOW" : "")
                                      : std::string("-");
  };
  for (const std::string& dir : order) {
    const auto& list = by_bag[dir];
    const bool any_gt =
        std::any_of(list.begin(), list.end(), [](const CompareRow* r) { return r->errors.has_value(); });
    out += fmt::format("\n{} (runs in {}/)\n", list.front()->bag, dir);
    if (any_gt) {
      out +=
          "| Method | 2D RMSE [m] | RMSE X [m] | RMSE Y [m] | RMSE Yaw [deg] | 3D ATE [m] | RTE [%] | Path "
          "[m] | Coverage [%] | Real time x |\n|---|---|---|---|---|---|---|---|---|---|\n";
      for (const CompareRow* r : list) {
        if (!r->errors) {
          out += fmt::format("| {} | failed: {} |\n", r->estimator, rowFailure(*r));
          continue;
        }
        const TrajectoryErrors& e = *r->errors;
        out += fmt::format("| {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.0f} |\n", r->estimator,
                           num(e.rmse_2d, 3), num(e.rmse_x, 3), num(e.rmse_y, 3), num(e.rmse_yaw_deg, 2),
                           num(e.ate_3d, 3), num(e.rte_pct, 2), num(e.gt_path_length, 1), coverage(r),
                           r->run.realTimeFactor());
      }
    } else {
      out +=
          "| Method | Path [m] | End error 2D [m] | End error 3D [m] | End yaw [deg] | 2D [% of path] | "
          "Coverage [%] | Real time x |\n|---|---|---|---|---|---|---|---|\n";
      for (const CompareRow* r : list) {
        if (!r->loop) {
          out += fmt::format("| {} | failed: {} |\n", r->estimator, rowFailure(*r));
          continue;
        }
        const ClosedLoopError& l = *r->loop;
        out += fmt::format("| {} | {} | {} | {} | {} | {} | {} | {:.0f} |\n", r->estimator,
                           num(l.path_length, 2), num(l.error_2d, 3), num(l.error_3d, 3),
                           num(l.yaw_error_deg, 2), num(l.error_pct_2d, 2), coverage(r),
                           r->run.realTimeFactor());
      }
      if (std::any_of(list.begin(), list.end(), [](const CompareRow* r) { return r->loop.has_value(); }))
        out += "(no ground truth: closed-loop end error, the start pose taken as the true end pose)\n";
    }
    for (const CompareRow* r : list) {
      if (low(r))
        out += fmt::format(
            "LOW coverage: {} covers only {:.1f} % of the {} (first state {:.1f} s into the data); its "
            "figures are over that part only, not comparable with rows covering the whole run\n",
            r->estimator, 100.0 * r->coverage, r->coverage_by_path ? "ground-truth path" : "data duration",
            r->start_offset_s);
      if (!r->run.ok && r->loop)
        out += fmt::format("FAILED part-way: {} after {} states: {}\n", r->estimator, r->run.states,
                           r->run.error);
    }
    if (std::any_of(list.begin(), list.end(), [](const CompareRow* r) { return r->bias.has_value(); })) {
      out += fmt::format("\n| Method | Accel bias RMS [m/s^2] | Gyro bias RMS [deg/s] |\n|---|---|---|\n");
      for (const CompareRow* r : list)
        if (r->bias)
          out += fmt::format("| {} | {} | {} |\n", r->estimator, num(r->bias->accel_rms, 4),
                             num(r->bias->gyro_rms * kDegPerRad, 4));
      out += fmt::format("(against the simulator's true biases, after the first {:.0f} s)\n", kBiasAfterS);
    }
  }
  return out;
}

std::string formatCompareSummary(const std::vector<CompareRow>& rows) {
  std::set<std::string> bags;
  for (const CompareRow& r : rows) bags.insert(r.bag_dir);
  if (bags.size() < 2) return "";
  std::vector<std::string> order;  // estimators in the order they were asked for
  std::map<std::string, std::vector<const CompareRow*>> by_est;
  for (const CompareRow& r : rows) {
    if (!by_est.count(r.estimator)) order.push_back(r.estimator);
    by_est[r.estimator].push_back(&r);
  }
  const bool any_gt = std::any_of(rows.begin(), rows.end(), [](const CompareRow& r) { return r.errors; });
  std::string out = fmt::format("\nOver {} bags (mean of the per-bag figures):\n", bags.size());
  out +=
      any_gt
          ? "| Method | Runs | Mean 2D RMSE [m] | Median 2D RMSE [m] | Worst 2D RMSE [m] | Mean 3D ATE [m] | "
            "Mean RTE [%] | Mean accel bias [m/s^2] | Mean gyro bias [deg/s] | Real time x (median) "
            "|\n|---|---|---|---|---|---|---|---|---|---|\n"
          : "| Method | Runs | Mean end 2D [m] | Worst end 2D [m] | Mean end 3D [m] | Mean end 2D [% of "
            "path] | Real time x (median) |\n|---|---|---|---|---|---|---|\n";
  // The row's plan-view figure: 2D RMSE with ground truth, else the closed-loop end error.
  const auto plan_error = [any_gt](const CompareRow& r) {
    return any_gt ? r.errors->rmse_2d : r.loop->error_2d;
  };
  std::vector<std::string> left_out;
  for (const std::string& est : order) {
    std::vector<double> e2d, e3d, rte, acc, gyr, rtf, pct;
    const CompareRow* worst = nullptr;
    for (const CompareRow* r : by_est[est]) {
      const std::string why = rowFailure(*r);
      const bool usable = why.empty() && (any_gt ? r->errors.has_value() : r->loop.has_value());
      if (!usable || lowCoverage(*r)) {
        left_out.push_back(
            fmt::format("{} on {}: {}", est, r->bag,
                        !usable ? (why.empty() ? "no ground truth" : why)
                                : fmt::format("covers only {:.1f} % of the run", 100.0 * r->coverage)));
        continue;
      }
      if (!worst || plan_error(*r) > plan_error(*worst)) worst = r;
      e2d.push_back(plan_error(*r));
      if (any_gt) {
        e3d.push_back(r->errors->ate_3d);
        rte.push_back(r->errors->rte_pct);
      } else {
        e3d.push_back(r->loop->error_3d);
        pct.push_back(r->loop->error_pct_2d);
      }
      if (r->bias) {
        acc.push_back(r->bias->accel_rms);
        gyr.push_back(r->bias->gyro_rms * kDegPerRad);
      }
      rtf.push_back(r->run.realTimeFactor());
    }
    const std::string runs = fmt::format("{} of {}", e2d.size(), by_est[est].size());
    const std::string worst_cell = worst ? fmt::format("{} ({})", formatNumber(plan_error(*worst), 3),
                                                       fs::path(worst->bag_dir).filename().string())
                                         : "-";
    if (any_gt)
      out += fmt::format("| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n", est, runs,
                         formatNumber(meanOf(e2d), 3), formatNumber(medianOf(e2d), 3), worst_cell,
                         formatNumber(meanOf(e3d), 3), formatNumber(meanOf(rte), 2),
                         formatNumber(meanOf(acc), 4), formatNumber(meanOf(gyr), 4),
                         formatNumber(medianOf(rtf), 0));
    else
      out += fmt::format("| {} | {} | {} | {} | {} | {} | {} |\n", est, runs, formatNumber(meanOf(e2d), 3),
                         worst_cell, formatNumber(meanOf(e3d), 3), formatNumber(meanOf(pct), 2),
                         formatNumber(medianOf(rtf), 0));
  }
  if (!any_gt)
    out += "(no ground truth: closed-loop end errors, the start pose taken as the true end pose)\n";
  for (const std::string& s : left_out) out += "left out: " + s + "\n";
  return out;
}

void writeCompareCsv(const std::vector<CompareRow>& rows, const std::string& path) {
  std::string text =
      "bag,estimator,run_dir,ok,rmse_2d_m,rmse_x_m,rmse_y_m,rmse_yaw_deg,ate_3d_m,rte_pct,gt_path_m,"
      "end_2d_m,end_3d_m,end_yaw_deg,path_m,coverage_pct,accel_bias_rms,gyro_bias_rms_deg_s,real_time_factor,"
      "failure\n";
  const auto num = [](double v) { return std::isfinite(v) ? fmt::format("{:.6g}", v) : std::string(); };
  const auto quoted = [](const std::string& s) {
    std::string q = "\"";
    for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c == '\n' ? ' ' : c);
    return q + "\"";
  };
  for (const CompareRow& r : rows) {
    const std::string why = rowFailure(r);
    text += fmt::format("{},{},{},{},", quoted(r.bag), quoted(r.estimator), quoted(r.run_dir),
                        why.empty() ? 1 : 0);
    if (r.errors)
      text += fmt::format("{},{},{},{},{},{},{},", num(r.errors->rmse_2d), num(r.errors->rmse_x),
                          num(r.errors->rmse_y), num(r.errors->rmse_yaw_deg), num(r.errors->ate_3d),
                          num(r.errors->rte_pct), num(r.errors->gt_path_length));
    else
      text += ",,,,,,,";
    if (r.loop)
      text += fmt::format("{},{},{},{},", num(r.loop->error_2d), num(r.loop->error_3d),
                          num(r.loop->yaw_error_deg), num(r.loop->path_length));
    else
      text += ",,,,";
    text += fmt::format("{},", num(100.0 * r.coverage));
    text += r.bias ? fmt::format("{},{},", num(r.bias->accel_rms), num(r.bias->gyro_rms * kDegPerRad)) : ",,";
    text += fmt::format("{},{}\n", r.run.states > 0 ? num(r.run.realTimeFactor()) : "", quoted(why));
  }
  FILE* f = std::fopen(path.c_str(), "w");
  if (!f) throw std::runtime_error(fmt::format("{}: cannot be written", path));
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  if (std::fclose(f) != 0 || !ok) throw std::runtime_error(fmt::format("{}: write failed", path));
}

std::vector<std::string> plotComparison(const std::vector<CompareRow>& rows, const std::string& out_dir,
                                        std::vector<std::string>* notes) {
  std::vector<std::string> written;
  const std::string script = findPlotScript();
  if (script.empty()) {
    if (notes) notes->push_back("plots skipped: tools/plot_run.py not found (set MRIO_PLOT_SCRIPT)");
    return written;
  }
  const char* python = "/usr/bin/python3";  // Debian's interpreter sees python3-matplotlib
  if (access(python, X_OK) != 0 ||
      std::system("/usr/bin/python3 -c 'import matplotlib, numpy' >/dev/null 2>&1") != 0) {
    if (notes) notes->push_back("plots skipped: /usr/bin/python3 with python3-matplotlib is missing");
    return written;
  }
  std::map<std::string, std::vector<const CompareRow*>> by_bag;  // by folder, see bagFolders
  for (const CompareRow& r : rows)
    if (r.run.states > 0) by_bag[r.bag_dir].push_back(&r);
  for (const auto& [dir, list] : by_bag) {
    const std::string& bag = list.front()->bag;
    const std::string folder = fs::path(dir).filename().string();
    const std::string png = (fs::path(out_dir) / (folder + ".png")).string();
    std::string cmd = std::string(python) + " " + shellQuote(script) + " " + shellQuote(png);
    for (const CompareRow* r : list) cmd += " " + shellQuote(r->run_dir);
    if (!list.front()->run.ground_truth_path.empty())
      cmd += " --gt " + shellQuote(list.front()->run.ground_truth_path);
    const fs::path sidecar = fs::path(bag).replace_extension(".json");  // plot_run.py reads `mrio sim`'s
    if (fs::exists(sidecar)) cmd += " --truth " + shellQuote(sidecar.string());
    cmd += " --title " + shellQuote(folder) + " >/dev/null 2>&1";
    if (std::system(cmd.c_str()) == 0) {
      written.push_back(png);
    } else if (notes) {
      notes->push_back("plot failed for " + bag + ": " + cmd);
    }
  }
  return written;
}

}  // namespace mrio

#include "mrio/pipeline/compare.h"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <thread>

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
    if (!row.run.ground_truth_path.empty()) {
      const Trajectory gt = readTum(row.run.ground_truth_path);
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

// `mrio sim` writes FILE.json beside FILE.bag with the true bias history.
fs::path sidecarOf(const std::string& bag) { return fs::path(bag).replace_extension(".json"); }

/// The sidecar's true biases, if the bag has one (nullopt too for some other JSON beside it).
std::optional<TrueBiasHistory> trueBiasesOf(const std::string& bag) {
  const fs::path sidecar = sidecarOf(bag);
  if (!fs::exists(sidecar)) return std::nullopt;
  return readSimSidecar(sidecar.string());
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

std::vector<CompareRow> compareRuns(const CompareRequest& req) {
  std::vector<CompareRow> rows;
  for (const std::string& bag : req.bags)
    for (const std::string& est : req.estimators) {
      CompareRow row;
      row.bag = bag;
      row.estimator = est;
      row.run_dir = (fs::path(req.out_dir) / bagStem(bag) / est).string();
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
      if (run.config.input.ground_truth_topic.empty())
        run.config.input.ground_truth_topic = req.ground_truth_topic;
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

std::string formatCompareTables(const std::vector<CompareRow>& rows) {
  std::map<std::string, std::vector<const CompareRow*>> by_bag;
  std::vector<std::string> order;
  for (const CompareRow& r : rows) {
    if (!by_bag.count(r.bag)) order.push_back(r.bag);
    by_bag[r.bag].push_back(&r);
  }
  std::string out;
  const auto num = [](double v, int prec) {
    return std::isfinite(v) ? fmt::format("{:.{}f}", v, prec) : "-";
  };
  for (const std::string& bag : order) {
    const auto& list = by_bag[bag];
    const bool any_gt =
        std::any_of(list.begin(), list.end(), [](const CompareRow* r) { return r->errors.has_value(); });
    out += fmt::format("\n{}\n", bag);
    if (any_gt) {
      out +=
          "| Method | 2D RMSE [m] | RMSE X [m] | RMSE Y [m] | RMSE Yaw [deg] | 3D ATE [m] | RTE [%] | Path "
          "[m] | "
          "Real time x |\n|---|---|---|---|---|---|---|---|---|\n";
      for (const CompareRow* r : list) {
        if (!r->errors) {
          out += fmt::format("| {} | failed: {} |\n", r->estimator, r->run.ok ? r->eval_error : r->run.error);
          continue;
        }
        const TrajectoryErrors& e = *r->errors;
        out += fmt::format("| {} | {} | {} | {} | {} | {} | {} | {} | {:.0f} |\n", r->estimator,
                           num(e.rmse_2d, 3), num(e.rmse_x, 3), num(e.rmse_y, 3), num(e.rmse_yaw_deg, 2),
                           num(e.ate_3d, 3), num(e.rte_pct, 2), num(e.gt_path_length, 1),
                           r->run.realTimeFactor());
      }
    } else {
      out +=
          "| Method | Path [m] | End error 2D [m] | End error 3D [m] | End yaw [deg] | 2D [% of path] | Real "
          "time x "
          "|\n|---|---|---|---|---|---|---|\n";
      for (const CompareRow* r : list) {
        if (!r->loop) {
          out += fmt::format("| {} | failed: {} |\n", r->estimator, r->run.ok ? r->eval_error : r->run.error);
          continue;
        }
        const ClosedLoopError& l = *r->loop;
        out += fmt::format("| {} | {} | {} | {} | {} | {} | {:.0f} |\n", r->estimator, num(l.path_length, 2),
                           num(l.error_2d, 3), num(l.error_3d, 3), num(l.yaw_error_deg, 2),
                           num(l.error_pct_2d, 2), r->run.realTimeFactor());
      }
      out += "(no ground truth: closed-loop end error, the start pose taken as the true end pose)\n";
    }
    if (std::any_of(list.begin(), list.end(), [](const CompareRow* r) { return r->bias.has_value(); })) {
      out += fmt::format("\n| Method | Accel bias RMS [m/s^2] | Gyro bias RMS [deg/s] |\n|---|---|---|\n");
      for (const CompareRow* r : list)
        if (r->bias)
          out += fmt::format("| {} | {} | {} |\n", r->estimator, num(r->bias->accel_rms, 4),
                             num(r->bias->gyro_rms * (180.0 / 3.14159265358979323846), 4));
      out += fmt::format("(against the simulator's true biases, after the first {:.0f} s)\n", kBiasAfterS);
    }
  }
  return out;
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
  std::map<std::string, std::vector<const CompareRow*>> by_bag;
  for (const CompareRow& r : rows)
    if (r.run.states > 0) by_bag[r.bag].push_back(&r);
  for (const auto& [bag, list] : by_bag) {
    const std::string png = (fs::path(out_dir) / (bagStem(bag) + ".png")).string();
    std::string cmd = std::string(python) + " " + shellQuote(script) + " " + shellQuote(png);
    for (const CompareRow* r : list) cmd += " " + shellQuote(r->run_dir);
    if (!list.front()->run.ground_truth_path.empty())
      cmd += " --gt " + shellQuote(list.front()->run.ground_truth_path);
    const fs::path sidecar = sidecarOf(bag);
    if (fs::exists(sidecar)) cmd += " --truth " + shellQuote(sidecar.string());
    cmd += " --title " + shellQuote(bagStem(bag)) + " >/dev/null 2>&1";
    if (std::system(cmd.c_str()) == 0) {
      written.push_back(png);
    } else if (notes) {
      notes->push_back("plot failed for " + bag + ": " + cmd);
    }
  }
  return written;
}

}  // namespace mrio

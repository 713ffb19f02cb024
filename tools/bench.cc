// `mrio bench BAG [--config FILE] [--estimators a,b] [--repeat N]`: speed of each estimator on a
// bag held in memory (bag reading excluded), as real-time factors and as ratios to the first
// estimator listed, measured in the same process; plus each one's closed-loop end error.
#include <fmt/format.h>

#include <algorithm>
#include <chrono>

#include "commands.h"
#include "mrio/core/trajectory_metrics.h"
#include "mrio/drivers/bag_reader.h"
#include "mrio/pipeline/run_config.h"
#include "mrio/pipeline/run_pipeline.h"

namespace mrio {

namespace {
struct Measured {
  std::string name;
  double median_s = 0.0;
  std::int64_t scans = 0;
  Trajectory trajectory;
  double slot_us = 0.0;
};

Measured measure(const std::string& name, const RunConfig& config, const Rig& rig,
                 const std::vector<BagMessage>& messages, int repeat) {
  Measured m;
  m.name = name;
  std::vector<double> times;
  for (int r = 0; r < repeat; ++r) {
    auto est = createEstimator(name, estimatorSettingsFor(config, rig), rig);
    Trajectory traj;
    std::int64_t scans = 0;
    const auto t0 = std::chrono::steady_clock::now();
    for (const BagMessage& msg : messages) {
      addToEstimator(*est, msg);
      if (std::holds_alternative<RadarScan>(msg)) ++scans;
      for (const EstimatorOutput& o : est->takeOutputs())
        traj.push_back({o.state.t, {o.state.q_wb, o.state.p_wb}});
    }
    est->finish();
    for (const EstimatorOutput& o : est->takeOutputs())
      traj.push_back({o.state.t, {o.state.q_wb, o.state.p_wb}});
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    m.scans = scans;
    m.trajectory = std::move(traj);
    const auto& timings = est->stats().timings();
    if (auto it = timings.find("radar_slot"); it != timings.end()) m.slot_us = it->second.meanUs();
  }
  std::sort(times.begin(), times.end());
  m.median_s = times[times.size() / 2];
  return m;
}
}  // namespace

void registerBenchCommand(CLI::App& app) {
  struct Args {
    std::string bag, config, estimators = "dead-reckoning,mrio-ekf";
    int repeat = 5;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd =
      app.add_subcommand("bench", "Time estimators on a bag held in memory (ratios to the first one)");
  cmd->add_option("bag", args->bag, "ROS 1 bag")->required()->check(CLI::ExistingFile);
  cmd->add_option("--config,-c", args->config, "YAML config")->check(CLI::ExistingFile);
  cmd->add_option("--estimators,-e", args->estimators, "comma-separated; the first is the baseline")
      ->capture_default_str();
  cmd->add_option("--repeat,-r", args->repeat, "repetitions (median reported)")->capture_default_str();
  cmd->callback([args]() {
    RunConfig config;
    if (!args->config.empty()) config = loadRunConfig(args->config);
    const BagInventory inventory = inspectBag(args->bag);
    const ResolvedRun resolved = resolveRun(config, inventory);
    BagReader reader(args->bag, resolved.input);
    std::vector<BagMessage> messages;
    BagMessage msg;
    Timestamp t_first = 0, t_last = 0;
    while (reader.next(&msg)) {
      if (std::holds_alternative<GroundTruthPose>(msg)) continue;
      const Timestamp t = messageTime(msg);
      if (messages.empty()) t_first = t;
      t_last = std::max(t_last, t);
      messages.push_back(std::move(msg));
    }
    const double duration = toSeconds(t_last - t_first);
    std::vector<Measured> results;
    for (const std::string& name : CLI::detail::split(args->estimators, ','))
      results.push_back(measure(name, config, resolved.rig, messages, std::max(1, args->repeat)));
    fmt::print("{} ({:.1f} s of data, {} messages in memory, median of {} runs)\n", args->bag, duration,
               messages.size(), args->repeat);
    fmt::print(
        "| Estimator | Time [s] | Real time x | us per scan | us per radar slot | Time / {} | End 2D [m] | "
        "End 3D [m] | End yaw [deg] |\n",
        results.front().name);
    fmt::print("|---|---|---|---|---|---|---|---|---|\n");
    for (const Measured& m : results) {
      const ClosedLoopError e = closedLoop(m.trajectory);
      fmt::print("| {} | {:.4f} | {:.0f} | {:.2f} | {:.2f} | {:.2f} | {:.3f} | {:.3f} | {:.2f} |\n", m.name,
                 m.median_s, duration / m.median_s, 1e6 * m.median_s / std::max<std::int64_t>(1, m.scans),
                 m.slot_us, m.median_s / results.front().median_s, e.error_2d, e.error_3d, e.yaw_error_deg);
    }
  });
}

}  // namespace mrio

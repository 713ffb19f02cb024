// `mrio run BAG [--config FILE] [--estimator NAME] [--out DIR]`
#include <fmt/format.h>

#include <cstdlib>

#include "commands.h"
#include "mrio/estimators/factory/factory.h"
#include "mrio/pipeline/run_pipeline.h"

namespace mrio {

void registerRunCommand(CLI::App& app) {
  struct Args {
    std::string bag, config, estimator, out = "mrio_out";
    bool quiet = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("run",
                                     "Run one estimator on a ROS 1 bag; writes trajectory, velocity, bias, "
                                     "map and summary.json");
  cmd->add_option("bag", args->bag, "ROS 1 bag (sensor_msgs/Imu + sensor_msgs/PointCloud2 with Doppler)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--config,-c", args->config,
                  "YAML config (omit: discover topics and /tf_static extrinsics)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--estimator,-e", args->estimator,
                  "estimator: " + fmt::format("{}", fmt::join(availableEstimators(), ", ")));
  cmd->add_option("--out,-o", args->out, "output folder")->capture_default_str();
  cmd->add_flag("--quiet,-q", args->quiet, "no progress bar and no table");
  cmd->callback([args]() {
    RunRequest req;
    req.bag = args->bag;
    if (!args->config.empty()) req.config = loadRunConfig(args->config);
    if (!args->estimator.empty()) req.config.estimator = args->estimator;
    req.out_dir = args->out;
    req.progress = !args->quiet;
    const RunResult r = runBag(req);
    if (!args->quiet || !r.ok) {
      fmt::print("{}: {} on {}\n", r.ok ? "done" : "FAILED", req.config.estimator, req.bag);
      fmt::print(
          "  {:.1f} s of data, {} radar scans, {} states; loop {:.4f} s ({:.0f}x real time), estimator "
          "{:.4f} s ({:.0f}x)\n",
          r.data_duration_s, r.scans, r.states, r.loop_s, r.realTimeFactor(), r.estimator_s,
          r.estimatorRealTimeFactor());
      for (const std::string& note : r.input_warnings) fmt::print("  {}\n", note);
      for (const std::string& note : r.estimator_notes) fmt::print("  {}\n", note);
      fmt::print("  outputs in {} (summary: {})\n", req.out_dir, r.summary_path);
    }
    if (!r.ok) {
      fmt::print(stderr, "mrio run: error: {}\n", r.error);
      std::exit(1);
    }
  });
}

}  // namespace mrio

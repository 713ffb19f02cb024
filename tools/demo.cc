// `mrio demo [--out DIR]`: the README's main command. Simulates the paper's benchmark (a ~100 m
// rounded tunnel loop with a gentle grade, six radars, a Pixhawk-grade IMU with cold-tunnel
// accelerometer drift), runs every available estimator on it in parallel, prints the paper's
// result table and writes plots. Nothing to download.
#include <fmt/format.h>

#include <chrono>
#include <filesystem>

#include "commands.h"
#include "mrio/estimators/factory/factory.h"
#include "mrio/pipeline/compare.h"
#include "mrio/sim/sim_io.h"
#include "mrio/sim/simulator.h"

namespace mrio {

void registerDemoCommand(CLI::App& app) {
  struct Args {
    std::string out = "demo_out", imu = "pixhawk", scenario = "tunnel_loop";
    std::uint64_t seed = 1;
    bool no_plots = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd =
      app.add_subcommand("demo", "Simulate the paper's tunnel loop and compare every estimator on it");
  cmd->add_option("--out,-o", args->out, "output folder")->capture_default_str();
  cmd->add_option("--imu", args->imu, "IMU profile: pixhawk or vn100")->capture_default_str();
  cmd->add_option("--scenario", args->scenario, "tunnel_loop, slope or long")
      ->check(CLI::IsMember(sim::scenarioNames()))
      ->capture_default_str();
  cmd->add_option("--seed", args->seed, "simulation seed")->capture_default_str();
  cmd->add_flag("--no-plots", args->no_plots, "skip the PNG plots");
  cmd->callback([args]() {
    const auto t0 = std::chrono::steady_clock::now();
    std::filesystem::create_directories(args->out);
    sim::SimOptions o;
    o.scenario = args->scenario;
    o.seed = args->seed;
    o.imu = sim::loadNamedImuProfile(args->imu);
    o.rig = sim::loadSimRig(sim::findConfigFile("rig_six_radar.yaml"));
    const sim::SimResult r = sim::simulate(o);
    const std::string bag = (std::filesystem::path(args->out) / (args->scenario + ".bag")).string();
    sim::writeOutputs(r, bag);
    fmt::print("simulated {} ({:.0f} m in {:.0f} s, {} radars, {} IMU, seed {}): {}\n", r.scenario.name,
               r.scenario.path_length, r.duration, o.rig.radars.size(), o.imu.name, o.seed, bag);

    CompareRequest req;
    req.bags = {bag};
    req.estimators = availableEstimators();
    req.out_dir = args->out;
    req.ground_truth_topic = "auto";
    const std::vector<CompareRow> rows = compareRuns(req);
    fmt::print("{}", formatCompareTables(rows));
    fmt::print(
        "(absolute errors after aligning the first pose; the paper reports MRIO at 0.83 m 2D RMSE on its "
        "real 100 m loop)\n");
    if (!args->no_plots) {
      std::vector<std::string> notes;
      for (const std::string& png : plotComparison(rows, args->out, &notes)) fmt::print("plot: {}\n", png);
      for (const std::string& n : notes) fmt::print("{}\n", n);
    }
    const std::string csv = (std::filesystem::path(args->out) / "compare.csv").string();
    writeCompareCsv(rows, csv);  // throws naming the file; the runs and tables are out already
    fmt::print("runs in {}/{}/<estimator>/, every figure in {}; demo took {:.1f} s\n", args->out,
               args->scenario, csv,
               std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    for (const CompareRow& row : rows)
      if (!row.run.ok) throw std::runtime_error(row.estimator + " failed: " + row.run.error);
  });
}

}  // namespace mrio

// `mrio compare BAG... [--estimators a,b,c] [--gt-topic T] [--out DIR]`
#include "mrio/pipeline/compare.h"

#include <fmt/format.h>

#include <cstdlib>
#include <filesystem>

#include "commands.h"
#include "mrio/estimators/factory/factory.h"

namespace mrio {

void registerCompareCommand(CLI::App& app) {
  struct Args {
    std::vector<std::string> bags;
    std::string config, estimators, gt_topic = "auto", out = "mrio_compare", align = "origin";
    int jobs = 0;
    bool no_plots = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("compare",
                                     "Run several estimators on several bags in parallel and tabulate "
                                     "their errors (the paper's table per bag, a summary over the bags, "
                                     "OUT/compare.csv)");
  cmd->add_option("bags", args->bags, "ROS 1 bags")->required()->check(CLI::ExistingFile);
  cmd->add_option("--config,-c", args->config, "YAML config shared by all runs")->check(CLI::ExistingFile);
  cmd->add_option(
      "--estimators,-e", args->estimators,
      "comma-separated (default: all: " + fmt::format("{}", fmt::join(availableEstimators(), ",")) + ")");
  cmd->add_option("--gt-topic", args->gt_topic, "ground-truth topic; 'auto' = the only pose topic, '' = none")
      ->capture_default_str();
  cmd->add_option("--align", args->align, "alignment for absolute errors: origin, se2, se3")
      ->capture_default_str();
  cmd->add_option("--jobs,-j", args->jobs, "parallel runs (0: all cores)")->capture_default_str();
  cmd->add_option("--out,-o", args->out, "output folder")->capture_default_str();
  cmd->add_flag("--no-plots", args->no_plots, "skip the PNG plots");
  cmd->callback([args]() {
    CompareRequest req;
    req.bags = args->bags;
    req.estimators =
        args->estimators.empty() ? availableEstimators() : CLI::detail::split(args->estimators, ',');
    if (!args->config.empty()) req.config = loadRunConfig(args->config);
    req.ground_truth_topic = args->gt_topic;
    req.ground_truth_option =
        "pass --gt-topic with one of them, or --gt-topic '' for none (or set input.ground_truth_topic in "
        "the --config file)";
    const auto align = parseAlignment(args->align);
    if (!align) throw CLI::ValidationError("--align", "must be origin, se2 or se3");
    req.alignment = *align;
    req.out_dir = args->out;
    req.jobs = args->jobs;
    const std::vector<CompareRow> rows = compareRuns(req);
    fmt::print("{}{}", formatCompareTables(rows), formatCompareSummary(rows));
    const std::string csv = (std::filesystem::path(args->out) / "compare.csv").string();
    bool csv_written = true;
    try {
      writeCompareCsv(rows, csv);
      fmt::print("figures of every run: {}\n", csv);
    } catch (const std::exception& e) {  // the runs and tables are out already: report, then fail below
      fmt::print(stderr, "mrio compare: {}\n", e.what());
      csv_written = false;
    }
    if (!args->no_plots) {
      std::vector<std::string> notes;
      for (const std::string& png : plotComparison(rows, args->out, &notes)) fmt::print("plot: {}\n", png);
      for (const std::string& n : notes) fmt::print(stderr, "{}\n", n);
    }
    fmt::print("runs in <bag folder>/<estimator>/ (summary.json, trajectory.tum, ...):\n");
    for (std::size_t i = 0; i < rows.size(); ++i)
      if (i == 0 || rows[i].bag_dir != rows[i - 1].bag_dir)
        fmt::print("  {} -> {}/\n", rows[i].bag, rows[i].bag_dir);
    // Everything is written first; then every failed row is named, and the exit status says so.
    int failed = 0;
    for (const CompareRow& r : rows) {
      const std::string why = rowFailure(r);
      if (why.empty()) continue;
      fmt::print(stderr, "mrio compare: FAILED {} on {} ({}): {}\n", r.estimator, r.bag, r.run_dir, why);
      ++failed;
    }
    if (failed > 0) fmt::print(stderr, "mrio compare: {} of {} runs failed\n", failed, rows.size());
    if (failed > 0 || !csv_written) std::exit(1);
  });
}

}  // namespace mrio

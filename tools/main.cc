// `mrio`: multi-radar inertial odometry from the command line.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>

#include "commands.h"

int main(int argc, char** argv) {
  CLI::App app{"MRIO: multi-radar inertial odometry for ground robots in tunnels and mines"};
  app.require_subcommand(1);
  mrio::registerRunCommand(app);
  mrio::registerEvalCommand(app);
  mrio::registerSimCommand(app);
  mrio::registerBenchCommand(app);
  mrio::registerCompareCommand(app);
  mrio::registerDemoCommand(app);
  mrio::registerUartCommand(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mrio: error: %s\n", e.what());
    return 2;
  }
  return 0;
}

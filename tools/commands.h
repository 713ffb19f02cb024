#pragma once
// Each subcommand lives in its own file and registers itself on the `mrio` app.
#include <CLI/CLI.hpp>

namespace mrio {
void registerRunCommand(CLI::App& app);
void registerEvalCommand(CLI::App& app);
void registerBenchCommand(CLI::App& app);
void registerCompareCommand(CLI::App& app);
void registerDemoCommand(CLI::App& app);
void registerSimCommand(CLI::App& app);
void registerUartCommand(CLI::App& app);
}  // namespace mrio

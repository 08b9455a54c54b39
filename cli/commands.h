#pragma once
#include <CLI/CLI.hpp>

#include <functional>

namespace prism::cli {

void addRenderCommand(CLI::App& app);
void addInfoCommand(CLI::App& app);
void addDiffCommand(CLI::App& app);
void addModelsCommand(CLI::App& app);
// The graph engine's commands (cli/graph_commands.cpp).
void addRunCommand(CLI::App& app);
void addGraphCommand(CLI::App& app);
void addNodesCommand(CLI::App& app);
// The tiles of prism render --tile put back together (cli/tiles.cpp).
void addMergeTilesCommand(CLI::App& app);
// Frame sequences on Slurm (cli/farm.cpp).
void addFarmCommand(CLI::App& app);
// The graph in the browser (cli/view.cpp).
void addViewCommand(CLI::App& app);
// Other command files register the function that runs their subcommand.
void registerAction(CLI::App* subcommand, std::function<int()> action);
// Runs the subcommand CLI11 parsed; returns the exit status.
int runSelected(CLI::App& app);

}  // namespace prism::cli

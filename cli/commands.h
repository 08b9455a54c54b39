#pragma once
#include <CLI/CLI.hpp>

namespace prism::cli {

void addRenderCommand(CLI::App& app);
void addInfoCommand(CLI::App& app);
void addDiffCommand(CLI::App& app);
void addModelsCommand(CLI::App& app);
// Runs the subcommand CLI11 parsed; returns the exit status.
int runSelected(CLI::App& app);

}  // namespace prism::cli

// prism: the command line. Every failure prints one message naming the file (and the JSON path,
// node or parameter) and exits with status 2; `prism diff` exits 1 when over its tolerance.
#include "cli/commands.h"
#include "core/error.h"

#include <CLI/CLI.hpp>

#include <cstdio>

int main(int argc, char** argv) {
  CLI::App app{"prism: render passes, composite them, relight them"};
  app.require_subcommand(1);
  prism::cli::addRenderCommand(app);
  prism::cli::addInfoCommand(app);
  prism::cli::addDiffCommand(app);
  prism::cli::addModelsCommand(app);
  prism::cli::addRunCommand(app);
  prism::cli::addGraphCommand(app);
  prism::cli::addNodesCommand(app);
  prism::cli::addMergeTilesCommand(app);
  prism::cli::addFarmCommand(app);
  prism::cli::addViewCommand(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  try {
    return prism::cli::runSelected(app);
  } catch (const prism::Error& e) {
    std::fprintf(stderr, "prism: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "prism: unexpected error: %s\n", e.what());
    return 2;
  }
}

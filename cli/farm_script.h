#pragma once
// The text prism farm hands to Slurm: the batch scripts of a job, sbatch's argument vector, and
// the checks that keep every field of a job data. Apart from cli/farm.cpp so that a fuzzing
// harness (tests/fuzz) writes scripts from hostile fields and checks that bash runs none of them.
//
// A job is the JSON of job.json: name, dir, out_dir, prism, graph or scene and output and tiles,
// partition, sets, max_running. Every field that reaches a script is single-quoted, and
// checkJobFields refuses control characters in any of them, since a newline in a path would
// otherwise end a line of the script (docs/farm.md, "Job folders on a shared disk").
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace prism::farm {

std::string shellQuoted(const std::string& s);
// The argument vector as a person would type it, for --dry-run.
std::string commandLine(const std::vector<std::string>& argv);
// Throws naming `what` where `value` holds a control character.
void refuseControlCharacters(const std::string& what, const std::string& value);
bool isJobId(const std::string& id);
// Every field of a job that a script or Slurm's command line takes; `where` names the job.
void checkJobFields(const nlohmann::json& job, const std::string& where);
// submission[key] where it is a numeric Slurm job id, else throws naming `where`.
std::string jobIdOf(const nlohmann::json& submission, const std::string& key, const std::string& where);
// sbatch's arguments for `script`: --parsable, --job-name, --output and --partition, then `extra`.
std::vector<std::string> sbatchCommand(const nlohmann::json& job, const std::string& name, const std::string& script,
                                       bool wait, const std::vector<std::string>& extra = {});
// The scripts: one array task per chunk of frames (a graph), per chunk and tile (a tiled
// scene), and per chunk merging its tiles.
std::string batchScript(const nlohmann::json& job, const std::vector<std::string>& chunks);
std::string tileScript(const nlohmann::json& job, const std::vector<std::string>& chunks);
std::string mergeScript(const nlohmann::json& job, const std::vector<std::string>& chunks);

}  // namespace prism::farm

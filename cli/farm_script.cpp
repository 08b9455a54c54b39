#include "cli/farm_script.h"

#include "core/error.h"
#include "core/json_reader.h"

#include <algorithm>
#include <cctype>
#include <cstring>
#include <filesystem>

namespace fs = std::filesystem;
using nlohmann::json;

namespace prism::farm {

std::string shellQuoted(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string commandLine(const std::vector<std::string>& argv) {
  std::string line;
  for (const auto& a : argv) {
    const bool plain = !a.empty() && std::all_of(a.begin(), a.end(), [](char c) {
      return std::isalnum(static_cast<unsigned char>(c)) || (c && std::strchr("-_=/.,:%<>", c));
    });
    line += (line.empty() ? "" : " ") + (plain ? a : shellQuoted(a));
  }
  return line;
}

// A field that reaches a batch script or Slurm's command line holds no control character: a
// newline in a directive ends it, and the next line would run as shell on the compute node.
void refuseControlCharacters(const std::string& what, const std::string& value) {
  for (char c : value)
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f)
      throw Error(what + ": holds a control character (byte " + std::to_string(int(static_cast<unsigned char>(c))) +
                  "), which no path, partition or parameter of a farm job may: '" + clipInput(value) + "'");
}

// Slurm job ids are numbers; anything else in a registry name or job.json is refused, not run.
bool isJobId(const std::string& id) {
  return !id.empty() && id.size() <= 20 &&
         std::all_of(id.begin(), id.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); });
}

// Every field of a job that a script or Slurm's command line takes; checked when a job is made
// and again when job.json is read back, since a job folder on a shared disk is anyone's to edit.
void checkJobFields(const json& job, const std::string& where) {
  for (const char* key : {"name", "dir", "out_dir", "prism", "graph", "scene", "output", "partition"})
    if (job.contains(key)) {
      if (!job[key].is_string()) throw Error(where + ": " + key + ": expected a string");
      refuseControlCharacters(where + ": " + key, job[key]);
    }
  if (job.contains("sets"))
    for (const auto& set : job["sets"]) {
      if (!set.is_string()) throw Error(where + ": sets: expected strings");
      refuseControlCharacters(where + ": --set", set);
    }
}

std::string jobIdOf(const json& submission, const std::string& key, const std::string& where) {
  const json& id = submission.contains(key) ? submission[key] : json();
  if (!id.is_string() || !isJobId(id.get<std::string>()))
    throw Error(where + ": submissions[]." + key + ": expected a numeric Slurm job id, got " + clipInput(id.dump()));
  return id;
}

// Written last and renamed, so a status file is never half there.
static std::string statusTrailer(const std::string& dir) {
  return "echo $rc > " + shellQuoted(dir + "/status") + "/.${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}.rc && mv " +
         shellQuoted(dir + "/status") + "/.${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}.rc " +
         shellQuoted(dir + "/status") + "/${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}.rc\nexit $rc\n";
}

// Slurm expands %A, %a, ... in --output; a '%' of the folder's own name is written %%.
static std::string slurmPattern(const std::string& path) {
  std::string out;
  for (char c : path) out += c == '%' ? std::string("%%") : std::string(1, c);
  return out;
}

// sbatch's argument vector for a script of this job. The job name, the log files and the
// partition are arguments, not #SBATCH lines: Slurm reads a directive up to the end of its line
// with rules of its own, so a folder with a space or a quote would not survive it, where an
// argument holds any bytes.
std::vector<std::string> sbatchCommand(const json& job, const std::string& name, const std::string& script, bool wait,
                                       const std::vector<std::string>& extra) {
  std::vector<std::string> argv = {"sbatch", "--parsable"};
  if (wait) argv.push_back("--wait");
  argv.push_back("--job-name=" + name);
  argv.push_back("--output=" + slurmPattern(job["dir"].get<std::string>()) + "/logs/%A_%a.log");
  if (!job["partition"].get<std::string>().empty()) argv.push_back("--partition=" + job["partition"].get<std::string>());
  argv.insert(argv.end(), extra.begin(), extra.end());
  argv.push_back(script);
  return argv;
}

static std::string scriptHead(const json& job, const std::string& what, size_t tasks) {
  std::string s = "#!/bin/bash\n# Written by prism farm submit: " + what + "\n";
  s += "# The job name, log files and partition are on sbatch's command line (job.json's submissions).\n";
  // %N: Slurm runs at most N of the array's tasks at once.
  const int limit = job.value("max_running", 0);
  s += "#SBATCH --array=0-" + std::to_string(tasks - 1) + (limit > 0 ? "%" + std::to_string(limit) : "") + "\n";
  return s;
}

// The band of a tiled scene's frame, in the job folder: tiles/<I>/<the output's file name>.
static std::string tilePath(const json& job, int tile) {
  return job["dir"].get<std::string>() + "/tiles/" + std::to_string(tile) + "/" +
         fs::path(job["output"].get<std::string>()).filename().string();
}

// A tiled scene: one task per chunk and tile (task = chunk * tiles + tile), each rendering its
// band of the chunk's frames; the merge script, one task per chunk, runs after all of them.
std::string tileScript(const json& job, const std::vector<std::string>& chunks) {
  const int tiles = job["tiles"];
  std::string s = scriptHead(job, "one array task per chunk of frames and tile (task = chunk * " + std::to_string(tiles) +
                                 " + tile).",
                             chunks.size() * size_t(tiles));
  s += "set -u\nchunks=(";
  for (const auto& c : chunks) s += " " + c;
  s += " )\n";
  s += "tile=$((SLURM_ARRAY_TASK_ID % " + std::to_string(tiles) + "))\n";
  s += "frames=${chunks[$((SLURM_ARRAY_TASK_ID / " + std::to_string(tiles) + "))]}\n";
  s += "echo \"prism farm: task $SLURM_ARRAY_TASK_ID of job $SLURM_ARRAY_JOB_ID on $(hostname): frames $frames, tile "
       "$tile of " + std::to_string(tiles) + "\"\n";
  const std::string tileDir = job["dir"].get<std::string>() + "/tiles";
  s += shellQuoted(job["prism"]) + " render " + shellQuoted(job["scene"]) + " --frames \"$frames\" --tile \"$tile/" +
       std::to_string(tiles) + "\" -q -o " + shellQuoted(tileDir) + "/$tile/" +
       shellQuoted(fs::path(job["output"].get<std::string>()).filename().string()) + "\nrc=$?\n";
  return s + statusTrailer(job["dir"]);
}

std::string mergeScript(const json& job, const std::vector<std::string>& chunks) {
  const int tiles = job["tiles"];
  std::string s = scriptHead(job, "one array task per chunk of frames, merging its tiles.", chunks.size());
  s += "set -u\nchunks=(";
  for (const auto& c : chunks) s += " " + c;
  s += " )\n";
  s += "frames=${chunks[$SLURM_ARRAY_TASK_ID]}\n";
  s += "echo \"prism farm: merge task $SLURM_ARRAY_TASK_ID of job $SLURM_ARRAY_JOB_ID on $(hostname): frames "
       "$frames, tiles of job $PRISM_TILES_JOB\"\n";
  // The job runs after every tile task has ended (afterany), well or not; each merge task merges
  // only if its own chunk's tile tasks all ended well, so one bad frame fails its chunk alone.
  const std::string status = shellQuoted(job["dir"].get<std::string>() + "/status");
  s += "ok=1\nfor ((i = 0; i < " + std::to_string(tiles) + "; i++)); do\n";
  s += "  task=${PRISM_TILES_JOB}_$((SLURM_ARRAY_TASK_ID * " + std::to_string(tiles) + " + i))\n";
  s += "  if [[ \"$(cat " + status + "/$task.rc 2>/dev/null)\" != 0 ]]; then\n";
  s += "    echo \"prism farm: tile task $task did not end well (see its log): frames $frames not merged\" >&2\n";
  s += "    ok=0\n  fi\ndone\n";
  s += "if [[ $ok == 1 ]]; then\n  " + shellQuoted(job["prism"]) + " merge-tiles -q --frames \"$frames\" -o " +
       shellQuoted(job["output"]);
  for (int t = 0; t < tiles; ++t) s += " " + shellQuoted(tilePath(job, t));
  s += "\n  rc=$?\nelse\n  rc=1\nfi\n";
  return s + statusTrailer(job["dir"]);
}

std::string batchScript(const json& job, const std::vector<std::string>& chunks) {
  std::string s = scriptHead(job, "one array task per chunk of frames.", chunks.size());
  s += "set -u\nchunks=(";
  for (const auto& c : chunks) s += " " + c;
  s += " )\n";
  s += "frames=${chunks[$SLURM_ARRAY_TASK_ID]}\n";
  s += "echo \"prism farm: task $SLURM_ARRAY_TASK_ID of job $SLURM_ARRAY_JOB_ID on $(hostname): frames $frames\"\n";
  std::string run = shellQuoted(job["prism"]) + " run " + shellQuoted(job["graph"]) + " --frames \"$frames\"" +
                    " --skip-existing --skip-bad-frames --out-dir " + shellQuoted(job["out_dir"]);
  for (const auto& set : job["sets"]) run += " --set " + shellQuoted(set);
  s += run + "\nrc=$?\n";
  return s + statusTrailer(job["dir"]);
}

}  // namespace prism::farm

// `prism farm`: frame sequences handed to a Slurm cluster as job arrays. Slurm schedules; prism
// only writes the batch script, submits it with sbatch, and reads back what happened from squeue,
// the tasks' exit-status files and the outputs themselves (each carries its graph hash, so a
// finished frame is known from its file, not from the scheduler's memory).
//
// A submission lives in a job folder beside the outputs, <out-dir>/farm/<graph>-<time>/:
//   job.sh       the batch script, absolute paths only (a node needs nothing but the shared disk)
//   job.json     what was submitted: graph, frames, chunks, the Slurm job ids
//   logs/        one log per task, <jobid>_<task>.log
//   status/      one file per finished task, <jobid>_<task>.rc, holding its exit status
// and $PRISM_FARM_DIR (default ~/.local/share/prism/farm) maps each Slurm job id to its folder, so
// `prism farm status JOB` needs only the id.
#include "cli/commands.h"
#include "cli/farm_script.h"
#include "cli/graph_frames.h"

#include "core/error.h"
#include "core/frames.h"
#include "core/header_keys.h"
#include "core/image_io.h"
#include "core/json_reader.h"
#include "core/output_path.h"
#include "renderer/render.h"
#include "renderer/scene.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cctype>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

extern char** environ;

namespace fs = std::filesystem;
using nlohmann::json;

namespace prism::cli {

namespace {

using namespace prism::farm;

struct FarmArgs {
  std::string input, frames, outDir = "out", output, partition, job;
  std::vector<std::string> sets;
  int chunk = 10, tiles = 0, maxRunning = 0;
  bool dryRun = false, wait = false;
};

struct Command {
  int status;
  std::string output;
};

// Runs a program with an argument vector, stdout and stderr together. No shell sees the fields:
// a partition, a job id or a folder from job.json is one argument, whatever it holds.
Command runCommand(const std::vector<std::string>& argv) {
  int fds[2];
  if (pipe(fds) != 0) throw Error("cannot run " + argv.front() + ": no pipe");
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, fds[1], STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&actions, fds[1], STDERR_FILENO);
  posix_spawn_file_actions_addclose(&actions, fds[0]);
  posix_spawn_file_actions_addclose(&actions, fds[1]);
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  const int spawned = posix_spawnp(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(fds[1]);
  std::string out;
  if (spawned == 0) {
    std::array<char, 4096> buf;
    for (ssize_t n; (n = ::read(fds[0], buf.data(), buf.size())) != 0;) {
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) break;
      out.append(buf.data(), size_t(n));
    }
  }
  ::close(fds[0]);
  if (spawned != 0) throw Error("cannot run " + argv.front() + ": " + std::strerror(spawned) + " (is Slurm installed?)");
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

std::string trimmed(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

std::string registryDir() {
  if (const char* d = std::getenv("PRISM_FARM_DIR"); d && *d) return d;
  const char* home = std::getenv("HOME");
  return std::string(home && *home ? home : "/tmp") + "/.local/share/prism/farm";
}

std::string selfPath() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw Error("cannot find the prism executable (/proc/self/exe): " + ec.message());
  return p.string();
}

json readJob(const std::string& job) {
  if (!isJobId(job)) throw Error("farm job '" + clipInput(job) + "': expected a numeric Slurm job id, as submit printed");
  const std::string link = registryDir() + "/" + job + ".json";
  std::error_code ec;
  if (!fs::exists(link, ec))
    throw Error("farm job " + clipInput(job) + ": not known here (no " + link + "; jobs are recorded by prism farm submit)");
  const std::string record = trimmed(std::string(std::istreambuf_iterator<char>(std::ifstream(link).rdbuf()), {}));
  json j = readJsonFile(record);
  checkJobFields(j, record);
  return j;
}

// A scene is rendered through a graph of two nodes written into the job folder, so every task is
// `prism run` and --skip-existing works the same for scenes and graphs.
void checkSceneOutput(const FarmArgs& a) {
  if (a.output.empty())
    throw Error(a.input + ": a scene needs -o/--output, the EXR each frame renders to (with ####)");
  if (!hasFramePattern(a.output))
    throw Error(a.output + ": --output needs a frame number pattern (####, @@@@ or %04d), or every frame would "
                           "replace the last");
}

std::string graphForScene(const FarmArgs& a, const std::string& jobDir) {
  const json g = {{"prism_graph", 1},
                  {"comment", "written by prism farm submit for " + a.input},
                  {"nodes",
                   {{"render", {{"op", "render"}, {"scene", fs::absolute(a.input).string()}}},
                    {"write", {{"op", "write"}, {"input", "render"}, {"file", fs::absolute(a.output).string()}}}}}};
  const std::string file = jobDir + "/render.json";
  writeTextAtomically(file, g.dump(2) + "\n");
  return file;
}

bool isScene(const std::string& file) {
  const json j = readJsonFile(file);
  return j.is_object() && j.contains("prism_scene");
}

std::vector<std::string> chunksOf(const std::vector<int>& frames, int chunk) {
  std::vector<std::string> out;
  for (size_t i = 0; i < frames.size(); i += size_t(chunk))
    out.push_back(formatFrameRange(std::vector<int>(frames.begin() + long(i),
                                                    frames.begin() + long(std::min(frames.size(), i + size_t(chunk))))));
  return out;
}

// Runs an sbatch --parsable command; returns the job id, or throws naming the script.
std::string sbatch(const std::vector<std::string>& command, const std::string& script, int& status) {
  // --wait prints the id only when the job ends, so the record is written from a second query.
  const Command r = runCommand(command);
  status = r.status;
  std::string id = trimmed(r.output);
  if (auto nl = id.rfind('\n'); nl != std::string::npos) id = id.substr(nl + 1);
  if (auto semi = id.find(';'); semi != std::string::npos) id = id.substr(0, semi);  // "id;cluster"
  bool numeric = !id.empty();
  for (char c : id) numeric = numeric && std::isdigit(static_cast<unsigned char>(c));
  if (!numeric) throw Error(script + ": sbatch failed (status " + std::to_string(r.status) + "): " + clipInput(trimmed(r.output)));
  return id;
}

std::string writeScript(const json& job, const std::string& stem, const std::string& text) {
  const std::string dir = job["dir"];
  const std::string script = dir + "/" + stem + (job["submissions"].empty() ? "" : "-" + std::to_string(job["submissions"].size())) + ".sh";
  writeTextAtomically(script, text);
  fs::permissions(script, fs::perms::owner_all | fs::perms::group_read | fs::perms::others_read);
  return script;
}

void record(json& job, const json& submission, const std::vector<std::string>& ids) {
  const std::string dir = job["dir"];
  job["submissions"].push_back(submission);
  writeTextAtomically(dir + "/job.json", job.dump(2) + "\n");
  fs::create_directories(registryDir());
  for (const auto& id : ids) writeTextAtomically(registryDir() + "/" + id + ".json", dir + "/job.json\n");
}

// Submits `chunks` as one array job; returns its id ("" for a dry run) and records it in the job.
// With `wait`, `failed` tells whether any task failed.
std::string submitFrames(json& job, const std::vector<std::string>& chunks, bool dryRun, bool wait, bool& failed) {
  failed = false;
  const std::string script = writeScript(job, "job", batchScript(job, chunks));
  const auto command = sbatchCommand(job, "prism-" + job["name"].get<std::string>(), script, wait);
  if (dryRun) {
    std::printf("%s\n# would run: %s\n", batchScript(job, chunks).c_str(), commandLine(command).c_str());
    return "";
  }
  int status = 0;
  const std::string id = sbatch(command, script, status);
  record(job, {{"job", id}, {"chunks", chunks}, {"script", script}, {"command", command}}, {id});
  failed = wait && status != 0;
  if (failed) std::fprintf(stderr, "prism: farm job %s ended with failed tasks (see prism farm status %s)\n", id.c_str(), id.c_str());
  return id;
}

// A tiled scene: the tiles' array job, then the merge's, which Slurm holds until every tile task
// has ended. Not afterok: one failed tile would then cancel the merge of every chunk, frames whose
// tiles are fine included; with afterany each merge task checks its own chunk's tile tasks. The
// merge job's id is the one printed and recorded: its tasks say whether a chunk's frames are
// whole. Returns it ("" for a dry run).
std::string submitTiles(json& job, const std::vector<std::string>& chunks, bool dryRun, bool wait, bool& failed) {
  failed = false;
  const std::string tiles = writeScript(job, "tiles", tileScript(job, chunks));
  const std::string merge = writeScript(job, "merge", mergeScript(job, chunks));
  const std::string name = "prism-" + job["name"].get<std::string>();
  const auto first = sbatchCommand(job, name + "-tiles", tiles, false);
  const auto second = [&](const std::string& id) {
    return sbatchCommand(job, name + "-merge", merge, wait,
                         {"--dependency=afterany:" + id, "--export=ALL,PRISM_TILES_JOB=" + id});
  };
  if (dryRun) {
    std::printf("%s\n# would run: %s\n%s\n# would run: %s\n", tileScript(job, chunks).c_str(), commandLine(first).c_str(),
                mergeScript(job, chunks).c_str(), commandLine(second("<tiles-job-id>")).c_str());
    return "";
  }
  int status = 0;
  const std::string tilesId = sbatch(first, tiles, status);
  std::string mergeId;
  try {
    mergeId = sbatch(second(tilesId), merge, status);
  } catch (const Error&) {
    runCommand({"scancel", tilesId});  // tiles nobody would merge
    throw;
  }
  record(job, {{"job", mergeId}, {"chunks", chunks}, {"script", merge}, {"tiles_job", tilesId}, {"tiles_script", tiles}},
         {mergeId, tilesId});
  failed = wait && status != 0;
  if (failed)
    std::fprintf(stderr, "prism: farm job %s (tiles %s) ended with failed tasks (see prism farm status %s)\n",
                 mergeId.c_str(), tilesId.c_str(), mergeId.c_str());
  return mergeId;
}

std::string submit(json& job, const std::vector<std::string>& chunks, bool dryRun, bool wait, bool& failed) {
  return job.value("tiles", 0) > 0 ? submitTiles(job, chunks, dryRun, wait, failed)
                                   : submitFrames(job, chunks, dryRun, wait, failed);
}

GraphArgs graphArgs(const json& job) {
  GraphArgs g;
  g.graph = job["graph"];
  g.outDir = job["out_dir"];
  for (const auto& s : job["sets"]) g.sets.push_back(s);
  return g;
}

int runSubmit(const FarmArgs& a) {
  if (a.frames.empty()) throw Error("prism farm submit: --frames is required");
  if (a.chunk < 1) throw Error("--chunk: expected 1 or more frames per task");
  const std::vector<int> frames = parseFrameRange(a.frames, "--frames");
  const std::string outDir = fs::absolute(a.outDir).lexically_normal().string();
  char stamp[32];
  const std::time_t now = std::time(nullptr);
  std::strftime(stamp, sizeof stamp, "%Y%m%d-%H%M%S", std::localtime(&now));
  refuseControlCharacters("input", a.input);
  refuseControlCharacters("--out-dir", a.outDir);
  refuseControlCharacters("--output", a.output);
  refuseControlCharacters("--partition", a.partition);
  for (const auto& set : a.sets) refuseControlCharacters("--set", set);
  const std::string name = fs::path(a.input).stem().string();
  const bool scene = isScene(a.input);
  if (scene) checkSceneOutput(a);
  const std::string dir = outDir + "/farm/" + name + "-" + stamp + "-" + std::to_string(getpid());
  json job = {{"name", name},         {"dir", dir},       {"out_dir", outDir}, {"prism", selfPath()},
              {"frames", frames},     {"chunk", a.chunk}, {"sets", a.sets},    {"partition", a.partition},
              {"max_running", a.maxRunning}, {"submissions", json::array()}};
  checkJobFields(job, "prism farm submit");
  fs::create_directories(dir + "/logs");
  fs::create_directories(dir + "/status");
  // A submission that fails before Slurm took it leaves no job folder behind.
  struct RemoveUnlessSubmitted {
    const json& job;
    bool keep = false;
    ~RemoveUnlessSubmitted() {
      std::error_code ec;
      if (!keep && job["submissions"].empty()) fs::remove_all(job["dir"].get<std::string>(), ec);
    }
  } cleanup{job, a.dryRun};
  if (a.tiles > 0) {
    // Tiles bypass the graph: each task is prism render --tile, and the merge writes the frame.
    if (!scene) throw Error(a.input + ": --tiles splits the frames of a scene; a graph is run whole");
    if (!a.sets.empty()) throw Error("--set: not with --tiles (it sets graph parameters; a tiled scene runs no graph)");
    if (!hasFramePattern(fs::path(a.output).filename().string()))
      throw Error(a.output + ": with --tiles the file name itself needs the frame number pattern (the tiles take it)");
    job["scene"] = fs::absolute(a.input).string();
    job["output"] = fs::absolute(a.output).lexically_normal().string();
    job["tiles"] = a.tiles;
    // Validated here, on the first frame: a typo, or more tiles than the frame has rows, fails now.
    RenderOptions opt;
    opt.tile = 0;
    opt.tiles = a.tiles;
    const Scene first = loadScene(a.input, frames.front());
    try {
      renderTileWindow(first, opt);
    } catch (const Error& e) {
      const std::string m = e.what();
      throw Error(a.input + ": --tiles" + m.substr(m.find(':')));  // the flag of this command, not render's --tile
    }
  } else {
    job["graph"] = scene ? graphForScene(a, dir) : fs::absolute(a.input).string();
    // The graph is validated here, on the first frame, so a typo fails now and not on every node.
    loadFor(graphArgs(job), frames.front());
    checkFramesWriteApart(graphArgs(job), frames);
  }
  bool failed = false;
  const std::string id = submit(job, chunksOf(frames, a.chunk), a.dryRun, a.wait, failed);
  if (!id.empty()) std::printf("%s\n", id.c_str());
  return failed ? 1 : 0;
}

// What Slurm says of each array task still queued or running: "123_4" -> "RUNNING".
std::map<std::string, std::string> queuedTasks(const json& job) {
  std::map<std::string, std::string> states;
  for (const auto& s : job["submissions"]) {
    const Command r = runCommand({"squeue", "-h", "-r", "-j", jobIdOf(s, "job", job["dir"].get<std::string>() + "/job.json"), "-o", "%i %T"});
    if (r.status != 0) continue;  // an ended job is no longer known to squeue
    std::istringstream lines(r.output);
    std::string task, state;
    while (lines >> task >> state) states[task] = state;
  }
  return states;
}

struct FrameStates {
  std::vector<int> done, running, queued, failed, missing;
};

FrameStates frameStates(const json& job) {
  const auto queued = queuedTasks(job);
  std::map<int, std::string> taskState;  // frame -> RUNNING / PENDING / FAILED of its latest task
  for (const auto& s : job["submissions"]) {
    const std::string id = jobIdOf(s, "job", job["dir"].get<std::string>() + "/job.json");
    for (size_t t = 0; t < s["chunks"].size(); ++t) {
      const std::string task = id + "_" + std::to_string(t);
      std::string state;
      if (auto q = queued.find(task); q != queued.end()) {
        state = q->second == "RUNNING" || q->second == "COMPLETING" ? "RUNNING" : "PENDING";
      } else {
        std::ifstream rc(job["dir"].get<std::string>() + "/status/" + task + ".rc");
        int status = -1;
        // A task that is neither queued nor left a status was killed (node failure, time limit).
        state = (rc >> status) && status == 0 ? "ENDED" : "FAILED";
      }
      for (int f : parseFrameRange(s["chunks"][t], "job.json")) taskState[f] = state;
    }
  }
  FrameStates out;
  const bool tiled = job.value("tiles", 0) > 0;
  const GraphArgs g = tiled ? GraphArgs{} : graphArgs(job);
  for (const auto& fj : job["frames"]) {
    const int f = fj;
    const std::string state = taskState.count(f) ? taskState[f] : "";
    bool current = false;
    if (tiled) {
      // A merged frame is a render's file (it has the scene's materials) that is no tile; there is
      // no graph hash to compare, so a frame is done once merged, whatever changed since.
      const std::string file = framePath(job["output"].get<std::string>(), f);
      current = readExrStringAttribute(file, header::kMaterials) && !readExrStringAttribute(file, header::kTile) &&
                exrReadsToItsEnd(file);  // a merge cut short keeps its header
    } else {
      try {
        current = outputsCurrent(loadFor(g, f));
      } catch (const Error&) {
        current = false;  // an input frame missing now: not done
      }
    }
    if (current) out.done.push_back(f);
    else if (state == "RUNNING") out.running.push_back(f);
    else if (state == "PENDING") out.queued.push_back(f);
    else if (state == "FAILED") out.failed.push_back(f);
    else out.missing.push_back(f);  // never run, or its task ended well and the output has gone since
  }
  return out;
}

int runStatus(const FarmArgs& a) {
  const json job = readJob(a.job);
  const FrameStates s = frameStates(job);
  const auto line = [](const char* what, const std::vector<int>& frames) {
    std::printf("%-8s %5zu  %s\n", what, frames.size(), formatFrameRange(frames).c_str());
  };
  const std::string what = job.contains("graph") ? job["graph"].get<std::string>()
                                                 : job["scene"].get<std::string>() + " in " + std::to_string(job["tiles"].get<int>()) + " tiles";
  std::printf("job %s: %s, %zu frames, logs in %s/logs\n", a.job.c_str(), what.c_str(),
              job["frames"].size(), job["dir"].get<std::string>().c_str());
  line("done", s.done);
  line("running", s.running);
  line("queued", s.queued);
  line("failed", s.failed);
  line("missing", s.missing);
  return s.failed.empty() && s.missing.empty() ? 0 : 1;
}

int runResubmit(const FarmArgs& a) {
  json job = readJob(a.job);
  const FrameStates s = frameStates(job);
  std::vector<int> frames = s.failed;
  frames.insert(frames.end(), s.missing.begin(), s.missing.end());
  std::sort(frames.begin(), frames.end());
  if (frames.empty()) {
    std::fprintf(stderr, "prism: farm job %s: nothing to resubmit (%zu done, %zu running or queued)\n", a.job.c_str(),
                 s.done.size(), s.running.size() + s.queued.size());
    return 0;
  }
  std::fprintf(stderr, "prism: farm job %s: resubmitting %zu frames: %s\n", a.job.c_str(), frames.size(),
               formatFrameRange(frames).c_str());
  bool failed = false;
  const std::string id = submit(job, chunksOf(frames, job["chunk"].get<int>()), a.dryRun, a.wait, failed);
  if (!id.empty()) std::printf("%s\n", id.c_str());
  return failed ? 1 : 0;
}

}  // namespace

void addFarmCommand(CLI::App& app) {
  CLI::App* farm = app.add_subcommand("farm", "Run frame sequences on a Slurm cluster as job arrays");
  farm->require_subcommand(1);

  auto a = std::make_shared<FarmArgs>();
  CLI::App* s = farm->add_subcommand("submit", "Write a job-array batch script beside the outputs and sbatch it");
  s->add_option("input", a->input, "graph or scene JSON file")->required();
  s->add_option("--frames", a->frames, "frames A-B[xS] or a comma list")->required();
  s->add_option("--chunk", a->chunk, "frames per task (default 10)")->check(CLI::Range(1, kMaxFrame));
  s->add_option("--out-dir", a->outDir, "folder for relative output names and the job folder (default: out)");
  s->add_option("-o,--output", a->output, "for a scene: the EXR each frame renders to, with ####");
  s->add_option("--partition", a->partition, "Slurm partition");
  s->add_option("--max-running", a->maxRunning, "run at most N of the array's tasks at once (sbatch --array=...%N)")
      ->check(CLI::Range(1, 1000000));
  s->add_option("--set", a->sets, "as prism run --set; {frame} is each task's frame");
  s->add_option("--tiles", a->tiles,
                "for a scene: split each frame into N bands, one task per band and chunk, and merge them in a "
                "job that runs after (prism render --tile, prism merge-tiles)")
      ->check(CLI::Range(1, kMaxResolution));
  s->add_flag("--dry-run", a->dryRun, "print the batch script and the sbatch command, submit nothing");
  s->add_flag("--wait", a->wait, "return when the job has ended (sbatch --wait)");
  registerAction(s, [a] { return runSubmit(*a); });

  auto st = std::make_shared<FarmArgs>();
  CLI::App* status = farm->add_subcommand("status", "Frames done, running, queued, failed and missing of a farm job");
  status->add_option("job", st->job, "Slurm job id printed by submit (or resubmit)")->required();
  registerAction(status, [st] { return runStatus(*st); });

  auto rs = std::make_shared<FarmArgs>();
  CLI::App* resubmit = farm->add_subcommand("resubmit", "Submit again only the frames that failed or are missing");
  resubmit->add_option("job", rs->job, "Slurm job id")->required();
  resubmit->add_flag("--dry-run", rs->dryRun, "print the batch script, submit nothing");
  resubmit->add_flag("--wait", rs->wait, "return when the job has ended");
  registerAction(resubmit, [rs] { return runResubmit(*rs); });
}

}  // namespace prism::cli

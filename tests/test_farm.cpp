// prism farm against a real Slurm (issue 13): scripts/slurm-local.sh starts munged, slurmctld and
// slurmd on this machine, on ports of their own, and the test submits, watches and resubmits job
// arrays through sbatch and squeue as a user would. No scheduler is imitated.
#include "core/image_io.h"
#include "tests/support.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace prism;
using nlohmann::json;

namespace {

int shell(const std::string& command) { return std::system(command.c_str()); }

class Farm : public ::testing::Test {
 protected:
  void SetUp() override {
    if (geteuid() != 0) GTEST_SKIP() << "slurmd starts jobs as their user and must run as root";
    dir_ = test::scratchDir();
    // --owner: the cluster stops itself should this process die before TearDown.
    const std::string start = "bash " + test::sourcePath("scripts/slurm-local.sh") + " start " + dir_ + "/slurm --owner " +
                              std::to_string(getpid()) + " > " + dir_ + "/slurm-start.log 2>&1";
    ASSERT_EQ(shell(start), 0) << test::readText(dir_ + "/slurm-start.log");
    setenv("SLURM_CONF", (dir_ + "/slurm/slurm.conf").c_str(), 1);
    setenv("PRISM_FARM_DIR", (dir_ + "/registry").c_str(), 1);
  }
  void TearDown() override {
    if (!dir_.empty()) shell("bash " + test::sourcePath("scripts/slurm-local.sh") + " stop " + dir_ + "/slurm > /dev/null 2>&1");
    unsetenv("SLURM_CONF");
    unsetenv("PRISM_FARM_DIR");
  }
  // Frame f of the input sequence holds the value f.
  void writeInput(int f) {
    Image in(4, 4);
    in.addChannel("R", std::vector<float>(16, float(f)));
    writeExr(in, dir_ + "/in." + std::to_string(f) + ".exr");
  }
  std::string graph() {
    const std::string file = dir_ + "/shot.json";
    test::writeText(file, json{{"prism_graph", 1},
                               {"nodes",
                                {{"r", {{"op", "read"}, {"file", "in.%d.exr"}}},
                                 {"g", {{"op", "grade"}, {"input", "r"}, {"gain", 3}}},
                                 {"w", {{"op", "write"}, {"input", "g"}, {"file", "comp.####.exr"}}}}}}
                              .dump());
    return file;
  }
  std::string dir_;
};

// An animated scene with every random draw (several samples, a soft light) and an overscan border.
json tiledScene() {
  return json{{"prism_scene", 1},
         {"camera", {{"from", {0, 1, 5}}, {"to", {0, 0.5, 0}}, {"resolution", {20, 15}}}},
         {"settings", {{"frames", {1, 2}}, {"spp", 4}, {"overscan", 1}}},
         {"materials", {{"m", {{"model", "plastic"}}}}},
         {"lights", {{{"type", "point"}, {"name", "key"},
                      {"from", {{"keys", {{1, {2, 3, 3}}, {2, {-2, 3, 1}}}}}},
                      {"intensity", 10}, {"radius", 0.3}}}},
         {"objects", {{{"type", "sphere"}, {"center", {0, 0.5, 0}}, {"radius", 0.5}, {"material", "m"}},
                      {{"type", "plane"}, {"material", "m"}}}}};
}

std::string lastLine(const std::string& text) {
  std::string t = text;
  while (!t.empty() && t.back() == '\n') t.pop_back();
  const auto nl = t.rfind('\n');
  return nl == std::string::npos ? t : t.substr(nl + 1);
}

}  // namespace

TEST_F(Farm, SubmitStatusAndResubmitOnlyWhatIsMissing) {
  for (int f = 1; f <= 6; ++f)
    if (f != 4) writeInput(f);  // frame 4's input is not there yet
  const std::string g = graph(), out = dir_ + "/out";
  // One task fails (frame 4), so the waited submission exits 1.
  auto submit = test::runPrism("farm submit " + g + " --frames 1-6 --chunk 2 --out-dir " + out + " --wait", 120);
  ASSERT_EQ(submit.status, 1) << submit.output;
  const std::string job = lastLine(submit.output);
  for (int f : {1, 2, 3, 5, 6}) {
    char name[32];
    std::snprintf(name, sizeof name, "/comp.%04d.exr", f);
    ASSERT_TRUE(fs::exists(out + name)) << name << "\n" << submit.output;
    EXPECT_EQ(test::at(readExr(out + name), "R", 0, 0), 3.0f * float(f));
  }
  // The task with frames 3-4 failed on frame 4 and still wrote frame 3 (--skip-bad-frames).
  auto status = test::runPrism("farm status " + job, 60);
  EXPECT_EQ(status.status, 1) << status.output;
  EXPECT_NE(status.output.find("done         5  1-3,5-6"), std::string::npos) << status.output;
  EXPECT_NE(status.output.find("failed       1  4"), std::string::npos) << status.output;
  // One log per task, naming its frames.
  const fs::path jobDir = fs::path(out) / "farm";
  size_t logs = 0;
  for (const auto& d : fs::directory_iterator(jobDir))
    for (const auto& l : fs::directory_iterator(d.path() / "logs")) {
      ++logs;
      EXPECT_NE(test::readText(l.path()).find("prism farm: task"), std::string::npos) << l.path();
    }
  EXPECT_EQ(logs, 3u);

  // A finished frame removed by hand is missing; resubmit runs frames 2 and 4 alone.
  writeInput(4);
  fs::remove(out + "/comp.0002.exr");
  const auto frame5Time = fs::last_write_time(out + "/comp.0005.exr");
  auto resubmit = test::runPrism("farm resubmit " + job + " --wait", 120);
  ASSERT_EQ(resubmit.status, 0) << resubmit.output;
  EXPECT_NE(resubmit.output.find("resubmitting 2 frames: 2,4"), std::string::npos) << resubmit.output;
  const std::string second = lastLine(resubmit.output);
  auto done = test::runPrism("farm status " + second, 60);
  EXPECT_EQ(done.status, 0) << done.output;
  EXPECT_NE(done.output.find("done         6  1-6"), std::string::npos) << done.output;
  EXPECT_EQ(test::at(readExr(out + "/comp.0004.exr"), "R", 0, 0), 12.0f);
  EXPECT_EQ(fs::last_write_time(out + "/comp.0005.exr"), frame5Time);  // not run again
}

TEST_F(Farm, DryRunWritesAScriptOfAbsolutePathsAndSubmitsNothing) {
  writeInput(1);
  const std::string g = graph();
  auto dry = test::runPrism("farm submit " + g + " --frames 1-25 --chunk 10 --out-dir " + dir_ + "/out --dry-run "
                            "--partition local", 60);
  ASSERT_EQ(dry.status, 0) << dry.output;
  EXPECT_NE(dry.output.find("#SBATCH --array=0-2"), std::string::npos) << dry.output;
  // The partition is an argument of sbatch, not a directive of the script (issue 32, case 3).
  EXPECT_NE(dry.output.find("# would run: sbatch --parsable --job-name=prism-shot --output=" + dir_ +
                            "/out/farm/"), std::string::npos) << dry.output;
  EXPECT_NE(dry.output.find(" --partition=local "), std::string::npos) << dry.output;
  EXPECT_EQ(dry.output.find("#SBATCH --partition"), std::string::npos) << dry.output;
  EXPECT_NE(dry.output.find("chunks=( 1-10 11-20 21-25 )"), std::string::npos) << dry.output;
  EXPECT_NE(dry.output.find("'" + g + "' --frames \"$frames\" --skip-existing"), std::string::npos) << dry.output;
  EXPECT_EQ(dry.output.find(" run shot.json"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir_ + "/registry"));
  // A scene without an output pattern is refused before anything is submitted.
  test::writeText(dir_ + "/scene.json", R"({"prism_scene": 1})");
  auto scene = test::runPrism("farm submit " + dir_ + "/scene.json --frames 1-3 --out-dir " + dir_ + "/out -o "
                              + dir_ + "/still.exr", 60);
  EXPECT_EQ(scene.status, 2);
  EXPECT_NE(scene.output.find("still.exr: --output needs a frame number pattern"), std::string::npos) << scene.output;
}

// A frame split into four bands on the farm, merged by the dependent job, is the whole frame's file.
TEST_F(Farm, TiledFramesMergeToTheWholeRenderByteForByte) {
  const std::string scene = dir_ + "/scene.json";
  test::writeText(scene, tiledScene().dump());
  const std::string out = dir_ + "/out";
  auto submit = test::runPrism("farm submit " + scene + " -o " + out + "/beauty.####.exr --frames 1-2 --chunk 1 "
                               "--tiles 4 --out-dir " + out + " --wait", 180);
  ASSERT_EQ(submit.status, 0) << submit.output;
  const std::string job = lastLine(submit.output);
  // Two chunks of four bands: eight tile tasks and two merge tasks, one log each.
  size_t logs = 0;
  for (const auto& d : fs::directory_iterator(fs::path(out) / "farm"))
    for (const auto& l : fs::directory_iterator(d.path() / "logs")) {
      (void)l;
      ++logs;
    }
  EXPECT_EQ(logs, 10u);
  for (int f : {1, 2}) {
    const std::string whole = dir_ + "/whole." + std::to_string(f) + ".exr";
    auto r = test::runPrism("render " + scene + " --frame " + std::to_string(f) + " -q -o " + whole, 120);
    ASSERT_EQ(r.status, 0) << r.output;
    char name[32];
    std::snprintf(name, sizeof name, "/beauty.%04d.exr", f);
    ASSERT_TRUE(fs::exists(out + name)) << name << "\n" << submit.output;
    EXPECT_EQ(test::readText(whole), test::readText(out + name)) << name;
  }
  auto status = test::runPrism("farm status " + job, 60);
  EXPECT_EQ(status.status, 0) << status.output;
  EXPECT_NE(status.output.find("done         2  1-2"), std::string::npos) << status.output;
}

// A frame whose tiles fail fails its own chunk's merge; the other chunks merge, and resubmit
// renders only the failed frames again. The bad value is at frame 3, and frame 2 fails with it:
// its motion pass reads frame 3 (a bad frame 1 would already be refused by submit, which checks
// the scene at the first frame).
TEST_F(Farm, AFailedTileFailsItsChunkAloneAndResubmitRedoesIt) {
  json s = tiledScene();
  s["settings"]["frames"] = {1, 3};
  s["settings"]["spp"] = 1;
  s["objects"][0]["radius"] = {{"keys", {{1, 0.5}, {3, -1}}}, {"interp", "step"}};
  const std::string scene = dir_ + "/scene.json", out = dir_ + "/out";
  test::writeText(scene, s.dump());
  auto submit = test::runPrism("farm submit " + scene + " -o " + out + "/beauty.####.exr --frames 1-3 --chunk 1 "
                               "--tiles 2 --out-dir " + out + " --wait", 180);
  ASSERT_EQ(submit.status, 1) << submit.output;
  const std::string job = lastLine(submit.output);
  EXPECT_TRUE(fs::exists(out + "/beauty.0001.exr"));
  EXPECT_FALSE(fs::exists(out + "/beauty.0002.exr"));
  EXPECT_FALSE(fs::exists(out + "/beauty.0003.exr"));
  auto status = test::runPrism("farm status " + job, 60);
  EXPECT_EQ(status.status, 1) << status.output;
  EXPECT_NE(status.output.find("done         1  1"), std::string::npos) << status.output;
  EXPECT_NE(status.output.find("failed       2  2-3"), std::string::npos) << status.output;
  // The merge task says why it did not merge, and the tile's log why it failed.
  std::string logs;
  for (const auto& d : fs::directory_iterator(fs::path(out) / "farm"))
    for (const auto& l : fs::directory_iterator(d.path() / "logs")) logs += test::readText(l.path());
  EXPECT_NE(logs.find("did not end well (see its log): frames 3 not merged"), std::string::npos) << logs;
  EXPECT_NE(logs.find("(at frame 3, which the motion pass reads)"), std::string::npos) << logs;

  // Fixed, the failed frames are rendered and merged again, and are the whole render's files.
  s["objects"][0]["radius"] = 0.5;
  test::writeText(scene, s.dump());
  const auto frame1Time = fs::last_write_time(out + "/beauty.0001.exr");
  auto resubmit = test::runPrism("farm resubmit " + job + " --wait", 180);
  ASSERT_EQ(resubmit.status, 0) << resubmit.output;
  EXPECT_NE(resubmit.output.find("resubmitting 2 frames: 2-3"), std::string::npos) << resubmit.output;
  for (int f : {2, 3}) {
    auto whole = test::runPrism("render " + scene + " --frame " + std::to_string(f) + " -q -o " + dir_ + "/whole.exr", 120);
    ASSERT_EQ(whole.status, 0) << whole.output;
    EXPECT_EQ(test::readText(dir_ + "/whole.exr"), test::readText(out + "/beauty.000" + std::to_string(f) + ".exr")) << f;
  }
  EXPECT_EQ(fs::last_write_time(out + "/beauty.0001.exr"), frame1Time);  // not merged again
}

TEST_F(Farm, TiledDryRunChainsTheMergeAfterTheTiles) {
  const std::string scene = dir_ + "/scene.json";
  json small = tiledScene();
  small["camera"]["resolution"] = {8, 6};
  small["settings"]["overscan"] = 0;
  test::writeText(scene, small.dump());
  auto dry = test::runPrism("farm submit " + scene + " -o " + dir_ + "/out/b.####.exr --frames 1-5 --chunk 2 --tiles 3 "
                            "--out-dir " + dir_ + "/out --dry-run", 60);
  ASSERT_EQ(dry.status, 0) << dry.output;
  EXPECT_NE(dry.output.find("#SBATCH --array=0-8"), std::string::npos) << dry.output;  // 3 chunks x 3 tiles
  EXPECT_NE(dry.output.find("#SBATCH --array=0-2"), std::string::npos) << dry.output;  // 3 merges
  EXPECT_NE(dry.output.find("--dependency=afterany:<tiles-job-id> --export=ALL,PRISM_TILES_JOB=<tiles-job-id>"),
            std::string::npos)
      << dry.output;
  EXPECT_NE(dry.output.find("--tile \"$tile/3\""), std::string::npos) << dry.output;
  // More bands than the frame has rows is refused before anything is written for Slurm.
  auto many = test::runPrism("farm submit " + scene + " -o " + dir_ + "/out/b.####.exr --frames 1 --tiles 7 "
                             "--out-dir " + dir_ + "/out --dry-run", 60);
  EXPECT_EQ(many.status, 2);
  EXPECT_NE(many.output.find("scene.json: --tiles: the tile count N must be 1 to 6"), std::string::npos) << many.output;
}

namespace {

std::string quoted(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// Every file under `dir` whose name holds `word`.
size_t filesNamed(const std::string& dir, const std::string& word) {
  size_t n = 0;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(dir, ec); it != fs::recursive_directory_iterator(); it.increment(ec))
    if (it->path().filename().string().find(word) != std::string::npos) ++n;
  return n;
}

}  // namespace

// Issue 32, case 3: a newline in --out-dir or --partition ended the #SBATCH directive, and the
// next line ran as shell on the compute node. Control characters are refused, before any job
// folder is made; a space or a quote is a legal folder name and the job runs there.
TEST_F(Farm, AFolderWithSpacesAndQuotesRunsAndControlCharactersAreRefused) {
  writeInput(1);
  writeInput(2);
  const std::string g = graph();
  const std::string touch = "\ntouch " + dir_ + "/PWNED";
  for (const std::string& bad : {std::string("--out-dir ") + quoted(dir_ + "/o4" + touch + "4\n"),
                                 "--out-dir " + quoted(dir_ + "/o5") + " --partition " + quoted("debug" + touch + "5"),
                                 "--out-dir " + quoted(dir_ + "/o6") + " --set " + quoted("g.gain=2" + touch + "6")}) {
    auto r = test::runPrism("farm submit " + g + " --frames 1-2 " + bad + " --wait", 60);
    EXPECT_EQ(r.status, 2) << bad << "\n" << r.output;
    EXPECT_NE(r.output.find("holds a control character (byte 10)"), std::string::npos) << r.output;
  }
  EXPECT_EQ(filesNamed(dir_, "PWNED"), 0u);
  EXPECT_FALSE(fs::exists(dir_ + "/o5"));  // nothing made for a submission refused
  EXPECT_FALSE(fs::exists(dir_ + "/o6"));

  // A command substitution in the name would run in the job's working folder, this test's.
  const std::string out = dir_ + "/it's a \"shot\" $(touch INJECTED) `touch INJECTED` %A";
  auto r = test::runPrism("farm submit " + g + " --frames 1-2 --chunk 1 --out-dir " + quoted(out) + " --wait", 120);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(test::at(readExr(out + "/comp.0002.exr"), "R", 0, 0), 6.0f);
  EXPECT_FALSE(fs::exists(fs::current_path() / "INJECTED"));
  EXPECT_FALSE(fs::exists(fs::path(dir_) / "INJECTED"));
  // The logs went into the folder's own logs/, its '%A' not taken as Slurm's job id.
  size_t logs = 0;
  for (const auto& d : fs::directory_iterator(fs::path(out) / "farm"))
    for (const auto& l : fs::directory_iterator(d.path() / "logs")) logs += l.path().extension() == ".log";
  EXPECT_EQ(logs, 2u);
  auto status = test::runPrism("farm status " + lastLine(r.output), 60);
  EXPECT_EQ(status.status, 0) << status.output;
}

// Issue 32, case 3: job.json on a shared disk is anyone's to edit; its job ids went through the
// shell to squeue, and the id on the command line into the registry's path.
TEST_F(Farm, JobIdsAreNumbersWhereverTheyComeFrom) {
  writeInput(1);
  const std::string g = graph(), out = dir_ + "/out";
  auto submit = test::runPrism("farm submit " + g + " --frames 1 --out-dir " + out + " --wait", 120);
  ASSERT_EQ(submit.status, 0) << submit.output;
  const std::string job = lastLine(submit.output);
  for (const std::string& id : {std::string("../../../../etc/passwd"), std::string("1;id"), std::string("")}) {
    auto r = test::runPrism("farm status " + quoted(id), 60);
    EXPECT_EQ(r.status, 2) << id << "\n" << r.output;
    EXPECT_NE(r.output.find("expected a numeric Slurm job id"), std::string::npos) << r.output;
  }
  // A job folder edited to carry a command in a submission's id.
  fs::path jobJson;
  for (const auto& d : fs::directory_iterator(fs::path(out) / "farm")) jobJson = d.path() / "job.json";
  json j = json::parse(test::readText(jobJson.string()));
  j["submissions"][0]["job"] = "2; touch " + dir_ + "/PWNED10; echo";  // as issue 32 ran it
  test::writeText(jobJson.string(), j.dump());
  for (const char* verb : {"status", "resubmit"}) {
    auto r = test::runPrism(std::string("farm ") + verb + " " + job, 60);
    EXPECT_EQ(r.status, 2) << r.output;
    EXPECT_NE(r.output.find("submissions[].job: expected a numeric Slurm job id"), std::string::npos) << r.output;
  }
  // ... or a newline in a path a script takes.
  j = json::parse(test::readText(jobJson.string()));
  j["submissions"][0]["job"] = job;
  j["out_dir"] = out + "\ntouch " + dir_ + "/PWNED11";
  test::writeText(jobJson.string(), j.dump());
  auto r = test::runPrism("farm resubmit " + job + " --dry-run", 60);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("out_dir: holds a control character"), std::string::npos) << r.output;
  EXPECT_EQ(filesNamed(dir_, "PWNED"), 0u);
}

// Issue 32, case 7: a frame truncated to 60% kept its header and counted as done; status and
// resubmit now take it as missing, and resubmit renders it again.
TEST_F(Farm, AFrameCutShortIsNotDone) {
  writeInput(1);
  writeInput(2);
  const std::string g = graph(), out = dir_ + "/out";
  auto submit = test::runPrism("farm submit " + g + " --frames 1-2 --out-dir " + out + " --wait", 120);
  ASSERT_EQ(submit.status, 0) << submit.output;
  const std::string job = lastLine(submit.output);
  const std::string frame2 = out + "/comp.0002.exr";
  fs::resize_file(frame2, fs::file_size(frame2) * 6 / 10);
  auto status = test::runPrism("farm status " + job, 60);
  EXPECT_EQ(status.status, 1) << status.output;
  EXPECT_NE(status.output.find("done         1  1"), std::string::npos) << status.output;
  EXPECT_NE(status.output.find("missing      1  2"), std::string::npos) << status.output;
  auto resubmit = test::runPrism("farm resubmit " + job + " --wait", 120);
  ASSERT_EQ(resubmit.status, 0) << resubmit.output;
  EXPECT_NE(resubmit.output.find("resubmitting 1 frames: 2"), std::string::npos) << resubmit.output;
  EXPECT_EQ(test::at(readExr(frame2), "R", 0, 0), 6.0f);
}

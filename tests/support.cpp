#include "tests/support.h"

#include "core/error.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <sys/wait.h>

namespace fs = std::filesystem;

namespace prism::test {

std::string scratchDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  fs::path dir = fs::current_path() / "scratch" /
                 (std::string(info->test_suite_name()) + "." + info->name());
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

std::string sourcePath(const std::string& relative) { return std::string(PRISM_SOURCE_DIR) + "/" + relative; }

CommandResult runPrism(const std::string& args, int timeoutSeconds) {
  std::string cmd = (timeoutSeconds > 0 ? "timeout -s KILL " + std::to_string(timeoutSeconds) + " " : std::string()) +
                    PRISM_BINARY + " " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return {-1, "popen failed"};
  std::string out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) out.append(buf.data(), n);
  int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

void writeText(const std::string& file, const std::string& text) {
  std::ofstream out(file);
  out << text;
}

std::string readText(const std::string& file) {
  std::ifstream in(file);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

LayerError compareLayers(const Image& a, const std::string& layerA, const Image& b, const std::string& layerB) {
  Image la = a.layer(layerA), lb = b.layer(layerB);
  LayerError e;
  for (const auto& ca : la.channels()) {
    const Channel& cb = lb.channel(ca.name);
    for (size_t i = 0; i < ca.data->size(); ++i) {
      const double x = (*ca.data)[i], y = (*cb.data)[i];
      e.maxAbs = std::max(e.maxAbs, std::isnan(x - y) ? HUGE_VAL : std::fabs(x - y));
      e.peak = std::max(e.peak, std::fabs(x));
    }
  }
  return e;
}

float at(const Image& image, const std::string& name, int x, int y) {
  return (*image.channel(name).data)[size_t(y) * size_t(image.width()) + size_t(x)];
}

std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

const std::vector<float>& plane(const Image& image, const std::string& name) { return *image.channel(name).data; }

double passIdentityError(const Image& render) {
  double maxErr = 0, peak = 0;
  const char* layers[] = {"ambient", "diffuse", "specular", "reflection", "indirect", "emission", "background"};
  for (const char* c : {"R", "G", "B"}) {
    const auto& beauty = plane(render, c);
    for (size_t i = 0; i < beauty.size(); ++i) {
      double sum = 0;
      for (const char* l : layers) sum += plane(render, std::string(l) + "." + c)[i];
      maxErr = std::max(maxErr, std::fabs(sum - beauty[i]));
      peak = std::max(peak, double(std::fabs(beauty[i])));
    }
  }
  return maxErr / peak;
}

const nlohmann::json& cyclesSetJson() {
  static const nlohmann::json j = nlohmann::json::parse(std::ifstream(sourcePath("tests/data/cycles-set/camera.json")));
  return j;
}

}  // namespace prism::test

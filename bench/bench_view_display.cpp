// prism view's display bytes at 1920x1080: the per-channel thresholds against the transform run
// pixel by pixel (viewer/display.cpp), alternating, medians of --runs each; also the CPU share
// the process got, since the VM is shared.
//   build/bench/bench_view_display [--runs 9] [--width 1920 --height 1080]
#include "bench/bench_common.h"
#include "viewer/display.h"

#include <chrono>
#include <cstdio>
#include <ctime>

int main(int argc, char** argv) {
  const int runs = prism::bench::argInt(argc, argv, "--runs", 9);
  const int w = prism::bench::argInt(argc, argv, "--width", 1920), h = prism::bench::argInt(argc, argv, "--height", 1080);
  prism::Image image(w, h);
  std::vector<float> r(size_t(w) * h), g(r.size()), b(r.size());
  // Values over the range a beauty holds, with every 8-bit level hit.
  for (size_t i = 0; i < r.size(); ++i) r[i] = float(i % 997) / 700.0f, g[i] = float(i % 113) / 90.0f, b[i] = 0.3f;
  image.addChannel("R", r);
  image.addChannel("G", g);
  image.addChannel("B", b);
  prism::view::DisplayOptions o;
  prism::view::renderPicture(image, o);  // the thresholds are found once per display setting
  std::vector<double> fast, exact;
  using Clock = std::chrono::steady_clock;
  const Clock::time_point wall0 = Clock::now();
  const std::clock_t cpu0 = std::clock();
  for (int k = 0; k < runs; ++k) {
    auto t0 = Clock::now();
    auto p = prism::view::renderPicture(image, o);
    auto t1 = Clock::now();
    auto q = prism::view::renderPictureExactly(image, o);
    auto t2 = Clock::now();
    if (p.rgba != q.rgba) {
      std::fprintf(stderr, "bench_view_display: the two paths gave different bytes\n");
      return 1;
    }
    fast.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    exact.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
  }
  const double wall = std::chrono::duration<double>(Clock::now() - wall0).count();
  const double cpu = double(std::clock() - cpu0) / CLOCKS_PER_SEC;
  std::printf("%dx%d, %d runs each: thresholds %.1f ms, pixel by pixel %.1f ms (medians; %.2fx); CPU %.0f %% of one core\n",
              w, h, runs, prism::bench::median(fast), prism::bench::median(exact),
              prism::bench::median(exact) / prism::bench::median(fast), 100 * cpu / wall);
  return 0;
}

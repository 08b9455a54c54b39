#include "core/progress.h"

#include <cstdio>
#include <unistd.h>

namespace prism {

namespace {
std::atomic<ProgressObserver*> observer{nullptr};
}  // namespace

void setProgressObserver(ProgressObserver* o) { observer.store(o, std::memory_order_release); }

Progress::Progress(std::string label, size_t total, bool enabled)
    : label_(std::move(label)), total_(total ? total : 1), enabled_(enabled),
      tty_(isatty(STDERR_FILENO)), start_(std::chrono::steady_clock::now()) {}

void Progress::advance(size_t n) {
  const size_t done = done_.fetch_add(n) + n;
  if (ProgressObserver* o = observer.load(std::memory_order_acquire)) o->progressed(label_, done, total_);
  if (enabled_) print(done, false);
}

void Progress::finish() {
  if (ProgressObserver* o = observer.load(std::memory_order_acquire)) o->progressed(label_, total_, total_);
  if (enabled_) print(total_, true);
}

void Progress::print(size_t done, bool final) {
  std::lock_guard<std::mutex> lock(mutex_);
  const int percent = int(100.0 * double(done) / double(total_));
  const int decile = percent / 10;
  if (!tty_ && decile == lastDecile_ && !final) return;
  if (!tty_ && final && lastDecile_ == 10) return;
  lastDecile_ = decile;
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  std::fprintf(stderr, "%s%s %3d%% (%zu/%zu) %.1fs%s", tty_ ? "\r" : "", label_.c_str(), percent,
               done, total_, seconds, (!tty_ || final) ? "\n" : "");
  std::fflush(stderr);
}

}  // namespace prism

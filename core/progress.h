#pragma once
// A progress line on stderr for long work. On a terminal it redraws one line; in a log it prints
// a line every 10%, so CI logs stay readable.
#include <atomic>
#include <chrono>
#include <mutex>
#include <string>

namespace prism {

// Told of every Progress's advance, printed or not: prism view's server, whose page shows how far
// the node being evaluated is. One for the process at a time (setProgressObserver); called from
// the threads that advance, so it must be cheap and thread-safe.
class ProgressObserver {
 public:
  virtual ~ProgressObserver() = default;
  virtual void progressed(const std::string& label, size_t done, size_t total) = 0;
};
// Null: none. The caller keeps `observer` alive until it sets another or null.
void setProgressObserver(ProgressObserver* observer);

class Progress {
 public:
  Progress(std::string label, size_t total, bool enabled = true);
  void advance(size_t n = 1);  // thread-safe
  void finish();

 private:
  void print(size_t done, bool final);
  std::string label_;
  size_t total_;
  bool enabled_, tty_;
  std::atomic<size_t> done_{0};
  int lastDecile_ = -1;
  std::mutex mutex_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace prism

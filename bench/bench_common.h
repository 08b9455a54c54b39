#pragma once
// What every timed harness in bench/ needs: medians, a few command-line flags, and fresh memory.
#include <malloc.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <vector>

namespace prism::bench {

// Makes every allocation of a megabyte or more (every full-image plane) a fresh mapping, as in a
// one-shot `prism run`: otherwise glibc recycles freed planes for some runs and not others, and a
// timing measures the heap's state rather than the code.
inline void freshMappings() { mallopt(M_MMAP_THRESHOLD, 1 << 20); }

inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

inline const char* argStr(int argc, char** argv, const char* name, const char* fallback) {
  for (int i = 1; i + 1 < argc; ++i)
    if (!std::strcmp(argv[i], name)) return argv[i + 1];
  return fallback;
}

inline int argInt(int argc, char** argv, const char* name, int fallback) {
  const char* v = argStr(argc, argv, name, nullptr);
  return v ? std::atoi(v) : fallback;
}

inline double argDouble(int argc, char** argv, const char* name, double fallback) {
  const char* v = argStr(argc, argv, name, nullptr);
  return v ? std::atof(v) : fallback;
}

inline bool hasFlag(int argc, char** argv, const char* name) {
  for (int i = 1; i < argc; ++i)
    if (!std::strcmp(argv[i], name)) return true;
  return false;
}

}  // namespace prism::bench

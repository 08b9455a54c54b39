#include "core/memory.h"

#include "core/error.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>

#include <malloc.h>
#include <sys/resource.h>

namespace prism {

namespace {

constexpr uint64_t kMax = std::numeric_limits<uint64_t>::max();

uint64_t mul(uint64_t a, uint64_t b) {
  if (a != 0 && b > kMax / a) return kMax;
  return a * b;
}

uint64_t parseLimit(const char* text) {
  const std::string s(text);
  size_t i = 0;
  uint64_t n = 0;
  while (i < s.size() && std::isdigit(static_cast<unsigned char>(s[i]))) {
    n = addBytes(mul(n, 10), uint64_t(s[i] - '0'));
    ++i;
  }
  uint64_t scale = 1;
  if (i < s.size()) {
    switch (std::toupper(static_cast<unsigned char>(s[i]))) {
      case 'K': scale = uint64_t(1) << 10; break;
      case 'M': scale = uint64_t(1) << 20; break;
      case 'G': scale = uint64_t(1) << 30; break;
      default: scale = 0;
    }
    ++i;
  }
  if (i == 0 || scale == 0 || i != s.size())
    throw Error("PRISM_MEMORY_LIMIT: expected a number of bytes (optionally with K, M or G), got \"" + s + "\"");
  return mul(n, scale);
}

uint64_t memAvailable() {
  std::ifstream in("/proc/meminfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("MemAvailable:", 0) != 0) continue;
    std::istringstream fields(line.substr(13));
    uint64_t kib = 0;
    if (fields >> kib) return mul(kib, 1024);
  }
  return 0;
}

// A cgroup file holding one number of bytes ("max" or absent: no limit).
uint64_t readCgroupValue(const std::string& path) {
  std::ifstream in(path);
  std::string text;
  if (!(in >> text) || text == "max") return kMax;
  uint64_t n = 0;
  for (char c : text) {
    if (!std::isdigit(static_cast<unsigned char>(c))) return kMax;
    n = addBytes(mul(n, 10), uint64_t(c - '0'));
  }
  return n;
}

// What one cgroup folder leaves under its limit: limit - usage, kMax where it has no limit.
uint64_t headroomIn(const std::string& dir, const char* limitFile, const char* usageFile) {
  const uint64_t limit = readCgroupValue(dir + "/" + limitFile);
  if (limit == kMax) return kMax;
  const uint64_t usage = readCgroupValue(dir + "/" + usageFile);
  return usage == kMax ? limit : limit - std::min(limit, usage);
}

// A line "Key:   N kB" of /proc/self/status, in bytes; kMax where it is absent.
uint64_t statusBytes(const std::string& statusFile, const char* key) {
  std::ifstream in(statusFile);
  std::string line;
  const std::string prefix = std::string(key) + ":";
  while (std::getline(in, line)) {
    if (line.rfind(prefix, 0) != 0) continue;
    std::istringstream fields(line.substr(prefix.size()));
    uint64_t kib = 0;
    if (fields >> kib) return mul(kib, 1024);
  }
  return kMax;
}

}  // namespace

uint64_t rlimitHeadroom(const std::string& statusFile) {
  uint64_t headroom = kMax;
  // RLIMIT_AS bounds every mapping (VmSize); RLIMIT_DATA, since Linux 4.7, the private writable
  // ones (VmData), which is what malloc's large blocks are.
  const std::pair<int, const char*> limits[] = {{RLIMIT_AS, "VmSize"}, {RLIMIT_DATA, "VmData"}};
  for (const auto& [resource, key] : limits) {
    rlimit r{};
    if (getrlimit(resource, &r) != 0 || r.rlim_cur == RLIM_INFINITY) continue;
    const uint64_t used = statusBytes(statusFile, key);
    const uint64_t limit = uint64_t(r.rlim_cur);
    headroom = std::min(headroom, used == kMax ? limit : limit - std::min(limit, used));
  }
  return headroom;
}

uint64_t cgroupHeadroom(const std::string& procSelfCgroup, const std::string& cgroupRoot) {
  std::ifstream in(procSelfCgroup);
  std::string line;
  uint64_t headroom = kMax;
  while (std::getline(in, line)) {
    // "0::/path" (v2) or "4:memory:/path" (v1; the controller list may hold several, "4:cpu,memory:")
    const auto first = line.find(':'), second = line.find(':', first + 1);
    if (first == std::string::npos || second == std::string::npos) continue;
    const std::string controllers = line.substr(first + 1, second - first - 1);
    std::string path = line.substr(second + 1);
    std::string base;
    const char *limitFile, *usageFile;
    if (controllers.empty()) {
      base = cgroupRoot;
      limitFile = "memory.max";
      usageFile = "memory.current";
    } else if (("," + controllers + ",").find(",memory,") != std::string::npos) {
      base = cgroupRoot + "/memory";
      limitFile = "memory.limit_in_bytes";
      usageFile = "memory.usage_in_bytes";
    } else {
      continue;
    }
    // Every ancestor's limit binds too; a container sees its own cgroup as the root, so the
    // folders that do not exist are skipped.
    for (;;) {
      headroom = std::min(headroom, headroomIn(base + path, limitFile, usageFile));
      if (path.empty() || path == "/") break;
      const auto slash = path.rfind('/');
      path = slash == std::string::npos || slash == 0 ? "" : path.substr(0, slash);
    }
  }
  return headroom;
}

uint64_t addBytes(uint64_t a, uint64_t b) { return b > kMax - a ? kMax : a + b; }

uint64_t planeBytes(uint64_t planes, uint64_t width, uint64_t height, uint64_t bytesPerValue) {
  return mul(mul(mul(planes, width), height), bytesPerValue);
}

uint64_t availableMemory(std::string* source) {
  if (const char* limit = std::getenv("PRISM_MEMORY_LIMIT"); limit && *limit) {
    if (source) *source = "PRISM_MEMORY_LIMIT";
    return parseLimit(limit);
  }
  const uint64_t machine = memAvailable();
  const uint64_t cgroup = cgroupHeadroom("/proc/self/cgroup", "/sys/fs/cgroup");
  // `ulimit -v` (or -d) binds too: past it malloc fails, and the run died of std::bad_alloc with
  // no figures.
  const uint64_t rlimit = rlimitHeadroom("/proc/self/status");
  uint64_t best = machine;
  if (source) *source = "MemAvailable in /proc/meminfo";
  if (cgroup != kMax && (best == 0 || cgroup < best)) {
    best = cgroup;
    if (source) *source = "the memory limit of this process's cgroup, less what it uses";
  }
  if (rlimit != kMax && (best == 0 || rlimit < best)) {
    best = rlimit;
    if (source) *source = "this process's address-space limit (ulimit -v or -d), less what it has mapped";
  }
  return best;
}

void reuseFreedMemory(uint64_t heapToKeep) {
  // 32 MiB is glibc's largest mapping threshold on 64-bit (DEFAULT_MMAP_THRESHOLD_MAX).
  static bool mmapSet = false;
  static uint64_t trimThreshold = 0;
  constexpr uint64_t kMaxTrim = uint64_t(1) << 30;
  if (!mmapSet) mmapSet = mallopt(M_MMAP_THRESHOLD, 32 << 20) == 1;
  const uint64_t keep = std::min(heapToKeep, kMaxTrim);
  if (keep > trimThreshold && mallopt(M_TRIM_THRESHOLD, int(keep)) == 1) trimThreshold = keep;
}

std::string formatBytes(uint64_t bytes) {
  char buf[32];
  const double b = double(bytes);
  if (bytes >= (uint64_t(1) << 30)) std::snprintf(buf, sizeof buf, "%.1f GiB", b / double(uint64_t(1) << 30));
  else if (bytes >= (uint64_t(1) << 20)) std::snprintf(buf, sizeof buf, "%.1f MiB", b / double(uint64_t(1) << 20));
  else if (bytes >= 1024) std::snprintf(buf, sizeof buf, "%.1f KiB", b / 1024.0);
  else std::snprintf(buf, sizeof buf, "%llu bytes", static_cast<unsigned long long>(bytes));
  return buf;
}

void checkMemory(uint64_t needed, const std::string& file, const std::string& what) {
  std::string source;
  const uint64_t available = availableMemory(&source);
  if (available == 0 || needed <= available) return;
  throw Error(file + ": " + what + " needs " + formatBytes(needed) + " of memory, but only " + formatBytes(available) +
              " is available (" + source + ")");
}

}  // namespace prism

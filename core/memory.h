#pragma once
// Refusing work that cannot fit in memory before allocating for it. A 32768x32768 render of every
// pass needs over 100 GiB; without a check it traced for most of a minute and then died of
// std::bad_alloc (or of the kernel's OOM killer, with no message at all). Each entry that
// allocates full images estimates what it needs first (the rules are in docs/scene-format.md and
// docs/graph-format.md) and compares it with what the machine has.
#include <cstdint>
#include <string>

namespace prism {

// Bytes this process may count on: PRISM_MEMORY_LIMIT (a number of bytes, optionally with a K, M
// or G suffix of powers of 1024) when set, else the smallest of MemAvailable of /proc/meminfo,
// what the process's memory cgroup leaves (a container or a Slurm job is killed at its cgroup's
// limit, long before the machine runs out) and what its address-space limits leave; 0 when none
// is known, which disables the check.
// `source` receives where the figure came from.
uint64_t availableMemory(std::string* source = nullptr);

// The tightest limit - usage over the memory cgroups that `procSelfCgroup` (a /proc/PID/cgroup
// file) names and their ancestors, v1 and v2, read under `cgroupRoot` (/sys/fs/cgroup);
// UINT64_MAX where none has a limit.
uint64_t cgroupHeadroom(const std::string& procSelfCgroup, const std::string& cgroupRoot);

// What the soft RLIMIT_AS and RLIMIT_DATA (ulimit -v, -d) leave above the process's VmSize and
// VmData, read from `statusFile` (/proc/self/status); UINT64_MAX where neither is set.
uint64_t rlimitHeadroom(const std::string& statusFile);

// Throws prism::Error "`file`: `what` needs N GiB of memory, but only M GiB is available (...)"
// when `needed` exceeds availableMemory().
void checkMemory(uint64_t needed, const std::string& file, const std::string& what);

// Bytes of `planes` float planes of width x height, saturating instead of wrapping.
uint64_t planeBytes(uint64_t planes, uint64_t width, uint64_t height, uint64_t bytesPerValue = 4);
uint64_t addBytes(uint64_t a, uint64_t b);  // saturating

// Work that frees and takes blocks of the same sizes over and over (a graph's bands) keeps them:
// blocks up to 32 MiB come from the heap rather than fresh mappings, and up to `heapToKeep` of
// freed heap stays for the next round instead of going back to the kernel. By default glibc
// returned each band's memory and faulted it in again for the next: 22k page faults for a
// six-layer 1080p frame in 64-row bands against 9.5k, and 30% of its time. Process-wide (glibc's
// mallopt, which also ends glibc's own adjustment of the two); only ever raises them.
void reuseFreedMemory(uint64_t heapToKeep);

// "512 MiB", "3.2 GiB".
std::string formatBytes(uint64_t bytes);

}  // namespace prism

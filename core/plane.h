#pragma once
// Full-image float planes (decoded channels, fused results) whose pages are mapped in one go.
// A 1080p plane is 8 MB: 2025 first-touch page faults when it is filled the ordinary way, and on
// the paravirtualised development VM each fault costs ~10-15 us, so faulting in the 18 planes of
// a six-layer read took ~0.5 s, longer than the copy it precedes. Asking for transparent huge
// pages on the 2 MB-aligned interior and populating the whole range with one madvise call turns
// that into ~40 faults and a single kernel entry (measured: 0.40 s -> 0.06 s for 149 MB). The
// buffer stays a plain std::vector<float>, so Image and every consumer are unchanged; where the
// kernel lacks either advice the calls fail harmlessly and the zero-fill faults pages as before.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include <sys/mman.h>

#include <tbb/parallel_for.h>

#ifndef MADV_POPULATE_WRITE
#define MADV_POPULATE_WRITE 23  // Linux 5.14; older kernels answer EINVAL, which is ignored
#endif

namespace prism {

// Zero-filled, n floats, pages resident.
inline std::shared_ptr<std::vector<float>> newPlane(size_t n) {
  auto plane = std::make_shared<std::vector<float>>();
  plane->reserve(n);
  constexpr uintptr_t kHuge = uintptr_t(1) << 21, kPage = 4096;
  const uintptr_t begin = reinterpret_cast<uintptr_t>(plane->data()), end = begin + n * sizeof(float);
  if (n * sizeof(float) >= kHuge) {
    const uintptr_t hugeBegin = (begin + kHuge - 1) & ~(kHuge - 1), hugeEnd = end & ~(kHuge - 1);
    if (hugeEnd > hugeBegin) madvise(reinterpret_cast<void*>(hugeBegin), hugeEnd - hugeBegin, MADV_HUGEPAGE);
    const uintptr_t pageBegin = begin & ~(kPage - 1), pageEnd = (end + kPage - 1) & ~(kPage - 1);
    madvise(reinterpret_cast<void*>(pageBegin), pageEnd - pageBegin, MADV_POPULATE_WRITE);
  }
  plane->resize(n);
  return plane;
}

// `count` planes, mapped and zero-filled on all cores: the kernel's page clearing and the
// zero-fill are memory-bound work worth splitting.
inline std::vector<std::shared_ptr<std::vector<float>>> newPlanes(size_t count, size_t n) {
  std::vector<std::shared_ptr<std::vector<float>>> planes(count);
  tbb::parallel_for(size_t(0), count, [&](size_t i) { planes[i] = newPlane(n); });
  return planes;
}

}  // namespace prism

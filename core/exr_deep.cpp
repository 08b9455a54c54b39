// Deep EXR parts flattened for reading (readExr and ExrRowReader under DeepMode::Flatten).
#include "core/error.h"
#include "core/exr_internal.h"
#include "core/memory.h"

#include <OpenEXR/ImfDeepFrameBuffer.h>
#include <OpenEXR/ImfDeepScanLineInputPart.h>
#include <OpenEXR/ImfDeepTiledInputPart.h>
#include <OpenEXR/ImfPartType.h>

#include <algorithm>
#include <numeric>

namespace prism::exrio {

namespace {

// Rows of a deep scanline part read at once: the sample buffers hold this band only.
constexpr int kDeepBandRows = 64;

}  // namespace

// Per pixel the samples sorted by Z (stable, so equal depths keep the file's order) and composited
// front to back, out += T·sample, T *= 1 − A, which is "over" of premultiplied samples; Z and ZBack
// are the front sample's, and 0 where a pixel has no sample. Volumes that overlap in depth are not
// split as OpenEXR's "Interpreting Deep Pixels" describes: each sample counts whole at its Z. Each
// pixel is its own, so a band of rows flattens to the same bits as the whole part.
void flattenDeepRows(const std::string& file, Imf::MultiPartInputFile& in, int part, const std::vector<std::string>& names,
                     const std::vector<std::shared_ptr<std::vector<float>>>& planes, int y0, int y1) {
  const Imf::Header& h = in.header(part);
  const Imath::Box2i dw = h.dataWindow();
  const size_t w = size_t(dw.max.x - dw.min.x + 1);
  std::vector<std::string> reads = names;
  const auto indexOf = [&](const std::string& n) {
    const auto it = std::find(reads.begin(), reads.end(), n);
    if (it != reads.end()) return size_t(it - reads.begin());
    reads.push_back(n);
    return reads.size() - 1;
  };
  const size_t ia = indexOf("A"), iz = indexOf("Z");
  std::vector<bool> depth(reads.size());
  for (size_t c = 0; c < reads.size(); ++c) depth[c] = reads[c] == "Z" || reads[c] == "ZBack";

  // Reads the samples of `box` (readCounts after the frame buffer is set, then readSamples) and
  // composites those of its rows in [y0, y1) into the planes (a row of tiles may reach past them).
  const auto flattenBox = [&](const Imath::Box2i& box, const auto& readCounts, const auto& readSamples) {
    const size_t bw = size_t(box.max.x - box.min.x + 1), bh = size_t(box.max.y - box.min.y + 1);
    const ptrdiff_t origin = ptrdiff_t(box.min.x) + ptrdiff_t(box.min.y) * ptrdiff_t(bw);
    std::vector<unsigned> counts(bw * bh);
    std::vector<std::vector<float*>> pointers(reads.size(), std::vector<float*>(bw * bh));
    Imf::DeepFrameBuffer fb;
    fb.insertSampleCountSlice(Imf::Slice(Imf::UINT, reinterpret_cast<char*>(counts.data()) - origin * ptrdiff_t(sizeof(unsigned)),
                                         sizeof(unsigned), sizeof(unsigned) * bw));
    for (size_t c = 0; c < reads.size(); ++c)
      fb.insert(reads[c], Imf::DeepSlice(Imf::FLOAT, reinterpret_cast<char*>(pointers[c].data()) - origin * ptrdiff_t(sizeof(float*)),
                                         sizeof(float*), sizeof(float*) * bw, sizeof(float)));
    readCounts(fb);
    const uint64_t total = std::accumulate(counts.begin(), counts.end(), uint64_t(0));
    // Counts come from compressed data: a small file may claim billions of samples.
    checkMemory(planeBytes(reads.size(), total, 1), file,
                "flattening " + std::to_string(total) + " deep samples of " + std::to_string(reads.size()) +
                    " channels in " + describeBox(toBox(box)));
    std::vector<std::vector<float>> samples(reads.size(), std::vector<float>(total));
    for (size_t c = 0; c < reads.size(); ++c)
      for (size_t i = 0, offset = 0; i < counts.size(); offset += counts[i++]) pointers[c][i] = samples[c].data() + offset;
    readSamples();
    std::vector<uint32_t> order;
    std::vector<float> sum(names.size());
    for (size_t by = 0, i = 0, offset = 0; by < bh; ++by) {
      const int y = box.min.y + int(by);
      if (y < y0 || y >= y1) {
        for (size_t bx = 0; bx < bw; ++bx) offset += counts[i++];
        continue;
      }
      for (size_t bx = 0; bx < bw; offset += counts[i++], ++bx) {
        const size_t n = counts[i];
        const float* z = samples[iz].data() + offset;
        const float* a = samples[ia].data() + offset;
        order.resize(n);
        std::iota(order.begin(), order.end(), 0u);
        std::stable_sort(order.begin(), order.end(), [&](uint32_t x, uint32_t y) { return z[x] < z[y]; });
        std::fill(sum.begin(), sum.end(), 0.0f);
        float transmitted = 1.0f;
        for (uint32_t k : order) {
          for (size_t c = 0; c < names.size(); ++c)
            if (!depth[c]) sum[c] += transmitted * samples[c][offset + k];
          transmitted *= 1.0f - a[k];
        }
        const size_t pixel = size_t(y - y0) * w + size_t(box.min.x - dw.min.x) + bx;
        for (size_t c = 0; c < names.size(); ++c)
          (*planes[c])[pixel] = !depth[c] ? sum[c] : n ? samples[c][offset + order[0]] : 0.0f;
      }
    }
  };
  if (h.type() == Imf::DEEPSCANLINE) {
    Imf::DeepScanLineInputPart src(in, part);
    for (int b0 = y0; b0 < y1; b0 += kDeepBandRows) {
      const int b1 = std::min(y1, b0 + kDeepBandRows) - 1;
      flattenBox(Imath::Box2i({dw.min.x, b0}, {dw.max.x, b1}),
                 [&](const Imf::DeepFrameBuffer& fb) {
                   src.setFrameBuffer(fb);
                   src.readPixelSampleCounts(b0, b1);
                 },
                 [&] { src.readPixels(b0, b1); });
    }
  } else {
    // A row of tiles at a time, as the scanline case reads a band of rows: those the rows touch.
    Imf::DeepTiledInputPart src(in, part);
    const int last = src.numXTiles(0) - 1;
    const int tileH = int(src.tileYSize());
    for (int ty = (y0 - dw.min.y) / tileH; ty <= (y1 - 1 - dw.min.y) / tileH && ty < src.numYTiles(0); ++ty) {
      const Imath::Box2i row(src.dataWindowForTile(0, ty).min, src.dataWindowForTile(last, ty).max);
      flattenBox(row,
                 [&](const Imf::DeepFrameBuffer& fb) {
                   src.setFrameBuffer(fb);
                   src.readPixelSampleCounts(0, last, ty, ty);
                 },
                 [&] { src.readTiles(0, last, ty, ty); });
    }
  }
}

}  // namespace prism::exrio

#pragma once
// OpenImageIO, loaded on first use. Debian's libOpenImageIO pulls in about 260 shared libraries
// (OpenCV, GDAL, ffmpeg, DCMTK, ...) whose loading and static constructors cost about 0.45 s per
// process; a run that only reads and writes EXR (the renderer writing its passes, a graph of EXR
// files) needs none of them. So everything prism asks of OpenImageIO goes through this table,
// which libprism_oiio.so (core/oiio_module.cpp, the only code that includes OIIO headers) fills
// when it is first dlopen()ed. The table speaks only standard types: no exception, allocation
// policy or OIIO type crosses the boundary.
#include <map>
#include <string>
#include <vector>

namespace prism::oiio {

struct PlanarPixels {
  int width = 0, height = 0;
  std::vector<std::string> channels;
  std::vector<std::vector<float>> planes;  // one per channel; empty for a header-only read
};

// A rectangle of pixels, (x, y) its top left in display coordinates (core/image.h's Box as plain
// numbers, so this header needs nothing of prism's).
struct Window {
  int x = 0, y = 0, width = 0, height = 0;
};

// Planar float pixels of a data window inside a display window: what an ImageBuf holds, with
// the channels apart. The input of an algorithm only points at the caller's planes.
struct PixelsView {
  Window data, display;
  std::vector<std::string> channels;
  std::vector<const float*> planes;  // one per channel, data.width * data.height values, rows from the top
  int alphaChannel = -1;             // index in channels, for premult and unpremult
};
struct WindowedPixels {
  Window data, display;
  std::vector<std::string> channels;
  std::vector<std::vector<float>> planes;
};

// One ImageBufAlgo operation by name, with what it needs. The module runs it on an ImageBuf whose
// data window and display window (full window) are the input's, exactly as oiiotool would.
//   blur       make_kernel("gaussian", width, height) and convolve
//   median     median_filter(width, height)
//   fixnan     fixNonFinite; strings["mode"] "box3" or "black"; counters["pixels_fixed"]
//   premult, unpremult   alphaChannel of the input
//   crop       crop to `box` (the display window is kept)
//   resize     resize to data window `box` in display window `display`; strings["filter"]
//   fit        fit into display window `display`; strings["filter"], strings["fillmode"]
//              (letterbox, width, height), numbers["exact"] (0 or 1)
//   warp       warp by the 3x3 row-vector `matrix` (Imath's M33f order), strings["filter"];
//              the data window and display window are kept, pixels outside are black
// An empty filter name is ImageBufAlgo's own choice for the operation.
struct Algorithm {
  std::string name;
  std::map<std::string, double> numbers;
  std::map<std::string, std::string> strings;
  Window box, display;
  std::vector<float> matrix;
  int threads = 0;  // 0: OpenImageIO's default (every core)
};

struct TextureInfo {
  int channels = 3;
  bool eightBit = false;  // 8-bit files are sRGB-encoded colour
};

struct Api {
  int version;
  // False with `error` set where the file cannot be read.
  bool (*readHeader)(const std::string& file, PlanarPixels& out, std::string& error);
  bool (*read)(const std::string& file, PlanarPixels& out, std::string& error);
  // 8-bit RGB, the format chosen by `formatName`'s extension, written to `path`.
  bool (*writeRgb8)(const std::string& formatName, const std::string& path, int width, int height,
                    const float* rgb, std::string& error);
  // A texture system, its per-file handles and filtered lookups (periodic wrap, s right, t down).
  void* (*createTextureSystem)();
  void (*destroyTextureSystem)(void* system);
  void* (*textureHandle)(void* system, const std::string& file, TextureInfo& info, std::string& error);
  // False where the file could not be read; the texture system's message is then textureError's.
  bool (*texture)(void* system, void* handle, int channels, float s, float t, float* result);
  std::string (*textureError)(void* system);
  // Decodes every pixel of every MIP level of the file's first image, a band at a time, and
  // keeps none: false with `error` set where any of it cannot be read (a truncated file).
  bool (*decodeAll)(const std::string& file, std::string& error);
  // Runs `algorithm` on `in`; false with `error` set where OpenImageIO refuses (an unknown filter).
  // `counters` receives what the operation reports (pixels_fixed).
  bool (*runAlgorithm)(const Algorithm& algorithm, const PixelsView& in, WindowedPixels& out,
                       std::map<std::string, double>& counters, std::string& error);
  // The names of OpenImageIO's 2D filters (Filter2D::get_filterdesc), in its order.
  std::vector<std::string> (*filterNames)();
};

constexpr int kApiVersion = 3;

// The table, loading the module on the first call; throws prism::Error where it cannot. The
// module is found at $PRISM_OIIO_MODULE, else where the build put it.
const Api& api();

}  // namespace prism::oiio

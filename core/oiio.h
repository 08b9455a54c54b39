#pragma once
// OpenImageIO, loaded on first use. Debian's libOpenImageIO pulls in about 260 shared libraries
// (OpenCV, GDAL, ffmpeg, DCMTK, ...) whose loading and static constructors cost about 0.45 s per
// process; a run that only reads and writes EXR (the renderer writing its passes, a graph of EXR
// files) needs none of them. So everything prism asks of OpenImageIO goes through this table,
// which libprism_oiio.so (core/oiio_module.cpp, the only code that includes OIIO headers) fills
// when it is first dlopen()ed. The table speaks only standard types: no exception, allocation
// policy or OIIO type crosses the boundary.
#include <string>
#include <vector>

namespace prism::oiio {

struct PlanarPixels {
  int width = 0, height = 0;
  std::vector<std::string> channels;
  std::vector<std::vector<float>> planes;  // one per channel; empty for a header-only read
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
};

constexpr int kApiVersion = 2;

// The table, loading the module on the first call; throws prism::Error where it cannot. The
// module is found at $PRISM_OIIO_MODULE, else where the build put it.
const Api& api();

}  // namespace prism::oiio

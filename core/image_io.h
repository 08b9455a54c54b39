#pragma once
// Reading and writing images. EXR goes through OpenEXR directly: its frame buffers take planar
// channels with strides, so a pass file is decoded straight into prism's channel buffers with no
// interleaved copy. Other formats go through OpenImageIO. Every write goes to a temporary file in
// the destination folder and is renamed into place, so a failed run never leaves a half-written
// file nor damages an earlier output; what may be written over is in core/output_path.h.
#include "core/error.h"
#include "core/image.h"

#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace prism {

// The longest channel name OpenEXR 3.1 stores (Imf::Name::MAX_LENGTH, bytes): it silently cuts
// longer ones, so writeExr refuses them rather than merge channels whose names share 255 bytes.
constexpr std::size_t kMaxExrChannelName = 255;

enum class PixelType { Float, Half };

// Single: one part, channels named layer.channel (what every EXR reader reads). PerLayer: one
// part per layer, named after it, its channels unprefixed inside it (Nuke's multi-part layout);
// the beauty's part is "rgba". One layer is one part, which OpenEXR writes as a single-part file:
// its channels keep their layer there.
enum class ExrParts { Single, PerLayer };

struct ExrWriteOptions {
  PixelType pixelType = PixelType::Float;
  // OpenEXR compression name: none, rle, zips, zip, piz, pxr24, b44, b44a, dwaa, dwab.
  std::string compression = "zip";
  ExrParts parts = ExrParts::Single;
};

// What a read does with a deep part: Refuse (an error suggesting flatten) or Flatten (samples
// sorted by Z and composited front to back with "over"; the part needs A and Z).
enum class DeepMode { Refuse, Flatten };

struct ExrReadOptions {
  DeepMode deep = DeepMode::Refuse;
};

// What is wrong with reading a deep file under the options given (refused, or no A or Z to flatten
// with), apart from other read errors so a read node can point at its `deep` parameter.
class DeepExrError : public Error {
 public:
  using Error::Error;
};

// How the parts of a multi-part EXR name prism's channels. A channel whose name has a layer
// ("diffuse.R") keeps it; an unprefixed one ("R") takes its part's name as layer ("diffuse.R"),
// except in a part named like the beauty (kBeautyPartNames: Nuke's "rgba"), whose unprefixed
// channels are the beauty. A single-part file's name is ignored: it is optional there, and
// readers that knew only single parts never used it.
extern const char* const kBeautyPartNames[2];

// Every reader refuses a file that is not a regular file (a device would be read forever).
Image readImage(const std::string& file);  // EXR: every channel; other formats: R G B (A)
// Decodes only the channels `wanted` accepts (all when empty): a graph reading two layers of a
// fifty-channel file decodes two layers.
// Every part of a multi-part file is read (named as above); parts must share one data window.
Image readExr(const std::string& file, const std::function<bool(const std::string&)>& wanted = {},
              const ExrReadOptions& options = {});

// Size and channel names (EXR: each layer in R G B A / X Y Z order) without decoding pixels.
struct ImageHeader {
  int width = 0, height = 0;  // the data window's size
  Box dataWindow, displayWindow;  // other formats: both the image
  std::vector<std::string> channels;
};
// Throws for an EXR what readExr would for its header: names two parts give, data windows that
// differ, a deep part the options do not flatten.
ImageHeader readImageHeader(const std::string& file, const ExrReadOptions& options = {});
// Throws naming the file and the attribute when `file` is an EXR whose header claims more than
// the file holds (core/exr_header.h); does nothing for other files. Every read here checks it
// before OpenEXR opens the file.
void checkExrHeader(const std::string& file);

// Throws naming `file`, before anything is written, for a channel name over kMaxExrChannelName or
// given twice.
void writeExr(const Image& image, const std::string& file, const ExrWriteOptions& options = {});
// Throws what writeExr would for `options` (an unknown compression), so a caller can refuse them
// before the work that produces the image.
void checkExrWriteOptions(const ExrWriteOptions& options, const std::string& file);

// Writes R G B of `image`'s frame (its display window; 0 outside the data window) as an 8-bit
// display image (PNG, JPEG, ...): linear values go through the OpenColorIO display transform of
// core/color.h first. Refused before allocating, with both figures, where displayImageBytes of
// the frame does not fit in memory.
void writeDisplayImage(const Image& image, const std::string& file);
// What writeDisplayImage allocates for a frame: the interleaved float R G B and its 8-bit copy.
uint64_t displayImageBytes(const Box& display);

// Writes `text` to `file` the way every output is written: through a dot-named temporary beside
// it, renamed into place (the farm's batch scripts and job records).
void writeTextAtomically(const std::string& file, const std::string& text);

// Creates the parent folders of `file` if needed; throws naming the folder.
void ensureParentDirectory(const std::string& file);

bool isExrPath(const std::string& file);

// The string attribute `name` of an EXR's first header, without decoding pixels; nullopt where the
// file is missing, is not a readable EXR or has no such attribute (a check that may come out
// "no" rather than an error: --skip-existing asks it of outputs that may be half there).
std::optional<std::string> readExrStringAttribute(const std::string& file, const std::string& name);

// Why `file` is not an EXR whose every chunk is there, empty when it is: each entry of every
// part's chunk table must lead to a chunk header of its own coordinates, and the chunk's data must
// end within the file. A header reads fine from a frame cut off part way (a copy that ran out of
// disk, a kill during a copy), so whoever asks "is this frame done?" (--skip-existing, prism farm
// status and resubmit) asks this, not only the header. Reads the chunk table and one small header
// per chunk, no pixels (files OpenEXRCore will not open are decoded through instead).
std::string exrIncompleteReason(const std::string& file);
bool exrReadsToItsEnd(const std::string& file);

}  // namespace prism

#pragma once
// What the EXR sources of core/ share (exr_read.cpp, exr_write.cpp, exr_deep.cpp, image_io.cpp):
// not an API, included by nothing outside them.
#include "core/image.h"
#include "core/image_io.h"

#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfMultiPartInputFile.h>
#include <OpenEXR/openexr.h>

#include <memory>
#include <string>
#include <vector>

namespace prism::exrio {

// OpenEXR's C++ library on as many threads as TBB has.
void initThreads();

// An OpenEXRCore context, finished when it goes out of scope (whatever threw meanwhile).
struct CoreContext {
  exr_context_t ctx = nullptr;
  CoreContext() = default;
  CoreContext(const CoreContext&) = delete;
  CoreContext& operator=(const CoreContext&) = delete;
  ~CoreContext() {
    if (ctx) exr_finish(&ctx);
  }
};

Box toBox(const Imath::Box2i& b);
// A header's window as a Box, refused by name when empty or so far out that sizes and unions of
// windows would overflow an int (a damaged or hostile header; OpenEXR accepts any box).
Box toBox(const Imath::Box2i& b, const std::string& file, const char* what);
Imath::Box2i toImath(const Box& b);

// The display window is the frame every preview, conform and reformat allocates: refused beyond
// kMaxResolution a side.
void checkDisplayWindow(const Box& display, const std::string& file);
bool isBeautyPartName(const std::string& name);
// "part 'diffuse'" (a multi-part file's parts all have names; a single part may have none).
std::string partLabel(const Imf::Header& h, int part);

// One channel of the file as prism names it.
struct PartChannel {
  int part = 0;
  std::string stored;  // its name inside its part
  std::string name;    // prism's: layer.channel
};

// What the headers of every part say prism reads from the file, in canonical channel order.
struct ExrLayout {
  Imath::Box2i dataWindow;
  std::vector<PartChannel> channels;
  std::vector<bool> deep;  // per part
};
// Throws naming the file for names two parts give, parts of different data windows and deep parts
// `options` does not flatten.
ExrLayout exrLayout(const std::string& file, const Imf::MultiPartInputFile& in, const ExrReadOptions& options);

// Flattens rows [y0, y1) of the deep part `part` into `planes` (one per name of `names`, the data
// window's width by y1 - y0 rows): core/exr_deep.cpp says how.
void flattenDeepRows(const std::string& file, Imf::MultiPartInputFile& in, int part, const std::vector<std::string>& names,
                     const std::vector<std::shared_ptr<std::vector<float>>>& planes, int y0, int y1);

// A write to a temporary sibling of `file` (core/output_path.h), renamed over `file`, or over the
// regular file `file` links to, by commit(). Destroyed uncommitted (an exception, a writer given
// up), it removes the temporary, so nothing is left and an earlier file is untouched. The output is
// checked, and its folders made, when it is constructed: before any work on the file.
class AtomicOutput {
 public:
  explicit AtomicOutput(const std::string& file);
  ~AtomicOutput();
  AtomicOutput(const AtomicOutput&) = delete;
  AtomicOutput& operator=(const AtomicOutput&) = delete;
  const std::string& temporary() const { return tmp_; }
  // The folder the temporary is in (where scratch files beside the output go).
  std::string folder() const;
  // Checks the output again (the write may have taken a while) and renames the temporary over it.
  void commit();
  // Removes the temporary now.
  void discard();

 private:
  std::string file_, target_, tmp_;
  bool done_ = false;
};

// Writes through `writer` (given the temporary's name) to `file` atomically.
template <class Writer>
void writeAtomically(const std::string& file, Writer&& writer) {
  AtomicOutput out(file);
  writer(out.temporary());
  out.commit();
}

}  // namespace prism::exrio

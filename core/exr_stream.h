#pragma once
// EXR read and written in bands of rows, so that a frame costs a band's memory (issue 33): a reader
// opened once that decodes only the chunks a band touches, and a writer that encodes each chunk as
// soon as its rows are all there. readExr and writeExr are these two with one band, the whole frame,
// so a band read or written here is bit for bit what they give for the same rows.
#include "core/image.h"
#include "core/image_io.h"

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace prism {

// The frame an ExrRowWriter writes: everything of an Image but its pixels.
struct ExrFrame {
  Box data, display;
  std::vector<std::string> channels;  // full names, "diffuse.R"; written as writeExr would write an Image with these channels
  std::optional<Camera> camera;
  std::map<std::string, std::string> attributes;
};

// An EXR opened once (headers read and checked once, as readExr checks them) whose rows are decoded on demand.
class ExrRowReader {
 public:
  ExrRowReader(const std::string& file, const ExrReadOptions& options = {});
  ~ExrRowReader();
  ExrRowReader(const ExrRowReader&) = delete;
  ExrRowReader& operator=(const ExrRowReader&) = delete;
  const Box& dataWindow() const;
  const Box& displayWindow() const;
  const std::vector<std::string>& channels() const;  // the names readExr gives
  // Rows [y0, y1) of the data window (dataWindow().y0 <= y0 < y1 <= dataWindow().y1, else throws naming the file),
  // the channels `wanted` accepts (all when empty). The result's data window is {dw.x0, y0, dw.x1, y1}, its display
  // window the file's, camera and prism:/cryptomatte/ attributes as readExr gives them. Its pixels are bit-equal to
  // the same rows of readExr(file, wanted, options), for every kind of file readExr reads (scanline and tiled, every
  // compression, half/float/uint, multi-part, deep parts flattened). It decodes only the chunks (or tiles) the rows
  // touch; a chunk only partly inside [y0, y1) is decoded into scratch and its rows copied. Memory: O(rows asked),
  // never the frame. One call at a time per reader; a call may run chunks in parallel on TBB.
  Image rows(int y0, int y1, const std::function<bool(const std::string&)>& wanted = {});

 private:
  struct State;
  std::unique_ptr<State> s_;
};

// Writes an EXR band by band, to a temporary sibling renamed into place by finish() (the same atomic write and
// output checks as writeExr: core/output_path.h). A writer destroyed without finish() (an exception upstream)
// removes its temporary: nothing is left, no earlier file is damaged.
//
// A file of several parts (ExrParts::PerLayer) stores each part's chunks after the previous part's, as writeExr
// does. The chunks of a later part that are ready before the earlier parts are complete wait in an unnamed file
// beside the output (compressed for ZIP and ZIPS, raw for the other compressions), never in memory, and are
// moved into the output once their turn comes; unnamed, it vanishes with the writer, whatever ends the process.
class ExrRowWriter {
 public:
  // Throws what writeExr would, before any file is created: no channels, a channel name over
  // kMaxExrChannelName or given twice, an unknown compression, a layer whose part would be the beauty's, an
  // output that may not be written.
  ExrRowWriter(const std::string& file, const ExrFrame& frame, const ExrWriteOptions& options = {});
  ~ExrRowWriter();
  ExrRowWriter(const ExrRowWriter&) = delete;
  ExrRowWriter& operator=(const ExrRowWriter&) = delete;
  // The next rows, in increasing order from frame.data.y0: `rows` holds the frame's channels over
  // {data.x0, y, data.x1, y + n}. Any n >= 1: rows that do not complete a chunk are kept until the next append.
  // Complete chunks are packed and compressed in parallel on TBB (as writeExr does) and written in order.
  // Throws naming the file for rows out of order or of another width, or a channel missing; a writer that
  // threw (here or writing) is spent: its temporary is gone and every later call throws.
  void append(const Image& rows);
  // Throws naming the file unless every row was appended (the temporary is removed then); then closes and
  // renames into place.
  void finish();
  // The row the next append starts at (frame.data.y1 once every row is in).
  int nextRow() const;

  // Defined in exr_write.cpp, whose helpers take it; opaque everywhere else.
  struct State;

 private:
  std::unique_ptr<State> s_;
};

}  // namespace prism

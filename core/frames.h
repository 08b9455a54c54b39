#pragma once
// Frame numbers in paths and on the command line. A shot is a few hundred frames written as
// `beauty.####.exr`; Nuke, oiiotool and Blender spell the number three ways, and prism reads all:
//
//   ####   one digit per #, zero-padded (Nuke): frame 7 -> 0007, frame 12345 -> 12345
//   @@@    one digit per @ (oiiotool's), the same rule
//   %04d   printf's: zero-padded to 4; %d unpadded
//
// A negative frame keeps its sign in front of the padded magnitude (-007). oiiotool alone reads a
// single # as four digits; prism follows Nuke (one # is one digit), so write #### for four.
#include <optional>
#include <string>
#include <vector>

namespace prism {

// Frames are at most this large in magnitude: enough for any shot, and a padded name fits a path.
constexpr int kMaxFrame = 9999999;

// Whether `path` holds a frame pattern (a run of # or @, or %d / %0Nd).
bool hasFramePattern(const std::string& path);

// `path` with every frame pattern replaced by `frame`.
std::string framePath(const std::string& path, int frame);

// "A-B", "A-BxS" (every S-th frame from A to B), "N", or a comma-separated list of those
// ("1-10,20,30-40x5"), in the order given, each frame once. Throws prism::Error starting with
// `where` for anything else: a reversed range, a step below 1, a frame beyond kMaxFrame.
std::vector<int> parseFrameRange(const std::string& text, const std::string& where);

// "1001-1100", or "1,3,5" where the frames are not one step apart: the shortest spelling that
// parseFrameRange reads back as `frames`.
std::string formatFrameRange(const std::vector<int>& frames);

}  // namespace prism

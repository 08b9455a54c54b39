#pragma once
// The one check prism makes of an EXR before OpenEXR sees it. OpenEXR allocates what an
// attribute's size field claims before reading the value: a 1.5 KB file claiming a 2 GiB string
// took 6-41 s and 1-2 GB to fail inside its header reader. Without dependencies, so that the
// OpenImageIO module (textures, headers of other files) makes the same check as core/image_io.
#include <string>

namespace prism {

// Walks the headers of `file` (every part's), reading attribute names, types and sizes, and the
// values only of the attributes OpenEXR reads by their own layout. Returns what is wrong when an
// attribute's size is negative, runs past the end of the file or disagrees with that layout
// (naming the attribute), when a name does not end, or when the data windows hold more pixels than
// the file's size allows at its compression's largest expansion; empty when the file is fine or
// is not an EXR at all (by its magic number, whatever its name).
std::string exrHeaderProblem(const std::string& file);

}  // namespace prism

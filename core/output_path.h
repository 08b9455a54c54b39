#pragma once
// Where prism may write, checked before any work so a bad output is refused in a second rather
// than after a render, and checked again at the moment of writing (core/image_io's
// writeAtomically).
//
// An output path may name a regular file (replaced), nothing yet (created, with its folders), or a
// symbolic link to a regular file (the file it points to is replaced and the link kept, as cp and
// most tools do). Anything else is refused: a folder, a device, a FIFO, a socket, a link to one of
// those or a dangling link, since renaming over them would destroy something that is not an image.
//
// Files are written to a temporary sibling ".NAME.prism-tmp-HOST-PID.EXT" and renamed into place.
// A process killed mid-write leaves that file behind; the next write to the same output on the
// same machine removes the temporaries of its processes that are no longer alive, never those of
// a live one, and never another machine's (whose processes it cannot see: a shared farm folder).
#include <string>

namespace prism {

// Empty where `file` can be written; otherwise why not, without the file name ("is a directory").
std::string outputPathProblem(const std::string& file);
// Throws prism::Error "<file>: <problem>" where outputPathProblem finds one.
void checkOutputPath(const std::string& file);

// True where `a` and `b` are the same file: the same inode where both exist, otherwise the same
// path once links and "." / ".." are resolved.
bool sameFile(const std::string& a, const std::string& b);

// The file a write to `file` replaces: `file` itself, or the regular file a link points to.
// Throws prism::Error naming `file` where it may not be written.
std::string outputTarget(const std::string& file);

// The temporary name a write to `target` (from outputTarget) uses in this process.
std::string temporaryPathFor(const std::string& target);
// Removes the temporaries of `target` left by processes that are no longer running.
void removeStaleTemporaries(const std::string& target);

}  // namespace prism

#pragma once
// Checks on the files a scene or graph names before anything reads them.
#include <string>

namespace prism {

// Empty when `file` is a regular file (or a link to one), else why it cannot be read as an input:
// "no such file", or "not a regular file (a directory)". Reading a device such as /dev/zero or a
// FIFO as an OBJ, a texture or a JSON file would never end, so inputs must be regular files.
std::string inputFileProblem(const std::string& file);

// Throws "<file>: <problem>" unless inputFileProblem(file) is empty.
void requireInputFile(const std::string& file);

}  // namespace prism

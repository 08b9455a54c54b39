#pragma once
// One input through one of prism's parsers, as a fuzzing harness and the regression replay test
// (tests/test_regressions.cpp) both run it, so a file that once crashed a harness is replayed
// through exactly the code that crashed. Each returns normally for any input prism handles,
// prism::Error included; anything else (a sanitizer report, another exception, a crash) is a bug.
// Files go only into one temporary folder per process, removed at exit; nothing renders.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace prism::fuzz {

using Target = bool (*)(const uint8_t* data, size_t size);

bool sceneInput(const uint8_t* data, size_t size);  // the bytes as a scene file (parseScene)
bool graphInput(const uint8_t* data, size_t size);  // the bytes as a graph file (parseGraph, not run)
bool exrInput(const uint8_t* data, size_t size);    // the bytes as an EXR (readImageHeader, readExr, its Cryptomatte)
bool objInput(const uint8_t* data, size_t size);    // the bytes as the OBJ of a scene's mesh

// The harnesses by name (scene, graph, exr, obj), the names of tests/fuzz/corpus/ and
// tests/data/regressions/; null for an unknown name.
Target target(const std::string& name);
std::vector<std::string> targetNames();

}  // namespace prism::fuzz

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
// The bytes as a graph file whose DOT (prism graph --dot, the viewer's drawing) must then be
// nothing but the statements prism writes, every name inside its string: no attribute of the
// input's making (a URL), no node or edge more. Aborts where it is not.
bool dotInput(const uint8_t* data, size_t size);
// The bytes as a message of the viewer's live socket, answered by a real Server's handlers over a
// small graph (an edit, a picture, a probe of what the query says).
bool requestInput(const uint8_t* data, size_t size);
// The bytes as the fields of a farm job (out_dir, partition, the graph's path, then --set values,
// separated by NUL bytes): where checkJobFields accepts them, the batch script must pass bash -n
// and, run by bash, run no command but the script's own. Aborts where it does.
bool farmInput(const uint8_t* data, size_t size);

// The harnesses by name (scene, graph, exr, obj, dot, request, farm), the names of tests/fuzz/corpus/ and
// tests/data/regressions/; null for an unknown name.
Target target(const std::string& name);
std::vector<std::string> targetNames();

}  // namespace prism::fuzz

#pragma once
// Ops written in Python (`@prism.op`): a function of numpy arrays registered as an op spec, so
// that a graph names it like any built-in op and the loader validates its parameters, the engine
// hashes and caches its results, and prism view's session evaluates it. The function runs with
// the GIL held; everything around it runs without.
#include "core/graph/op.h"

#include <pybind11/pybind11.h>

#include <string>
#include <vector>

namespace prism::python {

struct PythonOpDeclaration {
  std::string name, summary;
  std::vector<std::string> inputs;   // each a reference (arity one)
  pybind11::dict params;             // name -> default; the default's type is the parameter's
  std::vector<std::string> channels; // the output's channels; empty: the first input's
  pybind11::function function;
};

// The spec of the op `d` declares; throws prism::Error for a default of no parameter type.
graph::OpSpec pythonOpSpec(const PythonOpDeclaration& d);

}  // namespace prism::python

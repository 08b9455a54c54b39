#include "python/python_op.h"

#include "core/error.h"

#include <pybind11/numpy.h>
#include <pybind11_json/pybind11_json.hpp>

#include <cstring>
#include <memory>

namespace py = pybind11;

namespace prism::python {

namespace {

graph::ParamSpec paramOf(const std::string& name, const py::handle& fallback) {
  // bool before int: Python's True is an int too.
  if (py::isinstance<py::bool_>(fallback)) return {name, graph::ParamType::Boolean, fallback.cast<bool>(), ""};
  if (py::isinstance<py::int_>(fallback)) return {name, graph::ParamType::Integer, fallback.cast<long long>(), ""};
  if (py::isinstance<py::float_>(fallback)) return {name, graph::ParamType::Number, fallback.cast<double>(), ""};
  if (py::isinstance<py::str>(fallback)) return {name, graph::ParamType::String, fallback.cast<std::string>(), ""};
  if (fallback.is_none())
    throw Error("prism.op: parameter '" + name + "': give a default (its type is the parameter's type)");
  return {name, graph::ParamType::Json, nlohmann::json(fallback), ""};
}

// The function holds Python objects, whose reference counts only change under the GIL, while ops
// are made and destroyed by the engine and the session with or without it. So an op keeps the
// function in a shared object that takes the GIL to let it go.
struct Function {
  explicit Function(py::function f) : f(std::move(f)) {}
  ~Function() {
    if (!Py_IsInitialized()) {
      f.release();  // the interpreter is gone: nothing left to decrement
      return;
    }
    py::gil_scoped_acquire gil;
    f = py::function();
  }
  py::function f;
};

class PythonOp : public graph::Op {
 public:
  PythonOp(std::shared_ptr<Function> f, std::vector<std::string> params, std::vector<std::string> channels)
      : function_(std::move(f)), paramNames_(std::move(params)), channels_(std::move(channels)) {}

  void configure(graph::NodeContext& ctx) override {
    params_ = nlohmann::json::object();
    for (const auto& p : paramNames_) params_[p] = ctx.json(p);
  }

  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& inputs) override {
    if (inputs.empty()) ctx.fail("", "a Python op takes its frame from its first input, and has none");
    graph::Layout out = inputs[0];
    if (!channels_.empty()) out.channels = channels_;
    // The arrays' channel order: each input's layout, and the output's.
    inputOrders_.clear();
    for (const auto& in : inputs) inputOrders_.push_back(in.channels);
    outChannels_ = out.channels;
    return out;
  }

  Image compute(graph::ComputeContext& ctx, const std::vector<Image>& inputs, const graph::ChannelSet&) override {
    const Image& first = inputs.at(0);
    const size_t h = size_t(first.height()), w = size_t(first.width());
    py::gil_scoped_acquire gil;
    py::list args;
    for (size_t i = 0; i < inputs.size(); ++i) {
      // Each input on the first one's grid (outside its data window an image is 0), (H, W, C).
      const Image grid = conformTo(inputs[i], first.dataWindow());
      const std::vector<std::string>& order = inputOrders_.at(i);
      const size_t c = order.size();
      py::array_t<float> a({h, w, c});
      float* dst = a.mutable_data();
      for (size_t k = 0; k < c; ++k) {
        const float* src = grid.channel(order[k]).data->data();
        for (size_t p = 0; p < h * w; ++p) dst[p * c + k] = src[p];
      }
      args.append(a);
    }
    py::dict kwargs;
    for (auto it = params_.begin(); it != params_.end(); ++it) kwargs[py::str(it.key())] = py::object(it.value());
    py::object result;
    try {
      result = function_->f(*args, **kwargs);
    } catch (py::error_already_set& e) {
      ctx.fail(std::string("the Python function raised ") + e.what());
    }
    const std::vector<std::string>& names = outChannels_;
    py::array_t<float, py::array::c_style | py::array::forcecast> out;
    try {
      out = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(result);
    } catch (py::error_already_set&) {
    }
    if (!out || out.ndim() != 3 || size_t(out.shape(0)) != h || size_t(out.shape(1)) != w ||
        size_t(out.shape(2)) != names.size())
      ctx.fail("the Python function must return an array of shape (" + std::to_string(h) + ", " + std::to_string(w) +
               ", " + std::to_string(names.size()) + "), one plane per channel of " + std::to_string(names.size()) +
               ", got " + std::string(py::str(py::hasattr(result, "shape") ? result.attr("shape")
                                                                          : py::type::of(result).attr("__name__"))));
    Image image(first.dataWindow(), first.displayWindow());
    image.camera = first.camera;
    image.attributes = first.attributes;
    const float* src = out.data();
    for (size_t k = 0; k < names.size(); ++k) {
      std::vector<float> plane(h * w);
      for (size_t i = 0; i < h * w; ++i) plane[i] = src[i * names.size() + k];
      image.addChannel(names[k], std::move(plane));
    }
    return image;
  }

 private:
  std::shared_ptr<Function> function_;
  std::vector<std::string> paramNames_, channels_;
  nlohmann::json params_;
  std::vector<std::vector<std::string>> inputOrders_;
  std::vector<std::string> outChannels_;
};

}  // namespace

graph::OpSpec pythonOpSpec(const PythonOpDeclaration& d) {
  graph::OpSpec spec;
  spec.name = d.name;
  spec.summary = d.summary.empty() ? "an op written in Python (registered in this process only)" : d.summary;
  for (const auto& in : d.inputs) spec.inputs.push_back({in, graph::InputArity::One, "an image"});
  std::vector<std::string> names;
  for (const auto& [k, v] : d.params) {
    names.push_back(k.cast<std::string>());
    spec.params.push_back(paramOf(names.back(), v));
  }
  auto function = std::make_shared<Function>(d.function);
  const std::vector<std::string> channels = d.channels;
  spec.make = [function, names, channels] { return std::make_unique<PythonOp>(function, names, channels); };
  return spec;
}

}  // namespace prism::python

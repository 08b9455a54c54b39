// `import prism`: images as numpy arrays, graphs loaded, edited and evaluated in one process with
// the viewer's cache by node hash, the renderer, and ops written in Python (docs/python.md). The
// module is a thin face over the same code the command line runs: read and write are
// core/image_io's, a Graph is prism view's Session, errors are prism::Error with the CLI's text.
#include "core/camera.h"
#include "core/error.h"
#include "core/graph/engine.h"
#include "core/graph/graph.h"
#include "core/image.h"
#include "core/image_io.h"
#include "core/json_reader.h"
#include "core/memory.h"
#include "nodes/nodes.h"
#include "python/python_op.h"
#include "renderer/render.h"
#include "renderer/scene.h"
#include "viewer/session.h"

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11_json/pybind11_json.hpp>

#include <tbb/task_arena.h>

#include <filesystem>
#include <memory>
#include <optional>

namespace py = pybind11;
namespace fs = std::filesystem;
using namespace prism;

namespace {

// ---- threads ----------------------------------------------------------------------------------

int gThreads = 0;  // 0: all cores

// Runs `f` with the GIL released, on at most prism.set_threads() threads.
template <class F>
auto compute(F&& f) -> decltype(f()) {
  py::gil_scoped_release nogil;
  if (gThreads <= 0) return f();
  tbb::task_arena arena(gThreads);
  return arena.execute(std::forward<F>(f));
}

// ---- ops --------------------------------------------------------------------------------------

// The built-in ops and every op registered from Python so far. A Graph takes a copy when it is
// made (its nodes point into the specs it was validated with), so an op registered later is for
// graphs made later.
graph::OpRegistry& registry() {
  static graph::OpRegistry ops = nodes::builtinOps();
  return ops;
}

// ---- images -----------------------------------------------------------------------------------

// pybind11 holds images by shared_ptr<Image>: it takes no holder of a const type. Nothing in the
// module changes an image once made, so the results the session caches as const are shared as is.
using ImagePtr = std::shared_ptr<Image>;
ImagePtr held(std::shared_ptr<const Image> image) { return std::const_pointer_cast<Image>(std::move(image)); }

std::string layerName(const std::string& layer) { return layer.empty() ? "beauty" : layer; }

// A channel's pixels as a read-only (H, W) array over its own buffer: the array holds a reference
// to the buffer, so it stays valid after the Image is gone.
py::array channelView(const Image& image, const Channel& c) {
  auto* keep = new ChannelData(c.data);
  py::capsule owner(keep, [](void* p) { delete static_cast<ChannelData*>(p); });
  py::array a(py::dtype::of<float>(), {size_t(image.height()), size_t(image.width())},
              {sizeof(float) * size_t(image.width()), sizeof(float)}, c.data->data(), owner);
  py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return a;
}

// A layer as (H, W, C), its channels in the file's order (Image::layer, buffers shared). One
// channel: a read-only view of its buffer; more: a copy, since prism keeps each channel in a
// buffer of its own.
py::array layerArray(const Image& image, const std::string& layer) {
  const std::string want = layer == "beauty" ? "" : layer;
  if (!image.hasLayer(want)) {
    std::string names;
    for (const auto& l : image.layerNames()) names += (names.empty() ? "" : ", ") + layerName(l);
    throw Error("image: no layer '" + clipInput(layer) + "' (layers: " + names + ")");
  }
  const Image l = image.layer(want);
  const size_t h = size_t(l.height()), w = size_t(l.width()), n = l.channels().size();
  if (n == 1) return channelView(l, l.channels()[0]).attr("reshape")(h, w, 1);
  py::array_t<float> out({h, w, n});
  float* dst = out.mutable_data();
  for (size_t k = 0; k < n; ++k) {
    const float* src = l.channels()[k].data->data();
    for (size_t i = 0; i < h * w; ++i) dst[i * n + k] = src[i];
  }
  return std::move(out);
}

py::tuple boxTuple(const Box& b) { return py::make_tuple(b.x0, b.y0, b.x1, b.y1); }

nlohmann::json cameraJson(const Camera& camera) {
  const CameraFrame f = camera.frame();
  auto v = [](const glm::vec3& a) { return nlohmann::json{a.x, a.y, a.z}; };
  return {{"position", v(f.position)}, {"right", v(f.right)}, {"up", v(f.up)}, {"forward", v(f.forward)},
          {"half_width", f.halfWidth}, {"half_height", f.halfHeight}, {"width", f.width}, {"height", f.height}};
}

// The header as data: the string attributes (JSON ones, prism:lights or a Cryptomatte manifest,
// parsed), the camera, and the windows.
py::dict headerDict(const Image& image) {
  py::dict attributes;
  for (const auto& [k, v] : image.attributes) {
    nlohmann::json parsed;
    const bool isJson = nlohmann::json::accept(v) && (parsed = nlohmann::json::parse(v), parsed.is_structured());
    attributes[py::str(k)] = isJson ? py::object(parsed) : py::object(py::str(v));
  }
  py::dict h;
  h["attributes"] = attributes;
  h["camera"] = image.camera ? py::object(cameraJson(*image.camera)) : py::none();
  h["data_window"] = boxTuple(image.dataWindow());
  h["display_window"] = boxTuple(image.displayWindow());
  return h;
}

// The channel names a layer key's array of C planes stands for.
std::vector<std::string> namesFor(const std::string& key, size_t planes, const std::string& path) {
  const bool beauty = key.empty() || key == "beauty";
  if (planes == 3 || planes == 4) {
    std::vector<std::string> out;
    for (const char* c : {"R", "G", "B", "A"})
      if (out.size() < planes) out.push_back(beauty ? std::string(c) : key + "." + c);
    return out;
  }
  if (planes == 1 && key.find('.') != std::string::npos) return {key};
  throw Error(path + ": '" + clipInput(key) + "': expected an (H, W, 3) or (H, W, 4) array for a layer, or (H, W) for a "
              "channel named layer.channel, got " + std::to_string(planes) + " planes");
}

// A dict of arrays as an image: "diffuse": (H, W, 3) is diffuse.R G B, "beauty" or "" R G B (A),
// "depth.Z": (H, W) one channel.
Image imageFromArrays(const py::dict& arrays, const std::string& path) {
  std::optional<Image> image;
  for (const auto& [k, v] : arrays) {
    const std::string key = py::str(k);
    auto a = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(v);
    if (!a) throw Error(path + ": '" + clipInput(key) + "': expected an array of numbers");
    if (a.ndim() != 2 && a.ndim() != 3)
      throw Error(path + ": '" + clipInput(key) + "': expected an (H, W) or (H, W, C) array, got " + std::to_string(a.ndim()) +
                  " dimensions");
    const size_t h = size_t(a.shape(0)), w = size_t(a.shape(1)), c = a.ndim() == 3 ? size_t(a.shape(2)) : 1;
    if (!image) image.emplace(int(w), int(h));
    if (size_t(image->width()) != w || size_t(image->height()) != h)
      throw Error(path + ": '" + clipInput(key) + "': " + std::to_string(w) + "x" + std::to_string(h) + ", but the first array is " +
                  std::to_string(image->width()) + "x" + std::to_string(image->height()));
    const auto names = namesFor(key, c, path);
    const float* src = a.data();
    for (size_t k2 = 0; k2 < c; ++k2) {
      std::vector<float> plane(h * w);
      for (size_t i = 0; i < h * w; ++i) plane[i] = src[i * c + k2];
      image->addChannel(names[k2], std::move(plane));
    }
  }
  if (!image) throw Error(path + ": nothing to write (an empty dict)");
  return std::move(*image);
}

void write(const std::string& path, const py::object& what, const std::string& compression, const std::string& pixelType,
           const std::string& parts) {
  ImagePtr image;
  if (py::isinstance<py::dict>(what)) image = std::make_shared<Image>(imageFromArrays(what.cast<py::dict>(), path));
  else image = what.cast<ImagePtr>();
  ExrWriteOptions o;
  o.compression = compression;
  if (pixelType != "float" && pixelType != "half") throw Error(path + ": pixel_type: expected float or half, got '" + pixelType + "'");
  o.pixelType = pixelType == "half" ? PixelType::Half : PixelType::Float;
  if (parts != "single" && parts != "layers") throw Error(path + ": parts: expected single or layers, got '" + parts + "'");
  o.parts = parts == "layers" ? ExrParts::PerLayer : ExrParts::Single;
  compute([&] {
    if (isExrPath(path)) {
      checkExrWriteOptions(o, path);
      writeExr(*image, path, o);
    } else {
      writeDisplayImage(*image, path);  // 8 bits through the preview's display transform
    }
  });
}

// ---- graphs -----------------------------------------------------------------------------------

class Graph {
 public:
  // A Graph is evaluated again and again, as prism view's Session is, and each evaluation takes the
  // same planes again: as prism view does, freed planes stay in the heap for the next one rather
  // than being handed back and faulted in again (core/memory.h; a 1080p relight's edit spent 70 ms
  // of its 1.2 s so). Process-wide, and it only ever raises glibc's thresholds.
  Graph(std::unique_ptr<graph::OpRegistry> ops, const std::function<std::unique_ptr<view::Session>(const graph::OpRegistry&)>& make)
      : ops_(std::move(ops)), session_(make(*ops_)) {
    reuseFreedMemory(uint64_t(1) << 30);
  }

  void set(const std::string& target, const nlohmann::json& value) {
    const auto dot = target.find('.');
    if (dot == std::string::npos || dot == 0 || dot + 1 == target.size())
      throw Error(session_->file() + ": set: expected 'node.param', got '" + clipInput(target) + "'");
    session_->setParam(target.substr(0, dot), target.substr(dot + 1), value);
  }
  ImagePtr evaluate(const std::string& node, const std::vector<std::string>& channels, bool preview,
                    const std::optional<std::pair<int, int>>& size) {
    std::optional<view::Frame> proxy;
    if (size) proxy = view::Frame{size->first, size->second};
    return held(compute([&] { return session_->image(node, channels, proxy, preview); }));
  }
  // Runs the whole graph as `prism run` does: every write node writes its file.
  std::vector<std::string> run(int bandRows) {
    if (bandRows < 1) throw Error("Graph.run: band_rows: expected a band of at least 1 row, got " + std::to_string(bandRows));
    graph::LoadOptions lo;
    lo.outDir = outDir_;
    graph::Graph g = graph::parseGraph(session_->document(), session_->file(), *ops_, lo);
    compute([&] {
      graph::RunOptions ro;
      ro.threads = gThreads;
      ro.bandRows = bandRows;
      graph::run(g, ro);
    });
    std::vector<std::string> files;  // the sinks' and any other op's (relight's fit), as prism run lists them
    for (const auto& n : g.nodes)
      for (const auto& f : n.op->outputFiles()) files.push_back(f);
    return files;
  }
  view::Session& session() { return *session_; }
  std::string outDir_ = "out";

 private:
  std::unique_ptr<graph::OpRegistry> ops_;  // before session_, which points into it
  std::unique_ptr<view::Session> session_;
};

std::unique_ptr<Graph> loadGraph(const std::string& path, const std::vector<std::string>& sets, const std::string& outDir) {
  auto g = std::make_unique<Graph>(std::make_unique<graph::OpRegistry>(registry()), [&](const graph::OpRegistry& ops) {
    return std::make_unique<view::Session>(path, ops, sets, outDir);
  });
  g->outDir_ = outDir;
  return g;
}

std::unique_ptr<Graph> graphFromDict(const nlohmann::json& doc, const std::string& baseDir, const std::string& outDir) {
  // Relative paths in it are taken from base_dir, as from the folder of a graph file.
  const std::string file = (fs::absolute(baseDir) / "<dict>.json").string();
  auto g = std::make_unique<Graph>(std::make_unique<graph::OpRegistry>(registry()), [&](const graph::OpRegistry& ops) {
    return std::make_unique<view::Session>(doc, file, ops, std::vector<std::string>{}, outDir);
  });
  g->outDir_ = outDir;
  return g;
}

// ---- render -----------------------------------------------------------------------------------

ImagePtr renderScene(const py::object& scene, const std::vector<std::string>& passes, int spp,
                     const std::optional<std::pair<int, int>>& size, std::optional<int> frame, uint32_t seed) {
  RenderOptions o;
  o.spp = spp;
  o.passes = passes;
  o.seed = seed;
  o.threads = gThreads;
  if (size) {
    o.width = size->first;
    o.height = size->second;
  }
  std::optional<Scene> s;
  if (py::isinstance<py::str>(scene) || py::isinstance(scene, py::module_::import("pathlib").attr("PurePath"))) {
    const std::string file = py::str(scene);
    o.sceneFile = file;
    s.emplace(compute([&] { return loadScene(file, frame); }));
  } else {
    const nlohmann::json j = scene;
    o.sceneFile = "<dict>";
    s.emplace(compute([&] { return parseScene(j, "<dict>", frame); }));
  }
  return compute([&] { return std::make_shared<Image>(render(*s, o).image); });
}

std::string pathText(const py::object& p) { return py::str(py::module_::import("os").attr("fspath")(p)); }

}  // namespace

PYBIND11_MODULE(prism, m) {
  m.doc() = "prism: a compositor for render passes with its own ray tracer (docs/python.md)";
  py::register_exception<Error>(m, "Error");

  py::class_<Image, ImagePtr>(m, "Image", "An image: named float channels in layers, a header, a data and a display window.")
      .def_property_readonly("width", &Image::width, "the data window's width")
      .def_property_readonly("height", &Image::height, "the data window's height")
      .def_property_readonly("channels", &Image::channelNames, "every channel's full name ('diffuse.R'), in order")
      .def_property_readonly(
          "layers",
          [](const Image& i) {
            std::vector<std::string> out;
            for (const auto& l : i.layerNames()) out.push_back(layerName(l));
            return out;
          },
          "the layers, in channel order; the unprefixed R G B A are 'beauty'")
      .def_property_readonly("header", &headerDict,
                             "the header as data: attributes (JSON ones parsed), camera, data_window, display_window")
      .def_property_readonly("data_window", [](const Image& i) { return boxTuple(i.dataWindow()); }, "(x0, y0, x1, y1)")
      .def_property_readonly("display_window", [](const Image& i) { return boxTuple(i.displayWindow()); }, "(x0, y0, x1, y1)")
      .def("__getitem__", &layerArray, py::arg("layer"),
           "a layer as an (H, W, C) float32 array: a read-only view of the image's memory for a layer of one channel, a "
           "copy for more")
      .def("channel", [](const Image& i, const std::string& name) { return channelView(i, i.channel(name)); },
           py::arg("name"), "one channel as a read-only (H, W) float32 view of the image's memory")
      .def("__contains__", [](const Image& i, const std::string& layer) {
             return i.hasLayer(layer == "beauty" ? "" : layer) || i.find(layer) != nullptr;
           })
      .def("__repr__", [](const Image& i) {
        return "<prism.Image " + std::to_string(i.width()) + "x" + std::to_string(i.height()) + ", " +
               std::to_string(i.channels().size()) + " channels in " + std::to_string(i.layerNames().size()) + " layers>";
      });

  m.def("read", [](const py::object& path) {
          const std::string file = pathText(path);
          return compute([&] { return std::make_shared<Image>(readImage(file)); });
        },
        py::arg("path"), "Reads an image (EXR: every channel and the header; other formats: R G B (A)).");
  m.def("write", [](const py::object& path, const py::object& image, const std::string& compression,
                    const std::string& pixelType, const std::string& parts) {
          write(pathText(path), image, compression, pixelType, parts);
        },
        py::arg("path"), py::arg("image"), py::arg("compression") = "zip", py::arg("pixel_type") = "float",
        py::arg("parts") = "single",
        "Writes an Image, or a dict of arrays ({'diffuse': (H, W, 3), 'depth.Z': (H, W)}), through the CLI's writer: to a "
        "temporary file renamed into place. EXR keeps every channel and an Image's header; PNG and JPEG get the "
        "preview's display transform.");

  py::class_<Graph>(m, "Graph", "A graph loaded once and evaluated many times: results are cached by node hash.")
      .def_static("load", [](const py::object& path, const std::vector<std::string>& sets, const py::object& outDir) {
                    return loadGraph(pathText(path), sets, pathText(outDir));
                  },
                  py::arg("path"), py::arg("sets") = std::vector<std::string>{}, py::arg("out_dir") = "out",
                  "Loads and validates a graph file; sets are 'node.param=value' as for prism run --set.")
      .def_static("from_dict", [](const nlohmann::json& doc, const py::object& baseDir, const py::object& outDir) {
                    return graphFromDict(doc, pathText(baseDir), pathText(outDir));
                  },
                  py::arg("graph"), py::arg("base_dir") = ".", py::arg("out_dir") = "out",
                  "A graph from its JSON as a dict; relative paths in it are taken from base_dir.")
      .def("set", &Graph::set, py::arg("target"), py::arg("value"),
           "Sets 'node.param' to a value (JSON-like), validated as the CLI validates a file; on error the graph is unchanged.")
      .def("evaluate", &Graph::evaluate, py::arg("node"), py::arg("channels") = std::vector<std::string>{},
           py::arg("preview") = false, py::arg("size") = py::none(),
           "The node's image (a write node: its input, whose picked layers it writes), computed or from the cache; "
           "preview: a drag's cheaper picture where the graph has one, as prism view shows it (docs/view.md); "
           "size: (width, height), the picture as prism view draws it at a zoom (its proxy: each pixel the one "
           "under its centre, and a preview computed at that size where the node can).")
      .def("run", &Graph::run, py::arg("band_rows") = graph::RunOptions::kDefaultBandRows,
           "Runs the graph as prism run does (streaming in bands of band_rows rows where it can); returns the "
           "files written.")
      .def_property_readonly("document", [](Graph& g) { return g.session().document(); }, "the graph's JSON as edited")
      .def_property_readonly("nodes", [](Graph& g) {
          // Held: a range-for over describe()["nodes"] would walk a temporary already destroyed.
          const nlohmann::json described = g.session().describe();
          std::vector<std::string> out;
          for (const auto& n : described.at("nodes")) out.push_back(n.at("name"));
          return out;
        }, "the node names, inputs first")
      .def("describe", [](Graph& g) { return g.session().describe(); }, "nodes with op, inputs, parameters, layout, hash")
      .def("compute_counts", [](Graph& g) { return g.session().computeCounts(); },
           "how many times each node computed since the graph was made (cache misses)")
      .def("counters", [](Graph& g, const std::string& node) { return g.session().counters(node); }, py::arg("node"),
           "the statistics of the node's last compute, as prism run --stats prints them (a relight's phase times "
           "in *_ms); empty before it computes")
      .def_property_readonly("kept_bytes", [](Graph& g) { return g.session().keptBytes(); },
                             "bytes that ops keep across evaluations (a relight's geometry)")
      .def("save", [](Graph& g, const py::object& path) { return g.session().save(pathText(path)); }, py::arg("path"),
           "Writes the edited graph as JSON.");

  m.def("render", &renderScene, py::arg("scene"), py::arg("passes") = std::vector<std::string>{}, py::arg("spp") = 0,
        py::arg("size") = std::nullopt, py::arg("frame") = std::nullopt, py::arg("seed") = 0,
        "Renders a scene (a file or a dict) into an Image of the passes asked for (all: empty).");
  m.def("nodes", [] { return graph::describeOps(registry()); }, "Every op's spec as data, as prism nodes lists them.");
  m.def("set_threads", [](int n) {
          if (n < 0) throw Error("set_threads: expected 0 (all cores) or more, got " + std::to_string(n));
          gThreads = n;
        },
        py::arg("threads"), "Threads for what follows; 0: all cores.");
  m.def("threads", [] { return gThreads; }, "The thread count set (0: all cores).");
  m.def("_register_op", [](const std::string& name, const std::vector<std::string>& inputs, const py::dict& params,
                           const std::vector<std::string>& channels, const std::string& summary, const py::function& f) {
          python::PythonOpDeclaration d{name, summary, inputs, params, channels, f};
          registry().add(python::pythonOpSpec(d));
        });
  // @prism.op(inputs=[...], params={...}): the decorator registers the function as an op.
  m.def("op", [m](const std::vector<std::string>& inputs, const py::dict& params, const std::vector<std::string>& channels,
                  const std::optional<std::string>& name) {
          py::object reg = m.attr("_register_op");
          return py::cpp_function([reg, inputs, params, channels, name](const py::function& f) {
            const std::string opName = name ? *name : std::string(py::str(f.attr("__name__")));
            const py::object doc = f.attr("__doc__");
            reg(opName, inputs, params, channels, doc.is_none() ? std::string() : std::string(py::str(doc)), f);
            return f;
          });
        },
        py::arg("inputs"), py::arg("params") = py::dict(), py::arg("channels") = std::vector<std::string>{},
        py::arg("name") = std::nullopt,
        "A decorator: registers fn(*inputs, **params) -> (H, W, C) as an op named after it, for graphs made later in "
        "this process.");
}

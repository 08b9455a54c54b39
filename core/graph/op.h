#pragma once
// What a node type is to the graph engine. An op declares its inputs and typed parameters (so the
// validator can check a graph and `prism nodes` can list them), says what it will produce before
// anything runs (Layout, so size and channel mismatches are caught up front), what it needs of
// its inputs for the channels asked of it (demand), and finally computes. Per-pixel ops give the
// engine a kernel instead of an image, so the engine can fuse a chain of them and run it in tiles.
#include "core/image.h"

#include <cstdint>
#include <nlohmann/json.hpp>

#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

namespace prism::graph {

enum class ParamType {
  Number, Integer, Boolean, String, Choice,
  OptionalNumber,  // a number or unset (absent or null): "from the camera", "the input's own"
  Colour,      // [r, g, b] or one number
  Numbers,     // [x, ...] or one number
  Strings,     // ["a", ...]
  StringMap,   // {"a": "b", ...}
  InputFile,   // a path resolved against the graph file's folder; must exist
  OutputFile,  // a path resolved against --out-dir
  Json,        // any JSON value, checked by the op's configure (lights, materials, a camera)
};
const char* paramTypeName(ParamType type);

struct ParamSpec {
  ParamSpec(std::string name_, ParamType type_, nlohmann::json fallback_, std::string doc_,
            std::vector<std::string> choices_ = {}, double min_ = -HUGE_VAL, double max_ = HUGE_VAL)
      : name(std::move(name_)), type(type_), fallback(std::move(fallback_)), doc(std::move(doc_)),
        choices(std::move(choices_)), min(min_), max(max_) {}
  std::string name;
  ParamType type;
  // null: required, except that an OptionalNumber is never required and its null means unset.
  nlohmann::json fallback;
  std::string doc;
  std::vector<std::string> choices;  // Choice only
  double min = -HUGE_VAL, max = HUGE_VAL;  // Number, OptionalNumber, Integer, Numbers, Colour
  bool required() const { return fallback.is_null() && type != ParamType::OptionalNumber; }
};

enum class InputArity { One, Optional, Many };

struct InputSpec {
  std::string name;
  InputArity arity;
  std::string doc;
};

// What a node will produce, known before it runs: its data window (the pixels it holds), its
// display window (the frame they belong to; image.h) and its full channel names ("diffuse.R").
struct Layout {
  Box data, display;
  std::vector<std::string> channels;
  // A plain frame: both windows [0, width) x [0, height).
  static Layout frame(int width, int height, std::vector<std::string> channels = {});
  // The data window's size: what each channel holds.
  int width() const { return data.width(); }
  int height() const { return data.height(); }
  bool has(const std::string& channel) const;
  std::vector<std::string> layers() const;  // in channel order; "" is the beauty
};

using ChannelSet = std::set<std::string>;

class ComputeContext;

// Rows [y0, y1) of a frame, in the frame's coordinates (a data window's y).
struct RowSpan {
  int y0 = 0, y1 = 0;
  bool empty() const { return y1 <= y0; }
  int size() const { return empty() ? 0 : y1 - y0; }
  bool operator==(const RowSpan& o) const { return y0 == o.y0 && y1 == o.y1; }
  // The rows of `box` within this span, as a box: what a band holds of a data window.
  Box of(const Box& box) const;
};

// Where a sink that writes in bands puts them (Op::openRows): the engine appends each band of its
// input, in increasing rows, then finishes; a sink dropped before finish() leaves nothing behind.
class RowSink {
 public:
  virtual ~RowSink() = default;
  virtual void append(const Image& rows) = 0;
  virtual void finish(ComputeContext& ctx) = 0;
};

// A kernel over a span of pixels of planar buffers: `in` holds one pointer per channel of
// `reads` (all references flattened, in order), `out` one per output channel asked for.
using PixelKernel = std::function<void(const float* const* in, float* const* out, size_t n)>;

struct PixelPlan {
  std::vector<std::vector<std::string>> reads;  // per input reference, channels in its naming
  PixelKernel kernel;
};

class NodeContext;
class KeptState;

class Op {
 public:
  virtual ~Op() = default;
  // Reads and checks the parameters beyond their JSON type (files exist, names are valid).
  virtual void configure(NodeContext& ctx) {}
  // What the node produces, from its inputs' layouts (one per reference, in declaration order,
  // already narrowed to the referenced layer). Throws through ctx for mismatched inputs.
  virtual Layout layout(NodeContext& ctx, const std::vector<Layout>& inputs) = 0;
  // The layer a reference `node.name` means; nullopt if none. Default: the exact layer, and
  // "beauty" for the unprefixed R G B A.
  virtual std::optional<std::string> resolveLayer(const Layout& out, const std::string& name) const;
  // For each input reference, the channels (in its naming) needed to produce `demanded`.
  // Per-pixel ops need not override this: the engine reads it from plan().
  virtual std::vector<ChannelSet> needs(const ChannelSet& demanded, const std::vector<Layout>& inputs) const;
  // Computes at least the demanded channels of the layout.
  virtual Image compute(ComputeContext& ctx, const std::vector<Image>& inputs, const ChannelSet& demanded);

  virtual bool perPixel() const { return false; }
  // Each output pixel depends on the same pixel of the inputs alone, whatever the frame's size:
  // the node can then compute a smaller frame from its inputs' samples (the viewer's proxy while a
  // parameter is dragged, graph::reframe). Per-pixel ops are; others say so where it holds.
  virtual bool pointwise() const { return perPixel(); }
  // `out`: the output channels asked for, in layout order.
  virtual PixelPlan plan(const std::vector<Layout>& inputs, const std::vector<std::string>& out) const;

  // Evaluation in bands of rows (docs/graph-format.md, "Bands"). How many rows each side of an
  // output row the op reads of its inputs: 0 where row y depends on rows y of the inputs alone, n
  // for a filter 2n + 1 rows tall, nullopt (the default) where it needs its inputs' whole frames
  // (a transform, the relight's bounce, anything not written for bands). An op that gives a
  // margin computes, when ComputeContext::rows is set, exactly the rows of its data window within
  // them, from inputs cut to their data windows within those rows widened by the margin.
  virtual std::optional<int> rowMargin() const { return perPixel() ? std::optional<int>(0) : std::nullopt; }
  // A sink that writes in bands returns where they go (null: it writes whole frames). Called once
  // per run, with the same context compute would get.
  virtual std::unique_ptr<RowSink> openRows(ComputeContext& ctx, const std::vector<Layout>& inputs) { return nullptr; }
  // After the last band of a run: an op that kept something for its bands (an open file) lets go.
  virtual void finishRows() {}

  // Computes a cheaper, approximate result when ComputeContext::preview is set.
  virtual bool hasPreview() const { return false; }
  // Its preview may be computed over a smaller frame from its inputs' samples, as pointwise nodes
  // are (graph::reframe): the viewer's proxy while a parameter is dragged then costs the pixels
  // drawn, not the frame's. Its full result over a proxy is still its full frame's, sampled.
  virtual bool previewsAtAnyFrame() const { return false; }

  // Sinks (write) are what a run pulls from.
  virtual bool isSink() const { return false; }
  virtual std::vector<std::string> inputFiles() const { return {}; }
  virtual std::vector<std::string> outputFiles() const { return {}; }
  // The parameter outputFiles() come from, for messages about them.
  virtual std::string outputFileParameter() const { return "file"; }
  // Bytes a sink allocates while it writes beyond the channels it reads, from its inputs' layouts:
  // a preview's frame-sized buffers, which a small data window in a large display window makes
  // far larger than its input. Counted in the run's memory estimate.
  virtual uint64_t writeBytes(const std::vector<Layout>& inputs) const { return 0; }
  // Identity beyond op and parameters for the hash (a file's size and modification time).
  virtual std::string hashExtra() const { return {}; }
};

struct OpSpec {
  std::string name;
  std::string summary;
  std::vector<InputSpec> inputs;
  std::vector<ParamSpec> params;
  std::function<std::unique_ptr<Op>()> make;
  // How the op is evaluated in bands of rows, as `prism nodes` says it (Op::rowMargin decides):
  // empty reads "rows" for a per-pixel op and "whole frame" for any other.
  std::string bands = {};
  const ParamSpec* param(const std::string& name) const;
  const InputSpec* input(const std::string& name) const;
};

class OpRegistry {
 public:
  void add(OpSpec spec);  // throws on a duplicate name
  const OpSpec* find(const std::string& name) const;
  const std::vector<OpSpec>& all() const { return specs_; }
  std::string names() const;  // "add, clamp, ..." for messages

 private:
  std::vector<OpSpec> specs_;
};

// What OpSpec::bands says, its empty default filled in.
std::string bandsOf(const OpSpec& spec);

// Every op's spec as data, as `prism nodes` lists them: name, summary, bands, inputs (name, arity, doc)
// and parameters (name, type, default, doc, required, and choices, min, max where they apply). The
// viewer's /api/nodes and the Python API's prism.nodes() answer it.
nlohmann::json describeOps(const OpRegistry& ops);

// The references [begin, end) that fill one input; empty where an optional input is absent.
struct InputRange {
  size_t begin = 0, end = 0;
  size_t size() const { return end - begin; }
  bool empty() const { return begin == end; }
};

// "<graph file>: node 'name'", the prefix of every message about a node, before it runs and while.
std::string nodeWhere(const std::string& graphFile, const std::string& node);

// A node's view of its validated parameters, its references and where messages and paths point.
class NodeContext {
 public:
  // One reference as the op sees it: the input it fills ("inputs") and how messages name it
  // ("parameter 'inputs'[1] ('passes.diffuse')").
  struct Reference {
    std::string slot, label;
  };
  NodeContext(std::string graphFile, std::string graphDir, std::string outDir, std::string node, const OpSpec& spec,
              const nlohmann::json& params, std::vector<Reference> references, std::optional<int> frame = {})
      : graphFile_(std::move(graphFile)), graphDir_(std::move(graphDir)), outDir_(std::move(outDir)),
        node_(std::move(node)), spec_(spec), params_(params), references_(std::move(references)), frame_(frame) {}

  const std::string& node() const { return node_; }
  // The frame of a sequence run; unset for a single run (LoadOptions::frame).
  std::optional<int> frame() const { return frame_; }
  // "<graph file>: node 'name'", the prefix of every message about this node.
  std::string where() const;
  [[noreturn]] void fail(const std::string& param, const std::string& message) const;
  // `index` counts references in declaration order; the message names the parameter and reference.
  [[noreturn]] void failInput(size_t index, const std::string& message) const;
  const std::string& inputLabel(size_t index) const { return references_.at(index).label; }

  // References are in the order the op declares its inputs, so absent optional inputs shift the
  // indices of later ones: ops find theirs by input name.
  size_t referenceCount() const { return references_.size(); }
  const std::string& inputSlot(size_t index) const { return references_.at(index).slot; }
  // The reference filling a One or Optional input; nullopt where an Optional one is absent.
  std::optional<size_t> input(const std::string& slot) const;
  // The references of any input, in the order written (a Many input's list).
  InputRange inputs(const std::string& slot) const;

  double number(const std::string& p) const;
  std::optional<double> optionalNumber(const std::string& p) const;  // nullopt: unset
  int integer(const std::string& p) const;
  bool boolean(const std::string& p) const;
  std::string string(const std::string& p) const;
  glm::vec3 colour(const std::string& p) const;
  std::vector<double> numbers(const std::string& p) const;
  std::vector<std::string> strings(const std::string& p) const;
  std::map<std::string, std::string> stringMap(const std::string& p) const;
  std::string inputFile(const std::string& p) const;   // absolute, exists (checked by the validator)
  std::string outputFile(const std::string& p) const;  // resolved against the output folder
  std::string outputPath(const std::string& relativeOrAbsolute) const;
  const nlohmann::json& json(const std::string& p) const { return params_.at(p); }
  // Every parameter, as the node's JSON gives them with the defaults filled in.
  const nlohmann::json& params() const { return params_; }

 private:
  const InputSpec& declared(const std::string& slot) const;

  std::string graphFile_, graphDir_, outDir_, node_;
  const OpSpec& spec_;
  const nlohmann::json& params_;
  std::vector<Reference> references_;
  std::optional<int> frame_;
};

// A node's view while it computes: the run's settings, its statistics, and messages naming it.
class ComputeContext {
 public:
  std::string graphFile;  // as the graph was loaded, for messages
  std::string node;
  uint64_t nodeHash = 0;  // the node's hash (graph.h), which a write records in its file
  int threads = 0;       // 0: all cores
  bool progress = false;
  std::map<std::string, double> counters;  // per-node statistics (rays, files written)
  // Per reference, in declaration order: the hash of what it reads (the producer's hash and the
  // layer), for keys into `kept` of what the op derives from some inputs and not others.
  std::vector<uint64_t> inputHashes;
  // Never null while an op computes: values kept across evaluations (kept.h).
  KeptState* kept = nullptr;
  // A drag's preview in prism view: an op whose hasPreview() says so may trade accuracy for time
  // as its docs say (the relight: one shadow march, the last full evaluation's bounce). Never set
  // in a run.
  bool preview = false;
  // False in prism view and the Python API's evaluate: looking at a graph writes no file, so an op
  // that writes one beside its image (relight's fit_file) writes it only in a run.
  bool writesFiles = true;
  // Set while the graph is evaluated in bands: the rows asked of the op (Op::rowMargin). Unset:
  // its whole data window.
  std::optional<RowSpan> rows;
  // As NodeContext::where(): errors in a run read like the validator's.
  std::string where() const;
  [[noreturn]] void fail(const std::string& param, const std::string& message) const;
  [[noreturn]] void fail(const std::string& message) const;  // "<where>: message", no parameter named
  void warn(const std::string& message) const;
};

// Every warning about a node goes through here (ComputeContext::warn, the engine's NaN/Inf
// counts), so they all read "prism: warning: node 'name': ..." and reach stderr one way.
void warnAbout(const std::string& node, const std::string& message);
// Off: a warning already printed for that node in this process, word for word, is not printed
// again. prism view and the Python API evaluate a graph again on every edit and would repeat the
// same warning on each (a drag printed one per move); a run and each frame of a sequence print
// theirs (on, the default).
void showRepeatedWarnings(bool show);
// Told of each warning warnAbout prints, after the repeats are dropped: prism view's page lists
// them. One for the process at a time; null: none. Called from the computing thread.
class WarningObserver {
 public:
  virtual ~WarningObserver() = default;
  virtual void warned(const std::string& node, const std::string& message) = 0;
};
void setWarningObserver(WarningObserver* observer);

}  // namespace prism::graph

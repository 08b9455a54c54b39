// write: the input's layers into one EXR, or with separate=true each layer into its own file
// (`{layer}` in the name; the beauty is "beauty"), the separate-files-per-pass workflow. EXR is
// linear float or half with a chosen compression; PNG and JPEG show R G B through the
// OpenColorIO display transform. Every file goes to a temporary name and is renamed into place
// (core/image_io), so a failed run never leaves a half-written file.
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

#include "core/error.h"
#include "core/exr_stream.h"
#include "core/graph/graph.h"
#include "core/header_keys.h"
#include "core/image_io.h"
#include "core/json_reader.h"

#include <algorithm>
#include <filesystem>

namespace fs = std::filesystem;

namespace prism::nodes {

namespace {

const std::vector<std::string> kCompressions = {"none", "rle", "zips", "zip", "piz", "pxr24", "b44", "b44a", "dwaa", "dwab"};

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), ::tolower);
  return s;
}

// Why `layer` cannot stand for {layer} in a file name, or empty. Layer names come from image
// files anyone may have made, and must never choose the folder a file goes to: only a single
// file-name component is taken (refused, not rewritten, so two layers never meet in one name).
std::string unsafeFileName(const std::string& layer) {
  if (layer == "." || layer == "..") return "it names a folder";
  for (unsigned char c : layer) {
    if (c == '/' || c == '\\') return "it holds a path separator";
    if (c < 0x20 || c == 0x7f) return "it holds a control character";
  }
  return {};
}

class Write : public graph::Op {
 public:
  void configure(graph::NodeContext& ctx) override {
    pattern_ = ctx.string("file");
    separate_ = ctx.boolean("separate");
    layersWanted_ = ctx.strings("layers");
    options_.pixelType = ctx.string("pixel_type") == "half" ? PixelType::Half : PixelType::Float;
    options_.compression = ctx.string("compression");
    options_.parts = ctx.string("parts") == "per_layer" ? ExrParts::PerLayer : ExrParts::Single;
    const std::string ext = lower(fs::path(pattern_).extension().string());
    exr_ = ext == ".exr";
    if (!exr_ && ext != ".png" && ext != ".jpg" && ext != ".jpeg")
      ctx.fail("file", "expected a name ending in .exr, .png, .jpg or .jpeg, got \"" + clipInput(pattern_) + "\"");
    const bool hasPlaceholder = pattern_.find("{layer}") != std::string::npos;
    if (separate_ && !hasPlaceholder)
      ctx.fail("file", "with separate: true the name needs {layer} where each layer's name goes, got \"" + clipInput(pattern_) + "\"");
    if (!separate_ && hasPlaceholder) ctx.fail("file", "{layer} in the name needs separate: true");
    if (options_.parts == ExrParts::PerLayer && (!exr_ || separate_))
      ctx.fail("parts", std::string("\"per_layer\" makes one EXR of many parts, and ") +
                            (!exr_ ? "\"" + clipInput(pattern_) + "\" is not an EXR" : "separate: true writes one layer a file"));
  }
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    const graph::Layout& src = in[0];
    const auto available = src.layers();
    if (layersWanted_.empty()) {
      layers_ = available;
    } else {
      for (const auto& l : layersWanted_) {
        const std::string layer = l == "beauty" && !src.has("beauty.R") ? "" : l;
        if (std::find(available.begin(), available.end(), layer) == available.end())
          ctx.fail("layers", "the input has no layer '" + l + "'");
        layers_.push_back(layer);
      }
    }
    auto displayLayerOk = [&](const std::string& layer) {
      for (const char* c : {"R", "G", "B"})
        if (!src.has(joinChannelName(layer, c))) return false;
      return true;
    };
    files_.clear();
    if (separate_) {
      for (const auto& l : layers_) {
        if (!exr_ && !displayLayerOk(l))
          ctx.fail("file", "layer '" + shown(l) + "' has no R G B to show in a " + fs::path(pattern_).extension().string() + " file");
        if (const std::string why = unsafeFileName(shown(l)); !why.empty())
          ctx.fail("file", "layer " + nlohmann::json(shown(l)).dump() + " cannot replace {layer}: " + why +
                               "; a layer name must be a single file name (rename it with shuffle, or pick "
                               "layers with 'layers')");
        std::string name = pattern_;
        name.replace(name.find("{layer}"), 7, shown(l));
        files_.push_back({ctx.outputPath(name), {l}});
      }
    } else if (exr_) {
      files_.push_back({ctx.outputPath(pattern_), layers_});
    } else {
      // A display image shows one layer: the beauty, or the only layer there is.
      std::string pick;
      if (std::find(layers_.begin(), layers_.end(), "") != layers_.end()) pick = "";
      else if (layers_.size() == 1) pick = layers_[0];
      else ctx.fail("file", "a " + fs::path(pattern_).extension().string() + " file shows one layer, and the input has " +
                                std::to_string(layers_.size()) + " and no beauty; pick one with 'layers' or a layer reference");
      if (!displayLayerOk(pick)) ctx.fail("file", "layer '" + shown(pick) + "' has no R G B to show");
      files_.push_back({ctx.outputPath(pattern_), {pick}});
    }
    channels_.clear();
    for (const auto& c : src.channels)
      if (std::find(layers_.begin(), layers_.end(), splitChannelName(c).first) != layers_.end()) channels_.push_back(c);
    data_ = src.data;
    return {src.data, src.display, {}};
  }
  std::vector<graph::ChannelSet> needs(const graph::ChannelSet&, const std::vector<graph::Layout>&) const override {
    return {graph::ChannelSet(channels_.begin(), channels_.end())};
  }
  Image compute(graph::ComputeContext& ctx, const std::vector<Image>& in, const graph::ChannelSet&) override {
    for (const auto& f : files_) {
      const Image out = fileImage(f, in[0], ctx.nodeHash);
      // An EXR keeps both windows; a preview shows the frame, as a viewer would (an overscan
      // render's border left out, a crop's surroundings black).
      if (exr_) writeExr(out, f.path, options_);
      else writeDisplayImage(out, f.path);
    }
    ctx.counters["files_written"] = double(files_.size());
    return Image();
  }
  // An EXR is written band by band as the bands arrive; a preview needs its whole frame.
  std::optional<int> rowMargin() const override { return exr_ ? std::optional<int>(0) : std::nullopt; }
  std::unique_ptr<graph::RowSink> openRows(graph::ComputeContext& ctx, const std::vector<graph::Layout>&) override {
    if (!exr_) return nullptr;
    return std::make_unique<Rows>(*this, ctx.nodeHash);
  }
  bool isSink() const override { return true; }
  uint64_t writeBytes(const std::vector<graph::Layout>& in) const override {
    return exr_ ? 0 : displayImageBytes(in[0].display);
  }
  std::vector<std::string> outputFiles() const override {
    std::vector<std::string> out;
    for (const auto& f : files_) out.push_back(f.path);
    return out;
  }

 private:
  static std::string shown(const std::string& layer) { return layer.empty() ? "beauty" : layer; }
  struct File {
    std::string path;
    std::vector<std::string> layers;
  };

  // What goes into file `f` of `in` (a frame or a band of it): its layers' channels, buffers shared.
  Image fileImage(const File& f, const Image& in, uint64_t nodeHash) const {
    Image out(in.dataWindow(), in.displayWindow());
    out.camera = in.camera;
    out.attributes = in.attributes;
    out.attributes[header::kGraphHash] = graph::graphHashText(nodeHash);
    for (const auto& c : in.channels())
      if (std::find(f.layers.begin(), f.layers.end(), splitChannelName(c.name).first) != f.layers.end()) {
        // A single layer in its own file is written as the file's beauty, as per-pass files are.
        const std::string name = separate_ || !exr_ ? splitChannelName(c.name).second : c.name;
        out.addChannel(name, c.data);
      }
    return out;
  }

  // The files of one run in bands. A writer opens at the first band, which carries the header's
  // camera and attributes (they come with the pixels, not the layout); each file is renamed into
  // place at finish, none if the run stops before.
  class Rows : public graph::RowSink {
   public:
    Rows(const Write& op, uint64_t nodeHash) : op_(op), nodeHash_(nodeHash) {}
    void append(const Image& rows) override {
      if (writers_.empty())
        for (const auto& f : op_.files_) {
          const Image first = op_.fileImage(f, rows, nodeHash_);
          ExrFrame frame{op_.data_, first.displayWindow(), {}, first.camera, first.attributes};
          for (const auto& c : first.channels()) frame.channels.push_back(c.name);
          writers_.push_back(std::make_unique<ExrRowWriter>(f.path, frame, op_.options_));
        }
      for (size_t i = 0; i < writers_.size(); ++i) writers_[i]->append(op_.fileImage(op_.files_[i], rows, nodeHash_));
    }
    void finish(graph::ComputeContext& ctx) override {
      for (auto& w : writers_) w->finish();
      ctx.counters["files_written"] = double(writers_.size());
    }

   private:
    const Write& op_;
    uint64_t nodeHash_;
    std::vector<std::unique_ptr<ExrRowWriter>> writers_;
  };
  std::string pattern_;
  bool separate_ = false, exr_ = true;
  std::vector<std::string> layersWanted_, layers_, channels_;
  std::vector<File> files_;
  Box data_;
  ExrWriteOptions options_;
};

}  // namespace

graph::OpSpec writeOp() {
  return {"write", "layers into one EXR, one file per layer, or a PNG/JPEG preview",
          {{"input", graph::InputArity::One, "the image to write"}},
          {{"file", graph::ParamType::OutputFile, nullptr,
            "output name, relative to --out-dir; .exr, .png, .jpg; {layer} with separate"},
           {"layers", graph::ParamType::Strings, nlohmann::json::array(), "layers to write (empty: all; \"beauty\" for R G B A)"},
           {"separate", graph::ParamType::Boolean, false, "one file per layer, named by {layer} in file"},
           {"pixel_type", graph::ParamType::Choice, "float", "EXR pixel type", {"float", "half"}},
           {"compression", graph::ParamType::Choice, "zip", "EXR compression", kCompressions},
           {"parts", graph::ParamType::Choice, "single",
            "EXR parts: one part, or one part per layer named after it (the beauty's is rgba)", {"single", "per_layer"}}},
          [] { return std::make_unique<Write>(); },
          "rows (an EXR, written band by band; a PNG or JPEG whole)"};
}

}  // namespace prism::nodes

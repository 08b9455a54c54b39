// read: an EXR (every channel of every part, layer.channel names; deep parts flattened on request)
// or any format OpenImageIO reads (R G B A).
// Only the channels demanded downstream are decoded: an EXR is read through an OpenEXR frame
// buffer holding just those channels, so a graph that uses two passes of a 40-pass file decodes
// two. Layers are found by their name, by an alias, or by the last part of a nested name when
// that is unique, so Blender Cycles files read as they are (`ViewLayer.DiffDir` as `DiffDir`).
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

#include "core/error.h"
#include "core/exr_stream.h"
#include "core/image_io.h"
#include "core/json_reader.h"


#include <algorithm>
#include <filesystem>

namespace fs = std::filesystem;

namespace prism::nodes {

namespace {

class Read : public graph::Op {
 public:
  void configure(graph::NodeContext& ctx) override {
    file_ = ctx.inputFile("file");
    aliases_ = ctx.stringMap("aliases");
    exr_ = isExrPath(file_);
    options_.deep = ctx.string("deep") == "flatten" ? DeepMode::Flatten : DeepMode::Refuse;
    try {
      const ImageHeader header = readImageHeader(file_, options_);
      data_ = header.dataWindow;
      display_ = header.displayWindow;
      channels_ = header.channels;
    } catch (const DeepExrError& e) {
      ctx.fail("deep", e.what());
    } catch (const std::exception& e) {
      ctx.fail("file", e.what());
    }
    stamp_ = fileStamp(file_);
    graph::Layout all{data_, display_, channels_};
    for (const auto& [alias, layer] : aliases_) {
      const auto layers = all.layers();
      if (std::find(layers.begin(), layers.end(), layer) == layers.end())
        ctx.fail("aliases", "alias '" + clipInput(alias) + "' names layer '" + clipInput(layer) + "', which " + file_ +
                                " does not have");
    }
    const auto keep = ctx.strings("layers");
    if (!keep.empty()) {
      std::vector<std::string> picked;
      for (const auto& name : keep) {
        auto layer = resolveLayer(all, name);
        if (!layer) ctx.fail("layers", "no layer '" + clipInput(name) + "' in " + file_);
        for (const auto& c : channels_)
          if (splitChannelName(c).first == *layer) picked.push_back(c);
      }
      channels_ = picked;
    }
  }
  graph::Layout layout(graph::NodeContext&, const std::vector<graph::Layout>&) override {
    return {data_, display_, channels_};
  }
  std::optional<std::string> resolveLayer(const graph::Layout& out, const std::string& name) const override {
    if (auto a = aliases_.find(name); a != aliases_.end()) return a->second;
    if (auto exact = Op::resolveLayer(out, name)) return exact;
    std::optional<std::string> found;
    for (const auto& l : out.layers()) {
      const auto dot = l.rfind('.');
      if (dot != std::string::npos && l.substr(dot + 1) == name) {
        if (found) return std::nullopt;  // ambiguous: two view layers have it
        found = l;
      }
    }
    return found;
  }
  // An EXR is read a band at a time, decoding only the chunks the band's rows touch; other formats
  // go through OpenImageIO whole.
  std::optional<int> rowMargin() const override { return exr_ ? std::optional<int>(0) : std::nullopt; }
  void finishRows() override { rows_.reset(); }
  Image compute(graph::ComputeContext& ctx, const std::vector<Image>&, const graph::ChannelSet& demanded) override {
    const auto wanted = [&](const std::string& name) { return demanded.count(name) > 0; };
    if (ctx.rows) {
      // Opened at the first band, its header read once for all of them.
      if (!rows_) rows_ = std::make_unique<ExrRowReader>(file_, options_);
      const Box band = ctx.rows->of(data_);
      Image image = rows_->rows(band.y0, band.y1, wanted);
      ctx.counters["channels_read"] = double(image.channels().size());
      return image;
    }
    Image image(data_, display_);
    if (!exr_) {
      Image all = readImage(file_);
      for (const auto& c : all.channels())
        if (demanded.count(c.name)) image.addChannel(c.name, c.data);
      ctx.counters["channels_read"] = double(image.channels().size());
      return image;
    }
    image = readExr(file_, wanted, options_);
    ctx.counters["channels_read"] = double(image.channels().size());
    return image;
  }
  std::vector<std::string> inputFiles() const override { return {file_}; }
  std::string hashExtra() const override { return file_ + "#" + stamp_; }

 private:
  std::string file_, stamp_;
  bool exr_ = true;
  Box data_, display_;
  std::vector<std::string> channels_;
  std::map<std::string, std::string> aliases_;
  ExrReadOptions options_;
  std::unique_ptr<ExrRowReader> rows_;  // while a run reads the file in bands
};

}  // namespace

graph::OpSpec readOp() {
  return {"read", "an image file: EXR (all layers) or any OpenImageIO format (R G B A)",
          {},
          {{"file", graph::ParamType::InputFile, nullptr, "the image, relative to the graph file's folder"},
           {"layers", graph::ParamType::Strings, nlohmann::json::array(), "layers to offer (empty: all)"},
           {"aliases", graph::ParamType::StringMap, nlohmann::json::object(),
            "extra layer names: {\"alias\": \"layer in the file\"}"},
           {"deep", graph::ParamType::Choice, "refuse",
            "a deep EXR: refuse it, or flatten each pixel's samples front to back (needs A and Z)",
            {"refuse", "flatten"}}},
          [] { return std::make_unique<Read>(); },
          "rows (an EXR; any other format whole)"};
}

}  // namespace prism::nodes

// read: an EXR (every channel, layer.channel names) or any format OpenImageIO reads (R G B A).
// Only the channels demanded downstream are decoded: an EXR is read through an OpenEXR frame
// buffer holding just those channels, so a graph that uses two passes of a 40-pass file decodes
// two. Layers are found by their name, by an alias, or by the last part of a nested name when
// that is unique, so Blender Cycles files read as they are (`ViewLayer.DiffDir` as `DiffDir`).
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

#include "core/error.h"
#include "core/image_io.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfThreading.h>
#include <OpenEXR/ImfVecAttribute.h>
#include <OpenImageIO/imageio.h>
#include <tbb/info.h>

#include <algorithm>
#include <filesystem>

namespace fs = std::filesystem;

namespace prism::nodes {

namespace {

// The R G B A X Y Z order core/image_io.cpp gives a layer's channels.
int channelRank(const std::string& c) {
  static const char* const order[] = {"R", "G", "B", "A", "X", "Y", "Z"};
  for (int i = 0; i < 7; ++i)
    if (c == order[i]) return i;
  return 7;
}

void sortChannels(std::vector<std::string>& names) {
  std::stable_sort(names.begin(), names.end(), [](const std::string& x, const std::string& y) {
    auto [lx, cx] = splitChannelName(x);
    auto [ly, cy] = splitChannelName(y);
    if (lx != ly) return lx < ly;
    return channelRank(cx) < channelRank(cy);
  });
}

// The camera prism's renderer stores in the header. This mirrors the private reader in
// core/image_io.cpp, which reads whole files only; keep the two in step.
std::optional<Camera> readCamera(const Imf::Header& h, int width, int height) {
  auto pos = h.findTypedAttribute<Imf::V3fAttribute>("prism:cameraPosition");
  auto tgt = h.findTypedAttribute<Imf::V3fAttribute>("prism:cameraTarget");
  auto up = h.findTypedAttribute<Imf::V3fAttribute>("prism:cameraUp");
  auto fov = h.findTypedAttribute<Imf::FloatAttribute>("prism:fovY");
  auto nr = h.findTypedAttribute<Imf::FloatAttribute>("prism:near");
  auto fr = h.findTypedAttribute<Imf::FloatAttribute>("prism:far");
  if (!pos || !tgt || !up || !fov || !nr || !fr) return std::nullopt;
  Camera c;
  c.position = {pos->value().x, pos->value().y, pos->value().z};
  c.target = {tgt->value().x, tgt->value().y, tgt->value().z};
  c.up = {up->value().x, up->value().y, up->value().z};
  c.fovY = fov->value();
  c.near = nr->value();
  c.far = fr->value();
  c.width = width;
  c.height = height;
  if (auto a = h.findTypedAttribute<Imf::FloatAttribute>("prism:apertureRadius")) c.apertureRadius = a->value();
  if (auto f = h.findTypedAttribute<Imf::FloatAttribute>("prism:focusDistance")) c.focusDistance = f->value();
  return c;
}

class Read : public graph::Op {
 public:
  void configure(graph::NodeContext& ctx) override {
    file_ = ctx.inputFile("file");
    aliases_ = ctx.stringMap("aliases");
    exr_ = isExrPath(file_);
    try {
      if (exr_) {
        Imf::InputFile in(file_.c_str());
        const Imath::Box2i dw = in.header().dataWindow();
        width_ = dw.max.x - dw.min.x + 1;
        height_ = dw.max.y - dw.min.y + 1;
        for (auto it = in.header().channels().begin(); it != in.header().channels().end(); ++it)
          channels_.push_back(it.name());
        sortChannels(channels_);
      } else {
        auto in = OIIO::ImageInput::open(file_);
        if (!in) ctx.fail("file", "cannot read " + file_ + ": " + OIIO::geterror());
        width_ = in->spec().width;
        height_ = in->spec().height;
        for (int c = 0; c < in->spec().nchannels; ++c)
          channels_.push_back(c < int(in->spec().channelnames.size()) ? in->spec().channelnames[c] : "C" + std::to_string(c));
      }
    } catch (const std::exception& e) {
      ctx.fail("file", "cannot read " + file_ + ": " + e.what());
    }
    std::error_code ec;
    stamp_ = std::to_string(fs::file_size(file_, ec)) + "@" +
             std::to_string(fs::last_write_time(file_, ec).time_since_epoch().count());
    graph::Layout all{width_, height_, channels_};
    for (const auto& [alias, layer] : aliases_) {
      const auto layers = all.layers();
      if (std::find(layers.begin(), layers.end(), layer) == layers.end())
        ctx.fail("aliases", "alias '" + alias + "' names layer '" + layer + "', which " + file_ + " does not have");
    }
    const auto keep = ctx.strings("layers");
    if (!keep.empty()) {
      std::vector<std::string> picked;
      for (const auto& name : keep) {
        auto layer = resolveLayer(all, name);
        if (!layer) ctx.fail("layers", "no layer '" + name + "' in " + file_);
        for (const auto& c : channels_)
          if (splitChannelName(c).first == *layer) picked.push_back(c);
      }
      channels_ = picked;
    }
  }
  graph::Layout layout(graph::NodeContext&, const std::vector<graph::Layout>&) override {
    return {width_, height_, channels_};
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
  Image compute(graph::ComputeContext& ctx, const std::vector<Image>&, const graph::ChannelSet& demanded) override {
    Image image(width_, height_);
    if (!exr_) {
      Image all = readImage(file_);
      for (const auto& c : all.channels())
        if (demanded.count(c.name)) image.addChannel(c.name, c.data);
      ctx.counters["channels_read"] = double(image.channels().size());
      return image;
    }
    // Decode with OpenEXR's thread pool, as core/image_io.cpp does for whole files.
    if (Imf::globalThreadCount() == 0) Imf::setGlobalThreadCount(std::max(1, tbb::info::default_concurrency()));
    try {
      Imf::InputFile in(file_.c_str());
      const Imath::Box2i dw = in.header().dataWindow();
      Imf::FrameBuffer fb;
      std::vector<std::pair<std::string, std::shared_ptr<std::vector<float>>>> buffers;
      for (const auto& name : channels_) {
        if (!demanded.count(name)) continue;
        auto buf = std::make_shared<std::vector<float>>(image.pixelCount());
        char* base = reinterpret_cast<char*>(buf->data()) -
                     (ptrdiff_t(dw.min.x) + ptrdiff_t(dw.min.y) * width_) * ptrdiff_t(sizeof(float));
        fb.insert(name, Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * size_t(width_)));
        buffers.emplace_back(name, buf);
      }
      in.setFrameBuffer(fb);
      in.readPixels(dw.min.y, dw.max.y);
      for (auto& [name, buf] : buffers) image.addChannel(name, ChannelData(std::move(buf)));
      image.camera = readCamera(in.header(), width_, height_);
    } catch (const Error&) {
      throw;
    } catch (const std::exception& e) {
      throw Error(file_ + ": cannot read EXR: " + e.what());
    }
    ctx.counters["channels_read"] = double(image.channels().size());
    return image;
  }
  std::vector<std::string> inputFiles() const override { return {file_}; }
  std::string hashExtra() const override { return file_ + "#" + stamp_; }

 private:
  std::string file_, stamp_;
  bool exr_ = true;
  int width_ = 0, height_ = 0;
  std::vector<std::string> channels_;
  std::map<std::string, std::string> aliases_;
};

}  // namespace

graph::OpSpec readOp() {
  return {"read", "an image file: EXR (all layers) or any OpenImageIO format (R G B A)",
          {},
          {{"file", graph::ParamType::InputFile, nullptr, "the image, relative to the graph file's folder"},
           {"layers", graph::ParamType::Strings, nlohmann::json::array(), "layers to offer (empty: all)"},
           {"aliases", graph::ParamType::StringMap, nlohmann::json::object(),
            "extra layer names: {\"alias\": \"layer in the file\"}"}},
          [] { return std::make_unique<Read>(); }};
}

}  // namespace prism::nodes

// render: runs a scene inside the graph. It renders only the layers read downstream (the engine's
// demand), so a graph that reads N and P from it casts primary rays and nothing else.
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"

#include "core/camera.h"
#include "core/error.h"
#include "core/json_reader.h"
#include "renderer/render.h"
#include "renderer/scene.h"
#include "renderer/shutter.h"
#include "renderer/textures.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

namespace fs = std::filesystem;

namespace prism::nodes {

namespace {

class Render : public graph::Op {
 public:
  void configure(graph::NodeContext& ctx) override {
    file_ = ctx.inputFile("scene");
    options_.spp = ctx.integer("spp");
    options_.width = ctx.integer("width");
    options_.height = ctx.integer("height");
    options_.seed = uint32_t(ctx.integer("seed"));
    options_.overscan = ctx.integer("overscan");
    if ((options_.width > 0) != (options_.height > 0))
      ctx.fail(options_.width > 0 ? "height" : "width", "give both width and height, or neither");
    try {
      scene_ = std::make_shared<Scene>(loadScene(file_, ctx.frame()));
      channels_ = passChannels(*scene_);
      // Now, not when the node runs: by then other nodes may have written their files.
      checkTextureFiles(textureFiles(*scene_));
    } catch (const Error& e) {
      ctx.fail("scene", e.what());
    }
    // A shutter here renders the ray-traced motion blur of a scene written without one (the truth
    // that vectorblur approximates), or changes the scene's.
    const nlohmann::json& shutter = ctx.json("shutter");
    if (shutter == "none") {
      scene_->settings.shutter.reset();
    } else if (shutter != "scene") {
      const auto within = [](const nlohmann::json& x) { return x.is_number() && std::fabs(x.get<double>()) <= 1.0; };
      if (!shutter.is_array() || shutter.size() != 2 || !within(shutter[0]) || !within(shutter[1]) ||
          !(shutter[1].get<float>() > shutter[0].get<float>()))
        ctx.fail("shutter",
                 "expected [open, close] in frames relative to the frame, close after open, each within [-1, 1], "
                 "\"scene\" for the scene's settings.shutter or \"none\"; got " +
                     describeJson(shutter));
      scene_->settings.shutter = std::make_pair(shutter[0].get<float>(), shutter[1].get<float>());
    }
    // Where the curves take a value their field refuses within the shutter, say so now, naming
    // the parameter that asked for the shutter (or the scene, whose own it is).
    if (scene_->settings.shutter) {
      try {
        renderer::Shutter(*scene_, scene_->camera);
      } catch (const Error& e) {
        ctx.fail(shutter == "scene" ? "scene" : "shutter", e.what());
      }
    }
    // The scene's meshes and textures are part of what it renders, so part of its identity.
    stamp_ = fileStamp(file_);
    for (const auto& f : scene_->files) stamp_ += ";" + f + "#" + fileStamp(f);
    if (scene_->animated) stamp_ += ";frame " + std::to_string(scene_->frame);  // each frame is another picture
  }
  graph::Layout layout(graph::NodeContext&, const std::vector<graph::Layout>&) override {
    const Box data = renderDataWindow(*scene_, options_);
    const Box display{0, 0, options_.width > 0 ? options_.width : scene_->camera.width,
                      options_.height > 0 ? options_.height : scene_->camera.height};
    return {data, display, channels_};
  }
  Image compute(graph::ComputeContext& ctx, const std::vector<Image>&, const graph::ChannelSet& demanded) override {
    RenderOptions o = options_;
    o.threads = ctx.threads;
    o.progress = ctx.progress;
    o.sceneFile = file_;
    for (const auto& c : channels_) {
      if (!demanded.count(c)) continue;
      const std::string layer = splitChannelName(c).first;
      const std::string pass = layer.empty() ? "beauty" : layer;
      if (std::find(o.passes.begin(), o.passes.end(), pass) == o.passes.end()) o.passes.push_back(pass);
    }
    RenderResult r = render(*scene_, o);
    ctx.counters["primary_rays"] = double(r.stats.primaryRays);
    ctx.counters["shadow_rays"] = double(r.stats.shadowRays);
    ctx.counters["shader_calls"] = double(r.stats.shaderCalls);
    ctx.counters["reflection_rays"] = double(r.stats.reflectionRays);
    ctx.counters["indirect_rays"] = double(r.stats.indirectRays);
    return std::move(r.image);
  }
  // The meshes and textures too, so no output of the graph may replace one.
  std::vector<std::string> inputFiles() const override {
    std::vector<std::string> files = {file_};
    files.insert(files.end(), scene_->files.begin(), scene_->files.end());
    return files;
  }
  std::string hashExtra() const override { return file_ + "#" + stamp_; }

 private:
  std::string file_, stamp_;
  std::shared_ptr<Scene> scene_;
  RenderOptions options_;
  std::vector<std::string> channels_;
};

}  // namespace

graph::OpSpec renderOp() {
  return {"render", "renders a scene's passes (only the layers read downstream)",
          {},
          {{"scene", graph::ParamType::InputFile, nullptr, "scene JSON, relative to the graph file's folder"},
           {"spp", graph::ParamType::Integer, 0, "samples per pixel; 0: the scene's settings.spp", {}, 0, 65536},
           {"width", graph::ParamType::Integer, 0, "override the camera's width (with height)", {}, 0,
            kMaxResolution},
           {"height", graph::ParamType::Integer, 0, "override the camera's height (with width)", {}, 0,
            kMaxResolution},
           {"seed", graph::ParamType::Integer, 0, "sampling seed", {}, 0, 2147483647},
           {"shutter", graph::ParamType::Json, "scene",
            "ray-traced motion blur over [open, close] in frames relative to the frame (e.g. [-0.25, 0.25]); "
            "\"scene\": the scene's settings.shutter; \"none\": none"},
           {"overscan", graph::ParamType::Integer, -1,
            "pixels rendered beyond the frame on each side; -1: the scene's settings.overscan", {}, -1, kMaxOverscan}},
          [] { return std::make_unique<Render>(); }};
}

}  // namespace prism::nodes

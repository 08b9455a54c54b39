// zdefocus: the graph node over defocus() (nodes/dof/, docs/dof.md): its parameters, the lens
// from the image's camera where they leave it open, and depth from a depth or a zdepth pass.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <tuple>

#include "core/camera.h"
#include "core/error.h"
#include "core/json_reader.h"
#include "nodes/dof/dof.h"
#include "nodes/nodes.h"
#include "nodes/pixel_op.h"
#include "nodes/relight.h"

namespace prism::nodes {

namespace {

// A lens parameter left unset takes the image's camera's value.
graph::ParamSpec fromCameraParam(const char* name, const char* doc) {
  return {name, graph::ParamType::OptionalNumber, nullptr, doc};
}

// The lens and zdepth parameters as given; nullopt: the camera's.
struct LensParams {
  std::optional<double> aperture, fstop, focalMm, focus, near, far;
};

std::string num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

LensParams lensParams(graph::NodeContext& ctx) {
  LensParams p;
  p.aperture = ctx.optionalNumber("aperture");
  p.fstop = ctx.optionalNumber("fstop");
  p.focalMm = ctx.optionalNumber("focal_length_mm");
  p.focus = ctx.optionalNumber("focus_distance");
  p.near = ctx.optionalNumber("near");
  p.far = ctx.optionalNumber("far");
  if (p.aperture && p.fstop) ctx.fail("fstop", "give either 'aperture' (the lens radius) or 'fstop', not both");
  if (p.aperture && !(*p.aperture >= 0))
    ctx.fail("aperture", "expected a lens radius >= 0 in scene units, got " + num(*p.aperture));
  if (p.fstop && !(*p.fstop > 0)) ctx.fail("fstop", "expected a positive f-number N (f/N), got " + num(*p.fstop));
  if (p.focalMm && !(*p.focalMm > 0))
    ctx.fail("focal_length_mm", "expected a positive focal length in mm, got " + num(*p.focalMm));
  if (p.focus && !(*p.focus > 0))
    ctx.fail("focus_distance", "expected a positive distance along the viewing axis, got " + num(*p.focus));
  if (p.near && p.far && !(*p.far > *p.near))
    ctx.fail("far", "expected far > near (" + num(*p.near) + "), got " + num(*p.far));
  return p;
}

class ZDefocus : public graph::Op {
 public:
  void configure(graph::NodeContext& ctx) override {
    const std::string method = ctx.string("method");
    settings_.method = method == "gather" ? DefocusMethod::Gather
                       : method == "auto" ? DefocusMethod::Auto
                                          : DefocusMethod::Layered;
    settings_.maxRadius = float(ctx.number("max_radius"));
    settings_.blades = ctx.integer("blades");
    settings_.rotationDeg = float(ctx.number("rotation"));
    settings_.layerStep = float(ctx.number("layer_step"));
    if (settings_.blades == 1 || settings_.blades == 2)
      ctx.fail("blades", "expected 0 (a disc) or 3 or more blades, got " + std::to_string(settings_.blades));
    params_ = lensParams(ctx);
    where_ = ctx.where();
    camera_ = ctx.json("camera");
    // The render's lights, for where their highlights come to focus (a flat mirror's included).
    if (const auto& lights = ctx.json("lights"); !(lights.is_array() && lights.empty()))
      for (const auto& l : relight::parseLights(lights, where_, "parameter 'lights'")) lights_.push_back(l.light);
    if (!camera_.is_object())
      ctx.fail("camera", "expected an object ({from, to, up, fov} or {\"blender\": {...}}), got " + describeJson(camera_));
  }
  graph::Layout layout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) override {
    sameDisplay(ctx, in);
    // Parsed here, where the frame's size is known, so a bad camera stops the graph before any work.
    if (!camera_.empty()) cameraOverride_ = cameraParam(in[0].display);
    if (in[0].channels.empty()) ctx.failInput(0, "has no channels");
    if (in[0].channels.size() > kMaxDefocusChannels)
      ctx.failInput(0, "has " + std::to_string(in[0].channels.size()) + " channels; give one layer (at most " +
                           std::to_string(kMaxDefocusChannels) + ")");
    const auto& d = in[1].channels;
    auto has = [&](const char* c) { return std::find(d.begin(), d.end(), c) != d.end(); };
    if (has("Z"))
      depthChannel_ = "Z", zdepth_ = false;
    else if (has("depth.Z"))
      depthChannel_ = "depth.Z", zdepth_ = false;
    else if (has("Y") && d.size() == 1)
      depthChannel_ = "Y", zdepth_ = true;
    else if (has("zdepth.Y"))
      depthChannel_ = "zdepth.Y", zdepth_ = true;
    else
      ctx.failInput(1, "has channels " + describeChannels(d) +
                           ": expected a depth layer (depth.Z, distance along the viewing axis) or a zdepth layer "
                           "(zdepth.Y, with near and far)");
    reflectionLayout(ctx, in);
    // The image's data window: depth is read on its grid, 0 (no surface) outside its own window.
    return in[0];
  }
  std::vector<graph::ChannelSet> needs(const graph::ChannelSet& demanded,
                                       const std::vector<graph::Layout>& in) const override {
    std::vector<graph::ChannelSet> r(in.size());
    r[0] = demanded;
    r[1] = {depthChannel_};
    if (reflectionSlot_ >= 0) {
      for (const auto& c : reflectionChannels_)
        if (demanded.count(c)) r[size_t(reflectionSlot_)].insert(c);
      r[size_t(nSlot_)].insert(nChannels_.begin(), nChannels_.end());
      r[size_t(pSlot_)].insert(pChannels_.begin(), pChannels_.end());
    }
    return r;
  }
  Image compute(graph::ComputeContext& ctx, const std::vector<Image>& in, const graph::ChannelSet& demanded) override {
    const Image& image = in[0];
    // The parameter first (a file from another renderer has no camera prism reads), else a header's.
    const std::optional<Camera> cam = cameraOverride_ ? cameraOverride_ : image.camera ? image.camera : in[1].camera;
    const Image depthImage = conformTo(in[1], image.dataWindow());
    const std::vector<float> depth = depthOf(ctx, *depthImage.channel(depthChannel_).data, cam);
    // Circles are in pixels of the frame: the display window's height sets the scale.
    const DefocusLens lens = lensOf(ctx, cam, image.displayWindow().height());
    if (!(lens.apertureRadius > 0))
      ctx.warn("the lens has no aperture (a pinhole): nothing to defocus; give aperture or fstop");
    Image picked(image.dataWindow(), image.displayWindow());
    for (const auto& c : image.channels())
      if (demanded.count(c.name)) picked.addChannel(c.name, c.data);
    picked.camera = image.camera;
    DefocusSettings s = settings_;
    s.threads = ctx.threads;
    // --stats prints counters as integers: in thousandths of a scene unit they still say something.
    ctx.counters["aperture_radius_milli"] = std::round(1000.0 * lens.apertureRadius);
    ctx.counters["focus_distance_milli"] = std::round(1000.0 * lens.focusDistance);
    if (s.method == DefocusMethod::Auto) countAutoPixels(ctx, depth, picked, lens, s);
    if (reflectionSlot_ < 0) return defocus(picked, depth, lens, s);
    return reflectedDefocus(ctx, in, picked, depth, lens, s, cam);
  }

 private:
  // Distance along the viewing axis from the depth input's channel.
  std::vector<float> depthOf(const graph::ComputeContext& ctx, const std::vector<float>& raw,
                             const std::optional<Camera>& cam) const {
    if (!zdepth_) return raw;
    const auto& near = params_.near;
    const auto& far = params_.far;
    if ((!near || !far) && !cam)
      ctx.fail(near ? "far" : "near", "the zdepth input has no camera in its header: give near and far");
    const float n = float(near ? *near : cam->near), f = float(far ? *far : cam->far);
    if (!(f > n)) ctx.fail("far", "expected far > near, got near " + num(n) + " and far " + num(f));
    return depthFromZdepth(raw, n, f);
  }
  // How many pixels auto takes from each method, and how many it mixes.
  static void countAutoPixels(graph::ComputeContext& ctx, const std::vector<float>& depth, const Image& image,
                              const DefocusLens& lens, const DefocusSettings& s) {
    double layered = 0, gather = 0, mixed = 0;
    for (float w : autoLayeredWeight(depth, image.width(), image.height(), lens, s))
      (w >= 1.0f ? layered : w <= 0.0f ? gather : mixed) += 1;
    ctx.counters["auto_layered_pixels"] = layered;
    ctx.counters["auto_gather_pixels"] = gather;
    ctx.counters["auto_mixed_pixels"] = mixed;
  }
  // The camera's lens (if any) with what the parameters override.
  DefocusLens lensOf(const graph::ComputeContext& ctx, const std::optional<Camera>& cam, int imageHeight) const {
    const LensParams& p = params_;
    DefocusLens lens;
    if (cam) lens = DefocusLens::fromCamera(*cam, imageHeight);
    if (p.focalMm) {
      // The field of view this focal length has on the 24 mm film back the renderer assumes.
      lens.pixelsPerTan = float(imageHeight) * float(*p.focalMm) / Camera::kFilmHeightMm;
    } else if (!cam) {
      ctx.fail("focal_length_mm", "the image has no camera in its header: give focal_length_mm (and a lens)");
    }
    if (p.aperture) {
      lens.apertureRadius = float(*p.aperture);
    } else if (p.fstop) {
      const float fMm = p.focalMm ? float(*p.focalMm) : cam->focalLengthMm();
      lens.apertureRadius = fMm * 1e-3f / (2.0f * float(*p.fstop));
    } else if (!cam) {
      ctx.fail("aperture", "the image has no camera in its header: give aperture or fstop");
    }
    if (p.focus) {
      lens.focusDistance = float(*p.focus);
    } else if (!cam) {
      ctx.fail("focus_distance", "the image has no camera in its header: give focus_distance");
    }
    if (!(lens.focusDistance > 0))
      ctx.fail("focus_distance", "the camera's focus distance is " + num(lens.focusDistance) + ": give focus_distance");
    return lens;
  }
  // The optional reflection, N and P inputs: the reflection's channels are some of the image's
  // (its reflected part), N and P three each.
  void reflectionLayout(graph::NodeContext& ctx, const std::vector<graph::Layout>& in) {
    reflectionSlot_ = nSlot_ = pSlot_ = -1;
    if (const auto k = ctx.input("reflection")) reflectionSlot_ = int(*k);
    if (const auto k = ctx.input("N")) nSlot_ = int(*k);
    if (const auto k = ctx.input("P")) pSlot_ = int(*k);
    if (reflectionSlot_ < 0) {
      for (int slot : {nSlot_, pSlot_})
        if (slot >= 0) ctx.failInput(size_t(slot), "is read only with a 'reflection' input (the image's reflected part)");
      return;
    }
    if (nSlot_ < 0 || pSlot_ < 0)
      ctx.failInput(size_t(reflectionSlot_), std::string("needs the surface's curvature: give the '") +
                                                 (nSlot_ < 0 ? "N" : "P") + "' input (a world-space " +
                                                 (nSlot_ < 0 ? "normal" : "position") + " pass) with it");
    reflectionChannels_ = in[size_t(reflectionSlot_)].channels;
    // A reflection is colour: an A (a matte) or any fourth channel would be defocused as light
    // and subtracted from the image's channel of that name.
    if (reflectionChannels_.size() != 3)
      ctx.failInput(size_t(reflectionSlot_), "has channels " + describeChannels(reflectionChannels_) +
                                                 ": expected 3 (the reflected part's colour, such as R G B)");
    const auto& image = in[0].channels;
    for (const auto& c : reflectionChannels_)
      if (std::find(image.begin(), image.end(), c) == image.end())
        ctx.failInput(size_t(reflectionSlot_), "has channel " + c + ", which the image " + describeChannels(image) +
                                                   " lacks: expected the image's reflected part, in its channels");
    for (auto [slot, channels, what] :
         {std::tuple{nSlot_, &nChannels_, "normal"}, std::tuple{pSlot_, &pChannels_, "position"}}) {
      *channels = in[size_t(slot)].channels;
      if (channels->size() != 3)
        ctx.failInput(size_t(slot), "has channels " + describeChannels(*channels) + ": expected 3 (a world-space " +
                                        what + ")");
    }
  }
  // The reflection defocused at its virtual image (docs/dof.md, "Reflections").
  Image reflectedDefocus(graph::ComputeContext& ctx, const std::vector<Image>& in, const Image& picked,
                         const std::vector<float>& depth, const DefocusLens& lens, const DefocusSettings& s,
                         const std::optional<Camera>& cam) const {
    if (!cam) ctx.fail("camera", "the reflection's depth needs the camera's position: give 'camera'");
    const Box& data = picked.dataWindow();
    const Image reflection = conformTo(in[size_t(reflectionSlot_)], data);
    const Image normals = conformTo(in[size_t(nSlot_)], data), positions = conformTo(in[size_t(pSlot_)], data);
    auto planes = [&](const Image& im, const std::vector<std::string>& names) {
      return std::array<const float*, 3>{im.channel(names[0]).data->data(), im.channel(names[1]).data->data(),
                                         im.channel(names[2]).data->data()};
    };
    const CameraFrame f = cam->frame();
    const std::vector<float> virtualDepth =
        reflectionDepth(depth, planes(normals, nChannels_), planes(positions, pChannels_), picked.width(),
                        picked.height(), f.position, f.forward, nullptr, lights_.empty() ? nullptr : &lights_);
    size_t moved = 0;
    for (size_t i = 0; i < virtualDepth.size(); ++i) moved += virtualDepth[i] != depth[i];
    ctx.counters["reflection_pixels_behind_surface"] = double(moved);
    return nodes::defocusWithReflection(picked, reflection, depth, virtualDepth, lens, s);
  }
  Camera cameraParam(const Box& display) const {
    return parseCamera(JsonReader(camera_, where_, "parameter 'camera'"), std::pair{display.width(), display.height()});
  }
  DefocusSettings settings_;
  LensParams params_;
  std::string where_;
  nlohmann::json camera_;
  std::vector<Light> lights_;
  std::optional<Camera> cameraOverride_;
  std::string depthChannel_;
  bool zdepth_ = false;
  int reflectionSlot_ = -1, nSlot_ = -1, pSlot_ = -1;
  std::vector<std::string> reflectionChannels_, nChannels_, pChannels_;
};

}  // namespace

graph::OpSpec zdefocusOp() {
  return {"zdefocus",
          "depth of field from a sharp image and its depth: gather, depth-sorted layers, or each where it is right (docs/dof.md)",
          {{"image", graph::InputArity::One, "the sharp image: any layer (R G B A, a pass); every channel is blurred"},
           {"depth", graph::InputArity::One,
            "depth.Z (distance along the viewing axis) or zdepth.Y (1 - (depth - near)/(far - near)); same frame"},
           {"reflection", graph::InputArity::Optional,
            "the image's mirror-like reflected part (Cycles: GlossDir x GlossCol), 3 of its channels (R G B): "
            "defocused at its virtual image, behind a convex surface by half its radius (docs/dof.md); with N and P"},
           {"N", graph::InputArity::Optional, "with 'reflection': world-space normals, for the surfaces' curvature"},
           {"P", graph::InputArity::Optional, "with 'reflection': world-space positions, for the surfaces' curvature"}},
          {{"method",
            graph::ParamType::Choice,
            "layered",
            "layered: depth-sorted layers composited back to front; gather: faster, leaks at edges; auto: both, "
            "layered within the reach of a depth step whose nearer side is the more blurred (a defocused foreground "
            "over another surface), gather elsewhere, feathered over 2 px",
            {"layered", "gather", "auto"}},
           {"lights", graph::ParamType::Json, nlohmann::json::array(),
            "with 'reflection': the render's lights, in any form 'relight' takes them: where a pixel's mirror "
            "direction points at one, its highlight is defocused at that light's image by the mirror equation with "
            "the light's true distance, flat surfaces included (docs/dof.md, \"Reflections\"); []: as if every "
            "reflected thing were far"},
           {"camera", graph::ParamType::Json, nlohmann::json::object(),
            "the camera, where the image's header has none prism reads (a Cycles render): {from, to, up, fov} or "
            "{\"blender\": {camera_to_world, lens_mm, sensor_width_mm, sensor_height_mm, sensor_fit}}; unset: the "
            "header's"},
           fromCameraParam("aperture", "lens radius in scene units; unset: from fstop or the image's camera"),
           fromCameraParam("fstop", "f-number N: radius = focal length / (2N), on a Blender camera's real lens; unset: "
                                    "the camera's aperture"),
           fromCameraParam("focal_length_mm",
                           "focal length on a 24 mm film back (sets the pixel scale); unset: from the camera's field "
                           "of view"),
           fromCameraParam("focus_distance", "distance of the sharp plane along the viewing axis; unset: the camera's"),
           fromCameraParam("near", "zdepth only: the near value; unset: the camera's"),
           fromCameraParam("far", "zdepth only: the far value; unset: the camera's"),
           {"max_radius", graph::ParamType::Number, 32.0, "largest circle of confusion, pixels", {}, 1.0, 256.0},
           {"blades", graph::ParamType::Integer, 0, "bokeh: 0 a disc, >= 3 a regular polygon", {}, 0, 16},
           {"rotation", graph::ParamType::Number, 0.0, "polygon rotation, degrees counter-clockwise"},
           {"layer_step",
            graph::ParamType::Number,
            0.125,
            "layered: relative radius step between layers (at least 1 px)",
            {},
            0.01,
            4.0}},
          [] { return std::make_unique<ZDefocus>(); }};
}

}  // namespace prism::nodes
